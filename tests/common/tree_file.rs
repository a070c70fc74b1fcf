//! Patching saved tree files in tests: re-sealing the checksum after a deliberate change,
//! the sections of a two-level file (layout 3 of `docs/bvh-format.md`) and where a nested
//! TLAS file keeps a node's box.

use bvhrender::bvh::io::checksum_for_fuzzing;

/// Re-seals `file` with a correct checksum after a deliberate change.
pub fn reseal(mut file: Vec<u8>) -> Vec<u8> {
    let n = file.len() - 8;
    let sum = checksum_for_fuzzing(&file[..n]);
    file[n..].copy_from_slice(&sum.to_le_bytes());
    file
}

/// Checks that `file` is what `tests/data/fuzz/<target>/<name>` holds, so that a format change
/// cannot leave a fuzz seed behind; with `BVHRENDER_WRITE_SEEDS=1` it writes the file afresh.
pub fn assert_fuzz_seed(target: &str, name: &str, file: &[u8]) {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/fuzz")
        .join(target);
    let path = dir.join(name);
    if std::env::var_os("BVHRENDER_WRITE_SEEDS").is_some() {
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(&path, file).unwrap();
    }
    let stored = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        stored == file,
        "{} is stale: rewrite with BVHRENDER_WRITE_SEEDS=1",
        path.display()
    );
}

/// Where the file's sections start: after the common header, the two counts, the table, and
/// each nested part's length prefix and bytes (read from the file itself).
pub struct Layout {
    pub header: usize,
    pub table: usize,
    /// `(offset of the length prefix, length)` of the TLAS, then of each BLAS.
    pub parts: Vec<(usize, usize)>,
    pub checksum: usize,
}

pub fn u64_at(f: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(f[at..at + 8].try_into().unwrap())
}

pub fn put_u32(f: &mut [u8], at: usize, x: u32) {
    f[at..at + 4].copy_from_slice(&x.to_le_bytes());
}

pub fn put_u64(f: &mut [u8], at: usize, x: u64) {
    f[at..at + 8].copy_from_slice(&x.to_le_bytes());
}

/// The length of a file's common header (the same for every layout).
pub fn header_len(f: &[u8]) -> usize {
    let name = |at: usize| u16::from_le_bytes([f[at], f[at + 1]]) as usize;
    let kind = name(16);
    let builder = name(18 + kind);
    20 + kind + builder + 4 + 56 + 16
}

impl Layout {
    pub fn of(f: &[u8]) -> Self {
        let header = header_len(f);
        let (blases, instances) = (u64_at(f, header) as usize, u64_at(f, header + 8) as usize);
        let table = header + 16;
        let mut at = table + 52 * instances;
        let mut parts = Vec::new();
        for _ in 0..=blases {
            let len = u64_at(f, at) as usize;
            parts.push((at, len));
            at += 8 + len;
        }
        assert_eq!(at + 8, f.len());
        Self {
            header,
            table,
            parts,
            checksum: at,
        }
    }

    /// The section boundaries, in order.
    pub fn boundaries(&self) -> Vec<usize> {
        let mut b = vec![0, 8, 12, 16, self.header, self.header + 8, self.table];
        for &(at, len) in &self.parts {
            b.extend([at, at + 8, at + 8 + len]);
        }
        b.push(self.checksum);
        b
    }
}

/// The nested TLAS file's volume (a box: six `f32`s) of node `n`, and the nested file's range.
pub fn tlas_box_at(file: &[u8], layout: &Layout, n: usize) -> (usize, std::ops::Range<usize>) {
    let (at, len) = layout.parts[0];
    let start = at + 8;
    let nested = &file[start..start + len];
    let h = header_len(nested);
    let nodes = u64_at(nested, h) as usize;
    let prims = u64_at(nested, h + 8) as usize;
    (
        start + h + 24 + 8 * nodes + 4 * prims + 24 * n,
        start..start + len,
    )
}
