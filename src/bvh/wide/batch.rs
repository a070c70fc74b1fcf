//! Batch queries: many rays in one call, traced as packets where they are coherent
//! (`packet.rs`) and one by one where they are not.
//!
//! [`WideBvh::closest_hits`] and [`WideBvh::any_hits`] give, ray by ray, exactly what
//! [`WideBvh::closest_hit`] and [`WideBvh::any_hit`] give — bit for bit — whatever the order
//! and mix of the rays. Consecutive rays are grouped by [`PACKET`]; a group is a packet when
//! its rays share their direction signs, the watertight test's axis permutation and whether
//! `t_min ≥ 0` (camera tiles and scanlines, shadow rays towards one light), else its rays are
//! traced alone. Packets need AVX2 (rays in the lanes of one register) and a tree of
//! triangles only ([`WideBvh::traces_packets`]); otherwise every batch is a loop over single
//! rays.

#[cfg(target_arch = "x86_64")]
use super::packet::{trace4, trace8, PacketQuery};
#[cfg(not(target_arch = "x86_64"))]
use super::traverse::Query as PacketQuery;
use super::traverse::{Any, Closest};
use super::{Nodes, WideBvh};
use crate::bvh::traverse::{Counter, NoCount};
use crate::geometry::{Hit, Ray};

/// Rays per packet: one per AVX2 lane.
pub const PACKET: usize = 8;

/// The fewest rays of a last, short group that are still traced as a packet.
pub const MIN_PACKET: usize = 4;

/// What a batch query did with its rays: how many went in packets, and how full the packets'
/// leaf tests were. Summed over calls with `+=`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PacketCounts {
    /// Packets traced.
    pub packets: u64,
    /// Rays traced in those packets.
    pub packet_rays: u64,
    /// Rays of the batch traced one by one (incoherent groups, short tails, invalid rays).
    pub single_rays: u64,
    /// Packet triangle tests, times [`PACKET`] lanes: the lane slots of the leaf tests.
    pub leaf_lane_slots: u64,
    /// Of those slots, the lanes active (their ray's box test led to the leaf).
    pub leaf_lanes_active: u64,
}

impl PacketCounts {
    /// Mean rays per packet (0 without packets).
    pub fn rays_per_packet(&self) -> f64 {
        ratio(self.packet_rays, self.packets)
    }

    /// The fraction of lanes active at leaf tests (0 without any).
    pub fn leaf_activity(&self) -> f64 {
        ratio(self.leaf_lanes_active, self.leaf_lane_slots)
    }

    /// The fraction of the batch's rays traced in packets (0 for no rays).
    pub fn packet_fraction(&self) -> f64 {
        ratio(self.packet_rays, self.packet_rays + self.single_rays)
    }
}

fn ratio(a: u64, b: u64) -> f64 {
    if b == 0 {
        0.0
    } else {
        a as f64 / b as f64
    }
}

impl std::ops::AddAssign for PacketCounts {
    fn add_assign(&mut self, o: Self) {
        self.packets += o.packets;
        self.packet_rays += o.packet_rays;
        self.single_rays += o.single_rays;
        self.leaf_lane_slots += o.leaf_lane_slots;
        self.leaf_lanes_active += o.leaf_lanes_active;
    }
}

impl WideBvh {
    /// Whether batches over this tree go in packets: on a CPU with AVX2, over a tree whose
    /// leaves hold triangles only. A tree with spheres or cones (mixed leaves,
    /// [`WideBvh::new`] over shapes) traces its batches ray by ray: the packet leaf test knows
    /// triangle blocks only, and a tree built for the fast leaf test
    /// ([`LeafTest::Fast`](super::LeafTest::Fast)) too: the packets run the watertight test.
    pub fn traces_packets(&self) -> bool {
        super::NodeWidth::eight_available()
            && self.shapes.leaves.is_empty()
            && self.leaf_test() == super::LeafTest::Watertight
    }

    /// The closest hit of every ray, into `out` (one entry per ray, in order): exactly what
    /// [`WideBvh::closest_hit`] gives each ray alone, bit for bit. Coherent runs of rays
    /// (camera tiles, scanlines) are traced as packets (see the [module documentation]
    /// (self)).
    ///
    /// Panics if `out` and `rays` differ in length.
    pub fn closest_hits(&self, rays: &[Ray], out: &mut [Option<Hit>]) {
        self.closest_hits_counted(rays, out, &mut NoCount, &mut PacketCounts::default());
    }

    /// Whether each ray hits anything within its range, into `out`: exactly what
    /// [`WideBvh::any_hit`] gives each ray alone.
    ///
    /// Panics if `out` and `rays` differ in length.
    pub fn any_hits(&self, rays: &[Ray], out: &mut [bool]) {
        self.any_hits_counted(rays, out, &mut NoCount, &mut PacketCounts::default());
    }

    /// [`WideBvh::closest_hits`], counting into `counter` (a packet's node test counts one
    /// box test per child and active lane, its triangle test one per triangle and active
    /// lane) and adding what was traced how to `packets`.
    ///
    /// Panics if `out` and `rays` differ in length.
    pub fn closest_hits_counted<C: Counter>(
        &self,
        rays: &[Ray],
        out: &mut [Option<Hit>],
        counter: &mut C,
        packets: &mut PacketCounts,
    ) {
        assert_eq!(rays.len(), out.len(), "closest_hits: one output per ray");
        self.batch::<Closest, C>(rays, out, counter, packets, Self::closest_hit_counted);
    }

    /// [`WideBvh::any_hits`], counting as [`WideBvh::closest_hits_counted`] does.
    ///
    /// Panics if `out` and `rays` differ in length.
    pub fn any_hits_counted<C: Counter>(
        &self,
        rays: &[Ray],
        out: &mut [bool],
        counter: &mut C,
        packets: &mut PacketCounts,
    ) {
        assert_eq!(rays.len(), out.len(), "any_hits: one output per ray");
        self.batch::<Any, C>(rays, out, counter, packets, Self::any_hit_counted);
    }

    /// `Q` for every ray of a batch (as long as `out`): as packets where the tree and the CPU
    /// allow them ([`WideBvh::traces_packets`]), else ray by ray through `alone` (the public
    /// single-ray query).
    fn batch<Q: PacketQuery, C: Counter>(
        &self,
        rays: &[Ray],
        out: &mut [Q::Answer],
        counter: &mut C,
        packets: &mut PacketCounts,
        alone: impl Fn(&Self, &Ray, &mut C) -> Q::Answer,
    ) {
        if self.prims == 0 || !self.traces_packets() {
            packets.single_rays += rays.len() as u64;
            for (r, o) in rays.iter().zip(out) {
                *o = alone(self, r, counter);
            }
            return;
        }
        // A ray alone takes the public single-ray query (the 8-wide kernel of `ray8/` where it
        // applies), so an incoherent group costs what its rays cost alone.
        let single = |r: &Ray, c: &mut C| alone(self, r, c);
        let (c, stats) = (counter, packets);
        match &self.nodes {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: AVX2 was detected just above.
            Nodes::Four(n) => unsafe { trace4::<Q, C>(&self.tree(n), rays, out, c, stats, single) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above (8-wide nodes also exist only where AVX2 was detected).
            Nodes::Eight(n) => unsafe {
                trace8::<Q, C>(&self.tree(n), rays, out, c, stats, single)
            },
            #[cfg(not(target_arch = "x86_64"))]
            _ => unreachable!("packets are traced on x86_64 only"),
        }
    }
}
