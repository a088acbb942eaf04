//! The mission: the items a ground station uploaded, each checked before the whole is accepted, and
//! where AUTO is in it. Pure: `gcs::mission` turns the MISSION_* protocol into calls here and
//! `flight::Fsm` applies the `Effect`s that stepping produces.
//!
//! Conventions (ArduPilot's, whose identity marq declares, so QGroundControl, MAVProxy and MAVSDK's
//! mission_raw number items as marq does): item 0 is home and is never flown; a mission flown from
//! the ground starts with NAV_TAKEOFF. Items AUTO flies:
//!
//! | command | params used | what AUTO does |
//! |---|---|---|
//! | NAV_TAKEOFF (22) | p4 heading, z = altitude | climb straight up to z above home |
//! | NAV_WAYPOINT (16) | p1 hold [s], p2 acceptance radius [m] (0: ARR_TOL), p4 heading, x/y/z | fly there with the RL planner |
//! | NAV_LAND (21) | p4 heading, x/y (0, 0: here) | fly over x/y, then LAND mode (descend, disarm on touchdown) |
//! | DO_CHANGE_SPEED (178) | p2 speed [m/s] (−1: unchanged) | V_MAX for the rest of the flight |
//! | USER_1 (31010) | p1 SER_W in [0, 1] | the planner's preference from here on |
//!
//! USER_1 is the SER_W command: common.xml offers it for exactly this ("user defined command; ground
//! station will not show the vehicle as flying through this item", its example being a set-parameter
//! item), where MAV_CMD_DO_SET_PARAMETER is deprecated and addresses a parameter by its index.
//! Positions are global (GLOBAL[_INT] above mean sea level, GLOBAL_RELATIVE_ALT[_INT] above home),
//! converted around the fixed home (`home`); every position must lie inside the geofence. A NAV
//! item's param 4 is the heading to face from that item on (compass degrees; NaN keeps the one
//! flown).

// The _INT frame names are superseded in common.xml, but QGroundControl, MAVSDK and MAVProxy send them.
#![allow(deprecated)]

use crate::home::{self, Alt};
use crate::params::{self, Params};
use mavlink::dialects::common::{MavCmd, MavFrame, MavMissionResult};
use nalgebra::Vector3;

/// Most items a mission may hold (home included).
pub const MAX_ITEMS: usize = 200;

/// One item as it travels in MISSION_ITEM_INT (x, y are degrees × 1e7 for global frames).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WireItem {
    pub frame: MavFrame,
    pub command: MavCmd,
    pub autocontinue: u8,
    pub params: [f32; 4],
    pub x: i32,
    pub y: i32,
    pub z: f32,
}

/// What an item asks of AUTO.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Step {
    Home,
    Takeoff {
        alt: f64,
    },
    Waypoint {
        pos: Vector3<f64>,
        hold_s: f64,
        radius: Option<f64>,
    },
    Land {
        xy: Option<(f64, f64)>,
    },
    Speed(f64),
    Preference(f64),
}

/// Why an item (and so the whole mission) was refused: the MISSION_ACK result and the reason.
#[derive(Clone, Debug, PartialEq)]
pub struct Refusal {
    pub result: MavMissionResult,
    pub text: String,
}

fn refuse(result: MavMissionResult, seq: u16, why: impl std::fmt::Display) -> Refusal {
    Refusal {
        result,
        text: format!("mission refused: item {seq} {why}"),
    }
}

/// How a global frame measures altitude (None for a frame that is not global).
pub fn alt_kind(frame: MavFrame) -> Option<Alt> {
    match frame {
        MavFrame::MAV_FRAME_GLOBAL | MavFrame::MAV_FRAME_GLOBAL_INT => Some(Alt::Amsl),
        MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT => {
            Some(Alt::Relative)
        }
        _ => None,
    }
}

/// Inside the geofence the autopilot flies goals in (`FENCE_RAD` around home, 0..`FENCE_ALT` up).
pub fn in_fence(p: &Vector3<f64>, params: &Params) -> bool {
    p.xy().norm() <= params.get(params::FENCE_RAD)
        && p.z >= 0.0
        && p.z <= params.get(params::FENCE_ALT)
}

/// The fence in words, for refusals.
pub fn fence_words(params: &Params) -> String {
    format!(
        "outside the fence ({} m, 0-{} m up)",
        params.get(params::FENCE_RAD),
        params.get(params::FENCE_ALT)
    )
}

impl Step {
    /// Check one item; seq 0 is home whatever it says (the GCS sends its idea of home there).
    pub fn parse(seq: u16, w: &WireItem, params: &Params) -> Result<Step, Refusal> {
        use MavMissionResult::*;
        if seq == 0 {
            return Ok(Step::Home);
        }
        let [p1, p2, _, p4] = w.params;
        let position = |need_alt: bool| position(seq, w, params, need_alt);
        let nav = matches!(
            w.command,
            MavCmd::MAV_CMD_NAV_TAKEOFF | MavCmd::MAV_CMD_NAV_WAYPOINT | MavCmd::MAV_CMD_NAV_LAND
        );
        if nav && p4.is_infinite() {
            return Err(refuse(
                MAV_MISSION_INVALID_PARAM4,
                seq,
                "heading (param 4) must be degrees or NaN",
            ));
        }
        match w.command {
            MavCmd::MAV_CMD_NAV_TAKEOFF => takeoff(seq, w, params),
            MavCmd::MAV_CMD_NAV_WAYPOINT => waypoint(seq, w, position(true)?),
            MavCmd::MAV_CMD_NAV_LAND => {
                if w.x == 0 && w.y == 0 {
                    return Ok(Step::Land { xy: None });
                }
                let mut p = position(false)?;
                p.z = 0.0;
                Ok(Step::Land {
                    xy: Some((p.x, p.y)),
                })
            }
            MavCmd::MAV_CMD_DO_CHANGE_SPEED => {
                let (lo, hi) = params.range(params::V_MAX);
                if p2 == -1.0 || p2.is_nan() {
                    Ok(Step::Speed(f64::NAN))
                } else if p2 >= lo && p2 <= hi {
                    Ok(Step::Speed(p2 as f64))
                } else {
                    Err(refuse(
                        MAV_MISSION_INVALID_PARAM2,
                        seq,
                        format!("speed must be in [{lo}, {hi}] m/s or -1"),
                    ))
                }
            }
            MavCmd::MAV_CMD_USER_1 => {
                if (0.0..=1.0).contains(&p1) {
                    Ok(Step::Preference(p1 as f64))
                } else {
                    Err(refuse(
                        MAV_MISSION_INVALID_PARAM1,
                        seq,
                        "SER_W (USER_1 param1) must be in [0, 1]",
                    ))
                }
            }
            other => Err(refuse(
                MAV_MISSION_UNSUPPORTED,
                seq,
                format!("command {} not flown", other as u32),
            )),
        }
    }
}

/// Where a NAV item goes, checked: a frame we read, an altitude when one is needed, inside the fence.
fn position(
    seq: u16,
    w: &WireItem,
    params: &Params,
    need_alt: bool,
) -> Result<Vector3<f64>, Refusal> {
    use MavMissionResult::*;
    let kind = alt_kind(w.frame).ok_or_else(|| {
        refuse(
            MAV_MISSION_UNSUPPORTED_FRAME,
            seq,
            format!("frame {:?}: use GLOBAL_RELATIVE_ALT_INT", w.frame),
        )
    })?;
    if need_alt && !w.z.is_finite() {
        return Err(refuse(
            MAV_MISSION_INVALID_PARAM7,
            seq,
            "altitude is not a number",
        ));
    }
    let p = home::to_local(w.x as f64 * 1e-7, w.y as f64 * 1e-7, w.z as f64, kind);
    if !in_fence(&p, params) {
        return Err(refuse(MAV_MISSION_DENIED, seq, fence_words(params)));
    }
    Ok(p)
}

/// NAV_TAKEOFF: an altitude above home between 10 cm and the fence's ceiling.
fn takeoff(seq: u16, w: &WireItem, params: &Params) -> Result<Step, Refusal> {
    let kind = alt_kind(w.frame).unwrap_or(Alt::Relative);
    let alt = match kind {
        Alt::Relative => w.z as f64,
        Alt::Amsl => w.z as f64 - home::HOME_ALT_M,
    };
    let ceiling = params.get(params::FENCE_ALT);
    if !alt.is_finite() || alt < 0.1 || alt > ceiling {
        return Err(refuse(
            MavMissionResult::MAV_MISSION_INVALID_PARAM7,
            seq,
            format!("takeoff altitude must be in [0.1, {ceiling}] m"),
        ));
    }
    Ok(Step::Takeoff { alt })
}

/// NAV_WAYPOINT at `pos`: a hold of 0–600 s (param 1) and an acceptance radius of up to 10 m
/// (param 2; 0 or NaN: the vehicle's own).
fn waypoint(seq: u16, w: &WireItem, pos: Vector3<f64>) -> Result<Step, Refusal> {
    use MavMissionResult::*;
    let [p1, p2, _, _] = w.params;
    let hold_s = if p1.is_nan() { 0.0 } else { p1 as f64 };
    if !(0.0..=600.0).contains(&hold_s) {
        return Err(refuse(
            MAV_MISSION_INVALID_PARAM1,
            seq,
            "hold must be 0..600 s",
        ));
    }
    let radius = match p2 {
        r if r.is_nan() || r == 0.0 => None,
        r if r > 0.0 && r <= 10.0 => Some(r as f64),
        _ => {
            return Err(refuse(
                MAV_MISSION_INVALID_PARAM2,
                seq,
                "acceptance radius must be 0..10 m",
            ))
        }
    };
    Ok(Step::Waypoint {
        pos,
        hold_s,
        radius,
    })
}

/// One accepted item.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Item {
    pub wire: WireItem,
    pub step: Step,
}

impl Item {
    /// The heading a NAV item asks for (param 4, compass degrees) as marq's yaw [rad, ENU].
    pub fn heading(&self) -> Option<f64> {
        let nav = matches!(
            self.step,
            Step::Takeoff { .. } | Step::Waypoint { .. } | Step::Land { .. }
        );
        let h = self.wire.params[3];
        (nav && h.is_finite()).then(|| home::yaw_from_heading_deg(h as f64))
    }
}

/// What the vehicle should do about the mission's progress.
#[derive(Clone, Debug, PartialEq)]
pub enum Effect {
    /// Fly to this point (ENU).
    Fly(Vector3<f64>),
    /// Hand over to LAND mode here.
    Land,
    /// Set a parameter for the rest of the flight (not saved to the parameter file).
    Param(&'static str, f64),
    /// Face this heading from now on [rad, ENU].
    Heading(f64),
    /// The last item is done: hold.
    Complete,
}

/// An upload under way.
#[derive(Clone, Debug, PartialEq)]
pub struct Upload {
    pub count: u16,
    pub items: Vec<Item>,
    /// Who is uploading (system, component).
    pub partner: (u8, u8),
    /// The partner sent MISSION_ITEM (float) rather than MISSION_ITEM_INT: request with
    /// MISSION_REQUEST from then on (the protocol's fallback).
    pub float_items: bool,
    /// Wall time [s] of the last request, and how many times the current one was sent.
    pub asked_at: f64,
    pub asks: u32,
}

/// MISSION_CURRENT's mission_state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum State {
    NoMission = 1,
    NotStarted = 2,
    Active = 3,
    Paused = 4,
    Complete = 5,
}

/// The stored mission and AUTO's place in it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mission {
    items: Vec<Item>,
    /// Seq of the current item (1 when a mission is loaded).
    pub current: u16,
    pub upload: Option<Upload>,
    /// Items reached since the GCS was last told (MISSION_ITEM_REACHED).
    pub reached: Vec<u16>,
    /// Parameters the mission changed since the GCS was last told (PARAM_VALUE).
    pub params_changed: Vec<&'static str>,
    /// MISSION_CURRENT changed since it was last sent.
    pub current_changed: bool,
    started: bool,
    complete: bool,
    /// The current item's arrival is pending a hold until this sim time [s].
    hold_until: Option<f64>,
    /// NAV_LAND's approach leg is flown; the next arrival hands over to LAND.
    approaching_land: bool,
}

impl Mission {
    /// Items stored, home included (0 when nothing was ever uploaded).
    pub fn len(&self) -> usize {
        self.items.len()
    }

    pub fn is_empty(&self) -> bool {
        self.items.len() <= 1
    }

    pub fn item(&self, seq: u16) -> Option<&Item> {
        self.items.get(seq as usize)
    }

    /// Replace the mission (an upload was accepted whole).
    pub fn replace(&mut self, items: Vec<Item>) {
        *self = Mission {
            current: if items.len() > 1 { 1 } else { 0 },
            items,
            current_changed: true,
            ..Default::default()
        };
    }

    pub fn clear(&mut self) {
        self.replace(Vec::new());
    }

    pub fn state(&self, in_auto: bool) -> State {
        if self.is_empty() {
            State::NoMission
        } else if self.complete {
            State::Complete
        } else if !self.started {
            State::NotStarted
        } else if in_auto {
            State::Active
        } else {
            State::Paused
        }
    }

    /// Make `seq` current (MISSION_SET_CURRENT); home counts as the first flown item.
    pub fn set_current(&mut self, seq: u16) -> Result<(), String> {
        if self.is_empty() {
            return Err("no mission loaded".into());
        }
        if seq as usize >= self.items.len() {
            return Err(format!(
                "item {seq} does not exist (mission has 1..{})",
                self.items.len() - 1
            ));
        }
        self.current = seq.max(1);
        self.complete = false;
        self.hold_until = None;
        self.approaching_land = false;
        self.current_changed = true;
        Ok(())
    }

    /// Start or resume AUTO at the current item from `pos`. From the ground the first item to fly
    /// (after any DO items) must be NAV_TAKEOFF; in the air a takeoff item counts as done.
    pub fn begin(&mut self, pos: &Vector3<f64>, on_ground: bool) -> Result<Vec<Effect>, String> {
        if self.is_empty() {
            return Err("AUTO refused: no mission loaded".into());
        }
        if self.complete {
            self.current = 1;
            self.complete = false;
        }
        let first_nav = self.items[self.current as usize..]
            .iter()
            .find(|i| !matches!(i.step, Step::Speed(_) | Step::Preference(_)));
        if on_ground && !matches!(first_nav.map(|i| i.step), Some(Step::Takeoff { .. })) {
            return Err("AUTO refused: on the ground, next item must be NAV_TAKEOFF".into());
        }
        self.started = true;
        self.hold_until = None;
        self.approaching_land = false;
        self.current_changed = true;
        Ok(self.enter(pos, on_ground))
    }

    /// Run the current item: DO items apply and pass at once; a NAV item yields its leg (and its
    /// heading, when it gives one).
    fn enter(&mut self, pos: &Vector3<f64>, on_ground: bool) -> Vec<Effect> {
        let mut out = Vec::new();
        loop {
            let Some(item) = self.items.get(self.current as usize).copied() else {
                self.complete = true;
                out.push(Effect::Complete);
                return out;
            };
            if let Some(yaw) = item.heading() {
                out.push(Effect::Heading(yaw));
            }
            match item.step {
                Step::Home => {}
                Step::Speed(v) => {
                    if v.is_finite() {
                        out.push(Effect::Param(params::V_MAX, v));
                    }
                }
                Step::Preference(w) => out.push(Effect::Param(params::SER_W, w)),
                Step::Takeoff { alt } if on_ground || pos.z < alt - 0.05 => {
                    out.push(Effect::Fly(Vector3::new(pos.x, pos.y, alt)));
                    return out;
                }
                Step::Takeoff { .. } => {}
                Step::Waypoint { pos: p, .. } => {
                    out.push(Effect::Fly(p));
                    return out;
                }
                Step::Land { xy: Some((x, y)) }
                    if (Vector3::new(x, y, pos.z) - pos).norm() > 0.1 =>
                {
                    self.approaching_land = true;
                    out.push(Effect::Fly(Vector3::new(x, y, pos.z)));
                    return out;
                }
                Step::Land { .. } => {
                    self.reached.push(self.current);
                    self.complete = true;
                    self.current_changed = true;
                    out.push(Effect::Land);
                    return out;
                }
            }
            if !matches!(item.step, Step::Home) {
                self.reached.push(self.current);
            }
            self.current += 1;
            self.current_changed = true;
        }
    }

    /// Once per control period in AUTO: has the current leg arrived? `goal` is the leg being flown,
    /// `t` sim time [s], `tol` the default acceptance radius (ARR_TOL).
    pub fn step(
        &mut self,
        pos: &Vector3<f64>,
        goal: &Vector3<f64>,
        t: f64,
        tol: f64,
    ) -> Vec<Effect> {
        if self.complete || !self.started {
            return Vec::new();
        }
        let Some(item) = self.items.get(self.current as usize).copied() else {
            return Vec::new();
        };
        if let Some(until) = self.hold_until {
            if t < until {
                return Vec::new();
            }
            self.hold_until = None;
            return self.next(pos);
        }
        let (radius, hold) = match item.step {
            Step::Waypoint { radius, hold_s, .. } => (radius.unwrap_or(tol), hold_s),
            _ => (tol, 0.0),
        };
        if (pos - goal).norm() > radius {
            return Vec::new();
        }
        if self.approaching_land {
            self.approaching_land = false;
            return self.enter(pos, false);
        }
        self.reached.push(self.current);
        if hold > 0.0 {
            self.hold_until = Some(t + hold);
            return Vec::new();
        }
        self.next(pos)
    }

    fn next(&mut self, pos: &Vector3<f64>) -> Vec<Effect> {
        self.current += 1;
        self.current_changed = true;
        self.enter(pos, false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn item(command: MavCmd, params: [f32; 4], enu: [f64; 3]) -> WireItem {
        let (lat, lon) = home::local_to_global(&Vector3::new(enu[0], enu[1], 0.0));
        WireItem {
            frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            command,
            autocontinue: 1,
            params,
            x: (lat * 1e7).round() as i32,
            y: (lon * 1e7).round() as i32,
            z: enu[2] as f32,
        }
    }

    fn load(wires: &[WireItem]) -> Result<Mission, Refusal> {
        let p = Params::default();
        let items = wires
            .iter()
            .enumerate()
            .map(|(i, w)| Step::parse(i as u16, w, &p).map(|step| Item { wire: *w, step }))
            .collect::<Result<Vec<_>, _>>()?;
        let mut m = Mission::default();
        m.replace(items);
        Ok(m)
    }

    use MavCmd::*;

    /// A NAV item's params with its heading (param 4) NaN: the heading flown is kept.
    const NAV: [f32; 4] = [0.0, 0.0, 0.0, f32::NAN];

    fn three_waypoints() -> Vec<WireItem> {
        vec![
            item(MAV_CMD_NAV_WAYPOINT, NAV, [0.0, 0.0, 0.0]),
            item(MAV_CMD_NAV_TAKEOFF, NAV, [0.0, 0.0, 1.0]),
            item(MAV_CMD_USER_1, [0.9, 0.0, 0.0, 0.0], [0.0; 3]),
            item(
                MAV_CMD_NAV_WAYPOINT,
                [0.0, 0.2, 0.0, f32::NAN],
                [1.0, 0.0, 1.0],
            ),
            item(MAV_CMD_DO_CHANGE_SPEED, [1.0, 0.3, -1.0, 0.0], [0.0; 3]),
            item(
                MAV_CMD_NAV_WAYPOINT,
                [1.0, 0.2, 0.0, f32::NAN],
                [1.0, 1.0, 1.0],
            ),
            item(MAV_CMD_NAV_WAYPOINT, NAV, [0.0, 1.0, 1.5]),
            WireItem {
                x: 0,
                y: 0,
                ..item(MAV_CMD_NAV_LAND, NAV, [0.0, 0.0, 0.0])
            },
        ]
    }

    #[test]
    fn a_nav_item_with_a_heading_turns_the_vehicle_from_there_on() {
        let mut wires = three_waypoints();
        wires[1].params[3] = 0.0; // take off facing north
        wires[3].params[3] = 90.0; // the first waypoint facing east
        let mut m = load(&wires).unwrap();
        let ground = Vector3::new(0.0, 0.0, 0.0);
        let e = m.begin(&ground, true).unwrap();
        assert_eq!(e[0], Effect::Heading(std::f64::consts::FRAC_PI_2));
        assert!(matches!(e[1], Effect::Fly(_)));
        let up = Vector3::new(0.0, 0.0, 1.0);
        let e = m.step(&up, &up, 1.0, 0.05);
        assert!(e.contains(&Effect::Heading(0.0)), "{e:?}");
        // NaN keeps the heading: no Heading effect for the next legs.
        let Some(&Effect::Fly(wp1)) = e.last() else {
            panic!("{e:?}")
        };
        let e = m.step(&wp1, &wp1, 2.0, 0.05);
        assert!(!e.iter().any(|x| matches!(x, Effect::Heading(_))), "{e:?}");
        // An infinite heading is no heading: the item is refused.
        let mut bad = three_waypoints();
        bad[3].params[3] = f32::INFINITY;
        let r = load(&bad).unwrap_err();
        assert_eq!(r.result, MavMissionResult::MAV_MISSION_INVALID_PARAM4);
        assert!(r.text.contains("item 3 heading"), "{}", r.text);
    }

    #[test]
    fn a_mission_flies_takeoff_do_items_waypoints_holds_and_lands_in_order() {
        let mut m = load(&three_waypoints()).unwrap();
        assert_eq!(m.state(false), State::NotStarted);
        let ground = Vector3::new(0.0, 0.0, 0.0);
        let e = m.begin(&ground, true).unwrap();
        assert_eq!(e, [Effect::Fly(Vector3::new(0.0, 0.0, 1.0))]);
        assert_eq!(m.current, 1);
        // Not there yet.
        let up = Vector3::new(0.0, 0.0, 1.0);
        assert!(m.step(&ground, &up, 1.0, 0.05).is_empty());
        // Takeoff reached: SER_W applies, then the first waypoint.
        let e = m.step(&Vector3::new(0.0, 0.0, 0.97), &up, 2.0, 0.05);
        assert_eq!(e[0], Effect::Param(params::SER_W, 0.9f32 as f64));
        let Effect::Fly(wp1) = e[1] else {
            panic!("{e:?}")
        };
        assert!((wp1 - Vector3::new(1.0, 0.0, 1.0)).norm() < 0.02);
        assert_eq!((m.current, m.reached.as_slice()), (3, &[1u16, 2][..]));
        // Its own radius, 0.2 m, counts.
        let e = m.step(&(wp1 - Vector3::new(0.15, 0.0, 0.0)), &wp1, 3.0, 0.05);
        assert_eq!(e[0], Effect::Param(params::V_MAX, 0.3f32 as f64));
        let Effect::Fly(wp2) = e[1] else {
            panic!("{e:?}")
        };
        // A one-second hold at the second waypoint, on sim time.
        assert!(m.step(&wp2, &wp2, 10.0, 0.05).is_empty());
        assert!(m.step(&wp2, &wp2, 10.5, 0.05).is_empty());
        let e = m.step(&wp2, &wp2, 11.0, 0.05);
        let Effect::Fly(wp3) = e[0] else {
            panic!("{e:?}")
        };
        assert_eq!(m.state(true), State::Active);
        assert_eq!(m.step(&wp3, &wp3, 12.0, 0.05), [Effect::Land]);
        assert_eq!(m.reached, [1, 2, 3, 4, 5, 6, 7]);
        assert_eq!(m.state(false), State::Complete);
    }

    #[test]
    fn bad_items_are_refused_with_the_mission_result_and_a_reason() {
        let p = Params::default();
        let cases = [
            (
                item(MAV_CMD_NAV_WAYPOINT, [0.0; 4], [9.0, 0.0, 1.0]),
                MavMissionResult::MAV_MISSION_DENIED,
                "fence",
            ),
            (
                item(MAV_CMD_NAV_WAYPOINT, [0.0; 4], [0.0, 0.0, 7.0]),
                MavMissionResult::MAV_MISSION_DENIED,
                "fence",
            ),
            (
                item(MAV_CMD_NAV_WAYPOINT, [-1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
                MavMissionResult::MAV_MISSION_INVALID_PARAM1,
                "hold",
            ),
            (
                item(MAV_CMD_NAV_TAKEOFF, [0.0; 4], [0.0, 0.0, 9.0]),
                MavMissionResult::MAV_MISSION_INVALID_PARAM7,
                "takeoff",
            ),
            (
                item(MAV_CMD_DO_CHANGE_SPEED, [1.0, 9.0, -1.0, 0.0], [0.0; 3]),
                MavMissionResult::MAV_MISSION_INVALID_PARAM2,
                "speed",
            ),
            (
                item(MAV_CMD_USER_1, [1.5, 0.0, 0.0, 0.0], [0.0; 3]),
                MavMissionResult::MAV_MISSION_INVALID_PARAM1,
                "SER_W",
            ),
            (
                item(MAV_CMD_NAV_LOITER_UNLIM, [0.0; 4], [0.0, 0.0, 1.0]),
                MavMissionResult::MAV_MISSION_UNSUPPORTED,
                "not flown",
            ),
            (
                WireItem {
                    frame: MavFrame::MAV_FRAME_LOCAL_NED,
                    ..item(MAV_CMD_NAV_WAYPOINT, [0.0; 4], [0.0, 0.0, 1.0])
                },
                MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME,
                "frame",
            ),
        ];
        for (w, result, word) in cases {
            let r = Step::parse(3, &w, &p).unwrap_err();
            assert_eq!(r.result, result, "{w:?}");
            assert!(
                r.text.contains(word) && r.text.contains("item 3"),
                "{}",
                r.text
            );
        }
        assert_eq!(
            Step::parse(0, &cases[0].0, &p),
            Ok(Step::Home),
            "item 0 is home"
        );
    }

    #[test]
    fn auto_from_the_ground_needs_a_takeoff_and_in_the_air_skips_it() {
        let mut w = three_waypoints();
        w.remove(1);
        let mut m = load(&w).unwrap();
        assert!(m
            .begin(&Vector3::zeros(), true)
            .unwrap_err()
            .contains("NAV_TAKEOFF"));
        let mut m2 = load(&three_waypoints()).unwrap();
        let air = Vector3::new(0.0, 0.0, 1.2);
        let e = m2.begin(&air, false).unwrap();
        assert!(matches!(e.last(), Some(Effect::Fly(p)) if (p.x - 1.0).abs() < 0.02));
        assert!(Mission::default().begin(&air, false).is_err());
        assert!(m.set_current(99).is_err());
        m.set_current(0).unwrap();
        assert_eq!(m.current, 1, "home is not flown");
    }

    #[test]
    fn land_with_a_position_flies_there_first() {
        let mut w = three_waypoints();
        w.truncate(2);
        w.push(item(MAV_CMD_NAV_LAND, NAV, [1.0, 1.0, 0.0]));
        let mut m = load(&w).unwrap();
        m.set_current(2).unwrap();
        let air = Vector3::new(0.0, 0.0, 1.0);
        let e = m.begin(&air, false).unwrap();
        let Effect::Fly(over) = e[0] else { panic!() };
        assert!((over - Vector3::new(1.0, 1.0, 1.0)).norm() < 0.02);
        assert_eq!(m.step(&over, &over, 1.0, 0.05), [Effect::Land]);
    }
}
