//! chipemu from Python: the `chipemu._chipemu` extension module. Every class
//! and function here wraps the Rust crates; the pure-Python package around it
//! (`python/chipemu/`) adds the network builder and NIR import.

use pyo3::prelude::*;

mod arm;
mod chip;
mod errors;
mod image;
mod link;

/// The extension module.
#[pymodule]
fn _chipemu(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("NetlistError", py.get_type::<errors::NetlistError>())?;
    m.add("ChipError", py.get_type::<errors::ChipError>())?;
    m.add("LinkError", py.get_type::<errors::LinkError>())?;
    m.add_class::<image::Image>()?;
    m.add_class::<chip::Chip>()?;
    m.add_class::<link::IpcLink>()?;
    m.add_class::<link::EmbeddedLink>()?;
    m.add_function(wrap_pyfunction!(image::compile, m)?)?;
    m.add_function(wrap_pyfunction!(image::shipped_netlist, m)?)?;
    m.add_function(wrap_pyfunction!(image::shipped, m)?)?;
    m.add_function(wrap_pyfunction!(chip::benchmark_network, m)?)?;
    m.add_function(wrap_pyfunction!(chip::probe_benchmark_rust, m)?)?;
    m.add_function(wrap_pyfunction!(arm::run, m)?)?;
    m.add_function(wrap_pyfunction!(arm::experiment, m)?)?;
    m.add_function(wrap_pyfunction!(arm::controllers, m)?)?;
    m.add_function(wrap_pyfunction!(arm::reacher_twitch, m)?)?;
    m.add_function(wrap_pyfunction!(arm::go_gain, m)?)?;
    m.add_function(wrap_pyfunction!(arm::go_rise_ms, m)?)?;
    m.add_function(wrap_pyfunction!(arm::joint_biases, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
