//! The Hamiltonian H(x, p) = min_u max_d p·f(x, u, d) of the systems we analyse, and the
//! Lax–Friedrichs numerical Hamiltonian built from the upwind derivatives.
//!
//! Two systems: [`BoxInputs`], the paper's ẋ = u + d with the bang-bang optimal control of eq.
//! `opt_u` and the adversarial disturbance of eq. `opt_d`; and [`Feedback`], ẋ = u(x) + d with a
//! given state-feedback control (a trained policy, later) evaluated once per grid node and the
//! disturbance still adversarial in a box.

use super::grid::{Grid, MAX_DIM};
pub use super::sweep_f32::Separable;
use super::Error;
use rayon::prelude::*;

/// A system the solver can propagate. `point` is the node's flat index, so fields precomputed on
/// the grid (a policy's actions) are a lookup; `x` is the node's position.
pub trait Dynamics: Sync {
    fn dim(&self) -> usize;
    /// min over the control, max over the disturbance, of p·f(x, u, d).
    fn hamiltonian(&self, point: usize, x: &[f64], p: &[f64]) -> f64;
    /// α_i ≥ sup_p |∂H/∂p_i| at this node: the Lax–Friedrichs dissipation and the CFL speed.
    fn partial_max(&self, point: usize, x: &[f64], alpha: &mut [f64]);
    /// H as a sum of one term per axis, c_i(x)·p_i + b_i·|p_i|, when it is one: then the
    /// single-precision sweep can run it.
    fn separable(&self) -> Option<Separable<'_>> {
        None
    }
}

fn check_bounds(name: &str, v: &[f64], dim: usize) -> Result<(), Error> {
    if v.len() != dim {
        return Err(Error(format!(
            "{name} has {} components for {dim} axes",
            v.len()
        )));
    }
    if let Some(bad) = v.iter().find(|b| !(b.is_finite() && **b >= 0.0)) {
        return Err(Error(format!(
            "{name} = {bad}: bounds must be finite and ≥ 0"
        )));
    }
    Ok(())
}

/// ẋ = u + d, |u_i| ≤ umax_i, |d_i| ≤ dmax_i (eq. `opt_c_dyn` in continuous time).
/// H = Σ (dmax_i − umax_i)·|p_i|: the control steps against the gradient, the disturbance with it.
#[derive(Clone, Debug, PartialEq)]
pub struct BoxInputs {
    pub umax: Vec<f64>,
    pub dmax: Vec<f64>,
}

impl BoxInputs {
    pub fn new(umax: &[f64], dmax: &[f64]) -> Result<BoxInputs, Error> {
        check_bounds("u_max", umax, umax.len())?;
        check_bounds("d_max", dmax, umax.len())?;
        Ok(BoxInputs {
            umax: umax.to_vec(),
            dmax: dmax.to_vec(),
        })
    }
}

impl Dynamics for BoxInputs {
    fn dim(&self) -> usize {
        self.umax.len()
    }
    #[inline]
    fn hamiltonian(&self, _point: usize, _x: &[f64], p: &[f64]) -> f64 {
        let mut h = 0.0;
        for i in 0..p.len() {
            h += (self.dmax[i] - self.umax[i]) * p[i].abs();
        }
        h
    }
    #[inline]
    fn partial_max(&self, _point: usize, _x: &[f64], alpha: &mut [f64]) {
        // ∂H/∂p_i = (dmax_i − umax_i)·sign(p_i) exactly. The tight bound, not the generic
        // control-affine umax + dmax, cuts dissipation and step count by (u + d)/|u − d| per axis.
        // When the disturbance wins on every axis H ≥ 0, so the tube's min(0, H) is identically
        // zero and has no speed at all: one step, nothing moves.
        let disturbance_wins = (0..alpha.len()).all(|i| self.dmax[i] >= self.umax[i]);
        for i in 0..alpha.len() {
            alpha[i] = if disturbance_wins {
                0.0
            } else {
                (self.dmax[i] - self.umax[i]).abs()
            };
        }
    }
    fn separable(&self) -> Option<Separable<'_>> {
        let mut abs_coef = [0.0; MAX_DIM];
        for i in 0..self.umax.len() {
            abs_coef[i] = self.dmax[i] - self.umax[i];
        }
        Some(Separable {
            abs_coef,
            linear: None,
        })
    }
}

/// Eq. `opt_u`: the bang-bang control for gradient `p` (zero where the gradient component is).
pub fn optimal_control(umax: &[f64], p: &[f64], u: &mut [f64]) {
    for i in 0..p.len() {
        u[i] = -umax[i] * sign(p[i]);
    }
}

/// Eq. `opt_d`: the disturbance that works against the control.
pub fn optimal_disturbance(dmax: &[f64], p: &[f64], d: &mut [f64]) {
    for i in 0..p.len() {
        d[i] = dmax[i] * sign(p[i]);
    }
}

fn sign(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// ẋ = u(x) + d with the control a fixed field on the grid nodes and |d_i| ≤ dmax_i adversarial.
/// H = Σ u_i(x)·p_i + dmax_i·|p_i|.
#[derive(Clone, Debug, PartialEq)]
pub struct Feedback {
    dim: usize,
    /// Node-major: control of node k at `control[k·dim .. (k+1)·dim]`.
    control: Vec<f64>,
    dmax: Vec<f64>,
}

impl Feedback {
    /// Evaluate `law(x, u)` at every node once (in parallel); a network policy plugs in here.
    pub fn from_law<L>(grid: &Grid, dmax: &[f64], law: L) -> Result<Feedback, Error>
    where
        L: Fn(&[f64], &mut [f64]) + Sync,
    {
        let d = grid.dim();
        check_bounds("d_max", dmax, d)?;
        let mut control = vec![0.0; grid.len() * d];
        control.par_chunks_mut(d).enumerate().for_each(|(k, u)| {
            let mut x = [0.0; MAX_DIM];
            grid.point(k, &mut x);
            law(&x[..d], u);
        });
        Feedback::from_field(grid, control, dmax)
    }

    /// A control field already computed on the grid's nodes (node-major, `dim` per node).
    pub fn from_field(grid: &Grid, control: Vec<f64>, dmax: &[f64]) -> Result<Feedback, Error> {
        let d = grid.dim();
        check_bounds("d_max", dmax, d)?;
        if control.len() != grid.len() * d {
            return Err(Error(format!(
                "control field has {} entries, the grid needs {} ({} nodes × {d})",
                control.len(),
                grid.len() * d,
                grid.len()
            )));
        }
        if control.iter().any(|u| !u.is_finite()) {
            return Err(Error("control field has non-finite entries".into()));
        }
        Ok(Feedback {
            dim: d,
            control,
            dmax: dmax.to_vec(),
        })
    }

    pub fn control(&self) -> &[f64] {
        &self.control
    }
}

impl Dynamics for Feedback {
    fn dim(&self) -> usize {
        self.dim
    }
    #[inline]
    fn hamiltonian(&self, point: usize, _x: &[f64], p: &[f64]) -> f64 {
        let u = &self.control[point * self.dim..(point + 1) * self.dim];
        let mut h = 0.0;
        for i in 0..p.len() {
            h += u[i] * p[i] + self.dmax[i] * p[i].abs();
        }
        h
    }
    #[inline]
    fn partial_max(&self, point: usize, _x: &[f64], alpha: &mut [f64]) {
        let u = &self.control[point * self.dim..(point + 1) * self.dim];
        for i in 0..alpha.len() {
            alpha[i] = u[i].abs() + self.dmax[i];
        }
    }
    fn separable(&self) -> Option<Separable<'_>> {
        let mut abs_coef = [0.0; MAX_DIM];
        abs_coef[..self.dim].copy_from_slice(&self.dmax);
        Some(Separable {
            abs_coef,
            linear: Some(&self.control),
        })
    }
}

/// The rate dV/ds of the tube in reversed time s = −t, from the Lax–Friedrichs numerical
/// Hamiltonian: min(0, H(x, (p⁻ + p⁺)/2) + Σ α_i (p⁺_i − p⁻_i)/2).
///
/// Backward in t, V_t + min(0, H) = 0 becomes V_s = min(0, H) in s. The dissipation term is the
/// monotone (positive-viscosity) one for V_s − H = 0, and the min(0, ·) is applied after it, as
/// hj_reachability's `backwards_reachable_tube` post-processor does: V never increases, so the set
/// {V ≤ 0} can only grow — a tube, not a set.
#[inline]
pub fn tube_rate<D: Dynamics>(
    dynamics: &D,
    point: usize,
    x: &[f64],
    minus: &[f64],
    plus: &[f64],
    alpha: &[f64],
) -> f64 {
    let d = minus.len();
    let mut p = [0.0; MAX_DIM];
    let mut diss = 0.0;
    for i in 0..d {
        p[i] = 0.5 * (minus[i] + plus[i]);
        diss += alpha[i] * 0.5 * (plus[i] - minus[i]);
    }
    let h = dynamics.hamiltonian(point, x, &p[..d]) + diss;
    if h < 0.0 {
        h
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_hamiltonian_is_min_max_over_the_corners() {
        // Brute force over the box corners (the optimum of a linear function on a box).
        let b = BoxInputs::new(&[0.5, 0.5, 0.5], &[0.1, 0.7, 0.0]).unwrap();
        let p = [0.3, -1.2, 0.8];
        let mut best_u = f64::INFINITY;
        for cu in 0..8 {
            let u: Vec<f64> = (0..3)
                .map(|i| if cu >> i & 1 == 1 { 0.5 } else { -0.5 })
                .collect();
            let mut worst_d = f64::NEG_INFINITY;
            for cd in 0..8 {
                let d: Vec<f64> = (0..3)
                    .map(|i| {
                        if cd >> i & 1 == 1 {
                            b.dmax[i]
                        } else {
                            -b.dmax[i]
                        }
                    })
                    .collect();
                let v: f64 = (0..3).map(|i| p[i] * (u[i] + d[i])).sum();
                worst_d = worst_d.max(v);
            }
            best_u = best_u.min(worst_d);
        }
        assert!((b.hamiltonian(0, &[0.0; 3], &p) - best_u).abs() < 1e-12);
        let (mut u, mut d) = ([0.0; 3], [0.0; 3]);
        optimal_control(&b.umax, &p, &mut u);
        optimal_disturbance(&b.dmax, &p, &mut d);
        let v: f64 = (0..3).map(|i| p[i] * (u[i] + d[i])).sum();
        assert!((v - best_u).abs() < 1e-12);
        assert_eq!(u, [-0.5, 0.5, -0.5]);
    }

    #[test]
    fn feedback_from_a_law_and_its_bounds() {
        let g = Grid::cube(&[0.0, 0.0], 1.0, 5).unwrap();
        let f = Feedback::from_law(&g, &[0.1, 0.2], |x, u| {
            u[0] = -x[0];
            u[1] = 2.0 * x[1];
        })
        .unwrap();
        let mut x = [0.0; 2];
        g.point(23, &mut x);
        let p = [1.0, -1.0];
        let h = f.hamiltonian(23, &x, &p);
        assert!((h - (-x[0] - 2.0 * x[1] + 0.1 + 0.2)).abs() < 1e-12);
        let mut a = [0.0; 2];
        f.partial_max(23, &x, &mut a);
        assert_eq!(a, [x[0].abs() + 0.1, 2.0 * x[1].abs() + 0.2]);
        assert!(Feedback::from_field(&g, vec![0.0; 3], &[0.0, 0.0]).is_err());
        assert!(BoxInputs::new(&[0.5], &[-0.1]).is_err());
    }

    #[test]
    fn tube_rate_never_raises_the_value() {
        let b = BoxInputs::new(&[0.1], &[0.5]).unwrap();
        // Disturbance dominates: H > 0, so the tube's rate is clamped to zero.
        assert_eq!(tube_rate(&b, 0, &[0.0], &[1.0], &[1.0], &[0.4]), 0.0);
        let b = BoxInputs::new(&[0.5], &[0.1]).unwrap();
        let r = tube_rate(&b, 0, &[0.0], &[1.0], &[1.0], &[0.4]);
        assert!((r + 0.4).abs() < 1e-12);
    }
}
