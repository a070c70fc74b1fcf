//! What every view's answers are checked against before anything is timed.

use bvhrender::geometry::{Hit, Ray, Triangle};

use super::BatchView;

/// A query answer reduced to what is compared: `(t, primitive)`.
pub type Answer = Option<(f32, u32)>;

/// Compares `got` with the reference answers; panics on a disagreement other than an exact
/// tie, except for up to `allowed_misses` hit/miss disagreements, which are counted.
pub fn check(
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

pub fn answer(h: Option<Hit>) -> Answer {
    h.map(|h| (h.t, h.prim))
}

/// The batch groups' check: our batch answers must be our single-ray answers (`answers[0]`)
/// bit for bit; Embree's may differ where its triangle test rounds differently, and are
/// counted.
pub fn batches(id: &str, views: &[BatchView<'_>], answers: &[Vec<Answer>]) {
    let bits = |a: &Answer| a.map(|(t, p)| (t.to_bits(), p));
    for (v, got) in views.iter().zip(answers) {
        let differ = got
            .iter()
            .zip(&answers[0])
            .filter(|(a, b)| bits(a) != bits(b))
            .count();
        if v.name.starts_with("wide") {
            assert_eq!(differ, 0, "{id}/{}: batch answers differ", v.name);
            continue;
        }
        // Embree's triangle test rounds differently: most of its `t`s differ from ours in the
        // last bits. What counts is a different hit or miss, or a `t` beyond the single-ray
        // check's 1e-4 relative tolerance.
        let disagree = got
            .iter()
            .zip(&answers[0])
            .filter(|(a, b)| match (a, b) {
                (Some((t, _)), Some((t0, _))) => (t - t0).abs() > 1e-4 * t0.abs().max(1e-30),
                (None, None) => false,
                _ => true,
            })
            .count();
        eprintln!(
            "compare: {id}/{}: {disagree} answers disagree with ours (hit or miss, or t beyond \
             1e-4 relative), {differ} differ in any bit",
            v.name
        );
    }
}
