//! The host–chip link from Python: `IpcLink` (a running `chipemu serve`)
//! and `EmbeddedLink` (the chip in this process), exchanging bias frames
//! for spike counts exactly as the Rust host does.

use std::path::PathBuf;
use std::sync::Mutex;

use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::{PyKeyError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use chip::link::frame::{BiasEntry, BiasFrame, SpikeFrame, MAX_BIASES};
use chip::link::Link;

use crate::errors;
use crate::image::Image;

/// The image's ports, resolved for building frames.
struct Ports {
    /// Bias port names and address words, in port order.
    bias: Vec<(String, u32)>,
    /// Spike probe names, in probe order.
    probes: Vec<String>,
    seq: u32,
    last: Option<SpikeFrame>,
}

impl Ports {
    fn new(image: &chip::Image) -> PyResult<Self> {
        chip::link::check_image(image).map_err(errors::link)?;
        if image.bias_ports.len() > MAX_BIASES {
            return Err(errors::link(format!(
                "image '{}' has {} bias ports; a frame carries {MAX_BIASES}",
                image.name,
                image.bias_ports.len()
            )));
        }
        Ok(Ports {
            bias: image.bias_ports.iter().map(|s| (s.name.clone(), s.cx.to_word())).collect(),
            probes: image.spike_probes.iter().map(|s| s.name.clone()).collect(),
            seq: 0,
            last: None,
        })
    }

    /// A frame from `biases`: one mantissa per bias port in port order (a
    /// sequence or int array), or a dict from port name to mantissa.
    fn frame(&mut self, biases: &Bound<'_, PyAny>, exp: &Bound<'_, PyAny>, steps: u32) -> PyResult<BiasFrame> {
        let entry = |cx: u32, mant: i64, exp: i64| -> PyResult<BiasEntry> {
            if mant.abs() > i64::from(chip::spec::BIAS_MANT_MAX) {
                return Err(PyValueError::new_err(format!("bias mantissa {mant} is outside ±4095")));
            }
            if !(0..=i64::from(chip::spec::BIAS_EXP_MAX)).contains(&exp) {
                return Err(PyValueError::new_err(format!("bias exponent {exp} is outside 0–7")));
            }
            Ok(BiasEntry { cx, mant: mant as i32, exp: exp as u32 })
        };
        // Mantissas (and exponents) per port, in the order of `cxs`.
        let (cxs, mants): (Vec<u32>, Vec<i64>) = if let Ok(d) = biases.cast::<PyDict>() {
            let mut pairs = Vec::with_capacity(d.len());
            for (k, v) in d.iter() {
                let name: String = k.extract()?;
                let cx = self.bias.iter().find(|(n, _)| *n == name).map(|p| p.1).ok_or_else(|| {
                    PyKeyError::new_err(format!("'{name}' is not a bias port; the ports are {:?}", self.names()))
                })?;
                pairs.push((cx, v.extract::<i64>()?));
            }
            pairs.into_iter().unzip()
        } else {
            let values = ints(biases)?;
            if values.len() != self.bias.len() {
                return Err(PyValueError::new_err(format!(
                    "{} biases given; the image has {} bias ports",
                    values.len(),
                    self.bias.len()
                )));
            }
            (self.bias.iter().map(|p| p.1).collect(), values)
        };
        let exps = match exp.extract::<i64>() {
            Ok(e) => vec![e; mants.len()],
            Err(_) => ints(exp)?,
        };
        if exps.len() != mants.len() {
            return Err(PyValueError::new_err(format!("{} exponents given for {} biases", exps.len(), mants.len())));
        }
        let entries =
            cxs.iter().zip(&mants).zip(&exps).map(|((&c, &m), &e)| entry(c, m, e)).collect::<PyResult<Vec<_>>>()?;
        self.seq = self.seq.wrapping_add(1);
        Ok(BiasFrame::new(self.seq, steps, &entries))
    }

    fn names(&self) -> Vec<&str> {
        self.bias.iter().map(|(n, _)| n.as_str()).collect()
    }

    /// Sends `frame` through `round_trip` and returns the spike counts.
    fn exchange<'py>(
        &mut self,
        py: Python<'py>,
        frame: &BiasFrame,
        round_trip: impl FnOnce(&BiasFrame) -> Result<SpikeFrame, chip::link::LinkError>,
    ) -> PyResult<Bound<'py, PyArray1<u32>>> {
        let reply = round_trip(frame).map_err(errors::link)?;
        self.last = Some(reply);
        Ok(PyArray1::from_slice(py, reply.counts()))
    }
}

/// The methods both link classes share, after each one's constructor.
/// Integers from an int64 array or any sequence of ints.
fn ints(x: &Bound<'_, PyAny>) -> PyResult<Vec<i64>> {
    match x.extract::<PyReadonlyArray1<'_, i64>>() {
        Ok(a) => Ok(a.as_slice()?.to_vec()),
        Err(_) => x.extract(),
    }
}

macro_rules! link_class {
    ($ty:ident, $new:item) => {
        #[pymethods]
        impl $ty {
            $new

            /// Applies biases, runs `steps` timesteps and returns the spike
            /// count of every spike probe over them (uint32, probe order).
            /// `biases`: one mantissa per bias port in port order, or a dict
            /// from port name to mantissa for some of them; `exp` is the
            /// bias exponent of them all, or one per bias in the same order.
            #[pyo3(signature = (biases, exp = None, steps = 1))]
            fn exchange<'py>(
                &mut self,
                py: Python<'py>,
                biases: &Bound<'py, PyAny>,
                exp: Option<&Bound<'py, PyAny>>,
                steps: u32,
            ) -> PyResult<Bound<'py, PyArray1<u32>>> {
                let zero = 0i64.into_pyobject(py)?.into_any();
                let frame = self.ports.frame(biases, exp.unwrap_or(&zero), steps)?;
                let link = &mut self.link;
                self.ports.exchange(py, &frame, |f| Self::round_trip(py, link, f))
            }

            /// Returns the chip to the state just after loading its image.
            fn reset(&mut self) -> PyResult<()> {
                self.link().reset().map_err(errors::link)
            }

            /// Bias port names, in the order `exchange` takes them.
            #[getter]
            fn bias_ports(&self) -> Vec<String> {
                self.ports.bias.iter().map(|(n, _)| n.clone()).collect()
            }

            /// Spike probe names, in the order `exchange` returns them.
            #[getter]
            fn spike_probes(&self) -> Vec<String> {
                self.ports.probes.clone()
            }

            /// The chip's step counter after the last frame.
            #[getter]
            fn time_step(&self) -> Option<u32> {
                self.ports.last.map(|r| r.time_step)
            }

            /// Modelled chip time of the last frame, ps (0 with timing off).
            #[getter]
            fn latency_ps(&self) -> Option<u64> {
                self.ports.last.map(|r| r.latency_ps)
            }

            /// Modelled chip energy of the last frame, fJ (0 with timing off).
            #[getter]
            fn energy_fj(&self) -> Option<u64> {
                self.ports.last.map(|r| r.energy_fj)
            }
        }
    };
}

/// The host's end of the link to a running `chipemu serve --board BOARD`.
///
/// `IpcLink(board, image, load=True)`: `image` is the path of the image
/// file the server runs (its ports name the frame's entries); with `load`
/// the server loads it and resets first. The link belongs to the thread
/// that made it, and holds the GIL while it waits for the chip.
#[pyclass(module = "chipemu", unsendable)]
pub struct IpcLink {
    link: chip::link::ipc::IpcLink,
    ports: Ports,
}

impl IpcLink {
    fn round_trip(
        _py: Python<'_>,
        link: &mut chip::link::ipc::IpcLink,
        frame: &BiasFrame,
    ) -> Result<SpikeFrame, chip::link::LinkError> {
        link.exchange(frame)
    }

    fn link(&mut self) -> &mut dyn Link {
        &mut self.link
    }
}

link_class!(
    IpcLink,
    #[new]
    #[pyo3(signature = (board, image, load = true, reply_timeout = 1.0))]
    fn new(board: &str, image: PathBuf, load: bool, reply_timeout: f64) -> PyResult<Self> {
        let reply_timeout = chip::link::ipc::reply_timeout(reply_timeout)
            .map_err(|e| pyo3::exceptions::PyValueError::new_err(format!("reply_timeout {e}")))?;
        let img = chip::Image::load(&image).map_err(errors::chip)?;
        let ports = Ports::new(&img)?;
        let mut link = chip::link::ipc::IpcLink::connect(board).map_err(errors::link)?;
        link.set_reply_timeout(reply_timeout);
        if load {
            let path = image.canonicalize().map_err(|e| errors::link(format!("{}: {e}", image.display())))?;
            link.load(&path.display().to_string()).map_err(errors::link)?;
            link.reset().map_err(errors::link)?;
        }
        Ok(IpcLink { link, ports })
    }
);

/// The same link to a chip in this process (timing on with Davies 2018's
/// costs), for tests and for runs without a server.
#[pyclass(module = "chipemu")]
pub struct EmbeddedLink {
    link: Mutex<chip::link::EmbeddedLink>,
    ports: Ports,
}

impl EmbeddedLink {
    fn round_trip(
        py: Python<'_>,
        link: &mut Mutex<chip::link::EmbeddedLink>,
        frame: &BiasFrame,
    ) -> Result<SpikeFrame, chip::link::LinkError> {
        let link = link.get_mut().unwrap_or_else(|e| e.into_inner());
        py.detach(|| link.exchange(frame))
    }

    fn link(&mut self) -> &mut dyn Link {
        self.link.get_mut().unwrap_or_else(|e| e.into_inner())
    }
}

link_class!(
    EmbeddedLink,
    #[new]
    fn new(image: PyRef<'_, Image>) -> PyResult<Self> {
        let ports = Ports::new(&image.image)?;
        let c = chip::Chip::new(&image.image, &chip::SnipRegistry::builtin()).map_err(errors::chip)?;
        let mut link = chip::link::EmbeddedLink::new(c).map_err(errors::link)?;
        link.set_timing(Some(&chip::timing::DAVIES_2018));
        Ok(EmbeddedLink { link: Mutex::new(link), ports })
    }
);
