//! `host`: close the control loop between a simulated arm and the emulated
//! chip, and write what happened.
//!
//! Exit codes: 0 ok, 2 bad input or a failed run.

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};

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
        /// Joint targets in rad, comma-separated, e.g. `--targets -0.5,0.3` (default:
        /// the start pose with joint 1 moved by +0.5 rad, the paper's Table I movement).
        #[arg(long, value_delimiter = ',', num_args = 1, allow_hyphen_values = true, value_name = "θ,…",
              conflicts_with_all = ["ee_target", "targets_file", "random"])]
        targets: Option<Vec<f64>>,
        /// An end-effector target x,y,z in m (x,y for Reacher), solved to joint angles by the plant's IK.
        #[arg(long, value_delimiter = ',', num_args = 1, allow_hyphen_values = true, value_name = "X,Y[,Z]",
              conflicts_with_all = ["targets_file", "random"])]
        ee_target: Option<Vec<f64>>,
        /// Joint targets over time: CSV rows `t,θ1,…` (header optional).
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
        /// Simulated seconds (default: 3 s after the last target arrives).
        #[arg(long)]
        duration: Option<f64>,
        /// Output directory.
        #[arg(long, default_value = "out/run")]
        out: PathBuf,
        /// With snn-cpu: mechanisms to switch off, e.g. `psi` or `psi,facilitation`.
        #[arg(long, value_enum, value_delimiter = ',')]
        ablate: Vec<Mechanism>,
        /// Where the chip runs: in this process, or on a `chipemu serve` (snn-chip only).
        #[arg(long, value_enum, default_value_t = ChipAt::Embedded)]
        chip: ChipAt,
        /// With --chip ipc: the board the server serves.
        #[arg(long, default_value = "loihi0")]
        board: String,
        /// With --chip ipc: seconds to wait for a one-step frame's reply before calling the
        /// server gone (raise it for a board whose MPI ranks share busy cores).
        #[arg(long, value_name = "SECONDS", default_value_t = 1.0)]
        reply_timeout: f64,
        /// With snn-chip: this controller netlist instead of the arm's shipped one. It must
        /// declare one [[joint]] per arm joint (docs/netlist.md).
        #[arg(long, value_name = "FILE")]
        netlist: Option<PathBuf>,
        /// A controllers file (host-side gains, CPU network) instead of the shipped one.
        #[arg(long, value_name = "FILE")]
        controllers: Option<PathBuf>,
        #[command(flatten)]
        reference: ReferenceArgs,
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

/// What the controllers follow towards each target.
#[derive(Args)]
struct ReferenceArgs {
    /// What every controller follows towards each target: the target at once
    /// (`step`, the paper's), or a minimum-jerk path to it lasting BASE_S plus
    /// PER_RAD_S per radian of the largest joint's distance (`min-jerk`, ours;
    /// 1 s + 0.5 s/rad unless given as `min-jerk:BASE_S,PER_RAD_S`).
    #[arg(long, default_value = "step", value_name = "step|min-jerk[:BASE_S,PER_RAD_S]")]
    reference: host::reference::Reference,
}

/// How many movements a suite split draws.
#[derive(Args)]
struct SizeArgs {
    /// Single-joint steps per joint [default: 4 for the suite, 2 for a search]
    #[arg(long)]
    steps_per_joint: Option<usize>,
    /// End-effector reaches [default: 20 for the suite, 6 for a search]
    #[arg(long)]
    reaches: Option<usize>,
}

impl SizeArgs {
    /// The size asked for, `default`'s where not given.
    fn size(&self, default: host::suite::Size) -> Result<host::suite::Size> {
        let (k, r) = (self.steps_per_joint.unwrap_or(default.steps_per_joint), self.reaches.unwrap_or(default.reaches));
        host::suite::Size::new(k, r).map_err(anyhow::Error::msg)
    }
}

#[derive(Subcommand)]
enum Experiment {
    /// Every experiment of the paper's Results section, and the movement
    /// suite's held-out split: writes OUT/results.json, the figures and the
    /// results page (OUT/results.md). Exits non-zero if an acceptance check
    /// fails. `--out docs/results --doc docs/results.md` updates the docs.
    Paper {
        /// Directory for results.json and the figures.
        #[arg(long, default_value = "out/paper")]
        out: PathBuf,
        /// The results page to write, its figure links pointing into --out
        /// (default: OUT/results.md).
        #[arg(long)]
        doc: Option<PathBuf>,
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
        /// Write DIR/controllers.toml and the netlists with the tuned values
        /// (for `host run --controllers DIR/controllers.toml --netlist DIR/jaco.toml`)
        /// instead of printing the controllers file. A weight the chip holds
        /// more than 1 % off is written as the chip holds it (what the search ran).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        // The size of the movement suite's tuning split that the loss runs.
        #[command(flatten)]
        size: SizeArgs,
    },
    /// The movement suite: seeded single-joint steps (0.05–1.5 rad, both
    /// signs, every joint) and end-effector reaches, each followed by a
    /// 5 s hold, under every controller on the same window. Writes
    /// OUT/suite.json (every movement, and median / 90th percentile / worst
    /// per metric and controller) and OUT/speed_profiles.png.
    Suite {
        /// The arm.
        #[arg(long, value_enum, default_value_t = ArmName::Jaco)]
        arm: ArmName,
        /// Only this controller (repeatable; default: all four).
        #[arg(long = "controller", value_enum)]
        controllers: Vec<Controller>,
        /// Which movements: the tuning set, or the held-out set no search sees.
        #[arg(long, value_enum, default_value_t = SplitName::HeldOut)]
        split: SplitName,
        #[command(flatten)]
        size: SizeArgs,
        /// A controllers file in place of the shipped host/controllers.toml.
        #[arg(long = "controllers")]
        controllers_file: Option<PathBuf>,
        /// With snn-chip: this controller netlist instead of the arm's
        /// shipped one (one [[joint]] per arm joint).
        #[arg(long, value_name = "FILE")]
        netlist: Option<PathBuf>,
        #[command(flatten)]
        reference: ReferenceArgs,
        /// Output directory.
        #[arg(long, default_value = "out/suite")]
        out: PathBuf,
        /// Print the summary as JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum SplitName {
    /// Movements a parameter search may use.
    Tune,
    /// Movements no search sees.
    HeldOut,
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
    /// The paper's floating-point network (Eq. 1–5) on the CPU; on Jaco with fine motor units (ours)
    SnnCpu,
}

impl ArmName {
    fn arm(self) -> host::experiment::Arm {
        match self {
            ArmName::Jaco => host::experiment::Arm::Jaco,
            ArmName::Reacher => host::experiment::Arm::Reacher,
        }
    }
}

impl Controller {
    /// The controller, with `ablation` for the CPU network.
    fn kind(self, ablation: host::snn_cpu::Ablation) -> ControllerKind {
        match self {
            Controller::Pid => ControllerKind::Pid,
            Controller::PidJoint => ControllerKind::JointPid,
            Controller::SnnCpu => ControllerKind::SnnCpu(ablation),
            Controller::SnnChip => ControllerKind::SnnChip,
        }
    }
}

fn main() -> ExitCode {
    chip::cli::exit_code("host", run(chip::cli::parse("host")))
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
        reply_timeout,
        ablate,
        netlist,
        controllers: controllers_file,
        reference: ReferenceArgs { reference },
    } = cli.command
    else {
        return match cli.command {
            Command::Bench { json, round_trips, seconds } => bench(json, round_trips, seconds),
            Command::Plant { arm, torques, out } => plant_replay(arm, torques, out),
            Command::Experiment { which } => experiment(which),
            Command::Run { .. } => unreachable!("matched above"),
        };
    };
    if let Some(d) = duration {
        if !(d > 0.0 && d <= MAX_DURATION_S) {
            bail!("--duration must be a number of seconds in (0, {MAX_DURATION_S}], not {d}");
        }
    }
    if !ablate.is_empty() && !matches!(controller, Controller::SnnCpu) {
        bail!("--ablate applies to --controller snn-cpu (the chip has no PSI, and its facilitation is a compartment tree)");
    }
    if matches!(chip, ChipAt::Ipc) && !matches!(controller, Controller::SnnChip) {
        bail!("--chip ipc applies to --controller snn-chip (the other controllers run on the host)");
    }
    if netlist.is_some() && !matches!(controller, Controller::SnnChip) {
        bail!("--netlist applies to --controller snn-chip (snn-cpu is the paper's equations, not a netlist)");
    }
    let ablation = host::snn_cpu::Ablation {
        psi: ablate.contains(&Mechanism::Psi),
        facilitation: ablate.contains(&Mechanism::Facilitation),
    };
    let kind = controller.kind(ablation);
    let ctl = controllers(controllers_file)?;
    let targets = Targets { joints: targets, ee: ee_target, file: targets_file, random, interval, seed };
    let reply_timeout =
        chip::link::ipc::reply_timeout(reply_timeout).map_err(|e| anyhow::anyhow!("--reply-timeout {e}"))?;
    let run = RunOpts { kind, duration, out: out.clone(), chip, board, reply_timeout, netlist };
    match arm {
        ArmName::Jaco => {
            let setup = host::run::ArmSetup { tuning: ctl.jaco, reference, ..host::run::jaco_setup() };
            let start = plant::arms::JACO_START;
            let mut first = start;
            first[0] += host::experiment::TABLE1_STEP_RAD; // the paper's Table I movement
            let schedule = schedule(start, first, &targets, host::targets::jaco_ik, host::targets::jaco_random_point)?;
            run_arm(&setup, start, &schedule, &run)
        }
        ArmName::Reacher => {
            let setup = host::run::ArmSetup {
                tuning: ctl.reacher,
                reference,
                ..host::run::reacher_setup(host::run::reacher_actuation(&ctl.reacher.snn)?)
            };
            let (start, first) = ([0.0, 0.0], [0.5, 0.0]);
            let ik = host::targets::reacher_ik;
            let schedule = schedule(start, first, &targets, ik, host::targets::reacher_random_point)?;
            run_arm(&setup, start, &schedule, &run)
        }
    }
}

/// The longest run `host run` simulates, s: five minutes of 1 ms steps keep
/// a run (trajectory, metrics with SPARC's padded spectrum, plots) within
/// about half a gigabyte.
const MAX_DURATION_S: f64 = 300.0;
/// A run's length when --duration is not given: this long after the last target.
const SETTLE_S: f64 = 3.0;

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
    duration: Option<f64>,
    out: PathBuf,
    chip: ChipAt,
    board: String,
    reply_timeout: std::time::Duration,
    netlist: Option<PathBuf>,
}

fn run_arm<const N: usize>(
    setup: &host::run::ArmSetup<N>,
    start: [f64; N],
    schedule: &Schedule<N>,
    o: &RunOpts,
) -> Result<()> {
    check_targets(&setup.arm, schedule)?;
    let last = schedule.last().map_or(0.0, |s| s.0);
    let duration = match o.duration {
        None => (last + SETTLE_S).max(SETTLE_S),
        Some(d) if d <= last => {
            let late = schedule.iter().filter(|s| s.0 >= d).count();
            bail!(
                "--duration {d} s ends before {late} of the {} targets arrive (the last at {last} s); \
                 leave --duration out to run until {} s",
                schedule.len(),
                last + SETTLE_S
            );
        }
        Some(d) => d,
    };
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
    std::fs::create_dir_all(&o.out).with_context(|| format!("creating {}", o.out.display()))?;
    // Files an earlier run into the same directory may have left.
    for stale in ["calibration.json", "controller.img"] {
        let _ = std::fs::remove_file(o.out.join(stale));
    }
    let rec = match o.kind {
        ControllerKind::Pid | ControllerKind::JointPid => {
            run_schedule(setup, o.kind, start, schedule, duration, None, None, &mut progress)?
        }
        ControllerKind::SnnCpu(_) => {
            let snn = host::run::compile_controller(None, setup.name, &setup.tuning)?;
            run_schedule(setup, o.kind, start, schedule, duration, None, Some(&snn), &mut progress)?
        }
        ControllerKind::SnnChip => {
            let snn = host::run::compile_controller(o.netlist.as_deref(), setup.name, &setup.tuning)?;
            let mut link: Box<dyn chip::link::Link> = match o.chip {
                ChipAt::Embedded => Box::new(host::run::embedded(&snn.image)?),
                ChipAt::Ipc => {
                    let mut link = host::run::ipc(&o.board, &snn.image, &o.out.join("controller.img"))?;
                    link.set_reply_timeout(o.reply_timeout);
                    Box::new(link)
                }
            };
            run_schedule(setup, o.kind, start, schedule, duration, Some(link.as_mut()), Some(&snn), &mut progress)?
        }
    };
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let m = metrics(&rec, setup.arm.timestep);
    write_outputs(&o.out, &rec, &m).with_context(|| format!("writing {}", o.out.display()))?;
    if let Some(twitch) = setup.actuation.twitch(o.kind) {
        // The calibration the paper describes, kept with the run.
        let path = o.out.join("calibration.json");
        let text = serde_json::json!({
            "angle_step_rad": setup.tuning.snn.angle_step(o.kind),
            "plant_step_s": setup.arm.timestep,
            // Per plant step from a spike's, per joint: its torque, N·m.
            "torque_per_spike_nm": twitch.profile_nm.iter().map(|p| p.to_vec()).collect::<Vec<_>>(),
        });
        std::fs::write(&path, text.to_string()).with_context(|| format!("writing {}", path.display()))?;
    }
    let worst = m.final_error_rad.iter().map(|e| e.abs()).fold(0.0, f64::max);
    eprintln!(
        "host: {duration} s of {} under {}: largest final joint error {:.4} rad, peak end-effector jerk {:.2} m/s³; wrote {}",
        setup.arm.name,
        o.kind.name(),
        worst,
        m.end_effector.peak_jerk,
        o.out.display()
    );
    Ok(())
}

/// Every target is a finite angle within its joint's range (or, for a
/// joint without limits, within two turns of zero).
fn check_targets<const N: usize>(arm: &plant::Arm<N>, schedule: &Schedule<N>) -> Result<()> {
    const UNLIMITED: f64 = 4.0 * std::f64::consts::PI;
    for (k, (t, q)) in schedule.iter().enumerate() {
        if !(t.is_finite() && *t >= 0.0 && *t <= MAX_DURATION_S) {
            bail!("target {}: its time {t} s is not in [0, {MAX_DURATION_S}]", k + 1);
        }
        for (j, &x) in q.iter().enumerate() {
            let (lo, hi) = arm.bodies[j].range.unwrap_or((-UNLIMITED, UNLIMITED));
            if !(lo..=hi).contains(&x) {
                let why = if arm.bodies[j].range.is_some() { "the joint's range" } else { "two turns either way" };
                bail!("target {}: joint {} angle {x} rad is outside {why}, [{lo:.4}, {hi:.4}] rad", k + 1, j + 1);
            }
        }
    }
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
        Experiment::Suite {
            arm,
            controllers: chosen,
            split,
            size,
            controllers_file,
            netlist,
            reference: ReferenceArgs { reference },
            out,
            json,
        } => {
            let size = size.size(host::suite::Size::DEFAULT)?;
            let kinds: Vec<ControllerKind> = if chosen.is_empty() {
                host::suite::CONTROLLERS.to_vec()
            } else {
                chosen.into_iter().map(|c| c.kind(Default::default())).collect()
            };
            let arm = arm.arm();
            let (mut jaco, mut reacher) = host::experiment::shipped_networks()?;
            if let Some(path) = &netlist {
                let net = compiler::netlist::load(path)?;
                match arm {
                    host::experiment::Arm::Jaco => jaco = net,
                    host::experiment::Arm::Reacher => reacher = net,
                }
            }
            let bench = host::experiment::Bench::from_networks(controllers(controllers_file)?, &jaco, &reacher)?
                .with_reference(reference);
            let split = match split {
                SplitName::Tune => host::suite::Split::Tune,
                SplitName::HeldOut => host::suite::Split::HeldOut,
            };
            let result = host::suite::run(&bench, arm, split, size, &kinds, &out, &mut |m| eprintln!("host: {m}"))?;
            let mut stdout = std::io::stdout().lock();
            if json {
                writeln!(stdout, "{}", serde_json::to_string(&result.summary)?)?;
            } else {
                host::suite::print_summary(&mut stdout, &result)?;
            }
            eprintln!("host: wrote {}", out.join("suite.json").display());
            Ok(())
        }
        Experiment::Paper { out, doc, no_doc, controllers: file } => {
            let started = std::time::Instant::now();
            let bench = host::experiment::Bench::new(controllers(file)?)?;
            let (results, runs) = host::results::run_all(&bench, &out, &mut |m| eprintln!("host: {m}"))?;
            let doc = doc.unwrap_or_else(|| out.join("results.md"));
            host::results::write(&out, (!no_doc).then_some(doc.as_path()), &results, &runs)?;
            for c in &results.checks {
                eprintln!("{} {}: {} ({})", c.verdict(), c.name, c.value, c.bound);
            }
            eprintln!("host: wrote {} in {:.1} s", out.join("results.json").display(), started.elapsed().as_secs_f64());
            let failed = results.checks.iter().filter(|c| c.fails()).count();
            if failed > 0 {
                bail!("{failed} acceptance check(s) failed");
            }
            Ok(())
        }
        Experiment::Tune { arm, samples, seed, controllers: file, out, size } => {
            let size = size.size(host::suite::Size::SEARCH)?;
            let start = controllers(file)?;
            let which = arm.arm();
            let best = host::tune::search(start, which, size, samples, seed, &mut |m| eprintln!("host: {m}"))?;
            match out {
                None => print!("{}", host::tune::block(&best, which)),
                Some(dir) => {
                    for p in host::tune::write_files(&best, which, &dir)? {
                        eprintln!("host: wrote {}", p.display());
                    }
                }
            }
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
    let in_range = (10..=10_000_000).contains(&round_trips) && seconds > 0.0 && seconds <= MAX_DURATION_S;
    if !in_range {
        bail!("--round-trips must be in 10..=10000000 and --seconds in (0, {MAX_DURATION_S}]");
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
            let u = if l.measure.ends_with("_us") { " µs" } else { "× " };
            println!("{:<40} median {:>8.2}{u}   p99 {:>8.2}{u}   ({} round trips)", l.measure, l.median, p99, l.n);
        } else {
            println!("{:<40} {:>8.1}× real time   ({} ms simulated)", l.measure, l.median, l.n);
        }
    }
    Ok(())
}

/// Most random targets one run takes.
const MAX_RANDOM_TARGETS: usize = 1000;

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
        if let Some(x) = v.iter().find(|x| !x.is_finite()) {
            bail!("--ee-target {x} is not a finite number");
        }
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
        if !(1..=MAX_RANDOM_TARGETS).contains(&n) {
            bail!("--random {n}: give 1 to {MAX_RANDOM_TARGETS} targets");
        }
        if !(t.interval > 0.0 && t.interval * n as f64 <= MAX_DURATION_S) {
            bail!("--interval {} s: give a positive interval with {n} targets inside {MAX_DURATION_S} s", t.interval);
        }
        let points = host::targets::random_points(n, t.seed, random_x);
        return Ok(host::targets::through_ik(&points, t.interval, start, ik)?);
    }
    Ok(vec![(0.0, default)])
}
