//! An image that breaks a per-core limit of spec §3 or a rule of the chip is
//! refused when loaded, with an error naming the core (or element) and the
//! limit; `r2_*` tests come from issue 2.

use chip::image::{Compression, SignMode, Synapse, SynapseFormat};
use chip::types::*;
use chip::{Chip, CoreImage, CxProfile, Image, ImageError, SnipRegistry};

fn lif() -> CxProfile {
    CxProfile::lif(Decay::new(0).unwrap(), Decay::new(0).unwrap(), RefractDelay::new(1).unwrap())
}

fn core_with(n_cx: usize) -> CoreImage {
    let mut core = CoreImage::new(CoreAddr::new(0, 3));
    for _ in 0..n_cx {
        core.add_cx(lif(), VthMant::new(10).unwrap(), BiasMant::new(0).unwrap(), BiasExp::new(0).unwrap());
    }
    core
}

fn fmt() -> SynapseFormat {
    SynapseFormat {
        weight_bits: 8,
        sign: SignMode::Mixed,
        weight_exp: WeightExp::new(0).unwrap(),
        delay_bits: 6,
        compression: Compression::Sparse { index_bits: 10 },
    }
}

fn load(core: CoreImage) -> Result<Chip, ImageError> {
    let mut img = Image::new("limits", 1);
    img.cores.push(core);
    Chip::new(&img, &SnipRegistry::builtin())
}

fn expect_limit(core: CoreImage, limit: &str, used: u64, max: u64) {
    match load(core) {
        Err(ImageError::Limit { core, limit: l, used: u, max: m }) => {
            assert_eq!((core, l, u, m), (CoreAddr::new(0, 3), limit, used, max));
            let msg = ImageError::Limit { core, limit: l, used: u, max: m }.to_string();
            assert!(msg.contains("chip 0 core 3") && msg.contains(limit), "{msg}");
        }
        Err(other) => panic!("expected the {limit} limit, got: {other}"),
        Ok(_) => panic!("an image over the {limit} limit was accepted"),
    }
}

fn expect_invalid(core: CoreImage, element: &str, rule: &str) {
    match load(core) {
        Err(e @ ImageError::Invalid { .. }) => {
            let msg = e.to_string();
            assert!(
                msg.contains(element) && msg.contains(rule),
                "message '{msg}' should name '{element}' and '{rule}'"
            );
        }
        Err(other) => panic!("expected an invalid-element error, got: {other}"),
        Ok(_) => panic!("an image breaking '{rule}' was accepted"),
    }
}

#[test]
fn r2_too_many_compartments() {
    expect_limit(core_with(1025), "compartments", 1025, 1024);
}

#[test]
fn r2_too_many_axons() {
    let mut core = core_with(1);
    for _ in 0..4097 {
        core.add_input_axon(Vec::new());
    }
    expect_limit(core, "input axons", 4097, 4096);
    let mut core = core_with(1);
    core.add_input_axon(Vec::new());
    for _ in 0..4097 {
        core.connect(0, AxonAddr { core: CoreAddr::new(0, 3), axon: 0 });
    }
    expect_limit(core, "output axons", 4097, 4096);
}

#[test]
fn r2_synapse_memory_overflows() {
    // 64 synapses of 8 + 6 + 10 bits plus a 10-bit header: 1546 bits → 25 words.
    let mut core = core_with(64);
    let f = core.format(fmt());
    for _ in 0..700 {
        core.add_input_axon(
            (0..64).map(|t| Synapse { target: t, weight_mant: 2, delay: Delay::new(0).unwrap(), format: f }).collect(),
        );
    }
    assert_eq!(core.synapse_words(), 700 * 25);
    expect_limit(core, "synapse memory (64-bit words)", 17_500, 16_384);
}

#[test]
fn r2_profiles_and_formats_are_limited() {
    let mut core = core_with(0);
    for d in 0..33u16 {
        let p = CxProfile::lif(Decay::new(d).unwrap(), Decay::new(0).unwrap(), RefractDelay::new(1).unwrap());
        core.add_cx(p, VthMant::new(1).unwrap(), BiasMant::new(0).unwrap(), BiasExp::new(0).unwrap());
    }
    expect_limit(core, "compartment profiles", 33, 32);
    let mut core = core_with(0);
    for v in 0..9u32 {
        core.add_cx(lif(), VthMant::new(v).unwrap(), BiasMant::new(0).unwrap(), BiasExp::new(0).unwrap());
    }
    expect_limit(core, "threshold profiles", 9, 8);
    let mut core = core_with(1);
    for e in -8..1i8 {
        core.format(SynapseFormat { weight_exp: WeightExp::new(e).unwrap(), ..fmt() });
    }
    expect_limit(core, "synapse formats", 9, 8);
}

#[test]
fn r2_delay_slots_trade_against_compartments() {
    let mut core = core_with(200);
    core.delay_slots = 64;
    expect_limit(core, "dendritic accumulators (compartments × delay slots)", 12_800, 8192);
}

#[test]
fn r2_bad_elements_are_named() {
    let mut core = core_with(2);
    let f = core.format(fmt());
    core.add_input_axon(vec![Synapse { target: 5, weight_mant: 2, delay: Delay::new(0).unwrap(), format: f }]);
    expect_invalid(core, "chip 0 core 3 axon 0 synapse 0", "target compartment 5 does not exist");

    let mut core = core_with(2);
    let f = core.format(fmt());
    core.add_input_axon(vec![Synapse { target: 1, weight_mant: 3, delay: Delay::new(0).unwrap(), format: f }]);
    expect_invalid(core, "synapse 0", "weight mantissa 3 is not a multiple of 2");

    let mut core = core_with(2);
    let f = core.format(fmt());
    core.add_input_axon(vec![Synapse { target: 1, weight_mant: 2, delay: Delay::new(7).unwrap(), format: f }]);
    expect_invalid(core, "synapse 0", "delay 7 exceeds 6 (the core has 8 delay slots)");

    let mut core = core_with(1);
    core.connect(0, AxonAddr { core: CoreAddr::new(0, 9), axon: 0 });
    expect_invalid(core, "chip 0 core 3 output axon 0", "chip 0 core 9 is not configured");

    let mut core = core_with(0);
    let root = CxProfile { stack_in: chip::tree::StackIn::PopA, join_op: chip::tree::JoinOp::Add, ..lif() };
    core.add_cx(root, VthMant::new(1).unwrap(), BiasMant::new(0).unwrap(), BiasExp::new(0).unwrap());
    expect_invalid(core, "chip 0 core 3 cx 0", "pops 1 child value(s) but only 0 were pushed");

    let mut core = core_with(0);
    let leaf = CxProfile { stack_out: chip::tree::StackOut::Push, ..lif() };
    core.add_cx(leaf, VthMant::new(1).unwrap(), BiasMant::new(0).unwrap(), BiasExp::new(0).unwrap());
    expect_invalid(core, "chip 0 core 3", "1 pushed value(s) have no parent");
}

#[test]
fn r2_unknown_snip_is_refused() {
    let mut img = Image::new("snips", 1);
    img.cores.push(core_with(1));
    img.snips.push("nope".into());
    let err = Chip::new(&img, &SnipRegistry::builtin()).err().expect("refused");
    assert_eq!(err.to_string(), "SNIP 'nope': is not registered (known: io)");
    img.snips = vec!["io".into()];
    let err = Chip::new(&img, &SnipRegistry::builtin()).err().expect("refused");
    assert!(err.to_string().contains("needs channel 'io.bias'"), "{err}");
}

#[test]
fn r2_core_outside_the_board() {
    let mut img = Image::new("board", 1);
    img.cores.push(CoreImage::new(CoreAddr::new(1, 0)));
    let err = Chip::new(&img, &SnipRegistry::builtin()).err().expect("refused");
    assert_eq!(err.to_string(), "chip 1 core 0: is not on a board of 1 chips × 128 cores");
}

#[test]
fn image_file_errors_are_clear() {
    let mut img = Image::new("file", 1);
    img.cores.push(core_with(3));
    let bytes = img.to_bytes();
    assert!(matches!(Image::from_bytes(b"PNG\x89not an image"), Err(ImageError::BadMagic { .. })));
    let mut v2 = bytes.clone();
    v2[8] = 9;
    assert_eq!(
        Image::from_bytes(&v2).unwrap_err().to_string(),
        "image format version 9 is not supported (this chipemu reads version 1)"
    );
    let err = Image::from_bytes(&bytes[..bytes.len() - 1]).unwrap_err();
    assert!(matches!(err, ImageError::Truncated { .. }), "{err}");
    let mut bad = bytes.clone();
    let last = bad.len() - 1;
    bad[last] ^= 0xff;
    assert!(matches!(Image::from_bytes(&bad), Err(ImageError::Checksum { .. })));
    let dir = std::env::temp_dir().join(format!("chipemu-limits-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("missing.img");
    let err = Image::load(&path).unwrap_err();
    assert!(err.to_string().starts_with(&path.display().to_string()), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
