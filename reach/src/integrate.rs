//! Time integration of the tube PDE: the sweep that turns a value grid into its rate dV/ds (upwind
//! derivatives → Lax–Friedrichs → min(0, ·)), the CFL-limited step, and TVD (SSP) Runge–Kutta
//! of order 1–3 (Shu–Osher).
//!
//! Parallel over pencils (rows along the last axis); every node's new value depends only on the old
//! grid, so results are bit-identical for any thread count.

use super::derivative::{self, LineScratch, Real, Scheme, HALO};
use super::grid::{Grid, MAX_DIM};
use super::hamiltonian::{tube_rate, Dynamics};
use super::sweep_f32::Kernel;
use super::Error;
use rayon::prelude::*;

/// Where the Lax–Friedrichs dissipation coefficients come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dissipation {
    /// One α per axis, the maximum over the grid (hj_reachability's default).
    Global,
    /// α at each node: less smearing where the dynamics are slow.
    Local,
}

impl Dissipation {
    pub fn name(self) -> &'static str {
        match self {
            Dissipation::Global => "global",
            Dissipation::Local => "local",
        }
    }
}

/// Which value grid the sweep runs on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    /// f64 throughout: the reference.
    F64,
    /// f32 values and derivatives ([`super::sweep_f32`]) where the Hamiltonian is separable by
    /// axis, f64 otherwise; time and the CFL step stay f64.
    F32,
}

impl Precision {
    pub fn name(self) -> &'static str {
        match self {
            Precision::F64 => "f64",
            Precision::F32 => "f32",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    pub scheme: Scheme,
    /// TVD Runge–Kutta order, 1 to 3.
    pub rk_order: u8,
    /// Courant number: dt = cfl / max_x Σ_i α_i(x)/h_i.
    pub cfl: f64,
    pub dissipation: Dissipation,
    pub precision: Precision,
}

impl Default for Settings {
    /// WENO5 + RK3 at CFL 0.75 with global LF: hj_reachability's `SolverSettings.with_accuracy("very_high")`,
    /// in f64 (the reference; `policy reach` runs f32 unless told `--precision f64`).
    fn default() -> Self {
        Settings {
            scheme: Scheme::Weno5,
            rk_order: 3,
            cfl: 0.75,
            dissipation: Dissipation::Global,
            precision: Precision::F64,
        }
    }
}

impl Settings {
    pub fn validate(&self) -> Result<(), Error> {
        if !(1..=3).contains(&self.rk_order) {
            return Err(Error(format!(
                "Runge–Kutta order {} not supported (1, 2 or 3)",
                self.rk_order
            )));
        }
        if !(self.cfl > 0.0 && self.cfl <= 1.0) {
            return Err(Error(format!("CFL number {} must be in (0, 1]", self.cfl)));
        }
        Ok(())
    }
}

/// More steps than this is a mistake in the inputs, not a computation anyone wants to wait for.
const MAX_STEPS: f64 = 1e6;

/// The value grid at s = τ and how it got there.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    pub values: Vec<f64>,
    pub steps: usize,
    /// The CFL step (the last step may be shorter, to land on τ).
    pub dt: f64,
    /// The per-axis dissipation used (global LF) or its grid maximum (local LF).
    pub alpha_max: Vec<f64>,
    /// The precision the sweep ran in (f32 only where asked for and the system is separable).
    pub precision: Precision,
}

struct Sweep<'a, D: Dynamics> {
    grid: &'a Grid,
    dynamics: &'a D,
    settings: Settings,
    /// Global LF coefficients (unused for local LF).
    alpha: [f64; MAX_DIM],
    inv_h: [f64; MAX_DIM],
    /// Node coordinates along the last axis, so the inner loop does not divide.
    last_coords: Vec<f64>,
}

/// Per-task buffers, so the inner loops never allocate.
struct Scratch {
    ghost: [Vec<f64>; 7],
    line: LineScratch,
    minus: Vec<f64>,
    plus: Vec<f64>,
    rate: Vec<f64>,
}

impl Scratch {
    fn new(dim: usize, n: usize) -> Scratch {
        Scratch {
            ghost: std::array::from_fn(|_| vec![0.0; n]),
            line: LineScratch::new(n),
            minus: vec![0.0; dim * n],
            plus: vec![0.0; dim * n],
            rate: vec![0.0; n],
        }
    }
}

/// What a Runge–Kutta stage adds its Euler step to.
#[derive(Clone, Copy)]
pub(super) enum Combine<'a, T> {
    /// out = v + dt·L(v)
    Euler,
    /// out = a·base + b·(v + dt·L(v))
    Slice(&'a [T], T, T),
    /// out = a·out + b·(v + dt·L(v)) in place (the last stage overwrites the step's start)
    Out(T, T),
}

/// One pencil's share of a stage: `o` (nodes `at ..`) from the old values `vin` and their rates.
#[inline(always)]
pub(super) fn combine_into<T: Real>(
    o: &mut [T],
    vin: &[T],
    rate: &[T],
    dt: T,
    at: usize,
    combine: Combine<'_, T>,
) {
    let n = o.len();
    let (vin, rate) = (&vin[..n], &rate[..n]);
    match combine {
        Combine::Euler => {
            for j in 0..n {
                o[j] = vin[j] + dt * rate[j];
            }
        }
        Combine::Slice(b, ca, cb) => {
            let b = &b[at..at + n];
            for j in 0..n {
                o[j] = ca * b[j] + cb * (vin[j] + dt * rate[j]);
            }
        }
        Combine::Out(ca, cb) => {
            for j in 0..n {
                o[j] = ca * o[j] + cb * (vin[j] + dt * rate[j]);
            }
        }
    }
}

/// TVD (Shu–Osher) Runge–Kutta from `v` over τ in CFL steps of `dt`, the last one shorter to land
/// on τ; `stage(v, out, step, combine)` is one stage of either sweep.
pub(super) fn march<T: Real + Default>(
    mut v0: Vec<T>,
    tau: f64,
    dt: f64,
    rk_order: u8,
    stage: impl Fn(&[T], &mut [T], T, Combine<'_, T>),
) -> (Vec<T>, usize) {
    let c = T::of;
    let mut v1 = vec![T::default(); v0.len()];
    let mut v2 = vec![T::default(); if rk_order == 3 { v0.len() } else { 0 }];
    let mut s = 0.0;
    let mut steps = 0;
    // Stop on a relative tolerance so round-off in s never adds a sliver step.
    while s < tau * (1.0 - 1e-12) {
        let step = dt.min(tau - s);
        let h = c(step);
        match rk_order {
            1 => {
                stage(&v0, &mut v1, h, Combine::Euler);
                std::mem::swap(&mut v0, &mut v1);
            }
            2 => {
                stage(&v0, &mut v1, h, Combine::Euler);
                stage(&v1, &mut v0, h, Combine::Out(c(0.5), c(0.5)));
            }
            _ => {
                stage(&v0, &mut v1, h, Combine::Euler);
                stage(&v1, &mut v2, h, Combine::Slice(&v0, c(0.75), c(0.25)));
                stage(&v2, &mut v0, h, Combine::Out(c(1.0 / 3.0), c(2.0 / 3.0)));
            }
        }
        s += step;
        steps += 1;
    }
    (v0, steps)
}

impl<D: Dynamics> Sweep<'_, D> {
    /// dV/ds along one pencil into `s.rate`, with the widest vector instructions the CPU has.
    /// Only the vector width changes (no FMA contraction), so every path gives the same bits.
    fn pencil(&self, v: &[f64], pencil: usize, s: &mut Scratch) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            unsafe { self.pencil_avx2(v, pencil, s) };
            return;
        }
        self.pencil_impl(v, pencil, s)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn pencil_avx2(&self, v: &[f64], pencil: usize, s: &mut Scratch) {
        self.pencil_impl(v, pencil, s)
    }

    #[inline(always)]
    fn pencil_impl(&self, v: &[f64], pencil: usize, s: &mut Scratch) {
        let g = self.grid;
        let d = g.dim();
        let n = g.pencil_len();
        let base = pencil * n;
        let mut idx = [0usize; MAX_DIM];
        g.unravel(base, &mut idx);
        let scheme = self.settings.scheme;

        for a in 0..d - 1 {
            let (na, stride, ia) = (
                g.shape()[a] as isize,
                g.strides()[a] as isize,
                idx[a] as isize,
            );
            let row = |j: isize| {
                let start = (base as isize + (j - ia) * stride) as usize;
                &v[start..start + n]
            };
            for k in 0..7 {
                let j = ia + k as isize - HALO as isize;
                if j < 0 || j >= na {
                    // The same linear extrapolation as `derivative::extend`, a row at a time.
                    let (edge, inner, dist) = if j < 0 {
                        (0, 1, -j)
                    } else {
                        (na - 1, na - 2, j - (na - 1))
                    };
                    let (e, m, dist) = (row(edge), row(inner), dist as f64);
                    for ((gv, ev), mv) in s.ghost[k].iter_mut().zip(e).zip(m) {
                        *gv = ev + dist * (ev - mv);
                    }
                }
            }
            let rows: [&[f64]; 7] = std::array::from_fn(|k| {
                let j = ia + k as isize - HALO as isize;
                if j < 0 || j >= na {
                    &s.ghost[k][..]
                } else {
                    row(j)
                }
            });
            derivative::rows(
                scheme,
                &rows,
                self.inv_h[a],
                &mut s.minus[a * n..(a + 1) * n],
                &mut s.plus[a * n..(a + 1) * n],
            );
        }
        let last = d - 1;
        derivative::line(
            scheme,
            &v[base..base + n],
            self.inv_h[last],
            &mut s.line,
            &mut s.minus[last * n..],
            &mut s.plus[last * n..],
        );

        // A compile-time dimension lets the per-node loop unroll over the axes.
        match d {
            1 => self.rates::<1>(pencil, &idx, s),
            2 => self.rates::<2>(pencil, &idx, s),
            3 => self.rates::<3>(pencil, &idx, s),
            4 => self.rates::<4>(pencil, &idx, s),
            5 => self.rates::<5>(pencil, &idx, s),
            _ => self.rates::<6>(pencil, &idx, s),
        }
    }

    /// The Lax–Friedrichs tube rate at every node of the pencil, from the derivatives in `s`.
    #[inline(always)]
    fn rates<const K: usize>(&self, pencil: usize, idx: &[usize; MAX_DIM], s: &mut Scratch) {
        let g = self.grid;
        let n = g.pencil_len();
        let base = pencil * n;
        let last = K - 1;
        let mut x = [0.0; K];
        for a in 0..last {
            x[a] = g.coord(a, idx[a]);
        }
        let (mut pm, mut pp) = ([0.0; K], [0.0; K]);
        let mut alpha: [f64; K] = std::array::from_fn(|a| self.alpha[a]);
        let local = self.settings.dissipation == Dissipation::Local;
        for j in 0..n {
            x[last] = self.last_coords[j];
            for a in 0..K {
                pm[a] = s.minus[a * n + j];
                pp[a] = s.plus[a * n + j];
            }
            if local {
                self.dynamics.partial_max(base + j, &x, &mut alpha);
            }
            s.rate[j] = tube_rate(self.dynamics, base + j, &x, &pm, &pp, &alpha);
        }
    }

    /// One Runge–Kutta stage: `out` from `v` and the stage's combination.
    fn stage(&self, v: &[f64], out: &mut [f64], dt: f64, combine: Combine<'_, f64>) {
        let n = self.grid.pencil_len();
        let d = self.grid.dim();
        out.par_chunks_mut(n).enumerate().for_each_init(
            || Scratch::new(d, n),
            |s, (pencil, o)| {
                self.pencil(v, pencil, s);
                let vin = &v[pencil * n..(pencil + 1) * n];
                combine_into(o, vin, &s.rate, dt, pencil * n, combine);
            },
        );
    }
}

/// The dissipation per axis (max over the grid) and the CFL step: cfl / max_x Σ α_i(x)/h_i.
fn cfl_step<D: Dynamics>(grid: &Grid, dynamics: &D, settings: &Settings) -> ([f64; MAX_DIM], f64) {
    let d = grid.dim();
    let h = grid.spacing();
    let per_node = |k: usize| {
        let mut x = [0.0; MAX_DIM];
        let mut a = [0.0; MAX_DIM];
        grid.point(k, &mut x);
        dynamics.partial_max(k, &x[..d], &mut a[..d]);
        let speed: f64 = (0..d).map(|i| a[i] / h[i]).sum();
        (a, speed)
    };
    // max is exact and order-free, so this reduction is deterministic.
    let (alpha, max_speed) = (0..grid.len()).into_par_iter().map(per_node).reduce(
        || ([0.0; MAX_DIM], 0.0),
        |(a, s), (b, t)| {
            let mut m = [0.0; MAX_DIM];
            for i in 0..MAX_DIM {
                m[i] = a[i].max(b[i]);
            }
            (m, s.max(t))
        },
    );
    let speed = match settings.dissipation {
        Dissipation::Global => (0..d).map(|i| alpha[i] / h[i]).sum(),
        Dissipation::Local => max_speed,
    };
    let dt = if speed > 0.0 {
        settings.cfl / speed
    } else {
        f64::INFINITY
    };
    (alpha, dt)
}

/// Propagate `initial` (the target set's implicit function, V ≤ 0 inside) backward by `tau`,
/// returning the tube's value function V(·, −τ).
pub fn solve<D: Dynamics>(
    grid: &Grid,
    dynamics: &D,
    initial: &[f64],
    tau: f64,
    settings: Settings,
) -> Result<Solution, Error> {
    settings.validate()?;
    if dynamics.dim() != grid.dim() {
        return Err(Error(format!(
            "dynamics are {}-D, the grid is {}-D",
            dynamics.dim(),
            grid.dim()
        )));
    }
    if initial.len() != grid.len() {
        return Err(Error(format!(
            "initial values have {} entries for {} nodes",
            initial.len(),
            grid.len()
        )));
    }
    if !(tau.is_finite() && tau >= 0.0) {
        return Err(Error(format!("horizon τ = {tau} must be finite and ≥ 0")));
    }
    let (alpha, dt) = cfl_step(grid, dynamics, &settings);
    if tau / dt > MAX_STEPS {
        return Err(Error(format!(
            "τ = {tau} s needs {:.0} steps of {dt:.3e} s; coarsen the grid, shorten τ or slow the dynamics",
            (tau / dt).ceil()
        )));
    }
    if settings.precision == Precision::F32 {
        if let Some(sep) = dynamics.separable() {
            let local =
                (settings.dissipation == Dissipation::Local).then(|| local_alpha(grid, dynamics));
            let kernel = Kernel::new(grid, &sep, settings.scheme, &alpha, local)?;
            let v0 = initial.iter().map(|&x| x as f32).collect();
            let (values, steps) = march(v0, tau, dt, settings.rk_order, |v, o, h, c| {
                kernel.stage(v, o, h, c)
            });
            return Ok(Solution {
                values: values.iter().map(|&x| x as f64).collect(),
                steps,
                dt,
                alpha_max: alpha[..grid.dim()].to_vec(),
                precision: Precision::F32,
            });
        }
    }
    let mut inv_h = [0.0; MAX_DIM];
    for (i, h) in grid.spacing().iter().enumerate() {
        inv_h[i] = 1.0 / h;
    }
    let last = grid.dim() - 1;
    let sweep = Sweep {
        grid,
        dynamics,
        settings,
        alpha,
        inv_h,
        last_coords: (0..grid.pencil_len())
            .map(|j| grid.coord(last, j))
            .collect(),
    };
    let (values, steps) = march(
        initial.to_vec(),
        tau,
        dt,
        settings.rk_order,
        |v, o, h, c| sweep.stage(v, o, h, c),
    );
    Ok(Solution {
        values,
        steps,
        dt,
        alpha_max: alpha[..grid.dim()].to_vec(),
        precision: Precision::F64,
    })
}

/// α_i at every node, axis-major f32, for local Lax–Friedrichs in the f32 sweep.
fn local_alpha<D: Dynamics>(grid: &Grid, dynamics: &D) -> Vec<f32> {
    let (d, n) = (grid.dim(), grid.len());
    let per_node: Vec<[f64; MAX_DIM]> = (0..n)
        .into_par_iter()
        .map(|k| {
            let mut x = [0.0; MAX_DIM];
            let mut a = [0.0; MAX_DIM];
            grid.point(k, &mut x);
            dynamics.partial_max(k, &x[..d], &mut a[..d]);
            a
        })
        .collect();
    let mut out = vec![0.0f32; d * n];
    for (k, a) in per_node.iter().enumerate() {
        for i in 0..d {
            out[i * n + k] = a[i] as f32;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hamiltonian::BoxInputs;
    use crate::sets::ball;

    #[test]
    fn the_step_is_the_cfl_bound_and_lands_on_tau() {
        let grid = Grid::cube(&[0.0, 0.0, 1.0], 1.0, 21).unwrap();
        let dynamics = BoxInputs::new(&[0.5; 3], &[0.1, 0.2, 0.3]).unwrap();
        let v0 = ball(&grid, &[0.0, 0.0, 1.0], 0.3);
        let sol = solve(&grid, &dynamics, &v0, 0.5, Settings::default()).unwrap();
        // α = |u − d| per axis, h = 0.1: dt = 0.75 / ((0.4 + 0.3 + 0.2) / 0.1).
        assert!((sol.dt - 0.75 / 9.0).abs() < 1e-15);
        assert_eq!(sol.steps, 6); // 0.5 / 0.0833 = 6 exactly, no sliver step
        assert_eq!(sol.alpha_max, vec![0.4, 0.3, 0.2]);
        let e = solve(&grid, &dynamics, &v0, 1e6, Settings::default()).unwrap_err();
        assert!(e.0.contains("steps"), "{e}");
    }

    /// The AVX2 build of the sweep and the baseline one must agree bit for bit, or results would
    /// depend on the machine.
    #[test]
    fn vector_width_does_not_change_the_bits() {
        let grid = Grid::new(&[-1.0, -1.0, 0.0], &[1.0, 1.0, 2.0], &[9, 13, 17]).unwrap();
        let v = grid
            .sample(|x| (x[0] * 3.1).sin() + x[1] * x[1] - (x[2] - 1.0).abs() + 0.3 * x[0] * x[2]);
        let dynamics = BoxInputs::new(&[0.5; 3], &[0.1, 0.2, 0.3]).unwrap();
        for scheme in [Scheme::Weno5, Scheme::Eno2] {
            let settings = Settings {
                scheme,
                ..Settings::default()
            };
            let (alpha, _) = cfl_step(&grid, &dynamics, &settings);
            let mut inv_h = [0.0; MAX_DIM];
            for (i, h) in grid.spacing().iter().enumerate() {
                inv_h[i] = 1.0 / h;
            }
            let sweep = Sweep {
                grid: &grid,
                dynamics: &dynamics,
                settings,
                alpha,
                inv_h,
                last_coords: (0..17).map(|j| grid.coord(2, j)).collect(),
            };
            let (mut a, mut b) = (Scratch::new(3, 17), Scratch::new(3, 17));
            for p in 0..grid.pencils() {
                sweep.pencil(&v, p, &mut a);
                sweep.pencil_impl(&v, p, &mut b);
                assert!(a
                    .rate
                    .iter()
                    .zip(&b.rate)
                    .all(|(x, y)| x.to_bits() == y.to_bits()));
                assert!(a
                    .minus
                    .iter()
                    .zip(&b.minus)
                    .all(|(x, y)| x.to_bits() == y.to_bits()));
                assert!(a
                    .plus
                    .iter()
                    .zip(&b.plus)
                    .all(|(x, y)| x.to_bits() == y.to_bits()));
            }
        }
    }
}
