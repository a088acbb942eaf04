//! The mission protocol, vehicle side (mavlink.io "Mission Protocol"): upload (MISSION_COUNT →
//! MISSION_REQUEST_INT → MISSION_ITEM_INT … → MISSION_ACK), download (MISSION_REQUEST_LIST →
//! MISSION_COUNT → MISSION_REQUEST_INT → MISSION_ITEM_INT …), clear, set current, and the progress
//! messages (MISSION_CURRENT, MISSION_ITEM_REACHED). A ground station that answers with the float
//! MISSION_ITEM is asked with MISSION_REQUEST from then on (the protocol's fallback). Every item is
//! checked as it arrives (`mission::Step::parse`); the first bad one ends the upload with a
//! MISSION_ACK error and a STATUSTEXT naming item and reason, and the mission on board stays as it
//! was: a mission is accepted whole or not at all.
//!
//! Only plain missions are stored; fence and rally transfers (mission_type 1, 2, read from the
//! MAVLink 2 extension byte the dialect's structs drop) are answered as empty or unsupported.

use super::telemetry::mission_current;
use super::{for_us, param_value_named, say, setpoint, Ctx, Reply};
use crate::link::Frame;
use flight::fsm::{FlightMode, Fsm, Severity};
use flight::home::{HOME_ALT_M, HOME_LAT_DEG, HOME_LON_DEG};
use flight::mission::{Item, Step, Upload, WireItem, MAX_ITEMS};
use mavlink::dialects::common::*;
use mavlink::MessageData;

/// Re-request a missing item after this long [s wall], and give up after this many requests.
const ASK_AGAIN_S: f64 = 1.0;
const MAX_ASKS: u32 = 5;

/// The mission_type extension byte of a received frame (0, a plain mission, when absent).
fn mission_type(f: &Frame, offset: usize) -> u8 {
    f.payload.get(offset).copied().unwrap_or(0)
}

fn ack(to: (u8, u8), result: MavMissionResult, mtype: u8) -> Reply {
    if mtype == 0 {
        return Reply::Msg(MavMessage::MISSION_ACK(MISSION_ACK_DATA {
            target_system: to.0,
            target_component: to.1,
            mavtype: result,
        }));
    }
    Reply::Raw(
        MISSION_ACK_DATA::ID,
        MISSION_ACK_DATA::EXTRA_CRC,
        vec![to.0, to.1, result as u8, mtype],
    )
}

fn request(to: (u8, u8), seq: u16, float_items: bool) -> Reply {
    Reply::Msg(if float_items {
        MavMessage::MISSION_REQUEST(MISSION_REQUEST_DATA {
            seq,
            target_system: to.0,
            target_component: to.1,
        })
    } else {
        MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
            seq,
            target_system: to.0,
            target_component: to.1,
        })
    })
}

/// The item a download returns at `seq`: home at 0 (as ArduPilot stores it), else what was
/// uploaded.
fn download_item(fsm: &Fsm, seq: u16) -> Option<WireItem> {
    if seq == 0 {
        return Some(WireItem {
            frame: MavFrame::MAV_FRAME_GLOBAL,
            command: MavCmd::MAV_CMD_NAV_WAYPOINT,
            autocontinue: 1,
            params: [0.0; 4],
            x: (HOME_LAT_DEG * 1e7).round() as i32,
            y: (HOME_LON_DEG * 1e7).round() as i32,
            z: HOME_ALT_M as f32,
        });
    }
    fsm.mission.item(seq).map(|i| i.wire)
}

fn is_global(frame: MavFrame) -> bool {
    matches!(
        frame,
        MavFrame::MAV_FRAME_GLOBAL
            | MavFrame::MAV_FRAME_GLOBAL_INT
            | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT
            | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    )
}

/// An item as the protocol's two messages carry it, normalised to the INT form.
struct Incoming {
    seq: u16,
    current: u8,
    wire: WireItem,
    float: bool,
    target: (u8, u8),
}

impl Incoming {
    fn int(m: &MISSION_ITEM_INT_DATA) -> Incoming {
        Incoming {
            seq: m.seq,
            current: m.current,
            wire: WireItem {
                frame: m.frame,
                command: m.command,
                autocontinue: m.autocontinue,
                params: [m.param1, m.param2, m.param3, m.param4],
                x: m.x,
                y: m.y,
                z: m.z,
            },
            float: false,
            target: (m.target_system, m.target_component),
        }
    }

    /// The float form, degrees scaled to the INT form's integers (the protocol's fallback).
    fn float(m: &MISSION_ITEM_DATA) -> Incoming {
        let scale = if is_global(m.frame) { 1e7 } else { 1.0 };
        let int = |v: f32| {
            (v as f64 * scale)
                .round()
                .clamp(i32::MIN as f64, i32::MAX as f64) as i32
        };
        let mut i = Incoming::int(&MISSION_ITEM_INT_DATA {
            param1: m.param1,
            param2: m.param2,
            param3: m.param3,
            param4: m.param4,
            x: int(m.x),
            y: int(m.y),
            z: m.z,
            seq: m.seq,
            command: m.command,
            target_system: m.target_system,
            target_component: m.target_component,
            frame: m.frame,
            current: m.current,
            autocontinue: m.autocontinue,
        });
        i.float = true;
        i
    }
}

/// The mission messages; true when `msg` was one of them.
pub fn handle(f: &Frame, msg: &MavMessage, ctx: &mut Ctx, out: &mut Vec<Reply>) -> bool {
    let from = (f.header.system_id as u8, f.header.component_id);
    match msg {
        MavMessage::MISSION_COUNT(c) if for_us(c.target_system, c.target_component) => {
            start_upload(from, c.count, mission_type(f, 4), ctx, out)
        }
        MavMessage::MISSION_ITEM_INT(m) => {
            item(from, Incoming::int(m), mission_type(f, 37), ctx, out)
        }
        MavMessage::MISSION_ITEM(m) => {
            item(from, Incoming::float(m), mission_type(f, 37), ctx, out)
        }
        MavMessage::MISSION_REQUEST_LIST(r) if for_us(r.target_system, r.target_component) => {
            let mtype = mission_type(f, 2);
            let count = if mtype == 0 {
                ctx.fsm.mission.len().max(1) as u16
            } else {
                0
            };
            let mut p = vec![0u8; 5];
            p[..2].copy_from_slice(&count.to_le_bytes());
            (p[2], p[3], p[4]) = (from.0, from.1, mtype);
            out.push(Reply::Raw(
                MISSION_COUNT_DATA::ID,
                MISSION_COUNT_DATA::EXTRA_CRC,
                p,
            ));
        }
        MavMessage::MISSION_REQUEST_INT(r) if for_us(r.target_system, r.target_component) => {
            send_item(from, r.seq, false, mission_type(f, 4), ctx, out)
        }
        MavMessage::MISSION_REQUEST(r) if for_us(r.target_system, r.target_component) => {
            send_item(from, r.seq, true, mission_type(f, 4), ctx, out)
        }
        MavMessage::MISSION_CLEAR_ALL(r) if for_us(r.target_system, r.target_component) => {
            let mtype = mission_type(f, 2);
            if mtype == 0 || mtype == 255 {
                if auto_flying(ctx.fsm) {
                    say(
                        out,
                        Severity::Warning,
                        "mission clear refused: AUTO is flying it",
                    );
                    out.push(ack(from, MavMissionResult::MAV_MISSION_DENIED, mtype));
                    return true;
                }
                ctx.fsm.mission.clear();
                say(out, Severity::Info, "mission cleared");
            }
            out.push(ack(from, MavMissionResult::MAV_MISSION_ACCEPTED, mtype));
        }
        MavMessage::MISSION_SET_CURRENT(r) if for_us(r.target_system, r.target_component) => {
            let pos = ctx.pos();
            match ctx.fsm.set_mission_current(r.seq, &pos) {
                Ok(()) => {}
                Err(e) => say(out, Severity::Warning, format!("set current refused: {e}")),
            }
            out.push(current_of(ctx.fsm));
            ctx.fsm.mission.current_changed = false;
        }
        MavMessage::MISSION_COUNT(_)
        | MavMessage::MISSION_REQUEST_LIST(_)
        | MavMessage::MISSION_REQUEST_INT(_)
        | MavMessage::MISSION_REQUEST(_)
        | MavMessage::MISSION_CLEAR_ALL(_)
        | MavMessage::MISSION_SET_CURRENT(_)
        | MavMessage::MISSION_ACK(_) => {}
        _ => return false,
    }
    true
}

fn auto_flying(fsm: &Fsm) -> bool {
    fsm.mode == FlightMode::Auto && fsm.flying()
}

fn current_of(fsm: &Fsm) -> Reply {
    let m = &fsm.mission;
    mission_current(
        m.current,
        m.len().saturating_sub(1) as u16,
        m.state(fsm.mode == FlightMode::Auto) as u8,
    )
}

fn start_upload(from: (u8, u8), count: u16, mtype: u8, ctx: &mut Ctx, out: &mut Vec<Reply>) {
    use MavMissionResult::*;
    if mtype != 0 {
        say(
            out,
            Severity::Notice,
            format!("mission type {mtype} (fence/rally) not stored"),
        );
        out.push(ack(from, MAV_MISSION_UNSUPPORTED, mtype));
        return;
    }
    if auto_flying(ctx.fsm) {
        say(
            out,
            Severity::Warning,
            "mission upload refused: AUTO is flying it (change mode first)",
        );
        out.push(ack(from, MAV_MISSION_DENIED, 0));
        return;
    }
    if count as usize > MAX_ITEMS {
        say(
            out,
            Severity::Warning,
            format!("mission refused: {count} items, at most {MAX_ITEMS}"),
        );
        out.push(ack(from, MAV_MISSION_NO_SPACE, 0));
        return;
    }
    if count == 0 {
        ctx.fsm.mission.clear();
        out.push(ack(from, MAV_MISSION_ACCEPTED, 0));
        return;
    }
    ctx.fsm.mission.upload = Some(Upload {
        count,
        items: Vec::with_capacity(count as usize),
        partner: from,
        float_items: false,
        asked_at: ctx.now,
        asks: 1,
    });
    out.push(request(from, 0, false));
}

fn item(from: (u8, u8), m: Incoming, mtype: u8, ctx: &mut Ctx, out: &mut Vec<Reply>) {
    if !for_us(m.target.0, m.target.1) || mtype != 0 {
        return;
    }
    let Some(up) = ctx.fsm.mission.upload.as_mut() else {
        if m.current == 2 {
            setpoint::guided_item(&m.wire, ctx, out, |r| ack(from, r, 0));
        } else {
            say(
                out,
                Severity::Notice,
                format!("mission item {} ignored: no upload under way", m.seq),
            );
        }
        return;
    };
    if from != up.partner {
        say(
            out,
            Severity::Notice,
            "mission upload refused: another is under way",
        );
        out.push(ack(from, MavMissionResult::MAV_MISSION_DENIED, 0));
        return;
    }
    up.float_items |= m.float;
    let next = up.items.len() as u16;
    if m.seq != next {
        // A repeat or a skip: ask again for the one we need.
        out.push(request(from, next, up.float_items));
        return;
    }
    match Step::parse(m.seq, &m.wire, ctx.params) {
        Err(refusal) => {
            ctx.fsm.mission.upload = None;
            say(out, Severity::Warning, refusal.text);
            out.push(ack(from, refusal.result, 0));
        }
        Ok(step) => {
            up.items.push(Item { wire: m.wire, step });
            if up.items.len() == up.count as usize {
                let items = std::mem::take(&mut up.items);
                let n = items.len();
                ctx.fsm.mission.replace(items);
                say(
                    out,
                    Severity::Info,
                    format!("mission accepted: {} items after home", n - 1),
                );
                out.push(ack(from, MavMissionResult::MAV_MISSION_ACCEPTED, 0));
            } else {
                up.asked_at = ctx.now;
                up.asks = 1;
                out.push(request(from, next + 1, up.float_items));
            }
        }
    }
}

/// A mission item the dialect cannot decode (a command, frame or mission_type common.xml does not
/// define): in an upload, the upload ends refused with the field named; a guided waypoint
/// (current = 2) is refused with its MISSION_ACK; any other gets the notice a stray item gets.
pub fn undecodable_item(f: &Frame, ctx: &mut Ctx, out: &mut Vec<Reply>) {
    use super::undecodable::{byte, u16_at, unknown_command, unknown_frame};
    use MavMissionResult::*;
    if !for_us(byte(f, 32), byte(f, 33)) {
        return;
    }
    let from = (f.header.system_id as u8, f.header.component_id);
    let (seq, cmd, frame, mtype) = (u16_at(f, 28), u16_at(f, 30), byte(f, 34), byte(f, 37));
    let (result, why) = if mtype > 2 && mtype != 255 {
        (
            MAV_MISSION_UNSUPPORTED,
            format!("mission type {mtype} unknown"),
        )
    } else if unknown_frame(frame) {
        (
            MAV_MISSION_UNSUPPORTED_FRAME,
            format!("frame {frame} unknown"),
        )
    } else if unknown_command(cmd) {
        (MAV_MISSION_UNSUPPORTED, format!("command {cmd} unknown"))
    } else {
        (MAV_MISSION_ERROR, "a field out of range".to_string())
    };
    match &ctx.fsm.mission.upload {
        Some(up) if up.partner == from => {
            ctx.fsm.mission.upload = None;
            say(
                out,
                Severity::Warning,
                format!("mission refused: item {seq} {why}"),
            );
        }
        Some(_) => {
            say(
                out,
                Severity::Notice,
                "mission upload refused: another is under way",
            );
            out.push(ack(from, MAV_MISSION_DENIED, mtype));
            return;
        }
        None if byte(f, 35) == 2 => say(
            out,
            Severity::Warning,
            format!("guided goal refused: {why}"),
        ),
        None => {
            say(
                out,
                Severity::Notice,
                format!("mission item {seq} ignored: no upload under way ({why})"),
            );
            return;
        }
    }
    out.push(ack(from, result, mtype));
}

fn send_item(to: (u8, u8), seq: u16, float: bool, mtype: u8, ctx: &mut Ctx, out: &mut Vec<Reply>) {
    if mtype != 0 {
        out.push(ack(
            to,
            MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
            mtype,
        ));
        return;
    }
    let Some(w) =
        download_item(ctx.fsm, seq).filter(|_| (seq as usize) < ctx.fsm.mission.len().max(1))
    else {
        say(
            out,
            Severity::Warning,
            format!("mission item {seq} does not exist"),
        );
        out.push(ack(to, MavMissionResult::MAV_MISSION_INVALID_SEQUENCE, 0));
        return;
    };
    let current = u8::from(seq == ctx.fsm.mission.current);
    let [param1, param2, param3, param4] = w.params;
    out.push(Reply::Msg(if float {
        let scale = if is_global(w.frame) { 1e-7 } else { 1.0 };
        MavMessage::MISSION_ITEM(MISSION_ITEM_DATA {
            param1,
            param2,
            param3,
            param4,
            x: (w.x as f64 * scale) as f32,
            y: (w.y as f64 * scale) as f32,
            z: w.z,
            seq,
            command: w.command,
            target_system: to.0,
            target_component: to.1,
            frame: w.frame,
            current,
            autocontinue: w.autocontinue,
        })
    } else {
        MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
            param1,
            param2,
            param3,
            param4,
            x: w.x,
            y: w.y,
            z: w.z,
            seq,
            command: w.command,
            target_system: to.0,
            target_component: to.1,
            frame: w.frame,
            current,
            autocontinue: w.autocontinue,
        })
    }));
}

/// What the mission has to tell ground stations since the last call (items reached, a new current
/// item, parameters its DO items changed), and the upload's re-requests and timeout. `now` is wall
/// time [s].
pub fn mission_events(fsm: &mut Fsm, params: &flight::params::Params, now: f64) -> Vec<Reply> {
    let mut out = Vec::new();
    for seq in std::mem::take(&mut fsm.mission.reached) {
        out.push(Reply::Msg(MavMessage::MISSION_ITEM_REACHED(
            MISSION_ITEM_REACHED_DATA { seq },
        )));
    }
    if std::mem::take(&mut fsm.mission.current_changed) {
        out.push(current_of(fsm));
    }
    for name in std::mem::take(&mut fsm.mission.params_changed) {
        out.extend(param_value_named(params, name));
    }
    if let Some(up) = &mut fsm.mission.upload {
        if now - up.asked_at >= ASK_AGAIN_S {
            let next = up.items.len() as u16;
            if up.asks >= MAX_ASKS {
                let partner = up.partner;
                fsm.mission.upload = None;
                say(
                    &mut out,
                    Severity::Warning,
                    format!("mission upload timed out at item {next}"),
                );
                out.push(ack(
                    partner,
                    MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
                    0,
                ));
            } else {
                up.asks += 1;
                up.asked_at = now;
                out.push(request(up.partner, next, up.float_items));
            }
        }
    }
    out
}
