//! Input schedules for offline runs (`chipemu run --inputs FILE`): bias
//! writes and spike injections at given steps, as CSV or JSON lines.
//!
//! CSV (a header line is optional):
//!
//! ```text
//! step,action,target,mant,exp
//! 1,bias,j1.eppc_neg,600,4     # from step 1 on, the port's bias is 600·2^4
//! 5,spike,kick                 # kick's targets receive a spike at step 5
//! ```
//!
//! JSON lines: `{"step": 1, "bias": "j1.eppc_neg", "mant": 600, "exp": 4}`
//! or `{"step": 5, "spike": "kick"}`.
//!
//! A target is a bias port, probe or symbol name of the image, or an
//! address `chip:core:cx`. A spike "from" a compartment reaches that
//! compartment's synaptic targets at the given step, as if it had fired at
//! the step before (plus each synapse's delay). Steps count from 1.

use std::path::Path;

use serde::Deserialize;

use crate::emulator::Chip;
use crate::image::Image;
use crate::probe::resolve;
use crate::types::{AxonAddr, BiasExp, BiasMant, CxAddr};

/// Largest input file read, bytes.
pub const MAX_INPUT_BYTES: u64 = 256 << 20;

/// What happens at a step.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Action {
    /// Sets a compartment's bias from this step on.
    Bias {
        /// The compartment.
        cx: CxAddr,
        /// Mantissa.
        mant: BiasMant,
        /// Exponent.
        exp: BiasExp,
    },
    /// Sends a spike into these input axons (the named compartment's fan-out).
    Spike {
        /// The axons.
        axons: Vec<AxonAddr>,
    },
}

/// An input schedule resolved against an image, in step order.
#[derive(Debug, Clone, Default)]
pub struct Inputs {
    events: Vec<(u32, Action)>,
    next: usize,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonEvent {
    step: u32,
    bias: Option<String>,
    spike: Option<String>,
    mant: Option<i64>,
    exp: Option<i64>,
}

impl Inputs {
    /// Reads `path` (CSV, or JSON lines for `.jsonl`/`.json`) for `image`.
    /// Errors name the file and line, and the rule.
    pub fn load(path: &Path, image: &Image, steps: u32) -> Result<Self, String> {
        let name = path.display();
        let text = crate::files::read_text_bounded(path, MAX_INPUT_BYTES, "an input schedule")
            .map_err(|e| format!("{name}: {e}"))?;
        let json = matches!(path.extension().and_then(|e| e.to_str()), Some("jsonl" | "json"));
        Self::parse(&text, json, image, steps).map_err(|e| format!("{name}:{e}"))
    }

    /// Parses schedule text; errors start with the line number.
    pub fn parse(text: &str, json: bool, image: &Image, steps: u32) -> Result<Self, String> {
        let mut events = Vec::new();
        for (k, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or_default().trim();
            if line.is_empty() || (k == 0 && !json && line.starts_with("step")) {
                continue;
            }
            let fail = |rule: String| format!("{}: {rule}", k + 1);
            let (step, kind, target, mant, exp) = if json {
                let e: JsonEvent = serde_json::from_str(line).map_err(|e| fail(e.to_string()))?;
                match (e.bias, e.spike) {
                    (Some(t), None) => (e.step, "bias".to_string(), t, e.mant, e.exp),
                    (None, Some(t)) => (e.step, "spike".to_string(), t, e.mant, e.exp),
                    _ => return Err(fail("give one of \"bias\" or \"spike\"".into())),
                }
            } else {
                let f: Vec<&str> = line.split(',').map(str::trim).collect();
                if f.len() < 3 {
                    return Err(fail("a row is step,action,target[,mant,exp]".into()));
                }
                let step = f[0].parse::<u32>().map_err(|_| fail(format!("step '{}' is not a whole number", f[0])))?;
                let int = |i: usize, what: &str| -> Result<Option<i64>, String> {
                    f.get(i)
                        .filter(|s| !s.is_empty())
                        .map(|s| s.parse::<i64>().map_err(|_| fail(format!("{what} '{s}' is not an integer"))))
                        .transpose()
                };
                (step, f[1].to_string(), f[2].to_string(), int(3, "mant")?, int(4, "exp")?)
            };
            if step == 0 || step > steps {
                return Err(fail(format!("step {step} is outside the run's steps 1..={steps}")));
            }
            let cx = resolve(image, &target).map_err(&fail)?;
            let [probe] = &cx[..] else {
                return Err(fail(format!("'{target}' names {} compartments; give one", cx.len())));
            };
            let action = match kind.as_str() {
                "bias" => {
                    let mant = mant.ok_or_else(|| fail("a bias needs mant".into()))?;
                    Action::Bias {
                        cx: probe.cx,
                        mant: BiasMant::try_from(mant).map_err(|e| fail(e.to_string()))?,
                        exp: BiasExp::try_from(exp.unwrap_or(0)).map_err(|e| fail(e.to_string()))?,
                    }
                }
                "spike" => {
                    if mant.is_some() || exp.is_some() {
                        return Err(fail("a spike takes no mant or exp".into()));
                    }
                    let axons = fan_out(image, probe.cx);
                    if axons.is_empty() {
                        return Err(fail(format!("'{target}' has no synapses: a spike from it reaches nothing")));
                    }
                    Action::Spike { axons }
                }
                other => return Err(fail(format!("action '{other}' is neither bias nor spike"))),
            };
            events.push((step, action));
        }
        events.sort_by_key(|e| e.0); // stable: same-step rows keep file order
        Ok(Inputs { events, next: 0 })
    }

    /// Number of events.
    pub fn len(&self) -> usize {
        self.events.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.events.is_empty()
    }

    /// Applies the events of the step the chip is about to run.
    pub fn apply(&mut self, chip: &mut Chip) -> Result<(), crate::AddrError> {
        let step = chip.time() + 1;
        while let Some((t, a)) = self.events.get(self.next) {
            if *t > step {
                break;
            }
            match a {
                Action::Bias { cx, mant, exp } => chip.set_bias(*cx, *mant, *exp)?,
                Action::Spike { axons } => axons.iter().try_for_each(|&a| chip.inject(a))?,
            }
            self.next += 1;
        }
        Ok(())
    }
}

/// The input axons a compartment's spikes travel to.
fn fan_out(image: &Image, cx: CxAddr) -> Vec<AxonAddr> {
    image
        .cores
        .iter()
        .filter(|c| c.addr == cx.core)
        .flat_map(|c| c.output_axons.iter().filter(|o| o.source == cx.cx).map(|o| o.target))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::networks::facilitation;
    use crate::snip::SnipRegistry;

    #[test]
    fn a_bias_row_drives_the_compartment_from_its_step() {
        let img = facilitation();
        let mut inputs = Inputs::parse("step,action,target,mant,exp\n3,bias,leaf,100,2\n", false, &img, 10).unwrap();
        let mut chip = Chip::new(&img, &SnipRegistry::builtin()).unwrap();
        let leaf = img.lookup("leaf").unwrap();
        let mut v = Vec::new();
        for _ in 0..4 {
            inputs.apply(&mut chip).unwrap();
            chip.step().unwrap();
            v.push(chip.v(leaf).unwrap());
        }
        // The stimulus at step 1 reaches u at 2; the bias of 400 adds from step 3.
        let mut plain = Chip::new(&img, &SnipRegistry::builtin()).unwrap();
        let mut w = Vec::new();
        for _ in 0..4 {
            plain.step().unwrap();
            w.push(plain.v(leaf).unwrap());
        }
        assert_eq!(v[..2], w[..2]);
        assert_ne!(v[2], w[2]);
    }

    #[test]
    fn rows_that_break_a_rule_name_their_line() {
        let img = facilitation();
        let e = Inputs::parse("1,bias,leaf,100\n2,bias,nobody,1\n", false, &img, 10).unwrap_err();
        assert!(e.starts_with("2: 'nobody' is neither") && e.contains("its names are leaf, root"), "{e}");
        let e = Inputs::parse("11,bias,leaf,1\n", false, &img, 10).unwrap_err();
        assert!(e.contains("outside the run's steps 1..=10"), "{e}");
        let e = Inputs::parse("1,bias,leaf,5000\n", false, &img, 10).unwrap_err();
        assert!(e.contains("bias_mant = 5000"), "{e}");
        let e = Inputs::parse("1,spike,root\n", false, &img, 10).unwrap_err();
        assert!(e.contains("no synapses"), "{e}");
        let e = Inputs::parse("{\"step\": 1, \"bias\": \"leaf\"}\n", true, &img, 10).unwrap_err();
        assert!(e.starts_with("1: a bias needs mant"), "{e}");
    }
}
