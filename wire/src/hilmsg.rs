//! The HIL wire convention between `sim` and the autopilot (both compile this file; the sim by path):
//! which messages carry what, in which frame, at which scale.
//!
//! - sim → autopilot, one datagram per control period: ODOMETRY (true pose and twist; pose in
//!   LOCAL_NED, attitude body FRD → NED, velocity in LOCAL_NED, rates body FRD) followed by
//!   HIL_SENSOR (IMU in body FRD, baro, `time_usec` = the simulation clock). Both carry the same
//!   `time_usec`, which names the sample.
//! - autopilot → sim: HIL_ACTUATOR_CONTROLS with `time_usec` echoing the sample it answers (so the
//!   lockstep sim can tell a fresh answer from a stale duplicate) and `controls[0..4]` = motor speed
//!   / full-scale RPM (the airframe's MAX_RPM), in the Crazyflie motor order M1..M4; HEARTBEAT.
//!   `controls[FORCE_FREE_CHANNEL]` = 1 (motors 0) asks for a period with no applied force at all,
//!   the wind included: the paper-code profile's force-free step after each action, which the sim
//!   cannot tell from the motor commands alone (a stopped motor still feels the wind).
//!
//! Floats on the wire are f32: the only difference between a flight over UDP and the in-process env.

use crate::frames;
use mavlink::dialects::common::*;
use nalgebra::{UnitQuaternion, Vector3};

/// The autopilot's MAVLink identity (system 1, MAV_COMP_ID_AUTOPILOT1).
pub const AUTOPILOT_SYSID: u8 = 1;
pub const AUTOPILOT_COMPID: u8 = 1;
/// The simulator speaks as part of vehicle 1, component 200 (unassigned in common.xml).
pub const SIM_COMPID: u8 = 200;

/// CF2X thrust-to-weight ratio; with mass, g and kf it fixes the full-scale RPM of the motor
/// commands on the wire.
pub const CF2X_THRUST2WEIGHT: f64 = 2.25;

/// Full-scale RPM √(t2w·m·g / 4kf), computed with the same operations as `sim::Params::max_rpm` so
/// both ends agree to the last bit.
pub fn full_scale_rpm(thrust2weight: f64, mass: f64, g: f64, kf: f64) -> f64 {
    (thrust2weight * (mass * g) / (4.0 * kf)).sqrt()
}

/// Four motor speeds [RPM] → the 16 normalised actuator controls.
pub fn controls_from_rpm(rpm: &[f64; 4], full_scale: f64) -> [f32; 16] {
    let mut c = [0f32; 16];
    for (ci, r) in c.iter_mut().zip(rpm) {
        *ci = (r / full_scale) as f32;
    }
    c
}

/// Actuator controls → motor speeds, refusing to spin a motor on NaN and clamping to [0, 1].
pub fn rpm_from_controls(c: &[f32; 16], full_scale: f64) -> [f64; 4] {
    std::array::from_fn(|i| {
        let x = c[i] as f64;
        if x.is_finite() {
            x.clamp(0.0, 1.0) * full_scale
        } else {
            0.0
        }
    })
}

/// What the sim reports each control period (marq's frames: world ENU, body FLU, SI units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Truth {
    pub time_usec: u64,
    pub pos: Vector3<f64>,
    pub att: UnitQuaternion<f64>,
    pub vel: Vector3<f64>,
    pub body_rates: Vector3<f64>,
    /// Accelerometer reading (specific force) in the body frame [m/s²].
    pub specific_force: Vector3<f64>,
}

/// ODOMETRY + HIL_SENSOR for one sample.
pub fn sensor_messages(t: &Truth) -> [MavMessage; 2] {
    let p = frames::enu_to_ned(&t.pos);
    let v = frames::enu_to_ned(&t.vel);
    let w = frames::flu_to_frd(&t.body_rates);
    let a = frames::flu_to_frd(&t.specific_force);
    let mut cov = [0f32; 21];
    cov[0] = f32::NAN; // unknown covariance, as the message defines it
    let odo = ODOMETRY_DATA {
        time_usec: t.time_usec,
        x: p.x as f32,
        y: p.y as f32,
        z: p.z as f32,
        q: frames::quat_to_wxyz(&frames::att_enu_to_ned(&t.att)),
        vx: v.x as f32,
        vy: v.y as f32,
        vz: v.z as f32,
        rollspeed: w.x as f32,
        pitchspeed: w.y as f32,
        yawspeed: w.z as f32,
        pose_covariance: cov,
        velocity_covariance: cov,
        frame_id: MavFrame::MAV_FRAME_LOCAL_NED,
        child_frame_id: MavFrame::MAV_FRAME_LOCAL_NED,
    };
    // Barometer from the standard atmosphere at 488 m (the fixed home altitude) plus the height.
    let alt = 488.0 + t.pos.z;
    let pressure_hpa = 1013.25 * (1.0 - 2.25577e-5 * alt).powf(5.25588);
    // Earth field at home in body FRD for a level vehicle facing north, rotated with the attitude.
    let mag_ned = Vector3::new(0.21, 0.0, 0.42);
    let mag_body = frames::att_enu_to_ned(&t.att).inverse() * mag_ned;
    let all = HilSensorUpdatedFlags::from_bits_truncate(0x1FFF);
    let imu = HIL_SENSOR_DATA {
        time_usec: t.time_usec,
        xacc: a.x as f32,
        yacc: a.y as f32,
        zacc: a.z as f32,
        xgyro: w.x as f32,
        ygyro: w.y as f32,
        zgyro: w.z as f32,
        xmag: mag_body.x as f32,
        ymag: mag_body.y as f32,
        zmag: mag_body.z as f32,
        abs_pressure: pressure_hpa as f32,
        diff_pressure: 0.0,
        pressure_alt: alt as f32,
        temperature: 15.0,
        fields_updated: all,
    };
    [MavMessage::ODOMETRY(odo), MavMessage::HIL_SENSOR(imu)]
}

/// The pose and twist in an ODOMETRY message, back in marq's frames; `None` if it is not ours
/// (wrong frames) or not finite.
pub fn truth_from_odometry(o: &ODOMETRY_DATA) -> Option<Truth> {
    if o.frame_id != MavFrame::MAV_FRAME_LOCAL_NED
        || o.child_frame_id != MavFrame::MAV_FRAME_LOCAL_NED
    {
        return None;
    }
    let f = [
        o.x,
        o.y,
        o.z,
        o.vx,
        o.vy,
        o.vz,
        o.rollspeed,
        o.pitchspeed,
        o.yawspeed,
    ];
    if !f.iter().all(|x| x.is_finite()) {
        return None;
    }
    let q = frames::quat_from_wxyz(&o.q)?;
    let v3 = |a: f32, b: f32, c: f32| Vector3::new(a as f64, b as f64, c as f64);
    Some(Truth {
        time_usec: o.time_usec,
        pos: frames::ned_to_enu(&v3(o.x, o.y, o.z)),
        att: frames::att_ned_to_enu(&q),
        vel: frames::ned_to_enu(&v3(o.vx, o.vy, o.vz)),
        body_rates: frames::frd_to_flu(&v3(o.rollspeed, o.pitchspeed, o.yawspeed)),
        specific_force: Vector3::zeros(),
    })
}

/// The actuator channel (unused by a quadrotor) that marks a force-free period.
pub const FORCE_FREE_CHANNEL: usize = 15;

/// Whether the controls ask for a force-free period (motors off and no wind).
pub fn is_force_free(c: &[f32; 16]) -> bool {
    c[FORCE_FREE_CHANNEL] == 1.0
}

/// The autopilot's HEARTBEAT to the sim (the sim's peer is the live sender of these, as 1/1).
pub fn heartbeat(armed: bool, custom_mode: u32) -> MavMessage {
    let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    if armed {
        base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode,
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_GENERIC,
        base_mode: base,
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// The motor command answering sample `time_usec`.
pub fn actuator_message(
    time_usec: u64,
    rpm: &[f64; 4],
    full_scale: f64,
    armed: bool,
) -> MavMessage {
    let mode = if armed {
        MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED
    } else {
        MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    };
    MavMessage::HIL_ACTUATOR_CONTROLS(HIL_ACTUATOR_CONTROLS_DATA {
        time_usec,
        flags: HilActuatorControlsFlags::HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP,
        controls: controls_from_rpm(rpm, full_scale),
        mode,
    })
}

/// The force-free period answering sample `time_usec`: motors off, and the marker that asks the
/// sim to leave the wind out too.
pub fn force_free_message(time_usec: u64, armed: bool) -> MavMessage {
    let mut m = actuator_message(time_usec, &[0.0; 4], 1.0, armed);
    if let MavMessage::HIL_ACTUATOR_CONTROLS(a) = &mut m {
        a.controls[FORCE_FREE_CHANNEL] = 1.0;
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truth_survives_the_wire_to_float_precision() {
        let t = Truth {
            time_usec: 20_833,
            pos: Vector3::new(2.0, -0.3, 0.7),
            att: UnitQuaternion::from_euler_angles(0.05, -0.1, 0.4),
            vel: Vector3::new(0.1, 0.2, -0.3),
            body_rates: Vector3::new(0.5, -0.6, 0.7),
            specific_force: Vector3::new(0.0, 0.0, 9.8),
        };
        let [odo, imu] = sensor_messages(&t);
        let MavMessage::ODOMETRY(o) = odo else {
            panic!()
        };
        let MavMessage::HIL_SENSOR(s) = imu else {
            panic!()
        };
        assert_eq!(s.time_usec, t.time_usec);
        // Accelerometer at rest reads −g on the FRD z axis.
        assert!((s.zacc + 9.8).abs() < 1e-5);
        let back = truth_from_odometry(&o).unwrap();
        assert!((back.pos - t.pos).norm() < 1e-6);
        assert!((back.vel - t.vel).norm() < 1e-6);
        assert!((back.body_rates - t.body_rates).norm() < 1e-6);
        assert!(back.att.angle_to(&t.att) < 1e-6);
        let mut bad = o;
        bad.x = f32::NAN;
        assert!(truth_from_odometry(&bad).is_none());
    }

    #[test]
    fn a_force_free_period_is_marked_and_stops_the_motors() {
        let MavMessage::HIL_ACTUATOR_CONTROLS(a) = force_free_message(7, true) else {
            unreachable!()
        };
        assert!(is_force_free(&a.controls));
        assert_eq!(rpm_from_controls(&a.controls, 21_000.0), [0.0; 4]);
        assert_eq!(a.time_usec, 7);
        let MavMessage::HIL_ACTUATOR_CONTROLS(b) =
            actuator_message(7, &[9000.0; 4], 21_000.0, true)
        else {
            unreachable!()
        };
        assert!(!is_force_free(&b.controls), "an ordinary command is not");
    }

    #[test]
    fn motor_commands_scale_and_clamp() {
        let fs = full_scale_rpm(2.25, 0.027, 9.8, 3.16e-10);
        assert!((fs - 21_702.6).abs() < 0.5);
        let rpm = [14_468.0, 0.0, fs, 20_000.0];
        let back = rpm_from_controls(&controls_from_rpm(&rpm, fs), fs);
        for (a, b) in rpm.iter().zip(back) {
            assert!((a - b).abs() < 0.01, "{a} {b}");
        }
        let mut c = [0f32; 16];
        c[0] = f32::NAN;
        c[1] = 7.0;
        c[2] = -1.0;
        assert_eq!(rpm_from_controls(&c, fs), [0.0, fs, 0.0, 0.0]);
    }
}
