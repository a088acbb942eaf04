use super::*;

fn ready() -> Fsm {
    let mut f = Fsm::default();
    f.sim_back(false);
    f
}

const GROUND: Vector3<f64> = Vector3::new(2.0, 0.0, 0.0);

#[test]
fn arm_takeoff_guided_goal_land_disarm() {
    let p = Params::default();
    let mut f = ready();
    assert!(f.notices.is_empty(), "the first sim contact is not news");
    assert_eq!(f.activity(), Activity::Off);
    assert_eq!(f.arm(), Verdict::Accepted);
    assert!(f.episode_start);
    assert_eq!(f.activity(), Activity::Off, "armed on the ground waits");
    assert_eq!(f.takeoff(1.0, &GROUND, &p), Verdict::Accepted);
    assert_eq!(f.mode, FlightMode::Loiter);
    assert_eq!(f.activity(), Activity::Hold(Vector3::new(2.0, 0.0, 1.0)));
    let air = Vector3::new(2.0, 0.0, 0.9);
    f.update(&air, &Vector3::zeros(), 1.0 / 48.0);
    assert!(f.flying());
    assert_eq!(f.set_mode(4, &air), Verdict::Accepted);
    assert_eq!(
        f.activity(),
        Activity::Guided(air),
        "GUIDED holds until a goal"
    );
    let goal = Vector3::new(0.0, 0.0, 1.0);
    f.set_goal(&goal, &p).unwrap();
    assert_eq!(f.activity(), Activity::Guided(goal));
    assert!(
        f.take_flight_start(),
        "the flight loop learns of the flight once"
    );
    assert!(!f.take_flight_start());
    assert!(
        !f.take_new_goal(),
        "the first goal is part of the flight's fresh start"
    );
    let second = Vector3::new(1.0, 0.0, 1.0);
    f.set_goal(&second, &p).unwrap();
    assert!(f.take_new_goal(), "a later goal is a new episode");
    assert!(!f.take_new_goal());
    assert_eq!(f.disarm(false), Verdict::Denied, "no disarm in the air");
    assert_eq!(f.set_mode(0, &air), Verdict::Denied);
    assert_eq!(f.land(), Verdict::Accepted);
    assert_eq!(f.activity(), Activity::Land);
    let epoch = f.epoch;
    for _ in 0..20 {
        f.update(&Vector3::new(0.0, 0.0, 0.0), &Vector3::zeros(), 1.0 / 48.0);
    }
    assert!(!f.armed && f.landed && f.epoch > epoch);
    assert!(f.notices.iter().any(|n| n.text == "landed, disarmed"));
}

#[test]
fn a_takeoff_without_an_altitude_takes_pilot_tkoff_alt_and_one_above_the_fence_is_lowered() {
    let mut p = Params::default();
    for (asked, flown) in [(f64::NAN, 1.0), (0.0, 1.0), (10.0, 2.5), (3.0, 3.0)] {
        let mut f = ready();
        f.arm();
        assert_eq!(f.takeoff(asked, &GROUND, &p), Verdict::Accepted, "{asked}");
        assert_eq!(
            f.activity(),
            Activity::Hold(Vector3::new(2.0, 0.0, flown)),
            "{asked}"
        );
        let lowered = f.notices.iter().any(|n| n.text.contains("above the fence"));
        assert_eq!(lowered, asked == 10.0, "{:?}", f.notices);
    }
    p.set(params::PILOT_TKOFF_ALT, 150.0).unwrap();
    let mut f = ready();
    f.arm();
    f.takeoff(f64::NAN, &GROUND, &p);
    assert_eq!(f.activity(), Activity::Hold(Vector3::new(2.0, 0.0, 1.5)));
}

#[test]
fn goals_are_refused_with_reasons_and_change_nothing() {
    let p = Params::default();
    let mut f = ready();
    assert!(f
        .set_goal(&Vector3::new(0.0, 0.0, 1.0), &p)
        .unwrap_err()
        .contains("GUIDED"));
    f.set_mode(4, &GROUND);
    assert!(f
        .set_goal(&Vector3::new(0.0, 0.0, 1.0), &p)
        .unwrap_err()
        .contains("armed"));
    f.arm();
    for bad in [
        Vector3::new(f64::NAN, 0.0, 1.0),
        Vector3::new(0.0, f64::INFINITY, 1.0),
        Vector3::new(50.0, 0.0, 1.0),
        Vector3::new(0.0, 0.0, 30.0),
        Vector3::new(0.0, 0.0, -1.0),
    ] {
        let before = (f.goal, f.epoch, f.mode);
        assert!(f.set_goal(&bad, &p).is_err(), "{bad:?}");
        assert_eq!((f.goal, f.epoch, f.mode), before);
    }
    // A goal from the ground starts the flight (the paper's episodes start on the floor).
    f.set_goal(&Vector3::new(0.0, 0.0, 1.0), &p).unwrap();
    assert_eq!(f.activity(), Activity::Guided(Vector3::new(0.0, 0.0, 1.0)));
}

#[test]
fn modes_and_commands_refuse_what_they_cannot_do() {
    let p = Params::default();
    let mut f = Fsm::default();
    assert_eq!(f.arm(), Verdict::TemporarilyRejected, "no sim, no arming");
    let mut f = ready();
    assert_eq!(f.takeoff(1.0, &GROUND, &p), Verdict::Denied);
    assert_eq!(f.land(), Verdict::Denied);
    assert_eq!(f.set_mode(3, &GROUND), Verdict::Denied);
    f.arm();
    assert_eq!(f.takeoff(-1.0, &GROUND, &p), Verdict::Denied);
    assert_eq!(f.takeoff(0.05, &GROUND, &p), Verdict::Denied);
    assert_eq!(f.takeoff(f64::INFINITY, &GROUND, &p), Verdict::Denied);
    assert!(f.armed && f.landed && f.mode == FlightMode::Stabilize);
    // Takeoff in GUIDED is flown by the planner.
    f.set_mode(4, &GROUND);
    assert_eq!(f.takeoff(0.5, &GROUND, &p), Verdict::Accepted);
    assert_eq!(f.activity(), Activity::Guided(Vector3::new(2.0, 0.0, 0.5)));
    assert_eq!(
        f.disarm(true),
        Verdict::Accepted,
        "forced disarm is always possible"
    );
}

/// Flying a GUIDED goal at (0, 0, 1), now at `air`, with short failsafe timeouts.
fn flying_a_goal() -> (Fsm, Params, Vector3<f64>) {
    let mut p = Params::default();
    p.set(params::FS_GCS_TMO, 1.0).unwrap();
    p.set(params::FS_LAND_TMO, 2.0).unwrap();
    let mut f = ready();
    f.arm();
    f.set_mode(4, &GROUND);
    f.set_goal(&Vector3::new(0.0, 0.0, 1.0), &p).unwrap();
    let air = Vector3::new(1.0, 0.0, 0.5);
    f.update(&air, &Vector3::zeros(), 0.02);
    (f, p, air)
}

#[test]
fn gcs_loss_holds_then_lands_and_only_with_a_gcs_seen() {
    let (mut f, p, air) = flying_a_goal();
    f.check_gcs(100.0, &air, &p);
    assert_eq!(f.gcs_failsafe, GcsFailsafe::Clear, "no GCS ever seen");
    f.gcs_heartbeat(100.0);
    f.check_gcs(100.5, &air, &p);
    assert_eq!(f.mode, FlightMode::Guided);
    f.check_gcs(101.5, &air, &p);
    assert_eq!(f.mode, FlightMode::Loiter);
    assert_eq!(f.activity(), Activity::Hold(air));
    assert!(f.critical());
    f.check_gcs(103.0, &air, &p);
    assert_eq!(f.mode, FlightMode::Loiter);
    f.check_gcs(103.6, &air, &p);
    assert_eq!(f.mode, FlightMode::Land);
    f.gcs_heartbeat(104.0);
    assert!(!f.critical());
}

#[test]
fn a_fence_breach_holds_inside_then_lands() {
    let mut p = Params::default();
    p.set(params::FS_LAND_TMO, 2.0).unwrap();
    let mut f = ready();
    f.arm();
    f.set_mode(4, &GROUND);
    f.set_goal(&Vector3::new(0.0, 0.0, 1.0), &p).unwrap();
    let inside = Vector3::new(4.0, 0.0, 1.0);
    f.update(&inside, &Vector3::zeros(), 0.02);
    f.check_fence(10.0, &inside, &p);
    assert_eq!(f.mode, FlightMode::Guided, "inside: nothing happens");
    let out = Vector3::new(5.5, 0.0, 1.0);
    let epoch = f.epoch;
    f.check_fence(11.0, &out, &p);
    assert_eq!(f.mode, FlightMode::Loiter);
    assert!(f.epoch > epoch, "the running action stops");
    let Activity::Hold(h) = f.activity() else {
        panic!("holds")
    };
    assert!(
        (h - Vector3::new(4.5, 0.0, 1.0)).norm() < 1e-9,
        "half a metre inside: {h:?}"
    );
    assert!(f.critical());
    assert!(f
        .notices
        .iter()
        .any(|n| n.text.starts_with("fence breached") && n.text.len() <= 50));
    f.check_fence(12.5, &h, &p);
    assert_eq!(f.mode, FlightMode::Loiter, "holds for FS_LAND_TMO");
    f.check_fence(13.5, &h, &p);
    assert_eq!(f.mode, FlightMode::Land);
    // Too high is a breach as well.
    let mut g = ready();
    g.arm();
    g.takeoff(1.0, &GROUND, &p);
    g.update(&Vector3::new(2.0, 0.0, 0.5), &Vector3::zeros(), 0.02);
    g.check_fence(1.0, &Vector3::new(2.0, 0.0, 3.2), &p);
    assert_eq!(g.hold, Some(Vector3::new(2.0, 0.0, 2.5)));
}

#[test]
fn the_land_detector_disarms_when_idle_motors_cannot_bring_it_down() {
    let p = Params::default();
    let mut f = ready();
    f.arm();
    f.takeoff(1.0, &GROUND, &p);
    let up = Vector3::new(2.0, 0.0, 0.6);
    f.update(&up, &Vector3::zeros(), 1.0 / 48.0);
    f.land();
    // Descending with idle motors is landing, not landed.
    f.motors_at_floor = true;
    for _ in 0..96 {
        f.update(&up, &Vector3::new(0.0, 0.0, -0.3), 1.0 / 48.0);
    }
    assert!(f.armed, "still sinking");
    // Held up by an updraft: motors at the floor and no descent for a second.
    for _ in 0..47 {
        f.update(&up, &Vector3::new(0.0, 0.0, 0.01), 1.0 / 48.0);
    }
    assert!(f.armed, "not yet a second");
    f.update(&up, &Vector3::new(0.0, 0.0, 0.01), 1.0 / 48.0);
    assert!(!f.armed);
    assert!(f
        .notices
        .iter()
        .any(|n| n.text.contains("motors at their floor")));
    // Motors above the floor (still fighting) do not count.
    let mut g = ready();
    g.arm();
    g.takeoff(1.0, &GROUND, &p);
    g.update(&up, &Vector3::zeros(), 1.0 / 48.0);
    g.land();
    for _ in 0..200 {
        g.update(&up, &Vector3::zeros(), 1.0 / 48.0);
    }
    assert!(g.armed);
}

#[test]
fn a_gcs_back_during_the_hold_resumes_the_goal_and_one_back_while_landing_does_not() {
    let (mut f, p, air) = flying_a_goal();
    let goal = Vector3::new(0.0, 0.0, 1.0);
    f.gcs_heartbeat(100.0);
    f.check_gcs(101.5, &air, &p);
    assert_eq!(f.mode, FlightMode::Loiter);
    f.gcs_heartbeat(102.0);
    assert_eq!(f.mode, FlightMode::Guided);
    assert_eq!(f.activity(), Activity::Guided(goal));
    assert!(f
        .notices
        .iter()
        .any(|n| n.text == "GCS heartbeat back: resuming the goal"));
    // Lost again, this time until the failsafe lands: coming back then does not take off again.
    f.check_gcs(103.5, &air, &p);
    f.check_gcs(106.0, &air, &p);
    assert_eq!(f.mode, FlightMode::Land);
    f.gcs_heartbeat(106.5);
    assert_eq!(f.mode, FlightMode::Land);
    // An operator's mode change during the hold is not undone by the failsafe's resume.
    let (mut g, _, _) = flying_a_goal();
    g.gcs_heartbeat(0.0);
    g.check_gcs(1.5, &air, &p);
    g.set_mode(9, &air);
    g.gcs_heartbeat(2.0);
    assert_eq!(g.mode, FlightMode::Land);
}

#[test]
fn sim_loss_stops_commanding_and_a_restart_starts_over() {
    let p = Params::default();
    let mut f = ready();
    f.arm();
    f.takeoff(1.0, &GROUND, &p);
    f.update(&Vector3::new(2.0, 0.0, 0.5), &Vector3::zeros(), 0.02);
    f.sim_lost();
    assert_eq!(f.activity(), Activity::Off);
    assert!(f.critical());
    f.sim_back(false);
    assert!(
        matches!(f.activity(), Activity::Hold(_)),
        "same sim: carry on"
    );
    f.sim_lost();
    f.sim_back(true);
    assert!(!f.armed && f.landed);
    assert!(f.notices.iter().any(|n| n.text.contains("restarted")));
}

/// Airborne in LOITER, holding (2, 0, 1), with the FS_LAND_TMO of `land_tmo`.
fn holding_in_the_air(land_tmo: f32) -> (Fsm, Params) {
    let mut p = Params::default();
    p.set(params::FS_LAND_TMO, land_tmo).unwrap();
    let mut f = ready();
    f.arm();
    f.takeoff(1.0, &GROUND, &p);
    f.update(&Vector3::new(2.0, 0.0, 0.8), &Vector3::zeros(), 1.0 / 240.0);
    assert!(f.flying());
    (f, p)
}

#[test]
fn a_hold_pressed_onto_the_floor_lands_and_disarms_though_the_wind_drags_it() {
    let (mut f, _) = holding_in_the_air(10.0);
    // A downdraft presses it onto the floor while a wind drags it along: no more holding.
    let dragged = Vector3::new(0.8, 0.8, 0.0);
    f.update(&Vector3::new(2.2, 0.1, 0.01), &dragged, 1.0 / 240.0);
    assert_eq!(f.mode, FlightMode::Land);
    assert!(f
        .notices
        .iter()
        .any(|n| n.text == "pressed onto the floor, cannot hold: landing"));
    // On the floor is touchdown though it still slides: disarmed after TOUCHDOWN_S (counted
    // from the contact).
    let mut t = 1.0 / 240.0;
    while f.armed {
        f.update(&Vector3::new(2.2 + t, 0.1, 0.0), &dragged, 1.0 / 240.0);
        t += 1.0 / 240.0;
        assert!(t < 0.5, "still armed after {t} s on the floor");
    }
    assert!(t >= TOUCHDOWN_S - 1e-9, "{t}");
    assert_eq!(f.activity(), Activity::Off);
    // A take-off from the floor is not a hold pressed onto it: it has not been airborne yet.
    let p = Params::default();
    let mut g = ready();
    g.arm();
    g.takeoff(1.0, &GROUND, &p);
    for _ in 0..100 {
        g.update(&GROUND, &Vector3::zeros(), 1.0 / 240.0);
    }
    assert_eq!(g.mode, FlightMode::Loiter);
}

#[test]
fn a_breach_on_the_floor_disarms_at_once() {
    let (mut f, p) = holding_in_the_air(10.0);
    // Dragged along the floor across the fence (its hold above the floor, say, not yet noticed).
    let out = Vector3::new(5.1, 0.0, 0.0);
    f.check_fence(20.0, &out, &p);
    assert!(!f.armed);
    assert_eq!(f.activity(), Activity::Off);
    assert!(f
        .notices
        .iter()
        .any(|n| n.text == "fence breached on the floor: disarmed"));
    assert!(!f.critical(), "over: disarmed on the ground");
}

#[test]
fn a_breach_the_hold_cannot_stop_goes_straight_down_inside_and_disarms_on_the_floor() {
    let (mut f, p) = holding_in_the_air(10.0);
    let dt = 1.0 / 240.0;
    f.check_fence(20.0, &Vector3::new(5.05, 0.0, 0.8), &p);
    assert!(matches!(f.fence_failsafe, FenceFailsafe::Holding(_)));
    // Still inside the margin: the hold goes on.
    f.check_fence(20.1, &Vector3::new(5.15, 0.0, 0.7), &p);
    assert_eq!(f.mode, FlightMode::Loiter);
    // Pushed further out: the wind is stronger than the hold. Land now, not after FS_LAND_TMO,
    // and at the PID's full authority toward the floor inside the fence.
    let epoch = f.epoch;
    f.check_fence(20.2, &Vector3::new(5.3, 0.0, 0.6), &p);
    assert_eq!(f.mode, FlightMode::Land);
    assert!(f.epoch > epoch);
    let Activity::Hold(to) = f.activity() else {
        panic!("a hurried landing is flown as a hold: {:?}", f.activity())
    };
    assert!((to - Vector3::new(4.5, 0.0, 0.0)).norm() < 1e-9, "{to:?}");
    // The floor ends it at once, sliding or not.
    f.update(
        &Vector3::new(5.4, 0.0, 0.3),
        &Vector3::new(1.0, 0.0, -2.0),
        dt,
    );
    assert!(f.armed);
    f.update(
        &Vector3::new(5.5, 0.0, 0.0),
        &Vector3::new(1.0, 0.0, 0.0),
        dt,
    );
    assert!(!f.armed);
    assert!(f
        .notices
        .iter()
        .any(|n| n.text == "fence breached: on the floor, disarmed"));
    // Within FS_LAND_TMO, whatever the wind.
    let (mut g, p) = holding_in_the_air(2.0);
    g.check_fence(20.0, &Vector3::new(5.05, 0.0, 0.8), &p);
    g.check_fence(22.1, &Vector3::new(5.0, 0.0, 0.8), &p);
    assert_eq!(g.mode, FlightMode::Land, "FS_LAND_TMO after the breach");
    assert_eq!(g.activity(), Activity::Land, "a plain landing where it is");
    g.update(
        &Vector3::new(5.0, 0.0, 0.0),
        &Vector3::new(0.5, 0.0, 0.0),
        dt,
    );
    assert!(!g.armed, "the fence's landing ends on the floor");
}
