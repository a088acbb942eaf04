//! PPO with separate tanh-MLP actor and critic — stable-baselines3's `PPO("MlpPolicy")`, CleanRL
//! style: the file reads top to bottom as config → networks → Gaussian policy → minibatch loss and
//! gradients ([`crate::ppo_loss`]) → update loop; the vectorised env ([`crate::vec_env`]) and the rollout buffer with GAE
//! ([`crate::rollout_buffer`]) are their own modules, shared with recurrent PPO. `n_envs = 1, n_steps = 2048` reproduces SB3's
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

use crate::adam::Adam;
use crate::env::Env;
use crate::learner::{IterStats, Learner, LearnerState, Progress};
pub use crate::mlp_agent::{MlpAgent, MLP_GROUPS};
pub(crate) use crate::ppo_loss::{normalize, sample_actions};
pub use crate::ppo_loss::{policy_loss_grad, value_loss_grad, Minibatch, MinibatchStats, PgStats};
pub(crate) use crate::rollout_buffer::Buffer;
pub(crate) use crate::vec_env::VecEnv;
use flight::net::{Arch, MlpWork, ModelCard, Tensors};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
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

/// PPO's settings; the defaults are stable-baselines3's (docs/sources.md, "Stable-Baselines3's PPO defaults"), with 8 envs × 256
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

    /// Check the config against the envs a learner is built on (their count and observation size).
    pub(crate) fn check(&self, envs_given: usize, obs_dim: usize) -> Result<(), String> {
        if envs_given != self.n_envs {
            return Err(format!(
                "{envs_given} envs given, config says n_envs = {}",
                self.n_envs
            ));
        }
        if self.batch_size == 0 || self.n_steps == 0 || self.n_epochs == 0 {
            return Err("n_steps, batch_size and n_epochs must be positive".into());
        }
        if let Objectives::Vector {
            pref_obs_index: Some(i),
            ..
        } = self.objectives
        {
            if i >= obs_dim {
                return Err(format!(
                    "pref_obs_index {i} is outside the {obs_dim}-d observation"
                ));
            }
        }
        Ok(())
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
// The learner: rollout, GAE, epochs of shuffled minibatches.

pub struct Ppo<E: Env> {
    pub cfg: PpoConfig,
    pub agent: MlpAgent,
    rng: ChaCha8Rng,
    venv: VecEnv<E>,
    buf: Buffer,
    mb: Minibatch,
    progress: Progress,
}

/// The algorithm's name in checkpoints.
const ALGO: &str = "ppo";

impl<E: Env> Ppo<E> {
    /// Builds the learner; `envs.len()` must equal `cfg.n_envs` (build env `i` with
    /// [`env_seed`]`(cfg.seed, i)` to let the one seed drive everything).
    pub fn new(cfg: PpoConfig, envs: Vec<E>) -> Result<Self, String> {
        let n_given = envs.len();
        let venv = VecEnv::new(envs)?;
        cfg.check(n_given, venv.obs_dim)?;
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
            progress: Progress::default(),
        })
    }

    /// Step the envs through their batch engine (the default where they have one; same results)
    /// or one by one (the reference path).
    pub fn set_batched(&mut self, on: bool) {
        self.venv.set_batched(on);
    }

    /// Whether the envs step through a batch engine.
    pub fn batched(&self) -> bool {
        self.venv.batched()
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
        self.progress.timesteps += (n * self.cfg.n_steps) as u64;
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
        self.agent.adam.lr = self.cfg.learning_rate_at(self.progress.timesteps);
        'epochs: for _ in 0..self.cfg.n_epochs {
            ids.shuffle(&mut self.rng);
            for chunk in ids.clone().chunks(self.cfg.batch_size) {
                self.gather(chunk);
                let m = self.agent.update_minibatch(&self.mb, &self.cfg);
                st.add(&m);
                count += 1.0;
                if self.cfg.kl_exceeded(m.pg.approx_kl) {
                    break 'epochs;
                }
            }
        }
        st.average(count);
        st.explained_variance = self.buf.explained_variance();
        st
    }
}

impl<E: Env> Learner for Ppo<E> {
    fn iterate(&mut self) -> IterStats {
        let t0 = Instant::now();
        self.collect_rollout();
        let t1 = Instant::now();
        let st = self.update();
        self.progress
            .finish(st, t0, t1, &self.venv, &self.agent.log_std)
    }

    fn timesteps(&self) -> u64 {
        self.progress.timesteps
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
        self.progress.sign(&mut card, &self.cfg, self.buf.n_obj);
        (card, self.agent.tensors())
    }

    fn save_state(&self) -> (Tensors, LearnerState) {
        let mut t = self.agent.tensors();
        save_adam(&mut t, &self.agent.adam, &MLP_GROUPS);
        let state = self
            .progress
            .state(ALGO, &self.cfg, self.agent.adam.t, &self.rng, &self.venv);
        (t, state)
    }

    fn load_state(&mut self, t: &Tensors, s: &LearnerState) -> Result<(), String> {
        let rng = self.progress.restore(s, ALGO, &self.cfg, &mut self.venv)?;
        self.agent.load_tensors(t)?;
        load_adam(t, &mut self.agent.adam, &MLP_GROUPS, s.adam_t)?;
        self.rng = rng;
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
    use crate::ppo_loss::log_prob;
    use crate::test_envs::{PointMass, POINT_MASS_STEPS};
    use crate::train::evaluate;
    use flight::net::Policy;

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
                *p += 0.2 * crate::init::normal(&mut rng);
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
