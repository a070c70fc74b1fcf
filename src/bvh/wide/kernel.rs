//! The lane arithmetic the single-ray traversal (`traverse.rs`) and the packets
//! (`packet.rs`) share, written once: the slab test of boxes against rays, the watertight
//! test of triangles against rays, and the bound on its rounding error.
//!
//! Both traversals put `N` lanes side by side, but not the same things in them: a single
//! ray tests `N` child boxes (or `N` triangles) at once, a packet tests one box (or one
//! triangle) against `N` rays. The arithmetic per lane is the same either way; only where
//! the lanes come from differs. [`Boxes`] and [`Triangles`] name that difference — a node's
//! rows loaded as they are, or one child's box or one triangle broadcast — and the tests
//! here are generic over them.
//!
//! Everything on lanes is an `inline(always)` function (or trait method) generic over
//! [`Lanes`], called only from the traversals' `target_feature` entry points: no closure
//! touches a lane value (a closure would be a function of its own, without the feature).

use super::node::{TriBlock, WideNode};
use super::simd::Lanes;
use crate::geometry::float::gamma;
use crate::geometry::{t_error_bound, watertight_shear, Ray};

/// The relative widening of both ends of a slab interval: `2γ(3)`, as in
/// [`crate::bvh::volume::Aabb::slab_interval`].
pub(crate) const SLACK: f32 = 2.0 * gamma(3);

/// What the slab test reads of a ray, or of `N` rays, one per lane.
pub(crate) struct SlabRay<L> {
    pub origin: [L; 3],
    /// `1/d` per axis for the entry planes, and for the exit planes. For a ray with
    /// `t_min ≥ 0` the two are prescaled by `1 ∓ 2γ(3)` (see [`slab_test`]); otherwise
    /// both are `1/d`.
    pub inv_near: [L; 3],
    pub inv_far: [L; 3],
    /// Per axis, 0 when the ray enters a slab through its min plane (`inv_dir ≥ +0`), else 1
    /// (shared by all lanes: a packet's rays agree on their direction signs).
    pub near_plane: [usize; 3],
    pub t_min: L,
}

/// Per axis, 0 when `ray` enters a slab through its min plane, else 1. The sign bit, not
/// `< 0`: a −0 direction gives −∞, whose near plane is the max one.
#[inline(always)]
pub(crate) fn near_planes(ray: &Ray) -> [usize; 3] {
    let inv = ray.inv_dir;
    [
        inv.x.is_sign_negative() as usize,
        inv.y.is_sign_negative() as usize,
        inv.z.is_sign_negative() as usize,
    ]
}

/// A ray's slab-test values as one row: origin, scaled `1/d` for the entry and the exit
/// planes, `t_min` (the order of [`SlabRay`]'s fields).
#[inline(always)]
pub(crate) fn slab_row<const NONNEG_T_MIN: bool>(ray: &Ray) -> [f32; 10] {
    let (near, far) = if NONNEG_T_MIN {
        (1.0 - SLACK, 1.0 + SLACK)
    } else {
        (1.0, 1.0)
    };
    let (o, inv) = (ray.origin, ray.inv_dir);
    [
        o.x,
        o.y,
        o.z,
        inv.x * near,
        inv.y * near,
        inv.z * near,
        inv.x * far,
        inv.y * far,
        inv.z * far,
        ray.t_min,
    ]
}

impl<L> SlabRay<L> {
    /// One ray in every lane.
    ///
    /// # Safety
    /// The CPU must run `L`.
    #[inline(always)]
    pub(crate) unsafe fn splat<const N: usize, const NONNEG_T_MIN: bool>(ray: &Ray) -> Self
    where
        L: Lanes<N>,
    {
        let r = slab_row::<NONNEG_T_MIN>(ray);
        // SAFETY: forwarded from the caller.
        unsafe {
            Self {
                origin: [L::splat(r[0]), L::splat(r[1]), L::splat(r[2])],
                inv_near: [L::splat(r[3]), L::splat(r[4]), L::splat(r[5])],
                inv_far: [L::splat(r[6]), L::splat(r[7]), L::splat(r[8])],
                near_plane: near_planes(ray),
                t_min: L::splat(r[9]),
            }
        }
    }
}

/// Boxes in lanes, for [`slab_test`].
pub(crate) trait Boxes<const N: usize, L: Lanes<N>> {
    /// Row `i` of the boxes (`[min_x, max_x, min_y, max_y, min_z, max_z]`), one box per lane.
    ///
    /// # Safety
    /// The CPU must run `L`.
    unsafe fn row(&self, i: usize) -> L;
}

/// A node's `N` child boxes, one per lane (the single-ray test).
impl<const N: usize, L: Lanes<N>> Boxes<N, L> for WideNode<N> {
    #[inline(always)]
    unsafe fn row(&self, i: usize) -> L {
        // SAFETY: forwarded from the caller.
        unsafe { L::load(&self.bounds[i]) }
    }
}

/// Child `.1` of a node, in every lane (the packet test).
pub(crate) struct Child<'a, const W: usize>(pub &'a WideNode<W>, pub usize);

impl<const W: usize, const N: usize, L: Lanes<N>> Boxes<N, L> for Child<'_, W> {
    #[inline(always)]
    unsafe fn row(&self, i: usize) -> L {
        // SAFETY: forwarded from the caller.
        unsafe { L::splat(self.0.bounds[i][self.1]) }
    }
}

/// The slab test of the boxes in the lanes against `[t_min, t_max]`: the lanes hit and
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
/// ([`slab_row`]): `fl(fl(p − o)·fl(fl(1/d)·(1 ∓ s)))` carries the same four roundings and
/// the same factor `1 ∓ s` as scaling the node's `fl(fl(p − o)·fl(1/d))` afterwards, so it
/// is as conservative (the same argument as Embree's robust node test, with our slack).
/// Measured 8 wide: scaling after the min/max instead of eight operations gave about 4 %
/// more closest-hit and 6 % more shadow rays per second (interleaved A/B, bunny and
/// armadillo); folding the scale into `1/d` removes the two multiplications that were left.
#[inline(always)]
pub(crate) fn slab_test<const N: usize, L: Lanes<N>, B: Boxes<N, L>, const NONNEG_T_MIN: bool>(
    boxes: &B,
    r: &SlabRay<L>,
    t_max: L,
) -> (u32, L) {
    // SAFETY (the splats and rows below): `r` exists, so its maker promised the CPU runs `L`.
    let mut near = unsafe { L::splat(f32::NEG_INFINITY) };
    let mut far = unsafe { L::splat(f32::INFINITY) };
    for axis in 0..3 {
        let n = r.near_plane[axis];
        let (lo, hi) = unsafe { (boxes.row(2 * axis + n), boxes.row(2 * axis + 1 - n)) };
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

/// The watertight test's frame (Woop et al. 2013): the axis permutation (shared by all
/// lanes: a packet's rays agree on it) and each lane's shear.
pub(crate) struct Shear<L> {
    pub k: [usize; 3],
    pub s: [L; 3],
}

impl<L> Shear<L> {
    /// `ray`'s frame in every lane: exactly `Triangle::intersect_watertight`'s, so the hits
    /// are bit-identical.
    ///
    /// # Safety
    /// The CPU must run `L`.
    #[inline(always)]
    pub(crate) unsafe fn new<const N: usize>(ray: &Ray) -> Self
    where
        L: Lanes<N>,
    {
        let (k, [sx, sy, sz]) = watertight_shear(ray.dir);
        // SAFETY: forwarded from the caller.
        unsafe {
            Self {
                k,
                s: [L::splat(sx), L::splat(sy), L::splat(sz)],
            }
        }
    }
}

/// Triangles in lanes, for [`watertight`].
pub(crate) trait Triangles<const N: usize, L: Lanes<N>> {
    /// Coordinate `axis` of vertex `i` of the triangles, one per lane.
    ///
    /// # Safety
    /// The CPU must run `L`.
    unsafe fn coord(&self, i: usize, axis: usize) -> L;
}

/// Two blocks of four triangles in `N` lanes (lanes 0–3 from `.0`, 4–7 from `.1` when 8
/// wide; 4 wide ignores `.1`): the single-ray test.
pub(crate) struct BlockPair<'a>(pub &'a TriBlock, pub &'a TriBlock);

impl<const N: usize, L: Lanes<N>> Triangles<N, L> for BlockPair<'_> {
    #[inline(always)]
    unsafe fn coord(&self, i: usize, axis: usize) -> L {
        // SAFETY: forwarded from the caller.
        unsafe { L::load_blocks(&self.0.v[i][axis], &self.1.v[i][axis]) }
    }
}

/// Triangle `.1` of a block, in every lane (the packet test).
pub(crate) struct OneTriangle<'a>(pub &'a TriBlock, pub usize);

impl<const N: usize, L: Lanes<N>> Triangles<N, L> for OneTriangle<'_> {
    #[inline(always)]
    unsafe fn coord(&self, i: usize, axis: usize) -> L {
        // SAFETY: forwarded from the caller.
        unsafe { L::splat(self.0.v[i][axis][self.1]) }
    }
}

/// What the watertight test found, per lane.
pub(crate) struct LaneHits<const N: usize> {
    /// Lanes whose sign test passed with a finite, non-zero determinant and `t` in range.
    pub hit: u32,
    /// Lanes that need the scalar test's f64 fallback (an edge function of exactly zero, or
    /// an overflow), which the caller runs through the scalar test itself.
    pub fallback: u32,
    pub t: [f32; N],
    pub u: [f32; N],
    pub v: [f32; N],
}

/// Vertex `i` of the lanes' triangles in the lanes' sheared frames:
/// `Triangle::intersect_watertight`'s `(a_x − s_x·a_z, a_y − s_y·a_z, s_z·a_z)` with
/// `a = v − o` permuted by the frame's axes.
#[inline(always)]
fn sheared_vertex<const N: usize, L: Lanes<N>, T: Triangles<N, L>>(
    tris: &T,
    i: usize,
    origin: &[L; 3],
    s: &Shear<L>,
) -> [L; 3] {
    let [kx, ky, kz] = s.k;
    let [sx, sy, sz] = s.s;
    // SAFETY: `s` exists, so the CPU runs `L` (see `Shear::new`).
    let (vx, vy, vz) = unsafe { (tris.coord(i, kx), tris.coord(i, ky), tris.coord(i, kz)) };
    let a_x = vx.sub(origin[kx]);
    let a_y = vy.sub(origin[ky]);
    let a_z = vz.sub(origin[kz]);
    [a_x.sub(sx.mul(a_z)), a_y.sub(sy.mul(a_z)), sz.mul(a_z)]
}

/// `Triangle::intersect_watertight` on `N` lanes, bit for bit its arithmetic: the same
/// operations in the same order (no fused multiply-add) on exact copies of the vertices.
/// `lanes` masks the lanes that count (the padding of a lone block 8 wide, a packet's empty
/// or finished lanes). `None` when no lane can hit: no lane passes the edge test and none
/// needs the fallback — decided before the division and the range tests, which most leaf
/// tests then skip.
#[inline(always)]
pub(crate) fn watertight<const N: usize, L: Lanes<N>, T: Triangles<N, L>>(
    tris: &T,
    r: &SlabRay<L>,
    s: &Shear<L>,
    t_max: L,
    lanes: u32,
) -> Option<LaneHits<N>> {
    let [ax, ay, az] = sheared_vertex(tris, 0, &r.origin, s);
    let [bx, by, bz] = sheared_vertex(tris, 1, &r.origin, s);
    let [cx, cy, cz] = sheared_vertex(tris, 2, &r.origin, s);
    let u = cx.mul(by).sub(cy.mul(bx));
    let v = ax.mul(cy).sub(ay.mul(cx));
    let w = bx.mul(ay).sub(by.mul(ax));
    let det = u.add(v).add(w);
    let t_scaled = u.mul(az).add(v.mul(bz)).add(w.mul(cz));
    // SAFETY (the splats below): `r` exists, so the CPU runs `L` (see `SlabRay`).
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
    let in_range = r.t_min.le_mask(t) & t.le_mask(t_max) & t.finite_mask();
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
                let f = |v: &[[f32; N]; 3]| [0, 1, 2].map(|i| f64::from(v[i][lane]));
                let bound = t_error_bound(f(&xs), f(&ys), f(&zs), f(&es), f64::from(dets[lane]));
                if !(f64::from(t_arr[lane]) > bound) {
                    hit &= !(1 << lane);
                }
            }
        }
    }
    Some(LaneHits {
        hit,
        fallback,
        t: t_arr,
        u: v.mul(inv_det).to_array(),
        v: w.mul(inv_det).to_array(),
    })
}

/// The lanes whose `t` surely exceeds the f64 error bound of `t_error_bound` (the scalar
/// test's own, which rejects a hit whose `t` does not exceed it).
///
/// With `M` the largest magnitude of the nine sheared vertex coordinates and `E` of the
/// three edge functions, that bound is at most `(6γ(3)·E·M + 3(2γ(2) + 8γ(5))·M³) / |det|`
/// (each of its max-terms is at most `M`). Computed here in f32 for all lanes, widened by
/// 0.1 % for its own few roundings; `M` and `E` are kept above 1e-9 so that no product
/// underflows (smaller ones, and any overflow to ∞, leave the lane to the f64 test). The f64
/// checks this saves were about 6 % of the 8-wide closest-hit traversal.
#[inline(always)]
pub(crate) fn sure_of_t<const N: usize, L: Lanes<N>>(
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

#[cfg(test)]
mod tests {
    use super::super::simd::F4;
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
