//! The one RL step of marq: observe → (the planner acts) → execute → record. The training
//! environment and the autopilot's GUIDED loop both call this, so a policy flies on exactly the
//! observation and the action-error state it trained on — including `dist-err-learned`, whose error
//! is measured against the learned ideal dynamics in flight as in training.
//!
//! Per step: the goal shown to the policy is the goal itself or a carrot on the line toward it
//! (`planner::carrot`); the raw action is scaled (`Action::from_raw`), its target pulled inside the
//! fence, flown closed-loop by the executor and PID, and the leaky action error updated against
//! p_t + Δ (eqs. c1–c3, err_states) or against the ideal model's prediction.
//!
//! A residual planner (the flight profile's) outputs a correction to the p-controller's step: the
//! action flown is clip(p-step + raw) on Δ, and clip(−1 + 2·raw) on the speed (so raw ∈ [0, 1]
//! spans the whole speed range), so a zero output is the p-controller itself — speed 0, at most
//! 5 cm per axis toward the goal, at rest on it — and what the network learns is only what beats
//! it (speed, aim-off against the wind).

use crate::classical::Classical;
use crate::config::Config;
use crate::executor::{Action, Executor, Mode, Outcome};
use crate::fence::Fence;
use crate::observe::{Layout, Observer};
use crate::pid::Pid;
use crate::planner;
use crate::plant::{Estimate, Plant, PlantError};
use nalgebra::Vector3;
use std::sync::Arc;

/// A model of where an action should take the vehicle under ideal conditions (the mean of eq.
/// state_trans), learned where no closed form exists (section "Connection to Model-based RL").
pub trait IdealModel: Send + Sync + std::fmt::Debug {
    /// Predicted displacement p_{t+1} − p_t for the 12-d kinematic observation and the raw action.
    fn displacement(&self, kinematic_obs: &[f32], action: &[f32; 4]) -> Vector3<f64>;
}

/// How far inside the fence a planner's target is pulled [m].
pub const FENCE_MARGIN_M: f64 = 0.25;

/// What one RL step did.
#[derive(Clone, Debug)]
pub struct StepRecord {
    /// The planner's raw output.
    pub raw: [f32; 4],
    /// The action in [-1, 1]⁴ that was scaled and flown (the raw output, or for a residual
    /// planner the p-controller's step plus it).
    pub applied: [f32; 4],
    /// The action as flown (after the fence).
    pub action: Action,
    /// The displacement the action error is measured against (Δ, or the ideal model's).
    pub expected: Vector3<f64>,
    pub outcome: Outcome,
    /// The leaky action-error state after the step.
    pub error_state: Vector3<f64>,
}

/// The flight code one RL step runs: PID, executor, observer, and what the step is measured against.
#[derive(Clone, Debug)]
pub struct Stepper {
    pub pid: Pid,
    pub executor: Executor,
    pub observer: Observer,
    /// Measure the action error against this model instead of p_t + Δ.
    pub ideal: Option<Arc<dyn IdealModel>>,
    /// Farthest goal distance the policy is shown [m]; `None` shows the goal as it is.
    pub carrot_m: Option<f64>,
    /// Pull every target inside this fence (by [`FENCE_MARGIN_M`]).
    pub fence: Option<Fence>,
    /// The planner outputs corrections to the p-controller's step (module docs).
    pub residual: bool,
    /// What a residual planner corrects instead of the p-controller: a classical planner, which
    /// decides first at every step (the flight layout shows its action to the planner).
    pub base: Option<Classical>,
    /// The base's action for the step being decided (the p-step's, or `base`'s).
    base_action: [f32; 4],
    /// The base starts a new flight at its next decision.
    base_fresh: bool,
    goal: Vector3<f64>,
}

impl Stepper {
    pub fn new(cfg: &Config, layout: Layout, mode: Mode, goal: Vector3<f64>) -> Self {
        let mut observer = Observer::new(layout, goal);
        observer.error_state = cfg.observer.error_state;
        Stepper {
            pid: Pid::new(
                cfg.vehicle.clone(),
                cfg.pid.clone(),
                1.0 / cfg.executor.control_hz,
            ),
            executor: Executor::new(cfg.executor.clone(), mode),
            observer,
            ideal: None,
            carrot_m: None,
            fence: None,
            residual: false,
            base: None,
            base_action: [0.0, 0.0, 0.0, -1.0],
            base_fresh: true,
            goal,
        }
    }

    /// The goal in the world frame.
    pub fn goal(&self) -> Vector3<f64> {
        self.goal
    }

    pub fn set_goal(&mut self, goal: Vector3<f64>) {
        self.goal = goal;
        self.observer.goal = goal;
    }

    /// A new episode: the action-error state starts at zero, and the PID's integrators too unless
    /// `keep_integrators` (the paper's code never reset them).
    pub fn reset(&mut self, keep_integrators: bool) {
        if !keep_integrators {
            self.pid.reset();
        }
        self.observer.reset();
        self.base_fresh = true;
    }

    /// The goal the policy is shown from `pos`.
    pub fn shown_goal(&self, pos: &Vector3<f64>) -> Vector3<f64> {
        match self.carrot_m {
            Some(m) => planner::carrot(pos, &self.goal, m),
            None => self.goal,
        }
    }

    /// The observation at `est`.
    pub fn observe(&mut self, est: &Estimate) -> Vec<f32> {
        let mut obs = Vec::with_capacity(self.observer.layout.dim());
        self.observe_into(est, &mut obs);
        obs
    }

    /// Like `observe`, into a reused buffer. The first observation after a reset also applies the
    /// reset's update of the error state where the profile keeps it so (`Observer::begin_at`).
    pub fn observe_into(&mut self, est: &Estimate, obs: &mut Vec<f32>) {
        self.observer.goal = self.shown_goal(&est.pos);
        self.observer.begin_at(&est.pos);
        self.observer.pid_force = self.pid.integral_force();
        self.observer.fence = self.fence;
        self.base_action = self.decide_base(est);
        self.observer.base_action = self.base_action;
        self.observer.observe_into(est, obs);
    }

    /// The base's action from `est`: the classical planner's when there is one (it keeps its own
    /// state, so it decides once per step, here), else the p-step toward the shown goal.
    fn decide_base(&mut self, est: &Estimate) -> [f32; 4] {
        let shown = self.shown_goal(&est.pos);
        match &mut self.base {
            Some(c) => {
                let fresh = std::mem::take(&mut self.base_fresh);
                c.decide(&crate::planner::Decision {
                    obs: &[],
                    est,
                    goal: self.goal,
                    shown_goal: shown,
                    scaling: &self.executor.cfg,
                    episode_start: fresh,
                })
            }
            None => planner::p_step(&(shown - est.pos), self.executor.cfg.delta_m),
        }
    }

    /// Fly the raw action `raw` (missing entries are 0) from the plant's current state:
    /// [`Stepper::prepare`], the executor, [`Stepper::record`].
    pub fn step<P: Plant>(&mut self, plant: &mut P, raw: &[f32]) -> Result<StepRecord, PlantError> {
        let p = self.prepare(&plant.estimate(), raw);
        let outcome = self.executor.execute(plant, &mut self.pid, &p.action)?;
        Ok(self.record(p, outcome))
    }

    /// The first half of a step: what the raw action `raw` flies from `start` (the residual's
    /// base, the scaling, the fence) and what its error will be measured against. A batched
    /// executor runs the action of many steppers at once between this and [`Stepper::record`].
    pub fn prepare(&self, start: &Estimate, raw: &[f32]) -> Prepared {
        let raw: [f32; 4] = std::array::from_fn(|i| raw.get(i).copied().unwrap_or(0.0));
        let applied = if self.residual {
            let base = match self.base {
                // A classical base decided when the step was observed.
                Some(_) => self.base_action,
                None => planner::p_step(
                    &(self.shown_goal(&start.pos) - start.pos),
                    self.executor.cfg.delta_m,
                ),
            };
            std::array::from_fn(|i| {
                let r = if raw[i].is_finite() { raw[i] } else { 0.0 };
                let gain = if i == 3 { 2.0 } else { 1.0 };
                (base[i] + gain * r).clamp(-1.0, 1.0)
            })
        } else {
            raw
        };
        let cfg = &self.executor.cfg;
        let mut action = Action::from_raw(&applied.map(f64::from), cfg);
        if let Some(fence) = &self.fence {
            let target = fence.clamp(&(start.pos + action.delta), FENCE_MARGIN_M);
            if target != start.pos + action.delta {
                action = Action::toward(target - start.pos, action.speed, cfg);
            }
        }
        let expected = match &self.ideal {
            None => action.delta,
            Some(model) => {
                let kin = Observer::new(Layout::Kinematic, self.shown_goal(&start.pos));
                let kin = kin.observe(start);
                model.displacement(&kin, &applied.map(|x| x.clamp(-1.0, 1.0)))
            }
        };
        Prepared {
            raw,
            applied,
            action,
            expected,
        }
    }

    /// The second half of a step: the action error of what the executor did with `p`.
    pub fn record(&mut self, p: Prepared, outcome: Outcome) -> StepRecord {
        self.observer
            .record_action(&outcome.start, &p.expected, &outcome.end);
        StepRecord {
            raw: p.raw,
            applied: p.applied,
            action: p.action,
            expected: p.expected,
            outcome,
            error_state: self.observer.error(),
        }
    }
}

/// A step decided but not yet flown ([`Stepper::prepare`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prepared {
    pub raw: [f32; 4],
    pub applied: [f32; 4],
    /// What the executor is to fly.
    pub action: Action,
    pub expected: Vector3<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::plant::{Estimate, Plant, PlantError};
    use nalgebra::UnitQuaternion;

    /// A plant that moves exactly to wherever the PID is sent, one period later (enough to see
    /// what the step asked for).
    struct Teleport {
        est: Estimate,
        last_rpm: [f64; 4],
    }

    impl Plant for Teleport {
        fn estimate(&self) -> Estimate {
            self.est
        }
        fn actuate(
            &mut self,
            rpm: &[f64; 4],
            trace: &mut Vec<Vector3<f64>>,
        ) -> Result<(), PlantError> {
            self.last_rpm = *rpm;
            self.est.time += 1.0 / 240.0;
            trace.push(self.est.pos);
            Ok(())
        }
        fn coast(&mut self, trace: &mut Vec<Vector3<f64>>) -> Result<(), PlantError> {
            self.est.time += 1.0 / 240.0;
            trace.push(self.est.pos);
            Ok(())
        }
    }

    fn at(pos: Vector3<f64>) -> Teleport {
        Teleport {
            est: Estimate {
                pos,
                att: UnitQuaternion::identity(),
                vel: Vector3::zeros(),
                body_rates: Vector3::zeros(),
                time: 0.0,
            },
            last_rpm: [0.0; 4],
        }
    }

    #[test]
    fn a_residual_planner_flies_the_p_controller_when_it_outputs_zero() {
        let goal = Vector3::new(0.3, -2.0, 1.0);
        let mut s = Stepper::new(&Config::flight(), Layout::Flight, Mode::ClosedLoop, goal);
        s.residual = true;
        let mut plant = at(Vector3::new(0.0, 0.0, 1.0));
        let r = s.step(&mut plant, &[0.0; 4]).unwrap();
        // The p-step: 0.3 m of x (0.6 of the 0.5 m scale), a full step toward y, speed 0.
        assert!((r.applied[0] - 0.6).abs() < 1e-6 && r.applied[1] == -1.0 && r.applied[2] == 0.0);
        assert_eq!(r.applied[3], -1.0);
        assert!(
            (r.action.delta - Vector3::new(0.3, -0.5, 0.0)).norm() < 1e-6,
            "f32 actions"
        );
        assert_eq!(r.action.speed, 0.0);
        // A correction adds to it (and the speed channel spans its range from zero).
        let r = s.step(&mut plant, &[-0.6, 0.5, 0.2, 1.0]).unwrap();
        assert!(
            r.applied[0].abs() < 1e-6 && r.applied[1] == -0.5 && (r.applied[2] - 0.2).abs() < 1e-6
        );
        assert_eq!(r.applied[3], 1.0);
        assert_eq!(r.raw, [-0.6, 0.5, 0.2, 1.0]);
    }

    #[test]
    fn no_planner_output_takes_a_target_outside_the_fence() {
        let fence = Fence {
            radius_m: 2.0,
            alt_m: 1.5,
        };
        let mut s = Stepper::new(
            &Config::flight(),
            Layout::Flight,
            Mode::ClosedLoop,
            Vector3::new(0.0, 0.0, 1.0),
        );
        s.fence = Some(fence);
        // At the edge, asked to go further out and up.
        let mut plant = at(Vector3::new(1.76, 0.0, 1.24));
        let r = s.step(&mut plant, &[1.0, 0.0, 1.0, 1.0]).unwrap();
        let target = r.outcome.target;
        assert!(fence.contains(&target), "{target:?}");
        assert!(target.xy().norm() <= fence.radius_m - FENCE_MARGIN_M + 1e-9);
        assert!(target.z <= fence.alt_m - FENCE_MARGIN_M + 1e-9);
        assert_eq!(
            r.action.delta,
            target - r.outcome.start,
            "the action as flown"
        );
        // Inside, nothing changes.
        let mut plant = at(Vector3::new(0.0, 0.0, 1.0));
        let r = s.step(&mut plant, &[1.0, 0.0, -1.0, -1.0]).unwrap();
        assert!((r.action.delta - Vector3::new(0.5, 0.0, -0.5)).norm() < 1e-12);
    }

    #[test]
    fn the_error_is_measured_against_the_ideal_model_when_there_is_one() {
        #[derive(Debug)]
        struct ThreeCmUp;
        impl IdealModel for ThreeCmUp {
            fn displacement(&self, kin: &[f32], a: &[f32; 4]) -> Vector3<f64> {
                assert_eq!(kin.len(), 12);
                assert!(a.iter().all(|x| x.abs() <= 1.0));
                Vector3::new(0.0, 0.0, 0.03)
            }
        }
        let goal = Vector3::new(0.0, 0.0, 1.0);
        let mut s = Stepper::new(&Config::default(), Layout::Extended, Mode::ClosedLoop, goal);
        s.ideal = Some(Arc::new(ThreeCmUp));
        let mut plant = at(Vector3::zeros());
        let r = s.step(&mut plant, &[0.0, 0.0, 1.0, -1.0]).unwrap();
        assert_eq!(r.expected, Vector3::new(0.0, 0.0, 0.03));
        // The teleport plant never moves: the error is −3 cm, not −5 cm.
        assert!((r.error_state - Vector3::new(0.0, 0.0, -0.03)).norm() < 1e-6);
    }
}
