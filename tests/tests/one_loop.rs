//! One flight loop: a parameter set on the autopilot's table reaches every path that flies —
//! the `autopilot` process over UDP, `policy arrival` in-process, and the flight profile's
//! training env — because all three run `flight::flight_loop` with the table they are given.
//! PLN_CARROT (the farthest goal the planner is shown) bounds the p-controller's steps: with the
//! default 2.25 m its first steps are full 0.5 m ones toward a goal 2.2 m away; at 0.3 m none
//! exceeds 0.3 m on any axis.

use flight::params::{Params, PLN_CARROT};
use learn::env::{Env, EnvConfig, QuadEnv};
use marq_e2e::*;
use nalgebra::Vector3;
use policy::experiments::arrival::{fly_with, Case};
use sim::Wind;
use std::time::Duration;

const START: [f64; 3] = [2.0, 0.0, 0.0];
const GOAL: [f64; 3] = [0.0, 0.0, 1.0];
const CARROT: f32 = 0.3;

fn table(carrot: Option<f32>) -> Params {
    let mut p = Params::default();
    if let Some(c) = carrot {
        p.set(PLN_CARROT, c).unwrap();
    }
    p
}

/// The largest per-axis step of the first `n` RL steps flown over UDP.
fn over_udp(carrot: Option<f32>, n: usize) -> f64 {
    let mut sil = Sil::start(
        &format!("one-loop-{}", carrot.is_some()),
        SilOpts {
            start: Some("2,0,0".into()),
            ..Default::default()
        },
    );
    sil.gcs.connect(Duration::from_secs(20));
    if let Some(c) = carrot {
        assert_eq!(
            sil.gcs.param_set("PLN_CARROT", c),
            Some(c),
            "{}",
            sil.logs()
        );
    }
    sil.gcs.fly_to(Vector3::from(GOAL)).unwrap();
    // actions.csv is flushed twice a second: wait for the first n steps (on the vehicle clock).
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    while sil.actions().len() < n && std::time::Instant::now() < deadline {
        sil.gcs.pump();
    }
    let rows = sil.actions();
    assert!(rows.len() >= n, "{} RL steps\n{}", rows.len(), sil.logs());
    rows[..n]
        .iter()
        .map(|r| r[13].abs().max(r[14].abs()).max(r[15].abs()))
        .fold(0.0, f64::max)
}

/// The largest per-axis step of a whole in-process arrival flight.
fn in_process(carrot: Option<f32>) -> f64 {
    let case = Case {
        name: "one loop".into(),
        start: START,
        goal: GOAL,
        wind: [0.0; 3],
        gusts: None,
        model: None,
        limit_s: None,
    };
    fly_with("p-controller", None, &case, &table(carrot))
        .unwrap()
        .max_delta_m
}

/// The largest per-axis step of the first `n` steps of a flight-task episode.
fn in_training(carrot: Option<f32>, n: usize) -> f64 {
    let mut cfg = EnvConfig::flight_fixed(
        Vector3::from(START),
        Vector3::from(GOAL),
        Wind::Constant(Vector3::zeros()),
    );
    cfg.flight_loop = Some(table(carrot));
    let mut env = QuadEnv::new(cfg);
    env.reset();
    (0..n)
        .map(|_| env.step_full(&[0.0; 4]).1.action.delta.amax())
        .fold(0.0, f64::max)
}

#[test]
fn a_parameter_reaches_the_autopilot_the_arrival_test_and_the_training_env() {
    let bound = CARROT as f64 + 1e-6;
    for (path, default, carrot) in [
        (
            "training env",
            in_training(None, 3),
            in_training(Some(CARROT), 3),
        ),
        ("policy arrival", in_process(None), in_process(Some(CARROT))),
        (
            "autopilot over UDP",
            over_udp(None, 3),
            over_udp(Some(CARROT), 3),
        ),
    ] {
        assert!(
            default > 0.45,
            "{path}: full steps by default ({default} m)"
        );
        assert!(
            carrot <= bound,
            "{path}: PLN_CARROT bounds the steps ({carrot} m)"
        );
    }
}
