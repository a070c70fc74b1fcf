//! The 8-wide single rays' own copy of a tree of triangles: nodes and 8-triangle leaf blocks
//! in one array of cache lines, each node's leaf blocks right after it (tinybvh's `BVH8_CPU`
//! stores its leaves next to their parent the same way), so that a ray that enters a leaf
//! reads the lines the node's own read has most likely brought in, and a leaf's triangles
//! are eight lanes of whole 32-byte rows.

use super::super::node::{lane_point, leaf_blocks, Node8, TriBlock, LEAF_BIT, MIXED_BIT};
use crate::geometry::Triangle;

/// One cache line of the arena.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
struct Line([u32; 16]);

/// Lines of a node.
const NODE_LINES: usize = std::mem::size_of::<Node8>() / 64;
/// Lines of a leaf block.
const TRI8_LINES: usize = std::mem::size_of::<Tri8>() / 64;

/// Bits of a leaf code holding the first line of its blocks.
const LINE_BITS: u32 = 28;
/// Most lines an arena can hold.
const MAX_LINES: usize = 1 << LINE_BITS;

/// Up to eight triangles, `v[vertex][axis][lane]`, with the caller's index per lane: two of
/// a leaf's [`TriBlock`]s side by side (lanes 0–3 and 4–7), exact copies of their vertices —
/// or, in the arena of a tree whose leaves run Möller–Trumbore, `v0` and the edges
/// `v1 − v0`, `v2 − v0` in rows 1 and 2: the f32 differences `Triangle::intersect_fast` and
/// `Triangle::scaled_normal` compute first, so the test reads them instead of making them
/// and its hits stay bit for bit the scalar test's.
/// The lanes of a missing second block repeat lane 0 (index included), which, as a
/// `TriBlock`'s padding, never displaces a hit.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub(crate) struct Tri8 {
    pub v: [[[f32; 8]; 3]; 3],
    pub prim: [u32; 8],
}

impl Tri8 {
    fn new(b0: &TriBlock, b1: Option<&TriBlock>, edges: bool) -> Self {
        let mut t = Tri8 {
            v: [[[0.0; 8]; 3]; 3],
            prim: [0; 8],
        };
        for lane in 0..8 {
            let (b, l) = match (lane < 4, b1) {
                (true, _) => (b0, lane),
                (false, Some(b1)) => (b1, lane - 4),
                (false, None) => (b0, 0),
            };
            for vertex in 0..3 {
                for axis in 0..3 {
                    t.v[vertex][axis][lane] = b.v[vertex][axis][l];
                }
            }
            t.prim[lane] = b.prim[l];
            if edges {
                for vertex in 1..3 {
                    for axis in 0..3 {
                        t.v[vertex][axis][lane] -= t.v[0][axis][lane];
                    }
                }
            }
        }
        t
    }

    /// The line of the `j`-th block of a leaf whose first block is at line `first`.
    #[inline(always)]
    pub(crate) fn line(first: u32, j: usize) -> u32 {
        first + (j * TRI8_LINES) as u32
    }

    /// Distinct triangles in the block (both halves' padding repeats a lane), for the
    /// counters.
    pub(crate) fn len(&self) -> usize {
        let mut prims = self.prim;
        prims.sort_unstable();
        1 + prims.windows(2).filter(|w| w[0] != w[1]).count()
    }

    /// `Triangle::scaled_normal` of the triangle in `lane` (`edges`: the block holds edges).
    #[inline]
    pub(crate) fn scaled_normal(&self, lane: usize, edges: bool) -> glam::Vec3 {
        let p = |vertex| lane_point(&self.v, vertex, lane);
        if edges {
            p(1).cross(p(2))
        } else {
            self.triangle(lane).scaled_normal()
        }
    }

    /// The triangle in `lane` of a block of vertices, built as [`TriBlock::triangle`] builds
    /// it.
    #[inline]
    pub(crate) fn triangle(&self, lane: usize) -> Triangle {
        let p = |vertex| lane_point(&self.v, vertex, lane);
        Triangle::new(p(0), p(1), p(2))
    }
}

/// The arena: node 0 (the root) at line 0; an inner child's code is its node's first line,
/// a leaf's `LEAF_BIT | (blocks − 1) << LINE_BITS | first line`.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Arena8 {
    lines: Vec<Line>,
    /// Whether the blocks hold edges (a tree whose leaves run Möller–Trumbore).
    pub(crate) edges: bool,
}

impl Arena8 {
    /// The arena of a tree of triangles, or `None` for a tree with mixed leaves (spheres,
    /// cones) or one too large for the codes.
    pub(crate) fn new(nodes: &[Node8], blocks: &[TriBlock], edges: bool) -> Option<Self> {
        if nodes.is_empty() {
            return None;
        }
        let mut lines: Vec<Line> = Vec::new();
        // (source node, line of the parent's node, slot in it)
        let mut work: Vec<(usize, Option<(usize, usize)>)> = vec![(0, None)];
        while let Some((from, parent)) = work.pop() {
            let at = lines.len();
            if at + NODE_LINES > MAX_LINES {
                return None;
            }
            let mut node = nodes[from];
            lines.resize(at + NODE_LINES, Line([0; 16]));
            let mut inner = Vec::new();
            for k in 0..8 {
                let code = node.child[k];
                if node.child_box(k).is_empty() {
                    continue;
                }
                if code & LEAF_BIT == 0 {
                    inner.push((code as usize, k));
                    continue;
                }
                if code & MIXED_BIT != 0 {
                    return None;
                }
                let range = leaf_blocks(code);
                let first = lines.len();
                let count = range.len().div_ceil(2);
                if first + count * TRI8_LINES > MAX_LINES {
                    return None;
                }
                for pair in range.clone().step_by(2) {
                    let b1 = (pair + 1 < range.end).then(|| &blocks[pair + 1]);
                    let t = Tri8::new(&blocks[pair], b1, edges);
                    let start = lines.len();
                    lines.resize(start + TRI8_LINES, Line([0; 16]));
                    // SAFETY: `Tri8` is `TRI8_LINES` whole lines of plain data, the lines
                    // just made; both are 64-byte aligned.
                    unsafe { std::ptr::write(lines.as_mut_ptr().add(start).cast::<Tri8>(), t) };
                }
                node.child[k] = LEAF_BIT | ((count as u32 - 1) << LINE_BITS) | first as u32;
            }
            // SAFETY: a `Node8` is `NODE_LINES` whole lines of plain data, at line `at`.
            unsafe { std::ptr::write(lines.as_mut_ptr().add(at).cast::<Node8>(), node) };
            if let Some((p, k)) = parent {
                // SAFETY: line `p` holds a node written above.
                unsafe { (*lines.as_mut_ptr().add(p).cast::<Node8>()).child[k] = at as u32 };
            }
            for &(child, k) in inner.iter().rev() {
                work.push((child, Some((at, k))));
            }
        }
        Some(Arena8 { lines, edges })
    }

    /// The node at line `code`.
    #[inline(always)]
    pub(crate) fn node(&self, code: u32) -> &Node8 {
        debug_assert!((code as usize) + NODE_LINES <= self.lines.len());
        // SAFETY: every inner-node code of the arena is the first of a node's lines.
        unsafe { &*self.lines.as_ptr().add(code as usize).cast::<Node8>() }
    }

    /// The leaf blocks a leaf code names, and the first one's line.
    #[inline(always)]
    pub(crate) fn leaf(&self, code: u32) -> (u32, &[Tri8]) {
        let first = code & ((1 << LINE_BITS) - 1);
        let count = (((code & !LEAF_BIT) >> LINE_BITS) + 1) as usize;
        debug_assert!(first as usize + count * TRI8_LINES <= self.lines.len());
        // SAFETY: a leaf code names `count` consecutive blocks written from line `first`.
        let blocks = unsafe {
            std::slice::from_raw_parts(self.lines.as_ptr().add(first as usize).cast(), count)
        };
        (first, blocks)
    }

    /// The block at line `line` (a hit's `At::Tri` on this path).
    #[inline(always)]
    pub(crate) fn block(&self, line: u32) -> &Tri8 {
        self.leaf(LEAF_BIT | line)
            .1
            .first()
            .expect("a leaf names one block or more")
    }

    /// Bytes held.
    pub(crate) fn bytes(&self) -> usize {
        self.lines.len() * 64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::wide::{NodeWidth, WideBvh, WideParams};
    use crate::geometry::Primitive;
    use glam::Vec3;

    #[test]
    fn layout() {
        assert_eq!(std::mem::size_of::<Tri8>(), 5 * 64);
        assert_eq!(std::mem::size_of::<Node8>(), NODE_LINES * 64);
        assert_eq!(std::mem::align_of::<Tri8>(), 64);
    }

    /// Every node's leaf blocks follow it directly, and each leaf's lanes are its blocks'
    /// triangles (the padding repeating lane 0).
    #[test]
    fn leaves_follow_their_node() {
        if !NodeWidth::eight_available() {
            eprintln!("skipped: no AVX2");
            return;
        }
        let tris: Vec<Triangle> = (0..2000)
            .map(|i| {
                let p = Vec3::new((i % 37) as f32, (i / 37) as f32, (i % 11) as f32 * 0.3);
                Triangle::new(p, p + Vec3::X, p + Vec3::Y)
            })
            .collect();
        let params = WideParams::fast_build().with_width(NodeWidth::Eight);
        let wide = WideBvh::new(&tris, &params).unwrap();
        let arena = Arena8::new(wide.nodes8(), wide.blocks(), false).unwrap();
        let mut seen = 0;
        let mut work = vec![0u32];
        while let Some(at) = work.pop() {
            let node = arena.node(at);
            let mut next = at as usize + NODE_LINES;
            for k in 0..8 {
                let code = node.child[k];
                if node.child_box(k).is_empty() {
                    continue;
                }
                if code & LEAF_BIT == 0 {
                    work.push(code);
                    continue;
                }
                let (first, blocks) = arena.leaf(code);
                assert_eq!(first as usize, next, "a leaf's blocks follow its node's");
                next += blocks.len() * TRI8_LINES;
                for b in blocks {
                    for lane in 0..8 {
                        let i = b.prim[lane] as usize;
                        assert_eq!(b.triangle(lane), tris[i]);
                        assert!(node.child_box(k).contains_box(&tris[i].bounds()));
                    }
                    seen += b.len();
                }
            }
        }
        assert_eq!(seen, tris.len());
    }
}
