//! f32 hit distances stay within a documented bound of an f64 reference, on SPD scenes and
//! their versions scaled by 1e-3 and 1e6, and on a generated scene (always present).
//! The full table: `cargo run --release --example precision`.

mod common;

use std::path::Path;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::precision::measure_rays;
use bvhrender::bvh::volume::Aabb;
use bvhrender::bvh::Bvh;
use bvhrender::geometry::reference::reference_distance;
use bvhrender::geometry::{ray_sphere_roots, Cone, Ray, Shape, SpherePrim, Triangle};
use bvhrender::scene::{load, CameraSpec};
use common::scaled_view::scaled_view;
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

/// The scales every scene is checked at.
const SCALES: [f32; 3] = [1e-3, 1.0, 1e6];

/// The scene and its view scaled by `scale`, with the rays of an 80×60 image.
fn scaled(shapes: &[Shape], spec: &CameraSpec, scale: f32) -> (Vec<Shape>, Vec<Ray>) {
    scaled_view(shapes, spec, scale, (80, 60))
}

/// `check(name, scale, shapes, rays)` for the SPD scenes `names` of `shared` at their own
/// views, at every scale.
fn each_spd_scale(
    shared: &Path,
    names: &[&str],
    mut check: impl FnMut(&str, f32, &[Shape], &[Ray]),
) {
    for name in names {
        let scene = load(&shared.join(format!("spd/{name}.nff"))).expect("SPD scene loads");
        let spec = scene.camera.expect("SPD scenes have a view");
        for scale in SCALES {
            let (shapes, rays) = scaled(&scene.shapes, &spec, scale);
            check(name, scale, &shapes, &rays);
        }
    }
}

/// The view of the generated scenes: from well outside them, looking at their centre.
fn generated_view() -> CameraSpec {
    CameraSpec {
        from: Vec3::new(0.0, -20.0, 3.0),
        at: Vec3::ZERO,
        up: Vec3::Z,
        fov_degrees: 40.0,
        fov_span: bvhrender::scene::FovSpan::PixelCentres,
        size: None,
    }
}

#[test]
fn spd_scenes_within_bound_at_every_scale() {
    let Some(shared) = shared_dir("spd_scenes_within_bound_at_every_scale") else {
        return;
    };
    let names = [
        "gears", "mount", "rings", "teapot", "tetra", "tree", "balls3",
    ];
    each_spd_scale(&shared, &names, |name, scale, shapes, rays| {
        assert_precise(&format!("{name} ×{scale:e}"), shapes, rays);
    });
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
    let spec = generated_view();
    for scale in SCALES {
        let (s, rays) = scaled(&shapes, &spec, scale);
        assert_precise(&format!("generated ×{scale:e}"), &s, &rays);
    }
}

/// The f64 forms the f32 tests replaced (issue #25): `ray_sphere_roots` (f64, the nearer
/// accepted root) and `Cone::intersect_f64`, each rounded once to f32.
fn old_form(shape: &Shape, ray: &Ray) -> Option<f32> {
    match shape {
        Shape::Sphere(s) => {
            let (t0, t1) = ray_sphere_roots(ray.origin, ray.dir, s.center, s.radius)?;
            [t0, t1].into_iter().find(|&t| ray.accepts(t))
        }
        Shape::Cone(c) => Cone::intersect_f64(c, ray).map(|h| h.t),
        Shape::Triangle(_) => None,
    }
}

/// Largest and mean relative error of a set of errors.
#[derive(Default, Debug)]
struct Errors {
    n: usize,
    max: f64,
    sum: f64,
}

impl Errors {
    fn add(&mut self, t: f32, reference: f64) {
        let e = ((t as f64 - reference) / reference).abs();
        self.n += 1;
        self.max = self.max.max(e);
        self.sum += e;
    }
    fn mean(&self) -> f64 {
        self.sum / self.n.max(1) as f64
    }
}

/// For every camera ray's closest hit on a sphere or a cone (the generic tree, i.e. the f32
/// tests now), the hit distance of the new f32 form and of the old f64 form against the f64
/// reference. Prints one table row per kind; returns (kind, old, new) per kind hit.
fn forms(shapes: &[Shape], rays: &[Ray]) -> Vec<(&'static str, Errors, Errors)> {
    let bvh = Bvh::<Aabb>::build(shapes, BuilderKind::BinnedSah, &BuildParams::new()).unwrap();
    let mut out = vec![
        ("sphere", Errors::default(), Errors::default()),
        ("cone", Errors::default(), Errors::default()),
    ];
    for ray in rays {
        let Some(hit) = bvh.closest_hit(shapes, ray) else {
            continue;
        };
        let shape = &shapes[hit.prim as usize];
        let row = match shape {
            Shape::Sphere(_) => 0,
            Shape::Cone(_) => 1,
            Shape::Triangle(_) => continue,
        };
        let reference = reference_distance(shape, ray, hit.t).expect("a root near the hit");
        let old = old_form(shape, ray).expect("the old form hits it too");
        out[row].1.add(old, reference);
        out[row].2.add(hit.t, reference);
    }
    out.retain(|(_, old, _)| old.n > 0);
    out
}

/// The new form against the old, per kind: the new one's largest relative error is within the
/// documented bound (`MAX_RELATIVE`) and its mean within `MEAN_RELATIVE`. The rows are
/// `docs/precision.md`'s table of the two forms (`--nocapture` prints them).
fn assert_forms(name: &str, scale: f32, shapes: &[Shape], rays: &[Ray]) {
    for (kind, old, new) in forms(shapes, rays) {
        eprintln!(
            "| {name} | {kind} | {scale:e} | {} | {:.2e} | {:.2e} | {:.2e} | {:.2e} |",
            new.n,
            old.max,
            old.mean(),
            new.max,
            new.mean()
        );
        assert!(new.max <= MAX_RELATIVE, "{name} {kind} ×{scale:e}: {new:?}");
        assert!(
            new.mean() <= MEAN_RELATIVE,
            "{name} {kind} ×{scale:e}: {new:?}"
        );
    }
}

#[test]
fn f32_sphere_and_cone_forms_against_the_f64_ones() {
    eprintln!("| scene | kind | scale | hits | old max | old mean | new max | new mean |");
    let mut rng = Rng(25);
    let shapes: Vec<Shape> = (0..800)
        .map(|i| {
            let c = rng.vec3(-5.0, 5.0);
            if i % 2 == 0 {
                Shape::Sphere(SpherePrim::new(c, rng.range(0.02, 0.5)))
            } else {
                Shape::Cone(Cone::new(
                    c,
                    rng.range(0.0, 0.3),
                    c + rng.unit() * rng.range(0.1, 1.5),
                    rng.range(0.0, 0.3),
                ))
            }
        })
        .collect();
    let spec = generated_view();
    for scale in SCALES {
        let (s, rays) = scaled(&shapes, &spec, scale);
        assert_forms("generated", scale, &s, &rays);
    }
    let Some(shared) = shared_dir("f32_sphere_and_cone_forms_against_the_f64_ones") else {
        return;
    };
    let names = ["balls4", "mount", "rings", "tree"];
    each_spd_scale(&shared, &names, assert_forms);
}
