//! The single-ray queries of the 8-wide layout, each one function that reads top to bottom in
//! labelled phases — node test, order, pop, leaf — as Embree's and tinybvh's kernels do:
//!
//! - **node test** (the node intersector, [`node_test`]): the eight child boxes against the
//!   ray in one AVX2 slab test, conservative (`kernel::slab_test`'s argument:
//!   `(plane − o)·(1/d)` with the `2γ(3)` widening folded into the ray's prescaled `1/d`).
//!   The entry and exit rows are chosen at compile time: each query is instantiated once per
//!   ray-direction octant (`NX`, `NY`, `NZ`: the axes the ray travels down);
//! - **order** (the traverser): one hit child is taken directly, two go nearer first, three
//!   or four are sorted by entry distance ([`push_sorted`]), five or more are pushed in the
//!   node's precomputed order for the octant ([`push_ordered`]: one permutation and one
//!   compaction); the nearest is taken next;
//! - **pop**: the top entry, with no distance test. The stack is compacted instead whenever
//!   a hit shortens the ray ([`compact`]), so every entry left on it starts no later than the
//!   closest hit — exactly the entries a test on each pop would let through, at a cost paid
//!   once per hit rather than once per pop (tinybvh's `BVH8_CPU` does the same);
//! - **leaf** (the primitive intersector, `leaf.rs`): the watertight test or Möller–Trumbore
//!   on eight triangles at once. A tree of triangles is read from its arena (`arena.rs`):
//!   nodes and 8-triangle leaf blocks in one array, each node's leaves right after it, so a
//!   leaf's eight lanes are whole aligned rows, most likely in lines the node's read brought
//!   in. A tree with spheres or cones is read from its own nodes and 4-triangle blocks (two
//!   at a time), its spheres and cones through `shapes.rs`. `store.rs` holds the two
//!   readers; the loops below are written once over them.
//!
//! Only rays with `t_min ≥ 0` come here (the prescaled node test needs it), and only trees
//! whose depth fits the fixed stack ([`fits`]); the others take the general traversal of
//! `traverse.rs`.
//!
//! Every helper is an `inline(always)` function reached only from the `target_feature`
//! entry points at the bottom, and no closure touches a lane value (a closure is a function
//! of its own, compiled without the feature).

mod arena;
mod leaf;
mod stack;
mod store;

pub(crate) use arena::Arena8;

use std::arch::x86_64::*;

use super::kernel::SLACK;
use super::node::{Node8, LEAF_BIT};
use super::shapes::ClosestLaneSoFar;
use super::traverse::Tree;
use crate::bvh::traverse::Counter;
use crate::geometry::{Hit, Ray};
use leaf::{frame, Frame};
pub(crate) use stack::fits;
use stack::{compact, push_ordered, push_sorted, push_unordered, Stack};
use store::{LeafQuery, Store};

/// The ray's slab-test values in every lane: origin, and `1/d` prescaled by `1 ∓ 2γ(3)` for
/// the entry and exit planes (see `kernel::slab_test`).
struct SlabRay {
    o: [__m256; 3],
    inv_near: [__m256; 3],
    inv_far: [__m256; 3],
    t_min: __m256,
}

/// # Safety
/// The CPU must have AVX2 (as for every function here).
#[inline(always)]
unsafe fn slab_ray(ray: &Ray) -> SlabRay {
    let (near, far) = (1.0 - SLACK, 1.0 + SLACK);
    let (o, inv) = (ray.origin, ray.inv_dir);
    // SAFETY: forwarded from the caller.
    unsafe {
        SlabRay {
            o: [splat(o.x), splat(o.y), splat(o.z)],
            inv_near: [
                splat(inv.x * near),
                splat(inv.y * near),
                splat(inv.z * near),
            ],
            inv_far: [splat(inv.x * far), splat(inv.y * far), splat(inv.z * far)],
            t_min: splat(ray.t_min),
        }
    }
}

#[inline(always)]
unsafe fn splat(x: f32) -> __m256 {
    // SAFETY: AVX2, forwarded from the caller.
    unsafe { _mm256_set1_ps(x) }
}

/// `(row − o)·inv` for one slab plane of the eight children.
#[inline(always)]
unsafe fn plane(row: &[f32; 8], o: __m256, inv: __m256) -> __m256 {
    // SAFETY: the node's rows are 32-byte aligned (`WideNode` is `align(32)`, a row is 32
    // bytes); AVX2 forwarded from the caller.
    unsafe { _mm256_mul_ps(_mm256_sub_ps(_mm256_load_ps(row.as_ptr()), o), inv) }
}

/// The node intersector: the lanes whose boxes the ray enters within `[t_min, t_max]`, and
/// their entry distances. A NaN distance (`0·∞`, a ray parallel to a slab with its origin on
/// the plane) is dropped by `max`/`min`, which return their second operand then: that slab
/// does not restrict, as in [`crate::bvh::volume::Aabb::slab_interval`]. Empty slots
/// (`[+∞, −∞]`) enter at `+∞` and never hit.
#[inline(always)]
unsafe fn node_test<const NX: bool, const NY: bool, const NZ: bool>(
    node: &Node8,
    r: &SlabRay,
    t_max: __m256,
) -> (u32, __m256) {
    let b = &node.bounds;
    let (nx, ny, nz) = (NX as usize, NY as usize, NZ as usize);
    // SAFETY: AVX2, forwarded from the caller.
    unsafe {
        let tx0 = plane(&b[nx], r.o[0], r.inv_near[0]);
        let ty0 = plane(&b[2 + ny], r.o[1], r.inv_near[1]);
        let tz0 = plane(&b[4 + nz], r.o[2], r.inv_near[2]);
        let tx1 = plane(&b[1 - nx], r.o[0], r.inv_far[0]);
        let ty1 = plane(&b[3 - ny], r.o[1], r.inv_far[1]);
        let tz1 = plane(&b[5 - nz], r.o[2], r.inv_far[2]);
        let near = _mm256_max_ps(tz0, _mm256_max_ps(ty0, _mm256_max_ps(tx0, r.t_min)));
        let far = _mm256_min_ps(tz1, _mm256_min_ps(ty1, _mm256_min_ps(tx1, t_max)));
        let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(near, far)) as u32;
        (mask, near)
    }
}

/// The node test of the inner node `code` with the counting around it: the node, the lanes
/// hit and their entry distances.
#[inline(always)]
unsafe fn visit<'t, const NX: bool, const NY: bool, const NZ: bool, S: Store, C: Counter>(
    tree: &'t S,
    code: u32,
    (r, t_max): (&SlabRay, __m256),
    counter: &mut C,
) -> (&'t Node8, u32, __m256) {
    counter.node_visit();
    let node = tree.node(code);
    // SAFETY: AVX2 forwarded.
    let (mask, near) = unsafe { node_test::<NX, NY, NZ>(node, r, t_max) };
    if C::ENABLED {
        counter.add_bv_tests(u64::from(node.children()));
        counter.add_bv_hits(u64::from(mask.count_ones()));
    }
    (node, mask, near)
}

/// The ray's leaf-test frame, made at the first leaf it reaches (many rays reach none).
#[inline(always)]
unsafe fn leaf_frame<'f, const FAST: bool>(slot: &'f mut Option<Frame>, ray: &Ray) -> &'f Frame {
    if slot.is_none() {
        // SAFETY: AVX2 forwarded.
        *slot = Some(unsafe { frame::<FAST>(ray) });
    }
    let Some(f) = slot else {
        unreachable!("made just above")
    };
    f
}

/// Lanes where `x` is finite.
#[inline(always)]
unsafe fn finite(x: __m256) -> u32 {
    // SAFETY: AVX2 forwarded.
    unsafe {
        let abs = _mm256_andnot_ps(splat(-0.0), x);
        _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(abs, splat(f32::INFINITY))) as u32
    }
}

#[inline(always)]
unsafe fn to_array(x: __m256) -> [f32; 8] {
    let mut out = [0.0f32; 8];
    // SAFETY: eight floats into an 8-float array; AVX2 forwarded.
    unsafe { _mm256_storeu_ps(out.as_mut_ptr(), x) };
    out
}

/// The octant of a ray: which axes it travels down (the sign bits of `1/d`, so that a −0
/// direction, whose `1/d` is −∞, enters through the max plane).
#[inline(always)]
fn octant(ray: &Ray) -> (bool, bool, bool) {
    let inv = ray.inv_dir;
    (
        inv.x.is_sign_negative(),
        inv.y.is_sign_negative(),
        inv.z.is_sign_negative(),
    )
}

/// The closest hit of a valid ray with `t_min ≥ 0` through an 8-wide tree that [`fits`].
#[inline(always)]
unsafe fn closest<const NX: bool, const NY: bool, const NZ: bool, const FAST: bool, S, C>(
    tree: &S,
    ray: &Ray,
    counter: &mut C,
) -> Option<Hit>
where
    S: Store,
    C: Counter,
{
    // SAFETY: AVX2 forwarded from the entry point.
    let r = unsafe { slab_ray(ray) };
    let shift = (NX as u32 | (NY as u32) << 1 | (NZ as u32) << 2) * 3;
    let mut frame_slot: Option<Frame> = None;
    let mut stack = Stack::new();
    let mut best = ClosestLaneSoFar::none(ray.t_max);
    // SAFETY: AVX2 forwarded.
    let mut t_max = unsafe { splat(best.t) };
    let mut cur = 0u32;
    'traverse: loop {
        while cur & LEAF_BIT == 0 {
            // ---- node test ----
            // SAFETY: AVX2 forwarded.
            let (node, mask, near) =
                unsafe { visit::<NX, NY, NZ, S, C>(tree, cur, (&r, t_max), counter) };
            // ---- order ----
            let rest = mask & mask.wrapping_sub(1);
            cur = if mask == 0 {
                // ---- pop (nothing hit here) ----
                match stack.pop() {
                    Some(code) => code,
                    None => break 'traverse,
                }
            } else if rest == 0 {
                node.child[mask.trailing_zeros() as usize]
            } else if rest & (rest - 1) == 0 {
                // Two children: the nearer entry first, the other pushed.
                let (i, j) = (
                    mask.trailing_zeros() as usize,
                    rest.trailing_zeros() as usize,
                );
                // SAFETY: AVX2 forwarded.
                let n = unsafe { to_array(near) };
                let (first, second) = if n[j] < n[i] { (j, i) } else { (i, j) };
                stack.push(node.child[second], n[second]);
                node.child[first]
            } else if mask.count_ones() <= 4 {
                // SAFETY: AVX2 forwarded.
                let n = unsafe { to_array(near) };
                push_sorted(node, mask, &n, &mut stack)
            } else {
                // SAFETY: AVX2 forwarded.
                unsafe { push_ordered(node, mask, near, shift, &mut stack) }
            };
        }
        // ---- leaf ----
        counter.node_visit();
        let before = best.t;
        // SAFETY: AVX2 forwarded.
        let f = unsafe { leaf_frame::<FAST>(&mut frame_slot, ray) };
        // SAFETY: AVX2 forwarded.
        unsafe {
            let q = LeafQuery {
                code: cur,
                ray,
                slab: &r,
                frame: f,
                best: &mut best,
                counter: &mut *counter,
            };
            tree.leaf::<FAST, false, C>(q);
        }
        if best.t < before {
            // SAFETY: AVX2 forwarded.
            unsafe {
                t_max = splat(best.t);
                compact(&mut stack, best.t);
            }
        }
        // ---- pop ----
        match stack.pop() {
            Some(code) => cur = code,
            None => break,
        }
    }
    tree.finish(ray, &best)
}

/// Whether a valid ray with `t_min ≥ 0` hits anything in its range, through an 8-wide tree
/// that [`fits`].
#[inline(always)]
unsafe fn any<const NX: bool, const NY: bool, const NZ: bool, const FAST: bool, S, C>(
    tree: &S,
    ray: &Ray,
    counter: &mut C,
) -> bool
where
    S: Store,
    C: Counter,
{
    // SAFETY: AVX2 forwarded from the entry point.
    let (r, t_max) = unsafe { (slab_ray(ray), splat(ray.t_max)) };
    // Never set: an any-hit leaf test keeps the whole range.
    let mut none = ClosestLaneSoFar::none(ray.t_max);
    let mut frame_slot: Option<Frame> = None;
    let mut stack = Stack::new();
    let mut cur = 0u32;
    loop {
        while cur & LEAF_BIT == 0 {
            // ---- node test ----
            // SAFETY: AVX2 forwarded.
            let (node, mask, _) =
                unsafe { visit::<NX, NY, NZ, S, C>(tree, cur, (&r, t_max), counter) };
            // ---- order: any hit will do, children in slot order ----
            cur = if mask == 0 {
                // ---- pop (nothing hit here) ----
                match stack.pop() {
                    Some(code) => code,
                    None => return false,
                }
            } else if mask & (mask - 1) == 0 {
                node.child[mask.trailing_zeros() as usize]
            } else {
                // SAFETY: AVX2 forwarded.
                unsafe { push_unordered(node, mask, &mut stack) }
            };
        }
        // ---- leaf ----
        counter.node_visit();
        // SAFETY: AVX2 forwarded.
        let f = unsafe { leaf_frame::<FAST>(&mut frame_slot, ray) };
        let q = LeafQuery {
            code: cur,
            ray,
            slab: &r,
            frame: f,
            best: &mut none,
            counter: &mut *counter,
        };
        // SAFETY: AVX2 forwarded.
        if unsafe { tree.leaf::<FAST, true, C>(q) } {
            return true;
        }
        // ---- pop ----
        match stack.pop() {
            Some(code) => cur = code,
            None => return false,
        }
    }
}

/// `$body` with each const `$name` set to its bool `$b`: every combination instantiated,
/// the one of these values chosen at run time.
macro_rules! with_consts {
    ([], $body:expr) => {
        $body
    };
    ([($b:expr, $name:ident) $(, ($bs:expr, $names:ident))*], $body:expr) => {
        if $b {
            const $name: bool = true;
            with_consts!([$(($bs, $names)),*], $body)
        } else {
            const $name: bool = false;
            with_consts!([$(($bs, $names)),*], $body)
        }
    };
}

/// Picks the instantiation of `$query` for the ray's octant and the tree's leaf test: the
/// direction signs and the leaf test are constants inside each of the sixteen.
macro_rules! by_octant {
    ($query:ident, $fast:expr, $tree:expr, $ray:expr, $c:expr) => {{
        let (x, y, z) = octant($ray);
        with_consts!(
            [($fast, F), (x, NX), (y, NY), (z, NZ)],
            $query::<NX, NY, NZ, F, _, C>($tree, $ray, $c)
        )
    }};
}

/// The closest hit of a valid ray with `t_min ≥ 0` through an 8-wide tree that [`fits`]:
/// read from its arena where it has one, else from its nodes and blocks.
///
/// # Safety
/// The CPU must have AVX2 and POPCNT ([`NodeWidth::eight_available`](super::NodeWidth::eight_available)).
#[target_feature(enable = "avx2,popcnt")]
pub(crate) unsafe fn closest_hit<C: Counter>(
    tree: &Tree<'_, 8>,
    arena: Option<&Arena8>,
    ray: &Ray,
    c: &mut C,
) -> Option<Hit> {
    debug_assert!(ray.t_min >= 0.0 && fits(tree.depth));
    // SAFETY: this function runs with AVX2.
    unsafe {
        match arena {
            Some(a) => by_octant!(closest, tree.fast, a, ray, c),
            None => by_octant!(closest, tree.fast, tree, ray, c),
        }
    }
}

/// Whether a valid ray with `t_min ≥ 0` hits anything, through an 8-wide tree that [`fits`].
///
/// # Safety
/// As [`closest_hit`].
#[target_feature(enable = "avx2,popcnt")]
pub(crate) unsafe fn any_hit<C: Counter>(
    tree: &Tree<'_, 8>,
    arena: Option<&Arena8>,
    ray: &Ray,
    c: &mut C,
) -> bool {
    debug_assert!(ray.t_min >= 0.0 && fits(tree.depth));
    // SAFETY: this function runs with AVX2.
    unsafe {
        match arena {
            Some(a) => by_octant!(any, tree.fast, a, ray, c),
            None => by_octant!(any, tree.fast, tree, ray, c),
        }
    }
}
