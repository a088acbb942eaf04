//! What keeps a vehicle from flying on or away, over real processes: the sim's motor watchdog when
//! the autopilot dies, the HIL link that stays with the live autopilot, the floor and the fence in
//! a wind no hold can fight, and the commanded heading held in LOITER.

use marq_e2e::*;
use mavlink::dialects::common::*;
use nalgebra::Vector3;
use std::time::{Duration, Instant};

const T: Duration = Duration::from_secs(30);

/// The sim in real time with a wind endpoint, hovering at 1 m above `start` in LOITER.
fn hovering(tag: &str, realtime: bool, start: &str) -> (Sil, std::net::SocketAddr) {
    let wind: std::net::SocketAddr = format!("127.0.0.1:{}", free_port()).parse().unwrap();
    let mut sil = Sil::start(
        tag,
        SilOpts {
            start: Some(start.into()),
            realtime,
            sim_args: vec!["--gcs-listen".into(), wind.to_string()],
            ..Default::default()
        },
    );
    let g = &mut sil.gcs;
    g.connect(T);
    assert_eq!(g.arm(), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(g.takeoff(1.0), Some(MavResult::MAV_RESULT_ACCEPTED));
    let up = g.wait_position(Duration::from_secs(60), |p| p.z > 0.95);
    assert!(up.is_some(), "never took off\n{}", sil.logs());
    (sil, wind)
}

/// The numbers after `key` in the first line of `text` containing `line`.
fn number_after(text: &str, line: &str, key: &str) -> Option<f64> {
    let l = text.lines().find(|l| l.contains(line))?;
    let rest = &l[l.find(key)? + key.len()..];
    let num: String = rest
        .trim_start()
        .chars()
        .take_while(|c| c.is_ascii_digit() || *c == '.')
        .collect();
    num.parse().ok()
}

/// kill -9 of the autopilot in flight: the sim stops the motors within half a second of vehicle
/// time of the last command, and the vehicle falls to the floor (a new autopilot finds it there).
#[test]
fn the_motors_stop_when_the_autopilot_dies_in_flight() {
    let (mut sil, _) = hovering("watchdog", true, "0,0,0");
    let last_seen = sil.gcs.sim_ms().expect("telemetry") as f64 / 1000.0;
    sil.autopilot.kill();
    let deadline = Instant::now() + T;
    while !sil.sim.stderr().contains("motors stopped") {
        assert!(Instant::now() < deadline, "no watchdog\n{}", sil.logs());
        std::thread::sleep(Duration::from_millis(50));
    }
    let log = sil.sim.stderr();
    let last = number_after(&log, "motors stopped", "the last at").unwrap();
    let stopped = number_after(&log, "motors stopped", "motors stopped at").unwrap();
    assert!(
        last >= last_seen,
        "the last command ({last} s) is the dead autopilot's, after the telemetry it sent ({last_seen} s)"
    );
    assert!(
        stopped - last <= 0.5,
        "motors stopped {:.3} s of vehicle time after the last command\n{log}",
        stopped - last
    );
    // A new autopilot takes the link over once the dead one has been silent, and sees the
    // vehicle on the floor.
    let gcs = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = gcs.local_addr().unwrap();
    sil.autopilot = Proc::spawn(
        "autopilot",
        &[
            "--sim".into(),
            sil.sim_addr.to_string(),
            "--gcs".into(),
            format!("udpout:{addr}"),
            "--gcs-listen".into(),
            "127.0.0.1:0".into(),
            "--policy".into(),
            "p-controller".into(),
        ],
    );
    let mut g = Gcs::new(gcs, None);
    g.connect(T);
    let down = g.wait_position(T, |p| p.z < 0.01);
    assert!(down.is_some(), "not on the floor\n{}", sil.logs());
}

/// A socket that claims to be the autopilot (HEARTBEAT as 1/1) and commands zero motors changes
/// nothing while the live autopilot flies: the hover holds.
#[test]
fn a_foreign_heartbeat_as_the_autopilot_does_not_take_the_motors() {
    let (mut sil, _) = hovering("rogue", true, "0,0,0");
    let rogue = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut enc = autopilot::link::Encoder::new(1, 1, None);
    let mut send = |m: &MavMessage| {
        let mut out = Vec::new();
        enc.encode(m, &mut out);
        let _ = rogue.send_to(&out, sil.sim_addr);
    };
    let heartbeat = autopilot::hilmsg::heartbeat(false, 0);
    let mut lowest: f64 = f64::INFINITY;
    let end = Instant::now() + Duration::from_secs(3);
    while Instant::now() < end {
        send(&heartbeat);
        send(&autopilot::hilmsg::actuator_message(
            0, &[0.0; 4], 1.0, false,
        ));
        sil.gcs.pump();
        if let Some(p) = sil.gcs.wait_position(Duration::from_millis(5), |_| true) {
            lowest = lowest.min(p.z);
        }
    }
    assert!(
        lowest > 0.9,
        "the hover dropped to {lowest} m\n{}",
        sil.logs()
    );
    assert!(sil.sim.stderr().contains("ignored"), "{}", sil.logs());
    assert!(sil.alive());
}

/// The trajectory the autopilot recorded while armed: (t, position) per control period.
fn flown(sil: &Sil) -> Vec<(f64, Vector3<f64>, bool)> {
    read_csv(&sil.dir.join("trajectory.csv"))
        .iter()
        .map(|r| (r[0], Vector3::new(r[1], r[2], r[3]), r[11] == 1.0))
        .collect()
}

/// SIM_WIND_X/Y 0.3 N and Z −0.3 N on a hovering vehicle: more than it can fight. From a hover at
/// home it must end disarmed on the floor within FS_LAND_TMO + 5 s of a breach and never more than
/// a metre past the fence after it: with the default fence it is on the floor before it gets there,
/// with a 2 m fence the breach comes in the air. Hovering 0.76 m inside the fence, the wind carries
/// it across at 3 m/s, and what the rules can do is bring it down within a metre and a half (the
/// limit docs/ground-control.md states).
#[test]
fn a_wind_no_hold_can_fight_ends_disarmed_on_the_floor_near_the_fence() {
    for (start, fence, most_past) in [
        ("0,0,0", 5.0f32, 1.0),
        ("0,0,0", 2.0, 1.0),
        ("3,3,0", 5.0, 1.5),
    ] {
        // In real time, so the three components are set within milliseconds of vehicle time.
        let (mut sil, wind) = hovering(&format!("gale-{fence}"), true, start);
        let g = &mut sil.gcs;
        assert_eq!(g.param_set("FENCE_RAD", fence), Some(fence));
        let tmo = g.param_set("FS_LAND_TMO", 10.0).unwrap() as f64;
        let mut air = Gcs::bind_loopback(None).unwrap();
        air.autopilot = Some(wind);
        for (name, v) in [
            ("SIM_WIND_X", 0.3),
            ("SIM_WIND_Y", 0.3),
            ("SIM_WIND_Z", -0.3),
        ] {
            assert_eq!(air.param_set_to(name, v, (1, 200)), Some(v), "{name}");
        }
        let g = &mut sil.gcs;
        let disarmed = g.wait_heartbeat(Duration::from_secs(120), |h| !armed(h));
        assert!(disarmed.is_some(), "still armed\n{}", sil.logs());
        // Recorded while armed: the flight from the wind's first push to the disarm.
        sil.autopilot.stop();
        let rows = flown(&sil);
        let (t_end, end, _) = *rows.last().expect("a trajectory");
        let fence = fence as f64;
        let breach = rows.iter().find(|r| r.1.xy().norm() > fence);
        let past = rows
            .iter()
            .map(|r| r.1.xy().norm() - fence)
            .fold(f64::NEG_INFINITY, f64::max);
        println!(
            "from {start}, fence {fence} m: breach {:?}, disarmed at {t_end:.2} s at {:.2} m from home, at most {past:.2} m past the fence",
            breach.map(|b| b.0),
            end.xy().norm()
        );
        assert!(end.z < 0.05, "disarmed in the air at {end:?}");
        assert!(past <= most_past, "{past:.2} m past the fence");
        if let Some(b) = breach {
            assert!(
                t_end - b.0 <= tmo + 5.0,
                "disarmed {:.1} s after the breach",
                t_end - b.0
            );
        }
        if fence < 3.0 || start != "0,0,0" {
            assert!(breach.is_some(), "the fence is crossed");
        }
        assert!(sil.autopilot.stderr().contains("disarmed"));
    }
}

/// DO_REPOSITION with a heading, as MAVSDK's goto_location sends it: accepted, and LOITER then
/// holds that heading (ATTITUDE's yaw, NED), the point with it.
#[test]
fn a_commanded_heading_is_held_in_loiter() {
    let (mut sil, _) = hovering("heading", false, "0,0,0");
    let g = &mut sil.gcs;
    for heading in [0.0f32, 90.0, 225.0] {
        let (lat, lon) = flight::home::local_to_global(&Vector3::new(0.5, 0.0, 0.0));
        g.send(&MavMessage::COMMAND_INT(COMMAND_INT_DATA {
            param1: -1.0,
            param2: 1.0,
            param4: heading,
            x: (lat * 1e7).round() as i32,
            y: (lon * 1e7).round() as i32,
            z: 1.0,
            command: MavCmd::MAV_CMD_DO_REPOSITION,
            target_system: 1,
            target_component: 1,
            frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            ..Default::default()
        }));
        let ack = g.wait_for(T, |m| {
            matches!(m, MavMessage::COMMAND_ACK(a) if a.command == MavCmd::MAV_CMD_DO_REPOSITION)
        });
        assert!(
            matches!(&ack, Some(MavMessage::COMMAND_ACK(a)) if a.result == MavResult::MAV_RESULT_ACCEPTED),
            "{heading}°: {ack:?}"
        );
        assert_eq!(g.set_mode(5), Some(MavResult::MAV_RESULT_ACCEPTED));
        let want = heading.to_radians() as f64;
        let facing = g.wait_for(T, |m| {
            matches!(m, MavMessage::ATTITUDE(a)
                if flight::home::wrap_pi(a.yaw as f64 - want).abs() < 2f64.to_radians()
                    && a.yawspeed.abs() < 0.05)
        });
        assert!(facing.is_some(), "never faced {heading}°\n{}", sil.logs());
        assert_eq!(g.set_mode(4), Some(MavResult::MAV_RESULT_ACCEPTED));
    }
}
