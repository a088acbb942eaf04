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

/// The paper's value of a metric column over its grid, for one agent.
fn paper_column(agent: &str, f: impl Fn(&paper::MetricsRow, usize) -> f64) -> Option<Vec<f64>> {
    let i = paper_index(agent)?;
    Some(paper::METRICS.iter().map(|r| f(r, i)).collect())
}

fn paper_distance(r: &paper::MetricsRow, i: usize) -> f64 {
    r.2[i]
}
fn paper_smoothness(r: &paper::MetricsRow, i: usize) -> f64 {
    r.3[i]
}
fn paper_ascent(r: &paper::MetricsRow, i: usize) -> f64 {
    r.4[i]
}
fn paper_converged(r: &paper::MetricsRow, i: usize) -> f64 {
    r.5[i] as u8 as f64
}

/// The paper's grid in our case order (`Direction::ALL` × magnitudes), for per-case statistics.
fn paper_by_case(agent: &str, f: fn(&paper::MetricsRow, usize) -> f64) -> Option<Vec<f64>> {
    let i = paper_index(agent)?;
    Direction::ALL
        .iter()
        .flat_map(|&d| d.magnitudes().map(move |m| (d, m)))
        .map(|(d, m)| paper_row(d, m).map(|r| f(r, i)))
        .collect()
}

/// Per-case values of one seed: `[case]`.
type SeedCases = Vec<f64>;

fn per_seed_cases(a: &AgentResults, f: impl Fn(&Episode) -> f64) -> Vec<SeedCases> {
    a.runs.iter().map(|r| r.iter().map(&f).collect()).collect()
}

/// The mean over the seeds drawn, case by case.
fn case_means(seeds: &[&SeedCases]) -> Vec<f64> {
    let n = seeds.first().map_or(0, |s| s.len());
    (0..n)
        .map(|k| effect::mean(seeds.iter().map(|s| s[k])))
        .collect()
}

/// Ratio of grid means, `num` over `den` (each a mean over its agents), with its seed interval.
fn ratio_of_means(
    num: &[&AgentResults],
    den: &[&AgentResults],
    f: &dyn Fn(&Episode) -> f64,
    paper: f64,
    seed: u64,
) -> Effect {
    let groups: Vec<Vec<f64>> = num.iter().chain(den).map(|a| a.seed_means(f)).collect();
    let refs: Vec<&[f64]> = groups.iter().map(|g| g.as_slice()).collect();
    let k = num.len();
    let m = |s: &[Vec<&f64>]| effect::mean(s.iter().map(|x| effect::mean(x.iter().map(|v| **v))));
    effect::estimate(
        &refs,
        |g| m(&g[..k]) / m(&g[k..]),
        seed,
        Scale::Ratio,
        paper,
    )
}

/// The median over the cases of the per-case ratio of seed means, `num` over `den`.
fn median_case_ratio(
    num: &AgentResults,
    den: &AgentResults,
    f: &dyn Fn(&Episode) -> f64,
    paper: f64,
    seed: u64,
) -> Effect {
    let (a, b) = (per_seed_cases(num, f), per_seed_cases(den, f));
    effect::estimate(
        &[&a, &b],
        |g| {
            let (x, y) = (case_means(&g[0]), case_means(&g[1]));
            effect::median(x.iter().zip(&y).map(|(p, q)| p / q).collect())
        },
        seed,
        Scale::Ratio,
        paper,
    )
}

/// The paper's median over cases of a per-case ratio.
fn paper_median_ratio(num: &[f64], den: &[f64]) -> f64 {
    effect::median(num.iter().zip(den).map(|(a, b)| a / b).collect())
}

/// Costs −Σ R_nav on the saved models' grid, per seed: `[case]`.
fn saved_costs(a: &AgentResults) -> Vec<SeedCases> {
    a.saved_start
        .iter()
        .map(|r| r.iter().map(|c| -c.reward).collect())
        .collect()
}

/// The paper's saved-model costs in `reproduce::saved_model_cases` order, for one agent.
fn paper_saved_costs(agent: &str) -> Option<Vec<f64>> {
    let i = paper::SAVED_AGENTS.iter().position(|a| *a == agent)?;
    crate::reproduce::saved_model_cases()
        .into_iter()
        .map(|(d, m)| {
            paper::SAVED_RETURNS
                .iter()
                .find(|r| r.0 == d.name() && (r.1 - m).abs() < 1e-9)
                .map(|r| -r.2[i])
        })
        .collect()
}

/// Median over the saved cases of cost(`num`) / mean cost(`den`), ours with its interval.
fn saved_cost_ratio(num: &AgentResults, den: &[&AgentResults], paper: f64, seed: u64) -> Effect {
    let mut groups = vec![saved_costs(num)];
    groups.extend(den.iter().map(|a| saved_costs(a)));
    let refs: Vec<&[SeedCases]> = groups.iter().map(|g| g.as_slice()).collect();
    effect::estimate(
        &refs,
        |g| {
            let x = case_means(&g[0]);
            let others: Vec<Vec<f64>> = g[1..].iter().map(|s| case_means(s)).collect();
            let y: Vec<f64> = (0..x.len())
                .map(|k| effect::mean(others.iter().map(|o| o[k])))
                .collect();
            effect::median(x.iter().zip(&y).map(|(p, q)| p / q).collect())
        },
        seed,
        Scale::Ratio,
        paper,
    )
}

/// One verdict line's judgement: "**weaker** — ours … against the paper's …".
fn judged(e: &Effect, digits: usize) -> String {
    format!("**{}** — {}", Verdict::judge(e).word(), e.describe(digits))
}

/// One claim of the paper with its effect in each profile.
struct Claim {
    text: String,
    /// What the statistic is, for the reader.
    statistic: String,
    per_profile: Vec<(Profile, Effect)>,
    digits: usize,
}

/// The claims of the paper, each weighed by its effect size in every profile present.
fn claims(inp: &Inputs) -> Vec<Claim> {
    let mut out: Vec<Claim> = Vec::new();
    let mut add = |text: &str, statistic: &str, digits: usize, per: Vec<(Profile, Effect)>| {
        if !per.is_empty() {
            out.push(Claim {
                text: text.into(),
                statistic: statistic.into(),
                per_profile: per,
                digits,
            });
        }
    };
    let with = |names: &[&str], f: &dyn Fn(Profile, &[&AgentResults]) -> Option<Effect>| {
        profiles(inp)
            .into_iter()
            .filter_map(|p| {
                let agents = of_profile(inp, p);
                let found: Option<Vec<&AgentResults>> = names
                    .iter()
                    .map(|n| agents.iter().copied().find(|a| a.agent == *n))
                    .collect();
                found.and_then(|g| f(p, &g)).map(|e| (p, e))
            })
            .collect::<Vec<_>>()
    };
    let seed = |k: u64| 0x5eed_0000 + k;
    let saved_others = ["dist", "dist-err", "lstm"];
    let others = ["lstm", "dist-err", "dist-err-u", "dist"];

    // Reward: the saved models' returns are the paper's only numbers for it (the figures have none).
    let paper_base = paper_saved_costs("baseline").unwrap_or_default();
    let paper_rest: Vec<f64> = (0..paper_base.len())
        .map(|k| {
            effect::mean(
                saved_others
                    .iter()
                    .filter_map(|a| paper_saved_costs(a).map(|c| c[k])),
            )
        })
        .collect();
    let p = paper_median_ratio(&paper_base, &paper_rest);
    add(
        "The baseline outperforms the rest by a considerable margin in cumulative RL reward",
        "median over the 13 cases of the saved-model grid from (1, 0, 0) of the baseline's cost −Σ R_nav over the mean cost of dist, dist-err and lstm (< 1: the baseline is better)",
        2,
        with(&["baseline", "dist", "dist-err", "lstm"], &|_, g| {
            Some(saved_cost_ratio(g[0], &g[1..], p, seed(1)))
        }),
    );
    let p = paper_median_ratio(&paper_saved_costs("dist").unwrap_or_default(), &paper_base);
    add(
        "Training with disturbances does not necessarily improve the reward (dist vs baseline)",
        "median over the saved-model grid of dist's cost over the baseline's (> 1: no improvement)",
        2,
        with(&["dist", "baseline"], &|_, g| {
            Some(saved_cost_ratio(g[0], &g[1..], p, seed(2)))
        }),
    );
    let mean_paper = |agents: &[&str], f: fn(&paper::MetricsRow, usize) -> f64| {
        effect::mean(
            agents
                .iter()
                .filter_map(|a| paper_column(a, f))
                .map(|c| effect::mean(c.iter().copied())),
        )
    };
    let p = mean_paper(&others, paper_ascent) / mean_paper(&["baseline"], paper_ascent);
    add(
        "The baseline takes significantly longer strides during the ascent",
        "mean ascent step of lstm, dist-err, dist-err-u and dist over the baseline's (grid means; < 1: the baseline strides longer)",
        2,
        with(&["baseline", "lstm", "dist-err", "dist-err-u", "dist"], &|_, g| {
            Some(ratio_of_means(&g[1..], &g[..1], &code_ascent, p, seed(3)))
        }),
    );
    let p = mean_paper(&["dist-err"], paper_ascent) / mean_paper(&["baseline"], paper_ascent);
    add(
        "The baseline strides longer during the ascent than dist-err",
        "mean ascent step of dist-err over the baseline's (grid means)",
        2,
        with(&["dist-err", "baseline"], &|_, g| {
            Some(ratio_of_means(&g[..1], &g[1..], &code_ascent, p, seed(4)))
        }),
    );
    let p = mean_paper(&["dist-err"], paper_distance) / mean_paper(&["baseline"], paper_distance);
    add(
        "dist-err reaches the destination travelling a significantly shorter distance than the baseline",
        "mean distance travelled of dist-err over the baseline's (grid means)",
        2,
        with(&["dist-err", "baseline"], &|_, g| {
            Some(ratio_of_means(&g[..1], &g[1..], &code_distance, p, seed(5)))
        }),
    );
    let p = match (
        paper_by_case("dist-err", paper_smoothness),
        paper_by_case("baseline", paper_smoothness),
    ) {
        (Some(a), Some(b)) => paper_median_ratio(&a, &b),
        _ => f64::NAN,
    };
    add(
        "dist-err is much smoother (smaller mean second derivative than the baseline)",
        "median over the 15 cases of dist-err's smoothness over the baseline's",
        2,
        with(&["dist-err", "baseline"], &|_, g| {
            Some(median_case_ratio(g[0], g[1], &code_smoothness, p, seed(6)))
        }),
    );
    let sum = |a: &str| paper_column(a, paper_converged).map_or(f64::NAN, |c| c.iter().sum());
    let p = sum("dist-err") - sum("baseline");
    add(
        "dist-err converges in all cases but one, where the baseline fails in two more",
        "converged cases of 15 (the paper's code: within 0.20 m at the last logged step), dist-err minus the baseline",
        1,
        with(&["dist-err", "baseline"], &|_, g| {
            let (a, b) = (g[0].seed_means(code_converged), g[1].seed_means(code_converged));
            let m = |s: &Vec<&f64>| effect::mean(s.iter().map(|x| **x));
            Some(effect::estimate(
                &[&a, &b],
                |s| 15.0 * (m(&s[0]) - m(&s[1])),
                seed(7),
                Scale::Difference,
                p,
            ))
        }),
    );
    let trace = |c: &[[f64; 3]; 3]| c[0][0] + c[1][1] + c[2][2];
    let p = trace(&paper::ERR_DIST_ERR_COV) / trace(&paper::ERR_BASE_COV);
    add(
        "The covariances of the dist-err model are significantly lower (action errors under 0.075 N xyz)",
        "trace of the action-error covariance of dist-err over the baseline's (seed means)",
        2,
        with(&["dist-err", "baseline"], &|_, g| {
            let t = |a: &AgentResults| -> Vec<f64> {
                a.err_stats.iter().map(|s| trace(&s.cov)).collect()
            };
            let (a, b) = (t(g[0]), t(g[1]));
            let m = |s: &Vec<&f64>| effect::mean(s.iter().map(|x| **x));
            Some(effect::estimate(
                &[&a, &b],
                |s| m(&s[0]) / m(&s[1]),
                seed(8),
                Scale::Ratio,
                p,
            ))
        }),
    );
    out
}

/// The claims as markdown lines.
fn claim_lines(inp: &Inputs) -> Vec<String> {
    let mut out: Vec<String> = claims(inp)
        .iter()
        .map(|c| {
            let per: Vec<String> = c
                .per_profile
                .iter()
                .map(|(p, e)| format!("{}: {}", p.name(), judged(e, c.digits)))
                .collect();
            format!("\"{}\" ({}): {}.", c.text, c.statistic, per.join("; "))
        })
        .collect();
    let phys = of_profile(inp, Profile::Physical);
    let find = |name: &str| phys.iter().copied().find(|a| a.agent == name);
    if let (Some(de), Some(dl)) = (find("dist-err"), find("dist-err-learned")) {
        let n_cases = cases(&phys).len();
        let (cl, cd) = (dl.converged_cases(n_cases), de.converged_cases(n_cases));
        let e = ratio_of_means(&[dl], &[de], &code_distance, f64::NAN, 0x5eed_0009);
        out.push(format!(
            "\"Where no closed-form ideal next state exists, a learned model can serve\" (dist-err-learned vs dist-err, physical profile; the paper gives no figure): converged {cl:.1} vs {cd:.1} of {n_cases} cases at the end of the deterministic episode, distance travelled (the paper's code's) {:.2} [{:.2}, {:.2}] × dist-err's, trace of the action-error Σ under 0.075 N xyz {:.2e} vs {:.2e}.",
            e.ours,
            e.lo,
            e.hi,
            dl.error_trace(),
            de.error_trace()
        ));
    }
    let rw = &inp.random_walk;
    let std = rw.stats.std();
    let mean_small = rw
        .stats
        .mean
        .iter()
        .zip(std)
        .all(|(m, s)| m.abs() < 0.25 * s);
    out.push(format!(
        "\"The random-walk errors are zero-mean but their effect E[‖e‖] is not negligible (8 cm)\" (physical profile, one walk): {} — means {:.4}, {:.4}, {:.4} m against standard deviations {:.4}, {:.4}, {:.4} m; E[‖e‖] = {:.4} m by Monte Carlo ({:.4} m empirical), {:.2}× the paper's 0.08168 m.",
        if !mean_small || rw.expected_norm_mc <= 0.01 {
            "**opposite**"
        } else if (rw.expected_norm_mc / paper::R_WALK_EXPECTED_NORM - 1.0).abs() < 0.3 {
            "**holds**"
        } else if rw.expected_norm_mc < paper::R_WALK_EXPECTED_NORM {
            "**weaker**"
        } else {
            "**stronger**"
        },
        rw.stats.mean[0], rw.stats.mean[1], rw.stats.mean[2], std[0], std[1], std[2], rw.expected_norm_mc, rw.mean_norm_empirical,
        rw.expected_norm_mc / paper::R_WALK_EXPECTED_NORM
    ));
    out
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
        "\n## Against the paper's saved models (reference/rl.md §3.3)\n\n\
         The paper's public code ships four trained models with their deterministic test returns (`ext_dists_res_df.csv`, `policy/src/paper.rs`). \
         Its test script at that commit started them at (1, 0, 0), not at the paper's (2, 0, 0): `INIT_XYZS = (1, 0, 0)` in `test_nav.py` and `test_nav_err.py`, \
         and every logged trajectory of those runs begins at x = 1 (reference/rl.md §3.3 says (2, 0, 0); the files say otherwise). \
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
their test start (1, 0, 0), their baseline and dist observing the 15-d state with the error, and the dist-err run of 2023-06-30 predating the change of its error weight from 1.0 to 0.5 (reference/rl.md §3.1). \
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

/// The evaluation figures: rew_x, rew_z, rew_xyz (reward against magnitude), t_* (trajectories in the
/// x–z plane) and ae_* (‖Δ‖ − ‖executed‖ over the ascent) for the paper's three shown cases.
pub fn eval_figures(inp: &Inputs, dir: &Path) -> Result<(), String> {
    // The profile closest to the paper's runs that is present (paper-code, else physical).
    let Some(profile) = profiles(inp).first().copied() else {
        return Ok(());
    };
    let agents = of_profile(inp, profile);
    let cs = cases(&agents);
    let tag_profile = format!(" ({})", profile.name());
    for d in Direction::ALL {
        let series: Vec<Series> = agents
            .iter()
            .map(|a| {
                let pts = cs
                    .iter()
                    .enumerate()
                    .filter(|(_, (cd, _))| *cd == d)
                    .map(|(k, (_, m))| (*m, a.mean_of(k, |e| e.reward)))
                    .collect();
                Series::line_dots(a.agent.clone(), pts)
            })
            .collect();
        chart(
            &dir.join(format!("rew_{}.png", d.name())),
            &Labels {
                title: &format!(
                    "Evaluation reward, disturbance along {}{tag_profile}",
                    d.name().to_uppercase()
                ),
                x: "disturbance [N]",
                y: "cumulative R_nav",
            },
            &series,
        )
        .map_err(|e| e.0)?;
    }
    for (d, m, tag) in [
        (Direction::X, -0.05, "x"),
        (Direction::Z, 0.05, "z"),
        (Direction::Xyz, 0.075, "xyz"),
    ] {
        let Some(k) = cs
            .iter()
            .position(|(cd, cm)| *cd == d && (cm - m).abs() < 1e-9)
        else {
            continue;
        };
        let first = |a: &&AgentResults| a.runs.first().and_then(|r| r.get(k)).cloned();
        let traj: Vec<Series> = agents
            .iter()
            .filter_map(|a| {
                first(a).map(|e| {
                    Series::line(
                        a.agent.clone(),
                        e.positions.iter().map(|p| (p[0], p[2])).collect(),
                    )
                })
            })
            .collect();
        chart(
            &dir.join(format!("t_{tag}.png")),
            &Labels {
                title: &format!(
                    "Trajectories, {m:+.3} N along {}{tag_profile}",
                    d.name().to_uppercase()
                ),
                x: "x [m]",
                y: "z [m]",
            },
            &traj,
        )
        .map_err(|e| e.0)?;
        let ae: Vec<Series> = agents
            .iter()
            .filter_map(|a| {
                first(a).map(|e| {
                    Series::line(
                        a.agent.clone(),
                        e.intended_minus_executed
                            .iter()
                            .take(40)
                            .enumerate()
                            .map(|(t, v)| (t as f64, *v))
                            .collect(),
                    )
                })
            })
            .collect();
        chart(
            &dir.join(format!("ae_{tag}.png")),
            &Labels {
                title: &format!(
                    "Action error during ascent, {m:+.3} N along {}{tag_profile}",
                    d.name().to_uppercase()
                ),
                x: "RL step",
                y: "|action| - |executed| [m]",
            },
            &ae,
        )
        .map_err(|e| e.0)?;
    }
    Ok(())
}

/// `docs/data/metrics.csv`: one row per profile × agent × seed × case.
pub fn metrics_rows(agents: &[AgentResults]) -> Vec<Vec<String>> {
    let mut rows = Vec::new();
    for a in agents {
        for (s, run) in a.runs.iter().enumerate() {
            let seed = a.training.get(s).map(|t| t.seed).unwrap_or(s as u64);
            for e in run {
                let c = |f: fn(&CodeMetrics) -> String| e.code.as_ref().map(f).unwrap_or_default();
                rows.push(vec![
                    a.profile.name().into(),
                    a.agent.clone(),
                    seed.to_string(),
                    e.direction.name().into(),
                    e.magnitude.to_string(),
                    e.reward.to_string(),
                    e.distance_travelled.to_string(),
                    e.smoothness.to_string(),
                    e.ascent_step.to_string(),
                    e.converged.to_string(),
                    e.final_distance.to_string(),
                    c(|c| c.distance_travelled.to_string()),
                    c(|c| c.smoothness.to_string()),
                    c(|c| c.ascent_step.to_string()),
                    c(|c| c.converged.to_string()),
                    c(|c| c.final_distance.to_string()),
                ]);
            }
        }
    }
    rows
}

pub const METRICS_HEADER: [&str; 16] = [
    "profile",
    "agent",
    "seed",
    "direction",
    "magnitude",
    "reward",
    "distance_travelled",
    "smoothness",
    "ascent_step",
    "converged",
    "final_distance",
    "code_distance_travelled",
    "code_smoothness",
    "code_ascent_step",
    "code_converged",
    "code_final_distance",
];

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn fake_episode(d: Direction, m: f64, reward: f64, dist: f64, conv: bool) -> Episode {
        Episode {
            direction: d,
            magnitude: m,
            reward,
            distance_travelled: dist,
            smoothness: dist / 100.0,
            ascent_step: dist / 10.0,
            converged: conv,
            final_distance: if conv { 0.01 } else { 0.5 },
            intended_minus_executed: vec![0.01, 0.0],
            action_errors: vec![[0.0; 3], [0.01, 0.0, 0.0]],
            positions: vec![[2.0, 0.0, 0.0], [1.9, 0.0, 0.1]],
            step_seconds: 2.0,
            code: Some(CodeMetrics {
                distance_travelled: dist,
                smoothness: dist / 1000.0,
                ascent_step: dist / 20.0,
                converged: conv,
                final_distance: if conv { 0.01 } else { 0.5 },
                reward,
                positions: vec![],
            }),
        }
    }

    /// `seeds` seeds; seed s adds `spread·s` to the distance.
    fn fake_agent(
        name: &str,
        profile: Profile,
        reward: f64,
        dist: f64,
        seeds: usize,
    ) -> AgentResults {
        let run = |s: usize| {
            let d = dist + 0.1 * s as f64;
            vec![
                fake_episode(Direction::X, -0.05, reward + s as f64, d, true),
                fake_episode(Direction::Z, 0.1, reward - 1.0, d + 1.0, name == "dist-err"),
            ]
        };
        let saved = |s: usize| {
            crate::reproduce::saved_model_cases()
                .into_iter()
                .map(|(direction, magnitude)| SavedCase {
                    direction,
                    magnitude,
                    reward: reward - s as f64,
                })
                .collect()
        };
        AgentResults {
            agent: name.into(),
            profile,
            training: (0..seeds)
                .map(|s| Training {
                    seed: s as u64,
                    steps: 1000,
                    n_envs: 1,
                    wall_s: 10.0,
                    final_mean_return: -3.0,
                })
                .collect(),
            runs: (0..seeds).map(run).collect(),
            err_stats: (0..seeds)
                .map(|_| ErrorStats {
                    agent: name.into(),
                    wind: "0.075,xyz".into(),
                    n: 2,
                    mean: [0.0; 3],
                    cov: [
                        [if name == "baseline" { 0.01 } else { 0.001 }, 0.0, 0.0],
                        [0.0; 3],
                        [0.0; 3],
                    ],
                    std: [0.1, 0.0, 0.0],
                    step_seconds: 2.0,
                })
                .collect(),
            saved_start: (0..seeds).map(saved).collect(),
        }
    }

    fn fake_inputs() -> Inputs {
        let errors = vec![
            Vector3::new(0.01, -0.01, 0.0),
            Vector3::new(-0.01, 0.01, 0.02),
            Vector3::new(0.0, 0.0, -0.02),
        ];
        let stats = Gaussian3::fit(&errors);
        Inputs {
            random_walk: random_walk::Report {
                steps: 3,
                seed: 0,
                stats,
                expected_norm_mc: 0.02,
                mean_norm_empirical: 0.018,
                mean_magnitude_error: -0.001,
                max_norm: 0.022,
                step_seconds: 2.0,
                errors,
                magnitude_errors: vec![0.0; 3],
                trajectory: vec![Vector3::zeros()],
                samples: vec![],
            },
            agents: vec![
                fake_agent("baseline", Profile::PaperCode, -5.0, 6.0, 5),
                fake_agent("dist-err", Profile::PaperCode, -7.0, 3.0, 5),
                fake_agent("baseline", Profile::Physical, -5.0, 6.0, 3),
                fake_agent("dist-err", Profile::Physical, -7.0, 5.9, 3),
            ],
            sections: vec!["## Extra\n\ntext".into()],
            command: "policy report".into(),
        }
    }

    #[test]
    fn tables_put_ours_beside_the_papers_for_each_profile() {
        let md = render(&fake_inputs());
        assert!(md.starts_with("# Results\n\nGenerated by `policy report`"));
        assert!(md.contains("## Evaluation grid, paper-code profile"));
        assert!(md.contains("## Evaluation grid, physical profile"));
        // Distance travelled for x −0.05, paper-code: baseline's seeds 6.0 … 6.4 (code and 50 Hz
        // alike in the fake), beside the paper's 6.619; dist-err's 3.0 … 3.4 beside 6.133.
        assert!(
            md.contains("| x | -0.050 | 6.200 ± 0.158 | 6.200 ± 0.158 | 6.619 | 3.200 ± 0.158 | 3.200 ± 0.158 | 6.133 |"),
            "{md}"
        );
        // z +0.1: the paper lists baseline and dist-err as not converged; ours: baseline 0, dist-err 1.
        assert!(
            md.contains(
                "| z | +0.100 | 0.00 ± 0.00 | 0.00 ± 0.00 | No | 1.00 ± 0.00 | 1.00 ± 0.00 | No |"
            ),
            "{md}"
        );
        assert!(md.contains("Paper (err1_base):") && md.contains("Paper (err2_dist_err):"));
        assert!(md.contains(
            "| paper-code | baseline | 0, 1, 2, 3, 4 | 1000 | 1 | 10 ± 0 | -3.00 ± 0.00 |"
        ));
        assert!(md.contains("## Extra"));
        assert!(!md.contains("Not shipped"), "every scripted seed is there");
        let mut short = fake_inputs();
        short
            .agents
            .push(fake_agent("lstm", Profile::PaperCode, -7.0, 3.0, 1));
        let md_short = render(&short);
        assert!(
            md_short.contains("Not shipped (not trained for this report): paper-code lstm seeds 1, 2, 3, 4 (`scripts/train-paper-code.sh` trains seeds 0–4)"),
            "{md_short}"
        );
        assert!(md_short.contains("ours are 5 seeds each (lstm: 1) of marq's PPO"));
        assert!(md.contains("## The two profiles side by side"));
        assert!(md.contains("## Against the paper's saved models"));
        // The saved-model zero-wind row: the paper's −4.6 beside ours from (1, 0, 0) (the fake grid
        // has no zero-wind case from (2, 0, 0)).
        assert!(
            md.contains("| baseline | -4.6 | -7.0 ± 1.6 | – | -6.0 ± 1.0 | – |"),
            "{md}"
        );
    }

    #[test]
    fn claims_are_judged_by_their_effect_sizes_in_each_profile() {
        let md = render(&fake_inputs());
        // Distance: paper-code dist-err travels 3.7/6.7 ≈ 0.55 of the baseline's (the paper 0.91):
        // the interval excludes 1 and lies beyond the paper's 0.91 → stronger; physical ≈ 1 → weaker.
        let line = md
            .lines()
            .find(|l| l.contains("significantly shorter distance"))
            .expect("the distance claim");
        assert!(
            line.contains("paper-code: **stronger** — ours 0.5"),
            "{line}"
        );
        assert!(line.contains("against the paper's 0.91"), "{line}");
        assert!(line.contains("physical: **"), "{line}");
        assert!(!line.contains("physical: **holds**"), "{line}");
        // Covariances: 0.001/0.01 = 0.1 against the paper's 0.38, no spread: stronger.
        assert!(md.contains("significantly lower (action errors under 0.075 N xyz)\" (trace"));
        let cov = md
            .lines()
            .find(|l| l.contains("covariances of the dist-err"))
            .unwrap();
        assert!(
            cov.contains("paper-code: **stronger** — ours 0.10"),
            "{cov}"
        );
        // Converged: dist-err 2 of 2 vs the baseline's 1: +7.5 per 15 cases against the paper's +2.
        let conv = md
            .lines()
            .find(|l| l.contains("converges in all cases but one"))
            .unwrap();
        assert!(conv.contains("ours 7.5"), "{conv}");
        assert!(conv.contains("against the paper's 2.0"), "{conv}");
    }

    #[test]
    fn csv_rows_cover_every_profile_agent_seed_and_case() {
        let rows = metrics_rows(&fake_inputs().agents);
        assert_eq!(rows.len(), (5 + 5 + 3 + 3) * 2);
        assert_eq!(rows[0].len(), METRICS_HEADER.len());
        assert_eq!(
            (rows[0][0].as_str(), rows[0][1].as_str()),
            ("paper-code", "baseline")
        );
    }

    #[test]
    fn mean_sd_is_the_sample_form() {
        assert_eq!(mean_sd(&[1.0, 3.0]), (2.0, 2f64.sqrt()));
        assert_eq!(mean_sd(&[4.0]), (4.0, 0.0));
    }
}
