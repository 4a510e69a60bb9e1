//! Placement on random networks: the image it produces never breaks a
//! per-core limit (the chip's loader checks every one), trees stay
//! children-first, and every compartment of the netlist is placed once.

use std::fmt::Write;
use std::path::Path;

use chip::networks::SplitMix;
use proptest::prelude::*;

/// A random netlist: populations of 1–400 compartments, some in
/// two-compartment trees, all-to-all and one-to-one connections, weights of
/// both signs, delays.
fn random_netlist(seed: u64) -> String {
    let mut rng = SplitMix(seed);
    let mut t = String::from("[network]\nname = \"random\"\nchips = 2\n");
    let n = 1 + rng.below(12) as usize;
    let mut sizes = Vec::new();
    for p in 0..n {
        let size = 1 + rng.below(400);
        sizes.push(size);
        let tau = 1 + rng.below(50);
        let thr = 1 + rng.below(8);
        writeln!(t, "[[population]]\nname = \"p{p}\"\nsize = {size}\ntau_u_ms = {tau}.0\ntau_v_ms = {tau}.0\nthreshold = {thr}.0").unwrap();
        if rng.below(3) == 0 {
            // A leaf feeding this population as a tree.
            writeln!(t, "[[population]]\nname = \"p{p}_leaf\"\nsize = {size}\nparent = \"p{p}\"\nspiking = false\nthreshold = 1.0").unwrap();
        }
    }
    for _ in 0..rng.below(16) {
        let (a, b) = (rng.below(n as u64) as usize, rng.below(n as u64) as usize);
        let w = (rng.below(200) as f64 - 100.0) / 100.0;
        let w = if w == 0.0 { 0.5 } else { w };
        let pattern = if sizes[a] == sizes[b] && rng.below(2) == 0 { "one_to_one" } else { "all_to_all" };
        let delay = rng.below(8);
        if pattern == "all_to_all" && sizes[a] * sizes[b] > 20_000 {
            continue;
        }
        writeln!(
            t,
            "[[connection]]\nfrom = \"p{a}\"\nto = \"p{b}\"\nweight = {w}\npattern = \"{pattern}\"\ndelay = {delay}"
        )
        .unwrap();
    }
    t
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn placement_respects_every_limit(seed in any::<u64>()) {
        let text = random_netlist(seed);
        let net = compiler::netlist::parse_str(Path::new("random.toml"), &text).unwrap();
        match compiler::compile(&net) {
            Ok(c) => {
                // compile() validated the image; check it once more and count.
                c.image.validate().unwrap();
                let placed: usize = c.image.cores.iter().map(|c| c.compartments.len()).sum();
                let declared: u32 = net.populations.iter().map(|p| p.size).sum();
                prop_assert_eq!(placed, declared as usize);
                let synapses: usize = c.image.cores.iter().map(|c| c.usage().synapses).sum();
                let expected: usize = compiler::build::edges(&net, c.report.scale, &mut Default::default()).unwrap().len();
                prop_assert_eq!(synapses, expected);
            }
            // A network can legitimately be too big; it must say so, not break a limit.
            Err(e) => prop_assert!(e.rule.contains("does not fit"), "{}", e),
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Any text, including a shipped netlist with bytes cut, swapped or
    /// replaced, loads or fails with a located error: never a panic.
    #[test]
    fn no_input_panics(cut in 0usize..4000, at in 0usize..4000, byte in any::<u8>(), junk in ".{0,40}") {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("netlists/one_joint.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        let mut bytes = text.into_bytes();
        if !bytes.is_empty() {
            let i = at % bytes.len();
            bytes[i] = byte;
            bytes.truncate(cut.max(1).min(bytes.len()));
        }
        let mut mutated = String::from_utf8_lossy(&bytes).into_owned();
        mutated.push_str(&junk);
        if let Ok(net) = compiler::netlist::parse_str(&path, &mutated) {
            let _ = compiler::compile(&net);
        }
    }
}
