//! Numpy arrays as slices, and the loops that trace a batch of rays into them — serially, on
//! the crate's rayon pool, or on a pool of a chosen size.

use std::collections::HashMap;
use std::ptr::NonNull;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

use glam::Vec3;
use pyo3::buffer::{Element, PyBuffer};
use pyo3::exceptions::PyValueError;
use pyo3::{FromPyObject, PyErr, PyResult};
use rayon::prelude::*;

use bvhrender::geometry::{Hit, Ray};

/// The miss value of `prim`.
pub const NO_HIT: u32 = u32::MAX;

/// A C-contiguous buffer's memory, checked for shape, that can cross into the GIL-free part of
/// a call. It does not own the memory: the [`PyBuffer`] it was made from must outlive it.
pub struct View<T> {
    ptr: NonNull<T>,
    len: usize,
}

// SAFETY: a `View` is a pointer and length into a numpy buffer that the calling method keeps
// exported (the `PyBuffer` lives until the method returns); the element types are plain
// numbers, so sending or sharing the pointer between the traversal threads is as safe as
// sending a `&[T]` or `&mut [T]`, which is what `slice` and `slice_mut` hand out.
unsafe impl<T: Send> Send for View<T> {}
// SAFETY: as for `Send`.
unsafe impl<T: Sync> Sync for View<T> {}

impl<T: Element> View<T> {
    /// The buffer `buf` (argument `name`), which must be C-contiguous with `shape` (a `None`
    /// entry takes any length there), and writable when `write` is set.
    pub fn new(
        buf: &PyBuffer<T>,
        name: &str,
        shape: &[Option<usize>],
        write: bool,
    ) -> PyResult<Self> {
        let got = buf.shape();
        let fits = got.len() == shape.len()
            && got
                .iter()
                .zip(shape)
                .all(|(g, s)| s.is_none_or(|s| s == *g));
        if !fits {
            let want: Vec<String> = shape
                .iter()
                .map(|s| s.map_or("any".to_owned(), |n| n.to_string()))
                .collect();
            return Err(PyValueError::new_err(format!(
                "{name} must have shape ({}), got {got:?}",
                want.join(", ")
            )));
        }
        if write && buf.readonly() {
            return Err(PyValueError::new_err(format!("{name} must be writable")));
        }
        let Some(ptr) = buf.as_slice_ptr() else {
            return Err(PyValueError::new_err(format!(
                "{name} must be C-contiguous"
            )));
        };
        Ok(Self {
            ptr: ptr.cast(),
            len: buf.item_count(),
        })
    }

    /// The elements.
    pub fn slice(&self) -> &[T] {
        // SAFETY: `ptr` and `len` describe the exported, C-contiguous memory of a live buffer
        // of `T`s (format checked by `PyBuffer<T>`, contiguity by `as_slice_ptr`); the buffer
        // protocol keeps it from being freed or resized while exported. Concurrent writes by
        // another Python thread during a call are the caller's contract, as for every numpy
        // function that releases the GIL.
        unsafe { std::slice::from_raw_parts(self.ptr.as_ptr(), self.len) }
    }

    /// The elements, to write. Only for the output arrays the Python layer allocated for this
    /// call (checked writable), each made into one `View` and borrowed mutably once.
    pub fn slice_mut(&mut self) -> &mut [T] {
        // SAFETY: as in `slice`; the `&mut self` borrow makes this the only reference made
        // through this view, and the output arrays are fresh and distinct, so no other
        // reference to their memory exists during the call.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.as_ptr(), self.len) }
    }
}

/// Per-ray interval bounds: one value for all rays, or one per ray.
pub struct Limit<'a>(pub &'a [f32]);

impl Limit<'_> {
    #[inline]
    fn at(&self, i: usize) -> f32 {
        if self.0.len() == 1 {
            self.0[0]
        } else {
            self.0[i]
        }
    }
}

/// The rays of one call: flat `(R, 3)` origins and directions and their intervals.
pub struct Rays<'a> {
    /// Origins, `3R` floats.
    pub origins: &'a [f32],
    /// Directions, `3R` floats.
    pub dirs: &'a [f32],
    /// `t_min`, 1 or `R` values.
    pub t_min: Limit<'a>,
    /// `t_max`, 1 or `R` values.
    pub t_max: Limit<'a>,
}

impl Rays<'_> {
    /// Calls `f(k, ray)` for rays `first..first + n` (`k` counting from 0), and returns
    /// whether all of them had a finite origin and direction (the others are skipped: the
    /// caller then reports [`Rays::check`]'s error). One pass: the check costs no extra read.
    #[inline]
    pub fn each(&self, first: usize, n: usize, mut f: impl FnMut(usize, &Ray)) -> bool {
        let o = &self.origins[3 * first..3 * (first + n)];
        let d = &self.dirs[3 * first..3 * (first + n)];
        let mut finite = true;
        for (k, (o, d)) in o.chunks_exact(3).zip(d.chunks_exact(3)).enumerate() {
            let origin = Vec3::new(o[0], o[1], o[2]);
            let dir = Vec3::new(d[0], d[1], d[2]);
            if !(origin.is_finite() && dir.is_finite()) {
                finite = false;
                continue;
            }
            let i = first + k;
            f(
                k,
                &Ray::with_interval(origin, dir, self.t_min.at(i), self.t_max.at(i)),
            );
        }
        finite
    }

    /// Fails naming the first NaN bound.
    pub fn check_bounds(&self) -> Result<(), String> {
        for (name, b) in [("t_min", &self.t_min), ("t_max", &self.t_max)] {
            if let Some(i) = b.0.iter().position(|x| x.is_nan()) {
                return Err(format!("{name}[{i}] is NaN"));
            }
        }
        Ok(())
    }

    /// Fails naming the first ray with a NaN or infinite origin or direction component (the
    /// slow path, run only once [`Rays::each`] has found one).
    pub fn check(&self) -> Result<(), String> {
        let bad = |v: &[f32]| {
            v.chunks_exact(3)
                .position(|c| !c.iter().all(|x| x.is_finite()))
        };
        if let Some(i) = bad(self.origins) {
            let o = &self.origins[3 * i..3 * i + 3];
            return Err(format!(
                "origins[{i}] = {o:?} is not finite (NaN or infinite)"
            ));
        }
        if let Some(i) = bad(self.dirs) {
            let d = &self.dirs[3 * i..3 * i + 3];
            return Err(format!(
                "directions[{i}] = {d:?} is not finite (NaN or infinite)"
            ));
        }
        Ok(())
    }
}

/// Rays per task handed to a worker: large enough that scheduling costs nothing next to
/// tracing, small enough that two threads balance on a few thousand rays.
pub const CHUNK: usize = 256;

/// Runs `f` on the pool `threads` asks for: `None` = the crate's (rayon's global) pool, 1 =
/// this thread alone (no pool at all), `n` = a pool of `n` threads, made once and kept.
pub fn on_pool<R: Send>(threads: Option<usize>, f: impl FnOnce(bool) -> R + Send) -> R {
    match threads {
        None => f(true),
        Some(1) => f(false),
        Some(n) => {
            static POOLS: OnceLock<Mutex<HashMap<usize, Arc<rayon::ThreadPool>>>> = OnceLock::new();
            let pool = {
                let mut pools = POOLS
                    .get_or_init(Default::default)
                    .lock()
                    .unwrap_or_else(|e| e.into_inner());
                match pools.get(&n) {
                    Some(p) => Some(p.clone()),
                    None => rayon::ThreadPoolBuilder::new()
                        .num_threads(n)
                        .build()
                        .ok()
                        .map(|p| pools.entry(n).or_insert(Arc::new(p)).clone()),
                }
            };
            match pool {
                Some(p) => p.install(|| f(true)),
                // A pool that could not be made (no threads to be had): this thread alone.
                None => f(false),
            }
        }
    }
}

/// Output arrays that split into per-chunk pieces of `n` rays each.
pub trait Chunked: Sized + Send {
    /// Splits into consecutive pieces of `n` rays (the last may be shorter).
    fn chunks(self, n: usize) -> Vec<Self>;
    /// How many rays (or points) the outputs hold.
    fn len(&self) -> usize;
}

impl<T: Send> Chunked for &mut [T] {
    fn chunks(self, n: usize) -> Vec<Self> {
        self.chunks_mut(n).collect()
    }
    fn len(&self) -> usize {
        <[T]>::len(self)
    }
}

/// Output views as a native method takes their arrays (one tuple, in the Python layer's
/// order), and the slices the tracing loops write: so that a method names its outputs once.
pub trait OutViews: Sized + Send {
    /// How many output arrays.
    const COUNT: usize;
    /// The output buffers, as the tail of the method's arguments.
    type Buffers: for<'a, 'py> FromPyObject<'a, 'py, Error = PyErr>;
    /// The outputs to write.
    type Slices<'a>
    where
        Self: 'a;
    /// Each of `bufs` checked into a writable view of `rows` values, or `rows` x `cols`
    /// where `names` (name, cols) gives more than 1 column.
    fn new(bufs: &Self::Buffers, names: &[(&str, usize)], rows: usize) -> PyResult<Self>;
    /// The views' elements, to write.
    fn slices(&mut self) -> Self::Slices<'_>;
}

/// The output view of `buf`: `rows` values, or `rows` x `cols`.
fn out_view<T: Element>(
    buf: &PyBuffer<T>,
    name: &str,
    rows: usize,
    cols: usize,
) -> PyResult<View<T>> {
    if cols == 1 {
        View::new(buf, name, &[Some(rows)], true)
    } else {
        View::new(buf, name, &[Some(rows), Some(cols)], true)
    }
}

/// [`OutViews`] for a tuple of views, one per output array.
macro_rules! out_views {
    ($($T:ident $i:tt),*) => {
        impl<$($T: Element + Send),*> OutViews for ($(View<$T>,)*) {
            const COUNT: usize = [$($i),*].len();
            type Buffers = ($(PyBuffer<$T>,)*);
            type Slices<'a> = ($(&'a mut [$T],)*) where Self: 'a;
            fn new(bufs: &Self::Buffers, names: &[(&str, usize)], rows: usize) -> PyResult<Self> {
                Ok(($(out_view(&bufs.$i, names[$i].0, rows, names[$i].1)?,)*))
            }
            fn slices(&mut self) -> Self::Slices<'_> {
                ($(self.$i.slice_mut(),)*)
            }
        }
    };
}
out_views!(A 0);
out_views!(A 0, B 1, C 2, D 3);
out_views!(A 0, B 1, C 2, D 3, E 4);
out_views!(A 0, B 1, C 2, D 3, E 4, F 5);

/// No output arrays, for a method that returns its results: its arguments end at `threads`
/// (pyo3 reads a tuple of none as an empty array).
impl OutViews for () {
    const COUNT: usize = 0;
    type Buffers = [PyBuffer<u8>; 0];
    type Slices<'a> = ();
    fn new(_: &Self::Buffers, _: &[(&str, usize)], _: usize) -> PyResult<Self> {
        Ok(())
    }
    fn slices(&mut self) -> Self::Slices<'_> {}
}

/// The closest-hit outputs: `t`, `prim`, `u`, `v` and the `(R, 3)` normals.
pub struct HitOut<'a> {
    /// Distances (∞ on a miss).
    pub t: &'a mut [f32],
    /// Triangle indices (`u32::MAX` on a miss).
    pub prim: &'a mut [u32],
    /// First barycentric coordinate.
    pub u: &'a mut [f32],
    /// Second barycentric coordinate.
    pub v: &'a mut [f32],
    /// Unit geometric normals, 3 floats per ray.
    pub normal: &'a mut [f32],
}

impl<'a> HitOut<'a> {
    /// The arrays, as the Python layer passes them: (name, columns per ray).
    pub const ARRAYS: &'static [(&'static str, usize)] =
        &[("t", 1), ("prim", 1), ("u", 1), ("v", 1), ("normal", 3)];

    /// Writes ray `k`'s hit, or a miss (`t` infinite, `prim` [`NO_HIT`], the rest zero).
    pub fn set(&mut self, k: usize, hit: Option<Hit>) {
        match hit {
            Some(h) => {
                self.t[k] = h.t;
                self.prim[k] = h.prim;
                self.u[k] = h.u;
                self.v[k] = h.v;
                self.normal[3 * k..3 * k + 3].copy_from_slice(&h.normal.to_array());
            }
            None => {
                self.t[k] = f32::INFINITY;
                self.prim[k] = NO_HIT;
                self.u[k] = 0.0;
                self.v[k] = 0.0;
                self.normal[3 * k..3 * k + 3].fill(0.0);
            }
        }
    }
}

/// The views of [`HitOut`]'s arrays.
pub type HitViews = (View<f32>, View<u32>, View<f32>, View<f32>, View<f32>);

/// Five output slices, as [`OutViews::slices`] hands them out.
pub type Slices5<'a, A, B, C, D, E> = (
    &'a mut [A],
    &'a mut [B],
    &'a mut [C],
    &'a mut [D],
    &'a mut [E],
);

impl<'a> From<Slices5<'a, f32, u32, f32, f32, f32>> for HitOut<'a> {
    fn from((t, prim, u, v, normal): Slices5<'a, f32, u32, f32, f32, f32>) -> Self {
        Self {
            t,
            prim,
            u,
            v,
            normal,
        }
    }
}

impl Chunked for HitOut<'_> {
    fn len(&self) -> usize {
        self.t.len()
    }
    fn chunks(self, n: usize) -> Vec<Self> {
        let mut t = self.t.chunks_mut(n);
        let mut prim = self.prim.chunks_mut(n);
        let mut u = self.u.chunks_mut(n);
        let mut v = self.v.chunks_mut(n);
        let mut normal = self.normal.chunks_mut(3 * n);
        let mut out = Vec::new();
        while let (Some(t), Some(prim), Some(u), Some(v), Some(normal)) =
            (t.next(), prim.next(), u.next(), v.next(), normal.next())
        {
            out.push(HitOut {
                t,
                prim,
                u,
                v,
                normal,
            });
        }
        out
    }
}

/// The counting outputs: per-ray `bv_tests`, `bv_hits`, `prim_tests`, and whether it hit.
pub struct CountOut<'a> {
    /// `n`.
    pub bv_tests: &'a mut [u64],
    /// `m`.
    pub bv_hits: &'a mut [u64],
    /// Primitive tests.
    pub prim_tests: &'a mut [u64],
    /// The primitive hit (`u32::MAX` on a miss, or for an any-hit query, 0 on a hit).
    pub prim: &'a mut [u32],
}

impl<'a> CountOut<'a> {
    /// The arrays, as the Python layer passes them (one value per ray each).
    pub const ARRAYS: &'static [(&'static str, usize)] = &[
        ("bv_tests", 1),
        ("bv_hits", 1),
        ("prim_tests", 1),
        ("prim", 1),
    ];
}

/// The views of [`CountOut`]'s arrays.
pub type CountViews = (View<u64>, View<u64>, View<u64>, View<u32>);

/// Four output slices, as [`OutViews::slices`] hands them out.
pub type Slices4<'a, A, B, C, D> = (&'a mut [A], &'a mut [B], &'a mut [C], &'a mut [D]);

impl<'a> From<Slices4<'a, u64, u64, u64, u32>> for CountOut<'a> {
    fn from((bv_tests, bv_hits, prim_tests, prim): Slices4<'a, u64, u64, u64, u32>) -> Self {
        Self {
            bv_tests,
            bv_hits,
            prim_tests,
            prim,
        }
    }
}

impl Chunked for CountOut<'_> {
    fn len(&self) -> usize {
        self.prim.len()
    }
    fn chunks(self, n: usize) -> Vec<Self> {
        let mut a = self.bv_tests.chunks_mut(n);
        let mut b = self.bv_hits.chunks_mut(n);
        let mut c = self.prim_tests.chunks_mut(n);
        let mut d = self.prim.chunks_mut(n);
        let mut out = Vec::new();
        while let (Some(bv_tests), Some(bv_hits), Some(prim_tests), Some(prim)) =
            (a.next(), b.next(), c.next(), d.next())
        {
            out.push(CountOut {
                bv_tests,
                bv_hits,
                prim_tests,
                prim,
            });
        }
        out
    }
}

/// Calls `f(first_ray, piece)` for consecutive chunks of [`CHUNK`] rays of `out`, in parallel
/// when `parallel`.
pub fn for_chunks<O: Chunked, F>(parallel: bool, out: O, f: F)
where
    F: Fn(usize, O) + Sync + Send,
{
    let pieces = out.chunks(CHUNK);
    let run = |(c, piece): (usize, O)| f(c * CHUNK, piece);
    if parallel {
        pieces.into_par_iter().enumerate().for_each(run);
    } else {
        pieces.into_iter().enumerate().for_each(run);
    }
}

/// Runs `f(first_ray, piece)` on each chunk of `out`, in parallel when `parallel`; false if
/// a call found a ray that was not finite.
fn all_finite<O: Chunked, F>(parallel: bool, out: O, f: F) -> bool
where
    F: Fn(usize, O) -> bool + Sync + Send,
{
    let finite = AtomicBool::new(true);
    for_chunks(parallel, out, |first, piece| {
        if !f(first, piece) {
            finite.store(false, Ordering::Relaxed);
        }
    });
    finite.into_inner()
}

/// Calls `f(piece, k, ray)` for every finite ray of each chunk of `out` (`k` counting in the
/// piece); false if a ray was not finite.
pub fn each_ray<O: Chunked, F>(parallel: bool, rays: &Rays<'_>, out: O, f: F) -> bool
where
    F: Fn(&mut O, usize, &Ray) + Sync,
{
    all_finite(parallel, out, |first, mut o| {
        rays.each(first, o.len(), |k, ray| f(&mut o, k, ray))
    })
}

/// Calls `f(batch, piece)` with the rays of each chunk of `out` gathered into one batch (for
/// the crate's batch queries: a camera's or a scanline's rays stay together, so its packets
/// fill); false if a ray was not finite, and its chunk is skipped.
pub fn each_batch<O: Chunked, F>(parallel: bool, rays: &Rays<'_>, out: O, f: F) -> bool
where
    F: Fn(&[Ray], O) + Sync,
{
    all_finite(parallel, out, |first, o| {
        let mut batch = Vec::with_capacity(o.len());
        let all = rays.each(first, o.len(), |_, ray| batch.push(*ray));
        if all {
            f(&batch, o);
        }
        all
    })
}

/// The closest hits by a batch query `hits(batch, found)`, each written by `set(piece, k, hit)`;
/// false if a ray was not finite.
pub fn closest_batched<O: Chunked>(
    parallel: bool,
    rays: &Rays<'_>,
    out: O,
    hits: impl Fn(&[Ray], &mut [Option<Hit>]) + Sync,
    set: impl Fn(&mut O, usize, Option<Hit>) + Sync,
) -> bool {
    each_batch(parallel, rays, out, |batch, mut o| {
        let mut found = vec![None; batch.len()];
        hits(batch, &mut found);
        for (k, h) in found.into_iter().enumerate() {
            set(&mut o, k, h);
        }
    })
}

/// Whether each ray hits anything, by a batch query `any(batch, hit)`, into `out` (0/1);
/// false if a ray was not finite.
pub fn any_batched(
    parallel: bool,
    rays: &Rays<'_>,
    out: &mut [u8],
    any: impl Fn(&[Ray], &mut [bool]) + Sync,
) -> bool {
    each_batch(parallel, rays, out, |batch, o| {
        let mut hit = vec![false; o.len()];
        any(batch, &mut hit);
        for (slot, h) in o.iter_mut().zip(hit) {
            *slot = h as u8;
        }
    })
}
