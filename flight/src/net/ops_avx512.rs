//! AVX-512 builds of the small-m row kernels of [`super::ops`] (the products of a recurrent step:
//! 1–8 rows against a weight matrix streamed once). Each output element sees the same operations
//! in the same order as in the AVX2 and portable kernels, so the bits do not depend on which of
//! them the CPU runs (tested in `ops`); wider registers only let more elements share a load.

use super::ops::simd::{rows_axpy_with, Lanes, F32B};
use std::arch::x86_64::*;

impl Lanes for __m512 {
    const N: usize = 16;
    #[inline(always)]
    unsafe fn zero() -> Self {
        _mm512_setzero_ps()
    }
    #[inline(always)]
    unsafe fn load(p: *const f32) -> Self {
        _mm512_loadu_ps(p)
    }
    #[inline(always)]
    unsafe fn store(self, p: *mut f32) {
        _mm512_storeu_ps(p, self)
    }
    #[inline(always)]
    unsafe fn splat(x: f32) -> Self {
        _mm512_set1_ps(x)
    }
    #[inline(always)]
    unsafe fn fma(self, a: Self, b: Self) -> Self {
        _mm512_fmadd_ps(a, b, self)
    }
    #[inline(always)]
    unsafe fn add(self, b: Self) -> Self {
        _mm512_add_ps(self, b)
    }
    #[inline(always)]
    unsafe fn load_first(p: *const f32, cols: usize) -> Self {
        _mm512_maskz_loadu_ps(first_lanes(cols), p)
    }
    #[inline(always)]
    unsafe fn store_first(self, p: *mut f32, cols: usize) {
        _mm512_mask_storeu_ps(p, first_lanes(cols), self)
    }
}

/// A mask of the first `cols` of 16 lanes.
#[inline(always)]
fn first_lanes(cols: usize) -> __mmask16 {
    if cols >= 16 {
        !0
    } else {
        (1u16 << cols) - 1
    }
}

/// `out[m×n] (+)= a[m×k] · b[k×n]`: up to 4 rows at a time against 64 columns (1–2 rows against
/// 128), at most 16 accumulators of the 32 zmm registers.
///
/// # Safety
/// The CPU must have AVX-512F and FMA; `a`, `b`, `out` must hold m×k, k×n, m×n elements.
#[target_feature(enable = "avx512f,fma")]
pub unsafe fn rows_axpy(
    a: &[f32],
    b: &[f32],
    out: &mut [f32],
    m: usize,
    k: usize,
    n: usize,
    acc: bool,
) {
    rows_axpy_with::<__m512, _, 4, 16>(a, b, F32B(b.as_ptr()), out, m, k, n, acc)
}

/// Lays the weights `w[n×k]` out for [`rows_dot_packed`]: for each block of 16 outputs, a panel
/// of k rows of 16 (zero past n), so one output's terms sit in one lane.
pub fn pack_dot_panels(w: &[f32], n: usize, k: usize, panels: &mut Vec<f32>) {
    let blocks = n.div_ceil(16);
    panels.resize(blocks * k * 16, 0.0);
    for (jb, panel) in panels.chunks_exact_mut(k * 16).enumerate() {
        let live = 16.min(n - jb * 16);
        let rows: [&[f32]; 16] = std::array::from_fn(|jj| {
            if jj < live {
                &w[(jb * 16 + jj) * k..][..k]
            } else {
                &[]
            }
        });
        for (p, dst) in panel.chunks_exact_mut(16).enumerate() {
            for jj in 0..16 {
                dst[jj] = if jj < live { rows[jj][p] } else { 0.0 };
            }
        }
    }
}

/// `R` rows of x against one panel: the 8-lane dot of `ops::dot` for 16 outputs at once, its
/// lanes as 8 registers and its pairwise reduction as vertical adds, then its tail.
#[inline(always)]
unsafe fn dot_panel<const R: usize>(
    x: *const f32,
    panel: *const f32,
    k: usize,
    o: *mut f32,
    n: usize,
    cols: usize,
    acc: bool,
) {
    let k8 = k / 8 * 8;
    let mut s = [[_mm512_setzero_ps(); 8]; R];
    let mut p = 0;
    while p < k8 {
        for l in 0..8 {
            let wv = _mm512_loadu_ps(panel.add((p + l) * 16));
            for r in 0..R {
                let xv = _mm512_set1_ps(*x.add(r * k + p + l));
                s[r][l] = _mm512_fmadd_ps(xv, wv, s[r][l]);
            }
        }
        p += 8;
    }
    let mask = first_lanes(cols);
    for r in 0..R {
        let v = &s[r];
        let mut t = _mm512_add_ps(
            _mm512_add_ps(_mm512_add_ps(v[0], v[4]), _mm512_add_ps(v[1], v[5])),
            _mm512_add_ps(_mm512_add_ps(v[2], v[6]), _mm512_add_ps(v[3], v[7])),
        );
        for q in k8..k {
            let xv = _mm512_set1_ps(*x.add(r * k + q));
            t = _mm512_fmadd_ps(xv, _mm512_loadu_ps(panel.add(q * 16)), t);
        }
        let op = o.add(r * n);
        if acc {
            t = _mm512_add_ps(_mm512_maskz_loadu_ps(mask, op), t);
        }
        _mm512_mask_storeu_ps(op, mask, t);
    }
}

/// `out[m×n] (+)= x[m×k] · w[n×k]ᵀ` from the panels of [`pack_dot_panels`], with `ops`'s
/// `rows_dot` bits; up to 3 rows share each pass over a panel.
///
/// # Safety
/// The CPU must have AVX-512F and FMA; `x` must hold m×k elements, `out` m×n, `panels` the
/// packing of an n×k matrix.
#[target_feature(enable = "avx512f,fma")]
pub unsafe fn rows_dot_packed(
    x: &[f32],
    panels: &[f32],
    out: &mut [f32],
    m: usize,
    k: usize,
    n: usize,
    acc: bool,
) {
    for jb in 0..n.div_ceil(16) {
        let panel = panels.as_ptr().add(jb * k * 16);
        let cols = 16.min(n - jb * 16);
        let mut i = 0;
        while i < m {
            let r = (m - i).min(3);
            let (xp, op) = (x.as_ptr().add(i * k), out.as_mut_ptr().add(i * n + jb * 16));
            match r {
                3 => dot_panel::<3>(xp, panel, k, op, n, cols, acc),
                2 => dot_panel::<2>(xp, panel, k, op, n, cols, acc),
                _ => dot_panel::<1>(xp, panel, k, op, n, cols, acc),
            }
            i += r;
        }
    }
}
