//! What each `policy` subcommand does once its arguments are parsed: the thin shells that read
//! models and data, call the library, print and write the results.

use crate::{ArrivalArgs, BenchArgs, TrainArgs};
use policy::experiments::random_walk;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

pub(crate) fn report_result(r: Result<(), String>) -> ExitCode {
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}

pub(crate) fn random_walk(steps: usize, seed: u64, out: &Path, json: bool) -> Result<(), String> {
    if steps < 2 {
        return Err("--steps must be at least 2 to estimate a covariance".into());
    }
    let r = random_walk::run(&random_walk::Config {
        steps,
        seed,
        ..Default::default()
    });
    let data = out.join("data");
    policy::output::write_json(&data.join("random-walk.json"), &r)?;
    policy::output::write_csv(
        &data.join("random-walk-errors.csv"),
        &["step", "x_e", "y_e", "z_e", "magnitude_error"],
        r.errors
            .iter()
            .zip(&r.magnitude_errors)
            .enumerate()
            .map(|(i, (e, m))| {
                vec![
                    i.to_string(),
                    e.x.to_string(),
                    e.y.to_string(),
                    e.z.to_string(),
                    m.to_string(),
                ]
            }),
    )?;
    policy::figures::random_walk(&r, &out.join("figures"))?;
    if json {
        println!("{}", serde_json::to_string(&r).map_err(|e| e.to_string())?);
    } else {
        let c = &r.stats.cov;
        println!("random walk: {} actions, seed {}", r.steps, r.seed);
        println!(
            "mean e      [{:+.5} {:+.5} {:+.5}] m",
            r.stats.mean[0], r.stats.mean[1], r.stats.mean[2]
        );
        for (i, row) in c.iter().enumerate() {
            println!(
                "cov {}      [{:.6} {:.6} {:.6}]",
                ["x", "y", "z"][i],
                row[0],
                row[1],
                row[2]
            );
        }
        println!(
            "E|e| (MC from N(mu, Sigma)) {:.5} m   (paper: 0.08168)",
            r.expected_norm_mc
        );
        println!("mean |e| (empirical)        {:.5} m", r.mean_norm_empirical);
        println!(
            "mean |a|-|executed|         {:.5} m; max |e| {:.4} m",
            r.mean_magnitude_error, r.max_norm
        );
        println!(
            "wrote {}/data/random-walk.json, random-walk-errors.csv, figures/r_walk_*.png",
            out.display()
        );
    }
    Ok(())
}

pub(crate) fn pareto(models: &Path, out: &Path, json: bool) -> Result<(), String> {
    let p = policy::pareto::run(models)?;
    policy::pareto::write(&p, out)?;
    if json {
        println!("{}", serde_json::to_string(&p).map_err(|e| e.to_string())?);
    } else {
        print!("{}", policy::pareto::section(&out.join("data"))?);
    }
    Ok(())
}

/// `policy arrival`: the arrival table of the given planners, or with `--fronts` the fronts of
/// the learned seeds against the classical grids.
pub(crate) fn arrival(a: &ArrivalArgs) -> Result<(), String> {
    use policy::experiments::arrival::{self, fronts, fronts_render};
    if a.fronts {
        let seeds = if a.policies.is_empty() {
            arrival::shipped_flight_seeds(Path::new("models"))?
        } else {
            a.policies.clone()
        };
        let sets = fronts::sets(a.random, a.gusty, a.model, a.seed);
        let f = fronts::measure(
            &seeds,
            &fronts::classical_grid(),
            &sets,
            a.hold_radius,
            a.seed,
        )?;
        if let Some(path) = &a.out {
            policy::output::write_json(path, &f)?;
        }
        if let Some(dir) = &a.figures {
            for p in fronts_render::figures(&f, dir)? {
                eprintln!("wrote {}", p.display());
            }
        }
        if a.json {
            println!("{}", serde_json::to_string(&f).map_err(|e| e.to_string())?);
        } else {
            print!("{}", fronts_render::section(&f));
        }
        return Ok(());
    }
    let policies = if a.policies.is_empty() {
        [
            "models/default",
            "models/dist-err",
            "p-controller",
            "p-controller@physical",
        ]
        .iter()
        .map(|s| s.parse())
        .collect::<Result<Vec<_>, _>>()?
    } else {
        a.policies.clone()
    };
    let mut cases = arrival::grid_cases();
    cases.extend(arrival::random_cases(a.random, a.seed));
    let gusty = arrival::gusty_cases(a.gusty, a.seed);
    let report = arrival::report(
        &policies,
        &cases,
        &gusty,
        a.w,
        a.hold_radius,
        a.random,
        a.seed,
    )?;
    if let Some(path) = &a.out {
        policy::output::write_json(path, &report)?;
    }
    if a.json {
        println!(
            "{}",
            serde_json::to_string(&report.without_flights()).map_err(|e| e.to_string())?
        );
    } else {
        print!("{}", report.table());
    }
    Ok(())
}

/// The run the flags describe: the run file, then `--set`, then the named flags.
pub(crate) fn train_settings(a: &TrainArgs) -> Result<policy::run_config::Settings, String> {
    use policy::run_config;
    use serde_json::{json, Value};
    let mut over = match &a.config {
        Some(p) => run_config::read_file(p)?,
        None => json!({}),
    };
    // A path typed on the command line is relative to where it was typed.
    let here = Path::new("");
    for s in &a.set {
        run_config::set(&mut over, s, here)?;
    }
    let mut flags = serde_json::Map::new();
    let mut flag = |k: &str, v: Option<Value>| {
        if let Some(v) = v {
            flags.insert(k.to_string(), v);
        }
    };
    flag("agent", a.agent.map(|x| x.name().into()));
    flag("profile", a.profile.map(|x| x.name().into()));
    flag("steps", a.steps.map(Value::from));
    flag("seed", a.seed.map(Value::from));
    flag("envs", a.envs.map(Value::from));
    flag("lambda", a.lambda.map(Value::from));
    flag("wind", a.wind.clone().map(Value::from));
    flag(
        "ideal_model",
        a.ideal_model
            .as_ref()
            .map(|p| p.to_string_lossy().into_owned().into()),
    );
    if let Some(p) = &a.task {
        let text =
            std::fs::read_to_string(p).map_err(|e| format!("cannot read {}: {e}", p.display()))?;
        let t: Value = serde_json::from_str(&text)
            .map_err(|e| format!("bad flight task {}: {e}", p.display()))?;
        flag("task", Some(t));
    }
    run_config::merge(&mut over, &Value::Object(flags));
    run_config::Settings::resolve(&over)
}

pub(crate) fn train(a: TrainArgs) -> ExitCode {
    let settings = match train_settings(&a) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let agent = settings.agent();
    let mut settings = settings;
    if a.out.is_none() && agent.learned_ideal() && settings.ideal_model.is_none() {
        // A run directory has no dynamics model beside it: the shipped one, as before.
        settings.ideal_model = Some(PathBuf::from("models").join("dynamics"));
    }
    let out = a.out.clone().unwrap_or_else(|| {
        policy::output::run_dir("train").join(policy::agents::model_name(
            agent,
            settings.run.profile,
            settings.seed,
        ))
    });
    let opts = policy::run_config::TrainOptions {
        resume: a.resume,
        overwrite: a.force,
        progress: !a.quiet,
        stop: Some(policy::interrupt::stop_flag()),
    };
    let report = match settings.train(&out, &opts) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    if report.stopped {
        eprintln!(
            "stopped after {} of {} steps; the model as it stands is in {} (continue with --resume)",
            report.steps,
            settings.steps,
            out.display()
        );
        return ExitCode::from(policy::interrupt::STOPPED);
    }
    println!(
        "trained {} for {} steps in {:.1} s ({:.0} steps/s); final mean return {}; model in {}",
        agent.name(),
        report.steps,
        report.wall_s,
        report.steps as f64 / report.wall_s.max(1e-9),
        report
            .final_mean_return
            .map(|r| format!("{r:.3}"))
            .unwrap_or_else(|| "n/a".into()),
        out.display()
    );
    ExitCode::SUCCESS
}

pub(crate) fn eval(models: &Path, out: &Path, json: bool, gif: bool) -> Result<(), String> {
    let agents = policy::reproduce::evaluate(models)?;
    if agents.is_empty() {
        return Err(format!(
            "no trained agents in {}; train one with `policy train --agent dist-err --out models/dist-err`",
            models.display()
        ));
    }
    policy::reproduce::write_eval(&agents, out)?;
    if gif {
        let films = policy::experiments::film::write_agent_gifs(models, &out.join("gifs"))?;
        // On stderr with --json, so stdout stays one JSON document.
        for (path, frames) in films {
            let line = format!("animation: {} ({frames} frames)", path.display());
            if json {
                eprintln!("{line}");
            } else {
                println!("{line}");
            }
        }
    }
    if json {
        println!(
            "{}",
            serde_json::to_string(&agents).map_err(|e| e.to_string())?
        );
        return Ok(());
    }
    println!(
        "{:<11} {:<4} {:>7} {:>9} {:>9} {:>9} {:>8} {:>5}",
        "agent", "dir", "N", "reward", "distance", "smooth", "ascent", "conv"
    );
    for a in &agents {
        let run = &a.runs[0];
        for e in run {
            println!(
                "{:<11} {:<4} {:>+7.3} {:>9.2} {:>9.3} {:>9.4} {:>8.3} {:>5}",
                a.agent,
                e.direction.name(),
                e.magnitude,
                e.reward,
                e.distance_travelled,
                e.smoothness,
                e.ascent_step,
                if e.converged { "yes" } else { "no" }
            );
        }
    }
    println!(
        "(seed 0 shown; all seeds in {}/data/metrics.csv)",
        out.display()
    );
    Ok(())
}

pub(crate) fn report(models: &Path, out: &Path) -> Result<(), String> {
    let t0 = std::time::Instant::now();
    policy::reproduce::report(models, out, vec![])?;
    println!(
        "wrote {}/results.md, data/ and figures/ in {:.1} s",
        out.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

pub(crate) fn fit_model(
    steps: usize,
    seed: u64,
    out: &Path,
    json: bool,
    against: Option<&Path>,
) -> Result<(), String> {
    use policy::dynamics::{self, DynamicsCard, FitConfig};
    let t0 = std::time::Instant::now();
    let data = dynamics::collect(steps, seed);
    let cfg = FitConfig {
        seed,
        ..FitConfig::default()
    };
    let (model, fit) = dynamics::fit(&data, &cfg)?;
    let mut inputs: Vec<String> = flight::Layout::Kinematic
        .names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    inputs.extend(["a_dx", "a_dy", "a_dz", "a_speed"].map(String::from));
    let card = DynamicsCard {
        kind: "ideal-dynamics".into(),
        in_dim: dynamics::IN_DIM,
        out_dim: dynamics::OUT_DIM,
        inputs,
        outputs: vec!["dx".into(), "dy".into(), "dz".into()],
        hidden: cfg.hidden.clone(),
        dataset: dynamics::DATASET.into(),
        dataset_steps: steps,
        seed,
        fit: fit.clone(),
        git_commit: policy::agents::git_commit(),
    };
    model.save(out, &card)?;
    if let Some(dir) = against {
        let other = dynamics::LearnedDynamics::load(dir)?;
        let fresh = dynamics::collect((steps / 5).max(10), seed + 1);
        let take_offs = fresh
            .x
            .chunks(dynamics::IN_DIM)
            .zip(fresh.y.chunks(dynamics::OUT_DIM))
            .filter(|(x, _)| x[2] < 0.1)
            .fold(dynamics::Dataset::default(), |mut d, (x, y)| {
                d.x.extend_from_slice(x);
                d.y.extend_from_slice(y);
                d
            });
        println!(
            "on {} fresh transitions (seed {}): RMSE {:.4} m for the new fit, {:.4} m for {}; below 0.1 m ({} transitions): {:.4} m vs {:.4} m",
            fresh.len(),
            seed + 1,
            dynamics::rmse(&model, &fresh),
            dynamics::rmse(&other, &fresh),
            dir.display(),
            take_offs.len(),
            dynamics::rmse(&model, &take_offs),
            dynamics::rmse(&other, &take_offs)
        );
    }
    if json {
        println!(
            "{}",
            serde_json::to_string(&card).map_err(|e| e.to_string())?
        );
    } else {
        println!(
            "fitted f(s, a) -> dp on {} windless transitions ({} train / {} test) in {:.1} s",
            data.len(),
            fit.n_train,
            fit.n_test,
            t0.elapsed().as_secs_f64()
        );
        println!(
            "test RMSE {:.4} m (x {:.4}, y {:.4}, z {:.4}); the closed form 0.05*a: {:.4} m; train {:.4} m",
            fit.test_rmse_m,
            fit.test_rmse_axes_m[0],
            fit.test_rmse_axes_m[1],
            fit.test_rmse_axes_m[2],
            fit.test_rmse_closed_form_m,
            fit.train_rmse_m
        );
        println!("model in {}", out.display());
    }
    Ok(())
}

/// `policy inner-loop`: the battery, as JSON or a table.
pub(crate) fn inner_loop(winds: usize, seed: u64, json: bool) -> ExitCode {
    let v = policy::experiments::inner_loop::run(winds, seed);
    if json {
        println!(
            "{}",
            serde_json::to_string(&v).expect("plain numbers serialise")
        );
        return ExitCode::SUCCESS;
    }
    println!(
        "{:<34} {:>6} {:>8} {:>9} {:>10} {:>10} {:>9} {:>9} {:>12}",
        "configuration",
        "Hz",
        "tumbled",
        "off 15 s",
        "median exc",
        "worst exc",
        "settle",
        "chatter",
        "updraft left"
    );
    for x in &v {
        println!(
            "{:<34} {:>6} {:>4}/{:<3} {:>5}/{:<3} {:>8.2} m {:>8.2} m {:>9} {:>5.2} r/s {:>10.2} m",
            x.name,
            x.control_hz,
            x.tumbled,
            x.flights,
            x.off_after_15_s,
            x.flights,
            x.median_excursion_m,
            x.worst_excursion_m,
            x.median_settle_s
                .map_or("-".into(), |s| format!("{s:.1} s")),
            x.chatter_rad_s,
            x.updraft_descent_left_m
        );
    }
    ExitCode::SUCCESS
}

/// What one `policy bench` measured: the throughput always, the rest when asked for.
struct BenchFigures {
    throughput: policy::throughput::Throughput,
    learner: Option<policy::bench::LearnerCost>,
    cost: Option<policy::train_cost::TrainCost>,
    mlp_train: Option<policy::bench::TrainSpeed>,
    lstm_train: Option<policy::bench::TrainSpeed>,
    paper_code_envs: Option<policy::bench::PaperCodeEnvs>,
}

/// `policy bench`: measure, record the training-cost file when asked, print JSON or lines.
pub(crate) fn bench(a: &BenchArgs) -> ExitCode {
    if a.train_ratio.is_some_and(|s| s < 2048) {
        eprintln!("error: --train-ratio needs at least 2048 steps (one rollout); try 200000");
        return ExitCode::from(2);
    }
    let f = match measure_bench(a) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    if let (Some(path), Some(c)) = (&a.record, &f.cost) {
        if let Err(e) = policy::output::write_json(path, c) {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    }
    if a.json {
        println!("{}", bench_json(&f));
    } else {
        print_bench(&f);
    }
    ExitCode::SUCCESS
}

fn measure_bench(a: &BenchArgs) -> Result<BenchFigures, String> {
    let throughput = policy::throughput::measure(a.actions);
    let learner = a.learner.then(policy::bench::learner_cost);
    let cost = a.train_ratio.map(policy::train_cost::measure).transpose()?;
    let speed = |agent: learn::env::Agent, steps: u64| {
        (steps > 0)
            .then(|| policy::bench::train_speed(agent, steps))
            .transpose()
    };
    Ok(BenchFigures {
        throughput,
        learner,
        cost,
        mlp_train: speed(learn::env::Agent::DistErr, a.train)?,
        lstm_train: speed(learn::env::Agent::Lstm, a.train_lstm)?,
        paper_code_envs: (a.train > 0).then(|| policy::bench::paper_code_envs(300)),
    })
}

fn bench_json(f: &BenchFigures) -> serde_json::Value {
    fn value<T: serde::Serialize>(x: &T) -> serde_json::Value {
        serde_json::to_value(x).expect("plain numbers serialise")
    }
    let mut v = value(&f.throughput);
    for (key, part) in [
        ("train_ratio", f.cost.as_ref().map(value)),
        ("learner", f.learner.as_ref().map(value)),
        ("train_dist_err", f.mlp_train.as_ref().map(value)),
        ("train_lstm", f.lstm_train.as_ref().map(value)),
        (
            "paper_code_env_steps_per_s",
            f.paper_code_envs.as_ref().map(value),
        ),
    ] {
        if let Some(p) = part {
            v[key] = p;
        }
    }
    v
}

fn print_bench(f: &BenchFigures) {
    let t = &f.throughput;
    println!("physics            {:>12.0} steps/s", t.physics_steps_per_s);
    println!("actions (2 s)      {:>12.0} /s", t.actions_per_s_full);
    println!(
        "actions (1 cm exit){:>12.0} /s ({:.1} control steps each)",
        t.actions_per_s_early_exit, t.early_exit_mean_control_steps
    );
    println!("env steps          {:>12.0} /s", t.env_steps_per_s);
    println!("flight env steps   {:>12.0} /s", t.flight_env_steps_per_s);
    println!(
        "batched ({} drones): physics {:.0} steps/s (1 thread), actions (2 s) {:.0} /s (1 thread), {:.0} /s ({} threads)",
        t.batch_drones,
        t.batch_physics_steps_per_s,
        t.batch_actions_per_s_1_thread,
        t.batch_actions_per_s,
        t.threads
    );
    if let Some(l) = &f.learner {
        println!(
            "learner: MLP minibatch {:.1} µs ({:.1} ms per 2048-step rollout, {:.1} s per 1M steps); LSTM minibatch {:.2} ms ({:.0} s per 1M steps); {} threads",
            l.mlp_minibatch_us,
            l.mlp_update_s_per_rollout * 1e3,
            l.mlp_update_s_per_1m,
            l.lstm_update_ms,
            l.lstm_update_s_per_1m,
            l.threads
        );
    }
    for (name, m) in [("dist-err", &f.mlp_train), ("lstm", &f.lstm_train)] {
        if let Some(m) = m {
            println!(
                "{name} PPO ({} steps, {} threads), s per 1M steps: scalar envs {:.1} (rollout {:.1}, update {:.1}), batched {:.1} (rollout {:.1}, update {:.1}): {:.2}×",
                m.steps,
                m.threads,
                m.scalar.wall_s_per_1m,
                m.scalar.rollout_s_per_1m,
                m.scalar.update_s_per_1m,
                m.batched.wall_s_per_1m,
                m.batched.rollout_s_per_1m,
                m.batched.update_s_per_1m,
                m.speedup
            );
        }
    }
    if let Some(p) = &f.paper_code_envs {
        println!(
            "paper-code env steps/s: 1 env scalar {:.0}, batched {:.0}; 8 envs scalar {:.0}, batched {:.0}",
            p.one_env_scalar, p.one_env_batched, p.eight_envs_scalar, p.eight_envs_batched
        );
    }
    if let Some(c) = &f.cost {
        println!(
            "training: {} {} steps {:.1} s, ser {} steps {:.1} s: ratio {:.2} (bar ≤ 3)",
            c.single_agent, c.single_steps, c.single_wall_s, c.ser_steps, c.ser_wall_s, c.ratio
        );
    }
}
