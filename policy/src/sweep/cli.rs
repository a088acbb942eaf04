//! `policy sweep FILE`: the command line of a sweep. Runs every trial here, one trial, lists the
//! trials, or writes the Slurm array script; a bad sweep file is refused before anything runs.

use super::{local, run_trial, slurm, Outcome, Sweep};
pub use crate::reachability::cli::CliError;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// The sweep file (TOML if it ends in .toml, else JSON): out, jobs, [base] (a run file),
    /// [grid] (lists of values), [slurm].
    pub file: PathBuf,
    /// Trials at once on this machine (default: the file's `jobs`, else 1); the cores are shared
    /// out among them.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=256))]
    pub jobs: Option<u64>,
    /// Run only trial K, in this process (what a Slurm array task or a Ray trial runs).
    #[arg(long, value_name = "K")]
    pub trial: Option<usize>,
    /// List the trials and their model directories instead of running them.
    #[arg(long, conflicts_with_all = ["trial", "slurm"])]
    pub list: bool,
    /// Write the Slurm array script (sbatch) to FILE, or to stdout with `-`.
    #[arg(long, value_name = "FILE", conflicts_with = "trial")]
    pub slurm: Option<PathBuf>,
    /// Retrain trials whose model is already there.
    #[arg(long)]
    pub force: bool,
    /// No progress bar (a trial run alone shows one otherwise).
    #[arg(long)]
    pub quiet: bool,
    /// Print the list or the outcomes as JSON.
    #[arg(long)]
    pub json: bool,
}

fn usage(message: String) -> CliError {
    CliError { message, code: 2 }
}

fn failed(message: String) -> CliError {
    CliError { message, code: 1 }
}

pub fn run(a: &SweepArgs) -> Result<(), CliError> {
    let sweep = Sweep::read(&a.file).map_err(usage)?;
    if a.list {
        return list(&sweep, a.json);
    }
    let exe = std::env::current_exe()
        .map_err(|e| failed(format!("cannot find the policy binary: {e}")))?;
    if let Some(path) = &a.slurm {
        let script = slurm::script(&sweep, &exe);
        let logs = sweep.out.join("logs");
        std::fs::create_dir_all(&logs)
            .map_err(|e| failed(format!("cannot write {}: {e}", logs.display())))?;
        if path.as_os_str() == "-" {
            print!("{script}");
        } else {
            std::fs::write(path, &script)
                .map_err(|e| failed(format!("cannot write {}: {e}", path.display())))?;
            eprintln!(
                "wrote {} ({} array tasks); submit it with `sbatch {}`",
                path.display(),
                sweep.trials.len(),
                path.display()
            );
        }
        return Ok(());
    }
    if let Some(k) = a.trial {
        sweep.trial(k).map_err(usage)?;
        let dir = sweep.model_dir(&sweep.trials[k]);
        let stop = crate::interrupt::stop_flag();
        return match run_trial(&sweep, k, a.force, !a.quiet, Some(&stop)).map_err(failed)? {
            None => {
                println!(
                    "trial {k}: {} is already trained (--force retrains it)",
                    dir.display()
                );
                Ok(())
            }
            Some(r) if r.stopped => Err(CliError {
                message: format!(
                    "trial {k}: stopped after {} steps; the model as it stands is in {}, and running the trial again resumes it",
                    r.steps,
                    dir.display()
                ),
                code: crate::interrupt::STOPPED,
            }),
            Some(r) => {
                println!(
                    "trial {k}: trained {} steps in {:.1} s; final mean return {}; model in {}",
                    r.steps,
                    r.wall_s,
                    r.final_mean_return
                        .map(|x| format!("{x:.3}"))
                        .unwrap_or_else(|| "n/a".into()),
                    dir.display()
                );
                Ok(())
            }
        };
    }
    let jobs = a.jobs.map(|j| j as usize).or(sweep.jobs).unwrap_or(1);
    // Ctrl-C reaches the trials too (one process group): each saves what it has, and the sweep
    // starts no more of them and waits for them to do so.
    let stop = crate::interrupt::stop_flag();
    let outcomes = local::run(&sweep, &exe, jobs, a.force, &stop).map_err(failed)?;
    let summary = sweep.out.join("sweep.json");
    crate::output::write_json(&summary, &outcomes).map_err(failed)?;
    if a.json {
        println!(
            "{}",
            serde_json::to_string(&outcomes).map_err(|e| failed(e.to_string()))?
        );
    } else {
        print!("{}", table(&sweep, &outcomes));
    }
    let bad = outcomes.iter().filter(|o| o.status == "failed").count();
    let stopped = outcomes.iter().filter(|o| o.status == "stopped").count();
    if stopped > 0 && bad == 0 {
        return Err(CliError {
            message: format!(
                "stopped: {stopped} of {} trials did not finish; run the sweep again to resume them",
                outcomes.len()
            ),
            code: crate::interrupt::STOPPED,
        });
    }
    if bad > 0 {
        return Err(failed(format!(
            "{bad} of {} trials failed; their logs are in {}/logs",
            outcomes.len(),
            sweep.out.display()
        )));
    }
    Ok(())
}

fn list(sweep: &Sweep, json: bool) -> Result<(), CliError> {
    if json {
        println!("{}", sweep.listing()["trials"]);
    } else {
        for t in &sweep.trials {
            println!("{:>4}  {}", t.index, sweep.model_dir(t).display());
        }
    }
    Ok(())
}

fn table(sweep: &Sweep, outcomes: &[Outcome]) -> String {
    let mut s = format!(
        "{:>4}  {:<8} {:>9} {:>8} {:>8}  model\n",
        "#", "status", "steps", "wall_s", "return"
    );
    for o in outcomes {
        let f = |x: Option<f64>, p: usize| x.map(|v| format!("{v:.p$}")).unwrap_or("-".into());
        s += &format!(
            "{:>4}  {:<8} {:>9} {:>8} {:>8}  {}\n",
            o.index,
            o.status,
            o.steps.map(|x| x.to_string()).unwrap_or("-".into()),
            f(o.wall_s, 1),
            f(o.final_mean_return, 3),
            o.model_dir.display()
        );
        if let Some(e) = &o.error {
            s += &format!("      {e}\n");
        }
    }
    s += &format!(
        "outcomes in {}; `policy eval --models DIR` reads each variant's directory\n",
        sweep.out.join("sweep.json").display()
    );
    s
}
