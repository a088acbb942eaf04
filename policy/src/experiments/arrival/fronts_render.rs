//! The fronts of time to arrive against action error as the report shows them: a figure per case
//! set (the learned planner's front as a line per seed, the classical grid's points and its front)
//! and the markdown: per set the classical front with the learned points that dominate each of its
//! points, the headline against the best classical planner, and how SER_W moves each seed.

use super::fronts::{Fronts, Point, SetFront};
use marq_plot::{Labels, Series};
use std::path::{Path, PathBuf};

/// The figure file of a set.
pub fn figure_name(set: &str) -> String {
    format!("fronts_{}.png", set.replace(' ', "_"))
}

fn xy(p: &Point) -> Option<(f64, f64)> {
    p.median_time_to_arrive_s
        .filter(|_| p.qualifies)
        .map(|t| (t, 1000.0 * p.mean_action_error_m))
}

/// One figure per set under `dir`; the paths written.
pub fn figures(f: &Fronts, dir: &Path) -> Result<Vec<PathBuf>, String> {
    let mut written = Vec::new();
    for s in &f.sets {
        let mut series = Vec::new();
        for family in ["p-step", "follower"] {
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .filter(|p| p.family == family)
                .filter_map(xy)
                .collect();
            series.push(Series::dots(format!("{family} (grid)"), pts));
        }
        let mut front: Vec<(f64, f64)> = s
            .points
            .iter()
            .filter(|p| s.classical_front.contains(&p.planner))
            .filter_map(xy)
            .collect();
        front.sort_by(|a, b| a.0.total_cmp(&b.0));
        series.push(Series::line_dots("classical front", front));
        for seed in &f.learned {
            let mut pts: Vec<&Point> = s.points.iter().filter(|p| &p.planner == seed).collect();
            pts.sort_by(|a, b| a.w.total_cmp(&b.w));
            let name = Path::new(seed)
                .file_name()
                .map_or(seed.clone(), |n| n.to_string_lossy().into_owned());
            series.push(Series::line_dots(
                format!("{name}, SER_W 0 → 1"),
                pts.iter().filter_map(|p| xy(p)).collect(),
            ));
        }
        let path = dir.join(figure_name(&s.set));
        let title = format!(
            "{}: time to arrive vs action error ({} cases)",
            s.set, s.cases
        );
        marq_plot::chart(
            &path,
            &Labels {
                title: &title,
                x: "median time to arrive [s]",
                y: "mean action error [mm]",
            },
            &series,
        )
        .map_err(|e| e.to_string())?;
        written.push(path);
    }
    Ok(written)
}

fn opt(x: Option<f64>, digits: usize) -> String {
    x.map_or("–".into(), |v| format!("{v:.digits$}"))
}

fn set_section(s: &SetFront, learned: &[String]) -> String {
    let mut md = format!("### {} ({} cases)\n\n", s.set, s.cases);
    let n_classical = s.points.iter().filter(|p| p.family != "learned").count();
    let qualifying = s
        .points
        .iter()
        .filter(|p| p.family != "learned" && p.qualifies)
        .count();
    md += &format!(
        "{qualifying} of {n_classical} classical configurations arrive in every case without leaving the fence; \
         {} of them form the classical front.\n\n",
        s.classical_front.len()
    );
    if let Some(h) = &s.headline {
        md += &format!(
            "Best classical planner by time: `{}`, {:.2} s median, {:.1} mm mean action error. ",
            h.best_classical,
            h.best_classical_time_s,
            1000.0 * h.best_classical_action_error_m
        );
        md += &match &h.faster {
            Some((who, r)) => format!(
                "The default's fastest point at equal or lower action error: `{who}`, {:.0} % of its time. ",
                100.0 * r
            ),
            None => "No point of the default is as precise as it. ".into(),
        };
        md += &match &h.more_precise {
            Some((who, r)) => format!(
                "Its most precise point at equal or lower time: `{who}`, {:.0} % of its action error. ",
                100.0 * r
            ),
            None => "No point of the default is as fast as it. ".into(),
        };
        md += if h.met {
            "**Bar met** (≥ 25 % faster at equal error, or ≥ 2× lower error at equal time).\n\n"
        } else {
            "**Bar not met** (≥ 25 % faster at equal error, or ≥ 2× lower error at equal time).\n\n"
        };
    } else {
        md += "No classical configuration qualifies on this set.\n\n";
    }
    md += "| classical front point | median time [s] | mean action error [mm] | dominated by |\n|---|---|---|---|\n";
    for v in &s.verdicts {
        let p = s.points.iter().find(|p| p.planner == v.classical);
        md += &format!(
            "| `{}` | {} | {} | {} |\n",
            v.classical,
            opt(p.and_then(|p| p.median_time_to_arrive_s), 2),
            opt(p.map(|p| 1000.0 * p.mean_action_error_m), 1),
            if v.dominated_by.is_empty() {
                "**none**".to_string()
            } else {
                v.dominated_by
                    .iter()
                    .map(|d| format!("`{d}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            }
        );
    }
    md += "\n| learned planner | SER_W | arrived [%] | median time [s] | mean action error [mm] | flights that left the fence |\n|---|---|---|---|---|---|\n";
    for seed in learned {
        let mut pts: Vec<&Point> = s.points.iter().filter(|p| &p.planner == seed).collect();
        pts.sort_by(|a, b| a.w.total_cmp(&b.w));
        for p in pts {
            md += &format!(
                "| `{}` | {} | {:.1} | {} | {:.1} | {} |\n",
                p.planner,
                p.w,
                100.0 * p.arrival_rate,
                opt(p.median_time_to_arrive_s, 2),
                1000.0 * p.mean_action_error_m,
                p.breaches
            );
        }
    }
    md += "\n| seed | SER_W 0 → 1: time | action error | both monotone in w | arrival 100 % at every w |\n|---|---|---|---|---|\n";
    for p in &s.preference {
        md += &format!(
            "| `{}` | {} | {:+.0} % | {} | {} |\n",
            p.seed,
            p.time_change
                .map_or("–".into(), |c| format!("{:+.0} %", 100.0 * c)),
            100.0 * p.action_error_change,
            if p.time_monotone && p.action_error_monotone {
                "yes"
            } else {
                "no"
            },
            if p.arrival_everywhere { "yes" } else { "no" }
        );
    }
    md += &format!("\n![{} front](figures/{})\n\n", s.set, figure_name(&s.set));
    md
}

/// The markdown section.
pub fn section(f: &Fronts) -> String {
    let mut md = String::from("## The product's planner against classical control\n\n");
    md += &format!(
        "`policy arrival --fronts` flies the learned flight planner (seeds {}) at SER_W ∈ {{{}}} and every \
         configuration of two classical planners on the same autopilot and inner loop — the p-step family \
         (a step of gain × the distance toward the goal, at most cap per axis, at a target speed) and a \
         trajectory follower as PX4's position controller flies a goto (a jerk-limited setpoint at a cruise \
         speed, braking to stop on the goal) — through the autopilot's flight loop (hand-over to the PID hold \
         within {:.0} cm, the fence failsafe, the land detector), on three sets of cases (seed {}). Time to arrive: \
         when the 10 s within 5 cm began (the median over the flights); action error: ‖p_t+1 − (p_t + Δ)‖ \
         averaged over each flight's RL steps, then over the flights. A point dominates another when it arrives \
         in every case without leaving the fence and is no slower and no less precise.\n\n",
        f.learned
            .iter()
            .map(|s| format!("`{s}`"))
            .collect::<Vec<_>>()
            .join(", "),
        f.weights
            .iter()
            .map(|w| w.to_string())
            .collect::<Vec<_>>()
            .join(", "),
        100.0 * f.hold_radius_m,
        f.seed
    );
    for s in &f.sets {
        md += &set_section(s, &f.learned);
    }
    md
}
