//! The paper's experiments (its Results section), each a fixed movement run
//! through the same closed loop as `host run`; `host experiment paper` runs
//! them all and writes results.json, the figures and docs/results.md.

use serde::Serialize;

use crate::config::{ArmTuning, Controllers};
use crate::metrics::distance;
use crate::run::{
    embedded, jaco_setup, metrics, reacher_actuation, reacher_setup, run_schedule, ArmSetup, ControllerKind, HostError,
    Metrics, Schedule, SnnController, Trajectory,
};
use crate::snn_cpu::Ablation;

/// Table I's step: Jaco's joint 1 from its start pose by this much, rad.
pub const TABLE1_STEP_RAD: f64 = 0.5;
/// Table I's run length, s.
pub const TABLE1_SECONDS: f64 = 3.0;
/// Experiment 5's three workspace points (Jaco), m; experiment 2 is the
/// movement from the start pose to the first of them.
pub const JACO_POINTS: [[f64; 3]; 3] = [[0.30, 0.30, 0.55], [0.10, 0.45, 0.50], [0.25, 0.40, 0.65]];
/// Seconds between experiment 5's targets (and experiment 2's length).
pub const JACO_INTERVAL_S: f64 = 3.0;
/// Experiment 3's end-effector target (Reacher, from q = 0), m.
pub const REACHER_TARGET: [f64; 3] = [0.15, 0.10, 0.01];
/// Experiment 3's run length, s.
pub const REACHER_SECONDS: f64 = 4.0;
/// Experiment 4: this many seeded random Reacher targets, one per interval.
pub const HUMAN_TARGETS: usize = 8;
/// Experiment 4's interval, s: the movement suite's window, as long as
/// the CPU network's reaches take with their GO signal.
pub const HUMAN_INTERVAL_S: f64 = 3.0;
/// Experiment 4's seed.
pub const HUMAN_SEED: u64 = 1;

/// The paper's Table I: (controller, overshoot %, rise ms, settling ms).
pub const PAPER_TABLE1: [(&str, f64, f64, f64); 3] =
    [("PID", 0.0, 1136.9, 945.5), ("SNN (CPU)", 0.0, 724.3, 723.8), ("SNN (Loihi)", 1.7, 804.0, 881.0)];
/// The paper's peak-jerk reduction of the SNN against PID, %.
pub const PAPER_JERK_REDUCTION_PCT: f64 = 19.0;

/// Which arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arm {
    /// Kinova Jaco2, 6 joints.
    Jaco,
    /// The 2-link Reacher.
    Reacher,
}

impl Arm {
    /// Both arms.
    pub const ALL: [Arm; 2] = [Arm::Jaco, Arm::Reacher];

    /// Its name, as in the controllers file and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Arm::Jaco => "jaco",
            Arm::Reacher => "reacher",
        }
    }
}

/// Both arms' controllers, compiled once.
#[derive(Clone)]
pub struct Bench {
    /// The parameters in use.
    pub ctl: Controllers,
    jaco: ArmSetup<6>,
    reacher: ArmSetup<2>,
    jaco_snn: SnnController,
    reacher_snn: SnnController,
}

impl Bench {
    /// Compiles the shipped netlists and sets the arms up with `ctl`.
    pub fn new(ctl: Controllers) -> Result<Self, HostError> {
        let (jaco, reacher) = shipped_networks()?;
        Self::from_networks(ctl, &jaco, &reacher)
    }

    /// Compiles the given controller networks and sets the arms up with `ctl`.
    pub fn from_networks(
        ctl: Controllers,
        jaco: &compiler::netlist::Network,
        reacher: &compiler::netlist::Network,
    ) -> Result<Self, HostError> {
        let jaco_snn = SnnController::new(compiler::compile(jaco)?, ctl.jaco.snn);
        let reacher_snn = SnnController::new(compiler::compile(reacher)?, ctl.reacher.snn);
        let mut jaco_arm = jaco_setup();
        jaco_arm.tuning = ArmTuning { snn: jaco_snn.settings, ..ctl.jaco };
        let mut reacher_arm = reacher_setup(reacher_actuation(&ctl.reacher.snn)?);
        reacher_arm.tuning = ArmTuning { snn: reacher_snn.settings, ..ctl.reacher };
        Ok(Bench { ctl, jaco: jaco_arm, reacher: reacher_arm, jaco_snn, reacher_snn })
    }

    /// The same bench with every controller following `reference`.
    pub fn with_reference(mut self, reference: crate::reference::Reference) -> Self {
        self.jaco.reference = reference;
        self.reacher.reference = reference;
        self
    }

    /// The same bench with `arm`'s GO signal off on both networks.
    pub fn without_go(mut self, arm: Arm) -> Self {
        let settings = match arm {
            Arm::Jaco => [&mut self.ctl.jaco.snn, &mut self.jaco.tuning.snn, &mut self.jaco_snn.settings],
            Arm::Reacher => [&mut self.ctl.reacher.snn, &mut self.reacher.tuning.snn, &mut self.reacher_snn.settings],
        };
        for s in settings {
            s.go_ms = Some(0.0);
            s.chip_go_ms = Some(0.0);
        }
        self
    }

    /// What the controllers follow towards each target.
    pub fn reference(&self) -> crate::reference::Reference {
        self.jaco.reference
    }

    /// One Jaco run (snn-chip through a fresh embedded link).
    pub fn jaco(&self, kind: ControllerKind, schedule: &Schedule<6>, seconds: f64) -> Result<Trajectory, HostError> {
        drive(&self.jaco, &self.jaco_snn, kind, plant::arms::JACO_START, schedule, seconds)
    }

    /// One Reacher run from q = 0.
    pub fn reacher(&self, kind: ControllerKind, schedule: &Schedule<2>, seconds: f64) -> Result<Trajectory, HostError> {
        drive(&self.reacher, &self.reacher_snn, kind, [0.0, 0.0], schedule, seconds)
    }

    /// The metrics of a Jaco run.
    pub fn jaco_metrics(&self, rec: &Trajectory) -> Metrics {
        metrics(rec, self.jaco.arm.timestep)
    }

    /// The metrics of a Reacher run.
    pub fn reacher_metrics(&self, rec: &Trajectory) -> Metrics {
        metrics(rec, self.reacher.arm.timestep)
    }

    /// Jaco's plant step, s.
    pub fn jaco_dt(&self) -> f64 {
        self.jaco.arm.timestep
    }

    /// Reacher's plant step, s.
    pub fn reacher_dt(&self) -> f64 {
        self.reacher.arm.timestep
    }

    /// The compiled Jaco controller's resources.
    pub fn jaco_resources(&self) -> compiler::report::ResourceReport {
        compiler::report::report(&self.jaco_snn.image)
    }
}

/// The shipped Jaco and Reacher networks, resolved but not compiled.
pub fn shipped_networks() -> Result<(compiler::netlist::Network, compiler::netlist::Network), HostError> {
    Ok((compiler::shipped::load("jaco")?, compiler::shipped::load("reacher")?))
}

fn drive<const N: usize>(
    setup: &ArmSetup<N>,
    snn: &SnnController,
    kind: ControllerKind,
    start: [f64; N],
    schedule: &Schedule<N>,
    seconds: f64,
) -> Result<Trajectory, HostError> {
    match kind {
        ControllerKind::SnnChip => {
            let mut link = embedded(&snn.image)?;
            run_schedule(setup, kind, start, schedule, seconds, Some(&mut link), Some(snn), &mut |_| {})
        }
        _ => run_schedule(setup, kind, start, schedule, seconds, None, Some(snn), &mut |_| {}),
    }
}

/// One row of Table I.
#[derive(Debug, Clone, Serialize)]
pub struct StepRow {
    /// Our controller.
    pub controller: String,
    /// Which it is.
    #[serde(skip)]
    pub kind: ControllerKind,
    /// The paper's row it stands beside.
    pub paper_row: String,
    /// Overshoot, %.
    pub overshoot_pct: f64,
    /// Rise time 10–90 %, ms.
    pub rise_ms: Option<f64>,
    /// Settling time in the paper's band (error below 20 % of the step), ms.
    pub settling_20pct_ms: Option<f64>,
    /// Settling time in the standard 2 % band, ms.
    pub settling_2pct_ms: Option<f64>,
    /// The paper's (overshoot %, rise ms, settling ms).
    pub paper: (f64, f64, f64),
}

/// Smoothness of one run's end-effector movement.
#[derive(Debug, Clone, Serialize)]
pub struct SmoothRow {
    /// The controller.
    pub controller: String,
    /// Peak end-effector jerk, m/s³.
    pub peak_jerk: f64,
    /// Integrated squared jerk, m²/s⁵.
    pub integrated_squared_jerk: f64,
    /// Log dimensionless jerk.
    pub ldlj: f64,
    /// Spectral arc length.
    pub sparc: f64,
    /// Peak end-effector speed, m/s.
    pub peak_speed: f64,
    /// Distance to the goal at the end, m.
    pub final_distance_m: f64,
}

fn smooth_row(controller: String, rec: &Trajectory, m: &Metrics, dt: f64) -> SmoothRow {
    let speed = rec.ee.windows(2).map(|w| distance(&w[1], &w[0]) / dt).fold(0.0, f64::max);
    SmoothRow {
        controller,
        peak_jerk: m.end_effector.peak_jerk,
        integrated_squared_jerk: m.end_effector.integrated_squared_jerk,
        ldlj: m.end_effector.ldlj,
        sparc: m.end_effector.sparc,
        peak_speed: speed,
        final_distance_m: rec.ee.last().map_or(0.0, |p| distance(p, &rec.ee_goal)),
    }
}

/// Whether Table I's row for `controller` is a step response the paper's
/// rise and settling apply to: not for a spiking network with a GO signal
/// on Jaco (ours), under which the step is a gently started, bell-shaped
/// movement instead.
pub fn table1_is_a_step_response(ctl: &Controllers, controller: ControllerKind) -> bool {
    !matches!(controller, ControllerKind::SnnCpu(_) | ControllerKind::SnnChip) || ctl.jaco.snn.go_ms(controller) <= 0.0
}

/// Experiment 1: Table I's joint-1 step under pid-joint, snn-cpu and snn-chip.
pub fn table1(b: &Bench) -> Result<Vec<(StepRow, Trajectory)>, HostError> {
    let mut target = plant::arms::JACO_START;
    target[0] += TABLE1_STEP_RAD;
    let rows =
        [(ControllerKind::JointPid, 0), (ControllerKind::SnnCpu(Ablation::default()), 1), (ControllerKind::SnnChip, 2)];
    rows.iter()
        .map(|&(kind, paper)| {
            let rec = b.jaco(kind, &vec![(0.0, target)], TABLE1_SECONDS)?;
            let m = b.jaco_metrics(&rec);
            let ms = |s: Option<f64>| s.map(|s| (s * 1000.0).round());
            let (name, os, rise, settle) = PAPER_TABLE1[paper];
            let joint1 = |v: &[Option<crate::metrics::StepResponse>]| {
                v[0].clone().ok_or_else(|| HostError::Target("Table I's target does not move joint 1".into()))
            };
            let (j, band) = (joint1(&m.joints)?, joint1(&m.joints_paper_band)?);
            let row = StepRow {
                controller: kind.name(),
                kind,
                paper_row: name.into(),
                overshoot_pct: j.overshoot_pct,
                rise_ms: ms(j.rise_time_s),
                settling_20pct_ms: ms(band.settling_time_s),
                settling_2pct_ms: ms(j.settling_time_s),
                paper: (os, rise, settle),
            };
            Ok((row, rec))
        })
        .collect()
}

/// Experiment 2: the movement from the start pose to the first of
/// [`JACO_POINTS`], under the OSC (pid) and both spiking controllers.
pub fn smoothness(b: &Bench) -> Result<Vec<(SmoothRow, Trajectory)>, HostError> {
    let schedule = crate::targets::through_ik(
        &JACO_POINTS[..1],
        JACO_INTERVAL_S,
        plant::arms::JACO_START,
        crate::targets::jaco_ik,
    )?;
    [ControllerKind::Pid, ControllerKind::SnnCpu(Ablation::default()), ControllerKind::SnnChip]
        .iter()
        .map(|&kind| {
            let rec = b.jaco(kind, &schedule, JACO_INTERVAL_S)?;
            let m = b.jaco_metrics(&rec);
            Ok((smooth_row(kind.name(), &rec, &m, 1e-3), rec))
        })
        .collect()
}

/// Experiment 3: Reacher's movement to [`REACHER_TARGET`] under the CPU
/// network, full, without PSI, and without PSI and facilitation.
pub fn ablation(b: &Bench) -> Result<Vec<(SmoothRow, Trajectory)>, HostError> {
    let schedule = vec![(0.0, crate::targets::reacher_ik(REACHER_TARGET, [0.0, 0.0])?)];
    [Ablation::default(), Ablation { psi: true, facilitation: false }, Ablation { psi: true, facilitation: true }]
        .iter()
        .map(|&a| {
            let kind = ControllerKind::SnnCpu(a);
            let rec = b.reacher(kind, &schedule, REACHER_SECONDS)?;
            let m = b.reacher_metrics(&rec);
            Ok((smooth_row(kind.name(), &rec, &m, b.reacher.arm.timestep), rec))
        })
        .collect()
}

/// Experiment 4's targets: seeded random Reacher points.
pub fn human_points() -> Vec<[f64; 3]> {
    crate::targets::random_points(HUMAN_TARGETS, HUMAN_SEED, crate::targets::reacher_random_point)
}

/// Experiment 4: the random Reacher targets, one every interval, under the
/// CPU network; returns the run and each target's distance at the end of its interval.
pub fn human(b: &Bench) -> Result<(Vec<f64>, Trajectory), HostError> {
    let points = human_points();
    let schedule = crate::targets::through_ik(&points, HUMAN_INTERVAL_S, [0.0, 0.0], crate::targets::reacher_ik)?;
    let secs = HUMAN_INTERVAL_S * points.len() as f64;
    let rec = b.reacher(ControllerKind::SnnCpu(Ablation::default()), &schedule, secs)?;
    Ok((
        distances_at_interval_ends(&rec, &schedule, b.reacher.arm.timestep, |q| b.reacher.arm.ee_pos(&(*q).into())),
        rec,
    ))
}

/// Experiment 5: Jaco through [`JACO_POINTS`] under snn-chip; returns the
/// run and each point's distance at the end of its interval.
pub fn multipoint(b: &Bench) -> Result<(Vec<f64>, Trajectory), HostError> {
    let schedule =
        crate::targets::through_ik(&JACO_POINTS, JACO_INTERVAL_S, plant::arms::JACO_START, crate::targets::jaco_ik)?;
    let rec = b.jaco(ControllerKind::SnnChip, &schedule, JACO_INTERVAL_S * JACO_POINTS.len() as f64)?;
    Ok((distances_at_interval_ends(&rec, &schedule, b.jaco.arm.timestep, |q| b.jaco.arm.ee_pos(&(*q).into())), rec))
}

fn distances_at_interval_ends<const N: usize>(
    rec: &Trajectory,
    schedule: &Schedule<N>,
    dt: f64,
    ee: impl Fn(&[f64; N]) -> nalgebra::Vector3<f64>,
) -> Vec<f64> {
    schedule
        .iter()
        .enumerate()
        .map(|(k, (_, q))| {
            let end =
                schedule.get(k + 1).map_or(rec.t.len() - 1, |(t, _)| ((t / dt).round() as usize).saturating_sub(1));
            let goal = ee(q);
            distance(&rec.ee[end.min(rec.ee.len() - 1)], &[goal.x, goal.y, goal.z])
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table1_timing_applies_to_a_step_response_only() {
        let b = Bench::new(crate::config::shipped()).unwrap();
        let (cpu, chip) = (ControllerKind::SnnCpu(Ablation::default()), ControllerKind::SnnChip);
        let applies = |ctl: &Controllers, kind| table1_is_a_step_response(ctl, kind);
        assert!(applies(&b.ctl, ControllerKind::JointPid));
        assert!(!applies(&b.ctl, cpu) && !applies(&b.ctl, chip), "the shipped Jaco networks have a GO signal");
        let off = b.without_go(Arm::Jaco);
        assert!(applies(&off.ctl, cpu) && applies(&off.ctl, chip));
    }

    #[test]
    fn without_go_switches_one_arms_go_signal_off_everywhere_the_runs_read_it() {
        let bench = Bench::new(crate::config::shipped()).unwrap();
        let off = bench.clone().without_go(Arm::Reacher);
        for kind in [ControllerKind::SnnCpu(Default::default()), ControllerKind::SnnChip] {
            assert!(bench.reacher_snn.settings.go_ms(kind) > 0.0, "the shipped Reacher networks have one");
            for s in [off.ctl.reacher.snn, off.reacher.tuning.snn, off.reacher_snn.settings] {
                assert_eq!(s.go_ms(kind), 0.0);
            }
        }
        assert_eq!(off.ctl.jaco, bench.ctl.jaco, "the other arm is untouched");
        assert_eq!(off.reacher_snn.settings.angle_step_rad, bench.reacher_snn.settings.angle_step_rad);
    }
}
