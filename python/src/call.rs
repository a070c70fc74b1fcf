//! The arguments of the ray and point methods, taken as one `*args` tuple in the order the
//! Python layer passes them: the inputs (rays or points), `threads`, the method's own extras,
//! then the output arrays. A method names only its outputs; the checks of every argument, and
//! the run with the GIL released, are here once.

use pyo3::buffer::PyBuffer;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

use crate::batch::{Limit, OutViews, Rays, View};
use crate::surface;

/// The error of a failed check, as Python sees it.
pub fn value_error(e: String) -> PyErr {
    PyValueError::new_err(e)
}

fn check_threads(threads: Option<usize>) -> PyResult<()> {
    if threads == Some(0) {
        return Err(value_error(
            "threads must be at least 1 (or None for the crate's pool)".into(),
        ));
    }
    Ok(())
}

/// The inputs that open a method's arguments.
pub trait Inputs: Sized + Sync {
    /// How many arguments they take (those before `threads`).
    const ARGS: usize;
    /// Their buffers.
    type Buffers: for<'a, 'py> FromPyObject<'a, 'py, Error = PyErr>;
    /// What a method's run reads: the inputs, checked.
    type Ready<'a>
    where
        Self: 'a;
    /// What a run reports back.
    type Done;
    /// The views of `bufs`, checked for shape.
    fn new(bufs: &Self::Buffers) -> PyResult<Self>;
    /// How many rays or points: the rows of every output.
    fn rows(&self) -> usize;
    /// Checks the values (GIL released), then runs `f` on them.
    fn run(
        &self,
        f: impl FnOnce(Self::Ready<'_>) -> Result<Self::Done, String>,
    ) -> Result<(), String>;
}

/// The rays of a call, read from its buffers.
pub struct RayViews {
    origins: View<f32>,
    dirs: View<f32>,
    t_min: View<f32>,
    t_max: View<f32>,
    len: usize,
}

impl Inputs for RayViews {
    const ARGS: usize = 4;
    type Buffers = (PyBuffer<f32>, PyBuffer<f32>, PyBuffer<f32>, PyBuffer<f32>);
    type Ready<'a> = &'a Rays<'a>;
    /// Whether every ray was finite.
    type Done = bool;

    fn new((origins, dirs, t_min, t_max): &Self::Buffers) -> PyResult<Self> {
        let origins_view = View::new(origins, "origins", &[None, Some(3)], false)?;
        let len = origins.shape()[0];
        let dirs = View::new(dirs, "directions", &[Some(len), Some(3)], false)?;
        let bound = |b: &PyBuffer<f32>, name: &str| {
            let n = if b.item_count() == 1 { 1 } else { len };
            View::new(b, name, &[Some(n)], false)
        };
        Ok(Self {
            origins: origins_view,
            dirs,
            t_min: bound(t_min, "t_min")?,
            t_max: bound(t_max, "t_max")?,
            len,
        })
    }

    fn rows(&self) -> usize {
        self.len
    }

    /// Fails on a NaN bound first; a ray that `f` found not finite fails naming the first.
    fn run(&self, f: impl FnOnce(Self::Ready<'_>) -> Result<bool, String>) -> Result<(), String> {
        let rays = Rays {
            origins: self.origins.slice(),
            dirs: self.dirs.slice(),
            t_min: Limit(self.t_min.slice()),
            t_max: Limit(self.t_max.slice()),
        };
        rays.check_bounds()?;
        if f(&rays)? {
            Ok(())
        } else {
            rays.check()
        }
    }
}

/// The `(N, 3)` float64 points of a point query.
pub struct PointViews(View<f64>);

impl Inputs for PointViews {
    const ARGS: usize = 1;
    type Buffers = (PyBuffer<f64>,);
    type Ready<'a> = &'a [f64];
    type Done = ();

    fn new((points,): &Self::Buffers) -> PyResult<Self> {
        Ok(Self(View::new(points, "points", &[None, Some(3)], false)?))
    }

    fn rows(&self) -> usize {
        self.0.slice().len() / 3
    }

    /// Fails on a point that is not finite.
    fn run(&self, f: impl FnOnce(Self::Ready<'_>) -> Result<(), String>) -> Result<(), String> {
        let p = self.0.slice();
        surface::check_points(p, "points")?;
        f(p)
    }
}

/// A method's arguments, checked: its inputs, `threads` and its output views.
pub struct Call<I: Inputs, O: OutViews> {
    input: I,
    threads: Option<usize>,
    out: O,
    // Kept exported while `input` and `out` point into them.
    _buffers: (I::Buffers, O::Buffers),
}

impl<I: Inputs, O: OutViews> Call<I, O> {
    /// Reads `args`: the inputs, `threads`, `extra` arguments that the method reads itself,
    /// then the outputs, `outputs` naming each with its columns. Every argument is read
    /// before any is checked, as for a method with a signature.
    pub fn new(
        args: &Bound<'_, PyTuple>,
        extra: usize,
        outputs: &[(&str, usize)],
    ) -> PyResult<Self> {
        let k = I::ARGS;
        // The arity check a signature would make, so that a wrong count is a TypeError.
        let want = k + 1 + extra + O::COUNT;
        if args.len() != want {
            return Err(PyTypeError::new_err(format!(
                "takes {want} positional arguments but {} were given",
                args.len()
            )));
        }
        debug_assert_eq!(outputs.len(), O::COUNT, "a name per output");
        let inputs: I::Buffers = args.get_slice(0, k).extract()?;
        let threads: Option<usize> = args.get_item(k)?.extract()?;
        let buffers: O::Buffers = args.get_slice(k + 1 + extra, args.len()).extract()?;
        check_threads(threads)?;
        let input = I::new(&inputs)?;
        let out = O::new(&buffers, outputs, input.rows())?;
        Ok(Self {
            input,
            threads,
            out,
            _buffers: (inputs, buffers),
        })
    }

    /// Runs `f(inputs, outputs, threads)` with the GIL released, once the inputs' values are
    /// checked; a failed check, or `f`'s error, is a `ValueError`.
    pub fn run<F>(mut self, py: Python<'_>, f: F) -> PyResult<()>
    where
        F: for<'a, 'b> FnOnce(
                I::Ready<'a>,
                O::Slices<'b>,
                Option<usize>,
            ) -> Result<I::Done, String>
            + Send,
    {
        let (input, out, threads) = (&self.input, &mut self.out, self.threads);
        py.detach(|| input.run(|ready| f(ready, out.slices(), threads)))
            .map_err(value_error)
    }
}
