//! Shading: Lambert diffuse with hard shadows and a little ambient light.
//!
//! A hit point `p` with material reflectance `ρ` gets
//!
//! ```text
//! colour = ρ · AMBIENT  +  Σ_lights visible  ρ · light.color · max(0, n_s · l)
//! ```
//!
//! where `l` is the unit direction towards the light and `n_s` the shading normal. No distance
//! falloff is applied (NFF's lights have "no particular" intensity). A light counts as visible
//! when it lies on the side of the surface the primary ray came from and, with shadows on, a
//! shadow ray towards it hits nothing (any-hit query). Scenes without lights get
//! [`default_light`].

use glam::Vec3;

use super::camera::Camera;
use crate::geometry::{offset_ray_origin, Hit, Primitive, Ray, Shape};
use crate::scene::{Light, LightKind, Material, Scene};

/// The ambient term: the fraction of a material's colour that shows without any light, so
/// that shadowed parts are dark but not black and their shape still reads.
pub const AMBIENT: f32 = 0.1;

/// Shadow rays towards a point light stop at this fraction of the distance, so that a light
/// placed exactly on a surface is not shadowed by that surface.
pub const POINT_LIGHT_REACH: f32 = 1.0 - 1e-4;

/// Shadow rays search `t > 0`, not `t ≥ 0`: the smallest positive f32. From an offset origin
/// just above a flat triangle, the watertight test can round the true (tiny, negative) `t`
/// of the surface behind the origin to `-0.0`, which `t ≥ 0` would count as a hit — and only
/// brute force would see it, since the triangle's flat box lies behind the ray's start.
pub const SHADOW_T_MIN: f32 = f32::from_bits(1);

/// The light of scenes that have none: a white directional light from over the camera's left
/// shoulder — from behind the eye, up along the image's up axis and a little to the left — so
/// that surfaces facing the camera are lit and the shadows fall down and to the right, visible.
pub fn default_light(camera: &Camera) -> Light {
    let towards_light = (-camera.forward() + camera.up() - 0.5 * camera.right()).normalize();
    Light {
        kind: LightKind::Directional(-towards_light),
        color: Vec3::ONE,
    }
}

/// Everything shading needs besides the hit: the lights, the background, the switches.
#[derive(Clone, Debug, PartialEq)]
pub struct Lighting {
    /// The scene's lights, or [`default_light`] if it has none.
    pub lights: Vec<Light>,
    /// The colour of rays that hit nothing (linear RGB): the scene's, else black.
    pub background: Vec3,
    /// Whether shadow rays are cast.
    pub shadows: bool,
}

impl Lighting {
    /// The lighting of `scene` seen by `camera`.
    pub fn for_scene(scene: &Scene, camera: &Camera, shadows: bool) -> Self {
        let lights = if scene.lights.is_empty() {
            vec![default_light(camera)]
        } else {
            scene.lights.clone()
        };
        Self {
            lights,
            background: scene.background.unwrap_or(Vec3::ZERO),
            shadows,
        }
    }
}

/// Unit direction towards the light from `p`, and the range a shadow ray may search.
fn towards(light: &Light, p: Vec3) -> Option<(Vec3, f32)> {
    match light.kind {
        LightKind::Point(at) => {
            let d = at - p;
            let distance = d.length();
            Some((d.try_normalize()?, distance * POINT_LIGHT_REACH))
        }
        LightKind::Directional(dir) => Some((-dir.try_normalize()?, f32::INFINITY)),
    }
}

/// What shading asks of the scene about a hit, by the hit's primitive id (an index into the
/// flattened scene): its material, its point, its vertex normals. A flattened [`Scene`]
/// answers from its arrays; an instanced one (`render::instanced`) from the mesh and the
/// placement the id names, with the same answers.
pub(crate) trait Surfaces: Sync {
    /// The material of primitive `prim` (the default one for an id without a valid index).
    fn material(&self, prim: u32) -> Material;
    /// The world point of `hit` on `ray` and a bound on its error per component
    /// ([`Primitive::hit_point`]).
    fn hit_point(&self, ray: &Ray, hit: &Hit) -> (Vec3, Vec3);
    /// The world per-vertex normals of triangle `prim`, in the order `hit.u`, `hit.v` weigh
    /// them; `None` for a primitive that is no triangle or a scene without normals.
    fn vertex_normals(&self, prim: u32) -> Option<[Vec3; 3]>;
}

impl Surfaces for Scene {
    fn material(&self, prim: u32) -> Material {
        self.material_of
            .get(prim as usize)
            .and_then(|&m| self.materials.get(m as usize))
            .copied()
            .unwrap_or_default()
    }
    fn hit_point(&self, ray: &Ray, hit: &Hit) -> (Vec3, Vec3) {
        self.shapes[hit.prim as usize].hit_point(ray, &hit.prim_hit())
    }
    fn vertex_normals(&self, prim: u32) -> Option<[Vec3; 3]> {
        let shape = self.shapes.get(prim as usize)?;
        if !matches!(shape, Shape::Triangle(_)) {
            return None;
        }
        self.vertex_normals.as_ref()?.get(prim as usize).copied()
    }
}

/// The interpolated vertex normal of a triangle hit (`hit.u`, `hit.v` weigh vertices 1 and
/// 2), turned to the side of `facing`; `None` when the scene gives no usable normals.
fn interpolated_normal<S: Surfaces + ?Sized>(scene: &S, hit: &Hit, facing: Vec3) -> Option<Vec3> {
    let [n0, n1, n2] = scene.vertex_normals(hit.prim)?;
    let n = (n0 * (1.0 - hit.u - hit.v) + n1 * hit.u + n2 * hit.v).try_normalize()?;
    // Normals given per vertex may point to either side; shading needs the viewer's side.
    Some(if n.dot(facing) < 0.0 { -n } else { n })
}

/// The colour of the primary `ray`'s closest `hit`. `occluded` answers shadow rays (it is
/// the caller's any-hit query, counting as it likes).
pub fn shade(
    scene: &Scene,
    lighting: &Lighting,
    ray: &Ray,
    hit: &Hit,
    mut occluded: impl FnMut(&Ray) -> bool,
) -> Vec3 {
    shade_lights(scene, lighting, ray, hit, |_, r| occluded(r))
}

/// [`shade`], telling `occluded` which light (its index in [`Lighting::lights`]) each shadow
/// ray goes to. The calls depend only on the hit, never on the answers: a caller that traces
/// shadow rays in batches uses [`light_terms`] instead, which gives the same colour.
pub fn shade_lights(
    scene: &Scene,
    lighting: &Lighting,
    ray: &Ray,
    hit: &Hit,
    occluded: impl FnMut(usize, &Ray) -> bool,
) -> Vec3 {
    shade_lights_in(scene, lighting, ray, hit, occluded)
}

/// [`shade_lights`] over any [`Surfaces`].
pub(crate) fn shade_lights_in<S: Surfaces + ?Sized>(
    scene: &S,
    lighting: &Lighting,
    ray: &Ray,
    hit: &Hit,
    mut occluded: impl FnMut(usize, &Ray) -> bool,
) -> Vec3 {
    let mut colour = ambient_in(scene, hit);
    light_terms_in(scene, lighting, ray, hit, |term| {
        let lit = match &term.shadow_ray {
            Some(r) => !occluded(term.light, r),
            None => true,
        };
        if lit {
            colour += term.colour;
        }
    });
    colour
}

/// The ambient part of a hit's colour: where [`shade_lights`]' sum starts.
#[inline]
pub fn ambient_term(scene: &Scene, hit: &Hit) -> Vec3 {
    ambient_in(scene, hit)
}

/// [`ambient_term`] over any [`Surfaces`].
#[inline]
pub(crate) fn ambient_in<S: Surfaces + ?Sized>(scene: &S, hit: &Hit) -> Vec3 {
    scene.material(hit.prim).diffuse * AMBIENT
}

/// What one light adds to a hit's colour unless its shadow ray is occluded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightTerm {
    /// The light's index in [`Lighting::lights`].
    pub light: usize,
    /// The light's term: diffuse × light colour × cosine.
    pub colour: Vec3,
    /// The shadow ray towards it (`None` with shadows off: the term always counts).
    pub shadow_ray: Option<Ray>,
}

/// Calls `each` with the term of every light that faces the primary `ray`'s closest `hit`,
/// in light order. The hit's colour is [`ambient_term`] plus, one by one in that order, the
/// terms whose shadow ray is not occluded — exactly [`shade_lights`]' sum. A caller may keep
/// the terms, trace their shadow rays in batches, and sum afterwards.
pub fn light_terms(
    scene: &Scene,
    lighting: &Lighting,
    ray: &Ray,
    hit: &Hit,
    each: impl FnMut(LightTerm),
) {
    light_terms_in(scene, lighting, ray, hit, each)
}

/// [`light_terms`] over any [`Surfaces`].
pub(crate) fn light_terms_in<S: Surfaces + ?Sized>(
    scene: &S,
    lighting: &Lighting,
    ray: &Ray,
    hit: &Hit,
    mut each: impl FnMut(LightTerm),
) {
    let diffuse = scene.material(hit.prim).diffuse;
    let (p, p_error) = scene.hit_point(ray, hit);
    let geometric = hit.facing(ray.dir);
    let shading = interpolated_normal(scene, hit, geometric).unwrap_or(geometric);
    for (index, light) in lighting.lights.iter().enumerate() {
        let Some((l, reach)) = towards(light, p) else {
            continue;
        };
        // A light behind the surface (as the viewer sees it) is shadowed by the surface itself.
        let cosine = shading.dot(l);
        if geometric.dot(l) <= 0.0 || cosine <= 0.0 {
            continue;
        }
        // The offset uses the geometric normal: the shading normal can point into the surface
        // near silhouettes and would start the ray on the wrong side.
        let shadow_ray = lighting.shadows.then(|| {
            let origin = offset_ray_origin(p, p_error, geometric);
            Ray::with_interval(origin, l, SHADOW_T_MIN, reach)
        });
        each(LightTerm {
            light: index,
            colour: diffuse * light.color * cosine,
            shadow_ray,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Triangle;

    fn floor_scene() -> Scene {
        Scene {
            shapes: vec![Shape::Triangle(Triangle::new(
                Vec3::new(-10.0, -10.0, 0.0),
                Vec3::new(10.0, -10.0, 0.0),
                Vec3::new(0.0, 10.0, 0.0),
            ))],
            material_of: vec![0],
            materials: vec![Material {
                diffuse: Vec3::new(0.5, 0.25, 1.0),
            }],
            ..Scene::default()
        }
    }

    fn hit_from_above(scene: &Scene) -> (Ray, Hit) {
        let ray = Ray::new(Vec3::new(0.0, 0.0, 5.0), -Vec3::Z);
        // The barycentric weights of the origin: shading takes the point from them.
        let hit = Hit {
            t: 5.0,
            prim: 0,
            u: 0.25,
            v: 0.5,
            normal: Vec3::Z,
        };
        assert!(scene.shapes.len() == 1);
        (ray, hit)
    }

    fn lighting(kind: LightKind) -> Lighting {
        Lighting {
            lights: vec![Light {
                kind,
                color: Vec3::ONE,
            }],
            background: Vec3::ZERO,
            shadows: true,
        }
    }

    #[test]
    fn lambert_plus_ambient() {
        let scene = floor_scene();
        let (ray, hit) = hit_from_above(&scene);
        let l = lighting(LightKind::Point(Vec3::new(0.0, 3.0, 3.0)));
        let c = shade(&scene, &l, &ray, &hit, |_| false);
        let cosine = 45f32.to_radians().cos();
        let expect = Vec3::new(0.5, 0.25, 1.0) * (AMBIENT + cosine);
        assert!((c - expect).length() < 1e-5, "{c} vs {expect}");
    }

    #[test]
    fn shadow_rays_start_off_the_surface_and_stop_short_of_the_light() {
        let scene = floor_scene();
        let (ray, hit) = hit_from_above(&scene);
        let l = lighting(LightKind::Point(Vec3::new(0.0, 0.0, 2.0)));
        let mut seen = Vec::new();
        let c = shade(&scene, &l, &ray, &hit, |r| {
            seen.push(*r);
            true
        });
        assert_eq!(c, Vec3::new(0.5, 0.25, 1.0) * AMBIENT);
        let [r] = seen[..] else {
            panic!("one shadow ray expected")
        };
        assert!(r.origin.z > 0.0 && r.origin.z < 1e-3, "{}", r.origin);
        assert_eq!(r.dir, Vec3::Z);
        assert!(r.t_max < 2.0 && r.t_max > 1.999);
    }

    #[test]
    fn a_light_behind_the_surface_casts_no_ray_and_no_light() {
        let scene = floor_scene();
        let (ray, hit) = hit_from_above(&scene);
        let l = lighting(LightKind::Directional(Vec3::Z));
        let c = shade(&scene, &l, &ray, &hit, |_| panic!("no shadow ray expected"));
        assert_eq!(c, Vec3::new(0.5, 0.25, 1.0) * AMBIENT);
    }

    #[test]
    fn directional_shadow_rays_are_unbounded_and_off_skips_them() {
        let scene = floor_scene();
        let (ray, hit) = hit_from_above(&scene);
        let mut l = lighting(LightKind::Directional(-Vec3::Z));
        let mut t_max = 0.0;
        shade(&scene, &l, &ray, &hit, |r| {
            t_max = r.t_max;
            false
        });
        assert_eq!(t_max, f32::INFINITY);
        l.shadows = false;
        let c = shade(&scene, &l, &ray, &hit, |_| panic!("shadows are off"));
        assert!((c - Vec3::new(0.5, 0.25, 1.0) * (1.0 + AMBIENT)).length() < 1e-6);
    }

    #[test]
    fn vertex_normals_are_interpolated_and_turned_to_the_viewer() {
        let mut scene = floor_scene();
        let tilted = Vec3::new(1.0, 0.0, 1.0).normalize();
        // Vertex 1 carries all the weight; its normal points away from the viewer.
        scene.vertex_normals = Some(vec![[Vec3::Z, -tilted, Vec3::Z]]);
        let ray = Ray::new(Vec3::new(0.0, 0.0, 5.0), -Vec3::Z);
        let hit = Hit {
            t: 5.0,
            prim: 0,
            u: 1.0,
            v: 0.0,
            normal: -Vec3::Z,
        };
        let l = lighting(LightKind::Directional(-tilted));
        let c = shade(&scene, &l, &ray, &hit, |_| false);
        let expect = Vec3::new(0.5, 0.25, 1.0) * (1.0 + AMBIENT);
        assert!((c - expect).length() < 1e-5, "{c} vs {expect}");
    }

    #[test]
    fn the_default_light_comes_from_behind_and_above_the_camera() {
        let cam = Camera::new(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, Vec3::Y, 45.0, (9, 9)).unwrap();
        let LightKind::Directional(d) = default_light(&cam).kind else {
            panic!("directional expected")
        };
        assert!(d.dot(cam.forward()) > 0.0, "shines along the view");
        assert!(d.dot(cam.up()) < 0.0, "shines downwards");
        assert!((d.length() - 1.0).abs() < 1e-6);
    }
}
