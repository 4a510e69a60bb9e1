//! The paper's floating-point controller (`snn-cpu`), Eq. 1–5, read as
//! shared/paper/NOTES.md decides:
//!
//! - LIF (Eq. 1–2): u(t) = u(t−1)·d_u + Σ w s(t−1) + I; v(t) = v(t−1)·d_v + u(t)
//!   while v(t−1) < V_th; a neuron whose v(t−1) reached V_th spikes at t and
//!   is reset to 0.
//! - Current converters: ePPC⁻ receives a current ∝ max(0, θ_d − θ), ePPC⁺
//!   ∝ max(0, θ − θ_d); dPPC⁺ ∝ max(0, dθ/dt), dPPC⁻ ∝ max(0, −dθ/dt). The
//!   rectification is what a converter's firing rate does; without it the
//!   silent side of a pair integrates a negative voltage through a long
//!   movement and, with its 1 s leak, cannot correct an overshoot for
//!   seconds after the error changes sign.
//! - Facilitation (Eq. 3): f(t) = min(1, f(t−1)·d_fac + U_fac·s_ePPC(t−1)),
//!   d_fac = exp(−1 ms / 500 ms), U_fac = 0.005.
//! - Presynaptic inhibition (Eq. 4): p(t) = p(t−1)·d_PSI + U_PSI·s_PSI(t−1),
//!   g(t) = max(0, g_max − p(t)), d_PSI = exp(−1 ms / 50 ms), U_PSI = 0.005;
//!   the PSI neuron is driven by both ePPCs.
//! - Eq. 5: the ePPC → motor weight is W·f·g.
//!
//! Ours, not the paper's, and off unless `w_fine` is set: a fine motor unit
//! a side, as on the chip (compiler/netlists/one_joint.toml). Facilitation
//! needs a sustained ePPC rate to drive E or F, so without them the joint
//! stops where the error is too small to sustain it, several angle steps
//! short; a fine unit turns each ePPC spike into one angle step, at most one
//! every `fine_refractory_ms`, and E or F silences its own.
//!
//! Also ours, and off unless `w_large` is set: a large motor unit a side (a
//! size principle). It hears the ePPC without facilitation or inhibition,
//! and its leak keeps it silent until the ePPC fires near its top rate, so
//! it joins in only on large errors; each of its spikes moves the joint
//! `large_unit_steps` angle steps. E's top rate caps the joint's speed, and
//! with a GO signal that speed is what a bell over a large movement needs.

use serde::Serialize;

/// A leaky integrate-and-fire neuron of Eq. 1–2.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Lif {
    u: f64,
    v: f64,
    d_u: f64,
    d_v: f64,
    v_th: f64,
}

impl Lif {
    fn new(d_u: f64, d_v: f64, v_th: f64) -> Self {
        Lif { u: 0.0, v: 0.0, d_u, d_v, v_th }
    }

    /// One step with input `input` (synaptic plus external); returns the spike.
    fn step(&mut self, input: f64) -> bool {
        self.u = self.u * self.d_u + input;
        if self.v >= self.v_th {
            self.v = 0.0;
            true
        } else {
            self.v = self.v * self.d_v + self.u;
            false
        }
    }
}

/// A fine motor unit: a [`Lif`] whose voltage is held at 0 for `wait`
/// steps after each spike (its current still integrates, as on the chip).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Fine {
    lif: Lif,
    wait: u32,
}

impl Fine {
    fn step(&mut self, input: f64, refractory: u32) -> bool {
        if self.wait > 0 {
            self.wait -= 1;
            self.lif.u = self.lif.u * self.lif.d_u + input;
            self.lif.v = 0.0;
            return false;
        }
        let spiked = self.lif.step(input);
        if spiked {
            self.wait = refractory;
        }
        spiked
    }
}

/// Which adaptation mechanisms are switched off (the paper's ablations).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Ablation {
    /// Presynaptic inhibition off: g = 1.
    pub psi: bool,
    /// Facilitation off: f = 1.
    pub facilitation: bool,
}

/// The network's parameters (tuned per arm in `host/controllers.toml`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CpuParams {
    /// Current into an ePPC per radian of error.
    pub error_gain: f64,
    /// Current into a dPPC per rad/s.
    pub velocity_gain: f64,
    /// W: ePPC → motor weight before facilitation and inhibition.
    pub w_motor: f64,
    /// dPPC → motor weight.
    pub w_brake: f64,
    /// ePPC → PSI weight.
    pub w_psi: f64,
    /// Leading → subordinate motor weight (negative: the figure's inhibition).
    pub w_coupling: f64,
    /// Facilitation time constant τ_fac, ms (d_fac = exp(−1 ms / τ_fac)).
    pub tau_fac_ms: f64,
    /// Facilitation increment per ePPC spike.
    pub u_fac: f64,
    /// Presynaptic-inhibition time constant, ms (d_PSI = exp(−1 ms / τ)).
    pub tau_psi_ms: f64,
    /// Presynaptic-inhibition increment per PSI spike.
    pub u_psi: f64,
    /// g_max.
    pub g_max: f64,
    /// ePPC → fine motor unit weight (ours; 0: no fine units).
    #[serde(default)]
    pub w_fine: f64,
    /// The fine units' refractory period, ms.
    #[serde(default = "fine_refractory_ms")]
    pub fine_refractory_ms: f64,
    /// Errors within this many radians of the target drive no ePPC (ours;
    /// 0: none). Half an angle step is where one more step would leave the
    /// joint further from the target than it is.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub error_deadband_rad: f64,
    /// ePPC → large motor unit weight (ours; 0: no large units).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub w_large: f64,
    /// Angle steps one spike of a large unit moves its joint.
    #[serde(default = "large_unit_steps")]
    pub large_unit_steps: u32,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

fn fine_refractory_ms() -> f64 {
    50.0
}

fn large_unit_steps() -> u32 {
    3
}

/// E or F → its own fine unit: while the facilitated path moves the joint,
/// a fine step in the same millisecond would double the step.
const FINE_INHIBITION: f64 = -0.5;

impl CpuParams {
    /// The paper's values where it gives them (τ_fac 500 ms, U_fac 0.005,
    /// τ_PSI 50 ms, U_PSI 0.005, g_max 1), with untuned weights and gains.
    pub fn paper() -> Self {
        CpuParams {
            error_gain: 0.5,
            velocity_gain: 0.2,
            w_motor: 6.0,
            w_brake: 0.4,
            w_psi: 1.0,
            w_coupling: -0.3,
            tau_fac_ms: 500.0,
            u_fac: 0.005,
            tau_psi_ms: 50.0,
            u_psi: 0.005,
            g_max: 1.0,
            w_fine: 0.0,
            fine_refractory_ms: fine_refractory_ms(),
            error_deadband_rad: 0.0,
            w_large: 0.0,
            large_unit_steps: large_unit_steps(),
        }
    }
}

/// One joint's network: ePPC±, dPPC±, E, F, PSI and the adaptation state.
#[derive(Debug, Clone)]
struct Joint {
    eppc_pos: Lif,
    eppc_neg: Lif,
    dppc_pos: Lif,
    dppc_neg: Lif,
    e: Lif,
    f: Lif,
    psi: Lif,
    /// The fine units of E and F.
    fine: [Fine; 2],
    /// The large units of E and F.
    large: [Lif; 2],
    /// Facilitation of ePPC⁻ → E and of ePPC⁺ → F.
    fac: [f64; 2],
    /// Accumulated presynaptic inhibition.
    p: f64,
    /// Last step's spikes: ePPC⁺, ePPC⁻, dPPC⁺, dPPC⁻, E, F, PSI.
    spikes: [bool; 7],
}

impl Joint {
    fn new() -> Self {
        // PPCs leak slowly (τ_v = 1 s): a faster leak leaves a dead zone of
        // |e| < V_th (1 − d_v) / error_gain where no ePPC ever fires.
        let ppc = Lif::new(0.0, (-1.0f64 / 1000.0).exp(), 1.0);
        let motor = Lif::new((-1.0f64 / 5.0).exp(), (-1.0f64 / 20.0).exp(), 1.0);
        Joint {
            eppc_pos: ppc,
            eppc_neg: ppc,
            dppc_pos: ppc,
            dppc_neg: ppc,
            e: motor,
            f: motor,
            psi: motor,
            fine: [Fine { lif: motor, wait: 0 }; 2],
            large: [motor; 2],
            fac: [0.0; 2],
            p: 0.0,
            spikes: [false; 7],
        }
    }
}

/// One joint's motor output in one step: index 0 the extensor side (E and
/// its fine and large units), 1 the flexor side.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Motor {
    /// Spikes.
    pub spikes: [u32; 2],
    /// Angle steps they make (a large unit's spike makes several).
    pub steps: [u32; 2],
}

/// The whole controller: one network per joint and the leading-joint coupling.
#[derive(Debug, Clone)]
pub struct CpuNetwork {
    joints: Vec<Joint>,
    /// (leading, subordinate) joint pairs.
    coupling: Vec<(usize, usize)>,
    params: CpuParams,
    /// d_fac and d_PSI per step, from the params' time constants.
    decays: (f64, f64),
    ablation: Ablation,
}

impl CpuNetwork {
    /// `n` joints with the given (leading, subordinate) coupling.
    pub fn new(n: usize, coupling: Vec<(usize, usize)>, params: CpuParams, ablation: Ablation) -> Self {
        let decays = ((-1.0 / params.tau_fac_ms).exp(), (-1.0 / params.tau_psi_ms).exp());
        CpuNetwork { joints: (0..n).map(|_| Joint::new()).collect(), coupling, params, decays, ablation }
    }

    /// One step: joint angles, targets and velocities in; per joint the
    /// extensor and flexor side's spikes and angle steps out (E with its
    /// fine and large units, F with its).
    pub fn step(&mut self, theta: &[f64], target: &[f64], velocity: &[f64]) -> Vec<Motor> {
        let p = self.params;
        let (d_fac, d_psi) = self.decays;
        let previous: Vec<[bool; 7]> = self.joints.iter().map(|j| j.spikes).collect();
        let mut out = Vec::with_capacity(self.joints.len());
        for (k, j) in self.joints.iter_mut().enumerate() {
            let s = previous[k];
            let err = theta[k] - target[k];
            let (err, vel) = (crate::encode::beyond_deadband(err, p.error_deadband_rad), velocity[k]);
            // Eq. 3: facilitation from last step's ePPC spikes; Eq. 4: inhibition from PSI.
            for (side, spiked) in [(0, s[1]), (1, s[0])] {
                j.fac[side] = (j.fac[side] * d_fac + p.u_fac * f64::from(u8::from(spiked))).min(1.0);
            }
            j.p = j.p * d_psi + p.u_psi * f64::from(u8::from(s[6]));
            let g = if self.ablation.psi { 1.0 } else { (p.g_max - j.p).max(0.0) };
            let fac = if self.ablation.facilitation { [1.0; 2] } else { j.fac };
            let w = |spiked: bool, weight: f64| if spiked { weight } else { 0.0 };
            // Coupling: last step's leading motor spikes reach this joint's motor neurons.
            let (mut to_e, mut to_f) = (0.0, 0.0);
            for &(lead, sub) in &self.coupling {
                if sub == k {
                    to_e += w(previous[lead][4], p.w_coupling);
                    to_f += w(previous[lead][5], p.w_coupling);
                }
            }
            let spikes = [
                j.eppc_pos.step((p.error_gain * err).max(0.0)),
                j.eppc_neg.step((-p.error_gain * err).max(0.0)),
                j.dppc_pos.step((p.velocity_gain * vel).max(0.0)),
                j.dppc_neg.step((-p.velocity_gain * vel).max(0.0)),
                // E: ePPC⁻ (facilitated, inhibited) and dPPC⁻; F: ePPC⁺ and dPPC⁺.
                j.e.step(w(s[1], p.w_motor * fac[0] * g) + w(s[3], p.w_brake) + to_e),
                j.f.step(w(s[0], p.w_motor * fac[1] * g) + w(s[2], p.w_brake) + to_f),
                j.psi.step(w(s[0], p.w_psi) + w(s[1], p.w_psi)),
            ];
            j.spikes = spikes;
            let mut fine = [false; 2];
            if p.w_fine > 0.0 {
                let refractory = p.fine_refractory_ms.round() as u32;
                // The fine units hear last step's ePPC and own-motor spikes.
                for (side, (eppc, motor)) in [(s[1], s[4]), (s[0], s[5])].into_iter().enumerate() {
                    fine[side] = j.fine[side].step(w(eppc, p.w_fine) + w(motor, FINE_INHIBITION), refractory);
                }
            }
            let mut large = [false; 2];
            if p.w_large > 0.0 {
                for (side, eppc) in [s[1], s[0]].into_iter().enumerate() {
                    large[side] = j.large[side].step(w(eppc, p.w_large));
                }
            }
            let side = |k: usize| {
                let (motor, fine, large) = (u32::from(spikes[4 + k]), u32::from(fine[k]), u32::from(large[k]));
                (motor + fine + large, motor + fine + p.large_unit_steps * large)
            };
            let (e, f) = (side(0), side(1));
            out.push(Motor { spikes: [e.0, f.0], steps: [e.1, f.1] });
        }
        out
    }

    /// The facilitation and inhibition factors of joint `k` (f_E, f_F, g).
    pub fn adaptation(&self, k: usize) -> (f64, f64, f64) {
        let j = &self.joints[k];
        (j.fac[0], j.fac[1], (self.params.g_max - j.p).max(0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Jaco's network with the coupling of `run::jaco_setup`.
    fn jaco(ablation: Ablation) -> CpuNetwork {
        CpuNetwork::new(6, crate::run::jaco_setup().coupling, CpuParams::paper(), ablation)
    }

    #[test]
    fn the_threshold_is_tested_on_the_previous_voltage() {
        // Eq. 2: v reaches V_th at step 2 and the spike comes at step 3.
        let mut n = Lif::new(0.0, 1.0, 1.0);
        assert!(!n.step(0.5)); // v = 0.5
        assert!(!n.step(0.5)); // v = 1.0
        assert!(n.step(0.5)); // v(t−1) ≥ V_th: spike, v = 0
        assert_eq!(n.v, 0.0);
    }

    #[test]
    fn facilitation_builds_up_and_inhibition_follows_the_error() {
        let mut net = jaco(Ablation::default());
        let (theta, target, vel) = ([0.0; 6], [1.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0; 6]);
        let mut e_spikes = 0;
        for _ in 0..300 {
            e_spikes += net.step(&theta, &target, &vel)[0].steps[0];
        }
        let (f_e, f_f, g) = net.adaptation(0);
        assert!(f_e > 0.1 && f_f == 0.0, "only the extensor side facilitates: {f_e} {f_f}");
        assert!(g < 1.0, "PSI fired with the error");
        assert!(e_spikes > 0);
        // Joints without error stay silent.
        assert_eq!(net.adaptation(3), (0.0, 0.0, 1.0));
    }

    #[test]
    fn fine_units_step_a_small_error_that_facilitation_cannot() {
        // 3 mrad: the ePPC fires every few hundred ms, too seldom to
        // facilitate E.
        let target = [0.003, 0.0, 0.0, 0.0, 0.0, 0.0];
        let spikes = |w_fine: f64| {
            let params = CpuParams { error_gain: 1.1, w_fine, fine_refractory_ms: 50.0, ..CpuParams::paper() };
            let mut net = CpuNetwork::new(6, crate::run::jaco_setup().coupling, params, Ablation::default());
            let times: Vec<usize> =
                (0..3000).filter(|_| net.step(&[0.0; 6], &target, &[0.0; 6])[0].steps[0] > 0).collect();
            times
        };
        assert!(spikes(0.0).is_empty(), "without fine units nothing moves the joint");
        let fine = spikes(0.4);
        assert!(fine.len() >= 3, "{fine:?}");
        assert!(fine.windows(2).all(|w| w[1] - w[0] > 50), "at most one a refractory period: {fine:?}");
    }

    #[test]
    fn the_silent_side_corrects_an_overshoot_at_once() {
        // A 1 rad error drives ePPC⁻ for 1.5 s, then the joint is 3 mrad
        // past the target: ePPC⁺ (silent so far) must move it back through
        // F's fine unit within its first few hundred ms.
        let params = CpuParams { error_gain: 1.1, w_fine: 0.4, ..CpuParams::paper() };
        let mut net = CpuNetwork::new(6, crate::run::jaco_setup().coupling, params, Ablation::default());
        let far = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        for _ in 0..1500 {
            net.step(&[0.0; 6], &far, &[0.0; 6]);
        }
        let past = [-0.003, 0.0, 0.0, 0.0, 0.0, 0.0];
        let first_f = (0..1000).find(|_| net.step(&[0.0; 6], &past, &[0.0; 6])[0].steps[1] > 0);
        assert!(first_f.is_some_and(|t| t < 600), "F's first spike after the sign change: {first_f:?}");
    }

    #[test]
    fn large_units_join_in_on_large_errors_only() {
        // Per joint over 1 s from rest: (large-unit spikes, angle steps).
        let run = |error: f64, w_large: f64| {
            let params = CpuParams { error_gain: 2.2, w_fine: 0.4, w_large, large_unit_steps: 8, ..CpuParams::paper() };
            let mut net = CpuNetwork::new(2, vec![], params, Ablation::default());
            let (mut spikes, mut steps) = (0, 0);
            for _ in 0..1000 {
                let m = net.step(&[0.0; 2], &[error, 0.0], &[0.0; 2])[0];
                spikes += m.spikes[0];
                steps += m.steps[0];
            }
            (spikes, steps)
        };
        let (small, small_without) = (run(0.01, 0.04), run(0.01, 0.0));
        assert_eq!(small, small_without, "a 10 mrad error recruits no large unit");
        let (large, large_without) = (run(1.0, 0.04), run(1.0, 0.0));
        let recruited = large.0 - large_without.0;
        assert!(recruited > 20, "a 1 rad error recruits the large unit: {large:?} vs {large_without:?}");
        // Each of their spikes moves the joint 8 angle steps; the others one.
        assert_eq!(large.1 - large.0, 7 * recruited, "{large:?} vs {large_without:?}");
        assert_eq!(large_without.0, large_without.1);
    }

    #[test]
    fn errors_inside_the_deadband_move_nothing() {
        let params = CpuParams { error_gain: 3.0, w_fine: 0.4, error_deadband_rad: 0.001, ..CpuParams::paper() };
        let motor = |error: f64| {
            let mut net = CpuNetwork::new(2, vec![(0, 1)], params, Ablation::default());
            (0..3000)
                .map(|_| net.step(&[0.0; 2], &[error, -error], &[0.0; 2]))
                .fold(0, |n, s| n + s.iter().map(|m| m.steps[0] + m.steps[1]).sum::<u32>())
        };
        assert_eq!(motor(0.0009), 0, "0.9 mrad, inside a 1 mrad deadband");
        assert!(motor(0.003) > 0, "3 mrad moves both joints");
    }

    #[test]
    fn ablations_fix_the_factors() {
        let target = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let count = |ablation| {
            let mut net = jaco(ablation);
            (0..100).map(|_| net.step(&[0.0; 6], &target, &[0.0; 6])[0].steps[0]).sum::<u32>()
        };
        let full = count(Ablation::default());
        let no_fac = count(Ablation { psi: true, facilitation: true });
        assert!(no_fac > full, "without facilitation the extensor starts at once: {no_fac} vs {full}");
    }
}
