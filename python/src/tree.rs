//! The tree a `Mesh` traces: the wide fast path, a generic tree of any volume kind and
//! traversal, or no tree at all (brute force) — chosen by name at run time.

use std::marker::PhantomData;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::io::{Provenance, StoredVolume};
use bvhrender::bvh::traverse::{BruteForce, Counts, Dfs, NoCount, Ordered, PriorityQueue};
use bvhrender::bvh::volume::{Aabb, BvKind};
use bvhrender::bvh::wide::{self, WideBuilder, WideBvh, WideParams};
use bvhrender::bvh::{Bvh, Traversal, TraversalKind};
use bvhrender::geometry::{Hit, Ray, Triangle};

/// The name of the brute-force choice of `builder`.
pub const BRUTE: &str = "brute";

/// What the caller asked for, by name, before it is resolved against what the layouts support.
pub struct Request<'a> {
    /// `bv=`.
    pub bv: &'a str,
    /// `builder=`.
    pub builder: &'a str,
    /// `traverse=`.
    pub traverse: &'a str,
    /// `arity=`.
    pub arity: usize,
    /// `leaf_size=`.
    pub leaf_size: Option<usize>,
    /// `layout=`.
    pub layout: &'a str,
}

/// How the answers to a request were resolved.
#[derive(Clone, Copy, Debug)]
pub struct Resolved {
    /// The volume kind (brute force: none).
    pub bv: Option<BvKind>,
    /// The builder (brute force: none).
    pub builder: Option<BuilderKind>,
    /// The traversal (brute force: none).
    pub traverse: Option<TraversalKind>,
    /// The parameters the tree was built with.
    pub params: BuildParams,
    /// `"wide"`, `"generic"` or `"brute"`.
    pub layout: &'static str,
}

/// A generic tree (or no tree) behind one object-safe face, so that the 14 volume kinds × 3
/// traversals become one value chosen at run time.
pub trait Tracer: Send + Sync {
    /// The closest hit, without counting.
    fn closest(&self, tris: &[Triangle], ray: &Ray) -> Option<Hit>;
    /// Whether anything is hit, without counting.
    fn any(&self, tris: &[Triangle], ray: &Ray) -> bool;
    /// The closest hit, counting into `c`.
    fn closest_counted(&self, tris: &[Triangle], ray: &Ray, c: &mut Counts) -> Option<Hit>;
    /// Whether anything is hit, counting into `c`.
    fn any_counted(&self, tris: &[Triangle], ray: &Ray, c: &mut Counts) -> bool;
    /// The tree's statistics as `(name, value)` pairs.
    fn stats(&self, params: &BuildParams) -> Vec<(&'static str, f64)>;
    /// The tree in the crate's saved-tree format (`Bvh::write_with`, recording
    /// `provenance`); empty for brute force.
    fn save(&self, provenance: &Provenance) -> Vec<u8>;
}

/// A generic tree of volume kind `V`, traced by `T`.
struct Generic<V, T> {
    bvh: Bvh<V>,
    traversal: PhantomData<fn() -> T>,
}

impl<V, T> Tracer for Generic<V, T>
where
    V: StoredVolume + Send + Sync,
    T: Traversal,
{
    fn save(&self, provenance: &Provenance) -> Vec<u8> {
        let mut out = Vec::new();
        // Writing to a Vec cannot fail.
        let _ = self.bvh.write_with(&mut out, provenance);
        out
    }
    fn closest(&self, tris: &[Triangle], ray: &Ray) -> Option<Hit> {
        self.bvh
            .closest_hit_with::<T, _, _>(tris, ray, &mut NoCount)
    }
    fn any(&self, tris: &[Triangle], ray: &Ray) -> bool {
        self.bvh.any_hit_with::<T, _, _>(tris, ray, &mut NoCount)
    }
    fn closest_counted(&self, tris: &[Triangle], ray: &Ray, c: &mut Counts) -> Option<Hit> {
        self.bvh.closest_hit_with::<T, _, _>(tris, ray, c)
    }
    fn any_counted(&self, tris: &[Triangle], ray: &Ray, c: &mut Counts) -> bool {
        self.bvh.any_hit_with::<T, _, _>(tris, ray, c)
    }
    fn stats(&self, params: &BuildParams) -> Vec<(&'static str, f64)> {
        let s = self.bvh.stats(params);
        vec![
            ("nodes", s.nodes as f64),
            ("leaves", s.leaves as f64),
            ("max_depth", s.max_depth as f64),
            ("mean_leaf_depth", s.mean_leaf_depth),
            ("max_leaf_size", s.max_leaf_size as f64),
            ("mean_leaf_size", s.mean_leaf_size),
            ("mean_arity", s.mean_arity),
            ("max_arity", s.max_arity as f64),
            ("sah", s.sah_cost),
            ("bytes", s.bytes as f64),
        ]
    }
}

/// No tree: every ray tests every triangle (the oracle).
struct Brute;

impl Tracer for Brute {
    fn closest(&self, tris: &[Triangle], ray: &Ray) -> Option<Hit> {
        BruteForce::closest(tris, ray, &mut NoCount)
    }
    fn any(&self, tris: &[Triangle], ray: &Ray) -> bool {
        BruteForce::occluded(tris, ray, &mut NoCount)
    }
    fn closest_counted(&self, tris: &[Triangle], ray: &Ray, c: &mut Counts) -> Option<Hit> {
        BruteForce::closest(tris, ray, c)
    }
    fn any_counted(&self, tris: &[Triangle], ray: &Ray, c: &mut Counts) -> bool {
        BruteForce::occluded(tris, ray, c)
    }
    fn stats(&self, _: &BuildParams) -> Vec<(&'static str, f64)> {
        vec![("nodes", 0.0), ("sah", 0.0), ("bytes", 0.0)]
    }
    fn save(&self, _: &Provenance) -> Vec<u8> {
        Vec::new()
    }
}

/// The tree a mesh traces.
pub enum Tree {
    /// The fast path: SIMD nodes over blocks of four triangles.
    Wide(WideBvh),
    /// Anything else.
    Dyn(Box<dyn Tracer>),
}

/// The generic tree of kind `V`: built, or read from `saved` (checked against `tris`).
fn generic<V, T>(
    tris: &[Triangle],
    builder: BuilderKind,
    params: &BuildParams,
    saved: Option<&[u8]>,
) -> Result<Box<dyn Tracer>, String>
where
    V: StoredVolume + Send + Sync + 'static,
    T: Traversal + 'static,
{
    let bvh = match saved {
        Some(bytes) => Bvh::<V>::read_for(bytes, tris).map_err(|e| format!("saved tree: {e}"))?,
        None => Bvh::<V>::build(tris, builder, params).map_err(|e| e.to_string())?,
    };
    Ok(Box::new(Generic::<V, T> {
        bvh,
        traversal: PhantomData,
    }))
}

fn generic_of_kind(
    tris: &[Triangle],
    bv: BvKind,
    builder: BuilderKind,
    traverse: TraversalKind,
    params: &BuildParams,
    saved: Option<&[u8]>,
) -> Result<Box<dyn Tracer>, String> {
    macro_rules! build {
        ($v:ty) => {
            match traverse {
                TraversalKind::Dfs => generic::<$v, Dfs>(tris, builder, params, saved),
                TraversalKind::Ordered => generic::<$v, Ordered>(tris, builder, params, saved),
                TraversalKind::PriorityQueue => {
                    generic::<$v, PriorityQueue>(tris, builder, params, saved)
                }
            }
        };
    }
    bvhrender::with_bv_kind!(bv, build)
}

/// Why the wide layout cannot hold this request, or `None` if it can.
fn wide_obstacle(bv: BvKind, traverse: TraversalKind, arity: usize) -> Option<String> {
    if bv != BvKind::Aabb {
        Some(format!(
            "it holds boxes only (bv=\"aabb\"), not bv=\"{bv}\""
        ))
    } else if traverse != TraversalKind::Ordered {
        Some(format!(
            "its traversal is ordered (traverse=\"ordered\"), not traverse=\"{traverse}\""
        ))
    } else if ![2, 4, 8].contains(&arity) {
        Some(format!(
            "its nodes are 4 or 8 wide (arity 2 = the CPU's widest, 4 or 8), not arity={arity}"
        ))
    } else {
        None
    }
}

/// Builds the tree a request names over `tris`, or says which name or value is wrong.
pub fn build(tris: &[Triangle], req: &Request<'_>) -> Result<(Tree, Resolved), String> {
    BUILDS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    build_or_load(tris, req, None)
}

/// Trees built (not loaded) in this process: what shows that a loaded or unpickled mesh,
/// or a Dask worker's, did not build its tree again.
pub static BUILDS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// The tree a request names, read from `saved` (the crate's saved-tree format, checked in
/// full and against `tris` as the crate's readers check it) instead of built.
pub fn load(
    tris: &[Triangle],
    req: &Request<'_>,
    saved: &[u8],
) -> Result<(Tree, Resolved), String> {
    build_or_load(tris, req, Some(saved))
}

fn build_or_load(
    tris: &[Triangle],
    req: &Request<'_>,
    saved: Option<&[u8]>,
) -> Result<(Tree, Resolved), String> {
    if !["auto", "generic", "wide"].contains(&req.layout) {
        return Err(format!(
            "unknown layout '{}' (one of: auto, generic, wide)",
            req.layout
        ));
    }
    if req.arity < 2 {
        return Err(format!("arity must be at least 2, got {}", req.arity));
    }
    if req.leaf_size == Some(0) {
        return Err("leaf_size must be at least 1, got 0".to_owned());
    }
    let bv: BvKind = req.bv.parse().map_err(|e| format!("bv: {e}"))?;
    let traverse: TraversalKind = req.traverse.parse().map_err(|e| format!("traverse: {e}"))?;
    if req.builder == BRUTE {
        if req.layout == "wide" {
            return Err("layout=\"wide\" needs a tree, and builder=\"brute\" builds none".into());
        }
        let params = BuildParams::new();
        let resolved = Resolved {
            bv: None,
            builder: None,
            traverse: None,
            params,
            layout: "brute",
        };
        return Ok((Tree::Dyn(Box::new(Brute)), resolved));
    }
    let builder: BuilderKind = req
        .builder
        .parse()
        .map_err(|e| format!("builder: {e}, or {BRUTE}"))?;
    let obstacle = wide_obstacle(bv, traverse, req.arity);
    let wide = match (req.layout, obstacle) {
        ("wide", Some(why)) => return Err(format!("layout=\"wide\" cannot be used: {why}")),
        ("wide", None) | ("auto", None) => true,
        _ => false,
    };
    let base = if wide {
        WideParams::fast_build().build_params
    } else {
        BuildParams::new()
    };
    let params = match req.leaf_size {
        Some(n) => base.with_max_leaf_size(n),
        None => base,
    };
    let mut resolved = Resolved {
        bv: Some(bv),
        builder: Some(builder),
        traverse: Some(traverse),
        params,
        layout: "generic",
    };
    if wide {
        let layout = match req.arity {
            4 => wide::NodeWidth::Four,
            8 => wide::NodeWidth::Eight,
            _ => wide::NodeWidth::Widest,
        };
        if let Some(bytes) = saved {
            let tree = WideBvh::read_sized_for(bytes, bytes.len() as u64, tris)
                .map_err(|e| format!("saved tree: {e}"))?;
            resolved.layout = "wide";
            return Ok((Tree::Wide(tree), resolved));
        }
        let wide = WideParams::fast_build()
            .with_build_params(params)
            .with_width(layout);
        let tree = match builder {
            BuilderKind::BinnedSah => WideBvh::new(tris, &wide.with_builder(WideBuilder::Binned)),
            BuilderKind::Sah => WideBvh::new(tris, &wide.with_builder(WideBuilder::Sweep)),
            other => other
                .build::<Aabb, _>(tris, &params.with_arity(2))
                .and_then(|bvh| WideBvh::compile(bvh, tris, &wide)),
        }
        .map_err(|e| e.to_string())?;
        resolved.layout = "wide";
        return Ok((Tree::Wide(tree), resolved));
    }
    let params = params.with_arity(req.arity);
    resolved.params = params;
    let tracer = generic_of_kind(tris, bv, builder, traverse, &params, saved)?;
    Ok((Tree::Dyn(tracer), resolved))
}

/// The wide tree's statistics, named as the generic tree's are where they mean the same.
pub fn wide_stats(tree: &WideBvh, params: &BuildParams) -> Vec<(&'static str, f64)> {
    vec![
        ("nodes", tree.node_count() as f64),
        ("blocks", tree.blocks().len() as f64),
        ("max_depth", tree.depth().saturating_sub(1) as f64),
        ("arity", tree.arity() as f64),
        ("sah", tree.sah_cost(params)),
        ("bytes", tree.memory_bytes() as f64),
        ("triangle_bytes", tree.triangle_bytes() as f64),
        ("arena_bytes", tree.arena_bytes() as f64),
    ]
}
