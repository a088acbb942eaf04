//! The flight task's episodes, flown by the autopilot's own flight loop (`flight::flight_loop`):
//! the mode machine armed in GUIDED with the episode's goal, the parameter table the env was
//! configured with (SER_W set to the episode's preference), and an env step from one decision of
//! the planner to the next — the action's control periods, and any periods the PID hold flies
//! near the goal before the planner is asked again. The episode ends as the arrival test judges a
//! flight, with the hold in it: within ARR_TOL for `FlightTask::settle_s` and handed to the PID
//! hold (a success), out of the fence (the loop's failsafe has taken over) or
//! tipped past 90° (a failure), or out of time.

use super::*;
use flight::flight_loop::{Control, FlightLoop};
use flight::fsm::{FenceFailsafe, Verdict};
use flight::params;

/// The running episode's bookkeeping.
#[derive(Clone, Debug, Default)]
pub(super) struct Episode {
    /// Since when the vehicle has been within ARR_TOL [s].
    within_since: Option<f64>,
    /// When the episode began [s of sim time].
    start_time: f64,
    /// The PID hold had the vehicle at the last period's end.
    held: bool,
}

/// How an env step of the flight task ended.
struct Ended {
    outcome: flight_task::Outcome,
    truncated: bool,
}

impl QuadEnv {
    /// A new flight task episode: draw it, place the vehicle, arm GUIDED toward the goal, and fly
    /// to the planner's first decision (an episode that ends before it, which the task's start
    /// distances make rare, is drawn again).
    pub(super) fn flight_reset(&mut self) -> Vec<f32> {
        for _ in 0..16 {
            if let Some(obs) = self.try_flight_reset() {
                return obs;
            }
        }
        let est = self.plant.estimate();
        self.loop_mut().observation(&est)
    }

    fn try_flight_reset(&mut self) -> Option<Vec<f32>> {
        let task = self.cfg.task.clone();
        let model = match &task {
            Some(task) => {
                let d = task.draw(&mut self.task_rng, task.episode_s);
                self.cfg.start = d.start;
                self.cfg.goal = d.goal;
                self.plant.world.wind = d.wind;
                self.plant.world.wind_frame = d.frame;
                d.model
            }
            None => flight_task::ModelError::NONE,
        };
        self.plant.world.params = model.apply(&self.cfg.physics);
        self.plant.world.reset(self.cfg.start);
        self.plant.set_latency(model.latency_periods);
        let preference = self
            .preference_rng
            .as_mut()
            .map(sample_preference)
            .unwrap_or(self.cfg.flight_loop_preference());
        let Pilot::Loop(fl, ep) = &mut self.pilot else {
            unreachable!("the flight task flies the loop")
        };
        let table = self.cfg.flight_loop.clone().unwrap_or_default();
        let ap = &self.cfg.autopilot;
        let stepper = fl.stepper.clone();
        **fl = FlightLoop::new(ap, stepper, table);
        let _ = fl.params.set(params::SER_W, preference as f32);
        fl.fsm.sim_back(false);
        let here = self.plant.estimate().pos;
        let ready = fl.fsm.arm() == Verdict::Accepted
            && fl.fsm.set_mode(4, &here) == Verdict::Accepted
            && fl.fsm.set_goal(&self.cfg.goal, &fl.params).is_ok();
        debug_assert!(ready, "the task's goals lie in the fence");
        fl.take_notices();
        *ep = Episode {
            within_since: None,
            start_time: self.plant.world.time(),
            held: false,
        };
        self.t = 0;
        self.phase = Phase::Plan;
        // The first decision (the hold may fly first when the start is near the goal).
        let (_, ended) = self.fly_to_decision();
        let est = self.plant.estimate();
        let obs = self.loop_mut().observation(&est);
        ended.is_none().then_some(obs)
    }

    fn loop_mut(&mut self) -> &mut FlightLoop {
        match &mut self.pilot {
            Pilot::Loop(fl, _) => fl,
            Pilot::Step(_) => unreachable!("the flight task flies the loop"),
        }
    }

    /// Control periods until the planner is to decide or the episode ends: their cost in time
    /// (`count_outside`), and how it ended if it did.
    fn fly_to_decision(&mut self) -> (f64, Option<Ended>) {
        let mut outside = 0.0;
        let mut trace = Vec::new();
        loop {
            if let Some(end) = self.episode_end() {
                return (outside, Some(end));
            }
            let est = self.plant.estimate();
            let Pilot::Loop(fl, _) = &mut self.pilot else {
                unreachable!()
            };
            let control = fl.period(&est);
            fl.fsm.notices.clear();
            trace.clear();
            match control {
                Control::Decide => return (outside, None),
                Control::Motors(rpm) => self.plant.actuate(&rpm, &mut trace),
                Control::Coast => self.plant.coast(&mut trace),
            }
            .expect("the in-process plant cannot fail");
            outside += self.count_outside();
        }
    }

    /// After a period: its cost in time — `time_cost` while outside ARR_TOL (what time to arrive
    /// measures), `hold_cost` while not yet handed to the PID hold (PLN_HOLD_RAD > 0), which then
    /// holds the goal to its integral's precision — with the within-ARR_TOL clock kept.
    fn count_outside(&mut self) -> f64 {
        let truth = self.plant.truth();
        let goal = self.cfg.goal;
        let task = self.cfg.task.clone().unwrap_or_default();
        let Pilot::Loop(fl, ep) = &mut self.pilot else {
            unreachable!()
        };
        let tol = fl.params.get(params::ARR_TOL);
        let held = fl.params.get(params::PLN_HOLD_RAD) <= 0.0
            || (fl.phase() == Phase::Hold && !fl.acting());
        ep.held = held;
        let mut cost = 0.0;
        if (truth.pos - goal).norm() <= tol {
            ep.within_since.get_or_insert(truth.time);
        } else {
            ep.within_since = None;
            cost += task.time_cost;
        }
        if !held {
            cost += task.hold_cost;
        }
        cost * fl.dt()
    }

    /// Whether the episode is over with the vehicle at `est` (judged on the true state).
    fn episode_end(&self) -> Option<Ended> {
        let Pilot::Loop(fl, ep) = &self.pilot else {
            unreachable!()
        };
        let truth = self.plant.truth();
        let task = self.cfg.task.clone().unwrap_or_default();
        let flipped = truth.att.to_rotation_matrix()[(2, 2)] < 0.0;
        if fl.fsm.fence_failsafe != FenceFailsafe::Clear || flipped {
            return Some(Ended {
                outcome: flight_task::Outcome::Crashed,
                truncated: false,
            });
        }
        if ep.held
            && ep
                .within_since
                .is_some_and(|t| truth.time - t >= task.settle_s)
        {
            return Some(Ended {
                outcome: flight_task::Outcome::Arrived,
                truncated: false,
            });
        }
        (truth.time - ep.start_time >= task.episode_s).then_some(Ended {
            outcome: flight_task::Outcome::Flying,
            truncated: true,
        })
    }

    /// One env step of the flight task: the planner's action `a` from this decision to the next.
    pub(super) fn flight_step(&mut self, a: &[f32]) -> (Step, StepInfo) {
        let task = self.cfg.task.clone().unwrap_or_default();
        let goal = self.cfg.goal;
        let start = self.plant.truth();
        let est = self.plant.estimate();
        let mut trace = Vec::new();
        let first = self.loop_mut().act(&est, a);
        match first {
            Control::Motors(rpm) => self.plant.actuate(&rpm, &mut trace),
            Control::Coast => self.plant.coast(&mut trace),
            Control::Decide => unreachable!("an action's first period commands the motors"),
        }
        .expect("the in-process plant cannot fail");
        let mut cost = self.count_outside();
        let (more, ended) = self.fly_to_decision();
        cost += more;
        self.t += 1;
        let end = self.plant.truth();
        let (residual, w) = (self.cfg.residual, self.cfg.weights);
        let now = self.plant.estimate();
        let fl = self.loop_mut();
        let rec = fl.take_step();
        let info = match &rec {
            Some(r) => StepInfo {
                action: r.action,
                outcome: r.outcome.clone(),
                error_state: r.error_state,
            },
            // The episode ended mid-action (or the failsafe stopped it): what it had flown.
            None => {
                let action = fl.stepper.prepare(&est, a).action;
                StepInfo {
                    action,
                    outcome: Outcome {
                        start: est.pos,
                        target: est.pos + action.delta,
                        end: end.pos,
                        duration_s: end.time - start.time,
                        control_steps: 0,
                        trajectory: Vec::new(),
                    },
                    error_state: fl.stepper.observer.error(),
                }
            }
        };
        let outcome = ended
            .as_ref()
            .map_or(flight_task::Outcome::Flying, |e| e.outcome);
        let mut nav = flight_task::nav_reward(
            &task,
            (start.pos - goal).norm(),
            (end.pos - goal).norm(),
            cost,
            outcome,
        );
        if residual {
            nav -= task.residual_penalty(&a_array(a));
        }
        let err = reward::err(&info.error_state);
        let pref = fl.stepper.observer.preference;
        let r = w.nav * nav + w.err * pref * err;
        let obs = fl.observation(&now);
        let step = Step {
            obs,
            reward: r as f32,
            objectives: [nav as f32, err as f32],
            terminated: ended.as_ref().is_some_and(|e| !e.truncated),
            truncated: ended.as_ref().is_some_and(|e| e.truncated),
        };
        (step, info)
    }
}

fn a_array(a: &[f32]) -> [f32; 4] {
    std::array::from_fn(|i| a.get(i).copied().unwrap_or(0.0))
}

impl EnvConfig {
    /// The preference a flight-loop env flies with when none is drawn: its table's SER_W.
    pub(super) fn flight_loop_preference(&self) -> f64 {
        self.flight_loop
            .as_ref()
            .map_or(0.5, |p| p.get(params::SER_W))
    }
}
