//! Fuzz targets for the three decoders that take outside input: the netlist
//! parser and compiler, the image decoder (behind a valid checksum, so the
//! mutations reach the payload) and the link's frame check. Each starts
//! from a seed corpus of real inputs and mutates it; none may panic.
//!
//! CI runs a few hundred cases of each. For a long run, raise the count:
//! `PROPTEST_CASES=10000000 timeout 1800 cargo test --release -p e2e --test fuzz image`
//! (docs/hardening.md).

use std::path::Path;

use chip::link::frame::{BiasEntry, BiasFrame, MAX_BIASES};
use chip::link::{EmbeddedLink, Link, LinkError};
use chip::{Chip, Image, SnipRegistry};
use proptest::prelude::*;

fn cases(default: u32) -> ProptestConfig {
    let cases = std::env::var("PROPTEST_CASES").ok().and_then(|c| c.parse().ok()).unwrap_or(default);
    ProptestConfig { cases, failure_persistence: None, ..ProptestConfig::default() }
}

fn netlist_corpus() -> Vec<(std::path::PathBuf, String)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut files = Vec::new();
    for dir in ["compiler/netlists", "compiler/tests/golden", "compiler/tests/bad"] {
        let mut entries: Vec<_> = std::fs::read_dir(root.join(dir)).unwrap().flatten().map(|e| e.path()).collect();
        entries.sort();
        for p in entries.into_iter().filter(|p| p.extension().is_some_and(|e| e == "toml")) {
            let text = std::fs::read_to_string(&p).unwrap();
            files.push((p, text));
        }
    }
    files
}

/// Values that break parsers: huge, negative, non-finite, fractional, wrong types.
const NASTY: [&str; 14] = [
    "4294967295",
    "-1",
    "1e300",
    "nan",
    "inf",
    "-inf",
    "0",
    "0.5",
    "\"x\"",
    "[]",
    "[[1, 2, 3]]",
    "1e-320",
    "18446744073709551616",
    "{ a = 1 }",
];

proptest! {
    #![proptest_config(cases(256))]

    /// A corpus netlist with a key's value replaced by a nasty one, bytes
    /// flipped, or cut short: it compiles or fails with a located error.
    #[test]
    fn netlists(pick in any::<prop::sample::Index>(), line in any::<prop::sample::Index>(),
                nasty in 0..NASTY.len(), flip in any::<prop::sample::Index>(), byte in any::<u8>(), cut in any::<prop::sample::Index>(), how in 0u8..3) {
        let corpus = netlist_corpus();
        let (path, text) = &corpus[pick.index(corpus.len())];
        let mutated = match how {
            0 => {
                let lines: Vec<&str> = text.lines().collect();
                let k = line.index(lines.len().max(1));
                lines.iter().enumerate().map(|(i, l)| match l.split_once('=') {
                    Some((key, _)) if i == k => format!("{key}= {}", NASTY[nasty]),
                    _ => l.to_string(),
                }).collect::<Vec<_>>().join("\n")
            }
            1 => {
                let mut b = text.clone().into_bytes();
                if !b.is_empty() {
                    let i = flip.index(b.len());
                    b[i] = byte;
                }
                String::from_utf8_lossy(&b).into_owned()
            }
            _ => text.chars().take(cut.index(text.chars().count().max(1))).collect(),
        };
        match compiler::netlist::parse_str(path, &mutated) {
            Ok(net) => { let _ = compiler::compile(&net); }
            // Located in the file or in a file it instantiates.
            Err(e) => prop_assert!((e.loc.file == *path || e.loc.file.exists()) && !e.rule.is_empty(), "{e}"),
        }
    }
}

/// Valid images: the shipped networks and compiled netlists.
fn image_corpus() -> Vec<Vec<u8>> {
    let mut images = vec![chip::networks::facilitation().to_bytes(), chip::networks::jaco60().to_bytes()];
    for name in ["jaco", "reacher"] {
        images.push(compiler::shipped::compile(name).unwrap().image.to_bytes());
    }
    for (path, text) in netlist_corpus().iter().filter(|(p, _)| p.to_string_lossy().contains("golden")) {
        if let Ok(c) = compiler::netlist::parse_str(path, text).and_then(|n| compiler::compile(&n)) {
            images.push(c.image.to_bytes());
        }
    }
    images
}

proptest! {
    #![proptest_config(cases(256))]

    /// A valid image's payload with bytes replaced, inserted (a varint
    /// length prefix among them) or removed, resealed: it decodes and
    /// validates, or is refused; an image that loads runs without panicking.
    #[test]
    fn images(pick in any::<prop::sample::Index>(), at in any::<prop::sample::Index>(), edits in prop::collection::vec((0u8..4, any::<u8>()), 1..6)) {
        let corpus = image_corpus();
        let bytes = &corpus[pick.index(corpus.len())];
        let mut payload = bytes[24..].to_vec();
        let mut i = at.index(payload.len());
        for (op, b) in edits {
            match op {
                0 => { let k = i.min(payload.len() - 1); payload[k] = b; }
                1 => payload.insert(i.min(payload.len()), b),
                2 => { payload.insert(i.min(payload.len()), 0xFD); payload.splice(i + 1..i + 1, (1u64 << (b % 64)).to_le_bytes()); }
                _ => { if payload.len() > 1 { payload.remove(i.min(payload.len() - 1)); } }
            }
            i = (i + b as usize) % payload.len().max(1);
        }
        if let Ok(img) = Image::from_bytes(&e2e::reseal(bytes, &payload)) {
            if let Ok(mut chip) = Chip::new(&img, &SnipRegistry::builtin()) {
                let _ = chip.run(3);
            }
        }
    }

    /// Any bias frame: refused with a status (the chip untouched) or run.
    #[test]
    fn frames(version in prop_oneof![Just(1u32), any::<u32>()], len in prop_oneof![0u32..30, any::<u32>()],
              steps in prop_oneof![0u32..5, any::<u32>()], entries in prop::collection::vec((any::<prop::sample::Index>(), any::<u32>(), any::<i32>(), any::<u32>(), 0u8..3), 0..MAX_BIASES)) {
        let image = compiler::shipped::compile("jaco").unwrap().image;
        let ports: Vec<u32> = image.bias_ports.iter().map(|p| p.cx.to_word()).collect();
        let mut link = EmbeddedLink::new(Chip::new(&image, &SnipRegistry::builtin()).unwrap()).unwrap();
        let list: Vec<BiasEntry> = entries.iter().map(|&(port, word, mant, exp, kind)| match kind {
            // A real port with a plausible bias, a real port with any bias, or any word.
            0 => BiasEntry { cx: ports[port.index(ports.len())], mant: mant % 4096, exp: exp % 8 },
            1 => BiasEntry { cx: ports[port.index(ports.len())], mant, exp },
            _ => BiasEntry { cx: word, mant, exp },
        }).collect();
        let mut frame = BiasFrame::new(7, 1, &list);
        frame.version = version;
        frame.len = if len < 30 { len.min(list.len() as u32) } else { len };
        frame.steps = steps;
        let before = link.chip().time();
        match link.exchange(&frame) {
            Ok(reply) => prop_assert_eq!(reply.time_step, before + steps),
            Err(LinkError::Refused(_)) => prop_assert_eq!(link.chip().time(), before, "a refused frame changes nothing"),
            Err(e) => prop_assert!(false, "{e}"),
        }
    }
}
