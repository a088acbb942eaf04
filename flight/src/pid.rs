//! The DSL cascaded PID of gym-pybullet-drones (`DSLPIDControl`, docs/sources.md, "Physics": the DSL PID): position
//! loop → desired thrust and attitude → attitude loop → torques in PWM units → CF2X mixer → RPM.
//!
//! One deliberate change from the reference by default: the attitude loop's derivative uses the
//! measured body rates instead of finite differences of Euler angles, which spike at yaw wrap-around
//! and on the first call after a reset (`RateError::EulerDifference` restores the reference's, for
//! the paper-code profile). Everything else (gains, clips, PWM limits, the un-halved rotation error)
//! is kept, but for a heading commanded exactly behind the nose, which the rotation error cannot see
//! (`off_the_dead_point`; never for the yaw-0 targets training flies).
//!
//! Two switches, off in the DSL configuration and on in the flight profile's (`PidGains`): a tilt
//! limit on the position loop's force, and a desaturating mixer that keeps the torques when a
//! motor would leave its PWM range.

use crate::config::{PidGains, RateError, Vehicle};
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
    /// Euler angles at the previous control step (`RateError::EulerDifference` only).
    last_rpy: Vector3<f64>,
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
            last_rpy: Vector3::zeros(),
        }
    }

    /// Clear the integrators (start of an episode or a flight), and the remembered Euler angles
    /// of the reference's rate difference.
    pub fn reset(&mut self) {
        self.i_pos = Vector3::zeros();
        self.i_att = Vector3::zeros();
        self.last_rpy = Vector3::zeros();
    }

    /// The integrators (position, attitude), for tests and telemetry.
    pub fn integrals(&self) -> (Vector3<f64>, Vector3<f64>) {
        (self.i_pos, self.i_att)
    }

    /// Set the integrators (position, attitude): a batched PID's state handed back to this one.
    pub fn set_integrals(&mut self, i_pos: Vector3<f64>, i_att: Vector3<f64>) {
        self.i_pos = i_pos;
        self.i_att = i_att;
    }

    /// The Euler angles remembered for `RateError::EulerDifference` (zero under `BodyRates`).
    pub fn last_rpy(&self) -> Vector3<f64> {
        self.last_rpy
    }

    /// Set the remembered Euler angles: a batched PID's state handed back to this one.
    pub fn set_last_rpy(&mut self, rpy: Vector3<f64>) {
        self.last_rpy = rpy;
    }

    /// The force the position integral adds [N, world frame]: what the loop has learnt of a steady
    /// disturbance such as wind.
    pub fn integral_force(&self) -> Vector3<f64> {
        Vector3::from(self.gains.i_for).component_mul(&self.i_pos)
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
        let mut force = Vector3::from(g.p_for).component_mul(&e_pos)
            + Vector3::from(g.i_for).component_mul(&self.i_pos)
            + Vector3::from(g.d_for).component_mul(&e_vel)
            + Vector3::new(0.0, 0.0, v.mass * v.g);
        if let Some(tilt) = g.max_tilt_rad {
            force = limit_tilt(&force, tilt, v.mass * v.g);
        }
        let thrust = force.dot(&r.column(2)).max(0.0);
        let pwm_thrust = ((thrust / (4.0 * v.kf)).sqrt() - v.pwm2rpm_const) / v.pwm2rpm_scale;

        // Desired attitude: body z along the force, body x toward the target yaw.
        let z_d = if force.norm() > 1e-9 {
            force.normalize()
        } else {
            Vector3::z()
        };
        let x_c = Vector3::new(target.yaw.cos(), target.yaw.sin(), 0.0);
        let x_c = off_the_dead_point(x_c, &r, target.yaw);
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
        let e_rate = match g.rate_error {
            RateError::BodyRates => -est.body_rates,
            RateError::EulerDifference => {
                let rpy = est.rpy();
                let d = -(rpy - self.last_rpy) / self.dt;
                self.last_rpy = rpy;
                d
            }
        };
        self.i_att -= e_rot * self.dt;
        for k in 0..3 {
            self.i_att[k] = self.i_att[k].clamp(-g.i_att_clip[k], g.i_att_clip[k]);
        }
        let torque = -Vector3::from(g.p_tor).component_mul(&e_rot)
            + Vector3::from(g.d_tor).component_mul(&e_rate)
            + Vector3::from(g.i_tor).component_mul(&self.i_att);
        let torque = torque.map(|t| t.clamp(-g.torque_clip, g.torque_clip));

        let mut pwm: [f64; 4] = std::array::from_fn(|i| {
            let mix = MIXER[i];
            pwm_thrust + mix[0] * torque.x + mix[1] * torque.y + mix[2] * torque.z
        });
        if g.desaturate {
            desaturate(&mut pwm, v.min_pwm, v.max_pwm);
        }
        pwm.map(|p| v.pwm2rpm_scale * p.clamp(v.min_pwm, v.max_pwm) + v.pwm2rpm_const)
    }
}

/// The yaw loop's one blind spot: a heading exactly opposite the nose. The rotation error is
/// 2·sin(180°) = 0 there, so a vehicle that faces exactly away from its target heading (a sim that
/// starts at yaw 0 told to face west) never starts to turn; one a hair off it turns the short way,
/// as every other heading does, wrap-around included. So the target is moved a milliradian
/// counter-clockwise when it is within 45 µrad of the dead point. Only for a non-zero target yaw:
/// every target the training env and the batched PID fly has yaw 0, and keeps the reference's bits.
fn off_the_dead_point(x_c: Vector3<f64>, r: &Matrix3<f64>, yaw: f64) -> Vector3<f64> {
    const NUDGE_RAD: f64 = 1e-3;
    let nose = Vector3::new(r[(0, 0)], r[(1, 0)], 0.0);
    if yaw == 0.0 || nose.norm() < 1e-6 || nose.normalize().dot(&x_c) > -1.0 + 1e-9 {
        return x_c;
    }
    let (s, c) = NUDGE_RAD.sin_cos();
    Vector3::new(c * x_c.x - s * x_c.y, s * x_c.x + c * x_c.y, 0.0)
}

/// The force with its horizontal part scaled down so its direction is within `tilt` of vertical,
/// and its vertical part at least 5 % of the weight (never below the horizon).
fn limit_tilt(force: &Vector3<f64>, tilt: f64, weight: f64) -> Vector3<f64> {
    let fz = force.z.max(0.05 * weight);
    let h = force.xy().norm();
    let h_max = fz * tilt.tan();
    let s = if h > h_max { h_max / h } else { 1.0 };
    Vector3::new(force.x * s, force.y * s, fz)
}

/// Shift all four motor commands together so none leaves [lo, hi] when the spread allows (the
/// top wins when it does not): the torques, which live in the differences, survive.
fn desaturate(pwm: &mut [f64; 4], lo: f64, hi: f64) {
    let min = pwm.iter().copied().fold(f64::INFINITY, f64::min);
    let max = pwm.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let shift = if max > hi {
        hi - max
    } else if min < lo {
        (lo - min).min(hi - max)
    } else {
        0.0
    };
    pwm.iter_mut().for_each(|p| *p += shift);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tilt_limit_scales_the_horizontal_force_and_keeps_it_above_the_horizon() {
        let w = 0.27;
        let f = limit_tilt(&Vector3::new(0.3, 0.4, 0.25), 45f64.to_radians(), w);
        assert!((f.xy().norm() - 0.25).abs() < 1e-12, "|h| = fz·tan 45°");
        assert!((f.x / f.y - 0.75).abs() < 1e-12, "direction kept");
        let small = Vector3::new(0.01, 0.0, 0.3);
        assert_eq!(
            limit_tilt(&small, 1.0, w),
            small,
            "inside the limit: unchanged"
        );
        let down = limit_tilt(&Vector3::new(0.1, 0.0, -0.5), 1.0, w);
        assert!(
            (down.z - 0.05 * w).abs() < 1e-12 && down.x > 0.0,
            "never below the horizon"
        );
    }

    #[test]
    fn desaturation_keeps_the_differences() {
        let mut p = [9000.0, 11000.0, 10000.0, 12000.0];
        desaturate(&mut p, 10_000.0, 65_535.0);
        assert_eq!(p, [10_000.0, 12_000.0, 11_000.0, 13_000.0]);
        let mut p = [60_000.0, 66_535.0, 62_000.0, 61_000.0];
        desaturate(&mut p, 10_000.0, 65_535.0);
        assert_eq!(
            p,
            [59_000.0, 65_535.0, 61_000.0, 60_000.0],
            "the top is capped as the firmware does"
        );
        let mut p = [20_000.0; 4];
        desaturate(&mut p, 10_000.0, 65_535.0);
        assert_eq!(p, [20_000.0; 4], "in range: untouched");
    }

    #[test]
    fn the_dsl_configuration_has_both_switches_off() {
        let g = PidGains::default();
        assert!(g.max_tilt_rad.is_none() && !g.desaturate);
        assert_eq!(g.rate_error, RateError::BodyRates);
    }

    #[test]
    fn the_reference_rate_error_differences_the_euler_angles() {
        use nalgebra::UnitQuaternion;
        let gains = PidGains {
            rate_error: RateError::EulerDifference,
            ..PidGains::default()
        };
        let est = |roll: f64, rate: f64| Estimate {
            pos: Vector3::new(0.0, 0.0, 1.0),
            att: UnitQuaternion::from_euler_angles(roll, 0.0, 0.0),
            vel: Vector3::zeros(),
            body_rates: Vector3::new(rate, 0.0, 0.0),
            time: 0.0,
        };
        let target = Target::hold(Vector3::new(0.0, 0.0, 1.0));
        let dt = 0.02;
        // Rolled 0.01 rad since the last step and rolling at 0.5 rad/s: the reference sees 0.5 rad/s
        // from the angles, the gyro says 0.5 too; with the gyro at 0 only the difference counts.
        let mut reference = Pid::new(Vehicle::default(), gains.clone(), dt);
        let mut gyro_still = Pid::new(Vehicle::default(), gains, dt);
        let mut gyro = Pid::new(Vehicle::default(), PidGains::default(), dt);
        for p in [&mut reference, &mut gyro_still, &mut gyro] {
            p.control(&est(0.0, 0.0), &target);
        }
        let a = reference.control(&est(0.01, 0.5), &target);
        let b = gyro_still.control(&est(0.01, 0.0), &target);
        let c = gyro.control(&est(0.01, 0.5), &target);
        assert_eq!(a, b, "the Euler difference ignores the gyro");
        assert!(
            a.iter().zip(&c).all(|(x, y)| (x - y).abs() < 1e-6),
            "{a:?} vs {c:?}"
        );
        // After a reset the remembered angles are zero again.
        reference.reset();
        gyro_still.reset();
        assert_eq!(
            reference.control(&est(0.01, 0.0), &target),
            gyro_still.control(&est(0.01, 0.0), &target)
        );
    }

    /// Fly the flight profile's PID on the sim holding (0, 0, 1) facing `yaw`, from rest there
    /// facing `from` [rad], for `seconds`: the heading error at the end [rad], when it last came
    /// within 1° [s], and the worst position error on the way [m].
    fn fly_heading(from: f64, yaw: f64, seconds: f64) -> (f64, f64, f64) {
        use crate::home::wrap_pi;
        use nalgebra::UnitQuaternion;
        let cfg = crate::Config::flight();
        let dt = 1.0 / 240.0;
        let mut pid = Pid::new(cfg.vehicle, cfg.pid, dt);
        let hold = Vector3::new(0.0, 0.0, 1.0);
        let mut w = sim::World::new(sim::Params::cf2x(), hold, sim::Wind::Calm);
        w.state.att = UnitQuaternion::from_euler_angles(0.0, 0.0, from);
        let target = Target {
            yaw,
            ..Target::hold(hold)
        };
        let (mut worst, mut within_since) = (0.0f64, f64::NAN);
        for k in 0..(seconds / dt).round() as usize {
            let e = Estimate {
                pos: w.state.pos,
                att: w.state.att,
                vel: w.state.vel,
                body_rates: w.state.body_rates,
                time: w.time(),
            };
            let rpm = pid.control(&e, &target);
            w.step(&rpm);
            worst = worst.max((w.state.pos - hold).norm());
            let err = wrap_pi(w.state.att.euler_angles().2 - yaw).abs();
            if err >= 1f64.to_radians() {
                within_since = f64::NAN;
            } else if within_since.is_nan() {
                within_since = (k + 1) as f64 * dt;
            }
        }
        let end = wrap_pi(w.state.att.euler_angles().2 - yaw);
        (end, within_since, worst)
    }

    /// The yaw loop flies a commanded heading the short way round, across ±180° too, and holds
    /// the point while it turns; a heading exactly behind the nose turns as well.
    #[test]
    fn the_yaw_loop_turns_to_any_heading_the_short_way() {
        let deg = f64::to_radians;
        for (from, to) in [
            (0.0, 90.0),
            (0.0, -90.0),
            (170.0, -170.0),
            (-170.0, 170.0),
            (0.0, 179.0),
            (0.0, 180.0),
            (90.0, -90.0),
        ] {
            let (end, within, worst) = fly_heading(deg(from), deg(to), 8.0);
            assert!(
                end.abs() < deg(0.5),
                "{from}° → {to}°: {:.2}° off",
                end.to_degrees()
            );
            assert!(
                within < 4.0,
                "{from}° → {to}°: within 1° only after {within} s"
            );
            assert!(worst < 0.01, "{from}° → {to}°: {worst} m off the point");
        }
        // Across ±180° the short way is 20°: as quick as any 20° turn.
        let (_, across, _) = fly_heading(deg(170.0), deg(-170.0), 8.0);
        let (_, plain, _) = fly_heading(deg(10.0), deg(30.0), 8.0);
        assert!((across - plain).abs() < 0.05, "{across} vs {plain}");
    }
}
