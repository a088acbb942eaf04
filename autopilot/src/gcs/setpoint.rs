//! Goals from a ground station: SET_POSITION_TARGET_LOCAL_NED, SET_POSITION_TARGET_GLOBAL_INT,
//! MAV_CMD_DO_REPOSITION (COMMAND_INT) and ArduPilot's guided waypoint (MISSION_ITEM_INT with
//! current = 2, what MAVProxy's `guided` sends to ArduPilot).
//! All become a GUIDED position goal in the local frame (`home`), and a heading when they carry one
//! (the setpoint's yaw, DO_REPOSITION's and the waypoint's param 4; NaN keeps the heading flown),
//! which becomes `Fsm::yaw` (`home::yaw_from_heading_deg`). The planner flies position, so a
//! setpoint that asks for velocity, acceleration, force or a yaw rate is refused with the fields
//! named, never half-flown. A refused goal leaves the vehicle holding where it is
//! (`Fsm::goal_refused`).

use super::command::{verdict_result, Cmd};
use super::telemetry::build;
use super::{for_us, say, Ctx, Reply, Snapshot};
use crate::frames;
use flight::fsm::{FlightMode, Severity, Verdict};
use flight::home;
use flight::mission::{alt_kind, WireItem};
use mavlink::dialects::common::*;
use mavlink::MessageData;
use nalgebra::Vector3;

/// Position type mask "position only" (velocity, acceleration, force, yaw and yaw rate ignored) = 3576.
pub const POSITION_ONLY_MASK: u16 = 3576;
/// Position and yaw (velocity, acceleration, force and yaw rate ignored) = 2552, as PX4's and
/// MAVSDK's offboard position setpoints send.
pub const POSITION_YAW_MASK: u16 = 2552;
const YAW_IGNORED: u16 = 1 << 10;

/// Whether a type mask asks for the yaw as well as the position (Ok), or what it asks for that is
/// not flown, in words (Err).
pub fn mask_flies_yaw(mask: u16) -> Result<bool, String> {
    let all = |bits: u16| mask & bits == bits;
    let mut asks = Vec::new();
    if !all(0b111 << 3) {
        asks.push("velocity");
    }
    if !all(0b111 << 6) {
        asks.push("acceleration");
    }
    if mask & (1 << 9) != 0 {
        asks.push("force");
    }
    if !all(1 << 11) {
        asks.push("yaw rate");
    }
    let what = match (mask & 0b111 != 0, asks.is_empty()) {
        (false, true) => return Ok(mask & YAW_IGNORED == 0),
        (true, true) => "ignores the position".to_string(),
        (true, false) => format!("ignores the position, asks for {}", asks.join(", ")),
        (false, false) => format!("asks for {}", asks.join(", ")),
    };
    Err(format!(
        "setpoint refused: type_mask {mask} {what}; only {POSITION_ONLY_MASK} (position) and \
         {POSITION_YAW_MASK} (position and yaw) are flown"
    ))
}

/// A heading as MAVLink carries one (compass degrees; NaN: keep the one flown) → marq's yaw, or
/// why not.
fn heading(deg: f32) -> Result<Option<f64>, String> {
    if deg.is_nan() {
        Ok(None)
    } else if deg.is_finite() {
        Ok(Some(home::yaw_from_heading_deg(deg as f64)))
    } else {
        Err("the heading is not a number of degrees".into())
    }
}

/// Face `yaw` [rad, ENU] from now on, announced when it changes.
fn face(yaw: f64, ctx: &mut Ctx, out: &mut Vec<Reply>) {
    if (home::wrap_pi(yaw - ctx.fsm.yaw)).abs() > 1e-3 {
        say(
            out,
            Severity::Info,
            format!("heading {:.0}°", home::heading_deg_from_yaw(yaw)),
        );
    }
    ctx.fsm.yaw = yaw;
}

/// Make `goal` (ENU) the GUIDED goal, facing `yaw` [rad, ENU] when given, or say why not and hold.
pub fn goal(
    goal: &Vector3<f64>,
    yaw: Option<f64>,
    ctx: &mut Ctx,
    out: &mut Vec<Reply>,
) -> Result<(), ()> {
    match ctx.fsm.set_goal(goal, ctx.params) {
        Ok(()) => {
            if let Some(y) = yaw {
                face(y, ctx, out);
            }
            let echo = Snapshot {
                target: ctx.fsm.goal,
                yaw: ctx.fsm.yaw,
                ..ctx.snapshot.clone()
            };
            out.extend(build(POSITION_TARGET_LOCAL_NED_DATA::ID, &echo).map(Reply::Msg));
            Ok(())
        }
        Err(e) => refuse(ctx, out, &e),
    }
}

/// Say why a goal was refused; the vehicle holds (see `Fsm::goal_refused`).
fn refuse(ctx: &mut Ctx, out: &mut Vec<Reply>, why: &str) -> Result<(), ()> {
    refuse_goal(ctx, out, why);
    Err(())
}

/// A goal refused for `why`, said, the vehicle holding (also for setpoints the dialect cannot
/// decode).
pub(crate) fn refuse_goal(ctx: &mut Ctx, out: &mut Vec<Reply>, why: &str) {
    let pos = ctx.pos();
    let text = ctx.fsm.goal_refused(&pos, why);
    say(out, Severity::Warning, text);
}

/// The setpoint messages; true when `msg` was one of them.
pub fn handle(msg: &MavMessage, ctx: &mut Ctx, out: &mut Vec<Reply>) -> bool {
    let (target, mask) = match msg {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(t) => (t.target_system, t.type_mask.bits()),
        MavMessage::SET_POSITION_TARGET_GLOBAL_INT(t) => (t.target_system, t.type_mask.bits()),
        _ => return false,
    };
    let comp = match msg {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(t) => t.target_component,
        MavMessage::SET_POSITION_TARGET_GLOBAL_INT(t) => t.target_component,
        _ => 0,
    };
    if !for_us(target, comp) {
        say(
            out,
            Severity::Notice,
            format!("ignored setpoint for system {target}"),
        );
        return true;
    }
    let with_yaw = match mask_flies_yaw(mask) {
        Ok(y) => y,
        Err(e) => {
            let _ = refuse(ctx, out, &e);
            return true;
        }
    };
    let yaw_rad = match msg {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(t) => t.yaw,
        MavMessage::SET_POSITION_TARGET_GLOBAL_INT(t) => t.yaw,
        _ => f32::NAN,
    };
    // The setpoint's yaw is in radians, clockwise from north (LOCAL_NED's sense).
    let yaw = match with_yaw {
        false => None,
        true if yaw_rad.is_finite() => {
            Some(home::yaw_from_heading_deg((yaw_rad as f64).to_degrees()))
        }
        true => {
            let _ = refuse(ctx, out, "setpoint refused: its yaw is not a number");
            return true;
        }
    };
    let _ = match msg {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(t) => {
            if t.coordinate_frame != MavFrame::MAV_FRAME_LOCAL_NED {
                refuse(ctx, out, "setpoint refused: frame must be LOCAL_NED (1)")
            } else {
                let g = frames::ned_to_enu(&Vector3::new(t.x as f64, t.y as f64, t.z as f64));
                goal(&g, yaw, ctx, out)
            }
        }
        MavMessage::SET_POSITION_TARGET_GLOBAL_INT(t) => match alt_kind(t.coordinate_frame) {
            None => refuse(
                ctx,
                out,
                "setpoint refused: frame must be GLOBAL_INT or GLOBAL_RELATIVE_ALT_INT",
            ),
            Some(kind) => {
                let g = home::to_local(
                    t.lat_int as f64 * 1e-7,
                    t.lon_int as f64 * 1e-7,
                    t.alt as f64,
                    kind,
                );
                goal(&g, yaw, ctx, out)
            }
        },
        _ => Ok(()),
    };
    true
}

/// MAV_CMD_DO_REPOSITION: fly to a global position in GUIDED (switching to it when param2 asks).
pub fn reposition(c: &Cmd, ctx: &mut Ctx, out: &mut Vec<Reply>) -> MavResult {
    let Some((frame, x, y)) = c.int else {
        say(
            out,
            Severity::Warning,
            "DO_REPOSITION refused: send it as COMMAND_INT (it needs a frame)",
        );
        return MavResult::MAV_RESULT_UNSUPPORTED;
    };
    let p = &c.p;
    let denied = |ctx: &mut Ctx, out: &mut Vec<Reply>, why: &str| {
        let _ = refuse(ctx, out, &format!("DO_REPOSITION refused: {why}"));
        MavResult::MAV_RESULT_DENIED
    };
    let Some(kind) = alt_kind(frame) else {
        return denied(
            ctx,
            out,
            "frame must be GLOBAL_INT or GLOBAL_RELATIVE_ALT_INT",
        );
    };
    if !(p[0].is_nan() || p[0] == -1.0 || p[0] == 0.0) {
        return denied(ctx, out, "a speed per goal is not flown (set V_MAX)");
    }
    let yaw = match heading(p[3]) {
        Ok(y) => y,
        Err(e) => return denied(ctx, out, &e),
    };
    let change_mode = p[1].is_finite() && (p[1] as u32) & 1 == 1;
    if ctx.fsm.mode != FlightMode::Guided {
        if !change_mode {
            return denied(ctx, out, "not in GUIDED (or set param2 bit 0)");
        }
        let pos = ctx.pos();
        let v = ctx.fsm.set_mode(FlightMode::Guided.custom_mode(), &pos);
        if v != Verdict::Accepted {
            return verdict_result(v);
        }
    }
    let mut g = home::to_local(x as f64 * 1e-7, y as f64 * 1e-7, p[6] as f64, kind);
    if p[6].is_nan() {
        g.z = ctx.pos().z;
    }
    match goal(&g, yaw, ctx, out) {
        Ok(()) => MavResult::MAV_RESULT_ACCEPTED,
        Err(()) => MavResult::MAV_RESULT_DENIED,
    }
}

/// ArduPilot's guided waypoint: MISSION_ITEM(_INT) with current = 2 outside an upload, its
/// param 4 the heading. Answered with MISSION_ACK, as ArduPilot does.
pub fn guided_item(
    item: &WireItem,
    ctx: &mut Ctx,
    out: &mut Vec<Reply>,
    ack: impl Fn(MavMissionResult) -> Reply,
) {
    let (lat, lon) = (item.x as f64 * 1e-7, item.y as f64 * 1e-7);
    let result = match (alt_kind(item.frame), heading(item.params[3])) {
        (None, _) => {
            say(
                out,
                Severity::Warning,
                "guided goal refused: frame must be global",
            );
            MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME
        }
        (_, Err(e)) => {
            let _ = refuse(ctx, out, &format!("guided goal refused: {e}"));
            MavMissionResult::MAV_MISSION_INVALID_PARAM4
        }
        (Some(kind), Ok(yaw)) => {
            match goal(
                &home::to_local(lat, lon, item.z as f64, kind),
                yaw,
                ctx,
                out,
            ) {
                Ok(()) => MavMissionResult::MAV_MISSION_ACCEPTED,
                Err(()) => MavMissionResult::MAV_MISSION_DENIED,
            }
        }
    };
    out.push(ack(result));
}

/// MAV_CMD_CONDITION_YAW: face a heading (param 1, degrees), absolute (param 4 = 0) or relative to
/// the one flown (param 4 = 1, param 3 −1 counter-clockwise, else clockwise); the speed (param 2)
/// is the PID's own.
pub fn condition_yaw(c: &Cmd, ctx: &mut Ctx, out: &mut Vec<Reply>) -> MavResult {
    let [angle, _, direction, relative, ..] = c.p;
    if !angle.is_finite() || !(relative == 0.0 || relative == 1.0) {
        say(
            out,
            Severity::Warning,
            "CONDITION_YAW refused: param 1 degrees, param 4 0 (absolute) or 1 (relative)",
        );
        return MavResult::MAV_RESULT_DENIED;
    }
    let target = if relative == 1.0 {
        let sign = if direction == -1.0 { -1.0 } else { 1.0 };
        home::heading_deg_from_yaw(ctx.fsm.yaw) + sign * angle as f64
    } else {
        angle as f64
    };
    face(home::yaw_from_heading_deg(target), ctx, out);
    MavResult::MAV_RESULT_ACCEPTED
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn position_masks_pass_with_or_without_yaw_and_refusals_name_the_fields() {
        assert_eq!(mask_flies_yaw(POSITION_ONLY_MASK), Ok(false));
        assert_eq!(mask_flies_yaw(POSITION_YAW_MASK), Ok(true));
        let zero = mask_flies_yaw(0).unwrap_err();
        assert_eq!(
            zero,
            "setpoint refused: type_mask 0 asks for velocity, acceleration, yaw rate; \
             only 3576 (position) and 2552 (position and yaw) are flown"
        );
        assert!(mask_flies_yaw(3576 & !(1 << 11))
            .unwrap_err()
            .contains("asks for yaw rate;"));
        assert!(mask_flies_yaw(3576 | 1)
            .unwrap_err()
            .contains("ignores the position;"));
        assert!(mask_flies_yaw(3576 | (1 << 9))
            .unwrap_err()
            .contains("force"));
        assert!(mask_flies_yaw(3576 & !(1 << 3))
            .unwrap_err()
            .contains("velocity"));
    }
}
