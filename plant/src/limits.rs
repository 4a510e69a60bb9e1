//! Joint limits as MuJoCo's soft constraints (MuJoCo's computation chapter,
//! "soft constraints", with the default `solref` and `solimp`).
//!
//! A limited joint whose distance to its nearer bound, less the margin, is
//! negative (`pos` < 0) is an active constraint row with Jacobian
//! J = ±e_i (+ at the lower bound) and constrained velocity J·q̇. Per row:
//!
//! - impedance d(pos) from `solimp` (dmin, dmax, width, midpoint, power);
//! - reference acceleration aref = −b·(J·q̇) − k·d·pos, with
//!   b = 2 / (dmax·τ) and k = 1 / (dmax²·τ²·ζ²) from `solref` (τ, ζ), τ at
//!   least two timesteps;
//! - regulariser R = (1 − d)/d · w0, where w0 is the joint's inverse inertia
//!   (M⁻¹)_ii at the model's reference pose (`dof_invweight0`).
//!
//! The constraint forces f ≥ 0 minimise ½ fᵀ(A + R)f − fᵀ(aref − J a0), with
//! A = J M⁻¹ Jᵀ at the current pose and a0 the unconstrained acceleration;
//! this is the optimum MuJoCo's solvers converge to. A limit only pushes
//! the joint out of its bound, never pulls it in.

use nalgebra::{SMatrix, SVector};

/// MuJoCo's `solref` and `solimp` for joint limits, and the margin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitModel {
    /// Time constant τ, s (solref[0]).
    pub timeconst: f64,
    /// Damping ratio ζ (solref[1]).
    pub dampratio: f64,
    /// (dmin, dmax, width, midpoint, power) (solimp).
    pub solimp: [f64; 5],
    /// Distance from a bound at which the limit becomes active, rad.
    pub margin: f64,
}

impl Default for LimitModel {
    /// MuJoCo's defaults: solref (0.02, 1), solimp (0.9, 0.95, 0.001, 0.5, 2), margin 0.
    fn default() -> Self {
        LimitModel { timeconst: 0.02, dampratio: 1.0, solimp: [0.9, 0.95, 0.001, 0.5, 2.0], margin: 0.0 }
    }
}

impl LimitModel {
    /// Impedance d at constraint distance `pos` (MuJoCo's polynomial
    /// sigmoid from dmin at 0 to dmax at `width`).
    pub fn impedance(&self, pos: f64) -> f64 {
        let [dmin, dmax, width, mid, power] = self.solimp;
        let x = pos.abs() / width;
        if width <= 0.0 || x >= 1.0 || dmin == dmax {
            return dmax;
        }
        let y = if power == 1.0 {
            x
        } else if x <= mid {
            x.powf(power) / mid.powf(power - 1.0)
        } else {
            1.0 - (1.0 - x).powf(power) / (1.0 - mid).powf(power - 1.0)
        };
        dmin + y * (dmax - dmin)
    }

    /// (k, b) of the reference acceleration for model timestep `h`.
    pub fn stiffness_damping(&self, h: f64) -> (f64, f64) {
        let dmax = self.solimp[1];
        let tau = self.timeconst.max(2.0 * h);
        (1.0 / (dmax * dmax * tau * tau * self.dampratio * self.dampratio), 2.0 / (dmax * tau))
    }
}

/// One active limit: its joint, the sign of its Jacobian, its reference
/// acceleration and its regulariser.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// The joint.
    pub joint: usize,
    /// +1 at the lower bound, −1 at the upper.
    pub sign: f64,
    /// Reference acceleration, rad/s².
    pub aref: f64,
    /// Regulariser R.
    pub r: f64,
}

/// The active rows at joint angles `q` and velocities `qd`; `ranges` per
/// joint, `invweight0` the joints' reference inverse inertias, `h` the
/// model timestep.
pub fn rows<const N: usize>(
    model: &LimitModel,
    ranges: &[Option<(f64, f64)>; N],
    q: &SVector<f64, N>,
    qd: &SVector<f64, N>,
    invweight0: &SVector<f64, N>,
    h: f64,
) -> Vec<Row> {
    let (k, b) = model.stiffness_damping(h);
    let mut out = Vec::new();
    for (i, range) in ranges.iter().enumerate() {
        let Some((lo, hi)) = *range else { continue };
        let (to_lo, to_hi) = (q[i] - lo, hi - q[i]);
        let pos = to_lo.min(to_hi) - model.margin;
        if pos >= 0.0 {
            continue;
        }
        let sign = if to_lo < to_hi { 1.0 } else { -1.0 };
        let d = model.impedance(pos);
        out.push(Row { joint: i, sign, aref: -b * sign * qd[i] - k * d * pos, r: (1.0 - d) / d * invweight0[i] });
    }
    out
}

/// The joint forces Σ Jᵀ f of `rows`, for unconstrained acceleration `a0`;
/// `inv_col(i)` is column i of M⁻¹ at the current pose.
pub fn forces<const N: usize>(
    rows: &[Row],
    a0: &SVector<f64, N>,
    inv_col: impl Fn(usize) -> SVector<f64, N>,
) -> SVector<f64, N> {
    let n = rows.len();
    let mut out = SVector::<f64, N>::zeros();
    if n == 0 {
        return out;
    }
    let cols: Vec<SVector<f64, N>> = rows.iter().map(|r| inv_col(r.joint)).collect();
    // A + R over the active rows, and the right-hand side aref − J a0.
    let a = |i: usize, j: usize| {
        rows[i].sign * rows[j].sign * cols[j][rows[i].joint] + if i == j { rows[i].r } else { 0.0 }
    };
    let rhs: Vec<f64> = rows.iter().map(|r| r.aref - r.sign * a0[r.joint]).collect();
    // Projected Gauss–Seidel on a small, strictly positive definite
    // problem: exact for one row, and converged to rounding for up to N.
    let mut f = vec![0.0; n];
    for _ in 0..500 {
        let mut change: f64 = 0.0;
        for i in 0..n {
            let others: f64 = (0..n).filter(|&j| j != i).map(|j| a(i, j) * f[j]).sum();
            let next = ((rhs[i] - others) / a(i, i)).max(0.0);
            change = change.max((next - f[i]).abs());
            f[i] = next;
        }
        if change <= 1e-15 * f.iter().fold(1.0_f64, |m, x| m.max(x.abs())) {
            break;
        }
    }
    for (row, fi) in rows.iter().zip(f) {
        out[row.joint] += row.sign * fi;
    }
    out
}

/// Column `i` of the inverse of the positive definite `m`.
pub fn inverse_column<const N: usize>(m: &SMatrix<f64, N, N>, i: usize) -> SVector<f64, N> {
    let mut e = SVector::<f64, N>::zeros();
    e[i] = 1.0;
    m.cholesky().map_or_else(|| SVector::from_element(f64::NAN), |c| c.solve(&e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn impedance_follows_solimp() {
        let m = LimitModel::default();
        assert_eq!(m.impedance(0.0), 0.9);
        assert_eq!(m.impedance(-0.002), 0.95);
        // x = 0.5 at the midpoint, power 2: y = x² / mid = 0.5.
        assert!((m.impedance(-0.0005) - 0.925).abs() < 1e-15);
        // x = 0.25: y = 0.0625 / 0.5 = 0.125; x = 0.75: y = 1 − 0.0625 / 0.5 = 0.875.
        assert!((m.impedance(-0.00025) - (0.9 + 0.125 * 0.05)).abs() < 1e-15);
        assert!((m.impedance(-0.00075) - (0.9 + 0.875 * 0.05)).abs() < 1e-15);
    }

    #[test]
    fn reference_stiffness_and_damping() {
        let (k, b) = LimitModel::default().stiffness_damping(0.001);
        assert!((k - 1.0 / (0.95f64.powi(2) * 0.0004)).abs() < 1e-9 && (b - 2.0 / (0.95 * 0.02)).abs() < 1e-12);
        // The time constant is at least two timesteps.
        let (k, _) = LimitModel::default().stiffness_damping(0.02);
        assert!((k - 1.0 / (0.95f64.powi(2) * 0.04f64.powi(2))).abs() < 1e-9);
    }
}
