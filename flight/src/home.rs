//! Where the local frame sits on the globe. The local origin (ENU, metres, z up, the paper's frame) is
//! a fixed home on the ground at PX4 SITL's default field; global positions (telemetry, missions,
//! SET_POSITION_TARGET_GLOBAL_INT, DO_REPOSITION) convert through a flat-earth tangent plane at home,
//! exact to well under a millimetre over the few metres marq flies. Altitudes are either above mean
//! sea level (home is at `HOME_ALT_M`) or relative to home, as the MAVLink frame says.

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
}
