//! Joint-space dynamics of an [`Arm`]: M(q) q̈ + b(q, q̇) = τ + τ_passive,
//! with b the Coriolis, centrifugal and gravity forces (MuJoCo's
//! `qfrc_bias`) and τ_passive the joint damping; joint limits as MuJoCo's
//! soft constraints (`limits`); and the two integrators MuJoCo uses for
//! these models.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::kinematics::Frames;
use crate::model::{Arm, Integrator, State};

impl<const N: usize> Arm<N> {
    /// Joint-space mass matrix, M = Σ_k m_k J_vkᵀ J_vk + J_ωkᵀ I_k J_ωk over
    /// the bodies' centres of mass (abr_control's definition), plus the
    /// armature on the diagonal. Computed by the composite-rigid-body
    /// algorithm: with f_j and n_j the force and moment about joint j that a
    /// unit acceleration of joint j needs for the subtree it carries,
    /// M_ij = z_i · (n_j + (p_j − p_i) × f_j) for i ≤ j.
    pub fn mass_matrix(&self, q: &SVector<f64, N>) -> SMatrix<f64, N, N> {
        self.mass_matrix_at(&self.frames(q))
    }

    pub(crate) fn mass_matrix_at(&self, f: &Frames<N>) -> SMatrix<f64, N, N> {
        // Subtree mass, first moment Σ m c and inertia about the world origin.
        let (mut mass, mut moment, mut inertia_o) = (0.0, Vector3::zeros(), Matrix3::zeros());
        let mut m = SMatrix::<f64, N, N>::zeros();
        for j in (0..N).rev() {
            let b = &self.bodies[j];
            let c = f.com[j];
            mass += b.mass;
            moment += c * b.mass;
            inertia_o += f.inertia[j] + (Matrix3::identity() * c.dot(&c) - c * c.transpose()) * b.mass;
            // Parallel-axis moves from the origin to the subtree COM, then to p_j.
            let (p, com) = (f.origin[j], moment / mass);
            let d = com - p;
            let inertia_p = inertia_o - (Matrix3::identity() * com.dot(&com) - com * com.transpose()) * mass
                + (Matrix3::identity() * d.dot(&d) - d * d.transpose()) * mass;
            let z = f.axis[j];
            let force = z.cross(&d) * mass;
            let torque = inertia_p * z;
            for i in 0..=j {
                let v = f.axis[i].dot(&(torque + (p - f.origin[i]).cross(&force)));
                m[(i, j)] = v;
                m[(j, i)] = v;
            }
            m[(j, j)] += b.armature;
        }
        m
    }

    /// Inverse dynamics by recursive Newton–Euler in world coordinates: the
    /// joint forces that give acceleration `qdd` at (q, q̇) against gravity.
    /// With `qdd = 0` this is the bias force b(q, q̇). Armature adds
    /// `armature · q̈` per joint, as in M.
    pub fn inverse_dynamics(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        qdd: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        self.inverse_dynamics_at(&self.frames(q), qd, qdd)
    }

    pub(crate) fn inverse_dynamics_at(
        &self,
        f: &Frames<N>,
        qd: &SVector<f64, N>,
        qdd: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        let mut force = [Vector3::zeros(); N];
        let mut moment = [Vector3::zeros(); N];
        // Forward: velocities and accelerations; gravity enters as a base
        // acceleration of −g.
        let (mut w, mut wd) = (Vector3::zeros(), Vector3::zeros());
        let (mut a, mut p_parent) = (-self.gravity, Vector3::zeros());
        for (i, b) in self.bodies.iter().enumerate() {
            let r = f.origin[i] - p_parent;
            // The body origin is fixed in the parent: its acceleration follows the parent's motion.
            a += wd.cross(&r) + w.cross(&w.cross(&r));
            let z = f.axis[i];
            let w_new = w + z * qd[i];
            wd = wd + z * qdd[i] + w.cross(&(z * qd[i]));
            w = w_new;
            let c = f.com[i] - f.origin[i];
            let a_com = a + wd.cross(&c) + w.cross(&w.cross(&c));
            let inertia: Matrix3<f64> = f.inertia[i];
            force[i] = a_com * b.mass;
            moment[i] = inertia * wd + w.cross(&(inertia * w)) + c.cross(&force[i]);
            p_parent = f.origin[i];
        }
        // Backward: forces and moments about each joint, projected on its axis.
        let mut tau = SVector::<f64, N>::zeros();
        let (mut f_child, mut n_child) = (Vector3::zeros(), Vector3::zeros());
        for i in (0..N).rev() {
            let lever = if i + 1 < N { f.origin[i + 1] - f.origin[i] } else { Vector3::zeros() };
            let fi = force[i] + f_child;
            let ni = moment[i] + n_child + lever.cross(&f_child);
            tau[i] = f.axis[i].dot(&ni) + self.bodies[i].armature * qdd[i];
            (f_child, n_child) = (fi, ni);
        }
        tau
    }

    /// Coriolis, centrifugal and gravity forces (MuJoCo's `qfrc_bias`).
    pub fn bias(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> SVector<f64, N> {
        self.inverse_dynamics(q, qd, &SVector::zeros())
    }

    /// Gravity forces alone.
    pub fn gravity_forces(&self, q: &SVector<f64, N>) -> SVector<f64, N> {
        self.bias(q, &SVector::zeros())
    }

    /// The joints' inverse inertias at the reference pose (MuJoCo's
    /// `dof_invweight0`, computed at qpos0 = each joint's `ref`).
    pub fn invweight0(&self) -> SVector<f64, N> {
        let m = self.mass_matrix(&SVector::from_fn(|i, _| self.bodies[i].ref_angle));
        SVector::from_fn(|i, _| crate::limits::inverse_column(&m, i)[i])
    }

    /// The joint forces of the active joint limits (MuJoCo's
    /// `qfrc_constraint`), given the mass matrix `m` and the smooth forces
    /// τ − b − D q̇ at (q, q̇). Zero while every joint is inside its range.
    pub fn limit_forces(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        m: &SMatrix<f64, N, N>,
        smooth: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        let ranges: [Option<(f64, f64)>; N] = std::array::from_fn(|i| self.bodies[i].range);
        let inside = ranges.iter().enumerate().all(|(i, r)| {
            r.is_none_or(|(lo, hi)| q[i] - lo - self.limits.margin >= 0.0 && hi - q[i] - self.limits.margin >= 0.0)
        });
        if inside {
            return SVector::zeros();
        }
        let rows = crate::limits::rows(&self.limits, &ranges, q, qd, &self.invweight0(), self.timestep);
        let a0 = solve_spd(*m, smooth);
        crate::limits::forces(&rows, &a0, |i| crate::limits::inverse_column(m, i))
    }

    /// Joint accelerations for applied joint torques `tau` (already clipped):
    /// q̈ = M⁻¹ (τ − b − D q̇ + τ_limit), τ_limit the limits' constraint forces.
    pub fn forward_dynamics(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        tau: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        let (m, rhs) = self.terms(q, qd, tau);
        solve_spd(m, &rhs)
    }

    /// M(q) and the right-hand side τ − b − D q̇ + τ_limit, from one set of
    /// frames; the limits' forces are solved with M itself, as MuJoCo does
    /// before its Euler step adds the implicit damping.
    fn terms(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
        tau: &SVector<f64, N>,
    ) -> (SMatrix<f64, N, N>, SVector<f64, N>) {
        let (m, bias) = if self.is_planar() {
            self.planar_mass_and_bias(q, qd)
        } else {
            let f = self.frames(q);
            (self.mass_matrix_at(&f), self.inverse_dynamics_at(&f, qd, &SVector::zeros()))
        };
        let damping = SVector::<f64, N>::from_fn(|i, _| self.bodies[i].damping * qd[i]);
        let smooth = tau - bias - damping;
        let limits = self.limit_forces(q, qd, &m, &smooth);
        (m, smooth + limits)
    }

    /// Kinetic plus potential energy, J.
    pub fn energy(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> f64 {
        let kinetic = 0.5 * (qd.transpose() * self.mass_matrix(q) * qd)[(0, 0)];
        let f = self.frames(q);
        let potential: f64 = self.bodies.iter().zip(&f.com).map(|(b, c)| -b.mass * self.gravity.dot(c)).sum();
        kinetic + potential
    }

    /// Advances `s` by one model timestep under joint torques `tau`
    /// (clipped to the actuators' range first).
    pub fn step(&self, s: &mut State<N>, tau: &SVector<f64, N>) {
        let tau = self.clip_torque(tau);
        let h = self.timestep;
        match self.integrator {
            Integrator::Euler => {
                // MuJoCo's Euler: damping implicit, (M + h·D) q̈ = τ − b − D q̇ + τ_limit,
                // then q̇ += h q̈ and q += h q̇ (semi-implicit).
                let (mut m, rhs) = self.terms(&s.q, &s.qd, &tau);
                for (i, b) in self.bodies.iter().enumerate() {
                    m[(i, i)] += h * b.damping;
                }
                let qdd = solve_spd(m, &rhs);
                s.qd += qdd * h;
                s.q += s.qd * h;
            }
            Integrator::Rk4 => {
                let acc = |q: &SVector<f64, N>, qd: &SVector<f64, N>| self.forward_dynamics(q, qd, &tau);
                let (q0, v0) = (s.q, s.qd);
                let a1 = acc(&q0, &v0);
                let (q2, v2) = (q0 + v0 * (h / 2.0), v0 + a1 * (h / 2.0));
                let a2 = acc(&q2, &v2);
                let (q3, v3) = (q0 + v2 * (h / 2.0), v0 + a2 * (h / 2.0));
                let a3 = acc(&q3, &v3);
                let (q4, v4) = (q0 + v3 * h, v0 + a3 * h);
                let a4 = acc(&q4, &v4);
                s.q = q0 + (v0 + v2 * 2.0 + v3 * 2.0 + v4) * (h / 6.0);
                s.qd = v0 + (a1 + a2 * 2.0 + a3 * 2.0 + a4) * (h / 6.0);
            }
        }
        s.t += h;
    }
}

/// Solves M x = b for the (symmetric positive definite) mass matrix. M is
/// positive definite at every finite state; at a state that is not finite
/// the answer is NaN, which callers check for, rather than a panic.
fn solve_spd<const N: usize>(m: SMatrix<f64, N, N>, b: &SVector<f64, N>) -> SVector<f64, N> {
    m.cholesky().map_or_else(|| SVector::from_element(f64::NAN), |c| c.solve(b))
}
