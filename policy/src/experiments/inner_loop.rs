//! The inner loop alone: why the flight profile's autopilot differs from the DSL PID. Each
//! configuration holds (0, 0, 1) under a battery of seeded steady winds (uniform in ±0.15 N per
//! axis), once from rest hovering there and once taking off from the floor below it; per
//! configuration: how many flights tumbled (tilt past 80°), how many were still more than 2 cm
//! off after 15 s (blown away or not yet settled), the median and worst excursion (the largest
//! distance from the straight line between start and hold point), the median time to settle
//! within 2 cm, the attitude chatter holding against a light 0.05 N wind (largest roll/pitch rate
//! over the last 5 s), and whether it gets down to the floor through a 0.15 N updraft.
//!
//! The variants switch one thing at a time: the DSL configuration at 48 Hz (the physical
//! profile's), the same at 240 Hz, with the flight profile's integral, tilt limit, desaturating
//! mixer and motor floor, and the flight configuration with each of those taken back out.

use flight::config::Config;
use flight::{Pid, Plant, Target};
use learn::sim_plant::SimPlant;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sim::{Params, Wind, World};

/// What one configuration did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Variant {
    pub name: String,
    pub control_hz: f64,
    pub flights: usize,
    pub tumbled: usize,
    /// Still more than 2 cm from the hold point after 15 s.
    pub off_after_15_s: usize,
    pub median_excursion_m: f64,
    pub worst_excursion_m: f64,
    pub median_settle_s: Option<f64>,
    /// Largest roll/pitch rate over the last 5 s of a hold against 0.05 N [rad/s].
    pub chatter_rad_s: f64,
    /// Height left after 15 s of aiming at the floor from 1 m under a 0.15 N updraft [m].
    pub updraft_descent_left_m: f64,
}

const HOLD: Vector3<f64> = Vector3::new(0.0, 0.0, 1.0);
const SECONDS: f64 = 15.0;

struct Flight {
    tumbled: bool,
    final_m: f64,
    excursion_m: f64,
    settle_s: Option<f64>,
    chatter: f64,
}

/// Distance from `p` to the segment a–b.
fn off_line(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let ab = b - a;
    let t = if ab.norm_squared() > 0.0 {
        ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

fn hold(cfg: &Config, wind: Vector3<f64>, start: Vector3<f64>) -> Flight {
    fly_to(cfg, wind, start, HOLD)
}

fn fly_to(cfg: &Config, wind: Vector3<f64>, start: Vector3<f64>, target: Vector3<f64>) -> Flight {
    let hz = cfg.executor.control_hz;
    let world = World::new(Params::cf2x(), start, Wind::Constant(wind));
    let mut plant = SimPlant::new(world, hz);
    let mut pid = Pid::new(cfg.vehicle.clone(), cfg.pid.clone(), 1.0 / hz);
    let mut trace = Vec::new();
    let n = (SECONDS * hz) as usize;
    let (mut tumbled, mut excursion, mut chatter) = (false, 0.0f64, 0.0f64);
    let mut settled_since: Option<f64> = None;
    for k in 0..n {
        let rpm = pid.control(&plant.estimate(), &Target::hold(target));
        trace.clear();
        plant
            .actuate(&rpm, &mut trace)
            .expect("the in-process plant cannot fail");
        let e = plant.estimate();
        let t = (k + 1) as f64 / hz;
        tumbled |= e.att.to_rotation_matrix()[(2, 2)] < 80f64.to_radians().cos();
        let err = (e.pos - target).norm();
        excursion = excursion.max(off_line(&e.pos, &start, &target));
        if t > SECONDS - 5.0 {
            chatter = chatter.max(e.body_rates.xy().amax());
        }
        settled_since = match (err < 0.02, settled_since) {
            (true, None) => Some(t),
            (true, s) => s,
            (false, _) => None,
        };
    }
    Flight {
        tumbled,
        final_m: (plant.estimate().pos - target).norm(),
        excursion_m: excursion,
        settle_s: settled_since,
        chatter,
    }
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    (!v.is_empty()).then(|| v[v.len() / 2])
}

/// The configurations compared, by name.
pub fn variants() -> Vec<(String, Config)> {
    let dsl = Config::default();
    let flight = Config::flight();
    let mut out = vec![("DSL at 48 Hz (physical profile)".to_string(), dsl.clone())];
    let mut dsl240 = dsl.clone();
    dsl240.executor.control_hz = 240.0;
    out.push(("DSL at 240 Hz".into(), dsl240));
    out.push(("flight profile".into(), flight.clone()));
    let mut c = flight.clone();
    c.pid.i_for = dsl.pid.i_for;
    c.pid.i_pos_clip = dsl.pid.i_pos_clip;
    out.push(("flight, DSL integral".into(), c));
    let mut c = flight.clone();
    c.pid.max_tilt_rad = None;
    out.push(("flight, no tilt limit".into(), c));
    let mut c = flight.clone();
    c.pid.desaturate = false;
    out.push(("flight, clipping mixer".into(), c));
    let mut c = flight.clone();
    c.vehicle.min_pwm = dsl.vehicle.min_pwm;
    out.push(("flight, DSL motor floor".into(), c));
    out
}

/// Fly every variant over `winds` seeded steady winds, from the hover and from the floor.
pub fn run(winds: usize, seed: u64) -> Vec<Variant> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let battery: Vec<Vector3<f64>> = (0..winds)
        .map(|_| Vector3::from_fn(|_, _| rng.random_range(-0.15..=0.15)))
        .collect();
    variants()
        .into_iter()
        .map(|(name, cfg)| {
            let flights: Vec<Flight> = battery
                .par_iter()
                .flat_map_iter(|w| [HOLD, Vector3::zeros()].map(|s| hold(&cfg, *w, s)))
                .collect();
            let light = hold(&cfg, Vector3::new(0.05, 0.0, 0.0), HOLD);
            let down = fly_to(&cfg, Vector3::new(0.0, 0.0, 0.15), HOLD, Vector3::zeros());
            Variant {
                name,
                control_hz: cfg.executor.control_hz,
                flights: flights.len(),
                tumbled: flights.iter().filter(|f| f.tumbled).count(),
                off_after_15_s: flights.iter().filter(|f| f.final_m > 0.02).count(),
                median_excursion_m: median(flights.iter().map(|f| f.excursion_m).collect())
                    .unwrap_or(0.0),
                worst_excursion_m: flights.iter().map(|f| f.excursion_m).fold(0.0, f64::max),
                median_settle_s: median(flights.iter().filter_map(|f| f.settle_s).collect()),
                chatter_rad_s: light.chatter,
                updraft_descent_left_m: down.final_m,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_flight_inner_loop_holds_what_the_dsl_one_loses() {
        let v = run(12, 3);
        let by = |n: &str| v.iter().find(|x| x.name.starts_with(n)).unwrap().clone();
        let dsl = by("DSL at 48");
        let flight = by("flight profile");
        assert_eq!(flight.tumbled, 0, "{flight:?}");
        assert_eq!(flight.off_after_15_s, 0, "{flight:?}");
        assert!(
            dsl.off_after_15_s > 0,
            "the DSL integral cannot reach 0.15 N: {dsl:?}"
        );
        assert!(
            dsl.chatter_rad_s > 0.3 && flight.chatter_rad_s < 0.05,
            "{dsl:?} {flight:?}"
        );
        assert!(flight.updraft_descent_left_m < 0.05, "{flight:?}");
        assert_eq!(v.len(), variants().len());
    }
}
