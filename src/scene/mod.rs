//! Scenes read from files: one loader per format, all producing one [`Scene`].
//!
//! Each loader keeps only what rendering needs — positions, normals where the file gives them,
//! a diffuse colour, lights and a camera — and rejects bad input with a [`LoadError`] that names
//! the file (and the line, for text formats).

mod gltf;
mod hierarchy;
mod instances;
mod nff;
mod obj;
mod support;

use std::fmt;
use std::path::{Path, PathBuf};

use glam::Vec3;

use crate::geometry::{Shape, Triangle};

pub(crate) use gltf::normal_matrix;
pub use hierarchy::{SceneHierarchy, SceneNode};
pub use instances::{Instancing, MeshInstance, MeshInstances, SceneMesh};

/// A diffuse material.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Linear RGB reflectance (colour × diffuse coefficient), each in `[0, 1]`.
    pub diffuse: Vec3,
}

impl Default for Material {
    fn default() -> Self {
        Self {
            diffuse: Vec3::splat(0.8),
        }
    }
}

/// Where a light is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LightKind {
    /// A point light at a position (spot lights are treated as point lights).
    Point(Vec3),
    /// A light infinitely far away, shining along this unit direction.
    Directional(Vec3),
}

/// A light source.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    /// Its position or direction.
    pub kind: LightKind,
    /// Linear RGB intensity as it reaches the scene (no distance falloff is applied).
    pub color: Vec3,
}

/// Which two rays the field of view spans.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FovSpan {
    /// The centres of the top and bottom pixel rows (NFF; this crate's convention).
    PixelCentres,
    /// The top and bottom edges of the image (glTF's `yfov`).
    ImageEdges,
}

/// A pinhole camera as a file gives it. See [`crate::render::camera`] for how rays are made.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraSpec {
    /// Eye position.
    pub from: Vec3,
    /// A point the camera looks at.
    pub at: Vec3,
    /// The up direction (need not be perpendicular to the view).
    pub up: Vec3,
    /// Vertical field of view in degrees.
    pub fov_degrees: f32,
    /// What `fov_degrees` spans.
    pub fov_span: FovSpan,
    /// Image size the file asks for, if any.
    pub size: Option<(u32, u32)>,
}

/// Everything a render needs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scene {
    /// The primitives, in file order.
    pub shapes: Vec<Shape>,
    /// Material index of each shape (same length as `shapes`).
    pub material_of: Vec<u32>,
    /// The materials.
    pub materials: Vec<Material>,
    /// Per-vertex shading normals of each shape, present only when the file gives any (NFF
    /// `pp`, OBJ `vn`, glTF `NORMAL`); zero vectors where a shape has none.
    pub vertex_normals: Option<Vec<[Vec3; 3]>>,
    /// The lights (may be empty: the renderer then adds a default one).
    pub lights: Vec<Light>,
    /// The file's camera, if it has one.
    pub camera: Option<CameraSpec>,
    /// Background colour (linear RGB) for rays that hit nothing.
    pub background: Option<Vec3>,
    /// The modeller's grouping of `shapes`, for `--builder scene-graph` (the renderer hands
    /// it to the scene-graph builder as its `Hierarchy`): the glTF node tree
    /// (one group per node reached from the scene's roots, holding the triangles of its mesh
    /// instance), or OBJ's objects and groups (`o`/`g`, one level). `None` for NFF, which has
    /// no grouping.
    pub hierarchy: Option<SceneHierarchy>,
    /// Meshes placed by several instances ([`load_with`] with [`Instancing::Auto`] or
    /// [`Instancing::On`] on a glTF file): when `Some`, these are the scene's triangles, in
    /// flattened order, and `shapes`, `material_of`, `vertex_normals` and `hierarchy` are
    /// empty. `None` for every flattened scene.
    pub instances: Option<MeshInstances>,
}

/// A scene file that could not be loaded: which file, which line (text formats), and what.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LoadError {
    /// The file.
    pub path: PathBuf,
    /// The 1-based line, for text formats.
    pub line: Option<usize>,
    /// What is wrong.
    pub message: String,
}

impl LoadError {
    /// An error about the whole file.
    pub fn new(path: &Path, message: impl Into<String>) -> Self {
        Self {
            path: path.to_path_buf(),
            line: None,
            message: message.into(),
        }
    }

    /// An error about one line of a text file.
    pub fn at_line(path: &Path, line: usize, message: impl Into<String>) -> Self {
        Self {
            path: path.to_path_buf(),
            line: Some(line),
            message: message.into(),
        }
    }
}

impl fmt::Display for LoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{}: {}", self.path.display(), line, self.message),
            None => write!(f, "{}: {}", self.path.display(), self.message),
        }
    }
}

impl std::error::Error for LoadError {}

/// Loads a scene, choosing the loader by extension: `.obj`, `.gltf`, `.glb`, `.nff`. Every
/// placement of a mesh becomes world-space triangles ([`Instancing::Off`]).
pub fn load(path: &Path) -> Result<Scene, LoadError> {
    load_with(path, Instancing::Off)
}

/// Loads a scene as [`load`] does, keeping a glTF file's meshes as meshes placed by instances
/// ([`Scene::instances`]) as `instancing` says. OBJ and NFF files are flattened whatever it
/// says: they place nothing twice.
pub fn load_with(path: &Path, instancing: Instancing) -> Result<Scene, LoadError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let scene = match ext.as_deref() {
        Some("obj") => obj::load(path)?,
        Some("gltf") | Some("glb") => gltf::load(path, instancing)?,
        Some("nff") => nff::load(path)?,
        _ => {
            return Err(LoadError::new(
                path,
                "unknown scene format: expected a .obj, .gltf, .glb or .nff file",
            ))
        }
    };
    scene.validate(path)?;
    Ok(scene)
}

impl Scene {
    /// The triangles among the shapes, in file order (what the wide layout traces).
    pub fn triangles(&self) -> Vec<Triangle> {
        self.shapes.iter().filter_map(Shape::as_triangle).collect()
    }

    /// Every shape as a triangle, or `None` if any shape is something else.
    pub fn all_triangles(&self) -> Option<Vec<Triangle>> {
        self.shapes.iter().map(Shape::as_triangle).collect()
    }

    /// Primitives of the flattened scene: the shapes, or every placed mesh's triangles once
    /// per placement ([`Scene::instances`]).
    pub fn primitive_count(&self) -> usize {
        match &self.instances {
            Some(inst) => usize::try_from(inst.world_triangles()).unwrap_or(usize::MAX),
            None => self.shapes.len(),
        }
    }

    /// Checks what every loader must guarantee: at least one primitive, finite coordinates,
    /// and material indices in range.
    pub fn validate(&self, path: &Path) -> Result<(), LoadError> {
        use crate::geometry::Primitive;
        if let Some(inst) = &self.instances {
            if !self.shapes.is_empty() {
                return Err(LoadError::new(
                    path,
                    "internal: an instanced scene keeps its triangles in its meshes only",
                ));
            }
            return inst
                .check(self.materials.len())
                .map_err(|m| LoadError::new(path, m));
        }
        if self.shapes.is_empty() {
            return Err(LoadError::new(
                path,
                "the scene has no primitives to render",
            ));
        }
        if let Some(i) = self.shapes.iter().position(|s| !s.is_finite()) {
            return Err(LoadError::new(
                path,
                format!("primitive {i} has a NaN or infinite coordinate"),
            ));
        }
        if self.material_of.len() != self.shapes.len() {
            return Err(LoadError::new(
                path,
                "internal: one material index per primitive expected",
            ));
        }
        if let Some(&m) = self
            .material_of
            .iter()
            .find(|&&m| m as usize >= self.materials.len())
        {
            return Err(LoadError::new(
                path,
                format!("material index {m} out of range"),
            ));
        }
        Ok(())
    }
}
