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
//! so a route is 8 bytes: its core and where its list starts (or, for a list
//! of one, the synapse itself).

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

/// A spike's way to one input axon: the axon's core (its index in the
/// board's core list) and the axon's synapses. A list of one synapse, the
/// common case when a compartment reaches many cores, is held in the route
/// itself, so sending it reads no store; a longer one is the index of its
/// header entry. Either way a route is 8 bytes. Spikes between threads
/// travel as routes.
#[derive(Debug, Clone, Copy)]
pub struct Route {
    /// Destination core index, with [`Route::INLINE`] set when `syn` is the
    /// axon's one synapse.
    core: u32,
    /// The one synapse, or the list's start as [`SynapseEntry::to_word`].
    syn: SynapseEntry,
}

impl Route {
    const INLINE: u32 = 1 << 31;

    /// The route to the axon whose synapses are `list` in `store`; `core`
    /// is below 2^31 (a board has at most 2^16 · 128 cores).
    fn new(core: u32, list: SynapseList, store: &[SynapseEntry]) -> Self {
        debug_assert!(core < Self::INLINE);
        match list.synapses(store) {
            [one] => Route { core: core | Self::INLINE, syn: *one },
            _ => Route { core, syn: SynapseEntry::from_word(list.start) },
        }
    }

    /// Destination core index.
    #[inline(always)]
    pub fn core(self) -> usize {
        (self.core & !Self::INLINE) as usize
    }

    /// The axon's one synapse, if the route holds it.
    #[inline(always)]
    pub fn single(self) -> Option<SynapseEntry> {
        (self.core & Self::INLINE != 0).then_some(self.syn)
    }

    /// Where the axon's synapses are in the store, for a route that does
    /// not hold its one synapse ([`Route::single`] is `None`).
    #[inline(always)]
    pub fn list(self) -> SynapseList {
        debug_assert!(self.single().is_none());
        SynapseList { start: self.syn.to_word() }
    }

    /// The route as two words, for spikes that cross processes: every
    /// process holds the same store, so a list index means the same.
    pub fn to_words(self) -> [u32; 2] {
        [self.core, self.syn.to_word()]
    }

    /// A route from [`Route::to_words`], if it names a core below `cores`
    /// and, when it is a list, one inside `store`.
    pub fn from_words(w: [u32; 2], cores: usize, store: &[SynapseEntry]) -> Option<Self> {
        let r = Route { core: w[0], syn: SynapseEntry::from_word(w[1]) };
        let start = w[1] as usize;
        let list_fits = || start < store.len() && start + 1 + store[start].len() <= store.len();
        (r.core() < cores && (w[0] & Self::INLINE != 0 || list_fits())).then_some(r)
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
/// (every core's routes, core by core, compartment by compartment) and each
/// core's index into both.
pub struct Routing {
    /// Every input axon's synapses.
    pub store: Vec<SynapseEntry>,
    /// Every output axon's route, in send order.
    pub routes: Vec<Route>,
    /// Per core, its axons' lists and its compartments' route ranges.
    pub cores: Vec<CoreRoutes>,
}

/// Builds the store and every core's routes for a validated `image`;
/// `core_index` maps a core address to its index in the image's core list.
pub fn build(image: &Image, core_index: impl Fn(CoreAddr) -> u32) -> Routing {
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
            out.push(Route::new(dest as u32, list, &store));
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
    Routing { store, routes: out, cores: routes }
}
