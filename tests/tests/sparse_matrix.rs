//! A 1000 × 1000 sparse weight matrix in a scipy `.npz` file, with
//! per-population voltage limits, compiled by `netlist compile` and run by
//! `chipemu run`, gives byte for byte the probe output of the same network
//! built by hand through the chip API.

use std::process::Command;

use chip::image::{Compression, SignMode, Symbol, Synapse, SynapseFormat};
use chip::networks::SplitMix;
use chip::types::*;
use chip::{CoreImage, CxProfile, Image};
use e2e::{bin, Scratch};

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
        img.symbols.push(Symbol { name: format!("n[{i}]"), cx: CxAddr::new(0, 0, i as u16) });
    }
    img
}

const NETLIST: &str = r#"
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

#[test]
fn a_sparse_npz_network_runs_like_the_chip_api_build() {
    let dir = Scratch::new("sparse");
    let m = random_matrix();
    let coo = npyz::sparse::Coo {
        shape: [N as u64, N as u64],
        data: m.iter().map(|s| s.2 as i64).collect::<Vec<_>>(),
        row: m.iter().map(|s| s.0 as u64).collect::<Vec<_>>(),
        col: m.iter().map(|s| s.1 as u64).collect::<Vec<_>>(),
    };
    let mut npz = npyz::npz::NpzWriter::create(dir.path("w.npz")).unwrap();
    coo.write_npz(&mut npz).unwrap();
    drop(npz);
    std::fs::write(dir.path("sparse.toml"), NETLIST).unwrap();
    by_hand(&m).save(&dir.path("hand.img")).unwrap();
    let run = |args: &[&str]| {
        let o = Command::new(bin(args[0])).args(&args[1..]).current_dir(dir.path("")).output().unwrap();
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    };
    run(&["netlist", "compile", "sparse.toml", "-o", "sparse.img"]);
    run(&["chipemu", "run", "sparse.img", "--steps", "300", "--out", "netlist.csv"]);
    run(&["chipemu", "run", "hand.img", "--steps", "300", "--out", "hand.csv"]);
    let (a, b) = (
        std::fs::read_to_string(dir.path("netlist.csv")).unwrap(),
        std::fs::read_to_string(dir.path("hand.csv")).unwrap(),
    );
    assert_eq!(a.lines().count(), 1 + 300 * N as usize);
    assert!(a == b, "the two runs differ");
    // The network is busy and meets its voltage floor (−2^10 + 1).
    let spikes = a.lines().filter(|l| l.ends_with(",1")).count();
    assert!(spikes > 1000, "{spikes} spikes");
    assert!(a.lines().any(|l| l.contains(",-1023,")), "the floor of −1023 is reached");
}
