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

use std::collections::{BTreeMap, BTreeSet, HashMap, HashSet, VecDeque};

use crate::discretize::{ChipDynamics, ChipWeight};
use crate::error::NetlistError;
use crate::formats::Kinds;
use crate::netlist::{Network, Node};
use chip::spec;
use chip::tree::{JoinOp, StackIn, ThresholdBehavior};
use chip::types::{NegVmLimit, PosVmLimit};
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
    /// The board cores in use, ascending, with what they share.
    pub cores: BTreeMap<usize, CoreShared>,
}

/// What a core's compartments share: the voltage limits, and the delay
/// slots its longest incoming delay needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CoreShared {
    /// Voltage ceiling.
    pub pos_vm_limit: PosVmLimit,
    /// Voltage floor.
    pub neg_vm_limit: NegVmLimit,
    /// Dendritic accumulator slots per compartment.
    pub delay_slots: u16,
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

/// The delay slots a core needs for delays up to `max_delay`.
pub fn delay_slots(max_delay: u8) -> u16 {
    let need = max_delay as u16 + spec::DELAY_SLOTS_RESERVED;
    *spec::DELAY_SLOTS_ALLOWED.iter().find(|&&s| s >= need).expect("delays ≤ 62 fit 64 slots")
}

/// What a core holds so far, to check limits as units are added.
#[derive(Default)]
struct CoreFill {
    compartments: usize,
    profiles: HashSet<CxProfile>,
    thresholds: BTreeSet<u32>,
    /// Source compartment → synapses into this core (each is one input axon).
    axons: HashMap<(Node, u32), usize>,
    kinds: Kinds,
    /// Synapse-memory words of `axons`, kept current as synapses are added.
    words: u64,
    max_delay: u8,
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

    fn add_synapse(&mut self, e: &Edge) {
        let n = self.axons.entry(e.from).or_default();
        let before = if *n == 0 { 0 } else { Self::axon_words(*n) };
        *n += 1;
        self.words += Self::axon_words(*n) - before;
        self.kinds.add(e.weight);
        self.max_delay = self.max_delay.max(e.delay);
    }

    /// The first limit the core breaks: (name, used, available).
    fn breaks(&self) -> Option<(&'static str, usize, usize)> {
        let checks = [
            ("compartments", self.compartments, spec::MAX_COMPARTMENTS),
            ("compartment profiles", self.profiles.len(), spec::MAX_CX_PROFILES),
            ("threshold profiles", self.thresholds.len(), spec::MAX_VTH_PROFILES),
            ("input axons", self.axons.len(), spec::MAX_INPUT_AXONS),
            ("synapse formats", self.kinds.formats(), spec::MAX_SYNAPSE_FORMATS),
            ("synapse memory (64-bit words)", self.words as usize, spec::SYNAPSE_MEMORY_WORDS as usize),
            (
                "dendritic accumulators (compartments × delay slots)",
                self.compartments * delay_slots(self.max_delay) as usize,
                spec::DELAY_ACCUMULATORS as usize,
            ),
        ];
        checks.into_iter().find(|&(_, used, max)| used > max)
    }
}

/// A core being filled: its board number, what it holds, its compartments.
struct OpenCore {
    core: usize,
    fill: CoreFill,
    limits: (PosVmLimit, NegVmLimit),
}

/// The compartments of tree instance `i` rooted at population `root`, children first.
fn unit_of(children: &[Vec<usize>], root: usize, i: u32, out: &mut Vec<(usize, u32)>) {
    // Post-order without recursion (a tree may be as deep as it is long):
    // each population is pushed after its children, in declaration order.
    let mut stack = vec![(root, 0usize)];
    while let Some((p, next)) = stack.pop() {
        match children[p].get(next) {
            Some(&c) => {
                stack.push((p, next + 1));
                stack.push((c, 0));
            }
            None => out.push((p, i)),
        }
    }
}

/// Places every compartment; `dynamics[p]` are population p's registers.
pub fn place(net: &Network, dynamics: &[ChipDynamics], edges: &[Edge]) -> Result<Layout, NetlistError> {
    let n = net.populations.len();
    let children = children(net);
    let profiles: Vec<CxProfile> = (0..n).map(|p| profile(net, &children, p, &dynamics[p])).collect();
    let root = roots(net);
    // Breadth-first order of tree roots over the (undirected) connection graph.
    let mut adj = vec![BTreeSet::new(); n];
    for c in &net.connections {
        if let Node::Population(f) = c.from {
            adj[root[f]].insert(root[c.to]);
            adj[root[c.to]].insert(root[f]);
        }
    }
    let mut order = Vec::new();
    let mut seen = vec![false; n];
    for &start in &root {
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
    let board = net.chips as usize * spec::CORES_PER_CHIP;
    let total: u64 = net.populations.iter().map(|p| u64::from(p.size)).sum();
    if total > (board * spec::MAX_COMPARTMENTS) as u64 {
        return Err(too_big(net, total.div_ceil(spec::MAX_COMPARTMENTS as u64) as usize, board, "at least "));
    }
    let pinned: BTreeSet<usize> = net.populations.iter().filter_map(|p| p.core).collect();
    // Open cores: one per pinned core, and one per set of voltage limits.
    let mut open: BTreeMap<Group, OpenCore> = BTreeMap::new();
    let mut next_free = 0usize;
    let mut assigned: BTreeMap<usize, Vec<(usize, u32)>> = BTreeMap::new();
    for &r in &order {
        let (group, limits) = unit_group(net, &children, r)?;
        for i in 0..net.populations[r].size {
            let mut unit = Vec::new();
            unit_of(&children, r, i, &mut unit);
            let core = loop {
                let oc = match open.entry(group) {
                    std::collections::btree_map::Entry::Occupied(o) => o.into_mut(),
                    std::collections::btree_map::Entry::Vacant(v) => {
                        let core = match group {
                            Group::Pinned(c) => c,
                            Group::Free(..) => {
                                while pinned.contains(&next_free) || assigned.contains_key(&next_free) {
                                    next_free += 1;
                                }
                                next_free
                            }
                        };
                        assigned.entry(core).or_default();
                        v.insert(OpenCore { core, fill: CoreFill::default(), limits })
                    }
                };
                if oc.limits != limits {
                    let p = &net.populations[r];
                    return Err(NetlistError::new(
                        &p.loc,
                        format!("population '{}'", p.name),
                        format!(
                            "is pinned to core {} with pos_vm_limit {} / neg_vm_limit {}, but the core's other \
                             populations have {} / {}; a core has one pair",
                            oc.core, limits.0, limits.1, oc.limits.0, oc.limits.1
                        ),
                    ));
                }
                let fresh = oc.fill.compartments == 0;
                let mut trial = std::mem::take(&mut oc.fill);
                add_unit(&mut trial, &unit, &profiles, dynamics, &incoming);
                match trial.breaks() {
                    None => {
                        oc.fill = trial;
                        break oc.core;
                    }
                    Some((limit, used, max)) if fresh || matches!(group, Group::Pinned(_)) => {
                        let p = &net.populations[r];
                        let what = if fresh {
                            format!("compartment {i} alone needs {used} {limit}; a core has {max}")
                        } else {
                            format!(
                                "does not fit its pinned core {}: compartment {i} brings {limit} to {used} (of {max})",
                                oc.core
                            )
                        };
                        return Err(NetlistError::new(&p.loc, format!("population '{}'", p.name), what));
                    }
                    Some(_) => {
                        // Close this core; the loop opens the next one for the unit.
                        open.remove(&group);
                    }
                }
            };
            assigned.get_mut(&core).expect("opened").extend(unit);
        }
    }
    let used = assigned.values().filter(|l| !l.is_empty()).count();
    if assigned.keys().next_back().is_some_and(|&c| c >= board) {
        return Err(too_big(net, used, board, ""));
    }
    let mut slots: Vec<Vec<Slot>> =
        net.populations.iter().map(|p| vec![Slot { core: 0, cx: 0 }; p.size as usize]).collect();
    let mut cores = BTreeMap::new();
    for (core, mut list) in assigned {
        if list.is_empty() {
            continue;
        }
        // Rule 4: plain compartments first (stable, so trees stay children-first).
        list.sort_by_key(|&(p, _)| in_tree(net, &children, p));
        for (k, &(p, i)) in list.iter().enumerate() {
            slots[p][i as usize] = Slot { core, cx: k as u16 };
        }
        // A core's compartments share its populations' limits (the groups
        // saw to that); its delay slots follow its longest incoming delay.
        let first = &net.populations[list[0].0];
        let max_delay = list.iter().filter_map(|u| incoming.get(u)).flatten().map(|e| e.delay).max().unwrap_or(0);
        cores.insert(
            core,
            CoreShared {
                pos_vm_limit: first.pos_vm_limit,
                neg_vm_limit: first.neg_vm_limit,
                delay_slots: delay_slots(max_delay),
            },
        );
    }
    Ok(Layout { slots, cores })
}

/// Which cores a unit may go to: its pinned core, or any core with its voltage limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Group {
    Pinned(usize),
    Free(PosVmLimit, NegVmLimit),
}

/// Each population's tree root, each walk stopping at the first population
/// whose root is known (linear even for a chain as long as the netlist).
fn roots(net: &Network) -> Vec<usize> {
    let mut root: Vec<Option<usize>> = vec![None; net.populations.len()];
    for start in 0..root.len() {
        let mut path = Vec::new();
        let mut p = start;
        let r = loop {
            if let Some(r) = root[p] {
                break r;
            }
            path.push(p);
            match net.populations[p].parent {
                Some(q) => p = q,
                None => break p,
            }
        };
        for q in path {
            root[q] = Some(r);
        }
    }
    root.into_iter().map(|r| r.expect("every population walked")).collect()
}

/// The group of the tree rooted at `root`: every member agrees on its pin and limits.
fn unit_group(
    net: &Network,
    children: &[Vec<usize>],
    root: usize,
) -> Result<(Group, (PosVmLimit, NegVmLimit)), NetlistError> {
    let r = &net.populations[root];
    let limits = (r.pos_vm_limit, r.neg_vm_limit);
    let mut stack = vec![root];
    while let Some(p) = stack.pop() {
        let q = &net.populations[p];
        if (q.pos_vm_limit, q.neg_vm_limit) != limits || (q.core.is_some() && q.core != r.core) {
            return Err(NetlistError::new(
                &q.loc,
                format!("population '{}'", q.name),
                format!(
                    "is in the tree of '{}' but differs in core or voltage limits; a tree shares one core, so set them on the root",
                    r.name
                ),
            ));
        }
        stack.extend(&children[p]);
    }
    Ok((r.core.map_or(Group::Free(limits.0, limits.1), Group::Pinned), limits))
}

fn too_big(net: &Network, cores: usize, board: usize, bound: &str) -> NetlistError {
    let total: u64 = net.populations.iter().map(|p| u64::from(p.size)).sum();
    NetlistError::new(
        &crate::error::Loc { file: net.file.clone(), line: 1, column: 1 },
        format!("network '{}'", net.name),
        format!(
            "does not fit: {total} compartments need {bound}{cores} cores; the board has {} chip(s) × {} = {board} cores",
            net.chips,
            spec::CORES_PER_CHIP
        ),
    )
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
            fill.add_synapse(e);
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
