//! The HIL equivalence tests: the same planner, wind and start, flown through the two processes
//! over UDP and in-process, follow the same trajectory.
//!
//! Why two: the default DSL gains put the attitude loop in a period-2 limit cycle at 48 Hz (the
//! body-rate D term is past the discrete stability limit, so torques chatter between the clips
//! every control period). That loop amplifies a 1e-7 m difference to centimetres within two
//! seconds, so float32 on the wire alone moves a default-gain flight by ~1–10 cm (the same happens
//! in-process if the estimate is merely rounded to f32). Hence:
//! 1. the bar: against `QuadEnv` itself within 1 cm over the whole flight, with the attitude D gain
//!    at 0.35× (inside the stability limit), under the training wind magnitude;
//! 2. the wire: with the shipped default gains and the demo wind 0.075,xyz, against an in-process
//!    episode whose plant passes every sample and command through the same `hilmsg` encoding, to
//!    1 µm: the two processes fly exactly what the code says, float32 included; and the same with
//!    a shipped trained model (`models/dist-err`) as the planner; and the paper-code profile's
//!    sim (`--physics paper-code`: 50 Hz, PyBullet's body, body-frame wind, the force-free period
//!    marked on the wire) against its in-process replica.

use autopilot::hilmsg;
use flight::config::Config;
use flight::planner::{carrot, Brain, NetBrain, PController, DEFAULT_CARROT_M};
use flight::{Action, Estimate, Executor, Layout, Mode, Observer, Pid, Plant, PlantError, Profile};
use learn::env::{Agent, Env, EnvConfig, QuadEnv};
use learn::sim_plant::SimPlant;
use marq_e2e::*;
use mavlink::dialects::common::{MavMessage, MavResult};
use nalgebra::Vector3;
use sim::{Frame, Params, Wind, World};
use std::time::{Duration, Instant};

const START: Vector3<f64> = Vector3::new(2.0, 0.0, 0.0);
const GOAL: Vector3<f64> = Vector3::new(0.0, 0.0, 1.0);

/// Fly `steps` RL steps through the two processes from rest at (2,0,0) to (0,0,1); the ends of
/// the actions.
fn fly_sil(
    tag: &str,
    wind: &str,
    config: Option<&Config>,
    policy: Option<&str>,
    steps: usize,
    profile: Profile,
) -> Vec<Vector3<f64>> {
    // The paper's experiment: the profile's autopilot (and the p-controller on its observation
    // layout), and no PID hold near the goal (the in-process episodes have none).
    let mut ap_args = vec!["--profile".to_string(), profile.name().into()];
    let physics = if profile.pybullet_body() {
        "paper-code"
    } else {
        "marq"
    };
    let hz = profile.autopilot().executor.control_hz;
    if let Some(c) = config {
        let path = scratch(&format!("{tag}-config")).join("config.json");
        std::fs::write(&path, serde_json::to_string(c).unwrap()).unwrap();
        ap_args.extend(["--config".into(), path.display().to_string()]);
    }
    let mut sil = Sil::start(
        tag,
        SilOpts {
            wind: Some(wind.into()),
            start: Some("2,0,0".into()),
            sim_args: vec![
                "--control-hz".into(),
                hz.to_string(),
                "--physics".into(),
                physics.into(),
            ],
            autopilot_args: ap_args,
            policy: policy.map(str::to_string),
            ..Default::default()
        },
    );
    sil.gcs.connect(Duration::from_secs(20));
    assert_eq!(sil.gcs.param_set("PLN_HOLD_RAD", 0.0), Some(0.0));
    // Arm on the floor, GUIDED, goal: the planner flies from rest, exactly as an episode starts.
    assert_eq!(
        sil.gcs.arm(),
        Some(MavResult::MAV_RESULT_ACCEPTED),
        "{}",
        sil.logs()
    );
    assert_eq!(sil.gcs.set_mode(4), Some(MavResult::MAV_RESULT_ACCEPTED));
    sil.gcs.goal(GOAL);
    let deadline = Instant::now() + Duration::from_secs(60);
    while sil.actions().len() < steps && Instant::now() < deadline {
        sil.gcs.pump();
    }
    let rows = sil.actions();
    assert!(
        rows.len() >= steps,
        "only {} RL steps\n{}",
        rows.len(),
        sil.logs()
    );
    let s = Vector3::new(rows[0][6], rows[0][7], rows[0][8]);
    assert!(
        (s - START).norm() < 1e-6,
        "the first action starts at rest: {s:?}"
    );
    rows.iter()
        .take(steps)
        .map(|r| Vector3::new(r[17], r[18], r[19]))
        .collect()
}

fn compare(label: &str, got: &[Vector3<f64>], want: &[Vector3<f64>], tol: f64) -> f64 {
    let mut worst = 0.0f64;
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        let d = (g - w).norm();
        worst = worst.max(d);
        assert!(
            d < tol,
            "{label}, step {i}: over UDP {g:?}, in process {w:?} ({d:.3e} m)"
        );
    }
    eprintln!(
        "{label}: max deviation {worst:.3e} m over {} RL steps",
        got.len()
    );
    worst
}

#[test]
fn a_flight_over_udp_matches_the_in_process_quadenv_episode_within_1_cm() {
    const STEPS: usize = 60;
    assert_eq!(carrot(&START, &GOAL, DEFAULT_CARROT_M), GOAL, "not chunked");
    let mut config = Config::default();
    config.pid.d_tor = config.pid.d_tor.map(|k| 0.35 * k);
    let wind = Vector3::new(0.05, 0.0, 0.0);

    let mut cfg = EnvConfig::evaluation(Agent::DistErr, wind);
    cfg.autopilot = config.clone();
    let mut env = QuadEnv::new(cfg);
    let mut brain = PController::new(0.05);
    let mut obs = env.reset();
    let mut expected = Vec::new();
    for _ in 0..STEPS {
        let a = brain.act(&obs);
        let (step, info) = env.step_full(&a);
        expected.push(info.outcome.end);
        obs = step.obs;
    }
    assert!(
        (expected[STEPS - 1] - GOAL).norm() < 0.05,
        "the episode arrives"
    );

    let got = fly_sil(
        "equivalence",
        "0.05,x",
        Some(&config),
        None,
        STEPS,
        Profile::Physical,
    );
    compare("QuadEnv vs UDP", &got, &expected, 0.01);
}

/// `SimPlant` seen through the wire: samples encoded and decoded as the sim and autopilot do,
/// motor commands through the normalised controls.
struct WirePlant {
    inner: SimPlant,
    full_scale: f64,
}

impl WirePlant {
    fn truth(&self) -> hilmsg::Truth {
        let s = &self.inner.world.state;
        hilmsg::Truth {
            time_usec: (self.inner.world.time() * 1e6).round() as u64,
            pos: s.pos,
            att: s.att,
            vel: s.vel,
            body_rates: s.body_rates,
            specific_force: Vector3::zeros(),
        }
    }
}

impl Plant for WirePlant {
    fn estimate(&self) -> Estimate {
        let [odo, _] = hilmsg::sensor_messages(&self.truth());
        let MavMessage::ODOMETRY(o) = odo else {
            unreachable!()
        };
        let t = hilmsg::truth_from_odometry(&o).expect("valid sample");
        Estimate {
            pos: t.pos,
            att: t.att,
            vel: t.vel,
            body_rates: t.body_rates,
            time: t.time_usec as f64 * 1e-6,
        }
    }

    fn actuate(&mut self, rpm: &[f64; 4], trace: &mut Vec<Vector3<f64>>) -> Result<(), PlantError> {
        let c = hilmsg::controls_from_rpm(rpm, self.full_scale);
        let wire = hilmsg::rpm_from_controls(&c, self.full_scale);
        self.inner.actuate(&wire, trace)
    }

    fn coast(&mut self, trace: &mut Vec<Vector3<f64>>) -> Result<(), PlantError> {
        self.inner.coast(trace)
    }
}

/// The in-process flight of `profile`'s autopilot and vehicle through the wire codec, with any
/// brain.
fn fly_wire(
    brain: &mut dyn Brain,
    layout: Layout,
    steps: usize,
    profile: Profile,
) -> Vec<Vector3<f64>> {
    let config = profile.autopilot();
    let wind = Vector3::new(0.075, 0.075, 0.075);
    let params = if profile.pybullet_body() {
        Params::cf2x_pybullet(profile.physics_hz())
    } else {
        Params::cf2x()
    };
    let full_scale = hilmsg::full_scale_rpm(params.thrust2weight, params.mass, params.g, params.kf);
    let mut world = World::new(params, START, Wind::Constant(wind));
    if profile.body_frame_wind() {
        world.wind_frame = Frame::Body;
    }
    let mut plant = WirePlant {
        inner: SimPlant::new(world, config.executor.control_hz),
        full_scale,
    };
    let dt = 1.0 / config.executor.control_hz;
    let mut pid = Pid::new(config.vehicle.clone(), config.pid.clone(), dt);
    let mut executor = Executor::new(config.executor.clone(), Mode::ClosedLoop);
    let mut observer = Observer::new(layout, GOAL);
    brain.reset();
    let mut out = Vec::new();
    for _ in 0..steps {
        let est = plant.estimate();
        observer.goal = carrot(&est.pos, &GOAL, DEFAULT_CARROT_M);
        let a = brain.act(&observer.observe(&est));
        let action = Action::from_raw(&a.map(|x| x as f64), &config.executor);
        let o = executor.execute(&mut plant, &mut pid, &action).unwrap();
        observer.record_action(&o.start, &action.delta, &o.end);
        out.push(o.end);
    }
    out
}

#[test]
fn the_wire_is_exact_with_the_shipped_gains_and_the_demo_wind() {
    const STEPS: usize = 50;
    let expected = fly_wire(
        &mut PController::new(0.05),
        Layout::Extended,
        STEPS,
        Profile::Physical,
    );
    let got = fly_sil("wire", "0.075,xyz", None, None, STEPS, Profile::Physical);
    compare("wire replica vs UDP (p-controller)", &got, &expected, 1e-6);
}

/// `sil --profile paper-code`: the sim's 50 Hz PyBullet body, body-frame wind and force-free
/// period fly what the in-process paper-code plant flies.
#[test]
fn the_paper_code_sim_flies_its_in_process_replica() {
    const STEPS: usize = 25;
    let expected = fly_wire(
        &mut PController::new(0.05),
        Layout::Extended,
        STEPS,
        Profile::PaperCode,
    );
    let got = fly_sil(
        "wire-paper-code",
        "0.075,xyz",
        None,
        None,
        STEPS,
        Profile::PaperCode,
    );
    compare(
        "wire replica vs UDP (paper-code, p-controller)",
        &got,
        &expected,
        1e-6,
    );
}

/// We fly what we trained: a shipped model through the two processes, exactly as in process.
#[test]
fn a_trained_policy_flies_the_same_over_udp() {
    const STEPS: usize = 40;
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/dist-err");
    assert!(
        dir.join("card.json").exists(),
        "models/dist-err ships with the repository: {} has no card.json",
        dir.display()
    );
    let mut brain = NetBrain::load(&dir, &Config::default().executor).unwrap();
    let layout = brain.layout();
    let expected = fly_wire(&mut brain, layout, STEPS, Profile::Physical);
    let got = fly_sil(
        "wire-net",
        "0.075,xyz",
        None,
        Some(&dir.display().to_string()),
        STEPS,
        Profile::Physical,
    );
    compare(
        "wire replica vs UDP (models/dist-err)",
        &got,
        &expected,
        1e-6,
    );
}
