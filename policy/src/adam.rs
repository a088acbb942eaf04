//! Adam as PyTorch implements it (the optimiser SB3 builds, with eps = 1e-5), over groups of
//! parameters, plus the global-norm gradient clipping PPO applies first. Bias corrections are
//! computed in f64 like PyTorch's Python-side scalars; the element updates are f32.

use rayon::prelude::*;

#[derive(Clone, Debug, PartialEq)]
pub struct Adam {
    pub lr: f32,
    pub beta1: f32,
    pub beta2: f32,
    pub eps: f32,
    /// Steps taken (PyTorch's `state["step"]`).
    pub t: u64,
    /// First and second moments, one vector per parameter group.
    pub m: Vec<Vec<f32>>,
    pub v: Vec<Vec<f32>>,
}

impl Adam {
    /// SB3's Adam: betas (0.9, 0.999), eps 1e-5, no weight decay.
    pub fn new(group_sizes: &[usize], lr: f32) -> Self {
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-5,
            t: 0,
            m: group_sizes.iter().map(|&n| vec![0.0; n]).collect(),
            v: group_sizes.iter().map(|&n| vec![0.0; n]).collect(),
        }
    }

    /// One update of every group; `params[g]` and `grads[g]` match `group_sizes[g]`.
    /// Groups are updated in parallel: the update is element-wise, so the result does not
    /// depend on the thread count.
    pub fn step(&mut self, params: &mut [&mut [f32]], grads: &[&[f32]]) {
        assert_eq!(params.len(), self.m.len());
        assert_eq!(grads.len(), self.m.len());
        self.t += 1;
        let t = self.t as f64;
        let bc1 = 1.0 - (self.beta1 as f64).powf(t);
        let bc2 = 1.0 - (self.beta2 as f64).powf(t);
        let step_size = (self.lr as f64 / bc1) as f32;
        let bc2_sqrt = bc2.sqrt() as f32;
        let (b1, b2, eps) = (self.beta1, self.beta2, self.eps);
        params
            .par_iter_mut()
            .zip(grads.par_iter())
            .zip(self.m.par_iter_mut().zip(self.v.par_iter_mut()))
            .for_each(|((p, g), (m, v))| {
                assert_eq!(p.len(), g.len());
                for (((p, &g), m), v) in p
                    .iter_mut()
                    .zip(g.iter())
                    .zip(m.iter_mut())
                    .zip(v.iter_mut())
                {
                    *m = b1 * *m + (1.0 - b1) * g;
                    *v = b2 * *v + (1.0 - b2) * g * g;
                    let denom = v.sqrt() / bc2_sqrt + eps;
                    *p -= step_size * (*m / denom);
                }
            });
    }
}

/// Scales all gradients together so their global L2 norm is at most `max_norm`
/// (`torch.nn.utils.clip_grad_norm_`); returns the norm before clipping.
pub fn clip_grad_norm(grads: &mut [&mut [f32]], max_norm: f32) -> f32 {
    let sq: f64 = grads
        .iter()
        .map(|g| g.iter().map(|&x| x as f64 * x as f64).sum::<f64>())
        .sum();
    let norm = sq.sqrt() as f32;
    let coef = max_norm / (norm + 1e-6);
    if coef < 1.0 {
        grads
            .iter_mut()
            .for_each(|g| g.iter_mut().for_each(|x| *x *= coef));
    }
    norm
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_steps_match_pytorch_formula() {
        // With bias correction the first step moves each parameter by lr·g/(|g| + eps·…) ≈ lr·sign(g).
        let mut a = Adam::new(&[3], 0.1);
        let mut p = vec![1.0f32, -2.0, 0.5];
        let g = [0.5f32, -4.0, 0.0];
        a.step(&mut [&mut p], &[&g]);
        assert!((p[0] - 0.9).abs() < 1e-4 && (p[1] + 1.9).abs() < 1e-4 && p[2] == 0.5);
        // Reference for a second step computed by hand from the PyTorch update rule.
        a.step(&mut [&mut p], &[&g]);
        let (m, v): (f64, f64) = (0.9 * 0.05 + 0.05, 0.999 * 0.00025 + 0.00025);
        let expect = 0.9 - 0.1 / (1.0 - 0.81) * m / (v.sqrt() / (1.0f64 - 0.998001).sqrt() + 1e-5);
        assert!((p[0] as f64 - expect).abs() < 1e-5, "{} vs {expect}", p[0]);
    }

    #[test]
    fn clipping_is_global() {
        let mut a = vec![3.0f32];
        let mut b = vec![4.0f32, 0.0];
        let n = clip_grad_norm(&mut [&mut a, &mut b], 1.0);
        assert!((n - 5.0).abs() < 1e-6);
        assert!((a[0] - 0.6).abs() < 1e-5 && (b[0] - 0.8).abs() < 1e-5);
        let mut c = vec![0.1f32];
        clip_grad_norm(&mut [&mut c], 1.0);
        assert_eq!(c[0], 0.1);
    }
}
