//! Every width, limit and offset of the Loihi v1 neurocore that the emulator
//! relies on, as named constants. Section numbers refer to
//! `shared/spec/loihi.md`. No other file spells these numbers out.

// ---- §1 compartment state ------------------------------------------------

/// Bits of the synaptic current `u`, sign included (24-bit two's complement, §1).
pub const U_BITS: u32 = 24;
/// Bits of the voltage `v`, sign included (24-bit, clipped not wrapped, §1).
pub const V_BITS: u32 = 24;
/// Bits of the per-step dendritic input `q0`, sign included: wraps to [−2^21, 2^21) (§1).
pub const Q_BITS: u32 = 22;
/// Fraction bits of the decay multiplier: decays are out of 4096 (§1).
pub const DECAY_SHIFT: u32 = 12;
/// 2^DECAY_SHIFT, the decay denominator.
pub const DECAY_ONE: i64 = 1 << DECAY_SHIFT;
/// Largest decay register value (12-bit, §1).
pub const DECAY_MAX: u16 = 4095;
/// The chip adds one to the current-decay register (`ds_offset = 1`, §1), so
/// the current multiplier is 4096 − (decayU + 1).
pub const DECAY_U_OFFSET: i64 = 1;
/// The voltage decay register is used as is (`dm_offset = 0`, §1).
pub const DECAY_V_OFFSET: i64 = 0;

/// Largest bias mantissa magnitude: 13-bit signed (§1).
pub const BIAS_MANT_MAX: i16 = 4095;
/// Largest bias exponent: 3 bits (§1).
pub const BIAS_EXP_MAX: u8 = 7;
/// Largest threshold mantissa: 17 bits (§1).
pub const VTH_MANT_MAX: u32 = 131_071;
/// The threshold exponent is fixed: v must exceed vthMant · 2^6 (§1).
pub const VTH_SHIFT: u32 = 6;

/// Smallest refractory delay in steps (§1, brian2_loihi range check).
pub const REFRACT_MIN: u8 = 1;
/// Largest refractory delay in steps (§1).
pub const REFRACT_MAX: u8 = 64;

/// vmax = 2^(VMAX_BASE_EXP + 2·posVmLimit) − 1 (§1).
pub const VMAX_BASE_EXP: u32 = 9;
/// posVmLimit is 3 bits (§1).
pub const POS_VM_LIMIT_MAX: u8 = 7;
/// vmin = −2^negVmLimit + 1; the practical range of negVmLimit is 0..=23 (§1).
pub const NEG_VM_LIMIT_MAX: u8 = 23;

// ---- §3 synapses ---------------------------------------------------------

/// Effective weight = wMant · 2^(WEIGHT_SHIFT + wgtExp) (§3).
pub const WEIGHT_SHIFT: u32 = 6;
/// Smallest weight exponent (§3).
pub const WEIGHT_EXP_MIN: i8 = -8;
/// Largest weight exponent (§3).
pub const WEIGHT_EXP_MAX: i8 = 7;
/// Bits of stored weight magnitude (§3).
pub const WEIGHT_MANT_BITS: u8 = 8;
/// Weight precisions the wgtBits field can select: {0..7} → {0,1,2,3,4,5,6,8} (§3).
pub const WEIGHT_BITS_ALLOWED: [u8; 7] = [1, 2, 3, 4, 5, 6, 8];
/// Largest delay field width in a synapse (§3, learning-engine word widths).
pub const DELAY_BITS_MAX: u8 = 6;
/// Largest programmable synaptic delay in steps (§3).
pub const DELAY_MAX: u8 = 62;
/// Delay slots (dendritic accumulators) the core may be configured with (§3).
pub const DELAY_SLOTS_ALLOWED: [u16; 4] = [8, 16, 32, 64];
/// The highest usable delay is slots − 2 (§3, "max delay = numDendriticAccumulators − 2").
pub const DELAY_SLOTS_RESERVED: u16 = 2;
/// Accumulator memory per core, in compartment-slots: 1,024 compartments × 8
/// slots. More slots are possible only with fewer compartments (§3: "up to 62
/// are possible when fewer compartments are mapped"). **Assumption**: the
/// trade is linear, n_cx · slots ≤ this.
pub const DELAY_ACCUMULATORS: u32 = 1024 * 8;
/// Index widths a sparse synapse list can use (§3, compression mode 0).
pub const SPARSE_INDEX_BITS_ALLOWED: [u8; 7] = [6, 7, 8, 9, 10, 11, 12];
/// Bits of a synapse-list segment header: 4 (synapse index) + 6 (numSynapses) (§3).
pub const SEGMENT_HEADER_BITS: u32 = 4 + 6;
/// Synapses one segment can hold (6-bit count, §3).
pub const SEGMENT_MAX_SYNAPSES: usize = 64;
/// Width of one synapse-memory word (§3).
pub const SYNAPSE_WORD_BITS: u32 = 64;

// ---- §3 per-core limits ----------------------------------------------------

/// Compartments per core (N_cx, §3).
pub const MAX_COMPARTMENTS: usize = 1024;
/// Input axons (distribution lists) per core (N_axin, §3).
pub const MAX_INPUT_AXONS: usize = 4096;
/// Output fan-out edges per core (N_axout, §3).
pub const MAX_OUTPUT_AXONS: usize = 4096;
/// Synapse memory per core in 64-bit words: 128 KB (§3).
pub const SYNAPSE_MEMORY_WORDS: u32 = 16_384;
/// Compartment profiles per core (§3).
pub const MAX_CX_PROFILES: usize = 32;
/// Threshold profiles per core (§3).
pub const MAX_VTH_PROFILES: usize = 8;
/// Synapse formats per core (§3).
pub const MAX_SYNAPSE_FORMATS: usize = 8;
/// Depth of the dendritic stack that carries child values to parents (§2).
/// **Assumption**: the spec gives no depth; 16 covers every tree in public code.
pub const STACK_DEPTH: usize = 16;

// ---- §4 mesh --------------------------------------------------------------

/// Neurocores per chip (§0).
pub const CORES_PER_CHIP: usize = 128;
/// Cores per tile (§4).
pub const CORES_PER_TILE: usize = 4;
/// Tiles along the east–west axis of a chip (8×4 tile grid, §4).
pub const TILES_X: usize = 8;
/// Tiles along the north–south axis of a chip (§4).
pub const TILES_Y: usize = 4;
/// Chips on the largest board (Pohoiki Springs, §3).
pub const MAX_CHIPS: usize = 768;
/// Chips along the east–west axis of a board's chip grid. **Assumption**: boards
/// are laid out as rows of 8 chips (a Nahuku board is 8 or 32 chips).
pub const BOARD_CHIPS_X: usize = 8;

// ---- §5 SNIPs and channels ------------------------------------------------

/// A channel message is a whole number of 32-bit words (§5: size a multiple of 4 B).
pub const CHANNEL_WORD_BYTES: usize = 4;
/// Message size nengo-loihi uses: 64 × int32 (§5).
pub const CHANNEL_MAX_WORDS: usize = 64;
/// Messages a channel buffers before a write is refused (nengo's slack, §5).
pub const CHANNEL_SLACK: usize = 16;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chip_geometry_is_consistent() {
        assert_eq!(TILES_X * TILES_Y * CORES_PER_TILE, CORES_PER_CHIP);
        assert_eq!(MAX_COMPARTMENTS * CORES_PER_CHIP, 131_072);
    }

    #[test]
    fn widths_match_the_spec_ranges() {
        assert_eq!(1i64 << (Q_BITS - 1), 2_097_152); // ±2^21
        assert_eq!(1i64 << (U_BITS - 1), 8_388_608); // ±2^23
        assert_eq!(DECAY_ONE, 4096);
        assert_eq!((1u32 << 17) - 1, VTH_MANT_MAX);
        assert_eq!((DELAY_SLOTS_ALLOWED[3] - DELAY_SLOTS_RESERVED) as u8, DELAY_MAX);
        assert_eq!((SYNAPSE_MEMORY_WORDS * SYNAPSE_WORD_BITS) / 8, 128 * 1024, "128 KB of synapse memory");
    }
}
