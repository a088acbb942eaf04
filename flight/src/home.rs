//! Where the local frame sits on the globe. The local origin (ENU, metres, z up, the paper's frame) is
//! a fixed home on the ground at PX4 SITL's default field; global positions (telemetry, missions,
//! SET_POSITION_TARGET_GLOBAL_INT, DO_REPOSITION) convert through a flat-earth tangent plane at home,
//! exact to well under a millimetre over the few metres marq flies. Altitudes are either above mean
//! sea level (home is at `HOME_ALT_M`) or relative to home, as the MAVLink frame says.
//!
//! Headings too: MAVLink gives a heading as a compass bearing, clockwise from north (DO_REPOSITION
//! and mission items in degrees, SET_POSITION_TARGET_* in radians, the same sense as LOCAL_NED's
//! yaw); marq's yaw is ENU's, counter-clockwise from east, so yaw = 90° − heading (0 north is
//! yaw π/2, 90 east is yaw 0). `yaw_from_heading_deg` and `heading_deg_from_yaw` are the one
//! conversion; the attitude's yaw on the wire (`marq-wire`'s `frames::yaw_enu_to_ned`) is the same
//! map in radians.

use nalgebra::Vector3;

pub const HOME_LAT_DEG: f64 = 47.397_742;
pub const HOME_LON_DEG: f64 = 8.545_594;
/// Home's altitude above mean sea level [m].
pub const HOME_ALT_M: f64 = 488.0;
const EARTH_RADIUS_M: f64 = 6_378_137.0;

/// Local ENU metres → (lat, lon) degrees.
pub fn local_to_global(p: &Vector3<f64>) -> (f64, f64) {
    let lat = HOME_LAT_DEG + (p.y / EARTH_RADIUS_M).to_degrees();
    let lon =
        HOME_LON_DEG + (p.x / (EARTH_RADIUS_M * HOME_LAT_DEG.to_radians().cos())).to_degrees();
    (lat, lon)
}

/// (lat, lon) degrees → local (east, north) metres; the inverse of `local_to_global`.
pub fn global_to_local(lat: f64, lon: f64) -> (f64, f64) {
    let north = (lat - HOME_LAT_DEG).to_radians() * EARTH_RADIUS_M;
    let east = (lon - HOME_LON_DEG).to_radians() * EARTH_RADIUS_M * HOME_LAT_DEG.to_radians().cos();
    (east, north)
}

/// A compass heading [degrees, clockwise from north] → marq's yaw [rad, ENU, in (−π, π]].
pub fn yaw_from_heading_deg(heading_deg: f64) -> f64 {
    wrap_pi((90.0 - heading_deg).to_radians())
}

/// marq's yaw [rad, ENU] → a compass heading [degrees in [0, 360)].
pub fn heading_deg_from_yaw(yaw: f64) -> f64 {
    (90.0 - yaw.to_degrees()).rem_euclid(360.0)
}

/// An angle [rad] in (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let x = a.rem_euclid(2.0 * std::f64::consts::PI);
    if x > std::f64::consts::PI {
        x - 2.0 * std::f64::consts::PI
    } else {
        x
    }
}

/// How a global altitude is measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Alt {
    /// Above mean sea level.
    Amsl,
    /// Above home.
    Relative,
}

/// A global position (degrees, metres) → local ENU.
pub fn to_local(lat: f64, lon: f64, alt: f64, kind: Alt) -> Vector3<f64> {
    let (x, y) = global_to_local(lat, lon);
    let z = match kind {
        Alt::Amsl => alt - HOME_ALT_M,
        Alt::Relative => alt,
    };
    Vector3::new(x, y, z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn global_and_local_round_trip_at_the_precision_of_int_degrees() {
        let p = Vector3::new(1.5, -2.0, 1.0);
        let (lat, lon) = local_to_global(&p);
        // MISSION_ITEM_INT carries degrees × 1e7: about a centimetre.
        let (lat_i, lon_i) = ((lat * 1e7).round() * 1e-7, (lon * 1e7).round() * 1e-7);
        let back = to_local(lat_i, lon_i, HOME_ALT_M + 1.0, Alt::Amsl);
        assert!((back - p).norm() < 0.02, "{back:?}");
        assert_eq!(
            to_local(HOME_LAT_DEG, HOME_LON_DEG, 2.0, Alt::Relative).z,
            2.0
        );
        assert!(
            local_to_global(&Vector3::new(0.0, 1.0, 0.0)).0 > HOME_LAT_DEG,
            "north is +lat"
        );
    }

    #[test]
    fn compass_headings_turn_into_enu_yaws_and_back() {
        use std::f64::consts::{FRAC_PI_2, PI};
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(yaw_from_heading_deg(0.0), FRAC_PI_2), "north");
        assert!(close(yaw_from_heading_deg(90.0), 0.0), "east");
        assert!(close(yaw_from_heading_deg(180.0), -FRAC_PI_2), "south");
        assert!(close(yaw_from_heading_deg(270.0), PI), "west");
        assert!(close(yaw_from_heading_deg(-90.0), PI), "west, signed");
        assert!(close(yaw_from_heading_deg(450.0), 0.0), "east, once around");
        for h in [0.0, 45.0, 90.0, 179.0, 181.0, 270.0, 359.0] {
            assert!(
                close(heading_deg_from_yaw(yaw_from_heading_deg(h)), h),
                "{h}"
            );
        }
        assert!(close(wrap_pi(3.0 * PI), PI) && close(wrap_pi(-PI), PI));
    }
}
