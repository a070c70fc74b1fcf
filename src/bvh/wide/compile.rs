//! From a tree of boxes to the compiled wide layout, 4- or 8-wide: collapse, then lay out
//! nodes depth-first and leaves as blocks of four triangles (and of four spheres or cones).

use std::ops::Range;

use crate::bvh::volume::Aabb;
use crate::bvh::Bvh;
use glam::Vec3;

use crate::geometry::{Primitive, Shape, Triangle};

use super::node::{leaf_code, TriBlock, WideNode, MAX_BLOCKS_PER_LEAF, WIDTH, WIDTH8};
use super::shapes::Shapes;

/// The compiled arrays and the deepest node level (root = 1), for sizing traversal stacks.
pub(crate) struct Compiled<const W: usize> {
    pub nodes: Vec<WideNode<W>>,
    pub blocks: Vec<TriBlock>,
    /// Sphere and cone blocks and the mixed leaves (empty over triangles).
    pub shapes: Shapes,
    pub depth: usize,
}

/// Compiles any tree over `tris` (triangles, or [`crate::geometry::Shape`]s; binary or wider) into nodes of `W` (4 or 8) children:
/// inner nodes are collapsed to at most `W`
/// children by the greedy of [`crate::bvh::build::collapse`] — open the child of largest
/// surface area first, the child whose own box test the SAH prices highest — and every leaf
/// becomes `⌈n/4⌉` blocks of four triangles (a leaf holding spheres or cones: blocks of four
/// of each kind, see `shapes.rs`). A node's inner children are placed side by side right after it is
/// reached, and their subtrees follow depth-first, which keeps a ray's path through the
/// array mostly forward.
pub(crate) fn compile<const W: usize, S: LeafPrims + ?Sized>(
    bvh: Bvh<Aabb>,
    tris: &S,
) -> Compiled<W> {
    let mut out = Compiled {
        nodes: Vec::new(),
        blocks: Vec::new(),
        shapes: Shapes::default(),
        depth: 0,
    };
    if bvh.nodes().is_empty() {
        return out;
    }
    let wide = bvh;
    let mut c = Compiler {
        src: &wide,
        tris,
        out: &mut out,
        placed: place_leaves(&wide, tris).then(Vec::new),
        placed_blocks: 0,
    };
    let root = &wide.nodes()[0];
    c.out.nodes.push(WideNode::<W>::EMPTY);
    c.out.depth = 1;
    if root.is_leaf {
        let code = c.leaf(root.range(), 2);
        c.out.nodes[0].set(0, &root.bv, code);
    } else {
        c.inner(0);
    }
    let placed = c.placed.take();
    finish(&mut out, placed, &wide, tris);
    out
}

/// Whether the compile places the leaves and fills their blocks afterwards on all threads
/// (`fill.rs`): with more than one thread, a tree large enough to pay for the tasks, and
/// triangles only (a leaf holding spheres or cones is laid out by `shapes.rs` as it comes).
/// Either way the compiled tree is the same.
#[cfg(feature = "parallel")]
fn place_leaves<S: LeafPrims + ?Sized>(bvh: &Bvh<Aabb>, tris: &S) -> bool {
    const MIN_PRIMS: usize = 1 << 14;
    rayon::current_num_threads() > 1
        && bvh.prim_indices().len() >= MIN_PRIMS
        && tris.all_triangles()
}

#[cfg(not(feature = "parallel"))]
fn place_leaves<S: LeafPrims + ?Sized>(_: &Bvh<Aabb>, _: &S) -> bool {
    false
}

/// Fills the placed leaves' blocks and each node's visiting order, side by side.
#[cfg(feature = "parallel")]
fn finish<const W: usize, S: LeafPrims + ?Sized>(
    out: &mut Compiled<W>,
    placed: Option<Vec<Placed>>,
    bvh: &Bvh<Aabb>,
    tris: &S,
) {
    use rayon::prelude::*;
    let Compiled { nodes, blocks, .. } = out;
    rayon::join(
        || {
            if let Some(leaves) = placed {
                super::fill::fill(blocks, &leaves, bvh.prim_indices(), tris);
            }
        },
        || nodes.par_iter_mut().for_each(|node| node.set_order()),
    );
}

#[cfg(not(feature = "parallel"))]
fn finish<const W: usize, S: LeafPrims + ?Sized>(
    out: &mut Compiled<W>,
    _: Option<Vec<Placed>>,
    _: &Bvh<Aabb>,
    _: &S,
) {
    for node in &mut out.nodes {
        node.set_order();
    }
}

/// A leaf the node pass placed and did not fill (see [`Compiler::placed`]): the range of the
/// source tree's primitive indices it holds. Its blocks follow the previous placed leaf's.
pub(super) struct Placed {
    // Read by `fill.rs` only, which exists with `parallel` only.
    #[cfg_attr(not(feature = "parallel"), allow(dead_code))]
    pub prims: Range<usize>,
}

/// What a compiled node is to hold: a source node's children (widened), or a given list.
enum Kids {
    Of(usize),
    List(Vec<usize>),
}

/// One slot of a compiled node: a source node, or several under a new node.
enum Slot {
    One(usize),
    Group(Vec<usize>),
}

impl Slot {
    fn group(run: &[usize]) -> Self {
        match run {
            &[c] => Slot::One(c),
            _ => Slot::Group(run.to_vec()),
        }
    }
}

struct Compiler<'a, const W: usize, S: ?Sized> {
    src: &'a Bvh<Aabb>,
    tris: &'a S,
    out: &'a mut Compiled<W>,
    /// With `Some`, a leaf of triangles is given the next blocks' numbers and listed here
    /// instead of being copied into them: `fill.rs` then fills them all on all threads.
    placed: Option<Vec<Placed>>,
    /// Blocks numbered so far (with `placed`).
    placed_blocks: usize,
}

impl<const W: usize, S: LeafPrims + ?Sized> Compiler<'_, W, S> {
    /// Compiles the source tree below inner node `root_from` into compiled node 0,
    /// depth-first with an explicit work stack: a degenerate input's deep tree cannot
    /// overflow the call stack. A node's inner children are placed side by side when it is
    /// taken from the stack, and filled when they are taken in turn.
    ///
    /// A node of up to four children is widened as [`crate::bvh::build::collapse`] widens
    /// it, without copying the tree first: while there is room, the inner child of largest
    /// surface area is replaced by its own children. A node of more than four (an insertion
    /// tree's, or one collapsed to 8 by its builder) is split instead: its children are cut
    /// into four runs in their order, and each run of two or more goes under a new node.
    fn inner(&mut self, root_from: usize) {
        let src = self.src.nodes();
        // (what the compiled node holds, its index, depth)
        let mut work: Vec<(Kids, usize, usize)> = vec![(Kids::Of(root_from), 0, 1)];
        let mut pending: Vec<(Kids, usize, usize)> = Vec::new();
        while let Some((kids, at, depth)) = work.pop() {
            self.out.depth = self.out.depth.max(depth);
            let width = W;
            let mut slots: Vec<Slot> = Vec::with_capacity(width);
            match kids {
                Kids::Of(from) if src[from].count as usize <= width => {
                    let mut children: [usize; WIDTH8] = [0; WIDTH8];
                    let mut len = 0;
                    for c in src[from].range() {
                        children[len] = c;
                        len += 1;
                    }
                    loop {
                        let room = width - len;
                        let mut pick: Option<(usize, f32)> = None;
                        for (k, &c) in children[..len].iter().enumerate() {
                            let n = &src[c];
                            if n.is_leaf || n.count as usize - 1 > room {
                                continue;
                            }
                            let area = n.bv.surface_area();
                            if pick.is_none_or(|(_, a)| area > a) {
                                pick = Some((k, area));
                            }
                        }
                        let Some((k, _)) = pick else { break };
                        let opened = src[children[k]].range();
                        let extra = opened.len() - 1;
                        children.copy_within(k + 1..len, k + 1 + extra);
                        for (j, c) in opened.enumerate() {
                            children[k + j] = c;
                        }
                        len += extra;
                    }
                    slots.extend(children[..len].iter().map(|&c| Slot::One(c)));
                }
                Kids::Of(from) => {
                    let all: Vec<usize> = src[from].range().collect();
                    slots.extend(all.chunks(all.len().div_ceil(width)).map(Slot::group));
                }
                Kids::List(list) if list.len() <= width => {
                    slots.extend(list.iter().map(|&c| Slot::One(c)));
                }
                Kids::List(list) => {
                    slots.extend(list.chunks(list.len().div_ceil(width)).map(Slot::group));
                }
            }
            for (k, slot) in slots.into_iter().enumerate() {
                let (bv, code) = match slot {
                    Slot::One(c) if src[c].is_leaf => {
                        (src[c].bv, self.leaf(src[c].range(), depth + 1))
                    }
                    Slot::One(c) => {
                        let index = self.out.nodes.len();
                        self.out.nodes.push(WideNode::<W>::EMPTY);
                        pending.push((Kids::Of(c), index, depth + 1));
                        (src[c].bv, index as u32)
                    }
                    Slot::Group(list) => {
                        let bv = list.iter().fold(Aabb::EMPTY, |b, &c| b.union(src[c].bv));
                        let index = self.out.nodes.len();
                        self.out.nodes.push(WideNode::<W>::EMPTY);
                        pending.push((Kids::List(list), index, depth + 1));
                        (bv, index as u32)
                    }
                };
                self.out.nodes[at].set(k, &bv, code);
            }
            work.extend(pending.drain(..).rev());
        }
    }

    /// The code of a leaf over `prims` (a range of the source tree's primitive indices): its
    /// blocks, or — for a leaf too large for one code — an inner node splitting it into up to
    /// four such leaves.
    fn leaf(&mut self, prims: Range<usize>, depth: usize) -> u32 {
        let all = self.src.prim_indices();
        let blocks = prims.len().div_ceil(WIDTH);
        if let (Some(placed), true) = (&mut self.placed, blocks <= MAX_BLOCKS_PER_LEAF) {
            // The blocks `triangle_leaf` would append, numbered and left to `fill.rs`.
            let first = self.placed_blocks;
            self.placed_blocks += blocks;
            placed.push(Placed { prims });
            return leaf_code(first, blocks);
        }
        // The leaves come mostly in the order of the index array, and the triangles they
        // gather are scattered in memory: fetching the next leaf's while this one is copied
        // hid most of the misses (armadillo build 12.8 → 11.7 ms, best of 50).
        for &i in all.iter().skip(prims.end).take(MAX_BLOCKS_PER_LEAF * WIDTH) {
            self.tris.prefetch(i as usize);
        }
        if blocks <= MAX_BLOCKS_PER_LEAF {
            let out = &mut *self.out;
            return self
                .tris
                .emit(&all[prims], &mut out.blocks, &mut out.shapes);
        }
        self.out.depth = self.out.depth.max(depth);
        let index = self.out.nodes.len();
        self.out.nodes.push(WideNode::<W>::EMPTY);
        let part = prims.len().div_ceil(W);
        for (k, start) in prims.clone().step_by(part).enumerate() {
            let chunk = start..(start + part).min(prims.end);
            let bv = all[chunk.clone()]
                .iter()
                .fold(Aabb::EMPTY, |b, &i| b.union(self.tris.bounds(i as usize)));
            let code = self.leaf(chunk, depth + 1);
            self.out.nodes[index].set(k, &bv, code);
        }
        index as u32
    }
}

/// Where the compile and the binned build read primitives from: a slice of triangles, or a
/// scene's shapes (any mix of triangles, spheres and cones), so that the renderer needs no
/// copy of them.
pub(crate) trait LeafPrims: Sync {
    /// The primitive type.
    type Prim: Primitive;
    /// The primitives, in index order.
    fn prims(&self) -> &[Self::Prim];
    /// How many.
    #[inline(always)]
    fn count(&self) -> usize {
        self.prims().len()
    }
    /// Whether primitive `i` is finite (the build rejects the first that is not).
    #[inline(always)]
    fn is_finite(&self, i: usize) -> bool {
        self.prims()[i].is_finite()
    }
    /// Primitive `i`'s box.
    #[inline(always)]
    fn bounds(&self, i: usize) -> Aabb {
        self.prims()[i].bounds()
    }
    /// Asks for primitive `i`'s cache lines ahead of their use.
    #[inline(always)]
    fn prefetch(&self, i: usize) {
        prefetch(&self.prims()[i]);
    }
    /// Appends the blocks of the leaf over the primitives `indices` and returns its code.
    fn emit(&self, indices: &[u32], blocks: &mut Vec<TriBlock>, shapes: &mut Shapes) -> u32;
    /// Whether every primitive is a triangle, so that every leaf is laid out as
    /// [`triangle_leaf`] lays it out, from [`LeafPrims::triangle`] (asked with `parallel`
    /// only, before filling the leaves on all threads).
    #[cfg_attr(not(feature = "parallel"), allow(dead_code))]
    fn all_triangles(&self) -> bool;
    /// Primitive `i` as a triangle block holds it (asked only when [`LeafPrims::all_triangles`]).
    fn triangle(&self, i: usize) -> Triangle;
}

impl LeafPrims for [Triangle] {
    type Prim = Triangle;
    #[inline(always)]
    fn prims(&self) -> &[Triangle] {
        self
    }
    fn emit(&self, indices: &[u32], blocks: &mut Vec<TriBlock>, _: &mut Shapes) -> u32 {
        triangle_leaf(indices, blocks, |i| self[i])
    }
    fn all_triangles(&self) -> bool {
        true
    }
    #[inline(always)]
    fn triangle(&self, i: usize) -> Triangle {
        self[i]
    }
}

impl LeafPrims for [Shape] {
    type Prim = Shape;
    #[inline(always)]
    fn prims(&self) -> &[Shape] {
        self
    }
    fn emit(&self, indices: &[u32], blocks: &mut Vec<TriBlock>, shapes: &mut Shapes) -> u32 {
        // A leaf of triangles only (every leaf of a mesh) is laid out as over a slice of
        // triangles, without the grouping's lists.
        if indices
            .iter()
            .all(|&i| self[i as usize].as_triangle().is_some())
        {
            return triangle_leaf(indices, blocks, |i| self.triangle(i));
        }
        super::shapes::emit_leaf(self, indices, blocks, shapes)
    }
    fn all_triangles(&self) -> bool {
        #[cfg(feature = "parallel")]
        {
            use rayon::prelude::*;
            self.par_iter().all(|s| s.as_triangle().is_some())
        }
        #[cfg(not(feature = "parallel"))]
        self.iter().all(|s| s.as_triangle().is_some())
    }
    #[inline(always)]
    fn triangle(&self, i: usize) -> Triangle {
        self[i]
            .as_triangle()
            .unwrap_or(Triangle { v: [Vec3::NAN; 3] })
    }
}

/// Appends the blocks of a leaf of triangles (`indices`, read through `tri`) and returns
/// its code.
#[inline(always)]
fn triangle_leaf(
    indices: &[u32],
    blocks: &mut Vec<TriBlock>,
    tri: impl Fn(usize) -> Triangle,
) -> u32 {
    let first = blocks.len();
    for chunk in indices.chunks(WIDTH) {
        blocks.push(triangle_block(chunk, &tri));
    }
    leaf_code(first, blocks.len() - first)
}

/// The block of the triangles `chunk` (1 to 4 indices, read through `tri`).
#[inline(always)]
pub(super) fn triangle_block(chunk: &[u32], tri: impl Fn(usize) -> Triangle) -> TriBlock {
    let mut local = [Triangle { v: [Vec3::ZERO; 3] }; WIDTH];
    for (slot, &i) in local.iter_mut().zip(chunk) {
        *slot = tri(i as usize);
    }
    let lanes: [u32; WIDTH] = [0, 1, 2, 3];
    let mut b = TriBlock::new(&local, &lanes[..chunk.len()]);
    for (lane, p) in b.prim.iter_mut().enumerate() {
        *p = *chunk.get(lane).unwrap_or(&chunk[0]);
    }
    b
}

/// Asks for the cache lines of `t` ahead of their use (a no-op off x86_64).
#[inline(always)]
fn prefetch<T>(t: &T) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let p = (t as *const T).cast::<i8>();
        // SAFETY: prefetching has no effect on memory; both addresses are within `*t`.
        unsafe {
            _mm_prefetch::<_MM_HINT_T0>(p);
            _mm_prefetch::<_MM_HINT_T0>(p.add(std::mem::size_of::<T>().max(1) - 1));
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = t;
}
