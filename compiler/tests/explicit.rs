//! Networks beyond the patterns: explicit synapse lists, mixed-sign
//! synapse formats, the delay-slot limit in placement and NxSDK's decay
//! convention. (A 1000 × 1000 `.npz` matrix against the chip API is in
//! tests/tests/sparse_matrix.rs, through the real binaries.)

use std::fmt::Write;
use std::path::Path;

use chip::image::SignMode;
use chip::{Chip, Image, SnipRegistry};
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

#[test]
fn small_weights_drop_leaves_out_only_what_rounds_to_zero() {
    let dir = scratch("small");
    let base = "[network]\nname = \"x\"\n[[population]]\nname = \"a\"\nsize = 2\nthreshold = 1.0\n\
                [[population]]\nname = \"b\"\nsize = 2\nthreshold = 1.0\n[[connection]]\nfrom = \"a\"\nto = \"b\"\n";
    let list = "synapses = [[0, 0, 0.5], [1, 1, 1e-9]]\n";
    let e = compile(&dir, &format!("{base}{list}")).unwrap_err();
    assert!(e.rule.contains("rounds to 0"), "{e}");
    let img = compile(&dir, &format!("{base}{list}small_weights = \"drop\"\n")).unwrap();
    assert_eq!(compiler::report::report(&img).connections, 1);
    let e = compile(&dir, &format!("{base}weight = 0.5\nsmall_weights = \"drop\"\n")).unwrap_err();
    assert!(e.rule.contains("applies to explicit synapses"), "{e}");
    let e = compile(&dir, &format!("{base}{list}small_weights = \"keep\"\n")).unwrap_err();
    assert!(e.rule.contains("unknown variant"), "{e}");
    std::fs::remove_dir_all(dir).unwrap();
}
