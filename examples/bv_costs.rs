//! What each bounding-volume kind costs, measured: the lecture's `T = n·B + m'·l` per kind.
//!
//! ```text
//! cargo run --release --example bv_costs                        # SPD scenes and two meshes
//! cargo run --release --no-default-features --example bv_costs  # the meshes only
//! cargo run --release --example bv_costs -- a.nff b.obj         # chosen files
//! ```
//!
//! The SPD scenes (`../shared/spd/*.nff`) need the NFF loader, `bvhrender::scene::load`,
//! which comes with the `render` feature; the meshes (`../shared/meshes/npm-bunny.obj` and
//! `cgal-armadillo.obj`) are read by a small `v`/`f` reader here, so they work without it.
//! `BV_COSTS_RAYS=n` sets the square root of the number of primary rays (default 64, so 4096).
//!
//! For every scene and kind the tree is built with the full-sweep SAH, the camera's primary
//! rays are traced with the ordered traversal (closest hit), and the table gives per ray:
//!
//! - `n`: ray–BV tests, `m`: of those, hits, `p`: ray–primitive tests;
//! - `B`: ns per ray–BV test and `l`: ns per ray–primitive test, timed in tight loops over
//!   the tests an unpruned walk of the tree makes for a sample of 512 of the rays (every
//!   child of every node the ray enters, every primitive of every leaf it enters): the mix of
//!   hits and near misses a traversal meets, without its bookkeeping;
//! - `model`: `n·B + p·l`, against the measured traversal time per ray (`measured`), and the
//!   build time.
//!
//! Every timing is the fastest of three runs of about 20 ms (`render::measure::ns_per_item`, as the trade report times them), to shed the noise of a busy
//! machine; it is still a single-threaded wall-clock figure, to be read as a ratio between
//! kinds more than as an absolute.

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Instant;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::traverse::{Counts, NoCount, Ordered, Traversal};
use bvhrender::bvh::volume::{Aabb, BoundingVolume, BvKind};
use bvhrender::bvh::Bvh;
use bvhrender::geometry::{Primitive, Ray, Shape, Triangle};
use bvhrender::render::measure::{ns_per_item, test_costs};
use glam::Vec3;

// The generated torus that `tests/volumes.rs` falls back on too.
#[path = "../tests/common/torus.rs"]
mod torus;
use torus::torus;

/// Seconds each timed loop repeats for (the fastest of three such runs counts).
const LOOP_SECONDS: f64 = 0.02;

/// A scene to measure: its primitives and where to look from.
struct Input {
    name: String,
    prims: Vec<Shape>,
    /// `(from, at, up, vertical fov in degrees)`.
    camera: Option<(Vec3, Vec3, Vec3, f32)>,
}

/// One row of a table.
struct Row {
    kind: BvKind,
    counts: Counts,
    rays: usize,
    bv_ns: f64,
    prim_ns: f64,
    traverse_ns: f64,
    build_ms: f64,
}

fn main() {
    let args: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    let side = std::env::var("BV_COSTS_RAYS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(64usize);
    let inputs: Vec<Input> = if args.is_empty() {
        default_inputs()
    } else {
        args.iter().filter_map(|p| load(p)).collect()
    };
    println!(
        "# Bounding-volume costs (SAH, ordered traversal, {} primary rays)\n",
        side * side
    );
    for input in &inputs {
        report(input, side);
    }
}

/// The SPD scenes (with the `render` feature) and the two meshes, those that are present.
fn default_inputs() -> Vec<Input> {
    let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared");
    let mut paths: Vec<PathBuf> = std::fs::read_dir(shared.join("spd"))
        .map(|dir| {
            dir.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|e| e == "nff"))
                .collect()
        })
        .unwrap_or_default();
    paths.sort();
    if !cfg!(feature = "render") && !paths.is_empty() {
        eprintln!("note: the SPD scenes need the NFF loader (the `render` feature); skipped");
        paths.clear();
    }
    paths.extend(["npm-bunny.obj", "cgal-armadillo.obj"].map(|m| shared.join("meshes").join(m)));
    let inputs: Vec<Input> = paths.iter().filter_map(|p| load(p)).collect();
    if inputs.is_empty() {
        eprintln!(
            "note: {} is absent; measuring a generated torus",
            shared.display()
        );
        return vec![Input {
            name: "torus (generated)".into(),
            prims: torus(256, 64).into_iter().map(Shape::Triangle).collect(),
            camera: None,
        }];
    }
    inputs
}

/// Reads an OBJ mesh here, anything else through the crate's loaders (`render` feature).
fn load(path: &Path) -> Option<Input> {
    let name = path.file_name()?.to_string_lossy().into_owned();
    if path.extension().is_some_and(|e| e == "obj") {
        let text = std::fs::read_to_string(path).ok()?;
        return Some(Input {
            name,
            prims: read_obj(&text),
            camera: None,
        });
    }
    load_scene(path, name)
}

#[cfg(feature = "render")]
fn load_scene(path: &Path, name: String) -> Option<Input> {
    match bvhrender::scene::load(path) {
        Ok(scene) => Some(Input {
            name,
            prims: scene.shapes,
            camera: scene.camera.map(|c| (c.from, c.at, c.up, c.fov_degrees)),
        }),
        Err(e) => {
            eprintln!("note: {e}; skipped");
            None
        }
    }
}

#[cfg(not(feature = "render"))]
fn load_scene(path: &Path, _: String) -> Option<Input> {
    eprintln!(
        "note: {} needs the scene loaders (the `render` feature); skipped",
        path.display()
    );
    None
}

/// A minimal OBJ reader: `v x y z` and `f a b c …` (fan-triangulated; `a/b/c` and negative
/// indices allowed).
fn read_obj(text: &str) -> Vec<Shape> {
    let mut verts: Vec<Vec3> = Vec::new();
    let mut tris = Vec::new();
    for line in text.lines() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => {
                let c: Vec<f32> = words.take(3).filter_map(|x| x.parse().ok()).collect();
                if let [x, y, z] = c[..] {
                    verts.push(Vec3::new(x, y, z));
                }
            }
            Some("f") => {
                let idx: Vec<usize> = words
                    .filter_map(|w| w.split('/').next()?.parse::<i64>().ok())
                    .map(|i| if i < 0 { verts.len() as i64 + i } else { i - 1 } as usize)
                    .filter(|&i| i < verts.len())
                    .collect();
                for k in 1..idx.len().saturating_sub(1) {
                    let t = Triangle::new(verts[idx[0]], verts[idx[k]], verts[idx[k + 1]]);
                    tris.push(Shape::Triangle(t));
                }
            }
            _ => {}
        }
    }
    tris
}

/// `side × side` pinhole rays through the scene's camera, or, without one, from a corner view
/// that frames its box.
fn primary_rays(input: &Input, side: usize) -> Vec<Ray> {
    let bounds = input
        .prims
        .iter()
        .fold(Aabb::EMPTY, |b, p| b.union(p.bounds()));
    let (from, at, up, fov) = input.camera.unwrap_or_else(|| {
        let c = bounds.center();
        let r = bounds.extent().length().max(1e-6);
        (
            c + Vec3::new(0.4, 0.5, 1.0).normalize() * 1.1 * r,
            c,
            Vec3::Y,
            45.0,
        )
    });
    let forward = (at - from).normalize_or(Vec3::Z);
    let right = forward.cross(up).normalize_or(Vec3::X);
    let up = right.cross(forward);
    let half = (fov.to_radians() * 0.5).tan();
    (0..side * side)
        .map(|i| {
            let (x, y) = ((i % side) as f32 + 0.5, (i / side) as f32 + 0.5);
            let (sx, sy) = (2.0 * x / side as f32 - 1.0, 1.0 - 2.0 * y / side as f32);
            Ray::new(
                from,
                (forward + right * (sx * half) + up * (sy * half)).normalize(),
            )
        })
        .collect()
}

fn report(input: &Input, side: usize) {
    let rays = primary_rays(input, side);
    let boxes = Bvh::<Aabb>::build(&input.prims, BuilderKind::Sah, &BuildParams::new());
    let hits = boxes.map_or(0, |bvh| {
        rays.iter()
            .filter(|r| bvh.closest_hit(&input.prims, r).is_some())
            .count()
    });
    println!(
        "## {} ({} primitives; {:.0} % of the rays hit)\n",
        input.name,
        input.prims.len(),
        100.0 * hits as f64 / rays.len().max(1) as f64
    );
    println!(
        "| BV | n | m | p | B (ns) | l (ns) | model n·B + p·l (ns) | measured (ns/ray) | build (ms) |"
    );
    println!("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |");
    for kind in BvKind::ALL {
        let row = measure_kind(kind, &input.prims, &rays);
        let per = |x: u64| x as f64 / row.rays as f64;
        let (n, m, p) = (
            per(row.counts.bv_tests),
            per(row.counts.bv_hits),
            per(row.counts.prim_tests),
        );
        println!(
            "| {} | {n:.1} | {m:.1} | {p:.1} | {:.1} | {:.1} | {:.0} | {:.0} | {:.0} |",
            row.kind,
            row.bv_ns,
            row.prim_ns,
            n * row.bv_ns + p * row.prim_ns,
            row.traverse_ns,
            row.build_ms
        );
    }
    println!();
}

/// A run-time kind becomes a type through the library's own table of kinds.
fn measure_kind(kind: BvKind, prims: &[Shape], rays: &[Ray]) -> Row {
    macro_rules! pick {
        ($v:ty) => {
            measure::<$v> as fn(&[Shape], &[Ray]) -> Row
        };
    }
    let row = bvhrender::with_bv_kind!(kind, pick);
    Row {
        kind,
        ..row(prims, rays)
    }
}

fn measure<V: BoundingVolume>(prims: &[Shape], rays: &[Ray]) -> Row {
    let start = Instant::now();
    let bvh = Bvh::<V>::build(prims, BuilderKind::Sah, &BuildParams::new()).expect("finite scene");
    let build_ms = start.elapsed().as_secs_f64() * 1e3;
    let mut counts = Counts::default();
    for r in rays {
        Ordered::closest_hit(&bvh, prims, r, &mut counts);
    }
    let traverse_ns = ns_per_item(rays.len(), LOOP_SECONDS, || {
        for r in rays {
            black_box(Ordered::closest_hit(
                &bvh,
                prims,
                black_box(r),
                &mut NoCount,
            ));
        }
    });
    // `B` and `l` on an even sample of 512 of the rays, as the trade report measures them.
    let sample: Vec<Ray> = rays
        .iter()
        .step_by((rays.len() / 512).max(1))
        .copied()
        .collect();
    let (bv_ns, prim_ns) = test_costs(&bvh, prims, &sample, LOOP_SECONDS);
    Row {
        kind: BvKind::Aabb,
        counts,
        rays: rays.len(),
        bv_ns,
        prim_ns,
        traverse_ns,
        build_ms,
    }
}
