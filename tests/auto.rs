//! `render::auto::choose`: it returns a configuration from the candidates it was given, never
//! panics on an empty scene, and where one volume kind clearly dominates (needles along a
//! diagonal: every needle's box is a cube, its OBB a needle) its pick measures within a
//! factor [`FACTOR`] of the best candidate's measured total.

mod common;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::volume::BvKind;
use bvhrender::bvh::TraversalKind;
use bvhrender::geometry::{Shape, SpherePrim, Triangle};
use bvhrender::render::auto::{choose, AutoAxes};
use bvhrender::render::camera::Camera;
use bvhrender::render::measure::{measure, RaySample, Timing};
use bvhrender::render::RenderError;
use bvhrender::scene::Scene;
use common::Rng;
use glam::Vec3;

/// How much slower than the best measured candidate auto's pick may be.
const FACTOR: f64 = 1.5;

fn scene_of(shapes: Vec<Shape>) -> Scene {
    Scene {
        shapes,
        ..Scene::default()
    }
}

/// `n` thin triangles 10 long and 0.02 wide, all along the diagonal (1, 1, 1), spread over a
/// slab across it.
fn needles(n: usize, rng: &mut Rng) -> Vec<Shape> {
    let d = Vec3::ONE.normalize();
    let u = d.cross(Vec3::Z).normalize();
    let v = d.cross(u);
    (0..n)
        .map(|_| {
            let base =
                u * rng.range(-4.0, 4.0) + v * rng.range(-4.0, 4.0) + d * rng.range(-2.0, 2.0);
            let side = (u * rng.range(-1.0, 1.0) + v * rng.range(-1.0, 1.0)).normalize() * 0.02;
            Shape::Triangle(Triangle::new(
                base - d * 5.0,
                base - d * 5.0 + side,
                base + d * 5.0,
            ))
        })
        .collect()
}

fn camera_towards(at: Vec3, from: Vec3, size: (u32, u32)) -> Camera {
    Camera::new(from, at, Vec3::Z, 50.0, size).unwrap()
}

#[test]
fn empty_scenes_are_an_error_not_a_panic() {
    let camera = camera_towards(Vec3::ZERO, Vec3::new(0.0, -5.0, 0.0), (16, 16));
    for axes in [
        AutoAxes::both(TraversalKind::Ordered),
        AutoAxes::bv_only(BuilderKind::Sah, TraversalKind::Dfs),
        AutoAxes {
            bvs: vec![],
            builders: vec![],
            ..AutoAxes::both(TraversalKind::PriorityQueue)
        },
    ] {
        let got = choose(&Scene::default(), &camera, &BuildParams::new(), &axes);
        assert_eq!(got.unwrap_err(), RenderError::EmptyScene);
    }
}

#[test]
fn the_pick_is_one_of_the_candidates_and_is_priced() {
    let mut rng = Rng(7);
    let balls: Vec<Shape> = (0..300)
        .map(|_| Shape::Sphere(SpherePrim::new(rng.vec3(-5.0, 5.0), rng.range(0.05, 0.4))))
        .collect();
    let scene = scene_of(balls);
    let camera = camera_towards(Vec3::ZERO, Vec3::new(3.0, -14.0, 4.0), (64, 48));
    let params = BuildParams::new();
    let cases = [
        AutoAxes::both(TraversalKind::Ordered),
        AutoAxes::bv_only(BuilderKind::MedianLongest, TraversalKind::Dfs),
        AutoAxes::builder_only(BvKind::Sphere, TraversalKind::PriorityQueue),
        // Empty lists fall back to the renderer's defaults.
        AutoAxes {
            bvs: vec![],
            builders: vec![],
            shadows: false,
            ..AutoAxes::both(TraversalKind::Ordered)
        },
    ];
    for mut axes in cases {
        axes.sample_rays = 256;
        let choice = choose(&scene, &camera, &params, &axes).unwrap();
        let bvs = if axes.bvs.is_empty() {
            vec![BvKind::Aabb]
        } else {
            axes.bvs.clone()
        };
        let builders = if axes.builders.is_empty() {
            vec![BuilderKind::BinnedSah]
        } else {
            axes.builders.clone()
        };
        assert!(bvs.contains(&choice.bv), "{:?}", choice.bv);
        assert!(builders.contains(&choice.builder), "{:?}", choice.builder);
        let e = choice.estimate().expect("the pick was evaluated");
        assert!(e.total_seconds().is_finite() && e.total_seconds() > 0.0);
        assert!(
            e.n > 0.0 && e.p > 0.0 && e.b_ns > 0.0 && e.l_ns > 0.0,
            "{e:?}"
        );
        // The pick is the cheapest evaluated candidate.
        for c in &choice.candidates {
            if let Ok(o) = &c.estimate {
                assert!(o.total_seconds() >= e.total_seconds());
            }
        }
        assert!(choice.sample_primary > 0 && choice.sample_primary <= 512);
        assert!(choice.table().contains('*'));
        if axes.shadows {
            assert!(choice.sample_shadow > 0);
        } else {
            assert_eq!(choice.sample_shadow, 0);
        }
    }
}

#[test]
fn on_diagonal_needles_the_pick_is_near_the_measured_best() {
    let mut rng = Rng(11);
    let scene = scene_of(needles(3000, &mut rng));
    let size = (160, 120);
    let camera = camera_towards(Vec3::ZERO, Vec3::new(14.0, -9.0, 2.0), size);
    let params = BuildParams::new();
    let candidates = [BvKind::Aabb, BvKind::Sphere, BvKind::Obb, BvKind::AabbObb];
    let axes = AutoAxes {
        bvs: candidates.to_vec(),
        ..AutoAxes::bv_only(BuilderKind::BinnedSah, TraversalKind::Ordered)
    };
    let choice = choose(&scene, &camera, &params, &axes).unwrap();
    eprintln!("{}", choice.table());

    // Every candidate measured on a denser sample, priced for the same render.
    let sample = RaySample::new(&scene, &camera, 4, true).unwrap();
    let scale = (size.0 * size.1) as f64 / sample.primary.len() as f64;
    let total = |bv: BvKind| {
        let m = measure(
            &scene.shapes,
            &sample,
            bv,
            BuilderKind::BinnedSah,
            TraversalKind::Ordered,
            &params,
            &Timing {
                test_costs: false,
                ..Timing::REPORT
            },
        )
        .unwrap();
        m.build_seconds + m.trace_seconds * scale
    };
    let measured: Vec<(BvKind, f64)> = candidates.iter().map(|&k| (k, total(k))).collect();
    eprintln!("measured totals: {measured:?}");
    let best = measured.iter().map(|m| m.1).fold(f64::INFINITY, f64::min);
    let picked = measured.iter().find(|m| m.0 == choice.bv).unwrap().1;
    assert!(
        picked <= FACTOR * best,
        "auto picked {} at {picked:.4} s; the best measured {best:.4} s",
        choice.bv
    );
    // The case is a clear one: the box tree measures far slower than the best.
    let aabb = measured[0].1;
    assert!(aabb > 1.5 * best, "aabb {aabb:.4} s, best {best:.4} s");
    assert!(
        matches!(choice.bv, BvKind::Obb | BvKind::AabbObb),
        "{}",
        choice.bv
    );
}
