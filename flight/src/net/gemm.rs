//! The matrix products of a minibatch (tens of rows, columns and inner terms) with exactly
//! `matrixmultiply::sgemm`'s arithmetic on a CPU with FMA, but without its packing of both
//! operands into aligned panels, which at these sizes costs about as much as the product.
//!
//! sgemm's arithmetic, which the shipped models were trained with: every output element is the
//! chain of fused multiply-adds over the inner index, from zero and in order, cut into blocks of
//! [`KC`] terms; the first block's sum replaces the output (or is added to it, `acc`), every
//! further block's is added to it. This kernel does the same operations on each element in the
//! same order, so its results are sgemm's bit for bit (tested against sgemm below); only which
//! elements share registers differs. The second operand is copied once per call into rows of a
//! multiple of 16 columns (transposed where the caller holds it as `[n×k]`), the first is read in
//! place (by the AVX2 tiles, a transposed first operand's rows six at a time through a small
//! panel, see `simd::tiles_avx2`).

/// sgemm's block of the inner dimension (`matrixmultiply`'s `S_KC`).
pub const KC: usize = 256;

/// Rows of the output per tile.
const MR: usize = 4;

/// A matrix operand: element (r, c) at `data[r·rs + c·cs]`.
#[derive(Clone, Copy)]
pub struct View<'a> {
    pub data: &'a [f32],
    pub rs: usize,
    pub cs: usize,
}

impl<'a> View<'a> {
    /// Element (r, c) at `data[r·rs + c·cs]`.
    pub fn new(data: &'a [f32], rs: usize, cs: usize) -> View<'a> {
        View { data, rs, cs }
    }

    #[inline(always)]
    fn at(&self, r: usize, c: usize) -> f32 {
        self.data[r * self.rs + c * self.cs]
    }
}

/// One product's sizes: `out[m×n] (+)= a[m×k]·b[k×n]`.
#[derive(Clone, Copy)]
struct Shape {
    m: usize,
    k: usize,
    n: usize,
    acc: bool,
}

impl Shape {
    /// The packed rows' width: `n` rounded up to whole 16-lane registers.
    fn np(&self) -> usize {
        self.n.div_ceil(16) * 16
    }
}

thread_local! {
    static PACKED: std::cell::RefCell<Vec<f32>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Which build of the tiles runs: the widest this CPU has, or (tests) a narrower one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Build {
    Portable,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Build {
    /// Every build this CPU can run, widest first.
    pub(crate) fn available() -> Vec<Build> {
        let mut v = Vec::new();
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("fma") {
            if std::arch::is_x86_feature_detected!("avx512f") {
                v.push(Build::Avx512);
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                v.push(Build::Avx2);
            }
        }
        v.push(Build::Portable);
        v
    }
}

/// `out[m×n] (+)= a[m×k] · b[k×n]`, `out` row-major with row stride `n`.
pub fn gemm(m: usize, k: usize, n: usize, a: View, b: View, out: &mut [f32], acc: bool) {
    #[cfg(target_arch = "x86_64")]
    let build = {
        let fma = std::arch::is_x86_feature_detected!("fma");
        if fma && std::arch::is_x86_feature_detected!("avx512f") {
            Build::Avx512
        } else if fma && std::arch::is_x86_feature_detected!("avx2") {
            Build::Avx2
        } else {
            Build::Portable
        }
    };
    #[cfg(not(target_arch = "x86_64"))]
    let build = Build::Portable;
    gemm_on(build, m, k, n, a, b, out, acc)
}

/// [`gemm`] with the tiles of `build`, which must be one of [`Build::available`].
#[allow(clippy::too_many_arguments)]
pub(crate) fn gemm_on(
    build: Build,
    m: usize,
    k: usize,
    n: usize,
    a: View,
    b: View,
    out: &mut [f32],
    acc: bool,
) {
    assert!(out.len() >= m * n, "output too short");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !acc {
            out[..m * n].fill(0.0);
        }
        return;
    }
    assert!(
        (m - 1) * a.rs + (k - 1) * a.cs < a.data.len()
            && (k - 1) * b.rs + (n - 1) * b.cs < b.data.len(),
        "operand too short"
    );
    let shape = Shape { m, k, n, acc };
    let np = shape.np();
    PACKED.with_borrow_mut(|buf| {
        // Rows of 16-column multiples: the caller's own when they already are, else a copy.
        let bp: &[f32] = if b.cs == 1 && b.rs == n && n == np {
            &b.data[..k * n]
        } else {
            pack(k, n, np, b, buf);
            buf
        };
        match build {
            // SAFETY (both): `build` is one this CPU runs (the caller's contract, checked in
            // debug builds); `bp` holds k rows of np columns, `a` covers m×k and `out` m×n
            // (asserted above).
            #[cfg(target_arch = "x86_64")]
            Build::Avx512 => {
                debug_assert!(Build::available().contains(&build));
                unsafe { simd::tiles_avx512(shape, a, bp, out) }
            }
            #[cfg(target_arch = "x86_64")]
            Build::Avx2 => {
                debug_assert!(Build::available().contains(&build));
                unsafe { simd::tiles_avx2(shape, a, bp, out) }
            }
            Build::Portable => tiles(shape, a, bp, out),
        }
    })
}

/// `b` as `k` rows of `np` columns, zero past `n`.
fn pack(k: usize, n: usize, np: usize, b: View, buf: &mut Vec<f32>) {
    buf.resize(k * np, 0.0);
    if np > n {
        for row in buf.chunks_exact_mut(np) {
            row[n..].fill(0.0);
        }
    }
    if b.rs == 1 {
        // Held as [n×k] (a layer's weights): its rows become our columns, 8 at a time so that
        // the reads run along its rows and the writes along ours.
        let mut j = 0;
        while j + 8 <= n {
            let cols: [&[f32]; 8] = std::array::from_fn(|c| &b.data[(j + c) * b.cs..][..k]);
            for (p, row) in buf.chunks_exact_mut(np).enumerate() {
                let dst: &mut [f32; 8] = (&mut row[j..j + 8]).try_into().unwrap();
                for c in 0..8 {
                    dst[c] = cols[c][p];
                }
            }
            j += 8;
        }
        for j in j..n {
            let col = &b.data[j * b.cs..][..k];
            for (p, row) in buf.chunks_exact_mut(np).enumerate() {
                row[j] = col[p];
            }
        }
    } else {
        for (p, row) in buf.chunks_exact_mut(np).enumerate() {
            for (j, v) in row[..n].iter_mut().enumerate() {
                *v = b.at(p, j);
            }
        }
    }
}

/// The widest tile (64, 32 or 16 columns) that fits in `left` packed columns.
#[inline(always)]
fn tile_width(left: usize) -> usize {
    match left {
        64.. => 64,
        32..=63 => 32,
        _ => 16,
    }
}

/// Every tile of the output: [`MR`] rows (then single rows) by 64, 32 or 16 packed columns.
#[inline(always)]
fn tiles(shape: Shape, a: View, bp: &[f32], out: &mut [f32]) {
    let Shape { m, k, n, acc } = shape;
    let np = shape.np();
    let mut j0 = 0;
    while j0 < n {
        let w = tile_width(np - j0);
        let mut i0 = 0;
        while i0 + MR <= m {
            match w {
                64 => tile::<MR, 64>(k, n, np, a, bp, out, acc, i0, j0),
                32 => tile::<MR, 32>(k, n, np, a, bp, out, acc, i0, j0),
                _ => tile::<MR, 16>(k, n, np, a, bp, out, acc, i0, j0),
            }
            i0 += MR;
        }
        while i0 < m {
            match w {
                64 => tile::<1, 64>(k, n, np, a, bp, out, acc, i0, j0),
                32 => tile::<1, 32>(k, n, np, a, bp, out, acc, i0, j0),
                _ => tile::<1, 16>(k, n, np, a, bp, out, acc, i0, j0),
            }
            i0 += 1;
        }
        j0 += w;
    }
}

/// Output rows `i0..i0+R`, columns `j0..j0+W` (those below `n`): sgemm's block sums, combined
/// as sgemm combines them.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn tile<const R: usize, const W: usize>(
    k: usize,
    n: usize,
    np: usize,
    a: View,
    bp: &[f32],
    out: &mut [f32],
    acc: bool,
    i0: usize,
    j0: usize,
) {
    let cols = W.min(n - j0);
    let mut res = [[0f32; W]; R];
    if acc {
        for r in 0..R {
            let o = &out[(i0 + r) * n + j0..][..cols];
            res[r][..cols].copy_from_slice(o);
        }
    }
    let mut k0 = 0;
    while k0 < k {
        let k1 = (k0 + KC).min(k);
        let mut ab = [[0f32; W]; R];
        for p in k0..k1 {
            let brow: &[f32; W] = bp[p * np + j0..][..W].try_into().unwrap();
            for r in 0..R {
                let av = a.at(i0 + r, p);
                for j in 0..W {
                    ab[r][j] = av.mul_add(brow[j], ab[r][j]);
                }
            }
        }
        let replace = k0 == 0 && !acc;
        for r in 0..R {
            for j in 0..W {
                res[r][j] = if replace {
                    ab[r][j]
                } else {
                    res[r][j] + ab[r][j]
                };
            }
        }
        k0 = k1;
    }
    for r in 0..R {
        out[(i0 + r) * n + j0..][..cols].copy_from_slice(&res[r][..cols]);
    }
}

/// The SIMD tiles: R rows by Q registers of columns held in registers over each block of the
/// inner index, the same operations on each element as [`tile`]. AVX-512: [`MR`] rows by 64, 32
/// or 16 columns; AVX2 (16 registers): up to 6 rows by 16 columns, 12 accumulators.
#[cfg(target_arch = "x86_64")]
mod simd {
    use super::{Shape, View, KC, MR};
    use crate::net::ops::simd::Lanes;
    use std::arch::x86_64::*;

    #[target_feature(enable = "avx512f,fma")]
    pub(super) unsafe fn tiles_avx512(shape: Shape, a: View, bp: &[f32], out: &mut [f32]) {
        let Shape { m, k, n, acc } = shape;
        let mut j0 = 0;
        while j0 < n {
            let v = super::tile_width(shape.np() - j0) / 16;
            let mut i0 = 0;
            while i0 < m {
                let r = (m - i0).min(MR);
                let t = Tile::new(shape, a, bp, out, i0, j0);
                match (r, v) {
                    (4, 4) => t.run::<__m512, 4, 4>(k, acc),
                    (4, 2) => t.run::<__m512, 4, 2>(k, acc),
                    (4, _) => t.run::<__m512, 4, 1>(k, acc),
                    (_, 4) => t.run::<__m512, 1, 4>(k, acc),
                    (_, 2) => t.run::<__m512, 1, 2>(k, acc),
                    _ => t.run::<__m512, 1, 1>(k, acc),
                }
                i0 += if r == MR { MR } else { 1 };
            }
            j0 += 16 * v;
        }
    }

    /// Rows of the output per AVX2 tile: 6 × 2 accumulators and 2 loads of b leave one of the
    /// 16 registers for the broadcast of a.
    const MR_AVX2: usize = 6;

    /// The stride of a's inner index (in elements) from which a tile's rows are copied.
    const PANEL_MIN_STRIDE: usize = 256;

    thread_local! {
        static A_PANEL: std::cell::RefCell<Vec<f32>> =
            const { std::cell::RefCell::new(Vec::new()) };
    }

    /// Up to 6 rows by 16 columns. A transposed a (a weight gradient's δᵀ) read in place has
    /// its rows a whole row of δ apart for each inner index, at 1024 columns 4 KiB, the stride
    /// that maps all of them to one L1 set; so when several column blocks will read a tile's rows
    /// of such an a, they are first copied into a [k × 6] panel, which stays in L1. (At 64
    /// columns the copy costs more than it saves.)
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn tiles_avx2(shape: Shape, a: View, bp: &[f32], out: &mut [f32]) {
        let Shape { m, k, n, .. } = shape;
        if a.cs < PANEL_MIN_STRIDE || shape.np() <= 16 {
            let mut j0 = 0;
            while j0 < n {
                let mut i0 = 0;
                while i0 < m {
                    let r = (m - i0).min(MR_AVX2);
                    tile_avx2(Tile::new(shape, a, bp, out, i0, j0), r, shape);
                    i0 += r;
                }
                j0 += 16;
            }
            return;
        }
        A_PANEL.with_borrow_mut(|panel| {
            panel.resize(k * MR_AVX2, 0.0);
            let mut i0 = 0;
            while i0 < m {
                let r = (m - i0).min(MR_AVX2);
                for (p, dst) in panel.chunks_exact_mut(MR_AVX2).enumerate() {
                    if a.rs == 1 {
                        // The tile's rows of a transposed a sit side by side.
                        dst[..r].copy_from_slice(&a.data[i0 + p * a.cs..][..r]);
                    } else {
                        for (ii, d) in dst[..r].iter_mut().enumerate() {
                            *d = a.at(i0 + ii, p);
                        }
                    }
                }
                let ap = View::new(panel, 1, MR_AVX2);
                let mut j0 = 0;
                while j0 < n {
                    let mut t = Tile::new(shape, ap, bp, out, 0, j0);
                    t.op = t.op.add(i0 * n);
                    tile_avx2(t, r, shape);
                    j0 += 16;
                }
                i0 += r;
            }
        })
    }

    #[inline(always)]
    unsafe fn tile_avx2(t: Tile, r: usize, shape: Shape) {
        let Shape { k, acc, .. } = shape;
        match r {
            6 => t.run::<__m256, 6, 2>(k, acc),
            5 => t.run::<__m256, 5, 2>(k, acc),
            4 => t.run::<__m256, 4, 2>(k, acc),
            3 => t.run::<__m256, 3, 2>(k, acc),
            2 => t.run::<__m256, 2, 2>(k, acc),
            _ => t.run::<__m256, 1, 2>(k, acc),
        }
    }

    struct Tile {
        ap: *const f32,
        rs: usize,
        cs: usize,
        bp: *const f32,
        np: usize,
        op: *mut f32,
        n: usize,
        i0: usize,
        j0: usize,
    }

    impl Tile {
        #[inline(always)]
        fn new(shape: Shape, a: View, bp: &[f32], out: &mut [f32], i0: usize, j0: usize) -> Tile {
            Tile {
                ap: a.data.as_ptr(),
                rs: a.rs,
                cs: a.cs,
                bp: bp.as_ptr(),
                np: shape.np(),
                op: out.as_mut_ptr(),
                n: shape.n,
                i0,
                j0,
            }
        }

        /// R rows by Q registers of columns.
        #[inline(always)]
        unsafe fn run<V: Lanes, const R: usize, const Q: usize>(&self, k: usize, acc: bool) {
            let mut k0 = 0;
            while k0 < k {
                let k1 = (k0 + KC).min(k);
                let mut ab = [[V::zero(); Q]; R];
                for p in k0..k1 {
                    let brow = self.bp.add(p * self.np + self.j0);
                    let bv: [V; Q] = std::array::from_fn(|c| V::load(brow.add(V::N * c)));
                    for r in 0..R {
                        let av = V::splat(*self.ap.add((self.i0 + r) * self.rs + p * self.cs));
                        for c in 0..Q {
                            ab[r][c] = ab[r][c].fma(av, bv[c]);
                        }
                    }
                }
                let replace = k0 == 0 && !acc;
                for r in 0..R {
                    for c in 0..Q {
                        let j = self.j0 + V::N * c;
                        if j >= self.n {
                            break;
                        }
                        let cols = self.n - j;
                        let o = self.op.add((self.i0 + r) * self.n + j);
                        if cols >= V::N {
                            let v = if replace {
                                ab[r][c]
                            } else {
                                V::load(o).add(ab[r][c])
                            };
                            v.store(o);
                        } else {
                            let v = if replace {
                                ab[r][c]
                            } else {
                                V::load_first(o, cols).add(ab[r][c])
                            };
                            v.store_first(o, cols);
                        }
                    }
                }
                k0 = k1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(len: usize, s: u32) -> Vec<f32> {
        (0..len)
            .map(|i| {
                let h = (i as u32)
                    .wrapping_mul(2654435761)
                    .wrapping_add(s.wrapping_mul(97));
                ((h >> 7) % 20011) as f32 / 10005.0 - 1.0
            })
            .collect()
    }

    fn sgemm(m: usize, k: usize, n: usize, a: View, b: View, out: &mut [f32], acc: bool) {
        // SAFETY: the views cover the strided ranges (checked by `gemm` on the same views).
        unsafe {
            matrixmultiply::sgemm(
                m,
                k,
                n,
                1.0,
                a.data.as_ptr(),
                a.rs as isize,
                a.cs as isize,
                b.data.as_ptr(),
                b.rs as isize,
                b.cs as isize,
                if acc { 1.0 } else { 0.0 },
                out.as_mut_ptr(),
                n as isize,
                1,
            )
        }
    }

    /// The three layouts the nets use (a·bᵀ, a·b, aᵀ·b), with and without accumulation, over
    /// the minibatch shapes, ragged tails of rows and columns, and inner sizes past one block.
    #[test]
    fn gives_sgemm_bit_for_bit() {
        let shapes = [
            (64, 15, 64),
            (64, 64, 64),
            (64, 64, 4),
            (64, 64, 1),
            (64, 64, 2),
            (4, 64, 64),
            (64, 64, 15),
            (128, 15, 1024),
            (1024, 128, 256),
            (7, 300, 33),
            (13, 600, 17),
            (1, 1, 1),
            (5, 3, 70),
            (9, 257, 129),
        ];
        for (s, &(m, k, n)) in shapes.iter().enumerate() {
            let x = data(m * k, s as u32);
            let y = data(k * n, s as u32 + 50);
            let layouts = [
                // a[m×k] row-major; b held as [n×k] (a layer's weights): a·bᵀ.
                (View::new(&x, k, 1), View::new(&y, 1, k)),
                // b row-major [k×n]: a·b.
                (View::new(&x, k, 1), View::new(&y, n, 1)),
                // a held as [k×m]: aᵀ·b.
                (View::new(&x, 1, m), View::new(&y, n, 1)),
            ];
            for (l, (a, b)) in layouts.into_iter().enumerate() {
                for acc in [false, true] {
                    let start = data(m * n, s as u32 + 99);
                    let (mut mine, mut theirs) = (start.clone(), start);
                    sgemm(m, k, n, a, b, &mut theirs, acc);
                    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    for build in Build::available() {
                        let mut mine = mine.clone();
                        gemm_on(build, m, k, n, a, b, &mut mine, acc);
                        assert_eq!(
                            bits(&mine),
                            bits(&theirs),
                            "{m}×{k}×{n} layout {l} acc {acc} {build:?}"
                        );
                    }
                    gemm(m, k, n, a, b, &mut mine, acc);
                    assert_eq!(bits(&mine), bits(&theirs), "{m}×{k}×{n} dispatch");
                }
            }
        }
    }

    #[test]
    fn an_empty_inner_dimension_zeroes_or_keeps_the_output() {
        let mut out = vec![3.0; 6];
        let e: [f32; 0] = [];
        let v = View::new(&e, 0, 0);
        gemm(2, 0, 3, v, v, &mut out, true);
        assert_eq!(out, vec![3.0; 6]);
        gemm(2, 0, 3, v, v, &mut out, false);
        assert_eq!(out, vec![0.0; 6]);
    }
}
