//! Which synapse formats a core's weights need (spec §3: 8 per core).
//!
//! Each weight has a sign and an exponent. By default a core gets one
//! format per (sign, exponent) pair in use, excitatory (0…255) or
//! inhibitory (−256…0). When that would need more than 8 formats, every
//! exponent whose weights come in both signs and are all even becomes one
//! *mixed* format (−256…254): a mixed format spends the mantissa's lowest
//! bit on the sign, so it stores even mantissas only, exactly. Odd
//! mantissas keep their signed formats.

use std::collections::BTreeMap;

use chip::image::SignMode;

use crate::discretize::ChipWeight;

/// The signs and parity of a core's weights, per exponent.
#[derive(Debug, Clone, Default)]
pub struct Kinds(BTreeMap<i8, Kind>);

#[derive(Debug, Clone, Copy, Default)]
struct Kind {
    positive: bool,
    negative: bool,
    odd: bool,
}

impl Kind {
    fn mixable(&self) -> bool {
        self.positive && self.negative && !self.odd
    }
    fn signed(&self) -> usize {
        usize::from(self.positive) + usize::from(self.negative)
    }
}

impl Kinds {
    /// Counts one more synapse weight.
    pub fn add(&mut self, w: ChipWeight) {
        let k = self.0.entry(w.exp.get()).or_default();
        if w.mant < 0 {
            k.negative = true;
        } else {
            k.positive = true;
        }
        k.odd |= w.mant % 2 != 0;
    }

    fn signed(&self) -> usize {
        self.0.values().map(Kind::signed).sum()
    }

    /// Whether the core mixes signs (it would need more than 8 signed formats).
    fn mixing(&self) -> bool {
        self.signed() > chip::spec::MAX_SYNAPSE_FORMATS
    }

    /// Formats the core needs.
    pub fn formats(&self) -> usize {
        if !self.mixing() {
            return self.signed();
        }
        self.0.values().map(|k| if k.mixable() { 1 } else { k.signed() }).sum()
    }

    /// The sign mode of weight `w`'s format on this core.
    pub fn sign_mode(&self, w: ChipWeight) -> SignMode {
        let mixed = self.mixing() && self.0.get(&w.exp.get()).is_some_and(Kind::mixable);
        match (mixed, w.mant < 0) {
            (true, _) => SignMode::Mixed,
            (false, true) => SignMode::Inhibitory,
            (false, false) => SignMode::Excitatory,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use chip::types::WeightExp;

    fn w(mant: i16, exp: i8) -> ChipWeight {
        ChipWeight { mant, exp: WeightExp::new(exp).unwrap() }
    }

    #[test]
    fn signed_formats_until_they_run_out() {
        let mut k = Kinds::default();
        for e in 0..4 {
            k.add(w(2, e));
            k.add(w(-2, e));
        }
        assert_eq!(k.formats(), 8);
        assert_eq!(k.sign_mode(w(2, 0)), SignMode::Excitatory);
        // A ninth kind: every exponent with both signs and even mantissas mixes.
        k.add(w(3, 5));
        assert_eq!(k.formats(), 5);
        assert_eq!(k.sign_mode(w(-2, 1)), SignMode::Mixed);
        assert_eq!(k.sign_mode(w(3, 5)), SignMode::Excitatory);
    }

    #[test]
    fn odd_mantissas_keep_their_signed_formats() {
        let mut k = Kinds::default();
        for e in 0..5 {
            k.add(w(4, e));
            k.add(w(-4, e));
        }
        k.add(w(-3, 0));
        assert_eq!(k.formats(), 2 + 4, "exponent 0 holds an odd mantissa and stays signed");
        assert_eq!(k.sign_mode(w(-3, 0)), SignMode::Inhibitory);
        assert_eq!(k.sign_mode(w(4, 1)), SignMode::Mixed);
    }
}
