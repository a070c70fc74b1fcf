//! Meshes placed more than once: what the glTF loader reports when asked to instance
//! ([`super::load_with`] with [`Instancing::Auto`] or [`Instancing::On`]).
//!
//! Plain data, like the rest of [`Scene`](super::Scene): the renderer turns it into the
//! library's two-level tree (`bvh::instance`) where it builds one.

use std::fmt;
use std::str::FromStr;

use glam::{Affine3A, Vec3};

use crate::geometry::Triangle;

/// Whether the glTF loader keeps meshes that several nodes reference as one mesh placed
/// many times, or flattens every placement into world-space triangles. OBJ and NFF have
/// nothing to instance: they are flattened whatever this says.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Instancing {
    /// Every placement becomes world-space triangles in [`Scene::shapes`](super::Scene::shapes).
    #[default]
    Off,
    /// A mesh referenced by two or more nodes is instanced; runs of meshes referenced once
    /// are flattened into world-space meshes of their own, placed once with the identity.
    /// A file in which no mesh is referenced twice is flattened as with [`Instancing::Off`].
    Auto,
    /// Every mesh is instanced, each placement with its node's transform.
    On,
}

impl Instancing {
    /// Every choice, in `--help`'s order.
    pub const ALL: [Instancing; 3] = [Instancing::Auto, Instancing::On, Instancing::Off];

    /// The name `--instancing` uses.
    pub const fn name(self) -> &'static str {
        match self {
            Instancing::Off => "off",
            Instancing::Auto => "auto",
            Instancing::On => "on",
        }
    }
}

impl fmt::Display for Instancing {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Instancing {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|i| i.name() == s)
            .ok_or_else(|| format!("unknown instancing '{s}': expected auto, on or off"))
    }
}

/// One mesh in its own coordinates, as placed by [`MeshInstance`]s.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SceneMesh {
    /// The triangles, in the file's order and winding (not flipped for mirrored placements:
    /// the placement's determinant says that).
    pub triangles: Vec<Triangle>,
    /// Material index of each triangle, into [`Scene::materials`](super::Scene::materials).
    pub material_of: Vec<u32>,
    /// Per-vertex normals of each triangle as the file gives them, not yet transformed or
    /// normalised (zero where a triangle has none); `None` when no triangle has any. A
    /// placement's normals are `normalize(N·n)`, `N` the inverse transpose of its linear part:
    /// what the flattened loader stores.
    pub vertex_normals: Option<Vec<[Vec3; 3]>>,
}

/// One placement of a mesh.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshInstance {
    /// Index into [`MeshInstances::meshes`].
    pub mesh: u32,
    /// Mesh coordinates → world (the node's world transform).
    pub transform: Affine3A,
}

/// A scene's triangles as meshes and their placements. The *flattened* order — placement
/// order, then each mesh's triangle order — is the order the flattened loader gives the same
/// triangles in [`Scene::shapes`](super::Scene::shapes), so primitive ids mean the same
/// either way.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshInstances {
    /// The meshes, each stored once.
    pub meshes: Vec<SceneMesh>,
    /// The placements, in flattened order.
    pub instances: Vec<MeshInstance>,
}

impl MeshInstances {
    /// Triangles of the flattened scene: every placement's mesh counted once per placement.
    pub fn world_triangles(&self) -> u64 {
        self.instances
            .iter()
            .map(|i| {
                self.meshes
                    .get(i.mesh as usize)
                    .map_or(0, |m| m.triangles.len() as u64)
            })
            .sum()
    }

    /// Triangles stored: every mesh counted once.
    pub fn unique_triangles(&self) -> usize {
        self.meshes.iter().map(|m| m.triangles.len()).sum()
    }

    /// What must hold for a render: mesh indices, material indices and normal arrays
    /// consistent, coordinates and transforms finite. The message names what is wrong.
    pub fn check(&self, materials: usize) -> Result<(), String> {
        use crate::geometry::Primitive;
        for (i, m) in self.meshes.iter().enumerate() {
            if m.material_of.len() != m.triangles.len() {
                return Err(format!(
                    "mesh {i}: one material index per triangle expected"
                ));
            }
            if let Some(&k) = m.material_of.iter().find(|&&k| k as usize >= materials) {
                return Err(format!("mesh {i}: material index {k} out of range"));
            }
            if let Some(n) = &m.vertex_normals {
                if n.len() != m.triangles.len() {
                    return Err(format!("mesh {i}: one normal triple per triangle expected"));
                }
            }
            if let Some(t) = m.triangles.iter().position(|t| !t.is_finite()) {
                return Err(format!(
                    "mesh {i}: triangle {t} has a NaN or infinite coordinate"
                ));
            }
        }
        for (i, inst) in self.instances.iter().enumerate() {
            if inst.mesh as usize >= self.meshes.len() {
                return Err(format!(
                    "instance {i} places mesh {} of {}",
                    inst.mesh,
                    self.meshes.len()
                ));
            }
            if !(inst.transform.matrix3.is_finite() && inst.transform.translation.is_finite()) {
                return Err(format!("instance {i} has a non-finite transform"));
            }
        }
        if self.world_triangles() == 0 {
            return Err("the scene has no primitives to render".into());
        }
        Ok(())
    }
}
