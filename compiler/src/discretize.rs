//! Float → chip integers: the only place the compiler rounds. Physical
//! parameters become the registers of spec §1/§3; each conversion's
//! relative error is reported where it exceeds 1 %.
//!
//! Voltages, thresholds, biases and weights share one scale `S` (integer
//! units per voltage unit): v_int = v · S. Unless the netlist fixes it,
//! S is the largest power of two that leaves headroom in every register:
//! the largest threshold at most 2^19 (1/16 of v's 24-bit range), the largest
//! weight at most 2^17 (16 coincident spikes fit q0's 22 bits), the largest
//! bias within 4095 · 2^7.

use serde::Serialize;

use crate::error::{Loc, NetlistError};
use crate::netlist::{Dynamics, FloatDynamics, IntDynamics, Network, SmallWeights, Synapse, Weight, Wiring};
use chip::spec;
use chip::types::{BiasExp, BiasMant, Decay, RefractDelay, VthMant, WeightExp};

/// One conversion whose error exceeds 1 %.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Deviation {
    /// The element, e.g. `population 'e'`.
    pub element: String,
    /// The parameter.
    pub parameter: &'static str,
    /// What the netlist asked for.
    pub requested: f64,
    /// What the chip will do.
    pub achieved: f64,
    /// |achieved − requested| / |requested|.
    pub relative_error: f64,
}

/// Everything discretization decided and where it deviates.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Report {
    /// Integer units per voltage unit.
    pub scale: f64,
    /// Conversions off by more than 1 %.
    pub deviations: Vec<Deviation>,
}

/// A population's chip registers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChipDynamics {
    /// decayU.
    pub decay_u: Decay,
    /// decayV.
    pub decay_v: Decay,
    /// vthMant.
    pub vth_mant: VthMant,
    /// biasMant.
    pub bias_mant: BiasMant,
    /// biasExp.
    pub bias_exp: BiasExp,
    /// refractDelay.
    pub refract_delay: RefractDelay,
}

/// A connection's chip weight.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChipWeight {
    /// wMant (8-bit magnitude, signed).
    pub mant: i16,
    /// wgtExp.
    pub exp: WeightExp,
}

/// The threshold, weight and bias limits that fix the automatic scale.
const THRESHOLD_HEADROOM: f64 = (1u32 << 19) as f64;
const WEIGHT_HEADROOM: f64 = (1u32 << 17) as f64;
const ONE_PERCENT: f64 = 0.01;

/// Chooses the scale: the netlist's, or the largest power of two that fits.
pub fn choose_scale(net: &Network) -> f64 {
    if let Some(s) = net.scale {
        return s;
    }
    let mut max_thr = 0f64;
    let mut max_bias = 0f64;
    for p in &net.populations {
        if let Dynamics::Float(f) = &p.dynamics {
            max_thr = max_thr.max(f.threshold);
            max_bias = max_bias.max(f.bias.abs());
        }
    }
    let float = |w: &Weight| if let Weight::Float(w) = w { w.abs() } else { 0.0 };
    let max_w = net
        .connections
        .iter()
        .map(|c| match &c.wiring {
            Wiring::OneToOne(w) | Wiring::AllToAll(w) => float(w),
            Wiring::Explicit(list) => list.iter().map(|s| float(&s.weight)).fold(0f64, f64::max),
        })
        .fold(0f64, f64::max);
    let bias_max = (spec::BIAS_MANT_MAX as f64) * f64::from(1u32 << spec::BIAS_EXP_MAX);
    let mut s = 1f64;
    for _ in 0..40 {
        let next = s * 2.0;
        if max_thr * next > THRESHOLD_HEADROOM || max_w * next > WEIGHT_HEADROOM || max_bias * next > bias_max {
            break;
        }
        s = next;
    }
    s
}

fn deviation(report: &mut Report, element: &str, parameter: &'static str, requested: f64, achieved: f64) {
    let err = if requested == 0.0 { achieved.abs() } else { ((achieved - requested) / requested).abs() };
    if err > ONE_PERCENT {
        report.deviations.push(Deviation {
            element: element.into(),
            parameter,
            requested,
            achieved,
            relative_error: err,
        });
    }
}

/// The current-decay register whose multiplier (4095 − decay_u)/4096 is nearest `d`.
pub fn decay_u_register(d: f64) -> u16 {
    let r = (d * spec::DECAY_ONE as f64).round() as i64;
    (spec::DECAY_ONE - spec::DECAY_U_OFFSET - r).clamp(0, spec::DECAY_MAX as i64) as u16
}

/// The voltage-decay register whose multiplier (4096 − decay_v)/4096 is nearest `d`.
pub fn decay_v_register(d: f64) -> u16 {
    let r = (d * spec::DECAY_ONE as f64).round() as i64;
    (spec::DECAY_ONE - spec::DECAY_V_OFFSET - r).clamp(0, spec::DECAY_MAX as i64) as u16
}

/// The multiplier a current-decay register gives.
pub fn u_multiplier(decay_u: u16) -> f64 {
    (spec::DECAY_ONE - spec::DECAY_U_OFFSET - decay_u as i64) as f64 / spec::DECAY_ONE as f64
}

/// The multiplier a voltage-decay register gives.
pub fn v_multiplier(decay_v: u16) -> f64 {
    (spec::DECAY_ONE - spec::DECAY_V_OFFSET - decay_v as i64) as f64 / spec::DECAY_ONE as f64
}

/// Mantissa and exponent for an integer bias: the smallest exponent that fits.
pub fn bias_mant_exp(b: f64) -> Option<(i16, u8)> {
    (0..=spec::BIAS_EXP_MAX).find_map(|e| {
        let m = (b / f64::from(1u32 << e)).round();
        (m.abs() <= spec::BIAS_MANT_MAX as f64).then_some((m as i16, e))
    })
}

/// Mantissa and exponent for an integer weight: the smallest exponent ≥ 0
/// whose mantissa fits 8 bits (negative exponents only lose bits, spec §3).
pub fn weight_mant_exp(w: f64) -> Option<(i16, i8)> {
    let (lo, hi) = (-256.0, 255.0);
    (0..=spec::WEIGHT_EXP_MAX).find_map(|e| {
        let m = (w / f64::from(1u32 << (spec::WEIGHT_SHIFT + e as u32))).round();
        (lo..=hi).contains(&m).then_some((m as i16, e))
    })
}

fn range_err(loc: &Loc, element: &str, e: chip::types::RangeError) -> NetlistError {
    NetlistError::new(loc, element, e.to_string())
}

/// Converts a population's dynamics, recording deviations.
pub fn dynamics(
    d: &Dynamics,
    scale: f64,
    element: &str,
    loc: &Loc,
    report: &mut Report,
) -> Result<ChipDynamics, NetlistError> {
    match d {
        Dynamics::Int(i) => int_dynamics(i, element, loc),
        Dynamics::Float(f) => float_dynamics(f, scale, element, loc, report),
    }
}

fn int_dynamics(i: &IntDynamics, element: &str, loc: &Loc) -> Result<ChipDynamics, NetlistError> {
    let r = |e| range_err(loc, element, e);
    Ok(ChipDynamics {
        decay_u: Decay::try_from(i.decay_u).map_err(r)?,
        decay_v: Decay::try_from(i.decay_v).map_err(r)?,
        vth_mant: VthMant::try_from(i.vth_mant).map_err(r)?,
        bias_mant: BiasMant::try_from(i.bias_mant).map_err(r)?,
        bias_exp: BiasExp::try_from(i.bias_exp).map_err(r)?,
        refract_delay: RefractDelay::try_from(i.refract_delay).map_err(r)?,
    })
}

fn float_dynamics(
    f: &FloatDynamics,
    scale: f64,
    element: &str,
    loc: &Loc,
    report: &mut Report,
) -> Result<ChipDynamics, NetlistError> {
    let r = |e| range_err(loc, element, e);
    let du = decay_u_register(f.d_u);
    deviation(report, element, "d_u", f.d_u, u_multiplier(du));
    let dv = decay_v_register(f.d_v);
    deviation(report, element, "d_v", f.d_v, v_multiplier(dv));
    let vth_int = f.threshold * scale / f64::from(1u32 << spec::VTH_SHIFT);
    let vth = vth_int.round();
    if vth > spec::VTH_MANT_MAX as f64 {
        return Err(NetlistError::new(
            loc,
            element,
            format!(
                "threshold {} needs vth_mant {vth} at scale {scale}; the chip's limit is {}",
                f.threshold,
                spec::VTH_MANT_MAX
            ),
        ));
    }
    deviation(report, element, "threshold", f.threshold, vth * f64::from(1u32 << spec::VTH_SHIFT) / scale);
    let (bm, be) = bias_mant_exp(f.bias * scale).ok_or_else(|| {
        NetlistError::new(loc, element, format!("bias {} does not fit 4095 · 2^7 at scale {scale}", f.bias))
    })?;
    deviation(report, element, "bias", f.bias, f64::from(bm) * f64::from(1u32 << be) / scale);
    // Held for k steps after the spike step: refractDelay = k + 1 (spec §1).
    let refract = f.refractory_steps.round() + 1.0;
    if refract > spec::REFRACT_MAX as f64 {
        return Err(NetlistError::new(
            loc,
            element,
            format!("refractory period of {} steps exceeds the chip's {}", f.refractory_steps, spec::REFRACT_MAX - 1),
        ));
    }
    deviation(report, element, "refractory", f.refractory_steps, refract - 1.0);
    Ok(ChipDynamics {
        decay_u: Decay::new(du).map_err(r)?,
        decay_v: Decay::new(dv).map_err(r)?,
        vth_mant: VthMant::new(vth as u32).map_err(r)?,
        bias_mant: BiasMant::new(bm).map_err(r)?,
        bias_exp: BiasExp::new(be).map_err(r)?,
        refract_delay: RefractDelay::new(refract as u8).map_err(r)?,
    })
}

/// Converts a connection's weight, recording deviations.
pub fn weight(
    w: &Weight,
    scale: f64,
    element: &str,
    loc: &Loc,
    report: &mut Report,
) -> Result<ChipWeight, NetlistError> {
    match *w {
        Weight::Int { mant, exp } => {
            let exp = WeightExp::try_from(exp).map_err(|e| range_err(loc, element, e))?;
            if !(-256..=255).contains(&mant) {
                return Err(NetlistError::new(loc, element, format!("weight_mant {mant} is outside −256..=255")));
            }
            Ok(ChipWeight { mant: mant as i16, exp })
        }
        Weight::Float(wf) => {
            let w_int = wf * scale;
            let (mant, exp) = weight_mant_exp(w_int).ok_or_else(|| {
                NetlistError::new(loc, element, format!("weight {wf} does not fit 255 · 2^13 at scale {scale}"))
            })?;
            if mant == 0 && wf != 0.0 {
                return Err(NetlistError::new(
                    loc,
                    element,
                    format!(
                        "weight {wf} rounds to 0 at scale {scale}; the smallest nonzero weight is {}",
                        64.0 / scale
                    ),
                ));
            }
            let achieved = chip::arith::weight_eff(mant, exp) as f64 / scale;
            deviation(report, element, "weight", wf, achieved);
            Ok(ChipWeight { mant, exp: WeightExp::new(exp).map_err(|e| range_err(loc, element, e))? })
        }
    }
}

/// Converts the weights of an explicit connection. A synapse that cannot
/// be stored is an error naming it, unless `small` is `Drop` and its weight
/// rounds to 0: then it is left out (`None`) and the dropped synapses are
/// reported as one deviation. Of those off by more than 1 %, the worst is
/// reported, with how many there are.
pub fn synapse_weights(
    list: &[Synapse],
    scale: f64,
    element: &str,
    loc: &Loc,
    small: SmallWeights,
    report: &mut Report,
) -> Result<Vec<Option<ChipWeight>>, NetlistError> {
    let mut scratch = Report::default();
    let mut worst: Option<(usize, Deviation)> = None;
    let mut off = 0usize;
    let mut dropped: (usize, f64) = (0, 0.0);
    let mut out = Vec::with_capacity(list.len());
    for (k, s) in list.iter().enumerate() {
        let name = || format!("{element}, synapse {} ({} → {})", k + 1, s.pre, s.post);
        if let (SmallWeights::Drop, Weight::Float(w)) = (small, s.weight) {
            if weight_mant_exp(w * scale).is_some_and(|(m, _)| m == 0) {
                dropped = (dropped.0 + 1, dropped.1.max(w.abs()));
                out.push(None);
                continue;
            }
        }
        out.push(Some(weight(&s.weight, scale, &name(), loc, &mut scratch)?));
        if let Some(d) = scratch.deviations.pop() {
            off += 1;
            if worst.as_ref().is_none_or(|(_, w)| d.relative_error > w.relative_error) {
                worst = Some((k, d));
            }
        }
    }
    if let Some((_, mut d)) = worst {
        if off > 1 {
            d.element = format!("{} (the worst of {off} synapses off by more than 1 %)", d.element);
        }
        report.deviations.push(d);
    }
    if dropped.0 > 0 {
        report.deviations.push(Deviation {
            element: format!("{element} ({} of {} synapses dropped: their weights round to 0)", dropped.0, list.len()),
            parameter: "largest dropped weight",
            requested: dropped.1,
            achieved: 0.0,
            relative_error: 1.0,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn small_weights_are_refused_or_dropped_and_counted() {
        let syn = |pre, w| Synapse { pre, post: 0, weight: Weight::Float(w), delay: 0 };
        let list = [syn(0, 1.0), syn(1, 1e-6), syn(2, -2e-6)];
        let loc = Loc { file: "f.toml".into(), line: 3, column: 1 };
        let mut r = Report::default();
        let e = synapse_weights(&list, 64.0, "c", &loc, SmallWeights::Error, &mut r).unwrap_err();
        assert!(e.element.contains("synapse 2 (1 → 0)") && e.rule.contains("rounds to 0"), "{e}");
        let w = synapse_weights(&list, 64.0, "c", &loc, SmallWeights::Drop, &mut r).unwrap();
        assert_eq!(w.iter().map(Option::is_some).collect::<Vec<_>>(), [true, false, false]);
        let d = r.deviations.last().expect("the dropped synapses are reported");
        assert!(d.element.contains("2 of 3 synapses dropped"), "{}", d.element);
        assert_eq!((d.requested, d.achieved), (2e-6, 0.0));
    }

    #[test]
    fn decays_map_to_registers() {
        assert_eq!(decay_u_register(0.0), 4095); // u cleared every step
        assert_eq!(decay_u_register(1.0), 0); // the closest the chip gets: ×4095/4096
        assert_eq!(decay_v_register(1.0), 0); // a perfect integrator
        assert_eq!(decay_v_register(0.5), 2048);
        assert_eq!(decay_u_register(0.75), 1023);
        assert!((u_multiplier(1023) - 0.75).abs() < 1e-12);
    }

    #[test]
    fn weights_use_the_smallest_exponent() {
        assert_eq!(weight_mant_exp(64.0), Some((1, 0)));
        assert_eq!(weight_mant_exp(255.0 * 64.0), Some((255, 0)));
        assert_eq!(weight_mant_exp(256.0 * 64.0), Some((128, 1)));
        assert_eq!(weight_mant_exp(-256.0 * 64.0), Some((-256, 0)));
        assert_eq!(weight_mant_exp(255.0 * 8192.0 * 2.0), None);
        assert_eq!(bias_mant_exp(4095.0), Some((4095, 0)));
        assert_eq!(bias_mant_exp(-8190.0), Some((-4095, 1)));
    }

    proptest! {
        /// Weights round-trip within half a mantissa step: ≤ 1/2 · 2^(6+e),
        /// so relative error ≤ 1/255 once the mantissa is at least 128.
        #[test]
        fn weight_round_trip(w in -2_000_000.0f64..2_000_000.0) {
            let (m, e) = weight_mant_exp(w).unwrap();
            let back = chip::arith::weight_eff(m, e) as f64;
            prop_assert!((back - w).abs() <= f64::from(1u32 << (6 + e as u32)) / 2.0 + 1e-9);
            if w.abs() >= 128.0 * 64.0 {
                prop_assert!((back - w).abs() / w.abs() <= 1.0 / 255.0 + 1e-12);
            }
        }

        /// Decays round-trip within half a register step (1/8192) over the
        /// multipliers the chip has: v from 1/4096 (decay_v ≤ 4095) to 1, u
        /// from 0 to 4095/4096 (the chip adds 1 to decay_u).
        #[test]
        fn decay_round_trip(d in 0.0f64..1.0) {
            if d >= 1.0 / 4096.0 {
                prop_assert!((v_multiplier(decay_v_register(d)) - d).abs() <= 0.5 / 4096.0 + 1e-12);
            } else {
                prop_assert_eq!(decay_v_register(d), 4095, "the strongest voltage decay the chip has");
            }
            if d <= 4095.0 / 4096.0 {
                prop_assert!((u_multiplier(decay_u_register(d)) - d).abs() <= 0.5 / 4096.0 + 1e-12);
            }
        }

        /// Biases round-trip within half a step of their exponent.
        #[test]
        fn bias_round_trip(b in -524_160.0f64..524_160.0) {
            let (m, e) = bias_mant_exp(b).unwrap();
            prop_assert!((f64::from(m) * f64::from(1u32 << e) - b).abs() <= f64::from(1u32 << e) / 2.0);
        }
    }
}
