//! glTF 2.0 (`.gltf` + `.bin`, and `.glb`) through the `gltf` crate's document model.
//!
//! The file is parsed and validated by `gltf::Gltf::from_slice`; everything after that is
//! checked here, because the crate trusts the data: buffers are loaded by hand (so a missing
//! `.bin` is named), accessors are read with every range checked
//! ([`super::support::accessor`]), indices are checked against the vertex count, and the node
//! graph is walked with an explicit stack that detects cycles.
//!
//! What is kept:
//! - every mesh instance of the default scene (or scene 0) with its node's world transform
//!   (flattened into world-space triangles, or, as [`Instancing`] says, kept once per mesh and
//!   placed by [`super::MeshInstance`]s; `place`);
//!   triangles only (strips and fans converted; points and lines skipped); normals transformed
//!   by the inverse transpose; winding flipped under a mirroring transform, as the spec says;
//!   skins and morph targets are ignored (the bind pose is rendered);
//! - each material's base colour factor (linear RGB) as the diffuse colour; textures are
//!   ignored; primitives without a material get the spec's default material (white);
//! - the first perspective camera met in the walk;
//! - `KHR_lights_punctual` lights: point and spot lights as point lights at the node, directional
//!   lights along the node's −Z. Colour × intensity is then scaled so that the brightest channel
//!   of the brightest light is 1: candela and lux are not comparable without falloff, which the
//!   renderer does not apply, and photometric values (often hundreds) would otherwise blow out.

use std::path::{Path, PathBuf};

mod place;

use glam::{Mat4, Vec3};
use gltf::buffer::Source;
use gltf::mesh::{Mode, Semantic};
use gltf::Document;

use super::support::accessor::{read_indices, read_vec3};
use super::support::builder::SceneBuilder;
use super::{CameraSpec, FovSpan, Instancing, Light, LightKind, LoadError, Material, Scene};
pub(crate) use place::normal_matrix;

/// Height of the image size derived from a camera's `aspectRatio`.
const IMAGE_HEIGHT: f32 = 480.0;

pub(crate) fn load(path: &Path, instancing: Instancing) -> Result<Scene, LoadError> {
    let err = |e: String| LoadError::new(path, e);
    let bytes = std::fs::read(path).map_err(|e| err(format!("cannot read file: {e}")))?;
    check_glb_header(&bytes).map_err(err)?;
    let gltf::Gltf { document, blob } =
        parse(&bytes).map_err(|e| err(format!("not a valid glTF 2.0 file: {e}")))?;
    let buffers = load_buffers(path, &document, blob).map_err(err)?;
    let scene = document
        .default_scene()
        .or_else(|| document.scenes().next())
        .ok_or_else(|| err("the file has no scene to render".into()))?;
    if scene.nodes().len() == 0 {
        return Err(err(format!(
            "scene {} has no nodes: nothing to render",
            scene.index()
        )));
    }
    let roots: Vec<usize> = scene.nodes().map(|n| n.index()).collect();
    let instances = walk(&document, &roots).map_err(err)?;
    let mut loader = Loader::new(&document, &buffers);
    loader.choose_instanced(&instances, instancing);
    for instance in &instances {
        loader.instance(instance).map_err(err)?;
    }
    let placed = loader.placed.as_ref().map_or(0, place::Placements::placed);
    if loader.out.len() == 0 && placed == 0 {
        return Err(err(format!(
            "scene {} has no triangles (points and lines are skipped)",
            scene.index()
        )));
    }
    Ok(loader.finish())
}

/// Rejects a GLB header whose length field would make the `gltf` crate's own arithmetic
/// underflow.
fn check_glb_header(bytes: &[u8]) -> Result<(), String> {
    if !bytes.starts_with(b"glTF") {
        return Ok(());
    }
    let length = bytes
        .get(8..12)
        .and_then(|b| <[u8; 4]>::try_from(b).ok())
        .map(u32::from_le_bytes)
        .ok_or("truncated GLB header (shorter than 12 bytes)")?;
    if length < 20 || length as usize > bytes.len() {
        return Err(format!(
            "bad GLB header: it declares a length of {length} bytes, the file has {}",
            bytes.len()
        ));
    }
    Ok(())
}

/// Parses and validates the JSON (and GLB container).
///
/// Validation is the crate's, with two changes: attribute accessor indices are checked first,
/// because the crate's validation indexes the `POSITION` accessor without a bounds check (a bad
/// index would panic), and a missing or malformed `POSITION` `min`/`max` is accepted: many
/// exporters omit it, and this loader computes its own bounds.
fn parse(bytes: &[u8]) -> Result<gltf::Gltf, String> {
    use gltf::json::validation::{Error, Validate};
    let gltf = gltf::Gltf::from_slice_without_validation(bytes).map_err(|e| e.to_string())?;
    let root = gltf.document.as_json();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            if let Some(bad) = prim
                .attributes
                .values()
                .find(|a| a.value() >= root.accessors.len())
            {
                return Err(format!(
                    "meshes[{m}].primitives[{p}]: attribute accessor {} does not exist",
                    bad.value()
                ));
            }
        }
    }
    let mut errors = Vec::new();
    root.validate(root, gltf::json::Path::new, &mut |path, error| {
        let path = path();
        let bounds = path.as_str().ends_with(".min") || path.as_str().ends_with(".max");
        if !(bounds && matches!(error, Error::Missing | Error::Invalid)) {
            errors.push(format!("{path}: {error}"));
        }
    });
    if errors.is_empty() {
        return Ok(gltf);
    }
    let shown = errors.len().min(5);
    let more = errors.len() - shown;
    let tail = if more > 0 {
        format!(" (and {more} more)")
    } else {
        String::new()
    };
    Err(format!("{}{tail}", errors[..shown].join("; ")))
}

/// The data of every buffer: the GLB binary chunk, a `data:` URI, or a file next to the glTF.
fn load_buffers(
    path: &Path,
    document: &Document,
    mut blob: Option<Vec<u8>>,
) -> Result<Vec<Vec<u8>>, String> {
    let dir = path.parent().unwrap_or(Path::new(""));
    let mut buffers = Vec::new();
    for buffer in document.buffers() {
        let i = buffer.index();
        let data = match buffer.source() {
            Source::Bin => blob.take().ok_or_else(|| {
                format!("buffer {i} refers to the GLB binary chunk, but the file has none")
            })?,
            Source::Uri(uri) if uri.starts_with("data:") => {
                gltf::buffer::Data::from_source(buffer.source(), None)
                    .map_err(|e| format!("buffer {i}: bad data URI: {e}"))?
                    .0
            }
            Source::Uri(uri) => {
                let file = resolve_uri(dir, uri).map_err(|e| format!("buffer {i}: {e}"))?;
                std::fs::read(&file).map_err(|e| {
                    format!(
                        "buffer {i}: cannot read '{uri}' (looked for {}): {e}",
                        file.display()
                    )
                })?
            }
        };
        if data.len() < buffer.length() {
            return Err(format!(
                "buffer {i} has {} bytes, but the file declares byteLength {}",
                data.len(),
                buffer.length()
            ));
        }
        buffers.push(data);
    }
    Ok(buffers)
}

/// A buffer URI as a file path: `file:` URIs as they are, relative ones percent-decoded and
/// taken relative to the glTF file's folder.
fn resolve_uri(dir: &Path, uri: &str) -> Result<PathBuf, String> {
    if let Some(rest) = uri
        .strip_prefix("file://")
        .or_else(|| uri.strip_prefix("file:"))
    {
        return Ok(PathBuf::from(percent_decode(rest)?));
    }
    let scheme = uri.split_once(':').map(|(s, _)| s);
    if scheme.is_some_and(|s| !s.contains('/') && s.len() > 1) {
        return Err(format!("unsupported URI scheme in '{uri}'"));
    }
    Ok(dir.join(percent_decode(uri)?))
}

/// `%XX` escapes decoded (`urlencoding`; an escape that is not two hex digits stays as
/// written, as browsers keep it); the decoded bytes must be UTF-8.
fn percent_decode(s: &str) -> Result<String, String> {
    urlencoding::decode(s)
        .map(|decoded| decoded.into_owned())
        .map_err(|_| format!("bad percent-encoding in URI '{s}': the bytes are not UTF-8"))
}

/// A node reached by the walk, with its world transform and the node it was reached from.
struct Instance {
    node: usize,
    parent: Option<usize>,
    world: Mat4,
}

/// Walks the node graph from `roots` depth-first with an explicit stack (a deep or cyclic
/// graph cannot overflow the call stack). glTF requires the graph to be a forest: a node on
/// the current path again is a cycle, a node reached twice otherwise has two parents.
fn walk(document: &Document, roots: &[usize]) -> Result<Vec<Instance>, String> {
    enum Step {
        Enter(usize, Option<usize>, Mat4),
        Leave(usize),
    }
    let nodes: Vec<gltf::Node<'_>> = document.nodes().collect();
    let mut on_path = vec![false; nodes.len()];
    let mut seen = vec![false; nodes.len()];
    let mut stack: Vec<Step> = roots
        .iter()
        .rev()
        .map(|&n| Step::Enter(n, None, Mat4::IDENTITY))
        .collect();
    let mut out = Vec::new();
    while let Some(step) = stack.pop() {
        let (index, parent_node, parent) = match step {
            Step::Leave(index) => {
                if let Some(flag) = on_path.get_mut(index) {
                    *flag = false;
                }
                continue;
            }
            Step::Enter(index, parent_node, parent) => (index, parent_node, parent),
        };
        let node = nodes
            .get(index)
            .ok_or_else(|| format!("node {index} does not exist"))?;
        if on_path.get(index) == Some(&true) {
            return Err(format!("node graph has a cycle at node {index}"));
        }
        if seen.get(index) == Some(&true) {
            return Err(format!(
                "node {index} is reached twice: glTF nodes may have only one parent"
            ));
        }
        on_path[index] = true;
        seen[index] = true;
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if !world.is_finite() {
            return Err(format!("node {index} has a non-finite transform"));
        }
        out.push(Instance {
            node: index,
            parent: parent_node,
            world,
        });
        stack.push(Step::Leave(index));
        let children: Vec<usize> = node.children().map(|c| c.index()).collect();
        stack.extend(
            children
                .into_iter()
                .rev()
                .map(|c| Step::Enter(c, Some(index), world)),
        );
    }
    Ok(out)
}

/// One mesh primitive, decoded once and instanced by every node that uses its mesh.
struct Primitive {
    positions: Vec<Vec3>,
    normals: Option<Vec<Vec3>>,
    triangles: Vec<[u32; 3]>,
    material: u32,
}

struct Loader<'a> {
    document: &'a Document,
    buffers: &'a [Vec<u8>],
    out: SceneBuilder,
    /// Decoded primitives per mesh index.
    meshes: Vec<Option<Vec<Primitive>>>,
    /// Our material index per glTF material index, and for the default material.
    materials: Vec<Option<u32>>,
    default_material: Option<u32>,
    lights: Vec<Light>,
    /// The scene-graph group of each node the walk has entered (walks visit parents first).
    group_of: Vec<Option<u32>>,
    /// The instanced scene, when meshes are instanced (then `out` holds no shapes).
    placed: Option<place::Placements>,
    /// Per glTF mesh: whether its placements are instances (else flattened).
    instanced: Vec<bool>,
}

impl<'a> Loader<'a> {
    fn new(document: &'a Document, buffers: &'a [Vec<u8>]) -> Self {
        Self {
            document,
            buffers,
            out: SceneBuilder::new(),
            meshes: (0..document.meshes().len()).map(|_| None).collect(),
            materials: vec![None; document.materials().len()],
            default_material: None,
            lights: Vec::new(),
            group_of: vec![None; document.nodes().len()],
            placed: None,
            instanced: Vec::new(),
        }
    }

    /// Decides which meshes are instanced: with [`Instancing::Auto`] those that two or more
    /// of the walk's nodes place (and none if no mesh is placed twice: the scene is then
    /// flattened), with [`Instancing::On`] all.
    fn choose_instanced(&mut self, walk: &[Instance], instancing: Instancing) {
        let meshes = self.document.meshes().len();
        let mut uses = vec![0u32; meshes];
        let nodes: Vec<gltf::Node<'_>> = self.document.nodes().collect();
        for i in walk {
            if let Some(m) = nodes.get(i.node).and_then(gltf::Node::mesh) {
                if let Some(u) = uses.get_mut(m.index()) {
                    *u = u.saturating_add(1);
                }
            }
        }
        self.instanced = match instancing {
            Instancing::Off => return,
            Instancing::Auto => uses.iter().map(|&u| u >= 2).collect(),
            Instancing::On => vec![true; meshes],
        };
        if self.instanced.iter().any(|&i| i) {
            self.placed = Some(place::Placements::new(meshes));
        }
    }

    fn instance(&mut self, instance: &Instance) -> Result<(), String> {
        let Some(node) = self.document.nodes().nth(instance.node) else {
            return Ok(());
        };
        // The node tree is the flattened scene's grouping (for --builder scene-graph); an
        // instanced scene has no flat shapes to group.
        if self.placed.is_none() {
            let parent = instance
                .parent
                .and_then(|p| self.group_of.get(p).copied().flatten());
            let group = self.out.open_group(parent);
            if let Some(slot) = self.group_of.get_mut(instance.node) {
                *slot = Some(group);
            }
        }
        if let Some(mesh) = node.mesh() {
            self.mesh_instance(&mesh, instance.world)?;
        }
        if self.out.scene_mut().camera.is_none() {
            if let Some(camera) = node.camera() {
                self.out.scene_mut().camera = perspective(self.document, camera.index(), instance)?;
            }
        }
        if let Some(light) = node.light() {
            self.lights.push(punctual_light(&light, instance)?);
        }
        Ok(())
    }

    fn mesh_instance(&mut self, mesh: &gltf::Mesh<'_>, world: Mat4) -> Result<(), String> {
        let index = mesh.index();
        if self.meshes.get(index).is_some_and(Option::is_none) {
            let decoded = self.decode_mesh(mesh)?;
            if let Some(slot) = self.meshes.get_mut(index) {
                *slot = Some(decoded);
            }
        }
        let Some(Some(primitives)) = self.meshes.get(index) else {
            return Err(format!("mesh {index} does not exist"));
        };
        match &mut self.placed {
            Some(p) if self.instanced.get(index) == Some(&true) => {
                p.place(index, primitives, world)
            }
            Some(p) => p.bake(primitives, world),
            None => place::flatten(&mut self.out, primitives, world),
        }
    }

    fn decode_mesh(&mut self, mesh: &gltf::Mesh<'_>) -> Result<Vec<Primitive>, String> {
        let name = mesh.name().map(|n| format!(" ('{n}')")).unwrap_or_default();
        let mut out = Vec::new();
        for prim in mesh.primitives() {
            let context = |e: String| {
                format!(
                    "mesh {}{name} primitive {}: {e}",
                    mesh.index(),
                    prim.index()
                )
            };
            if let Some(decoded) = self.decode_primitive(&prim).map_err(context)? {
                out.push(decoded);
            }
        }
        Ok(out)
    }

    /// `None` for primitives that are not surfaces or have no positions (the spec says such a
    /// primitive is not rendered).
    fn decode_primitive(
        &mut self,
        prim: &gltf::Primitive<'_>,
    ) -> Result<Option<Primitive>, String> {
        if !matches!(
            prim.mode(),
            Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
        ) {
            return Ok(None);
        }
        let Some(pos_accessor) = prim.get(&Semantic::Positions) else {
            return Ok(None);
        };
        let positions =
            read_vec3(&pos_accessor, self.buffers).map_err(|e| format!("POSITION: {e}"))?;
        check_finite(&positions, "POSITION")?;
        let normals = match prim.get(&Semantic::Normals) {
            Some(acc) => {
                let normals = read_vec3(&acc, self.buffers).map_err(|e| format!("NORMAL: {e}"))?;
                check_finite(&normals, "NORMAL")?;
                if normals.len() != positions.len() {
                    return Err(format!(
                        "NORMAL has {} elements but POSITION has {}",
                        normals.len(),
                        positions.len()
                    ));
                }
                Some(normals)
            }
            None => None,
        };
        let vertex_count = u32::try_from(positions.len())
            .map_err(|_| format!("{} vertices are too many", positions.len()))?;
        let indices = match prim.indices() {
            Some(acc) => {
                let indices =
                    read_indices(&acc, self.buffers).map_err(|e| format!("indices: {e}"))?;
                if let Some((k, &i)) = indices
                    .iter()
                    .enumerate()
                    .find(|&(_, &i)| i >= vertex_count)
                {
                    return Err(format!(
                        "index {i} (element {k} of accessor {}) is out of range: the primitive \
                         has {vertex_count} vertices",
                        acc.index()
                    ));
                }
                indices
            }
            None => (0..vertex_count).collect(),
        };
        let triangles = assemble(prim.mode(), &indices)?;
        let material = self.material(&prim.material());
        Ok(Some(Primitive {
            positions,
            normals,
            triangles,
            material,
        }))
    }

    fn material(&mut self, material: &gltf::Material<'_>) -> u32 {
        let slot = match material.index() {
            Some(i) => self.materials.get_mut(i),
            None => Some(&mut self.default_material),
        };
        if let Some(Some(m)) = slot.as_deref() {
            return *m;
        }
        let [r, g, b, _] = material.pbr_metallic_roughness().base_color_factor();
        let diffuse = Vec3::new(r, g, b);
        // Non-finite factors would poison every pixel; fall back to the default colour.
        let diffuse = if diffuse.is_finite() {
            diffuse.clamp(Vec3::ZERO, Vec3::ONE)
        } else {
            Material::default().diffuse
        };
        let index = self.out.add_material(Material { diffuse });
        if let Some(slot) = slot {
            *slot = Some(index);
        }
        index
    }

    fn finish(mut self) -> Scene {
        let brightest = self
            .lights
            .iter()
            .map(|l| l.color.max_element())
            .fold(0.0f32, f32::max);
        if brightest > 0.0 {
            for light in &mut self.lights {
                light.color /= brightest;
            }
        }
        self.out.scene_mut().lights = self.lights;
        let mut scene = self.out.finish();
        scene.instances = self.placed.map(|p| p.out);
        scene
    }
}

fn check_finite(values: &[Vec3], what: &str) -> Result<(), String> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(format!("{what} element {i} is not finite ({})", values[i])),
    }
}

/// Triangles from an index list in one of the three triangle modes (glTF 2.0 §3.7.2.1).
fn assemble(mode: Mode, idx: &[u32]) -> Result<Vec<[u32; 3]>, String> {
    Ok(match mode {
        Mode::Triangles => {
            if idx.len() % 3 != 0 {
                return Err(format!(
                    "{} indices (or vertices) is not a multiple of 3, as TRIANGLES requires",
                    idx.len()
                ));
            }
            idx.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect()
        }
        Mode::TriangleStrip => idx
            .windows(3)
            .enumerate()
            .map(|(i, w)| {
                if i % 2 == 0 {
                    [w[0], w[1], w[2]]
                } else {
                    [w[0], w[2], w[1]]
                }
            })
            .collect(),
        Mode::TriangleFan => match idx.split_first() {
            Some((&first, rest)) => rest.windows(2).map(|w| [w[0], w[1], first]).collect(),
            None => Vec::new(),
        },
        _ => Vec::new(),
    })
}

/// The camera of a node, if it is perspective. Orthographic cameras are skipped: the renderer
/// only has a pinhole camera. The projection is read from the JSON, because the crate's
/// `projection()` unwraps the object its `type` names, which validation does not require.
fn perspective(
    document: &Document,
    index: usize,
    at: &Instance,
) -> Result<Option<CameraSpec>, String> {
    use gltf::json::camera::Type;
    use gltf::json::validation::Checked;
    let Some(json) = document.as_json().cameras.get(index) else {
        return Ok(None);
    };
    let (Checked::Valid(Type::Perspective), Some(p)) = (&json.type_, &json.perspective) else {
        return Ok(None);
    };
    if !(p.yfov > 0.0 && p.yfov < std::f32::consts::PI) {
        return Err(format!(
            "camera {index}: yfov {} is not between 0 and π radians",
            p.yfov
        ));
    }
    let from = at.world.transform_point3(Vec3::ZERO);
    let forward = at.world.transform_vector3(Vec3::NEG_Z).try_normalize();
    let up = at.world.transform_vector3(Vec3::Y).try_normalize();
    let (Some(forward), Some(up)) = (forward, up) else {
        return Err(format!(
            "camera {index}: node {} has a degenerate transform",
            at.node
        ));
    };
    let size = p
        .aspect_ratio
        .filter(|a| a.is_finite() && *a > 0.0)
        .map(|a| {
            (
                (IMAGE_HEIGHT * a).round().clamp(1.0, 64.0 * IMAGE_HEIGHT) as u32,
                IMAGE_HEIGHT as u32,
            )
        });
    Ok(Some(CameraSpec {
        from,
        at: from + forward,
        up,
        fov_degrees: p.yfov.to_degrees(),
        fov_span: FovSpan::ImageEdges,
        size,
    }))
}

/// A `KHR_lights_punctual` light at a node (intensity normalised later, in `finish`).
fn punctual_light(
    light: &gltf::khr_lights_punctual::Light<'_>,
    at: &Instance,
) -> Result<Light, String> {
    use gltf::khr_lights_punctual::Kind;
    let color = Vec3::from(light.color()) * light.intensity();
    if !color.is_finite() || color.min_element() < 0.0 {
        return Err(format!(
            "light {}: colour × intensity must be finite and non-negative",
            light.index()
        ));
    }
    let kind = match light.kind() {
        Kind::Directional => {
            let dir = at
                .world
                .transform_vector3(Vec3::NEG_Z)
                .try_normalize()
                .ok_or_else(|| {
                    format!(
                        "light {}: node {} has a degenerate transform",
                        light.index(),
                        at.node
                    )
                })?;
            LightKind::Directional(dir)
        }
        Kind::Point | Kind::Spot { .. } => LightKind::Point(at.world.transform_point3(Vec3::ZERO)),
    };
    Ok(Light { kind, color })
}
