//! Batch queries traced as packets against the single-ray queries, on one thread, same rays,
//! same run (issue #14): best of interleaved rounds, so a loaded machine hurts both alike.
//!
//! ```text
//! cargo run --release --example packets [-- ROUNDS]
//! ```
//!
//! For each scene (the scanned meshes of `../shared/meshes`, framed and close views at
//! 640×480): primary rays in 4×4 tiles and in scanlines, closest hit batched vs one by one;
//! the same rays as occlusion queries; shadow rays towards a point light above the view
//! (from the primary hits, bounded short of the light) batched vs alone; and random
//! directions (the incoherent fallback). Prints MRays/s and the ratios, plus the packet
//! figures (rays per packet, fraction of lanes active at leaves).

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use bvhrender::bvh::volume::Aabb;
use bvhrender::bvh::wide::{NodeWidth, PacketCounts, WideBvh, WideParams};
use bvhrender::bvh::NoCount;
use bvhrender::geometry::{offset_ray_origin, Primitive, Ray, Triangle};
use bvhrender::render::camera::{auto_frame, Camera, CameraOverride, AUTO_FOV_DEGREES};
use bvhrender::render::shade::{POINT_LIGHT_REACH, SHADOW_T_MIN};
use bvhrender::scene;
use glam::Vec3;

const VIEWS: [(&str, &str, Option<&str>); 6] = [
    ("bunny", "meshes/cgal-bunny00.obj", None),
    (
        "bunny-close",
        "meshes/cgal-bunny00.obj",
        Some("from=0.1,0.15,0.95 at=0,0,0 fov=50"),
    ),
    ("armadillo", "meshes/cgal-armadillo.obj", None),
    (
        "armadillo-close",
        "meshes/cgal-armadillo.obj",
        Some("from=30,60,90 at=0,30,0 fov=50"),
    ),
    ("samurai", "meshes/samurai_monastry.obj", None),
    (
        "samurai-close",
        "meshes/samurai_monastry.obj",
        Some("from=30,12,40 at=0,5,0 fov=60"),
    ),
];

fn bounds(tris: &[Triangle]) -> Aabb {
    tris.iter().fold(Aabb::EMPTY, |b, t| b.union(t.bounds()))
}

/// The camera's rays in 4×4 tiles.
fn tiles(camera: &Camera) -> Vec<Ray> {
    let (w, h) = (camera.width(), camera.height());
    let mut rays = Vec::with_capacity((w * h) as usize);
    for ty in (0..h).step_by(4) {
        for tx in (0..w).step_by(4) {
            for y in ty..(ty + 4).min(h) {
                for x in tx..(tx + 4).min(w) {
                    rays.push(camera.ray(x, y));
                }
            }
        }
    }
    rays
}

/// Best seconds of `rounds` interleaved runs of each closure.
fn best_of(rounds: usize, fs: &mut [&mut dyn FnMut() -> usize]) -> Vec<f64> {
    let mut best = vec![f64::INFINITY; fs.len()];
    for _ in 0..rounds {
        for (b, f) in best.iter_mut().zip(fs.iter_mut()) {
            let start = Instant::now();
            black_box(f());
            *b = b.min(start.elapsed().as_secs_f64());
        }
    }
    best
}

fn closest_pair(wide: &WideBvh, rays: &[Ray], rounds: usize) -> (f64, f64) {
    let mut out = vec![None; rays.len()];
    let t = best_of(
        rounds,
        &mut [
            &mut || {
                rays.iter()
                    .filter(|r| wide.closest_hit(r).is_some())
                    .count()
            },
            &mut || {
                wide.closest_hits(rays, &mut out);
                out.iter().filter(|h| h.is_some()).count()
            },
        ],
    );
    (t[0], t[1])
}

fn any_pair(wide: &WideBvh, rays: &[Ray], rounds: usize) -> (f64, f64) {
    let mut out = vec![false; rays.len()];
    let t = best_of(
        rounds,
        &mut [
            &mut || rays.iter().filter(|r| wide.any_hit(r)).count(),
            &mut || {
                wide.any_hits(rays, &mut out);
                out.iter().filter(|&&h| h).count()
            },
        ],
    );
    (t[0], t[1])
}

fn row(what: &str, n: usize, (single, batch): (f64, f64)) {
    let m = |s: f64| n as f64 / s / 1e6;
    println!(
        "  {what:<22} {:>8.2} MRays/s single {:>8.2} batch  ×{:.2}",
        m(single),
        m(batch),
        single / batch
    );
}

fn main() {
    let rounds: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(5);
    let shared = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared");
    if !shared.is_dir() {
        eprintln!(
            "packets: {} is absent, nothing to measure",
            shared.display()
        );
        return;
    }
    let only: Option<String> = std::env::var("PACKETS_SCENES").ok();
    for (name, file, view) in VIEWS {
        if only
            .as_ref()
            .is_some_and(|o| !o.split(',').any(|s| s == name))
        {
            continue;
        }
        let scene = match scene::load(&shared.join(file)) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("packets: {name} skipped: {e}");
                continue;
            }
        };
        let tris = scene.triangles();
        let b = bounds(&tris);
        let framed = auto_frame(b, AUTO_FOV_DEGREES, (640, 480)).unwrap();
        let spec = match view {
            Some(v) => v.parse::<CameraOverride>().unwrap().apply(framed),
            None => scene.camera.unwrap_or(framed),
        };
        let camera = Camera::from_spec(&spec, (640, 480)).unwrap();
        let primary = tiles(&camera);
        let scan: Vec<Ray> = (0..480)
            .flat_map(|y| (0..640).map(move |x| (x, y)))
            .map(|(x, y)| camera.ray(x, y))
            .collect();
        for width in [NodeWidth::Eight, NodeWidth::Four] {
            let wide = WideBvh::new(&tris, &WideParams::fast_build().with_width(width)).unwrap();
            // Shadow rays towards a point light above and behind the eye.
            let light = b.center()
                + (spec_from(&camera) - b.center()) * 0.5
                + Vec3::Y * b.extent().length();
            let mut shadow = Vec::new();
            for r in &primary {
                let Some(h) = wide.closest_hit(r) else {
                    continue;
                };
                let (p, err) = tris[h.prim as usize].hit_point(r, &h.prim_hit());
                let n = h.facing(r.dir);
                let d = light - p;
                let l = d.normalize_or_zero();
                if n.dot(l) <= 0.0 {
                    continue;
                }
                let o = offset_ray_origin(p, err, n);
                shadow.push(Ray::with_interval(
                    o,
                    l,
                    SHADOW_T_MIN,
                    d.length() * POINT_LIGHT_REACH,
                ));
            }
            let mut seed = 0x2545_f491_4f6c_dd1du64;
            let mut unit = move || {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                (seed >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
            };
            let random: Vec<Ray> = (0..100_000)
                .map(|_| {
                    let o = b.center() + Vec3::new(unit(), unit(), unit()) * b.extent() * 0.5;
                    Ray::new(o, Vec3::new(unit(), unit(), unit()))
                })
                .collect();
            let hits = primary
                .iter()
                .filter(|r| wide.closest_hit(r).is_some())
                .count();
            let mut counts = PacketCounts::default();
            let mut out = vec![None; primary.len()];
            wide.closest_hits_counted(&primary, &mut out, &mut NoCount, &mut counts);
            let mut shadow_counts = PacketCounts::default();
            let mut occl = vec![false; shadow.len()];
            wide.any_hits_counted(&shadow, &mut occl, &mut NoCount, &mut shadow_counts);
            println!(
                "{name} ({} triangles, {}-wide): {} primary rays, {:.0} % hit; {} shadow rays",
                tris.len(),
                wide.arity(),
                primary.len(),
                100.0 * hits as f64 / primary.len() as f64,
                shadow.len()
            );
            println!(
                "  packets: primary {:.2} rays/packet, {:.0} % in packets, {:.0} % lanes active at leaves; shadow {:.2}, {:.0} %, {:.0} %",
                counts.rays_per_packet(),
                100.0 * counts.packet_fraction(),
                100.0 * counts.leaf_activity(),
                shadow_counts.rays_per_packet(),
                100.0 * shadow_counts.packet_fraction(),
                100.0 * shadow_counts.leaf_activity()
            );
            row(
                "closest, 4x4 tiles",
                primary.len(),
                closest_pair(&wide, &primary, rounds),
            );
            row(
                "closest, scanlines",
                scan.len(),
                closest_pair(&wide, &scan, rounds),
            );
            row(
                "any, primary tiles",
                primary.len(),
                any_pair(&wide, &primary, rounds),
            );
            row(
                "any, point-light",
                shadow.len(),
                any_pair(&wide, &shadow, rounds),
            );
            row(
                "closest, random",
                random.len(),
                closest_pair(&wide, &random, rounds),
            );
            row(
                "any, random",
                random.len(),
                any_pair(&wide, &random, rounds),
            );
        }
    }
}

/// The eye of a camera: the origin of its rays.
fn spec_from(camera: &Camera) -> Vec3 {
    camera.ray(0, 0).origin
}
