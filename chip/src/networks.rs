//! Networks that ship with chipemu, built through the image API: the two
//! benchmark workloads and the facilitation-module example.
//!
//! - `jaco60`: 60 compartments on one core shaped like the paper's 6-joint
//!   controller: per joint ePPC±, dPPC±, two two-compartment facilitation
//!   modules (non-spiking leaf → spiking root) and the E/F motor neurons,
//!   8 connections per joint plus 18 leading→subordinate coupling synapses.
//! - `chip128`: a full chip, 128 cores × 1,024 compartments, each compartment
//!   sending to one input axon of a pseudo-random core whose list holds 10
//!   synapses; biases are set so that about 5 % of compartments spike per step.

use crate::image::{Compression, CoreImage, CxProfile, Image, SignMode, Stimulus, Symbol, Synapse, SynapseFormat};
use crate::spec::CORES_PER_CHIP;
use crate::tree::{JoinOp, StackIn, StackOut, ThresholdBehavior};
use crate::types::{AxonAddr, BiasExp, BiasMant, CoreAddr, CxAddr, Decay, Delay, RefractDelay, VthMant, WeightExp};

/// Deterministic pseudo-random numbers (SplitMix64) for building workloads.
pub struct SplitMix(pub u64);

impl SplitMix {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// A number in 0..n.
    pub fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n
    }
}

fn reg<T, E: std::fmt::Debug>(r: Result<T, E>) -> T {
    r.expect("benchmark constants are within the chip's ranges")
}

fn format(sign: SignMode) -> SynapseFormat {
    SynapseFormat {
        weight_bits: 8,
        sign,
        weight_exp: reg(WeightExp::new(0)),
        delay_bits: 0,
        compression: Compression::Sparse { index_bits: 10 },
    }
}

/// The 60-compartment network shaped like the paper's Jaco controller.
pub fn jaco60() -> Image {
    let core_addr = CoreAddr::new(0, 0);
    let mut core = CoreImage::new(core_addr);
    let lif = CxProfile::lif(reg(Decay::new(1024)), reg(Decay::new(256)), reg(RefractDelay::new(2)));
    let leaf = CxProfile {
        stack_out: StackOut::Push,
        threshold: ThresholdBehavior::NoSpikePassCond,
        ..CxProfile::lif(reg(Decay::new(512)), reg(Decay::new(64)), reg(RefractDelay::new(1)))
    };
    let root = CxProfile { stack_in: StackIn::PopA, join_op: JoinOp::Add, ..lif };
    let vth = reg(VthMant::new(400));
    let exc = core.format(format(SignMode::Excitatory));
    let inh = core.format(format(SignMode::Inhibitory));
    let zero = (reg(BiasMant::new(0)), reg(BiasExp::new(0)));
    let mut image = Image::new("jaco60", 1);
    // Plain compartments first, then the facilitation trees: the chip
    // updates runs of plain compartments with its vectorized kernel.
    let mut joints = Vec::new();
    for j in 0..6u16 {
        // ePPC+, ePPC−, dPPC+, dPPC− are driven by bias; rates differ per joint.
        let mut ppc = [0u16; 4];
        for (k, slot) in ppc.iter_mut().enumerate() {
            let mant = reg(BiasMant::new(300 + 40 * j as i16 + 25 * k as i16));
            *slot = core.add_cx(lif, vth, mant, reg(BiasExp::new(3)));
            let name = ["eppc_pos", "eppc_neg", "dppc_pos", "dppc_neg"][k];
            image.bias_ports.push(Symbol { name: format!("j{j}.{name}"), cx: CxAddr { core: core_addr, cx: *slot } });
        }
        let e = core.add_cx(lif, vth, zero.0, zero.1);
        let f = core.add_cx(lif, vth, zero.0, zero.1);
        for (name, cx) in [("e", e), ("f", f)] {
            image.spike_probes.push(Symbol { name: format!("j{j}.{name}"), cx: CxAddr { core: core_addr, cx } });
        }
        joints.push((ppc, e, f));
    }
    let mut motors = Vec::new();
    for &(ppc, e, f) in &joints {
        let leaf_e = core.add_cx(leaf, vth, zero.0, zero.1);
        let root_e = core.add_cx(root, vth, zero.0, zero.1);
        let leaf_f = core.add_cx(leaf, vth, zero.0, zero.1);
        let root_f = core.add_cx(root, vth, zero.0, zero.1);
        motors.push((e, f));
        let syn = |target, weight_mant, format| Synapse { target, weight_mant, delay: reg(Delay::new(0)), format };
        // 8 connections: ePPC− → leaf_E, root_E → E, ePPC+ → leaf_F, root_F → F,
        // dPPC+ → F, dPPC− → E, E ⊣ F, F ⊣ E.
        let wiring = [
            (ppc[1], syn(leaf_e, 200, exc)),
            (root_e, syn(e, 250, exc)),
            (ppc[0], syn(leaf_f, 200, exc)),
            (root_f, syn(f, 250, exc)),
            (ppc[2], syn(f, 120, exc)),
            (ppc[3], syn(e, 120, exc)),
            (e, syn(f, -100, inh)),
            (f, syn(e, -100, inh)),
        ];
        for (src, s) in wiring {
            let axon = core.add_input_axon(vec![s]);
            core.connect(src, AxonAddr { core: core_addr, axon });
        }
    }
    // Coupling: joint 0 leads joints 1–5, joint 1 leads joints 2–5; each
    // leading motor neuron inhibits the same-side subordinate motor neuron.
    for lead in 0..2usize {
        for sub in (lead + 1)..6 {
            for side in 0..2 {
                let pick = |m: (u16, u16)| if side == 0 { m.0 } else { m.1 };
                let s = Synapse { target: pick(motors[sub]), weight_mant: -60, delay: reg(Delay::new(0)), format: inh };
                let axon = core.add_input_axon(vec![s]);
                core.connect(pick(motors[lead]), AxonAddr { core: core_addr, axon });
            }
        }
    }
    image.cores.push(core);
    image
}

/// A full chip: 131,072 compartments, ~10 synapses each, ~5 % spiking per step.
pub fn chip128() -> Image {
    chip_network(CORES_PER_CHIP as u8, 0x5eed)
}

/// `cores` cores of 1,024 compartments wired like [`chip128`].
pub fn chip_network(cores: u8, seed: u64) -> Image {
    let n = crate::spec::MAX_COMPARTMENTS as u16;
    let mut rng = SplitMix(seed);
    let mut image = Image::new(format!("chip{cores}"), 1);
    let lif = CxProfile::lif(reg(Decay::new(2048)), reg(Decay::new(0)), reg(RefractDelay::new(1)));
    let vth = reg(VthMant::new(1000));
    for c in 0..cores {
        let mut core = CoreImage::new(CoreAddr::new(0, c));
        let mixed = core.format(format(SignMode::Mixed));
        for _ in 0..n {
            // v grows by the bias each step: period ≈ 64,000 / bias ≈ 20 steps.
            let mant = reg(BiasMant::new(2900 + rng.below(600) as i16));
            core.add_cx(lif, vth, mant, reg(BiasExp::new(0)));
        }
        for _ in 0..n {
            let synapses = (0..10)
                .map(|_| Synapse {
                    target: rng.below(n as u64) as u16,
                    weight_mant: (rng.below(64) as i16 - 32) * 2,
                    delay: reg(Delay::new(0)),
                    format: mixed,
                })
                .collect();
            core.add_input_axon(synapses);
        }
        image.cores.push(core);
    }
    // Compartment i of core c feeds input axon i of a pseudo-random core.
    for c in 0..cores as usize {
        for i in 0..n {
            let dest = CoreAddr::new(0, rng.below(cores as u64) as u8);
            image.cores[c].connect(i, AxonAddr { core: dest, axon: i });
        }
    }
    image
}

/// A board of `chips` chips of `cores` cores × 1,024 compartments, wired
/// like [`chip128`] but across the whole board, so that spikes cross every
/// chip boundary, with synaptic delays of 0–3 steps, two facilitation
/// trees (non-spiking leaf → spiking root) at the start of every core, and
/// the I/O SNIP with four bias ports and four spike probes per chip (the
/// `boardK` benchmark and the distributed tests).
pub fn board(chips: u16, cores: u8, seed: u64) -> Image {
    let n = crate::spec::MAX_COMPARTMENTS as u16;
    let mut rng = SplitMix(seed);
    let mut image = Image::new(format!("board{chips}x{cores}"), chips);
    let lif = CxProfile::lif(reg(Decay::new(2048)), reg(Decay::new(0)), reg(RefractDelay::new(1)));
    let leaf = CxProfile {
        stack_out: StackOut::Push,
        threshold: ThresholdBehavior::NoSpikePassCond,
        ..CxProfile::lif(reg(Decay::new(1024)), reg(Decay::new(128)), reg(RefractDelay::new(1)))
    };
    let root = CxProfile { stack_in: StackIn::PopA, join_op: JoinOp::Add, ..lif };
    let vth = reg(VthMant::new(1000));
    let all = chips as u64 * cores as u64;
    let addr = |k: u64| CoreAddr::new((k / cores as u64) as u16, (k % cores as u64) as u8);
    for k in 0..all {
        let mut core = CoreImage::new(addr(k));
        let mixed = core.format(SynapseFormat { delay_bits: 2, ..format(SignMode::Mixed) });
        for i in 0..n {
            let profile = match i {
                0 | 2 => leaf,
                1 | 3 => root,
                _ => lif,
            };
            let mant = reg(BiasMant::new(2900 + rng.below(600) as i16));
            core.add_cx(profile, vth, mant, reg(BiasExp::new(0)));
        }
        for _ in 0..n {
            let synapses = (0..10)
                .map(|_| Synapse {
                    target: rng.below(n as u64) as u16,
                    weight_mant: (rng.below(64) as i16 - 32) * 2,
                    delay: reg(Delay::new(rng.below(4) as u8)),
                    format: mixed,
                })
                .collect();
            core.add_input_axon(synapses);
        }
        image.cores.push(core);
    }
    for k in 0..all as usize {
        for i in 0..n {
            image.cores[k].connect(i, AxonAddr { core: addr(rng.below(all)), axon: i });
        }
    }
    for chip in 0..chips {
        for j in 0..4u16 {
            let cx = CxAddr::new(chip, (j as u8) % cores, 10 + j);
            image.bias_ports.push(Symbol { name: format!("drive{chip}_{j}"), cx });
            let cx = CxAddr::new(chip, (j as u8 + 1) % cores, 1 + 2 * (j % 2));
            image.spike_probes.push(Symbol { name: format!("root{chip}_{j}"), cx });
        }
    }
    let io = crate::snip::IoSnip::NAME.to_string();
    for (name, dir, words) in [
        (crate::snip::IoSnip::BIAS_CHANNEL, crate::image::ChannelDir::ToChip, 3 + 3 * image.bias_ports.len()),
        (crate::snip::IoSnip::SPIKE_CHANNEL, crate::image::ChannelDir::ToHost, 3 + image.spike_probes.len()),
    ] {
        image.channels.push(crate::image::ChannelSpec {
            name: name.into(),
            dir,
            message_words: words as u32,
            slack: 16,
        });
    }
    image.snips.push(io);
    image
}

/// Compartments per core of [`random`] when it spans more than one core:
/// few enough that every core's input axons (one per source compartment
/// that reaches it) fit.
pub const RANDOM_PER_CORE: usize = 256;
/// Synapses each compartment of [`random`] makes.
pub const RANDOM_FAN_OUT: usize = 10;

/// `n` compartments (the `random:N` benchmark), each with [`RANDOM_FAN_OUT`]
/// synapses onto pseudo-random compartments, even weight mantissas in
/// −8…8 (exponent 0), decayU 1023, decayV 256, vthMant 100 and biasMant
/// uniform in 255…295 with biasExp 1: about 5 % spike per step. Up to one
/// core's 1,024 it is one core; wider, [`RANDOM_PER_CORE`] per core, over as
/// many chips as that takes. The same `seed` gives the same network.
pub fn random(n: usize, seed: u64) -> Image {
    assert!(n >= 1, "a network has compartments");
    let per_core = if n <= crate::spec::MAX_COMPARTMENTS { n } else { RANDOM_PER_CORE };
    let cores = n.div_ceil(per_core);
    let chips = cores.div_ceil(CORES_PER_CHIP);
    let addr = |c: usize| CoreAddr::new((c / CORES_PER_CHIP) as u16, (c % CORES_PER_CHIP) as u8);
    let mut rng = SplitMix(seed);
    let mut image = Image::new(format!("random:{n}"), chips as u16);
    let lif = CxProfile::lif(reg(Decay::new(1023)), reg(Decay::new(256)), reg(RefractDelay::new(1)));
    let vth = reg(VthMant::new(100));
    for c in 0..cores {
        let mut core = CoreImage::new(addr(c));
        core.format(format(SignMode::Mixed));
        for _ in 0..per_core.min(n - c * per_core) {
            core.add_cx(lif, vth, reg(BiasMant::new(255 + rng.below(41) as i16)), reg(BiasExp::new(1)));
        }
        image.cores.push(core);
    }
    // Each compartment's synapses, grouped by target core: one input axon
    // there, one output axon here.
    for src in 0..n {
        let mut by_core: std::collections::BTreeMap<usize, Vec<Synapse>> = std::collections::BTreeMap::new();
        for _ in 0..RANDOM_FAN_OUT {
            let dst = rng.below(n as u64) as usize;
            by_core.entry(dst / per_core).or_default().push(Synapse {
                target: (dst % per_core) as u16,
                weight_mant: (rng.below(9) as i16 - 4) * 2,
                delay: reg(Delay::new(0)),
                format: 0,
            });
        }
        for (c, mut synapses) in by_core {
            synapses.sort_by_key(|s| s.target);
            let axon = image.cores[c].add_input_axon(synapses);
            image.cores[src / per_core].connect((src % per_core) as u16, AxonAddr { core: addr(c), axon });
        }
    }
    image
}

/// The paper's facilitation module on its own: a spike source at one spike
/// every 4 steps drives a non-spiking leaf, whose voltage the spiking root
/// integrates, so the root's rate rises gradually (paper Fig. 2B).
pub fn facilitation() -> Image {
    let addr = CoreAddr::new(0, 0);
    let mut core = CoreImage::new(addr);
    let leaf = CxProfile {
        stack_out: StackOut::Push,
        threshold: ThresholdBehavior::NoSpikePassCond,
        ..CxProfile::lif(reg(Decay::new(1024)), reg(Decay::new(128)), reg(RefractDelay::new(1)))
    };
    let root = CxProfile {
        stack_in: StackIn::PopA,
        join_op: JoinOp::Add,
        ..CxProfile::lif(reg(Decay::new(4095)), reg(Decay::new(256)), reg(RefractDelay::new(2)))
    };
    let zero = (reg(BiasMant::new(0)), reg(BiasExp::new(0)));
    let leaf_cx = core.add_cx(leaf, reg(VthMant::new(1000)), zero.0, zero.1);
    let root_cx = core.add_cx(root, reg(VthMant::new(2000)), zero.0, zero.1);
    let exc = core.format(format(SignMode::Excitatory));
    let input =
        core.add_input_axon(vec![Synapse { target: leaf_cx, weight_mant: 64, delay: reg(Delay::new(0)), format: exc }]);
    let mut image = Image::new("facilitation", 1);
    image.cores.push(core);
    for (name, cx) in [("leaf", leaf_cx), ("root", root_cx)] {
        image.symbols.push(Symbol { name: name.into(), cx: CxAddr { core: addr, cx } });
    }
    image.spike_probes.push(Symbol { name: "root".into(), cx: CxAddr { core: addr, cx: root_cx } });
    for time in (1..=400).step_by(4) {
        image.stimuli.push(Stimulus { time, axon: AxonAddr { core: addr, axon: input } });
    }
    image
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Chip, SnipRegistry};

    #[test]
    fn random_networks_fit_and_are_seeded() {
        for n in [1, 1000, 1025, 40_000] {
            let img = random(n, 7);
            img.validate().unwrap();
            let cx: usize = img.cores.iter().map(|c| c.compartments.len()).sum();
            let syn: usize = img.cores.iter().map(|c| c.usage().synapses).sum();
            assert_eq!((cx, syn), (n, n * RANDOM_FAN_OUT), "random:{n}");
        }
        assert_eq!(random(40_000, 7), random(40_000, 7));
        assert_eq!(random(40_000, 7).chips, 2, "157 cores of 256 span two chips");
        let mut chip = Chip::new(&random(1000, 7), &SnipRegistry::builtin()).unwrap();
        chip.run(300).unwrap();
        let mut spikes = 0;
        for _ in 0..100 {
            chip.step().unwrap();
            spikes += chip.core_counts().map(|(_, c)| c.spikes as usize).sum::<usize>();
        }
        let rate = spikes as f64 / (100.0 * 1000.0);
        assert!((0.02..0.10).contains(&rate), "about 5 % spike per step, got {rate}");
    }

    #[test]
    fn jaco60_has_the_papers_resource_counts() {
        let img = jaco60();
        let u = img.cores[0].usage();
        assert_eq!(u.compartments, 60);
        assert_eq!(u.synapses, 66);
        img.validate().unwrap();
    }

    #[test]
    fn jaco60_motor_neurons_fire() {
        let mut chip = Chip::new(&jaco60(), &SnipRegistry::builtin()).unwrap();
        chip.run(500).unwrap();
        let probes: Vec<_> = chip.spike_probes().to_vec();
        let fired: u32 = probes.iter().map(|p| chip.spike_count(p.cx).unwrap()).sum();
        assert!(fired > 0, "the motor neurons never fired");
    }

    #[test]
    fn chip_network_spikes_about_five_percent() {
        let img = chip_network(4, 1);
        let mut chip = Chip::new(&img, &SnipRegistry::builtin()).unwrap();
        chip.run(100).unwrap();
        let mut spikes = 0u64;
        for _ in 0..100 {
            chip.step().unwrap();
            spikes += chip.core_counts().map(|(_, c)| c.spikes as u64).sum::<u64>();
        }
        let frac = spikes as f64 / (100.0 * chip.n_compartments() as f64);
        assert!((0.03..0.08).contains(&frac), "spike fraction {frac}");
    }
}
