//! What one step of a [`QuadEnv`] shows beyond its reward, for a user watching or judging an
//! episode (the Python package's `info`): where the vehicle is, how far from the goal, whether
//! it arrived, crashed, left the fence or the arena, the action error and the wind, and why the
//! episode ended. Read from the env after the step; the step itself does not depend on it.

use super::bounds::{self, Escape};
use super::{QuadEnv, Step, StepInfo};
use flight::handover::Phase;
use nalgebra::Vector3;

/// Within this of the goal a step counts as a success in a profile with no handover [m] (the
/// arrival radius of `policy arrival`).
pub const SUCCESS_RADIUS_M: f64 = 0.05;

/// Why an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum End {
    /// Handed to the PID hold at the goal (the flight profile).
    Arrived,
    /// Upside down (the flight profile ends its episode there; the others only report it).
    Crashed,
    /// Out of the task's geofence (the flight profile).
    Fence,
    /// Past the arena every profile keeps ([`bounds`]).
    Escaped(Escape),
    /// The episode's step limit.
    TimeLimit,
}

impl End {
    pub fn name(self) -> &'static str {
        match self {
            End::Arrived => "arrived",
            End::Crashed => "crashed",
            End::Fence => "fence",
            End::Escaped(e) => e.name(),
            End::TimeLimit => "time-limit",
        }
    }
}

/// One step's facts.
#[derive(Clone, Debug, PartialEq)]
pub struct StepFacts {
    /// The vehicle's true position [m].
    pub position: Vector3<f64>,
    pub goal: Vector3<f64>,
    pub distance_m: f64,
    /// Arrived (handed over to the hold) or, with no handover, within [`SUCCESS_RADIUS_M`].
    pub success: bool,
    /// Upside down.
    pub crashed: bool,
    /// Outside the task's fence (always false with none).
    pub out_of_fence: bool,
    pub escaped: Option<Escape>,
    /// The leaky action-error state e after the step [m].
    pub action_error: Vector3<f64>,
    /// The wind force acting now [N, world frame].
    pub wind: Vector3<f64>,
    /// Why the episode ended, on its last step.
    pub end: Option<End>,
}

impl StepFacts {
    /// The facts of `env` after it took `step` (its full report `info`; `None` just after a reset).
    pub fn of(env: &QuadEnv, step: Option<(&Step, &StepInfo)>) -> StepFacts {
        let state = &env.plant.world.state;
        let goal = env.goal();
        let distance_m = (state.pos - goal).norm();
        // The flight task's episodes fly the autopilot's loop: arrived is its hold having the
        // vehicle within ARR_TOL, out of the fence its fence failsafe (or the fence itself).
        let fl = env.flight_loop();
        let arrived = fl.is_some_and(|fl| {
            fl.phase() == Phase::Hold
                && !fl.acting()
                && distance_m <= fl.params.get(flight::params::ARR_TOL)
        });
        let crashed = state.att.to_rotation_matrix()[(2, 2)] < 0.0;
        let out_of_fence = fl.is_some_and(|fl| {
            let p = &fl.params;
            let fence = flight::fence::Fence {
                radius_m: p.get(flight::params::FENCE_RAD),
                alt_m: p.get(flight::params::FENCE_ALT),
            };
            fl.fsm.fence_failsafe != flight::fsm::FenceFailsafe::Clear
                || !fence.contains(&state.pos)
        });
        let escaped = bounds::escape(state);
        let end = step.and_then(|(s, _)| {
            if s.truncated {
                Some(End::TimeLimit)
            } else if !s.terminated {
                None
            } else if let Some(e) = escaped.filter(|_| env.cfg.arena) {
                Some(End::Escaped(e))
            } else if arrived {
                Some(End::Arrived)
            } else if out_of_fence {
                Some(End::Fence)
            } else {
                Some(End::Crashed)
            }
        });
        StepFacts {
            position: state.pos,
            goal,
            distance_m,
            success: arrived || (fl.is_none() && distance_m <= SUCCESS_RADIUS_M),
            crashed,
            out_of_fence,
            escaped,
            action_error: step.map_or(Vector3::zeros(), |(_, i)| i.error_state),
            wind: env.plant.world.wind_force(),
            end,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::{Agent, Env, EnvConfig};

    #[test]
    fn the_facts_follow_the_episode_to_its_end() {
        let mut env = QuadEnv::new(EnvConfig::training(Agent::DistErr));
        env.reset();
        let f = StepFacts::of(&env, None);
        assert_eq!(
            (f.position, f.distance_m, f.end),
            (Vector3::zeros(), 1.0, None)
        );
        let mut last = None;
        for _ in 0..102 {
            let (s, i) = env.step_full(&[0.0, 0.0, 1.0, 0.0]);
            let f = StepFacts::of(&env, Some((&s, &i)));
            assert_eq!(f.distance_m, (f.position - f.goal).norm());
            assert!(f.escaped.is_none() && !f.crashed && !f.out_of_fence);
            assert_eq!(f.action_error, i.error_state);
            last = Some(f);
            if s.truncated || s.terminated {
                break;
            }
        }
        assert_eq!(last.unwrap().end, Some(End::TimeLimit));
    }

    #[test]
    fn a_vehicle_blown_out_of_the_arena_ends_its_episode_there() {
        // A wind no setting lets through (`bounds::check_wind` refuses it), set here directly.
        let mut cfg = EnvConfig::training(Agent::Dist);
        cfg.wind = sim::Wind::Constant(Vector3::new(50.0, 0.0, 0.0));
        let mut env = QuadEnv::new(cfg);
        env.reset();
        for t in 0..102 {
            let (s, i) = env.step_full(&[0.0; 4]);
            if s.terminated {
                let f = StepFacts::of(&env, Some((&s, &i)));
                assert_eq!(f.end, Some(End::Escaped(Escape::OutOfArena)), "step {t}");
                assert!(s.obs.iter().all(|x| x.is_finite()));
                return;
            }
            assert!(!s.truncated);
        }
        panic!("the episode did not end out of the arena");
    }
}
