//! The named agents as training runs: which learner, which environment, what goes on the model card.
//! `policy train --agent NAME` is `train_config` + `envs` + `train::train`.

use crate::dynamics::LearnedDynamics;
use crate::env::{Agent, EnvConfig, IdealModel, QuadEnv};
use crate::ppo::{env_seed, Objectives, PpoConfig};
use crate::recurrent_ppo::RecurrentConfig;
use crate::train::{Algo, TrainConfig};
use autopilot::net::card::{ActionScaling, Arch, RewardWeights};
use autopilot::net::ModelCard;
use autopilot::Profile;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The flight profile's PPO early-stop KL (SB3's `target_kl`).
pub const FLIGHT_TARGET_KL: f32 = 0.02;

/// Environments per learner: 8 × 256 = SB3's 2048-step rollout for the MLP agents, 8 × 128 for the
/// LSTM (sb3-contrib's 128 steps per env).
pub const N_ENVS: usize = 8;

/// Whether `agent` can be trained in `profile`: the flight profile trains the product's planner,
/// the preference-conditioned `ser`, only.
pub fn check_profile(agent: Agent, profile: Profile) -> Result<(), String> {
    match profile {
        Profile::Physical => Ok(()),
        Profile::Flight if agent == Agent::Ser => Ok(()),
        Profile::Flight => Err(format!(
            "the flight profile trains the preference-conditioned planner only: use --agent ser (not {})",
            agent.name()
        )),
    }
}

/// What a training run trains: an agent, in a profile, with λ of the SER utility when given (the
/// preference agents' err weight: λ for `ser`, λ·w for `ser-wW`; default `SER_LAMBDA`, or the flight
/// task's λ).
#[derive(Clone, Debug, PartialEq)]
pub struct Run {
    pub agent: Agent,
    pub profile: Profile,
    pub lambda: Option<f64>,
    /// The flight task instead of its defaults (flight profile).
    pub task: Option<crate::flight_task::FlightTask>,
}

impl Run {
    pub fn new(agent: Agent, profile: Profile) -> Self {
        Run {
            agent,
            profile,
            lambda: None,
            task: None,
        }
    }

    /// The env configuration the run trains on.
    pub fn env(&self) -> EnvConfig {
        let mut cfg = match self.profile {
            Profile::Physical => EnvConfig::training(self.agent),
            Profile::Flight => EnvConfig::flight(),
        };
        if let (Some(t), Some(task)) = (&self.task, &mut cfg.task) {
            *task = t.clone();
            cfg.weights.err = t.lambda;
        }
        if let Some(l) = self.lambda {
            let w = self.agent.fixed_preference().unwrap_or(1.0);
            cfg.weights.err = l * w;
            if let Some(task) = &mut cfg.task {
                task.lambda = l;
            }
        }
        cfg
    }
}

/// The default model directory name of a run.
pub fn model_name(agent: Agent, profile: Profile, seed: u64) -> String {
    let base = match profile {
        Profile::Flight => "flight".to_string(),
        Profile::Physical => agent.name().to_string(),
    };
    if seed == 0 {
        base
    } else {
        format!("{base}-seed{seed}")
    }
}

/// The training run of `run`.
pub fn train_config(
    run: &Run,
    steps: u64,
    seed: u64,
    out: PathBuf,
    resume: bool,
    progress: bool,
) -> TrainConfig {
    let (agent, profile) = (run.agent, run.profile);
    let env = run.env();
    let layout = env.layout;
    let objectives = match agent {
        // SER: a vector critic, advantages combined with the episode's w only in the policy loss.
        Agent::Ser => Objectives::Vector {
            weights: [1.0, env.weights.err as f32],
            pref_obs_index: layout.preference_index(),
            normalized: profile == Profile::Flight,
        },
        Agent::SerFixed(_) => Objectives::Vector {
            weights: [1.0, agent.weights().err as f32],
            pref_obs_index: None,
            normalized: false,
        },
        _ => Objectives::Scalar,
    };
    let mut ppo = PpoConfig {
        seed,
        n_envs: N_ENVS,
        objectives,
        ..PpoConfig::default()
    };
    if profile == Profile::Flight {
        // Millions of steps at SB3's constant rate collapse the action noise and then take steps
        // of KL 0.1–0.3 per rollout (the flight planner got worse from 1M to 3M steps); a KL
        // stop and a rate annealed to 0 keep the late updates small.
        ppo.target_kl = Some(FLIGHT_TARGET_KL);
        ppo.anneal_lr_steps = Some(steps);
    }
    let algo = if agent.recurrent() {
        let mut c = RecurrentConfig::default();
        c.ppo.seed = seed;
        c.ppo.n_envs = N_ENVS;
        Algo::Lstm(c)
    } else {
        Algo::Mlp(ppo)
    };
    let (arch, lstm) = if agent.recurrent() {
        (Arch::Lstm, Some(256))
    } else {
        (Arch::Mlp, None)
    };
    let mut card = ModelCard::new(agent.name(), arch, layout.dim(), 4, &[64, 64], lstm);
    card.obs_layout = layout.names().iter().map(|s| s.to_string()).collect();
    card.action_scaling = ActionScaling::default();
    let w = env.weights;
    card.reward = RewardWeights {
        nav: w.nav as f32,
        err: w.err as f32,
        action: w.action as f32,
    };
    card.preference_input = agent == Agent::Ser;
    card.git_commit = git_commit();
    card.profile = profile;
    card.autopilot = Some(env.autopilot.clone());
    card.residual = env.residual;
    card.task = env
        .task
        .as_ref()
        .map(|t| serde_json::to_value(t).expect("a task serialises"));
    if agent.learned_ideal() {
        card.ideal_model = Some("../dynamics".into());
    }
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

/// The learner's environments: the profile's training setting, each env's wind schedule started at
/// a different phase (seeded) so the batch sees every disturbance at once, and in the flight
/// profile each env drawing its own episodes.
pub fn envs(run: &Run, seed: u64) -> Result<Vec<QuadEnv>, String> {
    let agent = run.agent;
    check_profile(agent, run.profile)?;
    if run.task.is_some() && run.profile != Profile::Flight {
        return Err("--task sets the flight profile's task: add --profile flight".into());
    }
    if run.lambda.is_some() && !matches!(agent, Agent::Ser | Agent::SerFixed(_)) {
        return Err(format!(
            "--lambda weighs the SER utility; {} has none (use ser or ser-wW)",
            agent.name()
        ));
    }
    let ideal = ideal_for(agent, Path::new("models"))?;
    Ok((0..N_ENVS)
        .map(|i| {
            let mut cfg = run.env();
            cfg.ideal = ideal.clone();
            let mut env = QuadEnv::new(cfg);
            env.set_wind_phase(env_seed(seed, i) % 140);
            env.seed_task(env_seed(seed ^ TASK_STREAM, i));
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

/// Salts separating the preference and task streams from the other per-env seeds.
const PREFERENCE_STREAM: u64 = 0x005e_50f9;
const TASK_STREAM: u64 = 0x7a5c_f117;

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
