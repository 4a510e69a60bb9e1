//! chipemu's plant: rigid-body dynamics of the arms the paper controls,
//! written for open kinematic chains on nalgebra, with MuJoCo's modelling
//! conventions and integrators (shared/spec/plant.md).
//!
//! ```
//! use plant::{arms, State};
//! let arm = arms::jaco2();
//! let mut s = State::at_rest(arms::JACO_START.into());
//! let hold = arm.gravity_forces(&s.q); // gravity compensation
//! for _ in 0..100 {
//!     arm.step(&mut s, &hold);
//! }
//! assert!(s.qd.norm() < 1e-6);
//! ```
#![deny(missing_docs)]

pub mod arms;
pub mod dynamics;
pub mod geom;
pub mod ik;
pub mod kinematics;
pub mod limits;
pub mod model;
pub mod osc;
pub mod planar;
pub mod replay;

pub use model::{Arm, Body, Integrator, State};
