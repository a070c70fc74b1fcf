//! The matrix of a glTF camera node; shared by `tests/common/gltf.rs` and
//! `examples/instances.rs` (which includes this file by path).

use glam::{Mat4, Vec3};

/// The node of a glTF camera (x right, y up, looking down −z) at `eye`, looking at the origin
/// with y up.
pub fn camera_at(eye: Vec3) -> Mat4 {
    let forward = (Vec3::ZERO - eye).normalize();
    let right = forward.cross(Vec3::Y).normalize();
    let up = right.cross(forward);
    Mat4::from_cols(
        right.extend(0.0),
        up.extend(0.0),
        (-forward).extend(0.0),
        eye.extend(1.0),
    )
}
