//! Hamilton–Jacobi reachability on regular grids: backward reachable tubes of ẋ = f(x, u, d) in
//! 1–6 dimensions by the level-set method, V_t + min(0, H(x, ∇V)) = 0 solved backward in time from
//! the target's signed distance, with H = min_u max_d ∇V·f (control steers towards the target,
//! disturbance away from it).
//!
//! A library of its own: no I/O except the writers in [`sets`], which take any `Write`; nothing of
//! marq's flight code. marq's `policy reach` (the paper's reachability analysis) is one user; see
//! `README.md` and `examples/` for using it alone.
//!
//! - [`grid`]: the grid and its indexing;
//! - [`derivative`]: ENO2 / WENO5 upwind derivatives with extrapolating boundaries;
//! - [`hamiltonian`]: the box system ẋ = u + d, state feedback, Lax–Friedrichs;
//! - [`integrate`]: CFL step, TVD Runge–Kutta, the parallel sweep;
//! - [`sweep_f32`]: the same sweep in single precision for axis-separable Hamiltonians (the fast path);
//! - [`sets`]: target ball, volumes, slices, closed forms, npy/CSV.

// The numeric kernels index several arrays in lockstep by axis or node; iterator chains would hide
// the stencils.
#![allow(clippy::needless_range_loop)]

pub mod derivative;
pub mod grid;
pub mod hamiltonian;
pub mod integrate;
pub mod sets;
pub mod sweep_f32;

pub use derivative::Scheme;
pub use grid::Grid;
pub use hamiltonian::{BoxInputs, Dynamics, Feedback};
pub use integrate::{solve, Dissipation, Precision, Settings, Solution};

/// What went wrong, in one line a user can act on.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Error(pub String);

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Error {}

/// Half-width of a cube domain that holds the fastest possible tube of a ball target of `radius`
/// under control bound `umax` over horizon `tau` (no disturbance: r + u_max·τ from the centre),
/// with a quarter more to keep it clear of the extrapolated boundary. It does not depend on the
/// disturbance, so tubes under different disturbances land on the same grid and compare node for
/// node.
pub fn default_half_width(umax: f64, radius: f64, tau: f64) -> f64 {
    1.25 * (radius + umax * tau)
}

#[cfg(test)]
mod tests {
    use super::sets::{
        self, ball, box_ball_volume, box_tube_sides, rect_disc_area, slice_area, volume,
    };
    use super::*;

    /// A ball of radius 0.1 about (0, 0, 1) over 3 s: the paper's case, as test data.
    const TARGET_CENTER: [f64; 3] = [0.0, 0.0, 1.0];
    const TARGET_RADIUS: f64 = 0.1;
    const PAPER_TAU: f64 = 3.0;

    /// The tube of the paper's box system on an n³ cube grid of half-width `hw` around the target.
    fn box_tube(
        n: usize,
        hw: f64,
        umax: f64,
        dmax: [f64; 3],
        tau: f64,
        settings: Settings,
    ) -> (Grid, Vec<f64>) {
        let grid = Grid::cube(&TARGET_CENTER, hw, n).unwrap();
        let v0 = ball(&grid, &TARGET_CENTER, TARGET_RADIUS);
        let dynamics = BoxInputs::new(&[umax; 3], &dmax).unwrap();
        let sol = solve(&grid, &dynamics, &v0, tau, settings).unwrap();
        (grid, sol.values)
    }

    /// The acceptance case, at three resolutions: ball ⊕ box against Steiner's formula, on
    /// the paper's grid (the default cube for u_max = 0.5 m/s, τ = 3 s: [−2, 2]² × [−1, 3], so
    /// h = 0.04 m at 101³) with τ = 1 s to keep the test set quick (τ = 3 s is the CLI's bar).
    /// The error at 101³ must be under 3 % and fall with the grid.
    #[test]
    fn box_tube_volume_converges_to_the_closed_form() {
        let (umax, dmax, tau) = (0.5, [0.1, 0.2, 0.3], 1.0);
        let sides: Vec<f64> = box_tube_sides(&[umax; 3], &dmax, tau).unwrap();
        let exact = box_ball_volume([sides[0], sides[1], sides[2]], TARGET_RADIUS);
        let exact_slice = rect_disc_area([sides[0], sides[1]], TARGET_RADIUS);
        let mut errors = Vec::new();
        for n in [51, 101, 151] {
            let hw = default_half_width(umax, TARGET_RADIUS, PAPER_TAU);
            let (g, v) = box_tube(n, hw, umax, dmax, tau, Settings::default());
            let vol = volume(&g, &v);
            let area = slice_area(&g, &v, 2, 1.0).unwrap();
            let err = (vol / exact - 1.0).abs();
            println!(
                "box tube {n}³ WENO5+RK3: volume {vol:.5} m³ (exact {exact:.5}), error {:.3} %; z = 1 slice {area:.5} m² (exact {exact_slice:.5}), error {:.3} %",
                100.0 * err,
                100.0 * (area / exact_slice - 1.0).abs()
            );
            errors.push(err);
        }
        assert!(errors[1] < 0.03, "101³ error {}", errors[1]);
        assert!(errors[2] < errors[1] && errors[1] < errors[0], "{errors:?}");
    }

    /// The speed bar's case (u 0.5, d 0.2 per axis, τ 3 s, the paper's 101³ grid on
    /// [−2, 2]² × [−1, 3]) through the f32 sweep within 1 % of ball ⊕ box, and within 0.05 % of
    /// the f64 reference's volume on a coarser grid. (Pointwise the two differ most at the box's
    /// corners, where WENO5's weights amplify round-off: the f64 path's own summation-order noise
    /// grows there too, to 1e-9.)
    #[test]
    fn f32_sweep_volume_is_within_one_percent_of_the_closed_form() {
        let (umax, dmax, tau) = (0.5, [0.2; 3], 3.0);
        let s = box_tube_sides(&[umax; 3], &dmax, tau).unwrap();
        let exact = box_ball_volume([s[0], s[1], s[2]], TARGET_RADIUS);
        let hw = default_half_width(umax, TARGET_RADIUS, tau);
        let fast = Settings {
            precision: Precision::F32,
            ..Settings::default()
        };
        let (g, v) = box_tube(101, hw, umax, dmax, tau, fast);
        let err = (volume(&g, &v) / exact - 1.0).abs();
        println!("C1 101³ f32: volume error {:.3} %", 100.0 * err);
        assert!(err <= 0.01, "{err}");
        let (g, a) = box_tube(41, hw, umax, dmax, 1.0, Settings::default());
        let (_, b) = box_tube(41, hw, umax, dmax, 1.0, fast);
        let (va, vb) = (volume(&g, &a), volume(&g, &b));
        println!("41³ τ = 1: f64 {va:.6} m³, f32 {vb:.6} m³");
        assert!((vb / va - 1.0).abs() < 5e-4, "{va} vs {vb}");
    }

    #[test]
    fn disturbance_that_beats_the_control_leaves_only_the_target() {
        let grid = Grid::cube(&TARGET_CENTER, 2.0, 41).unwrap();
        let dynamics = BoxInputs::new(&[0.5; 3], &[0.6, 0.5, 0.8]).unwrap();
        let sol = solve(
            &grid,
            &dynamics,
            &ball(&grid, &TARGET_CENTER, TARGET_RADIUS),
            3.0,
            Settings::default(),
        )
        .unwrap();
        assert_eq!(sol.steps, 1, "no speed, so no CFL limit");
        let (g, v) = box_tube(41, 2.0, 0.5, [0.6, 0.5, 0.8], 3.0, Settings::default());
        let (g0, v0) = box_tube(41, 2.0, 0.5, [0.6, 0.5, 0.8], 0.0, Settings::default());
        assert_eq!(g, g0);
        let (vol, vol0) = (volume(&g, &v), volume(&g0, &v0));
        let moved = v
            .iter()
            .zip(&v0)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let at_target = v
            .iter()
            .zip(&v0)
            .filter(|(_, b)| b.abs() < 0.1)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        println!("disturbance wins: volume {vol:.6} vs target {vol0:.6}; max |ΔV| {moved:.2e}, near the target's surface {at_target:.2e}");
        // Nothing moves beyond the round-off of the Runge–Kutta combination.
        assert!(moved < 1e-12 && (vol / vol0 - 1.0).abs() < 1e-12);
    }

    /// Disturbance winning on one axis only: no closed form, but the tube must lie between the
    /// target and ball ⊕ box with that axis's growth set to zero (drifting away on x while closing
    /// on y and z costs reach).
    #[test]
    fn mixed_axes_give_a_tube_between_the_target_and_the_zero_growth_bound() {
        let (umax, dmax, tau) = (0.5, [0.6, 0.2, 0.3], 1.0);
        assert_eq!(box_tube_sides(&[umax; 3], &dmax, tau), None);
        let hw = default_half_width(umax, TARGET_RADIUS, tau);
        let (g, v) = box_tube(41, hw, umax, dmax, tau, Settings::default());
        let vol = volume(&g, &v);
        let bound = box_ball_volume([0.0, 0.6, 0.4], TARGET_RADIUS);
        let target = 4.0 / 3.0 * std::f64::consts::PI * TARGET_RADIUS.powi(3);
        println!("mixed axes 41³: volume {vol:.5} between target {target:.5} and bound {bound:.5}");
        assert!(vol > 1.5 * target && vol < 0.9 * bound, "{vol}");
    }

    #[test]
    fn eno2_and_lower_order_rk_also_converge() {
        let (umax, dmax, tau) = (0.5, [0.0, 0.25, 0.1], 0.6);
        let s = box_tube_sides(&[umax; 3], &dmax, tau).unwrap();
        let exact = box_ball_volume([s[0], s[1], s[2]], TARGET_RADIUS);
        for (scheme, rk, tol) in [
            (Scheme::Eno2, 2, 0.06),
            (Scheme::Weno5, 1, 0.04),
            (Scheme::Eno2, 3, 0.06),
        ] {
            let settings = Settings {
                scheme,
                rk_order: rk,
                ..Settings::default()
            };
            let hw = default_half_width(umax, TARGET_RADIUS, tau);
            let (g, v) = box_tube(41, hw, umax, dmax, tau, settings);
            let err = (volume(&g, &v) / exact - 1.0).abs();
            println!(
                "box tube 41³ {}+RK{rk}: volume error {:.3} %",
                scheme.name(),
                100.0 * err
            );
            assert!(err < tol, "{scheme:?} RK{rk}: {err}");
        }
    }

    /// 1-D, ẋ = −k·x + d with |d| ≤ δ (an analytic feedback law through the [`Feedback`] path):
    /// the adversary pushes outward, |x|(t) = δ/k + (|x₀| − δ/k)·e^{−kt}, so the tube of |x| ≤ r
    /// over τ is |x₀| ≤ δ/k + (r − δ/k)·e^{kτ}.
    #[test]
    fn one_dimensional_feedback_tube_matches_its_closed_form() {
        let (k, delta, r, tau): (f64, f64, f64, f64) = (0.8, 0.05, 0.2, 1.5);
        let exact = 2.0 * (delta / k + (r - delta / k) * (k * tau).exp());
        let mut errs = Vec::new();
        for n in [201, 401] {
            let grid = Grid::new(&[-1.0], &[1.0], &[n]).unwrap();
            let v0 = grid.sample(|x| x[0].abs() - r);
            let dynamics = Feedback::from_law(&grid, &[delta], |x, u| u[0] = -k * x[0]).unwrap();
            for dissipation in [Dissipation::Global, Dissipation::Local] {
                let settings = Settings {
                    dissipation,
                    ..Settings::default()
                };
                let sol = solve(&grid, &dynamics, &v0, tau, settings).unwrap();
                let len = volume(&grid, &sol.values);
                let err = (len / exact - 1.0).abs();
                println!("1-D feedback {n} nodes, {} LF: length {len:.6} (exact {exact:.6}), relative error {err:.1e}", dissipation.name());
                assert!(err < 5e-3, "{n} {dissipation:?}: {err}");
                errs.push(err);
            }
        }
        // Also the simplest closed form: box control alone, |x| ≤ r + (u − d)τ.
        let grid = Grid::new(&[-2.0], &[2.0], &[161]).unwrap();
        let v0 = grid.sample(|x| x[0].abs() - r);
        let sol = solve(
            &grid,
            &BoxInputs::new(&[0.5], &[0.2]).unwrap(),
            &v0,
            2.0,
            Settings::default(),
        )
        .unwrap();
        let len = volume(&grid, &sol.values);
        assert!((len - 2.0 * (r + 0.3 * 2.0)).abs() < 1e-3, "{len}");
    }

    /// Curved field: rigid rotation ẋ = ω·(−y, x) (a "control" that is just a function of the node)
    /// carries a disc of radius r at distance R around the origin; over τ it sweeps the angle ωτ,
    /// so the tube's area is πr² + 2·R·r·ωτ (valid while the sweep does not overlap itself). Also
    /// through the f32 sweep (a per-node linear field), with either dissipation.
    #[test]
    fn rotating_disc_sweeps_its_annular_sector() {
        let (omega, big_r, r, tau) = (1.0, 0.6, 0.2, 1.2);
        let exact = std::f64::consts::PI * r * r + 2.0 * big_r * r * omega * tau;
        let grid = Grid::cube(&[0.0, 0.0], 1.0, 161).unwrap();
        let v0 = ball(&grid, &[big_r, 0.0], r);
        let dynamics = Feedback::from_law(&grid, &[0.0, 0.0], |x, u| {
            u[0] = -omega * x[1];
            u[1] = omega * x[0];
        })
        .unwrap();
        for (precision, dissipation) in [
            (Precision::F64, Dissipation::Global),
            (Precision::F32, Dissipation::Global),
            (Precision::F32, Dissipation::Local),
        ] {
            let settings = Settings {
                precision,
                dissipation,
                ..Settings::default()
            };
            let sol = solve(&grid, &dynamics, &v0, tau, settings).unwrap();
            assert_eq!(sol.precision, precision);
            let area = volume(&grid, &sol.values);
            let err = (area / exact - 1.0).abs();
            println!(
                "rotating disc 161² {} {} LF: area {area:.5} (exact {exact:.5}), error {:.3} %",
                precision.name(),
                dissipation.name(),
                100.0 * err
            );
            assert!(err < 0.01, "{err}");
            // The backward tube of a counter-clockwise flow is the clockwise sweep: the disc's
            // image at angle −ωτ is inside, its image at +ωτ is not.
            let at = |theta: f64| {
                let (x, y) = (big_r * theta.cos(), big_r * theta.sin());
                let (i, j) = (grid.nearest(0, x), grid.nearest(1, y));
                sol.values[i * 161 + j]
            };
            assert!(at(-omega * tau) < 0.0 && at(omega * tau) > 0.0);
        }
    }

    /// A feedback law equal to the paper's bang-bang control, u = −u_max·sign(x − c) per axis, is
    /// optimal for this target, so its tube is the box system's.
    #[test]
    fn bang_bang_as_state_feedback_reproduces_the_box_tube() {
        let (umax, dmax, tau, n) = (0.5, [0.1, 0.2, 0.3], 1.0, 61);
        let grid = Grid::cube(
            &TARGET_CENTER,
            default_half_width(umax, TARGET_RADIUS, tau),
            n,
        )
        .unwrap();
        let v0 = ball(&grid, &TARGET_CENTER, TARGET_RADIUS);
        let law = |x: &[f64], u: &mut [f64]| {
            for i in 0..3 {
                let e = x[i] - TARGET_CENTER[i];
                u[i] = if e > 0.0 {
                    -umax
                } else if e < 0.0 {
                    umax
                } else {
                    0.0
                };
            }
        };
        let fb = Feedback::from_law(&grid, &dmax, law).unwrap();
        let sol = solve(&grid, &fb, &v0, tau, Settings::default()).unwrap();
        let s = box_tube_sides(&[umax; 3], &dmax, tau).unwrap();
        let exact = box_ball_volume([s[0], s[1], s[2]], TARGET_RADIUS);
        let vol = volume(&grid, &sol.values);
        println!("bang-bang feedback {n}³: volume {vol:.5} (exact {exact:.5})");
        assert!((vol / exact - 1.0).abs() < 0.04, "{vol} vs {exact}");
    }

    /// Axis 0 goes through the row kernel, the last axis through the line kernel; a problem
    /// symmetric under swapping them must stay symmetric, ghost nodes included (the tube here runs
    /// through the corner of the grid).
    #[test]
    fn row_and_line_kernels_agree_up_to_the_boundary() {
        let grid = Grid::cube(&[0.0, 0.0], 1.0, 41).unwrap();
        let v0 = ball(&grid, &[0.7, 0.7], 0.2);
        for scheme in [Scheme::Weno5, Scheme::Eno2] {
            let settings = Settings {
                scheme,
                ..Settings::default()
            };
            let dynamics = BoxInputs::new(&[0.5, 0.5], &[0.1, 0.1]).unwrap();
            let sol = solve(&grid, &dynamics, &v0, 1.0, settings).unwrap();
            let asym = (0..41 * 41)
                .map(|k| (sol.values[k] - sol.values[(k % 41) * 41 + k / 41]).abs())
                .fold(0.0, f64::max);
            assert!(asym < 1e-12, "{scheme:?}: {asym}");
            assert!(
                sol.values[40 * 41 + 40] < 0.0,
                "the tube reaches the corner"
            );
        }
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        // 37 planes: the f32 sweep's slabs of 8 end in a ragged one.
        for precision in [Precision::F64, Precision::F32] {
            let settings = Settings {
                precision,
                ..Settings::default()
            };
            let run = |threads| {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                pool.install(|| {
                    let (g, v) = box_tube(37, 0.75, 0.5, [0.1, 0.2, 0.3], 1.0, settings);
                    (v.clone(), volume(&g, &v).to_bits())
                })
            };
            let (a, va) = run(1);
            let (b, vb) = run(3);
            assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
            assert_eq!(va, vb);
        }
    }

    #[test]
    fn solver_works_in_higher_dimensions_and_rejects_mismatches() {
        // 4-D box system, zero disturbance: the 4-D ball ⊕ cube has a closed form too, but here it
        // is enough that the tube grows by (u·τ) along every axis: the node at that offset enters.
        let grid = Grid::cube(&[0.0; 4], 1.0, 15).unwrap();
        let v0 = ball(&grid, &[0.0; 4], 0.3);
        let dynamics = BoxInputs::new(&[0.4; 4], &[0.0; 4]).unwrap();
        let sol = solve(&grid, &dynamics, &v0, 1.0, Settings::default()).unwrap();
        let node = |i: [usize; 4]| sol.values[((i[0] * 15 + i[1]) * 15 + i[2]) * 15 + i[3]];
        // Nodes 11 and 13 sit at 0.571 and 0.857, either side of r + u·τ = 0.7.
        assert!(node([7, 7, 7, 11]) < 0.0 && node([7, 7, 7, 13]) > 0.0);
        assert!(node([11, 7, 7, 7]) < 0.0 && node([13, 7, 7, 7]) > 0.0);
        assert!(node([3, 7, 7, 7]) < 0.0 && node([1, 7, 7, 7]) > 0.0);
        // And six axes, the most the solver takes (coarse, 9⁶ nodes): the tube reaches
        // r + u·τ = 0.7 along every axis, alike on all six.
        let grid = Grid::cube(&[0.0; 6], 1.0, 9).unwrap();
        let v0 = ball(&grid, &[0.0; 6], 0.5);
        let dynamics = BoxInputs::new(&[0.4; 6], &[0.0; 6]).unwrap();
        let sol = solve(&grid, &dynamics, &v0, 0.5, Settings::default()).unwrap();
        let along = |a: usize, c: f64| {
            let mut x = [0.0; 6];
            x[a] = c;
            sets::interpolate(&grid, &sol.values, &x).unwrap()
        };
        for a in 0..6 {
            assert!(along(a, 0.5) < 0.0 && along(a, 1.0) > 0.0, "axis {a}");
            assert!((along(a, 0.75) - along(0, 0.75)).abs() < 1e-12);
        }
        assert!(solve(
            &grid,
            &BoxInputs::new(&[0.4; 3], &[0.0; 3]).unwrap(),
            &v0,
            1.0,
            Settings::default()
        )
        .is_err());
        assert!(solve(&grid, &dynamics, &v0[1..], 1.0, Settings::default()).is_err());
        let bad = Settings {
            rk_order: 4,
            ..Settings::default()
        };
        assert!(solve(&grid, &dynamics, &v0, 1.0, bad).is_err());
    }
}
