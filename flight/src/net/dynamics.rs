//! The learned ideal dynamics f̂(s, a) → Δp of the paper's "Connection to Model-based RL" as the
//! flight stack uses it: the model the action error of `dist-err-learned` is measured against, in
//! training and in flight alike. Fitting it (dataset, Adam) is the `policy` crate's
//! `dynamics` module; this one loads, saves and evaluates the network.

use super::io::{get_mlp, put_mlp, write_atomic};
use super::{Mlp, MlpWork, Tensors};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Inputs: the 12-d kinematic observation then the raw action.
pub const IN_DIM: usize = 16;
pub const OUT_DIM: usize = 3;
const PREFIX: &str = "dynamics";

/// How well f̂ fits, in metres.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct FitReport {
    pub n_train: usize,
    pub n_test: usize,
    pub train_rmse_m: f64,
    pub test_rmse_m: f64,
    /// RMSE of the paper's closed-form ideal, Δp = 0.05·a[0:3], on the same test rows.
    pub test_rmse_closed_form_m: f64,
    /// Per-axis test RMSE.
    pub test_rmse_axes_m: [f64; 3],
    pub epochs: usize,
}

/// f̂ with its input standardisation and output scale.
#[derive(Clone, Debug)]
pub struct LearnedDynamics {
    pub mlp: Mlp,
    pub in_mean: Vec<f32>,
    pub in_std: Vec<f32>,
    /// Targets are learned as Δp / out_scale.
    pub out_scale: f32,
}

impl LearnedDynamics {
    pub fn standardise(&self, x: &[f32], out: &mut Vec<f32>) {
        out.clear();
        for row in x.chunks_exact(IN_DIM) {
            out.extend(
                row.iter()
                    .enumerate()
                    .map(|(k, v)| (v - self.in_mean[k]) / self.in_std[k]),
            );
        }
    }

    /// Predicted Δp for each input row.
    pub fn predict(&self, x: &[f32]) -> Vec<f32> {
        let mut z = Vec::with_capacity(x.len());
        self.standardise(x, &mut z);
        let mut ws = MlpWork::default();
        let n = x.len() / IN_DIM;
        self.mlp
            .forward(&z, n, &mut ws)
            .iter()
            .map(|v| v * self.out_scale)
            .collect()
    }

    /// Write `card.json` (metadata, fit report) and `model.safetensors` into `dir`.
    pub fn save(&self, dir: &Path, card: &DynamicsCard) -> Result<(), String> {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        let mut t = Tensors::new();
        put_mlp(&mut t, PREFIX, &self.mlp);
        t.insert("norm.mean", vec![IN_DIM], self.in_mean.clone());
        t.insert("norm.std", vec![IN_DIM], self.in_std.clone());
        t.insert("norm.out_scale", vec![1], vec![self.out_scale]);
        t.save(&dir.join("model.safetensors"))
            .map_err(|e| e.to_string())?;
        let json = serde_json::to_string_pretty(card).map_err(|e| e.to_string())? + "\n";
        write_atomic(&dir.join("card.json"), json.as_bytes()).map_err(|e| e.to_string())
    }

    /// Load a model written by `save`, checking its card and shapes.
    pub fn load(dir: &Path) -> Result<LearnedDynamics, String> {
        let card_path = dir.join("card.json");
        let text = std::fs::read_to_string(&card_path).map_err(|e| {
            format!(
                "cannot read {}: {e}; fit one with `policy fit-model`",
                card_path.display()
            )
        })?;
        let card: DynamicsCard =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", card_path.display()))?;
        if card.kind != "ideal-dynamics" || card.in_dim != IN_DIM || card.out_dim != OUT_DIM {
            return Err(format!(
                "{}: not an ideal-dynamics model of {IN_DIM} → {OUT_DIM}",
                card_path.display()
            ));
        }
        let t = Tensors::load(&dir.join("model.safetensors")).map_err(|e| e.to_string())?;
        let sizes = [&[IN_DIM][..], &card.hidden, &[OUT_DIM]].concat();
        let mlp = get_mlp(&t, PREFIX, &sizes).map_err(|e| e.to_string())?;
        let get = |name: &str, n: usize| {
            t.expect(name, &[n])
                .map(|v| v.to_vec())
                .map_err(|e| e.to_string())
        };
        Ok(LearnedDynamics {
            mlp,
            in_mean: get("norm.mean", IN_DIM)?,
            in_std: get("norm.std", IN_DIM)?,
            out_scale: get("norm.out_scale", 1)?[0],
        })
    }
}

impl crate::rl_step::IdealModel for LearnedDynamics {
    fn displacement(&self, kinematic_obs: &[f32], action: &[f32; 4]) -> Vector3<f64> {
        let input: Vec<f32> = kinematic_obs
            .iter()
            .take(12)
            .chain(action.iter())
            .copied()
            .collect();
        if input.len() != IN_DIM {
            return Vector3::new(action[0] as f64, action[1] as f64, action[2] as f64) * 0.05;
        }
        let p = self.predict(&input);
        Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64)
    }
}

/// The metadata card of a fitted model.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DynamicsCard {
    pub kind: String,
    pub in_dim: usize,
    pub out_dim: usize,
    pub inputs: Vec<String>,
    pub outputs: Vec<String>,
    pub hidden: Vec<usize>,
    pub dataset: String,
    pub dataset_steps: usize,
    pub seed: u64,
    pub fit: FitReport,
    pub git_commit: String,
}
