//! The boundary between the flight stack and whatever it flies: the state estimate it reads and the
//! motor command it writes, one control period at a time. In training the plant is the in-process
//! `sim` world; in flight it is the MAVLink HIL link to the `sim` process. The executor is generic
//! over this trait, so both run the very same control code.

use nalgebra::{UnitQuaternion, Vector3};

/// The vehicle state as the autopilot knows it (SI units, world frame x, y horizontal, z up).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    pub pos: Vector3<f64>,
    /// Body-to-world attitude.
    pub att: UnitQuaternion<f64>,
    /// World-frame velocity [m/s].
    pub vel: Vector3<f64>,
    /// Body-frame angular velocity [rad/s] (gyro).
    pub body_rates: Vector3<f64>,
    /// Time of the estimate [s].
    pub time: f64,
}

impl Estimate {
    /// Roll, pitch, yaw with R = Rz(yaw)·Ry(pitch)·Rx(roll).
    pub fn rpy(&self) -> Vector3<f64> {
        let (r, p, y) = self.att.euler_angles();
        Vector3::new(r, p, y)
    }

    /// World-frame angular velocity [rad/s].
    pub fn omega_world(&self) -> Vector3<f64> {
        self.att * self.body_rates
    }
}

/// Why the plant could not advance (in flight: the HIL link is gone).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PlantError(pub String);

impl std::fmt::Display for PlantError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for PlantError {}

/// Something the autopilot can fly.
pub trait Plant {
    /// The latest state estimate.
    fn estimate(&self) -> Estimate;
    /// Hold `rpm` for one control period and return once the plant has advanced. Positions seen during
    /// the period (at the physics rate where the plant knows them) are appended to `trace`.
    fn actuate(&mut self, rpm: &[f64; 4], trace: &mut Vec<Vector3<f64>>) -> Result<(), PlantError>;
    /// One control period with no applied force at all — motors off and no wind — and return once
    /// the plant has advanced (the executor's `force_free_step`: the extra PyBullet step of the
    /// paper's code, in which no force acted because PyBullet had cleared them). Positions seen
    /// are appended to `trace`.
    fn coast(&mut self, trace: &mut Vec<Vector3<f64>>) -> Result<(), PlantError>;
}
