//! The report: turns experiment results into `docs/results.md` (every table with the paper's values
//! beside ours, the two profiles side by side, and one verdict per claim of the paper weighed by
//! its effect size, `effect`) and the evaluation figures. Pure rendering; the `policy report`
//! command gathers the inputs by running the experiments on the shipped models.
//!
//! The metric tables lead with the metrics as the paper's code computed them (its sampled rollout,
//! RL-step positions, `eval::CodeMetrics`), with marq's physics-rate variant of the deterministic
//! episode beside them; the verdicts use the former, which is what the paper's numbers are.

use crate::effect::{self, Effect, Scale, Verdict};
use crate::experiments::eval::{CodeMetrics, Direction, Episode, ErrorStats};
use crate::experiments::random_walk;
use crate::experiments::stats::Gaussian3;
use crate::paper;
use flight::Profile;
use marq_plot::{chart, Labels, Series};
use serde::Serialize;
use std::fmt::Write;
use std::path::Path;

mod claims;
mod figures;

use claims::*;
pub use figures::{eval_figures, metrics_rows, METRICS_HEADER};

/// How one agent was trained (from its model card).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Training {
    pub seed: u64,
    pub steps: u64,
    /// Environments the learner ran.
    pub n_envs: usize,
    pub wall_s: f64,
    pub final_mean_return: f64,
}

/// One agent's evaluation over its seeds.
#[derive(Clone, Debug, Serialize)]
pub struct AgentResults {
    pub agent: String,
    /// The profile it was trained and flown in.
    pub profile: Profile,
    pub training: Vec<Training>,
    /// `runs[seed][case]`, cases in `grid` order (x, z, xyz × the paper's magnitudes).
    pub runs: Vec<Vec<Episode>>,
    /// Per seed: action errors under the 0.075 N xyz wind.
    pub err_stats: Vec<ErrorStats>,
    /// Per seed: the deterministic returns on the grid of the paper's saved-model runs, from
    /// (1, 0, 0) (`reproduce::saved_model_cases`).
    pub saved_start: Vec<Vec<SavedCase>>,
}

/// One case of the saved models' grid.
#[derive(Clone, Debug, Serialize)]
pub struct SavedCase {
    pub direction: Direction,
    pub magnitude: f64,
    /// Σ R_nav of the deterministic episode.
    pub reward: f64,
}

/// Everything the report is built from.
#[derive(Clone, Debug)]
pub struct Inputs {
    pub random_walk: random_walk::Report,
    pub agents: Vec<AgentResults>,
    /// Further sections (reachability, multi-objective), already rendered as markdown.
    pub sections: Vec<String>,
    /// The command that regenerates the report, quoted at the top.
    pub command: String,
}

/// Mean and sample standard deviation.
pub fn mean_sd(xs: &[f64]) -> (f64, f64) {
    let n = xs.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let m = xs.iter().sum::<f64>() / n as f64;
    if n == 1 {
        return (m, 0.0);
    }
    let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64;
    (m, v.sqrt())
}

fn pm(xs: &[f64], digits: usize) -> String {
    let (m, s) = mean_sd(xs);
    if xs.len() > 1 {
        format!("{m:.digits$} ± {s:.digits$}")
    } else {
        format!("{m:.digits$}")
    }
}

/// Find the paper's row for a case.
fn paper_row(direction: Direction, magnitude: f64) -> Option<&'static paper::MetricsRow> {
    paper::METRICS
        .iter()
        .find(|r| r.0 == direction.name() && (r.1 - magnitude).abs() < 1e-9)
}

fn paper_index(agent: &str) -> Option<usize> {
    paper::METRICS_AGENTS.iter().position(|a| *a == agent)
}

/// A metric of the paper's code (NaN for an episode flown without its sampled rollout).
fn code(e: &Episode, f: impl Fn(&CodeMetrics) -> f64) -> f64 {
    e.code.as_ref().map_or(f64::NAN, f)
}

fn code_distance(e: &Episode) -> f64 {
    code(e, |c| c.distance_travelled)
}
fn code_smoothness(e: &Episode) -> f64 {
    code(e, |c| c.smoothness)
}
fn code_ascent(e: &Episode) -> f64 {
    code(e, |c| c.ascent_step)
}
fn code_converged(e: &Episode) -> f64 {
    code(e, |c| c.converged as u8 as f64)
}

impl AgentResults {
    /// The metric of case `k` across seeds.
    fn across(&self, k: usize, f: impl Fn(&Episode) -> f64) -> Vec<f64> {
        self.runs.iter().filter_map(|r| r.get(k)).map(f).collect()
    }

    fn mean_of(&self, k: usize, f: impl Fn(&Episode) -> f64) -> f64 {
        mean_sd(&self.across(k, f)).0
    }

    /// Cases converged out of the first `n_cases`, each counted by its fraction of seeds.
    fn converged_cases(&self, n_cases: usize) -> f64 {
        (0..n_cases)
            .map(|k| self.mean_of(k, |e| e.converged as u8 as f64))
            .sum()
    }

    /// Trace of the action-error covariance under the 0.075 N xyz wind, mean over seeds.
    fn error_trace(&self) -> f64 {
        let t: Vec<f64> = self
            .err_stats
            .iter()
            .map(|s| s.cov[0][0] + s.cov[1][1] + s.cov[2][2])
            .collect();
        mean_sd(&t).0
    }

    /// Per seed: the grid mean of `f`.
    fn seed_means(&self, f: impl Fn(&Episode) -> f64) -> Vec<f64> {
        self.runs
            .iter()
            .map(|r| effect::mean(r.iter().map(&f)))
            .collect()
    }

    /// The deterministic return of the saved models' zero-wind case from (1, 0, 0), per seed.
    fn saved_zero_wind(&self) -> Vec<f64> {
        self.saved_start
            .iter()
            .filter_map(|r| r.iter().find(|c| c.magnitude == 0.0).map(|c| c.reward))
            .collect()
    }

    /// The deterministic zero-wind return from (2, 0, 0), per seed.
    fn zero_wind(&self) -> Vec<f64> {
        self.runs
            .iter()
            .filter_map(|r| r.iter().find(|e| e.magnitude == 0.0).map(|e| e.reward))
            .collect()
    }
}

fn cases(agents: &[&AgentResults]) -> Vec<(Direction, f64)> {
    agents
        .first()
        .and_then(|a| a.runs.first())
        .map(|r| r.iter().map(|e| (e.direction, e.magnitude)).collect())
        .unwrap_or_default()
}

/// The agents of one profile, in the order they were evaluated.
fn of_profile(inp: &Inputs, profile: Profile) -> Vec<&AgentResults> {
    inp.agents.iter().filter(|a| a.profile == profile).collect()
}

/// The profiles present, in the order the report shows them.
fn profiles(inp: &Inputs) -> Vec<Profile> {
    crate::reproduce::REPORTED
        .into_iter()
        .filter(|p| inp.agents.iter().any(|a| a.profile == *p))
        .collect()
}

/// A column of a metric table: a heading and the per-episode value.
struct Column<'a> {
    head: &'a str,
    f: &'a dyn Fn(&Episode) -> f64,
}

/// The paper's value of one grid row's metric, as a table cell.
type PaperCell = dyn Fn(&paper::MetricsRow, usize) -> String;

fn metric_table(
    out: &mut String,
    agents: &[&AgentResults],
    title: &str,
    digits: usize,
    columns: &[Column],
    theirs: Option<&PaperCell>,
) {
    let _ = writeln!(out, "\n### {title}\n");
    let mut head = String::from("| direction | N |");
    let mut rule = String::from("|---|---|");
    for a in agents {
        for c in columns {
            let _ = write!(head, " {} ({}) |", a.agent, c.head);
            rule.push_str("---|");
        }
        if theirs.is_some() {
            let _ = write!(head, " {} (paper) |", a.agent);
            rule.push_str("---|");
        }
    }
    let _ = writeln!(out, "{head}\n{rule}");
    for (k, (d, m)) in cases(agents).into_iter().enumerate() {
        let mut row = format!("| {} | {:+.3} |", d.name(), m);
        for a in agents {
            for c in columns {
                let _ = write!(row, " {} |", pm(&a.across(k, c.f), digits));
            }
            if let Some(t) = theirs {
                let p = match (paper_row(d, m), paper_index(&a.agent)) {
                    (Some(r), Some(i)) => t(r, i),
                    _ => "–".into(),
                };
                let _ = write!(row, " {p} |");
            }
        }
        let _ = writeln!(out, "{row}");
    }
}

fn cov_table(out: &mut String, title: &str, cov: &[[f64; 3]; 3], mean: &[f64; 3]) {
    let _ = writeln!(
        out,
        "\n{title}\n\n| | x_e | y_e | z_e | mean |\n|---|---|---|---|---|"
    );
    for (i, axis) in ["x_e", "y_e", "z_e"].iter().enumerate() {
        let _ = writeln!(
            out,
            "| {axis} | {:.6} | {:.6} | {:.6} | {:+.6} |",
            cov[i][0], cov[i][1], cov[i][2], mean[i]
        );
    }
}

/// "m ± sd" of per-seed values, or "–".
fn cell(xs: &[f64], digits: usize) -> String {
    if xs.is_empty() || xs.iter().all(|x| x.is_nan()) {
        "–".into()
    } else {
        pm(xs, digits)
    }
}

/// The summary of both profiles beside the paper's: per agent, the grid's converged count, mean
/// distance, median smoothness and mean ascent step as the paper's code computed them, and the
/// zero-wind returns.
fn side_by_side(out: &mut String, inp: &Inputs) {
    let ps = profiles(inp);
    let _ = writeln!(
        out,
        "\n## The two profiles side by side\n\nPer agent over the 15 cases of the grid, the paper's code's metrics (its sampled rollout after the deterministic episode, RL-step positions): converged cases (within 0.20 m of the goal at the last logged step), mean distance travelled [m], median smoothness (mean ‖second difference‖² [m²]), mean ascent step (the first 5 executed steps [m]); and the deterministic zero-wind return Σ R_nav from (2, 0, 0). Ours: mean ± sd over seeds. `paper-code`: the paper's experiment as its code ran it; `physical`: the same at 240 Hz physics (module `flight::profile`).\n"
    );
    let mut head = String::from("| agent |");
    let mut rule = String::from("|---|");
    for m in ["converged", "distance", "smoothness", "ascent"] {
        let _ = write!(head, " {m} (paper) |");
        rule.push_str("---|");
        for p in &ps {
            let _ = write!(head, " {m} ({}) |", p.name());
            rule.push_str("---|");
        }
    }
    for p in &ps {
        let _ = write!(head, " zero-wind return ({}) |", p.name());
        rule.push_str("---|");
    }
    let _ = writeln!(out, "{head}\n{rule}");
    let names = [
        "baseline",
        "dist",
        "dist-err",
        "dist-err-u",
        "lstm",
        "dist-err-learned",
    ];
    for name in names {
        let per: Vec<Option<&AgentResults>> = ps
            .iter()
            .map(|p| {
                inp.agents
                    .iter()
                    .find(|a| a.agent == name && a.profile == *p)
            })
            .collect();
        if per.iter().all(|a| a.is_none()) {
            continue;
        }
        let mut row = format!("| {name} |");
        type Summary = fn(&AgentResults) -> Vec<f64>;
        let metrics: [(Summary, Option<f64>, usize); 4] = [
            (
                |a| {
                    a.seed_means(code_converged)
                        .iter()
                        .map(|x| 15.0 * x)
                        .collect()
                },
                paper_column(name, paper_converged).map(|c| c.iter().sum()),
                1,
            ),
            (
                |a| a.seed_means(code_distance),
                paper_column(name, paper_distance).map(|c| effect::mean(c.iter().copied())),
                2,
            ),
            (
                |a| {
                    a.runs
                        .iter()
                        .map(|r| effect::median(r.iter().map(code_smoothness).collect()))
                        .collect()
                },
                paper_column(name, paper_smoothness).map(effect::median),
                4,
            ),
            (
                |a| a.seed_means(code_ascent),
                paper_column(name, paper_ascent).map(|c| effect::mean(c.iter().copied())),
                3,
            ),
        ];
        for (f, paper, d) in metrics {
            let _ = write!(
                row,
                " {} |",
                paper.map_or("–".into(), |v| format!("{v:.d$}"))
            );
            for a in &per {
                let _ = write!(row, " {} |", a.map_or("–".into(), |a| cell(&f(a), d)));
            }
        }
        for a in &per {
            let _ = write!(
                row,
                " {} |",
                a.map_or("–".into(), |a| cell(&a.zero_wind(), 1))
            );
        }
        let _ = writeln!(out, "{row}");
    }
}

/// The zero-wind returns beside those of the paper's saved models, and the saved models' grid.
fn saved_models(out: &mut String, inp: &Inputs) {
    let ps = profiles(inp);
    let _ = writeln!(
        out,
        "\n## Against the paper's saved models (docs/sources.md, the paper's code: saved artefacts)\n\n\
         The paper's public code ships four trained models with their deterministic test returns (`ext_dists_res_df.csv`, `policy/src/paper.rs`). \
         Its test script at that commit started them at (1, 0, 0), not at the paper's (2, 0, 0): `INIT_XYZS = (1, 0, 0)` in `test_nav.py` and `test_nav_err.py`, \
         and every logged trajectory of those runs begins at x = 1 (the paper says (2, 0, 0); the files say otherwise). \
         So ours are flown from (1, 0, 0) on the same 13 cases for the comparison, and from (2, 0, 0) beside. Zero wind, Σ R_nav over 102 deterministic steps, mean ± sd over seeds:\n"
    );
    let mut head = String::from("| agent | saved model (paper's code, from (1, 0, 0)) |");
    let mut rule = String::from("|---|---|");
    for p in &ps {
        let _ = write!(
            head,
            " {} from (1, 0, 0) | {} from (2, 0, 0) |",
            p.name(),
            p.name()
        );
        rule.push_str("---|---|");
    }
    let _ = writeln!(out, "{head}\n{rule}");
    for (i, name) in paper::SAVED_AGENTS.iter().enumerate() {
        let mut row = format!("| {name} | {:.1} |", paper::SAVED_RETURNS[0].2[i]);
        for p in &ps {
            let a = inp
                .agents
                .iter()
                .find(|a| a.agent == *name && a.profile == *p);
            let _ = write!(
                row,
                " {} | {} |",
                a.map_or("–".into(), |a| cell(&a.saved_zero_wind(), 1)),
                a.map_or("–".into(), |a| cell(&a.zero_wind(), 1))
            );
        }
        let _ = writeln!(out, "{row}");
    }
    let _ = writeln!(
        out,
        "\nThe whole saved-model grid (Σ R_nav from (1, 0, 0); ours mean over seeds):\n"
    );
    let mut head = String::from("| direction | N |");
    let mut rule = String::from("|---|---|");
    for name in paper::SAVED_AGENTS {
        let _ = write!(head, " {name} (paper's code) |");
        rule.push_str("---|");
        for p in &ps {
            let _ = write!(head, " {name} ({}) |", p.name());
            rule.push_str("---|");
        }
    }
    let _ = writeln!(out, "{head}\n{rule}");
    for (k, (d, m)) in crate::reproduce::saved_model_cases()
        .into_iter()
        .enumerate()
    {
        let mut row = format!("| {} | {:+.3} |", d.name(), m);
        for name in paper::SAVED_AGENTS {
            let paper = paper_saved_costs(name).map_or(f64::NAN, |c| -c[k]);
            let _ = write!(row, " {paper:.1} |");
            for p in &ps {
                let a = inp
                    .agents
                    .iter()
                    .find(|a| a.agent == name && a.profile == *p);
                let v = a.map_or(f64::NAN, |a| {
                    -effect::mean(saved_costs(a).iter().map(|s| s[k]))
                });
                let _ = write!(
                    row,
                    " {} |",
                    if v.is_nan() {
                        "–".into()
                    } else {
                        format!("{v:.1}")
                    }
                );
            }
        }
        let _ = writeln!(out, "{row}");
    }
    let _ = writeln!(
        out,
        "\nWhat still differs, and why: the saved models are one run each of SB3 1.5.0 on PyBullet; ours are {} of marq's PPO on marq's integrator with PyBullet's body (no drag or ground effect, Bullet's damping) at the same 50 Hz. {SAVED_MODELS_GAP}",
        seed_counts(&of_profile(inp, Profile::PaperCode))
    );
}

/// "5 seeds each" or "5 seeds each (lstm: 1)": how many seeds each agent has.
fn seed_counts(agents: &[&AgentResults]) -> String {
    let n = |a: &AgentResults| a.training.len();
    let most = agents.iter().map(|a| n(a)).max().unwrap_or(0);
    let fewer: Vec<String> = agents
        .iter()
        .filter(|a| n(a) < most)
        .map(|a| format!("{}: {}", a.agent, n(a)))
        .collect();
    let each = format!("{most} seed{} each", if most == 1 { "" } else { "s" });
    if fewer.is_empty() {
        each
    } else {
        format!("{each} ({})", fewer.join(", "))
    }
}

/// The seeds a profile's training script trains per agent, and the script.
pub fn scripted_seeds(profile: Profile) -> Option<(u64, &'static str)> {
    match profile {
        Profile::PaperCode => Some((5, "scripts/train-paper-code.sh")),
        Profile::Physical => Some((3, "scripts/train-all.sh")),
        Profile::Flight => None,
    }
}

/// The agents shipped with fewer seeds than their profile's training script trains, as a
/// sentence (empty when every agent has all of them).
fn missing_seeds(agents: &[AgentResults]) -> String {
    let mut parts = Vec::new();
    for a in agents {
        let Some((n, script)) = scripted_seeds(a.profile) else {
            continue;
        };
        let have: Vec<u64> = a.training.iter().map(|t| t.seed).collect();
        let missing: Vec<String> = (0..n)
            .filter(|s| !have.contains(s))
            .map(|s| s.to_string())
            .collect();
        if !missing.is_empty() {
            parts.push(format!(
                "{} {} seed{} {} (`{script}` trains seeds 0–{})",
                a.profile.name(),
                a.agent,
                if missing.len() == 1 { "" } else { "s" },
                missing.join(", "),
                n - 1
            ));
        }
    }
    if parts.is_empty() {
        String::new()
    } else {
        format!(
            " Not shipped (not trained for this report): {}; that agent's means, spreads and intervals are over the seeds shipped, and one seed has no spread.",
            parts.join("; ")
        )
    }
}

/// What else separates the paper-code profile's returns from the saved models', and why.
const SAVED_MODELS_GAP: &str = "Left out of the paper-code profile are PyBullet's contact solver (marq's floor is a sticky plane; PyBullet's drone starts 12.5 mm into its plane and is pushed out), its multibody integrator (marq integrates the same rigid body by semi-implicit Euler with an exact quaternion exponential), SB3's implementation details and unseeded runs, and what the saved runs themselves did differently from the published scripts: \
their test start (1, 0, 0), their baseline and dist observing the 15-d state with the error, and the dist-err run of 2023-06-30 predating the change of its error weight from 1.0 to 0.5 (docs/sources.md, the paper's code: saved artefacts). \
The paper's own table came from later runs of the published scripts, from (2, 0, 0), whose models are not shipped.";

/// The markdown of `docs/results.md`.
pub fn render(inp: &Inputs) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Results\n\nGenerated by `{}` from the shipped models; do not edit by hand. Ours are mean ± \
         standard deviation over training seeds where an agent has several; the paper's values are \
         transcribed from its LaTeX source and its public code's saved runs (`policy/src/paper.rs`). \
         Data beside each table in `docs/data/` (`docs/data/paper-code/` for the paper-code profile).",
        inp.command
    );

    let _ = writeln!(
        out,
        "\n## Claims of the paper, on our evidence\n\n\
         Each claim is one statistic, ours (95 % bootstrap interval over training seeds, `policy::effect`) beside the paper's. \
         **holds**: the interval excludes no effect on the paper's side and contains the paper's size; \
         **stronger** / **weaker**: it excludes no effect on the paper's side but lies wholly beyond / short of the paper's size, \
         or (weaker) it does not exclude no effect; **opposite**: our estimate lies on the other side of no effect. \
         The metrics are the paper's code's (its sampled rollout, RL-step positions).\n"
    );
    for c in claim_lines(inp) {
        let _ = writeln!(out, "- {c}");
    }

    side_by_side(&mut out, inp);
    if inp.agents.iter().any(|a| !a.saved_start.is_empty()) {
        saved_models(&mut out, inp);
    }

    let rw = &inp.random_walk;
    let _ = writeln!(
        out,
        "\n## Random walk (table r_walk_stats, eq. r_walk_mag_est)\n\n{} uniform random actions (speed 0, as the paper's script), \
         closed-loop PID, the training disturbances in random order every 20 steps (physical profile). Data: `docs/data/random-walk.json`, \
         `random-walk-errors.csv`; figures `r_walk_err_dist.png`, `r_walk_err_mag.png`, `r_walk_traj.png`.",
        rw.steps
    );
    cov_table(&mut out, "Ours:", &rw.stats.cov, &rw.stats.mean);
    cov_table(&mut out, "Paper:", &paper::R_WALK_COV, &paper::R_WALK_MEAN);
    let paper_as_cov = Gaussian3 {
        n: 0,
        mean: paper::R_WALK_MEAN,
        cov: paper::R_WALK_COV,
    }
    .expected_norm(400_000, 1);
    let _ = writeln!(
        out,
        "\n| | ours | paper |\n|---|---|---|\n| E[‖e‖], Monte Carlo from N(μ, Σ) [m] | {:.5} | 0.08168 |\n| mean ‖e‖, empirical [m] | {:.5} | – |\n| mean ‖Δ‖ − ‖executed‖ [m] | {:.5} | – |\n| largest ‖e‖ [m] | {:.4} | \"as large as 13 cm\" |\n\n\
         Consistency check of the paper's own table: taking its matrix as a covariance, the same Monte Carlo gives \
         E[‖e‖] = {:.4} m, not 0.08168 m; the paper's estimate matches only if the tabulated entries are read as standard \
         deviations, so its matrix is not the covariance its caption says.",
        rw.expected_norm_mc, rw.mean_norm_empirical, rw.mean_magnitude_error, rw.max_norm, paper_as_cov
    );

    if !inp.agents.is_empty() {
        let _ = writeln!(
            out,
            "\n## Training\n\n| profile | agent | seeds | steps | envs | wall time [s] | final mean return |\n|---|---|---|---|---|---|---|"
        );
        for a in &inp.agents {
            let wall: Vec<f64> = a.training.iter().map(|t| t.wall_s).collect();
            let ret: Vec<f64> = a.training.iter().map(|t| t.final_mean_return).collect();
            let seeds: Vec<String> = a.training.iter().map(|t| t.seed.to_string()).collect();
            let steps = a.training.first().map(|t| t.steps).unwrap_or(0);
            let envs = a.training.first().map(|t| t.n_envs).unwrap_or(0);
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {} | {} | {} |",
                a.profile.name(),
                a.agent,
                seeds.join(", "),
                steps,
                envs,
                pm(&wall, 0),
                pm(&ret, 2)
            );
        }
        let _ = writeln!(
            out,
            "\nThe paper's stack trained at about {} RL steps/s ({} h per million steps for PPO, {} h for the LSTM). \
             Wall times depend on what else ran on the 2 shared cores (the runs went two at a time).{}",
            paper::PAPER_STEPS_PER_S_MLP,
            paper::PAPER_HOURS_PER_MILLION_MLP,
            paper::PAPER_HOURS_PER_MILLION_LSTM,
            missing_seeds(&inp.agents)
        );

        for p in profiles(inp) {
            grid_section(&mut out, &of_profile(inp, p), p);
        }
    }
    for s in &inp.sections {
        let _ = writeln!(out, "\n{s}");
    }
    out
}

/// The evaluation grid of one profile: reward, then each metric as the paper's code computed it,
/// marq's physics-rate variant, and the paper's; then the action-error statistics.
fn grid_section(out: &mut String, agents: &[&AgentResults], profile: Profile) {
    let rate = match profile {
        Profile::PaperCode => "50 Hz",
        _ => "240 Hz",
    };
    let _ = writeln!(
        out,
        "\n## Evaluation grid, {} profile (table metrics, figs rew_*, t_*, ae_*)\n\n\
         Start (2, 0, 0), goal (0, 0, 1), constant disturbance. Per case two flights on one env, as the paper's test script: \
         the deterministic episode (102 RL steps: the reward, and marq's variants of the metrics on its {rate} physics samples), \
         then two resets and 100 RL steps with sampled actions (the LSTM's state zeroed at every step), whose logged positions give \
         the metrics as the paper's code computed them (`code`). Data: `docs/data/metrics.csv`, `docs/data/{}eval-<agent>.json`.",
        profile.name(),
        if profile == Profile::PaperCode { "paper-code/" } else { "" }
    );
    let det = |e: &Episode| e.reward;
    metric_table(
        out,
        agents,
        "Cumulative reward Σ R_nav of the deterministic episode (the paper gives these only as figures)",
        2,
        &[Column { head: "ours", f: &det }],
        None,
    );
    type Metric = fn(&Episode) -> f64;
    type Paper = fn(&paper::MetricsRow, usize) -> String;
    /// Title, digits, our two columns, the paper's cell.
    type Table<'a> = (String, usize, [(&'a str, Metric); 2], Paper);
    let tables: [Table; 4] = [
        (
            format!("Distance travelled [m]: the paper's code (99 RL-step segments), and at {rate}"),
            3,
            [("code", code_distance), (rate, |e| e.distance_travelled)],
            |r, i| format!("{:.3}", r.2[i]),
        ),
        (
            format!("Smoothness: the paper's code (mean ‖p_i − 2p_{{i+1}} + p_{{i+2}}‖² [m²] on RL steps), and mean ‖τ''‖ [m/s²] at {rate}"),
            4,
            [("code", code_smoothness), (rate, |e| e.smoothness)],
            |r, i| format!("{:.4}", r.3[i]),
        ),
        (
            "Average ascent step: the paper's code (mean executed step over the first 5 RL steps [m]), and marq's mean ‖[Δx, Δy, Δz, speed]‖ of the first 20 actions".into(),
            3,
            [("code", code_ascent), ("actions", |e| e.ascent_step)],
            |r, i| format!("{:.3}", r.4[i]),
        ),
        (
            "Converged: the paper's code (last logged position within 0.20 m), and the deterministic episode's end within 10 cm (the paper's text); ours: fraction of seeds".into(),
            2,
            [("code", code_converged), ("10 cm", |e| e.converged as u8 as f64)],
            |r, i| if r.5[i] { "Yes".into() } else { "No".into() },
        ),
    ];
    for (title, digits, cols, theirs) in &tables {
        let columns: Vec<Column> = cols.iter().map(|(head, f)| Column { head, f }).collect();
        metric_table(out, agents, title, *digits, &columns, Some(theirs));
    }

    let _ = writeln!(
        out,
        "\n### Action-error statistics under 0.075 N along xyz, {} profile (tables err1_base, err2_dist_err)\n",
        profile.name()
    );
    for a in agents {
        if let Some(s) = a.err_stats.first() {
            let _ = writeln!(
                out,
                "\n#### {} (seed {}; `docs/data/{}err-stats/{}.json`)",
                a.agent,
                a.training.first().map(|t| t.seed).unwrap_or(0),
                if profile == Profile::PaperCode {
                    "paper-code/"
                } else {
                    ""
                },
                a.agent
            );
            cov_table(out, "Ours:", &s.cov, &s.mean);
            match a.agent.as_str() {
                "baseline" => cov_table(
                    out,
                    "Paper (err1_base):",
                    &paper::ERR_BASE_COV,
                    &paper::ERR_BASE_MEAN,
                ),
                "dist-err" => cov_table(
                    out,
                    "Paper (err2_dist_err):",
                    &paper::ERR_DIST_ERR_COV,
                    &paper::ERR_DIST_ERR_MEAN,
                ),
                _ => {}
            }
        }
    }
}

#[cfg(test)]
mod tests;
