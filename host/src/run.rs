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
use crate::reference::{Planner, Reference};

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
    /// A target cannot be reached.
    #[error("{0}")]
    Target(String),
    /// No torque moves a joint as the settings ask.
    #[error("{0}")]
    Calibration(String),
    /// The arm's state stopped being finite: the run is stopped, not written.
    #[error("{0}")]
    Unstable(String),
    /// Writing the outputs failed.
    #[error("{path}: {err}")]
    Io {
        /// The file.
        path: String,
        /// What the OS said.
        err: std::io::Error,
    },
}

/// Which controller drives the arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum ControllerKind {
    /// The compiled spiking controller on the emulated chip, through the link.
    SnnChip,
    /// abr_control's operational space controller (the paper's PID baseline).
    Pid,
    /// abr_control's joint-space controller on the joint targets (the
    /// baseline of a single-joint step, Table I).
    JointPid,
    /// The paper's floating-point network (Eq. 1–5) on the host's CPU (on Jaco
    /// with fine motor units, ours: see `snn_cpu`).
    SnnCpu(crate::snn_cpu::Ablation),
}

impl ControllerKind {
    /// The controller's name on the command line, with its ablations.
    pub fn name(&self) -> String {
        match self {
            ControllerKind::SnnChip => "snn-chip".into(),
            ControllerKind::Pid => "pid".into(),
            ControllerKind::JointPid => "pid-joint".into(),
            ControllerKind::SnnCpu(a) => match (a.psi, a.facilitation) {
                (false, false) => "snn-cpu".into(),
                (true, false) => "snn-cpu without PSI".into(),
                (false, true) => "snn-cpu without facilitation".into(),
                (true, true) => "snn-cpu without PSI and facilitation".into(),
            },
        }
    }
}

/// Settings of the spiking controller's host side.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SnnSettings {
    /// Error and velocity encoding.
    pub encoding: Encoding,
    /// Joint-angle change per E (+) or F (−) spike, rad (Reacher: the angle
    /// its calibrated torque, impulse or twitch, moves).
    pub angle_step_rad: f64,
    /// The chip network's angle per motor spike where it differs from
    /// `angle_step_rad`, the CPU network's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chip_angle_step_rad: Option<f64>,
    /// Window of the dθ/dt estimate, steps.
    pub velocity_window_steps: usize,
    /// Torque-driven arms: how long each of the CPU network's spikes drives
    /// its joint, ms ([`Twitch`], ours; 0 or absent: the paper's one-step
    /// impulse).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub twitch_ms: Option<f64>,
    /// The chip network's twitch where it differs from `twitch_ms`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chip_twitch_ms: Option<f64>,
    /// Torque-driven arms: whether the CPU network's error neurons see each
    /// joint where the spikes already sent will leave it, rather than where
    /// it is (an efference copy, ours; absent: where it is).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub efference_copy: Option<bool>,
    /// The chip network's efference copy where it differs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chip_efference_copy: Option<bool>,
    /// The rise time of the CPU network's GO signal, ms (ours; 0 or absent:
    /// none): the error currents are scaled by [`crate::encode::go_gain`],
    /// which rises from 0 when the target changes and is fully on after
    /// this long. Off toward a planned (minimum-jerk) reference, which
    /// starts gently itself.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub go_ms: Option<f64>,
    /// The chip network's GO signal where it differs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub chip_go_ms: Option<f64>,
    /// Joint-space tracking gains of the commanded angles.
    pub joint_kp: f64,
    /// Joint-space damping gain.
    pub joint_kv: f64,
    /// The floating-point network of `snn-cpu`.
    pub cpu: crate::snn_cpu::CpuParams,
}

impl SnnSettings {
    /// The joint-angle change per motor spike of `controller`'s network.
    pub fn angle_step(&self, controller: ControllerKind) -> f64 {
        per_network(controller, self.angle_step_rad, self.chip_angle_step_rad)
    }

    /// How long a Reacher spike of `controller`'s network twitches, ms (0:
    /// the paper's one-step impulse).
    pub fn twitch_ms(&self, controller: ControllerKind) -> f64 {
        per_network(controller, self.twitch_ms.unwrap_or(0.0), self.chip_twitch_ms)
    }

    /// Whether `controller`'s network sees the joints through an efference
    /// copy ([`SnnSettings::efference_copy`]).
    pub fn efference_copy(&self, controller: ControllerKind) -> bool {
        per_network(controller, self.efference_copy.unwrap_or(false), self.chip_efference_copy)
    }

    /// The rise time of `controller`'s GO signal, ms
    /// ([`SnnSettings::go_ms`]; 0: none).
    pub fn go_ms(&self, controller: ControllerKind) -> f64 {
        per_network(controller, self.go_ms.unwrap_or(0.0), self.chip_go_ms)
    }

    /// These settings for an image compiled at `scale`.
    pub fn with_scale(mut self, scale: f64) -> Self {
        self.encoding.scale = scale;
        self
    }
}

/// A setting of `controller`'s network: the chip network's where it has
/// its own, the CPU network's otherwise.
fn per_network<T: Copy>(controller: ControllerKind, cpu: T, chip: Option<T>) -> T {
    match controller {
        ControllerKind::SnnChip => chip.unwrap_or(cpu),
        _ => cpu,
    }
}

/// A compiled spiking controller: the image, its joints' ports (in the
/// arm's joint order) and the host side's settings at the image's scale.
#[derive(Debug, Clone)]
pub struct SnnController {
    /// The chip image.
    pub image: chip::Image,
    /// Per joint, the ports that encode it and the probes that move it.
    pub joints: Vec<compiler::netlist::Joint>,
    /// Host-side settings, with the image's scale applied.
    pub settings: SnnSettings,
}

impl SnnController {
    /// A compiled netlist with the host settings `settings`.
    pub fn new(compiled: compiler::Compiled, settings: SnnSettings) -> Self {
        let settings = settings.with_scale(compiled.report.scale);
        SnnController { image: compiled.image, joints: compiled.joints, settings }
    }

    /// Its ports per joint, checked against an arm of `n` joints.
    fn ports(&self, n: usize) -> Result<Vec<JointPorts>, HostError> {
        if self.joints.len() != n {
            return Err(HostError::Ports(format!(
                "netlist '{}' declares {} joint(s) ([[joint]] tables) but the arm has {n}",
                self.image.name,
                self.joints.len()
            )));
        }
        self.joints.iter().map(|j| joint_ports(&self.image, j)).collect::<Result<_, _>>().map_err(HostError::Ports)
    }
}

/// One run's record.
#[derive(Debug, Clone, Default, Serialize)]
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
    /// The joint target in force at each sample, rad.
    pub target_now: Vec<Vec<f64>>,
    /// Where the last target puts the end effector, m.
    pub ee_goal: [f64; 3],
    /// (step, probe, count) for every nonzero spike count.
    pub spikes: Vec<(u32, usize, u32)>,
    /// Spike-probe names, in probe order.
    pub probes: Vec<String>,
    /// The probes that are motor units (E and F), whose spikes move the arm;
    /// the others (the chip's PPCs) are recorded for the raster.
    pub motor_probes: Vec<usize>,
    /// Modelled chip time over the run, ps (0 without a chip).
    pub chip_latency_ps: u64,
    /// Modelled chip energy over the run, fJ.
    pub chip_energy_fj: u64,
}

impl Trajectory {
    /// Whether spike probe `k` is a motor unit.
    pub fn is_motor(&self, k: usize) -> bool {
        self.motor_probes.contains(&k)
    }
}

/// Joint targets that take effect at given times (the first at t = 0).
pub type Schedule<const N: usize = 6> = Vec<(f64, [f64; N])>;

/// The index of the schedule's entry in force at time `t`.
fn entry_at<const N: usize>(schedule: &[(f64, [f64; N])], t: f64) -> usize {
    schedule.iter().rposition(|(from, _)| *from <= t + 1e-12).unwrap_or(0)
}

/// The target in force at time `t`.
fn target_at<const N: usize>(schedule: &[(f64, [f64; N])], t: f64) -> [f64; N] {
    schedule[entry_at(schedule, t)].1
}

/// Since when the target in force at time `t` has been in force: entries
/// that repeat the target before them do not start a new movement.
fn target_since<const N: usize>(schedule: &[(f64, [f64; N])], t: f64) -> f64 {
    let now = entry_at(schedule, t);
    let first = schedule[..now].iter().rposition(|(_, q)| *q != schedule[now].1).map_or(0, |k| k + 1);
    schedule[first].0
}

/// How motor spikes move an arm (paper §II-C).
#[derive(Debug, Clone, PartialEq)]
pub enum Actuation<const N: usize> {
    /// Each E/F spike moves the joint's commanded angle by the settings'
    /// angle step; a joint-space controller tracks the commanded angles (Jaco).
    Angle,
    /// Each E/F spike is a twitch of torque, calibrated to move the joint
    /// by the angle step: the CPU network's and the chip network's (Reacher).
    Torque {
        /// The twitch of `snn-cpu`'s spikes.
        cpu: Twitch<N>,
        /// The twitch of `snn-chip`'s spikes.
        chip: Twitch<N>,
    },
}

impl<const N: usize> Actuation<N> {
    /// The twitch of `controller`'s spikes on a torque-driven arm.
    pub fn twitch(&self, controller: ControllerKind) -> Option<&Twitch<N>> {
        match (self, controller) {
            (Actuation::Torque { chip, .. }, ControllerKind::SnnChip) => Some(chip),
            (Actuation::Torque { cpu, .. }, _) => Some(cpu),
            (Actuation::Angle, _) => None,
        }
    }
}

/// What one E/F spike does to a torque-driven joint: a torque over the
/// plant steps from the spike's on. The paper's is one step's impulse, after
/// which the joint coasts the angle step out on the plant's damping alone
/// (Reacher's takes seconds, so a spike late in a movement still moves the
/// arm in the hold). A twitch of T steps (ours) instead moves the joint one
/// angle step along a minimum-jerk path over T and stops it there: the
/// speed rises and falls as a bell, so overlapping twitches add up to a
/// smooth movement and each spike's own jerk is small.
#[derive(Debug, Clone, PartialEq)]
pub struct Twitch<const N: usize> {
    /// Per plant step from the spike's, the torque of a spike of each
    /// joint on that joint, N·m.
    pub profile_nm: Vec<[f64; N]>,
    /// Per plant step from the spike's, the fraction of the angle step a
    /// spike of each joint has still to move after that step (from rest).
    pub remaining: Vec<[f64; N]>,
}

pub(crate) mod serde_arrays {
    pub fn serialize<S: serde::Serializer, const N: usize>(a: &[f64; N], s: S) -> Result<S::Ok, S::Error> {
        serde::Serialize::serialize(&a[..], s)
    }
}

/// The most angle steps a joint's commanded angle moves in one plant step
/// (angle-increment arms): the steps of a spike worth several (a large
/// motor unit's) follow one a step, as a burst of single spikes would, so
/// that the command never jumps by more than one step at a time.
const MAX_STEPS_PER_PLANT_STEP: i64 = 1;

/// Per plant step: from (step, q, goal, velocity) to the (E, F) angle steps
/// of each joint (one a spike, but for the CPU network's large units),
/// recording spikes and chip costs as it goes.
type MotorFn<'a, const N: usize> = Box<
    dyn FnMut(usize, &SVector<f64, N>, &SVector<f64, N>, &[f64], &mut Trajectory) -> Result<Vec<(u32, u32)>, HostError>
        + 'a,
>;

/// One arm as the controllers see it.
#[derive(Debug, Clone)]
pub struct ArmSetup<const N: usize> {
    /// The plant.
    pub arm: plant::Arm<N>,
    /// The arm's name on the command line and its shipped netlist (`jaco`, `reacher`).
    pub name: &'static str,
    /// (leading, subordinate) joint pairs of the CPU network's coupling.
    pub coupling: Vec<(usize, usize)>,
    /// The OSC baseline's settings for this arm.
    pub osc: OscConfig,
    /// The joint-space baseline's gains and the spiking controllers'
    /// settings (the image's scale applied once one is compiled).
    pub tuning: crate::config::ArmTuning,
    /// How spikes move the arm.
    pub actuation: Actuation<N>,
    /// SNN timesteps (1 ms each) per plant step.
    pub snn_steps_per_plant_step: u32,
    /// What every controller follows towards each target.
    pub reference: Reference,
}

/// Jaco2: joint 1 leads 2, joints 1 and 2 lead 3–6; angle increments; one
/// SNN step per 1 ms plant step.
pub fn jaco_setup() -> ArmSetup<6> {
    let mut coupling = vec![(0, 1)];
    for lead in 0..2 {
        coupling.extend((2..6).map(|sub| (lead, sub)));
    }
    ArmSetup {
        arm: arms::jaco2(),
        name: "jaco",
        coupling,
        osc: OscConfig::paper(),
        tuning: crate::config::shipped().jaco,
        actuation: Actuation::Angle,
        snn_steps_per_plant_step: 1,
        reference: Default::default(),
    }
}

/// Reacher: the shoulder leads the elbow; each spike a twitch of
/// `actuation`; ten SNN steps per 10 ms plant step (paper NOTES); the OSC
/// controls x, y.
pub fn reacher_setup(actuation: Actuation<2>) -> ArmSetup<2> {
    ArmSetup {
        arm: arms::reacher(),
        name: "reacher",
        coupling: vec![(0, 1)],
        osc: OscConfig { ctrlr_dof: [true, true, false, false, false, false], ..OscConfig::paper() },
        tuning: crate::config::shipped().reacher,
        actuation,
        snn_steps_per_plant_step: 10,
        reference: Default::default(),
    }
}

/// Reacher's actuation for `snn`'s angle step and twitches, calibrated;
/// an error names the setting no torque can meet.
pub fn reacher_actuation(snn: &SnnSettings) -> Result<Actuation<2>, HostError> {
    let of = |kind| (snn.angle_step(kind), snn.twitch_ms(kind));
    let full = crate::snn_cpu::Ablation { psi: false, facilitation: false };
    let (cpu, chip) = (of(ControllerKind::SnnCpu(full)), of(ControllerKind::SnnChip));
    let named = |key: &'static str| move |e: HostError| HostError::Calibration(format!("reacher.snn.{key}: {e}"));
    let cpu_twitch = calibrate_reacher(cpu.0, cpu.1).map_err(named("twitch_ms"))?;
    let chip_twitch = match chip == cpu {
        true => cpu_twitch.clone(),
        false => calibrate_reacher(chip.0, chip.1).map_err(named("chip_twitch_ms"))?,
    };
    Ok(Actuation::Torque { cpu: cpu_twitch, chip: chip_twitch })
}

/// The paper's Reacher calibration, per joint, from rest at q = 0 on the
/// real plant: the torque after which the arm comes to rest `step_rad`
/// further on, found by bisection. With `twitch_ms` 0 it is one plant
/// step's impulse; otherwise a profile over `twitch_ms` (rounded to plant
/// steps, at least two) whose every step's torque is solved so that the
/// joint's speed follows a minimum-jerk bell and is none at the end (the
/// plant is linear in the torque over one step), scaled by the bisection.
/// An error if no scale up to the actuators' 200 N·m leaves a joint the
/// step on (a twitch long enough that the joints' coupling undoes it).
pub fn calibrate_reacher(step_rad: f64, twitch_ms: f64) -> Result<Twitch<2>, HostError> {
    let arm = arms::reacher();
    let steps = (twitch_ms * 1e-3 / arm.timestep).round() as usize;
    let shape: Vec<[f64; 2]> = if twitch_ms <= 0.0 {
        vec![[1.0; 2]]
    } else {
        let n = steps.max(2);
        // The speed after each step: a minimum-jerk movement's bell, none
        // after the last (1 mrad in all here, small enough that no torque
        // is clipped).
        let speed = |k: usize| {
            let s = k as f64 / n as f64;
            1e-3 * 30.0 * s * s * (1.0 - s) * (1.0 - s) / (n as f64 * arm.timestep)
        };
        let per_joint: [Vec<f64>; 2] = std::array::from_fn(|joint| {
            let mut s = State::at_rest(SVector::from([0.0, 0.0]));
            (1..=n)
                .map(|k| {
                    let speed_after = |tau: f64| {
                        let (mut t, mut u) = (s, SVector::<f64, 2>::zeros());
                        u[joint] = tau;
                        arm.step(&mut t, &u);
                        t.qd[joint]
                    };
                    let (v0, v1) = (speed_after(0.0), speed_after(1.0));
                    let tau = (speed(k) - v0) / (v1 - v0);
                    let mut u = SVector::<f64, 2>::zeros();
                    u[joint] = tau;
                    arm.step(&mut s, &u);
                    tau
                })
                .collect()
        });
        (0..n).map(|k| [per_joint[0][k], per_joint[1][k]]).collect()
    };
    // Joint `joint` after each plant step from a spike whose profile is
    // `shape` scaled by `scale`, to 5 s after the profile's end.
    let path = |joint: usize, scale: f64| {
        let mut s = State::at_rest(SVector::from([0.0, 0.0]));
        (0..shape.len() + 500)
            .map(|k| {
                let mut u = SVector::<f64, 2>::zeros();
                u[joint] = shape.get(k).map_or(0.0, |p| scale * p[joint]);
                arm.step(&mut s, &u);
                s.q[joint]
            })
            .collect::<Vec<f64>>()
    };
    let moved = |joint: usize, scale: f64| *path(joint, scale).last().expect("a path has steps");
    let scales: [Result<f64, HostError>; 2] = std::array::from_fn(|joint| {
        let top = shape.iter().map(|p| p[joint].abs()).fold(1e-9, f64::max);
        let (mut lo, mut hi) = (0.0, 200.0 / top);
        if moved(joint, hi) < step_rad {
            return Err(HostError::Calibration(format!(
                "no torque within ±200 N·m moves Reacher's joint {} by {step_rad:.4} rad and keeps it \
                 there with a {twitch_ms} ms twitch; a shorter twitch calibrates",
                joint + 1
            )));
        }
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if moved(joint, mid) < step_rad {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Ok(0.5 * (lo + hi))
    });
    let [s0, s1] = scales;
    let scale = [s0?, s1?];
    let paths: [Vec<f64>; 2] = std::array::from_fn(|joint| path(joint, scale[joint]));
    let mut remaining: Vec<[f64; 2]> = (0..paths[0].len())
        .map(|k| std::array::from_fn(|joint| 1.0 - paths[joint][k] / paths[joint].last().expect("a path has steps")))
        .collect();
    // An impulse's joint coasts for seconds; past 0.1 % of the step, the rest is noise.
    while remaining.last().is_some_and(|r| r.iter().all(|x| x.abs() < 1e-3)) {
        remaining.pop();
    }
    Ok(Twitch { profile_nm: shape.iter().map(|p| [scale[0] * p[0], scale[1] * p[1]]).collect(), remaining })
}

/// A closed-loop Jaco2 run from `start` towards joint targets `target`.
pub fn run_jaco(
    controller: ControllerKind,
    start: [f64; 6],
    target: [f64; 6],
    duration_s: f64,
    link: Option<&mut dyn Link>,
    snn: Option<&SnnController>,
) -> Result<Trajectory, HostError> {
    run_schedule(&jaco_setup(), controller, start, &[(0.0, target)], duration_s, link, snn, &mut |_| {})
}

/// A closed-loop run of `setup`'s arm through a schedule of joint targets;
/// targets arrive at their times whether or not the previous movement has
/// finished (paper §Results). Step-response metrics use the first target.
#[allow(clippy::too_many_arguments)]
pub fn run_schedule<const N: usize>(
    setup: &ArmSetup<N>,
    controller: ControllerKind,
    start: [f64; N],
    schedule: &[(f64, [f64; N])],
    duration_s: f64,
    mut link: Option<&mut dyn Link>,
    snn: Option<&SnnController>,
    progress: &mut dyn FnMut(f64),
) -> Result<Trajectory, HostError> {
    if schedule.is_empty() {
        return Err(HostError::Target("a run needs at least one target".into()));
    }
    let arm = &setup.arm;
    let steps = (duration_s / arm.timestep).round() as usize;
    let target = target_at(schedule, 0.0);
    let goal_at = |t: f64| SVector::<f64, N>::from(target_at(schedule, t));
    let mut s = State::at_rest(SVector::from(start));
    let mut rec = Trajectory {
        t: Vec::with_capacity(steps + 1),
        q: Vec::new(),
        qd: Vec::new(),
        ee: Vec::new(),
        command: Vec::new(),
        target_now: Vec::new(),
        ee_goal: {
            let last = schedule.last().map_or(target, |s| s.1);
            let x: Vector3<f64> = arm.ee_pos(&SVector::from(last));
            [x.x, x.y, x.z]
        },
        spikes: Vec::new(),
        probes: Vec::new(),
        motor_probes: Vec::new(),
        chip_latency_ps: 0,
        chip_energy_fj: 0,
    };
    let mut record = |rec: &mut Trajectory, s: &State<N>, cmd: &SVector<f64, N>| {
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
    if matches!(controller, ControllerKind::Pid | ControllerKind::JointPid) {
        // The baselines: the OSC towards the goal pose's end-effector
        // position, or the joint-space controller towards the goal pose.
        let mut osc = Osc::new(setup.osc);
        let (kp, kv) = setup.tuning.pid_joint;
        let mut plan = Planner::new(setup.reference, SVector::from(start));
        record(&mut rec, &s, &plan.at(0.0, goal_at(0.0)));
        for _ in 0..steps {
            let goal = plan.at(s.t, goal_at(s.t));
            let u = if controller == ControllerKind::Pid {
                osc.generate(arm, &s.q, &s.qd, &arm.ee_pos(&goal), None, None)
            } else {
                joint_control(arm, &s.q, &s.qd, &goal, &SVector::zeros(), kp, kv)
            };
            arm.step(&mut s, &u);
            finite(&s, controller)?;
            record(&mut rec, &s, &goal);
        }
        return Ok(rec);
    }
    let cfg = snn.map_or(setup.tuning.snn, |c| c.settings);
    let step_rad = cfg.angle_step(controller);
    // A planned reference already starts and ends each movement gently.
    let go_ms = match setup.reference {
        Reference::Step => cfg.go_ms(controller),
        Reference::MinJerk { .. } => 0.0,
    };
    let window = ((cfg.velocity_window_steps as f64 * 1e-3 / arm.timestep).round() as usize).max(1);
    let mut windows: Vec<VelocityWindow> = (0..N).map(|_| VelocityWindow::new(window, arm.timestep)).collect();
    let mut cmd = s.q;
    // Angle steps the spikes asked for and the command has not made yet
    // (net, extensor positive); see `MAX_STEPS_PER_PLANT_STEP`.
    let mut pending = [0i64; N];
    let snn_steps = setup.snn_steps_per_plant_step;
    // Per plant step: (E, F) angle steps per joint.
    let mut motor: MotorFn<N> = match controller {
        ControllerKind::Pid | ControllerKind::JointPid => unreachable!("handled above"),
        ControllerKind::SnnCpu(ablation) => {
            let mut net = crate::snn_cpu::CpuNetwork::new(N, setup.coupling.clone(), cfg.cpu, ablation);
            rec.probes = match snn {
                Some(c) if c.joints.len() == N => {
                    // One probe a side (a fine unit's spikes count on its
                    // side's), named after the chip network's first unit.
                    c.joints.iter().flat_map(|j| [j.extensor[0].clone(), j.flexor[0].clone()]).collect()
                }
                _ => (1..=N).flat_map(|j| [format!("j{j}.e"), format!("j{j}.f")]).collect(),
            };
            rec.motor_probes = (0..2 * N).collect();
            Box::new(move |step, q, goal, vel, rec| {
                let (theta, goal): (Vec<f64>, Vec<f64>) = (q.iter().copied().collect(), goal.iter().copied().collect());
                let mut counts = vec![(0u32, 0u32); N];
                for k in 0..snn_steps {
                    for (j, m) in net.step(&theta, &goal, vel).into_iter().enumerate() {
                        counts[j].0 += m.steps[0];
                        counts[j].1 += m.steps[1];
                        let t = step as u32 * snn_steps + k + 1;
                        for (probe, n) in [(2 * j, m.spikes[0]), (2 * j + 1, m.spikes[1])] {
                            if n > 0 {
                                rec.spikes.push((t, probe, n));
                            }
                        }
                    }
                }
                Ok(counts)
            })
        }
        ControllerKind::SnnChip => {
            let snn = snn.ok_or_else(|| HostError::Ports("snn-chip needs the compiled controller".into()))?;
            let link = link.take().ok_or_else(|| HostError::Ports("snn-chip needs a link".into()))?;
            let ports = snn.ports(N)?;
            rec.probes = snn.image.spike_probes.iter().map(|p| p.name.clone()).collect();
            rec.motor_probes = ports.iter().flat_map(|p| p.e.iter().chain(&p.f).copied()).collect();
            Box::new(move |step, q, goal, vel, rec| {
                let mut entries = Vec::with_capacity(4 * N);
                for (j, p) in ports.iter().enumerate() {
                    entries.extend(cfg.encoding.joint(p, q[j], goal[j], vel[j]));
                }
                let reply = link.exchange(&BiasFrame::new(step as u32, snn_steps, &entries))?;
                rec.chip_latency_ps += reply.latency_ps;
                rec.chip_energy_fj += reply.energy_fj;
                let counts = reply.counts();
                for (k, &n) in counts.iter().enumerate() {
                    if n > 0 {
                        rec.spikes.push((reply.time_step, k, n));
                    }
                }
                Ok(ports.iter().map(|p| p.motor(counts)).collect())
            })
        }
    };
    record(&mut rec, &s, &cmd);
    let twitch = setup.actuation.twitch(controller);
    // Torque-driven: the torque of the twitches in flight, this step's first.
    let mut torque: std::collections::VecDeque<SVector<f64, N>> =
        (0..twitch.as_ref().map_or(0, |t| t.profile_nm.len())).map(|_| SVector::zeros()).collect();
    // The efference copy: per step on, the angle the spikes in flight have
    // still to move their joints, now's first (empty without one).
    let copy_steps = match twitch {
        Some(t) if cfg.efference_copy(controller) => t.remaining.len() + 1,
        _ => 0,
    };
    let mut in_flight: std::collections::VecDeque<SVector<f64, N>> =
        (0..copy_steps).map(|_| SVector::zeros()).collect();
    let mut plan = Planner::new(setup.reference, SVector::from(start));
    for step in 0..steps {
        let goal = plan.at(s.t, goal_at(s.t));
        let vel: Vec<f64> = (0..N).map(|j| windows[j].push(s.q[j])).collect();
        let seen = s.q + in_flight.front().copied().unwrap_or_else(SVector::zeros);
        // The GO signal scales every joint's error alike: the network is
        // given a goal that far from where it sees the joint.
        let go = crate::encode::go_gain(s.t - target_since(schedule, s.t), go_ms);
        let goal = if go < 1.0 { seen + (goal - seen) * go } else { goal };
        let counts = motor(step, &seen, &goal, &vel, &mut rec)?;
        let u = match twitch {
            None => {
                for (j, &(e, f)) in counts.iter().enumerate() {
                    pending[j] += i64::from(e) - i64::from(f);
                    let now = pending[j].clamp(-MAX_STEPS_PER_PLANT_STEP, MAX_STEPS_PER_PLANT_STEP);
                    pending[j] -= now;
                    cmd[j] += step_rad * now as f64;
                }
                // No velocity feed-forward: a finite difference of the
                // step-wise command would put a jerk spike on every spike.
                joint_control(arm, &s.q, &s.qd, &cmd, &SVector::zeros(), cfg.joint_kp, cfg.joint_kv)
            }
            Some(twitch) => {
                let net = |j: usize| counts[j].0 as f64 - counts[j].1 as f64;
                for (later, p) in torque.iter_mut().zip(&twitch.profile_nm) {
                    *later += SVector::<f64, N>::from_fn(|j, _| p[j] * net(j));
                }
                for (later, r) in in_flight.iter_mut().skip(1).zip(&twitch.remaining) {
                    *later += SVector::<f64, N>::from_fn(|j, _| r[j] * step_rad * net(j));
                }
                if in_flight.pop_front().is_some() {
                    in_flight.push_back(SVector::zeros());
                }
                let now = torque.pop_front().unwrap_or_else(SVector::zeros);
                torque.push_back(SVector::zeros());
                now
            }
        };
        arm.step(&mut s, &u);
        finite(&s, controller)?;
        if twitch.is_some() {
            cmd = s.q; // no commanded angle: record where the joint is
        }
        record(&mut rec, &s, &cmd);
    }
    Ok(rec)
}

/// Stops a run whose arm state is no longer finite (a controller or a
/// plant that diverged) instead of recording NaN.
fn finite<const N: usize>(s: &State<N>, controller: ControllerKind) -> Result<(), HostError> {
    if s.q.iter().chain(s.qd.iter()).all(|x| x.is_finite()) {
        return Ok(());
    }
    Err(HostError::Unstable(format!(
        "the arm's state is no longer finite at t = {:.3} s under {}; the run is stopped",
        s.t,
        controller.name()
    )))
}

/// Compiles an arm's controller: the netlist at `path`, or the arm's
/// shipped one, with the host settings of `tuning`.
pub fn compile_controller(
    path: Option<&Path>,
    arm: &str,
    tuning: &crate::config::ArmTuning,
) -> Result<SnnController, HostError> {
    let compiled = match path {
        Some(p) => compiler::compile_file(p)?,
        None => compiler::shipped::compile(arm)?,
    };
    Ok(SnnController::new(compiled, tuning.snn))
}

/// Compiles the shipped Jaco netlist with the shipped settings.
pub fn compile_jaco() -> Result<SnnController, HostError> {
    compile_controller(None, "jaco", &crate::config::shipped().jaco)
}

/// A compiled controller behind an embedded link (timing on).
pub fn embedded(image: &chip::Image) -> Result<EmbeddedLink, HostError> {
    let mut link = EmbeddedLink::new(Chip::new(image, &SnipRegistry::builtin())?)?;
    link.set_timing(Some(&chip::timing::DAVIES_2018));
    Ok(link)
}

/// The compiled Jaco controller behind an embedded link (timing on).
pub fn embedded_jaco() -> Result<(SnnController, EmbeddedLink), HostError> {
    let c = compile_jaco()?;
    let link = embedded(&c.image)?;
    Ok((c, link))
}

/// The compiled Jaco controller on the `chipemu serve` of `board`.
pub fn ipc_jaco(board: &str, image_path: &Path) -> Result<(SnnController, chip::link::ipc::IpcLink), HostError> {
    let c = compile_jaco()?;
    let link = ipc(board, &c.image, image_path)?;
    Ok((c, link))
}

/// `image` on the `chipemu serve` of `board`: saved to `image_path`, loaded
/// by the server, then reset.
pub fn ipc(board: &str, image: &chip::Image, image_path: &Path) -> Result<chip::link::ipc::IpcLink, HostError> {
    image.save(image_path)?;
    let mut link = chip::link::ipc::IpcLink::connect(board)?;
    let path = image_path.canonicalize().map_err(io_err(image_path))?;
    link.load(&path.display().to_string())?;
    link.reset()?;
    Ok(link)
}

/// Per-joint step responses and end-effector smoothness of a run. A
/// quantity that does not apply (a joint the first target does not move, chip
/// costs without a chip) is `None`, written as null.
#[derive(Debug, Clone, Serialize)]
pub struct Metrics {
    /// Per joint, settling in the standard 2 % band.
    pub joints: Vec<Option<StepResponse>>,
    /// Per joint, settling in the paper's 20 % band (its Table I reading).
    pub joints_paper_band: Vec<Option<StepResponse>>,
    /// Final joint errors against the target in force at the end, rad.
    pub final_error_rad: Vec<f64>,
    /// Per joint, the smoothness of its angle (jerk in rad/s³).
    pub joint_smoothness: Vec<Smoothness>,
    /// End-effector smoothness.
    pub end_effector: Smoothness,
    /// The end effector's step response: its distance to the final target's
    /// position, from the start to 0 (2 % band).
    pub end_effector_step: StepResponse,
    /// Modelled chip energy per control step, nJ.
    pub chip_energy_per_step_nj: Option<f64>,
    /// Modelled chip time per control step, µs.
    pub chip_latency_per_step_us: Option<f64>,
    /// Modelled chip energy over the whole movement (the run), µJ.
    pub chip_energy_per_movement_uj: Option<f64>,
    /// Modelled chip time over the whole movement, ms.
    pub chip_latency_per_movement_ms: Option<f64>,
}

/// The metrics of a run.
pub fn metrics(rec: &Trajectory, dt: f64) -> Metrics {
    let n = rec.q[0].len();
    let joint = |j: usize, band: f64| {
        let y: Vec<f64> = rec.q.iter().map(|q| q[j]).collect();
        // The first target is the step the metrics measure.
        let (from, to) = (rec.q[0][j], rec.target_now[0][j]);
        (to != from).then(|| step_response(&rec.t, &y, from, to, band))
    };
    let steps = (rec.t.len().max(2) - 1) as f64;
    let chip = rec.chip_latency_ps > 0;
    let cost = |v: f64| chip.then_some(v);
    Metrics {
        joints: (0..n).map(|j| joint(j, 0.02)).collect(),
        joints_paper_band: (0..n).map(|j| joint(j, 0.2)).collect(),
        final_error_rad: (0..n)
            .map(|j| match (rec.q.last(), rec.target_now.last()) {
                (Some(q), Some(t)) => q[j] - t[j],
                _ => 0.0,
            })
            .collect(),
        joint_smoothness: (0..n)
            .map(|j| smoothness(&rec.q.iter().map(|q| [q[j], 0.0, 0.0]).collect::<Vec<_>>(), dt))
            .collect(),
        end_effector: smoothness(&rec.ee, dt),
        end_effector_step: {
            let d: Vec<f64> = rec.ee.iter().map(|p| crate::metrics::distance(p, &rec.ee_goal)).collect();
            step_response(&rec.t, &d, d.first().copied().unwrap_or(0.0), 0.0, 0.02)
        },
        chip_energy_per_step_nj: cost(rec.chip_energy_fj as f64 / 1e6 / steps),
        chip_latency_per_step_us: cost(rec.chip_latency_ps as f64 / 1e6 / steps),
        chip_energy_per_movement_uj: cost(rec.chip_energy_fj as f64 / 1e9),
        chip_latency_per_movement_ms: cost(rec.chip_latency_ps as f64 / 1e9),
    }
}

/// An I/O error on `path`, as a [`HostError`].
pub(crate) fn io_err(path: &Path) -> impl Fn(std::io::Error) -> HostError + '_ {
    move |source| HostError::Io { path: path.display().to_string(), err: source }
}

/// Writes `trajectory.csv`, `spikes.csv`, `metrics.json` and the plots
/// (`joint1.png`, `path.png`, `raster.png`) into `dir`.
pub fn write_outputs(dir: &Path, rec: &Trajectory, m: &Metrics) -> Result<(), HostError> {
    write_data(dir, rec, m)?;
    let dt = if rec.t.len() > 1 { rec.t[1] - rec.t[0] } else { 1e-3 };
    crate::plots::joint(&dir.join("joint1.png"), rec, 0, dt)?;
    crate::plots::path_xy(&dir.join("path.png"), rec)?;
    crate::plots::raster(&dir.join("raster.png"), rec, "")
}

/// The data files of [`write_outputs`].
fn write_data(dir: &Path, rec: &Trajectory, m: &Metrics) -> Result<(), HostError> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let n = rec.q.first().map_or(0, Vec::len);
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

#[cfg(test)]
mod tests {
    use super::*;

    /// One twitch from rest: the joint moves the angle step within the
    /// twitch and is then still, from the calibration's pose and, nearly,
    /// from others; a bare impulse is still moving at almost its full speed.
    #[test]
    fn a_twitch_moves_the_joint_one_step_and_stops_it() {
        let arm = arms::reacher();
        let step = 0.005;
        let twitch = calibrate_reacher(step, 100.0).unwrap();
        let impulse = calibrate_reacher(step, 0.0).unwrap();
        assert_eq!(twitch.profile_nm.len(), 10, "100 ms of 10 ms plant steps");
        assert_eq!(impulse.profile_nm.len(), 1);
        for joint in 0..2 {
            // (moved, speed left as a share of the first step's) 10 steps
            // after a spike from pose `q0`.
            let after = |t: &Twitch<2>, q0: [f64; 2]| {
                let mut s = State::at_rest(SVector::from(q0));
                let mut first = 0.0;
                for k in 0..10 {
                    let mut u = SVector::<f64, 2>::zeros();
                    u[joint] = t.profile_nm.get(k).map_or(0.0, |p| p[joint]);
                    arm.step(&mut s, &u);
                    if k == 0 {
                        first = s.qd[joint];
                    }
                }
                (s.q[joint] - q0[joint], s.qd[joint] / first)
            };
            let (moved, left) = after(&twitch, [0.0, 0.0]);
            assert!((moved / step - 1.0).abs() < 1e-3, "joint {joint}: moved {moved}");
            assert!(left.abs() < 1e-3, "joint {joint}: {left} of the speed left");
            for q0 in [[1.0, 2.0], [-2.0, -1.5]] {
                let (moved, left) = after(&twitch, q0);
                assert!((moved / step - 1.0).abs() < 0.5, "joint {joint} from {q0:?}: moved {moved}");
                assert!(left.abs() < 0.2, "joint {joint} from {q0:?}: {left} of the speed left");
            }
            let (_, coasting) = after(&impulse, [0.0, 0.0]);
            assert!(coasting > 0.9, "joint {joint}: an impulse keeps {coasting} of its speed");
        }
    }

    /// A twitch's copy counts down from nearly the whole step to nothing
    /// by its end; an impulse's lasts while the joint coasts.
    #[test]
    fn the_copy_of_a_spike_is_what_it_has_still_to_move() {
        let twitch = calibrate_reacher(0.005, 100.0).unwrap();
        let impulse = calibrate_reacher(0.005, 0.0).unwrap();
        for joint in 0..2 {
            let left: Vec<f64> = twitch.remaining.iter().map(|r| r[joint]).collect();
            assert!(left.windows(2).all(|w| w[1] <= w[0]), "joint {joint}: {left:?}");
            assert!(left[0] > 0.85 && left[0] < 1.0, "joint {joint}: {left:?}");
            // Nothing is left once the twitch has stopped the joint.
            assert!(left.len() < twitch.profile_nm.len(), "joint {joint}: {left:?}");
        }
        assert!(impulse.remaining.len() > 20, "an impulse coasts: {} steps", impulse.remaining.len());
    }

    /// Reacher's CPU network from rest at 0 through `schedule` for `secs`
    /// under `snn`; the run and the plant's time step.
    fn reacher_cpu(snn: SnnSettings, schedule: &[(f64, [f64; 2])], secs: f64) -> Result<(Trajectory, f64), HostError> {
        let mut setup = reacher_setup(reacher_actuation(&snn).unwrap());
        setup.tuning.snn = snn;
        let controller = ControllerKind::SnnCpu(crate::snn_cpu::Ablation::default());
        let run = run_schedule(&setup, controller, [0.0; 2], schedule, secs, None, None, &mut |_| {})?;
        Ok((run, setup.arm.timestep))
    }

    #[test]
    fn a_large_units_steps_reach_the_command_one_at_a_time() {
        // Jaco's joint 1 by 1 rad under the CPU network with and without its
        // large motor units (three angle steps a spike).
        let run = |w_large: f64| {
            let mut setup = jaco_setup();
            setup.tuning.snn.cpu.w_large = w_large;
            setup.tuning.snn.cpu.large_unit_steps = 3;
            let mut target = plant::arms::JACO_START;
            target[0] += 1.0;
            let controller = ControllerKind::SnnCpu(crate::snn_cpu::Ablation::default());
            run_schedule(&setup, controller, plant::arms::JACO_START, &[(0.0, target)], 1.0, None, None, &mut |_| {})
                .unwrap()
        };
        let step = jaco_setup().tuning.snn.angle_step_rad;
        let (with, without) = (run(0.06), run(0.0));
        for rec in [&with, &without] {
            let largest = rec.command.windows(2).map(|w| (w[1][0] - w[0][0]).abs()).fold(0.0, f64::max);
            assert!(largest <= step * (1.0 + 1e-9), "the command moved {largest} rad in one step");
        }
        // The large units' spikes are fewer than the steps they make.
        let moved = |rec: &Trajectory| rec.command.last().unwrap()[0] - rec.command[0][0];
        assert!(moved(&with) > 1.2 * moved(&without), "{} vs {}", moved(&with), moved(&without));
    }

    #[test]
    fn the_go_signal_makes_a_reach_a_bell_and_brings_the_joints_in_together() {
        // A reach that moves both joints, by 0.6 and 0.3 rad.
        let tuning = crate::config::shipped().reacher;
        let target = [0.6, -0.3];
        let reach = |go_ms: f64| {
            let (run, dt) =
                reacher_cpu(SnnSettings { go_ms: Some(go_ms), ..tuning.snn }, &[(0.0, target)], 3.0).unwrap();
            let speed: Vec<f64> = run.ee.windows(2).map(|w| crate::metrics::distance(&w[0], &w[1]) / dt).collect();
            let span = crate::suite::moving_span(&speed).unwrap();
            let r2 = crate::suite::min_jerk_r2(&speed[span], dt);
            // When each joint has covered 90 % of its way.
            let arrival = |j: usize| run.q.iter().position(|q| q[j] / target[j] >= 0.9).map(|k| run.t[k]);
            (r2, arrival(0).zip(arrival(1)).map(|(a, b)| (a - b).abs()))
        };
        let shipped = tuning.snn.go_ms.unwrap();
        let ((with, with_gap), (without, without_gap)) = (reach(shipped), reach(0.0));
        eprintln!("R² {with} / {without}, arrival gap {with_gap:?} / {without_gap:?}");
        assert!(with >= 0.75 && with > without + 0.3, "with the GO signal: R² {with}, without {without}");
        let (with_gap, without_gap) = (with_gap.unwrap(), without_gap.unwrap());
        assert!(
            with_gap <= 0.25 * without_gap,
            "joints 90 % of the way {with_gap} s apart, without GO {without_gap} s"
        );
    }

    #[test]
    fn a_target_repeated_in_the_schedule_does_not_restart_the_go_signal() {
        let (a, b) = ([0.6, -0.3], [0.2, 0.1]);
        let schedule = [(0.0, a), (1.0, a), (2.0, b), (2.5, b), (3.0, a)];
        let since: Vec<f64> = [0.5, 1.5, 2.2, 2.7, 3.1].iter().map(|&t| target_since(&schedule, t)).collect();
        assert_eq!(since, [0.0, 0.0, 2.0, 2.0, 3.0]);
        // And a run through the repeat is the run without it.
        let snn = crate::config::shipped().reacher.snn;
        let run = |schedule: &[(f64, [f64; 2])]| reacher_cpu(snn, schedule, 2.0).unwrap().0.q;
        assert_eq!(run(&[(0.0, a), (1.0, a)]), run(&[(0.0, a)]));
        assert!(matches!(reacher_cpu(snn, &[], 1.0), Err(HostError::Target(_))));
    }

    /// Under the shipped settings, Reacher's CPU network on a short step
    /// overshoots by less than half an angle step with its efference copy;
    /// without it, it sends spikes the twitches in flight already cover.
    #[test]
    fn the_efference_copy_keeps_a_short_step_from_overshooting() {
        let tuning = crate::config::shipped().reacher;
        let overshoot = |copy: bool| {
            let target = [0.06, 0.0];
            let (run, _) =
                reacher_cpu(SnnSettings { efference_copy: Some(copy), ..tuning.snn }, &[(0.0, target)], 2.0).unwrap();
            run.q.iter().map(|q| q[0] - target[0]).fold(f64::MIN, f64::max)
        };
        let step = tuning.snn.angle_step_rad;
        let (with, without) = (overshoot(true), overshoot(false));
        assert!(with < 0.5 * step, "with the copy: {with} rad past, step {step}");
        assert!(without > with, "without: {without} rad past, with: {with}");
    }

    /// A twitch too long for the coupled joints to keep the step is refused
    /// with the setting named, not calibrated to the actuators' limit.
    #[test]
    fn a_twitch_no_torque_can_calibrate_is_refused() {
        let e = calibrate_reacher(0.003, 400.0).unwrap_err().to_string();
        assert!(e.contains("joint 2") && e.contains("400 ms twitch"), "{e}");
        let mut snn = crate::config::shipped().reacher.snn;
        snn.twitch_ms = Some(400.0);
        let e = reacher_actuation(&snn).unwrap_err().to_string();
        assert!(e.starts_with("reacher.snn.twitch_ms: "), "{e}");
    }

    /// The shipped chip joint stops within one angle step of small targets
    /// and then rests: its fine motor units make the last corrections, and a
    /// lone ePPC spike no longer sets off a burst of E spikes (with the
    /// paper's ten compartments the joints stopped up to 10 mrad short, or
    /// hunted around their targets when the ePPC leak was lengthened).
    #[test]
    fn the_chip_joint_ends_small_steps_within_one_angle_step_and_rests() {
        let snn = compile_jaco().unwrap();
        let step = snn.settings.angle_step(ControllerKind::SnnChip);
        for (joint, delta) in [(0, 0.02), (1, -0.011), (3, 0.006)] {
            let start = plant::arms::JACO_START;
            let mut target = start;
            target[joint] += delta;
            let mut link = embedded(&snn.image).unwrap();
            let rec = run_jaco(ControllerKind::SnnChip, start, target, 5.0, Some(&mut link), Some(&snn)).unwrap();
            let error = (rec.q.last().unwrap()[joint] - target[joint]).abs();
            assert!(error <= step, "joint {joint} by {delta}: {error} rad from the target (one step: {step})");
            let late: u32 = rec.spikes.iter().filter(|s| s.0 > 3000 && rec.is_motor(s.1)).map(|s| s.2).sum();
            assert!(late <= 4, "joint {joint} by {delta}: {late} motor spikes in the last 2 s");
        }
    }
}
