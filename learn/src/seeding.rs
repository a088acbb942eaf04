//! How a run's one seed becomes every env's streams (wind phase, flight-task draws, preference
//! draws), and the envs of a run built from an agent and a config.

use crate::env::{Agent, EnvConfig, QuadEnv};
use crate::ppo::env_seed;
use flight::{IdealModel, Profile};
use std::sync::Arc;

/// `n` envs of `cfg` for `agent`, env `i` seeded as the trainer seeds it ([`seed_env`]).
pub fn envs_from(
    agent: Agent,
    cfg: &EnvConfig,
    ideal: Option<Arc<dyn IdealModel>>,
    seed: u64,
    n: usize,
) -> Vec<QuadEnv> {
    (0..n)
        .map(|i| {
            let mut env = make_env(agent, cfg.clone(), ideal.clone());
            seed_env(&mut env, seed, i, agent == Agent::Ser);
            env
        })
        .collect()
}

/// The env of `cfg` as `agent` trains on it: with its ideal model and, for an array member, its
/// fixed preference.
pub fn make_env(agent: Agent, mut cfg: EnvConfig, ideal: Option<Arc<dyn IdealModel>>) -> QuadEnv {
    cfg.ideal = ideal;
    let mut env = QuadEnv::new(cfg);
    if let Some(w) = agent.fixed_preference() {
        env.observer_mut().preference = w;
    }
    env
}

/// Seeds env `i` of a run seeded `seed`: the phase of its wind schedule, the stream its flight
/// task draws episodes from and, when it samples them (`ser` in training), the stream of its
/// preferences. The paper-code profile's env `i` starts its disturbance list at entry `i` (the
/// paper's one env at its first), as its clock indexes the list directly.
pub fn seed_env(env: &mut QuadEnv, seed: u64, i: usize, sample_preferences: bool) {
    if env.cfg.profile == Profile::PaperCode {
        env.set_wind_phase(i as u64);
    } else {
        env.set_wind_phase(env_seed(seed, i) % 140);
    }
    env.seed_task(env_seed(seed ^ TASK_STREAM, i));
    if sample_preferences {
        // Its own stream per env (not the wind phase's value), fixed by the run's seed.
        env.sample_preferences(env_seed(seed ^ PREFERENCE_STREAM, i));
    }
}

/// Salts separating the preference and task streams from the other per-env seeds.
const PREFERENCE_STREAM: u64 = 0x005e_50f9;
const TASK_STREAM: u64 = 0x7a5c_f117;
