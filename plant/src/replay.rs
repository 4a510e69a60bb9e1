//! Open-loop replay: a torque sequence through the plant (`host plant`).

use nalgebra::{SVector, Vector3};
use serde::Serialize;

use crate::model::{Arm, State};

/// The state after one step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// Joint angles, rad.
    pub q: Vec<f64>,
    /// Joint velocities, rad/s.
    pub qd: Vec<f64>,
    /// End-effector position, m.
    pub ee: [f64; 3],
}

/// Steps `arm` from `init` under each torque row in turn, one model
/// timestep per row; returns the initial state followed by one sample per row.
pub fn replay<const N: usize>(arm: &Arm<N>, init: State<N>, torques: &[SVector<f64, N>]) -> Vec<Sample> {
    let sample = |s: &State<N>| {
        let ee: Vector3<f64> = arm.ee_pos(&s.q);
        Sample { t: s.t, q: s.q.iter().copied().collect(), qd: s.qd.iter().copied().collect(), ee: [ee.x, ee.y, ee.z] }
    };
    let mut s = init;
    let mut out = Vec::with_capacity(torques.len() + 1);
    out.push(sample(&s));
    for tau in torques {
        arm.step(&mut s, tau);
        out.push(sample(&s));
    }
    out
}
