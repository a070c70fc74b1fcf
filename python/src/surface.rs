//! The point and all-hits queries of a mesh (issue #26): closest points, the inside test and
//! signed distance, every surface crossing along a ray. They run on one binary box tree over
//! the mesh (`Bvh<Aabb>`, binned SAH, leaves of 4), built on the first such call whatever
//! tree `intersect` traces, because the crate's fast closest-point query and its all-hits
//! visitor are on that tree.

use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::query::{fold_crossings, same_contact, sort_hits, QueryTree};
use bvhrender::bvh::volume::Aabb;
use bvhrender::bvh::Bvh;
use bvhrender::geometry::{Hit, Ray, Triangle};

use crate::batch::{for_chunks, Chunked, Rays, Slices5, View};

/// The three ray directions of the inside test (up to signs, see `inside`): unit vectors far
/// from the axes and from each other (an axis-aligned mesh's edges and faces are never
/// parallel to them).
const VOTE_DIRS: [[f32; 3]; 3] = [
    [0.577_350_3, 0.574_299_4, 0.580_378_4],
    [0.715_113_6, 0.143_618_2, 0.684_094_1],
    [0.246_153_1, 0.892_057_3, 0.378_999_5],
];

/// The tree of the point and all-hits queries: binned SAH collapsed to four children per
/// node, at most four triangles per leaf, laid out as lanes.
pub fn build_query_tree(tris: &[Triangle]) -> Result<QueryTree, String> {
    let env = |k: &str, d: usize| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let params = BuildParams::new()
        .with_max_leaf_size(env("BVHR_QLEAF", 4))
        .with_arity(4);
    let bvh =
        Bvh::<Aabb>::build(tris, BuilderKind::BinnedSah, &params).map_err(|e| e.to_string())?;
    QueryTree::new(&bvh, tris)
        .ok_or_else(|| "the query tree has a node of more than 4 children".into())
}

/// Fails naming the first point with a NaN or infinite coordinate.
pub fn check_points(points: &[f64], name: &str) -> Result<(), String> {
    match points
        .chunks_exact(3)
        .position(|c| !c.iter().all(|x| x.is_finite()))
    {
        Some(i) => Err(format!(
            "{name}[{i}] = {:?} is not finite (NaN or infinite)",
            &points[3 * i..3 * i + 3]
        )),
        None => Ok(()),
    }
}

/// The closest-point outputs.
pub struct ClosestOut<'a> {
    /// `(N, 3)` points.
    pub point: &'a mut [f64],
    /// Distances.
    pub distance: &'a mut [f64],
    /// Triangles (`u32::MAX` for an empty mesh).
    pub prim: &'a mut [u32],
    /// Barycentric weight of the second vertex.
    pub u: &'a mut [f64],
    /// Barycentric weight of the third vertex.
    pub v: &'a mut [f64],
}

impl<'a> ClosestOut<'a> {
    /// The arrays, as the Python layer passes them: (name, columns per point).
    pub const ARRAYS: &'static [(&'static str, usize)] = &[
        ("point", 3),
        ("distance", 1),
        ("prim", 1),
        ("u", 1),
        ("v", 1),
    ];
}

/// The views of [`ClosestOut`]'s arrays.
pub type ClosestViews = (View<f64>, View<f64>, View<u32>, View<f64>, View<f64>);

impl<'a> From<Slices5<'a, f64, f64, u32, f64, f64>> for ClosestOut<'a> {
    fn from((point, distance, prim, u, v): Slices5<'a, f64, f64, u32, f64, f64>) -> Self {
        Self {
            point,
            distance,
            prim,
            u,
            v,
        }
    }
}

impl Chunked for ClosestOut<'_> {
    fn len(&self) -> usize {
        self.distance.len()
    }
    fn chunks(self, n: usize) -> Vec<Self> {
        let mut p = self.point.chunks_mut(3 * n);
        let mut d = self.distance.chunks_mut(n);
        let mut t = self.prim.chunks_mut(n);
        let mut u = self.u.chunks_mut(n);
        let mut v = self.v.chunks_mut(n);
        let mut out = Vec::new();
        while let (Some(point), Some(distance), Some(prim), Some(u), Some(v)) =
            (p.next(), d.next(), t.next(), u.next(), v.next())
        {
            out.push(ClosestOut {
                point,
                distance,
                prim,
                u,
                v,
            });
        }
        out
    }
}

/// The hits of `ray`, sorted by `t` then index, folded into surface crossings (one per
/// distinct `t`) in `buf`; returns the ray's signed winding ([`fold_crossings`]).
fn crossings(tree: &QueryTree, ray: &Ray, buf: &mut Vec<Hit>) -> i32 {
    buf.clear();
    let _ = tree.for_each_hit(ray, |h| {
        buf.push(h);
        ControlFlow::<()>::Continue(())
    });
    sort_hits(buf);
    fold_crossings(buf, ray.dir, |a, b| {
        match (tree.triangle(a.prim), tree.triangle(b.prim)) {
            (Some(ta), Some(tb)) => same_contact(ray, a, ta, b, tb),
            _ => a.t == b.t,
        }
    })
}

/// Whether `p` is inside: the majority of three rays from it whose winding number (signed
/// crossings, [`fold_crossings`]) is not zero. The third ray is cast only when the first two
/// disagree. Each ray's direction is one of [`VOTE_DIRS`] with its signs turned away from the
/// centre of the mesh's box, so it leaves the box soonest (and a point outside the box, whose
/// rays then all miss the box, costs three box tests).
fn inside(tree: &QueryTree, p: DVec3, buf: &mut Vec<Hit>) -> bool {
    let origin = p.as_vec3();
    let b = tree.bounds();
    let away = (origin - (b.min + b.max) * 0.5).cmpge(Vec3::ZERO);
    let mut votes = 0;
    for (k, d) in VOTE_DIRS.iter().enumerate() {
        let d = Vec3::from_array(*d);
        let dir = Vec3::select(away, d, -d);
        let ray = Ray::new(origin, dir);
        votes += (crossings(tree, &ray, buf) != 0) as u32;
        if k == 1 && votes != 1 {
            break;
        }
    }
    votes >= 2
}

/// Point `i` of the flat `3N` coordinates.
#[inline]
fn point(points: &[f64], i: usize) -> DVec3 {
    DVec3::from_slice(&points[3 * i..3 * i + 3])
}

/// The indices of `points` along a Morton curve over their box: neighbours in this order are
/// near in space, so each query can start from its predecessor's answer and the tree's nodes
/// stay in cache.
fn morton_order(points: &[f64]) -> Vec<u32> {
    let n = points.len() / 3;
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for i in 0..n {
        lo = lo.min(point(points, i));
        hi = hi.max(point(points, i));
    }
    let scale = DVec3::splat(1023.0) / (hi - lo).max(DVec3::splat(f64::MIN_POSITIVE));
    let spread = |x: u32| {
        let mut x = x & 0x3ff;
        x = (x | (x << 16)) & 0x0300_00ff;
        x = (x | (x << 8)) & 0x0300_f00f;
        x = (x | (x << 4)) & 0x030c_30c3;
        (x | (x << 2)) & 0x0924_9249
    };
    let mut keyed: Vec<(u32, u32)> = (0..n)
        .map(|i| {
            let q = ((point(points, i) - lo) * scale).as_uvec3();
            (spread(q.x) | spread(q.y) << 1 | spread(q.z) << 2, i as u32)
        })
        .collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|(_, i)| i).collect()
}

/// `f(point index, previous answer's triangle)` for every point, visited in Morton order in
/// chunks (in parallel when `parallel`); the answers come back in the points' own order.
fn in_space_order<T: Send + Copy + Default>(
    parallel: bool,
    points: &[f64],
    f: impl Fn(usize, Option<u32>, &mut Vec<Hit>) -> (T, Option<u32>) + Sync,
) -> Vec<T> {
    let order = morton_order(points);
    let run = |idx: &[u32]| {
        let mut hint = None;
        let mut buf = Vec::new();
        idx.iter()
            .map(|&i| {
                let (r, h) = f(i as usize, hint, &mut buf);
                hint = h.or(hint);
                r
            })
            .collect::<Vec<T>>()
    };
    let parts: Vec<Vec<T>> = if parallel {
        order.par_chunks(crate::batch::CHUNK).map(run).collect()
    } else {
        order.chunks(crate::batch::CHUNK).map(run).collect()
    };
    let mut out = vec![T::default(); order.len()];
    for (&i, r) in order.iter().zip(parts.into_iter().flatten()) {
        out[i as usize] = r;
    }
    out
}

/// Closest points of `points` (flat `3N` f64) into `out`.
pub fn closest_points(tree: &QueryTree, parallel: bool, points: &[f64], o: ClosestOut<'_>) {
    let found = in_space_order(parallel, points, |i, hint, _| {
        let c = tree.closest_point_near(point(points, i), hint);
        (c, c.map(|c| c.prim))
    });
    for (k, c) in found.into_iter().enumerate() {
        match c {
            Some(c) => {
                o.point[3 * k..3 * k + 3].copy_from_slice(&c.point.to_array());
                o.distance[k] = c.distance;
                o.prim[k] = c.prim;
                o.u[k] = c.u;
                o.v[k] = c.v;
            }
            None => {
                o.point[3 * k..3 * k + 3].fill(f64::NAN);
                o.distance[k] = f64::INFINITY;
                o.prim[k] = u32::MAX;
                o.u[k] = 0.0;
                o.v[k] = 0.0;
            }
        }
    }
}

/// The inside test of every point, into `out` (0/1).
pub fn contains(tree: &QueryTree, parallel: bool, points: &[f64], out: &mut [u8]) {
    let found = in_space_order(parallel, points, |i, _, buf| {
        (inside(tree, point(points, i), buf) as u8, None)
    });
    out.copy_from_slice(&found);
}

/// Signed distances: the closest point's distance, negative inside.
pub fn signed_distance(tree: &QueryTree, parallel: bool, points: &[f64], out: &mut [f64]) {
    let found = in_space_order(parallel, points, |i, hint, buf| {
        let p = point(points, i);
        let c = tree.closest_point_near(p, hint);
        let d = c.map_or(f64::INFINITY, |c| c.distance);
        let signed = if d > 0.0 && inside(tree, p, buf) {
            -d
        } else {
            d
        };
        (signed, c.map(|c| c.prim))
    });
    out.copy_from_slice(&found);
}

/// Every crossing of every ray: flat `(ray, t, prim)` sorted by ray then `t`, and whether all
/// rays were finite. One traversal per ray.
pub fn all_hits(
    tree: &QueryTree,
    parallel: bool,
    rays: &Rays<'_>,
    n: usize,
) -> (Vec<i64>, Vec<f32>, Vec<u32>, bool) {
    let finite = AtomicBool::new(true);
    let chunk = |c: usize| {
        let first = c * crate::batch::CHUNK;
        let len = crate::batch::CHUNK.min(n - first);
        let mut out = (Vec::new(), Vec::new(), Vec::new());
        let mut buf = Vec::new();
        let ok = rays.each(first, len, |k, ray| {
            crossings(tree, ray, &mut buf);
            for h in &buf {
                out.0.push((first + k) as i64);
                out.1.push(h.t);
                out.2.push(h.prim);
            }
        });
        if !ok {
            finite.store(false, Ordering::Relaxed);
        }
        out
    };
    let chunks = n.div_ceil(crate::batch::CHUNK);
    let parts: Vec<_> = if parallel {
        (0..chunks).into_par_iter().map(chunk).collect()
    } else {
        (0..chunks).map(chunk).collect()
    };
    let total = parts.iter().map(|p| p.0.len()).sum();
    let (mut ray, mut t, mut prim) = (
        Vec::with_capacity(total),
        Vec::with_capacity(total),
        Vec::with_capacity(total),
    );
    for p in parts {
        ray.extend(p.0);
        t.extend(p.1);
        prim.extend(p.2);
    }
    (ray, t, prim, finite.into_inner())
}

/// The number of crossings of each ray into `out`; false if a ray was not finite.
pub fn count_crossings(tree: &QueryTree, parallel: bool, rays: &Rays<'_>, out: &mut [u32]) -> bool {
    let finite = AtomicBool::new(true);
    for_chunks(parallel, out, |first, o: &mut [u32]| {
        let mut buf = Vec::new();
        let ok = rays.each(first, o.len(), |k, ray| {
            crossings(tree, ray, &mut buf);
            o[k] = buf.len() as u32;
        });
        if !ok {
            finite.store(false, Ordering::Relaxed);
        }
    });
    finite.into_inner()
}
