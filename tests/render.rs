//! The renderer's correctness: every builder × traversal × bounding volume renders exactly the
//! image brute force renders (same primitive, same `t` bits, same colour, in every pixel), on
//! SPD scenes and on scenes built here; plus determinism, counters and shading. The EXR
//! channels as the binary writes them: `tests/render_exr.rs`.

mod common;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::volume::Aabb;
use bvhrender::bvh::volume::BvKind;
use bvhrender::bvh::{Bvh, TraversalKind};
use bvhrender::geometry::{Cone, Shape, SpherePrim, Triangle};
use bvhrender::render::camera::CameraOverride;
use bvhrender::render::{
    render, BuilderChoice, Frame, Layout, RenderError, RenderSettings, NO_HIT,
};
use bvhrender::scene::{self, Light, LightKind, Material, Scene};
use common::{shared_dir, Rng};
use glam::Vec3;

const SIZE: (u32, u32) = (48, 36);

/// The generic layout, always: the wide layout and `--intersect fast` have their own tests
/// (tests/render_layouts.rs).
fn settings(builder: BuilderChoice, traverse: TraversalKind, bv: BvKind) -> RenderSettings {
    RenderSettings {
        builder,
        traverse,
        bv,
        size: Some(SIZE),
        layout: Layout::Generic,
        ..RenderSettings::default()
    }
}

fn brute() -> RenderSettings {
    settings(
        BuilderChoice::BruteForce,
        TraversalKind::Ordered,
        BvKind::Aabb,
    )
}

fn configuration(
    builder: BuilderKind,
    traverse: TraversalKind,
    bv: BvKind,
    leaf: usize,
) -> RenderSettings {
    RenderSettings {
        params: BuildParams::new().with_max_leaf_size(leaf),
        ..settings(BuilderChoice::Bvh(builder), traverse, bv)
    }
}

/// Every builder × traversal × BV kind with leaves of up to 4, and again with leaves of 1 for
/// AABBs (so that single-primitive leaves are exercised too).
fn every_configuration() -> Vec<RenderSettings> {
    let mut all = Vec::new();
    for builder in BuilderKind::ALL {
        for traverse in TraversalKind::ALL {
            for bv in BvKind::ALL {
                all.push(configuration(builder, traverse, bv, 4));
            }
            all.push(configuration(builder, traverse, BvKind::Aabb, 1));
        }
    }
    all
}

/// Every pair of choices rather than every triple, for the mid-sized scenes: each BV kind with
/// every builder (ordered traversal) and with every traversal (binned builder), plus
/// single-primitive leaves for AABBs. A volume's conservativeness does not depend on the
/// traversal, nor a traversal's correctness on the volume kind beyond its interval.
fn pairwise_configurations() -> Vec<RenderSettings> {
    let mut all = Vec::new();
    for bv in BvKind::ALL {
        for builder in BuilderKind::ALL {
            all.push(configuration(builder, TraversalKind::Ordered, bv, 4));
        }
        for traverse in TraversalKind::ALL {
            if traverse != TraversalKind::Ordered {
                all.push(configuration(BuilderKind::BinnedSah, traverse, bv, 4));
            }
        }
    }
    for traverse in TraversalKind::ALL {
        all.push(configuration(BuilderKind::Sah, traverse, BvKind::Aabb, 1));
    }
    at_reduced_size(all)
}

/// For the large scenes, where the tight volumes take seconds to build: every builder ×
/// traversal for AABBs and spheres, every other BV kind with the binned builder and ordered
/// traversal.
fn large_scene_configurations() -> Vec<RenderSettings> {
    let mut all = Vec::new();
    for bv in BvKind::ALL {
        if matches!(bv, BvKind::Aabb | BvKind::Sphere) {
            for builder in BuilderKind::ALL {
                for traverse in TraversalKind::ALL {
                    all.push(configuration(builder, traverse, bv, 4));
                }
            }
        } else {
            all.push(configuration(
                BuilderKind::BinnedSah,
                TraversalKind::Ordered,
                bv,
                4,
            ));
        }
    }
    at_reduced_size(all)
}

/// The configurations at a third of the test size, for the sets that render a scene many
/// times over (brute force and the tight volumes take seconds on the larger scenes).
fn at_reduced_size(mut configurations: Vec<RenderSettings>) -> Vec<RenderSettings> {
    for s in &mut configurations {
        s.size = Some((32, 18));
    }
    configurations
}

/// Asserts that two frames show the same thing in every pixel, bit for bit.
fn assert_same_image(what: &str, expect: &Frame, got: &Frame) {
    assert_eq!(
        (expect.width, expect.height),
        (got.width, got.height),
        "{what}"
    );
    for (i, (e, g)) in expect.pixels.iter().zip(&got.pixels).enumerate() {
        let (x, y) = (i as u32 % expect.width, i as u32 / expect.width);
        assert_eq!(e.prim, g.prim, "{what}: id at ({x}, {y})");
        assert_eq!(
            e.depth.to_bits(),
            g.depth.to_bits(),
            "{what}: Z at ({x}, {y}): {} vs {}",
            e.depth,
            g.depth
        );
        assert_eq!(e.normal, g.normal, "{what}: normal at ({x}, {y})");
        assert_eq!(
            e.color, g.color,
            "{what}: colour at ({x}, {y}) (shadow rays)"
        );
    }
}

fn assert_matches_brute_force(name: &str, scene: &Scene, configurations: &[RenderSettings]) {
    let size = configurations[0].size;
    let oracle = render(scene, &RenderSettings { size, ..brute() }).unwrap();
    let hits = oracle.pixels.iter().filter(|p| p.prim != NO_HIT).count();
    assert!(hits > 0, "{name}: the test image shows nothing");
    for s in configurations {
        let what = format!(
            "{name} --builder {} --traverse {} --bv {} --leaf-size {}",
            s.builder, s.traverse, s.bv, s.params.max_leaf_size
        );
        assert_same_image(&what, &oracle, &render(scene, s).unwrap());
    }
}

fn spd_scene(name: &str) -> Option<Scene> {
    let path = shared_dir(name)?.join("spd").join(name);
    Some(scene::load(&path).unwrap_or_else(|e| panic!("{e}")))
}

#[test]
fn spd_sphere_and_polygon_scenes_match_brute_force() {
    let scenes = [
        ("balls2.nff", every_configuration()),
        ("tetra.nff", pairwise_configurations()),
        ("teapot.nff", pairwise_configurations()),
    ];
    for (name, configurations) in scenes {
        if let Some(scene) = spd_scene(name) {
            assert_matches_brute_force(name, &scene, &configurations);
        }
    }
}

#[test]
fn spd_cone_and_mixed_scenes_match_brute_force() {
    for name in ["rings.nff", "tree.nff", "mount.nff"] {
        if let Some(scene) = spd_scene(name) {
            let configurations = large_scene_configurations();
            assert_matches_brute_force(name, &scene, &configurations);
        }
    }
}

/// Random triangles, spheres and cones in a box, lit by two point lights and a directional
/// one: shapes overlap and shadow each other everywhere.
fn random_scene(seed: u64, n: usize) -> Scene {
    let mut rng = Rng(seed);
    let mut shapes = Vec::new();
    for _ in 0..n {
        let c = rng.vec3(-5.0, 5.0);
        shapes.push(match shapes.len() % 3 {
            0 => Shape::Sphere(SpherePrim::new(c, rng.range(0.05, 0.6))),
            1 => Shape::Cone(Cone::new(
                c,
                rng.range(0.0, 0.4),
                c + rng.unit() * rng.range(0.2, 2.0),
                rng.range(0.0, 0.4),
            )),
            _ => Shape::Triangle(Triangle::new(c, c + rng.unit(), c + rng.unit())),
        });
    }
    let material_of = (0..shapes.len() as u32).map(|i| i % 2).collect();
    let light = |kind| Light {
        kind,
        color: Vec3::splat(0.4),
    };
    Scene {
        shapes,
        material_of,
        materials: vec![
            Material::default(),
            Material {
                diffuse: Vec3::new(0.9, 0.2, 0.1),
            },
        ],
        lights: vec![
            light(LightKind::Point(Vec3::new(8.0, 9.0, 10.0))),
            light(LightKind::Point(Vec3::new(0.0, 0.0, 0.0))),
            light(LightKind::Directional(Vec3::new(-0.3, -1.0, -0.2))),
        ],
        background: Some(Vec3::new(0.1, 0.2, 0.3)),
        ..Scene::default()
    }
}

#[test]
fn random_mixed_scenes_match_brute_force() {
    for (seed, n) in [(1, 1), (2, 7), (3, 300), (4, 1500)] {
        let configurations = if n <= 7 {
            every_configuration()
        } else {
            pairwise_configurations()
        };
        assert_matches_brute_force(
            &format!("random scene {seed} of {n}"),
            &random_scene(seed, n),
            &configurations,
        );
    }
}

#[test]
fn the_image_does_not_depend_on_the_thread_count_or_on_counting() {
    let scene = random_scene(5, 900);
    let mut one = RenderSettings {
        threads: Some(1),
        ..settings(
            BuilderChoice::Bvh(BuilderKind::BinnedSah),
            TraversalKind::Ordered,
            BvKind::Aabb,
        )
    };
    one.count = true;
    let reference = render(&scene, &one).unwrap();
    for (threads, count) in [(2, true), (3, true), (2, false)] {
        let s = RenderSettings {
            threads: Some(threads),
            count,
            ..one.clone()
        };
        let frame = render(&scene, &s).unwrap();
        let what = format!("{threads} threads");
        assert_same_image(&what, &reference, &frame);
        if count {
            assert_eq!(
                frame.pixels, reference.pixels,
                "{threads} threads: counters"
            );
            assert_eq!(frame.stats.counts, reference.stats.counts);
        } else {
            assert!(!frame.has_counts());
            assert!(frame
                .pixels
                .iter()
                .all(|p| p.bv_tests == 0 && p.prim_tests == 0));
        }
    }
    assert_eq!(reference.stats.threads, 1);
}

#[test]
fn counters_add_up() {
    let scene = random_scene(6, 200);
    let count = |s: RenderSettings| render(&scene, &RenderSettings { count: true, ..s }).unwrap();
    let brute = count(brute());
    let n = scene.shapes.len() as u32;
    assert!(brute
        .pixels
        .iter()
        .all(|p| p.prim_tests == n && p.bv_tests == 0));
    let tree = count(settings(
        BuilderChoice::Bvh(BuilderKind::Sah),
        TraversalKind::Ordered,
        BvKind::Aabb,
    ));
    let stats = &tree.stats;
    let counts = stats.counts.expect("counted");
    let sum = |f: fn(&bvhrender::render::Pixel) -> u32| {
        tree.pixels.iter().map(|p| u64::from(f(p))).sum::<u64>()
    };
    assert_eq!(counts.primary.bv_tests, sum(|p| p.bv_tests));
    assert_eq!(counts.primary.prim_tests, sum(|p| p.prim_tests));
    assert_eq!(stats.primary_rays, u64::from(SIZE.0 * SIZE.1));
    assert_eq!(stats.shadow_rays, brute.stats.shadow_rays);
    assert!(stats.shadow_rays > 0 && counts.shadow.bv_tests > 0);
    assert!(counts.primary.prim_tests < brute.stats.counts.unwrap().primary.prim_tests / 10);
    let tree_stats = stats.tree.expect("a tree");
    assert!(tree_stats.nodes > 1 && tree_stats.sah_cost > 0.0);
    assert!(brute.stats.tree.is_none());
}

#[test]
fn shadows_off_casts_no_shadow_rays_and_only_brightens() {
    let scene = random_scene(7, 300);
    let on = render(&scene, &brute()).unwrap();
    let off = render(
        &scene,
        &RenderSettings {
            shadows: false,
            ..brute()
        },
    )
    .unwrap();
    assert_eq!(off.stats.shadow_rays, 0);
    for (a, b) in on.pixels.iter().zip(&off.pixels) {
        assert_eq!(a.prim, b.prim);
        assert!(b.color.cmpge(a.color).all());
    }
    assert!(on
        .pixels
        .iter()
        .zip(&off.pixels)
        .any(|(a, b)| a.color != b.color));
}

/// One floor triangle facing +z, seen from above.
fn floor() -> Scene {
    Scene {
        shapes: vec![Shape::Triangle(Triangle::new(
            Vec3::new(-4.0, -4.0, 0.0),
            Vec3::new(4.0, -4.0, 0.0),
            Vec3::new(0.0, 4.0, 0.0),
        ))],
        material_of: vec![0],
        materials: vec![Material { diffuse: Vec3::ONE }],
        ..Scene::default()
    }
}

fn from_above() -> CameraOverride {
    "from=0,0,10 at=0,0,0 up=0,1,0 fov=20".parse().unwrap()
}

#[test]
fn misses_show_the_background_and_hits_record_depth_and_normal() {
    let mut scene = floor();
    scene.background = Some(Vec3::new(0.25, 0.5, 0.75));
    let s = RenderSettings {
        camera: "from=0,0,10 at=0,0,0 up=0,1,0 fov=90".parse().unwrap(),
        size: Some((33, 33)),
        ..RenderSettings::default()
    };
    let frame = render(&scene, &s).unwrap();
    let corner = frame.pixel(0, 0);
    assert_eq!(
        (corner.prim, corner.depth, corner.color),
        (NO_HIT, f32::INFINITY, Vec3::new(0.25, 0.5, 0.75))
    );
    let centre = frame.pixel(16, 16);
    assert_eq!(
        (centre.prim, centre.depth, centre.normal),
        (0, 10.0, Vec3::Z)
    );
}

#[test]
fn a_scene_without_lights_gets_the_default_light() {
    let s = RenderSettings {
        camera: from_above(),
        size: Some((9, 9)),
        ..RenderSettings::default()
    };
    let lit = render(&floor(), &s).unwrap();
    let c = lit.pixel(4, 4).color;
    // The default light comes from over the camera's shoulder, so the floor facing the
    // camera is lit well above the ambient level.
    assert!(c.x > 0.5, "{c}");
}

#[test]
fn the_cameras_back_side_is_lit_only_from_its_side() {
    // A light below the floor: the floor seen from above is in its own shadow.
    let mut scene = floor();
    scene.lights = vec![Light {
        kind: LightKind::Point(Vec3::new(0.0, 0.0, -3.0)),
        color: Vec3::ONE,
    }];
    let s = RenderSettings {
        camera: from_above(),
        size: Some((9, 9)),
        count: true,
        ..RenderSettings::default()
    };
    let frame = render(&scene, &s).unwrap();
    assert_eq!(
        frame.pixel(4, 4).color,
        Vec3::splat(bvhrender::render::shade::AMBIENT)
    );
    assert_eq!(frame.stats.shadow_rays, 0);
}

#[test]
fn bad_scenes_and_cameras_are_errors() {
    let s = RenderSettings::default();
    assert_eq!(render(&Scene::default(), &s), Err(RenderError::EmptyScene));
    let s = RenderSettings {
        camera: "from=0,0,0".parse().unwrap(),
        ..RenderSettings::default()
    };
    let mut scene = floor();
    scene.camera = Some(bvhrender::scene::CameraSpec {
        from: Vec3::ONE,
        at: Vec3::ZERO,
        up: Vec3::Z,
        fov_degrees: 45.0,
        fov_span: bvhrender::scene::FovSpan::PixelCentres,
        size: Some((10, 10)),
    });
    let err = render(&scene, &s).unwrap_err();
    assert!(err.to_string().contains("--camera"), "{err}");
    assert!(err.to_string().contains("same point"), "{err}");
    let mut bad = floor();
    bad.shapes
        .push(Shape::Sphere(SpherePrim::new(Vec3::NAN, 1.0)));
    bad.material_of.push(0);
    let s = RenderSettings {
        camera: from_above(),
        ..RenderSettings::default()
    };
    let err = render(&bad, &s).unwrap_err();
    assert!(err.to_string().contains("primitive 1"), "{err}");
}

// ---- the measurement behind the defaults ------------------------------------------------------

/// The scenes the measurements below run on.
const MEASURED_SCENES: [&str; 6] = [
    "meshes/cgal-bunny00.obj",
    "meshes/cgal-armadillo.obj",
    "meshes/samurai_monastry.obj",
    "spd/gears.nff",
    "spd/teapot.nff",
    "spd/balls4.nff",
];

/// CPU seconds this process has used (user + system), from `/proc/self/stat`; `None` where
/// there is no such file. Other sessions' load stretches wall-clock time but not this, which
/// is why the measurements below use it.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name; utime and stime are the 12th and 13th.
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0) // USER_HZ, 100 on every Linux platform
}

/// One thread, 640×480: large enough that a render takes many 10 ms CPU-clock ticks.
fn measured(s: RenderSettings) -> RenderSettings {
    RenderSettings {
        threads: Some(1),
        size: Some((640, 480)),
        ..s
    }
}

/// CPU seconds of `reps` runs of `f`, per run.
fn cpu_per_run(reps: u32, mut f: impl FnMut()) -> f64 {
    let start = cpu_seconds().unwrap_or(f64::NAN);
    for _ in 0..reps {
        f();
    }
    (cpu_seconds().unwrap_or(f64::NAN) - start) / f64::from(reps)
}

/// CPU seconds of building the AABB tree of `s` on one thread, as a render builds it.
fn build_cpu(scene: &Scene, s: &RenderSettings, reps: u32) -> f64 {
    let BuilderChoice::Bvh(builder) = s.builder else {
        return 0.0;
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    pool.install(|| {
        cpu_per_run(reps, || {
            Bvh::<Aabb>::build(&scene.shapes, builder, &s.params).unwrap();
        })
    })
}

/// Not a test: the measurement that chose the default builder and traversal (the docs of
/// `RenderSettings::DEFAULT_BUILDER`). Run with
/// `cargo test --release --test render -- --ignored --nocapture measure`. Uncounted tracing
/// (the path a plain render takes), one thread, CPU time of build + trace averaged over three
/// renders.
#[test]
#[ignore]
fn measure_default_configuration() {
    let Some(shared) = shared_dir("measure") else {
        return;
    };
    println!("scene                       builder  traverse  build CPU s  trace CPU s");
    for name in MEASURED_SCENES {
        let scene = scene::load(&shared.join(name)).unwrap();
        for builder in [BuilderKind::Sah, BuilderKind::BinnedSah] {
            let build = build_cpu(
                &scene,
                &RenderSettings {
                    builder: BuilderChoice::Bvh(builder),
                    ..measured(RenderSettings::default())
                },
                3,
            );
            for traverse in TraversalKind::ALL {
                let s = measured(settings(
                    BuilderChoice::Bvh(builder),
                    traverse,
                    BvKind::Aabb,
                ));
                let render_cpu = cpu_per_run(3, || {
                    render(&scene, &s).unwrap();
                });
                println!(
                    "{name:<27} {:<8} {:<8} {build:>12.3} {:>12.3}",
                    builder.name(),
                    traverse.name(),
                    render_cpu - build,
                );
            }
        }
    }
}

/// Not a test: what counting costs in the default configuration (`--stats`, EXR and
/// `--aov cost` count; a plain PNG render does not): the extra CPU time of a counted render
/// over the uncounted render's tracing part.
#[test]
#[ignore]
fn measure_counting_overhead() {
    let Some(shared) = shared_dir("measure") else {
        return;
    };
    println!("scene                        trace CPU s  counted +s  overhead");
    for name in MEASURED_SCENES {
        let scene = scene::load(&shared.join(name)).unwrap();
        let plain = measured(RenderSettings::default());
        let counted = RenderSettings {
            count: true,
            ..plain.clone()
        };
        let build = build_cpu(&scene, &plain, 3);
        let (mut cpu_plain, mut cpu_counted) = (0.0, 0.0);
        // Alternate, so that a change of machine state hits both alike.
        for _ in 0..5 {
            cpu_plain += cpu_per_run(1, || {
                render(&scene, &plain).unwrap();
            });
            cpu_counted += cpu_per_run(1, || {
                render(&scene, &counted).unwrap();
            });
        }
        let trace = cpu_plain / 5.0 - build;
        let extra = (cpu_counted - cpu_plain) / 5.0;
        println!(
            "{name:<28} {trace:>11.3} {extra:>11.3} {:>8.1}%",
            100.0 * extra / trace
        );
    }
}
