//! The limits every episode of every profile lives within, whatever its task: the winds the
//! vehicle can fly against at all (checked when an env is set up, so an absurd wind is refused with
//! the flyable range instead of flying to non-finite states), and the arena an episode ends in
//! when the vehicle leaves it or its state stops being finite (checked after each step). The
//! arena is far larger than any task's fence (the flight profile's 5 m) or any paper episode's
//! reach (102 moves of at most 5 cm from the start), so an episode meets it only when the vehicle
//! is blown or tumbles away (as the paper-code profile's agents do in the paper's strongest
//! evaluation winds, whose evaluation therefore flies on: `EnvConfig::arena`).

use nalgebra::Vector3;
use sim::{Params, State, Wind};

/// The arena: within this horizontal distance of the origin [m].
pub const ARENA_RADIUS_M: f64 = 20.0;
/// The arena's ceiling [m] (the floor is the sim's, at z = 0).
pub const ARENA_CEILING_M: f64 = 20.0;

/// Why an episode ended outside its task's rules.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Escape {
    /// Farther than [`ARENA_RADIUS_M`] from the origin or above [`ARENA_CEILING_M`].
    OutOfArena,
    /// A position, velocity, attitude or rate that is not a finite number.
    NonFinite,
}

impl Escape {
    pub fn name(self) -> &'static str {
        match self {
            Escape::OutOfArena => "out-of-arena",
            Escape::NonFinite => "non-finite",
        }
    }
}

/// Whether `p` lies in the arena.
pub fn in_arena(p: &Vector3<f64>) -> bool {
    p.xy().norm() <= ARENA_RADIUS_M && p.z <= ARENA_CEILING_M && p.z >= -1.0
}

/// Why the vehicle in `s` is past the arena's limits, if it is.
pub fn escape(s: &State) -> Option<Escape> {
    let finite = s.pos.iter().all(|x| x.is_finite())
        && s.vel.iter().all(|x| x.is_finite())
        && s.att.coords.iter().all(|x| x.is_finite())
        && s.body_rates.iter().all(|x| x.is_finite());
    if !finite {
        Some(Escape::NonFinite)
    } else if !in_arena(&s.pos) {
        Some(Escape::OutOfArena)
    } else {
        None
    }
}

/// A point an episode starts at or flies to, refused outside the arena.
pub fn check_point(what: &str, p: &Vector3<f64>) -> Result<(), String> {
    if p.iter().all(|x| x.is_finite()) && in_arena(p) {
        Ok(())
    } else {
        Err(format!(
            "{what} [{}, {}, {}] is outside the arena: within {ARENA_RADIUS_M} m of the origin horizontally, 0 to {ARENA_CEILING_M} m up",
            p.x, p.y, p.z
        ))
    }
}

/// Whether the vehicle can hold position against the world-frame force `f` at full thrust:
/// the thrust it needs, m·g·ẑ − f, must point up and be at most its maximum.
pub fn flyable(f: &Vector3<f64>, p: &Params) -> bool {
    let need = Vector3::new(0.0, 0.0, p.weight()) - f;
    f.iter().all(|x| x.is_finite()) && need.z > 0.0 && need.norm() <= p.max_thrust()
}

/// The forces a wind model can apply (the corners of its box for a random one); every force it
/// applies lies in their convex hull, so checking these checks all.
pub fn extremes(w: &Wind) -> Vec<Vector3<f64>> {
    match w {
        Wind::Calm => vec![],
        Wind::Constant(f) => vec![*f],
        Wind::Cycle { vectors, .. } | Wind::Shuffle { vectors, .. } => vectors.clone(),
        Wind::Random { max, .. } => corners(max),
        Wind::Piecewise { segments } => segments.iter().map(|(_, f)| *f).collect(),
    }
}

/// The eight corners of the box ±`m` per axis.
pub fn corners(m: &Vector3<f64>) -> Vec<Vector3<f64>> {
    (0..8)
        .map(|k| Vector3::from_fn(|i, _| if k >> i & 1 == 1 { m[i] } else { -m[i] }))
        .collect()
}

/// Refuses a wind model with a force the vehicle `p` cannot fly against, saying what it can.
/// A body-frame wind is checked as if level (the attitude it is flown at stays near it).
pub fn check_wind(what: &str, w: &Wind, p: &Params) -> Result<(), String> {
    match extremes(w).into_iter().find(|f| !flyable(f, p)) {
        None => Ok(()),
        Some(f) => Err(format!(
            "{what}: a force of [{}, {}, {}] N is more than the vehicle can fly against; {}",
            f.x,
            f.y,
            f.z,
            flyable_range(p)
        )),
    }
}

/// The flyable range in words, for error messages.
pub fn flyable_range(p: &Params) -> String {
    let (w, t) = (p.weight(), p.max_thrust());
    format!(
        "with {t:.3} N of thrust and a weight of {w:.3} N it holds position against at most {:.3} N sideways (with no vertical wind), {:.3} N downwards and less than {w:.3} N upwards",
        (t * t - w * w).sqrt(),
        t - w
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    #[test]
    fn the_flyable_range_is_the_spare_thrust() {
        let p = Params::cf2x();
        let side = (p.max_thrust().powi(2) - p.weight().powi(2)).sqrt();
        assert!(flyable(&Vector3::new(0.99 * side, 0.0, 0.0), &p));
        assert!(!flyable(&Vector3::new(1.01 * side, 0.0, 0.0), &p));
        assert!(flyable(&Vector3::new(0.0, 0.0, 0.99 * p.weight()), &p));
        assert!(!flyable(&Vector3::new(0.0, 0.0, 1.01 * p.weight()), &p));
        assert!(!flyable(
            &Vector3::new(0.0, 0.0, -1.01 * (p.max_thrust() - p.weight())),
            &p
        ));
        assert!(!flyable(&Vector3::new(f64::NAN, 0.0, 0.0), &p));
        // Every wind the paper and the flight task fly in is flyable.
        assert!(check_wind("wind", &Wind::paper_training(), &p).is_ok());
        assert!(check_wind("wind", &Wind::Constant(Vector3::repeat(0.15)), &p).is_ok());
        let e = check_wind("wind", &Wind::Constant(Vector3::new(1e9, 0.0, 0.0)), &p).unwrap_err();
        assert!(e.contains("1000000000") && e.contains("sideways"), "{e}");
        let random = Wind::Random {
            seed: 0,
            period: 1.0,
            max: Vector3::new(0.0, 0.0, 0.3),
            duty: 1.0,
        };
        assert!(
            check_wind("wind", &random, &p).is_err(),
            "its upward corner"
        );
    }

    #[test]
    fn a_state_escapes_the_arena_when_far_or_not_finite() {
        let mut s = State::at_rest(Vector3::new(0.0, 0.0, 1.0));
        assert_eq!(escape(&s), None);
        s.pos = Vector3::new(ARENA_RADIUS_M + 0.1, 0.0, 1.0);
        assert_eq!(escape(&s), Some(Escape::OutOfArena));
        s.pos = Vector3::new(0.0, 0.0, ARENA_CEILING_M + 0.1);
        assert_eq!(escape(&s), Some(Escape::OutOfArena));
        s.pos = Vector3::new(0.0, 0.0, 1.0);
        s.vel.x = f64::INFINITY;
        assert_eq!(escape(&s), Some(Escape::NonFinite));
        s.vel.x = 0.0;
        s.att = UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(f64::NAN, 0.0, 0.0, 0.0));
        assert_eq!(escape(&s), Some(Escape::NonFinite));
        assert!(check_point("start", &Vector3::new(2.0, 0.0, 0.0)).is_ok());
        let e = check_point("goal", &Vector3::new(1e9, 0.0, 1.0)).unwrap_err();
        assert!(e.contains("outside the arena"), "{e}");
    }
}
