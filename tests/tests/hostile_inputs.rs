//! Hostile inputs to every command: oversized and deeply nested netlists,
//! crafted images, extreme numbers on the command line and in files. Each
//! is refused with exit code 2 and one line that names the file or argument
//! and the rule, within 5 s and under 1 GiB of memory — never a panic, a
//! hang or an allocation that takes the machine down.

use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use e2e::{bin, watched, Scratch};

/// Every case ends within 5 s in a release build (debug builds, as
/// `cargo test` makes them, are given 60 s).
const TIME: Duration = Duration::from_secs(if cfg!(debug_assertions) { 60 } else { 5 });
const MEMORY_KIB: u64 = 1 << 20;

/// Runs `prog args` in `dir` and checks it is refused with `expect` in its one line.
fn refused(dir: &Path, prog: &str, args: &[&str], expect: &str) {
    let w = watched(Command::new(bin(prog)).args(args).current_dir(dir), TIME);
    let err = String::from_utf8_lossy(&w.output.stderr);
    assert_eq!(w.output.status.code(), Some(2), "{prog} {args:?}: {err}");
    assert!(!err.contains("panicked"), "{prog} {args:?} panicked: {err}");
    assert_eq!(err.trim().lines().count(), 1, "{prog} {args:?}: one line: {err}");
    assert!(err.contains(expect), "{prog} {args:?}: expected '{expect}' in: {err}");
    assert!(w.peak_kib < MEMORY_KIB, "{prog} {args:?} peaked at {} MiB", w.peak_kib / 1024);
}

fn write(dir: &Path, name: &str, text: &str) {
    std::fs::write(dir.join(name), text).unwrap();
}

const HEAD: &str = "[network]\nname = \"h\"\n";

#[test]
fn oversized_netlists_are_refused_before_anything_is_allocated() {
    let dir = Scratch::new("hostile-netlists");
    let d = dir.path("");
    write(&d, "size.toml", &format!("{HEAD}[[population]]\nname = \"p\"\nsize = 4294967295\nthreshold = 1.0\n"));
    refused(
        &d,
        "netlist",
        &["check", "size.toml"],
        "size.toml:3:1: population 'p': size 4294967295 brings the network",
    );
    write(
        &d,
        "two.toml",
        &format!("{HEAD}[[population]]\nname = \"a\"\nsize = 4000000000\nthreshold = 1.0\n[[population]]\nname = \"b\"\nsize = 4000000000\nthreshold = 1.0\n"),
    );
    refused(&d, "netlist", &["check", "two.toml"], "population 'a': size 4000000000");
    write(&d, "source.toml", &format!("{HEAD}[[source]]\nname = \"s\"\nsize = 4294967295\ntimes = [1]\n"));
    refused(&d, "netlist", &["check", "source.toml"], "source 's': 4294967295 spikes");
    write(
        &d,
        "dense.toml",
        &format!("{HEAD}[[population]]\nname = \"a\"\nsize = 100000\nthreshold = 1.0\n[[population]]\nname = \"b\"\nsize = 100000\nthreshold = 1.0\n[[connection]]\nfrom = \"a\"\nto = \"b\"\nweight = 0.5\npattern = \"all_to_all\"\n"),
    );
    refused(&d, "netlist", &["check", "dense.toml"], "10000000000 synapses bring the network to");
    let big = "#".repeat(17 << 20);
    write(&d, "huge.toml", &big);
    refused(&d, "netlist", &["check", "huge.toml"], "huge.toml: cannot read the netlist: 17825792 bytes, over");
    refused(&d, "netlist", &["check", "/dev/zero"], "/dev/zero: cannot read the netlist: not a regular file");
}

#[test]
fn deep_and_exponential_instances_are_bounded() {
    let dir = Scratch::new("hostile-instances");
    let d = dir.path("");
    for i in 0..10_000 {
        let next = if i < 9_999 {
            format!("[[instance]]\nname = \"x\"\nnetlist = \"c{}.toml\"\n", i + 1)
        } else {
            String::new()
        };
        write(&d, &format!("c{i}.toml"), &format!("{HEAD}{next}"));
    }
    refused(&d, "netlist", &["check", "c0.toml"], "instances nest deeper than 32 files");
    for i in 0..22 {
        let mut t = String::from(HEAD);
        if i < 21 {
            for n in ["a", "b"] {
                writeln!(t, "[[instance]]\nname = \"{n}\"\nnetlist = \"l{}.toml\"", i + 1).unwrap();
            }
        } else {
            t.push_str("[[population]]\nname = \"p\"\nthreshold = 1.0\n");
        }
        write(&d, &format!("l{i}.toml"), &t);
    }
    refused(&d, "netlist", &["check", "l0.toml"], "more than 65536 instances");
    // Trees 10,000 and 200,000 compartments deep: one unit each, too big
    // for a core (and the second for the board).
    for (n, why) in [(10_000, "alone needs 10000 compartments; a core has 1024"), (200_000, "need at least 196 cores")]
    {
        let mut t = String::from(HEAD);
        for i in 0..n {
            let parent = if i < n - 1 { format!("parent = \"t{}\"\nspiking = false\n", i + 1) } else { String::new() };
            writeln!(t, "[[population]]\nname = \"t{i}\"\nthreshold = 1.0\n{parent}").unwrap();
        }
        write(&d, "deep.toml", &t);
        refused(&d, "netlist", &["check", "deep.toml"], why);
    }
}

/// 10^5 populations, and 10^5 connection tables (10^6 synapses).
#[test]
fn many_populations_and_connections_compile_in_seconds() {
    let dir = Scratch::new("hostile-many");
    let d = dir.path("");
    let mut t = String::from("[network]\nname = \"many\"\n");
    for i in 0..100_000 {
        writeln!(t, "[[population]]\nname = \"p{i}\"\nthreshold = 1.0").unwrap();
    }
    write(&d, "pops.toml", &t);
    let mut t = String::from("[network]\nname = \"conns\"\nchips = 2\n");
    for i in 0..1000 {
        writeln!(t, "[[population]]\nname = \"p{i}\"\nsize = 10\nthreshold = 1.0").unwrap();
    }
    for k in 0..100_000 {
        writeln!(t, "[[connection]]\nfrom = \"p{}\"\nto = \"p{}\"\nweight = 0.5", k % 1000, (k * 7 + 1) % 1000)
            .unwrap();
    }
    write(&d, "conns.toml", &t);
    for f in ["pops.toml", "conns.toml"] {
        let w = watched(Command::new(bin("netlist")).args(["check", f]).current_dir(&d), TIME);
        assert!(w.output.status.success(), "{f}: {}", String::from_utf8_lossy(&w.output.stderr));
        assert!(w.peak_kib < MEMORY_KIB, "{f} peaked at {} MiB", w.peak_kib / 1024);
    }
}

#[test]
fn crafted_images_are_refused_with_the_file_named() {
    let dir = Scratch::new("hostile-images");
    let d = dir.path("");
    let good = chip::networks::facilitation().to_bytes();
    let craft = |name: &str, payload: &[u8]| std::fs::write(d.join(name), e2e::reseal(&good, payload)).unwrap();
    let payload = &good[24..];
    // The name's length says a terabyte; a vector's length says 2^33 cores.
    let mut huge_name = vec![0xFD];
    huge_name.extend((1u64 << 40).to_le_bytes());
    huge_name.extend(&payload[13..]);
    craft("name.img", &huge_name);
    let mut huge_vec = payload[..14].to_vec();
    huge_vec.push(0xFD);
    huge_vec.extend((1u64 << 33).to_le_bytes());
    huge_vec.extend(&payload[15..]);
    craft("vec.img", &huge_vec);
    for f in ["name.img", "vec.img"] {
        refused(&d, "chipemu", &["run", f, "--steps", "1"], &format!("{f}: image payload does not decode"));
        refused(&d, "netlist", &["report", f], &format!("{f}: image payload does not decode"));
    }
    // An image naming a SNIP this chipemu does not have.
    let mut img = chip::networks::facilitation();
    img.snips.push("nosuch".into());
    img.save(&d.join("snip.img")).unwrap();
    refused(&d, "netlist", &["report", "snip.img"], "snip.img: SNIP 'nosuch': is not registered");
    refused(&d, "chipemu", &["run", "snip.img", "--steps", "1"], "nosuch");
    refused(&d, "chipemu", &["run", "/dev/zero", "--steps", "1"], "/dev/zero: not a regular file");
}

#[test]
fn extreme_numbers_on_the_command_line_and_in_files() {
    let dir = Scratch::new("hostile-numbers");
    let d = dir.path("");
    refused(&d, "host", &["run", "--duration", "1e6"], "--duration must be a number of seconds in (0, 300]");
    refused(&d, "host", &["run", "--duration", "1e300"], "--duration");
    refused(&d, "host", &["run", "--duration", "nan"], "--duration");
    refused(&d, "host", &["run", "--reply-timeout", "nan"], "--reply-timeout must be a number of seconds in (0, 3600]");
    refused(&d, "host", &["run", "--reply-timeout", "0"], "--reply-timeout");
    refused(&d, "host", &["run", "--targets", "inf,0,0,0,0,0"], "joint 1 angle inf");
    for controller in ["snn-chip", "snn-cpu", "pid", "pid-joint"] {
        let args = ["run", "--controller", controller, "--targets", "nan,0,0,0,0,0"];
        refused(&d, "host", &args, "joint 1 angle NaN");
    }
    refused(&d, "host", &["run", "--random", "1000000000"], "--random 1000000000");
    refused(&d, "host", &["run", "--random", "1e9"], "invalid value '1e9' for '--random");
    refused(&d, "host", &["bench", "--round-trips", "1000000000000"], "--round-trips");
    refused(&d, "host", &["bench", "--round-trips", "1e12"], "invalid value '1e12'");
    refused(&d, "chipemu", &["bench", "--seconds", "1e20"], "--seconds");
    write(&d, "nan.csv", "nan,inf\n");
    refused(&d, "host", &["plant", "--arm", "reacher", "--torques", "nan.csv", "--out", "o.csv"], "nan.csv:1: 'nan'");
    write(&d, "hex.csv", "0x10,1\n");
    refused(&d, "host", &["plant", "--arm", "reacher", "--torques", "hex.csv", "--out", "o.csv"], "hex.csv:1: '0x10'");
    write(&d, "big.csv", "1e300,0\n");
    refused(
        &d,
        "host",
        &["plant", "--arm", "reacher", "--torques", "big.csv", "--out", "o.csv"],
        "big.csv:1: 1e300 is beyond",
    );
    write(&d, "wide.csv", &vec!["1"; 1_000_000].join(","));
    refused(&d, "host", &["plant", "--arm", "reacher", "--torques", "wide.csv", "--out", "o.csv"], "1000000 torques");
    let shipped =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../host/controllers.toml")).unwrap();
    write(&d, "inf.toml", &shipped.replacen("w_motor = ", "w_motor = inf #", 1));
    refused(
        &d,
        "host",
        &["experiment", "paper", "--controllers", "inf.toml", "--out", "p"],
        "inf.toml: jaco.snn.cpu.w_motor is not a finite number",
    );
    write(&d, "huge.toml", &shipped.replacen("w_motor = ", "w_motor = 1e300 #", 1));
    let tune = ["experiment", "tune", "--arm", "jaco", "--controllers", "huge.toml"];
    refused(&d, "host", &tune, "huge.toml: jaco.snn.cpu.w_motor = 1e+300 is outside");
    write(&d, "targets.csv", "0,nan,0\n");
    refused(&d, "host", &["run", "--arm", "reacher", "--targets-file", "targets.csv"], "targets.csv:1: 'nan'");
}
