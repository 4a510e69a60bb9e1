//! `host`: close the control loop between a simulated arm and the emulated
//! chip, and write what happened.
//!
//! Exit codes: 0 ok, 2 bad input or a failed run.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand, ValueEnum};

use host::run::{embedded_jaco, ipc_jaco, metrics, run_jaco, write_outputs, ControllerKind};

#[derive(Parser)]
#[command(name = "host", version, about = "Drive a simulated arm with a controller on the emulated chip")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the closed loop and write trajectory.csv, spikes.csv and metrics.json.
    Run {
        /// The arm.
        #[arg(long, value_enum, default_value_t = ArmName::Jaco)]
        arm: ArmName,
        /// The controller.
        #[arg(long, value_enum, default_value_t = Controller::SnnChip)]
        controller: Controller,
        /// Joint targets in rad, comma-separated (default: the start pose with
        /// joint 1 moved by +0.5 rad, the paper's Table I movement).
        #[arg(long, value_delimiter = ',', num_args = 1..)]
        targets: Option<Vec<f64>>,
        /// Simulated seconds.
        #[arg(long, default_value_t = 3.0)]
        duration: f64,
        /// Output directory.
        #[arg(long, default_value = "out/run")]
        out: PathBuf,
        /// With snn-cpu: mechanisms to switch off, e.g. `psi` or `psi,facilitation`.
        #[arg(long, value_enum, value_delimiter = ',')]
        ablate: Vec<Mechanism>,
        /// Where the chip runs: in this process, or on a `chipemu serve`.
        #[arg(long, value_enum, default_value_t = ChipAt::Embedded)]
        chip: ChipAt,
        /// With --chip ipc: the board the server serves.
        #[arg(long, default_value = "loihi0")]
        board: String,
    },
    /// Replay a torque sequence open loop through the plant, one row per model step.
    Plant {
        /// The arm.
        #[arg(long, value_enum)]
        arm: PlantArm,
        /// Joint torques, N·m: one comma-separated row per model step (header optional).
        #[arg(long)]
        torques: PathBuf,
        /// Where to write t, q…, qd…, ee_x, ee_y, ee_z.
        #[arg(long)]
        out: PathBuf,
    },
    /// Time the link round trip over iceoryx2 (against a `chipemu serve` it
    /// starts) and the closed loop's speed, embedded and ipc.
    Bench {
        /// One JSON object per measure instead of a table.
        #[arg(long)]
        json: bool,
        /// Round trips to time.
        #[arg(long, default_value_t = 20_000)]
        round_trips: usize,
        /// Simulated seconds of closed loop to time.
        #[arg(long, default_value_t = 5.0)]
        seconds: f64,
    },
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Mechanism {
    /// Presynaptic inhibition.
    Psi,
    /// Synaptic facilitation.
    Facilitation,
}

#[derive(Clone, Copy, ValueEnum)]
enum PlantArm {
    /// Jaco2 from its start pose (Euler, 1 ms).
    Jaco,
    /// Reacher from q = 0 (RK4, 10 ms).
    Reacher,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ChipAt {
    /// The chip in the host's process (no server).
    Embedded,
    /// A `chipemu serve --board NAME` process over iceoryx2.
    Ipc,
}

#[derive(Clone, Copy, ValueEnum)]
enum ArmName {
    /// abr_control's 6-joint Jaco2.
    Jaco,
}

#[derive(Clone, Copy, ValueEnum)]
enum Controller {
    /// The compiled spiking controller on the emulated chip (embedded link).
    SnnChip,
    /// The operational space controller baseline.
    Pid,
    /// The paper's floating-point network (Eq. 1–5) on the CPU.
    SnnCpu,
}

fn main() -> ExitCode {
    chip::cli::exit_code("host", run(Cli::parse()))
}

fn run(cli: Cli) -> Result<()> {
    let (controller, targets, duration, out, chip, board, ablation) = match cli.command {
        Command::Run { arm: ArmName::Jaco, controller, targets, duration, out, chip, board, ablate } => {
            if !ablate.is_empty() && !matches!(controller, Controller::SnnCpu) {
                bail!("--ablate applies to --controller snn-cpu (the chip has no PSI, and its facilitation is a compartment tree)");
            }
            let ablation = host::snn_cpu::Ablation {
                psi: ablate.contains(&Mechanism::Psi),
                facilitation: ablate.contains(&Mechanism::Facilitation),
            };
            (controller, targets, duration, out, chip, board, ablation)
        }
        Command::Bench { json, round_trips, seconds } => return bench(json, round_trips, seconds),
        Command::Plant { arm, torques, out } => {
            let n = match arm {
                PlantArm::Jaco => {
                    let rows = host::replay_cli::read_torques::<6>(&torques)?;
                    host::replay_cli::replay_to_csv(&plant::arms::jaco2(), plant::arms::JACO_START, &rows, &out)?
                }
                PlantArm::Reacher => {
                    let rows = host::replay_cli::read_torques::<2>(&torques)?;
                    host::replay_cli::replay_to_csv(&plant::arms::reacher(), [0.0, 0.0], &rows, &out)?
                }
            };
            eprintln!("host: wrote {n} states to {}", out.display());
            return Ok(());
        }
    };
    if !(duration > 0.0 && duration.is_finite()) {
        bail!("--duration must be a positive number of seconds, not {duration}");
    }
    let start = plant::arms::JACO_START;
    let target: [f64; 6] = match targets {
        None => {
            let mut t = start;
            t[0] += 0.5;
            t
        }
        Some(v) => v
            .try_into()
            .map_err(|v: Vec<f64>| anyhow::anyhow!("--targets needs 6 joint angles for Jaco, got {}", v.len()))?,
    };
    let rec = match controller {
        Controller::Pid => run_jaco(ControllerKind::Pid, start, target, duration, None, None)?,
        Controller::SnnCpu => {
            let (image, settings) = host::run::compile_jaco()?;
            run_jaco(ControllerKind::SnnCpu(ablation), start, target, duration, None, Some((&image, settings)))?
        }
        Controller::SnnChip if chip == ChipAt::Ipc => {
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            let (image, settings, mut link) = ipc_jaco(&board, &out.join("controller.img"))?;
            run_jaco(ControllerKind::SnnChip, start, target, duration, Some(&mut link), Some((&image, settings)))?
        }
        Controller::SnnChip => {
            let (image, settings, mut link) = embedded_jaco()?;
            run_jaco(ControllerKind::SnnChip, start, target, duration, Some(&mut link), Some((&image, settings)))?
        }
    };
    let m = metrics(&rec, plant::arms::jaco2().timestep);
    write_outputs(&out, &rec, &m).with_context(|| format!("writing {}", out.display()))?;
    let worst = m.final_error_rad.iter().map(|e| e.abs()).fold(0.0, f64::max);
    eprintln!(
        "host: {} s of Jaco2 under {}: largest final joint error {:.4} rad, peak end-effector jerk {:.2} m/s³; wrote {}",
        duration,
        match controller {
            Controller::Pid => "pid",
            Controller::SnnChip => "snn-chip",
            Controller::SnnCpu => "snn-cpu",
        },
        worst,
        m.end_effector.peak_jerk,
        out.display()
    );
    Ok(())
}

fn bench(json: bool, round_trips: usize, seconds: f64) -> Result<()> {
    if round_trips < 10 || !(seconds > 0.0 && seconds.is_finite()) {
        bail!("--round-trips must be at least 10 and --seconds positive");
    }
    let exe = std::env::current_exe().context("locating the host binary")?;
    let chipemu = exe.with_file_name("chipemu");
    if !chipemu.exists() {
        bail!("{} not found: build it with `cargo build --release -p chip`", chipemu.display());
    }
    let scratch = std::env::temp_dir().join(format!("chipemu-host-bench-{}", std::process::id()));
    let lines = host::bench::bench(&chipemu, &scratch, round_trips, seconds);
    let _ = std::fs::remove_dir_all(&scratch);
    let lines = lines?;
    for l in &lines {
        if json {
            println!("{}", serde_json::to_string(l)?);
        } else if let Some(p99) = l.p99 {
            println!("{:<40} median {:>8.2} µs   p99 {:>8.2} µs   ({} round trips)", l.measure, l.median, p99, l.n);
        } else {
            println!("{:<40} {:>8.1}× real time   ({} s simulated)", l.measure, l.median, l.n);
        }
    }
    Ok(())
}
