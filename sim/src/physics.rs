//! CF2X rigid-body dynamics: rotor thrusts and torques from four RPMs, Euler's rotational equation,
//! rotor drag, ground effect, a floor, and one semi-implicit Euler step (docs/sources.md, "Physics": one physics step).
//!
//! Frames: world x, y horizontal and z up (the paper's frame); body x forward, y left, z up.

use crate::params::{Params, ROTOR_LAYOUT};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// The full physical state of one quadrotor, SI units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Position of the centre of mass in the world frame [m].
    pub pos: Vector3<f64>,
    /// Attitude: rotation from body to world.
    pub att: UnitQuaternion<f64>,
    /// Linear velocity in the world frame [m/s].
    pub vel: Vector3<f64>,
    /// Angular velocity in the body frame [rad/s] (what a gyro measures).
    pub body_rates: Vector3<f64>,
    /// Rotor speeds acting in the last step [RPM] (after the motor lag, when it is on).
    pub rpm: [f64; 4],
}

impl State {
    /// At rest, level, at `pos`, motors stopped.
    pub fn at_rest(pos: Vector3<f64>) -> Self {
        State {
            pos,
            att: UnitQuaternion::identity(),
            vel: Vector3::zeros(),
            body_rates: Vector3::zeros(),
            rpm: [0.0; 4],
        }
    }

    /// Roll, pitch, yaw [rad] with R = Rz(yaw)·Ry(pitch)·Rx(roll), PyBullet's `getEulerFromQuaternion`,
    /// i.e. the r, p, y of the paper's observation (eq. obs_space).
    pub fn rpy(&self) -> Vector3<f64> {
        let (r, p, y) = self.att.euler_angles();
        Vector3::new(r, p, y)
    }

    /// Angular velocity in the world frame [rad/s]: the w_x, w_y, w_z of the paper's observation
    /// (PyBullet's `getBaseVelocity` reports the world-frame rate).
    pub fn omega_world(&self) -> Vector3<f64> {
        self.att * self.body_rates
    }
}

/// What acted on the body during one step, for tests and diagnostics.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Wrench {
    /// Net force in the world frame, gravity included [N].
    pub force: Vector3<f64>,
    /// Torque in the body frame [N·m].
    pub torque: Vector3<f64>,
}

/// Per-rotor thrust [N] with ground effect added when it is on and the drone is not upside down.
/// `r` is the body-to-world rotation matrix of `s`.
fn rotor_thrusts(p: &Params, s: &State, r: &Matrix3<f64>, rpm: &[f64; 4]) -> [f64; 4] {
    let mut f = rpm.map(|w| p.kf * w * w);
    if let Some(g) = p.motor_gain {
        f.iter_mut().zip(g).for_each(|(fi, gi)| *fi *= gi);
    }
    // gym-pybullet-drones applies ground effect only for |roll|, |pitch| < π/2, i.e. while the body
    // z axis points up: R[2,2] = cos(roll)·cos(pitch) > 0.
    if p.ground_effect && r[(2, 2)] > 0.0 {
        let d = p.rotor_offset();
        let clip = p.ground_effect_clip();
        // Only the world z of each rotor matters: z_i = z + R[2,0]·x_i + R[2,1]·y_i.
        let (r20, r21) = (r[(2, 0)], r[(2, 1)]);
        for (fi, &(sx, sy, _)) in f.iter_mut().zip(ROTOR_LAYOUT.iter()) {
            let h = (s.pos.z + d * (r20 * sx + r21 * sy)).max(clip);
            let ratio = p.prop_radius / (4.0 * h);
            *fi *= 1.0 + p.gnd_eff_coeff * ratio * ratio;
        }
    }
    f
}

/// Force (world frame) and torque (body frame) on the body for the given rotor speeds and external
/// world-frame force.
pub fn wrench(p: &Params, s: &State, rpm: &[f64; 4], f_ext: &Vector3<f64>) -> Wrench {
    let r = *s.att.to_rotation_matrix().matrix();
    let f = rotor_thrusts(p, s, &r, rpm);
    let d = p.rotor_offset();
    let mut torque = Vector3::zeros();
    for (i, &(sx, sy, yaw_sign)) in ROTOR_LAYOUT.iter().enumerate() {
        torque.x += d * sy * f[i];
        torque.y -= d * sx * f[i];
        let gain = p.motor_gain.map_or(1.0, |g| g[i]);
        torque.z += yaw_sign * p.km * rpm[i] * rpm[i] * gain;
    }
    let thrust = f.iter().sum::<f64>();
    let mut force = r.column(2) * thrust + f_ext;
    force.z -= p.weight();
    if p.drag {
        let omega_sum: f64 = rpm.iter().sum::<f64>() * (2.0 * std::f64::consts::PI / 60.0);
        force -= omega_sum * Vector3::from(p.drag_coeff).component_mul(&s.vel);
    }
    if let Some(k) = p.bullet_damping {
        // btMultiBody's base damping: linear in the rate plus a quadratic part, both with k.
        force -= p.mass * s.vel * (k + k * s.vel.norm());
        let w = s.body_rates;
        torque -= Vector3::from(p.inertia).component_mul(&w) * (k + k * w.norm());
    }
    Wrench { force, torque }
}

/// Advance `s` by one physics step of `dt` seconds under commanded rotor speeds `rpm_cmd` [RPM] and an
/// external world-frame force `f_ext` [N] (wind).
///
/// Semi-implicit Euler as gym-pybullet-drones' DYN model after its fixes: velocities first, then the
/// position with the new velocity and the attitude by the exact quaternion exponential of the new body
/// rate. A floor at z = 0: a body that would sink below it comes to rest on it, level, keeping its yaw,
/// and does not slide.
pub fn step(p: &Params, s: &mut State, rpm_cmd: &[f64; 4], f_ext: &Vector3<f64>, dt: f64) {
    let rpm = match p.motor_tau {
        None => *rpm_cmd,
        Some(tau) => {
            let k = 1.0 - (-dt / tau).exp();
            std::array::from_fn(|i| s.rpm[i] + k * (rpm_cmd[i] - s.rpm[i]))
        }
    };
    let w = wrench(p, s, &rpm, f_ext);
    let j = Vector3::from(p.inertia);
    let omega = s.body_rates;
    let omega_dot = (w.torque - omega.cross(&j.component_mul(&omega))).component_div(&j);

    let before = s.pos;
    s.vel += dt * w.force / p.mass;
    s.body_rates += dt * omega_dot;
    s.pos += dt * s.vel;
    s.att *= UnitQuaternion::from_scaled_axis(s.body_rates * dt);
    s.att.renormalize_fast();
    s.rpm = rpm;

    if s.pos.z < 0.0 {
        // Resting on the floor: friction holds it in place (μ·m·g ≈ 0.13 N beats any wind we fly in).
        s.pos = Vector3::new(before.x, before.y, 0.0);
        s.vel = Vector3::zeros();
        s.body_rates = Vector3::zeros();
        let (_, _, yaw) = s.att.euler_angles();
        s.att = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hover_state(z: f64) -> State {
        State::at_rest(Vector3::new(0.0, 0.0, z))
    }

    fn run(p: &Params, s: &mut State, rpm: [f64; 4], f_ext: Vector3<f64>, seconds: f64) {
        let n = (seconds * p.physics_hz).round() as usize;
        for _ in 0..n {
            step(p, s, &rpm, &f_ext, p.dt());
        }
    }

    #[test]
    fn hover_rpm_holds_altitude_without_drag_or_ground_effect() {
        let p = Params::cf2x_ideal();
        let mut s = hover_state(1.0);
        let h = p.hover_rpm();
        run(&p, &mut s, [h; 4], Vector3::zeros(), 10.0);
        assert!(
            (s.pos - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-3,
            "{:?}",
            s.pos
        );
        assert!(s.att.angle() < 1e-9);
    }

    #[test]
    fn free_fall_matches_half_g_t_squared() {
        let p = Params::cf2x_ideal();
        let mut s = hover_state(10.0);
        let t = 1.0;
        run(&p, &mut s, [0.0; 4], Vector3::zeros(), t);
        let fallen = 10.0 - s.pos.z;
        let exact = 0.5 * p.g * t * t;
        // Semi-implicit Euler overshoots ½gt² by g·t·dt/2 exactly.
        assert!(
            (fallen - exact).abs() <= 0.5 * p.g * t * p.dt() + 1e-9,
            "{fallen} vs {exact}"
        );
        assert!((s.vel.z + p.g * t).abs() < 1e-9);
    }

    #[test]
    fn differential_yaw_gives_torque_over_izz() {
        let p = Params::cf2x_ideal();
        let mut s = hover_state(1.0);
        let h = p.hover_rpm();
        let dw = 500.0;
        // Raise the +1 (CW) rotors, lower the −1 ones by the same amount.
        let rpm = [h - dw, h + dw, h - dw, h + dw];
        let tau_z = p.km * (2.0 * (h + dw).powi(2) - 2.0 * (h - dw).powi(2));
        step(&p, &mut s, &rpm, &Vector3::zeros(), p.dt());
        let omega_dot = s.body_rates.z / p.dt();
        assert!((omega_dot - tau_z / p.inertia[2]).abs() < 1e-9 * omega_dot.abs());
        assert!(s.body_rates.x.abs() < 1e-12 && s.body_rates.y.abs() < 1e-12);
        assert!(
            omega_dot > 0.0,
            "CW rotors' reaction yaws the body counter-clockwise (+z)"
        );
    }

    #[test]
    fn motor_pairs_tilt_the_body_the_way_physics_md_says() {
        let p = Params::cf2x_ideal();
        let h = p.hover_rpm();
        let up = h + 300.0;
        // (rotors raised, expected sign of body rate x, y) — front = rotors 0 and 3, left = 2 and 3.
        let cases = [
            ([up, h, h, up], (0.0, -1.0)), // front up → nose up = negative pitch about body y
            ([h, up, up, h], (0.0, 1.0)),  // back up → nose down
            ([h, h, up, up], (1.0, 0.0)),  // left up → roll right = positive about body x
            ([up, up, h, h], (-1.0, 0.0)), // right up → roll left
        ];
        for (rpm, (sx, sy)) in cases {
            let (sx, sy): (f64, f64) = (sx, sy);
            let mut s = hover_state(1.0);
            run(&p, &mut s, rpm, Vector3::zeros(), 0.05);
            let w = s.body_rates;
            assert_eq!(w.x.signum() * sx.abs(), sx, "{rpm:?} gave {w:?}");
            assert_eq!(w.y.signum() * sy.abs(), sy, "{rpm:?} gave {w:?}");
            if sx == 0.0 {
                assert!(w.x.abs() < 1e-9);
            } else {
                assert!(w.y.abs() < 1e-9);
            }
        }
        // Nose up: the body x axis points above the horizon.
        let mut s = hover_state(1.0);
        run(&p, &mut s, [up, h, h, up], Vector3::zeros(), 0.05);
        assert!((s.att * Vector3::x()).z > 0.0);
    }

    #[test]
    fn constant_wind_gives_f_over_m() {
        let p = Params::cf2x_ideal();
        let mut s = hover_state(1.0);
        let f = Vector3::new(0.05, -0.03, 0.02);
        let h = p.hover_rpm();
        let t = 0.5;
        run(&p, &mut s, [h; 4], f, t);
        let a = f / p.mass;
        assert!((s.vel - a * t).norm() < 1e-9, "{:?}", s.vel);
    }

    #[test]
    fn quaternion_stays_unit_over_a_million_steps() {
        // Spin about each principal axis in turn so the attitude visits every orientation. (Off-axis free
        // tumbling is unstable under explicit Euler for the gyroscopic term, as in gym-pybullet-drones;
        // the PID keeps the rates small in flight, where the growth is negligible.)
        let p = Params::cf2x_ideal();
        let mut s = hover_state(1000.0);
        let h = p.hover_rpm();
        for i in 0..1_000_000 {
            let axis = (i / 1000) % 3;
            s.body_rates = Vector3::zeros();
            s.body_rates[axis] = 7.0 + axis as f64;
            step(&p, &mut s, &[h; 4], &Vector3::zeros(), p.dt());
            s.pos = Vector3::new(0.0, 0.0, 1000.0);
            s.vel = Vector3::zeros();
        }
        let norm = s.att.quaternion().norm();
        assert!((norm - 1.0).abs() < 1e-12, "{norm}");
        assert!(s.att.angle() > 0.0);
    }

    #[test]
    fn resting_on_the_floor_with_motors_off_stays_at_rest() {
        let p = Params::cf2x();
        let mut s = State::at_rest(Vector3::zeros());
        run(&p, &mut s, [0.0; 4], Vector3::zeros(), 5.0);
        assert_eq!(s.pos, Vector3::zeros());
        assert_eq!(s.vel, Vector3::zeros());
        // Below hover thrust on the floor, even with ground effect, it does not lift or sink.
        run(&p, &mut s, [0.7 * p.hover_rpm(); 4], Vector3::zeros(), 5.0);
        assert_eq!(s.pos, Vector3::zeros());
    }

    #[test]
    fn sideways_wind_does_not_slide_a_drone_resting_on_the_floor() {
        let p = Params::cf2x();
        let mut s = State::at_rest(Vector3::new(2.0, 0.0, 0.0));
        run(&p, &mut s, [0.0; 4], Vector3::new(0.1, -0.05, 0.0), 3.0);
        assert_eq!(s.pos, Vector3::new(2.0, 0.0, 0.0));
    }

    #[test]
    fn falling_onto_the_floor_never_passes_through() {
        let p = Params::cf2x();
        let mut s = hover_state(0.5);
        s.vel = Vector3::new(1.0, 0.0, -5.0);
        for _ in 0..1000 {
            step(&p, &mut s, &[0.0; 4], &Vector3::zeros(), p.dt());
            assert!(s.pos.z >= 0.0);
        }
        assert_eq!(s.vel, Vector3::zeros());
    }

    #[test]
    fn ground_effect_raises_thrust_by_the_neural_lander_factor() {
        let p = Params::cf2x();
        let h = p.hover_rpm();
        for z in [0.0, 0.02, 0.1, 0.3] {
            let s = hover_state(z);
            let f = rotor_thrusts(&p, &s, &Matrix3::identity(), &[h; 4]);
            let hz = z.max(p.ground_effect_clip());
            let factor = 1.0 + p.gnd_eff_coeff * (p.prop_radius / (4.0 * hz)).powi(2);
            for fi in f {
                assert!((fi - p.kf * h * h * factor).abs() < 1e-15);
            }
        }
        // The documented figures: +26.7 % at the clip height, about 3.8 % at 0.1 m.
        let eye = Matrix3::identity();
        let boost =
            |z: f64| rotor_thrusts(&p, &hover_state(z), &eye, &[h; 4])[0] / (p.kf * h * h) - 1.0;
        assert!((boost(0.0) - 4.0 / 15.0).abs() < 1e-6);
        assert!((boost(0.1) - 0.038).abs() < 0.001);
        let upside_down = State {
            att: UnitQuaternion::from_euler_angles(3.0, 0.0, 0.0),
            ..hover_state(0.1)
        };
        let r = *upside_down.att.to_rotation_matrix().matrix();
        assert_eq!(
            rotor_thrusts(&p, &upside_down, &r, &[h; 4])[0],
            p.kf * h * h
        );
    }

    #[test]
    fn drag_opposes_velocity_scaled_by_rotor_speed() {
        let p = Params::cf2x();
        let h = p.hover_rpm();
        let mut s = hover_state(2.0);
        s.vel = Vector3::new(1.0, 0.0, 0.0);
        let w = wrench(&p, &s, &[h; 4], &Vector3::zeros());
        let omega_sum = 4.0 * h * 2.0 * std::f64::consts::PI / 60.0;
        assert!((w.force.x + omega_sum * p.drag_coeff[0]).abs() < 1e-12);
        assert!(
            (w.force.x + 0.0056).abs() < 2e-4,
            "about −0.0056 N per m/s at hover"
        );
    }

    #[test]
    fn motor_lag_is_first_order() {
        let p = Params {
            motor_tau: Some(0.05),
            ..Params::cf2x_ideal()
        };
        let mut s = hover_state(5.0);
        run(&p, &mut s, [10_000.0; 4], Vector3::zeros(), 0.05);
        let frac = s.rpm[0] / 10_000.0;
        assert!((frac - (1.0 - (-1.0f64).exp())).abs() < 1e-9, "{frac}");
    }

    #[test]
    fn same_inputs_same_bits() {
        let p = Params::cf2x();
        let go = || {
            let mut s = hover_state(0.0);
            for i in 0..5000 {
                let k = (i % 17) as f64 * 100.0;
                let rpm = [15_000.0 + k, 14_800.0, 14_900.0 - k, 15_100.0];
                step(&p, &mut s, &rpm, &Vector3::new(0.01, 0.0, -0.02), p.dt());
            }
            s
        };
        let (a, b) = (go(), go());
        assert_eq!(a.pos.map(f64::to_bits), b.pos.map(f64::to_bits));
        assert_eq!(
            a.att.coords.map(f64::to_bits),
            b.att.coords.map(f64::to_bits)
        );
    }
}
