//! `host experiment paper`: every experiment of the paper's Results section,
//! their acceptance checks, results.json, the figures and the results page.

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

pub use crate::acceptance::Check;
use crate::experiment::{self as ex, Bench, SmoothRow, StepRow};
use crate::plots::{Line, Panel};
use crate::run::{HostError, Trajectory};
use crate::suite;

/// Everything results.json holds.
#[derive(Debug, Clone, Serialize)]
pub struct Results {
    /// Experiment 1: Table I.
    pub table1: Vec<StepRow>,
    /// Experiment 2: smoothness against PID on Jaco.
    pub smoothness: Vec<SmoothRow>,
    /// Peak-jerk reduction of snn-chip and snn-cpu against pid, %.
    pub jerk_reduction_pct: (f64, f64),
    /// Experiment 3: the Reacher ablation.
    pub ablation: Vec<SmoothRow>,
    /// Experiment 4: the random targets and each one's distance at the end of its interval, m.
    pub human: (Vec<[f64; 3]>, Vec<f64>),
    /// Experiment 5: each point's distance at the end of its interval, m.
    pub multipoint_distance_m: Vec<f64>,
    /// Experiment 5's modelled chip energy per control step, nJ.
    pub multipoint_chip_energy_per_step_nj: f64,
    /// Experiment 6: the compiled Jaco controller.
    pub resources: Resources,
    /// The acceptance checks.
    pub checks: Vec<Check>,
    /// Experiment 7: the movement suite's held-out split, per arm, toward
    /// step targets; then (section 8) toward a minimum-jerk reference.
    pub held_out: Vec<HeldOut>,
    /// Experiment 7: what Reacher's GO signal costs and buys.
    pub go_cost: Vec<GoCost>,
    /// The parameters the runs used.
    pub parameters: crate::config::Controllers,
}

/// One spiking network on one arm's held-out split, with its GO signal
/// and without: (with, without) of each.
#[derive(Debug, Clone, Serialize)]
pub struct GoCost {
    /// The arm.
    pub arm: String,
    /// The controller.
    pub controller: String,
    /// The single-joint steps' median 2 % settling, s.
    pub step_settling_s: (f64, f64),
    /// The median min-jerk R² over every movement.
    pub min_jerk_r2: (f64, f64),
}

/// One arm's held-out suite: per controller, each metric's spread.
#[derive(Debug, Clone, Serialize)]
pub struct HeldOut {
    /// The arm.
    pub arm: String,
    /// What every controller followed towards each target.
    pub reference: crate::reference::Reference,
    /// The directory of its suite.json and figure, under the page's.
    pub dir: String,
    /// Movements in the split.
    pub movements: usize,
    /// Per controller: metric → median / 90th percentile / worst.
    pub summary: Vec<(String, Vec<(String, crate::suite::Spread)>)>,
    /// Per spiking controller: the suite's acceptance criteria.
    pub acceptance: Vec<(String, Vec<Check>)>,
}

/// Experiment 6's counts.
#[derive(Debug, Clone, Serialize)]
pub struct Resources {
    /// Compartments.
    pub compartments: usize,
    /// Connections.
    pub connections: usize,
    /// Cores.
    pub cores: usize,
    /// Chips.
    pub chips: usize,
}

/// The trajectories behind the figures.
pub struct Runs {
    table1: Vec<Trajectory>,
    smoothness: Vec<Trajectory>,
    ablation: Vec<Trajectory>,
    human: Trajectory,
    multipoint: Trajectory,
}

/// Runs every experiment with `bench`'s parameters.
pub fn run_all(bench: &Bench, out: &Path, log: &mut dyn FnMut(&str)) -> Result<(Results, Runs), HostError> {
    log("experiment 1: Table I step response");
    let (table1, t1): (Vec<_>, Vec<_>) = ex::table1(bench)?.into_iter().unzip();
    log("experiment 2: smoothness against PID");
    let (smoothness, t2): (Vec<_>, Vec<_>) = ex::smoothness(bench)?.into_iter().unzip();
    log("experiment 3: ablation on Reacher");
    let (ablation, t3): (Vec<_>, Vec<_>) = ex::ablation(bench)?.into_iter().unzip();
    log("experiment 4: random Reacher targets");
    let (human_d, human) = ex::human(bench)?;
    log("experiment 5: Jaco multi-point movement");
    let (multi_d, multipoint) = ex::multipoint(bench)?;
    log("experiment 7: the movement suite's held-out split, toward steps and toward a minimum-jerk reference");
    let mut held_out = Vec::new();
    let mut step_rows = Vec::new();
    let planned = bench.clone().with_reference(crate::reference::MIN_JERK);
    for (bench, tail) in [(bench, ""), (&planned, "_min_jerk")] {
        for arm in suite::Arm::ALL {
            let dir = format!("suite_{}{tail}", arm.name());
            let s = suite::run(
                bench,
                arm,
                suite::Split::HeldOut,
                suite::Size::DEFAULT,
                &suite::CONTROLLERS,
                &out.join(&dir),
                &mut |_| {},
            )?;
            let movements = s.rows.iter().map(|r| &r.movement).collect::<std::collections::BTreeSet<_>>().len();
            held_out.push(HeldOut {
                arm: arm.name().into(),
                reference: s.reference,
                dir,
                movements,
                summary: s.summary,
                acceptance: s.acceptance,
            });
            if tail.is_empty() {
                step_rows.push((arm, s.rows));
            }
        }
    }
    log("experiment 7: the held-out split without the GO signal");
    let mut go_cost = Vec::new();
    for (arm, rows) in &step_rows {
        go_cost.extend(go_cost_of(bench, *arm, rows)?);
    }
    let r = bench.jaco_resources();
    let reduction = |k: usize| 100.0 * (1.0 - smoothness[k].peak_jerk / smoothness[0].peak_jerk);
    let mut results = Results {
        jerk_reduction_pct: (reduction(2), reduction(1)),
        multipoint_chip_energy_per_step_nj: bench.jaco_metrics(&multipoint).chip_energy_per_step_nj.unwrap_or(0.0),
        table1,
        smoothness,
        ablation,
        human: (ex::human_points(), human_d),
        multipoint_distance_m: multi_d,
        resources: Resources {
            compartments: r.compartments,
            connections: r.connections,
            cores: r.cores,
            chips: r.chips,
        },
        checks: Vec::new(),
        held_out,
        go_cost,
        parameters: bench.ctl,
    };
    results.checks = checks(&results);
    Ok((results, Runs { table1: t1, smoothness: t2, ablation: t3, human, multipoint }))
}

/// `arm`'s spiking networks on the held-out split with the GO signal
/// (`with`, the split's rows as run) and without.
fn go_cost_of(bench: &Bench, arm: suite::Arm, with: &[suite::Row]) -> Result<Vec<GoCost>, HostError> {
    let kinds = [suite::CONTROLLERS[2], crate::run::ControllerKind::SnnChip];
    let off = bench.clone().without_go(arm);
    let (without, _) = suite::run_split(&off, arm, suite::Split::HeldOut, suite::Size::DEFAULT, &kinds, &mut |_| {})?;
    Ok(kinds
        .iter()
        .map(|k| {
            let name = k.name();
            let of = |rows: &[suite::Row]| rows.iter().filter(|r| r.controller == name).cloned().collect::<Vec<_>>();
            let (a, b) = (of(with), of(&without));
            GoCost {
                step_settling_s: (suite::step_settling(&a).median, suite::step_settling(&b).median),
                min_jerk_r2: (suite::median_min_jerk_r2(&a), suite::median_min_jerk_r2(&b)),
                arm: arm.name().into(),
                controller: name,
            }
        })
        .collect())
}

/// Jaco's joints, and the coupling synapses between them (jaco.toml: 9
/// leading → subordinate pairs, one synapse a side), for the per-joint
/// resource counts.
const JACO_JOINTS: usize = 6;
const JACO_COUPLING: usize = 18;

/// Why a spiking network's Table I rise and settling are shown but no
/// longer required once it has a GO signal on Jaco.
const TABLE1_WITH_GO: &str = "Jaco's networks have a GO signal (ours, section 7), which makes every \
     movement, this step too, start gently and move with a bell-shaped speed, where the paper's step \
     response starts at full speed";

/// A check's verdict for the page, a failure in bold.
fn bold_failure(c: &Check) -> String {
    match c.verdict() {
        "FAIL" => "**FAIL**".into(),
        v => v.into(),
    }
}

fn within(value: Option<f64>, paper: f64, tol: f64) -> bool {
    value.is_some_and(|v| (v - paper).abs() <= tol * paper)
}

fn ms(v: Option<f64>) -> String {
    v.map_or("never".into(), |v| format!("{v:.0} ms"))
}

/// The acceptance criteria, measured.
pub fn checks(r: &Results) -> Vec<Check> {
    let mut out = Vec::new();
    // Every check below measures a movement the tuning search was fitted
    // to; the held-out movements are experiment 7's.
    let mut check = |name: &str, value: String, bound: &str, pass: bool, given_up: Option<&str>| {
        let given_up = given_up.map(str::to_string);
        out.push(Check { name: name.into(), value, bound: bound.into(), pass, restates_tuning: true, given_up })
    };
    for row in &r.table1 {
        let (_, rise, settle) = row.paper;
        match row.controller.as_str() {
            "snn-chip" => check(
                "snn-chip overshoot",
                format!("{:.2} %", row.overshoot_pct),
                "≤ 2 %",
                row.overshoot_pct <= 2.0,
                None,
            ),
            name => {
                // The spiking network moves the joint in angle steps, so its
                // "0 %" is read at that resolution: no more than one step
                // past the target.
                let step_pct = 100.0 * r.parameters.jaco.snn.angle_step(row.kind) / ex::TABLE1_STEP_RAD;
                let (bound, limit) = match name {
                    "snn-cpu" => (format!("0.0 % (to one angle step, {step_pct:.2} %)"), step_pct),
                    _ => ("0.0 % (to 0.05)".to_string(), 0.05),
                };
                let overshoot = format!("{:.2} %", row.overshoot_pct);
                check(&format!("{name} overshoot"), overshoot, &bound, row.overshoot_pct <= limit, None);
                // The paper's timing is a step response's; a GO signal makes
                // the step a bell-shaped movement instead.
                let why = (!ex::table1_is_a_step_response(&r.parameters, row.kind)).then_some(TABLE1_WITH_GO);
                let (rise_ok, settle_ok) =
                    (within(row.rise_ms, rise, 0.15), within(row.settling_20pct_ms, settle, 0.15));
                check(&format!("{name} rise"), ms(row.rise_ms), &format!("{rise} ms ± 15 %"), rise_ok, why);
                let settling = ms(row.settling_20pct_ms);
                check(
                    &format!("{name} settling (20 % band)"),
                    settling,
                    &format!("{settle} ms ± 15 %"),
                    settle_ok,
                    why,
                );
            }
        }
    }
    let mut check = |name: &str, value: String, bound: &str, pass: bool| check(name, value, bound, pass, None);
    let (chip, cpu) = r.jerk_reduction_pct;
    check("snn-chip peak jerk below pid", format!("{chip:.1} %"), "≥ 19 %", chip >= ex::PAPER_JERK_REDUCTION_PCT);
    check("snn-cpu peak jerk below pid", format!("{cpu:.1} %"), "≥ 19 %", cpu >= ex::PAPER_JERK_REDUCTION_PCT);
    let j: Vec<f64> = r.ablation.iter().map(|a| a.peak_jerk).collect();
    check(
        "ablation peak jerk: full < no PSI < no PSI, no facilitation",
        format!("{:.3} < {:.3} < {:.3} m/s³", j[0], j[1], j[2]),
        "strictly increasing",
        rises(&r.ablation, |a| a.peak_jerk),
    );
    out
}

/// Writes results.json and the figures into `out`, and the results page to `doc`.
pub fn write(out: &Path, doc: Option<&Path>, r: &Results, runs: &Runs) -> Result<(), HostError> {
    use crate::run::io_err as io;
    std::fs::create_dir_all(out).map_err(io(out))?;
    let json = out.join("results.json");
    std::fs::write(&json, serde_json::to_string_pretty(r).expect("results serialize") + "\n").map_err(io(&json))?;
    figures(out, runs)?;
    if let Some(doc) = doc {
        if let Some(dir) = doc.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io(dir))?;
        }
        let rel = relative(doc, out);
        std::fs::write(doc, page(r, &rel)).map_err(io(doc))?;
    }
    Ok(())
}

/// `out` as seen from the directory of `doc` (for the page's image links).
fn relative(doc: &Path, out: &Path) -> String {
    let base = doc.parent().unwrap_or(Path::new(""));
    match out.strip_prefix(base) {
        Ok(rel) if !rel.as_os_str().is_empty() => rel.display().to_string(),
        Ok(_) => ".".into(),
        Err(_) => std::path::absolute(out).unwrap_or(out.to_path_buf()).display().to_string(),
    }
}

fn over_t(rec: &Trajectory, ys: &[f64]) -> Vec<(f64, f64)> {
    rec.t.iter().copied().zip(ys.iter().copied()).collect()
}

fn panel(title: &str, y: &str, lines: Vec<Line>) -> Panel {
    Panel { title: title.into(), x: "t (s)".into(), y: y.into(), lines, marks: Vec::new(), bands: Vec::new() }
}

/// A workspace panel: end-effector paths seen from above, with marked targets.
fn xy_panel(title: &str, paths: Vec<(&str, &Trajectory)>, marks: Vec<(f64, f64)>) -> Panel {
    Panel {
        title: title.into(),
        x: "x (m)".into(),
        y: "y (m)".into(),
        lines: paths
            .into_iter()
            .map(|(n, rec)| Line { label: n.into(), points: rec.ee.iter().map(|p| (p[0], p[1])).collect() })
            .collect(),
        marks,
        bands: Vec::new(),
    }
}

/// One line per run over time: `f` of each run, labelled.
fn over_runs(runs: &[Trajectory], labels: &[&str], f: impl Fn(&Trajectory) -> Vec<f64>) -> Vec<Line> {
    runs.iter().zip(labels).map(|(rec, n)| Line { label: (*n).into(), points: over_t(rec, &f(rec)) }).collect()
}

fn figures(out: &Path, runs: &Runs) -> Result<(), HostError> {
    use crate::plots::panels;
    let joint1 = |rec: &Trajectory| rec.q.iter().map(|q| q[0]).collect::<Vec<_>>();
    // Figure R3: joint 1's step under the three controllers.
    let mut lines = over_runs(&runs.table1, &["pid-joint", "snn-cpu", "snn-chip"], joint1);
    lines.extend(over_runs(&runs.table1[..1], &["target"], |rec| rec.target_now.iter().map(|q| q[0]).collect()));
    let mut step = panel("Jaco joint 1 step (Table I)", "rad", lines);
    let (from, to) = (runs.table1[0].q[0][0], runs.table1[0].target_now[0][0]);
    let at = |p: f64| from + p * (to - from);
    step.bands = vec![
        ("10 %".into(), at(0.1)),
        ("90 %".into(), at(0.9)),
        ("2 % band".into(), at(0.98)),
        ("".into(), at(1.02)),
        ("20 % band (paper)".into(), at(0.8)),
        ("".into(), at(1.2)),
    ];
    panels(&out.join("table1_step.png"), &[step], 900, 450)?;
    // Figure R5: end-effector jerk, PID against the SNN.
    let kin = |rec: &Trajectory, order: usize| {
        let dt = rec.t.get(1).map_or(1e-3, |t1| t1 - rec.t[0]);
        crate::metrics::kinematics(&rec.ee, dt)[order].clone()
    };
    let jerk = over_runs(&runs.smoothness, &["pid (OSC)", "snn-cpu", "snn-chip"], |rec| kin(rec, 2));
    panels(&out.join("jerk_vs_pid.png"), &[panel("Jaco end-effector jerk", "m/s³", jerk)], 900, 450)?;
    // Figure R1: the ablation's path, speed, acceleration and jerk; the
    // full network drawn last, so that the others do not hide it.
    let labels = ["no PSI, no facilitation", "no PSI", "full"];
    let ablation: Vec<Trajectory> = runs.ablation.iter().rev().cloned().collect();
    let series = |order: usize| over_runs(&ablation, &labels, |rec| kin(rec, order));
    let target = vec![(ex::REACHER_TARGET[0], ex::REACHER_TARGET[1])];
    let path = xy_panel("A: end-effector path", labels.iter().copied().zip(&ablation).collect(), target);
    let figure = [
        path,
        panel("B: speed", "m/s", series(0)),
        panel("C: acceleration", "m/s²", series(1)),
        panel("D: jerk", "m/s³", series(2)),
    ];
    panels(&out.join("ablation.png"), &figure, 900, 300)?;
    // Figure R4: the random Reacher targets in the workspace.
    let title = format!(
        "Reacher: {} random targets every {} s (seed {})",
        ex::HUMAN_TARGETS,
        ex::HUMAN_INTERVAL_S,
        ex::HUMAN_SEED
    );
    let marks = ex::human_points().iter().map(|p| (p[0], p[1])).collect();
    panels(&out.join("human_reacher.png"), &[xy_panel(&title, vec![("end effector", &runs.human)], marks)], 700, 700)?;
    // Figure R2: the Jaco multi-point path, one joint, and its controller's raster.
    let m = &runs.multipoint;
    let marks = ex::JACO_POINTS.iter().map(|p| (p[0], p[1])).collect();
    let path = xy_panel("Jaco end-effector path (x–y), snn-chip", vec![("end effector", m)], marks);
    panels(&out.join("multipoint_path.png"), &[path], 700, 700)?;
    crate::plots::joint(&out.join("multipoint_joint1.png"), m, 0, 1e-3)?;
    crate::plots::raster(&out.join("multipoint_raster_j1.png"), m, "j1.")
}

fn cell(v: Option<f64>) -> String {
    v.map_or("—".into(), |v| format!("{v:.0} ms"))
}

/// The results page: each table and figure of the paper beside ours.
pub fn page(r: &Results, figs: &str) -> String {
    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(w, "# Results: the paper's experiments, reproduced\n");
    let _ = writeln!(
        w,
        "Generated by `cargo run --release -p host --bin host -- experiment paper --out docs/results \
         --doc docs/results.md` (this page, `{figs}/results.json` and the figures); do not edit by \
         hand. The run is deterministic: the same results.json every time.\n"
    );
    let _ = writeln!(
        w,
        "## Acceptance\n\nEach check below measures a movement the tuning search was fitted to, \
         so it restates a tuned number (marked *tuned*): it shows the paper's numbers are \
         reached, not that the controller generalises. Movements no search saw are in \
         section 7.\n\nOn Jaco the CPU network has fine motor units, ours as on the chip \
         (`w_fine` in host/controllers.toml): each ePPC spike makes one angle step, so the \
         joints end within about one step of their targets instead of several short. Its \
         last step can land up to half a step past the target, so its Table I overshoot \
         (paper: 0 %) is judged at that resolution, one angle step; without the fine units \
         it was 0.00 %. Its PPCs take rectified currents, max(0, ·) of the error or \
         velocity, as the chip's biases do.\n\n| check | measured | bound | | data |\n|---|---|---|---|---|"
    );
    for c in &r.checks {
        let _ = writeln!(
            w,
            "| {} | {} | {} | {} | {} |",
            c.name,
            c.value,
            c.bound,
            bold_failure(c),
            if c.restates_tuning { "*tuned*" } else { "held out" }
        );
    }
    let given_up: Vec<&Check> = r.checks.iter().filter(|c| c.given_up.is_some()).collect();
    if let Some(why) = given_up.first().and_then(|c| c.given_up.as_deref()) {
        let names: Vec<&str> = given_up.iter().map(|c| c.name.as_str()).collect();
        let _ = writeln!(
            w,
            "\n{} are shown beside the paper but no longer required (a check that is not met \
             there does not fail the run): {why}. Section 1 gives the numbers.",
            names.join(", ")
        );
    }
    let _ = writeln!(
        w,
        "\n## 1. Table I: step response of Jaco's joint 1\n\n\
         Joint 1 from the start pose by +{} rad. Rise is 10–90 %; settling is \
         reported in the paper's band (error below 20 % of the step, its Table I \
         reading) and in the standard 2 % band.\n\n\
         | controller | overshoot | rise | settling (20 %) | settling (2 %) | paper: overshoot / rise / settling |\n|---|---|---|---|---|---|",
        ex::TABLE1_STEP_RAD
    );
    for row in &r.table1 {
        let _ = writeln!(
            w,
            "| {} (paper: {}) | {:.2} % | {} | {} | {} | {} % / {} ms / {} ms |",
            row.controller,
            row.paper_row,
            row.overshoot_pct,
            cell(row.rise_ms),
            cell(row.settling_20pct_ms),
            cell(row.settling_2pct_ms),
            row.paper.0,
            row.paper.1,
            row.paper.2
        );
    }
    let _ = writeln!(w, "\n![joint 1 step]({figs}/table1_step.png)\n");
    let _ = writeln!(w, "{}\n", TABLE1_NOTES);
    let _ = writeln!(
        w,
        "## 2. Smoothness against PID (Jaco)\n\n\
         The end effector from the start pose to ({:.2}, {:.2}, {:.2}) m. The OSC \
         (abr_control's, the paper's gains) aims at the point; the spiking \
         controllers at its IK joint angles.\n\n\
         | controller | peak jerk (m/s³) | ISJ (m²/s⁵) | LDLJ | SPARC | peak speed (m/s) | final distance (m) |\n|---|---|---|---|---|---|---|",
        ex::JACO_POINTS[0][0],
        ex::JACO_POINTS[0][1],
        ex::JACO_POINTS[0][2]
    );
    smooth_table(w, &r.smoothness);
    let _ = writeln!(
        w,
        "\nPeak jerk below PID: snn-chip {:.1} %, snn-cpu {:.1} % (paper: {} %).\n\n![jerk]({figs}/jerk_vs_pid.png)\n\n{}\n",
        r.jerk_reduction_pct.0,
        r.jerk_reduction_pct.1,
        ex::PAPER_JERK_REDUCTION_PCT,
        SMOOTH_NOTES
    );
    let _ = writeln!(
        w,
        "## 3. Ablation on Reacher\n\n\
         From q = 0 to the end-effector point ({:.2}, {:.2}) m under the CPU network \
         (the chip has no PSI).\n\n\
         | network | peak jerk (m/s³) | ISJ (m²/s⁵) | LDLJ | SPARC | peak speed (m/s) | final distance (m) |\n|---|---|---|---|---|---|---|",
        ex::REACHER_TARGET[0],
        ex::REACHER_TARGET[1]
    );
    smooth_table(w, &r.ablation);
    let _ = writeln!(w, "\n![ablation]({figs}/ablation.png)\n\n{} {}\n", ablation_ranking(&r.ablation), ABLATION_NOTES);
    let _ = writeln!(
        w,
        "## 4. Human-like trajectories on Reacher\n\n\
         {} seeded random targets (seed {}), a new one every {} s whether or not \
         the last was reached, through the closed-form IK, under the CPU network. \
         Distance to each target at the end of its interval (m): {}.\n\n\
         ![random targets]({figs}/human_reacher.png)\n\n{}\n",
        ex::HUMAN_TARGETS,
        ex::HUMAN_SEED,
        ex::HUMAN_INTERVAL_S,
        r.human.1.iter().map(|d| format!("{d:.3}")).collect::<Vec<_>>().join(", "),
        human_notes(&r.human.1)
    );
    let _ = writeln!(
        w,
        "## 5. Jaco multi-point movement\n\n\
         The end effector through {} points, a new one every {} s, under snn-chip \
         (the compiled network on the emulated chip through the link and the I/O \
         SNIP). Distance to each point at the end of its interval (m): {}. \
         Modelled chip energy: {:.0} nJ per control step.\n\n\
         ![path]({figs}/multipoint_path.png)\n![joint 1]({figs}/multipoint_joint1.png)\n![raster]({figs}/multipoint_raster_j1.png)\n\n{}\n",
        ex::JACO_POINTS.len(),
        ex::JACO_INTERVAL_S,
        r.multipoint_distance_m.iter().map(|d| format!("{d:.3}")).collect::<Vec<_>>().join(", "),
        r.multipoint_chip_energy_per_step_nj,
        MULTI_NOTES
    );
    let res = &r.resources;
    let _ = writeln!(
        w,
        "## 6. Resources\n\n| | ours | paper |\n|---|---|---|\n\
         | compartments | {} | 60 (10 per joint) |\n| connections | {} | 66 (8 per joint + {JACO_COUPLING} coupling) |\n\
         | cores | {} | 1 |\n| chips | {} | 1 |\n\n\
         From `netlist report compiler/netlists/jaco.toml`. Each joint \
         (compiler/netlists/one_joint.toml) has {} compartments and {} connections: \
         the paper's 10 and 8 plus two fine motor units, ours, with their four \
         connections, and two large motor units, ours, with their two \
         (docs/netlist.md). The fine units let the chip's joints stop within one \
         angle step of their targets without hunting around them; the large \
         units let a large movement's speed rise to a bell instead of a plateau \
         (section 7).\n",
        res.compartments,
        res.connections,
        res.cores,
        res.chips,
        res.compartments / JACO_JOINTS,
        res.connections.saturating_sub(JACO_COUPLING) / JACO_JOINTS
    );
    let (steps, planned): (Vec<HeldOut>, Vec<HeldOut>) =
        r.held_out.iter().cloned().partition(|h| h.reference == crate::reference::Reference::Step);
    held_out_section(w, &steps, &r.parameters, &r.go_cost, figs);
    planned_section(w, &planned, figs);
    let _ = writeln!(w, "## How the parameters were found\n\n{}", TUNING_NOTES);
    s
}

/// Experiment 7's page section: per arm, the key metrics' median and
/// worst; `ctl` is the controllers the runs used, `go_cost` the spiking
/// networks with their GO signal and without.
fn held_out_section(
    w: &mut String,
    arms: &[HeldOut],
    ctl: &crate::config::Controllers,
    go_cost: &[GoCost],
    figs: &str,
) {
    let (reacher, jaco) = (&ctl.reacher.snn, &ctl.jaco.snn);
    let cpu = crate::run::ControllerKind::SnnCpu(Default::default());
    let _ = writeln!(
        w,
        "## 7. Held-out movements (ours, not the paper's)\n\n\
         `host experiment suite`'s held-out split: {k} seeded single-joint steps of \
         0.05–1.5 rad on every joint and {r} IK reaches, each followed by a 5 s hold, \
         under every controller on the same window (docs/suite.md defines the \
         metrics). Each cell is median / worst over the split; the parameters \
         were never tuned on these movements. The second table holds the \
         spiking controllers to our acceptance bounds for movements they never \
         saw; a FAIL there is a gap we have not closed yet, not a failed run \
         (the command fails only on the checks at the top of the page). A \
         feedback loop driven by a step target peaks early and tails off (a \
         continuous, critically damped second-order loop scores −0.37 against \
         the minimum-jerk bell by the same measure; section 8 gives every \
         controller a planned reference instead). Reacher's networks have a GO \
         signal (ours, after the GO signal of Bullock and Grossberg's VITE \
         model of reaching): every joint's error current is scaled by one gain, \
         G = min(1, 2t² / (t² + T²)), t since the target changed, fully on after \
         T = {go_s} s on the CPU network and {chip_go_s:.2} s on the chip (`go_ms` and \
         `chip_go_ms` in host/controllers.toml). The joints then start gently, \
         speed up together in proportion to their errors and arrive together, \
         and the speed profile comes close to a bell (under a gain that grows as \
         t², the error falls as exp(−ct³), and that movement's speed scores \
         0.94). It makes the movements slower (the first table below measures \
         it against none on these movements); where a joint's motor units reach their \
         top rate the speed still has a plateau. VITE's own t² / (t² + T²), \
         which keeps rising through the hold, left the chip network firing \
         late corrections there. On the chip the fine motor units' refractory \
         period is now 3 ms instead of 50 ms (at one step every 50 ms they \
         crept the last tenth of a radian at constant speed). Jaco's networks \
         have the same GO signal, T = {jaco_go_s} s on the CPU network and \
         {jaco_chip_go_s} s on the chip, and two more changes of ours make it work \
         there. Large motor units (a size principle): a third unit on each side \
         that hears the ePPC without facilitation or inhibition, stays silent \
         until the ePPC fires near its top rate, and then moves the joint \
         {large} angle steps a spike; the host makes those steps one a \
         millisecond, so the commanded angle never moves more than one step at a \
         time. Without them E's top rate (about 0.5 rad/s) capped every step \
         above about 0.6 rad at a plateau (on the tuning split those scored R² \
         below 0.3 while the reaches scored 0.9). And a stronger error drive, \
         so that a movement started gently still ends before its hold: the CPU \
         network's ePPC gain is {cpu_gain} (1.12 before), the chip's bias \
         encoding {chip_gain} per rad (1.13 before), each with an error deadband \
         of a quarter to a third of an angle step that keeps the stronger drive from \
         dithering at rest, and the leading-joint coupling is half as strong \
         (−0.15), so the subordinate joints are no longer held back until the \
         leader has arrived. With the GO signal alone (2.4 s, the old gains) \
         half of the tuning split's holds failed: its large steps were still \
         arriving when their holds began. The price is Table I: the CPU \
         network's 0.5 rad step is now a bell-shaped movement, not the paper's \
         step response (section 1). \
         On Reacher the 2 % settling of the shorter steps is finer than one angle \
         step (a 0.1 rad step's band is 2 mrad, the chip network's angle step {chip_step:.1} mrad), so a \
         spiking controller that ends within one step may never enter it. \
         Both of Reacher's networks drive the arm with twitches (ours): each \
         spike moves its joint one angle step along a 200 ms minimum-jerk path \
         and stops it, so the arm is still once the network is. The paper's \
         calibrated torque impulse sets a joint moving at about 0.02 rad/s, \
         and the joint coasts the angle step out over about a second (its \
         armature over its damping); with impulses the chip network failed 16 \
         of these 28 holds, moving the end effector by up to 4 mm a spike. The \
         networks' error neurons see each joint where the twitches already \
         under way will leave it (an efference copy, ours), so they send no \
         spike that those in flight already cover: without the copy the CPU \
         network's worst held-out step overshot by a whole angle step. The \
         chip network needed more than the copy: its facilitation module \
         turned one lone ePPC spike into about 15 E spikes, 15 angle steps \
         of overshoot, so (as on Jaco's chip) it takes a weaker \
         facilitation input, a stronger ePPC gain and fine motor units, and \
         its bias encoding has an error deadband of about half an angle step \
         (compiler/netlists/reacher_joint.toml says why).\n",
        k = suite::Size::DEFAULT.steps_per_joint,
        r = suite::Size::DEFAULT.reaches,
        go_s = reacher.go_ms(cpu) / 1e3,
        chip_go_s = reacher.go_ms(crate::run::ControllerKind::SnnChip) / 1e3,
        chip_step = reacher.angle_step(crate::run::ControllerKind::SnnChip) * 1e3,
        jaco_go_s = jaco.go_ms(cpu) / 1e3,
        jaco_chip_go_s = jaco.go_ms(crate::run::ControllerKind::SnnChip) / 1e3,
        large = jaco.cpu.large_unit_steps,
        cpu_gain = jaco.cpu.error_gain,
        chip_gain = jaco.encoding.error_gain,
    );
    let _ = writeln!(
        w,
        "The spiking networks on these movements with their GO signal and with it off \
         (both measured in this run; everything else as shipped):\n\n\
         | arm | network | steps' median 2 % settling, with / without | median min-jerk R², with / without |\n|---|---|---|---|"
    );
    for g in go_cost {
        let _ = writeln!(
            w,
            "| {} | {} | {:.2} s / {:.2} s | {:.2} / {:.2} |",
            g.arm, g.controller, g.step_settling_s.0, g.step_settling_s.1, g.min_jerk_r2.0, g.min_jerk_r2.1
        );
    }
    let _ = writeln!(w);
    arm_tables(w, arms, figs);
}

/// Section 8: the same movements, every controller following a
/// minimum-jerk reference.
fn planned_section(w: &mut String, arms: &[HeldOut], figs: &str) {
    let Some(first) = arms.first() else { return };
    let crate::reference::Reference::MinJerk { base_s, per_rad_s } = first.reference else { return };
    // The median R² of `controller` on `arm`, as the tables below give it.
    let r2 = |arm: &str, controller: &str| {
        arms.iter()
            .filter(|h| h.arm == arm)
            .flat_map(|h| &h.summary)
            .find(|(c, _)| c == controller)
            .and_then(|(_, spreads)| spreads.iter().find(|(k, _)| k == "min_jerk_r2"))
            .map_or(f64::NAN, |(_, s)| s.median)
    };
    // How many reaches `controller` makes more smoothly than the OSC on `arm`.
    let smoother = |arm: &str, controller: &str| {
        arms.iter()
            .filter(|h| h.arm == arm)
            .flat_map(|h| &h.acceptance)
            .find(|(c, _)| c == controller)
            .and_then(|(_, checks)| checks.iter().find(|c| c.name == "reaches: smoother than the OSC"))
            .map_or("none".to_string(), |c| c.value.clone())
    };
    let _ = writeln!(
        w,
        "## 8. Held-out movements toward a minimum-jerk reference (ours, not the paper's)\n\n\
         The same movements, with every controller (the baselines too) given a \
         planned reference instead of the step: a minimum-jerk path from the \
         start to each target, all joints together, lasting {base_s} s plus {per_rad_s} s per \
         radian of the largest joint's distance (`host experiment suite \
         --reference {reference}`; the timing was chosen on Reacher's tuning split). \
         The spiking networks' speed then follows a bell more closely: median R² \
         {rc:.2} (snn-cpu) and {rh:.2} (snn-chip) on Reacher, {jc:.2} and {jh:.2} on \
         Jaco, whose networks were tuned for steps. The bell comes from the plan, \
         not from the networks: the baselines' R² rises with it too (Reacher's \
         joint baseline to {rp:.2}, Jaco's OSC to {jo:.2}), and with the same plan \
         the CPU network is smoother than the OSC on {rs} reaches on Reacher and \
         {js} on Jaco. The GO signal is off toward a planned reference, which \
         starts each movement gently itself. Section 7, toward steps, is the \
         paper's setting and the one its claims are judged on.\n",
        reference = first.reference,
        rc = r2("reacher", "snn-cpu"),
        rh = r2("reacher", "snn-chip"),
        jc = r2("jaco", "snn-cpu"),
        jh = r2("jaco", "snn-chip"),
        rp = r2("reacher", "pid-joint"),
        jo = r2("jaco", "pid"),
        rs = smoother("reacher", "snn-cpu"),
        js = smoother("jaco", "snn-cpu"),
    );
    arm_tables(w, arms, figs);
}

/// Per arm: the key metrics' median and worst, the acceptance criteria and
/// the speed-profile figure.
fn arm_tables(w: &mut String, arms: &[HeldOut], figs: &str) {
    const KEYS: [(&str, &str); 7] = [
        ("settling_2pct_s", "2 % settling (s)"),
        ("overshoot_pct", "overshoot (%)"),
        ("final_distance_m", "final distance (m)"),
        ("rest_ee_pp_m", "rest motion (m)"),
        ("rest_spikes_per_s", "rest spikes/s"),
        ("min_jerk_r2", "min-jerk R²"),
        ("peak_jerk", "filtered peak jerk (m/s³)"),
    ];
    let g = |v: f64| if v.is_finite() { format!("{v:.3}") } else { "never".into() };
    for arm in arms {
        let _ = writeln!(w, "**{}** ({} movements)\n", arm.arm, arm.movements);
        let _ = writeln!(
            w,
            "| controller | {} |\n|---|{}",
            KEYS.iter().map(|k| k.1).collect::<Vec<_>>().join(" | "),
            "---|".repeat(KEYS.len())
        );
        for (controller, spreads) in &arm.summary {
            let cells: Vec<String> = KEYS
                .iter()
                .map(|(key, _)| match spreads.iter().find(|(k, _)| k == key) {
                    Some((_, s)) => format!("{} / {}", g(s.median), g(s.worst)),
                    None => "—".into(),
                })
                .collect();
            let _ = writeln!(w, "| {controller} | {} |", cells.join(" | "));
        }
        acceptance_table(w, &arm.acceptance);
        let _ = writeln!(w, "\n![speed profiles]({figs}/{}/speed_profiles.png)\n", arm.dir);
    }
}

/// The suite's acceptance criteria, one column per spiking controller.
fn acceptance_table(w: &mut String, acceptance: &[(String, Vec<Check>)]) {
    let Some((_, first)) = acceptance.first() else { return };
    let names: Vec<&str> = acceptance.iter().map(|(c, _)| c.as_str()).collect();
    let _ = writeln!(
        w,
        "\n| criterion (held out) | bound | {} |\n|---|---|{}",
        names.join(" | "),
        "---|".repeat(names.len())
    );
    for (k, c) in first.iter().enumerate() {
        let cells: Vec<String> = acceptance
            .iter()
            .map(|(_, checks)| match checks.get(k) {
                Some(x) => {
                    let verdict = bold_failure(x);
                    // A bound that differs per controller (the angle step of
                    // each network) is given with the value it judged.
                    let own = if x.bound == c.bound { String::new() } else { format!(" (bound {})", x.bound) };
                    format!("{verdict} {}{own}", x.value)
                }
                None => "—".into(),
            })
            .collect();
        let _ = writeln!(w, "| {} | {} | {} |", c.name, c.bound, cells.join(" | "));
    }
}

fn smooth_table(w: &mut String, rows: &[SmoothRow]) {
    for row in rows {
        let _ = writeln!(
            w,
            "| {} | {:.2} | {:.3} | {:.2} | {:.3} | {:.3} | {:.4} |",
            row.controller,
            row.peak_jerk,
            row.integrated_squared_jerk,
            row.ldlj,
            row.sparc,
            row.peak_speed,
            row.final_distance_m
        );
    }
}

const TABLE1_NOTES: &str = "\
**Differences.** *PID*: the paper does not say how its PID drove a single \
joint, and abr_control's OSC cannot: it controls the end-effector position, \
and on this step the redundant arm reaches the point with joint 1 about \
0.8 rad short of its target. Our PID row is therefore abr_control's \
joint-space controller, u = M(kp·q̃ − kv·q̇) + bias, with kp and kv fitted \
by the tuning search to the paper's row; it matches by construction, and \
its 2 % settling shows how slowly an overdamped PD creeps in. *SNN (CPU)*: \
no longer the paper's step response. With the GO signal, the large motor \
units and the stronger error drive that bring Jaco's movements close to a \
bell (ours, section 7), this step starts gently, so its 20 % settling comes \
later than the paper's and its 10–90 % rise is shorter; it still ends \
within one angle step of the target. Before those changes this network was \
within 15 % of the paper's rise and settling (636 ms and 690 ms). *SNN (chip)*: the paper's Loihi \
row overshoots 1.7 %, which it puts down to the missing PSI; ours stays \
within the 2 % bound. Its GO signal, large units and stronger encoding are \
the CPU network's counterparts, and the fine motor units (ours) make the \
last single-step corrections.";

const SMOOTH_NOTES: &str = "\
**Differences.** As in the paper, PID's jerk is one spike at the start (its \
torque steps with the target error) that then decays, while the spiking \
controllers' jerk is spread over the movement. Our SNN peak jerk is lower \
than PID's by more than the paper's 19 %, but its integrated squared jerk \
is far higher: every E/F spike steps the commanded angle, and the stiff \
joint tracking (kp 1600 s⁻², set in host/controllers.toml) turns each step into a small jerk pulse. The \
paper compares only the peak. The OSC, with the paper's gains and \
abr_control's per-call integral, is still several centimetres from the \
point after 3 s (docs/plant.md); it overshoots later, so its final \
distance here is not its accuracy.";

/// Whether `f` rises strictly along the ablation's rows (full, no PSI, neither).
fn rises(rows: &[SmoothRow], f: fn(&SmoothRow) -> f64) -> bool {
    rows.windows(2).all(|p| f(&p[0]) < f(&p[1]))
}

/// Which of the paper's ablation orderings the rows (full, no PSI, neither)
/// keep: peak jerk and peak speed rising with each mechanism removed, and
/// which network LDLJ and SPARC (higher is smoother) rank smoothest.
fn ablation_ranking(rows: &[SmoothRow]) -> String {
    let names = ["the full network", "the network without PSI", "the network without either"];
    let rising = |f: fn(&SmoothRow) -> f64| rises(rows, f);
    let holds = |ok: bool| if ok { "holds" } else { "does not hold" };
    let smoothest = |f: fn(&SmoothRow) -> f64| {
        let best = (0..rows.len()).max_by(|&a, &b| f(&rows[a]).total_cmp(&f(&rows[b])));
        best.and_then(|k| names.get(k)).copied().unwrap_or("none")
    };
    format!(
        "**Differences.** The paper's ordering (each mechanism removed raises it) {} for peak jerk \
         and {} for peak speed; LDLJ ranks {} smoothest and SPARC {}.",
        holds(rising(|r| r.peak_jerk)),
        holds(rising(|r| r.peak_speed)),
        smoothest(|r| r.ldlj),
        smoothest(|r| r.sparc),
    )
}

const ABLATION_NOTES: &str = "\
The full \
network's speed rises over about 0.8 s as its GO signal (ours; section 7) \
and facilitation build up, holds a plateau (the motor units' top rate) and \
falls as the error shrinks; it stops at about 2.1 s. Without PSI it rises \
faster; without facilitation as well \
it starts at once, overshoots, and keeps correcting around the target for \
the rest of the run (the later speed peaks). \
One parameter departs from the paper: U_PSI. With the paper's 0.005 the PSI \
neuron, firing at most every other step, keeps g above about 0.87 and PSI \
changes almost nothing; the search raised U_PSI about fivefold (see the \
parameters in results.json). Each of the CPU network's spikes here is a \
twitch (ours): the joint moves one angle step along a 200 ms minimum-jerk \
path and stops, and the network sees the joints through an efference copy \
(ours; section 7). The paper's torque impulse instead coasts out over the \
joint's 1 s time constant (armature 1, damping 1); that smoothed the speed \
into a bell, but kept the arm moving for seconds after the network had \
stopped.";

/// Section 4's reading of the distances at the end of each interval.
fn human_notes(distances: &[f64]) -> String {
    let worst = distances.iter().copied().fold(0.0, f64::max);
    let reach = match worst <= 0.005 {
        true => format!("every target is within {:.0} mm by the end of its interval", (worst * 1e3).ceil()),
        false => format!("the end effector is up to {:.0} mm from a target when its interval ends", worst * 1e3),
    };
    format!(
        "**Differences.** The paper shows slightly curved, sigmoidal paths with points dense near \
         the targets; ours show the same gradual stops, and {reach}. A target not reached in time \
         has the next start from mid-movement, as the paper's protocol allows."
    )
}

const MULTI_NOTES: &str = "\
**Differences.** The chip runs no PSI (as in the paper's deployment), so \
the raster shows ePPC, dPPC, E, F and the fine and large units of joint 1 but no \
PSI row. Each movement ends within about a millimetre of its point. \
After each movement's burst the fine units make a few single-step \
corrections (the lone ticks), and then nothing fires until the next \
point: with the paper's ten compartments a lone ePPC spike set off a \
burst of E spikes through the facilitation module, and the joints \
dithered between movements (section 6 says what changed).";

const TUNING_NOTES: &str = "\
The host-side and CPU-network parameters are in `host/controllers.toml`; \
the chip's are in `compiler/netlists/one_joint.toml` (Jaco's joints) and \
`compiler/netlists/reacher_joint.toml` (Reacher's, ours: the paper uses one \
joint network for both arms). The search is \
`host experiment tune --arm jaco|reacher [--samples N] [--seed S] \
[--controllers FILE] [--steps-per-joint K] [--reaches R]`: a seeded (1+1) \
evolution strategy on log-scaled parameters. For Jaco it covers the two angle steps (the CPU network's and \
the chip's), the chip's bias encoding, the CPU network's gains and weights \
(its fine units' included), and the chip network's PPC and facilitation-leaf decays and its five weights \
(the fine units' included; each candidate is compiled); for Reacher, the angle step behind the \
calibration, the CPU network (PSI included), the chip's angle step, its bias encoding (the \
error deadband included) and the chip network's decays and weights, the last two judged on the movement \
suite's tuning split, never its held-out one. Each candidate runs the \
real experiments above; the loss is zero when every acceptance criterion \
holds with a margin (Table I within 8 %, jerk ratio ≤ 0.7, ablation jerk \
ratios ≥ 1.1, ablation speed ratios ≥ 1.03) and also asks for small final \
errors, a reached multi-point path and a bell-shaped Reacher speed. It \
prints a whole controllers file and the chip values; both were copied into \
the shipped files (the joint baseline's gains from the first Jaco search: \
the loss is a plain sum, and a later search traded some of their fit for \
less dithering). Jaco's chip network then changed by design, not by \
search: the fine motor units, the eightfold ePPC gain with an eighth of \
the weight into the facilitation leaf, and a dPPC → motor weight of 0.2 \
(compiler/netlists/one_joint.toml says why) were chosen on the suite's \
tuning split; a `--samples 150 --seed 1` search from there found no \
better chip values. Three more were then set by hand on a larger draw \
of the tuning split (three steps per joint, fifteen reaches). Jaco's \
joint tracking gains went from 2500/100 to 1600/80, because the stiffer \
tracker passed each spike's step on to the end effector as jerk. The chip \
network got its own angle step, 1.6 mrad (1.65 since, below): its motor units fire at most \
333 times a second, so the step sets its top joint speed (about \
0.53 rad/s), and with the CPU network's 1.53 mrad the largest steps were \
still moving when the 3 s window ended; the CPU network keeps 1.53 mrad, \
which its Table I rise needs. And the CPU network got its fine units \
(weight 0.4 from the ePPC, 50 ms refractory, the chip's values). The starting points came from coarse sweeps over the \
same code: the angle step and the chip's 2 ms refractory period set the \
ramp speed; a 1 s ePPC leak removed the chip's dead zone (with 100 ms a bias \
below 0.01 never fires, and the joints stopped 0.01 rad short) once the \
weight into the facilitation leaf was cut to match; and the velocity \
feed-forward of the joint tracking was removed, because a finite \
difference of the step-wise command put a jerk spike on every spike. The \
paper's own values are kept where it gives them (τ_fac 500 ms, U_fac \
0.005, τ_PSI 50 ms, g_max 1), except Reacher's U_PSI. Reacher's chip network \
started from Jaco's joint values with the dPPC → motor weight raised to 1.5 \
and the chip's velocity gain to 0.5 (a hand sweep showed that its overshoot \
came from weak braking of a torque-driven arm), then ran `--samples 2000 \
--seed 1` and `--samples 1000 --seed 2`. Both arms' losses include the spiking \
controllers on the movement suite's tuning split (overshoot, final distance, \
rest motion and spikes, settling; since the last search below also each \
step's final error beyond one angle step, and each reach's filtered peak \
jerk and LDLJ against the OSC's on the same reach); Jaco's last search was `--samples 300 \
--seed 1` with the joint baseline's gains kept. Last, the CPU network's PPCs \
came to take rectified currents, as the chip's biases already were (a \
converter's rate cannot go below zero; before, the silent side of a pair \
integrated a negative voltage through a long movement and, with its 1 s \
leak, could not correct an overshoot for seconds), and Reacher's CPU \
network was searched again for it (`--samples 2000 --seed 1`); Jaco's kept \
its values. Then Reacher's CPU network moved from the paper's impulses to \
twitches (ours, above) with an angle step of its own and an error deadband \
of about half a step (where one more step would leave the joint further \
from its target); its values come from two searches from a hand start \
(host/controllers.toml gives both), of which only the CPU network's values \
were kept, so that the chip network, its encoding and its 20 mrad impulse \
are as before. A 200 ms twitch, searched the same way, was smoother but \
overshot 5.6 % on the tuning movements. Last, chosen by hand on the \
suite's tuning split with the values kept: the efference copy (ours, \
section 7), then a twitch whose speed is a minimum-jerk bell instead of \
constant, lasting 200 ms instead of 100 ms (smoother than the OSC on 18 \
instead of 15 of the 20 tuning reaches). A `--samples 1500 --seed 1` \
search from there lowered the loss but passed fewer of the tuning split's \
criteria, and was not kept. Then Reacher's chip network moved to the \
same twitches and efference copy, with the changes section 7 describes \
(the fine units, a weaker facilitation input, a stronger ePPC gain, an \
error deadband of about half a step); from a hand start (chip angle step \
5 mrad, ePPC gain 1.79, deadband 2.5 mrad, facilitation weight 0.0021, \
fine weight 0.4) `--samples 600 --seed 1` without the fine units and \
`--samples 1000 --seed 1` with them, of which only the chip's values were \
kept (its angle step, then 6.5 mrad, its encoding and its network). On the \
tuning split it then passed 7 of the 8 criteria, against 5 with the \
impulses. Last, by hand on the tuning split, the chip's facilitation leaf \
got a 50 ms decay instead of the search's 25 ms, with its input weight at \
the chip's smallest (1/1024), so that E's rate ramps up more slowly: on a \
larger draw of the tuning split (8 steps per joint, 40 reaches) smoother \
than the OSC on 34 instead of 30 reaches. And Jaco's chip angle step went \
from 1.6 to 1.65 mrad (a top joint speed of about 0.55 rad/s), on larger \
draws of the tuning split: with 8 steps per joint, the largest steps were \
still arriving when their hold began and failed 1 of 68 holds at 1.6 mrad, \
none at 1.65; with 40 reaches it stayed smoother than the OSC on 36. \
Last, both of Reacher's networks got their GO signal (section 7). The CPU \
network's rise time was chosen by hand on a larger draw of the tuning split \
(8 steps per joint, 40 reaches): 1.2 and 1.5 s left the median R² at 0.79 \
and 0.78, while 1.8 to 2.7 s passed every criterion; 2.4 s was kept. The \
chip network's fine units went from a 50 ms to a 3 ms refractory period, by \
hand, and then `--samples 300 --seed 1 --steps-per-joint 8 --reaches 40`, \
with the median R² now in the loss, set its GO signal, angle step, \
encoding and network; only the chip's values were kept. Section 4's \
targets came every 2 s until then; with the GO signal a reach takes up to \
about 3 s, the suite's movement window, so they now come every 3 s. Last, \
Jaco's networks got the GO signal, large motor units and a stronger error \
drive (section 7), chosen by hand on the suite's tuning split. A first \
sweep on a draw of 3 steps per joint and 15 reaches showed that a GO signal \
alone (0.8–2.4 s, the old gains) either left the median R² at 0.35–0.75 or \
failed up to half the holds, and that a doubled ePPC gain with a 0.5 mrad \
deadband held every hold but left the steps above about 0.6 rad at E's top \
speed. Large units, swept on 8 steps per joint and 40 reaches (weight \
0.015–0.08, 2–8 steps a spike), brought those steps to a bell: 8 steps a \
spike raised the median R² to 0.83 but made the reaches jerkier than the \
OSC on most reaches, 3 kept 32–34 of 40 smoother. The host's one step a \
millisecond for the command then restored the paper's peak-jerk comparison \
(a 3-step jump had made the CPU network's peak jerk 11 % above PID's). Last, \
a grid on 16 steps per joint and 80 reaches (CPU ePPC gain 2.0–2.4, GO \
1.1–1.4 s, large-unit weight 0.06–0.08, fine refractory 30 or 50 ms) kept \
the one with the widest margins on every criterion (median R² 0.82, 68 of \
80 reaches smoother, the worst hold 0.8 mm); the chip's values (GO 1.4 s, \
encoding 1.3 per rad with a 0.4 mrad deadband, large-unit weight 0.1, \
coupling −0.15) passed every criterion on that draw (R² 0.85, 73 of 80 \
smoother).";

#[cfg(test)]
mod tests {
    use super::*;

    fn row(peak_jerk: f64, peak_speed: f64, ldlj: f64, sparc: f64) -> SmoothRow {
        SmoothRow {
            controller: String::new(),
            peak_jerk,
            integrated_squared_jerk: 0.0,
            ldlj,
            sparc,
            peak_speed,
            final_distance_m: 0.0,
        }
    }

    #[test]
    fn the_ablation_ranking_says_what_the_rows_show() {
        let rows = [row(1.0, 0.1, -10.0, -1.7), row(2.0, 0.3, -11.0, -1.5), row(3.0, 0.2, -12.0, -1.6)];
        let s = ablation_ranking(&rows);
        assert!(s.contains("holds for peak jerk and does not hold for peak speed"), "{s}");
        assert!(s.contains("LDLJ ranks the full network smoothest and SPARC the network without PSI"), "{s}");
    }
}
