//! A scene and its view scaled together, for measuring precision at other magnitudes; shared
//! by `tests/precision.rs` and `examples/precision.rs` (which includes this file by path).

use bvhrender::geometry::{Ray, Shape};
use bvhrender::render::camera::Camera;
use bvhrender::scene::CameraSpec;
use glam::Vec3;

/// `shapes` and the view `spec` scaled by `scale` about the origin, and the primary rays of a
/// `size` image of the scaled view, row by row.
pub fn scaled_view(
    shapes: &[Shape],
    spec: &CameraSpec,
    scale: f32,
    size: (u32, u32),
) -> (Vec<Shape>, Vec<Ray>) {
    let shapes = shapes
        .iter()
        .map(|s| s.transformed(scale, Vec3::ZERO))
        .collect();
    let spec = CameraSpec {
        from: spec.from * scale,
        at: spec.at * scale,
        ..*spec
    };
    let camera = Camera::from_spec(&spec, size).expect("the scene's camera is valid");
    let rays = (0..size.1)
        .flat_map(|y| (0..size.0).map(move |x| camera.ray(x, y)))
        .collect();
    (shapes, rays)
}
