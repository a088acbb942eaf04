//! The fronts of time to arrive against action error (`policy arrival --fronts`): the learned
//! planner at several SER_W and seeds against classical control at its best on the same inner
//! loop — the p-step family (gain × cap × speed) and the trajectory follower (cruise × accel ×
//! jerk), each grid-searched — on three case sets: steady winds, gusts and wind steps, and a
//! vehicle off its nominal model. Per set: each planner's arrival, median time to arrive and mean
//! action error; the classical front (the classical configurations that arrive in every case
//! without leaving the fence and that no other classical one beats on both figures); the best
//! classical planner by time; and for each classical front point, the learned points that
//! dominate it (no slower, no less precise, arriving every time, never leaving the fence).

use super::{grid_cases, gusty_cases, model_cases, random_cases, run, Case, Planner, Summary};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The sets' sizes the report flies: random steady cases (beside the 15 evaluation winds), gusty
/// cases and model-error cases.
pub const STEADY_CASES: usize = 200;
pub const GUSTY_CASES: usize = 100;
pub const MODEL_CASES: usize = 100;

/// The preferences the learned planner is flown at.
pub const WEIGHTS: [f64; 5] = [0.0, 0.25, 0.5, 0.75, 1.0];

/// The p-step grid: gain × cap [m] × speed [m/s].
pub const P_STEP_GAINS: [f64; 3] = [0.5, 0.75, 1.0];
pub const P_STEP_CAPS_M: [f64; 5] = [0.1, 0.2, 0.3, 0.4, 0.5];
pub const P_STEP_SPEEDS: [f64; 4] = [0.0, 0.5, 1.0, 2.0];
/// The trajectory follower's grid: cruise [m/s] × acceleration [m/s²] × jerk [m/s³].
pub const FOLLOWER_CRUISE: [f64; 5] = [1.0, 1.5, 2.0, 2.5, 3.0];
pub const FOLLOWER_ACCEL: [f64; 4] = [2.0, 4.0, 6.0, 8.0];
pub const FOLLOWER_JERK: [f64; 3] = [20.0, 40.0, 80.0];

/// Every classical configuration of the two grids, as planner arguments.
pub fn classical_grid() -> Vec<String> {
    let mut out = Vec::new();
    for g in P_STEP_GAINS {
        for c in P_STEP_CAPS_M {
            for s in P_STEP_SPEEDS {
                out.push(format!("p-step:gain={g},cap={c},speed={s}"));
            }
        }
    }
    for v in FOLLOWER_CRUISE {
        for a in FOLLOWER_ACCEL {
            for j in FOLLOWER_JERK {
                out.push(format!("follower:cruise={v},accel={a},jerk={j}"));
            }
        }
    }
    out
}

/// One planner at one preference, on one set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Point {
    pub planner: String,
    /// `learned`, `p-step` or `follower`.
    pub family: String,
    /// The learned planner's seed (its model directory's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<String>,
    pub w: f64,
    pub arrival_rate: f64,
    pub median_time_to_arrive_s: Option<f64>,
    pub mean_action_error_m: f64,
    pub breaches: usize,
    pub median_path_ratio: f64,
    /// Arrives in every case and never leaves the fence: it may stand on a front.
    pub qualifies: bool,
}

impl Point {
    fn of(s: &Summary, family: &str, seed: Option<String>) -> Point {
        Point {
            planner: s.planner.clone(),
            family: family.into(),
            seed,
            w: s.w,
            arrival_rate: s.arrival_rate,
            median_time_to_arrive_s: s.median_time_to_arrive_s,
            mean_action_error_m: s.mean_action_error_m,
            breaches: s.breaches,
            median_path_ratio: s.median_path_ratio,
            qualifies: s.arrival_rate >= 1.0
                && s.breaches == 0
                && s.median_time_to_arrive_s.is_some(),
        }
    }

    fn time(&self) -> f64 {
        self.median_time_to_arrive_s.unwrap_or(f64::INFINITY)
    }

    /// No slower, no less precise, and better on one of the two (both qualifying).
    pub fn dominates(&self, other: &Point) -> bool {
        self.qualifies
            && self.time() <= other.time()
            && self.mean_action_error_m <= other.mean_action_error_m
            && (self.time() < other.time() || self.mean_action_error_m < other.mean_action_error_m)
    }
}

/// A classical front point and the learned points that dominate it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    pub classical: String,
    pub dominated_by: Vec<String>,
}

/// The headline comparison of the default planner with the best classical one on a set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Headline {
    pub best_classical: String,
    pub best_classical_time_s: f64,
    pub best_classical_action_error_m: f64,
    /// The default's fastest qualifying point no less precise than the best classical one, and
    /// its time over the best classical time.
    pub faster: Option<(String, f64)>,
    /// The default's most precise qualifying point no slower than the best classical one, and its
    /// action error over the best classical one's.
    pub more_precise: Option<(String, f64)>,
    /// ≥ 25 % faster at equal or lower action error, or ≥ 2× lower action error at equal time.
    pub met: bool,
}

/// Everything measured on one case set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SetFront {
    pub set: String,
    pub cases: usize,
    pub points: Vec<Point>,
    /// Classical planners on the front (qualifying, not dominated by another classical one).
    pub classical_front: Vec<String>,
    pub verdicts: Vec<Verdict>,
    pub headline: Option<Headline>,
    /// Per learned seed: SER_W 0 → 1 change of median time and of mean action error (relative),
    /// and whether both move monotonically with w.
    pub preference: Vec<PreferenceSweep>,
}

/// How SER_W moves one seed along its front.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PreferenceSweep {
    pub seed: String,
    /// (time at w = 1) / (time at w = 0) − 1.
    pub time_change: Option<f64>,
    /// (action error at w = 1) / (action error at w = 0) − 1.
    pub action_error_change: f64,
    pub time_monotone: bool,
    pub action_error_monotone: bool,
    pub arrival_everywhere: bool,
}

/// The three sets' fronts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fronts {
    pub seed: u64,
    pub hold_radius_m: f64,
    pub weights: Vec<f64>,
    pub learned: Vec<String>,
    pub sets: Vec<SetFront>,
}

/// The case sets, named: steady winds (the 15 evaluation winds and `steady` random cases), gusts
/// and wind steps, and model error.
pub fn sets(steady: usize, gusty: usize, model: usize, seed: u64) -> Vec<(String, Vec<Case>)> {
    let mut s = grid_cases();
    s.extend(random_cases(steady, seed));
    let limited = |cases: Vec<Case>| -> Vec<Case> {
        cases
            .into_iter()
            .map(|c| Case {
                limit_s: Some(FLIGHT_LIMIT_S),
                ..c
            })
            .collect()
    };
    vec![
        ("steady".to_string(), limited(s)),
        ("gusty".to_string(), limited(gusty_cases(gusty, seed))),
        ("model error".to_string(), limited(model_cases(model, seed))),
    ]
}

/// How long a fronts flight may take to arrive [s]: the flight profile crosses the fence in
/// seconds, so a planner still out after this has failed the case.
pub const FLIGHT_LIMIT_S: f64 = 40.0;

fn family_of(planner: &str) -> &'static str {
    if planner.starts_with("p-step") {
        "p-step"
    } else if planner.starts_with("follower") {
        "follower"
    } else {
        "learned"
    }
}

/// Fly the learned `seeds` at every preference of [`WEIGHTS`] and the `classical` planners over
/// each set.
pub fn measure(
    seeds: &[Planner],
    classical: &[String],
    sets: &[(String, Vec<Case>)],
    hold_radius_m: f64,
    seed: u64,
) -> Result<Fronts, String> {
    let mut out = Fronts {
        seed,
        hold_radius_m,
        weights: WEIGHTS.to_vec(),
        learned: seeds.iter().map(|p| p.to_string()).collect(),
        sets: Vec::new(),
    };
    // Every (planner, w) of a set is independent: fly them all in parallel, cases within serially.
    let mut runs: Vec<(Planner, f64)> = Vec::new();
    for s in seeds {
        for w in WEIGHTS {
            runs.push((s.clone(), w));
        }
    }
    for c in classical {
        runs.push((c.parse()?, 0.5));
    }
    for (name, cases) in sets {
        let summaries: Vec<Summary> = runs
            .par_iter()
            .map(|(p, w)| run(p, cases, *w, hold_radius_m))
            .collect::<Result<_, _>>()?;
        let points: Vec<Point> = summaries
            .iter()
            .map(|s| {
                let family = family_of(&s.planner);
                let seed = (family == "learned").then(|| s.planner.clone());
                Point::of(s, family, seed)
            })
            .collect();
        out.sets
            .push(judge(name, cases.len(), points, seeds.first()));
    }
    Ok(out)
}

/// The classical front, the verdicts, the headline and the preference sweeps of one set's points.
pub fn judge(name: &str, cases: usize, points: Vec<Point>, default: Option<&Planner>) -> SetFront {
    let classical: Vec<&Point> = points.iter().filter(|p| p.family != "learned").collect();
    let learned: Vec<&Point> = points.iter().filter(|p| p.family == "learned").collect();
    let front: Vec<&Point> = classical
        .iter()
        .copied()
        .filter(|p| p.qualifies && !classical.iter().any(|q| q.dominates(p)))
        .collect();
    let label = |p: &Point| format!("{} @ w {}", p.planner, p.w);
    let verdicts = front
        .iter()
        .map(|c| Verdict {
            classical: c.planner.clone(),
            dominated_by: learned
                .iter()
                .filter(|l| l.dominates(c))
                .map(|l| label(l))
                .collect(),
        })
        .collect();
    let best = front
        .iter()
        .min_by(|a, b| a.time().total_cmp(&b.time()))
        .copied();
    let default_name = default.map(|d| d.to_string());
    let mine: Vec<&Point> = learned
        .iter()
        .copied()
        .filter(|p| p.qualifies && Some(&p.planner) == default_name.as_ref())
        .collect();
    let headline = best.map(|b| {
        let faster = mine
            .iter()
            .filter(|p| p.mean_action_error_m <= b.mean_action_error_m)
            .min_by(|x, y| x.time().total_cmp(&y.time()))
            .map(|p| (label(p), p.time() / b.time()));
        let more_precise = mine
            .iter()
            .filter(|p| p.time() <= b.time())
            .min_by(|x, y| x.mean_action_error_m.total_cmp(&y.mean_action_error_m))
            .map(|p| {
                (
                    label(p),
                    p.mean_action_error_m / b.mean_action_error_m.max(1e-12),
                )
            });
        let met = faster.as_ref().is_some_and(|f| f.1 <= 0.75)
            || more_precise.as_ref().is_some_and(|m| m.1 <= 0.5);
        Headline {
            best_classical: b.planner.clone(),
            best_classical_time_s: b.time(),
            best_classical_action_error_m: b.mean_action_error_m,
            faster,
            more_precise,
            met,
        }
    });
    let mut seeds: Vec<String> = Vec::new();
    for l in &learned {
        if !seeds.contains(&l.planner) {
            seeds.push(l.planner.clone());
        }
    }
    let preference = seeds
        .iter()
        .map(|s| {
            let mut pts: Vec<&Point> = learned
                .iter()
                .copied()
                .filter(|p| &p.planner == s)
                .collect();
            pts.sort_by(|a, b| a.w.total_cmp(&b.w));
            sweep(s, &pts)
        })
        .collect();
    SetFront {
        set: name.into(),
        cases,
        classical_front: front.iter().map(|p| p.planner.clone()).collect(),
        verdicts,
        headline,
        preference,
        points,
    }
}

fn monotone(xs: &[f64]) -> bool {
    xs.windows(2).all(|w| w[1] <= w[0]) || xs.windows(2).all(|w| w[1] >= w[0])
}

fn sweep(seed: &str, pts: &[&Point]) -> PreferenceSweep {
    let times: Vec<f64> = pts.iter().map(|p| p.time()).collect();
    let errs: Vec<f64> = pts.iter().map(|p| p.mean_action_error_m).collect();
    let (first, last) = (pts.first(), pts.last());
    PreferenceSweep {
        seed: seed.into(),
        time_change: match (first, last) {
            (Some(a), Some(b)) if a.time().is_finite() && b.time().is_finite() => {
                Some(b.time() / a.time() - 1.0)
            }
            _ => None,
        },
        action_error_change: match (first, last) {
            (Some(a), Some(b)) => b.mean_action_error_m / a.mean_action_error_m.max(1e-12) - 1.0,
            _ => 0.0,
        },
        time_monotone: monotone(&times),
        action_error_monotone: monotone(&errs),
        arrival_everywhere: pts.iter().all(|p| p.arrival_rate >= 1.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pt(planner: &str, w: f64, t: f64, e: f64) -> Point {
        Point {
            planner: planner.into(),
            family: family_of(planner).into(),
            seed: None,
            w,
            arrival_rate: 1.0,
            median_time_to_arrive_s: Some(t),
            mean_action_error_m: e,
            breaches: 0,
            median_path_ratio: 1.0,
            qualifies: true,
        }
    }

    #[test]
    fn the_front_keeps_the_undominated_and_the_verdicts_name_who_beats_them() {
        let points = vec![
            pt("p-step:a", 0.5, 6.0, 0.22),
            pt("p-step:b", 0.5, 8.0, 0.10),
            pt("p-step:c", 0.5, 9.0, 0.20), // beaten by b
            pt("follower:x", 0.5, 4.0, 0.25),
            Point {
                qualifies: false,
                ..pt("follower:y", 0.5, 3.0, 0.01)
            },
            pt("models/flight", 0.0, 3.5, 0.20),
            pt("models/flight", 1.0, 7.0, 0.05),
        ];
        let default: Planner = "models/flight".parse().unwrap();
        let f = judge("steady", 10, points, Some(&default));
        assert_eq!(
            f.classical_front,
            vec!["p-step:a", "p-step:b", "follower:x"]
        );
        let v = |c: &str| {
            &f.verdicts
                .iter()
                .find(|v| v.classical == c)
                .unwrap()
                .dominated_by
        };
        assert_eq!(v("p-step:a"), &vec!["models/flight @ w 0".to_string()]);
        assert_eq!(v("p-step:b"), &vec!["models/flight @ w 1".to_string()]);
        assert_eq!(v("follower:x"), &vec!["models/flight @ w 0".to_string()]);
        let h = f.headline.unwrap();
        assert_eq!(h.best_classical, "follower:x");
        // w 0 is 12.5 % faster than the follower at lower error; w 1 is slower than it.
        let (who, ratio) = h.faster.unwrap();
        assert!(who.ends_with("w 0") && (ratio - 3.5 / 4.0).abs() < 1e-12);
        assert!(h.more_precise.unwrap().0.ends_with("w 0"));
        assert!(!h.met, "neither 25 % faster nor half the error");
        let p = &f.preference[0];
        assert!((p.time_change.unwrap() - 1.0).abs() < 1e-12);
        assert!((p.action_error_change + 0.75).abs() < 1e-12);
        assert!(p.time_monotone && p.action_error_monotone && p.arrival_everywhere);
    }

    #[test]
    fn the_grid_names_parse_as_planners() {
        let g = classical_grid();
        assert_eq!(g.len(), 3 * 5 * 4 + 5 * 4 * 3);
        for name in g {
            let p: Planner = name.parse().unwrap();
            assert!(
                flight::planner::choose(&p.policy, None, None).is_ok(),
                "{name}"
            );
        }
    }
}
