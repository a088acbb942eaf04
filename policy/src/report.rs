//! The report: turns experiment results into `docs/results.md` (every table with the paper's values
//! beside ours, and one verdict per claim of the paper) and the evaluation figures. Pure rendering;
//! the `policy report` command gathers the inputs by running the experiments on the shipped models.

use crate::experiments::eval::{Direction, Episode, ErrorStats};
use crate::experiments::random_walk;
use crate::experiments::stats::Gaussian3;
use crate::paper;
use marq_plot::{chart, Labels, Series};
use serde::Serialize;
use std::fmt::Write;
use std::path::Path;

/// How one agent was trained (from its model card).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Training {
    pub seed: u64,
    pub steps: u64,
    pub wall_s: f64,
    pub final_mean_return: f64,
}

/// One agent's evaluation over its seeds.
#[derive(Clone, Debug, Serialize)]
pub struct AgentResults {
    pub agent: String,
    pub training: Vec<Training>,
    /// `runs[seed][case]`, cases in `grid` order (x, z, xyz × the paper's magnitudes).
    pub runs: Vec<Vec<Episode>>,
    /// Per seed: action errors under the 0.075 N xyz wind.
    pub err_stats: Vec<ErrorStats>,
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
}

/// Verdict from the fraction of cases where a claim held.
fn verdict(frac: f64) -> &'static str {
    if frac >= 2.0 / 3.0 {
        "**holds**"
    } else if frac >= 1.0 / 3.0 {
        "**partly**"
    } else {
        "**does not hold**"
    }
}

fn cases(inp: &Inputs) -> Vec<(Direction, f64)> {
    inp.agents
        .first()
        .and_then(|a| a.runs.first())
        .map(|r| r.iter().map(|e| (e.direction, e.magnitude)).collect())
        .unwrap_or_default()
}

fn metric_table(
    out: &mut String,
    inp: &Inputs,
    title: &str,
    digits: usize,
    ours: impl Fn(&Episode) -> f64,
    theirs: impl Fn(&paper::MetricsRow, usize) -> String,
) {
    let _ = writeln!(out, "\n### {title}\n");
    let mut head = String::from("| direction | N |");
    let mut rule = String::from("|---|---|");
    for a in &inp.agents {
        let _ = write!(head, " {} (ours) | {} (paper) |", a.agent, a.agent);
        rule.push_str("---|---|");
    }
    let _ = writeln!(out, "{head}\n{rule}");
    for (k, (d, m)) in cases(inp).into_iter().enumerate() {
        let mut row = format!("| {} | {:+.3} |", d.name(), m);
        for a in &inp.agents {
            let p = match (paper_row(d, m), paper_index(&a.agent)) {
                (Some(r), Some(i)) => theirs(r, i),
                _ => "–".into(),
            };
            let _ = write!(row, " {} | {} |", pm(&a.across(k, &ours), digits), p);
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

/// The claims of the paper, each judged on our evidence.
fn claims(inp: &Inputs) -> Vec<String> {
    let find = |name: &str| inp.agents.iter().find(|a| a.agent == name);
    let n_cases = cases(inp).len();
    let mut out = Vec::new();
    let frac_cases = |pred: &dyn Fn(usize) -> bool| {
        let hits = (0..n_cases).filter(|&k| pred(k)).count();
        (hits, hits as f64 / n_cases.max(1) as f64)
    };

    if let (Some(base), true) = (find("baseline"), inp.agents.len() > 1) {
        let (hits, f) = frac_cases(&|k| {
            let b = base.mean_of(k, |e| e.reward);
            inp.agents
                .iter()
                .all(|a| a.mean_of(k, |e| e.reward) <= b + 1e-12)
        });
        out.push(format!(
            "\"The baseline outperforms the rest by a considerable margin in cumulative RL reward\": {} — the baseline has the highest mean evaluation reward in {hits} of {n_cases} cases.",
            verdict(f)
        ));
        if let Some(dist) = find("dist") {
            let (hits, f) =
                frac_cases(&|k| dist.mean_of(k, |e| e.reward) <= base.mean_of(k, |e| e.reward));
            out.push(format!(
                "\"Training with disturbances does not necessarily improve the reward\" (dist vs baseline): {} — dist's reward is at most the baseline's in {hits} of {n_cases} cases.",
                verdict(f)
            ));
        }
        let (hits, f) = frac_cases(&|k| {
            let b = base.mean_of(k, |e| e.ascent_step);
            inp.agents
                .iter()
                .all(|a| a.mean_of(k, |e| e.ascent_step) <= b + 1e-12)
        });
        out.push(format!(
            "\"The baseline takes significantly longer strides during the ascent\": {} — the baseline's average ascent step is the largest in {hits} of {n_cases} cases.",
            verdict(f)
        ));
        if let Some(de) = find("dist-err") {
            let (hits, f) = frac_cases(&|k| {
                de.mean_of(k, |e| e.distance_travelled) < base.mean_of(k, |e| e.distance_travelled)
            });
            out.push(format!(
                "\"dist-err reaches the destination travelling a significantly shorter distance than the baseline\": {} — shorter in {hits} of {n_cases} cases.",
                verdict(f)
            ));
            let (hits, f) = frac_cases(&|k| {
                de.mean_of(k, |e| e.smoothness) < base.mean_of(k, |e| e.smoothness)
            });
            out.push(format!(
                "\"dist-err is much smoother\" (smaller mean second derivative than the baseline): {} — smoother in {hits} of {n_cases} cases.",
                verdict(f)
            ));
            let de_c = de.converged_cases(n_cases);
            let best_other = inp
                .agents
                .iter()
                .filter(|a| a.agent != "dist-err")
                .map(|a| a.converged_cases(n_cases))
                .fold(f64::MIN, f64::max);
            let v = if de_c >= best_other {
                "**holds**"
            } else if de_c >= best_other - 1.0 {
                "**partly**"
            } else {
                "**does not hold**"
            };
            out.push(format!(
                "\"dist-err converges in all cases but one while the rest fail under multiple scenarios\": {v} — dist-err converges in {de_c:.1} of {n_cases} cases (mean over seeds), the best other agent in {best_other:.1}."
            ));
            if !de.err_stats.is_empty() && !base.err_stats.is_empty() {
                let (d, b) = (de.error_trace(), base.error_trace());
                out.push(format!(
                    "\"The covariances of the dist-err model are significantly lower\" (action errors under 0.075 N xyz): {} — trace of Σ {d:.2e} (dist-err) vs {b:.2e} (baseline).",
                    if d < 0.5 * b { "**holds**" } else if d < b { "**partly**" } else { "**does not hold**" }
                ));
            }
        }
    }
    if let (Some(de), Some(dl)) = (find("dist-err"), find("dist-err-learned")) {
        let dist = |a: &AgentResults| -> f64 {
            (0..n_cases)
                .map(|k| a.mean_of(k, |e| e.distance_travelled))
                .sum::<f64>()
                / n_cases.max(1) as f64
        };
        let (cl, cd) = (dl.converged_cases(n_cases), de.converged_cases(n_cases));
        out.push(format!(
            "\"Where no closed-form ideal next state exists, a learned model can serve\" (dist-err-learned vs dist-err, section \"Connection to Model-based RL\"): {} — converged in {cl:.1} vs {cd:.1} of {n_cases} cases, mean distance travelled {:.2} vs {:.2} m, trace of the action-error Σ under 0.075 N xyz {:.2e} vs {:.2e}.",
            if cl >= cd { "**holds**" } else if cl >= cd - 2.0 { "**partly**" } else { "**does not hold**" },
            dist(dl),
            dist(de),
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
        "\"The random-walk errors are zero-mean but their effect E[‖e‖] is not negligible (8 cm)\": {} — means {:.4}, {:.4}, {:.4} m against standard deviations {:.4}, {:.4}, {:.4} m; E[‖e‖] = {:.4} m by Monte Carlo ({:.4} m empirical) against the paper's 0.08168 m.",
        if mean_small && rw.expected_norm_mc > 0.01 { if (rw.expected_norm_mc / paper::R_WALK_EXPECTED_NORM - 1.0).abs() < 0.3 { "**holds**" } else { "**partly** (the effect is real but of a different size)" } } else { "**does not hold**" },
        rw.stats.mean[0], rw.stats.mean[1], rw.stats.mean[2], std[0], std[1], std[2], rw.expected_norm_mc, rw.mean_norm_empirical
    ));
    out
}

/// The markdown of `docs/results.md`.
pub fn render(inp: &Inputs) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Results\n\nGenerated by `{}` from the shipped models; do not edit by hand. Ours are mean ± \
         standard deviation over training seeds where an agent has several; the paper's values are \
         transcribed from its LaTeX source (`policy/src/paper.rs`). Data beside each table in `docs/data/`.",
        inp.command
    );

    let _ = writeln!(out, "\n## Claims of the paper, on our evidence\n");
    for c in claims(inp) {
        let _ = writeln!(out, "- {c}");
    }

    let rw = &inp.random_walk;
    let _ = writeln!(
        out,
        "\n## Random walk (table r_walk_stats, eq. r_walk_mag_est)\n\n{} uniform random actions (speed 0, as the paper's script), \
         closed-loop PID, the training disturbances in random order every 20 steps. Data: `docs/data/random-walk.json`, \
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
            "\n## Training\n\n| agent | seeds | steps | wall time [s] | final mean return |\n|---|---|---|---|---|"
        );
        for a in &inp.agents {
            let wall: Vec<f64> = a.training.iter().map(|t| t.wall_s).collect();
            let ret: Vec<f64> = a.training.iter().map(|t| t.final_mean_return).collect();
            let seeds: Vec<String> = a.training.iter().map(|t| t.seed.to_string()).collect();
            let steps = a.training.first().map(|t| t.steps).unwrap_or(0);
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {} |",
                a.agent,
                seeds.join(", "),
                steps,
                pm(&wall, 0),
                pm(&ret, 2)
            );
        }
        let _ = writeln!(
            out,
            "\nThe paper's stack trained at about {} RL steps/s ({} h per million steps for PPO, {} h for the LSTM).",
            paper::PAPER_STEPS_PER_S_MLP,
            paper::PAPER_HOURS_PER_MILLION_MLP,
            paper::PAPER_HOURS_PER_MILLION_LSTM
        );

        let _ = writeln!(
            out,
            "\n## Evaluation grid (table metrics, figs rew_*, t_*, ae_*)\n\nStart (2, 0, 0), goal (0, 0, 1), constant disturbance, 102 deterministic RL steps. \
             Data: `docs/data/metrics.csv`, `docs/data/eval-<agent>.json`.\n\n\
             Cumulative evaluation reward (Σ R_nav); the paper gives these only as figures."
        );
        metric_table(
            &mut out,
            inp,
            "Cumulative reward Σ R_nav",
            2,
            |e| e.reward,
            |_, _| "–".into(),
        );
        metric_table(
            &mut out,
            inp,
            "Distance travelled [m]",
            3,
            |e| e.distance_travelled,
            |r, i| format!("{:.3}", r.2[i]),
        );
        metric_table(
            &mut out,
            inp,
            "Smoothness: mean ‖τ''‖ [m/s²] (the paper's unit is unstated)",
            4,
            |e| e.smoothness,
            |r, i| format!("{:.4}", r.3[i]),
        );
        metric_table(
            &mut out,
            inp,
            "Average ascent step: mean ‖[Δx, Δy, Δz, speed]‖ over the first 20 actions",
            3,
            |e| e.ascent_step,
            |r, i| format!("{:.3}", r.4[i]),
        );
        metric_table(
            &mut out,
            inp,
            "Converged (final distance ≤ 10 cm; ours: fraction of seeds)",
            2,
            |e| e.converged as u8 as f64,
            |r, i| if r.5[i] { "Yes".into() } else { "No".into() },
        );

        let _ = writeln!(out, "\n## Action-error statistics under 0.075 N along xyz (tables err1_base, err2_dist_err)\n");
        for a in &inp.agents {
            if let Some(s) = a.err_stats.first() {
                let _ = writeln!(
                    out,
                    "\n### {} (seed {}; `docs/data/err-stats/{}.json`)",
                    a.agent,
                    a.training.first().map(|t| t.seed).unwrap_or(0),
                    a.agent
                );
                cov_table(&mut out, "Ours:", &s.cov, &s.mean);
                match a.agent.as_str() {
                    "baseline" => cov_table(
                        &mut out,
                        "Paper (err1_base):",
                        &paper::ERR_BASE_COV,
                        &paper::ERR_BASE_MEAN,
                    ),
                    "dist-err" => cov_table(
                        &mut out,
                        "Paper (err2_dist_err):",
                        &paper::ERR_DIST_ERR_COV,
                        &paper::ERR_DIST_ERR_MEAN,
                    ),
                    _ => {}
                }
            }
        }
    }
    for s in &inp.sections {
        let _ = writeln!(out, "\n{s}");
    }
    out
}

/// The evaluation figures: rew_x, rew_z, rew_xyz (reward against magnitude), t_* (trajectories in the
/// x–z plane) and ae_* (‖Δ‖ − ‖executed‖ over the ascent) for the paper's three shown cases.
pub fn eval_figures(inp: &Inputs, dir: &Path) -> Result<(), String> {
    let cs = cases(inp);
    for d in Direction::ALL {
        let series: Vec<Series> = inp
            .agents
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
                    "Evaluation reward, disturbance along {}",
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
        let first = |a: &AgentResults| a.runs.first().and_then(|r| r.get(k)).cloned();
        let traj: Vec<Series> = inp
            .agents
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
                title: &format!("Trajectories, {m:+.3} N along {}", d.name().to_uppercase()),
                x: "x [m]",
                y: "z [m]",
            },
            &traj,
        )
        .map_err(|e| e.0)?;
        let ae: Vec<Series> = inp
            .agents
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
                    "Action error during ascent, {m:+.3} N along {}",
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

/// `docs/data/metrics.csv`: one row per agent × seed × case.
pub fn metrics_rows(agents: &[AgentResults]) -> Vec<Vec<String>> {
    let mut rows = Vec::new();
    for a in agents {
        for (s, run) in a.runs.iter().enumerate() {
            let seed = a.training.get(s).map(|t| t.seed).unwrap_or(s as u64);
            for e in run {
                rows.push(vec![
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
                ]);
            }
        }
    }
    rows
}

pub const METRICS_HEADER: [&str; 10] = [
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
        }
    }

    fn fake_agent(name: &str, reward: f64, dist: f64, seeds: usize) -> AgentResults {
        let run = |s: usize| {
            vec![
                fake_episode(Direction::X, -0.05, reward + s as f64, dist, true),
                fake_episode(
                    Direction::Z,
                    0.1,
                    reward - 1.0,
                    dist + 1.0,
                    name == "dist-err",
                ),
            ]
        };
        AgentResults {
            agent: name.into(),
            training: (0..seeds)
                .map(|s| Training {
                    seed: s as u64,
                    steps: 1000,
                    wall_s: 10.0,
                    final_mean_return: -3.0,
                })
                .collect(),
            runs: (0..seeds).map(run).collect(),
            err_stats: vec![ErrorStats {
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
            }],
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
                fake_agent("baseline", -5.0, 6.0, 3),
                fake_agent("dist-err", -7.0, 5.0, 3),
            ],
            sections: vec!["## Extra\n\ntext".into()],
            command: "policy report".into(),
        }
    }

    #[test]
    fn tables_put_ours_beside_the_papers() {
        let md = render(&fake_inputs());
        // Distance travelled for x −0.05: baseline ours 6.000 ± 0.000 beside the paper's 6.619.
        assert!(
            md.contains("| x | -0.050 | -4.00 ± 1.00 | – | -6.00 ± 1.00 | – |"),
            "{md}"
        );
        assert!(
            md.contains("| x | -0.050 | 6.000 ± 0.000 | 6.619 | 5.000 ± 0.000 | 6.133 |"),
            "{md}"
        );
        // z +0.1: the paper lists baseline and dist-err as not converged; ours: baseline 0/3, dist-err 3/3.
        assert!(
            md.contains("| z | +0.100 | 0.00 ± 0.00 | No | 1.00 ± 0.00 | No |"),
            "{md}"
        );
        assert!(md.contains("Paper (err1_base):") && md.contains("Paper (err2_dist_err):"));
        assert!(md.contains("| baseline | 0, 1, 2 | 1000 | 10 ± 0 | -3.00 ± 0.00 |"));
        assert!(md.contains("## Extra"));
        assert!(md.starts_with("# Results\n\nGenerated by `policy report`"));
    }

    #[test]
    fn claims_are_judged_from_the_numbers() {
        let md = render(&fake_inputs());
        // The fake baseline has the best reward in both cases and the longest distance in both.
        assert!(md.contains("outperforms the rest by a considerable margin in cumulative RL reward\": **holds** — the baseline has the highest mean evaluation reward in 2 of 2 cases."), "{md}");
        assert!(md.contains(
            "shorter distance than the baseline\": **holds** — shorter in 2 of 2 cases."
        ));
        assert!(md.contains(
            "dist-err converges in 2.0 of 2 cases (mean over seeds), the best other agent in 1.0."
        ));
        assert!(md.contains("significantly lower\" (action errors under 0.075 N xyz): **holds**"));
    }

    #[test]
    fn csv_rows_cover_every_agent_seed_and_case() {
        let rows = metrics_rows(&fake_inputs().agents);
        assert_eq!(rows.len(), 2 * 3 * 2);
        assert_eq!(rows[0].len(), METRICS_HEADER.len());
        assert_eq!(rows[0][0], "baseline");
    }

    #[test]
    fn mean_sd_is_the_sample_form() {
        assert_eq!(mean_sd(&[1.0, 3.0]), (2.0, 2f64.sqrt()));
        assert_eq!(mean_sd(&[4.0]), (4.0, 0.0));
    }
}
