//! The DSL cascaded PID of gym-pybullet-drones (`DSLPIDControl`, reference/physics.md §3): position
//! loop → desired thrust and attitude → attitude loop → torques in PWM units → CF2X mixer → RPM.
//!
//! One deliberate change from the reference: the attitude loop's derivative uses the measured body
//! rates instead of finite differences of Euler angles, which spike at yaw wrap-around and on the first
//! call after a reset. Everything else (gains, clips, PWM limits, the un-halved rotation error) is kept.

use crate::config::{PidGains, Vehicle};
use crate::plant::Estimate;
use nalgebra::{Matrix3, Vector3};

/// Rows: motors M1..M4 (front-right, back-right, back-left, front-left); columns multiply the roll,
/// pitch and yaw torques [PWM units]. Matches `sim::params::ROTOR_LAYOUT`.
const MIXER: [[f64; 3]; 4] = [
    [-0.5, -0.5, -1.0],
    [-0.5, 0.5, 1.0],
    [0.5, 0.5, -1.0],
    [0.5, -0.5, 1.0],
];

/// Where the PID should take the vehicle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Target {
    pub pos: Vector3<f64>,
    pub vel: Vector3<f64>,
    pub yaw: f64,
}

impl Target {
    /// Hold still at `pos`, facing yaw 0.
    pub fn hold(pos: Vector3<f64>) -> Self {
        Target {
            pos,
            vel: Vector3::zeros(),
            yaw: 0.0,
        }
    }
}

/// Cascaded position/attitude PID with its integrators.
#[derive(Clone, Debug)]
pub struct Pid {
    vehicle: Vehicle,
    gains: PidGains,
    dt: f64,
    i_pos: Vector3<f64>,
    i_att: Vector3<f64>,
}

impl Pid {
    /// A PID that runs every `dt` seconds (the control period).
    pub fn new(vehicle: Vehicle, gains: PidGains, dt: f64) -> Self {
        Pid {
            vehicle,
            gains,
            dt,
            i_pos: Vector3::zeros(),
            i_att: Vector3::zeros(),
        }
    }

    /// Clear the integrators (start of an episode or a flight).
    pub fn reset(&mut self) {
        self.i_pos = Vector3::zeros();
        self.i_att = Vector3::zeros();
    }

    /// The integrators (position, attitude), for tests and telemetry.
    pub fn integrals(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.i_pos, self.i_att)
    }

    /// The control period [s].
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// One control step: motor speeds [RPM] that drive `est` toward `target`.
    pub fn control(&mut self, est: &Estimate, target: &Target) -> [f64; 4] {
        let g = &self.gains;
        let v = &self.vehicle;
        let r = *est.att.to_rotation_matrix().matrix();

        // Position loop → desired force in the world frame.
        let e_pos = target.pos - est.pos;
        let e_vel = target.vel - est.vel;
        self.i_pos += e_pos * self.dt;
        for k in 0..3 {
            self.i_pos[k] = self.i_pos[k].clamp(-g.i_pos_clip[k], g.i_pos_clip[k]);
        }
        let force = Vector3::from(g.p_for).component_mul(&e_pos)
            + Vector3::from(g.i_for).component_mul(&self.i_pos)
            + Vector3::from(g.d_for).component_mul(&e_vel)
            + Vector3::new(0.0, 0.0, v.mass * v.g);
        let thrust = force.dot(&r.column(2)).max(0.0);
        let pwm_thrust = ((thrust / (4.0 * v.kf)).sqrt() - v.pwm2rpm_const) / v.pwm2rpm_scale;

        // Desired attitude: body z along the force, body x toward the target yaw.
        let z_d = if force.norm() > 1e-9 {
            force.normalize()
        } else {
            Vector3::z()
        };
        let x_c = Vector3::new(target.yaw.cos(), target.yaw.sin(), 0.0);
        let y_d = z_d.cross(&x_c);
        let y_d = if y_d.norm() > 1e-9 {
            y_d.normalize()
        } else {
            Vector3::y()
        };
        let x_d = y_d.cross(&z_d);
        let r_d = Matrix3::from_columns(&[x_d, y_d, z_d]);

        // Attitude loop → torques [PWM units].
        let m = r_d.transpose() * r - r.transpose() * r_d;
        let e_rot = Vector3::new(m[(2, 1)], m[(0, 2)], m[(1, 0)]);
        let e_rate = -est.body_rates;
        self.i_att -= e_rot * self.dt;
        for k in 0..3 {
            self.i_att[k] = self.i_att[k].clamp(-g.i_att_clip[k], g.i_att_clip[k]);
        }
        let torque = -Vector3::from(g.p_tor).component_mul(&e_rot)
            + Vector3::from(g.d_tor).component_mul(&e_rate)
            + Vector3::from(g.i_tor).component_mul(&self.i_att);
        let torque = torque.map(|t| t.clamp(-g.torque_clip, g.torque_clip));

        std::array::from_fn(|i| {
            let mix = MIXER[i];
            let pwm = pwm_thrust + mix[0] * torque.x + mix[1] * torque.y + mix[2] * torque.z;
            v.pwm2rpm_scale * pwm.clamp(v.min_pwm, v.max_pwm) + v.pwm2rpm_const
        })
    }
}
