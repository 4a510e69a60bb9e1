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
use chip::networks;
use chip::probe::{resolve, ProbeFormat, ProbeWriter};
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
        /// Threads for the spiking phase (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Write one of the shipped example networks as an image file.
    Example {
        /// Which network.
        #[arg(value_enum)]
        name: ExampleName,
        /// Where to write the image.
        #[arg(short, long, value_name = "FILE")]
        out: PathBuf,
    },
    /// Measure emulated timesteps per second on the benchmark workloads.
    Bench {
        /// One JSON object per workload instead of a table.
        #[arg(long)]
        json: bool,
        /// Seconds to time each workload.
        #[arg(long, default_value_t = 3.0)]
        seconds: f64,
        /// Only this workload.
        #[arg(long, value_enum)]
        workload: Option<Workload>,
        /// Threads for the chip128 workload (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum ExampleName {
    /// The paper's two-compartment facilitation module driven by a spike source.
    Facilitation,
    /// 60 compartments shaped like the paper's 6-joint Jaco controller.
    Jaco60,
    /// A full 128-core chip, 131,072 compartments.
    Chip128,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Workload {
    /// The 60-compartment Jaco-shaped controller, one thread.
    Jaco60,
    /// The full 128-core chip, all threads.
    Chip128,
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        // `chipemu … | head` closing the pipe early is not an error.
        Err(e) if e.downcast_ref::<io::Error>().is_some_and(|e| e.kind() == io::ErrorKind::BrokenPipe) => {
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("chipemu: error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run { image, steps, probes, out, format, threads } => {
            run_image(image, steps, probes, out, format, threads)
        }
        Command::Example { name, out } => {
            let img = match name {
                ExampleName::Facilitation => networks::facilitation(),
                ExampleName::Jaco60 => networks::jaco60(),
                ExampleName::Chip128 => networks::chip128(),
            };
            img.save(&out)?;
            Ok(())
        }
        Command::Bench { json, seconds, workload, threads } => bench(json, seconds, workload, threads),
    }
}

fn run_image(
    path: PathBuf,
    steps: u32,
    probes: Vec<String>,
    out: Option<PathBuf>,
    format: Option<ProbeFormat>,
    threads: Option<usize>,
) -> Result<()> {
    let image = Image::load(&path)?;
    let mut chip = Chip::new(&image, &SnipRegistry::builtin()).with_context(|| path.display().to_string())?;
    if let Some(t) = threads {
        chip.set_threads(t);
    }
    let targets = if probes.is_empty() { vec!["all".to_string()] } else { probes };
    let mut list = Vec::new();
    for t in &targets {
        list.extend(resolve(&image, t).map_err(anyhow::Error::msg)?);
    }
    let format = format.unwrap_or(match out.as_ref().and_then(|p| p.extension()) {
        Some(ext) if ext == "jsonl" || ext == "json" => ProbeFormat::Jsonl,
        _ => ProbeFormat::Csv,
    });
    let sink: Box<dyn Write> = match &out {
        Some(p) => Box::new(BufWriter::new(File::create(p).with_context(|| format!("cannot create {}", p.display()))?)),
        None => Box::new(BufWriter::new(io::stdout().lock())),
    };
    let mut writer = ProbeWriter::new(sink, format, list)?;
    for _ in 0..steps {
        chip.step()?;
        writer.record(&chip)?;
    }
    writer.finish()?;
    let ov = chip.overflow();
    if ov != Default::default() {
        eprintln!(
            "chipemu: overflow events: q0 wraps {}, u wraps {}, u+bias wraps {}, v clipped high {}, low {}",
            ov.q_wraps, ov.u_wraps, ov.u2_wraps, ov.v_clips_high, ov.v_clips_low
        );
    }
    Ok(())
}

fn bench(json: bool, seconds: f64, only: Option<Workload>, threads: Option<usize>) -> Result<()> {
    if !(seconds > 0.0 && seconds.is_finite()) {
        bail!("--seconds must be a positive number, not {seconds}");
    }
    let time = Duration::from_secs_f64(seconds);
    let all_threads = threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let mut results: Vec<BenchResult> = Vec::new();
    if only.is_none_or(|w| w == Workload::Jaco60) {
        results.push(measure(&networks::jaco60(), 1, time));
    }
    if only.is_none_or(|w| w == Workload::Chip128) {
        results.push(measure(&networks::chip128(), all_threads, time));
    }
    let mut out = io::stdout().lock();
    if json {
        for r in &results {
            writeln!(out, "{}", serde_json::to_string(r)?)?;
        }
    } else {
        writeln!(
            out,
            "{:<10} {:>12} {:>8} {:>14} {:>18} {:>8} {:>10}",
            "workload", "compartments", "threads", "steps/s", "cx updates/s", "spiking", "syn ops"
        )?;
        for r in &results {
            writeln!(
                out,
                "{:<10} {:>12} {:>8} {:>14.0} {:>18.0} {:>7.2}% {:>10.0}",
                r.workload,
                r.compartments,
                r.threads,
                r.steps_per_s,
                r.compartment_updates_per_s,
                r.spike_fraction * 100.0,
                r.syn_ops_per_step
            )?;
        }
    }
    Ok(())
}
