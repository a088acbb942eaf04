//! The tanh multilayer perceptron: `Linear → tanh → … → Linear` (no activation after the last
//! layer), PyTorch `[out, in]` weights, one flat parameter vector (weights then bias, layer by
//! layer) so an optimiser sees a single slice and training and inference share one layout.
//! Forward keeps every layer's activations in a caller-owned [`MlpWork`] so backward can reuse
//! them; backward accumulates into a gradient slice of the same layout.

use super::ops;

#[derive(Clone, Debug, PartialEq)]
pub struct Mlp {
    sizes: Vec<usize>,
    params: Vec<f32>,
    /// (weight offset, bias offset) of each layer in `params`.
    offsets: Vec<(usize, usize)>,
}

/// Activations and back-propagation scratch for one batch size; grows once, then reused.
#[derive(Clone, Debug, Default)]
pub struct MlpWork {
    batch: usize,
    /// Output of each layer (after tanh for hidden layers, raw for the last one).
    acts: Vec<Vec<f32>>,
    delta: Vec<f32>,
    delta_prev: Vec<f32>,
}

impl Mlp {
    /// Zero-initialised network with layer widths `sizes` = [in, hidden…, out]. At least one layer.
    pub fn new(sizes: &[usize]) -> Self {
        assert!(
            sizes.len() >= 2,
            "an MLP needs an input and an output width"
        );
        let mut offsets = Vec::with_capacity(sizes.len() - 1);
        let mut n = 0;
        for w in sizes.windows(2) {
            offsets.push((n, n + w[0] * w[1]));
            n += w[0] * w[1] + w[1];
        }
        Mlp {
            sizes: sizes.to_vec(),
            params: vec![0.0; n],
            offsets,
        }
    }

    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }
    pub fn in_dim(&self) -> usize {
        self.sizes[0]
    }
    pub fn out_dim(&self) -> usize {
        *self.sizes.last().unwrap()
    }
    pub fn n_layers(&self) -> usize {
        self.offsets.len()
    }
    pub fn n_params(&self) -> usize {
        self.params.len()
    }
    pub fn params(&self) -> &[f32] {
        &self.params
    }
    pub fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }

    /// Weight `[out×in]` and bias `[out]` of layer `l`.
    pub fn layer(&self, l: usize) -> (&[f32], &[f32]) {
        let (w, b) = self.offsets[l];
        let out = self.sizes[l + 1];
        (&self.params[w..b], &self.params[b..b + out])
    }

    pub fn layer_mut(&mut self, l: usize) -> (&mut [f32], &mut [f32]) {
        let (w, b) = self.offsets[l];
        let out = self.sizes[l + 1];
        let (head, tail) = self.params.split_at_mut(b);
        (&mut head[w..], &mut tail[..out])
    }

    /// (name suffix, shape, range in `params`) of every tensor, e.g. ("0.weight", [64, 15], 0..960).
    pub fn tensor_layout(&self) -> Vec<(String, Vec<usize>, std::ops::Range<usize>)> {
        let mut v = Vec::new();
        for (l, &(w, b)) in self.offsets.iter().enumerate() {
            let (i, o) = (self.sizes[l], self.sizes[l + 1]);
            v.push((format!("{l}.weight"), vec![o, i], w..b));
            v.push((format!("{l}.bias"), vec![o], b..b + o));
        }
        v
    }

    /// Forward pass of `batch` rows of `x` (`[batch×in]`); returns the `[batch×out]` output,
    /// which stays valid in `ws` for [`Mlp::backward`].
    pub fn forward<'w>(&self, x: &[f32], batch: usize, ws: &'w mut MlpWork) -> &'w [f32] {
        ws.prepare(&self.sizes, batch);
        let last = self.n_layers() - 1;
        for l in 0..=last {
            let (i, o) = (self.sizes[l], self.sizes[l + 1]);
            let (w, b) = self.layer(l);
            let (before, after) = ws.acts.split_at_mut(l);
            let input: &[f32] = if l == 0 { x } else { &before[l - 1] };
            let out = &mut after[0][..batch * o];
            for row in out.chunks_exact_mut(o) {
                row.copy_from_slice(b);
            }
            ops::matmul_abt(input, w, out, batch, i, o, true);
            if l < last {
                ops::tanh_slice(out);
            }
        }
        &ws.acts[last][..batch * self.out_dim()]
    }

    /// Back-propagates `dout = ∂L/∂output` (`[batch×out]`) through the activations of the last
    /// [`Mlp::forward`] on the same `x`; adds ∂L/∂params into `grad` and, if given, writes ∂L/∂x.
    pub fn backward(
        &self,
        x: &[f32],
        ws: &mut MlpWork,
        dout: &[f32],
        grad: &mut [f32],
        dx: Option<&mut [f32]>,
    ) {
        let batch = ws.batch;
        let last = self.n_layers() - 1;
        let MlpWork {
            acts,
            delta,
            delta_prev,
            ..
        } = ws;
        delta[..batch * self.out_dim()].copy_from_slice(&dout[..batch * self.out_dim()]);
        let mut dx = dx;
        for l in (0..=last).rev() {
            let (i, o) = (self.sizes[l], self.sizes[l + 1]);
            let input: &[f32] = if l == 0 { x } else { &acts[l - 1] };
            let (wo, bo) = self.offsets[l];
            let d = &delta[..batch * o];
            ops::matmul_atb(d, input, &mut grad[wo..bo], o, batch, i, true);
            ops::add_col_sums(d, &mut grad[bo..bo + o], batch, o);
            if l == 0 && dx.is_none() {
                break;
            }
            let (w, _) = self.layer(l);
            let target: &mut [f32] = if l == 0 {
                dx.as_deref_mut().unwrap()
            } else {
                &mut delta_prev[..batch * i]
            };
            ops::matmul_ab(d, w, target, batch, o, i, false);
            if l > 0 {
                // through tanh: d/dz tanh(z) = 1 − tanh²
                for (dv, a) in delta_prev[..batch * i]
                    .iter_mut()
                    .zip(&acts[l - 1][..batch * i])
                {
                    *dv *= 1.0 - a * a;
                }
                std::mem::swap(delta, delta_prev);
            }
        }
    }
}

impl MlpWork {
    fn prepare(&mut self, sizes: &[usize], batch: usize) {
        self.batch = batch;
        let widest = sizes.iter().copied().max().unwrap_or(0) * batch;
        self.acts.resize_with(sizes.len() - 1, Vec::new);
        for (a, &o) in self.acts.iter_mut().zip(&sizes[1..]) {
            if a.len() < batch * o {
                a.resize(batch * o, 0.0);
            }
        }
        if self.delta.len() < widest {
            self.delta.resize(widest, 0.0);
            self.delta_prev.resize(widest, 0.0);
        }
    }

    /// Output of hidden layer `l` of the last forward pass (tests, diagnostics).
    pub fn activation(&self, l: usize) -> &[f32] {
        &self.acts[l]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn filled(sizes: &[usize], seed: u32) -> Mlp {
        let mut m = Mlp::new(sizes);
        let mut s = seed;
        for p in m.params_mut() {
            s = s.wrapping_mul(1664525).wrapping_add(1013904223);
            *p = ((s >> 8) as f32 / (1u32 << 24) as f32 - 0.5) * 0.8;
        }
        m
    }

    /// L = Σ c ⊙ output, with fixed random c: checks every parameter and input gradient.
    fn loss(m: &Mlp, x: &[f32], batch: usize, c: &[f32]) -> f64 {
        let mut ws = MlpWork::default();
        m.forward(x, batch, &mut ws)
            .iter()
            .zip(c)
            .map(|(a, b)| *a as f64 * *b as f64)
            .sum()
    }

    #[test]
    fn gradients_match_central_differences() {
        for &(sizes, batch) in &[
            (&[5usize, 7, 6, 3][..], 4usize),
            (&[3, 4][..], 1),
            (&[4, 9, 2][..], 11),
        ] {
            let mut m = filled(sizes, 7);
            let x: Vec<f32> = (0..batch * sizes[0])
                .map(|i| ((i * 37 % 11) as f32 / 5.0) - 1.0)
                .collect();
            let c: Vec<f32> = (0..batch * m.out_dim())
                .map(|i| ((i * 13 % 7) as f32 / 3.0) - 1.0)
                .collect();
            let mut ws = MlpWork::default();
            m.forward(&x, batch, &mut ws);
            let mut g = vec![0.0; m.n_params()];
            let mut dx = vec![0.0; x.len()];
            m.backward(&x, &mut ws, &c, &mut g, Some(&mut dx));
            let h = 1e-2f32;
            for k in 0..m.n_params() {
                let p0 = m.params[k];
                m.params[k] = p0 + h;
                let lp = loss(&m, &x, batch, &c);
                m.params[k] = p0 - h;
                let lm = loss(&m, &x, batch, &c);
                m.params[k] = p0;
                let fd = (lp - lm) / (2.0 * h as f64);
                assert!(
                    (fd - g[k] as f64).abs() < 2e-3 + 1e-2 * fd.abs(),
                    "param {k}: fd {fd} vs {}",
                    g[k]
                );
            }
            for k in 0..x.len() {
                let mut xp = x.clone();
                xp[k] += h;
                let lp = loss(&m, &xp, batch, &c);
                xp[k] -= 2.0 * h;
                let lm = loss(&m, &xp, batch, &c);
                let fd = (lp - lm) / (2.0 * h as f64);
                assert!(
                    (fd - dx[k] as f64).abs() < 2e-3 + 1e-2 * fd.abs(),
                    "input {k}: fd {fd} vs {}",
                    dx[k]
                );
            }
        }
    }

    #[test]
    fn batched_forward_equals_row_by_row() {
        let m = filled(&[6, 16, 16, 2], 3);
        let batch = 20;
        let x: Vec<f32> = (0..batch * 6).map(|i| (i as f32 * 0.37).sin()).collect();
        let mut ws = MlpWork::default();
        let all = m.forward(&x, batch, &mut ws).to_vec();
        for r in 0..batch {
            let one = m.forward(&x[r * 6..(r + 1) * 6], 1, &mut ws).to_vec();
            for (a, b) in one.iter().zip(&all[r * 2..(r + 1) * 2]) {
                assert!((a - b).abs() < 1e-5);
            }
        }
    }
}
