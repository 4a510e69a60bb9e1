//! From a resolved network to a chip image: discretize, place, then lay out
//! each core's compartments, synapse lists, axons, ports and SNIP channels.
//! The image's limits and format belong to the chip crate, which validates
//! the result.

use std::collections::BTreeMap;

use crate::discretize::{self, ChipDynamics, ChipWeight, Report};
use crate::error::{Loc, NetlistError};
use crate::formats::Kinds;
use crate::netlist::{Joint, Network, Node, Wiring};
use crate::place::{self, Edge, Slot};
use chip::image::{ChannelSpec, Compression, CoreImage, CxCfg, Image, Stimulus, Symbol, Synapse, SynapseFormat};
use chip::types::{AxonAddr, CoreAddr, CxAddr, Delay};
use chip::{spec, SnipRegistry};

/// A compiled network.
#[derive(Debug, Clone)]
pub struct Compiled {
    /// The chip image.
    pub image: Image,
    /// The discretization scale and deviations.
    pub report: Report,
    /// The arm's joints the netlist declares (empty if none).
    pub joints: Vec<Joint>,
}

/// An input axon: (target core, source compartment or source neuron).
type AxonKey = (usize, (Node, u32));

/// Channel slack for SNIP channels (nengo-loihi's, spec §5).
const CHANNEL_SLACK: u32 = 16;

fn core_addr(core: usize) -> CoreAddr {
    CoreAddr::new((core / spec::CORES_PER_CHIP) as u16, (core % spec::CORES_PER_CHIP) as u8)
}

/// Every synapse of the network, with its weight discretized.
pub fn edges(net: &Network, scale: f64, report: &mut Report) -> Result<Vec<Edge>, NetlistError> {
    let mut out = Vec::new();
    for c in &net.connections {
        let from_size = match c.from {
            Node::Population(p) => net.populations[p].size,
            Node::Source(s) => net.sources[s].size,
        };
        let to_size = net.populations[c.to].size;
        let edge = |i: u32, j: u32, weight, delay| Edge { from: (c.from, i), to: (c.to, j), weight, delay };
        match &c.wiring {
            Wiring::OneToOne(w) => {
                let w = discretize::weight(w, scale, &c.label, &c.loc, report)?;
                out.extend((0..from_size).map(|i| edge(i, i, w, c.delay)));
            }
            Wiring::AllToAll(w) => {
                let w = discretize::weight(w, scale, &c.label, &c.loc, report)?;
                out.extend(
                    (0..from_size).flat_map(|i| (0..to_size).map(move |j| (i, j))).map(|(i, j)| edge(i, j, w, c.delay)),
                );
            }
            Wiring::Explicit(list) => {
                let ws = discretize::synapse_weights(list, scale, &c.label, &c.loc, c.small_weights, report)?;
                out.extend(list.iter().zip(ws).filter_map(|(s, w)| Some(edge(s.pre, s.post, w?, s.delay))));
            }
        }
    }
    Ok(out)
}

/// Compiles a resolved network into a validated image.
pub fn compile(net: &Network) -> Result<Compiled, NetlistError> {
    let scale = discretize::choose_scale(net);
    let mut report = Report { scale, deviations: Vec::new() };
    let dynamics: Vec<ChipDynamics> = net
        .populations
        .iter()
        .map(|p| discretize::dynamics(&p.dynamics, scale, &format!("population '{}'", p.name), &p.loc, &mut report))
        .collect::<Result<_, _>>()?;
    let edges = edges(net, scale, &mut report)?;
    let layout = place::place(net, &dynamics, &edges)?;
    let children = place::children(net);

    let mut image = Image::new(net.name.clone(), net.chips);
    // Board core number → index in `cores`.
    let index: BTreeMap<usize, usize> = layout.cores.keys().enumerate().map(|(k, &c)| (c, k)).collect();
    let mut cores: Vec<CoreImage> = layout
        .cores
        .iter()
        .map(|(&c, shared)| CoreImage {
            pos_vm_limit: shared.pos_vm_limit,
            neg_vm_limit: shared.neg_vm_limit,
            delay_slots: shared.delay_slots,
            ..CoreImage::new(core_addr(c))
        })
        .collect();
    // Compartments, in slot order on each core.
    let mut by_slot: Vec<BTreeMap<u16, (usize, u32)>> = vec![BTreeMap::new(); cores.len()];
    for (p, slots) in layout.slots.iter().enumerate() {
        for (i, s) in slots.iter().enumerate() {
            by_slot[index[&s.core]].insert(s.cx, (p, i as u32));
        }
    }
    for (c, slots) in by_slot.iter().enumerate() {
        for (&cx, &(p, i)) in slots {
            let d = &dynamics[p];
            let prof = place::profile(net, &children, p, d);
            let core = &mut cores[c];
            let cx_profile = core.profile(prof);
            let vth_profile = core.threshold(d.vth_mant);
            core.compartments.push(CxCfg { bias_mant: d.bias_mant, bias_exp: d.bias_exp, cx_profile, vth_profile });
            let pop = &net.populations[p];
            let name = if pop.size == 1 { pop.name.clone() } else { format!("{}[{i}]", pop.name) };
            image.symbols.push(Symbol { name, cx: CxAddr { core: cores[c].addr, cx } });
        }
    }
    // One input axon per (source compartment, target core), holding all its synapses there.
    let mut lists: BTreeMap<AxonKey, Vec<(Slot, ChipWeight, u8)>> = BTreeMap::new();
    let mut kinds: Vec<Kinds> = vec![Kinds::default(); cores.len()];
    for e in &edges {
        let to = layout.slots[e.to.0][e.to.1 as usize];
        let c = index[&to.core];
        kinds[c].add(e.weight);
        lists.entry((c, e.from)).or_default().push((to, e.weight, e.delay));
    }
    let mut axon_of: BTreeMap<AxonKey, u16> = BTreeMap::new();
    for ((core, from), syns) in &mut lists {
        syns.sort_by_key(|(s, _, _)| s.cx);
        let c = &mut cores[*core];
        let index_bits = spec::SPARSE_INDEX_BITS_ALLOWED
            .iter()
            .copied()
            .find(|&b| (c.compartments.len().max(1) - 1) >> b == 0)
            .expect("1024 compartments fit 12 bits");
        let delay_bits =
            (0..=spec::DELAY_BITS_MAX).find(|&b| (c.delay_slots as u32 - 2) >> b == 0).unwrap_or(spec::DELAY_BITS_MAX);
        let synapses = syns
            .iter()
            .map(|&(slot, w, delay)| {
                let format = c.format(SynapseFormat {
                    weight_bits: spec::WEIGHT_MANT_BITS,
                    sign: kinds[*core].sign_mode(w),
                    weight_exp: w.exp,
                    delay_bits,
                    compression: Compression::Sparse { index_bits },
                });
                Synapse {
                    target: slot.cx,
                    weight_mant: w.mant,
                    delay: Delay::new(delay).expect("checked when parsed"),
                    format,
                }
            })
            .collect();
        axon_of.insert((*core, *from), c.add_input_axon(synapses));
    }
    // Output axons from compartments; stimuli from spike sources.
    for (&(core, (from, i)), &axon) in &axon_of {
        let target = AxonAddr { core: cores[core].addr, axon };
        match from {
            Node::Population(p) => {
                let src = layout.slots[p][i as usize];
                cores[index[&src.core]].connect(src.cx, target);
            }
            Node::Source(s) => {
                for &(time, _) in net.sources[s].spikes.iter().filter(|&&(_, n)| n == i) {
                    image.stimuli.push(Stimulus { time, axon: target });
                }
            }
        }
    }
    image.stimuli.sort_by_key(|s| s.time);
    // Host ports.
    for (list, ports) in [(&mut image.bias_ports, &net.inputs), (&mut image.spike_probes, &net.outputs)] {
        for port in ports {
            let pop = &net.populations[port.population];
            for (i, s) in layout.slots[port.population].iter().enumerate() {
                let name = if pop.size == 1 { port.name.clone() } else { format!("{}[{i}]", port.name) };
                list.push(Symbol { name, cx: CxAddr { core: core_addr(s.core), cx: s.cx } });
            }
        }
    }
    image.cores = cores;
    attach_snips(net, &mut image)?;
    image.validate().map_err(|e| {
        NetlistError::new(
            &Loc { file: net.file.clone(), line: 1, column: 1 },
            format!("network '{}'", net.name),
            format!("does not fit the chip: {e}"),
        )
    })?;
    Ok(Compiled { image, report, joints: net.joints.clone() })
}

/// Adds the SNIPs and the channels they declare, sized for the image's ports.
fn attach_snips(net: &Network, image: &mut Image) -> Result<(), NetlistError> {
    let registry = SnipRegistry::builtin();
    for name in &net.snips {
        let snip = registry.create(name).ok_or_else(|| {
            NetlistError::new(
                &Loc { file: net.file.clone(), line: 1, column: 1 },
                "network",
                format!("SNIP '{name}' is not registered (known: {})", registry.names().collect::<Vec<_>>().join(", ")),
            )
        })?;
        for (channel, dir) in snip.channels() {
            // Header of 3 words plus 3 words per bias port in, 1 per probe out.
            let words = match dir {
                chip::image::ChannelDir::ToChip => 3 + 3 * image.bias_ports.len(),
                chip::image::ChannelDir::ToHost => 3 + image.spike_probes.len(),
            };
            image.channels.push(ChannelSpec {
                name: channel.into(),
                dir,
                message_words: words as u32,
                slack: CHANNEL_SLACK,
            });
        }
        image.snips.push(name.clone());
    }
    Ok(())
}
