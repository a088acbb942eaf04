//! One high-level action of the paper, a = [Δx, Δy, Δz, v_target] in [-1, 1]⁴, turned into motion.
//!
//! Scaling (eq. a_limits and v_target, as the paper's code): Δ = 0.05·a[0:3] m; speed
//! 0.25·(a[3] + 1) m/s along the sign of each axis whose |Δ_i| exceeds 1 mm, clipped to v_max.
//!
//! Two ways to execute it, picked by name (`closed-loop`, `open-loop`):
//! - closed loop (the paper's proposal): the PID runs at the control rate toward p_t + Δ until the
//!   vehicle is within the arrival tolerance, or for the full duration (2 s, the paper's code),
//!   followed, when `force_free_step` is set, by one control period in which no force acts (the
//!   paper's code's extra PyBullet step);
//! - open loop (gym-pybullet-drones' PID action): one PID evaluation, its RPMs held for a fixed number
//!   of control periods.

use crate::config::{ExecutorConfig, SpeedLaw};
use crate::pid::{Pid, Target};
use crate::plant::{Plant, PlantError};
use nalgebra::Vector3;
use std::str::FromStr;

/// A scaled action: where to go relative to the current position, and how fast along each axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Action {
    /// Δ [m].
    pub delta: Vector3<f64>,
    /// Per-axis target velocity [m/s].
    pub vel: Vector3<f64>,
    /// The scalar speed 0.25·(a[3] + 1) before the per-axis sign and clip [m/s].
    pub speed: f64,
}

impl Action {
    /// Scale a raw policy output (clipped to [-1, 1] first).
    pub fn from_raw(a: &[f64; 4], cfg: &ExecutorConfig) -> Action {
        let a = a.map(|x| if x.is_nan() { 0.0 } else { x.clamp(-1.0, 1.0) });
        let delta = Vector3::new(a[0], a[1], a[2]) * cfg.delta_m;
        let speed = cfg.speed_scale * (a[3] + cfg.speed_offset);
        Action::toward(delta, speed, cfg)
    }

    /// The action that moves by `delta` at `speed` along each axis that moves more than the
    /// deadband (eq. v_target as the paper's code computed it).
    pub fn toward(delta: Vector3<f64>, speed: f64, cfg: &ExecutorConfig) -> Action {
        let vel = delta.map(|d| {
            let v = match cfg.speed_law {
                SpeedLaw::Sign if d.abs() > cfg.speed_deadband_m => speed * d.signum(),
                SpeedLaw::Sign => 0.0,
                SpeedLaw::Proportional => speed * d / cfg.delta_m,
            };
            v.clamp(-cfg.v_max, cfg.v_max)
        });
        Action { delta, vel, speed }
    }

    /// The 4-d scaled action [Δx, Δy, Δz, speed] whose squared norm dist-err-u penalises.
    pub fn scaled(&self) -> [f64; 4] {
        [self.delta.x, self.delta.y, self.delta.z, self.speed]
    }
}

/// What executing one action did.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// p_t.
    pub start: Vector3<f64>,
    /// p_t + Δ.
    pub target: Vector3<f64>,
    /// p_{t+1}.
    pub end: Vector3<f64>,
    /// Simulated time taken [s].
    pub duration_s: f64,
    /// Control steps run (the force-free period not counted).
    pub control_steps: u32,
    /// Positions at the physics rate during the action (as far as the plant reports them).
    pub trajectory: Vec<Vector3<f64>>,
}

impl Outcome {
    /// The executed displacement p_{t+1} − p_t.
    pub fn executed(&self) -> Vector3<f64> {
        self.end - self.start
    }

    /// The action error p_{t+1} − (p_t + Δ) (constraints c1–c3).
    pub fn error(&self) -> Vector3<f64> {
        self.end - self.target
    }
}

/// How actions are executed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    ClosedLoop,
    OpenLoop,
}

impl FromStr for Mode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "closed-loop" => Ok(Mode::ClosedLoop),
            "open-loop" => Ok(Mode::OpenLoop),
            other => Err(format!(
                "unknown executor `{other}`: use closed-loop (the paper's) or open-loop (gym-pybullet-drones')"
            )),
        }
    }
}

/// Runs actions on a plant with a PID.
#[derive(Clone, Debug)]
pub struct Executor {
    pub cfg: ExecutorConfig,
    pub mode: Mode,
    trajectory: Vec<Vector3<f64>>,
}

impl Executor {
    pub fn new(cfg: ExecutorConfig, mode: Mode) -> Self {
        Executor {
            cfg,
            mode,
            trajectory: Vec::new(),
        }
    }

    /// Control steps in the full duration (96 for 2 s at 48 Hz).
    pub fn max_control_steps(&self) -> u32 {
        (self.cfg.max_duration_s * self.cfg.control_hz).round() as u32
    }

    /// Execute one action from the plant's current state.
    pub fn execute<P: Plant>(
        &mut self,
        plant: &mut P,
        pid: &mut Pid,
        action: &Action,
    ) -> Result<Outcome, PlantError> {
        let start_est = plant.estimate();
        let start = start_est.pos;
        let target = Target {
            pos: start + action.delta,
            vel: action.vel,
            yaw: 0.0,
        };
        self.trajectory.clear();
        self.trajectory.push(start);
        let mut steps = 0;
        match self.mode {
            Mode::ClosedLoop => {
                let tol = self.cfg.arrival_tolerance_m;
                for _ in 0..self.max_control_steps() {
                    let est = plant.estimate();
                    if tol.is_some_and(|t| (est.pos - target.pos).norm() <= t) && steps > 0 {
                        break;
                    }
                    let rpm = pid.control(&est, &target);
                    plant.actuate(&rpm, &mut self.trajectory)?;
                    steps += 1;
                }
            }
            Mode::OpenLoop => {
                let rpm = pid.control(&start_est, &target);
                for _ in 0..self.cfg.open_loop_hold.max(1) {
                    plant.actuate(&rpm, &mut self.trajectory)?;
                    steps += 1;
                }
            }
        }
        if self.cfg.force_free_step {
            plant.coast(&mut self.trajectory)?;
        }
        let end_est = plant.estimate();
        Ok(Outcome {
            start,
            target: target.pos,
            end: end_est.pos,
            duration_s: end_est.time - start_est.time,
            control_steps: steps,
            trajectory: self.trajectory.clone(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scaling_follows_the_paper_code() {
        let cfg = ExecutorConfig::default();
        let a = Action::from_raw(&[1.0, -0.5, 0.01, 0.0], &cfg);
        assert_eq!(a.delta, Vector3::new(0.05, -0.025, 0.0005));
        assert_eq!(a.speed, 0.25);
        // Axes moving more than 1 mm get the speed along their sign; the z step of 0.5 mm gets none.
        assert_eq!(a.vel, Vector3::new(0.25, -0.25, 0.0));
        let fast = Action::from_raw(&[1.0, 1.0, -1.0, 1.0], &cfg);
        assert_eq!(fast.vel, Vector3::new(0.5, 0.5, -0.5));
        let capped = Action::from_raw(
            &[1.0, 1.0, -1.0, 1.0],
            &ExecutorConfig {
                v_max: 0.3,
                ..cfg.clone()
            },
        );
        assert_eq!(capped.vel, Vector3::new(0.3, 0.3, -0.3));
        // Out-of-range and NaN outputs are clipped, not flown.
        let wild = Action::from_raw(&[7.0, f64::NAN, -3.0, -9.0], &cfg);
        assert_eq!(wild.delta, Vector3::new(0.05, 0.0, -0.05));
        assert_eq!(wild.speed, 0.0);
        assert_eq!(wild.scaled(), [0.05, 0.0, -0.05, 0.0]);
    }

    #[test]
    fn the_proportional_speed_law_scales_with_the_step() {
        let cfg = ExecutorConfig {
            speed_law: SpeedLaw::Proportional,
            ..ExecutorConfig::default()
        };
        let a = Action::from_raw(&[1.0, -0.2, 0.0, 0.0], &cfg);
        assert_eq!(a.speed, 0.25);
        assert!(
            (a.vel - Vector3::new(0.25, -0.05, 0.0)).norm() < 1e-15,
            "{:?}",
            a.vel
        );
        let fast = Action::from_raw(
            &[1.0, 1.0, -1.0, 1.0],
            &ExecutorConfig { v_max: 0.3, ..cfg },
        );
        assert_eq!(fast.vel, Vector3::new(0.3, 0.3, -0.3), "clipped to v_max");
    }

    /// A point mass that moves by the commanded RPM's first entry [mm] per period, and records
    /// what it was asked to do.
    struct Log {
        x: f64,
        t: f64,
        calls: Vec<&'static str>,
    }

    impl Plant for Log {
        fn estimate(&self) -> crate::plant::Estimate {
            crate::plant::Estimate {
                pos: Vector3::new(self.x, 0.0, 1.0),
                att: Default::default(),
                vel: Vector3::zeros(),
                body_rates: Vector3::zeros(),
                time: self.t,
            }
        }
        fn actuate(
            &mut self,
            _rpm: &[f64; 4],
            trace: &mut Vec<Vector3<f64>>,
        ) -> Result<(), PlantError> {
            self.calls.push("actuate");
            self.x += 0.001;
            self.t += 0.02;
            trace.push(self.estimate().pos);
            Ok(())
        }
        fn coast(&mut self, trace: &mut Vec<Vector3<f64>>) -> Result<(), PlantError> {
            self.calls.push("coast");
            self.t += 0.02;
            trace.push(self.estimate().pos);
            Ok(())
        }
    }

    #[test]
    fn the_force_free_step_follows_the_closed_loop_once() {
        let cfg = crate::config::Config::paper_code();
        let mut pid = Pid::new(cfg.vehicle.clone(), cfg.pid.clone(), 0.02);
        let mut plant = Log {
            x: 0.0,
            t: 0.0,
            calls: vec![],
        };
        let mut ex = Executor::new(cfg.executor.clone(), Mode::ClosedLoop);
        let a = Action::from_raw(&[1.0, 0.0, 0.0, -1.0], &cfg.executor);
        let o = ex.execute(&mut plant, &mut pid, &a).unwrap();
        assert_eq!(o.control_steps, 100);
        assert_eq!(plant.calls.len(), 101);
        assert_eq!(plant.calls.last(), Some(&"coast"));
        assert_eq!(plant.calls.iter().filter(|c| **c == "coast").count(), 1);
        assert!((o.duration_s - 2.02).abs() < 1e-9, "{}", o.duration_s);
        assert_eq!(
            o.trajectory.len(),
            102,
            "start, 100 PID periods, the free one"
        );
        let mut plain = Log {
            x: 0.0,
            t: 0.0,
            calls: vec![],
        };
        let mut ex = Executor::new(ExecutorConfig::default(), Mode::ClosedLoop);
        ex.execute(&mut plain, &mut pid, &a).unwrap();
        assert!(!plain.calls.contains(&"coast"), "off by default");
    }

    #[test]
    fn executor_names_parse() {
        assert_eq!("closed-loop".parse::<Mode>(), Ok(Mode::ClosedLoop));
        assert_eq!("open-loop".parse::<Mode>(), Ok(Mode::OpenLoop));
        assert!("pid".parse::<Mode>().unwrap_err().contains("closed-loop"));
    }
}
