//! The flight-mode state machine, pure: what the vehicle should be doing given the commands it
//! accepted, the sim link, the GCS heartbeats and where it is. No sockets, no clocks of its own
//! (times come in as arguments), so every transition is tested directly.
//!
//! Modes use ArduCopter's custom-mode numbers: STABILIZE 0 (no manual input exists here, so it
//! only means "motors idle on the ground"), AUTO 3 (the RL planner flies the uploaded mission, leg by
//! leg, as GUIDED flies a goal), GUIDED 4 (the RL planner flies to the goal), LOITER 5 (the PID holds
//! a point), LAND 9 (descend, disarm on touchdown).
//!
//! The floor ends what cannot go on: a vehicle holding a point above the floor that is pressed onto
//! it (a downdraft or a wind it cannot fight) lands rather than be dragged along the floor with its
//! motors fighting; LAND on the floor disarms whether or not the wind still pushes it; and a fence
//! breach on the floor disarms at once. With the floor's friction that stops a vehicle the wind
//! would otherwise blow away, so a breach ends disarmed on the ground in any wind (`check_fence`).

use crate::fence::Fence;
use crate::mission::Mission;
use crate::params::{self, Params};
use nalgebra::Vector3;

/// ArduCopter-numbered flight modes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FlightMode {
    Stabilize,
    Auto,
    Guided,
    Loiter,
    Land,
    /// ArduCopter's RTL: climb to RTL_ALT, fly home, land there (`rtl`).
    Rtl,
    /// ArduCopter's BRAKE: hold where it is, at once (QGroundControl's Pause).
    Brake,
}

impl FlightMode {
    pub fn custom_mode(self) -> u32 {
        match self {
            FlightMode::Stabilize => 0,
            FlightMode::Auto => 3,
            FlightMode::Guided => 4,
            FlightMode::Loiter => 5,
            FlightMode::Land => 9,
            FlightMode::Rtl => 6,
            FlightMode::Brake => 17,
        }
    }

    pub fn from_custom_mode(m: u32) -> Option<FlightMode> {
        match m {
            0 => Some(FlightMode::Stabilize),
            3 => Some(FlightMode::Auto),
            4 => Some(FlightMode::Guided),
            5 => Some(FlightMode::Loiter),
            9 => Some(FlightMode::Land),
            6 => Some(FlightMode::Rtl),
            17 => Some(FlightMode::Brake),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            FlightMode::Stabilize => "STABILIZE",
            FlightMode::Auto => "AUTO",
            FlightMode::Guided => "GUIDED",
            FlightMode::Loiter => "LOITER",
            FlightMode::Land => "LAND",
            FlightMode::Rtl => "RTL",
            FlightMode::Brake => "BRAKE",
        }
    }
}

/// What to do this control period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Activity {
    /// Motors stopped.
    Off,
    /// The PID holds this point.
    Hold(Vector3<f64>),
    /// Descend at the landing speed.
    Land,
    /// The planner flies toward this goal, one RL action at a time.
    Guided(Vector3<f64>),
}

/// A command's outcome, as COMMAND_ACK will say it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    Accepted,
    TemporarilyRejected,
    Denied,
    Failed,
}

/// Severity of a status message (RFC 5424 numbers as STATUSTEXT uses them).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Severity {
    Critical = 2,
    Error = 3,
    Warning = 4,
    Notice = 5,
    Info = 6,
}

/// A line for the GCS (STATUSTEXT).
#[derive(Clone, Debug, PartialEq)]
pub struct Notice {
    pub severity: Severity,
    pub text: String,
}

/// The GCS-loss failsafe's progress.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GcsFailsafe {
    Clear,
    /// Holding since this time [s].
    Holding(f64),
    Landing,
}

/// The geofence failsafe's progress (breach → hold inside, then land).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FenceFailsafe {
    Clear,
    /// Holding inside since this sim time [s].
    Holding(f64),
    Landing,
}

/// The vehicle's mode state.
#[derive(Clone, Debug)]
pub struct Fsm {
    pub armed: bool,
    pub mode: FlightMode,
    pub goal: Option<Vector3<f64>>,
    pub hold: Option<Vector3<f64>>,
    /// On the ground (at boot, and after a touchdown).
    pub landed: bool,
    pub sim_ok: bool,
    /// The sim has answered at least once (before that the vehicle is still booting).
    pub sim_seen: bool,
    pub gcs_failsafe: GcsFailsafe,
    /// Time [s] of the last GCS heartbeat, if one was ever seen.
    pub last_gcs: Option<f64>,
    /// Bumped whenever the running action must stop (mode change, disarm, failsafe).
    pub epoch: u64,
    /// A flight started from the ground and the flight loop has not taken it yet
    /// ([`Fsm::take_flight_start`]).
    pub(crate) episode_start: bool,
    /// The goal changed and the flight loop has not taken it yet ([`Fsm::take_new_goal`]).
    pub(crate) new_goal: bool,
    pub goal_reached: bool,
    touchdown_s: f64,
    pub notices: Vec<Notice>,
    pub fence_failsafe: FenceFailsafe,
    /// Every motor was commanded at its floor in the last control period (set by the flight loop;
    /// the land detector reads it).
    pub motors_at_floor: bool,
    floor_s: f64,
    /// The uploaded mission and AUTO's place in it.
    pub mission: Mission,
    /// Parameters mission DO items set, waiting for `auto_step` to apply them.
    pub(crate) mission_params: Vec<(&'static str, f64)>,
    /// The mode the GCS-loss failsafe interrupted, resumed when the GCS comes back during the hold.
    resume: Option<FlightMode>,
    /// The heading to fly [rad, ENU: from east toward north; 0 faces east], set by whatever goal
    /// or command carries one (a MAVLink heading converts with `home::yaw_from_heading_deg`).
    pub yaw: f64,
    /// Where a landing the fence failsafe hurried goes: inside the fence, on the floor, flown by
    /// the PID's hold at full authority rather than at LAND_SPEED.
    descend_to: Option<Vector3<f64>>,
    /// RTL's leg (climb, then home), while in RTL.
    pub(crate) rtl: Option<crate::rtl::Leg>,
}

impl Default for Fsm {
    fn default() -> Self {
        Fsm {
            armed: false,
            mode: FlightMode::Stabilize,
            goal: None,
            hold: None,
            landed: true,
            sim_ok: false,
            sim_seen: false,
            gcs_failsafe: GcsFailsafe::Clear,
            last_gcs: None,
            epoch: 0,
            episode_start: false,
            new_goal: false,
            goal_reached: false,
            touchdown_s: 0.0,
            notices: Vec::new(),
            fence_failsafe: FenceFailsafe::Clear,
            motors_at_floor: false,
            floor_s: 0.0,
            mission: Mission::default(),
            mission_params: Vec::new(),
            resume: None,
            yaw: 0.0,
            descend_to: None,
            rtl: None,
        }
    }
}

/// Height below which the vehicle counts as on the floor [m], and the speed below which it is at
/// rest [m/s].
const GROUND_Z: f64 = 0.02;
const REST_V: f64 = 0.1;
const AIRBORNE_Z: f64 = 0.05;
/// Resting this long in LAND counts as touchdown [s of sim time].
const TOUCHDOWN_S: f64 = 0.3;
/// The land detector: motors at their floor this long in LAND without descending faster than
/// FLOOR_SINK_MPS counts as touchdown too (ArduPilot's detector waits 1 s on the same signs).
const FLOOR_S: f64 = 1.0;
const FLOOR_SINK_MPS: f64 = 0.05;
/// How far inside the fence a breach holds [m].
const FENCE_HOLD_MARGIN_M: f64 = 0.5;
/// A vehicle the breach hold cannot stop, this far past the fence, lands at once [m].
const FENCE_LAND_MARGIN_M: f64 = 0.2;

impl Fsm {
    /// Whether a flight started from the ground since the last call: then PID, observer and
    /// planner start fresh, as `QuadEnv::reset` does, and the goal it flies to is part of that
    /// fresh start (a pending new goal is taken with it).
    pub fn take_flight_start(&mut self) -> bool {
        let started = std::mem::take(&mut self.episode_start);
        if started {
            self.new_goal = false;
        }
        started
    }

    /// Whether the goal changed since the last call: observer and planner start a new episode
    /// toward it while the PID keeps flying.
    pub fn take_new_goal(&mut self) -> bool {
        std::mem::take(&mut self.new_goal)
    }

    pub(crate) fn say(&mut self, severity: Severity, text: impl Into<String>) {
        self.notices.push(Notice {
            severity,
            text: text.into(),
        });
    }

    pub(crate) fn interrupt(&mut self) {
        self.epoch += 1;
    }

    /// What to do now.
    pub fn activity(&self) -> Activity {
        if !self.armed || !self.sim_ok {
            return Activity::Off;
        }
        match self.mode {
            FlightMode::Stabilize => Activity::Off,
            // AUTO's goal is the current mission leg and RTL's its climb or the way home, each
            // flown exactly as a GUIDED goal.
            FlightMode::Guided | FlightMode::Auto | FlightMode::Rtl => {
                self.goal.map_or(Activity::Off, Activity::Guided)
            }
            FlightMode::Loiter | FlightMode::Brake => {
                self.hold.map_or(Activity::Off, Activity::Hold)
            }
            FlightMode::Land if self.landed => Activity::Off,
            FlightMode::Land => self.descend_to.map_or(Activity::Land, Activity::Hold),
        }
    }

    /// In the air for the purposes of status reporting and refusals.
    pub fn flying(&self) -> bool {
        self.armed && !self.landed
    }

    pub fn arm(&mut self) -> Verdict {
        if !self.sim_ok {
            self.say(Severity::Warning, "arm refused: no sim link");
            return Verdict::TemporarilyRejected;
        }
        if !self.armed {
            self.armed = true;
            self.episode_start = true;
            self.say(Severity::Info, "armed");
        }
        Verdict::Accepted
    }

    /// Disarm; in the air only when forced (the vehicle falls).
    pub fn disarm(&mut self, force: bool) -> Verdict {
        if !self.armed {
            return Verdict::Accepted;
        }
        if !self.landed && !force {
            self.say(
                Severity::Warning,
                "disarm refused: in the air (land, or force)",
            );
            return Verdict::Denied;
        }
        self.armed = false;
        self.goal = None;
        self.hold = None;
        self.gcs_failsafe = GcsFailsafe::Clear;
        self.fence_failsafe = FenceFailsafe::Clear;
        self.interrupt();
        self.say(Severity::Info, "disarmed");
        Verdict::Accepted
    }

    /// NAV_TAKEOFF to `alt` metres above home, straight up from `pos`. No altitude (0 or NaN)
    /// takes PILOT_TKOFF_ALT; one above the fence's ceiling is brought down to half a metre under
    /// it, with a warning: ground stations offer takeoff altitudes from their own minimum
    /// (QGroundControl's slider: 10 m without PILOT_TKOFF_ALT), and refusing after the arm would
    /// leave the vehicle armed on the floor.
    pub fn takeoff(&mut self, alt: f64, pos: &Vector3<f64>, p: &Params) -> Verdict {
        let ceiling = p.get(params::FENCE_ALT);
        let alt = if alt.is_nan() || alt == 0.0 {
            p.get(params::PILOT_TKOFF_ALT) / 100.0
        } else {
            alt
        };
        if !alt.is_finite() || alt < 0.1 {
            self.say(
                Severity::Warning,
                format!(
                    "takeoff refused: altitude {alt} m: give 0.1 m or more (0 or NaN: PILOT_TKOFF_ALT)"
                ),
            );
            return Verdict::Denied;
        }
        let low = (ceiling - FENCE_HOLD_MARGIN_M).max(0.1).min(ceiling);
        if alt > ceiling && self.armed && self.landed {
            self.say(
                Severity::Warning,
                format!(
                    "takeoff to {alt:.2} m is above the fence (FENCE_ALT {ceiling} m): taking off to {low:.2} m"
                ),
            );
        }
        let alt = if alt > ceiling { low } else { alt };
        if !self.armed {
            self.say(Severity::Warning, "takeoff refused: not armed");
            return Verdict::Denied;
        }
        if !self.landed {
            self.say(Severity::Warning, "takeoff refused: already flying");
            return Verdict::TemporarilyRejected;
        }
        let target = Vector3::new(pos.x, pos.y, alt);
        if self.mode == FlightMode::Guided {
            self.goal = Some(target);
            self.new_goal = true;
            self.goal_reached = false;
        } else {
            self.mode = FlightMode::Loiter;
            self.hold = Some(target);
        }
        self.interrupt();
        self.say(Severity::Info, format!("taking off to {alt:.2} m"));
        Verdict::Accepted
    }

    pub fn land(&mut self) -> Verdict {
        if !self.armed {
            self.say(Severity::Warning, "land refused: not armed");
            return Verdict::Denied;
        }
        self.descend_to = None;
        if self.mode != FlightMode::Land {
            self.mode = FlightMode::Land;
            self.interrupt();
            self.say(Severity::Info, "landing");
        }
        Verdict::Accepted
    }

    /// DO_SET_MODE / SET_MODE with an ArduCopter custom mode number.
    pub fn set_mode(&mut self, custom: u32, pos: &Vector3<f64>) -> Verdict {
        let Some(mode) = FlightMode::from_custom_mode(custom) else {
            self.say(
                Severity::Warning,
                format!("mode {custom} not supported (0, 3, 4, 5, 6, 9, 17)"),
            );
            return Verdict::Denied;
        };
        if mode == self.mode {
            return Verdict::Accepted;
        }
        // A mode the operator chose ends whatever the failsafe would have resumed or hurried.
        self.resume = None;
        self.descend_to = None;
        match mode {
            FlightMode::Stabilize if self.flying() => {
                self.say(
                    Severity::Warning,
                    "STABILIZE refused in the air: no manual input",
                );
                return Verdict::Denied;
            }
            FlightMode::Land => return self.land_or_set(),
            FlightMode::Auto => return self.enter_auto(pos),
            FlightMode::Rtl => return self.enter_rtl(pos),
            FlightMode::Guided => {
                // In the air GUIDED starts by holding where it is until a goal arrives.
                self.goal = self.flying().then_some(*pos);
                self.new_goal = true;
                self.goal_reached = false;
            }
            FlightMode::Loiter | FlightMode::Brake => self.hold = self.flying().then_some(*pos),
            FlightMode::Stabilize => {}
        }
        self.mode = mode;
        self.interrupt();
        self.say(Severity::Info, format!("mode {}", mode.name()));
        Verdict::Accepted
    }

    fn land_or_set(&mut self) -> Verdict {
        if self.armed {
            return self.land();
        }
        self.mode = FlightMode::Land;
        self.interrupt();
        self.say(Severity::Info, "mode LAND");
        Verdict::Accepted
    }

    /// A position goal (ENU, metres from home). Refusals say why and change nothing.
    pub fn set_goal(&mut self, goal: &Vector3<f64>, p: &Params) -> Result<(), String> {
        if !goal.iter().all(|x| x.is_finite()) {
            return Err("goal refused: not a finite position".into());
        }
        if !crate::mission::in_fence(goal, p) {
            return Err(format!("goal refused: {}", crate::mission::fence_words(p)));
        }
        if self.mode != FlightMode::Guided {
            return Err("goal refused: not in GUIDED".into());
        }
        if !self.armed {
            return Err("goal refused: not armed".into());
        }
        if self.goal.is_some_and(|g| (g - goal).norm() < 1e-4) {
            return Ok(());
        }
        self.goal = Some(*goal);
        self.new_goal = true;
        self.goal_reached = false;
        self.say(
            Severity::Info,
            format!("goal {:.2} {:.2} {:.2}", goal.x, goal.y, goal.z),
        );
        Ok(())
    }

    /// Once per control period with the latest estimate; `dt` is the control period [s].
    pub fn update(&mut self, pos: &Vector3<f64>, vel: &Vector3<f64>, dt: f64) {
        let flying_activity = !matches!(self.activity(), Activity::Off);
        if self.landed && self.armed && flying_activity && pos.z > AIRBORNE_Z {
            self.landed = false;
        }
        let on_floor = pos.z < GROUND_Z;
        let resting = on_floor && vel.norm() < REST_V;
        self.check_contact(pos);
        let landing = self.mode == FlightMode::Land && self.armed && !self.landed;
        if landing && on_floor && self.fence_failsafe == FenceFailsafe::Landing {
            // The fence's landing ends on the floor at once: the wind may still be dragging it.
            self.disarm_on_ground(resting, "fence breached: on the floor, disarmed");
            return;
        }
        // Motors idle and not sinking: on the ground, or held up by an updraft the idle thrust
        // cannot beat; either way LAND is over.
        let stalled = landing && self.motors_at_floor && vel.z > -FLOOR_SINK_MPS;
        self.floor_s = if stalled { self.floor_s + dt } else { 0.0 };
        // On the floor is touchdown even while a wind drags the vehicle along it: disarmed, the
        // floor holds it. A hop off the floor does not start the count again; a climb does.
        if landing && on_floor {
            self.touchdown_s += dt;
        } else if !landing || pos.z > AIRBORNE_Z {
            self.touchdown_s = 0.0;
        }
        if landing && (self.touchdown_s >= TOUCHDOWN_S || self.floor_s >= FLOOR_S) {
            let how = if self.touchdown_s >= TOUCHDOWN_S {
                "landed, disarmed"
            } else {
                "landed (motors at their floor, not descending), disarmed"
            };
            self.disarm_on_ground(resting, how);
        }
        if !self.armed && resting {
            self.landed = true;
        }
    }

    /// A hold (LOITER, a failsafe's hold, a takeoff) that was airborne and touches the floor
    /// cannot hold its point: it lands, rather than drag the vehicle along the floor with its
    /// motors fighting (pressed down, it hops along at the speed of the wind).
    fn check_contact(&mut self, pos: &Vector3<f64>) {
        let holding_above = matches!(self.activity(), Activity::Hold(h) if h.z > AIRBORNE_Z);
        if !holding_above || self.landed || pos.z >= GROUND_Z {
            return;
        }
        // A failsafe that was holding is landing now.
        if matches!(self.fence_failsafe, FenceFailsafe::Holding(_)) {
            self.fence_failsafe = FenceFailsafe::Landing;
        }
        if matches!(self.gcs_failsafe, GcsFailsafe::Holding(_)) {
            self.gcs_failsafe = GcsFailsafe::Landing;
        }
        self.land_now("pressed onto the floor, cannot hold: landing");
    }

    /// A failsafe's landing: LAND from now, the running action stopped, the reason said.
    pub(crate) fn land_now(&mut self, why: &str) {
        self.mode = FlightMode::Land;
        self.interrupt();
        self.say(Severity::Critical, why);
    }

    /// Disarm a vehicle on the floor (touchdown, or a breach there): motors off, goals and
    /// failsafes cleared.
    fn disarm_on_ground(&mut self, resting: bool, how: &str) {
        self.landed = resting;
        self.armed = false;
        self.goal = None;
        self.hold = None;
        self.gcs_failsafe = GcsFailsafe::Clear;
        self.fence_failsafe = FenceFailsafe::Clear;
        self.touchdown_s = 0.0;
        self.floor_s = 0.0;
        self.descend_to = None;
        self.interrupt();
        self.say(Severity::Info, how);
    }

    /// The geofence failsafe, once per control period at sim time `now` [s]. The vehicle outside
    /// the fence (FENCE_RAD, FENCE_ALT) holds at the nearest point half a metre inside, then lands
    /// after FS_LAND_TMO, as the GCS-loss failsafe does; sooner when the hold cannot stop it (half a
    /// metre further out: the wind is stronger than the vehicle). A breach on the floor disarms at
    /// once, and so does the floor during the hold or the landing (see `update`): in a wind no hold
    /// can fight, the vehicle ends disarmed on the ground close to where it crossed the fence.
    pub fn check_fence(&mut self, now: f64, pos: &Vector3<f64>, p: &Params) {
        if !self.flying() {
            return;
        }
        let fence = Fence {
            radius_m: p.get(params::FENCE_RAD),
            alt_m: p.get(params::FENCE_ALT),
        };
        match self.fence_failsafe {
            FenceFailsafe::Clear if !fence.contains(pos) => {
                let at = format!("{:.1} {:.1} {:.1}", pos.x, pos.y, pos.z);
                if pos.z < GROUND_Z {
                    self.say(
                        Severity::Critical,
                        format!("fence breached at {at}: on the floor"),
                    );
                    self.disarm_on_ground(false, "fence breached on the floor: disarmed");
                    return;
                }
                let inside = fence.clamp(pos, FENCE_HOLD_MARGIN_M);
                self.fence_failsafe = FenceFailsafe::Holding(now);
                self.mode = FlightMode::Loiter;
                self.hold = Some(inside);
                self.interrupt();
                self.say(
                    Severity::Critical,
                    format!("fence breached at {at}: holding"),
                );
            }
            FenceFailsafe::Holding(_) if fence.excess(pos) > FENCE_LAND_MARGIN_M => {
                // Down to the floor inside the fence as fast as the PID goes: every second in
                // the air is another metre or more of drift.
                let inside = fence.clamp(pos, FENCE_HOLD_MARGIN_M);
                self.descend_to = Some(Vector3::new(inside.x, inside.y, 0.0));
                self.fence_failsafe = FenceFailsafe::Landing;
                self.land_now("fence breached, the hold cannot stop it: landing");
            }
            FenceFailsafe::Holding(since) if now - since > p.get(params::FS_LAND_TMO) => {
                self.fence_failsafe = FenceFailsafe::Landing;
                self.land_now("fence breached: landing");
            }
            _ => {}
        }
    }

    /// A goal was reached (announced once per goal).
    pub fn arrived(&mut self, error_m: f64) {
        if !self.goal_reached {
            self.goal_reached = true;
            self.say(
                Severity::Info,
                format!("goal reached ({:.1} cm)", error_m * 100.0),
            );
        }
    }

    /// A heartbeat, or any command, from a GCS at time `now` [s]: the link is alive. A GCS that
    /// connects after another left therefore starts a fresh clock with its first message, and one
    /// that comes back while the failsafe holds gets its goal or mission resumed.
    pub fn gcs_heartbeat(&mut self, now: f64) {
        let was = self.gcs_failsafe;
        self.last_gcs = Some(now);
        if was == GcsFailsafe::Clear {
            return;
        }
        self.gcs_failsafe = GcsFailsafe::Clear;
        let resume = self.resume.take();
        match resume {
            Some(mode)
                if matches!(was, GcsFailsafe::Holding(_))
                    && self.mode == FlightMode::Loiter
                    && self.armed
                    && self.goal.is_some() =>
            {
                self.mode = mode;
                self.new_goal = true;
                self.goal_reached = false;
                self.interrupt();
                self.say(
                    Severity::Notice,
                    if mode == FlightMode::Auto {
                        "GCS heartbeat back: resuming the mission"
                    } else {
                        "GCS heartbeat back: resuming the goal"
                    },
                );
            }
            _ if was == GcsFailsafe::Landing && self.armed => {
                self.say(Severity::Notice, "GCS heartbeat back: still landing")
            }
            _ => self.say(Severity::Notice, "GCS heartbeat back"),
        }
    }

    /// The GCS-loss failsafe: while flying a goal, hold after FS_GCS_TMO without heartbeats, then
    /// land after FS_LAND_TMO more. Never without a GCS ever seen (as ArduPilot).
    pub fn check_gcs(&mut self, now: f64, pos: &Vector3<f64>, p: &Params) {
        let Some(last) = self.last_gcs else { return };
        let silent = now - last;
        match self.gcs_failsafe {
            GcsFailsafe::Clear => {
                let flying_goal = self.flying()
                    && matches!(self.mode, FlightMode::Guided | FlightMode::Auto)
                    && self.goal.is_some();
                if flying_goal && silent > p.get(params::FS_GCS_TMO) {
                    self.gcs_failsafe = GcsFailsafe::Holding(now);
                    self.resume = Some(self.mode);
                    self.mode = FlightMode::Loiter;
                    self.hold = Some(*pos);
                    self.interrupt();
                    self.say(Severity::Critical, "GCS heartbeat lost: holding");
                }
            }
            GcsFailsafe::Holding(since) => {
                if now - since > p.get(params::FS_LAND_TMO) && self.armed {
                    self.gcs_failsafe = GcsFailsafe::Landing;
                    self.land_now("GCS heartbeat lost: landing");
                }
            }
            GcsFailsafe::Landing => {}
        }
    }

    /// A goal was refused for `why`: a vehicle flying GUIDED stops and holds where it is rather than
    /// fly on toward a goal the operator no longer wants; on the ground it stays there. The text
    /// says which (the caller sends it).
    pub fn goal_refused(&mut self, pos: &Vector3<f64>, why: &str) -> String {
        if self.mode == FlightMode::Guided && self.flying() {
            if self.goal.is_none_or(|g| (g - pos).norm() > 1e-6) {
                self.goal = Some(*pos);
                self.new_goal = true;
                self.goal_reached = false;
            }
            format!("{why}: holding here")
        } else if self.mode == FlightMode::Guided && self.armed {
            format!("{why}: staying on the ground")
        } else {
            why.to_string()
        }
    }

    /// The sim stopped answering: stop commanding and say so.
    pub fn sim_lost(&mut self) {
        if self.sim_ok {
            self.sim_ok = false;
            self.interrupt();
            self.say(Severity::Critical, "sim link lost: motors not commanded");
        }
    }

    /// The sim answers again. A restarted sim is a new vehicle at rest: start over on the ground.
    pub fn sim_back(&mut self, restarted: bool) {
        let first = !self.sim_seen;
        self.sim_seen = true;
        if restarted {
            self.armed = false;
            self.landed = true;
            self.goal = None;
            self.hold = None;
            self.gcs_failsafe = GcsFailsafe::Clear;
            self.fence_failsafe = FenceFailsafe::Clear;
        }
        if !self.sim_ok || restarted {
            self.sim_ok = true;
            self.interrupt();
            if !first {
                self.say(
                    Severity::Notice,
                    if restarted {
                        "sim link back (sim restarted, disarmed)"
                    } else {
                        "sim link back"
                    },
                );
            }
        }
    }

    /// In a failsafe (MAV_STATE_CRITICAL): the sim link lost after it was up, or the GCS lost.
    pub fn critical(&self) -> bool {
        (self.sim_seen && !self.sim_ok)
            || self.gcs_failsafe != GcsFailsafe::Clear
            || self.fence_failsafe != FenceFailsafe::Clear
    }
}

#[cfg(test)]
mod tests;
