//! Embree scenes of triangles and spheres, for the SPD bench (`benches/spd.rs`): triangles as a
//! triangle mesh, spheres as Embree's own sphere primitive (`RTC_GEOMETRY_TYPE_SPHERE_POINT`),
//! one geometry each, medium build quality, single rays. Hits are given back as indices into
//! the caller's shapes.

use std::os::raw::c_int;

use bvhrender::geometry::{Ray, Shape};

use super::*;

const RTC_GEOMETRY_TYPE_SPHERE_POINT: c_int = 50;
const RTC_FORMAT_FLOAT4: c_int = 0x9004;

/// A committed scene over shapes, with each geometry's primitive → shape index map.
pub struct MixedScene {
    scene: Scene,
    /// Per geometry id: the shape index of each of its primitives.
    shape_of: Vec<Vec<u32>>,
}

impl Device {
    /// A committed scene of `shapes`' triangles and spheres. Panics on a cone: Embree has no
    /// open cone (the bench does not run Embree on cone scenes).
    pub fn mixed_scene(&self, shapes: &[Shape]) -> MixedScene {
        let mut tris = Vec::new();
        let mut spheres = Vec::new();
        for (i, s) in shapes.iter().enumerate() {
            match s {
                Shape::Triangle(t) => tris.push((*t, i as u32)),
                Shape::Sphere(s) => spheres.push((*s, i as u32)),
                Shape::Cone(_) => panic!("Embree has no open cone (shape {i})"),
            }
        }
        let mut shape_of = Vec::new();
        // SAFETY: the buffers are allocated by Embree with the sizes written below and filled
        // within them; every handle is released (geometries right after attaching, as the
        // scene holds a reference; the scene by `Scene`'s drop).
        unsafe {
            let scene = rtcNewScene(self.0);
            rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_MEDIUM);
            if !tris.is_empty() {
                let geom = triangle_geometry(self.0, tris.iter().map(|(t, _)| t));
                attach(
                    scene,
                    geom,
                    &mut shape_of,
                    tris.iter().map(|&(_, i)| i).collect(),
                );
            }
            if !spheres.is_empty() {
                let geom = rtcNewGeometry(self.0, RTC_GEOMETRY_TYPE_SPHERE_POINT);
                let v = rtcSetNewGeometryBuffer(
                    geom,
                    RTC_BUFFER_TYPE_VERTEX,
                    0,
                    RTC_FORMAT_FLOAT4,
                    16,
                    spheres.len(),
                ) as *mut f32;
                assert!(!v.is_null(), "rtcSetNewGeometryBuffer failed");
                for (i, (s, _)) in spheres.iter().enumerate() {
                    let row = [s.center.x, s.center.y, s.center.z, s.radius];
                    for (k, x) in row.into_iter().enumerate() {
                        *v.add(4 * i + k) = x;
                    }
                }
                attach(
                    scene,
                    geom,
                    &mut shape_of,
                    spheres.iter().map(|&(_, i)| i).collect(),
                );
            }
            rtcCommitScene(scene);
            let err = rtcGetDeviceError(self.0);
            assert_eq!(err, 0, "Embree error {err}");
            MixedScene {
                scene: Scene(scene),
                shape_of,
            }
        }
    }
}

/// Commits `geom`, attaches it to `scene` and records its primitives' shape indices.
///
/// # Safety
/// `scene` and `geom` are live handles of one device, `geom`'s buffers filled.
unsafe fn attach(
    scene: RTCScene,
    geom: RTCGeometry,
    shape_of: &mut Vec<Vec<u32>>,
    indices: Vec<u32>,
) {
    // SAFETY: forwarded from the caller.
    let id = unsafe {
        rtcCommitGeometry(geom);
        let id = rtcAttachGeometry(scene, geom);
        rtcReleaseGeometry(geom);
        id
    } as usize;
    if shape_of.len() <= id {
        shape_of.resize(id + 1, Vec::new());
    }
    shape_of[id] = indices;
}

impl MixedScene {
    /// The closest hit `(t, shape index)` in `[t_min, t_max]`, Embree's own tests.
    #[inline]
    pub fn closest_hit(&self, r: &Ray) -> Option<(f32, u32)> {
        let rh = self.scene.intersect1(r);
        let geom = rh.hit.geom_id as usize;
        (rh.hit.geom_id != RTC_INVALID_GEOMETRY_ID)
            .then(|| (rh.ray.tfar, self.shape_of[geom][rh.hit.prim_id as usize]))
    }

    /// Whether anything is hit in `[t_min, t_max]`.
    #[inline]
    pub fn any_hit(&self, r: &Ray) -> bool {
        self.scene.any_hit(r)
    }
}
