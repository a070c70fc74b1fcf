//! `SceneBuilder`: appends shapes while keeping `material_of` and `vertex_normals` aligned.

use glam::Vec3;

use crate::geometry::Shape;
use crate::scene::{Material, Scene, SceneHierarchy};

/// Builds a [`Scene`] shape by shape.
///
/// Vertex normals are created lazily: the first shape that has some back-fills zero normals for
/// every shape before it, so a file without normals never pays for the array. Likewise the
/// modeller's grouping ([`Scene::hierarchy`]) exists only once a loader opens a group.
#[derive(Default)]
pub(crate) struct SceneBuilder {
    scene: Scene,
    normals: Option<Vec<[Vec3; 3]>>,
    hierarchy: Option<SceneHierarchy>,
    /// The group that shapes pushed now belong to.
    open_group: Option<u32>,
}

impl SceneBuilder {
    /// An empty builder.
    pub(crate) fn new() -> Self {
        Self::default()
    }

    /// Adds a material and returns its index.
    pub(crate) fn add_material(&mut self, material: Material) -> u32 {
        self.scene.materials.push(material);
        // Materials come from file records, so their number is bounded by the file size; a
        // file with more than 4 billion of them could not be held in memory anyway.
        u32::try_from(self.scene.materials.len() - 1).unwrap_or(u32::MAX)
    }

    /// Reserves room for `additional` more shapes (callers pass counts they have checked).
    pub(crate) fn reserve(&mut self, additional: usize) {
        self.scene.shapes.reserve(additional);
        self.scene.material_of.reserve(additional);
    }

    /// Appends a shape with its material and, optionally, its per-vertex normals.
    pub(crate) fn push(&mut self, shape: Shape, material: u32, normals: Option<[Vec3; 3]>) {
        if normals.is_some() && self.normals.is_none() {
            self.normals = Some(vec![[Vec3::ZERO; 3]; self.scene.shapes.len()]);
        }
        if let Some(all) = &mut self.normals {
            all.push(normals.unwrap_or([Vec3::ZERO; 3]));
        }
        if let (Some(h), Some(g)) = (&mut self.hierarchy, self.open_group) {
            let index = u32::try_from(self.scene.shapes.len()).unwrap_or(u32::MAX);
            h.nodes[g as usize].prims.push(index);
        }
        self.scene.shapes.push(shape);
        self.scene.material_of.push(material);
    }

    /// Gives the shapes from index `first` on (already pushed, `normals.len()` of them) these
    /// per-vertex normals, creating the array as [`SceneBuilder::push`] would have.
    pub(crate) fn set_normals_from(&mut self, first: usize, normals: &[[Vec3; 3]]) {
        let len = self.scene.shapes.len();
        let all = self
            .normals
            .get_or_insert_with(|| vec![[Vec3::ZERO; 3]; len]);
        if let Some(dst) = all.get_mut(first..first + normals.len()) {
            dst.copy_from_slice(normals);
        }
    }

    /// Opens a new group of the modeller's hierarchy under `parent` (a group this returned
    /// before), or as a root; the shapes pushed from now on belong to it. Returns its index.
    pub(crate) fn open_group(&mut self, parent: Option<u32>) -> u32 {
        let h = self.hierarchy.get_or_insert_with(|| {
            // Shapes pushed before the first group get a root group of their own, so that
            // the hierarchy still holds every shape.
            let mut h = SceneHierarchy::new();
            if !self.scene.shapes.is_empty() {
                let n = u32::try_from(self.scene.shapes.len()).unwrap_or(u32::MAX);
                h.push(Vec::new(), (0..n).collect());
            }
            h
        });
        let group = h.push(Vec::new(), Vec::new());
        if let Some(parent) = parent.and_then(|p| h.nodes.get_mut(p as usize)) {
            parent.children.push(group);
        }
        self.open_group = Some(group);
        group
    }

    /// Number of shapes so far.
    pub(crate) fn len(&self) -> usize {
        self.scene.shapes.len()
    }

    /// Mutable access to the scene's non-shape parts (lights, camera, background).
    pub(crate) fn scene_mut(&mut self) -> &mut Scene {
        &mut self.scene
    }

    /// The finished scene.
    pub(crate) fn finish(mut self) -> Scene {
        self.scene.vertex_normals = self.normals;
        self.scene.hierarchy = self.hierarchy;
        self.scene
    }
}
