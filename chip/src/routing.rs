//! Where spikes go: every input axon's synapses in one board-wide store,
//! and per compartment the routes its spikes take.
//!
//! The store is laid out in the order spikes read it: source core by source
//! core, compartment by compartment, each output axon's target list placed
//! where it is first reached (a list reached from several sources is stored
//! once and shared). A spike then reads its routes and its synapses in two
//! short sequential runs, and a step's delivery streams through the store
//! instead of jumping between cores' tables; every synapse is still stored
//! exactly once. Each list starts with a header entry holding its length,
//! so a route is 8 bytes: its core and where its list starts, or, for a
//! list of one, the synapse itself, resolved to the entry it adds into in
//! the board's flat accumulator space (see [`AccRegion`]).

use crate::arith::weight_eff;
use crate::image::Image;
use crate::spec::WEIGHT_SHIFT;
use crate::types::CoreAddr;

/// A synapse as delivery reads it, packed in 4 bytes so the store stays in
/// cache: the effective weight is always a multiple of 2^6 (§3) and
/// w/64 = wMant·2^wgtExp fits 16 bits; target (10 bits) and delay (6 bits)
/// share the other 16.
#[derive(Debug, Clone, Copy)]
pub struct SynapseEntry {
    weight_64: i16,
    target_delay: u16,
}

impl SynapseEntry {
    const TARGET_BITS: u32 = 10;

    fn new(weight: i32, target: u16, delay: u8) -> Self {
        debug_assert_eq!(weight % (1 << WEIGHT_SHIFT), 0);
        SynapseEntry {
            weight_64: (weight >> WEIGHT_SHIFT) as i16,
            target_delay: target | (delay as u16) << Self::TARGET_BITS,
        }
    }

    /// Effective weight, wMant · 2^(6 + wgtExp).
    #[inline(always)]
    pub fn weight(self) -> i32 {
        (self.weight_64 as i32) << WEIGHT_SHIFT
    }

    /// Target compartment in the axon's core.
    #[inline(always)]
    pub fn target(self) -> usize {
        (self.target_delay & ((1 << Self::TARGET_BITS) - 1)) as usize
    }

    /// Delay in steps.
    #[inline(always)]
    pub fn delay(self) -> usize {
        (self.target_delay >> Self::TARGET_BITS) as usize
    }

    /// The entry as one word, for spikes that cross processes.
    pub fn to_word(self) -> u32 {
        (self.weight_64 as u16 as u32) << 16 | self.target_delay as u32
    }

    /// An entry from [`SynapseEntry::to_word`].
    pub fn from_word(w: u32) -> Self {
        SynapseEntry { weight_64: (w >> 16) as u16 as i16, target_delay: w as u16 }
    }

    /// The header entry of a list of `len` synapses.
    fn header(len: u32) -> Self {
        SynapseEntry { weight_64: (len >> 16) as u16 as i16, target_delay: len as u16 }
    }

    /// The length a header entry holds.
    #[inline(always)]
    fn len(self) -> usize {
        ((self.weight_64 as u16 as usize) << 16) | self.target_delay as usize
    }
}

/// Where one input axon's synapses are in the store: the index of the
/// list's header entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SynapseList {
    start: u32,
}

impl SynapseList {
    /// The synapses in `store`.
    #[inline(always)]
    pub fn synapses(self, store: &[SynapseEntry]) -> &[SynapseEntry] {
        let first = self.start as usize + 1;
        &store[first..first + store[self.start as usize].len()]
    }

    /// Starts fetching the list (its first two lines: most lists are
    /// short, and reading the length would wait for the first).
    #[inline(always)]
    pub fn prefetch(self, store: &[SynapseEntry]) {
        let p = store.as_ptr().wrapping_add(self.start as usize);
        crate::shard::prefetch(p);
        crate::shard::prefetch(p.wrapping_add(16));
    }
}

/// Where one core's dendritic accumulators are in the board's flat
/// accumulator space: `ring` slots of `stride` entries from `base`, slot
/// k holding compartment i at `base + k·stride + i`. Bases and strides are
/// multiples of [`BLOCK`], so that every block of the space belongs to
/// one core, and a single synapse's counts can be kept by block.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AccRegion {
    /// First entry.
    pub base: u32,
    /// Compartments in use.
    pub n: u32,
    /// Entries per slot: `n` rounded up to a multiple of [`BLOCK`].
    pub stride: u32,
    /// Slots, a power of two above the core's longest delay.
    pub ring: u32,
}

impl AccRegion {
    /// Entries the region spans.
    pub fn len(&self) -> usize {
        self.stride as usize * self.ring as usize
    }

    /// Whether the region is empty (a core without compartments).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The region's entries from `start`, the first entry of a slice.
    pub fn span(&self, start: u32) -> std::ops::Range<usize> {
        let b = (self.base - start) as usize;
        b..b + self.len()
    }

    /// The region's slot-0 blocks, counted from `start`'s block.
    pub fn blocks(&self, start: u32) -> std::ops::Range<usize> {
        let b = ((self.base - start) / BLOCK) as usize;
        b..b + (self.stride / BLOCK) as usize
    }
}

/// Accumulator entries per block of the flat space.
pub const BLOCK: u32 = 64;

/// Largest accumulator space a board may have: offsets fit 31 bits.
pub const MAX_ACC_ENTRIES: u64 = 1 << 31;

/// Accumulator slots a core keeps: the smallest power of two above the
/// longest delay in use. Slots past it are never written or read, so
/// results equal those of the core's full `delay_slots`.
pub fn ring_len(img: &crate::image::CoreImage) -> usize {
    let max_delay = img.input_axons.iter().flat_map(|a| &a.synapses).map(|s| s.delay.get()).max().unwrap_or(0);
    (max_delay as usize + 1).next_power_of_two()
}

/// The regions of `image`'s cores, in core order, packed from 0; `None`
/// if they would pass [`MAX_ACC_ENTRIES`].
pub fn layout(image: &Image) -> Option<Vec<AccRegion>> {
    let mut base = 0u64;
    let mut out = Vec::with_capacity(image.cores.len());
    for c in &image.cores {
        let n = c.compartments.len() as u32;
        let (stride, ring) = (n.div_ceil(BLOCK) * BLOCK, ring_len(c) as u32);
        out.push(AccRegion { base: u32::try_from(base).ok()?, n, stride, ring });
        base += u64::from(stride) * u64::from(ring);
    }
    (base <= MAX_ACC_ENTRIES).then_some(out)
}

/// Per block of the flat space that `regions` (packed from 0) cover, the
/// index of the core it belongs to.
pub fn block_cores(regions: &[AccRegion]) -> Vec<u32> {
    let mut out = Vec::new();
    for (c, r) in regions.iter().enumerate() {
        out.resize(out.len() + r.len() / BLOCK as usize, c as u32);
    }
    out
}

/// A route's one synapse, resolved to where it adds: the slot-0 entry of
/// its target compartment in the flat accumulator space, and its weight,
/// delay and the target core's ring in one word (weight/64 in bits 16–31,
/// delay in 10–15, log2 ring in 7–9, stride/64 − 1 in 0–3), so that adding
/// it reads nothing but the route.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Single {
    at: u32,
    word: u32,
}

impl Single {
    fn new(syn: SynapseEntry, region: &AccRegion) -> Self {
        let log_ring = region.ring.trailing_zeros();
        let word = (syn.weight_64 as u16 as u32) << 16
            | (syn.delay() as u32) << 10
            | log_ring << 7
            | (region.stride / BLOCK).saturating_sub(1);
        Single { at: region.base + syn.target() as u32, word }
    }

    /// Effective weight.
    #[inline(always)]
    pub fn weight(self) -> i32 {
        (self.word as i32 >> 16) << WEIGHT_SHIFT
    }

    /// Delay in steps.
    #[inline(always)]
    pub fn delay(self) -> usize {
        (self.word >> 10 & 63) as usize
    }

    /// Whether its core has more than one slot (delays in use).
    #[inline(always)]
    pub fn ringed(self) -> bool {
        self.word & 7 << 7 != 0
    }

    /// How far past its slot-0 entry it adds for input of step `s`.
    #[inline(always)]
    pub fn slot_offset(self, s: u32) -> usize {
        let ring_mask = (1u32 << (self.word >> 7 & 7)) - 1;
        let stride = ((self.word & 15) + 1) * BLOCK;
        ((s.wrapping_add(self.delay() as u32) & ring_mask) * stride) as usize
    }

    /// Its slot-0 entry in the flat space.
    #[inline(always)]
    pub fn at(self) -> u32 {
        self.at
    }

    /// The block of the flat space its entry is in ([`Routing::block_core`]
    /// maps it to its core).
    #[inline(always)]
    pub fn block(self) -> usize {
        (self.at / BLOCK) as usize
    }
}

/// A spike's way to one input axon. A list of one synapse, the common case
/// when a compartment reaches many cores, is held in the route itself as a
/// [`Single`], so sending it reads nothing else; a longer one is its core
/// (its index in the board's core list) and the index of its header entry
/// in the store. Either way a route is 8 bytes. Spikes between threads
/// travel as routes.
#[derive(Debug, Clone, Copy)]
pub struct Route {
    /// [`Route::INLINE`] and the single's slot-0 entry, or the list's core.
    head: u32,
    /// The single's word, or the list's start.
    word: u32,
}

impl Route {
    const INLINE: u32 = 1 << 31;

    /// The route to the axon of core `core` (whose region is `region`)
    /// whose synapses are `list` in `store`; `core` is below 2^31.
    fn new(core: u32, region: &AccRegion, list: SynapseList, store: &[SynapseEntry]) -> Self {
        debug_assert!(core < Self::INLINE);
        match list.synapses(store) {
            [one] => Route::from(Single::new(*one, region)),
            _ => Route { head: core, word: list.start },
        }
    }

    /// The axon's one synapse, if the route holds it.
    #[inline(always)]
    pub fn single(self) -> Option<Single> {
        (self.head & Self::INLINE != 0).then_some(Single { at: self.head & !Self::INLINE, word: self.word })
    }

    /// For a route that does not hold its one synapse ([`Route::single`]
    /// is `None`), its core and where its synapses are in the store.
    #[inline(always)]
    pub fn list(self) -> (usize, SynapseList) {
        debug_assert!(self.single().is_none());
        (self.head as usize, SynapseList { start: self.word })
    }

    /// Destination core index; `block_core` is [`Routing::block_core`].
    pub fn core(self, block_core: &[u32]) -> usize {
        match self.single() {
            Some(s) => block_core[s.block()] as usize,
            None => self.head as usize,
        }
    }

    /// The route as two words, for spikes that cross processes: every
    /// process holds the same board, so an entry or a list index means
    /// the same.
    pub fn to_words(self) -> [u32; 2] {
        [self.head, self.word]
    }

    /// A route from [`Route::to_words`], if it is one a route table of this
    /// board could hold: a single whose entry is a compartment of a core
    /// in `cores` and whose word fits that core, or a list of a core in
    /// `cores` that lies inside `store`.
    pub fn from_words(
        w: [u32; 2],
        cores: std::ops::Range<usize>,
        regions: &[AccRegion],
        block_core: &[u32],
        store: &[SynapseEntry],
    ) -> Option<Self> {
        let r = Route { head: w[0], word: w[1] };
        match r.single() {
            Some(s) => {
                let core = *block_core.get(s.block())? as usize;
                let region = regions.get(core)?;
                let syn = SynapseEntry { weight_64: (s.word >> 16) as u16 as i16, target_delay: 0 };
                let fits = cores.contains(&core)
                    && s.at - region.base < region.n
                    && s.delay() < region.ring as usize
                    && Single::new(syn, region).word == s.word & !(63 << 10);
                fits.then_some(r)
            }
            None => {
                let start = w[1] as usize;
                let fits = start < store.len() && start + 1 + store[start].len() <= store.len();
                (cores.contains(&(w[0] as usize)) && fits).then_some(r)
            }
        }
    }
}

impl From<Single> for Route {
    fn from(s: Single) -> Self {
        Route { head: s.at | Route::INLINE, word: s.word }
    }
}

/// One core's routes.
#[derive(Debug, Clone, Default)]
pub struct CoreRoutes {
    /// Per input axon, its synapses (for spikes from the host and stimuli).
    pub axons: Vec<SynapseList>,
    /// Per compartment, where its routes start in the board's route table
    /// (CSR, one extra entry).
    out_start: Vec<u32>,
}

impl CoreRoutes {
    /// The routes a spike of compartment `cx` takes, in image order, from
    /// the board's route table `all`.
    #[inline(always)]
    pub fn out<'a>(&self, cx: usize, all: &'a [Route]) -> &'a [Route] {
        &all[self.out_start[cx] as usize..self.out_start[cx + 1] as usize]
    }

    /// Starts fetching where `cx`'s routes are.
    #[inline(always)]
    pub fn prefetch_range(&self, cx: usize) {
        crate::shard::prefetch(&self.out_start[cx]);
    }

    /// Bytes held, for the memory report.
    pub fn bytes(&self) -> usize {
        use std::mem::size_of;
        self.axons.capacity() * size_of::<SynapseList>() + self.out_start.capacity() * size_of::<u32>()
    }
}

/// Where every spike of the board goes: the synapse store, the route table
/// (every core's routes, core by core, compartment by compartment), each
/// core's index into both, and the accumulator layout singles point into.
pub struct Routing {
    /// Every input axon's synapses.
    pub store: Vec<SynapseEntry>,
    /// Every output axon's route, in send order.
    pub routes: Vec<Route>,
    /// Per core, its axons' lists and its compartments' route ranges.
    pub cores: Vec<CoreRoutes>,
    /// Per core, its accumulators' region.
    pub regions: Vec<AccRegion>,
    /// Per block of the accumulator space, the core it belongs to.
    pub block_core: Vec<u32>,
}

/// Builds the store and every core's routes for a validated `image`, whose
/// accumulators are laid out as `regions` ([`layout`]); `core_index` maps
/// a core address to its index in the image's core list.
pub fn build(image: &Image, regions: Vec<AccRegion>, core_index: impl Fn(CoreAddr) -> u32) -> Routing {
    let block_core = block_cores(&regions);
    let total: usize =
        image.cores.iter().map(|c| c.input_axons.iter().map(|a| 1 + a.synapses.len()).sum::<usize>()).sum();
    let mut store = Vec::with_capacity(total);
    let mut out = Vec::with_capacity(image.cores.iter().map(|c| c.output_axons.len()).sum());
    const UNPLACED: SynapseList = SynapseList { start: u32::MAX };
    let mut routes: Vec<CoreRoutes> = image
        .cores
        .iter()
        .map(|c| CoreRoutes {
            axons: vec![UNPLACED; c.input_axons.len()],
            out_start: vec![0; c.compartments.len() + 1],
        })
        .collect();
    let place = |store: &mut Vec<SynapseEntry>, routes: &mut [CoreRoutes], core: usize, axon: usize| -> SynapseList {
        let r = &mut routes[core].axons[axon];
        if r.start == u32::MAX {
            let img = &image.cores[core];
            let start = store.len() as u32;
            store.push(SynapseEntry::header(img.input_axons[axon].synapses.len() as u32));
            for s in &img.input_axons[axon].synapses {
                let fmt = &img.synapse_formats[s.format as usize];
                store.push(SynapseEntry::new(weight_eff(s.weight_mant, fmt.weight_exp.get()), s.target, s.delay.get()));
            }
            *r = SynapseList { start };
        }
        *r
    };
    for (c, img) in image.cores.iter().enumerate() {
        // Output axons grouped by source compartment, in image order.
        let mut order: Vec<usize> = (0..img.output_axons.len()).collect();
        order.sort_by_key(|&k| img.output_axons[k].source);
        routes[c].out_start[0] = out.len() as u32;
        for k in order {
            let o = img.output_axons[k];
            let dest = core_index(o.target.core) as usize;
            let list = place(&mut store, &mut routes, dest, o.target.axon as usize);
            out.push(Route::new(dest as u32, &regions[dest], list, &store));
            routes[c].out_start[o.source as usize + 1] += 1;
        }
        let r = &mut routes[c];
        for i in 0..img.compartments.len() {
            r.out_start[i + 1] += r.out_start[i];
        }
    }
    // Axons no output axon reaches (driven by the host or stimuli only).
    for (c, img) in image.cores.iter().enumerate() {
        for a in 0..img.input_axons.len() {
            place(&mut store, &mut routes, c, a);
        }
    }
    Routing { store, routes: out, cores: routes, regions, block_core }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A region of `n` compartments and `ring` slots at block `block`.
    fn region(block: u32, n: u32, ring: u32) -> AccRegion {
        AccRegion { base: block * BLOCK, n, stride: n.div_ceil(BLOCK) * BLOCK, ring }
    }

    proptest! {
        /// A single adds where the region's slot-major layout puts its
        /// target for step s + delay, with its weight, whatever the core.
        #[test]
        fn singles_add_where_the_layout_says(
            block in 0u32..1 << 20,
            n in 1u32..=1024,
            log_ring in 0u32..=6,
            weight_64 in any::<i16>(),
            target in 0u32..1024,
            delay in 0u8..64,
            s in any::<u32>(),
        ) {
            let ring = 1 << log_ring;
            let (target, delay) = (target % n, delay % ring as u8);
            let r = region(block, n, ring);
            let syn = SynapseEntry::new(i32::from(weight_64) << WEIGHT_SHIFT, target as u16, delay);
            let single = Single::new(syn, &r);
            prop_assert_eq!(single.at(), r.base + target);
            prop_assert_eq!(single.weight(), syn.weight());
            prop_assert_eq!(single.delay(), delay as usize);
            prop_assert_eq!(single.ringed(), ring > 1);
            let slot = (s as usize + delay as usize) & (ring as usize - 1);
            prop_assert_eq!(single.slot_offset(s), slot * r.stride as usize);
            prop_assert!(target as usize + single.slot_offset(s) < r.len());
        }

        /// Words that cross processes come back as the same route when they
        /// are one this board could hold, and are refused when any field is
        /// changed to one it could not.
        #[test]
        fn words_are_checked_against_the_board(
            n in 1u32..=200,
            log_ring in 0u32..=3,
            target in 0u32..200,
            delay in 0u8..8,
            flip in 0u32..64,
        ) {
            let ring = 1 << log_ring;
            let (target, delay) = (target % n, delay % ring as u8);
            // The route is to core 1, between two cores of one block each.
            let middle = region(1, n, ring);
            let after = (middle.base + middle.len() as u32) / BLOCK;
            let regions = [region(0, 64, 1), middle, region(after, 64, 1)];
            let block_core = block_cores(&regions);
            let syn = SynapseEntry::new(3 << WEIGHT_SHIFT, target as u16, delay);
            let route = Route::from(Single::new(syn, &middle));
            let words = route.to_words();
            let back = Route::from_words(words, 1..2, &regions, &block_core, &[]);
            prop_assert_eq!(back.and_then(Route::single), route.single());
            // Another process's shard does not take it.
            prop_assert!(Route::from_words(words, 0..1, &regions, &block_core, &[]).is_none());
            prop_assert!(Route::from_words(words, 2..3, &regions, &block_core, &[]).is_none());
            // One bit changed: refused, or still a compartment of core 1
            // (not its padding, nor a later slot) with a delay its ring holds.
            let mut bad = words;
            bad[(flip / 32) as usize] ^= 1 << (flip % 32);
            if let Some(r) = Route::from_words(bad, 1..2, &regions, &block_core, &[]) {
                let s = r.single().expect("an empty store holds no list");
                prop_assert!(s.at() - middle.base < n && s.delay() < ring as usize);
            }
        }
    }

    #[test]
    fn layout_packs_cores_by_blocks() {
        use crate::image::{CoreImage, CxProfile, Synapse};
        use crate::types::{BiasExp, BiasMant, Decay, Delay, RefractDelay, VthMant};
        let mut img = Image::new("layout", 1);
        let lif = CxProfile::lif(Decay::new(0).unwrap(), Decay::new(0).unwrap(), RefractDelay::new(1).unwrap());
        // Compartments and the longest delay per core.
        for (k, (n, delay)) in [(3, 0), (64, 5), (65, 0), (0, 0)].into_iter().enumerate() {
            let mut core = CoreImage::new(CoreAddr::new(0, k as u8));
            for _ in 0..n {
                core.add_cx(lif, VthMant::new(1).unwrap(), BiasMant::new(0).unwrap(), BiasExp::new(0).unwrap());
            }
            let syn = Synapse { target: 0, weight_mant: 2, delay: Delay::new(delay).unwrap(), format: 0 };
            if n > 0 {
                core.add_input_axon(vec![syn]);
            }
            img.cores.push(core);
        }
        let regions = layout(&img).expect("small");
        let want = [(0, 3, 64, 1), (64, 64, 64, 8), (64 + 64 * 8, 65, 128, 1), (64 + 64 * 8 + 128, 0, 0, 1)];
        for (r, (base, n, stride, ring)) in regions.iter().zip(want) {
            assert_eq!(*r, AccRegion { base, n, stride, ring });
        }
    }
}
