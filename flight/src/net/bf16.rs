//! Weights whose values are bfloat16 numbers (f32 with the low 16 bits zero), held in half the
//! bytes for the recurrent step's row kernels. A recurrent step multiplies one to three rows by the
//! whole 1024 × 256 recurrent matrix; in f32 that is 1 MiB, twice a Zen 3 core's L2, so every step
//! streams it from L3. As bf16 it is 512 KiB, and widening a bf16 to its f32 is a 16-bit shift,
//! exact and cheaper than the multiply-add it feeds.
//!
//! The kernels here do the f32 row kernels' operations, in their order, on the widened values, so
//! on bf16-exact weights they give `ops`'s bits exactly (tested); whether weights are bf16-exact
//! is the trainer's choice ([`round`]), never an approximation made here.
//!
//! Layout: pairs of consecutive rows of the `[rows × cols]` matrix interleaved in 32-bit words,
//! `word[r/2][c] = bf16(w[r+1][c]) << 16 | bf16(w[r][c])` (r even; a zero partner past an odd
//! last row). A word's high half masked is row r+1's f32, its low half shifted up row r's. The
//! forward product (dots along rows) and the backward one (rows scaled and summed) read the same
//! words.

/// `x` rounded to the nearest bfloat16 (ties to even), as an f32. NaN stays NaN.
#[inline]
pub fn round(x: f32) -> f32 {
    let b = x.to_bits();
    let r = f32::from_bits(b.wrapping_add(0x7FFF + ((b >> 16) & 1)) & 0xFFFF_0000);
    // A select, not a branch, so that loops over it vectorise.
    if x.is_nan() {
        x
    } else {
        r
    }
}

/// `dst[i] = round(src[i])`.
pub fn round_into(dst: &mut [f32], src: &[f32]) {
    assert_eq!(dst.len(), src.len());
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        unsafe { round_into_avx2(dst, src) };
        return;
    }
    dst.iter_mut().zip(src).for_each(|(d, &s)| *d = round(s));
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn round_into_avx2(dst: &mut [f32], src: &[f32]) {
    dst.iter_mut().zip(src).for_each(|(d, &s)| *d = round(s));
}

/// Whether `x` is a bfloat16 number (its low 16 bits are zero).
#[inline]
pub fn is_exact(x: f32) -> bool {
    x.to_bits() & 0xFFFF == 0
}

/// `w[rows × cols]` as row pairs in `out` (module doc); whether every value is bf16-exact (if
/// not, `out` means nothing).
pub fn pack_pairs(w: &[f32], rows: usize, cols: usize, out: &mut Vec<u32>) -> bool {
    let w = &w[..rows * cols];
    // Trained f32 weights are not bf16 numbers: their first row says so without a pass.
    if !w[..cols.min(w.len())].iter().all(|&x| is_exact(x)) {
        return false;
    }
    out.resize(rows.div_ceil(2) * cols, 0);
    if cols == 0 {
        return true;
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2 (checked just above).
        return unsafe { pack_pairs_avx2(w, cols, out) };
    }
    pack_pairs_body(w, cols, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn pack_pairs_avx2(w: &[f32], cols: usize, out: &mut [u32]) -> bool {
    pack_pairs_body(w, cols, out)
}

/// One pass: the words, and the OR of every value's low half (zero iff all are exact).
#[inline(always)]
fn pack_pairs_body(w: &[f32], cols: usize, out: &mut [u32]) -> bool {
    let mut low = 0u32;
    let mut rows = w.chunks_exact(cols);
    for dst in out.chunks_exact_mut(cols) {
        let lo = rows.next().expect("a row for every pair");
        match rows.next() {
            Some(hi) => {
                for ((d, &l), &h) in dst.iter_mut().zip(lo).zip(hi) {
                    let (l, h) = (l.to_bits(), h.to_bits());
                    low |= (l | h) & 0xFFFF;
                    *d = (h & 0xFFFF_0000) | (l >> 16);
                }
            }
            None => {
                for (d, &l) in dst.iter_mut().zip(lo) {
                    low |= l.to_bits() & 0xFFFF;
                    *d = l.to_bits() >> 16;
                }
            }
        }
    }
    low == 0
}

/// The AVX2 kernels on row pairs, with `ops::simd`'s blocking and its bits.
#[cfg(target_arch = "x86_64")]
pub(super) mod simd {
    use crate::net::ops::simd::{rows_axpy_with, rows_dot_with, AxpyRows, Lanes, WeightRows};
    use std::arch::x86_64::*;

    /// The two rows of the 8 words at `p`: (the pair's first row, its second).
    #[inline(always)]
    unsafe fn widen(p: *const u32) -> (__m256, __m256) {
        let v = _mm256_loadu_si256(p as *const __m256i);
        (
            _mm256_castsi256_ps(_mm256_slli_epi32::<16>(v)),
            _mm256_castsi256_ps(_mm256_and_si256(
                v,
                _mm256_set1_epi32(0xFFFF_0000u32 as i32),
            )),
        )
    }

    /// The weights as row pairs: rows `j..j + JB` (j even) from `JB / 2` rounded up words.
    #[derive(Clone, Copy)]
    struct PairRows(*const u32);

    impl WeightRows for PairRows {
        #[inline(always)]
        unsafe fn rows<const JB: usize>(self, j: usize, p: usize, k: usize) -> [__m256; JB] {
            debug_assert!(j.is_multiple_of(2));
            let w = self.0.add(j / 2 * k + p);
            let mut v = [_mm256_setzero_ps(); JB];
            for jj in (0..JB).step_by(2) {
                let (lo, hi) = widen(w.add(jj / 2 * k));
                v[jj] = lo;
                if jj + 1 < JB {
                    v[jj + 1] = hi;
                }
            }
            v
        }
    }

    /// `out[m×n] (+)= x[m×k] · w[n×k]ᵀ` with `w` bf16-exact and `pairs` its packing: the bits
    /// of `ops::simd::rows_dot` on `w` (whose f32 values the ragged tails read), its blocks in
    /// the same order.
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA; `x` m×k, `w` n×k, `out` m×n elements, `pairs` the
    /// packing of `w`.
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn rows_dot(
        x: &[f32],
        w: &[f32],
        pairs: &[u32],
        out: &mut [f32],
        m: usize,
        k: usize,
        n: usize,
        acc: bool,
        descending: bool,
    ) {
        let rows = PairRows(pairs.as_ptr());
        rows_dot_with(x, w, rows, out, m, k, n, acc, descending)
    }

    /// b as row pairs.
    #[derive(Clone, Copy)]
    struct PairB(*const u32);

    impl AxpyRows<__m256> for PairB {
        /// 64 rows × 256 columns of bf16: 32 KiB.
        const BLOCK: usize = 64;
        #[inline(always)]
        unsafe fn accumulate<const IB: usize, const Q: usize>(
            self,
            a: *const f32,
            k: usize,
            r: &mut [[__m256; Q]; IB],
            (c, p0, p1): (usize, usize, usize),
            n: usize,
        ) {
            // Rows p and p + 1 from each word, in that order, a register of words at a time
            // (few live registers: the accumulators take up to 9 of the 16); an odd last row
            // alone. Blocks start at even rows.
            let mut p = p0;
            while p < p1 {
                let (row, both) = (self.0.add(p / 2 * n + c), p + 1 < p1);
                for q in 0..Q {
                    let (lo, hi) = widen(row.add(8 * q));
                    for ii in 0..IB {
                        r[ii][q] = r[ii][q].fma(__m256::splat(*a.add(ii * k + p)), lo);
                        if both {
                            r[ii][q] = r[ii][q].fma(__m256::splat(*a.add(ii * k + p + 1)), hi);
                        }
                    }
                }
                p += 2;
            }
        }
    }

    /// `out[m×n] (+)= a[m×k] · b[k×n]` with `b` bf16-exact and `pairs` its packing: the bits
    /// of `ops::simd::rows_axpy` (its blocks: at most 4 rows by 9 accumulators).
    ///
    /// # Safety
    /// The CPU must have AVX2 and FMA; `a` m×k, `b` k×n, `out` m×n elements, `pairs` the
    /// packing of `b`.
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn rows_axpy(
        a: &[f32],
        b: &[f32],
        pairs: &[u32],
        out: &mut [f32],
        m: usize,
        k: usize,
        n: usize,
        acc: bool,
    ) {
        rows_axpy_with::<__m256, _, 4, 9>(a, b, PairB(pairs.as_ptr()), out, m, k, n, acc)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounding_is_to_nearest_even_and_idempotent() {
        // 1 + 2⁻⁸ is halfway between 1 and 1 + 2⁻⁷: ties to the even one, 1.
        assert_eq!(round(1.0 + 2f32.powi(-8)), 1.0);
        assert_eq!(round(1.0 + 3.0 * 2f32.powi(-8)), 1.0 + 2.0 * 2f32.powi(-7));
        assert_eq!(
            round(1.0 + 2f32.powi(-8) + 2f32.powi(-20)),
            1.0 + 2f32.powi(-7)
        );
        assert_eq!(round(-0.0).to_bits(), (-0.0f32).to_bits());
        assert!(round(f32::NAN).is_nan());
        assert_eq!(round(f32::INFINITY), f32::INFINITY);
        let mut s = 1u32;
        for _ in 0..100_000 {
            s = s.wrapping_mul(1664525).wrapping_add(1013904223);
            let x = f32::from_bits(s);
            if x.is_nan() {
                continue;
            }
            let r = round(x);
            assert!(is_exact(r) && round(r).to_bits() == r.to_bits(), "{x:e}");
            if r.is_normal() && x.is_normal() {
                // Within half a unit of the 8-bit significand.
                assert!(
                    (r as f64 - x as f64).abs() <= x.abs() as f64 * 2f64.powi(-8),
                    "{x:e}"
                );
            }
        }
    }

    #[test]
    fn pairs_hold_both_rows_and_refuse_inexact_values() {
        let w: Vec<f32> = (0..15).map(|i| round(i as f32 * 0.37 - 2.0)).collect();
        let mut p = Vec::new();
        assert!(pack_pairs(&w, 5, 3, &mut p));
        assert_eq!(p.len(), 9);
        for r in 0..5 {
            for c in 0..3 {
                let word = p[(r / 2) * 3 + c];
                let bits = if r % 2 == 0 {
                    word << 16
                } else {
                    word & 0xFFFF_0000
                };
                assert_eq!(f32::from_bits(bits), w[r * 3 + c]);
            }
        }
        let mut w2 = w.clone();
        w2[7] = 0.1;
        assert!(!pack_pairs(&w2, 5, 3, &mut p));
    }
}
