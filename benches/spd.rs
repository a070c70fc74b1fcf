//! The SPD scenes on the fast path (issue #19): the sphereflakes, `mount`, and the cone
//! scenes `rings`, `tree` and `gears`, each traced on its own camera's rays (512 × 512, the
//! file's camera) and on the shadow rays of its first hits, one thread, same rays, same run.
//!
//! Contenders:
//! - `generic`: today's generic tree over the shapes (`Bvh<Aabb>`, binned SAH, ordered
//!   traversal), the renderer's layout for these scenes before issue #19;
//! - `wide`: [`WideBvh::new`] over the shapes, mixed leaves (the renderer's default layout now);
//! - `embree-medium` (with `--features bench-embree`): Embree 3, triangles as a triangle mesh
//!   and spheres as its own sphere primitive (`RTC_GEOMETRY_TYPE_SPHERE_POINT`), medium build
//!   quality, single rays. Embree has no open cone: its linear curves are round or capped
//!   tubes, another surface, so on a scene with cones Embree is not run and the cone scenes
//!   are compared with the generic tree only.
//!
//! Before timing, every contender's answers are checked on every ray: ours against the
//! generic tree exactly (the same `t` and primitive), Embree's to the same primitive or a `t`
//! within 1e-4 relative (its sphere and triangle tests round differently).
//!
//! Run: `cargo bench --bench spd` (add `--features bench-embree` for Embree). The table is
//! best-of-`SPD_ROUNDS` (default 5) interleaved rounds; `SPD_SCENES=balls4,mount` limits the
//! scenes.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::traverse::{NoCount, Ordered};
use bvhrender::bvh::volume::Aabb;
use bvhrender::bvh::wide::{WideBvh, WideParams};
use bvhrender::bvh::Bvh;
use bvhrender::geometry::{Ray, Shape};
use bvhrender::render::camera::{resolve, CameraOverride};
use bvhrender::scene::{self, Scene};

#[cfg(feature = "bench-embree")]
#[allow(dead_code)]
mod embree;
mod support;
use support::view_rays;

const SCENES: [&str; 6] = ["balls4", "balls5", "mount", "rings", "tree", "gears"];
const SIZE: u32 = 512;

fn spd_dir() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/spd");
    dir.is_dir().then_some(dir)
}

/// The camera rays at 512 × 512, and a shadow ray towards the first light from each first
/// hit that faces it (as the renderer casts them).
fn rays(scene: &Scene, reference: &Bvh<Aabb>) -> (Vec<Ray>, Vec<Ray>) {
    let camera = resolve(scene, &CameraOverride::default(), Some((SIZE, SIZE)))
        .unwrap_or_else(|(origin, e)| panic!("{origin}: {e}"));
    let light = scene.lights.first().map(|l| l.kind);
    view_rays(&scene.shapes, &camera, light, reference)
}

/// A closest-hit query: `(t, shape index)`.
type Closest<'a> = Box<dyn Fn(&Ray) -> Option<(f32, u32)> + 'a>;

/// One contender: its closest-hit and any-hit queries over a scene.
struct Contender<'a> {
    name: &'static str,
    closest: Closest<'a>,
    any: Box<dyn Fn(&Ray) -> bool + 'a>,
    /// Whether its answers must equal the generic tree's exactly.
    exact: bool,
}

/// Checks `c` against the generic tree's answers: ours must agree on every ray, bit for bit;
/// Embree, whose sphere and triangle tests round differently, to the same primitive or a `t`
/// within 1e-4 relative, on all but one ray in a thousand (grazing rays at silhouettes and
/// shadow rays leaving a surface may go either way under other rounding).
fn check(c: &Contender<'_>, name: &str, primary: &[Ray], shadow: &[Ray], want: &Answers) {
    let same = |got: Option<(f32, u32)>, want: Option<(f32, u32)>| match (got, want) {
        (None, None) => true,
        (Some(a), Some(b)) if c.exact => a.0.to_bits() == b.0.to_bits() && a.1 == b.1,
        (Some(a), Some(b)) => a.1 == b.1 || (a.0 - b.0).abs() <= 1e-4 * b.0.abs().max(1.0),
        _ => false,
    };
    let closest_wrong: Vec<usize> = (0..primary.len())
        .filter(|&i| !same((c.closest)(&primary[i]), want.closest[i]))
        .collect();
    let shadow_wrong = shadow
        .iter()
        .zip(&want.any)
        .filter(|(r, &w)| (c.any)(r) != w)
        .count();
    let allowed = |n: usize, of: usize| if c.exact { n == 0 } else { n * 1000 <= of };
    if let Some(&i) = closest_wrong.first() {
        assert!(
            allowed(closest_wrong.len(), primary.len()),
            "{name}: {} differs from the generic tree on {} camera rays, first {i}: {:?} vs {:?}",
            c.name,
            closest_wrong.len(),
            (c.closest)(&primary[i]),
            want.closest[i]
        );
    }
    assert!(
        allowed(shadow_wrong, shadow.len()),
        "{name}: {} differs on {shadow_wrong} of {} shadow rays",
        c.name,
        shadow.len()
    );
    if closest_wrong.len() + shadow_wrong > 0 {
        eprintln!(
            "{name}: {} answers differently on {} camera and {shadow_wrong} shadow rays (rounding)",
            c.name,
            closest_wrong.len()
        );
    }
}

struct Answers {
    closest: Vec<Option<(f32, u32)>>,
    any: Vec<bool>,
}

/// Best-of-`rounds` seconds of each contender over `rays`, rounds interleaved.
fn best_times(contenders: &[Contender<'_>], rays: &[Ray], rounds: usize, any: bool) -> Vec<f64> {
    let mut best = vec![f64::INFINITY; contenders.len()];
    for _ in 0..rounds {
        for (k, c) in contenders.iter().enumerate() {
            let start = Instant::now();
            let mut n = 0usize;
            for r in rays {
                n += if any {
                    usize::from((c.any)(black_box(r)))
                } else {
                    usize::from((c.closest)(black_box(r)).is_some())
                };
            }
            black_box(n);
            best[k] = best[k].min(start.elapsed().as_secs_f64());
        }
    }
    best
}

fn main() {
    // `cargo bench` passes `--bench`; nothing else is read from the arguments.
    let Some(dir) = spd_dir() else {
        eprintln!("spd bench: ../shared/spd is absent; nothing to measure");
        return;
    };
    let rounds: usize = std::env::var("SPD_ROUNDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let only: Option<Vec<String>> = std::env::var("SPD_SCENES")
        .ok()
        .map(|s| s.split(',').map(str::to_owned).collect());
    #[cfg(feature = "bench-embree")]
    let device = embree::Device::new(1);
    println!("| scene | primitives | query | contender | MRays/s | × generic | × Embree |");
    println!("| --- | --- | --- | --- | ---: | ---: | ---: |");
    for name in SCENES {
        if only.as_ref().is_some_and(|o| !o.iter().any(|s| s == name)) {
            continue;
        }
        let scene = scene::load(&dir.join(format!("{name}.nff")))
            .unwrap_or_else(|e| panic!("{name}.nff: {e}"));
        run_scene(name, &scene, rounds, {
            #[cfg(feature = "bench-embree")]
            {
                &device
            }
            #[cfg(not(feature = "bench-embree"))]
            {
                &()
            }
        });
    }
}

#[cfg(feature = "bench-embree")]
type Peer = embree::Device;
#[cfg(not(feature = "bench-embree"))]
type Peer = ();

fn run_scene(name: &str, scene: &Scene, rounds: usize, peer: &Peer) {
    let shapes = &scene.shapes;
    let params = BuildParams::default();
    let t = Instant::now();
    let generic: Bvh<Aabb> = BuilderKind::BinnedSah
        .build(shapes, &params)
        .expect("the SPD scenes build");
    let generic_build = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let wide = WideBvh::new(shapes, &WideParams::fast_build()).expect("the SPD scenes build");
    let wide_build = t.elapsed().as_secs_f64();
    let (primary, shadow) = rays(scene, &generic);
    let kinds = describe(shapes);
    eprintln!(
        "{name}: {kinds}; build generic {:.1} ms, wide {:.1} ms; {} camera rays, {} shadow rays",
        generic_build * 1e3,
        wide_build * 1e3,
        primary.len(),
        shadow.len()
    );
    let has_cones = shapes.iter().any(|s| matches!(s, Shape::Cone(_)));
    #[cfg(feature = "bench-embree")]
    let embree_scene = (!has_cones).then(|| peer.mixed_scene(shapes));
    #[cfg_attr(not(feature = "bench-embree"), allow(unused_mut))]
    let mut contenders = vec![
        Contender {
            name: "generic",
            closest: Box::new(|r: &Ray| {
                generic
                    .closest_hit_with::<Ordered, _, _>(shapes, r, &mut NoCount)
                    .map(|h| (h.t, h.prim))
            }),
            any: Box::new(|r: &Ray| generic.any_hit_with::<Ordered, _, _>(shapes, r, &mut NoCount)),
            exact: true,
        },
        Contender {
            name: "wide",
            closest: Box::new(|r: &Ray| wide.closest_hit(r).map(|h| (h.t, h.prim))),
            any: Box::new(|r: &Ray| wide.any_hit(r)),
            exact: true,
        },
    ];
    #[cfg(feature = "bench-embree")]
    if let Some(e) = &embree_scene {
        contenders.push(Contender {
            name: "embree-medium",
            closest: Box::new(|r: &Ray| e.closest_hit(r)),
            any: Box::new(|r: &Ray| e.any_hit(r)),
            exact: false,
        });
    }
    #[cfg(not(feature = "bench-embree"))]
    let _ = (peer, has_cones);
    let want = Answers {
        closest: primary.iter().map(|r| (contenders[0].closest)(r)).collect(),
        any: shadow.iter().map(|r| (contenders[0].any)(r)).collect(),
    };
    for c in &contenders[1..] {
        check(c, name, &primary, &shadow, &want);
    }
    for (query, rays, any) in [("closest", &primary, false), ("shadow", &shadow, true)] {
        let times = best_times(&contenders, rays, rounds, any);
        let embree = contenders.iter().position(|c| c.name == "embree-medium");
        for (k, c) in contenders.iter().enumerate() {
            let mrays = rays.len() as f64 / times[k] / 1e6;
            let vs_embree =
                embree.map_or("—".to_owned(), |e| format!("{:.2}", times[e] / times[k]));
            println!(
                "| {name} | {kinds} | {query} | {} | {mrays:.2} | {:.2} | {vs_embree} |",
                c.name,
                times[0] / times[k]
            );
        }
    }
}

/// "7381 spheres + 2 triangles", in the order triangles, spheres, cones.
fn describe(shapes: &[Shape]) -> String {
    let count = |f: fn(&Shape) -> bool| shapes.iter().filter(|s| f(s)).count();
    let parts = [
        (count(|s| matches!(s, Shape::Triangle(_))), "triangles"),
        (count(|s| matches!(s, Shape::Sphere(_))), "spheres"),
        (count(|s| matches!(s, Shape::Cone(_))), "cones"),
    ];
    let words: Vec<String> = parts
        .iter()
        .filter(|(n, _)| *n > 0)
        .map(|(n, w)| format!("{n} {w}"))
        .collect();
    words.join(" + ")
}
