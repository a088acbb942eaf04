//! The terminal phase real autopilots have: near the goal the vehicle is handed from the RL planner
//! to the PID, which holds the goal itself, and handed back when it is pushed out. A hysteresis band
//! (leave at twice the entry radius) keeps the two from trading the vehicle every period.
//!
//! The radius is the `PLN_HOLD_RAD` parameter, read by the flight loop every period in flight and
//! in the flight profile's training alike, so the planner learns the job it has in flight: to bring
//! the vehicle, slowly enough, into the hold.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Who flies the vehicle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// The RL planner, one action at a time.
    Plan,
    /// The PID, holding the goal.
    Hold,
}

/// When to hand over.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Handover {
    /// Enter the hold within this distance of the goal [m] (0: never).
    pub radius_m: f64,
    /// ... and only below this speed [m/s], so the hold does not inherit an overshoot.
    pub speed_mps: f64,
}

/// Below this speed the hold may take over [m/s].
pub const HANDOVER_SPEED_MPS: f64 = 0.25;

impl Handover {
    /// Hand over within `radius_m` (0: never).
    pub fn within(radius_m: f64) -> Handover {
        Handover {
            radius_m,
            speed_mps: HANDOVER_SPEED_MPS,
        }
    }

    /// The phase after this one, for the vehicle at `pos` moving at `vel`, the planner's last
    /// action having aimed at `aim` (`None`: it has not acted yet). The planner hands over only
    /// when it is done: near the goal, slow, and itself asking for the goal — not while it aims
    /// past the goal to push the vehicle in against a wind the PID's integral has not learnt yet,
    /// which the hold, aiming at the goal, would let drift out again.
    pub fn next(
        &self,
        phase: Phase,
        pos: &Vector3<f64>,
        vel: &Vector3<f64>,
        goal: &Vector3<f64>,
        aim: Option<&Vector3<f64>>,
    ) -> Phase {
        if self.radius_m <= 0.0 {
            return Phase::Plan;
        }
        let d = (goal - pos).norm();
        let done = aim.is_none_or(|a| (a - goal).norm() < self.radius_m);
        match phase {
            Phase::Plan if d < self.radius_m && vel.norm() < self.speed_mps && done => Phase::Hold,
            Phase::Hold if d > 2.0 * self.radius_m => Phase::Plan,
            p => p,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn enters_slow_and_close_leaves_only_beyond_twice_the_radius() {
        let h = Handover::within(0.05);
        let g = Vector3::new(0.0, 0.0, 1.0);
        let still = Vector3::zeros();
        let at = |d: f64| Vector3::new(d, 0.0, 1.0);
        assert_eq!(
            h.next(Phase::Plan, &at(0.06), &still, &g, None),
            Phase::Plan
        );
        assert_eq!(
            h.next(Phase::Plan, &at(0.04), &still, &g, None),
            Phase::Hold
        );
        assert_eq!(
            h.next(
                Phase::Plan,
                &at(0.01),
                &Vector3::new(0.3, 0.0, 0.0),
                &g,
                None
            ),
            Phase::Plan,
            "too fast to hand over"
        );
        assert_eq!(
            h.next(Phase::Plan, &at(0.04), &still, &g, Some(&at(-0.2))),
            Phase::Plan,
            "still aiming past the goal"
        );
        assert_eq!(
            h.next(Phase::Plan, &at(0.04), &still, &g, Some(&at(0.01))),
            Phase::Hold,
            "done: asking for the goal"
        );
        assert_eq!(
            h.next(Phase::Hold, &at(0.08), &still, &g, Some(&at(-0.2))),
            Phase::Hold,
            "inside the band"
        );
        assert_eq!(
            h.next(Phase::Hold, &at(0.11), &still, &g, None),
            Phase::Plan
        );
        let off = Handover { radius_m: 0.0, ..h };
        assert_eq!(
            off.next(Phase::Plan, &g, &still, &g, None),
            Phase::Plan,
            "radius 0: never"
        );
        assert_eq!(off.next(Phase::Hold, &g, &still, &g, None), Phase::Plan);
    }
}
