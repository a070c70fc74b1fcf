//! The wide layout over mixed scenes (`WideBvh::new` over `Shape`s): triangles, spheres and cones
//! in one tree give exactly the hits of brute force and of the generic tree's ordered
//! traversal over the same shapes — `t`, primitive (ties to the lower index), `u`, `v` and
//! normal, bit for bit — and the same shadow-ray answers, in both node widths. On every SPD
//! scene (the gzipped large ones too), random soups, degenerate spheres and cones, far
//! origins and rays starting at `t_min > 0`.

mod common;

use std::io::Read;
use std::path::Path;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::traverse::{BruteForce, Counts, NoCount};
use bvhrender::bvh::volume::Aabb;
use bvhrender::bvh::wide::{NodeWidth, WideBuilder, WideBvh, WideParams};
use bvhrender::bvh::Bvh;
use bvhrender::geometry::{Cone, Hit, Ray, Shape, SpherePrim, Triangle};
use common::{rays_at, rays_into, scene_view, shared_dir, Rng, SPD_SCENES};
use glam::Vec3;

/// Both widths, the 8-wide one only where it runs.
fn widths() -> Vec<NodeWidth> {
    if NodeWidth::eight_available() {
        vec![NodeWidth::Four, NodeWidth::Eight]
    } else {
        eprintln!("wide_shapes: no AVX2 here, the 8-wide layout is not tested");
        vec![NodeWidth::Four]
    }
}

/// A hit as bits, so that `-0.0` and `0.0` (and NaNs, were there any) compare exactly.
fn bits(h: Option<Hit>) -> Option<(u32, u32, u32, u32, [u32; 3])> {
    h.map(|h| {
        (
            h.t.to_bits(),
            h.prim,
            h.u.to_bits(),
            h.v.to_bits(),
            h.normal.to_array().map(f32::to_bits),
        )
    })
}

/// Checks every ray against brute force and the generic ordered traversal, for both widths,
/// both parameter sets and the binned and sweep builders.
fn assert_same(shapes: &[Shape], rays: &[Ray], what: &str) {
    let expected: Vec<_> = rays
        .iter()
        .map(|r| bits(BruteForce::closest(shapes, r, &mut NoCount)))
        .collect();
    let occluded: Vec<bool> = rays
        .iter()
        .map(|r| BruteForce::occluded(shapes, r, &mut NoCount))
        .collect();
    let generic = Bvh::<Aabb>::build(shapes, BuilderKind::BinnedSah, &BuildParams::new()).unwrap();
    for (i, r) in rays.iter().enumerate() {
        assert_eq!(
            bits(generic.closest_hit(shapes, r)),
            expected[i],
            "{what}: the generic tree disagrees with brute force on ray {i}"
        );
    }
    let hits = expected.iter().filter(|h| h.is_some()).count();
    assert!(
        rays.is_empty() || hits > 0,
        "{what}: no ray hits anything, the test tests nothing"
    );
    for width in widths() {
        for (params, builder) in [
            (WideParams::fast_build().build_params, WideBuilder::Binned),
            (BuildParams::new(), WideBuilder::Binned),
            (WideParams::fast_build().build_params, WideBuilder::Sweep),
        ] {
            let wide = WideBvh::new(
                shapes,
                &WideParams::fast_build()
                    .with_build_params(params)
                    .with_builder(builder)
                    .with_width(width),
            )
            .unwrap();
            assert_eq!(wide.prim_count(), shapes.len());
            for (i, r) in rays.iter().enumerate() {
                let got = bits(wide.closest_hit(r));
                assert_eq!(
                    got, expected[i],
                    "{what}: {width:?} {builder} ray {i} {r:?}: closest hit differs"
                );
                let mut counts = Counts::default();
                assert_eq!(bits(wide.closest_hit_counted(r, &mut counts)), got);
                if got.is_some() {
                    assert!(
                        counts.prim_tests > 0,
                        "{what}: a hit with no primitive test"
                    );
                }
                assert_eq!(
                    wide.any_hit(r),
                    occluded[i],
                    "{what}: {width:?} {builder} ray {i} {r:?}: any hit differs"
                );
            }
        }
    }
}

/// The primitive counts of each kind.
fn kinds(shapes: &[Shape]) -> (usize, usize, usize) {
    shapes.iter().fold((0, 0, 0), |(t, s, c), x| match x {
        Shape::Triangle(_) => (t + 1, s, c),
        Shape::Sphere(_) => (t, s + 1, c),
        Shape::Cone(_) => (t, s, c + 1),
    })
}

/// The scene's own view at `w × h` plus `random` rays into its box and at its primitives.
fn scene_rays(path: &Path, w: u32, h: u32, random: usize) -> (Vec<Shape>, Vec<Ray>) {
    let (shapes, bounds, mut rays) = scene_view(path, w, h);
    let mut rng = Rng(11);
    rays.extend(rays_into(bounds, random, &mut rng));
    rays.extend(rays_at(&shapes, random, &mut rng));
    (shapes, rays)
}

#[test]
fn every_spd_scene_agrees_with_brute_force() {
    let Some(shared) = shared_dir("every_spd_scene_agrees_with_brute_force") else {
        return;
    };
    for name in SPD_SCENES {
        let (shapes, rays) = scene_rays(&shared.join(format!("spd/{name}.nff")), 24, 18, 100);
        eprintln!("{name}: {:?} (triangles, spheres, cones)", kinds(&shapes));
        assert_same(&shapes, &rays, name);
    }
    let (shapes, rays) = scene_rays(&shared.join("spd/balls5.nff"), 8, 6, 16);
    assert_same(&shapes, &rays, "balls5");
}

#[test]
fn large_gzipped_spd_scenes_agree_with_brute_force() {
    let Some(shared) = shared_dir("large_gzipped_spd_scenes_agree_with_brute_force") else {
        return;
    };
    let tmp = std::env::temp_dir().join(format!("bvhrender-wide-shapes-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).expect("temp dir");
    for file in [
        "gears6.nff.gz",
        "rings12.nff.gz",
        "tree12.nff.gz",
        "mount7.obj.gz",
        "tetra7.obj.gz",
    ] {
        let mut text = String::new();
        let gz = std::fs::File::open(shared.join("spd/large").join(file)).expect("open gz");
        flate2::read::GzDecoder::new(gz)
            .read_to_string(&mut text)
            .expect("gunzip");
        let out = tmp.join(file.trim_end_matches(".gz"));
        std::fs::write(&out, &text).expect("write");
        let (shapes, rays) = scene_rays(&out, 8, 6, 12);
        eprintln!("{file}: {:?} (triangles, spheres, cones)", kinds(&shapes));
        assert_same(&shapes, &rays, file);
    }
    let _ = std::fs::remove_dir_all(&tmp);
}

/// A random mix: triangles, spheres and cones in proportions `mix` (out of 6), of size about
/// `size` in a cube of side 2 around `offset`, scaled by `scale`.
fn soup(
    rng: &mut Rng,
    n: usize,
    mix: [usize; 3],
    size: f32,
    scale: f32,
    offset: Vec3,
) -> Vec<Shape> {
    let total: usize = mix.iter().sum();
    (0..n)
        .map(|_| {
            let c = rng.vec3(-1.0, 1.0);
            let k = (rng.next_u64() % total as u64) as usize;
            let shape = if k < mix[0] {
                Shape::Triangle(Triangle::new(
                    c + rng.vec3(-size, size),
                    c + rng.vec3(-size, size),
                    c + rng.vec3(-size, size),
                ))
            } else if k < mix[0] + mix[1] {
                Shape::Sphere(SpherePrim::new(c, rng.range(0.0, size)))
            } else {
                Shape::Cone(Cone::new(
                    c,
                    rng.range(0.0, size * 0.5),
                    c + rng.unit() * rng.range(0.0, size * 2.0),
                    rng.range(0.0, size * 0.5),
                ))
            };
            shape.transformed(scale, offset)
        })
        .collect()
}

/// Rays at the shapes, half of them starting at `t_min > 0` (some past the first surface).
fn soup_rays(shapes: &[Shape], n: usize, rng: &mut Rng) -> Vec<Ray> {
    let mut rays = rays_at(shapes, n, rng);
    for r in rays.iter_mut().skip(1).step_by(2) {
        let t_min = rng.range(0.0, 2.0) * r.dir.length().recip();
        *r = Ray::with_interval(r.origin, r.dir, t_min * 0.5, f32::INFINITY);
    }
    rays
}

#[test]
fn random_soups_agree_with_brute_force() {
    let mut rng = Rng(0x5eed);
    for (n, mix, size) in [
        (1, [0, 1, 0], 0.3),
        (7, [1, 1, 1], 0.3),
        (200, [1, 1, 1], 0.2),
        (500, [0, 1, 0], 0.1),
        (500, [0, 0, 1], 0.1),
        (600, [4, 1, 1], 0.15),
        (600, [1, 4, 1], 0.3),
        (3000, [1, 1, 1], 0.05),
    ] {
        let shapes = soup(&mut rng, n, mix, size, 1.0, Vec3::ZERO);
        let rays = soup_rays(&shapes, 400, &mut rng);
        assert_same(&shapes, &rays, &format!("soup of {n} ({mix:?})"));
    }
}

#[test]
fn coincident_shapes_tie_to_the_lower_index() {
    // The same sphere, cone and triangle repeated: every hit ties, and the lowest index wins.
    let s = Shape::Sphere(SpherePrim::new(Vec3::ZERO, 1.0));
    let c = Shape::Cone(Cone::new(Vec3::new(0.0, 0.0, -1.0), 1.0, Vec3::Z, 1.0));
    let t = Shape::Triangle(Triangle::new(
        Vec3::new(-2.0, -2.0, 0.0),
        Vec3::new(2.0, -2.0, 0.0),
        Vec3::new(0.0, 2.0, 0.0),
    ));
    let shapes: Vec<Shape> = (0..40).map(|i| [s, c, t][i % 3]).collect();
    let mut rng = Rng(5);
    let rays = rays_at(&shapes, 300, &mut rng);
    assert_same(&shapes, &rays, "coincident shapes");
}

#[test]
fn degenerate_spheres_and_cones_agree_with_brute_force() {
    let mut rng = Rng(99);
    let mut shapes = soup(&mut rng, 60, [1, 1, 1], 0.2, 1.0, Vec3::ZERO);
    for r in [0.0, 1e-30, 1e-20, 1e30] {
        for _ in 0..6 {
            shapes.push(Shape::Sphere(SpherePrim::new(rng.vec3(-1.0, 1.0), r)));
        }
    }
    for _ in 0..6 {
        let (a, b) = (rng.vec3(-1.0, 1.0), rng.unit() * 0.5);
        let r = rng.range(0.01, 0.2);
        shapes.push(Shape::Cone(Cone::new(a, r, a + b, r))); // equal radii: a cylinder
        shapes.push(Shape::Cone(Cone::new(a, r, a + b, 0.0))); // a pointed cone
        shapes.push(Shape::Cone(Cone::new(a, 0.0, a + b, 0.0))); // a segment
        shapes.push(Shape::Cone(Cone::new(a, r, a, r * 0.5))); // zero length
        shapes.push(Shape::Cone(Cone::new(a, r, a + b * 1e-20, r))); // nearly zero length
    }
    let mut rays = soup_rays(&shapes, 600, &mut rng);
    // Rays straight through the centres of the point-like spheres and along cone axes.
    for s in &shapes {
        match s {
            Shape::Sphere(p) => {
                let o = p.center + Vec3::new(3.0, 0.5, -2.0);
                rays.push(Ray::new(o, p.center - o));
            }
            Shape::Cone(c) => rays.push(Ray::new(c.base - (c.apex - c.base), c.apex - c.base)),
            Shape::Triangle(_) => {}
        }
    }
    assert_same(&shapes, &rays, "degenerate spheres and cones");
    // The 1e30 spheres alone: every ray starts inside them.
    let huge: Vec<Shape> = (0..9)
        .map(|i| Shape::Sphere(SpherePrim::new(Vec3::splat(i as f32), 1e30)))
        .collect();
    // (`rays_at` frames the scene by its extent, whose f32 length overflows here: the rays are
    // made by hand.) From near the centres, inside every sphere, and from 3e30 away, outside.
    let mut rays = Vec::new();
    for _ in 0..60 {
        let d = rng.unit();
        rays.push(Ray::new(rng.vec3(-2.0, 10.0), d));
        rays.push(Ray::new(-d * 3e30, d + rng.unit() * 0.1));
    }
    assert_same(&huge, &rays, "radius 1e30");
}

#[test]
fn far_from_the_origin_agrees_with_brute_force() {
    let mut rng = Rng(2024);
    for (scale, offset) in [
        (1.0, Vec3::new(1e5, -2e5, 3e5)),
        (10.0, Vec3::splat(1e7)),
        (1e-3, Vec3::new(-3e3, 1e3, 7e2)),
        (1e6, Vec3::new(1e12, 0.0, -1e12)),
    ] {
        let shapes = soup(&mut rng, 300, [1, 1, 1], 0.2, scale, offset);
        let rays: Vec<Ray> = common::scene_rays(&mut rng, scale, offset, 300)
            .into_iter()
            .chain(soup_rays(&shapes, 200, &mut rng))
            .collect();
        assert_same(&shapes, &rays, &format!("scale {scale} at {offset}"));
    }
}

#[test]
fn triangle_only_shapes_compile_as_triangles() {
    // A scene of `Shape::Triangle`s gives the same tree as `WideBvh::new` over its triangles.
    let mut rng = Rng(3);
    let shapes = soup(&mut rng, 500, [1, 0, 0], 0.2, 1.0, Vec3::ZERO);
    let tris: Vec<Triangle> = shapes.iter().filter_map(Shape::as_triangle).collect();
    for width in widths() {
        let a = WideBvh::new(&shapes, &WideParams::fast_build().with_width(width));
        let b = WideBvh::new(&tris, &WideParams::fast_build().with_width(width));
        assert_eq!(a.unwrap(), b.unwrap());
    }
}

#[test]
fn non_finite_shapes_are_refused() {
    let shapes = vec![
        Shape::Sphere(SpherePrim::new(Vec3::ZERO, 1.0)),
        Shape::Sphere(SpherePrim::new(Vec3::new(f32::NAN, 0.0, 0.0), 1.0)),
    ];
    let err = WideBvh::new(
        &shapes,
        &WideParams::fast_build().with_build_params(BuildParams::new()),
    )
    .unwrap_err();
    assert!(err.to_string().contains('1'), "{err}");
}
