//! Small envs with known optima for the learners' tests.

use crate::env::{Env, Step};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// 1-D point mass: x₀ ~ U(−1, 1), x ← x + 0.2·a, reward −x², 20 steps then truncated.
/// The optimal policy a = clip(−5x) gives return −Σ_t max(|x₀| − 0.2t, 0)² (greedy is optimal).
pub struct PointMass {
    pub rng: ChaCha8Rng,
    pub x: f32,
    t: usize,
}

pub const POINT_MASS_STEPS: usize = 20;

impl PointMass {
    pub fn new(seed: u64) -> Self {
        PointMass {
            rng: ChaCha8Rng::seed_from_u64(seed),
            x: 0.0,
            t: 0,
        }
    }

    pub fn optimal_action(x: f32) -> f32 {
        (-5.0 * x).clamp(-1.0, 1.0)
    }
}

impl Env for PointMass {
    fn obs_dim(&self) -> usize {
        1
    }
    fn act_dim(&self) -> usize {
        1
    }
    fn reset(&mut self) -> Vec<f32> {
        self.x = self.rng.random_range(-1.0..1.0);
        self.t = 0;
        vec![self.x]
    }
    fn step(&mut self, a: &[f32]) -> Step {
        self.x += 0.2 * a[0];
        self.t += 1;
        let r = -self.x * self.x;
        Step {
            obs: vec![self.x],
            reward: r,
            objectives: [r, 0.0],
            terminated: false,
            truncated: self.t >= POINT_MASS_STEPS,
        }
    }
}

/// Memory task: a cue c = ±1 is visible only in the first observation ([c, 1], then [0, 0]);
/// every later step pays −(a − c)², the episode lasts `len` steps and terminates.
/// A memoryless policy can do no better than a = 0 (return −(len − 1)); recalling c gives 0.
pub struct Cue {
    rng: ChaCha8Rng,
    cue: f32,
    t: usize,
    len: usize,
}

impl Cue {
    pub fn new(seed: u64, len: usize) -> Self {
        Cue {
            rng: ChaCha8Rng::seed_from_u64(seed),
            cue: 0.0,
            t: 0,
            len,
        }
    }
}

impl Env for Cue {
    fn obs_dim(&self) -> usize {
        2
    }
    fn act_dim(&self) -> usize {
        1
    }
    fn reset(&mut self) -> Vec<f32> {
        self.cue = if self.rng.random::<bool>() { 1.0 } else { -1.0 };
        self.t = 0;
        vec![self.cue, 1.0]
    }
    fn step(&mut self, a: &[f32]) -> Step {
        let r = if self.t == 0 {
            0.0
        } else {
            -(a[0] - self.cue).powi(2)
        };
        self.t += 1;
        Step {
            obs: vec![0.0, 0.0],
            reward: r,
            objectives: [r, 0.0],
            terminated: self.t >= self.len,
            truncated: false,
        }
    }
}

/// Two objectives on the point mass: [−x², −a²]; the preference w ~ U(0, 1) is drawn per
/// episode and shown as the second observation entry. The scalar reward is w·nav + (1 − w)·effort.
/// High w should drive hard to the goal, low w should barely move.
pub struct PrefPointMass {
    inner: PointMass,
    w: f32,
}

impl PrefPointMass {
    pub fn new(seed: u64) -> Self {
        PrefPointMass {
            inner: PointMass::new(seed),
            w: 0.5,
        }
    }
}

impl Env for PrefPointMass {
    fn obs_dim(&self) -> usize {
        2
    }
    fn act_dim(&self) -> usize {
        1
    }
    fn reset(&mut self) -> Vec<f32> {
        let x = self.inner.reset()[0];
        self.w = self.inner.rng.random_range(0.0..1.0);
        vec![x, self.w]
    }
    fn step(&mut self, a: &[f32]) -> Step {
        let s = self.inner.step(a);
        let objectives = [s.reward, -a[0] * a[0]];
        // w weighs the effort objective, as SER_W weighs the action error.
        let reward = objectives[0] + 4.0 * self.w * objectives[1];
        Step {
            obs: vec![s.obs[0], self.w],
            reward,
            objectives,
            ..s
        }
    }
}
