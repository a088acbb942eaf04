//! The named configurations of marq's one flight code path (docs/sources.md, "Design: profiles"),
//! recorded on every model card so the autopilot flies exactly what was trained:
//!
//! - `paper-code`: the paper's experiment as its public code ran it (docs/sources.md, "The paper's code"): PyBullet's
//!   rigid body at 50 Hz with the DSL PID at every step (100 per 2 s action), the force-free step
//!   after each action, body-frame wind, the published integral clips and Euler-difference rate
//!   term, integrators kept across episodes, no time-limit bootstrap, and the action-error state as
//!   its code kept it (`Config::paper_code`, `ErrorState::PaperCode`).
//! - `physical`: the paper's experiment on a finer simulation: 240 Hz physics, the DSL PID at 48 Hz,
//!   2 s closed-loop actions, world-frame wind. The paper's agents are trained here.
//! - `flight`: what the product flies (`models/default`): the cascade at every physics step, a
//!   stronger position integral, 0.5 s actions, a planner trained to arrive under every flyable
//!   wind and handed over to the PID hold near the goal (`Config::flight`, `handover`).
//!
//! The profile picks values; it never picks code: both run the same PID, executor, observer and RL
//! step.

use crate::config::Config;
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
    /// The paper's experiment exactly as its public code ran it.
    PaperCode,
}

impl Profile {
    pub const ALL: [Profile; 3] = [Profile::Physical, Profile::Flight, Profile::PaperCode];

    pub fn name(self) -> &'static str {
        match self {
            Profile::Physical => "physical",
            Profile::Flight => "flight",
            Profile::PaperCode => "paper-code",
        }
    }

    /// The autopilot this profile flies with.
    pub fn autopilot(self) -> Config {
        match self {
            Profile::Physical => Config::default(),
            Profile::Flight => Config::flight(),
            Profile::PaperCode => Config::paper_code(),
        }
    }

    /// The physics rate the vehicle is simulated at [Hz].
    pub fn physics_hz(self) -> f64 {
        match self {
            Profile::Physical | Profile::Flight => 240.0,
            // The paper's scripts ran PyBullet at `freq = 50`.
            Profile::PaperCode => 50.0,
        }
    }

    /// Whether the wind is a body-frame force (PyBullet's `LINK_FRAME`, as the paper's code applied
    /// it) rather than a world-frame one.
    pub fn body_frame_wind(self) -> bool {
        self == Profile::PaperCode
    }

    /// Whether the simulated vehicle is PyBullet's PYB-mode rigid body (no drag or ground effect,
    /// Bullet's damping) rather than marq's CF2X with drag and ground effect.
    pub fn pybullet_body(self) -> bool {
        self == Profile::PaperCode
    }

    /// Whether the PID's integrators carry over from one training episode to the next (the paper's
    /// code created its controller once and never reset it).
    pub fn keeps_integrators(self) -> bool {
        self == Profile::PaperCode
    }

    /// Whether PPO bootstraps the value at the time limit (the paper's env raised a true terminal
    /// at its 102nd step, so SB3 did not).
    pub fn bootstraps_timeouts(self) -> bool {
        self != Profile::PaperCode
    }

    /// The observation a preference-conditioned planner of this profile takes.
    pub fn preference_layout(self) -> Layout {
        match self {
            Profile::Physical | Profile::PaperCode => Layout::Preference,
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
                format!("unknown profile `{s}`: physical (the paper's experiment at 240 Hz), paper-code (the paper's experiment as its code ran it, 50 Hz) or flight (the product's planner)")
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
        let pc = Profile::PaperCode;
        assert_eq!(pc.autopilot(), Config::paper_code());
        assert_eq!(
            pc.autopilot().executor.control_hz,
            pc.physics_hz(),
            "PID at every 50 Hz physics step"
        );
        assert!(pc.body_frame_wind() && pc.pybullet_body() && pc.keeps_integrators());
        assert!(!pc.bootstraps_timeouts() && Profile::Physical.bootstraps_timeouts());
        assert!(!Profile::Physical.body_frame_wind() && !Profile::Physical.keeps_integrators());
        assert!("paper"
            .parse::<Profile>()
            .unwrap_err()
            .contains("paper-code"));
    }
}
