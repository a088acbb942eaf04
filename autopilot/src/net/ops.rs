//! Dense f32 kernels shared by the MLP and the LSTM: row-major matrix products (sgemm from
//! `matrixmultiply` for real batches, hand-written row kernels for the 1–8-row products of a
//! recurrent step, where sgemm's packing of the weight matrix would cost more than the product)
//! and the activations. Every kernel's summation order depends only on the shapes, so results are
//! bit-for-bit reproducible whatever thread calls them and whichever SIMD width the CPU has.

/// Below this many rows a product is a handful of dot products; packing for sgemm does not pay.
const SMALL_M: usize = 8;

/// `out[m×n] (+)= x[m×k] · w[n×k]ᵀ` — a layer's forward pass with PyTorch's `[out, in]` weights.
pub fn matmul_abt(x: &[f32], w: &[f32], out: &mut [f32], m: usize, k: usize, n: usize, acc: bool) {
    debug_assert!(x.len() >= m * k && w.len() >= n * k && out.len() >= m * n);
    if m <= SMALL_M {
        rows_dot(x, w, out, m, k, n, acc);
        return;
    }
    // SAFETY: the slices cover the strided ranges asserted above; sgemm only reads a/b, writes c.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            x.as_ptr(),
            k as isize,
            1,
            w.as_ptr(),
            1,
            k as isize,
            if acc { 1.0 } else { 0.0 },
            out.as_mut_ptr(),
            n as isize,
            1,
        );
    }
}

/// `out[m×n] (+)= a[m×k] · b[k×n]` — back-propagation of a delta through a layer's weights.
pub fn matmul_ab(a: &[f32], b: &[f32], out: &mut [f32], m: usize, k: usize, n: usize, acc: bool) {
    debug_assert!(a.len() >= m * k && b.len() >= k * n && out.len() >= m * n);
    if m <= SMALL_M {
        rows_axpy(a, b, out, m, k, n, acc);
        return;
    }
    // SAFETY: as in `matmul_abt`.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            k as isize,
            1,
            b.as_ptr(),
            n as isize,
            1,
            if acc { 1.0 } else { 0.0 },
            out.as_mut_ptr(),
            n as isize,
            1,
        );
    }
}

/// `out[m×n] (+)= a[k×m]ᵀ · b[k×n]` — a weight gradient, dW = δᵀ·input, summed over the batch `k`.
pub fn matmul_atb(a: &[f32], b: &[f32], out: &mut [f32], m: usize, k: usize, n: usize, acc: bool) {
    debug_assert!(a.len() >= k * m && b.len() >= k * n && out.len() >= m * n);
    // SAFETY: as in `matmul_abt`.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            1,
            m as isize,
            b.as_ptr(),
            n as isize,
            1,
            if acc { 1.0 } else { 0.0 },
            out.as_mut_ptr(),
            n as isize,
            1,
        );
    }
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

fn rows_dot(x: &[f32], w: &[f32], out: &mut [f32], m: usize, k: usize, n: usize, acc: bool) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        unsafe { rows_dot_avx2(x, w, out, m, k, n, acc) };
        return;
    }
    rows_dot_generic(x, w, out, m, k, n, acc)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn rows_dot_avx2(
    x: &[f32],
    w: &[f32],
    out: &mut [f32],
    m: usize,
    k: usize,
    n: usize,
    acc: bool,
) {
    rows_dot_generic(x, w, out, m, k, n, acc)
}

/// Eight independent lane accumulators: vectorises at any SIMD width without fused multiply-adds,
/// so the AVX2 and the baseline build give the same bits.
#[inline(always)]
fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut s = [0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            s[l] += x[l] * y[l];
        }
    }
    let mut t = ((s[0] + s[4]) + (s[1] + s[5])) + ((s[2] + s[6]) + (s[3] + s[7]));
    for (x, y) in ra.iter().zip(rb) {
        t += x * y;
    }
    t
}

#[inline(always)]
fn rows_dot_generic(
    x: &[f32],
    w: &[f32],
    out: &mut [f32],
    m: usize,
    k: usize,
    n: usize,
    acc: bool,
) {
    for j in 0..n {
        let wr = &w[j * k..(j + 1) * k];
        for i in 0..m {
            let d = dot(&x[i * k..(i + 1) * k], wr);
            let o = &mut out[i * n + j];
            *o = if acc { *o + d } else { d };
        }
    }
}

fn rows_axpy(a: &[f32], b: &[f32], out: &mut [f32], m: usize, k: usize, n: usize, acc: bool) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        unsafe { rows_axpy_avx2(a, b, out, m, k, n, acc) };
        return;
    }
    rows_axpy_generic(a, b, out, m, k, n, acc)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn rows_axpy_avx2(
    a: &[f32],
    b: &[f32],
    out: &mut [f32],
    m: usize,
    k: usize,
    n: usize,
    acc: bool,
) {
    rows_axpy_generic(a, b, out, m, k, n, acc)
}

#[inline(always)]
fn rows_axpy_generic(
    a: &[f32],
    b: &[f32],
    out: &mut [f32],
    m: usize,
    k: usize,
    n: usize,
    acc: bool,
) {
    if !acc {
        out[..m * n].fill(0.0);
    }
    for i in 0..m {
        let o = &mut out[i * n..(i + 1) * n];
        for (p, &s) in a[i * k..(i + 1) * k].iter().enumerate() {
            if s == 0.0 {
                continue;
            }
            for (ov, bv) in o.iter_mut().zip(&b[p * n..(p + 1) * n]) {
                *ov += s * bv;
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
