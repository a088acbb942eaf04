use super::*;

#[test]
fn episodes_last_102_steps_and_report_both_objectives() {
    let mut env = QuadEnv::new(EnvConfig::training(Agent::DistErr));
    let obs = env.reset();
    assert_eq!(obs.len(), 15);
    assert_eq!(&obs[0..3], &[0.0, 0.0, 0.0]);
    let mut last = None;
    let mut pos: Vector3<f64> = Vector3::zeros();
    for t in 0..102 {
        // A proportional planner: step toward the goal, at most 5 cm per axis, speed 0.
        let a =
            (Vector3::new(0.0, 0.0, 1.0) - pos).map(|d: f64| (d / 0.05).clamp(-1.0, 1.0) as f32);
        let (s, info) = env.step_full(&[a.x, a.y, a.z, -1.0]);
        pos = info.outcome.end;
        assert_eq!(s.truncated, t == 101);
        let nav = -(info.outcome.end - Vector3::new(0.0, 0.0, 1.0)).norm_squared();
        let err = -info.error_state.norm_squared();
        assert!((s.objectives[0] as f64 - nav).abs() < 1e-6);
        assert!((s.objectives[1] as f64 - err).abs() < 1e-6);
        assert!((s.reward as f64 - (nav + 0.5 * err)).abs() < 1e-6);
        last = Some(info);
    }
    // Stepping toward the goal it gets there and stays, training wind and all.
    let end = last.unwrap().outcome.end;
    assert!((end - Vector3::new(0.0, 0.0, 1.0)).norm() < 0.1, "{end:?}");
    assert_eq!(env.world().rl_step, 102);
    // Reset goes back to the floor but keeps the wind schedule's step counter (as the paper's code).
    let obs = env.reset();
    assert_eq!(&obs[0..3], &[0.0, 0.0, 0.0]);
    assert_eq!(env.world().rl_step, 102);
}

#[test]
fn the_paper_code_episode_runs_the_papers_step_and_keeps_what_its_code_kept() {
    let mut env = QuadEnv::new(EnvConfig::paper_code(Agent::DistErr));
    assert_eq!(env.world().params.physics_hz, 50.0);
    assert_eq!(env.world().wind_frame, Frame::Body);
    let obs = env.reset();
    assert_eq!(
        &obs[12..15],
        &[0.0, 0.0, 0.0],
        "e = p₀ = 0 from the training start"
    );
    let mut winds = Vec::new();
    let mut pos: Vector3<f64> = Vector3::zeros();
    for t in 0..102 {
        winds.push(env.world().wind.force(0.0, env.world().rl_step));
        let a =
            (Vector3::new(0.0, 0.0, 1.0) - pos).map(|d: f64| (d / 0.05).clamp(-1.0, 1.0) as f32);
        let (s, info) = env.step_full(&[a.x, a.y, a.z, -1.0]);
        pos = info.outcome.end;
        // 100 PID steps at 50 Hz, then the force-free step: 2.02 s.
        assert_eq!(info.outcome.control_steps, 100);
        assert!((info.outcome.duration_s - 2.02).abs() < 1e-9);
        assert_eq!(s.truncated, t == 101);
    }
    assert!((pos - Vector3::new(0.0, 0.0, 1.0)).norm() < 0.1, "{pos:?}");
    // The disturbance index as the paper's code moved it: steps 0–20 on the first vector,
    // then a new one after steps 20, 40, 60, 80 and 100 (five per episode, never reset).
    let changes: Vec<usize> = (1..102).filter(|&k| winds[k] != winds[k - 1]).collect();
    assert_eq!(changes, vec![21, 41, 61, 81, 101]);
    assert_eq!(env.world().rl_step, 5);
    // The integrators carry over into the next episode; the wind index too.
    let before = env.stepper().pid.integrals();
    let obs = env.reset();
    assert_eq!(env.stepper().pid.integrals(), before);
    assert_ne!(before.0, Vector3::zeros());
    assert_eq!(env.world().rl_step, 5);
    assert_eq!(&obs[12..15], &[0.0, 0.0, 0.0], "zeroed at done, p₀ = 0");
    // The physical profile resets them.
    let mut phys = QuadEnv::new(EnvConfig::training(Agent::DistErr));
    phys.reset();
    phys.step(&[0.0, 0.0, 1.0, 0.0]);
    phys.reset();
    assert_eq!(phys.stepper().pid.integrals().0, Vector3::zeros());
}

#[test]
fn the_paper_code_evaluation_shows_the_start_as_the_first_error() {
    let start = Vector3::new(2.0, 0.0, 0.0);
    let cfg = EnvConfig::evaluation_in(Profile::PaperCode, Agent::DistErr, Vector3::zeros(), start);
    let mut env = QuadEnv::new(cfg);
    let obs = env.reset();
    assert_eq!(&obs[12..15], &[2.0, 0.0, 0.0]);
    let (s, _) = env.step_full(&[0.0, 0.0, 0.0, -1.0]);
    // It decays by α = 0.5 per step (plus the step's own error).
    assert!((s.obs[12] - 1.0).abs() < 0.05, "{}", s.obs[12]);
    // A physical-profile evaluation starts at zero.
    let mut phys = QuadEnv::new(EnvConfig::evaluation(Agent::DistErr, Vector3::zeros()));
    assert_eq!(&phys.reset()[12..15], &[0.0, 0.0, 0.0]);
}

#[test]
fn a_body_frame_wind_follows_the_tilt_in_the_paper_code_profile() {
    let w = Vector3::new(0.1, 0.0, 0.0);
    let cfg = EnvConfig::evaluation_in(Profile::PaperCode, Agent::Dist, w, Vector3::zeros());
    let mut env = QuadEnv::new(cfg);
    env.reset();
    env.step(&[1.0, 0.0, 1.0, 1.0]);
    let f = env.world().wind_force();
    assert!((f.norm() - 0.1).abs() < 1e-12);
    assert!(f.z.abs() > 1e-4, "a tilted body turns the force: {f:?}");
}

#[test]
fn agents_parse_and_carry_their_settings() {
    assert_eq!("dist-err-u".parse::<Agent>(), Ok(Agent::DistErrU));
    assert!("ppo"
        .parse::<Agent>()
        .unwrap_err()
        .contains("baseline, dist"));
    assert_eq!(Agent::Baseline.training_wind(), Wind::Calm);
    assert_eq!(Agent::Dist.layout().dim(), 12);
    assert_eq!(Agent::DistErrU.weights().action, 0.5);
    let e = EnvConfig::evaluation(Agent::DistErr, Vector3::new(0.1, 0.0, 0.0));
    assert_eq!(e.start, Vector3::new(2.0, 0.0, 0.0));
    assert_eq!(e.weights, RewardWeights::NAV);
}

#[test]
fn preferences_are_sampled_per_episode_with_both_extremes_and_deterministically() {
    let draws = |seed: u64| {
        let mut env = QuadEnv::new(EnvConfig::training(Agent::Ser));
        env.sample_preferences(seed);
        (0..400)
            .map(|_| {
                let obs = env.reset();
                assert_eq!(obs.len(), 16);
                assert_eq!(obs[15], env.observer_mut().preference as f32);
                env.observer_mut().preference
            })
            .collect::<Vec<f64>>()
    };
    let w = draws(7);
    assert_eq!(w, draws(7), "same seed, same preferences");
    assert_ne!(w, draws(8));
    assert!(w.iter().all(|&x| (0.0..=1.0).contains(&x)));
    let share = |x: f64| w.iter().filter(|&&v| v == x).count() as f64 / w.len() as f64;
    // 15 % each end (±5 % at n = 400), the rest spread over the interval.
    assert!((share(0.0) - 0.15).abs() < 0.05, "{}", share(0.0));
    assert!((share(1.0) - 0.15).abs() < 0.05, "{}", share(1.0));
    let mid = w.iter().filter(|&&v| v > 0.25 && v < 0.75).count() as f64 / w.len() as f64;
    assert!((mid - 0.35).abs() < 0.07, "{mid}");
    // Without sampling, reset keeps the w that was set (evaluation, the array).
    let mut env = QuadEnv::new(EnvConfig::training(Agent::Ser));
    env.observer_mut().preference = 0.3;
    assert_eq!(env.reset()[15], 0.3);
}

#[test]
fn the_ser_agents_carry_the_utility_with_w_on_the_action_error() {
    assert_eq!("ser".parse::<Agent>(), Ok(Agent::Ser));
    assert_eq!("ser-w0.25".parse::<Agent>(), Ok(Agent::SerFixed(25)));
    assert!("ser-w0.3".parse::<Agent>().is_err());
    assert_eq!(Agent::Ser.layout(), Layout::Preference);
    assert_eq!(Agent::SerFixed(75).layout(), Layout::Extended);
    assert_eq!(Agent::SerFixed(75).weights().err, 0.75 * SER_LAMBDA);
    assert_eq!(Agent::SerFixed(0).weights(), RewardWeights::NAV);
    // The conditioned env's scalar reward is u_w = R_nav + λ·w·R_err for its episode's w.
    for w in [0.0, 0.6] {
        let mut env = QuadEnv::new(EnvConfig::training(Agent::Ser));
        env.observer_mut().preference = w;
        env.reset();
        env.step(&[1.0, 0.0, 1.0, 1.0]);
        let s = env.step(&[1.0, 0.0, 1.0, 1.0]);
        let u = s.objectives[0] as f64 + SER_LAMBDA * w * s.objectives[1] as f64;
        assert!((s.reward as f64 - u).abs() < 1e-5, "{} vs {u}", s.reward);
    }
}

#[derive(Debug)]
struct Fixed(Vector3<f64>);
impl IdealModel for Fixed {
    fn displacement(&self, kin: &[f32], action: &[f32; 4]) -> Vector3<f64> {
        assert_eq!(kin.len(), 12);
        assert!(action.iter().all(|a| a.abs() <= 1.0));
        self.0
    }
}

#[test]
fn the_error_state_uses_the_ideal_model_when_asked() {
    let run = |ideal: Option<Arc<dyn IdealModel>>| {
        let mut cfg = EnvConfig::training(Agent::DistErr);
        cfg.wind = Wind::Calm;
        cfg.ideal = ideal;
        let mut env = QuadEnv::new(cfg);
        env.reset();
        let (_, info) = env.step_full(&[0.0, 0.0, 1.0, -1.0]);
        (info.outcome.end, info.error_state)
    };
    let (end, e_paper) = run(None);
    // Against p_t + Δ = (0, 0, 0.05).
    assert!((e_paper - (end - Vector3::new(0.0, 0.0, 0.05))).norm() < 1e-6);
    // Against a model that predicts 3 cm up.
    let (end2, e_model) = run(Some(Arc::new(Fixed(Vector3::new(0.0, 0.0, 0.03)))));
    assert_eq!(
        end, end2,
        "the model changes the error state, not the flight"
    );
    assert!((e_model - (end - Vector3::new(0.0, 0.0, 0.03))).norm() < 1e-6);
}

#[test]
fn the_flight_task_flies_the_autopilots_loop_and_ends_at_the_arrival() {
    let mut env = QuadEnv::new(EnvConfig::flight());
    env.seed_task(5);
    let obs = env.reset();
    assert_eq!(obs.len(), flight::Layout::Flight.dim());
    let fl = env
        .flight_loop()
        .expect("the flight task flies the flight loop");
    assert!(fl.fsm.armed && fl.fsm.mode == flight::fsm::FlightMode::Guided);
    let (s0, g0) = (env.cfg.start, env.goal());
    env.reset();
    assert_ne!(
        (env.cfg.start, env.goal()),
        (s0, g0),
        "each episode draws anew"
    );
    // The residual planner's zero output is the p-controller: it gets there, the hold takes it
    // over, and once within ARR_TOL for the settle time the episode ends as a success, with the
    // arrival bonus in R_nav.
    let task = env.cfg.task.clone().unwrap();
    let mut steps = Vec::new();
    for _ in 0..500 {
        let step = env.step(&[0.0; 4]);
        let done = step.terminated || step.truncated;
        steps.push(step);
        if done {
            break;
        }
    }
    let last = steps.last().expect("the episode ended");
    assert!(
        last.terminated && !last.truncated,
        "arrived: {:?}",
        env.world().state.pos
    );
    assert!(
        last.objectives[0] > 0.0,
        "the arrival bonus outweighs the last step's time: {:?}",
        last.objectives
    );
    assert!((env.world().state.pos - env.goal()).norm() < 0.05);
    // Every second outside ARR_TOL costs time_cost; the steps flown paid it.
    let paid: f64 = steps.iter().map(|s| s.objectives[0] as f64).sum();
    assert!(
        paid < task.arrival_bonus + (s0 - g0).norm().max(4.0),
        "{paid}"
    );
    // SER_W is the parameter table's, as in flight.
    let fl = env.flight_loop().unwrap();
    let w = fl.params.get(flight::params::SER_W);
    assert_eq!(fl.stepper.observer.preference, w);
}

#[test]
fn a_flight_episode_that_leaves_the_fence_ends_as_a_crash() {
    let mut env = QuadEnv::new(EnvConfig::flight_fixed(
        Vector3::new(4.6, 0.0, 1.0),
        Vector3::new(0.0, 0.0, 1.0),
        Wind::Constant(Vector3::new(0.6, 0.0, 0.0)),
    ));
    env.reset();
    let mut crashed = None;
    for _ in 0..100 {
        let s = env.step(&[0.0; 4]);
        if s.terminated {
            crashed = Some(s);
            break;
        }
    }
    let s = crashed.expect("blown out of the fence by 0.6 N");
    assert_eq!(s.objectives[0] as f64, -FlightTask::default().crash_penalty);
    let fl = env.flight_loop().unwrap();
    assert_ne!(
        fl.fsm.fence_failsafe,
        flight::fsm::FenceFailsafe::Clear,
        "the autopilot's fence failsafe ended it"
    );
}

#[test]
fn a_flight_env_flies_what_the_model_error_says() {
    let mut env = QuadEnv::new(EnvConfig::flight());
    env.seed_task(11);
    let mut seen_weak = false;
    for _ in 0..30 {
        env.reset();
        let p = &env.world().params;
        let nominal = sim::Params::cf2x();
        assert!((p.mass / nominal.mass - 1.0).abs() <= 0.1 + 1e-12);
        assert!((p.kf / nominal.kf - 1.0).abs() <= 0.1 + 1e-12);
        seen_weak |= p.motor_gain.is_some();
    }
    assert!(seen_weak, "a weak motor now and then");
}

#[test]
fn same_actions_same_episode() {
    let run = || {
        let mut env = QuadEnv::new(EnvConfig::training(Agent::Dist));
        env.reset();
        (0..30)
            .map(|i| env.step(&[(i as f32 * 0.37).sin(), 0.2, 0.9, 0.1]).obs)
            .collect::<Vec<_>>()
    };
    assert_eq!(run(), run());
}
