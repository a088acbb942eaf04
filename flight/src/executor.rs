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
use crate::plant::{Estimate, Plant, PlantError};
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

/// Runs actions with a PID, on a plant (`execute`) or one control period at a time (`begin`,
/// `next`: what the flight loop calls, so an action can be flown between other duties of the
/// period). Both are the same arithmetic in the same order.
#[derive(Clone, Debug)]
pub struct Executor {
    pub cfg: ExecutorConfig,
    pub mode: Mode,
}

/// An action being flown ([`Executor::begin`]).
#[derive(Clone, Debug)]
pub struct Flying {
    target: Target,
    start: Vector3<f64>,
    start_time: f64,
    steps: u32,
    /// The open-loop variant's one PID evaluation, held.
    held: Option<[f64; 4]>,
    coasted: bool,
    /// Positions at the control rate, from the start.
    trajectory: Vec<Vector3<f64>>,
}

impl Flying {
    /// Where the PID is sent.
    pub fn target(&self) -> &Target {
        &self.target
    }
}

/// What the executor wants for the next control period.
#[derive(Clone, Debug, PartialEq)]
pub enum Next {
    /// Hold these motor speeds [RPM] for the period.
    Motors([f64; 4]),
    /// A period with no applied force at all (`ExecutorConfig::force_free_step`).
    Coast,
    /// The action is over.
    Done(Outcome),
}

impl Executor {
    pub fn new(cfg: ExecutorConfig, mode: Mode) -> Self {
        Executor { cfg, mode }
    }

    /// Control steps in the full duration (96 for 2 s at 48 Hz).
    pub fn max_control_steps(&self) -> u32 {
        (self.cfg.max_duration_s * self.cfg.control_hz).round() as u32
    }

    /// Start flying `action` from `start`: the PID is sent to p_t + Δ at the action's velocity,
    /// facing `yaw`.
    pub fn begin(&self, start: &Estimate, action: &Action, yaw: f64) -> Flying {
        Flying {
            target: Target {
                pos: start.pos + action.delta,
                vel: action.vel,
                yaw,
            },
            start: start.pos,
            start_time: start.time,
            steps: 0,
            held: None,
            coasted: false,
            trajectory: vec![start.pos],
        }
    }

    /// The next control period of `f`, with the vehicle at `est` now.
    pub fn next(&self, f: &mut Flying, pid: &mut Pid, est: &Estimate) -> Next {
        if f.steps > 0 || f.coasted {
            f.trajectory.push(est.pos);
        }
        let more = match self.mode {
            Mode::ClosedLoop => {
                let tol = self.cfg.arrival_tolerance_m;
                let arrived = tol.is_some_and(|t| (est.pos - f.target.pos).norm() <= t);
                f.steps < self.max_control_steps() && !(arrived && f.steps > 0)
            }
            Mode::OpenLoop => f.steps < self.cfg.open_loop_hold.max(1),
        };
        if more && !f.coasted {
            let rpm = match self.mode {
                Mode::ClosedLoop => pid.control(est, &f.target),
                Mode::OpenLoop => *f.held.get_or_insert_with(|| pid.control(est, &f.target)),
            };
            f.steps += 1;
            return Next::Motors(rpm);
        }
        if self.cfg.force_free_step && !f.coasted {
            f.coasted = true;
            return Next::Coast;
        }
        Next::Done(Outcome {
            start: f.start,
            target: f.target.pos,
            end: est.pos,
            duration_s: est.time - f.start_time,
            control_steps: f.steps,
            trajectory: std::mem::take(&mut f.trajectory),
        })
    }

    /// Execute one action from the plant's current state, the trajectory at the physics rate as
    /// far as the plant reports it.
    pub fn execute<P: Plant>(
        &mut self,
        plant: &mut P,
        pid: &mut Pid,
        action: &Action,
    ) -> Result<Outcome, PlantError> {
        let start = plant.estimate();
        let mut f = self.begin(&start, action, 0.0);
        let mut trace = vec![start.pos];
        loop {
            match self.next(&mut f, pid, &plant.estimate()) {
                Next::Motors(rpm) => plant.actuate(&rpm, &mut trace)?,
                Next::Coast => plant.coast(&mut trace)?,
                Next::Done(mut o) => {
                    o.trajectory = trace;
                    return Ok(o);
                }
            }
        }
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
