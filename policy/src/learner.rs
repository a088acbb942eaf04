//! What the training driver needs from a learner (MLP or recurrent PPO): one iteration at a
//! time, the model to save, and the full resumable state (parameters, Adam moments, RNG
//! position, counters) split into tensors and a small JSON record.

use autopilot::net::{ModelCard, Tensors};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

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
