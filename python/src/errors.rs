//! The exceptions the module raises, and the conversions from the Rust
//! crates' errors.

use pyo3::exceptions::{PyConnectionError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;

pyo3::create_exception!(
    chipemu,
    NetlistError,
    PyValueError,
    "A netlist that cannot be compiled. Attributes: file, line, column (1-based; \
     line 0 means the file as a whole), element (e.g. \"population 'e'\") and rule \
     (the rule it broke, as a sentence)."
);
pyo3::create_exception!(
    chipemu,
    ChipError,
    PyRuntimeError,
    "The chip refused something: an image that does not validate, an address it \
     does not have, a SNIP or channel fault."
);
pyo3::create_exception!(
    chipemu,
    LinkError,
    PyConnectionError,
    "The host–chip link failed: no server on the board, a refused frame, a server \
     that stopped answering."
);

/// A `NetlistError` carrying the location, element and rule as attributes.
pub fn netlist(py: Python<'_>, e: &compiler::NetlistError) -> PyErr {
    let err = NetlistError::new_err(e.to_string());
    let value = err.value(py);
    let set = |k: &str, v: Bound<'_, PyAny>| value.setattr(k, v);
    let attrs = (|| -> PyResult<()> {
        set("file", e.loc.file.display().to_string().into_pyobject(py)?.into_any())?;
        set("line", e.loc.line.into_pyobject(py)?.into_any())?;
        set("column", e.loc.column.into_pyobject(py)?.into_any())?;
        set("element", e.element.as_str().into_pyobject(py)?.into_any())?;
        set("rule", e.rule.as_str().into_pyobject(py)?.into_any())
    })();
    match attrs {
        Ok(()) => err,
        Err(e) => e,
    }
}

/// A `ChipError` with the error's message.
pub fn chip(e: impl std::fmt::Display) -> PyErr {
    ChipError::new_err(e.to_string())
}

/// A `LinkError` with the error's message.
pub fn link(e: impl std::fmt::Display) -> PyErr {
    LinkError::new_err(e.to_string())
}
