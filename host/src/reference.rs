//! What the controllers are asked to follow towards each target of a
//! schedule: the target itself from the moment it is given (the paper's
//! step), or a minimum-jerk path from where the reference was to the target
//! (ours: a planner in front of the controller, as in reaching models that
//! separate planning from execution). Every controller of a run gets the
//! same reference, so they stay comparable.

use nalgebra::SVector;
use serde::Serialize;

/// The reference towards each target.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
#[serde(rename_all = "kebab-case", tag = "shape")]
pub enum Reference {
    /// The target at once (the paper's input).
    #[default]
    Step,
    /// A minimum-jerk path to the target, all joints together, lasting
    /// `base_s + per_rad_s · (the largest joint's distance)`.
    MinJerk {
        /// Duration of a path of no length, s.
        base_s: f64,
        /// Extra duration per radian of the largest joint's distance, s.
        per_rad_s: f64,
    },
}

/// `min-jerk` without timings: 1 s plus 0.5 s per radian, chosen on the
/// movement suite's Reacher tuning split (the CPU network's and the joint
/// baseline's median R²), so that a 2.5 rad reach takes 2.25 s of the 3 s
/// window.
pub const MIN_JERK: Reference = Reference::MinJerk { base_s: 1.0, per_rad_s: 0.5 };

/// The longest either timing may be, s.
const MAX_TIMING_S: f64 = 60.0;

impl std::str::FromStr for Reference {
    type Err = String;

    /// `step`, `min-jerk`, or `min-jerk:BASE_S,PER_RAD_S`.
    fn from_str(s: &str) -> Result<Self, String> {
        let (shape, timing) = s.split_once(':').map_or((s, None), |(a, b)| (a, Some(b)));
        match (shape, timing) {
            ("step", None) => Ok(Reference::Step),
            ("min-jerk", None) => Ok(MIN_JERK),
            ("min-jerk", Some(t)) => {
                let v: Vec<&str> = t.split(',').collect();
                let [base, per_rad] = v[..] else {
                    return Err(format!("'{s}': give min-jerk:BASE_S,PER_RAD_S, two numbers"));
                };
                let num = |x: &str, what: &str, lo_open: bool| -> Result<f64, String> {
                    let v: f64 = x.trim().parse().map_err(|_| format!("'{s}': {what} '{x}' is not a number"))?;
                    let low_ok = if lo_open { v > 0.0 } else { v >= 0.0 };
                    if !(v.is_finite() && low_ok && v <= MAX_TIMING_S) {
                        let lo = if lo_open { "(0" } else { "[0" };
                        return Err(format!("'{s}': {what} {v} is outside {lo}, {MAX_TIMING_S}] s"));
                    }
                    Ok(v)
                };
                Ok(Reference::MinJerk {
                    base_s: num(base, "BASE_S", true)?,
                    per_rad_s: num(per_rad, "PER_RAD_S", false)?,
                })
            }
            _ => Err(format!("'{s}' is not a reference: give step, min-jerk or min-jerk:BASE_S,PER_RAD_S")),
        }
    }
}

impl std::fmt::Display for Reference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Reference::Step => write!(f, "step"),
            Reference::MinJerk { base_s, per_rad_s } => write!(f, "min-jerk:{base_s},{per_rad_s}"),
        }
    }
}

/// The minimum-jerk position profile: 0 at 0, 1 at 1, at rest at both.
pub fn min_jerk(x: f64) -> f64 {
    x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)
}

/// The reference of one run, step by step.
#[derive(Debug, Clone)]
pub struct Planner<const N: usize> {
    reference: Reference,
    /// The current path: from, to, its start and its duration (s).
    from: SVector<f64, N>,
    to: SVector<f64, N>,
    t0: f64,
    duration_s: f64,
    /// The last value given.
    now: SVector<f64, N>,
}

impl<const N: usize> Planner<N> {
    /// A reference at rest at `start`.
    pub fn new(reference: Reference, start: SVector<f64, N>) -> Self {
        Planner { reference, from: start, to: start, t0: 0.0, duration_s: 1.0, now: start }
    }

    /// The reference at time `t` (non-decreasing between calls) while the
    /// schedule's target is `target`. A new target starts a new path from
    /// where the reference is, so the reference never jumps.
    pub fn at(&mut self, t: f64, target: SVector<f64, N>) -> SVector<f64, N> {
        let Reference::MinJerk { base_s, per_rad_s } = self.reference else {
            return target;
        };
        if target != self.to {
            self.from = self.now;
            self.to = target;
            self.t0 = t;
            self.duration_s = base_s + per_rad_s * (target - self.from).amax();
        }
        let x = ((t - self.t0) / self.duration_s).clamp(0.0, 1.0);
        self.now = self.from + (self.to - self.from) * min_jerk(x);
        self.now
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_reference_is_the_target() {
        let mut p = Planner::new(Reference::Step, SVector::<f64, 2>::zeros());
        let goal = SVector::from([0.5, -0.2]);
        assert_eq!(p.at(0.0, goal), goal);
    }

    #[test]
    fn a_min_jerk_reference_follows_the_bell_and_arrives_on_time() {
        let r = Reference::MinJerk { base_s: 1.0, per_rad_s: 0.5 };
        let mut p = Planner::new(r, SVector::<f64, 2>::zeros());
        let goal = SVector::from([1.0, -0.5]);
        // 1 s + 0.5 s/rad × 1 rad = 1.5 s, both joints together.
        let at = |p: &mut Planner<2>, t: f64| p.at(t, goal);
        assert_eq!(at(&mut p, 0.0), SVector::<f64, 2>::zeros());
        let mid = at(&mut p, 0.75);
        assert!((mid[0] - 0.5).abs() < 1e-12 && (mid[1] + 0.25).abs() < 1e-12, "half way at half time: {mid}");
        // Minimum jerk: position 10x³ − 15x⁴ + 6x⁵.
        let x: f64 = 0.2;
        let q = at(&mut p, 0.2 * 1.5);
        assert!((q[0] - (10.0 * x.powi(3) - 15.0 * x.powi(4) + 6.0 * x.powi(5))).abs() < 1e-12);
        assert_eq!(at(&mut p, 1.5), goal);
        assert_eq!(at(&mut p, 9.0), goal, "and stays there");
    }

    #[test]
    fn a_new_target_starts_from_where_the_reference_is() {
        let mut p = Planner::new(MIN_JERK, SVector::<f64, 1>::zeros());
        let half = p.at(0.0, SVector::from([1.0]));
        assert_eq!(half[0], 0.0);
        let before = p.at(0.75, SVector::from([1.0]));
        let after = p.at(0.75, SVector::from([-1.0]));
        assert_eq!(before, after, "no jump when the target changes");
        assert_eq!(p.at(0.75 + 1.0 + 0.5 * (1.0 + before[0]), SVector::from([-1.0]))[0], -1.0);
    }

    #[test]
    fn references_parse_and_refuse_with_the_rule() {
        assert_eq!("step".parse::<Reference>(), Ok(Reference::Step));
        assert_eq!("min-jerk".parse::<Reference>(), Ok(MIN_JERK));
        assert_eq!("min-jerk:2,0".parse(), Ok(Reference::MinJerk { base_s: 2.0, per_rad_s: 0.0 }));
        assert_eq!(MIN_JERK.to_string().parse(), Ok(MIN_JERK), "Display round-trips");
        for (bad, why) in [
            ("ramp", "is not a reference"),
            ("step:1,2", "is not a reference"),
            ("min-jerk:1", "two numbers"),
            ("min-jerk:0,1", "BASE_S 0 is outside (0, 60]"),
            ("min-jerk:1,-1", "PER_RAD_S -1 is outside [0, 60]"),
            ("min-jerk:nan,1", "BASE_S NaN is outside"),
            ("min-jerk:1,x", "PER_RAD_S 'x' is not a number"),
        ] {
            let e = bad.parse::<Reference>().unwrap_err();
            assert!(e.contains(why), "{bad}: {e}");
        }
    }
}
