//! The EXR channels as the binary writes them: every channel there, sized as asked, and the
//! `id` and `Z` channels of every configuration equal to brute force's and to the library's
//! frame.

mod common;

use std::path::Path;
use std::process::Command;

use bvhrender::render::{render, BuilderChoice, RenderSettings, NO_HIT};
use bvhrender::scene;
use common::cli::TempDir;
use common::shared_dir;

struct ExrChannels {
    z: Vec<f32>,
    id: Vec<u32>,
    names: Vec<String>,
    size: (usize, usize),
}

fn read_exr(path: &Path) -> ExrChannels {
    use exr::prelude::*;
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .unwrap();
    let layer = image.layer_data;
    let channel = |name: &str| {
        layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.eq(name))
            .unwrap_or_else(|| panic!("no channel {name}"))
            .sample_data
            .clone()
    };
    let FlatSamples::U32(id) = channel("id") else {
        panic!("id is not u32")
    };
    let FlatSamples::F32(z) = channel("Z") else {
        panic!("Z is not f32")
    };
    ExrChannels {
        z,
        id,
        names: layer
            .channel_data
            .list
            .iter()
            .map(|c| c.name.to_string())
            .collect(),
        size: (layer.size.width(), layer.size.height()),
    }
}

fn render_exr(scene: &Path, dir: &Path, name: &str, flags: &[&str]) -> ExrChannels {
    let out = dir.join(name);
    let run = Command::new(env!("CARGO_BIN_EXE_bvhrender"))
        .arg(scene)
        .args(["--size", "48x36", "--out"])
        .arg(&out)
        .args(flags)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "bvhrender {flags:?}: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    read_exr(&out)
}

#[test]
fn the_binarys_exr_id_and_z_channels_match_brute_force_and_the_library() {
    let Some(shared) = shared_dir("exr channels") else {
        return;
    };
    let dir = TempDir::new("exr");
    let path = shared.join("spd/balls2.nff");
    let oracle = render_exr(&path, &dir.0, "brute.exr", &["--builder", "brute"]);
    let mut names = oracle.names.clone();
    names.sort();
    assert_eq!(
        names,
        [
            "B",
            "G",
            "N.X",
            "N.Y",
            "N.Z",
            "R",
            "Z",
            "bv_tests",
            "id",
            "prim_tests"
        ]
    );
    assert_eq!(oracle.size, (48, 36));
    for (builder, traverse, bv) in [("sah", "pqueue", "sphere"), ("median", "dfs", "aabb")] {
        let got = render_exr(
            &path,
            &dir.0,
            &format!("{builder}.exr"),
            &["--builder", builder, "--traverse", traverse, "--bv", bv],
        );
        assert_eq!(got.id, oracle.id, "{builder} id");
        let bits = |z: &[f32]| z.iter().map(|z| z.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&got.z), bits(&oracle.z), "{builder} Z");
    }
    let brute = RenderSettings {
        builder: BuilderChoice::BruteForce,
        size: Some((48, 36)),
        ..RenderSettings::default()
    };
    let frame = render(&scene::load(&path).unwrap(), &brute).unwrap();
    let ids: Vec<u32> = frame.pixels.iter().map(|p| p.prim).collect();
    assert_eq!(oracle.id, ids);
    assert!(oracle.id.contains(&NO_HIT) || oracle.z.iter().all(|z| z.is_finite()));
    for (z, id) in oracle.z.iter().zip(&oracle.id) {
        assert_eq!(*id == NO_HIT, *z == f32::INFINITY);
    }
}
