//! The one place where the paper's frame meets MAVLink's. Inside marq everything is ENU-style: world
//! x, y horizontal, z up, and the body frame FLU (x forward, y left, z up). On the wire, as PX4 and
//! the MAVLink spec expect, positions and velocities are LOCAL_NED and body quantities FRD:
//! x_ned = y_enu, y_ned = x_enu, z_ned = −z_enu; body FLU → FRD flips y and z.
//!
//! Both the `sim` process and the autopilot compile this very file (the sim includes it by path), so
//! the two ends cannot disagree on a sign.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// World ENU vector (position, velocity, force) → NED.
pub fn enu_to_ned(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, v.x, -v.z)
}

/// World NED vector → ENU (the map is its own inverse).
pub fn ned_to_enu(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, v.x, -v.z)
}

/// Body FLU vector (gyro, specific force) → FRD.
pub fn flu_to_frd(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, -v.y, -v.z)
}

/// Body FRD vector → FLU (its own inverse too).
pub fn frd_to_flu(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, -v.y, -v.z)
}

fn ned_from_enu() -> Matrix3<f64> {
    Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0)
}

fn flu_from_frd() -> Matrix3<f64> {
    Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0)
}

/// Attitude body(FLU)→world(ENU) → attitude body(FRD)→world(NED): R_ned_frd = M·R_enu_flu·F.
pub fn att_enu_to_ned(q: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    let r = ned_from_enu() * q.to_rotation_matrix().matrix() * flu_from_frd();
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r))
}

/// The inverse of `att_enu_to_ned` (M and F are symmetric involutions).
pub fn att_ned_to_enu(q: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    let r = ned_from_enu() * q.to_rotation_matrix().matrix() * flu_from_frd();
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r))
}

/// MAVLink quaternion order [w, x, y, z].
pub fn quat_to_wxyz(q: &UnitQuaternion<f64>) -> [f32; 4] {
    [q.w as f32, q.i as f32, q.j as f32, q.k as f32]
}

/// [w, x, y, z] → unit quaternion; `None` for a non-finite or degenerate one (a corrupted datagram).
pub fn quat_from_wxyz(q: &[f32; 4]) -> Option<UnitQuaternion<f64>> {
    let v = nalgebra::Quaternion::new(q[0] as f64, q[1] as f64, q[2] as f64, q[3] as f64);
    let n = v.norm();
    if !n.is_finite() || n < 0.5 {
        return None;
    }
    Some(UnitQuaternion::from_quaternion(v))
}

/// Yaw about world up (ENU, from x toward y) → yaw about world down (NED, from north toward east).
pub fn yaw_enu_to_ned(yaw: f64) -> f64 {
    wrap_pi(std::f64::consts::FRAC_PI_2 - yaw)
}

/// Inverse of `yaw_enu_to_ned`.
pub fn yaw_ned_to_enu(yaw: f64) -> f64 {
    wrap_pi(std::f64::consts::FRAC_PI_2 - yaw)
}

/// Angle in (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut x = a % two_pi;
    if x > std::f64::consts::PI {
        x -= two_pi;
    } else if x <= -std::f64::consts::PI {
        x += two_pi;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positions_swap_x_y_and_flip_z() {
        let p = Vector3::new(2.0, -1.0, 1.5);
        assert_eq!(enu_to_ned(&p), Vector3::new(-1.0, 2.0, -1.5));
        assert_eq!(ned_to_enu(&enu_to_ned(&p)), p);
        assert_eq!(frd_to_flu(&flu_to_frd(&p)), p);
    }

    #[test]
    fn level_drone_facing_east_has_ned_yaw_90_degrees() {
        // ENU yaw 0 = nose along +x = east; in NED that is yaw +90°, level.
        let q = att_enu_to_ned(&UnitQuaternion::identity());
        let (r, p, y) = q.euler_angles();
        assert!(r.abs() < 1e-12 && p.abs() < 1e-12, "{r} {p}");
        assert!((y - std::f64::consts::FRAC_PI_2).abs() < 1e-12, "{y}");
        assert!((yaw_enu_to_ned(0.0) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn attitudes_round_trip_and_rotate_vectors_consistently() {
        let q = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1);
        let back = att_ned_to_enu(&att_enu_to_ned(&q));
        assert!(back.angle_to(&q) < 1e-12);
        // A body vector mapped to the world must agree in both conventions.
        let v_flu = Vector3::new(0.1, 0.7, -0.4);
        let world_enu = q * v_flu;
        let world_ned = att_enu_to_ned(&q) * flu_to_frd(&v_flu);
        assert!((enu_to_ned(&world_enu) - world_ned).norm() < 1e-12);
        // Right wing down is positive roll in both; nose down is positive FLU pitch but negative FRD.
        let (r, p, _) =
            att_enu_to_ned(&UnitQuaternion::from_euler_angles(0.2, 0.1, 0.0)).euler_angles();
        assert!(
            (r - 0.2).abs() < 1e-12 && (p + 0.1).abs() < 1e-12,
            "{r} {p}"
        );
    }

    #[test]
    fn wire_quaternions_reject_garbage() {
        assert!(quat_from_wxyz(&[f32::NAN, 0.0, 0.0, 0.0]).is_none());
        assert!(quat_from_wxyz(&[0.0; 4]).is_none());
        let q = quat_from_wxyz(&[2.0, 0.0, 0.0, 0.0]).unwrap();
        assert!(q.angle() < 1e-12);
        assert!((wrap_pi(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
    }
}
