//! The reachability section's markdown: the tubes, the paper's claims judged on them, the
//! policies' own tubes, and the tubes against the real closed loop.

use super::*;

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
