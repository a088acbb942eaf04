//! PPO's losses for one minibatch with their hand-derived gradients (checked against central
//! differences in the learners' tests): the diagonal Gaussian policy's log-probabilities and
//! sampling, advantage normalisation, the clipped surrogate with its entropy bonus, and the value
//! loss. Shared by the MLP and the recurrent learner.

#![allow(clippy::needless_range_loop)] // index loops follow the equations

use crate::init;
use rand_chacha::ChaCha8Rng;

// ---------------------------------------------------------------------------------------------
// Diagonal Gaussian policy: log-probabilities summed over action dimensions.

const HALF_LN_2PI: f32 = 0.918_938_5;

pub(crate) fn log_prob(mean: &[f32], log_std: &[f32], a: &[f32]) -> f32 {
    let mut lp = 0.0;
    for ((m, ls), a) in mean.iter().zip(log_std).zip(a) {
        let var = (ls.exp()) * (ls.exp());
        lp += -((a - m) * (a - m)) / (2.0 * var) - ls - HALF_LN_2PI;
    }
    lp
}

/// Samples `a = μ + σ·ε` for every row of `mean`, writing actions and their log-probabilities.
pub(crate) fn sample_actions(
    mean: &[f32],
    log_std: &[f32],
    rng: &mut ChaCha8Rng,
    actions: &mut [f32],
    logp: &mut [f32],
) {
    let ad = log_std.len();
    for (r, (m, a)) in mean
        .chunks_exact(ad)
        .zip(actions.chunks_exact_mut(ad))
        .enumerate()
    {
        for j in 0..ad {
            a[j] = m[j] + log_std[j].exp() * init::normal(rng);
        }
        logp[r] = log_prob(m, log_std, a);
    }
}

// ---------------------------------------------------------------------------------------------
// Minibatch losses and their gradients (hand-derived; checked against finite differences).

/// A minibatch gathered from the buffer, rows contiguous.
#[derive(Clone, Debug, Default)]
pub struct Minibatch {
    pub len: usize,
    pub obs: Vec<f32>,
    pub actions: Vec<f32>,
    pub logp_old: Vec<f32>,
    /// Combined advantages, normalised per minibatch when the config says so.
    pub advantages: Vec<f32>,
    /// `[len×n_obj]`.
    pub returns: Vec<f32>,
}

#[derive(Clone, Copy, Debug, Default)]
pub struct PgStats {
    pub loss: f64,
    pub entropy: f64,
    pub approx_kl: f64,
    pub clip_fraction: f64,
}

#[derive(Clone, Copy, Debug, Default)]
pub struct MinibatchStats {
    pub pg: PgStats,
    pub value_loss: f64,
}

/// (A − mean)/(std + 1e-8) with the unbiased std, as SB3 (skipped for a single sample).
pub(crate) fn normalize(adv: &mut [f32]) {
    if adv.len() < 2 {
        return;
    }
    let n = adv.len() as f64;
    let mean = adv.iter().map(|&a| a as f64).sum::<f64>() / n;
    let std = (adv.iter().map(|&a| (a as f64 - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    adv.iter_mut()
        .for_each(|a| *a = ((*a as f64 - mean) / (std + 1e-8)) as f32);
}

/// Clipped surrogate `−mean(min(A·r, A·clip(r, 1±ε)))` and entropy bonus. Writes
/// ∂loss/∂mean into `dmean` and adds ∂loss/∂log_std into `dlog_std`.
pub fn policy_loss_grad(
    mean: &[f32],
    log_std: &[f32],
    mb: &Minibatch,
    clip_range: f32,
    ent_coef: f32,
    dmean: &mut [f32],
    dlog_std: &mut [f32],
) -> PgStats {
    let ad = log_std.len();
    let b = mb.len as f32;
    let eps = clip_range;
    let inv_var: Vec<f32> = log_std.iter().map(|l| 1.0 / (l.exp() * l.exp())).collect();
    let mut st = PgStats::default();
    for i in 0..mb.len {
        let (m, a) = (
            &mean[i * ad..(i + 1) * ad],
            &mb.actions[i * ad..(i + 1) * ad],
        );
        let lp = log_prob(m, log_std, a);
        let log_ratio = lp - mb.logp_old[i];
        let ratio = log_ratio.exp();
        let adv = mb.advantages[i];
        let clipped = ratio.clamp(1.0 - eps, 1.0 + eps);
        let (s1, s2) = (adv * ratio, adv * clipped);
        st.loss -= s1.min(s2) as f64;
        st.approx_kl += ((ratio - 1.0) - log_ratio) as f64;
        st.clip_fraction += ((ratio - 1.0).abs() > eps) as u8 as f64;
        // torch.min splits the gradient on ties; clamp passes it only inside [1−ε, 1+ε].
        let inside = (1.0 - eps..=1.0 + eps).contains(&ratio);
        let g = -adv / b;
        let d_ratio = if s1 < s2 {
            g
        } else if s1 > s2 {
            if inside {
                g
            } else {
                0.0
            }
        } else if inside {
            g
        } else {
            0.5 * g
        };
        let d_logp = d_ratio * ratio;
        for j in 0..ad {
            let z = a[j] - m[j];
            dmean[i * ad + j] = d_logp * z * inv_var[j];
            dlog_std[j] += d_logp * (z * z * inv_var[j] - 1.0);
        }
    }
    // Entropy of a diagonal Gaussian: Σ_j (½ + ½ln 2π + log σ_j), the same for every row.
    st.entropy = log_std
        .iter()
        .map(|&l| (0.5 + HALF_LN_2PI + l) as f64)
        .sum();
    for d in dlog_std.iter_mut() {
        *d -= ent_coef;
    }
    let n = mb.len as f64;
    st.loss /= n;
    st.approx_kl /= n;
    st.clip_fraction /= n;
    st
}

/// MSE between values and returns (mean over all entries); writes vf_coef·∂MSE/∂V into `dv`.
pub fn value_loss_grad(values: &[f32], returns: &[f32], vf_coef: f32, dv: &mut [f32]) -> f64 {
    let n = values.len() as f32;
    let mut loss = 0.0f64;
    for ((d, &v), &r) in dv.iter_mut().zip(values).zip(returns) {
        loss += ((v - r) as f64).powi(2);
        *d = vf_coef * 2.0 * (v - r) / n;
    }
    loss / n as f64
}
