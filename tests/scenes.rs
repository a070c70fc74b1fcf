//! Every builder × traversal × bounding volume agrees with brute force on the real scenes:
//! the SPD databases and the meshes in `../shared` (skipped with a message when absent).
//! Rays: the scene's own view at low resolution (or an automatic framing), plus random rays
//! through the scene's box.

mod common;

use std::path::Path;

use bvhrender::bvh::build::BuildParams;
use bvhrender::geometry::Ray;
use common::{assert_agreement, rays_into, scene_view, shared_dir, Rng, SPD_SCENES};

/// Primary rays of a `w × h` view of the scene, plus `random` rays into its box.
fn scene_rays(
    path: &Path,
    w: u32,
    h: u32,
    random: usize,
) -> (Vec<bvhrender::geometry::Shape>, Vec<Ray>) {
    let (shapes, bounds, mut rays) = scene_view(path, w, h);
    rays.extend(rays_into(bounds, random, &mut Rng(7)));
    (shapes, rays)
}

fn check(shared: &Path, relative: &str, w: u32, h: u32, random: usize) {
    let path = shared.join(relative);
    let (shapes, rays) = scene_rays(&path, w, h, random);
    eprintln!(
        "{relative}: {} primitives, {} rays",
        shapes.len(),
        rays.len()
    );
    assert_agreement(&shapes, &rays, &BuildParams::new(), relative);
}

#[test]
fn spd_scenes_agree_with_brute_force() {
    let Some(shared) = shared_dir("spd_scenes_agree_with_brute_force") else {
        return;
    };
    for name in SPD_SCENES {
        check(&shared, &format!("spd/{name}.nff"), 24, 18, 100);
    }
    check(&shared, "spd/balls5.nff", 12, 9, 20);
}

#[test]
fn meshes_agree_with_brute_force() {
    let Some(shared) = shared_dir("meshes_agree_with_brute_force") else {
        return;
    };
    for name in [
        "npm-bunny.obj",
        "duck.obj",
        "gltf/pmndrs-suzi.glb",
        "gltf/BoxTextured-glTF/BoxTextured.gltf",
    ] {
        check(&shared, &format!("meshes/{name}"), 24, 18, 100);
    }
    for name in [
        "cgal-bunny00.obj",
        "cgal-armadillo.obj",
        "samurai_monastry.obj",
        "gltf/2CylinderEngine.glb",
    ] {
        check(&shared, &format!("meshes/{name}"), 10, 8, 20);
    }
}
