//! The named agents as training runs: which learner, which environment, what goes on the model card.
//! `policy train --agent NAME` is `train_config` + `envs` + `train::train`.

use crate::dynamics::LearnedDynamics;
use flight::net::card::{ActionScaling, Arch, RewardWeights};
use flight::net::ModelCard;
use flight::Profile;
use learn::env::{Agent, EnvConfig, IdealModel, QuadEnv};
use learn::ppo::{Objectives, PpoConfig};
use learn::recurrent_ppo::RecurrentConfig;
pub use learn::seeding::{envs_from, make_env, seed_env};
use learn::train::{Algo, TrainConfig};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The flight profile's initial log standard deviation of the action noise (SB3's 0: σ = 1).
pub const FLIGHT_LOG_STD_INIT: f32 = -1.0;

/// The flight profile's PPO early-stop KL (SB3's `target_kl`).
pub const FLIGHT_TARGET_KL: f32 = 0.02;

/// Environments per learner: 8 × 256 = SB3's 2048-step rollout for the MLP agents, 8 × 128 for the
/// LSTM (sb3-contrib's 128 steps per env).
pub const N_ENVS: usize = 8;

/// Environments per learner in `profile` when a run sets none: the paper-code profile runs the
/// paper's one env (1 × 2048 steps per rollout, 1 × 128 for the LSTM, as SB3 and sb3-contrib with
/// one env), so its PID integrators and disturbance index carry over from episode to episode as
/// in the paper's.
pub fn n_envs(profile: Profile) -> usize {
    match profile {
        Profile::PaperCode => 1,
        _ => N_ENVS,
    }
}

/// The five agents of the paper's single-objective section.
pub const PAPER_AGENTS: [Agent; 5] = [
    Agent::Baseline,
    Agent::Dist,
    Agent::DistErr,
    Agent::DistErrU,
    Agent::Lstm,
];

/// Whether `agent` can be trained in `profile`: the flight profile trains the product's planner,
/// the preference-conditioned `ser`, only.
pub fn check_profile(agent: Agent, profile: Profile) -> Result<(), String> {
    match profile {
        Profile::Physical => Ok(()),
        Profile::PaperCode if PAPER_AGENTS.contains(&agent) => Ok(()),
        Profile::PaperCode => Err(format!(
            "the paper-code profile trains the paper's five agents: baseline, dist, dist-err, dist-err-u or lstm (not {})",
            agent.name()
        )),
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
    pub task: Option<learn::flight_task::FlightTask>,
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

    /// Whether the run's settings fit together (agent and profile, --task, --lambda).
    pub fn validate(&self) -> Result<(), String> {
        check_profile(self.agent, self.profile)?;
        if self.task.is_some() && self.profile != Profile::Flight {
            return Err("--task sets the flight profile's task: add --profile flight".into());
        }
        if let Some(b) = self.task.as_ref().and_then(|t| t.residual_base.as_ref()) {
            b.parse::<flight::classical::Classical>()
                .map_err(|e| format!("task.residual_base: {e}"))?;
        }
        if self.lambda.is_some() && !matches!(self.agent, Agent::Ser | Agent::SerFixed(_)) {
            return Err(format!(
                "--lambda weighs the SER utility; {} has none (use ser or ser-wW)",
                self.agent.name()
            ));
        }
        Ok(())
    }

    /// The env configuration the run trains on.
    pub fn env(&self) -> EnvConfig {
        let mut cfg = match self.profile {
            Profile::Physical => EnvConfig::training(self.agent),
            Profile::PaperCode => EnvConfig::paper_code(self.agent),
            Profile::Flight => EnvConfig::flight(),
        };
        if let (Some(t), Some(task)) = (&self.task, &mut cfg.task) {
            *task = t.clone();
            cfg.weights.err = t.lambda;
            cfg.residual = t.residual;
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
        Profile::PaperCode => format!("paper-code/{}", agent.name()),
    };
    if seed == 0 {
        base
    } else {
        format!("{base}-seed{seed}")
    }
}

/// What the critic learns for `agent` trained on `weights`: a vector critic for the SER agents
/// (advantages combined with the episode's w, or the member's fixed weight, only in the policy
/// loss), the scalar reward for the others.
pub fn objectives(
    agent: Agent,
    profile: Profile,
    layout: flight::Layout,
    weights: &learn::env::RewardWeights,
) -> Objectives {
    match agent {
        Agent::Ser => Objectives::Vector {
            weights: [weights.nav as f32, weights.err as f32],
            pref_obs_index: layout.preference_index(),
            normalized: profile == Profile::Flight,
        },
        // The member's weight is already in `weights.err` (λ·w).
        Agent::SerFixed(_) => Objectives::Vector {
            weights: [weights.nav as f32, weights.err as f32],
            pref_obs_index: None,
            normalized: false,
        },
        _ => Objectives::Scalar,
    }
}

/// The training run of `run` (its env's defaults, the profile's [`n_envs`]).
pub fn train_config(
    run: &Run,
    steps: u64,
    seed: u64,
    out: PathBuf,
    resume: bool,
    progress: bool,
) -> TrainConfig {
    let mut c = train_config_on(run, &run.env(), steps, seed, n_envs(run.profile), out);
    c.resume = resume;
    c.progress = progress;
    c
}

/// The training run of `run` on `env` with `n_envs` envs: the learner's defaults for the agent and
/// profile, and the card of what it trains.
pub fn train_config_on(
    run: &Run,
    env: &EnvConfig,
    steps: u64,
    seed: u64,
    n_envs: usize,
    out: PathBuf,
) -> TrainConfig {
    let (agent, profile) = (run.agent, run.profile);
    let layout = env.layout;
    let objectives = objectives(agent, profile, layout, &env.weights);
    let mut ppo = PpoConfig {
        seed,
        n_envs,
        objectives,
        bootstrap_timeouts: profile.bootstraps_timeouts(),
        ..PpoConfig::default()
    };
    if profile == Profile::PaperCode {
        // SB3's default 2048 steps per env per rollout, which the paper's one env ran.
        ppo.n_steps = 2048;
    }
    if profile == Profile::Flight {
        // Millions of steps at SB3's constant rate collapse the action noise and then take steps
        // of KL 0.1–0.3 per rollout (the flight planner got worse from 1M to 3M steps); a KL
        // stop and a rate annealed to 0 keep the late updates small.
        ppo.target_kl = Some(FLIGHT_TARGET_KL);
        ppo.anneal_lr_steps = Some(steps);
        // A residual on a planner that already arrives: SB3's unit noise (±0.5 m per axis) would
        // start the learner from a vehicle that crashes half its episodes.
        ppo.log_std_init = FLIGHT_LOG_STD_INIT;
    }
    let algo = if agent.recurrent() {
        let mut c = RecurrentConfig::default();
        c.ppo.seed = seed;
        c.ppo.n_envs = n_envs;
        c.ppo.bootstrap_timeouts = profile.bootstraps_timeouts();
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
    let exec = &env.autopilot.executor;
    card.action_scaling = ActionScaling {
        delta_m: exec.delta_m as f32,
        speed_scale: exec.speed_scale as f32,
        speed_offset: exec.speed_offset as f32,
    };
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
    card.residual_base = env.task.as_ref().and_then(|t| t.residual_base.clone());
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
        resume: false,
        overwrite: false,
        progress: false,
        stop: None,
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
    ideal_from(&models.join("dynamics")).map(Some)
}

/// The learned ideal-dynamics model in `dir` (the output of `policy fit-model`).
pub fn ideal_from(dir: &Path) -> Result<Arc<dyn IdealModel>, String> {
    let m = LearnedDynamics::load(dir).map_err(|e| {
        format!("{e}, or give another with --ideal-model DIR (ideal_model in a run file)")
    })?;
    Ok(Arc::new(m))
}

/// The learner's environments: the profile's training setting, each env's wind schedule started at
/// a different phase (seeded) so the batch sees every disturbance at once, and in the flight
/// profile each env drawing its own episodes. The profile's [`n_envs`] of them, no learned ideal
/// model (a run
/// that needs one, or other settings: `run_config::Settings::envs`).
pub fn envs(run: &Run, seed: u64) -> Result<Vec<QuadEnv>, String> {
    run.validate()?;
    if run.agent.learned_ideal() {
        return Err(format!(
            "{} needs its dynamics model: build the run with run_config::Settings",
            run.agent.name()
        ));
    }
    Ok(envs_from(
        run.agent,
        &run.env(),
        None,
        seed,
        n_envs(run.profile),
    ))
}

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
