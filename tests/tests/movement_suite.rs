//! `host experiment suite` as a user runs it: the held-out split of both
//! arms under every controller, the same suite.json twice, one row per
//! movement and controller, the summary's spreads in order, a figure; bad
//! sizes refused.

use std::process::Command;

use e2e::{bin, Scratch};

fn suite(args: &[&str]) -> std::process::Output {
    Command::new(bin("host")).args(["experiment", "suite"]).args(args).output().unwrap()
}

#[test]
fn the_suite_runs_every_controller_on_the_same_movements_reproducibly() {
    let dir = Scratch::new("suite");
    for arm in ["reacher", "jaco"] {
        let (a, b) = (dir.path(&format!("{arm}-a")), dir.path(&format!("{arm}-b")));
        for out in [&a, &b] {
            let o = suite(&["--arm", arm, "--steps-per-joint", "1", "--reaches", "2", "--out", out.to_str().unwrap()]);
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            let table = String::from_utf8_lossy(&o.stdout);
            for c in ["pid-joint", "pid", "snn-cpu", "snn-chip"] {
                assert!(table.lines().any(|l| l == c), "no block for {c} in\n{table}");
            }
            for c in ["snn-cpu: acceptance", "snn-chip: acceptance"] {
                assert!(table.lines().any(|l| l == c), "no {c} in\n{table}");
            }
        }
        let json = std::fs::read_to_string(a.join("suite.json")).unwrap();
        assert_eq!(json, std::fs::read_to_string(b.join("suite.json")).unwrap(), "{arm}: the same suite twice");
        let r: serde_json::Value = serde_json::from_str(&json).unwrap();
        assert_eq!(r["split"], "held-out");
        let joints = if arm == "jaco" { 6 } else { 2 };
        let rows = r["rows"].as_array().unwrap();
        assert_eq!(rows.len(), 4 * (joints + 2), "{arm}: one row per movement and controller");
        for row in rows {
            let m = row["movement"].as_str().unwrap();
            assert!(m.starts_with("step j") || m.starts_with("reach "), "{m}");
            assert!(row["rest_ee_pp_m"].as_f64().unwrap() >= 0.0);
        }
        for (controller, spreads) in r["summary"].as_array().unwrap().iter().map(|s| (&s[0], &s[1])) {
            for s in spreads.as_array().unwrap() {
                let v = &s[1];
                let (med, p90, worst) = (v["median"].as_f64(), v["p90"].as_f64(), v["worst"].as_f64());
                if let (Some(m), Some(p), Some(w)) = (med, p90, worst) {
                    let up = s[0] == "min_jerk_r2" || s[0] == "sparc";
                    let ordered = if up { m >= p && p >= w } else { m <= p && p <= w };
                    assert!(ordered, "{arm} {controller} {}: {m} {p} {w}", s[0]);
                }
            }
        }
        let acceptance = r["acceptance"].as_array().unwrap();
        let judged: Vec<&str> = acceptance.iter().map(|a| a[0].as_str().unwrap()).collect();
        assert_eq!(judged, ["snn-cpu", "snn-chip"], "{arm}: the spiking controllers are judged");
        for a in acceptance {
            let checks = a[1].as_array().unwrap();
            assert_eq!(checks.len(), 8, "{arm}: every criterion with both baselines in the run");
            assert!(checks.iter().all(|c| c["pass"].is_boolean() && !c["value"].as_str().unwrap().is_empty()));
        }
        let png = std::fs::read(a.join("speed_profiles.png")).unwrap();
        assert_eq!(&png[..4], b"\x89PNG");
    }
}

#[test]
fn splits_differ_and_sizes_are_bounded() {
    let dir = Scratch::new("suite-splits");
    let names = |split: &str| {
        let out = dir.path(split);
        let o =
            suite(&["--arm", "reacher", "--split", split, "--controller", "pid-joint", "--out", out.to_str().unwrap()]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("suite.json")).unwrap()).unwrap();
        r["rows"]
            .as_array()
            .unwrap()
            .iter()
            .map(|row| row["movement"].as_str().unwrap().to_string())
            .collect::<Vec<_>>()
    };
    let (tune, held) = (names("tune"), names("held-out"));
    assert_eq!(tune.len(), held.len());
    let steps = |v: &[String]| v.iter().filter(|m| m.starts_with("step")).cloned().collect::<Vec<_>>();
    assert_ne!(steps(&tune), steps(&held), "the splits draw different step sizes");
    let o = suite(&["--steps-per-joint", "1000"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--steps-per-joint"), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn the_chip_runs_a_netlist_given_on_the_command_line() {
    let dir = Scratch::new("suite-netlist");
    let netlist = concat!(env!("CARGO_MANIFEST_DIR"), "/../compiler/netlists/jaco.toml");
    let out = dir.path("recruit");
    let args = ["--controller", "snn-chip", "--steps-per-joint", "0", "--reaches", "1"];
    let o = suite(&[&args[..], &["--netlist", netlist, "--out", out.to_str().unwrap()]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("suite.json")).unwrap()).unwrap();
    assert_eq!(r["rows"].as_array().unwrap().len(), 1);
    // A netlist with the wrong number of joints for the arm is refused by name.
    let reacher = concat!(env!("CARGO_MANIFEST_DIR"), "/../compiler/netlists/reacher.toml");
    let o = suite(&[&args[..], &["--netlist", reacher, "--out", out.to_str().unwrap()]].concat());
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("joint"), "{err}");
}
