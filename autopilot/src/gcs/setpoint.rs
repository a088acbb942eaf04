//! Goals from a ground station: SET_POSITION_TARGET_LOCAL_NED, SET_POSITION_TARGET_GLOBAL_INT,
//! MAV_CMD_DO_REPOSITION (COMMAND_INT) and ArduPilot's guided waypoint (MISSION_ITEM_INT with
//! current = 2, what MAVProxy's `guided` sends to ArduPilot).
//! All become a GUIDED position goal in the local frame (`home`); the planner flies position only,
//! so a setpoint that asks for velocity, acceleration, force or yaw is refused with the fields
//! named, never half-flown. A refused goal leaves the vehicle holding where it is (`Fsm::goal_refused`).

use super::command::{verdict_result, Cmd};
use super::telemetry::build;
use super::{for_us, say, Ctx, Reply, Snapshot};
use crate::frames;
use flight::fsm::{FlightMode, Severity, Verdict};
use flight::home;
use flight::mission::alt_kind;
use mavlink::dialects::common::*;
use mavlink::MessageData;
use nalgebra::Vector3;

/// Position type mask "position only" (velocity, acceleration, force, yaw and yaw rate ignored) = 3576.
pub const POSITION_ONLY_MASK: u16 = 3576;

/// What a type mask asks for that the planner does not fly, in words; None for position only.
pub fn mask_problem(mask: u16) -> Option<String> {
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
    if !all(1 << 10) {
        asks.push("yaw");
    }
    if !all(1 << 11) {
        asks.push("yaw rate");
    }
    let what = match (mask & 0b111 != 0, asks.is_empty()) {
        (false, true) => return None,
        (true, true) => "ignores the position".to_string(),
        (true, false) => format!("ignores the position, asks for {}", asks.join(", ")),
        (false, false) => format!("asks for {}", asks.join(", ")),
    };
    Some(format!(
        "setpoint refused: type_mask {mask} {what}; only {POSITION_ONLY_MASK} (position) is flown"
    ))
}

/// Make `goal` (ENU) the GUIDED goal, or say why not and hold.
pub fn goal(goal: &Vector3<f64>, ctx: &mut Ctx, out: &mut Vec<Reply>) -> Result<(), ()> {
    match ctx.fsm.set_goal(goal, ctx.params) {
        Ok(()) => {
            let echo = Snapshot {
                target: ctx.fsm.goal,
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
    let pos = ctx.pos();
    let text = ctx.fsm.goal_refused(&pos, why);
    say(out, Severity::Warning, text);
    Err(())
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
    if let Some(e) = mask_problem(mask) {
        let _ = refuse(ctx, out, &e);
        return true;
    }
    let _ = match msg {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(t) => {
            if t.coordinate_frame != MavFrame::MAV_FRAME_LOCAL_NED {
                refuse(ctx, out, "setpoint refused: frame must be LOCAL_NED (1)")
            } else {
                let g = frames::ned_to_enu(&Vector3::new(t.x as f64, t.y as f64, t.z as f64));
                goal(&g, ctx, out)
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
                goal(&g, ctx, out)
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
    if !p[3].is_nan() {
        return denied(ctx, out, "yaw is not flown (heading is held): send NaN");
    }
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
    match goal(&g, ctx, out) {
        Ok(()) => MavResult::MAV_RESULT_ACCEPTED,
        Err(()) => MavResult::MAV_RESULT_DENIED,
    }
}

/// ArduPilot's guided waypoint: MISSION_ITEM(_INT) with current = 2 outside an upload. Answered
/// with MISSION_ACK, as ArduPilot does.
pub fn guided_item(
    frame: MavFrame,
    lat: f64,
    lon: f64,
    alt: f32,
    ctx: &mut Ctx,
    out: &mut Vec<Reply>,
    ack: impl Fn(MavMissionResult) -> Reply,
) {
    let result = match alt_kind(frame) {
        None => {
            say(
                out,
                Severity::Warning,
                "guided goal refused: frame must be global",
            );
            MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME
        }
        Some(kind) => match goal(&home::to_local(lat, lon, alt as f64, kind), ctx, out) {
            Ok(()) => MavMissionResult::MAV_MISSION_ACCEPTED,
            Err(()) => MavMissionResult::MAV_MISSION_DENIED,
        },
    };
    out.push(ack(result));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_position_only_masks_pass_and_refusals_name_the_fields() {
        assert_eq!(mask_problem(POSITION_ONLY_MASK), None);
        let zero = mask_problem(0).unwrap();
        assert_eq!(
            zero,
            "setpoint refused: type_mask 0 asks for velocity, acceleration, yaw, yaw rate; \
             only 3576 (position) is flown"
        );
        // 2552: position + yaw (yaw rate ignored), as PX4 offboard examples send.
        assert!(mask_problem(2552).unwrap().contains("asks for yaw;"));
        assert!(mask_problem(3576 | 1)
            .unwrap()
            .contains("ignores the position;"));
        assert!(mask_problem(3576 | (1 << 9)).unwrap().contains("force"));
        assert!(mask_problem(3576 & !(1 << 3)).unwrap().contains("velocity"));
    }
}
