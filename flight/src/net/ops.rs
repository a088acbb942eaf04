//! Dense f32 kernels shared by the MLP and the LSTM: row-major matrix products (for real batches
//! [`super::gemm`], sgemm's arithmetic without its packing; for the 1–8-row products of a
//! recurrent step hand-written row kernels, long dot products that stream the weights once) and
//! the activations. Every kernel's summation order depends only on the shapes, so results are
//! bit-for-bit reproducible whatever thread calls them and whichever SIMD width the CPU has.

use super::gemm::{gemm, View};

/// Below this many rows (and from this inner size up) a product is a handful of long dot products,
/// best done streaming the weights once.
const SMALL_M: usize = 8;
const SMALL_M_MIN_K: usize = 32;

/// `out[m×n] (+)= x[m×k] · w[n×k]ᵀ` — a layer's forward pass with PyTorch's `[out, in]` weights.
pub fn matmul_abt(x: &[f32], w: &[f32], out: &mut [f32], m: usize, k: usize, n: usize, acc: bool) {
    debug_assert!(x.len() >= m * k && w.len() >= n * k && out.len() >= m * n);
    if m <= SMALL_M && k >= SMALL_M_MIN_K {
        rows_dot(x, w, out, m, k, n, acc, false);
        return;
    }
    gemm(m, k, n, View::new(x, k, 1), View::new(w, 1, k), out, acc);
}

/// A weight matrix `w[rows×cols]` laid out once for the many few-row products of a sequence pass
/// (the recurrent weights, forward by [`matmul_abt_prepared`] and backward by
/// [`matmul_ab_prepared`]). Where its values are all bf16-exact and the CPU has AVX2 and FMA, as
/// bf16 row pairs ([`super::bf16`]: half the bytes to stream per pass); else on AVX-512 as dot
/// panels (16 outputs per register, no horizontal reduction; the forward product only); else
/// nothing is kept and `w` is used as it is. Every layout gives the plain products' bits.
#[derive(Clone, Debug, Default)]
pub struct Prepared {
    layout: Layout,
    shape: (usize, usize),
    panels: Vec<f32>,
    pairs: Vec<u32>,
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
enum Layout {
    #[default]
    Plain,
    #[cfg(target_arch = "x86_64")]
    Panels,
    #[cfg(target_arch = "x86_64")]
    Pairs,
}

impl Prepared {
    /// Lay out `w[rows×cols]`; call again whenever `w` changes.
    pub fn prepare(&mut self, w: &[f32], rows: usize, cols: usize) {
        self.layout = Layout::Plain;
        self.shape = (rows, cols);
        #[cfg(target_arch = "x86_64")]
        {
            let fma = std::arch::is_x86_feature_detected!("fma");
            if fma
                && std::arch::is_x86_feature_detected!("avx2")
                && super::bf16::pack_pairs(w, rows, cols, &mut self.pairs)
            {
                self.layout = Layout::Pairs;
            } else if fma && std::arch::is_x86_feature_detected!("avx512f") {
                super::ops_avx512::pack_dot_panels(&w[..rows * cols], rows, cols, &mut self.panels);
                self.layout = Layout::Panels;
            }
        }
    }

    /// Whether the weights are held as bf16 pairs (benchmarks).
    pub fn is_bf16(&self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            self.layout == Layout::Pairs
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }
}

/// [`matmul_abt`] with `w` prepared in `prep` (for the same `w`, n rows and k columns): the same
/// bits. With `descending` the row kernels take w's blocks of rows from the last one back (which
/// changes no output's arithmetic): alternated between the steps of a sequence, each pass begins
/// with the rows the previous one ended with, still in cache.
#[allow(clippy::too_many_arguments)]
pub fn matmul_abt_prepared(
    x: &[f32],
    w: &[f32],
    prep: &Prepared,
    out: &mut [f32],
    m: usize,
    k: usize,
    n: usize,
    acc: bool,
    descending: bool,
) {
    if m <= SMALL_M && k >= SMALL_M_MIN_K && prep.shape == (n, k) {
        assert!(x.len() >= m * k && w.len() >= n * k && out.len() >= m * n);
        match prep.layout {
            // SAFETY: `Pairs` is set only where the CPU has AVX2 and FMA, by packing this
            // n×k matrix, whose values are bf16-exact; the sizes are asserted above.
            #[cfg(target_arch = "x86_64")]
            Layout::Pairs => unsafe {
                super::bf16::simd::rows_dot(x, w, &prep.pairs, out, m, k, n, acc, descending)
            },
            // SAFETY: `Panels` is set only where the CPU has AVX-512F and FMA, by packing an
            // n×k matrix; the sizes are asserted above.
            #[cfg(target_arch = "x86_64")]
            Layout::Panels => unsafe {
                super::ops_avx512::rows_dot_packed(x, &prep.panels, out, m, k, n, acc)
            },
            Layout::Plain => rows_dot(x, w, out, m, k, n, acc, descending),
        }
        return;
    }
    matmul_abt(x, w, out, m, k, n, acc)
}

/// [`matmul_ab`] with `b` prepared in `prep` (for the same `b`, k rows and n columns): the same
/// bits.
#[allow(clippy::too_many_arguments)]
pub fn matmul_ab_prepared(
    a: &[f32],
    b: &[f32],
    prep: &Prepared,
    out: &mut [f32],
    m: usize,
    k: usize,
    n: usize,
    acc: bool,
) {
    #[cfg(target_arch = "x86_64")]
    if m <= SMALL_M && k >= SMALL_M_MIN_K && prep.shape == (k, n) && prep.layout == Layout::Pairs {
        assert!(a.len() >= m * k && b.len() >= k * n && out.len() >= m * n);
        // SAFETY: `Pairs` is set only where the CPU has AVX2 and FMA, by packing this k×n
        // matrix, whose values are bf16-exact; the sizes are asserted above.
        unsafe { super::bf16::simd::rows_axpy(a, b, &prep.pairs, out, m, k, n, acc) };
        return;
    }
    let _ = prep;
    matmul_ab(a, b, out, m, k, n, acc)
}

/// `out[m×n] (+)= a[m×k] · b[k×n]` — back-propagation of a delta through a layer's weights.
pub fn matmul_ab(a: &[f32], b: &[f32], out: &mut [f32], m: usize, k: usize, n: usize, acc: bool) {
    debug_assert!(a.len() >= m * k && b.len() >= k * n && out.len() >= m * n);
    if m <= SMALL_M && k >= SMALL_M_MIN_K {
        rows_axpy(a, b, out, m, k, n, acc);
        return;
    }
    gemm(m, k, n, View::new(a, k, 1), View::new(b, n, 1), out, acc);
}

/// `out[m×n] (+)= a[k×m]ᵀ · b[k×n]` — a weight gradient, dW = δᵀ·input, summed over the batch `k`.
pub fn matmul_atb(a: &[f32], b: &[f32], out: &mut [f32], m: usize, k: usize, n: usize, acc: bool) {
    debug_assert!(a.len() >= k * m && b.len() >= k * n && out.len() >= m * n);
    gemm(m, k, n, View::new(a, 1, m), View::new(b, n, 1), out, acc);
}

/// Σ x² in f64 with eight independent lanes (the order depends only on the length).
pub fn sum_sq(v: &[f32]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        return unsafe { sum_sq_avx2(v) };
    }
    sum_sq_body(v)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn sum_sq_avx2(v: &[f32]) -> f64 {
    sum_sq_body(v)
}

/// `v *= s` element-wise.
pub fn scale(v: &mut [f32], s: f32) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        unsafe { scale_avx2(v, s) };
        return;
    }
    v.iter_mut().for_each(|x| *x *= s);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn scale_avx2(v: &mut [f32], s: f32) {
    v.iter_mut().for_each(|x| *x *= s);
}

#[inline(always)]
fn sum_sq_body(v: &[f32]) -> f64 {
    let mut s = [0f64; 8];
    let c = v.chunks_exact(8);
    let rest = c.remainder();
    for x in c {
        for l in 0..8 {
            s[l] += x[l] as f64 * x[l] as f64;
        }
    }
    let mut t = ((s[0] + s[4]) + (s[1] + s[5])) + ((s[2] + s[6]) + (s[3] + s[7]));
    for x in rest {
        t += *x as f64 * *x as f64;
    }
    t
}

/// Column sums of `a[m×n]` added into `out[n]` (bias gradients), rows in order.
pub fn add_col_sums(a: &[f32], out: &mut [f32], m: usize, n: usize) {
    for row in a[..m * n].chunks_exact(n) {
        for (o, v) in out.iter_mut().zip(row) {
            *o += v;
        }
    }
}

/// Adds `b[n]` to every row of `a[m×n]`.
pub fn add_row_bias(a: &mut [f32], b: &[f32], m: usize, n: usize) {
    for row in a[..m * n].chunks_exact_mut(n) {
        for (o, v) in row.iter_mut().zip(b) {
            *o += v;
        }
    }
}

/// tanh as a clamped odd rational function (the 13/6 approximant Eigen and XLA use): branch
/// free, so loops over it vectorise, ≈ 4× cheaper than `f32::tanh` and within 1e-6 of it.
/// Training and inference both call this one, so they agree exactly.
#[inline(always)]
#[allow(clippy::excessive_precision)] // the published coefficients, verbatim
pub fn tanh(x: f32) -> f32 {
    let x = x.clamp(-7.905_311, 7.905_311);
    let x2 = x * x;
    let mut p = x2 * -2.760_768_5e-16 + 2.000_187_9e-13;
    p = p * x2 + -8.604_672e-11;
    p = p * x2 + 5.122_297e-8;
    p = p * x2 + 1.485_722_4e-5;
    p = p * x2 + 6.372_619_3e-4;
    p = p * x2 + 4.893_524_6e-3;
    p *= x;
    let mut q = x2 * 1.198_258_4e-6 + 1.185_347_1e-4;
    q = q * x2 + 2.268_434_6e-3;
    q = q * x2 + 4.893_525_2e-3;
    (p / q).clamp(-1.0, 1.0)
}

/// σ(x) = ½ + ½·tanh(x/2), through the same vectorisable tanh.
#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    0.5 + 0.5 * tanh(0.5 * x)
}

/// `tanh` over a slice; dispatches to an AVX2 build of the same loop where available.
pub fn tanh_slice(v: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        unsafe { tanh_slice_avx2(v) };
        return;
    }
    v.iter_mut().for_each(|x| *x = tanh(*x));
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn tanh_slice_avx2(v: &mut [f32]) {
    v.iter_mut().for_each(|x| *x = tanh(*x));
}

#[allow(clippy::too_many_arguments)]
fn rows_dot(
    x: &[f32],
    w: &[f32],
    out: &mut [f32],
    m: usize,
    k: usize,
    n: usize,
    acc: bool,
    descending: bool,
) {
    assert!(x.len() >= m * k && w.len() >= n * k && out.len() >= m * n);
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports AVX2 and FMA (checked just above); bounds asserted above.
        unsafe { simd::rows_dot(x, w, out, m, k, n, acc, descending) };
        return;
    }
    let _ = descending;
    for j in 0..n {
        for i in 0..m {
            let d = dot(&x[i * k..(i + 1) * k], &w[j * k..(j + 1) * k]);
            let o = &mut out[i * n + j];
            *o = if acc { *o + d } else { d };
        }
    }
}

/// The portable twin of the AVX2 dot: eight lane accumulators fed by fused multiply-adds over
/// chunks of eight, the same pairwise lane reduction, then the tail — the same operations in
/// the same order, hence the same bits.
#[inline(always)]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut s = [0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            s[l] = x[l].mul_add(y[l], s[l]);
        }
    }
    let mut t = reduce8(&s);
    for (x, y) in ra.iter().zip(rb) {
        t = x.mul_add(*y, t);
    }
    t
}

#[inline(always)]
fn reduce8(s: &[f32; 8]) -> f32 {
    ((s[0] + s[4]) + (s[1] + s[5])) + ((s[2] + s[6]) + (s[3] + s[7]))
}

fn rows_axpy(a: &[f32], b: &[f32], out: &mut [f32], m: usize, k: usize, n: usize, acc: bool) {
    assert!(a.len() >= m * k && b.len() >= k * n && out.len() >= m * n);
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("fma") {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports AVX-512F and FMA (checked just above); bounds asserted above.
            unsafe { super::ops_avx512::rows_axpy(a, b, out, m, k, n, acc) };
            return;
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2 and FMA (checked just above); bounds asserted above.
            unsafe { simd::rows_axpy(a, b, out, m, k, n, acc) };
            return;
        }
    }
    if !acc {
        out[..m * n].fill(0.0);
    }
    for i in 0..m {
        let o = &mut out[i * n..(i + 1) * n];
        for (p, &s) in a[i * k..(i + 1) * k].iter().enumerate() {
            for (ov, bv) in o.iter_mut().zip(&b[p * n..(p + 1) * n]) {
                *ov = s.mul_add(*bv, *ov);
            }
        }
    }
}

/// Register-blocked AVX2/FMA versions of the two small-m kernels. Blocking only changes which
/// products share registers, never the order of the operations on one output element.
#[cfg(target_arch = "x86_64")]
pub(super) mod simd {
    use std::arch::x86_64::*;

    /// Where the dot kernel's weights come from: `JB` registers of 8 consecutive values, rows
    /// `j..j + JB` of the `[n×k]` weights at column `p` (f32 rows here, bf16 row pairs in
    /// `net::bf16`, whose `j` is always even).
    pub(in crate::net) trait WeightRows: Copy {
        unsafe fn rows<const JB: usize>(self, j: usize, p: usize, k: usize) -> [__m256; JB];
    }

    /// The weights as f32 rows.
    #[derive(Clone, Copy)]
    struct F32Rows(*const f32);

    impl WeightRows for F32Rows {
        #[inline(always)]
        unsafe fn rows<const JB: usize>(self, j: usize, p: usize, k: usize) -> [__m256; JB] {
            std::array::from_fn(|jj| _mm256_loadu_ps(self.0.add((j + jj) * k + p)))
        }
    }

    /// `IB` rows of x against `JB` rows of w from `j`: IB·JB ≤ 8 independent accumulator
    /// chains, each a register of the 8 lane sums of one dot, returned row by row (zero past
    /// IB·JB).
    #[inline(always)]
    unsafe fn dot_block<W: WeightRows, const IB: usize, const JB: usize>(
        x: *const f32,
        w: W,
        j: usize,
        k: usize,
    ) -> [__m256; 8] {
        let mut a = [[_mm256_setzero_ps(); JB]; IB];
        let mut p = 0;
        while p + 8 <= k {
            let wv = w.rows::<JB>(j, p, k);
            for ii in 0..IB {
                let xv = _mm256_loadu_ps(x.add(ii * k + p));
                for jj in 0..JB {
                    a[ii][jj] = _mm256_fmadd_ps(xv, wv[jj], a[ii][jj]);
                }
            }
            p += 8;
        }
        let mut v = [_mm256_setzero_ps(); 8];
        for ii in 0..IB {
            for jj in 0..JB {
                v[ii * JB + jj] = a[ii][jj];
            }
        }
        v
    }

    /// The eight dots of `v` reduced at once, each in [`super::reduce8`]'s order: lane l of the result
    /// is `((s0+s4)+(s1+s5))+((s2+s6)+(s3+s7))` of `v[l]`, by adding the register halves
    /// (s_l + s_{l+4}) and then neighbours twice (`hadd`), a transpose that costs 11 operations
    /// for all eight instead of a store and 7 scalar adds for each.
    #[inline(always)]
    unsafe fn reduce8x8(v: &[__m256; 8]) -> __m256 {
        let halves = |a: __m256, b: __m256| {
            _mm256_add_ps(
                _mm256_permute2f128_ps::<0x20>(a, b),
                _mm256_permute2f128_ps::<0x31>(a, b),
            )
        };
        // [a0 | a4], [a1 | a5], … with a_j = the four sums s_l + s_{l+4} of dot j.
        let (a04, a15) = (halves(v[0], v[4]), halves(v[1], v[5]));
        let (a26, a37) = (halves(v[2], v[6]), halves(v[3], v[7]));
        _mm256_hadd_ps(_mm256_hadd_ps(a04, a15), _mm256_hadd_ps(a26, a37))
    }

    /// Reduces the `ib × jw` dots of `v`, adds their tails and writes them to `out` at (i, j).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    unsafe fn finish_dots(
        v: &[__m256; 8],
        x: &[f32],
        w: &[f32],
        out: &mut [f32],
        (i, j, ib, jw): (usize, usize, usize, usize),
        k: usize,
        n: usize,
        acc: bool,
    ) {
        let sums = reduce8x8(v);
        let k8 = k / 8 * 8;
        if k8 == k && ib * jw == 8 {
            // Whole rows of 8 or 4 outputs: written as registers.
            let o = out.as_mut_ptr().add(i * n + j);
            if ib == 1 {
                let t = if acc {
                    _mm256_add_ps(_mm256_loadu_ps(o), sums)
                } else {
                    sums
                };
                _mm256_storeu_ps(o, t);
            } else {
                let (lo, hi) = (
                    _mm256_castps256_ps128(sums),
                    _mm256_extractf128_ps::<1>(sums),
                );
                let o1 = o.add(n);
                let (lo, hi) = if acc {
                    (
                        _mm_add_ps(_mm_loadu_ps(o), lo),
                        _mm_add_ps(_mm_loadu_ps(o1), hi),
                    )
                } else {
                    (lo, hi)
                };
                _mm_storeu_ps(o, lo);
                _mm_storeu_ps(o1, hi);
            }
            return;
        }
        let mut lanes = [0f32; 8];
        _mm256_storeu_ps(lanes.as_mut_ptr(), sums);
        for ii in 0..ib {
            for jj in 0..jw {
                let (r, c) = (i + ii, j + jj);
                let mut t = lanes[ii * jw + jj];
                for q in k8..k {
                    t = x[r * k + q].mul_add(w[c * k + q], t);
                }
                let o = &mut out[r * n + c];
                *o = if acc { *o + t } else { t };
            }
        }
    }

    /// Blocks of 8 weight rows (L1-resident while every x row passes over them), first to last
    /// or (`descending`) last to first; x rows in pairs against 4 weight rows, a single x row
    /// against all 8: always 8 independent chains.
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn rows_dot(
        x: &[f32],
        w: &[f32],
        out: &mut [f32],
        m: usize,
        k: usize,
        n: usize,
        acc: bool,
        descending: bool,
    ) {
        rows_dot_with(x, w, F32Rows(w.as_ptr()), out, m, k, n, acc, descending)
    }

    /// [`rows_dot`] with the weights read through `rows`; `w` gives the f32 values of the
    /// ragged tails (k not a multiple of 8).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(in crate::net) unsafe fn rows_dot_with<W: WeightRows>(
        x: &[f32],
        w: &[f32],
        rows: W,
        out: &mut [f32],
        m: usize,
        k: usize,
        n: usize,
        acc: bool,
        descending: bool,
    ) {
        let blocks = n.div_ceil(8);
        for b in 0..blocks {
            let j = 8 * if descending { blocks - 1 - b } else { b };
            let jb = (n - j).min(8);
            let mut i = 0;
            while i < m {
                let ib = (m - i).min(2);
                let xp = x.as_ptr().add(i * k);
                if ib == 2 {
                    let mut j0 = j;
                    while j0 < j + jb {
                        let jw = (j + jb - j0).min(4);
                        let v = match jw {
                            4 => dot_block::<W, 2, 4>(xp, rows, j0, k),
                            3 => dot_block::<W, 2, 3>(xp, rows, j0, k),
                            2 => dot_block::<W, 2, 2>(xp, rows, j0, k),
                            _ => dot_block::<W, 2, 1>(xp, rows, j0, k),
                        };
                        finish_dots(&v, x, w, out, (i, j0, 2, jw), k, n, acc);
                        j0 += jw;
                    }
                } else {
                    let v = match jb {
                        8 => dot_block::<W, 1, 8>(xp, rows, j, k),
                        7 => dot_block::<W, 1, 7>(xp, rows, j, k),
                        6 => dot_block::<W, 1, 6>(xp, rows, j, k),
                        5 => dot_block::<W, 1, 5>(xp, rows, j, k),
                        4 => dot_block::<W, 1, 4>(xp, rows, j, k),
                        3 => dot_block::<W, 1, 3>(xp, rows, j, k),
                        2 => dot_block::<W, 1, 2>(xp, rows, j, k),
                        _ => dot_block::<W, 1, 1>(xp, rows, j, k),
                    };
                    finish_dots(&v, x, w, out, (i, j, 1, jb), k, n, acc);
                }
                i += ib;
            }
        }
    }

    /// A SIMD register of f32 lanes, as far as the axpy kernel needs one (AVX2's here,
    /// AVX-512's in `ops_avx512`): one kernel body for both widths.
    pub(in crate::net) trait Lanes: Copy {
        const N: usize;
        unsafe fn zero() -> Self;
        unsafe fn load(p: *const f32) -> Self;
        unsafe fn store(self, p: *mut f32);
        unsafe fn splat(x: f32) -> Self;
        /// a·b + self, rounded once.
        unsafe fn fma(self, a: Self, b: Self) -> Self;
        unsafe fn add(self, b: Self) -> Self;
        /// The first `cols` (< N) lanes from `p`, zero in the others.
        unsafe fn load_first(p: *const f32, cols: usize) -> Self;
        /// Writes the first `cols` (< N) lanes to `p`.
        unsafe fn store_first(self, p: *mut f32, cols: usize);
    }

    /// A mask of the first `cols` of 8 lanes.
    #[inline(always)]
    unsafe fn first_lanes(cols: usize) -> __m256i {
        _mm256_cmpgt_epi32(
            _mm256_set1_epi32(cols as i32),
            _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
        )
    }

    impl Lanes for __m256 {
        const N: usize = 8;
        #[inline(always)]
        unsafe fn zero() -> Self {
            _mm256_setzero_ps()
        }
        #[inline(always)]
        unsafe fn load(p: *const f32) -> Self {
            _mm256_loadu_ps(p)
        }
        #[inline(always)]
        unsafe fn store(self, p: *mut f32) {
            _mm256_storeu_ps(p, self)
        }
        #[inline(always)]
        unsafe fn splat(x: f32) -> Self {
            _mm256_set1_ps(x)
        }
        #[inline(always)]
        unsafe fn fma(self, a: Self, b: Self) -> Self {
            _mm256_fmadd_ps(a, b, self)
        }
        #[inline(always)]
        unsafe fn add(self, b: Self) -> Self {
            _mm256_add_ps(self, b)
        }
        #[inline(always)]
        unsafe fn load_first(p: *const f32, cols: usize) -> Self {
            _mm256_maskload_ps(p, first_lanes(cols))
        }
        #[inline(always)]
        unsafe fn store_first(self, p: *mut f32, cols: usize) {
            _mm256_maskstore_ps(p, first_lanes(cols), self)
        }
    }

    /// Where the axpy kernel's b comes from: rows `p0..p1` of the `[k×n]` b at columns
    /// `c..c + Q·V::N`, each scaled by its element of each of `IB` rows of a (row stride `k`)
    /// and added into the accumulators `r`, row after row in order (f32 rows here, bf16 row
    /// pairs in `net::bf16`).
    pub(in crate::net) trait AxpyRows<V: Lanes>: Copy {
        /// Rows of b per block: what an L1 holds of a few hundred columns.
        const BLOCK: usize;
        /// `at` is (c, p0, p1).
        unsafe fn accumulate<const IB: usize, const Q: usize>(
            self,
            a: *const f32,
            k: usize,
            r: &mut [[V; Q]; IB],
            at: (usize, usize, usize),
            n: usize,
        );
    }

    /// b as f32 rows.
    #[derive(Clone, Copy)]
    pub(in crate::net) struct F32B(pub *const f32);

    impl<V: Lanes> AxpyRows<V> for F32B {
        const BLOCK: usize = 32;
        #[inline(always)]
        unsafe fn accumulate<const IB: usize, const Q: usize>(
            self,
            a: *const f32,
            k: usize,
            r: &mut [[V; Q]; IB],
            (c, p0, p1): (usize, usize, usize),
            n: usize,
        ) {
            for p in p0..p1 {
                let bp = self.0.add(p * n + c);
                let bv: [V; Q] = std::array::from_fn(|q| V::load(bp.add(V::N * q)));
                for ii in 0..IB {
                    let s = V::splat(*a.add(ii * k + p));
                    for q in 0..Q {
                        r[ii][q] = r[ii][q].fma(s, bv[q]);
                    }
                }
            }
        }
    }

    /// `IB` output rows × `Q` registers of columns from `c` over rows `p0..p1` of b: each
    /// element's chain of fused multiply-adds over those rows in order, continued from `o` (or
    /// from zero: `fresh`) and written back to it.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    unsafe fn axpy_block<V: Lanes, B: AxpyRows<V>, const IB: usize, const Q: usize>(
        a: *const f32,
        b: B,
        o: *mut f32,
        at: (usize, usize, usize),
        k: usize,
        n: usize,
        fresh: bool,
    ) {
        let mut r = [[V::zero(); Q]; IB];
        if !fresh {
            for ii in 0..IB {
                for q in 0..Q {
                    r[ii][q] = V::load(o.add(ii * n + V::N * q));
                }
            }
        }
        b.accumulate(a, k, &mut r, at, n);
        for ii in 0..IB {
            for q in 0..Q {
                r[ii][q].store(o.add(ii * n + V::N * q));
            }
        }
    }

    /// `out[m×n] (+)= a[m×k] · b[k×n]` with `V` registers, b read through `rows` (`b` gives
    /// the f32 values of the ragged right edge, one element at a time): up to `MAX_IB` rows at
    /// a time against as many registers of columns as keep at most `ACC` accumulators (so
    /// each pass over b feeds several independent chains); b's rows in blocks of `B::BLOCK`,
    /// each swept by every strip of columns while it is in L1, the strips' sums carried in
    /// `out` between blocks, so b is read once and in order whatever the number of strips.
    /// Which elements share a block never changes the operations on one element.
    ///
    /// # Safety
    /// The CPU must have `V`'s features and FMA; `a`, `b`, `out` must hold m×k, k×n, m×n, and
    /// `rows` read b.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(in crate::net) unsafe fn rows_axpy_with<
        V: Lanes,
        B: AxpyRows<V>,
        const MAX_IB: usize,
        const ACC: usize,
    >(
        a: &[f32],
        b: &[f32],
        rows: B,
        out: &mut [f32],
        m: usize,
        k: usize,
        n: usize,
        acc: bool,
    ) {
        let full = n / V::N * V::N;
        let mut i = 0;
        while i < m {
            let ib = (m - i).min(MAX_IB);
            let mut p0 = 0;
            while p0 < k {
                let p1 = (p0 + B::BLOCK).min(k);
                let fresh = p0 == 0 && !acc;
                let mut c = 0;
                while c < full {
                    let left = (full - c) / V::N;
                    let q = [8, 4, 3, 2, 1]
                        .into_iter()
                        .find(|&q| q <= left && (ib * q <= ACC || q == 1))
                        .unwrap_or(1);
                    let (ap, op) = (a.as_ptr().add(i * k), out.as_mut_ptr().add(i * n + c));
                    let at = (c, p0, p1);
                    macro_rules! go {
                        ($($ib:literal),*) => {
                            match (ib, q) {
                                $(
                                    ($ib, 8) => axpy_block::<V, B, $ib, 8>(ap, rows, op, at, k, n, fresh),
                                    ($ib, 4) => axpy_block::<V, B, $ib, 4>(ap, rows, op, at, k, n, fresh),
                                    ($ib, 3) => axpy_block::<V, B, $ib, 3>(ap, rows, op, at, k, n, fresh),
                                    ($ib, 2) => axpy_block::<V, B, $ib, 2>(ap, rows, op, at, k, n, fresh),
                                    ($ib, _) => axpy_block::<V, B, $ib, 1>(ap, rows, op, at, k, n, fresh),
                                )*
                                _ => unreachable!("at most 4 rows per block"),
                            }
                        };
                    }
                    go!(1, 2, 3, 4);
                    c += V::N * q;
                }
                p0 = p1;
            }
            for ii in i..i + ib {
                for c in full..n {
                    let mut t = if acc { out[ii * n + c] } else { 0.0 };
                    for p in 0..k {
                        t = a[ii * k + p].mul_add(b[p * n + c], t);
                    }
                    out[ii * n + c] = t;
                }
            }
            i += ib;
        }
    }

    /// One row × 64 columns, two × 32, three × 24 or four × 16: eight or nine accumulators,
    /// so up to four rows read the weights once.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn rows_axpy(
        a: &[f32],
        b: &[f32],
        out: &mut [f32],
        m: usize,
        k: usize,
        n: usize,
        acc: bool,
    ) {
        rows_axpy_with::<__m256, _, 4, 9>(a, b, F32B(b.as_ptr()), out, m, k, n, acc)
    }
}

/// The portable kernels, for checking that the SIMD ones give the same bits.
#[cfg(test)]
#[allow(clippy::too_many_arguments)]
fn portable(
    dot_kernel: bool,
    a: &[f32],
    b: &[f32],
    out: &mut [f32],
    m: usize,
    k: usize,
    n: usize,
    acc: bool,
) {
    if dot_kernel {
        for j in 0..n {
            for i in 0..m {
                let d = dot(&a[i * k..(i + 1) * k], &b[j * k..(j + 1) * k]);
                let o = &mut out[i * n + j];
                *o = if acc { *o + d } else { d };
            }
        }
    } else {
        if !acc {
            out[..m * n].fill(0.0);
        }
        for i in 0..m {
            for p in 0..k {
                for c in 0..n {
                    out[i * n + c] = a[i * k + p].mul_add(b[p * n + c], out[i * n + c]);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive_abt(x: &[f32], w: &[f32], m: usize, k: usize, n: usize) -> Vec<f32> {
        let mut o = vec![0.0; m * n];
        for i in 0..m {
            for j in 0..n {
                o[i * n + j] = (0..k)
                    .map(|p| x[i * k + p] as f64 * w[j * k + p] as f64)
                    .sum::<f64>() as f32;
            }
        }
        o
    }

    fn data(len: usize, s: u32) -> Vec<f32> {
        (0..len)
            .map(|i| {
                (((i as u32).wrapping_mul(2654435761).wrapping_add(s) >> 8) % 1000) as f32 / 500.0
                    - 1.0
            })
            .collect()
    }

    #[test]
    fn fast_tanh_and_sigmoid_are_accurate() {
        let mut worst = 0.0f32;
        for i in -200_000..=200_000 {
            let x = i as f32 * 1e-4;
            worst = worst.max((tanh(x) - x.tanh()).abs());
            assert!((sigmoid(x) - 1.0 / (1.0 + (-x).exp())).abs() < 2e-6);
        }
        assert!(worst < 2e-6, "{worst}");
        assert_eq!(tanh(100.0), 1.0);
        assert_eq!(tanh(-1e30), -1.0);
        assert!(tanh(f32::NAN).is_nan() || tanh(f32::NAN).abs() <= 1.0);
        let mut v: Vec<f32> = (0..37).map(|i| i as f32 * 0.1 - 1.8).collect();
        let r: Vec<f32> = v.iter().map(|&x| tanh(x)).collect();
        tanh_slice(&mut v);
        assert_eq!(v, r);
    }

    /// Every build of the two row kernels the CPU can run (portable, AVX2, AVX-512, the packed
    /// AVX-512 dot) gives the same bits.
    #[test]
    fn simd_kernels_give_the_portable_bits() {
        type Kernel = unsafe fn(&[f32], &[f32], &mut [f32], usize, usize, usize, bool);
        let mut axpys: Vec<(&str, Kernel)> = vec![("dispatch", |a, b, o, m, k, n, acc| {
            rows_axpy(a, b, o, m, k, n, acc)
        })];
        #[cfg(target_arch = "x86_64")]
        {
            let fma = std::arch::is_x86_feature_detected!("fma");
            if fma && std::arch::is_x86_feature_detected!("avx2") {
                axpys.push(("avx2", simd::rows_axpy));
            }
            if fma && std::arch::is_x86_feature_detected!("avx512f") {
                axpys.push(("avx512", super::super::ops_avx512::rows_axpy));
            }
        }
        for &(m, k, n) in &[
            (1, 256, 1024),
            (3, 13, 7),
            (5, 64, 35),
            (8, 9, 33),
            (2, 1024, 256),
            (3, 1024, 256),
            (4, 1024, 256),
            (7, 40, 70),
            (6, 17, 200),
            (2, 33, 9),
            (5, 40, 17),
            (1, 64, 1),
        ] {
            let a = data(m * k, 3);
            let bd = data(n * k, 4);
            let mut o1 = data(m * n, 5);
            let mut o2 = o1.clone();
            rows_dot(&a, &bd, &mut o1, m, k, n, true, false);
            portable(true, &a, &bd, &mut o2, m, k, n, true);
            assert_eq!(o1, o2, "dot {m}x{k}x{n}");
            let mut prep = Prepared::default();
            prep.prepare(&bd, n, k);
            for (acc, desc) in [(false, false), (true, false), (true, true)] {
                let (mut o1, mut o2) = (data(m * n, 7), data(m * n, 7));
                matmul_abt_prepared(&a, &bd, &prep, &mut o1, m, k, n, acc, desc);
                matmul_abt(&a, &bd, &mut o2, m, k, n, acc);
                assert_eq!(
                    o1, o2,
                    "prepared dot {m}x{k}x{n} acc {acc} descending {desc}"
                );
            }
            // bf16-exact weights, held as row pairs where the CPU has AVX2: the same bits as
            // the f32 kernels on the same values, forward (w as n×k) and backward (as k×n).
            let b16: Vec<f32> = bd.iter().map(|&v| super::super::bf16::round(v)).collect();
            let (mut fwd, mut bwd) = (Prepared::default(), Prepared::default());
            fwd.prepare(&b16, n, k);
            bwd.prepare(&b16, k, n);
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                assert!(fwd.is_bf16() && bwd.is_bf16());
            }
            for acc in [false, true] {
                let (mut o1, mut o2) = (data(m * n, 8), data(m * n, 8));
                matmul_abt_prepared(&a, &b16, &fwd, &mut o1, m, k, n, acc, acc);
                matmul_abt(&a, &b16, &mut o2, m, k, n, acc);
                assert_eq!(o1, o2, "bf16 dot {m}x{k}x{n} acc {acc}");
                let (mut o1, mut o2) = (data(m * n, 9), data(m * n, 9));
                matmul_ab_prepared(&a, &b16, &bwd, &mut o1, m, k, n, acc);
                matmul_ab(&a, &b16, &mut o2, m, k, n, acc);
                assert_eq!(o1, o2, "bf16 axpy {m}x{k}x{n} acc {acc}");
            }
            for (name, axpy) in &axpys {
                for acc in [false, true] {
                    let (mut o1, mut o2) = (data(m * n, 6), data(m * n, 6));
                    // SAFETY: the CPU has the kernel's features (checked above); sizes match.
                    unsafe { axpy(&a, &bd, &mut o1, m, k, n, acc) };
                    portable(false, &a, &bd, &mut o2, m, k, n, acc);
                    assert_eq!(o1, o2, "axpy {name} {m}x{k}x{n} acc {acc}");
                }
            }
        }
    }

    #[test]
    fn products_match_naive_for_small_and_large_batches() {
        for &(m, k, n) in &[
            (1, 13, 7),
            (3, 256, 64),
            (8, 9, 5),
            (9, 17, 33),
            (64, 15, 64),
        ] {
            let x = data(m * k, 1);
            let w = data(n * k, 2);
            let mut o = vec![0.0; m * n];
            matmul_abt(&x, &w, &mut o, m, k, n, false);
            let r = naive_abt(&x, &w, m, k, n);
            for (a, b) in o.iter().zip(&r) {
                assert!((a - b).abs() < 1e-4, "abt {m}x{k}x{n}");
            }
            // a·b with b = wᵀ laid out [k×n]
            let mut wt = vec![0.0; k * n];
            for j in 0..n {
                for p in 0..k {
                    wt[p * n + j] = w[j * k + p];
                }
            }
            let mut o2 = vec![1.0; m * n];
            matmul_ab(&x, &wt, &mut o2, m, k, n, false);
            for (a, b) in o2.iter().zip(&r) {
                assert!((a - b).abs() < 1e-4, "ab {m}x{k}x{n}");
            }
            // aᵀ·b with a = xᵀ laid out [k×m]
            let mut xt = vec![0.0; k * m];
            for i in 0..m {
                for p in 0..k {
                    xt[p * m + i] = x[i * k + p];
                }
            }
            let mut o3 = vec![0.5; m * n];
            matmul_atb(&xt, &wt, &mut o3, m, k, n, true);
            for (a, b) in o3.iter().zip(&r) {
                assert!((a - 0.5 - b).abs() < 1e-4, "atb {m}x{k}x{n}");
            }
        }
    }
}
