//! Two-level hierarchies: meshes built once, placed many times.
//!
//! A scene that repeats itself — a forest of one tree, an engine of one bolt — is a few
//! meshes and many *instances* of them, each a mesh and an affine transform. A
//! [`TwoLevelBvh`] holds one bottom-level tree ([`Blas`]) per mesh, in the mesh's own
//! coordinates, and a top-level tree (TLAS: a [`Bvh<Aabb>`] from any [`BuilderKind`]) over the
//! instances' world boxes. A ray descends the TLAS in world space; at an instance it is carried
//! into the mesh's coordinates by the inverse transform and the BLAS answers. Memory grows
//! with the unique geometry plus a few dozen bytes per instance, not with the placed
//! triangles.
//!
//! # What the answers mean
//!
//! - `t` is in world units: an affine map carries `o + t·d` to `o' + t·d'` with the same
//!   `t`, so the local hit's `t` is the world one (up to the rounding below).
//! - [`Hit::prim`] indexes the *flattened* scene — instance order, then the mesh's own
//!   primitive order ([`TwoLevelBvh::flat_index`], [`TwoLevelBvh::locate`]) — so ids and ties
//!   (equal `t` → lower index) mean what they mean for the flattened triangles.
//! - The normal is the flattened triangle's: the local normal times the cofactor matrix
//!   `det(A)·A⁻ᵀ` of the transform's linear part `A`, normalised, so a mirrored instance
//!   (negative determinant) flips it as it flips the triangle's winding.
//!
//! # The rounding bound
//!
//! Brute force over the flattened scene intersects the world ray `(o, d)` with the
//! triangles `fl(A·v + b)`; the two-level traversal intersects the local ray
//! `o' = fl(A⁻¹·o + c)`, `d' = fl(A⁻¹·d)` (`c = −A⁻¹b`; `A⁻¹` and `c` computed in f64 and
//! rounded once) with the triangles `v`. Mapped by the exact transform, the second is the
//! exact test of the ray `(A·o' + b, A·d')` against the exact triangles `A·v + b`. So the two
//! configurations differ, per world component, by at most
//!
//! - the vertices' rounding: `fl(A·v + b)` is a 4-term sum, `γ(4)·(|A|·|v| + |b|)`;
//! - the origin's: `|o' − (A⁻¹o + c)| ≤ γ(5)·(|A⁻¹|·|o| + |c|)` (4-term sum plus the one
//!   rounding of `A⁻¹` and `c`), carried back by `|A|`;
//! - the direction's, at distance `t`: `t·|A|·γ(4)|A⁻¹|·|d|`;
//!
//! plus each side's own triangle test, whose `t` is good to a few ulps of the distances
//! involved (`γ(7)` of `|o'| + t|d'|` locally, carried back by `|A|`). With `a = ‖|A|‖∞`,
//! `a' = ‖|A⁻¹|‖∞` (largest row sums), `V` the largest local coordinate and `γ = γ(16)`
//! covering every term above with room, the world positions of the two tests' hit points
//! on the same surface differ by at most
//!
//! ```text
//! δ(t) = √3 · γ · (a·V + |b|∞ + a·|c|∞ + a·a'·(|o|∞ + t·|d|∞))
//! ```
//!
//! ([`TwoLevelBvh::rounding_bound`]). Two consequences, both tested against brute force
//! (`tests/instance.rs`): the hit ids agree except where the two hits lie within `δ` of each
//! other (a shared edge, two faces closer than `δ`), or where the nearer hit lies within `δ`
//! of its triangle's boundary (a grazing ray); and the TLAS boxes, padded by `δ`
//! (the ray-dependent part per ray and node), never cull an instance the local test hits.
//!
//! Inside an instance nothing changes: the local ray meets the mesh's own shared edges
//! exactly as a world ray meets a flat mesh's (the watertight test), so nothing leaks
//! between the triangles of one instance. Shadow rays start from
//! [`TwoLevelBvh::hit_point`], whose error bound includes the trip back into the
//! instance, so they never hit their own surface at any scale.
//!
//! # Saving and loading
//!
//! A `TwoLevelBvh<WideBlas>` is kept between runs with [`TwoLevelBvh::write_with`] and
//! [`TwoLevelBvh::read_for`] (also `write_to`, `read_from`, `read_with_provenance`), in
//! layout 3 of `docs/bvh-format.md`: the instance table, then the TLAS and each BLAS as
//! complete files of their own layouts. Loading checks every part, every placement (through
//! the build's own code, which recomputes everything derived) and that every TLAS box
//! contains the instances below it; [`TwoLevelBvh::read_for`] also checks the meshes and the
//! placements against the file's hashes ([`TwoLevelProvenance`], [`two_level_scene_hash`]).
//! A loaded tree is `==` the saved one and answers bit for bit as it does.

mod blas;
mod check;
mod io;
mod traverse;

pub use blas::{Blas, MeshBlas, WideBlas};
pub use io::{two_level_scene_hash, TwoLevelProvenance};

use std::fmt;

use glam::{Affine3A, DAffine3, Mat3A, Vec3};

use super::build::{BuildError, BuildParams, BuilderKind};
use super::volume::Aabb;
use super::Bvh;
use crate::geometry::float::gamma;
use crate::geometry::{Hit, PrimHit, Primitive, Ray};

/// One placement of a mesh: which BLAS, and the transform from its coordinates to the world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Instance {
    /// Index of the BLAS in [`TwoLevelBvh::blases`].
    pub blas: u32,
    /// Mesh coordinates → world.
    pub transform: Affine3A,
}

/// Why a two-level tree could not be built.
#[derive(Clone, Debug, PartialEq)]
pub enum InstanceError {
    /// An instance names a BLAS that does not exist.
    BlasOutOfRange {
        /// The instance.
        instance: usize,
        /// The BLAS it names.
        blas: u32,
        /// BLASes given.
        blases: usize,
    },
    /// An instance's transform has a NaN or infinite entry, or one of its f64 inverse is not
    /// finite in f32.
    NonFiniteTransform {
        /// The instance.
        instance: usize,
    },
    /// An instance's transform is singular (its determinant is zero in f64).
    SingularTransform {
        /// The instance.
        instance: usize,
    },
    /// The flattened scene has more primitives than a `u32` id can name.
    TooManyPrimitives(u64),
    /// The TLAS build failed.
    Build(BuildError),
}

impl fmt::Display for InstanceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            InstanceError::BlasOutOfRange {
                instance,
                blas,
                blases,
            } => write!(f, "instance {instance} names BLAS {blas} of {blases}"),
            InstanceError::NonFiniteTransform { instance } => {
                write!(
                    f,
                    "instance {instance}: the transform (or its inverse) is not finite"
                )
            }
            InstanceError::SingularTransform { instance } => {
                write!(f, "instance {instance}: the transform is singular")
            }
            InstanceError::TooManyPrimitives(n) => write!(
                f,
                "{n} primitives in the flattened scene: ids are u32, at most {}",
                u32::MAX - 1
            ),
            InstanceError::Build(e) => write!(f, "top-level tree: {e}"),
        }
    }
}

impl std::error::Error for InstanceError {}

impl From<BuildError> for InstanceError {
    fn from(e: BuildError) -> Self {
        InstanceError::Build(e)
    }
}

/// What the traversal keeps of one instance.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Placed {
    pub blas: u32,
    pub transform: Affine3A,
    /// World → mesh coordinates, computed in f64 and rounded once.
    pub inverse: Affine3A,
    /// The normal matrix: the cofactor matrix `det(A)·A⁻ᵀ` (scaled by `1/|det|`, which
    /// the normalisation removes), so mirrored instances flip normals with their winding.
    pub normal: Mat3A,
    /// The first flat id of the instance's primitives.
    pub first: u32,
    /// `γ·(a·V + |b|∞ + a·|c|∞)` of the rounding bound.
    pub fixed: f32,
    /// `γ·a·a'` of the rounding bound.
    pub relative: f32,
    /// The world box, padded by `√3·fixed`.
    pub world: Aabb,
}

/// A two-level BVH over instances of meshes (see the [module documentation](self)).
#[derive(Clone, Debug, PartialEq)]
pub struct TwoLevelBvh<B = WideBlas> {
    blases: Vec<B>,
    placed: Vec<Placed>,
    tlas: Bvh<Aabb>,
    /// Per TLAS node: the largest `relative` below it.
    node_relative: Vec<f32>,
    flat_len: u32,
}

/// The common factor of the rounding bound: `γ(16)`.
const GAMMA: f32 = gamma(16);
/// `√3`, from the per-component bound to a distance.
const SQRT3: f32 = 1.732_050_8;

/// An instance's world box as a TLAS primitive (the builders need only its box).
struct WorldBox(Aabb);

impl Primitive for WorldBox {
    fn bounds(&self) -> Aabb {
        self.0
    }
    fn centroid(&self) -> Vec3 {
        self.0.center()
    }
    fn support(&self, dir: Vec3) -> f32 {
        corners(&self.0)
            .map(|p| p.dot(dir))
            .fold(f32::NEG_INFINITY, f32::max)
    }
    fn farthest_distance(&self, from: Vec3) -> f32 {
        corners(&self.0)
            .map(|p| crate::geometry::float::distance_upper(p, from))
            .fold(0.0, f32::max)
    }
    fn sample_points(&self, out: &mut Vec<Vec3>) {
        out.extend(corners(&self.0));
    }
    fn intersect(&self, ray: &Ray) -> Option<PrimHit> {
        let i = self.0.slab_interval(ray, ray.t_max)?;
        Some(PrimHit {
            t: i.near,
            u: 0.0,
            v: 0.0,
        })
    }
    fn normal(&self, _: &Ray, _: &PrimHit) -> Vec3 {
        Vec3::Z
    }
}

/// The eight corners of a box.
fn corners(b: &Aabb) -> impl Iterator<Item = Vec3> + '_ {
    (0..8).map(move |k| {
        Vec3::new(
            if k & 1 == 0 { b.min.x } else { b.max.x },
            if k & 2 == 0 { b.min.y } else { b.max.y },
            if k & 4 == 0 { b.min.z } else { b.max.z },
        )
    })
}

/// `‖|M|‖∞`: the largest row sum of absolute values.
fn row_norm(m: Mat3A) -> f32 {
    let t = m.transpose();
    [t.x_axis, t.y_axis, t.z_axis]
        .iter()
        .map(|r| r.abs().element_sum())
        .fold(0.0, f32::max)
}

impl<B: Blas> TwoLevelBvh<B> {
    /// Builds the TLAS over the instances' world boxes with `builder` and `params`. The
    /// instances' order is the flattened scene's: instance 0's primitives get ids
    /// `0..blases[i₀].len()`, and so on. Fails naming the instance on a BLAS index out of
    /// range or a non-finite or singular transform.
    pub fn build(
        blases: Vec<B>,
        instances: &[Instance],
        builder: BuilderKind,
        params: &BuildParams,
    ) -> Result<Self, InstanceError> {
        let (placed, flat_len) = place_all(&blases, instances)?;
        let boxes: Vec<WorldBox> = placed.iter().map(|p| WorldBox(p.world)).collect();
        let tlas = Bvh::<Aabb>::build(&boxes, builder, params)?;
        Ok(Self::assemble(blases, placed, tlas, flat_len))
    }

    /// The tree of placed instances and a TLAS over their world boxes (its primitive `i`
    /// instance `i`): the per-node part of the rounding bound, the largest `relative` below
    /// each node, computed bottom-up. A build and a load both end here, so a loaded tree is
    /// the built one field for field.
    fn assemble(blases: Vec<B>, placed: Vec<Placed>, tlas: Bvh<Aabb>, flat_len: u32) -> Self {
        let mut node_relative = vec![0.0f32; tlas.nodes().len()];
        for &n in post_order(&tlas).iter() {
            let node = &tlas.nodes()[n];
            node_relative[n] = if node.is_leaf {
                tlas.leaf_prims(node)
                    .iter()
                    .map(|&i| placed[i as usize].relative)
                    .fold(0.0, f32::max)
            } else {
                node.range().map(|c| node_relative[c]).fold(0.0, f32::max)
            };
        }
        Self {
            blases,
            placed,
            tlas,
            node_relative,
            flat_len,
        }
    }

    /// The BLASes, in the order instances name them.
    pub fn blases(&self) -> &[B] {
        &self.blases
    }

    /// The instances, in flattened order.
    pub fn instances(&self) -> impl ExactSizeIterator<Item = Instance> + '_ {
        self.placed.iter().map(|p| Instance {
            blas: p.blas,
            transform: p.transform,
        })
    }

    /// Instances placed.
    pub fn instance_count(&self) -> usize {
        self.placed.len()
    }

    /// The top-level tree (its primitive `i` is instance `i`).
    pub fn tlas(&self) -> &Bvh<Aabb> {
        &self.tlas
    }

    /// Primitives of the flattened scene: the sum over instances of their mesh's.
    pub fn flat_len(&self) -> usize {
        self.flat_len as usize
    }

    /// Primitives of the meshes themselves, each counted once.
    pub fn unique_len(&self) -> usize {
        self.blases.iter().map(Blas::len).sum()
    }

    /// The flat id of primitive `local` of instance `instance`.
    pub fn flat_index(&self, instance: usize, local: u32) -> u32 {
        self.placed[instance].first + local
    }

    /// The instance and the mesh's own index of flat id `prim`, or `None` past the end.
    pub fn locate(&self, prim: u32) -> Option<(usize, u32)> {
        if prim >= self.flat_len {
            return None;
        }
        // The last instance starting at or before `prim` (empty meshes share a start).
        let i = self.placed.partition_point(|p| p.first <= prim) - 1;
        let i = (0..=i).rev().find(|&j| {
            let p = &self.placed[j];
            prim < p.first + self.blases[p.blas as usize].len() as u32
        })?;
        Some((i, prim - self.placed[i].first))
    }

    /// Bytes of the top level: the TLAS and the per-instance data.
    pub fn tlas_bytes(&self) -> usize {
        self.tlas.memory_bytes()
            + std::mem::size_of_val(self.placed.as_slice())
            + std::mem::size_of_val(self.node_relative.as_slice())
    }

    /// Bytes of the bottom level: every BLAS once ([`Blas::memory_bytes`]).
    pub fn blas_bytes(&self) -> usize {
        self.blases.iter().map(Blas::memory_bytes).sum()
    }

    /// The world box of instance `instance` (padded by its rounding bound's fixed part).
    pub fn world_bounds(&self, instance: usize) -> Aabb {
        self.placed[instance].world
    }

    /// The rounding bound `δ(t)` of instance `instance` for `ray` at distance `t` (see the
    /// [module documentation](self)): how far, in world units, the two-level test's hit
    /// point may lie from brute force's over the flattened triangles, on the same surface.
    pub fn rounding_bound(&self, instance: usize, ray: &Ray, t: f32) -> f32 {
        let p = &self.placed[instance];
        let reach = ray.origin.abs().max_element() + t.abs() * ray.dir.abs().max_element();
        SQRT3 * (p.fixed + p.relative * reach)
    }
}

/// Every instance placed in order ([`place`]), and the flattened primitive count; fails
/// naming the instance on a BLAS index out of range, a transform that cannot be placed, or a
/// flattened count past what a `u32` id can name.
fn place_all<B: Blas>(
    blases: &[B],
    instances: &[Instance],
) -> Result<(Vec<Placed>, u32), InstanceError> {
    let mut placed = Vec::with_capacity(instances.len());
    let mut first: u64 = 0;
    for (i, inst) in instances.iter().enumerate() {
        let Some(blas) = blases.get(inst.blas as usize) else {
            return Err(InstanceError::BlasOutOfRange {
                instance: i,
                blas: inst.blas,
                blases: blases.len(),
            });
        };
        let p = place(inst, blas, first as u32, i)?;
        first += blas.len() as u64;
        if first >= u32::MAX as u64 {
            return Err(InstanceError::TooManyPrimitives(first));
        }
        placed.push(p);
    }
    Ok((placed, first as u32))
}

/// The TLAS's nodes children before parents (a pre-order from the root, reversed); only the
/// nodes reached from the root.
fn post_order(tlas: &Bvh<Aabb>) -> Vec<usize> {
    let mut order = Vec::with_capacity(tlas.nodes().len());
    let mut stack = if tlas.nodes().is_empty() {
        vec![]
    } else {
        vec![0usize]
    };
    while let Some(n) = stack.pop() {
        order.push(n);
        let node = &tlas.nodes()[n];
        if !node.is_leaf {
            stack.extend(node.range());
        }
    }
    order.reverse();
    order
}

/// The traversal's data of one instance.
fn place<B: Blas>(
    inst: &Instance,
    blas: &B,
    first: u32,
    i: usize,
) -> Result<Placed, InstanceError> {
    let m = inst.transform;
    let finite = m.matrix3.is_finite() && m.translation.is_finite();
    if !finite {
        return Err(InstanceError::NonFiniteTransform { instance: i });
    }
    let md = DAffine3::from_mat3_translation(
        glam::DMat3::from_cols(
            m.matrix3.x_axis.as_dvec3(),
            m.matrix3.y_axis.as_dvec3(),
            m.matrix3.z_axis.as_dvec3(),
        ),
        m.translation.as_dvec3(),
    );
    let det = md.matrix3.determinant();
    if det == 0.0 || !det.is_finite() {
        return Err(InstanceError::SingularTransform { instance: i });
    }
    let invd = md.inverse();
    let inverse =
        Affine3A::from_mat3_translation(invd.matrix3.as_mat3(), invd.translation.as_vec3());
    // The cofactor matrix over |det|: sign(det)·A⁻ᵀ.
    let normal = Mat3A::from(invd.matrix3.transpose().as_mat3()) * (det.signum() as f32);
    if !(inverse.matrix3.is_finite() && inverse.translation.is_finite() && normal.is_finite()) {
        return Err(InstanceError::NonFiniteTransform { instance: i });
    }
    let local = blas.bounds();
    let a = row_norm(m.matrix3);
    let a_inv = row_norm(inverse.matrix3);
    let v = if local.is_empty() {
        0.0
    } else {
        local.min.abs().max(local.max.abs()).max_element()
    };
    let b = m.translation.abs().max_element();
    let c = inverse.translation.abs().max_element();
    let fixed = GAMMA * (a * v + b + a * c);
    let relative = GAMMA * a * a_inv;
    let world = if local.is_empty() {
        Aabb::EMPTY
    } else {
        world_box(&md, &local, SQRT3 * fixed)
    };
    if !world.is_empty() && !world.is_finite() {
        return Err(InstanceError::NonFiniteTransform { instance: i });
    }
    Ok(Placed {
        blas: inst.blas,
        transform: m,
        inverse,
        normal,
        first,
        fixed,
        relative,
        world,
    })
}

/// The box of the transformed corners (in f64, rounded outward), grown by `pad`.
fn world_box(md: &DAffine3, local: &Aabb, pad: f32) -> Aabb {
    let mut lo = glam::DVec3::INFINITY;
    let mut hi = glam::DVec3::NEG_INFINITY;
    for p in corners(local) {
        let w = md.transform_point3(p.as_dvec3());
        lo = lo.min(w);
        hi = hi.max(w);
    }
    let down = |x: f64| {
        let y = x as f32;
        if (y as f64) > x {
            y.next_down()
        } else {
            y
        }
    };
    let up = crate::geometry::float::f64_upper;
    Aabb::new(
        Vec3::new(down(lo.x), down(lo.y), down(lo.z)) - Vec3::splat(pad),
        Vec3::new(up(hi.x), up(hi.y), up(hi.z)) + Vec3::splat(pad),
    )
}

impl<B: Blas> TwoLevelBvh<B> {
    /// The ray carried into instance `p`'s coordinates, and the power of two `s` its
    /// direction was divided by to bring its largest component into `[1, 2)`: the local
    /// `t` is the world `t` times `s`, exactly (a power-of-two scaling changes no
    /// rounding in the triangle and box tests). Without it a strongly scaled instance hands
    /// its BLAS a direction of length `1/scale`, and the watertight test's bound on the
    /// rounding of `t` — which grows with `1/|d|`, as pbrt-v4's does — rejects true hits (a
    /// 1000× instance lost interior hits in `tests/instance.rs` before this).
    #[inline]
    pub(crate) fn local_ray(p: &Placed, ray: &Ray, t_max: f32) -> (Ray, f32) {
        let dir = p.inverse.transform_vector3(ray.dir);
        let m = dir.abs().max_element();
        let s = if m > 0.0 && m.is_finite() {
            let e = (m.to_bits() >> 23) as i32 - 127;
            f32::from_bits(((e.clamp(-126, 127) + 127) as u32) << 23)
        } else {
            1.0
        };
        let local = Ray::with_interval(
            p.inverse.transform_point3(ray.origin),
            dir / s,
            ray.t_min * s,
            t_max * s,
        );
        (local, s)
    }

    /// A local hit as the world hit: the flat id and the world normal.
    #[inline]
    pub(crate) fn world_hit(p: &Placed, hit: Hit, s: f32) -> Hit {
        Hit {
            t: hit.t / s,
            prim: p.first + hit.prim,
            normal: (p.normal * glam::Vec3A::from(hit.normal))
                .normalize_or_zero()
                .into(),
            ..hit
        }
    }
}
