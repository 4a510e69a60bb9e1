//! The cost model: what each timestep would take and spend on the real chip
//! (docs/timing-model.md). Loihi is self-timed, so time is modelled in
//! picoseconds per operation; one "cycle" in chipemu's output is 1 ps of
//! modelled chip time. Energy is in femtojoules. Both are integers, so
//! totals are exact and the model is linear in every count.
//!
//! Per core, the spiking phase costs Σ count × time (synaptic ops, delayed
//! synapses, active and inactive update slots, spike messages, hops); the
//! phase lasts as long as the slowest core. Management (SNIPs, channels)
//! runs on the Lakemont core after it, then the barrier. Energy is Σ count ×
//! energy plus static power × chips × step latency.

use serde::Serialize;

use crate::core::CoreCounts;
use crate::snip::MgmtCounts;
use crate::types::CoreAddr;

/// Time and energy of one operation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Cost {
    /// Picoseconds.
    pub ps: u64,
    /// Femtojoules.
    pub fj: u64,
}

const fn cost(ns: f64, pj: f64) -> Cost {
    // Rounded: 4.1 ns is 4099.999… ps in binary.
    Cost { ps: (ns * 1000.0 + 0.5) as u64, fj: (pj * 1000.0 + 0.5) as u64 }
}

/// The per-operation figures of one source.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CostTable {
    /// Name of the set.
    pub name: &'static str,
    /// One synaptic operation (a spike reaching one synapse).
    pub syn_op: Cost,
    /// Extra work of a delayed synapse (its input waits in a later slot).
    pub delayed_syn: Cost,
    /// An update slot whose compartment had work to do.
    pub update_active: Cost,
    /// An update slot with nothing to do.
    pub update_inactive: Cost,
    /// A spike message sent into the mesh (delivery within the tile).
    pub spike_msg: Cost,
    /// One tile hop east–west.
    pub hop_east_west: Cost,
    /// One tile hop north–south.
    pub hop_north_south: Cost,
    /// One chip-to-chip hop.
    pub chip_hop: Cost,
    /// Barrier over one tile, ps.
    pub barrier_1_tile_ps: u64,
    /// Barrier over a whole chip (32 tiles), ps.
    pub barrier_32_tiles_ps: u64,
    /// Barrier over 256 chips, ps.
    pub barrier_256_chips_ps: u64,
    /// Barrier over 768 chips, ps.
    pub barrier_768_chips_ps: u64,
    /// Static power per chip, fJ per ps (= mW).
    pub static_mw_per_chip: u64,
    /// One management-core (Lakemont) cycle.
    pub lmt_cycle: Cost,
    /// Lakemont cycles to enter and leave a SNIP.
    pub snip_run_cycles: u64,
    /// Lakemont cycles per SNIP API call (a register access across the mesh).
    pub api_call_cycles: u64,
    /// Lakemont cycles per channel message.
    pub channel_msg_cycles: u64,
    /// Lakemont cycles per 32-bit channel word.
    pub channel_word_cycles: u64,
}

/// Davies et al. 2018, Table 2 (pre-silicon, 0.75 V), with barrier times
/// from Davies 2018 (1–32 tiles) and Frady et al. 2020 (256 and 768 chips),
/// static power from Frady 2020 (spec §4). Entries marked (A) in
/// docs/timing-model.md are assumptions.
pub const DAVIES_2018: CostTable = CostTable {
    name: "davies2018",
    syn_op: cost(3.5, 23.6),
    delayed_syn: cost(0.5, 2.0), // (A): one extra accumulator access
    update_active: cost(8.4, 81.0),
    update_inactive: cost(5.3, 52.0),
    spike_msg: cost(2.1, 1.7),
    hop_east_west: cost(4.1, 3.0),
    hop_north_south: cost(6.5, 4.0),
    chip_hop: cost(100.0, 100.0), // (A): an off-chip link crossing
    barrier_1_tile_ps: 113_000,
    barrier_32_tiles_ps: 465_000,
    barrier_256_chips_ps: 14_300_000,
    barrier_768_chips_ps: 16_200_000,
    static_mw_per_chip: 104,
    lmt_cycle: cost(5.0, 10.0), // (A): Lakemont at 200 MHz, 2 mW active
    snip_run_cycles: 200,       // (A)
    api_call_cycles: 20,        // (A)
    channel_msg_cycles: 400,    // (A): 2 µs per message
    channel_word_cycles: 2,     // (A)
};

/// SANA-FE's calibrated Loihi values (`arch/loihi.yaml`, spec §4) where it
/// has them, Davies 2018 elsewhere. A spiking update is charged as an
/// active update plus SANA-FE's axon-out cost per message.
pub const SANA_FE: CostTable = CostTable {
    name: "sana-fe",
    syn_op: cost(4.0, 35.5),
    update_active: cost(9.7, 72.8),
    update_inactive: cost(6.0, 51.2),
    spike_msg: cost(7.6, 76.8),
    barrier_1_tile_ps: 299_000,
    barrier_32_tiles_ps: 299_000,
    ..DAVIES_2018
};

/// A core's modelled spiking phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct CoreTiming {
    /// Which core.
    pub core: CoreAddr,
    /// Synaptic operations (with delays), ps.
    pub synaptic_ps: u64,
    /// Compartment updates, ps.
    pub update_ps: u64,
    /// Spike messages and their hops, ps.
    pub routing_ps: u64,
    /// Synaptic energy, fJ.
    pub synaptic_fj: u64,
    /// Update energy, fJ.
    pub update_fj: u64,
    /// Routing energy, fJ.
    pub routing_fj: u64,
}

impl CoreTiming {
    /// The core's spiking phase, ps.
    pub fn total_ps(&self) -> u64 {
        self.synaptic_ps + self.update_ps + self.routing_ps
    }

    /// The core's dynamic energy, fJ.
    pub fn total_fj(&self) -> u64 {
        self.synaptic_fj + self.update_fj + self.routing_fj
    }

    /// Adds another step's figures for the same core.
    pub fn accumulate(&mut self, o: &CoreTiming) {
        self.synaptic_ps += o.synaptic_ps;
        self.update_ps += o.update_ps;
        self.routing_ps += o.routing_ps;
        self.synaptic_fj += o.synaptic_fj;
        self.update_fj += o.update_fj;
        self.routing_fj += o.routing_fj;
    }
}

/// One step's modelled time and energy.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct StepTiming {
    /// Spiking phase: the slowest core, ps.
    pub spiking_ps: u64,
    /// Learning phase, ps (no learning rules: 0).
    pub learning_ps: u64,
    /// Management phase (SNIPs and channels), ps.
    pub management_ps: u64,
    /// Barrier, ps.
    pub barrier_ps: u64,
    /// The step's latency, ps.
    pub latency_ps: u64,
    /// Synaptic energy over all cores, fJ.
    pub synaptic_fj: u64,
    /// Update energy, fJ.
    pub update_fj: u64,
    /// Routing energy, fJ.
    pub routing_fj: u64,
    /// Management energy, fJ.
    pub management_fj: u64,
    /// Static energy over the step, fJ.
    pub static_fj: u64,
    /// Everything, fJ.
    pub total_fj: u64,
    /// The slowest core.
    pub slowest_core: Option<CoreAddr>,
}

impl CostTable {
    /// The cost table named `name` (`davies2018` or `sana-fe`).
    pub fn named(name: &str) -> Option<&'static CostTable> {
        [&DAVIES_2018, &SANA_FE].into_iter().find(|t| t.name == name)
    }

    /// A core's spiking phase from its counts: linear in every count.
    pub fn core(&self, core: CoreAddr, c: &CoreCounts) -> CoreTiming {
        let n = |x: u32| x as u64;
        let inactive = n(c.update_slots) - n(c.active_updates).min(n(c.update_slots));
        let hops = [
            (n(c.hops_east_west), self.hop_east_west),
            (n(c.hops_north_south), self.hop_north_south),
            (n(c.chip_hops_east_west) + n(c.chip_hops_north_south), self.chip_hop),
            (n(c.msgs_out), self.spike_msg),
        ];
        CoreTiming {
            core,
            synaptic_ps: n(c.syn_ops) * self.syn_op.ps + n(c.delayed_syn_ops) * self.delayed_syn.ps,
            synaptic_fj: n(c.syn_ops) * self.syn_op.fj + n(c.delayed_syn_ops) * self.delayed_syn.fj,
            update_ps: n(c.active_updates) * self.update_active.ps + inactive * self.update_inactive.ps,
            update_fj: n(c.active_updates) * self.update_active.fj + inactive * self.update_inactive.fj,
            routing_ps: hops.iter().map(|(k, c)| k * c.ps).sum(),
            routing_fj: hops.iter().map(|(k, c)| k * c.fj).sum(),
        }
    }

    /// Management-core work, in Lakemont cycles.
    pub fn management_cycles(&self, m: &MgmtCounts) -> u64 {
        m.runs as u64 * self.snip_run_cycles
            + m.api_calls as u64 * self.api_call_cycles
            + m.channel_messages as u64 * self.channel_msg_cycles
            + m.channel_words as u64 * self.channel_word_cycles
    }

    /// The barrier over `tiles` tiles of one chip, or over `chips` chips:
    /// linear between the published points (an assumption between them).
    pub fn barrier_ps(&self, tiles: u64, chips: u64) -> u64 {
        let lerp = |x: u64, x0: u64, y0: u64, x1: u64, y1: u64| y0 + (y1 - y0) * (x.clamp(x0, x1) - x0) / (x1 - x0);
        match chips {
            0 | 1 => lerp(tiles.max(1), 1, self.barrier_1_tile_ps, 32, self.barrier_32_tiles_ps),
            2..=256 => lerp(chips, 1, self.barrier_32_tiles_ps, 256, self.barrier_256_chips_ps),
            _ => lerp(chips, 256, self.barrier_256_chips_ps, 768, self.barrier_768_chips_ps),
        }
    }

    /// A whole step: cores, management, barrier, static energy.
    pub fn step(
        &self,
        cores: impl Iterator<Item = (CoreAddr, CoreCounts)>,
        mgmt: &MgmtCounts,
        tiles: u64,
        chips: u64,
    ) -> StepTiming {
        let mut t = StepTiming::default();
        for (addr, c) in cores {
            let ct = self.core(addr, &c);
            if ct.total_ps() > t.spiking_ps || t.slowest_core.is_none() {
                t.spiking_ps = ct.total_ps().max(t.spiking_ps);
                t.slowest_core = Some(addr);
            }
            t.synaptic_fj += ct.synaptic_fj;
            t.update_fj += ct.update_fj;
            t.routing_fj += ct.routing_fj;
        }
        let lmt = self.management_cycles(mgmt);
        t.management_ps = lmt * self.lmt_cycle.ps;
        t.management_fj = lmt * self.lmt_cycle.fj;
        t.barrier_ps = self.barrier_ps(tiles, chips);
        t.latency_ps = t.spiking_ps + t.learning_ps + t.management_ps + t.barrier_ps;
        t.static_fj = self.static_mw_per_chip * chips.max(1) * t.latency_ps;
        t.total_fj = t.synaptic_fj + t.update_fj + t.routing_fj + t.management_fj + t.static_fj;
        t
    }
}

impl StepTiming {
    /// Adds another step's figures (for totals over a run; the latency adds,
    /// the slowest core is kept from the first).
    pub fn accumulate(&mut self, o: &StepTiming) {
        self.spiking_ps += o.spiking_ps;
        self.learning_ps += o.learning_ps;
        self.management_ps += o.management_ps;
        self.barrier_ps += o.barrier_ps;
        self.latency_ps += o.latency_ps;
        self.synaptic_fj += o.synaptic_fj;
        self.update_fj += o.update_fj;
        self.routing_fj += o.routing_fj;
        self.management_fj += o.management_fj;
        self.static_fj += o.static_fj;
        self.total_fj += o.total_fj;
        self.slowest_core = self.slowest_core.or(o.slowest_core);
    }
}
