//! The high-level planner seam: whatever turns an observation into the paper's action
//! a = [Δx, Δy, Δz, v_target] ∈ [-1, 1]⁴. The trained network (`autopilot::net`, landing with the
//! training issue) plugs in through `Brain`; until then a proportional "go-to" planner flies the
//! same loop so the SIL can be built and tested. Goal handling lives here too: the policy only ever
//! saw goals about a metre away (2.24 m at evaluation), so a farther goal is fed as a carrot on the
//! line toward it.

use crate::observe::{Layout, TRAINED_GOAL};
use nalgebra::Vector3;

/// An RL policy as the flight loop sees it. Deterministic: the same observations give the same
/// actions, which the HIL equivalence test relies on.
pub trait Brain {
    /// The next raw action for an observation laid out as `layout()`.
    fn act(&mut self, obs: &[f32]) -> [f32; 4];
    /// Start of an episode (clears recurrent state).
    fn reset(&mut self);
    /// The observation this brain takes.
    fn layout(&self) -> Layout;
    /// For logs and the demo summary.
    fn name(&self) -> String;
}

/// Step toward the goal by at most Δ per axis (a = clamp(d / Δ)), speed 0: the closed-loop PID
/// lands on each waypoint. Reads only the goal-relative position of the observation, so it works
/// with every layout.
#[derive(Clone, Debug)]
pub struct PController {
    /// The executor's Δ scale [m] (0.05).
    pub delta_m: f64,
    pub layout: Layout,
}

impl PController {
    pub fn new(delta_m: f64) -> Self {
        PController {
            delta_m,
            layout: Layout::Extended,
        }
    }
}

impl Brain for PController {
    fn act(&mut self, obs: &[f32]) -> [f32; 4] {
        let p = |i: usize| obs.get(i).copied().unwrap_or(0.0) as f64;
        let d = TRAINED_GOAL - Vector3::new(p(0), p(1), p(2));
        let a = d.map(|x| {
            let v = x / self.delta_m;
            if v.is_finite() {
                v.clamp(-1.0, 1.0)
            } else {
                0.0
            }
        });
        [a.x as f32, a.y as f32, a.z as f32, -1.0]
    }

    fn reset(&mut self) {}

    fn layout(&self) -> Layout {
        self.layout
    }

    fn name(&self) -> String {
        "p-controller".into()
    }
}

/// Default longest goal distance the policy is shown [m]: just above the paper's evaluation
/// distance √5 ≈ 2.236 m, so the paper's flight is untouched and anything farther is chunked.
pub const DEFAULT_CARROT_M: f64 = 2.25;

/// The point the policy is told to reach: the goal itself, or the point `max_dist` along the line
/// toward it when it is farther.
pub fn carrot(pos: &Vector3<f64>, goal: &Vector3<f64>, max_dist: f64) -> Vector3<f64> {
    let d = goal - pos;
    let n = d.norm();
    if n > max_dist && n.is_finite() && max_dist > 0.0 {
        pos + d * (max_dist / n)
    } else {
        *goal
    }
}

/// Pick a brain from the `--policy` argument.
pub fn from_arg(arg: &str, delta_m: f64) -> Result<Box<dyn Brain>, String> {
    match arg {
        "p-controller" => Ok(Box::new(PController::new(delta_m))),
        other => Err(format!(
            "cannot load policy `{other}`: trained-policy inference (autopilot::net) has not landed yet; use --policy p-controller"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn p_controller_steps_toward_the_trained_goal_at_most_one_delta() {
        let mut b = PController::new(0.05);
        // Policy frame: at (2, 0, 0) the goal (0, 0, 1) is far: full steps, speed 0.
        assert_eq!(b.act(&[2.0, 0.0, 0.0]), [-1.0, 0.0, 1.0, -1.0]);
        // Close: proportional.
        let a = b.act(&[0.01, -0.02, 1.0]);
        assert!((a[0] + 0.2).abs() < 1e-6 && (a[1] - 0.4).abs() < 1e-6 && a[2].abs() < 1e-6);
        // Garbage in, nothing wild out.
        let a = b.act(&[f32::NAN, f32::INFINITY, 0.0]);
        assert!(a.iter().all(|x| x.is_finite() && x.abs() <= 1.0));
        assert_eq!(b.act(&[]), [0.0, 0.0, 1.0, -1.0]);
    }

    #[test]
    fn carrot_keeps_far_goals_within_the_trained_distance() {
        let pos = Vector3::new(0.0, 0.0, 1.0);
        let far = Vector3::new(10.0, 0.0, 1.0);
        let c = carrot(&pos, &far, 2.2);
        assert!((c - Vector3::new(2.2, 0.0, 1.0)).norm() < 1e-12);
        // On the line, at exactly the distance.
        assert!(((c - pos).norm() - 2.2).abs() < 1e-12);
        let diag = Vector3::new(-3.0, 4.0, 1.0);
        let c = carrot(&pos, &diag, 2.2);
        assert!(((c - pos).norm() - 2.2).abs() < 1e-12);
        assert!((c - pos).normalize().dot(&(diag - pos).normalize()) > 1.0 - 1e-12);
        // Near goals pass through; the paper's evaluation (2,0,0)→(0,0,1) is not chunked.
        let near = Vector3::new(0.5, 0.5, 1.2);
        assert_eq!(carrot(&pos, &near, 2.2), near);
        let paper = Vector3::new(0.0, 0.0, 1.0);
        assert_eq!(
            carrot(&Vector3::new(2.0, 0.0, 0.0), &paper, DEFAULT_CARROT_M),
            paper
        );
    }

    #[test]
    fn policy_argument() {
        assert_eq!(
            from_arg("p-controller", 0.05).unwrap().name(),
            "p-controller"
        );
        assert!(from_arg("models/default", 0.05)
            .err()
            .unwrap()
            .contains("p-controller"));
    }
}
