//! An open kinematic chain as MuJoCo models it: each body sits at a fixed
//! offset in its parent, its frame parallel to the parent's when the joint
//! is at `ref`, and its hinge turns it about `axis` (body frame, through the
//! body origin) by q − ref (`mujoco:doc/XMLreference.rst`, joint `ref`).

use nalgebra::{Matrix3, SVector, Vector3};

/// One body and the hinge joint that moves it.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Name, as in the model file.
    pub name: &'static str,
    /// Body origin in the parent frame (world for the first body), m.
    pub pos: Vector3<f64>,
    /// Hinge axis in the body frame (unit).
    pub axis: Vector3<f64>,
    /// Joint angle at which the frame is parallel to its parent, rad.
    pub ref_angle: f64,
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the body frame, m.
    pub com: Vector3<f64>,
    /// Inertia about the centre of mass, body frame, kg·m².
    pub inertia: Matrix3<f64>,
    /// Joint damping, N·m·s/rad.
    pub damping: f64,
    /// Armature (rotor inertia added to the joint), kg·m².
    pub armature: f64,
    /// Actuator gear: joint torque = gear · control.
    pub gear: f64,
    /// Control range of the actuator (before the gear), if limited.
    pub ctrl_range: Option<(f64, f64)>,
    /// Joint range, rad, if limited.
    pub range: Option<(f64, f64)>,
}

/// How a model steps in time (MuJoCo's integrators).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrator {
    /// Semi-implicit Euler with implicit joint damping.
    Euler,
    /// Classic fourth-order Runge–Kutta, damping explicit.
    Rk4,
}

pub use crate::limits::LimitModel;

/// An N-joint arm.
#[derive(Debug, Clone, PartialEq)]
pub struct Arm<const N: usize> {
    /// Model name.
    pub name: &'static str,
    /// Bodies from the base outwards; body i's parent is body i − 1.
    pub bodies: [Body; N],
    /// End-effector point in the last body's frame, m.
    pub ee: Vector3<f64>,
    /// Gravity, m/s².
    pub gravity: Vector3<f64>,
    /// Integration step, s.
    pub timestep: f64,
    /// Integrator.
    pub integrator: Integrator,
    /// Soft joint limits.
    pub limits: LimitModel,
}

/// Joint angles and velocities at a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State<const N: usize> {
    /// Time, s.
    pub t: f64,
    /// Joint angles, rad.
    pub q: SVector<f64, N>,
    /// Joint velocities, rad/s.
    pub qd: SVector<f64, N>,
}

impl<const N: usize> State<N> {
    /// At rest at `q`, time 0.
    pub fn at_rest(q: SVector<f64, N>) -> Self {
        State { t: 0.0, q, qd: SVector::zeros() }
    }
}

impl<const N: usize> Arm<N> {
    /// Joint torques an actuator can apply: gear · clip(control) when the
    /// control is limited.
    pub fn clip_torque(&self, tau: &SVector<f64, N>) -> SVector<f64, N> {
        SVector::from_fn(|i, _| {
            let b = &self.bodies[i];
            match b.ctrl_range {
                Some((lo, hi)) => tau[i].clamp(b.gear * lo, b.gear * hi),
                None => tau[i],
            }
        })
    }
}
