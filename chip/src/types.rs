//! Checked small integers of the chip's registers and the handles that
//! address compartments, cores and axons. An out-of-range value fails at
//! construction (and when an image is decoded), never inside the step.

use serde::{Deserialize, Serialize};
use std::fmt;

use crate::spec;

/// A register value outside the range the spec gives it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what} = {value} is outside the chip's range {min}..={max}")]
pub struct RangeError {
    /// The register's name.
    pub what: &'static str,
    /// The value that was refused.
    pub value: i64,
    /// Smallest allowed value.
    pub min: i64,
    /// Largest allowed value.
    pub max: i64,
}

macro_rules! checked_register {
    ($(#[$doc:meta])* $name:ident($repr:ty), $what:literal, $min:expr, $max:expr) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
        #[serde(try_from = "i64", into = "i64")]
        pub struct $name($repr);

        impl $name {
            /// Smallest value the register holds.
            pub const MIN: $repr = $min;
            /// Largest value the register holds.
            pub const MAX: $repr = $max;

            /// Checks `value` against the register's range.
            pub fn new(value: $repr) -> Result<Self, RangeError> {
                Self::try_from(value as i64)
            }

            /// The raw register value.
            #[inline(always)]
            pub fn get(self) -> $repr {
                self.0
            }
        }

        impl TryFrom<i64> for $name {
            type Error = RangeError;
            fn try_from(value: i64) -> Result<Self, RangeError> {
                if value < $min as i64 || value > $max as i64 {
                    Err(RangeError { what: $what, value, min: $min as i64, max: $max as i64 })
                } else {
                    Ok(Self(value as $repr))
                }
            }
        }

        impl From<$name> for i64 {
            fn from(x: $name) -> i64 {
                x.0 as i64
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                self.0.fmt(f)
            }
        }
    };
}

checked_register!(
    /// A 12-bit decay register, decayU or decayV (§1). The chip adds its own
    /// offset to decayU; see [`crate::spec::DECAY_U_OFFSET`].
    Decay(u16), "decay", 0, spec::DECAY_MAX
);
checked_register!(
    /// 13-bit signed bias mantissa (§1).
    BiasMant(i16), "bias_mant", -spec::BIAS_MANT_MAX, spec::BIAS_MANT_MAX
);
checked_register!(
    /// 3-bit bias exponent (§1).
    BiasExp(u8), "bias_exp", 0, spec::BIAS_EXP_MAX
);
checked_register!(
    /// 17-bit threshold mantissa; the threshold is vthMant · 2^6 (§1).
    VthMant(u32), "vth_mant", 0, spec::VTH_MANT_MAX
);
checked_register!(
    /// Refractory delay in steps (§1).
    RefractDelay(u8), "refract_delay", spec::REFRACT_MIN, spec::REFRACT_MAX
);
checked_register!(
    /// Weight exponent of a synapse format (§3).
    WeightExp(i8), "weight_exp", spec::WEIGHT_EXP_MIN, spec::WEIGHT_EXP_MAX
);
checked_register!(
    /// Synaptic delay in steps; 0 means the spike reaches u on the next step (§3).
    Delay(u8), "delay", 0, spec::DELAY_MAX
);
checked_register!(
    /// posVmLimit: vmax = 2^(9 + 2·posVmLimit) − 1 (§1).
    PosVmLimit(u8), "pos_vm_limit", 0, spec::POS_VM_LIMIT_MAX
);
checked_register!(
    /// negVmLimit: vmin = −2^negVmLimit + 1 (§1).
    NegVmLimit(u8), "neg_vm_limit", 0, spec::NEG_VM_LIMIT_MAX
);

impl PosVmLimit {
    /// The largest voltage this limit allows.
    pub fn vmax(self) -> i32 {
        (1i32 << (spec::VMAX_BASE_EXP + 2 * self.0 as u32)) - 1
    }
}

impl NegVmLimit {
    /// The smallest voltage this limit allows.
    pub fn vmin(self) -> i32 {
        -(1i32 << self.0) + 1
    }
}

/// A core on the board: chip index and the core's index within the chip.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct CoreAddr {
    /// Chip index on the board.
    pub chip: u16,
    /// Core index within the chip, 0..128.
    pub core: u8,
}

impl CoreAddr {
    /// Builds an address; the image loader checks it against the board.
    pub const fn new(chip: u16, core: u8) -> Self {
        Self { chip, core }
    }
}

impl fmt::Display for CoreAddr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "chip {} core {}", self.chip, self.core)
    }
}

/// A compartment on the board.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct CxAddr {
    /// The core that holds it.
    pub core: CoreAddr,
    /// Its index within the core.
    pub cx: u16,
}

impl CxAddr {
    /// Builds an address; the image loader checks it against the board.
    pub const fn new(chip: u16, core: u8, cx: u16) -> Self {
        Self { core: CoreAddr::new(chip, core), cx }
    }
}

impl CxAddr {
    /// Packs the address into one 32-bit channel word: chip (10 bits) << 17 |
    /// core (7 bits) << 10 | cx (10 bits). Channel messages carry this.
    pub fn to_word(self) -> u32 {
        (self.core.chip as u32) << 17 | (self.core.core as u32) << 10 | self.cx as u32
    }

    /// Unpacks [`CxAddr::to_word`]; `None` if the word has bits outside the layout.
    pub fn from_word(w: u32) -> Option<Self> {
        if w >> 27 != 0 {
            return None;
        }
        Some(Self::new((w >> 17) as u16, ((w >> 10) & 0x7f) as u8, (w & 0x3ff) as u16))
    }
}

impl fmt::Display for CxAddr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} cx {}", self.core, self.cx)
    }
}

/// An input axon of one core (the head of a synapse list).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct AxonAddr {
    /// The core whose input-axon table holds it.
    pub core: CoreAddr,
    /// Its index in that table.
    pub axon: u16,
}

impl fmt::Display for AxonAddr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} axon {}", self.core, self.axon)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn registers_refuse_out_of_range_values() {
        assert!(Decay::new(4095).is_ok());
        let e = Decay::new(4096).unwrap_err();
        assert_eq!(e.to_string(), "decay = 4096 is outside the chip's range 0..=4095");
        assert!(BiasMant::new(-4096).is_err());
        assert!(BiasExp::new(8).is_err());
        assert!(VthMant::new(131_072).is_err());
        assert!(RefractDelay::new(0).is_err());
        assert!(WeightExp::new(-9).is_err());
        assert!(Delay::new(63).is_err());
    }

    #[test]
    fn cx_words_round_trip() {
        let a = CxAddr::new(767, 127, 1023);
        assert_eq!(CxAddr::from_word(a.to_word()), Some(a));
        assert_eq!(CxAddr::from_word(1 << 27), None);
    }

    #[test]
    fn voltage_limits_follow_the_spec() {
        assert_eq!(PosVmLimit::new(0).unwrap().vmax(), 511);
        assert_eq!(PosVmLimit::new(7).unwrap().vmax(), (1 << 23) - 1);
        assert_eq!(NegVmLimit::new(23).unwrap().vmin(), -(1 << 23) + 1);
        assert_eq!(NegVmLimit::new(0).unwrap().vmin(), 0);
    }

    #[test]
    fn registers_decode_through_serde_with_the_check() {
        let ok: Decay = serde_json::from_str("12").unwrap();
        assert_eq!(ok.get(), 12);
        let bad = serde_json::from_str::<Decay>("5000").unwrap_err();
        assert!(bad.to_string().contains("outside the chip's range"), "{bad}");
    }
}
