//! Throughput of the flight stack in-process: RL actions executed per second (closed loop, full 2 s
//! and with early exit) and environment steps per second, one thread each.

use crate::env::{Agent, Env, EnvConfig, QuadEnv};
use serde::Serialize;
use std::hint::black_box;
use std::time::Instant;

#[derive(Clone, Debug, Serialize)]
pub struct Throughput {
    /// Physics steps per second (sim core alone).
    pub physics_steps_per_s: f64,
    /// Closed-loop actions per second running the full 2 s (96 control, 480 physics steps each).
    pub actions_per_s_full: f64,
    /// Closed-loop actions per second with a 1 cm early exit.
    pub actions_per_s_early_exit: f64,
    /// Mean control steps per action with early exit.
    pub early_exit_mean_control_steps: f64,
    /// Environment steps per second (action + observation + reward), dist-err, training wind.
    pub env_steps_per_s: f64,
}

/// Deterministic pseudo-random actions in [-1, 1]⁴ so nothing is special-cased.
fn action(i: u64) -> [f32; 4] {
    let f = |k: u64| (((i * 2654435761 + k * 40503) % 2001) as f32 / 1000.0) - 1.0;
    [f(1), f(2), f(3), f(4)]
}

fn actions_per_s(tolerance: Option<f64>, n: u64) -> (f64, f64) {
    let mut cfg = EnvConfig::training(Agent::DistErr);
    cfg.autopilot.executor.arrival_tolerance_m = tolerance;
    let mut env = QuadEnv::new(cfg);
    env.reset();
    let mut steps = 0u64;
    let t0 = Instant::now();
    for i in 0..n {
        let (s, info) = env.step_full(&action(i));
        steps += info.outcome.control_steps as u64;
        if s.truncated {
            env.reset();
        }
        black_box(s);
    }
    (
        n as f64 / t0.elapsed().as_secs_f64(),
        steps as f64 / n as f64,
    )
}

/// Measure everything; `actions` is the number of RL actions per measurement.
pub fn measure(actions: u64) -> Throughput {
    let (full, _) = actions_per_s(None, actions);
    let (early, mean_steps) = actions_per_s(Some(0.01), actions);
    let mut env = QuadEnv::new(EnvConfig::training(Agent::DistErr));
    env.reset();
    let t0 = Instant::now();
    for i in 0..actions {
        let s = env.step(&action(i));
        if s.truncated {
            env.reset();
        }
        black_box(s);
    }
    let env_rate = actions as f64 / t0.elapsed().as_secs_f64();
    Throughput {
        physics_steps_per_s: sim::bench::physics_steps_per_second(actions * 480),
        actions_per_s_full: full,
        actions_per_s_early_exit: early,
        early_exit_mean_control_steps: mean_steps,
        env_steps_per_s: env_rate,
    }
}
