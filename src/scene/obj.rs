//! Wavefront OBJ (+ MTL): one pass that checks every line as it parses it.
//!
//! The loader reads what `tobj` (with `triangulate` and `single_index`) reads and gives the
//! same triangles, normals, materials and groups, but checks what tobj does not, naming the
//! line of the first bad one: numbers finite (tobj accepts NaN and infinities), face indices
//! in range of the elements defined above them, a material name after `usemtl`. Where tobj
//! reads something it should not, the loader does not:
//!
//! - `#` starts a comment anywhere on a `v`, `vt`, `vn` or `f` line (tobj only knows it as
//!   the first token);
//! - vertex colours are ignored (tobj fails when only some vertices have them);
//! - `l` polylines and faces of fewer than three vertices are skipped (no area; tobj turns
//!   polylines of three or more points into faces).
//!
//! As in tobj, each `o`/`g` name starts a new model once the current one has faces, and so
//! does a `usemtl` that changes the material; every model is one group of the scene's
//! hierarchy (the modeller's grouping, one level deep). Polygons are triangulated as fans
//! from their first vertex. A model's shapes have normals when the file has `vn` lines by
//! the model's end and every corner of the model names one. Errors tobj itself would raise
//! on a file that passes the checks (an index to a normal defined only further down, a
//! `usemtl` whose name follows a tab) are reported as tobj reports them, after any line
//! error further down, as before.
//!
//! MTL files are parsed here too (only `newmtl` and `Kd` matter). A missing MTL file is not
//! an error: its materials fall back to the default 0.8 grey.
//!
//! Loading the 4.8M-triangle bunny (`docs/benchmarks.md`, "Large meshes") this pass takes
//! less time than tobj alone: there is no hashing of vertex tuples and no copy of the text.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use glam::Vec3;

use super::support::builder::SceneBuilder;
use super::support::text::{number, read_text, shown, Record, Records};
use super::{LoadError, Material, Scene};
use crate::geometry::{Shape, Triangle};

pub(crate) fn load(path: &Path) -> Result<Scene, LoadError> {
    let text = read_text(path)?;
    let mut parser = Parser::new(path);
    // Faces of the usual one-triangle kind: room for them up front, not by doubling.
    parser.out.reserve(text.matches("\nf ").count());
    for (index, raw) in text.lines().enumerate() {
        parser
            .line(raw)
            .map_err(|e| LoadError::at_line(path, index + 1, e))?;
    }
    drop(text);
    parser.finish()
}

/// `MISSING` marks a corner without a texture coordinate or normal, as in tobj.
const MISSING: usize = usize::MAX;

/// A material from an MTL file.
#[derive(Clone, Debug, Default)]
struct MtlMaterial {
    name: String,
    diffuse: Option<[f32; 3]>,
}

/// The model being read: tobj's unit of `o`/`g` name and material.
#[derive(Default)]
struct Model {
    /// Index of its first shape.
    first: usize,
    /// A corner without a normal index was seen: the model has no normals.
    missing_normal: bool,
    /// Its shapes' normals so far (while none is missing).
    normals: Vec<[Vec3; 3]>,
    /// Corners naming a normal not yet defined at their line: (shape of the model, corner,
    /// normal index), resolved when the model ends, as tobj resolves them.
    forward_normals: Vec<(usize, usize, usize)>,
    /// The largest texture-coordinate index not yet defined at its line.
    forward_texcoord: Option<usize>,
}

/// What one pass over the lines has built.
struct Parser<'p> {
    path: &'p Path,
    out: SceneBuilder,
    positions: Vec<Vec3>,
    normals: Vec<Vec3>,
    texcoords: usize,
    model: Model,
    material: Option<usize>,
    materials: Vec<MtlMaterial>,
    material_names: HashMap<String, usize>,
    /// Shapes whose material is the default one, added after the file's.
    needs_default: bool,
    mtl_error: Option<LoadError>,
    /// An error as tobj reports it: it ends the building, not the checking.
    failed: Option<LoadError>,
    corners: Vec<Corner>,
}

/// One corner of a face, resolved as tobj resolves it (0-based, `MISSING` when absent).
#[derive(Clone, Copy)]
struct Corner {
    v: usize,
    vt: usize,
    vn: usize,
}

impl<'p> Parser<'p> {
    fn new(path: &'p Path) -> Self {
        let mut out = SceneBuilder::new();
        out.open_group(None);
        Self {
            path,
            out,
            positions: Vec::new(),
            normals: Vec::new(),
            texcoords: 0,
            model: Model::default(),
            material: None,
            materials: Vec::new(),
            material_names: HashMap::new(),
            needs_default: false,
            mtl_error: None,
            failed: None,
            corners: Vec::new(),
        }
    }

    /// Checks and reads one line (without its line break); the error is the line's message.
    fn line(&mut self, raw: &str) -> Result<(), String> {
        let comment = raw.find('#');
        let data = raw.get(..comment.unwrap_or(raw.len())).unwrap_or(raw);
        let Some(record) = Records::new(data, None).next() else {
            return Ok(());
        };
        let building = self.failed.is_none();
        match record.keyword {
            "v" => {
                let p = check_position(&record)?;
                self.positions.push(p);
            }
            "vt" => {
                let mut t = record.tokens();
                for _ in 0..2 {
                    let tok = t
                        .next()
                        .ok_or("texture coordinate 'vt': expected 2 numbers u v")?;
                    parse_any(tok).map_err(|e| format!("texture coordinate 'vt': {e}"))?;
                }
                self.texcoords += 1;
            }
            "vn" => {
                let mut t = record.tokens();
                let mut n = [0.0f32; 3];
                for c in &mut n {
                    let tok = t.next().ok_or("normal 'vn': expected 3 numbers x y z")?;
                    *c = number(tok).map_err(|e| format!("normal 'vn': {e}"))?;
                }
                self.normals.push(Vec3::from(n));
            }
            "f" => {
                let mut corners = std::mem::take(&mut self.corners);
                corners.clear();
                let counts = [self.positions.len(), self.texcoords, self.normals.len()];
                for tok in record.tokens() {
                    corners.push(face_vertex(tok, counts)?);
                }
                if corners.len() >= 3 && building {
                    self.face(&corners);
                }
                self.corners = corners;
            }
            "usemtl" if record.rest.trim().is_empty() => {
                return Err("'usemtl' needs a material name".into())
            }
            // `l`, and what the checks do not know: tobj's view of the whole line below.
            _ => {}
        }
        if building && !matches!(record.keyword, "v" | "vt" | "vn" | "f" | "l") {
            if let Err(e) = self.directive(raw) {
                self.failed = Some(LoadError::new(
                    self.path,
                    format!("malformed OBJ file: {e}"),
                ));
            }
        }
        Ok(())
    }

    /// `o`, `g`, `mtllib` and `usemtl` as tobj reads them: from the whole line, comments and
    /// all.
    fn directive(&mut self, raw: &str) -> Result<(), &'static str> {
        match raw.split_whitespace().next() {
            // A new object or group ends the model so far, if it has faces.
            Some("o") | Some("g") if self.has_faces() => {
                self.end_model()?;
                self.out.open_group(None);
            }
            Some("mtllib") => {
                let name = raw.split_once(' ').unwrap_or_default().1.trim();
                self.load_mtl(Path::new(name));
            }
            Some("usemtl") => {
                let name = raw.split_once(' ').unwrap_or_default().1.trim();
                if name.is_empty() {
                    return Err("material parse error");
                }
                let material = self.material_names.get(name).copied();
                if self.material != material && self.has_faces() {
                    self.end_model()?;
                    self.out.open_group(None);
                }
                self.material = material;
            }
            _ => {}
        }
        Ok(())
    }

    fn has_faces(&self) -> bool {
        self.out.len() > self.model.first
    }

    /// A face of three or more corners, as a fan of triangles from its first.
    fn face(&mut self, corners: &[Corner]) {
        let material = match self.material {
            Some(m) => u32::try_from(m).unwrap_or(u32::MAX),
            // The default material's index is known only at the end.
            None => u32::MAX,
        };
        let first = corners[0];
        for pair in corners[1..].windows(2) {
            let tri = [first, pair[0], pair[1]];
            let at = self.out.len() - self.model.first;
            let [a, b, c] = tri.map(|k| self.positions[k.v]);
            let mut normals = [Vec3::ZERO; 3];
            for (k, corner) in tri.iter().enumerate() {
                if corner.vt != MISSING && corner.vt >= self.texcoords {
                    let f = &mut self.model.forward_texcoord;
                    *f = Some(f.map_or(corner.vt, |m| m.max(corner.vt)));
                }
                match corner.vn {
                    MISSING => self.model.missing_normal = true,
                    n if n < self.normals.len() => normals[k] = self.normals[n],
                    n => self.model.forward_normals.push((at, k, n)),
                }
            }
            if !self.model.missing_normal {
                self.model.normals.push(normals);
            }
            self.out
                .push(Shape::Triangle(Triangle::new(a, b, c)), material, None);
        }
    }

    /// Ends the current model as tobj's `pop_model` does: resolves what its corners named
    /// further down, and gives its shapes their normals if every corner has one.
    fn end_model(&mut self) -> Result<(), &'static str> {
        let mut model = std::mem::take(&mut self.model);
        self.model.first = self.out.len();
        if self.material.is_none() {
            self.needs_default = true;
        }
        if self.texcoords > 0 && model.forward_texcoord.is_some_and(|t| t >= self.texcoords) {
            return Err("face texcoord index out of bounds");
        }
        if self.normals.is_empty() || model.missing_normal {
            return Ok(());
        }
        for &(at, k, n) in &model.forward_normals {
            let normal = self
                .normals
                .get(n)
                .ok_or("face normal index out of bounds")?;
            model.normals[at][k] = *normal;
        }
        if !model.normals.is_empty() {
            self.out.set_normals_from(model.first, &model.normals);
        }
        Ok(())
    }

    /// Merges the materials of an `mtllib` line's file(s), as tobj merges its loader's.
    fn load_mtl(&mut self, mtl: &Path) {
        for file in mtl_candidates(self.path, mtl) {
            if !file.is_file() {
                continue;
            }
            match read_text(&file).and_then(|text| parse_mtl(&file, &text)) {
                Ok(list) => {
                    // Within one file the last of two equal names wins, as across files.
                    for m in list {
                        self.material_names
                            .insert(m.name.clone(), self.materials.len());
                        self.materials.push(m);
                    }
                }
                Err(e) => {
                    self.mtl_error.get_or_insert(e);
                }
            }
        }
    }

    /// The scene, once every line has passed its checks.
    fn finish(mut self) -> Result<Scene, LoadError> {
        if self.failed.is_none() {
            if let Err(e) = self.end_model() {
                self.failed = Some(LoadError::new(
                    self.path,
                    format!("malformed OBJ file: {e}"),
                ));
            }
        }
        if let Some(e) = self.failed.or(self.mtl_error) {
            return Err(e);
        }
        for m in &self.materials {
            let diffuse = m.diffuse.map_or(Material::default().diffuse, |kd| {
                Vec3::from(kd).clamp(Vec3::ZERO, Vec3::ONE)
            });
            self.out.add_material(Material { diffuse });
        }
        if self.needs_default {
            let default = self.out.add_material(Material::default());
            for m in &mut self.out.scene_mut().material_of {
                if *m == u32::MAX {
                    *m = default;
                }
            }
        }
        Ok(self.out.finish())
    }
}

/// `v x y z [w]` or `v x y z r g b`, as tobj accepts them, all finite: the position (divided
/// by `w`, as tobj divides it; a colour is ignored).
fn check_position(record: &Record<'_>) -> Result<Vec3, String> {
    let what = "vertex 'v': expected x y z, x y z w or x y z r g b";
    let mut t = [""; 8];
    let mut len = 0;
    for (slot, tok) in t.iter_mut().zip(record.tokens()) {
        *slot = tok;
        len += 1;
    }
    if !matches!(len, 3 | 4 | 6) {
        let found = if len > 7 {
            "more".to_string()
        } else {
            len.to_string()
        };
        return Err(format!("{what}, found {found} numbers"));
    }
    let mut xyz = [0.0f32; 3];
    for (slot, tok) in xyz.iter_mut().zip(&t) {
        *slot = number(tok).map_err(|e| format!("vertex 'v': {e}"))?;
    }
    if len == 4 {
        let w = number(t[3]).map_err(|e| format!("vertex 'v' weight w: {e}"))?;
        if w == 0.0 || xyz.iter().any(|c| !(c / w).is_finite()) {
            return Err(format!(
                "vertex 'v': weight w = {w} makes the position infinite"
            ));
        }
        for c in &mut xyz {
            *c /= w;
        }
    }
    if len == 6 {
        for tok in &t[3..6] {
            number(tok).map_err(|e| format!("vertex 'v' colour: {e}"))?;
        }
    }
    Ok(Vec3::from(xyz))
}

/// Any `f32` tobj can parse (texture coordinates are not used, so NaN does no harm there).
fn parse_any(token: &str) -> Result<f32, String> {
    token
        .parse::<f32>()
        .map_err(|_| format!("expected a number, found '{}'", shown(token)))
}

/// One `v`, `v/vt`, `v//vn` or `v/vt/vn` of a face, each index referring to an element defined
/// above (negative indices count back from the last one); `defined` counts the `v`, `vt` and
/// `vn` lines so far. The corner is resolved as tobj resolves it.
fn face_vertex(token: &str, defined: [usize; 3]) -> Result<Corner, String> {
    let form = || {
        format!(
            "face 'f': expected v, v/vt, v//vn or v/vt/vn with whole-number indices, found '{}'",
            shown(token)
        )
    };
    const NAMES: [[&str; 3]; 3] = [
        ["vertex", "vertices", "v"],
        ["texture coordinate", "texture coordinates", "vt"],
        ["normal", "normals", "vn"],
    ];
    let mut resolved = [MISSING; 3];
    let mut parts = token.split('/');
    for (k, (names, defined)) in NAMES.into_iter().zip(defined).enumerate() {
        let Some(part) = parts.next() else { break };
        if part.is_empty() {
            if k == 0 {
                return Err(form());
            }
            continue;
        }
        let index: i64 = part.parse().map_err(|_| form())?;
        // tobj's arithmetic, wrapping included: an index of 0 where none are defined
        // becomes "missing", a relative one beyond the start an index out of range.
        let defined_i = i64::try_from(defined).unwrap_or(i64::MAX);
        resolved[k] = if index < 0 {
            defined_i.wrapping_add(index) as usize
        } else {
            index.wrapping_sub(1) as usize
        };
        // tobj ignores texture-coordinate and normal indices when there are none at all
        // (until it has some, when the model ends: `Parser::end_model`).
        if k > 0 && defined == 0 {
            continue;
        }
        check_index(index, defined, names)?;
    }
    if parts.next().is_some() {
        return Err(form());
    }
    Ok(Corner {
        v: resolved[0],
        vt: resolved[1],
        vn: resolved[2],
    })
}

/// Checks a 1-based (or negative, relative) index against the `defined` elements so far;
/// `names` are the element's singular, plural and keyword.
fn check_index(index: i64, defined: usize, names: [&str; 3]) -> Result<(), String> {
    let [name, plural, keyword] = names;
    let defined_i = i64::try_from(defined).unwrap_or(i64::MAX);
    let ok = match index {
        0 => {
            return Err(format!(
                "face 'f': {name} index 0 is invalid (OBJ indices start at 1)"
            ))
        }
        i if i > 0 => i <= defined_i,
        i => defined_i.checked_add(i).is_some_and(|r| r >= 0),
    };
    if ok {
        Ok(())
    } else {
        Err(format!(
            "face 'f': {name} index {index} is out of range: {defined} {plural} ('{keyword}' \
             lines) are defined above this line"
        ))
    }
}

/// The MTL file(s) an `mtllib` line names, relative to the OBJ file: the whole
/// rest of the line (names may contain spaces); OBJ also allows several names on one line, so
/// when the whole does not exist, each word is tried.
fn mtl_candidates(obj: &Path, mtl: &Path) -> Vec<PathBuf> {
    let dir = obj.parent().unwrap_or(Path::new(""));
    let whole = dir.join(mtl);
    if whole.is_file() {
        return vec![whole];
    }
    mtl.to_str()
        .map(|s| s.split_ascii_whitespace().map(|w| dir.join(w)).collect())
        .unwrap_or_default()
}

/// `newmtl name` and `Kd r g b` (or `Kd r`, a grey); everything else is ignored.
fn parse_mtl(path: &Path, text: &str) -> Result<Vec<MtlMaterial>, LoadError> {
    let mut materials: Vec<MtlMaterial> = Vec::new();
    for record in Records::new(text, None) {
        let at = |e: String| LoadError::at_line(path, record.line, e);
        match record.keyword {
            "newmtl" => {
                let name = record.rest.trim();
                if name.is_empty() {
                    return Err(at("'newmtl' needs a material name".into()));
                }
                materials.push(MtlMaterial {
                    name: name.to_string(),
                    ..Default::default()
                });
            }
            "Kd" => {
                let kd = parse_kd(&record).map_err(at)?;
                if let (Some(m), Some(kd)) = (materials.last_mut(), kd) {
                    m.diffuse = Some(kd);
                }
            }
            _ => {}
        }
    }
    Ok(materials)
}

/// `Kd r g b` or `Kd r`; `None` for the `spectral` and `xyz` forms, which are not supported.
fn parse_kd(record: &Record<'_>) -> Result<Option<[f32; 3]>, String> {
    let t: Vec<&str> = record
        .tokens()
        .take_while(|t| !t.starts_with('#'))
        .take(4)
        .collect();
    if matches!(t.first(), Some(&"spectral") | Some(&"xyz")) {
        return Ok(None);
    }
    let mut rgb = Vec::with_capacity(3);
    for tok in &t {
        rgb.push(number(tok).map_err(|e| format!("diffuse 'Kd': {e}"))?);
    }
    match rgb[..] {
        [g] => Ok(Some([g; 3])),
        [r, g, b] => Ok(Some([r, g, b])),
        _ => Err(format!(
            "diffuse 'Kd': expected r g b (or one grey value), found {} numbers",
            if rgb.len() > 3 {
                "more".to_string()
            } else {
                rgb.len().to_string()
            }
        )),
    }
}
