//! Wind disturbances: forces on the body's centre of mass, in the world frame or the body's. Owns the `MAG,AXES` spec parser
//! shared by `sim`, `autopilot` and `policy`, the paper's training schedule (seven vectors cycled every
//! 20 RL steps, "Training Disturbances" figure), and seeded random step/pulse schedules.
//!
//! Every model is a pure function of (simulation time, RL step index), so runs are reproducible and a
//! schedule can be replayed from any point.

use crate::params::Params;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// A constant force of `magnitude` newtons along each named world axis: `0.075,xyz` = 0.075 N on x, y
/// and z.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WindSpec {
    pub magnitude: f64,
    pub axes: [bool; 3],
}

impl WindSpec {
    /// No wind.
    pub const CALM: WindSpec = WindSpec {
        magnitude: 0.0,
        axes: [false; 3],
    };

    /// The force vector [N].
    pub fn force(&self) -> Vector3<f64> {
        Vector3::from(self.axes.map(|on| if on { self.magnitude } else { 0.0 }))
    }

    /// A warning when the drone cannot hold position against this force even at full thrust:
    /// hovering needs a thrust vector m·g·ẑ − F of norm at most MAX_THRUST.
    pub fn beyond_spare_thrust(&self, p: &Params) -> Option<String> {
        let need = Vector3::new(0.0, 0.0, p.weight()) - self.force();
        (need.norm() > p.max_thrust()).then(|| {
            format!(
                "warning: wind {self} needs {:.3} N of thrust to hold position but the CF2X has {:.3} N; \
                 it will be blown away",
                need.norm(),
                p.max_thrust()
            )
        })
    }
}

impl fmt::Display for WindSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let axes: String = "xyz"
            .chars()
            .zip(self.axes)
            .filter_map(|(c, on)| on.then_some(c))
            .collect();
        if axes.is_empty() {
            write!(f, "0,xyz")
        } else {
            write!(f, "{},{axes}", self.magnitude)
        }
    }
}

/// Why a `MAG,AXES` spec was refused; the message is one line that says how to fix it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WindSpecError(pub String);

impl fmt::Display for WindSpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for WindSpecError {}

impl FromStr for WindSpec {
    type Err = WindSpecError;

    fn from_str(spec: &str) -> Result<Self, Self::Err> {
        let err = |why: String| Err(WindSpecError(why));
        let Some((mag, axes)) = spec.trim().split_once(',') else {
            return err(format!(
                "wind `{spec}` has no axes: write MAG,AXES in newtons, e.g. 0.075,xyz"
            ));
        };
        let magnitude: f64 = match mag.trim().parse() {
            Ok(m) => m,
            Err(_) => {
                return err(format!(
                "wind magnitude `{mag}` is not a number: write MAG,AXES in newtons, e.g. 0.075,xyz"
            ))
            }
        };
        if !magnitude.is_finite() {
            return err(format!(
                "wind magnitude `{mag}` is not finite: give newtons, e.g. 0.075,xyz"
            ));
        }
        let axes_str = axes.trim();
        if axes_str.is_empty() {
            return err(format!(
                "wind `{spec}` names no axes: add one or more of x, y, z, e.g. {mag},xyz"
            ));
        }
        let mut on = [false; 3];
        for c in axes_str.chars() {
            let i = match c.to_ascii_lowercase() {
                'x' => 0,
                'y' => 1,
                'z' => 2,
                _ => {
                    return err(format!(
                        "wind axes `{axes_str}`: `{c}` is not an axis; use a subset of xyz, e.g. {mag},xz"
                    ))
                }
            };
            if on[i] {
                return err(format!(
                    "wind axes `{axes_str}` name `{c}` twice; list each of x, y, z at most once"
                ));
            }
            on[i] = true;
        }
        Ok(WindSpec {
            magnitude,
            axes: on,
        })
    }
}

/// A disturbance schedule.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Wind {
    /// No force.
    Calm,
    /// The same force for the whole flight (the paper's evaluation).
    Constant(Vector3<f64>),
    /// `vectors[(rl_step / every) % len]`: the paper's training schedule steps through its list every
    /// `every` RL steps.
    Cycle {
        vectors: Vec<Vector3<f64>>,
        every: u64,
    },
    /// Every `every` RL steps a vector drawn at random (seeded) from `vectors`: the training
    /// disturbances in random order, as the paper's random-walk experiment applies them.
    Shuffle {
        seed: u64,
        vectors: Vec<Vector3<f64>>,
        every: u64,
    },
    /// A new random force every `period` seconds, uniform in ±`max` on each enabled axis; with `duty` < 1
    /// the force is on only for the first `duty` fraction of each period (pulses).
    Random {
        seed: u64,
        period: f64,
        max: Vector3<f64>,
        duty: f64,
    },
    /// Piecewise-constant in time: segment `k` acts from `segments[k].0` seconds until the next
    /// segment starts (nothing before the first). Steps and gusts of a training episode are written
    /// this way, drawn once at reset, so the schedule is data, not a generator.
    Piecewise { segments: Vec<(f64, Vector3<f64>)> },
}

/// The frame a wind force is given in: the world's axes (marq's physical profile, the paper's text)
/// or the body's, rotating with the vehicle (PyBullet's `LINK_FRAME`, as the paper's code applied it).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Frame {
    #[default]
    World,
    Body,
}

impl FromStr for Frame {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "world" => Ok(Frame::World),
            "body" => Ok(Frame::Body),
            other => Err(format!(
                "unknown wind frame `{other}`: world (fixed axes) or body (rotates with the vehicle)"
            )),
        }
    }
}

impl Wind {
    /// The paper's training disturbances (DESIGN.md; table training_hyperparams): (0,0,0), (±0.05,0,0),
    /// (0,0,±0.05), ±(0.025,0.025,0.025) N, advanced every 20 RL steps.
    pub fn paper_training() -> Wind {
        let v = Vector3::new;
        Wind::Cycle {
            vectors: vec![
                v(0.0, 0.0, 0.0),
                v(0.05, 0.0, 0.0),
                v(-0.05, 0.0, 0.0),
                v(0.0, 0.0, 0.05),
                v(0.0, 0.0, -0.05),
                v(0.025, 0.025, 0.025),
                v(-0.025, -0.025, -0.025),
            ],
            every: 20,
        }
    }

    /// The training disturbances in a seeded random order, changing every 20 RL steps.
    pub fn paper_training_shuffled(seed: u64) -> Wind {
        let Wind::Cycle { vectors, every } = Wind::paper_training() else {
            unreachable!("paper_training is a cycle")
        };
        Wind::Shuffle {
            seed,
            vectors,
            every,
        }
    }

    /// Random steps like the training ones: a new force every `period` s along any axis, up to the
    /// paper's per-axis training magnitudes (0.05 N on x and z, 0.05 on y).
    pub fn random_steps(seed: u64, period: f64) -> Wind {
        Wind::Random {
            seed,
            period,
            max: Vector3::new(0.05, 0.05, 0.05),
            duty: 1.0,
        }
    }

    /// The force [N, in the wind's frame] at simulation time `t` [s] during RL step `rl_step`.
    pub fn force(&self, t: f64, rl_step: u64) -> Vector3<f64> {
        match self {
            Wind::Calm => Vector3::zeros(),
            Wind::Constant(f) => *f,
            Wind::Cycle { vectors, every } => {
                if vectors.is_empty() {
                    return Vector3::zeros();
                }
                let k = (rl_step / (*every).max(1)) as usize % vectors.len();
                vectors[k]
            }
            Wind::Shuffle {
                seed,
                vectors,
                every,
            } => {
                if vectors.is_empty() {
                    return Vector3::zeros();
                }
                let k = splitmix64(seed ^ splitmix64(rl_step / (*every).max(1)));
                vectors[(k % vectors.len() as u64) as usize]
            }
            Wind::Random {
                seed,
                period,
                max,
                duty,
            } => {
                let seg = (t / period).floor();
                if t - seg * period >= duty * period {
                    return Vector3::zeros();
                }
                let mut h = splitmix64(seed ^ splitmix64(seg as i64 as u64));
                let mut uniform = || {
                    h = splitmix64(h);
                    (h >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
                };
                Vector3::new(uniform() * max.x, uniform() * max.y, uniform() * max.z)
            }
            Wind::Piecewise { segments } => segments
                .iter()
                .rev()
                .find(|(start, _)| *start <= t)
                .map_or(Vector3::zeros(), |(_, f)| *f),
        }
    }
}

impl From<WindSpec> for Wind {
    fn from(spec: WindSpec) -> Self {
        let f = spec.force();
        if f == Vector3::zeros() {
            Wind::Calm
        } else {
            Wind::Constant(f)
        }
    }
}

/// SplitMix64: a stateless, well-mixed hash so each random segment is a function of (seed, index).
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_magnitude_and_axes() {
        let w: WindSpec = "0.075,xyz".parse().unwrap();
        assert_eq!(w.force(), Vector3::new(0.075, 0.075, 0.075));
        let w: WindSpec = "-0.1,z".parse().unwrap();
        assert_eq!(w.force(), Vector3::new(0.0, 0.0, -0.1));
        let w: WindSpec = " 0.05 , XZ ".parse().unwrap();
        assert_eq!(w.force(), Vector3::new(0.05, 0.0, 0.05));
        assert_eq!(w.to_string(), "0.05,xz");
        assert_eq!("0.05,xz".parse::<WindSpec>().unwrap(), w);
    }

    #[test]
    fn bad_specs_get_one_line_errors_that_say_what_to_write() {
        for (spec, needle) in [
            ("0.075", "no axes"),
            ("abc,xyz", "not a number"),
            ("0.075,xq", "`q` is not an axis"),
            ("nan,x", "not finite"),
            ("inf,x", "not finite"),
            ("0.075,", "names no axes"),
            ("0.075,xx", "twice"),
            ("", "no axes"),
        ] {
            let e = spec.parse::<WindSpec>().unwrap_err().to_string();
            assert!(e.contains(needle), "{spec:?} → {e}");
            assert!(!e.contains('\n'), "one line: {e}");
            assert!(e.contains("xyz") || e.contains("x, y, z") || e.contains(",xz"));
        }
    }

    #[test]
    fn warns_only_beyond_spare_thrust() {
        let p = Params::cf2x();
        assert!("0.075,xyz"
            .parse::<WindSpec>()
            .unwrap()
            .beyond_spare_thrust(&p)
            .is_none());
        assert!("0.15,xyz"
            .parse::<WindSpec>()
            .unwrap()
            .beyond_spare_thrust(&p)
            .is_none());
        // 0.6 N sideways or 0.35 N downward is more than 0.595 N of thrust can cancel.
        assert!("0.6,x"
            .parse::<WindSpec>()
            .unwrap()
            .beyond_spare_thrust(&p)
            .is_some());
        assert!("-0.35,z"
            .parse::<WindSpec>()
            .unwrap()
            .beyond_spare_thrust(&p)
            .is_some());
    }

    #[test]
    fn training_cycle_advances_every_twenty_rl_steps() {
        let w = Wind::paper_training();
        assert_eq!(w.force(0.0, 0), Vector3::zeros());
        assert_eq!(w.force(99.0, 19), Vector3::zeros());
        assert_eq!(w.force(0.0, 20), Vector3::new(0.05, 0.0, 0.0));
        assert_eq!(w.force(0.0, 6 * 20), Vector3::new(-0.025, -0.025, -0.025));
        assert_eq!(w.force(0.0, 7 * 20), Vector3::zeros());
        // Every vector of the schedule respects the table's limits: |X|, |Z| ≤ 0.05, |XYZ| ≤ 0.025.
        let Wind::Cycle { vectors, .. } = w else {
            unreachable!()
        };
        assert_eq!(vectors.len(), 7);
        for v in vectors {
            assert!(v.amax() <= 0.05);
        }
    }

    #[test]
    fn shuffled_training_wind_draws_every_vector_and_holds_for_20_steps() {
        let w = Wind::paper_training_shuffled(3);
        let Wind::Shuffle { vectors, .. } = &w else {
            unreachable!()
        };
        let mut seen = vec![false; vectors.len()];
        for block in 0..200u64 {
            let f = w.force(0.0, block * 20);
            assert_eq!(f, w.force(0.0, block * 20 + 19));
            seen[vectors.iter().position(|v| *v == f).unwrap()] = true;
        }
        assert!(seen.iter().all(|&s| s));
    }

    #[test]
    fn piecewise_wind_holds_each_segment_until_the_next() {
        let a = Vector3::new(0.1, 0.0, 0.0);
        let b = Vector3::new(0.0, -0.05, 0.02);
        let w = Wind::Piecewise {
            segments: vec![(1.0, a), (2.5, b)],
        };
        assert_eq!(
            w.force(0.5, 0),
            Vector3::zeros(),
            "nothing before the first"
        );
        assert_eq!(w.force(1.0, 0), a);
        assert_eq!(w.force(2.49, 7), a);
        assert_eq!(w.force(2.5, 0), b);
        assert_eq!(w.force(1e6, 0), b);
        assert_eq!("body".parse::<Frame>(), Ok(Frame::Body));
        assert!("link".parse::<Frame>().unwrap_err().contains("world"));
    }

    #[test]
    fn random_schedule_is_seeded_bounded_and_piecewise_constant() {
        let w = Wind::Random {
            seed: 7,
            period: 1.0,
            max: Vector3::new(0.05, 0.0, 0.02),
            duty: 0.5,
        };
        let a = w.force(3.1, 0);
        assert_eq!(a, w.force(3.4, 99), "constant within a segment's on-time");
        assert_eq!(
            w.force(3.6, 0),
            Vector3::zeros(),
            "off for the rest of a pulse period"
        );
        assert_ne!(a, w.force(4.1, 0));
        assert_eq!(a.y, 0.0);
        let other = Wind::Random {
            seed: 8,
            period: 1.0,
            max: Vector3::new(0.05, 0.0, 0.02),
            duty: 0.5,
        };
        assert_ne!(a, other.force(3.1, 0));
        let mut seen_neg = false;
        for k in 0..1000 {
            let f = w.force(k as f64 + 0.1, 0);
            assert!(f.x.abs() <= 0.05 && f.z.abs() <= 0.02);
            seen_neg |= f.x < 0.0;
        }
        assert!(seen_neg);
    }
}
