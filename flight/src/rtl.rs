//! RTL, return to launch, as ArduCopter flies it: climb straight up to RTL_ALT (or stay at the
//! altitude flown, when higher or RTL_ALT is 0), fly home at that altitude, land there. Each leg
//! is a goal the GUIDED flight path flies (the planner, with the PID's hold at the end);
//! `rtl_step`, once per control period, moves to the next leg when one arrives (within ARR_TOL).
//! Entering RTL holds where the vehicle is for the one period until `rtl_step` has the
//! parameters to plan the climb.

use crate::fsm::{FlightMode, Fsm, Severity, Verdict};
use crate::params::{self, Params};
use nalgebra::Vector3;

/// RTL's progress.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Leg {
    /// Entered; the climb is planned on the next period.
    Start,
    Climb,
    Home,
}

/// RTL never returns closer than this under the fence's ceiling [m] (the fence hold's margin).
const CEILING_MARGIN_M: f64 = 0.5;
/// Nor lower than this above the floor [m].
const LOWEST_M: f64 = 0.3;

/// The altitude RTL flies home at, from the altitude `z` it starts at [m].
pub fn return_alt(z: f64, p: &Params) -> f64 {
    let asked = p.get(params::RTL_ALT) / 100.0;
    let ceiling = p.get(params::FENCE_ALT);
    let alt = if asked == 0.0 { z } else { z.max(asked) };
    alt.min(ceiling - CEILING_MARGIN_M)
        .max(LOWEST_M.min(ceiling))
}

impl Fsm {
    /// RTL: refused on the ground (there is nothing to return from).
    pub(crate) fn enter_rtl(&mut self, pos: &Vector3<f64>) -> Verdict {
        if !self.flying() {
            self.say(Severity::Warning, "RTL refused: not flying");
            return Verdict::Denied;
        }
        self.mode = FlightMode::Rtl;
        self.rtl = Some(Leg::Start);
        self.fly_leg(*pos);
        self.interrupt();
        self.say(Severity::Info, "mode RTL");
        Verdict::Accepted
    }

    fn fly_leg(&mut self, goal: Vector3<f64>) {
        self.goal = Some(goal);
        self.new_goal = true;
        self.goal_reached = false;
    }

    /// Once per control period in RTL: the next leg when this one has arrived.
    pub fn rtl_step(&mut self, pos: &Vector3<f64>, p: &Params) {
        if self.mode != FlightMode::Rtl || !self.flying() {
            return;
        }
        let (Some(leg), Some(goal)) = (self.rtl, self.goal) else {
            return;
        };
        let arrived = (pos - goal).norm() <= p.get(params::ARR_TOL);
        match leg {
            Leg::Start => {
                let alt = return_alt(pos.z, p);
                self.rtl = Some(Leg::Climb);
                self.fly_leg(Vector3::new(pos.x, pos.y, alt));
                self.say(
                    Severity::Info,
                    format!("RTL: climbing to {alt:.2} m, then home"),
                );
            }
            Leg::Climb if arrived => {
                self.rtl = Some(Leg::Home);
                self.fly_leg(Vector3::new(0.0, 0.0, goal.z));
                self.say(Severity::Info, "RTL: flying home");
            }
            Leg::Home if arrived => {
                self.rtl = None;
                self.land_now("RTL: home, landing");
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fsm::Activity;

    fn flying_at(pos: Vector3<f64>) -> (Fsm, Params) {
        let p = Params::default();
        let mut f = Fsm::default();
        f.sim_back(false);
        f.arm();
        f.takeoff(1.0, &Vector3::new(pos.x, pos.y, 0.0), &p);
        f.update(&pos, &Vector3::zeros(), 1.0 / 240.0);
        assert!(f.flying());
        (f, p)
    }

    #[test]
    fn rtl_climbs_flies_home_at_rtl_alt_and_lands_there() {
        let start = Vector3::new(2.0, 1.0, 0.6);
        let (mut f, p) = flying_at(start);
        assert_eq!(f.set_mode(6, &start), Verdict::Accepted);
        assert_eq!(f.mode, FlightMode::Rtl);
        assert_eq!(f.activity(), Activity::Guided(start), "holds until planned");
        f.rtl_step(&start, &p);
        let climb = Vector3::new(2.0, 1.0, 1.0);
        assert_eq!(f.activity(), Activity::Guided(climb), "RTL_ALT 100 cm");
        // Not there yet: still climbing.
        f.rtl_step(&Vector3::new(2.0, 1.0, 0.8), &p);
        assert_eq!(f.activity(), Activity::Guided(climb));
        f.rtl_step(&Vector3::new(2.0, 1.0, 0.98), &p);
        let home = Vector3::new(0.0, 0.0, 1.0);
        assert_eq!(f.activity(), Activity::Guided(home));
        f.rtl_step(&Vector3::new(0.01, 0.0, 1.0), &p);
        assert_eq!(f.mode, FlightMode::Land);
        assert!(f.notices.iter().any(|n| n.text == "RTL: home, landing"));
    }

    #[test]
    fn rtl_keeps_a_higher_altitude_stays_under_the_fence_and_is_refused_on_the_ground() {
        let mut p = Params::default();
        assert_eq!(return_alt(2.0, &p), 2.0, "higher than RTL_ALT: stays");
        p.set(params::RTL_ALT, 1000.0).unwrap();
        assert_eq!(
            return_alt(0.5, &p),
            2.5,
            "under FENCE_ALT 3 m by half a metre"
        );
        p.set(params::RTL_ALT, 0.0).unwrap();
        assert_eq!(return_alt(0.7, &p), 0.7, "0: the altitude flown");
        assert_eq!(return_alt(0.1, &p), 0.3, "never skimming the floor");
        let mut f = Fsm::default();
        f.sim_back(false);
        f.arm();
        assert_eq!(f.set_mode(6, &Vector3::zeros()), Verdict::Denied);
        assert_eq!(f.mode, FlightMode::Stabilize);
    }

    #[test]
    fn brake_holds_where_it_is_at_once() {
        let here = Vector3::new(1.0, -1.0, 0.8);
        let (mut f, _) = flying_at(here);
        f.set_mode(4, &here);
        let epoch = f.epoch;
        assert_eq!(f.set_mode(17, &here), Verdict::Accepted);
        assert_eq!(f.activity(), Activity::Hold(here));
        assert!(f.epoch > epoch, "the running action stops");
        assert_eq!(f.mode.name(), "BRAKE");
    }
}
