//! The random-walk experiment of section "Formulating the RL Task": uniform random actions within the
//! limits (eq. a_limits), the PID executing each one closed-loop, the training disturbances applied as
//! random steps. It measures how far the executed moves land from the intended ones: the per-axis
//! errors (fig. r_walk_err_dist), their means and covariance (table r_walk_stats), E[‖e‖] from the
//! fitted Gaussian (eq. r_walk_mag_est) beside the empirical mean, and the magnitude error
//! ‖action‖ − ‖executed‖ (fig. r_walk_err_mag).

use crate::experiments::stats::Gaussian3;
use flight::Layout;
use learn::env::{Agent, EnvConfig, QuadEnv};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use sim::Wind;

/// How the walk runs.
#[derive(Clone, Debug)]
pub struct Config {
    /// Actions to execute.
    pub steps: usize,
    pub seed: u64,
    /// The raw speed input a[3] (the paper's script: −1, i.e. no target velocity); `None` draws it
    /// uniformly like the other components.
    pub speed_raw: Option<f64>,
    /// The disturbance; `None` = the training winds in random order every 20 steps.
    pub wind: Option<Wind>,
    /// Where the walk starts (in the air, so the floor does not clip the first moves).
    pub start: Vector3<f64>,
    /// The walk is pushed back toward `start` when it strays farther than this per axis [m].
    pub leash_m: f64,
    /// Instead of the leash: the box [min, max] the walk is kept in (moves that would leave it
    /// are mirrored).
    pub region: Option<[Vector3<f64>; 2]>,
    /// Hover in place for two actions before the walk (in the air; from the floor it is moot).
    pub settle: bool,
    /// Monte Carlo draws for E[‖e‖].
    pub mc_samples: usize,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            steps: 5000,
            seed: 0,
            speed_raw: Some(-1.0),
            wind: None,
            start: Vector3::new(0.0, 0.0, 1.0),
            leash_m: 0.8,
            region: None,
            settle: true,
            mc_samples: 1_000_000,
        }
    }
}

/// What the walk measured.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub steps: usize,
    pub seed: u64,
    /// Mean and covariance of e = p_{t+1} − (p_t + Δ) (table r_walk_stats).
    pub stats: Gaussian3,
    /// E[‖e‖] under N(μ, Σ), Monte Carlo (eq. r_walk_mag_est; the paper: 0.08168 m).
    pub expected_norm_mc: f64,
    /// The sample mean of ‖e‖.
    pub mean_norm_empirical: f64,
    /// Mean of ‖Δ‖ − ‖p_{t+1} − p_t‖ (fig. r_walk_err_mag).
    pub mean_magnitude_error: f64,
    /// Largest ‖e‖ seen [m].
    pub max_norm: f64,
    /// Simulated seconds per action (mean).
    pub step_seconds: f64,
    #[serde(skip)]
    pub errors: Vec<Vector3<f64>>,
    #[serde(skip)]
    pub magnitude_errors: Vec<f64>,
    /// End position of each action.
    #[serde(skip)]
    pub trajectory: Vec<Vector3<f64>>,
    /// (s_t as the 12-d kinematic observation, a_t raw, p_{t+1} − p_t): the dataset D of a dynamics
    /// model.
    #[serde(skip)]
    pub samples: Vec<Sample>,
}

/// One transition of the walk.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    pub obs: Vec<f32>,
    pub action: [f32; 4],
    pub displacement: Vector3<f64>,
}

/// Run the walk.
pub fn run(cfg: &Config) -> Report {
    let mut env_cfg = EnvConfig::training(Agent::Dist);
    env_cfg.layout = Layout::Kinematic;
    env_cfg.wind = cfg
        .wind
        .clone()
        .unwrap_or_else(|| Wind::paper_training_shuffled(cfg.seed));
    env_cfg.start = cfg.start;
    env_cfg.episode_steps = u32::MAX;
    let mut env = QuadEnv::new(env_cfg);
    let mut obs = learn::env::Env::reset(&mut env);
    // Settle into a hover before the walk so the first errors are not the take-off transient.
    for _ in 0..(2 * cfg.settle as usize) {
        obs = env.step_full(&[0.0, 0.0, 0.0, -1.0]).0.obs;
    }
    let mut samples = Vec::with_capacity(cfg.steps);
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut errors = Vec::with_capacity(cfg.steps);
    let mut magnitude_errors = Vec::with_capacity(cfg.steps);
    let mut trajectory = Vec::with_capacity(cfg.steps + 1);
    let mut pos = env.world().state.pos;
    trajectory.push(pos);
    let mut seconds = 0.0;
    for _ in 0..cfg.steps {
        let mut a = [0.0f32; 4];
        for (k, ak) in a.iter_mut().take(3).enumerate() {
            let mut u: f64 = rng.random_range(-1.0..=1.0);
            // Keep the walk near its start (or in its region): moves that would stray are mirrored.
            let stray = match cfg.region {
                Some([lo, hi]) => (pos[k] > hi[k] && u > 0.0) || (pos[k] < lo[k] && u < 0.0),
                None => {
                    let off = pos[k] - cfg.start[k];
                    off.abs() > cfg.leash_m && u.signum() == off.signum()
                }
            };
            if stray {
                u = -u;
            }
            *ak = u as f32;
        }
        a[3] = cfg
            .speed_raw
            .unwrap_or_else(|| rng.random_range(-1.0..=1.0)) as f32;
        let (step, info) = env.step_full(&a);
        let o = &info.outcome;
        samples.push(Sample {
            obs: std::mem::replace(&mut obs, step.obs),
            action: a,
            displacement: o.executed(),
        });
        errors.push(o.error());
        magnitude_errors.push(crate::experiments::metrics::intended_minus_executed(
            &info.action.delta,
            &o.start,
            &o.end,
        ));
        seconds += o.duration_s;
        pos = o.end;
        trajectory.push(pos);
    }
    let stats = Gaussian3::fit(&errors);
    let n = errors.len().max(1) as f64;
    Report {
        steps: cfg.steps,
        seed: cfg.seed,
        expected_norm_mc: stats.expected_norm(cfg.mc_samples, cfg.seed ^ 0x5eed),
        mean_norm_empirical: errors.iter().map(|e| e.norm()).sum::<f64>() / n,
        mean_magnitude_error: magnitude_errors.iter().sum::<f64>() / n,
        max_norm: errors.iter().map(|e| e.norm()).fold(0.0, f64::max),
        step_seconds: seconds / n,
        stats,
        errors,
        magnitude_errors,
        trajectory,
        samples,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_walk_is_reproducible_and_its_statistics_are_consistent() {
        let cfg = Config {
            steps: 300,
            mc_samples: 20_000,
            ..Config::default()
        };
        let a = run(&cfg);
        let b = run(&cfg);
        assert_eq!(a.errors, b.errors);
        assert_eq!(a.errors.len(), 300);
        assert_eq!(a.samples.len(), 300);
        assert_eq!(a.samples[0].obs.len(), 12);
        // The dataset's displacement is the executed move: Δ + e.
        let s = &a.samples[7];
        let delta = Vector3::new(s.action[0] as f64, s.action[1] as f64, s.action[2] as f64) * 0.05;
        assert!((s.displacement - (delta + a.errors[7])).norm() < 1e-5);
        // Closed-loop PID with speed 0: the moves land within centimetres, never metres.
        assert!(
            a.mean_norm_empirical > 0.0 && a.mean_norm_empirical < 0.05,
            "{}",
            a.mean_norm_empirical
        );
        // The Gaussian's E‖e‖ is of the same order as the sample mean.
        assert!((a.expected_norm_mc / a.mean_norm_empirical - 1.0).abs() < 0.6);
        assert!((a.step_seconds - 2.0).abs() < 1e-9);
        // The leash holds: the walk stays within about a metre of its start.
        for p in &a.trajectory {
            assert!((p - cfg.start).amax() < cfg.leash_m + 0.2, "{p:?}");
        }
    }
}
