//! Saved trees: build time against load time (`Bvh::write_with` / `Bvh::read_for`), and the
//! file's size, for a few volume kinds on the meshes given (OBJ, glTF or NFF).
//!
//! ```text
//! cargo run --release --example tree_files -- MESH...
//! ```
//!
//! Each time is the best of several rounds. The load is from memory through
//! `Bvh::read_for` — checksum, every range, `Bvh::validate` and the scene hash of the
//! primitives included — so it is what `--load-bvh` pays besides reading the file. The `wide`
//! rows are the renderer's default wide tree (`WideBvh::new` with `WideParams::fast_build()`: the widest
//! nodes this CPU runs) against `WideBvh::read_sized_for` (what `--load-bvh` calls, with the
//! file's length), with the same checks; `TREE_FILES_PARTS=1` adds the parts and the reader
//! of an input of unknown length, `WideBvh::read_for`. A glTF scene whose
//! meshes several nodes place (`--instancing auto` would instance it) gets one `two-level`
//! row instead: the renderer's two-level tree (a `WideBlas` per mesh, a binned-SAH TLAS)
//! built, saved with `TwoLevelBvh::write_with` and loaded with `TwoLevelBvh::read_for`.

use std::path::{Path, PathBuf};

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::io::{Provenance, StoredVolume};
use bvhrender::bvh::volume::{Aabb, Kdop18, Sphere};
use bvhrender::bvh::wide::{WideBvh, WideParams};
use bvhrender::bvh::Bvh;
use bvhrender::geometry::Triangle;

mod support;
use support::best_of;

fn row<V: StoredVolume>(tris: &[Triangle], builder: BuilderKind) {
    let params = BuildParams::new();
    let (build, bvh) = best_of(3, || Bvh::<V>::build(tris, builder, &params).unwrap());
    let provenance = Provenance::new(tris).built_by(builder, &params);
    let mut file = Vec::new();
    let (save, ()) = best_of(3, || {
        file.clear();
        bvh.write_with(&mut file, &provenance).unwrap();
    });
    let (load, back) = best_of(5, || Bvh::<V>::read_for(&file[..], tris).unwrap());
    assert_eq!(back.nodes().len(), bvh.nodes().len());
    println!(
        "| {} | {} | {:.3} | {:.4} | {:.4} | {:.3} | {:.1} |",
        V::NAME,
        builder.name(),
        build,
        save,
        load,
        load / build,
        file.len() as f64 / 1e6
    );
}

fn wide_row(tris: &[Triangle]) {
    let (build, wide) = best_of(3, || WideBvh::new(tris, &WideParams::fast_build()).unwrap());
    let provenance = Provenance::new(tris).built_by(
        BuilderKind::BinnedSah,
        &WideParams::fast_build().build_params,
    );
    let mut file = Vec::new();
    let (save, ()) = best_of(3, || {
        file.clear();
        wide.write_with_provenance(&mut file, &provenance).unwrap();
    });
    let len = file.len() as u64;
    let (load, back) = best_of(5, || WideBvh::read_sized_for(&file[..], len, tris).unwrap());
    assert!(back == wide, "the loaded tree differs");
    if std::env::var_os("TREE_FILES_PARTS").is_some() {
        let (copy, _) = best_of(5, || file.to_vec());
        let (sum, _) = best_of(5, || bvhrender::bvh::io::checksum_for_fuzzing(&file));
        let (hash, _) = best_of(5, || bvhrender::bvh::io::scene_hash(tris));
        let (bare, _) = best_of(5, || WideBvh::read_sized(&file[..], len).unwrap());
        let (streamed, _) = best_of(5, || WideBvh::read_for(&file[..], tris).unwrap());
        eprintln!(
            "copy {copy:.4} checksum {sum:.4} scene hash {hash:.4} read_sized {bare:.4} \
             read_for (length unknown) {streamed:.4}"
        );
    }
    println!(
        "| wide{} | binned | {:.3} | {:.4} | {:.4} | {:.3} | {:.1} |",
        wide.arity(),
        build,
        save,
        load,
        load / build,
        file.len() as f64 / 1e6
    );
}

fn two_level_row(instances: &bvhrender::scene::MeshInstances) {
    use bvhrender::bvh::instance::{Instance, TwoLevelBvh, TwoLevelProvenance, WideBlas};
    let meshes: Vec<&[Triangle]> = instances.meshes.iter().map(|m| &m.triangles[..]).collect();
    let placed: Vec<Instance> = instances
        .instances
        .iter()
        .map(|i| Instance {
            blas: i.mesh,
            transform: i.transform,
        })
        .collect();
    let params = BuildParams::new();
    let (build, tree) = best_of(3, || {
        let blases = meshes
            .iter()
            .map(|m| WideBlas::build(m, &WideParams::fast_build().build_params).unwrap())
            .collect();
        TwoLevelBvh::build(blases, &placed, BuilderKind::BinnedSah, &params).unwrap()
    });
    let provenance = TwoLevelProvenance::new(&meshes, &placed)
        .built_by(BuilderKind::BinnedSah, &params)
        .blases_built_by(
            BuilderKind::BinnedSah,
            &WideParams::fast_build().build_params,
        );
    let mut file = Vec::new();
    let (save, ()) = best_of(3, || {
        file.clear();
        tree.write_with(&mut file, &provenance).unwrap();
    });
    let (load, back) = best_of(5, || {
        TwoLevelBvh::read_for(&file[..], &meshes, &placed).unwrap()
    });
    assert!(back == tree, "the loaded tree differs");
    println!(
        "| two-level ({} instances, {} meshes) | binned | {:.4} | {:.4} | {:.4} | {:.3} | {:.2} |",
        placed.len(),
        meshes.len(),
        build,
        save,
        load,
        load / build,
        file.len() as f64 / 1e6
    );
}

fn main() {
    let paths: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    if paths.is_empty() {
        eprintln!("usage: tree_files MESH...");
        std::process::exit(2);
    }
    for path in &paths {
        let scene =
            bvhrender::scene::load_with(Path::new(path), bvhrender::scene::Instancing::Auto);
        let scene = match scene {
            Ok(s) => s,
            Err(e) => {
                eprintln!("{e}");
                continue;
            }
        };
        let tris = scene.triangles();
        println!("\n## {} ({} triangles)\n", path.display(), tris.len());
        println!("| bv | builder | build s | save s | load s | load / build | file MB |");
        println!("| --- | --- | --- | --- | --- | --- | --- |");
        if let Some(instances) = &scene.instances {
            two_level_row(instances);
            continue;
        }
        wide_row(&tris);
        if std::env::var_os("TREE_FILES_WIDE_ONLY").is_some() {
            continue;
        }
        row::<Aabb>(&tris, BuilderKind::BinnedSah);
        row::<Aabb>(&tris, BuilderKind::Sah);
        row::<Sphere>(&tris, BuilderKind::BinnedSah);
        row::<Kdop18>(&tris, BuilderKind::BinnedSah);
    }
}
