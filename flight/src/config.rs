//! What the autopilot knows of its vehicle and how it flies: the airframe constants, the DSL PID gains
//! and limits, and the action executor's settings. Loaded from JSON (`--config`), CF2X defaults
//! otherwise. The autopilot never reads the simulator's constants: like a real autopilot, it carries
//! its own description of the vehicle.

use serde::{Deserialize, Serialize};

/// Airframe and motor constants (Crazyflie 2.x defaults, as gym-pybullet-drones' `cf2x.urdf`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Vehicle {
    pub mass: f64,
    pub g: f64,
    /// Thrust coefficient [N/RPM²].
    pub kf: f64,
    /// RPM = pwm2rpm_scale·PWM + pwm2rpm_const.
    pub pwm2rpm_scale: f64,
    pub pwm2rpm_const: f64,
    pub min_pwm: f64,
    pub max_pwm: f64,
}

impl Default for Vehicle {
    fn default() -> Self {
        Vehicle {
            mass: 0.027,
            g: 9.8,
            kf: 3.16e-10,
            pwm2rpm_scale: 0.2685,
            pwm2rpm_const: 4070.3,
            min_pwm: 20000.0,
            max_pwm: 65535.0,
        }
    }
}

/// Gains and limits of the DSL cascaded PID (docs/sources.md, "Physics": the DSL PID).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PidGains {
    /// Position loop: output is a force [N].
    pub p_for: [f64; 3],
    pub i_for: [f64; 3],
    /// Applied to the velocity error.
    pub d_for: [f64; 3],
    /// Attitude loop: output in PWM units.
    pub p_tor: [f64; 3],
    pub i_tor: [f64; 3],
    /// Applied to the body-rate error.
    pub d_tor: [f64; 3],
    /// Position integral clip per axis [m·s] (x, y, z).
    pub i_pos_clip: [f64; 3],
    /// Attitude integral clip per axis (roll, pitch, yaw).
    pub i_att_clip: [f64; 3],
    /// Torque clip [PWM units].
    pub torque_clip: f64,
    /// Tilt the position loop may ask for [rad]: the horizontal force is scaled down so the thrust
    /// direction stays within this of vertical, and the force never points below the horizon.
    /// `None`: unbounded, as the DSL PID (which flips the vehicle to "push down" when braking hard).
    pub max_tilt_rad: Option<f64>,
    /// Keep the torques when a motor would leave [min_pwm, max_pwm]: shift all four motors
    /// together instead of clipping one (Crazyflie's `powerDistributionCap` does it at the top;
    /// here at the floor too, so an updraft that idles the motors does not take the attitude
    /// control with it). `false`: clip each motor, as the DSL PID.
    pub desaturate: bool,
    /// What the attitude loop's derivative acts on: the measured body rates (marq) or the finite
    /// difference of the Euler angles between control steps (the reference's DSL code).
    pub rate_error: RateError,
}

/// The rate signal of the attitude loop's D term.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RateError {
    /// −ω_body, the gyro: smooth at yaw wrap-around and after a reset.
    #[default]
    BodyRates,
    /// −(rpy − rpy_last)/dt, as `DSLPIDControl` computes it (PyBullet Euler angles; `rpy_last` starts
    /// at zero and is cleared with the integrators).
    EulerDifference,
}

impl Default for PidGains {
    fn default() -> Self {
        PidGains {
            p_for: [0.4, 0.4, 1.25],
            i_for: [0.05, 0.05, 0.05],
            d_for: [0.2, 0.2, 0.5],
            p_tor: [70000.0, 70000.0, 60000.0],
            i_tor: [0.0, 0.0, 500.0],
            d_tor: [20000.0, 20000.0, 12000.0],
            // The reference clips each axis to ±2, then z again to ±0.15. That caps the z integral's
            // force at 0.05·0.15 = 7.5 mN, below the 50 mN winds of training, so a z wind left a
            // steady-state error; z gets the same ±2 as x and y (docs/paper-map.md).
            i_pos_clip: [2.0, 2.0, 2.0],
            i_att_clip: [1.0, 1.0, 1500.0],
            torque_clip: 3200.0,
            max_tilt_rad: None,
            desaturate: false,
            rate_error: RateError::BodyRates,
        }
    }
}

/// How one high-level action [Δx, Δy, Δz, v_target] becomes a PID target and how long it runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExecutorConfig {
    /// Control (PID) rate [Hz].
    pub control_hz: f64,
    /// Δ = delta_m·a[0:3] [m] (eq. a_limits: at most 0.05 m per axis).
    pub delta_m: f64,
    /// Target speed = speed_scale·(a[3] + speed_offset) [m/s] (the paper's code: 0.25·(a[3]+1)).
    pub speed_scale: f64,
    pub speed_offset: f64,
    /// Per-axis speed limit v_max of eq. v_target [m/s].
    pub v_max: f64,
    /// Axes with |Δ_i| at or below this get no target speed (the paper's code: 1 mm).
    pub speed_deadband_m: f64,
    /// Longest time one action runs closed-loop [s] (the paper's code: 2 s).
    pub max_duration_s: f64,
    /// Early exit once within this distance of the action's target [m]; `None` runs the full duration
    /// as the paper's code did.
    pub arrival_tolerance_m: Option<f64>,
    /// Open-loop variant only: control periods one PID evaluation is held for (gym-pybullet-drones: 1,
    /// i.e. 5 physics steps at 240/48 Hz).
    pub open_loop_hold: u32,
    /// How the target speed spreads over the axes (eq. v_target).
    pub speed_law: SpeedLaw,
    /// After the closed loop, one more control period with no applied force at all — motors off
    /// and no wind (`Plant::coast`). The paper's code stepped PyBullet once more after its 100 PID
    /// steps, and PyBullet had already cleared the applied forces: a 20 ms free fall per action.
    pub force_free_step: bool,
}

/// The per-axis target velocity of an action with scalar speed s and step Δ.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SpeedLaw {
    /// v_i = s·sign(Δ_i) where |Δ_i| > the deadband (the paper's code): every moving axis at full
    /// speed, however short its step.
    #[default]
    Sign,
    /// v_i = s·Δ_i/delta_m (the paper's equation, v ∝ |Δ_i|, scaled so a full step gets s): short
    /// steps ask for proportionally less speed, so a planner near its goal does not overshoot it.
    Proportional,
}

impl Default for ExecutorConfig {
    fn default() -> Self {
        ExecutorConfig {
            control_hz: 48.0,
            delta_m: 0.05,
            speed_scale: 0.25,
            speed_offset: 1.0,
            v_max: 0.5,
            speed_deadband_m: 1e-3,
            max_duration_s: 2.0,
            arrival_tolerance_m: None,
            open_loop_hold: 1,
            speed_law: SpeedLaw::Sign,
            force_free_step: false,
        }
    }
}

/// How the observer keeps the action-error state (eq. err_states) across episode boundaries.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ObserverConfig {
    pub error_state: ErrorState,
}

/// The action-error state's bookkeeping.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ErrorState {
    /// Zero at every episode start; e_raw = clip(p_{t+1}) − (clip(p_t) + Δ).
    #[default]
    Zeroed,
    /// As the paper's code kept it (docs/sources.md, "The paper's code": quirks): e_raw = clip(p_{t+1}) − (p_t + Δ) with
    /// the unclipped start, and the state is updated again by every reset's observation against
    /// the remembered last start and Δ, which are zeroed (with e) only when an episode ends — so the
    /// first observation of an episode carries e = clip(p₀) (2 m on x from the evaluation start),
    /// and a second reset without a step carries 1.5·clip(p₀).
    PaperCode,
}

/// Everything the flight stack is configured with.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    pub vehicle: Vehicle,
    pub pid: PidGains,
    pub executor: ExecutorConfig,
    pub observer: ObserverConfig,
}

impl Config {
    /// The flight profile's autopilot (`Profile::Flight`): the DSL gains kept, but the cascade runs at
    /// every physics step (240 Hz), where the attitude loop no longer sits in the 48 Hz limit cycle
    /// (±0.9 rad/s at hover); a position integral six times stronger with a clip that reaches
    /// 0.21 N, so the hold rejects every wind up to 0.15 N per axis with no steady-state error
    /// (the DSL's 0.05 N/(m·s) and 0.1 N take 30–60 s and leave 4–18 cm); a motor floor of 10 000
    /// PWM instead of 20 000, so an updraft of 0.15 N no longer outweighs the idle thrust
    /// (4 × 28 mN at 20 000 PWM is 43 % of the weight); a 70° tilt limit and a desaturating mixer,
    /// without which take-offs into a strong updraft tumble (the idle floor clips the torques away)
    /// and strong steady winds blow a hovering vehicle off (the force direction passes the
    /// horizon).
    ///
    /// Its actions are sized to the vehicle, not to the paper's 5 cm: up to 0.5 m per axis in 0.2 s
    /// (a planner deciding at 5 Hz), a target speed of 0–3 m/s spread over the axes in proportion to
    /// the step (the paper's equation v = v_target·|Δ_i| rather than its code's sign) and a 3 m/s
    /// per-axis limit (V_MAX), so a planner can cruise at 2–2.5 m/s and ask for the accelerations
    /// the PID reaches at its 70° tilt. `policy inner-loop` measures the PID changes against the
    /// DSL configuration, `policy arrival --fronts` the action space with the classical planners
    /// (docs/paper-map.md, "Profiles").
    pub fn flight() -> Config {
        Config {
            vehicle: Vehicle {
                min_pwm: 10_000.0,
                ..Vehicle::default()
            },
            pid: PidGains {
                i_for: [0.3; 3],
                i_pos_clip: [0.7; 3],
                max_tilt_rad: Some(70f64.to_radians()),
                desaturate: true,
                ..PidGains::default()
            },
            executor: ExecutorConfig {
                control_hz: 240.0,
                delta_m: 0.5,
                speed_scale: 1.5,
                speed_offset: 1.0,
                v_max: 3.0,
                max_duration_s: 0.2,
                speed_law: SpeedLaw::Proportional,
                ..ExecutorConfig::default()
            },
            observer: ObserverConfig::default(),
        }
    }

    /// The paper-code profile's autopilot (`Profile::PaperCode`): the DSL PID exactly as the paper's
    /// code ran it — every physics step at 50 Hz, so 100 PID steps per 2 s action, the published
    /// position-integral clips (±2 on x and y, ±0.15 on z), the D term on the difference of Euler
    /// angles — then the force-free physics step after each action, and the error state kept as
    /// its code kept it.
    pub fn paper_code() -> Config {
        Config {
            pid: PidGains {
                i_pos_clip: [2.0, 2.0, 0.15],
                rate_error: RateError::EulerDifference,
                ..PidGains::default()
            },
            executor: ExecutorConfig {
                control_hz: 50.0,
                force_free_step: true,
                ..ExecutorConfig::default()
            },
            observer: ObserverConfig {
                error_state: ErrorState::PaperCode,
            },
            ..Config::default()
        }
    }

    /// Parse a JSON configuration; missing fields take the CF2X defaults, unknown fields are refused
    /// so a typo does not silently fly the default.
    pub fn from_json(text: &str) -> Result<Config, String> {
        serde_json::from_str(text).map_err(|e| format!("bad autopilot config: {e}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn partial_json_keeps_defaults_and_typos_are_refused() {
        let c = Config::from_json(r#"{"executor": {"arrival_tolerance_m": 0.01}}"#).unwrap();
        assert_eq!(c.executor.arrival_tolerance_m, Some(0.01));
        assert_eq!(c.pid, PidGains::default());
        let e = Config::from_json(r#"{"executor": {"v_maxx": 1}}"#).unwrap_err();
        assert!(e.contains("v_maxx"), "{e}");
    }

    #[test]
    fn the_paper_code_autopilot_runs_100_pid_steps_per_action_with_the_published_clips() {
        let c = Config::paper_code();
        let e = &c.executor;
        assert_eq!((e.max_duration_s * e.control_hz).round(), 100.0);
        assert!(e.force_free_step);
        assert_eq!(c.pid.i_pos_clip, [2.0, 2.0, 0.15]);
        assert_eq!(c.pid.rate_error, RateError::EulerDifference);
        assert_eq!(c.observer.error_state, ErrorState::PaperCode);
        // Everything else is the DSL configuration; a card written before these fields reads as it.
        assert_eq!(c.pid.p_for, PidGains::default().p_for);
        let old = Config::from_json(r#"{"executor": {"control_hz": 48.0}}"#).unwrap();
        assert_eq!(old, Config::default());
        let back = Config::from_json(&serde_json::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
    }
}
