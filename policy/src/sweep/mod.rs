//! Sweeps: a sweep file names a base run (`[base]`, any run-file key) and a grid (`[grid]`, a
//! list of values per key, dotted keys for nested settings), and every combination is one trial.
//! A trial is a run file and the model directory it trains into,
//! `OUT[/VARIANT]/AGENT[-seedN]`: the variant names the grid's values other than agent and seed,
//! so each variant directory is a models directory that `policy eval --models` and
//! `policy report --models` read as they are. Every trial is resolved (and so checked) when the
//! file is read, before any of them runs. Where trials run: `local` (N processes on this
//! machine), `slurm` (an array job, one task per trial), or Ray (the Python package's
//! `marq.sweep`), each running one trial with [`run_trial`].
//!
//! ```toml
//! out = "runs/lambda"        # relative to the sweep file
//! [base]
//! agent = "ser"
//! steps = 200_000
//! [grid]
//! seed = [0, 1, 2]
//! lambda = [10, 30]
//! "ppo.learning_rate" = [3e-4, 1e-4]
//! [slurm]                    # optional: the array job's resources
//! time = "04:00:00"
//! cpus_per_task = 2
//! ```

pub mod cli;
pub mod local;
pub mod slurm;

use crate::agents;
use crate::run_config::{self, Settings};
use learn::train::TrainReport;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// The resources of the Slurm array (`#SBATCH` lines); unset ones are the cluster's defaults.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SlurmSettings {
    pub partition: Option<String>,
    pub account: Option<String>,
    /// Wall-time limit per trial, e.g. "04:00:00".
    pub time: Option<String>,
    /// CPUs per trial (the trainer's threads; default 2).
    pub cpus_per_task: Option<u32>,
    /// Memory per trial, e.g. "4G".
    pub mem: Option<String>,
    /// At most this many trials at once (`--array=…%N`).
    pub max_parallel: Option<u32>,
    /// Further `#SBATCH` options, verbatim (e.g. "--qos=long").
    pub extra: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    out: Option<PathBuf>,
    #[serde(default)]
    base: Map<String, Value>,
    #[serde(default)]
    grid: Map<String, Value>,
    /// Trials at once when run on this machine (`--jobs` overrides).
    jobs: Option<usize>,
    #[serde(default)]
    slurm: SlurmSettings,
}

/// One combination of the grid.
#[derive(Clone, Debug)]
pub struct Trial {
    pub index: usize,
    /// The model directory, relative to the sweep's `out`.
    pub name: PathBuf,
    /// The run file of this trial (base and its grid values).
    pub run: Value,
    pub settings: Settings,
}

/// A sweep file, read and expanded.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// The sweep file, absolute.
    pub file: PathBuf,
    /// Where the trials' model directories go (absolute).
    pub out: PathBuf,
    pub jobs: Option<usize>,
    pub slurm: SlurmSettings,
    pub trials: Vec<Trial>,
}

impl Sweep {
    /// Reads and expands the sweep file at `path` (TOML if it ends in `.toml`, else JSON).
    pub fn read(path: &Path) -> Result<Sweep, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read sweep file {}: {e}", path.display()))?;
        let file =
            std::path::absolute(path).map_err(|e| format!("sweep file {}: {e}", path.display()))?;
        let toml = path.extension().is_some_and(|e| e == "toml");
        Sweep::parse(&text, toml, &file).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Expands a sweep file's text; `file` (absolute) anchors its relative paths.
    pub fn parse(text: &str, toml: bool, file: &Path) -> Result<Sweep, String> {
        let v = run_config::parse_text(text, toml, "sweep file")?;
        let f: SweepFile = serde_json::from_value(v)
            .map_err(|e| format!("{e} (a sweep file has out, jobs, [base], [grid] and [slurm])"))?;
        let dir = file.parent().unwrap_or(Path::new("/"));
        let out = run_config::normalize(&dir.join(f.out.unwrap_or_else(|| PathBuf::from("sweep"))));
        let mut base = Value::Object(f.base);
        run_config::rebase(&mut base, dir);
        if f.jobs == Some(0) {
            return Err("jobs must be at least 1".into());
        }
        let mut grid = Vec::new();
        flatten_grid("", f.grid, &mut grid);
        let axes: Vec<(String, Vec<Value>)> = grid
            .into_iter()
            .map(|(k, v)| match v {
                Value::Array(vs) if !vs.is_empty() => Ok((k, vs)),
                _ => Err(format!(
                    "grid.{k} must be a non-empty list of values, e.g. {k} = [0, 1]"
                )),
            })
            .collect::<Result<_, _>>()?;
        let total: usize = axes.iter().map(|(_, v)| v.len()).product();
        let mut trials = Vec::with_capacity(total);
        for index in 0..total {
            let mut run = base.clone();
            let mut variant = Vec::new();
            let mut rest = index;
            // The last axis varies fastest.
            let mut picks = vec![0; axes.len()];
            for (a, (_, values)) in axes.iter().enumerate().rev() {
                picks[a] = rest % values.len();
                rest /= values.len();
            }
            for ((key, values), &i) in axes.iter().zip(&picks) {
                let mut leaf = Value::Object(Map::new());
                run_config::set_value(&mut leaf, key, values[i].clone())
                    .map_err(|e| format!("grid.{key}: {e}"))?;
                run_config::rebase(&mut leaf, dir);
                run_config::merge(&mut run, &leaf);
                if key != "agent" && key != "seed" {
                    variant.push(label(key, &values[i], i));
                }
            }
            let settings = Settings::resolve(&run)
                .map_err(|e| format!("trial {index} ({}): {e}", describe(&axes, &picks)))?;
            let model = agents::model_name(settings.agent(), settings.run.profile, settings.seed);
            let name = if variant.is_empty() {
                PathBuf::from(model)
            } else {
                PathBuf::from(variant.join("-")).join(model)
            };
            if let Some(t) = trials.iter().find(|t: &&Trial| t.name == name) {
                return Err(format!(
                    "trials {} and {index} both write {}: give them different seeds, agents or grid values",
                    t.index,
                    name.display()
                ));
            }
            trials.push(Trial {
                index,
                name,
                run,
                settings,
            });
        }
        Ok(Sweep {
            file: file.to_path_buf(),
            out,
            jobs: f.jobs,
            slurm: f.slurm,
            trials,
        })
    }

    /// The model directory of trial `t`.
    pub fn model_dir(&self, t: &Trial) -> PathBuf {
        self.out.join(&t.name)
    }

    /// The sweep as JSON: `out`, `jobs` and its `trials` (index, name, model_dir, run).
    pub fn listing(&self) -> Value {
        let trials: Vec<Value> = self
            .trials
            .iter()
            .map(|t| {
                serde_json::json!({
                    "index": t.index,
                    "name": t.name,
                    "model_dir": self.model_dir(t),
                    "run": t.run,
                })
            })
            .collect();
        serde_json::json!({ "out": self.out, "jobs": self.jobs, "trials": trials })
    }

    /// Trial `index`, or a one-line error naming the range.
    pub fn trial(&self, index: usize) -> Result<&Trial, String> {
        self.trials.get(index).ok_or_else(|| {
            format!(
                "trial {index} does not exist: the sweep has trials 0 to {}",
                self.trials.len().saturating_sub(1)
            )
        })
    }
}

/// `key` and its `i`-th value as a directory-name part: `lambda30`, `learning_rate0.0001`,
/// `windcalm`; values that are tables are named by their place in the list (`wind2`).
fn label(key: &str, v: &Value, i: usize) -> String {
    let k = key.rsplit('.').next().unwrap_or(key);
    let v = match v {
        Value::String(s) => s.clone(),
        Value::Number(n) => n.to_string(),
        Value::Bool(b) => b.to_string(),
        _ => i.to_string(),
    };
    let clean: String = format!("{k}{v}")
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') {
                c
            } else {
                '_'
            }
        })
        .collect();
    clean
}

/// The grid's axes under dotted keys: TOML's `ppo.learning_rate = [...]` is a table `ppo` of
/// lists, the quoted `"ppo.learning_rate" = [...]` one dotted key; both name the same axis.
fn flatten_grid(prefix: &str, grid: Map<String, Value>, out: &mut Vec<(String, Value)>) {
    for (k, v) in grid {
        let key = if prefix.is_empty() {
            k
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            Value::Object(m) if !m.is_empty() => flatten_grid(&key, m, out),
            v => out.push((key, v)),
        }
    }
}

fn describe(axes: &[(String, Vec<Value>)], picks: &[usize]) -> String {
    axes.iter()
        .zip(picks)
        .map(|((k, vs), &i)| format!("{k} = {}", vs[i]))
        .collect::<Vec<_>>()
        .join(", ")
}

/// What happened to a trial.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Outcome {
    pub index: usize,
    pub model_dir: PathBuf,
    /// "trained", "skipped" (its model was already there), or "failed".
    pub status: String,
    pub steps: Option<u64>,
    pub wall_s: Option<f64>,
    pub final_mean_return: Option<f64>,
    pub error: Option<String>,
}

/// Trains trial `index` into its model directory, resuming a partial or stopped run of it if one
/// is there; a trial whose run finished is skipped (unless `force`). `stop` ends it after the
/// current update (`learn::train::TrainConfig::stop`).
pub fn run_trial(
    sweep: &Sweep,
    index: usize,
    force: bool,
    progress: bool,
    stop: Option<&Arc<AtomicBool>>,
) -> Result<Option<TrainReport>, String> {
    let t = sweep.trial(index)?;
    let dir = sweep.model_dir(t);
    if !force && learn::train::finished(&dir) {
        return Ok(None);
    }
    let resume = !force
        && learn::train::staging_dir(&dir)
            .join(learn::train::CHECKPOINT_STATE)
            .exists();
    let opts = run_config::TrainOptions {
        resume,
        overwrite: true,
        progress,
        stop: stop.cloned(),
    };
    t.settings.train(&dir, &opts).map(Some)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep(text: &str) -> Result<Sweep, String> {
        Sweep::parse(text, true, Path::new("/work/sweeps/s.toml"))
    }

    #[test]
    fn the_grid_expands_to_every_combination_in_models_directories() {
        let s = sweep(
            r#"
            out = "runs"
            [base]
            steps = 4096
            [grid]
            agent = ["ser", "ser-w0.50"]
            seed = [0, 1]
            lambda = [10, 30]
            "ppo.learning_rate" = [0.0003]
            "#,
        )
        .unwrap();
        assert_eq!(s.out, Path::new("/work/sweeps/runs"));
        assert_eq!(s.trials.len(), 8);
        let names: Vec<String> = s
            .trials
            .iter()
            .map(|t| t.name.display().to_string())
            .collect();
        assert_eq!(names[0], "lambda10-learning_rate0.0003/ser");
        assert_eq!(names[1], "lambda10-learning_rate0.0003/ser-seed1");
        assert!(names.contains(&"lambda30-learning_rate0.0003/ser-w0.50-seed1".to_string()));
        let t = &s.trials[7];
        assert_eq!(t.settings.steps, 4096);
        assert_eq!(t.settings.run.lambda, Some(30.0));
        assert_eq!(t.settings.reward.err, 15.0, "λ·w for the w = 0.5 member");
        match &t.settings.algo {
            learn::train::Algo::Mlp(p) => assert_eq!(p.learning_rate, 3e-4),
            _ => panic!("mlp"),
        }
        // TOML's dotted keys, unquoted, are the same axes as the quoted ones.
        let dotted = sweep(
            "[base]\nagent = \"dist\"\n[grid]\nppo.learning_rate = [3e-4, 1e-4]\nppo.n_epochs = [5]",
        )
        .unwrap();
        let quoted = sweep(
            "[base]\nagent = \"dist\"\n[grid]\n\"ppo.learning_rate\" = [3e-4, 1e-4]\n\"ppo.n_epochs\" = [5]",
        )
        .unwrap();
        assert_eq!(dotted.trials.len(), 2);
        for (a, b) in dotted.trials.iter().zip(&quoted.trials) {
            assert_eq!((&a.name, &a.run), (&b.name, &b.run));
        }
        // No grid: one trial, the base run, straight under out.
        let s = sweep("[base]\nagent = \"dist\"").unwrap();
        assert_eq!(s.trials.len(), 1);
        assert_eq!(s.trials[0].name, Path::new("dist"));
        assert_eq!(s.out, Path::new("/work/sweeps/sweep"));
    }

    #[test]
    fn bad_sweeps_are_refused_before_any_trial_runs() {
        for (text, needle) in [
            ("[grid]\nagent = []", "non-empty list"),
            ("[grid]\nagent = \"dist\"", "non-empty list"),
            (
                "[base]\nagent = \"dist\"\n[grid]\nlambda = [10]",
                "trial 0 (lambda = 10)",
            ),
            (
                "[base]\nagent = \"dist\"\n[grid]\n\"ppo.learnin_rate\" = [1]",
                "unknown setting `ppo.learnin_rate`",
            ),
            (
                "[base]\nagent = \"dist\"\n[grid]\nppo.learnin_rate = [1]",
                "unknown setting `ppo.learnin_rate`",
            ),
            (
                "[base]\nagent = \"dist\"\n[grid]\nppo.learning_rate = 1",
                "grid.ppo.learning_rate must be a non-empty list",
            ),
            ("[grid]\nagent = [\"dist\", \"dist\"]", "both write dist"),
            ("outt = 1", "unknown field `outt`"),
            (
                "[base]\nagent = \"dist\"\n[slurm]\ncpus = 2",
                "unknown field `cpus`",
            ),
            ("jobs = 0\n[base]\nagent = \"dist\"", "at least 1"),
        ] {
            let e = sweep(text).unwrap_err();
            assert!(e.contains(needle), "{text:?}: {e}");
            assert!(!e.contains('\n'), "one line: {e}");
        }
        assert!(sweep("[base]\nagent = \"dist\"")
            .unwrap()
            .trial(3)
            .unwrap_err()
            .contains("0 to 0"));
    }
}
