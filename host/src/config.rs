//! The controllers' tuned parameters, per arm, from `host/controllers.toml`
//! (shipped inside the binary; `host experiment tune` searches them).

use serde::{Deserialize, Serialize};

use crate::run::SnnSettings;

/// The shipped parameters.
const SHIPPED: &str = include_str!("../controllers.toml");
/// The largest magnitude any controller number may have.
pub const MAX_MAGNITUDE: f64 = 1e6;
/// The longest velocity window, steps.
pub const MAX_WINDOW: usize = 10_000;
/// The longest twitch, ms: one that lasts as long as the arm's own time
/// constant no longer stops the joint sooner than an impulse does.
pub const MAX_TWITCH_MS: f64 = 1000.0;
/// The slowest GO signal a controllers file may ask for, ms.
pub const MAX_GO_MS: f64 = 10_000.0;

/// One arm's controller parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmTuning {
    /// The spiking controllers' host side and the CPU network.
    pub snn: SnnSettings,
    /// The joint-space baseline's (kp s⁻², kv s⁻¹).
    pub pid_joint: (f64, f64),
}

/// The parameters of every arm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Controllers {
    /// Jaco2.
    pub jaco: ArmTuning,
    /// Reacher.
    pub reacher: ArmTuning,
}

impl Controllers {
    /// The parameters of `arm`.
    pub fn arm(&self, arm: crate::experiment::Arm) -> ArmTuning {
        match arm {
            crate::experiment::Arm::Jaco => self.jaco,
            crate::experiment::Arm::Reacher => self.reacher,
        }
    }

    /// Parses a controllers file and checks its numbers; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, String> {
        let c: Controllers = toml::from_str(text).map_err(|e| format!("{origin}: {e}"))?;
        c.check().map_err(|e| format!("{origin}: {e}"))?;
        Ok(c)
    }

    /// Every number is finite and within ±[`MAX_MAGNITUDE`]; steps, time
    /// constants and windows are positive.
    pub fn check(&self) -> Result<(), String> {
        fn walk(v: &serde_json::Value, key: &str) -> Result<(), String> {
            match v {
                serde_json::Value::Object(m) => m
                    .iter()
                    .try_for_each(|(k, v)| walk(v, &if key.is_empty() { k.clone() } else { format!("{key}.{k}") })),
                serde_json::Value::Array(a) => {
                    a.iter().enumerate().try_for_each(|(i, v)| walk(v, &format!("{key}[{i}]")))
                }
                // serde_json writes a non-finite float as null.
                serde_json::Value::Null => Err(format!("{key} is not a finite number")),
                serde_json::Value::Number(n) => match n.as_f64() {
                    Some(x) if x.abs() <= MAX_MAGNITUDE => Ok(()),
                    _ => Err(format!("{key} = {n} is outside ±{MAX_MAGNITUDE}")),
                },
                _ => Ok(()),
            }
        }
        walk(&serde_json::to_value(self).map_err(|e| e.to_string())?, "")?;
        for (arm, t) in [("jaco", &self.jaco), ("reacher", &self.reacher)] {
            let s = &t.snn;
            let positive = [
                ("snn.angle_step_rad", s.angle_step_rad),
                ("snn.cpu.tau_fac_ms", s.cpu.tau_fac_ms),
                ("snn.cpu.tau_psi_ms", s.cpu.tau_psi_ms),
                ("snn.encoding.max_bias", s.encoding.max_bias),
            ];
            if let Some((k, v)) = positive.iter().find(|(_, v)| *v <= 0.0) {
                return Err(format!("{arm}.{k} = {v} must be positive"));
            }
            let non_negative = [
                ("snn.cpu.w_fine", s.cpu.w_fine),
                ("snn.cpu.fine_refractory_ms", s.cpu.fine_refractory_ms),
                ("snn.cpu.error_deadband_rad", s.cpu.error_deadband_rad),
                ("snn.cpu.w_large", s.cpu.w_large),
                ("snn.encoding.error_deadband_rad", s.encoding.error_deadband_rad),
            ];
            if let Some((k, v)) = non_negative.iter().find(|(_, v)| *v < 0.0) {
                return Err(format!("{arm}.{k} = {v} must not be negative"));
            }
            // As many as a chip network's motor unit may make (netlist `extensor_steps`).
            let most = compiler::netlist::MAX_UNIT_STEPS;
            if !(1..=most).contains(&s.cpu.large_unit_steps) {
                return Err(format!(
                    "{arm}.snn.cpu.large_unit_steps = {} is outside 1..={most}",
                    s.cpu.large_unit_steps
                ));
            }
            if let Some(v) = s.chip_angle_step_rad {
                if v <= 0.0 {
                    return Err(format!("{arm}.snn.chip_angle_step_rad = {v} must be positive"));
                }
            }
            for (key, value) in [("twitch_ms", s.twitch_ms), ("chip_twitch_ms", s.chip_twitch_ms)] {
                let Some(v) = value else { continue };
                if arm == "jaco" {
                    return Err(format!(
                        "jaco.snn.{key} = {v}: Jaco's spikes are angle increments, not torque; leave it out"
                    ));
                }
                if !(0.0..=MAX_TWITCH_MS).contains(&v) {
                    return Err(format!("{arm}.snn.{key} = {v} is outside 0..={MAX_TWITCH_MS}"));
                }
            }
            for (key, value) in [("efference_copy", s.efference_copy), ("chip_efference_copy", s.chip_efference_copy)] {
                if let (Some(v), "jaco") = (value, arm) {
                    return Err(format!(
                        "jaco.snn.{key} = {v}: Jaco's spikes move commanded angles, which its joints track; leave it out"
                    ));
                }
            }
            for (key, value) in [("go_ms", s.go_ms), ("chip_go_ms", s.chip_go_ms)] {
                match value {
                    Some(v) if !(0.0..=MAX_GO_MS).contains(&v) => {
                        return Err(format!("{arm}.snn.{key} = {v} is outside 0..={MAX_GO_MS}"));
                    }
                    _ => {}
                }
            }
            if !(1..=MAX_WINDOW).contains(&s.velocity_window_steps) {
                return Err(format!(
                    "{arm}.snn.velocity_window_steps = {} is outside 1..={MAX_WINDOW}",
                    s.velocity_window_steps
                ));
            }
        }
        Ok(())
    }
}

/// The shipped parameters (`host/controllers.toml`), parsed once.
pub fn shipped() -> Controllers {
    static PARSED: std::sync::LazyLock<Controllers> = std::sync::LazyLock::new(|| {
        Controllers::parse(SHIPPED, "host/controllers.toml")
            .expect("the shipped controllers.toml parses (a unit test checks)")
    });
    *PARSED
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_file_parses_and_round_trips() {
        let c = shipped();
        let text = toml::to_string(&c).unwrap();
        assert_eq!(Controllers::parse(&text, "round trip").unwrap(), c);
    }

    #[test]
    fn numbers_out_of_range_are_refused_with_their_key() {
        // The first line setting `key` (Jaco's, which comes first), whatever
        // value the tuning shipped.
        let set = |key: &str, value: &str| {
            let at = SHIPPED.find(&format!("\n{key} = ")).expect("the shipped file sets the key") + 1;
            let end = at + SHIPPED[at..].find('\n').expect("a line of its own");
            format!("{}{key} = {value}{}", &SHIPPED[..at], &SHIPPED[end..])
        };
        for (bad, key) in [
            (set("w_motor", "inf"), "jaco.snn.cpu.w_motor is not a finite number"),
            (set("w_motor", "1e300"), "jaco.snn.cpu.w_motor = 1e+300 is outside"),
            (set("velocity_window_steps", "0"), "velocity_window_steps = 0 is outside"),
            (set("angle_step_rad", "-0.001"), "jaco.snn.angle_step_rad = -0.001 must be positive"),
            (set("chip_angle_step_rad", "0"), "jaco.snn.chip_angle_step_rad = 0 must be positive"),
            (set("fine_refractory_ms", "-5.0"), "jaco.snn.cpu.fine_refractory_ms = -5 must not be negative"),
            (set("error_deadband_rad", "-0.001"), "jaco.snn.encoding.error_deadband_rad = -0.001 must not be negative"),
            (
                SHIPPED.replace("[jaco.snn]\n", "[jaco.snn]\ntwitch_ms = 100\n"),
                "jaco.snn.twitch_ms = 100: Jaco's spikes are angle increments",
            ),
            (
                SHIPPED.replace("[jaco.snn]\n", "[jaco.snn]\nefference_copy = true\n"),
                "jaco.snn.efference_copy = true: Jaco's spikes move commanded angles",
            ),
            (set("go_ms", "-1"), "jaco.snn.go_ms = -1 is outside 0..=10000"),
            (set("w_large", "-0.1"), "jaco.snn.cpu.w_large = -0.1 must not be negative"),
            (set("large_unit_steps", "0"), "jaco.snn.cpu.large_unit_steps = 0 is outside 1..=64"),
            (set("large_unit_steps", "-3"), "large_unit_steps"),
            (
                SHIPPED.replace("\ntwitch_ms = 200.0\n", "\ntwitch_ms = 5000\n"),
                "reacher.snn.twitch_ms = 5000 is outside 0..=1000",
            ),
        ] {
            let e = Controllers::parse(&bad, "x.toml").unwrap_err();
            assert!(e.starts_with("x.toml: ") && e.contains(key), "{e}");
        }
    }

    #[test]
    fn unknown_keys_are_refused_with_the_file_named() {
        let bad = SHIPPED.replace("joint_kp", "joint_kpp");
        let e = Controllers::parse(&bad, "x.toml").unwrap_err();
        assert!(e.starts_with("x.toml:") && e.contains("joint_kpp"), "{e}");
    }
}
