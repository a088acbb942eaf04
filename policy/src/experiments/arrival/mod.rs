//! The arrival test of a planner as the product flies it: the autopilot's one flight loop
//! (`flight::flight_loop`: supervision with the fence failsafe and the land detector, GUIDED with
//! the RL step, the handover to the PID hold, the fence-bounded targets) flown in-process
//! on the `sim` world from a start to a goal under a constant wind, until the vehicle has been
//! within ARR_TOL of the goal for 10 s or the time runs out. The case set is the paper's 15
//! evaluation winds from (2, 0, 0) on the floor to (0, 0, 1), and a seeded random set: a wind vector
//! up to 0.15 N per axis, a start (on the floor or hovering) and a goal anywhere in the fence.
//!
//! Per flight: arrived, time to arrive, the error held over the last 10 s, the final error, path
//! length over straight-line distance, the mean action error ‖p_{t+1} − (p_t + Δ)‖, fence breaches,
//! and how the arrival splits between the planner and the hold (time and distance under each).

use crate::experiments::eval::Direction;
use flight::fence::Fence;
use flight::flight_loop::{Control, FlightLoop};
use flight::fsm::Verdict;
use flight::handover::Phase;
use flight::params;
use flight::planner;
use flight::{Plant, Profile};
use learn::flight_task::{FlightTask, ModelError};
use learn::sim_plant::SimPlant;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sim::{Params, Wind, World};

/// Arrival: within this of the goal [m] (the autopilot's ARR_TOL default) ...
pub const ARR_TOL_M: f64 = 0.05;
/// ... for this long [s].
pub const HOLD_S: f64 = 10.0;
/// The fence the flights are flown in (the autopilot's FENCE_RAD, FENCE_ALT defaults).
pub const FENCE: Fence = Fence {
    radius_m: 5.0,
    alt_m: 3.0,
};

/// One flight to fly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Case {
    pub name: String,
    pub start: [f64; 3],
    pub goal: [f64; 3],
    /// Constant world-frame wind [N] (with `gusts`, the first segment's).
    pub wind: [f64; 3],
    /// A wind schedule instead of the constant: piecewise-constant world-frame segments (start
    /// time [s], force [N]), steps and gusts as the flight task draws them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gusts: Option<Vec<(f64, [f64; 3])>>,
    /// The vehicle off the autopilot's nominal one (mass, thrust, a weak motor, a late estimate).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<ModelError>,
    /// Longest flight before the arrival window [s]; `None`: [`time_limit_s`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit_s: Option<f64>,
}

/// The paper's 15 evaluation winds, (2, 0, 0) on the floor → (0, 0, 1).
pub fn grid_cases() -> Vec<Case> {
    Direction::ALL
        .iter()
        .flat_map(|d| {
            d.magnitudes().map(|m| Case {
                name: format!("{} {m:+.3}", d.name()),
                start: [2.0, 0.0, 0.0],
                goal: [0.0, 0.0, 1.0],
                wind: d.force(m).into(),
                gusts: None,
                model: None,
                limit_s: None,
            })
        })
        .collect()
}

/// `n` seeded random cases: wind uniform in ±0.15 N per axis, a start on the floor (half) or
/// hovering anywhere 1 m inside the fence's edge, a goal anywhere 0.5 m inside it at 0.3–2.5 m.
/// (A start closer to the edge under 0.2 N blowing outward is pushed across it at take-off,
/// before any integrator has learnt the wind: the p-controller breaches as the planners do.)
pub fn random_cases(n: usize, seed: u64) -> Vec<Case> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let disc = |rng: &mut rand_chacha::ChaCha8Rng, r: f64| {
        let rho = r * rng.random::<f64>().sqrt();
        let th = rng.random_range(0.0..std::f64::consts::TAU);
        (rho * th.cos(), rho * th.sin())
    };
    (0..n)
        .map(|i| {
            let wind = [0; 3].map(|_| rng.random_range(-0.15..=0.15));
            let (sx, sy) = disc(&mut rng, FENCE.radius_m - 1.0);
            let sz = if rng.random::<bool>() {
                0.0
            } else {
                rng.random_range(0.3..=2.5)
            };
            let (gx, gy) = disc(&mut rng, FENCE.radius_m - 0.5);
            let gz = rng.random_range(0.3..=2.5);
            Case {
                name: format!("random {i}"),
                start: [sx, sy, sz],
                goal: [gx, gy, gz],
                wind,
                gusts: None,
                model: None,
                limit_s: None,
            }
        })
        .collect()
}

/// Gusts are drawn over the first this many seconds of a flight (a 2–6 m flight takes 15–40 s).
const GUST_HORIZON_S: f64 = 30.0;

/// `n` seeded gusty cases: starts and goals as [`random_cases`] draws them, and winds as the
/// flight task draws them for training (steady up to `max_wind_n` per axis, in world axes) with
/// every case stepping to a second steady vector mid-flight and carrying one to three gusts of up
/// to `max_gust_n` per axis on top, in the first 30 s.
pub fn gusty_cases(n: usize, seed: u64) -> Vec<Case> {
    let task = FlightTask {
        step_share: 1.0,
        gust_share: 1.0,
        ..FlightTask::default()
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed.wrapping_add(0x6775_7374));
    random_cases(n, seed)
        .into_iter()
        .enumerate()
        .map(|(i, c)| {
            let Wind::Piecewise { segments } = task.wind(&mut rng, GUST_HORIZON_S) else {
                unreachable!("the flight task's winds are piecewise")
            };
            let segments: Vec<(f64, [f64; 3])> =
                segments.iter().map(|(t, f)| (*t, (*f).into())).collect();
            Case {
                name: format!("gusty {i}"),
                wind: segments[0].1,
                gusts: Some(segments),
                ..c
            }
        })
        .collect()
}

/// `n` seeded cases of a vehicle that is not the autopilot's nominal one: starts, goals and steady
/// winds as [`random_cases`] draws them, and a model error as the flight task draws it for
/// training (mass and thrust each off by up to 10 %) with, in every case, one motor at 90 % of
/// its thrust or the estimate one or two control periods late (half each).
pub fn model_cases(n: usize, seed: u64) -> Vec<Case> {
    let task = FlightTask::default();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed.wrapping_add(0x006d_6f64_656c));
    random_cases(n, seed.wrapping_add(1))
        .into_iter()
        .enumerate()
        .map(|(i, c)| {
            let mut m = task.model_error(&mut rng);
            if i % 2 == 0 {
                let mut g = [1.0; 4];
                g[rng.random_range(0..4)] = task.weak_motor_gain;
                m.motor_gain = Some(g);
                m.latency_periods = 0;
            } else {
                m.motor_gain = None;
                m.latency_periods = rng.random_range(1..=task.max_latency_periods.max(1));
            }
            Case {
                name: format!("model {i}"),
                model: Some(m),
                ..c
            }
        })
        .collect()
}

/// What one flight did.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Flight {
    pub case: String,
    pub arrived: bool,
    /// When the 10 s within ARR_TOL began [s of flight].
    pub time_to_arrive_s: Option<f64>,
    /// Largest error over the 10 s flown after arrival (the hold as a user sees it), or over the
    /// last 10 s flown when it did not arrive [m].
    pub held_error_m: f64,
    pub final_error_m: f64,
    /// Path flown until arrival (or the end) over the straight-line distance.
    pub path_ratio: f64,
    pub mean_action_error_m: f64,
    /// The largest step the planner commanded on any axis [m].
    #[serde(default)]
    pub max_delta_m: f64,
    pub rl_steps: usize,
    /// Control periods spent outside the fence.
    pub breach_periods: usize,
    /// Of the flight until arrival: time under the hold before the 10 s within ARR_TOL began, and
    /// the share of the distance to the goal closed while the planner flew.
    pub hold_time_s: f64,
    pub planner_distance_share: f64,
}

/// How long a case may take to arrive: a minute plus a minute per metre (the paper's planners take
/// 2 s per 5 cm step), and the 10 s hold.
pub fn time_limit_s(start: &Vector3<f64>, goal: &Vector3<f64>) -> f64 {
    60.0 + 60.0 * (goal - start).norm() + HOLD_S
}

/// Fly `case` with the planner `policy` (a model directory or `p-controller`) at preference `w`,
/// handing over to the PID hold within `hold_radius_m` (the autopilot's PLN_HOLD_RAD): the
/// autopilot's own flight loop (`flight::flight_loop`), armed in GUIDED with the case's goal, on
/// the in-process sim, with the autopilot's default parameters otherwise (fence, carrot, speed
/// limit, arrival tolerance).
pub fn fly(
    policy: &str,
    profile: Option<Profile>,
    case: &Case,
    w: f64,
    hold_radius_m: f64,
) -> Result<Flight, String> {
    let mut table = flight::params::Params::default();
    for (name, v) in [(params::SER_W, w), (params::PLN_HOLD_RAD, hold_radius_m)] {
        table
            .set(name, v as f32)
            .map_err(|e| format!("{e} (flying {})", case.name))?;
    }
    fly_with(policy, profile, case, &table)
}

/// Fly `case` as [`fly`] does, with the autopilot's parameter table `table` (every setting the
/// flight loop reads comes from it).
pub fn fly_with(
    policy: &str,
    profile: Option<Profile>,
    case: &Case,
    table: &flight::params::Params,
) -> Result<Flight, String> {
    let choice = planner::choose(policy, profile, None)?;
    let cfg = choice.config.clone();
    let start = Vector3::from(case.start);
    let goal = Vector3::from(case.goal);
    let mut physics = Params::cf2x();
    physics.physics_hz = choice.profile.physics_hz();
    let wind = match &case.gusts {
        Some(segments) => Wind::Piecewise {
            segments: segments
                .iter()
                .map(|(t, f)| (*t, Vector3::from(*f)))
                .collect(),
        },
        None => Wind::Constant(Vector3::from(case.wind)),
    };
    let model = case.model.unwrap_or(ModelError::NONE);
    let world = World::new(model.apply(&physics), start, wind);
    let mut plant = SimPlant::new(world, cfg.executor.control_hz);
    plant.set_latency(model.latency_periods);
    let tol = table.get(params::ARR_TOL);
    let fence = Fence {
        radius_m: table.get(params::FENCE_RAD),
        alt_m: table.get(params::FENCE_ALT),
    };
    let mut fl = FlightLoop::new(&cfg, choice.stepper(goal), table.clone());
    let mut brain = choice.brain;
    fl.fsm.sim_back(false);
    let here = plant.estimate().pos;
    let armed = fl.fsm.arm() == Verdict::Accepted && fl.fsm.set_mode(4, &here) == Verdict::Accepted;
    if !armed {
        return Err(format!(
            "{}: the autopilot would not arm in GUIDED",
            case.name
        ));
    }
    fl.fsm
        .set_goal(&goal, &fl.params)
        .map_err(|e| format!("{}: {e}", case.name))?;

    let limit = case
        .limit_s
        .map_or_else(|| time_limit_s(&start, &goal), |l| l + HOLD_S);
    let mut f = Flight {
        case: case.name.clone(),
        ..Flight::default()
    };
    let (mut path, mut last) = (0.0, start);
    let mut within_since: Option<f64> = None;
    let mut arrived_at: Option<f64> = None;
    let mut held_max: f64 = 0.0;
    let mut window: std::collections::VecDeque<(f64, f64)> = Default::default();
    let mut action_err = 0.0;
    let (d0, mut planner_closed) = ((goal - start).norm(), 0.0);
    // Hold time since the vehicle last came within ARR_TOL: it counts toward the arrival only if
    // the vehicle leaves again (the 10 s that make the arrival are not part of arriving).
    let mut hold_in_window = 0.0;
    let mut trace = Vec::new();
    loop {
        let before = plant.estimate();
        if before.time >= limit || arrived_at.is_some_and(|t| before.time >= t + HOLD_S) {
            break;
        }
        let holding = fl.phase() == Phase::Hold && !fl.acting();
        trace.clear();
        match fl.fly(&before, brain.as_mut()) {
            Control::Motors(rpm) => plant.actuate(&rpm, &mut trace),
            Control::Coast => plant.coast(&mut trace),
            Control::Decide => unreachable!("FlightLoop::fly decides"),
        }
        .map_err(|e| e.to_string())?;
        fl.take_notices();
        if let Some(rec) = fl.take_step() {
            action_err += rec.outcome.error().norm();
            f.max_delta_m = f.max_delta_m.max(rec.action.delta.amax());
            f.rl_steps += 1;
            if arrived_at.is_none() {
                planner_closed +=
                    (goal - rec.outcome.start).norm() - (goal - rec.outcome.end).norm();
            }
        }
        let est = plant.truth();
        if arrived_at.is_none() && (holding || (fl.phase() == Phase::Hold && !fl.acting())) {
            hold_in_window += est.time - before.time;
        }
        for p in &trace {
            if arrived_at.is_none() {
                path += (p - last).norm();
            }
            last = *p;
            if !fence.contains(p) {
                f.breach_periods += 1;
            }
        }
        // Arrival: 10 s within ARR_TOL, judged at every control period's end.
        let err = (goal - est.pos).norm();
        window.push_back((est.time, err));
        while window.front().is_some_and(|(t, _)| est.time - t > HOLD_S) {
            window.pop_front();
        }
        if arrived_at.is_some() {
            held_max = held_max.max(err);
        } else if err <= tol {
            if within_since.is_none() {
                f.hold_time_s += std::mem::take(&mut hold_in_window);
            }
            let since = *within_since.get_or_insert(before.time.max(0.0));
            if est.time - since >= HOLD_S {
                f.arrived = true;
                f.time_to_arrive_s = Some(since);
                arrived_at = Some(est.time);
            }
        } else {
            within_since = None;
            f.hold_time_s += std::mem::take(&mut hold_in_window);
        }
    }
    if !f.arrived {
        f.hold_time_s += hold_in_window;
    }
    let end = plant.truth().pos;
    f.final_error_m = (goal - end).norm();
    f.held_error_m = if f.arrived {
        held_max
    } else {
        window.iter().map(|w| w.1).fold(0.0, f64::max)
    };
    f.path_ratio = path / d0.max(1e-9);
    f.mean_action_error_m = action_err / f.rl_steps.max(1) as f64;
    f.planner_distance_share = (planner_closed / d0.max(1e-9)).clamp(0.0, 1.0);
    Ok(f)
}

/// A planner to fly: a model directory or `p-controller`, optionally `@profile`
/// (`p-controller@physical` flies the paper's autopilot).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Planner {
    pub policy: String,
    pub profile: Option<Profile>,
}

impl std::str::FromStr for Planner {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.rsplit_once('@') {
            Some((p, prof)) => Ok(Planner {
                policy: p.to_string(),
                profile: Some(prof.parse()?),
            }),
            None => Ok(Planner {
                policy: s.to_string(),
                profile: None,
            }),
        }
    }
}

impl std::fmt::Display for Planner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.profile {
            Some(p) => write!(f, "{}@{}", self.policy, p.name()),
            None => f.write_str(&self.policy),
        }
    }
}

/// A planner's figures over a case set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub planner: String,
    pub profile: String,
    pub w: f64,
    pub cases: usize,
    pub arrived: usize,
    pub arrival_rate: f64,
    /// Of the paper's 15 evaluation winds.
    pub grid_arrived: usize,
    pub random_arrived: usize,
    /// Over the arrived flights.
    pub median_time_to_arrive_s: Option<f64>,
    pub mean_time_to_arrive_s: Option<f64>,
    pub mean_final_error_m: f64,
    pub max_final_error_m: f64,
    pub median_path_ratio: f64,
    /// Mean over the flights of each flight's mean action error (blown-away flights dominate it).
    pub mean_action_error_m: f64,
    /// Median over the flights of the same.
    pub median_action_error_m: f64,
    /// Flights that left the fence at any time.
    pub breaches: usize,
    /// The error held over 10 s in the evaluation case xyz +0.075 (the README's first command).
    pub held_error_xyz_0075_m: Option<f64>,
    /// Means over the arrived flights: seconds under the hold before the 10 s began, and the share
    /// of the distance the planner closed.
    pub mean_hold_time_s: Option<f64>,
    pub mean_planner_distance_share: Option<f64>,
    pub flights: Vec<Flight>,
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[v.len() / 2])
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Fly every case with `planner` at preference `w` (cases in parallel; the figures do not depend
/// on the thread count).
pub fn run(
    planner: &Planner,
    cases: &[Case],
    w: f64,
    hold_radius_m: f64,
) -> Result<Summary, String> {
    let probe = planner::choose(&planner.policy, planner.profile, None)?;
    let flights: Vec<Flight> = cases
        .par_iter()
        .map(|c| fly(&planner.policy, planner.profile, c, w, hold_radius_m))
        .collect::<Result<_, _>>()?;
    let arrived: Vec<&Flight> = flights.iter().filter(|f| f.arrived).collect();
    let is_grid = |f: &Flight| !f.case.starts_with("random") && !f.case.starts_with("gusty");
    let t: Vec<f64> = arrived.iter().filter_map(|f| f.time_to_arrive_s).collect();
    let finals: Vec<f64> = flights.iter().map(|f| f.final_error_m).collect();
    Ok(Summary {
        planner: planner.to_string(),
        profile: probe.profile.name().into(),
        w,
        cases: flights.len(),
        arrived: arrived.len(),
        arrival_rate: arrived.len() as f64 / flights.len().max(1) as f64,
        grid_arrived: arrived.iter().filter(|f| is_grid(f)).count(),
        random_arrived: arrived
            .iter()
            .filter(|f| f.case.starts_with("random"))
            .count(),
        median_time_to_arrive_s: median(t.clone()),
        mean_time_to_arrive_s: mean(&t),
        mean_final_error_m: mean(&finals).unwrap_or(0.0),
        max_final_error_m: finals.iter().copied().fold(0.0, f64::max),
        median_path_ratio: median(flights.iter().map(|f| f.path_ratio).collect()).unwrap_or(0.0),
        mean_action_error_m: mean(
            &flights
                .iter()
                .map(|f| f.mean_action_error_m)
                .collect::<Vec<_>>(),
        )
        .unwrap_or(0.0),
        median_action_error_m: median(flights.iter().map(|f| f.mean_action_error_m).collect())
            .unwrap_or(0.0),
        breaches: flights.iter().filter(|f| f.breach_periods > 0).count(),
        held_error_xyz_0075_m: flights
            .iter()
            .find(|f| f.case == "xyz +0.075")
            .map(|f| f.held_error_m),
        mean_hold_time_s: mean(&arrived.iter().map(|f| f.hold_time_s).collect::<Vec<_>>()),
        mean_planner_distance_share: mean(
            &arrived
                .iter()
                .map(|f| f.planner_distance_share)
                .collect::<Vec<_>>(),
        ),
        flights,
    })
}

/// How far SER_W moves a conditioned planner's mean action error over the same cases.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PreferenceEffect {
    pub planner: String,
    pub mean_action_error_w0_m: f64,
    pub mean_action_error_w1_m: f64,
    /// (w0 − w1) / w0: the share of the action error w = 1 removes.
    pub reduction: f64,
    pub arrival_rate_w0: f64,
    pub arrival_rate_w1: f64,
}

/// Everything `policy arrival` measures.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// PLN_HOLD_RAD the flights handed over at [m].
    pub hold_radius_m: f64,
    pub grid_cases: usize,
    pub random_cases: usize,
    pub seed: u64,
    pub arrival_tolerance_m: f64,
    pub hold_s: f64,
    pub planners: Vec<Summary>,
    pub preference: Vec<PreferenceEffect>,
    /// The same planners over the gusty cases (winds that step and gust during the flight).
    #[serde(default)]
    pub gusty_cases: usize,
    #[serde(default)]
    pub gusty: Vec<Summary>,
}

/// Fly every planner over `cases` at `w`, and the preference-conditioned ones at w = 0 and 1 too.
pub fn report(
    planners: &[Planner],
    cases: &[Case],
    gusty: &[Case],
    w: f64,
    hold_radius_m: f64,
    random: usize,
    seed: u64,
) -> Result<Report, String> {
    let mut out = Report {
        hold_radius_m,
        grid_cases: cases.len() - random.min(cases.len()),
        random_cases: random,
        seed,
        arrival_tolerance_m: ARR_TOL_M,
        hold_s: HOLD_S,
        planners: Vec::new(),
        preference: Vec::new(),
        gusty_cases: gusty.len(),
        gusty: Vec::new(),
    };
    for p in planners {
        out.planners.push(run(p, cases, w, hold_radius_m)?);
        if !gusty.is_empty() {
            out.gusty.push(run(p, gusty, w, hold_radius_m)?);
        }
        let conditioned = planner::choose(&p.policy, p.profile, None)?
            .brain
            .layout()
            .preference_index()
            .is_some();
        if conditioned && p.policy != "p-controller" {
            let (lo, hi) = (
                run(p, cases, 0.0, hold_radius_m)?,
                run(p, cases, 1.0, hold_radius_m)?,
            );
            out.preference.push(PreferenceEffect {
                planner: p.to_string(),
                mean_action_error_w0_m: lo.mean_action_error_m,
                mean_action_error_w1_m: hi.mean_action_error_m,
                reduction: (lo.mean_action_error_m - hi.mean_action_error_m)
                    / lo.mean_action_error_m.max(1e-12),
                arrival_rate_w0: lo.arrival_rate,
                arrival_rate_w1: hi.arrival_rate,
            });
        }
    }
    Ok(out)
}

impl Report {
    /// The report without the per-flight records (for printing).
    pub fn without_flights(&self) -> Report {
        let mut r = self.clone();
        for s in r.planners.iter_mut().chain(&mut r.gusty) {
            s.flights.clear();
        }
        r
    }

    /// A plain-text table.
    pub fn table(&self) -> String {
        let mut t = format!(
            "{} cases ({} evaluation winds + {} random, seed {}); arrived = within {} cm for {} s; PID hold within {} cm\n",
            self.grid_cases + self.random_cases,
            self.grid_cases,
            self.random_cases,
            self.seed,
            self.arrival_tolerance_m * 100.0,
            self.hold_s,
            self.hold_radius_m * 100.0
        );
        t += &format!(
            "{:<26} {:>9} {:>8} {:>9} {:>10} {:>10} {:>7} {:>9} {:>8}\n",
            "planner",
            "arrived",
            "grid",
            "median t",
            "final err",
            "held .075",
            "path",
            "act err*",
            "breach"
        );
        for s in &self.planners {
            let opt = |x: Option<f64>, scale: f64, unit: &str| {
                x.map_or("-".to_string(), |v| format!("{:.1} {unit}", v * scale))
            };
            t += &format!(
                "{:<26} {:>8.1}% {:>5}/{:<2} {:>9} {:>7.1} cm {:>10} {:>7.2} {:>6.1} mm {:>8}\n",
                s.planner,
                100.0 * s.arrival_rate,
                s.grid_arrived,
                self.grid_cases,
                opt(s.median_time_to_arrive_s, 1.0, "s"),
                100.0 * s.mean_final_error_m,
                opt(s.held_error_xyz_0075_m, 100.0, "cm"),
                s.median_path_ratio,
                1000.0 * s.median_action_error_m,
                s.breaches
            );
        }
        t += "* median over the flights of each flight's mean ‖p_t+1 − (p_t + Δ)‖\n";
        for g in &self.gusty {
            t += &format!(
                "gusty ({} cases) {:<14} {:>8.1}% arrived, median t {}, {} breaches\n",
                self.gusty_cases,
                g.planner,
                100.0 * g.arrival_rate,
                g.median_time_to_arrive_s
                    .map_or("-".to_string(), |v| format!("{v:.1} s")),
                g.breaches
            );
        }
        for p in &self.preference {
            t += &format!(
                "{}: SER_W 0 → 1 mean action error {:.1} → {:.1} mm ({:+.0} %), arrival {:.1} % → {:.1} %\n",
                p.planner,
                1000.0 * p.mean_action_error_w0_m,
                1000.0 * p.mean_action_error_w1_m,
                -100.0 * p.reduction,
                100.0 * p.arrival_rate_w0,
                100.0 * p.arrival_rate_w1
            );
        }
        t
    }
}

/// Summaries grouped by family (a model's seeds are one row), in first-seen order.
fn families(summaries: &[Summary]) -> Vec<(String, Vec<&Summary>)> {
    let mut families: Vec<(String, Vec<&Summary>)> = Vec::new();
    for s in summaries {
        let f = family(&s.planner);
        match families.iter_mut().find(|(n, _)| *n == f) {
            Some((_, v)) => v.push(s),
            None => families.push((f, vec![s])),
        }
    }
    families
}

/// A family's cells both arrival tables share: arrival rate, median time to arrive, path over
/// straight line, median action error (each mean ± sd over the seeds), and the fence breaches.
fn common_cells(
    seeds: &[&Summary],
    spread: &dyn Fn(Vec<f64>, f64, usize) -> String,
) -> [String; 5] {
    [
        spread(seeds.iter().map(|s| s.arrival_rate).collect(), 100.0, 1),
        spread(
            seeds
                .iter()
                .filter_map(|s| s.median_time_to_arrive_s)
                .collect(),
            1.0,
            1,
        ),
        spread(seeds.iter().map(|s| s.median_path_ratio).collect(), 1.0, 2),
        spread(
            seeds.iter().map(|s| s.median_action_error_m).collect(),
            1000.0,
            1,
        ),
        seeds.iter().map(|s| s.breaches).sum::<usize>().to_string(),
    ]
}

/// The gusty set's table: each family over winds that step and gust mid-flight.
fn gusty_table(r: &Report, spread: &dyn Fn(Vec<f64>, f64, usize) -> String) -> String {
    let families = families(&r.gusty);
    let mut md = format!(
        "\nGusts and wind steps: {} more cases (seed {}), starts and goals drawn as the random ones, the wind \
         drawn as the flight task draws it for training (steady up to {} N per axis), and in every case a step \
         to a second steady vector mid-flight and one to three gusts of up to {} N per axis on top, in the \
         first {} s.\n\n| planner | seeds | arrived [%] | median time to arrive [s] | median path / straight line | \
         median action error [mm] | flights that left the fence |\n|---|---|---|---|---|---|---|\n",
        r.gusty_cases,
        r.seed,
        FlightTask::default().max_wind_n,
        FlightTask::default().max_gust_n,
        GUST_HORIZON_S
    );
    for (name, seeds) in &families {
        let [rate, time, path, err, breaches] = common_cells(seeds, spread);
        md += &format!(
            "| {name} | {} | {rate} | {time} | {path} | {err} | {breaches} |\n",
            seeds.len()
        );
    }
    md
}

/// The arrival test of the shipped planners for the report: the flight planner's seeds (the
/// default), the paper's model-assisted agent's seeds (`dist-err`, the physical profile), and the
/// p-controller on both profiles' autopilots, over the evaluation grid and 200 random cases.
pub fn shipped(models: &std::path::Path) -> Result<Report, String> {
    let mut planners = Vec::new();
    for family in ["flight", "dist-err"] {
        for seed in 0..10 {
            let name = if seed == 0 {
                family.to_string()
            } else {
                format!("{family}-seed{seed}")
            };
            let dir = models.join(&name);
            if dir.join(flight::net::CARD_FILE).exists() {
                planners.push(dir.display().to_string().parse()?);
            }
        }
    }
    planners.push("p-controller".parse()?);
    planners.push("p-controller@physical".parse()?);
    let mut cases = grid_cases();
    cases.extend(random_cases(200, 0));
    report(
        &planners,
        &cases,
        &gusty_cases(GUSTY_CASES, 0),
        0.5,
        crate::experiments::arrival::DEFAULT_HOLD_M,
        200,
        0,
    )
}

/// The flight planner's shipped seeds under `models` (`flight`, `flight-seed1`, …), as planners.
pub fn shipped_flight_seeds(models: &std::path::Path) -> Result<Vec<Planner>, String> {
    let mut out = Vec::new();
    for seed in 0..10 {
        let name = if seed == 0 {
            "flight".to_string()
        } else {
            format!("flight-seed{seed}")
        };
        let dir = models.join(&name);
        if dir.join(flight::net::CARD_FILE).exists() {
            out.push(dir.display().to_string().parse()?);
        }
    }
    if out.is_empty() {
        return Err(format!(
            "no flight planner under {}: train one with bash scripts/train-flight.sh, or give --policy DIR",
            models.display()
        ));
    }
    Ok(out)
}

/// Gusty cases the report flies (`policy arrival --gusty`'s default).
pub const GUSTY_CASES: usize = 100;

/// PLN_HOLD_RAD's default, the hold radius the report flies with [m].
pub const DEFAULT_HOLD_M: f64 = flight::params::DEFAULT_HOLD_RAD_M;

/// The family a planner belongs to (its seeds are one row): the model directory's name without
/// `-seedN`, or the p-controller with its profile.
fn family(planner: &str) -> String {
    let base = std::path::Path::new(planner)
        .file_name()
        .map_or(planner.to_string(), |n| n.to_string_lossy().into_owned());
    match base.rsplit_once("-seed") {
        Some((f, n)) if n.chars().all(|c| c.is_ascii_digit()) => f.to_string(),
        _ => base,
    }
}

/// The report's markdown section: one row per planner family with the spread over its seeds.
pub fn section(r: &Report) -> String {
    let families = families(&r.planners);
    let spread = |xs: Vec<f64>, scale: f64, digits: usize| {
        let (m, sd) = crate::report::mean_sd(&xs);
        if xs.len() > 1 {
            format!("{:.*} ± {:.*}", digits, m * scale, digits, sd * scale)
        } else {
            format!("{:.*}", digits, m * scale)
        }
    };
    let mut md = String::from("## The product's planner: arrival\n\n");
    md += &format!(
        "`policy arrival` flies each planner through the autopilot's own GUIDED loop (the RL step, the \
         hand-over to the PID hold within PLN_HOLD_RAD = {:.0} cm, targets kept inside the fence) from a start to a goal \
         under a constant wind, until it has stayed within {:.0} cm of the goal for {:.0} s. Cases: the paper's {} \
         evaluation winds from (2, 0, 0) on the floor to (0, 0, 1), and {} random ones (seed {}): a wind uniform in \
         ±0.15 N per axis, a start on the floor or hovering anywhere 1 m inside the fence (5 m, 3 m), a goal anywhere \
         0.5 m inside it. Each planner flies its own profile's autopilot (the card's); the conditioned planners at \
         SER_W = 0.5. Rows with several seeds give the mean ± standard deviation over the seeds.\n\n",
        r.hold_radius_m * 100.0,
        r.arrival_tolerance_m * 100.0,
        r.hold_s,
        r.grid_cases,
        r.random_cases,
        r.seed
    );
    md += "| planner | seeds | arrived [%] | grid arrived | median time to arrive [s] | median path / straight line | median action error [mm] | flights that left the fence | held error, xyz +0.075 [cm] |\n|---|---|---|---|---|---|---|---|---|\n";
    for (name, seeds) in &families {
        let c = common_cells(seeds, &spread);
        md += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            name,
            seeds.len(),
            c[0],
            spread(
                seeds.iter().map(|s| s.grid_arrived as f64).collect(),
                1.0,
                1
            ),
            c[1],
            c[2],
            c[3],
            c[4],
            spread(
                seeds
                    .iter()
                    .filter_map(|s| s.held_error_xyz_0075_m)
                    .collect(),
                100.0,
                1
            ),
        );
    }
    md += "\nWho does the arriving (the conditioned flight planner and the p-controller hand over to the same hold): \
           the share of the distance to the goal the planner closed before the hold took over, and the seconds \
           the hold then flew before the 10 s within 5 cm began.\n\n| planner | planner's share of the distance | hold before arrival [s] |\n|---|---|---|\n";
    for (name, seeds) in &families {
        md += &format!(
            "| {} | {} | {} |\n",
            name,
            spread(
                seeds
                    .iter()
                    .filter_map(|s| s.mean_planner_distance_share)
                    .collect(),
                100.0,
                1
            ) + " %",
            spread(
                seeds.iter().filter_map(|s| s.mean_hold_time_s).collect(),
                1.0,
                1
            ),
        );
    }
    if !r.gusty.is_empty() {
        md += &gusty_table(r, &spread);
    }
    if !r.preference.is_empty() {
        md += "\nSER_W moves the conditioned planners: the mean action error ‖p_{t+1} − (p_t + Δ)‖ over the same cases at \
               w = 0 and w = 1 (the target is a change of at least 30 %).\n\n| planner | w = 0 [mm] | w = 1 [mm] | change | arrived w = 0 / w = 1 [%] |\n|---|---|---|---|---|\n";
        for p in &r.preference {
            md += &format!(
                "| {} | {:.1} | {:.1} | {:+.0} % | {:.1} / {:.1} |\n",
                p.planner,
                p.mean_action_error_w0_m * 1000.0,
                p.mean_action_error_w1_m * 1000.0,
                -100.0 * p.reduction,
                100.0 * p.arrival_rate_w0,
                100.0 * p.arrival_rate_w1
            );
        }
    }
    md += "\nReproduce: `policy arrival` (this table's planners and cases are its defaults with \
           `--policy models/flight …`; `--random N --seed S` for another set, `--json`, `--out FILE` for every flight).\n";
    md
}

pub mod fronts;
pub mod fronts_render;

#[cfg(test)]
mod tests;
