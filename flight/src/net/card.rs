//! The model card (`card.json` beside `model.safetensors`): what a trained policy expects and how
//! it was made. The trainer fills the run facts (seed, steps, wall time, return); the agent's
//! author supplies the rest (observation layout, action scaling, reward weights). Loading
//! validates it before any weight is read.

use super::NetError;
use crate::config::Config;
use crate::profile::Profile;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub const FORMAT_VERSION: u32 = 1;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Arch {
    Mlp,
    Lstm,
}

/// How the executor turns a ∈ [−1, 1]⁴ into a set-point: Δp = delta_m·a[0..3],
/// v = speed_scale·(a[3] + speed_offset).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActionScaling {
    pub delta_m: f32,
    pub speed_scale: f32,
    pub speed_offset: f32,
}

impl Default for ActionScaling {
    fn default() -> Self {
        ActionScaling {
            delta_m: 0.05,
            speed_scale: 0.25,
            speed_offset: 1.0,
        }
    }
}

/// Training reward r = −nav·‖p* − p‖² − err·‖e‖² − action·‖a‖².
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct RewardWeights {
    pub nav: f32,
    pub err: f32,
    pub action: f32,
}

impl Default for RewardWeights {
    fn default() -> Self {
        RewardWeights {
            nav: 1.0,
            err: 0.5,
            action: 0.0,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelCard {
    pub format_version: u32,
    /// e.g. "dist", "dist-err", "dist-err-lstm".
    pub agent: String,
    pub arch: Arch,
    pub obs_dim: usize,
    pub act_dim: usize,
    /// Widths of the tanh layers of the actor (after the LSTM for `arch = lstm`).
    pub hidden: Vec<usize>,
    #[serde(default)]
    pub lstm_hidden: Option<usize>,
    /// Outputs of the critic: 1, or one per objective for a vector critic.
    #[serde(default = "one")]
    pub n_objectives: usize,
    pub obs_layout: Vec<String>,
    pub action_scaling: ActionScaling,
    pub reward: RewardWeights,
    /// The last observation entry is the preference weight w.
    pub preference_input: bool,
    pub seed: u64,
    pub steps: u64,
    pub n_envs: usize,
    pub git_commit: String,
    pub train_wall_s: f64,
    pub final_mean_return: Option<f64>,
    /// UTC time of writing, RFC 3339.
    pub created: String,
    /// The named configuration the policy was trained in (cards older than profiles: physical).
    #[serde(default)]
    pub profile: Profile,
    /// The autopilot it was trained with (vehicle, gains, rates, action duration); the flight stack
    /// flies with exactly this. Absent on older cards: the profile's.
    #[serde(default)]
    pub autopilot: Option<Config>,
    /// The learned ideal-dynamics model its action error is measured against, relative to the
    /// model directory (dist-err-learned: `../dynamics`).
    #[serde(default)]
    pub ideal_model: Option<String>,
    /// The actor outputs corrections to the p-controller's step (`rl_step`), not actions ...
    #[serde(default)]
    pub residual: bool,
    /// ... or to this classical planner's (`flight::classical`, e.g.
    /// `follower:cruise=3,accel=6,jerk=40`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub residual_base: Option<String>,
    /// The training task's settings (the flight profile's start, goal and wind distributions and
    /// reward scales), as the trainer wrote them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task: Option<serde_json::Value>,
    /// Every knob of the training run, resolved (`policy::run_config`): a config file that
    /// `policy train --config card.json` trains the same run from. Absent on older cards.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub training: Option<serde_json::Value>,
}

fn one() -> usize {
    1
}

impl ModelCard {
    /// A card with the shape facts set and the run facts empty.
    pub fn new(
        agent: &str,
        arch: Arch,
        obs_dim: usize,
        act_dim: usize,
        hidden: &[usize],
        lstm_hidden: Option<usize>,
    ) -> Self {
        ModelCard {
            format_version: FORMAT_VERSION,
            agent: agent.to_string(),
            arch,
            obs_dim,
            act_dim,
            hidden: hidden.to_vec(),
            lstm_hidden,
            n_objectives: 1,
            obs_layout: Vec::new(),
            action_scaling: ActionScaling::default(),
            reward: RewardWeights::default(),
            preference_input: false,
            seed: 0,
            steps: 0,
            n_envs: 0,
            git_commit: String::new(),
            train_wall_s: 0.0,
            final_mean_return: None,
            created: String::new(),
            profile: Profile::Physical,
            autopilot: None,
            ideal_model: None,
            residual: false,
            residual_base: None,
            task: None,
            training: None,
        }
    }

    /// The autopilot this policy flies with.
    pub fn autopilot_config(&self) -> Config {
        self.autopilot
            .clone()
            .unwrap_or_else(|| self.profile.autopilot())
    }

    /// Where its ideal-dynamics model lives, for a model in `dir` (cards of dist-err-learned
    /// written before the field existed point at `../dynamics`, where the trainer read it).
    pub fn ideal_model_dir(&self, dir: &Path) -> Option<PathBuf> {
        match &self.ideal_model {
            Some(rel) => Some(dir.join(rel)),
            None if self.agent == "dist-err-learned" => Some(dir.join("../dynamics")),
            None => None,
        }
    }

    /// Internal consistency; shapes against the weights are checked by the loader.
    pub fn validate(&self) -> Result<(), NetError> {
        let bad = |m: String| Err(NetError::Card(m));
        if self.format_version != FORMAT_VERSION {
            return bad(format!(
                "format_version {} (this build reads {FORMAT_VERSION})",
                self.format_version
            ));
        }
        if self.obs_dim == 0 || self.act_dim == 0 {
            return bad(format!(
                "obs_dim {} and act_dim {} must be positive",
                self.obs_dim, self.act_dim
            ));
        }
        if !self.obs_layout.is_empty() && self.obs_layout.len() != self.obs_dim {
            return bad(format!(
                "obs_layout names {} entries but obs_dim is {}",
                self.obs_layout.len(),
                self.obs_dim
            ));
        }
        if self.hidden.contains(&0) || self.n_objectives == 0 {
            return bad("hidden widths and n_objectives must be positive".into());
        }
        match (self.arch, self.lstm_hidden) {
            (Arch::Lstm, None | Some(0)) => bad("arch lstm needs a positive lstm_hidden".into()),
            (Arch::Mlp, Some(_)) => bad("arch mlp must not set lstm_hidden".into()),
            _ => Ok(()),
        }
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a card always serialises")
    }

    pub fn from_json(s: &str) -> Result<Self, NetError> {
        let c: ModelCard = serde_json::from_str(s).map_err(|e| NetError::Card(e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// Widths of the actor's MLP: [input, hidden…, act_dim].
    pub fn actor_sizes(&self) -> Vec<usize> {
        let input = self.lstm_hidden.unwrap_or(self.obs_dim);
        let mut s = vec![input];
        s.extend(&self.hidden);
        s.push(self.act_dim);
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_round_trip_and_validation() {
        let mut c = ModelCard::new("dist-err", Arch::Mlp, 15, 4, &[64, 64], None);
        c.final_mean_return = Some(-12.5);
        let back = ModelCard::from_json(&c.to_json()).unwrap();
        assert_eq!(back, c);
        assert!(c.to_json().contains("\"arch\": \"mlp\""));
        c.obs_layout = vec!["x".into()];
        assert!(matches!(c.validate(), Err(NetError::Card(_))));
        let lstm = ModelCard::new("a", Arch::Lstm, 3, 1, &[8], None);
        assert!(lstm.validate().is_err());
        assert!(ModelCard::from_json("{\"format_version\": 1}").is_err());
        assert!(ModelCard::from_json(&c.to_json().replace("\"mlp\"", "\"gru\"")).is_err());
    }
}
