//! The backward reachable tube of ẋ = u + d, |u_i| ≤ 0.5 m/s, |d_i| ≤ 0.2 m/s, of the ball of
//! radius 0.1 m about (0, 0, 1) over τ = 3 s, on 101³ nodes, in f32 and f64, against the closed
//! form (the ball grown by the box of sides 2(u − d)τ: Steiner's formula).
//!
//! cargo run --release -p marq-reach --example box_tube [-- N]

use reach::sets::{ball, box_ball_volume, box_tube_sides, slice_area, volume};
use reach::{default_half_width, solve, BoxInputs, Grid, Precision, Settings};
use std::time::Instant;

fn main() -> Result<(), reach::Error> {
    let n: usize = match std::env::args().nth(1) {
        None => 101,
        Some(s) => s.parse().map_err(|_| {
            reach::Error(format!("nodes per axis: {s:?} is not a number (try 101)"))
        })?,
    };
    let (center, radius, tau) = ([0.0, 0.0, 1.0], 0.1, 3.0);
    let (umax, dmax) = ([0.5; 3], [0.2; 3]);
    let grid = Grid::cube(&center, default_half_width(0.5, radius, tau), n)?;
    let target = ball(&grid, &center, radius);
    let system = BoxInputs::new(&umax, &dmax)?;
    let sides = box_tube_sides(&umax, &dmax, tau).expect("control beats disturbance");
    let exact = box_ball_volume([sides[0], sides[1], sides[2]], radius);
    println!(
        "{n}³ grid on {:?} .. {:?}, closed form {exact:.4} m³",
        grid.lo(),
        grid.hi()
    );
    for precision in [Precision::F32, Precision::F64] {
        let t = Instant::now();
        let settings = Settings {
            precision,
            ..Settings::default()
        };
        let tube = solve(&grid, &system, &target, tau, settings)?;
        let v = volume(&grid, &tube.values);
        println!(
            "{precision:?}: {} steps in {:.2} s, volume {v:.4} m³ ({:+.2} %), z = 1 slice {:.4} m²",
            tube.steps,
            t.elapsed().as_secs_f64(),
            100.0 * (v / exact - 1.0),
            slice_area(&grid, &tube.values, 2, 1.0)?
        );
    }
    Ok(())
}
