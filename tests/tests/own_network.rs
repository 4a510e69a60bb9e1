//! A user's own network, as a new user meets the tools: shipped netlists
//! written out and run from outside the checkout, `host run --netlist`,
//! `chipemu run --inputs`, `netlist report`'s names, and the command-line
//! defects that shut them out (negative numbers, targets out of range,
//! silent truncation, stale outputs, doubled error causes).

use std::path::Path;
use std::process::{Command, Output};

use e2e::{bin, Scratch};

fn run(name: &str, args: &[&str], cwd: &Path) -> Output {
    Command::new(bin(name)).args(args).current_dir(cwd).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn ok(o: &Output) {
    assert!(o.status.success(), "{}", stderr(o));
}

fn refused(o: &Output, expect: &str) {
    assert_eq!(o.status.code(), Some(2), "{}", stderr(o));
    let e = stderr(o);
    assert_eq!(e.trim().lines().count(), 1, "one line: {e}");
    assert!(e.contains(expect), "expected '{expect}' in: {e}");
}

#[test]
fn the_shipped_netlist_written_out_runs_like_the_default_and_a_changed_copy_differs() {
    let dir = Scratch::new("own-netlist");
    let cwd = dir.path("");
    ok(&run("netlist", &["shipped", "-o", "nets"], &cwd));
    ok(&run("host", &["run", "--duration", "1", "--out", "default"], &cwd));
    ok(&run("host", &["run", "--duration", "1", "--netlist", "nets/jaco.toml", "--out", "given"], &cwd));
    for f in ["trajectory.csv", "spikes.csv", "metrics.json"] {
        let (a, b) =
            (std::fs::read(cwd.join("default").join(f)).unwrap(), std::fs::read(cwd.join("given").join(f)).unwrap());
        assert!(a == b, "{f}: --netlist with the shipped file differs from the default run");
    }
    // A renamed copy with a stronger motor drive: it runs, and moves differently.
    let text = std::fs::read_to_string(cwd.join("nets/one_joint.toml")).unwrap();
    let at = text.find("from = \"fac_e_root\"").expect("the facilitation root drives E");
    let w = at + text[at..].find("weight = ").expect("its weight");
    let end = w + text[w..].find('\n').expect("a line of its own");
    let stronger = format!("{}weight = 0.9{}", &text[..w], &text[end..]);
    assert_ne!(stronger, text);
    std::fs::write(cwd.join("nets/my_joint.toml"), stronger).unwrap();
    let jaco = std::fs::read_to_string(cwd.join("nets/jaco.toml")).unwrap();
    std::fs::write(cwd.join("nets/my_jaco.toml"), jaco.replace("one_joint.toml", "my_joint.toml")).unwrap();
    ok(&run("host", &["run", "--duration", "1", "--netlist", "nets/my_jaco.toml", "--out", "mine"], &cwd));
    let (a, b) = (
        std::fs::read(cwd.join("default/trajectory.csv")).unwrap(),
        std::fs::read(cwd.join("mine/trajectory.csv")).unwrap(),
    );
    assert!(a != b, "changed weights change the run");
    // A netlist without joints is refused with the rule.
    let joint = text.find("[[joint]]").expect("one_joint.toml ends with its joint");
    std::fs::write(cwd.join("nets/nojoint.toml"), &text[..joint]).unwrap();
    refused(&run("host", &["run", "--netlist", "nets/nojoint.toml", "--out", "x"], &cwd), "declares 0 joint(s)");
}

#[test]
fn negative_numbers_are_values() {
    let dir = Scratch::new("negative");
    let cwd = dir.path("");
    ok(&run("host", &["run", "--arm", "reacher", "--targets", "-0.5,0.3", "--duration", "0.2", "--out", "a"], &cwd));
    ok(&run("host", &["run", "--arm", "reacher", "--ee-target", "-0.1,0.1", "--duration", "0.2", "--out", "b"], &cwd));
    let traj = std::fs::read_to_string(cwd.join("a/trajectory.csv")).unwrap();
    let last = traj.lines().last().unwrap();
    // t, q1, q2, qd1, qd2, command1, command2, target1, target2, …
    assert!(last.split(',').nth(7).unwrap().starts_with("-0.5"), "{last}");
}

#[test]
fn targets_outside_a_joint_s_range_or_not_finite_are_refused() {
    let dir = Scratch::new("ranges");
    let cwd = dir.path("");
    refused(&run("host", &["run", "--arm", "reacher", "--targets", "0,3.5"], &cwd), "joint 2 angle 3.5 rad is outside");
    refused(&run("host", &["run", "--arm", "reacher", "--targets", "nan,0"], &cwd), "joint 1 angle NaN");
    refused(&run("host", &["run", "--arm", "reacher", "--targets", "1e300,0"], &cwd), "outside two turns");
    refused(&run("host", &["run", "--arm", "reacher", "--ee-target", "inf,0"], &cwd), "not a finite number");
    refused(&run("host", &["run", "--reference", "min-jerk:inf,0"], &cwd), "BASE_S inf is outside (0, 60] s");
    refused(&run("host", &["experiment", "suite", "--reference", "ramp"], &cwd), "'ramp' is not a reference");
}

#[test]
fn random_targets_run_until_the_last_one_has_settled() {
    let dir = Scratch::new("random");
    let cwd = dir.path("");
    let args =
        ["run", "--arm", "reacher", "--controller", "snn-cpu", "--random", "4", "--interval", "0.5", "--out", "r"];
    ok(&run("host", &args, &cwd));
    let traj = std::fs::read_to_string(cwd.join("r/trajectory.csv")).unwrap();
    let t: f64 = traj.lines().last().unwrap().split(',').next().unwrap().parse().unwrap();
    assert!((t - 4.5).abs() < 1e-6, "4 targets 0.5 s apart, then 3 s to settle: ran {t} s");
    let short = ["run", "--arm", "reacher", "--random", "8", "--duration", "3", "--out", "r"];
    refused(&run("host", &short, &cwd), "ends before 6 of the 8 targets");
    refused(&run("host", &["run", "--random", "0"], &cwd), "--random 0");
}

#[test]
fn options_that_do_not_apply_are_refused_and_stale_outputs_cleared() {
    let dir = Scratch::new("stale");
    let cwd = dir.path("");
    refused(&run("host", &["run", "--controller", "snn-cpu", "--chip", "ipc"], &cwd), "--chip ipc applies to");
    refused(&run("host", &["run", "--controller", "pid", "--netlist", "x.toml"], &cwd), "--netlist applies to");
    ok(&run("host", &["run", "--arm", "reacher", "--duration", "0.1", "--out", "o"], &cwd));
    assert!(cwd.join("o/calibration.json").exists());
    ok(&run("host", &["run", "--arm", "jaco", "--duration", "0.1", "--out", "o"], &cwd));
    assert!(!cwd.join("o/calibration.json").exists(), "a Jaco run leaves no Reacher calibration behind");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(cwd.join("o/metrics.json")).unwrap()).unwrap();
    assert!(m["joints"][1].is_null(), "joint 2 does not step: no step response");
    assert!(m["joints"][0]["overshoot_pct"].is_number());
    ok(&run("host", &["run", "--controller", "pid-joint", "--duration", "3", "--out", "p"], &cwd));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(cwd.join("p/metrics.json")).unwrap()).unwrap();
    assert!(m["chip_energy_per_step_nj"].is_null(), "no chip, no chip energy");
    let rise = m["joints"][0]["rise_time_s"].as_f64().unwrap();
    assert_eq!(rise, (rise * 1000.0).round() / 1000.0, "rise time {rise} is a whole number of 1 ms steps");
}

#[test]
fn chipemu_run_drives_an_image_from_an_input_schedule() {
    let dir = Scratch::new("inputs");
    let cwd = dir.path("");
    ok(&run("netlist", &["shipped", "-o", "nets"], &cwd));
    ok(&run("netlist", &["compile", "nets/jaco.toml", "-o", "jaco.img"], &cwd));
    let o = run("chipemu", &["run", "jaco.img", "--steps", "50", "--probe", "j1.e"], &cwd);
    ok(&o);
    assert!(stderr(&o).contains("24 bias port(s) and no --inputs"), "{}", stderr(&o));
    std::fs::write(cwd.join("drive.csv"), "step,action,target,mant,exp\n1,bias,j1.eppc_neg,600,4\n").unwrap();
    let o = run("chipemu", &["run", "jaco.img", "--steps", "100", "--inputs", "drive.csv", "--probe", "j1.e"], &cwd);
    ok(&o);
    let spikes = String::from_utf8_lossy(&o.stdout).lines().filter(|l| l.ends_with(",1")).count();
    assert!(spikes > 5, "the extensor fires under the drive ({spikes} spikes)");
    std::fs::write(cwd.join("bad.csv"), "1,bias,j1.eppc_neg,600,4\n2,bias,j9.nope,1,0\n").unwrap();
    refused(
        &run("chipemu", &["run", "jaco.img", "--steps", "10", "--inputs", "bad.csv"], &cwd),
        "bad.csv:2: 'j9.nope'",
    );
    // netlist report names every port and compartment.
    let o = run("netlist", &["report", "jaco.img"], &cwd);
    ok(&o);
    let report = String::from_utf8_lossy(&o.stdout);
    assert!(report.contains("bias ports (host writes; chipemu run --inputs): 24"), "{report}");
    assert!(report.contains("j6.fac_f_leaf"), "{report}");
}

#[test]
fn image_errors_name_the_file_once_and_point_netlists_to_the_compiler() {
    let dir = Scratch::new("imgerr");
    let cwd = dir.path("");
    ok(&run("netlist", &["shipped", "-o", "nets"], &cwd));
    refused(
        &run("chipemu", &["run", "nets/jaco.toml", "--steps", "1"], &cwd),
        "compile it first with `netlist compile",
    );
    let o = run("chipemu", &["run", "missing.img", "--steps", "1"], &cwd);
    refused(&o, "missing.img: No such file");
    assert_eq!(stderr(&o).matches("No such file").count(), 1, "the cause once: {}", stderr(&o));
    std::fs::write(cwd.join("junk.img"), b"CHIPEMU\0\x01\0\0\0").unwrap();
    refused(&run("chipemu", &["run", "junk.img", "--steps", "1"], &cwd), "junk.img: image is truncated");
    let o = run("chipemu", &["run", "missing.img", "--steps", "1", "--threads", "16384"], &cwd);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("16384 is not in 1..=1024"), "{}", stderr(&o));
}

#[test]
fn timing_energy_is_per_step_and_plant_bench_help_only_helps() {
    let dir = Scratch::new("timing");
    let cwd = dir.path("");
    ok(&run("chipemu", &["example", "facilitation", "-o", "f.img"], &cwd));
    let o = run("chipemu", &["run", "f.img", "--steps", "10", "--timing"], &cwd);
    ok(&o);
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(table.contains("nJ / step"), "{table}");
    let o = run("plant-bench", &["--help"], &cwd);
    ok(&o);
    let help = String::from_utf8_lossy(&o.stdout);
    assert!(help.contains("Usage") && !help.contains("µs/step"), "--help must not run the benchmark: {help}");
}

#[test]
fn tune_writes_files_host_run_takes() {
    let dir = Scratch::new("tune");
    let cwd = dir.path("");
    ok(&run("host", &["experiment", "tune", "--arm", "reacher", "--samples", "1", "--out", "tuned"], &cwd));
    for f in ["controllers.toml", "one_joint.toml", "jaco.toml", "reacher.toml"] {
        assert!(cwd.join("tuned").join(f).exists(), "{f}");
    }
    let args = [
        "run",
        "--arm",
        "reacher",
        "--duration",
        "0.2",
        "--controllers",
        "tuned/controllers.toml",
        "--netlist",
        "tuned/reacher.toml",
        "--out",
        "r",
    ];
    ok(&run("host", &args, &cwd));
}
