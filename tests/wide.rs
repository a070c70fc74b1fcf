//! The fast path (`bvh::wide`) against brute force and the generic traversal: the same hits
//! bit for bit — `t`, `u`, `v`, normal and primitive (ties to the lower index) — on random
//! soups, rays along the axes and through shared edges, degenerate trees and the real meshes,
//! in both layouts (4-wide SSE2 and, where the CPU has AVX2, 8-wide).

mod common;

/// Both layouts, the 8-wide one only where it runs (else it would repeat the 4-wide one).
fn layouts() -> Vec<NodeWidth> {
    if NodeWidth::eight_available() {
        vec![NodeWidth::Four, NodeWidth::Eight]
    } else {
        eprintln!("wide: no AVX2 here, the 8-wide layout is not tested");
        vec![NodeWidth::Four]
    }
}

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::traverse::{BruteForce, NoCount};
use bvhrender::bvh::volume::Aabb;
use bvhrender::bvh::wide::{NodeWidth, WideBuilder, WideBvh, WideParams};
use bvhrender::bvh::Bvh;
use bvhrender::geometry::{Primitive, Ray, Triangle};
use common::{triangle_soup, Rng};
use glam::Vec3;

fn soup(n: usize, size: f32, rng: &mut Rng) -> Vec<Triangle> {
    (0..n)
        .map(|_| {
            let c = rng.vec3(-10.0, 10.0);
            Triangle::new(
                c + rng.vec3(-size, size),
                c + rng.vec3(-size, size),
                c + rng.vec3(-size, size),
            )
        })
        .collect()
}

/// Rays of every awkward kind: aimed at vertices and edge midpoints (shared edges of meshes),
/// at random points, along the axes (zero direction components, ±0), from inside the scene,
/// with finite ranges, ranges from behind the origin (`t_min < 0`), and a few invalid ones.
fn rays(tris: &[Triangle], n: usize, rng: &mut Rng) -> Vec<Ray> {
    let b = common::bounds_of(tris);
    let (c, r) = (b.center(), b.extent().length().max(1.0));
    let mut out = Vec::with_capacity(n + 8);
    for i in 0..n {
        let origin = c + rng.vec3(-1.0, 1.0).normalize_or(Vec3::X) * r * rng.range(0.0, 1.5);
        let t = &tris[rng.below(tris.len())];
        let target = match i % 6 {
            0 => t.v[rng.below(3)],
            1 => (t.v[0] + t.v[1]) * 0.5,
            2 => t.centroid(),
            _ => b.min + b.extent() * Vec3::new(rng.f32(), rng.f32(), rng.f32()),
        };
        let mut dir = target - origin;
        if i % 7 == 0 {
            // Axis-parallel: zero out one or two components, sometimes as −0.
            let k = rng.below(3);
            dir[k] = if rng.f32() < 0.5 { 0.0 } else { -0.0 };
            if i % 14 == 0 {
                dir[(k + 1) % 3] = 0.0;
            }
        }
        if dir == Vec3::ZERO {
            dir = Vec3::X;
        }
        let ray = match i % 5 {
            0 => Ray::with_interval(origin, dir, rng.range(0.0, 0.5), rng.range(0.5, 2.0)),
            1 => Ray::new(origin, dir.normalize()),
            // Ranges reaching behind the origin (the node test has its own path for them).
            2 if i % 2 == 0 => Ray::with_interval(origin, dir, rng.range(-2.0, 0.0), 2.0),
            2 => Ray::with_interval(origin, dir, f32::NEG_INFINITY, f32::INFINITY),
            _ => Ray::new(origin, dir),
        };
        out.push(ray);
    }
    // Origins exactly on a vertex's coordinate planes, along an axis.
    for t in tris.iter().take(4) {
        let p = t.v[0];
        out.push(Ray::new(Vec3::new(p.x, p.y, b.min.z - 1.0), Vec3::Z));
        out.push(Ray::new(Vec3::new(p.x, b.max.y + 1.0, p.z), -Vec3::Y));
    }
    out.push(Ray::new(c, Vec3::ZERO));
    out.push(Ray::new(Vec3::splat(f32::NAN), Vec3::X));
    out.push(Ray::with_interval(c, Vec3::X, 2.0, 1.0));
    out
}

fn check_against_brute(tris: &[Triangle], wide: &WideBvh, rays: &[Ray], what: &str) {
    for (i, ray) in rays.iter().enumerate() {
        let want = BruteForce::closest(tris, ray, &mut NoCount);
        let got = wide.closest_hit(ray);
        assert_eq!(got, want, "{what}: closest hit of ray {i} {ray:?}");
        let want_any = BruteForce::occluded(tris, ray, &mut NoCount);
        assert_eq!(
            wide.any_hit(ray),
            want_any,
            "{what}: any hit of ray {i} {ray:?}"
        );
    }
}

/// The fast path's tree over `tris` with the leaves of `params`, in `layout`.
fn built(tris: &[Triangle], params: BuildParams, layout: NodeWidth) -> WideBvh {
    let params = WideParams::fast_build()
        .with_build_params(params)
        .with_width(layout);
    WideBvh::new(tris, &params).unwrap()
}

/// `bvh` compiled for the fast path in `layout`.
fn compiled(bvh: Bvh<Aabb>, tris: &[Triangle], layout: NodeWidth) -> WideBvh {
    WideBvh::compile(bvh, tris, &WideParams::fast_build().with_width(layout)).unwrap()
}

/// For each `(n, size, leaf)`: a soup of `n` triangles of `size` and 600 awkward rays at it,
/// then `check` on the tree of every builder and layout with leaves of up to `leaf`.
fn each_soup_tree(
    cases: &[(usize, f32, usize)],
    rng: &mut Rng,
    mut check: impl FnMut(&[Triangle], &[Ray], WideParams, WideBvh),
) {
    for &(n, size, leaf) in cases {
        let tris = soup(n, size, rng);
        let rays = rays(&tris, 600, rng);
        for builder in WideBuilder::ALL {
            for layout in layouts() {
                let params = WideParams::fast_build()
                    .with_build_params(BuildParams::new().with_max_leaf_size(leaf))
                    .with_builder(builder)
                    .with_width(layout);
                let wide = WideBvh::new(&tris, &params).unwrap();
                check(&tris, &rays, params, wide);
            }
        }
    }
}

#[test]
fn random_soups_agree_with_brute_force() {
    let cases = [
        (1, 1.0, 4),
        (2, 1.0, 4),
        (3, 2.0, 1),
        (5, 3.0, 4),
        (17, 2.0, 2),
        (100, 2.0, 4),
        (700, 1.0, 4),
        (3000, 0.5, 8),
        (2000, 1.0, 16),
        (257, 2.0, 12),
    ];
    each_soup_tree(&cases, &mut Rng(7), |tris, rays, params, wide| {
        let (n, builder, layout) = (tris.len(), params.builder, params.width);
        assert_eq!(wide.prim_count(), n);
        assert_eq!(wide.arity(), layout.width());
        let what = format!("{n} tris, {builder}, {layout:?}");
        check_against_brute(tris, &wide, rays, &what);
    });
}

/// Rays leaving the surface (from a vertex, an edge or inside a triangle, `t_min = 0`), at
/// scales from 1e-6 to 1e6: where a triangle's own hit lies within its rounding error the
/// scalar test rejects it (pbrt-v4's δt), and the fast path must decide every such case the
/// same way, whether its cheap bound or its f64 check decides.
#[test]
fn rays_from_surfaces_reject_as_the_scalar_test_does() {
    let mut rng = Rng(0x5eed_0f5e_1f00_d5e7);
    for scale in [1e-6f32, 1e-3, 1.0, 1e3, 1e6] {
        let tris: Vec<Triangle> = soup(400, 3.0, &mut rng)
            .iter()
            .map(|t| Triangle::new(t.v[0] * scale, t.v[1] * scale, t.v[2] * scale))
            .collect();
        let rays: Vec<Ray> = (0..3000)
            .map(|i| {
                let t = &tris[rng.below(tris.len())];
                let (a, b) = (rng.f32(), rng.f32());
                let origin = match i % 3 {
                    0 => t.v[rng.below(3)],
                    1 => t.v[0] + (t.v[1] - t.v[0]) * a,
                    _ => t.v[0] + (t.v[1] - t.v[0]) * (a * 0.5) + (t.v[2] - t.v[0]) * (b * 0.5),
                };
                let dir = rng.vec3(-1.0, 1.0).normalize_or(Vec3::Z);
                Ray::with_interval(origin, dir, 0.0, f32::INFINITY)
            })
            .collect();
        for layout in layouts() {
            let wide = WideBvh::new(&tris, &WideParams::fast_build().with_width(layout)).unwrap();
            check_against_brute(
                &tris,
                &wide,
                &rays,
                &format!("surface rays, scale {scale}, {layout:?}"),
            );
        }
    }
}

#[test]
fn every_builder_compiles_and_agrees() {
    let mut rng = Rng(11);
    let tris = soup(400, 1.5, &mut rng);
    let rays = rays(&tris, 300, &mut rng);
    for kind in BuilderKind::ALL {
        for arity in [2, 4, 8] {
            let params = BuildParams::new().with_arity(arity);
            let bvh: Bvh<Aabb> = kind.build(&tris, &params).unwrap();
            for layout in layouts() {
                let wide = compiled(bvh.clone(), &tris, layout);
                let what = format!("{kind} arity {arity} {layout:?}");
                check_against_brute(&tris, &wide, &rays, &what);
            }
        }
    }
}

/// A grid of unit squares split into triangles: rays through shared edges and vertices must
/// hit (watertightness), and the edge functions there are exactly zero, so the f64 fallback
/// of the test runs inside the SIMD blocks.
#[test]
fn shared_edges_and_vertices_never_leak() {
    let n = 16;
    let mut tris = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let p = |a: usize, b: usize| Vec3::new(a as f32, b as f32, 0.0);
            tris.push(Triangle::new(p(i, j), p(i + 1, j), p(i + 1, j + 1)));
            tris.push(Triangle::new(p(i, j), p(i + 1, j + 1), p(i, j + 1)));
        }
    }
    for layout in layouts() {
        let wide = built(&tris, BuildParams::new(), layout);
        grid_rays_never_leak(&tris, &wide, n);
    }
}

fn grid_rays_never_leak(tris: &[Triangle], wide: &WideBvh, n: usize) {
    let mut rng = Rng(3);
    let mut rays = Vec::new();
    for _ in 0..2000 {
        let (a, b) = (rng.below(n + 1) as f32, rng.below(n + 1) as f32);
        let target = match rng.below(3) {
            0 => Vec3::new(a, b, 0.0),
            1 => Vec3::new(a + rng.f32(), b, 0.0),
            _ => Vec3::new(a + 0.5, b + 0.5, 0.0),
        };
        let origin = target + Vec3::new(rng.range(-3.0, 3.0), rng.range(-3.0, 3.0), 5.0);
        rays.push(Ray::new(origin, target - origin));
    }
    for (i, ray) in rays.iter().enumerate() {
        let inside = {
            let p = ray.at(-ray.origin.z / ray.dir.z);
            // Away from the outer boundary, whose edges are nobody else's.
            let inner = 1e-3..n as f32 - 1e-3;
            inner.contains(&p.x) && inner.contains(&p.y)
        };
        let hit = wide.closest_hit(ray);
        assert_eq!(hit, BruteForce::closest(tris, ray, &mut NoCount), "ray {i}");
        if inside {
            assert!(hit.is_some(), "ray {i} leaked through the grid");
        }
    }
}

#[test]
fn ties_go_to_the_lowest_index() {
    let t = Triangle::new(
        Vec3::new(-1.0, -1.0, 2.0),
        Vec3::new(1.0, -1.0, 2.0),
        Vec3::new(0.0, 1.0, 2.0),
    );
    let mut rng = Rng(5);
    let mut tris = soup(50, 1.0, &mut rng);
    tris.iter_mut()
        .for_each(|x| x.v.iter_mut().for_each(|v| v.z += 100.0));
    for k in [3, 17, 30, 44] {
        tris[k] = t;
    }
    for layout in layouts() {
        for leaf in [1, 4, 8] {
            let params = BuildParams::new().with_max_leaf_size(leaf);
            let wide = built(&tris, params, layout);
            let hit = wide.closest_hit(&Ray::new(Vec3::ZERO, Vec3::Z)).unwrap();
            assert_eq!((hit.prim, hit.t), (3, 2.0), "{layout:?} leaf {leaf}");
        }
    }
}

#[test]
fn degenerate_inputs() {
    // Empty.
    let none: &[Triangle] = &[];
    let wide = WideBvh::new(
        none,
        &WideParams::fast_build().with_build_params(BuildParams::new()),
    )
    .unwrap();
    assert!(wide.is_empty());
    assert_eq!(wide.closest_hit(&Ray::new(Vec3::ZERO, Vec3::Z)), None);
    assert!(!wide.any_hit(&Ray::new(Vec3::ZERO, Vec3::Z)));
    // A non-finite vertex is refused, naming it.
    let bad = [Triangle::new(Vec3::ZERO, Vec3::X, Vec3::splat(f32::NAN))];
    assert!(WideBvh::new(
        &bad,
        &WideParams::fast_build().with_build_params(BuildParams::new())
    )
    .is_err());
    // Many identical triangles; zero-area ones; a line of them along x.
    let mut rng = Rng(9);
    let same = vec![Triangle::new(Vec3::ZERO, Vec3::X, Vec3::Y); 300];
    let flat: Vec<Triangle> = (0..200)
        .map(|i| {
            let p = Vec3::new(i as f32, 0.0, 0.0);
            Triangle::new(p, p + Vec3::X, p + Vec3::X * 2.0)
        })
        .collect();
    let line: Vec<Triangle> = (0..500)
        .map(|i| {
            let p = Vec3::new(i as f32 * 2.0, 0.0, 0.0);
            Triangle::new(p, p + Vec3::X, p + Vec3::Y)
        })
        .collect();
    for (name, tris) in [("same", &same), ("flat", &flat), ("line", &line)] {
        let rays = rays(tris, 400, &mut rng);
        for layout in layouts() {
            let wide = built(tris, BuildParams::new(), layout);
            check_against_brute(tris, &wide, &rays, &format!("{name} {layout:?}"));
        }
    }
    // A leaf too large for one code (more than 16 blocks) is split under an extra node.
    let tris = soup(300, 1.0, &mut rng);
    let one_leaf = Bvh::<Aabb>::build(
        &tris,
        BuilderKind::MedianLongest,
        &BuildParams::new().with_max_leaf_size(300),
    )
    .unwrap();
    assert_eq!(one_leaf.nodes().len(), 1);
    let rays = rays(&tris, 300, &mut rng);
    for layout in layouts() {
        let wide = compiled(one_leaf.clone(), &tris, layout);
        check_against_brute(&tris, &wide, &rays, &format!("one big leaf {layout:?}"));
    }
}

/// A deep, unbalanced tree — a hand-made chain, each level holding one triangle and the rest
/// below — still traces correctly: its stack then lives on the heap.
#[test]
fn deep_trees_use_a_heap_stack() {
    use bvhrender::bvh::Node;
    let mut rng = Rng(13);
    let n = 300;
    let tris = soup(n, 2.0, &mut rng);
    let fit =
        |r: std::ops::Range<usize>| tris[r].iter().fold(Aabb::EMPTY, |b, t| b.union(t.bounds()));
    let leaf = |p: usize| Node {
        bv: tris[p].bounds(),
        first: p as u32,
        count: 1,
        is_leaf: true,
    };
    let mut nodes = Vec::new();
    for level in 0..n - 1 {
        // Inner node of this level at 2·level; its children at 2·level + 1 and + 2.
        nodes.push(Node {
            bv: fit(level..n),
            first: 2 * level as u32 + 1,
            count: 2,
            is_leaf: false,
        });
        nodes.push(leaf(level));
    }
    nodes.push(leaf(n - 1));
    let bvh = Bvh::from_parts(nodes, (0..n as u32).collect(), n).unwrap();
    let rays = rays(&tris, 500, &mut rng);
    for layout in layouts() {
        let wide = compiled(bvh.clone(), &tris, layout);
        check_against_brute(&tris, &wide, &rays, &format!("deep {layout:?}"));
        assert!(
            wide.depth() > 32,
            "depth {}: the in-place stack would do",
            wide.depth()
        );
    }
}

/// The real meshes: camera-like rays from outside and shadow-like rays from hit points
/// towards a light; the fast path against the generic ordered traversal (same tree builder).
#[test]
fn real_meshes_agree_with_the_generic_traversal() {
    let Some(dir) = common::shared_dir("wide real meshes") else {
        return;
    };
    for name in [
        "cgal-bunny00.obj",
        "cgal-armadillo.obj",
        "samurai_monastry.obj",
    ] {
        let path = dir.join("meshes").join(name);
        let text = std::fs::read_to_string(&path).unwrap();
        let tris = common::read_obj(&text, name);
        assert!(tris.len() > 10_000, "{name}");
        let params = BuildParams::new();
        let generic = Bvh::<Aabb>::build(&tris, BuilderKind::BinnedSah, &params).unwrap();
        for layout in layouts() {
            // Leaves of one block, and the fast path's own parameters (leaves of up to four
            // blocks: pairs and a lone block in the 8-wide test).
            for p in [params, WideParams::fast_build().build_params] {
                let wide = built(&tris, p, layout);
                mesh_agrees(name, &tris, &generic, &wide);
            }
        }
    }
}

fn mesh_agrees(name: &str, tris: &[Triangle], generic: &Bvh<Aabb>, wide: &WideBvh) {
    let b = common::bounds_of(tris);
    let eye = b.center() + Vec3::new(0.3, 0.2, 1.0) * b.extent().length();
    let light = b.center() + Vec3::new(-1.0, 2.0, 1.5) * b.extent().length();
    let (mut hits, mut shadowed) = (0, 0);
    let side = 96;
    for y in 0..side {
        for x in 0..side {
            let target = b.min
                + b.extent()
                    * Vec3::new(
                        x as f32 / (side - 1) as f32,
                        y as f32 / (side - 1) as f32,
                        0.5,
                    );
            let ray = Ray::new(eye, (target - eye).normalize());
            let want = generic.closest_hit(tris, &ray);
            assert_eq!(wide.closest_hit(&ray), want, "{name} pixel {x},{y}");
            assert_eq!(wide.any_hit(&ray), want.is_some(), "{name} pixel {x},{y}");
            if let Some(h) = want {
                hits += 1;
                let (p, err) = tris[h.prim as usize].hit_point(&ray, &h.prim_hit());
                let n = h.facing(ray.dir);
                let o = bvhrender::geometry::offset_ray_origin(p, err, n);
                let shadow = Ray::with_interval(o, light - o, 0.0, 1.0);
                let occluded = generic.any_hit(tris, &shadow);
                assert_eq!(wide.any_hit(&shadow), occluded, "{name} shadow {x},{y}");
                shadowed += occluded as usize;
            }
        }
    }
    assert!(hits > side * side / 10, "{name}: only {hits} hits");
    eprintln!(
        "{name}: {} tris, {hits} hits, {shadowed} shadowed",
        tris.len()
    );
}

/// The counters of the wide traversal against an independent walk of the same compiled
/// tree: for a ray that hits nothing, every traversal order visits exactly the nodes whose
/// boxes the ray enters, so `n` (occupied child slots of the nodes tested), `m` (child boxes
/// entered), the triangle lanes tested and the nodes visited are order-free. The walk uses
/// the scalar `Aabb::slab_interval` on each slot's box. Counting never changes a hit.
#[test]
fn counters_count_what_the_wide_traversal_tests() {
    use bvhrender::bvh::traverse::Counts;
    let mut rng = Rng(41);
    let tris = soup(3000, 0.4, &mut rng);
    for layout in layouts() {
        let wide = WideBvh::new(&tris, &WideParams::fast_build().with_width(layout)).unwrap();
        let mut misses = 0;
        for (i, ray) in rays(&tris, 1500, &mut rng).iter().enumerate() {
            let mut c = Counts::default();
            let hit = wide.closest_hit_counted(ray, &mut c);
            assert_eq!(
                hit,
                wide.closest_hit(ray),
                "ray {i}: counting changed the hit"
            );
            let mut a = Counts::default();
            assert_eq!(
                wide.any_hit_counted(ray, &mut a),
                wide.any_hit(ray),
                "ray {i}"
            );
            assert!(
                c.bv_hits <= c.bv_tests && a.bv_hits <= a.bv_tests,
                "ray {i}"
            );
            if !ray.is_valid() {
                assert_eq!((c, a), (Counts::default(), Counts::default()), "ray {i}");
                continue;
            }
            if hit.is_some() {
                assert!(
                    c.prim_tests > 0 && a.prim_tests > 0,
                    "ray {i}: a hit needs a test"
                );
                continue;
            }
            // Rays that graze a box (entered once it grows by 1e-4 of its size, missed once it
            // shrinks by as much) may be decided either way by two conservative tests.
            let want = scalar_walk(&wide, ray, 1e-4);
            if want != scalar_walk(&wide, ray, -1e-4) {
                continue;
            }
            misses += 1;
            assert_eq!(c, want, "ray {i}: closest-hit counts of a miss");
            assert_eq!(a, want, "ray {i}: any-hit counts of a miss");
        }
        assert!(misses > 100, "the test needs missing rays ({misses})");
    }
}

/// Counts of a ray that hits nothing, by walking every node whose box, grown by `grow` of its
/// size on each side, the ray enters.
fn scalar_walk(wide: &WideBvh, ray: &Ray, grow: f32) -> bvhrender::bvh::traverse::Counts {
    let mut c = bvhrender::bvh::traverse::Counts::default();
    let slots: Vec<Vec<(Aabb, u32)>> = if wide.nodes8().is_empty() {
        let f = |n: &bvhrender::bvh::wide::Node4| {
            (0..4).map(|k| (n.child_box(k), n.child[k])).collect()
        };
        wide.nodes4().iter().map(f).collect()
    } else {
        let f = |n: &bvhrender::bvh::wide::Node8| {
            (0..8).map(|k| (n.child_box(k), n.child[k])).collect()
        };
        wide.nodes8().iter().map(f).collect()
    };
    let mut stack = vec![0u32];
    while let Some(code) = stack.pop() {
        c.nodes_visited += 1;
        if code & (1 << 31) != 0 {
            let first = (code & ((1 << 27) - 1)) as usize;
            let count = (((code & !(1 << 31)) >> 27) + 1) as usize;
            c.prim_tests += wide.blocks()[first..first + count]
                .iter()
                .map(|b| b.len() as u64)
                .sum::<u64>();
            continue;
        }
        for &(bv, child) in &slots[code as usize] {
            if bv.is_empty() {
                continue;
            }
            c.bv_tests += 1;
            let pad = bv.extent() * grow;
            let grown = Aabb::new(bv.min - pad, bv.max + pad);
            if grown.slab_interval(ray, ray.t_max).is_some() {
                c.bv_hits += 1;
                stack.push(child);
            }
        }
    }
    c
}

/// The fast leaf test ([`LeafTest::Fast`]) answers as brute force over
/// [`Fast`] triangles, bit for bit, on every builder and width and the same awkward rays
/// (the 8-wide kernel runs `Triangle::intersect_fast`'s operations in its order; the general
/// path, for `t_min < 0` and 4 wide, calls it lane by lane). Its batches go ray by ray.
#[test]
fn the_fast_leaf_test_agrees_with_brute_force_over_fast_triangles() {
    use bvhrender::bvh::wide::LeafTest;
    use bvhrender::geometry::Fast;
    let mut rng = Rng(0xfa57);
    let cases = [
        (1, 1.0, 4),
        (5, 3.0, 4),
        (100, 2.0, 4),
        (2000, 1.0, 16),
        (257, 2.0, 12),
    ];
    each_soup_tree(&cases, &mut rng, |tris, rays, params, wide| {
        let (n, builder, layout) = (tris.len(), params.builder, params.width);
        let fast = Fast::slice(tris);
        let wide = wide.with_leaf_test(LeafTest::Fast);
        assert_eq!(wide.leaf_test(), LeafTest::Fast);
        for (i, ray) in rays.iter().enumerate() {
            let what = format!("{n} tris, {builder}, {layout:?}, ray {i} {ray:?}");
            let want = BruteForce::closest(fast, ray, &mut NoCount);
            assert_eq!(wide.closest_hit(ray), want, "{what}: closest");
            let want_any = BruteForce::occluded(fast, ray, &mut NoCount);
            assert_eq!(wide.any_hit(ray), want_any, "{what}: any");
        }
        let mut out = vec![None; rays.len()];
        wide.closest_hits(rays, &mut out);
        let single: Vec<_> = rays.iter().map(|r| wide.closest_hit(r)).collect();
        assert_eq!(out, single, "{n} tris, {builder}, {layout:?}: batch");
    });
    let tris = soup(300, 1.0, &mut rng);
    let built = WideBvh::new(
        &tris,
        &WideParams::fast_build().with_leaf_test(LeafTest::Fast),
    )
    .unwrap();
    assert_eq!(built.leaf_test(), LeafTest::Fast);
}

/// A tree built for the fast leaf test loads as one (the test is recorded in the width
/// word's bit 16), and a watertight tree's file loads as watertight.
#[test]
fn the_leaf_test_survives_a_round_trip() {
    use bvhrender::bvh::wide::LeafTest;
    let mut rng = Rng(3);
    let tris = soup(500, 1.0, &mut rng);
    let rays = rays(&tris, 300, &mut rng);
    for (tree, leaf) in [
        (
            WideBvh::new(
                &tris,
                &WideParams::fast_build().with_leaf_test(LeafTest::Fast),
            )
            .unwrap(),
            LeafTest::Fast,
        ),
        (
            WideBvh::new(&tris, &WideParams::fast_build()).unwrap(),
            LeafTest::Watertight,
        ),
    ] {
        let mut file = Vec::new();
        tree.write_to(&mut file).unwrap();
        let loaded = WideBvh::read_for(&file[..], &tris).unwrap();
        assert_eq!(loaded.leaf_test(), leaf);
        assert_eq!(loaded, tree);
        for ray in &rays {
            assert_eq!(loaded.closest_hit(ray), tree.closest_hit(ray));
        }
    }
}

#[test]
fn compile_refuses_a_tree_over_other_primitives() {
    let mut rng = Rng(11);
    let tris = triangle_soup(50, &mut rng);
    let bvh: Bvh<Aabb> = BuilderKind::Sah.build(&tris, &BuildParams::new()).unwrap();
    // A tree over fifty triangles, given ten: an error, not an out-of-bounds read or a panic.
    let err = WideBvh::compile(bvh, &tris[..10], &WideParams::default()).unwrap_err();
    assert!(
        matches!(
            err,
            bvhrender::bvh::build::BuildError::HierarchyPrimOutOfRange { prims: 10, .. }
        ),
        "{err:?}"
    );
}
