//! Running a sweep on this machine: up to `jobs` trials at once, each a child process
//! (`policy sweep FILE --trial K`) with its share of the cores, its output in
//! `OUT/logs/trial-K.log`. A trial whose model is already there is skipped, and one with a
//! partial run resumes it, so a sweep that was stopped picks up where it was. Once `stop` is set
//! (Ctrl-C, which the running trials receive too and stop on, saving what they have) no more
//! trials start; those not run and those stopped are marked `stopped`.

use super::{Outcome, Sweep};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};

/// Runs every trial of `sweep` with `policy` (this binary) as the trainer; returns the outcomes
/// in trial order.
pub fn run(
    sweep: &Sweep,
    policy: &Path,
    jobs: usize,
    force: bool,
    stop: &AtomicBool,
) -> Result<Vec<Outcome>, String> {
    let logs = sweep.out.join("logs");
    std::fs::create_dir_all(&logs).map_err(|e| format!("cannot write {}: {e}", logs.display()))?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let jobs = jobs.clamp(1, sweep.trials.len().max(1));
    let threads = (cores / jobs).max(1);
    let mut pending: Vec<usize> = (0..sweep.trials.len()).rev().collect();
    let mut running: Vec<(usize, Child)> = Vec::new();
    let mut outcomes: Vec<Option<Outcome>> = vec![None; sweep.trials.len()];
    while !pending.is_empty() || !running.is_empty() {
        if stop.load(Ordering::SeqCst) {
            for k in pending.drain(..) {
                outcomes[k] = Some(outcome(
                    sweep,
                    k,
                    "stopped",
                    Some("not started: the sweep was stopped".into()),
                ));
            }
        }
        while running.len() < jobs {
            let Some(k) = pending.pop() else { break };
            let t = &sweep.trials[k];
            let dir = sweep.model_dir(t);
            if !force && learn::train::finished(&dir) {
                outcomes[k] = Some(outcome(sweep, k, "skipped", None));
                continue;
            }
            let log_path = logs.join(format!("trial-{k}.log"));
            let log = std::fs::File::create(&log_path)
                .map_err(|e| format!("cannot write {}: {e}", log_path.display()))?;
            let err = log.try_clone().map_err(|e| e.to_string())?;
            let mut cmd = Command::new(policy);
            cmd.arg("sweep")
                .arg(&sweep.file)
                .args(["--trial", &k.to_string(), "--quiet"])
                .env("RAYON_NUM_THREADS", threads.to_string())
                .stdin(Stdio::null())
                .stdout(log)
                .stderr(err);
            if force {
                cmd.arg("--force");
            }
            let child = cmd
                .spawn()
                .map_err(|e| format!("cannot start {}: {e}", policy.display()))?;
            eprintln!(
                "trial {k}: {} (log {})",
                t.name.display(),
                log_path.display()
            );
            running.push((k, child));
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
        let mut i = 0;
        while i < running.len() {
            match running[i].1.try_wait() {
                Ok(Some(status)) => {
                    let (k, _) = running.swap_remove(i);
                    let o = if status.success() {
                        outcome(sweep, k, "trained", None)
                    } else if stop.load(Ordering::SeqCst) {
                        outcome(sweep, k, "stopped", None)
                    } else {
                        let log = logs.join(format!("trial-{k}.log"));
                        let last = std::fs::read_to_string(&log)
                            .ok()
                            .and_then(|t| {
                                t.lines()
                                    .rev()
                                    .find(|l| !l.trim().is_empty())
                                    .map(String::from)
                            })
                            .unwrap_or_else(|| format!("exited with {status}"));
                        outcome(sweep, k, "failed", Some(last))
                    };
                    eprintln!("trial {k}: {}", o.status);
                    outcomes[k] = Some(o);
                }
                Ok(None) => i += 1,
                Err(e) => return Err(format!("waiting for trial {}: {e}", running[i].0)),
            }
        }
    }
    Ok(outcomes
        .into_iter()
        .map(|o| o.expect("every trial ran"))
        .collect())
}

/// The outcome of trial `k` as its model directory tells it.
pub fn outcome(sweep: &Sweep, k: usize, status: &str, error: Option<String>) -> Outcome {
    let dir = sweep.model_dir(&sweep.trials[k]);
    let card = std::fs::read_to_string(dir.join("card.json"))
        .ok()
        .and_then(|t| flight::net::ModelCard::from_json(&t).ok());
    Outcome {
        index: k,
        model_dir: dir,
        status: status.into(),
        steps: card.as_ref().map(|c| c.steps),
        wall_s: card.as_ref().map(|c| c.train_wall_s),
        final_mean_return: card.as_ref().and_then(|c| c.final_mean_return),
        error,
    }
}
