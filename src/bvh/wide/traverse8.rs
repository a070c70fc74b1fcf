//! Closest-hit and any-hit traversal of the 8-wide layout with AVX2: eight child boxes per
//! test, and a leaf's 4-triangle blocks tested two at a time (eight lanes). The arithmetic
//! is lane for lane that of `traverse.rs` (and so of `Triangle::intersect_watertight`), only
//! wider, so the hits are the same bit for bit.
//!
//! Every function here is compiled with AVX2 enabled and reached only through
//! [`WideBvh::closest_hit`]/[`WideBvh::any_hit`] on a tree laid out 8-wide, which is built
//! only after `is_x86_feature_detected!("avx2")` said yes.

use std::mem::MaybeUninit;

use super::node::{leaf_blocks, Node8, TriBlock, LEAF_BIT};
use super::simd::F8;
use super::traverse::{t_error_bound, SLACK};
use super::WideBvh;
use crate::geometry::float::gamma;
use crate::geometry::{closer, Hit, Ray};

/// Stack entries held in place; deeper trees use a heap stack.
const INLINE_STACK: usize = 128;

struct RayData8 {
    origin: [F8; 3],
    inv_dir: [F8; 3],
    near_plane: [usize; 3],
    t_min: F8,
}

impl RayData8 {
    #[inline]
    #[target_feature(enable = "avx2")]
    fn new(ray: &Ray) -> Self {
        let inv = ray.inv_dir;
        Self {
            origin: [
                F8::splat(ray.origin.x),
                F8::splat(ray.origin.y),
                F8::splat(ray.origin.z),
            ],
            inv_dir: [F8::splat(inv.x), F8::splat(inv.y), F8::splat(inv.z)],
            near_plane: [
                inv.x.is_sign_negative() as usize,
                inv.y.is_sign_negative() as usize,
                inv.z.is_sign_negative() as usize,
            ],
            t_min: F8::splat(ray.t_min),
        }
    }
}

/// The watertight frame (see `traverse::Shear`), made when a ray first reaches a leaf.
struct Shear8 {
    k: [usize; 3],
    s: [F8; 3],
}

impl Shear8 {
    #[inline]
    #[target_feature(enable = "avx2")]
    fn new(ray: &Ray) -> Self {
        let (k, [sx, sy, sz]) = crate::geometry::watertight_shear(ray.dir);
        Self {
            k,
            s: [F8::splat(sx), F8::splat(sy), F8::splat(sz)],
        }
    }
}

/// `traverse::intersect_node` over eight children, its `2γ(3)` widening done in fewer
/// operations where the ray starts at `t_min ≥ 0` (`NONNEG_T_MIN`).
///
/// Each slab distance `(plane − o)·(1/d)` has the exact sign of the true distance (a
/// difference of floats is zero or of the exact sign, and products keep signs), so with
/// `t_min ≥ 0` only positive entries and exits matter: a negative entry is replaced by
/// `t_min` anyway, and a negative exit is a miss whatever its rounding. Scaling the entry
/// by `1 − 2γ(3)` and the exit by `1 + 2γ(3)` then widens both as the general `x ∓ |x|·2γ(3)`
/// does, in two multiplications instead of eight operations (±∞ stay ±∞): about 4 % more
/// closest-hit and 6 % more shadow rays per second (interleaved A/B, bunny and armadillo).
#[inline]
#[target_feature(enable = "avx2")]
fn intersect_node8<const NONNEG_T_MIN: bool>(
    node: &Node8,
    r: &RayData8,
    t_max: F8,
) -> (u32, [f32; 8]) {
    let mut near = F8::splat(f32::NEG_INFINITY);
    let mut far = F8::splat(f32::INFINITY);
    for axis in 0..3 {
        let n = r.near_plane[axis];
        let lo = F8::load(&node.bounds[2 * axis + n]);
        let hi = F8::load(&node.bounds[2 * axis + 1 - n]);
        let t0 = lo.sub(r.origin[axis]).mul(r.inv_dir[axis]);
        let t1 = hi.sub(r.origin[axis]).mul(r.inv_dir[axis]);
        near = t0.max(near);
        far = t1.min(far);
    }
    let (near, far) = if NONNEG_T_MIN {
        (
            near.mul(F8::splat(1.0 - SLACK)),
            far.mul(F8::splat(1.0 + SLACK)),
        )
    } else {
        let slack = F8::splat(SLACK);
        (
            near.sub(near.abs().mul(slack)).min(near),
            far.add(far.abs().mul(slack)).max(far),
        )
    };
    let near = near.max(r.t_min);
    let far = far.min(t_max);
    (near.le_mask(far), near.to_array())
}

/// Eight lanes of `traverse::intersect_block`: lanes 0–3 from `b0`, 4–7 from `b1`.
struct Hits8 {
    hit: u32,
    fallback: u32,
    t: [f32; 8],
    u: [f32; 8],
    v: [f32; 8],
}

/// `traverse::intersect_block` on two blocks at once (the same operations in the same
/// order, lane for lane). `lanes` masks the lanes that count (0xf when `b1` is `b0`).
///
/// Not a `target_feature` function itself, so that it can be `inline(always)` (LLVM would
/// not inline it otherwise: a call per leaf, its 100-byte result through memory); it is
/// only ever inlined into the AVX2 traversal functions below.
///
/// # Safety
/// The CPU must support AVX2.
#[inline(always)]
unsafe fn intersect_blocks(
    b0: &TriBlock,
    b1: &TriBlock,
    lanes: u32,
    r: &RayData8,
    s: &Shear8,
    t_max: f32,
) -> Hits8 {
    // SAFETY: the caller guarantees AVX2, which every F8 method needs.
    unsafe {
        let [kx, ky, kz] = s.k;
        let [sx, sy, sz] = s.s;
        let mut p = [[F8::splat(0.0); 3]; 3];
        for (i, q) in p.iter_mut().enumerate() {
            let a_x = F8::load2(&b0.v[i][kx], &b1.v[i][kx]).sub(r.origin[kx]);
            let a_y = F8::load2(&b0.v[i][ky], &b1.v[i][ky]).sub(r.origin[ky]);
            let a_z = F8::load2(&b0.v[i][kz], &b1.v[i][kz]).sub(r.origin[kz]);
            *q = [a_x.sub(sx.mul(a_z)), a_y.sub(sy.mul(a_z)), sz.mul(a_z)];
        }
        let [[ax, ay, az], [bx, by, bz], [cx, cy, cz]] = p;
        let u = cx.mul(by).sub(cy.mul(bx));
        let v = ax.mul(cy).sub(ay.mul(cx));
        let w = bx.mul(ay).sub(by.mul(ax));
        let det = u.add(v).add(w);
        let t_scaled = u.mul(az).add(v.mul(bz)).add(w.mul(cz));
        let zero = F8::splat(0.0);
        let exact_zero = u.eq_mask(zero) | v.eq_mask(zero) | w.eq_mask(zero);
        let fallback = (exact_zero | !(t_scaled.finite_mask() & det.finite_mask())) & lanes;
        let negative = u.lt_mask(zero) | v.lt_mask(zero) | w.lt_mask(zero);
        let positive = u.gt_mask(zero) | v.gt_mask(zero) | w.gt_mask(zero);
        let inside = !(negative & positive) & !det.eq_mask(zero);
        let inv_det = F8::splat(1.0).div(det);
        let t = t_scaled.mul(inv_det);
        let in_range = r.t_min.le_mask(t) & t.le_mask(F8::splat(t_max)) & t.finite_mask();
        let mut hit = inside & in_range & !fallback & lanes;
        let t_arr = t.to_array();
        if hit != 0 {
            // The scalar test's δt rejection, in f64 (see traverse.rs), only for the lanes
            // whose t does not clear a cheap upper bound on it (`sure_of_t`): nearly none.
            let sure = sure_of_t(t, [ax, ay, az, bx, by, bz, cx, cy, cz], [u, v, w], inv_det);
            let (xs, ys, zs) = (
                [ax.to_array(), bx.to_array(), cx.to_array()],
                [ay.to_array(), by.to_array(), cy.to_array()],
                [az.to_array(), bz.to_array(), cz.to_array()],
            );
            let (es, dets) = ([u.to_array(), v.to_array(), w.to_array()], det.to_array());
            let mut m = hit & !sure;
            while m != 0 {
                let lane = m.trailing_zeros() as usize;
                m &= m - 1;
                let f = |v: &[[f32; 8]; 3]| [0, 1, 2].map(|i| f64::from(v[i][lane]));
                let bound = t_error_bound(f(&xs), f(&ys), f(&zs), f(&es), f64::from(dets[lane]));
                if !(f64::from(t_arr[lane]) > bound) {
                    hit &= !(1 << lane);
                }
            }
        }
        Hits8 {
            hit,
            fallback,
            t: t_arr,
            u: v.mul(inv_det).to_array(),
            v: w.mul(inv_det).to_array(),
        }
    }
}

/// The lanes whose `t` surely exceeds the f64 error bound of `traverse::t_error_bound`.
///
/// With `M` the largest magnitude of the nine sheared vertex coordinates and `E` of the
/// three edge functions, that bound is at most `(6γ(3)·E·M + 3(2γ(2) + 8γ(5))·M³) / |det|`
/// (each of its max-terms is at most `M`). Computed here in f32 for all eight lanes, widened
/// by 0.1 % for its own few roundings; `M` and `E` are kept above 1e-9 so that no product
/// underflows (smaller ones, and any overflow to ∞, leave the lane to the f64 test). The f64
/// checks this saves were about 6 % of the closest-hit traversal.
///
/// # Safety
/// The CPU must support AVX2.
#[inline(always)]
unsafe fn sure_of_t(t: F8, coords: [F8; 9], edges: [F8; 3], inv_det: F8) -> u32 {
    const C_EM: f32 = 6.0 * gamma(3) * 1.001;
    const C_M3: f32 = 3.0 * (2.0 * gamma(2) + 8.0 * gamma(5)) * 1.001;
    const SMALLEST: f32 = 1e-9;
    // SAFETY: the caller guarantees AVX2.
    unsafe {
        let m = coords.iter().fold(F8::splat(0.0), |m, c| m.max(c.abs()));
        let e = edges.iter().fold(F8::splat(0.0), |m, c| m.max(c.abs()));
        let bound = F8::splat(C_EM)
            .mul(e)
            .mul(m)
            .add(F8::splat(C_M3).mul(m).mul(m).mul(m))
            .mul(inv_det.abs());
        let normal = F8::splat(SMALLEST);
        bound.lt_mask(t) & normal.lt_mask(m) & normal.lt_mask(e)
    }
}

/// The best hit so far (see `traverse::Best`).
struct Best {
    t: f32,
    prim: u32,
    u: f32,
    v: f32,
    at: (u32, u32),
}

/// A traversal stack of `(child code, entry distance)`.
struct Stack<'a> {
    items: &'a mut [MaybeUninit<(u32, f32)>],
    len: usize,
}

impl Stack<'_> {
    #[inline(always)]
    fn push(&mut self, code: u32, near: f32) {
        // The capacity is 7·depth + 1, which no path exceeds (see `WideBvh::stack8`).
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

/// Picks the nearest hit child to visit next and pushes the others, farthest first.
#[inline]
#[target_feature(enable = "avx2")]
fn descend8(node: &Node8, mask: u32, near: &[f32; 8], stack: &mut Stack<'_>) -> u32 {
    let first = mask.trailing_zeros() as usize;
    let rest = mask & (mask - 1);
    if rest == 0 {
        return node.child[first];
    }
    let mut order = [(0.0f32, 0u32); 8];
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

impl WideBvh {
    /// A stack deep enough for this tree: `inline` for ordinary trees, `heap` (grown here)
    /// for degenerate deep ones. A node pushes at most seven siblings, so a path of `depth`
    /// nodes never holds more than `7·depth` entries.
    #[inline(always)]
    fn stack8<'a>(
        &self,
        inline: &'a mut [MaybeUninit<(u32, f32)>; INLINE_STACK],
        heap: &'a mut Vec<MaybeUninit<(u32, f32)>>,
    ) -> Stack<'a> {
        let need = 7 * self.depth + 1;
        let items: &mut [MaybeUninit<(u32, f32)>] = if need <= INLINE_STACK {
            inline
        } else {
            heap.resize(need, MaybeUninit::uninit());
            heap
        };
        Stack { items, len: 0 }
    }

    #[inline(always)]
    fn node8(&self, code: u32) -> &Node8 {
        debug_assert!((code as usize) < self.nodes8.len());
        // SAFETY: every inner-node code of an 8-wide tree indexes `nodes8` (see `build.rs`).
        unsafe { self.nodes8.get_unchecked(code as usize) }
    }

    #[inline(always)]
    fn block8(&self, index: usize) -> &TriBlock {
        debug_assert!(index < self.blocks.len());
        // SAFETY: every leaf code's blocks lie in `blocks` (see `build.rs`).
        unsafe { self.blocks.get_unchecked(index) }
    }

    /// The closest hit on the 8-wide layout.
    ///
    /// # Safety
    /// The CPU must support AVX2 (the tree is laid out 8-wide only if it does).
    #[target_feature(enable = "avx2")]
    pub(crate) unsafe fn closest_hit8(&self, ray: &Ray) -> Option<Hit> {
        if self.nodes8.is_empty() || !ray.is_valid() {
            return None;
        }
        if ray.t_min >= 0.0 {
            self.closest_hit8_with::<true>(ray)
        } else {
            self.closest_hit8_with::<false>(ray)
        }
    }

    /// [`WideBvh::closest_hit8`] for a valid ray, `NONNEG_T_MIN` telling whether its
    /// `t_min ≥ 0` (see [`intersect_node8`]).
    #[target_feature(enable = "avx2")]
    fn closest_hit8_with<const NONNEG_T_MIN: bool>(&self, ray: &Ray) -> Option<Hit> {
        let mut inline = [MaybeUninit::<(u32, f32)>::uninit(); INLINE_STACK];
        let mut heap = Vec::new();
        let mut stack = self.stack8(&mut inline, &mut heap);
        let r = RayData8::new(ray);
        let mut shear: Option<Shear8> = None;
        let mut best = Best {
            t: ray.t_max,
            prim: u32::MAX,
            u: 0.0,
            v: 0.0,
            at: (0, 0),
        };
        let mut cur = 0u32;
        'outer: loop {
            if cur & LEAF_BIT == 0 {
                let node = self.node8(cur);
                let (mask, near) = intersect_node8::<NONNEG_T_MIN>(node, &r, F8::splat(best.t));
                if mask != 0 {
                    cur = descend8(node, mask, &near, &mut stack);
                    continue;
                }
            } else {
                if shear.is_none() {
                    shear = Some(Shear8::new(ray));
                }
                let s = shear.as_ref().unwrap();
                let range = leaf_blocks(cur);
                let mut bi = range.start;
                while bi < range.end {
                    let pair = bi + 1 < range.end;
                    let (b0, b1) = (self.block8(bi), self.block8(bi + pair as usize));
                    let lanes = if pair { 0xff } else { 0x0f };
                    // SAFETY: this function runs only with AVX2.
                    let h = unsafe { intersect_blocks(b0, b1, lanes, &r, s, best.t) };
                    let mut hits = h.hit | h.fallback;
                    while hits != 0 {
                        let lane = hits.trailing_zeros() as usize;
                        hits &= hits - 1;
                        let (block, l) = if lane < 4 { (b0, lane) } else { (b1, lane - 4) };
                        let at = ((bi + lane / 4) as u32, l as u32);
                        let prim = block.prim[l];
                        let (t, u, v) = if h.fallback & (1 << lane) != 0 {
                            let clipped = Ray {
                                t_max: best.t,
                                ..*ray
                            };
                            match block.triangle(l).intersect_watertight(&clipped) {
                                Some(p) => (p.t, p.u, p.v),
                                None => continue,
                            }
                        } else {
                            (h.t[lane], h.u[lane], h.v[lane])
                        };
                        if closer(t, prim, best.t, best.prim) {
                            best = Best { t, prim, u, v, at };
                        }
                    }
                    bi += 2;
                }
            }
            loop {
                let Some((code, near)) = stack.pop() else {
                    break 'outer;
                };
                if near <= best.t {
                    cur = code;
                    break;
                }
            }
        }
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

    /// Any hit on the 8-wide layout.
    ///
    /// # Safety
    /// The CPU must support AVX2 (the tree is laid out 8-wide only if it does).
    #[target_feature(enable = "avx2")]
    pub(crate) unsafe fn any_hit8(&self, ray: &Ray) -> bool {
        if self.nodes8.is_empty() || !ray.is_valid() {
            return false;
        }
        if ray.t_min >= 0.0 {
            self.any_hit8_with::<true>(ray)
        } else {
            self.any_hit8_with::<false>(ray)
        }
    }

    /// [`WideBvh::any_hit8`] for a valid ray (see [`WideBvh::closest_hit8_with`]).
    #[target_feature(enable = "avx2")]
    fn any_hit8_with<const NONNEG_T_MIN: bool>(&self, ray: &Ray) -> bool {
        let mut inline = [MaybeUninit::<(u32, f32)>::uninit(); INLINE_STACK];
        let mut heap = Vec::new();
        let mut stack = self.stack8(&mut inline, &mut heap);
        let r = RayData8::new(ray);
        let t_max = F8::splat(ray.t_max);
        let mut shear: Option<Shear8> = None;
        let mut cur = 0u32;
        loop {
            if cur & LEAF_BIT == 0 {
                let node = self.node8(cur);
                let (mask, _) = intersect_node8::<NONNEG_T_MIN>(node, &r, t_max);
                if mask != 0 {
                    // Any hit will do: no sorting, children in slot order.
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
                if shear.is_none() {
                    shear = Some(Shear8::new(ray));
                }
                let s = shear.as_ref().unwrap();
                let range = leaf_blocks(cur);
                let mut bi = range.start;
                while bi < range.end {
                    let pair = bi + 1 < range.end;
                    let (b0, b1) = (self.block8(bi), self.block8(bi + pair as usize));
                    let lanes = if pair { 0xff } else { 0x0f };
                    // SAFETY: this function runs only with AVX2.
                    let h = unsafe { intersect_blocks(b0, b1, lanes, &r, s, ray.t_max) };
                    if h.hit != 0 {
                        return true;
                    }
                    let mut fb = h.fallback;
                    while fb != 0 {
                        let lane = fb.trailing_zeros() as usize;
                        fb &= fb - 1;
                        let (block, l) = if lane < 4 { (b0, lane) } else { (b1, lane - 4) };
                        if block.triangle(l).intersect_watertight(ray).is_some() {
                            return true;
                        }
                    }
                    bi += 2;
                }
            }
            match stack.pop() {
                Some((code, _)) => cur = code,
                None => return false,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `sure_of_t` never vouches for a `t` the f64 bound would reject: random coordinates
    /// and edge functions over 60 orders of magnitude, `t` scattered around the bound.
    #[test]
    fn the_cheap_bound_is_above_the_f64_bound() {
        if !super::super::Layout::eight_available() {
            return;
        }
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut unit = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 40) as f32 / (1u64 << 24) as f32
        };
        let mut vouched = 0;
        for _ in 0..200_000 {
            let (ce, ee) = (unit() * 30.0 - 15.0, unit() * 30.0 - 15.0);
            let coords: [f32; 9] = std::array::from_fn(|_| (unit() * 2.0 - 1.0) * 10f32.powf(ce));
            let edges: [f32; 3] = std::array::from_fn(|_| unit() * 10f32.powf(ee));
            let det = edges[0] + edges[1] + edges[2];
            let f = |k: usize| [0, 1, 2].map(|i| f64::from(coords[3 * i + k]));
            let bound = t_error_bound(f(0), f(1), f(2), edges.map(f64::from), f64::from(det));
            let t = (bound as f32) * (0.5 + unit());
            // SAFETY: AVX2 was detected above.
            let sure = unsafe {
                sure_of_t(
                    F8::splat(t),
                    coords.map(|c| F8::splat(c)),
                    edges.map(|e| F8::splat(e)),
                    F8::splat(1.0).div(F8::splat(det)),
                )
            };
            if sure & 1 != 0 {
                vouched += 1;
                assert!(f64::from(t) > bound, "t {t} vouched for, bound {bound}");
            }
        }
        assert!(
            vouched > 1000,
            "the test should reach the vouching side ({vouched})"
        );
    }
}
