//! The scenes of the comparison, and the rays of their groups as the renderer makes them.

use std::path::PathBuf;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::volume::Aabb;
use bvhrender::bvh::Bvh;
use bvhrender::geometry::{Primitive, Ray, Triangle};
use bvhrender::render::camera::{auto_frame, Camera, CameraOverride, AUTO_FOV_DEGREES};
use bvhrender::render::shade::default_light;
use bvhrender::scene;

use super::support::view_rays;
use super::{wanted, BATCH_GROUPS, QUERY_GROUPS};

// The mesh refinement `tests/wide_threads.rs` builds its large scene with.
#[path = "../../tests/common/subdivide.rs"]
mod subdivide;
use subdivide::subdivide;

/// One scene: its triangles and the rays of its two query groups.
pub struct Bench {
    pub name: String,
    pub tris: Vec<Triangle>,
    pub primary: Vec<Ray>,
    pub shadow: Vec<Ray>,
}

fn shared() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared");
    dir.is_dir().then_some(dir)
}

fn bounds(tris: &[Triangle]) -> Aabb {
    tris.iter().fold(Aabb::EMPTY, |b, t| b.union(t.bounds()))
}

pub fn load_scenes(filters: &[String]) -> Vec<Bench> {
    let Some(shared) = shared() else {
        eprintln!("compare: ../shared is absent: no scenes to benchmark");
        return Vec::new();
    };
    let only: Option<Vec<String>> = std::env::var("COMPARE_SCENES")
        .ok()
        .map(|s| s.split(',').map(str::to_owned).collect());
    let want = |name: &str| {
        only.as_ref().is_none_or(|o| o.iter().any(|s| s == name))
            && ["build"]
                .into_iter()
                .chain(QUERY_GROUPS.map(|(g, _)| g))
                .chain(BATCH_GROUPS)
                .any(|g| wanted(&format!("{g}/{name}"), filters))
    };
    let meshes: [(&str, &str); 4] = [
        ("bunny", "meshes/cgal-bunny00.obj"),
        ("armadillo", "meshes/cgal-armadillo.obj"),
        ("samurai", "meshes/samurai_monastry.obj"),
        ("gears", "spd/gears.nff"),
    ];
    let mut out = Vec::new();
    let mut bunny: Option<Vec<Triangle>> = None;
    let series = ["bunny-x4", "bunny-x16", "bunny-x16-close"];
    for (name, file) in meshes {
        let views: Vec<_> = CLOSE_VIEWS
            .iter()
            .filter(|v| v.1 == name && want(v.0))
            .collect();
        let needed =
            want(name) || !views.is_empty() || (name == "bunny" && series.iter().any(|s| want(s)));
        if !needed {
            continue;
        }
        let path = shared.join(file);
        let scene = match scene::load(&path) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("compare: {name} skipped: {e}");
                continue;
            }
        };
        let tris = scene.triangles();
        if name == "bunny" {
            bunny = Some(tris.clone());
        }
        for (view, _, camera) in views {
            let spec = close_view(camera, &tris);
            out.push(prepare(
                view,
                tris.clone(),
                Some(&scene),
                Some(spec),
                (640, 480),
            ));
        }
        if want(name) {
            out.push(prepare(name, tris, Some(&scene), None, (640, 480)));
        }
    }
    if let Some(base) = bunny {
        let x4 = subdivide(&base);
        if want("bunny-x16") || want("bunny-x16-close") {
            let x16 = subdivide(&x4);
            if want("bunny-x16-close") {
                let spec = close_view(CLOSE_VIEWS[0].2, &x16);
                out.push(prepare(
                    "bunny-x16-close",
                    x16.clone(),
                    None,
                    Some(spec),
                    (640, 480),
                ));
            }
            if want("bunny-x16") {
                out.push(prepare("bunny-x16", x16, None, None, (320, 240)));
            }
        }
        if want("bunny-x4") {
            out.push(prepare("bunny-x4", x4, None, None, (640, 480)));
        }
    }
    out
}

/// Close views, where most camera rays hit (the framed views above miss with ~83 % of
/// them): `(scene name, mesh, camera)`, the camera as `--camera` takes it. The bunny and
/// samurai views are the ones the speed issue measured on; the armadillo's eye is inside
/// its bounding sphere, looking at the chest; the samurai interior stands among the
/// buildings, surrounded by geometry in every direction.
const CLOSE_VIEWS: [(&str, &str, &str); 6] = [
    ("bunny-close", "bunny", "from=0.1,0.15,0.95 at=0,0,0 fov=50"),
    (
        "armadillo-close",
        "armadillo",
        "from=30,60,90 at=0,30,0 fov=50",
    ),
    ("samurai-close", "samurai", "from=30,12,40 at=0,5,0 fov=60"),
    (
        "samurai-interior",
        "samurai",
        "from=-5,4,5 at=20,3,-10 fov=70",
    ),
    // Two views no kernel change was tuned on (picked before any measurement): the armadillo
    // from behind and below, the monastery from a street corner.
    (
        "armadillo-back",
        "armadillo",
        "from=-40,20,-70 at=0,45,0 fov=45",
    ),
    (
        "samurai-street",
        "samurai",
        "from=-20,3,25 at=10,5,-5 fov=65",
    ),
];

/// The camera of a close view: the automatic framing with the view's fields replacing its own.
fn close_view(camera: &str, tris: &[Triangle]) -> bvhrender::scene::CameraSpec {
    let framed = auto_frame(bounds(tris), AUTO_FOV_DEGREES, (640, 480)).unwrap();
    camera.parse::<CameraOverride>().unwrap().apply(framed)
}

fn prepare(
    name: &str,
    tris: Vec<Triangle>,
    scene: Option<&scene::Scene>,
    view: Option<bvhrender::scene::CameraSpec>,
    size: (u32, u32),
) -> Bench {
    let spec = view
        .or_else(|| scene.and_then(|s| s.camera))
        .unwrap_or_else(|| auto_frame(bounds(&tris), AUTO_FOV_DEGREES, size).unwrap());
    let camera = Camera::from_spec(&spec, size).unwrap();
    let light = scene
        .and_then(|s| s.lights.first().map(|l| l.kind))
        .unwrap_or(default_light(&camera).kind);
    let reference = Bvh::<Aabb>::build(&tris, BuilderKind::BinnedSah, &BuildParams::new()).unwrap();
    let (primary, shadow) = view_rays(&tris, &camera, Some(light), &reference);
    eprintln!(
        "compare: {name}: {} triangles, {} primary rays, {} shadow rays",
        tris.len(),
        primary.len(),
        shadow.len()
    );
    Bench {
        name: name.to_owned(),
        tris,
        primary,
        shadow,
    }
}

/// The camera's rays of a 4:3 frame (scanline order) regrouped into 4×4 tiles, as a renderer
/// passes them to a batch query.
pub fn batch_tiles(rays: &[Ray]) -> Vec<Ray> {
    let width = ((rays.len() as f64 * 4.0 / 3.0).sqrt().round()) as usize;
    let height = rays.len() / width.max(1);
    let mut out = Vec::with_capacity(rays.len());
    for ty in (0..height).step_by(4) {
        for tx in (0..width).step_by(4) {
            for y in ty..(ty + 4).min(height) {
                for x in tx..(tx + 4).min(width) {
                    out.push(rays[y * width + x]);
                }
            }
        }
    }
    out
}
