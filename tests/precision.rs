//! f32 hit distances stay within a documented bound of an f64 reference, on SPD scenes and
//! their versions scaled by 1e-3 and 1e6, and on a generated scene (always present).
//! The full table: `cargo run --release --example precision`.

mod common;

use bvhrender::bvh::precision::measure_rays;
use bvhrender::geometry::{Ray, Shape, SpherePrim, Triangle};
use bvhrender::render::camera::Camera;
use bvhrender::scene::{load, CameraSpec};
use common::{shared_dir, Rng};
use glam::Vec3;

/// The documented bound: the largest relative error of any hit distance. Measured on all
/// SPD scenes at 160×120 and all three scales: at most 1.8e-6 (tree.nff); mean ≤ 2.5e-7.
const MAX_RELATIVE: f64 = 1e-5;
/// The bound on the mean relative error.
const MEAN_RELATIVE: f64 = 1e-6;

fn assert_precise(name: &str, shapes: &[Shape], rays: &[Ray]) {
    let stats = measure_rays(shapes, rays).expect("finite scene");
    eprintln!("{name}: {stats:?}");
    assert!(
        stats.hits > rays.len() / 10,
        "{name}: only {} hits",
        stats.hits
    );
    assert!(stats.max_relative <= MAX_RELATIVE, "{name}: {stats:?}");
    assert!(stats.mean_relative <= MEAN_RELATIVE, "{name}: {stats:?}");
}

fn scaled(shapes: &[Shape], spec: &CameraSpec, scale: f32) -> (Vec<Shape>, Vec<Ray>) {
    let shapes = shapes
        .iter()
        .map(|s| s.transformed(scale, Vec3::ZERO))
        .collect();
    let spec = CameraSpec {
        from: spec.from * scale,
        at: spec.at * scale,
        ..*spec
    };
    let camera = Camera::from_spec(&spec, (80, 60)).expect("valid camera");
    let rays = (0..60)
        .flat_map(|y| (0..80).map(move |x| (x, y)))
        .map(|(x, y)| camera.ray(x, y))
        .collect();
    (shapes, rays)
}

#[test]
fn spd_scenes_within_bound_at_every_scale() {
    let Some(shared) = shared_dir("spd_scenes_within_bound_at_every_scale") else {
        return;
    };
    for name in [
        "gears", "mount", "rings", "teapot", "tetra", "tree", "balls3",
    ] {
        let scene = load(&shared.join(format!("spd/{name}.nff"))).expect("SPD scene loads");
        let spec = scene.camera.expect("SPD scenes have a view");
        for scale in [1e-3, 1.0, 1e6] {
            let (shapes, rays) = scaled(&scene.shapes, &spec, scale);
            assert_precise(&format!("{name} ×{scale:e}"), &shapes, &rays);
        }
    }
}

#[test]
fn generated_scene_within_bound_at_every_scale() {
    let mut rng = Rng(21);
    let mut shapes = Vec::new();
    for _ in 0..500 {
        let c = rng.vec3(-5.0, 5.0);
        shapes.push(Shape::Triangle(Triangle::new(
            c,
            c + rng.unit(),
            c + rng.unit(),
        )));
        shapes.push(Shape::Sphere(SpherePrim::new(
            rng.vec3(-5.0, 5.0),
            rng.range(0.05, 0.5),
        )));
    }
    let spec = CameraSpec {
        from: Vec3::new(0.0, -20.0, 3.0),
        at: Vec3::ZERO,
        up: Vec3::Z,
        fov_degrees: 40.0,
        fov_span: bvhrender::scene::FovSpan::PixelCentres,
        size: None,
    };
    for scale in [1e-3, 1.0, 1e6] {
        let (s, rays) = scaled(&shapes, &spec, scale);
        assert_precise(&format!("generated ×{scale:e}"), &s, &rays);
    }
}
