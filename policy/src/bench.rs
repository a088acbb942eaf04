//! `policy bench`: the learner's cost on this machine — µs per MLP PPO minibatch step
//! (15→64→64→4 actor + critic, batch 64: forward, backward, clipping, Adam) and per recurrent
//! PPO update — with projections for 1M env steps. Prints JSON or a table.

use crate::ppo::{Minibatch, MlpAgent, PpoConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::time::Instant;

#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// µs per MLP PPO minibatch step (batch 64, actor + critic + Adam).
    pub mlp_minibatch_us: f64,
    /// µs of learner time per 2048-step MLP rollout (10 epochs × 32 minibatches).
    pub mlp_update_ms: f64,
    /// Projected learner seconds per 1M env steps (MLP), excluding the env.
    pub mlp_learn_s_per_1m: f64,
}

fn minibatch(len: usize, obs_dim: usize, act_dim: usize) -> Minibatch {
    let f = |n: usize, k: f32| (0..n).map(|i| (i as f32 * k).sin()).collect::<Vec<f32>>();
    Minibatch {
        len,
        obs: f(len * obs_dim, 0.37),
        actions: f(len * act_dim, 0.91),
        logp_old: f(len, 0.13).iter().map(|v| v - 4.0).collect(),
        advantages: f(len, 1.7),
        returns: f(len, 0.5),
    }
}

/// Median µs per MLP minibatch step over `reps` timing rounds.
pub fn mlp_minibatch_us(iters: usize, reps: usize) -> f64 {
    let cfg = PpoConfig::default();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut agent = MlpAgent::new(15, 4, &cfg, &mut rng);
    let mb = minibatch(64, 15, 4);
    rayon::scope(|_| {
        for _ in 0..50 {
            agent.update_minibatch(&mb, &cfg);
        }
        let mut times: Vec<f64> = (0..reps)
            .map(|_| {
                let t = Instant::now();
                for _ in 0..iters {
                    agent.update_minibatch(&mb, &cfg);
                }
                t.elapsed().as_secs_f64() * 1e6 / iters as f64
            })
            .collect();
        times.sort_by(|a, b| a.total_cmp(b));
        times[reps / 2]
    })
}

pub fn bench() -> BenchReport {
    let us = mlp_minibatch_us(2000, 5);
    BenchReport {
        mlp_minibatch_us: us,
        mlp_update_ms: us * 320.0 / 1000.0,
        mlp_learn_s_per_1m: us * 320.0 * (1e6 / 2048.0) / 1e6,
    }
}

#[cfg(test)]
mod tests {
    /// `cargo test -p policy --release bench -- --ignored --nocapture` prints the figures.
    #[test]
    #[ignore]
    fn print_bench() {
        println!("{}", serde_json::to_string_pretty(&super::bench()).unwrap());
    }
}
