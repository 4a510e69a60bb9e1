//! `chipemu`: run chip images offline and benchmark the emulator.
//!
//! Exit codes: 0 ok, 2 bad input (image, arguments, I/O).

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand, ValueEnum};

use chip::bench::{measure, BenchResult};
use chip::inputs::Inputs;
use chip::networks;
use chip::probe::{resolve, ProbeFormat, ProbeWriter};
use chip::timing::{self, CoreTiming, CostTable, StepTiming};
use chip::{Chip, Image, SnipRegistry};

#[derive(Parser)]
#[command(name = "chipemu", version, about = "A bit-accurate Loihi-class chip emulator")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run an image for N steps and write per-step probes (u, v, spike).
    Run {
        /// The chip image (from `netlist compile` or `chipemu example`).
        image: PathBuf,
        /// Timesteps to run.
        #[arg(long)]
        steps: u32,
        /// What to probe: `all`, a compartment name in the image, or
        /// `chip:core:cx`. Repeat for several; default `all`.
        #[arg(long = "probe", value_name = "TARGET")]
        probes: Vec<String>,
        /// Write probes here instead of standard output.
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
        /// Output format; default from the --out extension (.jsonl → jsonl), else csv.
        #[arg(long, value_enum)]
        format: Option<ProbeFormat>,
        /// Bias writes and spike injections per step: CSV rows
        /// `step,bias,NAME,mant,exp` or `step,spike,NAME` (or JSON lines).
        #[arg(long, value_name = "FILE")]
        inputs: Option<PathBuf>,
        /// Threads for the spiking phase (default: all cores).
        #[arg(long, value_parser = clap::value_parser!(u16).range(1..=MAX_THREADS))]
        threads: Option<u16>,
        /// Print what the run would cost on the real chip: time and energy
        /// per phase (docs/timing-model.md). Probes then need --out.
        #[arg(long)]
        timing: bool,
        /// With --timing: JSON instead of a table.
        #[arg(long, requires = "timing")]
        json: bool,
        /// With --timing: the per-operation figures to use.
        #[arg(long, value_enum, default_value_t = Costs::Davies2018, requires = "timing")]
        costs: Costs,
        /// After the last step, write every compartment's u, v and spike
        /// counter here (CSV: chip,core,cx,u,v,spike_count).
        #[arg(long, value_name = "FILE")]
        final_state: Option<PathBuf>,
    },
    /// Serve the chip to a host over iceoryx2 (docs/protocol.md).
    Serve {
        /// Board name: the services are BOARD/write, BOARD/read, BOARD/control.
        #[arg(long, default_value = "loihi0")]
        board: String,
        /// An image to load at start (hosts can also load one).
        #[arg(long)]
        image: Option<PathBuf>,
        /// The timing model whose latency and energy the spike frames carry.
        #[arg(long, value_enum, default_value_t = Costs::Davies2018)]
        costs: Costs,
        /// No chip: answer this many bias frames at once with empty spike
        /// frames, then exit (the link's floor, timed by `host bench`).
        #[arg(long, value_name = "FRAMES", conflicts_with = "image")]
        echo: Option<u64>,
    },
    /// Write one of the shipped example networks as an image file.
    Example {
        /// Which network.
        #[arg(value_enum)]
        name: ExampleName,
        /// Where to write the image.
        #[arg(short, long, value_name = "FILE")]
        out: PathBuf,
        /// For `board`: chips on the board.
        #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u16).range(1..=64))]
        chips: u16,
        /// For `board`: cores per chip.
        #[arg(long, default_value_t = 128, value_parser = clap::value_parser!(u8).range(1..=128))]
        cores: u8,
    },
    /// Measure emulated timesteps per second on the benchmark workloads.
    Bench {
        /// One JSON object per workload instead of a table.
        #[arg(long)]
        json: bool,
        /// Seconds to time each workload.
        #[arg(long, default_value_t = 3.0)]
        seconds: f64,
        /// Only this workload: jaco60, chip128 or random:N (N compartments,
        /// 10 random synapses each, about 5 % spiking).
        #[arg(long, value_parser = parse_workload)]
        workload: Option<Workload>,
        /// Threads for the chip128 and random workloads (default: all cores).
        #[arg(long, value_parser = clap::value_parser!(u16).range(1..=MAX_THREADS))]
        threads: Option<u16>,
        /// Also time each workload with the cost model on.
        #[arg(long)]
        timing: bool,
        /// Time each workload this many times (each for --seconds) and
        /// report the median with the slowest and fastest round.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=100))]
        repeats: u16,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum Costs {
    /// Davies et al. 2018, Table 2 (pre-silicon).
    Davies2018,
    /// SANA-FE's values calibrated on Loihi silicon.
    SanaFe,
}

impl Costs {
    fn table(self) -> &'static CostTable {
        match self {
            Costs::Davies2018 => &timing::DAVIES_2018,
            Costs::SanaFe => &timing::SANA_FE,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum ExampleName {
    /// The paper's two-compartment facilitation module driven by a spike source.
    Facilitation,
    /// 60 compartments shaped like the paper's 6-joint Jaco controller.
    Jaco60,
    /// A full 128-core chip, 131,072 compartments.
    Chip128,
    /// `--chips` chips of `--cores` cores wired like chip128 across the
    /// board (spikes cross every chip boundary), with delays, trees and the
    /// I/O SNIP.
    Board,
}

/// The seed of every `board` network.
const BOARD_SEED: u64 = 0xb0a2d;

#[derive(Clone, Copy, PartialEq, Eq)]
enum Workload {
    /// The 60-compartment Jaco-shaped controller, one thread.
    Jaco60,
    /// The full 128-core chip, all threads.
    Chip128,
    /// `random:N`, all threads.
    Random(usize),
    /// `boardK`: K chips of the `board` example, one thread per rank.
    Board(u16),
}

/// The seed of every `random:N` network (the same network every run).
const RANDOM_SEED: u64 = 1;
/// The largest `random:N`.
const MAX_RANDOM_N: usize = 1 << 22;

fn parse_workload(s: &str) -> Result<Workload, String> {
    match s {
        "jaco60" => Ok(Workload::Jaco60),
        "chip128" => Ok(Workload::Chip128),
        _ if s.starts_with("board") => match s["board".len()..].parse::<u16>() {
            Ok(k) if (1..=64).contains(&k) => Ok(Workload::Board(k)),
            _ => Err("boardK takes K from 1 to 64 chips".into()),
        },
        _ => match s.strip_prefix("random:").map(str::parse::<usize>) {
            Some(Ok(n)) if (1..=MAX_RANDOM_N).contains(&n) => Ok(Workload::Random(n)),
            Some(_) => Err(format!("random:N takes N from 1 to {MAX_RANDOM_N}")),
            None => Err("one of jaco60, chip128, random:N, boardK".into()),
        },
    }
}

/// Most steps one `chipemu run` takes (a day of 1 ms steps is 86.4 M).
const MAX_STEPS: u32 = 1_000_000_000;
/// Most threads a run may ask for.
const MAX_THREADS: i64 = 1024;

fn main() -> ExitCode {
    let cli: Cli = chip::cli::parse("chipemu");
    #[cfg(feature = "mpi")]
    {
        // Under mpirun every rank runs this binary: rank 0 runs the command
        // and leads; the others follow it until it exits.
        if let Some(universe) = mpi::initialize() {
            let comm = chip::comm::MpiComm::new(&universe);
            use chip::distributed::Comm;
            if comm.size() > 1 {
                let split = matches!(
                    cli.command,
                    Command::Run { .. }
                        | Command::Serve { echo: None, .. }
                        | Command::Bench { workload: Some(Workload::Board(_)), .. }
                );
                if !split {
                    eprintln!("chipemu: error: only `run`, `serve` and `bench --workload boardK` run over MPI ranks");
                    return ExitCode::from(2);
                }
                if comm.rank() != 0 {
                    return match chip::distributed::follow(Box::new(comm), &SnipRegistry::builtin()) {
                        Ok(()) => ExitCode::SUCCESS,
                        Err(e) => {
                            eprintln!("chipemu: error: {e}");
                            ExitCode::from(2)
                        }
                    };
                }
                let leader = chip::distributed::Leader::new(Box::new(comm));
                return chip::cli::exit_code("chipemu", run(cli, Some(leader)));
            }
        }
    }
    chip::cli::exit_code("chipemu", run(cli, None))
}

fn run(cli: Cli, leader: Option<chip::distributed::Leader>) -> Result<()> {
    match cli.command {
        Command::Run { image, steps, probes, out, format, inputs, threads, timing, json, costs, final_state } => {
            let timing = timing.then_some((costs.table(), json));
            let threads = threads.map(usize::from);
            let args = RunArgs { path: image, steps, probes, out, format, inputs, threads, timing, final_state };
            run_image(args, leader)
        }
        Command::Serve { board, echo: Some(frames), .. } => {
            chip::link::ipc::echo(&board, frames)?;
            Ok(())
        }
        Command::Serve { board, image, costs, echo: None } => {
            let image = image.map(|p| Image::load_for(&p, &SnipRegistry::builtin())).transpose()?;
            chip::link::ipc::serve(&board, image, &SnipRegistry::builtin(), Some(costs.table()), leader)?;
            Ok(())
        }
        Command::Example { name, out, chips, cores } => {
            let img = match name {
                ExampleName::Facilitation => networks::facilitation(),
                ExampleName::Jaco60 => networks::jaco60(),
                ExampleName::Chip128 => networks::chip128(),
                ExampleName::Board => networks::board(chips, cores, BOARD_SEED),
            };
            img.save(&out)?;
            Ok(())
        }
        Command::Bench { json, seconds, workload: Some(Workload::Board(k)), .. } => {
            bench_board(k, seconds, json, leader)
        }
        Command::Bench { json, seconds, workload, threads, timing, repeats } => {
            bench(json, seconds, workload, threads.map(usize::from), timing, usize::from(repeats))
        }
    }
}

struct RunArgs {
    path: PathBuf,
    steps: u32,
    probes: Vec<String>,
    out: Option<PathBuf>,
    format: Option<ProbeFormat>,
    inputs: Option<PathBuf>,
    threads: Option<usize>,
    /// The cost table, and whether to print JSON.
    timing: Option<(&'static CostTable, bool)>,
    final_state: Option<PathBuf>,
}

fn run_image(a: RunArgs, mut leader: Option<chip::distributed::Leader>) -> Result<()> {
    if a.steps > MAX_STEPS {
        bail!("--steps {}: a run is at most {MAX_STEPS} steps", a.steps);
    }
    let image = Image::load_for(&a.path, &SnipRegistry::builtin())?;
    let registry = SnipRegistry::builtin();
    let mut chip = match leader.as_mut() {
        Some(l) => l.load(&image, &registry),
        None => Chip::new(&image, &registry),
    }
    .with_context(|| a.path.display().to_string())?;
    if let Some(t) = a.threads {
        chip.set_threads(t);
    }
    if a.timing.is_some() && a.out.is_none() && !a.probes.is_empty() {
        bail!("with --timing the timing report goes to standard output; write probes with --out FILE");
    }
    let want_probes = a.timing.is_none() || a.out.is_some();
    let targets = if a.probes.is_empty() { vec!["all".to_string()] } else { a.probes };
    let mut list = Vec::new();
    for t in &targets {
        list.extend(resolve(&image, t).map_err(|e| anyhow::anyhow!("--probe {t}: {e}"))?);
    }
    if want_probes {
        chip.touch(&list.iter().map(|p| p.cx).collect::<Vec<_>>())?;
    }
    let mut inputs = match &a.inputs {
        Some(p) => Inputs::load(p, &image, a.steps).map_err(anyhow::Error::msg)?,
        None => {
            if !image.bias_ports.is_empty() {
                eprintln!(
                    "chipemu: note: image '{}' has {} bias port(s) and no --inputs drives them; they keep their \
                     compiled biases (`netlist report` lists the ports)",
                    image.name,
                    image.bias_ports.len()
                );
            }
            Inputs::default()
        }
    };
    let format = a.format.unwrap_or(match a.out.as_ref().and_then(|p| p.extension()) {
        Some(ext) if ext == "jsonl" || ext == "json" => ProbeFormat::Jsonl,
        _ => ProbeFormat::Csv,
    });
    let mut writer = if want_probes {
        let sink: Box<dyn Write> = match &a.out {
            Some(p) => {
                Box::new(BufWriter::new(File::create(p).with_context(|| format!("cannot create {}", p.display()))?))
            }
            None => Box::new(BufWriter::new(io::stdout().lock())),
        };
        Some(ProbeWriter::new(sink, format, list)?)
    } else {
        None
    };
    chip.set_timing(a.timing.map(|t| t.0));
    let mut per_core: Vec<CoreTiming> = Vec::new();
    for _ in 0..a.steps {
        inputs.apply(&mut chip)?;
        chip.step()?;
        if let Some(w) = &mut writer {
            w.record(&chip)?;
        }
        if a.timing.is_some() {
            let now = chip.core_timings();
            if per_core.is_empty() {
                per_core = now;
            } else {
                for (acc, c) in per_core.iter_mut().zip(&now) {
                    acc.accumulate(c);
                }
            }
        }
    }
    if let Some(w) = writer {
        w.finish()?;
    }
    // Other ranks' cores report their state and overflow counts through
    // one sync (a no-op on an undivided board).
    chip.sync_all();
    if let Some(path) = &a.final_state {
        let mut f = BufWriter::new(File::create(path).with_context(|| format!("cannot create {}", path.display()))?);
        writeln!(f, "chip,core,cx,u,v,spike_count")?;
        for cx in chip.compartments().collect::<Vec<_>>() {
            let (u, v, n) = (chip.u(cx)?, chip.v(cx)?, chip.spike_count(cx)?);
            writeln!(f, "{},{},{},{u},{v},{n}", cx.core.chip, cx.core.core, cx.cx)?;
        }
        f.flush()?;
    }
    if chip.ranks() > 1 {
        let (t, _) = chip.exchange_stats();
        eprintln!("chipemu: {} ranks; rank 0 spent {:.3} s in the exchange", chip.ranks(), t.as_secs_f64());
    }
    let ov = chip.overflow();
    if ov != Default::default() {
        eprintln!(
            "chipemu: overflow events: q0 wraps {}, u wraps {}, u+bias wraps {}, v clipped high {}, low {}",
            ov.q_wraps, ov.u_wraps, ov.u2_wraps, ov.v_clips_high, ov.v_clips_low
        );
    }
    if let (Some((table, json)), Some((total, steps))) = (a.timing, chip.timing_totals()) {
        print_timing(table, total, steps, &per_core, json)?;
    }
    Ok(())
}

fn print_timing(table: &CostTable, total: &StepTiming, steps: u64, per_core: &[CoreTiming], json: bool) -> Result<()> {
    let mut out = io::stdout().lock();
    if json {
        let v = serde_json::json!({
            "cost_table": table.name,
            "cycle": "1 ps of modelled chip time",
            "steps": steps,
            "total": total,
            "mean_latency_ns": total.latency_ps as f64 / 1000.0 / steps.max(1) as f64,
            "mean_energy_nj": total.total_fj as f64 / 1e6 / steps.max(1) as f64,
            "per_core": per_core,
        });
        writeln!(out, "{v}")?;
        return Ok(());
    }
    let n = steps.max(1) as f64;
    let ns = |ps: u64| ps as f64 / 1000.0 / n;
    let nj = |fj: u64| fj as f64 / 1e6 / n;
    writeln!(out, "timing model {} over {steps} steps (1 cycle = 1 ps of chip time)", table.name)?;
    writeln!(out, "{:<22} {:>14} {:>16}", "phase", "ns / step", "nJ / step")?;
    let spiking_fj = total.synaptic_fj + total.update_fj + total.routing_fj;
    let rows: [(&str, Option<u64>, u64); 9] = [
        ("spiking", Some(total.spiking_ps), spiking_fj),
        ("  synaptic ops", None, total.synaptic_fj),
        ("  compartment updates", None, total.update_fj),
        ("  spike routing", None, total.routing_fj),
        ("learning", Some(total.learning_ps), 0),
        ("management (SNIPs)", Some(total.management_ps), total.management_fj),
        ("barrier", Some(total.barrier_ps), 0),
        ("static", None, total.static_fj),
        ("step", Some(total.latency_ps), total.total_fj),
    ];
    for (name, ps, fj) in rows {
        let t = ps.map_or(String::new(), |p| format!("{:.1}", ns(p)));
        writeln!(out, "{name:<22} {t:>14} {:>16.3}", nj(fj))?;
    }
    let rate = 1e12 * n / total.latency_ps.max(1) as f64;
    writeln!(
        out,
        "the chip would run {rate:.0} steps/s and spend {:.3} nJ per step ({:.3} µJ over the run)",
        nj(total.total_fj),
        total.total_fj as f64 / 1e9
    )?;
    if let Some(slow) = per_core.iter().max_by_key(|c| c.total_ps()) {
        writeln!(out, "slowest core: {} ({:.1} ns per step in the spiking phase)", slow.core, ns(slow.total_ps()))?;
    }
    Ok(())
}

/// `bench --workload boardK`, on the ranks of the run (one thread each):
/// steps/s, the spike exchange's bytes per step and its share of the time.
fn bench_board(chips: u16, seconds: f64, json: bool, mut leader: Option<chip::distributed::Leader>) -> Result<()> {
    if !(seconds > 0.0 && seconds <= 3600.0) {
        bail!("--seconds must be a number of seconds in (0, 3600], not {seconds}");
    }
    let image = networks::board(chips, 128, BOARD_SEED);
    let registry = SnipRegistry::builtin();
    let mut chip = match leader.as_mut() {
        Some(l) => l.load(&image, &registry)?,
        None => {
            let mut c = Chip::new(&image, &registry)?;
            c.set_threads(1);
            c
        }
    };
    chip.run(5)?; // warm up
    let (ex0, _) = chip.exchange_stats();
    let (start, mut steps, mut words) = (std::time::Instant::now(), 0u64, 0u64);
    while start.elapsed().as_secs_f64() < seconds {
        chip.step()?;
        steps += 1;
        words += chip.exchange_stats().1;
    }
    let wall = start.elapsed().as_secs_f64();
    let exchange = (chip.exchange_stats().0 - ex0).as_secs_f64();
    let row = serde_json::json!({
        "workload": format!("board{chips}"),
        "compartments": chip.n_compartments(),
        "ranks": chip.ranks(),
        "steps_per_s": steps as f64 / wall,
        "exchange_share": exchange / wall,
        "compute_ms_per_step": 1e3 * (wall - exchange) / steps as f64,
        "exchange_ms_per_step": 1e3 * exchange / steps as f64,
        "exchange_bytes_per_step": 4.0 * words as f64 / steps as f64,
    });
    if json {
        println!("{row}");
    } else {
        println!(
            "board{chips}: {} compartments on {} rank(s): {:.1} steps/s; per step {:.2} ms computing and {:.2} ms \
             exchanging ({:.0} % of the time, {:.0} kB crossing ranks)",
            chip.n_compartments(),
            chip.ranks(),
            row["steps_per_s"].as_f64().unwrap_or_default(),
            row["compute_ms_per_step"].as_f64().unwrap_or_default(),
            row["exchange_ms_per_step"].as_f64().unwrap_or_default(),
            100.0 * exchange / wall,
            4.0 * words as f64 / steps as f64 / 1e3,
        );
    }
    if let Some(l) = leader.as_mut() {
        l.unload(chip);
    }
    Ok(())
}

fn bench(
    json: bool,
    seconds: f64,
    only: Option<Workload>,
    threads: Option<usize>,
    timing: bool,
    repeats: usize,
) -> Result<()> {
    if !(seconds > 0.0 && seconds <= 3600.0) {
        bail!("--seconds must be a number of seconds in (0, 3600], not {seconds}");
    }
    let time = Duration::from_secs_f64(seconds);
    let all_threads = threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let mut results: Vec<BenchResult> = Vec::new();
    let costs = [None].into_iter().chain(timing.then_some(Some(&timing::DAVIES_2018)));
    for cost in costs {
        if only.is_none_or(|w| w == Workload::Jaco60) {
            results.push(measure(&networks::jaco60(), 1, time, cost, repeats));
        }
        if only.is_none_or(|w| w == Workload::Chip128) {
            results.push(measure(&networks::chip128(), all_threads, time, cost, repeats));
        }
        if let Some(Workload::Random(n)) = only {
            results.push(measure(&networks::random(n, RANDOM_SEED), all_threads, time, cost, repeats));
        }
    }
    let mut out = io::stdout().lock();
    if json {
        for r in &results {
            writeln!(out, "{}", serde_json::to_string(r)?)?;
        }
    } else {
        writeln!(
            out,
            "{:<17} {:>12} {:>8} {:>12} {:>16} {:>16} {:>10} {:>8} {:>10} {:>7} {:>14}",
            "workload",
            "compartments",
            "threads",
            "steps/s",
            "cx updates/s",
            "syn events/s",
            "ns/cx/step",
            "spiking",
            "syn ops",
            "B/cx",
            "B/syn (chip)"
        )?;
        let range = |r: &BenchResult| {
            if r.repeats > 1 {
                format!("   {}× {:.0}–{:.0}", r.repeats, r.steps_per_s_min, r.steps_per_s_max)
            } else {
                String::new()
            }
        };
        for r in &results {
            writeln!(
                out,
                "{:<17} {:>12} {:>8} {:>12.0} {:>16.0} {:>16.0} {:>10.2} {:>7.2}% {:>10.0} {:>7.0} {:>7.2} ({:.2}){}",
                r.workload,
                r.compartments,
                r.threads,
                r.steps_per_s,
                r.compartment_updates_per_s,
                r.syn_events_per_s,
                r.ns_per_compartment_step,
                r.spike_fraction * 100.0,
                r.syn_ops_per_step,
                r.bytes_per_compartment,
                r.bytes_per_synapse,
                r.chip_bytes_per_synapse,
                range(r)
            )?;
        }
    }
    Ok(())
}
