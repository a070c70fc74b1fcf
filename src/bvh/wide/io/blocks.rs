//! The blocks' half of loading a wide tree: each triangle block checked against the box of
//! the leaf slot naming it (the node pass of `check.rs` ran before the blocks arrived, so it
//! knows every slot) — piece by piece as the blocks arrive, or once all are in, half on each
//! of two threads — then, once the mixed leaves are read, their blocks of every kind, and the
//! counts of what was named.
//!
//! Knowing each block's box before the blocks arrive is what the node pass's order buys: the
//! blocks are most of a file (160 bytes a block of four triangles against 256 a node of eight
//! children), and the old pass from the root met each block in memory, not in cache, in no
//! order.

use super::super::node::WIDTH;
use super::super::shapes::{MixedLeaf, Shapes};
use super::super::{ConeBlock, SphereBlock, TriBlock, WideNode};
use super::check::{bad_node, slot_of, Counts, Plan, UNNAMED};
use crate::bvh::io::LoadError;
use crate::bvh::volume::Aabb;
use crate::geometry::Primitive;
use glam::{BVec4A, Vec4};

/// The block checks of one load, fed the triangle blocks piece by piece or whole.
pub(super) struct BlockChecks<'a, const W: usize> {
    nodes: &'a [WideNode<W>],
    plan: Plan,
    /// Which primitives a lane has named so far, a bit each: a bit set stays in cache where a
    /// byte per primitive does not (1.2M primitives: 150 KB against 1.2 MB), and the blocks
    /// name primitives in no particular order.
    prims: Bits,
    /// Distinct lanes seen so far.
    lanes: usize,
    /// Which sphere and cone blocks a mixed leaf has named so far.
    spheres: Vec<bool>,
    cones: Vec<bool>,
}

impl<'a, const W: usize> BlockChecks<'a, W> {
    pub fn new(nodes: &'a [WideNode<W>], plan: Plan, counts: &Counts) -> Self {
        Self {
            nodes,
            plan,
            prims: Bits::new(counts.prims as usize),
            lanes: 0,
            spheres: vec![false; counts.spheres as usize],
            cones: vec![false; counts.cones as usize],
        }
    }

    /// The triangle blocks `first..first + blocks.len()`, each a leaf code names (the node
    /// pass saw to that); the blocks a mixed leaf names wait for [`BlockChecks::finish`].
    pub fn tris(&mut self, first: usize, blocks: &[TriBlock]) -> Result<(), LoadError> {
        let mut tris = TriChecks {
            nodes: self.nodes,
            tri_slot: &self.plan.tri_slot,
            prims: &mut self.prims,
            lanes: 0,
        };
        let checked = tris.run(first, blocks);
        self.lanes += tris.lanes;
        checked
    }

    /// [`BlockChecks::tris`] of a whole section, its two halves on two threads, each with
    /// its own set of primitives seen, merged after. Any error, or a primitive in both
    /// halves, is found again by one thread in block order, so that the error is the one the
    /// one-thread check reports.
    #[cfg(feature = "parallel")]
    pub fn tris_on_two_threads(&mut self, blocks: &[TriBlock]) -> Result<(), LoadError> {
        let mid = blocks.len() / 2;
        let (front, back) = blocks.split_at(mid);
        let mut back_prims = Bits::new(self.prims.len);
        let (nodes, tri_slot) = (self.nodes, &self.plan.tri_slot[..]);
        let mut first = TriChecks {
            nodes,
            tri_slot,
            prims: &mut self.prims,
            lanes: 0,
        };
        let mut second = TriChecks {
            nodes,
            tri_slot,
            prims: &mut back_prims,
            lanes: 0,
        };
        let (a, b) = rayon::join(|| first.run(0, front), || second.run(mid, back));
        let lanes = first.lanes + second.lanes;
        let apart = (self.prims.words.iter())
            .zip(&back_prims.words)
            .all(|(x, y)| x & y == 0);
        if a.is_ok() && b.is_ok() && apart {
            for (x, y) in self.prims.words.iter_mut().zip(&back_prims.words) {
                *x |= y;
            }
            self.lanes += lanes;
            return Ok(());
        }
        // Nothing but triangle blocks has been marked yet: start again, on one thread.
        self.prims = Bits::new(self.prims.len);
        self.tris(0, blocks)
    }

    /// The mixed leaves and every block they name, then that every block and mixed leaf is
    /// in a leaf and the distinct lanes add up to the primitive count.
    pub fn finish(mut self, blocks: &[TriBlock], shapes: &Shapes) -> Result<(), LoadError> {
        for (li, leaf) in shapes.leaves.iter().enumerate() {
            let slot = self.plan.mixed_slot[li];
            if slot == UNNAMED {
                return Err(LoadError::InvalidTree(format!(
                    "mixed leaf {li} is in no leaf"
                )));
            }
            let (node, k) = slot_of::<W>(slot);
            let bv = self.nodes[node].child_box(k);
            self.mixed(li, leaf, slot, &bv, blocks, shapes)
                .map_err(|reason| bad_node(node, format!("slot {k} {reason}")))?;
        }
        for (what, v) in [
            (
                "triangle block",
                self.plan.tri_slot.iter().position(|&s| s == UNNAMED),
            ),
            ("sphere block", self.spheres.iter().position(|s| !s)),
            ("cone block", self.cones.iter().position(|s| !s)),
        ] {
            if let Some(b) = v {
                return Err(LoadError::InvalidTree(format!("{what} {b} is in no leaf")));
            }
        }
        if self.lanes != self.prims.len {
            return Err(LoadError::InvalidTree(format!(
                "the blocks hold {} primitives, the header says {}",
                self.lanes, self.prims.len
            )));
        }
        Ok(())
    }

    /// A mixed leaf named by `slot`, of box `bv`: its three ranges ordered and in range, not
    /// all empty, each block named by no other leaf and sound.
    fn mixed(
        &mut self,
        li: usize,
        leaf: &MixedLeaf,
        slot: u64,
        bv: &Aabb,
        blocks: &[TriBlock],
        shapes: &Shapes,
    ) -> Result<(), String> {
        let tris = range(leaf.tris, blocks.len(), "triangle blocks")?;
        let sphere_range = range(leaf.spheres, shapes.spheres.len(), "sphere blocks")?;
        let cone_range = range(leaf.cones, shapes.cones.len(), "cone blocks")?;
        if tris.is_empty() && sphere_range.is_empty() && cone_range.is_empty() {
            return Err(format!("names mixed leaf {li}, which holds no blocks"));
        }
        for bi in tris {
            let named = &mut self.plan.tri_slot[bi];
            if *named != UNNAMED {
                return Err(format!(
                    "names triangle block {bi}, which another leaf names"
                ));
            }
            *named = slot;
            self.lanes += check_tri(bi, &blocks[bi], &LeafBox::of(bv), &mut self.prims)?;
        }
        for bi in sphere_range {
            let b = &shapes.spheres[bi];
            mark(&mut self.spheres, bi, "sphere block")?;
            for lane in 0..WIDTH {
                let s = b.sphere(lane);
                let sound = s.center.is_finite() && s.radius.is_finite() && s.radius >= 0.0;
                if !(sound && bv.contains_box(&s.bounds())) {
                    return Err(format!(
                        "sphere block {bi} lane {lane} is not finite or lies outside the leaf's box"
                    ));
                }
            }
            self.lanes += lanes(&b.prim, |l| same_sphere(b, l), &mut self.prims)
                .map_err(|e| format!("sphere block {bi}: {e}"))?;
        }
        for bi in cone_range {
            let b = &shapes.cones[bi];
            mark(&mut self.cones, bi, "cone block")?;
            for (lane, c) in b.cones.iter().enumerate() {
                let finite = c.base.is_finite() && c.apex.is_finite();
                let radii = [c.base_radius, c.apex_radius];
                let sound = finite && radii.iter().all(|r| r.is_finite() && *r >= 0.0);
                if !(sound && bv.contains_box(&c.bounds())) {
                    return Err(format!(
                        "cone block {bi} lane {lane} is not finite or lies outside the leaf's box"
                    ));
                }
            }
            self.lanes += lanes(&b.prim, |l| same_cone(b, l), &mut self.prims)
                .map_err(|e| format!("cone block {bi}: {e}"))?;
        }
        Ok(())
    }
}

/// The triangle blocks' checks, over a run of blocks, marking the primitives in `prims`.
struct TriChecks<'a, const W: usize> {
    nodes: &'a [WideNode<W>],
    tri_slot: &'a [u64],
    prims: &'a mut Bits,
    /// Distinct lanes seen.
    lanes: usize,
}

impl<const W: usize> TriChecks<'_, W> {
    /// Blocks `first..first + blocks.len()`.
    fn run(&mut self, first: usize, blocks: &[TriBlock]) -> Result<(), LoadError> {
        // The slot's box, kept while consecutive blocks share their leaf (up to 16 do).
        let mut last = UNNAMED;
        let mut bv = LeafBox::of(&Aabb::EMPTY);
        for (j, b) in blocks.iter().enumerate() {
            let bi = first + j;
            // The nodes were read long before (the blocks lie between): ask for the box of
            // a block a little ahead, so that its misses overlap this block's checks. They
            // were half of this loop's time.
            if let Some(&ahead) = self.tri_slot.get(bi + PREFETCH_AHEAD) {
                if ahead != UNNAMED {
                    let (node, _) = slot_of::<W>(ahead);
                    prefetch(&self.nodes[node].bounds);
                }
            }
            // Likewise the primitives' bits a block ahead will mark: the blocks name
            // primitives in no order, and the stream of blocks through the cache evicts the
            // bit set (a third of `lanes`' time was that load).
            if let Some(ahead) = blocks.get(j + PRIMS_AHEAD) {
                for &p in &ahead.prim {
                    if let Some(w) = self.prims.words.get(p as usize / 64) {
                        prefetch(w);
                    }
                }
            }
            let slot = self.tri_slot[bi];
            if slot == UNNAMED {
                continue;
            }
            let (node, k) = slot_of::<W>(slot);
            if slot != last {
                bv = LeafBox::of(&self.nodes[node].child_box(k));
                last = slot;
            }
            self.lanes += check_tri(bi, b, &bv, self.prims)
                .map_err(|reason| bad_node(node, format!("slot {k} {reason}")))?;
        }
        Ok(())
    }
}

/// One triangle block under a slot of box `bv`: sound, its primitives marked in `prims`. The
/// number of its distinct lanes.
#[inline(always)]
fn check_tri(bi: usize, b: &TriBlock, bv: &LeafBox, prims: &mut Bits) -> Result<usize, String> {
    check_tri_block(b, bv).map_err(|e| format!("triangle block {bi}: {e}"))?;
    lanes(&b.prim, |l| same_tri(b, l), prims).map_err(|e| format!("triangle block {bi}: {e}"))
}

/// A set of `len` indices, a bit each.
struct Bits {
    words: Vec<u64>,
    len: usize,
}

impl Bits {
    fn new(len: usize) -> Self {
        Self {
            words: vec![0; len.div_ceil(64)],
            len,
        }
    }

    /// Adds `i`, which must be in range and not in the set yet.
    #[inline(always)]
    fn mark(&mut self, i: usize) -> Result<(), String> {
        if i >= self.len {
            return Err(format!("names primitive {i} of {}", self.len));
        }
        let (word, bit) = (&mut self.words[i / 64], 1u64 << (i % 64));
        if *word & bit != 0 {
            return Err(format!("names primitive {i}, which another leaf names"));
        }
        *word |= bit;
        Ok(())
    }
}

fn mark(seen: &mut [bool], i: usize, what: &str) -> Result<(), String> {
    match seen.get_mut(i) {
        None => Err(format!("names {what} {i} of {}", seen.len())),
        Some(s) if *s => Err(format!("names {what} {i}, which another leaf names")),
        Some(s) => {
            *s = true;
            Ok(())
        }
    }
}

/// A `[start, end)` range of an array of `len`, as the traversal reads it unchecked.
fn range(r: [u32; 2], len: usize, what: &str) -> Result<std::ops::Range<usize>, String> {
    let (a, b) = (r[0] as usize, r[1] as usize);
    if a > b || b > len {
        return Err(format!("names {what} {a}..{b} of {len}"));
    }
    Ok(a..b)
}

/// How far ahead [`BlockChecks::tris`] asks for a block's leaf box: about the blocks checked
/// in the time of one miss to memory.
const PREFETCH_AHEAD: usize = 16;

/// How far ahead [`BlockChecks::tris`] asks for the bits of a block's primitives.
const PRIMS_AHEAD: usize = 4;

/// Asks for the cache lines of `x` (nothing where the platform has no hint).
#[inline(always)]
fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let p = (x as *const T).cast::<i8>();
        for line in (0..std::mem::size_of::<T>()).step_by(64) {
            // SAFETY: a prefetch is a hint: it reads nothing architecturally and cannot
            // fault; `line` stays inside `x` anyway.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(line)) }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

/// A leaf's box as a block's rows are compared with it: each axis's bounds in all four lanes.
#[derive(Clone, Copy)]
struct LeafBox {
    lo: [Vec4; 3],
    hi: [Vec4; 3],
}

impl LeafBox {
    #[inline(always)]
    fn of(bv: &Aabb) -> Self {
        Self {
            lo: std::array::from_fn(|a| Vec4::splat(bv.min[a])),
            hi: std::array::from_fn(|a| Vec4::splat(bv.max[a])),
        }
    }
}

/// A triangle block's coordinates: every one of every lane (padding lanes included) finite
/// and inside the box, in one branch-free sweep of the rows, four lanes at a time (NaN fails
/// every comparison).
fn check_tri_block(b: &TriBlock, bv: &LeafBox) -> Result<(), String> {
    let mut inside = BVec4A::splat(true);
    for vertex in &b.v {
        for (axis, row) in vertex.iter().enumerate() {
            let x = Vec4::from_array(*row);
            inside &= x.cmpge(bv.lo[axis]) & x.cmple(bv.hi[axis]) & x.abs().cmplt(Vec4::INFINITY);
        }
    }
    if inside.all() {
        Ok(())
    } else {
        Err("a vertex is not finite or lies outside the leaf's box".into())
    }
}

fn same_tri(b: &TriBlock, lane: usize) -> bool {
    b.v.iter()
        .flatten()
        .all(|row| row[lane].to_bits() == row[0].to_bits())
}

fn same_sphere(b: &SphereBlock, lane: usize) -> bool {
    b.center
        .iter()
        .all(|row| row[lane].to_bits() == row[0].to_bits())
        && b.radius[lane].to_bits() == b.radius[0].to_bits()
}

fn same_cone(b: &ConeBlock, lane: usize) -> bool {
    let bits = |c: &crate::geometry::Cone| super::cone_floats(c).map(f32::to_bits);
    bits(&b.cones[lane]) == bits(&b.cones[0])
}

/// A block's primitive indices: each distinct lane's index in range and in no other lane of
/// the tree (marked in `seen`), each padding lane (lane 0's index repeated) equal to lane 0
/// (`same`). The number of distinct lanes.
fn lanes(
    prim: &[u32; WIDTH],
    same: impl Fn(usize) -> bool,
    seen: &mut Bits,
) -> Result<usize, String> {
    let mut distinct = 0;
    for (lane, &p) in prim.iter().enumerate() {
        if lane > 0 && p == prim[0] {
            if !same(lane) {
                return Err(format!(
                    "lane {lane} repeats primitive {p} with other values"
                ));
            }
            continue;
        }
        seen.mark(p as usize)
            .map_err(|e| format!("lane {lane} {e}"))?;
        distinct += 1;
    }
    Ok(distinct)
}
