//! A minimal binding of Embree 3 (Debian's `libembree-dev`, 3.13) for the comparison bench:
//! one triangle mesh, one scene of medium build quality, single rays. Bench-only code behind
//! the `bench-embree` feature (`cargo bench --features bench-embree --bench compare`).
//!
//! Only the calls the bench needs are declared, with the layouts of `rtcore_ray.h` and
//! `rtcore_common.h` for `RTC_MAX_INSTANCE_LEVEL_COUNT == 1` and `RTC_MIN_WIDTH == 0`
//! (Debian's build; see `rtcore_config.h`). `rtcInitIntersectContext` is an inline function
//! in the header, so it is reimplemented here.

use std::ffi::c_void;
use std::os::raw::{c_char, c_int, c_uint};

use bvhrender::geometry::{Ray, Triangle};

#[allow(dead_code)]
mod mixed;

#[allow(non_camel_case_types)]
type RTCDevice = *mut c_void;
#[allow(non_camel_case_types)]
type RTCScene = *mut c_void;
#[allow(non_camel_case_types)]
type RTCGeometry = *mut c_void;

const RTC_GEOMETRY_TYPE_TRIANGLE: c_int = 0;
const RTC_BUFFER_TYPE_INDEX: c_int = 0;
const RTC_BUFFER_TYPE_VERTEX: c_int = 1;
const RTC_FORMAT_UINT3: c_int = 0x5003;
const RTC_FORMAT_FLOAT3: c_int = 0x9003;
const RTC_BUILD_QUALITY_MEDIUM: c_int = 1;
/// `RTC_SCENE_FLAG_ROBUST` of `rtcore_scene.h`: raw vertices, the Plücker test and a
/// conservative box test.
const RTC_SCENE_FLAG_ROBUST: c_int = 1 << 2;
const RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT: c_int = 0;
const RTC_INVALID_GEOMETRY_ID: c_uint = u32::MAX;

/// `struct RTCIntersectContext` (one instance level, no minimum width).
#[repr(C)]
struct RTCIntersectContext {
    flags: c_int,
    filter: *const c_void,
    inst_id: [c_uint; 1],
}

/// `struct RTCRay`.
#[repr(C, align(16))]
#[derive(Clone, Copy)]
struct RTCRay {
    org: [f32; 3],
    tnear: f32,
    dir: [f32; 3],
    time: f32,
    tfar: f32,
    mask: c_uint,
    id: c_uint,
    flags: c_uint,
}

/// `struct RTCHit`.
#[repr(C, align(16))]
#[derive(Clone, Copy)]
struct RTCHit {
    ng: [f32; 3],
    u: f32,
    v: f32,
    prim_id: c_uint,
    geom_id: c_uint,
    inst_id: [c_uint; 1],
}

/// `struct RTCRayHit`.
#[repr(C)]
#[derive(Clone, Copy)]
struct RTCRayHit {
    ray: RTCRay,
    hit: RTCHit,
}

/// `struct RTCRay16`: twelve rows of sixteen lanes.
#[repr(C, align(64))]
#[derive(Clone, Copy)]
struct RTCRay16 {
    /// `org_x, org_y, org_z, tnear, dir_x, dir_y, dir_z, time, tfar`.
    f: [[f32; 16]; 9],
    mask: [c_uint; 16],
    id: [c_uint; 16],
    flags: [c_uint; 16],
}

/// `struct RTCHit16`.
#[repr(C, align(64))]
#[derive(Clone, Copy)]
struct RTCHit16 {
    /// `Ng_x, Ng_y, Ng_z, u, v`.
    f: [[f32; 16]; 5],
    prim_id: [c_uint; 16],
    geom_id: [c_uint; 16],
    inst_id: [[c_uint; 16]; 1],
}

/// `struct RTCRayHit16`.
#[repr(C)]
#[derive(Clone, Copy)]
struct RTCRayHit16 {
    ray: RTCRay16,
    hit: RTCHit16,
}

const RTC_INTERSECT_CONTEXT_FLAG_COHERENT: c_int = 1;

#[link(name = "embree3")]
extern "C" {
    fn rtcIntersect16(
        valid: *const c_int,
        scene: RTCScene,
        context: *mut RTCIntersectContext,
        rayhit: *mut RTCRayHit16,
    );
    fn rtcOccluded16(
        valid: *const c_int,
        scene: RTCScene,
        context: *mut RTCIntersectContext,
        ray: *mut RTCRay16,
    );
}

/// Sixteen (or fewer: the rest invalid) rays as Embree's packet and its `valid` mask.
fn rtc_ray16(rays: &[Ray]) -> (RTCRay16, [c_int; 16]) {
    let mut p = RTCRay16 {
        f: [[0.0; 16]; 9],
        mask: [u32::MAX; 16],
        id: [0; 16],
        flags: [0; 16],
    };
    let mut valid = [0; 16];
    for (i, r) in rays.iter().enumerate().take(16) {
        let row = [
            r.origin.x, r.origin.y, r.origin.z, r.t_min, r.dir.x, r.dir.y, r.dir.z, 0.0, r.t_max,
        ];
        for (k, x) in row.into_iter().enumerate() {
            p.f[k][i] = x;
        }
        valid[i] = -1;
    }
    (p, valid)
}

impl Scene {
    /// Closest hits `(t, primitive)` of `rays` in packets of sixteen (`rtcIntersect16`, the
    /// context flagged coherent): a renderer's 4×4 tiles.
    pub fn closest_hits16(&self, rays: &[Ray], out: &mut [Option<(f32, u32)>]) {
        for (group, out) in rays.chunks(16).zip(out.chunks_mut(16)) {
            let (ray, valid) = rtc_ray16(group);
            let mut rh = RTCRayHit16 {
                ray,
                hit: RTCHit16 {
                    f: [[0.0; 16]; 5],
                    prim_id: [RTC_INVALID_GEOMETRY_ID; 16],
                    geom_id: [RTC_INVALID_GEOMETRY_ID; 16],
                    inst_id: [[RTC_INVALID_GEOMETRY_ID; 16]],
                },
            };
            let mut ctx = init_context();
            ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
            // SAFETY: valid scene, context, 64-byte aligned packet and a mask of 16 ints.
            unsafe { rtcIntersect16(valid.as_ptr(), self.0, &mut ctx, &mut rh) };
            for (i, o) in out.iter_mut().enumerate() {
                *o = (rh.hit.geom_id[i] != RTC_INVALID_GEOMETRY_ID)
                    .then_some((rh.ray.f[8][i], rh.hit.prim_id[i]));
            }
        }
    }

    /// Occlusion of `rays` in packets of sixteen (`rtcOccluded16`, coherent).
    pub fn any_hits16(&self, rays: &[Ray], out: &mut [bool]) {
        for (group, out) in rays.chunks(16).zip(out.chunks_mut(16)) {
            let (mut ray, valid) = rtc_ray16(group);
            let mut ctx = init_context();
            ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
            // SAFETY: as in `closest_hits16`.
            unsafe { rtcOccluded16(valid.as_ptr(), self.0, &mut ctx, &mut ray) };
            for (i, o) in out.iter_mut().enumerate() {
                *o = ray.f[8][i] == f32::NEG_INFINITY;
            }
        }
    }
}

#[link(name = "embree3")]
extern "C" {
    fn rtcNewDevice(config: *const c_char) -> RTCDevice;
    fn rtcReleaseDevice(device: RTCDevice);
    fn rtcGetDeviceError(device: RTCDevice) -> c_int;
    fn rtcNewScene(device: RTCDevice) -> RTCScene;
    fn rtcReleaseScene(scene: RTCScene);
    fn rtcNewGeometry(device: RTCDevice, kind: c_int) -> RTCGeometry;
    fn rtcReleaseGeometry(geometry: RTCGeometry);
    fn rtcSetNewGeometryBuffer(
        geometry: RTCGeometry,
        kind: c_int,
        slot: c_uint,
        format: c_int,
        stride: usize,
        count: usize,
    ) -> *mut c_void;
    fn rtcCommitGeometry(geometry: RTCGeometry);
    fn rtcAttachGeometry(scene: RTCScene, geometry: RTCGeometry) -> c_uint;
    fn rtcSetSceneBuildQuality(scene: RTCScene, quality: c_int);
    fn rtcSetSceneFlags(scene: RTCScene, flags: c_int);
    fn rtcCommitScene(scene: RTCScene);
    fn rtcIntersect1(scene: RTCScene, context: *mut RTCIntersectContext, rayhit: *mut RTCRayHit);
    fn rtcOccluded1(scene: RTCScene, context: *mut RTCIntersectContext, ray: *mut RTCRay);
}

/// `rtcInitIntersectContext`, an inline function of `rtcore_common.h`.
fn init_context() -> RTCIntersectContext {
    RTCIntersectContext {
        flags: RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT,
        filter: std::ptr::null(),
        inst_id: [RTC_INVALID_GEOMETRY_ID],
    }
}

/// An Embree device (`threads=N`: Embree's build runs on its own TBB threads).
pub struct Device(RTCDevice);

// SAFETY: Embree devices and committed scenes are thread-safe for queries.
unsafe impl Send for Device {}
unsafe impl Sync for Device {}

impl Device {
    /// A device building with `threads` threads.
    pub fn new(threads: usize) -> Self {
        let config = std::ffi::CString::new(format!("threads={threads}")).unwrap();
        // SAFETY: a valid C string; a null device is checked.
        let d = unsafe { rtcNewDevice(config.as_ptr()) };
        assert!(!d.is_null(), "rtcNewDevice failed");
        Device(d)
    }

    /// A committed scene of one triangle mesh, medium build quality (Embree's default
    /// two-level-free static BVH, `RTC_BUILD_QUALITY_MEDIUM`).
    pub fn scene(&self, tris: &[Triangle]) -> Scene {
        self.scene_with(tris, false)
    }

    /// [`Device::scene`], in Embree's robust mode (`RTC_SCENE_FLAG_ROBUST`) where `robust`.
    pub fn scene_with(&self, tris: &[Triangle], robust: bool) -> Scene {
        // SAFETY: the buffers are allocated by Embree with the sizes written below; every
        // handle is released on drop (the geometry right after attaching, as the scene holds
        // a reference).
        unsafe {
            let scene = rtcNewScene(self.0);
            rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_MEDIUM);
            if robust {
                rtcSetSceneFlags(scene, RTC_SCENE_FLAG_ROBUST);
            }
            let geom = triangle_geometry(self.0, tris.iter());
            rtcCommitGeometry(geom);
            rtcAttachGeometry(scene, geom);
            rtcReleaseGeometry(geom);
            rtcCommitScene(scene);
            let err = rtcGetDeviceError(self.0);
            assert_eq!(err, 0, "Embree error {err}");
            Scene(scene)
        }
    }
}

/// A new triangle-mesh geometry of `tris` (three vertices of its own each), its buffers
/// filled; not yet committed.
///
/// # Safety
/// `device` is a live device handle.
unsafe fn triangle_geometry<'a>(
    device: RTCDevice,
    tris: impl ExactSizeIterator<Item = &'a Triangle>,
) -> RTCGeometry {
    // SAFETY: forwarded from the caller; the buffers are allocated by Embree with the sizes
    // written here and filled within them.
    unsafe {
        let geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
        let n = tris.len();
        let v = rtcSetNewGeometryBuffer(
            geom,
            RTC_BUFFER_TYPE_VERTEX,
            0,
            RTC_FORMAT_FLOAT3,
            12,
            3 * n,
        ) as *mut f32;
        let idx = rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 12, n)
            as *mut u32;
        assert!(
            !v.is_null() && !idx.is_null(),
            "rtcSetNewGeometryBuffer failed"
        );
        for (i, t) in tris.enumerate() {
            for (k, p) in t.v.iter().enumerate() {
                for axis in 0..3 {
                    *v.add(9 * i + 3 * k + axis) = p[axis];
                }
                *idx.add(3 * i + k) = (3 * i + k) as u32;
            }
        }
        geom
    }
}

impl Drop for Device {
    fn drop(&mut self) {
        // SAFETY: the handle came from rtcNewDevice; scenes hold their own references.
        unsafe { rtcReleaseDevice(self.0) }
    }
}

/// A committed Embree scene.
pub struct Scene(RTCScene);

// SAFETY: a committed scene is read-only for rtcIntersect1/rtcOccluded1, from any thread.
unsafe impl Send for Scene {}
unsafe impl Sync for Scene {}

fn rtc_ray(r: &Ray) -> RTCRay {
    RTCRay {
        org: r.origin.to_array(),
        tnear: r.t_min,
        dir: r.dir.to_array(),
        time: 0.0,
        tfar: r.t_max,
        mask: u32::MAX,
        id: 0,
        flags: 0,
    }
}

impl Scene {
    /// The closest hit `(t, primitive)` in `[t_min, t_max]`, Embree's own (not watertight)
    /// triangle test, both faces.
    #[inline]
    pub fn closest_hit(&self, r: &Ray) -> Option<(f32, u32)> {
        let rh = self.intersect1(r);
        (rh.hit.geom_id != RTC_INVALID_GEOMETRY_ID).then_some((rh.ray.tfar, rh.hit.prim_id))
    }

    /// `rtcIntersect1` of one ray: Embree's ray-hit record (`geom_id` invalid on a miss).
    #[inline]
    fn intersect1(&self, r: &Ray) -> RTCRayHit {
        let mut rh = RTCRayHit {
            ray: rtc_ray(r),
            hit: RTCHit {
                ng: [0.0; 3],
                u: 0.0,
                v: 0.0,
                prim_id: RTC_INVALID_GEOMETRY_ID,
                geom_id: RTC_INVALID_GEOMETRY_ID,
                inst_id: [RTC_INVALID_GEOMETRY_ID],
            },
        };
        let mut ctx = init_context();
        // SAFETY: valid scene, context and ray-hit structures.
        unsafe { rtcIntersect1(self.0, &mut ctx, &mut rh) };
        rh
    }

    /// Whether anything is hit in `[t_min, t_max]`.
    #[inline]
    pub fn any_hit(&self, r: &Ray) -> bool {
        let mut ray = rtc_ray(r);
        let mut ctx = init_context();
        // SAFETY: valid scene, context and ray structures.
        unsafe { rtcOccluded1(self.0, &mut ctx, &mut ray) };
        // Embree sets tfar to -inf for an occluded ray.
        ray.tfar == f32::NEG_INFINITY
    }
}

impl Drop for Scene {
    fn drop(&mut self) {
        // SAFETY: the handle came from rtcNewScene.
        unsafe { rtcReleaseScene(self.0) }
    }
}
