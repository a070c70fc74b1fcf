//! The f32 hit distances of a traced tree against the f64 reference of
//! [`crate::geometry::reference`].

use super::build::{BuildError, BuildParams, BuilderKind};
use super::volume::Aabb;
use super::Bvh;
use crate::geometry::reference::{precision, PrecisionStats};
use crate::geometry::{Ray, Shape};

/// Traces `rays` through a binned-SAH box tree over `shapes` and measures every closest hit
/// against the reference.
pub fn measure_rays(shapes: &[Shape], rays: &[Ray]) -> Result<PrecisionStats, BuildError> {
    let bvh = Bvh::<Aabb>::build(shapes, BuilderKind::BinnedSah, &BuildParams::new())?;
    let hits: Vec<_> = rays
        .iter()
        .filter_map(|ray| bvh.closest_hit(shapes, ray).map(|h| (*ray, h.t, h.prim)))
        .collect();
    Ok(precision(shapes, hits))
}
