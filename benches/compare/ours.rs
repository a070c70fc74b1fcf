//! This crate's views: the generic ordered traversal of a binary binned-SAH `Bvh<Aabb>`
//! (`generic`, the reference every other view is checked against) and the fast path
//! ([`WideBvh`]) from the binned SAH (`wide`, the CPU's own width; `wide4` forced to the
//! 4-wide SSE2 layout), the full-sweep SAH (`wide-sweep`) and the full-sweep SAH with
//! reinsertion (`wide-quality`).

use std::hint::black_box;
use std::time::Instant;

use bvhrender::bvh::build::{BuildParams, BuilderKind, DEFAULT_REINSERTION_ROUNDS};
use bvhrender::bvh::volume::Aabb;
use bvhrender::bvh::wide::{NodeWidth, WideBuilder, WideBvh, WideParams};
use bvhrender::bvh::Bvh;
use bvhrender::geometry::{Ray, Triangle};

use super::check::{answer, Answer};
use super::scenes::load_scenes;
use super::{stat_line, time, BatchTracer, BatchView, BuildView, Query, Tolerance, Tracer, View};

/// The generic tree over its triangles.
struct Generic<'a> {
    bvh: &'a Bvh<Aabb>,
    tris: &'a [Triangle],
}

impl Tracer for Generic<'_> {
    fn trace(&self, query: Query, ray: &Ray, _: &obvhs::ray::Ray) -> Answer {
        match query {
            Query::Closest => answer(self.bvh.closest_hit(self.tris, ray)),
            Query::Occluded => Query::occluded(self.bvh.any_hit(self.tris, ray)),
        }
    }
}

impl Tracer for WideBvh {
    fn trace(&self, query: Query, ray: &Ray, _: &obvhs::ray::Ray) -> Answer {
        match query {
            Query::Closest => answer(self.closest_hit(ray)),
            Query::Occluded => Query::occluded(self.any_hit(ray)),
        }
    }
}

/// The fast path's batch queries (packets where the rays are coherent).
struct Batches<'a>(&'a WideBvh);

impl BatchTracer for Batches<'_> {
    fn trace_batch(&self, query: Query, rays: &[Ray], _: &[obvhs::ray::Ray], out: &mut [Answer]) {
        match query {
            Query::Closest => {
                let mut hits = vec![None; rays.len()];
                self.0.closest_hits(rays, &mut hits);
                for (h, o) in hits.into_iter().zip(out) {
                    *o = answer(h);
                }
            }
            Query::Occluded => {
                let mut any = vec![false; rays.len()];
                self.0.any_hits(rays, &mut any);
                for (h, o) in any.into_iter().zip(out) {
                    *o = Query::occluded(h);
                }
            }
        }
    }
}

/// The fast path's trees, by how they are built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Wide {
    /// Binned SAH, the CPU's own width.
    Binned,
    /// Binned SAH, forced to 4 wide.
    Binned4,
    /// Full-sweep SAH.
    Sweep,
    /// Full-sweep SAH and reinsertion.
    Quality,
}

impl Wide {
    fn build(self, tris: &[Triangle]) -> WideBvh {
        match self {
            Wide::Binned => WideBvh::new(tris, &WideParams::fast_build()),
            Wide::Binned4 => {
                WideBvh::new(tris, &WideParams::fast_build().with_width(NodeWidth::Four))
            }
            Wide::Sweep => WideBvh::new(
                tris,
                &WideParams::fast_build().with_builder(WideBuilder::Sweep),
            ),
            Wide::Quality => WideBvh::new(
                tris,
                &WideParams::fast_build().with_builder(WideBuilder::Quality),
            ),
        }
        .unwrap()
    }
}

fn build_generic(tris: &[Triangle], builder: BuilderKind, params: &BuildParams) -> Bvh<Aabb> {
    Bvh::<Aabb>::build(tris, builder, params).unwrap()
}

/// Everything of ours built over one scene for the query groups.
pub struct Trees {
    generic: Bvh<Aabb>,
    /// `wide`, `wide4`, `wide-sweep`, `wide-quality`, in the views' order.
    wide: Vec<(&'static str, WideBvh)>,
}

impl Trees {
    /// Builds every tree once, printing build times, SAH costs and memory.
    pub fn new(tris: &[Triangle]) -> Self {
        let params = BuildParams::new();
        let n = tris.len();
        let (generic, t) = time(|| build_generic(tris, BuilderKind::BinnedSah, &params));
        let sah = generic.stats(&params).sah_cost;
        stat_line("generic binned (binary)", t, sah, generic.memory_bytes(), n);
        let mut wide = Vec::new();
        for (name, kind) in [
            ("wide", Wide::Binned),
            ("wide4", Wide::Binned4),
            ("wide-sweep", Wide::Sweep),
            ("wide-quality", Wide::Quality),
        ] {
            let (w, t) = time(|| kind.build(tris));
            let what = format!("{name} ({}-wide)", w.arity());
            stat_line(&what, t, w.sah_cost(&params), w.memory_bytes(), n);
            wide.push((name, w));
        }
        let sweep = build_generic(tris, BuilderKind::Sah, &params);
        let binned_wide = build_generic(
            tris,
            BuilderKind::BinnedSah,
            &WideParams::fast_build().build_params,
        );
        eprintln!(
            "  {:<28} binary SAH: binned {:.3}, sweep {:.3}, binned with wide params {:.3}; \
             wide leaf blocks {:.1} B/tri",
            "",
            sah,
            sweep.stats(&params).sah_cost,
            binned_wide.stats(&params).sah_cost,
            wide[0].1.triangle_bytes() as f64 / n as f64
        );
        // Its regrouped leaves are priced by the layout's own costs: the unit costs above
        // overcharge them.
        eprintln!(
            "  {:<28} wide SAH with WideParams::fast_build()'s costs: sweep {:.3}, quality {:.3}",
            "",
            wide[2].1.sah_cost(&WideParams::fast_build().build_params),
            wide[3].1.sah_cost(&WideParams::fast_build().build_params)
        );
        // With reinsertion: the binary SAH, and the pass's time (the build with it less the
        // build without).
        let quality = params.with_reinsertion_rounds(DEFAULT_REINSERTION_ROUNDS);
        for builder in [BuilderKind::Sah, BuilderKind::BinnedSah, BuilderKind::Ploc] {
            let (plain, t_plain) = time(|| build_generic(tris, builder, &params));
            let (better, t) = time(|| build_generic(tris, builder, &quality));
            eprintln!(
                "  {:<28} binary SAH: {builder} {:.3}, with {DEFAULT_REINSERTION_ROUNDS} rounds \
                 of reinsertion {:.3} (pass {:.0} ms)",
                "",
                plain.stats(&params).sah_cost,
                better.stats(&params).sah_cost,
                (t.as_secs_f64() - t_plain.as_secs_f64()) * 1e3
            );
        }
        Trees { generic, wide }
    }

    /// `generic` (the reference) first, then the fast path's trees.
    pub fn views<'a>(&'a self, tris: &'a [Triangle]) -> Vec<View<'a>> {
        let generic = Generic {
            bvh: &self.generic,
            tris,
        };
        let mut views = vec![View {
            name: "generic".into(),
            tracer: Box::new(generic),
            tolerance: Tolerance::Exact,
        }];
        views.extend(self.wide.iter().map(|(name, w)| View {
            name: (*name).into(),
            tracer: Box::new(w) as Box<dyn Tracer + 'a>,
            tolerance: Tolerance::Exact,
        }));
        views
    }

    /// The single-ray loop and the batch query of `wide` and `wide4`: `wide` first, whose
    /// answers every other of ours must equal bit for bit; `wide-batch` second, which the quick
    /// table's ratios are to.
    pub fn batch_views(&self) -> Vec<BatchView<'_>> {
        let mut views = Vec::new();
        for (name, w) in &self.wide[..2] {
            views.push(BatchView {
                name: (*name).into(),
                tracer: Box::new(super::Singles(w)),
            });
            views.push(BatchView {
                name: format!("{name}-batch"),
                tracer: Box::new(Batches(w)),
            });
        }
        views
    }
}

impl<T: Tracer + ?Sized> Tracer for &T {
    fn trace(&self, query: Query, ray: &Ray, ob: &obvhs::ray::Ray) -> Answer {
        (**self).trace(query, ray, ob)
    }
}

/// Runs a closure on one thread: rayon's pool of one with the `parallel` feature (obvhs is
/// built without its own), directly otherwise.
pub type OneThread = Box<dyn Fn(&mut (dyn FnMut() -> usize + Send)) -> usize + Send + Sync>;

pub fn single_thread() -> OneThread {
    #[cfg(feature = "parallel")]
    {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        Box::new(move |f: &mut (dyn FnMut() -> usize + Send)| pool.install(f))
    }
    #[cfg(not(feature = "parallel"))]
    {
        Box::new(|f: &mut (dyn FnMut() -> usize + Send)| f())
    }
}

/// Our builds of the build group: `wide` first (the quick table's ratios are to it).
pub fn build_views<'a>(tris: &'a [Triangle], one: &'a OneThread) -> Vec<BuildView<'a>> {
    let mut views = Vec::new();
    for (name, kind) in [("wide", Wide::Binned), ("wide-sweep", Wide::Sweep)] {
        views.push(BuildView {
            name: name.into(),
            build: Box::new(move || one(&mut || kind.build(tris).prim_count())),
        });
        #[cfg(feature = "parallel")]
        if kind == Wide::Binned {
            views.push(BuildView {
                name: "wide-2threads".into(),
                build: Box::new(move || kind.build(tris).prim_count()),
            });
        }
    }
    views.push(BuildView {
        name: "generic".into(),
        build: Box::new(move || {
            one(&mut || {
                build_generic(tris, BuilderKind::BinnedSah, &BuildParams::new())
                    .nodes()
                    .len()
            })
        }),
    });
    views
}

/// The fast path on rayon's pool against itself on one thread, interleaved: the best of
/// `rounds` of each, in seconds.
#[cfg(feature = "parallel")]
pub fn threads_against_one(
    rounds: usize,
    view: &View<'_>,
    query: Query,
    rays: &[Ray],
    ob_rays: &[obvhs::ray::Ray],
) -> (usize, f64, f64) {
    use rayon::prelude::*;
    let best = super::best_of_rounds(rounds, 2, |k| {
        let hit = |(r, o): (&Ray, &obvhs::ray::Ray)| view.tracer.trace(query, r, o).is_some();
        let n = if k == 0 {
            rays.par_iter().zip(ob_rays).filter(|&p| hit(p)).count()
        } else {
            rays.iter().zip(ob_rays).filter(|&p| hit(p)).count()
        };
        black_box(n);
    });
    (rayon::current_num_threads(), best[0], best[1])
}

/// `COMPARE_PROFILE=closest|shadow|build` with `COMPARE_SCENES=<one scene>`: traces that
/// scene's rays through the fast path (or builds it) a few times and exits, without
/// criterion — for running under `perf record` or
/// `valgrind --tool=callgrind --toggle-collect='*closest_hit_impl*'` (or `*any_hit_impl*`).
pub fn profile(kind: &str) {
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
                one(&mut || Wide::Binned.build(black_box(&b.tris)).arity());
                best = best.min(start.elapsed().as_secs_f64() * 1e3);
            }
            let sah = Wide::Binned.build(&b.tris).sah_cost(&BuildParams::new());
            eprintln!(
                "profile build/{}: {best:.2} ms, best of {passes} builds (SAH {sah:.2})",
                b.name
            );
            continue;
        }
        let wide = Wide::Binned.build(&b.tris);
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
