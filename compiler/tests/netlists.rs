//! The compiler on real files: every shipped netlist compiles to its
//! resource figures (the paper's joint with fine and large motor units) and runs
//! on the emulator; every bad netlist in
//! `tests/bad/` fails with the error its first line expects, at its line and
//! column.

use std::path::Path;

use chip::{Chip, SnipRegistry};
use compiler::{compile_file, netlist, report::report};

fn shipped_netlists_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("netlists")
}

#[test]
fn shipped_netlists_have_their_resources() {
    // Both joint networks add two fine motor units and their four
    // connections to the paper's 10 compartments and 8 connections; Jaco's
    // also two large motor units and their two connections.
    for (name, cx, connections) in
        [("one_joint", 14, 14), ("reacher_joint", 12, 12), ("reacher", 24, 26), ("jaco", 84, 102)]
    {
        let c = compile_file(&shipped_netlists_dir().join(format!("{name}.toml"))).unwrap();
        let r = report(&c.image);
        assert_eq!((r.compartments, r.connections, r.cores, r.chips), (cx, connections, 1, 1), "{name}");
        assert!(c.report.deviations.is_empty(), "{name}: {:?}", c.report.deviations);
    }
}

#[test]
fn shipped_netlists_run_on_the_chip() {
    for name in ["one_joint", "reacher", "jaco"] {
        let c = compile_file(&shipped_netlists_dir().join(format!("{name}.toml"))).unwrap();
        // Round trip through the file format, as `netlist compile` + `chipemu run` do.
        let image = chip::Image::from_bytes(&c.image.to_bytes()).unwrap();
        let mut chip = Chip::new(&image, &SnipRegistry::builtin()).unwrap();
        // Drive every ePPC− port: the extensors and the fine extensors must
        // fire, the flexors stay silent.
        for port in chip.bias_ports().to_vec() {
            let mant = if port.name.ends_with("eppc_neg") { 600 } else { 0 };
            chip.set_bias(port.cx, chip::types::BiasMant::new(mant).unwrap(), chip::types::BiasExp::new(4).unwrap())
                .unwrap();
        }
        chip.run(300).unwrap();
        for probe in chip.spike_probes().to_vec() {
            let n = chip.spike_count(probe.cx).unwrap();
            let is = |m: &str| probe.name.ends_with(&format!(".{m}")) || probe.name == m;
            if is("e") || is("eppc_neg") || is("e_fine") {
                assert!(n > 0, "{name}: {} never fired", probe.name);
            } else if !is("e_large") {
                assert_eq!(n, 0, "{name}: {} fired without drive", probe.name);
            }
        }
    }
}

#[test]
fn ports_and_channels_follow_the_netlist() {
    let c = compile_file(&shipped_netlists_dir().join("jaco.toml")).unwrap();
    assert_eq!(c.image.bias_ports.len(), 24);
    // E, F, the fine and large units and the four PPCs of each joint.
    assert_eq!(c.image.spike_probes.len(), 60);
    assert_eq!(c.image.bias_ports[0].name, "j1.eppc_pos");
    assert_eq!(c.image.snips, vec!["io".to_string()]);
    let bias = c.image.channels.iter().find(|ch| ch.name == "io.bias").unwrap();
    assert_eq!(bias.message_words, 3 + 3 * 24);
}

#[test]
fn bad_netlists_fail_where_they_say() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad");
    let mut seen = 0;
    let mut wrong = Vec::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        let expect = text.lines().next().and_then(|l| l.strip_prefix("# expect: ")).expect("first line: # expect: …");
        let err = compile_file(&path).expect_err(&format!("{} compiled", path.display())).to_string();
        let want = format!("{}:{expect}", path.display());
        if !err.starts_with(&want) {
            wrong.push(format!("  expected: {want}\n       got: {err}"));
        }
        seen += 1;
    }
    assert!(wrong.is_empty(), "\n{}", wrong.join("\n"));
    assert!(seen >= 12, "only {seen} bad netlists");
}

#[test]
fn chip_units_pass_through_unchanged() {
    let text = r#"
        [network]
        name = "hw"
        [[population]]
        name = "a"
        decay_convention = "nxsdk"
        decay_u = 4096
        decay_v = 2048
        vth_mant = 300
        bias_mant = -12
        bias_exp = 3
        refract_delay = 5
        [[source]]
        name = "s"
        times = [1, 4]
        [[connection]]
        from = "s"
        to = "a"
        weight_mant = -7
        weight_exp = 2
        delay = 3
    "#;
    let net = netlist::parse_str(Path::new("hw.toml"), text).unwrap();
    let c = compiler::compile(&net).unwrap();
    let core = &c.image.cores[0];
    let p = core.cx_profiles[0];
    assert_eq!(
        (p.decay_u.get(), p.decay_v.get(), p.refract_delay.get()),
        (4095, 2048, 5),
        "nxsdk decay_u 4096 is register 4095"
    );
    assert_eq!(core.vth_profiles[0].get(), 300);
    assert_eq!((core.compartments[0].bias_mant.get(), core.compartments[0].bias_exp.get()), (-12, 3));
    let s = core.input_axons[0].synapses[0];
    assert_eq!((s.weight_mant, s.delay.get()), (-7, 3));
    assert_eq!(core.synapse_formats[s.format as usize].weight_exp.get(), 2);
    assert_eq!(c.image.stimuli.iter().map(|s| s.time).collect::<Vec<_>>(), vec![1, 4]);
}

/// The complete example in docs/netlist.md compiles as documented.
#[test]
fn the_documented_example_compiles() {
    let doc = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/netlist.md")).unwrap();
    let start = doc.rfind("```toml\n").expect("a toml example") + "```toml\n".len();
    let end = start + doc[start..].find("```").unwrap();
    let net = netlist::parse_str(Path::new("docs/netlist.md"), &doc[start..end]).unwrap();
    let c = compiler::compile(&net).unwrap();
    let r = report(&c.image);
    assert_eq!((r.compartments, r.connections), (3, 2));
    assert_eq!(c.image.stimuli.len(), 3);
    assert_eq!(c.image.bias_ports[0].name, "drive");
}

/// A one-joint netlist whose extensor has two motor units, the second
/// making three angle steps a spike.
const MOTOR_UNITS: &str = r#"
[network]
name = "unit"
[[population]]
name = "drive"
threshold = 1.0
[[population]]
name = "e"
threshold = 1.0
[[population]]
name = "e_fast"
threshold = 2.0
[[population]]
name = "f"
threshold = 1.0
[[connection]]
from = "drive"
to = "e"
weight = 1.5
[[input]]
name = "drive"
population = "drive"
[[output]]
name = "e"
population = "e"
[[output]]
name = "e_fast"
population = "e_fast"
[[output]]
name = "f"
population = "f"
[[joint]]
error_pos = "drive"
error_neg = "drive"
rate_pos = "drive"
rate_neg = "drive"
extensor = ["e", "e_fast"]
flexor = "f"
extensor_steps = [1, 3]
"#;

#[test]
fn a_joint_side_may_list_several_motor_units() {
    let dir = std::env::temp_dir().join(format!("chipemu-motor-units-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let unit = MOTOR_UNITS;
    std::fs::write(dir.join("unit.toml"), unit).unwrap();
    let arm = "[network]\nname = \"arm\"\n[[instance]]\nname = \"a\"\nnetlist = \"unit.toml\"\n\
               [[instance]]\nname = \"b\"\nnetlist = \"unit.toml\"\n";
    std::fs::write(dir.join("arm.toml"), arm).unwrap();
    let c = compile_file(&dir.join("arm.toml")).unwrap();
    assert_eq!(c.joints.len(), 2);
    assert_eq!(c.joints[1].extensor, ["b.e", "b.e_fast"]);
    assert_eq!(c.joints[1].flexor, ["b.f"]);
    assert_eq!((c.joints[1].extensor_steps.clone(), c.joints[1].flexor_steps.clone()), (vec![1, 3], vec![1]));
    assert_eq!(c.joints[0].error_pos, "a.drive");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_units_steps_are_checked_against_its_side() {
    let dir = std::env::temp_dir().join(format!("chipemu-unit-steps-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let unit = MOTOR_UNITS;
    for (steps, rule) in [
        ("[1]", "extensor_steps gives 1 numbers for 2 extensor ports"),
        ("[1, 0]", "extensor_steps = 0: a unit's spike moves 1 to 64 angle steps"),
        ("[1, 65]", "extensor_steps = 65"),
        ("[-1, 2]", "extensor_steps = -1"),
    ] {
        let path = dir.join("unit.toml");
        std::fs::write(&path, unit.replace("extensor_steps = [1, 3]", &format!("extensor_steps = {steps}"))).unwrap();
        let e = compile_file(&path).unwrap_err().to_string();
        assert!(e.contains("unit.toml") && e.contains("joint 1") && e.contains(rule), "{e}");
    }
    std::fs::remove_dir_all(dir).unwrap();
}
