//! The `Chip` class: an emulated board loaded with an image, stepped from
//! Python, with probes returned as NumPy arrays.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::{Mutex, MutexGuard};

use chip::types::{BiasExp, BiasMant};
use chip::{AxonAddr, CoreAddr, CxAddr, Field};

use crate::errors;
use crate::image::{resolve_names, to_py, Image};

/// Most steps one `run` may probe, so that a probe's arrays are bounded.
const MAX_PROBE_VALUES: u64 = 1 << 31;

/// An emulated board loaded with an image.
///
/// `Chip(image, threads=1, timing=None)`: `image` is an `Image` or the path
/// of an image file; `threads` steps large networks in parallel (the
/// results do not depend on it); `timing` turns the time and energy model
/// on with a cost table (`"davies2018"` or `"sana-fe"`).
#[pyclass(module = "chipemu")]
pub struct Chip {
    chip: Mutex<chip::Chip>,
}

/// A compartment named by a string (a name in the image or `chip:core:cx`)
/// or a (chip, core, cx) tuple.
fn cx_addr(image: &chip::Image, cx: &Bound<'_, PyAny>) -> PyResult<CxAddr> {
    if let Ok((c, k, i)) = cx.extract::<(u16, u8, u16)>() {
        return Ok(CxAddr::new(c, k, i));
    }
    let name: String =
        cx.extract().map_err(|_| PyTypeError::new_err("a compartment is a name or a (chip, core, cx) tuple"))?;
    match chip::probe::resolve(image, &name) {
        Ok(p) if p.len() == 1 => Ok(p[0].cx),
        Ok(_) => Err(PyValueError::new_err(format!("'{name}' names more than one compartment"))),
        Err(e) => Err(pyo3::exceptions::PyKeyError::new_err(e)),
    }
}

/// The compartments a probe argument names: `"all"`, one name or address, a
/// population's name (all of `name[i]`), or a list of these.
fn probe_targets(image: &chip::Image, probe: &Bound<'_, PyAny>) -> PyResult<Vec<CxAddr>> {
    let one = |p: &Bound<'_, PyAny>| -> PyResult<Vec<CxAddr>> {
        if let Ok(name) = p.extract::<String>() {
            let pop = resolve_names(image, &name);
            if !pop.is_empty() {
                return Ok(pop);
            }
            return chip::probe::resolve(image, &name)
                .map(|v| v.into_iter().map(|p| p.cx).collect())
                .map_err(pyo3::exceptions::PyKeyError::new_err);
        }
        Ok(vec![cx_addr(image, p)?])
    };
    if probe.extract::<String>().is_ok() || probe.extract::<(u16, u8, u16)>().is_ok() {
        return one(probe);
    }
    let mut out = Vec::new();
    for p in probe.try_iter()? {
        out.extend(one(&p?)?);
    }
    Ok(out)
}

fn field(name: &str) -> PyResult<Field> {
    match name {
        "u" => Ok(Field::U),
        "v" => Ok(Field::V),
        "spikes" => Ok(Field::Spike),
        _ => Err(PyValueError::new_err(format!("probe field '{name}' is not one of 'u', 'v', 'spikes'"))),
    }
}

impl Chip {
    /// The chip, for methods that only read.
    fn c(&self) -> MutexGuard<'_, chip::Chip> {
        self.chip.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The chip, for methods that change it.
    fn m(&mut self) -> &mut chip::Chip {
        self.chip.get_mut().unwrap_or_else(|e| e.into_inner())
    }
}

#[pymethods]
impl Chip {
    #[new]
    #[pyo3(signature = (image, threads = 1, timing = None))]
    fn new(image: &Bound<'_, PyAny>, threads: usize, timing: Option<&str>) -> PyResult<Self> {
        let image = match image.cast::<Image>() {
            Ok(i) => i.get().image.clone(),
            Err(_) => {
                let path: std::path::PathBuf = image
                    .extract()
                    .map_err(|_| PyTypeError::new_err("Chip(image): an Image or the path of an image file"))?;
                chip::Image::load(&path).map_err(errors::chip)?
            }
        };
        if !(1..=256).contains(&threads) {
            return Err(PyValueError::new_err(format!("threads must be 1 to 256, not {threads}")));
        }
        let mut chip = chip::Chip::new(&image, &chip::SnipRegistry::builtin()).map_err(errors::chip)?;
        chip.set_threads(threads);
        let mut c = Chip { chip: Mutex::new(chip) };
        c.set_timing(timing)?;
        Ok(c)
    }

    /// Turns the time and energy model on with a cost table
    /// (`"davies2018"`, `"sana-fe"`), or off with None.
    #[pyo3(signature = (table = None))]
    fn set_timing(&mut self, table: Option<&str>) -> PyResult<()> {
        let t = match table {
            None => None,
            Some(name) => Some(chip::timing::CostTable::named(name).ok_or_else(|| {
                PyValueError::new_err(format!("no cost table '{name}'; there are 'davies2018' and 'sana-fe'"))
            })?),
        };
        self.m().set_timing(t);
        Ok(())
    }

    /// Threads that step the board (results do not depend on it).
    fn set_threads(&mut self, threads: usize) -> PyResult<()> {
        if !(1..=256).contains(&threads) {
            return Err(PyValueError::new_err(format!("threads must be 1 to 256, not {threads}")));
        }
        self.m().set_threads(threads);
        Ok(())
    }

    /// The image the chip runs.
    #[getter]
    fn image(&self) -> Image {
        Image { image: self.c().image().clone(), discretization: None }
    }

    /// Steps run since loading or the last reset.
    #[getter]
    fn time(&self) -> u32 {
        self.c().time()
    }

    /// Compartments on the board.
    #[getter]
    fn n_compartments(&self) -> usize {
        self.c().n_compartments()
    }

    /// Runs one timestep.
    fn step(&mut self, py: Python<'_>) -> PyResult<()> {
        py.detach(|| self.m().step()).map_err(errors::chip)
    }

    /// Runs `steps` timesteps. With `probe` (a list of compartment names,
    /// addresses or population names, or `"all"`), returns a dict of
    /// (steps, k) int32 arrays, one per field in `fields` (`u`, `v`,
    /// `spikes`), row t holding the state after step t + 1 of this run;
    /// without, returns None.
    #[pyo3(signature = (steps, probe = None, fields = vec!["u".to_string(), "v".to_string(), "spikes".to_string()]),
           text_signature = "(self, steps, probe=None, fields=('u', 'v', 'spikes'))")]
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        steps: u32,
        probe: Option<&Bound<'py, PyAny>>,
        fields: Vec<String>,
    ) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(probe) = probe else {
            py.detach(|| self.m().run(steps)).map_err(errors::chip)?;
            return Ok(None);
        };
        let targets = probe_targets(self.m().image(), probe)?;
        let sampler = self.m().sampler(&targets).map_err(errors::chip)?;
        let fields: Vec<(String, Field)> =
            fields.into_iter().map(|f| field(&f).map(|x| (f, x))).collect::<PyResult<_>>()?;
        let k = targets.len();
        let values = u64::from(steps) * k as u64 * fields.len() as u64;
        if values > MAX_PROBE_VALUES {
            return Err(PyValueError::new_err(format!(
                "{steps} steps × {k} compartments × {} fields is {values} values; one run probes at most \
                 {MAX_PROBE_VALUES} (run in parts)",
                fields.len()
            )));
        }
        let n = steps as usize;
        let mut data: Vec<Vec<i32>> = fields.iter().map(|_| vec![0; n * k]).collect();
        let chip = self.m();
        py.detach(|| -> Result<(), chip::SnipFault> {
            for t in 0..n {
                chip.step()?;
                for ((_, f), out) in fields.iter().zip(&mut data) {
                    chip.sample(&sampler, *f, &mut out[t * k..(t + 1) * k]);
                }
            }
            Ok(())
        })
        .map_err(errors::chip)?;
        let out = PyDict::new(py);
        for ((name, _), values) in fields.iter().zip(data) {
            let a = Array2::from_shape_vec((n, k), values).expect("n · k values");
            out.set_item(name, a.into_pyarray(py))?;
        }
        Ok(Some(out))
    }

    /// Returns the chip to the state just after loading its image.
    fn reset(&mut self) {
        self.m().reset();
    }

    /// A compartment's current u (by name or (chip, core, cx)).
    fn u(&self, cx: &Bound<'_, PyAny>) -> PyResult<i32> {
        let c = self.c();
        c.u(cx_addr(c.image(), cx)?).map_err(errors::chip)
    }

    /// A compartment's voltage v.
    fn v(&self, cx: &Bound<'_, PyAny>) -> PyResult<i32> {
        let c = self.c();
        c.v(cx_addr(c.image(), cx)?).map_err(errors::chip)
    }

    /// Whether a compartment spiked in the last step.
    fn spiked(&self, cx: &Bound<'_, PyAny>) -> PyResult<bool> {
        let c = self.c();
        c.spiked(cx_addr(c.image(), cx)?).map_err(errors::chip)
    }

    /// A compartment's spike counter since loading.
    fn spike_count(&self, cx: &Bound<'_, PyAny>) -> PyResult<u32> {
        let c = self.c();
        c.spike_count(cx_addr(c.image(), cx)?).map_err(errors::chip)
    }

    /// Writes a compartment's bias registers (mantissa ±4095, exponent
    /// 0–7); effective from the next step.
    #[pyo3(signature = (cx, mant, exp = 0))]
    fn set_bias(&mut self, cx: &Bound<'_, PyAny>, mant: i64, exp: i64) -> PyResult<()> {
        let addr = cx_addr(self.m().image(), cx)?;
        let m = i16::try_from(mant).ok().and_then(|m| BiasMant::new(m).ok());
        let e = u8::try_from(exp).ok().and_then(|e| BiasExp::new(e).ok());
        let (Some(m), Some(e)) = (m, e) else {
            return Err(PyValueError::new_err(format!(
                "bias mantissa {mant}, exponent {exp}: the registers hold ±4095 and 0–7"
            )));
        };
        self.m().set_bias(addr, m, e).map_err(errors::chip)
    }

    /// Sends a spike into input axon (chip, core, axon): it reaches the
    /// targets in the next step (plus the synapse delay).
    fn inject(&mut self, axon: (u16, u8, u16)) -> PyResult<()> {
        let a = AxonAddr { core: CoreAddr::new(axon.0, axon.1), axon: axon.2 };
        self.m().inject(a).map_err(errors::chip)
    }

    /// Writes a message (a sequence of 32-bit words) to a host → chip channel.
    fn write_channel(&mut self, name: &str, message: Vec<u32>) -> PyResult<()> {
        self.m().write_channel(name, &message).map_err(errors::chip)
    }

    /// Reads the next message of a chip → host channel as a uint32 array,
    /// or None if there is none.
    fn read_channel<'py>(&mut self, py: Python<'py>, name: &str) -> PyResult<Option<Bound<'py, PyArray1<u32>>>> {
        let m = self.m().read_channel(name).map_err(errors::chip)?;
        Ok(m.map(|m| m.into_pyarray(py)))
    }

    /// The last step's modelled time and energy per phase (ps, fJ) as a
    /// dict, or None with timing off.
    fn step_timing<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.c().step_timing().map(|t| to_py(py, t)).transpose()
    }

    /// The modelled totals since timing was turned on: the summed phases
    /// as a dict with `steps` added, or None with timing off.
    fn timing_totals<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        let c = self.c();
        let Some((t, steps)) = c.timing_totals() else { return Ok(None) };
        let d = to_py(py, t)?;
        d.set_item("steps", steps)?;
        Ok(Some(d))
    }

    /// Per-core modelled spiking phase of the last step, a list of dicts.
    fn core_timings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.c().core_timings())
    }

    /// (spikes, synaptic operations) over the board in the last step.
    fn activity(&self) -> (u64, u64) {
        self.c().activity()
    }

    /// Memory the emulator holds for this board, a dict of byte counts.
    fn memory<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let m = self.c().memory();
        let d = PyDict::new(py);
        d.set_item("compartments", m.compartments)?;
        d.set_item("synapses", m.synapses)?;
        d.set_item("state_bytes", m.state_bytes)?;
        d.set_item("config_bytes", m.config_bytes)?;
        d.set_item("synapse_bytes", m.synapse_bytes)?;
        d.set_item("bytes_per_compartment", m.bytes_per_compartment())?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let c = self.c();
        format!("<chipemu.Chip '{}': {} compartments, step {}>", c.image().name, c.n_compartments(), c.time())
    }
}

/// A network of the chip's benchmarks as an image: `"jaco60"`, `"chip128"`
/// (a full chip, 131,072 compartments), `"facilitation"` or `"random:N"`
/// (N compartments, fan-out 10, seed 1), as `chipemu bench --workload`.
#[pyfunction]
pub fn benchmark_network(name: &str) -> PyResult<Image> {
    let image = match name {
        "jaco60" => chip::networks::jaco60(),
        "chip128" => chip::networks::chip128(),
        "facilitation" => chip::networks::facilitation(),
        _ => match name.strip_prefix("random:").map(str::parse::<usize>) {
            Some(Ok(n)) if (1..=1 << 20).contains(&n) => chip::networks::random(n, 1),
            _ => {
                return Err(PyValueError::new_err(format!(
                    "no benchmark network '{name}'; there are jaco60, chip128, facilitation and random:N (N ≤ 1048576)"
                )))
            }
        },
    };
    Ok(Image { image, discretization: None })
}

/// The Rust side of the probe benchmark: loads `image`, runs `steps` steps
/// reading `field` of every compartment after each into one buffer, as a
/// Rust program would with `Chip::sampler` and `Chip::sample`, and returns
/// the seconds the steps took (loading excluded).
#[pyfunction]
#[pyo3(signature = (image, steps, field = "v", threads = 1))]
pub fn probe_benchmark_rust(
    py: Python<'_>,
    image: PyRef<'_, Image>,
    steps: u32,
    field: &str,
    threads: usize,
) -> PyResult<f64> {
    let f = self::field(field)?;
    let mut c = chip::Chip::new(&image.image, &chip::SnipRegistry::builtin()).map_err(errors::chip)?;
    c.set_threads(threads.clamp(1, 256));
    let all: Vec<CxAddr> = c.compartments().collect();
    let sampler = c.sampler(&all).map_err(errors::chip)?;
    let n = steps as usize;
    py.detach(|| -> Result<f64, chip::SnipFault> {
        let start = std::time::Instant::now();
        let mut out = vec![0i32; n * all.len()];
        for t in 0..n {
            c.step()?;
            c.sample(&sampler, f, &mut out[t * all.len()..(t + 1) * all.len()]);
        }
        std::hint::black_box(&out);
        Ok(start.elapsed().as_secs_f64())
    })
    .map_err(errors::chip)
}
