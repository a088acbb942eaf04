//! The results section "Reachability (figs brt_base, brt_dist_err, brts_cmp)": the paper's
//! bang-bang tubes for every agent with measured error statistics and for the paper's own error
//! tables under both readings, the tubes of the trained policies themselves, rollouts of the real
//! closed loop against both, the figures and data files, and the markdown with a verdict on each
//! of the paper's claims.
//!
//! [`compute`] and [`render`] are pure; [`section`] is the I/O shell (statistics and models in,
//! figures, data and markdown out).

use super::claims;
use super::model::Model;
use super::policy_tube::{self, Likeness};
use super::rollout::{self, Agreement, Flight, WindCase};
use super::stats::{self, ErrStats, ACTION_LIMIT_M};
use super::{PAPER_TAU, TARGET_CENTER, TARGET_RADIUS};
use crate::output::{write_csv, write_json};
use learn::env::Agent;
use reach::default_half_width;
use reach::grid::{Grid, MAX_DIM};
use reach::hamiltonian::{optimal_control, BoxInputs, Dynamics};
use reach::integrate::{solve, Settings};
use reach::sets;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

mod figures;
mod render;

pub use figures::{figures, write_data};
pub use render::render;

/// The agents the section looks for, in table order; baseline and dist-err are required.
pub const AGENTS: [Agent; 4] = [
    Agent::Baseline,
    Agent::Dist,
    Agent::DistErr,
    Agent::DistErrU,
];

/// Resolution and horizons.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    /// Nodes per axis for the paper's τ = 3 s tubes.
    pub n_paper: usize,
    /// Nodes per axis for the long-horizon tubes.
    pub n_long: usize,
    /// The long horizon, s: 20 s is 10 RL steps of 2 s, where a tube is more than the target.
    pub tau_long: f64,
    /// Rollout starts per ray: 26 rays from the target centre (the directions of the 3×3×3
    /// stencil), this many radii evenly up to the grid's half-width, per horizon and wind.
    pub radii: usize,
    /// Rollout wind per axis, N (the error statistics' 0.075 N).
    pub wind_n: f64,
}

impl Default for Config {
    /// Sized for ≤ ~40 s on two shared cores.
    fn default() -> Self {
        Config {
            n_paper: 61,
            n_long: 51,
            tau_long: 20.0,
            radii: 12,
            wind_n: 0.075,
        }
    }
}

/// One computed tube.
#[derive(Clone, Debug, Serialize)]
pub struct Tube {
    pub agent: String,
    /// "ours", "paper, entries as variances", "paper, entries as standard deviations".
    pub source: String,
    /// "bang-bang" or "policy".
    pub control: String,
    pub tau_s: f64,
    pub grid: usize,
    pub umax_mps: f64,
    pub dmax_mps: [f64; 3],
    pub volume_m3: f64,
    pub slice_area_m2: f64,
    pub touches_boundary: bool,
    pub steps: usize,
    pub wall_s: f64,
    #[serde(skip)]
    pub values: Vec<f64>,
}

/// One agent's measured statistics as the section uses them.
#[derive(Clone, Debug, Serialize)]
pub struct AgentStats {
    pub agent: String,
    /// One standard deviation per axis, m per step.
    pub std_m: [f64; 3],
    pub step_seconds: f64,
    pub wind: String,
}

/// Rollouts of one agent at one horizon and wind, judged against two tubes.
#[derive(Clone, Debug, Serialize)]
pub struct Rollouts {
    pub tau_s: f64,
    pub wind: String,
    pub flights: Vec<Flight>,
    /// V of the policy tube and of the bang-bang tube at each start (≤ 0: the tube says it reaches).
    pub v_policy: Vec<f64>,
    pub v_bang_bang: Vec<f64>,
    pub policy: Agreement,
    pub bang_bang: Agreement,
}

/// The trained policy's tubes, how bang-bang its field is, and the rollouts.
#[derive(Clone, Debug, Serialize)]
pub struct PolicyResult {
    pub agent: String,
    /// At τ = 3 s and at the long horizon.
    pub tubes: Vec<Tube>,
    /// Of the long-horizon field.
    pub likeness: Likeness,
    pub rollouts: Vec<Rollouts>,
}

/// Everything the section reports.
#[derive(Clone, Debug, Serialize)]
pub struct Results {
    pub config: ConfigSummary,
    pub stats: Vec<AgentStats>,
    /// Bang-bang at τ = 3 s per agent, then at the long horizon per agent.
    pub ours: Vec<Tube>,
    pub ours_long: Vec<Tube>,
    /// The paper's tables: baseline and dist-err under each reading.
    pub paper: Vec<Tube>,
    pub policies: Vec<PolicyResult>,
    /// Why something was left out (a missing model, say).
    pub notes: Vec<String>,
    /// Fraction of the opt_u grid where the bang-bang control points toward the target.
    pub opt_u_toward: f64,
    /// Wall time per phase, s (bang-bang tubes, policy fields and tubes, rollouts, figures).
    pub timings: Vec<(String, f64)>,
    pub wall_s: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct ConfigSummary {
    pub n_paper: usize,
    pub n_long: usize,
    pub tau_paper_s: f64,
    pub tau_long_s: f64,
    pub step_seconds: f64,
    pub umax_mps: f64,
    pub grid_paper: (Vec<f64>, Vec<f64>),
    pub grid_long: (Vec<f64>, Vec<f64>),
    pub scheme: String,
}

const READ_VAR: &str = "paper, entries as variances";
const READ_STD: &str = "paper, entries as standard deviations";

/// Inputs to [`compute`]: statistics per agent and, where present, its trained model.
pub struct Inputs {
    pub stats: Vec<(Agent, ErrStats)>,
    pub models: Vec<(Agent, Model)>,
    pub notes: Vec<String>,
}

/// The two grids every tube lands on (so slices compare node for node).
pub struct Grids {
    pub paper: Grid,
    pub long: Grid,
}

fn tube_of<D: Dynamics>(
    grid: &Grid,
    dynamics: &D,
    tau: f64,
    meta: (&str, &str, &str, f64, [f64; 3]),
) -> Result<Tube, String> {
    let t0 = Instant::now();
    let v0 = sets::ball(grid, &TARGET_CENTER, TARGET_RADIUS);
    let sol = solve(grid, dynamics, &v0, tau, Settings::default()).map_err(|e| e.0)?;
    let wall_s = t0.elapsed().as_secs_f64();
    let (agent, source, control, umax, dmax) = meta;
    Ok(Tube {
        agent: agent.into(),
        source: source.into(),
        control: control.into(),
        tau_s: tau,
        grid: grid.shape()[0],
        umax_mps: umax,
        dmax_mps: dmax,
        volume_m3: sets::volume(grid, &sol.values),
        slice_area_m2: sets::slice_area(grid, &sol.values, 2, TARGET_CENTER[2]).map_err(|e| e.0)?,
        touches_boundary: sets::touches_boundary(grid, &sol.values),
        steps: sol.steps,
        wall_s,
        values: sol.values,
    })
}

fn bang_bang(
    grid: &Grid,
    agent: &str,
    source: &str,
    umax: f64,
    dmax: [f64; 3],
    tau: f64,
) -> Result<Tube, String> {
    let dynamics = BoxInputs::new(&[umax; 3], &dmax).map_err(|e| e.0)?;
    tube_of(
        grid,
        &dynamics,
        tau,
        (agent, source, "bang-bang", umax, dmax),
    )
}

/// Rollout starts: along the 26 directions of the 3×3×3 stencil from the target centre, at radii
/// `half_width·k/m`, k = 1..m. Rays, not a lattice, so the starts straddle every tube's surface
/// (a lattice coarse enough to fly puts one or two nodes inside a small tube).
pub fn rays(half_width: f64, m: usize) -> Vec<[f64; 3]> {
    let mut out = Vec::with_capacity(26 * m);
    for dx in -1i32..=1 {
        for dy in -1i32..=1 {
            for dz in -1i32..=1 {
                if dx == 0 && dy == 0 && dz == 0 {
                    continue;
                }
                let n = ((dx * dx + dy * dy + dz * dz) as f64).sqrt();
                for k in 1..=m {
                    let r = half_width * k as f64 / m as f64;
                    out.push([
                        TARGET_CENTER[0] + r * dx as f64 / n,
                        TARGET_CENTER[1] + r * dy as f64 / n,
                        TARGET_CENTER[2] + r * dz as f64 / n,
                    ]);
                }
            }
        }
    }
    out
}

fn value_at(grid: &Grid, values: &[f64], x: &[f64; 3]) -> f64 {
    sets::interpolate(grid, values, x).unwrap_or(f64::INFINITY)
}

/// The step duration every agent shares (the grids depend on u_max = 0.05 m / T).
fn common_step(stats: &[(Agent, ErrStats)]) -> Result<f64, String> {
    let t = stats
        .first()
        .map(|(_, s)| s.step_seconds)
        .ok_or("no error statistics")?;
    if let Some((a, s)) = stats
        .iter()
        .find(|(_, s)| (s.step_seconds / t - 1.0).abs() > 1e-6)
    {
        return Err(format!(
            "{} steps last {} s but {} {} s; the tubes need one u_max (re-run `policy eval`)",
            a.name(),
            s.step_seconds,
            stats[0].0.name(),
            t
        ));
    }
    Ok(t)
}

/// Every number of the section.
pub fn compute(inputs: &Inputs, cfg: &Config) -> Result<(Results, Grids), String> {
    let t0 = Instant::now();
    let step = common_step(&inputs.stats)?;
    let umax = ACTION_LIMIT_M / step;
    let grids = Grids {
        paper: Grid::cube(
            &TARGET_CENTER,
            default_half_width(umax, TARGET_RADIUS, PAPER_TAU),
            cfg.n_paper,
        )
        .map_err(|e| e.0)?,
        long: Grid::cube(
            &TARGET_CENTER,
            default_half_width(umax, TARGET_RADIUS, cfg.tau_long),
            cfg.n_long,
        )
        .map_err(|e| e.0)?,
    };
    let mut ours = Vec::new();
    let mut ours_long = Vec::new();
    let mut stats_out = Vec::new();
    for (agent, s) in &inputs.stats {
        let d = s.dmax_rate();
        ours.push(bang_bang(
            &grids.paper,
            agent.name(),
            "ours",
            umax,
            d,
            PAPER_TAU,
        )?);
        ours_long.push(bang_bang(
            &grids.long,
            agent.name(),
            "ours",
            umax,
            d,
            cfg.tau_long,
        )?);
        stats_out.push(AgentStats {
            agent: agent.name().into(),
            std_m: s.std,
            step_seconds: s.step_seconds,
            wind: s.wind.clone(),
        });
    }
    let mut timings = vec![(
        "bang-bang tubes (ours)".to_string(),
        t0.elapsed().as_secs_f64(),
    )];
    let paper = paper_tubes(&grids.paper, umax, step)?;

    let mut lap = Instant::now();
    timings.push((
        "bang-bang tubes (paper)".into(),
        lap.duration_since(t0).as_secs_f64() - timings[0].1,
    ));
    let (mut t_field, mut t_solve, mut t_fly) = (0.0, 0.0, 0.0);
    let mut policies = Vec::new();
    for (agent, model) in &inputs.models {
        let Some((_, s)) = inputs.stats.iter().find(|(a, _)| a == agent) else {
            continue;
        };
        let d = s.dmax_rate();
        let obs_dim = model.card.obs_dim;
        if obs_dim != agent.layout().dim() {
            return Err(format!(
                "{}'s model takes {obs_dim}-d observations, the agent {}; retrain it",
                agent.name(),
                agent.layout().dim()
            ));
        }
        let (tubes, likeness) = policy_tubes(
            model,
            &grids,
            cfg,
            step,
            umax,
            d,
            agent.name(),
            &mut t_field,
            &mut t_solve,
        )?;
        lap = Instant::now();
        let bb = |tau: f64| {
            if tau == PAPER_TAU { &ours } else { &ours_long }
                .iter()
                .find(|t| t.agent == agent.name())
        };
        let mut rollouts = Vec::new();
        for (grid, tube) in [(&grids.paper, &tubes[0]), (&grids.long, &tubes[1])] {
            let bang = bb(tube.tau_s).ok_or("bang-bang tube missing")?;
            rollouts.extend(fly_against(*agent, model, grid, tube, bang, cfg));
        }
        t_fly += lap.elapsed().as_secs_f64();
        policies.push(PolicyResult {
            agent: agent.name().into(),
            tubes,
            likeness,
            rollouts,
        });
    }

    timings.push(("policy control fields".into(), t_field));
    timings.push(("policy tubes".into(), t_solve));
    timings.push(("rollouts".into(), t_fly));
    let opt_u_toward = opt_u_toward(&grids.long, umax);

    let results = Results {
        config: ConfigSummary {
            n_paper: cfg.n_paper,
            n_long: cfg.n_long,
            tau_paper_s: PAPER_TAU,
            tau_long_s: cfg.tau_long,
            step_seconds: step,
            umax_mps: umax,
            grid_paper: (grids.paper.lo().to_vec(), grids.paper.hi().to_vec()),
            grid_long: (grids.long.lo().to_vec(), grids.long.hi().to_vec()),
            scheme: "WENO5 + TVD RK3, CFL 0.75, global Lax–Friedrichs".into(),
        },
        stats: stats_out,
        ours,
        ours_long,
        paper,
        policies,
        notes: inputs.notes.clone(),
        opt_u_toward,
        timings,
        wall_s: t0.elapsed().as_secs_f64(),
    };
    Ok((results, grids))
}

/// A trained policy's tubes on both grids (its actions as the control field against the measured
/// disturbance), and how its long-horizon field compares with eq. `opt_u`; the seconds spent on
/// the fields and on the solves are added to the two timers.
#[allow(clippy::too_many_arguments)]
fn policy_tubes(
    model: &Model,
    grids: &Grids,
    cfg: &Config,
    step: f64,
    umax: f64,
    d: [f64; 3],
    agent: &str,
    t_field: &mut f64,
    t_solve: &mut f64,
) -> Result<(Vec<Tube>, Likeness), String> {
    let obs_dim = model.card.obs_dim;
    let mut tubes = Vec::new();
    let mut likeness = None;
    for (grid, tau) in [(&grids.paper, PAPER_TAU), (&grids.long, cfg.tau_long)] {
        let lap = Instant::now();
        let field =
            policy_tube::control_field(grid, obs_dim, step, || model.policy()).map_err(|e| e.0)?;
        *t_field += lap.elapsed().as_secs_f64();
        let lap = Instant::now();
        if tau == cfg.tau_long {
            likeness = Some(policy_tube::likeness(grid, &field, &TARGET_CENTER, umax));
        }
        let fb = policy_tube::feedback(grid, field, &d).map_err(|e| e.0)?;
        tubes.push(tube_of(grid, &fb, tau, (agent, "ours", "policy", umax, d))?);
        *t_solve += lap.elapsed().as_secs_f64();
    }
    Ok((tubes, likeness.ok_or("no long-horizon field")?))
}

/// The paper's covariance tables read both ways (as variances and as standard deviations), as
/// bang-bang tubes on the paper's grid.
fn paper_tubes(grid: &Grid, umax: f64, step: f64) -> Result<Vec<Tube>, String> {
    let mut paper = Vec::new();
    for (source, as_var) in [(READ_VAR, true), (READ_STD, false)] {
        for (name, cov) in [
            ("baseline", stats::PAPER_BASELINE_COV),
            ("dist-err", stats::PAPER_DIST_ERR_COV),
        ] {
            let std_m = if as_var {
                stats::std_of(&cov)
            } else {
                [cov[0][0], cov[1][1], cov[2][2]]
            };
            let d = std_m.map(|v| v / step);
            paper.push(bang_bang(grid, name, source, umax, d, PAPER_TAU)?);
        }
    }
    Ok(paper)
}

/// The share of `grid`'s nodes at which eq. `opt_u` points toward the target.
fn opt_u_toward(g: &Grid, umax: f64) -> f64 {
    let mut x = [0.0; MAX_DIM];
    let (mut toward, mut n) = (0usize, 0usize);
    for k in 0..g.len() {
        g.point(k, &mut x);
        let p: Vec<f64> = (0..3).map(|i| x[i] - TARGET_CENTER[i]).collect();
        if p.iter().all(|v| *v == 0.0) {
            continue;
        }
        let mut u = [0.0; 3];
        optimal_control(&[umax; 3], &p, &mut u);
        n += 1;
        toward += ((0..3).map(|i| -u[i] * p[i]).sum::<f64>() > 0.0) as usize;
    }
    toward as f64 / n.max(1) as f64
}

/// The real closed loop flown from rays of starts under both wind cases for `tube`'s horizon,
/// each flight judged against the policy tube and the bang-bang one.
fn fly_against(
    agent: Agent,
    model: &Model,
    grid: &Grid,
    tube: &Tube,
    bang: &Tube,
    cfg: &Config,
) -> Vec<Rollouts> {
    let mut rollouts = Vec::new();
    let starts = rays(0.5 * (grid.hi()[0] - grid.lo()[0]), cfg.radii);
    let v_policy: Vec<f64> = starts
        .iter()
        .map(|x| value_at(grid, &tube.values, x))
        .collect();
    let v_bang: Vec<f64> = starts
        .iter()
        .map(|x| value_at(grid, &bang.values, x))
        .collect();
    for wind in [WindCase::Away(cfg.wind_n), WindCase::Xyz(cfg.wind_n)] {
        let flights = rollout::fly_all(
            agent,
            || model.policy(),
            &starts,
            wind,
            tube.tau_s,
            &TARGET_CENTER,
            TARGET_RADIUS,
        );
        let judge = |v: &[f64]| {
            Agreement::from_pairs(v.iter().zip(&flights).map(|(v, f)| (*v <= 0.0, f.reached)))
        };
        rollouts.push(Rollouts {
            tau_s: tube.tau_s,
            wind: wind.name(),
            policy: judge(&v_policy),
            bang_bang: judge(&v_bang),
            flights,
            v_policy: v_policy.clone(),
            v_bang_bang: v_bang.clone(),
        });
    }
    rollouts
}

/// The fastest mean approach among the flights that reached: (‖start − c‖ − r) / τ. Above u_max,
/// the real closed loop covers more ground than the tube's model allows.
fn closing_speed(flights: &[Flight], tau: f64) -> f64 {
    flights
        .iter()
        .filter(|f| f.reached)
        .map(|f| {
            let d: f64 = (0..3)
                .map(|i| (f.start[i] - TARGET_CENTER[i]).powi(2))
                .sum::<f64>()
                .sqrt();
            ((d - TARGET_RADIUS) / tau).max(0.0)
        })
        .fold(0.0, f64::max)
}

fn find<'a>(tubes: &'a [Tube], agent: &str, source: &str) -> Option<&'a Tube> {
    tubes
        .iter()
        .find(|t| t.agent == agent && t.source == source)
}

impl Results {
    fn paper_and_ours(&self) -> Vec<Tube> {
        self.ours
            .iter()
            .chain(&self.paper)
            .cloned()
            .map(|mut t| {
                t.values = Vec::new();
                t
            })
            .collect()
    }
}

/// What `policy eval` would write for `agent`: its evaluation episode under 0.075 N xyz, flown
/// in-process (a fraction of a second), so the section also runs before the statistics exist.
fn measure_stats(agent: Agent, model: &Model) -> Result<ErrStats, String> {
    let mut p = model.policy();
    let ep = crate::experiments::eval::episode(
        agent,
        &mut p,
        crate::experiments::eval::Direction::Xyz,
        0.075,
    );
    let e = crate::experiments::eval::error_stats(agent.name(), &ep);
    let text = serde_json::to_string(&e).map_err(|e| e.to_string())?;
    ErrStats::parse(&text).map_err(|e| e.0)
}

/// Read the statistics and the models present. Baseline and dist-err are required: from
/// `docs/data/err-stats/<agent>.json` (written by `policy eval`) or, when that file is missing,
/// measured from the agent's model the way `policy eval` measures them.
pub fn gather(models: &Path, docs: &Path) -> Result<Inputs, String> {
    let mut inputs = Inputs {
        stats: vec![],
        models: vec![],
        notes: vec![],
    };
    for agent in AGENTS {
        let dir = models.join(agent.name());
        let model = if dir.join(flight::net::CARD_FILE).exists() {
            Some(Model::load(&dir)?)
        } else {
            inputs.notes.push(format!(
                "no policy tube for {}: no model in {}",
                agent.name(),
                dir.display()
            ));
            None
        };
        let path = docs
            .join("data/err-stats")
            .join(format!("{}.json", agent.name()));
        let stats = match (std::fs::read_to_string(&path), &model) {
            (Ok(text), _) => {
                ErrStats::parse(&text).map_err(|e| format!("{}: {e}", path.display()))?
            }
            (Err(_), Some(m)) => {
                inputs.notes.push(format!(
                    "{}'s error statistics measured in-process (no {}).",
                    agent.name(),
                    path.display()
                ));
                measure_stats(agent, m)?
            }
            (Err(e), None) if matches!(agent, Agent::Baseline | Agent::DistErr) => {
                return Err(format!(
                    "no error statistics at {} ({e}) and no model to measure them; run `policy eval` first",
                    path.display()
                ));
            }
            (Err(_), None) => {
                inputs
                    .notes
                    .push(format!("{} left out: no {}", agent.name(), path.display()));
                continue;
            }
        };
        inputs.stats.push((agent, stats));
        if let Some(m) = model {
            inputs.models.push((agent, m));
        }
    }
    Ok(inputs)
}

/// The section for `docs/results.md`: reads `docs/data/err-stats/*.json` and `models/<agent>/`,
/// writes `docs/figures/{brt_base, brt_dist_err, brts_cmp, opt_u_xy, opt_u_xz, brt_policy_cmp}.png`
/// and `docs/data/reach/`, returns the markdown.
pub fn section(models: &Path, docs: &Path) -> Result<String, String> {
    section_with(models, docs, &Config::default())
}

pub fn section_with(models: &Path, docs: &Path, cfg: &Config) -> Result<String, String> {
    let t0 = Instant::now();
    let inputs = gather(models, docs)?;
    let (mut results, grids) = compute(&inputs, cfg)?;
    let lap = Instant::now();
    figures(&results, &grids, &docs.join("figures"))?;
    write_data(&results, &grids, &docs.join("data/reach"))?;
    results
        .timings
        .push(("figures and data".into(), lap.elapsed().as_secs_f64()));
    results.wall_s = t0.elapsed().as_secs_f64();
    Ok(render(&results))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats_json(agent: &str, std: [f64; 3]) -> String {
        format!(
            r#"{{"agent": "{agent}", "wind": "0.075,xyz", "n": 102, "mean": [0,0,0],
               "cov": [[{},0,0],[0,{},0],[0,0,{}]], "std": [{}, {}, {}], "step_seconds": 2.0}}"#,
            std[0] * std[0],
            std[1] * std[1],
            std[2] * std[2],
            std[0],
            std[1],
            std[2]
        )
    }

    /// Tiny grids, no models: the table rows, the verdicts and the files.
    #[test]
    fn the_section_on_tiny_inputs() {
        let root = std::env::temp_dir().join(format!("marq-reach-report-{}", std::process::id()));
        let docs = root.join("docs");
        let es = docs.join("data/err-stats");
        std::fs::create_dir_all(&es).unwrap();
        // baseline's z error beats the control (0.06 > 0.05 m per step); dist-err's do not.
        std::fs::write(
            es.join("baseline.json"),
            stats_json("baseline", [0.02, 0.04, 0.06]),
        )
        .unwrap();
        std::fs::write(
            es.join("dist-err.json"),
            stats_json("dist-err", [0.01, 0.01, 0.01]),
        )
        .unwrap();
        let cfg = Config {
            n_paper: 25,
            n_long: 21,
            tau_long: 6.0,
            radii: 2,
            wind_n: 0.075,
        };
        let md = section_with(&root.join("no-models"), &docs, &cfg).unwrap();
        println!("{md}");
        assert!(md.starts_with("## Reachability (figs brt_base, brt_dist_err, brts_cmp)"));
        assert!(
            md.contains("| ours | baseline | 0.0100, 0.0200, 0.0300 | 0.0250 |"),
            "{md}"
        );
        assert!(
            md.contains("| ours | dist-err | 0.0050, 0.0050, 0.0050 | 0.0250 |"),
            "{md}"
        );
        assert!(md.contains(&format!("| {READ_VAR} | baseline |")));
        assert!(md.contains(&format!("| {READ_STD} | dist-err |")));
        // dist-err's std is lower on every axis; its tube grows on all three, baseline's on none.
        assert!(
            md.contains("(ours): std dist-err / baseline per axis 0.50, 0.25, 0.17 → **holds**"),
            "{md}"
        );
        assert!(md.contains("(ours, τ = 3 s): volume dist-err / baseline"));
        let line = md
            .lines()
            .find(|l| l.contains("much larger\"* (ours, τ = 3"))
            .unwrap();
        assert!(line.contains("→ **holds**"), "{line}");
        // Entries as variances: both tables beat the control everywhere, both tubes are the ball.
        let line = md
            .lines()
            .find(|l| l.contains(&format!("much larger\"* ({READ_VAR}")))
            .unwrap();
        assert!(line.contains("→ **does not hold**"), "{line}");
        assert!(md.contains("No trained models found"));
        assert!(md.contains("no policy tube for baseline"));
        for f in [
            "brt_base",
            "brt_dist_err",
            "brts_cmp",
            "opt_u_xy",
            "opt_u_xz",
        ] {
            assert!(docs.join(format!("figures/{f}.png")).exists(), "{f}");
        }
        let s: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(docs.join("data/reach/dist-err/summary.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(s["bang_bang"][0]["tau_s"], 3.0);
        let csv =
            std::fs::read_to_string(docs.join("data/reach/baseline/slice_z_tau3.csv")).unwrap();
        assert_eq!(csv.lines().count(), 1 + 25 * 25);
        // A missing required input is one line naming the command that writes it.
        std::fs::remove_file(es.join("dist-err.json")).unwrap();
        let e = section_with(&root, &docs, &cfg).unwrap_err();
        assert!(e.contains("policy eval") && !e.contains('\n'), "{e}");
        std::fs::remove_dir_all(&root).unwrap();
    }

    /// Without the statistics file the shipped model's are measured as `policy eval` does.
    #[test]
    fn statistics_are_measured_when_the_file_is_missing() {
        let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
        assert!(
            models.join("dist-err/card.json").exists(),
            "models/dist-err ships with the repository"
        );
        let m = Model::load(&models.join("dist-err")).unwrap();
        let s = measure_stats(Agent::DistErr, &m).unwrap();
        assert_eq!(
            (s.agent.as_str(), s.n, s.wind.as_str()),
            ("dist-err", 102, "0.075,xyz")
        );
        assert!(s.std.iter().all(|v| *v > 0.0 && *v < 0.5) && s.step_seconds > 0.0);
    }

    #[test]
    fn rays_straddle_the_target() {
        let r = rays(0.6, 3);
        assert_eq!(r.len(), 78);
        // The first ray is (−1, −1, −1)/√3; its last start sits at the half-width.
        let d: f64 = (0..3)
            .map(|i| (r[2][i] - TARGET_CENTER[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!((d - 0.6).abs() < 1e-12 && r[0][2] < 1.0);
        assert!(r.iter().all(|p| p.iter().all(|v| v.is_finite())));
    }
}
