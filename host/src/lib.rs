//! chipemu's host: what closes the loop between the emulated chip and the
//! arms: the encoding of joint state into PPC biases and of E/F spikes into
//! joint motion, the controllers, the run loop and its metrics.
#![deny(missing_docs)]

pub mod acceptance;
pub mod bench;
pub mod config;
pub mod encode;
pub mod experiment;
pub mod metrics;
pub mod parallel;
pub mod plots;
pub mod reference;
pub mod replay_cli;
pub mod results;
pub mod run;
pub mod snn_cpu;
pub mod suite;
pub mod targets;
pub mod tune;
