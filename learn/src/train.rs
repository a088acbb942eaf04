//! The training driver the `policy train` CLI calls: runs a [`Learner`] for a number of steps
//! with a progress bar (timesteps/s, mean return), appends one row per iteration to
//! `curve.csv` and to `progress.csv` (the same figures under stable-baselines3's column names,
//! `rollout/ep_rew_mean`, `time/fps`, `train/approx_kl`, …, so tools that read SB3's logs read
//! marq's), writes checkpoints (`checkpoint.safetensors` + `checkpoint.json`: parameters,
//! Adam moments, RNG position, counters) and finally the model directory (`card.json`,
//! `model.safetensors`) that `flight::net::Policy` loads. With `resume` it continues from the
//! checkpoint in the output directory. A [`TrainConfig::stop`] flag (Ctrl-C in `policy train`
//! and `marq.train`) ends the run after the update under way, saving the model as it stands
//! and keeping the checkpoint for `resume`. This is the I/O edge; the learners do none.
//!
//! Resuming restores the learner exactly, but the envs start fresh episodes (the `Env` trait
//! has no state to save), so a resumed run is not bit-identical to an uninterrupted one.
//!
//! ```no_run
//! use flight::net::{Arch, ModelCard, Policy};
//! use learn::env::{Env, Step};
//! use learn::ppo::{env_seed, PpoConfig};
//! use learn::train::{train, Algo, TrainConfig};
//!
//! struct Hover(u64); // any `Env`; built per env from its seed
//! impl Env for Hover {
//!     fn obs_dim(&self) -> usize { 15 }
//!     fn act_dim(&self) -> usize { 4 }
//!     fn reset(&mut self) -> Vec<f32> { vec![0.0; 15] }
//!     fn step(&mut self, _a: &[f32]) -> Step {
//!         Step { obs: vec![0.0; 15], reward: 0.0, objectives: [0.0; 2], terminated: false, truncated: true }
//!     }
//! }
//!
//! let ppo = PpoConfig { seed: 1, ..PpoConfig::default() };
//! let envs: Vec<Hover> = (0..ppo.n_envs).map(|i| Hover(env_seed(ppo.seed, i))).collect();
//! let mut card = ModelCard::new("dist-err", Arch::Mlp, 15, 4, &[], None);
//! card.git_commit = "abc1234".into();
//! let cfg = TrainConfig {
//!     algo: Algo::Mlp(ppo),
//!     total_steps: 1_000_000,
//!     out_dir: "models/dist-err".into(),
//!     checkpoint_every: 100_000,
//!     resume: false,
//!     overwrite: false,
//!     progress: true,
//!     stop: None,
//!     card,
//! };
//! let report = train(&cfg, envs)?;
//! let mut policy = Policy::load(&report.model_dir)?;
//! policy.reset();
//! let action = policy.act(&[0.0; 15]);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::env::Env;
use crate::learner::{IterStats, Learner, LearnerState};
use crate::ppo::{Ppo, PpoConfig};
use crate::recurrent_ppo::{RecurrentConfig, RecurrentPpo};
use flight::net::{self, ModelCard, Policy, Tensors};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

pub const CURVE_FILE: &str = "curve.csv";
pub const PROGRESS_FILE: &str = "progress.csv";
/// stable-baselines3's PPO logger keys, as its `progress.csv` names them.
pub const PROGRESS_HEADER: [&str; 15] = [
    "time/iterations",
    "time/total_timesteps",
    "time/time_elapsed",
    "time/fps",
    "rollout/ep_rew_mean",
    "train/learning_rate",
    "train/policy_gradient_loss",
    "train/value_loss",
    "train/entropy_loss",
    "train/loss",
    "train/approx_kl",
    "train/clip_fraction",
    "train/clip_range",
    "train/explained_variance",
    "train/std",
];
pub const CHECKPOINT_TENSORS: &str = "checkpoint.safetensors";
pub const CHECKPOINT_STATE: &str = "checkpoint.json";

#[derive(Clone, Debug)]
pub enum Algo {
    Mlp(PpoConfig),
    Lstm(RecurrentConfig),
}

#[derive(Clone, Debug)]
pub struct TrainConfig {
    pub algo: Algo,
    /// Train until at least this many env steps (whole rollouts).
    pub total_steps: u64,
    /// The model directory (`models/NAME`): card, weights, curve, checkpoint.
    pub out_dir: PathBuf,
    /// Checkpoint every this many env steps (0: only at the end).
    pub checkpoint_every: u64,
    pub resume: bool,
    /// Replace a model already in the output directory (`train_into` refuses otherwise).
    pub overwrite: bool,
    /// Progress on stderr: a bar on a terminal, a line every 5% of the run elsewhere (a log).
    pub progress: bool,
    /// Once set (from a signal handler or another thread), the run stops after the current
    /// update and is saved as it stands.
    pub stop: Option<Arc<AtomicBool>>,
    /// Agent-specific card fields (agent, obs_layout, action_scaling, reward, preference_input,
    /// git_commit); the trainer overwrites the shape and run facts.
    pub card: ModelCard,
}

#[derive(Clone, Debug)]
pub struct TrainReport {
    pub steps: u64,
    pub wall_s: f64,
    pub final_mean_return: Option<f64>,
    pub model_dir: PathBuf,
    pub last: IterStats,
    /// The run was stopped ([`TrainConfig::stop`]) before its steps were done.
    pub stopped: bool,
}

#[derive(Debug)]
pub enum TrainError {
    Config(String),
    Io(PathBuf, std::io::Error),
    Net(net::NetError),
    Resume(String),
}

impl std::fmt::Display for TrainError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TrainError::Config(m) => write!(f, "bad training config: {m}"),
            TrainError::Io(p, e) => write!(f, "{}: {e}", p.display()),
            TrainError::Net(e) => write!(f, "{e}"),
            TrainError::Resume(m) => write!(f, "cannot resume: {m}"),
        }
    }
}

impl std::error::Error for TrainError {}

impl From<net::NetError> for TrainError {
    fn from(e: net::NetError) -> Self {
        TrainError::Net(e)
    }
}

/// Trains on `envs` (build env `i` with `ppo::env_seed(seed, i)`) and writes the model dir.
pub fn train<E: Env>(cfg: &TrainConfig, envs: Vec<E>) -> Result<TrainReport, TrainError> {
    // Inside a rayon scope the driver runs on a pool thread, so the learners' `join`s are cheap.
    rayon::scope(|_| match &cfg.algo {
        Algo::Mlp(c) => run(cfg, Ppo::new(c.clone(), envs).map_err(TrainError::Config)?),
        Algo::Lstm(c) => run(
            cfg,
            RecurrentPpo::new(c.clone(), envs).map_err(TrainError::Config)?,
        ),
    })
}

fn run<L: Learner>(cfg: &TrainConfig, mut learner: L) -> Result<TrainReport, TrainError> {
    let obs_dim = learner.model().0.obs_dim;
    let layout = cfg.card.obs_layout.len();
    if layout != 0 && layout != obs_dim {
        return Err(TrainError::Config(format!(
            "card obs_layout names {layout} entries, the env observes {obs_dim}"
        )));
    }
    let dir = &cfg.out_dir;
    std::fs::create_dir_all(dir).map_err(|e| TrainError::Io(dir.clone(), e))?;
    let mut wall_before = 0.0;
    if cfg.resume {
        wall_before = load_checkpoint(dir, &mut learner)?;
    }
    let curve_path = dir.join(CURVE_FILE);
    let mut curve = open_log(&curve_path, cfg.resume, "timesteps,wall_s,mean_return,episodes,pg_loss,value_loss,entropy,approx_kl,clip_fraction,explained_variance,std,fps")?;
    let progress_path = dir.join(PROGRESS_FILE);
    let mut progress = open_log(&progress_path, cfg.resume, &PROGRESS_HEADER.join(","))?;
    let ppo = match &cfg.algo {
        Algo::Mlp(p) => p,
        Algo::Lstm(r) => &r.ppo,
    };

    let mut shown = Progress::new(cfg.progress, cfg.total_steps, learner.timesteps());
    let start = Instant::now();
    let mut last_ckpt = learner.timesteps();
    let mut last = IterStats::default();
    let stop_asked = || cfg.stop.as_ref().is_some_and(|s| s.load(Ordering::SeqCst));
    let mut stopped = false;
    while learner.timesteps() < cfg.total_steps {
        if stop_asked() {
            stopped = true;
            break;
        }
        let before = learner.timesteps();
        last = learner.iterate();
        let wall = wall_before + start.elapsed().as_secs_f64();
        let fps = (last.timesteps - before) as f64 / (last.rollout_s + last.update_s).max(1e-9);
        let ret = last
            .mean_return
            .map(|r| format!("{r:.4}"))
            .unwrap_or_default();
        writeln!(
            curve,
            "{},{wall:.3},{ret},{},{:.6},{:.6},{:.6},{:.6},{:.4},{:.4},{:.4},{fps:.1}",
            last.timesteps,
            last.episodes,
            last.pg_loss,
            last.value_loss,
            last.entropy,
            last.approx_kl,
            last.clip_fraction,
            last.explained_variance,
            last.std
        )
        .map_err(|e| TrainError::Io(curve_path.clone(), e))?;
        writeln!(progress, "{}", progress_row(&last, ppo, before, wall, fps))
            .map_err(|e| TrainError::Io(progress_path.clone(), e))?;
        shown.update(last.timesteps, &ret, fps);
        if cfg.checkpoint_every > 0 && last.timesteps - last_ckpt >= cfg.checkpoint_every {
            save_checkpoint(dir, &learner, wall)?;
            last_ckpt = last.timesteps;
        }
    }
    shown.finish(stopped, learner.timesteps(), cfg.total_steps);
    let wall_s = wall_before + start.elapsed().as_secs_f64();
    save_checkpoint(dir, &learner, wall_s)?;

    let (shape, tensors) = learner.model();
    let card = finish_card(&cfg.card, &shape, last.mean_return, wall_s);
    net::save_model(dir, &card, &tensors)?;
    Ok(TrainReport {
        steps: learner.timesteps(),
        wall_s,
        final_mean_return: last.mean_return,
        model_dir: dir.clone(),
        last,
        stopped,
    })
}

/// What `progress` shows: indicatif's bar on a terminal; elsewhere (a notebook, a log, a Slurm
/// job's output) one line every 5% of the run, since a bar drawn there is hidden or garbled.
enum Progress {
    Off,
    Bar(ProgressBar),
    Lines { total: u64, next: u64 },
}

impl Progress {
    fn new(on: bool, total: u64, at: u64) -> Progress {
        if !on {
            return Progress::Off;
        }
        if !std::io::stderr().is_terminal() {
            return Progress::Lines {
                total,
                next: at + (total / 20).max(1),
            };
        }
        let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
        bar.set_style(
            ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {human_pos}/{human_len} steps  {per_sec}  eta {eta}  {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        bar.set_position(at);
        Progress::Bar(bar)
    }

    fn update(&mut self, steps: u64, ret: &str, fps: f64) {
        let ret = if ret.is_empty() { "-" } else { ret };
        match self {
            Progress::Off => {}
            Progress::Bar(bar) => {
                bar.set_position(steps);
                bar.set_message(format!("return {ret}"));
            }
            Progress::Lines { total, next } => {
                if steps >= *next || steps >= *total {
                    eprintln!(
                        "{steps}/{total} steps ({:.0}%), {fps:.0} steps/s, mean return {ret}",
                        100.0 * steps as f64 / (*total).max(1) as f64
                    );
                    *next = steps + (*total / 20).max(1);
                }
            }
        }
    }

    fn finish(&self, stopped: bool, steps: u64, total: u64) {
        if let Progress::Bar(bar) = self {
            bar.finish_and_clear();
        }
        if stopped && !matches!(self, Progress::Off) {
            eprintln!("stopped at {steps} of {total} steps; saving the model as it stands");
        }
    }
}

/// A log file, appended to when resuming (its header written when it is new or empty).
fn open_log(path: &Path, resume: bool, header: &str) -> Result<std::fs::File, TrainError> {
    let io = |e| TrainError::Io(path.to_path_buf(), e);
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(resume)
        .write(true)
        .truncate(!resume)
        .open(path)
        .map_err(io)?;
    if !resume || f.metadata().map(|m| m.len() == 0).unwrap_or(true) {
        writeln!(f, "{header}").map_err(io)?;
    }
    Ok(f)
}

/// One iteration as SB3 logs it ([`PROGRESS_HEADER`]); `before`: timesteps when it began. The
/// losses are means over the update's minibatches (SB3 logs the last minibatch's `train/loss`),
/// and `entropy_loss` is −entropy as SB3 defines it; an empty `ep_rew_mean` means no episode has
/// finished yet (SB3 leaves the key out).
pub fn progress_row(s: &IterStats, ppo: &PpoConfig, before: u64, wall_s: f64, fps: f64) -> String {
    let loss = s.pg_loss - ppo.ent_coef as f64 * s.entropy + ppo.vf_coef as f64 * s.value_loss;
    let ret = s.mean_return.map(|r| format!("{r}")).unwrap_or_default();
    format!(
        "{},{},{wall_s:.3},{fps:.0},{ret},{},{},{},{},{loss},{},{},{},{},{}",
        s.iteration,
        s.timesteps,
        ppo.learning_rate_at(before),
        s.pg_loss,
        s.value_loss,
        -s.entropy,
        s.approx_kl,
        s.clip_fraction,
        ppo.clip_range,
        s.explained_variance,
        s.std
    )
}

/// Where a run of the model directory `out` is written until it finishes (`<out>.partial`).
pub fn staging_dir(out: &Path) -> PathBuf {
    PathBuf::from(format!("{}.partial", out.display()))
}

/// Whether `out` holds a model whose run finished (a card, and no checkpoint of a stopped run
/// of it waiting in the staging directory).
pub fn finished(out: &Path) -> bool {
    out.join(net::CARD_FILE).exists() && !staging_dir(out).join(CHECKPOINT_STATE).exists()
}

/// Trains into [`staging_dir`]`(out)` (which `cfg.out_dir` must be) and moves it to `out` only
/// when the run finished, so an interrupted or failed run never leaves a half-written model where
/// the autopilot would load it: the partial directory stays for `resume`. Draws `curve.png` and
/// drops the checkpoint, which only serves resuming an unfinished run. A run stopped by
/// [`TrainConfig::stop`] is copied to `out` as it stands (a loadable model of fewer steps) and
/// keeps its checkpoint for `resume`. A model already in `out` is replaced only with
/// `cfg.overwrite` (or by resuming its stopped run).
pub fn train_into<E: Env>(
    cfg: &TrainConfig,
    envs: Vec<E>,
    out: &Path,
) -> Result<TrainReport, String> {
    let staging = staging_dir(out);
    if cfg.out_dir != staging {
        return Err(format!(
            "the run writes to {}, not to {}'s staging directory",
            cfg.out_dir.display(),
            out.display()
        ));
    }
    if out.join(net::CARD_FILE).exists() && !cfg.overwrite && !cfg.resume {
        let stopped = staging.join(CHECKPOINT_STATE).exists();
        return Err(format!(
            "{} already holds a trained model{}; replace it with --force (overwrite=True in Python){} or train into another directory",
            out.display(),
            if stopped { " (of a stopped run)" } else { "" },
            if stopped { ", continue it with --resume (resume=True)," } else { "" },
        ));
    }
    std::fs::create_dir_all(&staging).map_err(|e| {
        format!(
            "cannot write {}: {e}; choose a writable output directory",
            staging.display()
        )
    })?;
    if cfg.resume && !staging.join(CHECKPOINT_STATE).exists() {
        return Err(format!(
            "nothing to resume in {}; run without --resume",
            staging.display()
        ));
    }
    let mut report = train(cfg, envs).map_err(|e| {
        format!(
            "training {} failed: {e} (partial run kept in {} for --resume)",
            cfg.card.agent,
            staging.display()
        )
    })?;
    if let Err(e) = crate::curve::training_curve(
        &staging.join(CURVE_FILE),
        &staging.join("curve.png"),
        &cfg.card.agent,
    ) {
        eprintln!("warning: {e}");
    }
    let replace = |what: &'static str| {
        let staging = &staging;
        move |e: std::io::Error| {
            format!(
                "cannot {what} {}: {e} (new model in {})",
                out.display(),
                staging.display()
            )
        }
    };
    if out.exists() {
        std::fs::remove_dir_all(out).map_err(replace("replace"))?;
    }
    if report.stopped {
        // The checkpoint stays in the staging directory for `resume`; the model as it stands goes
        // where it is loaded from.
        std::fs::create_dir_all(out).map_err(replace("write"))?;
        for f in [
            net::CARD_FILE,
            net::WEIGHTS_FILE,
            CURVE_FILE,
            PROGRESS_FILE,
            "curve.png",
        ] {
            if staging.join(f).exists() {
                std::fs::copy(staging.join(f), out.join(f)).map_err(replace("write"))?;
            }
        }
    } else {
        for f in [CHECKPOINT_STATE, CHECKPOINT_TENSORS] {
            let _ = std::fs::remove_file(staging.join(f));
        }
        std::fs::rename(&staging, out).map_err(|e| {
            format!(
                "cannot move {} to {}: {e}",
                staging.display(),
                out.display()
            )
        })?;
    }
    report.model_dir = out.to_path_buf();
    Ok(report)
}

/// Agent fields from `template`, shape and run facts from the learner.
fn finish_card(
    template: &ModelCard,
    shape: &ModelCard,
    mean_return: Option<f64>,
    wall_s: f64,
) -> ModelCard {
    let mut c = template.clone();
    c.format_version = net::card::FORMAT_VERSION;
    c.arch = shape.arch;
    c.obs_dim = shape.obs_dim;
    c.act_dim = shape.act_dim;
    c.hidden = shape.hidden.clone();
    c.lstm_hidden = shape.lstm_hidden;
    c.n_objectives = shape.n_objectives;
    c.seed = shape.seed;
    c.n_envs = shape.n_envs;
    c.steps = shape.steps;
    c.train_wall_s = wall_s;
    c.final_mean_return = mean_return;
    c.created = utc_now();
    c
}

fn save_checkpoint<L: Learner>(dir: &Path, learner: &L, wall_s: f64) -> Result<(), TrainError> {
    let (tensors, state) = learner.save_state();
    tensors.save(&dir.join(CHECKPOINT_TENSORS))?;
    let json = serde_json::json!({ "state": state, "wall_s": wall_s });
    net::io::write_atomic(
        &dir.join(CHECKPOINT_STATE),
        serde_json::to_string_pretty(&json)
            .unwrap_or_default()
            .as_bytes(),
    )?;
    Ok(())
}

/// Restores the learner; returns the wall time already spent.
fn load_checkpoint<L: Learner>(dir: &Path, learner: &mut L) -> Result<f64, TrainError> {
    let p = dir.join(CHECKPOINT_STATE);
    let text = std::fs::read_to_string(&p).map_err(|e| TrainError::Io(p.clone(), e))?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| TrainError::Resume(format!("{}: {e}", p.display())))?;
    let state: LearnerState = serde_json::from_value(v["state"].clone())
        .map_err(|e| TrainError::Resume(format!("{}: {e}", p.display())))?;
    let tensors = Tensors::load(&dir.join(CHECKPOINT_TENSORS))?;
    learner
        .load_state(&tensors, &state)
        .map_err(TrainError::Resume)?;
    Ok(v["wall_s"].as_f64().unwrap_or(0.0))
}

/// Runs `episodes` episodes with the deterministic policy; returns their scalar returns.
pub fn evaluate<E: Env>(
    policy: &mut Policy,
    env: &mut E,
    episodes: usize,
    max_steps: usize,
) -> Vec<f64> {
    (0..episodes)
        .map(|_| {
            let mut obs = env.reset();
            policy.reset();
            let mut ret = 0.0;
            for _ in 0..max_steps {
                let s = env.step(&policy.act(&obs));
                ret += s.reward as f64;
                if s.terminated || s.truncated {
                    break;
                }
                obs = s.obs;
            }
            ret
        })
        .collect()
}

/// RFC 3339 UTC timestamp from the system clock (civil-from-days, no date crate needed).
pub fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + (m <= 2) as i64;
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ppo::env_seed;
    use crate::test_envs::PointMass;
    use flight::net::Arch;

    fn cfg(dir: &Path, total: u64, resume: bool) -> TrainConfig {
        let mut card = ModelCard::new("point-mass", Arch::Mlp, 1, 1, &[], None);
        card.obs_layout = vec!["x".into()];
        card.git_commit = "test".into();
        TrainConfig {
            algo: Algo::Mlp(PpoConfig {
                seed: 5,
                n_envs: 2,
                n_steps: 256,
                ..PpoConfig::default()
            }),
            total_steps: total,
            out_dir: dir.to_path_buf(),
            checkpoint_every: 1024,
            resume,
            overwrite: false,
            progress: false,
            stop: None,
            card,
        }
    }

    fn envs() -> Vec<PointMass> {
        (0..2).map(|i| PointMass::new(env_seed(5, i))).collect()
    }

    #[test]
    fn train_writes_model_curve_checkpoint_and_resumes() {
        let dir = std::env::temp_dir().join(format!("marq-train-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let r = train(&cfg(&dir, 2048, false), envs()).unwrap();
        assert_eq!(r.steps, 2048);
        let mut p = Policy::load(&dir).unwrap();
        let card = p.card().clone();
        assert_eq!(
            (
                card.agent.as_str(),
                card.arch,
                card.obs_dim,
                card.steps,
                card.seed,
                card.n_envs
            ),
            ("point-mass", Arch::Mlp, 1, 2048, 5, 2)
        );
        assert_eq!(card.hidden, vec![64, 64]);
        assert_eq!(card.obs_layout, vec!["x".to_string()]);
        assert!(card.final_mean_return.is_some() && card.created.ends_with('Z'));
        // The checkpoint holds the same actor as the model file.
        let ckpt = Tensors::load(&dir.join(CHECKPOINT_TENSORS)).unwrap();
        let mut q = Policy::from_parts(card, &ckpt).unwrap();
        for x in [-0.9f32, -0.1, 0.0, 0.3] {
            assert_eq!(p.act(&[x]), q.act(&[x]));
        }
        let rows = |d: &Path| {
            std::fs::read_to_string(d.join(CURVE_FILE))
                .unwrap()
                .lines()
                .count()
        };
        assert_eq!(rows(&dir), 1 + 4);

        let r = train(&cfg(&dir, 4096, true), envs()).unwrap();
        assert_eq!(r.steps, 4096);
        assert_eq!(rows(&dir), 1 + 8);
        assert_eq!(Policy::load(&dir).unwrap().card().steps, 4096);

        // A card whose observation layout does not fit the env is refused up front.
        let mut bad = cfg(&dir, 8192, true);
        bad.card.obs_layout = vec!["x".into(), "y".into()];
        assert!(matches!(train(&bad, envs()), Err(TrainError::Config(_))));

        // A checkpoint of another run is refused.
        let mut other = cfg(&dir, 8192, true);
        other.algo = Algo::Mlp(PpoConfig {
            seed: 6,
            n_envs: 2,
            n_steps: 256,
            ..PpoConfig::default()
        });
        assert!(matches!(train(&other, envs()), Err(TrainError::Resume(_))));
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(matches!(
            train(&cfg(&dir, 512, true), envs()),
            Err(TrainError::Io(..))
        ));
    }

    #[test]
    fn lstm_training_round_trips_through_the_model_dir() {
        let dir = std::env::temp_dir().join(format!("marq-train-lstm-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let rc = RecurrentConfig {
            ppo: PpoConfig {
                seed: 5,
                n_envs: 2,
                n_steps: 64,
                batch_size: 64,
                hidden: vec![16],
                ..PpoConfig::default()
            },
            lstm_hidden: 8,
            bf16_recurrent: true,
        };
        let mut c = cfg(&dir, 256, false);
        c.algo = Algo::Lstm(rc.clone());
        train(&c, envs()).unwrap();
        let mut p = Policy::load(&dir).unwrap();
        assert_eq!((p.card().arch, p.card().lstm_hidden), (Arch::Lstm, Some(8)));
        // The loaded policy steps exactly like the learner's own actor branch.
        let mut learner = RecurrentPpo::new(rc.clone(), envs()).unwrap();
        let (t, s) = {
            let ck = Tensors::load(&dir.join(CHECKPOINT_TENSORS)).unwrap();
            let st: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(dir.join(CHECKPOINT_STATE)).unwrap())
                    .unwrap();
            (
                ck,
                serde_json::from_value::<LearnerState>(st["state"].clone()).unwrap(),
            )
        };
        learner.load_state(&t, &s).unwrap();
        let mut q = Policy::from_parts(learner.model().0, &learner.model().1).unwrap();
        for x in [0.5f32, -0.2, 0.9, 0.0] {
            assert_eq!(p.act(&[x]), q.act(&[x]));
        }
        c.total_steps = 512;
        c.resume = true;
        assert_eq!(train(&c, envs()).unwrap().steps, 512);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn saved_state_restores_exactly() {
        let c = PpoConfig {
            seed: 9,
            n_envs: 2,
            n_steps: 64,
            ..PpoConfig::default()
        };
        let mut a = Ppo::new(c.clone(), envs()).unwrap();
        a.iterate();
        a.iterate();
        let (t, s) = a.save_state();
        let mut b = Ppo::new(c, envs()).unwrap();
        b.load_state(&t, &s).unwrap();
        let (t2, s2) = b.save_state();
        assert_eq!(t, t2);
        assert_eq!(s, s2);
        assert_eq!(b.timesteps(), 256);
    }

    #[test]
    fn utc_timestamp_is_well_formed() {
        let s = utc_now();
        assert_eq!(s.len(), 20);
        assert!(s.starts_with("20") && s.as_bytes()[10] == b'T');
    }
}
