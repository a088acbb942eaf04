//! Frames whose checksum is right but whose fields the dialect cannot decode: an enum value
//! common.xml does not define (a frame 200, a command 31337, a param_type 99, a mission_type 7).
//! The vehicle does not fly them, but it answers each one that is addressed to it, read from the raw
//! payload, the way it answers a refusal it can decode: COMMAND_ACK UNSUPPORTED or DENIED,
//! MISSION_ACK with the reason, the unchanged PARAM_VALUE, or for a setpoint the hold a refused goal
//! gets, each with a STATUSTEXT naming the field and the value.
//!
//! Offsets are the MAVLink 2 wire order (fields by size, extensions last); MAVLink 2 drops trailing
//! zero bytes, so a byte past the end of the payload is 0.

use super::command::ack;
use super::{for_us, mission, param_value_named, say, sender, setpoint, Ctx, Reply};
use crate::link::Frame;
use flight::fsm::Severity;
use mavlink::dialects::common::*;
use mavlink::MessageData;
use num_traits::FromPrimitive;

/// Byte `i` of the payload (0 past its end, as MAVLink 2's truncation means).
pub(crate) fn byte(f: &Frame, i: usize) -> u8 {
    f.payload.get(i).copied().unwrap_or(0)
}

/// The little-endian u16 at `i`.
pub(crate) fn u16_at(f: &Frame, i: usize) -> u16 {
    u16::from_le_bytes([byte(f, i), byte(f, i + 1)])
}

/// A command id common.xml does not define.
pub(crate) fn unknown_command(cmd: u16) -> bool {
    MavCmd::from_u16(cmd).is_none()
}

/// A frame common.xml does not define.
pub(crate) fn unknown_frame(frame: u8) -> bool {
    MavFrame::from_u8(frame).is_none()
}

/// Answer one undecodable frame (see the module doc); frames for another system change nothing.
pub fn answer(f: &Frame, ctx: &mut Ctx, out: &mut Vec<Reply>) {
    match f.msgid {
        HEARTBEAT_DATA::ID => {
            // A ground station's heartbeat with, say, an autopilot type from a newer dialect still
            // says the station is alive.
            if byte(f, 4) == MavType::MAV_TYPE_GCS as u8 {
                ctx.fsm.gcs_heartbeat(ctx.now);
            }
        }
        COMMAND_LONG_DATA::ID => {
            if addressed(f, 30, out) {
                let cmd = u16_at(f, 28);
                say(
                    out,
                    Severity::Notice,
                    format!("command {cmd} not supported"),
                );
                out.push(ack(cmd, MavResult::MAV_RESULT_UNSUPPORTED, sender(f)));
            }
        }
        COMMAND_INT_DATA::ID => {
            if addressed(f, 30, out) {
                let (cmd, frame) = (u16_at(f, 28), byte(f, 32));
                let result = if unknown_command(cmd) {
                    say(
                        out,
                        Severity::Notice,
                        format!("command {cmd} not supported"),
                    );
                    MavResult::MAV_RESULT_UNSUPPORTED
                } else {
                    say(
                        out,
                        Severity::Warning,
                        format!("command {cmd} refused: frame {frame} unknown"),
                    );
                    MavResult::MAV_RESULT_DENIED
                };
                out.push(ack(cmd, result, sender(f)));
            }
        }
        SET_POSITION_TARGET_LOCAL_NED_DATA::ID | SET_POSITION_TARGET_GLOBAL_INT_DATA::ID => {
            if addressed(f, 50, out) {
                let why = format!("setpoint refused: frame {} unknown", byte(f, 52));
                setpoint::refuse_goal(ctx, out, &why);
            }
        }
        PARAM_SET_DATA::ID => {
            if for_us(byte(f, 4), byte(f, 5)) {
                let id = &f.payload[6.min(f.payload.len())..22.min(f.payload.len())];
                let end = id.iter().position(|&b| b == 0).unwrap_or(id.len());
                let name = String::from_utf8_lossy(&id[..end]).into_owned();
                param_type_refused(&name, byte(f, 22), ctx, out);
            }
        }
        MISSION_ITEM_INT_DATA::ID | MISSION_ITEM_DATA::ID => mission::undecodable_item(f, ctx, out),
        MISSION_COUNT_DATA::ID | MISSION_REQUEST_INT_DATA::ID | MISSION_REQUEST_DATA::ID => {
            mission_type_refused(f, 2, 4, out)
        }
        MISSION_REQUEST_LIST_DATA::ID | MISSION_CLEAR_ALL_DATA::ID => {
            mission_type_refused(f, 0, 2, out)
        }
        _ => {}
    }
}

/// Whether the frame's target (system at `at`, component after it) is this vehicle; another
/// system's gets a notice and nothing else, as a decodable one does.
fn addressed(f: &Frame, at: usize, out: &mut Vec<Reply>) -> bool {
    let (sys, comp) = (byte(f, at), byte(f, at + 1));
    if for_us(sys, comp) {
        return true;
    }
    say(
        out,
        Severity::Notice,
        format!("ignored message {} for system {sys}", f.msgid),
    );
    false
}

/// PARAM_SET with a param_type the vehicle does not store: the value kept is echoed (the PARAM
/// protocol's "no"), with the reason. Every marq parameter is REAL32.
pub(crate) fn param_type_refused(name: &str, param_type: u8, ctx: &mut Ctx, out: &mut Vec<Reply>) {
    let named = MavParamType::from_u8(param_type)
        .map_or_else(|| format!("{param_type} unknown"), |t| format!("{t:?}"));
    match param_value_named(ctx.params, name) {
        Some(echo) => {
            say(
                out,
                Severity::Warning,
                format!("{name} refused: param_type {named}; marq's parameters are REAL32 (9)"),
            );
            out.push(echo);
        }
        None => say(out, Severity::Warning, format!("unknown parameter {name}")),
    }
}

/// A mission message with a mission_type common.xml does not define: MISSION_ACK UNSUPPORTED
/// with that type echoed (the target at `target`, the type at `mtype`).
fn mission_type_refused(f: &Frame, target: usize, mtype: usize, out: &mut Vec<Reply>) {
    if !for_us(byte(f, target), byte(f, target + 1)) {
        return;
    }
    let t = byte(f, mtype);
    say(out, Severity::Warning, format!("mission type {t} unknown"));
    out.push(Reply::Raw(
        MISSION_ACK_DATA::ID,
        MISSION_ACK_DATA::EXTRA_CRC,
        vec![
            sender(f).0,
            sender(f).1,
            MavMissionResult::MAV_MISSION_UNSUPPORTED as u8,
            t,
        ],
    ));
}
