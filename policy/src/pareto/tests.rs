use super::*;

#[test]
fn hypervolume_matches_hand_computed_fronts() {
    let r = (0.0, 0.0);
    assert_eq!(hypervolume(&[], r), 0.0);
    assert_eq!(hypervolume(&[(2.0, 3.0)], r), 6.0);
    // Staircase (3,1), (2,2), (1,3): 3·1 + 2·1 + 1·1 = 6.
    assert_eq!(hypervolume(&[(1.0, 3.0), (3.0, 1.0), (2.0, 2.0)], r), 6.0);
    // A dominated point and a duplicate add nothing.
    assert_eq!(
        hypervolume(
            &[(1.0, 3.0), (3.0, 1.0), (2.0, 2.0), (1.5, 1.5), (2.0, 2.0)],
            r
        ),
        6.0
    );
    // Negative objectives against a negative reference: (−1, −2) and (−2, −1) vs (−4, −4):
    // 3·2 + 2·1 = 8.
    assert_eq!(
        hypervolume(&[(-1.0, -2.0), (-2.0, -1.0)], (-4.0, -4.0)),
        8.0
    );
    // Points beyond the reference on either axis count for nothing.
    assert_eq!(hypervolume(&[(-5.0, 0.0), (0.0, -5.0)], (-4.0, -4.0)), 0.0);
}

fn fake_point(w: f64, nav: f64, err: f64, mm: f64, converged: usize) -> Point {
    Point {
        w,
        nav,
        err,
        utility: nav,
        distance_travelled: 0.0,
        smoothness: 0.0,
        action_error_mm: mm,
        grid_nav: nav,
        grid_err: err,
        converged,
        diverged: 0,
        cases: 15,
        case_nav: vec![],
        case_final_distance: vec![],
    }
}

fn fake_pareto(lambda: f64, c: Vec<Point>, a: Vec<Point>) -> Pareto {
    let (c, a) = (
        Front::new("conditioned", c, &[], 0.0),
        Front::new("array", a, &[], 0.0),
    );
    Pareto {
        front_cases: vec![],
        reference: FIXED_REFERENCE,
        lambda,
        hv_ratio: Some(c.hypervolume / a.hypervolume),
        eum_difference: None,
        spearman_conditioned: finite(c.spearman_action_error()),
        spearman_array: finite(a.spearman_action_error()),
        conditioned: c,
        array: a,
        seeds: vec![],
        array_seeds: vec![],
        single_objective_wall_s: None,
        flight: None,
    }
}

#[test]
fn the_lambda_sweep_lists_each_scale_in_order_with_its_ends() {
    let ends = |nav0, nav1, mm0, mm1, c0, c1| {
        vec![
            fake_point(0.0, nav0, -1.0, mm0, c0),
            fake_point(1.0, nav1, -0.5, mm1, c1),
        ]
    };
    let runs = [
        fake_pareto(
            100.0,
            ends(-60.0, -95.0, 47.0, 30.5, 9, 2),
            ends(-42.0, -91.0, 38.0, 28.0, 14, 0),
        ),
        fake_pareto(
            10.0,
            ends(-31.4, -33.7, 45.5, 40.4, 11, 12),
            ends(-42.8, -32.1, 37.9, 42.0, 14, 13),
        ),
    ];
    let md = render_sweep(&runs);
    let rows: Vec<&str> = md.lines().filter(|l| l.starts_with("| 1")).collect();
    assert_eq!(rows.len(), 2, "{md}");
    // Ordered by λ, whatever order the files came in.
    assert!(
        rows[0].starts_with("| 10 |") && rows[1].starts_with("| 100 |"),
        "{md}"
    );
    assert!(
        rows[0].contains("| -31.4 → -33.7 | 45.5 → 40.4 | 11 → 12 |"),
        "{}",
        rows[0]
    );
    assert!(rows[1].contains("| 14 → 0 |"), "{}", rows[1]);
    // Both action errors fall with w, so ρ = −1 on both fronts of both scales... except the
    // λ = 10 array, whose error rises.
    assert!(rows[1].contains("| -1.00 | -1.00 |"), "{}", rows[1]);
    assert!(rows[0].contains("| -1.00 | 1.00 |"), "{}", rows[0]);
}

#[test]
fn the_seed_spread_table_lines_up_each_w_across_seeds() {
    let front = |mm: [f64; 3]| {
        vec![
            fake_point(0.0, -30.0, -0.9, mm[0], 12),
            fake_point(0.5, -31.0, -0.85, mm[1], 12),
            fake_point(1.0, -32.0, -0.8, mm[2], 12),
        ]
    };
    let mut p = fake_pareto(10.0, front([45.0, 43.0, 40.0]), front([38.0, 40.0, 42.0]));
    p.seeds = vec![
        Front::new("seed 1", front([43.0, 41.0, 39.0]), &[], 0.0),
        Front::new("seed 2", front([47.0, 45.0, 41.0]), &[], 0.0),
    ];
    let md = render_section(&p);
    assert!(
        md.contains("| w | seed 0 | seed 1 | seed 2 | mean | sd |"),
        "{md}"
    );
    assert!(
        md.contains("| 0.00 | 45.0 | 43.0 | 47.0 | 45.0 | 2.0 |"),
        "{md}"
    );
    assert!(
        md.contains("| 1.00 | 40.0 | 39.0 | 41.0 | 40.0 | 1.0 |"),
        "{md}"
    );
    assert!(
        md.contains("| ρ(w, action error) | -1.00 | -1.00 | -1.00 | | |"),
        "{md}"
    );
    // A second array seed: its own row and table, and the ratio against the array mean.
    p.array_seeds = vec![Front::new(
        "array seed 1",
        front([40.0, 39.0, 38.0]),
        &[],
        0.0,
    )];
    let md = render_section(&p);
    assert!(md.contains("**array seed 1**"), "{md}");
    assert!(
        md.contains("Against the mean hypervolume of the 2 array seeds"),
        "{md}"
    );
}

#[test]
fn the_judging_reference_sits_below_the_nadir_and_eum_and_igd_rank_fronts() {
    let a = [(-10.0, -1.0), (-12.0, -0.5)];
    let b = [(-11.0, -0.9)];
    let pool: Vec<(f64, f64)> = a.iter().chain(&b).copied().collect();
    let r = nadir_reference(&pool);
    assert!((r.0 - (-12.0 - 0.2)).abs() < 1e-12 && (r.1 - (-1.0 - 0.05)).abs() < 1e-12);
    // Every point adds to its front's hypervolume against it.
    assert!(hypervolume(&a, r) > hypervolume(&a[..1], r));
    // EUM at λ = 2 over w ∈ {0, 1}: a offers max(−10, −12) = −10 at w = 0 and max(−12, −13) = −12
    // at w = 1; b offers −11 and −12.8.
    assert!((expected_utility(&a, 2.0, &[0.0, 1.0]) - (-11.0)).abs() < 1e-12);
    assert!((expected_utility(&b, 2.0, &[0.0, 1.0]) - (-11.9)).abs() < 1e-12);
    // IGD: a is the pooled non-dominated set itself (b is dominated by neither but adds no
    // ground): a covers its own points, b is away from both.
    let target: Vec<(f64, f64)> = non_dominated(&pool).into_iter().map(|i| pool[i]).collect();
    assert_eq!(igd(&a, &a, (1.0, 1.0)), 0.0);
    assert!(igd(&b, &target, (2.0, 0.5)) > 0.0);
    // Judging two fronts together sets the same reference on both.
    let front = |xy: &[(f64, f64)]| {
        Front::new(
            "f",
            xy.iter()
                .map(|&(nav, err)| Point {
                    w: 0.0,
                    nav,
                    err,
                    utility: nav,
                    distance_travelled: 0.0,
                    smoothness: 0.0,
                    action_error_mm: 0.0,
                    grid_nav: nav,
                    grid_err: err,
                    converged: 0,
                    diverged: 0,
                    cases: 1,
                    case_nav: vec![],
                    case_final_distance: vec![],
                })
                .collect(),
            &[],
            0.0,
        )
    };
    let (mut fa, mut fb) = (front(&a), front(&b));
    let rr = judge_all(vec![&mut fa, &mut fb], 2.0);
    assert_eq!(rr, r);
    assert!((fa.hypervolume - hypervolume(&a, r)).abs() < 1e-12);
    assert!(fb.best_point_share == 1.0 && fa.best_point_share < 1.0);
}

#[test]
fn non_dominated_and_spearman() {
    let pts = [(1.0, 3.0), (3.0, 1.0), (2.0, 2.0), (1.5, 1.5), (1.0, 3.0)];
    assert_eq!(non_dominated(&pts), vec![0, 1, 2, 4]);
    assert!((spearman(&[1.0, 2.0, 3.0, 4.0], &[10.0, 20.0, 25.0, 100.0]) - 1.0).abs() < 1e-12);
    assert!((spearman(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
    // Ties: ranks [1.5, 1.5, 3] vs [1, 2, 3] → ρ = 0.866.
    assert!((spearman(&[1.0, 1.0, 2.0], &[1.0, 2.0, 3.0]) - 0.75f64.sqrt()).abs() < 1e-9);
    assert!(spearman(&[1.0, 1.0], &[1.0, 2.0]).is_nan());
}

#[test]
fn the_error_objective_follows_the_leaky_state() {
    // e₁ = (0.1, 0, 0) → −0.01; e₂ = (0, 0.1, 0) + 0.5·e₁ = (0.05, 0.1, 0) → −0.0125.
    let r = episode_err(&[[0.1, 0.0, 0.0], [0.0, 0.1, 0.0]], 0.5);
    assert!((r - (-0.0225)).abs() < 1e-12, "{r}");
}

// On the shipped models (models/ser, models/ser-array): the conditioned sweep is flown once.
fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../models")
}

/// (conditioned, array) on the common case set, flown once for all tests.
fn fronts() -> &'static (Front, Front) {
    static F: std::sync::OnceLock<(Front, Front)> = std::sync::OnceLock::new();
    F.get_or_init(|| {
        let runs = evaluate_conditioned(&models().join("ser"), &sweep()).unwrap();
        let aruns = evaluate_array(&array_dirs(&models())).unwrap();
        let all: Vec<&[Episode]> = runs.iter().chain(&aruns).map(|r| &r.1[..]).collect();
        let keep = common_cases(&all);
        (
            Front::new("conditioned", points(&runs, &keep), &[], 0.0),
            Front::new("array", points(&aruns, &keep), &[], 0.0),
        )
    })
}

#[test]
fn every_shipped_seed_errs_less_as_w_rises() {
    for name in ["ser", "ser-seed1", "ser-seed2"] {
        let runs = evaluate_conditioned(&models().join(name), &sweep()).unwrap();
        let all: Vec<&[Episode]> = runs.iter().map(|r| &r.1[..]).collect();
        let f = Front::new(name, points(&runs, &common_cases(&all)), &[], 0.0);
        let rho = f.spearman_action_error();
        assert!(rho < 0.0, "{name}: ρ = {rho}");
    }
}

#[test]
fn the_shipped_policy_errs_less_as_w_rises() {
    let f = &fronts().0;
    let rho = f.spearman_action_error();
    let table: Vec<(f64, f64)> = f.points.iter().map(|p| (p.w, p.action_error_mm)).collect();
    assert!(rho < 0.0, "ρ = {rho}, (w, mm): {table:?}");
    // And the ends are not a tie: w = 1 flies with less action error than w = 0.
    let (first, last) = (&f.points[0], f.points.last().unwrap());
    assert!(last.action_error_mm < first.action_error_mm, "{table:?}");
}

#[test]
fn the_ser_w_change_mid_flight_reaches_the_policy_without_a_jump() {
    let mut p = load(&models().join("ser"), Agent::Ser).unwrap();
    let f = flight(&mut p, Vector3::repeat(0.075), 0.5, 0.9);
    // The switch happens where the demo's does (halfway along x): before the half-episode
    // fallback, so the halfway rule fired. From there on the policy's input carries the new w.
    assert!(
        f.switch_step > 0 && f.switch_step < f.w.len() / 2,
        "{}",
        f.switch_step
    );
    assert!(f.w[..f.switch_step].iter().all(|&w| w == 0.5));
    assert!(f.w[f.switch_step..].iter().all(|&w| w == 0.9));
    // The policy reads w: the preference alone moves its command.
    assert!(f.w_sensitivity_mm > 0.5, "{} mm", f.w_sensitivity_mm);
    // Every commanded Δ is within one step's bound, and the switch changes it by no more than
    // the policy's ordinary step-to-step changes do.
    assert!(f
        .delta
        .iter()
        .all(|d| d.iter().all(|x| x.abs() <= f.step_bound_m + 1e-12)));
    assert!(
        f.switch_change_m <= f.max_other_change_m,
        "{} vs {}",
        f.switch_change_m,
        f.max_other_change_m
    );
}

#[test]
fn the_shipped_conditioned_front_is_within_10_percent_of_the_arrays() {
    // Judged together, against the nadir of both fronts (the report's reference).
    let (mut c, mut array) = fronts().clone();
    judge_all(vec![&mut c, &mut array], SER_LAMBDA);
    assert!(array.hypervolume > 0.0);
    assert!(
        c.hypervolume >= 0.9 * array.hypervolume,
        "conditioned {} vs array {}",
        c.hypervolume,
        array.hypervolume
    );
}
