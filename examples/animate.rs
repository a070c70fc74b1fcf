//! Refit against rebuild on a deforming mesh (issue #15): per frame, the time to refit the
//! trees after the vertices moved, the time to build them afresh, the SAH growth of the
//! refitted tree and the trace time through each, on one thread (CPU time).
//!
//! ```text
//! cargo run --release --example animate [-- FRAMES [MESH.obj]]
//! ```
//!
//! The mesh (by default the bunny of `../shared/meshes`) is swept by a travelling wave
//! whose amplitude grows over the frames to a fifth of the mesh's size, plus a twist, so the
//! later frames show how a refitted tree decays. Rays: a 320×240 pinhole view of the rest
//! pose's box from +z.

use std::path::PathBuf;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::volume::Aabb;
use bvhrender::bvh::wide::{WideBvh, WideParams};
use bvhrender::bvh::{sah_growth, Bvh};
use bvhrender::geometry::{Primitive, Ray, Triangle};
use bvhrender::render::measure::{on_one_thread, Stopwatch};
use bvhrender::scene;
use glam::Vec3;

fn deform(rest: &[Triangle], b: &Aabb, s: f32) -> Vec<Triangle> {
    let size = b.extent().max_element();
    let c = b.center();
    let f = |p: Vec3| {
        let q = (p - c) / size;
        let a = s * 1.5 * q.y;
        let (sin, cos) = a.sin_cos();
        let q = Vec3::new(cos * q.x - sin * q.z, q.y, sin * q.x + cos * q.z);
        let wave = 0.2 * s * (q.y * 12.0 + s * 6.0).sin();
        c + (q + Vec3::new(wave, 0.0, 0.0)) * size
    };
    rest.iter()
        .map(|t| Triangle::new(f(t.v[0]), f(t.v[1]), f(t.v[2])))
        .collect()
}

fn view(b: &Aabb) -> Vec<Ray> {
    let (w, h) = (320, 240);
    let size = b.extent().max_element();
    let eye = b.center() + Vec3::new(0.0, 0.0, 2.5 * size);
    (0..h)
        .flat_map(|y| {
            (0..w).map(move |x| {
                let target = b.center()
                    + Vec3::new(
                        (x as f32 / w as f32 - 0.5) * size * 1.2,
                        (0.5 - y as f32 / h as f32) * size * 0.9,
                        0.0,
                    );
                Ray::new(eye, (target - eye).normalize())
            })
        })
        .collect()
}

fn time<R>(f: impl FnOnce() -> R) -> (R, f64) {
    let s = Stopwatch::start();
    let r = f();
    (r, s.seconds())
}

/// The best of `ROUNDS` runs (a refit is idempotent on the same vertices, a build is
/// repeatable), so that the other processes of a shared machine hurt both alike.
fn best<R>(mut f: impl FnMut() -> R) -> (R, f64) {
    let (mut r, mut t) = time(&mut f);
    for _ in 1..ROUNDS {
        let (r2, t2) = time(&mut f);
        if t2 < t {
            (r, t) = (r2, t2);
        }
    }
    (r, t)
}

const ROUNDS: usize = 3;

fn main() {
    let mut args = std::env::args().skip(1);
    let frames: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(8);
    let path = args.next().map(PathBuf::from).unwrap_or_else(|| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/meshes/cgal-bunny00.obj")
    });
    if !path.exists() {
        eprintln!("animate: {} is absent, nothing to measure", path.display());
        return;
    }
    let rest = match scene::load(&path) {
        Ok(s) => s.triangles(),
        Err(e) => {
            eprintln!("animate: {e}");
            std::process::exit(1);
        }
    };
    let bounds = rest.iter().fold(Aabb::EMPTY, |b, t| b.union(t.bounds()));
    let rays = view(&bounds);
    println!(
        "{}: {} triangles, {frames} frames, {} rays per frame, one thread (CPU seconds)",
        path.display(),
        rest.len(),
        rays.len()
    );
    on_one_thread(|| run(&rest, &bounds, &rays, frames));
}

fn run(rest: &[Triangle], bounds: &Aabb, rays: &[Ray], frames: usize) {
    let wparams = WideParams::fast_build().build_params;
    let bparams = BuildParams::new();
    let mut wide =
        WideBvh::new(rest, &WideParams::fast_build().with_build_params(wparams)).expect("build");
    let mut binary = Bvh::<Aabb>::build(rest, BuilderKind::BinnedSah, &bparams).expect("build");
    println!(
        "{:>5} | {:>9} {:>9} {:>6} {:>6} {:>9} {:>9} | {:>9} {:>9} {:>6} {:>6}",
        "frame",
        "wrefit ms",
        "wbuild ms",
        "ratio",
        "SAH×",
        "trace ms",
        "fresh ms",
        "brefit ms",
        "bbuild ms",
        "ratio",
        "SAH×"
    );
    let (mut sum_refit, mut sum_build) = (0.0, 0.0);
    for f in 0..frames {
        let s = (f + 1) as f32 / frames as f32;
        let moved = deform(rest, bounds, s);
        let (r, wrefit) = best(|| wide.refit(&moved));
        r.expect("refit");
        let (fresh, wbuild) = best(|| {
            WideBvh::new(&moved, &WideParams::fast_build().with_build_params(wparams))
                .expect("build")
        });
        let wg = wide.sah_growth(&moved, &wparams).expect("build");
        let trace =
            |t: &WideBvh| time(|| rays.iter().filter(|r| t.closest_hit(r).is_some()).count());
        let ((hits_r, trace_refit), (hits_f, trace_fresh)) = (trace(&wide), trace(&fresh));
        assert_eq!(hits_r, hits_f, "a refitted tree answers as a fresh one");
        let (r, brefit) = best(|| binary.refit(&moved));
        r.expect("refit");
        let (_, bbuild) =
            time(|| Bvh::<Aabb>::build(&moved, BuilderKind::BinnedSah, &bparams).expect("build"));
        let bg = sah_growth(&binary, &moved, BuilderKind::BinnedSah, &bparams).expect("build");
        sum_refit += wrefit;
        sum_build += wbuild;
        println!(
            "{f:>5} | {:>9.2} {:>9.2} {:>6.3} {:>6.3} {:>9.2} {:>9.2} | {:>9.2} {:>9.2} {:>6.3} {:>6.3}",
            wrefit * 1e3,
            wbuild * 1e3,
            wrefit / wbuild,
            wg.ratio(),
            trace_refit * 1e3,
            trace_fresh * 1e3,
            brefit * 1e3,
            bbuild * 1e3,
            brefit / bbuild,
            bg.ratio()
        );
    }
    println!(
        "wide tree: refit / build over all frames = {:.3}",
        sum_refit / sum_build
    );
}
