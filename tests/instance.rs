//! The two-level BVH (issue #15) against brute force over the flattened world triangles:
//! ids agree except where the transform's rounding bound allows otherwise, nothing leaks
//! through a closed instance's shared edges, and no shadow ray hits its own surface, at any
//! scale, for rotated, scaled and mirrored (negative-determinant) instances.

mod common;

use bvhrender::bvh::build::{BuildParams, BuilderKind};
use bvhrender::bvh::instance::{Blas, Instance, InstanceError, MeshBlas, TwoLevelBvh, WideBlas};
use bvhrender::bvh::traverse::{BruteForce, NoCount};
use bvhrender::bvh::volume::{Aabb, BoundingVolume, Obb};
use bvhrender::bvh::wide::WideParams;
use bvhrender::geometry::{offset_ray_origin, Primitive, Ray, Triangle};
use common::instances::{placement, wide_two_level};
use common::{bumpy_grid, Rng};
use glam::{Affine3A, DVec3, Vec3};

/// A closed sphere mesh: an octahedron subdivided `levels` times, vertices on the sphere,
/// shared exactly between neighbours (every vertex computed once).
fn sphere_mesh(levels: u32) -> Vec<Triangle> {
    let mut verts: Vec<Vec3> = vec![Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z];
    let mut faces: Vec<[usize; 3]> = vec![
        [0, 2, 4],
        [2, 1, 4],
        [1, 3, 4],
        [3, 0, 4],
        [2, 0, 5],
        [1, 2, 5],
        [3, 1, 5],
        [0, 3, 5],
    ];
    for _ in 0..levels {
        let mut mid = std::collections::HashMap::new();
        let mut next = Vec::new();
        for f in &faces {
            let mut m = [0usize; 3];
            for k in 0..3 {
                let (a, b) = (f[k].min(f[(k + 1) % 3]), f[k].max(f[(k + 1) % 3]));
                m[k] = *mid.entry((a, b)).or_insert_with(|| {
                    verts.push(((verts[a] + verts[b]) * 0.5).normalize());
                    verts.len() - 1
                });
            }
            next.push([f[0], m[0], m[2]]);
            next.push([m[0], f[1], m[1]]);
            next.push([m[2], m[1], f[2]]);
            next.push([m[0], m[1], m[2]]);
        }
        faces = next;
    }
    faces
        .iter()
        .map(|f| Triangle::new(verts[f[0]], verts[f[1]], verts[f[2]]))
        .collect()
}

/// A bumpy open grid (shared edges, not closed).
fn grid(n: usize) -> Vec<Triangle> {
    bumpy_grid(n, 1.0, |x, y| 0.2 * (4.0 * x).sin() * (3.0 * y).cos())
}

/// Rotated, non-uniformly scaled, mirrored and translated placements of two meshes.
fn placements(rng: &mut Rng, n: usize, scale: f32, offset: Vec3) -> Vec<Instance> {
    (0..n)
        .map(|i| Instance {
            blas: (i % 2) as u32,
            transform: placement(rng, i, i % 5 == 2, scale, offset),
        })
        .collect()
}

/// The two-level tree over generic BLASes of kind `V` built by `blas`, its TLAS by `tlas`.
fn mesh_tree<V: BoundingVolume>(
    meshes: &[Vec<Triangle>],
    instances: &[Instance],
    blas: BuilderKind,
    tlas: BuilderKind,
) -> TwoLevelBvh<MeshBlas<V, Triangle>> {
    let blases = meshes
        .iter()
        .map(|m| MeshBlas::build(m.clone(), blas, &BuildParams::new()).unwrap())
        .collect();
    TwoLevelBvh::build(blases, instances, tlas, &BuildParams::new()).unwrap()
}

/// The flattened world triangles: instance order, then the mesh's order, each vertex by
/// the transform in f32 (what a loader that flattens computes).
fn flatten(meshes: &[Vec<Triangle>], instances: &[Instance]) -> Vec<Triangle> {
    instances
        .iter()
        .flat_map(|inst| {
            meshes[inst.blas as usize].iter().map(move |t| {
                let p = |v: Vec3| inst.transform.transform_point3(v);
                Triangle::new(p(t.v[0]), p(t.v[1]), p(t.v[2]))
            })
        })
        .collect()
}

/// Distance in f64 from the ray's line to the boundary (the three edges) of triangle `t`:
/// how far the configuration must move for the ray to cross an edge.
fn edge_distance(t: &Triangle, ray: &Ray) -> f64 {
    let (o, d) = (ray.origin.as_dvec3(), ray.dir.as_dvec3().normalize());
    // The part of `w` perpendicular to the ray.
    let perp = |w: DVec3| w - d * w.dot(d);
    (0..3)
        .map(|k| {
            let (a, b) = (t.v[k].as_dvec3(), t.v[(k + 1) % 3].as_dvec3());
            let (pa, pe) = (perp(a - o), perp(b - a));
            let s = (-pa.dot(pe) / pe.length_squared().max(1e-300)).clamp(0.0, 1.0);
            (pa + pe * s).length()
        })
        .fold(f64::INFINITY, f64::min)
}

/// The cosine between the ray and the triangle's plane normal (0 for a degenerate one).
fn cosine(t: &Triangle, d: Vec3) -> f64 {
    let n = t.scaled_normal().as_dvec3();
    let d: DVec3 = d.as_dvec3();
    (n.dot(d) / (n.length() * d.length()).max(1e-300)).abs()
}

/// Rays from around the scene at random instances' surfaces.
fn rays(flat: &[Triangle], rng: &mut Rng, n: usize) -> Vec<Ray> {
    let bounds = flat.iter().fold(Aabb::EMPTY, |b, t| b.union(t.bounds()));
    let r = bounds.extent().length();
    (0..n)
        .map(|_| {
            let t = &flat[(rng.next_u64() % flat.len() as u64) as usize];
            let (u, v) = (rng.f32(), rng.f32());
            let (u, v) = if u + v > 1.0 {
                (1.0 - u, 1.0 - v)
            } else {
                (u, v)
            };
            let target = t.v[0] + (t.v[1] - t.v[0]) * u + (t.v[2] - t.v[0]) * v;
            let origin = bounds.center() + rng.unit() * r * rng.range(0.6, 1.2);
            Ray::new(origin, (target - origin).normalize())
        })
        .collect()
}

/// Checks the two-level answers against brute force; returns the disagreements the bound
/// allowed.
fn check_agreement<B: Blas>(
    tl: &TwoLevelBvh<B>,
    flat: &[Triangle],
    rays: &[Ray],
    what: &str,
) -> usize {
    let mut allowed = 0;
    let mut hits = 0;
    for (i, ray) in rays.iter().enumerate() {
        let got = tl.closest_hit(ray);
        let want = BruteForce::closest(flat, ray, &mut NoCount);
        hits += want.is_some() as usize;
        // The bound at the farther of the two hits, for the instance that hit.
        let bound = |h: &bvhrender::geometry::Hit| {
            let (inst, _) = tl.locate(h.prim).expect("a flat id");
            tl.rounding_bound(inst, ray, h.t) as f64
        };
        let same_id = got.map(|h| h.prim) == want.map(|h| h.prim);
        if same_id {
            if let (Some(g), Some(w)) = (got, want) {
                // Same surface: t within the bound over the ray's cosine.
                let tau = bound(&g)
                    / (ray.dir.length() as f64 * cosine(&flat[w.prim as usize], ray.dir))
                        .max(1e-12);
                assert!(
                    ((g.t - w.t) as f64).abs() <= tau,
                    "{what}: ray {i}: t {} vs {} (τ {tau})",
                    g.t,
                    w.t
                );
                let n = g.normal.dot(w.normal);
                assert!(
                    n > 0.9999,
                    "{what}: ray {i}: normals {} vs {}",
                    g.normal,
                    w.normal
                );
            }
        } else {
            // Either both hit within the bound of each other, or the nearer hit (the one the
            // other side missed) lies within the bound of its triangle's boundary.
            let near = match (got, want) {
                (Some(g), Some(w)) if g.t <= w.t => g,
                (Some(_), Some(w)) => w,
                (Some(g), None) => g,
                (None, Some(w)) => w,
                (None, None) => unreachable!(),
            };
            let delta = bound(&near);
            let tri = &flat[near.prim as usize];
            let close = match (got, want) {
                (Some(g), Some(w)) => {
                    let c = cosine(&flat[g.prim as usize], ray.dir)
                        .min(cosine(&flat[w.prim as usize], ray.dir));
                    let tau = 2.0 * delta / (ray.dir.length() as f64 * c).max(1e-12);
                    ((g.t - w.t) as f64).abs() <= tau
                }
                _ => false,
            };
            let grazing = edge_distance(tri, ray) <= 2.0 * delta;
            assert!(
                close || grazing,
                "{what}: ray {i}: two-level {got:?} vs brute force {want:?}, bound {delta}"
            );
            allowed += 1;
        }
        let occluded = BruteForce::occluded(flat, ray, &mut NoCount);
        if tl.any_hit(ray) != occluded {
            let h = got.or(want).expect("one side hit");
            let grazing = edge_distance(&flat[h.prim as usize], ray) <= 2.0 * bound(&h);
            assert!(
                grazing,
                "{what}: ray {i}: any-hit disagrees away from an edge"
            );
        }
    }
    assert!(
        hits > rays.len() / 2,
        "{what}: too few hits ({hits}) to mean anything"
    );
    assert!(
        allowed * 100 <= rays.len(),
        "{what}: {allowed} disagreements of {}",
        rays.len()
    );
    allowed
}

#[test]
fn agrees_with_brute_force_over_flattened_triangles() {
    let meshes = vec![sphere_mesh(3), grid(12)];
    let mut rng = Rng(15);
    for (scale, offset) in [
        (1.0, Vec3::ZERO),
        (1e-3, Vec3::splat(0.5)),
        (1e3, Vec3::new(-3e5, 1e5, 2e5)),
    ] {
        let instances = placements(&mut rng, 24, scale, offset);
        let flat = flatten(&meshes, &instances);
        let rays = rays(&flat, &mut rng, 1500);
        for builder in [
            BuilderKind::BinnedSah,
            BuilderKind::Sah,
            BuilderKind::Ploc,
            BuilderKind::Insertion,
        ] {
            let tl = wide_two_level(&meshes, &instances, builder);
            assert_eq!(tl.flat_len(), flat.len());
            let n = check_agreement(
                &tl,
                &flat,
                &rays,
                &format!("wide, {builder}, scale {scale}"),
            );
            eprintln!(
                "scale {scale}, TLAS {builder}: {n} allowed disagreements of {}",
                rays.len()
            );
        }
        // Generic BLASes of two kinds.
        let tl = mesh_tree::<Aabb>(
            &meshes,
            &instances,
            BuilderKind::Sah,
            BuilderKind::BinnedSah,
        );
        check_agreement(&tl, &flat, &rays, &format!("aabb BLAS, scale {scale}"));
        let (blas, tlas) = (BuilderKind::BinnedSah, BuilderKind::MedianLongest);
        let tl = mesh_tree::<Obb>(&meshes, &instances, blas, tlas);
        check_agreement(&tl, &flat, &rays, &format!("obb BLAS, scale {scale}"));
    }
}

#[test]
fn batch_queries_equal_single_ones_and_ids_round_trip() {
    let meshes = vec![sphere_mesh(2), grid(6)];
    let mut rng = Rng(3);
    let instances = placements(&mut rng, 40, 1.0, Vec3::ZERO);
    let flat = flatten(&meshes, &instances);
    let tl = wide_two_level(&meshes, &instances, BuilderKind::BinnedSah);
    let rays = rays(&flat, &mut rng, 500);
    let mut closest = vec![None; rays.len()];
    let mut any = vec![false; rays.len()];
    tl.closest_hits(&rays, &mut closest);
    tl.any_hits(&rays, &mut any);
    for (i, r) in rays.iter().enumerate() {
        assert_eq!(closest[i], tl.closest_hit(r));
        assert_eq!(any[i], tl.any_hit(r));
    }
    // Flat ids: instance order, then mesh order.
    let mut id = 0u32;
    for (i, inst) in instances.iter().enumerate() {
        for local in 0..meshes[inst.blas as usize].len() as u32 {
            assert_eq!(tl.locate(id), Some((i, local)));
            assert_eq!(tl.flat_index(i, local), id);
            id += 1;
        }
    }
    assert_eq!(tl.locate(id), None);
    assert_eq!(tl.unique_len(), meshes[0].len() + meshes[1].len());
    assert!(tl.blas_bytes() > 0 && tl.tlas_bytes() > 0);
}

/// Rays from outside a closed instance through its world vertices and edge midpoints,
/// towards its centre: every one must hit it (the rounding of the transform moves the
/// aim, not the mesh's own shared edges).
#[test]
fn nothing_leaks_through_shared_edges_of_an_instance() {
    let mesh = sphere_mesh(3);
    let mut rng = Rng(8);
    let mut leaks = 0;
    let mut total = 0;
    for scale in [1e-4f32, 1.0, 1e4] {
        for inst in placements(&mut rng, 6, scale, Vec3::splat(3.0 * scale)) {
            let inst = Instance { blas: 0, ..inst };
            let tl = wide_two_level(std::slice::from_ref(&mesh), &[inst], BuilderKind::BinnedSah);
            let centre = inst.transform.transform_point3(Vec3::ZERO);
            for t in &mesh {
                for k in 0..3 {
                    for target in [t.v[k], (t.v[k] + t.v[(k + 1) % 3]) * 0.5] {
                        let w = inst.transform.transform_point3(target);
                        let origin = centre + (w - centre) * 3.0;
                        let ray = Ray::new(origin, centre - origin);
                        total += 1;
                        if tl.closest_hit(&ray).is_none() || !tl.any_hit(&ray) {
                            leaks += 1;
                        }
                    }
                }
            }
        }
    }
    assert_eq!(leaks, 0, "{leaks} of {total} rays slipped through");
}

/// Shadow rays leaving a closed convex instance from its own hit points, offset by the
/// two-level hit point's error bound, towards the outside: none may hit anything (there is
/// nothing else), at scales 1e-4 to 1e4 and far from the origin.
#[test]
fn no_shadow_self_intersection_at_any_scale() {
    let mesh = sphere_mesh(4);
    let mut rng = Rng(21);
    for (scale, offset) in [
        (1e-4f32, 0.0f32),
        (1.0, 0.0),
        (1e4, 0.0),
        (1.0, 1e5),
        (1e-2, 1e3),
    ] {
        let mut fails = 0;
        let mut total = 0;
        for inst in placements(&mut rng, 4, scale, Vec3::splat(offset)) {
            let inst = Instance { blas: 0, ..inst };
            let tl = wide_two_level(std::slice::from_ref(&mesh), &[inst], BuilderKind::Sah);
            let centre = inst.transform.transform_point3(Vec3::ZERO);
            let size = inst.transform.matrix3.x_axis.length() * 4.0;
            for _ in 0..300 {
                let origin = centre + rng.unit() * size * 3.0;
                let target = centre + rng.vec3(-0.3, 0.3) * size;
                let ray = Ray::new(origin, (target - origin).normalize());
                let Some(hit) = tl.closest_hit(&ray) else {
                    continue;
                };
                let (p, err) = tl.hit_point(&ray, &hit).unwrap();
                let n = hit.facing(ray.dir);
                let start = offset_ray_origin(p, err, n);
                // Any direction on the outer side of the face: the ray leaves the convex body.
                let mut dir = rng.unit();
                if dir.dot(n) < 0.0 {
                    dir = -dir;
                }
                let shadow = Ray::new(start, dir);
                total += 1;
                if tl.any_hit(&shadow) {
                    fails += 1;
                }
            }
        }
        assert!(total > 500, "scale {scale}: too few hits");
        assert_eq!(
            fails, 0,
            "scale {scale}, offset {offset}: {fails} of {total} shadow rays hit their own surface"
        );
    }
}

#[test]
fn bad_instances_are_named_errors() {
    let blases = vec![WideBlas::build(&grid(2), &WideParams::fast_build().build_params).unwrap()];
    let ok = Instance {
        blas: 0,
        transform: Affine3A::IDENTITY,
    };
    let p = BuildParams::new();
    let b = BuilderKind::BinnedSah;
    let err =
        TwoLevelBvh::build(blases.clone(), &[ok, Instance { blas: 3, ..ok }], b, &p).unwrap_err();
    assert_eq!(
        err,
        InstanceError::BlasOutOfRange {
            instance: 1,
            blas: 3,
            blases: 1
        }
    );
    let flat = Instance {
        transform: Affine3A::from_scale(Vec3::new(1.0, 0.0, 1.0)),
        ..ok
    };
    let err = TwoLevelBvh::build(blases.clone(), &[ok, ok, flat], b, &p).unwrap_err();
    assert_eq!(err, InstanceError::SingularTransform { instance: 2 });
    let nan = Instance {
        transform: Affine3A::from_translation(Vec3::new(f32::NAN, 0.0, 0.0)),
        ..ok
    };
    let err = TwoLevelBvh::build(blases.clone(), &[nan], b, &p).unwrap_err();
    assert_eq!(err, InstanceError::NonFiniteTransform { instance: 0 });
    assert!(err.to_string().contains("instance 0"));
    // No instances: a tree every ray misses.
    let empty = TwoLevelBvh::build(blases, &[], b, &p).unwrap();
    assert!(empty.closest_hit(&Ray::new(Vec3::ZERO, Vec3::X)).is_none());
}
