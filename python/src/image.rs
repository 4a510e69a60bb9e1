//! Netlists and images: `compile`, `shipped_netlist` and the `Image` class.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use crate::errors;

/// A chip image: what the chip holds, as compiled from a netlist or loaded
/// from a `.img` file.
#[pyclass(module = "chipemu", frozen)]
pub struct Image {
    pub image: chip::Image,
    /// The discretization report, for images compiled in this process.
    pub discretization: Option<compiler::discretize::Report>,
}

/// Turns a value the crates serialise into Python objects (through JSON).
pub fn to_py<'py, T: serde::Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value).map_err(errors::chip)?;
    py.import("json")?.call_method1("loads", (text,))
}

/// The address of a compartment as a (chip, core, cx) tuple.
pub fn addr_tuple(cx: chip::CxAddr) -> (u16, u8, u16) {
    (cx.core.chip, cx.core.core, cx.cx)
}

#[pymethods]
impl Image {
    /// Loads an image file (`netlist compile -o X.img`, `Image.save`).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        let image = chip::Image::load(&path).map_err(errors::chip)?;
        Ok(Image { image, discretization: None })
    }

    /// An image from the bytes of an image file (`Image.to_bytes`).
    #[staticmethod]
    fn from_bytes(data: &[u8]) -> PyResult<Self> {
        let image = chip::Image::from_bytes(data).map_err(errors::chip)?;
        Ok(Image { image, discretization: None })
    }

    /// Writes the image file.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.image.save(&path).map_err(errors::chip)
    }

    /// The image file's bytes (the same as `save` writes).
    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.image.to_bytes())
    }

    fn __bytes__<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        self.to_bytes(py)
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<Image>().is_ok_and(|o| o.get().image.to_bytes() == self.image.to_bytes())
    }

    fn __repr__(&self) -> String {
        let i = &self.image;
        let cx: usize = i.cores.iter().map(|c| c.compartments.len()).sum();
        format!("<chipemu.Image '{}': {cx} compartments on {} cores, {} chip(s)>", i.name, i.cores.len(), i.chips)
    }

    /// The network's name.
    #[getter]
    fn name(&self) -> &str {
        &self.image.name
    }

    /// Chips on the board.
    #[getter]
    fn chips(&self) -> u16 {
        self.image.chips
    }

    /// Compartments over all cores.
    #[getter]
    fn n_compartments(&self) -> usize {
        self.image.cores.iter().map(|c| c.compartments.len()).sum()
    }

    /// Bias port names, in port order (what the host writes).
    #[getter]
    fn bias_ports(&self) -> Vec<String> {
        self.image.bias_ports.iter().map(|s| s.name.clone()).collect()
    }

    /// Spike probe names, in probe order (what the host reads).
    #[getter]
    fn spike_probes(&self) -> Vec<String> {
        self.image.spike_probes.iter().map(|s| s.name.clone()).collect()
    }

    /// Every name the image knows (compartments, ports, probes) → (chip, core, cx).
    #[getter]
    fn symbols(&self) -> HashMap<String, (u16, u8, u16)> {
        let i = &self.image;
        i.symbols
            .iter()
            .chain(&i.bias_ports)
            .chain(&i.spike_probes)
            .map(|s| (s.name.clone(), addr_tuple(s.cx)))
            .collect()
    }

    /// The address (chip, core, cx) of a named compartment, port or probe.
    fn lookup(&self, name: &str) -> PyResult<(u16, u8, u16)> {
        self.image.lookup(name).map(addr_tuple).ok_or_else(|| {
            pyo3::exceptions::PyKeyError::new_err(format!("'{name}' is not a name in image '{}'", self.image.name))
        })
    }

    /// Every compartment of population `name` (`name[0]`, `name[1]`, … or
    /// `name` itself), in index order, as (chip, core, cx) addresses.
    fn population(&self, name: &str) -> PyResult<Vec<(u16, u8, u16)>> {
        let found = resolve_names(&self.image, name);
        if found.is_empty() {
            return Err(pyo3::exceptions::PyKeyError::new_err(format!(
                "'{name}' is neither a compartment nor a population in image '{}'",
                self.image.name
            )));
        }
        Ok(found.into_iter().map(addr_tuple).collect())
    }

    /// The resource report (`netlist report --json`) as a dict, with the
    /// discretization's scale and deviations for an image compiled here.
    fn report<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let report = to_py(py, &compiler::report::report(&self.image))?;
        let d = report.cast::<PyDict>()?;
        if let Some(r) = &self.discretization {
            d.set_item("scale", r.scale)?;
            d.set_item("deviations", to_py(py, &r.deviations)?)?;
        }
        Ok(report)
    }
}

/// `name` itself, or else the compartments `name[0]`, `name[1]`, … in order.
pub fn resolve_names(image: &chip::Image, name: &str) -> Vec<chip::CxAddr> {
    if let Some(cx) = image.lookup(name) {
        return vec![cx];
    }
    (0..).map_while(|i| image.lookup(&format!("{name}[{i}]"))).collect()
}

/// What a netlist argument is: a path, or TOML text.
enum Source {
    Path(PathBuf),
    Text(String),
}

fn source(netlist: &Bound<'_, PyAny>) -> PyResult<Source> {
    if let Ok(text) = netlist.extract::<String>() {
        // A path has neither line breaks nor TOML table headers.
        if text.contains('\n') || text.trim_start().starts_with('[') {
            return Ok(Source::Text(text));
        }
        return Ok(Source::Path(PathBuf::from(text)));
    }
    Ok(Source::Path(netlist.extract::<PathBuf>()?))
}

/// Compiles a netlist to an image.
///
/// `netlist` is a path (str or os.PathLike) or TOML text. `files` maps the
/// file names the netlist refers to (`weights = "w.npz"`, instances) to
/// their bytes, for netlists built in memory; other names are read from
/// disk, relative to the netlist (or to `base` for text). Raises
/// `NetlistError` with the file, line, column, element and rule.
#[pyfunction]
#[pyo3(signature = (netlist, files = None, base = None))]
pub fn compile(
    py: Python<'_>,
    netlist: &Bound<'_, PyAny>,
    files: Option<HashMap<String, Vec<u8>>>,
    base: Option<PathBuf>,
) -> PyResult<Image> {
    let src = source(netlist)?;
    let text_path = base.unwrap_or_default().join("<text>");
    // The netlist names its files relative to its own directory.
    let dir = match &src {
        Source::Path(p) => p.parent().map(Path::to_path_buf).unwrap_or_default(),
        Source::Text(_) => text_path.parent().map(Path::to_path_buf).unwrap_or_default(),
    };
    let files: HashMap<PathBuf, Vec<u8>> =
        files.unwrap_or_default().into_iter().map(|(k, v)| (dir.join(k), v)).collect();
    for (name, bytes) in &files {
        if bytes.len() as u64 > compiler::netlist::MAX_WEIGHTS_BYTES {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "file '{}' is {} bytes; a netlist's file is at most {}",
                name.display(),
                bytes.len(),
                compiler::netlist::MAX_WEIGHTS_BYTES
            )));
        }
    }
    let read = |p: &Path| match files.get(p) {
        Some(b) => Ok(b.clone()),
        None => compiler::netlist::read_disk(p),
    };
    let compiled = py
        .detach(|| {
            let net = match &src {
                Source::Path(p) => compiler::netlist::load_with(p, &read)?,
                Source::Text(t) => compiler::netlist::parse_str_with(&text_path, t, &read)?,
            };
            compiler::compile(&net)
        })
        .map_err(|e| errors::netlist(py, &e))?;
    Ok(Image { image: compiled.image, discretization: Some(compiled.report) })
}

/// The text of a shipped netlist: `one_joint`, `reacher_joint`, `reacher` or `jaco`.
#[pyfunction]
pub fn shipped_netlist(name: &str) -> PyResult<&'static str> {
    compiler::shipped::FILES.iter().find(|(f, _)| f.trim_end_matches(".toml") == name).map(|(_, t)| *t).ok_or_else(
        || {
            let names: Vec<_> = compiler::shipped::names().collect();
            pyo3::exceptions::PyKeyError::new_err(format!(
                "no shipped netlist '{name}'; there are {}",
                names.join(", ")
            ))
        },
    )
}

/// The shipped controller `name` (`one_joint`, `reacher_joint`, `reacher`, `jaco`), compiled.
#[pyfunction]
pub fn shipped(py: Python<'_>, name: &str) -> PyResult<Image> {
    if !compiler::shipped::names().any(|n| n == name) {
        shipped_netlist(name)?; // the error naming the shipped netlists
    }
    let c = compiler::shipped::compile(name).map_err(|e| errors::netlist(py, &e))?;
    Ok(Image { image: c.image, discretization: Some(c.report) })
}
