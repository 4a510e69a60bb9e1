//! chipemu's host: what closes the loop between the emulated chip and the
//! arms: the encoding of joint state into PPC biases and of E/F spikes into
//! joint motion, the controllers, the run loop and its metrics.
#![deny(missing_docs)]

pub mod bench;
pub mod encode;
pub mod metrics;
pub mod plots;
pub mod replay_cli;
pub mod run;
pub mod snn_cpu;
