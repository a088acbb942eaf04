//! The terminal phase real autopilots have: near the goal the vehicle is handed from the RL planner
//! to the PID, which holds the goal itself, and handed back when it is pushed out. A hysteresis band
//! (leave at twice the entry radius) keeps the two from trading the vehicle every period.
//!
//! In flight the radius is the `PLN_HOLD_RAD` parameter (10 cm); in the flight profile's training the
//! same rule, at 5 cm, ends an episode as a success, so the planner learns the job it has in flight
//! — to bring the vehicle, slowly enough, into the hold — with a margin to spare.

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
    /// The rule that ends a flight-profile training episode: within 5 cm (the arrival tolerance)
    /// and slow. The flight default (`PLN_HOLD_RAD`, 10 cm, the paper's convergence radius) is
    /// wider on purpose, so a planner trained to arrive within 5 cm hands over with a margin.
    pub const TRAINING: Handover = Handover {
        radius_m: 0.05,
        speed_mps: HANDOVER_SPEED_MPS,
    };

    /// Hand over within `radius_m` (0: never).
    pub fn within(radius_m: f64) -> Handover {
        Handover {
            radius_m,
            speed_mps: HANDOVER_SPEED_MPS,
        }
    }

    /// The phase after this one, for the vehicle at `pos` moving at `vel`.
    pub fn next(
        &self,
        phase: Phase,
        pos: &Vector3<f64>,
        vel: &Vector3<f64>,
        goal: &Vector3<f64>,
    ) -> Phase {
        if self.radius_m <= 0.0 {
            return Phase::Plan;
        }
        let d = (goal - pos).norm();
        match phase {
            Phase::Plan if d < self.radius_m && vel.norm() < self.speed_mps => Phase::Hold,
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
        let h = Handover::TRAINING;
        let g = Vector3::new(0.0, 0.0, 1.0);
        let still = Vector3::zeros();
        let at = |d: f64| Vector3::new(d, 0.0, 1.0);
        assert_eq!(h.next(Phase::Plan, &at(0.06), &still, &g), Phase::Plan);
        assert_eq!(h.next(Phase::Plan, &at(0.04), &still, &g), Phase::Hold);
        assert_eq!(
            h.next(Phase::Plan, &at(0.01), &Vector3::new(0.3, 0.0, 0.0), &g),
            Phase::Plan,
            "too fast to hand over"
        );
        assert_eq!(
            h.next(Phase::Hold, &at(0.08), &still, &g),
            Phase::Hold,
            "inside the band"
        );
        assert_eq!(h.next(Phase::Hold, &at(0.11), &still, &g), Phase::Plan);
        let off = Handover { radius_m: 0.0, ..h };
        assert_eq!(
            off.next(Phase::Plan, &g, &still, &g),
            Phase::Plan,
            "radius 0: never"
        );
        assert_eq!(off.next(Phase::Hold, &g, &still, &g), Phase::Plan);
    }
}
