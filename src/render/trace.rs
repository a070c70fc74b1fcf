//! The parallel pixel loop, generic over the queries (a tree of one volume kind, traversal
//! and primitive test, or the wide layout) and the counter, so that each combination is
//! compiled on its own and the hot loop holds no dynamic dispatch.

use std::marker::PhantomData;
use std::ops::AddAssign;
use std::time::Instant;

use rayon::prelude::*;

use super::camera::Camera;
use super::shade::{ambient_in, light_terms_in, shade_lights_in, Lighting, Surfaces};
use super::{Pixel, Progress};
use crate::bvh::traverse::{Counter, Counts, NoCount, Traversal};
use crate::bvh::volume::BoundingVolume;
use crate::bvh::wide::{PacketCounts, WideBvh};
use crate::bvh::Bvh;
use crate::geometry::{Hit, Primitive, Ray};
use crate::scene::Scene;
use glam::Vec3;

/// A counter the pixel loop can start afresh per ray and read back.
pub(crate) trait RayCounter: Counter + Default {
    /// What was counted (all zero for [`NoCount`]).
    fn counts(&self) -> Counts;
}

impl RayCounter for NoCount {
    #[inline(always)]
    fn counts(&self) -> Counts {
        Counts::default()
    }
}

impl RayCounter for Counts {
    #[inline(always)]
    fn counts(&self) -> Counts {
        *self
    }
}

/// One render's inputs besides the tree.
pub(crate) struct Job<'a> {
    pub scene: &'a Scene,
    pub camera: &'a Camera,
    pub lighting: &'a Lighting,
    /// Count BV and primitive tests ([`Counts`]) or not ([`NoCount`]).
    pub count: bool,
    /// Trace in batches (primary rays in 4×4 tiles, shadow rays per light) where the queries
    /// trace packets ([`Queries::BATCHED`]); off, every ray is traced alone.
    pub packets: bool,
    pub progress: &'a dyn Progress,
}

/// Rays cast and their counters, summed.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Totals {
    pub primary_rays: u64,
    pub shadow_rays: u64,
    pub counts: super::RayCounts,
    /// What the batch queries traced how: primary rays, then shadow rays.
    pub packets: [PacketCounts; 2],
}

impl AddAssign for Totals {
    fn add_assign(&mut self, o: Self) {
        self.primary_rays += o.primary_rays;
        self.shadow_rays += o.shadow_rays;
        self.counts.primary += o.counts.primary;
        self.counts.shadow += o.counts.shadow;
        self.packets[0] += o.packets[0];
        self.packets[1] += o.packets[1];
    }
}

/// The traced image.
pub(crate) struct Traced {
    pub pixels: Vec<Pixel>,
    pub totals: Totals,
    /// The uncounted trace's time.
    pub seconds: f64,
    /// The counted pass's time, when there was one.
    pub count_seconds: Option<f64>,
}

/// The two queries shading needs, bound to one tree: what the pixel loop is generic over.
pub(crate) trait Queries: Sync {
    /// The closest hit of `ray`.
    fn closest_hit<C: Counter>(&self, ray: &Ray, counter: &mut C) -> Option<Hit>;
    /// Whether anything is hit within the ray's range.
    fn any_hit<C: Counter>(&self, ray: &Ray, counter: &mut C) -> bool;
    /// Whether the batch queries trace packets, so the pixel loop should pass tiles.
    const BATCHED: bool = false;
    /// The closest hit of every ray (one by one unless the queries trace packets).
    fn closest_hits<C: Counter>(
        &self,
        rays: &[Ray],
        out: &mut [Option<Hit>],
        counter: &mut C,
        packets: &mut PacketCounts,
    ) {
        closest_one_by_one(self, rays, out, counter, packets);
    }
    /// Whether each ray hits anything within its range.
    fn any_hits<C: Counter>(
        &self,
        rays: &[Ray],
        out: &mut [bool],
        counter: &mut C,
        packets: &mut PacketCounts,
    ) {
        any_one_by_one(self, rays, out, counter, packets);
    }
}

/// [`Queries::closest_hits`] ray by ray: the default, and what a tree without packets (or a
/// counted pass through one whose packets take no counter) does.
pub(crate) fn closest_one_by_one<Q: Queries + ?Sized, C: Counter>(
    q: &Q,
    rays: &[Ray],
    out: &mut [Option<Hit>],
    counter: &mut C,
    packets: &mut PacketCounts,
) {
    packets.single_rays += rays.len() as u64;
    for (r, o) in rays.iter().zip(out) {
        *o = q.closest_hit(r, counter);
    }
}

/// [`Queries::any_hits`] ray by ray (see [`closest_one_by_one`]).
pub(crate) fn any_one_by_one<Q: Queries + ?Sized, C: Counter>(
    q: &Q,
    rays: &[Ray],
    out: &mut [bool],
    counter: &mut C,
    packets: &mut PacketCounts,
) {
    packets.single_rays += rays.len() as u64;
    for (r, o) in rays.iter().zip(out) {
        *o = q.any_hit(r, counter);
    }
}

/// A generic tree of volume kind `V` over primitives `P` (the scene's shapes, or their
/// [`Fast`](crate::geometry::Fast) view), traversed by `T`.
pub(crate) struct TreeQueries<'a, V, T, P> {
    pub bvh: &'a Bvh<V>,
    pub prims: &'a [P],
    pub traversal: PhantomData<fn() -> T>,
}

impl<'a, V, T, P> TreeQueries<'a, V, T, P> {
    pub fn new(bvh: &'a Bvh<V>, prims: &'a [P]) -> Self {
        Self {
            bvh,
            prims,
            traversal: PhantomData,
        }
    }
}

impl<V: BoundingVolume, T: Traversal, P: Primitive + Sync> Queries for TreeQueries<'_, V, T, P> {
    #[inline]
    fn closest_hit<C: Counter>(&self, ray: &Ray, counter: &mut C) -> Option<Hit> {
        T::closest_hit(self.bvh, self.prims, ray, counter)
    }
    #[inline]
    fn any_hit<C: Counter>(&self, ray: &Ray, counter: &mut C) -> bool {
        T::any_hit(self.bvh, self.prims, ray, counter)
    }
}

/// The wide layout, counting what its nodes and leaf blocks test (see [`crate::bvh::wide`]).
impl Queries for WideBvh {
    #[inline]
    fn closest_hit<C: Counter>(&self, ray: &Ray, counter: &mut C) -> Option<Hit> {
        WideBvh::closest_hit_counted(self, ray, counter)
    }
    #[inline]
    fn any_hit<C: Counter>(&self, ray: &Ray, counter: &mut C) -> bool {
        WideBvh::any_hit_counted(self, ray, counter)
    }
    const BATCHED: bool = true;
    #[inline]
    fn closest_hits<C: Counter>(
        &self,
        rays: &[Ray],
        out: &mut [Option<Hit>],
        counter: &mut C,
        packets: &mut PacketCounts,
    ) {
        WideBvh::closest_hits_counted(self, rays, out, counter, packets)
    }
    #[inline]
    fn any_hits<C: Counter>(
        &self,
        rays: &[Ray],
        out: &mut [bool],
        counter: &mut C,
        packets: &mut PacketCounts,
    ) {
        WideBvh::any_hits_counted(self, rays, out, counter, packets)
    }
}

/// The side of the pixel tiles whose primary rays are traced in one batch: 4×4, two packets.
const TILE: usize = 4;

/// The shadow-ray slot of a light term cast without shadows: the term always counts.
const UNSHADOWED: usize = usize::MAX;

/// The pixel loop over one set of queries, shading with one set of surfaces.
struct Tracer<'a, Q, S: ?Sized> {
    queries: &'a Q,
    surfaces: &'a S,
}

impl<Q: Queries, S: Surfaces + ?Sized> Tracer<'_, Q, S> {
    /// Traces and shades the primary ray of pixel `(x, y)`.
    #[inline]
    fn pixel<C: RayCounter>(&self, job: &Job<'_>, x: u32, y: u32, totals: &mut Totals) -> Pixel {
        let ray = job.camera.ray(x, y);
        let mut primary = C::default();
        let hit = self.queries.closest_hit(&ray, &mut primary);
        let mut shadow = C::default();
        let mut shadow_rays = 0;
        let pixel = match hit {
            None => Pixel::miss(job.lighting.background),
            Some(hit) => {
                let occluded = |_, r: &Ray| {
                    shadow_rays += 1;
                    self.queries.any_hit(r, &mut shadow)
                };
                Pixel {
                    color: shade_lights_in(self.surfaces, job.lighting, &ray, &hit, occluded),
                    depth: hit.t,
                    prim: hit.prim,
                    normal: hit.normal,
                    bv_tests: 0,
                    prim_tests: 0,
                }
            }
        };
        let primary = primary.counts();
        totals.primary_rays += 1;
        totals.shadow_rays += shadow_rays;
        totals.counts.primary += primary;
        totals.counts.shadow += shadow.counts();
        Pixel {
            bv_tests: saturate(primary.bv_tests),
            prim_tests: saturate(primary.prim_tests),
            ..pixel
        }
    }

    fn row<C: RayCounter>(&self, job: &Job<'_>, y: u32, row: &mut [Pixel]) -> Totals {
        let mut totals = Totals::default();
        for (x, out) in (0..).zip(row.iter_mut()) {
            *out = self.pixel::<C>(job, x, y, &mut totals);
        }
        job.progress.row_done();
        totals
    }

    /// Traces and shades a band of up to [`TILE`] rows starting at row `y0`: the primary
    /// rays in `TILE`×`TILE` tiles in one batch, then the shadow rays of the hits in one batch
    /// per light, then the shading. The same pixels as [`Tracer::row`] gives, bit for bit
    /// (the batch answers are the single-ray answers); a pixel's counters are its tile
    /// band's primary counters shared out evenly, since a packet's tests belong to all its rays.
    fn band<C: RayCounter>(&self, job: &Job<'_>, y0: u32, band: &mut [Pixel]) -> Totals {
        let width = job.camera.width() as usize;
        let rows = band.len() / width;
        let mut rays = Vec::with_capacity(band.len());
        let mut index = Vec::with_capacity(band.len());
        for tx in (0..width).step_by(TILE) {
            for y in 0..rows {
                for x in tx..(tx + TILE).min(width) {
                    rays.push(job.camera.ray(x as u32, y0 + y as u32));
                    index.push(y * width + x);
                }
            }
        }
        let mut totals = Totals::default();
        let mut primary = C::default();
        let mut hits = vec![None; rays.len()];
        self.queries
            .closest_hits(&rays, &mut hits, &mut primary, &mut totals.packets[0]);
        // Each hit is shaded once: its ambient term, and per light that faces it the term and
        // the shadow ray (kept per light, to be traced in one batch per light). The colour is
        // then summed in `shade_lights`' order, so the pixels are the single-ray loop's.
        let lights = job.lighting.lights.len();
        let mut per_light: Vec<Vec<Ray>> = vec![Vec::new(); lights];
        // (light, index of its shadow ray in `per_light[light]` or `UNSHADOWED`, term).
        let mut terms: Vec<(usize, usize, Vec3)> = Vec::new();
        let mut starts = Vec::with_capacity(rays.len() + 1);
        let mut ambient = vec![Vec3::ZERO; rays.len()];
        for (i, (ray, hit)) in rays.iter().zip(&hits).enumerate() {
            starts.push(terms.len());
            if let Some(hit) = hit {
                ambient[i] = ambient_in(self.surfaces, hit);
                light_terms_in(self.surfaces, job.lighting, ray, hit, |t| {
                    let slot = match t.shadow_ray {
                        Some(r) => {
                            per_light[t.light].push(r);
                            per_light[t.light].len() - 1
                        }
                        None => UNSHADOWED,
                    };
                    terms.push((t.light, slot, t.colour));
                });
            }
        }
        starts.push(terms.len());
        let mut shadow = C::default();
        let occluded: Vec<Vec<bool>> = per_light
            .iter()
            .map(|r| {
                let mut out = vec![false; r.len()];
                self.queries
                    .any_hits(r, &mut out, &mut shadow, &mut totals.packets[1]);
                out
            })
            .collect();
        let shadow_rays: usize = per_light.iter().map(Vec::len).sum();
        let counts = primary.counts();
        let n = rays.len().max(1) as u64;
        for (i, hit) in hits.iter().enumerate() {
            let pixel = match hit {
                None => Pixel::miss(job.lighting.background),
                Some(hit) => {
                    let mut color = ambient[i];
                    for &(l, slot, term) in &terms[starts[i]..starts[i + 1]] {
                        if slot == UNSHADOWED || !occluded[l][slot] {
                            color += term;
                        }
                    }
                    Pixel {
                        color,
                        depth: hit.t,
                        prim: hit.prim,
                        normal: hit.normal,
                        bv_tests: 0,
                        prim_tests: 0,
                    }
                }
            };
            band[index[i]] = Pixel {
                bv_tests: saturate(counts.bv_tests / n),
                prim_tests: saturate(counts.prim_tests / n),
                ..pixel
            };
        }
        totals.primary_rays += rays.len() as u64;
        totals.shadow_rays += shadow_rays as u64;
        totals.counts.primary += counts;
        totals.counts.shadow += shadow.counts();
        for _ in 0..rows {
            job.progress.row_done();
        }
        totals
    }

    fn frame<C: RayCounter>(&self, job: &Job<'_>) -> Traced {
        let (width, height) = (job.camera.width(), job.camera.height());
        let background = Pixel::miss(job.lighting.background);
        let mut pixels = vec![background; width as usize * height as usize];
        job.progress.start(height);
        let start = Instant::now();
        let sum = |mut a: Totals, b: Totals| {
            a += b;
            a
        };
        let totals = if Q::BATCHED && job.packets {
            pixels
                .par_chunks_mut(width as usize * TILE)
                .enumerate()
                .map(|(i, band)| self.band::<C>(job, (i * TILE) as u32, band))
                .reduce(Totals::default, sum)
        } else {
            pixels
                .par_chunks_mut(width as usize)
                .zip(0..height)
                .map(|(row, y)| self.row::<C>(job, y, row))
                .reduce(Totals::default, sum)
        };
        Traced {
            pixels,
            totals,
            seconds: start.elapsed().as_secs_f64(),
            count_seconds: None,
        }
    }
}

fn saturate(n: u64) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

/// Traces `job` through `queries`. The image and its time always come from an uncounted
/// trace ([`NoCount`]: no counting code is compiled in), so measuring never changes the speed
/// measured; when the job asks for counters, a second pass over the same rays and the same
/// tree, counted, adds them (per pixel and in total) to that frame. Both passes compute
/// every pixel the same way, so the counted pass's hits are the frame's.
pub(crate) fn trace<Q: Queries>(job: &Job<'_>, queries: &Q) -> Traced {
    trace_shading(job, queries, job.scene)
}

/// [`trace`], shading with `surfaces` instead of the job's (flattened) scene: the instanced
/// path's hits name triangles the scene keeps per mesh.
pub(crate) fn trace_shading<Q: Queries, S: Surfaces + ?Sized>(
    job: &Job<'_>,
    queries: &Q,
    surfaces: &S,
) -> Traced {
    let tracer = Tracer { queries, surfaces };
    let mut traced = tracer.frame::<NoCount>(job);
    if job.count {
        let counted = tracer.frame::<Counts>(job);
        debug_assert!(traced
            .pixels
            .iter()
            .zip(&counted.pixels)
            .all(|(a, b)| a.prim == b.prim));
        for (pixel, c) in traced.pixels.iter_mut().zip(&counted.pixels) {
            pixel.bv_tests = c.bv_tests;
            pixel.prim_tests = c.prim_tests;
        }
        traced.totals.counts = counted.totals.counts;
        traced.totals.packets = counted.totals.packets;
        traced.count_seconds = Some(counted.seconds);
    }
    traced
}
