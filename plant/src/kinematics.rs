//! Forward kinematics and geometric Jacobians of an [`Arm`].

use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, Unit, UnitQuaternion, Vector3};

use crate::model::Arm;

/// Every body's pose and joint axis in world coordinates at one q.
#[derive(Debug, Clone, Copy)]
pub struct Frames<const N: usize> {
    /// Body orientation (body → world).
    pub rot: [Matrix3<f64>; N],
    /// Body origin (= joint position), m.
    pub origin: [Vector3<f64>; N],
    /// Joint axis, unit.
    pub axis: [Vector3<f64>; N],
    /// Centre of mass, m.
    pub com: [Vector3<f64>; N],
    /// Inertia about the centre of mass in world axes, R I Rᵀ, kg·m².
    pub inertia: [Matrix3<f64>; N],
}

impl<const N: usize> Arm<N> {
    /// Poses of all bodies at `q`.
    pub fn frames(&self, q: &SVector<f64, N>) -> Frames<N> {
        let mut f = Frames {
            rot: [Matrix3::identity(); N],
            origin: [Vector3::zeros(); N],
            axis: [Vector3::zeros(); N],
            com: [Vector3::zeros(); N],
            inertia: [Matrix3::zeros(); N],
        };
        let (mut r_parent, mut p_parent) = (Matrix3::identity(), Vector3::zeros());
        for (i, b) in self.bodies.iter().enumerate() {
            let origin = p_parent + r_parent * b.pos;
            let turn = Rotation3::from_axis_angle(&Unit::new_unchecked(b.axis), q[i] - b.ref_angle);
            let rot = r_parent * turn.matrix();
            f.rot[i] = rot;
            f.origin[i] = origin;
            f.axis[i] = rot * b.axis;
            f.com[i] = origin + rot * b.com;
            f.inertia[i] = rot * b.inertia * rot.transpose();
            (r_parent, p_parent) = (rot, origin);
        }
        f
    }

    /// End-effector position, m.
    pub fn ee_pos(&self, q: &SVector<f64, N>) -> Vector3<f64> {
        let f = self.frames(q);
        f.origin[N - 1] + f.rot[N - 1] * self.ee
    }

    /// End-effector orientation (the last body's).
    pub fn ee_quat(&self, q: &SVector<f64, N>) -> UnitQuaternion<f64> {
        let f = self.frames(q);
        UnitQuaternion::from_matrix(&f.rot[N - 1])
    }

    /// Linear and angular Jacobians of a point fixed in body `k`: column j
    /// is z_j × (x − p_j) and z_j for joints j ≤ k, zero beyond.
    pub fn point_jacobian(
        &self,
        f: &Frames<N>,
        k: usize,
        x: &Vector3<f64>,
    ) -> (SMatrix<f64, 3, N>, SMatrix<f64, 3, N>) {
        let mut jv = SMatrix::<f64, 3, N>::zeros();
        let mut jw = SMatrix::<f64, 3, N>::zeros();
        for j in 0..=k {
            jv.set_column(j, &f.axis[j].cross(&(x - f.origin[j])));
            jw.set_column(j, &f.axis[j]);
        }
        (jv, jw)
    }

    /// The 6×N end-effector Jacobian, linear rows first (abr_control's `J`).
    pub fn ee_jacobian(&self, q: &SVector<f64, N>) -> SMatrix<f64, 6, N> {
        let f = self.frames(q);
        let x = f.origin[N - 1] + f.rot[N - 1] * self.ee;
        let (jv, jw) = self.point_jacobian(&f, N - 1, &x);
        let mut j = SMatrix::<f64, 6, N>::zeros();
        j.fixed_view_mut::<3, N>(0, 0).copy_from(&jv);
        j.fixed_view_mut::<3, N>(3, 0).copy_from(&jw);
        j
    }
}
