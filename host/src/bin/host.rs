//! `host`: close the control loop between a simulated arm and the emulated
//! chip, and write what happened.
//!
//! Exit codes: 0 ok, 2 bad input or a failed run.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand, ValueEnum};

use host::run::{embedded_jaco, ipc_jaco, metrics, run_jaco_schedule, write_outputs, ControllerKind, Schedule};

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
        #[arg(long, value_delimiter = ',', num_args = 1.., conflicts_with_all = ["ee_target", "targets_file", "random"])]
        targets: Option<Vec<f64>>,
        /// An end-effector target x,y,z in m, solved to joint angles by the plant's IK.
        #[arg(long, value_delimiter = ',', num_args = 1.., conflicts_with_all = ["targets_file", "random"])]
        ee_target: Option<Vec<f64>>,
        /// Joint targets over time: CSV rows `t,θ1,…,θ6` (header optional).
        #[arg(long, conflicts_with = "random")]
        targets_file: Option<PathBuf>,
        /// This many random end-effector targets (reachable, through IK), one every --interval seconds.
        #[arg(long)]
        random: Option<usize>,
        /// Seconds between random targets.
        #[arg(long, default_value_t = 2.0)]
        interval: f64,
        /// Seed of the random targets.
        #[arg(long, default_value_t = 1)]
        seed: u64,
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
    let (controller, schedule, duration, out, chip, board, ablation) = match cli.command {
        Command::Run {
            arm: ArmName::Jaco,
            controller,
            targets,
            ee_target,
            targets_file,
            random,
            interval,
            seed,
            duration,
            out,
            chip,
            board,
            ablate,
        } => {
            if !ablate.is_empty() && !matches!(controller, Controller::SnnCpu) {
                bail!("--ablate applies to --controller snn-cpu (the chip has no PSI, and its facilitation is a compartment tree)");
            }
            let ablation = host::snn_cpu::Ablation {
                psi: ablate.contains(&Mechanism::Psi),
                facilitation: ablate.contains(&Mechanism::Facilitation),
            };
            let start = plant::arms::JACO_START;
            let schedule = schedule(start, targets, ee_target, targets_file, random, interval, seed)?;
            (controller, schedule, duration, out, chip, board, ablation)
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
    // A progress bar on runs longer than a second, when someone is watching.
    let bar = (duration > 1.0 && std::io::stderr().is_terminal()).then(|| {
        let bar = indicatif::ProgressBar::new((duration * 1000.0) as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} ms simulated, {elapsed} elapsed")
                .expect("a valid template"),
        );
        bar
    });
    let mut progress = |t: f64| {
        if let Some(b) = &bar {
            b.set_position((t * 1000.0) as u64);
        }
    };
    let rec = match controller {
        Controller::Pid => {
            run_jaco_schedule(ControllerKind::Pid, start, &schedule, duration, None, None, &mut progress)?
        }
        Controller::SnnCpu => {
            let (image, settings) = host::run::compile_jaco()?;
            run_jaco_schedule(
                ControllerKind::SnnCpu(ablation),
                start,
                &schedule,
                duration,
                None,
                Some((&image, settings)),
                &mut progress,
            )?
        }
        Controller::SnnChip if chip == ChipAt::Ipc => {
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            let (image, settings, mut link) = ipc_jaco(&board, &out.join("controller.img"))?;
            run_jaco_schedule(
                ControllerKind::SnnChip,
                start,
                &schedule,
                duration,
                Some(&mut link),
                Some((&image, settings)),
                &mut progress,
            )?
        }
        Controller::SnnChip => {
            let (image, settings, mut link) = embedded_jaco()?;
            run_jaco_schedule(
                ControllerKind::SnnChip,
                start,
                &schedule,
                duration,
                Some(&mut link),
                Some((&image, settings)),
                &mut progress,
            )?
        }
    };
    if let Some(b) = bar {
        b.finish_and_clear();
    }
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

/// Turns the target options into a schedule of joint targets.
fn schedule(
    start: [f64; 6],
    targets: Option<Vec<f64>>,
    ee_target: Option<Vec<f64>>,
    targets_file: Option<PathBuf>,
    random: Option<usize>,
    interval: f64,
    seed: u64,
) -> Result<Schedule> {
    let arm = plant::arms::jaco2();
    let ik = |x: [f64; 3], from: [f64; 6]| -> Result<[f64; 6]> {
        let q = plant::ik::dls_ik(&arm, &x.into(), &from.into(), &plant::ik::DlsConfig::default())
            .map_err(|e| anyhow::anyhow!("end-effector target ({:.3}, {:.3}, {:.3}): {e}", x[0], x[1], x[2]))?;
        Ok(q.into())
    };
    if let Some(v) = targets {
        let t: [f64; 6] = v
            .try_into()
            .map_err(|v: Vec<f64>| anyhow::anyhow!("--targets needs 6 joint angles for Jaco, got {}", v.len()))?;
        return Ok(vec![(0.0, t)]);
    }
    if let Some(v) = ee_target {
        let x: [f64; 3] =
            v.try_into().map_err(|v: Vec<f64>| anyhow::anyhow!("--ee-target needs x,y,z, got {} numbers", v.len()))?;
        return Ok(vec![(0.0, ik(x, start)?)]);
    }
    if let Some(path) = targets_file {
        let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
        let mut out = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || (i == 0 && line.chars().any(|c| c.is_ascii_alphabetic())) {
                continue;
            }
            let v: Vec<f64> = line
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .with_context(|| format!("{}:{}: not a number", path.display(), i + 1))?;
            let [t, q @ ..]: [f64; 7] = v.try_into().map_err(|v: Vec<f64>| {
                anyhow::anyhow!("{}:{}: {} numbers; a row is t,θ1,…,θ6", path.display(), i + 1, v.len())
            })?;
            out.push((t, q));
        }
        if out.is_empty() {
            bail!("{}: no targets", path.display());
        }
        out.sort_by(|a, b| a.0.total_cmp(&b.0));
        return Ok(out);
    }
    if let Some(n) = random {
        if !(interval > 0.0 && interval.is_finite()) {
            bail!("--interval must be a positive number of seconds");
        }
        // Reachable by construction: the end effector of a random pose near
        // the start, then solved back from the previous target by IK.
        let mut rng = chip::networks::SplitMix(seed);
        let mut unit = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
        let (mut out, mut from) = (Vec::new(), start);
        for k in 0..n {
            let pose: [f64; 6] = std::array::from_fn(|j| start[j] + 0.5 * unit());
            let x = arm.ee_pos(&pose.into());
            let q = ik([x.x, x.y, x.z], from)?;
            out.push((k as f64 * interval, q));
            from = q;
        }
        return Ok(out);
    }
    let mut t = start;
    t[0] += 0.5;
    Ok(vec![(0.0, t)])
}
