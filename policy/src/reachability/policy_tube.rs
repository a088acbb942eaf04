//! The tube of a trained policy itself (beyond the paper, which emulates the agent by bang-bang
//! control): at each grid node the control is the network's action for the hover observation at
//! that position, as a velocity Δ/T; the disturbance stays adversarial in the measured box.
//!
//! Pure: the actor comes in as a factory (one per worker thread, since a policy holds scratch
//! buffers), the field goes out as a [`Feedback`]; loading models is the caller's business.

use super::stats::ACTION_LIMIT_M;
use super::Error;
use crate::experiments::eval::Actor;
use rayon::prelude::*;
use reach::grid::{Grid, MAX_DIM};
use reach::hamiltonian::{optimal_control, Feedback};

/// The observation a policy sees hovering at rest at world position `x` with the goal at (0, 0, 1):
/// positions are p − goal + (0, 0, 1) = p, attitude level, velocities zero, and (15-d layout) the
/// action-error state zero. `obs_dim` is 12 or 15.
pub fn hover_obs(obs_dim: usize, x: &[f64]) -> Result<Vec<f32>, Error> {
    if obs_dim != 12 && obs_dim != 15 {
        return Err(Error(format!(
            "observation size {obs_dim}: the policy tube knows the 12-d and 15-d layouts"
        )));
    }
    if x.len() != 3 {
        return Err(Error(format!("{}-D position, need x, y, z", x.len())));
    }
    let mut obs = vec![0.0f32; obs_dim];
    for i in 0..3 {
        obs[i] = x[i] as f32;
    }
    Ok(obs)
}

/// The velocity an action commands: Δ = 0.05 m·a[0:3] (clipped) over the step's duration.
pub fn action_velocity(a: &[f32; 4], step_seconds: f64, u: &mut [f64]) {
    for i in 0..3 {
        let ai = if a[i].is_nan() {
            0.0
        } else {
            a[i].clamp(-1.0, 1.0) as f64
        };
        u[i] = ACTION_LIMIT_M * ai / step_seconds;
    }
}

/// The policy's control field on a 3-D grid (node-major, 3 per node), evaluated in parallel with
/// one actor per worker from `make`.
pub fn control_field<A, M>(
    grid: &Grid,
    obs_dim: usize,
    step_seconds: f64,
    make: M,
) -> Result<Vec<f64>, Error>
where
    A: Actor,
    M: Fn() -> A + Sync + Send,
{
    if grid.dim() != 3 {
        return Err(Error(format!(
            "the policy tube lives in x, y, z; the grid is {}-D",
            grid.dim()
        )));
    }
    if !(step_seconds.is_finite() && step_seconds > 0.0) {
        return Err(Error(format!("step duration {step_seconds} s must be > 0")));
    }
    hover_obs(obs_dim, &[0.0; 3])?;
    let mut field = vec![0.0; grid.len() * 3];
    field
        .par_chunks_mut(3)
        .enumerate()
        .for_each_init(make, |actor, (k, u)| {
            let mut x = [0.0; MAX_DIM];
            grid.point(k, &mut x);
            // hover_obs cannot fail here: the layout and the dimension were checked above.
            let obs = hover_obs(obs_dim, &x[..3]).unwrap_or_default();
            actor.reset();
            let a = actor.act(&obs);
            action_velocity(&a, step_seconds, u);
        });
    Ok(field)
}

/// How much a control field looks like the paper's bang-bang law toward `center` (its assumption
/// "the optimal RL policy under no disturbance is similar to a bang-bang control policy").
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Likeness {
    /// Mean over nodes of cos∠(u, bang-bang u*) (nodes where either is zero are skipped).
    pub mean_cos: f64,
    /// Fraction of node-axes where sign(u_i) = sign(u*_i) (u*_i ≠ 0).
    pub sign_agreement: f64,
    /// Mean ‖u‖ / ‖u*‖: how much of the bang-bang speed the policy uses.
    pub speed_ratio: f64,
    /// Fraction of nodes where u points toward the centre (u·(c − x) > 0).
    pub toward_center: f64,
}

/// Compare a 3-D control field with eq. `opt_u` for V = ‖x − c‖ at speed `umax`.
pub fn likeness(grid: &Grid, field: &[f64], center: &[f64; 3], umax: f64) -> Likeness {
    let (mut cos_sum, mut cos_n) = (0.0, 0usize);
    let (mut agree, mut axes) = (0usize, 0usize);
    let (mut speed_sum, mut toward, mut nodes) = (0.0, 0usize, 0usize);
    let mut x = [0.0; MAX_DIM];
    for k in 0..grid.len() {
        grid.point(k, &mut x);
        let p: Vec<f64> = (0..3).map(|i| x[i] - center[i]).collect();
        let mut ustar = [0.0; 3];
        optimal_control(&[umax; 3], &p, &mut ustar);
        let u = &field[3 * k..3 * k + 3];
        let dot: f64 = (0..3).map(|i| u[i] * ustar[i]).sum();
        let (nu, ns) = (
            u.iter().map(|v| v * v).sum::<f64>().sqrt(),
            ustar.iter().map(|v| v * v).sum::<f64>().sqrt(),
        );
        if ns == 0.0 {
            continue;
        }
        nodes += 1;
        speed_sum += nu / ns;
        if nu > 0.0 {
            cos_sum += dot / (nu * ns);
            cos_n += 1;
        }
        if (0..3).map(|i| -u[i] * p[i]).sum::<f64>() > 0.0 {
            toward += 1;
        }
        for i in 0..3 {
            if ustar[i] != 0.0 {
                axes += 1;
                if u[i] * ustar[i] > 0.0 {
                    agree += 1;
                }
            }
        }
    }
    let frac = |a: f64, n: usize| if n > 0 { a / n as f64 } else { f64::NAN };
    Likeness {
        mean_cos: frac(cos_sum, cos_n),
        sign_agreement: frac(agree as f64, axes),
        speed_ratio: frac(speed_sum, nodes),
        toward_center: frac(toward as f64, nodes),
    }
}

/// The policy's feedback system on `grid` with the disturbance box `dmax` (m/s).
pub fn feedback(grid: &Grid, field: Vec<f64>, dmax: &[f64; 3]) -> Result<Feedback, Error> {
    Feedback::from_field(grid, field, dmax)
}

#[cfg(test)]
mod tests {
    use super::*;
    use reach::integrate::{solve, Settings};
    use reach::sets::{ball, volume};

    /// A radial law with a speed limit: u = −min(k·‖e‖, u_max)·e/‖e‖, e = x − c, written as an
    /// actor (it reads the observation the policy would) so it runs the network's path.
    struct Radial {
        k: f64,
        umax: f64,
        step_seconds: f64,
    }
    impl Actor for Radial {
        fn reset(&mut self) {}
        fn act(&mut self, obs: &[f32]) -> [f32; 4] {
            let e = [obs[0] as f64, obs[1] as f64, obs[2] as f64 - 1.0];
            let n = e.iter().map(|v| v * v).sum::<f64>().sqrt();
            let speed = (self.k * n).min(self.umax);
            let mut a = [0.0f32; 4];
            if n > 0.0 {
                for i in 0..3 {
                    // velocity → action: a = u·T / 0.05 m
                    a[i] = (-speed * e[i] / n * self.step_seconds / ACTION_LIMIT_M) as f32;
                }
            }
            a
        }
    }

    /// Backward in time the radius grows by ṙ = min(k·r, u_max): e^{kt} growth until r = u_max/k,
    /// then linear. With no disturbance the tube of the ball is the ball of that radius.
    fn radial_radius(r: f64, k: f64, umax: f64, tau: f64) -> f64 {
        let s = umax / k;
        if r >= s {
            return r + umax * tau;
        }
        let t_lin = (s / r).ln() / k;
        if tau <= t_lin {
            r * (k * tau).exp()
        } else {
            s + umax * (tau - t_lin)
        }
    }

    #[test]
    fn a_saturated_linear_law_has_its_closed_form_tube() {
        // T = 2 s, so the action limit is 0.025 m/s; the law's own limit 0.02 m/s stays below it.
        // k = 0.1/s: e-folding from 0.1 m to u_max/k = 0.2 m (6.9 s), then 0.02 m/s for the rest.
        let (r, tau, step, k, umax) = (0.1, 10.0, 2.0, 0.1, 0.02);
        let exact_r = radial_radius(r, k, umax, tau);
        assert!(exact_r > 0.25 && exact_r < 0.27, "{exact_r}");
        let grid = Grid::cube(&[0.0, 0.0, 1.0], 0.4, 61).unwrap();
        let mk = || Radial {
            k,
            umax,
            step_seconds: step,
        };
        let field = control_field(&grid, 12, step, mk).unwrap();
        let fb = feedback(&grid, field, &[0.0; 3]).unwrap();
        let v0 = ball(&grid, &[0.0, 0.0, 1.0], r);
        let sol = solve(&grid, &fb, &v0, tau, Settings::default()).unwrap();
        let vol = volume(&grid, &sol.values);
        let exact = 4.0 / 3.0 * std::f64::consts::PI * exact_r.powi(3);
        println!(
            "radial saturated law 61³: tube volume {vol:.5} m³ (exact {exact:.5}, radius {exact_r:.4} m)"
        );
        assert!((vol / exact - 1.0).abs() < 0.05, "{vol} vs {exact}");
        // A law asking for more than the action limit is clipped to it, as the executor does.
        let fast = || Radial {
            k: 10.0,
            umax: 1.0,
            step_seconds: step,
        };
        let field = control_field(&grid, 15, step, fast).unwrap();
        let max_u = field.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!((max_u - ACTION_LIMIT_M / step).abs() < 1e-9, "{max_u}");
    }

    #[test]
    fn likeness_of_the_bang_bang_law_is_perfect_and_of_its_opposite_nil() {
        let grid = Grid::cube(&[0.0, 0.0, 1.0], 0.5, 11).unwrap();
        let c = [0.0, 0.0, 1.0];
        let mut field = vec![0.0; grid.len() * 3];
        let mut x = [0.0; MAX_DIM];
        for k in 0..grid.len() {
            grid.point(k, &mut x);
            let p: Vec<f64> = (0..3).map(|i| x[i] - c[i]).collect();
            optimal_control(&[0.025; 3], &p, &mut field[3 * k..3 * k + 3]);
        }
        let l = likeness(&grid, &field, &c, 0.025);
        assert!((l.mean_cos - 1.0).abs() < 1e-12 && l.sign_agreement == 1.0);
        assert!((l.speed_ratio - 1.0).abs() < 1e-12 && l.toward_center == 1.0);
        let neg: Vec<f64> = field.iter().map(|v| -v).collect();
        let l = likeness(&grid, &neg, &c, 0.025);
        assert!(l.sign_agreement == 0.0 && l.toward_center == 0.0);
    }

    #[test]
    fn bad_layouts_and_grids_are_errors() {
        assert!(hover_obs(13, &[0.0; 3]).is_err());
        assert_eq!(
            hover_obs(12, &[0.5, -0.5, 1.0]).unwrap()[..4],
            [0.5, -0.5, 1.0, 0.0]
        );
        let g2 = Grid::cube(&[0.0, 0.0], 1.0, 5).unwrap();
        let mk = || Radial {
            k: 1.0,
            umax: 0.01,
            step_seconds: 2.0,
        };
        assert!(control_field(&g2, 12, 2.0, mk).is_err());
        let g3 = Grid::cube(&[0.0, 0.0, 1.0], 1.0, 5).unwrap();
        assert!(control_field(&g3, 12, 0.0, mk).is_err());
        assert!(control_field(&g3, 7, 2.0, mk).is_err());
    }
}
