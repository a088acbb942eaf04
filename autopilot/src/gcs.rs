//! The ground-control MAVLink endpoint: the socket (`GcsLink`: sends to the configured endpoints and
//! answers whoever talks to it, logs every frame both ways to the tlog), the telemetry scheduler
//! (`Rates`, wall-clock rates settable by SET_MESSAGE_INTERVAL and REQUEST_DATA_STREAM), the
//! telemetry messages built from a `Snapshot`, and `handle`, which turns one received frame into
//! state changes and replies. Everything but `GcsLink` is pure.
//!
//! Conventions (reference/mavlink.md §3): system 1 / component 1, MAVLink 2 out, MAVLink 1 in
//! accepted unless signing is on; `target_component` 0 accepted; COMMAND_ACK for every command
//! addressed to us (UNSUPPORTED for the unknown, even ids the dialect cannot name); commands for
//! another system are not ours to answer, so they get a STATUSTEXT and change nothing.

// SET_MODE, REQUEST_DATA_STREAM and the old capability/home requests are superseded in common.xml
// but QGroundControl, MAVProxy and pymavlink still send them.
#![allow(deprecated)]
// Each message arm checks its own target inside the arm: a guard would read as "another message".
#![allow(clippy::collapsible_match)]

use crate::flight::{FlightMode, Fsm, Notice, Severity, Verdict};
use crate::frames;
use crate::hilmsg::{AUTOPILOT_COMPID, AUTOPILOT_SYSID};
use crate::link::{Counters, Decoder, Encoder, Frame, MAX_DATAGRAM};
use crate::params::Params;
use crate::plant::Estimate;
use crate::tlog::TlogWriter;
use mavlink::dialects::common::*;
use mavlink::MessageData;
use nalgebra::Vector3;
use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

/// Fixed home: where the local frame's origin sits on the globe (PX4 SITL's default field).
pub const HOME_LAT_DEG: f64 = 47.397_742;
pub const HOME_LON_DEG: f64 = 8.545_594;
pub const HOME_ALT_M: f64 = 488.0;
const EARTH_RADIUS_M: f64 = 6_378_137.0;

/// Position type mask "position only" (yaw and yaw rate ignored) = 3576.
pub const POSITION_ONLY_MASK: u16 = 3576;

/// Telemetry messages we stream, with default rates [Hz] (PX4's "normal" link, a little faster for
/// position so a map moves smoothly).
pub const DEFAULT_RATES: [(u32, f64); 8] = [
    (HEARTBEAT_DATA::ID, 1.0),
    (SYS_STATUS_DATA::ID, 1.0),
    (ATTITUDE_DATA::ID, 10.0),
    (LOCAL_POSITION_NED_DATA::ID, 10.0),
    (POSITION_TARGET_LOCAL_NED_DATA::ID, 2.0),
    (EXTENDED_SYS_STATE_DATA::ID, 1.0),
    (GLOBAL_POSITION_INT_DATA::ID, 5.0),
    (HOME_POSITION_DATA::ID, 0.5),
];

/// Per-message intervals on the wall clock.
#[derive(Clone, Debug, PartialEq)]
pub struct Rates {
    /// (message id, interval [s] or None = off, next due [s]).
    entries: Vec<(u32, Option<f64>, f64)>,
}

impl Default for Rates {
    fn default() -> Self {
        Rates {
            entries: DEFAULT_RATES
                .iter()
                .map(|&(id, hz)| (id, Some(1.0 / hz), 0.0))
                .collect(),
        }
    }
}

impl Rates {
    pub fn streams(&self, id: u32) -> bool {
        self.entries.iter().any(|e| e.0 == id)
    }

    /// Interval of a stream [s] (None = off).
    pub fn interval(&self, id: u32) -> Option<f64> {
        self.entries.iter().find(|e| e.0 == id).and_then(|e| e.1)
    }

    /// MAV_CMD_SET_MESSAGE_INTERVAL: interval µs, −1 off, 0 default. Err for a message we do not
    /// stream or a nonsensical interval.
    pub fn set_interval_us(&mut self, id: u32, us: f32) -> Result<(), String> {
        let default = DEFAULT_RATES.iter().find(|d| d.0 == id).map(|d| 1.0 / d.1);
        let Some(default) = default else {
            return Err(format!("message {id} is not streamed"));
        };
        let interval = if !us.is_finite() {
            return Err("interval is not a number".into());
        } else if us == -1.0 {
            None
        } else if us == 0.0 {
            Some(default)
        } else if us > 0.0 {
            // Faster than 100 Hz is refused: it would starve the link at high sim speeds.
            Some((us as f64 * 1e-6).max(0.01))
        } else {
            return Err(format!("interval {us} µs is negative"));
        };
        for e in &mut self.entries {
            if e.0 == id {
                e.1 = interval;
                e.2 = 0.0;
            }
        }
        Ok(())
    }

    /// REQUEST_DATA_STREAM: ArduPilot's stream groups mapped onto our messages.
    pub fn set_stream(&mut self, stream: u8, hz: u16, start: bool) {
        let ids: &[u32] = match stream {
            0 => &[
                SYS_STATUS_DATA::ID,
                EXTENDED_SYS_STATE_DATA::ID,
                POSITION_TARGET_LOCAL_NED_DATA::ID,
                LOCAL_POSITION_NED_DATA::ID,
                GLOBAL_POSITION_INT_DATA::ID,
                ATTITUDE_DATA::ID,
            ],
            2 => &[
                SYS_STATUS_DATA::ID,
                EXTENDED_SYS_STATE_DATA::ID,
                POSITION_TARGET_LOCAL_NED_DATA::ID,
            ],
            6 => &[LOCAL_POSITION_NED_DATA::ID, GLOBAL_POSITION_INT_DATA::ID],
            10 => &[ATTITUDE_DATA::ID],
            _ => &[],
        };
        for e in &mut self.entries {
            if ids.contains(&e.0) {
                e.1 = (start && hz > 0).then(|| 1.0 / (hz.min(100) as f64));
                e.2 = 0.0;
            }
        }
    }

    /// Messages due at `now` [s]; each is rescheduled one interval on.
    pub fn due(&mut self, now: f64) -> Vec<u32> {
        let mut out = Vec::new();
        for e in &mut self.entries {
            if let Some(iv) = e.1 {
                if now >= e.2 {
                    out.push(e.0);
                    // Skip missed slots rather than bursting to catch up.
                    e.2 = if now - e.2 > iv { now + iv } else { e.2 + iv };
                }
            }
        }
        out
    }
}

/// Everything telemetry reports, taken once per send.
#[derive(Clone, Debug, Default)]
pub struct Snapshot {
    pub boot_ms: u32,
    pub est: Option<Estimate>,
    pub armed: bool,
    pub custom_mode: u32,
    pub critical: bool,
    pub landed: bool,
    pub landing: bool,
    /// Where the vehicle is being taken (ENU).
    pub target: Option<Vector3<f64>>,
    pub gcs: Counters,
    pub hil: Counters,
    pub sim_ok: bool,
    pub booting: bool,
}

impl Snapshot {
    pub fn from_fsm(fsm: &Fsm, est: Option<Estimate>, boot_ms: u32) -> Snapshot {
        Snapshot {
            boot_ms,
            est,
            armed: fsm.armed,
            custom_mode: fsm.mode.custom_mode(),
            critical: fsm.critical(),
            landed: fsm.landed,
            landing: fsm.mode == FlightMode::Land && fsm.armed,
            target: match fsm.activity() {
                crate::flight::Activity::Guided(g) => Some(g),
                crate::flight::Activity::Hold(h) => Some(h),
                _ => None,
            },
            sim_ok: fsm.sim_ok,
            booting: !fsm.sim_seen,
            ..Default::default()
        }
    }
}

fn u16_sat(x: u64) -> u16 {
    x.min(u16::MAX as u64) as u16
}

/// Local ENU metres → (lat, lon) degrees around the fixed home.
pub fn local_to_global(p: &Vector3<f64>) -> (f64, f64) {
    let lat = HOME_LAT_DEG + (p.y / EARTH_RADIUS_M).to_degrees();
    let lon =
        HOME_LON_DEG + (p.x / (EARTH_RADIUS_M * HOME_LAT_DEG.to_radians().cos())).to_degrees();
    (lat, lon)
}

/// The heartbeat for a snapshot.
pub fn heartbeat(s: &Snapshot) -> MavMessage {
    let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
    if s.armed {
        base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    if s.custom_mode == FlightMode::Guided.custom_mode() {
        base |= MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
    }
    let status = if s.booting {
        MavState::MAV_STATE_BOOT
    } else if s.critical {
        MavState::MAV_STATE_CRITICAL
    } else if s.armed {
        MavState::MAV_STATE_ACTIVE
    } else {
        MavState::MAV_STATE_STANDBY
    };
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: s.custom_mode,
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_GENERIC,
        base_mode: base,
        system_status: status,
        mavlink_version: 3,
    })
}

/// One telemetry message by id, if we can say anything (position messages need an estimate).
pub fn build(id: u32, s: &Snapshot) -> Option<MavMessage> {
    let est = s.est;
    let ned = |v: &Vector3<f64>| frames::enu_to_ned(v);
    Some(match id {
        HEARTBEAT_DATA::ID => heartbeat(s),
        SYS_STATUS_DATA::ID => {
            let sensors = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO
                | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_ACCEL
                | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_EXTERNAL_GROUND_TRUTH
                | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS;
            let health = if s.sim_ok {
                sensors
            } else {
                MavSysStatusSensor::empty()
            };
            let total = s.gcs.accepted + s.gcs.dropped();
            MavMessage::SYS_STATUS(SYS_STATUS_DATA {
                onboard_control_sensors_present: sensors,
                onboard_control_sensors_enabled: sensors,
                onboard_control_sensors_health: health,
                load: 0,
                voltage_battery: u16::MAX,
                current_battery: -1,
                drop_rate_comm: u16_sat((s.gcs.dropped() * 10_000).checked_div(total).unwrap_or(0)),
                // errors_comm: GCS datagrams dropped; count1: HIL datagrams dropped;
                // count2: MAVLink 1 dropped; count3: unsigned/badly signed; count4: bad CRC.
                errors_comm: u16_sat(s.gcs.dropped()),
                errors_count1: u16_sat(s.hil.dropped()),
                errors_count2: u16_sat(s.gcs.mavlink1),
                errors_count3: u16_sat(s.gcs.unsigned),
                errors_count4: u16_sat(s.gcs.bad_crc),
                battery_remaining: -1,
            })
        }
        ATTITUDE_DATA::ID => {
            let e = est?;
            let q = frames::att_enu_to_ned(&e.att);
            let (r, p, y) = q.euler_angles();
            let w = frames::flu_to_frd(&e.body_rates);
            MavMessage::ATTITUDE(ATTITUDE_DATA {
                time_boot_ms: s.boot_ms,
                roll: r as f32,
                pitch: p as f32,
                yaw: y as f32,
                rollspeed: w.x as f32,
                pitchspeed: w.y as f32,
                yawspeed: w.z as f32,
            })
        }
        LOCAL_POSITION_NED_DATA::ID => {
            let e = est?;
            let (p, v) = (ned(&e.pos), ned(&e.vel));
            MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms: s.boot_ms,
                x: p.x as f32,
                y: p.y as f32,
                z: p.z as f32,
                vx: v.x as f32,
                vy: v.y as f32,
                vz: v.z as f32,
            })
        }
        POSITION_TARGET_LOCAL_NED_DATA::ID => {
            let t = ned(&s.target?);
            MavMessage::POSITION_TARGET_LOCAL_NED(POSITION_TARGET_LOCAL_NED_DATA {
                time_boot_ms: s.boot_ms,
                x: t.x as f32,
                y: t.y as f32,
                z: t.z as f32,
                vx: 0.0,
                vy: 0.0,
                vz: 0.0,
                afx: 0.0,
                afy: 0.0,
                afz: 0.0,
                yaw: 0.0,
                yaw_rate: 0.0,
                type_mask: PositionTargetTypemask::from_bits_truncate(POSITION_ONLY_MASK),
                coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
            })
        }
        EXTENDED_SYS_STATE_DATA::ID => MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
            vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
            landed_state: if s.landed {
                MavLandedState::MAV_LANDED_STATE_ON_GROUND
            } else if s.landing {
                MavLandedState::MAV_LANDED_STATE_LANDING
            } else {
                MavLandedState::MAV_LANDED_STATE_IN_AIR
            },
        }),
        GLOBAL_POSITION_INT_DATA::ID => {
            let e = est?;
            let (lat, lon) = local_to_global(&e.pos);
            let v = ned(&e.vel);
            let yaw = frames::yaw_enu_to_ned(e.rpy().z)
                .to_degrees()
                .rem_euclid(360.0);
            MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                time_boot_ms: s.boot_ms,
                lat: (lat * 1e7).round() as i32,
                lon: (lon * 1e7).round() as i32,
                alt: ((HOME_ALT_M + e.pos.z) * 1000.0).round() as i32,
                relative_alt: (e.pos.z * 1000.0).round() as i32,
                vx: (v.x * 100.0).round() as i16,
                vy: (v.y * 100.0).round() as i16,
                vz: (v.z * 100.0).round() as i16,
                hdg: ((yaw * 100.0).round() as u16) % 36_000,
            })
        }
        HOME_POSITION_DATA::ID => MavMessage::HOME_POSITION(HOME_POSITION_DATA {
            latitude: (HOME_LAT_DEG * 1e7).round() as i32,
            longitude: (HOME_LON_DEG * 1e7).round() as i32,
            altitude: (HOME_ALT_M * 1000.0) as i32,
            x: 0.0,
            y: 0.0,
            z: 0.0,
            q: [1.0, 0.0, 0.0, 0.0],
            approach_x: 0.0,
            approach_y: 0.0,
            approach_z: 0.0,
        }),
        AUTOPILOT_VERSION_DATA::ID => MavMessage::AUTOPILOT_VERSION(autopilot_version()),
        _ => return None,
    })
}

fn autopilot_version() -> AUTOPILOT_VERSION_DATA {
    let v = |s: &str| s.parse::<u32>().unwrap_or(0);
    let version = (v(env!("CARGO_PKG_VERSION_MAJOR")) << 24)
        | (v(env!("CARGO_PKG_VERSION_MINOR")) << 16)
        | (v(env!("CARGO_PKG_VERSION_PATCH")) << 8)
        | 255;
    AUTOPILOT_VERSION_DATA {
        capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
        uid: 1,
        flight_sw_version: version,
        middleware_sw_version: 0,
        os_sw_version: 0,
        board_version: 0,
        vendor_id: 0,
        product_id: 0,
        flight_custom_version: [0; 8],
        middleware_custom_version: [0; 8],
        os_custom_version: [0; 8],
    }
}

/// STATUSTEXT (text cut to the 50 characters the message holds).
pub fn statustext(severity: Severity, text: &str) -> MavMessage {
    let sev = match severity {
        Severity::Critical => MavSeverity::MAV_SEVERITY_CRITICAL,
        Severity::Error => MavSeverity::MAV_SEVERITY_ERROR,
        Severity::Warning => MavSeverity::MAV_SEVERITY_WARNING,
        Severity::Notice => MavSeverity::MAV_SEVERITY_NOTICE,
        Severity::Info => MavSeverity::MAV_SEVERITY_INFO,
    };
    let mut cut = String::new();
    for c in text.chars() {
        if cut.len() + c.len_utf8() > 50 {
            break;
        }
        cut.push(c);
    }
    MavMessage::STATUSTEXT(STATUSTEXT_DATA {
        severity: sev,
        text: cut.as_str().into(),
    })
}

/// A reply to send (a handful per frame, so the size of a whole message inline does not matter).
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq)]
pub enum Reply {
    Msg(MavMessage),
    /// COMMAND_ACK for a command id the dialect cannot name (raw u16 id, MAV_RESULT).
    RawAck(u16, u8),
}

fn ack(cmd: MavCmd, result: MavResult) -> Reply {
    Reply::Msg(MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
        command: cmd,
        result,
    }))
}

fn verdict_result(v: Verdict) -> MavResult {
    match v {
        Verdict::Accepted => MavResult::MAV_RESULT_ACCEPTED,
        Verdict::TemporarilyRejected => MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        Verdict::Denied => MavResult::MAV_RESULT_DENIED,
        Verdict::Failed => MavResult::MAV_RESULT_FAILED,
    }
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

fn param_name(id: &mavlink::types::CharArray<16>) -> String {
    let bytes: &[u8] = &id[..];
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

/// The state a received frame may read or change.
pub struct Ctx<'a> {
    pub fsm: &'a mut Fsm,
    pub params: &'a mut Params,
    pub rates: &'a mut Rates,
    pub snapshot: &'a Snapshot,
    /// Wall-clock time [s] (for the GCS heartbeat failsafe).
    pub now: f64,
}

/// A COMMAND_LONG or COMMAND_INT: run it if it is addressed to us, else say why it was ignored.
fn addressed_command(
    sys: u8,
    comp: u8,
    cmd: MavCmd,
    p: &[f32; 7],
    ctx: &mut Ctx,
    out: &mut Vec<Reply>,
) {
    if for_us(sys, comp) {
        command(cmd, p, ctx, out);
    } else {
        out.push(Reply::Msg(statustext(
            Severity::Notice,
            &format!("ignored command for system {sys}"),
        )));
    }
}

fn for_us(sys: u8, comp: u8) -> bool {
    (sys == 0 || sys == AUTOPILOT_SYSID) && (comp == 0 || comp == AUTOPILOT_COMPID)
}

/// Handle one received frame; replies are appended to `out` (notices the FSM raised are the
/// caller's to send).
pub fn handle(f: &Frame, ctx: &mut Ctx, out: &mut Vec<Reply>) {
    let Some(msg) = &f.message else {
        // CRC-valid but undecodable: answer a COMMAND_LONG/INT whose command id we cannot name.
        if f.msgid == COMMAND_LONG_DATA::ID && f.payload.len() >= 30 {
            let target = f.payload.get(30).copied().unwrap_or(0);
            let comp = f.payload.get(31).copied().unwrap_or(0);
            if for_us(target, comp) {
                out.push(Reply::RawAck(
                    u16::from_le_bytes([f.payload[28], f.payload[29]]),
                    MavResult::MAV_RESULT_UNSUPPORTED as u8,
                ));
            }
        }
        return;
    };
    match msg {
        MavMessage::HEARTBEAT(h) => {
            if h.mavtype == MavType::MAV_TYPE_GCS {
                ctx.fsm.gcs_heartbeat(ctx.now);
            }
        }
        MavMessage::COMMAND_LONG(c) => {
            let p = [
                c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
            ];
            addressed_command(c.target_system, c.target_component, c.command, &p, ctx, out);
        }
        MavMessage::COMMAND_INT(c) => {
            let p = [
                c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z,
            ];
            addressed_command(c.target_system, c.target_component, c.command, &p, ctx, out);
        }
        MavMessage::SET_MODE(m) => {
            if m.target_system == AUTOPILOT_SYSID {
                let pos = ctx.snapshot.est.map(|e| e.pos).unwrap_or_default();
                ctx.fsm.set_mode(m.custom_mode, &pos);
            }
        }
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(t) => {
            if !for_us(t.target_system, t.target_component) {
                out.push(Reply::Msg(statustext(
                    Severity::Notice,
                    &format!("ignored setpoint for system {}", t.target_system),
                )));
                return;
            }
            let err = if t.coordinate_frame != MavFrame::MAV_FRAME_LOCAL_NED {
                Some("setpoint refused: frame must be LOCAL_NED (1)".to_string())
            } else if t.type_mask.bits() & 0b111 != 0 {
                Some(format!(
                    "setpoint refused: position mask {POSITION_ONLY_MASK} only"
                ))
            } else {
                let goal = frames::ned_to_enu(&Vector3::new(t.x as f64, t.y as f64, t.z as f64));
                ctx.fsm.set_goal(&goal, ctx.params).err()
            };
            if let Some(e) = err {
                out.push(Reply::Msg(statustext(Severity::Warning, &e)));
            } else if let Some(m) = build(
                POSITION_TARGET_LOCAL_NED_DATA::ID,
                &Snapshot {
                    target: ctx.fsm.goal,
                    ..ctx.snapshot.clone()
                },
            ) {
                out.push(Reply::Msg(m));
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
                None => out.push(Reply::Msg(statustext(
                    Severity::Warning,
                    &format!("unknown parameter {name}"),
                ))),
            }
        }
        MavMessage::PARAM_SET(s) => {
            if !for_us(s.target_system, s.target_component) {
                return;
            }
            let name = param_name(&s.param_id);
            match ctx.params.set(&name, s.param_value) {
                Ok((i, _)) => out.extend(param_value(ctx.params, i)),
                Err(e) => {
                    out.push(Reply::Msg(statustext(Severity::Warning, &e.to_string())));
                    // The echo of the unchanged value is how the PARAM protocol says "no".
                    if let Some((i, _)) = ctx.params.by_name(&name) {
                        out.extend(param_value(ctx.params, i));
                    }
                }
            }
        }
        MavMessage::MISSION_REQUEST_LIST(r) => {
            if for_us(r.target_system, r.target_component) {
                out.push(Reply::Msg(MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                    count: 0,
                    target_system: f.header.system_id as u8,
                    target_component: f.header.component_id,
                })));
            }
        }
        MavMessage::REQUEST_DATA_STREAM(r) => {
            if for_us(r.target_system, r.target_component) {
                ctx.rates
                    .set_stream(r.req_stream_id as u8, r.req_message_rate, r.start_stop != 0);
            }
        }
        _ => {}
    }
}

fn command(cmd: MavCmd, p: &[f32; 7], ctx: &mut Ctx, out: &mut Vec<Reply>) {
    let pos = ctx.snapshot.est.map(|e| e.pos).unwrap_or_default();
    let result = match cmd {
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
            let force = p[1] == 21196.0;
            if p[0] == 1.0 {
                verdict_result(ctx.fsm.arm())
            } else if p[0] == 0.0 {
                verdict_result(ctx.fsm.disarm(force))
            } else {
                MavResult::MAV_RESULT_DENIED
            }
        }
        MavCmd::MAV_CMD_NAV_TAKEOFF => {
            verdict_result(ctx.fsm.takeoff(p[6] as f64, &pos, ctx.params))
        }
        MavCmd::MAV_CMD_NAV_LAND => verdict_result(ctx.fsm.land()),
        MavCmd::MAV_CMD_DO_SET_MODE => {
            if !p[1].is_finite() || p[1] < 0.0 || p[1].fract() != 0.0 {
                MavResult::MAV_RESULT_DENIED
            } else {
                verdict_result(ctx.fsm.set_mode(p[1] as u32, &pos))
            }
        }
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
            let id = p[0];
            if !id.is_finite() || id < 0.0 || id.fract() != 0.0 {
                MavResult::MAV_RESULT_DENIED
            } else {
                match ctx.rates.set_interval_us(id as u32, p[1]) {
                    Ok(()) => MavResult::MAV_RESULT_ACCEPTED,
                    Err(e) => {
                        out.push(Reply::Msg(statustext(Severity::Warning, &e)));
                        MavResult::MAV_RESULT_DENIED
                    }
                }
            }
        }
        MavCmd::MAV_CMD_REQUEST_MESSAGE => {
            let id = p[0];
            let msg = (id.is_finite() && id >= 0.0 && id.fract() == 0.0)
                .then(|| build(id as u32, ctx.snapshot))
                .flatten();
            match msg {
                Some(m) => {
                    out.push(ack(cmd, MavResult::MAV_RESULT_ACCEPTED));
                    out.push(Reply::Msg(m));
                    return;
                }
                None => MavResult::MAV_RESULT_DENIED,
            }
        }
        MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
            out.push(ack(cmd, MavResult::MAV_RESULT_ACCEPTED));
            out.push(Reply::Msg(MavMessage::AUTOPILOT_VERSION(
                autopilot_version(),
            )));
            return;
        }
        MavCmd::MAV_CMD_GET_HOME_POSITION => {
            out.push(ack(cmd, MavResult::MAV_RESULT_ACCEPTED));
            out.extend(build(HOME_POSITION_DATA::ID, ctx.snapshot).map(Reply::Msg));
            return;
        }
        _ => MavResult::MAV_RESULT_UNSUPPORTED,
    };
    out.push(ack(cmd, result));
}

/// The GCS socket: telemetry out to configured endpoints and to every peer that has spoken to us.
pub struct GcsLink {
    socket: UdpSocket,
    endpoints: Vec<SocketAddr>,
    peers: Vec<(SocketAddr, Instant)>,
    pub decoder: Decoder,
    encoder: Encoder,
    pub tlog: Option<TlogWriter>,
    buf: Vec<u8>,
    out: Vec<u8>,
    blocking: bool,
}

/// Peers silent this long stop getting telemetry.
const PEER_EXPIRY: Duration = Duration::from_secs(30);
const MAX_PEERS: usize = 16;

impl GcsLink {
    pub fn bind(
        listen: SocketAddr,
        endpoints: Vec<SocketAddr>,
        signing_key: Option<[u8; 32]>,
        tlog: Option<TlogWriter>,
    ) -> std::io::Result<Self> {
        let socket = UdpSocket::bind(listen)?;
        socket.set_nonblocking(true)?;
        Ok(GcsLink {
            socket,
            endpoints,
            peers: Vec::new(),
            decoder: Decoder::new(true, signing_key),
            encoder: Encoder::new(AUTOPILOT_SYSID, AUTOPILOT_COMPID, signing_key),
            tlog,
            buf: vec![0u8; MAX_DATAGRAM + 1],
            out: Vec::with_capacity(300),
            blocking: false,
        })
    }

    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    fn transmit(&mut self) {
        if let Some(t) = &mut self.tlog {
            t.record(&self.out);
        }
        let now = Instant::now();
        self.peers
            .retain(|(_, t)| now.duration_since(*t) < PEER_EXPIRY);
        for a in self.endpoints.iter().chain(self.peers.iter().map(|p| &p.0)) {
            // A GCS that is not listening yet (ECONNREFUSED) is normal.
            let _ = self.socket.send_to(&self.out, a);
        }
    }

    pub fn send(&mut self, msg: &MavMessage) {
        self.out.clear();
        self.encoder.encode(msg, &mut self.out);
        self.transmit();
    }

    pub fn send_reply(&mut self, r: &Reply) {
        match r {
            Reply::Msg(m) => self.send(m),
            Reply::RawAck(cmd, result) => {
                self.out.clear();
                let mut payload = [0u8; 3];
                payload[..2].copy_from_slice(&cmd.to_le_bytes());
                payload[2] = *result;
                self.encoder.encode_payload(
                    COMMAND_ACK_DATA::ID,
                    COMMAND_ACK_DATA::EXTRA_CRC,
                    &payload,
                    &mut self.out,
                );
                self.transmit();
            }
        }
    }

    pub fn send_notice(&mut self, n: &Notice) {
        self.send(&statustext(n.severity, &n.text));
    }

    fn set_blocking(&mut self, wait: Option<Duration>) {
        match wait {
            Some(d) => {
                if !self.blocking {
                    let _ = self.socket.set_nonblocking(false);
                    self.blocking = true;
                }
                let _ = self
                    .socket
                    .set_read_timeout(Some(d.max(Duration::from_micros(100))));
            }
            None => {
                if self.blocking {
                    let _ = self.socket.set_nonblocking(true);
                    self.blocking = false;
                }
            }
        }
    }

    /// Every valid frame waiting; with `wait`, block up to that long for the first datagram.
    pub fn poll(&mut self, wait: Option<Duration>) -> Vec<Frame> {
        let mut frames = Vec::new();
        self.set_blocking(wait);
        // Bounded so a flood cannot starve the flight loop.
        for _ in 0..256 {
            let (n, src) = match self.socket.recv_from(&mut self.buf) {
                Ok(x) => x,
                Err(e) if e.kind() == ErrorKind::WouldBlock || e.kind() == ErrorKind::TimedOut => {
                    break
                }
                Err(_) => {
                    // ECONNREFUSED from an endpoint nobody listens on: not data.
                    if wait.is_some() {
                        self.set_blocking(None);
                    }
                    continue;
                }
            };
            if wait.is_some() {
                self.set_blocking(None);
            }
            let Ok(fs) = self.decoder.decode(&self.buf[..n]) else {
                continue;
            };
            let now = Instant::now();
            if !self.endpoints.contains(&src) {
                if let Some(p) = self.peers.iter_mut().find(|p| p.0 == src) {
                    p.1 = now;
                } else if self.peers.len() < MAX_PEERS {
                    self.peers.push((src, now));
                }
            }
            if let Some(t) = &mut self.tlog {
                for f in &fs {
                    t.record(&f.raw);
                }
            }
            frames.extend(fs);
        }
        self.set_blocking(None);
        frames
    }

    /// Flush the tlog if due.
    pub fn tick(&mut self) {
        if let Some(t) = &mut self.tlog {
            t.tick();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::Encoder;

    fn frame(msg: MavMessage) -> Frame {
        let mut bytes = Vec::new();
        Encoder::new(255, 190, None).encode(&msg, &mut bytes);
        Decoder::new(true, None).decode(&bytes).unwrap().remove(0)
    }

    fn cmd(command: MavCmd, p1: f32, p2: f32, p7: f32, target: u8) -> Frame {
        frame(MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: p1,
            param2: p2,
            param7: p7,
            command,
            target_system: target,
            target_component: 0,
            ..Default::default()
        }))
    }

    struct World {
        fsm: Fsm,
        params: Params,
        rates: Rates,
        snap: Snapshot,
    }

    impl World {
        fn new() -> Self {
            let mut fsm = Fsm::default();
            fsm.sim_back(false);
            World {
                fsm,
                params: Params::default(),
                rates: Rates::default(),
                snap: Snapshot {
                    est: Some(Estimate {
                        pos: Vector3::new(2.0, 0.0, 0.0),
                        att: Default::default(),
                        vel: Vector3::zeros(),
                        body_rates: Vector3::zeros(),
                        time: 0.0,
                    }),
                    ..Default::default()
                },
            }
        }

        fn send(&mut self, f: Frame) -> Vec<Reply> {
            let mut out = Vec::new();
            let mut ctx = Ctx {
                fsm: &mut self.fsm,
                params: &mut self.params,
                rates: &mut self.rates,
                snapshot: &self.snap,
                now: 0.0,
            };
            handle(&f, &mut ctx, &mut out);
            out
        }
    }

    fn acks(r: &[Reply]) -> Vec<(MavCmd, MavResult)> {
        r.iter()
            .filter_map(|x| match x {
                Reply::Msg(MavMessage::COMMAND_ACK(a)) => Some((a.command, a.result)),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn every_command_gets_an_ack() {
        let mut w = World::new();
        let r = w.send(cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0, 0.0, 1));
        assert_eq!(
            acks(&r),
            [(
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                MavResult::MAV_RESULT_ACCEPTED
            )]
        );
        assert!(w.fsm.armed);
        let r = w.send(cmd(MavCmd::MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 1.0, 0));
        assert_eq!(acks(&r)[0].1, MavResult::MAV_RESULT_ACCEPTED);
        let r = w.send(cmd(MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 4.0, 0.0, 1));
        assert_eq!(acks(&r)[0].1, MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(w.fsm.mode, FlightMode::Guided);
        let r = w.send(cmd(MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 77.0, 0.0, 1));
        assert_eq!(acks(&r)[0].1, MavResult::MAV_RESULT_DENIED);
        let r = w.send(cmd(MavCmd::MAV_CMD_DO_SET_MODE, 1.0, f32::NAN, 0.0, 1));
        assert_eq!(acks(&r)[0].1, MavResult::MAV_RESULT_DENIED);
        let r = w.send(cmd(MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, 0.0, 0.0, 0.0, 1));
        assert_eq!(acks(&r)[0].1, MavResult::MAV_RESULT_UNSUPPORTED);
        let r = w.send(cmd(MavCmd::MAV_CMD_REQUEST_MESSAGE, 148.0, 0.0, 0.0, 1));
        assert_eq!(acks(&r)[0].1, MavResult::MAV_RESULT_ACCEPTED);
        assert!(matches!(r[1], Reply::Msg(MavMessage::AUTOPILOT_VERSION(_))));
        let r = w.send(cmd(MavCmd::MAV_CMD_REQUEST_MESSAGE, 9999.0, 0.0, 0.0, 1));
        assert_eq!(acks(&r)[0].1, MavResult::MAV_RESULT_DENIED);
        let r = w.send(cmd(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            30.0,
            50_000.0,
            0.0,
            1,
        ));
        assert_eq!(acks(&r)[0].1, MavResult::MAV_RESULT_ACCEPTED);
        assert!((w.rates.interval(30).unwrap() - 0.05).abs() < 1e-9);
        let r = w.send(cmd(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            30.0,
            -1.0,
            0.0,
            1,
        ));
        assert_eq!(acks(&r)[0].1, MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(w.rates.interval(30), None);
        let r = w.send(cmd(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            12345.0,
            1.0,
            0.0,
            1,
        ));
        assert_eq!(acks(&r)[0].1, MavResult::MAV_RESULT_DENIED);
    }

    #[test]
    fn commands_for_another_system_change_nothing() {
        let mut w = World::new();
        let r = w.send(cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0, 0.0, 7));
        assert!(acks(&r).is_empty());
        assert!(!w.fsm.armed);
        assert!(matches!(&r[0], Reply::Msg(MavMessage::STATUSTEXT(_))));
    }

    #[test]
    fn unknown_command_ids_are_unsupported() {
        let mut payload = [0u8; 33];
        payload[28..30].copy_from_slice(&31999u16.to_le_bytes());
        payload[30] = 1;
        let mut bytes = Vec::new();
        Encoder::new(255, 190, None).encode_payload(
            76,
            COMMAND_LONG_DATA::EXTRA_CRC,
            &payload,
            &mut bytes,
        );
        let f = Decoder::new(true, None).decode(&bytes).unwrap().remove(0);
        let mut w = World::new();
        assert_eq!(w.send(f), [Reply::RawAck(31999, 3)]);
    }

    #[test]
    fn params_list_read_set_and_refusals_echo_the_current_value() {
        let mut w = World::new();
        let r = w.send(frame(MavMessage::PARAM_REQUEST_LIST(
            PARAM_REQUEST_LIST_DATA {
                target_system: 1,
                target_component: 1,
            },
        )));
        assert_eq!(r.len(), w.params.len());
        let set = |v: f32, name: &str| {
            frame(MavMessage::PARAM_SET(PARAM_SET_DATA {
                param_value: v,
                target_system: 1,
                target_component: 1,
                param_id: name.into(),
                param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
            }))
        };
        let value = |r: &[Reply]| {
            r.iter().find_map(|x| match x {
                Reply::Msg(MavMessage::PARAM_VALUE(v)) => Some(v.param_value),
                _ => None,
            })
        };
        assert_eq!(value(&w.send(set(0.9, "SER_W"))), Some(0.9));
        assert_eq!(value(&w.send(set(1.9, "SER_W"))), Some(0.9));
        assert_eq!(value(&w.send(set(f32::NAN, "SER_W"))), Some(0.9));
        let r = w.send(set(1.0, "NO_SUCH"));
        assert_eq!(value(&r), None);
        assert!(matches!(&r[0], Reply::Msg(MavMessage::STATUSTEXT(_))));
        assert_eq!(w.params.get("SER_W"), 0.9f32 as f64);
        let r = w.send(frame(MavMessage::PARAM_REQUEST_READ(
            PARAM_REQUEST_READ_DATA {
                param_index: -1,
                target_system: 1,
                target_component: 1,
                param_id: "V_MAX".into(),
            },
        )));
        assert_eq!(value(&r), Some(0.5));
    }

    #[test]
    fn setpoints_are_checked_before_they_become_goals() {
        let mut w = World::new();
        w.send(cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0, 0.0, 1));
        w.send(cmd(MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 4.0, 0.0, 1));
        let sp = |x: f32, y: f32, z: f32, mask: u16, frame_id: MavFrame| {
            frame(MavMessage::SET_POSITION_TARGET_LOCAL_NED(
                SET_POSITION_TARGET_LOCAL_NED_DATA {
                    x,
                    y,
                    z,
                    type_mask: PositionTargetTypemask::from_bits_truncate(mask),
                    target_system: 1,
                    target_component: 1,
                    coordinate_frame: frame_id,
                    ..Default::default()
                },
            ))
        };
        for bad in [
            sp(f32::NAN, 0.0, -1.0, 3576, MavFrame::MAV_FRAME_LOCAL_NED),
            sp(0.0, 99.0, -1.0, 3576, MavFrame::MAV_FRAME_LOCAL_NED),
            sp(0.0, 0.0, -1.0, 3576, MavFrame::MAV_FRAME_GLOBAL),
            sp(0.0, 0.0, -1.0, 3576 | 1, MavFrame::MAV_FRAME_LOCAL_NED),
        ] {
            let r = w.send(bad);
            assert!(matches!(&r[0], Reply::Msg(MavMessage::STATUSTEXT(_))));
            assert_eq!(w.fsm.goal, None);
        }
        // NED (north 1, east 2, down −1) is ENU (2, 1, 1).
        let r = w.send(sp(1.0, 2.0, -1.0, 3576, MavFrame::MAV_FRAME_LOCAL_NED));
        assert_eq!(w.fsm.goal, Some(Vector3::new(2.0, 1.0, 1.0)));
        assert!(matches!(
            &r[0],
            Reply::Msg(MavMessage::POSITION_TARGET_LOCAL_NED(_))
        ));
    }

    #[test]
    fn rates_schedule_and_streams_map() {
        let mut r = Rates::default();
        let first = r.due(0.0);
        assert_eq!(first.len(), DEFAULT_RATES.len());
        assert!(r.due(0.05).is_empty());
        assert_eq!(
            r.due(0.1),
            vec![ATTITUDE_DATA::ID, LOCAL_POSITION_NED_DATA::ID]
        );
        r.set_stream(10, 4, true);
        assert_eq!(r.interval(ATTITUDE_DATA::ID), Some(0.25));
        r.set_stream(0, 0, false);
        assert_eq!(r.interval(LOCAL_POSITION_NED_DATA::ID), None);
        assert_eq!(
            r.interval(HEARTBEAT_DATA::ID),
            Some(1.0),
            "heartbeat is not a stream"
        );
    }

    #[test]
    fn telemetry_is_in_ned_and_the_heartbeat_never_lies_about_arming() {
        let mut s = Snapshot {
            est: Some(Estimate {
                pos: Vector3::new(2.0, 1.0, 0.5),
                att: Default::default(),
                vel: Vector3::new(0.1, 0.0, -0.2),
                body_rates: Vector3::zeros(),
                time: 0.0,
            }),
            ..Default::default()
        };
        let Some(MavMessage::LOCAL_POSITION_NED(p)) = build(LOCAL_POSITION_NED_DATA::ID, &s) else {
            panic!()
        };
        assert_eq!((p.x, p.y, p.z, p.vx, p.vz), (1.0, 2.0, -0.5, 0.0, 0.2));
        let MavMessage::HEARTBEAT(h) = heartbeat(&s) else {
            panic!()
        };
        assert!(!h
            .base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
        assert_eq!(h.mavtype, MavType::MAV_TYPE_QUADROTOR);
        s.armed = true;
        let MavMessage::HEARTBEAT(h) = heartbeat(&s) else {
            panic!()
        };
        assert!(h
            .base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
        let Some(MavMessage::GLOBAL_POSITION_INT(g)) = build(GLOBAL_POSITION_INT_DATA::ID, &s)
        else {
            panic!()
        };
        assert_eq!(g.relative_alt, 500);
        assert!(g.lat > (HOME_LAT_DEG * 1e7) as i32 && g.lon > (HOME_LON_DEG * 1e7) as i32);
        let MavMessage::STATUSTEXT(t) = statustext(Severity::Info, &"x".repeat(80)) else {
            panic!()
        };
        assert_eq!(t.text.to_str().unwrap_or("").len(), 50);
    }
}
