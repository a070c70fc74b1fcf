//! The wide layout as one of `--bv auto`'s candidates: where the render would trace boxes
//! through [`WideBvh`], the box candidates' generic trees are not what it traces, so auto
//! measures the wide tree itself — built over the whole scene, timed over the whole scene's
//! ray sample (the same single-threaded CPU time as the reference), and counted in a second
//! pass with [`Counts`] (`n` = child boxes tested, `m` = child boxes hit, `p` = triangle,
//! sphere and cone lanes tested, as [`crate::bvh::wide`] defines them). Its estimate is that
//! measurement, not the `n·B + p·l` model: the wide kernel's cost per test is not the tight
//! loops' `B` and `l`.

use super::super::measure::{RaySample, Stopwatch};
use super::{Candidate, Estimate};
use crate::bvh::build::{BuildError, BuildParams, BuilderKind};
use crate::bvh::traverse::Counts;
use crate::bvh::volume::{Aabb, BvKind};
use crate::bvh::wide::{WideBuilder, WideBvh, WideParams};
use crate::bvh::Bvh;
use crate::scene::Scene;

/// Traces of the sample timed, best taken (as the reference's).
const TRACE_ROUNDS: usize = 3;

/// The wide tree over the whole `scene` by `builder` with the wide layout's `params`, as the
/// renderer builds it (`render/dispatch.rs`), and its estimate for a render of `pixels`
/// primary rays from `sample` (taken over the whole scene).
pub(super) fn candidate(
    scene: &Scene,
    sample: &RaySample,
    params: &BuildParams,
    builder: BuilderKind,
    pixels: f64,
) -> Result<Candidate, BuildError> {
    let params = params.with_arity(2);
    let build = || -> Result<WideBvh, BuildError> {
        let wide = WideParams::fast_build().with_build_params(params);
        match WideBuilder::from_kind(builder, params.reinsertion_rounds > 0) {
            Some(wb) => WideBvh::new(&scene.shapes, &wide.with_builder(wb)),
            None => {
                let bvh: Bvh<Aabb> = builder.build(&scene.shapes, &params)?;
                WideBvh::compile(bvh, &scene.shapes, &wide)
            }
        }
    };
    // Timed twice when short, as the reference's build is (a busy machine can stretch one
    // run several times).
    let start = Stopwatch::start();
    let mut wide = build()?;
    let mut build_seconds = start.seconds();
    if build_seconds < 0.25 {
        let again = Stopwatch::start();
        wide = build()?;
        build_seconds = build_seconds.min(again.seconds());
    }
    let mut best = f64::INFINITY;
    for _ in 0..TRACE_ROUNDS {
        let start = Stopwatch::start();
        let mut hits = 0usize;
        for r in &sample.primary {
            hits += usize::from(wide.closest_hit(r).is_some());
        }
        for r in &sample.shadow {
            hits += usize::from(wide.any_hit(r));
        }
        std::hint::black_box(hits);
        best = best.min(start.seconds());
    }
    let mut counts = Counts::default();
    for r in &sample.primary {
        wide.closest_hit_counted(r, &mut counts);
    }
    for r in &sample.shadow {
        wide.any_hit_counted(r, &mut counts);
    }
    let rays = (sample.primary.len() + sample.shadow.len()).max(1) as f64;
    let ray_scale = pixels / sample.primary.len().max(1) as f64;
    Ok(Candidate {
        bv: BvKind::Aabb,
        builder,
        wide: true,
        estimate: Ok(Estimate {
            build_seconds,
            trace_seconds: best * ray_scale,
            n: counts.bv_tests as f64 / rays,
            m: counts.bv_hits as f64 / rays,
            p: counts.prim_tests as f64 / rays,
            b_ns: f64::NAN,
            l_ns: f64::NAN,
        }),
    })
}
