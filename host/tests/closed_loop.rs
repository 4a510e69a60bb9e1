//! The closed loop on Jaco2: the spiking controller on the embedded chip and
//! the OSC baseline both bring the arm to its target (Table I's movement).

use host::run::{embedded_jaco, metrics, run_jaco, run_schedule, ControllerKind};

fn targets() -> ([f64; 6], [f64; 6]) {
    let start = plant::arms::JACO_START;
    let mut target = start;
    target[0] += 0.5;
    (start, target)
}

#[test]
fn snn_chip_brings_joint_1_to_its_target() {
    let (start, target) = targets();
    let (snn, mut link) = embedded_jaco().unwrap();
    let rec = run_jaco(ControllerKind::SnnChip, start, target, 3.0, Some(&mut link), Some(&snn)).unwrap();
    let m = metrics(&rec, 0.001);
    assert!(m.final_error_rad[0].abs() < 0.02, "joint 1 ends {} rad off", m.final_error_rad[0]);
    let j1 = m.joints[0].as_ref().expect("joint 1 steps");
    assert!(j1.overshoot_pct < 10.0, "overshoot {}", j1.overshoot_pct);
    assert!(rec.spikes.iter().any(|&(_, k, _)| rec.probes[k] == "j1.e"), "the extensor drove it");
    assert!(
        m.chip_energy_per_step_nj > Some(0.0) && m.chip_latency_per_step_us > Some(0.0),
        "the frames carry the cost model"
    );
    assert!(m.joints[1].is_none(), "joint 2 has no step to respond to");
    // The other joints were not asked to move and stay put.
    for j in 1..6 {
        assert!(m.final_error_rad[j].abs() < 0.02, "joint {} drifted {}", j + 1, m.final_error_rad[j]);
    }
}

#[test]
fn pid_brings_the_end_effector_to_the_target_pose() {
    // The OSC aims at the end-effector position of the target pose. Its
    // integral (abr_control's per-call sum) overshoots and swings back
    // slowly (docs/plant.md), so the end effector passes the goal and
    // settles near it.
    let (start, target) = targets();
    let rec = run_jaco(ControllerKind::Pid, start, target, 8.0, None, None).unwrap();
    let arm = plant::arms::jaco2();
    let goal = arm.ee_pos(&nalgebra::SVector::from(target));
    let dist = |p: &[f64; 3]| ((p[0] - goal.x).powi(2) + (p[1] - goal.y).powi(2) + (p[2] - goal.z).powi(2)).sqrt();
    let closest = rec.ee.iter().map(dist).fold(f64::INFINITY, f64::min);
    assert!(closest < 0.02, "it never came within 2 cm ({closest} m)");
    assert!(dist(rec.ee.last().unwrap()) < 0.03, "it ends {} m away", dist(rec.ee.last().unwrap()));
}

#[test]
fn runs_are_deterministic() {
    let (start, target) = targets();
    let run = || {
        let (snn, mut link) = embedded_jaco().unwrap();
        run_jaco(ControllerKind::SnnChip, start, target, 0.5, Some(&mut link), Some(&snn)).unwrap().q
    };
    assert_eq!(run(), run());
}

#[test]
fn snn_cpu_reaches_the_target_and_facilitation_slows_the_start() {
    use host::snn_cpu::Ablation;
    let (start, target) = targets();
    // The paper's step and network, without the GO signal and the large
    // motor units (ours), which set the start themselves.
    let mut setup = host::run::jaco_setup();
    setup.tuning.snn.go_ms = Some(0.0);
    setup.tuning.snn.cpu.w_large = 0.0;
    let run = |ablation| {
        let kind = ControllerKind::SnnCpu(ablation);
        run_schedule(&setup, kind, start, &[(0.0, target)], 3.0, None, None, &mut |_| {}).unwrap()
    };
    let full = run(Ablation::default());
    let m = metrics(&full, 0.001);
    assert!(m.final_error_rad[0].abs() < 0.05, "joint 1 ends {} rad off", m.final_error_rad[0]);
    let j1 = m.joints[0].as_ref().expect("joint 1 steps");
    assert!(j1.overshoot_pct < 5.0, "overshoot {}", j1.overshoot_pct);
    // When joint 1 has covered a tenth of the step.
    let start_s = |rec: &host::run::Trajectory| {
        let k = rec.q.iter().position(|q| q[0] - start[0] >= 0.1 * (target[0] - start[0])).unwrap();
        rec.t[k]
    };
    let bare = run(Ablation { psi: true, facilitation: true });
    let (s_full, s_bare) = (start_s(&full), start_s(&bare));
    assert!(s_bare < s_full, "without facilitation and PSI the movement starts sooner: {s_bare} vs {s_full} s");
}

#[test]
fn reacher_calibration_and_torque_increments() {
    use host::run::{calibrate_reacher, compile_controller, embedded, reacher_setup};
    // The paper's calibration: the torque impulse that moves a joint by the
    // angle step. Armature dominates and damping is 1 N·m·s, so it is close
    // to Δθ · b / dt = 0.002 · 1 / 0.01 = 0.2 N·m.
    let twitch = calibrate_reacher(0.002, 0.0).unwrap();
    assert_eq!(twitch.profile_nm.len(), 1, "one plant step: the paper's impulse");
    for tau in twitch.profile_nm[0] {
        assert!((tau - 0.2).abs() < 0.01, "{tau}");
    }
    // The loop, with the shipped actuation (the chip network's twitches).
    let shipped = host::config::shipped().reacher;
    let setup = reacher_setup(host::run::reacher_actuation(&shipped.snn).unwrap());
    let snn = compile_controller(None, "reacher", &shipped).unwrap();
    let mut link = embedded(&snn.image).unwrap();
    let rec = run_schedule(
        &setup,
        ControllerKind::SnnChip,
        [0.0, 0.0],
        &[(0.0, [0.5, 0.0])],
        3.0,
        Some(&mut link),
        Some(&snn),
        &mut |_| {},
    )
    .unwrap();
    let q1: Vec<f64> = rec.q.iter().map(|q| q[0]).collect();
    // The loop drives the joint to its target and keeps it there.
    let step = shipped.snn.angle_step(ControllerKind::SnnChip);
    assert!(q1.iter().all(|&q| q < 0.5 * 1.02), "no more than 2 % overshoot");
    assert!((q1[q1.len() - 1] - 0.5).abs() <= step, "the shoulder ends within one angle step of its target");
    assert_eq!(rec.t.len(), 301, "10 ms plant steps");
}

#[test]
fn every_controller_can_follow_a_minimum_jerk_reference() {
    use host::reference::Reference;
    use host::run::{compile_controller, reacher_actuation, reacher_setup, run_schedule};
    let shipped = host::config::shipped().reacher;
    let setup = host::run::ArmSetup {
        tuning: shipped,
        reference: Reference::MinJerk { base_s: 1.0, per_rad_s: 0.5 },
        ..reacher_setup(reacher_actuation(&shipped.snn).unwrap())
    };
    let schedule = [(0.0, [0.6, 0.0])];
    // The joint baseline is commanded the plan: half way at half its 1.3 s.
    let pid =
        run_schedule(&setup, ControllerKind::JointPid, [0.0; 2], &schedule, 3.0, None, None, &mut |_| {}).unwrap();
    // (Each row holds the command applied over the step that ends there.)
    let half = pid.t.iter().position(|&t| (t - 0.65).abs() < 1e-9).unwrap();
    assert!((pid.command[half + 1][0] - 0.3).abs() < 1e-9, "{:?}", pid.command[half + 1]);
    assert!((pid.command.last().unwrap()[0] - 0.6).abs() < 1e-12, "and the target at the end");
    // The CPU network gets there on the plan's time, without overshoot.
    let snn = compile_controller(None, "reacher", &shipped).unwrap();
    let kind = ControllerKind::SnnCpu(Default::default());
    let rec = run_schedule(&setup, kind, [0.0; 2], &schedule, 3.0, None, Some(&snn), &mut |_| {}).unwrap();
    let q1: Vec<f64> = rec.q.iter().map(|q| q[0]).collect();
    assert!(q1.iter().all(|&q| q < 0.6 * 1.02), "no more than 2 % overshoot");
    assert!((q1[q1.len() - 1] - 0.6).abs() <= shipped.snn.angle_step_rad, "within one angle step at 3 s");
    let at_half = q1[half];
    assert!(at_half > 0.02 && at_half <= 0.3, "moving, and behind the plan half way through it: {at_half}");
}
