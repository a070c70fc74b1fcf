//! What a render measured, as text for people and as JSON for scripts.

use std::fmt::{self, Write as _};

use super::{BuilderChoice, IntersectKind, Layout};
use crate::bvh::build::BuildParams;
use crate::bvh::traverse::Counts;
use crate::bvh::volume::BvKind;
use crate::bvh::wide::PacketCounts;
use crate::bvh::{TraversalKind, TreeStats};

/// The counters of every ray of a render, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RayCounts {
    /// Summed over the primary rays.
    pub primary: Counts,
    /// Summed over the shadow rays.
    pub shadow: Counts,
}

/// What one render did and how long it took.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderStats {
    /// The acceleration structure.
    pub builder: BuilderChoice,
    /// The traversal (unused by brute force).
    pub traverse: TraversalKind,
    /// The bounding-volume kind (unused by brute force).
    pub bv: BvKind,
    /// The build parameters.
    pub params: BuildParams,
    /// Threads that traced.
    pub threads: usize,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Primitives in the scene.
    pub primitives: usize,
    /// Whether shadow rays were cast.
    pub shadows: bool,
    /// Seconds spent building the tree.
    pub build_seconds: f64,
    /// Seconds spent casting and shading primary and shadow rays, traced without counters.
    pub trace_seconds: f64,
    /// Seconds of the counted pass that gave [`RenderStats::counts`], when there was one.
    pub count_seconds: Option<f64>,
    /// Primary rays cast (one per pixel).
    pub primary_rays: u64,
    /// Shadow rays cast.
    pub shadow_rays: u64,
    /// Traversal counters, when the render counted.
    pub counts: Option<RayCounts>,
    /// What the batch queries traced as packets, primary rays then shadow rays: from the
    /// counted pass, when the render counted and traced in batches (the wide layout).
    pub packets: Option<[PacketCounts; 2]>,
    /// The tree's shape and SAH cost; `None` for brute force and the wide layout.
    pub tree: Option<TreeStats>,
    /// The layout that traced ([`Layout::Generic`] or [`Layout::Wide`]).
    pub layout: Layout,
    /// The ray–primitive test.
    pub intersect: IntersectKind,
    /// Groups of the scene's own hierarchy that the scene-graph builder used.
    pub hierarchy_groups: Option<usize>,
    /// The wide layout's tree.
    pub wide_tree: Option<WideTreeStats>,
    /// The two-level tree of an instanced scene; `None` for a flattened one.
    pub instancing: Option<InstancingStats>,
    /// Seconds `--bv auto` / `--builder auto` spent choosing ([`crate::render::auto::choose`],
    /// one thread), when they did; not part of `build_seconds`.
    pub auto_seconds: Option<f64>,
}

/// The shape of a [`WideBvh`](crate::bvh::wide::WideBvh).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WideTreeStats {
    /// Children per node: 8 where the CPU has AVX2, else 4.
    pub arity: usize,
    /// Nodes.
    pub nodes: usize,
    /// Deepest node level (root = 1).
    pub max_depth: usize,
    /// SAH cost with the wide layout's build constants.
    pub sah_cost: f64,
    /// Bytes of the nodes.
    pub bytes: usize,
    /// Bytes of the leaf blocks (the triangles, copied).
    pub triangle_bytes: usize,
    /// Bytes of the 8-wide single rays' arena: a second copy of nodes and triangles laid out
    /// for those queries (0 without one), so that `bytes + triangle_bytes + arena_bytes` is
    /// what the tree holds.
    pub arena_bytes: usize,
}

/// The two levels of an instanced scene's tree (`bvh::instance::TwoLevelBvh`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InstancingStats {
    /// Mesh instances placed (the top level's primitives).
    pub instances: usize,
    /// Meshes stored, each with its own bottom-level tree.
    pub meshes: usize,
    /// Triangles stored: every mesh once.
    pub unique_triangles: usize,
    /// Triangles placed in the world: every mesh once per instance (the flattened scene's).
    pub triangles: usize,
    /// Bytes of the bottom level: every mesh's wide tree and its triangle blocks, once.
    pub blas_bytes: usize,
    /// Bytes of the top level: its tree and the per-instance data.
    pub tlas_bytes: usize,
}

/// The four counter means of `counts` over `rays` rays (`None` for no rays).
fn means(counts: Counts, rays: u64) -> Option<[f64; 4]> {
    (rays > 0).then(|| {
        let r = rays as f64;
        [
            counts.bv_tests as f64 / r,
            counts.bv_hits as f64 / r,
            counts.prim_tests as f64 / r,
            counts.nodes_visited as f64 / r,
        ]
    })
}

const MEAN_KEYS: [&str; 4] = [
    "bv_tests_per_ray",
    "bv_hits_per_ray",
    "prim_tests_per_ray",
    "nodes_visited_per_ray",
];

impl RenderStats {
    /// All rays cast.
    pub fn rays(&self) -> u64 {
        self.primary_rays + self.shadow_rays
    }

    /// Rays cast per second of tracing.
    pub fn rays_per_second(&self) -> f64 {
        if self.trace_seconds > 0.0 {
            self.rays() as f64 / self.trace_seconds
        } else {
            0.0
        }
    }

    /// The counters of all rays together.
    pub fn all_counts(&self) -> Option<Counts> {
        self.counts.map(|c| {
            let mut all = c.primary;
            all += c.shadow;
            all
        })
    }

    fn uses_tree(&self) -> bool {
        matches!(self.builder, BuilderChoice::Bvh(_))
    }

    /// The statistics as one JSON object.
    ///
    /// # Keys (`--stats-json`)
    ///
    /// One flat object. Configuration: `scene` (the path given), `builder`, `traverse`, `bv`
    /// (`traverse` and `bv` are `null` for `--builder brute`), `leaf_size`, `bins`, `arity`,
    /// `threads`, `width`, `height`, `primitives`, `shadows`, `layout` (`generic` or `wide`: the
    /// layout that traced, `--layout auto` resolved), `intersect` (`watertight` or `fast`),
    /// `hierarchy_groups` (the groups of the file's own hierarchy that `--builder scene-graph`
    /// used; `null` otherwise, and for a file without one), `auto_seconds` (what `--bv auto` or
    /// `--builder auto` spent choosing; `null` without them).
    /// Times: `build_seconds` (the BVH build; 0 for brute force), `trace_seconds` (casting and
    /// shading all primary and shadow rays, always without counting code; excludes loading,
    /// building and writing), `count_seconds` (the second, counted pass that gives the counters
    /// when they are wanted; `null` without one).
    /// Rays: `primary_rays`, `shadow_rays`, `rays_per_second` (both kinds over `trace_seconds`).
    /// Counters, means per ray over all rays: `bv_tests_per_ray` (the lecture's `n`),
    /// `bv_hits_per_ray` (`m`), `prim_tests_per_ray`, `nodes_visited_per_ray`; the same four
    /// with a `primary_` or `shadow_` prefix for each kind of ray alone (`null` where there are
    /// no rays of that kind). Packets (the wide layout's batch queries, counted pass only; `null`
    /// otherwise or without packets): `primary_rays_per_packet`, `primary_packet_fraction` (of
    /// the rays, those traced in packets), `primary_leaf_lanes_active` (of the lanes of the
    /// packets' leaf tests, those whose ray reached the leaf), and the same with `shadow_`. In the wide layout a node holds 4 or 8 child boxes: `n` counts the
    /// child boxes tested (occupied slots of each node tested), `m` the child boxes hit, and
    /// primitive tests the triangle lanes tested. Tree (all
    /// `null` for brute force): `nodes`, `leaves`, `max_depth`, `mean_leaf_depth`,
    /// `max_leaf_size`, `mean_leaf_size`, `sah_cost`, `bvh_bytes`; for the wide layout `nodes`
    /// counts its 4- or 8-wide nodes (`wide_arity` says which; `null` for the generic layout), `bvh_bytes` their bytes, `triangle_bytes` its leaf blocks (the
    /// triangles copied in SIMD order; `null` for the generic layout, which holds indices into
    /// the scene's own shapes), `arena_bytes` the 8-wide single rays' second copy of nodes and
    /// triangles (0 without one; `null` for the generic layout), and the leaf keys are `null`. Instancing (`null` for a flattened
    /// scene; the tree keys above are then `null`, these describe its two levels): `instances`
    /// (mesh instances placed), `meshes` (meshes stored), `unique_triangles` (every mesh once),
    /// `triangles` (placed in the world: the flattened scene's, also `primitives`),
    /// `blas_bytes` (the bottom level: each mesh's wide tree and triangle blocks, once),
    /// `tlas_bytes` (the top level: its tree and the per-instance data).
    pub fn to_json(&self, scene: &str) -> String {
        let mut j = JsonObject::default();
        j.string("scene", scene);
        j.string("builder", &self.builder.to_string());
        let tree_name = |name: String| self.uses_tree().then_some(name);
        j.opt_string("traverse", tree_name(self.traverse.to_string()));
        j.opt_string("bv", tree_name(self.bv.to_string()));
        j.number("leaf_size", self.params.max_leaf_size);
        j.number("bins", self.params.bins);
        j.number("arity", self.params.arity);
        j.number("threads", self.threads);
        j.number("width", self.width);
        j.number("height", self.height);
        j.number("primitives", self.primitives);
        j.raw("shadows", self.shadows);
        j.string("layout", self.layout.name());
        j.string("intersect", self.intersect.name());
        j.opt_number("hierarchy_groups", self.hierarchy_groups);
        j.opt_number("auto_seconds", self.auto_seconds);
        j.number("build_seconds", self.build_seconds);
        j.number("trace_seconds", self.trace_seconds);
        j.opt_number("count_seconds", self.count_seconds);
        j.number("primary_rays", self.primary_rays);
        j.number("shadow_rays", self.shadow_rays);
        j.number("rays_per_second", self.rays_per_second());
        let kinds = [
            ("", self.all_counts(), self.rays()),
            (
                "primary_",
                self.counts.map(|c| c.primary),
                self.primary_rays,
            ),
            ("shadow_", self.counts.map(|c| c.shadow), self.shadow_rays),
        ];
        for (prefix, counts, rays) in kinds {
            let values = counts.and_then(|c| means(c, rays));
            for (i, key) in MEAN_KEYS.iter().enumerate() {
                j.opt_number(&format!("{prefix}{key}"), values.map(|v| v[i]));
            }
        }
        for (i, kind) in ["primary", "shadow"].into_iter().enumerate() {
            let p = self.packets.map(|p| p[i]).filter(|p| p.packets > 0);
            j.opt_number(
                &format!("{kind}_rays_per_packet"),
                p.map(|p| p.rays_per_packet()),
            );
            j.opt_number(
                &format!("{kind}_packet_fraction"),
                p.map(|p| p.packet_fraction()),
            );
            j.opt_number(
                &format!("{kind}_leaf_lanes_active"),
                p.map(|p| p.leaf_activity()),
            );
        }
        let (t, w) = (self.tree, self.wide_tree);
        j.opt_number("nodes", t.map(|t| t.nodes).or(w.map(|w| w.nodes)));
        j.opt_number("leaves", t.map(|t| t.leaves));
        j.opt_number(
            "max_depth",
            t.map(|t| t.max_depth).or(w.map(|w| w.max_depth)),
        );
        j.opt_number("mean_leaf_depth", t.map(|t| t.mean_leaf_depth));
        j.opt_number("max_leaf_size", t.map(|t| t.max_leaf_size));
        j.opt_number("mean_leaf_size", t.map(|t| t.mean_leaf_size));
        j.opt_number("sah_cost", t.map(|t| t.sah_cost).or(w.map(|w| w.sah_cost)));
        j.opt_number("bvh_bytes", t.map(|t| t.bytes).or(w.map(|w| w.bytes)));
        j.opt_number("triangle_bytes", w.map(|w| w.triangle_bytes));
        j.opt_number("arena_bytes", w.map(|w| w.arena_bytes));
        j.opt_number("wide_arity", w.map(|w| w.arity));
        let i = self.instancing;
        j.opt_number("instances", i.map(|i| i.instances));
        j.opt_number("meshes", i.map(|i| i.meshes));
        j.opt_number("unique_triangles", i.map(|i| i.unique_triangles));
        j.opt_number("triangles", i.map(|i| i.triangles));
        j.opt_number("blas_bytes", i.map(|i| i.blas_bytes));
        j.opt_number("tlas_bytes", i.map(|i| i.tlas_bytes));
        j.finish()
    }

    /// The statistics as a few lines of text.
    pub fn to_text(&self, scene: &str) -> String {
        let mut s = String::new();
        // Writing to a String cannot fail.
        let _ = self.write_text(&mut s, scene);
        s
    }

    fn write_text(&self, s: &mut String, scene: &str) -> fmt::Result {
        writeln!(
            s,
            "scene      {scene}: {} primitives, {}x{} pixels, {} threads",
            self.primitives, self.width, self.height, self.threads
        )?;
        match self.builder {
            BuilderChoice::Bvh(kind) => writeln!(
                s,
                "bvh        builder {kind}, bv {}, traverse {}, leaf size {}, {} bins, arity {}",
                self.bv,
                self.traverse,
                self.params.max_leaf_size,
                self.params.bins,
                self.params.arity
            )?,
            BuilderChoice::BruteForce => writeln!(s, "bvh        none (brute force)")?,
        }
        if let Some(groups) = self.hierarchy_groups {
            writeln!(s, "hierarchy  the file's own: {groups} groups")?;
        }
        match (self.layout, self.wide_tree) {
            _ if self.instancing.is_some() => writeln!(
                s,
                "layout     two levels (a top-level tree over the instances, a wide tree per \
                 mesh), intersect {}",
                self.intersect
            )?,
            (Layout::Wide, Some(w)) => writeln!(
                s,
                "layout     wide ({}-wide SIMD nodes, triangles in blocks of 4; n counts child \
                 boxes, primitive tests triangle lanes), intersect {}",
                w.arity, self.intersect
            )?,
            _ => writeln!(s, "layout     generic, intersect {}", self.intersect)?,
        }
        if let Some(auto) = self.auto_seconds {
            writeln!(
                s,
                "auto       {auto:.6} s choosing (the candidates are listed above)"
            )?;
        }
        writeln!(s, "build      {:.6} s", self.build_seconds)?;
        writeln!(
            s,
            "trace      {:.6} s: {} primary + {} shadow rays, {:.3} Mrays/s",
            self.trace_seconds,
            self.primary_rays,
            self.shadow_rays,
            self.rays_per_second() / 1e6
        )?;
        if let Some(count) = self.count_seconds {
            writeln!(
                s,
                "counting   {count:.6} s (a second, counted pass; not in trace)"
            )?;
        }
        if let Some(c) = self.counts {
            let kinds = [
                ("all rays", self.all_counts(), self.rays()),
                ("primary", Some(c.primary), self.primary_rays),
                ("shadow", Some(c.shadow), self.shadow_rays),
            ];
            for (label, counts, rays) in kinds {
                if let Some([n, m, p, v]) = counts.and_then(|c| means(c, rays)) {
                    writeln!(
                        s,
                        "per ray    {label:<9} n (bv tests) {n:.2}, m (bv hits) {m:.2}, \
                         primitive tests {p:.2}, nodes visited {v:.2}"
                    )?;
                }
            }
        }
        if let Some(p) = self.packets {
            for (label, p) in [("primary", p[0]), ("shadow", p[1])] {
                if p.packets > 0 {
                    writeln!(
                        s,
                        "packets    {label:<9} {:.2} rays per packet, {:.1} % of rays in packets, \
                         {:.1} % of lanes active at leaves",
                        p.rays_per_packet(),
                        100.0 * p.packet_fraction(),
                        100.0 * p.leaf_activity()
                    )?;
                }
            }
        }
        if let Some(t) = self.tree {
            writeln!(
                s,
                "tree       {} nodes, {} leaves, depth {} (mean leaf depth {:.2}), \
                 leaf size max {} mean {:.2}, SAH cost {:.3}, {} bytes",
                t.nodes,
                t.leaves,
                t.max_depth,
                t.mean_leaf_depth,
                t.max_leaf_size,
                t.mean_leaf_size,
                t.sah_cost,
                t.bytes
            )?;
        }
        if let Some(i) = self.instancing {
            writeln!(
                s,
                "instances  {} placed of {} meshes: {} unique triangles, {} in the world; \
                 bottom level {} bytes, top level {} bytes",
                i.instances, i.meshes, i.unique_triangles, i.triangles, i.blas_bytes, i.tlas_bytes
            )?;
        }
        if let Some(w) = self.wide_tree {
            writeln!(
                s,
                "tree       {} {}-wide nodes, depth {}, SAH cost {:.3}, {} bytes of nodes, {} \
                 bytes of triangle blocks, {} bytes of single-ray arena",
                w.nodes, w.arity, w.max_depth, w.sah_cost, w.bytes, w.triangle_bytes, w.arena_bytes
            )?;
        }
        Ok(())
    }
}

/// A flat JSON object written by hand: the values are names and numbers, nothing nested.
#[derive(Default)]
struct JsonObject {
    fields: Vec<String>,
}

impl JsonObject {
    fn raw(&mut self, key: &str, value: impl fmt::Display) {
        self.fields.push(format!("  {}: {value}", quote(key)));
    }
    fn string(&mut self, key: &str, value: &str) {
        self.raw(key, quote(value));
    }
    fn opt_string(&mut self, key: &str, value: Option<String>) {
        match value {
            Some(v) => self.string(key, &v),
            None => self.raw(key, "null"),
        }
    }
    fn number(&mut self, key: &str, value: impl Into<JsonNumber>) {
        self.raw(key, value.into());
    }
    fn opt_number<N: Into<JsonNumber>>(&mut self, key: &str, value: Option<N>) {
        match value {
            Some(v) => self.number(key, v),
            None => self.raw(key, "null"),
        }
    }
    fn finish(self) -> String {
        format!("{{\n{}\n}}\n", self.fields.join(",\n"))
    }
}

/// A JSON number: integers exactly, floats in Rust's shortest round-trip form (non-finite
/// floats, which JSON cannot express, become `null`).
enum JsonNumber {
    Int(u64),
    Float(f64),
}

impl From<u64> for JsonNumber {
    fn from(n: u64) -> Self {
        JsonNumber::Int(n)
    }
}
impl From<u32> for JsonNumber {
    fn from(n: u32) -> Self {
        JsonNumber::Int(n.into())
    }
}
impl From<usize> for JsonNumber {
    fn from(n: usize) -> Self {
        JsonNumber::Int(n as u64)
    }
}
impl From<f64> for JsonNumber {
    fn from(x: f64) -> Self {
        JsonNumber::Float(x)
    }
}

impl fmt::Display for JsonNumber {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            JsonNumber::Int(n) => write!(f, "{n}"),
            JsonNumber::Float(x) if x.is_finite() => write!(f, "{x:?}"),
            JsonNumber::Float(_) => f.write_str("null"),
        }
    }
}

/// `s` as a JSON string literal.
fn quote(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if (c as u32) < 0x20 => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strings_are_escaped() {
        assert_eq!(quote("a\"b\\c\nd"), "\"a\\\"b\\\\c\\u000ad\"");
    }

    #[test]
    fn numbers_are_json() {
        assert_eq!(JsonNumber::from(0.5).to_string(), "0.5");
        assert_eq!(JsonNumber::from(3.0).to_string(), "3.0");
        assert_eq!(JsonNumber::from(f64::NAN).to_string(), "null");
        assert_eq!(JsonNumber::from(7u32).to_string(), "7");
    }
}
