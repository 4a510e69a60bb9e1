//! `host experiment tune`: a seeded random search of one arm's controller
//! parameters against the paper's acceptance criteria. Each candidate runs
//! the real experiments ([`crate::experiment`]); the search keeps the best
//! candidate and perturbs it (a (1+1) evolution strategy on log-scaled
//! parameters), so the same seed always gives the same answer. For Jaco it
//! also searches the chip network's weights and decays (compiling each
//! candidate), which live in compiler/netlists/one_joint.toml.

use chip::networks::SplitMix;
use compiler::netlist::{Dynamics, Network, Node, Weight};

use crate::config::Controllers;
use crate::experiment::{self as ex, Bench};
use crate::run::{ControllerKind, HostError};
use crate::suite;
use crate::targets::unit;

/// Which arm's parameters to search: Jaco's joint baseline gains, host
/// side and CPU network, or Reacher's angle step (behind its calibration)
/// and CPU network.
pub use crate::experiment::Arm;

/// What one chip-network parameter sets, on every joint controller's copy
/// of one_joint.toml (names are matched within one instance).
enum Target {
    /// The voltage time constant (ms) of these populations.
    TauV(&'static [&'static str]),
    /// The weight magnitude of these (from, to) connections (signs kept).
    Weight(&'static [(&'static str, &'static str)]),
}

/// The chip network's searched parameters, in one_joint.toml's terms.
const NETLIST: [(&str, Target); 8] = [
    ("tau_v_ms of eppc_pos, eppc_neg", Target::TauV(&["eppc_pos", "eppc_neg"])),
    ("tau_v_ms of dppc_pos, dppc_neg", Target::TauV(&["dppc_pos", "dppc_neg"])),
    ("tau_v_ms of fac_e_leaf, fac_f_leaf", Target::TauV(&["fac_e_leaf", "fac_f_leaf"])),
    (
        "weight eppc_neg → fac_e_leaf, eppc_pos → fac_f_leaf",
        Target::Weight(&[("eppc_neg", "fac_e_leaf"), ("eppc_pos", "fac_f_leaf")]),
    ),
    ("weight fac_e_root → e, fac_f_root → f", Target::Weight(&[("fac_e_root", "e"), ("fac_f_root", "f")])),
    ("weight dppc_neg → e, dppc_pos → f", Target::Weight(&[("dppc_neg", "e"), ("dppc_pos", "f")])),
    ("|weight| e → f, f → e (inhibitory)", Target::Weight(&[("e", "f"), ("f", "e")])),
    ("weight eppc_neg → e_fine, eppc_pos → f_fine", Target::Weight(&[("eppc_neg", "e_fine"), ("eppc_pos", "f_fine")])),
];

/// (instance prefix, local name) of a full population name.
fn split(name: &str) -> (&str, &str) {
    name.rsplit_once('.').unwrap_or(("", name))
}

/// The chip-network parameters of `net` (the first joint's values).
pub fn read_netlist(net: &Network) -> [f64; NETLIST.len()] {
    std::array::from_fn(|k| {
        let found = match &NETLIST[k].1 {
            Target::TauV(names) => net.populations.iter().find_map(|p| match &p.dynamics {
                Dynamics::Float(d) if names.contains(&split(&p.name).1) => Some(-net.dt_ms / d.d_v.ln()),
                _ => None,
            }),
            Target::Weight(pairs) => net.connections.iter().find_map(|c| match (c.from, c.pattern_weight()) {
                (Node::Population(from), Some(Weight::Float(w))) if same_pair(net, from, c.to, pairs) => Some(w.abs()),
                _ => None,
            }),
        };
        found.expect("the shipped netlist has every searched parameter")
    })
}

fn same_pair(net: &Network, from: usize, to: usize, pairs: &[(&str, &str)]) -> bool {
    let ((pf, f), (pt, t)) = (split(&net.populations[from].name), split(&net.populations[to].name));
    pf == pt && pairs.iter().any(|&(a, b)| a == f && b == t)
}

/// `net` with the chip-network parameters `values` set on every joint.
pub fn apply_netlist(net: &Network, values: &[f64; NETLIST.len()]) -> Network {
    let mut net = net.clone();
    for ((_, target), &v) in NETLIST.iter().zip(values) {
        match target {
            Target::TauV(names) => {
                for p in &mut net.populations {
                    if let Dynamics::Float(d) = &mut p.dynamics {
                        if names.contains(&split(&p.name).1) {
                            d.d_v = (-net.dt_ms / v).exp();
                        }
                    }
                }
            }
            Target::Weight(pairs) => {
                for k in 0..net.connections.len() {
                    let c = &net.connections[k];
                    if let (Node::Population(from), Some(Weight::Float(w))) = (c.from, c.pattern_weight()) {
                        if same_pair(&net, from, c.to, pairs) {
                            net.connections[k].set_pattern_weight(Weight::Float(v.copysign(w)));
                        }
                    }
                }
            }
        }
    }
    net
}

/// One candidate: the controllers file and the chip networks' parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// host/controllers.toml.
    pub ctl: Controllers,
    /// The [`NETLIST`] parameters of Jaco's joints (one_joint.toml).
    pub chip: [f64; NETLIST.len()],
    /// The [`NETLIST`] parameters of Reacher's joints (reacher_joint.toml).
    pub reacher_chip: [f64; NETLIST.len()],
}

impl Candidate {
    /// `ctl` with the chip parameters of the shipped networks `nets`.
    pub fn new(ctl: Controllers, nets: &(Network, Network)) -> Self {
        Candidate { ctl, chip: read_netlist(&nets.0), reacher_chip: read_netlist(&nets.1) }
    }
}

/// One searched parameter: its name, range and access.
struct Knob {
    name: &'static str,
    lo: f64,
    hi: f64,
    get: fn(&Candidate) -> f64,
    set: fn(&mut Candidate, f64),
}

macro_rules! knob {
    ($name:literal, $lo:expr, $hi:expr, $($path:tt).+) => {
        Knob { name: $name, lo: $lo, hi: $hi, get: |c| c.ctl.$($path).+, set: |c, v| c.ctl.$($path).+ = v }
    };
    ($field:ident [$k:literal], $lo:expr, $hi:expr) => {
        Knob { name: NETLIST[$k].0, lo: $lo, hi: $hi, get: |c| c.$field[$k], set: |c, v| c.$field[$k] = v }
    };
}

/// The chip network's angle step of `arm` (the CPU network's until set).
macro_rules! chip_step_knob {
    ($name:literal, $lo:expr, $hi:expr, $arm:ident) => {
        Knob {
            name: $name,
            lo: $lo,
            hi: $hi,
            get: |c| c.ctl.$arm.snn.angle_step(ControllerKind::SnnChip),
            set: |c, v| c.ctl.$arm.snn.chip_angle_step_rad = Some(v),
        }
    };
}

/// The range searched for a GO signal's rise time, ms: fully on before
/// the suite's holds begin.
const GO_MS: (f64, f64) = (500.0, 2900.0);

/// The GO signal of `arm`'s CPU network (`go_ms`) or chip network
/// (`chip_go_ms`, the CPU network's until set).
macro_rules! go_knob {
    ($name:literal, $arm:ident, go_ms) => {
        Knob {
            name: $name,
            lo: GO_MS.0,
            hi: GO_MS.1,
            get: |c| c.ctl.$arm.snn.go_ms(ControllerKind::SnnCpu(Default::default())),
            set: |c, v| c.ctl.$arm.snn.go_ms = Some(v),
        }
    };
    ($name:literal, $arm:ident, chip_go_ms) => {
        Knob {
            name: $name,
            lo: GO_MS.0,
            hi: GO_MS.1,
            get: |c| c.ctl.$arm.snn.go_ms(ControllerKind::SnnChip),
            set: |c, v| c.ctl.$arm.snn.chip_go_ms = Some(v),
        }
    };
}

/// The [`NETLIST`] knobs of one joint network (`chip` or `reacher_chip`);
/// `brake_hi` bounds the dPPC → motor weight (Reacher's torque-driven
/// joints brake harder).
macro_rules! netlist_knobs {
    ($field:ident, $brake_hi:expr) => {
        [
            knob!($field[0], 20.0, 2000.0),
            knob!($field[1], 20.0, 2000.0),
            knob!($field[2], 5.0, 200.0),
            knob!($field[3], 0.001, 2.0),
            knob!($field[4], 0.1, 4.0),
            knob!($field[5], 0.05, $brake_hi),
            knob!($field[6], 0.05, 4.0),
            knob!($field[7], 0.1, 1.0),
        ]
    };
}

fn knobs(arm: Arm) -> Vec<Knob> {
    match arm {
        // The joint baseline's gains stay as shipped: a search that also
        // moved the baseline could make the spiking controller look better
        // by making the baseline worse.
        Arm::Jaco => [
            knob!("jaco.snn.angle_step_rad", 0.0008, 0.003, jaco.snn.angle_step_rad),
            knob!("jaco.snn.encoding.error_gain", 0.05, 1.0, jaco.snn.encoding.error_gain),
            knob!("jaco.snn.encoding.velocity_gain", 0.02, 5.0, jaco.snn.encoding.velocity_gain),
            knob!("jaco.snn.cpu.error_gain", 0.2, 5.0, jaco.snn.cpu.error_gain),
            knob!("jaco.snn.cpu.velocity_gain", 0.02, 2.0, jaco.snn.cpu.velocity_gain),
            knob!("jaco.snn.cpu.w_motor", 1.0, 20.0, jaco.snn.cpu.w_motor),
            knob!("jaco.snn.cpu.w_brake", 0.1, 4.0, jaco.snn.cpu.w_brake),
            knob!("jaco.snn.cpu.w_fine", 0.2, 2.0, jaco.snn.cpu.w_fine),
            chip_step_knob!("jaco.snn.chip_angle_step_rad", 0.0008, 0.003, jaco),
            go_knob!("jaco.snn.go_ms", jaco, go_ms),
            go_knob!("jaco.snn.chip_go_ms", jaco, chip_go_ms),
        ]
        .into_iter()
        .chain(netlist_knobs!(chip, 4.0))
        .collect(),
        Arm::Reacher => [
            knob!("reacher.snn.angle_step_rad", 0.001, 0.02, reacher.snn.angle_step_rad),
            knob!("reacher.snn.cpu.error_gain", 0.1, 5.0, reacher.snn.cpu.error_gain),
            knob!("reacher.snn.cpu.velocity_gain", 0.005, 10.0, reacher.snn.cpu.velocity_gain),
            knob!("reacher.snn.cpu.w_fine", 0.05, 2.0, reacher.snn.cpu.w_fine),
            knob!("reacher.snn.cpu.error_deadband_rad", 0.0002, 0.01, reacher.snn.cpu.error_deadband_rad),
            knob!("reacher.snn.cpu.w_motor", 0.5, 20.0, reacher.snn.cpu.w_motor),
            knob!("reacher.snn.cpu.w_brake", 0.1, 10.0, reacher.snn.cpu.w_brake),
            knob!("reacher.snn.cpu.w_psi", 0.2, 5.0, reacher.snn.cpu.w_psi),
            knob!("reacher.snn.cpu.u_psi", 0.005, 0.1, reacher.snn.cpu.u_psi),
            knob!("reacher.snn.encoding.error_gain", 0.05, 5.0, reacher.snn.encoding.error_gain),
            knob!("reacher.snn.encoding.velocity_gain", 0.005, 5.0, reacher.snn.encoding.velocity_gain),
            knob!("reacher.snn.encoding.error_deadband_rad", 0.0005, 0.01, reacher.snn.encoding.error_deadband_rad),
            chip_step_knob!("reacher.snn.chip_angle_step_rad", 0.002, 0.02, reacher),
            go_knob!("reacher.snn.go_ms", reacher, go_ms),
            go_knob!("reacher.snn.chip_go_ms", reacher, chip_go_ms),
        ]
        .into_iter()
        .chain(netlist_knobs!(reacher_chip, 6.0))
        .collect(),
    }
}

/// How far a relative error is outside ±`tol` (0 inside).
fn outside(value: Option<f64>, paper: f64, tol: f64) -> f64 {
    value.map_or(10.0, |v| ((v / paper - 1.0).abs() - tol).max(0.0))
}

/// The shipped networks with the chip parameters of `c`.
fn bench(c: &Candidate, nets: &(Network, Network)) -> Result<Bench, HostError> {
    Bench::from_networks(c.ctl, &apply_netlist(&nets.0, &c.chip), &apply_netlist(&nets.1, &c.reacher_chip))
}

/// How far the spiking controllers (chip and CPU) are from the movement
/// suite's acceptance on `arm`'s *tuning* split (never the held-out one):
/// overshoot ≤ 2 %, within 5 mm by the end of the movement window, still
/// and silent in the hold, a step's joint within one angle step of its
/// target, a reach smoother than the OSC's (filtered peak jerk and LDLJ,
/// with a margin), settled in the 2 % band soon, and a median min-jerk R²
/// of 0.85 or more.
fn suite_loss(b: &Bench, arm: Arm, size: suite::Size) -> Result<f64, HostError> {
    let osc = ControllerKind::Pid;
    let kinds = [ControllerKind::SnnChip, suite::CONTROLLERS[2], osc];
    let (rows, _) = suite::run_split(b, arm, suite::Split::Tune, size, &kinds, &mut |_| {})?;
    let snn = b.ctl.arm(arm).snn;
    let angle_step =
        |name: &str| kinds.iter().find(|k| k.name() == name).map_or(snn.angle_step_rad, |&k| snn.angle_step(k));
    let reference = |movement: &str| rows.iter().find(|o| o.controller == osc.name() && o.movement == movement);
    // The speed profile's shape: the median min-jerk R² of each spiking
    // controller, short of 0.85 (weighed to count as much as the settling
    // times of the whole split).
    let bell: f64 = kinds[..2]
        .iter()
        .map(|k| (0.85 - suite::median_min_jerk_r2(rows.iter().filter(|r| r.controller == k.name()))).max(0.0))
        .sum();
    Ok(100.0 * bell
        + rows
            .iter()
            .filter(|r| r.controller != osc.name())
            .map(|r| {
                let short = if r.is_step() { r.final_error_rad - angle_step(&r.controller) } else { 0.0 };
                let rougher = match reference(&r.movement) {
                    Some(o) if r.movement.starts_with("reach") => {
                        (r.peak_jerk / o.peak_jerk - 0.8).max(0.0) + (o.ldlj + 0.2 - r.ldlj).max(0.0)
                    }
                    _ => 0.0,
                };
                0.1 * (r.overshoot_pct - 2.0).max(0.0)
                    + 20.0 * short.max(0.0)
                    + 200.0 * (r.final_distance_m - 0.005).max(0.0)
                    + 200.0 * (r.rest_ee_pp_m - 0.001).max(0.0)
                    + 0.02 * (r.rest_spikes_per_s.unwrap_or(0.0) - 2.0).max(0.0)
                    + 0.1 * r.settling_2pct_s.unwrap_or(2.0 * suite::MOVE_S)
                    + 0.5 * rougher
            })
            .sum::<f64>())
}

/// The loss of a candidate on `nets` (Jaco, Reacher): 0 when every
/// criterion holds with some margin.
pub fn loss(c: &Candidate, nets: &(Network, Network), arm: Arm, size: suite::Size) -> Result<f64, HostError> {
    let b = bench(c, nets)?;
    match arm {
        Arm::Jaco => {
            let rows = ex::table1(&b)?;
            let mut l = 0.0;
            for (row, rec) in &rows {
                let (_, rise, settle) = row.paper;
                let final_err = b.jaco_metrics(rec).final_error_rad[0].abs();
                l += 20.0 * (final_err - 0.005).max(0.0);
                if row.controller == "snn-chip" {
                    l += (row.overshoot_pct - 1.5).max(0.0);
                } else {
                    l += row.overshoot_pct;
                    if ex::table1_is_a_step_response(&b.ctl, row.kind) {
                        l +=
                            4.0 * outside(row.rise_ms, rise, 0.08) + 4.0 * outside(row.settling_20pct_ms, settle, 0.08);
                    }
                }
            }
            let smooth = ex::smoothness(&b)?;
            for (row, _) in &smooth[1..] {
                l += 5.0 * (row.peak_jerk / smooth[0].0.peak_jerk - 0.7).max(0.0);
                l += 20.0 * (row.final_distance_m - 0.01).max(0.0);
            }
            // The chip version reaches each of experiment 5's points and
            // holds still there: motor spikes in each interval's last second
            // are hunting around the target.
            let (dists, rec) = ex::multipoint(&b)?;
            l += 20.0 * dists.iter().map(|d| (d - 0.005).max(0.0)).sum::<f64>();
            let interval_ms = (ex::JACO_INTERVAL_S * 1000.0) as u32;
            let hunting: u32 = rec
                .spikes
                .iter()
                .filter(|&&(step, k, _)| step % interval_ms >= interval_ms - 1000 && rec.is_motor(k))
                .map(|s| s.2)
                .sum();
            l += 0.002 * hunting as f64;
            // The spiking controllers on the suite's tuning movements.
            l += suite_loss(&b, arm, size)?;
            Ok(l)
        }
        Arm::Reacher => {
            let rows = ex::ablation(&b)?;
            let j: Vec<f64> = rows.iter().map(|(r, _)| r.peak_jerk).collect();
            // The paper's ablation order is a check of its own: weigh it
            // above the suite's many small terms.
            let mut l = 20.0 * (1.1 - j[1] / j[0]).max(0.0) + 20.0 * (1.1 - j[2] / j[1]).max(0.0);
            // Each ablation moves faster (paper Fig. R1 B) ...
            let v: Vec<f64> = rows.iter().map(|(r, _)| r.peak_speed).collect();
            l += 4.0 * (1.03 - v[1] / v[0]).max(0.0) + 4.0 * (1.03 - v[2] / v[1]).max(0.0);
            let (full, rec) = &rows[0];
            // ... and the full network's speed is bell-shaped, not a plateau.
            l += 2.0 * (plateau(&crate::metrics::kinematics(&rec.ee, b.reacher_dt())[0]) - 0.4).max(0.0);
            let m = b.reacher_metrics(rec);
            l += m.joints.iter().flatten().map(|s| (s.overshoot_pct - 1.0).max(0.0)).sum::<f64>() * 0.2;
            l += 50.0 * (full.final_distance_m - 0.005).max(0.0);
            // Reach within the 2 % band soon: the movement should end.
            l += 0.2 * m.end_effector_step.settling_time_s.unwrap_or(2.0 * ex::REACHER_SECONDS);
            let (dists, _) = ex::human(&b)?;
            l += 5.0 * dists.iter().map(|d| (d - 0.01).max(0.0)).sum::<f64>();
            // The chip network, on the suite's tuning movements.
            l += suite_loss(&b, arm, size)?;
            Ok(l)
        }
    }
}

/// The share of a movement (speed above 5 % of its peak) spent above 90 %
/// of the peak: about 0.35 for a bell (minimum jerk), near 1 for a plateau.
pub fn plateau(speed: &[f64]) -> f64 {
    let peak = speed.iter().copied().fold(0.0, f64::max);
    let moving = speed.iter().filter(|&&v| v > 0.05 * peak).count();
    if moving == 0 {
        return 0.0;
    }
    speed.iter().filter(|&&v| v > 0.9 * peak).count() as f64 / moving as f64
}

/// The search: `samples` candidates from `start` (and the shipped chip
/// network), seeded by `seed`.
pub fn search(
    start: Controllers,
    arm: Arm,
    size: suite::Size,
    samples: usize,
    seed: u64,
    log: &mut dyn FnMut(&str),
) -> Result<Candidate, HostError> {
    let nets = crate::experiment::shipped_networks()?;
    let knobs = knobs(arm);
    let mut rng = SplitMix(seed);
    let start = Candidate::new(start, &nets);
    let (mut best, mut best_loss) = (start, loss(&start, &nets, arm, size)?);
    log(&format!("start: loss {best_loss:.4}"));
    let mut step = 0.3;
    // The host's and CPU network's knobs and the chip network's are
    // perturbed in turn: their terms of the loss barely interact, so a
    // change to one group is judged without the other's noise.
    let groups = [false, true].map(|chip| knobs.iter().filter(|k| is_chip(k) == chip).count());
    for k in 0..samples {
        let mut cand = best;
        let chip_turn = groups[0] == 0 || (groups[1] > 0 && k % 2 == 1);
        for knob in knobs.iter().filter(|kn| is_chip(kn) == chip_turn) {
            // Perturb in log space, within the knob's range.
            let v = ((knob.get)(&best).ln() + step * unit(&mut rng)).exp().clamp(knob.lo, knob.hi);
            (knob.set)(&mut cand, v);
        }
        let l = loss(&cand, &nets, arm, size)?;
        if l < best_loss {
            best = cand;
            best_loss = l;
            log(&format!("sample {k}: loss {l:.4}"));
        } else {
            step = (step * 0.98).max(0.03);
        }
    }
    log(&format!("best loss {best_loss:.4}"));
    Ok(best)
}

/// Whether a knob belongs to the chip (its network or the chip encoding).
fn is_chip(k: &Knob) -> bool {
    NETLIST.iter().any(|(n, _)| *n == k.name) || k.name.contains(".encoding.") || k.name.contains(".chip_")
}

/// `c` as a controllers.toml, with the searched parameters listed on top
/// (the chip network's to be set in compiler/netlists/one_joint.toml).
pub fn block(c: &Candidate, arm: Arm) -> String {
    let mut out = String::from("# host experiment tune: the searched parameters\n");
    let netlist = match arm {
        Arm::Jaco => "one_joint.toml: ",
        Arm::Reacher => "reacher_joint.toml: ",
    };
    for k in knobs(arm) {
        let file = if NETLIST.iter().any(|(n, _)| *n == k.name) { netlist } else { "" };
        out += &format!("#   {file}{} = {:.6}\n", k.name, (k.get)(c));
    }
    out + &toml::to_string(&c.ctl).expect("controllers serialize")
}

/// Writes `c` as files `host run` takes: `dir/controllers.toml` (the
/// [`block`]) and the shipped netlists, `one_joint.toml` (Jaco's joints) and
/// `reacher_joint.toml` (Reacher's) carrying the chip networks' tuned values
/// (comments and layout kept). A weight the chip holds more than 1 % off is
/// written as the chip holds it: the search judged the compiled network, so
/// that is the value it chose. Returns the paths.
pub fn write_files(c: &Candidate, arm: Arm, dir: &std::path::Path) -> Result<Vec<std::path::PathBuf>, HostError> {
    let io = |p: &std::path::Path| {
        let path = p.display().to_string();
        move |source| HostError::Io { path: path.clone(), err: source }
    };
    let mut written = compiler::shipped::write_all(dir).map_err(io(dir))?;
    for (file, values) in [("one_joint.toml", &c.chip), ("reacher_joint.toml", &c.reacher_chip)] {
        let path = dir.join(file);
        let tuned = tuned_one_joint(&std::fs::read_to_string(&path).map_err(io(&path))?, values);
        std::fs::write(&path, &tuned).map_err(io(&path))?;
        let held: Vec<(f64, f64)> = compiler::compile_file(&path)?
            .report
            .deviations
            .iter()
            .filter(|d| d.parameter == "weight")
            .map(|d| (d.requested, d.achieved))
            .collect();
        std::fs::write(&path, weights_as_held(&tuned, &held)).map_err(io(&path))?;
    }
    let ctl = dir.join("controllers.toml");
    std::fs::write(&ctl, block(c, arm)).map_err(io(&ctl))?;
    written.push(ctl);
    Ok(written)
}

/// A netlist's text with every connection weight that is a `requested` of
/// `held` replaced by its `achieved`.
fn weights_as_held(text: &str, held: &[(f64, f64)]) -> String {
    let mut doc: toml_edit::DocumentMut = text.parse().expect("a netlist the compiler just read parses");
    if let Some(conns) = doc.get_mut("connection").and_then(|c| c.as_array_of_tables_mut()) {
        for c in conns.iter_mut() {
            let w = c.get("weight").and_then(|w| w.as_float());
            if let Some(&(_, achieved)) = w.and_then(|w| held.iter().find(|(requested, _)| *requested == w)) {
                c["weight"] = toml_edit::value(achieved);
            }
        }
    }
    doc.to_string()
}

/// one_joint.toml's text with the [`NETLIST`] parameters set to `values`.
fn tuned_one_joint(text: &str, values: &[f64; NETLIST.len()]) -> String {
    let mut doc: toml_edit::DocumentMut = text.parse().expect("the shipped one_joint.toml parses");
    let name_of = |t: &toml_edit::Table, key: &str| t.get(key).and_then(|v| v.as_str()).unwrap_or_default().to_string();
    for ((_, target), &v) in NETLIST.iter().zip(values) {
        match target {
            Target::TauV(names) => {
                if let Some(pops) = doc.get_mut("population").and_then(|p| p.as_array_of_tables_mut()) {
                    for p in pops.iter_mut().filter(|p| names.contains(&name_of(p, "name").as_str())) {
                        p["tau_v_ms"] = toml_edit::value(v);
                    }
                }
            }
            Target::Weight(pairs) => {
                if let Some(conns) = doc.get_mut("connection").and_then(|c| c.as_array_of_tables_mut()) {
                    for c in conns.iter_mut() {
                        let (f, t) = (name_of(c, "from"), name_of(c, "to"));
                        if pairs.iter().any(|&(a, b)| a == f && b == t) {
                            let sign = c.get("weight").and_then(|w| w.as_float()).unwrap_or(1.0);
                            c["weight"] = toml_edit::value(v.copysign(sign));
                        }
                    }
                }
            }
        }
    }
    doc.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn written_files_carry_the_tuned_values() {
        let mut c = shipped_candidate();
        c.chip[0] = 321.5;
        c.chip[6] = 0.777;
        c.chip[3] = 0.000_4; // more than 1 % from any weight the chip holds
        c.ctl.jaco.snn.joint_kp *= 1.5;
        let dir = std::env::temp_dir().join(format!("chipemu-tune-files-{}", std::process::id()));
        write_files(&c, Arm::Jaco, &dir).unwrap();
        let net = compiler::netlist::load(&dir.join("jaco.toml")).unwrap();
        for (k, (got, want)) in read_netlist(&net).iter().zip(c.chip).enumerate() {
            // τ comes back through exp and ln; the weight the chip cannot hold
            // comes back as it holds it (checked below), every other as given.
            let tol = if k == 3 { 0.5 } else { 1e-9 };
            assert!((got - want).abs() <= tol * want, "{}: {got} vs {want}", NETLIST[k].0);
        }
        let written = std::fs::read_to_string(dir.join("one_joint.toml")).unwrap();
        assert!(written.contains("weight = -0.777\n"), "a weight the chip holds is kept");
        assert!(!written.contains("weight = 0.0004\n"), "one it does not is written as it holds it");
        let compiled = compiler::compile_file(&dir.join("one_joint.toml")).unwrap();
        let off: Vec<_> = compiled.report.deviations.iter().filter(|d| d.parameter == "weight").collect();
        assert!(off.is_empty(), "every weight is written as the chip holds it: {off:?}");
        let text = std::fs::read_to_string(dir.join("controllers.toml")).unwrap();
        assert_eq!(Controllers::parse(&text, "written").unwrap(), c.ctl);
        assert!(written.contains("# Reciprocal inhibition between the antagonists."), "comments are kept");
        let reacher = compiler::netlist::load(&dir.join("reacher.toml")).unwrap();
        assert_eq!(read_netlist(&reacher), c.reacher_chip, "Reacher's joints keep their own values");
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn every_knob_reads_and_writes_its_own_parameter() {
        let shipped = shipped_candidate();
        for arm in Arm::ALL {
            for k in knobs(arm) {
                let mut c = shipped;
                (k.set)(&mut c, 0.123);
                assert_eq!((k.get)(&c), 0.123, "{}", k.name);
                // No other knob moved.
                for other in knobs(arm).iter().filter(|o| o.name != k.name) {
                    assert_eq!((other.get)(&c), (other.get)(&shipped), "{} moved {}", k.name, other.name);
                }
            }
        }
    }

    fn shipped_candidate() -> Candidate {
        let nets = crate::experiment::shipped_networks().unwrap();
        Candidate::new(crate::config::shipped(), &nets)
    }

    #[test]
    fn the_printed_block_is_a_controllers_file() {
        let c = shipped_candidate();
        let text = block(&c, Arm::Jaco);
        assert!(text.contains("#   jaco.snn.cpu.w_motor = "));
        assert!(text.contains("#   one_joint.toml: tau_v_ms of eppc_pos"));
        assert_eq!(Controllers::parse(&text, "block").unwrap(), c.ctl);
    }

    #[test]
    fn netlist_parameters_are_read_and_set_on_every_joint() {
        let nets = crate::experiment::shipped_networks().unwrap();
        let shipped = read_netlist(&nets.0);
        assert!(shipped.iter().all(|v| v.is_finite() && *v > 0.0), "{shipped:?}");
        let mut v = shipped;
        v[0] = 250.0;
        v[6] = 0.9;
        let net = apply_netlist(&nets.0, &v);
        for (got, want) in read_netlist(&net).iter().zip(v) {
            assert!((got - want).abs() < 1e-9 * want, "{got} vs {want}");
        }
        let inhibitory = net.connections.iter().filter(|c| c.pattern_weight() == Some(Weight::Float(-0.9))).count();
        assert_eq!(inhibitory, 12, "E ⊣ F and F ⊣ E on all six joints, signs kept");
        let ppc = net
            .populations
            .iter()
            .filter(|p| matches!(&p.dynamics, Dynamics::Float(d) if (d.d_v - (-1.0f64 / 250.0).exp()).abs() < 1e-12))
            .count();
        assert_eq!(ppc, 12, "both ePPCs of all six joints");
        // The coupling (e → e across joints) is not a searched weight.
        assert!(net.connections.iter().any(|c| c.pattern_weight() == Some(Weight::Float(-0.15))));
    }

    #[test]
    fn a_bell_is_not_a_plateau() {
        // Minimum-jerk speed: 30 s²(1 − s)² over s ∈ [0, 1].
        let bell: Vec<f64> =
            (0..=1000).map(|i| i as f64 / 1000.0).map(|s| 30.0 * s * s * (1.0 - s) * (1.0 - s)).collect();
        let p = plateau(&bell);
        assert!((0.25..0.45).contains(&p), "{p}");
        let flat: Vec<f64> = (0..100).map(|i| if (5..95).contains(&i) { 1.0 } else { 0.5 }).collect();
        assert!(plateau(&flat) > 0.85);
    }

    #[test]
    fn the_search_is_seeded_and_never_worse_than_its_start() {
        let start = crate::config::shipped();
        let nets = crate::experiment::shipped_networks().unwrap();
        let run = || search(start, Arm::Reacher, suite::Size::SEARCH, 1, 7, &mut |_| {}).unwrap();
        let best = run();
        assert_eq!(best, run(), "same seed, same answer");
        let first = Candidate::new(start, &nets);
        let size = suite::Size::SEARCH;
        assert!(loss(&best, &nets, Arm::Reacher, size).unwrap() <= loss(&first, &nets, Arm::Reacher, size).unwrap());
    }
}
