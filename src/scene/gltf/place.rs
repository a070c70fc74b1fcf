//! Where a node's mesh goes: flattened into world-space triangles, or kept once and placed
//! by an instance ([`super::super::Instancing`]).

use glam::{Affine3A, Mat3, Mat4, Vec3};

use super::super::support::builder::SceneBuilder;
use super::super::{MeshInstance, MeshInstances, SceneMesh};
use super::Primitive;
use crate::geometry::{Shape, Triangle};

/// The most triangles a scene may hold: node instancing multiplies mesh sizes when flattened,
/// so a small file could otherwise ask for more memory than any machine has. Instanced, it
/// bounds the triangles stored (each mesh once); the placed ones are bounded by the ids.
pub(super) const MAX_TRIANGLES: usize = 50_000_000;

/// The most triangles an instanced scene may place: primitive ids are `u32`, `u32::MAX`
/// meaning "no hit".
const MAX_PLACED: u64 = u32::MAX as u64 - 1;

/// The inverse transpose of the linear part (zero when it is singular: normals then vanish).
/// The renderer uses the same function for an instance's normals, so that they are the
/// flattened loader's.
pub(crate) fn normal_matrix(world: Mat4) -> Mat3 {
    let linear = Mat3::from_mat4(world);
    if linear.determinant() == 0.0 {
        Mat3::ZERO
    } else {
        linear.inverse().transpose()
    }
}

fn at(list: &[Vec3], i: u32) -> Vec3 {
    list.get(i as usize).copied().unwrap_or(Vec3::ZERO)
}

/// Calls `each` with the world triangle and (when the primitive has normals) the world
/// normals of every triangle of `primitives` under `world`, normalised or not: the one
/// definition of a flattened mesh, shared by [`flatten`] and [`Placements::bake`].
fn world_triangles(
    primitives: &[Primitive],
    world: Mat4,
    normalise: bool,
    mut each: impl FnMut(Triangle, u32, Option<[Vec3; 3]>),
) {
    let normal_matrix = normal_matrix(world);
    let mirrored = world.determinant() < 0.0;
    for prim in primitives {
        let positions: Vec<Vec3> = prim
            .positions
            .iter()
            .map(|&p| world.transform_point3(p))
            .collect();
        let normals: Option<Vec<Vec3>> = prim.normals.as_ref().map(|ns| {
            ns.iter()
                .map(|&n| {
                    let n = normal_matrix * n;
                    if normalise {
                        n.normalize_or_zero()
                    } else {
                        n
                    }
                })
                .collect()
        });
        for &tri in &prim.triangles {
            // The spec: a negative determinant flips the front face; restore CCW.
            let [a, b, c] = if mirrored {
                [tri[0], tri[2], tri[1]]
            } else {
                tri
            };
            let shape = Triangle::new(at(&positions, a), at(&positions, b), at(&positions, c));
            let ns = normals
                .as_deref()
                .map(|ns| [at(ns, a), at(ns, b), at(ns, c)]);
            each(shape, prim.material, ns);
        }
    }
}

fn triangle_count(primitives: &[Primitive]) -> usize {
    primitives.iter().map(|p| p.triangles.len()).sum()
}

/// Appends the mesh's triangles under `world` to the flattened scene.
pub(super) fn flatten(
    out: &mut SceneBuilder,
    primitives: &[Primitive],
    world: Mat4,
) -> Result<(), String> {
    let added = triangle_count(primitives);
    if out.len().saturating_add(added) > MAX_TRIANGLES {
        return Err(format!(
            "the scene expands to more than {MAX_TRIANGLES} triangles (node instancing); \
             --instancing on keeps each mesh once"
        ));
    }
    out.reserve(added);
    world_triangles(primitives, world, true, |t, m, ns| {
        out.push(Shape::Triangle(t), m, ns)
    });
    Ok(())
}

/// A mesh being filled: its triangles, materials and normals kept aligned.
fn push(mesh: &mut SceneMesh, t: Triangle, material: u32, normals: Option<[Vec3; 3]>) {
    if normals.is_some() && mesh.vertex_normals.is_none() {
        mesh.vertex_normals = Some(vec![[Vec3::ZERO; 3]; mesh.triangles.len()]);
    }
    if let Some(all) = &mut mesh.vertex_normals {
        all.push(normals.unwrap_or([Vec3::ZERO; 3]));
    }
    mesh.triangles.push(t);
    mesh.material_of.push(material);
}

/// The instanced scene being built, placement by placement in the walk's order (the
/// flattened order).
#[derive(Default)]
pub(super) struct Placements {
    pub out: MeshInstances,
    /// Our mesh of each glTF mesh, once stored.
    mesh_of: Vec<Option<u32>>,
    /// The world-space mesh the last placement added to, while placements of meshes that are
    /// not instanced follow one another: they share it (and its identity instance).
    baked: Option<u32>,
    stored: usize,
    placed: u64,
}

impl Placements {
    pub fn new(meshes: usize) -> Self {
        Self {
            mesh_of: vec![None; meshes],
            ..Self::default()
        }
    }

    /// Triangles placed so far (the flattened scene's).
    pub fn placed(&self) -> u64 {
        self.placed
    }

    fn count(&mut self, stored: usize, placed: usize) -> Result<(), String> {
        self.stored = self.stored.saturating_add(stored);
        self.placed = self.placed.saturating_add(placed as u64);
        if self.stored > MAX_TRIANGLES {
            return Err(format!(
                "the meshes hold more than {MAX_TRIANGLES} triangles"
            ));
        }
        if self.placed > MAX_PLACED {
            return Err(format!(
                "the instances place more than {MAX_PLACED} triangles: primitive ids are 32-bit"
            ));
        }
        Ok(())
    }

    /// Places glTF mesh `index` (decoded as `primitives`) with `world`, storing it on its
    /// first placement. A singular transform (degenerate triangles, which the two-level
    /// tree cannot invert into) is flattened instead.
    pub fn place(
        &mut self,
        index: usize,
        primitives: &[Primitive],
        world: Mat4,
    ) -> Result<(), String> {
        if Mat3::from_mat4(world).determinant() == 0.0 {
            return self.bake(primitives, world);
        }
        let n = triangle_count(primitives);
        let mesh = match self.mesh_of.get(index).copied().flatten() {
            Some(m) => {
                self.count(0, n)?;
                m
            }
            None => {
                self.count(n, n)?;
                let mut mesh = SceneMesh::default();
                for prim in primitives {
                    for &[a, b, c] in &prim.triangles {
                        let ns = prim
                            .normals
                            .as_deref()
                            .map(|ns| [at(ns, a), at(ns, b), at(ns, c)]);
                        let p = &prim.positions;
                        let t = Triangle::new(at(p, a), at(p, b), at(p, c));
                        push(&mut mesh, t, prim.material, ns);
                    }
                }
                let m = self.new_mesh(mesh);
                if let Some(slot) = self.mesh_of.get_mut(index) {
                    *slot = Some(m);
                }
                m
            }
        };
        self.out.instances.push(MeshInstance {
            mesh,
            transform: Affine3A::from_mat4(world),
        });
        self.baked = None;
        Ok(())
    }

    /// Adds the mesh's world-space triangles to the open world-space mesh (or a new one,
    /// placed once with the identity): a mesh that is not instanced, in flattened order.
    /// Its normals are stored transformed but not normalised, so that the renderer's
    /// `normalize(I·n)` is the flattened loader's `normalize(N·n)`.
    pub fn bake(&mut self, primitives: &[Primitive], world: Mat4) -> Result<(), String> {
        let n = triangle_count(primitives);
        self.count(n, n)?;
        let m = match self.baked {
            Some(m) => m,
            None => {
                let m = self.new_mesh(SceneMesh::default());
                self.out.instances.push(MeshInstance {
                    mesh: m,
                    transform: Affine3A::IDENTITY,
                });
                self.baked = Some(m);
                m
            }
        };
        let mesh = &mut self.out.meshes[m as usize];
        world_triangles(primitives, world, false, |t, mat, ns| {
            push(mesh, t, mat, ns)
        });
        Ok(())
    }

    fn new_mesh(&mut self, mesh: SceneMesh) -> u32 {
        self.out.meshes.push(mesh);
        // Bounded by `count`'s limits well below u32::MAX meshes.
        (self.out.meshes.len() - 1) as u32
    }
}
