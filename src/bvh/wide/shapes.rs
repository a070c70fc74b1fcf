//! Spheres and cones in the compiled layout: the blocks a mixed leaf holds besides its
//! triangle blocks, and their tests.
//!
//! - **spheres** ([`SphereBlock`]): four per block, centre and radius in structure-of-arrays
//!   form, tested with [`ray_sphere_roots`]'s arithmetic on four f64 lanes — the same IEEE
//!   operations in the same order (no fused multiply-add), so the same roots bit for bit. The
//!   lanes are plain `[f64; 4]` arrays written statement by statement, which the compiler
//!   turns into one AVX2 register per statement in the 8-wide traversal (compiled with AVX2)
//!   and two SSE2 registers in the 4-wide one;
//! - **cones** ([`ConeBlock`]): four per block, each run through the scalar
//!   [`Cone::intersect`] lane by lane (its linear-equation branch and height test do not map
//!   onto lanes without changing the rounding); the wide nodes do the culling.
//!
//! A leaf holding anything but triangles is a *mixed* leaf: its code names an entry of
//! [`Shapes::leaves`], which gives a range of triangle blocks, of sphere blocks and of cone
//! blocks. Triangle-only leaves keep their direct code, so triangle-only trees are traced as
//! before.
//!
//! [`ray_sphere_roots`]: crate::geometry::ray_sphere_roots

use std::ops::Range;

use crate::bvh::traverse::Counter;
use crate::geometry::{closer, Cone, PrimHit, Primitive, Ray, Shape, SpherePrim, Triangle};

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

/// What the sphere test reuses of a ray: its origin and direction in f64 and `d·d`.
pub(crate) struct SphereRay {
    o: [f64; 3],
    d: [f64; 3],
    a: f64,
}

impl SphereRay {
    #[inline(always)]
    pub fn new(ray: &Ray) -> Self {
        let d = ray.dir.as_dvec3();
        Self {
            o: ray.origin.as_dvec3().to_array(),
            d: d.to_array(),
            a: d.length_squared(),
        }
    }
}

/// [`SpherePrim::intersect`]'s choice of root on four lanes: the lanes hit within
/// `[t_min, t_max]` and their `t`. [`ray_sphere_roots`](crate::geometry::ray_sphere_roots),
/// statement for statement.
#[inline(always)]
fn sphere_block(b: &SphereBlock, r: &SphereRay, t_min: f32, t_max: f32) -> (u32, [f32; WIDTH]) {
    let fx = map(|l| r.o[0] - f64::from(b.center[0][l]));
    let fy = map(|l| r.o[1] - f64::from(b.center[1][l]));
    let fz = map(|l| r.o[2] - f64::from(b.center[2][l]));
    let [dx, dy, dz] = r.d;
    let a = r.a;
    let rad = map(|l| f64::from(b.radius[l]));
    let bb = map(|l| fx[l] * dx + fy[l] * dy + fz[l] * dz);
    let s = map(|l| bb[l] / a);
    let px = map(|l| fx[l] - dx * s[l]);
    let py = map(|l| fy[l] - dy * s[l]);
    let pz = map(|l| fz[l] - dz * s[l]);
    let rr = map(|l| rad[l] * rad[l]);
    let disc = map(|l| rr[l] - (px[l] * px[l] + py[l] * py[l] + pz[l] * pz[l]));
    let c = map(|l| (fx[l] * fx[l] + fy[l] * fy[l] + fz[l] * fz[l]) - rr[l]);
    let q = map(|l| -bb[l] - (a * disc[l]).sqrt().copysign(bb[l]));
    let mut hit = 0u32;
    let mut t = [0.0f32; WIDTH];
    for l in 0..WIDTH {
        let (lo, hi) = if q[l] == 0.0 {
            let t = (-bb[l] / a) as f32;
            (t, t)
        } else {
            let (t0, t1) = ((c[l] / q[l]) as f32, (q[l] / a) as f32);
            (t0.min(t1), t0.max(t1))
        };
        let accepts = |t: f32| t >= t_min && t <= t_max && t.is_finite();
        let ok = disc[l] >= 0.0;
        let pick = if accepts(lo) { lo } else { hi };
        t[l] = pick;
        hit |= ((ok && accepts(pick)) as u32) << l;
    }
    (hit, t)
}

/// Four f64 lanes, one statement of the lane-wise arithmetic.
#[inline(always)]
fn map<F: Fn(usize) -> f64>(f: F) -> [f64; WIDTH] {
    [f(0), f(1), f(2), f(3)]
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
pub(crate) struct Best {
    pub t: f32,
    pub prim: u32,
    pub u: f32,
    pub v: f32,
    pub at: At,
}

/// Tests the spheres and cones of a mixed leaf against `best`; the caller tests its
/// triangle blocks.
#[inline(always)]
pub(crate) fn closest_in_leaf<C: Counter>(
    shapes: &Shapes,
    leaf: &MixedLeaf,
    ray: &Ray,
    best: &mut Best,
    counter: &mut C,
) {
    let spheres = shapes.sphere_blocks(leaf);
    if !spheres.is_empty() {
        let r = SphereRay::new(ray);
        for (k, b) in spheres.iter().enumerate() {
            if C::ENABLED {
                counter.add_prim_tests(b.len() as u64);
            }
            let (mut hit, t) = sphere_block(b, &r, ray.t_min, best.t);
            while hit != 0 {
                let l = hit.trailing_zeros() as usize;
                hit &= hit - 1;
                if closer(t[l], b.prim[l], best.t, best.prim) {
                    let at = At::Sphere(leaf.spheres[0] + k as u32, l as u32);
                    *best = Best {
                        t: t[l],
                        prim: b.prim[l],
                        u: 0.0,
                        v: 0.0,
                        at,
                    };
                }
            }
        }
    }
    for (k, b) in shapes.cone_blocks(leaf).iter().enumerate() {
        if C::ENABLED {
            counter.add_prim_tests(b.len() as u64);
        }
        let clipped = Ray {
            t_max: best.t,
            ..*ray
        };
        // The distinct cones come first; the padding lanes repeat lane 0.
        for l in 0..b.len() {
            if let Some(h) = b.cones[l].intersect(&clipped) {
                if closer(h.t, b.prim[l], best.t, best.prim) {
                    let at = At::Cone(leaf.cones[0] + k as u32, l as u32);
                    *best = Best {
                        t: h.t,
                        prim: b.prim[l],
                        u: h.u,
                        v: h.v,
                        at,
                    };
                }
            }
        }
    }
}

/// Whether a sphere or cone of a mixed leaf occludes the ray.
#[inline(always)]
pub(crate) fn any_in_leaf<C: Counter>(
    shapes: &Shapes,
    leaf: &MixedLeaf,
    ray: &Ray,
    counter: &mut C,
) -> bool {
    let spheres = shapes.sphere_blocks(leaf);
    if !spheres.is_empty() {
        let r = SphereRay::new(ray);
        for b in spheres {
            if C::ENABLED {
                counter.add_prim_tests(b.len() as u64);
            }
            if sphere_block(b, &r, ray.t_min, ray.t_max).0 != 0 {
                return true;
            }
        }
    }
    for b in shapes.cone_blocks(leaf) {
        if C::ENABLED {
            counter.add_prim_tests(b.len() as u64);
        }
        for l in 0..b.len() {
            if b.cones[l].occludes(ray) {
                return true;
            }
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
    best: &Best,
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
