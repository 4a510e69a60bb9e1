//! The resource report of an image: per core and in total, compartments,
//! synapses (connections), input and output axons, synapse memory, cores
//! and chips (`netlist report`).

use serde::Serialize;

use chip::Image;

/// One core's resources.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CoreReport {
    /// Chip index.
    pub chip: u16,
    /// Core index in the chip.
    pub core: u8,
    /// Compartments.
    pub compartments: usize,
    /// Synapses.
    pub synapses: usize,
    /// Input axons.
    pub input_axons: usize,
    /// Output axons.
    pub output_axons: usize,
    /// 64-bit words of synapse memory used.
    pub synapse_words: u32,
    /// Bytes of synapse memory used.
    pub synapse_bytes: u32,
    /// Share of the core's 128 KB synapse memory used, in percent.
    pub synapse_memory_pct: f64,
}

/// The whole image's resources.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResourceReport {
    /// Network name.
    pub name: String,
    /// Compartments.
    pub compartments: usize,
    /// Connections: synapses (stack links inside trees are not synapses).
    pub connections: usize,
    /// Input axons.
    pub input_axons: usize,
    /// Output axons.
    pub output_axons: usize,
    /// Synapse memory in bytes.
    pub synapse_bytes: u64,
    /// Cores used.
    pub cores: usize,
    /// Chips used.
    pub chips: usize,
    /// Per core.
    pub per_core: Vec<CoreReport>,
    /// Bias ports the host writes, in port order.
    pub bias_ports: Vec<Named>,
    /// Spike probes the host reads, in port order.
    pub spike_probes: Vec<Named>,
    /// Every named compartment (for `--probe` and `--inputs`).
    pub symbols: Vec<Named>,
    /// SNIPs by name, with the channels they use.
    pub snips: Vec<String>,
    /// Channels: name, direction, message words.
    pub channels: Vec<String>,
}

/// A named compartment and its address `chip:core:cx`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Named {
    /// The name.
    pub name: String,
    /// `chip:core:cx`.
    pub address: String,
}

/// Counts an image's resources.
pub fn report(image: &Image) -> ResourceReport {
    let per_core: Vec<CoreReport> = image
        .cores
        .iter()
        .map(|c| {
            let u = c.usage();
            CoreReport {
                chip: c.addr.chip,
                core: c.addr.core,
                compartments: u.compartments,
                synapses: u.synapses,
                input_axons: u.input_axons,
                output_axons: u.output_axons,
                synapse_words: u.synapse_words,
                synapse_bytes: u.synapse_words * 8,
                synapse_memory_pct: 100.0 * u.synapse_words as f64 / chip::spec::SYNAPSE_MEMORY_WORDS as f64,
            }
        })
        .collect();
    let mut chips: Vec<u16> = per_core.iter().map(|c| c.chip).collect();
    chips.sort_unstable();
    chips.dedup();
    ResourceReport {
        name: image.name.clone(),
        compartments: per_core.iter().map(|c| c.compartments).sum(),
        connections: per_core.iter().map(|c| c.synapses).sum(),
        input_axons: per_core.iter().map(|c| c.input_axons).sum(),
        output_axons: per_core.iter().map(|c| c.output_axons).sum(),
        synapse_bytes: per_core.iter().map(|c| c.synapse_bytes as u64).sum(),
        cores: per_core.len(),
        chips: chips.len(),
        per_core,
        bias_ports: named(&image.bias_ports),
        spike_probes: named(&image.spike_probes),
        symbols: named(&image.symbols),
        snips: image.snips.clone(),
        channels: image
            .channels
            .iter()
            .map(|c| format!("{} ({:?}, {} words × {})", c.name, c.dir, c.message_words, c.slack))
            .collect(),
    }
}

fn named(list: &[chip::image::Symbol]) -> Vec<Named> {
    list.iter().map(|s| Named { name: s.name.clone(), address: chip::probe::addr_label(s.cx) }).collect()
}

impl std::fmt::Display for ResourceReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{}: {} compartments, {} connections on {} core(s) of {} chip(s)",
            self.name, self.compartments, self.connections, self.cores, self.chips
        )?;
        writeln!(
            f,
            "{:>5} {:>5} {:>13} {:>9} {:>11} {:>12} {:>15}",
            "chip", "core", "compartments", "synapses", "input axons", "output axons", "synapse memory"
        )?;
        for c in &self.per_core {
            writeln!(
                f,
                "{:>5} {:>5} {:>13} {:>9} {:>11} {:>12} {:>9} B {:>3.1}%",
                c.chip,
                c.core,
                c.compartments,
                c.synapses,
                c.input_axons,
                c.output_axons,
                c.synapse_bytes,
                c.synapse_memory_pct
            )?;
        }
        if !self.snips.is_empty() {
            writeln!(f, "SNIPs: {}; channels: {}", self.snips.join(", "), self.channels.join(", "))?;
        }
        for (title, list) in [
            ("bias ports (host writes; chipemu run --inputs)", &self.bias_ports),
            ("spike probes (host reads)", &self.spike_probes),
            ("compartments (chipemu run --probe)", &self.symbols),
        ] {
            writeln!(f, "{title}: {}", list.len())?;
            for n in list {
                writeln!(f, "  {:<32} {}", n.name, n.address)?;
            }
        }
        Ok(())
    }
}
