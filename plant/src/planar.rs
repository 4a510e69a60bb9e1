//! The planar special case: when every hinge turns about its body's z axis,
//! all world axes stay along z and the chain moves in the x–y plane. The
//! same composite-rigid-body and Newton–Euler recursions then need only 2-D
//! vectors and scalar inertias (Reacher's RK4 evaluates them four times a
//! step). Results equal the general path's (tested to 1e-12).

use nalgebra::{SMatrix, SVector, Vector2};

use crate::model::Arm;

fn cross(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

/// ẑ × v.
fn perp(v: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v.y, v.x)
}

impl<const N: usize> Arm<N> {
    /// Whether every joint axis is ±z in its body frame.
    pub fn is_planar(&self) -> bool {
        self.bodies.iter().all(|b| b.axis.x == 0.0 && b.axis.y == 0.0)
    }

    /// M(q) and the bias b(q, q̇) of a planar chain.
    pub(crate) fn planar_mass_and_bias(
        &self,
        q: &SVector<f64, N>,
        qd: &SVector<f64, N>,
    ) -> (SMatrix<f64, N, N>, SVector<f64, N>) {
        let rot = |angle: f64, v: Vector2<f64>| {
            let (s, c) = angle.sin_cos();
            Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y)
        };
        let mut origin = [Vector2::zeros(); N];
        let mut com = [Vector2::zeros(); N];
        let mut sign = [0.0; N];
        let (mut angle, mut p) = (0.0, Vector2::zeros());
        for (i, b) in self.bodies.iter().enumerate() {
            p += rot(angle, b.pos.xy());
            sign[i] = b.axis.z.signum();
            angle += sign[i] * (q[i] - b.ref_angle);
            origin[i] = p;
            com[i] = p + rot(angle, b.com.xy());
        }
        // Mass matrix by composite rigid bodies.
        let mut m = SMatrix::<f64, N, N>::zeros();
        let (mut mass, mut moment, mut inertia_o) = (0.0, Vector2::zeros(), 0.0);
        for j in (0..N).rev() {
            let b = &self.bodies[j];
            mass += b.mass;
            moment += com[j] * b.mass;
            inertia_o += b.inertia[(2, 2)] + b.mass * com[j].norm_squared();
            let p = origin[j];
            // Inertia about p_j: J_o − 2 p·h + M |p|².
            let inertia_p = inertia_o - 2.0 * p.dot(&moment) + mass * p.norm_squared();
            let force = perp(&(moment - p * mass)) * sign[j];
            let torque = inertia_p * sign[j];
            for i in 0..=j {
                let v = sign[i] * (torque + cross(&(p - origin[i]), &force));
                m[(i, j)] = v;
                m[(j, i)] = v;
            }
            m[(j, j)] += b.armature;
        }
        // Bias by Newton–Euler with q̈ = 0: in-plane gravity enters as a base
        // acceleration; gravity along z does no work about z.
        let mut force = [Vector2::zeros(); N];
        let mut moment_about = [0.0; N];
        let (mut w, mut a, mut p_parent) = (0.0, -self.gravity.xy(), Vector2::zeros());
        for (i, b) in self.bodies.iter().enumerate() {
            let r = origin[i] - p_parent;
            a += -r * (w * w);
            w += sign[i] * qd[i];
            let c = com[i] - origin[i];
            let a_com = a - c * (w * w);
            force[i] = a_com * b.mass;
            moment_about[i] = cross(&c, &force[i]);
            p_parent = origin[i];
        }
        let mut bias = SVector::<f64, N>::zeros();
        let (mut f_child, mut n_child) = (Vector2::zeros(), 0.0);
        for i in (0..N).rev() {
            let lever = if i + 1 < N { origin[i + 1] - origin[i] } else { Vector2::zeros() };
            let fi = force[i] + f_child;
            let ni = moment_about[i] + n_child + cross(&lever, &f_child);
            bias[i] = sign[i] * ni;
            (f_child, n_child) = (fi, ni);
        }
        (m, bias)
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{SVector, Vector3};
    use proptest::prelude::*;

    use crate::arms;

    proptest! {
        #[test]
        fn planar_path_equals_the_general_path(q1 in -3.0f64..3.0, q2 in -3.0f64..3.0, v1 in -5.0f64..5.0, v2 in -5.0f64..5.0, gx in -10.0f64..10.0) {
            let mut arm = arms::reacher();
            arm.gravity = Vector3::new(gx, 0.5 * gx, -9.81); // in-plane gravity too
            arm.bodies[1].axis = -Vector3::z(); // a reversed axis
            prop_assert!(arm.is_planar());
            let (q, qd) = (SVector::from([q1, q2]), SVector::from([v1, v2]));
            let (m, b) = arm.planar_mass_and_bias(&q, &qd);
            let f = arm.frames(&q);
            prop_assert!((m - arm.mass_matrix_at(&f)).amax() < 1e-12);
            prop_assert!((b - arm.inverse_dynamics_at(&f, &qd, &SVector::zeros())).amax() < 1e-12);
        }
    }
}
