//! Harnesses shared by the fuzz targets (`fuzz/`) and the tests that replay their findings
//! (`tests/fuzz_regressions.rs`). Not part of the supported API.

use glam::Vec3;

use crate::bvh::build::{BuildError, BuildParams, BuilderKind};
use crate::bvh::traverse::{BruteForce, Dfs, NoCount, Ordered, PriorityQueue, Traversal};
use crate::bvh::volume::{Aabb, BoundingVolume, Sphere};
use crate::bvh::Bvh;
use crate::geometry::{Primitive, Ray, Shape, SpherePrim, Triangle};

/// Reads little-endian f32s from arbitrary bytes.
struct Floats<'a>(&'a [u8]);

impl Floats<'_> {
    fn next(&mut self) -> Option<f32> {
        let (head, rest) = self.0.split_first_chunk::<4>()?;
        self.0 = rest;
        Some(f32::from_le_bytes(*head))
    }
    fn vec3(&mut self) -> Option<Vec3> {
        Some(Vec3::new(self.next()?, self.next()?, self.next()?))
    }

    /// A tag float, then a ray (tag negative), a sphere (tag < 1) or a triangle.
    fn item(&mut self) -> Option<Item> {
        let tag = self.next()?;
        Some(if tag.is_sign_negative() {
            Item::Ray(Ray::new(self.vec3()?, self.vec3()?))
        } else if tag < 1.0 {
            Item::Prim(Shape::Sphere(SpherePrim::new(self.vec3()?, self.next()?)))
        } else {
            Item::Prim(Shape::Triangle(Triangle::new(
                self.vec3()?,
                self.vec3()?,
                self.vec3()?,
            )))
        })
    }
}

enum Item {
    Ray(Ray),
    Prim(Shape),
}

/// Decodes bytes into a leaf size, primitives and rays, builds every tree and checks every
/// traversal against brute force. Panics on any disagreement (the fuzzer's oracle) and on
/// a build that accepts non-finite input or rejects finite input.
pub fn build_and_trace(data: &[u8]) {
    let Some((&config, rest)) = data.split_first() else {
        return;
    };
    let mut floats = Floats(rest);
    let mut prims = Vec::new();
    let mut rays = Vec::new();
    while prims.len() <= 256 && rays.len() <= 64 {
        match floats.item() {
            Some(Item::Ray(r)) => rays.push(r),
            Some(Item::Prim(p)) => prims.push(p),
            None => break,
        }
    }
    let params = BuildParams::new()
        .with_max_leaf_size(1 + (config % 8) as usize)
        .with_bins(2 + (config / 8) as usize % 30);
    check_all::<Aabb>(&prims, &rays, &params);
    check_all::<Sphere>(&prims, &rays, &params);
}

fn check_all<V: BoundingVolume>(prims: &[Shape], rays: &[Ray], params: &BuildParams) {
    let first_bad = prims.iter().position(|p| !p.is_finite());
    for builder in BuilderKind::ALL {
        match (Bvh::<V>::build(prims, builder, params), first_bad) {
            (Err(BuildError::NonFinite { index }), Some(bad)) => assert_eq!(index, bad),
            (Ok(bvh), None) => {
                bvh.validate(prims.len())
                    .expect("builders make valid trees");
                for ray in rays {
                    agree::<V, Dfs>(&bvh, prims, ray);
                    agree::<V, Ordered>(&bvh, prims, ray);
                    agree::<V, PriorityQueue>(&bvh, prims, ray);
                }
            }
            (result, bad) => panic!(
                "{builder}: build gave {:?} with first non-finite primitive {bad:?}",
                result.err()
            ),
        }
    }
}

fn agree<V: BoundingVolume, T: Traversal>(bvh: &Bvh<V>, prims: &[Shape], ray: &Ray) {
    let key = |h: Option<crate::geometry::Hit>| h.map(|h| (h.t.to_bits(), h.prim));
    let want = key(BruteForce::closest(prims, ray, &mut NoCount));
    let got = key(T::closest_hit(bvh, prims, ray, &mut NoCount));
    assert_eq!(got, want, "{} × {}: {ray:?}", T::NAME, V::NAME);
    let occluded = BruteForce::occluded(prims, ray, &mut NoCount);
    assert_eq!(
        T::any_hit(bvh, prims, ray, &mut NoCount),
        occluded,
        "{} any-hit: {ray:?}",
        T::NAME
    );
}

/// Writes `data` to a private temporary file with extension `ext` and loads it as a scene:
/// any result is fine, a panic is the bug.
#[cfg(feature = "render")]
pub fn load_scene_bytes(data: &[u8], ext: &str) {
    use std::io::Write;
    let dir = std::env::temp_dir().join(format!("bvhrender-fuzz-{}", std::process::id()));
    if std::fs::create_dir_all(&dir).is_err() {
        return;
    }
    let path = dir.join(format!("input.{ext}"));
    let written = std::fs::File::create(&path).and_then(|mut f| f.write_all(data));
    if written.is_ok() {
        let _ = crate::scene::load(&path);
    }
}

/// `data` with its last 8 bytes replaced by the checksum of the rest, so that a mutation
/// reaches the structural checks behind the checksum (as a deliberate forgery would).
fn resealed(data: &[u8]) -> Vec<u8> {
    let mut sealed = data.to_vec();
    if sealed.len() >= 8 {
        let n = sealed.len() - 8;
        let sum = crate::bvh::io::checksum_for_fuzzing(&sealed[..n]);
        sealed[n..].copy_from_slice(&sum.to_le_bytes());
    }
    sealed
}

/// Loads arbitrary bytes as a saved tree of several kinds, both as given and re-sealed with a
/// correct checksum (so that mutations reach the structural checks behind it). A load may
/// fail; a panic is the bug. A tree that loads must validate, answer queries over as many
/// primitives as it names, and survive another round trip unchanged.
pub fn load_bvh_bytes(data: &[u8]) {
    let sealed = resealed(data);
    for bytes in [data, &sealed[..]] {
        load_as::<Aabb>(bytes);
        load_as::<Sphere>(bytes);
        load_as::<crate::bvh::volume::Obb>(bytes);
        load_as::<crate::bvh::volume::Hull>(bytes);
        load_as::<crate::bvh::volume::Prism>(bytes);
        load_as::<crate::bvh::volume::Intersection<crate::bvh::volume::Kdop18, Sphere>>(bytes);
    }
}

fn load_as<V: crate::bvh::io::StoredVolume>(data: &[u8]) {
    let Ok((bvh, provenance)) = Bvh::<V>::read_with_provenance(data) else {
        return;
    };
    let n = provenance.prim_count as usize;
    bvh.validate(n).expect("a loaded tree is valid");
    let prims: Vec<Triangle> = (0..n)
        .map(|i| {
            let p = Vec3::splat(i as f32);
            Triangle::new(p, p + Vec3::X, p + Vec3::Y)
        })
        .collect();
    let ray = Ray::new(Vec3::splat(-1.0), Vec3::ONE);
    let _ = bvh.closest_hit(&prims, &ray);
    let _ = bvh.all_hits(&prims, &ray);
    let _ = bvh.overlapping(&prims, &Aabb::new(Vec3::ZERO, Vec3::splat(3.0)));
    let _ = bvh.nearest(&prims, Vec3::splat(0.5));
    let mut again = Vec::new();
    bvh.write_with(&mut again, &provenance)
        .expect("writing to memory succeeds");
    let back = Bvh::<V>::read_from(&again[..]).expect("a written tree loads");
    let mut twice = Vec::new();
    back.write_with(&mut twice, &provenance)
        .expect("writing to memory succeeds");
    assert!(twice == again, "the round trip changed the tree");
}

/// Loads arbitrary bytes as a saved [`WideBvh`](crate::bvh::wide::WideBvh), as given and
/// re-sealed with a correct checksum. A load may fail; a panic is the bug. A tree that loads
/// must answer closest-hit and any-hit queries exactly as brute force over the triangles its
/// own blocks hold (loading proves every box contains what is below it), and survive another
/// round trip unchanged.
pub fn load_wide_bytes(data: &[u8]) {
    let sealed = resealed(data);
    for bytes in [data, &sealed[..]] {
        use crate::bvh::wide::WideBvh;
        // The readers check the same things in the same order: once each section is in, or
        // with the length known up front, the blocks piece by piece or on two threads.
        let streamed = WideBvh::read_with_provenance(bytes);
        let sized = WideBvh::read_sized(bytes, bytes.len() as u64);
        let in_pieces = WideBvh::read_bytes_in_pieces(bytes);
        let kind = |r: &Result<WideBvh, crate::bvh::io::LoadError>| {
            r.as_ref().map(|_| ()).map_err(std::mem::discriminant)
        };
        assert_eq!(
            kind(&sized),
            kind(&in_pieces),
            "{sized:?} against {in_pieces:?}"
        );
        if let (Ok(a), Ok(b)) = (&sized, &in_pieces) {
            assert!(a == b, "the piecewise check gave another tree");
        }
        match (&streamed, &sized) {
            (Ok((a, _)), Ok(b)) => assert!(a == b, "the sized load gave another tree"),
            (Err(a), Err(b)) => assert_eq!(
                std::mem::discriminant(a),
                std::mem::discriminant(b),
                "the streamed and the sized load fail differently: {a:?} against {b:?}"
            ),
            (a, b) => panic!(
                "the streamed and the sized load disagree: {:?} against {:?}",
                a.as_ref().err(),
                b.as_ref().err()
            ),
        }
        let Ok((wide, provenance)) = streamed else {
            continue;
        };
        check_wide_against_brute(&wide);
        let mut again = Vec::new();
        wide.write_with_provenance(&mut again, &provenance)
            .expect("writing to memory succeeds");
        let back = WideBvh::read_from(&again[..]).expect("a written tree loads");
        assert!(back == wide, "the round trip changed the tree");
    }
}

/// The shapes a wide tree's blocks hold (triangles, spheres, cones), by primitive index
/// (every index is in exactly one block lane of a tree that loaded).
pub fn wide_shapes(wide: &crate::bvh::wide::WideBvh) -> Vec<Shape> {
    let mut shapes =
        vec![Shape::Triangle(Triangle::new(Vec3::ZERO, Vec3::ZERO, Vec3::ZERO)); wide.prim_count()];
    for b in wide.blocks() {
        for (lane, &p) in b.prim.iter().enumerate() {
            shapes[p as usize] = Shape::Triangle(b.triangle(lane));
        }
    }
    for b in wide.sphere_blocks() {
        for (lane, &p) in b.prim.iter().enumerate() {
            shapes[p as usize] = Shape::Sphere(b.sphere(lane));
        }
    }
    for b in wide.cone_blocks() {
        for (lane, &p) in b.prim.iter().enumerate() {
            shapes[p as usize] = Shape::Cone(b.cones[lane]);
        }
    }
    shapes
}

/// Rays at the first shapes' sample points from two origins, plus two stray rays, each
/// checked against brute force over the tree's own shapes.
pub fn check_wide_against_brute(wide: &crate::bvh::wide::WideBvh) {
    let shapes = wide_shapes(wide);
    let key = |h: Option<crate::geometry::Hit>| h.map(|h| (h.t.to_bits(), h.prim));
    let mut rays = vec![
        Ray::new(Vec3::splat(-1.0), Vec3::ONE),
        Ray::new(Vec3::new(0.5, 0.25, 10.0), -Vec3::Z),
    ];
    let mut points = Vec::new();
    for s in shapes.iter().take(64) {
        points.clear();
        s.sample_points(&mut points);
        let c = s.centroid();
        for o in [Vec3::new(-3.0, 7.0, 11.0), Vec3::new(5.0, -2.0, -9.0)] {
            rays.push(Ray::new(o, c - o));
            rays.push(Ray::new(o, points[0] - o));
        }
    }
    // A tree that records the fast leaf test answers as brute force over `Fast` shapes.
    let fast = wide.leaf_test() == crate::bvh::wide::LeafTest::Fast;
    for ray in &rays {
        let (want, occluded) = if fast {
            let f = crate::geometry::Fast::slice(&shapes);
            let hit = BruteForce::closest(f, ray, &mut NoCount);
            (key(hit), BruteForce::occluded(f, ray, &mut NoCount))
        } else {
            let hit = BruteForce::closest(&shapes, ray, &mut NoCount);
            (key(hit), BruteForce::occluded(&shapes, ray, &mut NoCount))
        };
        assert_eq!(key(wide.closest_hit(ray)), want, "closest hit: {ray:?}");
        assert_eq!(wide.any_hit(ray), occluded, "any hit: {ray:?}");
    }
}

/// Loads arbitrary bytes as a saved two-level tree
/// ([`TwoLevelBvh`](crate::bvh::instance::TwoLevelBvh) of [`WideBlas`](crate::bvh::instance::WideBlas)es),
/// as given and re-sealed with a correct checksum. A load may fail; a panic is the bug. A
/// tree that loads must answer closest-hit and any-hit queries exactly as brute force over
/// its instances' own triangles, each tested in its instance's coordinates as the two-level
/// traversal tests it, with no instance culled ([`check_two_level_against_brute`]: loading
/// proves every top-level box contains what is below it), and survive another round trip
/// unchanged.
pub fn load_two_level_bytes(data: &[u8]) {
    use crate::bvh::instance::TwoLevelBvh;
    let sealed = resealed(data);
    for bytes in [data, &sealed[..]] {
        let Ok((tree, provenance)) = TwoLevelBvh::read_with_provenance(bytes) else {
            continue;
        };
        check_two_level_against_brute(&tree);
        let mut again = Vec::new();
        tree.write_with(&mut again, &provenance)
            .expect("writing to memory succeeds");
        let back = TwoLevelBvh::read_from(&again[..]).expect("a written tree loads");
        assert!(back == tree, "the round trip changed the tree");
        let mut twice = Vec::new();
        back.write_with(&mut twice, &provenance)
            .expect("writing to memory succeeds");
        assert!(twice == again, "a second save differs");
    }
}

/// Rays at the first instances' world boxes and at their meshes' first triangles, from two
/// origins, plus two stray rays: each answered by the two-level traversal exactly as brute
/// force over every instance's mesh in its own coordinates
/// ([`TwoLevelBvh::closest_hit_every_instance`](crate::bvh::instance::TwoLevelBvh::closest_hit_every_instance)),
/// with the BLAS's triangles as its wide tree holds them ([`wide_shapes`]).
pub fn check_two_level_against_brute(
    tree: &crate::bvh::instance::TwoLevelBvh<crate::bvh::instance::WideBlas>,
) {
    let meshes: Vec<Vec<Shape>> = tree
        .blases()
        .iter()
        .map(|b| wide_shapes(b.tree()))
        .collect();
    let key = |h: Option<crate::geometry::Hit>| h.map(|h| (h.t.to_bits(), h.prim));
    let mut rays = vec![
        Ray::new(Vec3::splat(-1.0), Vec3::ONE),
        Ray::new(Vec3::new(0.5, 0.25, 10.0), -Vec3::Z),
    ];
    let mut targets = Vec::new();
    for (i, inst) in tree.instances().enumerate().take(32) {
        let world = tree.world_bounds(i);
        if !world.is_empty() {
            targets.push(world.center());
        }
        if let Some(s) = meshes[inst.blas as usize].first() {
            targets.push(inst.transform.transform_point3(s.centroid()));
        }
    }
    for c in targets {
        for o in [Vec3::new(-3.0, 7.0, 11.0), Vec3::new(5.0, -2.0, -9.0)] {
            rays.push(Ray::new(o, c - o));
        }
    }
    for ray in &rays {
        let want = tree.closest_hit_every_instance(ray, |j, l| {
            BruteForce::closest(&meshes[j], l, &mut NoCount)
        });
        assert_eq!(
            key(tree.closest_hit(ray)),
            key(want),
            "closest hit: {ray:?}"
        );
        let occluded = tree.any_hit_every_instance(ray, |j, l| {
            BruteForce::occluded(&meshes[j], l, &mut NoCount)
        });
        assert_eq!(tree.any_hit(ray), occluded, "any hit: {ray:?}");
    }
}
