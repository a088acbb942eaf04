//! Classical planners on the same inner loop as the learned one: what the RL planner has to beat.
//! Both decide the paper's action [Δx, Δy, Δz, v_target] every action period and the closed-loop
//! PID flies it, exactly as it flies a network's; they read the state estimate and the goal, not
//! the observation.
//!
//! - [`PStep`], the p-step family: a step toward the goal of `gain` × the distance, at most
//!   `cap_m` per axis (the direction kept), at a target speed `speed_mps`. The paper's
//!   p-controller is gain 1, cap Δ_max, speed 0.
//! - [`Follower`], a trajectory follower as PX4's position controller flies a goto: a setpoint
//!   that runs toward the goal along the straight line with jerk-limited acceleration, at most
//!   `cruise_mps`, braking on the curve v = √(2·a·d) so it stops on the goal, and never more than
//!   one step ahead of the vehicle (it waits for a vehicle held back by wind). Each action sends the
//!   PID to where the setpoint will be at the action's end, at its velocity there.
//!
//! Spelled as planner arguments: `p-step:gain=1,cap=0.5,speed=0`, `follower:cruise=2,accel=4,jerk=40`.

use crate::config::ExecutorConfig;
use crate::observe::Layout;
use crate::planner::{Brain, Decision};
use nalgebra::Vector3;
use std::fmt;
use std::str::FromStr;

/// The raw action that flies the step `delta` at scalar speed `speed` [m/s] with this scaling
/// (the step scaled, direction kept, so no axis exceeds Δ_max).
pub fn raw_action(delta: &Vector3<f64>, speed: f64, s: &ExecutorConfig) -> [f32; 4] {
    let m = delta.amax();
    let delta = if m > s.delta_m && m.is_finite() {
        delta * (s.delta_m / m)
    } else if m.is_finite() {
        *delta
    } else {
        Vector3::zeros()
    };
    let a = delta / s.delta_m;
    let speed_raw = if s.speed_scale > 0.0 {
        (speed / s.speed_scale - s.speed_offset).clamp(-1.0, 1.0)
    } else {
        -1.0
    };
    [a.x as f32, a.y as f32, a.z as f32, speed_raw as f32]
}

/// The p-step family.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PStep {
    pub gain: f64,
    pub cap_m: f64,
    pub speed_mps: f64,
}

impl Brain for PStep {
    fn act(&mut self, _obs: &[f32]) -> [f32; 4] {
        [0.0, 0.0, 0.0, -1.0]
    }

    fn decide(&mut self, d: &Decision) -> [f32; 4] {
        let step = (d.goal - d.est.pos) * self.gain;
        let m = step.amax();
        let step = if m > self.cap_m {
            step * (self.cap_m / m)
        } else {
            step
        };
        raw_action(&step, self.speed_mps, d.scaling)
    }

    fn reset(&mut self) {}

    fn layout(&self) -> Layout {
        Layout::Flight
    }

    fn name(&self) -> String {
        self.to_string()
    }
}

impl fmt::Display for PStep {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "p-step:gain={},cap={},speed={}",
            self.gain, self.cap_m, self.speed_mps
        )
    }
}

/// The trajectory follower (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Follower {
    pub cruise_mps: f64,
    pub accel_mps2: f64,
    pub jerk_mps3: f64,
    setpoint: Option<Setpoint>,
}

/// Where the follower's setpoint is, how fast it moves and accelerates (world frame).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Setpoint {
    pos: Vector3<f64>,
    vel: Vector3<f64>,
    acc: Vector3<f64>,
}

/// The setpoint's integration step [s].
const FOLLOWER_DT: f64 = 1.0 / 240.0;
/// The setpoint reaches its desired velocity with this time constant [s] (before the limits).
const FOLLOWER_TAU_S: f64 = 0.1;
/// The braking curve keeps this share of the deceleration in reserve.
const BRAKING_MARGIN: f64 = 0.8;

impl Follower {
    pub fn new(cruise_mps: f64, accel_mps2: f64, jerk_mps3: f64) -> Follower {
        Follower {
            cruise_mps,
            accel_mps2,
            jerk_mps3,
            setpoint: None,
        }
    }

    /// Advance the setpoint by `dt` toward `goal`.
    fn advance(&self, sp: &mut Setpoint, goal: &Vector3<f64>, dt: f64) {
        let d = goal - sp.pos;
        let n = d.norm();
        // Braking must begin early by the distance flown while the deceleration ramps up at the
        // jerk limit.
        let ramp = sp.vel.norm() * self.accel_mps2 / self.jerk_mps3;
        let speed = self
            .cruise_mps
            .min((2.0 * BRAKING_MARGIN * self.accel_mps2 * (n - ramp).max(0.0)).sqrt())
            .min(n / FOLLOWER_TAU_S);
        let want = if n > 1e-9 {
            d * (speed / n)
        } else {
            Vector3::zeros()
        };
        let acc = clip_norm((want - sp.vel) / FOLLOWER_TAU_S, self.accel_mps2);
        sp.acc += clip_norm(acc - sp.acc, self.jerk_mps3 * dt);
        sp.vel += sp.acc * dt;
        sp.pos += sp.vel * dt;
    }
}

fn clip_norm(v: Vector3<f64>, max: f64) -> Vector3<f64> {
    let n = v.norm();
    if n > max && n.is_finite() {
        v * (max / n)
    } else if n.is_finite() {
        v
    } else {
        Vector3::zeros()
    }
}

impl Brain for Follower {
    fn act(&mut self, _obs: &[f32]) -> [f32; 4] {
        [0.0, 0.0, 0.0, -1.0]
    }

    fn decide(&mut self, d: &Decision) -> [f32; 4] {
        let s = d.scaling;
        let start = d.est.pos;
        let mut sp = match self.setpoint {
            Some(sp) if !d.episode_start => sp,
            _ => Setpoint {
                pos: start,
                vel: d.est.vel,
                acc: Vector3::zeros(),
            },
        };
        let n = (s.max_duration_s / FOLLOWER_DT).round().max(1.0) as usize;
        for _ in 0..n {
            self.advance(&mut sp, &d.goal, FOLLOWER_DT);
        }
        // Never more than one step ahead of the vehicle: a vehicle held back by wind is waited for.
        let lead = sp.pos - start;
        if lead.amax() > s.delta_m {
            sp.pos = start + lead * (s.delta_m / lead.amax());
        }
        self.setpoint = Some(sp);
        let delta = sp.pos - start;
        // The PID's velocity target is v_target·Δ (eq. v_target): the speed that gives the
        // setpoint's velocity along the step.
        let speed = if delta.norm() > 1e-6 {
            sp.vel.dot(&delta).max(0.0) / delta.norm() * s.delta_m / delta.norm()
        } else {
            0.0
        };
        raw_action(&delta, speed, s)
    }

    fn reset(&mut self) {
        self.setpoint = None;
    }

    fn layout(&self) -> Layout {
        Layout::Flight
    }

    fn name(&self) -> String {
        self.to_string()
    }
}

impl fmt::Display for Follower {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "follower:cruise={},accel={},jerk={}",
            self.cruise_mps, self.accel_mps2, self.jerk_mps3
        )
    }
}

/// A classical planner by name.
#[derive(Clone, Debug, PartialEq)]
pub enum Classical {
    PStep(PStep),
    Follower(Follower),
}

impl Classical {
    pub fn brain(&self) -> Box<dyn Brain> {
        match self {
            Classical::PStep(p) => Box::new(*p),
            Classical::Follower(f) => Box::new(f.clone()),
        }
    }

    /// The next raw action (as a brain would decide it).
    pub fn decide(&mut self, d: &Decision) -> [f32; 4] {
        match self {
            Classical::PStep(p) => p.decide(d),
            Classical::Follower(f) => f.decide(d),
        }
    }
}

impl fmt::Display for Classical {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Classical::PStep(p) => p.fmt(f),
            Classical::Follower(x) => x.fmt(f),
        }
    }
}

/// Why a planner argument is not a classical planner.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParseError(String);

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ParseError {}

/// `KEY=VALUE,…` with exactly the keys `keys` (finite, non-negative values), in their order.
fn settings(family: &str, spec: &str, keys: &[&str]) -> Result<Vec<f64>, ParseError> {
    let usage = || {
        let form: Vec<String> = keys.iter().map(|k| format!("{k}=NUMBER")).collect();
        format!("{family}:{}", form.join(","))
    };
    let mut values = vec![None; keys.len()];
    for part in spec.split(',').filter(|p| !p.trim().is_empty()) {
        let (k, v) = part.split_once('=').ok_or_else(|| {
            ParseError(format!(
                "`{part}` in `{family}:{spec}` is not KEY=VALUE: write {}",
                usage()
            ))
        })?;
        let i = keys.iter().position(|x| *x == k.trim()).ok_or_else(|| {
            ParseError(format!(
                "{family} has no setting `{}`: write {}",
                k.trim(),
                usage()
            ))
        })?;
        let x: f64 = v
            .trim()
            .parse()
            .ok()
            .filter(|x: &f64| x.is_finite() && *x >= 0.0)
            .ok_or_else(|| {
                ParseError(format!("{family} {k}=`{v}` is not a non-negative number"))
            })?;
        values[i] = Some(x);
    }
    values
        .into_iter()
        .zip(keys)
        .map(|(v, k)| v.ok_or_else(|| ParseError(format!("{family} needs {k}: write {}", usage()))))
        .collect()
}

impl FromStr for Classical {
    type Err = ParseError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (family, spec) = s.split_once(':').unwrap_or((s, ""));
        match family {
            "p-step" => {
                let v = settings("p-step", spec, &["gain", "cap", "speed"])?;
                if v[0] <= 0.0 || v[1] <= 0.0 {
                    return Err(ParseError("p-step gain and cap must be above 0".into()));
                }
                Ok(Classical::PStep(PStep {
                    gain: v[0],
                    cap_m: v[1],
                    speed_mps: v[2],
                }))
            }
            "follower" => {
                let v = settings("follower", spec, &["cruise", "accel", "jerk"])?;
                if v.iter().any(|x| *x <= 0.0) {
                    return Err(ParseError(
                        "follower cruise, accel and jerk must be above 0".into(),
                    ));
                }
                Ok(Classical::Follower(Follower::new(v[0], v[1], v[2])))
            }
            other => Err(ParseError(format!(
                "`{other}` is not a classical planner: p-step:gain=G,cap=M,speed=V or follower:cruise=V,accel=A,jerk=J"
            ))),
        }
    }
}

#[cfg(test)]
mod tests;
