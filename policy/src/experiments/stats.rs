//! Error statistics of the paper: per-axis means and the covariance matrix of action errors (table
//! r_walk_stats, err1_base, err2_dist_err; population form 1/N as the paper writes it), and the Monte
//! Carlo estimate of E[‖e‖] under N(μ, Σ) (eq. r_walk_mag_est).

use nalgebra::{Matrix3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Mean and covariance of a 3-d sample.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gaussian3 {
    pub n: usize,
    pub mean: [f64; 3],
    /// Row-major 3×3 covariance, 1/N normalisation.
    pub cov: [[f64; 3]; 3],
}

impl Gaussian3 {
    /// Fit to a sample (the paper's estimators: E[x] = Σx/N, C[x, y] = Σxy/N − E[x]E[y]).
    pub fn fit(sample: &[Vector3<f64>]) -> Gaussian3 {
        let n = sample.len().max(1) as f64;
        let mean: Vector3<f64> = sample.iter().sum::<Vector3<f64>>() / n;
        // Centred accumulation: the same estimator as Σxy/N − E[x]E[y], without its cancellation.
        let cov: Matrix3<f64> = sample
            .iter()
            .map(|e| (e - mean) * (e - mean).transpose())
            .sum::<Matrix3<f64>>()
            / n;
        Gaussian3 {
            n: sample.len(),
            mean: mean.into(),
            cov: std::array::from_fn(|i| std::array::from_fn(|j| cov[(i, j)])),
        }
    }

    pub fn mean_vec(&self) -> Vector3<f64> {
        Vector3::from(self.mean)
    }

    pub fn cov_matrix(&self) -> Matrix3<f64> {
        Matrix3::from_fn(|i, j| self.cov[i][j])
    }

    /// Per-axis standard deviations √Σᵢᵢ.
    pub fn std(&self) -> [f64; 3] {
        std::array::from_fn(|i| self.cov[i][i].max(0.0).sqrt())
    }

    /// E[‖e‖] for e ~ N(μ, Σ) by Monte Carlo with `samples` draws (eq. r_walk_mag_est).
    pub fn expected_norm(&self, samples: usize, seed: u64) -> f64 {
        let l = cholesky_psd(&self.cov_matrix());
        let mu = self.mean_vec();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut acc = 0.0;
        for _ in 0..samples {
            let z = Vector3::new(normal(&mut rng), normal(&mut rng), normal(&mut rng));
            acc += (mu + l * z).norm();
        }
        acc / samples.max(1) as f64
    }
}

/// Lower-triangular L with L·Lᵀ = Σ; a positive semi-definite Σ (a zero variance, say) gets a tiny
/// jitter instead of failing.
fn cholesky_psd(cov: &Matrix3<f64>) -> Matrix3<f64> {
    let mut jitter = 0.0;
    loop {
        if let Some(c) = (cov + Matrix3::identity() * jitter).cholesky() {
            return c.l();
        }
        jitter = if jitter == 0.0 { 1e-15 } else { jitter * 10.0 };
        if jitter > 1.0 {
            return Matrix3::zeros();
        }
    }
}

/// A standard normal draw (Box–Muller).
pub fn normal(rng: &mut impl Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_recovers_a_known_gaussian() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let l = Matrix3::new(0.3, 0.0, 0.0, 0.1, 0.2, 0.0, -0.05, 0.05, 0.1);
        let mu = Vector3::new(0.01, -0.02, 0.03);
        let sample: Vec<_> = (0..200_000)
            .map(|_| mu + l * Vector3::new(normal(&mut rng), normal(&mut rng), normal(&mut rng)))
            .collect();
        let g = Gaussian3::fit(&sample);
        let want = l * l.transpose();
        assert!((g.cov_matrix() - want).amax() < 2e-3, "{:?}", g.cov);
        assert!((g.mean_vec() - mu).amax() < 2e-3);
        assert_eq!(g.n, 200_000);
    }

    #[test]
    fn monte_carlo_norm_matches_closed_forms() {
        // Isotropic zero-mean: ‖e‖ is Maxwell distributed, E = 2σ√(2/π).
        let s = 0.05;
        let g = Gaussian3 {
            n: 0,
            mean: [0.0; 3],
            cov: [[s * s, 0.0, 0.0], [0.0, s * s, 0.0], [0.0, 0.0, s * s]],
        };
        let exact = 2.0 * s * (2.0 / std::f64::consts::PI).sqrt();
        assert!((g.expected_norm(400_000, 3) - exact).abs() < 5e-4);
        // One axis only: E = σ√(2/π) (half-normal). A singular Σ must still work.
        let g1 = Gaussian3 {
            cov: [[s * s, 0.0, 0.0], [0.0; 3], [0.0; 3]],
            ..g.clone()
        };
        let exact1 = s * (2.0 / std::f64::consts::PI).sqrt();
        assert!((g1.expected_norm(400_000, 4) - exact1).abs() < 5e-4);
        // Zero covariance: the norm of the mean.
        let g0 = Gaussian3 {
            mean: [0.03, 0.04, 0.0],
            cov: [[0.0; 3]; 3],
            n: 0,
        };
        assert!((g0.expected_norm(10, 5) - 0.05).abs() < 1e-6);
    }
}
