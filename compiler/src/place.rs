//! Placement: which core and index each compartment gets.
//!
//! Rules, in order:
//! 1. A tree instance (child i, its children, parent i) is one unit, laid
//!    out children first so that the chip's stack finds each pushed value
//!    (spec §2); a plain compartment is a unit of one.
//! 2. Populations are visited in breadth-first order over the connection
//!    graph, starting at the first population, so tightly connected
//!    populations land together.
//! 3. Units fill a core until the next one would break a per-core limit
//!    (compartments, compartment and threshold profiles, input axons,
//!    synapse formats, synapse memory); then the next core starts.
//! 4. Within a core, plain compartments come before tree compartments: the
//!    chip updates runs of plain compartments with a vectorized kernel, and
//!    plain compartments never touch the stack, so this changes nothing else.

use std::collections::{BTreeSet, HashMap, HashSet, VecDeque};

use crate::discretize::{ChipDynamics, ChipWeight};
use crate::error::NetlistError;
use crate::netlist::{Network, Node, Pattern};
use chip::spec;
use chip::tree::{JoinOp, StackIn, ThresholdBehavior};
use chip::CxProfile;

/// Where one compartment goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Slot {
    /// Core number on the board (chip = core / 128).
    pub core: usize,
    /// Compartment index in the core.
    pub cx: u16,
}

/// The placement of every compartment.
#[derive(Debug, Clone)]
pub struct Layout {
    /// `slots[p][i]`: compartment i of population p.
    pub slots: Vec<Vec<Slot>>,
    /// Cores in use.
    pub cores: usize,
}

/// One synapse, before placement.
#[derive(Debug, Clone, Copy)]
pub struct Edge {
    /// Source compartment (population or source neuron).
    pub from: (Node, u32),
    /// Target compartment.
    pub to: (usize, u32),
    /// Weight.
    pub weight: ChipWeight,
    /// Delay in steps.
    pub delay: u8,
}

/// Every synapse of the network.
pub fn edges(net: &Network, weights: &[ChipWeight]) -> Vec<Edge> {
    let mut out = Vec::new();
    for (c, w) in net.connections.iter().zip(weights) {
        let from_size = match c.from {
            Node::Population(p) => net.populations[p].size,
            Node::Source(s) => net.sources[s].size,
        };
        let to_size = net.populations[c.to].size;
        let mut push =
            |i: u32, j: u32| out.push(Edge { from: (c.from, i), to: (c.to, j), weight: *w, delay: c.delay as u8 });
        match c.pattern {
            Pattern::OneToOne => (0..from_size).for_each(|i| push(i, i)),
            Pattern::AllToAll => (0..from_size).for_each(|i| (0..to_size).for_each(|j| push(i, j))),
        }
    }
    out
}

/// What a core holds so far, to check limits as units are added.
#[derive(Default)]
struct CoreFill {
    compartments: usize,
    profiles: HashSet<CxProfile>,
    thresholds: BTreeSet<u32>,
    /// Source compartment → synapses into this core (each is one input axon).
    axons: HashMap<(Node, u32), usize>,
    formats: BTreeSet<(bool, i8)>,
    /// Synapse-memory words of `axons`, kept current as synapses are added.
    words: u64,
}

impl CoreFill {
    /// Synapse words of one input axon with `n` synapses, over-estimated:
    /// 8 weight + 6 delay + 12 index bits per synapse (wider than any format
    /// the builder emits) and a spare word per segment for format changes.
    fn axon_words(n: usize) -> u64 {
        let bits = 8 + spec::DELAY_BITS_MAX as u64 + 12;
        let segs = n.div_ceil(spec::SEGMENT_MAX_SYNAPSES).max(1) as u64;
        (segs * spec::SEGMENT_HEADER_BITS as u64 + n as u64 * bits).div_ceil(spec::SYNAPSE_WORD_BITS as u64) + segs
    }

    fn add_synapse(&mut self, from: (Node, u32)) {
        let n = self.axons.entry(from).or_default();
        let before = if *n == 0 { 0 } else { Self::axon_words(*n) };
        *n += 1;
        self.words += Self::axon_words(*n) - before;
    }

    fn fits(&self) -> Option<(&'static str, usize, usize)> {
        let checks = [
            ("compartments", self.compartments, spec::MAX_COMPARTMENTS),
            ("compartment profiles", self.profiles.len(), spec::MAX_CX_PROFILES),
            ("threshold profiles", self.thresholds.len(), spec::MAX_VTH_PROFILES),
            ("input axons", self.axons.len(), spec::MAX_INPUT_AXONS),
            ("synapse formats", self.formats.len(), spec::MAX_SYNAPSE_FORMATS),
            ("synapse memory (64-bit words)", self.words as usize, spec::SYNAPSE_MEMORY_WORDS as usize),
        ];
        checks.into_iter().find(|&(_, used, max)| used > max)
    }
}

/// The compartments of tree instance `i` rooted at population `root`, children first.
fn unit_of(children: &[Vec<usize>], root: usize, i: u32, out: &mut Vec<(usize, u32)>) {
    for &c in &children[root] {
        unit_of(children, c, i, out);
    }
    out.push((root, i));
}

/// Places every compartment; `dynamics[p]` are population p's registers.
pub fn place(net: &Network, dynamics: &[ChipDynamics], edges: &[Edge]) -> Result<Layout, NetlistError> {
    let n = net.populations.len();
    let children = children(net);
    let profiles: Vec<CxProfile> = (0..n).map(|p| profile(net, &children, p, &dynamics[p])).collect();
    // Breadth-first order of tree roots over the (undirected) connection graph.
    let root_of = |mut p: usize| {
        while let Some(q) = net.populations[p].parent {
            p = q;
        }
        p
    };
    let mut adj = vec![BTreeSet::new(); n];
    for c in &net.connections {
        if let Node::Population(f) = c.from {
            adj[root_of(f)].insert(root_of(c.to));
            adj[root_of(c.to)].insert(root_of(f));
        }
    }
    let mut order = Vec::new();
    let mut seen = vec![false; n];
    for start in 0..n {
        let start = root_of(start);
        if seen[start] {
            continue;
        }
        seen[start] = true;
        let mut queue = VecDeque::from([start]);
        while let Some(p) = queue.pop_front() {
            order.push(p);
            for &q in &adj[p] {
                if !seen[q] {
                    seen[q] = true;
                    queue.push_back(q);
                }
            }
        }
    }
    let mut incoming: HashMap<(usize, u32), Vec<&Edge>> = HashMap::new();
    for e in edges {
        incoming.entry(e.to).or_default().push(e);
    }
    // Fill cores unit by unit.
    let mut assigned: Vec<Vec<(usize, u32)>> = vec![Vec::new()];
    let mut fill = CoreFill::default();
    for &root in &order {
        for i in 0..net.populations[root].size {
            let mut unit = Vec::new();
            unit_of(&children, root, i, &mut unit);
            add_unit(&mut fill, &unit, &profiles, dynamics, &incoming);
            if fill.fits().is_some() {
                // Close this core and start the next one with the unit.
                if !assigned.last().is_some_and(|a| a.is_empty()) {
                    assigned.push(Vec::new());
                }
                fill = CoreFill::default();
                add_unit(&mut fill, &unit, &profiles, dynamics, &incoming);
                if let Some((limit, used, max)) = fill.fits() {
                    let p = &net.populations[root];
                    return Err(NetlistError::new(
                        &p.loc,
                        format!("population '{}'", p.name),
                        format!("compartment {i} alone needs {used} {limit}; a core has {max}"),
                    ));
                }
            }
            assigned.last_mut().expect("one core at least").extend(unit);
        }
    }
    let cores = assigned.len();
    let board = net.chips as usize * spec::CORES_PER_CHIP;
    if cores > board {
        let total: u32 = net.populations.iter().map(|p| p.size).sum();
        return Err(NetlistError::new(
            &crate::error::Loc { file: net.file.clone(), line: 1, column: 1 },
            format!("network '{}'", net.name),
            format!(
                "does not fit: {total} compartments need {cores} cores; the board has {} chip(s) × {} = {board} cores",
                net.chips,
                spec::CORES_PER_CHIP
            ),
        ));
    }
    let mut slots: Vec<Vec<Slot>> =
        net.populations.iter().map(|p| vec![Slot { core: 0, cx: 0 }; p.size as usize]).collect();
    for (core, list) in assigned.iter_mut().enumerate() {
        // Rule 4: plain compartments first (stable, so trees stay children-first).
        list.sort_by_key(|&(p, _)| in_tree(net, &children, p));
        for (k, &(p, i)) in list.iter().enumerate() {
            slots[p][i as usize] = Slot { core, cx: k as u16 };
        }
    }
    Ok(Layout { slots, cores })
}

fn in_tree(net: &Network, children: &[Vec<usize>], p: usize) -> bool {
    net.populations[p].parent.is_some() || !children[p].is_empty()
}

fn add_unit(
    fill: &mut CoreFill,
    unit: &[(usize, u32)],
    profiles: &[CxProfile],
    dynamics: &[ChipDynamics],
    incoming: &HashMap<(usize, u32), Vec<&Edge>>,
) {
    for &(p, i) in unit {
        fill.compartments += 1;
        fill.profiles.insert(profiles[p]);
        fill.thresholds.insert(dynamics[p].vth_mant.get());
        for e in incoming.get(&(p, i)).into_iter().flatten() {
            fill.add_synapse(e.from);
            fill.formats.insert((e.weight.mant < 0, e.weight.exp.get()));
        }
    }
}

/// Population p's compartment profile: its dynamics and its tree role.
pub fn profile(net: &Network, children: &[Vec<usize>], p: usize, d: &ChipDynamics) -> CxProfile {
    let pop = &net.populations[p];
    let kids = children[p].len();
    CxProfile {
        decay_u: d.decay_u,
        decay_v: d.decay_v,
        refract_delay: d.refract_delay,
        join_op: if kids > 0 { pop.join } else { JoinOp::Skip },
        stack_in: match kids {
            0 => StackIn::Skip,
            1 => StackIn::PopA,
            _ => StackIn::PopAAndB,
        },
        stack_out: pop.push,
        threshold: match (pop.spiking, pop.saturate) {
            (true, _) => ThresholdBehavior::SpikeAndReset,
            (false, false) => ThresholdBehavior::NoSpikePassCond,
            (false, true) => ThresholdBehavior::NoSpikePassCondSaturate,
        },
    }
}

/// Child populations of each population, in declaration order.
pub fn children(net: &Network) -> Vec<Vec<usize>> {
    let mut children = vec![Vec::new(); net.populations.len()];
    for (i, p) in net.populations.iter().enumerate() {
        if let Some(parent) = p.parent {
            children[parent].push(i);
        }
    }
    children
}
