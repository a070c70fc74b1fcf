//! Bottom-level trees: what an instance places, behind one trait.

use crate::bvh::build::{BuildError, BuildParams, BuilderKind};
use crate::bvh::traverse::{Counter, Ordered, Traversal};
use crate::bvh::volume::{Aabb, BoundingVolume};
use crate::bvh::wide::{WideBvh, WideParams};
use crate::bvh::Bvh;
use crate::geometry::{Hit, PrimHit, Primitive, Ray, Triangle};

/// A bottom-level tree (BLAS): one mesh's own tree, in the mesh's own coordinates, that the
/// two-level traversal queries with rays carried into them. Hits name the mesh's own
/// primitive indices `0..len()`.
///
/// Implemented by [`WideBlas`] (the default for triangles) and [`MeshBlas`] (any
/// [`Bvh<V>`] over any primitive); a user's own tree can implement it too: the two-level
/// traversal relies only on the hits being the closest in the ray's range (ties to the lower
/// index) and on every primitive lying inside [`Blas::bounds`].
pub trait Blas: Sync {
    /// The closest hit within the ray's range, its `prim` the mesh's own index.
    fn closest_hit(&self, ray: &Ray) -> Option<Hit>;
    /// Whether anything is hit within the ray's range.
    fn any_hit(&self, ray: &Ray) -> bool;
    /// [`Blas::closest_hit`], telling `counter` what the tree tested. The default counts
    /// nothing (a user's tree without counters).
    fn closest_hit_with<C: Counter>(&self, ray: &Ray, counter: &mut C) -> Option<Hit> {
        let _ = counter;
        self.closest_hit(ray)
    }
    /// [`Blas::any_hit`], telling `counter` what the tree tested. The default counts nothing.
    fn any_hit_with<C: Counter>(&self, ray: &Ray, counter: &mut C) -> bool {
        let _ = counter;
        self.any_hit(ray)
    }
    /// Primitives in the mesh.
    fn len(&self) -> usize;
    /// True for a mesh of no primitives.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// A box enclosing every primitive, in the mesh's coordinates.
    fn bounds(&self) -> Aabb;
    /// The point of a hit this tree reported for `ray`, and a bound on its rounding error
    /// per component ([`Primitive::hit_point`]), in the mesh's coordinates. The default
    /// evaluates the ray, as [`Primitive::hit_point`]'s default does.
    fn hit_point(&self, ray: &Ray, hit: &Hit) -> (glam::Vec3, glam::Vec3) {
        let along = ray.dir * hit.t;
        let error = (ray.origin.abs() + along.abs()) * crate::geometry::float::gamma(6);
        (ray.origin + along, error)
    }
    /// Bytes of the tree and whatever copies of the primitives it holds.
    fn memory_bytes(&self) -> usize;
}

/// The default BLAS for a triangle mesh: a [`WideBvh`] (which holds its own copies of the
/// triangles) and, per triangle, where its copy is, so that hit points come from the
/// triangle's barycentrics as they do in a flat scene (4 bytes per triangle).
#[derive(Clone, Debug, PartialEq)]
pub struct WideBlas {
    tree: WideBvh,
    /// Per triangle: `block · 4 + lane` of its copy.
    slot: Vec<u32>,
    bounds: Aabb,
}

impl WideBlas {
    /// Builds the wide tree over `tris` with [`WideBvh::new`] and
    /// [`WideParams::fast_build`] over `params`.
    pub fn build(tris: &[Triangle], params: &BuildParams) -> Result<Self, BuildError> {
        let tree = WideBvh::new(tris, &WideParams::fast_build().with_build_params(*params))?;
        Ok(Self::from_wide(tree).expect("a tree built over triangles holds only triangles"))
    }

    /// Wraps a wide tree already built over triangles, or `None` for a tree holding
    /// spheres or cones ([`WideBvh::triangles_only`]), which this BLAS cannot name.
    pub fn from_wide(tree: WideBvh) -> Option<Self> {
        if !tree.triangles_only() {
            return None;
        }
        let mut slot = vec![0u32; tree.prim_count()];
        let mut bounds = Aabb::EMPTY;
        for (b, block) in tree.blocks().iter().enumerate() {
            for (lane, &p) in block.prim.iter().enumerate() {
                slot[p as usize] = (b * 4 + lane) as u32;
                bounds = bounds.union(block.triangle(lane).bounds());
            }
        }
        Some(Self { tree, slot, bounds })
    }

    /// The wide tree.
    pub fn tree(&self) -> &WideBvh {
        &self.tree
    }

    /// The mesh's triangle `i`, from the tree's copy of it.
    pub fn triangle(&self, i: usize) -> Triangle {
        let s = self.slot[i] as usize;
        self.tree.blocks()[s / 4].triangle(s % 4)
    }
}

impl Blas for WideBlas {
    #[inline]
    fn closest_hit(&self, ray: &Ray) -> Option<Hit> {
        self.tree.closest_hit(ray)
    }
    #[inline]
    fn any_hit(&self, ray: &Ray) -> bool {
        self.tree.any_hit(ray)
    }
    #[inline]
    fn closest_hit_with<C: Counter>(&self, ray: &Ray, counter: &mut C) -> Option<Hit> {
        self.tree.closest_hit_counted(ray, counter)
    }
    #[inline]
    fn any_hit_with<C: Counter>(&self, ray: &Ray, counter: &mut C) -> bool {
        self.tree.any_hit_counted(ray, counter)
    }
    fn len(&self) -> usize {
        self.tree.prim_count()
    }
    fn bounds(&self) -> Aabb {
        self.bounds
    }
    fn hit_point(&self, ray: &Ray, hit: &Hit) -> (glam::Vec3, glam::Vec3) {
        self.triangle(hit.prim as usize)
            .hit_point(ray, &hit.prim_hit())
    }
    fn memory_bytes(&self) -> usize {
        self.tree.memory_bytes() + self.tree.triangle_bytes() + self.slot.len() * 4
    }
}

/// A BLAS of any volume kind over any primitive: a [`Bvh<V>`] and the primitives it was
/// built over, which it keeps.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshBlas<V, P> {
    tree: Bvh<V>,
    prims: Vec<P>,
    bounds: Aabb,
}

impl<V: BoundingVolume, P: Primitive> MeshBlas<V, P> {
    /// Builds a tree of kind `V` over `prims` with `builder`.
    pub fn build(
        prims: Vec<P>,
        builder: BuilderKind,
        params: &BuildParams,
    ) -> Result<Self, BuildError> {
        let tree = Bvh::<V>::build(&prims, builder, params)?;
        Ok(Self::new(tree, prims))
    }

    /// Wraps a tree and the primitives it was built over.
    pub fn new(tree: Bvh<V>, prims: Vec<P>) -> Self {
        let bounds = prims.iter().fold(Aabb::EMPTY, |b, p| b.union(p.bounds()));
        Self {
            tree,
            prims,
            bounds,
        }
    }

    /// The tree.
    pub fn tree(&self) -> &Bvh<V> {
        &self.tree
    }

    /// The primitives.
    pub fn prims(&self) -> &[P] {
        &self.prims
    }
}

impl<V: BoundingVolume, P: Primitive> Blas for MeshBlas<V, P> {
    #[inline]
    fn closest_hit(&self, ray: &Ray) -> Option<Hit> {
        self.tree.closest_hit(&self.prims, ray)
    }
    #[inline]
    fn any_hit(&self, ray: &Ray) -> bool {
        self.tree.any_hit(&self.prims, ray)
    }
    #[inline]
    fn closest_hit_with<C: Counter>(&self, ray: &Ray, counter: &mut C) -> Option<Hit> {
        Ordered::closest_hit(&self.tree, &self.prims, ray, counter)
    }
    #[inline]
    fn any_hit_with<C: Counter>(&self, ray: &Ray, counter: &mut C) -> bool {
        Ordered::any_hit(&self.tree, &self.prims, ray, counter)
    }
    fn len(&self) -> usize {
        self.prims.len()
    }
    fn bounds(&self) -> Aabb {
        self.bounds
    }
    fn hit_point(&self, ray: &Ray, hit: &Hit) -> (glam::Vec3, glam::Vec3) {
        let ph: PrimHit = hit.prim_hit();
        self.prims[hit.prim as usize].hit_point(ray, &ph)
    }
    fn memory_bytes(&self) -> usize {
        self.tree.memory_bytes() + std::mem::size_of_val(self.prims.as_slice())
    }
}
