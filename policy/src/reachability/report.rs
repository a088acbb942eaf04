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

fn ratio_of(tubes: &[Tube], source: &str, f: impl Fn(&Tube) -> f64) -> f64 {
    match (
        find(tubes, "dist-err", source),
        find(tubes, "baseline", source),
    ) {
        (Some(a), Some(b)) if f(b) > 0.0 => f(a) / f(b),
        _ => f64::NAN,
    }
}

fn pct(x: f64) -> String {
    if x.is_finite() {
        format!("{:.0} %", 100.0 * x)
    } else {
        "—".into()
    }
}

fn d3(d: &[f64; 3]) -> String {
    format!("{:.4}, {:.4}, {:.4}", d[0], d[1], d[2])
}

fn target_volume() -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * TARGET_RADIUS.powi(3)
}

fn tube_row(out: &mut String, t: &Tube) {
    let _ = writeln!(
        out,
        "| {} | {} | {} | {:.4} | {:.5} | {:.2} | {:.5} |{}",
        t.source,
        t.agent,
        d3(&t.dmax_mps),
        t.umax_mps,
        t.volume_m3,
        t.volume_m3 / target_volume(),
        t.slice_area_m2,
        if t.touches_boundary {
            " (cut by the grid: a lower bound)"
        } else {
            ""
        }
    );
}

fn std_ratios(results: &Results, source: &str) -> Option<[f64; 3]> {
    let pick = |name: &str| -> Option<[f64; 3]> {
        if source == "ours" {
            results
                .stats
                .iter()
                .find(|s| s.agent == name)
                .map(|s| s.std_m)
        } else {
            let cov = if name == "baseline" {
                stats::PAPER_BASELINE_COV
            } else {
                stats::PAPER_DIST_ERR_COV
            };
            Some(if source == READ_VAR {
                stats::std_of(&cov)
            } else {
                [cov[0][0], cov[1][1], cov[2][2]]
            })
        }
    };
    let (a, b) = (pick("dist-err")?, pick("baseline")?);
    Some([0, 1, 2].map(|i| a[i] / b[i]))
}

/// The markdown section.
pub fn render(r: &Results) -> String {
    let mut s = String::new();
    render_tubes(&mut s, r);
    render_claims(&mut s, r);
    let _ = writeln!(s, "### Beyond the paper: the tube of the trained policy\n");
    if r.policies.is_empty() {
        let _ = writeln!(s, "No trained models found, so no policy tubes.\n");
    } else {
        render_policy_tubes(&mut s, r);
        render_closed_loop(&mut s, r);
    }
    for n in &r.notes {
        let _ = writeln!(s, "Note: {n}\n");
    }
    let phases: Vec<String> = r
        .timings
        .iter()
        .map(|(n, t)| format!("{n} {t:.1} s"))
        .collect();
    let _ = writeln!(
        s,
        "Computed in {:.1} s on {} threads by `policy::reachability::report::section` ({}).",
        r.wall_s,
        rayon::current_num_threads(),
        phases.join(", ")
    );
    s
}

/// The set-up and the bang-bang tubes of every agent's statistics, ours and the paper's.
fn render_tubes(s: &mut String, r: &Results) {
    let c = &r.config;
    let _ = writeln!(
        s,
        "## Reachability (figs brt_base, brt_dist_err, brts_cmp)\n"
    );
    let _ = writeln!(
        s,
        "The paper's backward reachable tubes of ẋ = u + d (eq. `opt_c_dyn` read in continuous time), \
bang-bang control |u_i| ≤ u_max (eq. `opt_u`) against the adversarial box disturbance |d_i| ≤ d_i \
(eq. `opt_d`), target the ball of radius {TARGET_RADIUS} m at (0, 0, 1), solved by the `reach` crate \
({}). Rates from per-step quantities: one RL step lasts T = {:.3} s (measured), so u_max = 0.05 m / T \
= {:.4} m/s and d_i = std_i / T, one standard deviation of the action errors under the 0.075 N xyz \
wind (`docs/data/err-stats/<agent>.json`, written by `policy eval`). τ = {} s on a {}³ grid over \
[{:.3}, {:.3}]² × [{:.3}, {:.3}] m; the long horizon τ = {} s on a {}³ grid over [{:.3}, {:.3}]² × \
[{:.3}, {:.3}] m. Volumes in m³ (the target ball alone is {:.5} m³), slice areas in m².\n",
        c.scheme,
        c.step_seconds,
        c.umax_mps,
        c.tau_paper_s,
        c.n_paper,
        c.grid_paper.0[0],
        c.grid_paper.1[0],
        c.grid_paper.0[2],
        c.grid_paper.1[2],
        c.tau_long_s,
        c.n_long,
        c.grid_long.0[0],
        c.grid_long.1[0],
        c.grid_long.0[2],
        c.grid_long.1[2],
        target_volume(),
    );
    let _ = writeln!(
        s,
        "| errors from | agent | d_x, d_y, d_z (m/s) | u_max (m/s) | volume (m³) | ÷ target | z = 1 slice (m²) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for t in r.ours.iter().chain(&r.paper) {
        tube_row(s, t);
    }
    let _ = writeln!(
        s,
        "\nThe paper's tables read two ways, in the same frame (T = {:.3} s): the covariance entries as \
variances (std_i = √Σ_ii m) or as standard deviations (std_i = Σ_ii m). Where d_i ≥ u_max on every \
axis the tube is the target ball itself.\n",
        c.step_seconds
    );
}

/// The paper's claims judged on the tubes, and where the figures and data are.
fn render_claims(s: &mut String, r: &Results) {
    let c = &r.config;
    let _ = writeln!(s, "**The paper's claims, judged on these numbers** (rules in `policy::reachability::claims`: \"much larger\" = ratio ≥ {}, partly if > {}):\n", claims::MUCH_LARGER, claims::LARGER);
    for source in ["ours", READ_VAR, READ_STD] {
        if let Some(q) = std_ratios(r, source) {
            let _ = writeln!(
                s,
                "- *\"clearly the covariances of the dist-err model are significantly lower\"* ({source}): \
std dist-err / baseline per axis {:.2}, {:.2}, {:.2} → **{}**.",
                q[0],
                q[1],
                q[2],
                claims::lower_on_axes(&q).text()
            );
        }
    }
    for source in ["ours", READ_VAR, READ_STD] {
        let rv = ratio_of(&r.paper_and_ours(), source, |t| t.volume_m3);
        let ra = ratio_of(&r.paper_and_ours(), source, |t| t.slice_area_m2);
        if rv.is_finite() || ra.is_finite() {
            let _ = writeln!(
                s,
                "- *\"The reachability tube of the proposed model is much larger\"* ({source}, τ = {} s): \
volume dist-err / baseline = {:.2} → **{}**; z = 1 slice (fig brts_cmp) {:.2} → **{}**.",
                c.tau_paper_s,
                rv,
                claims::much_larger(rv).text(),
                ra,
                claims::much_larger(ra).text()
            );
        }
    }
    let rl = ratio_of(&r.ours_long, "ours", |t| t.volume_m3);
    let _ = writeln!(
        s,
        "- The same claim at τ = {} s (ours): volume dist-err / baseline = {:.2} → **{}**.",
        c.tau_long_s,
        rl,
        claims::much_larger(rl).text()
    );
    let _ = writeln!(
        s,
        "- *\"the bang-bang policy drives the agent to the destination\"* (figs opt_u_xy, opt_u_xz): \
u·(c − x) > 0 at {} of the nodes → **{}** (by construction of eq. `opt_u`).\n",
        pct(r.opt_u_toward),
        claims::fraction(r.opt_u_toward, 0.999, 0.9).text()
    );
    let _ = writeln!(
        s,
        "Figures: `figures/brt_base.png`, `figures/brt_dist_err.png` (the τ = {} s tubes' surfaces in 3-D, \
our statistics), `figures/brts_cmp.png` (their z = 1 slices overlaid), `figures/opt_u_xy.png`, \
`figures/opt_u_xz.png` (eq. `opt_u` toward (0, 0, 1)), `figures/brt_policy_cmp.png` (z = 1 slices \
at τ = {} s, bang-bang against the trained policies). Data: `data/reach/<agent>/summary.json`, \
`slice_z_tau3.csv`, `slice_z_tau{}.csv`, `rollouts.csv`; `data/reach/paper/summary.json`.\n",
        c.tau_paper_s, c.tau_long_s, c.tau_long_s
    );
}

/// The trained policies' own tubes beside the bang-bang ones, and the claims about them.
fn render_policy_tubes(s: &mut String, r: &Results) {
    let c = &r.config;
    let _ = writeln!(
        s,
        "At every grid node the control is the network's deterministic action for the hover \
observation there (attitude level, velocities and error states zero), as the velocity \
0.05 m·a[0:3] / T; the disturbance is adversarial within the same measured box (`reach::Feedback`, the solver crate). \
Time scale: one RL action is a {:.0}-s closed-loop move, so the paper's τ = {} s is {:.1} actions and \
can grow the target by at most u_max·τ = {:.3} m; τ = {} s ({:.0} actions, up to {:.2} m) is where the \
tubes say something about the policy.\n",
        c.step_seconds,
        c.tau_paper_s,
        c.tau_paper_s / c.step_seconds,
        c.umax_mps * c.tau_paper_s,
        c.tau_long_s,
        c.tau_long_s / c.step_seconds,
        c.umax_mps * c.tau_long_s
    );
    let _ = writeln!(
        s,
        "| agent | τ (s) | bang-bang volume | policy volume | policy ÷ bang-bang | z = 1 slice, bang-bang / policy | cos∠(u, u*) | ‖u‖ ÷ ‖u*‖ | toward target |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    for p in &r.policies {
        for t in &p.tubes {
            let bb = if t.tau_s == c.tau_paper_s {
                &r.ours
            } else {
                &r.ours_long
            };
            let Some(b) = bb.iter().find(|b| b.agent == p.agent) else {
                continue;
            };
            let long = t.tau_s == c.tau_long_s;
            let l = &p.likeness;
            let _ = writeln!(
                s,
                "| {} | {} | {:.5} | {:.5} | {:.2} | {:.4} / {:.4} | {} | {} | {} |",
                p.agent,
                t.tau_s,
                b.volume_m3,
                t.volume_m3,
                t.volume_m3 / b.volume_m3,
                b.slice_area_m2,
                t.slice_area_m2,
                if long {
                    format!("{:.2}", l.mean_cos)
                } else {
                    "".into()
                },
                if long {
                    format!("{:.2}", l.speed_ratio)
                } else {
                    "".into()
                },
                if long {
                    pct(l.toward_center)
                } else {
                    "".into()
                },
            );
        }
    }
    let _ = writeln!(
        s,
        "\n(cos∠, speed ratio and \"toward target\" compare the policy's field with eq. `opt_u` over the \
τ = {} s grid.)\n",
        c.tau_long_s
    );
    for p in &r.policies {
        if let (Some(t), Some(b)) = (
            p.tubes.iter().find(|t| t.tau_s == c.tau_long_s),
            r.ours_long.iter().find(|b| b.agent == p.agent),
        ) {
            let q = t.volume_m3 / b.volume_m3;
            let _ = writeln!(
                s,
                "- *\"the optimal RL policy under no disturbance is similar to a bang-bang control policy\"* \
({}, τ = {} s): policy tube ÷ bang-bang tube = {:.2} → **{}**.",
                p.agent,
                c.tau_long_s,
                q,
                claims::similar(q).text()
            );
        }
    }
    let pol = |name: &str| {
        r.policies
            .iter()
            .find(|p| p.agent == name)
            .and_then(|p| p.tubes.iter().find(|t| t.tau_s == c.tau_long_s))
            .map(|t| t.volume_m3)
    };
    if let (Some(a), Some(b)) = (pol("dist-err"), pol("baseline")) {
        let q = if b > 0.0 { a / b } else { f64::NAN };
        let _ = writeln!(
            s,
            "- The paper's claim for the policies themselves (τ = {} s): policy tube dist-err ÷ baseline = {:.2} → **{}**.",
            c.tau_long_s,
            q,
            claims::much_larger(q).text()
        );
    }
}

/// The tubes' promises against the real closed loop flown from the grid.
fn render_closed_loop(s: &mut String, r: &Results) {
    let c = &r.config;
    let _ = writeln!(
        s,
        "\n**Against the real closed loop.** From {} starts per horizon (26 rays from the target centre, \
{} radii up to the grid's half-width), the vehicle starts at rest in the air and flies its policy for τ under a constant wind: the tube's \
adversary (0.075 N per axis pointing away from the target) or the statistics' 0.075 N xyz. \
\"in → reached\": of the starts a tube puts inside, the fraction that entered the target within τ; \
\"reached → in\": of the starts that reached, the fraction the tube puts inside; \
\"fastest closing\": the largest (distance to the ball) / τ among the starts that reached, to hold \
against u_max.\n",
        r.policies
            .first()
            .and_then(|p| p.rollouts.first())
            .map(|ro| ro.flights.len())
            .unwrap_or(0),
        r.policies
            .first()
            .and_then(|p| p.rollouts.first())
            .map(|ro| ro.flights.len() / 26)
            .unwrap_or(0)
    );
    let _ = writeln!(
        s,
        "| agent | τ (s) | wind | starts | reached | fastest closing (m/s) | policy tube: in | in → reached | reached → in | bang-bang tube: in | in → reached | reached → in |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for p in &r.policies {
        for ro in &p.rollouts {
            let reached = ro.flights.iter().filter(|f| f.reached).count();
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {:.4} | {} | {} | {} | {} | {} | {} |",
                p.agent,
                ro.tau_s,
                ro.wind,
                ro.flights.len(),
                reached,
                closing_speed(&ro.flights, ro.tau_s),
                ro.policy.tube_in,
                pct(ro.policy.inside_reached()),
                pct(ro.policy.reached_inside()),
                ro.bang_bang.tube_in,
                pct(ro.bang_bang.inside_reached()),
                pct(ro.bang_bang.reached_inside()),
            );
        }
    }
    let _ = writeln!(s);
    for p in &r.policies {
        for tau in [c.tau_paper_s, c.tau_long_s] {
            let pool = |pick: fn(&Rollouts) -> &Agreement| {
                p.rollouts.iter().filter(|ro| ro.tau_s == tau).fold(
                    Agreement::default(),
                    |mut acc, ro| {
                        let a = pick(ro);
                        acc.n += a.n;
                        acc.tube_in += a.tube_in;
                        acc.in_reached += a.in_reached;
                        acc.tube_out += a.tube_out;
                        acc.out_reached += a.out_reached;
                        acc
                    },
                )
            };
            let (pa, ba) = (pool(|ro| &ro.policy), pool(|ro| &ro.bang_bang));
            let _ = writeln!(
                s,
                "- {}, τ = {} s, both winds: of the starts its policy tube promises ({}), {:.1} % reached → the \
promise **{}**; the tube holds {} of the starts that reached, and agrees with {:.1} % of all. \
The bang-bang tube: {} of {} promised reached, holds {} of those that reached.",
                p.agent,
                tau,
                pa.tube_in,
                100.0 * pa.inside_reached(),
                claims::fraction(pa.inside_reached(), 0.9, 0.7).text(),
                pct(pa.reached_inside()),
                100.0 * pa.accuracy(),
                pct(ba.inside_reached()),
                ba.tube_in,
                pct(ba.reached_inside()),
            );
        }
    }
    let _ = writeln!(s);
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

/// Nodes on the tube's surface: inside, with an axis neighbour outside.
fn surface(grid: &Grid, values: &[f64]) -> Vec<(f64, f64, f64)> {
    let n = grid.shape();
    let st = grid.strides();
    let mut out = Vec::new();
    let mut idx = [0usize; MAX_DIM];
    let mut x = [0.0; MAX_DIM];
    for k in 0..grid.len() {
        if values[k] > 0.0 {
            continue;
        }
        grid.unravel(k, &mut idx);
        let edge = (0..3).any(|a| {
            idx[a] == 0 || idx[a] == n[a] - 1 || values[k - st[a]] > 0.0 || values[k + st[a]] > 0.0
        });
        if edge {
            grid.point(k, &mut x);
            out.push((x[0], x[1], x[2]));
        }
    }
    out
}

fn plot_err(e: marq_plot::PlotError) -> String {
    e.0
}

fn slice_mask(grid: &Grid, values: &[f64]) -> Result<(Grid, Vec<bool>), String> {
    let (g, v) = sets::slice(grid, values, 2, TARGET_CENTER[2]).map_err(|e| e.0)?;
    Ok((g, v.iter().map(|v| *v <= 0.0).collect()))
}

/// The cells of a 2-D mask on its edge (inside, with an axis neighbour outside or at the border):
/// outlines, so four overlaid sets stay readable.
fn ring(g: &Grid, m: &[bool]) -> Vec<bool> {
    let (nx, ny) = (g.shape()[0], g.shape()[1]);
    (0..nx * ny)
        .map(|k| {
            let (i, j) = (k / ny, k % ny);
            m[k] && (i == 0
                || j == 0
                || i == nx - 1
                || j == ny - 1
                || !m[k - ny]
                || !m[k + ny]
                || !m[k - 1]
                || !m[k + 1])
        })
        .collect()
}

fn mask_extent(g: &Grid) -> ((f64, f64), (f64, f64)) {
    let h = g.spacing();
    (
        (g.lo()[0] - h[0] / 2.0, g.hi()[0] + h[0] / 2.0),
        (g.lo()[1] - h[1] / 2.0, g.hi()[1] + h[1] / 2.0),
    )
}

/// figs brt_base, brt_dist_err, brts_cmp, opt_u_xy, opt_u_xz, brt_policy_cmp.
pub fn figures(r: &Results, grids: &Grids, dir: &Path) -> Result<(), String> {
    let g = &grids.paper;
    let range3 = (
        (g.lo()[0], g.hi()[0]),
        (g.lo()[1], g.hi()[1]),
        (g.lo()[2], g.hi()[2]),
    );
    for (agent, file) in [
        ("baseline", "brt_base.png"),
        ("dist-err", "brt_dist_err.png"),
    ] {
        if let Some(t) = find(&r.ours, agent, "ours") {
            let pts = surface(g, &t.values);
            marq_plot::cloud3d(
                &dir.join(file),
                &format!(
                    "BRT {agent}, bang-bang, τ = {} s: {:.4} m³ (x, y, z up; m)",
                    t.tau_s, t.volume_m3
                ),
                range3,
                &[marq_plot::Cloud {
                    label: "tube surface",
                    points: &pts,
                }],
            )
            .map_err(plot_err)?;
        }
    }
    let mut layers: Vec<(String, Vec<bool>)> = Vec::new();
    let mut sg = None;
    for agent in ["baseline", "dist-err"] {
        if let Some(t) = find(&r.ours, agent, "ours") {
            let (gs, m) = slice_mask(g, &t.values)?;
            layers.push((format!("{agent} ({:.4} m²)", t.slice_area_m2), m));
            sg = Some(gs);
        }
    }
    if let Some(gs) = &sg {
        let refs: Vec<(&str, &[bool])> = layers.iter().map(|(n, m)| (n.as_str(), &m[..])).collect();
        marq_plot::masks(
            &dir.join("brts_cmp.png"),
            &marq_plot::Labels {
                title: &format!("BRTs at z = 1, bang-bang, τ = {} s", r.config.tau_paper_s),
                x: "x [m]",
                y: "y [m]",
            },
            mask_extent(gs),
            (gs.shape()[0], gs.shape()[1]),
            &refs,
        )
        .map_err(plot_err)?;
    }
    // eq. opt_u on a lattice of the long grid; arrows normalised so the diagonal ones span 0.8 of
    // the lattice spacing (every bang-bang component has the same size u_max).
    let gl = &grids.long;
    let (lo, hi) = (gl.lo(), gl.hi());
    let m = 13usize;
    let umax = r.config.umax_mps;
    for (file, plane, second) in [
        ("opt_u_xy.png", "XY plane, z = 1", 1usize),
        ("opt_u_xz.png", "XZ plane, y = 0", 2),
    ] {
        let sp = (hi[0] - lo[0]) / (m - 1) as f64;
        let scale = 0.8 * sp / (std::f64::consts::SQRT_2 * umax);
        let mut arrows = Vec::new();
        for i in 0..m {
            for j in 0..m {
                let a = lo[0] + i as f64 * sp;
                let b = lo[second] + j as f64 * (hi[second] - lo[second]) / (m - 1) as f64;
                let mut x = TARGET_CENTER;
                x[0] = a;
                x[second] = b;
                let p: Vec<f64> = (0..3).map(|k| x[k] - TARGET_CENTER[k]).collect();
                let mut u = [0.0; 3];
                optimal_control(&[umax; 3], &p, &mut u);
                arrows.push((a, b, u[0] * scale, u[second] * scale));
            }
        }
        let dest = (TARGET_CENTER[0], TARGET_CENTER[second]);
        marq_plot::quiver(
            &dir.join(file),
            &marq_plot::Labels {
                title: &format!("Optimal (bang-bang) controls, {plane}; |u_i| = {umax:.4} m/s"),
                x: "x [m]",
                y: if second == 1 { "y [m]" } else { "z [m]" },
            },
            ((lo[0] - sp, hi[0] + sp), (lo[second] - sp, hi[second] + sp)),
            &[marq_plot::Arrows {
                label: "u* (eq. opt_u)",
                arrows: &arrows,
            }],
            &[("destination", dest)],
        )
        .map_err(plot_err)?;
    }
    if !r.policies.is_empty() {
        let mut layers: Vec<(String, Vec<bool>)> = Vec::new();
        let mut sg = None;
        for agent in ["baseline", "dist-err"] {
            if let Some(b) = find(&r.ours_long, agent, "ours") {
                let (gs, m) = slice_mask(gl, &b.values)?;
                layers.push((format!("bang-bang {agent}"), ring(&gs, &m)));
                sg = Some(gs);
            }
        }
        for agent in ["baseline", "dist-err"] {
            if let Some(t) = r
                .policies
                .iter()
                .find(|p| p.agent == agent)
                .and_then(|p| p.tubes.iter().find(|t| t.tau_s == r.config.tau_long_s))
            {
                let (gs, m) = slice_mask(gl, &t.values)?;
                layers.push((format!("policy {agent}"), ring(&gs, &m)));
                sg = Some(gs);
            }
        }
        if let Some(gs) = &sg {
            let refs: Vec<(&str, &[bool])> =
                layers.iter().map(|(n, m)| (n.as_str(), &m[..])).collect();
            marq_plot::masks(
                &dir.join("brt_policy_cmp.png"),
                &marq_plot::Labels {
                    title: &format!(
                        "BRT outlines at z = 1, τ = {} s: bang-bang vs the trained policy",
                        r.config.tau_long_s
                    ),
                    x: "x [m]",
                    y: "y [m]",
                },
                mask_extent(gs),
                (gs.shape()[0], gs.shape()[1]),
                &refs,
            )
            .map_err(plot_err)?;
        }
    }
    Ok(())
}

fn slice_rows(grid: &Grid, cols: &[&[f64]]) -> Result<(Vec<Vec<String>>, usize), String> {
    let mut sliced = Vec::new();
    let mut sub = None;
    for c in cols {
        let (g, v) = sets::slice(grid, c, 2, TARGET_CENTER[2]).map_err(|e| e.0)?;
        sliced.push(v);
        sub = Some(g);
    }
    let Some(g) = sub else {
        return Ok((vec![], 0));
    };
    let mut x = [0.0; MAX_DIM];
    let rows = (0..g.len())
        .map(|k| {
            g.point(k, &mut x);
            // µm and sub-µm values: the CSVs stay small and lose nothing the grid resolves.
            let mut row = vec![format!("{:.6}", x[0]), format!("{:.6}", x[1])];
            row.extend(sliced.iter().map(|v| format!("{:.7}", v[k])));
            row
        })
        .collect();
    Ok((rows, g.len()))
}

/// `data/reach/<agent>/{summary.json, slice_z_tau3.csv, slice_z_tau<L>.csv, rollouts.csv}` and
/// `data/reach/paper/summary.json`.
pub fn write_data(r: &Results, grids: &Grids, dir: &Path) -> Result<(), String> {
    for (st, (short, long)) in r.stats.iter().zip(r.ours.iter().zip(&r.ours_long)) {
        let d = dir.join(&st.agent);
        let pol = r.policies.iter().find(|p| p.agent == st.agent);
        let summary = serde_json::json!({
            "agent": st.agent,
            "err_stats": st,
            "config": r.config,
            "timings_s": r.timings,
            "bang_bang": [short, long],
            "policy": pol.map(|p| serde_json::json!({
                "tubes": p.tubes,
                "likeness": p.likeness,
                "rollouts": p.rollouts.iter().map(|ro| serde_json::json!({
                    "tau_s": ro.tau_s, "wind": ro.wind, "starts": ro.flights.len(),
                    "reached": ro.flights.iter().filter(|f| f.reached).count(),
                    "policy_tube": ro.policy, "bang_bang_tube": ro.bang_bang,
                })).collect::<Vec<_>>(),
            })),
        });
        write_json(&d.join("summary.json"), &summary)?;
        for (grid, bb, tau, file) in [
            (
                &grids.paper,
                short,
                r.config.tau_paper_s,
                "slice_z_tau3.csv".to_string(),
            ),
            (
                &grids.long,
                long,
                r.config.tau_long_s,
                format!("slice_z_tau{}.csv", r.config.tau_long_s),
            ),
        ] {
            let pt = pol.and_then(|p| p.tubes.iter().find(|t| t.tau_s == tau));
            let mut cols: Vec<&[f64]> = vec![&bb.values];
            let mut header = vec!["x", "y", "v_bang_bang"];
            if let Some(t) = pt {
                cols.push(&t.values);
                header.push("v_policy");
            }
            let (rows, _) = slice_rows(grid, &cols)?;
            write_csv(&d.join(file), &header, rows)?;
        }
        if let Some(p) = pol {
            let rows = p.rollouts.iter().flat_map(|ro| {
                ro.flights
                    .iter()
                    .zip(ro.v_policy.iter().zip(&ro.v_bang_bang))
                    .map(|(f, (vp, vb))| {
                        vec![
                            ro.tau_s.to_string(),
                            ro.wind.clone(),
                            format!("{:.6}", f.start[0]),
                            format!("{:.6}", f.start[1]),
                            format!("{:.6}", f.start[2]),
                            f.reached.to_string(),
                            format!("{:.6}", f.min_distance),
                            format!("{:.6}", vp),
                            format!("{:.6}", vb),
                        ]
                    })
                    .collect::<Vec<_>>()
            });
            write_csv(
                &d.join("rollouts.csv"),
                &[
                    "tau_s",
                    "wind",
                    "x",
                    "y",
                    "z",
                    "reached",
                    "min_distance_m",
                    "v_policy",
                    "v_bang_bang",
                ],
                rows,
            )?;
        }
    }
    write_json(
        &dir.join("paper").join("summary.json"),
        &serde_json::json!({
            "tables": {"baseline": stats::PAPER_BASELINE_COV, "dist-err": stats::PAPER_DIST_ERR_COV},
            "tubes": r.paper,
            "config": r.config,
        }),
    )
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
