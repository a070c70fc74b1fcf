//! Closest-hit and any-hit traversal of the compiled layout: four child boxes per SIMD test,
//! children visited nearest entry first, four triangles per SIMD watertight test.

use std::mem::MaybeUninit;

use super::node::{leaf_blocks, Node4, TriBlock, LEAF_BIT};
use super::simd::F4;
use super::WideBvh;
use crate::geometry::float::gamma;
use crate::geometry::{closer, Hit, Ray};

/// The relative widening of both ends of a slab interval: `2γ(3)`, as in
/// [`crate::bvh::volume::Aabb::slab_interval`].
pub(crate) const SLACK: f32 = 2.0 * gamma(3);

/// Stack entries held in place; deeper trees use a heap stack (see [`WideBvh::closest_hit`]).
const INLINE_STACK: usize = 96;

/// What the box tests reuse of a ray.
pub(crate) struct RayData {
    origin: [F4; 3],
    inv_dir: [F4; 3],
    /// Per axis, 0 when the ray enters a slab through its min plane (`inv_dir ≥ +0`), else 1.
    near_plane: [usize; 3],
    t_min: f32,
}

impl RayData {
    #[inline(always)]
    pub(crate) fn new(ray: &Ray) -> Self {
        let inv = ray.inv_dir;
        // The sign bit, not `< 0`: a −0 direction gives −∞, whose near plane is the max one.
        let near = |x: f32| x.is_sign_negative() as usize;
        Self {
            origin: [
                F4::splat(ray.origin.x),
                F4::splat(ray.origin.y),
                F4::splat(ray.origin.z),
            ],
            inv_dir: [F4::splat(inv.x), F4::splat(inv.y), F4::splat(inv.z)],
            near_plane: [near(inv.x), near(inv.y), near(inv.z)],
            t_min: ray.t_min,
        }
    }
}

/// What the triangle tests reuse of a ray: the watertight test's axis permutation and shear
/// (Woop et al. 2013), made only when a ray first reaches a leaf — most rays of a frame miss
/// the scene's boxes altogether.
pub(crate) struct Shear {
    kx: usize,
    ky: usize,
    kz: usize,
    sx: F4,
    sy: F4,
    sz: F4,
}

impl Shear {
    #[inline(always)]
    pub(crate) fn new(ray: &Ray) -> Self {
        // Exactly `Triangle::intersect_watertight`'s frame, so the hits are bit-identical.
        let ([kx, ky, kz], [sx, sy, sz]) = crate::geometry::watertight_shear(ray.dir);
        Self {
            kx,
            ky,
            kz,
            sx: F4::splat(sx),
            sy: F4::splat(sy),
            sz: F4::splat(sz),
        }
    }
}

/// The slab test of four child boxes against `[t_min, t_max]`: the lanes hit and their
/// (widened) entry distances.
///
/// It accepts exactly the boxes [`crate::bvh::volume::Aabb::slab_interval`] accepts, with the
/// same entry distance, without its per-axis branch on a zero direction component: there
/// `inv_dir = ±∞`, so `(plane − o) · inv_dir` is `±∞` — the right answer for an origin
/// strictly inside or outside the slab — or `0 · ∞ = NaN` for an origin on the plane, which
/// the NaN-ignoring `max`/`min` below drop, leaving that slab unrestricting as `slab_interval`
/// does. The `2γ(3)` widening is applied once to the largest entry and smallest exit, which
/// equals widening each axis first because the widening is monotone. Empty slots (`[+∞, −∞]`)
/// give an entry of `+∞` and an exit of `−∞`: never hit.
#[inline(always)]
pub(crate) fn intersect_node(node: &Node4, r: &RayData, t_max: f32) -> (u32, [f32; 4]) {
    let mut near = F4::splat(f32::NEG_INFINITY);
    let mut far = F4::splat(f32::INFINITY);
    for axis in 0..3 {
        let n = r.near_plane[axis];
        let lo = F4::load(&node.bounds[2 * axis + n]);
        let hi = F4::load(&node.bounds[2 * axis + 1 - n]);
        let t0 = lo.sub(r.origin[axis]).mul(r.inv_dir[axis]);
        let t1 = hi.sub(r.origin[axis]).mul(r.inv_dir[axis]);
        // A NaN in the first operand yields the second: the running bound.
        near = t0.max(near);
        far = t1.min(far);
    }
    let slack = F4::splat(SLACK);
    // `x ∓ |x|·2γ(3)`; at ±∞ that is ∞ − ∞ = NaN, and the NaN-ignoring min/max keep `x`.
    let near = near.sub(near.abs().mul(slack)).min(near);
    let far = far.add(far.abs().mul(slack)).max(far);
    let near = near.max(F4::splat(r.t_min));
    let far = far.min(F4::splat(t_max));
    (near.le_mask(far), near.to_array())
}

/// The watertight test of a block's lanes, bit for bit the arithmetic of
/// `Triangle::intersect_watertight`: the lanes whose sign test passed with a finite,
/// non-zero determinant and `t` in `[t_min, t_max]` (with their `t, u, v`), and the lanes
/// that need the f64 fallback (an edge function of exactly zero, or an overflow), which the
/// caller runs through the scalar test.
#[inline(always)]
fn intersect_block(b: &TriBlock, r: &RayData, s: &Shear, t_max: f32) -> BlockHits {
    let (kx, ky, kz) = (s.kx, s.ky, s.kz);
    let vertex = |i: usize| {
        let a_x = F4::load(&b.v[i][kx]).sub(r.origin[kx]);
        let a_y = F4::load(&b.v[i][ky]).sub(r.origin[ky]);
        let a_z = F4::load(&b.v[i][kz]).sub(r.origin[kz]);
        (
            a_x.sub(s.sx.mul(a_z)),
            a_y.sub(s.sy.mul(a_z)),
            s.sz.mul(a_z),
        )
    };
    let (ax, ay, az) = vertex(0);
    let (bx, by, bz) = vertex(1);
    let (cx, cy, cz) = vertex(2);
    let u = cx.mul(by).sub(cy.mul(bx));
    let v = ax.mul(cy).sub(ay.mul(cx));
    let w = bx.mul(ay).sub(by.mul(ax));
    let det = u.add(v).add(w);
    let t_scaled = u.mul(az).add(v.mul(bz)).add(w.mul(cz));
    let zero = F4::splat(0.0);
    let exact_zero = u.eq_mask(zero) | v.eq_mask(zero) | w.eq_mask(zero);
    let fallback = (exact_zero | !(t_scaled.finite_mask() & det.finite_mask())) & 0xf;
    let negative = u.lt_mask(zero) | v.lt_mask(zero) | w.lt_mask(zero);
    let positive = u.gt_mask(zero) | v.gt_mask(zero) | w.gt_mask(zero);
    let inside = !(negative & positive) & !det.eq_mask(zero);
    let inv_det = F4::splat(1.0).div(det);
    let t = t_scaled.mul(inv_det);
    let in_range = F4::splat(r.t_min).le_mask(t) & t.le_mask(F4::splat(t_max)) & t.finite_mask();
    let mut hit = inside & in_range & !fallback;
    let t_arr = t.to_array();
    if hit != 0 {
        // The scalar test also rejects a `t` within its own rounding error bound (pbrt-v4's
        // δt); evaluated per candidate lane, in f64, by the same formula.
        let a = |x: F4| x.to_array();
        let (xs, ys, zs) = (
            [a(ax), a(bx), a(cx)],
            [a(ay), a(by), a(cy)],
            [a(az), a(bz), a(cz)],
        );
        let (es, dets) = ([a(u), a(v), a(w)], a(det));
        let mut m = hit;
        while m != 0 {
            let lane = m.trailing_zeros() as usize;
            m &= m - 1;
            let f = |v: [[f32; 4]; 3]| [0, 1, 2].map(|i| f64::from(v[i][lane]));
            let bound = t_error_bound(f(xs), f(ys), f(zs), f(es), f64::from(dets[lane]));
            if !(f64::from(t_arr[lane]) > bound) {
                hit &= !(1 << lane);
            }
        }
    }
    BlockHits {
        hit,
        fallback,
        t: t_arr,
        u: v.mul(inv_det),
        v: w.mul(inv_det),
    }
}

/// `Triangle::intersect_watertight`'s bound on the rounding error of `t` (pbrt-v4 §6.8.4),
/// the same formula on the same f64 inputs: a hit whose `t` does not exceed it is rejected
/// there, so it is here.
pub(crate) fn t_error_bound(x: [f64; 3], y: [f64; 3], z: [f64; 3], e: [f64; 3], det: f64) -> f64 {
    let g = |n: i32| f64::from(gamma(n));
    let max_abs = |v: [f64; 3]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let (max_x, max_y, max_z, max_e) = (max_abs(x), max_abs(y), max_abs(z), max_abs(e));
    let delta_z = g(3) * max_z;
    let delta_x = g(5) * (max_x + max_z);
    let delta_y = g(5) * (max_y + max_z);
    let delta_e = 2.0 * (g(2) * max_x * max_y + delta_y * max_x + delta_x * max_y);
    3.0 * (g(3) * max_e * max_z + delta_e * max_z + delta_z * max_e) / det.abs()
}

struct BlockHits {
    hit: u32,
    fallback: u32,
    t: [f32; 4],
    u: F4,
    v: F4,
}

/// The best hit so far, by `(t, primitive index)` as [`closer`] orders them.
struct Best {
    t: f32,
    prim: u32,
    u: f32,
    v: f32,
    /// Block and lane of the hit, for its normal.
    at: (u32, u32),
}

impl Best {
    #[inline(always)]
    fn offer(&mut self, t: f32, prim: u32, u: f32, v: f32, at: (u32, u32)) {
        if closer(t, prim, self.t, self.prim) {
            *self = Best { t, prim, u, v, at };
        }
    }
}

/// A traversal stack of `(child code, entry distance)`.
struct Stack<'a> {
    items: &'a mut [MaybeUninit<(u32, f32)>],
    len: usize,
}

impl Stack<'_> {
    #[inline(always)]
    fn push(&mut self, code: u32, near: f32) {
        // The capacity is 3·depth + 1 (see `with_stack`), which no path exceeds; the check
        // stays as a cheap, well-predicted guard against a broken invariant.
        assert!(self.len < self.items.len());
        // SAFETY: just checked.
        unsafe { self.items.get_unchecked_mut(self.len).write((code, near)) };
        self.len += 1;
    }

    #[inline(always)]
    fn pop(&mut self) -> Option<(u32, f32)> {
        if self.len == 0 {
            return None;
        }
        self.len -= 1;
        // SAFETY: entries below `len` were written by `push`.
        Some(unsafe { self.items.get_unchecked(self.len).assume_init() })
    }
}

impl WideBvh {
    /// Runs `f` with a stack deep enough for this tree: in place (uninitialised) for ordinary
    /// trees, on the heap for degenerate deep ones. A node pushes at most three siblings, so a
    /// path of `depth` nodes never holds more than `3·depth` entries.
    #[inline(always)]
    fn with_stack<R>(&self, f: impl FnOnce(Stack<'_>) -> R) -> R {
        let need = 3 * self.depth + 1;
        if need <= INLINE_STACK {
            let mut items = [MaybeUninit::<(u32, f32)>::uninit(); INLINE_STACK];
            f(Stack {
                items: &mut items,
                len: 0,
            })
        } else {
            let mut items = vec![MaybeUninit::<(u32, f32)>::uninit(); need];
            f(Stack {
                items: &mut items,
                len: 0,
            })
        }
    }

    /// The node a code names. Codes come from the compiler, which only writes valid ones.
    #[inline(always)]
    fn node(&self, code: u32) -> &Node4 {
        debug_assert!((code as usize) < self.nodes.len());
        // SAFETY: every inner-node code in the tree indexes `nodes` (see `build.rs`).
        unsafe { self.nodes.get_unchecked(code as usize) }
    }

    /// The block of a leaf code's range.
    #[inline(always)]
    fn block(&self, index: usize) -> &TriBlock {
        debug_assert!(index < self.blocks.len());
        // SAFETY: every leaf code's blocks lie in `blocks` (see `build.rs`).
        unsafe { self.blocks.get_unchecked(index) }
    }

    pub(crate) fn closest_hit_impl(&self, ray: &Ray) -> Option<Hit> {
        if self.nodes.is_empty() || !ray.is_valid() {
            return None;
        }
        let r = RayData::new(ray);
        let mut shear = None;
        let mut best = Best {
            t: ray.t_max,
            prim: u32::MAX,
            u: 0.0,
            v: 0.0,
            at: (0, 0),
        };
        self.with_stack(|mut stack| {
            let mut cur = 0u32;
            loop {
                if cur & LEAF_BIT == 0 {
                    let node = self.node(cur);
                    let (mask, near) = intersect_node(node, &r, best.t);
                    if mask != 0 {
                        cur = descend(node, mask, &near, &mut stack);
                        continue;
                    }
                } else {
                    let shear = shear.get_or_insert_with(|| Shear::new(ray));
                    for bi in leaf_blocks(cur) {
                        let block = self.block(bi);
                        let h = intersect_block(block, &r, shear, best.t);
                        let mut hits = h.hit | h.fallback;
                        if hits != 0 {
                            let (us, vs) = (h.u.to_array(), h.v.to_array());
                            while hits != 0 {
                                let lane = hits.trailing_zeros() as usize;
                                hits &= hits - 1;
                                let prim = block.prim[lane];
                                let at = (bi as u32, lane as u32);
                                if h.fallback & (1 << lane) != 0 {
                                    let clipped = Ray {
                                        t_max: best.t,
                                        ..*ray
                                    };
                                    if let Some(p) =
                                        block.triangle(lane).intersect_watertight(&clipped)
                                    {
                                        best.offer(p.t, prim, p.u, p.v, at);
                                    }
                                } else {
                                    best.offer(h.t[lane], prim, us[lane], vs[lane], at);
                                }
                            }
                        }
                    }
                }
                // Pop the nearest pending child that still starts before the best hit.
                loop {
                    let Some((code, near)) = stack.pop() else {
                        return;
                    };
                    if near <= best.t {
                        cur = code;
                        break;
                    }
                }
            }
        });
        if best.prim == u32::MAX {
            return None;
        }
        let tri = self.blocks[best.at.0 as usize].triangle(best.at.1 as usize);
        Some(Hit {
            t: best.t,
            prim: best.prim,
            u: best.u,
            v: best.v,
            normal: tri.scaled_normal().normalize_or_zero(),
        })
    }

    pub(crate) fn any_hit_impl(&self, ray: &Ray) -> bool {
        if self.nodes.is_empty() || !ray.is_valid() {
            return false;
        }
        let r = RayData::new(ray);
        let mut shear = None;
        self.with_stack(|mut stack| {
            let mut cur = 0u32;
            loop {
                if cur & LEAF_BIT == 0 {
                    let node = self.node(cur);
                    let (mask, _) = intersect_node(node, &r, ray.t_max);
                    if mask != 0 {
                        // Any hit will do: no sorting, children in slot order (the sort
                        // was a fifth of the shadow rays' time).
                        let mut m = mask & (mask - 1);
                        while m != 0 {
                            let k = m.trailing_zeros() as usize;
                            m &= m - 1;
                            stack.push(node.child[k], 0.0);
                        }
                        cur = node.child[mask.trailing_zeros() as usize];
                        continue;
                    }
                } else {
                    let shear = shear.get_or_insert_with(|| Shear::new(ray));
                    for bi in leaf_blocks(cur) {
                        let block = self.block(bi);
                        let h = intersect_block(block, &r, shear, ray.t_max);
                        if h.hit != 0 {
                            return true;
                        }
                        let mut fb = h.fallback;
                        while fb != 0 {
                            let lane = fb.trailing_zeros() as usize;
                            fb &= fb - 1;
                            if block.triangle(lane).intersect_watertight(ray).is_some() {
                                return true;
                            }
                        }
                    }
                }
                match stack.pop() {
                    Some((code, _)) => cur = code,
                    None => return false,
                }
            }
        })
    }
}

/// Picks the nearest hit child of `node` to visit next and pushes the others, farthest
/// first, so they pop in order of entry distance.
#[inline(always)]
fn descend(node: &Node4, mask: u32, near: &[f32; 4], stack: &mut Stack<'_>) -> u32 {
    let first = mask.trailing_zeros() as usize;
    let rest = mask & (mask - 1);
    if rest == 0 {
        return node.child[first];
    }
    // Two to four hits: insertion-sort them by entry distance, nearest first.
    let mut order = [(0.0f32, 0u32); 4];
    let mut n = 0;
    let mut m = mask;
    while m != 0 {
        let k = m.trailing_zeros() as usize;
        m &= m - 1;
        let item = (near[k], node.child[k]);
        let mut j = n;
        while j > 0 && order[j - 1].0 > item.0 {
            order[j] = order[j - 1];
            j -= 1;
        }
        order[j] = item;
        n += 1;
    }
    for &(d, code) in order[1..n].iter().rev() {
        stack.push(code, d);
    }
    order[0].1
}
