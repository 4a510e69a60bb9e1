//! Mass and inertia of geoms the way MuJoCo computes them with
//! `inertiafromgeom` (`mujoco:src/user/user_objects.cc`, GetVolume /
//! SetInertia; formulas in shared/spec/plant.md §1).

use nalgebra::{Matrix3, Vector3};

/// MuJoCo's default geom density, kg/m³.
pub const DEFAULT_DENSITY: f64 = 1000.0;

/// A rigid mass: mass, centre of mass and inertia about it (one frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassProps {
    /// kg.
    pub mass: f64,
    /// m.
    pub com: Vector3<f64>,
    /// kg·m², about `com`.
    pub inertia: Matrix3<f64>,
}

/// A capsule of radius `r` from `from` to `to` lying along the x axis.
pub fn capsule_x(from: f64, to: f64, r: f64) -> MassProps {
    use std::f64::consts::PI;
    let h = (to - from).abs();
    let volume = PI * (r * r * h + 4.0 * r * r * r / 3.0);
    let m = DEFAULT_DENSITY * volume;
    let m_s = m * 4.0 * r / (4.0 * r + 3.0 * h);
    let m_c = m - m_s;
    let axial = m_c * r * r / 2.0 + 2.0 * m_s * r * r / 5.0;
    let transverse = m_c * (3.0 * r * r + h * h) / 12.0 + 2.0 * m_s * r * r / 5.0 + m_s * h * (3.0 * r + 2.0 * h) / 8.0;
    MassProps {
        mass: m,
        com: Vector3::new((from + to) / 2.0, 0.0, 0.0),
        inertia: Matrix3::from_diagonal(&Vector3::new(axial, transverse, transverse)),
    }
}

/// A solid sphere of radius `r` centred at `at`.
pub fn sphere(at: Vector3<f64>, r: f64) -> MassProps {
    let m = DEFAULT_DENSITY * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    MassProps { mass: m, com: at, inertia: Matrix3::identity() * (2.0 * m * r * r / 5.0) }
}

/// A point mass at `at`.
pub fn point(mass: f64, at: Vector3<f64>) -> MassProps {
    MassProps { mass, com: at, inertia: Matrix3::zeros() }
}

/// Two masses as one: combined centre of mass and inertia by the parallel-axis theorem.
pub fn combine(a: &MassProps, b: &MassProps) -> MassProps {
    let mass = a.mass + b.mass;
    let com = (a.com * a.mass + b.com * b.mass) / mass;
    let shift = |p: &MassProps| {
        let d = p.com - com;
        p.inertia + (Matrix3::identity() * d.dot(&d) - d * d.transpose()) * p.mass
    };
    MassProps { mass, com, inertia: shift(a) + shift(b) }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The derived values of shared/spec/plant.md §1.
    #[test]
    fn reacher_geoms_match_the_spec() {
        let link = capsule_x(0.0, 0.1, 0.01);
        assert!((link.mass - 3.560472e-2).abs() < 1e-8);
        assert!((link.inertia[(1, 1)] - 3.917566e-5).abs() < 1e-11);
        assert!((link.inertia[(0, 0)] - 1.738348e-6).abs() < 1e-12);
        let tip = sphere(Vector3::new(0.11, 0.0, 0.0), 0.01);
        assert!((tip.mass - 4.188790e-3).abs() < 1e-9);
        let body1 = combine(&link, &tip);
        assert!((body1.mass - 3.979351e-2).abs() < 1e-8);
        assert!((body1.com.x - 0.056316).abs() < 1e-6);
        assert!((body1.inertia[(2, 2)] - 5.283553e-5).abs() < 1e-10);
    }
}
