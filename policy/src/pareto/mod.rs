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

mod indicators;
mod render;

pub use indicators::*;
pub use render::{render_section, render_sweep};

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

/// Where `policy pareto` files each measurement by its λ, under `data/`.
pub const SWEEP_DIR: &str = "ser-lambda";

/// `lambda-10.json` for λ = 10.
pub fn sweep_file(lambda: f64) -> String {
    format!("lambda-{lambda}.json")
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
mod tests;
