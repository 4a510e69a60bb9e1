//! Every network the chip's golden traces build by hand through the chip
//! API (chip/tests/golden.rs) written as a netlist (compiler/tests/golden/)
//! and compiled: the emulator must reproduce the same hand-derived trace
//! (chip/tests/golden/*.jsonl) bit for bit. Together they use chip units,
//! bias exponents, explicit synapse lists, per-synapse delays, negative
//! weight exponents, per-core voltage limits, pinned cores on two chips,
//! every join, PUSH_U, saturating leaves, spike sources and the I/O SNIP.

use std::path::{Path, PathBuf};

use chip::snip::IoSnip;
use chip::{Chip, Image, SnipRegistry};
use serde_json::{json, Value};

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../chip/tests/golden")
}

/// The trace rows of `chip/tests/golden/<name>.jsonl` (header skipped).
fn expected(name: &str) -> Vec<Value> {
    let text = std::fs::read_to_string(golden_dir().join(format!("{name}.jsonl"))).unwrap();
    text.lines().skip(1).map(|l| serde_json::from_str(l).unwrap()).collect()
}

fn compile_text(name: &str, text: &str) -> Image {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden").join(format!("{name}.toml"));
    let net = compiler::netlist::parse_str(&path, text).unwrap_or_else(|e| panic!("{e}"));
    let image = compiler::compile(&net).unwrap_or_else(|e| panic!("{e}")).image;
    Image::from_bytes(&image.to_bytes()).unwrap()
}

fn compile(name: &str) -> Image {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden").join(format!("{name}.toml"));
    compile_text(name, &std::fs::read_to_string(path).unwrap())
}

/// Runs `image` and records, per step, the compartments the golden rows
/// name (`rename` maps a golden name to the netlist's).
fn trace(image: &Image, steps: u32, names: &[String], rename: &dyn Fn(&str) -> String) -> Vec<Value> {
    let mut chip = Chip::new(image, &SnipRegistry::builtin()).unwrap();
    let mut rows = Vec::new();
    for _ in 0..steps {
        chip.step().unwrap();
        for n in names {
            let cx = image.lookup(&rename(n)).unwrap_or_else(|| panic!("no compartment '{}'", rename(n)));
            rows.push(json!({
                "step": chip.time(), "cx": n,
                "u": chip.u(cx).unwrap(), "v": chip.v(cx).unwrap(), "spike": chip.spiked(cx).unwrap(),
            }));
        }
    }
    rows
}

fn check(name: &str, rename: &dyn Fn(&str) -> String) {
    let want = expected(name);
    let mut names: Vec<String> = Vec::new();
    for r in &want {
        let n = r["cx"].as_str().unwrap().to_string();
        if !names.contains(&n) {
            names.push(n);
        }
    }
    let steps = want.last().unwrap()["step"].as_u64().unwrap() as u32;
    let got = trace(&compile(name), steps, &names, rename);
    for (i, (w, g)) in want.iter().zip(&got).enumerate() {
        assert_eq!(w, g, "{name}: row {}", i + 1);
    }
    assert_eq!(want.len(), got.len(), "{name}");
}

#[test]
fn the_hand_built_golden_networks_as_netlists() {
    let same = |n: &str| n.to_string();
    for name in [
        "decay_rounding",
        "bias_exponent",
        "weight_exponent",
        "saturation",
        "refractory",
        "cross_core",
        "push_u_saturate",
        "facilitation",
    ] {
        check(name, &same);
    }
    // One population of three behind one explicit list with three delays.
    check("delays", &|n: &str| match n {
        "d0" => "d[0]".into(),
        "d1" => "d[1]".into(),
        _ => "d[2]".into(),
    });
}

#[test]
fn pinned_cores_and_voltage_limits_land_where_asked() {
    let img = compile("cross_core");
    let addrs: Vec<(u16, u8)> = img.cores.iter().map(|c| (c.addr.chip, c.addr.core)).collect();
    assert_eq!(addrs, [(0, 0), (0, 127), (1, 5)]);
    let img = compile("saturation");
    let limits: Vec<u8> = img.cores.iter().map(|c| c.pos_vm_limit.get()).collect();
    assert_eq!(limits, [7, 0], "vclip's limit gets a core of its own");
}

#[test]
fn every_join_op() {
    let template =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/join_ops.toml")).unwrap();
    let mut rows = Vec::new();
    for op in ["skip", "add", "pass", "block", "or", "and", "min", "max"] {
        let img = compile_text("join_ops", &template.replace("\"JOIN\"", &format!("\"{op}\"")));
        let cx = img.lookup("parent").unwrap();
        let mut chip = Chip::new(&img, &SnipRegistry::builtin()).unwrap();
        for _ in 0..4 {
            chip.step().unwrap();
            rows.push(json!({ "op": op, "step": chip.time(), "v": chip.v(cx).unwrap() }));
        }
    }
    assert_eq!(rows, expected("join_ops"));
}

#[test]
fn the_io_snip_writes_a_bias() {
    let img = compile("snip_bias_write");
    let cx = img.lookup("cx").unwrap();
    let mut chip = Chip::new(&img, &SnipRegistry::builtin()).unwrap();
    chip.write_channel(IoSnip::BIAS_CHANNEL, &[7, 3, 1, cx.to_word(), 100, 0]).unwrap();
    let mut rows = Vec::new();
    for _ in 0..3 {
        chip.step().unwrap();
        rows.push(json!({ "step": chip.time(), "cx": "cx", "u": chip.u(cx).unwrap(), "v": chip.v(cx).unwrap(), "spike": chip.spiked(cx).unwrap() }));
    }
    rows.push(json!({ "report": chip.read_channel(IoSnip::SPIKE_CHANNEL).unwrap().unwrap() }));
    assert_eq!(rows, expected("snip_bias_write"));
}
