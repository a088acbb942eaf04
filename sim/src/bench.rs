//! Throughput of the physics core: physics steps per second of wall time on one thread.

use crate::{Params, State};
use nalgebra::Vector3;
use std::hint::black_box;
use std::time::Instant;

/// Run `steps` physics steps of a hovering CF2X (drag and ground effect on, light wind, RPMs varying
/// so nothing is constant-folded) and return steps per second.
pub fn physics_steps_per_second(steps: u64) -> f64 {
    let p = Params::cf2x();
    let h = p.hover_rpm();
    let mut s = State::at_rest(Vector3::new(0.0, 0.0, 0.05));
    let wind = Vector3::new(0.075, 0.075, 0.075);
    let dt = p.dt();
    let t0 = Instant::now();
    for i in 0..steps {
        let wobble = ((i & 15) as f64 - 7.5) * 2.0;
        let rpm = [h + wobble, h - wobble, h + wobble, h - wobble];
        crate::physics::step(&p, black_box(&mut s), &rpm, &wind, dt);
        if s.pos.z > 2.0 {
            s = State::at_rest(Vector3::new(0.0, 0.0, 0.05));
        }
    }
    black_box(&s);
    steps as f64 / t0.elapsed().as_secs_f64()
}

/// The same hover as [`physics_steps_per_second`] for `drones` drones stepped together as the
/// batched plant steps them, a control period (5 steps, the rotor commands held) per
/// [`crate::batch::step_n`] (`trig` picks its sin/cos), `steps` steps each (rounded up to whole
/// periods); returns drone-steps per second on this thread.
pub fn batch_physics_steps_per_second(drones: usize, steps: u64, trig: crate::batch::Trig) -> f64 {
    use crate::batch::{self, Batch};
    let p = Params::cf2x();
    let h = p.hover_rpm();
    let mut b = Batch::new(drones);
    let rest = State::at_rest(Vector3::new(0.0, 0.0, 0.05));
    for i in 0..drones {
        b.set(i, &rest);
    }
    let padded = crate::batch::padded(drones);
    let wind: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.075; padded]);
    let mut rpm: [Vec<f64>; 4] = std::array::from_fn(|_| vec![h; padded]);
    let active = vec![true; drones];
    const PERIOD: u64 = 5;
    let consts = batch::StepConsts::new(&p, p.dt(), trig);
    let periods = steps.div_ceil(PERIOD);
    let t0 = Instant::now();
    for i in 0..periods {
        let wobble = ((i & 15) as f64 - 7.5) * 2.0;
        for (m, r) in rpm.iter_mut().enumerate() {
            r.fill(if m % 2 == 0 { h + wobble } else { h - wobble });
        }
        let forces = std::slice::from_ref(&wind);
        batch::step_n(
            &consts,
            black_box(&mut b),
            &rpm,
            forces,
            &active,
            PERIOD as usize,
        );
        if b.pos[2][0] > 2.0 {
            for k in 0..drones {
                b.set(k, &rest);
            }
        }
    }
    black_box(&b);
    (periods * PERIOD * drones as u64) as f64 / t0.elapsed().as_secs_f64()
}

/// One row of [`batch_rates`].
#[derive(Clone, Copy, Debug)]
pub struct BatchRate {
    pub drones: usize,
    /// `libm` (its bits written out where this libm is glibc's), `libm-calls` (a call per drone
    /// and step, the same bits) or `poly`.
    pub trig: &'static str,
    pub drone_steps_per_s: f64,
}

/// [`batch_physics_steps_per_second`] for 4, 8, 16 and 256 drones with each way of taking sin
/// and cos, `steps` drone-steps each (at least 1000 per drone): `sim bench --batch`.
pub fn batch_rates(steps: u64) -> Vec<BatchRate> {
    use crate::batch::Trig;
    let mut out = Vec::new();
    for drones in [4, 8, 16, 256] {
        for (trig, t) in [
            ("libm", Trig::Libm),
            ("libm-calls", Trig::LibmCalls),
            ("poly", Trig::Poly),
        ] {
            let per_drone = (steps / drones as u64).max(1000);
            out.push(BatchRate {
                drones,
                trig,
                drone_steps_per_s: batch_physics_steps_per_second(drones, per_drone, t),
            });
        }
    }
    out
}
