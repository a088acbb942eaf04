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
        self.step_scaled(params, grads, 1.0)
    }

    /// [`Adam::step`] on the gradients times `grad_scale` (the clipping coefficient of
    /// [`clip_coefficient`]), fused into the one pass over memory the update needs anyway;
    /// the same f32 products as scaling first, so the same bits.
    pub fn step_scaled(&mut self, params: &mut [&mut [f32]], grads: &[&[f32]], grad_scale: f32) {
        assert_eq!(params.len(), self.m.len());
        assert_eq!(grads.len(), self.m.len());
        let sc = self.begin();
        params
            .par_iter_mut()
            .zip(grads.par_iter())
            .zip(self.m.par_iter_mut().zip(self.v.par_iter_mut()))
            .for_each(|((p, g), (m, v))| sc.update(p, g, grad_scale, m, v));
    }

    /// Counts one step and returns what its group updates share; then [`StepScalars::update`]
    /// every group once, in any order and on any thread (a caller that already has each group's
    /// gradients on its own thread updates them there, where they are in cache).
    pub fn begin(&mut self) -> StepScalars {
        self.t += 1;
        let t = self.t as f64;
        let bc1 = 1.0 - (self.beta1 as f64).powf(t);
        let bc2 = 1.0 - (self.beta2 as f64).powf(t);
        StepScalars {
            b1: self.beta1,
            b2: self.beta2,
            eps: self.eps,
            step_size: (self.lr as f64 / bc1) as f32,
            bc2_sqrt: bc2.sqrt() as f32,
        }
    }
}

/// One Adam step's scalars ([`Adam::begin`]).
#[derive(Clone, Copy, Debug)]
pub struct StepScalars {
    b1: f32,
    b2: f32,
    eps: f32,
    step_size: f32,
    bc2_sqrt: f32,
}

impl StepScalars {
    /// The update of one group: parameters `p`, gradients `g` times `grad_scale`, the group's
    /// moments `m` and `v` (`Adam::m[i]`, `Adam::v[i]`).
    pub fn update(&self, p: &mut [f32], g: &[f32], grad_scale: f32, m: &mut [f32], v: &mut [f32]) {
        let n = p.len();
        assert!(g.len() == n && m.len() == n && v.len() == n);
        update(
            p,
            g,
            grad_scale,
            m,
            v,
            self.b1,
            self.b2,
            self.eps,
            self.step_size,
            self.bc2_sqrt,
        );
    }
}

#[allow(clippy::too_many_arguments)]
fn update(
    p: &mut [f32],
    g: &[f32],
    gs: f32,
    m: &mut [f32],
    v: &mut [f32],
    b1: f32,
    b2: f32,
    eps: f32,
    step_size: f32,
    bc2_sqrt: f32,
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        unsafe { update_avx2(p, g, gs, m, v, b1, b2, eps, step_size, bc2_sqrt) };
        return;
    }
    update_body(p, g, gs, m, v, b1, b2, eps, step_size, bc2_sqrt)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn update_avx2(
    p: &mut [f32],
    g: &[f32],
    gs: f32,
    m: &mut [f32],
    v: &mut [f32],
    b1: f32,
    b2: f32,
    eps: f32,
    step_size: f32,
    bc2_sqrt: f32,
) {
    update_body(p, g, gs, m, v, b1, b2, eps, step_size, bc2_sqrt)
}

/// Element-wise and free of fused operations, so every SIMD width gives the same bits.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn update_body(
    p: &mut [f32],
    g: &[f32],
    gs: f32,
    m: &mut [f32],
    v: &mut [f32],
    b1: f32,
    b2: f32,
    eps: f32,
    step_size: f32,
    bc2_sqrt: f32,
) {
    let n = p.len();
    let (g, m, v) = (&g[..n], &mut m[..n], &mut v[..n]);
    for i in 0..n {
        let g = g[i] * gs;
        m[i] = b1 * m[i] + (1.0 - b1) * g;
        v[i] = b2 * v[i] + (1.0 - b2) * g * g;
        let denom = v[i].sqrt() / bc2_sqrt + eps;
        p[i] -= step_size * (m[i] / denom);
    }
}

/// (global L2 norm, factor) that brings the norm of all gradients together to at most
/// `max_norm`, as `torch.nn.utils.clip_grad_norm_` computes them (factor 1 if already below).
pub fn clip_coefficient(grads: &[&[f32]], max_norm: f32) -> (f32, f32) {
    // Per-group sums in parallel, combined in group order: thread-count independent.
    let sums: Vec<f64> = grads
        .par_iter()
        .map(|g| flight::net::ops::sum_sq(g))
        .collect();
    clip_from_sums(&sums, max_norm)
}

/// [`clip_coefficient`] from each group's sum of squared gradients (`flight::net::ops::sum_sq`),
/// in group order: for callers that summed each group where it was computed.
pub fn clip_from_sums(sums: &[f64], max_norm: f32) -> (f32, f32) {
    let norm = sums.iter().sum::<f64>().sqrt() as f32;
    let coef = max_norm / (norm + 1e-6);
    (norm, coef.min(1.0))
}

/// Scales all gradients in place so their global L2 norm is at most `max_norm`; returns the
/// norm before clipping.
pub fn clip_grad_norm(grads: &mut [&mut [f32]], max_norm: f32) -> f32 {
    let (norm, coef) = clip_coefficient(&grads.iter().map(|g| &**g).collect::<Vec<_>>(), max_norm);
    if coef < 1.0 {
        grads
            .par_iter_mut()
            .for_each(|g| flight::net::ops::scale(g, coef));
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
    fn fused_clipping_equals_clipping_then_stepping() {
        let g0 = vec![3.0f32, -1.5, 0.25];
        let g1 = vec![4.0f32];
        let (mut a, mut b) = (Adam::new(&[3, 1], 0.01), Adam::new(&[3, 1], 0.01));
        let (mut pa, mut qa) = (vec![0.5f32, 0.1, -0.2], vec![1.0f32]);
        let (mut pb, mut qb) = (pa.clone(), qa.clone());
        for _ in 0..3 {
            let (mut c0, mut c1) = (g0.clone(), g1.clone());
            clip_grad_norm(&mut [&mut c0, &mut c1], 0.5);
            a.step(&mut [&mut pa, &mut qa], &[&c0, &c1]);
            let (_, coef) = clip_coefficient(&[&g0, &g1], 0.5);
            b.step_scaled(&mut [&mut pb, &mut qb], &[&g0, &g1], coef);
        }
        assert_eq!((pa, qa), (pb, qb));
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

    #[test]
    fn groups_updated_apart_equal_one_step_of_all() {
        let grads = [
            vec![3.0f32, -1.5, 0.25, 7.0],
            vec![-0.75f32],
            vec![0.1f32; 9],
        ];
        let (mut a, mut b) = (Adam::new(&[4, 1, 9], 0.01), Adam::new(&[4, 1, 9], 0.01));
        let mut pa: Vec<Vec<f32>> = vec![vec![0.5, 0.1, -0.2, 0.0], vec![1.0], vec![-0.3; 9]];
        let mut pb = pa.clone();
        for _ in 0..4 {
            let g: Vec<&[f32]> = grads.iter().map(|g| &g[..]).collect();
            let (_, coef) = clip_coefficient(&g, 0.5);
            let sums: Vec<f64> = g.iter().map(|g| flight::net::ops::sum_sq(g)).collect();
            assert_eq!(clip_from_sums(&sums, 0.5), clip_coefficient(&g, 0.5));
            let mut pa_refs: Vec<&mut [f32]> = pa.iter_mut().map(|p| &mut p[..]).collect();
            a.step_scaled(&mut pa_refs, &g, coef);
            let sc = b.begin();
            for i in [2, 0, 1] {
                sc.update(&mut pb[i], g[i], coef, &mut b.m[i], &mut b.v[i]);
            }
        }
        assert_eq!(a, b);
        assert_eq!(pa, pb);
    }
}
