//! The paper's figures, drawn from experiment results into PNG files (one function per figure label).

use crate::experiments::random_walk;
use marq_plot::{chart, histogram, Labels, Series};
use std::path::Path;

/// figs r_walk_err_dist, r_walk_err_mag, r_walk_traj.
pub fn random_walk(r: &random_walk::Report, dir: &Path) -> Result<(), String> {
    let axes: Vec<Vec<f64>> = (0..3)
        .map(|k| r.errors.iter().map(|e| e[k]).collect())
        .collect();
    let lim = axes
        .iter()
        .flatten()
        .fold(0.0f64, |m, x| m.max(x.abs()))
        .max(1e-3);
    histogram(
        &dir.join("r_walk_err_dist.png"),
        &Labels {
            title: "Random walk: action errors per axis",
            x: "e = p(t+1) - (p(t) + Δ) [m]",
            y: "density",
        },
        &[("x_e", &axes[0]), ("y_e", &axes[1]), ("z_e", &axes[2])],
        60,
        -lim,
        lim,
    )
    .map_err(|e| e.0)?;
    let m = &r.magnitude_errors;
    let lo = m.iter().copied().fold(f64::MAX, f64::min).min(0.0);
    let hi = m.iter().copied().fold(f64::MIN, f64::max).max(1e-3);
    histogram(
        &dir.join("r_walk_err_mag.png"),
        &Labels {
            title: "Random walk: |action| - |executed|",
            x: "[m] (lower is better)",
            y: "density",
        },
        &[("|Δ| - |p(t+1) - p(t)|", m)],
        60,
        lo,
        hi,
    )
    .map_err(|e| e.0)?;
    let xy: Vec<(f64, f64)> = r.trajectory.iter().map(|p| (p.x, p.y)).collect();
    let xz: Vec<(f64, f64)> = r.trajectory.iter().map(|p| (p.x, p.z)).collect();
    chart(
        &dir.join("r_walk_traj.png"),
        &Labels {
            title: "Random walk: trajectory (action end points)",
            x: "x [m]",
            y: "y or z [m]",
        },
        &[Series::line("x-y", xy), Series::line("x-z", xz)],
    )
    .map_err(|e| e.0)
}

/// fig. train_dists: the training disturbances over one cycle of the schedule.
pub fn training_disturbances(png: &Path) -> Result<(), String> {
    let w = sim::Wind::paper_training();
    let steps = 7 * 20;
    let axis = |k: usize| -> Vec<(f64, f64)> {
        (0..steps)
            .flat_map(|t| {
                let f = w.force(0.0, t as u64)[k];
                [(t as f64, f), (t as f64 + 1.0, f)]
            })
            .collect()
    };
    chart(
        png,
        &Labels {
            title: "Training disturbances (flipped every 20 RL steps)",
            x: "RL step",
            y: "force [N]",
        },
        &[
            Series::line("X", axis(0)),
            Series::line("Y", axis(1)),
            Series::line("Z", axis(2)),
        ],
    )
    .map_err(|e| e.0)
}
