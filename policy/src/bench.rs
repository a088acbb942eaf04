//! `policy bench`: the learner's cost on this machine — µs per MLP PPO minibatch step
//! (15→64→64→4 actor + critic, batch 64: forward, backward, clipping, Adam), ms per recurrent
//! PPO minibatch update (2 × LSTM-256 + [64, 64] heads, 128 steps of BPTT), and short end-to-end
//! runs against a synthetic 15-d env that costs `env_us` per step, projected to 1M steps.

use crate::env::{Env, Step};
use crate::learner::Learner;
use crate::ppo::{env_seed, Minibatch, MlpAgent, Ppo, PpoConfig};
use crate::recurrent_ppo::{RecurrentConfig, RecurrentPpo};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::time::{Duration, Instant};

#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// µs per MLP PPO minibatch step (batch 64, actor + critic + clip + Adam), median of 5.
    pub mlp_minibatch_us: f64,
    /// Learner seconds per 1M env steps (MLP, 10 epochs × 2048/64 minibatches per 2048 steps).
    pub mlp_learn_s_per_1m: f64,
    /// ms per recurrent PPO minibatch update (batch 128 from a 128-step rollout), median of 5.
    pub lstm_update_ms: f64,
    /// Learner seconds per 1M env steps (LSTM, 10 epochs × 1 minibatch per 128 steps).
    pub lstm_learn_s_per_1m: f64,
    /// Synthetic env cost per step used for the end-to-end runs.
    pub env_us: f64,
    pub threads: usize,
    /// End-to-end (rollout + env + update) wall time projected to 1M steps, default configs.
    pub mlp_e2e_s_per_1m: f64,
    pub lstm_e2e_s_per_1m: f64,
}

/// A cheap deterministic 15-d env with 102-step episodes that burns `cost` per step, standing
/// in for the quadrotor env in timing runs.
pub struct SpinEnv {
    state: [f32; 15],
    t: usize,
    cost: Duration,
}

impl SpinEnv {
    pub fn new(seed: u64, cost_us: f64) -> Self {
        let mut state = [0.0; 15];
        for (i, s) in state.iter_mut().enumerate() {
            *s = ((seed as f32 + i as f32) * 0.618).sin();
        }
        SpinEnv {
            state,
            t: 0,
            cost: Duration::from_secs_f64(cost_us * 1e-6),
        }
    }
}

impl Env for SpinEnv {
    fn obs_dim(&self) -> usize {
        15
    }
    fn act_dim(&self) -> usize {
        4
    }
    fn reset(&mut self) -> Vec<f32> {
        self.t = 0;
        self.state.to_vec()
    }
    fn step(&mut self, a: &[f32]) -> Step {
        let until = Instant::now() + self.cost;
        while Instant::now() < until {
            std::hint::spin_loop();
        }
        for (i, s) in self.state.iter_mut().enumerate() {
            *s = 0.95 * *s + 0.05 * a[i % 4];
        }
        self.t += 1;
        let r = -self.state[..3].iter().map(|x| x * x).sum::<f32>();
        Step {
            obs: self.state.to_vec(),
            reward: r,
            objectives: [r, 0.0],
            terminated: false,
            truncated: self.t >= 102,
        }
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn synthetic_minibatch(len: usize, obs_dim: usize, act_dim: usize) -> Minibatch {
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

/// Median µs per MLP minibatch step over 5 rounds of `iters`.
pub fn mlp_minibatch_us(iters: usize) -> f64 {
    let cfg = PpoConfig::default();
    let mut agent = MlpAgent::new(15, 4, &cfg, &mut ChaCha8Rng::seed_from_u64(0));
    let mb = synthetic_minibatch(64, 15, 4);
    rayon::scope(|_| {
        for _ in 0..50 {
            agent.update_minibatch(&mb, &cfg);
        }
        median(
            (0..5)
                .map(|_| {
                    let t = Instant::now();
                    for _ in 0..iters {
                        agent.update_minibatch(&mb, &cfg);
                    }
                    t.elapsed().as_secs_f64() * 1e6 / iters as f64
                })
                .collect(),
        )
    })
}

/// Median ms per recurrent minibatch update (sb3-contrib sizes) over 5 rounds of `iters`.
pub fn lstm_update_ms(iters: usize) -> f64 {
    let cfg = RecurrentConfig {
        ppo: PpoConfig {
            n_envs: 1,
            ..RecurrentConfig::default().ppo
        },
        ..RecurrentConfig::default()
    };
    let mut r =
        RecurrentPpo::new(cfg.clone(), vec![SpinEnv::new(0, 0.0)]).expect("bench config is valid");
    rayon::scope(|_| {
        r.collect_only();
        // A rotated 128-step chunk: two or three sequences, as in training.
        let ids: Vec<usize> = (40..128).chain(0..40).collect();
        let (seq, mb) = r.sample_minibatch(&ids);
        r.agent.update_minibatch(&seq, &mb, &cfg.ppo);
        median(
            (0..5)
                .map(|_| {
                    let t = Instant::now();
                    for _ in 0..iters {
                        r.agent.update_minibatch(&seq, &mb, &cfg.ppo);
                    }
                    t.elapsed().as_secs_f64() * 1e3 / iters as f64
                })
                .collect(),
        )
    })
}

/// Wall seconds per 1M steps of `learner` over `iterations` iterations.
fn e2e<L: Learner + Send>(mut learner: L, iterations: usize) -> f64 {
    rayon::scope(|_| {
        let t = Instant::now();
        for _ in 0..iterations {
            learner.iterate();
        }
        t.elapsed().as_secs_f64() * 1e6 / learner.timesteps() as f64
    })
}

/// All figures; `env_us` is the synthetic env's cost per step (the quadrotor env: ≈ 100 µs).
pub fn bench(env_us: f64) -> BenchReport {
    let mlp_us = mlp_minibatch_us(2000);
    let lstm_ms = lstm_update_ms(10);
    let mlp_cfg = PpoConfig::default();
    let envs = |n: usize, seed: u64| {
        (0..n)
            .map(|i| SpinEnv::new(env_seed(seed, i), env_us))
            .collect::<Vec<_>>()
    };
    let mlp = Ppo::new(mlp_cfg.clone(), envs(mlp_cfg.n_envs, 0)).expect("default config is valid");
    let lstm_cfg = RecurrentConfig::default();
    let lstm = RecurrentPpo::new(lstm_cfg.clone(), envs(lstm_cfg.ppo.n_envs, 0))
        .expect("default config is valid");
    BenchReport {
        mlp_minibatch_us: mlp_us,
        mlp_learn_s_per_1m: mlp_us * 1e-6 * 10.0 * (2048.0 / 64.0) * (1e6 / 2048.0),
        lstm_update_ms: lstm_ms,
        lstm_learn_s_per_1m: lstm_ms * 1e-3 * 10.0 * (1e6 / 128.0),
        env_us,
        threads: rayon::current_num_threads(),
        mlp_e2e_s_per_1m: e2e(mlp, 4),
        lstm_e2e_s_per_1m: e2e(lstm, 3),
    }
}

#[cfg(test)]
mod tests {
    /// `cargo test -p policy --release bench -- --ignored --nocapture` prints the figures.
    #[test]
    #[ignore]
    fn print_bench() {
        println!(
            "{}",
            serde_json::to_string_pretty(&super::bench(100.0)).unwrap()
        );
    }
}
