//! Property tests: any image whose registers are within the spec's ranges
//! runs without a panic, the same image and inputs give the same output, and
//! images survive a round trip through their file format.

use chip::image::{Compression, SignMode, Stimulus, Synapse, SynapseFormat};
use chip::networks::SplitMix;
use chip::tree::{JoinOp, StackIn, StackOut, ThresholdBehavior};
use chip::types::*;
use chip::{Chip, CoreImage, CxProfile, Image, SnipRegistry};
use proptest::prelude::*;

fn pick<T: Copy>(rng: &mut SplitMix, xs: &[T]) -> T {
    xs[rng.below(xs.len() as u64) as usize]
}

fn range(rng: &mut SplitMix, lo: i64, hi: i64) -> i64 {
    lo + rng.below((hi - lo + 1) as u64) as i64
}

fn random_profile(rng: &mut SplitMix) -> CxProfile {
    CxProfile::lif(
        Decay::new(range(rng, 0, 4095) as u16).unwrap(),
        Decay::new(range(rng, 0, 4095) as u16).unwrap(),
        RefractDelay::new(range(rng, 1, 64) as u8).unwrap(),
    )
}

fn random_format(rng: &mut SplitMix) -> SynapseFormat {
    SynapseFormat {
        weight_bits: pick(rng, &[1, 2, 3, 4, 5, 6, 8]),
        sign: pick(rng, &[SignMode::Excitatory, SignMode::Inhibitory, SignMode::Mixed]),
        weight_exp: WeightExp::new(range(rng, -8, 7) as i8).unwrap(),
        delay_bits: 3,
        compression: Compression::Sparse { index_bits: 10 },
    }
}

/// A mantissa the format can store: in its sign range, a multiple of its step.
fn random_mant(rng: &mut SplitMix, f: &SynapseFormat) -> i16 {
    let step = 1i64 << f.dropped_bits();
    let (lo, hi) = match f.sign {
        SignMode::Excitatory => (0, 255),
        SignMode::Inhibitory => (-256, 0),
        SignMode::Mixed => (-256, 254),
    };
    (range(rng, lo / step, hi / step) * step) as i16
}

/// A random board of 1–2 chips and 1–4 cores, every register anywhere in
/// its range, trees of every join op and threshold behaviour, random wiring
/// across cores and chips, and random spike sources.
pub fn random_image(seed: u64) -> Image {
    let mut rng = SplitMix(seed);
    let chips = range(&mut rng, 1, 2) as u16;
    let mut img = Image::new(format!("random-{seed}"), chips);
    let n_cores = range(&mut rng, 1, 4);
    for c in 0..n_cores {
        let addr = CoreAddr::new(range(&mut rng, 0, chips as i64 - 1) as u16, (c * 37) as u8);
        let mut core = CoreImage::new(addr);
        core.pos_vm_limit = PosVmLimit::new(range(&mut rng, 0, 7) as u8).unwrap();
        core.neg_vm_limit = NegVmLimit::new(range(&mut rng, 0, 23) as u8).unwrap();
        for _ in 0..range(&mut rng, 1, 3) {
            let f = random_format(&mut rng);
            core.format(f);
        }
        // ≤ 8 groups of ≤ 3 profiles and a pool of 4 thresholds keep the core
        // within its 32 compartment and 8 threshold profiles.
        let pool: Vec<VthMant> = (0..4).map(|_| VthMant::new(range(&mut rng, 0, 131_071) as u32).unwrap()).collect();
        let n_groups = range(&mut rng, 1, 8);
        for _ in 0..n_groups {
            let vth = pick(&mut rng, &pool);
            let mut bias = || {
                (
                    BiasMant::new(range(&mut rng, -4095, 4095) as i16).unwrap(),
                    BiasExp::new(range(&mut rng, 0, 7) as u8).unwrap(),
                )
            };
            let (b, e) = bias();
            let (b2, e2) = bias();
            let (b3, e3) = bias();
            match rng.below(3) {
                0 => {
                    let p = random_profile(&mut rng);
                    core.add_cx(p, vth, b, e);
                }
                kids => {
                    // A tree: one or two children, then their parent.
                    for _ in 0..kids {
                        let child = CxProfile {
                            stack_out: pick(&mut rng, &[StackOut::Push, StackOut::PushU]),
                            threshold: pick(
                                &mut rng,
                                &[
                                    ThresholdBehavior::SpikeAndReset,
                                    ThresholdBehavior::NoSpikePassCond,
                                    ThresholdBehavior::NoSpikePassCondSaturate,
                                ],
                            ),
                            ..random_profile(&mut rng)
                        };
                        core.add_cx(child, vth, b2, e2);
                    }
                    let parent = CxProfile {
                        stack_in: if kids == 1 { StackIn::PopA } else { StackIn::PopAAndB },
                        join_op: pick(
                            &mut rng,
                            &[
                                JoinOp::Skip,
                                JoinOp::Add,
                                JoinOp::Pass,
                                JoinOp::Block,
                                JoinOp::Or,
                                JoinOp::And,
                                JoinOp::Min,
                                JoinOp::Max,
                            ],
                        ),
                        ..random_profile(&mut rng)
                    };
                    core.add_cx(parent, vth, b3, e3);
                }
            }
        }
        let n_cx = core.compartments.len() as u64;
        let n_formats = core.synapse_formats.len() as u64;
        for _ in 0..range(&mut rng, 1, 6) {
            let synapses = (0..range(&mut rng, 0, 20))
                .map(|_| {
                    let format = rng.below(n_formats) as u8;
                    let f = core.synapse_formats[format as usize];
                    Synapse {
                        target: rng.below(n_cx) as u16,
                        weight_mant: random_mant(&mut rng, &f),
                        delay: Delay::new(range(&mut rng, 0, 6) as u8).unwrap(),
                        format,
                    }
                })
                .collect();
            core.add_input_axon(synapses);
        }
        img.cores.push(core);
    }
    // Wire random sources to random input axons anywhere on the board.
    let targets: Vec<AxonAddr> = img
        .cores
        .iter()
        .flat_map(|c| (0..c.input_axons.len() as u16).map(move |axon| AxonAddr { core: c.addr, axon }))
        .collect();
    for c in 0..img.cores.len() {
        let n_cx = img.cores[c].compartments.len() as u64;
        for _ in 0..range(&mut rng, 0, 2 * n_cx as i64) {
            let t = pick(&mut rng, &targets);
            let src = rng.below(n_cx) as u16;
            img.cores[c].connect(src, t);
        }
    }
    for _ in 0..range(&mut rng, 0, 30) {
        img.stimuli.push(Stimulus { time: range(&mut rng, 1, 40) as u32, axon: pick(&mut rng, &targets) });
    }
    img
}

/// Every compartment's (u, v, spike) for `steps` steps, as one vector.
fn run_trace(img: &Image, steps: u32, threads: usize) -> Vec<(i32, i32, bool)> {
    let mut chip = Chip::new(img, &SnipRegistry::builtin()).expect("random images are valid");
    chip.set_threads(threads);
    let cxs: Vec<CxAddr> = chip.compartments().collect();
    let mut out = Vec::new();
    for _ in 0..steps {
        chip.step().unwrap();
        for &cx in &cxs {
            out.push((chip.u(cx).unwrap(), chip.v(cx).unwrap(), chip.spiked(cx).unwrap()));
        }
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// No register value within the spec's ranges makes the emulator panic
    /// (overflow included: debug builds check every add), and state stays
    /// within its widths.
    #[test]
    fn no_panic_and_state_in_range(seed in any::<u64>()) {
        let img = random_image(seed);
        img.validate().unwrap();
        for (u, v, _) in run_trace(&img, 50, 1) {
            prop_assert!((-(1 << 23)..(1 << 23)).contains(&u), "u = {u}");
            prop_assert!((-(1 << 23)..(1 << 23)).contains(&v), "v = {v}");
        }
    }

    /// Bulk reads (`Chip::sampler`, `Chip::sample`) of any subset of
    /// compartments, in any order, equal the per-compartment accessors.
    #[test]
    fn sampled_state_equals_the_accessors(seed in any::<u64>(), picks in prop::collection::vec(any::<prop::sample::Index>(), 0..40)) {
        let img = random_image(seed);
        let mut chip = Chip::new(&img, &SnipRegistry::builtin()).expect("random images are valid");
        let all: Vec<CxAddr> = chip.compartments().collect();
        let cxs: Vec<CxAddr> = picks.iter().map(|i| all[i.index(all.len())]).collect();
        let sampler = chip.sampler(&cxs).unwrap();
        let mut out = vec![0; cxs.len()];
        for _ in 0..20 {
            chip.step().unwrap();
            chip.sample(&sampler, chip::Field::U, &mut out);
            prop_assert_eq!(&out, &cxs.iter().map(|&c| chip.u(c).unwrap()).collect::<Vec<_>>());
            chip.sample(&sampler, chip::Field::V, &mut out);
            prop_assert_eq!(&out, &cxs.iter().map(|&c| chip.v(c).unwrap()).collect::<Vec<_>>());
            chip.sample(&sampler, chip::Field::Spike, &mut out);
            prop_assert_eq!(&out, &cxs.iter().map(|&c| i32::from(chip.spiked(c).unwrap())).collect::<Vec<_>>());
        }
        let missing = CxAddr::new(0, 0, 4095);
        prop_assert!(chip.sampler(&[missing]).is_err());
    }

    /// The same image gives the same trace.
    #[test]
    fn deterministic(seed in any::<u64>()) {
        let img = random_image(seed);
        prop_assert_eq!(run_trace(&img, 30, 1), run_trace(&img, 30, 1));
    }

    /// An image comes back from its bytes unchanged.
    #[test]
    fn image_round_trip(seed in any::<u64>()) {
        let img = random_image(seed);
        prop_assert_eq!(Image::from_bytes(&img.to_bytes()).unwrap(), img);
    }

    /// Any single flipped byte or truncation of an image file is refused
    /// with an error, never a panic and never a different image.
    #[test]
    fn corrupted_images_are_refused(seed in any::<u64>(), pos in any::<prop::sample::Index>(), bit in 0u8..8, cut in any::<prop::sample::Index>()) {
        let bytes = random_image(seed).to_bytes();
        let mut flipped = bytes.clone();
        let i = pos.index(bytes.len());
        flipped[i] ^= 1 << bit;
        prop_assert!(Image::from_bytes(&flipped).is_err(), "flip at byte {i} was accepted");
        let n = cut.index(bytes.len());
        prop_assert!(Image::from_bytes(&bytes[..n]).is_err(), "truncation to {n} bytes was accepted");
    }
}

/// Per compartment: u, v, spiked, spike counter.
type CxState = (i32, i32, bool, u32);

/// Every compartment's full state and every core's counts after `steps`
/// steps on `threads` threads, with any network split when `split_all`.
fn final_state(img: &Image, steps: u32, threads: usize, split_all: bool) -> (Vec<CxState>, Vec<String>) {
    let mut chip = Chip::new(img, &SnipRegistry::builtin()).unwrap();
    if split_all {
        chip.set_parallel_threshold(0);
    }
    chip.set_threads(threads);
    let mut counts = Vec::new();
    for _ in 0..steps {
        chip.step().unwrap();
        counts.extend(chip.core_counts().map(|(addr, c)| format!("{addr:?} {c:?}")));
    }
    let cxs: Vec<CxAddr> = chip.compartments().collect();
    let state = cxs
        .iter()
        .map(|&cx| (chip.u(cx).unwrap(), chip.v(cx).unwrap(), chip.spiked(cx).unwrap(), chip.spike_count(cx).unwrap()))
        .collect();
    (state, counts)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(100))]

    /// Splitting the cores over threads (delays, trees, stimuli and spikes
    /// crossing between shards included) changes nothing, state or counts.
    #[test]
    fn shards_do_not_change_results(seed in any::<u64>(), threads in 2usize..5) {
        let img = random_image(seed);
        prop_assert_eq!(final_state(&img, 40, threads, true), final_state(&img, 40, 1, false));
    }
}

/// The parallel spiking phase gives exactly the sequential result on a
/// 100,000-compartment network (391 cores over one to four threads).
#[test]
fn threads_do_not_change_results() {
    let img = chip::networks::random(100_000, 3);
    let one = final_state(&img, 30, 1, false);
    for threads in [2, 3, 4] {
        assert!(final_state(&img, 30, threads, false) == one, "{threads} threads differ from one");
    }
}

/// Changing the thread count between steps, with spikes in flight between
/// shards, changes nothing either.
#[test]
fn resharding_mid_run_keeps_spikes_in_flight() {
    let img = chip::networks::chip_network(4, 9);
    let run = |switch: bool| {
        let mut chip = Chip::new(&img, &SnipRegistry::builtin()).unwrap();
        chip.set_parallel_threshold(0);
        chip.set_threads(if switch { 3 } else { 1 });
        let mut trace = Vec::new();
        for k in 0..40 {
            if switch && k % 7 == 3 {
                chip.set_threads(1 + k % 4);
            }
            chip.step().unwrap();
            trace.push(chip.compartments().map(|cx| chip.v(cx).unwrap()).collect::<Vec<_>>());
        }
        trace
    };
    assert!(run(true) == run(false));
}
