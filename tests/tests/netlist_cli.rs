//! `netlist` as a user runs it, feeding `chipemu`: compile a shipped
//! netlist, report it (table and JSON), run the image, and refuse a bad
//! netlist with exit code 2 and its location.

use std::process::{Command, Output};

use e2e::{bin, Scratch};

fn run(name: &str, args: &[&str]) -> Output {
    Command::new(bin(name)).args(args).output().expect("binary runs")
}

fn netlists(name: &str) -> String {
    format!("{}/../compiler/netlists/{name}.toml", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn compile_report_and_run_jaco() {
    let dir = Scratch::new("netlist");
    let img = dir.path("jaco.img");
    let o = run("netlist", &["compile", &netlists("jaco"), "-o", img.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let o = run("netlist", &["report", img.to_str().unwrap(), "--json"]);
    assert!(o.status.success());
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!((r["compartments"].as_u64(), r["connections"].as_u64()), (Some(84), Some(102)));
    assert_eq!((r["cores"].as_u64(), r["chips"].as_u64()), (Some(1), Some(1)));
    assert_eq!(r["per_core"].as_array().map(Vec::len), Some(1));

    // The same report straight from the netlist.
    let o = run("netlist", &["report", &netlists("jaco")]);
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(table.starts_with("jaco: 84 compartments, 102 connections on 1 core(s) of 1 chip(s)"), "{table}");

    let o =
        run("chipemu", &["run", img.to_str().unwrap(), "--steps", "20", "--probe", "j1.e", "--probe", "j6.fac_f_root"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(String::from_utf8_lossy(&o.stdout).lines().count(), 1 + 40);
}

#[test]
fn a_bad_netlist_exits_2_with_its_location() {
    let dir = Scratch::new("badnet");
    let bad = dir.path("bad.toml");
    std::fs::write(
        &bad,
        "[network]\nname = \"x\"\n\n[[population]]\nname = \"a\"\nthreshold = 1.0\nparent = \"zz\"\nspiking = false\n",
    )
    .unwrap();
    let o = run("netlist", &["check", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.toml:7:10: population 'a': parent 'zz' is not a population"), "{err}");
    let o = run("netlist", &["compile", bad.to_str().unwrap(), "-o", dir.path("x.img").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!dir.path("x.img").exists(), "no image is written for a bad netlist");
}
