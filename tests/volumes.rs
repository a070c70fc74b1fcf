//! The lecture's bounding-volume catalogue: every kind agrees with brute force under every
//! builder and traversal, encloses what it bounds and never rejects a hit at any magnitude,
//! survives degenerate input, and — on a real mesh — the tighter kinds let fewer rays through.

mod common;

use bvhrender::bvh::build::BuildParams;
use bvhrender::bvh::volume::{Aabb, BoundingVolume, BvKind, Hull, Intersection, Kdop26, Sphere};
use bvhrender::geometry::{Cone, Primitive, Ray, Shape, SpherePrim, Triangle};
use common::torus::torus;
use common::{
    assert_agreement_for, assert_enclosing_and_conservative_for, axis_rays, bounds_of,
    each_kind_except, mixed_shapes, rays_at, rays_into, read_obj, scaled_case, triangle_soup,
    ForEachKind, Rng,
};
use glam::Vec3;
use proptest::prelude::*;

/// Runs `f` for every kind of the catalogue beyond the axis-aligned box and the sphere (which
/// the agreement and robustness tests cover).
fn each_kind(f: &mut impl ForEachKind) {
    each_kind_except(&[BvKind::Aabb, BvKind::Sphere], f);
}

/// Points on the analytic surface of spheres and cones (the sample points only show a shape's
/// extremes along the axes). Each is rounded to f32, so it lies within a few ulps of the
/// primitive's magnitude of the surface: the tolerance every fit pads by.
fn surface_points(s: &Shape, out: &mut Vec<Vec3>) {
    const N: usize = 24;
    let golden = std::f32::consts::PI * (3.0 - 5f32.sqrt());
    let dir = |i: usize| {
        let z = 1.0 - (2.0 * i as f32 + 1.0) / N as f32;
        let r = (1.0 - z * z).max(0.0).sqrt();
        let phi = golden * i as f32;
        Vec3::new(r * phi.cos(), r * phi.sin(), z)
    };
    match s {
        Shape::Sphere(sp) => out.extend((0..N).map(|i| sp.center + dir(i) * sp.radius)),
        Shape::Cone(c) => {
            let axis = c.apex - c.base;
            // Normalised in f64: the squared length of a cone 1e20 long overflows in f32.
            let unit = axis.as_dvec3().normalize_or(glam::DVec3::Z).as_vec3();
            let (p, q) = unit.any_orthonormal_pair();
            for i in 0..N {
                let s = (i % 5) as f32 / 4.0;
                let phi = i as f32 * 0.7;
                let r = c.base_radius + (c.apex_radius - c.base_radius) * s;
                out.push(c.base + axis * s + (p * phi.cos() + q * phi.sin()) * r);
            }
        }
        Shape::Triangle(_) => {}
    }
}

struct Agreement<'a, P> {
    prims: &'a [P],
    rays: &'a [Ray],
    params: BuildParams,
    what: &'a str,
}

impl<P: Primitive> ForEachKind for Agreement<'_, P> {
    fn visit<V: BoundingVolume>(&mut self) {
        assert_agreement_for::<V, P>(self.prims, self.rays, &self.params, self.what);
    }
}

#[test]
fn triangle_soups_agree_with_brute_force() {
    let mut rng = Rng(11);
    for (n, leaf) in [(1, 1), (2, 1), (7, 2), (150, 1), (600, 4)] {
        let tris = triangle_soup(n, &mut rng);
        let rays = rays_at(&tris, 200, &mut rng);
        each_kind(&mut Agreement {
            prims: &tris,
            rays: &rays,
            params: BuildParams::new().with_max_leaf_size(leaf),
            what: &format!("soup of {n}"),
        });
    }
}

#[test]
fn mixed_shapes_agree_with_brute_force() {
    let mut rng = Rng(12);
    let shapes = mixed_shapes(150, &mut rng);
    let rays = rays_into(bounds_of(&shapes), 300, &mut rng);
    each_kind(&mut Agreement {
        prims: &shapes,
        rays: &rays,
        params: BuildParams::new(),
        what: "mixed shapes",
    });
}

struct Enclosure<'a> {
    prims: &'a [Shape],
    rays: &'a [Ray],
}

impl ForEachKind for Enclosure<'_> {
    fn visit<V: BoundingVolume>(&mut self) {
        assert_enclosing_and_conservative_for::<V, _>(self.prims, self.rays, 2, surface_points);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]
    /// Magnitudes from 1e-20 to 1e20, at the origin and far from it. (The generic form of
    /// `robustness.rs`'s check, with points on spheres' and cones' analytic surfaces.)
    #[test]
    fn every_kind_encloses_and_never_rejects_a_hit(exp in -20i32..=20, far in any::<bool>(), seed in any::<u64>()) {
        let mut rng = Rng(seed);
        let (prims, mut rays) = scaled_case(exp, far, &mut rng, 45, 60);
        // And rays aimed at the primitives from at least 1e-3 away: for tiny scenes, from up to
        // 1e17 scene sizes away, where a primitive's reported hit can lie off the exact line by
        // ulps of the origin's magnitude.
        rays.extend(rays_at(&prims, 40, &mut rng));
        each_kind(&mut Enclosure { prims: &prims, rays: &rays });
    }
}

/// Degenerate point sets for `fit_points`: each must give a valid, conservative volume.
fn degenerate_point_sets() -> Vec<(&'static str, Vec<Vec3>)> {
    let (u, v) = (
        Vec3::new(1.0, 2.0, -0.5).normalize(),
        Vec3::new(-2.0, 1.0, 0.0).normalize(),
    );
    let o = Vec3::new(3.0, -1.0, 2.0);
    vec![
        ("one point", vec![o]),
        ("identical points", vec![o; 7]),
        (
            "collinear points",
            (0..9).map(|i| o + u * (i as f32 * 0.37)).collect(),
        ),
        (
            "coplanar points",
            (0..25)
                .map(|i| o + u * (i % 5) as f32 + v * (i / 5) as f32 * 0.3)
                .collect(),
        ),
        ("two points", vec![Vec3::ZERO, Vec3::new(1e-3, 0.0, 0.0)]),
        (
            "axis-aligned square",
            vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(1.0, 1.0, 0.0)],
        ),
    ]
}

/// Degenerate primitives for `fit`.
fn degenerate_primitives() -> Vec<(&'static str, Vec<Shape>)> {
    let p = Vec3::new(0.5, -0.25, 2.0);
    let tri = Triangle::new(
        Vec3::new(-1.0, -1.0, 3.0),
        Vec3::new(1.0, -1.0, 3.0),
        Vec3::new(0.0, 1.0, 3.0),
    );
    vec![
        ("single triangle", vec![Shape::Triangle(tri)]),
        (
            "zero-radius sphere",
            vec![Shape::Sphere(SpherePrim::new(p, 0.0))],
        ),
        (
            "repeated vertex",
            vec![Shape::Triangle(Triangle::new(p, p, p))],
        ),
        (
            "collinear triangle",
            vec![Shape::Triangle(Triangle::new(
                p,
                p + Vec3::X,
                p + 2.0 * Vec3::X,
            ))],
        ),
        (
            "zero-height cone",
            vec![Shape::Cone(Cone::new(p, 1.0, p, 1.0))],
        ),
        (
            "zero-radius cone",
            vec![Shape::Cone(Cone::new(p, 0.0, p + Vec3::Z, 0.0))],
        ),
        (
            "all of them",
            vec![
                Shape::Triangle(Triangle::new(p, p, p)),
                Shape::Sphere(SpherePrim::new(p, 0.0)),
                Shape::Cone(Cone::new(p, 1.0, p, 1.0)),
                Shape::Triangle(tri),
            ],
        ),
    ]
}

/// A valid volume holding `points`: not empty, finite non-negative measures, a box holding the
/// points, and rays aimed at each point from several sides entering before and leaving after.
fn assert_valid_around<V: BoundingVolume>(bv: &V, points: &[Vec3], what: &str) {
    let name = V::NAME;
    assert!(!bv.is_empty(), "{name}, {what}: empty: {bv:?}");
    for (m, x) in [("area", bv.surface_area()), ("volume", bv.volume())] {
        assert!(
            x >= 0.0 && x.is_finite(),
            "{name}, {what}: {m} = {x}: {bv:?}"
        );
    }
    let b = bv.aabb();
    assert!(b.is_finite(), "{name}, {what}: box {b:?}");
    let dirs = [
        Vec3::X,
        -Vec3::Y,
        Vec3::Z,
        Vec3::new(1.0, 2.0, -3.0),
        Vec3::new(-0.3, 0.1, 0.9),
    ];
    for &p in points {
        assert!(bv.contains_point(p), "{name}, {what}: misses {p}: {bv:?}");
        assert!(b.contains_point(p), "{name}, {what}: box misses {p}");
        for d in dirs {
            let origin = p - d * 4.0;
            let ray = Ray::new(origin, p - origin);
            let iv = bv.ray_interval(&ray, &V::prepare_ray(&ray), f32::INFINITY);
            assert!(
                iv.is_some_and(|iv| iv.near <= 1.0 && 1.0 <= iv.far && iv.near.is_finite()),
                "{name}, {what}: ray at {p} from {origin}: {iv:?}: {bv:?}"
            );
        }
    }
}

struct Degenerate;

impl ForEachKind for Degenerate {
    fn visit<V: BoundingVolume>(&mut self) {
        for (what, points) in degenerate_point_sets() {
            let bv = V::fit_points(&points);
            assert_valid_around(&bv, &points, what);
            let shifted: Vec<Vec3> = points
                .iter()
                .map(|&p| p + Vec3::new(0.5, 0.0, 0.25))
                .collect();
            let both = bv.union(&V::fit_points(&shifted));
            let all: Vec<Vec3> = points.iter().chain(&shifted).copied().collect();
            assert_valid_around(&both, &all, &format!("union of {what}"));
        }
        for (what, prims) in degenerate_primitives() {
            let idx: Vec<u32> = (0..prims.len() as u32).collect();
            let bv = V::fit(&prims, &idx);
            let mut points = Vec::new();
            for p in &prims {
                p.sample_points(&mut points);
                surface_points(p, &mut points);
            }
            assert_valid_around(&bv, &points, what);
        }
        assert!(
            V::fit::<Shape>(&[], &[]).is_empty(),
            "{}: fit of nothing",
            V::NAME
        );
    }
}

#[test]
fn degenerate_input_gives_valid_conservative_volumes() {
    each_kind(&mut Degenerate);
    // And whole trees of degenerate primitives agree with brute force.
    let prims: Vec<Shape> = degenerate_primitives()
        .into_iter()
        .flat_map(|(_, p)| p)
        .collect();
    let rays = axis_rays(&[
        Vec3::new(0.5, -0.25, 0.0),
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(-1.0, -0.25, 2.0),
    ]);
    each_kind(&mut Agreement {
        prims: &prims,
        rays: &rays,
        params: BuildParams::new().with_max_leaf_size(1),
        what: "degenerate primitives",
    });
}

#[test]
fn every_kind_has_a_name_that_parses_back() {
    use bvhrender::bvh::volume::BvKind;
    for kind in BvKind::ALL {
        assert_eq!(kind.name().parse::<BvKind>(), Ok(kind));
    }
    assert_eq!("kdop6".parse::<BvKind>(), Ok(BvKind::Aabb));
    assert_eq!("obb, sphere".parse::<BvKind>(), Ok(BvKind::SphereObb));
    assert_eq!("sphere,kdop6".parse::<BvKind>(), Ok(BvKind::AabbSphere));
    assert_eq!(Intersection::<Kdop26, Hull>::NAME, "kdop26,hull");
    let err = "kdop12".parse::<BvKind>().unwrap_err().to_string();
    assert!(err.contains("kdop12") && err.contains("hull") && err.contains("sphere,obb"));
}

/// The bunny from `../shared` when it is there, else a generated torus.
fn test_mesh() -> (&'static str, Vec<Triangle>) {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/meshes/npm-bunny.obj");
    match std::fs::read_to_string(&path) {
        Ok(text) => ("npm-bunny", read_obj(&text, "npm-bunny.obj")),
        Err(_) => {
            eprintln!("{} is absent: using a generated torus", path.display());
            ("torus", torus(64, 32))
        }
    }
}

/// The mesh stretched 3 × 1 × 0.3 and turned off every axis: the anisotropic, rotated case
/// where an oriented box should beat the axis-aligned one.
fn stretched_and_turned(tris: &[Triangle]) -> Vec<Triangle> {
    let rot = glam::Quat::from_euler(glam::EulerRot::XYZ, 0.6, -0.4, 0.9);
    let bounds = bounds_of(tris);
    let (c, size) = (bounds.center(), bounds.extent().max_element());
    let map = |p: Vec3| rot * ((p - c) / size * Vec3::new(3.0, 1.0, 0.3));
    tris.iter()
        .map(|t| Triangle::new(map(t.v[0]), map(t.v[1]), map(t.v[2])))
        .collect()
}

/// BV hits per ray (`m`), SAH tree, ordered traversal, closest hit.
struct HitsPerRay<'a> {
    prims: &'a [Triangle],
    rays: &'a [Ray],
    m: Vec<(&'static str, f64)>,
}

impl ForEachKind for HitsPerRay<'_> {
    fn visit<V: BoundingVolume>(&mut self) {
        use bvhrender::bvh::build::BuilderKind;
        use bvhrender::bvh::traverse::{Counts, Ordered, Traversal};
        let bvh =
            bvhrender::bvh::Bvh::<V>::build(self.prims, BuilderKind::Sah, &BuildParams::new())
                .unwrap();
        let mut c = Counts::default();
        for r in self.rays {
            Ordered::closest_hit(&bvh, self.prims, r, &mut c);
        }
        self.m
            .push((V::NAME, c.bv_hits as f64 / self.rays.len() as f64));
    }
}

fn hits_per_ray(prims: &[Triangle], rays: &[Ray]) -> Vec<(&'static str, f64)> {
    let mut h = HitsPerRay {
        prims,
        rays,
        m: Vec::new(),
    };
    h.visit::<Aabb>();
    h.visit::<Sphere>();
    each_kind(&mut h);
    h.m
}

/// The lecture's prediction: a tighter volume lets fewer rays through to its children, so `m`
/// falls from the box to the k-DOPs to the hull. k-DOP ⊂ coarser k-DOP ⊂ box holds for every
/// node (same directions, same supports), so those orderings can only be broken by the
/// traversal's order — 1 % tolerance; the hull is tighter on average only — 2 %.
#[test]
fn tighter_volumes_let_fewer_rays_through() {
    let (name, mesh) = test_mesh();
    let mut rng = Rng(2024);
    for (what, prims) in [
        (name.to_string(), mesh.clone()),
        (
            format!("{name}, stretched and turned"),
            stretched_and_turned(&mesh),
        ),
    ] {
        let rays = rays_into(bounds_of(&prims), 4000, &mut rng);
        let m = hits_per_ray(&prims, &rays);
        let get = |k: &str| m.iter().find(|(n, _)| *n == k).unwrap().1;
        eprintln!(
            "{what} ({} triangles, {} rays): BV hits per ray",
            prims.len(),
            rays.len()
        );
        for (k, v) in &m {
            eprintln!("  {k:>14}: {v:8.2}");
        }
        assert!(get("kdop14") <= get("aabb") * 1.01, "{what}: {m:?}");
        assert!(get("kdop18") <= get("aabb") * 1.01, "{what}: {m:?}");
        assert!(get("kdop26") <= get("kdop14") * 1.01, "{what}: {m:?}");
        assert!(get("kdop26") <= get("kdop18") * 1.01, "{what}: {m:?}");
        assert!(get("hull") <= get("kdop26") * 1.02, "{what}: {m:?}");
        assert!(get("aabb,sphere") <= get("aabb") * 1.01, "{what}: {m:?}");
        if what.contains("turned") {
            assert!(get("obb") < get("aabb"), "{what}: {m:?}");
        }
    }
}

/// Rays that start on a primitive — at a vertex, on an edge, at the world origin on a face —
/// where `t ≈ 0` leaves a purely relative widening no room (a fuzzer found that for the box).
#[test]
fn rays_starting_on_primitives_are_not_lost() {
    let mut rng = Rng(77);
    let mut tris = triangle_soup(120, &mut rng);
    tris.push(Triangle::new(
        Vec3::new(-1.0, 0.0, -1.0),
        Vec3::new(1.0, 0.0, -1.0),
        Vec3::new(0.0, 0.0, 1.0),
    ));
    let mut rays = Vec::new();
    for t in tris.iter().step_by(3) {
        let starts = [t.v[0], (t.v[0] + t.v[1]) * 0.5, t.v[2], Vec3::ZERO];
        for o in starts {
            for _ in 0..3 {
                rays.push(Ray::new(o, rng.unit()));
            }
        }
    }
    each_kind(&mut Agreement {
        prims: &tris,
        rays: &rays,
        params: BuildParams::new().with_max_leaf_size(1),
        what: "rays from primitives",
    });
    let shapes: Vec<Shape> = tris.into_iter().map(Shape::Triangle).collect();
    each_kind(&mut Enclosure {
        prims: &shapes,
        rays: &rays,
    });
}
