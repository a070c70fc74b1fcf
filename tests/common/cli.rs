//! Running the `bvhrender` binary from the tests: a scratch directory per test, the run, and
//! the checks of its exit status and its one-line errors.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

/// A fresh directory for one test, removed when the test passes.
pub struct TempDir(pub PathBuf);

impl TempDir {
    pub fn new(test: &str) -> Self {
        static NEXT: AtomicUsize = AtomicUsize::new(0);
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let dir =
            std::env::temp_dir().join(format!("bvhrender-cli-{test}-{}-{n}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }

    pub fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }

    pub fn write(&self, name: &str, contents: &str) -> PathBuf {
        let p = self.path(name);
        fs::write(&p, contents).unwrap();
        p
    }

    /// The names of the files in the directory, sorted.
    pub fn files(&self) -> Vec<String> {
        let mut names: Vec<_> = fs::read_dir(&self.0)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = fs::remove_dir_all(&self.0);
        }
    }
}

/// A tiny valid NFF scene: a view, a light, a material, a sphere and a floor polygon.
pub const SMALL_NFF: &str = "\
v
from 0 -6 2
at 0 0 0
up 0 0 1
angle 40
hither 1
resolution 40 30
l 3 -3 6
f 0.8 0.4 0.2 1 0 0 0 1
s 0 0 0.5 1
p 4
-3 -3 -0.5
3 -3 -0.5
3 3 -0.5
-3 3 -0.5
";

/// Runs the binary in `dir` with `args`.
pub fn bvhrender(dir: &TempDir, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bvhrender"))
        .current_dir(&dir.0)
        .args(args)
        .output()
        .unwrap()
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Asserts a failure with exit status `code` and exactly one stderr line, starting
/// `bvhrender: error: ` and containing every one of `expect`.
pub fn assert_error(o: &Output, code: i32, expect: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(code), "stderr: {err}");
    let lines: Vec<_> = err.lines().collect();
    assert_eq!(lines.len(), 1, "one line expected, got: {err}");
    assert!(lines[0].starts_with("bvhrender: error: "), "{err}");
    for e in expect {
        assert!(lines[0].contains(e), "'{e}' missing from: {err}");
    }
    assert!(
        !err.contains("panicked") && !err.contains("backtrace"),
        "{err}"
    );
}

pub fn assert_ok(o: &Output) {
    assert!(o.status.success(), "stderr: {}", stderr(o));
}

/// A scene of `../shared/spd`, or `None` (with a message) where it is absent.
pub fn spd(name: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/spd")
        .join(name);
    if p.is_file() {
        Some(p)
    } else {
        eprintln!("skipped: {} is absent", p.display());
        None
    }
}

/// A wavy triangulated grid as OBJ (a triangle scene: the wide layout traces it), with vertex
/// `moved` (if any) nudged — another scene of the same size.
pub fn grid_obj(n: usize, moved: Option<usize>) -> String {
    let mut s = String::new();
    for j in 0..=n {
        for i in 0..=n {
            let (x, y) = (i as f32 / n as f32 - 0.5, j as f32 / n as f32 - 0.5);
            let mut z = 0.1 * (7.0 * x).sin() * (5.0 * y).cos();
            if moved == Some(j * (n + 1) + i) {
                z += 0.01;
            }
            s += &format!("v {x} {y} {z}\n");
        }
    }
    for j in 0..n {
        for i in 0..n {
            let a = j * (n + 1) + i + 1;
            let (b, c, d) = (a + 1, a + n + 1, a + n + 2);
            s += &format!("f {a} {b} {d}\nf {a} {d} {c}\n");
        }
    }
    s
}
