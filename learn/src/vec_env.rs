//! N environments stepped as one (rayon, results gathered in env order so runs stay deterministic):
//! auto-reset at episode ends, the time-limit observation kept for bootstrapping, and the episode
//! returns the training curve reports. Both PPO learners collect their rollouts through it.
//!
//! Where the env kind has a batch engine ([`Env::batch_engine`]: the quadrotor env's flies every
//! env's action through the batched PID, executor and physics at once, `crate::batch_env`) and
//! there are at least two envs, the envs step through it, with the results of stepping each one
//! by one, bit for bit (tested); the scalar loop stays the reference and steps a lone env and
//! whatever the engine declines.

use crate::env::{Env, Step};
use rayon::prelude::*;
use std::collections::VecDeque;

pub struct Outcome {
    pub reward: f32,
    pub objectives: [f32; 2],
    pub done: bool,
    /// The final observation when the episode was cut by its time limit (to bootstrap from).
    pub timeout_obs: Option<Vec<f32>>,
}

/// Steps many envs of one kind together.
pub trait BatchEngine<E>: Send {
    /// Step every env with its action (`actions` `[n_envs×act_dim]`, already clipped) and return
    /// what each env's own `step` would have; `None` when it cannot fly these envs as they are
    /// now (nothing was stepped: the caller steps them one by one).
    fn step(&mut self, envs: &mut [E], actions: &[f32]) -> Option<Vec<Step>>;
}

pub struct VecEnv<E> {
    pub envs: Vec<E>,
    /// The batch engine, when the env kind has one and it is not switched off.
    engine: Option<Box<dyn BatchEngine<E>>>,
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
        // A batch of one env flies slower than the env by itself (the paper-code profile's
        // learner, measured in docs/sim.md); `set_batched` still asks for it.
        let engine = if n > 1 { E::batch_engine(&envs) } else { None };
        Ok(VecEnv {
            envs,
            engine,
            obs_dim,
            act_dim,
            obs,
            episode_start: vec![true; n],
            ep_return: vec![0.0; n],
            recent: VecDeque::new(),
            episodes: 0,
        })
    }

    /// Step through the batch engine (when the envs have one) or one env at a time.
    pub fn set_batched(&mut self, on: bool) {
        self.engine = if on {
            E::batch_engine(&self.envs)
        } else {
            None
        };
    }

    /// Whether the envs step through a batch engine.
    pub fn batched(&self) -> bool {
        self.engine.is_some()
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
        let clipped: Vec<f32> = actions.iter().map(|v| v.clamp(-1.0, 1.0)).collect();
        let batched = self
            .engine
            .as_mut()
            .and_then(|e| e.step(&mut self.envs, &clipped));
        let results: Vec<_> = match batched {
            // Resets are rare and cheap: on this thread, without a second fork-join per step.
            Some(steps) => self
                .envs
                .iter_mut()
                .zip(steps)
                .map(|(env, step)| {
                    let next = (step.terminated || step.truncated).then(|| env.reset());
                    (step, next)
                })
                .collect(),
            None => self
                .envs
                .par_iter_mut()
                .zip(clipped.par_chunks(ad))
                .map(|(env, a)| {
                    let step = env.step(a);
                    let next = (step.terminated || step.truncated).then(|| env.reset());
                    (step, next)
                })
                .collect(),
        };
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
