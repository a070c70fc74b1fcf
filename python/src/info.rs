//! What the module tells about itself: the CPU's width, the builds so far, the pool and the
//! names the choices take.

use std::sync::atomic::Ordering;

use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::tree;

/// Whether this CPU traces the wide layout 8 wide (AVX2) rather than 4 wide.
#[pyfunction]
pub(crate) fn eight_wide() -> bool {
    bvhrender::bvh::wide::NodeWidth::eight_available()
}

/// Trees `Mesh` built (not loaded from saved bytes) in this process so far.
#[pyfunction]
pub(crate) fn builds() -> u64 {
    tree::BUILDS.load(Ordering::Relaxed)
}

/// The number of threads of the crate's (rayon's global) pool.
#[pyfunction]
pub(crate) fn pool_threads() -> usize {
    rayon::current_num_threads()
}

/// The names `bv=`, `builder=` (without brute force) and `traverse=` take.
#[pyfunction]
pub(crate) fn names(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    use bvhrender::bvh::build::BuilderKind;
    use bvhrender::bvh::volume::BvKind;
    use bvhrender::bvh::TraversalKind;
    let d = PyDict::new(py);
    d.set_item("bv", BvKind::ALL.map(|k| k.name()).to_vec())?;
    d.set_item("builder", BuilderKind::ALL.map(|k| k.name()).to_vec())?;
    d.set_item("traverse", TraversalKind::ALL.map(|k| k.name()).to_vec())?;
    Ok(d)
}
