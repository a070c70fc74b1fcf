//! The one traversal of the compiled layout, written once for both node widths: `W` child
//! boxes per SIMD slab test, children visited nearest entry first, a leaf's 4-triangle blocks
//! tested `W / 4` at a time with the watertight test's own arithmetic, and a [`Counter`]
//! as a compile-time parameter ([`NoCount`](crate::bvh::traverse::NoCount) compiles it away).
//!
//! No closure touches a lane value here: a closure is a function of its own, without the
//! AVX2 feature, so the `target_feature` lane methods it calls stay out-of-line calls (a
//! profile of a closure-based version showed `F8::sub` and `F8::mul` as functions and ran
//! at a third of Embree's speed). Everything on lanes is an `inline(always)` function.
//!
//! The loops are `inline(always)` functions generic over the lanes ([`Lanes`]): the 4-wide
//! entry points instantiate them with SSE2 ([`F4`], the x86_64 baseline), the 8-wide ones
//! inside a function compiled with AVX2 enabled, with [`F8`] — reached only on a tree laid
//! out 8 wide, which is built only after `is_x86_feature_detected!("avx2")` said yes.
//!
//! # What the counters count
//!
//! The lecture's quantities, for nodes of `W` children: `bv_tests` (`n`) is the child boxes
//! tested — the occupied slots of every node whose slab test runs —, `bv_hits` (`m`) the
//! child boxes hit, `prim_tests` the triangle lanes tested (a leaf's distinct triangles, not
//! its padding lanes), `nodes_visited` the inner nodes tested plus the leaves reached.

use super::node::{leaf_blocks, TriBlock, WideNode, LEAF_BIT, MIXED_BIT};
use super::order::{Order, StackSpace};
use super::shapes::{self, At, Best, Shapes};
#[cfg(target_arch = "x86_64")]
use super::simd::F8;
use super::simd::{Lanes, F4};
use crate::bvh::traverse::Counter;
use crate::geometry::float::gamma;
use crate::geometry::{closer, Hit, Ray};

/// The relative widening of both ends of a slab interval: `2γ(3)`, as in
/// [`crate::bvh::volume::Aabb::slab_interval`].
pub(crate) const SLACK: f32 = 2.0 * gamma(3);

/// The tree as the traversal reads it: `W`-wide nodes (node 0 the root) and the leaf blocks
/// their leaf codes name. Every code in `nodes` is valid for these arrays: the compiler
/// (`build.rs`) writes only valid ones, and nothing else makes a `Tree`.
#[derive(Clone, Copy)]
pub(crate) struct Tree<'a, const W: usize> {
    pub nodes: &'a [WideNode<W>],
    pub blocks: &'a [TriBlock],
    /// Sphere and cone blocks and the mixed leaves naming them (empty over triangles).
    pub shapes: &'a Shapes,
    /// Deepest node level (root = 1), for sizing the stack.
    pub depth: usize,
}

impl<const W: usize> Tree<'_, W> {
    /// The node a code names.
    #[inline(always)]
    pub(crate) fn node(&self, code: u32) -> &WideNode<W> {
        debug_assert!((code as usize) < self.nodes.len());
        // SAFETY: every inner-node code in the tree indexes `nodes` (see `Tree`).
        unsafe { self.nodes.get_unchecked(code as usize) }
    }

    /// The block at `index` of a leaf code's range.
    #[inline(always)]
    pub(crate) fn block(&self, index: usize) -> &TriBlock {
        debug_assert!(index < self.blocks.len());
        // SAFETY: every leaf code's blocks lie in `blocks` (see `Tree`).
        unsafe { self.blocks.get_unchecked(index) }
    }
}

/// What the box tests reuse of a ray.
struct RayData<L> {
    origin: [L; 3],
    /// `1/d` per axis for the entry planes, and for the exit planes. For a ray with
    /// `t_min ≥ 0` the two are prescaled by `1 ∓ 2γ(3)` (see [`intersect_node`]); otherwise
    /// both are `1/d`.
    inv_near: [L; 3],
    inv_far: [L; 3],
    /// Per axis, 0 when the ray enters a slab through its min plane (`inv_dir ≥ +0`), else 1.
    near_plane: [usize; 3],
    t_min: L,
    /// Where the ray's octant's bits start in [`WideNode::order`].
    order_shift: u32,
}

impl<L> RayData<L> {
    /// # Safety
    /// The CPU must run `L` (see [`Lanes`]).
    #[inline(always)]
    unsafe fn new<const W: usize, const NONNEG_T_MIN: bool>(ray: &Ray) -> Self
    where
        L: Lanes<W>,
    {
        let inv = ray.inv_dir;
        let (scale_near, scale_far) = if NONNEG_T_MIN {
            (1.0 - SLACK, 1.0 + SLACK)
        } else {
            (1.0, 1.0)
        };
        // The sign bit, not `< 0`: a −0 direction gives −∞, whose near plane is the max one.
        let near_plane = [
            inv.x.is_sign_negative() as usize,
            inv.y.is_sign_negative() as usize,
            inv.z.is_sign_negative() as usize,
        ];
        let octant = near_plane[0] | near_plane[1] << 1 | near_plane[2] << 2;
        // SAFETY: forwarded from the caller.
        unsafe {
            Self {
                origin: [
                    L::splat(ray.origin.x),
                    L::splat(ray.origin.y),
                    L::splat(ray.origin.z),
                ],
                inv_near: [
                    L::splat(inv.x * scale_near),
                    L::splat(inv.y * scale_near),
                    L::splat(inv.z * scale_near),
                ],
                inv_far: [
                    L::splat(inv.x * scale_far),
                    L::splat(inv.y * scale_far),
                    L::splat(inv.z * scale_far),
                ],
                near_plane,
                t_min: L::splat(ray.t_min),
                order_shift: octant as u32 * WideNode::<W>::ORDER_BITS,
            }
        }
    }
}

/// What the triangle tests reuse of a ray: the watertight test's axis permutation and shear
/// (Woop et al. 2013), made only when a ray first reaches a leaf — most rays of a framed
/// view miss the scene's boxes altogether.
struct Shear<L> {
    k: [usize; 3],
    s: [L; 3],
}

impl<L> Shear<L> {
    /// # Safety
    /// The CPU must run `L`.
    #[inline(always)]
    unsafe fn new<const W: usize>(ray: &Ray) -> Self
    where
        L: Lanes<W>,
    {
        // Exactly `Triangle::intersect_watertight`'s frame, so the hits are bit-identical.
        let (k, [sx, sy, sz]) = crate::geometry::watertight_shear(ray.dir);
        // SAFETY: forwarded from the caller.
        unsafe {
            Self {
                k,
                s: [L::splat(sx), L::splat(sy), L::splat(sz)],
            }
        }
    }
}

/// The slab test of a node's `W` child boxes against `[t_min, t_max]`: the lanes hit and
/// their (widened) entry distances.
///
/// It accepts every box [`crate::bvh::volume::Aabb::slab_interval`] accepts, without its
/// per-axis branch on a zero direction component: there `inv_dir = ±∞`, so
/// `(plane − o) · inv_dir` is `±∞` — the right answer for an origin strictly inside or
/// outside the slab — or `0 · ∞ = NaN` for an origin on the plane, which the NaN-ignoring
/// `max`/`min` drop, leaving that slab unrestricting as `slab_interval` does. Empty slots
/// (`[+∞, −∞]`) give an entry of `+∞` and an exit of `−∞`: never hit.
///
/// In general the `2γ(3)` widening is applied once to the largest entry and smallest exit,
/// which equals widening each axis first because the widening is monotone. Where the ray
/// starts at `t_min ≥ 0` (`NONNEG_T_MIN`) it costs nothing per node: each slab distance
/// `(plane − o)·(1/d)` has the exact sign of the true distance (a difference of floats is
/// zero or of the exact sign, and products keep signs), so only positive entries and exits
/// matter — a negative entry is replaced by `t_min` anyway, and a negative exit is a miss
/// whatever its rounding — and for those, scaling by `1 ∓ 2γ(3)` widens as the general
/// `x ∓ |x|·2γ(3)` does (±∞ stay ±∞). The scale is folded into the ray's `1/d` once
/// ([`RayData`]): `fl(fl(p − o)·fl(fl(1/d)·(1 ∓ s)))` carries the same four roundings and the
/// same factor `1 ∓ s` as scaling the node's `fl(fl(p − o)·fl(1/d))` afterwards, so it is
/// as conservative (the same argument as Embree's robust node test, with our slack). Measured
/// 8 wide: scaling after the min/max instead of eight operations gave about 4 % more
/// closest-hit and 6 % more shadow rays per second (interleaved A/B, bunny and armadillo);
/// folding the scale into `1/d` removes the two multiplications that were left.
#[inline(always)]
fn intersect_node<const W: usize, L: Lanes<W>, const NONNEG_T_MIN: bool>(
    node: &WideNode<W>,
    r: &RayData<L>,
    t_max: L,
) -> (u32, L) {
    // SAFETY (the splats and loads below): `r` exists, so the caller of `RayData::new`
    // promised the CPU runs `L`.
    let mut near = unsafe { L::splat(f32::NEG_INFINITY) };
    let mut far = unsafe { L::splat(f32::INFINITY) };
    for axis in 0..3 {
        let n = r.near_plane[axis];
        let (lo, hi) = unsafe {
            (
                L::load(&node.bounds[2 * axis + n]),
                L::load(&node.bounds[2 * axis + 1 - n]),
            )
        };
        let t0 = lo.sub(r.origin[axis]).mul(r.inv_near[axis]);
        let t1 = hi.sub(r.origin[axis]).mul(r.inv_far[axis]);
        // A NaN in the first operand yields the second: the running bound.
        near = t0.max(near);
        far = t1.min(far);
    }
    let (near, far) = if NONNEG_T_MIN {
        // Widened already, through the prescaled `1/d`.
        (near, far)
    } else {
        // `x ∓ |x|·2γ(3)`; at ±∞ that is ∞ − ∞ = NaN, and the NaN-ignoring min/max keep `x`.
        let slack = unsafe { L::splat(SLACK) };
        (
            near.sub(near.abs().mul(slack)).min(near),
            far.add(far.abs().mul(slack)).max(far),
        )
    };
    let near = near.max(r.t_min);
    let far = far.min(t_max);
    (near.le_mask(far), near)
}

/// The watertight test of `W` triangle lanes (lanes 0–3 from `b0`, 4–7 from `b1` when 8 wide).
struct BlockHits<const W: usize> {
    /// Lanes whose sign test passed with a finite, non-zero determinant and `t` in range.
    hit: u32,
    /// Lanes that need the scalar test's f64 fallback (an edge function of exactly zero, or
    /// an overflow), which the caller runs through the scalar test itself.
    fallback: u32,
    t: [f32; W],
    u: [f32; W],
    v: [f32; W],
}

/// Vertex `i` of the lanes' triangles in the ray's sheared frame: `Triangle::intersect_watertight`'s
/// `(a_x − s_x·a_z, a_y − s_y·a_z, s_z·a_z)` with `a = v − o` permuted by the frame's axes.
#[inline(always)]
fn sheared_vertex<const W: usize, L: Lanes<W>>(
    b0: &TriBlock,
    b1: &TriBlock,
    i: usize,
    r: &RayData<L>,
    s: &Shear<L>,
) -> [L; 3] {
    let [kx, ky, kz] = s.k;
    let [sx, sy, sz] = s.s;
    // SAFETY: `r` exists, so the CPU runs `L` (see `intersect_node`).
    let (vx, vy, vz) = unsafe {
        (
            L::load_blocks(&b0.v[i][kx], &b1.v[i][kx]),
            L::load_blocks(&b0.v[i][ky], &b1.v[i][ky]),
            L::load_blocks(&b0.v[i][kz], &b1.v[i][kz]),
        )
    };
    let a_x = vx.sub(r.origin[kx]);
    let a_y = vy.sub(r.origin[ky]);
    let a_z = vz.sub(r.origin[kz]);
    [a_x.sub(sx.mul(a_z)), a_y.sub(sy.mul(a_z)), sz.mul(a_z)]
}

/// `Triangle::intersect_watertight` on `W` lanes, bit for bit its arithmetic: the same
/// operations in the same order (no fused multiply-add) on exact copies of the vertices.
/// `lanes` masks the lanes that count (the padding of a lone block 8 wide). `None` when no
/// lane can hit: no lane passes the edge test and none needs the fallback — decided before
/// the division and the range tests, which most leaf tests then skip.
#[inline(always)]
fn intersect_blocks<const W: usize, L: Lanes<W>>(
    b0: &TriBlock,
    b1: &TriBlock,
    lanes: u32,
    r: &RayData<L>,
    s: &Shear<L>,
    t_max: f32,
) -> Option<BlockHits<W>> {
    let [ax, ay, az] = sheared_vertex(b0, b1, 0, r, s);
    let [bx, by, bz] = sheared_vertex(b0, b1, 1, r, s);
    let [cx, cy, cz] = sheared_vertex(b0, b1, 2, r, s);
    let u = cx.mul(by).sub(cy.mul(bx));
    let v = ax.mul(cy).sub(ay.mul(cx));
    let w = bx.mul(ay).sub(by.mul(ax));
    let det = u.add(v).add(w);
    let t_scaled = u.mul(az).add(v.mul(bz)).add(w.mul(cz));
    // SAFETY (the splats below): `r` exists, so the CPU runs `L` (see `intersect_node`).
    let zero = unsafe { L::splat(0.0) };
    let exact_zero = u.eq_mask(zero) | v.eq_mask(zero) | w.eq_mask(zero);
    let fallback = (exact_zero | !(t_scaled.finite_mask() & det.finite_mask())) & lanes;
    let negative = u.lt_mask(zero) | v.lt_mask(zero) | w.lt_mask(zero);
    let positive = u.gt_mask(zero) | v.gt_mask(zero) | w.gt_mask(zero);
    let inside = !(negative & positive) & !det.eq_mask(zero);
    if (inside & lanes) | fallback == 0 {
        return None;
    }
    let inv_det = unsafe { L::splat(1.0) }.div(det);
    let t = t_scaled.mul(inv_det);
    let in_range = r.t_min.le_mask(t) & t.le_mask(unsafe { L::splat(t_max) }) & t.finite_mask();
    let mut hit = inside & in_range & !fallback & lanes;
    let t_arr = t.to_array();
    if hit != 0 {
        // The scalar test also rejects a `t` within its own rounding error bound (pbrt-v4's
        // δt), in f64; here only for the lanes whose t does not clear a cheap f32 upper
        // bound on it (`sure_of_t`): nearly none.
        let sure = sure_of_t(t, [ax, ay, az, bx, by, bz, cx, cy, cz], [u, v, w], inv_det);
        let mut m = hit & !sure;
        if m != 0 {
            let (xs, ys, zs) = (
                [ax.to_array(), bx.to_array(), cx.to_array()],
                [ay.to_array(), by.to_array(), cy.to_array()],
                [az.to_array(), bz.to_array(), cz.to_array()],
            );
            let (es, dets) = ([u.to_array(), v.to_array(), w.to_array()], det.to_array());
            while m != 0 {
                let lane = m.trailing_zeros() as usize;
                m &= m - 1;
                let f = |v: &[[f32; W]; 3]| [0, 1, 2].map(|i| f64::from(v[i][lane]));
                let bound = t_error_bound(f(&xs), f(&ys), f(&zs), f(&es), f64::from(dets[lane]));
                if !(f64::from(t_arr[lane]) > bound) {
                    hit &= !(1 << lane);
                }
            }
        }
    }
    Some(BlockHits {
        hit,
        fallback,
        t: t_arr,
        u: v.mul(inv_det).to_array(),
        v: w.mul(inv_det).to_array(),
    })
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

/// The lanes whose `t` surely exceeds the f64 error bound of [`t_error_bound`].
///
/// With `M` the largest magnitude of the nine sheared vertex coordinates and `E` of the
/// three edge functions, that bound is at most `(6γ(3)·E·M + 3(2γ(2) + 8γ(5))·M³) / |det|`
/// (each of its max-terms is at most `M`). Computed here in f32 for all lanes, widened by
/// 0.1 % for its own few roundings; `M` and `E` are kept above 1e-9 so that no product
/// underflows (smaller ones, and any overflow to ∞, leave the lane to the f64 test). The f64
/// checks this saves were about 6 % of the 8-wide closest-hit traversal.
#[inline(always)]
pub(crate) fn sure_of_t<const W: usize, L: Lanes<W>>(
    t: L,
    coords: [L; 9],
    edges: [L; 3],
    inv_det: L,
) -> u32 {
    const C_EM: f32 = 6.0 * gamma(3) * 1.001;
    const C_M3: f32 = 3.0 * (2.0 * gamma(2) + 8.0 * gamma(5)) * 1.001;
    const SMALLEST: f32 = 1e-9;
    // SAFETY (the splats): `t` exists, so the CPU runs `L`.
    let (zero, c_em, c_m3, normal) = unsafe {
        (
            L::splat(0.0),
            L::splat(C_EM),
            L::splat(C_M3),
            L::splat(SMALLEST),
        )
    };
    let mut m = zero;
    for c in coords {
        m = m.max(c.abs());
    }
    let mut e = zero;
    for c in edges {
        e = e.max(c.abs());
    }
    let bound = c_em
        .mul(e)
        .mul(m)
        .add(c_m3.mul(m).mul(m).mul(m))
        .mul(inv_det.abs());
    bound.lt_mask(t) & normal.lt_mask(m) & normal.lt_mask(e)
}

/// A leaf's triangle blocks, `L::BLOCKS` per test: the two blocks of each test, the lanes
/// that count and the index of the first block.
#[inline(always)]
fn block_tests<'a, const W: usize, L: Lanes<W>>(
    tree: &'a Tree<'_, W>,
    range: std::ops::Range<usize>,
) -> impl Iterator<Item = (&'a TriBlock, &'a TriBlock, u32, usize)> + 'a {
    let end = range.end;
    range.step_by(L::BLOCKS).map(move |bi| {
        let pair = L::BLOCKS == 2 && bi + 1 < end;
        let lanes = if pair || L::BLOCKS == 1 {
            (1u32 << W) - 1
        } else {
            0x0f
        };
        (tree.block(bi), tree.block(bi + pair as usize), lanes, bi)
    })
}

/// Distinct triangles among a test's lanes, for the counters.
#[inline(always)]
fn lanes_tested(b0: &TriBlock, b1: &TriBlock, lanes: u32) -> u64 {
    // A lone block 8 wide masks lanes 4–7 off (and names itself twice).
    (b0.len() + if lanes > 0x0f { b1.len() } else { 0 }) as u64
}

/// The closest hit of a valid ray.
///
/// # Safety
/// The CPU must run `L` (see [`Lanes`]).
#[inline(always)]
unsafe fn closest_hit<const W: usize, L: Order<W>, C: Counter, const NONNEG_T_MIN: bool>(
    tree: &Tree<'_, W>,
    ray: &Ray,
    counter: &mut C,
) -> Option<Hit> {
    let mut space = StackSpace::new();
    let mut stack = space.stack(W, tree.depth);
    // SAFETY: forwarded from the caller.
    let r = unsafe { RayData::<L>::new::<W, NONNEG_T_MIN>(ray) };
    let mut shear: Option<Shear<L>> = None;
    let mut best = Best {
        t: ray.t_max,
        prim: u32::MAX,
        u: 0.0,
        v: 0.0,
        at: At::Tri(0, 0),
    };
    let mut cur = 0u32;
    'outer: loop {
        counter.node_visit();
        if cur & LEAF_BIT == 0 {
            let node = tree.node(cur);
            // SAFETY: forwarded from the caller.
            let t_max = unsafe { L::splat(best.t) };
            let (mask, near) = intersect_node::<W, L, NONNEG_T_MIN>(node, &r, t_max);
            if C::ENABLED {
                counter.add_bv_tests(u64::from(node.children()));
                counter.add_bv_hits(u64::from(mask.count_ones()));
            }
            if mask != 0 {
                cur = if mask & (mask - 1) == 0 {
                    node.child[mask.trailing_zeros() as usize]
                } else {
                    L::descend(node, mask, near, r.order_shift, &mut stack)
                };
                continue;
            }
        } else {
            // A leaf of triangle blocks, or a mixed one: its spheres and cones, then its
            // triangle blocks.
            let tri_blocks = if cur & MIXED_BIT == 0 {
                leaf_blocks(cur)
            } else {
                let leaf = tree.shapes.leaf(cur);
                shapes::closest_in_leaf(tree.shapes, leaf, ray, &mut best, counter);
                leaf.tri_blocks()
            };
            if shear.is_none() {
                // SAFETY: forwarded from the caller.
                shear = Some(unsafe { Shear::new::<W>(ray) });
            }
            let Some(s) = shear.as_ref() else {
                unreachable!("made just above")
            };
            for (b0, b1, lanes, bi) in block_tests::<W, L>(tree, tri_blocks) {
                if C::ENABLED {
                    counter.add_prim_tests(lanes_tested(b0, b1, lanes));
                }
                let Some(h) = intersect_blocks(b0, b1, lanes, &r, s, best.t) else {
                    continue;
                };
                let mut hits = h.hit | h.fallback;
                while hits != 0 {
                    let lane = hits.trailing_zeros() as usize;
                    hits &= hits - 1;
                    let (block, l) = if lane < 4 { (b0, lane) } else { (b1, lane - 4) };
                    let at = At::Tri((bi + lane / 4) as u32, l as u32);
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
            }
        }
        // Pop the nearest pending child that still starts before the best hit.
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
    let (u, v, normal) = shapes::finish(tree.shapes, tree.blocks, ray, &best);
    Some(Hit {
        t: best.t,
        prim: best.prim,
        u,
        v,
        normal,
    })
}

/// Whether a valid ray hits anything within its range.
///
/// # Safety
/// The CPU must run `L` (see [`Lanes`]).
#[inline(always)]
unsafe fn any_hit<const W: usize, L: Order<W>, C: Counter, const NONNEG_T_MIN: bool>(
    tree: &Tree<'_, W>,
    ray: &Ray,
    counter: &mut C,
) -> bool {
    let mut space = StackSpace::new();
    let mut stack = space.stack(W, tree.depth);
    // SAFETY: forwarded from the caller.
    let r = unsafe { RayData::<L>::new::<W, NONNEG_T_MIN>(ray) };
    // SAFETY: forwarded from the caller.
    let t_max = unsafe { L::splat(ray.t_max) };
    let mut shear: Option<Shear<L>> = None;
    let mut cur = 0u32;
    loop {
        counter.node_visit();
        if cur & LEAF_BIT == 0 {
            let node = tree.node(cur);
            let (mask, _) = intersect_node::<W, L, NONNEG_T_MIN>(node, &r, t_max);
            if C::ENABLED {
                counter.add_bv_tests(u64::from(node.children()));
                counter.add_bv_hits(u64::from(mask.count_ones()));
            }
            if mask != 0 {
                // Any hit will do: no order, children in slot order (the sort was a fifth of
                // the shadow rays' time).
                cur = if mask & (mask - 1) == 0 {
                    node.child[mask.trailing_zeros() as usize]
                } else {
                    // SAFETY: forwarded from the caller.
                    unsafe { L::push_hits(node, mask, &mut stack) }
                };
                continue;
            }
        } else {
            let tri_blocks = if cur & MIXED_BIT == 0 {
                leaf_blocks(cur)
            } else {
                let leaf = tree.shapes.leaf(cur);
                if shapes::any_in_leaf(tree.shapes, leaf, ray, counter) {
                    return true;
                }
                leaf.tri_blocks()
            };
            if shear.is_none() {
                // SAFETY: forwarded from the caller.
                shear = Some(unsafe { Shear::new::<W>(ray) });
            }
            let Some(s) = shear.as_ref() else {
                unreachable!("made just above")
            };
            for (b0, b1, lanes, _) in block_tests::<W, L>(tree, tri_blocks) {
                if C::ENABLED {
                    counter.add_prim_tests(lanes_tested(b0, b1, lanes));
                }
                let Some(h) = intersect_blocks(b0, b1, lanes, &r, s, ray.t_max) else {
                    continue;
                };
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
            }
        }
        match stack.pop() {
            Some((code, _)) => cur = code,
            None => return false,
        }
    }
}

/// The closest hit through a 4-wide tree (SSE2, the x86_64 baseline; plain arrays elsewhere).
pub(crate) fn closest_hit4<C: Counter>(tree: &Tree<'_, 4>, ray: &Ray, c: &mut C) -> Option<Hit> {
    // SAFETY: `F4` runs on every CPU this compiles for.
    unsafe {
        if ray.t_min >= 0.0 {
            closest_hit::<4, F4, C, true>(tree, ray, c)
        } else {
            closest_hit::<4, F4, C, false>(tree, ray, c)
        }
    }
}

/// Any hit through a 4-wide tree.
pub(crate) fn any_hit4<C: Counter>(tree: &Tree<'_, 4>, ray: &Ray, c: &mut C) -> bool {
    // SAFETY: as in `closest_hit4`.
    unsafe {
        if ray.t_min >= 0.0 {
            any_hit::<4, F4, C, true>(tree, ray, c)
        } else {
            any_hit::<4, F4, C, false>(tree, ray, c)
        }
    }
}

/// The closest hit through an 8-wide tree, compiled with AVX2.
///
/// # Safety
/// The CPU must have AVX2 and POPCNT ([`NodeWidth::eight_available`](super::NodeWidth::eight_available)).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
pub(crate) unsafe fn closest_hit8<C: Counter>(
    tree: &Tree<'_, 8>,
    ray: &Ray,
    c: &mut C,
) -> Option<Hit> {
    // SAFETY: forwarded from the caller.
    unsafe {
        if ray.t_min >= 0.0 {
            closest_hit::<8, F8, C, true>(tree, ray, c)
        } else {
            closest_hit::<8, F8, C, false>(tree, ray, c)
        }
    }
}

/// Any hit through an 8-wide tree, compiled with AVX2.
///
/// # Safety
/// The CPU must have AVX2 and POPCNT ([`NodeWidth::eight_available`](super::NodeWidth::eight_available)).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
pub(crate) unsafe fn any_hit8<C: Counter>(tree: &Tree<'_, 8>, ray: &Ray, c: &mut C) -> bool {
    // SAFETY: forwarded from the caller.
    unsafe {
        if ray.t_min >= 0.0 {
            any_hit::<8, F8, C, true>(tree, ray, c)
        } else {
            any_hit::<8, F8, C, false>(tree, ray, c)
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
            // SAFETY: F4 runs everywhere.
            let s = |x: f32| unsafe { <F4 as Lanes<4>>::splat(x) };
            let sure = sure_of_t::<4, F4>(s(t), coords.map(s), edges.map(s), s(1.0).div(s(det)));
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
