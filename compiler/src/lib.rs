//! chipemu's compiler: netlists of spiking controllers (TOML, see
//! docs/netlist.md) → discretized chip registers → placement onto cores →
//! a chip image the `chip` crate loads.
//!
//! ```no_run
//! let net = compiler::netlist::load("my_controller.toml".as_ref())?;
//! let compiled = compiler::build::compile(&net)?;
//! compiled.image.save("jaco.img".as_ref())?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

pub mod build;
pub mod discretize;
pub mod error;
pub mod formats;
pub mod netlist;
pub mod place;
pub mod report;
pub mod shipped;
pub mod weights;

pub use build::{compile, Compiled};
pub use error::{Loc, NetlistError};

/// Loads and compiles the netlist at `path`.
pub fn compile_file(path: &std::path::Path) -> Result<Compiled, NetlistError> {
    compile(&netlist::load(path)?)
}
