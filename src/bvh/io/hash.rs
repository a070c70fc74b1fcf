//! The 64-bit hashes of the tree format: the file's checksum and the scene fingerprint.
//!
//! Not cryptographic — they detect damage and mix-ups, not forgery. Each step is a bijection
//! of the state for a fixed input word (`(h ⊕ w)·K`, then a rotation), so changing any single
//! 8-byte word of the input always changes the result; one multiply per word keeps them at
//! several GB/s, which the ≤ 0.1× build-time load needs (a 1.4M-triangle tree is ~50 MB).

use glam::Vec3;

use crate::geometry::Primitive;

const K: u64 = 0x9E37_79B9_7F4A_7C15;

/// A streaming word hash.
#[derive(Clone, Copy, Debug)]
pub(crate) struct WordHash {
    h: u64,
    words: u64,
}

impl WordHash {
    pub fn new(seed: u64) -> Self {
        Self {
            h: seed ^ 0x243F_6A88_85A3_08D3,
            words: 0,
        }
    }

    #[inline(always)]
    pub fn word(&mut self, w: u64) {
        self.h = (self.h ^ w).wrapping_mul(K).rotate_left(31);
        self.words += 1;
    }

    /// Bytes, eight at a time; a short tail is zero-padded and the length mixed in by
    /// [`WordHash::finish`]'s word count plus an explicit length word.
    pub fn bytes(&mut self, data: &[u8]) {
        let mut chunks = data.chunks_exact(8);
        for c in &mut chunks {
            self.word(u64::from_le_bytes(c.try_into().unwrap_or([0; 8])));
        }
        let rest = chunks.remainder();
        let mut tail = [0u8; 8];
        tail[..rest.len()].copy_from_slice(rest);
        self.word(u64::from_le_bytes(tail));
        self.word(data.len() as u64);
    }

    /// The final avalanche (SplitMix64's finaliser), so nearby inputs give unrelated outputs.
    pub fn finish(self) -> u64 {
        let mut z = self.h ^ self.words;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
}

/// [`checksum`] of the concatenation of the slices given to [`StreamSum::update`], without
/// concatenating them.
#[derive(Clone, Copy, Debug)]
pub(crate) struct StreamSum {
    h: WordHash,
    pending: [u8; 8],
    held: usize,
    len: u64,
}

impl StreamSum {
    pub fn new() -> Self {
        Self {
            h: WordHash::new(1),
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
        let mut chunks = data.chunks_exact(8);
        for c in &mut chunks {
            self.h
                .word(u64::from_le_bytes(c.try_into().unwrap_or([0; 8])));
        }
        let rest = chunks.remainder();
        self.pending[..rest.len()].copy_from_slice(rest);
        self.held = rest.len();
    }

    pub fn finish(mut self) -> u64 {
        self.pending[self.held..].fill(0);
        self.h.word(u64::from_le_bytes(self.pending));
        self.h.word(self.len);
        self.h.finish()
    }
}

/// The checksum of a byte string.
pub(crate) fn checksum(data: &[u8]) -> u64 {
    let mut h = WordHash::new(1);
    h.bytes(data);
    h.finish()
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
    let mut h = WordHash::new(2);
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
