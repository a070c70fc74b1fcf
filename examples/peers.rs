//! Box overlap and nearest primitive (issue #16 item 3): this crate's `Bvh<Aabb>` against
//! brute force, the `bvh` crate (svenstaro) and parry3d, on the meshes given.
//!
//! ```text
//! cargo run --release --example peers --features bench-peers -- MESH...
//! ```
//!
//! Every library answers the same question. Box overlap is "the triangles whose geometry meets
//! the closed box": the peers' trees give candidates whose boxes meet it (`bvh`'s
//! `Bvh::traverse` with an `Aabb` query, parry3d's `Bvh::intersect_aabb` over a `TriMesh`), and
//! each candidate then gets this crate's exact separating-axis test
//! (`geometry::overlap::triangle_box`), as ours does inside its traversal. Nearest is "the
//! triangle closest to the point and its distance": `bvh`'s `Bvh::nearest_to` with the
//! point–triangle distance of `geometry::distance::point_triangle` as its `PointDistance`,
//! parry3d's own closest-point projection on its `TriMesh`
//! (`CompositeShapeRef::project_local_point`). Before anything is timed, every answer is
//! compared with brute force (on a sample) and with ours (on all queries): the same sorted
//! index lists for boxes; for points the same triangle, or a tie (the other triangle's
//! distance equal to ours), and the same distance, "equal" meaning within 1e-5 relative or
//! 8 ulps of the point's largest coordinate (`close`).
//!
//! Queries: 2,000 boxes centred on random triangles' centroids, each side a random 0.2–5 % of
//! the mesh's diagonal, and 2,000 points, half near the surface (a centroid moved up to 1 %
//! of the diagonal) and half anywhere in the mesh's box grown by 20 %. Times are the best of
//! three rounds of all queries, on one thread (no library is given threads); brute force runs
//! 20 of each and is scaled per query. Build times are one build each, on one thread.

use std::path::PathBuf;
use std::time::Instant;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::query::brute;
use bvhrender::bvh::volume::Aabb;
use bvhrender::bvh::Bvh;
use bvhrender::geometry::distance::point_triangle;
use bvhrender::geometry::overlap::triangle_box;
use bvhrender::geometry::{Primitive, Triangle};
use bvhrender::render::measure::on_one_thread;
use glam::Vec3;

mod support;
use support::best_of;

const QUERIES: usize = 2000;
const BRUTE_QUERIES: usize = 20;

/// A small deterministic generator (xorshift*), so every run asks the same queries.
struct Rng(u64);

impl Rng {
    fn f32(&mut self) -> f32 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 40) as f32 / (1u64 << 24) as f32
    }
    fn vec3(&mut self) -> Vec3 {
        Vec3::new(self.f32(), self.f32(), self.f32())
    }
}

/// The `bvh` crate's view of a triangle: its box and the node index the build stores.
struct PeerTri {
    tri: Triangle,
    node: usize,
}

impl bvh::aabb::Bounded<f32, 3> for PeerTri {
    fn aabb(&self) -> bvh::aabb::Aabb<f32, 3> {
        let b = self.tri.bounds();
        bvh::aabb::Aabb::with_bounds(b.min.to_array().into(), b.max.to_array().into())
    }
}

impl bvh::bounding_hierarchy::BHShape<f32, 3> for PeerTri {
    fn set_bh_node_index(&mut self, i: usize) {
        self.node = i;
    }
    fn bh_node_index(&self) -> usize {
        self.node
    }
}

impl bvh::point_query::PointDistance<f32, 3> for PeerTri {
    fn distance_squared(&self, p: nalgebra::Point3<f32>) -> f32 {
        let d = point_triangle(&self.tri.v, Vec3::new(p.x, p.y, p.z));
        d * d
    }
}

struct Queries {
    boxes: Vec<Aabb>,
    points: Vec<Vec3>,
}

fn queries(tris: &[Triangle]) -> Queries {
    let bounds = tris.iter().fold(Aabb::EMPTY, |b, t| b.union(t.bounds()));
    let diag = bounds.extent().length();
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let pick = |rng: &mut Rng| tris[(rng.f32() * tris.len() as f32) as usize % tris.len()];
    let boxes = (0..QUERIES)
        .map(|_| {
            let c = pick(&mut rng).centroid();
            let half = (Vec3::splat(0.002) + rng.vec3() * 0.048) * diag * 0.5;
            Aabb::new(c - half, c + half)
        })
        .collect();
    let points = (0..QUERIES)
        .map(|i| {
            if i % 2 == 0 {
                pick(&mut rng).centroid() + (rng.vec3() - 0.5) * 0.02 * diag
            } else {
                let grown = bounds.extent() * 1.2;
                bounds.center() - grown * 0.5 + rng.vec3() * grown
            }
        })
        .collect();
    Queries { boxes, points }
}

/// Two distances to the point `p` agree: within 1e-5 relative, or within 8 ulps of `p`'s
/// largest coordinate. The second term is the rounding of a distance computed as
/// `|projection − p|` (parry3d's way), which is absolute in the coordinates' size, not in the
/// distance's: for a point 1e-3 off a surface at 0.3 it is ~1e-5 relative.
fn close(a: f32, b: f32, p: Vec3) -> bool {
    let scale = p.abs().max_element();
    (a - b).abs() <= 1e-5 * a.abs().max(b.abs()) + 8.0 * f32::EPSILON * scale
}

/// Panics unless `got` answers the nearest query as `want` does (a tie may pick another).
fn same_nearest(tris: &[Triangle], p: Vec3, want: (u32, f32), got: (u32, f32), who: &str) {
    let tie = close(tris[got.0 as usize].distance_to(p), want.1, p);
    assert!(
        (got.0 == want.0 || tie) && close(got.1, want.1, p),
        "{who}: nearest to {p:?} is {got:?}, ours {want:?}"
    );
}

fn exact_box(tris: &[Triangle], region: &Aabb, mut ids: Vec<u32>) -> Vec<u32> {
    ids.retain(|&i| triangle_box(&tris[i as usize].v, region));
    ids.sort_unstable();
    ids
}

fn main() {
    let paths: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    if paths.is_empty() {
        eprintln!("usage: peers MESH...");
        std::process::exit(2);
    }
    for path in &paths {
        let scene = match bvhrender::scene::load(path) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("{e}");
                continue;
            }
        };
        let tris = scene.triangles();
        let q = queries(&tris);
        println!("\n## {} ({} triangles)\n", path.display(), tris.len());

        let t = Instant::now();
        // On one thread, as the peers' builds run.
        let ours = on_one_thread(|| {
            Bvh::<Aabb>::build(&tris, BuilderKind::BinnedSah, &BuildParams::new()).unwrap()
        });
        let ours_build = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let mut shapes: Vec<PeerTri> = tris.iter().map(|&tri| PeerTri { tri, node: 0 }).collect();
        let svenstaro = bvh::bvh::Bvh::build(&mut shapes);
        let svenstaro_build = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let vertices: Vec<parry3d::math::Vector> = tris
            .iter()
            .flat_map(|t| t.v)
            .map(|v| parry3d::math::Vector::new(v.x, v.y, v.z))
            .collect();
        let indices: Vec<[u32; 3]> = (0..tris.len() as u32)
            .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
            .collect();
        let mesh = parry3d::shape::TriMesh::new(vertices, indices).expect("a triangle mesh");
        let parry_build = t.elapsed().as_secs_f64();

        let ours_boxes = |q: &Queries| -> Vec<Vec<u32>> {
            q.boxes.iter().map(|b| ours.overlapping(&tris, b)).collect()
        };
        let svenstaro_boxes = |q: &Queries| -> Vec<Vec<u32>> {
            q.boxes
                .iter()
                .map(|b| {
                    let region = bvh::aabb::Aabb::with_bounds(
                        b.min.to_array().into(),
                        b.max.to_array().into(),
                    );
                    let hits = svenstaro.traverse(&region, &shapes);
                    let ids = hits
                        .iter()
                        .map(|s| {
                            (*s as *const PeerTri as usize - shapes.as_ptr() as usize)
                                / std::mem::size_of::<PeerTri>()
                        })
                        .map(|i| i as u32)
                        .collect();
                    exact_box(&tris, b, ids)
                })
                .collect()
        };
        let parry_boxes = |q: &Queries| -> Vec<Vec<u32>> {
            q.boxes
                .iter()
                .map(|b| {
                    let region = parry3d::bounding_volume::Aabb::new(
                        parry3d::math::Vector::new(b.min.x, b.min.y, b.min.z),
                        parry3d::math::Vector::new(b.max.x, b.max.y, b.max.z),
                    );
                    exact_box(&tris, b, mesh.bvh().intersect_aabb(&region).collect())
                })
                .collect()
        };
        let ours_nearest = |q: &Queries| -> Vec<(u32, f32)> {
            q.points
                .iter()
                .map(|&p| ours.nearest(&tris, p).unwrap())
                .collect()
        };
        let svenstaro_nearest = |q: &Queries| -> Vec<(u32, f32)> {
            q.points
                .iter()
                .map(|p| {
                    let (s, d) = svenstaro.nearest_to(p.to_array().into(), &shapes).unwrap();
                    let i = (s as *const PeerTri as usize - shapes.as_ptr() as usize)
                        / std::mem::size_of::<PeerTri>();
                    (i as u32, d)
                })
                .collect()
        };
        let parry_nearest = |q: &Queries| -> Vec<(u32, f32)> {
            let shape = parry3d::shape::CompositeShapeRef(&mesh);
            q.points
                .iter()
                .map(|p| {
                    let pt = parry3d::math::Vector::new(p.x, p.y, p.z);
                    let (i, proj) = shape.project_local_point(pt, f32::MAX, false).unwrap();
                    (i, (proj.point - pt).length())
                })
                .collect()
        };

        // Answers first: brute force on a sample, then every peer against ours on all.
        let want_boxes = ours_boxes(&q);
        let want_nearest = ours_nearest(&q);
        for i in 0..BRUTE_QUERIES {
            assert_eq!(
                brute::overlapping(&tris, &q.boxes[i]),
                want_boxes[i],
                "box {i}"
            );
            let b = brute::nearest(&tris, q.points[i]).unwrap();
            same_nearest(&tris, q.points[i], b, want_nearest[i], "ours against brute");
        }
        assert!(
            svenstaro_boxes(&q) == want_boxes,
            "bvh crate: box answers differ"
        );
        assert!(parry_boxes(&q) == want_boxes, "parry3d: box answers differ");
        for (who, got) in [
            ("bvh crate", svenstaro_nearest(&q)),
            ("parry3d", parry_nearest(&q)),
        ] {
            for (i, (&g, &w)) in got.iter().zip(&want_nearest).enumerate() {
                same_nearest(&tris, q.points[i], w, g, who);
            }
        }
        let found: usize = want_boxes.iter().map(Vec::len).sum();
        println!(
            "{QUERIES} boxes ({:.1} triangles each on average), {QUERIES} points; all answers agree\n",
            found as f64 / QUERIES as f64
        );

        let sample = Queries {
            boxes: q.boxes[..BRUTE_QUERIES].to_vec(),
            points: q.points[..BRUTE_QUERIES].to_vec(),
        };
        let per = |s: f64, n: usize| s / n as f64 * 1e6;
        let (brute_box, _) = best_of(1, || {
            sample
                .boxes
                .iter()
                .map(|b| brute::overlapping(&tris, b).len())
                .sum::<usize>()
        });
        let (brute_near, _) = best_of(1, || {
            sample
                .points
                .iter()
                .filter_map(|&p| brute::nearest(&tris, p))
                .map(|(_, d)| d)
                .sum::<f32>()
        });
        let (o_box, _) = best_of(3, || ours_boxes(&q));
        let (s_box, _) = best_of(3, || svenstaro_boxes(&q));
        let (p_box, _) = best_of(3, || parry_boxes(&q));
        let (o_near, _) = best_of(3, || ours_nearest(&q));
        let (s_near, _) = best_of(3, || svenstaro_nearest(&q));
        let (p_near, _) = best_of(3, || parry_nearest(&q));
        println!("| | brute force | bvhrender `Bvh<Aabb>` | `bvh` 0.13 | parry3d 0.31 |");
        println!("| --- | ---: | ---: | ---: | ---: |");
        println!("| build (s) | — | {ours_build:.3} | {svenstaro_build:.3} | {parry_build:.3} |");
        for (name, b, o, s, p) in [
            ("box overlap (µs/query)", brute_box, o_box, s_box, p_box),
            ("nearest (µs/query)", brute_near, o_near, s_near, p_near),
        ] {
            println!(
                "| {name} | {:.0} | {:.2} | {:.2} ({:.2}×) | {:.2} ({:.2}×) |",
                per(b, BRUTE_QUERIES),
                per(o, QUERIES),
                per(s, QUERIES),
                s / o,
                per(p, QUERIES),
                p / o
            );
        }
    }
}
