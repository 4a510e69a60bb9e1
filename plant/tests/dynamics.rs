//! The plant against its definitions and closed forms: the spec's check
//! values, M symmetric positive definite, Jacobians equal to finite
//! differences, inverse and forward dynamics inverting each other, energy
//! conservation, closed-form one-link motion, IK round trips and the OSC
//! reaching its target.

use nalgebra::{Matrix3, SMatrix, SVector, Vector2, Vector3};
use plant::arms::{self, JACO_START};
use plant::ik::{dls_ik, reacher_ik, DlsConfig, IkError};
use plant::osc::{Osc, OscConfig};
use plant::replay::replay;
use plant::{Arm, Body, Integrator, State};
use proptest::prelude::*;

fn random_q<const N: usize>(arm: &Arm<N>, seed: &[f64]) -> SVector<f64, N> {
    SVector::from_fn(|i, _| {
        let (lo, hi) = arm.bodies[i].range.unwrap_or((-3.0, 3.0));
        lo + (hi - lo) * seed[i % seed.len()]
    })
}

/// M by its definition, for checking the composite-rigid-body algorithm.
fn mass_matrix_by_jacobians<const N: usize>(arm: &Arm<N>, q: &SVector<f64, N>) -> SMatrix<f64, N, N> {
    let f = arm.frames(q);
    let mut m = SMatrix::<f64, N, N>::zeros();
    for (k, b) in arm.bodies.iter().enumerate() {
        let (jv, jw) = arm.point_jacobian(&f, k, &f.com[k]);
        m += jv.transpose() * jv * b.mass + jw.transpose() * f.inertia[k] * jw;
        m[(k, k)] += b.armature;
    }
    m
}

#[test]
fn jaco_matches_the_spec_check_values() {
    let arm = arms::jaco2_arm_only();
    let up = SVector::from([0.0, arms::JACO_REF_3_14, arms::JACO_REF_3_14, 0.0, 0.0, 0.0]);
    assert!((arm.ee_pos(&up) - Vector3::new(0.0, 0.0641, 1.141)).norm() < 1e-9);
    let q = SVector::from(JACO_START);
    assert!((arm.ee_pos(&q) - Vector3::new(0.180375, 0.418341, 0.611963)).norm() < 1e-6);
    let diag = arm.mass_matrix(&q).diagonal();
    for (got, want) in diag.iter().zip([1.4653, 1.5543, 0.8722, 0.3824, 0.2084, 0.0250]) {
        assert!((got - want).abs() < 1e-4, "diag M {diag:?}");
    }
    // The spec lists the generalized gravity force Σ Jᵀ m g, the negative of the bias.
    let g = -arm.gravity_forces(&q);
    for (got, want) in g.iter().zip([0.0, 6.2578, -6.2580, 0.0076, 0.0005, 0.0053]) {
        assert!((got - want).abs() < 1e-4, "gravity {g:?}");
    }
}

#[test]
fn reacher_matches_the_spec_equations() {
    // spec §1: M11 = I_a + I_b + m2 l1² + 2k cos q2 + A, M12 = I_b + k cos q2, M22 = I_b + A.
    let arm = arms::reacher();
    let m = arm.mass_matrix(&SVector::from([0.4, 0.0]));
    assert!(
        (m[(0, 0)] - 1.001153).abs() < 1e-6
            && (m[(0, 1)] - 0.000403).abs() < 1e-6
            && (m[(1, 1)] - 1.000179).abs() < 1e-6,
        "{m}"
    );
    let (q2, qd) = (0.7, SVector::from([1.5, -2.0]));
    let k = 2.241003e-4;
    let h = arm.bias(&SVector::from([0.1, q2]), &qd);
    let want = [k * q2.sin() * -(2.0 * qd[0] * qd[1] + qd[1] * qd[1]), k * q2.sin() * qd[0] * qd[0]];
    assert!((h[0] - want[0]).abs() < 1e-9 && (h[1] - want[1]).abs() < 1e-9, "{h} vs {want:?}");
    // Fingertip kinematics.
    let q = SVector::from([0.3, -1.1]);
    let tip = arm.ee_pos(&q);
    let (c1, s1, c12, s12) = (0.3f64.cos(), 0.3f64.sin(), (-0.8f64).cos(), (-0.8f64).sin());
    assert!((tip - Vector3::new(0.1 * c1 + 0.11 * c12, 0.1 * s1 + 0.11 * s12, 0.01)).norm() < 1e-12);
}

proptest! {
    #[test]
    fn mass_matrix_is_spd_and_matches_its_definition(a in 0.0f64..1.0, b in 0.0f64..1.0, c in 0.0f64..1.0) {
        let jaco = arms::jaco2();
        let q = random_q(&jaco, &[a, b, c, 1.0 - a, 1.0 - b, 1.0 - c]);
        let m = jaco.mass_matrix(&q);
        prop_assert!((m - m.transpose()).amax() < 1e-12);
        prop_assert!(m.symmetric_eigenvalues().min() > 0.0);
        prop_assert!((m - mass_matrix_by_jacobians(&jaco, &q)).amax() < 1e-12);
        let reacher = arms::reacher();
        let q = random_q(&reacher, &[a, b]);
        let m = reacher.mass_matrix(&q);
        prop_assert!(m.symmetric_eigenvalues().min() > 0.0);
        prop_assert!((m - mass_matrix_by_jacobians(&reacher, &q)).amax() < 1e-12);
    }

    #[test]
    fn jacobian_equals_finite_differences(a in 0.0f64..1.0, b in 0.0f64..1.0, c in 0.0f64..1.0) {
        let arm = arms::jaco2();
        let q = random_q(&arm, &[a, b, c, b, a, c]);
        let j = arm.ee_jacobian(&q);
        let h = 1e-6;
        for i in 0..6 {
            let mut dq = SVector::<f64, 6>::zeros();
            dq[i] = h;
            let fd = (arm.ee_pos(&(q + dq)) - arm.ee_pos(&(q - dq))) / (2.0 * h);
            prop_assert!((fd - j.fixed_view::<3, 1>(0, i)).norm() < 1e-8, "column {}", i);
            // Angular part: the change of orientation, as a rotation vector.
            let dr = (arm.ee_quat(&(q + dq)) * arm.ee_quat(&(q - dq)).inverse()).scaled_axis() / (2.0 * h);
            prop_assert!((dr - j.fixed_view::<3, 1>(3, i)).norm() < 1e-6, "column {}", i);
        }
    }

    #[test]
    fn inverse_and_forward_dynamics_invert_each_other(a in 0.0f64..1.0, b in 0.0f64..1.0, v in -2.0f64..2.0, acc in -5.0f64..5.0) {
        let arm = arms::jaco2();
        let q = random_q(&arm, &[0.1 + 0.8 * a, 0.1 + 0.8 * b]);
        let qd = SVector::from([v, -v, 0.5 * v, v, -0.3 * v, v]);
        let qdd = SVector::from([acc, 0.5 * acc, -acc, 0.2 * acc, acc, -0.7 * acc]);
        let tau = arm.inverse_dynamics(&q, &qd, &qdd);
        prop_assert!((arm.forward_dynamics(&q, &qd, &tau) - qdd).amax() < 1e-8);
        let reacher = arms::reacher();
        let q = SVector::from([a, b]);
        let qd = SVector::from([v, -v]);
        let qdd = SVector::from([acc, -acc]);
        // Reacher's joints are damped: forward dynamics subtracts D q̇.
        let tau = reacher.inverse_dynamics(&q, &qd, &qdd) + qd * 1.0;
        prop_assert!((reacher.forward_dynamics(&q, &qd, &tau) - qdd).amax() < 1e-9);
    }
}

fn conservative<const N: usize>(mut arm: Arm<N>) -> Arm<N> {
    arm.gravity = Vector3::zeros();
    for b in &mut arm.bodies {
        b.damping = 0.0;
    }
    arm
}

#[test]
fn rk4_conserves_energy_without_damping_and_gravity() {
    let arm = conservative(arms::reacher());
    let mut s = State { t: 0.0, q: SVector::from([0.2, 0.5]), qd: SVector::from([1.0, 0.5]) };
    let e0 = arm.energy(&s.q, &s.qd);
    for _ in 0..100 {
        arm.step(&mut s, &SVector::zeros());
    }
    assert!((s.t - 1.0).abs() < 1e-9);
    let e1 = arm.energy(&s.q, &s.qd);
    assert!(((e1 - e0) / e0).abs() < 1e-6, "energy {e0} → {e1}");
    let mut jaco = conservative(arms::jaco2());
    jaco.integrator = Integrator::Rk4;
    let mut s = State { t: 0.0, q: SVector::from(JACO_START), qd: SVector::from([0.3, 0.2, -0.2, 0.5, 0.4, -0.6]) };
    let e0 = jaco.energy(&s.q, &s.qd);
    for _ in 0..1000 {
        jaco.step(&mut s, &SVector::zeros());
    }
    let e1 = jaco.energy(&s.q, &s.qd);
    assert!(((e1 - e0) / e0).abs() < 1e-6, "energy {e0} → {e1}");
}

/// A single rod of mass 1 kg and length 1 m turning about z (or about y, so
/// that gravity swings it), pivot at the origin.
fn one_link(axis: Vector3<f64>, damping: f64, integrator: Integrator, timestep: f64) -> Arm<1> {
    let (m, l) = (1.0, 1.0);
    let i_c = m * l * l / 12.0;
    Arm {
        name: "rod",
        bodies: [Body {
            name: "rod",
            pos: Vector3::zeros(),
            axis,
            ref_angle: 0.0,
            mass: m,
            com: Vector3::new(l / 2.0, 0.0, 0.0),
            inertia: Matrix3::from_diagonal(&Vector3::new(0.0, i_c, i_c)),
            damping,
            armature: 0.0,
            gear: 1.0,
            ctrl_range: None,
            range: None,
        }],
        ee: Vector3::new(l, 0.0, 0.0),
        gravity: arms::GRAVITY,
        timestep,
        integrator,
        limits: Default::default(),
    }
}

#[test]
fn one_link_matches_closed_forms() {
    let i_pivot = 1.0 / 3.0; // m l² / 3
                             // Constant torque about a vertical axis (gravity does no work): q = τ t² / 2I.
    let arm = one_link(Vector3::z(), 0.0, Integrator::Rk4, 0.01);
    let mut s = State::at_rest(SVector::from([0.0]));
    for _ in 0..100 {
        arm.step(&mut s, &SVector::from([0.5]));
    }
    assert!((s.q[0] - 0.5 / (2.0 * i_pivot)).abs() < 1e-12, "RK4 is exact for a quadratic: {}", s.q[0]);
    // Damped decay: q̇ = q̇0 e^(−b t / I); semi-implicit Euler with implicit
    // damping gives q̇0 / (1 + h b / I)^n, within O(h) of it.
    let arm = one_link(Vector3::z(), 0.2, Integrator::Euler, 0.001);
    let mut s = State { t: 0.0, q: SVector::from([0.0]), qd: SVector::from([2.0]) };
    for _ in 0..1000 {
        arm.step(&mut s, &SVector::zeros());
    }
    let exact = 2.0 * (-0.2 * 1.0 / i_pivot).exp();
    let discrete = 2.0 / (1.0 + 0.001 * 0.2 / i_pivot).powi(1000);
    assert!((s.qd[0] - discrete).abs() < 1e-12, "implicit damping step");
    assert!((s.qd[0] - exact).abs() / exact < 1e-3, "{} vs {exact}", s.qd[0]);
    // Free fall of a pendulum (axis y, gravity −z) from a small angle:
    // θ(t) = θ0 cos(ω t), ω² = m g (l/2) / I. About y, +q lowers the rod's
    // tip, so the rest angle is q = π/2 (hanging down).
    let arm = one_link(Vector3::y(), 0.0, Integrator::Rk4, 0.001);
    let theta0 = 0.01;
    let mut s = State::at_rest(SVector::from([std::f64::consts::FRAC_PI_2 + theta0]));
    let omega = (9.81 * 0.5 / i_pivot).sqrt();
    for n in 1..=2000 {
        arm.step(&mut s, &SVector::zeros());
        let want = theta0 * (omega * n as f64 * 0.001).cos();
        assert!((s.q[0] - std::f64::consts::FRAC_PI_2 - want).abs() < 1e-3 * theta0 + 1e-7, "step {n}");
    }
}

#[test]
fn reacher_ik_round_trips_and_reports_unreachable() {
    let arm = arms::reacher();
    for (x, y) in [(0.15, 0.05), (-0.1, 0.12), (0.02, -0.19), (0.2, 0.0)] {
        let sols = reacher_ik(x, y).unwrap();
        assert!(!sols.is_empty());
        for q in sols {
            let tip = arm.ee_pos(&SVector::from([q[0], q[1]]));
            assert!((Vector2::new(tip.x, tip.y) - Vector2::new(x, y)).norm() < 1e-6, "({x}, {y}) → {q}");
        }
    }
    assert!(matches!(reacher_ik(0.3, 0.0), Err(IkError::Unreachable { .. })));
    assert!(matches!(reacher_ik(0.0, 0.001), Err(IkError::Unreachable { .. })));
    assert_eq!(
        reacher_ik(0.22, 0.0).unwrap_err().to_string(),
        "target (0.2200, 0.0000) is 0.2200 m from the shoulder; Reacher reaches 0.010 to 0.210 m"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]
    #[test]
    fn jaco_ik_round_trips(a in 0.2f64..0.8, b in 0.2f64..0.8, c in 0.0f64..1.0) {
        let arm = arms::jaco2();
        let goal_q = random_q(&arm, &[c, a, b, 1.0 - c, a, b]);
        let target = arm.ee_pos(&goal_q);
        let q = dls_ik(&arm, &target, &SVector::from(JACO_START), &DlsConfig::default()).unwrap();
        prop_assert!((arm.ee_pos(&q) - target).norm() < 1e-6);
        for (i, body) in arm.bodies.iter().enumerate() {
            if let Some((lo, hi)) = body.range {
                prop_assert!(q[i] >= lo && q[i] <= hi);
            }
        }
    }
}

#[test]
fn jaco_ik_reports_an_unreachable_target() {
    let arm = arms::jaco2();
    let err =
        dls_ik(&arm, &Vector3::new(3.0, 0.0, 0.5), &SVector::from(JACO_START), &DlsConfig::default()).unwrap_err();
    assert!(matches!(err, IkError::NotConverged { residual_m, .. } if residual_m > 1.0), "{err}");
}

/// Runs the OSC for `steps` and returns (time of first entry into the 1 cm
/// ball, error after every step).
fn run_osc(cfg: OscConfig, offset: Vector3<f64>, steps: usize) -> (Option<f64>, Vec<f64>) {
    let arm = arms::jaco2();
    let mut s = State::at_rest(SVector::from(JACO_START));
    let target = arm.ee_pos(&s.q) + offset;
    let mut osc = Osc::new(cfg);
    let (mut reached, mut errors) = (None, Vec::with_capacity(steps));
    for _ in 0..steps {
        let u = osc.generate(&arm, &s.q, &s.qd, &target, None, None);
        arm.step(&mut s, &u);
        let e = (arm.ee_pos(&s.q) - target).norm();
        if reached.is_none() && e < 0.01 {
            reached = Some(s.t);
        }
        errors.push(e);
    }
    (reached, errors)
}

#[test]
fn osc_reaches_a_target_within_1_cm_in_under_3_s() {
    // The paper's gains, 16 cm away. abr_control's integral (a per-call sum,
    // ki·Σe ≈ a continuous gain of 20 s⁻¹ at 1 ms) speeds the approach and
    // then overshoots in a slow oscillation; issue 6 reports what that does
    // to the PID row of Table I.
    let (reached, errors) = run_osc(OscConfig::paper(), Vector3::new(0.10, -0.10, 0.08), 3000);
    let t = reached.expect("the OSC never came within 1 cm");
    assert!(t < 3.0, "reached at {t} s");
    assert!(errors[2999] < 0.1, "it stays in the neighbourhood");
}

#[test]
fn osc_without_integral_converges_without_overshoot() {
    // kp 20, kv 30: overdamped, time constant kv/kp = 1.5 s.
    let cfg = OscConfig { ki: 0.0, ..OscConfig::paper() };
    let (reached, errors) = run_osc(cfg, Vector3::new(0.10, -0.10, 0.08), 6000);
    assert!(errors.windows(2).all(|w| w[1] <= w[0] + 1e-9), "the error never grows");
    assert!(reached.is_some_and(|t| t < 6.0) && errors[5999] < 0.01);
}

#[test]
fn joint_control_holds_and_tracks_angles() {
    let arm = arms::jaco2();
    let mut s = State::at_rest(SVector::from(JACO_START));
    let goal = s.q + SVector::from([0.3, -0.2, 0.2, 0.1, -0.1, 0.2]);
    for _ in 0..4000 {
        let u = plant::osc::joint_control(&arm, &s.q, &s.qd, &goal, &SVector::zeros(), 100.0, 20.0);
        arm.step(&mut s, &u);
    }
    assert!((s.q - goal).amax() < 1e-3, "{}", s.q - goal);
}

#[test]
fn replay_steps_the_plant_open_loop() {
    let arm = arms::reacher();
    let torques: Vec<SVector<f64, 2>> =
        (0..50).map(|k| SVector::from([if k < 25 { 100.0 } else { -100.0 }, 500.0])).collect();
    let out = replay(&arm, State::at_rest(SVector::from([0.0, 0.0])), &torques);
    assert_eq!(out.len(), 51);
    assert!((out[50].t - 0.5).abs() < 1e-12);
    // The same as stepping by hand; torques above gear · 1 = 200 are clipped.
    let mut s = State::at_rest(SVector::from([0.0, 0.0]));
    for tau in &torques {
        arm.step(&mut s, &SVector::from([tau[0], tau[1].min(200.0)]));
    }
    assert_eq!(out[50].q, vec![s.q[0], s.q[1]]);
    // The elbow's soft limit holds it near 3 rad against a saturated push.
    let push: Vec<SVector<f64, 2>> = vec![SVector::from([0.0, 200.0]); 300];
    let end = replay(&arm, State::at_rest(SVector::from([0.0, 0.0])), &push);
    let q2 = end.last().unwrap().q[1];
    assert!(q2 > 2.9 && q2 < 3.2, "elbow at {q2}");
}

#[test]
fn osc_velocity_limit_caps_the_approach_speed() {
    // With vmax = 0.05 m/s the task force is capped at kv · vmax, so the end
    // effector cruises near 5 cm/s instead of the unlimited peak.
    let arm = arms::jaco2();
    let peak = |vmax: Option<[f64; 2]>| {
        let mut s = State::at_rest(SVector::from(JACO_START));
        let target = arm.ee_pos(&s.q) + Vector3::new(0.15, -0.15, 0.10);
        let mut osc = Osc::new(OscConfig { ki: 0.0, vmax, ..OscConfig::paper() });
        let mut best: f64 = 0.0;
        for _ in 0..2000 {
            let u = osc.generate(&arm, &s.q, &s.qd, &target, None, None);
            arm.step(&mut s, &u);
            let v = arm.ee_jacobian(&s.q).fixed_rows::<3>(0) * s.qd;
            best = best.max(v.norm());
        }
        best
    };
    let limited = peak(Some([0.05, 1.0]));
    assert!(limited < 0.06, "peak speed {limited} m/s");
    assert!(peak(None) > 1.5 * limited);
}

/// A rod about a vertical axis (gravity does no work), I = 1/3 at every
/// angle, limited to ±1 rad: A = M⁻¹ = dof_invweight0 = 3, so for a single
/// active limit MuJoCo's equations reduce to closed forms. With impedance d
/// and R = (1 − d)/d · A, the force is f = max(0, (aref − J a0) / (A + R))
/// = max(0, d (aref − J a0) / A), and J q̈ = (1 − d) J a0 + d aref.
fn limited_rod(integrator: Integrator) -> Arm<1> {
    let mut arm = one_link(Vector3::z(), 0.0, integrator, 0.001);
    arm.bodies[0].range = Some((-1.0, 1.0));
    arm
}

#[test]
fn joint_limits_follow_mujocos_soft_constraint() {
    let arm = limited_rod(Integrator::Rk4);
    let acc = |q: f64, qd: f64, tau: f64| {
        arm.forward_dynamics(&SVector::from([q]), &SVector::from([qd]), &SVector::from([tau]))[0]
    };
    let (tau_c, dmax) = (0.02, 0.95);
    let (k, b) = (1.0 / (dmax * dmax * tau_c * tau_c), 2.0 / (dmax * tau_c));
    assert!((arm.invweight0()[0] - 3.0).abs() < 1e-12);
    // 1 cm past the upper bound, at rest, no torque: d = dmax, J = −1,
    // aref = −k·d·pos = k·dmax·0.01, q̈ = −d·aref = −0.01 / τ².
    assert!((acc(1.01, 0.0, 0.0) + 0.01 / (tau_c * tau_c)).abs() < 1e-9, "{}", acc(1.01, 0.0, 0.0));
    // Within the impedance's width: 0.5 mm past, d = 0.925.
    let d = 0.925;
    let expect = -d * d * k * 0.0005;
    assert!((acc(1.0005, 0.0, 0.0) - expect).abs() < 1e-9, "{} vs {expect}", acc(1.0005, 0.0, 0.0));
    // Moving further out at 0.3 rad/s: aref = −b·(J q̇) − k·d·pos = 0.3 b + k·dmax·0.01.
    let expect = -dmax * (0.3 * b + k * dmax * 0.01);
    assert!((acc(1.01, 0.3, 0.0) - expect).abs() < 1e-9);
    // The lower bound pushes the other way.
    assert!((acc(-1.01, 0.0, 0.0) - 0.01 / (tau_c * tau_c)).abs() < 1e-9);
    // A torque into the range, stronger than the limit's pull: the limit
    // never pulls, so the joint accelerates as if unconstrained (a0 = 3 τ).
    assert!((acc(1.01, 0.0, -20.0) + 60.0).abs() < 1e-12);
    // A weaker one: J q̈ = (1 − d) J a0 + d aref.
    let (a0, aref) = (-3.0, k * dmax * 0.01);
    let expect = -((1.0 - dmax) * -a0 + dmax * aref);
    assert!((acc(1.01, 0.0, -1.0) - expect).abs() < 1e-9);
    // Inside the range nothing acts.
    assert_eq!(acc(0.99, 0.5, 0.0), 0.0);
}

#[test]
fn euler_adds_implicit_damping_after_the_limit_solve() {
    // MuJoCo solves the constraint with M, then steps (M + h·D) q̈ = τ_smooth + τ_limit.
    let mut arm = limited_rod(Integrator::Euler);
    arm.bodies[0].damping = 0.5;
    let (h, i) = (0.001, 1.0 / 3.0);
    let mut s = State { t: 0.0, q: SVector::from([1.01]), qd: SVector::from([0.0]) };
    arm.step(&mut s, &SVector::zeros());
    let f = i * 0.01 / (0.02 * 0.02); // the limit's joint force, −J·f, from the closed form above
    let qdd = -f / (i + h * 0.5);
    assert!((s.qd[0] - h * qdd).abs() < 1e-12, "{} vs {}", s.qd[0], h * qdd);
}

#[test]
fn simultaneous_limits_meet_the_optimality_conditions() {
    // Two Jaco joints past their bounds at once, pushed outwards: the
    // forces satisfy f ≥ 0, and (A + R) f = aref − J a0 on every row that
    // pushes, with A = J M⁻¹ Jᵀ at the pose (the convex problem's KKT conditions).
    let arm = arms::jaco2();
    let limited: Vec<usize> = (0..6).filter(|&i| arm.bodies[i].range.is_some()).collect();
    assert!(limited.len() >= 2, "Jaco2 has limited joints");
    let (j1, j2) = (limited[0], limited[1]);
    let mut q = SVector::from(JACO_START);
    let (lo1, _) = arm.bodies[j1].range.unwrap();
    let (_, hi2) = arm.bodies[j2].range.unwrap();
    q[j1] = lo1 - 0.02;
    q[j2] = hi2 + 0.01;
    let qd = SVector::zeros();
    let m = arm.mass_matrix(&q);
    let smooth = -arm.bias(&q, &qd);
    let tau = arm.limit_forces(&q, &qd, &m, &smooth);
    let rows = plant::limits::rows(
        &arm.limits,
        &std::array::from_fn(|i| arm.bodies[i].range),
        &q,
        &qd,
        &arm.invweight0(),
        arm.timestep,
    );
    assert_eq!(rows.len(), 2);
    let minv = m.try_inverse().unwrap();
    let a0 = minv * smooth;
    let f: Vec<f64> = rows.iter().map(|r| r.sign * tau[r.joint]).collect();
    for (i, ri) in rows.iter().enumerate() {
        assert!(f[i] >= 0.0);
        let lhs: f64 = rows
            .iter()
            .enumerate()
            .map(|(j, rj)| {
                ri.sign * rj.sign * minv[(ri.joint, rj.joint)] * f[j] + if i == j { ri.r * f[j] } else { 0.0 }
            })
            .sum();
        let rhs = ri.aref - ri.sign * a0[ri.joint];
        if f[i] > 0.0 {
            assert!((lhs - rhs).abs() < 1e-9 * rhs.abs().max(1.0), "row {i}: {lhs} vs {rhs}");
        } else {
            assert!(lhs >= rhs - 1e-9, "row {i} pulls: {lhs} < {rhs}");
        }
    }
    // Only the limited joints feel a force.
    for i in 0..6 {
        if i != j1 && i != j2 {
            assert_eq!(tau[i], 0.0);
        }
    }
}
