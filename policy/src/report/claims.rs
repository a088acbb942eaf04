//! The paper's claims against ours: the paper's columns, ratios of means and medians over cases,
//! the saved models' costs, and each claim's effect with its seed interval and verdict.

use super::*;

/// The paper's value of a metric column over its grid, for one agent.
pub(super) fn paper_column(
    agent: &str,
    f: impl Fn(&paper::MetricsRow, usize) -> f64,
) -> Option<Vec<f64>> {
    let i = paper_index(agent)?;
    Some(paper::METRICS.iter().map(|r| f(r, i)).collect())
}

pub(super) fn paper_distance(r: &paper::MetricsRow, i: usize) -> f64 {
    r.2[i]
}
pub(super) fn paper_smoothness(r: &paper::MetricsRow, i: usize) -> f64 {
    r.3[i]
}
pub(super) fn paper_ascent(r: &paper::MetricsRow, i: usize) -> f64 {
    r.4[i]
}
pub(super) fn paper_converged(r: &paper::MetricsRow, i: usize) -> f64 {
    r.5[i] as u8 as f64
}

/// The paper's grid in our case order (`Direction::ALL` × magnitudes), for per-case statistics.
pub(super) fn paper_by_case(
    agent: &str,
    f: fn(&paper::MetricsRow, usize) -> f64,
) -> Option<Vec<f64>> {
    let i = paper_index(agent)?;
    Direction::ALL
        .iter()
        .flat_map(|&d| d.magnitudes().map(move |m| (d, m)))
        .map(|(d, m)| paper_row(d, m).map(|r| f(r, i)))
        .collect()
}

/// Per-case values of one seed: `[case]`.
type SeedCases = Vec<f64>;

pub(super) fn per_seed_cases(a: &AgentResults, f: impl Fn(&Episode) -> f64) -> Vec<SeedCases> {
    a.runs.iter().map(|r| r.iter().map(&f).collect()).collect()
}

/// The mean over the seeds drawn, case by case.
pub(super) fn case_means(seeds: &[&SeedCases]) -> Vec<f64> {
    let n = seeds.first().map_or(0, |s| s.len());
    (0..n)
        .map(|k| effect::mean(seeds.iter().map(|s| s[k])))
        .collect()
}

/// Ratio of grid means, `num` over `den` (each a mean over its agents), with its seed interval.
pub(super) fn ratio_of_means(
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
pub(super) fn median_case_ratio(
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
pub(super) fn paper_median_ratio(num: &[f64], den: &[f64]) -> f64 {
    effect::median(num.iter().zip(den).map(|(a, b)| a / b).collect())
}

/// Costs −Σ R_nav on the saved models' grid, per seed: `[case]`.
pub(super) fn saved_costs(a: &AgentResults) -> Vec<SeedCases> {
    a.saved_start
        .iter()
        .map(|r| r.iter().map(|c| -c.reward).collect())
        .collect()
}

/// The paper's saved-model costs in `reproduce::saved_model_cases` order, for one agent.
pub(super) fn paper_saved_costs(agent: &str) -> Option<Vec<f64>> {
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
pub(super) fn saved_cost_ratio(
    num: &AgentResults,
    den: &[&AgentResults],
    paper: f64,
    seed: u64,
) -> Effect {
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
pub(super) fn judged(e: &Effect, digits: usize) -> String {
    format!("**{}** — {}", Verdict::judge(e).word(), e.describe(digits))
}

/// One claim of the paper with its effect in each profile.
pub(super) struct Claim {
    text: String,
    /// What the statistic is, for the reader.
    statistic: String,
    per_profile: Vec<(Profile, Effect)>,
    digits: usize,
}

/// The claims of the paper, each weighed by its effect size in every profile present.
pub(super) fn claims(inp: &Inputs) -> Vec<Claim> {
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
pub(super) fn claim_lines(inp: &Inputs) -> Vec<String> {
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
