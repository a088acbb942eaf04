//! Random initialisation and sampling for training: standard normal draws (Box–Muller on the
//! run's ChaCha stream), PyTorch's orthogonal init (SB3's `ortho_init`) and its default LSTM
//! init U(±1/√hidden). Inference never needs these, so they live here, not in the autopilot.

use flight::net::{Lstm, Mlp};
use rand::Rng;

/// One N(0, 1) draw. Uses two uniforms per draw and discards the sine half, so the RNG position
/// alone is the sampler's whole state (checkpoints need nothing else).
pub fn normal<R: Rng>(rng: &mut R) -> f32 {
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]: ln stays finite
    let u2: f64 = rng.random::<f64>();
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

/// Fills the row-major `[rows×cols]` matrix `w` with a (semi-)orthogonal matrix times `gain`,
/// as `torch.nn.init.orthogonal_`: QR of a Gaussian matrix with the signs fixed by R's diagonal
/// (modified Gram–Schmidt gives exactly that positive-diagonal factor).
pub fn orthogonal<R: Rng>(w: &mut [f32], rows: usize, cols: usize, gain: f32, rng: &mut R) {
    assert_eq!(w.len(), rows * cols);
    let g: Vec<f64> = (0..rows * cols).map(|_| normal(rng) as f64).collect();
    // Work on the tall orientation n×k (n ≥ k) and orthonormalise its k columns.
    let (n, k) = if rows >= cols {
        (rows, cols)
    } else {
        (cols, rows)
    };
    let tall = |i: usize, j: usize| {
        if rows >= cols {
            i * cols + j
        } else {
            j * cols + i
        }
    };
    let mut q: Vec<Vec<f64>> = (0..k)
        .map(|j| (0..n).map(|i| g[tall(i, j)]).collect())
        .collect();
    for j in 0..k {
        let (done, rest) = q.split_at_mut(j);
        let col = &mut rest[0];
        for prev in done.iter() {
            let d: f64 = prev.iter().zip(col.iter()).map(|(a, b)| a * b).sum();
            col.iter_mut().zip(prev).for_each(|(c, p)| *c -= d * p);
        }
        let norm = col.iter().map(|v| v * v).sum::<f64>().sqrt();
        col.iter_mut().for_each(|c| *c /= norm);
    }
    for (j, col) in q.iter().enumerate() {
        for (i, v) in col.iter().enumerate() {
            w[tall(i, j)] = (v * gain as f64) as f32;
        }
    }
}

/// SB3 init of an MLP: orthogonal weights with `hidden_gain` on hidden layers and `out_gain` on
/// the last one, zero biases.
pub fn init_mlp<R: Rng>(m: &mut Mlp, hidden_gain: f32, out_gain: f32, rng: &mut R) {
    let n = m.n_layers();
    for l in 0..n {
        let (i, o) = (m.sizes()[l], m.sizes()[l + 1]);
        let (w, b) = m.layer_mut(l);
        orthogonal(
            w,
            o,
            i,
            if l + 1 == n { out_gain } else { hidden_gain },
            rng,
        );
        b.fill(0.0);
    }
}

/// PyTorch's default `nn.LSTM` init: every weight and bias U(−1/√H, 1/√H).
pub fn init_lstm<R: Rng>(l: &mut Lstm, rng: &mut R) {
    let k = 1.0 / (l.hidden_dim() as f32).sqrt();
    for p in l.params_mut() {
        *p = rng.random_range(-k..k);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn orthogonal_rows_or_columns_are_orthonormal() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for &(r, c) in &[(64usize, 15usize), (4, 64), (8, 8)] {
            let mut w = vec![0.0; r * c];
            orthogonal(&mut w, r, c, 2.0, &mut rng);
            // W·Wᵀ = gain²·I if r ≤ c, WᵀW = gain²·I otherwise.
            let (outer, inner) = if r <= c { (r, c) } else { (c, r) };
            let at = |a: usize, p: usize| if r <= c { w[a * c + p] } else { w[p * c + a] };
            for a in 0..outer {
                for b in 0..outer {
                    let d: f32 = (0..inner).map(|p| at(a, p) * at(b, p)).sum();
                    let e = if a == b { 4.0 } else { 0.0 };
                    assert!((d - e).abs() < 1e-4, "{r}x{c} ({a},{b}) = {d}");
                }
            }
        }
    }

    #[test]
    fn normal_has_unit_moments() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let xs: Vec<f64> = (0..100_000).map(|_| normal(&mut rng) as f64).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        assert!(
            mean.abs() < 0.02 && (var - 1.0).abs() < 0.02,
            "{mean} {var}"
        );
    }
}
