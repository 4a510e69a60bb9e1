//! Between the arm and the network: θ, θ_d and dθ/dt become PPC biases
//! (the paper's current converters, computed on the host), and E/F spikes
//! become joint-angle increments.

use chip::link::frame::BiasEntry;
use chip::types::CxAddr;
use chip::Image;

/// The GO signal's gain `since_s` seconds after the target changed:
/// min(1, 2t² / (t² + T²)) with T = `rise_ms`, fully on from T on (1 when
/// T is 0: no GO signal).
///
/// Ours, after the GO signal of Bullock and Grossberg's VITE model, whose
/// t² / (t² + T²) this is, doubled so that it is fully on by T rather than
/// creeping up through the hold that follows: a gain on the error that
/// every joint shares and that rises from zero when a movement starts. A
/// joint then moves at a speed proportional to its error times this gain,
/// so all joints start gently, accelerate together and arrive together,
/// and the speed profile is close to a bell (under a gain that grows as
/// t², the error falls as exp(−ct³)).
pub fn go_gain(since_s: f64, rise_ms: f64) -> f64 {
    if rise_ms <= 0.0 {
        return 1.0;
    }
    let u = since_s.max(0.0) * 1e3 / rise_ms;
    (2.0 * u * u / (1.0 + u * u)).min(1.0)
}

/// Where one joint's controller lives in an image.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JointPorts {
    /// ePPC⁺ (θ > θ_d), drives F.
    pub eppc_pos: CxAddr,
    /// ePPC⁻ (θ < θ_d), drives E.
    pub eppc_neg: CxAddr,
    /// dPPC⁺ (θ increasing), brakes through F.
    pub dppc_pos: CxAddr,
    /// dPPC⁻ (θ decreasing), brakes through E.
    pub dppc_neg: CxAddr,
    /// Indices of the E units among the image's spike probes.
    pub e: Vec<usize>,
    /// Indices of the F units among the image's spike probes.
    pub f: Vec<usize>,
    /// Angle steps one spike of each E unit makes (the netlist's
    /// `extensor_steps`, 1 unless given).
    pub e_steps: Vec<u32>,
    /// Angle steps one spike of each F unit makes.
    pub f_steps: Vec<u32>,
}

impl JointPorts {
    /// (E, F) angle steps from `counts` (spikes per spike probe): each
    /// unit's spikes times the steps one of them makes.
    pub fn motor(&self, counts: &[u32]) -> (u32, u32) {
        let sum = |units: &[usize], steps: &[u32]| {
            units.iter().zip(steps).map(|(&k, &n)| counts.get(k).copied().unwrap_or(0) * n).sum()
        };
        (sum(&self.e, &self.e_steps), sum(&self.f, &self.f_steps))
    }
}

/// The ports of `joint` in `image`.
pub fn joint_ports(image: &Image, joint: &compiler::netlist::Joint) -> Result<JointPorts, String> {
    let port = |name: &str| {
        image
            .bias_ports
            .iter()
            .find(|s| s.name == name)
            .map(|s| s.cx)
            .ok_or_else(|| format!("image '{}' has no bias port '{name}'", image.name))
    };
    let probe = |name: &str| {
        image
            .spike_probes
            .iter()
            .position(|s| s.name == name)
            .ok_or_else(|| format!("image '{}' has no spike probe '{name}'", image.name))
    };
    Ok(JointPorts {
        eppc_pos: port(&joint.error_pos)?,
        eppc_neg: port(&joint.error_neg)?,
        dppc_pos: port(&joint.rate_pos)?,
        dppc_neg: port(&joint.rate_neg)?,
        e: joint.extensor.iter().map(|n| probe(n)).collect::<Result<_, _>>()?,
        f: joint.flexor.iter().map(|n| probe(n)).collect::<Result<_, _>>()?,
        e_steps: joint.extensor_steps.clone(),
        f_steps: joint.flexor_steps.clone(),
    })
}

/// How errors and velocities become biases, in the network's voltage units
/// per step (a PPC then fires at roughly bias / threshold spikes per step).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Encoding {
    /// Bias per radian of error.
    pub error_gain: f64,
    /// Bias per rad/s of joint velocity.
    pub velocity_gain: f64,
    /// Largest bias (the PPC's saturation).
    pub max_bias: f64,
    /// Errors within this of the target drive no ePPC (ours; 0 by
    /// default): with twitches and an efference copy, the last fraction of
    /// an angle step is better left than overshot by the next spike.
    #[serde(default)]
    pub error_deadband_rad: f64,
    /// Integer units per voltage unit (the compiled image's scale, set
    /// when the image is compiled, not configured).
    #[serde(skip, default = "unit_scale")]
    pub scale: f64,
}

fn unit_scale() -> f64 {
    1.0
}

impl Encoding {
    /// One PPC's bias, as the chip's (mantissa, exponent).
    fn bias(&self, bias: f64) -> (i32, u32) {
        let b = bias.clamp(0.0, self.max_bias) * self.scale;
        let (mant, exp) =
            compiler::discretize::bias_mant_exp(b).unwrap_or((chip::spec::BIAS_MANT_MAX, chip::spec::BIAS_EXP_MAX));
        (mant as i32, exp as u32)
    }

    /// The four biases of one joint whose angle is `error` from its goal,
    /// in port order ePPC+, ePPC−, dPPC+, dPPC−: the ePPCs from the error,
    /// the dPPCs from the velocity; the pair of each is mutually exclusive
    /// (paper §II-B).
    pub fn joint_biases(&self, error: f64, velocity: f64) -> [(i32, u32); 4] {
        let e = beyond_deadband(error, self.error_deadband_rad);
        [
            self.bias(self.error_gain * e),
            self.bias(-self.error_gain * e),
            self.bias(self.velocity_gain * velocity),
            self.bias(-self.velocity_gain * velocity),
        ]
    }

    /// The four bias writes of one joint ([`Encoding::joint_biases`] to
    /// its ports).
    pub fn joint(&self, p: &JointPorts, theta: f64, target: f64, velocity: f64) -> [BiasEntry; 4] {
        let ports = [p.eppc_pos, p.eppc_neg, p.dppc_pos, p.dppc_neg];
        let biases = self.joint_biases(theta - target, velocity);
        std::array::from_fn(|k| BiasEntry { cx: ports[k].to_word(), mant: biases[k].0, exp: biases[k].1 })
    }
}

/// What of the error `e` lies beyond `deadband` of the target, with its
/// sign (0 inside it).
pub fn beyond_deadband(e: f64, deadband: f64) -> f64 {
    e.signum() * (e.abs() - deadband).max(0.0)
}

/// A finite-difference estimate of dθ/dt over a fixed window (paper §II-B:
/// "measure its change over a time window and divide by the window length").
#[derive(Debug, Clone)]
pub struct VelocityWindow {
    history: std::collections::VecDeque<f64>,
    window_steps: usize,
    dt: f64,
}

impl VelocityWindow {
    /// A window of `window_steps` samples `dt` apart.
    pub fn new(window_steps: usize, dt: f64) -> Self {
        VelocityWindow {
            history: std::collections::VecDeque::with_capacity(window_steps + 1),
            window_steps: window_steps.max(1),
            dt,
        }
    }

    /// Adds θ and returns the estimate (0 until the window has two samples).
    pub fn push(&mut self, theta: f64) -> f64 {
        self.history.push_back(theta);
        if self.history.len() > self.window_steps + 1 {
            self.history.pop_front();
        }
        let n = self.history.len() - 1;
        if n == 0 {
            return 0.0;
        }
        (self.history[n] - self.history[0]) / (n as f64 * self.dt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_one_ppc_of_each_pair_is_driven() {
        let p = JointPorts {
            eppc_pos: CxAddr::new(0, 0, 0),
            eppc_neg: CxAddr::new(0, 0, 1),
            dppc_pos: CxAddr::new(0, 0, 2),
            dppc_neg: CxAddr::new(0, 0, 3),
            e: vec![0],
            f: vec![1, 2],
            e_steps: vec![1],
            f_steps: vec![1, 4],
        };
        assert_eq!(p.motor(&[3, 1, 2]), (3, 9), "units of one side add, each spike its unit's steps");
        let enc =
            Encoding { error_gain: 1.0, velocity_gain: 0.1, max_bias: 0.5, error_deadband_rad: 0.0, scale: 1024.0 };
        let [ep, en, dp, dn] = enc.joint(&p, 1.0, 1.2, -2.0);
        assert_eq!((ep.mant, en.mant), (0, 205)); // θ < θ_d: only ePPC⁻, 0.2 · 1024
        assert_eq!((dp.mant, dn.mant), (0, 205)); // decreasing: only dPPC⁻
        let [_, en, _, _] = enc.joint(&p, 0.0, 3.0, 0.0);
        assert_eq!(en.mant, 512, "saturates at max_bias");
        let enc = Encoding { error_deadband_rad: 0.1, ..enc };
        let [ep, en, _, _] = enc.joint(&p, 1.0, 1.05, 0.0);
        assert_eq!((ep.mant, en.mant), (0, 0), "inside the deadband no ePPC is driven");
        let [_, en, _, _] = enc.joint(&p, 1.0, 1.3, 0.0);
        assert_eq!(en.mant, 205, "beyond it, by what lies beyond it: 0.2 · 1024");
    }

    #[test]
    fn the_go_signal_rises_from_zero_to_one_by_its_rise_time() {
        assert_eq!(go_gain(0.7, 0.0), 1.0, "no GO signal: the full error");
        assert_eq!(go_gain(0.0, 2400.0), 0.0, "nothing at the start of a movement");
        assert_eq!(go_gain(-1.0, 2400.0), 0.0);
        // 2u² / (1 + u²) at u = 1/√3 is ½.
        assert!((go_gain(2.4 / 3f64.sqrt(), 2400.0) - 0.5).abs() < 1e-12);
        assert_eq!(go_gain(2.4, 2400.0), 1.0, "fully on at its rise time");
        assert_eq!(go_gain(9.0, 2400.0), 1.0, "and after");
        let g: Vec<f64> = (0..48).map(|k| go_gain(k as f64 * 0.05, 2400.0)).collect();
        assert!(g.windows(2).all(|w| w[0] < w[1] && w[1] < 1.0), "rises until then");
    }

    #[test]
    fn velocity_over_a_window() {
        let mut w = VelocityWindow::new(10, 0.001);
        let mut v = 0.0;
        for k in 0..20 {
            v = w.push(0.5 * k as f64 * 0.001);
        }
        assert!((v - 0.5).abs() < 1e-9);
    }
}
