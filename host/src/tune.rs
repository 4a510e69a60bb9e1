//! `host experiment tune`: a seeded random search of one arm's controller
//! parameters against the paper's acceptance criteria. Each candidate runs
//! the real experiments ([`crate::experiment`]); the search keeps the best
//! candidate and perturbs it (a (1+1) evolution strategy on log-scaled
//! parameters), so the same seed always gives the same answer.

use chip::networks::SplitMix;

use crate::config::Controllers;
use crate::experiment::{self as ex, Bench};
use crate::run::HostError;
use crate::targets::unit;

/// Which arm's parameters to search.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arm {
    /// Jaco: the joint baseline's gains, the host side, the CPU network.
    Jaco,
    /// Reacher: the angle step behind the calibration and the CPU network.
    Reacher,
}

/// One searched parameter: its name in controllers.toml, range and access.
struct Knob {
    name: &'static str,
    lo: f64,
    hi: f64,
    get: fn(&Controllers) -> f64,
    set: fn(&mut Controllers, f64),
}

macro_rules! knob {
    ($name:literal, $lo:expr, $hi:expr, $($path:tt).+) => {
        Knob { name: $name, lo: $lo, hi: $hi, get: |c| c.$($path).+, set: |c, v| c.$($path).+ = v }
    };
}

fn knobs(arm: Arm) -> Vec<Knob> {
    match arm {
        Arm::Jaco => vec![
            knob!("jaco.pid_joint[0]", 4.0, 60.0, jaco.pid_joint.0),
            knob!("jaco.pid_joint[1]", 2.0, 30.0, jaco.pid_joint.1),
            knob!("jaco.snn.angle_step_rad", 0.0008, 0.003, jaco.snn.angle_step_rad),
            knob!("jaco.snn.encoding.error_gain", 0.05, 1.0, jaco.snn.encoding.error_gain),
            knob!("jaco.snn.encoding.velocity_gain", 0.02, 5.0, jaco.snn.encoding.velocity_gain),
            knob!("jaco.snn.cpu.error_gain", 0.2, 5.0, jaco.snn.cpu.error_gain),
            knob!("jaco.snn.cpu.velocity_gain", 0.02, 2.0, jaco.snn.cpu.velocity_gain),
            knob!("jaco.snn.cpu.w_motor", 1.0, 20.0, jaco.snn.cpu.w_motor),
            knob!("jaco.snn.cpu.w_brake", 0.1, 4.0, jaco.snn.cpu.w_brake),
        ],
        Arm::Reacher => vec![
            knob!("reacher.snn.angle_step_rad", 0.001, 0.02, reacher.snn.angle_step_rad),
            knob!("reacher.snn.cpu.error_gain", 0.1, 5.0, reacher.snn.cpu.error_gain),
            knob!("reacher.snn.cpu.velocity_gain", 0.05, 10.0, reacher.snn.cpu.velocity_gain),
            knob!("reacher.snn.cpu.w_motor", 0.5, 20.0, reacher.snn.cpu.w_motor),
            knob!("reacher.snn.cpu.w_brake", 0.1, 10.0, reacher.snn.cpu.w_brake),
            knob!("reacher.snn.cpu.w_psi", 0.2, 5.0, reacher.snn.cpu.w_psi),
            knob!("reacher.snn.cpu.u_psi", 0.005, 0.1, reacher.snn.cpu.u_psi),
        ],
    }
}

/// How far a relative error is outside ±`tol` (0 inside).
fn outside(value: Option<f64>, paper: f64, tol: f64) -> f64 {
    value.map_or(10.0, |v| ((v / paper - 1.0).abs() - tol).max(0.0))
}

/// The loss of a candidate: 0 when every criterion holds with some margin.
pub fn loss(c: &Controllers, arm: Arm) -> Result<f64, HostError> {
    let b = Bench::new(*c)?;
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
                    l += 4.0 * outside(row.rise_ms, rise, 0.08) + 4.0 * outside(row.settling_20pct_ms, settle, 0.08);
                }
            }
            let smooth = ex::smoothness(&b)?;
            for (row, _) in &smooth[1..] {
                l += 5.0 * (row.peak_jerk / smooth[0].0.peak_jerk - 0.7).max(0.0);
                l += 20.0 * (row.final_distance_m - 0.01).max(0.0);
            }
            Ok(l)
        }
        Arm::Reacher => {
            let rows = ex::ablation(&b)?;
            let j: Vec<f64> = rows.iter().map(|(r, _)| r.peak_jerk).collect();
            let mut l = 4.0 * (1.1 - j[1] / j[0]).max(0.0) + 4.0 * (1.1 - j[2] / j[1]).max(0.0);
            let (full, rec) = &rows[0];
            let m = b.reacher_metrics(rec);
            l += m.joints.iter().map(|s| (s.overshoot_pct - 1.0).max(0.0)).sum::<f64>() * 0.2;
            l += 50.0 * (full.final_distance_m - 0.005).max(0.0);
            // Reach within the 2 % band soon: the movement should end.
            l += 0.2 * m.end_effector_step.settling_time_s.unwrap_or(2.0 * ex::REACHER_SECONDS);
            let (dists, _) = ex::human(&b)?;
            l += 5.0 * dists.iter().map(|d| (d - 0.01).max(0.0)).sum::<f64>();
            Ok(l)
        }
    }
}

/// The search: `samples` candidates from `start`, seeded by `seed`.
pub fn search(
    start: Controllers,
    arm: Arm,
    samples: usize,
    seed: u64,
    log: &mut dyn FnMut(&str),
) -> Result<Controllers, HostError> {
    let knobs = knobs(arm);
    let mut rng = SplitMix(seed);
    let (mut best, mut best_loss) = (start, loss(&start, arm)?);
    log(&format!("start: loss {best_loss:.4}"));
    let mut step = 0.3;
    for k in 0..samples {
        let mut cand = best;
        for knob in &knobs {
            // Perturb in log space, within the knob's range.
            let v = ((knob.get)(&best).ln() + step * unit(&mut rng)).exp().clamp(knob.lo, knob.hi);
            (knob.set)(&mut cand, v);
        }
        let l = loss(&cand, arm)?;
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

/// `c` as a controllers.toml, with the searched parameters listed on top.
pub fn block(c: &Controllers, arm: Arm) -> String {
    let mut out = String::from("# host experiment tune: the searched parameters\n");
    for k in knobs(arm) {
        out += &format!("#   {} = {:.6}\n", k.name, (k.get)(c));
    }
    out + &toml::to_string(c).expect("controllers serialize")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_knob_reads_and_writes_its_own_parameter() {
        for arm in [Arm::Jaco, Arm::Reacher] {
            for k in knobs(arm) {
                let mut c = crate::config::shipped();
                (k.set)(&mut c, 0.123);
                assert_eq!((k.get)(&c), 0.123, "{}", k.name);
                // No other knob moved.
                for other in knobs(arm).iter().filter(|o| o.name != k.name) {
                    assert_eq!(
                        (other.get)(&c),
                        (other.get)(&crate::config::shipped()),
                        "{} moved {}",
                        k.name,
                        other.name
                    );
                }
            }
        }
    }

    #[test]
    fn the_printed_block_is_a_controllers_file() {
        let c = crate::config::shipped();
        let text = block(&c, Arm::Reacher);
        assert!(text.contains("#   reacher.snn.cpu.u_psi = "));
        assert_eq!(Controllers::parse(&text, "block").unwrap(), c);
    }

    #[test]
    fn the_search_is_seeded_and_never_worse_than_its_start() {
        let start = crate::config::shipped();
        let run = || search(start, Arm::Reacher, 1, 7, &mut |_| {}).unwrap();
        let best = run();
        assert_eq!(best, run(), "same seed, same answer");
        assert!(loss(&best, Arm::Reacher).unwrap() <= loss(&start, Arm::Reacher).unwrap());
    }
}
