//! Checks a tube against the real closed loop: the policy flown by the in-process autopilot (sim
//! physics, PID, executor) from grid points, started at rest in the air under a constant wind,
//! and whether it enters the target ball within τ; then how often the tube's verdict matches.
//!
//! The flights are deterministic; the agreement counts are pure functions of (tube says, flight
//! did) pairs.

use crate::experiments::eval::Actor;
use learn::env::{Agent, EnvConfig, QuadEnv};
use nalgebra::Vector3;
use rayon::prelude::*;
use serde::Serialize;

/// The constant wind of a rollout.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum WindCase {
    /// The evaluation wind: `N` newtons on each of x, y, z (the statistics' 0.075 N xyz).
    Xyz(f64),
    /// The tube's adversary: `N` newtons per axis pointing away from the target centre
    /// (d_i = d_max·sign(∂V/∂x_i), eq. `opt_d`, with V the distance to the centre).
    Away(f64),
}

impl WindCase {
    pub fn name(&self) -> String {
        match self {
            WindCase::Xyz(n) => format!("{n} N xyz"),
            WindCase::Away(n) => format!("{n} N/axis away from the target"),
        }
    }

    pub fn force(&self, start: &[f64; 3], center: &[f64; 3]) -> Vector3<f64> {
        match *self {
            WindCase::Xyz(n) => Vector3::repeat(n),
            WindCase::Away(n) => Vector3::from_fn(|i, _| {
                let e = start[i] - center[i];
                if e > 0.0 {
                    n
                } else if e < 0.0 {
                    -n
                } else {
                    0.0
                }
            }),
        }
    }
}

/// One rollout.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Flight {
    pub start: [f64; 3],
    /// Entered the target ball at some time in [0, τ].
    pub reached: bool,
    /// Closest approach to the centre within τ, m.
    pub min_distance: f64,
}

/// Fly `actor` (as `agent`'s observation layout) from rest at `start` under `wind` for τ seconds
/// of simulated time (whole RL steps, the last one cut at τ), watching the position at the
/// physics rate.
pub fn fly(
    agent: Agent,
    actor: &mut dyn Actor,
    start: [f64; 3],
    wind: Vector3<f64>,
    tau: f64,
    center: &[f64; 3],
    radius: f64,
) -> Flight {
    let mut cfg = EnvConfig::evaluation(agent, wind);
    cfg.start = Vector3::from(start);
    let dt = cfg.physics.dt();
    let mut env = QuadEnv::new(cfg);
    let mut obs = learn::env::Env::reset(&mut env);
    actor.reset();
    let c = Vector3::from(*center);
    let mut best = (Vector3::from(start) - c).norm();
    let mut t = 0.0;
    while best > radius && t < tau {
        let a = actor.act(&obs);
        let (step, info) = env.step_full(&a);
        for (j, p) in info.outcome.trajectory.iter().enumerate().skip(1) {
            if t + j as f64 * dt > tau + 1e-9 {
                break;
            }
            best = best.min((p - c).norm());
        }
        t += info.outcome.duration_s.max(dt);
        obs = step.obs;
    }
    Flight {
        start,
        reached: best <= radius,
        min_distance: best,
    }
}

/// Fly from every start in parallel, one actor per worker from `make`.
#[allow(clippy::too_many_arguments)]
pub fn fly_all<A, M>(
    agent: Agent,
    make: M,
    starts: &[[f64; 3]],
    wind: WindCase,
    tau: f64,
    center: &[f64; 3],
    radius: f64,
) -> Vec<Flight>
where
    A: Actor,
    M: Fn() -> A + Sync + Send,
{
    starts
        .par_iter()
        .map_init(make, |actor, s| {
            fly(agent, actor, *s, wind.force(s, center), tau, center, radius)
        })
        .collect()
}

/// How a tube's verdicts compare with the flights.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Agreement {
    pub n: usize,
    /// Starts the tube says reach the target …
    pub tube_in: usize,
    /// … and of those, the ones that did.
    pub in_reached: usize,
    /// Starts the tube says do not …
    pub tube_out: usize,
    /// … and of those, the ones that did anyway.
    pub out_reached: usize,
}

impl Agreement {
    /// From (tube says it reaches, the flight reached) pairs.
    pub fn from_pairs(pairs: impl IntoIterator<Item = (bool, bool)>) -> Agreement {
        let mut a = Agreement::default();
        for (says, did) in pairs {
            a.n += 1;
            if says {
                a.tube_in += 1;
                a.in_reached += did as usize;
            } else {
                a.tube_out += 1;
                a.out_reached += did as usize;
            }
        }
        a
    }

    /// Of the starts the tube puts inside, the fraction that reached (NaN if none inside).
    pub fn inside_reached(&self) -> f64 {
        ratio(self.in_reached, self.tube_in)
    }

    /// Of the starts that reached, the fraction the tube puts inside (NaN if none reached).
    pub fn reached_inside(&self) -> f64 {
        ratio(self.in_reached, self.in_reached + self.out_reached)
    }

    /// Fraction of starts where tube and flight agree.
    pub fn accuracy(&self) -> f64 {
        ratio(self.in_reached + (self.tube_out - self.out_reached), self.n)
    }
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 {
        f64::NAN
    } else {
        a as f64 / b as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Step straight at the target at the 5 cm limit, speed 0 (the autopilot's go-to planner).
    fn straight() -> flight::planner::PController {
        flight::planner::PController::new(0.05)
    }

    #[test]
    fn agreement_counts() {
        let a = Agreement::from_pairs([(true, true), (true, false), (false, false), (false, true)]);
        assert_eq!(
            a,
            Agreement {
                n: 4,
                tube_in: 2,
                in_reached: 1,
                tube_out: 2,
                out_reached: 1
            }
        );
        assert_eq!(
            (a.inside_reached(), a.reached_inside(), a.accuracy()),
            (0.5, 0.5, 0.5)
        );
        assert!(Agreement::default().inside_reached().is_nan());
    }

    /// The trivial cases: a start inside the target has reached at t = 0; a start 1 m off cannot
    /// close 0.9 m in 3 s at 2.5 cm/s; 0.15 m off it can within 6 s (3 steps), and the
    /// adversarial wind points away from the target on every axis it is off on.
    #[test]
    fn flights_from_inside_far_and_near() {
        let c = [0.0, 0.0, 1.0];
        let calm = Vector3::zeros();
        let inside = fly(
            Agent::Baseline,
            &mut straight(),
            [0.05, 0.0, 1.0],
            calm,
            3.0,
            &c,
            0.1,
        );
        assert!(inside.reached && inside.min_distance < 0.051);
        let far = fly(
            Agent::DistErr,
            &mut straight(),
            [1.0, 0.0, 1.0],
            calm,
            3.0,
            &c,
            0.1,
        );
        assert!(!far.reached && far.min_distance > 0.8, "{far:?}");
        let starts = [[0.15, 0.0, 1.0], [1.0, 0.0, 1.0]];
        let f = fly_all(
            Agent::Baseline,
            straight,
            &starts,
            WindCase::Xyz(0.0),
            6.0,
            &c,
            0.1,
        );
        assert!(f[0].reached && !f[1].reached, "{f:?}");
        assert_eq!(
            WindCase::Away(0.075).force(&[0.3, -0.2, 1.0], &c),
            Vector3::new(0.075, -0.075, 0.0)
        );
    }
}
