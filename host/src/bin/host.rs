//! `host`: close the control loop between a simulated arm and the emulated
//! chip, and write what happened.
//!
//! Exit codes: 0 ok, 2 bad input or a failed run.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand, ValueEnum};

use host::run::{metrics, run_schedule, write_outputs, ControllerKind, Schedule};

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
    /// Reproduce the paper's results, or search the controllers' parameters.
    Experiment {
        #[command(subcommand)]
        which: Experiment,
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

#[derive(Subcommand)]
enum Experiment {
    /// Every experiment of the paper's Results section: writes OUT/results.json,
    /// the figures, and the results page (docs/results.md).
    Paper {
        /// Directory for results.json and the figures.
        #[arg(long, default_value = "docs/results")]
        out: PathBuf,
        /// The results page to write (its figure links point into --out).
        #[arg(long, default_value = "docs/results.md")]
        doc: PathBuf,
        /// Do not write the results page.
        #[arg(long)]
        no_doc: bool,
        /// A controllers file in place of the shipped host/controllers.toml.
        #[arg(long)]
        controllers: Option<PathBuf>,
    },
    /// Seeded random search of one arm's controller parameters against the
    /// paper's acceptance criteria; prints the best as a controllers.toml block.
    Tune {
        /// The arm whose parameters are searched.
        #[arg(long, value_enum)]
        arm: ArmName,
        /// Candidates to try.
        #[arg(long, default_value_t = 200)]
        samples: usize,
        /// Seed of the search.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Start from this controllers file instead of the shipped one.
        #[arg(long)]
        controllers: Option<PathBuf>,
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
    /// abr_control's 6-joint Jaco2 (angle increments, 1 ms plant step).
    Jaco,
    /// Gym's 2-link Reacher (calibrated torque increments, 10 ms plant step).
    Reacher,
}

#[derive(Clone, Copy, ValueEnum)]
enum Controller {
    /// The compiled spiking controller on the emulated chip (embedded link).
    SnnChip,
    /// The operational space controller baseline (end-effector position).
    Pid,
    /// The joint-space baseline (abr_control's joint controller) on the joint targets.
    PidJoint,
    /// The paper's floating-point network (Eq. 1–5) on the CPU.
    SnnCpu,
}

fn main() -> ExitCode {
    chip::cli::exit_code("host", run(Cli::parse()))
}

fn run(cli: Cli) -> Result<()> {
    let Command::Run {
        arm,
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
    } = cli.command
    else {
        return match cli.command {
            Command::Bench { json, round_trips, seconds } => bench(json, round_trips, seconds),
            Command::Plant { arm, torques, out } => plant_replay(arm, torques, out),
            Command::Experiment { which } => experiment(which),
            Command::Run { .. } => unreachable!("matched above"),
        };
    };
    if !(duration > 0.0 && duration.is_finite()) {
        bail!("--duration must be a positive number of seconds, not {duration}");
    }
    if !ablate.is_empty() && !matches!(controller, Controller::SnnCpu) {
        bail!("--ablate applies to --controller snn-cpu (the chip has no PSI, and its facilitation is a compartment tree)");
    }
    let ablation = host::snn_cpu::Ablation {
        psi: ablate.contains(&Mechanism::Psi),
        facilitation: ablate.contains(&Mechanism::Facilitation),
    };
    let kind = match controller {
        Controller::Pid => ControllerKind::Pid,
        Controller::PidJoint => ControllerKind::JointPid,
        Controller::SnnCpu => ControllerKind::SnnCpu(ablation),
        Controller::SnnChip => ControllerKind::SnnChip,
    };
    let targets = Targets { joints: targets, ee: ee_target, file: targets_file, random, interval, seed };
    let run = RunOpts { kind, duration, out: out.clone(), chip, board };
    match arm {
        ArmName::Jaco => {
            let setup = host::run::jaco_setup();
            let start = plant::arms::JACO_START;
            let mut first = start;
            first[0] += host::experiment::TABLE1_STEP_RAD; // the paper's Table I movement
            let schedule = schedule(start, first, &targets, host::targets::jaco_ik, host::targets::jaco_random_point)?;
            run_arm("jaco", &setup, start, &schedule, &run)
        }
        ArmName::Reacher => {
            let setup = host::run::reacher_setup(host::run::calibrate_reacher(
                host::config::shipped().reacher.snn.angle_step_rad,
            ));
            let (start, first) = ([0.0, 0.0], [0.5, 0.0]);
            let ik = |x, _from| host::targets::reacher_ik(x);
            let schedule = schedule(start, first, &targets, ik, host::targets::reacher_random_point)?;
            run_arm("reacher", &setup, start, &schedule, &run)
        }
    }
}

struct Targets {
    joints: Option<Vec<f64>>,
    ee: Option<Vec<f64>>,
    file: Option<PathBuf>,
    random: Option<usize>,
    interval: f64,
    seed: u64,
}

struct RunOpts {
    kind: ControllerKind,
    duration: f64,
    out: PathBuf,
    chip: ChipAt,
    board: String,
}

fn run_arm<const N: usize>(
    netlist: &str,
    setup: &host::run::ArmSetup<N>,
    start: [f64; N],
    schedule: &Schedule<N>,
    o: &RunOpts,
) -> Result<()> {
    // A progress bar on runs longer than a second, when someone is watching.
    let bar = (o.duration > 1.0 && std::io::stderr().is_terminal()).then(|| {
        let bar = indicatif::ProgressBar::new((o.duration * 1000.0) as u64);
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
    let rec = match o.kind {
        ControllerKind::Pid | ControllerKind::JointPid => {
            run_schedule(setup, o.kind, start, schedule, o.duration, None, None, &mut progress)?
        }
        ControllerKind::SnnCpu(_) => {
            let (image, settings) = host::run::compile_controller(netlist)?;
            run_schedule(setup, o.kind, start, schedule, o.duration, None, Some((&image, settings)), &mut progress)?
        }
        ControllerKind::SnnChip => {
            let (image, settings) = host::run::compile_controller(netlist)?;
            let mut link: Box<dyn chip::link::Link> = match o.chip {
                ChipAt::Embedded => Box::new(host::run::embedded(&image)?),
                ChipAt::Ipc => {
                    std::fs::create_dir_all(&o.out).with_context(|| format!("creating {}", o.out.display()))?;
                    Box::new(host::run::ipc(&o.board, &image, &o.out.join("controller.img"))?)
                }
            };
            run_schedule(
                setup,
                o.kind,
                start,
                schedule,
                o.duration,
                Some(link.as_mut()),
                Some((&image, settings)),
                &mut progress,
            )?
        }
    };
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let m = metrics(&rec, setup.arm.timestep);
    write_outputs(&o.out, &rec, &m).with_context(|| format!("writing {}", o.out.display()))?;
    if let host::run::Actuation::Torque(per_spike) = setup.actuation {
        // The calibration the paper describes, kept with the run.
        let path = o.out.join("calibration.json");
        let text = serde_json::json!({ "torque_per_spike_nm": per_spike.to_vec(), "angle_step_rad": host::config::shipped().reacher.snn.angle_step_rad });
        std::fs::write(&path, text.to_string()).with_context(|| format!("writing {}", path.display()))?;
    }
    let worst = m.final_error_rad.iter().map(|e| e.abs()).fold(0.0, f64::max);
    eprintln!(
        "host: {} s of {} under {}: largest final joint error {:.4} rad, peak end-effector jerk {:.2} m/s³; wrote {}",
        o.duration,
        setup.arm.name,
        o.kind.name(),
        worst,
        m.end_effector.peak_jerk,
        o.out.display()
    );
    Ok(())
}

fn controllers(path: Option<PathBuf>) -> Result<host::config::Controllers> {
    match path {
        None => Ok(host::config::shipped()),
        Some(p) => {
            let text = std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?;
            host::config::Controllers::parse(&text, &p.display().to_string()).map_err(anyhow::Error::msg)
        }
    }
}

fn experiment(which: Experiment) -> Result<()> {
    match which {
        Experiment::Paper { out, doc, no_doc, controllers: file } => {
            let started = std::time::Instant::now();
            let bench = host::experiment::Bench::new(controllers(file)?)?;
            let (results, runs) = host::results::run_all(&bench, &mut |m| eprintln!("host: {m}"))?;
            let doc = (!no_doc).then_some(doc.as_path());
            host::results::write(&out, doc, &results, &runs)?;
            for c in &results.checks {
                eprintln!("{} {}: {} ({})", if c.pass { "pass" } else { "FAIL" }, c.name, c.value, c.bound);
            }
            eprintln!("host: wrote {} in {:.1} s", out.join("results.json").display(), started.elapsed().as_secs_f64());
            Ok(())
        }
        Experiment::Tune { arm, samples, seed, controllers: file } => {
            let start = controllers(file)?;
            let which = match arm {
                ArmName::Jaco => host::tune::Arm::Jaco,
                ArmName::Reacher => host::tune::Arm::Reacher,
            };
            let best = host::tune::search(start, which, samples, seed, &mut |m| eprintln!("host: {m}"))?;
            print!("{}", host::tune::block(&best, which));
            Ok(())
        }
    }
}

fn plant_replay(arm: PlantArm, torques: PathBuf, out: PathBuf) -> Result<()> {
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

/// Turns the target options into a schedule of joint targets: joint
/// angles, an end-effector target through `ik`, a file of `t,θ…` rows, or
/// `random` end-effector targets from `random_x` at fixed intervals.
fn schedule<const N: usize>(
    start: [f64; N],
    default: [f64; N],
    t: &Targets,
    ik: impl Fn([f64; 3], [f64; N]) -> Result<[f64; N], host::run::HostError>,
    random_x: impl Fn(&mut chip::networks::SplitMix) -> [f64; 3],
) -> Result<Schedule<N>> {
    if let Some(v) = &t.joints {
        let q: [f64; N] = v
            .clone()
            .try_into()
            .map_err(|v: Vec<f64>| anyhow::anyhow!("--targets needs {N} joint angles for this arm, got {}", v.len()))?;
        return Ok(vec![(0.0, q)]);
    }
    if let Some(v) = &t.ee {
        let x = match v[..] {
            [x, y, z] => [x, y, z],
            [x, y] => [x, y, 0.0],
            _ => bail!("--ee-target needs x,y,z (or x,y for Reacher), got {} numbers", v.len()),
        };
        return Ok(vec![(0.0, ik(x, start)?)]);
    }
    if let Some(path) = &t.file {
        let rows =
            host::replay_cli::read_rows(path, N + 1, |n| format!("{n} numbers; a row is t and {N} joint angles"))?;
        let mut out: Schedule<N> = rows.iter().map(|v| (v[0], std::array::from_fn(|j| v[j + 1]))).collect();
        if out.is_empty() {
            bail!("{}: no targets", path.display());
        }
        out.sort_by(|a, b| a.0.total_cmp(&b.0));
        return Ok(out);
    }
    if let Some(n) = t.random {
        if !(t.interval > 0.0 && t.interval.is_finite()) {
            bail!("--interval must be a positive number of seconds");
        }
        let points = host::targets::random_points(n, t.seed, random_x);
        return Ok(host::targets::through_ik(&points, t.interval, start, ik)?);
    }
    Ok(vec![(0.0, default)])
}
