//! chipemu's chip: a bit-accurate emulator of a Loihi-class neuromorphic
//! chip (`shared/spec/loihi.md`, cited as §N in the code).
//!
//! An [`Image`] says what the chip holds; [`Chip`] runs it one timestep at a
//! time in the chip's phase order, with SNIPs ([`snip`]) on the management
//! core and channels to the host.
//!
//! ```
//! use chip::{Chip, CoreAddr, CoreImage, CxAddr, CxProfile, Image, SnipRegistry};
//! use chip::types::{BiasExp, BiasMant, Decay, RefractDelay, VthMant};
//!
//! // One compartment driven by a bias: v grows by 100 a step and spikes
//! // once it exceeds vth = 4 · 64 = 256.
//! let mut core = CoreImage::new(CoreAddr::new(0, 0));
//! let lif = CxProfile::lif(Decay::new(0)?, Decay::new(0)?, RefractDelay::new(1)?);
//! core.add_cx(lif, VthMant::new(4)?, BiasMant::new(100)?, BiasExp::new(0)?);
//! let mut image = Image::new("doc", 1);
//! image.cores.push(core);
//!
//! let mut chip = Chip::new(&image, &SnipRegistry::builtin())?;
//! chip.run(3)?;
//! let cx = CxAddr::new(0, 0, 0);
//! assert!(chip.spiked(cx)?); // v reached 300 > 256 at step 3 and was reset
//! assert_eq!(chip.v(cx)?, 0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

pub mod arith;
pub mod bench;
pub mod cli;
pub mod comm;
pub mod core;
pub mod distributed;
pub mod emulator;
pub mod files;
pub mod image;
pub mod inputs;
pub mod link;
pub mod mesh;
pub mod networks;
pub mod probe;
pub mod routing;
pub mod shard;
pub mod snip;
pub mod spec;
pub mod table;
pub mod timing;
pub mod tree;
pub mod types;
pub mod workers;

pub use emulator::{AddrError, Chip, Field, Sampler, SnipFault};
pub use image::{CoreImage, CxProfile, Image, ImageError};
pub use snip::{Phase, Snip, SnipCtx, SnipError, SnipRegistry};
pub use types::{AxonAddr, CoreAddr, CxAddr};
