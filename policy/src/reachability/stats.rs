//! An agent's measured action-error statistics (`docs/data/err-stats/<agent>.json`, written by
//! `policy eval`) and their conversion to the rates the continuous-time reachability model needs.
//!
//! The errors are per RL step, e = p_{t+1} − (p_t + Δ_t), in metres. Over one step of duration T
//! the model ẋ = u + d moves by u·T + d·T, so a per-step quantity q becomes the rate q / T: the
//! disturbance bound is d_i = std_i / T (one standard deviation, as the paper uses) and the
//! control bound in the same frame is u_max = 0.05 m / T (eq. `a_limits`). Only the ratio d/u_max
//! decides the shape of the tube, and in this frame it is std_i / 0.05 m, whatever T is.

use super::Error;
use serde::Deserialize;

/// The action limit per axis per RL step, metres (eq. `a_limits`).
pub const ACTION_LIMIT_M: f64 = 0.05;

/// The schema `policy eval` writes (extra fields are ignored, so the writer may add some).
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct ErrStats {
    pub agent: String,
    /// The disturbance the statistics were measured under, e.g. "0.075,xyz" (N, axes).
    pub wind: String,
    /// Number of RL steps measured.
    pub n: u64,
    pub mean: [f64; 3],
    pub cov: [[f64; 3]; 3],
    pub std: [f64; 3],
    /// Mean simulated duration of one RL step, seconds.
    pub step_seconds: f64,
}

impl ErrStats {
    pub fn parse(text: &str) -> Result<ErrStats, Error> {
        let s: ErrStats =
            serde_json::from_str(text).map_err(|e| Error(format!("error statistics: {e}")))?;
        if !(s.step_seconds.is_finite() && s.step_seconds > 0.0) {
            return Err(Error(format!(
                "error statistics of {}: step_seconds = {} must be > 0",
                s.agent, s.step_seconds
            )));
        }
        if s.std.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(Error(format!(
                "error statistics of {}: std {:?} must be finite and ≥ 0",
                s.agent, s.std
            )));
        }
        Ok(s)
    }

    /// Disturbance bound per axis, m/s: one standard deviation per step over the step's duration.
    pub fn dmax_rate(&self) -> [f64; 3] {
        self.std.map(|s| s / self.step_seconds)
    }

    /// Control bound in the same frame, m/s: the action limit over the step's duration.
    pub fn umax_rate(&self) -> f64 {
        ACTION_LIMIT_M / self.step_seconds
    }
}

/// Table `err1_base` (baseline agent), covariances as printed.
pub const PAPER_BASELINE_COV: [[f64; 3]; 3] = [
    [0.05963, 0.02477, 0.0],
    [0.02477, 0.09416, 0.01642],
    [0.0, 0.01642, 0.08471],
];
/// Table `err2_dist_err` (dist-err agent), covariances as printed.
pub const PAPER_DIST_ERR_COV: [[f64; 3]; 3] = [
    [0.03474, 0.0, 0.0],
    [0.0, 0.02833, 0.00691],
    [0.0, 0.00691, 0.02764],
];

/// One standard deviation per axis from a covariance's diagonal.
pub fn std_of(cov: &[[f64; 3]; 3]) -> [f64; 3] {
    [cov[0][0].sqrt(), cov[1][1].sqrt(), cov[2][2].sqrt()]
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = r#"{"agent": "dist-err", "wind": "0.075,xyz", "n": 1200,
        "mean": [-0.02, 0.035, 0.01], "cov": [[0.0004,0,0],[0,0.0009,0],[0,0,0.0001]],
        "std": [0.02, 0.03, 0.01], "step_seconds": 0.1}"#;

    #[test]
    fn parses_and_converts_to_rates() {
        let s = ErrStats::parse(SAMPLE).unwrap();
        assert_eq!(s.agent, "dist-err");
        let d = s.dmax_rate();
        assert!(
            (d[0] - 0.2).abs() < 1e-12 && (d[1] - 0.3).abs() < 1e-12 && (d[2] - 0.1).abs() < 1e-12
        );
        assert!((s.umax_rate() - 0.5).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_files_with_a_reason() {
        assert!(ErrStats::parse("{")
            .unwrap_err()
            .0
            .contains("error statistics"));
        let zero = SAMPLE.replace("\"step_seconds\": 0.1", "\"step_seconds\": 0");
        assert!(ErrStats::parse(&zero)
            .unwrap_err()
            .0
            .contains("step_seconds"));
        let neg = SAMPLE.replace("[0.02, 0.03, 0.01]", "[0.02, -0.03, 0.01]");
        assert!(ErrStats::parse(&neg).unwrap_err().0.contains("std"));
        let missing = SAMPLE.replace("\"n\": 1200,", "");
        assert!(ErrStats::parse(&missing).is_err());
    }

    /// Read as metres per step, the paper's own tables put one standard deviation at 0.17–0.31 m,
    /// three to six times the 0.05 m action limit: both agents' disturbances beat the control on
    /// every axis and both tubes would be the bare target ball. The paper's large dist-err tube
    /// therefore needs another reading of the tables (see docs/paper-map.md, "Reachability").
    #[test]
    fn the_papers_tables_read_in_metres_exceed_the_action_limit() {
        for cov in [PAPER_BASELINE_COV, PAPER_DIST_ERR_COV] {
            let s = std_of(&cov);
            assert!(s.iter().all(|&v| v > 3.0 * ACTION_LIMIT_M), "{s:?}");
        }
        let (b, e) = (std_of(&PAPER_BASELINE_COV), std_of(&PAPER_DIST_ERR_COV));
        assert!((0..3).all(|i| e[i] < b[i]));
    }
}
