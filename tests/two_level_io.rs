//! Saved two-level trees (issue #16): the round trip for several instance sets — rotated,
//! non-uniformly scaled, sheared and mirrored placements, one mesh placed many times, no
//! instances at all — checked against the built tree, against brute force over every
//! instance's mesh in its own coordinates (exactly) and over the flattened world triangles
//! (ids, up to the rounding bound's rare ties); and hostile files — truncated at every section
//! boundary and at random lengths, bit flips, wrong version, layout and scene, oversized
//! counts, a top-level box that no longer contains its instance, a BLAS index out of range, a
//! singular or non-finite transform — each rejected with its own error, never a panic.

mod common;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::instance::{Instance, TwoLevelBvh, TwoLevelProvenance, WideBlas};
use bvhrender::bvh::io::{checksum_for_fuzzing, LoadError, Provenance, VERSION};
use bvhrender::bvh::traverse::{BruteForce, NoCount};
use bvhrender::bvh::volume::Aabb;
use bvhrender::bvh::wide::{WideBvh, WideParams};
use bvhrender::bvh::Bvh;
use bvhrender::fuzzing::{check_two_level_against_brute, load_two_level_bytes};
use bvhrender::geometry::{Primitive, Ray, Triangle};
use common::instances::{placement, wide_two_level};
use common::tree_file::{assert_fuzz_seed, put_u32, put_u64, reseal, tlas_box_at, Layout};
use common::{bumpy_grid, triangle_soup, Rng};
use glam::{Affine3A, Vec3};

type Tree = TwoLevelBvh<WideBlas>;
/// A named set of meshes and their placements.
type InstanceSet = (&'static str, Vec<Vec<Triangle>>, Vec<Instance>);

/// Two meshes: a bumpy grid and a small soup.
fn meshes() -> Vec<Vec<Triangle>> {
    vec![
        bumpy_grid(6, 1.0, |x, y| 0.2 * (4.0 * x).sin() * (3.0 * y).cos()),
        triangle_soup(30, &mut Rng(3))
            .into_iter()
            .map(|t| Triangle {
                v: t.v.map(|v| v * 0.1),
            })
            .collect(),
    ]
}

/// Rotated, non-uniformly scaled, mirrored, sheared and translated placements of `meshes`
/// meshes (instance `i` places mesh `i % meshes`).
fn placements(n: usize, meshes: u32, rng: &mut Rng) -> Vec<Instance> {
    (0..n)
        .map(|i| Instance {
            blas: i as u32 % meshes,
            transform: placement(rng, i, false, 1.0, Vec3::ZERO),
        })
        .collect()
}

fn provenance(meshes: &[Vec<Triangle>], instances: &[Instance]) -> TwoLevelProvenance {
    TwoLevelProvenance::new(meshes, instances)
        .built_by(BuilderKind::BinnedSah, &BuildParams::new())
        .blases_built_by(
            BuilderKind::BinnedSah,
            &WideParams::fast_build().build_params,
        )
}

fn save(tree: &Tree, meshes: &[Vec<Triangle>], instances: &[Instance]) -> Vec<u8> {
    let mut out = Vec::new();
    tree.write_with(&mut out, &provenance(meshes, instances))
        .unwrap();
    out
}

fn flatten(meshes: &[Vec<Triangle>], instances: &[Instance]) -> Vec<Triangle> {
    instances
        .iter()
        .flat_map(|inst| {
            meshes[inst.blas as usize].iter().map(move |t| Triangle {
                v: t.v.map(|v| inst.transform.transform_point3(v)),
            })
        })
        .collect()
}

/// Rays from around the scene at random flattened triangles' interiors.
fn rays(flat: &[Triangle], n: usize, rng: &mut Rng) -> Vec<Ray> {
    if flat.is_empty() {
        return vec![Ray::new(Vec3::splat(-1.0), Vec3::ONE)];
    }
    let bounds = flat.iter().fold(Aabb::EMPTY, |b, t| b.union(t.bounds()));
    let r = bounds.extent().length();
    (0..n)
        .map(|_| {
            let t = &flat[rng.below(flat.len())];
            let (u, v) = (rng.f32() * 0.5, rng.f32() * 0.5);
            let target = t.v[0] + (t.v[1] - t.v[0]) * u + (t.v[2] - t.v[0]) * v;
            let origin = bounds.center() + rng.unit() * r * rng.range(0.6, 1.2);
            Ray::new(origin, (target - origin).normalize())
        })
        .collect()
}

/// The instance sets of the round trips: several kinds of placement, one mesh placed many
/// times, a single identity placement, and none at all. (A placed mesh of no triangles is
/// not among them: the TLAS build refuses its empty world box.)
fn instance_sets() -> Vec<InstanceSet> {
    let m = meshes();
    let mut rng = Rng(11);
    vec![
        ("mixed placements", m.clone(), placements(40, 2, &mut rng)),
        (
            "one mesh 300 times",
            m[..1].to_vec(),
            placements(300, 1, &mut rng),
        ),
        (
            "identity",
            m[..1].to_vec(),
            vec![Instance {
                blas: 0,
                transform: Affine3A::IDENTITY,
            }],
        ),
        ("no instances", m.clone(), Vec::new()),
    ]
}

/// Every instance set, for three TLAS builders: the loaded tree equals the saved one field for
/// field, answers bit for bit as it does and as brute force over every instance in its own
/// coordinates does, agrees with brute force over the flattened triangles up to the rounding
/// bound's rare ties, and saves to the same bytes again.
#[test]
fn round_trip_every_instance_set() {
    for (name, meshes, instances) in instance_sets() {
        for builder in [BuilderKind::BinnedSah, BuilderKind::Sah, BuilderKind::Ploc] {
            let what = format!("{name}, {builder}");
            let tree = wide_two_level(&meshes, &instances, builder);
            let file = save(&tree, &meshes, &instances);
            let back = Tree::read_for(&file[..], &meshes, &instances)
                .unwrap_or_else(|e| panic!("{what}: {e}"));
            assert_eq!(back, tree, "{what}");
            let flat = flatten(&meshes, &instances);
            assert_eq!(back.flat_len(), flat.len(), "{what}");
            let rays = rays(&flat, 400, &mut Rng(5));
            let mut agree = 0;
            let mut hits = 0;
            for r in &rays {
                let got = back.closest_hit(r);
                assert_eq!(got, tree.closest_hit(r), "{what}: {r:?}");
                assert_eq!(back.any_hit(r), tree.any_hit(r), "{what}: {r:?}");
                let want = BruteForce::closest(&flat, r, &mut NoCount);
                hits += want.is_some() as usize;
                agree += (got.map(|h| h.prim) == want.map(|h| h.prim)) as usize;
            }
            // Ids agree with the flattened scene except at ties within the rounding bound.
            assert!(
                agree * 100 >= rays.len() * 99,
                "{what}: {agree} of {}",
                rays.len()
            );
            if !flat.is_empty() {
                assert!(hits * 2 > rays.len(), "{what}: only {hits} hits");
            }
            check_two_level_against_brute(&back);
            let mut again = Vec::new();
            back.write_with(&mut again, &provenance(&meshes, &instances))
                .unwrap();
            assert!(again == file, "{what}: a second save differs");
        }
    }
}

#[test]
fn the_provenance_is_recorded_and_write_to_records_counts_only() {
    let meshes = meshes();
    let instances = placements(12, 2, &mut Rng(4));
    let tree = wide_two_level(&meshes, &instances, BuilderKind::BinnedSah);
    let file = save(&tree, &meshes, &instances);
    let (_, p) = Tree::read_with_provenance(&file[..]).unwrap();
    assert_eq!(p, provenance(&meshes, &instances));
    assert_eq!(p.top.prim_count, tree.flat_len() as u64);
    assert_eq!(
        p.blases[1].scene_hash,
        Provenance::new(&meshes[1]).scene_hash
    );
    // Without recorded hashes the meshes are checked by count only, but the instances are
    // in the file: a moved one is refused all the same.
    let mut bare = Vec::new();
    tree.write_to(&mut bare).unwrap();
    let mut moved = instances.clone();
    moved[3].transform.translation.y += 0.5;
    assert_eq!(
        Tree::read_for(&bare[..], &meshes, &moved),
        Err(LoadError::WrongInstances {
            first: 3,
            file: 12,
            given: 12
        })
    );
    let mut other = meshes.clone();
    other[0][0].v[0].z += 0.5;
    assert_eq!(Tree::read_for(&bare[..], &other, &instances).unwrap(), tree);
    let (_, p) = Tree::read_with_provenance(&bare[..]).unwrap();
    assert_eq!((p.top.scene_hash, p.top.builder), (None, None));
    assert!(matches!(
        Tree::read_for(&bare[..], &meshes, &instances[..11]),
        Err(LoadError::WrongPrimCount { .. })
    ));
    // A provenance of other counts is refused before anything is written.
    let mut out = Vec::new();
    let other = provenance(&meshes, &instances[..11]);
    assert!(tree.write_with(&mut out, &other).is_err());
    assert!(out.is_empty());
}

#[test]
fn a_file_for_another_scene_is_refused() {
    let meshes = meshes();
    let instances = placements(10, 2, &mut Rng(8));
    let tree = wide_two_level(&meshes, &instances, BuilderKind::BinnedSah);
    let file = save(&tree, &meshes, &instances);
    let load = |m: &[Vec<Triangle>], i: &[Instance]| Tree::read_for(&file[..], m, i);
    // Another mesh of the same size: its BLAS names it.
    let mut other = meshes.clone();
    other[1][4].v[2].z += 1e-3;
    match load(&other, &instances) {
        Err(LoadError::InBlas { blas: 1, error }) => {
            assert!(matches!(*error, LoadError::WrongScene { .. }), "{error}")
        }
        r => panic!("{r:?}"),
    }
    // A mesh of another size.
    let mut fewer = meshes.clone();
    fewer[0].pop();
    match load(&fewer, &instances) {
        Err(LoadError::InBlas { blas: 0, error }) => {
            assert!(
                matches!(*error, LoadError::WrongPrimCount { .. }),
                "{error}"
            )
        }
        r => panic!("{r:?}"),
    }
    assert_eq!(
        load(&meshes[..1], &instances),
        Err(LoadError::WrongMeshCount { file: 2, given: 1 })
    );
    // A moved instance, two instances swapped: the same counts, another scene.
    let mut moved = instances.clone();
    moved[7].transform.translation.x += 1e-4;
    assert!(matches!(
        load(&meshes, &moved),
        Err(LoadError::WrongScene { .. })
    ));
    let mut swapped = instances.clone();
    swapped.swap(2, 5);
    assert!(matches!(
        load(&meshes, &swapped),
        Err(LoadError::WrongScene { .. })
    ));
    // One instance more: another flattened count.
    let mut more = instances.clone();
    more.push(instances[0]);
    assert!(matches!(
        load(&meshes, &more),
        Err(LoadError::WrongPrimCount { .. })
    ));
    let e = load(&meshes, &moved).unwrap_err().to_string();
    assert!(e.contains("another scene"), "{e}");
}

#[test]
fn other_layouts_and_versions_are_refused() {
    let meshes = meshes();
    let instances = placements(5, 2, &mut Rng(2));
    let tree = wide_two_level(&meshes, &instances, BuilderKind::BinnedSah);
    let file = save(&tree, &meshes, &instances);
    let wide = WideBvh::new(&meshes[0], &WideParams::fast_build()).unwrap();
    let mut flat = Vec::new();
    wide.write_with_provenance(&mut flat, &Provenance::new(&meshes[0]))
        .unwrap();
    assert_eq!(
        Tree::read_from(&flat[..]),
        Err(LoadError::WrongLayout {
            found: 2,
            expected: 3
        })
    );
    assert_eq!(
        WideBvh::read_from(&file[..]),
        Err(LoadError::WrongLayout {
            found: 3,
            expected: 2
        })
    );
    assert_eq!(
        Bvh::<Aabb>::read_from(&file[..]),
        Err(LoadError::WrongLayout {
            found: 3,
            expected: 1
        })
    );
    let msg = WideBvh::read_from(&file[..]).unwrap_err().to_string();
    assert!(
        msg.contains("two-level tree") && msg.contains("wide tree"),
        "{msg}"
    );
    let mut f = file.clone();
    put_u32(&mut f, 8, VERSION + 1);
    assert_eq!(
        Tree::read_from(&reseal(f)[..]),
        Err(LoadError::UnsupportedVersion { found: VERSION + 1 })
    );
    assert_eq!(Tree::read_from(&b"BVHRTREX"[..]), Err(LoadError::BadMagic));
}

/// A small file: every truncation fails, at every section boundary as `Truncated`, and
/// every bit flip fails; a flip in the table or inside a nested part (not its length) as
/// damage. Re-sealed, flips reach the structural checks, and a tree that still loads answers
/// as brute force (the fuzz harness's oracle).
#[test]
fn truncated_and_bit_flipped_files_never_panic() {
    let meshes: Vec<Vec<Triangle>> = vec![meshes()[0][..6].to_vec(), meshes()[1][..3].to_vec()];
    let instances = placements(4, 2, &mut Rng(6));
    let tree = wide_two_level(&meshes, &instances, BuilderKind::BinnedSah);
    let file = save(&tree, &meshes, &instances);
    let layout = Layout::of(&file);
    for len in layout.boundaries() {
        for l in [len.saturating_sub(1), len, len + 1] {
            if l >= file.len() {
                continue;
            }
            let e = Tree::read_from(&file[..l]).unwrap_err();
            assert!(
                matches!(e, LoadError::Truncated { .. } | LoadError::BadMagic),
                "length {l}: {e}"
            );
        }
    }
    let mut rng = Rng(1);
    for _ in 0..300 {
        let l = rng.below(file.len());
        assert!(Tree::read_from(&file[..l]).is_err(), "length {l}");
    }
    let mut longer = file.clone();
    longer.push(0);
    assert_eq!(
        Tree::read_from(&longer[..]),
        Err(LoadError::TrailingBytes { extra: 1 })
    );
    let prefixes: Vec<usize> = layout.parts.iter().map(|p| p.0).collect();
    for bit in 0..file.len() * 8 {
        let at = bit / 8;
        let mut f = file.clone();
        f[at] ^= 1 << (bit % 8);
        let e = Tree::read_from(&f[..]).unwrap_err();
        let in_prefix = prefixes.iter().any(|&p| (p..p + 8).contains(&at));
        if at >= layout.table && !in_prefix {
            assert!(
                matches!(e, LoadError::ChecksumMismatch { .. }),
                "bit {bit}: {e}"
            );
        }
        if bit % 7 == 0 {
            load_two_level_bytes(&f);
        }
    }
}

/// A tree file of `meshes`, `instances`, written without names (a fixed header length).
fn bare(meshes: &[Vec<Triangle>], instances: &[Instance]) -> (Tree, Vec<u8>) {
    let tree = wide_two_level(meshes, instances, BuilderKind::BinnedSah);
    let mut f = Vec::new();
    tree.write_to(&mut f).unwrap();
    (tree, f)
}

#[test]
fn oversized_counts_are_refused_before_allocating() {
    let meshes = meshes();
    let instances = placements(6, 2, &mut Rng(9));
    let (_, file) = bare(&meshes, &instances);
    let layout = Layout::of(&file);
    let patched = |at: usize, x: u64| {
        let mut f = file.clone();
        put_u64(&mut f, at, x);
        Tree::read_from(&reseal(f)[..])
    };
    for count in [u64::from(u32::MAX) - 2, 1 << 40] {
        let e = patched(layout.header + 8, count).unwrap_err();
        assert!(
            matches!(
                e,
                LoadError::Truncated { .. }
                    | LoadError::BadHeader {
                        field: "instance count",
                        ..
                    }
            ),
            "{count}: {e}"
        );
    }
    for count in [1 << 31, u64::MAX] {
        let e = patched(layout.header, count).unwrap_err();
        assert!(
            matches!(e, LoadError::Truncated { .. } | LoadError::BadHeader { .. }),
            "{e}"
        );
    }
    for &(at, _) in &layout.parts {
        for len in [u64::MAX, 1 << 33, 0] {
            assert!(patched(at, len).is_err(), "part at {at}, length {len}");
        }
    }
    // One BLAS fewer: the last part is left over.
    assert!(matches!(
        patched(layout.header, 1),
        Err(LoadError::TrailingBytes { .. })
    ));
    // The flattened count in the header must be the instances'.
    let e = patched(layout.header - 16, 3).unwrap_err();
    assert!(
        matches!(
            e,
            LoadError::BadHeader {
                field: "primitive count",
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn bad_instances_are_named() {
    let meshes = meshes();
    let instances = placements(8, 2, &mut Rng(12));
    let (_, file) = bare(&meshes, &instances);
    let layout = Layout::of(&file);
    let entry = |i: usize| layout.table + 52 * i;
    let with = |change: &dyn Fn(&mut Vec<u8>)| {
        let mut f = file.clone();
        change(&mut f);
        Tree::read_from(&reseal(f)[..])
    };
    let bad = |r: Result<Tree, LoadError>| match r {
        Err(LoadError::BadInstance { instance, reason }) => (instance, reason),
        r => panic!("{r:?}"),
    };
    let (i, why) = bad(with(&|f| put_u32(f, entry(3), 2)));
    assert_eq!(i, 3);
    assert!(why.contains("BLAS 2 of 2"), "{why}");
    // A singular linear part: its first column zero.
    let (i, why) = bad(with(&|f| {
        for k in 0..3 {
            put_u32(f, entry(5) + 4 + 4 * k, 0);
        }
    }));
    assert_eq!(i, 5);
    assert!(why.contains("singular"), "{why}");
    let (i, _) = bad(with(&|f| {
        put_u32(f, entry(1) + 4 + 4 * 10, f32::NAN.to_bits())
    }));
    assert_eq!(i, 1);
    let (i, _) = bad(with(&|f| put_u32(f, entry(6) + 4, f32::INFINITY.to_bits())));
    assert_eq!(i, 6);
    // A moved instance with the TLAS left as it was: outside its top-level box.
    let (i, why) = bad(with(&|f| {
        put_u32(f, entry(4) + 4 + 4 * 9, 1000f32.to_bits());
    }));
    assert_eq!(i, 4);
    assert!(why.contains("outside"), "{why}");
}

/// A TLAS box shrunk so that it no longer contains an instance below it — at a leaf and at
/// the root — is refused naming that instance; damage inside the nested file names it.
#[test]
fn a_tlas_box_that_leaves_out_an_instance_is_refused() {
    let meshes = meshes();
    let instances = placements(20, 2, &mut Rng(21));
    let (tree, file) = bare(&meshes, &instances);
    let layout = Layout::of(&file);
    let nodes = tree.tlas().nodes();
    let leaf = nodes.iter().position(|n| n.is_leaf).unwrap();
    let inside = tree.tlas().leaf_prims(&nodes[leaf]).to_vec();
    for (n, expect) in [(leaf, Some(inside)), (0, None)] {
        let (at, nested) = tlas_box_at(&file, &layout, n);
        let mut f = file.clone();
        // Raise min.x to the middle of the box.
        let bv = nodes[n].bv;
        put_u32(&mut f, at, ((bv.min.x + bv.max.x) / 2.0).to_bits());
        let end = nested.end - 8;
        let sum = checksum_for_fuzzing(&f[nested.start..end]);
        f[end..nested.end].copy_from_slice(&sum.to_le_bytes());
        match Tree::read_from(&reseal(f)[..]) {
            Err(LoadError::BadInstance { instance, reason }) => {
                assert!(reason.contains(&format!("node {n}")), "{reason}");
                if let Some(inside) = expect {
                    assert!(inside.contains(&(instance as u32)), "{instance}");
                }
                let w = tree.world_bounds(instance as usize);
                assert!(w.min.x < (bv.min.x + bv.max.x) / 2.0);
            }
            r => panic!("node {n}: {r:?}"),
        }
    }
    // Damage inside a nested file, the outer checksum re-sealed: its own checksum names it.
    let (at, len) = layout.parts[2];
    let mut f = file.clone();
    f[at + 8 + len / 2] ^= 4;
    match Tree::read_from(&reseal(f)[..]) {
        Err(LoadError::InBlas { blas: 1, error }) => {
            assert!(
                matches!(*error, LoadError::ChecksumMismatch { .. }),
                "{error}"
            )
        }
        r => panic!("{r:?}"),
    }
    let mut f = file.clone();
    let (at, _) = layout.parts[0];
    f[at + 8 + 9] ^= 1;
    assert!(matches!(
        Tree::read_from(&reseal(f)[..]),
        Err(LoadError::InTlas(_))
    ));
}

/// The fuzz seeds load (so the format has not drifted from them) and the hostile regression
/// inputs beside them are what the deterministic mutations below make of the first seed;
/// with `BVHRENDER_WRITE_SEEDS=1` they are written afresh.
#[test]
fn fuzz_seeds_are_current() {
    let m: Vec<Vec<Triangle>> = vec![meshes()[0][..8].to_vec(), meshes()[1][..4].to_vec()];
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    let mixed = placements(6, 2, &mut Rng(31));
    let tree = wide_two_level(&m, &mixed, BuilderKind::BinnedSah);
    files.push(("seed-mixed".into(), save(&tree, &m, &mixed)));
    let one = placements(5, 1, &mut Rng(32));
    let tree = wide_two_level(&m[..1], &one, BuilderKind::Sah);
    let mut f = Vec::new();
    tree.write_to(&mut f).unwrap();
    files.push(("seed-one-mesh-bare".into(), f));
    let tree = wide_two_level(&m, &[], BuilderKind::BinnedSah);
    files.push(("seed-no-instances".into(), save(&tree, &m, &[])));
    // Hostile inputs: deterministic mutations of the first seed, re-sealed so they reach the
    // structural checks (the fuzz target was not run here; these stand in for its corpus).
    let seed = files[0].1.clone();
    let layout = Layout::of(&seed);
    let mut rng = Rng(99);
    let mut hostile = |name: &str, change: &dyn Fn(&mut Vec<u8>)| {
        let mut f = seed.clone();
        change(&mut f);
        files.push((format!("hostile-{name}"), reseal(f)));
    };
    hostile("blas-index", &|f| put_u32(f, layout.table + 52, 7));
    hostile("singular", &|f| {
        for k in 0..3 {
            put_u32(f, layout.table + 4 + 4 * k, 0);
        }
    });
    hostile("nan-transform", &|f| {
        put_u32(f, layout.table + 52 * 2 + 8, f32::NAN.to_bits())
    });
    hostile("moved-outside-tlas", &|f| {
        put_u32(f, layout.table + 52 * 3 + 4 + 36, 500f32.to_bits())
    });
    hostile("huge-instance-count", &|f| {
        put_u64(f, layout.header + 8, u64::from(u32::MAX) - 2)
    });
    hostile("huge-part-length", &|f| {
        put_u64(f, layout.parts[1].0, 1 << 62)
    });
    hostile("no-blases", &|f| put_u64(f, layout.header, 0));
    for k in 0..4 {
        let flips: Vec<usize> = (0..8).map(|_| rng.below(seed.len() - 8)).collect();
        hostile(&format!("flips-{k}"), &|f| {
            for &at in &flips {
                f[at] ^= 1 << (at % 8);
            }
        });
    }
    for (name, file) in &files {
        assert_fuzz_seed("load_two_level", name, file);
        let loaded = Tree::read_from(&file[..]);
        if !name.starts_with("hostile-flips") {
            assert_eq!(
                loaded.is_ok(),
                name.starts_with("seed-"),
                "{name}: {loaded:?}"
            );
        }
        load_two_level_bytes(file);
    }
}
