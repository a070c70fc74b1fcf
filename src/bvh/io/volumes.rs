//! How each volume kind is stored: its public fields as little-endian f32s, in declaration
//! order, with a `u32` count before the variable face lists of the hull and the prism.

use glam::Vec3;

use super::{LoadError, Reader};
use crate::bvh::volume::{
    Aabb, BoundingVolume, Cylinder, HalfSpace, Hull, Intersection, Kdop, Obb, Prism, Shell, Sphere,
};

/// A volume kind the tree format can store. Implemented for every kind of the crate and for
/// any [`Intersection`] of two such kinds; a user's own kind implements it to be saved too.
///
/// `decode` must reject (never panic on) any input, and must not allocate more than a small
/// multiple of the bytes it consumes: the loader relies on both.
pub trait StoredVolume: BoundingVolume {
    /// Appends the volume's encoding to `out`.
    fn encode(&self, out: &mut Vec<u8>);
    /// Reads one volume from `input`; an error names what is wrong.
    fn decode(input: &mut Reader<'_>) -> Result<Self, LoadError>;
}

fn put(out: &mut Vec<u8>, xs: &[f32]) {
    for x in xs {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

fn put_vec3(out: &mut Vec<u8>, v: Vec3) {
    put(out, &v.to_array());
}

/// A NaN has no place in any volume (an infinity can: an overflowed bound is unbounded).
fn no_nan(what: &'static str, xs: &[f32]) -> Result<(), LoadError> {
    if xs.iter().any(|x| x.is_nan()) {
        return Err(LoadError::BadVolume {
            kind: what,
            reason: "a NaN coordinate",
        });
    }
    Ok(())
}

fn f32s<const N: usize>(input: &mut Reader<'_>, what: &'static str) -> Result<[f32; N], LoadError> {
    let mut out = [0.0; N];
    for x in &mut out {
        *x = input.f32(what)?;
    }
    no_nan(what, &out)?;
    Ok(out)
}

fn vec3(xs: &[f32]) -> Vec3 {
    Vec3::new(xs[0], xs[1], xs[2])
}

impl StoredVolume for Aabb {
    fn encode(&self, out: &mut Vec<u8>) {
        put_vec3(out, self.min);
        put_vec3(out, self.max);
    }
    fn decode(input: &mut Reader<'_>) -> Result<Self, LoadError> {
        let x = f32s::<6>(input, "aabb")?;
        Ok(Aabb::new(vec3(&x[..3]), vec3(&x[3..])))
    }
}

impl StoredVolume for Sphere {
    fn encode(&self, out: &mut Vec<u8>) {
        put_vec3(out, self.center);
        put(out, &[self.radius]);
    }
    fn decode(input: &mut Reader<'_>) -> Result<Self, LoadError> {
        let x = f32s::<4>(input, "sphere")?;
        Ok(Sphere {
            center: vec3(&x),
            radius: x[3],
        })
    }
}

impl StoredVolume for Obb {
    fn encode(&self, out: &mut Vec<u8>) {
        for a in self.axes {
            put_vec3(out, a);
        }
        put(out, &self.lo);
        put(out, &self.hi);
    }
    fn decode(input: &mut Reader<'_>) -> Result<Self, LoadError> {
        let x = f32s::<15>(input, "obb")?;
        Ok(Obb {
            axes: [vec3(&x[0..]), vec3(&x[3..]), vec3(&x[6..])],
            lo: [x[9], x[10], x[11]],
            hi: [x[12], x[13], x[14]],
        })
    }
}

impl<const K: usize> StoredVolume for Kdop<K> {
    fn encode(&self, out: &mut Vec<u8>) {
        put(out, &self.bounds);
    }
    fn decode(input: &mut Reader<'_>) -> Result<Self, LoadError> {
        Ok(Kdop {
            bounds: f32s::<K>(input, "kdop")?,
        })
    }
}

impl StoredVolume for Cylinder {
    fn encode(&self, out: &mut Vec<u8>) {
        put_vec3(out, self.axis);
        put_vec3(out, self.center);
        put(out, &[self.radius, self.lo, self.hi]);
    }
    fn decode(input: &mut Reader<'_>) -> Result<Self, LoadError> {
        let x = f32s::<9>(input, "cylinder")?;
        Ok(Cylinder {
            axis: vec3(&x),
            center: vec3(&x[3..]),
            radius: x[6],
            lo: x[7],
            hi: x[8],
        })
    }
}

impl StoredVolume for Shell {
    fn encode(&self, out: &mut Vec<u8>) {
        put_vec3(out, self.center);
        put(out, &[self.inner, self.outer]);
        put_vec3(out, self.axis);
        put(out, &[self.cos_half_angle]);
    }
    fn decode(input: &mut Reader<'_>) -> Result<Self, LoadError> {
        let x = f32s::<9>(input, "shell")?;
        Ok(Shell {
            center: vec3(&x),
            inner: x[3],
            outer: x[4],
            axis: vec3(&x[5..]),
            cos_half_angle: x[8],
        })
    }
}

fn put_faces(out: &mut Vec<u8>, faces: &[HalfSpace]) {
    out.extend_from_slice(&(faces.len() as u32).to_le_bytes());
    for f in faces {
        put_vec3(out, f.normal);
        put(out, &[f.offset]);
    }
}

/// At most `max` faces, each 16 bytes: the count is checked against both before allocating.
fn faces(
    input: &mut Reader<'_>,
    what: &'static str,
    max: usize,
) -> Result<Vec<HalfSpace>, LoadError> {
    let n = input.u32(what)? as usize;
    if n > max {
        return Err(LoadError::BadVolume {
            kind: what,
            reason: "more face planes than the kind ever keeps",
        });
    }
    input.need(n * 16, what)?;
    (0..n)
        .map(|_| {
            let x = f32s::<4>(input, what)?;
            Ok(HalfSpace {
                normal: vec3(&x),
                offset: x[3],
            })
        })
        .collect()
}

impl StoredVolume for Hull {
    fn encode(&self, out: &mut Vec<u8>) {
        self.bounds.encode(out);
        put_faces(out, &self.faces);
    }
    fn decode(input: &mut Reader<'_>) -> Result<Self, LoadError> {
        Ok(Hull {
            bounds: Aabb::decode(input)?,
            faces: faces(input, "hull", Hull::MAX_FACES)?,
        })
    }
}

impl StoredVolume for Prism {
    fn encode(&self, out: &mut Vec<u8>) {
        self.frame.encode(out);
        put_faces(out, &self.sides);
    }
    fn decode(input: &mut Reader<'_>) -> Result<Self, LoadError> {
        Ok(Prism {
            frame: Obb::decode(input)?,
            sides: faces(input, "prism", Prism::MAX_SIDES)?,
        })
    }
}

impl<A: StoredVolume, B: StoredVolume> StoredVolume for Intersection<A, B> {
    fn encode(&self, out: &mut Vec<u8>) {
        self.a.encode(out);
        self.b.encode(out);
    }
    fn decode(input: &mut Reader<'_>) -> Result<Self, LoadError> {
        Ok(Intersection {
            a: A::decode(input)?,
            b: B::decode(input)?,
        })
    }
}
