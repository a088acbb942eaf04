//! The one flight loop: what the vehicle computes in one control period, as a pure function of the
//! state estimate, in the order a flight stack runs it —
//!
//! 1. supervise: the land detector (`Fsm::update`, fed the last period's motor command), the
//!    geofence (`Fsm::check_fence`), AUTO's progress through the mission (`Fsm::auto_step`),
//!    RTL's legs (`Fsm::rtl_step`);
//! 2. what the mode asks (`Fsm::activity`): motors off, hold a point, land, or fly to a goal —
//!    the planner one RL action at a time through the shared RL step (`rl_step::Stepper`), handed
//!    to the PID hold near the goal and back when pushed out (`handover`);
//! 3. the PID → motor command.
//!
//! Everything it is configured with comes from the parameter table each period (`Params`: SER_W,
//! ARR_TOL, V_MAX, FENCE_RAD/ALT, LAND_SPEED, PLN_CARROT, PLN_HOLD_RAD), so a set applies at once
//! and nothing is declared twice. The autopilot's runner calls it with the HIL link's estimate and
//! keeps only sockets and clocks; `policy arrival` and the flight profile's training env call it
//! with the in-process sim's. When the planner is to act, the period returns [`Control::Decide`]
//! and the caller supplies the action ([`FlightLoop::act`]): a brain in flight
//! ([`FlightLoop::fly`]), PPO's policy in training.

use crate::config::Config;
use crate::executor::{Flying, Next};
use crate::fence::Fence;
use crate::fsm::{Activity, Fsm, Notice};
use crate::handover::{Handover, Phase};
use crate::params::{self, Params};
use crate::pid::Target;
use crate::planner::{Brain, Decision};
use crate::plant::Estimate;
use crate::rl_step::{Prepared, StepRecord, Stepper};
use nalgebra::Vector3;

/// What the caller does with this control period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Control {
    /// Send these motor speeds [RPM] for the period.
    Motors([f64; 4]),
    /// A period with no applied force at all (the paper-code profile's force-free step).
    Coast,
    /// The planner must choose the next action: build the observation
    /// ([`FlightLoop::observation`]) and hand the action to [`FlightLoop::act`], which returns
    /// this period's command.
    Decide,
}

/// The flight stack's state between control periods.
#[derive(Clone, Debug)]
pub struct FlightLoop {
    pub fsm: Fsm,
    pub params: Params,
    /// PID, executor and observer: the RL step training and flight share.
    pub stepper: Stepper,
    phase: Phase,
    /// The action being flown and how it was decided.
    flying: Option<(Prepared, Flying)>,
    /// The last finished RL step, until the caller takes it.
    finished: Option<StepRecord>,
    /// Where the planner's last finished action aimed (the hand-over waits for it to ask for the
    /// goal); cleared with each new goal.
    last_aim: Option<Vector3<f64>>,
    /// The next decision starts a flight or a goal (the brain's recurrent state is cleared).
    episode_start: bool,
    /// The epoch whose activity runs (a new one aborts the action and re-anchors the landing).
    seen_epoch: Option<u64>,
    land_target: Vector3<f64>,
    /// The last period's motor command (`None`: off or coasting), for the land detector.
    last_rpm: Option<[f64; 4]>,
    /// The motors' floor [RPM].
    min_rpm: f64,
    dt: f64,
}

impl FlightLoop {
    /// A loop flying `stepper` (built for the autopilot configuration `cfg`), with the mode
    /// machine at boot and the parameter table `params`.
    pub fn new(cfg: &Config, stepper: Stepper, params: Params) -> FlightLoop {
        let v = &cfg.vehicle;
        FlightLoop {
            fsm: Fsm::default(),
            params,
            stepper,
            phase: Phase::Plan,
            flying: None,
            finished: None,
            last_aim: None,
            episode_start: true,
            seen_epoch: None,
            land_target: Vector3::zeros(),
            last_rpm: None,
            min_rpm: v.pwm2rpm_scale * v.min_pwm + v.pwm2rpm_const,
            dt: 1.0 / cfg.executor.control_hz,
        }
    }

    /// The control period [s].
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Who flies GUIDED now.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Whether an RL action is being flown.
    pub fn acting(&self) -> bool {
        self.flying.is_some()
    }

    /// The last finished RL step (each is returned once).
    pub fn take_step(&mut self) -> Option<StepRecord> {
        self.finished.take()
    }

    /// The mode machine's lines for the ground station since the last call.
    pub fn take_notices(&mut self) -> Vec<Notice> {
        std::mem::take(&mut self.fsm.notices)
    }

    /// One control period with the vehicle at `est`: supervise, then what the mode asks.
    pub fn period(&mut self, est: &Estimate) -> Control {
        self.supervise(est);
        let control = self.control(est);
        self.last_rpm = match control {
            Control::Motors(rpm) => Some(rpm),
            Control::Coast | Control::Decide => None,
        };
        control
    }

    /// The land detector, the fence and AUTO, on this period's estimate.
    fn supervise(&mut self, est: &Estimate) {
        if let Some(rpm) = self.last_rpm {
            self.fsm.motors_at_floor = rpm.iter().all(|r| *r <= self.min_rpm + 1.0);
        }
        self.fsm.update(&est.pos, &est.vel, self.dt);
        self.fsm.check_fence(est.time, &est.pos, &self.params);
        self.fsm.auto_step(&est.pos, est.time, &mut self.params);
        self.fsm.rtl_step(&est.pos, &self.params);
    }

    fn control(&mut self, est: &Estimate) -> Control {
        let activity = self.fsm.activity();
        if self.seen_epoch != Some(self.fsm.epoch) {
            // A mode change, disarm or failsafe: whatever action was running stops here.
            self.seen_epoch = Some(self.fsm.epoch);
            self.land_target = est.pos;
            self.flying = None;
        }
        if activity != Activity::Off && self.fsm.take_flight_start() {
            self.start_flight();
        }
        let p = &self.params;
        match activity {
            Activity::Off => Control::Motors([0.0; 4]),
            Activity::Hold(at) => {
                let target = Target {
                    yaw: self.fsm.yaw,
                    ..Target::hold(at)
                };
                Control::Motors(self.stepper.pid.control(est, &target))
            }
            Activity::Land => {
                let speed = p.get(params::LAND_SPEED);
                self.land_target.z = (self.land_target.z - speed * self.dt).max(-0.2);
                let target = Target {
                    pos: self.land_target,
                    vel: Vector3::new(0.0, 0.0, -speed),
                    yaw: self.fsm.yaw,
                };
                Control::Motors(self.stepper.pid.control(est, &target))
            }
            Activity::Guided(goal) => self.guided(est, goal),
        }
    }

    /// A flight starts from the ground: everything fresh, as a training episode starts.
    fn start_flight(&mut self) {
        self.stepper.observer.end_episode();
        self.stepper.reset(false);
        self.phase = Phase::Plan;
        self.flying = None;
        self.last_aim = None;
        self.episode_start = true;
    }

    /// A new goal is a new episode for the planner; the PID keeps flying.
    fn new_goal(&mut self, goal: Vector3<f64>) {
        self.stepper.set_goal(goal);
        self.stepper.observer.end_episode();
        self.stepper.reset(true);
        self.phase = Phase::Plan;
        self.flying = None;
        self.last_aim = None;
        self.episode_start = true;
    }

    /// The parameters GUIDED flies with, applied every period.
    fn configure(&mut self, goal: Vector3<f64>) {
        let p = &self.params;
        let s = &mut self.stepper;
        s.set_goal(goal);
        s.carrot_m = Some(p.get(params::PLN_CARROT));
        s.fence = Some(Fence {
            radius_m: p.get(params::FENCE_RAD),
            alt_m: p.get(params::FENCE_ALT),
        });
        s.observer.preference = p.get(params::SER_W);
        s.executor.cfg.v_max = p.get(params::V_MAX);
    }

    fn handover(&self) -> Handover {
        Handover::within(self.params.get(params::PLN_HOLD_RAD))
    }

    fn guided(&mut self, est: &Estimate, goal: Vector3<f64>) -> Control {
        if self.fsm.take_new_goal() {
            self.new_goal(goal);
        }
        self.configure(goal);
        if let Some((prepared, mut flying)) = self.flying.take() {
            match self
                .stepper
                .executor
                .next(&mut flying, &mut self.stepper.pid, est)
            {
                Next::Motors(rpm) => {
                    self.flying = Some((prepared, flying));
                    return Control::Motors(rpm);
                }
                Next::Coast => {
                    self.flying = Some((prepared, flying));
                    return Control::Coast;
                }
                Next::Done(outcome) => {
                    let rec = self.stepper.record(prepared, outcome);
                    self.announce_arrival(&rec.outcome.end, &goal);
                    self.last_aim = Some(rec.outcome.target);
                    self.finished = Some(rec);
                }
            }
        }
        self.phase = self.handover().next(
            self.phase,
            &est.pos,
            &est.vel,
            &goal,
            self.last_aim.as_ref(),
        );
        match self.phase {
            Phase::Hold => {
                self.announce_arrival(&est.pos, &goal);
                // The planners were trained facing yaw 0 and fly so; the hold at the goal turns to
                // the heading the ground station asked for.
                let target = Target {
                    yaw: self.fsm.yaw,
                    ..Target::hold(goal)
                };
                Control::Motors(self.stepper.pid.control(est, &target))
            }
            Phase::Plan => Control::Decide,
        }
    }

    fn announce_arrival(&mut self, pos: &Vector3<f64>, goal: &Vector3<f64>) {
        let err = (pos - goal).norm();
        if err <= self.params.get(params::ARR_TOL) {
            self.fsm.arrived(err);
        }
    }

    /// The observation the planner decides on (after [`Control::Decide`]).
    pub fn observation(&mut self, est: &Estimate) -> Vec<f32> {
        self.stepper.observe(est)
    }

    /// The decision after [`Control::Decide`] for the observation `obs`.
    pub fn decision<'a>(&'a self, est: &'a Estimate, obs: &'a [f32]) -> Decision<'a> {
        Decision {
            obs,
            est,
            goal: self.stepper.goal(),
            shown_goal: self.stepper.shown_goal(&est.pos),
            scaling: &self.stepper.executor.cfg,
            episode_start: self.episode_start,
        }
    }

    /// Fly the planner's raw action `raw` from `est` (after [`Control::Decide`]): this period's
    /// command.
    pub fn act(&mut self, est: &Estimate, raw: &[f32]) -> Control {
        self.episode_start = false;
        let prepared = self.stepper.prepare(est, raw);
        let mut flying = self.stepper.executor.begin(est, &prepared.action, 0.0);
        let control = match self
            .stepper
            .executor
            .next(&mut flying, &mut self.stepper.pid, est)
        {
            Next::Motors(rpm) => Control::Motors(rpm),
            Next::Coast => Control::Coast,
            Next::Done(outcome) => {
                // An action of no duration: recorded, and the goal held for the period.
                self.last_aim = Some(outcome.target);
                self.finished = Some(self.stepper.record(prepared, outcome));
                let goal = self.stepper.goal();
                return self.hold_for(est, goal);
            }
        };
        self.flying = Some((prepared, flying));
        self.last_rpm = match control {
            Control::Motors(rpm) => Some(rpm),
            _ => None,
        };
        control
    }

    fn hold_for(&mut self, est: &Estimate, goal: Vector3<f64>) -> Control {
        let rpm = self.stepper.pid.control(est, &Target::hold(goal));
        self.last_rpm = Some(rpm);
        Control::Motors(rpm)
    }

    /// One period with `brain` deciding whenever the planner is to act: the command to send.
    pub fn fly(&mut self, est: &Estimate, brain: &mut dyn Brain) -> Control {
        match self.period(est) {
            Control::Decide => {
                if self.episode_start {
                    brain.reset();
                }
                let obs = self.observation(est);
                let raw = brain.decide(&self.decision(est, &obs));
                self.act(est, &raw)
            }
            other => other,
        }
    }
}

#[cfg(test)]
mod tests;
