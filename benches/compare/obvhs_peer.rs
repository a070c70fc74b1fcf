//! obvhs 0.4's views: its BVH2 and CWBVH traversals over its PLOC presets. It is given this
//! crate's watertight triangle test as its intersection callback (the `-wt` suffix) so that
//! every view answers the same question; `obvhs-cwbvh-medium-mt` uses obvhs's own
//! Möller–Trumbore test as it ships, and may disagree where a ray crosses a shared edge.

use std::time::Duration;

use bvhrender::bvh::build::BuildParams;
use bvhrender::bvh::volume::Aabb;
use bvhrender::geometry::{Ray, Triangle};
use glam::{Vec3, Vec3A};
use obvhs::bvh2::builder::build_bvh2_from_tris;
use obvhs::bvh2::Bvh2;
use obvhs::cwbvh::builder::build_cwbvh_from_tris;
use obvhs::cwbvh::CwBvh;
use obvhs::ray::RayHit;
use obvhs::BvhBuildParams;

use super::check::Answer;
use super::{stat_line, time, BuildView, Query, Tolerance, Tracer, View};

type Preset = (&'static str, fn() -> BvhBuildParams);
const PRESETS: [Preset; 3] = [
    ("fastest", BvhBuildParams::fastest_build),
    ("medium", BvhBuildParams::medium_build),
    ("slow", BvhBuildParams::slow_build),
];

/// The triangles in obvhs's type.
pub fn triangles(tris: &[Triangle]) -> Vec<obvhs::triangle::Triangle> {
    tris.iter()
        .map(|t| obvhs::triangle::Triangle {
            v0: Vec3A::from(t.v[0]),
            v1: Vec3A::from(t.v[1]),
            v2: Vec3A::from(t.v[2]),
        })
        .collect()
}

/// A ray in obvhs's type.
pub fn ray(r: &Ray) -> obvhs::ray::Ray {
    obvhs::ray::Ray::new(Vec3A::from(r.origin), Vec3A::from(r.dir), r.t_min, r.t_max)
}

fn cwbvh(tris: &[obvhs::triangle::Triangle], preset: fn() -> BvhBuildParams) -> CwBvh {
    build_cwbvh_from_tris(tris, preset(), &mut Duration::default())
}

fn bvh2(tris: &[obvhs::triangle::Triangle], preset: fn() -> BvhBuildParams) -> Bvh2 {
    build_bvh2_from_tris(tris, preset(), &mut Duration::default())
}

/// The two traversals of obvhs's two tree types, which share their signatures but no trait.
trait Traverse: Sync {
    fn indices(&self) -> &[u32];
    fn closest(
        &self,
        ray: obvhs::ray::Ray,
        hit: &mut RayHit,
        test: impl FnMut(&obvhs::ray::Ray, usize) -> f32,
    ) -> bool;
    fn miss(&self, ray: obvhs::ray::Ray, test: impl FnMut(&obvhs::ray::Ray, usize) -> f32) -> bool;
}

macro_rules! traverse {
    ($tree:ty) => {
        impl Traverse for $tree {
            fn indices(&self) -> &[u32] {
                &self.primitive_indices
            }
            #[inline(always)]
            fn closest(
                &self,
                ray: obvhs::ray::Ray,
                hit: &mut RayHit,
                test: impl FnMut(&obvhs::ray::Ray, usize) -> f32,
            ) -> bool {
                self.ray_traverse(ray, hit, test)
            }
            #[inline(always)]
            fn miss(
                &self,
                ray: obvhs::ray::Ray,
                test: impl FnMut(&obvhs::ray::Ray, usize) -> f32,
            ) -> bool {
                self.ray_traverse_miss(ray, test)
            }
        }
    };
}
traverse!(Bvh2);
traverse!(CwBvh);

/// One obvhs tree with a triangle test: this crate's watertight one (`WATERTIGHT`), else
/// obvhs's Möller–Trumbore.
struct Obvhs<'a, B, const WATERTIGHT: bool> {
    bvh: &'a B,
    tris: &'a [Triangle],
    ob_tris: &'a [obvhs::triangle::Triangle],
}

impl<B: Traverse, const WATERTIGHT: bool> Tracer for Obvhs<'_, B, WATERTIGHT> {
    fn trace(&self, query: Query, ray: &Ray, ob: &obvhs::ray::Ray) -> Answer {
        let ids = self.bvh.indices();
        let test = |or: &obvhs::ray::Ray, id: usize| {
            let prim = ids[id] as usize;
            if WATERTIGHT {
                watertight_t(&self.tris[prim], ray, or)
            } else {
                self.ob_tris[prim].intersect(or)
            }
        };
        match query {
            Query::Closest => {
                let mut hit = RayHit::none();
                self.bvh
                    .closest(*ob, &mut hit, test)
                    .then(|| (hit.t, ids[hit.primitive_id as usize]))
            }
            Query::Occluded => Query::occluded(!self.bvh.miss(*ob, test)),
        }
    }
}

/// This crate's watertight test as an obvhs callback: `t`, or ∞ for a miss, within the
/// callback ray's current `[tmin, tmax]`.
#[inline(always)]
fn watertight_t(tri: &Triangle, base: &Ray, r: &obvhs::ray::Ray) -> f32 {
    let ray = Ray {
        t_max: r.tmax,
        ..*base
    };
    tri.intersect_watertight(&ray)
        .map_or(f32::INFINITY, |h| h.t)
}

/// The SAH cost of obvhs's BVH2 by the formula of [`bvhrender::bvh::TreeStats::sah_cost`]
/// (unit costs: `Σ_inner A/A_root·2 + Σ_leaves A/A_root·|leaf|`). Computed on its nodes
/// directly: with spatial splits (the `slow` preset) a triangle may sit in two leaves, which
/// `Bvh::from_parts` rightly refuses.
fn bvh2_sah(b: &Bvh2, params: &BuildParams) -> f64 {
    let area = |n: &obvhs::bvh2::node::Bvh2Node| {
        Aabb::new(Vec3::from(n.aabb.min), Vec3::from(n.aabb.max)).surface_area() as f64
    };
    let root = area(&b.nodes[0]);
    b.nodes
        .iter()
        .map(|n| {
            let rel = area(n) / root;
            if n.prim_count > 0 {
                rel * params.intersection_cost as f64 * n.prim_count as f64
            } else {
                rel * params.traversal_cost as f64 * 2.0
            }
        })
        .sum()
}

/// obvhs's trees over one scene, by preset.
pub struct Trees {
    cw: Vec<(&'static str, CwBvh)>,
    bvh2: Vec<(&'static str, Bvh2)>,
    ob_tris: Vec<obvhs::triangle::Triangle>,
}

impl Trees {
    /// Builds both tree types for every preset once, printing build times, SAH costs (of the
    /// BVH2) and memory.
    pub fn new(tris: &[Triangle]) -> Self {
        let params = BuildParams::new();
        let ob_tris = triangles(tris);
        let (mut cw, mut b2) = (Vec::new(), Vec::new());
        for (name, preset) in PRESETS {
            let (c, t_c) = time(|| cwbvh(&ob_tris, preset));
            let c_bytes =
                c.nodes.len() * std::mem::size_of_val(&c.nodes[0]) + c.primitive_indices.len() * 4;
            let (b, t_b) = time(|| bvh2(&ob_tris, preset));
            let b_bytes =
                b.nodes.len() * std::mem::size_of_val(&b.nodes[0]) + b.primitive_indices.len() * 4;
            let n = tris.len();
            stat_line(&format!("obvhs cwbvh {name}"), t_c, f64::NAN, c_bytes, n);
            let sah = bvh2_sah(&b, &params);
            stat_line(&format!("obvhs bvh2 {name} (binary)"), t_b, sah, b_bytes, n);
            cw.push((name, c));
            b2.push((name, b));
        }
        Trees {
            cw,
            bvh2: b2,
            ob_tris,
        }
    }

    /// `obvhs-bvh2-medium-wt`, then every preset's `obvhs-cwbvh-*-wt`, with
    /// `obvhs-cwbvh-medium-mt` after the medium one.
    pub fn views<'a>(&'a self, tris: &'a [Triangle]) -> Vec<View<'a>> {
        let ob_tris = &self.ob_tris[..];
        let exact = |name: String, tracer: Box<dyn Tracer + 'a>| View {
            name,
            tracer,
            tolerance: Tolerance::Exact,
        };
        let mut views = Vec::new();
        for (name, bvh) in self.bvh2.iter().filter(|(name, _)| *name == "medium") {
            let tree = Obvhs::<_, true> { bvh, tris, ob_tris };
            views.push(exact(format!("obvhs-bvh2-{name}-wt"), Box::new(tree)));
        }
        for (name, bvh) in &self.cw {
            let tree = Obvhs::<_, true> { bvh, tris, ob_tris };
            views.push(exact(format!("obvhs-cwbvh-{name}-wt"), Box::new(tree)));
            if *name == "medium" {
                views.push(View {
                    name: format!("obvhs-cwbvh-{name}-mt"),
                    tracer: Box::new(Obvhs::<_, false> { bvh, tris, ob_tris }),
                    tolerance: Tolerance::SharedEdges { extra: 0 },
                });
            }
        }
        views
    }
}

/// obvhs's builds of the build group: the CWBVH of every preset and the fastest BVH2.
pub fn build_views(ob: &[obvhs::triangle::Triangle]) -> Vec<BuildView<'_>> {
    let mut views: Vec<BuildView<'_>> = PRESETS
        .iter()
        .map(|&(name, preset)| BuildView {
            name: format!("obvhs-cwbvh-{name}"),
            build: Box::new(move || cwbvh(ob, preset).nodes.len()),
        })
        .collect();
    views.push(BuildView {
        name: "obvhs-bvh2-fastest".into(),
        build: Box::new(move || bvh2(ob, BvhBuildParams::fastest_build).nodes.len()),
    });
    views
}
