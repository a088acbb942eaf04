//! The training curve's figure (mean episode return against timesteps), drawn from a run's
//! `curve.csv` when training ends.

use marq_plot::{chart, Labels, Series};
use std::path::Path;

/// The training curve (mean episode return against timesteps) from a trainer's `curve.csv`.
pub fn training_curve(csv: &Path, png: &Path, agent: &str) -> Result<(), String> {
    let text =
        std::fs::read_to_string(csv).map_err(|e| format!("cannot read {}: {e}", csv.display()))?;
    let pts: Vec<(f64, f64)> = text
        .lines()
        .skip(1)
        .filter_map(|l| {
            let mut f = l.split(',');
            let t = f.next()?.parse().ok()?;
            let _wall = f.next()?;
            let r = f.next()?.parse().ok()?;
            Some((t, r))
        })
        .collect();
    chart(
        png,
        &Labels {
            title: &format!("Training curve: {agent}"),
            x: "timesteps",
            y: "mean episode return",
        },
        &[Series::line(agent, pts)],
    )
    .map_err(|e| e.0)
}
