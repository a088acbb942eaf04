use super::*;
use crate::executor::Mode;
use crate::fsm::{FlightMode, GcsFailsafe};
use crate::observe::Layout;
use crate::planner::PController;
use crate::plant::{Plant, PlantError};
use nalgebra::UnitQuaternion;

/// The `sim` world as a plant, one physics step per control period (the flight profile's 240 Hz).
struct World(sim::World);

impl World {
    fn at(pos: Vector3<f64>, wind: Vector3<f64>) -> World {
        World(sim::World::new(
            sim::Params::cf2x(),
            pos,
            sim::Wind::Constant(wind),
        ))
    }
}

impl Plant for World {
    fn estimate(&self) -> Estimate {
        let s = &self.0.state;
        Estimate {
            pos: s.pos,
            att: s.att,
            vel: s.vel,
            body_rates: s.body_rates,
            time: self.0.time(),
        }
    }
    fn actuate(&mut self, rpm: &[f64; 4], trace: &mut Vec<Vector3<f64>>) -> Result<(), PlantError> {
        self.0.step(rpm);
        trace.push(self.0.state.pos);
        Ok(())
    }
    fn coast(&mut self, trace: &mut Vec<Vector3<f64>>) -> Result<(), PlantError> {
        self.0.step_force_free();
        trace.push(self.0.state.pos);
        Ok(())
    }
}

fn flight_loop() -> FlightLoop {
    let cfg = Config::flight();
    let stepper = Stepper::new(&cfg, Layout::Flight, Mode::ClosedLoop, Vector3::zeros());
    let mut fl = FlightLoop::new(&cfg, stepper, Params::default());
    fl.fsm.sim_back(false);
    fl
}

/// Armed in GUIDED with `goal`, the vehicle at `pos`.
fn guided_to(fl: &mut FlightLoop, pos: Vector3<f64>, goal: Vector3<f64>) {
    assert_eq!(fl.fsm.arm(), crate::fsm::Verdict::Accepted);
    assert_eq!(fl.fsm.set_mode(4, &pos), crate::fsm::Verdict::Accepted);
    fl.fsm.set_goal(&goal, &fl.params).unwrap();
    fl.take_notices();
}

/// Fly `seconds` with `brain`, returning the finished steps.
fn fly(
    fl: &mut FlightLoop,
    plant: &mut World,
    brain: &mut dyn Brain,
    seconds: f64,
) -> Vec<StepRecord> {
    let mut steps = Vec::new();
    let mut trace = Vec::new();
    let end = plant.estimate().time + seconds;
    while plant.estimate().time < end {
        match fl.fly(&plant.estimate(), brain) {
            Control::Motors(rpm) => plant.actuate(&rpm, &mut trace).unwrap(),
            Control::Coast => plant.coast(&mut trace).unwrap(),
            Control::Decide => unreachable!(),
        }
        steps.extend(fl.take_step());
    }
    steps
}

fn still(x: f64) -> Estimate {
    Estimate {
        pos: Vector3::new(x, 0.0, 1.0),
        att: UnitQuaternion::identity(),
        vel: Vector3::zeros(),
        body_rates: Vector3::zeros(),
        time: 0.0,
    }
}

#[test]
fn a_guided_flight_decides_flies_each_action_whole_and_hands_over_near_the_goal() {
    let mut fl = flight_loop();
    let goal = Vector3::new(0.0, 0.0, 1.0);
    let start = Vector3::new(1.0, 0.0, 1.0);
    let mut plant = World::at(start, Vector3::zeros());
    guided_to(&mut fl, start, goal);
    let est = plant.estimate();
    assert_eq!(fl.period(&est), Control::Decide, "far: the planner acts");
    let obs = fl.observation(&est);
    assert_eq!(obs.len(), Layout::Flight.dim());
    assert!(fl.decision(&est, &obs).episode_start);
    let Control::Motors(_) = fl.act(&est, &[0.0; 4]) else {
        panic!("the action's first period")
    };
    // The action runs its whole duration before the next decision.
    let periods = fl.stepper.executor.max_control_steps();
    let mut trace = Vec::new();
    for _ in 1..periods {
        let Control::Motors(rpm) = fl.period(&plant.estimate()) else {
            panic!("mid-action")
        };
        plant.actuate(&rpm, &mut trace).unwrap();
        assert!(fl.take_step().is_none());
    }
    plant.actuate(&[0.0; 4], &mut trace).unwrap();
    assert_eq!(fl.period(&plant.estimate()), Control::Decide);
    let rec = fl.take_step().expect("the finished action");
    assert_eq!(rec.outcome.control_steps, periods);
    assert!(!fl.decision(&plant.estimate(), &obs).episode_start);

    // The p-controller flies on to the goal and the hold takes it over.
    let mut fl = flight_loop();
    let mut plant = World::at(start, Vector3::zeros());
    guided_to(&mut fl, start, goal);
    let mut brain = PController::with_layout(Config::flight().executor.delta_m, Layout::Flight);
    let steps = fly(&mut fl, &mut plant, &mut brain, 20.0);
    assert!(!steps.is_empty());
    assert_eq!(fl.phase(), Phase::Hold);
    assert!((plant.estimate().pos - goal).norm() < 0.05);
    assert!(fl
        .take_notices()
        .iter()
        .any(|n| n.text.contains("goal reached")));
}

#[test]
fn near_the_goal_the_hold_flies_and_pushed_out_the_planner_takes_over() {
    let mut fl = flight_loop();
    fl.params.set(params::PLN_HOLD_RAD, 0.1).unwrap();
    let goal = Vector3::new(0.0, 0.0, 1.0);
    guided_to(&mut fl, still(0.5).pos, goal);
    assert_eq!(fl.period(&still(0.5)), Control::Decide);
    assert_eq!(fl.phase(), Phase::Plan);
    assert!(matches!(fl.period(&still(0.08)), Control::Motors(_)));
    assert_eq!(fl.phase(), Phase::Hold);
    assert!(
        matches!(fl.period(&still(0.15)), Control::Motors(_)),
        "inside 2 × radius"
    );
    assert_eq!(fl.period(&still(0.25)), Control::Decide);
    assert_eq!(fl.phase(), Phase::Plan);
}

/// Every setting GUIDED flies with comes from the parameter table, at once.
#[test]
fn parameters_apply_in_the_period_they_are_set() {
    let mut fl = flight_loop();
    let goal = Vector3::new(0.0, 0.0, 1.0);
    guided_to(&mut fl, still(0.5).pos, goal);
    fl.params.set(params::PLN_HOLD_RAD, 0.0).unwrap();
    assert_eq!(
        fl.period(&still(0.02)),
        Control::Decide,
        "hold radius 0: planner only"
    );
    fl.params.set(params::PLN_HOLD_RAD, 0.3).unwrap();
    assert!(matches!(fl.period(&still(0.2)), Control::Motors(_)));

    let mut fl = flight_loop();
    guided_to(&mut fl, still(2.0).pos, goal);
    fl.params.set(params::SER_W, 0.8).unwrap();
    fl.params.set(params::V_MAX, 0.4).unwrap();
    fl.params.set(params::PLN_CARROT, 1.0).unwrap();
    let est = still(2.0);
    assert_eq!(fl.period(&est), Control::Decide);
    let obs = fl.observation(&est);
    let w = Layout::Flight.preference_index().unwrap();
    assert_eq!(obs[w], 0.8, "SER_W is the observed preference");
    assert!((obs[0] - 1.0).abs() < 1e-6, "the carrot a metre ahead");
    assert_eq!(fl.stepper.executor.cfg.v_max, 0.4f32 as f64);
    let Control::Motors(_) = fl.act(&est, &[-1.0, 0.0, 0.0, 1.0]) else {
        panic!()
    };
    let target = fl.flying.as_ref().unwrap().1.target();
    assert!(
        target.vel.amax() <= 0.4f32 as f64 + 1e-12,
        "{:?}",
        target.vel
    );
}

#[test]
fn a_mode_change_stops_the_action_and_a_breach_takes_the_planner_off() {
    let mut fl = flight_loop();
    let goal = Vector3::new(0.0, 0.0, 1.0);
    let plant = World::at(Vector3::new(1.0, 0.0, 1.0), Vector3::zeros());
    guided_to(&mut fl, plant.estimate().pos, goal);
    let est = plant.estimate();
    assert_eq!(fl.period(&est), Control::Decide);
    fl.act(&est, &[0.0; 4]);
    assert!(fl.acting());
    fl.fsm.set_mode(FlightMode::Loiter.custom_mode(), &est.pos);
    let Control::Motors(_) = fl.period(&est) else {
        panic!()
    };
    assert!(!fl.acting(), "LOITER ended the action");
    assert!(
        fl.take_step().is_none(),
        "an interrupted action is not a step"
    );

    // Out of the fence: the failsafe holds inside it, and no decision is asked for.
    let mut fl = flight_loop();
    let out = Vector3::new(0.0, 0.0, 1.0);
    guided_to(&mut fl, out, Vector3::new(0.0, 0.5, 1.0));
    fl.fsm.update(&out, &Vector3::zeros(), fl.dt());
    fl.params.set(params::FENCE_ALT, 0.5).unwrap();
    let e = Estimate {
        pos: out,
        ..still(0.0)
    };
    assert!(matches!(fl.period(&e), Control::Motors(_)));
    assert_ne!(fl.fsm.fence_failsafe, crate::fsm::FenceFailsafe::Clear);
    assert_eq!(fl.fsm.mode, FlightMode::Loiter);
    assert_eq!(fl.fsm.gcs_failsafe, GcsFailsafe::Clear);
}

#[test]
fn disarmed_the_motors_are_off() {
    let mut fl = flight_loop();
    assert_eq!(fl.period(&still(0.0)), Control::Motors([0.0; 4]));
}
