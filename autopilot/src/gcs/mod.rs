//! The ground-control MAVLink endpoint. `handle` turns one received frame into state changes and
//! replies: commands (`command`), parameters (here), goals from setpoints (`setpoint`), the mission
//! protocol (`mission`), MAVLink FTP's refusal (`ftp`). `telemetry` builds what is streamed; `link` is the socket. Everything but
//! `link` is pure.
//!
//! Conventions (docs/sources.md, "MAVLink": ground-control conventions): system 1 / component 1, MAVLink 2 out, MAVLink 1 in
//! accepted unless signing is on; `target_component` 0 accepted; COMMAND_ACK for every command
//! addressed to us, addressed to its sender (UNSUPPORTED for the unknown, even ids the dialect
//! cannot name); a message whose fields the dialect cannot decode is answered from its raw bytes
//! (`undecodable`); commands for another system are not ours to answer, so they get a STATUSTEXT
//! and change nothing. Any message from a ground station counts as a sign of life for the
//! GCS-loss failsafe, not only heartbeats.

// SET_MODE, REQUEST_DATA_STREAM, MISSION_ITEM/MISSION_REQUEST and the old capability/home requests
// are superseded in common.xml but QGroundControl, MAVProxy and pymavlink still send them.
#![allow(deprecated)]
// Each message arm checks its own target inside the arm: a guard would read as "another message".
#![allow(clippy::collapsible_match)]

mod command;
mod ftp;
mod link;
pub mod mission;
mod setpoint;
mod telemetry;
mod undecodable;

pub use flight::home::{local_to_global, HOME_ALT_M, HOME_LAT_DEG, HOME_LON_DEG};
pub use link::{resolve_endpoints, Endpoint, GcsLink};
pub use mission::mission_events;
pub use setpoint::{POSITION_ONLY_MASK, POSITION_YAW_MASK};
pub use telemetry::{
    autopilot_version, build, heartbeat, statustext, statustext_payloads, telemetry, Rates,
    Snapshot, DEFAULT_RATES,
};

use crate::hilmsg::{AUTOPILOT_COMPID, AUTOPILOT_SYSID};
use crate::link::Frame;
use flight::fsm::{Fsm, Severity};
use flight::params::Params;
use mavlink::dialects::common::*;

/// A reply to send (a handful per frame, so the size of a whole message inline does not matter).
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
pub enum Reply {
    Msg(MavMessage),
    /// COMMAND_ACK with its extension fields, which the dialect's struct drops: the command id
    /// (raw, so an id the dialect cannot name is answered too), the result, and the sender it is
    /// addressed to (target_system, target_component).
    Ack {
        command: u16,
        result: MavResult,
        to: (u8, u8),
    },
    /// A message the dialect's structs cannot express (extension fields): id, CRC extra, payload.
    Raw(u32, u8, Vec<u8>),
    /// A STATUSTEXT of any length: the link splits it into chunks when it exceeds 50 bytes.
    Text(Severity, String),
}

pub(crate) fn say(out: &mut Vec<Reply>, severity: Severity, text: impl Into<String>) {
    out.push(Reply::Text(severity, text.into()));
}

/// The state a received frame may read or change.
pub struct Ctx<'a> {
    pub fsm: &'a mut Fsm,
    pub params: &'a mut Params,
    pub rates: &'a mut Rates,
    pub snapshot: &'a Snapshot,
    /// Wall-clock time [s] (for the GCS heartbeat failsafe and mission transfer timeouts).
    pub now: f64,
}

impl Ctx<'_> {
    fn pos(&self) -> nalgebra::Vector3<f64> {
        self.snapshot.est.map(|e| e.pos).unwrap_or_default()
    }
}

pub(crate) fn for_us(sys: u8, comp: u8) -> bool {
    (sys == 0 || sys == AUTOPILOT_SYSID) && (comp == 0 || comp == AUTOPILOT_COMPID)
}

/// Who sent a frame (system, component): where an answer is addressed.
pub(crate) fn sender(f: &Frame) -> (u8, u8) {
    (f.header.system_id as u8, f.header.component_id)
}

/// A sender that is not the vehicle itself: a ground station, a companion computer, a script.
fn from_a_gcs(f: &Frame) -> bool {
    !(f.header.system_id == AUTOPILOT_SYSID as u32 && f.header.component_id == AUTOPILOT_COMPID)
}

fn param_value(params: &Params, i: usize) -> Option<Reply> {
    let (i, p) = params.by_index(i)?;
    Some(Reply::Msg(MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
        param_value: p.value,
        param_count: params.len() as u16,
        param_index: i as u16,
        param_id: p.name.into(),
        param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
    })))
}

/// PARAM_VALUE for a parameter by name (announcing a change made on board).
pub fn param_value_named(params: &Params, name: &str) -> Option<Reply> {
    params
        .by_name(name)
        .and_then(|(i, _)| param_value(params, i))
}

fn param_name(id: &mavlink::types::CharArray<16>) -> String {
    let bytes: &[u8] = &id[..];
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

/// Handle one received frame; replies are appended to `out` (notices the FSM raised are the
/// caller's to send).
pub fn handle(f: &Frame, ctx: &mut Ctx, out: &mut Vec<Reply>) {
    let Some(msg) = &f.message else {
        undecodable::answer(f, ctx, out);
        return;
    };
    let heartbeat = matches!(msg, MavMessage::HEARTBEAT(_));
    if heartbeat {
        if let MavMessage::HEARTBEAT(h) = msg {
            if h.mavtype == MavType::MAV_TYPE_GCS {
                ctx.fsm.gcs_heartbeat(ctx.now);
            }
        }
        return;
    }
    // Whatever a GCS sends us proves its link is up: a station that connects after another left
    // gets a fresh failsafe clock with its first command, before its first heartbeat is due.
    if from_a_gcs(f) && addressed_to_us(msg) {
        ctx.fsm.gcs_heartbeat(ctx.now);
    }
    if mission::handle(f, msg, ctx, out) || setpoint::handle(msg, ctx, out) {
        return;
    }
    match msg {
        MavMessage::COMMAND_LONG(c) => {
            let p = [
                c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
            ];
            let cmd = command::Cmd::long(c.command, p, sender(f));
            command::addressed(c.target_system, c.target_component, &cmd, ctx, out);
        }
        MavMessage::COMMAND_INT(c) => {
            let cmd = command::Cmd::int(c, sender(f));
            command::addressed(c.target_system, c.target_component, &cmd, ctx, out);
        }
        MavMessage::SET_MODE(m) => {
            if m.target_system == AUTOPILOT_SYSID {
                let pos = ctx.pos();
                ctx.fsm.set_mode(m.custom_mode, &pos);
            }
        }
        MavMessage::PARAM_REQUEST_LIST(r) => {
            if for_us(r.target_system, r.target_component) {
                out.extend((0..ctx.params.len()).filter_map(|i| param_value(ctx.params, i)));
            }
        }
        MavMessage::PARAM_REQUEST_READ(r) => {
            if !for_us(r.target_system, r.target_component) {
                return;
            }
            let name = param_name(&r.param_id);
            let found = if r.param_index >= 0 {
                ctx.params.by_index(r.param_index as usize).map(|x| x.0)
            } else {
                ctx.params.by_name(&name).map(|x| x.0)
            };
            match found.and_then(|i| param_value(ctx.params, i)) {
                Some(v) => out.push(v),
                None => say(out, Severity::Warning, format!("unknown parameter {name}")),
            }
        }
        MavMessage::PARAM_SET(s) => {
            if !for_us(s.target_system, s.target_component) {
                return;
            }
            let name = param_name(&s.param_id);
            if s.param_type != MavParamType::MAV_PARAM_TYPE_REAL32 {
                undecodable::param_type_refused(&name, s.param_type as u8, ctx, out);
                return;
            }
            match ctx.params.set_saved(&name, s.param_value) {
                Ok((i, _)) => out.extend(param_value(ctx.params, i)),
                Err(e) => {
                    say(out, Severity::Warning, e.to_string());
                    // The echo of the unchanged value is how the PARAM protocol says "no".
                    out.extend(param_value_named(ctx.params, &name));
                }
            }
        }
        MavMessage::FILE_TRANSFER_PROTOCOL(m) => ftp::answer(m, sender(f), out),
        MavMessage::REQUEST_DATA_STREAM(r) => {
            if for_us(r.target_system, r.target_component) {
                ctx.rates
                    .set_stream(r.req_stream_id as u8, r.req_message_rate, r.start_stop != 0);
            }
        }
        _ => {}
    }
}

/// Messages that carry a target and are addressed to this vehicle (or to everyone).
fn addressed_to_us(msg: &MavMessage) -> bool {
    let target = match msg {
        MavMessage::COMMAND_LONG(c) => (c.target_system, c.target_component),
        MavMessage::COMMAND_INT(c) => (c.target_system, c.target_component),
        MavMessage::SET_MODE(m) => (m.target_system, 0),
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(t) => (t.target_system, t.target_component),
        MavMessage::SET_POSITION_TARGET_GLOBAL_INT(t) => (t.target_system, t.target_component),
        MavMessage::PARAM_SET(t) => (t.target_system, t.target_component),
        MavMessage::MISSION_COUNT(t) => (t.target_system, t.target_component),
        MavMessage::MISSION_ITEM_INT(t) => (t.target_system, t.target_component),
        MavMessage::MISSION_SET_CURRENT(t) => (t.target_system, t.target_component),
        _ => return false,
    };
    for_us(target.0, target.1)
}

/// The COMMAND_ACK payload with its extensions: command, result, progress 0, result_param2 0,
/// and the sender it answers (target_system, target_component).
pub(crate) fn ack_payload(command: u16, result: MavResult, to: (u8, u8)) -> [u8; 10] {
    let mut p = [0u8; 10];
    p[..2].copy_from_slice(&command.to_le_bytes());
    p[2] = result as u8;
    (p[8], p[9]) = to;
    p
}

#[cfg(test)]
mod tests;
