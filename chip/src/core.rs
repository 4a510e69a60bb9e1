//! One neurocore: its frozen configuration (expanded from the image into
//! flat per-compartment arrays), its struct-of-arrays state, its dendritic
//! accumulators, and the two halves of the spiking phase: spike delivery
//! into the accumulators (§1 steps 1–2) and the compartment update (§1
//! steps 3–10, with the tree joins of §2).
//!
//! A spike that reaches a list of one synapse adds it into its core's
//! accumulators as soon as it is sent; a longer list is queued on its core,
//! which reads it and adds it in just before its next update, when its
//! accumulators are in cache anyway. Sums commute, so the order spikes
//! arrive in changes nothing.

use crate::arith::{bias_value, decay_trunc0, decay_trunc0_24, wrap_signed};
use crate::image::{CoreImage, Image};
use crate::mesh::Hops;
use crate::routing::{self, AccRegion, CoreRoutes, Route, Single, SynapseEntry, SynapseList, BLOCK};
use crate::spec::MAX_COMPARTMENTS;
use crate::spec::{DECAY_ONE, DECAY_U_OFFSET, DECAY_V_OFFSET, Q_BITS, STACK_DEPTH, U_BITS, VTH_SHIFT};
use crate::table::Table;
use crate::tree::{join, JoinOp, StackEntry, StackIn, StackOut, ThresholdBehavior};
use crate::types::CoreAddr;
use std::collections::HashMap;
use std::sync::Arc;

/// Tree fields of one compartment, unpacked from its profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
struct TreeCfg {
    join: JoinOp,
    pops: u8,
    push: StackOut,
    threshold: ThresholdBehavior,
}

/// The dynamics one (compartment profile, threshold profile) pair gives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Dynamics {
    /// Current multiplier out of 4096: 4096 − (decayU + 1).
    r_u: i32,
    /// Voltage multiplier out of 4096: 4096 − decayV.
    r_v: i32,
    /// Threshold vthMant · 2^6.
    vth: i32,
    refract: u8,
    tree: TreeCfg,
}

/// The arrays [`plain_kernel`] reads and writes, all of one core's length.
struct Lanes<'a> {
    q: &'a mut [i32],
    u: &'a mut [i32],
    v: &'a mut [i32],
    refractory: &'a mut [u8],
    spiked: &'a mut [u8],
    bias: &'a [i32],
    r_u: &'a [i32],
    r_v: &'a [i32],
    vth: &'a [i32],
    refract: &'a [u8],
}

/// §1 steps 3–10 for compartments outside trees, written without branches
/// so that it vectorizes; built for AVX2 and SSE4.1 and picked at run time.
/// Returns the wrap/clip counts (q0, u, u2, v high, v low) and the number of
/// active updates.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512bw+avx512vl+avx2+bmi2", "x86_64+avx2", "x86_64+sse4.1"))]
#[allow(clippy::needless_range_loop)] // parallel arrays, all indexed by cx
fn plain_kernel(l: Lanes<'_>, vmin: i32, vmax: i32) -> [u32; 6] {
    let n = l.q.len();
    let (u, v, refractory, spiked) = (&mut l.u[..n], &mut l.v[..n], &mut l.refractory[..n], &mut l.spiked[..n]);
    let (bias, r_u, r_v, vth, refract) = (&l.bias[..n], &l.r_u[..n], &l.r_v[..n], &l.vth[..n], &l.refract[..n]);
    // Wraps and active updates are counted by their complements (values
    // that stayed, compartments with nothing to do): a compare's mask then
    // adds in one instruction, where `!=` took two and more registers.
    let (mut q_same, mut u_same, mut u2_same, mut hi, mut lo, mut idle) = (0u32, 0u32, 0u32, 0u32, 0u32, 0u32);
    for cx in 0..n {
        // Step 3: this step's input, wrapped to 22 bits; the slot is reused.
        let q_raw = l.q[cx];
        l.q[cx] = 0;
        // Work to do (the timing model's "active" update).
        idle += u32::from((q_raw | u[cx] | v[cx] | bias[cx] | i32::from(refractory[cx])) == 0);
        let q0 = wrap_signed(q_raw, Q_BITS);
        // Step 4: current decays toward zero, then takes the input.
        let u_raw = decay_trunc0_24(u[cx], r_u[cx]) + q0;
        let un = wrap_signed(u_raw, U_BITS);
        u[cx] = un;
        // Step 5: bias.
        let u2_raw = un + bias[cx];
        let u2 = wrap_signed(u2_raw, U_BITS);
        // Steps 6–8: voltage decay, integration, clip, refractory hold.
        // The selects below are written as masks: as `if`s, LLVM turns them
        // into masked loads and stores, which are microcoded and slow on AMD.
        let v_raw = decay_trunc0_24(v[cx], r_v[cx]) + u2;
        let (refr, refr_new) = (i32::from(refractory[cx]), i32::from(refract[cx]));
        let holding = -i32::from(refr > 0);
        let vn = v_raw.max(vmin).min(vmax) & !holding;
        // Steps 9–10: strict threshold, reset, refractory counter.
        let spike = vn > vth[cx];
        let fired = -i32::from(spike);
        v[cx] = vn & !fired;
        refractory[cx] = (((refr_new & fired) | (refr & !fired)).max(1) - 1) as u8;
        spiked[cx] = u8::from(spike);
        q_same += u32::from(q0 == q_raw);
        u_same += u32::from(un == u_raw);
        u2_same += u32::from(u2 == u2_raw);
        hi += u32::from(v_raw > vmax);
        lo += u32::from(v_raw < vmin);
    }
    let n = n as u32;
    [n - q_same, n - u_same, n - u2_same, hi, lo, n - idle]
}

/// Bit k set when `flags[k]` is (up to 64 flags, each 0 or 1). Eight flags
/// read as one little-endian word and multiplied by `GATHER` land in the
/// product's top byte as bits 0–7: flag k's term reaches bit 56 + k, and
/// every cross term lands on its own bit below 56 or above 63, so no carry
/// disturbs them.
#[inline(always)]
fn spike_bits(flags: &[u8]) -> u64 {
    const GATHER: u64 = 0x0102_0408_1020_4080;
    let mut chunks = flags.chunks_exact(8);
    let mut bits = 0;
    for (k, c) in (&mut chunks).enumerate() {
        let word = u64::from_le_bytes(c.try_into().expect("8 bytes"));
        bits |= (word.wrapping_mul(GATHER) >> 56) << (8 * k);
    }
    let done = flags.len() - chunks.remainder().len();
    for (k, &f) in chunks.remainder().iter().enumerate() {
        bits |= u64::from(f) << (done + k);
    }
    bits
}

/// The dendritic stack of one core during one update (depth checked at load
/// time by `tree::check_stack_discipline`).
struct Stack {
    entries: [StackEntry; STACK_DEPTH],
    len: usize,
}

/// §1 steps 3–10 with the tree joins of §2 for a run of compartments in
/// trees, sequentially in index order. Same arithmetic as [`plain_kernel`]
/// plus the join at step 5, the threshold behaviours and the stack pushes.
#[allow(clippy::needless_range_loop)] // parallel arrays, all indexed by cx
fn tree_run(l: Lanes<'_>, kinds: &[u8], cfg: &CoreConfig, stack: &mut Stack) -> [u32; 6] {
    let n = l.q.len();
    // Every lane re-sliced to n, so that indexing by cx needs no bounds checks.
    let (q, us, vs, refractory, spiked) =
        (&mut l.q[..n], &mut l.u[..n], &mut l.v[..n], &mut l.refractory[..n], &mut l.spiked[..n]);
    let (bias, kinds) = (&l.bias[..n], &kinds[..n]);
    let (vmin, vmax) = (cfg.vmin, cfg.vmax);
    let mut w = [0u32; 6];
    for cx in 0..n {
        let d = &cfg.dynamics[kinds[cx] as usize];
        let q_raw = q[cx];
        q[cx] = 0;
        w[5] += u32::from((q_raw | us[cx] | vs[cx] | bias[cx] | i32::from(refractory[cx])) != 0);
        let q0 = wrap_signed(q_raw, Q_BITS);
        let u_raw = decay_trunc0(us[cx], d.r_u) + q0;
        let u = wrap_signed(u_raw, U_BITS);
        us[cx] = u;
        // Step 5: bias, then the join of the popped child values (§2).
        let mut u2_raw = u + bias[cx];
        let tree = d.tree;
        if tree.pops > 0 {
            stack.len -= tree.pops as usize;
            u2_raw = join(tree.join, u2_raw, &stack.entries[stack.len..stack.len + tree.pops as usize]);
        }
        let u2 = wrap_signed(u2_raw, U_BITS);
        let v_raw = decay_trunc0(vs[cx], d.r_v) + u2;
        let mut refr = i32::from(refractory[cx]);
        let mut v = if refr > 0 { 0 } else { v_raw.max(vmin).min(vmax) };
        let cond = v > d.vth;
        let mut spike = false;
        // What the parent sees: v before any reset (saturated if so configured).
        let pushed_v = match tree.threshold {
            ThresholdBehavior::SpikeAndReset => {
                let pre = v;
                if cond {
                    spike = true;
                    v = 0;
                    refr = d.refract as i32;
                }
                pre
            }
            ThresholdBehavior::NoSpikePassCond => v,
            ThresholdBehavior::NoSpikePassCondSaturate => {
                if cond {
                    v = d.vth;
                }
                v
            }
        };
        if tree.push != StackOut::Skip {
            let value = if tree.push == StackOut::PushU { u } else { pushed_v };
            stack.entries[stack.len] = StackEntry { value, cond };
            stack.len += 1;
        }
        vs[cx] = v;
        refractory[cx] = (refr - 1).max(0) as u8;
        spiked[cx] = u8::from(spike);
        w[0] += u32::from(q0 != q_raw);
        w[1] += u32::from(u != u_raw);
        w[2] += u32::from(u2 != u2_raw);
        w[3] += u32::from(v_raw > vmax);
        w[4] += u32::from(v_raw < vmin);
    }
    w
}

/// Per-compartment copies of [`Dynamics`] fields (struct of arrays).
#[derive(Debug, Clone, Default)]
pub struct PlainDynamics {
    r_u: Vec<i32>,
    r_v: Vec<i32>,
    vth: Vec<i32>,
    refract: Vec<u8>,
}

/// A run of compartments `start..end`, in a tree or not. Its kernel reads
/// the dynamics spelled out per compartment (no gathers, so it vectorizes)
/// from `src[offset..]`: a run whose compartments all share one dynamics
/// reads a buffer shared by every core that uses it, which keeps a large
/// chip's working set in cache; a mixed run reads the core's own copy.
#[derive(Debug, Clone)]
struct Run {
    start: usize,
    end: usize,
    in_tree: bool,
    src: Arc<PlainDynamics>,
    offset: usize,
}

/// Shared per-compartment dynamics buffers, one per distinct [`Dynamics`],
/// built once per chip while its cores load.
pub type SharedDynamics = HashMap<Dynamics, Arc<PlainDynamics>>;

/// A core's configuration, frozen at load time.
#[derive(Debug, Clone)]
pub struct CoreConfig {
    /// Where the core is.
    pub addr: CoreAddr,
    /// Compartments in use.
    pub n_cx: usize,
    /// Per compartment, its index into `dynamics` (one byte keeps the
    /// streamed state small; see `chipemu bench`).
    kind: Vec<u8>,
    /// Distinct (compartment profile, threshold profile) pairs in use.
    dynamics: Vec<Dynamics>,
    /// Maximal runs of compartments outside trees and in trees, in index
    /// order, each with the per-compartment dynamics its kernel reads.
    runs: Vec<Run>,
    vmin: i32,
    vmax: i32,
    /// Where the core's input axons' synapses are, and where its spikes go.
    pub routes: CoreRoutes,
}

/// Every core's frozen configuration, and the synapse store their routes
/// point into.
#[derive(Debug, Clone)]
pub struct Board {
    /// The cores, in image order.
    pub cores: Vec<CoreConfig>,
    /// Every input axon's synapses (see `routing`).
    pub synapses: Table<SynapseEntry>,
    /// Every core's routes, in send order (see `routing`).
    pub routes: Table<Route>,
    /// Per core, where its accumulators are in the flat space.
    pub regions: Vec<AccRegion>,
    /// Per block of the flat space, its core.
    pub block_core: Vec<u32>,
}

impl Board {
    /// Bytes of configuration: per-compartment tables, routes, and each
    /// dynamics buffer once, however many cores share it.
    pub fn config_bytes(&self) -> usize {
        use std::mem::size_of;
        let mut seen = std::collections::HashSet::new();
        let mut bytes = 0;
        for c in &self.cores {
            bytes += size_of::<CoreConfig>()
                + c.kind.capacity()
                + c.dynamics.capacity() * size_of::<Dynamics>()
                + c.runs.capacity() * size_of::<Run>()
                + c.routes.bytes();
            for r in &c.runs {
                if seen.insert(Arc::as_ptr(&r.src)) {
                    bytes += r.src.r_u.capacity() * 4 * 4;
                }
            }
        }
        bytes + self.routes.bytes() + self.regions.capacity() * size_of::<AccRegion>() + self.block_core.capacity() * 4
    }

    /// Bytes of the synapse store.
    pub fn synapse_bytes(&self) -> usize {
        self.synapses.bytes()
    }

    /// Expands a validated image whose accumulators are laid out as
    /// `regions` ([`routing::layout`]).
    pub fn new(image: &Image, regions: Vec<AccRegion>, core_index: impl Fn(CoreAddr) -> u32) -> Self {
        let routing = routing::build(image, regions, core_index);
        let mut shared = SharedDynamics::new();
        let cores = image.cores.iter().zip(routing.cores).map(|(c, r)| CoreConfig::new(c, r, &mut shared)).collect();
        Board {
            cores,
            synapses: routing.store.into(),
            routes: routing.routes.into(),
            regions: routing.regions,
            block_core: routing.block_core,
        }
    }
}

/// Counts of what one core did in one timestep (input to the timing model).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CoreCounts {
    /// Spikes that arrived at input axons.
    pub axons_in: u32,
    /// Synapses those spikes reached (synaptic operations).
    pub syn_ops: u32,
    /// Of those, synapses with a delay (their input waits in a later slot).
    pub delayed_syn_ops: u32,
    /// Compartments updated.
    pub cx_updates: u32,
    /// Update slots: the core updates in groups of 4 (spec §1, numUpdates).
    pub update_slots: u32,
    /// Compartments whose update had work to do: input, nonzero u or v,
    /// a bias or a refractory count.
    pub active_updates: u32,
    /// Compartments that spiked.
    pub spikes: u32,
    /// Spike messages sent through output axons.
    pub msgs_out: u32,
    /// Tile-to-tile hops east–west those messages travel.
    pub hops_east_west: u32,
    /// Tile-to-tile hops north–south.
    pub hops_north_south: u32,
    /// Chip-to-chip hops east–west.
    pub chip_hops_east_west: u32,
    /// Chip-to-chip hops north–south.
    pub chip_hops_north_south: u32,
}

/// Wrap and clip events, per site (spec: overflow is behaviour, not an error).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct OverflowLog {
    /// q0 wrapped to 22 bits (§1 step 3).
    pub q_wraps: u64,
    /// u wrapped to 24 bits (§1 step 4).
    pub u_wraps: u64,
    /// u + bias (+ join) wrapped to 24 bits (§1 step 5).
    pub u2_wraps: u64,
    /// v clipped at vmax (§1 step 7).
    pub v_clips_high: u64,
    /// v clipped at vmin (§1 step 7).
    pub v_clips_low: u64,
}

impl OverflowLog {
    /// Adds another log's counts to this one.
    pub fn add(&mut self, o: &OverflowLog) {
        self.q_wraps += o.q_wraps;
        self.u_wraps += o.u_wraps;
        self.u2_wraps += o.u2_wraps;
        self.v_clips_high += o.v_clips_high;
        self.v_clips_low += o.v_clips_low;
    }
}

/// One shard's dendritic accumulators (§1 steps 1–2): the part of the
/// board's flat accumulator space that its cores' regions cover (see
/// [`AccRegion`]), and per block of it the singles added in since its
/// core last updated. A single synapse is added in when its spike is sent
/// (`add_single`), at an entry its route holds, so sending reads nothing
/// but the route; only its counts wait here, by block, until the update.
#[derive(Debug, Clone, Default)]
pub struct Accumulators {
    /// First entry of the flat space held.
    start: u32,
    q: Vec<i32>,
    /// Per block: singles (low 32 bits) and delayed singles (high 32 bits).
    counts: Vec<u64>,
}

impl Accumulators {
    /// Zero accumulators for `regions`, consecutive cores' regions.
    pub fn new(regions: &[AccRegion]) -> Self {
        let start = regions.first().map_or(0, |r| r.base);
        let len = regions.iter().map(AccRegion::len).sum::<usize>();
        let q = vec![0; len];
        Accumulators { start, q, counts: vec![0; len / BLOCK as usize] }
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        std::mem::size_of::<Self>() + self.q.capacity() * 4 + self.counts.capacity() * 8
    }

    /// Adds `s` in for input of step `step`, if its core is one of these;
    /// says whether it was. Every spike reaches its core after the core's
    /// update of the step before `step`, so the slot is free.
    #[inline(always)]
    pub fn add_single(&mut self, s: Single, step: u32) -> bool {
        let local = s.at().wrapping_sub(self.start) as usize;
        if local >= self.q.len() {
            return false;
        }
        let block = &mut self.counts[local / BLOCK as usize];
        // A core's later slots follow its slot 0 inside its region. A core
        // of one slot has no delays: most cores, so they skip the slot's
        // arithmetic.
        let at = if s.ringed() {
            *block += 1 | u64::from(s.delay() != 0) << 32;
            local + s.slot_offset(step)
        } else {
            *block += 1;
            local
        };
        let q = &mut self.q[at];
        *q = q.wrapping_add(s.weight());
        true
    }

    /// Appends `other`, the accumulators of the cores right after these.
    pub fn append(&mut self, mut other: Accumulators) {
        if self.q.is_empty() {
            *self = other;
            return;
        }
        self.q.append(&mut other.q);
        self.counts.append(&mut other.counts);
    }

    /// Splits off the accumulators from `region`'s core on.
    pub fn split_off(&mut self, region: &AccRegion) -> Accumulators {
        let at = (region.base - self.start) as usize;
        Accumulators { start: region.base, q: self.q.split_off(at), counts: self.counts.split_off(at / BLOCK as usize) }
    }
}

/// The synapse lists spikes reached for one step, waiting to be added in,
/// as where they are in the store (read once, when they are added in,
/// rather than copied here first).
type Queued = Vec<SynapseList>;

/// A core's share of its shard's [`Accumulators`]: where its region is,
/// and the synapse lists queued for the next two steps.
#[derive(Debug, Clone)]
pub struct Dendrites {
    region: AccRegion,
    /// Indexed by step parity: input for step s waits in `queued[s & 1]`.
    queued: [Queued; 2],
}

impl Dendrites {
    /// Bytes held (the queues at their current capacity).
    pub fn bytes(&self) -> usize {
        std::mem::size_of::<Self>()
            + self.queued.iter().map(|q| q.capacity() * std::mem::size_of::<SynapseList>()).sum::<usize>()
    }

    /// Where the core's accumulators are.
    pub fn region(&self) -> &AccRegion {
        &self.region
    }

    /// Empty queues for the core whose accumulators are `region`.
    pub fn new(region: AccRegion) -> Self {
        Dendrites { region, queued: Default::default() }
    }

    /// A spike reaches the input axon whose synapses are `list` in step `s`.
    #[inline(always)]
    pub fn queue_list(&mut self, list: SynapseList, s: u32) {
        self.queued[s as usize & 1].push(list);
    }

    /// Starts fetching what [`Dendrites::deliver`] for step `t` will read
    /// first: this step's accumulators in `acc` (they left the cache while
    /// the other cores updated) and the first queued lists.
    pub fn prefetch(&self, acc: &Accumulators, t: u32, store: &[SynapseEntry]) {
        let row = self.row(acc, t);
        for line in acc.q[row].chunks(16) {
            crate::shard::prefetch(line.as_ptr());
        }
        for l in self.queued[t as usize & 1].iter().take(LIST_AHEAD) {
            l.prefetch(store);
        }
    }

    /// Where in `acc` the input of step `t` is.
    fn row(&self, acc: &Accumulators, t: u32) -> std::ops::Range<usize> {
        let r = &self.region;
        let start = r.span(acc.start).start + (t & (r.ring - 1)) as usize * r.stride as usize;
        start..start + r.n as usize
    }

    /// §1 step 2 for step `t`: every queued synapse adds into `acc`'s slot
    /// of step t + delay, and the singles added in already are counted.
    /// Returns (axons, synapses, delayed synapses).
    fn deliver(&mut self, acc: &mut Accumulators, t: u32, store: &[SynapseEntry]) -> (u32, u32, u32) {
        let (mut singles, mut delayed_singles) = (0u32, 0u32);
        for c in &mut acc.counts[self.region.blocks(acc.start)] {
            singles += *c as u32;
            delayed_singles += (*c >> 32) as u32;
            *c = 0;
        }
        let queued = &mut self.queued[t as usize & 1];
        let r = &self.region;
        let q = &mut acc.q[r.span(acc.start)];
        let (n, mask) = (r.stride as usize, r.ring as usize - 1);
        let mut delayed = 0u32;
        let synapses = if mask == 0 {
            // No delays on this core: one slot.
            let q = &mut q[..n];
            for_each(queued, store, |syn| {
                let q = &mut q[syn.target()];
                *q = q.wrapping_add(syn.weight());
            })
        } else {
            for_each(queued, store, |syn| {
                delayed += u32::from(syn.delay() != 0);
                let slot = (t as usize + syn.delay()) & mask;
                let q = &mut q[slot * n + syn.target()];
                *q = q.wrapping_add(syn.weight());
            })
        };
        let counts = (singles + queued.len() as u32, singles + synapses, delayed_singles + delayed);
        queued.clear();
        counts
    }
}

/// Calls `add` on every synapse of the `lists`, reading them from `store`
/// (each fetched a few lists ahead: they lie anywhere in it); returns how
/// many there were.
#[inline(always)]
fn for_each(lists: &[SynapseList], store: &[SynapseEntry], mut add: impl FnMut(SynapseEntry)) -> u32 {
    let mut synapses = 0;
    for (i, l) in lists.iter().enumerate() {
        if let Some(ahead) = lists.get(i + LIST_AHEAD) {
            ahead.prefetch(store);
        }
        let syns = l.synapses(store);
        synapses += syns.len() as u32;
        syns.iter().for_each(|&syn| add(syn));
    }
    synapses
}

/// How many lists on [`Dendrites::deliver`] fetches the next list.
const LIST_AHEAD: usize = 16;

/// A core's mutable state: struct of arrays, plus the scratch the step uses.
#[derive(Debug, Clone)]
pub struct CoreState {
    /// Synaptic current per compartment.
    pub u: Vec<i32>,
    /// Voltage per compartment.
    pub v: Vec<i32>,
    /// Refractory counter per compartment (at most 64, so one byte: the
    /// update streams less).
    pub refractory: Vec<u8>,
    /// Bias mantissa per compartment (writable between steps).
    pub bias_mant: Vec<i16>,
    /// Bias exponent per compartment.
    pub bias_exp: Vec<u8>,
    /// Spike counter per compartment; SNIPs read and clear it.
    pub spike_count: Vec<u32>,
    /// Compartments that spiked in the last step, in index order.
    pub fired: Vec<u16>,
    /// Wrap and clip events so far.
    pub overflow: OverflowLog,
    /// What the core did in the last step, but for the send side, which
    /// [`CoreState::counts`] adds from `fired` when asked.
    counts: CoreCounts,
    bias: Vec<i32>,
    /// Spikes from the host and the image's stimuli, delivered at the start
    /// of the next step.
    inbox: Vec<u16>,
    spiked: Vec<u8>,
}

impl CoreConfig {
    /// Expands a validated core image. `core_index` maps a core address to
    /// its index in the chip's list (every output axon's target exists).
    fn new(img: &CoreImage, routes: CoreRoutes, shared: &mut SharedDynamics) -> Self {
        let n_cx = img.compartments.len();
        let mut cfg = CoreConfig {
            addr: img.addr,
            n_cx,
            kind: Vec::with_capacity(n_cx),
            dynamics: Vec::new(),
            runs: Vec::new(),
            vmin: img.neg_vm_limit.vmin(),
            vmax: img.pos_vm_limit.vmax(),
            routes,
        };
        let mut spans: Vec<(usize, usize, bool)> = Vec::new();
        for cx in &img.compartments {
            let p = &img.cx_profiles[cx.cx_profile as usize];
            let t =
                TreeCfg { join: p.join_op, pops: p.stack_in.count() as u8, push: p.stack_out, threshold: p.threshold };
            let in_tree = t.join != JoinOp::Skip
                || p.stack_in != StackIn::Skip
                || t.push != StackOut::Skip
                || t.threshold != ThresholdBehavior::SpikeAndReset;
            let i = cfg.kind.len();
            match spans.last_mut() {
                Some(span) if span.2 == in_tree => span.1 = i + 1,
                _ => spans.push((i, i + 1, in_tree)),
            }
            let d = Dynamics {
                r_u: (DECAY_ONE - (p.decay_u.get() as i64 + DECAY_U_OFFSET)) as i32,
                r_v: (DECAY_ONE - (p.decay_v.get() as i64 + DECAY_V_OFFSET)) as i32,
                vth: (img.vth_profiles[cx.vth_profile as usize].get() << VTH_SHIFT) as i32,
                refract: p.refract_delay.get(),
                tree: t,
            };
            let k = match cfg.dynamics.iter().position(|x| *x == d) {
                Some(k) => k,
                None => {
                    cfg.dynamics.push(d);
                    cfg.dynamics.len() - 1
                }
            };
            cfg.kind.push(k as u8); // ≤ 32 × 8 = 256 pairs
        }
        let spell = |ds: &mut dyn Iterator<Item = Dynamics>| {
            let mut p = PlainDynamics::default();
            for d in ds {
                p.r_u.push(d.r_u);
                p.r_v.push(d.r_v);
                p.vth.push(d.vth);
                p.refract.push(d.refract);
            }
            Arc::new(p)
        };
        let own = spell(&mut cfg.kind.iter().map(|&k| cfg.dynamics[k as usize]));
        for (start, end, in_tree) in spans {
            let first = cfg.kind[start];
            let uniform = !in_tree && cfg.kind[start..end].iter().all(|&k| k == first);
            let run = if uniform {
                let d = cfg.dynamics[first as usize];
                let src = shared.entry(d).or_insert_with(|| spell(&mut std::iter::repeat_n(d, MAX_COMPARTMENTS)));
                Run { start, end, in_tree, src: Arc::clone(src), offset: 0 }
            } else {
                Run { start, end, in_tree, src: Arc::clone(&own), offset: start }
            };
            cfg.runs.push(run);
        }
        cfg
    }

    /// Input axons on the core.
    pub fn n_input_axons(&self) -> usize {
        self.routes.axons.len()
    }
}

impl CoreState {
    /// Zero state with the image's biases.
    pub fn new(img: &CoreImage) -> Self {
        let n = img.compartments.len();
        let bias_mant: Vec<i16> = img.compartments.iter().map(|c| c.bias_mant.get()).collect();
        let bias_exp: Vec<u8> = img.compartments.iter().map(|c| c.bias_exp.get()).collect();
        let bias = bias_mant.iter().zip(&bias_exp).map(|(&m, &e)| bias_value(m, e)).collect();
        CoreState {
            u: vec![0; n],
            v: vec![0; n],
            refractory: vec![0; n],
            bias_mant,
            bias_exp,
            spike_count: vec![0; n],
            fired: Vec::with_capacity(n),
            overflow: OverflowLog::default(),
            counts: CoreCounts::default(),
            bias,
            inbox: Vec::new(),
            spiked: Vec::with_capacity(n),
        }
    }

    /// Bytes held (state arrays and scratch at their current capacity).
    pub fn bytes(&self) -> usize {
        let n = self.u.capacity() + self.v.capacity() + self.bias.capacity();
        std::mem::size_of::<Self>()
            + n * 4
            + self.refractory.capacity()
            + self.bias_mant.capacity() * 2
            + self.bias_exp.capacity()
            + self.spike_count.capacity() * 4
            + self.fired.capacity() * 2
            + self.inbox.capacity() * 2
            + self.spiked.capacity()
    }

    /// Sets compartment `cx`'s bias registers (already range-checked).
    pub fn set_bias(&mut self, cx: usize, mant: i16, exp: u8) {
        self.bias_mant[cx] = mant;
        self.bias_exp[cx] = exp;
        self.bias[cx] = bias_value(mant, exp);
    }

    /// Queues a spike for input axon `axon`, to be delivered next step.
    pub fn push_inbox(&mut self, axon: u16) {
        self.inbox.push(axon);
    }

    /// Runs the update half of step `t`'s spiking phase on this core: the
    /// host's spikes arrive, every compartment updates, and `fired` lists
    /// the compartments that spiked. Their spikes are the caller's to send
    /// (see `shard`); this core's own input for the step must be in `dend`
    /// and `acc`, its shard's accumulators.
    pub fn spiking_phase(
        &mut self,
        cfg: &CoreConfig,
        store: &[SynapseEntry],
        dend: &mut Dendrites,
        acc: &mut Accumulators,
        t: u32,
    ) {
        self.counts = CoreCounts::default();
        self.fired.clear();
        for &axon in &self.inbox {
            dend.queue_list(cfg.routes.axons[axon as usize], t);
        }
        self.inbox.clear();
        let (axons, syn_ops, delayed) = dend.deliver(acc, t, store);
        self.counts.axons_in = axons;
        self.counts.syn_ops = syn_ops;
        self.counts.delayed_syn_ops = delayed;
        let row = dend.row(acc, t);
        self.update(cfg, &mut acc.q[row]);
    }

    /// What the core did in the last step; `cfg` is its configuration on
    /// `board`. The send side (messages and hops) is summed here
    /// from the spikes in `fired`, so the step itself never counts hops.
    pub fn counts(&self, cfg: &CoreConfig, board: &Board) -> CoreCounts {
        let mut hops = Hops::default();
        let mut msgs = 0;
        for &cx in &self.fired {
            for r in cfg.routes.out(cx as usize, &board.routes) {
                msgs += 1;
                hops.add(crate::mesh::hops(cfg.addr, board.cores[r.core(&board.block_core)].addr));
            }
        }
        CoreCounts {
            msgs_out: msgs,
            hops_east_west: hops.east_west,
            hops_north_south: hops.north_south,
            chip_hops_east_west: hops.chip_east_west,
            chip_hops_north_south: hops.chip_north_south,
            ..self.counts
        }
    }

    /// Spikes and synaptic operations of the last step (cheaper than
    /// [`CoreState::counts`]).
    pub fn activity(&self) -> (u32, u32) {
        (self.counts.spikes, self.counts.syn_ops)
    }

    /// §1 steps 3–10 for every compartment, in index order: runs outside
    /// trees go through the vectorized [`plain_kernel`] and a scan for the
    /// few that spiked; runs inside trees go through [`tree_run`], which
    /// carries the dendritic stack (plain compartments never touch it).
    /// `q` is the core's input for the step.
    fn update(&mut self, cfg: &CoreConfig, q: &mut [i32]) {
        let n = cfg.n_cx;
        self.spiked.resize(n, 0);
        let (count, fired) = (&mut self.spike_count[..n], &mut self.fired);
        let mut spike = |cx: usize| {
            count[cx] = count[cx].wrapping_add(1);
            fired.push(cx as u16);
        };
        let mut stack = Stack { entries: [StackEntry::default(); STACK_DEPTH], len: 0 };
        let mut wraps = [0u32; 6];
        for run in &cfg.runs {
            let (a, b, in_tree) = (run.start, run.end, run.in_tree);
            let (p, o) = (&run.src, run.offset);
            let lanes = Lanes {
                q: &mut q[a..b],
                u: &mut self.u[a..b],
                v: &mut self.v[a..b],
                refractory: &mut self.refractory[a..b],
                spiked: &mut self.spiked[a..b],
                bias: &self.bias[a..b],
                r_u: &p.r_u[o..o + b - a],
                r_v: &p.r_v[o..o + b - a],
                vth: &p.vth[o..o + b - a],
                refract: &p.refract[o..o + b - a],
            };
            let w = if in_tree {
                tree_run(lanes, &cfg.kind[a..b], cfg, &mut stack)
            } else {
                plain_kernel(lanes, cfg.vmin, cfg.vmax)
            };
            for (k, x) in wraps.iter_mut().zip(w) {
                *k += x;
            }
            // About 5 % spike: visit the set flags of 64 compartments at a
            // time by their bits, a branch per spike and per 64 rather than
            // per compartment or per eight (either mispredicts at 5 %).
            for (k, block) in self.spiked[a..b].chunks(64).enumerate() {
                let mut bits = spike_bits(block);
                while bits != 0 {
                    spike(a + 64 * k + bits.trailing_zeros() as usize);
                    bits &= bits - 1;
                }
            }
        }
        self.counts.cx_updates = n as u32;
        self.counts.update_slots = n.div_ceil(4) as u32 * 4;
        self.counts.active_updates = wraps[5];
        self.counts.spikes = self.fired.len() as u32;
        self.overflow.add(&OverflowLog {
            q_wraps: wraps[0] as u64,
            u_wraps: wraps[1] as u64,
            u2_wraps: wraps[2] as u64,
            v_clips_high: wraps[3] as u64,
            v_clips_low: wraps[4] as u64,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::spike_bits;
    use proptest::prelude::*;

    proptest! {
        /// The multiply trick gives exactly one bit per set flag, at its place.
        #[test]
        fn spike_bits_are_the_flags(flags in proptest::collection::vec(0u8..=1, 0..=64)) {
            let want = flags.iter().enumerate().fold(0u64, |b, (k, &f)| b | u64::from(f) << k);
            prop_assert_eq!(spike_bits(&flags), want);
        }
    }
}
