//! The pinhole camera: one convention for every scene format.
//!
//! # Convention
//!
//! Given an eye `from`, a look-at point `at`, an `up` vector, a vertical field of view `fov`
//! in degrees and an image of `W × H` pixels (both at least 2):
//!
//! ```text
//! w = normalize(at − from)                 forward
//! u = normalize(cross(w, up))              right
//! v = cross(u, w)                          up, perpendicular to the view
//! s = tan(fov / 2) / ((H − 1) / 2)         world units per pixel at distance 1
//! dir(x, y) = normalize(w + (x − (W−1)/2)·s·u + ((H−1)/2 − y)·s·v)
//! ```
//!
//! Pixel `(x, y)` counts x to the right and y downwards from 0, and its ray starts at `from`.
//! This is NFF's definition: `fov` is the angle between the rays through the centres of the
//! top and bottom pixel rows ([`FovSpan::PixelCentres`]). glTF's `yfov` spans the image
//! edges instead ([`FovSpan::ImageEdges`]) and is converted by
//! `tan(fov_c/2) = tan(fov_e/2)·(H−1)/H`. Pixels are square, so the horizontal angle follows
//! from the aspect ratio.
//!
//! # Where the camera comes from
//!
//! 1. The scene's own camera (NFF `v`, a glTF camera node), if it has one;
//! 2. otherwise [`auto_frame`]: the bounds' centre seen from the +z side, up = +y, far enough
//!    that the bounding sphere of the scene's box fits the narrower field of view;
//! 3. then any field given by `--camera` ([`CameraOverride`]) replaces the one from 1 or 2.
//!
//! The image size is `--size`, else the scene's, else [`DEFAULT_SIZE`].

use std::fmt;
use std::str::FromStr;

use glam::Vec3;

use crate::bvh::volume::Aabb;
use crate::geometry::{Primitive, Ray};
use crate::scene::{CameraSpec, FovSpan, Scene};

/// The image size used when neither `--size` nor the scene gives one.
pub const DEFAULT_SIZE: (u32, u32) = (512, 512);
/// The largest width or height accepted: beyond it a frame's buffers no longer fit in memory.
pub const MAX_SIDE: u32 = 16384;
/// The vertical field of view of the automatic framing, in degrees (pixel-centre span).
pub const AUTO_FOV_DEGREES: f32 = 45.0;

/// A camera that cannot make rays.
#[derive(Clone, Debug, PartialEq)]
pub enum CameraError {
    /// Width or height below 2 (the convention divides by `H − 1`).
    TooSmall(u32, u32),
    /// Width or height above [`MAX_SIDE`].
    TooLarge(u32, u32),
    /// A NaN or infinite coordinate or angle.
    NonFinite,
    /// `from` and `at` coincide, so there is no view direction.
    NoViewDirection,
    /// `up` is zero or parallel to the view direction, so "right" is undefined.
    UpAlongView,
    /// The field of view is not strictly between 0 and 180 degrees.
    FieldOfView(f32),
    /// Automatic framing of a scene without finite bounds.
    NothingToFrame,
}

impl fmt::Display for CameraError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CameraError::TooSmall(w, h) => {
                write!(
                    f,
                    "image size {w}x{h} is too small: both sides must be at least 2"
                )
            }
            CameraError::TooLarge(w, h) => {
                write!(
                    f,
                    "image size {w}x{h} is too large: at most {MAX_SIDE} per side"
                )
            }
            CameraError::NonFinite => f.write_str("a camera coordinate is NaN or infinite"),
            CameraError::NoViewDirection => {
                f.write_str("'from' and 'at' are the same point: there is no view direction")
            }
            CameraError::UpAlongView => {
                f.write_str("'up' is zero or parallel to the view direction (at − from)")
            }
            CameraError::FieldOfView(fov) => {
                write!(f, "field of view {fov}° is not between 0 and 180 degrees")
            }
            CameraError::NothingToFrame => {
                f.write_str("the scene has no finite bounds to frame a camera on")
            }
        }
    }
}

impl std::error::Error for CameraError {}

/// Checks an image size against `2 ≤ side ≤` [`MAX_SIDE`].
fn check_size(width: u32, height: u32) -> Result<(), CameraError> {
    if width < 2 || height < 2 {
        Err(CameraError::TooSmall(width, height))
    } else if width > MAX_SIDE || height > MAX_SIDE {
        Err(CameraError::TooLarge(width, height))
    } else {
        Ok(())
    }
}

/// Parses `WxH` (e.g. `640x480`, as `--size` takes it) and checks it with [`check_size`].
pub(crate) fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("expected WIDTHxHEIGHT such as 640x480, got '{s}'");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    check_size(w, h).map_err(|e| e.to_string())?;
    Ok((w, h))
}

/// The fields `--camera` may set; each one given replaces the scene's (or the automatic
/// framing's) value.
///
/// Written `from=X,Y,Z at=X,Y,Z up=X,Y,Z fov=DEG`, fields separated by spaces, in any order,
/// any subset. A `fov` given here spans pixel centres.
///
/// ```
/// use bvhrender::render::camera::CameraOverride;
/// let c: CameraOverride = "from=0,0,5 at=0,0,0 fov=30".parse().unwrap();
/// assert_eq!(c.fov_degrees, Some(30.0));
/// assert!(c.up.is_none());
/// assert!("fov=200".parse::<CameraOverride>().is_err());
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CameraOverride {
    /// Eye position.
    pub from: Option<Vec3>,
    /// Look-at point.
    pub at: Option<Vec3>,
    /// Up vector.
    pub up: Option<Vec3>,
    /// Vertical field of view in degrees, between pixel-row centres.
    pub fov_degrees: Option<f32>,
}

impl CameraOverride {
    /// True when no field is set.
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }

    /// `spec` with the fields of `self` replacing its own.
    pub fn apply(&self, spec: CameraSpec) -> CameraSpec {
        let (fov_degrees, fov_span) = match self.fov_degrees {
            Some(fov) => (fov, FovSpan::PixelCentres),
            None => (spec.fov_degrees, spec.fov_span),
        };
        CameraSpec {
            from: self.from.unwrap_or(spec.from),
            at: self.at.unwrap_or(spec.at),
            up: self.up.unwrap_or(spec.up),
            fov_degrees,
            fov_span,
            size: spec.size,
        }
    }

    /// The camera these fields define on their own, when `from`, `at` and `up` are all given
    /// (the field of view defaulting to [`AUTO_FOV_DEGREES`]).
    fn placement(&self) -> Option<CameraSpec> {
        Some(CameraSpec {
            from: self.from?,
            at: self.at?,
            up: self.up?,
            fov_degrees: self.fov_degrees.unwrap_or(AUTO_FOV_DEGREES),
            fov_span: FovSpan::PixelCentres,
            size: None,
        })
    }

    /// Rejects what is wrong whatever the scene: a bad field of view, or `from == at`, or an
    /// `up` along the view when those fields are all given.
    fn check(&self) -> Result<(), CameraError> {
        if let Some(fov) = self.fov_degrees {
            check_fov(fov)?;
        }
        if let (Some(from), Some(at)) = (self.from, self.at) {
            let w = view_direction(from, at)?;
            if let Some(up) = self.up {
                right_direction(w, up)?;
            }
        }
        Ok(())
    }
}

fn parse_vec3(key: &str, value: &str) -> Result<Vec3, String> {
    let numbers: Result<Vec<f32>, _> = value.split(',').map(|c| c.trim().parse()).collect();
    match numbers.as_deref() {
        Ok(&[x, y, z]) if x.is_finite() && y.is_finite() && z.is_finite() => Ok(Vec3::new(x, y, z)),
        _ => Err(format!(
            "{key}: expected three finite numbers X,Y,Z, got '{value}'"
        )),
    }
}

impl FromStr for CameraOverride {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let mut c = CameraOverride::default();
        for field in s.split_whitespace() {
            let (key, value) = field
                .split_once('=')
                .ok_or_else(|| format!("expected key=value, got '{field}'"))?;
            let duplicate = match key {
                "from" => c.from.replace(parse_vec3(key, value)?).is_some(),
                "at" => c.at.replace(parse_vec3(key, value)?).is_some(),
                "up" => c.up.replace(parse_vec3(key, value)?).is_some(),
                "fov" => {
                    let fov: f32 = value
                        .parse()
                        .map_err(|_| format!("fov: expected degrees, got '{value}'"))?;
                    c.fov_degrees.replace(fov).is_some()
                }
                _ => return Err(format!("unknown key '{key}' (one of: from, at, up, fov)")),
            };
            if duplicate {
                return Err(format!("'{key}' is given twice"));
            }
        }
        if c.is_empty() {
            return Err("expected at least one of from=X,Y,Z at=X,Y,Z up=X,Y,Z fov=DEG".into());
        }
        c.check().map_err(|e| e.to_string())?;
        Ok(c)
    }
}

fn check_fov(fov: f32) -> Result<(), CameraError> {
    if fov > 0.0 && fov < 180.0 {
        Ok(())
    } else {
        Err(CameraError::FieldOfView(fov))
    }
}

fn view_direction(from: Vec3, at: Vec3) -> Result<Vec3, CameraError> {
    if !from.is_finite() || !at.is_finite() {
        return Err(CameraError::NonFinite);
    }
    (at - from)
        .try_normalize()
        .ok_or(CameraError::NoViewDirection)
}

/// `normalize(cross(w, up))`, refusing an `up` within about 0.06° of the view: closer than
/// that, "right" is mostly rounding noise and the image would spin unpredictably.
fn right_direction(w: Vec3, up: Vec3) -> Result<Vec3, CameraError> {
    if !up.is_finite() {
        return Err(CameraError::NonFinite);
    }
    let up = up.try_normalize().ok_or(CameraError::UpAlongView)?;
    let right = w.cross(up);
    if right.length() < 1e-3 {
        return Err(CameraError::UpAlongView);
    }
    Ok(right.normalize())
}

/// A camera ready to make the primary rays of one image, by the convention of this module.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    from: Vec3,
    forward: Vec3,
    right: Vec3,
    up: Vec3,
    /// `s`: the step between neighbouring pixel centres at distance 1.
    pixel_step: f32,
    width: u32,
    height: u32,
}

impl Camera {
    /// The camera of the convention, with `fov_degrees` spanning pixel-row centres.
    pub fn new(
        from: Vec3,
        at: Vec3,
        up: Vec3,
        fov_degrees: f32,
        (width, height): (u32, u32),
    ) -> Result<Self, CameraError> {
        check_size(width, height)?;
        check_fov(fov_degrees)?;
        let forward = view_direction(from, at)?;
        let right = right_direction(forward, up)?;
        let half_rows = (height - 1) as f32 / 2.0;
        Ok(Self {
            from,
            forward,
            right,
            up: right.cross(forward),
            pixel_step: (fov_degrees.to_radians() / 2.0).tan() / half_rows,
            width,
            height,
        })
    }

    /// The camera a file describes, its field of view converted to the pixel-centre span.
    pub fn from_spec(spec: &CameraSpec, size: (u32, u32)) -> Result<Self, CameraError> {
        check_size(size.0, size.1)?;
        check_fov(spec.fov_degrees)?;
        let fov = match spec.fov_span {
            FovSpan::PixelCentres => spec.fov_degrees,
            FovSpan::ImageEdges => {
                let h = size.1 as f32;
                let tan_half = (spec.fov_degrees.to_radians() / 2.0).tan() * (h - 1.0) / h;
                2.0 * tan_half.atan().to_degrees()
            }
        };
        Self::new(spec.from, spec.at, spec.up, fov, size)
    }

    /// The primary ray of pixel `(x, y)`, x right and y down from 0, with a unit direction.
    #[inline]
    pub fn ray(&self, x: u32, y: u32) -> Ray {
        let dx = x as f32 - (self.width - 1) as f32 / 2.0;
        let dy = (self.height - 1) as f32 / 2.0 - y as f32;
        let offset = self.right * (dx * self.pixel_step) + self.up * (dy * self.pixel_step);
        Ray::new(self.from, (self.forward + offset).normalize())
    }

    /// The eye position.
    pub fn position(&self) -> Vec3 {
        self.from
    }
    /// `w`: the unit view direction.
    pub fn forward(&self) -> Vec3 {
        self.forward
    }
    /// `u`: the unit image-right direction.
    pub fn right(&self) -> Vec3 {
        self.right
    }
    /// `v`: the unit image-up direction, perpendicular to the view.
    pub fn up(&self) -> Vec3 {
        self.up
    }
    /// Image width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Image height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }
}

/// The union of the shapes' boxes; for an instanced scene ([`Scene::instances`]), of every
/// placed triangle's world vertices, transformed as the flattened loader transforms them (so
/// the automatic framing is the flattened scene's). That visits every placed vertex, in
/// parallel over the instances; only the automatic framing asks.
pub fn scene_bounds(scene: &Scene) -> Aabb {
    use rayon::prelude::*;
    let flat = scene
        .shapes
        .iter()
        .fold(Aabb::EMPTY, |b, s| b.union(s.bounds()));
    let Some(inst) = &scene.instances else {
        return flat;
    };
    inst.instances
        .par_iter()
        .map(|i| {
            let m = glam::Mat4::from(i.transform);
            let tris = inst
                .meshes
                .get(i.mesh as usize)
                .map_or(&[][..], |m| &m.triangles[..]);
            tris.iter().fold(Aabb::EMPTY, |b, t| {
                let [a, c, d] = t.v.map(|v| m.transform_point3(v));
                b.union(crate::geometry::Triangle::new(a, c, d).bounds())
            })
        })
        .reduce(|| flat, Aabb::union)
}

/// The automatic framing: look at the centre of `bounds` from the +z side with up = +y, at the
/// distance where the sphere around the box (radius half its diagonal) just fits the narrower
/// of the vertical and horizontal fields of view (pixel-centre span, as everywhere here).
pub fn auto_frame(
    bounds: Aabb,
    fov_degrees: f32,
    (width, height): (u32, u32),
) -> Result<CameraSpec, CameraError> {
    if bounds.is_empty() || !bounds.is_finite() {
        return Err(CameraError::NothingToFrame);
    }
    check_size(width, height)?;
    check_fov(fov_degrees)?;
    let centre = bounds.center();
    let radius = bounds.extent().length() / 2.0;
    // A single point has no size: frame a unit sphere around it rather than fail.
    let radius = if radius > 0.0 { radius } else { 1.0 };
    let tan_vertical = (fov_degrees.to_radians() / 2.0).tan();
    let tan_horizontal = tan_vertical * (width - 1) as f32 / (height - 1) as f32;
    let half_angle = tan_vertical.min(tan_horizontal).atan();
    let distance = radius / half_angle.sin();
    Ok(CameraSpec {
        from: centre + Vec3::Z * distance,
        at: centre,
        up: Vec3::Y,
        fov_degrees,
        fov_span: FovSpan::PixelCentres,
        size: None,
    })
}

/// Which camera [`resolve`] used, for error messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CameraOrigin {
    /// The scene file's camera, unchanged.
    Scene,
    /// The automatic framing, unchanged.
    Auto,
    /// Fields given by `--camera` on top of either.
    Override,
}

impl fmt::Display for CameraOrigin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            CameraOrigin::Scene => "the scene's camera",
            CameraOrigin::Auto => "the automatic camera",
            CameraOrigin::Override => "--camera",
        })
    }
}

/// The camera of a render: the scene's or the automatic one, with `overrides` applied, at
/// `size` (else the scene's size, else [`DEFAULT_SIZE`]). See the module documentation.
pub fn resolve(
    scene: &Scene,
    overrides: &CameraOverride,
    size: Option<(u32, u32)>,
) -> Result<Camera, (CameraOrigin, CameraError)> {
    let size = size
        .or(scene.camera.and_then(|c| c.size))
        .unwrap_or(DEFAULT_SIZE);
    let (base, origin) = match (scene.camera, overrides.placement()) {
        (Some(spec), _) => (spec, CameraOrigin::Scene),
        // Nothing of the automatic framing would survive the override: don't compute it
        // (it needs finite scene bounds, which a position given in full does not).
        (None, Some(spec)) => (spec, CameraOrigin::Override),
        (None, None) => {
            let fov = overrides.fov_degrees.unwrap_or(AUTO_FOV_DEGREES);
            let spec =
                auto_frame(scene_bounds(scene), fov, size).map_err(|e| (CameraOrigin::Auto, e))?;
            (spec, CameraOrigin::Auto)
        }
    };
    let origin = if overrides.is_empty() {
        origin
    } else {
        CameraOrigin::Override
    };
    Camera::from_spec(&overrides.apply(base), size).map_err(|e| (origin, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn angle(a: Vec3, b: Vec3) -> f32 {
        a.dot(b).clamp(-1.0, 1.0).acos().to_degrees()
    }

    fn camera(fov: f32, size: (u32, u32)) -> Camera {
        Camera::new(
            Vec3::new(1.0, 2.0, 3.0),
            Vec3::new(-2.0, 0.5, 1.0),
            Vec3::Z,
            fov,
            size,
        )
        .unwrap()
    }

    #[test]
    fn centre_pixel_looks_along_the_view_for_odd_sizes() {
        for size in [(3, 3), (101, 51), (641, 481)] {
            let cam = camera(45.0, size);
            let ray = cam.ray(size.0 / 2, size.1 / 2);
            assert!((ray.dir - cam.forward()).length() < 1e-6, "{size:?}");
            assert_eq!(ray.origin, cam.position());
        }
    }

    #[test]
    fn top_and_bottom_row_centres_span_the_fov() {
        for fov in [10.0, 45.0, 90.0, 150.0] {
            let cam = camera(fov, (65, 33));
            let (top, bottom) = (cam.ray(32, 0).dir, cam.ray(32, 32).dir);
            assert!((angle(top, bottom) - fov).abs() < 1e-3, "fov {fov}");
        }
    }

    #[test]
    fn corner_rays_match_the_fov_and_aspect() {
        let (fov, w, h) = (60.0f32, 81u32, 41u32);
        let cam = camera(fov, (w, h));
        let tan_half = (fov.to_radians() / 2.0).tan();
        let aspect = (w - 1) as f32 / (h - 1) as f32;
        let diagonal = 2.0
            * (tan_half * (1.0 + aspect * aspect).sqrt())
                .atan()
                .to_degrees();
        let (a, b) = (cam.ray(0, 0).dir, cam.ray(w - 1, h - 1).dir);
        assert!((angle(a, b) - diagonal).abs() < 1e-3);
        let horizontal = 2.0 * (tan_half * aspect).atan().to_degrees();
        assert!((angle(cam.ray(0, 20).dir, cam.ray(80, 20).dir) - horizontal).abs() < 1e-3);
    }

    #[test]
    fn image_axes_follow_x_right_and_y_down() {
        let cam = Camera::new(Vec3::ZERO, -Vec3::Z, Vec3::Y, 90.0, (3, 3)).unwrap();
        assert!(cam.ray(2, 1).dir.x > 0.0 && cam.ray(0, 1).dir.x < 0.0);
        assert!(cam.ray(1, 0).dir.y > 0.0 && cam.ray(1, 2).dir.y < 0.0);
        // Corner of a 90° camera with three rows: offset tan(45°) = 1 on each axis.
        let corner = cam.ray(2, 0).dir;
        assert!((corner - Vec3::new(1.0, 1.0, -1.0).normalize()).length() < 1e-6);
    }

    #[test]
    fn image_edge_fov_is_converted_to_pixel_centres() {
        let spec = CameraSpec {
            from: Vec3::ZERO,
            at: -Vec3::Z,
            up: Vec3::Y,
            fov_degrees: 90.0,
            fov_span: FovSpan::ImageEdges,
            size: None,
        };
        let (w, h) = (40, 20);
        let cam = Camera::from_spec(&spec, (w, h)).unwrap();
        // The image edge is half a pixel beyond the last centre row.
        let edge_offset = cam.pixel_step * (h as f32 / 2.0);
        assert!((edge_offset - 1.0).abs() < 1e-6);
    }

    #[test]
    fn degenerate_cameras_are_rejected() {
        let ok = (Vec3::ZERO, Vec3::X, Vec3::Z);
        let try_new = |from, at, up, fov, size| Camera::new(from, at, up, fov, size).unwrap_err();
        assert_eq!(
            try_new(ok.0, ok.0, ok.2, 45.0, (8, 8)),
            CameraError::NoViewDirection
        );
        assert_eq!(
            try_new(ok.0, ok.1, -Vec3::X, 45.0, (8, 8)),
            CameraError::UpAlongView
        );
        assert_eq!(
            try_new(ok.0, ok.1, Vec3::ZERO, 45.0, (8, 8)),
            CameraError::UpAlongView
        );
        for fov in [0.0, 180.0, -5.0, f32::NAN] {
            assert!(matches!(
                try_new(ok.0, ok.1, ok.2, fov, (8, 8)),
                CameraError::FieldOfView(_)
            ));
        }
        assert_eq!(
            try_new(ok.0, ok.1, ok.2, 45.0, (1, 8)),
            CameraError::TooSmall(1, 8)
        );
        assert_eq!(
            try_new(ok.0, ok.1, ok.2, 45.0, (8, 16385)),
            CameraError::TooLarge(8, 16385)
        );
        assert_eq!(
            try_new(Vec3::NAN, ok.1, ok.2, 45.0, (8, 8)),
            CameraError::NonFinite
        );
    }

    #[test]
    fn camera_flags_parse_and_reject_nonsense() {
        let c: CameraOverride = "up=0,0,1   from=1,2,3".parse().unwrap();
        assert_eq!(c.from, Some(Vec3::new(1.0, 2.0, 3.0)));
        assert_eq!(c.up, Some(Vec3::Z));
        for (bad, expect) in [
            ("", "at least one"),
            ("from", "key=value"),
            ("eye=1,2,3", "unknown key 'eye'"),
            ("from=1,2", "three finite numbers"),
            ("from=1,2,x", "three finite numbers"),
            ("at=1,2,inf", "three finite numbers"),
            ("fov=wide", "degrees"),
            ("fov=0", "between 0 and 180"),
            ("fov=10 fov=20", "given twice"),
            ("from=1,1,1 at=1,1,1", "same point"),
            ("from=0,0,0 at=0,0,1 up=0,0,2", "parallel"),
        ] {
            let err = bad.parse::<CameraOverride>().unwrap_err();
            assert!(err.contains(expect), "'{bad}' gave '{err}'");
        }
    }

    #[test]
    fn sizes_parse() {
        assert_eq!(parse_size("48X36"), Ok((48, 36)));
        for bad in ["48", "x36", "48x", "-1x5", "48x36x2", "0x0", "16385x2"] {
            assert!(parse_size(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn auto_frame_fits_the_bounding_sphere() {
        let bounds = Aabb::new(Vec3::new(-1.0, -2.0, -3.0), Vec3::new(3.0, 2.0, 1.0));
        let size = (60, 30);
        let spec = auto_frame(bounds, 40.0, size).unwrap();
        assert_eq!(spec.at, bounds.center());
        assert!(spec.from.z > bounds.max.z);
        let cam = Camera::from_spec(&spec, size).unwrap();
        // The sphere touches the narrower (vertical) half-angle: its tangent ray is the
        // top-row centre ray.
        let radius = bounds.extent().length() / 2.0;
        let distance = spec.from.distance(spec.at);
        let tangent_angle = (radius / distance).asin().to_degrees();
        let top = cam.ray(size.0 / 2, 0).dir;
        let half_fov = angle(top, cam.forward());
        assert!(half_fov >= tangent_angle - 1e-3);
        assert!((half_fov - tangent_angle).abs() < 0.05);
        assert_eq!(
            auto_frame(Aabb::EMPTY, 40.0, size),
            Err(CameraError::NothingToFrame)
        );
    }

    #[test]
    fn overrides_replace_fields_and_set_the_pixel_centre_span() {
        let spec = CameraSpec {
            from: Vec3::ONE,
            at: Vec3::ZERO,
            up: Vec3::Y,
            fov_degrees: 50.0,
            fov_span: FovSpan::ImageEdges,
            size: Some((10, 10)),
        };
        let o: CameraOverride = "fov=20 at=0,1,0".parse().unwrap();
        let s = o.apply(spec);
        assert_eq!((s.from, s.at, s.up), (Vec3::ONE, Vec3::Y, Vec3::Y));
        assert_eq!((s.fov_degrees, s.fov_span), (20.0, FovSpan::PixelCentres));
        assert_eq!(CameraOverride::default().apply(spec), spec);
    }
}
