//! chipemu's host: what closes the loop between the emulated chip and the
//! arms. This first part holds the run metrics of shared/spec/plant.md §5;
//! the link, the controllers and `host run` follow (issue 5).
#![deny(missing_docs)]

pub mod metrics;
