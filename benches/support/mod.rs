//! What the benches share: the rays of a view, as the renderer casts them.

use bvhrender::bvh::volume::Aabb;
use bvhrender::bvh::Bvh;
use bvhrender::geometry::{offset_ray_origin, Primitive, Ray};
use bvhrender::render::camera::Camera;
use bvhrender::render::shade::{POINT_LIGHT_REACH, SHADOW_T_MIN};
use bvhrender::scene::LightKind;
use glam::Vec3;

/// The primary rays of `camera` and, from each of their first hits (found by `reference`, the
/// generic tree over `prims`) that faces `light`, the shadow ray towards it.
pub fn view_rays<P: Primitive>(
    prims: &[P],
    camera: &Camera,
    light: Option<LightKind>,
    reference: &Bvh<Aabb>,
) -> (Vec<Ray>, Vec<Ray>) {
    let mut primary = Vec::new();
    let mut shadow = Vec::new();
    for y in 0..camera.height() {
        for x in 0..camera.width() {
            let ray = camera.ray(x, y);
            primary.push(ray);
            let (Some(hit), Some(light)) = (reference.closest_hit(prims, &ray), light) else {
                continue;
            };
            let (p, err) = prims[hit.prim as usize].hit_point(&ray, &hit.prim_hit());
            let n = hit.facing(ray.dir);
            let (l, reach) = match light {
                LightKind::Point(at) => {
                    let d = at - p;
                    (d.normalize_or_zero(), d.length() * POINT_LIGHT_REACH)
                }
                LightKind::Directional(d) => (-d.normalize_or_zero(), f32::INFINITY),
            };
            if n.dot(l) <= 0.0 || l == Vec3::ZERO {
                continue;
            }
            let o = offset_ray_origin(p, err, n);
            shadow.push(Ray::with_interval(o, l, SHADOW_T_MIN, reach));
        }
    }
    (primary, shadow)
}
