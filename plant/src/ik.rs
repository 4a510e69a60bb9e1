//! Inverse kinematics: closed form for Reacher (spec §4), damped least
//! squares with joint limits for Jaco.

use nalgebra::{Matrix3, SVector, Vector2, Vector3};

use crate::arms::{REACHER_L1, REACHER_L2};
use crate::model::Arm;

/// Inverse kinematics failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkError {
    /// No joint angles put the end effector there.
    #[error("target ({x:.4}, {y:.4}) is {dist:.4} m from the shoulder; Reacher reaches {min:.3} to {max:.3} m")]
    Unreachable {
        /// Target x, m.
        x: f64,
        /// Target y, m.
        y: f64,
        /// Its distance from joint 0, m.
        dist: f64,
        /// Nearest reachable distance, m.
        min: f64,
        /// Farthest reachable distance, m.
        max: f64,
    },
    /// The elbow angle a solution needs is outside the joint's range.
    #[error("both elbow solutions for ({x:.4}, {y:.4}) need an elbow angle outside ±3 rad")]
    OutOfRange {
        /// Target x, m.
        x: f64,
        /// Target y, m.
        y: f64,
    },
    /// Damped least squares stopped short of the target.
    #[error("IK did not converge: {residual_m:.2e} m from the target after {iterations} iterations")]
    NotConverged {
        /// Remaining distance, m.
        residual_m: f64,
        /// Iterations run.
        iterations: usize,
    },
}

/// Both Reacher solutions (elbow +, elbow −) for a fingertip target (x, y)
/// relative to joint 0; solutions outside the elbow's ±3 rad are dropped.
pub fn reacher_ik(x: f64, y: f64) -> Result<Vec<Vector2<f64>>, IkError> {
    let (l1, l2) = (REACHER_L1, REACHER_L2);
    let d = (x * x + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    if d.abs() > 1.0 {
        let dist = (x * x + y * y).sqrt();
        return Err(IkError::Unreachable { x, y, dist, min: l2 - l1, max: l1 + l2 });
    }
    let mut out = Vec::with_capacity(2);
    for sign in [1.0, -1.0] {
        let q2 = (sign * (1.0 - d * d).max(0.0).sqrt()).atan2(d);
        if q2.abs() > 3.0 {
            continue;
        }
        let q1 = y.atan2(x) - (l2 * q2.sin()).atan2(l1 + l2 * q2.cos());
        out.push(Vector2::new(q1, q2));
    }
    if out.is_empty() {
        return Err(IkError::OutOfRange { x, y });
    }
    Ok(out)
}

/// Settings of the damped-least-squares solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DlsConfig {
    /// Damping λ, m.
    pub damping: f64,
    /// Largest joint step per iteration, rad.
    pub max_step_rad: f64,
    /// Stop when the end effector is this close, m.
    pub tolerance_m: f64,
    /// Give up after this many iterations.
    pub max_iterations: usize,
}

impl Default for DlsConfig {
    fn default() -> Self {
        DlsConfig { damping: 0.01, max_step_rad: 0.2, tolerance_m: 1e-8, max_iterations: 2000 }
    }
}

/// Damped least squares for a position target: q ← q + Jᵀ(JJᵀ + λ²I)⁻¹ e,
/// steps capped, joints kept in their ranges. Starts from `q0`.
pub fn dls_ik<const N: usize>(
    arm: &Arm<N>,
    target: &Vector3<f64>,
    q0: &SVector<f64, N>,
    cfg: &DlsConfig,
) -> Result<SVector<f64, N>, IkError> {
    let mut q = *q0;
    let mut residual = f64::INFINITY;
    for _ in 0..cfg.max_iterations {
        let e = target - arm.ee_pos(&q);
        residual = e.norm();
        if residual < cfg.tolerance_m {
            return Ok(q);
        }
        let j = arm.ee_jacobian(&q).fixed_rows::<3>(0).into_owned();
        let jjt = j * j.transpose() + Matrix3::identity() * (cfg.damping * cfg.damping);
        let Some(inv) = jjt.try_inverse() else { break };
        let mut dq = j.transpose() * (inv * e);
        let biggest = dq.amax();
        if biggest > cfg.max_step_rad {
            dq *= cfg.max_step_rad / biggest;
        }
        q += dq;
        for (i, b) in arm.bodies.iter().enumerate() {
            if let Some((lo, hi)) = b.range {
                q[i] = q[i].clamp(lo, hi);
            }
        }
    }
    Err(IkError::NotConverged { residual_m: residual, iterations: cfg.max_iterations })
}
