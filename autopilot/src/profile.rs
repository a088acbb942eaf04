//! The named configurations of marq's one flight code path (`../shared/DESIGN.md`, "Profiles"),
//! recorded on every model card so the autopilot flies exactly what was trained:
//!
//! - `physical`: the paper's experiment on a finer simulation: 240 Hz physics, the DSL PID at 48 Hz,
//!   2 s closed-loop actions, world-frame wind. The paper's agents are trained here.
//! - `flight`: what the product flies (`models/default`): the cascade at every physics step, a
//!   stronger position integral, 0.5 s actions, a planner trained to arrive under every flyable
//!   wind and handed over to the PID hold near the goal (`Config::flight`, `handover`).
//!
//! The profile picks values; it never picks code: both run the same PID, executor, observer and RL
//! step.

use crate::config::Config;
use crate::handover::Handover;
use crate::observe::Layout;
use serde::{Deserialize, Serialize};
use std::str::FromStr;

/// One named configuration.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Profile {
    /// The paper's experiment at 240 Hz physics (models trained before profiles existed are this).
    #[default]
    Physical,
    /// The product: trained to arrive and hold under every flyable wind.
    Flight,
}

impl Profile {
    pub const ALL: [Profile; 2] = [Profile::Physical, Profile::Flight];

    pub fn name(self) -> &'static str {
        match self {
            Profile::Physical => "physical",
            Profile::Flight => "flight",
        }
    }

    /// The autopilot this profile flies with.
    pub fn autopilot(self) -> Config {
        match self {
            Profile::Physical => Config::default(),
            Profile::Flight => Config::flight(),
        }
    }

    /// The physics rate the vehicle is simulated at [Hz].
    pub fn physics_hz(self) -> f64 {
        240.0
    }

    /// The rule that hands the vehicle from the planner to the PID hold in training (`None`: the
    /// planner flies the whole episode, as in the paper).
    pub fn training_handover(self) -> Option<Handover> {
        match self {
            Profile::Physical => None,
            Profile::Flight => Some(Handover::TRAINING),
        }
    }

    /// The observation a preference-conditioned planner of this profile takes.
    pub fn preference_layout(self) -> Layout {
        match self {
            Profile::Physical => Layout::Preference,
            Profile::Flight => Layout::Flight,
        }
    }
}

impl FromStr for Profile {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Profile::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| {
                format!("unknown profile `{s}`: physical (the paper's experiment at 240 Hz) or flight (the product's planner)")
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_and_the_physical_profile_is_the_paper_autopilot() {
        for p in Profile::ALL {
            assert_eq!(p.name().parse::<Profile>(), Ok(p));
        }
        assert!("paper".parse::<Profile>().unwrap_err().contains("flight"));
        assert_eq!(Profile::Physical.autopilot(), Config::default());
        assert_eq!(
            Profile::default(),
            Profile::Physical,
            "old cards fly as before"
        );
        let f = Profile::Flight.autopilot();
        assert_eq!(
            f.executor.control_hz,
            Profile::Flight.physics_hz(),
            "PID at every physics step"
        );
        assert!(Profile::Physical.training_handover().is_none());
    }
}
