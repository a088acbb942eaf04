//! N environments stepped as one (rayon, results gathered in env order so runs stay deterministic):
//! auto-reset at episode ends, the time-limit observation kept for bootstrapping, and the episode
//! returns the training curve reports. Both PPO learners collect their rollouts through it.

use crate::env::Env;
use rayon::prelude::*;
use std::collections::VecDeque;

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
