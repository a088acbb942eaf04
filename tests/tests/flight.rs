//! The main end-to-end flight over real processes and UDP: heartbeat → arm → takeoff → GUIDED →
//! goal reached within 10 cm → SER_W set and echoed → land → disarm → tlog parsed back.

use marq_e2e::*;
use mavlink::dialects::common::*;
use nalgebra::Vector3;
use std::time::Duration;

const T: Duration = Duration::from_secs(20);

#[test]
fn arm_takeoff_guided_goal_ser_w_land_disarm_and_the_tlog_reads_back() {
    let mut sil = Sil::start(
        "flight",
        SilOpts {
            wind: Some("0.075,xyz".into()),
            start: Some("2,0,0".into()),
            ..Default::default()
        },
    );
    let hb = sil.gcs.connect(T);
    assert_eq!(hb.mavtype, MavType::MAV_TYPE_QUADROTOR);
    assert!(!armed(&hb), "{}", sil.logs());
    assert_eq!(
        sil.gcs.arm(),
        Some(MavResult::MAV_RESULT_ACCEPTED),
        "{}",
        sil.logs()
    );
    assert_eq!(sil.gcs.takeoff(1.0), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert!(
        sil.gcs.wait_position(T, |p| p.z > 0.8).is_some(),
        "never climbed\n{}",
        sil.logs()
    );
    assert_eq!(sil.gcs.set_mode(4), Some(MavResult::MAV_RESULT_ACCEPTED));
    let goal = Vector3::new(0.0, 0.0, 1.0);
    sil.gcs.goal(goal);
    let hit = sil
        .gcs
        .wait_position(Duration::from_secs(60), |p| (p - goal).norm() < 0.1);
    assert!(hit.is_some(), "goal not reached\n{}", sil.logs());
    assert!(sil.gcs.wait_text(T, "goal reached").is_some());
    assert_eq!(sil.gcs.param_set("SER_W", 0.8), Some(0.8));
    // At the goal the PID holds it; a new goal gives the planner work again, and the running
    // policy sees the new weight at once: from some RL step on, every step records it
    // (actions.csv is flushed twice a second, so wait for it to show).
    sil.gcs.goal(Vector3::new(0.5, 0.0, 1.0));
    let deadline = std::time::Instant::now() + T;
    let changed = |rows: &[Vec<f64>]| rows.iter().position(|r| (r[26] - 0.8).abs() < 1e-6);
    while changed(&sil.actions()).is_none() && std::time::Instant::now() < deadline {
        sil.gcs.pump();
    }
    let rows = sil.actions();
    let first = changed(&rows).expect("SER_W reached the policy's observation");
    assert!(rows[first..].iter().all(|r| (r[26] - 0.8).abs() < 1e-6));
    assert!(rows[..first].iter().all(|r| (r[26] - 0.5).abs() < 1e-6));
    assert_eq!(
        sil.gcs.command(MavCmd::MAV_CMD_NAV_LAND, [0.0; 7], 1),
        Some(MavResult::MAV_RESULT_ACCEPTED)
    );
    let landed = sil
        .gcs
        .wait_heartbeat(Duration::from_secs(60), |h| !armed(h));
    assert!(landed.is_some(), "never disarmed\n{}", sil.logs());
    let ground = sil.gcs.wait_position(T, |p| p.z < 0.03);
    assert!(ground.is_some());
    // Stop the autopilot (it flushes its tlog on the way out), then read the log back.
    sil.autopilot.stop();
    let tlog_dir = sil.dir.join("tlog");
    let file = std::fs::read_dir(&tlog_dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|x| x == "tlog"))
        .expect("a tlog file");
    let records = autopilot::tlog::read_records(&std::fs::read(&file).unwrap()).unwrap();
    let mut dec = autopilot::link::Decoder::new(true, None);
    let (mut ours, mut theirs, mut acks, mut params) = (0, 0, 0, 0);
    let mut last_t = 0;
    for r in &records {
        assert!(r.usec >= last_t, "timestamps go forward");
        last_t = r.usec;
        let f = dec
            .decode(&r.frame)
            .expect("every logged frame is valid")
            .remove(0);
        if f.header.system_id == 1 {
            ours += 1;
        } else {
            theirs += 1;
        }
        match f.message {
            Some(MavMessage::COMMAND_ACK(_)) => acks += 1,
            Some(MavMessage::PARAM_SET(_)) => params += 1,
            _ => {}
        }
    }
    assert!(
        ours > 10 && theirs > 5,
        "both directions logged: {ours} / {theirs}"
    );
    assert!(acks >= 4 && params >= 1, "acks {acks}, param sets {params}");
}

#[test]
fn wind_schedules_from_the_command_line_fly_too() {
    let mut sil = Sil::start(
        "windmodel",
        SilOpts {
            sim_args: vec!["--wind-model".into(), "paper-training".into()],
            ..Default::default()
        },
    );
    sil.gcs.connect(T);
    assert_eq!(sil.gcs.arm(), Some(MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(sil.gcs.set_mode(4), Some(MavResult::MAV_RESULT_ACCEPTED));
    let goal = Vector3::new(0.5, 0.0, 1.0);
    sil.gcs.goal(goal);
    let hit = sil
        .gcs
        .wait_position(Duration::from_secs(60), |p| (p - goal).norm() < 0.1);
    assert!(hit.is_some(), "{}", sil.logs());
}
