//! Shared helpers for the integration tests: random scenes, rays, and the brute-force oracle.
#![allow(dead_code)]

pub mod cli;
pub mod gltf;
pub mod gltf_camera;
pub mod instances;
pub mod loaders;
pub mod query_scenes;
pub mod scaled_view;
pub mod subdivide;
pub mod torus;
pub mod tree_file;

use std::path::{Path, PathBuf};

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::io::StoredVolume;
use bvhrender::bvh::traverse::{BruteForce, Dfs, NoCount, Ordered, PriorityQueue, Traversal};
use bvhrender::bvh::volume::{Aabb, BoundingVolume, BvKind, Sphere};
use bvhrender::bvh::Bvh;
use bvhrender::geometry::{Cone, Hit, Primitive, Ray, Shape, SpherePrim, Triangle};
use bvhrender::render::camera::{auto_frame, Camera};
use bvhrender::scene::load;
use glam::Vec3;

/// A small deterministic generator (SplitMix64), so tests need no RNG crate.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.f32()
    }
    pub fn vec3(&mut self, lo: f32, hi: f32) -> Vec3 {
        Vec3::new(self.range(lo, hi), self.range(lo, hi), self.range(lo, hi))
    }
    /// Uniform in `0..n`.
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
    pub fn unit(&mut self) -> Vec3 {
        loop {
            let v = self.vec3(-1.0, 1.0);
            let l = v.length_squared();
            if l > 1e-4 && l <= 1.0 {
                return v / l.sqrt();
            }
        }
    }
}

/// The SPD scenes small enough to check every ray of a low-resolution view against brute force.
pub const SPD_SCENES: [&str; 10] = [
    "balls1", "balls2", "balls3", "balls4", "gears", "mount", "rings", "teapot", "tetra", "tree",
];

/// `../shared` beside the checkout, or `None` with a message saying the test is skipped.
pub fn shared_dir(test: &str) -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared");
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("{test}: skipped, {} is absent", dir.display());
        None
    }
}

/// Rays from random points aimed at random targets inside `bounds` (so most hit something).
pub fn rays_into(bounds: Aabb, n: usize, rng: &mut Rng) -> Vec<Ray> {
    let c = bounds.center();
    let r = bounds.extent().length().max(1e-3);
    (0..n)
        .map(|_| {
            let origin = c + rng.unit() * r * rng.range(0.0, 1.5);
            let target = bounds.min + bounds.extent() * Vec3::new(rng.f32(), rng.f32(), rng.f32());
            Ray::new(origin, (target - origin).normalize_or(Vec3::X))
        })
        .collect()
}

/// Rays of which half aim at random primitives' sample points (so small scenes get hits too)
/// and half at random points of the scene's box.
pub fn rays_at<P: Primitive>(prims: &[P], n: usize, rng: &mut Rng) -> Vec<Ray> {
    let bounds = prims.iter().fold(Aabb::EMPTY, |b, p| b.union(p.bounds()));
    let mut rays = rays_into(bounds, n - n / 2, rng);
    let c = bounds.center();
    let r = bounds.extent().length().max(1e-3);
    let mut points = Vec::new();
    for _ in 0..n / 2 {
        points.clear();
        prims[(rng.next_u64() % prims.len() as u64) as usize].sample_points(&mut points);
        let (a, b) = (
            points[0],
            points[(rng.next_u64() % points.len() as u64) as usize],
        );
        let target = a
            .lerp(b, rng.f32())
            .lerp(points[points.len() - 1], rng.f32() * 0.5);
        let origin = c + rng.unit() * r * rng.range(0.5, 1.5);
        rays.push(Ray::new(origin, (target - origin).normalize_or(Vec3::X)));
    }
    rays
}

/// A bumpy open grid of `n × n` quads (two triangles each, shared edges, not closed) over
/// `[−half, half]²`, at the height `z(x, y)`.
pub fn bumpy_grid(n: usize, half: f32, z: impl Fn(f32, f32) -> f32) -> Vec<Triangle> {
    let p = |i: usize, j: usize| {
        let (x, y) = (
            (i as f32 / n as f32 * 2.0 - 1.0) * half,
            (j as f32 / n as f32 * 2.0 - 1.0) * half,
        );
        Vec3::new(x, y, z(x, y))
    };
    let mut tris = Vec::new();
    for i in 0..n {
        for j in 0..n {
            tris.push(Triangle::new(p(i, j), p(i + 1, j), p(i + 1, j + 1)));
            tris.push(Triangle::new(p(i, j), p(i + 1, j + 1), p(i, j + 1)));
        }
    }
    tris
}

/// The hit as tests compare it: exact `t` bits and primitive.
pub fn key(h: Option<Hit>) -> Option<(u32, u32)> {
    h.map(|h| (h.t.to_bits(), h.prim))
}

/// The oracle's answers for `rays`: each closest hit's [`key`], and whether each ray is
/// occluded.
pub fn brute_force<P: Primitive>(
    prims: &[P],
    rays: &[Ray],
) -> (Vec<Option<(u32, u32)>>, Vec<bool>) {
    let expected = rays
        .iter()
        .map(|r| key(BruteForce::closest(prims, r, &mut NoCount)))
        .collect();
    let occluded = rays
        .iter()
        .map(|r| BruteForce::occluded(prims, r, &mut NoCount))
        .collect();
    (expected, occluded)
}

/// Asserts every builder × traversal agrees with brute force for one volume kind.
pub fn assert_agreement_for<V: BoundingVolume, P: Primitive>(
    prims: &[P],
    rays: &[Ray],
    params: &BuildParams,
    what: &str,
) {
    let (expected, occluded) = brute_force(prims, rays);
    // An agreement test on rays that all miss would prove nothing.
    assert!(
        expected.iter().any(Option::is_some),
        "{what}: no ray hits anything"
    );
    for builder in BuilderKind::ALL {
        let bvh = Bvh::<V>::build(prims, builder, params).expect("build");
        bvh.validate(prims.len()).expect("valid tree");
        check::<Dfs, V, P>(&bvh, prims, rays, &expected, &occluded, what, builder);
        check::<Ordered, V, P>(&bvh, prims, rays, &expected, &occluded, what, builder);
        check::<PriorityQueue, V, P>(&bvh, prims, rays, &expected, &occluded, what, builder);
    }
}

fn check<T: Traversal, V: BoundingVolume, P: Primitive>(
    bvh: &Bvh<V>,
    prims: &[P],
    rays: &[Ray],
    expected: &[Option<(u32, u32)>],
    occluded: &[bool],
    what: &str,
    builder: BuilderKind,
) {
    for (i, ray) in rays.iter().enumerate() {
        let got = key(T::closest_hit(bvh, prims, ray, &mut NoCount));
        assert_eq!(
            got,
            expected[i],
            "{what}: {builder} × {} × {}: ray {i} {ray:?}",
            T::NAME,
            V::NAME
        );
        let any = T::any_hit(bvh, prims, ray, &mut NoCount);
        assert_eq!(
            any,
            occluded[i],
            "{what}: any-hit {builder} × {} × {}: ray {i}",
            T::NAME,
            V::NAME
        );
    }
}

/// Agreement for every volume kind.
pub fn assert_agreement<P: Primitive>(prims: &[P], rays: &[Ray], params: &BuildParams, what: &str) {
    assert_agreement_for::<Aabb, P>(prims, rays, params, what);
    assert_agreement_for::<Sphere, P>(prims, rays, params, what);
}

/// For each primitive, the nodes from the root down to its leaf.
pub fn node_paths<V: BoundingVolume>(bvh: &Bvh<V>, prim_count: usize) -> Vec<Vec<usize>> {
    let mut out = vec![Vec::new(); prim_count];
    let mut stack = vec![(0usize, vec![0usize])];
    while let Some((i, path)) = stack.pop() {
        let node = &bvh.nodes()[i];
        if node.is_leaf {
            for &p in bvh.leaf_prims(node) {
                out[p as usize] = path.clone();
            }
        } else {
            for c in node.range() {
                let mut p = path.clone();
                p.push(c);
                stack.push((c, p));
            }
        }
    }
    out
}

/// The generalisation of `robustness.rs`'s check to any volume kind and any extra points:
/// enclosure — every sample point of a primitive, and every point `surface` adds for it (for
/// spheres and cones, points on the analytic surface), lies in every volume above it — and
/// conservativeness — a ray that hits a primitive at `t` gets, from every volume above it, an
/// interval that contains `t`. Trees are SAH-built with leaves of at most `leaf` primitives.
pub fn assert_enclosing_and_conservative_for<V: BoundingVolume, P: Primitive>(
    prims: &[P],
    rays: &[Ray],
    leaf: usize,
    surface: impl Fn(&P, &mut Vec<Vec3>),
) {
    let bvh = Bvh::<V>::build(
        prims,
        BuilderKind::Sah,
        &BuildParams::new().with_max_leaf_size(leaf),
    )
    .unwrap();
    let paths = node_paths(&bvh, prims.len());
    let mut points = Vec::new();
    for (i, p) in prims.iter().enumerate() {
        points.clear();
        p.sample_points(&mut points);
        surface(p, &mut points);
        for &n in &paths[i] {
            let bv = &bvh.nodes()[n].bv;
            for &q in &points {
                assert!(
                    bv.contains_point(q),
                    "{}: node {n} misses point {q} of primitive {i}: {bv:?}",
                    V::NAME
                );
            }
        }
    }
    for ray in rays {
        let cache = V::prepare_ray(ray);
        for (i, p) in prims.iter().enumerate() {
            let Some(hit) = p.intersect(ray) else {
                continue;
            };
            for &n in &paths[i] {
                let bv = &bvh.nodes()[n].bv;
                let interval = bv.ray_interval(ray, &cache, hit.t);
                let ok = interval.is_some_and(|iv| iv.near <= hit.t && hit.t <= iv.far);
                assert!(
                    ok,
                    "{}: node {n} rejects a ray hitting primitive {i} at t = {}: {interval:?}\n{ray:?}\n{bv:?}",
                    V::NAME,
                    hit.t
                );
            }
        }
    }
}

/// A soup of `n` random triangles of size 0.05–2 in a 20³ box.
pub fn triangle_soup(n: usize, rng: &mut Rng) -> Vec<bvhrender::geometry::Triangle> {
    (0..n)
        .map(|_| {
            let c = rng.vec3(-10.0, 10.0);
            let size = rng.range(0.05, 2.0);
            bvhrender::geometry::Triangle::new(
                c + rng.unit() * size,
                c + rng.unit() * size,
                c + rng.unit() * size,
            )
        })
        .collect()
}

/// Whether `builder` may exceed `arity` children per node: the insertion builders at arity 2
/// keep Goldsmith–Salmon's unbounded nodes (see `BuildParams::arity`).
pub fn may_exceed_arity(builder: BuilderKind, arity: usize) -> bool {
    arity <= 2
        && matches!(
            builder,
            BuilderKind::Insertion | BuilderKind::InsertionSorted | BuilderKind::InsertionShuffled
        )
}

/// The structural guarantees every builder gives: a valid tree, leaves within the leaf size,
/// inner nodes of at least 2 and at most `params.arity` children (but see
/// [`may_exceed_arity`]).
pub fn assert_structure<V: BoundingVolume>(
    bvh: &Bvh<V>,
    prim_count: usize,
    builder: BuilderKind,
    params: &BuildParams,
    what: &str,
) {
    let tag = format!("{what}: {builder} × {} × arity {}", V::NAME, params.arity);
    bvh.validate(prim_count)
        .unwrap_or_else(|e| panic!("{tag}: {e}"));
    for (i, node) in bvh.nodes().iter().enumerate() {
        if node.is_leaf {
            assert!(
                node.count as usize <= params.max_leaf_size,
                "{tag}: leaf {i} holds {} > {}",
                node.count,
                params.max_leaf_size
            );
        } else {
            assert!(node.count >= 2, "{tag}: inner node {i} has one child");
            assert!(
                node.count as usize <= params.arity || may_exceed_arity(builder, params.arity),
                "{tag}: inner node {i} has {} children",
                node.count
            );
        }
    }
}

/// Every builder × arity × traversal × volume kind (box and sphere) agrees with brute force,
/// and every tree has the structure [`assert_structure`] checks.
pub fn assert_agreement_with_params<P: Primitive>(
    prims: &[P],
    rays: &[Ray],
    params: &BuildParams,
    arities: &[usize],
    what: &str,
) {
    for &arity in arities {
        let p = params.with_arity(arity);
        assert_wide_agreement_for::<Aabb, P>(prims, rays, &p, what);
        assert_wide_agreement_for::<Sphere, P>(prims, rays, &p, what);
    }
}

fn assert_wide_agreement_for<V: BoundingVolume, P: Primitive>(
    prims: &[P],
    rays: &[Ray],
    params: &BuildParams,
    what: &str,
) {
    let (expected, occluded) = brute_force(prims, rays);
    let what = format!("{what} (arity {})", params.arity);
    for builder in BuilderKind::ALL {
        let bvh = Bvh::<V>::build(prims, builder, params).expect("build");
        assert_structure(&bvh, prims.len(), builder, params, &what);
        check::<Dfs, V, P>(&bvh, prims, rays, &expected, &occluded, &what, builder);
        check::<Ordered, V, P>(&bvh, prims, rays, &expected, &occluded, &what, builder);
        check::<PriorityQueue, V, P>(&bvh, prims, rays, &expected, &occluded, &what, builder);
    }
}

/// The magnitude tests' case: `prims` primitives of size `10^exp` ([`scaled_scene`]) around
/// the origin, or `10³` sizes away from it when `far`, and `rays` rays through them
/// ([`scene_rays`]).
pub fn scaled_case(
    exp: i32,
    far: bool,
    rng: &mut Rng,
    prims: usize,
    rays: usize,
) -> (Vec<Shape>, Vec<Ray>) {
    let scale = 10f32.powi(exp);
    let offset = if far {
        Vec3::new(3.0, -2.0, 1.5) * scale * 1.0e3
    } else {
        Vec3::ZERO
    };
    let scene = scaled_scene(rng, scale, offset, prims);
    let rays = scene_rays(rng, scale, offset, rays);
    (scene, rays)
}

/// `n` primitives (triangles, spheres and cones in turn) of size about `scale` around `offset`:
/// the same scene at any magnitude.
pub fn scaled_scene(rng: &mut Rng, scale: f32, offset: Vec3, n: usize) -> Vec<Shape> {
    (0..n)
        .map(|i| {
            let c = offset + rng.vec3(-1.0, 1.0) * scale;
            match i % 3 {
                0 => Shape::Triangle(Triangle::new(
                    c,
                    c + rng.unit() * 0.2 * scale,
                    c + rng.unit() * 0.2 * scale,
                )),
                1 => Shape::Sphere(SpherePrim::new(c, rng.range(0.0, 0.1) * scale)),
                _ => Shape::Cone(Cone::new(
                    c,
                    rng.range(0.0, 0.1) * scale,
                    c + rng.unit() * 0.3 * scale,
                    rng.range(0.0, 0.1) * scale,
                )),
            }
        })
        .collect()
}

/// Rays from about twice the scene's size away towards random points of it.
pub fn scene_rays(rng: &mut Rng, scale: f32, offset: Vec3, n: usize) -> Vec<Ray> {
    (0..n)
        .map(|_| {
            let o = offset + rng.unit() * 2.0 * scale;
            let target = offset + rng.vec3(-1.0, 1.0) * scale;
            Ray::new(o, target - o)
        })
        .collect()
}

/// For each direction — +z, +x and a hair off +z (zero and near-zero components) — a ray
/// from each of `origins`.
pub fn axis_rays(origins: &[Vec3]) -> Vec<Ray> {
    let dirs = [
        Vec3::Z,
        Vec3::X,
        Vec3::new(0.0, 0.0, 1.0) + Vec3::splat(1e-7),
    ];
    dirs.iter()
        .flat_map(|&d| origins.iter().map(move |&o| Ray::new(o, d)))
        .collect()
}

/// The box around `prims`.
pub fn bounds_of<P: Primitive>(prims: &[P]) -> Aabb {
    prims.iter().fold(Aabb::EMPTY, |b, p| b.union(p.bounds()))
}

/// A scene file's shapes, their box, and the primary rays of a `w × h` image of its own view
/// (or, where it has none, of a view framing the box), row by row.
pub fn scene_view(path: &Path, w: u32, h: u32) -> (Vec<Shape>, Aabb, Vec<Ray>) {
    let scene = load(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let bounds = bounds_of(&scene.shapes);
    let spec = match scene.camera {
        Some(spec) => spec,
        None => auto_frame(bounds, 45.0, (w, h)).expect("a finite scene frames"),
    };
    let camera = Camera::from_spec(&spec, (w, h)).expect("valid camera");
    let rays = (0..h)
        .flat_map(|y| (0..w).map(move |x| camera.ray(x, y)))
        .collect();
    (scene.shapes, bounds, rays)
}

/// `n` clusters of a sphere, a cone and a triangle at random centres in a 20³ box.
pub fn mixed_shapes(n: usize, rng: &mut Rng) -> Vec<Shape> {
    let mut shapes = Vec::new();
    for _ in 0..n {
        let c = rng.vec3(-10.0, 10.0);
        shapes.push(Shape::Sphere(SpherePrim::new(c, rng.range(0.0, 1.0))));
        let d = rng.unit() * rng.range(0.1, 3.0);
        shapes.push(Shape::Cone(Cone::new(
            c,
            rng.range(0.0, 0.7),
            c + d,
            rng.range(0.0, 0.7),
        )));
        shapes.push(Shape::Triangle(Triangle::new(
            c,
            c + rng.unit(),
            c + rng.unit(),
        )));
    }
    shapes
}

/// Something to do for every volume kind ([`each_kind`]).
pub trait ForEachKind {
    fn visit<V: StoredVolume + PartialEq>(&mut self);
}

/// Runs `f` for every kind of the library's table ([`BvKind::ALL`]), so a kind added there
/// is tested here.
pub fn each_kind(f: &mut impl ForEachKind) {
    each_kind_except(&[], f);
}

/// [`each_kind`] but the kinds in `skip`.
pub fn each_kind_except(skip: &[BvKind], f: &mut impl ForEachKind) {
    for kind in BvKind::ALL {
        if skip.contains(&kind) {
            continue;
        }
        macro_rules! visit {
            ($ty:ty) => {
                f.visit::<$ty>()
            };
        }
        bvhrender::with_bv_kind!(kind, visit);
    }
}

/// The triangles of an OBJ file's text: `v x y z` and `f a b c …` lines (polygons as fans;
/// `a/b/c` and negative indices allowed), everything else ignored. Enough for the test
/// meshes, without the `render` feature's loader; a line it cannot read panics, naming it.
pub fn read_obj(text: &str, what: &str) -> Vec<Triangle> {
    let mut v: Vec<Vec3> = Vec::new();
    let mut tris = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let bad = |why: &str| -> ! { panic!("{what}:{}: {why}: {line:?}", n + 1) };
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let c: Vec<f32> = it
                    .take(3)
                    .map(|x| x.parse().unwrap_or_else(|_| bad("bad coordinate")))
                    .collect();
                if c.len() != 3 {
                    bad("a vertex needs three coordinates");
                }
                v.push(Vec3::new(c[0], c[1], c[2]));
            }
            Some("f") => {
                let idx: Vec<usize> = it
                    .map(|w| {
                        let i: i64 = w
                            .split('/')
                            .next()
                            .and_then(|i| i.parse().ok())
                            .unwrap_or_else(|| bad("bad index"));
                        let i = if i < 0 { v.len() as i64 + i } else { i - 1 };
                        if !(0..v.len() as i64).contains(&i) {
                            bad("index out of range");
                        }
                        i as usize
                    })
                    .collect();
                for k in 1..idx.len().saturating_sub(1) {
                    tris.push(Triangle::new(v[idx[0]], v[idx[k]], v[idx[k + 1]]));
                }
            }
            _ => {}
        }
    }
    tris
}
