//! Per-ray counters, compiled away when not asked for.

use std::ops::AddAssign;

/// What a traversal reports as it goes. [`NoCount`] is zero-sized with empty inlined methods,
/// so a traversal monomorphised with it carries no counting code at all.
pub trait Counter {
    /// Whether this counter counts anything. Traversals test it before computing what they
    /// would count (a wide node's occupied slots, a block's distinct lanes), so that
    /// [`NoCount`] leaves no such work in the hot loop even where the compiler cannot prove
    /// it dead.
    const ENABLED: bool = true;
    /// A ray–BV test was made.
    fn bv_test(&mut self);
    /// A ray–BV test succeeded.
    fn bv_hit(&mut self);
    /// A ray–primitive test was made.
    fn prim_test(&mut self);
    /// A node was taken from the stack or queue to be processed.
    fn node_visit(&mut self);
    /// `n` ray–BV tests were made at once (a wide node's occupied child slots).
    #[inline(always)]
    fn add_bv_tests(&mut self, n: u64) {
        (0..n).for_each(|_| self.bv_test());
    }
    /// `n` ray–BV tests succeeded at once.
    #[inline(always)]
    fn add_bv_hits(&mut self, n: u64) {
        (0..n).for_each(|_| self.bv_hit());
    }
    /// `n` ray–primitive tests were made at once (the triangle lanes of a SIMD test).
    #[inline(always)]
    fn add_prim_tests(&mut self, n: u64) {
        (0..n).for_each(|_| self.prim_test());
    }
}

/// Counts nothing; costs nothing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NoCount;

impl Counter for NoCount {
    const ENABLED: bool = false;
    #[inline(always)]
    fn bv_test(&mut self) {}
    #[inline(always)]
    fn bv_hit(&mut self) {}
    #[inline(always)]
    fn prim_test(&mut self) {}
    #[inline(always)]
    fn node_visit(&mut self) {}
    #[inline(always)]
    fn add_bv_tests(&mut self, _: u64) {}
    #[inline(always)]
    fn add_bv_hits(&mut self, _: u64) {}
    #[inline(always)]
    fn add_prim_tests(&mut self, _: u64) {}
}

/// The lecture's quantities per ray (or summed over many rays): `n` = `bv_tests`,
/// `m` = `bv_hits`, and the primitive tests that `l` is paid for.
///
/// ```
/// use bvhrender::bvh::traverse::{Counter, Counts};
/// let mut c = Counts::default();
/// c.bv_test();
/// c.bv_hit();
/// assert_eq!((c.bv_tests, c.bv_hits, c.prim_tests), (1, 1, 0));
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counts {
    /// Ray–BV tests.
    pub bv_tests: u64,
    /// Successful ray–BV tests.
    pub bv_hits: u64,
    /// Ray–primitive tests.
    pub prim_tests: u64,
    /// Nodes taken from the stack or queue.
    pub nodes_visited: u64,
}

impl Counter for Counts {
    #[inline(always)]
    fn bv_test(&mut self) {
        self.bv_tests += 1;
    }
    #[inline(always)]
    fn bv_hit(&mut self) {
        self.bv_hits += 1;
    }
    #[inline(always)]
    fn prim_test(&mut self) {
        self.prim_tests += 1;
    }
    #[inline(always)]
    fn node_visit(&mut self) {
        self.nodes_visited += 1;
    }
    #[inline(always)]
    fn add_bv_tests(&mut self, n: u64) {
        self.bv_tests += n;
    }
    #[inline(always)]
    fn add_bv_hits(&mut self, n: u64) {
        self.bv_hits += n;
    }
    #[inline(always)]
    fn add_prim_tests(&mut self, n: u64) {
        self.prim_tests += n;
    }
}

impl AddAssign for Counts {
    fn add_assign(&mut self, o: Self) {
        self.bv_tests += o.bv_tests;
        self.bv_hits += o.bv_hits;
        self.prim_tests += o.prim_tests;
        self.nodes_visited += o.nodes_visited;
    }
}
