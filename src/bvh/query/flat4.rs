//! [`QueryTree`]: a 4-ary box tree laid out for the point and all-hits queries — each node
//! holds its four children's boxes as lanes (six rows of four floats), so one node's box
//! distances or slab tests are four lanes of the same arithmetic, and the triangles are copied
//! in leaf order next to their own indices.
//!
//! Its answers are those of [`Bvh::closest_point`] and [`Bvh::all_hits`] on the tree it was
//! made from — exactly brute force's — because the lanes only prune (with the same margins)
//! and the triangles are measured by the same functions.

use std::ops::ControlFlow;

use glam::{DVec3, Vec3};

use super::super::traverse::stack::SmallStack;
use super::super::volume::Aabb;
use super::super::Bvh;
use super::closest::{cut_for, on_triangle, ClosestPoint, ClosestPointSoFar};
use crate::geometry::{Hit, Primitive, Ray, Triangle};

/// A child slot's tag: a leaf (`LEAF | leaf index`), an inner node (its index), or empty.
const LEAF: u32 = 1 << 31;
const EMPTY: u32 = u32::MAX;

/// Four children: their boxes by axis and lane, and what each is.
#[derive(Clone, Copy, Debug)]
struct Node4 {
    lo: [[f32; 4]; 3],
    hi: [[f32; 4]; 3],
    child: [u32; 4],
}

/// A 4-ary box tree over triangles, for [`QueryTree::closest_point_near`] and
/// [`QueryTree::for_each_hit`].
#[derive(Clone, Debug)]
pub struct QueryTree {
    nodes: Vec<Node4>,
    /// Leaf `i`'s triangles are `tris[leaves[i].0..leaves[i].0 + leaves[i].1]`.
    leaves: Vec<(u32, u32)>,
    tris: Vec<Triangle>,
    /// The caller's index of each triangle of `tris`.
    index: Vec<u32>,
    /// Where each of the caller's triangles is in `tris` (the inverse of `index`).
    slot: Vec<u32>,
    /// The root box (the whole tree as one child slot of a virtual node).
    root: Aabb,
    /// The root's tag (an inner node, a single leaf, or empty).
    root_tag: u32,
}

impl QueryTree {
    /// Lays out `bvh` (a tree over `tris` with at most four children per node, e.g. built
    /// with `BuildParams::with_arity(4)`). `None` if a node has more than four children.
    pub fn new(bvh: &Bvh<Aabb>, tris: &[Triangle]) -> Option<Self> {
        let mut t = QueryTree {
            nodes: Vec::new(),
            leaves: Vec::new(),
            tris: Vec::with_capacity(tris.len()),
            index: Vec::with_capacity(tris.len()),
            slot: Vec::new(),
            root: Aabb::EMPTY,
            root_tag: EMPTY,
        };
        if bvh.nodes.is_empty() {
            return Some(t);
        }
        t.root = bvh.nodes[0].bv;
        t.root_tag = t.add(bvh, 0, tris)?;
        t.slot = vec![0; tris.len()];
        for (s, &i) in t.index.iter().enumerate() {
            t.slot[i as usize] = s as u32;
        }
        Some(t)
    }

    /// Adds node `i` of `bvh` and everything below it; returns its tag.
    fn add(&mut self, bvh: &Bvh<Aabb>, i: usize, tris: &[Triangle]) -> Option<u32> {
        let node = &bvh.nodes[i];
        if node.is_leaf {
            let first = self.tris.len() as u32;
            for &p in &bvh.prim_indices[node.range()] {
                self.tris.push(tris[p as usize]);
                self.index.push(p);
            }
            self.leaves.push((first, node.count));
            return Some(LEAF | (self.leaves.len() as u32 - 1));
        }
        if node.count > 4 {
            return None;
        }
        let me = self.nodes.len();
        self.nodes.push(Node4 {
            lo: [[f32::INFINITY; 4]; 3],
            hi: [[f32::NEG_INFINITY; 4]; 3],
            child: [EMPTY; 4],
        });
        for (lane, c) in node.range().enumerate() {
            let tag = self.add(bvh, c, tris)?;
            let b = bvh.nodes[c].bv;
            let n = &mut self.nodes[me];
            for axis in 0..3 {
                n.lo[axis][lane] = b.min[axis];
                n.hi[axis][lane] = b.max[axis];
            }
            n.child[lane] = tag;
        }
        Some(me as u32)
    }

    /// The box of every triangle.
    pub fn bounds(&self) -> Aabb {
        self.root
    }

    /// The caller's triangle `prim` (`None` past the end).
    pub fn triangle(&self, prim: u32) -> Option<&Triangle> {
        let slot = *self.slot.get(prim as usize)?;
        self.tris.get(slot as usize)
    }

    /// The triangles' count.
    pub fn len(&self) -> usize {
        self.tris.len()
    }

    /// Whether the tree holds no triangles.
    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }

    /// The slots in `tris` of leaf `tag`'s triangles.
    #[inline]
    fn leaf(&self, tag: u32) -> std::ops::Range<usize> {
        let (first, count) = self.leaves[(tag & !LEAF) as usize];
        first as usize..(first + count) as usize
    }

    /// [`Bvh::closest_point_near`] on this layout: the same answer, bit for bit. `hint` is the
    /// caller's index of a triangle to measure first (out of range: ignored).
    pub fn closest_point_near(&self, p: DVec3, hint: Option<u32>) -> Option<ClosestPoint> {
        if self.root_tag == EMPTY || !p.is_finite() {
            return None;
        }
        let p32 = p.as_vec3();
        let shift = (p32.as_dvec3() - p).length();
        let mut best = ClosestPointSoFar::new();
        let mut cut = f32::INFINITY;
        if let Some(&slot) = hint.and_then(|h| self.slot.get(h as usize)) {
            let (d2, hit) = on_triangle(&self.tris, slot, p);
            let _ = best.offer(
                d2,
                ClosestPoint {
                    prim: self.index[slot as usize],
                    ..hit
                },
            );
            cut = cut_for(best.d2, shift);
        }
        let mut stack = SmallStack::<(u32, f32)>::new();
        stack.push((self.root_tag, super::closest::box_d2(&self.root, p32)));
        while let Some((tag, d2)) = stack.pop() {
            if d2 > cut {
                continue;
            }
            if tag & LEAF != 0 {
                for s in self.leaf(tag) {
                    let tri = &self.tris[s];
                    if super::closest::triangle_box_d2(tri, p32) > cut {
                        continue;
                    }
                    let (d2, hit) = on_triangle(&self.tris, s as u32, p);
                    let hit = ClosestPoint {
                        prim: self.index[s],
                        ..hit
                    };
                    if best.offer(d2, hit) {
                        cut = cut_for(best.d2, shift);
                    }
                }
                continue;
            }
            let n = &self.nodes[tag as usize];
            // Four lanes of the same arithmetic (the compiler keeps them in one register).
            let mut d = [0f32; 4];
            for (lane, out) in d.iter_mut().enumerate() {
                let mut s = 0.0;
                for axis in 0..3 {
                    let g = (n.lo[axis][lane] - p32[axis])
                        .max(p32[axis] - n.hi[axis][lane])
                        .max(0.0);
                    s += g * g;
                }
                *out = s;
            }
            // The children within the cut, pushed farthest first.
            let mut near = [(0u32, 0f32); 4];
            let mut k = 0;
            for (&dl, &child) in d.iter().zip(&n.child) {
                if !(dl <= cut) || child == EMPTY {
                    continue;
                }
                let mut j = k;
                while j > 0 && near[j - 1].1 < dl {
                    near[j] = near[j - 1];
                    j -= 1;
                }
                near[j] = (child, dl);
                k += 1;
            }
            for &e in &near[..k] {
                stack.push(e);
            }
        }
        best.hit
    }

    /// Calls `visit` with every hit of `ray` (the whole ray's hit of each triangle met, as
    /// [`Bvh::for_each_hit`] gives it, with the caller's index), in traversal order.
    pub fn for_each_hit<B>(
        &self,
        ray: &Ray,
        mut visit: impl FnMut(Hit) -> ControlFlow<B>,
    ) -> ControlFlow<B> {
        if self.root_tag == EMPTY || !ray.is_valid() {
            return ControlFlow::Continue(());
        }
        let inv = ray.dir.recip();
        let (o, t0, t1) = (ray.origin, ray.t_min, ray.t_max);
        let slab = |lo: Vec3, hi: Vec3| -> bool {
            let a = (lo - o) * inv;
            let b = (hi - o) * inv;
            // NaN (0 · ∞ on a slab through the origin) is dropped by min/max, which keeps the
            // box: conservative.
            let near = a.min(b).max_element().max(t0);
            let far = a.max(b).min_element().min(t1);
            near <= far + far.abs() * (4.0 * f32::EPSILON)
        };
        if !slab(self.root.min, self.root.max) {
            return ControlFlow::Continue(());
        }
        let mut stack = SmallStack::<u32>::new();
        stack.push(self.root_tag);
        while let Some(tag) = stack.pop() {
            if tag & LEAF != 0 {
                for s in self.leaf(tag) {
                    let tri = &self.tris[s];
                    if let Some(h) = tri.intersect(ray) {
                        visit(Hit {
                            t: h.t,
                            prim: self.index[s],
                            u: h.u,
                            v: h.v,
                            normal: tri.normal(ray, &h),
                        })?;
                    }
                }
                continue;
            }
            let n = &self.nodes[tag as usize];
            for lane in 0..4 {
                if n.child[lane] == EMPTY {
                    continue;
                }
                let lo = Vec3::new(n.lo[0][lane], n.lo[1][lane], n.lo[2][lane]);
                let hi = Vec3::new(n.hi[0][lane], n.hi[1][lane], n.hi[2][lane]);
                if slab(lo, hi) {
                    stack.push(n.child[lane]);
                }
            }
        }
        ControlFlow::Continue(())
    }
}
