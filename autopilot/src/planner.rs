//! The high-level planner seam: whatever turns an observation into the paper's action
//! a = [Δx, Δy, Δz, v_target] ∈ [-1, 1]⁴. A trained network (`autopilot::net::Policy`, a model
//! directory such as `models/dist-err`) plugs in through `Brain` as `NetBrain`; a proportional
//! "go-to" planner (`PController`) flies the same loop without one, so the SIL can be built and
//! tested on its own. Goal handling lives here too: the policy only ever saw goals about a metre
//! away (2.24 m at evaluation), so a farther goal is fed as a carrot on the line toward it.

use crate::config::ExecutorConfig;
use crate::net::Policy;
use crate::observe::{Layout, TRAINED_GOAL};
use nalgebra::Vector3;
use std::path::Path;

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

/// A trained policy: deterministic mean actions, recurrent state cleared at each episode.
pub struct NetBrain {
    policy: Policy,
    layout: Layout,
    name: String,
}

impl NetBrain {
    /// Load a model directory and check that it fits this autopilot: an observation layout we
    /// build, and the action scaling the executor applies.
    pub fn load(dir: &Path, exec: &ExecutorConfig) -> Result<NetBrain, String> {
        let policy =
            Policy::load(dir).map_err(|e| format!("cannot load {}: {e}", dir.display()))?;
        let card = policy.card();
        let layout = match (card.obs_dim, card.preference_input) {
            (12, false) => Layout::Kinematic,
            (15, false) => Layout::Extended,
            (16, true) => Layout::Preference,
            (d, p) => {
                return Err(format!(
                    "{}: observation of {d} entries (preference input {p}) is not one the autopilot builds",
                    dir.display()
                ))
            }
        };
        if card.act_dim != 4 {
            return Err(format!(
                "{}: {} actions, the executor takes 4",
                dir.display(),
                card.act_dim
            ));
        }
        let s = &card.action_scaling;
        let same = |a: f32, b: f64| (a as f64 - b).abs() < 1e-6;
        if !(same(s.delta_m, exec.delta_m)
            && same(s.speed_scale, exec.speed_scale)
            && same(s.speed_offset, exec.speed_offset))
        {
            return Err(format!(
                "{}: trained with action scaling Δ {} m, speed {}·(a+{}), the executor is configured otherwise",
                dir.display(),
                s.delta_m,
                s.speed_scale,
                s.speed_offset
            ));
        }
        let name = format!("{} ({})", dir.display(), card.agent);
        Ok(NetBrain {
            policy,
            layout,
            name,
        })
    }
}

impl Brain for NetBrain {
    fn act(&mut self, obs: &[f32]) -> [f32; 4] {
        let a = self.policy.act(obs);
        std::array::from_fn(|i| a.get(i).copied().filter(|x| x.is_finite()).unwrap_or(0.0))
    }

    fn reset(&mut self) {
        self.policy.reset();
    }

    fn layout(&self) -> Layout {
        self.layout
    }

    fn name(&self) -> String {
        self.name.clone()
    }
}

/// Where the shipped default model lives.
pub const DEFAULT_MODEL: &str = "models/default";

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

/// Pick a brain from the `--policy` argument: `p-controller`, a model directory, or `auto` (the
/// shipped `models/default` when it exists, the p-controller until then).
pub fn from_arg(arg: &str, exec: &ExecutorConfig) -> Result<Box<dyn Brain>, String> {
    match arg {
        "p-controller" => Ok(Box::new(PController::new(exec.delta_m))),
        "auto"
            if Path::new(DEFAULT_MODEL)
                .join(crate::net::CARD_FILE)
                .exists() =>
        {
            Ok(Box::new(NetBrain::load(Path::new(DEFAULT_MODEL), exec)?))
        }
        "auto" => Ok(Box::new(PController::new(exec.delta_m))),
        dir => Ok(Box::new(NetBrain::load(Path::new(dir), exec)?)),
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
        let exec = ExecutorConfig::default();
        assert_eq!(
            from_arg("p-controller", &exec).unwrap().name(),
            "p-controller"
        );
        let e = from_arg("no/such/model", &exec).err().unwrap();
        assert!(e.contains("no/such/model"), "{e}");
    }

    #[test]
    fn a_trained_model_loads_as_a_brain_when_one_is_shipped() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/dist-err");
        if !dir.join("card.json").exists() {
            return;
        }
        let mut b = NetBrain::load(&dir, &ExecutorConfig::default()).unwrap();
        assert_eq!(b.layout(), Layout::Extended);
        let mut obs = vec![0f32; 15];
        obs[0] = 2.0;
        let a = b.act(&obs);
        assert_eq!(a, b.act(&obs), "deterministic");
        assert!(a.iter().all(|x| x.abs() <= 1.0));
        let other = ExecutorConfig {
            delta_m: 0.1,
            ..ExecutorConfig::default()
        };
        assert!(
            NetBrain::load(&dir, &other).is_err(),
            "wrong action scaling is refused"
        );
    }
}
