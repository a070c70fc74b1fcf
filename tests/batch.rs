//! Batch queries (`WideBvh::closest_hits` / `any_hits`, `Bvh::closest_hits` / `any_hits`)
//! against the single-ray queries, the oracle here: every ray's answer bit for bit (`t`, `u`,
//! `v`, normal, primitive), for camera tiles and scanlines, random directions, rays with
//! `t_min > 0`, bounded shadow rays, degenerate and axis-parallel directions, batches of
//! 0, 1, 15, 16 and 17 rays, in both node widths.

mod common;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::volume::Aabb;
use bvhrender::bvh::wide::{NodeWidth, PacketCounts, WideBvh, WideParams};
use bvhrender::bvh::{Bvh, NoCount};
use bvhrender::geometry::{Hit, Ray, Triangle};
use common::Rng;
use glam::Vec3;

/// Both widths (the 8-wide one falls back to 4 without AVX2, which tests the same again).
const WIDTHS: [NodeWidth; 2] = [NodeWidth::Four, NodeWidth::Eight];

/// Every bit of a hit.
fn bits(h: &Option<Hit>) -> Option<(u32, u32, u32, u32, [u32; 3])> {
    h.map(|h| {
        (
            h.prim,
            h.t.to_bits(),
            h.u.to_bits(),
            h.v.to_bits(),
            h.normal.to_array().map(f32::to_bits),
        )
    })
}

/// Batch answers against single-ray answers, both queries; returns what the batch did.
fn check(wide: &WideBvh, rays: &[Ray], what: &str) -> PacketCounts {
    let mut closest = vec![None; rays.len()];
    let mut any = vec![false; rays.len()];
    let mut counts = PacketCounts::default();
    wide.closest_hits_counted(rays, &mut closest, &mut NoCount, &mut counts);
    wide.any_hits(rays, &mut any);
    for (i, r) in rays.iter().enumerate() {
        assert_eq!(
            bits(&closest[i]),
            bits(&wide.closest_hit(r)),
            "{what}: closest hit of ray {i} ({r:?})"
        );
        assert_eq!(
            any[i],
            wide.any_hit(r),
            "{what}: any hit of ray {i} ({r:?})"
        );
    }
    counts
}

fn soup(n: usize, rng: &mut Rng) -> Vec<Triangle> {
    (0..n)
        .map(|_| {
            let c = rng.vec3(-10.0, 10.0);
            Triangle::new(
                c + rng.vec3(-1.5, 1.5),
                c + rng.vec3(-1.5, 1.5),
                c + rng.vec3(-1.5, 1.5),
            )
        })
        .collect()
}

/// Pinhole camera rays at `eye` looking at `at`, `w × h` pixels, in pixel order `(x, y)`.
fn camera(eye: Vec3, at: Vec3, w: u32, h: u32, fov: f32) -> impl Fn(u32, u32) -> Ray {
    let f = (at - eye).normalize();
    let r = f.cross(Vec3::Y).normalize();
    let u = r.cross(f);
    let s = (fov * 0.5).tan();
    move |x, y| {
        let px = ((x as f32 + 0.5) / w as f32 * 2.0 - 1.0) * s * w as f32 / h as f32;
        let py = (1.0 - (y as f32 + 0.5) / h as f32 * 2.0) * s;
        Ray::new(eye, (f + px * r + py * u).normalize())
    }
}

/// The camera's rays in 4×4 tiles (row-major inside a tile), as a renderer passes them.
fn tiles(cam: &impl Fn(u32, u32) -> Ray, w: u32, h: u32) -> Vec<Ray> {
    let mut rays = Vec::new();
    for ty in (0..h).step_by(4) {
        for tx in (0..w).step_by(4) {
            for y in ty..(ty + 4).min(h) {
                for x in tx..(tx + 4).min(w) {
                    rays.push(cam(x, y));
                }
            }
        }
    }
    rays
}

fn scanlines(cam: &impl Fn(u32, u32) -> Ray, w: u32, h: u32) -> Vec<Ray> {
    (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| cam(x, y))
        .collect()
}

/// Shadow rays from the closest hits of `rays` towards a point light, bounded short of it.
fn shadow_rays(wide: &WideBvh, rays: &[Ray], light: Vec3) -> Vec<Ray> {
    rays.iter()
        .filter_map(|r| {
            let h = wide.closest_hit(r)?;
            let p = r.origin + r.dir * h.t + h.normal * 1e-3 * h.normal.dot(-r.dir).signum();
            let d = light - p;
            Some(Ray::with_interval(
                p,
                d.normalize(),
                1e-4,
                d.length() * 0.9999,
            ))
        })
        .collect()
}

fn builds(tris: &[Triangle]) -> Vec<(NodeWidth, WideBvh)> {
    WIDTHS
        .iter()
        .map(|&w| {
            let b = WideBvh::new(tris, &WideParams::fast_build().with_width(w)).unwrap();
            (w, b)
        })
        .collect()
}

#[test]
fn tiles_scanlines_and_shadow_rays_match_single_rays() {
    let mut rng = Rng(14);
    let tris = soup(3000, &mut rng);
    for (width, wide) in builds(&tris) {
        let cam = camera(Vec3::new(3.0, 4.0, -30.0), Vec3::ZERO, 64, 48, 0.9);
        let tiled = tiles(&cam, 64, 48);
        let c = check(&wide, &tiled, &format!("{width:?} tiles"));
        if NodeWidth::eight_available() {
            assert!(
                c.packet_fraction() > 0.8, // groups where the view crosses an octant or the dominant axis go alone
                "tiles should go in packets: {c:?}"
            );
        }
        check(
            &wide,
            &scanlines(&cam, 64, 48),
            &format!("{width:?} scanlines"),
        );
        // From inside the soup: most rays hit near, some leave.
        let inside = camera(
            Vec3::new(0.5, 0.2, -1.0),
            Vec3::new(3.0, 1.0, 9.0),
            40,
            40,
            1.5,
        );
        check(
            &wide,
            &tiles(&inside, 40, 40),
            &format!("{width:?} inside tiles"),
        );
        let shadows = shadow_rays(&wide, &tiled, Vec3::new(20.0, 30.0, -10.0));
        assert!(shadows.len() > 200);
        check(&wide, &shadows, &format!("{width:?} point-light shadows"));
        // A directional light: parallel, unbounded.
        let dir: Vec<Ray> = shadows
            .iter()
            .map(|r| {
                Ray::with_interval(
                    r.origin,
                    Vec3::new(0.3, 0.8, -0.5).normalize(),
                    1e-4,
                    f32::INFINITY,
                )
            })
            .collect();
        check(&wide, &dir, &format!("{width:?} directional shadows"));
    }
}

#[test]
fn random_directions_and_t_min_above_zero() {
    let mut rng = Rng(7);
    let tris = soup(2000, &mut rng);
    for (width, wide) in builds(&tris) {
        let random: Vec<Ray> = (0..4000)
            .map(|_| Ray::new(rng.vec3(-12.0, 12.0), rng.unit()))
            .collect();
        let c = check(&wide, &random, &format!("{width:?} random"));
        assert!(
            c.packet_fraction() < 0.05,
            "random rays should go alone: {c:?}"
        );
        let cam = camera(Vec3::new(0.0, 0.0, -25.0), Vec3::ZERO, 48, 48, 0.8);
        for t_min in [1.0, 20.0, 26.0, 30.0] {
            let rays: Vec<Ray> = tiles(&cam, 48, 48)
                .into_iter()
                .map(|r| Ray::with_interval(r.origin, r.dir, t_min, f32::INFINITY))
                .collect();
            check(&wide, &rays, &format!("{width:?} t_min {t_min}"));
            let bounded: Vec<Ray> = rays
                .iter()
                .map(|r| Ray::with_interval(r.origin, r.dir, t_min, t_min + 4.0))
                .collect();
            check(&wide, &bounded, &format!("{width:?} [{t_min}, {t_min}+4]"));
        }
        // Negative t_min: the general widening (rays start behind their origin).
        let back: Vec<Ray> = tiles(&cam, 48, 48)
            .into_iter()
            .map(|r| Ray::with_interval(r.origin + r.dir * 25.0, r.dir, -8.0, 3.0))
            .collect();
        check(&wide, &back, &format!("{width:?} negative t_min"));
    }
}

/// The unit squares of [-8, 8]² in z = 0, two triangles each, then `n` of [`soup`].
fn grid_and_soup(n: usize, rng: &mut Rng) -> Vec<Triangle> {
    let mut tris = Vec::new();
    for i in -8..8 {
        for j in -8..8 {
            let (x, y) = (i as f32, j as f32);
            let p = |a: f32, b: f32| Vec3::new(x + a, y + b, 0.0);
            tris.push(Triangle::new(p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0)));
            tris.push(Triangle::new(p(0.0, 0.0), p(1.0, 1.0), p(0.0, 1.0)));
        }
    }
    tris.extend(soup(n, rng));
    tris
}

#[test]
fn degenerate_and_axis_parallel_directions() {
    // A grid of unit squares in z = 0 (shared edges and vertices), plus a soup above it.
    let tris = grid_and_soup(300, &mut Rng(3));
    for (width, wide) in builds(&tris) {
        let mut rays = Vec::new();
        // Straight down the z axis through vertices and edges, in coherent runs of 16.
        for y in -16..16 {
            for x in -8..8 {
                let o = Vec3::new(x as f32 * 0.5, y as f32 * 0.5, 20.0);
                rays.push(Ray::new(o, -Vec3::Z));
            }
        }
        // −0 and +0 components, origins on slab planes, and along x and y.
        for k in 0..32 {
            let z = if k % 2 == 0 { 0.0 } else { -0.0 };
            let o = Vec3::new(k as f32 * 0.25 - 4.0, 1.0, 5.0);
            rays.push(Ray::new(o, Vec3::new(z, z, -1.0)));
        }
        for k in 0..32 {
            rays.push(Ray::new(
                Vec3::new(-20.0, k as f32 * 0.5 - 8.0, 0.0),
                Vec3::X,
            ));
        }
        for k in 0..32 {
            rays.push(Ray::new(
                Vec3::new(k as f32 * 0.5 - 8.0, 20.0, 0.5),
                -Vec3::Y,
            ));
        }
        // Invalid rays mixed into a coherent run: they hit nothing, the others are untouched.
        for k in 0..16 {
            let o = Vec3::new(k as f32 * 0.3, 0.1, 10.0);
            let dir = match k {
                3 => Vec3::ZERO,
                7 => Vec3::new(f32::NAN, 0.0, -1.0),
                11 => Vec3::new(0.0, 0.0, f32::INFINITY),
                _ => -Vec3::Z,
            };
            rays.push(Ray::new(o, dir));
        }
        let mut empty_range = Ray::new(Vec3::new(0.2, 0.2, 10.0), -Vec3::Z);
        empty_range.t_min = 5.0;
        empty_range.t_max = 4.0;
        rays.push(empty_range);
        check(&wide, &rays, &format!("{width:?} degenerate"));
    }
}

#[test]
fn batch_sizes_around_a_packet() {
    let mut rng = Rng(99);
    let tris = soup(1500, &mut rng);
    let cam = camera(Vec3::new(1.0, -2.0, -28.0), Vec3::ZERO, 32, 32, 0.9);
    let rays = tiles(&cam, 32, 32);
    for (width, wide) in builds(&tris) {
        for n in [0, 1, 2, 3, 4, 5, 7, 8, 9, 15, 16, 17, 31, 33] {
            for start in [0, 5, 300] {
                check(
                    &wide,
                    &rays[start..start + n],
                    &format!("{width:?} {n} rays from {start}"),
                );
            }
        }
    }
    // An empty tree answers every ray with a miss.
    let empty = WideBvh::new::<Triangle>(&[], &WideParams::fast_build()).unwrap();
    check(&empty, &rays[..17], "empty tree");
}

#[test]
fn generic_tree_batches_are_its_single_rays() {
    let mut rng = Rng(5);
    let tris = soup(800, &mut rng);
    let bvh = Bvh::<Aabb>::build(&tris, BuilderKind::Sah, &BuildParams::new()).unwrap();
    let cam = camera(Vec3::new(0.0, 0.0, -25.0), Vec3::ZERO, 16, 16, 0.9);
    for n in [0, 1, 15, 16, 17, 256] {
        let rays = &tiles(&cam, 16, 16)[..n];
        let mut closest = vec![None; n];
        let mut any = vec![false; n];
        bvh.closest_hits(&tris, rays, &mut closest);
        bvh.any_hits(&tris, rays, &mut any);
        for (i, r) in rays.iter().enumerate() {
            assert_eq!(
                bits(&closest[i]),
                bits(&bvh.closest_hit(&tris, r)),
                "generic ray {i}"
            );
            assert_eq!(any[i], bvh.any_hit(&tris, r), "generic any ray {i}");
        }
    }
}

/// The scanned meshes (skipped without `../shared`): close views where most rays hit, tiles
/// and shadow rays, both widths.
#[test]
fn scanned_meshes_match_single_rays() {
    let Some(dir) = common::shared_dir("batch") else {
        return;
    };
    for name in ["cgal-bunny00.obj", "cgal-armadillo.obj"] {
        let path = dir.join("meshes").join(name);
        let Ok(text) = std::fs::read_to_string(&path) else {
            eprintln!("batch: skipped {}, not readable", path.display());
            continue;
        };
        let tris = common::read_obj(&text, name);
        let bounds = common::bounds_of(&tris);
        let c = bounds.center();
        let r = bounds.extent().length();
        for (width, wide) in builds(&tris) {
            let cam = camera(c + Vec3::new(0.3, 0.2, 1.0) * r * 0.9, c, 96, 72, 0.6);
            let rays = tiles(&cam, 96, 72);
            check(&wide, &rays, &format!("{name} {width:?} tiles"));
            let shadows = shadow_rays(&wide, &rays, c + Vec3::new(1.0, 2.0, 1.5) * r);
            check(&wide, &shadows, &format!("{name} {width:?} shadows"));
        }
    }
}

/// Rays of one packet in every way the 8-wide culling loops must stay conservative:
/// tiles that straddle a sign change of a direction component (mixed octants, which go ray
/// by ray), lanes parallel to an axis with origins on the boxes' planes (`0·∞` in the
/// slab test), lanes of one packet with different `t_max` (and some already closer than
/// any hit), origins spread apart, and short packets at a batch's end; both widths.
#[test]
fn culled_packets_stay_the_single_rays() {
    // The unit grid in z = 0 puts box planes at integers; a soup above it.
    let mut rng = Rng(25);
    let tris = grid_and_soup(1200, &mut rng);
    for (width, wide) in builds(&tris) {
        // Straight at the centre: the middle tiles hold both signs of x and y.
        // 30 pixels: the tiles at 12..16 straddle the centre.
        let cam = camera(Vec3::new(0.0, 0.0, -30.0), Vec3::ZERO, 30, 30, 0.9);
        let c = check(
            &wide,
            &tiles(&cam, 30, 30),
            &format!("{width:?} centred tiles"),
        );
        if NodeWidth::eight_available() {
            assert!(c.single_rays > 0 && c.packets > 0, "{c:?}");
        }
        // Eight lanes alternating the sign of x: one incoherent group.
        let mixed: Vec<Ray> = (0..8)
            .map(|k| {
                let sx = if k % 2 == 0 { 0.05 } else { -0.05 };
                Ray::new(Vec3::new(0.5, 0.5, 20.0), Vec3::new(sx, 0.01, -1.0))
            })
            .collect();
        check(&wide, &mixed, &format!("{width:?} mixed signs"));
        // Axis-parallel lanes: x (and for half the lanes y) exactly zero, origins on the
        // grid's planes, others just off them; one direction sign throughout.
        let mut parallel = Vec::new();
        for k in 0..64 {
            let x = (k % 8) as f32 - 4.0 + if k % 3 == 0 { 0.0 } else { 0.25 };
            let y = (k / 8) as f32 - 4.0;
            let dy = if k % 2 == 0 { 0.0 } else { 0.002 * k as f32 };
            parallel.push(Ray::new(Vec3::new(x, y, 12.0), Vec3::new(0.0, dy, -1.0)));
        }
        let c = check(&wide, &parallel, &format!("{width:?} axis-parallel lanes"));
        if NodeWidth::eight_available() {
            assert!(c.packets > 0, "parallel lanes should make packets: {c:?}");
        }
        // Along x through the grid's plane z = 0 (every lane on a plane of every box).
        let along: Vec<Ray> = (0..24)
            .map(|k| Ray::new(Vec3::new(-20.0, k as f32 * 0.5 - 6.0, 0.0), Vec3::X))
            .collect();
        check(&wide, &along, &format!("{width:?} in the plane"));
        // Different ranges in one packet: t_max around the hits, some below every hit.
        let ranged: Vec<Ray> = tiles(&cam, 30, 30)
            .into_iter()
            .enumerate()
            .map(|(i, r)| {
                let t_max = [5.0, 25.0, 28.0, 29.5, 30.0, 31.0, 40.0, f32::INFINITY][i % 8];
                Ray::with_interval(r.origin, r.dir, (i % 3) as f32 * 0.5, t_max)
            })
            .collect();
        check(&wide, &ranged, &format!("{width:?} ranges per lane"));
        // Origins spread over the soup, directions nearly shared: a wide frustum.
        let spread: Vec<Ray> = (0..256)
            .map(|_| {
                let d = Vec3::new(0.2, 0.3, -1.0) + rng.vec3(-0.05, 0.05);
                Ray::new(rng.vec3(-10.0, 10.0) + Vec3::Z * 12.0, d.normalize())
            })
            .collect();
        check(&wide, &spread, &format!("{width:?} spread origins"));
        // Short packets at the end of a batch: 4 to 7 rays.
        let rays = tiles(&cam, 30, 30);
        for n in 12..16 {
            check(&wide, &rays[500..500 + n], &format!("{width:?} {n} rays"));
        }
    }
}
