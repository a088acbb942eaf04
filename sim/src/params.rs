//! The CF2X airframe as gym-pybullet-drones models it (`cf2x.urdf`, docs/sources.md, "Physics": the CF2X), plus the
//! switches for the optional physical effects. SI units; motor speeds in RPM, so `kf` and `km` are per RPM².

use serde::{Deserialize, Serialize};

/// Vehicle constants and physics switches for one simulated quadrotor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// Mass [kg].
    pub mass: f64,
    /// Centre-to-rotor distance L [m]; the rotors sit at (±L/√2, ±L/√2, 0) in the body frame.
    pub arm: f64,
    /// Diagonal inertia (Ixx, Iyy, Izz) [kg·m²].
    pub inertia: [f64; 3],
    /// Thrust coefficient [N/RPM²].
    pub kf: f64,
    /// Reaction-torque coefficient [N·m/RPM²].
    pub km: f64,
    /// Maximum total thrust over weight.
    pub thrust2weight: f64,
    /// Gravity [m/s²]; gym-pybullet-drones uses 9.8, not 9.81.
    pub g: f64,
    /// Ground-effect gain (Shi et al. 2019, "Neural Lander" eq. 15).
    pub gnd_eff_coeff: f64,
    /// Propeller radius [m].
    pub prop_radius: f64,
    /// Rotor-induced drag per summed rotor speed, (x = y, z) [N·s/m per rad/s].
    pub drag_coeff: [f64; 3],
    /// Physics rate [Hz].
    pub physics_hz: f64,
    /// Rotor drag (§2.5) on/off.
    pub drag: bool,
    /// Ground effect (§2.4) on/off.
    pub ground_effect: bool,
    /// First-order motor time constant [s]; `None` = commanded RPM acts at once (gym-pybullet-drones).
    pub motor_tau: Option<f64>,
    /// Bullet's default body damping k (PyBullet's multibody, which gym-pybullet-drones' PYB mode
    /// leaves on): a force −m·v·(k + k‖v‖) and a body torque −I·ω·(k + k‖ω‖) (docs/sources.md, "Physics"
    /// §2.2). `None`: not modelled (the DYN model has none).
    #[serde(default)]
    pub bullet_damping: Option<f64>,
    /// Each rotor's thrust and reaction torque as a share of the nominal (M1..M4): a worn or
    /// chipped propeller, a weak motor. `None`: all four nominal.
    #[serde(default)]
    pub motor_gain: Option<[f64; 4]>,
}

impl Default for Params {
    fn default() -> Self {
        Self::cf2x()
    }
}

impl Params {
    /// The Crazyflie 2.x in X configuration, values of gym-pybullet-drones' `cf2x.urdf`.
    pub fn cf2x() -> Self {
        Params {
            mass: 0.027,
            arm: 0.0397,
            inertia: [1.4e-5, 1.4e-5, 2.17e-5],
            kf: 3.16e-10,
            km: 7.94e-12,
            thrust2weight: 2.25,
            g: 9.8,
            gnd_eff_coeff: 11.36859,
            prop_radius: 2.31348e-2,
            drag_coeff: [9.1785e-7, 9.1785e-7, 10.311e-7],
            physics_hz: 240.0,
            drag: true,
            ground_effect: true,
            motor_tau: None,
            bullet_damping: None,
            motor_gain: None,
        }
    }

    /// The CF2X as the paper's code flew it: PyBullet's PYB mode stepped at `physics_hz` (50 Hz in
    /// the paper's scripts), i.e. the rigid body with Bullet's default damping of 0.04 and no drag
    /// or ground effect (those exist only in the PYB_* aero modes).
    pub fn cf2x_pybullet(physics_hz: f64) -> Self {
        Params {
            physics_hz,
            drag: false,
            ground_effect: false,
            bullet_damping: Some(0.04),
            ..Self::cf2x()
        }
    }

    /// The rigid body alone: no drag, no ground effect (gym-pybullet-drones' DYN model plus a floor).
    pub fn cf2x_ideal() -> Self {
        Params {
            drag: false,
            ground_effect: false,
            ..Self::cf2x()
        }
    }

    /// Physics time step [s].
    pub fn dt(&self) -> f64 {
        1.0 / self.physics_hz
    }

    /// Weight m·g [N].
    pub fn weight(&self) -> f64 {
        self.mass * self.g
    }

    /// RPM at which the four rotors together carry the weight: √(m·g / 4kf).
    pub fn hover_rpm(&self) -> f64 {
        (self.weight() / (4.0 * self.kf)).sqrt()
    }

    /// RPM at full thrust: √(t2w·m·g / 4kf).
    pub fn max_rpm(&self) -> f64 {
        (self.thrust2weight * self.weight() / (4.0 * self.kf)).sqrt()
    }

    /// Total thrust at MAX_RPM [N].
    pub fn max_thrust(&self) -> f64 {
        4.0 * self.kf * self.max_rpm().powi(2)
    }

    /// Per-axis rotor offset L/√2 [m].
    pub fn rotor_offset(&self) -> f64 {
        self.arm / std::f64::consts::SQRT_2
    }

    /// Height below which ground effect stops growing: 0.25·R_p·√(15·MAX_RPM²·kf·gec / MAX_THRUST).
    pub fn ground_effect_clip(&self) -> f64 {
        0.25 * self.prop_radius
            * (15.0 * self.max_rpm().powi(2) * self.kf * self.gnd_eff_coeff / self.max_thrust())
                .sqrt()
    }
}

/// Body-frame rotor positions and reaction-torque signs, in the official Crazyflie motor order
/// (M1 front-right, M2 back-right, M3 back-left, M4 front-left; docs/sources.md, "Physics": conventions).
pub const ROTOR_LAYOUT: [(f64, f64, f64); 4] = [
    (1.0, -1.0, -1.0),
    (-1.0, -1.0, 1.0),
    (-1.0, 1.0, -1.0),
    (1.0, 1.0, 1.0),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derived_constants_match_gym_pybullet_drones() {
        let p = Params::cf2x();
        assert!((p.hover_rpm() - 14_468.4).abs() < 0.5, "{}", p.hover_rpm());
        assert!((p.max_rpm() - 21_702.6).abs() < 0.5, "{}", p.max_rpm());
        assert!(
            (p.max_thrust() - 0.59535).abs() < 1e-4,
            "{}",
            p.max_thrust()
        );
        assert!((p.weight() - 0.2646).abs() < 1e-9);
        assert!((p.ground_effect_clip() - 0.03776).abs() < 1e-4);
    }
}
