//! Wide trees through the renderer: for every builder at arity 4 and 8, every traversal and
//! every bounding-volume kind, the `id` and `Z` channels equal those of brute force.
//! (Arity 2 is covered by tests/render.rs.)

use std::path::PathBuf;

use bvhrender::bvh::build::BuilderKind;
use bvhrender::bvh::volume::BvKind;
use bvhrender::bvh::TraversalKind;
use bvhrender::render::{render, BuilderChoice, Frame, Layout, RenderSettings};
use bvhrender::scene::load;

fn frame(scene: &bvhrender::scene::Scene, settings: RenderSettings) -> Frame {
    render(
        scene,
        &RenderSettings {
            size: Some((20, 15)),
            threads: Some(1),
            layout: Layout::Generic,
            ..settings
        },
    )
    .expect("renders")
}

fn channels(f: &Frame) -> Vec<(u32, u32)> {
    f.pixels
        .iter()
        .map(|p| (p.prim, p.depth.to_bits()))
        .collect()
}

#[test]
fn every_builder_at_arity_4_and_8_matches_brute_force() {
    let scene = load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/balls2.nff"))
        .expect("bundled scene");
    let brute = channels(&frame(
        &scene,
        RenderSettings {
            builder: BuilderChoice::BruteForce,
            ..RenderSettings::default()
        },
    ));
    assert!(brute.iter().any(|&(id, _)| id != u32::MAX));
    for arity in [4, 8] {
        for builder in BuilderKind::ALL {
            for bv in BvKind::ALL {
                for traverse in TraversalKind::ALL {
                    let mut settings = RenderSettings {
                        builder: BuilderChoice::Bvh(builder),
                        bv,
                        traverse,
                        ..RenderSettings::default()
                    };
                    settings.params = settings.params.with_arity(arity);
                    let got = channels(&frame(&scene, settings));
                    assert_eq!(got, brute, "arity {arity}, {builder} × {bv} × {traverse}");
                }
            }
        }
    }
}

/// `--arity` and `--seed` reach the builder through the binary; other arities are refused.
#[test]
fn the_binary_takes_arity_and_seed() {
    let dir = std::env::temp_dir().join(format!("bvhrender-arity-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/balls2.nff");
    let run = |extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_bvhrender"))
            .arg(&scene)
            .args(["--size", "16x12", "--stats-json"])
            .arg(dir.join("stats.json"))
            .arg("--out")
            .arg(dir.join("out.png"))
            .args(extra)
            .output()
            .unwrap()
    };
    let ok = run(&[
        "--arity",
        "8",
        "--builder",
        "insertion-shuffled",
        "--seed",
        "3",
    ]);
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let bad = run(&["--arity", "3"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--arity"));
    std::fs::remove_dir_all(&dir).ok();
}
