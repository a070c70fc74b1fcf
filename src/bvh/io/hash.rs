//! The 64-bit hashes of the tree format (version 2): the file's checksum and the scene
//! fingerprint.
//!
//! Not cryptographic — they detect damage and mix-ups, not forgery. Both are one [`LaneHash`]:
//! 8-byte words dealt in turn to four lanes, each lane a chain of `h = rotl((h ⊕ w)·K, 31)`
//! steps. Each step is a bijection of the lane's state for a fixed word, and the lanes are
//! folded into one state by the same steps, so changing any single word always changes the
//! result. Four lanes because one chain is bound by the multiply's latency, and four
//! independent chains run at the multiplier's throughput instead (version 1's single chain
//! and what it cost a load: `docs/queries.md`).

use glam::Vec3;

use crate::geometry::Primitive;

const K: u64 = 0x9E37_79B9_7F4A_7C15;

/// Independent multiply chains of a [`LaneHash`].
const LANES: usize = 4;

/// One step of a chain: a bijection of `h` for every fixed `w`, and of `w` for every fixed `h`.
#[inline(always)]
fn step(h: u64, w: u64) -> u64 {
    (h ^ w).wrapping_mul(K).rotate_left(31)
}

/// SplitMix64's finaliser (a bijection), so nearby inputs give unrelated outputs.
fn avalanche(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A streaming hash of 64-bit words: word `i` goes to lane `i mod 4`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LaneHash {
    seed: u64,
    lanes: [u64; LANES],
    /// Words received but not yet stepped into their lanes (`held` of them, lanes `0..held`).
    buf: [u64; LANES],
    held: usize,
    words: u64,
}

impl LaneHash {
    pub fn new(seed: u64) -> Self {
        let start = seed ^ 0x243F_6A88_85A3_08D3;
        Self {
            seed,
            lanes: std::array::from_fn(|i| start.wrapping_add((i as u64).wrapping_mul(K))),
            buf: [0; LANES],
            held: 0,
            words: 0,
        }
    }

    #[inline(always)]
    pub fn word(&mut self, w: u64) {
        self.buf[self.held] = w;
        self.held += 1;
        if self.held == LANES {
            let buf = self.buf;
            self.four(buf);
        }
    }

    /// Four words at once, when none is held: one step of every lane.
    #[inline(always)]
    fn four(&mut self, w: [u64; LANES]) {
        for (h, w) in self.lanes.iter_mut().zip(w) {
            *h = step(*h, w);
        }
        self.held = 0;
        self.words += LANES as u64;
    }

    /// Little-endian words of `data` (a multiple of 8 bytes long).
    fn aligned(&mut self, data: &[u8]) {
        debug_assert!(data.len() % 8 == 0);
        let word = |c: &[u8]| u64::from_le_bytes(c.try_into().unwrap_or([0; 8]));
        let mut rest = data;
        while self.held != 0 && !rest.is_empty() {
            self.word(word(&rest[..8]));
            rest = &rest[8..];
        }
        let mut chunks = rest.chunks_exact(8 * LANES);
        for c in &mut chunks {
            self.four(std::array::from_fn(|i| word(&c[8 * i..8 * i + 8])));
        }
        for c in chunks.remainder().chunks_exact(8) {
            self.word(word(c));
        }
    }

    /// The held words stepped into their lanes, the lanes folded in order into one chain
    /// seeded again by the seed, then the word count, then [`avalanche`].
    pub fn finish(mut self) -> u64 {
        for i in 0..self.held {
            self.lanes[i] = step(self.lanes[i], self.buf[i]);
        }
        let words = self.words + self.held as u64;
        let mut g = self.seed ^ 0x1319_8A2E_0370_7344;
        for h in self.lanes {
            g = step(g, h);
        }
        avalanche(step(g, words))
    }
}

/// [`checksum`] of the concatenation of the slices given to [`StreamSum::update`], without
/// concatenating them.
#[derive(Clone, Copy, Debug)]
pub(crate) struct StreamSum {
    h: LaneHash,
    pending: [u8; 8],
    held: usize,
    len: u64,
}

impl StreamSum {
    pub fn new() -> Self {
        Self {
            h: LaneHash::new(1),
            pending: [0; 8],
            held: 0,
            len: 0,
        }
    }

    pub fn update(&mut self, mut data: &[u8]) {
        self.len += data.len() as u64;
        if self.held > 0 {
            let n = (8 - self.held).min(data.len());
            self.pending[self.held..self.held + n].copy_from_slice(&data[..n]);
            self.held += n;
            data = &data[n..];
            if self.held < 8 {
                return;
            }
            self.h.word(u64::from_le_bytes(self.pending));
            self.held = 0;
        }
        let whole = data.len() / 8 * 8;
        self.h.aligned(&data[..whole]);
        let rest = &data[whole..];
        self.pending[..rest.len()].copy_from_slice(rest);
        self.held = rest.len();
    }

    /// The bytes in 8-byte little-endian words, the last zero-padded, then the byte length.
    pub fn finish(mut self) -> u64 {
        self.pending[self.held..].fill(0);
        self.h.word(u64::from_le_bytes(self.pending));
        self.h.word(self.len);
        self.h.finish()
    }
}

/// The checksum of a byte string.
pub(crate) fn checksum(data: &[u8]) -> u64 {
    let mut s = StreamSum::new();
    s.update(data);
    s.finish()
}

/// The fingerprint of a primitive slice that a saved tree records and a load checks: the count
/// and, for each primitive in order, the bit patterns of its [`Primitive::bounds`] and its
/// [`Primitive::sample_points`] (a triangle's three vertices, a sphere's poles, a cone's rim
/// points) — every coordinate that defines the crate's primitives, so another scene, the same
/// scene reordered, or one moved vertex gives another hash.
///
/// ```
/// use bvhrender::bvh::io::scene_hash;
/// use bvhrender::geometry::Triangle;
/// use glam::Vec3;
/// let a = [Triangle::new(Vec3::ZERO, Vec3::X, Vec3::Y)];
/// let b = [Triangle::new(Vec3::ZERO, Vec3::X, Vec3::Z)];
/// assert_eq!(scene_hash(&a), scene_hash(&a.clone()));
/// assert_ne!(scene_hash(&a), scene_hash(&b));
/// ```
pub fn scene_hash<P: Primitive>(prims: &[P]) -> u64 {
    let mut h = LaneHash::new(2);
    h.word(prims.len() as u64);
    let mut points: Vec<Vec3> = Vec::with_capacity(16);
    let pair = |a: f32, b: f32| u64::from(a.to_bits()) | (u64::from(b.to_bits()) << 32);
    for p in prims {
        let b = p.bounds();
        h.word(pair(b.min.x, b.min.y));
        h.word(pair(b.min.z, b.max.x));
        h.word(pair(b.max.y, b.max.z));
        points.clear();
        p.sample_points(&mut points);
        h.word(points.len() as u64);
        for q in &points {
            h.word(pair(q.x, q.y));
            h.word(u64::from(q.z.to_bits()));
        }
    }
    h.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_streamed_checksum_is_the_checksum() {
        let data: Vec<u8> = (0..203u32).map(|i| (i * 7919 % 251) as u8).collect();
        for cuts in [
            [0, 0],
            [1, 2],
            [7, 8],
            [8, 16],
            [3, 200],
            [100, 203],
            [5, 37],
            [31, 33],
            [33, 101],
            [0, 203],
            [203, 203],
        ] {
            let mut s = StreamSum::new();
            s.update(&data[..cuts[0]]);
            s.update(&data[cuts[0]..cuts[1]]);
            s.update(&data[cuts[1]..]);
            assert_eq!(s.finish(), checksum(&data), "{cuts:?}");
        }
    }

    #[test]
    fn every_single_bit_flip_changes_the_checksum() {
        let data: Vec<u8> = (0..61u8).map(|i| i.wrapping_mul(37)).collect();
        let base = checksum(&data);
        for i in 0..data.len() * 8 {
            let mut d = data.clone();
            d[i / 8] ^= 1 << (i % 8);
            assert_ne!(checksum(&d), base, "bit {i}");
        }
        assert_ne!(checksum(&data[..60]), base);
    }
}
