//! PPO with separate tanh-MLP actor and critic — stable-baselines3's `PPO("MlpPolicy")`, CleanRL
//! style: the file reads top to bottom as config → networks → vectorised env → rollout → GAE →
//! minibatch loss and gradients → update loop. `n_envs = 1, n_steps = 2048` reproduces SB3's
//! defaults exactly (up to the RNG); the default here is 8 × 256, same buffer size.
//!
//! Determinism: one ChaCha8 stream (seeded from `seed`) drives initialisation, action noise
//! and minibatch permutations, always consumed on the calling thread in env order. Envs step in
//! parallel with rayon but their results are gathered in env order, and the actor and critic
//! gradients (computed in parallel) are combined in a fixed order, so a run is bit-identical
//! for a given seed and n_envs whatever the thread count (on one machine: sgemm picks its
//! kernel by CPU, so another CPU may round differently).
//!
//! The critic may be a vector critic (one value per objective, [`Objectives::Vector`]): GAE runs
//! per objective and the advantages are combined with the preference weight only for the
//! policy loss; each value head regresses its own return.

#![allow(clippy::needless_range_loop)] // index loops follow the equations

use crate::adam::{clip_coefficient, Adam};
use crate::env::Env;
use crate::init;
use crate::learner::{IterStats, Learner, LearnerState, RngState};
use autopilot::net::{self, io, Arch, Mlp, MlpWork, ModelCard, Tensors};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::time::Instant;

// ---------------------------------------------------------------------------------------------
// Configuration

/// What the critic predicts and how advantages are combined for the policy.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Objectives {
    /// One value head on `Step::reward`.
    Scalar,
    /// One value head per entry of `Step::objectives` ([R_nav, R_err]). The policy advantage is
    /// `weights[0]·A_nav + w·weights[1]·A_err` with w = `obs[pref_obs_index]` if given (a
    /// preference-conditioned policy: w is the weight on the action-error objective, as the
    /// autopilot's `SER_W`; w = 0 is navigation alone), else `weights[0]·A_nav + weights[1]·A_err`.
    /// With `normalized` the two weights are divided by their sum: each w's utility is scaled by
    /// a positive factor, which leaves its optimal policy unchanged but stops the high-w steps'
    /// larger advantages from drowning the low-w ones in a shared minibatch (without it the
    /// conditioned flight planner at w = 0 and 1 differed by a quarter of what two fixed-w
    /// policies did).
    Vector {
        weights: [f32; 2],
        pref_obs_index: Option<usize>,
        #[serde(default)]
        normalized: bool,
    },
}

impl Objectives {
    pub fn count(&self) -> usize {
        match self {
            Objectives::Scalar => 1,
            Objectives::Vector { .. } => 2,
        }
    }

    /// Per-objective rewards of a step, written into `out`.
    pub(crate) fn rewards(&self, reward: f32, objectives: [f32; 2], out: &mut [f32]) {
        match self {
            Objectives::Scalar => out[0] = reward,
            Objectives::Vector { .. } => out.copy_from_slice(&objectives),
        }
    }

    /// Weights that combine the per-objective advantages of a step taken on `obs`.
    pub(crate) fn weights(&self, obs: &[f32]) -> [f32; 2] {
        match *self {
            Objectives::Scalar => [1.0, 0.0],
            Objectives::Vector {
                weights,
                pref_obs_index: Some(i),
                normalized,
            } => {
                let w = obs.get(i).copied().unwrap_or(0.5);
                let c = [weights[0], w * weights[1]];
                let sum = c[0] + c[1];
                if normalized && sum > 0.0 {
                    [c[0] / sum, c[1] / sum]
                } else {
                    c
                }
            }
            Objectives::Vector { weights, .. } => weights,
        }
    }
}

/// PPO's settings; the defaults are stable-baselines3's (reference/rl.md §1.1), with 8 envs × 256
/// steps standing in for SB3's 1 env × 2048.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PpoConfig {
    /// Seeds the initial weights, the minibatch shuffles and the action noise.
    pub seed: u64,
    /// Environments stepped per rollout (in parallel).
    pub n_envs: usize,
    /// Steps per env per rollout; the buffer holds n_envs × n_steps.
    pub n_steps: usize,
    /// Transitions per gradient step.
    pub batch_size: usize,
    /// Passes over each rollout.
    pub n_epochs: usize,
    /// Adam's step size (before annealing).
    pub learning_rate: f32,
    /// Discount γ.
    pub gamma: f32,
    /// GAE's λ (bias–variance trade of the advantage).
    pub gae_lambda: f32,
    /// The probability-ratio clip ε of the surrogate objective.
    pub clip_range: f32,
    /// Weight of the entropy bonus.
    pub ent_coef: f32,
    /// Weight of the value loss.
    pub vf_coef: f32,
    /// Global gradient-norm clip.
    pub max_grad_norm: f32,
    /// Normalise the advantages per minibatch (SB3 does).
    pub normalize_advantage: bool,
    /// On `truncated` (and not `terminated`): reward += γ·V(final obs), as SB3 does.
    pub bootstrap_timeouts: bool,
    /// Tanh layers of actor and critic (separate networks).
    pub hidden: Vec<usize>,
    /// Initial log standard deviation of the Gaussian actions.
    pub log_std_init: f32,
    /// A scalar reward, or a vector of objectives combined with a (preference) weight.
    pub objectives: Objectives,
    /// Stop a rollout's epochs once a minibatch's approximate KL exceeds 1.5 × this (SB3's
    /// `target_kl`); `None`: always run every epoch (SB3's default).
    pub target_kl: Option<f32>,
    /// Anneal the learning rate linearly to 0 over this many env steps (CleanRL's `anneal_lr`);
    /// `None`: constant (SB3's default).
    pub anneal_lr_steps: Option<u64>,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            seed: 0,
            n_envs: 8,
            n_steps: 256,
            batch_size: 64,
            n_epochs: 10,
            learning_rate: 3e-4,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip_range: 0.2,
            ent_coef: 0.0,
            vf_coef: 0.5,
            max_grad_norm: 0.5,
            normalize_advantage: true,
            bootstrap_timeouts: true,
            hidden: vec![64, 64],
            log_std_init: 0.0,
            objectives: Objectives::Scalar,
            target_kl: None,
            anneal_lr_steps: None,
        }
    }
}

impl PpoConfig {
    /// The learning rate after `timesteps` env steps (annealed when asked).
    pub fn learning_rate_at(&self, timesteps: u64) -> f32 {
        match self.anneal_lr_steps {
            Some(n) => {
                let done = (timesteps as f64 / n.max(1) as f64).min(1.0);
                self.learning_rate * (1.0 - done) as f32
            }
            None => self.learning_rate,
        }
    }

    /// A minibatch moved the policy too far: stop this rollout's epochs (SB3's 1.5 × target_kl).
    pub fn kl_exceeded(&self, approx_kl: f64) -> bool {
        self.target_kl.is_some_and(|t| approx_kl > 1.5 * t as f64)
    }
}

/// Seed of env `i` of a run seeded `seed` (SplitMix64 of both), for callers building the envs.
pub fn env_seed(seed: u64, i: usize) -> u64 {
    let mut z = seed ^ (i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

// ---------------------------------------------------------------------------------------------
// Networks: Gaussian actor with state-independent log-std, critic with one head per objective.

pub struct MlpAgent {
    pub actor: Mlp,
    pub critic: Mlp,
    pub log_std: Vec<f32>,
    pub adam: Adam,
    actor_ws: MlpWork,
    critic_ws: MlpWork,
    g_actor: Vec<f32>,
    g_log_std: Vec<f32>,
    g_critic: Vec<f32>,
    dmean: Vec<f32>,
    dvalue: Vec<f32>,
}

/// Names of the optimiser's parameter groups, in update order.
pub const MLP_GROUPS: [&str; 3] = [net::ACTOR, net::LOG_STD, net::CRITIC];

impl MlpAgent {
    /// SB3's `ortho_init`: gains √2 (hidden), 0.01 (action mean), 1 (value), zero biases.
    pub fn new(obs_dim: usize, act_dim: usize, cfg: &PpoConfig, rng: &mut ChaCha8Rng) -> Self {
        let sizes = |out: usize| [&[obs_dim][..], &cfg.hidden, &[out]].concat();
        let mut actor = Mlp::new(&sizes(act_dim));
        let mut critic = Mlp::new(&sizes(cfg.objectives.count()));
        init::init_mlp(&mut actor, std::f32::consts::SQRT_2, 0.01, rng);
        init::init_mlp(&mut critic, std::f32::consts::SQRT_2, 1.0, rng);
        let adam = Adam::new(
            &[actor.n_params(), act_dim, critic.n_params()],
            cfg.learning_rate,
        );
        MlpAgent {
            g_actor: vec![0.0; actor.n_params()],
            g_log_std: vec![0.0; act_dim],
            g_critic: vec![0.0; critic.n_params()],
            actor,
            critic,
            log_std: vec![cfg.log_std_init; act_dim],
            adam,
            actor_ws: MlpWork::default(),
            critic_ws: MlpWork::default(),
            dmean: Vec::new(),
            dvalue: Vec::new(),
        }
    }

    pub fn act_dim(&self) -> usize {
        self.log_std.len()
    }

    /// The model file's tensors (what `autopilot::net::Policy` loads).
    pub fn tensors(&self) -> Tensors {
        let mut t = Tensors::new();
        io::put_mlp(&mut t, net::ACTOR, &self.actor);
        io::put_mlp(&mut t, net::CRITIC, &self.critic);
        t.insert(net::LOG_STD, vec![self.log_std.len()], self.log_std.clone());
        t
    }

    fn load_tensors(&mut self, t: &Tensors) -> Result<(), String> {
        self.actor = io::get_mlp(t, net::ACTOR, self.actor.sizes()).map_err(|e| e.to_string())?;
        self.critic =
            io::get_mlp(t, net::CRITIC, self.critic.sizes()).map_err(|e| e.to_string())?;
        self.log_std = t
            .expect(net::LOG_STD, &[self.log_std.len()])
            .map_err(|e| e.to_string())?
            .to_vec();
        Ok(())
    }

    /// One PPO gradient step on a minibatch: actor and critic passes in parallel, global-norm
    /// clipping over all parameters, Adam.
    pub fn update_minibatch(&mut self, mb: &Minibatch, cfg: &PpoConfig) -> MinibatchStats {
        let MlpAgent {
            actor,
            critic,
            log_std,
            adam,
            actor_ws,
            critic_ws,
            g_actor,
            g_log_std,
            g_critic,
            dmean,
            dvalue,
        } = self;
        let (pg, value_loss) = rayon::join(
            || {
                g_actor.fill(0.0);
                g_log_std.fill(0.0);
                let mean = actor.forward(&mb.obs, mb.len, actor_ws);
                dmean.resize(mean.len(), 0.0);
                let pg = policy_loss_grad(
                    mean,
                    log_std,
                    mb,
                    cfg.clip_range,
                    cfg.ent_coef,
                    dmean,
                    g_log_std,
                );
                actor.backward(&mb.obs, actor_ws, dmean, g_actor, None);
                pg
            },
            || {
                g_critic.fill(0.0);
                let values = critic.forward(&mb.obs, mb.len, critic_ws);
                dvalue.resize(values.len(), 0.0);
                let vl = value_loss_grad(values, &mb.returns, cfg.vf_coef, dvalue);
                critic.backward(&mb.obs, critic_ws, dvalue, g_critic, None);
                vl
            },
        );
        let (_, coef) = clip_coefficient(&[g_actor, g_log_std, g_critic], cfg.max_grad_norm);
        adam.step_scaled(
            &mut [actor.params_mut(), log_std, critic.params_mut()],
            &[g_actor, g_log_std, g_critic],
            coef,
        );
        MinibatchStats { pg, value_loss }
    }

    /// Total PPO loss of a minibatch at the current parameters (for gradient checks).
    pub fn loss(&mut self, mb: &Minibatch, cfg: &PpoConfig) -> f64 {
        let mean = self
            .actor
            .forward(&mb.obs, mb.len, &mut self.actor_ws)
            .to_vec();
        let mut dm = vec![0.0; mean.len()];
        let mut dl = vec![0.0; self.log_std.len()];
        let pg = policy_loss_grad(
            &mean,
            &self.log_std,
            mb,
            cfg.clip_range,
            cfg.ent_coef,
            &mut dm,
            &mut dl,
        );
        let values = self
            .critic
            .forward(&mb.obs, mb.len, &mut self.critic_ws)
            .to_vec();
        let mut dv = vec![0.0; values.len()];
        let vl = value_loss_grad(&values, &mb.returns, cfg.vf_coef, &mut dv);
        pg.loss - cfg.ent_coef as f64 * pg.entropy + cfg.vf_coef as f64 * vl
    }

    /// ∂loss/∂(actor, log_std, critic) of a minibatch without updating (for gradient checks).
    pub fn gradients(&mut self, mb: &Minibatch, cfg: &PpoConfig) -> [Vec<f32>; 3] {
        let mean = self
            .actor
            .forward(&mb.obs, mb.len, &mut self.actor_ws)
            .to_vec();
        let mut dm = vec![0.0; mean.len()];
        let mut gl = vec![0.0; self.log_std.len()];
        policy_loss_grad(
            &mean,
            &self.log_std,
            mb,
            cfg.clip_range,
            cfg.ent_coef,
            &mut dm,
            &mut gl,
        );
        let mut ga = vec![0.0; self.actor.n_params()];
        self.actor
            .backward(&mb.obs, &mut self.actor_ws, &dm, &mut ga, None);
        let values = self
            .critic
            .forward(&mb.obs, mb.len, &mut self.critic_ws)
            .to_vec();
        let mut dv = vec![0.0; values.len()];
        value_loss_grad(&values, &mb.returns, cfg.vf_coef, &mut dv);
        let mut gc = vec![0.0; self.critic.n_params()];
        self.critic
            .backward(&mb.obs, &mut self.critic_ws, &dv, &mut gc, None);
        [ga, gl, gc]
    }
}

// ---------------------------------------------------------------------------------------------
// Vectorised environments: parallel steps, auto-reset, episode statistics.

pub(crate) struct Outcome {
    pub reward: f32,
    pub objectives: [f32; 2],
    pub done: bool,
    /// The final observation when the episode was cut by its time limit (to bootstrap from).
    pub timeout_obs: Option<Vec<f32>>,
}

pub(crate) struct VecEnv<E> {
    pub envs: Vec<E>,
    pub obs_dim: usize,
    pub act_dim: usize,
    /// Current observation of every env, `[n_envs×obs_dim]`.
    pub obs: Vec<f32>,
    /// `obs` is the first of its episode.
    pub episode_start: Vec<bool>,
    ep_return: Vec<f64>,
    pub recent: VecDeque<f64>,
    pub episodes: u64,
}

impl<E: Env> VecEnv<E> {
    pub fn new(mut envs: Vec<E>) -> Result<Self, String> {
        let first = envs.first().ok_or("at least one env is needed")?;
        let (obs_dim, act_dim) = (first.obs_dim(), first.act_dim());
        if envs
            .iter()
            .any(|e| e.obs_dim() != obs_dim || e.act_dim() != act_dim)
        {
            return Err("all envs must have the same observation and action sizes".into());
        }
        let mut obs = Vec::with_capacity(envs.len() * obs_dim);
        for e in envs.iter_mut() {
            let o = e.reset();
            if o.len() != obs_dim {
                return Err(format!(
                    "env reset returned {} values, obs_dim is {obs_dim}",
                    o.len()
                ));
            }
            obs.extend(o);
        }
        let n = envs.len();
        Ok(VecEnv {
            envs,
            obs_dim,
            act_dim,
            obs,
            episode_start: vec![true; n],
            ep_return: vec![0.0; n],
            recent: VecDeque::new(),
            episodes: 0,
        })
    }

    pub fn restart(&mut self) {
        for (e, o) in self
            .envs
            .iter_mut()
            .zip(self.obs.chunks_exact_mut(self.obs_dim))
        {
            o.copy_from_slice(&e.reset());
        }
        self.episode_start.fill(true);
        self.ep_return.fill(0.0);
    }

    pub fn mean_return(&self) -> Option<f64> {
        (!self.recent.is_empty())
            .then(|| self.recent.iter().sum::<f64>() / self.recent.len() as f64)
    }

    /// Steps every env with `clip(actions, −1, 1)` (actions `[n_envs×act_dim]`, unclipped),
    /// resets finished ones, and returns the outcomes in env order.
    pub fn step(&mut self, actions: &[f32]) -> Vec<Outcome> {
        let (od, ad) = (self.obs_dim, self.act_dim);
        let results: Vec<_> = self
            .envs
            .par_iter_mut()
            .zip(actions.par_chunks(ad))
            .map(|(env, a)| {
                let clipped: Vec<f32> = a.iter().map(|v| v.clamp(-1.0, 1.0)).collect();
                let step = env.step(&clipped);
                let next = (step.terminated || step.truncated).then(|| env.reset());
                (step, next)
            })
            .collect();
        let mut out = Vec::with_capacity(results.len());
        for (i, (step, next)) in results.into_iter().enumerate() {
            let done = step.terminated || step.truncated;
            self.ep_return[i] += step.reward as f64;
            let obs = next.unwrap_or_else(|| step.obs.clone());
            assert_eq!(
                obs.len(),
                od,
                "env {i} returned an observation of the wrong size"
            );
            self.obs[i * od..(i + 1) * od].copy_from_slice(&obs);
            self.episode_start[i] = done;
            if done {
                self.recent
                    .push_back(std::mem::take(&mut self.ep_return[i]));
                if self.recent.len() > 100 {
                    self.recent.pop_front();
                }
                self.episodes += 1;
            }
            let timeout_obs = (step.truncated && !step.terminated).then_some(step.obs);
            out.push(Outcome {
                reward: step.reward,
                objectives: step.objectives,
                done,
                timeout_obs,
            });
        }
        out
    }
}

// ---------------------------------------------------------------------------------------------
// Diagonal Gaussian policy: log-probabilities summed over action dimensions.

const HALF_LN_2PI: f32 = 0.918_938_5;

pub(crate) fn log_prob(mean: &[f32], log_std: &[f32], a: &[f32]) -> f32 {
    let mut lp = 0.0;
    for ((m, ls), a) in mean.iter().zip(log_std).zip(a) {
        let var = (ls.exp()) * (ls.exp());
        lp += -((a - m) * (a - m)) / (2.0 * var) - ls - HALF_LN_2PI;
    }
    lp
}

/// Samples `a = μ + σ·ε` for every row of `mean`, writing actions and their log-probabilities.
pub(crate) fn sample_actions(
    mean: &[f32],
    log_std: &[f32],
    rng: &mut ChaCha8Rng,
    actions: &mut [f32],
    logp: &mut [f32],
) {
    let ad = log_std.len();
    for (r, (m, a)) in mean
        .chunks_exact(ad)
        .zip(actions.chunks_exact_mut(ad))
        .enumerate()
    {
        for j in 0..ad {
            a[j] = m[j] + log_std[j].exp() * init::normal(rng);
        }
        logp[r] = log_prob(m, log_std, a);
    }
}

// ---------------------------------------------------------------------------------------------
// Rollout buffer, time-major `[n_steps×n_envs]`, and GAE per objective.

pub(crate) struct Buffer {
    pub n_steps: usize,
    pub n_envs: usize,
    pub n_obj: usize,
    pub obs: Vec<f32>,
    pub actions: Vec<f32>,
    pub logp: Vec<f32>,
    pub values: Vec<f32>,
    pub rewards: Vec<f32>,
    pub episode_start: Vec<bool>,
    /// Objective weights of each step (for the combined advantage).
    pub weights: Vec<[f32; 2]>,
    pub advantages: Vec<f32>,
    pub returns: Vec<f32>,
    /// Σ_k w_k·A_k, what the policy loss uses.
    pub combined_adv: Vec<f32>,
}

impl Buffer {
    pub fn new(
        n_steps: usize,
        n_envs: usize,
        obs_dim: usize,
        act_dim: usize,
        n_obj: usize,
    ) -> Self {
        let n = n_steps * n_envs;
        Buffer {
            n_steps,
            n_envs,
            n_obj,
            obs: vec![0.0; n * obs_dim],
            actions: vec![0.0; n * act_dim],
            logp: vec![0.0; n],
            values: vec![0.0; n * n_obj],
            rewards: vec![0.0; n * n_obj],
            episode_start: vec![false; n],
            weights: vec![[1.0, 0.0]; n],
            advantages: vec![0.0; n * n_obj],
            returns: vec![0.0; n * n_obj],
            combined_adv: vec![0.0; n],
        }
    }

    /// Generalised advantage estimation (SB3's `compute_returns_and_advantage`), per objective.
    /// `last_values [n_envs×n_obj]` are V of the observations after the rollout and
    /// `last_start` whether those begin a new episode.
    pub fn compute_gae(
        &mut self,
        last_values: &[f32],
        last_start: &[bool],
        gamma: f32,
        lambda: f32,
    ) {
        let (t_len, n, k) = (self.n_steps, self.n_envs, self.n_obj);
        for e in 0..n {
            for o in 0..k {
                let mut last_gae = 0.0f32;
                for t in (0..t_len).rev() {
                    let (next_nonterminal, next_value) = if t == t_len - 1 {
                        (
                            if last_start[e] { 0.0 } else { 1.0 },
                            last_values[e * k + o],
                        )
                    } else {
                        (
                            if self.episode_start[(t + 1) * n + e] {
                                0.0
                            } else {
                                1.0
                            },
                            self.values[((t + 1) * n + e) * k + o],
                        )
                    };
                    let i = (t * n + e) * k + o;
                    let delta =
                        self.rewards[i] + gamma * next_value * next_nonterminal - self.values[i];
                    last_gae = delta + gamma * lambda * next_nonterminal * last_gae;
                    self.advantages[i] = last_gae;
                    self.returns[i] = last_gae + self.values[i];
                }
            }
        }
        for p in 0..t_len * n {
            let w = self.weights[p];
            self.combined_adv[p] = (0..k).map(|o| w[o] * self.advantages[p * k + o]).sum();
        }
    }

    /// 1 − Var(R − V)/Var(R) over the buffer (all objectives pooled).
    pub fn explained_variance(&self) -> f64 {
        let var = |x: &mut dyn Iterator<Item = f64>| {
            let v: Vec<f64> = x.collect();
            let m = v.iter().sum::<f64>() / v.len() as f64;
            v.iter().map(|a| (a - m).powi(2)).sum::<f64>() / v.len() as f64
        };
        let vr = var(&mut self.returns.iter().map(|&r| r as f64));
        if vr == 0.0 {
            return f64::NAN;
        }
        1.0 - var(&mut self
            .returns
            .iter()
            .zip(&self.values)
            .map(|(&r, &v)| (r - v) as f64))
            / vr
    }
}

// ---------------------------------------------------------------------------------------------
// Minibatch losses and their gradients (hand-derived; checked against finite differences).

/// A minibatch gathered from the buffer, rows contiguous.
#[derive(Clone, Debug, Default)]
pub struct Minibatch {
    pub len: usize,
    pub obs: Vec<f32>,
    pub actions: Vec<f32>,
    pub logp_old: Vec<f32>,
    /// Combined advantages, normalised per minibatch when the config says so.
    pub advantages: Vec<f32>,
    /// `[len×n_obj]`.
    pub returns: Vec<f32>,
}

#[derive(Clone, Copy, Debug, Default)]
pub struct PgStats {
    pub loss: f64,
    pub entropy: f64,
    pub approx_kl: f64,
    pub clip_fraction: f64,
}

#[derive(Clone, Copy, Debug, Default)]
pub struct MinibatchStats {
    pub pg: PgStats,
    pub value_loss: f64,
}

/// (A − mean)/(std + 1e-8) with the unbiased std, as SB3 (skipped for a single sample).
pub(crate) fn normalize(adv: &mut [f32]) {
    if adv.len() < 2 {
        return;
    }
    let n = adv.len() as f64;
    let mean = adv.iter().map(|&a| a as f64).sum::<f64>() / n;
    let std = (adv.iter().map(|&a| (a as f64 - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    adv.iter_mut()
        .for_each(|a| *a = ((*a as f64 - mean) / (std + 1e-8)) as f32);
}

/// Clipped surrogate `−mean(min(A·r, A·clip(r, 1±ε)))` and entropy bonus. Writes
/// ∂loss/∂mean into `dmean` and adds ∂loss/∂log_std into `dlog_std`.
pub fn policy_loss_grad(
    mean: &[f32],
    log_std: &[f32],
    mb: &Minibatch,
    clip_range: f32,
    ent_coef: f32,
    dmean: &mut [f32],
    dlog_std: &mut [f32],
) -> PgStats {
    let ad = log_std.len();
    let b = mb.len as f32;
    let eps = clip_range;
    let inv_var: Vec<f32> = log_std.iter().map(|l| 1.0 / (l.exp() * l.exp())).collect();
    let mut st = PgStats::default();
    for i in 0..mb.len {
        let (m, a) = (
            &mean[i * ad..(i + 1) * ad],
            &mb.actions[i * ad..(i + 1) * ad],
        );
        let lp = log_prob(m, log_std, a);
        let log_ratio = lp - mb.logp_old[i];
        let ratio = log_ratio.exp();
        let adv = mb.advantages[i];
        let clipped = ratio.clamp(1.0 - eps, 1.0 + eps);
        let (s1, s2) = (adv * ratio, adv * clipped);
        st.loss -= s1.min(s2) as f64;
        st.approx_kl += ((ratio - 1.0) - log_ratio) as f64;
        st.clip_fraction += ((ratio - 1.0).abs() > eps) as u8 as f64;
        // torch.min splits the gradient on ties; clamp passes it only inside [1−ε, 1+ε].
        let inside = (1.0 - eps..=1.0 + eps).contains(&ratio);
        let g = -adv / b;
        let d_ratio = if s1 < s2 {
            g
        } else if s1 > s2 {
            if inside {
                g
            } else {
                0.0
            }
        } else if inside {
            g
        } else {
            0.5 * g
        };
        let d_logp = d_ratio * ratio;
        for j in 0..ad {
            let z = a[j] - m[j];
            dmean[i * ad + j] = d_logp * z * inv_var[j];
            dlog_std[j] += d_logp * (z * z * inv_var[j] - 1.0);
        }
    }
    // Entropy of a diagonal Gaussian: Σ_j (½ + ½ln 2π + log σ_j), the same for every row.
    st.entropy = log_std
        .iter()
        .map(|&l| (0.5 + HALF_LN_2PI + l) as f64)
        .sum();
    for d in dlog_std.iter_mut() {
        *d -= ent_coef;
    }
    let n = mb.len as f64;
    st.loss /= n;
    st.approx_kl /= n;
    st.clip_fraction /= n;
    st
}

/// MSE between values and returns (mean over all entries); writes vf_coef·∂MSE/∂V into `dv`.
pub fn value_loss_grad(values: &[f32], returns: &[f32], vf_coef: f32, dv: &mut [f32]) -> f64 {
    let n = values.len() as f32;
    let mut loss = 0.0f64;
    for ((d, &v), &r) in dv.iter_mut().zip(values).zip(returns) {
        loss += ((v - r) as f64).powi(2);
        *d = vf_coef * 2.0 * (v - r) / n;
    }
    loss / n as f64
}

// ---------------------------------------------------------------------------------------------
// The learner: rollout, GAE, epochs of shuffled minibatches.

pub struct Ppo<E: Env> {
    pub cfg: PpoConfig,
    pub agent: MlpAgent,
    rng: ChaCha8Rng,
    venv: VecEnv<E>,
    buf: Buffer,
    mb: Minibatch,
    timesteps: u64,
    iterations: u64,
}

impl<E: Env> Ppo<E> {
    /// Builds the learner; `envs.len()` must equal `cfg.n_envs` (build env `i` with
    /// [`env_seed`]`(cfg.seed, i)` to let the one seed drive everything).
    pub fn new(cfg: PpoConfig, envs: Vec<E>) -> Result<Self, String> {
        if envs.len() != cfg.n_envs {
            return Err(format!(
                "{} envs given, config says n_envs = {}",
                envs.len(),
                cfg.n_envs
            ));
        }
        if cfg.batch_size == 0 || cfg.n_steps == 0 || cfg.n_epochs == 0 {
            return Err("n_steps, batch_size and n_epochs must be positive".into());
        }
        let venv = VecEnv::new(envs)?;
        if let Objectives::Vector {
            pref_obs_index: Some(i),
            ..
        } = cfg.objectives
        {
            if i >= venv.obs_dim {
                return Err(format!(
                    "pref_obs_index {i} is outside the {}-d observation",
                    venv.obs_dim
                ));
            }
        }
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let agent = MlpAgent::new(venv.obs_dim, venv.act_dim, &cfg, &mut rng);
        let buf = Buffer::new(
            cfg.n_steps,
            cfg.n_envs,
            venv.obs_dim,
            venv.act_dim,
            cfg.objectives.count(),
        );
        Ok(Ppo {
            cfg,
            agent,
            rng,
            venv,
            buf,
            mb: Minibatch::default(),
            timesteps: 0,
            iterations: 0,
        })
    }

    /// Fills the buffer with `n_steps` steps of every env, then computes advantages.
    fn collect_rollout(&mut self) {
        let (n, od, ad, k) = (
            self.cfg.n_envs,
            self.venv.obs_dim,
            self.venv.act_dim,
            self.buf.n_obj,
        );
        let mut actions = vec![0.0; n * ad];
        let mut logp = vec![0.0; n];
        let mut ws = MlpWork::default();
        for t in 0..self.cfg.n_steps {
            let rows = t * n..(t + 1) * n;
            self.buf.obs[rows.start * od..rows.end * od].copy_from_slice(&self.venv.obs);
            self.buf.episode_start[rows.clone()].copy_from_slice(&self.venv.episode_start);
            for (e, o) in self.venv.obs.chunks_exact(od).enumerate() {
                self.buf.weights[rows.start + e] = self.cfg.objectives.weights(o);
            }
            let values = self.agent.critic.forward(&self.venv.obs, n, &mut ws);
            self.buf.values[rows.start * k..rows.end * k].copy_from_slice(values);
            let mean = self.agent.actor.forward(&self.venv.obs, n, &mut ws);
            sample_actions(
                mean,
                &self.agent.log_std,
                &mut self.rng,
                &mut actions,
                &mut logp,
            );
            self.buf.actions[rows.start * ad..rows.end * ad].copy_from_slice(&actions);
            self.buf.logp[rows.clone()].copy_from_slice(&logp);

            let outcomes = self.venv.step(&actions);
            for (e, out) in outcomes.iter().enumerate() {
                let r = &mut self.buf.rewards[(rows.start + e) * k..(rows.start + e + 1) * k];
                self.cfg.objectives.rewards(out.reward, out.objectives, r);
                if let (Some(final_obs), true) = (&out.timeout_obs, self.cfg.bootstrap_timeouts) {
                    let v = self.agent.critic.forward(final_obs, 1, &mut ws);
                    r.iter_mut()
                        .zip(v)
                        .for_each(|(r, v)| *r += self.cfg.gamma * v);
                }
            }
        }
        let last_values = self
            .agent
            .critic
            .forward(&self.venv.obs, n, &mut ws)
            .to_vec();
        self.buf.compute_gae(
            &last_values,
            &self.venv.episode_start,
            self.cfg.gamma,
            self.cfg.gae_lambda,
        );
        self.timesteps += (n * self.cfg.n_steps) as u64;
    }

    /// Copies the samples `ids` (env-major flat indices, as SB3 flattens its buffer) into `mb`.
    fn gather(&mut self, ids: &[usize]) {
        let (n, t_len, od, ad, k) = (
            self.cfg.n_envs,
            self.cfg.n_steps,
            self.venv.obs_dim,
            self.venv.act_dim,
            self.buf.n_obj,
        );
        let mb = &mut self.mb;
        mb.len = ids.len();
        for v in [
            &mut mb.obs,
            &mut mb.actions,
            &mut mb.logp_old,
            &mut mb.advantages,
            &mut mb.returns,
        ] {
            v.clear();
        }
        for &id in ids {
            let p = (id % t_len) * n + id / t_len;
            mb.obs
                .extend_from_slice(&self.buf.obs[p * od..(p + 1) * od]);
            mb.actions
                .extend_from_slice(&self.buf.actions[p * ad..(p + 1) * ad]);
            mb.logp_old.push(self.buf.logp[p]);
            mb.advantages.push(self.buf.combined_adv[p]);
            mb.returns
                .extend_from_slice(&self.buf.returns[p * k..(p + 1) * k]);
        }
        if self.cfg.normalize_advantage {
            normalize(&mut mb.advantages);
        }
    }

    fn update(&mut self) -> IterStats {
        let total = self.cfg.n_envs * self.cfg.n_steps;
        let mut ids: Vec<usize> = (0..total).collect();
        let mut st = IterStats::default();
        let mut count = 0.0;
        self.agent.adam.lr = self.cfg.learning_rate_at(self.timesteps);
        'epochs: for _ in 0..self.cfg.n_epochs {
            ids.shuffle(&mut self.rng);
            for chunk in ids.clone().chunks(self.cfg.batch_size) {
                self.gather(chunk);
                let m = self.agent.update_minibatch(&self.mb, &self.cfg);
                st.pg_loss += m.pg.loss;
                st.value_loss += m.value_loss;
                st.entropy += m.pg.entropy;
                st.approx_kl += m.pg.approx_kl;
                st.clip_fraction += m.pg.clip_fraction;
                count += 1.0;
                if self.cfg.kl_exceeded(m.pg.approx_kl) {
                    break 'epochs;
                }
            }
        }
        for v in [
            &mut st.pg_loss,
            &mut st.value_loss,
            &mut st.entropy,
            &mut st.approx_kl,
            &mut st.clip_fraction,
        ] {
            *v /= count;
        }
        st.explained_variance = self.buf.explained_variance();
        st
    }
}

impl<E: Env> Learner for Ppo<E> {
    fn iterate(&mut self) -> IterStats {
        let t0 = Instant::now();
        self.collect_rollout();
        let t1 = Instant::now();
        let mut st = self.update();
        self.iterations += 1;
        st.rollout_s = (t1 - t0).as_secs_f64();
        st.update_s = t1.elapsed().as_secs_f64();
        st.timesteps = self.timesteps;
        st.iteration = self.iterations;
        st.mean_return = self.venv.mean_return();
        st.episodes = self.venv.episodes;
        st.std = self
            .agent
            .log_std
            .iter()
            .map(|l| l.exp() as f64)
            .sum::<f64>()
            / self.agent.act_dim() as f64;
        st
    }

    fn timesteps(&self) -> u64 {
        self.timesteps
    }

    fn model(&self) -> (ModelCard, Tensors) {
        let mut card = ModelCard::new(
            "",
            Arch::Mlp,
            self.venv.obs_dim,
            self.venv.act_dim,
            &self.cfg.hidden,
            None,
        );
        card.n_objectives = self.buf.n_obj;
        card.seed = self.cfg.seed;
        card.n_envs = self.cfg.n_envs;
        card.steps = self.timesteps;
        (card, self.agent.tensors())
    }

    fn save_state(&self) -> (Tensors, LearnerState) {
        let mut t = self.agent.tensors();
        save_adam(&mut t, &self.agent.adam, &MLP_GROUPS);
        let state = LearnerState {
            algo: "ppo".into(),
            seed: self.cfg.seed,
            n_envs: self.cfg.n_envs,
            timesteps: self.timesteps,
            iterations: self.iterations,
            adam_t: self.agent.adam.t,
            rng: RngState::of(&self.rng),
            episodes: self.venv.episodes,
            recent_returns: self.venv.recent.iter().copied().collect(),
        };
        (t, state)
    }

    fn load_state(&mut self, t: &Tensors, s: &LearnerState) -> Result<(), String> {
        if s.algo != "ppo" || s.seed != self.cfg.seed || s.n_envs != self.cfg.n_envs {
            return Err(format!(
                "checkpoint is {} seed {} n_envs {}, this run is ppo seed {} n_envs {}",
                s.algo, s.seed, s.n_envs, self.cfg.seed, self.cfg.n_envs
            ));
        }
        self.agent.load_tensors(t)?;
        load_adam(t, &mut self.agent.adam, &MLP_GROUPS, s.adam_t)?;
        self.rng = s.rng.restore()?;
        self.timesteps = s.timesteps;
        self.iterations = s.iterations;
        self.venv.episodes = s.episodes;
        self.venv.recent = s.recent_returns.iter().copied().collect();
        self.venv.restart();
        Ok(())
    }
}

/// Adam moments go into the checkpoint as `adam.m.{group}` / `adam.v.{group}`.
pub(crate) fn save_adam(t: &mut Tensors, adam: &Adam, groups: &[&str]) {
    for (g, name) in groups.iter().enumerate() {
        t.insert(
            format!("adam.m.{name}"),
            vec![adam.m[g].len()],
            adam.m[g].clone(),
        );
        t.insert(
            format!("adam.v.{name}"),
            vec![adam.v[g].len()],
            adam.v[g].clone(),
        );
    }
}

pub(crate) fn load_adam(
    t: &Tensors,
    adam: &mut Adam,
    groups: &[&str],
    step: u64,
) -> Result<(), String> {
    for (g, name) in groups.iter().enumerate() {
        let n = adam.m[g].len();
        adam.m[g] = t
            .expect(&format!("adam.m.{name}"), &[n])
            .map_err(|e| e.to_string())?
            .to_vec();
        adam.v[g] = t
            .expect(&format!("adam.v.{name}"), &[n])
            .map_err(|e| e.to_string())?
            .to_vec();
    }
    adam.t = step;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_envs::{PointMass, POINT_MASS_STEPS};
    use crate::train::evaluate;
    use autopilot::net::Policy;

    fn small_minibatch(
        agent: &mut MlpAgent,
        len: usize,
        obs_dim: usize,
        n_obj: usize,
    ) -> Minibatch {
        let ad = agent.act_dim();
        let f = |n: usize, k: f32| {
            (0..n)
                .map(|i| (i as f32 * k + 0.3).sin())
                .collect::<Vec<f32>>()
        };
        let obs = f(len * obs_dim, 0.77);
        let actions = f(len * ad, 1.31);
        let mut ws = MlpWork::default();
        let mean = agent.actor.forward(&obs, len, &mut ws).to_vec();
        // Old log-probs chosen so the ratios sit clearly inside or clearly outside [0.8, 1.2].
        let offsets = [0.05f32, -0.05, 0.4, -0.4];
        let logp_old = (0..len)
            .map(|i| {
                log_prob(
                    &mean[i * ad..(i + 1) * ad],
                    &agent.log_std,
                    &actions[i * ad..(i + 1) * ad],
                ) + offsets[i % 4]
            })
            .collect();
        Minibatch {
            len,
            obs,
            actions,
            logp_old,
            advantages: f(len, 2.3),
            returns: f(len * n_obj, 0.4),
        }
    }

    #[test]
    fn ppo_loss_gradient_matches_central_differences() {
        for objectives in [
            Objectives::Scalar,
            Objectives::Vector {
                weights: [0.7, 0.3],
                pref_obs_index: None,
                normalized: false,
            },
        ] {
            let cfg = PpoConfig {
                hidden: vec![5, 4],
                ent_coef: 0.01,
                log_std_init: -0.3,
                objectives,
                ..PpoConfig::default()
            };
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            let mut agent = MlpAgent::new(3, 2, &cfg, &mut rng);
            // Bigger output weights than the 0.01-gain init so the mean gradients are visible.
            for p in agent.actor.params_mut() {
                *p += 0.2 * init::normal(&mut rng);
            }
            let mb = small_minibatch(&mut agent, 12, 3, objectives.count());
            let grads = agent.gradients(&mb, &cfg);
            let h = 5e-3f32;
            for (g, grad) in grads.iter().enumerate() {
                for k in 0..grad.len() {
                    let bump = |a: &mut MlpAgent, d: f32| match g {
                        0 => a.actor.params_mut()[k] += d,
                        1 => a.log_std[k] += d,
                        _ => a.critic.params_mut()[k] += d,
                    };
                    bump(&mut agent, h);
                    let lp = agent.loss(&mb, &cfg);
                    bump(&mut agent, -2.0 * h);
                    let lm = agent.loss(&mb, &cfg);
                    bump(&mut agent, h);
                    let fd = (lp - lm) / (2.0 * h as f64);
                    let an = grad[k] as f64;
                    assert!(
                        (fd - an).abs() < 1e-3 + 2e-2 * fd.abs(),
                        "group {g} param {k}: fd {fd} vs analytic {an}"
                    );
                }
            }
        }
    }

    fn point_mass_run(cfg: &PpoConfig, iterations: usize) -> Ppo<PointMass> {
        let envs = (0..cfg.n_envs)
            .map(|i| PointMass::new(env_seed(cfg.seed, i)))
            .collect();
        let mut ppo = Ppo::new(cfg.clone(), envs).unwrap();
        for _ in 0..iterations {
            ppo.iterate();
        }
        ppo
    }

    fn policy_of<L: Learner>(l: &L) -> Policy {
        let (card, t) = l.model();
        Policy::from_parts(card, &t).unwrap()
    }

    #[test]
    fn learns_point_mass_to_within_5_percent_of_optimal() {
        let cfg = PpoConfig {
            seed: 1,
            n_envs: 8,
            n_steps: 64,
            learning_rate: 1e-3,
            ..PpoConfig::default()
        };
        // 20k steps: over seeds 0–9 every run is then within 2.5 % (most are by 4–8k steps).
        let ppo = point_mass_run(&cfg, 40);
        let mut policy = policy_of(&ppo);
        let learned: f64 = evaluate(&mut policy, &mut PointMass::new(99), 200, POINT_MASS_STEPS)
            .iter()
            .sum::<f64>()
            / 200.0;
        // The optimal controller on the same 200 start states.
        let mut env = PointMass::new(99);
        let mut optimal = 0.0;
        for _ in 0..200 {
            env.reset();
            for _ in 0..POINT_MASS_STEPS {
                optimal += env.step(&[PointMass::optimal_action(env.x)]).reward as f64 / 200.0;
            }
        }
        assert!(
            (learned - optimal).abs() <= 0.05 * optimal.abs(),
            "learned {learned:.4} vs optimal {optimal:.4} after {} steps",
            ppo.timesteps()
        );
    }

    fn weights_after(cfg: &PpoConfig, threads: usize) -> Tensors {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| point_mass_run(cfg, 3).agent.tensors())
    }

    #[test]
    fn same_seed_gives_bit_identical_weights_for_any_thread_count() {
        let cfg = PpoConfig {
            seed: 7,
            n_envs: 3,
            n_steps: 64,
            ..PpoConfig::default()
        };
        let a = weights_after(&cfg, 1);
        assert_eq!(a, weights_after(&cfg, 1));
        assert_eq!(a, weights_after(&cfg, 2));
        assert_eq!(a, weights_after(&cfg, 3));
        let other = weights_after(&PpoConfig { seed: 8, ..cfg }, 2);
        assert_ne!(a, other);
    }

    #[test]
    fn gae_matches_hand_computation_and_bootstraps_timeouts() {
        // One env, three steps, episode boundary after step 1 (obs 2 starts a new episode).
        let mut b = Buffer::new(3, 1, 1, 1, 1);
        b.rewards = vec![1.0, 2.0, 3.0];
        b.values = vec![0.5, 0.25, 1.0];
        b.episode_start = vec![true, false, true];
        b.compute_gae(&[2.0], &[false], 0.9, 0.8);
        let a2 = 3.0 + 0.9 * 2.0 - 1.0;
        let a1 = 2.0 - 0.25; // next step starts an episode: no bootstrap
        let a0 = (1.0 + 0.9 * 0.25 - 0.5) + 0.9 * 0.8 * a1;
        for (x, y) in b.advantages.iter().zip([a0, a1, a2]) {
            assert!((x - y).abs() < 1e-6, "{x} vs {y}");
        }
        assert!((b.returns[0] - (a0 + 0.5)).abs() < 1e-6);
    }

    #[test]
    fn combined_advantage_uses_the_step_preference() {
        let mut b = Buffer::new(2, 1, 2, 1, 2);
        b.rewards = vec![1.0, -2.0, 0.5, 3.0];
        b.values = vec![0.0; 4];
        b.episode_start = vec![true, false];
        b.weights = vec![[0.25, 0.75], [1.0, 0.0]];
        b.compute_gae(&[0.0, 0.0], &[true], 0.9, 0.8);
        for p in 0..2 {
            let w = b.weights[p];
            let expect = w[0] * b.advantages[2 * p] + w[1] * b.advantages[2 * p + 1];
            assert!((b.combined_adv[p] - expect).abs() < 1e-6);
        }
        // Per objective: A_k(1) = r_k(1), A_k(0) = r_k(0) + 0.9·0.8·A_k(1).
        assert!((b.advantages[1] - (-2.0 + 0.72 * 3.0)).abs() < 1e-6);
    }

    #[test]
    fn the_preference_weighs_the_action_error_objective() {
        let o = Objectives::Vector {
            weights: [1.0, 100.0],
            pref_obs_index: Some(2),
            normalized: false,
        };
        // w = obs[2] multiplies the second objective (R_err); R_nav keeps its weight.
        assert_eq!(o.weights(&[9.0, 9.0, 0.0]), [1.0, 0.0]);
        assert_eq!(o.weights(&[9.0, 9.0, 0.25]), [1.0, 25.0]);
        assert_eq!(o.weights(&[9.0, 9.0, 1.0]), [1.0, 100.0]);
        let fixed = Objectives::Vector {
            weights: [1.0, 50.0],
            pref_obs_index: None,
            normalized: false,
        };
        assert_eq!(fixed.weights(&[0.3]), [1.0, 50.0]);
        // Through GAE: with w = 0 the combined advantage is A_nav alone, with w = 1 A_nav + 100·A_err.
        let mut b = Buffer::new(1, 2, 3, 1, 2);
        b.rewards = vec![1.0, 0.5, -2.0, 0.25];
        b.values = vec![0.0; 4];
        b.episode_start = vec![true, true];
        b.weights = vec![o.weights(&[0.0, 0.0, 0.0]), o.weights(&[0.0, 0.0, 1.0])];
        b.compute_gae(&[0.0; 4], &[true, true], 0.9, 0.8);
        assert!((b.combined_adv[0] - 1.0).abs() < 1e-6);
        assert!((b.combined_adv[1] - (-2.0 + 100.0 * 0.25)).abs() < 1e-4);
    }

    #[test]
    fn preference_conditioned_vector_critic_trades_objectives() {
        use crate::test_envs::PrefPointMass;
        let cfg = PpoConfig {
            seed: 3,
            n_envs: 8,
            n_steps: 64,
            learning_rate: 1e-3,
            objectives: Objectives::Vector {
                weights: [1.0, 4.0],
                pref_obs_index: Some(1),
                normalized: false,
            },
            ..PpoConfig::default()
        };
        let envs = (0..8).map(|i| PrefPointMass::new(env_seed(3, i))).collect();
        let mut ppo = Ppo::new(cfg, envs).unwrap();
        for _ in 0..120 {
            ppo.iterate();
        }
        let mut p = policy_of(&ppo);
        // From x = 0.8: w = 0 (navigation alone) pushes harder than w = 1 (effort weighed 4×).
        let push = |p: &mut Policy, w: f32| -p.act(&[0.8, w])[0];
        let (hard, soft) = (push(&mut p, 0.0), push(&mut p, 1.0));
        assert!(hard > 0.6 && hard > soft + 0.2, "w=0: {hard}, w=1: {soft}");
    }

    #[test]
    fn vector_critic_learns_both_objective_values() {
        // Objectives [r, 0]: the second head must learn ≈ 0, the first the point-mass values.
        let cfg = PpoConfig {
            seed: 2,
            n_envs: 2,
            n_steps: 128,
            objectives: Objectives::Vector {
                weights: [1.0, 0.0],
                pref_obs_index: None,
                normalized: false,
            },
            ..PpoConfig::default()
        };
        let mut ppo = point_mass_run(&cfg, 5);
        let st = ppo.iterate();
        assert!(st.explained_variance > 0.3, "{st:?}");
        let (card, t) = ppo.model();
        assert_eq!(card.n_objectives, 2);
        assert_eq!(t.get("critic.2.weight").unwrap().0, &[2, 64]);
        // Preference read from the observation: w = obs[0] ∈ [−1, 1] is accepted, index checked.
        let bad = PpoConfig {
            objectives: Objectives::Vector {
                weights: [1.0, 0.0],
                pref_obs_index: Some(3),
                normalized: false,
            },
            ..cfg.clone()
        };
        assert!(Ppo::new(bad, vec![PointMass::new(0), PointMass::new(1)]).is_err());
    }
}
