//! Gathers the paper's evidence from the shipped models: finds each agent's trained seeds in
//! `models/` (the physical profile) and `models/paper-code/` (the paper-code profile), flies the
//! evaluation grid (the deterministic episode and the paper's sampled rollout), the saved models'
//! grid from (1, 0, 0), measures the error statistics, runs the random walk, and writes data,
//! figures and `docs/results.md`. The I/O shell around `experiments` and `report`.

use crate::experiments::eval::{self, Direction, Evaluation, Noise};
use crate::experiments::random_walk;
use crate::output::{write_csv, write_json};
use crate::report::{self, AgentResults, Inputs, SavedCase, Training};
use flight::net::Policy;
use flight::Profile;
use learn::env::Agent;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// Where a profile's paper agents live under `models`: `models/` itself for the physical profile,
/// `models/paper-code/` for the paper-code profile.
pub fn profile_root(models: &Path, profile: Profile) -> PathBuf {
    match profile {
        Profile::PaperCode => models.join("paper-code"),
        _ => models.to_path_buf(),
    }
}

/// The profiles whose paper agents the report evaluates, in the order it shows them.
pub const REPORTED: [Profile; 2] = [Profile::PaperCode, Profile::Physical];

/// The trained seeds of `agent` under `models`: `models/AGENT` (seed 0) and `models/AGENT-seedN`.
pub fn model_dirs(models: &Path, agent: Agent) -> Vec<PathBuf> {
    let mut dirs = Vec::new();
    let base = models.join(agent.name());
    if base.join("card.json").exists() {
        dirs.push(base);
    }
    for s in 1..10 {
        let d = models.join(format!("{}-seed{s}", agent.name()));
        if d.join("card.json").exists() {
            dirs.push(d);
        }
    }
    dirs
}

/// One trained seed's training facts, evaluation grid, error statistics and the saved models' grid.
type SeedResult = (
    Training,
    Vec<eval::Episode>,
    eval::ErrorStats,
    Vec<SavedCase>,
);

/// The grid of the paper's saved-model runs (docs/sources.md, "The paper's code": saved artefacts): zero wind and ±half, ±full of
/// 0.1 N on x and z and of 0.05 N on xyz, from (1, 0, 0), one deterministic episode each.
pub fn saved_model_cases() -> Vec<(Direction, f64)> {
    let mut c = vec![(Direction::X, 0.0)];
    for d in Direction::ALL {
        let max = if d == Direction::Xyz { 0.05 } else { 0.1 };
        for m in [0.5 * max, max, -0.5 * max, -max] {
            c.push((d, m));
        }
    }
    c
}

/// Evaluate every trained agent of every reported profile found in `models` (all seeds in
/// parallel): the physical profile's in `models/`, the paper-code profile's in `models/paper-code/`.
pub fn evaluate(models: &Path) -> Result<Vec<AgentResults>, String> {
    let mut out = Vec::new();
    for profile in REPORTED {
        out.extend(evaluate_profile(models, profile)?);
    }
    Ok(out)
}

/// Evaluate the paper agents of one profile.
pub fn evaluate_profile(models: &Path, profile: Profile) -> Result<Vec<AgentResults>, String> {
    let root = profile_root(models, profile);
    let mut out = Vec::new();
    for agent in Agent::ALL {
        let dirs = model_dirs(&root, agent);
        if dirs.is_empty() {
            continue;
        }
        let ideal = crate::agents::ideal_for(agent, models)?;
        let per_seed: Vec<Result<SeedResult, String>> = dirs
            .par_iter()
            .map(|d| {
                let mut p = Policy::load(d).map_err(|e| format!("{}: {e}", d.display()))?;
                let card = p.card().clone();
                if card.obs_dim != agent.layout().dim() {
                    return Err(format!(
                        "{}: card says obs_dim {} but {} takes {}; retrain with `policy train --agent {} --out {}`",
                        d.display(),
                        card.obs_dim,
                        agent.name(),
                        agent.layout().dim(),
                        agent.name(),
                        d.display()
                    ));
                }
                if card.profile != profile {
                    return Err(format!(
                        "{}: trained in the {} profile, found among the {} profile's models",
                        d.display(),
                        card.profile.name(),
                        profile.name()
                    ));
                }
                let ev = Evaluation {
                    ideal: ideal.clone(),
                    ..Evaluation::paper(profile)
                };
                let noise = Noise::of_model(d, card.seed)?;
                let grid = ev.grid(agent, &mut p, Some(&noise));
                let ep = ev.episode(agent, &mut p, Direction::Xyz, 0.075, None);
                let stats = eval::error_stats(agent.name(), &ep);
                let saved_ev = Evaluation {
                    start: eval::SAVED_MODELS_START,
                    ..ev.clone()
                };
                let saved = saved_model_cases()
                    .into_iter()
                    .map(|(dir, m)| SavedCase {
                        direction: dir,
                        magnitude: m,
                        reward: saved_ev.episode(agent, &mut p, dir, m, None).reward,
                    })
                    .collect();
                let t = Training {
                    seed: card.seed,
                    steps: card.steps,
                    n_envs: card.n_envs,
                    wall_s: card.train_wall_s,
                    final_mean_return: card.final_mean_return.unwrap_or(f64::NAN),
                };
                Ok((t, grid, stats, saved))
            })
            .collect();
        let mut r = AgentResults {
            agent: agent.name().to_string(),
            profile,
            training: vec![],
            runs: vec![],
            err_stats: vec![],
            saved_start: vec![],
        };
        for s in per_seed {
            let (t, g, e, v) = s?;
            r.training.push(t);
            r.runs.push(g);
            r.err_stats.push(e);
            r.saved_start.push(v);
        }
        out.push(r);
    }
    Ok(out)
}

/// Write the evaluation data: `data/eval-<agent>.json`, `data/metrics.csv`,
/// `data/err-stats/<agent>.json` (seed 0, the reachability input) and all seeds beside it.
pub fn write_eval(agents: &[AgentResults], docs: &Path) -> Result<(), String> {
    for a in agents {
        let data = profile_data(docs, a.profile);
        write_json(&data.join(format!("eval-{}.json", a.agent)), a)?;
        if let Some(s) = a.err_stats.first() {
            write_json(&data.join("err-stats").join(format!("{}.json", a.agent)), s)?;
        }
        write_json(
            &data
                .join("err-stats")
                .join(format!("{}-all-seeds.json", a.agent)),
            &a.err_stats,
        )?;
    }
    write_csv(
        &docs.join("data").join("metrics.csv"),
        &report::METRICS_HEADER,
        report::metrics_rows(agents),
    )
}

/// Where a profile's evaluation data goes: `data/` (physical, which the reachability section
/// reads) or `data/paper-code/`.
pub fn profile_data(docs: &Path, profile: Profile) -> PathBuf {
    match profile {
        Profile::PaperCode => docs.join("data").join("paper-code"),
        _ => docs.join("data"),
    }
}

/// `policy report`: everything, from the shipped models, into `docs`.
pub fn report(models: &Path, docs: &Path, sections: Vec<String>) -> Result<String, String> {
    let rw = random_walk::run(&random_walk::Config::default());
    write_json(&docs.join("data/random-walk.json"), &rw)?;
    crate::figures::random_walk(&rw, &docs.join("figures"))?;
    let agents = evaluate(models)?;
    let mut inputs = Inputs {
        random_walk: rw,
        agents,
        sections,
        command: "policy report".into(),
    };
    write_eval(&inputs.agents, docs)?;
    // Reachability reads the error statistics just written.
    inputs
        .sections
        .push(crate::reachability::report::section(models, docs)?);
    // Multi-objective: the conditioned policy's front against the array's, when they are shipped.
    if models.join("ser").join("card.json").exists() {
        let p = crate::pareto::run(models)?;
        crate::pareto::write(&p, docs)?;
        // The section with the λ sweep filed beside it.
        inputs
            .sections
            .push(crate::pareto::section(&docs.join("data"))?);
    }
    // The product's planner: the arrival test, when the flight planner is shipped.
    if models.join("flight").join("card.json").exists() {
        let a = crate::experiments::arrival::shipped(models)?;
        write_json(&docs.join("data/arrival.json"), &a.without_flights())?;
        inputs
            .sections
            .push(crate::experiments::arrival::section(&a));
        // Against classical control: the fronts of time to arrive against action error.
        use crate::experiments::arrival::{fronts, fronts_render};
        let seeds = crate::experiments::arrival::shipped_flight_seeds(models)?;
        let sets = fronts::sets(
            fronts::STEADY_CASES,
            fronts::GUSTY_CASES,
            fronts::MODEL_CASES,
            0,
        );
        let f = fronts::measure(
            &seeds,
            &fronts::classical_grid(),
            &sets,
            flight::params::DEFAULT_HOLD_RAD_M,
            0,
        )?;
        write_json(&docs.join("data/fronts.json"), &f)?;
        fronts_render::figures(&f, &docs.join("figures"))?;
        inputs.sections.push(fronts_render::section(&f));
    }
    report::eval_figures(&inputs, &docs.join("figures"))?;
    crate::figures::training_disturbances(&docs.join("figures/train_dists.png"))?;
    let md = report::render(&inputs);
    crate::output::write_atomic(&docs.join("results.md"), md.as_bytes())?;
    Ok(md)
}
