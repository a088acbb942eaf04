//! The single-precision sweep: the tube PDE of [`super::integrate`] (the same upwind schemes,
//! Lax–Friedrichs dissipation, min(0, ·) and TVD Runge–Kutta) on an f32 value grid, for the
//! Hamiltonians that are sums of one term per axis, H = Σ_i c_i(x)·p_i + b_i·|p_i| — the paper's
//! box system and every state-feedback control field.
//!
//! Where the time goes and what this path does about it (the f64 sweep stays the reference):
//! - f32 halves the memory traffic and doubles the lanes per vector instruction; the grid's
//!   values (signed distances of a few metres, resolved to centimetres) lose nothing that the
//!   discretisation has not already lost (tests: volume against the closed form, and against the
//!   f64 path);
//! - every interface's reconstruction is computed once and serves both of its nodes: along the
//!   contiguous axis within a line (as the f64 sweep does), and along the other axes by carrying
//!   the interface's left derivative to the next node in a rolling buffer. Three WENO
//!   reconstructions per node in 3-D instead of five;
//! - the Hamiltonian is accumulated axis by axis, so no per-axis derivative arrays are kept;
//! - the work is split into slabs of whole planes along the first axis; which slab a node lands in
//!   does not change its bits (each reconstruction is a pure function of its stencil), so results
//!   are the same for any thread count;
//! - the kernels are compiled for AVX-512 and AVX2 as well as the baseline and picked at run time;
//!   only the vector width changes (no FMA contraction), so every path gives the same bits.

use super::derivative::{min_abs, weno5, Scheme, HALO};
use super::grid::{Grid, MAX_DIM};
use super::integrate::{combine_into, Combine};
use super::Error;
use rayon::prelude::*;

/// H(x, p) = Σ_i c_i(x)·p_i + b_i·|p_i|: what the single-precision sweep needs of a system.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Separable<'a> {
    /// b_i, the coefficient of |p_i|.
    pub abs_coef: [f64; MAX_DIM],
    /// c_i(x) at every node, node-major (`dim` per node); `None` for c = 0.
    pub linear: Option<&'a [f64]>,
}

/// Planes per parallel task: large enough that the extra reconstruction at a slab's first plane
/// costs little, small enough for the two cores to share a 101³ grid evenly.
const SLAB: usize = 8;

/// ENO2 at the interface between nodes i and i+1 from [d(i−1/2), d(i+1/2), d(i+3/2)]:
/// (D⁻ at node i+1, D⁺ at node i).
#[inline(always)]
fn eno2(w: [f32; 3]) -> (f32, f32) {
    let c = 0.5 * min_abs(w[1] - w[0], w[2] - w[1]);
    (w[1] + c, w[1] - c)
}

/// Nodes left of an interface its reconstruction reads (the widest scheme).
const LEFT: usize = HALO - 1;
/// Rows one interface reads: nodes i − 2 ..= i + 3.
const ROWS: usize = 2 * HALO;

/// The sweep's constants, in f32.
pub(super) struct Kernel {
    dim: usize,
    shape: [usize; MAX_DIM],
    strides: [usize; MAX_DIM],
    inv_h: [f32; MAX_DIM],
    abs_coef: [f32; MAX_DIM],
    /// c_i at every node, axis-major (`linear[a·N + k]`), when the system has a linear part.
    linear: Option<Vec<f32>>,
    /// Global Lax–Friedrichs coefficients.
    alpha: [f32; MAX_DIM],
    /// Local Lax–Friedrichs coefficients, axis-major like `linear`.
    alpha_field: Option<Vec<f32>>,
    scheme: Scheme,
}

/// Per-task buffers.
struct Scratch {
    /// Per non-last axis a: the D⁻ carried to the next node along a, indexed by the node's offset
    /// within one step of axis a (`strides[a]` entries).
    pending: Vec<Vec<f32>>,
    ghost: [Vec<f32>; ROWS],
    minus: Vec<f32>,
    plus: Vec<f32>,
    ham: Vec<f32>,
    ext: Vec<f32>,
    diff: Vec<f32>,
    at_minus: Vec<f32>,
    at_plus: Vec<f32>,
}

impl Kernel {
    /// The kernel for `grid`; `alpha` (global) or `alpha_field` (local, node-major f64 as
    /// `Dynamics::partial_max` gives it) set the dissipation.
    pub(super) fn new(
        grid: &Grid,
        sep: &Separable<'_>,
        scheme: Scheme,
        alpha: &[f64; MAX_DIM],
        alpha_field: Option<Vec<f32>>,
    ) -> Result<Kernel, Error> {
        let d = grid.dim();
        let n = grid.len();
        let mut k = Kernel {
            dim: d,
            shape: [1; MAX_DIM],
            strides: [0; MAX_DIM],
            inv_h: [0.0; MAX_DIM],
            abs_coef: [0.0; MAX_DIM],
            linear: None,
            alpha: [0.0; MAX_DIM],
            alpha_field,
            scheme,
        };
        for a in 0..d {
            k.shape[a] = grid.shape()[a];
            k.strides[a] = grid.strides()[a];
            k.inv_h[a] = (1.0 / grid.spacing()[a]) as f32;
            k.abs_coef[a] = sep.abs_coef[a] as f32;
            k.alpha[a] = alpha[a] as f32;
        }
        if let Some(c) = sep.linear {
            if c.len() != n * d {
                return Err(Error(format!(
                    "linear coefficients have {} entries for {n} nodes × {d}",
                    c.len()
                )));
            }
            let mut t = vec![0.0f32; n * d];
            for (node, cs) in c.chunks_exact(d).enumerate() {
                for a in 0..d {
                    t[a * n + node] = cs[a] as f32;
                }
            }
            k.linear = Some(t);
        }
        Ok(k)
    }

    fn scratch(&self) -> Scratch {
        let n = self.shape[self.dim - 1];
        Scratch {
            pending: (0..self.dim - 1)
                .map(|a| vec![0.0; self.strides[a]])
                .collect(),
            ghost: std::array::from_fn(|_| vec![0.0; n]),
            minus: vec![0.0; n],
            plus: vec![0.0; n],
            ham: vec![0.0; n],
            ext: vec![0.0; n + 2 * HALO],
            diff: vec![0.0; n + 2 * HALO - 1],
            at_minus: vec![0.0; n + 1],
            at_plus: vec![0.0; n + 1],
        }
    }

    /// One Runge–Kutta stage over the whole grid: `out` from `v`.
    pub(super) fn stage(&self, v: &[f32], out: &mut [f32], dt: f32, combine: Combine<'_, f32>) {
        let d = self.dim;
        let plane = if d == 1 { v.len() } else { self.strides[0] };
        out.par_chunks_mut(SLAB * plane).enumerate().for_each_init(
            || self.scratch(),
            |s, (slab, o)| {
                let first = slab * SLAB * plane;
                self.slab(v, o, first, dt, combine, s);
            },
        );
    }

    fn slab(
        &self,
        v: &[f32],
        out: &mut [f32],
        first: usize,
        dt: f32,
        combine: Combine<'_, f32>,
        s: &mut Scratch,
    ) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU has AVX-512F, checked just above.
                unsafe { self.slab_avx512(v, out, first, dt, combine, s) };
                return;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2, checked just above.
                unsafe { self.slab_avx2(v, out, first, dt, combine, s) };
                return;
            }
        }
        self.slab_impl(v, out, first, dt, combine, s)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn slab_avx512(
        &self,
        v: &[f32],
        out: &mut [f32],
        first: usize,
        dt: f32,
        combine: Combine<'_, f32>,
        s: &mut Scratch,
    ) {
        self.slab_impl(v, out, first, dt, combine, s)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn slab_avx2(
        &self,
        v: &[f32],
        out: &mut [f32],
        first: usize,
        dt: f32,
        combine: Combine<'_, f32>,
        s: &mut Scratch,
    ) {
        self.slab_impl(v, out, first, dt, combine, s)
    }

    /// The nodes `first .. first + out.len()` (whole planes of the first axis, or the whole line
    /// in 1-D), pencil by pencil in memory order.
    #[inline(always)]
    fn slab_impl(
        &self,
        v: &[f32],
        out: &mut [f32],
        first: usize,
        dt: f32,
        combine: Combine<'_, f32>,
        s: &mut Scratch,
    ) {
        let d = self.dim;
        let n = self.shape[d - 1];
        let mut idx = [0usize; MAX_DIM];
        for (p, o) in out.chunks_exact_mut(n).enumerate() {
            let base = first + p * n;
            let mut rest = base;
            for a in (0..d).rev() {
                idx[a] = rest % self.shape[a];
                rest /= self.shape[a];
            }
            s.ham.fill(0.0);
            for a in 0..d - 1 {
                // The first node of this task along axis a has no carried D⁻.
                let fresh = idx[a] == 0 || (a == 0 && base < first + self.strides[0]);
                self.row_axis(v, base, a, idx[a], fresh, s);
                self.accumulate(a, base, s);
            }
            self.line_axis(&v[base..base + n], s);
            self.accumulate(d - 1, base, s);
            for h in &mut s.ham[..n] {
                *h = h.min(0.0);
            }
            combine_into(o, &v[base..base + n], &s.ham, dt, base, combine);
        }
    }

    /// The row of nodes `i` along axis `a` for the pencil at `base` (whose index on `a` is `ia`),
    /// with ghost rows extrapolated linearly past the edges.
    #[inline(always)]
    fn rows<'v>(
        &self,
        v: &'v [f32],
        base: usize,
        a: usize,
        ia: usize,
        first: isize,
        ghost: &'v mut [Vec<f32>; ROWS],
    ) -> [&'v [f32]; ROWS] {
        let n = self.shape[self.dim - 1];
        let (na, stride) = (self.shape[a] as isize, self.strides[a] as isize);
        let row = |j: isize| {
            let start = (base as isize + (j - ia as isize) * stride) as usize;
            &v[start..start + n]
        };
        for (k, g) in ghost.iter_mut().enumerate() {
            let j = first + k as isize;
            if j < 0 || j >= na {
                let (edge, inner, dist) = if j < 0 {
                    (0, 1, -j)
                } else {
                    (na - 1, na - 2, j - (na - 1))
                };
                let (e, m, dist) = (row(edge), row(inner), dist as f32);
                for ((gv, ev), mv) in g.iter_mut().zip(e).zip(m) {
                    *gv = ev + dist * (ev - mv);
                }
            }
        }
        let ghost: &'v [Vec<f32>; ROWS] = ghost;
        std::array::from_fn(|k| {
            let j = first + k as isize;
            if j < 0 || j >= na {
                &ghost[k][..]
            } else {
                row(j)
            }
        })
    }

    /// Reconstruct across the interface between the rows `r[LEFT]` and `r[LEFT + 1]`:
    /// (D⁻ right of it, D⁺ left of it) into (`right_minus`, `left_plus`).
    #[inline(always)]
    fn interface(
        &self,
        r: &[&[f32]; ROWS],
        inv_h: f32,
        right_minus: &mut [f32],
        left_plus: &mut [f32],
    ) {
        let n = right_minus.len();
        let r: [&[f32]; ROWS] = std::array::from_fn(|k| &r[k][..n]);
        let left_plus = &mut left_plus[..n];
        let d = |k: usize, j: usize| (r[k + 1][j] - r[k][j]) * inv_h;
        match self.scheme {
            Scheme::Weno5 => {
                for j in 0..n {
                    (right_minus[j], left_plus[j]) =
                        weno5([d(0, j), d(1, j), d(2, j), d(3, j), d(4, j)]);
                }
            }
            Scheme::Eno2 => {
                for j in 0..n {
                    (right_minus[j], left_plus[j]) = eno2([d(1, j), d(2, j), d(3, j)]);
                }
            }
        }
    }

    /// D⁻ and D⁺ along a non-contiguous axis `a` into `s.minus`, `s.plus`: D⁻ carried from the
    /// previous node along `a` (or reconstructed when `fresh`), D⁺ from the interface to the next
    /// node, whose D⁻ is carried on.
    #[inline(always)]
    fn row_axis(&self, v: &[f32], base: usize, a: usize, ia: usize, fresh: bool, s: &mut Scratch) {
        let n = self.shape[self.dim - 1];
        let inv_h = self.inv_h[a];
        let slot = base % self.strides[a];
        let ia_s = ia as isize;
        if fresh {
            let r = self.rows(v, base, a, ia, ia_s - 1 - LEFT as isize, &mut s.ghost);
            // The interface between ia − 1 and ia: its D⁻ is this node's; its D⁺ is not needed.
            self.interface(&r, inv_h, &mut s.minus, &mut s.plus);
        } else {
            s.minus[..n].copy_from_slice(&s.pending[a][slot..slot + n]);
        }
        let r = self.rows(v, base, a, ia, ia_s - LEFT as isize, &mut s.ghost);
        let pending = &mut s.pending[a][slot..slot + n];
        self.interface(&r, inv_h, pending, &mut s.plus);
    }

    /// D⁻ and D⁺ along the contiguous last axis into `s.minus`, `s.plus`: every interface of the
    /// line once (as `derivative::line`).
    #[inline(always)]
    fn line_axis(&self, line: &[f32], s: &mut Scratch) {
        let n = line.len();
        let inv_h = self.inv_h[self.dim - 1];
        let ext = &mut s.ext[..n + 2 * HALO];
        ext[HALO..HALO + n].copy_from_slice(line);
        let (s0, s1) = (line[0] - line[1], line[n - 1] - line[n - 2]);
        for k in 1..=HALO {
            ext[HALO - k] = line[0] + k as f32 * s0;
            ext[HALO + n - 1 + k] = line[n - 1] + k as f32 * s1;
        }
        let diff = &mut s.diff[..n + 5];
        for (j, dv) in diff.iter_mut().enumerate() {
            *dv = (ext[j + 1] - ext[j]) * inv_h;
        }
        let (am, ap) = (&mut s.at_minus[..n + 1], &mut s.at_plus[..n + 1]);
        match self.scheme {
            Scheme::Weno5 => {
                for i in 0..n + 1 {
                    let (m, p) =
                        weno5([diff[i], diff[i + 1], diff[i + 2], diff[i + 3], diff[i + 4]]);
                    am[i] = m;
                    ap[i] = p;
                }
            }
            Scheme::Eno2 => {
                for i in 0..n + 1 {
                    let (m, p) = eno2([diff[i + 1], diff[i + 2], diff[i + 3]]);
                    am[i] = m;
                    ap[i] = p;
                }
            }
        }
        s.minus[..n].copy_from_slice(&am[..n]);
        s.plus[..n].copy_from_slice(&ap[1..]);
    }

    /// Add axis `a`'s share of the Lax–Friedrichs Hamiltonian to `s.ham`:
    /// c·p̄ + b·|p̄| + α·(p⁺ − p⁻)/2 with p̄ = (p⁻ + p⁺)/2.
    #[inline(always)]
    fn accumulate(&self, a: usize, base: usize, s: &mut Scratch) {
        let n = self.shape[self.dim - 1];
        let total: usize = self.shape[..self.dim].iter().product();
        let (ham, m, p) = (&mut s.ham[..n], &s.minus[..n], &s.plus[..n]);
        let b = self.abs_coef[a];
        let at = a * total + base;
        let linear = self.linear.as_ref().map(|f| &f[at..at + n]);
        let alpha_field = self.alpha_field.as_ref().map(|f| &f[at..at + n]);
        let al = self.alpha[a];
        // The two options are loop-invariant: the compiler unswitches them into four loops.
        for j in 0..n {
            let pb = 0.5 * (m[j] + p[j]);
            let lin = match linear {
                Some(c) => c[j] * pb,
                None => 0.0,
            };
            let al = match alpha_field {
                Some(f) => f[j],
                None => al,
            };
            ham[j] += lin + b * pb.abs() + al * 0.5 * (p[j] - m[j]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hamiltonian::{BoxInputs, Dynamics};

    /// The reference interface in f64 against this one: same reconstruction, f32 round-off only,
    /// over differences of very different magnitudes (the rescaling must not change the weights).
    #[test]
    fn weno5_matches_the_f64_reconstruction() {
        for scale in [1e-12, 1e-3, 1.0, 1e4] {
            for k in 0..200 {
                let w64: [f64; 5] = std::array::from_fn(|i| {
                    scale * ((k * 7 + i * 13) as f64 * 0.37).sin() * (1.0 + (k % 3) as f64)
                });
                let (m64, p64) = crate::derivative::weno5_interface(w64);
                let (m32, p32) = weno5(w64.map(|x| x as f32));
                let tol = 3e-5 * scale;
                assert!(
                    (m32 as f64 - m64).abs() <= tol && (p32 as f64 - p64).abs() <= tol,
                    "scale {scale}, {w64:?}: ({m32}, {p32}) vs ({m64}, {p64})"
                );
            }
        }
        // All-zero differences (a flat region) give zero, not NaN, in either precision.
        assert_eq!(weno5([0.0f32; 5]), (0.0, 0.0));
        assert_eq!(weno5([0.0f64; 5]), (0.0, 0.0));
    }

    /// The AVX-512 or AVX2 build of the slab kernel and the baseline one agree bit for bit.
    #[test]
    fn vector_width_does_not_change_the_bits() {
        let grid = Grid::new(&[-1.0, -1.0, 0.0], &[1.0, 1.0, 2.0], &[19, 13, 17]).unwrap();
        let v: Vec<f32> = grid
            .sample(|x| (x[0] * 3.1).sin() + x[1] * x[1] - (x[2] - 1.0).abs() + 0.3 * x[0] * x[2])
            .iter()
            .map(|&x| x as f32)
            .collect();
        let dynamics = BoxInputs::new(&[0.5; 3], &[0.1, 0.2, 0.3]).unwrap();
        let sep = dynamics.separable().unwrap();
        for scheme in [Scheme::Weno5, Scheme::Eno2] {
            let k =
                Kernel::new(&grid, &sep, scheme, &[0.4, 0.3, 0.2, 0.0, 0.0, 0.0], None).unwrap();
            let (mut dispatched, mut baseline) = (vec![0.0; v.len()], vec![0.0; v.len()]);
            let plane = grid.strides()[0];
            let (mut s1, mut s2) = (k.scratch(), k.scratch());
            for (slab, (o1, o2)) in dispatched
                .chunks_mut(SLAB * plane)
                .zip(baseline.chunks_mut(SLAB * plane))
                .enumerate()
            {
                let first = slab * SLAB * plane;
                k.slab(&v, o1, first, 0.01, Combine::Euler, &mut s1);
                k.slab_impl(&v, o2, first, 0.01, Combine::Euler, &mut s2);
            }
            assert!(dispatched
                .iter()
                .zip(&baseline)
                .all(|(x, y)| x.to_bits() == y.to_bits()));
            assert!(dispatched.iter().zip(&v).any(|(x, y)| x != y));
        }
    }
}
