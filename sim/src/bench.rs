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
