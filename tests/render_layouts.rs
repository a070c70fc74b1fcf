//! The renderer's other layouts and tests, each against brute force (`id` and `Z` bits in
//! every pixel):
//!
//! - the wide layout (`--layout wide`, the default for triangle scenes) for every builder from
//!   trees of arity 2 and 4, on SPD polygon scenes, the meshes in `../shared` and a glTF node tree;
//! - `--intersect fast` (Möller–Trumbore) for every BV kind and traversal, against brute force
//!   with the same test;
//! - `--builder scene-graph` with a file's own hierarchy (glTF nodes, OBJ groups) for every BV
//!   kind, traversal and arity;
//! - which layout `auto` picks, and the wide layout's refusals.

mod common;

use std::path::{Path, PathBuf};

use bvhrender::bvh::build::BuilderKind;
use bvhrender::bvh::volume::BvKind;
use bvhrender::bvh::TraversalKind;
use bvhrender::geometry::{Shape, Triangle};
use bvhrender::render::{
    render, BuilderChoice, Frame, IntersectKind, Layout, RenderError, RenderSettings,
};
use bvhrender::scene::{load, Material, Scene, SceneHierarchy};
use common::{shared_dir, Rng};

fn frame(scene: &Scene, settings: &RenderSettings) -> Frame {
    render(scene, settings).unwrap_or_else(|e| panic!("{e}"))
}

fn channels(f: &Frame) -> Vec<(u32, u32)> {
    f.pixels
        .iter()
        .map(|p| (p.prim, p.depth.to_bits()))
        .collect()
}

fn brute(size: (u32, u32), intersect: IntersectKind) -> RenderSettings {
    RenderSettings {
        builder: BuilderChoice::BruteForce,
        size: Some(size),
        intersect,
        ..RenderSettings::default()
    }
}

/// Asserts that every configuration renders brute force's `id` and `Z`, and that it used the
/// layout it names.
fn assert_all_match(name: &str, scene: &Scene, configurations: &[RenderSettings]) {
    let oracle = channels(&frame(
        scene,
        &brute(configurations[0].size.unwrap(), configurations[0].intersect),
    ));
    assert!(
        oracle.iter().any(|&(id, _)| id != u32::MAX),
        "{name}: the image shows nothing"
    );
    for s in configurations {
        let got = frame(scene, s);
        let what = format!(
            "{name}: --layout {} --builder {} --bv {} --traverse {} --arity {} --intersect {}",
            s.layout, s.builder, s.bv, s.traverse, s.params.arity, s.intersect
        );
        if s.layout != Layout::Auto {
            assert_eq!(got.stats.layout, s.layout, "{what}");
        }
        assert_eq!(channels(&got), oracle, "{what}");
    }
}

fn wide(builder: BuilderKind, arity: usize, size: (u32, u32)) -> RenderSettings {
    let mut s = RenderSettings {
        builder: BuilderChoice::Bvh(builder),
        layout: Layout::Wide,
        size: Some(size),
        ..RenderSettings::default()
    };
    s.params = s.params.with_arity(arity);
    s
}

fn every_wide_configuration(size: (u32, u32)) -> Vec<RenderSettings> {
    let mut all = Vec::new();
    for builder in BuilderKind::ALL {
        for arity in [2, 4] {
            all.push(wide(builder, arity, size));
        }
    }
    all
}

fn shared_file(test: &str, path: &str) -> Option<Scene> {
    let file = shared_dir(test)?.join(path);
    Some(load(&file).unwrap_or_else(|e| panic!("{e}")))
}

fn bundled(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets")
        .join(name)
}

#[test]
fn the_wide_layout_matches_brute_force_for_every_builder() {
    let files = [
        ("spd/tetra.nff", (40, 30)),
        ("spd/gears.nff", (32, 24)),
        ("meshes/cgal-bunny00.obj", (32, 24)),
        ("meshes/gltf/2CylinderEngine.glb", (32, 24)),
    ];
    for (path, size) in files {
        if let Some(scene) = shared_file("the_wide_layout_matches_brute_force", path) {
            assert_all_match(path, &scene, &every_wide_configuration(size));
        }
    }
}

#[test]
fn fast_intersection_matches_brute_force_with_the_same_test() {
    let Some(scene) = shared_file("fast_intersection_matches_brute_force", "spd/tetra.nff") else {
        return;
    };
    let mut all = Vec::new();
    for bv in BvKind::ALL {
        for traverse in TraversalKind::ALL {
            all.push(RenderSettings {
                bv,
                traverse,
                intersect: IntersectKind::Fast,
                size: Some((32, 24)),
                ..RenderSettings::default()
            });
        }
    }
    assert_all_match("tetra --intersect fast", &scene, &all);
    // Auto cannot take the wide layout: its test is the watertight one.
    assert_eq!(frame(&scene, &all[0]).stats.layout, Layout::Generic);
}

/// Scene-graph configurations: `kinds` × every traversal × arity 2, 4, 8 (generic layout),
/// plus the wide layout.
fn scene_graph_configurations(kinds: &[BvKind], size: (u32, u32)) -> Vec<RenderSettings> {
    let mut all = vec![wide(BuilderKind::SceneGraph, 2, size)];
    for &bv in kinds {
        for traverse in TraversalKind::ALL {
            for arity in [2, 4, 8] {
                let mut s = RenderSettings {
                    builder: BuilderChoice::Bvh(BuilderKind::SceneGraph),
                    bv,
                    traverse,
                    layout: Layout::Generic,
                    size: Some(size),
                    ..RenderSettings::default()
                };
                s.params = s.params.with_arity(arity);
                all.push(s);
            }
        }
    }
    all
}

/// Random triangles in nested groups the SAH would never make: 4 groups of 3 subgroups of
/// 25 triangles each, every subgroup scattered over the whole scene, plus a few triangles
/// held by the root itself.
fn grouped_scene() -> Scene {
    let mut rng = Rng(17);
    let mut scene = Scene::default();
    let mut h = SceneHierarchy::new();
    let mut push_tris = |scene: &mut Scene, n: usize| -> Vec<u32> {
        (0..n)
            .map(|_| {
                let c = rng.vec3(-4.0, 4.0);
                let t = Triangle::new(c, c + rng.unit(), c + rng.unit());
                scene.shapes.push(Shape::Triangle(t));
                scene.material_of.push(0);
                (scene.shapes.len() - 1) as u32
            })
            .collect()
    };
    let mut groups = Vec::new();
    for _ in 0..4 {
        let subgroups = (0..3)
            .map(|_| {
                let prims = push_tris(&mut scene, 25);
                h.push(vec![], prims)
            })
            .collect();
        groups.push(h.push(subgroups, vec![]));
    }
    let own = push_tris(&mut scene, 5);
    h.push(groups, own);
    scene.materials.push(Material::default());
    scene.hierarchy = Some(h);
    scene
}

#[test]
fn the_scene_graph_builder_follows_a_hierarchy_with_every_volume_and_arity() {
    let scene = grouped_scene();
    let all = scene_graph_configurations(&BvKind::ALL, (24, 18));
    assert_all_match("grouped scene", &scene, &all);
    let stats = frame(&scene, &all[1]).stats;
    assert_eq!(stats.hierarchy_groups, Some(17));
    // The groups are the top of the tree: the root's children are the four groups and the
    // root's own triangles (whose tree is one more child), whatever the SAH would prefer.
    let tree = stats.tree.unwrap();
    assert!(tree.max_arity >= 5, "{tree:?}");
}

#[test]
fn the_scene_graph_builder_uses_the_files_hierarchy_and_matches_brute_force() {
    let files = [
        ("meshes/gltf/2CylinderEngine.glb", (24, 18)),
        ("meshes/samurai_monastry.obj", (24, 18)),
    ];
    for (path, size) in files {
        let Some(scene) = shared_file("the_scene_graph_builder_uses_the_files_hierarchy", path)
        else {
            continue;
        };
        let groups = scene.hierarchy.as_ref().map_or(0, |h| h.nodes.len());
        assert!(groups > 10, "{path}: {groups} groups");
        // The volume kinds with the fastest builds: the conservativeness of every kind
        // does not depend on where the tree's top came from (the test above has them all).
        let all = scene_graph_configurations(&[BvKind::Aabb, BvKind::Sphere], size);
        assert_all_match(path, &scene, &all);
        let stats = frame(&scene, &all[1]).stats;
        assert_eq!(stats.hierarchy_groups, Some(groups), "{path}");
    }
}

#[test]
fn without_a_hierarchy_the_scene_graph_builder_is_the_binned_sah() {
    let scene = load(&bundled("balls2.nff")).unwrap();
    assert!(scene.hierarchy.is_none(), "NFF has no grouping");
    let tree = |builder| {
        let s = RenderSettings {
            builder: BuilderChoice::Bvh(builder),
            size: Some((16, 12)),
            // The generic tree, whose statistics compare node for node.
            layout: Layout::Generic,
            ..RenderSettings::default()
        };
        let stats = frame(&scene, &s).stats;
        assert_eq!(stats.hierarchy_groups, None);
        stats.tree.unwrap()
    };
    assert_eq!(tree(BuilderKind::SceneGraph), tree(BuilderKind::BinnedSah));
}

#[test]
fn auto_takes_the_wide_layout_only_where_it_applies() {
    let Some(tetra) = shared_file("auto_takes_the_wide_layout", "spd/tetra.nff") else {
        return;
    };
    let balls = load(&bundled("balls2.nff")).unwrap();
    let layout = |scene: &Scene, s: RenderSettings| {
        let s = RenderSettings {
            size: Some((8, 6)),
            ..s
        };
        frame(scene, &s).stats.layout
    };
    let default = RenderSettings::default;
    assert_eq!(layout(&tetra, default()), Layout::Wide);
    assert_eq!(
        layout(&balls, default()),
        Layout::Wide,
        "spheres go in the wide layout's mixed leaves"
    );
    let counted = RenderSettings {
        count: true,
        ..default()
    };
    // Measuring never changes what is measured: counting traces the same layout.
    let counted = frame(
        &tetra,
        &RenderSettings {
            size: Some((8, 6)),
            ..counted
        },
    );
    assert_eq!(counted.stats.layout, Layout::Wide, "counting");
    assert!(counted.stats.counts.is_some() && counted.stats.count_seconds.is_some());
    let dfs = RenderSettings {
        traverse: TraversalKind::Dfs,
        ..default()
    };
    let mut eight = default();
    eight.params = eight.params.with_arity(8);
    let sphere = RenderSettings {
        bv: BvKind::Sphere,
        ..default()
    };
    for (settings, want, why) in [
        (dfs, Layout::Generic, "dfs"),
        (eight, Layout::Wide, "arity 8: the CPU's width decides"),
        (sphere, Layout::Generic, "spheres as volumes"),
    ] {
        assert_eq!(layout(&tetra, settings), want, "{why}");
    }

    // Asked for explicitly, the wide layout traces spheres too (mixed leaves), and says why it
    // cannot trace another volume kind; with counting asked for too it traces and counts its
    // child boxes and primitive lanes.
    let forced = RenderSettings {
        layout: Layout::Wide,
        size: Some((8, 6)),
        ..default()
    };
    assert_eq!(frame(&balls, &forced).stats.layout, Layout::Wide);
    let obb = RenderSettings {
        bv: BvKind::Obb,
        ..forced.clone()
    };
    match render(&balls, &obb) {
        Err(e @ RenderError::WideLayout(_)) => assert!(e.to_string().contains("aabb")),
        other => panic!("expected a wide-layout error, got {other:?}"),
    }
    let f = frame(
        &tetra,
        &RenderSettings {
            count: true,
            ..forced
        },
    );
    assert!(f.has_counts() && f.stats.wide_tree.is_some() && f.stats.tree.is_none());
}

/// Tracing in packets (primary rays in 4×4 tiles, shadow rays in one batch per light, each hit
/// shaded once) gives the single-ray loop's image bit for bit — colour, depth, id, normal —
/// with shadows from several lights, with shadows off, and on a mixed scene (whose batches go
/// ray by ray).
#[test]
fn packets_on_and_off_render_the_same_image() {
    let Some(gears) = shared_file("packets_on_and_off", "spd/gears.nff") else {
        return;
    };
    let mixed = load(&bundled("balls2.nff")).unwrap();
    let bits = |f: &Frame| -> Vec<[u32; 8]> {
        f.pixels
            .iter()
            .map(|p| {
                let [r, g, b] = p.color.to_array().map(f32::to_bits);
                let [x, y, z] = p.normal.to_array().map(f32::to_bits);
                [r, g, b, p.depth.to_bits(), p.prim, x, y, z]
            })
            .collect()
    };
    for (name, scene) in [("gears", &gears), ("balls2", &mixed)] {
        for shadows in [true, false] {
            let with = |packets: bool| RenderSettings {
                size: Some((37, 29)),
                shadows,
                packets,
                ..RenderSettings::default()
            };
            let on = frame(scene, &with(true));
            let off = frame(scene, &with(false));
            assert_eq!(on.stats.layout, Layout::Wide, "{name}");
            assert_eq!(on.stats.shadow_rays, off.stats.shadow_rays, "{name}");
            assert!(
                bits(&on) == bits(&off),
                "{name}, shadows {shadows}: images differ"
            );
        }
    }
}
