//! The compiled layout: 4- or 8-wide nodes and 4-triangle leaf blocks, both
//! structure-of-arrays.

use crate::bvh::volume::Aabb;
use crate::geometry::Triangle;

/// Lanes per node and per leaf block.
pub const WIDTH: usize = 4;

/// Set in a child code when it names leaf blocks rather than a node.
pub(crate) const LEAF_BIT: u32 = 1 << 31;
/// Bits of a leaf code holding the first block's index.
pub(crate) const BLOCK_INDEX_BITS: u32 = 26;
/// Set (with [`LEAF_BIT`]) in the code of a leaf holding spheres or cones: the bits below
/// it index the tree's mixed leaves (`shapes.rs`), which name blocks of every kind. Bit 26,
/// between the block index and the block count, so a triangle leaf's code reads as before.
pub(crate) const MIXED_BIT: u32 = 1 << BLOCK_INDEX_BITS;
/// Most triangle blocks a tree can hold: a leaf code names its first block in
/// [`BLOCK_INDEX_BITS`] bits.
pub(crate) const MAX_BLOCKS: usize = 1 << BLOCK_INDEX_BITS;
/// Most mixed leaves a tree can hold: a mixed leaf's code names it in the bits below
/// [`MIXED_BIT`].
pub(crate) const MAX_MIXED_LEAVES: usize = MIXED_BIT as usize;
/// Most blocks one leaf can hold (the 4 bits above the block index and the mixed-leaf bit
/// store `count − 1`).
pub const MAX_BLOCKS_PER_LEAF: usize = 16;
/// The code of an empty child slot: node 0, the root, which is nobody's child (and the slot's
/// box is empty, so no ray ever reads the code).
pub(crate) const EMPTY_CHILD: u32 = 0;

/// One inner node of `W` children (4: [`Node4`], 8: [`Node8`]): the boxes of up to `W`
/// children, one array per slab plane, a code per child naming either the child node or
/// its leaf blocks, and the order in which a ray of each direction octant should visit the
/// children. 32-byte aligned: 128 bytes for four children, 256 for eight (four cache lines
/// either way: the eight boxes alone take 192 bytes).
///
/// Unused slots hold the empty box `[+∞, −∞]`, which the slab test rejects for every ray
/// (including rays parallel to an axis), so no separate validity mask is needed.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(32))]
pub struct WideNode<const W: usize> {
    /// `[min_x, max_x, min_y, max_y, min_z, max_z]`, each over the `W` children.
    pub bounds: [[f32; W]; 6],
    /// Per child: a node index, or `LEAF_BIT | (blocks − 1) << 27 | first_block` (a leaf of
    /// triangle blocks), or `LEAF_BIT | MIXED_BIT | mixed_leaf` (a leaf holding spheres or
    /// cones too), or 0 (the root, never a child) for an empty slot.
    pub child: [u32; W],
    /// The visiting order per ray octant: for octant `q` (bit `a` set where the direction's
    /// axis `a` is negative), bits `q·b … q·b + b − 1` of `order[j]` (`b = log₂ W`) hold the
    /// slot of the `j`-th child from the farthest, by the children's near corners projected on
    /// the octant's diagonal (computed when the tree is compiled). Traversal pushes the hit children
    /// in that order, so the nearest is taken next without sorting by entry distance; which
    /// child is taken first never changes a hit (pending children are pruned by their entry
    /// distance, and ties go to the lower index whatever the order).
    pub order: [u32; W],
}

/// A node of four children, traced with SSE2 (or plain arrays off x86_64).
pub type Node4 = WideNode<WIDTH>;

/// Lanes of an 8-wide node ([`Node8`]).
pub const WIDTH8: usize = 8;

/// A node of eight children, traced with AVX2. The leaves are the same 4-triangle
/// [`TriBlock`]s; a leaf's blocks are tested two at a time.
pub type Node8 = WideNode<WIDTH8>;

impl<const W: usize> WideNode<W> {
    /// A node with every slot empty.
    pub(crate) const EMPTY: Self = Self {
        bounds: [
            [f32::INFINITY; W],
            [f32::NEG_INFINITY; W],
            [f32::INFINITY; W],
            [f32::NEG_INFINITY; W],
            [f32::INFINITY; W],
            [f32::NEG_INFINITY; W],
        ],
        child: [EMPTY_CHILD; W],
        order: [0; W],
    };

    /// Bits per slot index in [`WideNode::order`].
    pub(crate) const ORDER_BITS: u32 = W.trailing_zeros();

    /// Fills [`WideNode::order`] from the boxes: for each octant, slots by descending key
    /// `Σ_axis ±near corner`, the near corner being the box's min on an axis the octant's
    /// rays travel up and its max on one they travel down (Fuetterling et al. 2015; tinybvh's
    /// BVH8 does the same). Empty slots sort last.
    pub(crate) fn set_order(&mut self) {
        self.order = [0; W];
        // The boxes once, the keys once per octant (not per comparison): a refit reorders
        // every node, and the sort's repeated keys were half its time.
        let boxes: [Aabb; W] = std::array::from_fn(|k| self.child_box(k));
        for q in 0..8u32 {
            let keys: [f32; W] = std::array::from_fn(|k| {
                let b = &boxes[k];
                if b.is_empty() {
                    return f32::NEG_INFINITY;
                }
                (0..3)
                    .map(|a| if q >> a & 1 == 0 { b.min[a] } else { -b.max[a] })
                    .sum()
            });
            let mut slots: [usize; W] = std::array::from_fn(|k| k);
            slots.sort_by(|&i, &j| keys[j].total_cmp(&keys[i]).then(i.cmp(&j)));
            for (j, &k) in slots.iter().enumerate() {
                self.order[j] |= (k as u32) << (q * Self::ORDER_BITS);
            }
        }
    }

    /// Puts `bv` and `code` in slot `k`.
    pub(crate) fn set(&mut self, k: usize, bv: &Aabb, code: u32) {
        for axis in 0..3 {
            self.bounds[2 * axis][k] = bv.min[axis];
            self.bounds[2 * axis + 1][k] = bv.max[axis];
        }
        self.child[k] = code;
    }

    /// The box of slot `k` (empty for an unused slot).
    pub fn child_box(&self, k: usize) -> Aabb {
        let b = &self.bounds;
        Aabb::new(
            glam::Vec3::new(b[0][k], b[2][k], b[4][k]),
            glam::Vec3::new(b[1][k], b[3][k], b[5][k]),
        )
    }

    /// Slots in use (a child node or a leaf): the boxes a ray's node test really tests, the
    /// lecture's `n` for this node.
    #[inline(always)]
    pub fn children(&self) -> u32 {
        self.child.iter().filter(|&&c| c != EMPTY_CHILD).count() as u32
    }
}

/// Encodes a leaf of `count` blocks from `first` on.
#[inline]
pub(crate) fn leaf_code(first: usize, count: usize) -> u32 {
    debug_assert!((1..=MAX_BLOCKS_PER_LEAF).contains(&count));
    // A `first` past the index bits is masked rather than spilled into the flag bits:
    // `WideBvh::compile_as` refuses a tree with that many blocks before any code is read.
    LEAF_BIT
        | ((count as u32 - 1) << (BLOCK_INDEX_BITS + 1))
        | (first as u32 & (MAX_BLOCKS as u32 - 1))
}

/// The blocks a leaf code names.
#[inline(always)]
pub(crate) fn leaf_blocks(code: u32) -> std::ops::Range<usize> {
    let first = (code & ((1 << BLOCK_INDEX_BITS) - 1)) as usize;
    let count = (((code & !LEAF_BIT) >> (BLOCK_INDEX_BITS + 1)) + 1) as usize;
    first..first + count
}

/// Up to four triangles, vertex coordinates as `v[vertex][axis][lane]`, so that a ray's axis
/// permutation picks whole rows, plus the caller's index of each triangle. The vertices are
/// exact copies of the caller's, so the watertight test computes bit for bit what
/// [`Triangle::intersect_watertight`] computes. 160 bytes, 16-byte aligned.
///
/// A block of fewer than four triangles repeats its first one (index included) in the lanes
/// left over: a repeated hit has the same `t` and index, so it never displaces the first, and
/// the test needs no lane mask.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(16))]
pub struct TriBlock {
    /// Coordinates: `v[vertex][axis][lane]`.
    pub v: [[[f32; WIDTH]; 3]; 3],
    /// The caller's index per lane (padding lanes repeat lane 0's).
    pub prim: [u32; WIDTH],
}

impl TriBlock {
    /// A block of the given triangles (1 to 4) with their indices.
    pub(crate) fn new(tris: &[Triangle], indices: &[u32]) -> Self {
        debug_assert!(!indices.is_empty() && indices.len() <= WIDTH);
        let mut block = TriBlock {
            v: [[[0.0; WIDTH]; 3]; 3],
            prim: [0; WIDTH],
        };
        for lane in 0..WIDTH {
            let i = *indices.get(lane).unwrap_or(&indices[0]);
            let t = &tris[i as usize];
            for (vertex, p) in t.v.iter().enumerate() {
                for axis in 0..3 {
                    block.v[vertex][axis][lane] = p[axis];
                }
            }
            block.prim[lane] = i;
        }
        block
    }

    /// Distinct triangles in the block (lanes that do not repeat lane 0).
    pub fn len(&self) -> usize {
        1 + self.prim[1..]
            .iter()
            .filter(|&&p| p != self.prim[0])
            .count()
    }

    /// Always false: a block holds at least one triangle.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The triangle in lane `lane`.
    #[inline]
    pub fn triangle(&self, lane: usize) -> Triangle {
        let p = |vertex| lane_point(&self.v, vertex, lane);
        Triangle::new(p(0), p(1), p(2))
    }
}

/// Row `vertex` of a block's `v[vertex][axis][lane]` coordinates at `lane`, as a point.
#[inline]
pub(crate) fn lane_point<const N: usize>(
    v: &[[[f32; N]; 3]; 3],
    vertex: usize,
    lane: usize,
) -> glam::Vec3 {
    glam::Vec3::new(v[vertex][0][lane], v[vertex][1][lane], v[vertex][2][lane])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout() {
        assert_eq!(std::mem::size_of::<Node4>(), 128);
        assert_eq!(std::mem::align_of::<Node4>(), 32);
        assert_eq!(std::mem::size_of::<TriBlock>(), 160);
        assert_eq!(std::mem::size_of::<Node8>(), 256);
    }

    #[test]
    fn leaf_codes_round_trip() {
        for (first, count) in [(0, 1), (5, 16), ((1 << 26) - 1, 3)] {
            let code = leaf_code(first, count);
            assert!(code & LEAF_BIT != 0);
            assert!(code & MIXED_BIT == 0);
            assert_eq!(leaf_blocks(code), first..first + count);
        }
    }
}
