//! Gathers the paper's evidence from the shipped models: finds each agent's trained seeds in
//! `models/`, flies the evaluation grid, measures the error statistics, runs the random walk, and
//! writes data, figures and `docs/results.md`. The I/O shell around `experiments` and `report`.

use crate::env::Agent;
use crate::experiments::eval::{self, Direction};
use crate::experiments::random_walk;
use crate::output::{write_csv, write_json};
use crate::report::{self, AgentResults, Inputs, Training};
use autopilot::net::Policy;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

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

/// One trained seed's training facts, evaluation grid and error statistics.
type SeedResult = (Training, Vec<eval::Episode>, eval::ErrorStats);

/// Evaluate every trained agent found in `models` (all seeds in parallel).
pub fn evaluate(models: &Path) -> Result<Vec<AgentResults>, String> {
    let mut out = Vec::new();
    for agent in Agent::ALL {
        let dirs = model_dirs(models, agent);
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
                        "{}: card says obs_dim {} but {} takes {}; retrain with `policy train --agent {}`",
                        d.display(),
                        card.obs_dim,
                        agent.name(),
                        agent.layout().dim(),
                        agent.name()
                    ));
                }
                let grid = eval::grid_with(agent, &mut p, ideal.clone());
                let ep = eval::episode_with(agent, &mut p, Direction::Xyz, 0.075, ideal.clone());
                let stats = eval::error_stats(agent.name(), &ep);
                let t = Training {
                    seed: card.seed,
                    steps: card.steps,
                    wall_s: card.train_wall_s,
                    final_mean_return: card.final_mean_return.unwrap_or(f64::NAN),
                };
                Ok((t, grid, stats))
            })
            .collect();
        let mut r = AgentResults {
            agent: agent.name().to_string(),
            training: vec![],
            runs: vec![],
            err_stats: vec![],
        };
        for s in per_seed {
            let (t, g, e) = s?;
            r.training.push(t);
            r.runs.push(g);
            r.err_stats.push(e);
        }
        out.push(r);
    }
    Ok(out)
}

/// Write the evaluation data: `data/eval-<agent>.json`, `data/metrics.csv`,
/// `data/err-stats/<agent>.json` (seed 0, the reachability input) and all seeds beside it.
pub fn write_eval(agents: &[AgentResults], docs: &Path) -> Result<(), String> {
    let data = docs.join("data");
    for a in agents {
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
        &data.join("metrics.csv"),
        &report::METRICS_HEADER,
        report::metrics_rows(agents),
    )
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
    }
    report::eval_figures(&inputs, &docs.join("figures"))?;
    crate::figures::training_disturbances(&docs.join("figures/train_dists.png"))?;
    let md = report::render(&inputs);
    crate::output::write_atomic(&docs.join("results.md"), md.as_bytes())?;
    Ok(md)
}
