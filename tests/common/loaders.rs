//! The loader tests' helpers: where the fixtures are, loading that must succeed or fail with a
//! named line, and counts of what a scene holds.

use std::path::{Path, PathBuf};
use std::time::Instant;

use bvhrender::geometry::Shape;
use bvhrender::scene::{load, LoadError, Scene};
use glam::Vec3;

pub fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/scenes")
        .join(name)
}

/// `../shared/<sub>`, or `None` (with a note on stderr) when the shared data is not there.
pub fn shared(sub: &str) -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared");
    if !root.is_dir() {
        eprintln!(
            "skipping: {} not found (the shared SPD scenes and meshes live beside the repository)",
            root.display()
        );
        return None;
    }
    Some(root.join(sub))
}

/// A fresh scratch folder for files the tests write.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("bvhrender-loaders-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch folder");
    dir
}

pub fn load_ok(path: &Path) -> Scene {
    load(path).unwrap_or_else(|e| panic!("{} should load: {e}", path.display()))
}

pub fn load_err(path: &Path) -> LoadError {
    match load(path) {
        Ok(s) => panic!(
            "{} loaded ({} shapes) but should not",
            path.display(),
            s.shapes.len()
        ),
        Err(e) => e,
    }
}

/// Loads `path`, expects an error whose message names the file, the line (if given) and
/// contains every needle; returns the message.
pub fn expect_error(path: &Path, line: Option<usize>, needles: &[&str]) -> String {
    let e = load_err(path);
    let shown = e.to_string();
    let file = path
        .file_name()
        .and_then(|f| f.to_str())
        .unwrap_or_default();
    assert!(
        shown.contains(file),
        "message does not name {file}: {shown}"
    );
    assert_eq!(e.line, line, "wrong line in: {shown}");
    if let Some(line) = line {
        assert!(
            shown.contains(&format!("{file}:{line}: ")),
            "no {file}:{line} in: {shown}"
        );
    }
    for needle in needles {
        assert!(shown.contains(needle), "'{needle}' missing from: {shown}");
    }
    shown
}

#[derive(Debug, Default, PartialEq, Eq)]
pub struct Counts {
    pub triangles: usize,
    pub spheres: usize,
    pub cones: usize,
}

pub fn counts(scene: &Scene) -> Counts {
    let mut c = Counts::default();
    for s in &scene.shapes {
        match s {
            Shape::Triangle(_) => c.triangles += 1,
            Shape::Sphere(_) => c.spheres += 1,
            Shape::Cone(_) => c.cones += 1,
        }
    }
    c
}

pub fn triangles(scene: &Scene) -> Vec<[Vec3; 3]> {
    scene
        .shapes
        .iter()
        .filter_map(|s| match s {
            Shape::Triangle(t) => Some(t.v),
            _ => None,
        })
        .collect()
}

pub fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).abs().max_element() < 1e-5
}

/// Polygons (`p`/`pp` records) in NFF text and the triangles they split into (`n - 2` each),
/// counted without the loader, to check both the README and the loader.
pub fn nff_polygons(text: &str) -> (usize, usize) {
    let mut polygons = 0;
    let mut tris = 0;
    for line in text.lines() {
        let mut t = line.split_whitespace();
        if let (Some("p" | "pp"), Some(n)) = (t.next(), t.next()) {
            polygons += 1;
            tris += n.parse::<usize>().expect("vertex count") - 2;
        }
    }
    (polygons, tris)
}

/// Faces of 3+ vertices in OBJ text and their fan triangle count.
pub fn obj_faces(text: &str) -> (usize, usize) {
    let mut faces = 0;
    let mut tris = 0;
    for line in text.lines() {
        let mut t = line.split_whitespace();
        if t.next() == Some("f") {
            let n = t.count();
            if n >= 3 {
                faces += 1;
                tris += n - 2;
            }
        }
    }
    (faces, tris)
}

/// The first value line of `key` in an NFF view block.
pub fn view_value(text: &str, key: &str) -> Vec<f32> {
    text.lines()
        .find_map(|l| l.strip_prefix(key).filter(|r| r.starts_with(' ')))
        .map(|r| {
            r.split_whitespace()
                .map(|x| x.parse().expect("number"))
                .collect()
        })
        .unwrap_or_else(|| panic!("no '{key}' line"))
}

pub fn timed(path: &Path) -> Scene {
    let start = Instant::now();
    let scene = load_ok(path);
    let dt = start.elapsed();
    eprintln!(
        "loaded {} ({} shapes) in {dt:.2?}",
        path.display(),
        scene.shapes.len()
    );
    // A generous bound that only a pathological (say quadratic) loader would break, even on a
    // busy two-core machine.
    assert!(dt.as_secs_f64() < 10.0, "{} took {dt:?}", path.display());
    scene
}
