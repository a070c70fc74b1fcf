//! Measuring configurations: the sample of rays ([`RaySample`]), the timing loops
//! ([`measure`], [`measure_tree`], [`trace_time`], [`test_costs`], [`ns_per_item`]) and the
//! CPU-time clock ([`Stopwatch`]) that `--bv auto` ([`crate::render::auto`]), the trade report
//! (`examples/trade_report/`) and `examples/bv_costs.rs` share.
//!
//! [`measure`] (or [`measure_typed`] for any primitive type, e.g.
//! [`Fast`](crate::geometry::Fast)) builds a tree, counts and times; [`measure_tree`] and
//! [`trace_time`] do the same for a tree already built. Every time is the CPU time of the
//! calling thread where the platform reports it ([`Stopwatch`]): run them
//! [`on_one_thread`].

use std::hint::black_box;
use std::time::Instant;

use rayon::ThreadPoolBuilder;

use super::camera::Camera;
use super::shade::{Lighting, SHADOW_T_MIN};
use super::RenderError;
use crate::bvh::build::{BuildError, BuildParams, BuilderKind};
use crate::bvh::traverse::{Counts, Dfs, NoCount, Ordered, PriorityQueue, Traversal};
use crate::bvh::volume::{Aabb, BoundingVolume, BvKind};
use crate::bvh::{Bvh, TraversalKind, TreeStats};
use crate::geometry::{offset_ray_origin, Primitive, Ray, Shape};
use crate::scene::{LightKind, Scene};

/// Runs `f` on a pool of one thread of its own, so that every build and trace in it is
/// single-threaded and its [`Stopwatch`] reads that thread's CPU time (falls back to the
/// calling thread if no thread can be started).
pub fn on_one_thread<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    match ThreadPoolBuilder::new().num_threads(1).build() {
        Ok(pool) => pool.install(f),
        Err(_) => f(),
    }
}

/// A timer of the current thread's CPU time where the platform reports it (64-bit Linux),
/// else of wall-clock time: on a shared machine the CPU time leaves out the time other
/// processes had the core.
#[derive(Clone, Copy, Debug)]
pub struct Stopwatch {
    wall: Instant,
    cpu: Option<u64>,
}

impl Stopwatch {
    /// Starts timing.
    pub fn start() -> Self {
        Self {
            cpu: thread_cpu_ns(),
            wall: Instant::now(),
        }
    }

    /// Seconds since [`Stopwatch::start`]: CPU seconds of this thread, or wall-clock seconds.
    /// Read it on the thread that started it.
    pub fn seconds(&self) -> f64 {
        match (self.cpu, thread_cpu_ns()) {
            (Some(a), Some(b)) if b >= a => (b - a) as f64 * 1e-9,
            _ => self.wall.elapsed().as_secs_f64(),
        }
    }
}

/// ns this thread has run on a CPU: `clock_gettime(CLOCK_THREAD_CPUTIME_ID)` through
/// `libc` where the platform has that clock, `None` elsewhere.
#[cfg(any(target_os = "linux", target_os = "android", target_os = "macos"))]
fn thread_cpu_ns() -> Option<u64> {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `t` is a valid, writable `timespec` of the platform's own layout (libc's), and
    // `clock_gettime` writes that struct and nothing else.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    let (secs, nanos) = (
        u64::try_from(t.tv_sec).ok()?,
        u64::try_from(t.tv_nsec).ok()?,
    );
    (rc == 0).then(|| secs * 1_000_000_000 + nanos)
}

#[cfg(not(any(target_os = "linux", target_os = "android", target_os = "macos")))]
fn thread_cpu_ns() -> Option<u64> {
    None
}

/// `n·ln n` (of at least 2): how a top-down build's time grows with its primitives.
pub fn nlogn(n: usize) -> f64 {
    let n = n.max(2) as f64;
    n * n.ln()
}

/// `$f::<Aabb, T, Shape>(args)` with `T` the box-tree traversal that `$kind` names.
macro_rules! with_traversal {
    ($kind:expr, $f:ident($($arg:expr),*)) => {
        match $kind {
            TraversalKind::Dfs => $f::<Aabb, Dfs, Shape>($($arg),*),
            TraversalKind::Ordered => $f::<Aabb, Ordered, Shape>($($arg),*),
            TraversalKind::PriorityQueue => $f::<Aabb, PriorityQueue, Shape>($($arg),*),
        }
    };
}

/// Seconds to trace `sample` through a box tree with `traversal`, the fastest of `repeats`.
pub(crate) fn time_trace(
    traversal: TraversalKind,
    bvh: &Bvh<Aabb>,
    prims: &[Shape],
    sample: &RaySample,
    repeats: usize,
) -> f64 {
    with_traversal!(traversal, trace_time(bvh, prims, sample, repeats))
}

/// [`measure_tree`] for a box tree already built, with a run-time traversal.
pub(crate) fn measure_aabb(
    traversal: TraversalKind,
    bvh: Bvh<Aabb>,
    build_seconds: f64,
    prims: &[Shape],
    sample: &RaySample,
    params: &BuildParams,
    timing: &Timing,
) -> Measured {
    with_traversal!(
        traversal,
        measure_tree(&bvh, build_seconds, prims, sample, params, timing)
    )
}

/// At most `cap` of `prims`, evenly spread over the slice (all of them when they fit).
pub fn evenly_spread<P: Clone>(prims: &[P], cap: usize) -> Vec<P> {
    let (n, cap) = (prims.len(), cap.max(1));
    if n <= cap {
        return prims.to_vec();
    }
    (0..cap).map(|i| prims[i * n / cap].clone()).collect()
}

/// Seconds to build `(bv, builder)` over `prims`, once (a probe: scale it yourself).
pub fn probe_build_seconds(
    prims: &[Shape],
    bv: BvKind,
    builder: BuilderKind,
    params: &BuildParams,
) -> Result<f64, BuildError> {
    fn build<V: BoundingVolume>(
        prims: &[Shape],
        builder: BuilderKind,
        params: &BuildParams,
    ) -> Result<f64, BuildError> {
        let start = Stopwatch::start();
        black_box(Bvh::<V>::build(prims, builder, params)?);
        Ok(start.seconds())
    }
    macro_rules! probe {
        ($v:ty) => {
            build::<$v>(prims, builder, params)
        };
    }
    crate::with_bv_kind!(bv, probe)
}

/// The rays of a sample: primary rays through an even sub-grid of the camera's pixels, and
/// the shadow rays their hits cast towards the scene's lights (or the default light).
///
/// Shadow rays are made as shading makes them — from the hit point offset along the
/// geometric normal, towards each light in front of the surface — except that the shading
/// normal's own test is left out (it only drops a few rays near silhouettes).
#[derive(Clone, Debug, PartialEq)]
pub struct RaySample {
    /// Primary rays.
    pub primary: Vec<Ray>,
    /// Shadow rays (empty with shadows off).
    pub shadow: Vec<Ray>,
    /// Every `stride`-th pixel in x and y was sampled.
    pub stride: u32,
}

impl RaySample {
    /// The sample of `camera` over `scene`, every `stride`-th pixel (at least 1); the hits
    /// come from a binned-SAH box tree built here.
    pub fn new(
        scene: &Scene,
        camera: &Camera,
        stride: u32,
        shadows: bool,
    ) -> Result<Self, RenderError> {
        let bvh = Bvh::<Aabb>::build(&scene.shapes, BuilderKind::BinnedSah, &BuildParams::new())?;
        Ok(Self::from_tree(
            scene,
            &scene.shapes,
            &bvh,
            camera,
            stride,
            shadows,
        ))
    }

    /// As [`RaySample::new`], with `prims` (the scene's shapes, or a subset) and a tree over
    /// them to find the hits with.
    pub(crate) fn from_tree(
        scene: &Scene,
        prims: &[Shape],
        bvh: &Bvh<Aabb>,
        camera: &Camera,
        stride: u32,
        shadows: bool,
    ) -> Self {
        let stride = stride.max(1);
        let (w, h) = (camera.width(), camera.height());
        let offset = |side: u32| (stride / 2).min(side - 1);
        let primary: Vec<Ray> = (offset(h)..h)
            .step_by(stride as usize)
            .flat_map(|y| {
                (offset(w)..w)
                    .step_by(stride as usize)
                    .map(move |x| camera.ray(x, y))
            })
            .collect();
        let mut shadow = Vec::new();
        if shadows && !prims.is_empty() {
            let lights = Lighting::for_scene(scene, camera, true).lights;
            for ray in &primary {
                let Some(hit) = bvh.closest_hit(prims, ray) else {
                    continue;
                };
                let (p, error) = prims[hit.prim as usize].hit_point(ray, &hit.prim_hit());
                let normal = hit.facing(ray.dir);
                for light in &lights {
                    let (l, reach) = match light.kind {
                        LightKind::Point(at) => {
                            let d = at - p;
                            (
                                d.try_normalize(),
                                d.length() * super::shade::POINT_LIGHT_REACH,
                            )
                        }
                        LightKind::Directional(dir) => ((-dir).try_normalize(), f32::INFINITY),
                    };
                    let Some(l) = l else { continue };
                    if normal.dot(l) <= 0.0 {
                        continue;
                    }
                    let origin = offset_ray_origin(p, error, normal);
                    shadow.push(Ray::with_interval(origin, l, SHADOW_T_MIN, reach));
                }
            }
        }
        Self {
            primary,
            shadow,
            stride,
        }
    }
}

/// How hard [`measure`] times.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Timing {
    /// Builds taking less than [`Timing::repeat_below`] seconds are repeated this many times
    /// in all, and the fastest kept.
    pub build_repeats: usize,
    /// See [`Timing::build_repeats`].
    pub repeat_below: f64,
    /// Timed passes over the sample (uncounted), the fastest kept; 0 skips timing the trace.
    pub trace_repeats: usize,
    /// Whether to time `B` and `l` (else they are reported as 0).
    pub test_costs: bool,
    /// Seconds each of the three timed runs of a `B` or `l` loop lasts, about.
    pub cost_seconds: f64,
    /// Rays of the sample whose unpruned walks `B` and `l` are timed on, at most.
    pub cost_rays: usize,
}

impl Timing {
    /// What [`choose`](crate::render::auto::choose) uses: the better of two builds under 50 ms, no
    /// trace timing, 1 ms `B`/`l` loops on 64 rays.
    pub const QUICK: Timing = Timing {
        build_repeats: 2,
        repeat_below: 0.05,
        trace_repeats: 0,
        test_costs: true,
        cost_seconds: 0.001,
        cost_rays: 64,
    };
    /// What the trade report uses: best of 3 builds under 0.5 s, best of 3 traces, 10 ms
    /// `B`/`l` loops on 512 rays.
    pub const REPORT: Timing = Timing {
        build_repeats: 3,
        repeat_below: 0.5,
        trace_repeats: 3,
        test_costs: true,
        cost_seconds: 0.01,
        cost_rays: 512,
    };
}

/// One configuration, measured on a [`RaySample`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measured {
    /// Seconds to build the tree (the fastest of the repeats).
    pub build_seconds: f64,
    /// The tree's shape, SAH cost and bytes.
    pub tree: TreeStats,
    /// Counts of the primary rays (closest hit).
    pub primary: Counts,
    /// Counts of the shadow rays (any hit).
    pub shadow: Counts,
    /// Primary rays traced.
    pub primary_rays: usize,
    /// Shadow rays traced.
    pub shadow_rays: usize,
    /// ns per ray–BV test (0 when not timed).
    pub b_ns: f64,
    /// ns per ray–primitive test (0 when not timed).
    pub l_ns: f64,
    /// Seconds to trace every ray of the sample once, uncounted (0 when not timed).
    pub trace_seconds: f64,
}

impl Measured {
    /// Primary and shadow counts together.
    pub fn counts(&self) -> Counts {
        let mut c = self.primary;
        c += self.shadow;
        c
    }

    /// Rays traced, primary and shadow.
    pub fn rays(&self) -> usize {
        self.primary_rays + self.shadow_rays
    }
}

/// Builds `(bv, builder)` over `prims`, traces `sample` through it with `traversal`, counting,
/// and times what `timing` asks.
pub fn measure(
    prims: &[Shape],
    sample: &RaySample,
    bv: BvKind,
    builder: BuilderKind,
    traversal: TraversalKind,
    params: &BuildParams,
    timing: &Timing,
) -> Result<Measured, BuildError> {
    macro_rules! go {
        ($v:ty) => {
            match traversal {
                TraversalKind::Dfs => {
                    measure_typed::<$v, Dfs, Shape>(prims, sample, builder, params, timing)
                }
                TraversalKind::Ordered => {
                    measure_typed::<$v, Ordered, Shape>(prims, sample, builder, params, timing)
                }
                TraversalKind::PriorityQueue => measure_typed::<$v, PriorityQueue, Shape>(
                    prims, sample, builder, params, timing,
                ),
            }
        };
    }
    crate::with_bv_kind!(bv, go)
}

/// [`measure`] for any volume type, traversal and primitive type.
pub fn measure_typed<V: BoundingVolume, T: Traversal, P: Primitive>(
    prims: &[P],
    sample: &RaySample,
    builder: BuilderKind,
    params: &BuildParams,
    timing: &Timing,
) -> Result<Measured, BuildError> {
    let start = Stopwatch::start();
    let mut bvh = Bvh::<V>::build(prims, builder, params)?;
    let mut build_seconds = start.seconds();
    if build_seconds < timing.repeat_below {
        for _ in 1..timing.build_repeats {
            let start = Stopwatch::start();
            bvh = Bvh::<V>::build(prims, builder, params)?;
            build_seconds = build_seconds.min(start.seconds());
        }
    }
    Ok(measure_tree::<V, T, P>(
        &bvh,
        build_seconds,
        prims,
        sample,
        params,
        timing,
    ))
}

/// [`measure_typed`] of a tree already built (in `build_seconds`).
pub fn measure_tree<V: BoundingVolume, T: Traversal, P: Primitive>(
    bvh: &Bvh<V>,
    build_seconds: f64,
    prims: &[P],
    sample: &RaySample,
    params: &BuildParams,
    timing: &Timing,
) -> Measured {
    let (mut primary, mut shadow) = (Counts::default(), Counts::default());
    for r in &sample.primary {
        T::closest_hit(bvh, prims, r, &mut primary);
    }
    for r in &sample.shadow {
        T::any_hit(bvh, prims, r, &mut shadow);
    }
    let (b_ns, l_ns) = if timing.test_costs {
        let rays = evenly_picked(sample, timing.cost_rays);
        test_costs(bvh, prims, &rays, timing.cost_seconds)
    } else {
        (0.0, 0.0)
    };
    Measured {
        build_seconds,
        tree: bvh.stats(params),
        primary,
        shadow,
        primary_rays: sample.primary.len(),
        shadow_rays: sample.shadow.len(),
        b_ns,
        l_ns,
        trace_seconds: trace_time::<V, T, P>(bvh, prims, sample, timing.trace_repeats),
    }
}

/// Seconds to trace every ray of `sample` once, uncounted: the fastest of `repeats` (0 when
/// `repeats` is 0).
pub fn trace_time<V: BoundingVolume, T: Traversal, P: Primitive>(
    bvh: &Bvh<V>,
    prims: &[P],
    sample: &RaySample,
    repeats: usize,
) -> f64 {
    let trace = || {
        for r in &sample.primary {
            black_box(T::closest_hit(bvh, prims, black_box(r), &mut NoCount));
        }
        for r in &sample.shadow {
            black_box(T::any_hit(bvh, prims, black_box(r), &mut NoCount));
        }
    };
    let best = (0..repeats)
        .map(|_| {
            let start = Stopwatch::start();
            trace();
            start.seconds()
        })
        .fold(f64::INFINITY, f64::min);
    if repeats == 0 {
        0.0
    } else {
        best
    }
}

/// The tests an unpruned walk of the tree makes for one ray: every node whose parent the ray
/// enters (the root too), and every primitive of every leaf it enters — what `B` and `l`
/// are timed over (here and in `examples/bv_costs.rs`).
pub fn walk<V: BoundingVolume>(
    bvh: &Bvh<V>,
    ray: &Ray,
    cache: &V::RayCache,
) -> (Vec<u32>, Vec<u32>) {
    let (mut nodes, mut prims) = (Vec::new(), Vec::new());
    let mut stack = if bvh.nodes().is_empty() {
        vec![]
    } else {
        vec![0u32]
    };
    while let Some(i) = stack.pop() {
        nodes.push(i);
        let node = &bvh.nodes()[i as usize];
        if node.bv.ray_interval(ray, cache, ray.t_max).is_none() {
            continue;
        }
        if node.is_leaf {
            prims.extend_from_slice(bvh.leaf_prims(node));
        } else {
            stack.extend(node.range().map(|c| c as u32));
        }
    }
    (nodes, prims)
}

/// Up to `n` rays of the sample, primary and shadow alike, evenly picked.
fn evenly_picked(sample: &RaySample, n: usize) -> Vec<Ray> {
    let all: Vec<&Ray> = sample.primary.iter().chain(&sample.shadow).collect();
    all.iter()
        .step_by((all.len() / n.max(1)).max(1))
        .map(|r| **r)
        .collect()
}

/// `B` and `l` in ns: the BV and primitive tests of [`walk`] for `rays`, timed in tight
/// loops of about `seconds` each ([`ns_per_item`]) — the mix of hits and near misses a
/// traversal meets, without its bookkeeping. Each ray's cache is made beforehand, once, as a
/// traversal makes it.
pub fn test_costs<V: BoundingVolume, P: Primitive>(
    bvh: &Bvh<V>,
    prims: &[P],
    rays: &[Ray],
    seconds: f64,
) -> (f64, f64) {
    let caches: Vec<V::RayCache> = rays.iter().map(V::prepare_ray).collect();
    let tests: Vec<(Vec<u32>, Vec<u32>)> = rays
        .iter()
        .zip(&caches)
        .map(|(r, c)| walk(bvh, r, c))
        .collect();
    let node_tests: usize = tests.iter().map(|t| t.0.len()).sum();
    let prim_tests: usize = tests.iter().map(|t| t.1.len()).sum();
    let bv = ns_per_item(node_tests, seconds, || {
        for ((r, c), (nodes, _)) in rays.iter().zip(&caches).zip(&tests) {
            for &n in nodes {
                let bv = black_box(&bvh.nodes()[n as usize].bv);
                black_box(bv.ray_interval(r, c, r.t_max));
            }
        }
    });
    let prim = ns_per_item(prim_tests, seconds, || {
        for (r, (_, ps)) in rays.iter().zip(&tests) {
            for &p in ps {
                black_box(black_box(&prims[p as usize]).intersect(r));
            }
        }
    });
    (bv, prim)
}

/// ns per item of `f`, which does `items` of them: the fastest of three runs, each repeating
/// `f` for about `seconds` (0 when there are no items) — the run least disturbed by whatever
/// else the machine does.
pub fn ns_per_item(items: usize, seconds: f64, mut f: impl FnMut()) -> f64 {
    if items == 0 {
        return 0.0;
    }
    let start = Stopwatch::start();
    f();
    let once = start.seconds();
    let repeats = (seconds / once.max(1e-9)).ceil().clamp(1.0, 1e6) as usize;
    let best = (0..3)
        .map(|_| {
            let start = Stopwatch::start();
            for _ in 0..repeats {
                f();
            }
            start.seconds()
        })
        .fold(f64::INFINITY, f64::min);
    best * 1e9 / (items * repeats) as f64
}
