//! Two-level trees for the instancing tests: placements covering every kind of affine map,
//! and the tree over fast-path BLASes.

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::instance::{Instance, TwoLevelBvh, WideBlas};
use bvhrender::bvh::wide::WideParams;
use bvhrender::geometry::Triangle;
use glam::{Affine3A, Quat, Vec3};

use super::Rng;

/// Placement `i` of a set: a random rotation; a non-uniform scale in [0.4, 2]³, mirrored in x
/// for `i % 3 == 1` (a negative determinant) and made uniform where `uniform`, times `scale`;
/// a translation in [-6, 6]³ · `scale` + `offset`; and for `i % 4 == 3` a shear, so that the
/// set holds general affine maps, not only similarities.
pub fn placement(rng: &mut Rng, i: usize, uniform: bool, scale: f32, offset: Vec3) -> Affine3A {
    let rot = Quat::from_axis_angle(rng.unit(), rng.range(0.0, std::f32::consts::TAU));
    let mut s = Vec3::new(
        rng.range(0.4, 2.0),
        rng.range(0.4, 2.0),
        rng.range(0.4, 2.0),
    );
    if i % 3 == 1 {
        s.x = -s.x;
    }
    if uniform {
        s = Vec3::splat(s.y.abs());
    }
    let at = rng.vec3(-6.0, 6.0) * scale + offset;
    let m = Affine3A::from_scale_rotation_translation(s * scale, rot, at);
    if i % 4 == 3 {
        m * Affine3A::from_cols_array(&[
            1.0, 0.3, 0.0, 0.0, 1.0, -0.2, 0.1, 0.0, 1.0, 0.0, 0.0, 0.0,
        ])
    } else {
        m
    }
}

/// The two-level tree over fast-path BLASes of `meshes` (leaves as the fast path builds
/// them), its TLAS built by `builder`.
pub fn wide_two_level(
    meshes: &[Vec<Triangle>],
    instances: &[Instance],
    builder: BuilderKind,
) -> TwoLevelBvh<WideBlas> {
    let blases = meshes
        .iter()
        .map(|m| WideBlas::build(m, &WideParams::fast_build().build_params).unwrap())
        .collect();
    TwoLevelBvh::build(blases, instances, builder, &BuildParams::new()).unwrap()
}
