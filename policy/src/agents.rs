//! The named agents as training runs: which learner, which environment, what goes on the model card.
//! `policy train --agent NAME` is `train_config` + `envs` + `train::train`.

use crate::dynamics::LearnedDynamics;
use crate::env::{Agent, EnvConfig, IdealModel, QuadEnv, SER_LAMBDA};
use crate::ppo::{env_seed, Objectives, PpoConfig};
use crate::recurrent_ppo::RecurrentConfig;
use crate::train::{Algo, TrainConfig};
use autopilot::net::card::{ActionScaling, Arch, RewardWeights};
use autopilot::net::ModelCard;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Environments per learner: 8 × 256 = SB3's 2048-step rollout for the MLP agents, 8 × 128 for the
/// LSTM (sb3-contrib's 128 steps per env).
pub const N_ENVS: usize = 8;

/// The training run of `agent`.
pub fn train_config(
    agent: Agent,
    steps: u64,
    seed: u64,
    out: PathBuf,
    resume: bool,
    progress: bool,
) -> TrainConfig {
    let objectives = match agent {
        // SER: a vector critic, advantages combined with the episode's w only in the policy loss.
        Agent::Ser => Objectives::Vector {
            weights: [1.0, SER_LAMBDA as f32],
            pref_obs_index: Some(agent.layout().dim() - 1),
        },
        Agent::SerFixed(_) => Objectives::Vector {
            weights: [1.0, agent.weights().err as f32],
            pref_obs_index: None,
        },
        _ => Objectives::Scalar,
    };
    let ppo = PpoConfig {
        seed,
        n_envs: N_ENVS,
        objectives,
        ..PpoConfig::default()
    };
    let algo = if agent.recurrent() {
        let mut c = RecurrentConfig::default();
        c.ppo.seed = seed;
        c.ppo.n_envs = N_ENVS;
        Algo::Lstm(c)
    } else {
        Algo::Mlp(ppo)
    };
    let layout = agent.layout();
    let (arch, lstm) = if agent.recurrent() {
        (Arch::Lstm, Some(256))
    } else {
        (Arch::Mlp, None)
    };
    let mut card = ModelCard::new(agent.name(), arch, layout.dim(), 4, &[64, 64], lstm);
    card.obs_layout = layout.names().iter().map(|s| s.to_string()).collect();
    card.action_scaling = ActionScaling::default();
    let w = agent.weights();
    card.reward = RewardWeights {
        nav: w.nav as f32,
        err: w.err as f32,
        action: w.action as f32,
    };
    card.preference_input = agent == Agent::Ser;
    card.git_commit = git_commit();
    TrainConfig {
        algo,
        total_steps: steps,
        out_dir: out,
        checkpoint_every: 100_000,
        resume,
        progress,
        card,
    }
}

/// Where `policy fit-model` writes the learned ideal dynamics that dist-err-learned uses.
pub const DYNAMICS_DIR: &str = "models/dynamics";

/// The ideal-dynamics model an agent needs, loaded from `models/dynamics` (None for the others).
pub fn ideal_for(agent: Agent, models: &Path) -> Result<Option<Arc<dyn IdealModel>>, String> {
    if !agent.learned_ideal() {
        return Ok(None);
    }
    let dir = models.join("dynamics");
    let m = LearnedDynamics::load(&dir)?;
    Ok(Some(Arc::new(m)))
}

/// The learner's environments: the paper's training setting, each env's wind schedule started at a
/// different phase (seeded) so the batch sees every disturbance at once.
pub fn envs(agent: Agent, seed: u64) -> Result<Vec<QuadEnv>, String> {
    let ideal = ideal_for(agent, Path::new("models"))?;
    Ok((0..N_ENVS)
        .map(|i| {
            let mut cfg = EnvConfig::training(agent);
            cfg.ideal = ideal.clone();
            let mut env = QuadEnv::new(cfg);
            env.set_wind_phase(env_seed(seed, i) % 140);
            if agent == Agent::Ser {
                // Its own stream per env (not the wind phase's value), fixed by the run's seed.
                env.sample_preferences(env_seed(seed ^ PREFERENCE_STREAM, i));
            }
            if let Some(w) = agent.fixed_preference() {
                env.observer_mut().preference = w;
            }
            env
        })
        .collect())
}

/// Salt separating the preference streams from the other per-env seeds.
const PREFERENCE_STREAM: u64 = 0x005e_50f9;

/// The commit the trainer was built from, for the model card: `MARQ_GIT_COMMIT` when a script froze
/// the binary at a known commit (scripts/train-all.sh), else the checkout's HEAD.
pub fn git_commit() -> String {
    if let Ok(c) = std::env::var("MARQ_GIT_COMMIT") {
        if !c.trim().is_empty() {
            return c.trim().to_string();
        }
    }
    std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}
