//! The closed loop: arm → encoding → link → chip → spikes → decoding → arm,
//! one control step per millisecond of plant time (paper NOTES: one SNN
//! timestep is 1 ms), and the outputs of a run.

use std::io::Write;
use std::path::Path;

use chip::link::frame::BiasFrame;
use chip::link::{EmbeddedLink, Link, LinkError};
use chip::{Chip, SnipRegistry};
use nalgebra::{SVector, Vector3};
use plant::osc::{joint_control, Osc, OscConfig};
use plant::{arms, State};
use serde::Serialize;

use crate::encode::{joint_ports, Encoding, JointPorts, VelocityWindow};
use crate::metrics::{smoothness, step_response, Smoothness, StepResponse};

/// A run could not be done.
#[derive(Debug, thiserror::Error)]
pub enum HostError {
    /// The controller netlist did not compile.
    #[error(transparent)]
    Netlist(#[from] compiler::NetlistError),
    /// The image did not load.
    #[error(transparent)]
    Image(#[from] chip::ImageError),
    /// The link failed.
    #[error(transparent)]
    Link(#[from] LinkError),
    /// The image does not have the ports the controller needs.
    #[error("{0}")]
    Ports(String),
    /// Writing the outputs failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// What the OS said.
        source: std::io::Error,
    },
}

/// Which controller drives the arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum ControllerKind {
    /// The compiled spiking controller on the emulated chip, through the link.
    SnnChip,
    /// abr_control's operational space controller (the paper's PID baseline).
    Pid,
    /// The paper's floating-point network (Eq. 1–5) on the host's CPU.
    SnnCpu(crate::snn_cpu::Ablation),
}

/// Settings of the spiking controller's host side.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SnnSettings {
    /// Error and velocity encoding.
    pub encoding: Encoding,
    /// Joint-angle change per E (+) or F (−) spike, rad.
    pub angle_step_rad: f64,
    /// Window of the dθ/dt estimate, steps.
    pub velocity_window_steps: usize,
    /// Joint-space tracking gains of the commanded angles.
    pub joint_kp: f64,
    /// Joint-space damping gain.
    pub joint_kv: f64,
}

impl SnnSettings {
    /// The defaults for the shipped netlists at `scale`.
    pub fn defaults(scale: f64) -> Self {
        SnnSettings {
            encoding: Encoding { error_gain: 0.2, velocity_gain: 0.2, max_bias: 0.5, scale },
            angle_step_rad: 0.002,
            velocity_window_steps: 10,
            joint_kp: 2500.0,
            joint_kv: 100.0,
        }
    }
}

/// One run's record.
#[derive(Debug, Clone, Serialize)]
pub struct Trajectory {
    /// Sample times, s.
    pub t: Vec<f64>,
    /// Joint angles, rad.
    pub q: Vec<Vec<f64>>,
    /// Joint velocities, rad/s.
    pub qd: Vec<Vec<f64>>,
    /// End-effector positions, m.
    pub ee: Vec<[f64; 3]>,
    /// Commanded joint angles (the SNN's θ_cmd; the target for PID), rad.
    pub command: Vec<Vec<f64>>,
    /// The first joint target, rad (the step the metrics measure).
    pub target: Vec<f64>,
    /// The joint target in force at each sample, rad.
    pub target_now: Vec<Vec<f64>>,
    /// (step, probe, count) for every nonzero spike count.
    pub spikes: Vec<(u32, usize, u32)>,
    /// Spike-probe names, in probe order.
    pub probes: Vec<String>,
    /// Modelled chip time over the run, ps (0 without a chip).
    pub chip_latency_ps: u64,
    /// Modelled chip energy over the run, fJ.
    pub chip_energy_fj: u64,
}

/// Joint targets that take effect at given times (the first at t = 0).
pub type Schedule = Vec<(f64, [f64; 6])>;

/// The target in force at time `t`.
fn target_at(schedule: &[(f64, [f64; 6])], t: f64) -> [f64; 6] {
    schedule
        .iter()
        .rev()
        .find(|(from, _)| *from <= t + 1e-12)
        .or(schedule.first())
        .map(|s| s.1)
        .expect("a schedule has a target")
}

/// A closed-loop Jaco2 run from `start` towards joint targets `target`.
pub fn run_jaco(
    controller: ControllerKind,
    start: [f64; 6],
    target: [f64; 6],
    duration_s: f64,
    link: Option<&mut dyn Link>,
    snn: Option<(&chip::Image, SnnSettings)>,
) -> Result<Trajectory, HostError> {
    run_jaco_schedule(controller, start, &[(0.0, target)], duration_s, link, snn, &mut |_| {})
}

/// A closed-loop Jaco2 run through a schedule of joint targets; targets
/// arrive at their times whether or not the previous movement has finished
/// (paper §Results). Step-response metrics use the first target.
pub fn run_jaco_schedule(
    controller: ControllerKind,
    start: [f64; 6],
    schedule: &[(f64, [f64; 6])],
    duration_s: f64,
    mut link: Option<&mut dyn Link>,
    snn: Option<(&chip::Image, SnnSettings)>,
    progress: &mut dyn FnMut(f64),
) -> Result<Trajectory, HostError> {
    let arm = arms::jaco2();
    let steps = (duration_s / arm.timestep).round() as usize;
    let target = target_at(schedule, 0.0);
    let goal_at = |t: f64| SVector::from(target_at(schedule, t));
    let mut s = State::at_rest(SVector::from(start));
    let mut rec = Trajectory {
        t: Vec::with_capacity(steps + 1),
        q: Vec::new(),
        qd: Vec::new(),
        ee: Vec::new(),
        command: Vec::new(),
        target: target.to_vec(),
        target_now: Vec::new(),
        spikes: Vec::new(),
        probes: Vec::new(),
        chip_latency_ps: 0,
        chip_energy_fj: 0,
    };
    let mut record = |rec: &mut Trajectory, s: &State<6>, cmd: &SVector<f64, 6>| {
        if rec.t.len().is_multiple_of(100) {
            progress(s.t);
        }
        let ee: Vector3<f64> = arm.ee_pos(&s.q);
        rec.target_now.push(target_at(schedule, s.t).to_vec());
        rec.t.push(s.t);
        rec.q.push(s.q.iter().copied().collect());
        rec.qd.push(s.qd.iter().copied().collect());
        rec.ee.push([ee.x, ee.y, ee.z]);
        rec.command.push(cmd.iter().copied().collect());
    };
    match controller {
        ControllerKind::Pid => {
            let mut osc = Osc::new(OscConfig::paper());
            record(&mut rec, &s, &goal_at(0.0));
            for _ in 0..steps {
                let goal = goal_at(s.t);
                let x_d = arm.ee_pos(&goal);
                let u = osc.generate(&arm, &s.q, &s.qd, &x_d, None, None);
                arm.step(&mut s, &u);
                record(&mut rec, &s, &goal);
            }
        }
        ControllerKind::SnnCpu(ablation) => {
            let scale = snn.map_or(1.0, |(_, c)| c.encoding.scale);
            let cfg = snn.map_or(SnnSettings::defaults(scale), |(_, c)| c);
            let mut net = crate::snn_cpu::CpuNetwork::jaco(crate::snn_cpu::CpuParams::default(), ablation);
            let mut windows: Vec<VelocityWindow> =
                (0..6).map(|_| VelocityWindow::new(cfg.velocity_window_steps, arm.timestep)).collect();
            let mut cmd_rate: Vec<VelocityWindow> =
                (0..6).map(|_| VelocityWindow::new(cfg.velocity_window_steps, arm.timestep)).collect();
            let mut cmd = s.q;
            rec.probes = (1..=6).flat_map(|j| [format!("j{j}.e"), format!("j{j}.f")]).collect();
            record(&mut rec, &s, &cmd);
            for step in 0..steps {
                let goal: Vec<f64> = goal_at(s.t).iter().copied().collect();
                let theta: Vec<f64> = s.q.iter().copied().collect();
                let vel: Vec<f64> = (0..6).map(|j| windows[j].push(s.q[j])).collect();
                for (j, (e, f)) in net.step(&theta, &goal, &vel).into_iter().enumerate() {
                    cmd[j] += cfg.angle_step_rad * (f64::from(u8::from(e)) - f64::from(u8::from(f)));
                    for (k, spiked) in [(2 * j, e), (2 * j + 1, f)] {
                        if spiked {
                            rec.spikes.push((step as u32 + 1, k, 1));
                        }
                    }
                }
                let cmd_v = SVector::<f64, 6>::from_fn(|j, _| cmd_rate[j].push(cmd[j]));
                let u = joint_control(&arm, &s.q, &s.qd, &cmd, &cmd_v, cfg.joint_kp, cfg.joint_kv);
                arm.step(&mut s, &u);
                record(&mut rec, &s, &cmd);
            }
        }
        ControllerKind::SnnChip => {
            let (image, cfg) = snn.ok_or_else(|| HostError::Ports("snn-chip needs the compiled image".into()))?;
            let link = link.take().ok_or_else(|| HostError::Ports("snn-chip needs a link".into()))?;
            let ports: Vec<JointPorts> = (1..=6)
                .map(|j| joint_ports(image, &format!("j{j}.")))
                .collect::<Result<_, _>>()
                .map_err(HostError::Ports)?;
            rec.probes = image.spike_probes.iter().map(|p| p.name.clone()).collect();
            let mut windows: Vec<VelocityWindow> =
                (0..6).map(|_| VelocityWindow::new(cfg.velocity_window_steps, arm.timestep)).collect();
            // The commanded angles' own rate, fed forward so that tracking does not lag a ramp.
            let mut cmd_rate: Vec<VelocityWindow> =
                (0..6).map(|_| VelocityWindow::new(cfg.velocity_window_steps, arm.timestep)).collect();
            let mut cmd = s.q;
            record(&mut rec, &s, &cmd);
            for step in 0..steps {
                let goal = goal_at(s.t);
                let mut entries = Vec::with_capacity(24);
                for (j, p) in ports.iter().enumerate() {
                    let v = windows[j].push(s.q[j]);
                    entries.extend(cfg.encoding.joint(p, s.q[j], goal[j], v));
                }
                let reply = link.exchange(&BiasFrame::new(step as u32, 1, &entries))?;
                rec.chip_latency_ps += reply.latency_ps;
                rec.chip_energy_fj += reply.energy_fj;
                let counts = reply.counts();
                for (k, &n) in counts.iter().enumerate() {
                    if n > 0 {
                        rec.spikes.push((reply.time_step, k, n));
                    }
                }
                for (j, p) in ports.iter().enumerate() {
                    let (e, f) = (counts.get(p.e).copied().unwrap_or(0), counts.get(p.f).copied().unwrap_or(0));
                    cmd[j] += cfg.angle_step_rad * (e as f64 - f as f64);
                }
                let cmd_v = SVector::<f64, 6>::from_fn(|j, _| cmd_rate[j].push(cmd[j]));
                let u = joint_control(&arm, &s.q, &s.qd, &cmd, &cmd_v, cfg.joint_kp, cfg.joint_kv);
                arm.step(&mut s, &u);
                record(&mut rec, &s, &cmd);
            }
        }
    }
    Ok(rec)
}

/// Compiles the shipped Jaco netlist.
pub fn compile_jaco() -> Result<(chip::Image, SnnSettings), HostError> {
    let compiled = compiler::compile_file(&compiler::shipped_netlists_dir().join("jaco.toml"))?;
    Ok((compiled.image, SnnSettings::defaults(compiled.report.scale)))
}

/// The compiled Jaco controller behind an embedded link (timing on).
pub fn embedded_jaco() -> Result<(chip::Image, SnnSettings, EmbeddedLink), HostError> {
    let (image, settings) = compile_jaco()?;
    let mut link = EmbeddedLink::new(Chip::new(&image, &SnipRegistry::builtin())?)?;
    link.set_timing(Some(&chip::timing::DAVIES_2018));
    Ok((image, settings, link))
}

/// The compiled Jaco controller on the `chipemu serve` of `board`: the image
/// is saved to `image_path` and loaded by the server, then reset.
pub fn ipc_jaco(
    board: &str,
    image_path: &Path,
) -> Result<(chip::Image, SnnSettings, chip::link::ipc::IpcLink), HostError> {
    let (image, settings) = compile_jaco()?;
    image.save(image_path)?;
    let mut link = chip::link::ipc::IpcLink::connect(board)?;
    let path = image_path.canonicalize().map_err(io_err(image_path))?;
    link.load(&path.display().to_string())?;
    link.reset()?;
    Ok((image, settings, link))
}

/// Per-joint step responses and end-effector smoothness of a run.
#[derive(Debug, Clone, Serialize)]
pub struct Metrics {
    /// Per joint, settling in the standard 2 % band.
    pub joints: Vec<StepResponse>,
    /// Per joint, settling in the paper's 20 % band (its Table I reading).
    pub joints_paper_band: Vec<StepResponse>,
    /// Final joint errors against the target in force at the end, rad.
    pub final_error_rad: Vec<f64>,
    /// End-effector smoothness.
    pub end_effector: Smoothness,
    /// Modelled chip energy per control step, nJ.
    pub chip_energy_per_step_nj: f64,
    /// Modelled chip time per control step, µs.
    pub chip_latency_per_step_us: f64,
    /// Modelled chip energy over the whole movement (the run), µJ.
    pub chip_energy_per_movement_uj: f64,
    /// Modelled chip time over the whole movement, ms.
    pub chip_latency_per_movement_ms: f64,
}

/// The metrics of a run.
pub fn metrics(rec: &Trajectory, dt: f64) -> Metrics {
    let n = rec.q[0].len();
    let joint = |j: usize, band: f64| {
        let y: Vec<f64> = rec.q.iter().map(|q| q[j]).collect();
        step_response(&rec.t, &y, rec.q[0][j], rec.target[j], band)
    };
    let steps = (rec.t.len().max(2) - 1) as f64;
    Metrics {
        joints: (0..n).map(|j| joint(j, 0.02)).collect(),
        joints_paper_band: (0..n).map(|j| joint(j, 0.2)).collect(),
        final_error_rad: (0..n)
            .map(|j| match (rec.q.last(), rec.target_now.last()) {
                (Some(q), Some(t)) => q[j] - t[j],
                _ => 0.0,
            })
            .collect(),
        end_effector: smoothness(&rec.ee, dt),
        chip_energy_per_step_nj: rec.chip_energy_fj as f64 / 1e6 / steps,
        chip_latency_per_step_us: rec.chip_latency_ps as f64 / 1e6 / steps,
        chip_energy_per_movement_uj: rec.chip_energy_fj as f64 / 1e9,
        chip_latency_per_movement_ms: rec.chip_latency_ps as f64 / 1e9,
    }
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> HostError + '_ {
    move |source| HostError::Io { path: path.display().to_string(), source }
}

/// Writes `trajectory.csv`, `spikes.csv` and `metrics.json` into `dir`.
pub fn write_outputs(dir: &Path, rec: &Trajectory, m: &Metrics) -> Result<(), HostError> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let n = rec.target.len();
    let path = dir.join("trajectory.csv");
    let mut f = std::io::BufWriter::new(std::fs::File::create(&path).map_err(io_err(&path))?);
    let mut header = vec!["t".to_string()];
    for prefix in ["q", "qd", "command", "target"] {
        header.extend((1..=n).map(|j| format!("{prefix}{j}")));
    }
    header.extend(["ee_x", "ee_y", "ee_z"].map(String::from));
    writeln!(f, "{}", header.join(",")).map_err(io_err(&path))?;
    for i in 0..rec.t.len() {
        let mut row = vec![format!("{:.6}", rec.t[i])];
        for v in rec.q[i].iter().chain(&rec.qd[i]).chain(&rec.command[i]).chain(&rec.target_now[i]) {
            row.push(format!("{v:.9}"));
        }
        row.extend(rec.ee[i].iter().map(|v| format!("{v:.9}")));
        writeln!(f, "{}", row.join(",")).map_err(io_err(&path))?;
    }
    f.flush().map_err(io_err(&path))?;
    let path = dir.join("spikes.csv");
    let mut f = std::io::BufWriter::new(std::fs::File::create(&path).map_err(io_err(&path))?);
    writeln!(f, "step,probe,count").map_err(io_err(&path))?;
    for &(step, k, count) in &rec.spikes {
        writeln!(f, "{step},{},{count}", rec.probes.get(k).map_or("?", String::as_str)).map_err(io_err(&path))?;
    }
    f.flush().map_err(io_err(&path))?;
    let path = dir.join("metrics.json");
    std::fs::write(&path, serde_json::to_string_pretty(m).expect("metrics serialize")).map_err(io_err(&path))?;
    Ok(())
}
