use super::*;
use crate::config::Config;
use crate::plant::Estimate;
use nalgebra::UnitQuaternion;

fn at(pos: Vector3<f64>, vel: Vector3<f64>) -> Estimate {
    Estimate {
        pos,
        att: UnitQuaternion::identity(),
        vel,
        body_rates: Vector3::zeros(),
        time: 0.0,
    }
}

fn decide(b: &mut dyn Brain, est: &Estimate, goal: Vector3<f64>, first: bool) -> [f32; 4] {
    let cfg = Config::flight().executor;
    b.decide(&Decision {
        obs: &[],
        est,
        goal,
        shown_goal: goal,
        scaling: &cfg,
        episode_start: first,
    })
}

#[test]
fn names_parse_round_trip_and_mistakes_say_what_to_write() {
    for s in [
        "p-step:gain=1,cap=0.5,speed=0",
        "follower:cruise=2,accel=4,jerk=40",
    ] {
        let c: Classical = s.parse().unwrap();
        assert_eq!(c.to_string(), s);
        assert_eq!(c.brain().name(), s);
    }
    let order: Classical = "p-step:speed=1,cap=0.3,gain=0.5".parse().unwrap();
    assert_eq!(order.to_string(), "p-step:gain=0.5,cap=0.3,speed=1");
    for (bad, word) in [
        ("p-step:gain=1,cap=0.5", "needs speed"),
        ("p-step:gain=1,cap=0.5,speed=0,foo=2", "no setting `foo`"),
        ("p-step:gain=x,cap=0.5,speed=0", "not a non-negative number"),
        ("p-step:gain=0,cap=0.5,speed=0", "above 0"),
        ("follower:cruise=2,accel=4", "needs jerk"),
        ("follower:cruise=inf,accel=4,jerk=1", "not a non-negative"),
        ("pid", "not a classical planner"),
        ("p-step:gain", "not KEY=VALUE"),
    ] {
        let e = bad.parse::<Classical>().unwrap_err().to_string();
        assert!(e.contains(word), "{bad}: {e}");
    }
}

#[test]
fn the_p_step_goes_gain_times_the_way_at_most_cap_per_axis_direction_kept() {
    let mut p = PStep {
        gain: 0.5,
        cap_m: 0.2,
        speed_mps: 1.5,
    };
    let goal = Vector3::new(0.0, 0.0, 1.0);
    let a = decide(
        &mut p,
        &at(Vector3::new(0.2, 0.0, 1.0), Vector3::zeros()),
        goal,
        true,
    );
    // 0.5 × 0.2 m = 0.1 m of the 0.5 m scale; speed 1.5 m/s of 1.5·(a + 1).
    assert!(
        (a[0] + 0.2).abs() < 1e-6 && a[1] == 0.0 && a[2] == 0.0,
        "{a:?}"
    );
    assert_eq!(a[3], 0.0);
    let far = decide(
        &mut p,
        &at(Vector3::new(4.0, 2.0, 1.0), Vector3::zeros()),
        goal,
        false,
    );
    assert!(
        (far[0] + 0.4).abs() < 1e-6 && (far[1] + 0.2).abs() < 1e-6,
        "{far:?}"
    );
}

#[test]
fn the_follower_runs_to_the_goal_within_its_limits_and_stops_on_it() {
    let f = Follower::new(2.0, 4.0, 40.0);
    let goal = Vector3::new(3.0, 0.0, 1.0);
    let mut sp = Setpoint {
        pos: Vector3::new(0.0, 0.0, 1.0),
        vel: Vector3::zeros(),
        acc: Vector3::zeros(),
    };
    let (mut top, mut last_acc, mut furthest) = (0.0f64, Vector3::zeros(), 0.0f64);
    for _ in 0..(10.0 / FOLLOWER_DT) as usize {
        f.advance(&mut sp, &goal, FOLLOWER_DT);
        top = top.max(sp.vel.norm());
        assert!(sp.acc.norm() <= 4.0 + 1e-9);
        assert!(
            (sp.acc - last_acc).norm() <= 40.0 * FOLLOWER_DT + 1e-9,
            "jerk-limited"
        );
        last_acc = sp.acc;
        furthest = furthest.max(sp.pos.x);
    }
    assert!(top <= 2.0 + 1e-9 && top > 1.9, "cruises at 2 m/s: {top}");
    assert!(
        (sp.pos - goal).norm() < 1e-3,
        "stops on the goal: {:?}",
        sp.pos
    );
    assert!(
        furthest < goal.x + 0.02,
        "no overshoot to speak of: {furthest}"
    );
}

#[test]
fn the_follower_sends_the_pid_ahead_along_the_line_and_waits_for_a_held_vehicle() {
    let mut f = Follower::new(2.0, 4.0, 40.0);
    let goal = Vector3::new(3.0, 0.0, 1.0);
    let start = at(Vector3::new(0.0, 0.0, 1.0), Vector3::zeros());
    let a = decide(&mut f, &start, goal, true);
    assert!(a[0] > 0.0 && a[1] == 0.0 && a[2] == 0.0, "{a:?}");
    // The vehicle does not move: the setpoint stops one step ahead of it.
    for _ in 0..50 {
        let a = decide(&mut f, &start, goal, false);
        assert!(a[0] <= 1.0 + 1e-6);
    }
    let sp = f.setpoint.unwrap();
    assert!((sp.pos.x - 0.5).abs() < 1e-9, "{:?}", sp.pos);
    // A new goal starts the setpoint from the vehicle again.
    decide(&mut f, &start, Vector3::new(0.0, 1.0, 1.0), true);
    assert!(f.setpoint.unwrap().pos.x.abs() < 1e-9);
}
