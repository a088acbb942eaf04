//! Throughput of the flight stack in-process: RL actions executed per second (closed loop, full 2 s
//! and with early exit) and environment steps per second, one thread each; and the batched path
//! (`sim::batch`, `flight::batch`): physics steps per second on one thread, closed-loop actions
//! per second on one thread and on all of them.

use flight::batch::{BatchExecutor, PidBatch};
use flight::Action;
use learn::batch_plant::SimBatchPlant;
use learn::env::{Agent, Env, EnvConfig, QuadEnv};
use rayon::prelude::*;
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
    /// The same for the flight profile's task (0.75 s actions at 240 Hz control, episodes drawn
    /// anew at every reset), one thread.
    pub flight_env_steps_per_s: f64,
    /// Drones per batch in the batched figures.
    pub batch_drones: usize,
    /// Batched physics, drone-steps per second on one thread (the hover above, 256 at once).
    pub batch_physics_steps_per_s: f64,
    /// Batched closed-loop actions per second on one thread: dist-err's training configuration
    /// (its executor, PID, physics and wind schedule), full 2 s, executor only (no observation or
    /// reward).
    pub batch_actions_per_s_1_thread: f64,
    /// The same on every thread, one batch per thread.
    pub batch_actions_per_s: f64,
    pub threads: usize,
}

/// Actions per second of `batches` batches of `drones` drones flying `rounds` actions each, one
/// batch per rayon task.
fn batch_actions_per_s(batches: usize, drones: usize, rounds: usize) -> f64 {
    let env = EnvConfig::training(Agent::DistErr);
    let ap = &env.autopilot;
    let fly = |b: usize| {
        let start = sim::State::at_rest(env.start);
        let mut plant = SimBatchPlant::new(
            env.physics.clone(),
            &vec![start; drones],
            vec![env.wind.clone(); drones],
            ap.executor.control_hz,
        );
        let dt = 1.0 / ap.executor.control_hz;
        let mut pid = PidBatch::new(ap.vehicle.clone(), ap.pid.clone(), dt, drones);
        let mut exec = BatchExecutor::new(ap.executor.clone(), env.mode, drones);
        for k in 0..rounds {
            let actions: Vec<Action> = (0..drones)
                .map(|i| {
                    let a = action((b * drones + i) as u64 * 7919 + k as u64);
                    Action::from_raw(&a.map(f64::from), &ap.executor)
                })
                .collect();
            black_box(
                exec.execute(&mut plant, &mut pid, &actions)
                    .expect("in-process"),
            );
            for i in 0..drones {
                plant.rl_steps[i] += 1;
                if plant.rl_steps[i].is_multiple_of(u64::from(env.episode_steps)) {
                    plant.reset(i, &start);
                    pid.reset(i);
                }
            }
        }
    };
    let t0 = Instant::now();
    (0..batches).into_par_iter().for_each(fly);
    (batches * drones * rounds) as f64 / t0.elapsed().as_secs_f64()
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
    let mut flight = QuadEnv::new(EnvConfig::flight());
    flight.reset();
    let t0 = Instant::now();
    for i in 0..actions {
        let s = flight.step(&action(i));
        if s.truncated || s.terminated {
            flight.reset();
        }
        black_box(s);
    }
    let flight_rate = actions as f64 / t0.elapsed().as_secs_f64();
    let drones = 256;
    let rounds = (actions as usize / drones).max(4);
    let threads = rayon::current_num_threads();
    Throughput {
        batch_drones: drones,
        batch_physics_steps_per_s: sim::bench::batch_physics_steps_per_second(
            drones,
            actions * 480 / drones as u64,
            sim::batch::Trig::Poly,
        ),
        batch_actions_per_s_1_thread: batch_actions_per_s(1, drones, rounds),
        batch_actions_per_s: batch_actions_per_s(threads, drones, rounds),
        threads,
        physics_steps_per_s: sim::bench::physics_steps_per_second(actions * 480),
        actions_per_s_full: full,
        actions_per_s_early_exit: early,
        early_exit_mean_control_steps: mean_steps,
        env_steps_per_s: env_rate,
        flight_env_steps_per_s: flight_rate,
    }
}
