//! The two arms of the paper, with the parameters of shared/spec/plant.md.

use nalgebra::{Matrix3, Vector3};

use crate::geom::{capsule_x, combine, point, sphere, MassProps};
use crate::model::{Arm, Body, Integrator, LimitModel};

/// Gravity in every model, m/s².
pub const GRAVITY: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

/// Model steps per Reacher environment step (every gym version: 2 × 0.01 s).
pub const REACHER_FRAME_SKIP: usize = 2;

/// Reacher's link lengths to the fingertip, m (spec §1 kinematics).
pub const REACHER_L1: f64 = 0.10;
/// Second link length to the fingertip, m.
pub const REACHER_L2: f64 = 0.11;

/// Gym's Reacher (reacher.xml): two hinges about z, masses and inertias
/// from the capsule and fingertip geoms, armature 1, damping 1, gear 200,
/// control range ±1, elbow range ±3 rad, RK4 at 0.01 s (frame skip 2 is an
/// environment-level notion: one env step is two of these).
pub fn reacher() -> Arm<2> {
    let link = capsule_x(0.0, 0.1, 0.01);
    let body1 = combine(&link, &sphere(Vector3::new(0.11, 0.0, 0.0), 0.01));
    let hinge = |name, pos: Vector3<f64>, m: MassProps, range| Body {
        name,
        pos,
        axis: Vector3::z(),
        ref_angle: 0.0,
        mass: m.mass,
        com: m.com,
        inertia: m.inertia,
        damping: 1.0,
        armature: 1.0,
        gear: 200.0,
        ctrl_range: Some((-1.0, 1.0)),
        range,
    };
    Arm {
        name: "reacher",
        bodies: [
            hinge("body0", Vector3::new(0.0, 0.0, 0.01), link, None),
            hinge("body1", Vector3::new(0.1, 0.0, 0.0), body1, Some((-3.0, 3.0))),
        ],
        ee: Vector3::new(0.11, 0.0, 0.0),
        gravity: GRAVITY,
        timestep: 0.01,
        integrator: Integrator::Rk4,
        limits: LimitModel::default(),
    }
}

/// jaco2.xml writes the reference angle of joints 1 and 2 as 3.14, not π.
#[allow(clippy::approx_constant)]
pub const JACO_REF_3_14: f64 = 3.14;

/// abr_control's starting pose for Jaco2, rad (its literal values).
#[allow(clippy::approx_constant)]
pub const JACO_START: [f64; 6] = [2.0, 3.14, 1.57, 4.71, 0.0, 3.04];

/// Mass of one finger segment (Kinova URDF), kg; six segments are locked.
pub const FINGER_SEGMENT_KG: f64 = 0.01;
/// Where the locked fingers' mass is lumped in link6, m (spec §7).
pub const FINGER_LUMP_Z: f64 = 0.14;

/// abr_control's Jaco2 MuJoCo model (jaco2.xml): six hinges, fingers locked
/// with their 6 × 0.01 kg lumped into link6 at z = 0.14 (spec §7), no joint
/// damping or armature, gear 1 without a control range, Euler at 0.001 s
/// (abr_control's `Mujoco(dt=0.001)`), end effector at the palm (0, 0, 0.12).
pub fn jaco2() -> Arm<6> {
    let mut arm = jaco2_arm_only();
    let b = &mut arm.bodies[5];
    let hand = MassProps { mass: b.mass, com: b.com, inertia: b.inertia };
    let fingers = point(6.0 * FINGER_SEGMENT_KG, Vector3::new(0.0, 0.0, FINGER_LUMP_Z));
    let lumped = combine(&hand, &fingers);
    (b.mass, b.com, b.inertia) = (lumped.mass, lumped.com, lumped.inertia);
    arm
}

/// Jaco2 without the finger mass: the model behind the spec's check values.
pub fn jaco2_arm_only() -> Arm<6> {
    #[allow(clippy::too_many_arguments)]
    fn link(
        name: &'static str,
        pos: [f64; 3],
        axis: [f64; 3],
        ref_angle: f64,
        range: Option<(f64, f64)>,
        mass: f64,
        com: [f64; 3],
        inertia: f64,
    ) -> Body {
        Body {
            name,
            pos: Vector3::from(pos),
            axis: Vector3::from(axis).normalize(),
            ref_angle,
            mass,
            com: Vector3::from(com),
            inertia: Matrix3::identity() * inertia,
            damping: 0.0,
            armature: 0.0,
            gear: 1.0,
            ctrl_range: None,
            range,
        }
    }
    Arm {
        name: "jaco2",
        bodies: [
            link("link1", [0.0, 0.0, 0.157], [0.0, 0.0, -1.0], 0.0, None, 0.754, [-0.000042, -0.001285, 0.112784], 0.3),
            link(
                "link2",
                [0.0, 0.0016, 0.1186],
                [0.0, -1.0, 0.0],
                JACO_REF_3_14,
                Some((0.872665, 5.41052)),
                1.010,
                [0.000014, 0.009353, 0.329006],
                0.3,
            ),
            link(
                "link3",
                [0.0, 0.0, 0.410],
                [0.0, 1.0, 0.0],
                JACO_REF_3_14,
                Some((0.331613, 5.95157)),
                0.559,
                [-0.000039, -0.018069, 0.153270],
                0.275,
            ),
            link("link4", [0.0, -0.0115, 0.2072], [0.0, 0.0, -1.0], 0.0, None, 0.417, [0.0, 0.032302, 0.059705], 0.175),
            link("link5", [0.0, 0.037, 0.0641], [0.0, -1.9, -1.1], 0.0, None, 0.417, [0.0, 0.035545, 0.057833], 0.175),
            link(
                "link6",
                [0.0, 0.037, 0.0641],
                [0.0, 0.0, -1.0],
                0.0,
                None,
                0.727,
                [0.000030, -0.006840, 0.082220],
                0.025,
            ),
        ],
        ee: Vector3::new(0.0, 0.0, 0.12),
        gravity: GRAVITY,
        timestep: 0.001,
        integrator: Integrator::Euler,
        limits: LimitModel::default(),
    }
}
