//! The flight profile's training task: the arrival test itself — fly from anywhere to anywhere in
//! the fence under any flyable wind, on a vehicle that is not quite the one the autopilot thinks it
//! flies, and be within ARR_TOL of the goal for good as soon as possible. Each episode draws, from
//! the env's own seeded stream, a goal, a start (on the floor or hovering, near or beyond the
//! carrot's reach), a wind (a constant vector over the whole flyable range in the world or the body
//! frame, with at times a step change and gusts on top) and a model error (mass and thrust off by up
//! to 10 %, at times one motor at 90 %, a state estimate up to two control periods late). The
//! episode runs the autopilot's flight loop, the hold near the goal included, until the vehicle has
//! been within ARR_TOL for `settle_s` (a success), leaves the fence or flips (a failure), or the time
//! runs out. R_nav pays the seconds spent outside ARR_TOL (what time to arrive measures), with
//! progress toward the goal in metres as a gradient all the way in; the action-error objective R_err
//! (eq. rew2) stays beside it for the SER utility u_w = R_nav + λ·w·R_err.

use nalgebra::Vector3;
use rand::Rng;
use serde::{Deserialize, Serialize};
use sim::{Frame, Wind};

/// The classical planner the flight planner's residual corrects: the trajectory follower at the
/// grid's fastest setting that arrives everywhere (`policy arrival --fronts`), so a zero output
/// flies classical control at its best and what the network learns is only what beats it.
pub const RESIDUAL_BASE: &str = "follower:cruise=3,accel=6,jerk=40";

/// What an episode of the flight task draws.
#[derive(Clone, Debug, PartialEq)]
pub struct Draw {
    pub start: Vector3<f64>,
    pub goal: Vector3<f64>,
    pub wind: Wind,
    pub frame: Frame,
    pub model: ModelError,
}

/// How the simulated vehicle differs from the one the autopilot is configured for.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelError {
    /// True mass over the configured one.
    pub mass_scale: f64,
    /// True thrust (and reaction-torque) coefficient over the configured one.
    pub thrust_scale: f64,
    /// Per-motor thrust shares (one weak motor), or all nominal.
    pub motor_gain: Option<[f64; 4]>,
    /// The state estimate is this many control periods old.
    pub latency_periods: usize,
}

impl ModelError {
    /// The vehicle exactly as configured.
    pub const NONE: ModelError = ModelError {
        mass_scale: 1.0,
        thrust_scale: 1.0,
        motor_gain: None,
        latency_periods: 0,
    };

    /// The CF2X's physics with this error applied.
    pub fn apply(&self, nominal: &sim::Params) -> sim::Params {
        let mut p = nominal.clone();
        p.mass *= self.mass_scale;
        p.inertia = p.inertia.map(|i| i * self.mass_scale);
        p.kf *= self.thrust_scale;
        p.km *= self.thrust_scale;
        p.motor_gain = self.motor_gain;
        p
    }
}

/// The task's distributions and reward scales (`policy train --task FILE` reads them as JSON;
/// fields left out keep these defaults).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FlightTask {
    /// Goals lie within this horizontal radius of home [m] ...
    pub goal_radius_m: f64,
    /// ... starts within this one (both inside the autopilot's 5 m fence, as the arrival test's).
    pub start_radius_m: f64,
    /// ... and between these heights [m].
    pub goal_z_m: [f64; 2],
    /// Start distances from the goal [m] (drawn uniform in this range).
    pub start_distance_m: [f64; 2],
    /// Share of episodes that start at rest on the floor (the rest start hovering at rest).
    pub floor_share: f64,
    /// Largest steady wind per axis [N].
    pub max_wind_n: f64,
    /// Largest gust per axis on top [N].
    pub max_gust_n: f64,
    /// Share of episodes whose wind steps to a new vector mid-flight, and that have gusts.
    pub step_share: f64,
    pub gust_share: f64,
    /// Share of episodes whose wind is given in the body frame.
    pub body_frame_share: f64,
    /// Largest relative error of the mass and of the thrust coefficient (each uniform in ±).
    pub max_model_error: f64,
    /// Share of episodes with one motor (drawn at random) at `weak_motor_gain` of its thrust.
    pub weak_motor_share: f64,
    pub weak_motor_gain: f64,
    /// Largest estimate latency [control periods] (uniform from 0).
    pub max_latency_periods: usize,
    /// Within ARR_TOL for this long [s] ends the episode as a success.
    pub settle_s: f64,
    /// Longest episode [s of flight].
    pub episode_s: f64,
    /// R_nav = progress_per_m·(d_t − d_{t+1}) − time_cost·(seconds outside ARR_TOL)
    /// − hold_cost·(seconds before the PID hold has the vehicle) (+ arrival_bonus at the success).
    pub progress_per_m: f64,
    pub time_cost: f64,
    pub hold_cost: f64,
    pub arrival_bonus: f64,
    /// R_nav of a step that breaches the fence or tips the vehicle over (the episode ends there).
    pub crash_penalty: f64,
    /// R_nav −= residual_cost·‖r‖² for a residual planner's output r: the p-controller is the
    /// default it has to beat, and near the goal, where it cannot, the output is pulled to zero.
    pub residual_cost: f64,
    /// λ of u_w = R_nav + λ·w·R_err.
    pub lambda: f64,
    /// The planner's outputs are corrections to the p-controller's step (`flight::rl_step`)
    /// rather than the action itself ...
    pub residual: bool,
    /// ... or to this classical planner's (`flight::classical`: `p-step:…`, `follower:…`).
    pub residual_base: Option<String>,
}

impl Default for FlightTask {
    fn default() -> Self {
        FlightTask {
            goal_radius_m: 4.5,
            start_radius_m: 4.0,
            goal_z_m: [0.3, 2.5],
            start_distance_m: [0.15, 5.0],
            floor_share: 0.4,
            max_wind_n: 0.15,
            max_gust_n: 0.05,
            step_share: 0.3,
            gust_share: 0.3,
            body_frame_share: 0.2,
            max_model_error: 0.1,
            weak_motor_share: 0.25,
            weak_motor_gain: 0.9,
            max_latency_periods: 2,
            settle_s: 3.0,
            episode_s: 15.0,
            progress_per_m: 1.0,
            time_cost: 1.0,
            hold_cost: 0.2,
            arrival_bonus: 1.0,
            crash_penalty: 25.0,
            residual_cost: 0.01,
            lambda: 5.0,
            residual: true,
            residual_base: Some(RESIDUAL_BASE.into()),
        }
    }
}

/// How a step of the flight task ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    Flying,
    /// Within ARR_TOL for `settle_s`: the episode ends as a success.
    Arrived,
    /// Out of the fence or tipped past 90°: the episode ends as a failure.
    Crashed,
}

/// The flight task's navigation reward for a step from `d_before` to `d_after` metres from the goal
/// whose time cost (`time_cost` and `hold_cost` times the seconds they apply) is `time`.
pub fn nav_reward(
    task: &FlightTask,
    d_before: f64,
    d_after: f64,
    time: f64,
    outcome: Outcome,
) -> f64 {
    let flown = task.progress_per_m * (d_before - d_after) - time;
    match outcome {
        Outcome::Crashed => -task.crash_penalty,
        Outcome::Arrived => flown + task.arrival_bonus,
        Outcome::Flying => flown,
    }
}

impl FlightTask {
    /// Read a task from JSON (missing fields take the defaults, unknown ones are refused).
    pub fn from_json(text: &str) -> Result<FlightTask, String> {
        serde_json::from_str(text).map_err(|e| format!("bad flight task: {e}"))
    }

    /// The residual regulariser of a step with raw output `raw`.
    pub fn residual_penalty(&self, raw: &[f32; 4]) -> f64 {
        self.residual_cost
            * raw
                .iter()
                .map(|r| (r.clamp(-1.0, 1.0) as f64).powi(2))
                .sum::<f64>()
    }

    /// A steady wind vector: calm (10 %), light (±max/3 per axis, 20 %) or anywhere in the flyable
    /// cube (±max per axis).
    fn steady(&self, rng: &mut impl Rng) -> Vector3<f64> {
        let u: f64 = rng.random();
        let m = if u < 0.1 {
            0.0
        } else if u < 0.3 {
            self.max_wind_n / 3.0
        } else {
            self.max_wind_n
        };
        Vector3::from_fn(|_, _| {
            if m > 0.0 {
                rng.random_range(-m..=m)
            } else {
                0.0
            }
        })
    }

    /// The wind of one episode, as piecewise-constant segments over `horizon_s` seconds.
    pub fn wind(&self, rng: &mut impl Rng, horizon_s: f64) -> Wind {
        // Breakpoints: the steady vector (and its step), gusts as (start, end, vector).
        let base = self.steady(rng);
        let step = (rng.random::<f64>() < self.step_share)
            .then(|| (rng.random_range(2.0..horizon_s.max(2.5)), self.steady(rng)));
        let mut gusts = Vec::new();
        if rng.random::<f64>() < self.gust_share {
            for _ in 0..rng.random_range(1..=3) {
                let t0 = rng.random_range(0.0..horizon_s.max(0.5));
                let len = rng.random_range(0.5..2.0);
                let g = self.max_gust_n;
                let v = Vector3::from_fn(|_, _| rng.random_range(-g..=g));
                gusts.push((t0, t0 + len, v));
            }
        }
        let mut times = vec![0.0];
        times.extend(step.iter().map(|s| s.0));
        for g in &gusts {
            times.extend([g.0, g.1]);
        }
        times.sort_by(f64::total_cmp);
        times.dedup();
        let segments = times
            .into_iter()
            .map(|t| {
                let steady = match step {
                    Some((ts, v)) if t >= ts => v,
                    _ => base,
                };
                let gust: Vector3<f64> = gusts
                    .iter()
                    .filter(|g| g.0 <= t && t < g.1)
                    .map(|g| g.2)
                    .sum();
                (t, steady + gust)
            })
            .collect();
        Wind::Piecewise { segments }
    }

    /// A model error: mass and thrust uniform in ±`max_model_error`, a weak motor in
    /// `weak_motor_share` of the draws, a latency uniform in 0..=`max_latency_periods`.
    pub fn model_error(&self, rng: &mut impl Rng) -> ModelError {
        let e = self.max_model_error;
        let mut scale = || {
            if e > 0.0 {
                1.0 + rng.random_range(-e..=e)
            } else {
                1.0
            }
        };
        let (mass_scale, thrust_scale) = (scale(), scale());
        let motor_gain = (rng.random::<f64>() < self.weak_motor_share).then(|| {
            let mut g = [1.0; 4];
            g[rng.random_range(0..4)] = self.weak_motor_gain;
            g
        });
        ModelError {
            mass_scale,
            thrust_scale,
            motor_gain,
            latency_periods: rng.random_range(0..=self.max_latency_periods),
        }
    }

    /// One episode's start, goal, wind and model error.
    pub fn draw(&self, rng: &mut impl Rng, horizon_s: f64) -> Draw {
        let r = self.goal_radius_m * rng.random::<f64>().sqrt();
        let th = rng.random_range(0.0..std::f64::consts::TAU);
        let goal = Vector3::new(
            r * th.cos(),
            r * th.sin(),
            rng.random_range(self.goal_z_m[0]..=self.goal_z_m[1]),
        );
        let start = loop {
            // A direction uniform on the sphere, a distance uniform in the range.
            let dir = Vector3::from_fn(|_, _| rng.random_range(-1.0..=1.0));
            if dir.norm() > 1.0 || dir.norm() < 1e-3 {
                continue;
            }
            let d = rng.random_range(self.start_distance_m[0]..=self.start_distance_m[1]);
            let mut p = goal + dir.normalize() * d;
            let reach = self.start_radius_m;
            if p.xy().norm() > reach {
                let xy = p.xy() * (reach / p.xy().norm());
                p = Vector3::new(xy.x, xy.y, p.z);
            }
            p.z = p.z.clamp(0.0, self.goal_z_m[1] + 0.3);
            if rng.random::<f64>() < self.floor_share || p.z < 0.05 {
                p.z = 0.0;
            }
            if (p - goal).norm() >= self.start_distance_m[0] {
                break p;
            }
        };
        let frame = if rng.random::<f64>() < self.body_frame_share {
            Frame::Body
        } else {
            Frame::World
        };
        let wind = self.wind(rng, horizon_s);
        Draw {
            start,
            goal,
            wind,
            frame,
            model: self.model_error(rng),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn draws_cover_the_task_and_stay_in_bounds() {
        let task = FlightTask::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let (mut floor, mut body, mut changing, n) = (0, 0, 0, 2000);
        let mut strongest: f64 = 0.0;
        for _ in 0..n {
            let d = task.draw(&mut rng, 40.0);
            assert!(d.goal.xy().norm() <= task.goal_radius_m + 1e-9);
            assert!((task.goal_z_m[0]..=task.goal_z_m[1]).contains(&d.goal.z));
            assert!(d.start.z >= 0.0 && d.start.xy().norm() <= task.start_radius_m + 1e-9);
            assert!((d.start - d.goal).norm() >= task.start_distance_m[0]);
            floor += (d.start.z == 0.0) as usize;
            body += (d.frame == Frame::Body) as usize;
            let Wind::Piecewise { segments } = &d.wind else {
                panic!("piecewise")
            };
            assert_eq!(segments[0].0, 0.0, "a wind from the start");
            changing += (segments.len() > 1) as usize;
            for (_, f) in segments {
                assert!(f.amax() <= task.max_wind_n + 3.0 * task.max_gust_n + 1e-12);
                strongest = strongest.max(f.amax());
            }
        }
        let share = |k: usize| k as f64 / n as f64;
        assert!(
            share(floor) > 0.35 && share(floor) < 0.6,
            "{}",
            share(floor)
        );
        assert!((share(body) - 0.2).abs() < 0.04);
        assert!(
            share(changing) > 0.35,
            "steps and gusts: {}",
            share(changing)
        );
        assert!(strongest > 0.14, "the whole range is drawn: {strongest}");
        // Same seed, same episodes.
        let a = task.draw(&mut rand_chacha::ChaCha8Rng::seed_from_u64(9), 40.0);
        let b = task.draw(&mut rand_chacha::ChaCha8Rng::seed_from_u64(9), 40.0);
        assert_eq!(a, b);
    }

    #[test]
    fn the_nav_reward_pays_progress_in_metres_and_charges_the_time_outside() {
        let t = FlightTask::default();
        use Outcome::*;
        assert!((nav_reward(&t, 1.0, 0.9, 0.2, Flying) - (0.1 - 0.2)).abs() < 1e-12);
        assert!(
            (nav_reward(&t, 0.06, 0.04, 0.0, Arrived) - (0.02 + t.arrival_bonus)).abs() < 1e-12,
            "within ARR_TOL the time is free"
        );
        assert!(
            nav_reward(&t, 0.5, 0.6, 0.2, Flying) < 0.0,
            "moving away costs"
        );
        assert_eq!(
            nav_reward(&t, 0.5, 900.0, 0.2, Crashed),
            -t.crash_penalty,
            "bounded"
        );
        // Near the goal the gradient is as steep as far away (unlike −‖p* − p‖²).
        let near =
            nav_reward(&t, 0.03, 0.02, 0.2, Flying) - nav_reward(&t, 0.03, 0.03, 0.2, Flying);
        let far = nav_reward(&t, 2.03, 2.02, 0.2, Flying) - nav_reward(&t, 2.03, 2.03, 0.2, Flying);
        assert!((near - far).abs() < 1e-12);
    }

    #[test]
    fn model_errors_stay_in_their_bounds_and_nominal_is_the_cf2x() {
        let task = FlightTask::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut weak, n) = (0, 2000);
        for _ in 0..n {
            let m = task.model_error(&mut rng);
            for s in [m.mass_scale, m.thrust_scale] {
                assert!((s - 1.0).abs() <= task.max_model_error + 1e-12);
            }
            assert!(m.latency_periods <= task.max_latency_periods);
            if let Some(g) = m.motor_gain {
                weak += 1;
                assert_eq!(g.iter().filter(|x| **x == task.weak_motor_gain).count(), 1);
                assert_eq!(g.iter().filter(|x| **x == 1.0).count(), 3);
            }
        }
        assert!((weak as f64 / n as f64 - task.weak_motor_share).abs() < 0.04);
        let p = sim::Params::cf2x();
        assert_eq!(ModelError::NONE.apply(&p), p);
        let heavy = ModelError {
            mass_scale: 1.1,
            ..ModelError::NONE
        }
        .apply(&p);
        assert!((heavy.mass - 1.1 * p.mass).abs() < 1e-15);
    }
}
