//! Golden traces: small networks whose u, v and spikes were worked out by
//! hand from the formulas of spec §1–§5; each trace file's first line says
//! how. `CHIPEMU_BLESS=1 cargo test -p chip --test golden` rewrites the
//! traces from the emulator (keeping the header) — only do that after
//! re-deriving the numbers by hand.

use chip::image::{ChannelDir, ChannelSpec, Compression, SignMode, Stimulus, Symbol, Synapse, SynapseFormat};
use chip::snip::IoSnip;
use chip::tree::{JoinOp, StackIn, StackOut, ThresholdBehavior};
use chip::types::*;
use chip::{Chip, CoreImage, CxProfile, Image, SnipRegistry};
use serde_json::{json, Value};

/// Compares `rows` with `chip/tests/golden/<name>.jsonl` and reports the
/// first differing row and field, expected and got in full.
macro_rules! golden {
    ($name:expr, $rows:expr) => {
        check_golden($name, &$rows)
    };
}

fn check_golden(name: &str, rows: &[Value]) {
    let path = format!("{}/tests/golden/{name}.jsonl", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut lines = text.lines();
    let header = lines.next().expect("a header line");
    let head: Value = serde_json::from_str(header).expect("header is JSON");
    assert!(head.get("source").is_some(), "{path}: the header must name its source");
    if std::env::var("CHIPEMU_BLESS").as_deref() == Ok("1") {
        let mut out = format!("{header}\n");
        for r in rows {
            out.push_str(&format!("{r}\n"));
        }
        std::fs::write(&path, out).unwrap();
        return;
    }
    let expected: Vec<Value> = lines.map(|l| serde_json::from_str(l).expect("trace rows are JSON")).collect();
    for (i, (e, g)) in expected.iter().zip(rows).enumerate() {
        if e != g {
            let field = e
                .as_object()
                .and_then(|o| o.iter().find(|(k, v)| g.get(k.as_str()) != Some(v)).map(|(k, _)| k.clone()))
                .unwrap_or_default();
            panic!("{name}: row {} differs in '{field}'\n  expected: {e}\n       got: {g}", i + 1);
        }
    }
    assert_eq!(expected.len(), rows.len(), "{name}: expected {} rows, got {}", expected.len(), rows.len());
}

// ---- building blocks --------------------------------------------------------

fn decay(x: u16) -> Decay {
    Decay::new(x).unwrap()
}
fn profile(du: u16, dv: u16, refract: u8) -> CxProfile {
    CxProfile::lif(decay(du), decay(dv), RefractDelay::new(refract).unwrap())
}
fn vth(m: u32) -> VthMant {
    VthMant::new(m).unwrap()
}
fn bias(m: i16, e: u8) -> (BiasMant, BiasExp) {
    (BiasMant::new(m).unwrap(), BiasExp::new(e).unwrap())
}
fn format(sign: SignMode, exp: i8, delay_bits: u8) -> SynapseFormat {
    SynapseFormat {
        weight_bits: 8,
        sign,
        weight_exp: WeightExp::new(exp).unwrap(),
        delay_bits,
        compression: Compression::Sparse { index_bits: 10 },
    }
}
fn syn(target: u16, weight_mant: i16, delay: u8, format: u8) -> Synapse {
    Synapse { target, weight_mant, delay: Delay::new(delay).unwrap(), format }
}

/// An image of the given cores, with `names` as symbols on core (0, 0).
fn image(cores: Vec<CoreImage>, names: &[(&str, CxAddr)]) -> Image {
    let mut img = Image::new("golden", cores.iter().map(|c| c.addr.chip + 1).max().unwrap_or(1));
    img.cores = cores;
    img.symbols = names.iter().map(|(n, cx)| Symbol { name: n.to_string(), cx: *cx }).collect();
    img
}

fn at(cx: u16) -> CxAddr {
    CxAddr::new(0, 0, cx)
}

/// Runs `steps` steps and records u, v and spike of every symbol.
fn trace(img: &Image, steps: u32) -> Vec<Value> {
    let mut chip = Chip::new(img, &SnipRegistry::builtin()).unwrap();
    let mut rows = Vec::new();
    for _ in 0..steps {
        chip.step().unwrap();
        for s in &img.symbols {
            rows.push(json!({
                "step": chip.time(), "cx": s.name,
                "u": chip.u(s.cx).unwrap(), "v": chip.v(s.cx).unwrap(), "spike": chip.spiked(s.cx).unwrap(),
            }));
        }
    }
    rows
}

// ---- §1: decay rounding, bias exponent, weights, saturation, refractory ----

#[test]
fn decay_rounding() {
    // decayU 1023 → ×3072/4096; decayV 2048 → ×2048/4096. One spike of ±6400
    // (mant ±100, exp 0) stamped step 1 reaches u at step 2.
    let mut core = CoreImage::new(CoreAddr::new(0, 0));
    let (b, e) = bias(0, 0);
    let pos = core.add_cx(profile(1023, 2048, 1), vth(131_071), b, e);
    let neg = core.add_cx(profile(1023, 2048, 1), vth(131_071), b, e);
    let exc = core.format(format(SignMode::Excitatory, 0, 0));
    let inh = core.format(format(SignMode::Inhibitory, 0, 0));
    let a = core.add_input_axon(vec![syn(pos, 100, 0, exc), syn(neg, -100, 0, inh)]);
    let mut img = image(vec![core], &[("pos", at(pos)), ("neg", at(neg))]);
    img.stimuli.push(Stimulus { time: 1, axon: AxonAddr { core: CoreAddr::new(0, 0), axon: a } });
    golden!("decay_rounding", trace(&img, 7));
}

#[test]
fn bias_exponent() {
    // bias 3·2^4 = 48 a step, vth 2·64 = 128: spikes at steps 3 and 6.
    // bias −5·2^7 = −640 a step never spikes.
    let mut core = CoreImage::new(CoreAddr::new(0, 0));
    let (b1, e1) = bias(3, 4);
    let (b2, e2) = bias(-5, 7);
    let up = core.add_cx(profile(0, 0, 1), vth(2), b1, e1);
    let down = core.add_cx(profile(0, 0, 1), vth(2), b2, e2);
    golden!("bias_exponent", trace(&image(vec![core], &[("up", at(up)), ("down", at(down))]), 6));
}

#[test]
fn weight_exponent() {
    // decayU 4095 clears u every step, so u at step 2 is the weight itself.
    let mut core = CoreImage::new(CoreAddr::new(0, 0));
    let (b, e) = bias(0, 0);
    let p = profile(4095, 4095, 1);
    let cxs: Vec<u16> = (0..4).map(|_| core.add_cx(p, vth(131_071), b, e)).collect();
    let f7 = core.format(format(SignMode::Excitatory, 7, 0));
    let fm1 = core.format(format(SignMode::Mixed, -1, 0));
    let fm8 = core.format(format(SignMode::Excitatory, -8, 0));
    // Mixed weights must be even (one bit goes to the sign): ±6 >> 1 = ±3.
    let a = core.add_input_axon(vec![
        syn(cxs[0], 3, 0, f7),
        syn(cxs[1], 6, 0, fm1),
        syn(cxs[2], -6, 0, fm1),
        syn(cxs[3], 255, 0, fm8),
    ]);
    let names = [("m3_e7", at(cxs[0])), ("m6_em1", at(cxs[1])), ("m-6_em1", at(cxs[2])), ("m255_em8", at(cxs[3]))];
    let mut img = image(vec![core], &names);
    img.stimuli.push(Stimulus { time: 1, axon: AxonAddr { core: CoreAddr::new(0, 0), axon: a } });
    golden!("weight_exponent", trace(&img, 3));
}

#[test]
fn saturation() {
    // q0: two synapses of 255·2^13 = 2,088,960 sum to 4,177,920, which wraps
    // to −16,384 in 22 bits. u: a spike source every step into a current that
    // barely decays (decayU 0) wraps u past 2^23 at step 6. v: a 300 bias under
    // vmax = 2^9 − 1 = 511 is clipped from step 2.
    let addr = CoreAddr::new(0, 0);
    let mut core = CoreImage::new(addr);
    let (b0, e0) = bias(0, 0);
    let (b3, e3) = bias(300, 0);
    let qwrap = core.add_cx(profile(4095, 4095, 1), vth(131_071), b0, e0);
    let uwrap = core.add_cx(profile(0, 4095, 1), vth(131_071), b0, e0);
    let f = core.format(format(SignMode::Excitatory, 7, 0));
    let burst = core.add_input_axon(vec![syn(qwrap, 255, 0, f), syn(qwrap, 255, 0, f)]);
    let drive = core.add_input_axon(vec![syn(uwrap, 255, 0, f)]);
    // vmax is per core: the clipping compartment gets a core of its own.
    let mut low = CoreImage::new(CoreAddr::new(0, 1));
    low.pos_vm_limit = PosVmLimit::new(0).unwrap();
    let vclip = low.add_cx(profile(0, 0, 1), vth(131_071), b3, e3);
    let names = [("qwrap", at(qwrap)), ("uwrap", at(uwrap)), ("vclip", CxAddr::new(0, 1, vclip))];
    let mut img = image(vec![core, low], &names);
    img.stimuli.push(Stimulus { time: 1, axon: AxonAddr { core: addr, axon: burst } });
    for t in 1..=6 {
        img.stimuli.push(Stimulus { time: t, axon: AxonAddr { core: addr, axon: drive } });
    }
    let rows = trace(&img, 7);
    golden!("saturation", rows);
    // The overflow log counts each event once per site.
    let mut chip = Chip::new(&img, &SnipRegistry::builtin()).unwrap();
    chip.run(7).unwrap();
    let ov = chip.overflow();
    assert_eq!(ov.q_wraps, 1);
    assert_eq!(ov.u_wraps, 1);
    assert_eq!(ov.v_clips_high, 6);
}

#[test]
fn refractory() {
    // bias 100, vth 64, refractDelay 3: spike at 1, v held at 0 for steps 2–3,
    // spike again at 4 and 7. A spike in at step 1 (weight 64, decayU 2047 →
    // ×2048/4096) shows that u keeps integrating while v is held.
    let addr = CoreAddr::new(0, 0);
    let mut core = CoreImage::new(addr);
    let (b, e) = bias(100, 0);
    let cx = core.add_cx(profile(2047, 0, 3), vth(1), b, e);
    let f = core.format(format(SignMode::Excitatory, 0, 0));
    let a = core.add_input_axon(vec![syn(cx, 1, 0, f)]);
    let mut img = image(vec![core], &[("cx", at(cx))]);
    img.stimuli.push(Stimulus { time: 1, axon: AxonAddr { core: addr, axon: a } });
    golden!("refractory", trace(&img, 7));
}

// ---- §3: delays, §4: cross-core and cross-chip spikes -----------------------

#[test]
fn delays() {
    // One spike stamped step 1 through synapses of delay 0, 1 and 5: with u
    // cleared every step it shows at steps 2, 3 and 7 exactly.
    let addr = CoreAddr::new(0, 0);
    let mut core = CoreImage::new(addr);
    let (b, e) = bias(0, 0);
    let p = profile(4095, 4095, 1);
    let cxs: Vec<u16> = (0..3).map(|_| core.add_cx(p, vth(131_071), b, e)).collect();
    let f = core.format(format(SignMode::Excitatory, 0, 3));
    let a = core.add_input_axon(vec![syn(cxs[0], 10, 0, f), syn(cxs[1], 10, 1, f), syn(cxs[2], 10, 5, f)]);
    let mut img = image(vec![core], &[("d0", at(cxs[0])), ("d1", at(cxs[1])), ("d5", at(cxs[2]))]);
    img.stimuli.push(Stimulus { time: 1, axon: AxonAddr { core: addr, axon: a } });
    golden!("delays", trace(&img, 8));
}

#[test]
fn cross_core_and_cross_chip_spikes() {
    // A compartment on chip 0 core 0 spikes at step 1 (bias 100 > vth 64) and
    // again every other step (refractDelay 2). Its output axons reach chip 0
    // core 127 and chip 1 core 5: both targets see u = 640 one step later,
    // exactly as a target on the same core would.
    let (src_addr, far_addr, other_addr) = (CoreAddr::new(0, 0), CoreAddr::new(0, 127), CoreAddr::new(1, 5));
    let (b0, e0) = bias(0, 0);
    let (b1, e1) = bias(100, 0);
    let mut src = CoreImage::new(src_addr);
    let s = src.add_cx(profile(0, 0, 2), vth(1), b1, e1);
    let mut targets = Vec::new();
    for addr in [far_addr, other_addr] {
        let mut c = CoreImage::new(addr);
        let cx = c.add_cx(profile(4095, 4095, 1), vth(131_071), b0, e0);
        let f = c.format(format(SignMode::Excitatory, 0, 0));
        let axon = c.add_input_axon(vec![syn(cx, 10, 0, f)]);
        src.connect(s, AxonAddr { core: addr, axon });
        targets.push(c);
    }
    let mut cores = vec![src];
    cores.extend(targets);
    let img = image(
        cores,
        &[
            ("src", CxAddr { core: src_addr, cx: 0 }),
            ("far", CxAddr { core: far_addr, cx: 0 }),
            ("chip1", CxAddr { core: other_addr, cx: 0 }),
        ],
    );
    assert_eq!(img.chips, 2);
    golden!("cross_core", trace(&img, 4));
}

// ---- §2: trees ------------------------------------------------------------

/// Two non-spiking children A (v += 100/step, vth 256) and B (v += 50/step,
/// vth 64) under a parent with bias 120 and decayV 4095, so the parent's v
/// is exactly its joined u2 each step.
fn join_tree(op: JoinOp) -> Image {
    let mut core = CoreImage::new(CoreAddr::new(0, 0));
    let child =
        CxProfile { stack_out: StackOut::Push, threshold: ThresholdBehavior::NoSpikePassCond, ..profile(0, 0, 1) };
    let parent = CxProfile { stack_in: StackIn::PopAAndB, join_op: op, ..profile(0, 4095, 1) };
    let (ba, ea) = bias(100, 0);
    let (bb, eb) = bias(50, 0);
    let (bp, ep) = bias(120, 0);
    core.add_cx(child, vth(4), ba, ea);
    core.add_cx(child, vth(1), bb, eb);
    core.add_cx(parent, vth(131_071), bp, ep);
    image(vec![core], &[("parent", at(2))])
}

#[test]
fn join_ops() {
    let mut rows = Vec::new();
    for (name, op) in [
        ("skip", JoinOp::Skip),
        ("add", JoinOp::Add),
        ("pass", JoinOp::Pass),
        ("block", JoinOp::Block),
        ("or", JoinOp::Or),
        ("and", JoinOp::And),
        ("min", JoinOp::Min),
        ("max", JoinOp::Max),
    ] {
        let mut chip = Chip::new(&join_tree(op), &SnipRegistry::builtin()).unwrap();
        for _ in 0..4 {
            chip.step().unwrap();
            rows.push(json!({ "op": name, "step": chip.time(), "v": chip.v(at(2)).unwrap() }));
        }
    }
    golden!("join_ops", rows);
}

#[test]
fn push_u_and_saturate() {
    // Child 0 pushes its u (bias 0, a spike of 640 at step 2, decayU 2047 →
    // halves). Child 1 saturates: v += 100 a step held at vth 128. The parent
    // (ADD, decayV 4095) shows u0 + v1 + bias 0.
    let addr = CoreAddr::new(0, 0);
    let mut core = CoreImage::new(addr);
    let pushes_u =
        CxProfile { stack_out: StackOut::PushU, threshold: ThresholdBehavior::NoSpikePassCond, ..profile(2047, 0, 1) };
    let saturates = CxProfile {
        stack_out: StackOut::Push,
        threshold: ThresholdBehavior::NoSpikePassCondSaturate,
        ..profile(0, 0, 1)
    };
    let parent = CxProfile { stack_in: StackIn::PopAAndB, join_op: JoinOp::Add, ..profile(0, 4095, 1) };
    let (b0, e0) = bias(0, 0);
    let (b1, e1) = bias(100, 0);
    let c0 = core.add_cx(pushes_u, vth(131_071), b0, e0);
    let c1 = core.add_cx(saturates, vth(2), b1, e1);
    let p = core.add_cx(parent, vth(131_071), b0, e0);
    let f = core.format(format(SignMode::Excitatory, 0, 0));
    let a = core.add_input_axon(vec![syn(c0, 10, 0, f)]);
    let mut img = image(vec![core], &[("u_child", at(c0)), ("sat_child", at(c1)), ("parent", at(p))]);
    img.stimuli.push(Stimulus { time: 1, axon: AxonAddr { core: addr, axon: a } });
    golden!("push_u_saturate", trace(&img, 4));
}

#[test]
fn facilitation_module() {
    // The shipped facilitation example (docs/chip.md works it through):
    // spikes every 4 steps into the leaf; the root integrates the leaf's v.
    let img = chip::networks::facilitation();
    golden!("facilitation", trace(&img, 12));
}

// ---- §5: SNIP bias writes ---------------------------------------------------

#[test]
fn snip_bias_write() {
    // The host writes a bias frame before step 1: [seq 7, 3 steps, 1 entry:
    // cx, mant 100, exp 0]. The I/O SNIP applies it at step 1's management
    // phase, so v grows from step 2: 0, 100, 200 > vth 192 → spike at 3. After
    // the frame's 3 steps it reports [7, 3, 1, 1] and clears the counter.
    let addr = CoreAddr::new(0, 0);
    let mut core = CoreImage::new(addr);
    let (b, e) = bias(0, 0);
    let cx = core.add_cx(profile(0, 0, 1), vth(3), b, e);
    let mut img = image(vec![core], &[("cx", at(cx))]);
    img.snips.push(IoSnip::NAME.into());
    img.channels = vec![
        ChannelSpec { name: IoSnip::BIAS_CHANNEL.into(), dir: ChannelDir::ToChip, message_words: 64, slack: 4 },
        ChannelSpec { name: IoSnip::SPIKE_CHANNEL.into(), dir: ChannelDir::ToHost, message_words: 64, slack: 4 },
    ];
    img.spike_probes.push(Symbol { name: "cx".into(), cx: at(cx) });
    let mut chip = Chip::new(&img, &SnipRegistry::builtin()).unwrap();
    chip.write_channel(IoSnip::BIAS_CHANNEL, &[7, 3, 1, at(cx).to_word(), 100, 0]).unwrap();
    let mut rows = Vec::new();
    for _ in 0..3 {
        assert_eq!(chip.read_channel(IoSnip::SPIKE_CHANNEL).unwrap(), None, "no report before the frame ends");
        chip.step().unwrap();
        rows.push(json!({ "step": chip.time(), "cx": "cx", "u": chip.u(at(cx)).unwrap(), "v": chip.v(at(cx)).unwrap(), "spike": chip.spiked(at(cx)).unwrap() }));
    }
    let report = chip.read_channel(IoSnip::SPIKE_CHANNEL).unwrap().expect("a report after 3 steps");
    rows.push(json!({ "report": report }));
    assert_eq!(chip.spike_count(at(cx)).unwrap(), 0, "the SNIP clears the counters it reports");
    assert!(chip.mgmt_counts().api_calls > 0);
    golden!("snip_bias_write", rows);
}

/// `chip/examples/facilitation.img` (the README's first command runs it) is
/// exactly the image the library builds; regenerate it with
/// `cargo run -p chip --example facilitation -- --save chip/examples/facilitation.img`.
#[test]
fn shipped_example_image_is_current() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/facilitation.img");
    let shipped = std::fs::read(path).unwrap();
    assert!(shipped == chip::networks::facilitation().to_bytes(), "{path} is stale");
}
