//! Saved wide trees (issue #16): the round trip for every width and builder, checked against
//! the built tree and brute force, and hostile files — truncated at every length, every bit
//! flipped (as damaged, and re-sealed so the structural checks are reached), wrong version,
//! layout, width, scene and counts, and broken structure — each rejected with its own error,
//! never a panic.

mod common;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::io::{LoadError, Provenance, VERSION};
use bvhrender::bvh::volume::Aabb;
use bvhrender::bvh::wide::{NodeWidth, WideBuilder, WideBvh, WideParams};
use bvhrender::bvh::Bvh;
use bvhrender::fuzzing::{check_wide_against_brute, load_wide_bytes};
use bvhrender::geometry::{Ray, Shape, Triangle};
use common::tree_file::{assert_fuzz_seed, reseal};
use common::{key, rays_at, scaled_scene, triangle_soup, Rng};
use glam::Vec3;

/// The default parameters the trees here are built with.
const FAST: WideParams = WideParams::fast_build();

/// Counts the bytes each thread has allocated and not freed, and their peak, so that a test
/// can bound what one call allocates (other tests' threads do not disturb it).
struct Counting;

thread_local! {
    static LIVE: std::cell::Cell<isize> = const { std::cell::Cell::new(0) };
    static PEAK: std::cell::Cell<isize> = const { std::cell::Cell::new(0) };
}

// SAFETY: every call is forwarded to `System` unchanged; the counters are plain thread-local
// cells of `const` initialisation, which allocate nothing.
unsafe impl std::alloc::GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        let _ = LIVE.try_with(|l| {
            l.set(l.get() + layout.size() as isize);
            let _ = PEAK.try_with(|p| p.set(p.get().max(l.get())));
        });
        // SAFETY: the caller's contract for `alloc`, passed on.
        unsafe { std::alloc::System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        let _ = LIVE.try_with(|l| l.set(l.get() - layout.size() as isize));
        // SAFETY: the caller's contract for `dealloc`, passed on.
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// The most bytes `f` had allocated at once on this thread, beyond what was live before.
fn peak_allocation<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let before = LIVE.with(|l| l.get());
    PEAK.with(|p| p.set(before));
    let out = f();
    (out, (PEAK.with(|p| p.get()) - before).max(0) as usize)
}

fn soup(n: usize) -> Vec<Triangle> {
    triangle_soup(n, &mut Rng(77))
}

fn save(wide: &WideBvh, tris: &[Triangle]) -> Vec<u8> {
    let mut out = Vec::new();
    let p = Provenance::new(tris).built_by(BuilderKind::BinnedSah, &FAST.build_params);
    wide.write_with_provenance(&mut out, &p).unwrap();
    out
}

fn assert_same_answers(a: &WideBvh, b: &WideBvh, rays: &[Ray]) {
    for r in rays {
        assert_eq!(key(a.closest_hit(r)), key(b.closest_hit(r)), "{r:?}");
        assert_eq!(a.closest_hit(r), b.closest_hit(r), "{r:?}");
        assert_eq!(a.any_hit(r), b.any_hit(r), "{r:?}");
    }
}

fn widths() -> Vec<NodeWidth> {
    let mut w = vec![NodeWidth::Four];
    if NodeWidth::eight_available() {
        w.push(NodeWidth::Eight);
    } else {
        eprintln!("wide_io: no AVX2 here, the 8-wide round trips are skipped");
    }
    w
}

/// Every wide builder, and every generic builder's tree compiled, in every width this CPU
/// runs: the loaded tree equals the saved one field for field and answers the same, bit for
/// bit, as brute force does.
#[test]
fn round_trip_every_builder_and_width() {
    let tris = soup(300);
    let rays = rays_at(&tris, 200, &mut Rng(5));
    for width in widths() {
        let mut trees: Vec<(String, WideBvh)> = Vec::new();
        for b in WideBuilder::ALL {
            let wide = WideBvh::new(&tris, &FAST.with_builder(b).with_width(width)).unwrap();
            trees.push((b.name().into(), wide));
        }
        for b in BuilderKind::ALL {
            let bvh = Bvh::<Aabb>::build(&tris, b, &BuildParams::new()).unwrap();
            trees.push((
                format!("{b} compiled"),
                WideBvh::compile(bvh, &tris, &FAST.with_width(width)).unwrap(),
            ));
        }
        // Leaves too large for one code: split under an extra node.
        let big = BuildParams {
            intersection_cost: 1e-4,
            ..BuildParams::new().with_max_leaf_size(300)
        };
        let bvh = Bvh::<Aabb>::build(&tris, BuilderKind::BinnedSah, &big).unwrap();
        trees.push((
            "big leaves".into(),
            WideBvh::compile(bvh, &tris, &FAST.with_width(width)).unwrap(),
        ));
        for n in [0, 1, 3, 17] {
            let few = &tris[..n];
            let wide = WideBvh::new(few, &FAST.with_width(width)).unwrap();
            trees.push((format!("{n} triangles"), wide));
        }
        for (name, wide) in &trees {
            let file = save(wide, &tris[..wide.prim_count()]);
            let back = WideBvh::read_for(&file[..], &tris[..wide.prim_count()])
                .unwrap_or_else(|e| panic!("{name} {width:?}: {e}"));
            assert_eq!(&back, wide, "{name} {width:?}");
            assert_same_answers(wide, &back, &rays);
            check_wide_against_brute(&back);
            let mut again = Vec::new();
            back.write_with_provenance(
                &mut again,
                &Provenance::new(&tris[..wide.prim_count()])
                    .built_by(BuilderKind::BinnedSah, &FAST.build_params),
            )
            .unwrap();
            assert!(again == file, "{name}: a second save differs");
        }
    }
}

#[test]
fn the_provenance_and_the_scene_are_checked() {
    let tris = soup(40);
    let wide = WideBvh::new(&tris, &FAST).unwrap();
    let file = save(&wide, &tris);
    let (_, p) = WideBvh::read_with_provenance(&file[..]).unwrap();
    assert_eq!(p.builder, Some(BuilderKind::BinnedSah));
    assert_eq!(p.params, Some(FAST.build_params));
    assert_eq!(p.prim_count, 40);
    let moved: Vec<Triangle> = tris
        .iter()
        .map(|t| Triangle {
            v: t.v.map(|v| v + Vec3::X * 1e-3),
        })
        .collect();
    assert!(matches!(
        WideBvh::read_for(&file[..], &moved),
        Err(LoadError::WrongScene { .. })
    ));
    assert_eq!(
        WideBvh::read_for(&file[..], &tris[..39]),
        Err(LoadError::WrongPrimCount {
            file: 40,
            given: 39
        })
    );
    // Without a recorded hash only the count can be checked.
    let mut bare = Vec::new();
    wide.write_to(&mut bare).unwrap();
    assert_eq!(WideBvh::read_for(&bare[..], &moved).unwrap(), wide);
}

#[test]
fn other_layouts_versions_and_widths_are_refused() {
    let tris = soup(40);
    let wide = WideBvh::new(&tris, &FAST.with_width(NodeWidth::Four)).unwrap();
    let file = save(&wide, &tris);
    let generic = Bvh::<Aabb>::build(&tris, BuilderKind::BinnedSah, &BuildParams::new()).unwrap();
    let mut generic_file = Vec::new();
    generic.write_to(&mut generic_file).unwrap();
    assert_eq!(
        WideBvh::read_from(&generic_file[..]),
        Err(LoadError::WrongLayout {
            found: 1,
            expected: 2
        })
    );
    assert_eq!(
        Bvh::<Aabb>::read_from(&file[..]),
        Err(LoadError::WrongLayout {
            found: 2,
            expected: 1
        })
    );
    assert!(matches!(
        Bvh::<bvhrender::bvh::volume::Sphere>::read_from(&file[..]),
        Err(LoadError::WrongLayout { .. })
    ));
    let mut v = file.clone();
    v[8..12].copy_from_slice(&(VERSION + 1).to_le_bytes());
    assert_eq!(
        WideBvh::read_from(&v[..]),
        Err(LoadError::UnsupportedVersion { found: VERSION + 1 })
    );
    let at = Offsets::of(&wide, &file);
    for w in [0u32, 5, 16] {
        let mut f = file.clone();
        f[at.width..at.width + 4].copy_from_slice(&w.to_le_bytes());
        assert_eq!(
            WideBvh::read_from(&reseal(f)[..]),
            Err(LoadError::UnsupportedWidth { found: w })
        );
    }
    if !NodeWidth::eight_available() {
        let mut f = file.clone();
        f[at.width..at.width + 4].copy_from_slice(&8u32.to_le_bytes());
        assert_eq!(
            WideBvh::read_from(&reseal(f)[..]),
            Err(LoadError::UnsupportedWidth { found: 8 })
        );
    }
    let msg = LoadError::UnsupportedWidth { found: 8 }.to_string();
    assert!(msg.contains("8-wide") && msg.contains("AVX2"), "{msg}");
}

/// Where the fields of a saved wide tree are (the header's length depends on the names).
struct Offsets {
    width: usize,
    depth: usize,
    counts: usize,
    nodes: usize,
    node_size: usize,
    blocks: usize,
}

impl Offsets {
    fn of(wide: &WideBvh, file: &[u8]) -> Self {
        let node_size = 32 * wide.arity();
        let blocks = file.len() - 8 - wide.blocks().len() * 160;
        let nodes = blocks - wide.node_count() * node_size;
        Self {
            width: nodes - 48,
            depth: nodes - 44,
            counts: nodes - 40,
            nodes,
            node_size,
            blocks,
        }
    }
    /// Byte offset of a node's bound `plane`, lane `k`; `plane` 6 is the codes, 7 the orders.
    fn node(&self, i: usize, plane: usize, k: usize) -> usize {
        self.nodes + i * self.node_size + 4 * (self.node_size / 32 * plane + k)
    }
}

fn put(f: &mut [u8], at: usize, x: u32) {
    f[at..at + 4].copy_from_slice(&x.to_le_bytes());
}

fn get(f: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(f[at..at + 4].try_into().unwrap())
}

#[test]
fn damaged_files_are_refused_with_their_own_error() {
    let tris = soup(60);
    for width in widths() {
        let wide = WideBvh::new(&tris, &FAST.with_width(width)).unwrap();
        assert!(
            wide.node_count() >= 2,
            "the test needs inner nodes below the root"
        );
        let file = save(&wide, &tris);
        let at = Offsets::of(&wide, &file);
        // Both readers, which must fail alike: the streamed one checks each section once it
        // is in, the sized one each piece as it arrives.
        let load = |f: Vec<u8>| {
            let f = reseal(f);
            let streamed = WideBvh::read_from(&f[..]);
            let sized = WideBvh::read_sized(&f[..], f.len() as u64);
            let kind = |r: &Result<WideBvh, LoadError>| {
                r.as_ref().map(|_| ()).map_err(std::mem::discriminant)
            };
            assert_eq!(
                kind(&streamed),
                kind(&sized),
                "{streamed:?} against {sized:?}"
            );
            streamed
        };
        let node_err = |r: Result<WideBvh, LoadError>, what: &str| match r {
            Err(
                LoadError::BadNode { .. } | LoadError::InvalidTree(_) | LoadError::BadHeader { .. },
            ) => {}
            other => panic!("{what}: {other:?}"),
        };
        // Oversized counts never allocate far past the file: beyond the codes' limits they fail
        // at once, within them at the file's end.
        for (k, n) in [
            (0, u64::MAX / 2),
            (1, 1 << 40),
            (0, wide.node_count() as u64 + 1),
        ] {
            let mut f = file.clone();
            let o = at.counts + 8 * k;
            f[o..o + 8].copy_from_slice(&n.to_le_bytes());
            assert!(
                matches!(
                    load(f),
                    Err(LoadError::Truncated { .. } | LoadError::BadHeader { .. })
                ),
                "count {k} = {n}"
            );
        }
        // A small file claiming the most triangle blocks (and primitives) a leaf code can name:
        // refused at the end of its bytes, having allocated about what the bytes hold — not
        // the checks' state for 2²⁶ blocks, which is allocated only once they are all in.
        let mut f = file.clone();
        let huge = 1u64 << 26;
        f[at.counts + 8..at.counts + 16].copy_from_slice(&huge.to_le_bytes());
        f[at.width - 16..at.width - 8].copy_from_slice(&huge.to_le_bytes());
        let f = reseal(f);
        let (streamed, bytes) = peak_allocation(|| WideBvh::read_from(&f[..]));
        assert!(
            matches!(streamed, Err(LoadError::Truncated { .. })),
            "{streamed:?}"
        );
        assert!(
            bytes < 4 << 20,
            "a {} byte file allocated {bytes} bytes",
            f.len()
        );
        let n = f.len() as u64;
        let (sized, bytes) = peak_allocation(|| WideBvh::read_sized(&f[..], n));
        assert!(
            matches!(sized, Err(LoadError::Truncated { .. })),
            "{sized:?}"
        );
        assert!(bytes < 64 << 10, "the sized reader allocated {bytes} bytes");
        let mut f = file.clone();
        f[at.counts + 16..at.counts + 24].copy_from_slice(&1u64.to_le_bytes());
        assert!(
            matches!(load(f), Err(LoadError::Truncated { .. })),
            "a sphere block the file does not hold"
        );
        let mut f = file.clone();
        put(&mut f, at.depth, wide.depth() as u32 + 1);
        node_err(load(f), "depth");
        // The root's first child: out of range, the root itself (an empty slot with a box),
        // another node's child (a second parent).
        let first_inner = (0..wide.arity())
            .map(|k| get(&file, at.node(0, 6, k)))
            .position(|c| c != 0 && c & 1 << 31 == 0)
            .expect("an inner child of the root");
        let code_at = at.node(0, 6, first_inner);
        for (code, what) in [
            (wide.node_count() as u32, "child out of range"),
            (0, "empty slot with a box"),
            (
                (1u32 << 31) | wide.blocks().len() as u32,
                "blocks out of range",
            ),
        ] {
            let mut f = file.clone();
            put(&mut f, code_at, code);
            node_err(load(f), what);
        }
        let child = get(&file, code_at) as usize;
        let mut f = file.clone();
        put(&mut f, at.node(child, 6, 0), child as u32);
        node_err(load(f), "a cycle");
        // Orders that are no permutation.
        let mut f = file.clone();
        put(&mut f, at.node(0, 7, 0), get(&file, at.node(0, 7, 1)));
        node_err(load(f), "order");
        let mut f = file.clone();
        put(
            &mut f,
            at.node(0, 7, 0),
            get(&file, at.node(0, 7, 0)) | 1 << 30,
        );
        node_err(load(f), "order bits");
        // A NaN bound, and a box that no longer holds what is below it.
        let mut f = file.clone();
        put(&mut f, at.node(0, 0, first_inner), f32::NAN.to_bits());
        node_err(load(f), "NaN");
        let mut f = file.clone();
        put(&mut f, at.node(child, 1, 0), f32::NEG_INFINITY.to_bits());
        node_err(load(f), "inverted box");
        let mut f = file.clone();
        let min_x = f32::from_bits(get(&file, at.node(child, 0, 0)));
        put(&mut f, at.node(child, 0, 0), (min_x - 100.0).to_bits());
        node_err(load(f), "child box outside its slot");
        // Blocks: a primitive out of range, twice, a moved or non-finite vertex, a padding
        // lane that differs from lane 0.
        for (lane_word, value, what) in [
            (36, 60, "primitive out of range"),
            (37, 99, "primitive out of range"),
            (0, f32::INFINITY.to_bits(), "infinite vertex"),
            (0, 1e9f32.to_bits(), "vertex outside its leaf"),
        ] {
            let mut f = file.clone();
            put(&mut f, at.blocks + 4 * lane_word, value);
            node_err(load(f), what);
        }
        let mut f = file.clone();
        let p0 = get(&file, at.blocks + 4 * 36);
        put(&mut f, at.blocks + 160 + 4 * 36, p0);
        node_err(load(f), "a primitive in two blocks");
        // The file itself unchanged still loads.
        assert_eq!(load(file.clone()).unwrap(), wide);
    }
}

#[test]
fn truncated_and_bit_flipped_files_never_panic() {
    let tris = soup(20);
    for width in widths() {
        let wide = WideBvh::new(
            &tris,
            &FAST.with_builder(WideBuilder::Sweep).with_width(width),
        )
        .unwrap();
        let file = save(&wide, &tris);
        for len in 0..file.len() {
            assert!(WideBvh::read_from(&file[..len]).is_err(), "length {len}");
            let short = &file[..len];
            assert!(
                WideBvh::read_sized(short, len as u64).is_err(),
                "length {len}"
            );
            // A length that says more or less than the input holds.
            assert!(
                WideBvh::read_sized(short, file.len() as u64).is_err(),
                "length {len}"
            );
            assert!(
                WideBvh::read_sized(&file[..], len as u64).is_err(),
                "length {len}"
            );
        }
        let mut longer = file.clone();
        longer.push(0);
        assert!(WideBvh::read_from(&longer[..]).is_err());
        let n = longer.len() as u64;
        assert_eq!(
            WideBvh::read_sized(&longer[..], n),
            Err(LoadError::TrailingBytes { extra: 1 })
        );
        assert_eq!(
            WideBvh::read_sized(&file[..], file.len() as u64).unwrap(),
            wide
        );
        for bit in 0..file.len() * 8 {
            let mut f = file.clone();
            f[bit / 8] ^= 1 << (bit % 8);
            assert!(WideBvh::read_from(&f[..]).is_err(), "bit {bit}");
            // Re-sealed, the flip reaches the structural checks: a tree that still loads
            // must answer as brute force over its own triangles.
            load_wide_bytes(&f);
        }
    }
}

/// The fuzz seeds load (so the format has not drifted from them); with
/// `BVHRENDER_WRITE_SEEDS=1` they are written afresh.
#[test]
fn fuzz_seeds_are_current() {
    let tris = soup(24);
    let mut seeds: Vec<(String, WideBvh)> = vec![
        (
            "seed-w4-binned".into(),
            WideBvh::new(&tris, &FAST.with_width(NodeWidth::Four)).unwrap(),
        ),
        (
            "seed-w4-one".into(),
            WideBvh::new(&tris[..1], &FAST.with_width(NodeWidth::Four)).unwrap(),
        ),
        (
            "seed-w4-empty".into(),
            WideBvh::new(&tris[..0], &FAST.with_width(NodeWidth::Four)).unwrap(),
        ),
    ];
    let big = BuildParams {
        intersection_cost: 1e-4,
        ..BuildParams::new().with_max_leaf_size(100)
    };
    let bvh = Bvh::<Aabb>::build(&tris, BuilderKind::BinnedSah, &big).unwrap();
    seeds.push((
        "seed-w4-split-leaf".into(),
        WideBvh::compile(bvh, &tris, &FAST.with_width(NodeWidth::Four)).unwrap(),
    ));
    if NodeWidth::eight_available() {
        seeds.push((
            "seed-w8-sweep".into(),
            WideBvh::new(
                &tris,
                &FAST
                    .with_builder(WideBuilder::Sweep)
                    .with_width(NodeWidth::Eight),
            )
            .unwrap(),
        ));
    }
    let shapes = mixed_scene(30);
    let mixed = WideBvh::new(&shapes, &FAST.with_width(NodeWidth::Four)).unwrap();
    let mut files: Vec<(String, Vec<u8>)> = seeds
        .iter()
        .map(|(name, wide)| (name.clone(), save(wide, &tris[..wide.prim_count()])))
        .collect();
    files.push(("seed-w4-mixed".into(), save_shapes(&mixed, &shapes)));
    for (name, file) in &files {
        assert_fuzz_seed("load_wide", name, file);
    }
}

/// The shared bunny: the tree the renderer builds survives the round trip.
#[test]
fn the_bunny_round_trips() {
    let Some(dir) = common::shared_dir("wide_io bunny") else {
        return;
    };
    let scene = bvhrender::scene::load(&dir.join("meshes/cgal-bunny00.obj")).unwrap();
    let tris = scene.triangles();
    let wide = WideBvh::new(&tris, &FAST).unwrap();
    let file = save(&wide, &tris);
    let back = WideBvh::read_for(&file[..], &tris).unwrap();
    assert_eq!(back, wide);
    assert_same_answers(&wide, &back, &rays_at(&tris, 2000, &mut Rng(9)));
}

fn mixed_scene(n: usize) -> Vec<Shape> {
    scaled_scene(&mut Rng(13), 4.0, Vec3::new(0.5, -1.0, 2.0), n)
}

fn save_shapes(wide: &WideBvh, shapes: &[Shape]) -> Vec<u8> {
    let mut out = Vec::new();
    let p = Provenance::new(shapes).built_by(BuilderKind::BinnedSah, &FAST.build_params);
    wide.write_with_provenance(&mut out, &p).unwrap();
    out
}

/// Mixed leaves (issue #19): spheres, cones and triangles in one tree survive the round trip
/// for every builder and width, and answer as brute force over the shapes.
#[test]
fn mixed_trees_round_trip() {
    for n in [1, 2, 7, 300] {
        let shapes = mixed_scene(n);
        let rays = rays_at(&shapes, 200, &mut Rng(3));
        for width in widths() {
            for b in WideBuilder::ALL {
                let wide = WideBvh::new(&shapes, &FAST.with_builder(b).with_width(width)).unwrap();
                assert_eq!(wide.sphere_blocks().is_empty(), n < 2, "{n}");
                assert_eq!(wide.cone_blocks().is_empty(), n < 3, "{n}");
                let file = save_shapes(&wide, &shapes);
                let back = WideBvh::read_for(&file[..], &shapes)
                    .unwrap_or_else(|e| panic!("{n} shapes, {b} {width:?}: {e}"));
                assert_eq!(back, wide, "{n} shapes, {b} {width:?}");
                assert_same_answers(&wide, &back, &rays);
                check_wide_against_brute(&back);
                assert_eq!(bvhrender::fuzzing::wide_shapes(&back), shapes);
            }
        }
    }
}

#[test]
fn damaged_mixed_leaves_are_refused() {
    let shapes = mixed_scene(60);
    let wide = WideBvh::new(&shapes, &FAST).unwrap();
    let file = save_shapes(&wide, &shapes);
    let (s, c, m) = (
        wide.sphere_blocks().len(),
        wide.cone_blocks().len(),
        file.len() - 8,
    );
    assert!(s > 0 && c > 0);
    let leaves = m - 24 * mixed_leaf_count(&wide, &file);
    let cones = leaves - 144 * c;
    let spheres = cones - 80 * s;
    let load = |f: Vec<u8>| WideBvh::read_from(&reseal(f)[..]);
    let bad = |r: Result<WideBvh, LoadError>, what: &str| match r {
        Err(LoadError::BadNode { .. } | LoadError::InvalidTree(_)) => {}
        other => panic!("{what}: {other:?}"),
    };
    for (at, value, what) in [
        (
            leaves + 4,
            wide.blocks().len() as u32 + 1,
            "triangle range past the blocks",
        ),
        (leaves + 8, 1, "inverted sphere range"),
        (leaves + 12, s as u32 + 1, "sphere range past the blocks"),
        (leaves + 20, c as u32 + 1, "cone range past the blocks"),
        (spheres + 4 * 12, (-1.0f32).to_bits(), "negative radius"),
        (spheres + 4 * 12, f32::NAN.to_bits(), "NaN radius"),
        (spheres, 1e9f32.to_bits(), "sphere outside its leaf"),
        (spheres + 4 * 16, 60, "sphere index out of range"),
        (cones + 4 * 3, (-1.0f32).to_bits(), "negative cone radius"),
        (cones, f32::INFINITY.to_bits(), "infinite cone"),
        (cones + 4 * 32, 61, "cone index out of range"),
    ] {
        let mut f = file.clone();
        if what == "inverted sphere range" {
            // start past the end
            let end = get(&file, leaves + 12);
            put(&mut f, leaves + 8, end + 1);
        } else {
            put(&mut f, at, value);
        }
        bad(load(f), what);
    }
    assert_eq!(load(file.clone()).unwrap(), wide);
}

/// The mixed leaf count a saved tree records (the last of the five section counts, just
/// before the nodes; the header's length follows from the names `save_shapes` records).
fn mixed_leaf_count(_wide: &WideBvh, file: &[u8]) -> usize {
    let header = 16 + 2 + 4 + 2 + BuilderKind::BinnedSah.name().len() + 4 + 56 + 16 + 48;
    u64::from_le_bytes(file[header - 8..header].try_into().unwrap()) as usize
}

/// A tree whose nodes are all valid and all reached once, but with a child stored before its
/// parent (two nodes' records swapped, every code renamed to match): traversal would cope,
/// `WideBvh::refit` (reverse node order) would not, so the loader refuses it.
#[test]
fn a_child_stored_before_its_parent_is_refused() {
    let tris = soup(3000);
    for width in widths() {
        let wide = WideBvh::new(&tris, &FAST.with_width(width)).unwrap();
        let file = save(&wide, &tris);
        let at = Offsets::of(&wide, &file);
        let inner = |f: &[u8], n: usize| -> Vec<usize> {
            (0..wide.arity())
                .map(|k| get(f, at.node(n, 6, k)))
                .filter(|&c| c != 0 && c & 1 << 31 == 0)
                .map(|c| c as usize)
                .collect()
        };
        // A child `c` of the root and a child `g` of `c` (so `c < g`).
        let Some((c, g)) = inner(&file, 0)
            .into_iter()
            .find_map(|c| inner(&file, c).first().map(|&g| (c, g)))
        else {
            panic!("{width:?}: the test needs three levels of inner nodes");
        };
        let mut f = file.clone();
        let record = |i: usize| at.node(i, 0, 0)..at.node(i, 0, 0) + at.node_size;
        let (rc, rg) = (record(c), record(g));
        let (bc, bg) = (file[rc.clone()].to_vec(), file[rg.clone()].to_vec());
        f[rc].copy_from_slice(&bg);
        f[rg].copy_from_slice(&bc);
        let rename = |x: usize| {
            if x == c {
                g
            } else if x == g {
                c
            } else {
                x
            }
        };
        for n in 0..wide.node_count() {
            for k in 0..wide.arity() {
                let code = get(&f, at.node(n, 6, k));
                if code != 0 && code & 1 << 31 == 0 {
                    put(&mut f, at.node(n, 6, k), rename(code as usize) as u32);
                }
            }
        }
        match WideBvh::read_from(&reseal(f)[..]) {
            Err(LoadError::BadNode { reason, .. }) => {
                // The loader checks nodes in storage order, so it meets either the child
                // before anything has named it, or the parent naming an earlier node.
                assert!(
                    reason.contains("before its parent") || reason.contains("after its parent"),
                    "{width:?}: {reason}"
                )
            }
            other => panic!("{width:?}: {other:?}"),
        }
    }
}
