//! The cost model on networks whose counts can be worked out on paper, its
//! linearity, and one per-operation figure of its source reproduced end to
//! end.

use chip::image::{Compression, SignMode, Stimulus, Synapse, SynapseFormat};
use chip::timing::{CostTable, DAVIES_2018};
use chip::types::*;
use chip::{Chip, CoreImage, CxProfile, Image, SnipRegistry};

const T: &CostTable = &DAVIES_2018;

fn lif() -> CxProfile {
    CxProfile::lif(Decay::new(4095).unwrap(), Decay::new(4095).unwrap(), RefractDelay::new(1).unwrap())
}

fn fmt(delay_bits: u8) -> SynapseFormat {
    SynapseFormat {
        weight_bits: 8,
        sign: SignMode::Excitatory,
        weight_exp: WeightExp::new(0).unwrap(),
        delay_bits,
        compression: Compression::Sparse { index_bits: 10 },
    }
}

fn add(core: &mut CoreImage, n: usize, bias: i16) {
    for _ in 0..n {
        core.add_cx(lif(), VthMant::new(131_071).unwrap(), BiasMant::new(bias).unwrap(), BiasExp::new(0).unwrap());
    }
}

fn chip_of(cores: Vec<CoreImage>, stimuli: Vec<Stimulus>) -> Chip {
    let mut img = Image::new("timing", cores.iter().map(|c| c.addr.chip + 1).max().unwrap());
    img.cores = cores;
    img.stimuli = stimuli;
    let mut chip = Chip::new(&img, &SnipRegistry::builtin()).unwrap();
    chip.set_timing(Some(T));
    chip
}

#[test]
fn an_idle_step_costs_inactive_updates_barrier_and_static_power() {
    // 10 silent compartments = 3 groups of 4 = 12 inactive update slots.
    let mut core = CoreImage::new(CoreAddr::new(0, 0));
    add(&mut core, 10, 0);
    let mut chip = chip_of(vec![core], vec![]);
    chip.step().unwrap();
    let t = chip.step_timing().unwrap().clone();
    assert_eq!(t.spiking_ps, 12 * 5_300);
    assert_eq!(t.barrier_ps, 113_000, "one tile");
    assert_eq!(t.latency_ps, 12 * 5_300 + 113_000);
    assert_eq!(t.update_fj, 12 * 52_000);
    assert_eq!(t.static_fj, 104 * t.latency_ps);
    assert_eq!((t.synaptic_fj, t.routing_fj, t.management_fj), (0, 0, 0));
}

#[test]
fn one_spike_with_a_fan_out_of_ten() {
    // A spike stamped step 1 reaches 10 synapses at step 2: 10 synaptic ops;
    // those 10 compartments are active, the other 2 slots of 3 groups are not.
    let addr = CoreAddr::new(0, 0);
    let mut core = CoreImage::new(addr);
    add(&mut core, 10, 0);
    let f = core.format(fmt(0));
    let axon = core.add_input_axon(
        (0..10).map(|t| Synapse { target: t, weight_mant: 1, delay: Delay::new(0).unwrap(), format: f }).collect(),
    );
    let mut chip = chip_of(vec![core], vec![Stimulus { time: 1, axon: AxonAddr { core: addr, axon } }]);
    chip.step().unwrap();
    chip.step().unwrap();
    let (_, counts) = chip.core_counts().next().unwrap();
    assert_eq!((counts.axons_in, counts.syn_ops, counts.active_updates, counts.update_slots), (1, 10, 10, 12));
    let t = chip.step_timing().unwrap();
    assert_eq!(t.synaptic_fj, 10 * 23_600);
    assert_eq!(t.spiking_ps, 10 * 3_500 + 10 * 8_400 + 2 * 5_300);
}

#[test]
fn delayed_synapses_are_counted() {
    let addr = CoreAddr::new(0, 0);
    let mut core = CoreImage::new(addr);
    add(&mut core, 4, 0);
    let f = core.format(fmt(3));
    let syn = |t: u16, d: u8| Synapse { target: t, weight_mant: 1, delay: Delay::new(d).unwrap(), format: f };
    let axon = core.add_input_axon(vec![syn(0, 0), syn(1, 2), syn(2, 5), syn(3, 0)]);
    let mut chip = chip_of(vec![core], vec![Stimulus { time: 1, axon: AxonAddr { core: addr, axon } }]);
    chip.run(2).unwrap();
    let (_, c) = chip.core_counts().next().unwrap();
    assert_eq!((c.syn_ops, c.delayed_syn_ops), (4, 2));
}

#[test]
fn a_cross_core_spike_travels_a_known_number_of_hops() {
    // Chip 0 core 0 (tile x 0, y 0) → chip 0 core 127 (tile x 7, y 3): 7
    // hops east–west, 3 north–south; and → chip 1 core 0: one chip hop.
    let src_addr = CoreAddr::new(0, 0);
    let mut src = CoreImage::new(src_addr);
    src.add_cx(lif(), VthMant::new(1).unwrap(), BiasMant::new(100).unwrap(), BiasExp::new(0).unwrap());
    let mut cores = vec![];
    for addr in [CoreAddr::new(0, 127), CoreAddr::new(1, 0)] {
        let mut c = CoreImage::new(addr);
        add(&mut c, 1, 0);
        let f = c.format(fmt(0));
        let axon =
            c.add_input_axon(vec![Synapse { target: 0, weight_mant: 1, delay: Delay::new(0).unwrap(), format: f }]);
        src.connect(0, AxonAddr { core: addr, axon });
        cores.push(c);
    }
    cores.insert(0, src);
    let mut chip = chip_of(cores, vec![]);
    chip.step().unwrap(); // the source spikes at step 1
    let (_, c) = chip.core_counts().next().unwrap();
    assert_eq!((c.spikes, c.msgs_out), (1, 2));
    assert_eq!((c.hops_east_west, c.hops_north_south), (7, 3));
    assert_eq!((c.chip_hops_east_west, c.chip_hops_north_south), (1, 0));
    let core = chip.core_timings()[0];
    assert_eq!(core.routing_ps, 2 * 2_100 + 7 * 4_100 + 3 * 6_500 + 100_000);
    assert_eq!(core.routing_fj, 2 * 1_700 + 7 * 3_000 + 3 * 4_000 + 100_000);
    // Two chips in use: the barrier spans them.
    assert!(chip.step_timing().unwrap().barrier_ps > T.barrier_32_tiles_ps);
}

#[test]
fn the_model_is_linear_in_every_count() {
    let base = chip::core::CoreCounts {
        axons_in: 3,
        syn_ops: 40,
        delayed_syn_ops: 5,
        cx_updates: 30,
        update_slots: 32,
        active_updates: 20,
        spikes: 4,
        msgs_out: 6,
        hops_east_west: 9,
        hops_north_south: 2,
        chip_hops_east_west: 1,
        chip_hops_north_south: 1,
    };
    let double = chip::core::CoreCounts {
        axons_in: 6,
        syn_ops: 80,
        delayed_syn_ops: 10,
        cx_updates: 60,
        update_slots: 64,
        active_updates: 40,
        spikes: 8,
        msgs_out: 12,
        hops_east_west: 18,
        hops_north_south: 4,
        chip_hops_east_west: 2,
        chip_hops_north_south: 2,
    };
    let a = T.core(CoreAddr::new(0, 0), &base);
    let b = T.core(CoreAddr::new(0, 0), &double);
    assert_eq!((2 * a.total_ps(), 2 * a.total_fj()), (b.total_ps(), b.total_fj()));
    // Each count alone adds its own figure.
    let one_more = chip::core::CoreCounts { syn_ops: 41, ..base };
    assert_eq!(T.core(CoreAddr::new(0, 0), &one_more).total_fj() - a.total_fj(), T.syn_op.fj);
}

#[test]
fn the_energy_of_one_synaptic_op_comes_out_end_to_end() {
    // Two networks that differ only in synapses: 200 always-active
    // compartments (bias 1), and a spike every step into an axon of 50 or of
    // 150 synapses. Over 1000 steps the dynamic energy differs by exactly
    // 100 000 synaptic ops × 23.6 pJ (Davies 2018, Table 2).
    let run = |fanout: u16| {
        let addr = CoreAddr::new(0, 0);
        let mut core = CoreImage::new(addr);
        add(&mut core, 200, 1);
        let f = core.format(fmt(0));
        let axon = core.add_input_axon(
            (0..fanout)
                .map(|t| Synapse { target: t, weight_mant: 1, delay: Delay::new(0).unwrap(), format: f })
                .collect(),
        );
        let stimuli = (1..=1000).map(|time| Stimulus { time, axon: AxonAddr { core: addr, axon } }).collect();
        let mut chip = chip_of(vec![core], stimuli);
        chip.run(1001).unwrap();
        let (t, _) = chip.timing_totals().unwrap();
        t.total_fj - t.static_fj
    };
    let per_op_pj = (run(150) - run(50)) as f64 / 1000.0 / 100_000.0;
    assert_eq!(per_op_pj, 23.6);
}
