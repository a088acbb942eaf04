//! The evaluation grid's figures and the metrics table's rows.

use super::*;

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
