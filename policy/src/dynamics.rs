//! Learned ideal dynamics (the paper's "Connection to Model-based RL"): a dataset D of
//! (s_t, a_t, p_{t+1} − p_t) flown under ideal conditions (no wind) by the random-walk driver, a small
//! tanh MLP f̂(s, a) → Δp fitted to it by least squares with a held-out split, its metadata card, and
//! the `IdealModel` the environment measures action errors against (agent `dist-err-learned`).
//!
//! Only the three vital states (the position change) are predicted, as the paper suggests.

use crate::experiments::random_walk;
pub use flight::net::dynamics::{DynamicsCard, FitReport, LearnedDynamics, IN_DIM, OUT_DIM};
use flight::net::{Mlp, MlpWork};
use learn::adam::Adam;
use nalgebra::Vector3;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use sim::Wind;

/// The dataset D: rows of inputs (`IN_DIM`) and targets (Δp, metres).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Dataset {
    pub x: Vec<f32>,
    pub y: Vec<f32>,
}

impl Dataset {
    pub fn len(&self) -> usize {
        self.y.len() / OUT_DIM
    }

    pub fn is_empty(&self) -> bool {
        self.y.is_empty()
    }

    fn push(&mut self, input: &[f32], target: &[f32]) {
        self.x.extend_from_slice(input);
        self.y.extend_from_slice(target);
    }
}

/// Where the dataset's walks fly: the box the agents fly in (from the training start (0, 0, 0)
/// and the evaluation start (2, 0, 0) on the floor to the goal (0, 0, 1)), with a margin.
pub const REGION: [Vector3<f64>; 2] = [Vector3::new(-0.3, -0.5, 0.0), Vector3::new(2.3, 0.5, 1.5)];

/// Actions per walk: each walk starts at rest on the floor, so take-offs are in the data.
pub const WALK_STEPS: usize = 250;

/// Fly `steps` uniformly random actions (all four components, speed included) with no wind and
/// record (s_t, a_t, p_{t+1} − p_t): walks of [`WALK_STEPS`] actions, each from rest on the floor
/// at a seeded x ∈ [0, 2], y ∈ [−0.2, 0.2], kept in [`REGION`] — the states the agents fly through,
/// take-off included.
pub fn collect(steps: usize, seed: u64) -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xd1a_5e7);
    let mut d = Dataset::default();
    let mut left = steps;
    let mut walk = 0u64;
    while left > 0 {
        let n = left.min(WALK_STEPS);
        let start = Vector3::new(
            rng.random_range(0.0..=2.0),
            rng.random_range(-0.2..=0.2),
            0.0,
        );
        let w = random_walk::run(&random_walk::Config {
            steps: n,
            seed: seed.wrapping_mul(1_000_003).wrapping_add(walk),
            speed_raw: None,
            wind: Some(Wind::Calm),
            start,
            region: Some(REGION),
            settle: false,
            mc_samples: 1,
            ..random_walk::Config::default()
        });
        for s in &w.samples {
            let input: Vec<f32> = s.obs.iter().chain(s.action.iter()).copied().collect();
            let target = [
                s.displacement.x as f32,
                s.displacement.y as f32,
                s.displacement.z as f32,
            ];
            d.push(&input, &target);
        }
        left -= n;
        walk += 1;
    }
    d
}

/// What [`collect`] flies, for the model card.
pub const DATASET: &str = "random walks from rest on the floor (x in [0, 2], y in [-0.2, 0.2]), 250 actions each, kept in x [-0.3, 2.3], y [-0.5, 0.5], z [0, 1.5]; no wind, uniform actions (speed included)";

/// RMSE [m] of `model`'s predicted Δp over every row of `data` (all three axes pooled).
pub fn rmse(model: &LearnedDynamics, data: &Dataset) -> f64 {
    let p = model.predict(&data.x);
    let se: f64 = p
        .iter()
        .zip(&data.y)
        .map(|(a, b)| ((a - b) as f64).powi(2))
        .sum();
    (se / data.y.len().max(1) as f64).sqrt()
}

/// How f̂ is fitted.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FitConfig {
    pub hidden: Vec<usize>,
    pub epochs: usize,
    pub batch: usize,
    pub learning_rate: f32,
    /// Fraction of D held out for the test error.
    pub holdout: f64,
    pub seed: u64,
}

impl Default for FitConfig {
    fn default() -> Self {
        FitConfig {
            hidden: vec![64, 64],
            epochs: 150,
            batch: 256,
            learning_rate: 1e-3,
            holdout: 0.2,
            seed: 0,
        }
    }
}

/// Fit f̂ to `data` by minibatch Adam on the mean squared error; the last `holdout` fraction of a
/// seeded shuffle is the test set.
pub fn fit(data: &Dataset, cfg: &FitConfig) -> Result<(LearnedDynamics, FitReport), String> {
    let n = data.len();
    if n < 10 {
        return Err(format!(
            "{n} samples are too few to fit a model; collect more (--steps)"
        ));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(&mut rng);
    let n_test = ((n as f64 * cfg.holdout).round() as usize).clamp(1, n - 1);
    let (test, train) = order.split_at(n_test);

    // Per-input mean and standard deviation over the training rows.
    let rows = || train.iter().map(|&i| &data.x[i * IN_DIM..(i + 1) * IN_DIM]);
    let m = train.len() as f32;
    let mut in_mean = vec![0.0f32; IN_DIM];
    for row in rows() {
        in_mean.iter_mut().zip(row).for_each(|(a, v)| *a += v / m);
    }
    let mut in_var = [0.0f32; IN_DIM];
    for row in rows() {
        in_var
            .iter_mut()
            .zip(row)
            .zip(&in_mean)
            .for_each(|((a, v), mu)| *a += (v - mu).powi(2) / m);
    }
    // Constant inputs (yaw stays 0 in the walk, say) get unit scale instead of a division by zero.
    let in_std: Vec<f32> = in_var
        .iter()
        .map(|v| if v.sqrt() > 1e-6 { v.sqrt() } else { 1.0 })
        .collect();
    let out_scale = 0.05;
    let sizes = [&[IN_DIM][..], &cfg.hidden, &[OUT_DIM]].concat();
    let mut mlp = Mlp::new(&sizes);
    learn::init::init_mlp(&mut mlp, std::f32::consts::SQRT_2, 1.0, &mut rng);
    let mut model = LearnedDynamics {
        mlp,
        in_mean,
        in_std,
        out_scale,
    };

    let mut adam = Adam::new(&[model.mlp.n_params()], cfg.learning_rate);
    let mut grad = vec![0.0f32; model.mlp.n_params()];
    let mut ws = MlpWork::default();
    let (mut xb, mut zb, mut yb, mut dout) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut idx: Vec<usize> = train.to_vec();
    for _ in 0..cfg.epochs {
        idx.shuffle(&mut rng);
        for chunk in idx.chunks(cfg.batch.max(1)) {
            xb.clear();
            yb.clear();
            for &i in chunk {
                xb.extend_from_slice(&data.x[i * IN_DIM..(i + 1) * IN_DIM]);
                yb.extend(
                    data.y[i * OUT_DIM..(i + 1) * OUT_DIM]
                        .iter()
                        .map(|v| v / out_scale),
                );
            }
            model.standardise(&xb, &mut zb);
            let out = model.mlp.forward(&zb, chunk.len(), &mut ws);
            let scale = 2.0 / (chunk.len() * OUT_DIM) as f32;
            dout.clear();
            dout.extend(out.iter().zip(&yb).map(|(o, y)| scale * (o - y)));
            grad.fill(0.0);
            model.mlp.backward(&zb, &mut ws, &dout, &mut grad, None);
            adam.step(&mut [model.mlp.params_mut()], &[&grad]);
        }
    }

    let rmse = |rows: &[usize], pred: &dyn Fn(&[f32]) -> Vec<f32>| -> ([f64; 3], f64) {
        let mut x = Vec::with_capacity(rows.len() * IN_DIM);
        for &i in rows {
            x.extend_from_slice(&data.x[i * IN_DIM..(i + 1) * IN_DIM]);
        }
        let p = pred(&x);
        let mut se = [0.0f64; 3];
        for (r, &i) in rows.iter().enumerate() {
            for k in 0..OUT_DIM {
                se[k] += ((p[r * OUT_DIM + k] - data.y[i * OUT_DIM + k]) as f64).powi(2);
            }
        }
        let axes = se.map(|s| (s / rows.len() as f64).sqrt());
        let all = (se.iter().sum::<f64>() / (rows.len() * OUT_DIM) as f64).sqrt();
        (axes, all)
    };
    let learned = |x: &[f32]| model.predict(x);
    let closed_form = |x: &[f32]| -> Vec<f32> {
        x.chunks_exact(IN_DIM)
            .flat_map(|r| [r[12] * 0.05, r[13] * 0.05, r[14] * 0.05])
            .collect()
    };
    let (_, train_rmse) = rmse(train, &learned);
    let (axes, test_rmse) = rmse(test, &learned);
    let (_, cf) = rmse(test, &closed_form);
    let report = FitReport {
        n_train: train.len(),
        n_test: test.len(),
        train_rmse_m: train_rmse,
        test_rmse_m: test_rmse,
        test_rmse_closed_form_m: cf,
        test_rmse_axes_m: axes,
        epochs: cfg.epochs,
    };
    Ok((model, report))
}

#[cfg(test)]
mod tests {
    use super::*;
    use flight::IdealModel;
    use std::path::Path;

    /// A known smooth map of the 16 inputs to Δp.
    fn synthetic(n: usize, seed: u64) -> Dataset {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut d = Dataset::default();
        for _ in 0..n {
            let x: Vec<f32> = (0..IN_DIM)
                .map(|_| rand::Rng::random_range(&mut rng, -1.0f32..1.0))
                .collect();
            let y = [
                0.05 * x[12] + 0.02 * (2.0 * x[0]).sin(),
                0.05 * x[13] - 0.01 * x[1] * x[15],
                0.05 * x[14] + 0.03 * x[15].tanh(),
            ];
            d.push(&x, &y);
        }
        d
    }

    #[test]
    fn fits_a_known_synthetic_map_and_beats_the_closed_form() {
        let data = synthetic(4000, 1);
        let cfg = FitConfig::default();
        let (model, rep) = fit(&data, &cfg).unwrap();
        assert_eq!(rep.n_train + rep.n_test, 4000);
        // Targets have spread ≈ 0.035 m; the fit must explain nearly all of it.
        assert!(rep.test_rmse_m < 0.004, "{rep:?}");
        assert!(
            rep.test_rmse_m < 0.25 * rep.test_rmse_closed_form_m,
            "{rep:?}"
        );
        // Round trip through the files gives the same predictions.
        let dir = std::env::temp_dir().join(format!("marq-dyn-{}", std::process::id()));
        let card = DynamicsCard {
            kind: "ideal-dynamics".into(),
            in_dim: IN_DIM,
            out_dim: OUT_DIM,
            inputs: vec![],
            outputs: vec![],
            hidden: cfg.hidden.clone(),
            dataset: "synthetic".into(),
            dataset_steps: 4000,
            seed: 1,
            fit: rep.clone(),
            git_commit: String::new(),
        };
        model.save(&dir, &card).unwrap();
        let back = LearnedDynamics::load(&dir).unwrap();
        let x = &data.x[..IN_DIM * 5];
        assert_eq!(model.predict(x), back.predict(x));
        // The env's view: kinematic obs + action → Δp.
        let d = back.displacement(
            &data.x[..12],
            &[data.x[12], data.x[13], data.x[14], data.x[15]],
        );
        assert!((d.x as f32 - model.predict(&data.x[..IN_DIM])[0]).abs() < 1e-6);
    }

    #[test]
    fn bad_inputs_are_errors() {
        assert!(fit(&Dataset::default(), &FitConfig::default())
            .unwrap_err()
            .contains("too few"));
        let e = LearnedDynamics::load(Path::new("/nonexistent/dyn")).unwrap_err();
        assert!(e.contains("policy fit-model"), "{e}");
    }

    #[test]
    fn collects_windless_transitions_from_the_floor_across_the_flown_region() {
        let d = collect(600, 3);
        assert_eq!(d.len(), 600);
        assert_eq!(d.x.len(), 600 * IN_DIM);
        assert!(d.y.iter().all(|v| v.abs() < 0.5));
        let col = |c: usize| d.x.chunks(IN_DIM).map(move |r| r[c]);
        // Three walks, each starting at rest on the floor: take-offs are in the data.
        assert!(col(2).filter(|z| *z == 0.0).count() >= 3);
        // x spans the flown region and z climbs well off the floor.
        let (xmin, xmax) = col(0).fold((f32::MAX, f32::MIN), |(a, b), x| (a.min(x), b.max(x)));
        assert!(xmin < 0.7 && xmax > 1.3, "{xmin} … {xmax}");
        assert!(col(2).fold(0.0f32, f32::max) > 0.5);
        assert_eq!(collect(600, 3), d, "seeded");
    }
}
