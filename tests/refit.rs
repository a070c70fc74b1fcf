//! Refit (issue #15): a tree refitted after its primitives moved answers exactly what a fresh
//! build over the moved primitives answers, for every volume kind and for the wide layout;
//! the oracle is brute force over the moved primitives. Bad input is a typed error.

mod common;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::traverse::{BruteForce, NoCount};
use bvhrender::bvh::volume::{Aabb, BoundingVolume, BvKind};
use bvhrender::bvh::wide::{NodeWidth, WideBuilder, WideBvh, WideParams};
use bvhrender::bvh::{sah_growth, Bvh, RefitError};
use bvhrender::geometry::{Primitive, Ray, Triangle};
use common::{bumpy_grid, key, rays_at, Rng};
use glam::Vec3;

/// A bumpy grid of `n × n` quads (two triangles each), shared edges and all.
fn grid(n: usize) -> Vec<Triangle> {
    bumpy_grid(n, 2.0, |x, y| 0.3 * (3.0 * x).sin() * (2.0 * y).cos())
}

/// The triangles moved: a twist about z growing with `s`, a wave, and a few triangles thrown
/// far off (so some leaves' boxes grow a lot).
fn deform(tris: &[Triangle], s: f32) -> Vec<Triangle> {
    let f = |p: Vec3| {
        let a = s * p.z * 2.0 + s * 0.5;
        let (sin, cos) = a.sin_cos();
        Vec3::new(
            cos * p.x - sin * p.y,
            sin * p.x + cos * p.y,
            p.z + s * (p.x * 3.0).sin(),
        )
    };
    tris.iter()
        .enumerate()
        .map(|(i, t)| {
            let off = if i % 97 == 0 {
                Vec3::splat(5.0 * s)
            } else {
                Vec3::ZERO
            };
            Triangle::new(f(t.v[0]) + off, f(t.v[1]) + off, f(t.v[2]) + off)
        })
        .collect()
}

/// Brute force's answers: closest-hit keys and occlusion.
fn oracle(tris: &[Triangle], rays: &[Ray]) -> (Vec<Option<(u32, u32)>>, Vec<bool>) {
    let closest = rays
        .iter()
        .map(|r| key(BruteForce::closest(tris, r, &mut NoCount)))
        .collect::<Vec<_>>();
    let any = rays
        .iter()
        .map(|r| BruteForce::occluded(tris, r, &mut NoCount))
        .collect();
    assert!(
        closest.iter().filter(|h| h.is_some()).count() > rays.len() / 4,
        "too few rays hit for the comparison to mean anything"
    );
    (closest, any)
}

fn check_kind<V: BoundingVolume>(builder: BuilderKind) {
    let params = BuildParams::new();
    let tris = grid(24);
    let mut bvh = Bvh::<V>::build(&tris, builder, &params).expect("build");
    for (frame, s) in [0.3f32, 1.0, 0.0].into_iter().enumerate() {
        let moved = deform(&tris, s);
        bvh.refit(&moved).expect("refit");
        bvh.validate(moved.len()).expect("valid");
        let fresh = Bvh::<V>::build(&moved, builder, &params).expect("fresh build");
        let rays = rays_at(&moved, 600, &mut Rng(frame as u64 + 7));
        let (expected, occluded) = oracle(&moved, &rays);
        for (i, r) in rays.iter().enumerate() {
            let got = key(bvh.closest_hit(&moved, r));
            assert_eq!(
                got,
                expected[i],
                "{} {builder} frame {frame}: ray {i}",
                V::NAME
            );
            assert_eq!(got, key(fresh.closest_hit(&moved, r)), "{}: fresh", V::NAME);
            assert_eq!(bvh.any_hit(&moved, r), occluded[i], "{} any {i}", V::NAME);
        }
        // Every node's volume encloses every primitive below it: sample points inside.
        for node in bvh.nodes() {
            for &p in bvh.leaf_prims(node) {
                let mut pts = Vec::new();
                moved[p as usize].sample_points(&mut pts);
                for q in pts {
                    assert!(
                        node.bv.contains_point(q),
                        "{}: leaf misses a vertex",
                        V::NAME
                    );
                }
            }
        }
    }
}

#[test]
fn refit_equals_fresh_build_for_every_kind() {
    macro_rules! run {
        ($v:ty) => {{
            check_kind::<$v>(BuilderKind::BinnedSah);
        }};
    }
    for kind in BvKind::ALL {
        bvhrender::with_bv_kind!(kind, run);
    }
    // Every builder's topology, n-ary insertion trees (whose node arrays need not put a
    // parent before its children) included.
    for builder in BuilderKind::ALL {
        check_kind::<Aabb>(builder);
    }
}

#[test]
fn wide_refit_equals_fresh_build() {
    let params = WideParams::fast_build().build_params;
    let tris = grid(40);
    for width in [NodeWidth::Four, NodeWidth::Eight] {
        for builder in WideBuilder::ALL {
            let wide_params = WideParams::fast_build()
                .with_build_params(params)
                .with_builder(builder)
                .with_width(width);
            let mut wide = WideBvh::new(&tris, &wide_params).expect("build");
            for (frame, s) in [0.5f32, 1.3, 0.0].into_iter().enumerate() {
                let moved = deform(&tris, s);
                wide.refit(&moved).expect("refit");
                let fresh = WideBvh::new(&moved, &wide_params).expect("fresh");
                let rays = rays_at(&moved, 800, &mut Rng(100 + frame as u64));
                let (expected, occluded) = oracle(&moved, &rays);
                for (i, r) in rays.iter().enumerate() {
                    let got = wide.closest_hit(r);
                    assert_eq!(
                        key(got),
                        expected[i],
                        "{builder} {width:?} {frame}: ray {i}"
                    );
                    // Bit for bit the fresh build's hit, normal and barycentrics included.
                    assert_eq!(got, fresh.closest_hit(r), "{builder} {width:?}: fresh");
                    assert_eq!(wide.any_hit(r), occluded[i], "{builder} any {i}");
                }
            }
            // Back at rest, the refitted tree is the built one, box for box.
            let rebuilt = WideBvh::new(&tris, &wide_params).expect("build");
            assert_eq!(wide, rebuilt, "{builder} {width:?}: refit at rest");
        }
    }
}

#[test]
fn refit_at_rest_gives_the_built_box_tree() {
    let tris = grid(16);
    let built = Bvh::<Aabb>::build(&tris, BuilderKind::Sah, &BuildParams::new()).unwrap();
    let mut bvh = built.clone();
    bvh.refit(&deform(&tris, 0.7)).unwrap();
    bvh.refit(&tris).unwrap();
    assert_eq!(bvh, built);
}

#[test]
fn sah_growth_is_reported() {
    let params = BuildParams::new();
    let tris = grid(32);
    let mut bvh = Bvh::<Aabb>::build(&tris, BuilderKind::BinnedSah, &params).unwrap();
    let rest = sah_growth(&bvh, &tris, BuilderKind::BinnedSah, &params).unwrap();
    assert!((rest.ratio() - 1.0).abs() < 1e-9, "at rest: {rest:?}");
    let moved = deform(&tris, 1.0);
    bvh.refit(&moved).unwrap();
    let g = sah_growth(&bvh, &moved, BuilderKind::BinnedSah, &params).unwrap();
    // The oracle for the fresh cost: the stats of a tree built here.
    let fresh = Bvh::<Aabb>::build(&moved, BuilderKind::BinnedSah, &params).unwrap();
    assert_eq!(g.fresh, fresh.stats(&params).sah_cost);
    assert_eq!(g.refitted, bvh.stats(&params).sah_cost);
    assert!(
        g.ratio() > 1.0,
        "a twisted, torn grid costs more refitted: {g:?}"
    );

    let wparams = WideParams::fast_build().build_params;
    let mut wide =
        WideBvh::new(&tris, &WideParams::fast_build().with_build_params(wparams)).unwrap();
    wide.refit(&moved).unwrap();
    let wg = wide.sah_growth(&moved, &wparams).unwrap();
    assert!(wg.ratio() > 1.0, "{wg:?}");
    eprintln!(
        "SAH growth at s = 1: binary {:.3}, wide {:.3}",
        g.ratio(),
        wg.ratio()
    );
}

#[test]
fn bad_input_is_a_typed_error_and_changes_nothing() {
    let tris = grid(8);
    let mut bvh = Bvh::<Aabb>::build(&tris, BuilderKind::Sah, &BuildParams::new()).unwrap();
    let before = bvh.clone();
    assert_eq!(
        bvh.refit(&tris[1..]),
        Err(RefitError::CountMismatch {
            expected: tris.len(),
            got: tris.len() - 1
        })
    );
    let mut bad = tris.clone();
    bad[5].v[1].y = f32::NAN;
    assert_eq!(bvh.refit(&bad), Err(RefitError::NonFinite { index: 5 }));
    assert_eq!(bvh, before);
    let msg = bvh.refit(&tris[..3]).unwrap_err().to_string();
    assert!(
        msg.contains(&tris.len().to_string()) && msg.contains('3'),
        "{msg}"
    );

    let mut wide = WideBvh::new(
        &tris,
        &WideParams::fast_build().with_build_params(BuildParams::new()),
    )
    .unwrap();
    let before = wide.clone();
    assert!(matches!(
        wide.refit(&[]),
        Err(RefitError::CountMismatch { got: 0, .. })
    ));
    bad[7].v[0].x = f32::INFINITY;
    assert_eq!(wide.refit(&bad), Err(RefitError::NonFinite { index: 5 }));
    assert_eq!(wide, before);

    // The empty tree refits from the empty slice only.
    let mut empty = Bvh::<Aabb>::empty();
    assert!(empty.refit::<Triangle>(&[]).is_ok());
    assert!(empty.refit(&tris).is_err());
}

#[test]
fn wide_refit_refuses_a_tree_of_spheres() {
    use bvhrender::geometry::{Shape, SpherePrim};
    let tris = grid(4);
    let mut shapes: Vec<Shape> = tris.iter().map(|&t| Shape::Triangle(t)).collect();
    shapes.push(Shape::Sphere(SpherePrim::new(
        Vec3::new(0.0, 0.0, 3.0),
        0.5,
    )));
    let mut wide = WideBvh::new(
        &shapes,
        &WideParams::fast_build().with_build_params(BuildParams::new()),
    )
    .unwrap();
    assert!(!wide.triangles_only());
    let err = wide.refit(&tris).unwrap_err();
    assert!(
        matches!(err, RefitError::UnsupportedPrimitive { .. }),
        "{err}"
    );
    // All triangles given as shapes: a triangle tree, which refits.
    shapes.pop();
    let mut wide = WideBvh::new(
        &shapes,
        &WideParams::fast_build().with_build_params(BuildParams::new()),
    )
    .unwrap();
    assert!(wide.triangles_only());
    wide.refit(&deform(&tris, 0.5)).unwrap();
}
