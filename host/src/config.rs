//! The controllers' tuned parameters, per arm, from `host/controllers.toml`
//! (shipped inside the binary; `host experiment tune` searches them).

use serde::{Deserialize, Serialize};

use crate::run::SnnSettings;

/// The shipped parameters.
const SHIPPED: &str = include_str!("../controllers.toml");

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
    /// Parses a controllers file; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, String> {
        toml::from_str(text).map_err(|e| format!("{origin}: {e}"))
    }

    /// The tuning of the arm a shipped netlist controls (`jaco`, `reacher`;
    /// `one_joint` is a Jaco joint).
    pub fn for_netlist(&self, name: &str) -> &ArmTuning {
        match name {
            "reacher" => &self.reacher,
            _ => &self.jaco,
        }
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
    fn unknown_keys_are_refused_with_the_file_named() {
        let bad = SHIPPED.replace("joint_kp", "joint_kpp");
        let e = Controllers::parse(&bad, "x.toml").unwrap_err();
        assert!(e.starts_with("x.toml:") && e.contains("joint_kpp"), "{e}");
    }
}
