//! Wavefront OBJ (+ MTL) through `tobj`, with a pre-scan that gives line numbers.
//!
//! `tobj` reports errors without a line ("face parse error"), accepts NaN and infinite
//! coordinates, turns `l` polylines of three or more points into faces, and panics on an MTL
//! `Kd` with fewer than three numbers. So the loader:
//!
//! 1. pre-scans the text, checking every `v`, `vt`, `vn`, `f` and `usemtl` line (numbers
//!    finite, face indices in range of the vertices defined above them) and naming the line of
//!    the first bad one;
//! 2. hands `tobj` a copy with inline comments, vertex colours, `l` lines and faces of fewer
//!    than three vertices blanked out (blanked, not removed, so line numbering is unchanged):
//!    such faces have no area and are skipped;
//! 3. parses MTL files itself (only `newmtl` and `Kd` matter here). A missing MTL file is not an
//!    error: its materials fall back to the default 0.8 grey.
//!
//! Normals are kept when the file has `vn` lines and a mesh gives one for every vertex.

use std::borrow::Cow;
use std::cell::RefCell;
use std::path::{Path, PathBuf};

use glam::Vec3;

use super::support::builder::SceneBuilder;
use super::support::text::{number, read_text, shown, Record, Records};
use super::{LoadError, Material, Scene};
use crate::geometry::{Shape, Triangle};

pub(crate) fn load(path: &Path) -> Result<Scene, LoadError> {
    let text = read_text(path)?;
    let cleaned = prescan(&text).map_err(|(line, e)| LoadError::at_line(path, line, e))?;
    let mtl_error = RefCell::new(None);
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let (models, materials) =
        tobj::load_obj_buf(&mut cleaned.as_bytes(), &options, |mtl: &Path| {
            load_mtl(path, mtl, &mtl_error)
        })
        .map_err(|e| LoadError::new(path, format!("malformed OBJ file: {e}")))?;
    if let Some(e) = mtl_error.into_inner() {
        return Err(e);
    }
    // Our MTL loader never fails towards tobj, so `materials` is only ever `Ok`.
    let materials = materials.unwrap_or_default();
    build(path, &models, &materials)
}

/// Converts tobj's meshes into triangles with material indices and (where complete) normals.
fn build(
    path: &Path,
    models: &[tobj::Model],
    materials: &[tobj::Material],
) -> Result<Scene, LoadError> {
    let mut out = SceneBuilder::new();
    for m in materials {
        let diffuse = m.diffuse.map_or(Material::default().diffuse, |kd| {
            Vec3::from(kd).clamp(Vec3::ZERO, Vec3::ONE)
        });
        out.add_material(Material { diffuse });
    }
    let mut default_material = None;
    out.reserve(models.iter().map(|m| m.mesh.indices.len() / 3).sum());
    for model in models {
        // tobj makes one model per `o`/`g` name: the modeller's grouping, one level deep.
        out.open_group(None);
        let mesh = &model.mesh;
        let material = match mesh.material_id.filter(|&i| i < materials.len()) {
            Some(i) => u32::try_from(i).unwrap_or(u32::MAX),
            None => *default_material.get_or_insert_with(|| out.add_material(Material::default())),
        };
        let has_normals = !mesh.normals.is_empty() && mesh.normals.len() == mesh.positions.len();
        let vertex = |i: u32, data: &[f32]| -> Option<Vec3> {
            let i = i as usize;
            Some(Vec3::new(
                *data.get(3 * i)?,
                *data.get(3 * i + 1)?,
                *data.get(3 * i + 2)?,
            ))
        };
        for tri in mesh.indices.chunks_exact(3) {
            let corner = |k: usize| {
                vertex(tri[k], &mesh.positions).ok_or_else(|| {
                    LoadError::new(
                        path,
                        format!(
                            "object '{}': vertex index {} out of range",
                            model.name, tri[k]
                        ),
                    )
                })
            };
            let shape = Shape::Triangle(Triangle::new(corner(0)?, corner(1)?, corner(2)?));
            let normals = has_normals
                .then(|| [0, 1, 2].map(|k| vertex(tri[k], &mesh.normals).unwrap_or(Vec3::ZERO)));
            out.push(shape, material, normals);
        }
    }
    Ok(out.finish())
}

/// What the OBJ lines defined so far: `v`, `vt`, `vn`.
#[derive(Default)]
struct Counts {
    v: usize,
    vt: usize,
    vn: usize,
}

/// An edit to the text handed to tobj: keep only the first `keep` bytes of line `index`.
struct Edit {
    index: usize,
    keep: usize,
}

/// How much of a line tobj may see.
enum Keep {
    All,
    Nothing,
    /// The keyword and this many tokens after it.
    Tokens(usize),
}

/// Checks every line tobj would choke on or mis-read, and returns the text tobj should see.
/// Errors are `(line, message)`.
fn prescan(text: &str) -> Result<Cow<'_, str>, (usize, String)> {
    let mut counts = Counts::default();
    let mut edits = Vec::new();
    for (index, raw) in text.lines().enumerate() {
        // '#' starts a comment; tobj only knows it as the first token, so inline comments are
        // cut from the lines whose numbers it parses.
        let comment = raw.find('#');
        let data = raw.get(..comment.unwrap_or(raw.len())).unwrap_or(raw);
        let Some(record) = Records::new(data, None).next() else {
            continue;
        };
        let keep = check_line(&record, &mut counts).map_err(|e| (index + 1, e))?;
        let geometric = matches!(record.keyword, "v" | "vt" | "vn" | "f");
        let cut = match keep {
            Keep::Nothing => Some(0),
            Keep::Tokens(n) => Some(token_end(data, n)),
            Keep::All => comment.filter(|_| geometric),
        };
        if let Some(keep) = cut {
            edits.push(Edit { index, keep });
        }
    }
    if edits.is_empty() {
        return Ok(Cow::Borrowed(text));
    }
    let mut out = String::with_capacity(text.len());
    let mut edits = edits.iter().peekable();
    for (index, raw) in text.lines().enumerate() {
        let kept = match edits.next_if(|e| e.index == index) {
            Some(e) => raw.get(..e.keep).unwrap_or(""),
            None => raw,
        };
        out.push_str(kept);
        out.push('\n');
    }
    Ok(Cow::Owned(out))
}

/// The byte offset just past the keyword and `n` more whitespace-separated tokens.
fn token_end(line: &str, n: usize) -> usize {
    let mut seen = 0;
    let mut in_token = false;
    for (i, c) in line.char_indices() {
        if c.is_ascii_whitespace() {
            if in_token && seen == n + 1 {
                return i;
            }
            in_token = false;
        } else if !in_token {
            in_token = true;
            seen += 1;
        }
    }
    line.len()
}

/// Checks one comment-free line and says how much of it tobj may see: polylines and faces of
/// fewer than three vertices are hidden (no area), and vertex colours are cut (unused here, and
/// tobj fails when only some vertices have them).
fn check_line(record: &Record<'_>, counts: &mut Counts) -> Result<Keep, String> {
    match record.keyword {
        "v" => {
            let colored = check_position(record)?;
            counts.v += 1;
            if colored {
                return Ok(Keep::Tokens(3));
            }
        }
        "vt" => {
            let t: Vec<&str> = record.tokens().take(2).collect();
            if t.len() < 2 {
                return Err("texture coordinate 'vt': expected 2 numbers u v".into());
            }
            for tok in t {
                parse_any(tok).map_err(|e| format!("texture coordinate 'vt': {e}"))?;
            }
            counts.vt += 1;
        }
        "vn" => {
            let mut t = record.tokens();
            for _ in 0..3 {
                let tok = t.next().ok_or("normal 'vn': expected 3 numbers x y z")?;
                number(tok).map_err(|e| format!("normal 'vn': {e}"))?;
            }
            counts.vn += 1;
        }
        "f" => {
            let mut corners = 0usize;
            for tok in record.tokens() {
                check_face_vertex(tok, counts)?;
                corners += 1;
            }
            if corners < 3 {
                return Ok(Keep::Nothing);
            }
        }
        "l" => return Ok(Keep::Nothing),
        "usemtl" if record.rest.trim().is_empty() => {
            return Err("'usemtl' needs a material name".into())
        }
        _ => {}
    }
    Ok(Keep::All)
}

/// `v x y z [w]` or `v x y z r g b`, as tobj accepts them, all finite; returns whether the
/// line has a colour.
fn check_position(record: &Record<'_>) -> Result<bool, String> {
    let what = "vertex 'v': expected x y z, x y z w or x y z r g b";
    let t: Vec<&str> = record.tokens().take(8).collect();
    if !matches!(t.len(), 3 | 4 | 6) {
        let found = if t.len() > 7 {
            "more".to_string()
        } else {
            t.len().to_string()
        };
        return Err(format!("{what}, found {found} numbers"));
    }
    let mut xyz = [0.0f32; 3];
    for (slot, tok) in xyz.iter_mut().zip(&t) {
        *slot = number(tok).map_err(|e| format!("vertex 'v': {e}"))?;
    }
    if let [_, _, _, w] = t[..] {
        let w = number(w).map_err(|e| format!("vertex 'v' weight w: {e}"))?;
        if w == 0.0 || xyz.iter().any(|c| !(c / w).is_finite()) {
            return Err(format!(
                "vertex 'v': weight w = {w} makes the position infinite"
            ));
        }
    }
    let colored = t.len() == 6;
    for tok in t.iter().skip(3).filter(|_| colored) {
        number(tok).map_err(|e| format!("vertex 'v' colour: {e}"))?;
    }
    Ok(colored)
}

/// Any `f32` tobj can parse (texture coordinates are not used, so NaN does no harm there).
fn parse_any(token: &str) -> Result<f32, String> {
    token
        .parse::<f32>()
        .map_err(|_| format!("expected a number, found '{}'", shown(token)))
}

/// One `v`, `v/vt`, `v//vn` or `v/vt/vn` of a face, each index referring to an element defined
/// above (negative indices count back from the last one).
fn check_face_vertex(token: &str, counts: &Counts) -> Result<(), String> {
    let form = || {
        format!(
            "face 'f': expected v, v/vt, v//vn or v/vt/vn with whole-number indices, found '{}'",
            shown(token)
        )
    };
    let mut parts = token.split('/');
    let kinds = [
        (["vertex", "vertices", "v"], counts.v),
        (
            ["texture coordinate", "texture coordinates", "vt"],
            counts.vt,
        ),
        (["normal", "normals", "vn"], counts.vn),
    ];
    for (k, (names, defined)) in kinds.into_iter().enumerate() {
        let Some(part) = parts.next() else { break };
        if part.is_empty() {
            if k == 0 {
                return Err(form());
            }
            continue;
        }
        let index: i64 = part.parse().map_err(|_| form())?;
        // tobj ignores texture-coordinate and normal indices when there are none at all.
        if k > 0 && defined == 0 {
            continue;
        }
        check_index(index, defined, names)?;
    }
    if parts.next().is_some() {
        return Err(form());
    }
    Ok(())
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

/// tobj's MTL callback: our own parser, because tobj's panics on a short `Kd`. Errors are kept
/// in `error` (tobj would swallow them); a missing file gives no materials.
fn load_mtl(obj: &Path, mtl: &Path, error: &RefCell<Option<LoadError>>) -> tobj::MTLLoadResult {
    let mut result: tobj::MTLLoadResult = Ok((Vec::new(), Default::default()));
    for file in mtl_candidates(obj, mtl) {
        if !file.is_file() {
            continue;
        }
        match read_text(&file).and_then(|text| parse_mtl(&file, &text)) {
            Ok(materials) => {
                if let Ok((list, names)) = &mut result {
                    for m in materials {
                        names.insert(m.name.clone(), list.len());
                        list.push(m);
                    }
                }
            }
            Err(e) => {
                error.borrow_mut().get_or_insert(e);
            }
        }
    }
    result
}

/// The MTL file(s) an `mtllib` line names, relative to the OBJ file. tobj passes the whole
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
fn parse_mtl(path: &Path, text: &str) -> Result<Vec<tobj::Material>, LoadError> {
    let mut materials: Vec<tobj::Material> = Vec::new();
    for record in Records::new(text, None) {
        let at = |e: String| LoadError::at_line(path, record.line, e);
        match record.keyword {
            "newmtl" => {
                let name = record.rest.trim();
                if name.is_empty() {
                    return Err(at("'newmtl' needs a material name".into()));
                }
                materials.push(tobj::Material {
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
