//! One simulated world: a quadrotor's state, its parameters, the wind, and the fixed-step clock.
//! The `sim` process and the in-process training environment both advance time through `World::step`.

use crate::params::Params;
use crate::physics::{self, State};
use crate::wind::{Frame, Wind};
use nalgebra::Vector3;

/// A quadrotor in a windy world, advanced at the physics rate.
#[derive(Clone, Debug)]
pub struct World {
    pub params: Params,
    pub state: State,
    pub wind: Wind,
    /// The frame `wind` is given in (a body-frame force turns with the vehicle).
    pub wind_frame: Frame,
    /// Index of the current RL step, for step-indexed wind schedules (the paper's training cycle).
    /// The caller advances it; the physics never reads it.
    pub rl_step: u64,
    steps: u64,
}

impl World {
    /// A drone at rest at `start`, the clock at zero.
    pub fn new(params: Params, start: Vector3<f64>, wind: Wind) -> Self {
        World {
            params,
            state: State::at_rest(start),
            wind,
            wind_frame: Frame::World,
            rl_step: 0,
            steps: 0,
        }
    }

    /// Simulation time [s]; counted in whole steps so it never drifts.
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.params.dt()
    }

    /// Physics steps taken since the start.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The clock moved on by `steps` physics steps taken elsewhere (a batched plant flew this
    /// world's state and hands it back).
    pub fn advance_clock(&mut self, steps: u64) {
        self.steps += steps;
    }

    /// The wind force acting now [N, world frame].
    pub fn wind_force(&self) -> Vector3<f64> {
        let f = self.wind.force(self.time(), self.rl_step);
        match self.wind_frame {
            Frame::World => f,
            Frame::Body => self.state.att * f,
        }
    }

    /// One physics step with the rotors commanded to `rpm`.
    pub fn step(&mut self, rpm: &[f64; 4]) {
        let f = self.wind_force();
        let dt = self.params.dt();
        physics::step(&self.params, &mut self.state, rpm, &f, dt);
        self.steps += 1;
    }

    /// One physics step with no applied force at all, neither the rotors' nor the wind's: gravity,
    /// the floor and the body's damping only. The paper's code ran one such PyBullet step after every
    /// action (PyBullet clears the applied forces after each `stepSimulation`, and its generic step
    /// called it once more after the closed loop).
    pub fn step_force_free(&mut self) {
        let dt = self.params.dt();
        physics::step(
            &self.params,
            &mut self.state,
            &[0.0; 4],
            &Vector3::zeros(),
            dt,
        );
        self.steps += 1;
    }

    /// Back to rest at `start` with the clock at zero (the wind schedule and RL-step index are kept, as
    /// the paper's code kept cycling its wind across episodes).
    pub fn reset(&mut self, start: Vector3<f64>) {
        self.state = State::at_rest(start);
        self.steps = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wind_in_the_world_pushes_the_drone() {
        let p = Params::cf2x_ideal();
        let h = p.hover_rpm();
        let mut w = World::new(
            p,
            Vector3::new(0.0, 0.0, 1.0),
            Wind::Constant(Vector3::x() * 0.027),
        );
        for _ in 0..240 {
            w.step(&[h; 4]);
        }
        assert!((w.time() - 1.0).abs() < 1e-12);
        assert!(
            (w.state.vel.x - 1.0).abs() < 1e-9,
            "a = F/m = 1 m/s² for 1 s"
        );
    }

    #[test]
    fn a_force_free_step_has_neither_thrust_nor_wind() {
        let p = Params::cf2x_pybullet(50.0);
        let h = p.hover_rpm();
        let mut w = World::new(
            p.clone(),
            Vector3::new(0.0, 0.0, 1.0),
            Wind::Constant(Vector3::x() * 0.05),
        );
        w.step_force_free();
        assert_eq!(w.steps(), 1);
        assert!((w.time() - 0.02).abs() < 1e-15);
        // From rest: gravity alone (the damping acts on the velocity it starts with, zero).
        assert_eq!(w.state.vel.x, 0.0, "no wind");
        assert!((w.state.vel.z + p.g * 0.02).abs() < 1e-12, "no thrust");
        // With the motors at hover the same step would have held the height and felt the wind.
        let mut held = World::new(
            p,
            Vector3::new(0.0, 0.0, 1.0),
            Wind::Constant(Vector3::x() * 0.05),
        );
        held.step(&[h; 4]);
        assert!(held.state.vel.z.abs() < 1e-12 && held.state.vel.x > 0.0);
    }

    #[test]
    fn bullet_damping_slows_a_coasting_body_by_its_law() {
        let p = Params::cf2x_pybullet(50.0);
        let h = p.hover_rpm();
        let mut w = World::new(p.clone(), Vector3::new(0.0, 0.0, 5.0), Wind::Calm);
        w.state.vel = Vector3::new(1.0, 0.0, 0.0);
        w.step(&[h; 4]);
        // dv = −(k + k·|v|)·v·dt with k = 0.04 (PyBullet's default) at |v| = 1.
        assert!(
            (w.state.vel.x - (1.0 - 0.08 * 0.02)).abs() < 1e-12,
            "{}",
            w.state.vel.x
        );
        let mut undamped = World::new(
            Params::cf2x_ideal(),
            Vector3::new(0.0, 0.0, 5.0),
            Wind::Calm,
        );
        undamped.state.vel = Vector3::new(1.0, 0.0, 0.0);
        undamped.step(&[h; 4]);
        assert_eq!(undamped.state.vel.x, 1.0);
    }

    #[test]
    fn a_body_frame_wind_turns_with_the_vehicle() {
        let mut w = World::new(
            Params::cf2x_ideal(),
            Vector3::new(0.0, 0.0, 1.0),
            Wind::Constant(Vector3::x() * 0.01),
        );
        w.wind_frame = Frame::Body;
        assert!(
            (w.wind_force() - Vector3::x() * 0.01).norm() < 1e-15,
            "level: as given"
        );
        // Yawed by 90°, the body x axis points along world y.
        w.state.att =
            nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        assert!((w.wind_force() - Vector3::y() * 0.01).norm() < 1e-12);
        w.wind_frame = Frame::World;
        assert_eq!(w.wind_force(), Vector3::x() * 0.01);
    }
}
