//! Multi-objective evaluation: the SER-conditioned policy (`models/ser`) swept over w and the
//! paper's fixed-weight array (`models/ser-array/wW`) flown on the evaluation grid, their fronts
//! (E[R_nav], E[R_err]) judged by two indicators — the hypervolume against a reference point that
//! discriminates (the nadir of every front compared, moved out by a tenth of the range) and the
//! expected utility over w (EUM; with the inverted generational distance to the union's
//! non-dominated set beside it) — the physical metrics per w, the Spearman check that action
//! error falls as w rises, and the in-process flight across a mid-flight SER_W change. Pure cores
//! (hypervolume, ranks, the error objective, the section text) first; loading, flying and writing
//! at the end.

use crate::experiments::eval::{self, Actor, Direction, Episode};
use crate::output::write_json;
use flight::net::Policy;
use flight::Observer;
use learn::env::{Agent, Env, EnvConfig, QuadEnv, SER_ARRAY, SER_LAMBDA};
use marq_plot::{chart, chart_in, Labels, Series};
use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The first reference point (E[R_nav], E[R_err]), fixed far below every trained agent: it does
/// not discriminate (the best single point of a front alone held 98.7 % of its hypervolume), so
/// it is kept only as a column for comparison with earlier reports. Fronts are judged against
/// [`nadir_reference`].
pub const FIXED_REFERENCE: (f64, f64) = (-300.0, -3.0);

/// How far below the nadir the judging reference sits, as a share of each objective's range.
pub const REFERENCE_MARGIN: f64 = 0.1;

/// The reference point that discriminates between fronts: the nadir (the worst value of each
/// objective over `points`, every front compared pooled) moved out by [`REFERENCE_MARGIN`] of the
/// objective's range, so every point adds to its front's hypervolume and the spread of the points,
/// not the distance to an arbitrary corner, decides.
pub fn nadir_reference(points: &[(f64, f64)]) -> (f64, f64) {
    let axis = |f: fn(&(f64, f64)) -> f64| {
        let lo = points.iter().map(f).fold(f64::INFINITY, f64::min);
        let hi = points.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
        let range = hi - lo;
        let margin = if range > 0.0 {
            REFERENCE_MARGIN * range
        } else {
            REFERENCE_MARGIN * lo.abs().max(1e-9)
        };
        lo - margin
    };
    (axis(|p| p.0), axis(|p| p.1))
}

/// Expected utility (EUM, Zintgraf et al. 2015): the mean over the preferences `ws` of the best
/// utility u_w = nav + λ·w·err any point of the front offers — what a user who picks the best
/// member for their w gets, on average over w.
pub fn expected_utility(points: &[(f64, f64)], lambda: f64, ws: &[f64]) -> f64 {
    let best = |w: f64| {
        points
            .iter()
            .map(|p| p.0 + lambda * w * p.1)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    ws.iter().map(|&w| best(w)).sum::<f64>() / ws.len().max(1) as f64
}

/// Inverted generational distance: the mean over the points of `target` (the non-dominated set of
/// every front pooled) of the distance to the nearest point of `points`, each objective divided by
/// `scale` (its range over the pool). 0: the front covers the target.
pub fn igd(points: &[(f64, f64)], target: &[(f64, f64)], scale: (f64, f64)) -> f64 {
    let d = |a: &(f64, f64), b: &(f64, f64)| {
        (((a.0 - b.0) / scale.0).powi(2) + ((a.1 - b.1) / scale.1).powi(2)).sqrt()
    };
    target
        .iter()
        .map(|t| points.iter().map(|p| d(t, p)).fold(f64::INFINITY, f64::min))
        .sum::<f64>()
        / target.len().max(1) as f64
}

/// The conditioned policy's sweep: w = 0, 0.1, …, 1.
pub fn sweep() -> Vec<f64> {
    (0..=10).map(|i| i as f64 / 10.0).collect()
}

// ---------------------------------------------------------------------------------------------
// Pure cores

/// Hypervolume dominated by `points` (both objectives maximised) and bounded by `reference`: the
/// area of the union of the rectangles [ref, p]. Points not strictly better than the reference on
/// both axes add nothing.
pub fn hypervolume(points: &[(f64, f64)], reference: (f64, f64)) -> f64 {
    let mut ps: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|p| p.0 > reference.0 && p.1 > reference.1)
        .collect();
    // Sweep by the first objective descending; each point adds the strip above the best second
    // objective seen so far.
    ps.sort_by(|a, b| b.0.total_cmp(&a.0).then(b.1.total_cmp(&a.1)));
    let (mut hv, mut best_y) = (0.0, reference.1);
    for (x, y) in ps {
        if y > best_y {
            hv += (x - reference.0) * (y - best_y);
            best_y = y;
        }
    }
    hv
}

/// Indices of the points no other point dominates (≥ on both, > on one).
pub fn non_dominated(points: &[(f64, f64)]) -> Vec<usize> {
    (0..points.len())
        .filter(|&i| {
            let p = points[i];
            !points
                .iter()
                .any(|q| q.0 >= p.0 && q.1 >= p.1 && (q.0 > p.0 || q.1 > p.1))
        })
        .collect()
}

/// Ranks 1…n, ties sharing their mean rank.
fn ranks(xs: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..xs.len()).collect();
    idx.sort_by(|&a, &b| xs[a].total_cmp(&xs[b]));
    let mut r = vec![0.0; xs.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && xs[idx[j + 1]] == xs[idx[i]] {
            j += 1;
        }
        let mean = (i + j) as f64 / 2.0 + 1.0;
        for k in i..=j {
            r[idx[k]] = mean;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rank correlation (Pearson of the tie-averaged ranks); NaN when either side is constant.
pub fn spearman(xs: &[f64], ys: &[f64]) -> f64 {
    let (rx, ry) = (ranks(xs), ranks(ys));
    let n = rx.len() as f64;
    let (mx, my) = (rx.iter().sum::<f64>() / n, ry.iter().sum::<f64>() / n);
    let cov: f64 = rx.iter().zip(&ry).map(|(a, b)| (a - mx) * (b - my)).sum();
    let vx: f64 = rx.iter().map(|a| (a - mx).powi(2)).sum();
    let vy: f64 = ry.iter().map(|b| (b - my).powi(2)).sum();
    cov / (vx * vy).sqrt()
}

/// Σ_t R_err of an episode from its raw action errors: the leaky state e ← e_raw + α·e′ the
/// observer keeps, R_err = −‖e‖² per step. (The observer measures on clipped positions; they only
/// differ from these at the clip bounds, which the evaluation episodes do not reach.)
pub fn episode_err(action_errors: &[[f64; 3]], alpha: f64) -> f64 {
    let mut e = Vector3::zeros();
    action_errors
        .iter()
        .map(|raw| {
            e = Vector3::from(*raw) + alpha * e;
            -e.norm_squared()
        })
        .sum()
}

/// An episode that ends farther than this from the goal [m] has flown off (the simulator has no
/// ground or walls to stop it, so its Σ R_nav is unbounded: −10⁸ after a 3 km drift).
pub const DIVERGED_M: f64 = 5.0;

/// The cases (grid order) on which no episode of any of `runs` flew off: the case set the fronts
/// are measured on, the same for every point of both fronts.
pub fn common_cases(runs: &[&[Episode]]) -> Vec<bool> {
    let n = runs.iter().map(|r| r.len()).max().unwrap_or(0);
    (0..n)
        .map(|i| {
            runs.iter()
                .all(|r| r.get(i).is_some_and(|e| e.final_distance < DIVERGED_M))
        })
        .collect()
}

/// One policy at one preference, over the evaluation cases.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Point {
    pub w: f64,
    /// Mean over the front's cases ([`common_cases`]) of Σ R_nav (the paper's evaluation reward).
    pub nav: f64,
    /// Mean over the front's cases of Σ R_err.
    pub err: f64,
    /// Mean over the front's cases of u_w = nav + λ·w·err.
    pub utility: f64,
    pub distance_travelled: f64,
    pub smoothness: f64,
    /// Mean ‖p_{t+1} − (p_t + Δ)‖ over all steps of the front's cases [mm].
    pub action_error_mm: f64,
    /// Over all 15 cases: the means of Σ R_nav and Σ R_err, the converged count, the flown-off count.
    pub grid_nav: f64,
    pub grid_err: f64,
    pub converged: usize,
    pub diverged: usize,
    pub cases: usize,
    /// Per case (grid order: x, z, xyz × 5 magnitudes): Σ R_nav, and the final distance to the goal [m].
    pub case_nav: Vec<f64>,
    pub case_final_distance: Vec<f64>,
}

/// The point of `episodes` flown at `w`; the front's coordinates over the cases `keep` marks.
pub fn point(w: f64, episodes: &[Episode], alpha: f64, keep: &[bool]) -> Point {
    let kept: Vec<&Episode> = episodes
        .iter()
        .zip(keep)
        .filter(|(_, &k)| k)
        .map(|(e, _)| e)
        .collect();
    let mean = |eps: &[&Episode], f: &dyn Fn(&Episode) -> f64| {
        eps.iter().map(|e| f(e)).sum::<f64>() / eps.len().max(1) as f64
    };
    let all: Vec<&Episode> = episodes.iter().collect();
    let nav = mean(&kept, &|e| e.reward);
    let err = mean(&kept, &|e| episode_err(&e.action_errors, alpha));
    let steps: usize = kept.iter().map(|e| e.action_errors.len()).sum();
    let err_sum: f64 = kept
        .iter()
        .flat_map(|e| &e.action_errors)
        .map(|a| Vector3::from(*a).norm())
        .sum();
    Point {
        w,
        nav,
        err,
        utility: nav + SER_LAMBDA * w * err,
        distance_travelled: mean(&kept, &|e| e.distance_travelled),
        smoothness: mean(&kept, &|e| e.smoothness),
        action_error_mm: 1e3 * err_sum / steps.max(1) as f64,
        grid_nav: mean(&all, &|e| e.reward),
        grid_err: mean(&all, &|e| episode_err(&e.action_errors, alpha)),
        converged: episodes.iter().filter(|e| e.converged).count(),
        diverged: episodes
            .iter()
            .filter(|e| e.final_distance >= DIVERGED_M)
            .count(),
        cases: episodes.len(),
        case_nav: episodes.iter().map(|e| e.reward).collect(),
        case_final_distance: episodes.iter().map(|e| e.final_distance).collect(),
    }
}

/// Flown episodes of one policy at one w.
pub type Run = (f64, Vec<Episode>);

/// Points of `runs` on the case set `keep`.
pub fn points(runs: &[Run], keep: &[bool]) -> Vec<Point> {
    runs.iter()
        .map(|(w, eps)| point(*w, eps, alpha(), keep))
        .collect()
}

/// A set of policies' evaluated points and what they cost.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Front {
    pub name: String,
    pub points: Vec<Point>,
    /// Against the measurement's judging reference (`Pareto::reference`).
    pub hypervolume: f64,
    /// Against [`FIXED_REFERENCE`], the earlier reports' bar.
    #[serde(default)]
    pub hypervolume_fixed: f64,
    /// The largest share of `hypervolume` one point alone covers (1: one point is the whole front).
    #[serde(default)]
    pub best_point_share: f64,
    /// EUM over [`sweep`]'s w with the measurement's λ.
    #[serde(default)]
    pub expected_utility: f64,
    /// IGD to the non-dominated set of every front of the measurement.
    #[serde(default)]
    pub igd: f64,
    /// Indices into `points` of the non-dominated ones.
    pub non_dominated: Vec<usize>,
    /// Training wall time [s], summed over the policies, from the model cards.
    pub train_wall_s: f64,
    /// Training env steps, summed over the policies.
    pub train_steps: u64,
    pub policies: usize,
    /// Wall time of this evaluation [s].
    pub eval_wall_s: f64,
}

impl Front {
    pub fn new(name: &str, points: Vec<Point>, train: &[(f64, u64)], eval_wall_s: f64) -> Self {
        let xy: Vec<(f64, f64)> = points.iter().map(|p| (p.nav, p.err)).collect();
        Front {
            name: name.into(),
            hypervolume: hypervolume(&xy, FIXED_REFERENCE),
            hypervolume_fixed: hypervolume(&xy, FIXED_REFERENCE),
            best_point_share: 1.0,
            expected_utility: expected_utility(&xy, SER_LAMBDA, &sweep()),
            igd: 0.0,
            non_dominated: non_dominated(&xy),
            points,
            train_wall_s: train.iter().map(|t| t.0).sum(),
            train_steps: train.iter().map(|t| t.1).sum(),
            policies: train.len(),
            eval_wall_s,
        }
    }

    /// The front's (E[R_nav], E[R_err]) coordinates.
    pub fn xy(&self) -> Vec<(f64, f64)> {
        self.points.iter().map(|p| (p.nav, p.err)).collect()
    }

    /// Judge against `reference`, λ and the pooled non-dominated `target` (scaled by `scale`).
    pub fn judge(
        &mut self,
        reference: (f64, f64),
        lambda: f64,
        target: &[(f64, f64)],
        scale: (f64, f64),
    ) {
        let xy = self.xy();
        self.hypervolume = hypervolume(&xy, reference);
        self.best_point_share = xy
            .iter()
            .map(|p| hypervolume(&[*p], reference))
            .fold(0.0, f64::max)
            / self.hypervolume.max(1e-300);
        self.expected_utility = expected_utility(&xy, lambda, &sweep());
        self.igd = igd(&xy, target, scale);
    }

    /// Spearman ρ of w against mean action error (negative: more conservative with w).
    pub fn spearman_action_error(&self) -> f64 {
        let w: Vec<f64> = self.points.iter().map(|p| p.w).collect();
        let e: Vec<f64> = self.points.iter().map(|p| p.action_error_mm).collect();
        spearman(&w, &e)
    }
}

/// The in-process flight across a preference change (sil --demo's 0.5 → 0.9 at halfway).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Flight {
    pub wind: [f64; 3],
    pub w_before: f64,
    pub w_after: f64,
    pub switch_step: usize,
    /// Per RL step: ‖p_{t+1} − (p_t + Δ)‖ [mm] and the preference in force.
    pub action_error_mm: Vec<f64>,
    pub w: Vec<f64>,
    /// Per RL step: the commanded displacement Δ [m].
    pub delta: Vec<[f64; 3]>,
    /// max_axis |Δ_t − Δ_{t−1}| at the switch, and the largest elsewhere [m].
    pub switch_change_m: f64,
    pub max_other_change_m: f64,
    /// What one step allows per axis [m] (the action bound).
    pub step_bound_m: f64,
    /// Mean action error over the 20 steps before and after the switch [mm] (the same flight
    /// continued at w_before for comparison: `counterfactual_after_mm`).
    pub before_mm: f64,
    pub after_mm: f64,
    pub counterfactual_after_mm: f64,
    /// Per RL step, the same flight kept at w_before [mm].
    #[serde(default)]
    pub counterfactual_action_error_mm: Vec<f64>,
    /// Mean over the flight's states of max_axis |Δ(s, w_after) − Δ(s, w_before)| [mm]: how much
    /// the preference alone moves the command (0 for a policy that ignores its w input).
    #[serde(default)]
    pub w_sensitivity_mm: f64,
}

/// RL steps either side of the SER_W switch that the before/after means cover.
pub const FLIGHT_WINDOW: usize = 20;

/// The demo's switch point: halfway from the start x = 2 m to the goal x = 0.
pub const HALFWAY_X: f64 = 1.0;

/// Everything `policy pareto` measured.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Pareto {
    /// The evaluation cases the fronts are measured on (no policy of either front flew off).
    pub front_cases: Vec<String>,
    /// The judging reference ([`nadir_reference`] of every front's points).
    pub reference: (f64, f64),
    pub lambda: f64,
    /// models/ser (seed 0, the shipped default) and the array.
    pub conditioned: Front,
    pub array: Front,
    /// Further seeds of the conditioned policy (models/ser-seedN), same cases and reference.
    #[serde(default)]
    pub seeds: Vec<Front>,
    /// Further seeds of the array (models/ser-array-seedN), same cases and reference.
    #[serde(default)]
    pub array_seeds: Vec<Front>,
    /// Conditioned HV / array HV (`None` when the array's is 0).
    pub hv_ratio: Option<f64>,
    /// Conditioned EUM − array EUM (positive: the conditioned front serves the average user better).
    #[serde(default)]
    pub eum_difference: Option<f64>,
    /// `None` when a side is constant (JSON has no NaN).
    pub spearman_conditioned: Option<f64>,
    pub spearman_array: Option<f64>,
    /// One single-objective agent's training wall time for the 3× bar (models/dist-err), if shipped.
    pub single_objective_wall_s: Option<f64>,
    pub flight: Option<Flight>,
}

/// The markdown section for docs/results.md.
pub fn render_section(p: &Pareto) -> String {
    let mut s = String::new();
    s.push_str("## Multi-objective: SER-conditioned policy vs the fixed-weight array\n\n");
    s.push_str(&format!(
        "Utility u_w = R_nav + λ·w·R_err with λ = {}; w = SER_W weighs the action error (w = 0: navigation alone). \
         Each point: mean of the episode sums over the evaluation cases on which no policy of either front flew off \
         (final distance ≥ {} m; {} of 15 cases kept, left out: {}); the full-grid means are in the grid columns. \
         The fronts are judged together: hypervolume against the nadir of all their points moved out by a tenth of each range, \
         reference (E[R_nav], E[R_err]) = ({:.2}, {:.4}); EUM, the mean over w = 0, 0.1, …, 1 of the best u_w a member offers \
         (higher is better); IGD, the mean distance in range-scaled objectives from the pooled non-dominated points to the nearest \
         point of the front (0: it covers them). \"best point\": the share of the front's hypervolume its best single point covers \
         alone (1: one point is the whole front). The earlier fixed reference (−300, −3) is kept as a column: there a single point \
         held nearly all of a front's hypervolume, so it could not tell fronts apart.\n\n",
        p.lambda,
        DIVERGED_M,
        p.front_cases.len(),
        {
            let left: Vec<String> = (0..15).map(case_name).filter(|c| !p.front_cases.contains(c)).collect();
            if left.is_empty() { "none".to_string() } else { left.join(", ") }
        },
        p.reference.0,
        p.reference.1
    ));
    s.push_str("| front | policies | train steps | train wall [s] | eval wall [s] | hypervolume | best point | EUM | IGD | hypervolume at (−300, −3) | Spearman ρ(w, action error) |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
    let seed_rows: Vec<(&Front, Option<f64>)> = p
        .seeds
        .iter()
        .chain(&p.array_seeds)
        .map(|f| (f, finite(f.spearman_action_error())))
        .collect();
    for (f, rho) in [
        (&p.conditioned, p.spearman_conditioned),
        (&p.array, p.spearman_array),
    ]
    .into_iter()
    .chain(seed_rows)
    {
        s.push_str(&format!(
            "| {} | {} | {} | {:.0} | {:.1} | {:.3} | {:.2} | {:.2} | {:.3} | {:.2} | {} |\n",
            f.name,
            f.policies,
            f.train_steps,
            f.train_wall_s,
            f.eval_wall_s,
            f.hypervolume,
            f.best_point_share,
            f.expected_utility,
            f.igd,
            f.hypervolume_fixed,
            opt(rho, 2)
        ));
    }
    s.push_str(&format!(
        "\nConditioned / array hypervolume: {} (models/ser; bar ≥ 0.9); conditioned − array EUM: {}",
        opt(p.hv_ratio, 3),
        opt(p.eum_difference, 2)
    ));
    for f in &p.seeds {
        s.push_str(&format!(
            "; {}: {}",
            f.name,
            opt(finite(f.hypervolume / p.array.hypervolume), 3)
        ));
    }
    if !p.array_seeds.is_empty() {
        let hv: Vec<f64> = std::iter::once(p.array.hypervolume)
            .chain(p.array_seeds.iter().map(|f| f.hypervolume))
            .collect();
        let mean = hv.iter().sum::<f64>() / hv.len() as f64;
        s.push_str(&format!(
            ". Against the mean hypervolume of the {} array seeds ({mean:.1}): {}",
            hv.len(),
            std::iter::once(&p.conditioned)
                .chain(&p.seeds)
                .map(|f| format!("{:.3}", f.hypervolume / mean))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    s.push('.');
    if let Some(single) = p.single_objective_wall_s {
        s.push_str(&format!(
            " Training wall times from the cards, which depend on what else ran at the time (the bar's figure is the \
             back-to-back measurement below): conditioned {:.0} s, array members {:.0} s on average, models/dist-err {single:.0} s.",
            p.conditioned.train_wall_s,
            p.array.train_wall_s / p.array.policies.max(1) as f64
        ));
    }
    s.push_str("\n\n");
    if !p.seeds.is_empty() {
        s.push_str(&seed_spread(p));
    }
    for f in [&p.conditioned, &p.array]
        .into_iter()
        .chain(&p.seeds)
        .chain(&p.array_seeds)
    {
        s.push_str(&format!("**{}**\n\n", f.name));
        s.push_str("| w | E[R_nav] | E[R_err] | u_w | distance [m] | smoothness | action error [mm] | converged (of 15) | flew off | grid E[R_nav] | front |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
        for (i, q) in f.points.iter().enumerate() {
            s.push_str(&format!(
                "| {:.2} | {:.2} | {:.4} | {:.2} | {:.2} | {:.2} | {:.1} | {} | {} | {:.3e} | {} |\n",
                q.w,
                q.nav,
                q.err,
                q.utility,
                q.distance_travelled,
                q.smoothness,
                q.action_error_mm,
                q.converged,
                q.diverged,
                q.grid_nav,
                if f.non_dominated.contains(&i) {
                    "●"
                } else {
                    ""
                }
            ));
        }
        s.push('\n');
    }
    if let Some(fl) = &p.flight {
        s.push_str(&format!(
            "**SER_W change mid-flight** (in-process env, wind ({}, {}, {}) N, w {} → {} at step {}, once the vehicle is halfway along x as in \
             `sil --demo`): mean action error {:.1} mm in the {win} steps before, {:.1} mm in the {win} after (the same flight kept at w = {}: {:.1} mm). \
             Largest per-axis change of the commanded Δ at the switch {:.1} mm, at any other step up to {:.1} mm (|Δ| ≤ {:.0} mm per axis, \
             so consecutive commands may differ by up to {:.0} mm). On the flight's states, w = {} instead of {} moves the \
             commanded Δ by {:.1} mm (mean of the largest axis).\n\n",
            fl.wind[0], fl.wind[1], fl.wind[2], fl.w_before, fl.w_after, fl.switch_step,
            fl.before_mm, fl.after_mm, fl.w_before, fl.counterfactual_after_mm,
            1e3 * fl.switch_change_m, 1e3 * fl.max_other_change_m, 1e3 * fl.step_bound_m, 2e3 * fl.step_bound_m,
            fl.w_after, fl.w_before, fl.w_sensitivity_mm,
            win = FLIGHT_WINDOW.min(fl.switch_step),
        ));
    }
    s.push_str("Figures: `figures/pareto.png` (both fronts), `figures/ser_w_flight.png` (action error across the SER_W change). Data: `data/pareto.json`. Regenerate with `policy pareto`.\n");
    s
}

// ---------------------------------------------------------------------------------------------
// Flying

/// A preference-conditioned policy flown at a fixed w: the observation's last entry is replaced.
pub struct AtPreference<'a> {
    pub policy: &'a mut Policy,
    pub w: f32,
    buf: Vec<f32>,
}

impl<'a> AtPreference<'a> {
    pub fn new(policy: &'a mut Policy, w: f64) -> Self {
        AtPreference {
            policy,
            w: w as f32,
            buf: Vec::new(),
        }
    }
}

impl Actor for AtPreference<'_> {
    fn reset(&mut self) {
        self.policy.reset();
    }
    fn act(&mut self, obs: &[f32]) -> [f32; 4] {
        self.buf.clear();
        self.buf.extend_from_slice(obs);
        if let Some(last) = self.buf.last_mut() {
            *last = self.w;
        }
        let a = self.policy.act(&self.buf);
        std::array::from_fn(|i| a.get(i).copied().unwrap_or(0.0))
    }
}

fn alpha() -> f64 {
    Observer::new(flight::Layout::Extended, Vector3::zeros()).alpha
}

/// The conditioned policy (model dir `dir`) at each w of `ws`, on the evaluation grid (in
/// parallel over w, one loaded copy each).
pub fn evaluate_conditioned(dir: &Path, ws: &[f64]) -> Result<Vec<Run>, String> {
    ws.par_iter()
        .map(|&w| {
            let mut p = load(dir, Agent::Ser)?;
            Ok((w, eval::grid(Agent::Ser, &mut AtPreference::new(&mut p, w))))
        })
        .collect()
}

/// The array: each fixed-weight policy (w, model dir) at its own w.
pub fn evaluate_array(dirs: &[(f64, PathBuf)]) -> Result<Vec<Run>, String> {
    dirs.par_iter()
        .map(|(w, dir)| {
            let agent = Agent::SerFixed((w * 100.0).round() as u8);
            let mut p = load(dir, agent)?;
            Ok((*w, eval::grid(agent, &mut p)))
        })
        .collect()
}

/// Fly the evaluation start with `w_before` for the first half and `w_after` for the second.
pub fn flight(policy: &mut Policy, wind: Vector3<f64>, w_before: f64, w_after: f64) -> Flight {
    let mut run = |w_after: f64| {
        let cfg = EnvConfig::evaluation(Agent::Ser, wind);
        let steps = cfg.episode_steps as usize;
        let bound = cfg.autopilot.executor.delta_m;
        let mut env = QuadEnv::new(cfg);
        let p = &mut *policy;
        p.reset();
        env.observer_mut().preference = w_before;
        let mut obs = env.reset();
        let (mut err, mut ws, mut delta): (Vec<f64>, Vec<f64>, Vec<[f64; 3]>) =
            (vec![], vec![], vec![]);
        let mut switch = None;
        let mut sens = vec![];
        for t in 0..steps {
            // As the demo: switch once the vehicle is halfway along x (the start is x = 2, the
            // goal x = 0), or half the episode if it never gets there. As the autopilot applies
            // SER_W, the next observation carries the new w.
            let halfway = env.world().state.pos.x < HALFWAY_X;
            if switch.is_none() && (halfway || t == steps / 2) {
                switch = Some(t);
                env.observer_mut().preference = w_after;
                if let Some(last) = obs.last_mut() {
                    *last = w_after as f32;
                }
            }
            ws.push(env.observer_mut().preference);
            // What w alone does here: the commanded Δ for this state at the other preference.
            let mut other = obs.clone();
            if let Some(last) = other.last_mut() {
                *last = if switch.is_some() { w_before } else { w_after } as f32;
            }
            let a_other = p.act(&other);
            let a = p.act(&obs);
            sens.push(
                (0..3)
                    .map(|k| {
                        (a[k].clamp(-1.0, 1.0) - a_other[k].clamp(-1.0, 1.0)).abs() as f64
                            * bound
                            * 1e3
                    })
                    .fold(0.0, f64::max),
            );
            let (s, info) = env.step_full(&a);
            err.push(1e3 * info.outcome.error().norm());
            delta.push(info.action.delta.into());
            obs = s.obs;
        }
        (err, ws, delta, bound, switch.unwrap_or(steps / 2), sens)
    };
    let (err, ws, delta, bound, switch, sens) = run(w_after);
    // Deterministic: the same flight kept at w_before is identical up to the switch.
    let (cf, ..) = run(w_before);
    let change = |t: usize| -> f64 {
        (0..3)
            .map(|k| (delta[t][k] - delta[t - 1][k]).abs())
            .fold(0.0, f64::max)
    };
    let mean = |xs: &[f64]| xs.iter().sum::<f64>() / xs.len().max(1) as f64;
    let win = FLIGHT_WINDOW.min(switch);
    Flight {
        wind: wind.into(),
        w_before,
        w_after,
        switch_step: switch,
        switch_change_m: change(switch),
        max_other_change_m: (1..delta.len())
            .filter(|&t| t != switch)
            .map(change)
            .fold(0.0, f64::max),
        step_bound_m: bound,
        before_mm: mean(&err[switch - win..switch]),
        after_mm: mean(&err[switch..switch + win]),
        counterfactual_after_mm: mean(&cf[switch..switch + win]),
        counterfactual_action_error_mm: cf.clone(),
        w_sensitivity_mm: mean(&sens),
        action_error_mm: err,
        w: ws,
        delta,
    }
}

// ---------------------------------------------------------------------------------------------
// I/O: models in, data and figures out

/// `models/ser-array/wW.WW`, for each weight of the array.
pub fn array_dirs(models: &Path) -> Vec<(f64, PathBuf)> {
    array_dirs_at(models, "ser-array")
}

/// `models/<name>/wW.WW`, for each weight of the array.
pub fn array_dirs_at(models: &Path, name: &str) -> Vec<(f64, PathBuf)> {
    SER_ARRAY
        .iter()
        .map(|&p| {
            let w = p as f64 / 100.0;
            (w, models.join(name).join(format!("w{w:.2}")))
        })
        .collect()
}

fn load(dir: &Path, agent: Agent) -> Result<Policy, String> {
    let p = Policy::load(dir).map_err(|e| {
        format!(
            "{}: {e}; train it with `policy train --agent {} --out {}`",
            dir.display(),
            agent.name(),
            dir.display()
        )
    })?;
    if p.card().obs_dim != agent.layout().dim() {
        return Err(format!(
            "{}: obs_dim {} but {} takes {}",
            dir.display(),
            p.card().obs_dim,
            agent.name(),
            agent.layout().dim()
        ));
    }
    // Utilities and fronts are only comparable at one scale: a model trained with another λ
    // (SER_LAMBDA) would be scored with the wrong u_w.
    let err = agent.weights().err;
    if (p.card().reward.err as f64 - err).abs() > 1e-4 * err.max(1.0) {
        return Err(format!(
            "{}: trained with err weight {} but {} at λ = {SER_LAMBDA} uses {err}; retrain it with `policy train --agent {} --out {}`",
            dir.display(),
            p.card().reward.err,
            agent.name(),
            agent.name(),
            dir.display()
        ));
    }
    Ok(p)
}

/// "xyz +0.150" for case `i` of the grid.
pub fn case_name(i: usize) -> String {
    let d = Direction::ALL[i / 5];
    format!("{} {:+.3}", d.name(), d.magnitudes()[i % 5])
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

fn opt(x: Option<f64>, digits: usize) -> String {
    x.map_or("n/a".into(), |v| format!("{v:.digits$}"))
}

/// Load both, evaluate, fly the SER_W change.
pub fn run(models: &Path) -> Result<Pareto, String> {
    let ser_dir = models.join(Agent::Ser.name());
    let mut ser = load(&ser_dir, Agent::Ser)?;
    let dirs = array_dirs(models);
    let array: Vec<Policy> = dirs
        .iter()
        .map(|(w, d)| load(d, Agent::SerFixed((w * 100.0).round() as u8)))
        .collect::<Result<_, _>>()?;
    let t0 = Instant::now();
    let cruns = evaluate_conditioned(&ser_dir, &sweep())?;
    let cwall = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let aruns = evaluate_array(&dirs)?;
    let awall = t1.elapsed().as_secs_f64();
    // Further seeds of the conditioned policy (models/ser-seedN), for the spread.
    let extra: Vec<(u64, PathBuf)> = (1..10)
        .map(|s| (s, models.join(format!("{}-seed{s}", Agent::Ser.name()))))
        .filter(|(_, d)| d.join("card.json").exists())
        .collect();
    let sruns: Vec<Vec<Run>> = extra
        .iter()
        .map(|(_, d)| evaluate_conditioned(d, &sweep()))
        .collect::<Result<_, _>>()?;
    let all: Vec<&[Episode]> = cruns
        .iter()
        .chain(&aruns)
        .chain(sruns.iter().flatten())
        .map(|r| &r.1[..])
        .collect();
    // Further seeds of the array (models/ser-array-seedN/wW, all five members).
    let extra_arrays: Vec<(u64, Vec<(f64, PathBuf)>)> = (1..10)
        .map(|s| (s, array_dirs_at(models, &format!("ser-array-seed{s}"))))
        .filter(|(_, d)| d.iter().all(|(_, d)| d.join("card.json").exists()))
        .collect();
    let xruns: Vec<Vec<Run>> = extra_arrays
        .iter()
        .map(|(_, d)| evaluate_array(d))
        .collect::<Result<_, _>>()?;
    let all: Vec<&[Episode]> = all
        .into_iter()
        .chain(xruns.iter().flatten().map(|r| &r.1[..]))
        .collect();
    let keep = common_cases(&all);
    let (cpoints, apoints) = (points(&cruns, &keep), points(&aruns, &keep));
    let array_seeds: Vec<Front> = extra_arrays
        .iter()
        .zip(&xruns)
        .map(|((s, dirs), runs)| {
            let train: Vec<(f64, u64)> = dirs
                .iter()
                .filter_map(|(w, d)| load(d, Agent::SerFixed((w * 100.0).round() as u8)).ok())
                .map(|p| (p.card().train_wall_s, p.card().steps))
                .collect();
            Front::new(
                &format!("array seed {s} (models/ser-array-seed{s})"),
                points(runs, &keep),
                &train,
                0.0,
            )
        })
        .collect();
    let seeds: Vec<Front> = extra
        .iter()
        .zip(&sruns)
        .map(|((s, d), runs)| {
            let card = load(d, Agent::Ser).map(|p| (p.card().train_wall_s, p.card().steps));
            let train = card.map(|c| vec![c]).unwrap_or_default();
            Front::new(
                &format!("conditioned seed {s} (models/ser-seed{s})"),
                points(runs, &keep),
                &train,
                0.0,
            )
        })
        .collect();
    let conditioned = Front::new(
        "conditioned (models/ser)",
        cpoints,
        &[(ser.card().train_wall_s, ser.card().steps)],
        cwall,
    );
    let atrain: Vec<(f64, u64)> = array
        .iter()
        .map(|p| (p.card().train_wall_s, p.card().steps))
        .collect();
    let mut array_front = Front::new("array (models/ser-array)", apoints, &atrain, awall);
    let (mut conditioned, mut seeds, mut array_seeds) = (conditioned, seeds, array_seeds);
    let reference = judge_all(
        std::iter::once(&mut conditioned)
            .chain(std::iter::once(&mut array_front))
            .chain(seeds.iter_mut())
            .chain(array_seeds.iter_mut())
            .collect(),
        SER_LAMBDA,
    );
    let single = Policy::load(&models.join(Agent::DistErr.name()))
        .ok()
        .map(|p| p.card().train_wall_s);
    Ok(Pareto {
        front_cases: keep
            .iter()
            .enumerate()
            .filter(|(_, &k)| k)
            .map(|(i, _)| case_name(i))
            .collect(),
        reference,
        lambda: SER_LAMBDA,
        hv_ratio: finite(conditioned.hypervolume / array_front.hypervolume),
        eum_difference: finite(conditioned.expected_utility - array_front.expected_utility),
        spearman_conditioned: finite(conditioned.spearman_action_error()),
        spearman_array: finite(array_front.spearman_action_error()),
        conditioned,
        array: array_front,
        seeds,
        array_seeds,
        single_objective_wall_s: single,
        flight: Some(flight(&mut ser, Vector3::repeat(0.075), 0.5, 0.9)),
    })
}

impl Pareto {
    /// Judge the fronts of this measurement again (for measurements filed before the judging
    /// reference and EUM existed, whose points are all that is needed).
    pub fn rejudge(&mut self) {
        let mut fronts = vec![&mut self.conditioned, &mut self.array];
        fronts.extend(self.seeds.iter_mut());
        fronts.extend(self.array_seeds.iter_mut());
        self.reference = judge_all(fronts, self.lambda);
        self.hv_ratio = finite(self.conditioned.hypervolume / self.array.hypervolume);
        self.eum_difference =
            finite(self.conditioned.expected_utility - self.array.expected_utility);
    }
}

/// Judge every front of one measurement together: the reference is the nadir of all their
/// points, the IGD target their pooled non-dominated set. Returns the reference.
pub fn judge_all(mut fronts: Vec<&mut Front>, lambda: f64) -> (f64, f64) {
    let pool: Vec<(f64, f64)> = fronts.iter().flat_map(|f| f.xy()).collect();
    let reference = nadir_reference(&pool);
    let target: Vec<(f64, f64)> = non_dominated(&pool).into_iter().map(|i| pool[i]).collect();
    let range = |f: fn(&(f64, f64)) -> f64| {
        let lo = pool.iter().map(f).fold(f64::INFINITY, f64::min);
        let hi = pool.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
        (hi - lo).max(1e-12)
    };
    let scale = (range(|p| p.0), range(|p| p.1));
    for f in fronts.iter_mut() {
        f.judge(reference, lambda, &target, scale);
    }
    reference
}

/// Writes `data/pareto.json`, `figures/pareto.png` and `figures/ser_w_flight.png` under `out`.
pub fn write(p: &Pareto, out: &Path) -> Result<(), String> {
    write_json(&out.join("data").join("pareto.json"), p)?;
    // The same measurement filed under its λ: runs at other scales (SER_LAMBDA changed, models
    // retrained with scripts/train-ser.sh) accumulate into the λ sweep of docs/results.md.
    write_json(
        &out.join("data").join(SWEEP_DIR).join(sweep_file(p.lambda)),
        p,
    )?;
    let figs = out.join("figures");
    std::fs::create_dir_all(&figs).map_err(|e| format!("{}: {e}", figs.display()))?;
    let pts = |f: &Front| -> Vec<(f64, f64)> { f.points.iter().map(|q| (q.nav, q.err)).collect() };
    let mut series = vec![
        Series::line_dots(
            format!("conditioned, w = 0…1 (HV {:.1})", p.conditioned.hypervolume),
            pts(&p.conditioned),
        ),
        Series::line_dots(
            format!(
                "array, W = 0, .25, .5, .75, 1 (HV {:.1})",
                p.array.hypervolume
            ),
            pts(&p.array),
        ),
    ];
    for f in p.seeds.iter().chain(&p.array_seeds) {
        series.push(Series::dots(
            format!("{} (HV {:.1})", f.name, f.hypervolume),
            pts(f),
        ));
    }
    // Room above the points for the legend (drawn top right).
    let all: Vec<(f64, f64)> = series.iter().flat_map(|s| s.points.clone()).collect();
    let span = |v: Vec<f64>| {
        let (lo, hi) = v
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        (lo, (hi - lo).max(1e-9))
    };
    let (x0, dx) = span(all.iter().map(|p| p.0).collect());
    let (y0, dy) = span(all.iter().map(|p| p.1).collect());
    chart_in(
        &figs.join("pareto.png"),
        &Labels {
            title: "Fronts on the evaluation grid (maximise both)",
            x: "E[Σ R_nav]",
            y: "E[Σ R_err]",
        },
        &series,
        Some((
            (x0 - 0.05 * dx, x0 + 1.05 * dx),
            (y0 - 0.05 * dy, y0 + 1.6 * dy),
        )),
    )
    .map_err(|e| e.0)?;
    if let Some(fl) = &p.flight {
        let t = |v: &[f64]| -> Vec<(f64, f64)> {
            v.iter().enumerate().map(|(i, &y)| (i as f64, y)).collect()
        };
        let delta_mm: Vec<f64> = fl
            .delta
            .iter()
            .map(|d| 1e3 * Vector3::from(*d).norm())
            .collect();
        chart(
            &figs.join("ser_w_flight.png"),
            &Labels {
                title: &format!(
                    "SER_W {} → {} at step {} (wind 0.075 N xyz)",
                    fl.w_before, fl.w_after, fl.switch_step
                ),
                x: "RL step (2 s each)",
                y: "[mm]",
            },
            &[
                Series::line("action error |p(t+1) - (p(t) + Δ)|", t(&fl.action_error_mm)),
                Series::line(
                    format!("action error, the same flight kept at w = {}", fl.w_before),
                    t(&fl.counterfactual_action_error_mm),
                ),
                Series::line("commanded |Δ|", t(&delta_mm)),
                Series::line(
                    "SER_W × 100",
                    fl.w.iter()
                        .enumerate()
                        .map(|(i, w)| (i as f64, 100.0 * w))
                        .collect(),
                ),
            ],
        )
        .map_err(|e| e.0)?;
    }
    Ok(())
}

/// Mean action error per w over the conditioned seeds: each seed's value, the mean and the sample
/// standard deviation, and each seed's ρ, so the trend can be read against the spread.
fn seed_spread(p: &Pareto) -> String {
    let fronts: Vec<&Front> = std::iter::once(&p.conditioned).chain(&p.seeds).collect();
    let mut s = format!(
        "**Action error [mm] per w across the {} conditioned seeds**\n\n| w | {} | mean | sd |\n|---|{}---|---|\n",
        fronts.len(),
        (0..fronts.len()).map(|i| format!("seed {i}")).collect::<Vec<_>>().join(" | "),
        "---|".repeat(fronts.len())
    );
    for (i, q) in p.conditioned.points.iter().enumerate() {
        let v: Vec<f64> = fronts
            .iter()
            .filter_map(|f| {
                f.points
                    .get(i)
                    .filter(|x| x.w == q.w)
                    .map(|x| x.action_error_mm)
            })
            .collect();
        if v.len() != fronts.len() {
            continue;
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt();
        s.push_str(&format!(
            "| {:.2} | {} | {mean:.1} | {sd:.1} |\n",
            q.w,
            v.iter()
                .map(|x| format!("{x:.1}"))
                .collect::<Vec<_>>()
                .join(" | ")
        ));
    }
    s.push_str(&format!(
        "| ρ(w, action error) | {} | | |\n\n",
        fronts
            .iter()
            .map(|f| opt(finite(f.spearman_action_error()), 2))
            .collect::<Vec<_>>()
            .join(" | ")
    ));
    s
}

/// Where `policy pareto` files each measurement by its λ, under `data/`.
pub const SWEEP_DIR: &str = "ser-lambda";

/// `lambda-10.json` for λ = 10.
pub fn sweep_file(lambda: f64) -> String {
    format!("lambda-{lambda}.json")
}

/// The λ sweep: one row per measurement filed under `data/ser-lambda/`, ordered by λ. Each row
/// compares the two fronts of that scale and their ends (w = 0 and w = 1).
pub fn render_sweep(runs: &[Pareto]) -> String {
    let mut runs: Vec<&Pareto> = runs.iter().collect();
    runs.sort_by(|a, b| a.lambda.total_cmp(&b.lambda));
    let mut s = String::from(
        "**The scale λ** (each row: `policy pareto` on models trained with that `SER_LAMBDA`, filed in \
         `data/ser-lambda/`; the shipped models are the row of the current λ). Ends of each front, w = 0 → w = 1: \
         E[R_nav], mean action error, converged cases.\n\n\
         Each row's fronts are judged together as above (its own reference).\n\n\
         | λ | conditioned steps | HV conditioned | HV array | ratio | EUM conditioned | EUM array | ρ conditioned | ρ array | conditioned E[R_nav] | conditioned action error [mm] | conditioned converged | array E[R_nav] | array action error [mm] | array converged |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let ends = |f: &Front, g: &dyn Fn(&Point) -> String| match (f.points.first(), f.points.last()) {
        (Some(a), Some(b)) => format!("{} → {}", g(a), g(b)),
        _ => "n/a".into(),
    };
    for p in runs {
        let (c, a) = (&p.conditioned, &p.array);
        s.push_str(&format!(
            "| {} | {} | {:.3} | {:.3} | {} | {:.2} | {:.2} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            p.lambda,
            c.train_steps,
            c.hypervolume,
            a.hypervolume,
            opt(p.hv_ratio, 2),
            c.expected_utility,
            a.expected_utility,
            opt(p.spearman_conditioned, 2),
            opt(p.spearman_array, 2),
            ends(c, &|x| format!("{:.1}", x.nav)),
            ends(c, &|x| format!("{:.1}", x.action_error_mm)),
            ends(c, &|x| x.converged.to_string()),
            ends(a, &|x| format!("{:.1}", x.nav)),
            ends(a, &|x| format!("{:.1}", x.action_error_mm)),
            ends(a, &|x| x.converged.to_string()),
        ));
    }
    s.push('\n');
    s
}

/// The docs/results.md section from `docs/data/pareto.json` (written by `policy pareto`).
pub fn section(data: &Path) -> Result<String, String> {
    let path = data.join("pareto.json");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| format!("{}: {e}; run `policy pareto` first", path.display()))?;
    let mut p: Pareto =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    p.rejudge();
    let mut s = render_section(&p);
    let dir = data.join(SWEEP_DIR);
    let mut sweep = Vec::new();
    if let Ok(entries) = std::fs::read_dir(&dir) {
        let mut files: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|f| f.extension().is_some_and(|x| x == "json"))
            .collect();
        files.sort();
        for f in files {
            let text = std::fs::read_to_string(&f).map_err(|e| format!("{}: {e}", f.display()))?;
            let mut p = serde_json::from_str::<Pareto>(&text)
                .map_err(|e| format!("{}: {e}", f.display()))?;
            p.rejudge();
            sweep.push(p);
        }
    }
    if !sweep.is_empty() {
        s.push('\n');
        s.push_str(&render_sweep(&sweep));
    }
    let cost = data.join(crate::train_cost::RECORD_FILE);
    if let Ok(text) = std::fs::read_to_string(&cost) {
        let c: crate::train_cost::TrainCost =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", cost.display()))?;
        s.push_str(&crate::train_cost::sentence(&c));
        s.push('\n');
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hypervolume_matches_hand_computed_fronts() {
        let r = (0.0, 0.0);
        assert_eq!(hypervolume(&[], r), 0.0);
        assert_eq!(hypervolume(&[(2.0, 3.0)], r), 6.0);
        // Staircase (3,1), (2,2), (1,3): 3·1 + 2·1 + 1·1 = 6.
        assert_eq!(hypervolume(&[(1.0, 3.0), (3.0, 1.0), (2.0, 2.0)], r), 6.0);
        // A dominated point and a duplicate add nothing.
        assert_eq!(
            hypervolume(
                &[(1.0, 3.0), (3.0, 1.0), (2.0, 2.0), (1.5, 1.5), (2.0, 2.0)],
                r
            ),
            6.0
        );
        // Negative objectives against a negative reference: (−1, −2) and (−2, −1) vs (−4, −4):
        // 3·2 + 2·1 = 8.
        assert_eq!(
            hypervolume(&[(-1.0, -2.0), (-2.0, -1.0)], (-4.0, -4.0)),
            8.0
        );
        // Points beyond the reference on either axis count for nothing.
        assert_eq!(hypervolume(&[(-5.0, 0.0), (0.0, -5.0)], (-4.0, -4.0)), 0.0);
    }

    fn fake_point(w: f64, nav: f64, err: f64, mm: f64, converged: usize) -> Point {
        Point {
            w,
            nav,
            err,
            utility: nav,
            distance_travelled: 0.0,
            smoothness: 0.0,
            action_error_mm: mm,
            grid_nav: nav,
            grid_err: err,
            converged,
            diverged: 0,
            cases: 15,
            case_nav: vec![],
            case_final_distance: vec![],
        }
    }

    fn fake_pareto(lambda: f64, c: Vec<Point>, a: Vec<Point>) -> Pareto {
        let (c, a) = (
            Front::new("conditioned", c, &[], 0.0),
            Front::new("array", a, &[], 0.0),
        );
        Pareto {
            front_cases: vec![],
            reference: FIXED_REFERENCE,
            lambda,
            hv_ratio: Some(c.hypervolume / a.hypervolume),
            eum_difference: None,
            spearman_conditioned: finite(c.spearman_action_error()),
            spearman_array: finite(a.spearman_action_error()),
            conditioned: c,
            array: a,
            seeds: vec![],
            array_seeds: vec![],
            single_objective_wall_s: None,
            flight: None,
        }
    }

    #[test]
    fn the_lambda_sweep_lists_each_scale_in_order_with_its_ends() {
        let ends = |nav0, nav1, mm0, mm1, c0, c1| {
            vec![
                fake_point(0.0, nav0, -1.0, mm0, c0),
                fake_point(1.0, nav1, -0.5, mm1, c1),
            ]
        };
        let runs = [
            fake_pareto(
                100.0,
                ends(-60.0, -95.0, 47.0, 30.5, 9, 2),
                ends(-42.0, -91.0, 38.0, 28.0, 14, 0),
            ),
            fake_pareto(
                10.0,
                ends(-31.4, -33.7, 45.5, 40.4, 11, 12),
                ends(-42.8, -32.1, 37.9, 42.0, 14, 13),
            ),
        ];
        let md = render_sweep(&runs);
        let rows: Vec<&str> = md.lines().filter(|l| l.starts_with("| 1")).collect();
        assert_eq!(rows.len(), 2, "{md}");
        // Ordered by λ, whatever order the files came in.
        assert!(
            rows[0].starts_with("| 10 |") && rows[1].starts_with("| 100 |"),
            "{md}"
        );
        assert!(
            rows[0].contains("| -31.4 → -33.7 | 45.5 → 40.4 | 11 → 12 |"),
            "{}",
            rows[0]
        );
        assert!(rows[1].contains("| 14 → 0 |"), "{}", rows[1]);
        // Both action errors fall with w, so ρ = −1 on both fronts of both scales... except the
        // λ = 10 array, whose error rises.
        assert!(rows[1].contains("| -1.00 | -1.00 |"), "{}", rows[1]);
        assert!(rows[0].contains("| -1.00 | 1.00 |"), "{}", rows[0]);
    }

    #[test]
    fn the_seed_spread_table_lines_up_each_w_across_seeds() {
        let front = |mm: [f64; 3]| {
            vec![
                fake_point(0.0, -30.0, -0.9, mm[0], 12),
                fake_point(0.5, -31.0, -0.85, mm[1], 12),
                fake_point(1.0, -32.0, -0.8, mm[2], 12),
            ]
        };
        let mut p = fake_pareto(10.0, front([45.0, 43.0, 40.0]), front([38.0, 40.0, 42.0]));
        p.seeds = vec![
            Front::new("seed 1", front([43.0, 41.0, 39.0]), &[], 0.0),
            Front::new("seed 2", front([47.0, 45.0, 41.0]), &[], 0.0),
        ];
        let md = render_section(&p);
        assert!(
            md.contains("| w | seed 0 | seed 1 | seed 2 | mean | sd |"),
            "{md}"
        );
        assert!(
            md.contains("| 0.00 | 45.0 | 43.0 | 47.0 | 45.0 | 2.0 |"),
            "{md}"
        );
        assert!(
            md.contains("| 1.00 | 40.0 | 39.0 | 41.0 | 40.0 | 1.0 |"),
            "{md}"
        );
        assert!(
            md.contains("| ρ(w, action error) | -1.00 | -1.00 | -1.00 | | |"),
            "{md}"
        );
        // A second array seed: its own row and table, and the ratio against the array mean.
        p.array_seeds = vec![Front::new(
            "array seed 1",
            front([40.0, 39.0, 38.0]),
            &[],
            0.0,
        )];
        let md = render_section(&p);
        assert!(md.contains("**array seed 1**"), "{md}");
        assert!(
            md.contains("Against the mean hypervolume of the 2 array seeds"),
            "{md}"
        );
    }

    #[test]
    fn the_judging_reference_sits_below_the_nadir_and_eum_and_igd_rank_fronts() {
        let a = [(-10.0, -1.0), (-12.0, -0.5)];
        let b = [(-11.0, -0.9)];
        let pool: Vec<(f64, f64)> = a.iter().chain(&b).copied().collect();
        let r = nadir_reference(&pool);
        assert!((r.0 - (-12.0 - 0.2)).abs() < 1e-12 && (r.1 - (-1.0 - 0.05)).abs() < 1e-12);
        // Every point adds to its front's hypervolume against it.
        assert!(hypervolume(&a, r) > hypervolume(&a[..1], r));
        // EUM at λ = 2 over w ∈ {0, 1}: a offers max(−10, −12) = −10 at w = 0 and max(−12, −13) = −12
        // at w = 1; b offers −11 and −12.8.
        assert!((expected_utility(&a, 2.0, &[0.0, 1.0]) - (-11.0)).abs() < 1e-12);
        assert!((expected_utility(&b, 2.0, &[0.0, 1.0]) - (-11.9)).abs() < 1e-12);
        // IGD: a is the pooled non-dominated set itself (b is dominated by neither but adds no
        // ground): a covers its own points, b is away from both.
        let target: Vec<(f64, f64)> = non_dominated(&pool).into_iter().map(|i| pool[i]).collect();
        assert_eq!(igd(&a, &a, (1.0, 1.0)), 0.0);
        assert!(igd(&b, &target, (2.0, 0.5)) > 0.0);
        // Judging two fronts together sets the same reference on both.
        let front = |xy: &[(f64, f64)]| {
            Front::new(
                "f",
                xy.iter()
                    .map(|&(nav, err)| Point {
                        w: 0.0,
                        nav,
                        err,
                        utility: nav,
                        distance_travelled: 0.0,
                        smoothness: 0.0,
                        action_error_mm: 0.0,
                        grid_nav: nav,
                        grid_err: err,
                        converged: 0,
                        diverged: 0,
                        cases: 1,
                        case_nav: vec![],
                        case_final_distance: vec![],
                    })
                    .collect(),
                &[],
                0.0,
            )
        };
        let (mut fa, mut fb) = (front(&a), front(&b));
        let rr = judge_all(vec![&mut fa, &mut fb], 2.0);
        assert_eq!(rr, r);
        assert!((fa.hypervolume - hypervolume(&a, r)).abs() < 1e-12);
        assert!(fb.best_point_share == 1.0 && fa.best_point_share < 1.0);
    }

    #[test]
    fn non_dominated_and_spearman() {
        let pts = [(1.0, 3.0), (3.0, 1.0), (2.0, 2.0), (1.5, 1.5), (1.0, 3.0)];
        assert_eq!(non_dominated(&pts), vec![0, 1, 2, 4]);
        assert!((spearman(&[1.0, 2.0, 3.0, 4.0], &[10.0, 20.0, 25.0, 100.0]) - 1.0).abs() < 1e-12);
        assert!((spearman(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
        // Ties: ranks [1.5, 1.5, 3] vs [1, 2, 3] → ρ = 0.866.
        assert!((spearman(&[1.0, 1.0, 2.0], &[1.0, 2.0, 3.0]) - 0.75f64.sqrt()).abs() < 1e-9);
        assert!(spearman(&[1.0, 1.0], &[1.0, 2.0]).is_nan());
    }

    #[test]
    fn the_error_objective_follows_the_leaky_state() {
        // e₁ = (0.1, 0, 0) → −0.01; e₂ = (0, 0.1, 0) + 0.5·e₁ = (0.05, 0.1, 0) → −0.0125.
        let r = episode_err(&[[0.1, 0.0, 0.0], [0.0, 0.1, 0.0]], 0.5);
        assert!((r - (-0.0225)).abs() < 1e-12, "{r}");
    }

    // On the shipped models (models/ser, models/ser-array): the conditioned sweep is flown once.
    fn models() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../models")
    }

    /// (conditioned, array) on the common case set, flown once for all tests.
    fn fronts() -> &'static (Front, Front) {
        static F: std::sync::OnceLock<(Front, Front)> = std::sync::OnceLock::new();
        F.get_or_init(|| {
            let runs = evaluate_conditioned(&models().join("ser"), &sweep()).unwrap();
            let aruns = evaluate_array(&array_dirs(&models())).unwrap();
            let all: Vec<&[Episode]> = runs.iter().chain(&aruns).map(|r| &r.1[..]).collect();
            let keep = common_cases(&all);
            (
                Front::new("conditioned", points(&runs, &keep), &[], 0.0),
                Front::new("array", points(&aruns, &keep), &[], 0.0),
            )
        })
    }

    #[test]
    fn every_shipped_seed_errs_less_as_w_rises() {
        for name in ["ser", "ser-seed1", "ser-seed2"] {
            let runs = evaluate_conditioned(&models().join(name), &sweep()).unwrap();
            let all: Vec<&[Episode]> = runs.iter().map(|r| &r.1[..]).collect();
            let f = Front::new(name, points(&runs, &common_cases(&all)), &[], 0.0);
            let rho = f.spearman_action_error();
            assert!(rho < 0.0, "{name}: ρ = {rho}");
        }
    }

    #[test]
    fn the_shipped_policy_errs_less_as_w_rises() {
        let f = &fronts().0;
        let rho = f.spearman_action_error();
        let table: Vec<(f64, f64)> = f.points.iter().map(|p| (p.w, p.action_error_mm)).collect();
        assert!(rho < 0.0, "ρ = {rho}, (w, mm): {table:?}");
        // And the ends are not a tie: w = 1 flies with less action error than w = 0.
        let (first, last) = (&f.points[0], f.points.last().unwrap());
        assert!(last.action_error_mm < first.action_error_mm, "{table:?}");
    }

    #[test]
    fn the_ser_w_change_mid_flight_reaches_the_policy_without_a_jump() {
        let mut p = load(&models().join("ser"), Agent::Ser).unwrap();
        let f = flight(&mut p, Vector3::repeat(0.075), 0.5, 0.9);
        // The switch happens where the demo's does (halfway along x): before the half-episode
        // fallback, so the halfway rule fired. From there on the policy's input carries the new w.
        assert!(
            f.switch_step > 0 && f.switch_step < f.w.len() / 2,
            "{}",
            f.switch_step
        );
        assert!(f.w[..f.switch_step].iter().all(|&w| w == 0.5));
        assert!(f.w[f.switch_step..].iter().all(|&w| w == 0.9));
        // The policy reads w: the preference alone moves its command.
        assert!(f.w_sensitivity_mm > 0.5, "{} mm", f.w_sensitivity_mm);
        // Every commanded Δ is within one step's bound, and the switch changes it by no more than
        // the policy's ordinary step-to-step changes do.
        assert!(f
            .delta
            .iter()
            .all(|d| d.iter().all(|x| x.abs() <= f.step_bound_m + 1e-12)));
        assert!(
            f.switch_change_m <= f.max_other_change_m,
            "{} vs {}",
            f.switch_change_m,
            f.max_other_change_m
        );
    }

    #[test]
    fn the_shipped_conditioned_front_is_within_10_percent_of_the_arrays() {
        // Judged together, against the nadir of both fronts (the report's reference).
        let (mut c, mut array) = fronts().clone();
        judge_all(vec![&mut c, &mut array], SER_LAMBDA);
        assert!(array.hypervolume > 0.0);
        assert!(
            c.hypervolume >= 0.9 * array.hypervolume,
            "conditioned {} vs array {}",
            c.hypervolume,
            array.hypervolume
        );
    }
}
