//! Tests of the ground-control endpoint: frames in, state changes and replies out.

use super::*;
use crate::link::{Decoder, Encoder};
use flight::fsm::FlightMode;
use flight::plant::Estimate;
use mavlink::MessageData;
use nalgebra::Vector3;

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
    now: f64,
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
            now: 0.0,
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
            now: self.now,
        };
        handle(&f, &mut ctx, &mut out);
        out
    }
}

fn acks(r: &[Reply]) -> Vec<(MavCmd, MavResult)> {
    use num_traits::FromPrimitive;
    raw_acks(r)
        .into_iter()
        .filter_map(|(c, result, _)| MavCmd::from_u16(c).map(|c| (c, result)))
        .collect()
}

/// Every COMMAND_ACK: command id, result, and whom it is addressed to.
fn raw_acks(r: &[Reply]) -> Vec<(u16, MavResult, (u8, u8))> {
    r.iter()
        .filter_map(|x| match x {
            Reply::Ack {
                command,
                result,
                to,
            } => Some((*command, *result, *to)),
            _ => None,
        })
        .collect()
}

/// `msg` as it would arrive with the payload bytes at `patch` replaced: a CRC-valid frame with
/// field values the dialect may not define.
fn patched(msg: MavMessage, patch: &[(usize, u8)]) -> Frame {
    let f = frame(msg);
    let mut payload = f.payload.clone();
    for &(i, b) in patch {
        if payload.len() <= i {
            payload.resize(i + 1, 0);
        }
        payload[i] = b;
    }
    let mut bytes = Vec::new();
    let crc = <MavMessage as mavlink::Message>::extra_crc(f.msgid);
    Encoder::new(255, 190, None).encode_payload(f.msgid, crc, &payload, &mut bytes);
    Decoder::new(true, None).decode(&bytes).unwrap().remove(0)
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
    assert!(matches!(&r[0], Reply::Text(..)), "{r:?}");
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
    let r = w.send(f);
    assert_eq!(
        raw_acks(&r),
        [(31999, MavResult::MAV_RESULT_UNSUPPORTED, (255, 190))]
    );
    assert_eq!(texts(&r), ["command 31999 not supported"]);
}

/// Every ack is addressed to the station that sent the command, so two stations on one link can
/// each tell theirs.
#[test]
fn acks_are_addressed_to_their_sender() {
    let mut w = World::new();
    let arm = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: 1.0,
        command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        target_system: 1,
        ..Default::default()
    });
    for (sys, comp) in [(255u8, 190u8), (245, 0), (1, 240)] {
        let mut bytes = Vec::new();
        Encoder::new(sys, comp, None).encode(&arm, &mut bytes);
        let f = Decoder::new(true, None).decode(&bytes).unwrap().remove(0);
        let r = w.send(f);
        assert_eq!(
            raw_acks(&r),
            [(400, MavResult::MAV_RESULT_ACCEPTED, (sys, comp))]
        );
    }
    assert_eq!(
        ack_payload(400, MavResult::MAV_RESULT_DENIED, (245, 7)),
        [0x90, 0x01, 2, 0, 0, 0, 0, 0, 245, 7],
        "command, result, progress, result_param2, target_system, target_component"
    );
}

/// Values the dialect cannot name (a frame 200, a command 31337, a param_type 99, a mission_type
/// 7) are answered, with the field named, as the decodable refusals are.
#[test]
fn frames_the_dialect_cannot_decode_are_answered_with_the_reason() {
    let mut w = World::new();
    let air = Vector3::new(1.0, 0.0, 1.0);
    w.flying_guided(air);
    w.send(local_sp(0.0, 0.0, -1.0, POSITION_ONLY_MASK));
    let int = |command: MavCmd, frame: MavFrame| {
        MavMessage::COMMAND_INT(COMMAND_INT_DATA {
            command,
            frame,
            target_system: 1,
            target_component: 1,
            param1: f32::NAN,
            param4: f32::NAN,
            ..Default::default()
        })
    };
    // COMMAND_INT: an unknown frame with a known command is DENIED, an unknown command UNSUPPORTED.
    let repo = int(
        MavCmd::MAV_CMD_DO_REPOSITION,
        MavFrame::MAV_FRAME_GLOBAL_INT,
    );
    for frame_byte in [200u8, 255] {
        let r = w.send(patched(repo.clone(), &[(32, frame_byte)]));
        assert_eq!(
            raw_acks(&r),
            [(192, MavResult::MAV_RESULT_DENIED, (255, 190))]
        );
        assert_eq!(
            texts(&r),
            [format!("command 192 refused: frame {frame_byte} unknown")]
        );
    }
    for cmd in [31337u16, 65535] {
        let [lo, hi] = cmd.to_le_bytes();
        let r = w.send(patched(repo.clone(), &[(28, lo), (29, hi)]));
        assert_eq!(
            raw_acks(&r),
            [(cmd, MavResult::MAV_RESULT_UNSUPPORTED, (255, 190))]
        );
    }
    // Setpoints with a frame the dialect has no name for: refused with the frame, the vehicle
    // holding where it is.
    let sp = local_sp(0.0, 0.0, -2.0, POSITION_ONLY_MASK);
    let global = frame(MavMessage::SET_POSITION_TARGET_GLOBAL_INT(
        SET_POSITION_TARGET_GLOBAL_INT_DATA {
            type_mask: PositionTargetTypemask::from_bits_truncate(POSITION_ONLY_MASK),
            target_system: 1,
            target_component: 1,
            coordinate_frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            ..Default::default()
        },
    ))
    .message
    .unwrap();
    for (msg, frame_byte) in [
        (sp.message.clone().unwrap(), 200u8),
        (sp.message.unwrap(), 255),
        (global, 200),
    ] {
        let r = w.send(patched(msg, &[(52, frame_byte)]));
        assert_eq!(
            texts(&r),
            [format!(
                "setpoint refused: frame {frame_byte} unknown: holding here"
            )]
        );
    }
    assert_eq!(w.fsm.goal, Some(air), "holds where it is");
    // PARAM_SET with a param_type 0 or 99: the unchanged value is echoed, with the reason.
    let set = MavMessage::PARAM_SET(PARAM_SET_DATA {
        param_value: 0.9,
        target_system: 1,
        target_component: 1,
        param_id: "SER_W".into(),
        param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
    });
    for t in [0u8, 99] {
        let r = w.send(patched(set.clone(), &[(22, t)]));
        let echo = r.iter().find_map(|x| match x {
            Reply::Msg(MavMessage::PARAM_VALUE(v)) => Some(v.param_value),
            _ => None,
        });
        assert_eq!(echo, Some(0.5), "{r:?}");
        assert!(
            texts(&r)[0].contains(&format!("param_type {t} unknown")),
            "{r:?}"
        );
    }
    // A decodable type that is not REAL32 is refused the same way.
    let int32 = patched(set, &[(22, MavParamType::MAV_PARAM_TYPE_INT32 as u8)]);
    assert!(texts(&w.send(int32))[0].contains("MAV_PARAM_TYPE_INT32"));
    assert_eq!(w.params.get(flight::params::SER_W), 0.5);
    // A mission item with frame 250 ends the upload as an unsupported frame, not a command.
    let count = MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count: 2,
        target_system: 1,
        target_component: 1,
    });
    w.send(frame(count.clone()));
    let item = MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
        seq: 0,
        command: MavCmd::MAV_CMD_NAV_WAYPOINT,
        frame: MavFrame::MAV_FRAME_GLOBAL,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    });
    let r = w.send(patched(item, &[(34, 250)]));
    assert!(
        r.contains(&Reply::Msg(MavMessage::MISSION_ACK(MISSION_ACK_DATA {
            target_system: 255,
            target_component: 190,
            mavtype: MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME,
        }))),
        "{r:?}"
    );
    assert_eq!(texts(&r), ["mission refused: item 0 frame 250 unknown"]);
    assert!(w.fsm.mission.upload.is_none());
    // A mission_type common.xml does not define: MISSION_ACK UNSUPPORTED with that type.
    let r = w.send(patched(count, &[(4, 7)]));
    assert!(
        r.contains(&Reply::Raw(
            MISSION_ACK_DATA::ID,
            MISSION_ACK_DATA::EXTRA_CRC,
            vec![255, 190, MavMissionResult::MAV_MISSION_UNSUPPORTED as u8, 7]
        )),
        "{r:?}"
    );
    // For another system: a notice, no answer, no change.
    let r = w.send(patched(
        int(
            MavCmd::MAV_CMD_DO_REPOSITION,
            MavFrame::MAV_FRAME_GLOBAL_INT,
        ),
        &[(30, 7), (32, 200)],
    ));
    assert!(raw_acks(&r).is_empty());
    assert!(texts(&r)[0].contains("for system 7"), "{r:?}");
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
    assert!(matches!(&r[0], Reply::Text(..)), "{r:?}");
    assert_eq!(w.params.get("SER_W"), 0.9f32 as f64);
    let r = w.send(frame(MavMessage::PARAM_REQUEST_READ(
        PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: 1,
            target_component: 1,
            param_id: "V_MAX".into(),
        },
    )));
    // The flight profile's default cruise limit (docs/ground-control.md).
    assert_eq!(value(&r), Some(3.0));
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
        assert!(matches!(&r[0], Reply::Text(..)), "{r:?}");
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
    let Some(MavMessage::GLOBAL_POSITION_INT(g)) = build(GLOBAL_POSITION_INT_DATA::ID, &s) else {
        panic!()
    };
    assert_eq!(g.relative_alt, 500);
    assert!(g.lat > (HOME_LAT_DEG * 1e7) as i32 && g.lon > (HOME_LON_DEG * 1e7) as i32);
}

#[test]
fn the_pre_arm_check_is_healthy_when_arming_would_be_accepted() {
    let prearm = MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK;
    let health = |s: &Snapshot| match build(SYS_STATUS_DATA::ID, s) {
        Some(MavMessage::SYS_STATUS(m)) => {
            assert!(m.onboard_control_sensors_present.contains(prearm));
            m.onboard_control_sensors_health.contains(prearm)
        }
        _ => unreachable!(),
    };
    let mut s = Snapshot::default();
    assert!(!health(&s), "no sim link: arming is refused");
    s.sim_ok = true;
    assert!(health(&s));
    s.sim_ok = false;
    s.armed = true;
    assert!(health(&s), "always healthy when armed");
}

#[test]
fn armed_on_the_floor_is_standby_and_only_flying_is_active() {
    let mut s = Snapshot {
        armed: true,
        landed: true,
        ..Default::default()
    };
    let status = |s: &Snapshot| match heartbeat(s) {
        MavMessage::HEARTBEAT(h) => h.system_status,
        _ => unreachable!(),
    };
    assert_eq!(status(&s), MavState::MAV_STATE_STANDBY);
    s.landed = false;
    assert_eq!(status(&s), MavState::MAV_STATE_ACTIVE);
    s.armed = false;
    s.landed = true;
    assert_eq!(status(&s), MavState::MAV_STATE_STANDBY);
}

#[test]
fn the_hud_and_the_gps_read_the_estimate() {
    // East 1 m/s, north 1 m/s, climbing 0.5 m/s, facing east (ENU yaw 0 = NED heading 90°).
    let s = Snapshot {
        boot_ms: 2500,
        est: Some(Estimate {
            pos: Vector3::new(3.0, 4.0, 1.0),
            att: Default::default(),
            vel: Vector3::new(1.0, 1.0, 0.5),
            body_rates: Vector3::zeros(),
            time: 2.5,
        }),
        ..Default::default()
    };
    let Some(MavMessage::VFR_HUD(h)) = build(VFR_HUD_DATA::ID, &s) else {
        panic!()
    };
    assert!((h.groundspeed - 2f32.sqrt()).abs() < 1e-6);
    assert_eq!(h.airspeed, h.groundspeed);
    assert_eq!((h.heading, h.climb), (90, 0.5));
    assert!((h.alt - (HOME_ALT_M + 1.0) as f32).abs() < 1e-3);
    let Some(MavMessage::GPS_RAW_INT(g)) = build(GPS_RAW_INT_DATA::ID, &s) else {
        panic!()
    };
    let Some(MavMessage::GLOBAL_POSITION_INT(p)) = build(GLOBAL_POSITION_INT_DATA::ID, &s) else {
        panic!()
    };
    assert_eq!((g.lat, g.lon, g.alt), (p.lat, p.lon, p.alt));
    assert_eq!(g.fix_type, GpsFixType::GPS_FIX_TYPE_3D_FIX);
    assert_eq!((g.vel, g.cog, g.time_usec), (141, 4500, 2_500_000));
    // No estimate yet: nothing to report.
    assert!(build(GPS_RAW_INT_DATA::ID, &Snapshot::default()).is_none());
    let mut r = Rates::default();
    r.set_stream(11, 2, true);
    assert_eq!(r.interval(VFR_HUD_DATA::ID), Some(0.5));
}

fn gcs_heartbeat() -> Frame {
    frame(MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    }))
}

fn local_sp(x: f32, y: f32, z: f32, mask: u16) -> Frame {
    frame(MavMessage::SET_POSITION_TARGET_LOCAL_NED(
        SET_POSITION_TARGET_LOCAL_NED_DATA {
            x,
            y,
            z,
            type_mask: PositionTargetTypemask::from_bits_truncate(mask),
            target_system: 1,
            target_component: 1,
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
            ..Default::default()
        },
    ))
}

fn texts(r: &[Reply]) -> Vec<String> {
    r.iter()
        .filter_map(|x| match x {
            Reply::Text(_, t) => Some(t.clone()),
            _ => None,
        })
        .collect()
}

impl World {
    /// Armed in GUIDED and in the air at `air` (ENU).
    fn flying_guided(&mut self, air: Vector3<f64>) {
        self.send(cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0, 0.0, 1));
        self.send(cmd(MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 4.0, 0.0, 1));
        self.send(cmd(MavCmd::MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 1.0, 1));
        self.fsm.update(&air, &Vector3::zeros(), 0.02);
        self.snap.est.as_mut().unwrap().pos = air;
        self.fsm.goal = Some(air);
        assert!(self.fsm.flying());
    }
}

#[test]
fn a_gcs_that_connects_after_another_left_gets_a_fresh_failsafe_clock() {
    let mut w = World::new();
    // A first station heartbeats once and leaves.
    w.send(gcs_heartbeat());
    // Twenty seconds later a second one arms, switches to GUIDED and sends a goal within its first
    // second, before its first heartbeat.
    w.now = 20.0;
    let air = Vector3::new(0.0, 0.0, 0.5);
    w.flying_guided(air);
    w.send(local_sp(0.0, 0.0, -1.0, POSITION_ONLY_MASK));
    w.fsm.check_gcs(20.5, &air, &w.params);
    assert_eq!(w.fsm.mode, FlightMode::Guided, "{:?}", w.fsm.notices);
    assert!(!w.fsm.critical());
}

#[test]
fn a_goal_the_fence_refuses_leaves_the_vehicle_holding_and_says_so() {
    let mut w = World::new();
    let air = Vector3::new(1.0, 0.0, 1.0);
    w.flying_guided(air);
    w.send(local_sp(0.0, 0.0, -1.0, POSITION_ONLY_MASK));
    assert_eq!(w.fsm.goal, Some(Vector3::new(0.0, 0.0, 1.0)));
    let r = w.send(local_sp(40.0, 0.0, -1.0, POSITION_ONLY_MASK));
    assert_eq!(w.fsm.goal, Some(air), "holds where it is");
    let t = texts(&r);
    assert!(
        t[0].contains("outside the fence") && t[0].ends_with("holding here"),
        "{t:?}"
    );
    // On the ground it stays there, and says that.
    let mut g = World::new();
    g.send(cmd(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0, 0.0, 1));
    g.send(cmd(MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 4.0, 0.0, 1));
    let t = texts(&g.send(local_sp(40.0, 0.0, -1.0, POSITION_ONLY_MASK)));
    assert!(t[0].ends_with("staying on the ground"), "{t:?}");
    assert_eq!(g.fsm.goal, None);
}

#[test]
fn setpoints_asking_for_velocity_or_a_yaw_rate_are_refused_not_half_flown() {
    let mut w = World::new();
    let air = Vector3::new(1.0, 0.0, 1.0);
    w.flying_guided(air);
    for mask in [0u16, 3576 & !(1 << 11), 3576 & !(1 << 4)] {
        let r = w.send(local_sp(0.0, 0.0, -1.0, mask));
        assert!(texts(&r)[0].contains("are flown"), "{mask}: {r:?}");
        assert_eq!(w.fsm.goal, Some(air), "{mask}");
    }
}

/// A setpoint with its yaw (type_mask 2552, yaw in radians clockwise from north) turns the
/// heading to fly; one that ignores the yaw keeps it; the echo carries both.
#[test]
fn a_setpoint_with_a_yaw_sets_the_heading() {
    let mut w = World::new();
    w.flying_guided(Vector3::new(1.0, 0.0, 1.0));
    let mut sp = local_sp(0.0, 0.0, -1.0, POSITION_YAW_MASK);
    if let Some(MavMessage::SET_POSITION_TARGET_LOCAL_NED(t)) = &mut sp.message {
        t.yaw = std::f32::consts::PI; // south
    }
    let r = w.send(sp);
    assert_eq!(w.fsm.goal, Some(Vector3::new(0.0, 0.0, 1.0)));
    assert!(
        (w.fsm.yaw + std::f64::consts::FRAC_PI_2).abs() < 1e-6,
        "{}",
        w.fsm.yaw
    );
    assert!(texts(&r).contains(&"heading 180°".to_string()), "{r:?}");
    let echo = r.iter().find_map(|x| match x {
        Reply::Msg(MavMessage::POSITION_TARGET_LOCAL_NED(t)) => Some(t.clone()),
        _ => None,
    });
    let echo = echo.expect("the goal echoed");
    assert_eq!(echo.type_mask.bits(), POSITION_YAW_MASK);
    assert!(
        (echo.yaw.abs() - std::f32::consts::PI).abs() < 1e-5,
        "south: {}",
        echo.yaw
    );
    w.send(local_sp(0.5, 0.0, -1.0, POSITION_ONLY_MASK));
    assert!(
        (w.fsm.yaw + std::f64::consts::FRAC_PI_2).abs() < 1e-6,
        "kept"
    );
    // A yaw that is not a number is refused, the goal with it.
    let mut bad = local_sp(0.0, 0.5, -1.0, POSITION_YAW_MASK);
    if let Some(MavMessage::SET_POSITION_TARGET_LOCAL_NED(t)) = &mut bad.message {
        t.yaw = f32::NAN;
    }
    assert!(texts(&w.send(bad))[0].contains("yaw is not a number"));
    // CONDITION_YAW, absolute and relative.
    let r = w.send(cmd(MavCmd::MAV_CMD_CONDITION_YAW, 90.0, 0.0, 0.0, 1));
    assert_eq!(acks(&r)[0].1, MavResult::MAV_RESULT_ACCEPTED);
    assert!(w.fsm.yaw.abs() < 1e-9, "east");
    let mut rel = cmd(MavCmd::MAV_CMD_CONDITION_YAW, 45.0, 0.0, 0.0, 1);
    if let Some(MavMessage::COMMAND_LONG(c)) = &mut rel.message {
        (c.param3, c.param4) = (-1.0, 1.0);
    }
    w.send(rel);
    assert!(
        (w.fsm.yaw - std::f64::consts::FRAC_PI_4).abs() < 1e-9,
        "north-east"
    );
}

#[test]
fn global_setpoints_and_do_reposition_become_local_goals() {
    let mut w = World::new();
    let air = Vector3::new(1.0, 0.0, 1.0);
    w.flying_guided(air);
    let (lat, lon) = local_to_global(&Vector3::new(-1.0, 2.0, 0.0));
    let r = w.send(frame(MavMessage::SET_POSITION_TARGET_GLOBAL_INT(
        SET_POSITION_TARGET_GLOBAL_INT_DATA {
            lat_int: (lat * 1e7).round() as i32,
            lon_int: (lon * 1e7).round() as i32,
            alt: 1.5,
            type_mask: PositionTargetTypemask::from_bits_truncate(POSITION_ONLY_MASK),
            target_system: 1,
            target_component: 1,
            coordinate_frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            ..Default::default()
        },
    )));
    let g = w.fsm.goal.unwrap();
    assert!(
        (g - Vector3::new(-1.0, 2.0, 1.5)).norm() < 0.02,
        "{g:?} {r:?}"
    );
    // MAVSDK's goto_location: DO_REPOSITION as COMMAND_INT, altitude above sea level, yaw NaN.
    let (lat, lon) = local_to_global(&Vector3::new(0.5, 0.5, 0.0));
    let repo = |yaw: f32, frame_: MavFrame| {
        frame(MavMessage::COMMAND_INT(COMMAND_INT_DATA {
            param2: 1.0,
            param4: yaw,
            x: (lat * 1e7).round() as i32,
            y: (lon * 1e7).round() as i32,
            z: (HOME_ALT_M + 2.0) as f32,
            command: MavCmd::MAV_CMD_DO_REPOSITION,
            target_system: 1,
            target_component: 1,
            frame: frame_,
            ..Default::default()
        }))
    };
    let r = w.send(repo(f32::NAN, MavFrame::MAV_FRAME_GLOBAL));
    assert_eq!(acks(&r)[0].1, MavResult::MAV_RESULT_ACCEPTED, "{r:?}");
    assert!((w.fsm.goal.unwrap() - Vector3::new(0.5, 0.5, 2.0)).norm() < 0.02);
    assert_eq!(w.fsm.yaw, 0.0, "NaN keeps the heading");
    // MAVSDK always sends a yaw: 0 is north, 90 east (marq's yaw π/2 and 0).
    for (deg, yaw) in [(0.0, std::f64::consts::FRAC_PI_2), (90.0, 0.0)] {
        let r = w.send(repo(deg, MavFrame::MAV_FRAME_GLOBAL));
        assert_eq!(acks(&r)[0].1, MavResult::MAV_RESULT_ACCEPTED, "{r:?}");
        assert!((w.fsm.yaw - yaw).abs() < 1e-9, "{deg}: {}", w.fsm.yaw);
    }
    let r = w.send(repo(f32::INFINITY, MavFrame::MAV_FRAME_GLOBAL));
    assert_eq!(acks(&r)[0].1, MavResult::MAV_RESULT_DENIED);
    assert!(texts(&r)[0].contains("heading"));
    let r = w.send(repo(f32::NAN, MavFrame::MAV_FRAME_LOCAL_NED));
    assert_eq!(acks(&r)[0].1, MavResult::MAV_RESULT_DENIED);
}

#[test]
fn the_identity_is_an_ardupilot_quadrotor_that_claims_what_it_does() {
    let w = World::new();
    let MavMessage::HEARTBEAT(h) = heartbeat(&w.snap) else {
        panic!()
    };
    assert_eq!(
        (h.autopilot, h.mavtype),
        (
            MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            MavType::MAV_TYPE_QUADROTOR
        )
    );
    let caps = autopilot_version().capabilities;
    for c in [
        MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT,
        MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
        MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT,
        MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2,
    ] {
        assert!(caps.contains(c), "{c:?}");
    }
    assert!(!caps.contains(MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_FTP));
}

#[test]
fn long_statustexts_go_out_in_mavlink2_chunks() {
    let one = statustext_payloads(Severity::Info, &"a".repeat(50), 7);
    assert_eq!(one.len(), 1);
    assert_eq!(&one[0][51..], &[0, 0, 0], "a text that fits is not chunked");
    let text = "goal refused: outside the fence (5 m, 0-3 m up): holding here";
    let two = statustext_payloads(Severity::Warning, text, 7);
    assert_eq!(two.len(), 2);
    let mut back = Vec::new();
    for (i, p) in two.iter().enumerate() {
        assert_eq!(
            (p[0], u16::from_le_bytes([p[51], p[52]]), p[53]),
            (4, 7, i as u8)
        );
        back.extend(p[1..51].iter().take_while(|&&b| b != 0));
    }
    assert_eq!(String::from_utf8(back).unwrap(), text);
    // Exactly two chunks' worth: a third, empty chunk terminates it.
    assert_eq!(
        statustext_payloads(Severity::Info, &"b".repeat(100), 1).len(),
        3
    );
    // Cut at character boundaries.
    let wide = statustext_payloads(Severity::Info, &"é".repeat(30), 1);
    assert!(wide.iter().all(|p| std::str::from_utf8(
        &p[1..51]
            .iter()
            .copied()
            .take_while(|&b| b != 0)
            .collect::<Vec<_>>()
    )
    .is_ok()));
}

#[test]
fn parameter_sets_from_a_gcs_are_due_to_be_saved() {
    let mut w = World::new();
    assert!(!w.params.take_dirty());
    w.send(frame(MavMessage::PARAM_SET(PARAM_SET_DATA {
        param_value: 0.7,
        target_system: 1,
        target_component: 1,
        param_id: "SER_W".into(),
        param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
    })));
    assert!(w.params.take_dirty());
}

fn mission_item(seq: u16, command: MavCmd, enu: [f64; 3], p1: f32) -> MISSION_ITEM_INT_DATA {
    let (lat, lon) = local_to_global(&Vector3::new(enu[0], enu[1], 0.0));
    MISSION_ITEM_INT_DATA {
        param1: p1,
        x: (lat * 1e7).round() as i32,
        y: (lon * 1e7).round() as i32,
        z: enu[2] as f32,
        seq,
        command,
        target_system: 1,
        target_component: 1,
        frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
        autocontinue: 1,
        ..Default::default()
    }
}

fn mission_count(count: u16) -> Frame {
    frame(MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count,
        target_system: 1,
        target_component: 1,
    }))
}

fn three_waypoint_mission() -> Vec<MISSION_ITEM_INT_DATA> {
    vec![
        mission_item(0, MavCmd::MAV_CMD_NAV_WAYPOINT, [0.0; 3], 0.0),
        mission_item(1, MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0, 0.0, 1.0], 0.0),
        mission_item(2, MavCmd::MAV_CMD_NAV_WAYPOINT, [1.0, 0.0, 1.0], 0.0),
        mission_item(3, MavCmd::MAV_CMD_NAV_WAYPOINT, [1.0, 1.0, 1.0], 0.0),
        mission_item(4, MavCmd::MAV_CMD_NAV_WAYPOINT, [0.0, 1.0, 1.0], 0.0),
        mission_item(5, MavCmd::MAV_CMD_NAV_LAND, [0.0; 3], 0.0),
    ]
}

/// Upload as QGroundControl does; returns every reply.
fn upload(w: &mut World, items: &[MISSION_ITEM_INT_DATA]) -> Vec<Reply> {
    let mut all = w.send(mission_count(items.len() as u16));
    for it in items {
        all.extend(w.send(frame(MavMessage::MISSION_ITEM_INT(it.clone()))));
    }
    all
}

fn mission_acks(r: &[Reply]) -> Vec<MavMissionResult> {
    r.iter()
        .filter_map(|x| match x {
            Reply::Msg(MavMessage::MISSION_ACK(a)) => Some(a.mavtype),
            _ => None,
        })
        .collect()
}

#[test]
fn a_mission_uploads_item_by_item_and_downloads_as_it_went_up() {
    let mut w = World::new();
    let items = three_waypoint_mission();
    let r = upload(&mut w, &items);
    let requested: Vec<u16> = r
        .iter()
        .filter_map(|x| match x {
            Reply::Msg(MavMessage::MISSION_REQUEST_INT(q)) => Some(q.seq),
            _ => None,
        })
        .collect();
    assert_eq!(requested, [0, 1, 2, 3, 4, 5]);
    assert_eq!(mission_acks(&r), [MavMissionResult::MAV_MISSION_ACCEPTED]);
    assert_eq!(w.fsm.mission.len(), 6);
    // Download: the count (home included), then each item on request.
    let r = w.send(frame(MavMessage::MISSION_REQUEST_LIST(
        MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
        },
    )));
    assert!(
        matches!(&r[0], Reply::Raw(id, _, p) if *id == MISSION_COUNT_DATA::ID && p[..2] == [6, 0])
    );
    for seq in 1..6u16 {
        let r = w.send(frame(MavMessage::MISSION_REQUEST_INT(
            MISSION_REQUEST_INT_DATA {
                seq,
                target_system: 1,
                target_component: 1,
            },
        )));
        let Reply::Msg(MavMessage::MISSION_ITEM_INT(it)) = &r[0] else {
            panic!("{r:?}")
        };
        let sent = &items[seq as usize];
        assert_eq!(
            (it.seq, it.command, it.x, it.y, it.z),
            (seq, sent.command, sent.x, sent.y, sent.z)
        );
    }
    let r = w.send(frame(MavMessage::MISSION_REQUEST_INT(
        MISSION_REQUEST_INT_DATA {
            seq: 6,
            target_system: 1,
            target_component: 1,
        },
    )));
    assert_eq!(
        mission_acks(&r),
        [MavMissionResult::MAV_MISSION_INVALID_SEQUENCE]
    );
    // Set current, then clear.
    let r = w.send(frame(MavMessage::MISSION_SET_CURRENT(
        MISSION_SET_CURRENT_DATA {
            seq: 3,
            target_system: 1,
            target_component: 1,
        },
    )));
    assert!(matches!(&r[0], Reply::Raw(id, _, p) if *id == MISSION_CURRENT_DATA::ID && p[0] == 3));
    let r = w.send(frame(MavMessage::MISSION_CLEAR_ALL(
        MISSION_CLEAR_ALL_DATA {
            target_system: 1,
            target_component: 1,
        },
    )));
    assert_eq!(mission_acks(&r), [MavMissionResult::MAV_MISSION_ACCEPTED]);
    assert!(w.fsm.mission.is_empty());
}

#[test]
fn a_bad_item_refuses_the_whole_mission_and_keeps_the_one_on_board() {
    let mut w = World::new();
    upload(&mut w, &three_waypoint_mission());
    let before = w.fsm.mission.clone();
    let mut bad = three_waypoint_mission();
    bad[3] = mission_item(3, MavCmd::MAV_CMD_NAV_WAYPOINT, [30.0, 0.0, 1.0], 0.0);
    let r = upload(&mut w, &bad);
    assert_eq!(mission_acks(&r), [MavMissionResult::MAV_MISSION_DENIED]);
    let t = texts(&r);
    assert!(
        t.iter()
            .any(|t| t.contains("item 3") && t.contains("fence")),
        "{t:?}"
    );
    assert_eq!(w.fsm.mission, before);
    assert!(w.fsm.mission.upload.is_none());
    // The rest of that upload is ignored, with a word.
    assert!(texts(&r).iter().any(|t| t.contains("no upload under way")));
}

#[test]
fn a_gcs_answering_with_float_items_is_asked_with_mission_request() {
    let mut w = World::new();
    let r = w.send(mission_count(2));
    assert!(matches!(
        r[0],
        Reply::Msg(MavMessage::MISSION_REQUEST_INT(_))
    ));
    let float = |seq: u16, command, z: f32| {
        let (lat, lon) = local_to_global(&Vector3::zeros());
        frame(MavMessage::MISSION_ITEM(MISSION_ITEM_DATA {
            x: lat as f32,
            y: lon as f32,
            z,
            seq,
            command,
            target_system: 1,
            target_component: 1,
            frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            ..Default::default()
        }))
    };
    let r = w.send(float(0, MavCmd::MAV_CMD_NAV_WAYPOINT, 0.0));
    assert!(
        matches!(&r[0], Reply::Msg(MavMessage::MISSION_REQUEST(q)) if q.seq == 1),
        "{r:?}"
    );
    let r = w.send(float(1, MavCmd::MAV_CMD_NAV_TAKEOFF, 1.0));
    assert_eq!(mission_acks(&r), [MavMissionResult::MAV_MISSION_ACCEPTED]);
    assert_eq!(w.fsm.mission.len(), 2);
}

#[test]
fn fence_and_rally_transfers_are_not_taken_for_missions() {
    let mut w = World::new();
    upload(&mut w, &three_waypoint_mission());
    // MISSION_COUNT with the mission_type extension byte = 1 (fence).
    let mut bytes = Vec::new();
    Encoder::new(255, 190, None).encode_payload(
        MISSION_COUNT_DATA::ID,
        MISSION_COUNT_DATA::EXTRA_CRC,
        &[3, 0, 1, 1, 1],
        &mut bytes,
    );
    let f = Decoder::new(true, None).decode(&bytes).unwrap().remove(0);
    let r = w.send(f);
    assert!(
        matches!(&r[..], [Reply::Text(..), Reply::Raw(id, _, p)] if *id == MISSION_ACK_DATA::ID && p[2..] == [MavMissionResult::MAV_MISSION_UNSUPPORTED as u8, 1]),
        "{r:?}"
    );
    assert_eq!(w.fsm.mission.len(), 6, "the mission is untouched");
}

#[test]
fn a_stalled_upload_is_asked_again_then_cancelled() {
    let mut w = World::new();
    w.send(mission_count(3));
    let mut asks = 0;
    let mut cancelled = false;
    for t in 1..=6 {
        for r in mission_events(&mut w.fsm, &w.params, t as f64) {
            match r {
                Reply::Msg(MavMessage::MISSION_REQUEST_INT(q)) if q.seq == 0 => asks += 1,
                Reply::Msg(MavMessage::MISSION_ACK(a)) => {
                    cancelled = a.mavtype == MavMissionResult::MAV_MISSION_OPERATION_CANCELLED
                }
                _ => {}
            }
        }
    }
    assert_eq!((asks, cancelled), (4, true));
    assert!(w.fsm.mission.upload.is_none());
}

#[test]
fn mavproxys_guided_waypoint_is_a_goal() {
    let mut w = World::new();
    w.flying_guided(Vector3::new(0.0, 0.0, 1.0));
    let mut it = mission_item(0, MavCmd::MAV_CMD_NAV_WAYPOINT, [1.0, 1.0, 1.2], 0.0);
    it.current = 2;
    let r = w.send(frame(MavMessage::MISSION_ITEM_INT(it)));
    assert_eq!(mission_acks(&r), [MavMissionResult::MAV_MISSION_ACCEPTED]);
    assert!((w.fsm.goal.unwrap() - Vector3::new(1.0, 1.0, 1.2)).norm() < 0.02);
}

#[test]
fn chunked_statustext_keeps_its_id_on_the_wire() {
    let p = statustext_payloads(Severity::Info, &"z".repeat(60), 9);
    let mut bytes = Vec::new();
    Encoder::new(1, 1, None).encode_payload(
        STATUSTEXT_DATA::ID,
        STATUSTEXT_DATA::EXTRA_CRC,
        &p[0],
        &mut bytes,
    );
    let f = Decoder::new(true, None).decode(&bytes).unwrap().remove(0);
    // MAVLink 2 trims the trailing zeros (id high byte, chunk_seq 0): a receiver zero-extends.
    assert_eq!(f.payload.len(), 52);
    assert_eq!((f.payload[0], f.payload[51]), (Severity::Info as u8, 9));
    assert!(matches!(f.message, Some(MavMessage::STATUSTEXT(_))));
}
