//! The multi-objective training bar: the wall time of the SER-conditioned policy's
//! budget (2.5× the steps of one agent) against one single-objective agent's, trained back to back
//! in this process with the real trainer so both see the same machine (`policy bench
//! --train-ratio STEPS`). Model cards record wall times too, but those depend on whatever else
//! ran at the time.

use crate::agents::{envs, train_config};
use learn::env::Agent;
use serde::{Deserialize, Serialize};

/// Where `policy bench --train-ratio N --record` files the measurement for the report, under `data/`.
pub const RECORD_FILE: &str = "train-cost.json";

/// The report's sentence for a measurement.
pub fn sentence(c: &TrainCost) -> String {
    format!(
        "**Training cost, measured back to back** (`policy bench --train-ratio {} --record docs/data/{RECORD_FILE}`): \
         {} for {} steps {:.1} s ({:.0} steps/s), ser for {} steps {:.1} s ({:.0} steps/s): {:.2}× (bar ≤ 3×).\n",
        c.requested_steps,
        c.single_agent,
        c.single_steps,
        c.single_wall_s,
        c.single_steps_per_s,
        c.ser_steps,
        c.ser_wall_s,
        c.ser_steps_per_s,
        c.ratio
    )
}

/// The conditioned policy's training steps for `steps` of one agent: 2.5× (scripts/train-ser.sh
/// uses the same): at exactly 3× the steps the wall time sits on the 3× bar itself, so start-up and
/// load noise would decide it (docs/paper-map.md, "Budgets").
pub fn ser_steps(steps: u64) -> u64 {
    steps * 5 / 2
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainCost {
    /// The STEPS asked for (the runs round up to whole rollouts).
    #[serde(default)]
    pub requested_steps: u64,
    pub single_agent: String,
    pub single_steps: u64,
    pub single_wall_s: f64,
    pub ser_steps: u64,
    pub ser_wall_s: f64,
    /// ser_wall_s / single_wall_s: the bar is ≤ 3.
    pub ratio: f64,
    pub ser_steps_per_s: f64,
    pub single_steps_per_s: f64,
}

/// Train `dist-err` for `steps` and `ser` for [`ser_steps`] (seed 0) into a scratch directory,
/// which is removed afterwards.
pub fn measure(steps: u64) -> Result<TrainCost, String> {
    let scratch = std::env::temp_dir().join(format!("marq-train-cost-{}", std::process::id()));
    let run = |agent: Agent, steps: u64| -> Result<(u64, f64), String> {
        let cfg = train_config(
            &crate::agents::Run::new(agent, flight::Profile::Physical),
            steps,
            0,
            scratch.join(agent.name()),
            false,
            false,
        );
        let r = learn::train::train(
            &cfg,
            envs(
                &crate::agents::Run::new(agent, flight::Profile::Physical),
                0,
            )?,
        )
        .map_err(|e| e.to_string())?;
        Ok((r.steps, r.wall_s))
    };
    let single = run(Agent::DistErr, steps);
    let ser = single
        .as_ref()
        .map_err(|e| e.clone())
        .and_then(|_| run(Agent::Ser, ser_steps(steps)));
    let _ = std::fs::remove_dir_all(&scratch);
    let ((s_steps, s_wall), (c_steps, c_wall)) = (single?, ser?);
    Ok(TrainCost {
        requested_steps: steps,
        single_agent: Agent::DistErr.name().into(),
        single_steps: s_steps,
        single_wall_s: s_wall,
        ser_steps: c_steps,
        ser_wall_s: c_wall,
        ratio: c_wall / s_wall,
        ser_steps_per_s: c_steps as f64 / c_wall,
        single_steps_per_s: s_steps as f64 / s_wall,
    })
}
