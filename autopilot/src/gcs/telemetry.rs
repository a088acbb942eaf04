//! What the autopilot tells ground stations unasked: the telemetry scheduler (`Rates`, wall-clock
//! rates settable by SET_MESSAGE_INTERVAL and REQUEST_DATA_STREAM), the messages built from a
//! `Snapshot` (heartbeat, attitude, positions, the HUD's speeds, a simulated GPS fix, mission
//! progress), the identity ground stations decode
//! (HEARTBEAT as an ArduPilot quadrotor, AUTOPILOT_VERSION's capabilities) and STATUSTEXT, split
//! into MAVLink 2 chunks when a text is longer than one message holds. Pure.

#![allow(deprecated)]

use super::setpoint::POSITION_YAW_MASK;
use super::Reply;
use crate::frames;
use crate::link::Counters;
use flight::fsm::{FlightMode, Fsm, Severity};
use flight::home::{local_to_global, HOME_ALT_M, HOME_LAT_DEG, HOME_LON_DEG};
use flight::plant::Estimate;
use mavlink::dialects::common::*;
use mavlink::MessageData;
use nalgebra::Vector3;

/// Telemetry messages we stream, with default rates [Hz] (PX4's "normal" link, a little faster for
/// position so a map moves smoothly).
pub const DEFAULT_RATES: [(u32, f64); 11] = [
    (HEARTBEAT_DATA::ID, 1.0),
    (SYS_STATUS_DATA::ID, 1.0),
    (ATTITUDE_DATA::ID, 10.0),
    (LOCAL_POSITION_NED_DATA::ID, 10.0),
    (POSITION_TARGET_LOCAL_NED_DATA::ID, 2.0),
    (EXTENDED_SYS_STATE_DATA::ID, 1.0),
    (GLOBAL_POSITION_INT_DATA::ID, 5.0),
    (HOME_POSITION_DATA::ID, 0.5),
    (MISSION_CURRENT_DATA::ID, 1.0),
    // ArduCopter's defaults for its EXTRA2 (VFR_HUD) and EXTENDED_STATUS (GPS_RAW_INT) groups on
    // a telemetry link: QGroundControl's ground speed, climb and GPS gauges read these.
    (VFR_HUD_DATA::ID, 4.0),
    (GPS_RAW_INT_DATA::ID, 2.0),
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
                VFR_HUD_DATA::ID,
                GPS_RAW_INT_DATA::ID,
            ],
            2 => &[
                SYS_STATUS_DATA::ID,
                EXTENDED_SYS_STATE_DATA::ID,
                POSITION_TARGET_LOCAL_NED_DATA::ID,
                GPS_RAW_INT_DATA::ID,
            ],
            6 => &[LOCAL_POSITION_NED_DATA::ID, GLOBAL_POSITION_INT_DATA::ID],
            10 => &[ATTITUDE_DATA::ID],
            11 => &[VFR_HUD_DATA::ID],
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
    /// Where the vehicle is being taken (ENU), and the heading it is to face [rad, ENU].
    pub target: Option<Vector3<f64>>,
    pub yaw: f64,
    pub gcs: Counters,
    pub hil: Counters,
    pub sim_ok: bool,
    pub booting: bool,
    /// MISSION_CURRENT: seq, items flown (home excluded, as ArduPilot counts), mission_state.
    pub mission_seq: u16,
    pub mission_total: u16,
    pub mission_state: u8,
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
                flight::fsm::Activity::Guided(g) => Some(g),
                flight::fsm::Activity::Hold(h) => Some(h),
                _ => None,
            },
            yaw: fsm.yaw,
            sim_ok: fsm.sim_ok,
            booting: !fsm.sim_seen,
            mission_seq: fsm.mission.current,
            mission_total: fsm.mission.len().saturating_sub(1) as u16,
            mission_state: fsm.mission.state(fsm.mode == FlightMode::Auto) as u8,
            ..Default::default()
        }
    }
}

fn u16_sat(x: u64) -> u16 {
    x.min(u16::MAX as u64) as u16
}

/// The heartbeat for a snapshot: an ArduPilot quadrotor, so ground stations decode `custom_mode`
/// with ArduCopter's table (the numbers `flight::FlightMode` uses).
pub fn heartbeat(s: &Snapshot) -> MavMessage {
    // ArduCopter sets these in every mode: position-controlled, computer-guided flight.
    let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
        | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
    if s.armed {
        base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
    }
    if s.custom_mode == FlightMode::Auto.custom_mode() {
        base |= MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED;
    }
    let status = if s.booting {
        MavState::MAV_STATE_BOOT
    } else if s.critical {
        MavState::MAV_STATE_CRITICAL
    } else if s.armed && !s.landed {
        // Armed on the floor is STANDBY, as ArduCopter reports it: ground stations take ACTIVE for
        // flying (QGroundControl's flight timer and its Takeoff/Land buttons follow it).
        MavState::MAV_STATE_ACTIVE
    } else {
        MavState::MAV_STATE_STANDBY
    };
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: s.custom_mode,
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode: base,
        system_status: status,
        mavlink_version: 3,
    })
}

/// One telemetry message by id, if we can say anything (position messages need an estimate).
pub fn build(id: u32, s: &Snapshot) -> Option<MavMessage> {
    match id {
        HEARTBEAT_DATA::ID => Some(heartbeat(s)),
        SYS_STATUS_DATA::ID => Some(sys_status(s)),
        ATTITUDE_DATA::ID => attitude(s),
        LOCAL_POSITION_NED_DATA::ID => local_position_ned(s),
        POSITION_TARGET_LOCAL_NED_DATA::ID => position_target_local_ned(s),
        EXTENDED_SYS_STATE_DATA::ID => Some(extended_sys_state(s)),
        GLOBAL_POSITION_INT_DATA::ID => global_position_int(s),
        HOME_POSITION_DATA::ID => Some(home_position()),
        AUTOPILOT_VERSION_DATA::ID => Some(MavMessage::AUTOPILOT_VERSION(autopilot_version())),
        VFR_HUD_DATA::ID => vfr_hud(s),
        GPS_RAW_INT_DATA::ID => gps_raw_int(s),
        MISSION_CURRENT_DATA::ID => Some(MavMessage::MISSION_CURRENT(MISSION_CURRENT_DATA {
            seq: s.mission_seq,
        })),
        _ => None,
    }
}

fn sys_status(s: &Snapshot) -> MavMessage {
    let sensors = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_ACCEL
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_EXTERNAL_GROUND_TRUTH
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        // The pre-arm check: healthy when arming would be accepted (the sim link is up; arming
        // checks nothing else), and always when armed, as common.xml asks. QGroundControl shows
        // "Ready to fly" from it.
        | MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK;
    let health = if s.sim_ok {
        sensors
    } else if s.armed {
        MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK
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

fn attitude(s: &Snapshot) -> Option<MavMessage> {
    let e = s.est?;
    let q = frames::att_enu_to_ned(&e.att);
    let (r, p, y) = q.euler_angles();
    let w = frames::flu_to_frd(&e.body_rates);
    Some(MavMessage::ATTITUDE(ATTITUDE_DATA {
        time_boot_ms: s.boot_ms,
        roll: r as f32,
        pitch: p as f32,
        yaw: y as f32,
        rollspeed: w.x as f32,
        pitchspeed: w.y as f32,
        yawspeed: w.z as f32,
    }))
}

fn local_position_ned(s: &Snapshot) -> Option<MavMessage> {
    let e = s.est?;
    let (p, v) = (frames::enu_to_ned(&e.pos), frames::enu_to_ned(&e.vel));
    Some(MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
        time_boot_ms: s.boot_ms,
        x: p.x as f32,
        y: p.y as f32,
        z: p.z as f32,
        vx: v.x as f32,
        vy: v.y as f32,
        vz: v.z as f32,
    }))
}

fn position_target_local_ned(s: &Snapshot) -> Option<MavMessage> {
    let t = frames::enu_to_ned(&s.target?);
    Some(MavMessage::POSITION_TARGET_LOCAL_NED(
        POSITION_TARGET_LOCAL_NED_DATA {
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
            yaw: frames::yaw_enu_to_ned(s.yaw) as f32,
            yaw_rate: 0.0,
            type_mask: PositionTargetTypemask::from_bits_truncate(POSITION_YAW_MASK),
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        },
    ))
}

/// The HUD: speed over the ground, heading [deg, 0 = north], climb rate (up), altitude above mean
/// sea level. marq measures no air: airspeed is the ground speed, as ArduCopter reports it without
/// an airspeed sensor; the throttle is not known here and reads 0.
fn vfr_hud(s: &Snapshot) -> Option<MavMessage> {
    let e = s.est?;
    let ground = e.vel.xy().norm();
    let heading = heading_deg(&e);
    Some(MavMessage::VFR_HUD(VFR_HUD_DATA {
        airspeed: ground as f32,
        groundspeed: ground as f32,
        heading: (heading.round() as i16).rem_euclid(360),
        throttle: 0,
        alt: (HOME_ALT_M + e.pos.z) as f32,
        climb: e.vel.z as f32,
    }))
}

/// A simulated GPS: a 3-D fix at the estimate (the sim's ground truth, so HDOP/VDOP 0.8 and 12
/// satellites), velocity and course over the ground.
fn gps_raw_int(s: &Snapshot) -> Option<MavMessage> {
    let e = s.est?;
    let (lat, lon, alt) = global_e7(&e);
    let ground = e.vel.xy().norm();
    // Course over the ground: north = 0, east = 90 [cdeg]; unknown (u16::MAX) when not moving.
    let cog = if ground > 0.05 {
        (e.vel.x.atan2(e.vel.y).to_degrees().rem_euclid(360.0) * 100.0).round() as u16 % 36000
    } else {
        u16::MAX
    };
    Some(MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
        time_usec: s.boot_ms as u64 * 1000,
        lat,
        lon,
        alt,
        eph: 80,
        epv: 80,
        vel: (ground * 100.0).round() as u16,
        cog,
        fix_type: GpsFixType::GPS_FIX_TYPE_3D_FIX,
        satellites_visible: 12,
    }))
}

fn extended_sys_state(s: &Snapshot) -> MavMessage {
    MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
        vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
        landed_state: if s.landed {
            MavLandedState::MAV_LANDED_STATE_ON_GROUND
        } else if s.landing {
            MavLandedState::MAV_LANDED_STATE_LANDING
        } else {
            MavLandedState::MAV_LANDED_STATE_IN_AIR
        },
    })
}

/// The estimate's heading [deg, 0 = north, clockwise, in [0, 360)].
fn heading_deg(e: &Estimate) -> f64 {
    frames::yaw_enu_to_ned(e.rpy().z)
        .to_degrees()
        .rem_euclid(360.0)
}

/// The estimate on the globe as MAVLink's integers: latitude and longitude [1e-7 deg], altitude
/// above sea level [mm].
fn global_e7(e: &Estimate) -> (i32, i32, i32) {
    let (lat, lon) = local_to_global(&e.pos);
    (
        (lat * 1e7).round() as i32,
        (lon * 1e7).round() as i32,
        ((HOME_ALT_M + e.pos.z) * 1000.0).round() as i32,
    )
}

fn global_position_int(s: &Snapshot) -> Option<MavMessage> {
    let e = s.est?;
    let (lat, lon, alt) = global_e7(&e);
    let v = frames::enu_to_ned(&e.vel);
    let yaw = heading_deg(&e);
    Some(MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
        time_boot_ms: s.boot_ms,
        lat,
        lon,
        alt,
        relative_alt: (e.pos.z * 1000.0).round() as i32,
        vx: (v.x * 100.0).round() as i16,
        vy: (v.y * 100.0).round() as i16,
        vz: (v.z * 100.0).round() as i16,
        hdg: ((yaw * 100.0).round() as u16) % 36_000,
    }))
}

fn home_position() -> MavMessage {
    MavMessage::HOME_POSITION(HOME_POSITION_DATA {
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
    })
}

/// A streamed message as it goes on the wire: MISSION_CURRENT carries its MAVLink 2 extensions
/// (total, mission_state), which MAVSDK and QGroundControl read and the dialect's struct lacks.
pub fn telemetry(id: u32, s: &Snapshot) -> Option<Reply> {
    if id == MISSION_CURRENT_DATA::ID {
        return Some(mission_current(
            s.mission_seq,
            s.mission_total,
            s.mission_state,
        ));
    }
    build(id, s).map(Reply::Msg)
}

/// MISSION_CURRENT with its total and mission_state extensions.
pub fn mission_current(seq: u16, total: u16, state: u8) -> Reply {
    let mut p = vec![0u8; 6];
    p[..2].copy_from_slice(&seq.to_le_bytes());
    p[2..4].copy_from_slice(&total.to_le_bytes());
    p[4] = state;
    Reply::Raw(MISSION_CURRENT_DATA::ID, MISSION_CURRENT_DATA::EXTRA_CRC, p)
}

/// What the autopilot can do, as ground stations read it before they offer a feature: missions over
/// MISSION_ITEM_INT (and the float MISSION_ITEM fallback), COMMAND_INT, both SET_POSITION_TARGET
/// forms, MAVLink 2, REAL32 parameters. Not claimed: MAVLink FTP, fence and rally missions, terrain.
pub fn autopilot_version() -> AUTOPILOT_VERSION_DATA {
    let v = |s: &str| s.parse::<u32>().unwrap_or(0);
    let version = (v(env!("CARGO_PKG_VERSION_MAJOR")) << 24)
        | (v(env!("CARGO_PKG_VERSION_MINOR")) << 16)
        | (v(env!("CARGO_PKG_VERSION_PATCH")) << 8)
        | 255;
    AUTOPILOT_VERSION_DATA {
        capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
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

/// STATUSTEXT payloads for `text` (MAVLink 2 wire form, with the `id`/`chunk_seq` extensions the
/// dialect's struct lacks): one message when it fits the 50 bytes, else chunks of 50 bytes cut at
/// character boundaries sharing `id` (non-zero) with chunk_seq 0, 1, …; the last chunk is
/// null-terminated, so a text of a whole number of chunks gets an empty last one (as the spec asks).
pub fn statustext_payloads(severity: Severity, text: &str, id: u16) -> Vec<Vec<u8>> {
    let mut pieces: Vec<&str> = Vec::new();
    let mut rest = text;
    while rest.len() > 50 {
        let mut cut = 50;
        while !rest.is_char_boundary(cut) {
            cut -= 1;
        }
        pieces.push(&rest[..cut]);
        rest = &rest[cut..];
    }
    let single = pieces.is_empty();
    if single || !rest.is_empty() {
        pieces.push(rest);
    }
    if !single && pieces.last().is_some_and(|p| p.len() == 50) {
        pieces.push("");
    }
    pieces
        .iter()
        .enumerate()
        .map(|(seq, piece)| {
            let mut p = vec![0u8; 54];
            p[0] = severity as u8;
            p[1..1 + piece.len()].copy_from_slice(piece.as_bytes());
            if !single {
                p[51..53].copy_from_slice(&id.max(1).to_le_bytes());
                p[53] = seq as u8;
            }
            p
        })
        .collect()
}

/// STATUSTEXT for a text known to fit (longer texts go out as `Reply::Text`, in chunks).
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
