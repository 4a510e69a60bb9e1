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
    /// Emulated timesteps per second of wall time.
    pub steps_per_s: f64,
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

/// Runs `image` for at least `min_time` after a warm-up and reports the
/// rate; with `timing`, the cost model runs every step too.
pub fn measure(image: &Image, threads: usize, min_time: Duration, timing: Option<&'static CostTable>) -> BenchResult {
    let mut chip = Chip::new(image, &SnipRegistry::builtin()).expect("benchmark images are valid");
    chip.set_threads(threads);
    chip.set_timing(timing);
    let n_cx = chip.n_compartments();
    let step = |chip: &mut Chip| chip.step().expect("benchmark images have no SNIPs");
    for _ in 0..200 {
        step(&mut chip);
    }
    let (mut steps, mut spikes, mut syn_ops) = (0u64, 0u64, 0u64);
    let start = Instant::now();
    let mut batch = 1u64;
    loop {
        for _ in 0..batch {
            step(&mut chip);
            let (s, o) = chip.activity();
            spikes += s;
            syn_ops += o;
        }
        steps += batch;
        if start.elapsed() >= min_time {
            break;
        }
        batch = (batch * 2).min(1 << 16);
    }
    let secs = start.elapsed().as_secs_f64();
    let mem = chip.memory();
    BenchResult {
        workload: if timing.is_some() { format!("{}+timing", image.name) } else { image.name.clone() },
        steps_per_s: steps as f64 / secs,
        compartment_updates_per_s: (steps * n_cx as u64) as f64 / secs,
        compartments: n_cx,
        threads,
        steps,
        spike_fraction: spikes as f64 / (steps * n_cx as u64) as f64,
        syn_ops_per_step: syn_ops as f64 / steps as f64,
        syn_events_per_s: syn_ops as f64 / secs,
        ns_per_compartment_step: secs * 1e9 / (steps * n_cx as u64) as f64,
        bytes_per_compartment: mem.bytes_per_compartment(),
        bytes_per_synapse: mem.bytes_per_synapse(),
        chip_bytes_per_synapse: mem.chip_bytes_per_synapse(),
    }
}
