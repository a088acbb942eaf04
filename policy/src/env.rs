//! The environment interface PPO trains against, and (with the policy-training issue) the paper's
//! quadrotor navigation environment built from the `sim` world and the autopilot's executor.

/// What one environment step returns.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// Observation after the step (on `terminated`/`truncated`: the final observation of the episode).
    pub obs: Vec<f32>,
    /// The scalar training reward.
    pub reward: f32,
    /// The objectives separately, [R_nav, R_err] (vector reward for multi-objective learning).
    pub objectives: [f32; 2],
    /// The episode ended in a terminal state (no bootstrapping).
    pub terminated: bool,
    /// The episode hit its time limit (PPO bootstraps with V(obs)).
    pub truncated: bool,
}

/// An episodic environment with continuous actions in [-1, 1]^act_dim. Deterministic given its seed.
pub trait Env: Send {
    fn obs_dim(&self) -> usize;
    fn act_dim(&self) -> usize;
    /// Start a new episode and return its first observation.
    fn reset(&mut self) -> Vec<f32>;
    /// Apply one action (already clipped to [-1, 1] by the caller).
    fn step(&mut self, action: &[f32]) -> Step;
}
