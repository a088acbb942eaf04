//! GUIDED flight as a pure core: toward a goal the RL planner flies one action at a time through
//! the shared RL step, and near the goal the PID holds it (`handover`). The autopilot's flight loop
//! runs this over the HIL link; `policy arrival` runs it in-process on the `sim` world, so what the
//! arrival figures measure is the flight code itself.

use crate::handover::{Handover, Phase};
use crate::pid::Target;
use crate::planner::Brain;
use crate::plant::{Plant, PlantError};
use crate::rl_step::{StepRecord, Stepper};
use nalgebra::Vector3;

/// What one tick of GUIDED did.
#[derive(Clone, Debug)]
pub enum Tick {
    /// The PID held the goal for one control period.
    Held,
    /// The planner flew one action.
    Stepped(Box<StepRecord>),
}

/// The planner, the RL step it flies through, and the handover between them.
pub struct Guided {
    pub stepper: Stepper,
    pub brain: Box<dyn Brain>,
    pub handover: Handover,
    phase: Phase,
    trace: Vec<Vector3<f64>>,
}

impl Guided {
    pub fn new(stepper: Stepper, brain: Box<dyn Brain>, handover: Handover) -> Self {
        Guided {
            stepper,
            brain,
            handover,
            phase: Phase::Plan,
            trace: Vec::new(),
        }
    }

    /// Who flies now.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// A flight starts from the ground: everything fresh, as a training episode starts (after the
    /// previous one ended).
    pub fn start_flight(&mut self) {
        self.stepper.observer.end_episode();
        self.stepper.reset(false);
        self.brain.reset();
        self.phase = Phase::Plan;
    }

    /// A new goal is a new episode for the planner; the PID keeps flying.
    pub fn new_goal(&mut self, goal: Vector3<f64>) {
        self.stepper.set_goal(goal);
        self.stepper.observer.end_episode();
        self.stepper.reset(true);
        self.brain.reset();
        self.phase = Phase::Plan;
    }

    /// One tick: a control period of the hold, or one action of the planner.
    pub fn tick<P: Plant>(&mut self, plant: &mut P) -> Result<Tick, PlantError> {
        let est = plant.estimate();
        let goal = self.stepper.goal();
        self.phase = self.handover.next(self.phase, &est.pos, &est.vel, &goal);
        match self.phase {
            Phase::Hold => {
                let rpm = self.stepper.pid.control(&est, &Target::hold(goal));
                self.trace.clear();
                plant.actuate(&rpm, &mut self.trace)?;
                Ok(Tick::Held)
            }
            Phase::Plan => {
                let obs = self.stepper.observe(&est);
                let a = self.brain.act(&obs);
                Ok(Tick::Stepped(Box::new(self.stepper.step(plant, &a)?)))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::executor::Mode;
    use crate::observe::Layout;
    use crate::planner::PController;
    use crate::plant::Estimate;
    use nalgebra::UnitQuaternion;

    struct Still(Estimate);
    impl Plant for Still {
        fn estimate(&self) -> Estimate {
            self.0
        }
        fn actuate(
            &mut self,
            _: &[f64; 4],
            trace: &mut Vec<Vector3<f64>>,
        ) -> Result<(), PlantError> {
            self.0.time += 1.0 / 240.0;
            trace.push(self.0.pos);
            Ok(())
        }
        fn coast(&mut self, trace: &mut Vec<Vector3<f64>>) -> Result<(), PlantError> {
            self.actuate(&[0.0; 4], trace)
        }
    }

    #[test]
    fn near_the_goal_the_hold_flies_and_pushed_out_the_planner_takes_over() {
        let goal = Vector3::new(0.0, 0.0, 1.0);
        let cfg = Config::flight();
        let s = Stepper::new(&cfg, Layout::Flight, Mode::ClosedLoop, goal);
        let brain = Box::new(PController::with_layout(0.05, Layout::Flight));
        let mut g = Guided::new(s, brain, Handover::within(0.1));
        g.new_goal(goal);
        let est = |x: f64| Estimate {
            pos: Vector3::new(x, 0.0, 1.0),
            att: UnitQuaternion::identity(),
            vel: Vector3::zeros(),
            body_rates: Vector3::zeros(),
            time: 0.0,
        };
        assert!(matches!(
            g.tick(&mut Still(est(0.5))).unwrap(),
            Tick::Stepped(_)
        ));
        assert_eq!(g.phase(), Phase::Plan);
        assert!(matches!(g.tick(&mut Still(est(0.08))).unwrap(), Tick::Held));
        assert!(
            matches!(g.tick(&mut Still(est(0.15))).unwrap(), Tick::Held),
            "inside 2 × radius"
        );
        assert!(matches!(
            g.tick(&mut Still(est(0.25))).unwrap(),
            Tick::Stepped(_)
        ));
        assert_eq!(g.phase(), Phase::Plan);
    }
}
