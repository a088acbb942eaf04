//! Upwind one-sided spatial derivatives (left D⁻ and right D⁺) of a grid function: second-order ENO
//! and fifth-order WENO (Jiang–Peng weights in the Osher–Fedkiw form), with extrapolating boundaries
//! (ghost nodes continue the slope of the last cell, as hj_reachability's `extrapolate`: a signed
//! distance leaving the box keeps growing instead of being bent back, so the boundary never
//! invents a target).
//!
//! Two entry points, one per memory layout: `line` for a contiguous line (the last axis), where
//! neighbouring nodes share smoothness indicators, and `rows` for seven parallel rows (any other
//! axis), where the loop runs across the rows and vectorises.

/// Which upwind reconstruction the solver uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scheme {
    Eno2,
    Weno5,
}

impl Scheme {
    pub fn name(self) -> &'static str {
        match self {
            Scheme::Eno2 => "eno2",
            Scheme::Weno5 => "weno5",
        }
    }
}

/// Nodes each side of a point the widest scheme reads.
pub const HALO: usize = 3;

/// The float types the sweeps run in: f64 (the reference) and f32 (the fast path).
pub trait Real:
    Copy
    + PartialOrd
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
    + std::ops::Neg<Output = Self>
{
    fn of(x: f64) -> Self;
    /// WENO5's (factor on the smoothness indicators, ε) given the largest squared difference m.
    /// f64 keeps the indicators as they are with Osher–Fedkiw's ε = 1e-6·m; f32 divides them
    /// by m first (the weights are homogeneous of degree zero in the indicators and ε, so they do
    /// not change) to keep their products clear of f32's overflow and underflow whatever the
    /// units of V.
    fn weno_scale(m: Self) -> (Self, Self);
}

impl Real for f64 {
    #[inline(always)]
    fn of(x: f64) -> f64 {
        x
    }
    #[inline(always)]
    fn weno_scale(m: f64) -> (f64, f64) {
        // The floor keeps flat data (m = 0) from 0/0: the products of three (ε + S)² must not
        // underflow, so not below ~1e-75; against 1e-6·m it is invisible for any m above 1e-38.
        (1.0, 1e-6 * m + 1e-60)
    }
}

impl Real for f32 {
    #[inline(always)]
    fn of(x: f64) -> f32 {
        x as f32
    }
    #[inline(always)]
    fn weno_scale(m: f32) -> (f32, f32) {
        (1.0 / (m + 1e-30), 1e-6)
    }
}

#[inline(always)]
pub fn max2<T: Real>(a: T, b: T) -> T {
    // Plain comparison (not f64::max) so the loop compiles to packed max instructions.
    if a > b {
        a
    } else {
        b
    }
}

#[inline(always)]
pub fn min_abs<T: Real>(a: T, b: T) -> T {
    let abs = |x: T| if x < T::of(0.0) { -x } else { x };
    if abs(a) <= abs(b) {
        a
    } else {
        b
    }
}

/// WENO5 at the interface between nodes i and i+1, from the five first differences
/// `w = [d(i−3/2), d(i−1/2), d(i+1/2), d(i+3/2), d(i+5/2)]` (already divided by h).
/// Returns `(D⁻ at node i+1, D⁺ at node i)`: both read the same five differences, mirrored, so
/// they share the three smoothness indicators.
#[inline(always)]
pub fn weno5_interface(w: [f64; 5]) -> (f64, f64) {
    weno5(w)
}

/// [`weno5_interface`] in either precision.
#[inline(always)]
pub fn weno5<T: Real>(w: [T; 5]) -> (T, T) {
    let c = T::of;
    let [w0, w1, w2, w3, w4] = w;
    // Osher–Fedkiw's scale-aware epsilon keeps the weights meaningful whatever the value units.
    let m = max2(
        max2(max2(w0 * w0, w1 * w1), max2(w2 * w2, w3 * w3)),
        w4 * w4,
    );
    let (scale, eps) = T::weno_scale(m);
    let a = w0 - c(2.0) * w1 + w2;
    let b = w0 - c(4.0) * w1 + c(3.0) * w2;
    let s1 = (c(13.0 / 12.0) * a * a + c(0.25) * b * b) * scale;
    let a = w1 - c(2.0) * w2 + w3;
    let b = w1 - w3;
    let s2 = (c(13.0 / 12.0) * a * a + c(0.25) * b * b) * scale;
    let a = w2 - c(2.0) * w3 + w4;
    let b = c(3.0) * w2 - c(4.0) * w3 + w4;
    let s3 = (c(13.0 / 12.0) * a * a + c(0.25) * b * b) * scale;
    let q1 = (s1 + eps) * (s1 + eps);
    let q2 = (s2 + eps) * (s2 + eps);
    let q3 = (s3 + eps) * (s3 + eps);
    // α_k = γ_k / q_k, multiplied through by q1·q2·q3: one division per derivative instead of four.
    let q12 = q1 * q2;
    let q13 = q1 * q3;
    let q23 = q2 * q3;

    // Left-biased at i+1: stencils (w0,w1,w2), (w1,w2,w3), (w2,w3,w4), linear weights 0.1, 0.6, 0.3.
    let p1 = w0 * c(1.0 / 3.0) - w1 * c(7.0 / 6.0) + w2 * c(11.0 / 6.0);
    let p2 = -w1 * c(1.0 / 6.0) + w2 * c(5.0 / 6.0) + w3 * c(1.0 / 3.0);
    let p3 = w2 * c(1.0 / 3.0) + w3 * c(5.0 / 6.0) - w4 * c(1.0 / 6.0);
    let a1 = c(0.1) * q23;
    let a2 = c(0.6) * q13;
    let a3 = c(0.3) * q12;
    let minus = (a1 * p1 + a2 * p2 + a3 * p3) / (a1 + a2 + a3);

    // Right-biased at i: the mirror image, (w4,w3,w2) with S3, (w3,w2,w1) with S2, (w2,w1,w0) with S1.
    let r1 = w4 * c(1.0 / 3.0) - w3 * c(7.0 / 6.0) + w2 * c(11.0 / 6.0);
    let r2 = -w3 * c(1.0 / 6.0) + w2 * c(5.0 / 6.0) + w1 * c(1.0 / 3.0);
    let r3 = w2 * c(1.0 / 3.0) + w1 * c(5.0 / 6.0) - w0 * c(1.0 / 6.0);
    let b1 = c(0.1) * q12;
    let b2 = c(0.6) * q13;
    let b3 = c(0.3) * q23;
    let plus = (b1 * r1 + b2 * r2 + b3 * r3) / (b1 + b2 + b3);
    (minus, plus)
}

/// `(D⁻, D⁺)` at the centre of seven consecutive values `v[0..7]` (node i is `v[3]`).
#[inline(always)]
pub fn pair(scheme: Scheme, v: [f64; 7], inv_h: f64) -> (f64, f64) {
    let d = |k: usize| (v[k + 1] - v[k]) * inv_h; // d(i − 5/2 + k)
    match scheme {
        Scheme::Weno5 => {
            let minus = weno5_interface([d(0), d(1), d(2), d(3), d(4)]).0;
            let plus = weno5_interface([d(1), d(2), d(3), d(4), d(5)]).1;
            (minus, plus)
        }
        Scheme::Eno2 => eno2([d(1), d(2), d(3), d(4)]),
    }
}

/// ENO2 from `[d(i−3/2), d(i−1/2), d(i+1/2), d(i+3/2)]`: the first difference on the upwind side
/// plus half the smaller second difference.
#[inline(always)]
fn eno2(d: [f64; 4]) -> (f64, f64) {
    let minus = d[1] + 0.5 * min_abs(d[1] - d[0], d[2] - d[1]);
    let plus = d[2] - 0.5 * min_abs(d[2] - d[1], d[3] - d[2]);
    (minus, plus)
}

/// Linear extrapolation: the ghost k nodes past a boundary node b is v(b) + k·(v(b) − v(b ∓ 1)).
#[inline]
pub fn extend(line: &[f64], ext: &mut [f64]) {
    let n = line.len();
    debug_assert!(n >= 2 && ext.len() == n + 2 * HALO);
    ext[HALO..HALO + n].copy_from_slice(line);
    let (s0, s1) = (line[0] - line[1], line[n - 1] - line[n - 2]);
    for k in 1..=HALO {
        ext[HALO - k] = line[0] + k as f64 * s0;
        ext[HALO + n - 1 + k] = line[n - 1] + k as f64 * s1;
    }
}

/// Scratch for [`line`], sized for lines of up to `n` nodes.
pub struct LineScratch {
    ext: Vec<f64>,
    diff: Vec<f64>,
    at_minus: Vec<f64>,
    at_plus: Vec<f64>,
}

impl LineScratch {
    pub fn new(n: usize) -> LineScratch {
        LineScratch {
            ext: vec![0.0; n + 2 * HALO],
            diff: vec![0.0; n + 2 * HALO - 1],
            at_minus: vec![0.0; n + 1],
            at_plus: vec![0.0; n + 1],
        }
    }
}

/// Left and right derivatives along one contiguous line.
#[inline(always)]
pub fn line(
    scheme: Scheme,
    v: &[f64],
    inv_h: f64,
    s: &mut LineScratch,
    minus: &mut [f64],
    plus: &mut [f64],
) {
    let n = v.len();
    let ext = &mut s.ext[..n + 2 * HALO];
    extend(v, ext);
    let diff = &mut s.diff[..n + 5];
    for (j, d) in diff.iter_mut().enumerate() {
        *d = (ext[j + 1] - ext[j]) * inv_h; // d(j − 3 + 1/2)
    }
    let (minus, plus) = (&mut minus[..n], &mut plus[..n]);
    match scheme {
        Scheme::Weno5 => {
            // Interface between nodes i−1 and i, for i = 0..=n, reads diff[i ..= i+4]; every
            // interface is computed once and serves both neighbours. No branches in the loop, so it
            // vectorises.
            let (am, ap) = (&mut s.at_minus[..n + 1], &mut s.at_plus[..n + 1]);
            // (An exclusive range: `0..=n` defeats the loop vectoriser.)
            for i in 0..n + 1 {
                let w = [diff[i], diff[i + 1], diff[i + 2], diff[i + 3], diff[i + 4]];
                let (m, p) = weno5_interface(w);
                am[i] = m;
                ap[i] = p;
            }
            minus.copy_from_slice(&am[..n]);
            plus.copy_from_slice(&ap[1..]);
        }
        Scheme::Eno2 => {
            for i in 0..n {
                let (m, p) = eno2([diff[i + 1], diff[i + 2], diff[i + 3], diff[i + 4]]);
                minus[i] = m;
                plus[i] = p;
            }
        }
    }
}

/// Derivatives across seven parallel rows: `rows[k][j]` is node `i − 3 + k` along the axis for the
/// j-th point of the pencil; results go to `minus[j]`, `plus[j]`.
#[inline(always)]
pub fn rows(scheme: Scheme, rows: &[&[f64]; 7], inv_h: f64, minus: &mut [f64], plus: &mut [f64]) {
    let n = minus.len();
    let r: [&[f64]; 7] = std::array::from_fn(|k| &rows[k][..n]);
    let plus = &mut plus[..n];
    match scheme {
        Scheme::Weno5 => {
            for j in 0..n {
                let v = [
                    r[0][j], r[1][j], r[2][j], r[3][j], r[4][j], r[5][j], r[6][j],
                ];
                let (m, p) = pair(Scheme::Weno5, v, inv_h);
                minus[j] = m;
                plus[j] = p;
            }
        }
        Scheme::Eno2 => {
            for j in 0..n {
                let v = [
                    r[0][j], r[1][j], r[2][j], r[3][j], r[4][j], r[5][j], r[6][j],
                ];
                let (m, p) = pair(Scheme::Eno2, v, inv_h);
                minus[j] = m;
                plus[j] = p;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line_derivs(scheme: Scheme, v: &[f64], h: f64) -> (Vec<f64>, Vec<f64>) {
        let n = v.len();
        let mut s = LineScratch::new(n);
        let (mut m, mut p) = (vec![0.0; n], vec![0.0; n]);
        line(scheme, v, 1.0 / h, &mut s, &mut m, &mut p);
        (m, p)
    }

    #[test]
    fn linear_functions_are_exact_up_to_the_boundary() {
        for scheme in [Scheme::Eno2, Scheme::Weno5] {
            let h = 0.1;
            let v: Vec<f64> = (0..9).map(|i| 3.0 - 2.5 * (i as f64 * h)).collect();
            let (m, p) = line_derivs(scheme, &v, h);
            for i in 0..9 {
                assert!((m[i] + 2.5).abs() < 1e-12, "{scheme:?} {i} {}", m[i]);
                assert!((p[i] + 2.5).abs() < 1e-12, "{scheme:?} {i} {}", p[i]);
            }
        }
    }

    #[test]
    fn eno2_is_exact_for_quadratics_inside() {
        let h = 0.25;
        let v: Vec<f64> = (0..12).map(|i| (i as f64 * h).powi(2)).collect();
        let (m, p) = line_derivs(Scheme::Eno2, &v, h);
        for i in 2..10 {
            let exact = 2.0 * i as f64 * h;
            assert!((m[i] - exact).abs() < 1e-12 && (p[i] - exact).abs() < 1e-12);
        }
    }

    /// Max interior error of both one-sided derivatives of sin on [0, 2].
    fn sin_error(scheme: Scheme, n: usize) -> f64 {
        let h = 2.0 / (n - 1) as f64;
        let v: Vec<f64> = (0..n).map(|i| (i as f64 * h).sin()).collect();
        let (m, p) = line_derivs(scheme, &v, h);
        (4..n - 4)
            .map(|i| {
                let exact = (i as f64 * h).cos();
                (m[i] - exact).abs().max((p[i] - exact).abs())
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn orders_of_accuracy_on_a_smooth_function() {
        let order = |s| (sin_error(s, 41) / sin_error(s, 81)).log2();
        let (o2, o5) = (order(Scheme::Eno2), order(Scheme::Weno5));
        println!("observed order: eno2 {o2:.2}, weno5 {o5:.2}");
        assert!(o2 > 1.7, "eno2 order {o2}");
        assert!(o5 > 4.0, "weno5 order {o5}");
    }

    #[test]
    fn upwind_sides_see_a_kink_from_their_own_side() {
        // |x| with the kink at node 10: left of it both sides give −1, right of it +1, and at the kink
        // D⁻ = −1, D⁺ = +1 (no smearing across the kink, which is what lets LF pick the right side).
        let h = 0.1;
        let v: Vec<f64> = (0..21).map(|i| ((i as f64 - 10.0) * h).abs()).collect();
        for scheme in [Scheme::Eno2, Scheme::Weno5] {
            let (m, p) = line_derivs(scheme, &v, h);
            assert!((m[10] + 1.0).abs() < 1e-9 && (p[10] - 1.0).abs() < 1e-9);
            assert!((m[3] + 1.0).abs() < 1e-9 && (p[17] - 1.0).abs() < 1e-9);
            assert!((p[5] + 1.0).abs() < 1e-3 && (m[15] - 1.0).abs() < 1e-3);
        }
    }

    #[test]
    fn rows_agree_with_lines() {
        let h = 0.07;
        let f = |i: i64| ((i as f64) * h * 1.3).sin() + (i as f64 * h).powi(3);
        let n = 15;
        let v: Vec<f64> = (0..n).map(|i| f(i as i64)).collect();
        for scheme in [Scheme::Eno2, Scheme::Weno5] {
            let (m, p) = line_derivs(scheme, &v, h);
            // Node 7 as the centre of seven one-element rows.
            let rows_data: Vec<Vec<f64>> = (4..11).map(|i| vec![v[i]]).collect();
            let r: [&[f64]; 7] = std::array::from_fn(|k| rows_data[k].as_slice());
            let (mut mm, mut pp) = ([0.0], [0.0]);
            rows(scheme, &r, 1.0 / h, &mut mm, &mut pp);
            assert!((mm[0] - m[7]).abs() < 1e-12 && (pp[0] - p[7]).abs() < 1e-12);
        }
    }
}
