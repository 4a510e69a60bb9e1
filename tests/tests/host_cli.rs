//! `host run` as a user runs it: the main job on the embedded chip writes
//! its trajectory, spikes and metrics; bad arguments exit 2.

use std::process::Command;

use e2e::{bin, Scratch};

#[test]
fn host_run_writes_trajectory_spikes_and_metrics() {
    let dir = Scratch::new("hostrun");
    let out = dir.path("run");
    let o = Command::new(bin("host"))
        .args(["run", "--arm", "jaco", "--controller", "snn-chip", "--duration", "0.5", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let traj = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let header = traj.lines().next().unwrap();
    assert!(header.starts_with("t,q1,q2,q3,q4,q5,q6,qd1") && header.ends_with("ee_x,ee_y,ee_z"), "{header}");
    assert_eq!(traj.lines().count(), 1 + 501);
    let spikes = std::fs::read_to_string(out.join("spikes.csv")).unwrap();
    assert!(spikes.lines().any(|l| l.contains(",j1.e,")), "joint 1's extensor fired");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["joints"].as_array().map(Vec::len), Some(6));
    for key in ["peak_jerk", "integrated_squared_jerk", "ldlj", "sparc"] {
        assert!(m["end_effector"][key].is_number(), "{key}");
    }
    for png in ["joint1.png", "path.png", "raster.png"] {
        let bytes = std::fs::read(out.join(png)).unwrap();
        assert!(bytes.starts_with(b"\x89PNG\r\n\x1a\n") && bytes.len() > 1000, "{png} is a PNG");
    }
}

#[test]
fn host_run_refuses_bad_arguments() {
    let o = Command::new(bin("host")).args(["run", "--targets", "1,2,3"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("6 joint angles"));
    let o = Command::new(bin("host")).args(["run", "--duration", "-1"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn host_plant_replays_torques_open_loop() {
    let dir = Scratch::new("plant");
    let torques = dir.path("tau.csv");
    std::fs::write(&torques, "tau1,tau2\n100,50\n100,50\n-50,0\n").unwrap();
    let out = dir.path("states.csv");
    let o = Command::new(bin("host"))
        .args(["plant", "--arm", "reacher", "--torques", torques.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "t,q1,q2,qd1,qd2,ee_x,ee_y,ee_z");
    assert_eq!(lines.len(), 1 + 4, "the initial state and one row per torque row");
    assert!(lines[1].starts_with("0.000000,0.000000000,0.000000000"));
    std::fs::write(&torques, "1,2\n3\n").unwrap();
    let o = Command::new(bin("host"))
        .args(["plant", "--arm", "reacher", "--torques", torques.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("tau.csv:2: 1 torques; this arm has 2 joints"));
}

#[test]
fn host_run_follows_a_schedule_and_end_effector_targets() {
    let dir = Scratch::new("schedule");
    let file = dir.path("targets.csv");
    std::fs::write(&file, "t,q1,q2,q3,q4,q5,q6\n0,2.3,3.14,1.57,4.71,0,3.04\n0.5,2.0,3.14,1.57,4.71,0,3.04\n").unwrap();
    let out = dir.path("a");
    let o = Command::new(bin("host"))
        .args([
            "run",
            "--controller",
            "pid",
            "--targets-file",
            file.to_str().unwrap(),
            "--duration",
            "1",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let traj = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let header: Vec<&str> = traj.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "target1").unwrap();
    let rows: Vec<Vec<&str>> = traj.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert!(rows[10][col].starts_with("2.3"), "the first target at t = 0.01");
    assert!(rows[900][col].starts_with("2.0"), "the second from t = 0.5");
    // An unreachable end-effector target is refused with the IK's residual.
    let o = Command::new(bin("host"))
        .args(["run", "--ee-target", "3,0,0", "--out", dir.path("b").to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("IK did not converge"));
    // Random targets are reproducible from their seed.
    let runs: Vec<String> = (0..2)
        .map(|i| {
            let out = dir.path(&format!("r{i}"));
            let o = Command::new(bin("host"))
                .args([
                    "run",
                    "--controller",
                    "pid",
                    "--random",
                    "2",
                    "--interval",
                    "0.3",
                    "--seed",
                    "7",
                    "--duration",
                    "0.6",
                    "--out",
                    out.to_str().unwrap(),
                ])
                .output()
                .unwrap();
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            std::fs::read_to_string(out.join("trajectory.csv")).unwrap()
        })
        .collect();
    assert_eq!(runs[0], runs[1]);
}
