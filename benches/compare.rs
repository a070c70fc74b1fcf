//! bvhrender against obvhs 0.4 on the same triangles and the same rays (issue #7 item 1, #8).
//!
//! Three kinds of group, one per scene, so the report puts the configurations side by side:
//!
//! - `build/<scene>`: tree construction from a triangle slice (the conversion of the
//!   triangles into each library's own type is done once, outside the timing);
//! - `closest/<scene>`: closest hit of the 640×480 primary rays of the renderer's camera
//!   (the scene's camera, else `auto_frame` of the mesh bounds; 320×240 for the
//!   million-triangle mesh);
//! - `shadow/<scene>`: any hit of the shadow rays from those primary hits towards the
//!   scene's first light (else the renderer's default light), built as the renderer builds
//!   them (origin offset along the geometric normal, `t` in `[SHADOW_T_MIN, reach]`).
//!
//! Configurations: `wide` is the fast path ([`bvhrender::bvh::wide::WideBvh`], binned SAH,
//! `wide-sweep` from the full-sweep SAH, `wide-quality` from the full-sweep SAH and reinsertion)
//! in the layout it picks itself (8-wide AVX2 where
//! the CPU has it), `wide4` the same tree forced to the 4-wide SSE2 layout, `generic` the generic ordered traversal of a
//! binary binned-SAH `Bvh<Aabb>`; `obvhs-bvh2-*` and `obvhs-cwbvh-*` are obvhs's BVH2 and
//! CWBVH traversals over its PLOC presets. obvhs is given this crate's watertight triangle
//! test as its intersection callback (the `-wt` suffix) so that every configuration answers
//! the same question; `obvhs-cwbvh-medium-mt` uses obvhs's own Möller–Trumbore test as it
//! ships. Before anything is timed, every configuration's answers are compared ray by ray
//! with `generic`: same hit or miss, `t` within 1e-4 relative, a different primitive only at
//! a tie (the other primitive's watertight `t` equal to ours within the same tolerance).
//! The `-mt` configuration may also disagree where a ray crosses a shared edge (MT is not
//! watertight: it misses the nearer surface and finds one behind it, or none); those rays
//! are counted and printed, and may be at most 1 in 10⁴.
//!
//! With `--features bench-embree` (needs the system's Embree 3: Debian's `libembree-dev`),
//! `embree-medium` joins the build, closest and shadow groups: Embree 3's scene of
//! `RTC_BUILD_QUALITY_MEDIUM`, built on a device of one thread, traced with `rtcIntersect1`
//! and `rtcOccluded1` with the same `tnear`/`tfar` as ours (no culling, as ours). Its
//! triangle test is neither watertight nor our rounding, so like `-mt` it may disagree on
//! rays through shared edges (counted, at most 1 in 10⁴ + 1). The binding is
//! `benches/embree/mod.rs`.
//!
//! Scenes: `bunny`, `armadillo`, `samurai` (from `../shared/meshes`), `gears` (SPD), and
//! the bunny subdivided (each triangle split into four) once and twice: `bunny-x4` (302k)
//! and `bunny-x16` (1.2M). Without `../shared` the scenes are skipped with a message.
//!
//! Run one group quickly (the scene is then the only one loaded and built):
//!
//! ```text
//! cargo bench --bench compare -- 'closest/bunny/' --warm-up-time 1 --measurement-time 3
//! ```
//!
//! (the trailing `/` keeps `closest/bunny-x4` and `-x16` out, as it does for criterion's own
//! filter).
//!
//! `COMPARE_SCENES=bunny,samurai` limits the scenes too. `COMPARE_QUICK=1` replaces the
//! criterion query groups by a table of best-of-N interleaved rounds (see `quick_table`),
//! the steadier figure on a loaded machine. Each scene first prints its tree
//! statistics (build times, SAH costs with unit costs, bytes per triangle) to stderr.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use bvhrender::bvh::build::{BuildParams, BuilderKind, DEFAULT_REINSERTION_ROUNDS};
use bvhrender::bvh::volume::Aabb;
use bvhrender::bvh::wide::{NodeWidth, WideBuilder, WideBvh, DEFAULT_PARAMS};
use bvhrender::bvh::Bvh;
use bvhrender::geometry::{offset_ray_origin, Hit, Primitive, Ray, Triangle};
use bvhrender::render::camera::{auto_frame, Camera, CameraOverride, AUTO_FOV_DEGREES};
use bvhrender::render::shade::{default_light, POINT_LIGHT_REACH, SHADOW_T_MIN};
use bvhrender::scene::{self, LightKind};
use criterion::{BenchmarkId, Criterion, Throughput};
use glam::{Vec3, Vec3A};
use obvhs::bvh2::builder::build_bvh2_from_tris;
use obvhs::bvh2::Bvh2;
use obvhs::cwbvh::builder::build_cwbvh_from_tris;
use obvhs::cwbvh::CwBvh;
use obvhs::ray::RayHit;
use obvhs::BvhBuildParams;

#[cfg(feature = "bench-embree")]
mod embree;

/// One scene: its triangles and the rays of its two query groups.
struct Bench {
    name: String,
    tris: Vec<Triangle>,
    primary: Vec<Ray>,
    shadow: Vec<Ray>,
}

type Preset = (&'static str, fn() -> BvhBuildParams);
const PRESETS: [Preset; 3] = [
    ("fastest", BvhBuildParams::fastest_build),
    ("medium", BvhBuildParams::medium_build),
    ("slow", BvhBuildParams::slow_build),
];

fn shared() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared");
    dir.is_dir().then_some(dir)
}

/// The positional filters given to criterion, without option values, for deciding which
/// scenes to load at all.
fn filters() -> Vec<String> {
    const WITH_VALUE: [&str; 16] = [
        "--warm-up-time",
        "--measurement-time",
        "--sample-size",
        "--save-baseline",
        "--baseline",
        "--baseline-lenient",
        "--load-baseline",
        "--output-format",
        "--plotting-backend",
        "--noise-threshold",
        "--confidence-level",
        "--significance-level",
        "--nresamples",
        "--profile-time",
        "--color",
        "--format",
    ];
    let mut out = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        if WITH_VALUE.contains(&a.as_str()) {
            args.next();
        } else if !a.starts_with('-') {
            out.push(a);
        }
    }
    out
}

/// Whether group `id` (such as `closest/bunny`) may be selected by the filters.
fn wanted(id: &str, filters: &[String]) -> bool {
    filters.is_empty()
        || filters.iter().any(|f| {
            // A regex: judge by its literal prefix.
            let f = f
                .split(|c: char| "()|[]*+?^$\\.".contains(c))
                .next()
                .unwrap_or("");
            id.contains(f) || f.starts_with(&format!("{id}/"))
        })
}

/// Each triangle split into four at its edge midpoints.
fn subdivide(tris: &[Triangle]) -> Vec<Triangle> {
    let mut out = Vec::with_capacity(tris.len() * 4);
    for t in tris {
        let [a, b, c] = t.v;
        let (ab, bc, ca) = ((a + b) * 0.5, (b + c) * 0.5, (c + a) * 0.5);
        out.extend([
            Triangle::new(a, ab, ca),
            Triangle::new(ab, b, bc),
            Triangle::new(ca, bc, c),
            Triangle::new(ab, bc, ca),
        ]);
    }
    out
}

fn bounds(tris: &[Triangle]) -> Aabb {
    tris.iter().fold(Aabb::EMPTY, |b, t| b.union(t.bounds()))
}

/// The primary rays of `camera` and, from their hits (found by the generic traversal), the
/// shadow rays towards `light`, as the renderer makes them.
fn make_rays(
    tris: &[Triangle],
    camera: &Camera,
    light: LightKind,
    reference: &Bvh<Aabb>,
) -> (Vec<Ray>, Vec<Ray>) {
    let mut primary = Vec::new();
    let mut shadow = Vec::new();
    for y in 0..camera.height() {
        for x in 0..camera.width() {
            let ray = camera.ray(x, y);
            primary.push(ray);
            let Some(hit) = reference.closest_hit(tris, &ray) else {
                continue;
            };
            let (p, err) = tris[hit.prim as usize].hit_point(&ray, &hit.prim_hit());
            let n = hit.facing(ray.dir);
            let (l, reach) = match light {
                LightKind::Point(at) => {
                    let d = at - p;
                    (d.normalize_or_zero(), d.length() * POINT_LIGHT_REACH)
                }
                LightKind::Directional(d) => (-d.normalize_or_zero(), f32::INFINITY),
            };
            if n.dot(l) <= 0.0 || l == Vec3::ZERO {
                continue;
            }
            let o = offset_ray_origin(p, err, n);
            shadow.push(Ray::with_interval(o, l, SHADOW_T_MIN, reach));
        }
    }
    (primary, shadow)
}

fn load_scenes(filters: &[String]) -> Vec<Bench> {
    let Some(shared) = shared() else {
        eprintln!("compare: ../shared is absent: no scenes to benchmark");
        return Vec::new();
    };
    let only: Option<Vec<String>> = std::env::var("COMPARE_SCENES")
        .ok()
        .map(|s| s.split(',').map(str::to_owned).collect());
    let want = |name: &str| {
        only.as_ref().is_none_or(|o| o.iter().any(|s| s == name))
            && [
                "build",
                "closest",
                "shadow",
                "batch-closest",
                "batch-occluded",
                "batch-shadow",
            ]
            .iter()
            .any(|g| wanted(&format!("{g}/{name}"), filters))
    };
    let meshes: [(&str, &str); 4] = [
        ("bunny", "meshes/cgal-bunny00.obj"),
        ("armadillo", "meshes/cgal-armadillo.obj"),
        ("samurai", "meshes/samurai_monastry.obj"),
        ("gears", "spd/gears.nff"),
    ];
    let mut out = Vec::new();
    let mut bunny: Option<Vec<Triangle>> = None;
    let series = ["bunny-x4", "bunny-x16", "bunny-x16-close"];
    for (name, file) in meshes {
        let views: Vec<_> = CLOSE_VIEWS
            .iter()
            .filter(|v| v.1 == name && want(v.0))
            .collect();
        let needed =
            want(name) || !views.is_empty() || (name == "bunny" && series.iter().any(|s| want(s)));
        if !needed {
            continue;
        }
        let path = shared.join(file);
        let scene = match scene::load(&path) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("compare: {name} skipped: {e}");
                continue;
            }
        };
        let tris = scene.triangles();
        if name == "bunny" {
            bunny = Some(tris.clone());
        }
        for (view, _, camera) in views {
            let spec = close_view(camera, &tris);
            out.push(prepare(
                view,
                tris.clone(),
                Some(&scene),
                Some(spec),
                (640, 480),
            ));
        }
        if want(name) {
            out.push(prepare(name, tris, Some(&scene), None, (640, 480)));
        }
    }
    if let Some(base) = bunny {
        let x4 = subdivide(&base);
        if want("bunny-x16") || want("bunny-x16-close") {
            let x16 = subdivide(&x4);
            if want("bunny-x16-close") {
                let spec = close_view(CLOSE_VIEWS[0].2, &x16);
                out.push(prepare(
                    "bunny-x16-close",
                    x16.clone(),
                    None,
                    Some(spec),
                    (640, 480),
                ));
            }
            if want("bunny-x16") {
                out.push(prepare("bunny-x16", x16, None, None, (320, 240)));
            }
        }
        if want("bunny-x4") {
            out.push(prepare("bunny-x4", x4, None, None, (640, 480)));
        }
    }
    out
}

/// Close views, where most camera rays hit (the framed views above miss with ~83 % of
/// them): `(scene name, mesh, camera)`, the camera as `--camera` takes it. The bunny and
/// samurai views are the ones the speed issue measured on; the armadillo's eye is inside
/// its bounding sphere, looking at the chest; the samurai interior stands among the
/// buildings, surrounded by geometry in every direction.
const CLOSE_VIEWS: [(&str, &str, &str); 6] = [
    ("bunny-close", "bunny", "from=0.1,0.15,0.95 at=0,0,0 fov=50"),
    (
        "armadillo-close",
        "armadillo",
        "from=30,60,90 at=0,30,0 fov=50",
    ),
    ("samurai-close", "samurai", "from=30,12,40 at=0,5,0 fov=60"),
    (
        "samurai-interior",
        "samurai",
        "from=-5,4,5 at=20,3,-10 fov=70",
    ),
    // Two views no kernel change was tuned on (added in session 6, picked before any
    // measurement): the armadillo from behind and below, the monastery from a street corner.
    (
        "armadillo-back",
        "armadillo",
        "from=-40,20,-70 at=0,45,0 fov=45",
    ),
    (
        "samurai-street",
        "samurai",
        "from=-20,3,25 at=10,5,-5 fov=65",
    ),
];

/// The camera of a close view: the automatic framing with the view's fields replacing its own.
fn close_view(camera: &str, tris: &[Triangle]) -> bvhrender::scene::CameraSpec {
    let framed = auto_frame(bounds(tris), AUTO_FOV_DEGREES, (640, 480)).unwrap();
    camera.parse::<CameraOverride>().unwrap().apply(framed)
}

fn prepare(
    name: &str,
    tris: Vec<Triangle>,
    scene: Option<&scene::Scene>,
    view: Option<bvhrender::scene::CameraSpec>,
    size: (u32, u32),
) -> Bench {
    let spec = view
        .or_else(|| scene.and_then(|s| s.camera))
        .unwrap_or_else(|| auto_frame(bounds(&tris), AUTO_FOV_DEGREES, size).unwrap());
    let camera = Camera::from_spec(&spec, size).unwrap();
    let light = scene
        .and_then(|s| s.lights.first().map(|l| l.kind))
        .unwrap_or(default_light(&camera).kind);
    let reference = Bvh::<Aabb>::build(&tris, BuilderKind::BinnedSah, &BuildParams::new()).unwrap();
    let (primary, shadow) = make_rays(&tris, &camera, light, &reference);
    eprintln!(
        "compare: {name}: {} triangles, {} primary rays, {} shadow rays",
        tris.len(),
        primary.len(),
        shadow.len()
    );
    Bench {
        name: name.to_owned(),
        tris,
        primary,
        shadow,
    }
}

fn to_obvhs(tris: &[Triangle]) -> Vec<obvhs::triangle::Triangle> {
    tris.iter()
        .map(|t| obvhs::triangle::Triangle {
            v0: Vec3A::from(t.v[0]),
            v1: Vec3A::from(t.v[1]),
            v2: Vec3A::from(t.v[2]),
        })
        .collect()
}

fn obvhs_ray(r: &Ray) -> obvhs::ray::Ray {
    obvhs::ray::Ray::new(Vec3A::from(r.origin), Vec3A::from(r.dir), r.t_min, r.t_max)
}

/// This crate's watertight test as an obvhs callback: `t`, or ∞ for a miss, within the
/// callback ray's current `[tmin, tmax]`.
#[inline(always)]
fn watertight_t(tri: &Triangle, base: &Ray, r: &obvhs::ray::Ray) -> f32 {
    let ray = Ray {
        t_max: r.tmax,
        ..*base
    };
    tri.intersect_watertight(&ray)
        .map_or(f32::INFINITY, |h| h.t)
}

/// The SAH cost of obvhs's BVH2 by the formula of [`bvhrender::bvh::TreeStats::sah_cost`]
/// (unit costs: `Σ_inner A/A_root·2 + Σ_leaves A/A_root·|leaf|`). Computed on its nodes
/// directly: with spatial splits (the `slow` preset) a triangle may sit in two leaves, which
/// `Bvh::from_parts` rightly refuses.
fn bvh2_sah(b: &Bvh2, params: &BuildParams) -> f64 {
    let area = |n: &obvhs::bvh2::node::Bvh2Node| {
        Aabb::new(Vec3::from(n.aabb.min), Vec3::from(n.aabb.max)).surface_area() as f64
    };
    let root = area(&b.nodes[0]);
    b.nodes
        .iter()
        .map(|n| {
            let rel = area(n) / root;
            if n.prim_count > 0 {
                rel * params.intersection_cost as f64 * n.prim_count as f64
            } else {
                rel * params.traversal_cost as f64 * 2.0
            }
        })
        .sum()
}

/// One configuration's query over a ray (given in both libraries' types).
type Run<'a> = Box<dyn Fn(&Ray, &obvhs::ray::Ray) -> Answer + Send + Sync + 'a>;

/// A query answer reduced to what is compared: `(t, primitive)`.
type Answer = Option<(f32, u32)>;

/// Compares `got` with the reference answers; panics on a disagreement other than an exact
/// tie, except for up to `allowed_misses` hit/miss disagreements, which are counted.
fn check(
    what: &str,
    tris: &[Triangle],
    rays: &[Ray],
    want: &[Answer],
    got: &[Answer],
    allowed: usize,
) {
    let mut disagree = 0;
    let mut first = None;
    for (i, (w, g)) in want.iter().zip(got).enumerate() {
        let same = match (w, g) {
            (None, None) => true,
            (Some((tw, pw)), Some((tg, pg))) => {
                let close = (tw - tg).abs() <= 1e-4 * tw.abs().max(tg.abs());
                // A different primitive only at a tie: its own watertight t equals ours.
                let tie = || {
                    let theirs = tris[*pg as usize]
                        .intersect_watertight(&rays[i])
                        .map(|h| h.t);
                    theirs.is_some_and(|t| (t - tw).abs() <= 1e-4 * tw.abs())
                };
                close && (pw == pg || tie())
            }
            _ => false,
        };
        if !same {
            disagree += 1;
            first.get_or_insert(format!("ray {i}: got {g:?}, want {w:?}"));
        }
    }
    if disagree > 0 {
        eprintln!(
            "compare: {what}: {disagree} of {} rays disagree (first: {})",
            rays.len(),
            first.as_deref().unwrap_or("")
        );
    }
    assert!(
        disagree <= allowed,
        "{what}: {disagree} rays disagree (at most {allowed} allowed): {}",
        first.unwrap_or_default()
    );
}

fn answer(h: Option<Hit>) -> Answer {
    h.map(|h| (h.t, h.prim))
}

/// Everything built over one scene for the query groups.
struct Built {
    generic: Bvh<Aabb>,
    wide: WideBvh,
    wide4: WideBvh,
    wide_sweep: WideBvh,
    /// The high-quality build (full-sweep SAH and reinsertion).
    wide_quality: WideBvh,
    /// obvhs's triangles in its primitive order, for the `-mt` callback.
    cw: Vec<(&'static str, CwBvh)>,
    bvh2: Vec<(&'static str, Bvh2)>,
    ob_tris: Vec<obvhs::triangle::Triangle>,
    /// Embree 3's scene of medium build quality.
    #[cfg(feature = "bench-embree")]
    embree: embree::Scene,
}

fn time<T>(f: impl FnOnce() -> T) -> (T, Duration) {
    let start = Instant::now();
    let out = f();
    (out, start.elapsed())
}

/// Builds everything once, printing build times, SAH costs and memory.
fn build_all(b: &Bench) -> Built {
    let params = BuildParams::new();
    let ob_tris = to_obvhs(&b.tris);
    let n = b.tris.len() as f64;
    let (generic, t_generic) =
        time(|| Bvh::<Aabb>::build(&b.tris, BuilderKind::BinnedSah, &params).unwrap());
    let (wide, t_wide) = time(|| WideBvh::build(&b.tris, &DEFAULT_PARAMS).unwrap());
    let (wide4, t_wide4) = time(|| {
        WideBvh::build_as(
            &b.tris,
            &DEFAULT_PARAMS,
            WideBuilder::Binned,
            NodeWidth::Four,
        )
        .unwrap()
    });
    let (wide_sweep, t_sweep) =
        time(|| WideBvh::build_with(&b.tris, &DEFAULT_PARAMS, WideBuilder::Sweep).unwrap());
    let (wide_quality, t_quality) =
        time(|| WideBvh::build_with(&b.tris, &DEFAULT_PARAMS, WideBuilder::Quality).unwrap());
    let sweep_binary = Bvh::<Aabb>::build(&b.tris, BuilderKind::Sah, &params).unwrap();
    // With reinsertion: the binary SAH, and the pass's time (the build with it less the
    // build without).
    let reinserted = |builder: BuilderKind| {
        let (plain, t_plain) = time(|| Bvh::<Aabb>::build(&b.tris, builder, &params).unwrap());
        let quality = params.with_reinsertion_rounds(DEFAULT_REINSERTION_ROUNDS);
        let (better, t) = time(|| Bvh::<Aabb>::build(&b.tris, builder, &quality).unwrap());
        let pass_ms = (t.as_secs_f64() - t_plain.as_secs_f64()) * 1e3;
        (
            plain.stats(&params).sah_cost,
            better.stats(&params).sah_cost,
            pass_ms,
        )
    };
    let wide_binary = Bvh::<Aabb>::build(&b.tris, BuilderKind::BinnedSah, &DEFAULT_PARAMS).unwrap();
    eprintln!(
        "compare: {}: tree statistics (SAH with unit costs; bytes/tri = tree only)",
        b.name
    );
    let line = |what: &str, t: Duration, sah: f64, bytes: usize| {
        eprintln!(
            "  {what:<28} build {:>9.2} ms  SAH {sah:>8.3}  {:>6.2} B/tri",
            t.as_secs_f64() * 1e3,
            bytes as f64 / n
        )
    };
    line(
        "generic binned (binary)",
        t_generic,
        generic.stats(&params).sah_cost,
        generic.memory_bytes(),
    );
    line(
        &format!("wide binned ({}-wide)", wide.arity()),
        t_wide,
        wide.sah_cost(&params),
        wide.memory_bytes(),
    );
    line(
        "wide4 binned (4-wide)",
        t_wide4,
        wide4.sah_cost(&params),
        wide4.memory_bytes(),
    );
    line(
        &format!("wide sweep ({}-wide)", wide_sweep.arity()),
        t_sweep,
        wide_sweep.sah_cost(&params),
        wide_sweep.memory_bytes(),
    );
    eprintln!(
        "  {:<28} binary SAH: binned {:.3}, sweep {:.3}, binned with wide params {:.3}; \
         wide leaf blocks {:.1} B/tri",
        "",
        generic.stats(&params).sah_cost,
        sweep_binary.stats(&params).sah_cost,
        wide_binary.stats(&params).sah_cost,
        wide.triangle_bytes() as f64 / n
    );
    line(
        &format!("wide quality ({}-wide)", wide_quality.arity()),
        t_quality,
        wide_quality.sah_cost(&params),
        wide_quality.memory_bytes(),
    );
    // Its regrouped leaves are priced by the layout's own costs: the unit costs above
    // overcharge them.
    eprintln!(
        "  {:<28} wide SAH with the wide DEFAULT_PARAMS' costs: sweep {:.3}, quality {:.3}",
        "",
        wide_sweep.sah_cost(&DEFAULT_PARAMS),
        wide_quality.sah_cost(&DEFAULT_PARAMS)
    );
    for builder in [BuilderKind::Sah, BuilderKind::BinnedSah, BuilderKind::Ploc] {
        let (plain, better, pass_ms) = reinserted(builder);
        eprintln!(
            "  {:<28} binary SAH: {builder} {plain:.3}, with {DEFAULT_REINSERTION_ROUNDS} rounds \
             of reinsertion {better:.3} (pass {pass_ms:.0} ms)",
            ""
        );
    }
    let mut cw = Vec::new();
    let mut bvh2 = Vec::new();
    for (name, preset) in PRESETS {
        let (c, t_c) = time(|| build_cwbvh_from_tris(&ob_tris, preset(), &mut Duration::default()));
        let c_bytes =
            c.nodes.len() * std::mem::size_of_val(&c.nodes[0]) + c.primitive_indices.len() * 4;
        let (b2, t_b2) =
            time(|| build_bvh2_from_tris(&ob_tris, preset(), &mut Duration::default()));
        let b2_bytes =
            b2.nodes.len() * std::mem::size_of_val(&b2.nodes[0]) + b2.primitive_indices.len() * 4;
        let sah_b2 = bvh2_sah(&b2, &params);
        line(&format!("obvhs cwbvh {name}"), t_c, f64::NAN, c_bytes);
        line(
            &format!("obvhs bvh2 {name} (binary)"),
            t_b2,
            sah_b2,
            b2_bytes,
        );
        cw.push((name, c));
        bvh2.push((name, b2));
    }
    #[cfg(feature = "bench-embree")]
    let embree = {
        let device = embree::Device::new(1);
        let (scene, t) = time(|| device.scene(&b.tris));
        eprintln!(
            "  {:<28} build {:>9.2} ms  (one thread; SAH and tree size not exposed)",
            "embree medium",
            t.as_secs_f64() * 1e3
        );
        scene
    };
    Built {
        generic,
        wide,
        wide4,
        wide_sweep,
        wide_quality,
        cw,
        bvh2,
        ob_tris,
        #[cfg(feature = "bench-embree")]
        embree,
    }
}

/// The build configurations, each returning something to keep.
fn build_configs<'a>(
    tris: &'a [Triangle],
    ob: &'a [obvhs::triangle::Triangle],
) -> Vec<(String, Box<dyn Fn() -> usize + 'a>)> {
    let one = single_thread();
    let one = std::sync::Arc::new(one);
    let mut out: Vec<(String, Box<dyn Fn() -> usize + 'a>)> = Vec::new();
    let o = one.clone();
    out.push((
        "wide".into(),
        Box::new(move || o(&mut || WideBvh::build(tris, &DEFAULT_PARAMS).unwrap().len())),
    ));
    #[cfg(feature = "parallel")]
    out.push((
        "wide-2threads".into(),
        Box::new(move || WideBvh::build(tris, &DEFAULT_PARAMS).unwrap().len()),
    ));
    let o = one.clone();
    out.push((
        "wide-sweep".into(),
        Box::new(move || {
            o(&mut || {
                WideBvh::build_with(tris, &DEFAULT_PARAMS, WideBuilder::Sweep)
                    .unwrap()
                    .len()
            })
        }),
    ));
    let o = one.clone();
    out.push((
        "generic".into(),
        Box::new(move || {
            o(&mut || {
                Bvh::<Aabb>::build(tris, BuilderKind::BinnedSah, &BuildParams::new())
                    .unwrap()
                    .nodes()
                    .len()
            })
        }),
    ));
    for (name, preset) in PRESETS {
        out.push((
            format!("obvhs-cwbvh-{name}"),
            Box::new(move || {
                build_cwbvh_from_tris(ob, preset(), &mut Duration::default())
                    .nodes
                    .len()
            }),
        ));
    }
    #[cfg(feature = "bench-embree")]
    {
        // One build thread; the copy into Embree's own buffers is inside the timing (a
        // memcpy-like loop, well under 1 % of the build).
        let device = std::sync::Arc::new(embree::Device::new(1));
        out.push((
            "embree-medium".into(),
            Box::new(move || {
                drop(device.scene(tris));
                tris.len()
            }),
        ));
    }
    out.push((
        "obvhs-bvh2-fastest".into(),
        Box::new(move || {
            build_bvh2_from_tris(
                ob,
                BvhBuildParams::fastest_build(),
                &mut Duration::default(),
            )
            .nodes
            .len()
        }),
    ));
    out
}

fn bench_build(c: &mut Criterion, b: &Bench) {
    let ob = to_obvhs(&b.tris);
    let configs = build_configs(&b.tris, &ob);
    if std::env::var_os("COMPARE_QUICK").is_some() {
        let rounds: usize = std::env::var("COMPARE_ROUNDS")
            .ok()
            .and_then(|r| r.parse().ok())
            .unwrap_or(5);
        let mut best = vec![f64::INFINITY; configs.len()];
        for _ in 0..rounds {
            for (k, (_, f)) in configs.iter().enumerate() {
                let start = Instant::now();
                black_box(f());
                best[k] = best[k].min(start.elapsed().as_secs_f64());
            }
        }
        eprintln!(
            "compare: build/{}: best of {rounds} interleaved rounds",
            b.name
        );
        for ((name, _), t) in configs.iter().zip(&best) {
            eprintln!(
                "  {name:<26} {:>9.2} ms  {:>6.2} Mtris/s  {:.2}x wide's time",
                t * 1e3,
                b.tris.len() as f64 / t / 1e6,
                t / best[0]
            );
        }
        return;
    }
    let mut g = c.benchmark_group(format!("build/{}", b.name));
    g.sample_size(10);
    g.throughput(Throughput::Elements(b.tris.len() as u64));
    for (name, f) in &configs {
        g.bench_function(name.as_str(), |bch| bch.iter(|| black_box(f())));
    }
    g.finish();
}

/// Runs a closure on one thread: rayon's pool of one with the `parallel` feature (obvhs is
/// built without its own), directly otherwise.
fn single_thread() -> impl Fn(&mut (dyn FnMut() -> usize + Send)) -> usize + Send + Sync {
    #[cfg(feature = "parallel")]
    {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        move |f: &mut (dyn FnMut() -> usize + Send)| pool.install(f)
    }
    #[cfg(not(feature = "parallel"))]
    {
        |f: &mut (dyn FnMut() -> usize + Send)| f()
    }
}

fn bench_queries(c: &mut Criterion, b: &Bench, built: &Built, filters: &[String]) {
    let tris = &b.tris;
    let ob_tris = &built.ob_tris;
    for closest in [true, false] {
        let group = if closest { "closest" } else { "shadow" };
        if !wanted(&format!("{group}/{}", b.name), filters) {
            continue;
        }
        let rays = if closest { &b.primary } else { &b.shadow };
        let ob_rays: Vec<obvhs::ray::Ray> = rays.iter().map(obvhs_ray).collect();
        // Every configuration answers every ray, and must agree before it is timed.
        let mut runs: Vec<(String, Run<'_>, usize)> = Vec::new();
        let generic = &built.generic;
        let (wide, wide4, wide_sweep) = (&built.wide, &built.wide4, &built.wide_sweep);
        let wide_quality = &built.wide_quality;
        if closest {
            runs.push((
                "generic".into(),
                Box::new(|r, _| answer(generic.closest_hit(tris, r))),
                0,
            ));
            runs.push((
                "wide".into(),
                Box::new(|r, _| answer(wide.closest_hit(r))),
                0,
            ));
            runs.push((
                "wide4".into(),
                Box::new(|r, _| answer(wide4.closest_hit(r))),
                0,
            ));
            runs.push((
                "wide-sweep".into(),
                Box::new(|r, _| answer(wide_sweep.closest_hit(r))),
                0,
            ));
            runs.push((
                "wide-quality".into(),
                Box::new(|r, _| answer(wide_quality.closest_hit(r))),
                0,
            ));
        } else {
            let any = |h: bool| h.then_some((0.0, 0));
            runs.push((
                "generic".into(),
                Box::new(move |r, _| any(generic.any_hit(tris, r))),
                0,
            ));
            runs.push(("wide".into(), Box::new(move |r, _| any(wide.any_hit(r))), 0));
            runs.push((
                "wide4".into(),
                Box::new(move |r, _| any(wide4.any_hit(r))),
                0,
            ));
            runs.push((
                "wide-sweep".into(),
                Box::new(move |r, _| any(wide_sweep.any_hit(r))),
                0,
            ));
            runs.push((
                "wide-quality".into(),
                Box::new(move |r, _| any(wide_quality.any_hit(r))),
                0,
            ));
        }
        for (name, bvh) in &built.bvh2 {
            if *name != "medium" {
                continue;
            }
            let f: Run<'_> = if closest {
                Box::new(move |r, o| {
                    let mut hit = RayHit::none();
                    bvh.ray_traverse(*o, &mut hit, |or, id| {
                        watertight_t(&tris[bvh.primitive_indices[id] as usize], r, or)
                    })
                    .then(|| (hit.t, bvh.primitive_indices[hit.primitive_id as usize]))
                })
            } else {
                Box::new(move |r, o| {
                    (!bvh.ray_traverse_miss(*o, |or, id| {
                        watertight_t(&tris[bvh.primitive_indices[id] as usize], r, or)
                    }))
                    .then_some((0.0, 0))
                })
            };
            runs.push((format!("obvhs-bvh2-{name}-wt"), f, 0));
        }
        for (name, bvh) in &built.cw {
            let f: Run<'_> = if closest {
                Box::new(move |r, o| {
                    let mut hit = RayHit::none();
                    bvh.ray_traverse(*o, &mut hit, |or, id| {
                        watertight_t(&tris[bvh.primitive_indices[id] as usize], r, or)
                    })
                    .then(|| (hit.t, bvh.primitive_indices[hit.primitive_id as usize]))
                })
            } else {
                Box::new(move |r, o| {
                    (!bvh.ray_traverse_miss(*o, |or, id| {
                        watertight_t(&tris[bvh.primitive_indices[id] as usize], r, or)
                    }))
                    .then_some((0.0, 0))
                })
            };
            runs.push((format!("obvhs-cwbvh-{name}-wt"), f, 0));
            if *name == "medium" {
                let f: Run<'_> = if closest {
                    Box::new(move |_, o| {
                        let mut hit = RayHit::none();
                        bvh.ray_traverse(*o, &mut hit, |or, id| {
                            ob_tris[bvh.primitive_indices[id] as usize].intersect(or)
                        })
                        .then(|| (hit.t, bvh.primitive_indices[hit.primitive_id as usize]))
                    })
                } else {
                    Box::new(move |_, o| {
                        (!bvh.ray_traverse_miss(*o, |or, id| {
                            ob_tris[bvh.primitive_indices[id] as usize].intersect(or)
                        }))
                        .then_some((0.0, 0))
                    })
                };
                runs.push((format!("obvhs-cwbvh-{name}-mt"), f, rays.len() / 10_000));
            }
        }
        #[cfg(feature = "bench-embree")]
        {
            // Embree's triangle test is not watertight (nor the same rounding): like `-mt`,
            // it may disagree on rays through shared edges, which are counted.
            let scene = &built.embree;
            let f: Run<'_> = if closest {
                Box::new(move |r, _| scene.closest_hit(r))
            } else {
                Box::new(move |r, _| scene.any_hit(r).then_some((0.0, 0)))
            };
            runs.push(("embree-medium".into(), f, rays.len() / 10_000 + 1));
        }
        let want: Vec<Answer> = rays
            .iter()
            .zip(&ob_rays)
            .map(|(r, o)| (runs[0].1)(r, o))
            .collect();
        for (name, run, allowed) in &runs[1..] {
            let got: Vec<Answer> = rays.iter().zip(&ob_rays).map(|(r, o)| run(r, o)).collect();
            check(
                &format!("{group}/{}/{name}", b.name),
                tris,
                rays,
                &want,
                &got,
                *allowed,
            );
        }
        let hits = want.iter().filter(|a| a.is_some()).count();
        eprintln!(
            "compare: {group}/{}: {} rays, {hits} hit; all configurations agree",
            b.name,
            rays.len()
        );
        if std::env::var_os("COMPARE_QUICK").is_some() {
            quick_table(&format!("{group}/{}", b.name), rays, &ob_rays, &runs);
            continue;
        }
        let mut g = c.benchmark_group(format!("{group}/{}", b.name));
        g.throughput(Throughput::Elements(rays.len() as u64));
        g.sample_size(10);
        for (name, run, _) in &runs {
            g.bench_function(BenchmarkId::from_parameter(name), |bch| {
                bch.iter(|| {
                    rays.iter()
                        .zip(&ob_rays)
                        .filter(|(r, o)| run(black_box(r), black_box(o)).is_some())
                        .count()
                })
            });
        }
        g.finish();
    }
}

/// `COMPARE_PROFILE=closest|shadow|build` with `COMPARE_SCENES=<one scene>`: traces that
/// scene's rays through the fast path (or builds it) a few times and exits, without
/// criterion — for running under `perf record` or
/// `valgrind --tool=callgrind --toggle-collect='*closest_hit_impl*'` (or `*any_hit_impl*`).
fn profile(kind: &str) {
    let passes: usize = std::env::var("COMPARE_PASSES")
        .ok()
        .and_then(|p| p.parse().ok())
        .unwrap_or(3);
    for b in load_scenes(&[]) {
        if kind == "build" {
            let one = single_thread();
            let mut best = f64::INFINITY;
            for _ in 0..passes {
                let start = Instant::now();
                one(&mut || {
                    WideBvh::build(black_box(&b.tris), &DEFAULT_PARAMS)
                        .unwrap()
                        .arity()
                });
                best = best.min(start.elapsed().as_secs_f64() * 1e3);
            }
            let sah = WideBvh::build(&b.tris, &DEFAULT_PARAMS)
                .unwrap()
                .sah_cost(&BuildParams::new());
            eprintln!(
                "profile build/{}: {best:.2} ms, best of {passes} builds (SAH {sah:.2})",
                b.name
            );
            continue;
        }
        let wide = WideBvh::build(&b.tris, &DEFAULT_PARAMS).unwrap();
        let mut n = 0;
        for _ in 0..passes {
            n += if kind == "closest" {
                b.primary
                    .iter()
                    .filter(|r| wide.closest_hit(black_box(r)).is_some())
                    .count()
            } else {
                b.shadow
                    .iter()
                    .filter(|r| wide.any_hit(black_box(r)))
                    .count()
            };
        }
        eprintln!("profile {kind}/{}: {n} hits in {passes} passes", b.name);
    }
}

/// Round-robin timing under load: every configuration traces all rays once per round, for
/// `COMPARE_ROUNDS` rounds (default 7), and its best round is kept — the interleaving
/// exposes all configurations to the same background load, the minimum drops the rounds a
/// busy machine slowed down. Prints MRays/s and the ratio to the fast path.
fn quick_table(
    id: &str,
    rays: &[Ray],
    ob_rays: &[obvhs::ray::Ray],
    runs: &[(String, Run<'_>, usize)],
) {
    let rounds: usize = std::env::var("COMPARE_ROUNDS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(7);
    let mut best = vec![f64::INFINITY; runs.len()];
    for _ in 0..rounds {
        for (k, (_, run, _)) in runs.iter().enumerate() {
            let start = Instant::now();
            let n = rays
                .iter()
                .zip(ob_rays)
                .filter(|(r, o)| run(black_box(r), black_box(o)).is_some())
                .count();
            black_box(n);
            best[k] = best[k].min(start.elapsed().as_secs_f64());
        }
    }
    let wide = runs
        .iter()
        .position(|(n, _, _)| n == "wide")
        .map_or(f64::NAN, |k| best[k]);
    // The fast path on rayon's pool (2 threads here) against itself on one, interleaved too.
    #[cfg(feature = "parallel")]
    if let Some(k) = runs.iter().position(|(n, _, _)| n == "wide") {
        use rayon::prelude::*;
        let run = &runs[k].1;
        let (mut par, mut one) = (f64::INFINITY, f64::INFINITY);
        for _ in 0..rounds {
            let start = Instant::now();
            black_box(
                rays.par_iter()
                    .zip(ob_rays)
                    .filter(|(r, o)| run(r, o).is_some())
                    .count(),
            );
            par = par.min(start.elapsed().as_secs_f64());
            let start = Instant::now();
            black_box(
                rays.iter()
                    .zip(ob_rays)
                    .filter(|(r, o)| run(r, o).is_some())
                    .count(),
            );
            one = one.min(start.elapsed().as_secs_f64());
        }
        eprintln!(
            "compare: {id}: wide on {} threads {:.2} MRays/s, on 1 {:.2}: {:.2}x",
            rayon::current_num_threads(),
            rays.len() as f64 / par / 1e6,
            rays.len() as f64 / one / 1e6,
            one / par
        );
    }
    eprintln!("compare: {id}: best of {rounds} interleaved rounds");
    for ((name, _, _), t) in runs.iter().zip(&best) {
        eprintln!(
            "  {name:<26} {:>7.2} MRays/s  wide is {:.2}x",
            rays.len() as f64 / t / 1e6,
            t / wide
        );
    }
}

fn main() {
    if let Ok(kind) = std::env::var("COMPARE_PROFILE") {
        return profile(&kind);
    }
    let mut c = Criterion::default().configure_from_args();
    let filters = filters();
    for b in load_scenes(&filters) {
        if wanted(&format!("build/{}", b.name), &filters) {
            bench_build(&mut c, &b);
        }
        if ["closest", "shadow"]
            .iter()
            .any(|g| wanted(&format!("{g}/{}", b.name), &filters))
        {
            let built = build_all(&b);
            bench_queries(&mut c, &b, &built, &filters);
            bench_batches(&mut c, &b, &built, &filters);
        } else if ["batch-closest", "batch-occluded", "batch-shadow"]
            .iter()
            .any(|g| wanted(&format!("{g}/{}", b.name), &filters))
        {
            bench_batches(&mut c, &b, &build_all(&b), &filters);
        }
    }
    c.final_summary();
}

/// The camera's rays of a 4:3 frame (scanline order) regrouped into 4×4 tiles, as a renderer
/// passes them to a batch query.
fn batch_tiles(rays: &[Ray]) -> Vec<Ray> {
    let width = ((rays.len() as f64 * 4.0 / 3.0).sqrt().round()) as usize;
    let height = rays.len() / width.max(1);
    let mut out = Vec::with_capacity(rays.len());
    for ty in (0..height).step_by(4) {
        for tx in (0..width).step_by(4) {
            for y in ty..(ty + 4).min(height) {
                for x in tx..(tx + 4).min(width) {
                    out.push(rays[y * width + x]);
                }
            }
        }
    }
    out
}

/// A batch configuration: answers a whole slice of rays at once.
type BatchRun<'a> = Box<dyn Fn(&[Ray], &mut [Answer]) + 'a>;

/// Batch groups (issue #14): `batch-closest/<scene>` (primary rays in 4×4 tiles, closest
/// hit), `batch-occluded/<scene>` (the same rays as occlusion queries: primary-like rays) and
/// `batch-shadow/<scene>` (the shadow rays, in the order of their pixels). Configurations: our
/// single-ray loop (`wide`, `wide4`) against the batch query (`wide-batch`, `wide4-batch`),
/// whose answers must equal the single-ray ones exactly; with `bench-embree`, Embree 3's
/// `rtcIntersect1`/`rtcOccluded1` on the same order and `rtcIntersect16`/`rtcOccluded16` on
/// the same 4×4 tiles (context flagged coherent). obvhs 0.4 has no batch or packet query.
/// `COMPARE_QUICK=1` prints best-of-N interleaved rounds instead of criterion groups.
fn bench_batches(c: &mut Criterion, b: &Bench, built: &Built, filters: &[String]) {
    let tiles = batch_tiles(&b.primary);
    for group in ["batch-closest", "batch-occluded", "batch-shadow"] {
        if !wanted(&format!("{group}/{}", b.name), filters) {
            continue;
        }
        let closest = group == "batch-closest";
        let rays: &[Ray] = if group == "batch-shadow" {
            &b.shadow
        } else {
            &tiles
        };
        let mut runs: Vec<(&str, BatchRun<'_>)> = Vec::new();
        for (name, wide) in [("wide", &built.wide), ("wide4", &built.wide4)] {
            if closest {
                runs.push((
                    name,
                    Box::new(move |r, o| {
                        for (r, o) in r.iter().zip(o) {
                            *o = answer(wide.closest_hit(r));
                        }
                    }),
                ));
            } else {
                runs.push((
                    name,
                    Box::new(move |r, o| {
                        for (r, o) in r.iter().zip(o) {
                            *o = wide.any_hit(r).then_some((0.0, 0));
                        }
                    }),
                ));
            }
            let batch: BatchRun<'_> = if closest {
                Box::new(move |r, o| {
                    let mut hits = vec![None; r.len()];
                    wide.closest_hits(r, &mut hits);
                    for (h, o) in hits.into_iter().zip(o) {
                        *o = answer(h);
                    }
                })
            } else {
                Box::new(move |r, o| {
                    let mut any = vec![false; r.len()];
                    wide.any_hits(r, &mut any);
                    for (h, o) in any.into_iter().zip(o) {
                        *o = h.then_some((0.0, 0));
                    }
                })
            };
            runs.push((
                if name == "wide" {
                    "wide-batch"
                } else {
                    "wide4-batch"
                },
                batch,
            ));
        }
        #[cfg(feature = "bench-embree")]
        {
            let scene = &built.embree;
            if closest {
                runs.push((
                    "embree-medium",
                    Box::new(move |r, o| {
                        for (r, o) in r.iter().zip(o) {
                            *o = scene.closest_hit(r);
                        }
                    }),
                ));
                runs.push((
                    "embree-medium-16",
                    Box::new(move |r, o| scene.closest_hits16(r, o)),
                ));
            } else {
                runs.push((
                    "embree-medium",
                    Box::new(move |r, o| {
                        for (r, o) in r.iter().zip(o) {
                            *o = scene.any_hit(r).then_some((0.0, 0));
                        }
                    }),
                ));
                runs.push((
                    "embree-medium-16",
                    Box::new(move |r, o| {
                        let mut any = vec![false; r.len()];
                        scene.any_hits16(r, &mut any);
                        for (h, o) in any.into_iter().zip(o) {
                            *o = h.then_some((0.0, 0));
                        }
                    }),
                ));
            }
        }
        // Ours batched must be ours single, exactly; Embree's packets must agree with its
        // single rays but at shared edges (counted).
        let answers: Vec<Vec<Answer>> = runs
            .iter()
            .map(|(_, run)| {
                let mut o = vec![None; rays.len()];
                run(rays, &mut o);
                o
            })
            .collect();
        let bits = |a: &Answer| a.map(|(t, p)| (t.to_bits(), p));
        for (k, (name, _)) in runs.iter().enumerate() {
            let differ = answers[k]
                .iter()
                .zip(&answers[0])
                .filter(|(a, b)| bits(a) != bits(b))
                .count();
            if name.starts_with("wide") {
                assert_eq!(differ, 0, "{group}/{}/{name}: batch answers differ", b.name);
            } else {
                // Embree's triangle test rounds differently: most of its `t`s differ from
                // ours in the last bits. What counts is a different hit or miss, or a `t`
                // beyond the single-ray check's 1e-4 relative tolerance.
                let disagree = answers[k]
                    .iter()
                    .zip(&answers[0])
                    .filter(|(a, b)| match (a, b) {
                        (Some((t, _)), Some((t0, _))) => {
                            (t - t0).abs() > 1e-4 * t0.abs().max(1e-30)
                        }
                        (None, None) => false,
                        _ => true,
                    })
                    .count();
                eprintln!(
                    "compare: {group}/{}/{name}: {disagree} answers disagree with ours (hit or \
                     miss, or t beyond 1e-4 relative), {differ} differ in any bit",
                    b.name
                );
            }
        }
        eprintln!(
            "compare: {group}/{}: {} rays, {} hit; wide batches equal wide single rays",
            b.name,
            rays.len(),
            answers[0].iter().filter(|a| a.is_some()).count()
        );
        let mut out = vec![None; rays.len()];
        if std::env::var_os("COMPARE_QUICK").is_some() {
            let rounds: usize = std::env::var("COMPARE_ROUNDS")
                .ok()
                .and_then(|r| r.parse().ok())
                .unwrap_or(7);
            let mut best = vec![f64::INFINITY; runs.len()];
            for _ in 0..rounds {
                for (k, (_, run)) in runs.iter().enumerate() {
                    let start = Instant::now();
                    run(black_box(rays), &mut out);
                    black_box(&out);
                    best[k] = best[k].min(start.elapsed().as_secs_f64());
                }
            }
            eprintln!(
                "compare: {group}/{}: best of {rounds} interleaved rounds",
                b.name
            );
            for ((name, _), t) in runs.iter().zip(&best) {
                eprintln!(
                    "  {name:<18} {:>7.2} MRays/s  wide-batch is {:.2}x",
                    rays.len() as f64 / t / 1e6,
                    t / best[1]
                );
            }
            continue;
        }
        let mut g = c.benchmark_group(format!("{group}/{}", b.name));
        g.throughput(Throughput::Elements(rays.len() as u64));
        g.sample_size(10);
        for (name, run) in &runs {
            g.bench_function(BenchmarkId::from_parameter(name), |bch| {
                bch.iter(|| {
                    run(black_box(rays), &mut out);
                    out.iter().filter(|a| a.is_some()).count()
                })
            });
        }
        g.finish();
    }
}
