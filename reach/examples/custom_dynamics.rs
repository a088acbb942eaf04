//! Your own system: implement [`Dynamics`] (the Hamiltonian min_u max_d p·f and a bound on its
//! slope per axis) and `solve` does the rest. Here a 2-D boat in a current: ẋ = c + u + d with a
//! steady current c = (0.3, 0) m/s, |u_i| ≤ 0.5 and |d_i| ≤ 0.1: where can it start and still reach
//! the dock (a disc of radius 0.2 at the origin) within 4 s? The tube leans upstream.
//!
//! cargo run --release -p marq-reach --example custom_dynamics

use reach::sets::{ball, interpolate, volume};
use reach::{solve, Dynamics, Grid, Settings};

struct BoatInCurrent {
    current: [f64; 2],
    umax: f64,
    dmax: f64,
}

impl Dynamics for BoatInCurrent {
    fn dim(&self) -> usize {
        2
    }

    /// min_u max_d p·(c + u + d) = p·c + Σ (d_max − u_max)·|p_i|: steer against the gradient,
    /// the disturbance pushes along it.
    fn hamiltonian(&self, _point: usize, _x: &[f64], p: &[f64]) -> f64 {
        (0..2)
            .map(|i| self.current[i] * p[i] + (self.dmax - self.umax) * p[i].abs())
            .sum()
    }

    fn partial_max(&self, _point: usize, _x: &[f64], alpha: &mut [f64]) {
        for (a, c) in alpha.iter_mut().zip(self.current) {
            *a = c.abs() + self.umax + self.dmax;
        }
    }
}

fn main() -> Result<(), reach::Error> {
    let grid = Grid::new(&[-3.0, -2.0], &[2.0, 2.0], &[201, 161])?;
    let dock = ball(&grid, &[0.0, 0.0], 0.2);
    let boat = BoatInCurrent {
        current: [0.3, 0.0],
        umax: 0.5,
        dmax: 0.1,
    };
    let tube = solve(&grid, &boat, &dock, 4.0, Settings::default())?;
    println!(
        "area that reaches the dock within 4 s: {:.2} m²",
        volume(&grid, &tube.values)
    );
    for x in [-2.0, -1.0, 0.5, 1.0] {
        let v = interpolate(&grid, &tube.values, &[x, 0.0]).unwrap_or(f64::NAN);
        let verdict = if v <= 0.0 {
            "reaches"
        } else {
            "does not reach"
        };
        println!("start ({x:+.1}, 0): V = {v:+.3}, {verdict}");
    }
    Ok(())
}
