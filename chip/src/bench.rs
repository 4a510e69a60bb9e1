//! The timing loop of `chipemu bench`: runs a network for a while and
//! reports emulated timesteps per second.

use std::time::{Duration, Instant};

use serde::Serialize;

use crate::emulator::Chip;
use crate::image::Image;
use crate::snip::SnipRegistry;
use crate::timing::CostTable;

/// One benchmark result; `chipemu bench --json` prints one per line.
#[derive(Debug, Clone, Serialize)]
pub struct BenchResult {
    /// Workload name.
    pub workload: String,
    /// Emulated timesteps per second of wall time (the median of the
    /// rounds).
    pub steps_per_s: f64,
    /// Timed rounds, each at least the asked time.
    pub repeats: usize,
    /// The slowest round's steps per second.
    pub steps_per_s_min: f64,
    /// The fastest round's steps per second.
    pub steps_per_s_max: f64,
    /// Compartment updates per second (steps/s × compartments).
    pub compartment_updates_per_s: f64,
    /// Compartments in the network.
    pub compartments: usize,
    /// Threads the spiking phase could use.
    pub threads: usize,
    /// Timed steps.
    pub steps: u64,
    /// Mean fraction of compartments spiking per step.
    pub spike_fraction: f64,
    /// Mean synaptic operations per step.
    pub syn_ops_per_step: f64,
    /// Synaptic events (spike × synapse deliveries) per second.
    pub syn_events_per_s: f64,
    /// Wall time per compartment per step, ns.
    pub ns_per_compartment_step: f64,
    /// Emulator memory per compartment (state, configuration, routes), bytes.
    pub bytes_per_compartment: f64,
    /// Emulator memory per synapse, bytes.
    pub bytes_per_synapse: f64,
    /// The chip's own synapse memory per synapse for the same network, bytes.
    pub chip_bytes_per_synapse: f64,
}

/// Runs `image` for `repeats` rounds of at least `min_time` each, after a
/// warm-up, and reports the median round's rate with the slowest and
/// fastest (on a shared machine the spread says how far to trust one
/// number); with `timing`, the cost model runs every step too. The rates
/// derived from steps per second use the median; the per-step means
/// (spiking, synaptic operations) cover all rounds.
pub fn measure(
    image: &Image,
    threads: usize,
    min_time: Duration,
    timing: Option<&'static CostTable>,
    repeats: usize,
) -> BenchResult {
    let mut chip = Chip::new(image, &SnipRegistry::builtin()).expect("benchmark images are valid");
    chip.set_threads(threads);
    chip.set_timing(timing);
    let n_cx = chip.n_compartments();
    let step = |chip: &mut Chip| chip.step().expect("benchmark images have no SNIPs");
    for _ in 0..200 {
        step(&mut chip);
    }
    let (mut steps, mut spikes, mut syn_ops) = (0u64, 0u64, 0u64);
    let repeats = repeats.max(1);
    let mut rates = Vec::with_capacity(repeats);
    for _ in 0..repeats {
        let (start, mut round, mut batch) = (Instant::now(), 0u64, 1u64);
        loop {
            for _ in 0..batch {
                step(&mut chip);
                let (s, o) = chip.activity();
                spikes += s;
                syn_ops += o;
            }
            round += batch;
            if start.elapsed() >= min_time {
                break;
            }
            batch = (batch * 2).min(1 << 16);
        }
        let t = start.elapsed().as_secs_f64();
        rates.push(round as f64 / t);
        steps += round;
    }
    rates.sort_by(f64::total_cmp);
    let rate = rates[rates.len() / 2];
    let syn_ops_per_step = syn_ops as f64 / steps as f64;
    let mem = chip.memory();
    BenchResult {
        workload: if timing.is_some() { format!("{}+timing", image.name) } else { image.name.clone() },
        steps_per_s: rate,
        repeats: rates.len(),
        steps_per_s_min: rates[0],
        steps_per_s_max: rates[rates.len() - 1],
        compartment_updates_per_s: rate * n_cx as f64,
        compartments: n_cx,
        threads,
        steps,
        spike_fraction: spikes as f64 / (steps * n_cx as u64) as f64,
        syn_ops_per_step,
        syn_events_per_s: syn_ops_per_step * rate,
        ns_per_compartment_step: 1e9 / (rate * n_cx as f64),
        bytes_per_compartment: mem.bytes_per_compartment(),
        bytes_per_synapse: mem.bytes_per_synapse(),
        chip_bytes_per_synapse: mem.chip_bytes_per_synapse(),
    }
}
