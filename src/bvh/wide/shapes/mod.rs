//! Spheres and cones in the compiled layout: the blocks a mixed leaf holds besides its
//! triangle blocks, and their tests.
//!
//! - **spheres** ([`SphereBlock`]): four per block, centre and radius in structure-of-arrays
//!   form;
//! - **cones** ([`ConeBlock`]): four per block, stored whole.
//!
//! Both are tested two blocks at a time on eight f32 lanes (`lanes.rs`) with the scalar
//! tests' own arithmetic — [`sphere_roots`] (the projected centre) and [`cone_root`] (the
//! origin moved to the cone's centre) — the same IEEE operations in the same order, no fused
//! multiply-add in either, so the same hits bit for bit. The lanes are plain `[f32; 8]`
//! arrays written statement by statement, which the compiler turns into one AVX2 register
//! per statement in the 8-wide traversal (compiled with AVX2) and two SSE2 registers in the
//! 4-wide one. What lies outside the f32 tests' range ([`F32_SCALE_MIN`]) goes to the scalar
//! test, which answers it in f64.
//!
//! A leaf holding anything but triangles is a *mixed* leaf: its code names an entry of
//! [`Shapes::leaves`], which gives a range of triangle blocks, of sphere blocks and of cone
//! blocks. Triangle-only leaves keep their direct code, so triangle-only trees are traced as
//! before.
//!
//! [`sphere_roots`]: crate::geometry::sphere_roots
//! [`cone_root`]: crate::geometry::cone_root
//! [`F32_SCALE_MIN`]: crate::geometry::F32_SCALE_MIN

use std::ops::Range;

#[cfg(target_arch = "x86_64")]
mod lanes;

use crate::bvh::traverse::Counter;
use crate::geometry::{
    closer, dir_in_f32_range, dot_f32, Cone, PrimHit, Primitive, Ray, Shape, SpherePrim, Triangle,
};

use super::node::{TriBlock, MIXED_BIT, WIDTH};

/// Up to four spheres, `center[axis][lane]` and `radius[lane]`, plus the caller's index of
/// each. A block of fewer than four repeats its first sphere (index included) in the lanes
/// left over, as [`TriBlock`] does. 64 bytes, 32-byte aligned.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(32))]
pub struct SphereBlock {
    /// Centres: `center[axis][lane]`.
    pub center: [[f32; WIDTH]; 3],
    /// Radii.
    pub radius: [f32; WIDTH],
    /// The caller's index per lane (padding lanes repeat lane 0's).
    pub prim: [u32; WIDTH],
}

impl SphereBlock {
    /// A block of the given spheres (1 to 4) with their indices.
    fn new(spheres: &[(SpherePrim, u32)]) -> Self {
        debug_assert!(!spheres.is_empty() && spheres.len() <= WIDTH);
        let mut b = SphereBlock {
            center: [[0.0; WIDTH]; 3],
            radius: [0.0; WIDTH],
            prim: [0; WIDTH],
        };
        for lane in 0..WIDTH {
            let (s, i) = *spheres.get(lane).unwrap_or(&spheres[0]);
            for axis in 0..3 {
                b.center[axis][lane] = s.center[axis];
            }
            b.radius[lane] = s.radius;
            b.prim[lane] = i;
        }
        b
    }

    /// The sphere in lane `lane`.
    pub fn sphere(&self, lane: usize) -> SpherePrim {
        let c = glam::Vec3::new(
            self.center[0][lane],
            self.center[1][lane],
            self.center[2][lane],
        );
        SpherePrim {
            center: c,
            radius: self.radius[lane],
        }
    }

    /// Distinct spheres in the block.
    pub fn len(&self) -> usize {
        distinct(&self.prim)
    }

    /// Always false: a block holds at least one sphere.
    pub fn is_empty(&self) -> bool {
        false
    }
}

/// Up to four cones with the caller's index of each (padding lanes repeat lane 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConeBlock {
    /// The cones.
    pub cones: [Cone; WIDTH],
    /// The caller's index per lane (padding lanes repeat lane 0's).
    pub prim: [u32; WIDTH],
}

impl ConeBlock {
    fn new(cones: &[(Cone, u32)]) -> Self {
        debug_assert!(!cones.is_empty() && cones.len() <= WIDTH);
        let at = |lane: usize| *cones.get(lane).unwrap_or(&cones[0]);
        ConeBlock {
            cones: std::array::from_fn(|l| at(l).0),
            prim: std::array::from_fn(|l| at(l).1),
        }
    }

    /// Distinct cones in the block.
    pub fn len(&self) -> usize {
        distinct(&self.prim)
    }

    /// Always false: a block holds at least one cone.
    pub fn is_empty(&self) -> bool {
        false
    }
}

fn distinct(prim: &[u32; WIDTH]) -> usize {
    1 + prim[1..].iter().filter(|&&p| p != prim[0]).count()
}

/// The blocks of one mixed leaf: `[start, end)` of each kind's block array.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub(crate) struct MixedLeaf {
    pub tris: [u32; 2],
    pub spheres: [u32; 2],
    pub cones: [u32; 2],
}

impl MixedLeaf {
    #[inline(always)]
    pub fn tri_blocks(&self) -> Range<usize> {
        self.tris[0] as usize..self.tris[1] as usize
    }
}

/// The non-triangle part of a compiled tree: sphere and cone blocks and the mixed leaves
/// naming them. All empty for a triangle-only tree.
#[derive(Clone, Debug, PartialEq, Default)]
pub(crate) struct Shapes {
    pub spheres: Vec<SphereBlock>,
    pub cones: Vec<ConeBlock>,
    pub leaves: Vec<MixedLeaf>,
}

impl Shapes {
    /// Primitives in a mixed leaf (distinct lanes of all its blocks), given the triangle blocks.
    pub fn leaf_len(&self, code: u32, tri_blocks: &[TriBlock]) -> usize {
        let leaf = &self.leaves[(code & (MIXED_BIT - 1)) as usize];
        let r = |x: [u32; 2]| x[0] as usize..x[1] as usize;
        tri_blocks[leaf.tri_blocks()]
            .iter()
            .map(TriBlock::len)
            .sum::<usize>()
            + self.spheres[r(leaf.spheres)]
                .iter()
                .map(SphereBlock::len)
                .sum::<usize>()
            + self.cones[r(leaf.cones)]
                .iter()
                .map(ConeBlock::len)
                .sum::<usize>()
    }

    /// The mixed leaf a code names.
    #[inline(always)]
    pub fn leaf(&self, code: u32) -> &MixedLeaf {
        let i = (code & (MIXED_BIT - 1)) as usize;
        debug_assert!(i < self.leaves.len());
        // SAFETY: every mixed-leaf code of a tree indexes its `leaves` (the compiler writes
        // only those, see `Tree`).
        unsafe { self.leaves.get_unchecked(i) }
    }

    #[inline(always)]
    fn sphere_blocks(&self, leaf: &MixedLeaf) -> &[SphereBlock] {
        debug_assert!(leaf.spheres[1] as usize <= self.spheres.len());
        // SAFETY: the compiler writes ranges within the arrays (see `Tree`).
        unsafe {
            self.spheres
                .get_unchecked(leaf.spheres[0] as usize..leaf.spheres[1] as usize)
        }
    }

    #[inline(always)]
    fn cone_blocks(&self, leaf: &MixedLeaf) -> &[ConeBlock] {
        debug_assert!(leaf.cones[1] as usize <= self.cones.len());
        // SAFETY: as in `sphere_blocks`.
        unsafe {
            self.cones
                .get_unchecked(leaf.cones[0] as usize..leaf.cones[1] as usize)
        }
    }
}

/// The leaf over the shapes `indices` of `prims` grouped by kind: its triangles into
/// triangle blocks, spheres and cones into their own, each kind in the leaf's order. A leaf of
/// triangles only gets a direct code. Returns the leaf's code.
pub(crate) fn emit_leaf(
    prims: &[Shape],
    indices: &[u32],
    blocks: &mut Vec<TriBlock>,
    shapes: &mut Shapes,
) -> u32 {
    let mut tris: Vec<Triangle> = Vec::new();
    let mut tri_ix: Vec<u32> = Vec::new();
    let mut spheres: Vec<(SpherePrim, u32)> = Vec::new();
    let mut cones: Vec<(Cone, u32)> = Vec::new();
    for &i in indices {
        match prims[i as usize] {
            Shape::Triangle(t) => {
                tris.push(t);
                tri_ix.push(i);
            }
            Shape::Sphere(s) => spheres.push((s, i)),
            Shape::Cone(c) => cones.push((c, i)),
        }
    }
    let local: Vec<u32> = (0..tris.len() as u32).collect();
    let first = blocks.len();
    for chunk in local.chunks(WIDTH) {
        let mut b = TriBlock::new(&tris, chunk);
        // Back from the leaf's own list to the caller's indices.
        b.prim = b.prim.map(|k| tri_ix[k as usize]);
        blocks.push(b);
    }
    if spheres.is_empty() && cones.is_empty() {
        return super::node::leaf_code(first, blocks.len() - first);
    }
    let s0 = shapes.spheres.len();
    shapes
        .spheres
        .extend(spheres.chunks(WIDTH).map(SphereBlock::new));
    let c0 = shapes.cones.len();
    shapes.cones.extend(cones.chunks(WIDTH).map(ConeBlock::new));
    let leaf = MixedLeaf {
        tris: [first as u32, blocks.len() as u32],
        spheres: [s0 as u32, shapes.spheres.len() as u32],
        cones: [c0 as u32, shapes.cones.len() as u32],
    };
    let index = shapes.leaves.len();
    // An index past `MIXED_BIT` would spill into the flag bits: `WideBvh::compile_as`
    // refuses a tree with that many mixed leaves before any code is read.
    shapes.leaves.push(leaf);
    super::node::LEAF_BIT | MIXED_BIT | (index as u32 & (MIXED_BIT - 1))
}

/// The kind of primitive a best hit so far is, with its block and lane, for the normal.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum At {
    /// A triangle block and lane.
    Tri(u32, u32),
    /// A sphere block and lane.
    Sphere(u32, u32),
    /// A cone block and lane.
    Cone(u32, u32),
}

/// The best hit so far, by `(t, primitive index)` as [`closer`] orders them.
pub(crate) struct ClosestLaneSoFar {
    pub t: f32,
    pub prim: u32,
    pub u: f32,
    pub v: f32,
    pub at: At,
}

impl ClosestLaneSoFar {
    /// No hit yet, up to `t_max`.
    #[inline(always)]
    pub(crate) fn none(t_max: f32) -> Self {
        Self {
            t: t_max,
            prim: u32::MAX,
            u: 0.0,
            v: 0.0,
            at: At::Tri(0, 0),
        }
    }
}

/// Tests the spheres and cones of a mixed leaf against `best`; the caller tests its
/// triangle blocks. With AVX2, two blocks at a time on eight f32 lanes (`lanes.rs`), where
/// the lanes whose primitive is outside the f32 range go to the primitive's own test (which
/// then runs in f64); without AVX2, or for a ray whose direction is outside the range, every
/// lane is the primitive's own test. Either way every hit is the generic tree's.
#[inline(always)]
pub(crate) fn closest_in_leaf<C: Counter>(
    shapes: &Shapes,
    leaf: &MixedLeaf,
    ray: &Ray,
    best: &mut ClosestLaneSoFar,
    counter: &mut C,
) {
    let spheres = shapes.sphere_blocks(leaf);
    let cones = shapes.cone_blocks(leaf);
    if spheres.is_empty() && cones.is_empty() {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    {
        let a = dot_f32(ray.dir, ray.dir);
        if dir_in_f32_range(a) && std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (detected just above; the detection is cached).
            unsafe { lanes::closest(spheres, cones, leaf, ray, 1.0 / a, best, counter) };
            return;
        }
    }
    closest_scalar(spheres, cones, leaf, ray, best, counter);
}

/// Whether a sphere or cone of a mixed leaf occludes the ray: [`closest_in_leaf`]'s tests
/// over the ray's whole interval.
#[inline(always)]
pub(crate) fn any_in_leaf<C: Counter>(
    shapes: &Shapes,
    leaf: &MixedLeaf,
    ray: &Ray,
    counter: &mut C,
) -> bool {
    let spheres = shapes.sphere_blocks(leaf);
    let cones = shapes.cone_blocks(leaf);
    if spheres.is_empty() && cones.is_empty() {
        return false;
    }
    #[cfg(target_arch = "x86_64")]
    {
        let a = dot_f32(ray.dir, ray.dir);
        if dir_in_f32_range(a) && std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (detected just above; the detection is cached).
            return unsafe { lanes::any(spheres, cones, ray, 1.0 / a, counter) };
        }
    }
    any_scalar(spheres, cones, ray, counter)
}

/// Blocks `k` and `k + 1` of `blocks` and the lanes that count: all eight, or the first
/// four when `k` is the last block (its copy fills the upper lanes).
#[inline(always)]
fn pair<B>(blocks: &[B], k: usize) -> (&B, &B, u32) {
    let b0 = &blocks[k];
    match blocks.get(k + 1) {
        Some(b1) => (b0, b1, 0xff),
        None => (b0, b0, 0x0f),
    }
}

/// Primitive tests of a block pair (the distinct lanes of the blocks that count).
#[inline(always)]
fn pair_len(len0: usize, len1: usize, valid: u32) -> u64 {
    (len0 + if valid == 0xff { len1 } else { 0 }) as u64
}

/// `prim`'s own test against `best`, over `[t_min, best.t]`.
#[inline(always)]
fn scalar_closest<P: Primitive>(p: &P, prim: u32, at: At, ray: &Ray, best: &mut ClosestLaneSoFar) {
    let clipped = Ray {
        t_max: best.t,
        ..*ray
    };
    if let Some(h) = p.intersect(&clipped) {
        if closer(h.t, prim, best.t, best.prim) {
            *best = ClosestLaneSoFar {
                t: h.t,
                prim,
                u: if matches!(at, At::Sphere(..)) {
                    0.0
                } else {
                    h.u
                },
                v: h.v,
                at,
            };
        }
    }
}

/// [`closest_in_leaf`] without AVX2 or for a ray outside the f32 range: the primitives'
/// own tests.
fn closest_scalar<C: Counter>(
    spheres: &[SphereBlock],
    cones: &[ConeBlock],
    leaf: &MixedLeaf,
    ray: &Ray,
    best: &mut ClosestLaneSoFar,
    counter: &mut C,
) {
    for (k, b) in spheres.iter().enumerate() {
        counter.add_prim_tests(b.len() as u64);
        for l in 0..b.len() {
            let at = At::Sphere(leaf.spheres[0] + k as u32, l as u32);
            scalar_closest(&b.sphere(l), b.prim[l], at, ray, best);
        }
    }
    for (k, b) in cones.iter().enumerate() {
        counter.add_prim_tests(b.len() as u64);
        for l in 0..b.len() {
            let at = At::Cone(leaf.cones[0] + k as u32, l as u32);
            scalar_closest(&b.cones[l], b.prim[l], at, ray, best);
        }
    }
}

/// [`any_in_leaf`] without AVX2 or for a ray outside the f32 range.
fn any_scalar<C: Counter>(
    spheres: &[SphereBlock],
    cones: &[ConeBlock],
    ray: &Ray,
    counter: &mut C,
) -> bool {
    for b in spheres {
        counter.add_prim_tests(b.len() as u64);
        if (0..b.len()).any(|l| b.sphere(l).occludes(ray)) {
            return true;
        }
    }
    for b in cones {
        counter.add_prim_tests(b.len() as u64);
        if (0..b.len()).any(|l| b.cones[l].occludes(ray)) {
            return true;
        }
    }
    false
}

/// The final hit's `u`, `v` and normal, as the primitive's own `intersect` and `normal` give
/// them.
pub(crate) fn finish(
    shapes: &Shapes,
    tri_blocks: &[TriBlock],
    ray: &Ray,
    best: &ClosestLaneSoFar,
) -> (f32, f32, glam::Vec3) {
    let hit = PrimHit {
        t: best.t,
        u: best.u,
        v: best.v,
    };
    match best.at {
        At::Tri(b, l) => {
            let tri = tri_blocks[b as usize].triangle(l as usize);
            (best.u, best.v, tri.scaled_normal().normalize_or_zero())
        }
        At::Sphere(b, l) => {
            let s = shapes.spheres[b as usize].sphere(l as usize);
            let n = s.normal(ray, &hit);
            (n.z, 0.0, n)
        }
        At::Cone(b, l) => {
            let c = &shapes.cones[b as usize].cones[l as usize];
            (best.u, best.v, c.normal(ray, &hit))
        }
    }
}
