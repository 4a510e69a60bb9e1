//! abr_control's operational space controller (`controllers/osc.py`, spec
//! §3) and its joint-space controller (`controllers/joint.py`).

use nalgebra::{DMatrix, SMatrix, SVector, UnitQuaternion, Vector3};

use crate::model::Arm;

/// OSC settings; [`OscConfig::paper`] gives the paper's gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OscConfig {
    /// Position gain.
    pub kp: f64,
    /// Velocity (damping) gain.
    pub kv: f64,
    /// Integral gain (on a plain per-call sum of the error, as abr_control does).
    pub ki: f64,
    /// Orientation gain.
    pub ko: f64,
    /// Velocity limits (linear m/s, angular rad/s); `None` turns limiting off.
    pub vmax: Option<[f64; 2]>,
    /// Controlled task dimensions: x, y, z, α, β, γ.
    pub ctrlr_dof: [bool; 6],
    /// Null-space damping gain (abr's `Damping(kv)`), if any.
    pub null_damping: Option<f64>,
}

impl OscConfig {
    /// The paper's baseline: Kp 20, Kv 30, Ki 0.001, Ko 180, position
    /// control, no velocity limit, null-space damping 10.
    pub fn paper() -> Self {
        OscConfig {
            kp: 20.0,
            kv: 30.0,
            ki: 0.001,
            ko: 180.0,
            vmax: None,
            ctrlr_dof: [true, true, true, false, false, false],
            null_damping: Some(10.0),
        }
    }
}

/// An OSC with its integral state.
#[derive(Debug, Clone)]
pub struct Osc<const N: usize> {
    /// Settings.
    pub cfg: OscConfig,
    integrated_error: [f64; 6],
}

impl<const N: usize> Osc<N> {
    /// A controller with a zero integral.
    pub fn new(cfg: OscConfig) -> Self {
        Osc { cfg, integrated_error: [0.0; 6] }
    }

    /// Joint torques driving the end effector to `x_d` (and orientation
    /// `q_d` where those dimensions are controlled) with target velocity `dx_d`.
    pub fn generate(
        &mut self,
        arm: &Arm<N>,
        q: &SVector<f64, N>,
        dq: &SVector<f64, N>,
        x_d: &Vector3<f64>,
        q_d: Option<&UnitQuaternion<f64>>,
        dx_d: Option<&SVector<f64, 6>>,
    ) -> SVector<f64, N> {
        let c = &self.cfg;
        let rows: Vec<usize> = (0..6).filter(|&i| c.ctrlr_dof[i]).collect();
        let j_full = arm.ee_jacobian(q);
        let j = DMatrix::from_fn(rows.len(), N, |r, col| j_full[(rows[r], col)]);
        let m = arm.mass_matrix(q);
        // The mass matrix is invertible at every finite state; elsewhere the
        // torque comes out NaN, which the closed loop reports.
        let m_inv = m.try_inverse().unwrap_or_else(|| m.map(|_| f64::NAN));
        let m_inv_d = DMatrix::from_fn(N, N, |r, col| m_inv[(r, col)]);
        // Task-space inertia, inverted or pseudo-inverted as abr_control does.
        let mx_inv = &j * &m_inv_d * j.transpose();
        let nan = || mx_inv.map(|_| f64::NAN);
        let mx = if mx_inv.determinant().abs() >= 1e-3 {
            mx_inv.clone().try_inverse().unwrap_or_else(nan)
        } else {
            mx_inv.clone().pseudo_inverse(1e-4).unwrap_or_else(|_| nan())
        };
        // Error, current minus target.
        let mut u_task = [0.0; 6];
        let x = arm.ee_pos(q);
        for i in 0..3 {
            u_task[i] = x[i] - x_d[i];
        }
        if c.ctrlr_dof[3..].iter().any(|&d| d) {
            let qd = q_d.copied().unwrap_or_else(|| arm.ee_quat(q));
            let qe = arm.ee_quat(q);
            let qr = qd * qe.conjugate();
            let sign = if qr.w < 0.0 { -1.0 } else { 1.0 };
            let v = qr.imag();
            for i in 0..3 {
                u_task[3 + i] = -v[i] * sign;
            }
        }
        if c.ki != 0.0 {
            for (u, sum) in u_task.iter_mut().zip(self.integrated_error.iter_mut()) {
                *sum += *u;
                *u += c.ki * *sum;
            }
        }
        let gains = [c.kp, c.kp, c.kp, c.ko, c.ko, c.ko];
        match c.vmax {
            Some(vmax) => {
                // Cap kp·|e| at kv·vmax per part (spec §3 step 5).
                let lamb: Vec<f64> = gains.iter().map(|g| g / c.kv).collect();
                for (part, range) in [(0usize, 0..3), (1, 3..6)] {
                    let norm = range.clone().map(|i| u_task[i] * u_task[i]).sum::<f64>().sqrt();
                    let gain = gains[range.start];
                    let scale = if norm > 0.0 { (vmax[part] * c.kv / gain / norm).min(1.0) } else { 1.0 };
                    for i in range {
                        u_task[i] *= c.kv * scale * lamb[i];
                    }
                }
            }
            None => u_task.iter_mut().zip(gains).for_each(|(u, g)| *u *= g),
        }
        let mut u: SVector<f64, N>;
        let zero_vel = dx_d.is_none_or(|v| v.iter().all(|&x| x == 0.0));
        if zero_vel {
            u = -(m * dq) * c.kv;
        } else {
            u = SVector::zeros();
            let jdq = j_full * dq;
            let dx = dx_d.expect("checked");
            for ((u, jv), target) in u_task.iter_mut().zip(jdq.iter()).zip(dx.iter()) {
                *u += c.kv * (jv - target);
            }
        }
        let task = nalgebra::DVector::from_iterator(rows.len(), rows.iter().map(|&r| u_task[r]));
        let f = j.transpose() * (&mx * task);
        for i in 0..N {
            u[i] -= f[i];
        }
        // Gravity and Coriolis compensation: abr's MuJoCo g(q) is −qfrc_bias.
        u += arm.bias(q, dq);
        if let Some(kv_null) = c.null_damping {
            let u_null = -(m * dq) * kv_null;
            let j_bar = &m_inv_d * j.transpose() * &mx;
            let null = DMatrix::<f64>::identity(N, N) - j.transpose() * j_bar.transpose();
            let add = null * nalgebra::DVector::from_iterator(N, u_null.iter().copied());
            for i in 0..N {
                u[i] += add[i];
            }
        }
        u
    }
}

/// abr_control's joint-space controller: u = M (kp q̃ + kv (q̇_d − q̇)) + b,
/// with q̃ wrapped to [−π, π).
pub fn joint_control<const N: usize>(
    arm: &Arm<N>,
    q: &SVector<f64, N>,
    dq: &SVector<f64, N>,
    q_d: &SVector<f64, N>,
    dq_d: &SVector<f64, N>,
    kp: f64,
    kv: f64,
) -> SVector<f64, N> {
    use std::f64::consts::PI;
    let err = SVector::<f64, N>::from_fn(|i, _| (q_d[i] - q[i] + PI).rem_euclid(2.0 * PI) - PI);
    let m: SMatrix<f64, N, N> = arm.mass_matrix(q);
    m * (err * kp + (dq_d - dq) * kv) + arm.bias(q, dq)
}
