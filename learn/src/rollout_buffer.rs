//! The rollout buffer, time-major `[n_steps×n_envs]`, and generalised advantage estimation (GAE)
//! per objective; the combined advantage Σ_k w_k·A_k the policy loss uses is formed here with each
//! step's preference weight. Both PPO learners fill one and read minibatches out of it.

pub(crate) struct Buffer {
    pub n_steps: usize,
    pub n_envs: usize,
    pub n_obj: usize,
    pub obs: Vec<f32>,
    pub actions: Vec<f32>,
    pub logp: Vec<f32>,
    pub values: Vec<f32>,
    pub rewards: Vec<f32>,
    pub episode_start: Vec<bool>,
    /// Objective weights of each step (for the combined advantage).
    pub weights: Vec<[f32; 2]>,
    pub advantages: Vec<f32>,
    pub returns: Vec<f32>,
    /// Σ_k w_k·A_k, what the policy loss uses.
    pub combined_adv: Vec<f32>,
}

impl Buffer {
    pub fn new(
        n_steps: usize,
        n_envs: usize,
        obs_dim: usize,
        act_dim: usize,
        n_obj: usize,
    ) -> Self {
        let n = n_steps * n_envs;
        Buffer {
            n_steps,
            n_envs,
            n_obj,
            obs: vec![0.0; n * obs_dim],
            actions: vec![0.0; n * act_dim],
            logp: vec![0.0; n],
            values: vec![0.0; n * n_obj],
            rewards: vec![0.0; n * n_obj],
            episode_start: vec![false; n],
            weights: vec![[1.0, 0.0]; n],
            advantages: vec![0.0; n * n_obj],
            returns: vec![0.0; n * n_obj],
            combined_adv: vec![0.0; n],
        }
    }

    /// Generalised advantage estimation (SB3's `compute_returns_and_advantage`), per objective.
    /// `last_values [n_envs×n_obj]` are V of the observations after the rollout and
    /// `last_start` whether those begin a new episode.
    pub fn compute_gae(
        &mut self,
        last_values: &[f32],
        last_start: &[bool],
        gamma: f32,
        lambda: f32,
    ) {
        let (t_len, n, k) = (self.n_steps, self.n_envs, self.n_obj);
        for e in 0..n {
            for o in 0..k {
                let mut last_gae = 0.0f32;
                for t in (0..t_len).rev() {
                    let (next_nonterminal, next_value) = if t == t_len - 1 {
                        (
                            if last_start[e] { 0.0 } else { 1.0 },
                            last_values[e * k + o],
                        )
                    } else {
                        (
                            if self.episode_start[(t + 1) * n + e] {
                                0.0
                            } else {
                                1.0
                            },
                            self.values[((t + 1) * n + e) * k + o],
                        )
                    };
                    let i = (t * n + e) * k + o;
                    let delta =
                        self.rewards[i] + gamma * next_value * next_nonterminal - self.values[i];
                    last_gae = delta + gamma * lambda * next_nonterminal * last_gae;
                    self.advantages[i] = last_gae;
                    self.returns[i] = last_gae + self.values[i];
                }
            }
        }
        for p in 0..t_len * n {
            let w = self.weights[p];
            self.combined_adv[p] = (0..k).map(|o| w[o] * self.advantages[p * k + o]).sum();
        }
    }

    /// 1 − Var(R − V)/Var(R) over the buffer (all objectives pooled).
    pub fn explained_variance(&self) -> f64 {
        let var = |x: &mut dyn Iterator<Item = f64>| {
            let v: Vec<f64> = x.collect();
            let m = v.iter().sum::<f64>() / v.len() as f64;
            v.iter().map(|a| (a - m).powi(2)).sum::<f64>() / v.len() as f64
        };
        let vr = var(&mut self.returns.iter().map(|&r| r as f64));
        if vr == 0.0 {
            return f64::NAN;
        }
        1.0 - var(&mut self
            .returns
            .iter()
            .zip(&self.values)
            .map(|(&r, &v)| (r - v) as f64))
            / vr
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gae_matches_hand_computation_and_bootstraps_timeouts() {
        // One env, three steps, episode boundary after step 1 (obs 2 starts a new episode).
        let mut b = Buffer::new(3, 1, 1, 1, 1);
        b.rewards = vec![1.0, 2.0, 3.0];
        b.values = vec![0.5, 0.25, 1.0];
        b.episode_start = vec![true, false, true];
        b.compute_gae(&[2.0], &[false], 0.9, 0.8);
        let a2 = 3.0 + 0.9 * 2.0 - 1.0;
        let a1 = 2.0 - 0.25; // next step starts an episode: no bootstrap
        let a0 = (1.0 + 0.9 * 0.25 - 0.5) + 0.9 * 0.8 * a1;
        for (x, y) in b.advantages.iter().zip([a0, a1, a2]) {
            assert!((x - y).abs() < 1e-6, "{x} vs {y}");
        }
        assert!((b.returns[0] - (a0 + 0.5)).abs() < 1e-6);
    }

    #[test]
    fn combined_advantage_uses_the_step_preference() {
        let mut b = Buffer::new(2, 1, 2, 1, 2);
        b.rewards = vec![1.0, -2.0, 0.5, 3.0];
        b.values = vec![0.0; 4];
        b.episode_start = vec![true, false];
        b.weights = vec![[0.25, 0.75], [1.0, 0.0]];
        b.compute_gae(&[0.0, 0.0], &[true], 0.9, 0.8);
        for p in 0..2 {
            let w = b.weights[p];
            let expect = w[0] * b.advantages[2 * p] + w[1] * b.advantages[2 * p + 1];
            assert!((b.combined_adv[p] - expect).abs() < 1e-6);
        }
        // Per objective: A_k(1) = r_k(1), A_k(0) = r_k(0) + 0.9·0.8·A_k(1).
        assert!((b.advantages[1] - (-2.0 + 0.72 * 3.0)).abs() < 1e-6);
    }
}
