//! `chipemu` as a user runs it: examples, probes in CSV and JSON lines,
//! determinism across runs, bad input with a clear message and exit code 2.

use std::process::{Command, Output};

use e2e::{bin, Scratch};

fn chipemu(args: &[&str]) -> Output {
    Command::new(bin("chipemu")).args(args).output().expect("chipemu runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn example_then_run_writes_csv_probes() {
    let dir = Scratch::new("csv");
    let img = dir.path("fac.img");
    let o = chipemu(&["example", "facilitation", "-o", img.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = chipemu(&["run", img.to_str().unwrap(), "--steps", "12", "--probe", "root", "--probe", "leaf"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "step,probe,chip,core,cx,u,v,spike");
    assert_eq!(lines.len(), 1 + 12 * 2);
    // The root of the facilitation module spikes first at step 11 (golden trace).
    assert_eq!(lines[1 + 10 * 2], "11,root,0,0,1,0,0,1");
    assert_eq!(lines[2], "1,leaf,0,0,0,0,0,0");
}

#[test]
fn runs_are_byte_identical_and_jsonl_parses() {
    let dir = Scratch::new("jsonl");
    let img = dir.path("jaco.img");
    assert!(chipemu(&["example", "jaco60", "-o", img.to_str().unwrap()]).status.success());
    let outs: Vec<Vec<u8>> = (0..2)
        .map(|i| {
            let out = dir.path(&format!("run{i}.jsonl"));
            let o = chipemu(&["run", img.to_str().unwrap(), "--steps", "200", "--out", out.to_str().unwrap()]);
            assert!(o.status.success(), "{}", stderr(&o));
            std::fs::read(out).unwrap()
        })
        .collect();
    assert_eq!(outs[0], outs[1], "two runs of one image differ");
    let text = String::from_utf8(outs[0].clone()).unwrap();
    assert_eq!(text.lines().count(), 200 * 60);
    let spikes = text
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).expect("each line is JSON"))
        .filter(|r| r["spike"] == true)
        .count();
    assert!(spikes > 0);
}

#[test]
fn the_shipped_readme_image_runs() {
    let img = concat!(env!("CARGO_MANIFEST_DIR"), "/../chip/examples/facilitation.img");
    let o = chipemu(&["run", img, "--steps", "60", "--probe", "root"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stdout(&o).lines().count(), 61);
}

#[test]
fn bad_images_are_refused_with_exit_2() {
    let dir = Scratch::new("bad");
    let junk = dir.path("junk.img");
    std::fs::write(&junk, b"definitely not an image").unwrap();
    let o = chipemu(&["run", junk.to_str().unwrap(), "--steps", "1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("not a chipemu image"), "{}", stderr(&o));

    let img = dir.path("fac.img");
    assert!(chipemu(&["example", "facilitation", "-o", img.to_str().unwrap()]).status.success());
    let mut bytes = std::fs::read(&img).unwrap();
    bytes.truncate(bytes.len() / 2);
    let cut = dir.path("cut.img");
    std::fs::write(&cut, bytes).unwrap();
    let o = chipemu(&["run", cut.to_str().unwrap(), "--steps", "1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("truncated"), "{}", stderr(&o));

    let missing = dir.path("missing.img");
    let o = chipemu(&["run", missing.to_str().unwrap(), "--steps", "1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("missing.img"), "{}", stderr(&o));
}

#[test]
fn bad_arguments_are_refused_with_exit_2() {
    let dir = Scratch::new("args");
    let img = dir.path("fac.img");
    assert!(chipemu(&["example", "facilitation", "-o", img.to_str().unwrap()]).status.success());
    let o = chipemu(&["run", img.to_str().unwrap(), "--steps", "5", "--probe", "nosuch"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--probe nosuch: 'nosuch' is neither"), "{}", stderr(&o));
    let o = chipemu(&["run", img.to_str().unwrap(), "--steps", "5", "--probe", "0:0:7"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("chip 0 core 0 cx 7 does not exist"), "{}", stderr(&o));
    let o = chipemu(&["run", img.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "missing --steps");
    let o = chipemu(&["bench", "--seconds", "-1"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn bench_json_has_the_documented_fields() {
    let o = chipemu(&["bench", "--json", "--seconds", "0.05", "--workload", "jaco60"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_str(stdout(&o).trim()).unwrap();
    assert_eq!(r["workload"], "jaco60");
    assert_eq!(r["compartments"], 60);
    for field in ["steps_per_s", "compartment_updates_per_s"] {
        assert!(r[field].as_f64().is_some_and(|x| x > 0.0), "{field} in {r}");
    }
    assert_eq!(r["repeats"], 1);
}

#[test]
fn bench_repeats_report_the_median_and_the_spread() {
    let o = chipemu(&["bench", "--json", "--seconds", "0.05", "--workload", "jaco60", "--repeats", "5"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_str(stdout(&o).trim()).unwrap();
    assert_eq!(r["repeats"], 5);
    let f = |k: &str| r[k].as_f64().unwrap();
    assert!(f("steps_per_s_min") <= f("steps_per_s") && f("steps_per_s") <= f("steps_per_s_max"), "{r}");
    assert!((f("compartment_updates_per_s") / f("steps_per_s") - 60.0).abs() < 1e-6, "derived from the median");
    let o = chipemu(&["bench", "--workload", "jaco60", "--seconds", "0.05", "--repeats", "3"]);
    assert!(stdout(&o).contains("3× "), "the table shows the spread: {}", stdout(&o));
    for bad in ["0", "101", "x"] {
        let o = chipemu(&["bench", "--repeats", bad]);
        assert_eq!(o.status.code(), Some(2), "--repeats {bad}");
    }
}

#[test]
fn bench_times_a_random_network_of_any_size() {
    let o = Command::new(bin("chipemu"))
        .args(["bench", "--workload", "random:2000", "--seconds", "0.2", "--json", "--threads", "2"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["workload"], "random:2000");
    assert_eq!(r["compartments"], 2000);
    assert_eq!(r["threads"], 2);
    assert!(r["syn_events_per_s"].as_f64().unwrap() > 0.0 && r["ns_per_compartment_step"].as_f64().unwrap() > 0.0);
    let spiking = r["spike_fraction"].as_f64().unwrap();
    assert!((0.02..0.1).contains(&spiking), "about 5 % spiking: {spiking}");
}
