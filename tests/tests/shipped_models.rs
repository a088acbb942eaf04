//! The shipped models and the committed trainer agree: training each model's recorded run again
//! for its first rollouts (the command of `scripts/train-all.sh` / `train-flight.sh`, cut short)
//! logs the same first rows of `curve.csv` as the shipped run did — every loss, return, entropy
//! and KL to the digit — so a change to the physics, the flight stack or the learner that would
//! make the shipped weights unreproducible fails here, in seconds, not after a million steps.

use marq_e2e::{bin, scratch};
use std::path::Path;
use std::process::Command;

/// The curve's rows without what depends on the machine (wall time, steps per second).
fn rows(csv: &Path, n: usize) -> Vec<String> {
    let text = std::fs::read_to_string(csv).unwrap_or_else(|e| panic!("{}: {e}", csv.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    assert_eq!(header[1], "wall_s");
    assert_eq!(*header.last().unwrap(), "fps");
    lines
        .take(n)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let kept: Vec<&str> = f
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != 1 && *i != f.len() - 1)
                .map(|(_, v)| *v)
                .collect();
            kept.join(",")
        })
        .collect()
}

fn retrains(model: &str, args: &[&str], steps: u64, n_rows: usize) {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../models")
        .join(model);
    let out = scratch(&format!("retrain-{}", model.replace('/', "-"))).join(model);
    let st = Command::new(bin("policy"))
        .args(["train", "--quiet", "--steps", &steps.to_string(), "--out"])
        .arg(&out)
        .args(args)
        .status()
        .expect("policy runs");
    assert!(st.success(), "{model}: policy train failed");
    let (ours, theirs) = (
        rows(&out.join("curve.csv"), n_rows),
        rows(&shipped.join("curve.csv"), n_rows),
    );
    assert_eq!(
        ours.len(),
        n_rows,
        "{model}: the short run logged its rollouts"
    );
    assert_eq!(
        ours, theirs,
        "{model}: the committed trainer no longer reproduces the shipped run; retrain it with its script"
    );
}

#[test]
fn the_paper_agents_retrain_as_shipped() {
    for agent in ["dist-err", "baseline", "dist", "dist-err-u"] {
        retrains(agent, &["--agent", agent, "--seed", "0"], 3 * 2048, 3);
    }
    retrains(
        "dist-err-seed1",
        &["--agent", "dist-err", "--seed", "1"],
        2 * 2048,
        2,
    );
}

#[test]
fn the_lstm_agent_retrains_as_shipped() {
    retrains("lstm", &["--agent", "lstm", "--seed", "0"], 2 * 1024, 2);
}

#[test]
fn the_flight_planner_retrains_as_shipped() {
    // Its learning rate anneals over the run's 6M steps (train-flight.sh): the short run keeps that schedule.
    let args = [
        "--agent",
        "ser",
        "--profile",
        "flight",
        "--seed",
        "0",
        "--set",
        "ppo.anneal_lr_steps=6000000",
    ];
    retrains("flight", &args, 3 * 2048, 3);
}
