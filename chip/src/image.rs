//! A chip image: everything the chip holds for one network (compartment
//! configuration, profiles, synapse lists, axons, SNIP names, host ports),
//! the per-core limits it must respect (spec §3), and its file format.
//!
//! File layout (all integers little-endian):
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 8 | magic `CHIPEMU\0` |
//! | 8 | 4 | format version ([`FORMAT_VERSION`]) |
//! | 12 | 8 | payload length in bytes |
//! | 20 | 4 | CRC-32 of the payload |
//! | 24 | n | payload: the [`Image`], bincode 2 standard configuration |

use serde::{Deserialize, Serialize};
use std::path::Path;

use crate::spec;
use crate::tree::{JoinOp, StackIn, StackOut, ThresholdBehavior};
use crate::types::{
    AxonAddr, BiasExp, BiasMant, CoreAddr, CxAddr, Decay, Delay, NegVmLimit, PosVmLimit, RefractDelay, VthMant,
    WeightExp,
};

/// First bytes of every image file.
pub const MAGIC: [u8; 8] = *b"CHIPEMU\0";
/// Version of the image layout; bumped on any change to [`Image`].
pub const FORMAT_VERSION: u32 = 1;
const HEADER_LEN: usize = 24;
/// Largest image file [`Image::load`] reads, bytes.
pub const MAX_IMAGE_BYTES: u64 = 1 << 30;

/// Text with a TOML table header or key at the start of a line.
fn looks_like_toml(bytes: &[u8]) -> bool {
    let Ok(text) = std::str::from_utf8(&bytes[..bytes.len().min(4096)]) else {
        return false;
    };
    text.lines().map(str::trim).any(|l| l.starts_with('[') || (l.contains('=') && !l.starts_with('#')))
}

/// Why an image was refused.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// The file could not be read or written.
    #[error("{path}: {err}")]
    Io {
        /// The file.
        path: String,
        /// What the OS said.
        err: std::io::Error,
    },
    /// An image file that was refused: the file, and why.
    #[error("{path}: {error}")]
    File {
        /// The file.
        path: String,
        /// Why.
        error: Box<ImageError>,
    },
    /// A netlist where an image was expected.
    #[error("{path} is a netlist (TOML), not a chip image: compile it first with `netlist compile {path} -o IMAGE`")]
    Netlist {
        /// The file.
        path: String,
    },
    /// Fewer bytes than the header or the payload length promise.
    #[error("image is truncated: {needed} bytes needed, {found} present")]
    Truncated {
        /// Bytes the header promises.
        needed: usize,
        /// Bytes present.
        found: usize,
    },
    /// Not an image file at all.
    #[error("not a chipemu image (bad magic number {found:02x?})")]
    BadMagic {
        /// The first bytes found.
        found: Vec<u8>,
    },
    /// An image from another version of the format.
    #[error("image format version {found} is not supported (this chipemu reads version {expected})")]
    Version {
        /// Version in the file.
        found: u32,
        /// Version this build reads.
        expected: u32,
    },
    /// The payload does not match its checksum: the file is corrupted.
    #[error("image is corrupted: checksum {found:#010x} does not match {expected:#010x}")]
    Checksum {
        /// Checksum in the header.
        expected: u32,
        /// Checksum of the bytes present.
        found: u32,
    },
    /// The checksum matched but the payload does not decode.
    #[error("image payload does not decode: {0}")]
    Decode(String),
    /// A per-core limit of spec §3 is exceeded.
    #[error("{core}: {limit} exceeds the chip's limit ({used} used, {max} available)")]
    Limit {
        /// The core.
        core: CoreAddr,
        /// The limit's name.
        limit: &'static str,
        /// What the image asks for.
        used: u64,
        /// What the core has.
        max: u64,
    },
    /// An element breaks a rule of the chip.
    #[error("{element}: {rule}")]
    Invalid {
        /// The culprit, e.g. "chip 0 core 3 cx 17".
        element: String,
        /// The rule it broke.
        rule: String,
    },
}

impl ImageError {
    fn invalid(element: impl ToString, rule: impl ToString) -> Self {
        Self::Invalid { element: element.to_string(), rule: rule.to_string() }
    }
}

/// A whole network as the chip holds it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Image {
    /// A name for people (the netlist's name).
    pub name: String,
    /// Chips on the board the image is laid out for.
    pub chips: u16,
    /// The cores in use; the others stay idle.
    pub cores: Vec<CoreImage>,
    /// SNIPs to run, by registered name (images never carry code).
    pub snips: Vec<String>,
    /// Channels between the host and the SNIPs.
    pub channels: Vec<ChannelSpec>,
    /// Named compartments, for probes and people.
    pub symbols: Vec<Symbol>,
    /// Compartments whose biases the host writes (bias ports), in port order.
    pub bias_ports: Vec<Symbol>,
    /// Compartments whose spike counts the host reads (spike probes), in port order.
    pub spike_probes: Vec<Symbol>,
    /// Spikes injected into input axons at given steps (spike sources).
    pub stimuli: Vec<Stimulus>,
}

/// A named compartment.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Symbol {
    /// Its name.
    pub name: String,
    /// Where it is.
    pub cx: CxAddr,
}

/// A spike that reaches `axon` as if a compartment had fired at step `time`:
/// it adds to the targets' u at step `time + 1 + delay` (spec §1 step 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Stimulus {
    /// The step the spike is stamped with (steps count from 1).
    pub time: u32,
    /// The input axon it enters.
    pub axon: AxonAddr,
}

/// Which way a channel carries messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ChannelDir {
    /// Host writes, SNIP reads.
    ToChip,
    /// SNIP writes, host reads.
    ToHost,
}

/// A named FIFO between the host and the management core (spec §5).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChannelSpec {
    /// Its name.
    pub name: String,
    /// Direction.
    pub dir: ChannelDir,
    /// Largest message, in 32-bit words.
    pub message_words: u32,
    /// Messages buffered before a write is refused.
    pub slack: u32,
}

/// One core's configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CoreImage {
    /// Where the core is.
    pub addr: CoreAddr,
    /// Voltage ceiling shared by the core's compartments (§1).
    pub pos_vm_limit: PosVmLimit,
    /// Voltage floor shared by the core's compartments (§1).
    pub neg_vm_limit: NegVmLimit,
    /// Dendritic accumulator slots per compartment: 8, 16, 32 or 64 (§3).
    pub delay_slots: u16,
    /// Compartment profiles (≤ 32).
    pub cx_profiles: Vec<CxProfile>,
    /// Threshold profiles (≤ 8).
    pub vth_profiles: Vec<VthMant>,
    /// Synapse formats (≤ 8).
    pub synapse_formats: Vec<SynapseFormat>,
    /// Compartments in index order (≤ 1024); tree children before parents.
    pub compartments: Vec<CxCfg>,
    /// Input axons: each heads a synapse list (≤ 4096).
    pub input_axons: Vec<InputAxon>,
    /// Output axons: each sends a compartment's spikes to an input axon (≤ 4096).
    pub output_axons: Vec<OutputAxon>,
}

/// Dynamics shared by compartments that use the same profile (§1, §2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct CxProfile {
    /// Current decay register.
    pub decay_u: Decay,
    /// Voltage decay register.
    pub decay_v: Decay,
    /// Refractory delay.
    pub refract_delay: RefractDelay,
    /// How popped child values join this compartment's input.
    pub join_op: JoinOp,
    /// How many child values this compartment pops.
    pub stack_in: StackIn,
    /// What this compartment pushes for its parent.
    pub stack_out: StackOut,
    /// Spike and reset, or pass the threshold condition to the parent.
    pub threshold: ThresholdBehavior,
}

impl CxProfile {
    /// A plain LIF soma: no tree, spike and reset.
    pub fn lif(decay_u: Decay, decay_v: Decay, refract_delay: RefractDelay) -> Self {
        Self {
            decay_u,
            decay_v,
            refract_delay,
            join_op: JoinOp::Skip,
            stack_in: StackIn::Skip,
            stack_out: StackOut::Skip,
            threshold: ThresholdBehavior::SpikeAndReset,
        }
    }
}

/// One compartment's own registers (`cxCfg`, §1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct CxCfg {
    /// Bias mantissa.
    pub bias_mant: BiasMant,
    /// Bias exponent.
    pub bias_exp: BiasExp,
    /// Index into the core's compartment profiles.
    pub cx_profile: u8,
    /// Index into the core's threshold profiles.
    pub vth_profile: u8,
}

/// Which signs a synapse format's weights may take (§3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum SignMode {
    /// 0 … 255.
    Excitatory,
    /// −256 … 0.
    Inhibitory,
    /// −256 … 254; one bit goes to the sign.
    Mixed,
}

/// How a synapse list stores its targets (§3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Compression {
    /// Each synapse stores its target index in `index_bits` bits.
    Sparse {
        /// One of 6 … 12.
        index_bits: u8,
    },
    /// Targets are consecutive compartments; no index is stored.
    Dense,
}

/// A synapse format (§3): precision, sign, exponent and layout of weights.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct SynapseFormat {
    /// Stored weight bits: 1, 2, 3, 4, 5, 6 or 8.
    pub weight_bits: u8,
    /// Allowed signs.
    pub sign: SignMode,
    /// Weight exponent shared by the format's synapses.
    pub weight_exp: WeightExp,
    /// Bits of the delay field, 0 … 6.
    pub delay_bits: u8,
    /// Target layout.
    pub compression: Compression,
}

impl SynapseFormat {
    /// The low mantissa bits this format drops: `8 − weight_bits + mixed` (§3).
    pub fn dropped_bits(&self) -> u32 {
        spec::WEIGHT_MANT_BITS as u32 - self.weight_bits as u32 + u32::from(self.sign == SignMode::Mixed)
    }

    /// Checks that `mant` is storable in this format.
    pub fn check_mant(&self, mant: i16) -> Result<(), String> {
        let (lo, hi) = match self.sign {
            SignMode::Excitatory => (0, 255),
            SignMode::Inhibitory => (-256, 0),
            SignMode::Mixed => (-256, 254),
        };
        if !(lo..=hi).contains(&mant) {
            return Err(format!("weight mantissa {mant} is outside {lo}..={hi} for {:?} weights", self.sign));
        }
        let step = 1i16 << self.dropped_bits();
        if mant % step != 0 {
            return Err(format!(
                "weight mantissa {mant} is not a multiple of {step} ({} weight bits, {:?})",
                self.weight_bits, self.sign
            ));
        }
        Ok(())
    }

    /// Bits one synapse of this format uses in synapse memory (§3).
    pub fn synapse_bits(&self) -> u32 {
        let index = match self.compression {
            Compression::Sparse { index_bits } => index_bits as u32,
            Compression::Dense => 0,
        };
        self.weight_bits as u32 + self.delay_bits as u32 + index
    }
}

/// One synapse: target compartment in this core, weight mantissa, delay.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Synapse {
    /// Target compartment index in the core.
    pub target: u16,
    /// Signed weight mantissa (range set by the format).
    pub weight_mant: i16,
    /// Synaptic delay.
    pub delay: Delay,
    /// Index into the core's synapse formats.
    pub format: u8,
}

/// An input axon and the synapse list it heads.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct InputAxon {
    /// The synapses a spike on this axon reaches. Runs of one format form
    /// segments of at most 64 synapses.
    pub synapses: Vec<Synapse>,
}

/// An output axon: spikes of `source` travel to `target`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct OutputAxon {
    /// Source compartment index in this core.
    pub source: u16,
    /// Destination input axon, on any core of the board.
    pub target: AxonAddr,
}

/// Resource use of one core, as the chip counts it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct CoreUsage {
    /// Compartments.
    pub compartments: usize,
    /// Synapses over all input axons.
    pub synapses: usize,
    /// Input axons.
    pub input_axons: usize,
    /// Output axons.
    pub output_axons: usize,
    /// 64-bit words of synapse memory.
    pub synapse_words: u32,
}

impl CoreImage {
    /// An empty core with the widest voltage range and 8 delay slots.
    pub fn new(addr: CoreAddr) -> Self {
        Self {
            addr,
            pos_vm_limit: PosVmLimit::new(spec::POS_VM_LIMIT_MAX).expect("in range"),
            neg_vm_limit: NegVmLimit::new(spec::NEG_VM_LIMIT_MAX).expect("in range"),
            delay_slots: spec::DELAY_SLOTS_ALLOWED[0],
            cx_profiles: Vec::new(),
            vth_profiles: Vec::new(),
            synapse_formats: Vec::new(),
            compartments: Vec::new(),
            input_axons: Vec::new(),
            output_axons: Vec::new(),
        }
    }

    /// Index of `p` among the core's profiles, adding it if new.
    pub fn profile(&mut self, p: CxProfile) -> u8 {
        index_of_or_push(&mut self.cx_profiles, p)
    }

    /// Index of `vth` among the core's threshold profiles, adding it if new.
    pub fn threshold(&mut self, vth: VthMant) -> u8 {
        index_of_or_push(&mut self.vth_profiles, vth)
    }

    /// Index of `f` among the core's synapse formats, adding it if new.
    pub fn format(&mut self, f: SynapseFormat) -> u8 {
        index_of_or_push(&mut self.synapse_formats, f)
    }

    /// Appends a compartment and returns its index.
    pub fn add_cx(&mut self, profile: CxProfile, vth: VthMant, bias_mant: BiasMant, bias_exp: BiasExp) -> u16 {
        let cx_profile = self.profile(profile);
        let vth_profile = self.threshold(vth);
        self.compartments.push(CxCfg { bias_mant, bias_exp, cx_profile, vth_profile });
        (self.compartments.len() - 1) as u16
    }

    /// Appends an input axon with `synapses` and returns its index.
    pub fn add_input_axon(&mut self, synapses: Vec<Synapse>) -> u16 {
        self.input_axons.push(InputAxon { synapses });
        (self.input_axons.len() - 1) as u16
    }

    /// Sends compartment `source`'s spikes to input axon `target`.
    pub fn connect(&mut self, source: u16, target: AxonAddr) {
        self.output_axons.push(OutputAxon { source, target });
    }

    /// Synapse-memory words the core's lists take: each run of one format is
    /// cut into segments of ≤ 64 synapses; a segment costs a 10-bit header
    /// plus its synapses' bits, rounded up to 64-bit words (§3).
    pub fn synapse_words(&self) -> u32 {
        let mut words = 0u32;
        for axon in &self.input_axons {
            for run in axon.synapses.chunk_by(|a, b| a.format == b.format) {
                let Some(fmt) = self.synapse_formats.get(run[0].format as usize) else {
                    continue; // reported by validate()
                };
                for seg in run.chunks(spec::SEGMENT_MAX_SYNAPSES) {
                    let bits = spec::SEGMENT_HEADER_BITS + seg.len() as u32 * fmt.synapse_bits();
                    words += bits.div_ceil(spec::SYNAPSE_WORD_BITS);
                }
            }
        }
        words
    }

    /// What the core uses of each limited resource.
    pub fn usage(&self) -> CoreUsage {
        CoreUsage {
            compartments: self.compartments.len(),
            synapses: self.input_axons.iter().map(|a| a.synapses.len()).sum(),
            input_axons: self.input_axons.len(),
            output_axons: self.output_axons.len(),
            synapse_words: self.synapse_words(),
        }
    }

    fn check_limits(&self) -> Result<(), ImageError> {
        let u = self.usage();
        let limits: [(&'static str, u64, u64); 7] = [
            ("compartments", u.compartments as u64, spec::MAX_COMPARTMENTS as u64),
            ("compartment profiles", self.cx_profiles.len() as u64, spec::MAX_CX_PROFILES as u64),
            ("threshold profiles", self.vth_profiles.len() as u64, spec::MAX_VTH_PROFILES as u64),
            ("synapse formats", self.synapse_formats.len() as u64, spec::MAX_SYNAPSE_FORMATS as u64),
            ("input axons", u.input_axons as u64, spec::MAX_INPUT_AXONS as u64),
            ("output axons", u.output_axons as u64, spec::MAX_OUTPUT_AXONS as u64),
            ("synapse memory (64-bit words)", u.synapse_words as u64, spec::SYNAPSE_MEMORY_WORDS as u64),
        ];
        for (limit, used, max) in limits {
            if used > max {
                return Err(ImageError::Limit { core: self.addr, limit, used, max });
            }
        }
        if !spec::DELAY_SLOTS_ALLOWED.contains(&self.delay_slots) {
            return Err(ImageError::invalid(
                self.addr,
                format!("delay_slots {} is not one of {:?}", self.delay_slots, spec::DELAY_SLOTS_ALLOWED),
            ));
        }
        let acc = u.compartments as u64 * self.delay_slots as u64;
        if acc > spec::DELAY_ACCUMULATORS as u64 {
            return Err(ImageError::Limit {
                core: self.addr,
                limit: "dendritic accumulators (compartments × delay slots)",
                used: acc,
                max: spec::DELAY_ACCUMULATORS as u64,
            });
        }
        Ok(())
    }

    fn check_elements(&self) -> Result<(), ImageError> {
        let n_cx = self.compartments.len();
        let core = self.addr;
        for (i, fmt) in self.synapse_formats.iter().enumerate() {
            let el = format!("{core} synapse format {i}");
            if !spec::WEIGHT_BITS_ALLOWED.contains(&fmt.weight_bits) {
                return Err(ImageError::invalid(
                    el,
                    format!("weight_bits {} is not one of {:?}", fmt.weight_bits, spec::WEIGHT_BITS_ALLOWED),
                ));
            }
            if fmt.delay_bits > spec::DELAY_BITS_MAX {
                return Err(ImageError::invalid(
                    el,
                    format!("delay_bits {} exceeds {}", fmt.delay_bits, spec::DELAY_BITS_MAX),
                ));
            }
            if let Compression::Sparse { index_bits } = fmt.compression {
                if !spec::SPARSE_INDEX_BITS_ALLOWED.contains(&index_bits) {
                    return Err(ImageError::invalid(
                        el,
                        format!("index_bits {index_bits} is not one of {:?}", spec::SPARSE_INDEX_BITS_ALLOWED),
                    ));
                }
            }
        }
        for (i, cx) in self.compartments.iter().enumerate() {
            let el = CxAddr { core, cx: i as u16 };
            if cx.cx_profile as usize >= self.cx_profiles.len() {
                return Err(ImageError::invalid(
                    el,
                    format!(
                        "compartment profile {} does not exist ({} defined)",
                        cx.cx_profile,
                        self.cx_profiles.len()
                    ),
                ));
            }
            if cx.vth_profile as usize >= self.vth_profiles.len() {
                return Err(ImageError::invalid(
                    el,
                    format!(
                        "threshold profile {} does not exist ({} defined)",
                        cx.vth_profile,
                        self.vth_profiles.len()
                    ),
                ));
            }
        }
        let max_delay = self.delay_slots.saturating_sub(spec::DELAY_SLOTS_RESERVED);
        for (a, axon) in self.input_axons.iter().enumerate() {
            for (s, syn) in axon.synapses.iter().enumerate() {
                let el = || format!("{core} axon {a} synapse {s}");
                let Some(fmt) = self.synapse_formats.get(syn.format as usize) else {
                    return Err(ImageError::invalid(
                        el(),
                        format!(
                            "synapse format {} does not exist ({} defined)",
                            syn.format,
                            self.synapse_formats.len()
                        ),
                    ));
                };
                if syn.target as usize >= n_cx {
                    return Err(ImageError::invalid(
                        el(),
                        format!("target compartment {} does not exist ({n_cx} on the core)", syn.target),
                    ));
                }
                fmt.check_mant(syn.weight_mant).map_err(|r| ImageError::invalid(el(), r))?;
                let d = syn.delay.get() as u16;
                if d > max_delay {
                    return Err(ImageError::invalid(
                        el(),
                        format!("delay {d} exceeds {max_delay} (the core has {} delay slots)", self.delay_slots),
                    ));
                }
                if d >= 1 << fmt.delay_bits {
                    return Err(ImageError::invalid(
                        el(),
                        format!("delay {d} does not fit the format's {} delay bits", fmt.delay_bits),
                    ));
                }
                match fmt.compression {
                    Compression::Sparse { index_bits } if syn.target as u32 >= 1 << index_bits => {
                        return Err(ImageError::invalid(
                            el(),
                            format!("target {} does not fit {index_bits} index bits", syn.target),
                        ));
                    }
                    Compression::Dense
                        if s > 0
                            && axon.synapses[s - 1].format == syn.format
                            && syn.target != axon.synapses[s - 1].target + 1 =>
                    {
                        return Err(ImageError::invalid(
                            el(),
                            "a dense synapse list must target consecutive compartments",
                        ));
                    }
                    _ => {}
                }
            }
        }
        for (i, out) in self.output_axons.iter().enumerate() {
            if out.source as usize >= n_cx {
                return Err(ImageError::invalid(
                    format!("{core} output axon {i}"),
                    format!("source compartment {} does not exist ({n_cx} on the core)", out.source),
                ));
            }
        }
        crate::tree::check_stack_discipline(self)
    }
}

fn index_of_or_push<T: PartialEq>(list: &mut Vec<T>, item: T) -> u8 {
    match list.iter().position(|x| *x == item) {
        Some(i) => i as u8,
        None => {
            list.push(item);
            (list.len() - 1) as u8
        }
    }
}

impl Image {
    /// An empty image for a board of `chips` chips.
    pub fn new(name: impl Into<String>, chips: u16) -> Self {
        Self {
            name: name.into(),
            chips,
            cores: Vec::new(),
            snips: Vec::new(),
            channels: Vec::new(),
            symbols: Vec::new(),
            bias_ports: Vec::new(),
            spike_probes: Vec::new(),
            stimuli: Vec::new(),
        }
    }

    /// Index of the core at `addr` in [`Image::cores`].
    pub fn core_index(&self, addr: CoreAddr) -> Option<usize> {
        self.cores.iter().position(|c| c.addr == addr)
    }

    /// Checks every limit and rule of the chip. Loading an image runs this.
    pub fn validate(&self) -> Result<(), ImageError> {
        if self.chips == 0 || self.chips as usize > spec::MAX_CHIPS {
            return Err(ImageError::invalid(
                "board",
                format!("{} chips; a board has 1 to {}", self.chips, spec::MAX_CHIPS),
            ));
        }
        // Core address → index, built once: the checks below look a core up
        // for every axon and symbol.
        let mut index = std::collections::HashMap::with_capacity(self.cores.len());
        for (k, core) in self.cores.iter().enumerate() {
            if core.addr.chip >= self.chips || core.addr.core as usize >= spec::CORES_PER_CHIP {
                return Err(ImageError::invalid(
                    core.addr,
                    format!("is not on a board of {} chips × {} cores", self.chips, spec::CORES_PER_CHIP),
                ));
            }
            if index.insert(core.addr, k).is_some() {
                return Err(ImageError::invalid(core.addr, "is configured twice"));
            }
            core.check_limits()?;
            core.check_elements()?;
        }
        for core in &self.cores {
            for (i, out) in core.output_axons.iter().enumerate() {
                self.check_axon_at(index.get(&out.target.core).copied(), out.target)
                    .map_err(|r| ImageError::invalid(format!("{} output axon {i}", core.addr), r))?;
            }
        }
        for (i, s) in self.stimuli.iter().enumerate() {
            self.check_axon_at(index.get(&s.axon.core).copied(), s.axon)
                .map_err(|r| ImageError::invalid(format!("stimulus {i}"), r))?;
            if s.time == 0 {
                return Err(ImageError::invalid(format!("stimulus {i}"), "steps count from 1"));
            }
        }
        for (kind, list) in
            [("symbol", &self.symbols), ("bias port", &self.bias_ports), ("spike probe", &self.spike_probes)]
        {
            for sym in list {
                self.check_cx_at(index.get(&sym.cx.core).copied(), sym.cx)
                    .map_err(|r| ImageError::invalid(format!("{kind} '{}'", sym.name), r))?;
            }
        }
        let mut names = std::collections::HashSet::new();
        for ch in &self.channels {
            if !names.insert(ch.name.as_str()) {
                return Err(ImageError::invalid(format!("channel '{}'", ch.name), "is declared twice"));
            }
            if ch.message_words == 0 || ch.slack == 0 {
                return Err(ImageError::invalid(
                    format!("channel '{}'", ch.name),
                    "message_words and slack must be at least 1",
                ));
            }
        }
        Ok(())
    }

    /// Checks axon `a` on the core at `core` (its index, if configured).
    fn check_axon_at(&self, core: Option<usize>, a: AxonAddr) -> Result<(), String> {
        let core = core.ok_or_else(|| format!("{} is not configured", a.core))?;
        let n = self.cores[core].input_axons.len();
        if a.axon as usize >= n {
            return Err(format!("{a} does not exist ({n} input axons on the core)"));
        }
        Ok(())
    }

    /// Checks that `cx` names a configured compartment.
    pub fn check_cx(&self, cx: CxAddr) -> Result<(), String> {
        self.check_cx_at(self.core_index(cx.core), cx)
    }

    /// Checks compartment `cx` on the core at `core` (its index, if configured).
    fn check_cx_at(&self, core: Option<usize>, cx: CxAddr) -> Result<(), String> {
        let core = core.ok_or_else(|| format!("{} is not configured", cx.core))?;
        let n = self.cores[core].compartments.len();
        if cx.cx as usize >= n {
            return Err(format!("{cx} does not exist ({n} compartments on the core)"));
        }
        Ok(())
    }

    /// Looks a compartment up by symbol, bias-port or probe name.
    pub fn lookup(&self, name: &str) -> Option<CxAddr> {
        self.symbols.iter().chain(&self.bias_ports).chain(&self.spike_probes).find(|s| s.name == name).map(|s| s.cx)
    }

    /// Serializes to the file format (header + bincode payload).
    pub fn to_bytes(&self) -> Vec<u8> {
        let payload = bincode::serde::encode_to_vec(self, bincode::config::standard())
            .expect("an in-memory image always encodes");
        let mut out = Vec::with_capacity(HEADER_LEN + payload.len());
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
        out.extend_from_slice(&payload);
        out
    }

    /// Parses the file format and validates the image. Never panics.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, ImageError> {
        if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
            return Err(ImageError::BadMagic { found: bytes.iter().take(MAGIC.len()).copied().collect() });
        }
        if bytes.len() < HEADER_LEN {
            return Err(ImageError::Truncated { needed: HEADER_LEN, found: bytes.len() });
        }
        let word = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().expect("4 bytes"));
        let version = word(8);
        if version != FORMAT_VERSION {
            return Err(ImageError::Version { found: version, expected: FORMAT_VERSION });
        }
        let len = u64::from_le_bytes(bytes[12..20].try_into().expect("8 bytes"));
        let expected_crc = word(20);
        let payload = &bytes[HEADER_LEN..];
        let needed = (HEADER_LEN as u64).saturating_add(len);
        if (bytes.len() as u64) < needed {
            return Err(ImageError::Truncated { needed: needed.min(usize::MAX as u64) as usize, found: bytes.len() });
        }
        if (payload.len() as u64) > len {
            return Err(ImageError::Decode(format!("{} bytes follow the payload", payload.len() as u64 - len)));
        }
        let found_crc = crc32fast::hash(payload);
        if found_crc != expected_crc {
            return Err(ImageError::Checksum { expected: expected_crc, found: found_crc });
        }
        let config = bincode::config::standard().with_limit::<{ 1 << 30 }>();
        let (image, used): (Image, usize) =
            bincode::serde::decode_from_slice(payload, config).map_err(|e| ImageError::Decode(e.to_string()))?;
        if used != payload.len() {
            return Err(ImageError::Decode(format!("{} bytes left over after the image", payload.len() - used)));
        }
        image.validate()?;
        Ok(image)
    }

    /// Writes the image to `path`.
    pub fn save(&self, path: &Path) -> Result<(), ImageError> {
        std::fs::write(path, self.to_bytes()).map_err(|err| ImageError::Io { path: path.display().to_string(), err })
    }

    /// [`Image::load`], and every SNIP it names is in `registry` with its
    /// channels: what [`crate::Chip::new`] needs, refused up front with the
    /// file named. `chipemu run`, `chipemu serve` and `netlist report` load
    /// images this way.
    pub fn load_for(path: &Path, registry: &crate::SnipRegistry) -> Result<Self, ImageError> {
        let image = Self::load(path)?;
        registry
            .check(&image)
            .map_err(|e| ImageError::File { path: path.display().to_string(), error: Box::new(e) })?;
        Ok(image)
    }

    /// Reads and validates the image at `path`: a regular file of at most
    /// [`MAX_IMAGE_BYTES`]. Every error names the file.
    pub fn load(path: &Path) -> Result<Self, ImageError> {
        let name = path.display().to_string();
        let bytes = crate::files::read_bounded(path, MAX_IMAGE_BYTES, "an image file")
            .map_err(|err| ImageError::Io { path: name.clone(), err })?;
        Self::from_bytes(&bytes).map_err(|e| match e {
            ImageError::BadMagic { .. } if looks_like_toml(&bytes) => ImageError::Netlist { path: name.clone() },
            e => ImageError::File { path: name.clone(), error: Box::new(e) },
        })
    }
}
