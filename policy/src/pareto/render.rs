//! The multi-objective section's markdown: the fronts and their indicators, the seeds' spread,
//! and the λ sweep.

use super::*;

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
