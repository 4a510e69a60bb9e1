//! Probes: per-step u, v and spike of chosen compartments, written as CSV or
//! JSON lines (`chipemu run`).

use std::io::{self, Write};

use serde::Serialize;

use crate::emulator::Chip;
use crate::image::Image;
use crate::types::CxAddr;

/// One probed compartment and the label its rows carry.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Probe {
    /// Row label: the symbol name, or the address as `chip:core:cx`.
    pub label: String,
    /// Where it is.
    pub cx: CxAddr,
}

/// How probe rows are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ProbeFormat {
    /// `step,probe,chip,core,cx,u,v,spike` with a header line.
    Csv,
    /// One JSON object per probe per step.
    Jsonl,
}

/// Formats an address as `chip:core:cx`.
pub fn addr_label(cx: CxAddr) -> String {
    format!("{}:{}:{}", cx.core.chip, cx.core.core, cx.cx)
}

/// Resolves a probe target: `all`, a name from the image, or `chip:core:cx`.
pub fn resolve(image: &Image, target: &str) -> Result<Vec<Probe>, String> {
    if target == "all" {
        let mut named = std::collections::HashMap::new();
        for s in image.symbols.iter().chain(&image.bias_ports).chain(&image.spike_probes) {
            named.entry(s.cx).or_insert_with(|| s.name.clone());
        }
        let mut out = Vec::new();
        for core in &image.cores {
            for i in 0..core.compartments.len() {
                let cx = CxAddr { core: core.addr, cx: i as u16 };
                out.push(Probe { label: named.get(&cx).cloned().unwrap_or_else(|| addr_label(cx)), cx });
            }
        }
        return Ok(out);
    }
    if let Some(cx) = image.lookup(target) {
        return Ok(vec![Probe { label: target.to_string(), cx }]);
    }
    let parts: Vec<&str> = target.split(':').collect();
    if let [chip, core, cx] = parts[..] {
        let parsed = (chip.parse::<u16>(), core.parse::<u8>(), cx.parse::<u16>());
        if let (Ok(chip), Ok(core), Ok(cx)) = parsed {
            let addr = CxAddr::new(chip, core, cx);
            image.check_cx(addr).map_err(|e| format!("'{target}': {e}"))?;
            return Ok(vec![Probe { label: addr_label(addr), cx: addr }]);
        }
    }
    Err(format!(
        "'{target}' is neither 'all', a name in image '{}', nor an address chip:core:cx; {}",
        image.name,
        known_names(image)
    ))
}

/// A sentence listing the names an image knows (the first dozen).
fn known_names(image: &Image) -> String {
    let mut names: Vec<&str> =
        image.bias_ports.iter().chain(&image.spike_probes).chain(&image.symbols).map(|s| s.name.as_str()).collect();
    names.sort_unstable();
    names.dedup();
    const SHOWN: usize = 12;
    match names.len() {
        0 => "it names no compartments".into(),
        n if n <= SHOWN => format!("its names are {}", names.join(", ")),
        n => format!("its {n} names include {} (`netlist report IMAGE` lists them all)", names[..SHOWN].join(", ")),
    }
}

#[derive(Serialize)]
struct Row<'a> {
    step: u32,
    probe: &'a str,
    cx: String,
    u: i32,
    v: i32,
    spike: bool,
}

/// Writes probe rows step by step.
pub struct ProbeWriter<W: Write> {
    out: W,
    format: ProbeFormat,
    probes: Vec<Probe>,
}

impl<W: Write> ProbeWriter<W> {
    /// Starts the output (the CSV header).
    pub fn new(mut out: W, format: ProbeFormat, probes: Vec<Probe>) -> io::Result<Self> {
        if format == ProbeFormat::Csv {
            writeln!(out, "step,probe,chip,core,cx,u,v,spike")?;
        }
        Ok(Self { out, format, probes })
    }

    /// Writes one row per probe for the chip's last step.
    pub fn record(&mut self, chip: &Chip) -> io::Result<()> {
        let step = chip.time();
        for p in &self.probes {
            let (u, v, spike) = (
                chip.u(p.cx).expect("resolved against the image"),
                chip.v(p.cx).expect("resolved against the image"),
                chip.spiked(p.cx).expect("resolved against the image"),
            );
            match self.format {
                ProbeFormat::Csv => writeln!(
                    self.out,
                    "{step},{},{},{},{},{u},{v},{}",
                    p.label,
                    p.cx.core.chip,
                    p.cx.core.core,
                    p.cx.cx,
                    u8::from(spike)
                )?,
                ProbeFormat::Jsonl => {
                    let row = Row { step, probe: &p.label, cx: addr_label(p.cx), u, v, spike };
                    serde_json::to_writer(&mut self.out, &row)?;
                    self.out.write_all(b"\n")?;
                }
            }
        }
        Ok(())
    }

    /// Flushes and returns the writer.
    pub fn finish(mut self) -> io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}
