//! The evaluation grid of table metrics: every agent flown once, deterministically, from (2, 0, 0) to
//! (0, 0, 1) under a constant disturbance along x, z (−0.1 … 0.1 N) or xyz (−0.15 … 0.15 N), and the
//! per-episode metrics: cumulative R_nav, distance travelled, smoothness, average ascent step,
//! converged, and the action-error curves (figs rew_*, t_*, ae_*). Also the action-error statistics
//! under the 0.075 N xyz wind (tables err1_base, err2_dist_err) that the reachability analysis reads.
//!
//! The paper's table came from a second rollout its test script flew on the same env after the
//! deterministic `evaluate_policy` episode (docs/sources.md, "The paper's code": training and test scripts, `test_nav_*.py`): two resets
//! (the vectorised env's automatic one and the script's), then 100 RL steps with *sampled* actions
//! (`model.predict` without `deterministic`; the LSTM's state not passed, so zero at every step),
//! logging the observed positions; its notebook computed the metrics from those 100 positions
//! ([`CodeMetrics`]). [`Evaluation::episode`] flies that rollout too when given the policy's noise.

use crate::experiments::metrics;
use crate::experiments::stats::Gaussian3;
use flight::Profile;
use learn::env::{Agent, Env, EnvConfig, IdealModel, QuadEnv};
use nalgebra::Vector3;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// A deterministic policy: observation in, raw action in [-1, 1]⁴ out.
pub trait Actor {
    /// Start of an episode (clears recurrent state).
    fn reset(&mut self);
    fn act(&mut self, obs: &[f32]) -> [f32; 4];
}

/// Direction of the evaluation disturbance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    X,
    Z,
    Xyz,
}

impl Direction {
    pub const ALL: [Direction; 3] = [Direction::X, Direction::Z, Direction::Xyz];

    pub fn name(self) -> &'static str {
        match self {
            Direction::X => "x",
            Direction::Z => "z",
            Direction::Xyz => "xyz",
        }
    }

    /// The paper's magnitudes for this direction [N].
    pub fn magnitudes(self) -> [f64; 5] {
        match self {
            Direction::X | Direction::Z => [-0.1, -0.05, 0.0, 0.05, 0.1],
            Direction::Xyz => [-0.15, -0.075, 0.0, 0.075, 0.15],
        }
    }

    pub fn force(self, magnitude: f64) -> Vector3<f64> {
        match self {
            Direction::X => Vector3::new(magnitude, 0.0, 0.0),
            Direction::Z => Vector3::new(0.0, 0.0, magnitude),
            Direction::Xyz => Vector3::repeat(magnitude),
        }
    }
}

/// One evaluation episode.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Episode {
    pub direction: Direction,
    pub magnitude: f64,
    /// Σ R_nav (undiscounted, as evaluate_policy).
    pub reward: f64,
    pub distance_travelled: f64,
    pub smoothness: f64,
    pub ascent_step: f64,
    pub converged: bool,
    pub final_distance: f64,
    /// Per RL step: ‖Δ‖ − ‖executed‖ (the paper's action-error curve).
    pub intended_minus_executed: Vec<f64>,
    /// Per RL step: e = p_{t+1} − (p_t + Δ).
    pub action_errors: Vec<[f64; 3]>,
    /// Per RL step: end position.
    pub positions: Vec<[f64; 3]>,
    /// Mean simulated seconds per RL step.
    pub step_seconds: f64,
    /// The paper's code's metrics from its sampled rollout (`None` when flown without noise).
    #[serde(default)]
    pub code: Option<CodeMetrics>,
}

/// The metrics as the paper's code computed them: its notebook (`viz_log_traj.ipynb`) on the 100
/// observed positions p₀ … p₉₉ its test script logged during the sampled rollout.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CodeMetrics {
    /// Σ ‖p_{i+1} − p_i‖ over the 99 segments [m].
    pub distance_travelled: f64,
    /// Mean ‖p_i − 2p_{i+1} + p_{i+2}‖² [m²].
    pub smoothness: f64,
    /// Mean ‖p_i − p_{i+1}‖ over the first 5 steps [m] (the executed step, not the action).
    pub ascent_step: f64,
    /// ‖p₉₉ − goal‖ < 0.20 m.
    pub converged: bool,
    pub final_distance: f64,
    /// Σ R_nav over the rollout (sampled actions).
    pub reward: f64,
    /// The logged positions, in the policy's frame (clipped as observed).
    pub positions: Vec<[f64; 3]>,
}

/// The policy's action noise for the paper's sampled rollout: a ~ clip(μ + σ·ε, −1, 1), ε ~ N(0, I)
/// from a stream seeded by `seed`, with the recurrent state cleared before every action when
/// `stateless` (the paper's script never passed the LSTM state back in).
#[derive(Clone, Debug)]
pub struct Noise {
    pub std: Vec<f64>,
    pub seed: u64,
    pub stateless: bool,
}

impl Noise {
    /// The noise of a trained model: σ = exp(log_std) from its weights file; stateless for an LSTM.
    pub fn of_model(dir: &std::path::Path, seed: u64) -> Result<Noise, String> {
        let t = flight::net::Tensors::load(&dir.join(flight::net::WEIGHTS_FILE))
            .map_err(|e| format!("{}: {e}", dir.display()))?;
        let card = flight::net::Policy::load(dir)
            .map_err(|e| format!("{}: {e}", dir.display()))?
            .card()
            .clone();
        let (_, log_std) = t
            .get(flight::net::LOG_STD)
            .ok_or_else(|| format!("{}: no log_std in the weights", dir.display()))?;
        Ok(Noise {
            std: log_std.iter().map(|&l| (l as f64).exp()).collect(),
            seed,
            stateless: card.arch == flight::net::Arch::Lstm,
        })
    }
}

/// Where and how the evaluation episodes are flown.
#[derive(Clone, Debug)]
pub struct Evaluation {
    pub profile: Profile,
    /// The start (the paper: (2, 0, 0); the runs of its saved models: (1, 0, 0)).
    pub start: Vector3<f64>,
    /// The learned ideal dynamics the error state is measured against (dist-err-learned).
    pub ideal: Option<Arc<dyn IdealModel>>,
}

/// The paper's evaluation start.
pub const PAPER_START: Vector3<f64> = Vector3::new(2.0, 0.0, 0.0);

/// Where the test script of the paper's saved models started (`INIT_XYZS = (1, 0, 0)` in
/// `test_nav.py` and `test_nav_err.py` when they were committed; their trajectory files begin at
/// x = 1): the start of the returns in docs/sources.md, "The paper's code": saved artefacts.
pub const SAVED_MODELS_START: Vector3<f64> = Vector3::new(1.0, 0.0, 0.0);

impl Evaluation {
    /// The paper's evaluation in `profile`.
    pub fn paper(profile: Profile) -> Self {
        Evaluation {
            profile,
            start: PAPER_START,
            ideal: None,
        }
    }

    /// One case: the deterministic episode, and with `noise` the paper's sampled rollout after it.
    pub fn episode(
        &self,
        agent: Agent,
        actor: &mut dyn Actor,
        direction: Direction,
        magnitude: f64,
        noise: Option<&Noise>,
    ) -> Episode {
        let mut cfg =
            EnvConfig::evaluation_in(self.profile, agent, direction.force(magnitude), self.start);
        cfg.ideal = self.ideal.clone();
        let mut env = QuadEnv::new(cfg);
        let mut ep = fly(&mut env, actor, direction, magnitude);
        ep.code = noise.map(|n| {
            let salt = (direction as u64) << 32 ^ (magnitude * 1e4).round() as i64 as u64;
            code_rollout(&mut env, actor, n, salt)
        });
        ep
    }

    /// The whole grid: 3 directions × 5 magnitudes.
    pub fn grid(&self, agent: Agent, actor: &mut dyn Actor, noise: Option<&Noise>) -> Vec<Episode> {
        Direction::ALL
            .iter()
            .flat_map(|&d| d.magnitudes().map(|m| (d, m)))
            .map(|(d, m)| self.episode(agent, actor, d, m, noise))
            .collect()
    }
}

/// Fly one evaluation episode.
pub fn episode(
    agent: Agent,
    actor: &mut dyn Actor,
    direction: Direction,
    magnitude: f64,
) -> Episode {
    episode_with(agent, actor, direction, magnitude, None)
}

/// Fly one evaluation episode with the action error measured against `ideal` (dist-err-learned).
pub fn episode_with(
    agent: Agent,
    actor: &mut dyn Actor,
    direction: Direction,
    magnitude: f64,
    ideal: Option<Arc<dyn IdealModel>>,
) -> Episode {
    let mut cfg = EnvConfig::evaluation(agent, direction.force(magnitude));
    cfg.ideal = ideal;
    fly(&mut QuadEnv::new(cfg), actor, direction, magnitude)
}

/// The deterministic episode on a fresh env (`evaluate_policy`'s one episode).
fn fly(env: &mut QuadEnv, actor: &mut dyn Actor, direction: Direction, magnitude: f64) -> Episode {
    let goal = env.cfg.goal;
    let dt = env.cfg.physics.dt();
    let steps = env.cfg.episode_steps as usize;
    let mut obs = env.reset();
    actor.reset();
    let mut traj = vec![env.world().state.pos];
    let (mut reward, mut seconds) = (0.0, 0.0);
    let mut scaled = Vec::with_capacity(steps);
    let mut ime = Vec::with_capacity(steps);
    let mut errors = Vec::with_capacity(steps);
    let mut positions = Vec::with_capacity(steps);
    loop {
        let a = actor.act(&obs);
        let (step, info) = env.step_full(&a);
        let o = &info.outcome;
        reward += step.objectives[0] as f64;
        seconds += o.duration_s;
        traj.extend_from_slice(&o.trajectory[1..]);
        scaled.push(info.action.scaled());
        ime.push(metrics::intended_minus_executed(
            &info.action.delta,
            &o.start,
            &o.end,
        ));
        errors.push(o.error().into());
        positions.push(o.end.into());
        obs = step.obs;
        if step.truncated || step.terminated {
            break;
        }
    }
    let end = *traj.last().expect("the trajectory has the start");
    let step_seconds = seconds / positions.len().max(1) as f64;
    Episode {
        direction,
        magnitude,
        reward,
        distance_travelled: metrics::distance_travelled(&traj),
        smoothness: metrics::smoothness(&traj, dt),
        ascent_step: metrics::average_ascent_step(&scaled, metrics::ASCENT_STEPS),
        converged: metrics::converged(&end, &goal),
        final_distance: (end - goal).norm(),
        intended_minus_executed: ime,
        action_errors: errors,
        positions,
        step_seconds,
        code: None,
    }
}

/// The paper's test script after its `evaluate_policy` episode, on the same env: the vectorised
/// env's automatic reset and the script's own, then [`metrics::CODE_ROLLOUT_STEPS`] sampled
/// actions, logging the observed position before each.
fn code_rollout(env: &mut QuadEnv, actor: &mut dyn Actor, noise: &Noise, salt: u64) -> CodeMetrics {
    let goal_in_policy_frame = flight::observe::TRAINED_GOAL;
    let mut rng =
        rand_chacha::ChaCha8Rng::seed_from_u64(noise.seed ^ salt.wrapping_mul(0x9E37_79B9));
    env.reset();
    let mut obs = env.reset();
    actor.reset();
    let mut positions = Vec::with_capacity(metrics::CODE_ROLLOUT_STEPS);
    let mut reward = 0.0;
    for _ in 0..metrics::CODE_ROLLOUT_STEPS {
        positions.push([obs[0] as f64, obs[1] as f64, obs[2] as f64]);
        if noise.stateless {
            actor.reset();
        }
        let mean = actor.act(&obs);
        let a: [f32; 4] = std::array::from_fn(|i| {
            let e = learn::init::normal(&mut rng) as f64;
            let s = noise.std.get(i).copied().unwrap_or(0.0);
            (mean[i] as f64 + s * e).clamp(-1.0, 1.0) as f32
        });
        let step = env.step(&a);
        reward += step.objectives[0] as f64;
        obs = step.obs;
        if step.terminated || step.truncated {
            obs = env.reset();
        }
    }
    let p: Vec<Vector3<f64>> = positions.iter().map(|q| Vector3::from(*q)).collect();
    let last = *p.last().expect("100 positions");
    CodeMetrics {
        distance_travelled: metrics::distance_travelled(&p),
        smoothness: metrics::code_smoothness(&p),
        ascent_step: metrics::code_ascent_step(&p, metrics::CODE_ASCENT_STEPS),
        converged: metrics::code_converged(&last, &goal_in_policy_frame),
        final_distance: (last - goal_in_policy_frame).norm(),
        reward,
        positions,
    }
}

/// The whole grid for one actor: 3 directions × 5 magnitudes.
pub fn grid(agent: Agent, actor: &mut dyn Actor) -> Vec<Episode> {
    grid_with(agent, actor, None)
}

/// `grid` with a learned ideal-dynamics model for the error state.
pub fn grid_with(
    agent: Agent,
    actor: &mut dyn Actor,
    ideal: Option<Arc<dyn IdealModel>>,
) -> Vec<Episode> {
    Direction::ALL
        .iter()
        .flat_map(|&d| d.magnitudes().map(|m| (d, m)))
        .map(|(d, m)| episode_with(agent, actor, d, m, ideal.clone()))
        .collect()
}

/// Action-error statistics of one agent under a constant wind (the paper: 0.075 N along xyz), in the
/// format the reachability analysis reads (`docs/data/err-stats/<agent>.json`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ErrorStats {
    pub agent: String,
    pub wind: String,
    pub n: usize,
    pub mean: [f64; 3],
    pub cov: [[f64; 3]; 3],
    pub std: [f64; 3],
    pub step_seconds: f64,
}

pub fn error_stats(agent: &str, ep: &Episode) -> ErrorStats {
    let sample: Vec<Vector3<f64>> = ep.action_errors.iter().map(|e| Vector3::from(*e)).collect();
    let g = Gaussian3::fit(&sample);
    ErrorStats {
        agent: agent.to_string(),
        wind: format!("{},{}", ep.magnitude, ep.direction.name()),
        n: g.n,
        std: g.std(),
        mean: g.mean,
        cov: g.cov,
        step_seconds: ep.step_seconds,
    }
}

/// The autopilot's proportional go-to planner: straight at the goal at the Δ limit, speed 0 — the
/// hand-written reference the tests fly.
impl Actor for flight::planner::PController {
    fn reset(&mut self) {}

    fn act(&mut self, obs: &[f32]) -> [f32; 4] {
        flight::planner::Brain::act(self, obs)
    }
}

impl Actor for flight::net::Policy {
    fn reset(&mut self) {
        flight::net::Policy::reset(self);
    }

    fn act(&mut self, obs: &[f32]) -> [f32; 4] {
        let a = flight::net::Policy::act(self, obs);
        std::array::from_fn(|i| a.get(i).copied().unwrap_or(0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use flight::planner::PController;

    #[test]
    fn a_straight_planner_converges_and_its_metrics_add_up() {
        // Straight at the goal at the 5 cm limit, speed 0: a hand-written reference planner.
        let ep = episode(
            Agent::Baseline,
            &mut PController::new(0.05),
            Direction::X,
            0.05,
        );
        assert!(ep.converged, "final distance {}", ep.final_distance);
        assert_eq!(ep.positions.len(), 102);
        // It must cover at least the straight-line distance √5 from (2,0,0) to (0,0,1).
        assert!(
            ep.distance_travelled >= 5f64.sqrt() - 0.1,
            "{}",
            ep.distance_travelled
        );
        assert!(ep.reward < 0.0);
        // Every ascent action moves ≤ 5 cm per axis with speed 0: ‖a‖ ≤ √3·0.05.
        assert!(
            ep.ascent_step > 0.05 && ep.ascent_step <= 0.0867,
            "{}",
            ep.ascent_step
        );
        let s = error_stats("straight", &ep);
        assert_eq!(s.n, 102);
        assert_eq!(s.wind, "0.05,x");
        assert!((s.step_seconds - 2.0).abs() < 1e-9);
    }

    #[test]
    fn the_grid_has_the_papers_fifteen_cases() {
        let cases: Vec<_> = Direction::ALL
            .iter()
            .flat_map(|&d| d.magnitudes().map(move |m| (d, m)))
            .collect();
        assert_eq!(cases.len(), 15);
        assert_eq!(Direction::Xyz.force(0.075), Vector3::repeat(0.075));
    }
}
