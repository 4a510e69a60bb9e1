//! The movement suite: seeded sets of movements for either arm, split into
//! a tuning set and a disjoint held-out set, run through the same closed
//! loop as `host run`, with metrics that judge a movement and the rest
//! after it, not only the tuning loss's terms.
//!
//! Every movement starts from the arm's start pose, ends inside every
//! joint's range, and is followed by a hold of [`HOLD_S`] at the target. The metrics of one movement are
//! computed on the same window for every controller.

use std::path::Path;

use chip::networks::SplitMix;
use serde::Serialize;

use crate::acceptance::Check;
pub use crate::experiment::Arm;
use crate::experiment::Bench;
use crate::metrics::{distance, smoothness, step_response};
use crate::reference::min_jerk;
use crate::run::{ControllerKind, HostError, Schedule, Trajectory};
use crate::targets::{jaco_ik, reacher_ik, reacher_random_point, unit};

/// Seconds given to the movement itself.
pub const MOVE_S: f64 = 3.0;
/// Seconds at rest after it, over which rest motion is measured.
pub const HOLD_S: f64 = 5.0;
/// The low-pass filter applied to the end-effector path before jerk is
/// measured: a zero-phase Gaussian of this standard deviation, s (about a
/// 16 Hz cut-off). Differentiating a sampled path three times multiplies
/// its sample-to-sample noise by 1/dt³: at a 1 ms plant step the motor
/// spikes' torque impulses alone give jerks of thousands of m/s³ that no
/// arm or observer would call jerky, and which flip sign with the sampling.
/// Human-movement studies filter at 5–20 Hz for the same reason.
pub const JERK_FILTER_SIGMA_S: f64 = 0.010;
/// Single-joint step sizes, rad.
pub const STEP_RANGE_RAD: (f64, f64) = (0.05, 1.5);

/// Which half of the suite.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Split {
    /// Movements a parameter search may use.
    Tune,
    /// Movements no search sees; the numbers to report.
    HeldOut,
}

impl Split {
    /// The seed the split's movements are drawn from.
    pub fn seed(self) -> u64 {
        match self {
            Split::Tune => 0x7u64 << 32 | 1,
            Split::HeldOut => 0x4e1d_u64 << 32 | 2,
        }
    }
}

/// One movement of the suite.
#[derive(Debug, Clone, Serialize)]
pub struct Movement<const N: usize> {
    /// A name that says what it is, e.g. `step j2 -0.73` or `reach 4`.
    pub name: String,
    /// The joint a step moves (None for a reach).
    pub joint: Option<usize>,
    /// The joint target, rad.
    #[serde(with = "crate::run::serde_arrays")]
    pub target: [f64; N],
}

/// Steps per joint and reaches in each split.
#[derive(Debug, Clone, Copy)]
pub struct Size {
    /// Single-joint steps per joint (half of each sign, rounded up positive).
    pub steps_per_joint: usize,
    /// End-effector reaches.
    pub reaches: usize,
}

impl Size {
    /// The suite's default size, the results page's: 4 steps per joint (two
    /// of each sign) and 20 reaches, so that one reach missed is the 5 % the
    /// reach criterion allows.
    pub const DEFAULT: Size = Size { steps_per_joint: 4, reaches: 20 };

    /// A search's default: 2 steps per joint and 6 reaches, because it runs
    /// the split once per candidate (the shipped parameters were searched
    /// on it).
    pub const SEARCH: Size = Size { steps_per_joint: 2, reaches: 6 };

    /// A size within the suite's bounds (at most 20 steps per joint and
    /// 100 reaches, not both none).
    pub fn new(steps_per_joint: usize, reaches: usize) -> Result<Size, String> {
        if steps_per_joint > 20 || reaches > 100 || steps_per_joint + reaches == 0 {
            return Err("--steps-per-joint must be in 0..=20 and --reaches in 0..=100, not both 0".into());
        }
        Ok(Size { steps_per_joint, reaches })
    }
}

/// How far inside a joint's range a step target stays, rad.
const RANGE_MARGIN_RAD: f64 = 0.05;

fn steps<const N: usize>(
    rng: &mut SplitMix,
    arm: &plant::Arm<N>,
    start: [f64; N],
    per_joint: usize,
) -> Vec<Movement<N>> {
    let mut out = Vec::new();
    for j in 0..N {
        for k in 0..per_joint {
            let (lo, hi) = STEP_RANGE_RAD;
            let size = lo + (hi - lo) * (0.5 + 0.5 * unit(rng));
            let mut delta = if k % 2 == 0 { size } else { -size };
            // Targets stay in the joint's range: a step that would leave it
            // goes the other way.
            if let Some((min, max)) = arm.bodies[j].range {
                let fits = |d: f64| (min + RANGE_MARGIN_RAD..=max - RANGE_MARGIN_RAD).contains(&(start[j] + d));
                if !fits(delta) && fits(-delta) {
                    delta = -delta;
                }
            }
            let mut target = start;
            target[j] += delta;
            out.push(Movement { name: format!("step j{} {delta:+.3}", j + 1), joint: Some(j), target });
        }
    }
    out
}

/// Jaco2's movements of `split`.
pub fn jaco_movements(split: Split, size: Size) -> Result<Vec<Movement<6>>, HostError> {
    let start = plant::arms::JACO_START;
    let mut rng = SplitMix(split.seed());
    let arm = plant::arms::jaco2();
    let mut out = steps(&mut rng, &arm, start, size.steps_per_joint);
    for k in 0..size.reaches {
        // A point the arm reaches with every joint within ±0.6 rad of the
        // start pose, solved back through the IK as a user's target would be.
        let pose: [f64; 6] = std::array::from_fn(|j| start[j] + 0.6 * unit(&mut rng));
        let x = arm.ee_pos(&pose.into());
        let target = jaco_ik([x.x, x.y, x.z], start)?;
        out.push(Movement { name: format!("reach {}", k + 1), joint: None, target });
    }
    Ok(out)
}

/// Reacher's movements of `split`.
pub fn reacher_movements(split: Split, size: Size) -> Result<Vec<Movement<2>>, HostError> {
    let mut rng = SplitMix(split.seed());
    let mut out = steps(&mut rng, &plant::arms::reacher(), [0.0, 0.0], size.steps_per_joint);
    for k in 0..size.reaches {
        let target = reacher_ik(reacher_random_point(&mut rng), [0.0, 0.0])?;
        out.push(Movement { name: format!("reach {}", k + 1), joint: None, target });
    }
    Ok(out)
}

/// What one controller did on one movement.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Row {
    /// The movement.
    pub movement: String,
    /// The controller.
    pub controller: String,
    /// The joint targets, rad (`host run --targets` reruns the movement).
    pub target_rad: Vec<f64>,
    /// Step size of the moved joint, rad (a reach: its largest joint change).
    pub amplitude_rad: f64,
    /// End-effector distance from start to goal, m.
    pub distance_m: f64,
    /// Overshoot of the moved joint (a reach: of the end effector's approach), %.
    pub overshoot_pct: f64,
    /// Rise time 10–90 %, s.
    pub rise_s: Option<f64>,
    /// Settling time, 2 % band, s (None: not settled within the movement and hold).
    pub settling_2pct_s: Option<f64>,
    /// Settling time in the paper's 20 % band, s.
    pub settling_20pct_s: Option<f64>,
    /// Final error of the moved joint (a reach: the largest joint error), rad.
    pub final_error_rad: f64,
    /// Final end-effector distance to the goal, m.
    pub final_distance_m: f64,
    /// End-effector distance to the goal when the movement window ends, m.
    pub window_distance_m: f64,
    /// Peak-to-peak motion of the joint that moves most during the hold, rad.
    pub rest_joint_pp_rad: f64,
    /// Peak-to-peak end-effector motion during the hold (largest axis), m.
    pub rest_ee_pp_m: f64,
    /// Peak end-effector speed during the hold, m/s.
    pub rest_peak_speed: f64,
    /// Motor spikes per second during the hold (spiking controllers).
    pub rest_spikes_per_s: Option<f64>,
    /// Peak end-effector speed during the movement, m/s.
    pub peak_speed: f64,
    /// Time of peak speed as a fraction of the shape window.
    pub peak_speed_at: f64,
    /// R² of the speed profile in the shape window against a minimum-jerk
    /// profile of the same distance and duration.
    pub min_jerk_r2: f64,
    /// The shape window, s from the start: from the first to the last
    /// sample of the movement window at or above `SHAPE_THRESHOLD` of the
    /// peak speed (NaN when the end effector does not move).
    pub shape_window_s: [f64; 2],
    /// Peak end-effector jerk of the raw path, m/s³.
    pub peak_jerk_raw: f64,
    /// Peak end-effector jerk after the low-pass filter, m/s³.
    pub peak_jerk: f64,
    /// Integrated squared jerk after the filter, m²/s⁵.
    pub integrated_squared_jerk: f64,
    /// Log dimensionless jerk of the filtered speed profile.
    pub ldlj: f64,
    /// Spectral arc length of the filtered speed profile.
    pub sparc: f64,
    /// The movement time the jerk measures use, s: the 2 % settling time of
    /// the end effector's approach, or the whole movement window.
    pub movement_time_s: f64,
}

impl Row {
    /// Whether the movement is a single-joint step (not a reach).
    pub fn is_step(&self) -> bool {
        self.movement.starts_with("step")
    }
}

/// The Gaussian kernel's reach on each side, samples (4σ; none for σ ≤ 0).
fn half_width(sigma: f64) -> usize {
    if sigma > 0.0 {
        (4.0 * sigma).ceil() as usize
    } else {
        0
    }
}

/// A zero-phase Gaussian low-pass of each coordinate of `x` (σ in samples),
/// the ends padded with their first and last values.
pub fn gaussian_filter(x: &[[f64; 3]], sigma: f64) -> Vec<[f64; 3]> {
    if sigma <= 0.0 || x.is_empty() {
        return x.to_vec();
    }
    let half = half_width(sigma) as isize;
    let kernel: Vec<f64> = (-half..=half).map(|k| (-(k as f64).powi(2) / (2.0 * sigma * sigma)).exp()).collect();
    let norm: f64 = kernel.iter().sum();
    let last = x.len() as isize - 1;
    (0..x.len() as isize)
        .map(|i| {
            let mut acc = [0.0; 3];
            for (k, w) in (-half..=half).zip(&kernel) {
                let p = x[(i + k).clamp(0, last) as usize];
                for d in 0..3 {
                    acc[d] += w * p[d];
                }
            }
            acc.map(|a| a / norm)
        })
        .collect()
}

/// The low-pass of a path that starts from rest: `x` with the kernel's
/// reach of its first position before it, filtered, so that the filter's
/// spread of the start reaches back into the rest before t = 0. Returns the
/// filtered path with its lead and the lead's length: a path filtered
/// without it begins already moving, and measuring it "from rest" puts a
/// false jerk spike at t = 0 on every controller that starts at once.
pub fn low_pass_from_rest(x: &[[f64; 3]], sigma: f64) -> (Vec<[f64; 3]>, usize) {
    let Some(&start) = x.first() else { return (Vec::new(), 0) };
    let lead = half_width(sigma);
    let padded: Vec<[f64; 3]> = std::iter::repeat_n(start, lead).chain(x.iter().copied()).collect();
    (gaussian_filter(&padded, sigma), lead)
}

/// The fraction of its peak speed at which a movement starts and ends for
/// the shape measures, the usual onset/offset threshold of reaching studies.
pub const SHAPE_THRESHOLD: f64 = 0.05;

/// The samples of `speed` from the first to the last at or above
/// `SHAPE_THRESHOLD` of its peak: the movement whose shape is compared with
/// a minimum-jerk bell. A creep towards the goal below the threshold is
/// left to the settling and final-error measures; a corrective
/// sub-movement above it stays in, and lowers the score. None when the
/// path never moves.
pub fn moving_span(speed: &[f64]) -> Option<std::ops::Range<usize>> {
    let peak = speed.iter().copied().fold(0.0, f64::max);
    if peak <= 0.0 || !peak.is_finite() {
        return None;
    }
    let on = speed.iter().position(|&v| v >= SHAPE_THRESHOLD * peak)?;
    let off = speed.iter().rposition(|&v| v >= SHAPE_THRESHOLD * peak)?;
    Some(on..off + 1)
}

/// R² of `speed` (one movement, sampled every `dt` from its onset to its
/// offset at `SHAPE_THRESHOLD`) against the minimum-jerk speed profile with
/// the same onset, offset and distance between them: a bell 30τ²(1−τ)²
/// (its peak 15/8 at τ = ½) crosses the threshold at τ₀ and 1 − τ₀, so
/// the samples are compared with τ ∈ [τ₀, 1 − τ₀] and the bell is scaled to
/// the distance covered there. A perfect bell scores 1.
pub fn min_jerk_r2(speed: &[f64], dt: f64) -> f64 {
    let n = speed.len();
    let dist = speed.iter().sum::<f64>() * dt;
    if n < 3 || dist <= 0.0 {
        return f64::NAN;
    }
    // τ₀(1 − τ₀) = √(threshold · (15/8) / 30).
    let tau0 = 0.5 * (1.0 - (1.0 - 4.0 * (SHAPE_THRESHOLD / 16.0).sqrt()).sqrt());
    let span = 1.0 - 2.0 * tau0;
    let duration = n as f64 * dt / span;
    let amplitude = dist / (min_jerk(1.0 - tau0) - min_jerk(tau0));
    let model = |k: usize| {
        let tau = tau0 + span * (k as f64 + 0.5) / n as f64;
        amplitude / duration * 30.0 * tau * tau * (1.0 - tau).powi(2)
    };
    let mean = dist / (n as f64 * dt);
    let ss_res: f64 = speed.iter().enumerate().map(|(k, v)| (v - model(k)).powi(2)).sum();
    let ss_tot: f64 = speed.iter().map(|v| (v - mean).powi(2)).sum();
    if ss_tot <= 1e-12 * speed.iter().map(|v| v * v).sum::<f64>() {
        return f64::NAN;
    }
    1.0 - ss_res / ss_tot
}

fn pp(values: impl Iterator<Item = f64>) -> f64 {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if hi >= lo {
        hi - lo
    } else {
        0.0
    }
}

/// The metrics of `rec`, a run of `m` from `start` sampled every `dt`.
pub fn row<const N: usize>(
    m: &Movement<N>,
    start: [f64; N],
    controller: &str,
    rec: &Trajectory,
    dt: f64,
    spiking: bool,
) -> Row {
    let hold_from = (MOVE_S / dt).round() as usize;
    let hold = hold_from.min(rec.t.len())..rec.t.len();
    let (joint, amplitude) = match m.joint {
        Some(j) => (j, (m.target[j] - start[j]).abs()),
        None => {
            let j = (0..N).max_by(|&a, &b| (m.target[a] - start[a]).abs().total_cmp(&(m.target[b] - start[b]).abs()));
            let j = j.unwrap_or(0);
            (j, (m.target[j] - start[j]).abs())
        }
    };
    let y: Vec<f64> = rec.q.iter().map(|q| q[joint]).collect();
    let (js, jp) = if m.joint.is_some() {
        (
            step_response(&rec.t, &y, start[joint], m.target[joint], 0.02),
            step_response(&rec.t, &y, start[joint], m.target[joint], 0.2),
        )
    } else {
        let d: Vec<f64> = rec.ee.iter().map(|p| distance(p, &rec.ee_goal)).collect();
        let d0 = d.first().copied().unwrap_or(0.0);
        (step_response(&rec.t, &d, d0, 0.0, 0.02), step_response(&rec.t, &d, d0, 0.0, 0.2))
    };
    let final_error_rad = match (m.joint, rec.q.last()) {
        (Some(j), Some(q)) => (q[j] - m.target[j]).abs(),
        (None, Some(q)) => (0..N).map(|j| (q[j] - m.target[j]).abs()).fold(0.0, f64::max),
        _ => f64::NAN,
    };
    let dist = rec.ee.first().map_or(0.0, |p| distance(p, &rec.ee_goal));
    let d: Vec<f64> = rec.ee.iter().map(|p| distance(p, &rec.ee_goal)).collect();
    let ee_settle = step_response(&rec.t, &d, dist, 0.0, 0.02).settling_time_s;
    let movement_time_s = ee_settle.filter(|&s| s > 0.0 && s <= MOVE_S).unwrap_or(MOVE_S);
    let moving = ((movement_time_s / dt).round() as usize).clamp(2, rec.ee.len().max(2));
    let (with_lead, lead) = low_pass_from_rest(&rec.ee, JERK_FILTER_SIGMA_S / dt);
    let filtered = &with_lead[lead..];
    let speed: Vec<f64> = filtered.windows(2).map(|w| distance(&w[1], &w[0]) / dt).collect();
    let window = &speed[..hold_from.min(speed.len())];
    let (k_peak, peak_speed) = window.iter().enumerate().fold((0, 0.0), |b, (k, &v)| if v > b.1 { (k, v) } else { b });
    let span = moving_span(window);
    let (peak_speed_at, min_jerk_r2, shape_s) = match &span {
        Some(r) => (
            ((k_peak - r.start) as f64 + 0.5) / r.len() as f64,
            min_jerk_r2(&window[r.clone()], dt),
            [r.start as f64 * dt, r.end as f64 * dt],
        ),
        None => (f64::NAN, f64::NAN, [f64::NAN; 2]),
    };
    // Jerk, LDLJ and SPARC over the movement and the filter's lead-in.
    let smooth = smoothness(&with_lead[..lead + moving.min(filtered.len())], dt);
    let raw = smoothness(&rec.ee[..moving.min(rec.ee.len())], dt);
    let rest_speed: Vec<f64> = rec.ee[hold.clone()].windows(2).map(|w| distance(&w[1], &w[0]) / dt).collect();
    let rest_spikes_per_s = spiking.then(|| {
        let from = rec.t.get(hold_from).copied().unwrap_or(f64::INFINITY);
        let n: u64 =
            rec.spikes.iter().filter(|s| s.0 as f64 * 1e-3 > from && rec.is_motor(s.1)).map(|s| s.2 as u64).sum();
        n as f64 / HOLD_S
    });
    Row {
        movement: m.name.clone(),
        controller: controller.to_string(),
        target_rad: m.target.to_vec(),
        amplitude_rad: amplitude,
        distance_m: dist,
        overshoot_pct: js.overshoot_pct,
        rise_s: js.rise_time_s,
        settling_2pct_s: js.settling_time_s,
        settling_20pct_s: jp.settling_time_s,
        final_error_rad,
        final_distance_m: d.last().copied().unwrap_or(f64::NAN),
        window_distance_m: d.get(hold_from.min(d.len().saturating_sub(1))).copied().unwrap_or(f64::NAN),
        rest_joint_pp_rad: (0..N).map(|j| pp(rec.q[hold.clone()].iter().map(|q| q[j]))).fold(0.0, f64::max),
        rest_ee_pp_m: (0..3).map(|a| pp(rec.ee[hold.clone()].iter().map(|p| p[a]))).fold(0.0, f64::max),
        rest_peak_speed: rest_speed.iter().copied().fold(0.0, f64::max),
        rest_spikes_per_s,
        peak_speed,
        peak_speed_at,
        min_jerk_r2,
        shape_window_s: shape_s,
        peak_jerk_raw: raw.peak_jerk,
        peak_jerk: smooth.peak_jerk,
        integrated_squared_jerk: smooth.integrated_squared_jerk,
        ldlj: smooth.ldlj,
        sparc: smooth.sparc,
        movement_time_s,
    }
}

/// Median, 90th percentile and worst of one metric over a split.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Spread {
    /// Median.
    pub median: f64,
    /// 90th percentile in the metric's bad direction (10th where higher is better).
    pub p90: f64,
    /// The worst movement.
    pub worst: f64,
    /// Movements the metric applies to (a settling time that never came counts as worst).
    pub n: usize,
}

/// The median min-jerk R² of `rows` (the acceptance criterion's measure;
/// movements whose shape does not apply are left out).
pub fn median_min_jerk_r2<'a>(rows: impl IntoIterator<Item = &'a Row>) -> f64 {
    spread(&rows.into_iter().map(|r| Some(r.min_jerk_r2)).collect::<Vec<_>>(), true).median
}

/// The spread of the single-joint steps' 2 % settling times among `rows`
/// (a step that never settled counts as worst).
pub fn step_settling<'a>(rows: impl IntoIterator<Item = &'a Row>) -> Spread {
    let times: Vec<Option<f64>> = rows.into_iter().filter(|r| r.is_step()).map(|r| r.settling_2pct_s).collect();
    spread(&times, false)
}

/// Spread of `values`; `higher_is_better` flips which end is bad. `None`
/// entries (never settled) count as infinitely bad; NaN entries (the
/// metric does not apply, e.g. the shape of a movement that does not move
/// the end effector) are left out.
pub fn spread(values: &[Option<f64>], higher_is_better: bool) -> Spread {
    let bad = if higher_is_better { f64::NEG_INFINITY } else { f64::INFINITY };
    let mut v: Vec<f64> = values.iter().filter(|x| !x.is_some_and(f64::is_nan)).map(|x| x.unwrap_or(bad)).collect();
    v.sort_by(f64::total_cmp);
    if higher_is_better {
        v.reverse();
    }
    if v.is_empty() {
        return Spread { median: f64::NAN, p90: f64::NAN, worst: f64::NAN, n: 0 };
    }
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    Spread { median: at(0.5), p90: at(0.9), worst: at(1.0), n: v.len() }
}

/// The suite's output: every row and, per controller, each metric's spread.
#[derive(Debug, Clone, Serialize)]
pub struct SuiteResult {
    /// The arm.
    pub arm: String,
    /// The split.
    pub split: Split,
    /// Its seed.
    pub seed: u64,
    /// What every controller followed towards each target.
    pub reference: crate::reference::Reference,
    /// Seconds of movement, then of hold.
    pub window_s: (f64, f64),
    /// The jerk filter's σ, s.
    pub jerk_filter_sigma_s: f64,
    /// Every (movement, controller).
    pub rows: Vec<Row>,
    /// Per controller: metric name → spread over the movements.
    pub summary: Vec<(String, Vec<(String, Spread)>)>,
    /// Per spiking controller: the acceptance criteria, measured.
    pub acceptance: Vec<(String, Vec<Check>)>,
}

/// The metrics summarised, with whether higher is better.
const SUMMARISED: [(&str, bool); 14] = [
    ("overshoot_pct", false),
    ("rise_s", false),
    ("settling_2pct_s", false),
    ("settling_20pct_s", false),
    ("final_error_rad", false),
    ("final_distance_m", false),
    ("rest_joint_pp_rad", false),
    ("rest_ee_pp_m", false),
    ("rest_spikes_per_s", false),
    ("peak_speed_at", false),
    ("min_jerk_r2", true),
    ("peak_jerk", false),
    ("integrated_squared_jerk", false),
    ("sparc", true),
];

fn field(r: &Row, name: &str) -> Option<f64> {
    match name {
        "overshoot_pct" => Some(r.overshoot_pct),
        "rise_s" => r.rise_s,
        "settling_2pct_s" => r.settling_2pct_s,
        "settling_20pct_s" => r.settling_20pct_s,
        "final_error_rad" => Some(r.final_error_rad),
        "final_distance_m" => Some(r.final_distance_m),
        "rest_joint_pp_rad" => Some(r.rest_joint_pp_rad),
        "rest_ee_pp_m" => Some(r.rest_ee_pp_m),
        "rest_spikes_per_s" => r.rest_spikes_per_s,
        "peak_speed_at" => Some((r.peak_speed_at - 0.5).abs()),
        "min_jerk_r2" => Some(r.min_jerk_r2),
        "peak_jerk" => Some(r.peak_jerk),
        "integrated_squared_jerk" => Some(r.integrated_squared_jerk),
        "sparc" => Some(r.sparc),
        _ => None,
    }
}

/// Summarises `rows` per controller, in `controllers`' order.
pub fn summarise(rows: &[Row], controllers: &[String]) -> Vec<(String, Vec<(String, Spread)>)> {
    controllers
        .iter()
        .map(|c| {
            let mine: Vec<&Row> = rows.iter().filter(|r| &r.controller == c).collect();
            let spreads = SUMMARISED
                .iter()
                .filter(|(name, _)| *name != "rest_spikes_per_s" || mine.iter().any(|r| r.rest_spikes_per_s.is_some()))
                .map(|&(name, up)| {
                    let v: Vec<Option<f64>> = mine.iter().map(|r| field(r, name)).collect();
                    let key = if name == "peak_speed_at" { "peak_speed_at_off_centre" } else { name };
                    (key.to_string(), spread(&v, up))
                })
                .collect();
            (c.clone(), spreads)
        })
        .collect()
}

/// A run shown in the figure, with its title.
type Example = (String, Trajectory);

/// Runs `movements` under each of `controllers` with `run` (the arm's
/// closed loop), side by side on the machine's cores, reporting progress
/// through `note`; the rows come in movement order, controllers in the
/// order given. The figure's examples are the first movement's runs and
/// those of the first reaches, up to twice the controllers.
fn run_all<const N: usize>(
    movements: &[Movement<N>],
    controllers: &[ControllerKind],
    start: [f64; N],
    dt: f64,
    run: &(dyn Fn(ControllerKind, &Schedule<N>, f64) -> Result<Trajectory, HostError> + Sync),
    note: &mut dyn FnMut(&str),
) -> Result<(Vec<Row>, Vec<Example>), HostError> {
    let mut kept = 0;
    let shown: Vec<bool> = (movements.iter().enumerate())
        .map(|(i, m)| {
            let show = i == 0 || m.joint.is_none() && kept < 2;
            kept += usize::from(show);
            show
        })
        .collect();
    let n = controllers.len();
    let job = |k: usize| -> Result<(Row, Option<Trajectory>), HostError> {
        let (m, c) = (&movements[k / n], controllers[k % n]);
        let rec = run(c, &vec![(0.0, m.target)], MOVE_S + HOLD_S)?;
        let spiking = !matches!(c, ControllerKind::Pid | ControllerKind::JointPid);
        Ok((row(m, start, &c.name(), &rec, dt, spiking), shown[k / n].then_some(rec)))
    };
    let mut finished = 0;
    let runs = crate::parallel::map_ordered(movements.len() * n, job, |k| {
        finished += 1;
        let m = &movements[k / n];
        note(&format!("run {finished}/{}: {} · {}", movements.len() * n, controllers[k % n].name(), m.name));
    });
    let (mut rows, mut examples) = (Vec::new(), Vec::new());
    for (k, result) in runs.into_iter().enumerate() {
        let (row, rec) = result?;
        if let Some(rec) = rec {
            examples.push((format!("{} · {}", row.controller, movements[k / n].name), rec));
        }
        rows.push(row);
    }
    Ok((rows, examples))
}

/// The controllers a suite compares by default, baselines first.
pub const CONTROLLERS: [ControllerKind; 4] = [
    ControllerKind::JointPid,
    ControllerKind::Pid,
    ControllerKind::SnnCpu(crate::snn_cpu::Ablation { psi: false, facilitation: false }),
    ControllerKind::SnnChip,
];

/// The rows (and the figure's example runs) of `arm`'s `split` of `size`
/// under `controllers`, through the arm's closed loop in `bench`.
pub(crate) fn run_split(
    bench: &Bench,
    arm: Arm,
    split: Split,
    size: Size,
    controllers: &[ControllerKind],
    note: &mut dyn FnMut(&str),
) -> Result<(Vec<Row>, Vec<Example>), HostError> {
    match arm {
        Arm::Jaco => {
            let run = |c, s: &Schedule<6>, secs| bench.jaco(c, s, secs);
            let start = plant::arms::JACO_START;
            run_all(&jaco_movements(split, size)?, controllers, start, bench.jaco_dt(), &run, note)
        }
        Arm::Reacher => {
            let run = |c, s: &Schedule<2>, secs| bench.reacher(c, s, secs);
            run_all(&reacher_movements(split, size)?, controllers, [0.0, 0.0], bench.reacher_dt(), &run, note)
        }
    }
}

/// Runs the suite of `arm`'s `split` under `controllers` and writes
/// OUT/suite.json and OUT/speed_profiles.png.
pub fn run(
    bench: &Bench,
    arm: Arm,
    split: Split,
    size: Size,
    controllers: &[ControllerKind],
    out: &Path,
    note: &mut dyn FnMut(&str),
) -> Result<SuiteResult, HostError> {
    let (rows, examples) = run_split(bench, arm, split, size, controllers, note)?;
    let settings = bench.ctl.arm(arm).snn;
    let names: Vec<String> = controllers.iter().map(|c| c.name()).collect();
    // Each row's controller is one of those run, so its step is found by name.
    let angle_step_rad = |c: &str| {
        let kind = controllers.iter().copied().find(|k| k.name() == c);
        kind.map_or(settings.angle_step_rad, |k| settings.angle_step(k))
    };
    let result = SuiteResult {
        arm: arm.name().into(),
        split,
        seed: split.seed(),
        reference: bench.reference(),
        window_s: (MOVE_S, HOLD_S),
        jerk_filter_sigma_s: JERK_FILTER_SIGMA_S,
        summary: summarise(&rows, &names),
        acceptance: crate::acceptance::held_out(&rows, &angle_step_rad),
        rows,
    };
    std::fs::create_dir_all(out).map_err(crate::run::io_err(out))?;
    let path = out.join("suite.json");
    let text = serde_json::to_string_pretty(&result).map_err(|e| HostError::Target(e.to_string()))?;
    std::fs::write(&path, text + "\n").map_err(crate::run::io_err(&path))?;
    speed_figure(&out.join("speed_profiles.png"), &examples)?;
    Ok(result)
}

/// The summary as a table: one block per controller, one line per metric.
pub fn print_summary(out: &mut dyn std::io::Write, r: &SuiteResult) -> std::io::Result<()> {
    let n = r.rows.iter().map(|x| &x.movement).collect::<std::collections::BTreeSet<_>>().len();
    writeln!(
        out,
        "{} {:?} split (seed {:#x}): {n} movements toward a {} reference, {} s + {} s hold; jerk after a {} ms Gaussian",
        r.arm,
        r.split,
        r.seed,
        r.reference,
        r.window_s.0,
        r.window_s.1,
        r.jerk_filter_sigma_s * 1e3
    )?;
    for (controller, spreads) in &r.summary {
        writeln!(out, "\n{controller}")?;
        writeln!(out, "  {:<26} {:>12} {:>12} {:>12}", "metric", "median", "p90", "worst")?;
        for (name, s) in spreads {
            let f = |v: f64| match v {
                v if v.is_finite() => format!("{v:.4}"),
                v if v.is_nan() => "n/a".into(),
                _ => "never".into(),
            };
            writeln!(out, "  {:<26} {:>12} {:>12} {:>12}", name, f(s.median), f(s.p90), f(s.worst))?;
        }
    }
    for (controller, checks) in &r.acceptance {
        writeln!(out, "\n{controller}: acceptance")?;
        for c in checks {
            writeln!(out, "  {} {}: {} ({})", c.verdict(), c.name, c.value, c.bound)?;
        }
    }
    Ok(())
}

/// End-effector speed over time of the example runs, one panel per run.
fn speed_figure(path: &Path, runs: &[Example]) -> Result<(), HostError> {
    let panels: Vec<crate::plots::Panel> = runs
        .iter()
        .map(|(title, rec)| {
            let dt = if rec.t.len() > 1 { rec.t[1] - rec.t[0] } else { 1e-3 };
            let (f, lead) = low_pass_from_rest(&rec.ee, JERK_FILTER_SIGMA_S / dt);
            let points = f[lead..].windows(2).zip(&rec.t).map(|(w, &t)| (t, distance(&w[1], &w[0]) / dt)).collect();
            crate::plots::Panel {
                title: title.clone(),
                x: "t (s)".into(),
                y: "speed (m/s)".into(),
                lines: vec![crate::plots::Line { label: String::new(), points }],
                marks: Vec::new(),
                bands: Vec::new(),
            }
        })
        .collect();
    crate::plots::panels(path, &panels, 900, 180)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SIZE: Size = Size { steps_per_joint: 2, reaches: 4 };

    #[test]
    fn splits_are_seeded_and_disjoint() {
        let a = jaco_movements(Split::Tune, SIZE).unwrap();
        let b = jaco_movements(Split::HeldOut, SIZE).unwrap();
        assert_eq!(a.len(), 6 * 2 + 4);
        let again = jaco_movements(Split::Tune, SIZE).unwrap();
        assert!(a.iter().zip(&again).all(|(x, y)| x.target == y.target), "same seed, same movements");
        for x in &a {
            assert!(b.iter().all(|y| x.target != y.target), "{} is in both splits", x.name);
        }
        for m in a.iter().chain(&b).filter(|m| m.joint.is_some()) {
            let j = m.joint.unwrap();
            let d = (m.target[j] - plant::arms::JACO_START[j]).abs();
            assert!((STEP_RANGE_RAD.0..=STEP_RANGE_RAD.1).contains(&d), "{}: {d}", m.name);
            if let Some((lo, hi)) = plant::arms::jaco2().bodies[j].range {
                assert!(m.target[j] > lo && m.target[j] < hi, "{} leaves the joint's range", m.name);
            }
        }
        let r = reacher_movements(Split::HeldOut, SIZE).unwrap();
        assert_eq!(r.len(), 2 * 2 + 4);
    }

    #[test]
    fn the_filter_keeps_lines_and_smooths_steps() {
        let line: Vec<[f64; 3]> = (0..100).map(|k| [k as f64 * 0.01, 0.0, 1.0]).collect();
        let f = gaussian_filter(&line, 3.0);
        // Away from the padded ends a line is unchanged.
        for k in 20..80 {
            assert!((f[k][0] - line[k][0]).abs() < 1e-12 && (f[k][2] - 1.0).abs() < 1e-12);
        }
        let step: Vec<[f64; 3]> = (0..100).map(|k| [if k < 50 { 0.0 } else { 1.0 }, 0.0, 0.0]).collect();
        let g = gaussian_filter(&step, 3.0);
        assert!(g[49][0] > 0.0 && g[49][0] < 0.5 && g[50][0] > 0.5 && g[50][0] < 1.0);
    }

    #[test]
    fn the_filter_lowers_the_jerk_of_a_path_that_starts_at_once() {
        // Constant acceleration from rest at t = 0: sampled, the step into
        // it takes two samples of a/(2 dt) of raw jerk; after the filter the
        // jerk is the Gaussian's peak, a/(σ√(2π)).
        let (dt, a, sigma) = (1e-3, 2.0, 10.0);
        let x: Vec<[f64; 3]> = (0..500).map(|k| [0.5 * a * (k as f64 * dt).powi(2), 0.0, 0.0]).collect();
        let raw = crate::metrics::smoothness(&x, dt).peak_jerk;
        assert!((raw - a / (2.0 * dt)).abs() < 1e-6 * raw, "{raw}");
        let (f, lead) = low_pass_from_rest(&x, sigma);
        assert_eq!(lead, 40);
        let filtered = crate::metrics::smoothness(&f[..lead + 300], dt).peak_jerk;
        let expected = a / (sigma * dt * (2.0 * std::f64::consts::PI).sqrt());
        assert!((filtered - expected).abs() < 0.02 * expected, "{filtered} vs {expected}");
        // Without the lead the filtered path starts already moving.
        let no_lead = crate::metrics::smoothness(&gaussian_filter(&x, sigma)[..300], dt).peak_jerk;
        assert!(no_lead > 2.0 * expected, "{no_lead}");
    }

    #[test]
    fn rest_spikes_count_motor_units_only() {
        // A hold with one motor spike and many proprioceptor spikes (and
        // motor spikes before it): only the one is rest activity.
        let dt = 0.01;
        let n = ((MOVE_S + HOLD_S) / dt) as usize + 1;
        let rec = Trajectory {
            t: (0..n).map(|k| k as f64 * dt).collect(),
            q: vec![vec![0.0, 0.0]; n],
            ee: vec![[0.1, 0.0, 0.0]; n],
            spikes: vec![(4000, 0, 1), (4000, 1, 7), (4500, 1, 9), (100, 0, 3)],
            probes: vec!["j1.e".into(), "j1.eppc_pos".into()],
            motor_probes: vec![0],
            ..Trajectory::default()
        };
        let m = Movement { name: "step j1 +0.1".into(), joint: Some(0), target: [0.1, 0.0] };
        let r = row(&m, [0.0, 0.0], "snn-chip", &rec, dt, true);
        assert_eq!(r.rest_spikes_per_s, Some(1.0 / HOLD_S));
    }

    #[test]
    fn a_minimum_jerk_profile_scores_one() {
        let (dt, n) = (1e-3, 800);
        let bell: Vec<f64> = (0..n)
            .map(|k| {
                let tau = (k as f64 + 0.5) / n as f64;
                30.0 * tau * tau * (1.0 - tau).powi(2)
            })
            .collect();
        let r = moving_span(&bell).unwrap();
        let r2 = min_jerk_r2(&bell[r], dt);
        assert!((r2 - 1.0).abs() < 1e-3, "{r2}");
        assert!(min_jerk_r2(&[0.4; 800], dt).is_nan(), "no variance: the score does not apply");
        let plateau: Vec<f64> = (0..n).map(|k| if (100..700).contains(&k) { 0.5 } else { 0.1 }).collect();
        assert!(min_jerk_r2(&plateau, dt) < 0.5, "a plateau is not a bell");
    }

    #[test]
    fn the_shape_window_leaves_out_rest_and_a_slow_creep_but_keeps_a_correction() {
        let bell = |k: usize, n: usize| {
            let tau = (k as f64 + 0.5) / n as f64;
            30.0 * tau * tau * (1.0 - tau).powi(2)
        };
        let mut speed = vec![0.0; 50];
        speed.extend((0..400).map(|k| bell(k, 400)));
        speed.extend(vec![0.02; 300]); // creeping at 1 % of the peak
        let r = moving_span(&speed).unwrap();
        assert!(r.start > 50 && r.start < 80 && r.end > 420 && r.end < 450, "{r:?}");
        let r2 = min_jerk_r2(&speed[r], 1e-3);
        assert!(r2 > 0.99, "{r2}");
        speed.extend((0..100).map(|k| 0.5 * bell(k, 100))); // a second sub-movement
        let r = moving_span(&speed).unwrap();
        assert!(r.end > 800);
        assert!(min_jerk_r2(&speed[r], 1e-3) < 0.5);
        assert_eq!(moving_span(&[0.0; 10]), None);
    }

    #[test]
    fn a_feedback_loop_on_a_step_is_no_bell() {
        // A continuous second-order loop, ẍ = ω²(1 − x) − 2ζωẋ, on a unit
        // step: its speed peaks early and tails off, so even without spikes
        // or corrections it scores far below a bell (−0.37 at ζ = 1, 0.19
        // at ζ = 0.7). The spiking controllers' steps are driven the same way.
        let dt = 1e-3;
        let score = |zeta: f64| {
            let (w, mut x, mut xd) = (8.0, 0.0f64, 0.0f64);
            let speed: Vec<f64> = (0..8000)
                .map(|_| {
                    xd += (w * w * (1.0 - x) - 2.0 * zeta * w * xd) * dt;
                    x += xd * dt;
                    xd.abs()
                })
                .collect();
            let r = moving_span(&speed).unwrap();
            min_jerk_r2(&speed[r], dt)
        };
        let (critical, under) = (score(1.0), score(0.7));
        assert!(critical < -0.3 && critical > -0.45, "{critical}");
        assert!(under > 0.1 && under < 0.3, "{under}");
    }

    #[test]
    fn spreads_count_unsettled_runs_as_worst() {
        let s = spread(&[Some(1.0), Some(2.0), None, Some(f64::NAN)], false);
        assert_eq!((s.median, s.worst, s.n), (2.0, f64::INFINITY, 3));
        let r2 = spread(&[Some(0.9), Some(0.5), Some(0.99)], true);
        assert_eq!((r2.median, r2.worst), (0.9, 0.5));
    }
}
