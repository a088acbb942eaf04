//! The policy's input: the paper's kinematic state (eq. obs_space), the extended state with the leaky
//! cumulative action errors (eqs. new_state, err_states), and optionally the SER preference weight.
//! One layout shared by the training environment and the flight planner.
//!
//! Layout (f32): `[x, y, z, roll, pitch, yaw, vx, vy, vz, wx, wy, wz]` (12, kinematic), then
//! `[ex, ey, ez]` (15, extended), then `[w]` (16, with preference). Positions are goal-relative:
//! p − goal + (0, 0, 1), so the trained goal (0, 0, 1) sees exactly the paper's absolute positions and
//! any other goal looks like it. The values are clipped as the paper's code clipped them
//! (docs/sources.md, "The paper's code": environments): x, y to ±6 m, z to [0, 2] m, roll and pitch to ±π, vx, vy to ±3 m/s,
//! vz to ±1 m/s.
//!
//! The flight profile's planner takes `Layout::Flight`: `[x, y, z]` = p − goal (no offset, no
//! floor clip: goals anywhere in the fence, clipped to ±3 m per axis), roll, pitch, yaw, velocity
//! (±5 m/s: the flight profile flies faster than the paper's clips), world angular velocity, the
//! action errors, w, the height above the floor, the PID's integral force ×10 [N] — what the inner
//! loop has learnt of the wind, carried from action to action —, where the vehicle is in the fence
//! (x and y over the fence radius, the height left below the ceiling) so it can keep clear of it,
//! the last action's own error p_{t+1} − (p_t + Δ) (what the wind and the vehicle did to it), and
//! the raw action the residual's base proposes for this step (30-d in all).

use crate::config::ErrorState;
use crate::plant::Estimate;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The goal the policy was trained to reach, in its own frame.
pub const TRAINED_GOAL: Vector3<f64> = Vector3::new(0.0, 0.0, 1.0);

/// Which observation a policy takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Layout {
    /// 12-d kinematic state (baseline, dist, lstm).
    Kinematic,
    /// 15-d: kinematic + action errors (dist-err, dist-err-u).
    Extended,
    /// 16-d: extended + the preference weight (multi-objective).
    Preference,
    /// 20-d: the flight profile's planner (module docs).
    Flight,
}

impl Layout {
    pub fn dim(self) -> usize {
        match self {
            Layout::Kinematic => 12,
            Layout::Extended => 15,
            Layout::Preference => 16,
            Layout::Flight => 30,
        }
    }

    /// Where the preference weight w sits in the observation (layouts that take one).
    pub fn preference_index(self) -> Option<usize> {
        match self {
            Layout::Preference | Layout::Flight => Some(15),
            _ => None,
        }
    }

    /// Names of the entries, for model cards and CSV headers.
    pub fn names(self) -> Vec<&'static str> {
        let all = [
            "x",
            "y",
            "z",
            "roll",
            "pitch",
            "yaw",
            "vx",
            "vy",
            "vz",
            "wx",
            "wy",
            "wz",
            "ex",
            "ey",
            "ez",
            "w",
            "height",
            "ix",
            "iy",
            "iz",
            "fence_x",
            "fence_y",
            "ceiling",
            "last_ex",
            "last_ey",
            "last_ez",
            "base_dx",
            "base_dy",
            "base_dz",
            "base_speed",
        ];
        all[..self.dim()].to_vec()
    }
}

/// Builds observations and keeps the action-error state across an episode.
#[derive(Clone, Debug, PartialEq)]
pub struct Observer {
    pub layout: Layout,
    /// α of eq. err_states: e ← e_raw + α·e′ (the paper's code form, α = 0.5).
    pub alpha: f64,
    /// Where the vehicle should go, in the world frame.
    pub goal: Vector3<f64>,
    /// SER preference weight w ∈ [0, 1] (only read by the preference and flight layouts).
    pub preference: f64,
    /// The PID's integral force [N] (only read by the flight layout; the RL step sets it).
    pub pid_force: Vector3<f64>,
    /// How the error state is kept across episode boundaries (`ErrorState`).
    pub error_state: ErrorState,
    /// The geofence the vehicle flies in (only read by the flight layout; the RL step sets it).
    pub fence: Option<crate::fence::Fence>,
    error: Vector3<f64>,
    /// The last action's error p_{t+1} − (p_t + Δ) before the leaky sum.
    last_raw: Vector3<f64>,
    /// What the residual's base would fly now, as a raw action (only read by the flight layout;
    /// the RL step sets it).
    pub base_action: [f32; 4],
    /// `ErrorState::PaperCode`: the last action's (unclipped) start and Δ in the policy's frame, as
    /// the paper's code remembered them, and whether a reset's update is still to be applied.
    last_start: Vector3<f64>,
    last_delta: Vector3<f64>,
    start_pending: bool,
}

impl Observer {
    pub fn new(layout: Layout, goal: Vector3<f64>) -> Self {
        Observer {
            layout,
            alpha: 0.5,
            goal,
            preference: 0.5,
            pid_force: Vector3::zeros(),
            error_state: ErrorState::Zeroed,
            fence: None,
            error: Vector3::zeros(),
            last_raw: Vector3::zeros(),
            base_action: [0.0, 0.0, 0.0, -1.0],
            last_start: Vector3::zeros(),
            last_delta: Vector3::zeros(),
            start_pending: false,
        }
    }

    /// Start of an episode. `ErrorState::Zeroed`: the error state is zero. `ErrorState::PaperCode`:
    /// the next observation's position updates it against the remembered last action, as the
    /// paper's code did in `reset()` ([`Observer::begin_at`]).
    pub fn reset(&mut self) {
        match self.error_state {
            ErrorState::Zeroed => self.error = Vector3::zeros(),
            ErrorState::PaperCode => self.start_pending = true,
        }
        self.last_raw = Vector3::zeros();
    }

    /// An episode ended (`ErrorState::PaperCode`: the error and the remembered action are zeroed,
    /// as the paper's code did when it reported `done`; nothing otherwise).
    pub fn end_episode(&mut self) {
        if self.error_state == ErrorState::PaperCode {
            self.error = Vector3::zeros();
            self.last_start = Vector3::zeros();
            self.last_delta = Vector3::zeros();
        }
    }

    /// Apply a pending reset's update at the episode's first position `pos`:
    /// e ← clip(p₀) − (last start + last Δ) + α·e (after an ended episode: e = clip(p₀)).
    pub fn begin_at(&mut self, pos: &Vector3<f64>) {
        if std::mem::take(&mut self.start_pending) {
            let raw = self.policy_position(pos) - (self.last_start + self.last_delta);
            self.error = raw + self.alpha * self.error;
        }
    }

    /// The leaky cumulative action error (x_e, y_e, z_e).
    pub fn error(&self) -> Vector3<f64> {
        self.error
    }

    /// Goal-relative position in the policy's frame, clipped: p − goal + (0, 0, 1) for the paper's
    /// layouts, p − goal for the flight layout.
    pub fn policy_position(&self, pos: &Vector3<f64>) -> Vector3<f64> {
        if self.layout == Layout::Flight {
            (pos - self.goal).map(|x| x.clamp(-FLIGHT_CLIP_M, FLIGHT_CLIP_M))
        } else {
            clip_position(&(pos - self.goal + TRAINED_GOAL))
        }
    }

    /// The position in the policy's frame before the clip (the paper's code measured the error
    /// from the unclipped start of the action).
    fn unclipped_position(&self, pos: &Vector3<f64>) -> Vector3<f64> {
        if self.layout == Layout::Flight {
            pos - self.goal
        } else {
            pos - self.goal + TRAINED_GOAL
        }
    }

    /// After an action moved the vehicle from `start` to `end` while aiming at `start + delta`:
    /// e ← (p_{t+1} − (p_t + Δ)) + α·e, on the clipped positions the policy sees (the start
    /// unclipped with `ErrorState::PaperCode`).
    pub fn record_action(
        &mut self,
        start: &Vector3<f64>,
        delta: &Vector3<f64>,
        end: &Vector3<f64>,
    ) {
        let from = match self.error_state {
            ErrorState::Zeroed => self.policy_position(start),
            ErrorState::PaperCode => {
                self.last_start = self.unclipped_position(start);
                self.last_delta = *delta;
                self.last_start
            }
        };
        let raw = self.policy_position(end) - (from + delta);
        self.last_raw = raw;
        self.error = raw + self.alpha * self.error;
    }

    /// The observation vector for the current estimate.
    pub fn observe(&self, est: &Estimate) -> Vec<f32> {
        let mut obs = Vec::with_capacity(self.layout.dim());
        self.observe_into(est, &mut obs);
        obs
    }

    /// Like `observe`, into a reused buffer.
    pub fn observe_into(&self, est: &Estimate, obs: &mut Vec<f32>) {
        obs.clear();
        let p = self.policy_position(&est.pos);
        let rpy = est.rpy();
        let pi = std::f64::consts::PI;
        let v = est.vel;
        let (vxy, vz) = if self.layout == Layout::Flight {
            (5.0, 5.0)
        } else {
            (3.0, 1.0)
        };
        let w = est.omega_world();
        let kin = [
            p.x,
            p.y,
            p.z,
            rpy.x.clamp(-pi, pi),
            rpy.y.clamp(-pi, pi),
            rpy.z,
            v.x.clamp(-vxy, vxy),
            v.y.clamp(-vxy, vxy),
            v.z.clamp(-vz, vz),
            w.x,
            w.y,
            w.z,
        ];
        obs.extend(kin.iter().map(|&x| x as f32));
        if self.layout != Layout::Kinematic {
            obs.extend(self.error.iter().map(|&x| x as f32));
        }
        if matches!(self.layout, Layout::Preference | Layout::Flight) {
            obs.push(self.preference as f32);
        }
        if self.layout == Layout::Flight {
            obs.push(est.pos.z.clamp(0.0, 5.0) as f32);
            obs.extend(self.pid_force.iter().map(|&f| (10.0 * f) as f32));
            let (fx, fy, ceiling) = match self.fence {
                Some(f) if f.radius_m > 0.0 => (
                    est.pos.x / f.radius_m,
                    est.pos.y / f.radius_m,
                    f.alt_m - est.pos.z,
                ),
                _ => (0.0, 0.0, 5.0),
            };
            obs.extend(
                [
                    fx.clamp(-2.0, 2.0),
                    fy.clamp(-2.0, 2.0),
                    ceiling.clamp(-2.0, 5.0),
                ]
                .map(|x| x as f32),
            );
            obs.extend(self.last_raw.iter().map(|&x| x.clamp(-2.0, 2.0) as f32));
            obs.extend(self.base_action);
        }
    }
}

/// The flight layout's relative-position clip per axis [m] (above the 2.25 m carrot).
const FLIGHT_CLIP_M: f64 = 3.0;

fn clip_position(p: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(
        p.x.clamp(-6.0, 6.0),
        p.y.clamp(-6.0, 6.0),
        p.z.clamp(0.0, 2.0),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    fn est(pos: Vector3<f64>) -> Estimate {
        Estimate {
            pos,
            att: UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3),
            vel: Vector3::new(0.5, -4.0, 2.0),
            body_rates: Vector3::new(0.0, 0.0, 1.0),
            time: 0.0,
        }
    }

    #[test]
    fn layouts_have_the_paper_dimensions_and_order() {
        let goal = TRAINED_GOAL;
        let mut o = Observer::new(Layout::Preference, goal);
        o.preference = 0.25;
        let obs = o.observe(&est(Vector3::new(2.0, 0.0, 0.5)));
        assert_eq!(obs.len(), 16);
        assert_eq!(&obs[0..3], &[2.0, 0.0, 0.5]);
        assert!((obs[3] - 0.1).abs() < 1e-6 && (obs[4] + 0.2).abs() < 1e-6);
        assert!((obs[5] - 0.3).abs() < 1e-6);
        // vy clipped to −3, vz to +1.
        assert_eq!(&obs[6..9], &[0.5, -3.0, 1.0]);
        assert_eq!(&obs[12..15], &[0.0, 0.0, 0.0]);
        assert_eq!(obs[15], 0.25);
        assert_eq!(
            Observer::new(Layout::Kinematic, goal)
                .observe(&est(goal))
                .len(),
            12
        );
        assert_eq!(Layout::Extended.names().last(), Some(&"ez"));
        assert_eq!(Layout::Flight.names().len(), Layout::Flight.dim());
    }

    #[test]
    fn the_flight_layout_is_goal_relative_with_height_the_pid_integral_the_fence_and_the_last_error(
    ) {
        let mut o = Observer::new(Layout::Flight, Vector3::new(1.0, 2.0, 2.5));
        o.preference = 0.7;
        o.pid_force = Vector3::new(0.01, -0.02, 0.2);
        o.fence = Some(crate::fence::Fence {
            radius_m: 4.0,
            alt_m: 3.0,
        });
        let obs = o.observe(&est(Vector3::new(2.0, -5.0, 0.5)));
        assert_eq!(obs.len(), 30);
        // p − goal, no +1 offset and no floor clip; −7 m clipped to −3.
        assert_eq!(&obs[0..3], &[1.0, -3.0, -2.0]);
        // The flight layout's velocity clip is ±5 m/s on every axis.
        assert_eq!(&obs[6..9], &[0.5, -4.0, 2.0]);
        // Where it is in the fence: x, y over the radius, the height left below the ceiling.
        assert_eq!(&obs[20..23], &[0.5, -1.25, 2.5]);
        assert_eq!(&obs[23..26], &[0.0, 0.0, 0.0], "no action yet");
        o.record_action(
            &Vector3::new(1.0, 2.0, 2.5),
            &Vector3::new(0.3, 0.0, 0.0),
            &Vector3::new(1.2, 2.0, 2.5),
        );
        let after = o.observe(&est(Vector3::new(2.0, -5.0, 0.5)));
        assert!((after[23] + 0.1).abs() < 1e-6, "{:?}", &after[23..26]);
        assert_eq!(&obs[12..15], &[0.0, 0.0, 0.0]);
        assert!((obs[15] - 0.7).abs() < 1e-7);
        assert_eq!(obs[16], 0.5, "height above the floor");
        assert!(
            (obs[17] - 0.1).abs() < 1e-6
                && (obs[18] + 0.2).abs() < 1e-6
                && (obs[19] - 2.0).abs() < 1e-6
        );
        assert_eq!(Layout::Flight.preference_index(), Some(15));
        assert_eq!(Layout::Preference.preference_index(), Some(15));
        assert_eq!(Layout::Extended.preference_index(), None);
    }

    #[test]
    fn positions_are_goal_relative_in_the_trained_frame() {
        let o = Observer::new(Layout::Kinematic, Vector3::new(5.0, -3.0, 2.0));
        let obs = o.observe(&est(Vector3::new(5.0, -3.0, 1.5)));
        assert_eq!(&obs[0..3], &[0.0, 0.0, 0.5]);
        // Far away: clipped to what the paper's code saw.
        let obs = o.observe(&est(Vector3::new(-20.0, -3.0, 9.0)));
        assert_eq!(&obs[0..3], &[-6.0, 0.0, 2.0]);
    }

    #[test]
    fn error_state_is_leaky_with_alpha_one_half() {
        let mut o = Observer::new(Layout::Extended, TRAINED_GOAL);
        let p0 = Vector3::new(0.0, 0.0, 0.0);
        let d = Vector3::new(0.05, 0.0, 0.05);
        // Fell 1 cm short on x, 2 cm on z.
        let p1 = Vector3::new(0.04, 0.0, 0.03);
        o.record_action(&p0, &d, &p1);
        assert!((o.error() - Vector3::new(-0.01, 0.0, -0.02)).norm() < 1e-12);
        // A perfect step halves it.
        o.record_action(&p1, &d, &(p1 + d));
        assert!((o.error() - Vector3::new(-0.005, 0.0, -0.01)).norm() < 1e-12);
        o.reset();
        assert_eq!(o.error(), Vector3::zeros());
    }

    #[test]
    fn the_paper_codes_error_state_carries_the_start_into_the_first_observation() {
        let mut o = Observer::new(Layout::Extended, TRAINED_GOAL);
        o.error_state = ErrorState::PaperCode;
        let p0 = Vector3::new(2.0, 0.0, 0.0);
        o.reset();
        assert_eq!(
            o.error(),
            Vector3::zeros(),
            "applied at the first observation"
        );
        o.begin_at(&p0);
        assert_eq!(o.error(), p0, "e = clip(p₀) against zeroed memories");
        o.begin_at(&p0);
        assert_eq!(o.error(), p0, "only once per reset");
        // A step: measured from the unclipped start (z = 2.5 is above the 2 m clip).
        let start = Vector3::new(0.0, 0.0, 2.5);
        let d = Vector3::new(0.0, 0.0, -0.05);
        let end = Vector3::new(0.0, 0.0, 2.4);
        o.record_action(&start, &d, &end);
        let raw = Vector3::new(0.0, 0.0, 2.0) - (start + d);
        assert!((o.error() - (raw + 0.5 * p0)).norm() < 1e-12);
        // The episode ends: zeroed. Two resets without a step: e = p₀, then 1.5·p₀.
        o.end_episode();
        assert_eq!(o.error(), Vector3::zeros());
        o.reset();
        o.begin_at(&p0);
        o.reset();
        o.begin_at(&p0);
        assert!((o.error() - 1.5 * p0).norm() < 1e-12);
        // Without an ended episode the reset measures against the remembered last action.
        o.record_action(&start, &d, &end);
        let before = o.error();
        o.reset();
        o.begin_at(&p0);
        let expected = p0 - (start + d) + 0.5 * before;
        assert!((o.error() - expected).norm() < 1e-12);
        // The zeroed bookkeeping ignores end_episode and zeroes at reset.
        let mut z = Observer::new(Layout::Extended, TRAINED_GOAL);
        z.record_action(&start, &d, &end);
        z.end_episode();
        assert_ne!(z.error(), Vector3::zeros());
        z.reset();
        z.begin_at(&p0);
        assert_eq!(z.error(), Vector3::zeros());
    }
}
