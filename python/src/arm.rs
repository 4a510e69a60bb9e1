//! The arms and the closed loop from Python: `run` (one movement, as
//! `host run` drives it, over the embedded link) and `experiment` (the
//! paper's experiments, the movement suite).

use std::path::PathBuf;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use host::experiment::{Arm, Bench};
use host::run::{ControllerKind, Trajectory};

use crate::errors;
use crate::image::to_py;

/// A controllers file as last read: its path, (modification time, length)
/// and contents. `joint_biases(..., path=F)` runs once per joint and step,
/// and parsing F each time cost about 130 µs a call.
struct Read {
    path: PathBuf,
    stamp: (std::time::SystemTime, u64),
    controllers: host::config::Controllers,
}

static LAST_READ: std::sync::Mutex<Option<Read>> = std::sync::Mutex::new(None);

fn load_controllers(path: Option<PathBuf>) -> PyResult<host::config::Controllers> {
    let Some(path) = path else { return Ok(host::config::shipped()) };
    let io = |e: std::io::Error| PyValueError::new_err(format!("{}: {e}", path.display()));
    let meta = std::fs::metadata(&path).map_err(io)?;
    let stamp = (meta.modified().map_err(io)?, meta.len());
    let mut last = LAST_READ.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    if let Some(r) = last.as_ref().filter(|r| r.path == path && r.stamp == stamp) {
        return Ok(r.controllers);
    }
    let text = std::fs::read_to_string(&path).map_err(io)?;
    let controllers =
        host::config::Controllers::parse(&text, &path.display().to_string()).map_err(PyValueError::new_err)?;
    *last = Some(Read { path, stamp, controllers });
    Ok(controllers)
}

fn arm_named(name: &str) -> PyResult<Arm> {
    Arm::ALL
        .into_iter()
        .find(|a| a.name() == name)
        .ok_or_else(|| PyValueError::new_err(format!("arm '{name}' is not 'jaco' or 'reacher'")))
}

/// The controller named as on `host run --controller`, with ablations.
fn controller_named(name: &str, ablate: &[String]) -> PyResult<ControllerKind> {
    let kind = host::suite::CONTROLLERS.iter().find(|k| k.name() == name).copied().ok_or_else(|| {
        let names: Vec<_> = host::suite::CONTROLLERS.iter().map(|k| k.name()).collect();
        PyValueError::new_err(format!("controller '{name}' is not one of {}", names.join(", ")))
    })?;
    if ablate.is_empty() {
        return Ok(kind);
    }
    let mut ab = host::snn_cpu::Ablation::default();
    for a in ablate {
        match a.as_str() {
            "psi" => ab.psi = true,
            "facilitation" => ab.facilitation = true,
            _ => return Err(PyValueError::new_err(format!("ablate '{a}' is not 'psi' or 'facilitation'"))),
        }
    }
    match kind {
        ControllerKind::SnnCpu(_) => Ok(ControllerKind::SnnCpu(ab)),
        _ => Err(PyValueError::new_err("ablate applies to controller 'snn-cpu'")),
    }
}

/// Joint targets of N values, each finite.
fn joints<const N: usize>(values: &[f64]) -> PyResult<[f64; N]> {
    let a: [f64; N] = values
        .try_into()
        .map_err(|_| PyValueError::new_err(format!("{} joint targets given; the arm has {N} joints", values.len())))?;
    if let Some(x) = a.iter().find(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!("joint target {x} is not a finite number")));
    }
    Ok(a)
}

fn ee_point(x: &[f64]) -> PyResult<[f64; 3]> {
    let p: [f64; 3] =
        x.try_into().map_err(|_| PyValueError::new_err("an end-effector target is three numbers (x, y, z), m"))?;
    if p.iter().any(|v| !v.is_finite()) {
        return Err(PyValueError::new_err("an end-effector target's coordinates must be finite"));
    }
    Ok(p)
}

fn rows<'py>(py: Python<'py>, rows: &[Vec<f64>], width: usize) -> Bound<'py, PyAny> {
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    Array2::from_shape_vec((rows.len(), width), flat).expect("rows of equal width").into_pyarray(py).into_any()
}

fn trajectory<'py>(
    py: Python<'py>,
    rec: Trajectory,
    metrics: &host::run::Metrics,
    n: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t", PyArray1::from_vec(py, rec.t))?;
    d.set_item("q", rows(py, &rec.q, n))?;
    d.set_item("qd", rows(py, &rec.qd, n))?;
    let ee: Vec<Vec<f64>> = rec.ee.iter().map(|p| p.to_vec()).collect();
    d.set_item("ee", rows(py, &ee, 3))?;
    d.set_item("command", rows(py, &rec.command, n))?;
    d.set_item("target", rows(py, &rec.target_now, n))?;
    d.set_item("ee_goal", rec.ee_goal.to_vec())?;
    let spikes: Vec<i64> = rec.spikes.iter().flat_map(|&(s, p, c)| [i64::from(s), p as i64, i64::from(c)]).collect();
    let spikes = Array2::from_shape_vec((rec.spikes.len(), 3), spikes).expect("three columns");
    d.set_item("spikes", spikes.into_pyarray(py))?;
    d.set_item("probes", rec.probes)?;
    d.set_item("chip_latency_ps", rec.chip_latency_ps)?;
    d.set_item("chip_energy_fj", rec.chip_energy_fj)?;
    d.set_item("metrics", to_py(py, metrics)?)?;
    Ok(d)
}

/// Runs one movement through the closed loop, as `host run` does with the
/// embedded chip, and returns the trajectory as arrays.
///
/// `arm`: `"jaco"` or `"reacher"`; `controller`: `"snn-chip"`, `"snn-cpu"`,
/// `"pid"` or `"pid-joint"`. The target is `targets` (joint angles, rad),
/// or `ee_target` (x, y, z in m, through inverse kinematics), or by default
/// the paper's step (Jaco: joint 1 by 0.5 rad; Reacher: shoulder to 0.5
/// rad). `seconds` defaults to 3. `controllers` is a controllers file
/// (default: the shipped parameters). `ablate` lists mechanisms removed from
/// `snn-cpu` (`"psi"`, `"facilitation"`). `reference` is what the
/// controller follows towards the target: `"step"` (the target at once, the
/// default) or `"min-jerk"` / `"min-jerk:BASE_S,PER_RAD_S"` (a planned
/// minimum-jerk path, as `host run --reference`).
///
/// Returns a dict: `t` (n,), `q`, `qd`, `command`, `target` (n, joints),
/// `ee` (n, 3), `ee_goal`, `spikes` (m, 3: step, probe, count), `probes`,
/// `chip_latency_ps`, `chip_energy_fj` and `metrics` (as `metrics.json`).
#[pyfunction]
#[pyo3(signature = (arm = "jaco", controller = "snn-chip", targets = None, ee_target = None, seconds = 3.0,
                    controllers = None, ablate = Vec::new(), reference = "step"))]
#[allow(clippy::too_many_arguments)]
pub fn run<'py>(
    py: Python<'py>,
    arm: &str,
    controller: &str,
    targets: Option<Vec<f64>>,
    ee_target: Option<Vec<f64>>,
    seconds: f64,
    controllers: Option<PathBuf>,
    ablate: Vec<String>,
    reference: &str,
) -> PyResult<Bound<'py, PyDict>> {
    if !(seconds > 0.0 && seconds <= 300.0) {
        return Err(PyValueError::new_err(format!("seconds must be in (0, 300], not {seconds}")));
    }
    if targets.is_some() && ee_target.is_some() {
        return Err(PyValueError::new_err("give targets or ee_target, not both"));
    }
    let kind = controller_named(controller, &ablate)?;
    let ctl = load_controllers(controllers)?;
    let arm = arm_named(arm)?;
    let host_err = |e: host::run::HostError| errors::chip(e);
    let reference = reference_named(reference)?;
    let bench = py.detach(|| Bench::new(ctl)).map_err(host_err)?.with_reference(reference);
    match arm {
        Arm::Jaco => {
            let start = plant::arms::JACO_START;
            let goal = match (&targets, &ee_target) {
                (Some(t), _) => joints::<6>(t)?,
                (_, Some(x)) => host::targets::jaco_ik(ee_point(x)?, start).map_err(host_err)?,
                _ => {
                    let mut g = start;
                    g[0] += host::experiment::TABLE1_STEP_RAD;
                    g
                }
            };
            let rec = py.detach(|| bench.jaco(kind, &vec![(0.0, goal)], seconds)).map_err(host_err)?;
            let m = bench.jaco_metrics(&rec);
            trajectory(py, rec, &m, 6)
        }
        Arm::Reacher => {
            let goal = match (&targets, &ee_target) {
                (Some(t), _) => joints::<2>(t)?,
                (_, Some(x)) => host::targets::reacher_ik(ee_point(x)?, [0.0, 0.0]).map_err(host_err)?,
                _ => [0.5, 0.0],
            };
            let rec = py.detach(|| bench.reacher(kind, &vec![(0.0, goal)], seconds)).map_err(host_err)?;
            let m = bench.reacher_metrics(&rec);
            trajectory(py, rec, &m, 2)
        }
    }
}

/// Runs an experiment, as `host experiment` does, writing its files into
/// `out`, and returns its results as a dict.
///
/// `"paper"`: every experiment of the paper (results.json, figures and the
/// page results.md in `out`). `"suite"`: the movement suite of `arm` on
/// `split` (`"tune"` or `"held-out"`) for `controllers_list` (default: all
/// four), toward `reference` (as in [`run`]), returning its summary and
/// rows.
#[pyfunction]
#[pyo3(signature = (which, out, arm = "jaco", split = "held-out", controller = Vec::new(), controllers = None,
                    reference = "step"))]
#[allow(clippy::too_many_arguments)]
pub fn experiment<'py>(
    py: Python<'py>,
    which: &str,
    out: PathBuf,
    arm: &str,
    split: &str,
    controller: Vec<String>,
    controllers: Option<PathBuf>,
    reference: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let host_err = |e: host::run::HostError| errors::chip(e);
    let reference = reference_named(reference)?;
    if which == "paper" && reference != host::reference::Reference::Step {
        return Err(PyValueError::new_err("the paper's experiments run toward steps; reference applies to 'suite'"));
    }
    let bench = {
        let ctl = load_controllers(controllers)?;
        py.detach(|| Bench::new(ctl)).map_err(host_err)?.with_reference(reference)
    };
    match which {
        "paper" => {
            let (results, _) = py
                .detach(|| -> Result<_, host::run::HostError> {
                    let (results, runs) = host::results::run_all(&bench, &out, &mut |_| {})?;
                    host::results::write(&out, Some(&out.join("results.md")), &results, &runs)?;
                    Ok((results, ()))
                })
                .map_err(host_err)?;
            to_py(py, &results)
        }
        "suite" => {
            let arm = arm_named(arm)?;
            let split = match split {
                "tune" => host::suite::Split::Tune,
                "held-out" => host::suite::Split::HeldOut,
                _ => return Err(PyValueError::new_err(format!("split '{split}' is not 'tune' or 'held-out'"))),
            };
            let kinds: Vec<ControllerKind> = if controller.is_empty() {
                host::suite::CONTROLLERS.to_vec()
            } else {
                controller.iter().map(|c| controller_named(c, &[])).collect::<PyResult<_>>()?
            };
            let size = host::suite::Size::DEFAULT;
            let result = py
                .detach(|| host::suite::run(&bench, arm, split, size, &kinds, &out, &mut |_| {}))
                .map_err(host_err)?;
            to_py(py, &result)
        }
        _ => Err(PyValueError::new_err(format!("experiment '{which}' is not 'paper' or 'suite'"))),
    }
}

/// `reference` parsed as `host run --reference` parses it.
fn reference_named(reference: &str) -> PyResult<host::reference::Reference> {
    reference.parse().map_err(|e: String| PyValueError::new_err(format!("reference {e}")))
}

/// The controllers' parameters (host/controllers.toml, or the file at
/// `path`) as a dict: per arm, the joint-space PID gains and the SNN's
/// settings (angle step, encoding gains, the CPU network's weights).
#[pyfunction]
#[pyo3(signature = (path = None))]
pub fn controllers<'py>(py: Python<'py>, path: Option<PathBuf>) -> PyResult<Bound<'py, PyAny>> {
    to_py(py, &load_controllers(path)?)
}

/// The four PPC biases of one joint of `arm`'s chip network as `host run`
/// encodes them (the controllers' `snn.encoding`, or that of the file at
/// `path`), for a joint `error_rad` from its goal (the GO signal already
/// applied) moving at `velocity` rad/s, in an image of `scale` integer
/// units per voltage unit (`Image.report()["scale"]`). Returns the
/// (mantissa, exponent) of ePPC+, ePPC−, dPPC+ and dPPC−, in that order.
#[pyfunction]
#[pyo3(signature = (error_rad, velocity, scale, arm = "reacher", path = None))]
pub fn joint_biases(
    error_rad: f64,
    velocity: f64,
    scale: f64,
    arm: &str,
    path: Option<PathBuf>,
) -> PyResult<Vec<(i32, u32)>> {
    for (name, v) in [("error_rad", error_rad), ("velocity", velocity)] {
        if !v.is_finite() {
            return Err(PyValueError::new_err(format!("{name} must be finite, not {v}")));
        }
    }
    if !(scale.is_finite() && scale > 0.0) {
        return Err(PyValueError::new_err(format!("scale must be finite and positive, not {scale}")));
    }
    let ctl = load_controllers(path)?;
    let tuning = ctl.arm(arm_named(arm)?);
    let encoding = host::encode::Encoding { scale, ..tuning.snn.encoding };
    Ok(encoding.joint_biases(error_rad, velocity).to_vec())
}

/// The controllers' GO signal `since_s` seconds after a new target, for a
/// rise time of `rise_ms` (`go_ms` or `chip_go_ms` in the controllers):
/// min(1, 2t² / (t² + T²)), the gain on every joint's error as `host run`
/// applies it; 1 when `rise_ms` is 0 (no GO signal).
#[pyfunction]
pub fn go_gain(since_s: f64, rise_ms: f64) -> PyResult<f64> {
    if !since_s.is_finite() {
        return Err(PyValueError::new_err(format!("since_s must be finite, not {since_s}")));
    }
    let max = host::config::MAX_GO_MS;
    if !(0.0..=max).contains(&rise_ms) {
        return Err(PyValueError::new_err(format!("rise_ms must be in 0..={max} ms, not {rise_ms}")));
    }
    Ok(host::encode::go_gain(since_s, rise_ms))
}

/// The rise time, ms, of the GO signal of `controller`'s network on `arm`
/// as `host run` picks it: the chip network's `chip_go_ms` where the
/// controllers (or the file at `path`) give one, `go_ms` otherwise; 0 for
/// none.
#[pyfunction]
#[pyo3(signature = (controller = "snn-chip", arm = "reacher", path = None))]
pub fn go_rise_ms(controller: &str, arm: &str, path: Option<PathBuf>) -> PyResult<f64> {
    let kind = controller_named(controller, &[])?;
    let arm = arm_named(arm)?;
    Ok(load_controllers(path)?.arm(arm).snn.go_ms(kind))
}

/// What one E/F spike of Reacher's network does to its joint, as `host run
/// --arm reacher` drives the arm (the chip network's shipped angle step and
/// twitch, or `angle_step_rad` and `twitch_ms`; `twitch_ms = 0` is the
/// paper's one-step impulse). Returns a dict: `dt_s` (the plant step),
/// `torque_nm` (steps, 2): per plant step from the spike's, the torque on
/// the spiking joint, and `remaining` (steps, 2): the fraction of the angle
/// step the joint has still to move after that step (an efference copy).
#[pyfunction]
#[pyo3(signature = (angle_step_rad = None, twitch_ms = None))]
pub fn reacher_twitch<'py>(
    py: Python<'py>,
    angle_step_rad: Option<f64>,
    twitch_ms: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let shipped = host::config::shipped().reacher.snn;
    let step = angle_step_rad.unwrap_or(shipped.angle_step(ControllerKind::SnnChip));
    let twitch = twitch_ms.unwrap_or(shipped.twitch_ms(ControllerKind::SnnChip));
    if !(step.is_finite() && step > 0.0 && step < 1.0) {
        return Err(PyValueError::new_err(format!("angle_step_rad must be in (0, 1) rad, not {step}")));
    }
    let max = host::config::MAX_TWITCH_MS;
    if !(0.0..=max).contains(&twitch) {
        return Err(PyValueError::new_err(format!("twitch_ms must be in 0..={max} ms, not {twitch}")));
    }
    let t =
        py.detach(|| host::run::calibrate_reacher(step, twitch)).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let rows = |v: &[[f64; 2]]| Array2::from_shape_fn((v.len(), 2), |(k, j)| v[k][j]).into_pyarray(py);
    let d = PyDict::new(py);
    d.set_item("dt_s", plant::arms::reacher().timestep)?;
    d.set_item("angle_step_rad", step)?;
    d.set_item("twitch_ms", twitch)?;
    d.set_item("torque_nm", rows(&t.profile_nm))?;
    d.set_item("remaining", rows(&t.remaining))?;
    Ok(d)
}
