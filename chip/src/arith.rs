//! The chip's integer primitives (spec §1, §3). Pure functions; the
//! compartment update and the compiler's discretizer both call these and
//! nothing else to round, wrap or shift.

use crate::spec::{DECAY_ONE, DECAY_SHIFT, WEIGHT_SHIFT};

/// Decay toward zero: `sign(x) · ((|x| · r) >> 12)`, computed in 64 bits (§1).
///
/// `r` is the multiplier out of 4096 (4095 − decayU for u, 4096 − decayV for v).
#[inline(always)]
pub fn decay_trunc0(x: i32, r: i32) -> i32 {
    let x = x as i64;
    let mag = (x.abs() * r as i64) >> DECAY_SHIFT;
    (if x < 0 { -mag } else { mag }) as i32
}

/// [`decay_trunc0`] in 32-bit arithmetic, for vectorized loops; equal to it
/// for every 24-bit `x` and `r` in 0..=4096. With |x| = a·4096 + b,
/// ⌊|x|·r/4096⌋ = a·r + ⌊b·r/4096⌋, and both products fit 32 bits.
#[inline(always)]
pub fn decay_trunc0_24(x: i32, r: i32) -> i32 {
    let m = x.unsigned_abs();
    let r = r as u32;
    let mag = ((m >> DECAY_SHIFT) * r + (((m & (DECAY_ONE as u32 - 1)) * r) >> DECAY_SHIFT)) as i32;
    // x's sign put back without a select (all ones when x < 0): written as
    // an `if`, LLVM multiplied both x and −x and blended, twice the work.
    let sign = x >> 31;
    (mag ^ sign).wrapping_sub(sign)
}

/// Wraps `x` to a `bits`-wide two's complement value, as the chip's adders do.
#[inline(always)]
pub fn wrap_signed(x: i32, bits: u32) -> i32 {
    let shift = 32 - bits;
    (x << shift) >> shift
}

/// True when `x` does not fit `bits` bits signed (so [`wrap_signed`] changes it).
#[inline(always)]
pub fn overflows(x: i32, bits: u32) -> bool {
    wrap_signed(x, bits) != x
}

/// Effective synaptic weight of one synapse: `wMant · 2^(6 + wgtExp)` (§3).
///
/// For negative exponents the shift is done per weight in two parts, first
/// `wMant >> −wgtExp` (arithmetic, so it floors), then `<< 6`, as
/// nengo-loihi's silicon-checked emulator does (spec §9).
#[inline]
pub fn weight_eff(mant: i16, exp: i8) -> i32 {
    let m = mant as i32;
    if exp < 0 {
        (m >> (-exp) as u32) << WEIGHT_SHIFT
    } else {
        m << (WEIGHT_SHIFT + exp as u32)
    }
}

/// Bias added to v every step: `biasMant · 2^biasExp` (§1).
#[inline]
pub fn bias_value(mant: i16, exp: u8) -> i32 {
    (mant as i32) << exp
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::{Q_BITS, U_BITS};

    #[test]
    fn decay_rounds_toward_zero() {
        // 1000 · 2048 / 4096 = 500 exactly; 1001 · 2048 / 4096 = 500.5 → 500.
        assert_eq!(decay_trunc0(1000, 2048), 500);
        assert_eq!(decay_trunc0(1001, 2048), 500);
        // Negative values round toward zero, not toward −∞.
        assert_eq!(decay_trunc0(-1001, 2048), -500);
        assert_eq!(decay_trunc0(-1, 4095), 0);
        assert_eq!(decay_trunc0(1, 4095), 0);
        // r = 4096 keeps the value; r = 0 clears it.
        assert_eq!(decay_trunc0(-8_388_608, 4096), -8_388_608);
        assert_eq!(decay_trunc0(12345, 0), 0);
    }

    #[test]
    fn decay_does_not_overflow_at_the_extremes() {
        assert_eq!(decay_trunc0(i32::MIN, 4096), i32::MIN);
        assert_eq!(decay_trunc0(i32::MAX, 4095), ((i32::MAX as i64 * 4095) >> 12) as i32);
    }

    proptest::proptest! {
        #[test]
        fn decay_32_bit_form_matches_64_bit(x in -(1i32 << 23)..(1i32 << 23), r in 0i32..=4096) {
            proptest::prop_assert_eq!(decay_trunc0_24(x, r), decay_trunc0(x, r));
        }
    }

    #[test]
    fn wrap_matches_twos_complement() {
        let top = 1 << (U_BITS - 1);
        assert_eq!(wrap_signed(top - 1, U_BITS), top - 1);
        assert_eq!(wrap_signed(top, U_BITS), -top);
        assert_eq!(wrap_signed(-top - 1, U_BITS), top - 1);
        let qtop = 1 << (Q_BITS - 1);
        assert_eq!(wrap_signed(qtop + 5, Q_BITS), -qtop + 5);
        assert!(overflows(qtop, Q_BITS));
        assert!(!overflows(-qtop, Q_BITS));
    }

    #[test]
    fn weight_exponent_shifts() {
        assert_eq!(weight_eff(1, 0), 64);
        assert_eq!(weight_eff(255, 7), 255 << 13);
        assert_eq!(weight_eff(-256, 7), -256 << 13);
        // Negative exponent: per-weight floor shift, then << 6.
        assert_eq!(weight_eff(5, -1), 2 << 6);
        assert_eq!(weight_eff(-5, -1), -3 << 6);
        assert_eq!(weight_eff(255, -8), 0);
        assert_eq!(weight_eff(-1, -8), -64);
    }

    #[test]
    fn bias_is_mantissa_times_power_of_two() {
        assert_eq!(bias_value(4095, 7), 4095 * 128);
        assert_eq!(bias_value(-3, 2), -12);
    }
}
