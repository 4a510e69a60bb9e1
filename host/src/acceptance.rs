//! Acceptance criteria and their measurement: the paper's checks
//! (`results`) and the movement suite's criteria for the spiking
//! controllers on a split's rows (steps, reaches, holds, smoothness).

use serde::Serialize;

use crate::suite::{step_settling, Row};

/// One acceptance criterion, measured.
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    /// What is checked.
    pub name: String,
    /// What we measured.
    pub value: String,
    /// The bound.
    pub bound: String,
    /// Whether it holds.
    pub pass: bool,
    /// Whether the check measures a movement the tuning search was fitted
    /// to (so it restates a tuned number rather than testing on new data).
    pub restates_tuning: bool,
    /// Why a paper number is no longer required, where a deliberate
    /// change of ours gave it up: the check is still measured and shown,
    /// but it does not fail the run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub given_up: Option<String>,
}

impl Check {
    /// Whether the run fails on this check.
    pub fn fails(&self) -> bool {
        !self.pass && self.given_up.is_none()
    }

    /// The verdict as the tables print it.
    pub fn verdict(&self) -> &'static str {
        match (self.pass, &self.given_up) {
            (true, _) => "pass",
            (false, Some(_)) => "not met",
            (false, None) => "FAIL",
        }
    }
}

/// Peak-to-peak end-effector motion a hold may show and still count as
/// at rest, m.
pub const REST_MAX_M: f64 = 0.001;
/// Motor spikes per second a hold may show.
pub const REST_MAX_SPIKES_PER_S: f64 = 2.0;

/// The suite's criteria for each spiking controller in `rows` (the
/// baselines are what two of them compare against): overshoot and final
/// error of the steps (the latter against one angle step of the
/// controller's network, `angle_step_rad(name)`), their
/// median settling against the joint-space baseline's, the reaches'
/// distance when the movement window ends, every hold at rest, and the
/// reaches' smoothness against the OSC on the same movement.
pub fn held_out(rows: &[Row], angle_step_rad: &dyn Fn(&str) -> f64) -> Vec<(String, Vec<Check>)> {
    fn of<'a>(rows: &'a [Row], c: &'a str) -> impl Iterator<Item = &'a Row> + 'a {
        rows.iter().filter(move |r| r.controller == c)
    }
    let mut controllers: Vec<&str> = Vec::new();
    for r in rows.iter().filter(|r| r.rest_spikes_per_s.is_some()) {
        if !controllers.contains(&r.controller.as_str()) {
            controllers.push(&r.controller);
        }
    }
    let is_step = |r: &&Row| r.is_step();
    let settling = |c: &str| step_settling(of(rows, c));
    let osc: Vec<&Row> = of(rows, "pid").filter(|r| !is_step(r)).collect();
    controllers
        .into_iter()
        .map(|c| {
            let mut out = Vec::new();
            let mut check = |name: &str, value: String, bound: String, pass: bool| {
                out.push(Check { name: name.into(), value, bound, pass, restates_tuning: false, given_up: None })
            };
            let steps: Vec<&Row> = of(rows, c).filter(is_step).collect();
            let reaches: Vec<&Row> = of(rows, c).filter(|r| !is_step(r)).collect();
            if !steps.is_empty() {
                let os = steps.iter().map(|r| r.overshoot_pct).fold(0.0, f64::max);
                check("steps: worst overshoot", format!("{os:.2} %"), "≤ 2 %".into(), os <= 2.0);
                let fe = steps.iter().map(|r| r.final_error_rad).fold(0.0, f64::max);
                let angle_step_rad = angle_step_rad(c);
                check(
                    "steps: worst final error",
                    format!("{:.2} mrad ({:.1} steps)", fe * 1e3, fe / angle_step_rad),
                    format!("≤ 1 angle step ({:.2} mrad)", angle_step_rad * 1e3),
                    fe <= angle_step_rad,
                );
                let base = settling("pid-joint");
                if base.n > 0 {
                    let mine = settling(c).median;
                    let s = |v: f64| if v.is_finite() { format!("{v:.2} s") } else { "never".into() };
                    check(
                        "steps: median 2 % settling",
                        format!("{} (pid-joint {})", s(mine), s(base.median)),
                        "≤ 2× pid-joint's".into(),
                        mine <= 2.0 * base.median,
                    );
                }
            }
            if !reaches.is_empty() {
                let near = reaches.iter().filter(|r| r.window_distance_m <= 0.005).count();
                check(
                    "reaches: within 5 mm at 3 s",
                    format!("{near} of {}", reaches.len()),
                    "≥ 95 %".into(),
                    near as f64 >= 0.95 * reaches.len() as f64,
                );
                let worst = reaches.iter().map(|r| r.window_distance_m).fold(0.0, f64::max);
                check(
                    "reaches: worst distance at 3 s",
                    format!("{:.1} mm", worst * 1e3),
                    "≤ 10 mm".into(),
                    worst <= 0.01,
                );
            }
            let all: Vec<&Row> = of(rows, c).collect();
            let rest =
                |r: &&&Row| r.rest_ee_pp_m <= REST_MAX_M && r.rest_spikes_per_s.unwrap_or(0.0) <= REST_MAX_SPIKES_PER_S;
            let at_rest = all.iter().filter(rest).count();
            let worst_m = all.iter().map(|r| r.rest_ee_pp_m).fold(0.0, f64::max);
            let worst_spikes = all.iter().filter_map(|r| r.rest_spikes_per_s).fold(0.0, f64::max);
            check(
                "holds: at rest",
                format!("{at_rest} of {} (worst {:.1} mm, {worst_spikes:.1} spikes/s)", all.len(), worst_m * 1e3),
                "every hold ≤ 1 mm and ≤ 2 spikes/s".into(),
                at_rest == all.len(),
            );
            if !osc.is_empty() && !reaches.is_empty() {
                let smoother = reaches
                    .iter()
                    .filter(|r| {
                        osc.iter()
                            .find(|o| o.movement == r.movement)
                            .is_some_and(|o| r.peak_jerk < o.peak_jerk && r.ldlj > o.ldlj)
                    })
                    .count();
                check(
                    "reaches: smoother than the OSC",
                    format!("{smoother} of {}", reaches.len()),
                    "≥ 80 % (filtered peak jerk and LDLJ)".into(),
                    smoother as f64 >= 0.8 * reaches.len() as f64,
                );
            }
            let r2 = crate::suite::median_min_jerk_r2(all.iter().copied());
            check("median min-jerk R²", format!("{r2:.2}"), "≥ 0.8".into(), r2 >= 0.8);
            (c.to_string(), out)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_given_up_check_is_shown_but_does_not_fail_the_run() {
        let c = |pass: bool, given_up: Option<&str>| Check {
            name: "x".into(),
            value: String::new(),
            bound: String::new(),
            pass,
            restates_tuning: true,
            given_up: given_up.map(str::to_string),
        };
        assert_eq!((c(true, None).verdict(), c(true, None).fails()), ("pass", false));
        assert_eq!((c(false, None).verdict(), c(false, None).fails()), ("FAIL", true));
        assert_eq!((c(false, Some("why")).verdict(), c(false, Some("why")).fails()), ("not met", false));
        assert_eq!(c(true, Some("why")).verdict(), "pass");
    }

    fn row(controller: &str, movement: &str, spiking: bool) -> Row {
        Row {
            controller: controller.into(),
            movement: movement.into(),
            settling_2pct_s: Some(1.0),
            rest_spikes_per_s: spiking.then_some(0.0),
            peak_jerk: 10.0,
            ldlj: -5.0,
            min_jerk_r2: 0.9,
            ..Row::default()
        }
    }

    fn verdicts(rows: &[Row]) -> Vec<(String, Vec<(String, bool)>)> {
        held_out(rows, &|_| 0.002)
            .into_iter()
            .map(|(c, checks)| (c, checks.into_iter().map(|k| (k.name, k.pass)).collect()))
            .collect()
    }

    #[test]
    fn each_criterion_fails_on_its_own_violation() {
        let mut rows = Vec::new();
        for m in ["step j1 +0.1", "reach 1"] {
            rows.push(row("pid-joint", m, false));
            let mut osc = row("pid", m, false);
            (osc.peak_jerk, osc.ldlj) = (20.0, -8.0);
            rows.push(osc);
            rows.push(row("snn-chip", m, true));
        }
        let all = verdicts(&rows);
        assert_eq!(all.len(), 1, "only the spiking controller is judged");
        assert!(all[0].1.iter().all(|(_, pass)| *pass), "{all:?}");
        assert_eq!(all[0].1.len(), 8);
        let fails = |edit: &dyn Fn(&mut Row)| {
            let mut r = rows.clone();
            r.iter_mut().filter(|r| r.controller == "snn-chip").for_each(edit);
            verdicts(&r)[0].1.iter().filter(|(_, pass)| !pass).map(|(n, _)| n.clone()).collect::<Vec<_>>()
        };
        assert_eq!(fails(&|r| r.overshoot_pct = 2.5), ["steps: worst overshoot"]);
        assert_eq!(fails(&|r| r.final_error_rad = 0.0021), ["steps: worst final error"]);
        assert_eq!(fails(&|r| r.settling_2pct_s = None), ["steps: median 2 % settling"]);
        assert_eq!(
            fails(&|r| r.window_distance_m = 0.011),
            ["reaches: within 5 mm at 3 s", "reaches: worst distance at 3 s"]
        );
        assert_eq!(fails(&|r| r.rest_spikes_per_s = Some(2.5)), ["holds: at rest"]);
        assert_eq!(fails(&|r| r.rest_ee_pp_m = 0.0011), ["holds: at rest"]);
        assert_eq!(fails(&|r| r.ldlj = -9.0), ["reaches: smoother than the OSC"]);
        assert_eq!(fails(&|r| r.min_jerk_r2 = 0.7), ["median min-jerk R²"]);
    }
}
