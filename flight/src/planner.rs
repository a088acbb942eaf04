//! The high-level planner seam: whatever turns an observation into the paper's action
//! a = [Δx, Δy, Δz, v_target] ∈ [-1, 1]⁴. A trained network (`flight::net::Policy`, a model
//! directory such as `models/dist-err`) plugs in through `Brain` as `NetBrain`; a proportional
//! "go-to" planner (`PController`) flies the same loop without one, so the SIL can be built and
//! tested on its own. Goal handling lives here too: the policy only ever saw goals about a metre
//! away (2.24 m at evaluation), so a farther goal is fed as a carrot on the line toward it.

use crate::config::{Config, ExecutorConfig};
use crate::net::dynamics::LearnedDynamics;
use crate::net::Policy;
use crate::observe::{Layout, TRAINED_GOAL};
use crate::plant::Estimate;
use crate::profile::Profile;
use crate::rl_step::IdealModel;
use nalgebra::Vector3;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// What a planner knows when the flight loop asks it for the next action: the observation the
/// trained policies read, and the state estimate and goals behind it (what a classical planner
/// reads instead).
#[derive(Clone, Copy, Debug)]
pub struct Decision<'a> {
    /// The observation, laid out as the brain's `layout()`.
    pub obs: &'a [f32],
    pub est: &'a Estimate,
    /// The goal flown to (world frame) ...
    pub goal: Vector3<f64>,
    /// ... and the goal shown to the policy (the carrot on the line toward it when far).
    pub shown_goal: Vector3<f64>,
    /// How raw actions are scaled.
    pub scaling: &'a ExecutorConfig,
    /// The first decision of a flight or of a new goal.
    pub episode_start: bool,
}

/// A planner as the flight loop sees it. Deterministic: the same observations give the same
/// actions, which the HIL equivalence test relies on.
pub trait Brain {
    /// The next raw action for an observation laid out as `layout()`.
    fn act(&mut self, obs: &[f32]) -> [f32; 4];
    /// The next raw action for a decision of the flight loop (by default: `act` on its
    /// observation; classical planners read the estimate instead).
    fn decide(&mut self, d: &Decision) -> [f32; 4] {
        self.act(d.obs)
    }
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

    /// The p-controller reading observations laid out as `layout`.
    pub fn with_layout(delta_m: f64, layout: Layout) -> Self {
        PController { delta_m, layout }
    }
}

/// The p-controller's raw action for the goal `rel` = goal − p away: each axis a = clamp(rel/Δ),
/// speed a[3] = −1 (0 m/s). Garbage in gives no motion out.
pub fn p_step(rel: &Vector3<f64>, delta_m: f64) -> [f32; 4] {
    let a = rel.map(|x| {
        let v = x / delta_m;
        if v.is_finite() {
            v.clamp(-1.0, 1.0)
        } else {
            0.0
        }
    });
    [a.x as f32, a.y as f32, a.z as f32, -1.0]
}

impl Brain for PController {
    fn act(&mut self, obs: &[f32]) -> [f32; 4] {
        let p = |i: usize| obs.get(i).copied().unwrap_or(0.0) as f64;
        // Where the goal sits in the observation's position frame.
        let goal = if self.layout == Layout::Flight {
            Vector3::zeros()
        } else {
            TRAINED_GOAL
        };
        p_step(&(goal - Vector3::new(p(0), p(1), p(2))), self.delta_m)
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
        Self::from_policy(policy, dir, exec)
    }

    /// A loaded policy as a brain (the checks of `load`).
    pub fn from_policy(
        policy: Policy,
        dir: &Path,
        exec: &ExecutorConfig,
    ) -> Result<NetBrain, String> {
        let card = policy.card();
        let layout = match (card.obs_dim, card.preference_input) {
            (12, false) => Layout::Kinematic,
            (15, false) => Layout::Extended,
            (16, true) => Layout::Preference,
            (30, true) => Layout::Flight,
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

/// Where the shipped default model lives, relative to the repository (or `MARQ_MODELS`).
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

/// The shipped default model directory: `$MARQ_MODELS/default`, else `models/default` below the
/// working directory, else below any ancestor of the running executable (so `target/release/sil`
/// finds the repository's models from anywhere). `None` when none exists.
pub fn default_model_dir() -> Option<PathBuf> {
    let has_card = |d: &Path| d.join(crate::net::CARD_FILE).exists();
    if let Ok(root) = std::env::var("MARQ_MODELS") {
        let d = Path::new(&root).join("default");
        return has_card(&d).then_some(d);
    }
    let here = PathBuf::from(DEFAULT_MODEL);
    if has_card(&here) {
        return Some(here);
    }
    let exe = std::env::current_exe().ok()?;
    exe.ancestors()
        .skip(1)
        .map(|a| a.join(DEFAULT_MODEL))
        .find(|d| has_card(d))
}

/// A planner ready to fly: the brain, the autopilot it must fly with, and what its action error
/// is measured against.
pub struct Choice {
    pub brain: Box<dyn Brain>,
    /// The profile it belongs to (a model's card says; the p-controller takes the asked one).
    pub profile: Profile,
    pub config: Config,
    pub ideal: Option<Arc<dyn IdealModel>>,
    /// Its outputs are corrections to the p-controller's step (`rl_step`) ...
    pub residual: bool,
    /// ... or to this classical planner's.
    pub base: Option<crate::classical::Classical>,
    /// The model directory it came from.
    pub dir: Option<PathBuf>,
}

impl Choice {
    /// The RL step this planner flies through, configured as it was trained.
    pub fn stepper(&self, goal: Vector3<f64>) -> crate::rl_step::Stepper {
        let mut s = crate::rl_step::Stepper::new(
            &self.config,
            self.brain.layout(),
            crate::executor::Mode::ClosedLoop,
            goal,
        );
        s.ideal = self.ideal.clone();
        s.residual = self.residual;
        s.base = self.base.clone();
        s
    }
}

/// Pick the planner from the `--policy` argument: `p-controller`, a classical planner
/// (`p-step:…`, `follower:…`, `classical`), a model directory, or `auto` (the shipped
/// `models/default`; the p-controller if no such directory is found). A model flies
/// with the autopilot its card records unless `config` overrides it; `profile` is the profile asked
/// for (a model of another profile is refused; the p-controller flies it, the flight profile by
/// default).
pub fn choose(
    arg: &str,
    profile: Option<Profile>,
    config: Option<Config>,
) -> Result<Choice, String> {
    if arg.starts_with("p-step") || arg.starts_with("follower") {
        let classical: crate::classical::Classical = arg.parse().map_err(|e| format!("{e}"))?;
        let profile = profile.unwrap_or(Profile::Flight);
        return Ok(Choice {
            brain: classical.brain(),
            profile,
            config: config.unwrap_or_else(|| profile.autopilot()),
            ideal: None,
            residual: false,
            base: None,
            dir: None,
        });
    }
    let dir = match arg {
        "p-controller" => None,
        "auto" => default_model_dir(),
        dir => Some(PathBuf::from(dir)),
    };
    let Some(dir) = dir else {
        let profile = profile.unwrap_or(Profile::Flight);
        let config = config.unwrap_or_else(|| profile.autopilot());
        let layout = if profile == Profile::Flight {
            Layout::Flight
        } else {
            Layout::Extended
        };
        return Ok(Choice {
            brain: Box::new(PController::with_layout(config.executor.delta_m, layout)),
            profile,
            config,
            ideal: None,
            residual: false,
            base: None,
            dir: None,
        });
    };
    let policy = Policy::load(&dir).map_err(|e| format!("cannot load {}: {e}", dir.display()))?;
    let card = policy.card().clone();
    if let Some(p) = profile.filter(|p| *p != card.profile) {
        return Err(format!(
            "{} was trained in the {} profile, not {}: drop --profile or pick another model",
            dir.display(),
            card.profile.name(),
            p.name()
        ));
    }
    let config = config.unwrap_or_else(|| card.autopilot_config());
    let ideal: Option<Arc<dyn IdealModel>> = match card.ideal_model_dir(&dir) {
        Some(d) => Some(Arc::new(LearnedDynamics::load(&d).map_err(|e| {
            format!("{}: its ideal-dynamics model: {e}", dir.display())
        })?)),
        None => None,
    };
    let base = match &card.residual_base {
        Some(b) => Some(
            b.parse::<crate::classical::Classical>()
                .map_err(|e| format!("{}: its residual base: {e}", dir.display()))?,
        ),
        None => None,
    };
    let brain = NetBrain::from_policy(policy, &dir, &config.executor)?;
    Ok(Choice {
        brain: Box::new(brain),
        profile: card.profile,
        config,
        ideal,
        residual: card.residual,
        base,
        dir: Some(dir),
    })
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
        let c = choose("p-controller", None, None).unwrap();
        assert_eq!(c.brain.name(), "p-controller");
        assert_eq!(
            c.profile,
            Profile::Flight,
            "the product's autopilot by default"
        );
        assert_eq!(c.config, Config::flight());
        assert_eq!(c.brain.layout(), Layout::Flight);
        let c = choose("p-controller", Some(Profile::Physical), None).unwrap();
        assert_eq!(c.config, Config::default());
        let e = choose("no/such/model", None, None).err().unwrap();
        assert!(e.contains("no/such/model"), "{e}");
    }

    #[test]
    fn the_p_controller_steps_to_the_goal_in_the_flight_frame() {
        let mut b = PController::with_layout(0.05, Layout::Flight);
        // p − goal = (0.02, −1, 0): 2 cm past on x, a metre short on y.
        let a = b.act(&[0.02, -1.0, 0.0]);
        assert!((a[0] + 0.4).abs() < 1e-6 && a[1] == 1.0 && a[2] == 0.0 && a[3] == -1.0);
    }

    #[test]
    fn a_shipped_model_loads_as_a_brain() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/dist-err");
        assert!(
            dir.join("card.json").exists(),
            "models/dist-err ships with the repository"
        );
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
