//! The evaluation grid of table metrics: every agent flown once, deterministically, from (2, 0, 0) to
//! (0, 0, 1) under a constant disturbance along x, z (−0.1 … 0.1 N) or xyz (−0.15 … 0.15 N), and the
//! per-episode metrics: cumulative R_nav, distance travelled, smoothness, average ascent step,
//! converged, and the action-error curves (figs rew_*, t_*, ae_*). Also the action-error statistics
//! under the 0.075 N xyz wind (tables err1_base, err2_dist_err) that the reachability analysis reads.

use crate::env::{Agent, Env, EnvConfig, IdealModel, QuadEnv};
use crate::experiments::metrics;
use crate::experiments::stats::Gaussian3;
use nalgebra::Vector3;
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
    let goal = cfg.goal;
    let dt = cfg.physics.dt();
    let steps = cfg.episode_steps as usize;
    let mut env = QuadEnv::new(cfg);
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
impl Actor for autopilot::planner::PController {
    fn reset(&mut self) {}

    fn act(&mut self, obs: &[f32]) -> [f32; 4] {
        autopilot::planner::Brain::act(self, obs)
    }
}

impl Actor for autopilot::net::Policy {
    fn reset(&mut self) {
        autopilot::net::Policy::reset(self);
    }

    fn act(&mut self, obs: &[f32]) -> [f32; 4] {
        let a = autopilot::net::Policy::act(self, obs);
        std::array::from_fn(|i| a.get(i).copied().unwrap_or(0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use autopilot::planner::PController;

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
