//! One-layer LSTM with PyTorch's parameterisation and gate order (i, f, g, o):
//! `weight_ih [4H×in]`, `weight_hh [4H×H]`, `bias_ih [4H]`, `bias_hh [4H]`, stored in that order
//! in one flat vector. Two uses: [`Lstm::step`] advances a batch of independent states by one time
//! step (flight and rollouts); [`Lstm::forward_seq`] / [`Lstm::backward_seq`] run a batch of
//! sequences in PyTorch's packed layout (padding costs nothing) and back-propagate through
//! time, with episode-start masks that zero the state entering a step (and stop the gradient
//! there).

use super::ops::{self, sigmoid};

#[derive(Clone, Debug, PartialEq)]
pub struct Lstm {
    input: usize,
    hidden: usize,
    params: Vec<f32>,
}

/// Scratch for [`Lstm::step`].
#[derive(Clone, Debug, Default)]
pub struct LstmStepWork {
    gates: Vec<f32>,
}

/// Everything [`Lstm::forward_seq`] keeps for [`Lstm::backward_seq`]; grows once, then reused.
#[derive(Clone, Debug, Default)]
pub struct LstmSeqWork {
    /// Rows (sequence steps) and sequences of the last forward pass.
    rows: usize,
    n: usize,
    /// First row of each step, and the total at the end.
    offsets: Vec<usize>,
    /// Gate activations i, f, g, o per row: `[R×4H]`.
    gates: Vec<f32>,
    /// State entering each row after masking: `[R×H]`.
    h_prev: Vec<f32>,
    c_prev: Vec<f32>,
    /// tanh(c_t): `[R×H]`.
    tanh_c: Vec<f32>,
    /// Outputs h_t: `[R×H]`.
    hs: Vec<f32>,
    dgates: Vec<f32>,
    /// The recurrent weights laid out for the per-step products, forward and back.
    w_hh: ops::Prepared,
    dh: Vec<f32>,
    dc: Vec<f32>,
    h: Vec<f32>,
    c: Vec<f32>,
}

fn grow(v: &mut Vec<f32>, n: usize) {
    if v.len() < n {
        v.resize(n, 0.0);
    }
}

impl Lstm {
    /// Zero-initialised LSTM (`input` → `hidden`).
    pub fn new(input: usize, hidden: usize) -> Self {
        Lstm {
            input,
            hidden,
            params: vec![0.0; 4 * hidden * (input + hidden + 2)],
        }
    }
    pub fn input_dim(&self) -> usize {
        self.input
    }
    pub fn hidden_dim(&self) -> usize {
        self.hidden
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

    fn offsets(&self) -> [usize; 4] {
        let g = 4 * self.hidden;
        let ih = 0;
        let hh = ih + g * self.input;
        let bih = hh + g * self.hidden;
        [ih, hh, bih, bih + g]
    }

    /// Where `weight_hh` (the recurrent matrix) sits in [`Lstm::params`].
    pub fn recurrent_range(&self) -> std::ops::Range<usize> {
        let [_, hh, bih, _] = self.offsets();
        hh..bih
    }

    /// (name, shape, range) of the four tensors, named as in PyTorch's `nn.LSTM` (layer 0).
    pub fn tensor_layout(&self) -> Vec<(String, Vec<usize>, std::ops::Range<usize>)> {
        let g = 4 * self.hidden;
        let [ih, hh, bih, bhh] = self.offsets();
        vec![
            ("weight_ih".into(), vec![g, self.input], ih..hh),
            ("weight_hh".into(), vec![g, self.hidden], hh..bih),
            ("bias_ih".into(), vec![g], bih..bhh),
            ("bias_hh".into(), vec![g], bhh..bhh + g),
        ]
    }

    /// Pre-activations of one step for `n` rows: `gates = x·W_ihᵀ + h·W_hhᵀ + b_ih + b_hh`.
    fn preact(&self, x: &[f32], h: &[f32], n: usize, gates: &mut [f32]) {
        let g = 4 * self.hidden;
        let [ih, hh, bih, bhh] = self.offsets();
        for row in gates[..n * g].chunks_exact_mut(g) {
            for ((o, a), b) in row
                .iter_mut()
                .zip(&self.params[bih..bhh])
                .zip(&self.params[bhh..bhh + g])
            {
                *o = a + b;
            }
        }
        ops::matmul_abt(x, &self.params[ih..hh], gates, n, self.input, g, true);
        ops::matmul_abt(h, &self.params[hh..bih], gates, n, self.hidden, g, true);
    }

    /// Applies the gate nonlinearities in place and the cell update: `c` (in c_{t−1}, out c_t),
    /// `h` (out h_t) and, if given, tanh(c_t). Written as separate passes over contiguous
    /// slices so each one vectorises.
    fn cell(
        hidden: usize,
        gates: &mut [f32],
        c: &mut [f32],
        h: &mut [f32],
        mut tanh_c: Option<&mut [f32]>,
        n: usize,
    ) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 (checked just above).
            unsafe { Self::cell_avx2(hidden, gates, c, h, tanh_c.as_deref_mut(), n) };
            return;
        }
        Self::cell_body(hidden, gates, c, h, tanh_c, n)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn cell_avx2(
        hidden: usize,
        gates: &mut [f32],
        c: &mut [f32],
        h: &mut [f32],
        tanh_c: Option<&mut [f32]>,
        n: usize,
    ) {
        Self::cell_body(hidden, gates, c, h, tanh_c, n)
    }

    #[inline(always)]
    fn cell_body(
        hidden: usize,
        gates: &mut [f32],
        c: &mut [f32],
        h: &mut [f32],
        mut tanh_c: Option<&mut [f32]>,
        n: usize,
    ) {
        let g = 4 * hidden;
        for r in 0..n {
            let gr = &mut gates[r * g..(r + 1) * g];
            let (ifg, go) = gr.split_at_mut(3 * hidden);
            let (if_, gg) = ifg.split_at_mut(2 * hidden);
            if_.iter_mut().for_each(|v| *v = sigmoid(*v));
            gg.iter_mut().for_each(|v| *v = ops::tanh(*v));
            go.iter_mut().for_each(|v| *v = sigmoid(*v));
            let (gi, gf) = if_.split_at(hidden);
            let cr = &mut c[r * hidden..(r + 1) * hidden];
            for j in 0..hidden {
                cr[j] = gf[j] * cr[j] + gi[j] * gg[j];
            }
            let hr = &mut h[r * hidden..(r + 1) * hidden];
            for j in 0..hidden {
                hr[j] = ops::tanh(cr[j]);
            }
            if let Some(t) = tanh_c.as_deref_mut() {
                t[r * hidden..(r + 1) * hidden].copy_from_slice(hr);
            }
            for j in 0..hidden {
                hr[j] *= go[j];
            }
        }
    }

    /// One time step for `n` independent rows: `x [n×in]`, state `h`, `c` `[n×H]` updated in place.
    pub fn step(&self, x: &[f32], n: usize, h: &mut [f32], c: &mut [f32], ws: &mut LstmStepWork) {
        grow(&mut ws.gates, n * 4 * self.hidden);
        self.preact(x, h, n, &mut ws.gates);
        Self::cell(self.hidden, &mut ws.gates, c, h, None, n);
    }

    /// Runs a batch of sequences in PyTorch's packed layout: `batch_sizes[t]` sequences are
    /// still running at step t (non-increasing: sequences sorted longest first), and step t's
    /// rows follow step t−1's, so `xs` is `[R×in]` with R = Σ batch_sizes and row
    /// `off(t) + s` holds sequence s at step t. Padded equal-length sequences are the case
    /// `batch_sizes = [N; T]` (time-major `[T×N×in]`). `h0`, `c0` are `[N×H]` with
    /// N = `batch_sizes[0]`; `starts[r]` zeroes the state entering row r. Returns the outputs
    /// h `[R×H]`, kept in `ws` for [`Lstm::backward_seq`].
    pub fn forward_seq<'w>(
        &self,
        xs: &[f32],
        batch_sizes: &[usize],
        h0: &[f32],
        c0: &[f32],
        starts: &[bool],
        ws: &'w mut LstmSeqWork,
    ) -> &'w [f32] {
        let hd = self.hidden;
        let g = 4 * hd;
        let n = batch_sizes.first().copied().unwrap_or(0);
        debug_assert!(
            batch_sizes.windows(2).all(|w| w[1] <= w[0]),
            "batch sizes must not grow"
        );
        ws.offsets.clear();
        ws.offsets.push(0);
        for &b in batch_sizes {
            let last = *ws.offsets.last().unwrap();
            ws.offsets.push(last + b.min(n));
        }
        let rows = *ws.offsets.last().unwrap();
        ws.rows = rows;
        ws.n = n;
        for (v, len) in [
            (&mut ws.gates, rows * g),
            (&mut ws.h_prev, rows * hd),
            (&mut ws.c_prev, rows * hd),
            (&mut ws.tanh_c, rows * hd),
            (&mut ws.hs, rows * hd),
            (&mut ws.dgates, rows * g),
            (&mut ws.h, n * hd),
            (&mut ws.c, n * hd),
            (&mut ws.dh, n * hd),
            (&mut ws.dc, n * hd),
        ] {
            grow(v, len);
        }
        ws.h[..n * hd].copy_from_slice(&h0[..n * hd]);
        ws.c[..n * hd].copy_from_slice(&c0[..n * hd]);
        // The input projection of all steps at once is one well-shaped sgemm.
        let [ih, hh, bih, bhh] = self.offsets();
        let gates = &mut ws.gates[..rows * g];
        for row in gates.chunks_exact_mut(g) {
            for ((o, a), b) in row
                .iter_mut()
                .zip(&self.params[bih..bhh])
                .zip(&self.params[bhh..bhh + g])
            {
                *o = a + b;
            }
        }
        ops::matmul_abt(xs, &self.params[ih..hh], gates, rows, self.input, g, true);
        let w_hh = &self.params[hh..bih];
        ws.w_hh.prepare(w_hh, g, hd);
        for t in 0..batch_sizes.len() {
            let (r0, r1) = (ws.offsets[t], ws.offsets[t + 1]);
            let a = r1 - r0;
            for s in 0..a {
                if starts[r0 + s] {
                    ws.h[s * hd..(s + 1) * hd].fill(0.0);
                    ws.c[s * hd..(s + 1) * hd].fill(0.0);
                }
            }
            let sl = r0 * hd..r1 * hd;
            ws.h_prev[sl.clone()].copy_from_slice(&ws.h[..a * hd]);
            ws.c_prev[sl.clone()].copy_from_slice(&ws.c[..a * hd]);
            let gt = &mut ws.gates[r0 * g..r1 * g];
            let h = &ws.h_prev[sl.clone()];
            // Every other step from the last rows back: each pass starts where the last ended.
            ops::matmul_abt_prepared(h, w_hh, &ws.w_hh, gt, a, hd, g, true, t % 2 == 1);
            Self::cell(
                hd,
                gt,
                &mut ws.c[..a * hd],
                &mut ws.h[..a * hd],
                Some(&mut ws.tanh_c[sl.clone()]),
                a,
            );
            ws.hs[sl].copy_from_slice(&ws.h[..a * hd]);
        }
        &ws.hs[..rows * hd]
    }

    /// Back-propagation through time for the last [`Lstm::forward_seq`] on the same `xs` and
    /// the same parameters (it reuses the recurrent weights that pass laid out): `dhs [R×H]`
    /// is ∂L/∂h per row. Adds ∂L/∂params into `grad`. The gradient into the initial states is
    /// dropped (they are stored rollout states).
    pub fn backward_seq(
        &self,
        xs: &[f32],
        starts: &[bool],
        ws: &mut LstmSeqWork,
        dhs: &[f32],
        grad: &mut [f32],
    ) {
        let hd = self.hidden;
        let g = 4 * hd;
        let (rows, n) = (ws.rows, ws.n);
        let [ih, hh, bih, bhh] = self.offsets();
        let w_hh = &self.params[hh..bih];
        let LstmSeqWork {
            gates,
            h_prev,
            c_prev,
            tanh_c,
            dgates,
            dh,
            dc,
            offsets,
            w_hh: prepared,
            ..
        } = ws;
        // Rows that join as t decreases (shorter sequences) start from zero: they were never
        // written at later steps.
        dh[..n * hd].fill(0.0);
        dc[..n * hd].fill(0.0);
        for t in (0..offsets.len() - 1).rev() {
            let (r0, r1) = (offsets[t], offsets[t + 1]);
            let a = r1 - r0;
            for s in 0..a {
                let row = r0 + s;
                let gr = &gates[row * g..(row + 1) * g];
                let dgr = &mut dgates[row * g..(row + 1) * g];
                for j in 0..hd {
                    let (i, f, gv, o) = (gr[j], gr[hd + j], gr[2 * hd + j], gr[3 * hd + j]);
                    let k = row * hd + j;
                    let dht = dhs[k] + dh[s * hd + j];
                    let tc = tanh_c[k];
                    let dct = dc[s * hd + j] + dht * o * (1.0 - tc * tc);
                    dgr[j] = dct * gv * i * (1.0 - i);
                    dgr[hd + j] = dct * c_prev[k] * f * (1.0 - f);
                    dgr[2 * hd + j] = dct * i * (1.0 - gv * gv);
                    dgr[3 * hd + j] = dht * tc * o * (1.0 - o);
                    dc[s * hd + j] = dct * f;
                }
            }
            if t == 0 {
                // What would flow on into the initial states, which are dropped.
                break;
            }
            ops::matmul_ab_prepared(
                &dgates[r0 * g..r1 * g],
                w_hh,
                prepared,
                &mut dh[..a * hd],
                a,
                g,
                hd,
                false,
            );
            for s in 0..a {
                if starts[r0 + s] {
                    dh[s * hd..(s + 1) * hd].fill(0.0);
                    dc[s * hd..(s + 1) * hd].fill(0.0);
                }
            }
        }
        let dg = &dgates[..rows * g];
        ops::matmul_atb(dg, xs, &mut grad[ih..hh], g, rows, self.input, true);
        ops::matmul_atb(
            dg,
            &h_prev[..rows * hd],
            &mut grad[hh..bih],
            g,
            rows,
            hd,
            true,
        );
        ops::add_col_sums(dg, &mut grad[bih..bhh], rows, g);
        ops::add_col_sums(dg, &mut grad[bhh..bhh + g], rows, g);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn filled(input: usize, hidden: usize) -> Lstm {
        let mut l = Lstm::new(input, hidden);
        let mut s = 12345u32;
        for p in l.params_mut() {
            s = s.wrapping_mul(1664525).wrapping_add(1013904223);
            *p = ((s >> 8) as f32 / (1u32 << 24) as f32 - 0.5) * 1.2;
        }
        l
    }

    /// A packed batch; `case` makes equal-length (padded) sequences.
    struct Case {
        xs: Vec<f32>,
        h0: Vec<f32>,
        c0: Vec<f32>,
        starts: Vec<bool>,
        coef: Vec<f32>,
        t: usize,
        n: usize,
        batch_sizes: Vec<usize>,
    }

    fn case(l: &Lstm, t: usize, n: usize) -> Case {
        let hd = l.hidden_dim();
        let f = |len: usize, k: f32| (0..len).map(|i| (i as f32 * k).sin()).collect::<Vec<_>>();
        let mut starts = vec![false; t * n];
        starts[2 * n] = true; // a mid-sequence episode start in sequence 0
        if n > 1 {
            starts[1] = true; // and one at step 0 of sequence 1
        }
        Case {
            xs: f(t * n * l.input_dim(), 0.71),
            h0: f(n * hd, 1.3),
            c0: f(n * hd, 0.9),
            starts,
            coef: f(t * n * hd, 2.1),
            t,
            n,
            batch_sizes: vec![n; t],
        }
    }

    fn run(l: &Lstm, c: &Case) -> (Vec<f32>, Vec<f32>) {
        let mut ws = LstmSeqWork::default();
        let hs = l
            .forward_seq(&c.xs, &c.batch_sizes, &c.h0, &c.c0, &c.starts, &mut ws)
            .to_vec();
        let mut g = vec![0.0; l.n_params()];
        l.backward_seq(&c.xs, &c.starts, &mut ws, &c.coef, &mut g);
        (hs, g)
    }

    fn loss(l: &Lstm, c: &Case) -> f64 {
        let (hs, _) = run(l, c);
        hs.iter()
            .zip(&c.coef)
            .map(|(a, b)| *a as f64 * *b as f64)
            .sum()
    }

    /// Sequence 1 of a 2-sequence padded case cut to 3 steps, in packed layout.
    fn packed(l: &Lstm, c: &Case) -> Case {
        let (od, hd) = (l.input_dim(), l.hidden_dim());
        let mut p = Case {
            xs: vec![],
            starts: vec![],
            coef: vec![],
            batch_sizes: vec![2, 2, 2, 1, 1],
            h0: c.h0.clone(),
            c0: c.c0.clone(),
            ..*c
        };
        for t in 0..c.t {
            for s in 0..p.batch_sizes[t] {
                let r = t * c.n + s;
                p.xs.extend_from_slice(&c.xs[r * od..(r + 1) * od]);
                p.coef.extend_from_slice(&c.coef[r * hd..(r + 1) * hd]);
                p.starts.push(c.starts[r]);
            }
        }
        p
    }

    #[test]
    fn bptt_gradients_match_central_differences() {
        let mut l = filled(3, 5);
        let padded = case(&l, 5, 2);
        for c in [packed(&l, &padded), padded] {
            let (_, g) = run(&l, &c);
            let h = 1e-2f32;
            for k in 0..l.n_params() {
                let p0 = l.params[k];
                l.params[k] = p0 + h;
                let lp = loss(&l, &c);
                l.params[k] = p0 - h;
                let lm = loss(&l, &c);
                l.params[k] = p0;
                let fd = (lp - lm) / (2.0 * h as f64);
                assert!(
                    (fd - g[k] as f64).abs() < 3e-3 + 1e-2 * fd.abs(),
                    "param {k}: fd {fd} vs {}",
                    g[k]
                );
            }
        }
    }

    #[test]
    fn packed_sequences_match_padded_ones() {
        let l = filled(3, 5);
        let hd = 5;
        let mut c = case(&l, 5, 2);
        // Padding for sequence 1 after step 3: zero inputs and output gradients, no starts.
        for t in 3..5 {
            c.xs[(t * 2 + 1) * 3..(t * 2 + 2) * 3].fill(0.0);
            c.coef[(t * 2 + 1) * hd..(t * 2 + 2) * hd].fill(0.0);
            c.starts[t * 2 + 1] = false;
        }
        let p = packed(&l, &c);
        let (hp, gp) = run(&l, &c);
        let (hk, gk) = run(&l, &p);
        let mut r = 0;
        for t in 0..5 {
            for s in 0..p.batch_sizes[t] {
                let q = t * 2 + s;
                assert_eq!(
                    hp[q * hd..(q + 1) * hd],
                    hk[r * hd..(r + 1) * hd],
                    "step {t} seq {s}"
                );
                r += 1;
            }
        }
        for (a, b) in gp.iter().zip(&gk) {
            assert!((a - b).abs() < 1e-6, "{a} vs {b}");
        }
    }

    #[test]
    fn sequence_forward_equals_stepping() {
        let l = filled(4, 6);
        let c = case(&l, 6, 3);
        let mut ws = LstmSeqWork::default();
        let hs = l
            .forward_seq(&c.xs, &c.batch_sizes, &c.h0, &c.c0, &c.starts, &mut ws)
            .to_vec();
        let (mut h, mut cc) = (c.h0.clone(), c.c0.clone());
        let mut sw = LstmStepWork::default();
        for t in 0..c.t {
            for s in 0..c.n {
                if c.starts[t * c.n + s] {
                    h[s * 6..(s + 1) * 6].fill(0.0);
                    cc[s * 6..(s + 1) * 6].fill(0.0);
                }
            }
            l.step(
                &c.xs[t * c.n * 4..(t + 1) * c.n * 4],
                c.n,
                &mut h,
                &mut cc,
                &mut sw,
            );
            for (a, b) in h.iter().zip(&hs[t * c.n * 6..(t + 1) * c.n * 6]) {
                assert!((a - b).abs() < 1e-6);
            }
        }
    }
}
