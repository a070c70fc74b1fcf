//! The OBJ loader against tobj: on the shared meshes and the valid fixtures, the loader's
//! triangles, normals, materials and groups are those that tobj's meshes give (read with the
//! options the loader used to hand tobj, converted as the loader used to convert them).
//!
//! Needs `../shared` for the meshes, and skips them, saying so, when it is absent.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use bvhrender::geometry::{Shape, Triangle};
use bvhrender::scene::{load, Material, Scene, SceneHierarchy};
use glam::Vec3;

/// What the scene should hold, from tobj: shapes, material of each, materials, normals and
/// the one-level grouping (one group per tobj model).
fn oracle(path: &Path) -> Scene {
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let (models, materials) = tobj::load_obj(path, &options).expect("tobj reads the file");
    // tobj's own MTL reader, where the file has one; `Kd` only.
    let materials = materials.unwrap_or_default();
    let mut scene = Scene::default();
    for m in &materials {
        let diffuse = m.diffuse.map_or(Material::default().diffuse, |kd| {
            Vec3::from(kd).clamp(Vec3::ZERO, Vec3::ONE)
        });
        scene.materials.push(Material { diffuse });
    }
    let mut default = None;
    let mut hierarchy = SceneHierarchy::new();
    let mut normals: Vec<[Vec3; 3]> = Vec::new();
    let mut any_normals = false;
    for model in &models {
        let mesh = &model.mesh;
        let material = match mesh.material_id.filter(|&i| i < materials.len()) {
            Some(i) => i as u32,
            None => *default.get_or_insert_with(|| {
                scene.materials.push(Material::default());
                (scene.materials.len() - 1) as u32
            }),
        };
        let has_normals = !mesh.normals.is_empty() && mesh.normals.len() == mesh.positions.len();
        let at = |data: &[f32], i: u32| {
            let i = 3 * i as usize;
            Vec3::new(data[i], data[i + 1], data[i + 2])
        };
        let mut prims = Vec::new();
        for tri in mesh.indices.chunks_exact(3) {
            prims.push(scene.shapes.len() as u32);
            let [a, b, c] = [0, 1, 2].map(|k| at(&mesh.positions, tri[k]));
            scene.shapes.push(Shape::Triangle(Triangle::new(a, b, c)));
            scene.material_of.push(material);
            normals.push(if has_normals {
                any_normals = true;
                [0, 1, 2].map(|k| at(&mesh.normals, tri[k]))
            } else {
                [Vec3::ZERO; 3]
            });
        }
        hierarchy.push(Vec::new(), prims);
    }
    scene.vertex_normals = any_normals.then_some(normals);
    scene.hierarchy = Some(hierarchy);
    scene
}

/// The two scenes, field by field, so that a difference is named.
fn assert_same(file: &str, got: &Scene, want: &Scene) {
    assert_eq!(got.shapes.len(), want.shapes.len(), "{file}: shape count");
    if let Some(i) = (0..got.shapes.len()).find(|&i| got.shapes[i] != want.shapes[i]) {
        panic!(
            "{file}: shape {i}: {:?}, tobj {:?}",
            got.shapes[i], want.shapes[i]
        );
    }
    assert_eq!(
        got.material_of, want.material_of,
        "{file}: materials of shapes"
    );
    assert_eq!(got.materials, want.materials, "{file}: materials");
    assert_eq!(
        got.vertex_normals.is_some(),
        want.vertex_normals.is_some(),
        "{file}: normals present"
    );
    assert_eq!(got.vertex_normals, want.vertex_normals, "{file}: normals");
    assert_eq!(got.hierarchy, want.hierarchy, "{file}: groups");
}

/// `../shared/meshes`, or `None` (with a note on stderr) when the shared data is not there.
fn shared_meshes() -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/meshes");
    if !dir.is_dir() {
        eprintln!("skipping: {} not found", dir.display());
        return None;
    }
    Some(dir)
}

#[test]
fn shared_meshes_load_as_tobj_reads_them() {
    let Some(dir) = shared_meshes() else { return };
    let mut seen = HashMap::new();
    for file in [
        "cgal-bunny00.obj",
        "cgal-armadillo.obj",
        "npm-bunny.obj",
        "duck.obj",
        "samurai_monastry.obj",
    ] {
        let path = dir.join(file);
        let got = load(&path).unwrap_or_else(|e| panic!("{e}"));
        let want = oracle(&path);
        assert_same(file, &got, &want);
        seen.insert(file, got.shapes.len());
    }
    // The files exercise groups, materials and normals, not just triangles.
    assert!(seen.values().all(|&n| n > 0));
}

#[test]
fn valid_fixture_loads_as_tobj_reads_a_file_without_what_tobj_misreads() {
    // A file tobj reads right (no inline comments, colours or polylines): quads, a polygon,
    // groups, two materials and a model with normals next to one without.
    let dir = std::env::temp_dir().join(format!("bvhrender-obj-oracle-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch folder");
    std::fs::write(
        dir.join("m.mtl"),
        "newmtl red\nKd 1 0 0\nnewmtl blue\nKd 0 0 1.5\n",
    )
    .expect("write mtl");
    let obj = dir.join("m.obj");
    std::fs::write(
        &obj,
        "mtllib m.mtl\n\
         v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 2 0 2\n\
         vn 0 0 1\nvn 0 1 0\n\
         o first\nusemtl red\nf 1//1 2//1 3//1 4//2\n\
         usemtl blue\nf 1 2 3\n\
         g second\nf -1 -2 -3 1 2\n\
         usemtl nothing\nf 1//2 2//2 3//1\n\
         g\ng empty\n",
    )
    .expect("write obj");
    let got = load(&obj).unwrap_or_else(|e| panic!("{e}"));
    let want = oracle(&obj);
    assert_same("m.obj", &got, &want);
    let _ = std::fs::remove_dir_all(&dir);
}
