use super::*;

#[test]
fn the_case_sets_are_the_grid_and_a_seeded_random_draw_inside_the_fence() {
    let g = grid_cases();
    assert_eq!(g.len(), 15);
    assert!(g
        .iter()
        .any(|c| c.name == "xyz +0.075" && c.wind == [0.075; 3]));
    let r = random_cases(300, 1);
    assert_eq!(r, random_cases(300, 1));
    assert_ne!(r, random_cases(300, 2));
    for c in &r {
        assert!(FENCE.contains(&Vector3::from(c.start)) && FENCE.contains(&Vector3::from(c.goal)));
        assert!(c.wind.iter().all(|w| w.abs() <= 0.15));
    }
    assert!(
        r.iter().filter(|c| c.start[2] == 0.0).count() > 100,
        "half start on the floor"
    );
    assert!("p-controller@physical".parse::<Planner>().unwrap().profile == Some(Profile::Physical));
    assert!("p-controller@paper".parse::<Planner>().is_err());
}

fn models() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models")
}

#[test]
fn seeds_group_into_families_and_the_section_shows_each_once() {
    assert_eq!(family("models/flight-seed2"), "flight");
    assert_eq!(family("/x/models/dist-err"), "dist-err");
    assert_eq!(family("p-controller@physical"), "p-controller@physical");
    assert_eq!(family("models/ser-seedling"), "ser-seedling");
    let s = |planner: &str, rate: f64| Summary {
        planner: planner.into(),
        profile: "flight".into(),
        w: 0.5,
        cases: 10,
        arrived: (rate * 10.0) as usize,
        arrival_rate: rate,
        grid_arrived: 3,
        random_arrived: 7,
        median_time_to_arrive_s: Some(20.0),
        mean_time_to_arrive_s: Some(21.0),
        mean_final_error_m: 0.0,
        max_final_error_m: 0.0,
        median_path_ratio: 1.2,
        mean_action_error_m: 0.08,
        median_action_error_m: 0.08,
        breaches: 0,
        held_error_xyz_0075_m: Some(0.001),
        mean_hold_time_s: Some(2.0),
        mean_planner_distance_share: Some(0.97),
        flights: vec![],
    };
    let r = Report {
        hold_radius_m: 0.1,
        grid_cases: 3,
        random_cases: 7,
        seed: 0,
        arrival_tolerance_m: 0.05,
        hold_s: 10.0,
        planners: vec![
            s("models/flight", 1.0),
            s("models/flight-seed1", 0.9),
            s("p-controller", 1.0),
        ],
        preference: vec![],
        gusty_cases: 0,
        gusty: vec![],
    };
    let md = section(&r);
    assert!(md.contains("| flight | 2 | 95.0 ± 7.1 |"), "{md}");
    assert!(md.contains("| p-controller | 1 | 100.0 |"), "{md}");
    assert!(
        !md.contains("Gusts and wind steps"),
        "no gusty table without gusty cases"
    );
    assert_eq!(
        md.matches("| flight |").count(),
        2,
        "one row per family in each table"
    );
    let r = Report {
        gusty_cases: 10,
        gusty: vec![s("models/flight", 0.8), s("p-controller", 0.6)],
        ..r
    };
    let md = section(&r);
    assert!(md.contains("Gusts and wind steps: 10 more cases"), "{md}");
    assert!(md.contains("| flight | 1 | 80.0 |"), "{md}");
}

#[test]
fn the_shipped_default_is_the_flight_planner_through_a_relative_symlink() {
    let link = models().join("default");
    assert_eq!(
        std::fs::read_link(&link).unwrap(),
        std::path::Path::new("flight")
    );
    let c = planner::choose(link.to_str().unwrap(), None, None).unwrap();
    assert_eq!(c.profile, Profile::Flight);
    assert_eq!(c.config, flight::Config::flight());
    assert!(c.residual);
    assert_eq!(c.brain.layout(), flight::Layout::Flight);
}

#[test]
fn the_shipped_flight_planners_arrive_where_the_p_controller_does_and_serw_moves_them() {
    // A small seeded set (the full one is `policy arrival`): every seed arrives in every case
    // the p-controller does, and w = 1 errs less than w = 0.
    let mut cases = grid_cases();
    cases.extend(random_cases(20, 11));
    let pc = run(&"p-controller".parse().unwrap(), &cases, 0.5, 0.1).unwrap();
    for name in ["flight", "flight-seed1", "flight-seed2"] {
        let p: Planner = models().join(name).to_str().unwrap().parse().unwrap();
        let s = run(&p, &cases, 0.5, 0.1).unwrap();
        assert!(
            s.arrived >= pc.arrived,
            "{name}: {} vs {}",
            s.arrived,
            pc.arrived
        );
        assert_eq!(s.breaches, 0, "{name}");
        let (lo, hi) = (
            run(&p, &cases, 0.0, 0.1).unwrap(),
            run(&p, &cases, 1.0, 0.1).unwrap(),
        );
        assert!(
            hi.mean_action_error_m < lo.mean_action_error_m,
            "{name}: w = 1 {} vs w = 0 {}",
            hi.mean_action_error_m,
            lo.mean_action_error_m
        );
    }
}

#[test]
fn the_p_controller_arrives_in_calm_air_and_the_figures_add_up() {
    let case = Case {
        name: "calm".into(),
        start: [0.5, 0.0, 0.0],
        goal: [0.0, 0.0, 1.0],
        wind: [0.0; 3],
        gusts: None,
        model: None,
        limit_s: None,
    };
    let f = fly("p-controller", None, &case, 0.5, 0.1).unwrap();
    assert!(f.arrived, "{f:?}");
    assert!(f.final_error_m <= ARR_TOL_M && f.held_error_m <= ARR_TOL_M);
    assert!(
        f.path_ratio >= 1.0 - 1e-9,
        "no path is shorter than the straight line"
    );
    assert!(f.time_to_arrive_s.unwrap() > 0.0 && f.rl_steps > 0);
    assert_eq!(f.breach_periods, 0);
    assert!(
        f.hold_time_s < HOLD_S,
        "the hold's time before the arrival window, not the window: {f:?}"
    );
    // A wind the motors cannot beat: 0.6 N sideways needs more than the CF2X's thrust.
    let storm = Case {
        wind: [0.6, 0.0, 0.0],
        ..case
    };
    let f = fly("p-controller", None, &storm, 0.5, 0.1).unwrap();
    assert!(!f.arrived && f.final_error_m > ARR_TOL_M);
}

/// Model-error cases fly a vehicle off the nominal one: a weak motor or a late estimate in each,
/// the same for the same seed.
#[test]
fn model_error_cases_fly_an_off_nominal_vehicle() {
    let cases = model_cases(10, 4);
    assert_eq!(cases, model_cases(10, 4));
    for (i, c) in cases.iter().enumerate() {
        let m = c.model.expect("every case has a model error");
        assert_eq!(m.motor_gain.is_some(), i % 2 == 0, "{c:?}");
        assert_eq!(m.latency_periods > 0, i % 2 == 1, "{c:?}");
        assert!((m.mass_scale - 1.0).abs() <= 0.1 && (m.thrust_scale - 1.0).abs() <= 0.1);
    }
    let calm = Case {
        name: "late and weak".into(),
        start: [0.5, 0.0, 0.0],
        goal: [0.0, 0.0, 1.0],
        wind: [0.0; 3],
        gusts: None,
        model: Some(ModelError {
            mass_scale: 1.1,
            thrust_scale: 0.9,
            motor_gain: Some([0.9, 1.0, 1.0, 1.0]),
            latency_periods: 2,
        }),
        limit_s: None,
    };
    assert!(fly("p-controller", None, &calm, 0.5, 0.1).unwrap().arrived);
}

/// Every gusty case steps and gusts within the first 30 s, the same for the same seed, and a
/// gust the motors cannot beat blows the vehicle off course where the calm case arrives.
#[test]
fn gusty_cases_step_and_gust_and_the_schedule_is_flown() {
    let cases = gusty_cases(20, 3);
    assert_eq!(cases, gusty_cases(20, 3));
    for c in &cases {
        let g = c.gusts.as_ref().unwrap();
        // Steady, the step, a gust's start and end: at least four segments.
        assert!(g.len() >= 4, "{c:?}");
        assert_eq!(g[0].0, 0.0);
        assert!(g.iter().all(|(t, _)| *t < GUST_HORIZON_S + 2.0));
        assert!(g.windows(2).all(|w| w[0].0 < w[1].0));
    }
    let calm = Case {
        name: "calm".into(),
        start: [0.5, 0.0, 0.0],
        goal: [0.0, 0.0, 1.0],
        wind: [0.0; 3],
        gusts: Some(vec![(0.0, [0.0; 3])]),
        model: None,
        limit_s: None,
    };
    assert!(fly("p-controller", None, &calm, 0.5, 0.1).unwrap().arrived);
    let storm = Case {
        gusts: Some(vec![(0.0, [0.0; 3]), (1.0, [0.6, 0.0, 0.0])]),
        ..calm
    };
    assert!(!fly("p-controller", None, &storm, 0.5, 0.1).unwrap().arrived);
}
