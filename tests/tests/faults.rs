//! Faults and bad input over real processes: refusals leave the state alone and say why, bad
//! datagrams are counted and dropped, the sim link and the GCS link fail safe, signing keeps
//! unsigned commands out, and the autopilot still converges with 10% HIL packet loss.

use marq_e2e::*;
use mavlink::dialects::common::*;
use nalgebra::Vector3;
use std::time::{Duration, Instant};

const T: Duration = Duration::from_secs(20);

fn start(tag: &str) -> Sil {
    let mut sil = Sil::start(
        tag,
        SilOpts {
            start: Some("2,0,0".into()),
            ..Default::default()
        },
    );
    sil.gcs.connect(T);
    sil
}

fn sys_status(gcs: &mut Gcs) -> SYS_STATUS_DATA {
    match gcs.wait_for(T, |m| matches!(m, MavMessage::SYS_STATUS(_))) {
        Some(MavMessage::SYS_STATUS(s)) => s,
        _ => panic!("no SYS_STATUS"),
    }
}

fn target(gcs: &mut Gcs) -> Vector3<f64> {
    match gcs.wait_for(T, |m| matches!(m, MavMessage::POSITION_TARGET_LOCAL_NED(_))) {
        Some(MavMessage::POSITION_TARGET_LOCAL_NED(t)) => {
            autopilot::frames::ned_to_enu(&Vector3::new(t.x as f64, t.y as f64, t.z as f64))
        }
        _ => panic!("no POSITION_TARGET_LOCAL_NED"),
    }
}

#[test]
fn bad_setpoints_params_and_foreign_commands_are_refused_and_change_nothing() {
    let mut sil = start("refusals");
    let g = &mut sil.gcs;
    assert_eq!(g.arm(), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(g.set_mode(4), Some(MavResult::MAV_RESULT_ACCEPTED));
    let goal = Vector3::new(1.5, 0.0, 0.5);
    g.goal(goal);
    assert!((target(g) - goal).norm() < 1e-6);
    // Another system's setpoint changes nothing.
    g.setpoint(0.0, 0.0, -1.0, 3576, 42);
    assert!(g.wait_text(T, "system 42").is_some());
    g.inbox.clear();
    assert!((target(g) - goal).norm() < 1e-6, "goal unchanged");
    // NaN, infinite, out of the fence, a mask that is not position only: refused, and the vehicle
    // holds where it is rather than fly on toward a goal the operator no longer wants.
    g.setpoint(f32::NAN, 0.0, -1.0, 3576, 1);
    assert!(g.wait_text(T, "not a finite").is_some());
    g.setpoint(0.0, f32::INFINITY, -1.0, 3576, 1);
    g.setpoint(0.0, 80.0, -1.0, 3576, 1);
    assert!(g.wait_text(T, "outside the fence").is_some());
    g.setpoint(0.0, 0.0, -1.0, 3576 | 7, 1);
    assert!(g.wait_text(T, "ignores the position").is_some());
    g.inbox.clear();
    let held = target(g);
    let here = g.wait_position(T, |_| true).expect("a position");
    assert!(
        (held - here).norm() < 0.1,
        "holding at {held:?}, vehicle at {here:?}"
    );
    // SER_W outside [0, 1] and NaN: the echo carries the unchanged value.
    assert_eq!(g.param_set("SER_W", 0.25), Some(0.25));
    assert_eq!(g.param_set("SER_W", 1.5), Some(0.25));
    assert!(g.wait_text(T, "SER_W refused").is_some());
    assert_eq!(g.param_set("SER_W", f32::NAN), Some(0.25));
    // Unknown parameter: no PARAM_VALUE, a STATUSTEXT.
    g.send(&MavMessage::PARAM_SET(PARAM_SET_DATA {
        param_value: 1.0,
        target_system: 1,
        target_component: 1,
        param_id: "NO_SUCH_PARAM".into(),
        param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
    }));
    assert!(g.wait_text(T, "unknown parameter NO_SUCH_PARAM").is_some());
    // A command for system 7: not ours, no ACK, nothing happens.
    g.inbox.clear();
    let r = g.command(
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [0.0, 21196.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        7,
    );
    assert_eq!(r, None);
    assert!(g.wait_heartbeat(T, armed).is_some(), "still armed");
    // Unknown commands: UNSUPPORTED, also for an id the dialect cannot name.
    assert_eq!(
        g.command(MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, [0.0; 7], 1),
        Some(MavResult::MAV_RESULT_UNSUPPORTED)
    );
    let mut payload = [0u8; 33];
    payload[28..30].copy_from_slice(&31999u16.to_le_bytes());
    payload[30] = 1;
    let mut bytes = Vec::new();
    autopilot::link::Encoder::new(255, 190, None).encode_payload(
        76,
        <COMMAND_LONG_DATA as mavlink::MessageData>::EXTRA_CRC,
        &payload,
        &mut bytes,
    );
    g.send_bytes(&bytes);
    let deadline = Instant::now() + T;
    while !g.raw_acks.contains(&(31999, 3)) {
        assert!(
            Instant::now() < deadline,
            "no UNSUPPORTED ack for command 31999"
        );
        g.pump();
    }
    // Bad modes and negative takeoff altitudes are denied (NaN or 0 means PILOT_TKOFF_ALT).
    assert_eq!(g.set_mode(77), Some(MavResult::MAV_RESULT_DENIED));
    assert_eq!(
        g.command(
            MavCmd::MAV_CMD_NAV_TAKEOFF,
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0],
            1
        ),
        Some(MavResult::MAV_RESULT_DENIED)
    );
    // No mission uploaded: the count is 1, home alone (ArduPilot's numbering).
    g.send(&MavMessage::MISSION_REQUEST_LIST(
        MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
        },
    ));
    match g.wait_for(T, |m| matches!(m, MavMessage::MISSION_COUNT(_))) {
        Some(MavMessage::MISSION_COUNT(c)) => assert_eq!(c.count, 1),
        _ => panic!("no MISSION_COUNT"),
    }
    assert!(sil.alive());
}

#[test]
fn garbage_truncated_oversized_datagrams_are_counted_and_dropped() {
    let mut sil = start("garbage");
    let g = &mut sil.gcs;
    let before = sys_status(g).errors_comm;
    let mut valid = Vec::new();
    autopilot::link::Encoder::new(255, 190, None).encode(
        &MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
        }),
        &mut valid,
    );
    g.send_bytes(b"hello, drone");
    g.send_bytes(&valid[..valid.len() - 3]);
    g.send_bytes(&vec![0xFD; 5000]);
    let mut junk_tail = valid.clone();
    junk_tail.extend_from_slice(&[1, 2, 3]);
    g.send_bytes(&junk_tail);
    let deadline = Instant::now() + T;
    loop {
        let s = sys_status(g);
        if s.errors_comm >= before + 4 {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "errors_comm stuck at {}",
            s.errors_comm
        );
    }
    assert!(g.wait_text(T, "GCS drop").is_some());
    // The junk-tailed copy did not run: no PARAM_VALUE arrived for it.
    g.inbox.clear();
    g.pump();
    assert!(!g
        .inbox
        .iter()
        .any(|m| matches!(m, MavMessage::PARAM_VALUE(_))));
    assert!(sil.alive());
}

#[test]
fn sim_loss_is_reported_and_a_restarted_sim_reconnects() {
    let mut sil = start("simloss");
    assert_eq!(sil.gcs.arm(), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(sil.gcs.takeoff(1.0), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert!(sil.gcs.wait_position(T, |p| p.z > 0.5).is_some());
    sil.sim.kill();
    assert!(
        sil.gcs.wait_text(T, "sim link lost").is_some(),
        "{}",
        sil.logs()
    );
    let h = sil
        .gcs
        .wait_heartbeat(T, |h| h.system_status == MavState::MAV_STATE_CRITICAL);
    assert!(h.is_some(), "heartbeat says CRITICAL");
    // A new sim on the same port: the autopilot finds it and starts over on the ground.
    sil.sim = Proc::spawn(
        "sim",
        &[
            "--listen".into(),
            sil.sim_addr.to_string(),
            "--start".into(),
            "2,0,0".into(),
        ],
    );
    assert!(
        sil.gcs.wait_text(T, "sim link back").is_some(),
        "{}",
        sil.logs()
    );
    let h = sil.gcs.wait_heartbeat(T, |h| {
        h.system_status == MavState::MAV_STATE_STANDBY && !armed(h)
    });
    assert!(h.is_some());
    assert_eq!(sil.gcs.arm(), Some(MavResult::MAV_RESULT_ACCEPTED));
}

#[test]
fn gcs_heartbeat_loss_while_flying_a_goal_holds_then_lands() {
    let mut sil = start("gcsloss");
    let g = &mut sil.gcs;
    assert_eq!(g.param_set("FS_GCS_TMO", 0.5), Some(0.5));
    assert_eq!(g.param_set("FS_LAND_TMO", 1.0), Some(1.0));
    assert_eq!(g.arm(), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(g.set_mode(4), Some(MavResult::MAV_RESULT_ACCEPTED));
    g.goal(Vector3::new(1.0, 0.0, 1.0));
    assert!(g.wait_position(T, |p| p.z > 0.3).is_some());
    g.heartbeats = false;
    assert!(g.wait_text(T, "GCS heartbeat lost: holding").is_some());
    let h = g.wait_heartbeat(T, |h| h.custom_mode == 5);
    assert!(h.is_some(), "LOITER");
    assert!(g.wait_text(T, "GCS heartbeat lost: landing").is_some());
    assert!(g
        .wait_heartbeat(Duration::from_secs(60), |h| !armed(h))
        .is_some());
    assert!(g.wait_text(T, "landed, disarmed").is_some());
}

#[test]
fn signing_refuses_unsigned_commands_and_accepts_signed_ones() {
    let key = [0x5a; 32];
    let mut sil = Sil::start(
        "signing",
        SilOpts {
            signing_key: Some(key),
            ..Default::default()
        },
    );
    sil.gcs.connect(T);
    // An unsigned ground station on the same port: its arm never gets through.
    let sock = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut rogue = Gcs::new(sock, None);
    rogue.autopilot = sil.gcs.autopilot;
    rogue.heartbeats = false;
    rogue.send(&MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: 1.0,
        command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    }));
    assert!(rogue
        .wait_for(Duration::from_secs(1), |m| matches!(
            m,
            MavMessage::COMMAND_ACK(_)
        ))
        .is_none());
    let deadline = Instant::now() + T;
    while sys_status(&mut sil.gcs).errors_count3 == 0 {
        assert!(Instant::now() < deadline, "unsigned frames never counted");
    }
    assert!(!armed(&sil.gcs.next_heartbeat(T).unwrap()));
    assert_eq!(sil.gcs.arm(), Some(MavResult::MAV_RESULT_ACCEPTED));
}

#[test]
fn ten_percent_packet_loss_still_converges() {
    let mut sil = Sil::start(
        "loss",
        SilOpts {
            start: Some("0,0,0".into()),
            realtime: true,
            loss: Some(0.1),
            latency_ms: Some(2),
            ..Default::default()
        },
    );
    let g = &mut sil.gcs;
    g.connect(T);
    assert_eq!(g.arm(), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(g.set_mode(4), Some(MavResult::MAV_RESULT_ACCEPTED));
    let goal = Vector3::new(0.1, 0.0, 0.3);
    g.goal(goal);
    let hit = g.wait_position(Duration::from_secs(40), |p| (p - goal).norm() < 0.05);
    assert!(hit.is_some(), "{}", sil.logs());
}

#[test]
fn sigterm_stops_cleanly_and_the_tlog_keeps_the_last_exchange() {
    let mut sil = start("sigterm");
    // A parameter set and its echo, then SIGTERM at once: the tlog writer flushes only twice a
    // second, so a process that died on the signal would lose exactly this exchange.
    assert_eq!(sil.gcs.param_set("SER_W", 0.73), Some(0.73));
    let pid = sil.autopilot.child.id().to_string();
    let sent = std::process::Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .expect("kill(1)");
    assert!(sent.success());
    let end = Instant::now() + Duration::from_secs(5);
    let status = loop {
        if let Ok(Some(s)) = sil.autopilot.child.try_wait() {
            break s;
        }
        assert!(Instant::now() < end, "still running 5 s after SIGTERM");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success(), "exit {status:?}\n{}", sil.logs());
    let file = std::fs::read_dir(sil.dir.join("tlog"))
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.extension().is_some_and(|x| x == "tlog"))
        .expect("a tlog file");
    let records = autopilot::tlog::read_records(&std::fs::read(&file).unwrap()).unwrap();
    let mut dec = autopilot::link::Decoder::new(true, None);
    let (mut set, mut echo) = (false, false);
    for r in &records {
        for f in dec.decode(&r.frame).unwrap_or_default() {
            match f.message {
                Some(MavMessage::PARAM_SET(p)) if (p.param_value - 0.73).abs() < 1e-6 => set = true,
                Some(MavMessage::PARAM_VALUE(p)) if (p.param_value - 0.73).abs() < 1e-6 => {
                    echo = true
                }
                _ => {}
            }
        }
    }
    assert!(
        set && echo,
        "PARAM_SET logged {set}, PARAM_VALUE logged {echo} ({} records)",
        records.len()
    );
}

/// `msg` encoded by the station's identity with the payload bytes at `patch` replaced: a
/// CRC-valid frame carrying values the dialect does not define.
fn patched(msg: &MavMessage, patch: &[(usize, u8)]) -> Vec<u8> {
    let mut bytes = Vec::new();
    let mut enc = autopilot::link::Encoder::new(255, 190, None);
    enc.encode(msg, &mut bytes);
    let frame = autopilot::link::Decoder::new(true, None)
        .decode(&bytes)
        .unwrap()
        .remove(0);
    let mut payload = frame.payload.clone();
    for &(i, b) in patch {
        if payload.len() <= i {
            payload.resize(i + 1, 0);
        }
        payload[i] = b;
    }
    let crc = <MavMessage as mavlink::Message>::extra_crc(frame.msgid);
    let mut out = Vec::new();
    enc.encode_payload(frame.msgid, crc, &payload, &mut out);
    out
}

/// The hostile values a fuzzer sends, each a field the dialect cannot name: every one addressed
/// to the vehicle is answered with the right reason, and the time each answer took is printed.
#[test]
fn values_the_dialect_cannot_name_are_each_answered_with_the_reason() {
    let mut sil = start("hostile");
    let g = &mut sil.gcs;
    assert_eq!(g.arm(), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(g.set_mode(4), Some(MavResult::MAV_RESULT_ACCEPTED));
    let setpoint = MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        z: -1.0,
        type_mask: PositionTargetTypemask::from_bits_truncate(3576),
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    });
    let command_int = MavMessage::COMMAND_INT(COMMAND_INT_DATA {
        command: MavCmd::MAV_CMD_DO_REPOSITION,
        frame: MavFrame::MAV_FRAME_GLOBAL,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    });
    let param = MavMessage::PARAM_SET(PARAM_SET_DATA {
        param_value: 0.9,
        target_system: 1,
        target_component: 1,
        param_id: "SER_W".into(),
        param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
    });
    let item = MavMessage::MISSION_ITEM_INT(MISSION_ITEM_INT_DATA {
        command: MavCmd::MAV_CMD_NAV_WAYPOINT,
        frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    });
    let count = MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        count: 2,
        target_system: 1,
        target_component: 1,
    });
    let [c1, c2] = 31337u16.to_le_bytes();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "setpoint frame 200",
            patched(&setpoint, &[(52, 200)]),
            "frame 200 unknown",
        ),
        (
            "setpoint frame 255",
            patched(&setpoint, &[(52, 255)]),
            "frame 255 unknown",
        ),
        (
            "COMMAND_INT frame 200",
            patched(&command_int, &[(32, 200)]),
            "command 192 refused: frame 200 unknown",
        ),
        (
            "COMMAND_INT command 31337",
            patched(&command_int, &[(28, c1), (29, c2)]),
            "command 31337 not supported",
        ),
        (
            "COMMAND_INT command 65535",
            patched(&command_int, &[(28, 255), (29, 255)]),
            "command 65535 not supported",
        ),
        (
            "PARAM_SET param_type 0",
            patched(&param, &[(22, 0)]),
            "param_type 0 unknown",
        ),
        (
            "PARAM_SET param_type 99",
            patched(&param, &[(22, 99)]),
            "param_type 99 unknown",
        ),
    ];
    for (what, bytes, reason) in cases {
        g.statustexts.clear();
        g.inbox.clear();
        let t0 = Instant::now();
        g.send_bytes(&bytes);
        let said = g.wait_text(T, reason);
        println!(
            "{what}: answered in {:.0} ms",
            t0.elapsed().as_secs_f64() * 1000.0
        );
        assert!(
            said.is_some(),
            "{what}: no \"{reason}\" in {:?}",
            g.statustexts
        );
        if what.starts_with("COMMAND_INT") {
            let ack = g.wait_for(T, |m| matches!(m, MavMessage::COMMAND_ACK(_)));
            let ack = g.raw_acks.last().copied().or(match ack {
                Some(MavMessage::COMMAND_ACK(a)) => Some((a.command as u16, a.result as u8)),
                _ => None,
            });
            let want = if what.contains("frame") { 2 } else { 3 };
            assert_eq!(ack.map(|a| a.1), Some(want), "{what}: {ack:?}");
        }
        if what.starts_with("PARAM_SET") {
            let echo = g.wait_for(T, |m| matches!(m, MavMessage::PARAM_VALUE(_)));
            assert!(
                matches!(&echo, Some(MavMessage::PARAM_VALUE(v)) if v.param_value == 0.5),
                "{what}: the unchanged value echoed, got {echo:?}"
            );
        }
    }
    // A mission item with frame 250 ends its upload as an unsupported frame.
    g.send(&count);
    assert!(g
        .wait_for(T, |m| matches!(m, MavMessage::MISSION_REQUEST_INT(_)))
        .is_some());
    g.send_bytes(&patched(&item, &[(34, 250)]));
    let ack = g.wait_for(T, |m| matches!(m, MavMessage::MISSION_ACK(_)));
    assert!(
        matches!(&ack, Some(MavMessage::MISSION_ACK(a))
            if a.mavtype == MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME && a.target_system == 255),
        "{ack:?}"
    );
    assert!(g.wait_text(T, "item 0 frame 250 unknown").is_some());
    assert!(sil.alive());
}

/// Two ground stations on the link (a script beside QGroundControl): each gets the acks of its
/// own commands, addressed to it, and can tell the other's apart.
#[test]
fn two_stations_each_get_their_own_acks() {
    let second = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let second_addr = second.local_addr().unwrap();
    let mut sil = Sil::start(
        "two-stations",
        SilOpts {
            start: Some("2,0,0".into()),
            autopilot_args: vec!["--gcs".into(), format!("udpout:{second_addr}")],
            ..Default::default()
        },
    );
    sil.gcs.connect(T);
    let mut qgc = Gcs::with_id(second, None, (254, 191));
    qgc.connect(T);
    assert_eq!(sil.gcs.arm(), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(qgc.set_mode(4), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(
        sil.gcs.command(
            MavCmd::MAV_CMD_REQUEST_MESSAGE,
            [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            1
        ),
        Some(MavResult::MAV_RESULT_ACCEPTED)
    );
    qgc.idle(Duration::from_millis(300));
    sil.gcs.idle(Duration::from_millis(300));
    // Each saw the other's acks on the shared link, addressed to the other.
    let arm = MavCmd::MAV_CMD_COMPONENT_ARM_DISARM as u16;
    let mode = MavCmd::MAV_CMD_DO_SET_MODE as u16;
    assert!(
        qgc.foreign_acks
            .iter()
            .any(|a| a.0 == arm && a.2 == (255, 190)),
        "{:?}",
        qgc.foreign_acks
    );
    assert!(
        sil.gcs
            .foreign_acks
            .iter()
            .any(|a| a.0 == mode && a.2 == (254, 191)),
        "{:?}",
        sil.gcs.foreign_acks
    );
    assert!(!qgc.foreign_acks.iter().any(|a| a.2 == (254, 191)));
    assert!(!sil.gcs.foreign_acks.iter().any(|a| a.2 == (255, 190)));
}
