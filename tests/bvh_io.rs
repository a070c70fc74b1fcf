//! Saved trees (issue #16): the round trip for every volume kind and builder, and hostile
//! files — truncated at every length, every bit flipped, wrong version, kind, layout and
//! scene, oversized counts — each rejected with its own error, never a panic.

mod common;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::io::{scene_hash, LoadError, Provenance, StoredVolume, VERSION};
use bvhrender::bvh::volume::{Aabb, Hull, Sphere};
use bvhrender::bvh::Bvh;
use bvhrender::geometry::{Ray, Shape};
use common::{each_kind, scaled_scene, scene_rays, ForEachKind, Rng};
use glam::Vec3;

fn scene(n: usize) -> Vec<Shape> {
    scaled_scene(&mut Rng(31), 5.0, Vec3::new(1.0, -2.0, 3.0), n)
}

fn save<V: StoredVolume>(
    bvh: &Bvh<V>,
    prims: &[Shape],
    builder: BuilderKind,
    params: &BuildParams,
) -> Vec<u8> {
    let mut out = Vec::new();
    bvh.write_with(&mut out, &Provenance::new(prims).built_by(builder, params))
        .unwrap();
    out
}

struct RoundTrip<'a>(&'a [Shape], &'a [Ray]);

impl ForEachKind for RoundTrip<'_> {
    fn visit<V: StoredVolume + PartialEq>(&mut self) {
        let prims = self.0;
        for builder in BuilderKind::ALL {
            let params =
                BuildParams::new().with_arity(if builder == BuilderKind::Ploc { 4 } else { 2 });
            let bvh = Bvh::<V>::build(prims, builder, &params).unwrap();
            let file = save(&bvh, prims, builder, &params);
            let (back, provenance) = Bvh::<V>::read_with_provenance(&file[..])
                .unwrap_or_else(|e| panic!("{} {builder:?}: {e}", V::NAME));
            assert_eq!(back, bvh, "{} {builder:?}", V::NAME);
            assert_eq!(provenance.builder, Some(builder));
            assert_eq!(provenance.params, Some(params));
            assert_eq!(provenance.scene_hash, Some(scene_hash(prims)));
            // Bit for bit the same answers.
            for ray in self.1 {
                let (a, b) = (bvh.closest_hit(prims, ray), back.closest_hit(prims, ray));
                assert_eq!(
                    a.map(|h| (h.prim, h.t.to_bits())),
                    b.map(|h| (h.prim, h.t.to_bits()))
                );
            }
            // The plain writer records no scene hash: read_for can check only the count.
            let mut plain = Vec::new();
            bvh.write_to(&mut plain).unwrap();
            assert_eq!(Bvh::<V>::read_for(&plain[..], prims).unwrap(), bvh);
            assert!(matches!(
                Bvh::<V>::read_for(&plain[..], &prims[1..]),
                Err(LoadError::WrongPrimCount { .. })
            ));
        }
    }
}

#[test]
fn every_kind_and_builder_round_trips() {
    let prims = scene(120);
    let rays = scene_rays(&mut Rng(32), 5.0, Vec3::new(1.0, -2.0, 3.0), 50);
    each_kind(&mut RoundTrip(&prims, &rays));
}

#[test]
fn empty_and_single_trees_round_trip() {
    let none: Vec<Shape> = Vec::new();
    let bvh = Bvh::<Aabb>::build(&none, BuilderKind::Sah, &BuildParams::new()).unwrap();
    let file = save(&bvh, &none, BuilderKind::Sah, &BuildParams::new());
    assert_eq!(Bvh::<Aabb>::read_for(&file[..], &none).unwrap(), bvh);
    let one = scene(1);
    let bvh = Bvh::<Hull>::build(&one, BuilderKind::Sah, &BuildParams::new()).unwrap();
    let file = save(&bvh, &one, BuilderKind::Sah, &BuildParams::new());
    assert_eq!(Bvh::<Hull>::read_for(&file[..], &one).unwrap(), bvh);
}

fn small_file() -> (Vec<Shape>, Bvh<Aabb>, Vec<u8>) {
    let prims = scene(9);
    let params = BuildParams::new().with_max_leaf_size(2);
    let bvh = Bvh::<Aabb>::build(&prims, BuilderKind::Sah, &params).unwrap();
    let file = save(&bvh, &prims, BuilderKind::Sah, &params);
    (prims, bvh, file)
}

#[test]
fn truncated_at_every_length_is_rejected() {
    let (prims, _, file) = small_file();
    for len in 0..file.len() {
        let err = Bvh::<Aabb>::read_for(&file[..len], &prims).unwrap_err();
        match (len, &err) {
            (0..=7, LoadError::BadMagic) | (8.., LoadError::Truncated { .. }) => {}
            _ => panic!("truncated to {len}: {err:?}"),
        }
        assert!(!err.to_string().is_empty());
    }
}

#[test]
fn every_bit_flip_is_rejected() {
    let (prims, _, file) = small_file();
    for bit in 0..file.len() * 8 {
        let mut bad = file.clone();
        bad[bit / 8] ^= 1 << (bit % 8);
        let err = Bvh::<Aabb>::read_for(&bad[..], &prims);
        assert!(err.is_err(), "bit {bit} flipped was accepted");
    }
}

#[test]
fn wrong_version_kind_layout_and_scene() {
    let (prims, bvh, file) = small_file();
    let mut v2 = file.clone();
    v2[8..12].copy_from_slice(&(VERSION + 1).to_le_bytes());
    assert_eq!(
        Bvh::<Aabb>::read_from(&v2[..]),
        Err(LoadError::UnsupportedVersion { found: VERSION + 1 })
    );
    let mut layout = file.clone();
    layout[12..16].copy_from_slice(&7u32.to_le_bytes());
    assert!(matches!(
        Bvh::<Aabb>::read_from(&layout[..]),
        Err(LoadError::WrongLayout { found: 7, .. })
    ));
    match Bvh::<Sphere>::read_from(&file[..]) {
        Err(LoadError::WrongKind { found, expected }) => {
            assert_eq!((found.as_str(), expected), ("aabb", "sphere"))
        }
        other => panic!("{other:?}"),
    }
    let mut magic = file.clone();
    magic[0] = b'X';
    assert_eq!(Bvh::<Aabb>::read_from(&magic[..]), Err(LoadError::BadMagic));
    // Another scene: same count, one primitive moved.
    let mut moved = prims.clone();
    moved[4] = moved[4].transformed(1.0, Vec3::new(0.0, 1e-3, 0.0));
    assert!(matches!(
        Bvh::<Aabb>::read_for(&file[..], &moved),
        Err(LoadError::WrongScene { .. })
    ));
    // Another scene: the same primitives in another order.
    let mut swapped = prims.clone();
    swapped.swap(0, 1);
    assert!(matches!(
        Bvh::<Aabb>::read_for(&file[..], &swapped),
        Err(LoadError::WrongScene { .. })
    ));
    assert!(matches!(
        Bvh::<Aabb>::read_for(&file[..], &prims[..8]),
        Err(LoadError::WrongPrimCount { file: 9, given: 8 })
    ));
    assert_eq!(Bvh::<Aabb>::read_for(&file[..], &prims).unwrap(), bvh);
    // Trailing bytes.
    let mut long = file.clone();
    long.extend_from_slice(&[0; 8]);
    assert!(matches!(
        Bvh::<Aabb>::read_from(&long[..]),
        Err(LoadError::TrailingBytes { extra: 8 })
    ));
}

/// Where the counts sit: after magic, version, layout, the two names, flags and the 56
/// bytes of parameters, the primitive count and hash.
fn counts_offset(file: &[u8]) -> usize {
    let mut at = 16;
    for _ in 0..2 {
        let n = u16::from_le_bytes([file[at], file[at + 1]]) as usize;
        at += 2 + n;
    }
    at + 4 + 56
}

#[test]
fn oversized_counts_are_rejected_before_allocating() {
    let (_, _, file) = small_file();
    let at = counts_offset(&file);
    // prim count, hash, node count, index count, volume bytes.
    for (field, value) in [
        (0, u64::MAX),
        (0, u64::from(u32::MAX)),
        (2, u64::MAX),
        (2, 1 << 40),
        (3, u64::MAX),
        (4, u64::MAX >> 1),
    ] {
        let mut bad = file.clone();
        let o = at + field * 8;
        bad[o..o + 8].copy_from_slice(&value.to_le_bytes());
        let err = Bvh::<Aabb>::read_from(&bad[..]).unwrap_err();
        assert!(
            matches!(
                err,
                LoadError::BadHeader { .. } | LoadError::Truncated { .. }
            ),
            "field {field} = {value}: {err:?}"
        );
    }
}

/// Files that pass the checksum but hold no valid tree: re-checksummed after the damage, as a
/// deliberate forgery would be.
#[test]
fn forged_structures_are_rejected() {
    let (_, bvh, file) = small_file();
    let at = counts_offset(&file) + 40;
    let reseal = |mut f: Vec<u8>| {
        let n = f.len() - 8;
        let sum = forge_checksum(&f[..n]);
        f[n..].copy_from_slice(&sum.to_le_bytes());
        f
    };
    // The untouched file re-sealed still loads (the forging helper is right).
    assert_eq!(
        Bvh::<Aabb>::read_from(&reseal(file.clone())[..]).unwrap(),
        bvh
    );
    let node = move |i: usize| at + 8 * i;
    type Damage<'a> = Box<dyn Fn(&mut Vec<u8>) + 'a>;
    let cases: Vec<(&str, Damage<'_>)> = vec![
        (
            "child out of range",
            Box::new(move |f: &mut Vec<u8>| {
                f[node(0)..node(0) + 4].copy_from_slice(&1000u32.to_le_bytes())
            }),
        ),
        (
            "leaf slots out of range",
            Box::new(move |f: &mut Vec<u8>| {
                let leaf = (0..).find(|&i| f[node(i) + 7] & 0x80 != 0).unwrap();
                f[node(leaf)..node(leaf) + 4].copy_from_slice(&u32::MAX.to_le_bytes());
            }),
        ),
        (
            "root as its own child",
            Box::new(move |f: &mut Vec<u8>| {
                f[node(0)..node(0) + 4].copy_from_slice(&0u32.to_le_bytes())
            }),
        ),
        (
            "inner node without children",
            Box::new(move |f: &mut Vec<u8>| {
                f[node(0) + 4..node(0) + 8].copy_from_slice(&0u32.to_le_bytes())
            }),
        ),
        (
            "duplicate primitive",
            Box::new(move |f: &mut Vec<u8>| {
                let n = u64::from_le_bytes(f[at - 24..at - 16].try_into().unwrap()) as usize;
                let idx = at + 8 * n;
                let first: [u8; 4] = f[idx..idx + 4].try_into().unwrap();
                f[idx + 4..idx + 8].copy_from_slice(&first);
            }),
        ),
        (
            "NaN volume",
            Box::new(move |f: &mut Vec<u8>| {
                let n = u64::from_le_bytes(f[at - 24..at - 16].try_into().unwrap()) as usize;
                let vol = at + 8 * n + 4 * 9;
                f[vol..vol + 4].copy_from_slice(&f32::NAN.to_le_bytes());
            }),
        ),
    ];
    for (what, damage) in cases {
        let mut f = file.clone();
        damage(&mut f);
        let err = Bvh::<Aabb>::read_from(&reseal(f)[..]).unwrap_err();
        assert!(
            matches!(
                err,
                LoadError::BadNode { .. } | LoadError::InvalidTree(_) | LoadError::BadVolume { .. }
            ),
            "{what}: {err:?}"
        );
    }
}

/// The file checksum, recomputed by the format's own published definition
/// (docs/bvh-format.md) — so the test also pins the definition down.
fn forge_checksum(data: &[u8]) -> u64 {
    // Written from `docs/bvh-format.md` ("Hashes"), not from the crate's code.
    const K: u64 = 0x9E37_79B9_7F4A_7C15;
    let step = |h: u64, w: u64| (h ^ w).wrapping_mul(K).rotate_left(31);
    let seed = 1u64;
    let z = seed ^ 0x243F_6A88_85A3_08D3;
    let mut lanes = [0u64; 4];
    for (i, lane) in lanes.iter_mut().enumerate() {
        *lane = z.wrapping_add((i as u64).wrapping_mul(K));
    }
    let mut words: Vec<u64> = data
        .chunks(8)
        .map(|c| {
            let mut w = [0u8; 8];
            w[..c.len()].copy_from_slice(c);
            u64::from_le_bytes(w)
        })
        .collect();
    if data.len() % 8 == 0 {
        words.push(0); // the zero-padded last word is there even when nothing is left
    }
    words.push(data.len() as u64);
    for (j, &w) in words.iter().enumerate() {
        lanes[j % 4] = step(lanes[j % 4], w);
    }
    let mut g = seed ^ 0x1319_8A2E_0370_7344;
    for h in lanes {
        g = step(g, h);
    }
    let mut z = step(g, words.len() as u64);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The `load_bvh` fuzz seeds load as the kinds their names say, so that they reach the
/// structural checks rather than stopping at the version (they were upgraded to version 2 by
/// patching the version and re-sealing: the scene hashes they record are version 1's).
#[test]
fn fuzz_seeds_load() {
    use bvhrender::bvh::volume::{Intersection, Kdop18};
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/fuzz/load_bvh");
    let read = |name: &str| std::fs::read(dir.join(name)).unwrap();
    assert!(Bvh::<Aabb>::read_from(&read("seed-aabb-sah")[..]).is_ok());
    assert!(Bvh::<Hull>::read_from(&read("seed-hull-insertion")[..]).is_ok());
    let plain = read("seed-kdop18-sphere-plain");
    assert!(Bvh::<Intersection<Kdop18, Sphere>>::read_from(&plain[..]).is_ok());
    assert!(Bvh::<Sphere>::read_from(&read("seed-sphere-empty")[..]).is_ok());
}
