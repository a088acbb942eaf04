//! What the training driver needs from a learner (MLP or recurrent PPO): one iteration at a
//! time, the model to save, and the full resumable state (parameters, Adam moments, RNG
//! position, counters) split into tensors and a small JSON record.

use crate::env::Env;
use crate::ppo::{MinibatchStats, PpoConfig};
use crate::vec_env::VecEnv;
use flight::net::{ModelCard, Tensors};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Summary of one rollout + update.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct IterStats {
    pub timesteps: u64,
    pub iteration: u64,
    /// Mean scalar return of the last 100 finished episodes.
    pub mean_return: Option<f64>,
    pub episodes: u64,
    pub pg_loss: f64,
    pub value_loss: f64,
    pub entropy: f64,
    pub approx_kl: f64,
    pub clip_fraction: f64,
    pub explained_variance: f64,
    /// Mean policy standard deviation.
    pub std: f64,
    pub rollout_s: f64,
    pub update_s: f64,
}

/// Position of a ChaCha8 stream, enough to continue it exactly.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RngState {
    pub seed_hex: String,
    pub stream: u64,
    /// u128 as a decimal string (JSON numbers are not that wide).
    pub word_pos: String,
}

impl RngState {
    pub fn of(rng: &ChaCha8Rng) -> Self {
        RngState {
            seed_hex: rng.get_seed().iter().map(|b| format!("{b:02x}")).collect(),
            stream: rng.get_stream(),
            word_pos: rng.get_word_pos().to_string(),
        }
    }

    pub fn restore(&self) -> Result<ChaCha8Rng, String> {
        use rand::SeedableRng;
        if self.seed_hex.len() != 64 {
            return Err("rng seed must be 64 hex digits".into());
        }
        let mut seed = [0u8; 32];
        for (i, b) in seed.iter_mut().enumerate() {
            *b = u8::from_str_radix(&self.seed_hex[2 * i..2 * i + 2], 16)
                .map_err(|e| format!("rng seed: {e}"))?;
        }
        let mut rng = ChaCha8Rng::from_seed(seed);
        rng.set_stream(self.stream);
        rng.set_word_pos(
            self.word_pos
                .parse()
                .map_err(|e| format!("rng word_pos: {e}"))?,
        );
        Ok(rng)
    }
}

/// The non-tensor part of a checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LearnerState {
    /// "ppo" or "recurrent_ppo".
    pub algo: String,
    pub seed: u64,
    pub n_envs: usize,
    pub timesteps: u64,
    pub iterations: u64,
    pub adam_t: u64,
    pub rng: RngState,
    pub episodes: u64,
    pub recent_returns: Vec<f64>,
}

pub trait Learner {
    /// Collect one rollout and update on it.
    fn iterate(&mut self) -> IterStats;
    fn timesteps(&self) -> u64;
    /// A card with the shape facts (arch, dims, hidden sizes) and the weights `Policy` loads.
    fn model(&self) -> (ModelCard, Tensors);
    /// Everything needed to continue exactly where this learner is.
    fn save_state(&self) -> (Tensors, LearnerState);
    fn load_state(&mut self, tensors: &Tensors, state: &LearnerState) -> Result<(), String>;
}

/// What both PPO learners count besides their networks: timesteps collected and iterations done.
/// The iteration's statistics, the checkpoint record and its restore are written once here.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct Progress {
    pub timesteps: u64,
    pub iterations: u64,
}

impl Progress {
    /// Close one iteration: `st` holds the update's averaged losses; add the counters, the
    /// rollout's episode record, the phases' wall times and the mean policy σ.
    pub fn finish<E: Env>(
        &mut self,
        mut st: IterStats,
        started: Instant,
        collected: Instant,
        venv: &VecEnv<E>,
        log_std: &[f32],
    ) -> IterStats {
        self.iterations += 1;
        st.rollout_s = (collected - started).as_secs_f64();
        st.update_s = collected.elapsed().as_secs_f64();
        st.timesteps = self.timesteps;
        st.iteration = self.iterations;
        st.mean_return = venv.mean_return();
        st.episodes = venv.episodes;
        st.std = log_std.iter().map(|l| l.exp() as f64).sum::<f64>() / log_std.len() as f64;
        st
    }

    /// What a trained model's card records of the run: objectives, seed, envs, steps.
    pub fn sign(&self, card: &mut ModelCard, cfg: &PpoConfig, n_objectives: usize) {
        card.n_objectives = n_objectives;
        card.seed = cfg.seed;
        card.n_envs = cfg.n_envs;
        card.steps = self.timesteps;
    }

    /// The non-tensor part of a checkpoint.
    pub fn state<E: Env>(
        &self,
        algo: &str,
        cfg: &PpoConfig,
        adam_t: u64,
        rng: &ChaCha8Rng,
        venv: &VecEnv<E>,
    ) -> LearnerState {
        LearnerState {
            algo: algo.into(),
            seed: cfg.seed,
            n_envs: cfg.n_envs,
            timesteps: self.timesteps,
            iterations: self.iterations,
            adam_t,
            rng: RngState::of(rng),
            episodes: venv.episodes,
            recent_returns: venv.recent.iter().copied().collect(),
        }
    }

    /// Continue from `s` (checked to be this algorithm, seed and env count): the counters, the
    /// episode record and the envs' restart here, the RNG returned.
    pub fn restore<E: Env>(
        &mut self,
        s: &LearnerState,
        algo: &str,
        cfg: &PpoConfig,
        venv: &mut VecEnv<E>,
    ) -> Result<ChaCha8Rng, String> {
        if s.algo != algo || s.seed != cfg.seed || s.n_envs != cfg.n_envs {
            return Err(format!(
                "checkpoint is {} seed {} n_envs {}, this run is {algo} seed {} n_envs {}",
                s.algo, s.seed, s.n_envs, cfg.seed, cfg.n_envs
            ));
        }
        let rng = s.rng.restore()?;
        self.timesteps = s.timesteps;
        self.iterations = s.iterations;
        venv.episodes = s.episodes;
        venv.recent = s.recent_returns.iter().copied().collect();
        venv.restart();
        Ok(rng)
    }
}

impl IterStats {
    /// Add one minibatch's losses (averaged over the minibatches by [`IterStats::average`]).
    pub(crate) fn add(&mut self, m: &MinibatchStats) {
        self.pg_loss += m.pg.loss;
        self.value_loss += m.value_loss;
        self.entropy += m.pg.entropy;
        self.approx_kl += m.pg.approx_kl;
        self.clip_fraction += m.pg.clip_fraction;
    }

    pub(crate) fn average(&mut self, minibatches: f64) {
        for v in [
            &mut self.pg_loss,
            &mut self.value_loss,
            &mut self.entropy,
            &mut self.approx_kl,
            &mut self.clip_fraction,
        ] {
            *v /= minibatches;
        }
    }
}
