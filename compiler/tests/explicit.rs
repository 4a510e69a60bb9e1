//! Networks beyond the patterns: explicit weight matrices from `.npz`
//! files, per-population voltage limits, mixed-sign synapse formats, the
//! delay-slot limit in placement and NxSDK's decay convention.

use std::fmt::Write;
use std::path::Path;

use chip::image::{Compression, SignMode, Synapse, SynapseFormat};
use chip::networks::SplitMix;
use chip::types::*;
use chip::{Chip, CoreImage, CxProfile, Image, SnipRegistry};
use compiler::netlist::parse_str;

fn compile(dir: &Path, text: &str) -> Result<Image, compiler::NetlistError> {
    let net = parse_str(&dir.join("net.toml"), text)?;
    Ok(compiler::compile(&net)?.image)
}

fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("chipemu-explicit-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

const N: u32 = 1000;

/// A seeded 1000 × 1000 sparse matrix (1 % dense) of mantissas −64…64
/// (rows are targets), as (post, pre, mant) sorted by pre then post.
fn random_matrix() -> Vec<(u32, u32, i16)> {
    let mut rng = SplitMix(42);
    let mut m = Vec::new();
    for pre in 0..N {
        let mut posts: Vec<u32> = (0..10).map(|_| rng.below(N as u64) as u32).collect();
        posts.sort_unstable();
        posts.dedup();
        for post in posts {
            let mant = rng.below(129) as i16 - 64;
            if mant != 0 {
                m.push((post, pre, mant));
            }
        }
    }
    m
}

/// The same network through the chip API: one core, limits 4 / 10, one
/// input axon per source compartment.
fn by_hand(m: &[(u32, u32, i16)]) -> Image {
    let addr = CoreAddr::new(0, 0);
    let mut core = CoreImage::new(addr);
    core.pos_vm_limit = PosVmLimit::new(4).unwrap();
    core.neg_vm_limit = NegVmLimit::new(10).unwrap();
    let p = CxProfile::lif(Decay::new(1023).unwrap(), Decay::new(256).unwrap(), RefractDelay::new(1).unwrap());
    for _ in 0..N {
        core.add_cx(p, VthMant::new(100).unwrap(), BiasMant::new(300).unwrap(), BiasExp::new(1).unwrap());
    }
    let fmt = |sign| SynapseFormat {
        weight_bits: 8,
        sign,
        weight_exp: WeightExp::new(0).unwrap(),
        delay_bits: 3,
        compression: Compression::Sparse { index_bits: 10 },
    };
    let exc = core.format(fmt(SignMode::Excitatory));
    let inh = core.format(fmt(SignMode::Inhibitory));
    for pre in 0..N {
        let syns: Vec<Synapse> = m
            .iter()
            .filter(|s| s.1 == pre)
            .map(|&(post, _, mant)| Synapse {
                target: post as u16,
                weight_mant: mant,
                delay: Delay::new(3).unwrap(),
                format: if mant < 0 { inh } else { exc },
            })
            .collect();
        if !syns.is_empty() {
            let axon = core.add_input_axon(syns);
            core.connect(pre as u16, AxonAddr { core: addr, axon });
        }
    }
    let mut img = Image::new("by_hand", 1);
    img.cores.push(core);
    for i in 0..N {
        img.symbols.push(chip::image::Symbol { name: format!("n[{i}]"), cx: CxAddr::new(0, 0, i as u16) });
    }
    img
}

#[test]
fn a_sparse_npz_matrix_with_voltage_limits_equals_the_chip_api_bit_for_bit() {
    let dir = scratch("npz");
    let m = random_matrix();
    let coo = npyz::sparse::Coo {
        shape: [N as u64, N as u64],
        data: m.iter().map(|s| s.2 as i64).collect::<Vec<_>>(),
        row: m.iter().map(|s| s.0 as u64).collect::<Vec<_>>(),
        col: m.iter().map(|s| s.1 as u64).collect::<Vec<_>>(),
    };
    let mut npz = npyz::npz::NpzWriter::create(dir.join("w.npz")).unwrap();
    coo.write_npz(&mut npz).unwrap();
    drop(npz);
    let text = r#"
[network]
name = "sparse"

[[population]]
name = "n"
size = 1000
decay_u = 1023
decay_v = 256
vth_mant = 100
bias_mant = 300
bias_exp = 1
pos_vm_limit = 4
neg_vm_limit = 10

[[connection]]
from = "n"
to = "n"
weights = "w.npz"
weight_exp = 0
delay = 3
"#;
    let compiled = compile(&dir, text).unwrap();
    let hand = by_hand(&m);
    let mut a = Chip::new(&compiled, &SnipRegistry::builtin()).unwrap();
    let mut b = Chip::new(&hand, &SnipRegistry::builtin()).unwrap();
    let (mut spikes, mut clipped) = (0u32, false);
    for step in 1..=300 {
        a.step().unwrap();
        b.step().unwrap();
        for i in 0..N {
            let name = format!("n[{i}]");
            let (x, y) = (compiled.lookup(&name).unwrap(), hand.lookup(&name).unwrap());
            let got = (a.u(x).unwrap(), a.v(x).unwrap(), a.spiked(x).unwrap());
            let want = (b.u(y).unwrap(), b.v(y).unwrap(), b.spiked(y).unwrap());
            assert_eq!(got, want, "step {step}, {name}");
            spikes += u32::from(got.2);
            clipped |= got.1 == -1023;
        }
    }
    assert!(spikes > 1000, "the network is active ({spikes} spikes)");
    assert!(clipped, "the voltage floor of −1023 is reached");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn inline_synapses_are_checked_against_the_populations() {
    let dir = scratch("inline");
    let base = "[network]\nname = \"x\"\n[[population]]\nname = \"a\"\nsize = 2\nthreshold = 1.0\n\
                [[population]]\nname = \"b\"\nsize = 3\nthreshold = 1.0\n[[connection]]\nfrom = \"a\"\nto = \"b\"\n";
    let e = compile(&dir, &format!("{base}synapses = [[0, 2, 0.5], [2, 0, 0.5]]\n")).unwrap_err();
    assert_eq!((e.loc.line, e.element.as_str()), (14, "connection 1 (a → b), synapse 2"), "{e}");
    assert!(e.rule.contains("pre index 2"), "{e}");
    let e = compile(&dir, &format!("{base}synapses = [[0, 1]]\n")).unwrap_err();
    assert!(e.rule.contains("[pre, post, weight]"), "{e}");
    let e = compile(&dir, &format!("{base}weight = 0.5\nsynapses = [[0, 1, 0.5]]\n")).unwrap_err();
    assert!(e.rule.contains("carry their own weights"), "{e}");
    let e = compile(&dir, &format!("{base}weights = \"missing.npz\"\n")).unwrap_err();
    assert!(e.rule.contains("missing.npz"), "{e}");
    let img = compile(&dir, &format!("{base}synapses = [[0, 2, 0.5, 4], [1, 0, -0.25]]\n")).unwrap();
    assert_eq!(compiler::report::report(&img).connections, 2);
    std::fs::remove_dir_all(dir).unwrap();
}

/// One target fed by nine sources, one per (sign, exponent) kind: 0…3 in
/// both signs and exponent 4 positive, all with even mantissas.
fn nine_kinds(odd: bool) -> String {
    let mut t = String::from("[network]\nname = \"kinds\"\n[[population]]\nname = \"t\"\ndecay_u = 4095\ndecay_v = 4095\nvth_mant = 131071\n");
    let kinds: Vec<(i64, i64)> =
        (0..4).flat_map(|e| [(20, e), (-20, e)]).chain([(if odd { 21 } else { 20 }, 4)]).collect();
    for (k, (mant, exp)) in kinds.iter().enumerate() {
        let mant = if odd && k == 0 { 21 } else { *mant };
        writeln!(t, "[[source]]\nname = \"s{k}\"\ntimes = [1]\n[[connection]]\nfrom = \"s{k}\"\nto = \"t\"\nweight_mant = {mant}\nweight_exp = {exp}").unwrap();
    }
    t
}

#[test]
fn nine_sign_exponent_kinds_share_five_mixed_formats() {
    let dir = scratch("mixed");
    let img = compile(&dir, &nine_kinds(false)).unwrap();
    let formats = &img.cores[0].synapse_formats;
    assert_eq!(formats.len(), 5, "{formats:?}");
    assert_eq!(formats.iter().filter(|f| f.sign == SignMode::Mixed).count(), 4);
    // The same input as nine signed formats would give: u at step 2 is the sum.
    let mut chip = Chip::new(&img, &SnipRegistry::builtin()).unwrap();
    chip.run(2).unwrap();
    let sum: i32 = (0..4).map(|e| 20 * 64 * (1 << e) - 20 * 64 * (1 << e)).sum::<i32>() + 20 * 64 * 16;
    assert_eq!(chip.u(img.lookup("t").unwrap()).unwrap(), sum);
    // With an odd mantissa at exponent 0, that exponent cannot mix: 2 + 3 + 1 = 6 formats.
    let img = compile(&dir, &nine_kinds(true)).unwrap();
    assert_eq!(img.cores[0].synapse_formats.len(), 6);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn long_delays_spread_compartments_over_cores() {
    let dir = scratch("delays");
    let text =
        "[network]\nname = \"d\"\n[[source]]\nname = \"s\"\ntimes = [1]\n[[population]]\nname = \"p\"\nsize = 200\n\
                threshold = 1.0\n[[connection]]\nfrom = \"s\"\nto = \"p\"\nweight = 0.5\ndelay = 62\n";
    let img = compile(&dir, text).unwrap();
    let per_core: Vec<(usize, u16)> = img.cores.iter().map(|c| (c.compartments.len(), c.delay_slots)).collect();
    assert_eq!(per_core, [(128, 64), (72, 64)], "64 slots × 128 compartments fill one core's accumulators");
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn nxsdk_decays_take_their_documented_ranges() {
    let dir = scratch("nxsdk");
    let pop = |du: i64, dv: i64| {
        format!("[network]\nname = \"n\"\n[[population]]\nname = \"p\"\ndecay_convention = \"nxsdk\"\ndecay_u = {du}\ndecay_v = {dv}\nvth_mant = 10\n")
    };
    let img = compile(&dir, &pop(4096, 4095)).unwrap();
    let prof = img.cores[0].cx_profiles[0];
    assert_eq!((prof.decay_u.get(), prof.decay_v.get()), (4095, 4095));
    let img = compile(&dir, &pop(1, 0)).unwrap();
    let prof = img.cores[0].cx_profiles[0];
    assert_eq!((prof.decay_u.get(), prof.decay_v.get()), (0, 0));
    let e = compile(&dir, &pop(0, 0)).unwrap_err();
    assert!(e.rule.starts_with("decay_u = 0 is outside 1..=4096"), "{e}");
    let e = compile(&dir, &pop(1, 4096)).unwrap_err();
    assert!(e.rule.starts_with("decay_v = 4096 is outside 0..=4095"), "{e}");
    std::fs::remove_dir_all(dir).unwrap();
}
