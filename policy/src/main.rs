//! The `policy` command: training, the paper's experiments, reachability and the report.

mod commands;

use clap::{Parser, Subcommand};
use commands::*;
use flight::Profile;
use learn::env::Agent;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "policy",
    version,
    about = "Train and evaluate marq's RL planners; reproduce the paper"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Fit the learned ideal dynamics f̂(s, a) → Δp on windless random-walk data (for dist-err-learned).
    FitModel {
        /// Random-walk actions to collect.
        #[arg(long, default_value_t = 20_000, value_parser = clap::value_parser!(u64).range(100..))]
        steps: u64,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Model directory (default: a new run directory, runs/fit-model-<UTC time>/; the shipped
        /// one, models/dynamics, is written by scripts/train-all.sh with --out).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print the fit report as JSON.
        #[arg(long)]
        json: bool,
        /// Also score the model in this directory (e.g. the shipped models/dynamics) and the new
        /// fit on a fresh dataset of a fifth the size (the next seed's walks).
        #[arg(long, value_name = "DIR")]
        against: Option<PathBuf>,
    },
    /// The evaluation grid of table metrics for every trained agent in --models, and the error
    /// statistics under 0.075 N xyz (docs/data/err-stats/AGENT.json).
    Eval {
        #[arg(long, default_value = "models")]
        models: PathBuf,
        /// Directory for data (data/); default: a new run directory, runs/eval-<UTC time>/
        /// (`policy report` writes docs/).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print the per-case metrics as JSON.
        #[arg(long)]
        json: bool,
        /// Also write gifs/<profile>-<agent>.gif in the output directory: each agent's seed 0 on
        /// the 0.075 N xyz episode, one frame per action.
        #[arg(long)]
        gif: bool,
    },
    /// Regenerate docs/results.md, docs/data/ and docs/figures/ from the shipped models.
    Report {
        #[arg(long, default_value = "models")]
        models: PathBuf,
        #[arg(long, default_value = "docs")]
        out: PathBuf,
    },
    /// Train one of the paper's agents with PPO (1,000,000 steps as the paper). Every knob is a
    /// flag, a `--set KEY=VALUE` or a key of a run file (`--config`); flags win over the file, the
    /// file over the agent's defaults, and the model card records the result (`training`).
    Train(Box<TrainArgs>),
    /// Run a sweep file (agents × seeds × λ × wind × any setting): every trial on this machine
    /// (`--jobs N` at once), one trial (`--trial K`: a Slurm array task), the list of trials, or
    /// the sbatch script of a Slurm array.
    Sweep(Box<policy::sweep::cli::SweepArgs>),
    /// The random-walk experiment: error statistics of the PID executing uniform random actions.
    RandomWalk {
        /// Actions to execute.
        #[arg(long, default_value_t = 5000)]
        steps: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Directory for data (data/) and figures (figures/); default: a new run directory,
        /// runs/random-walk-<UTC time>/ (`policy report` writes docs/).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Measure throughput: physics steps/s, closed-loop actions/s, env steps/s (one thread each),
    /// and the batched physics and closed loop (one thread and all threads).
    Bench(BenchArgs),
    /// Multi-objective: the SER-conditioned policy (models/ser) swept over w = 0, 0.1, …, 1
    /// and the fixed-weight array (models/ser-array/wW) on the evaluation grid: fronts, hypervolume,
    /// metrics per w, the SER_W change mid-flight. Writes data/pareto.json, figures/pareto.png and
    /// figures/ser_w_flight.png under --out.
    Pareto {
        #[arg(long, default_value = "models")]
        models: PathBuf,
        /// Directory for data/ and figures/; default: a new run directory, runs/pareto-<UTC time>/
        /// (`policy report` writes docs/).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print everything measured as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Backward reachable tube of the paper's model (HJ reachability), its volume and z-slice.
    Reach(Box<policy::reachability::cli::ReachArgs>),
    /// The inner loop alone: the DSL PID and the flight profile's autopilot, and the flight one
    /// with each of its changes taken back out, holding a point under seeded steady winds up to
    /// 0.15 N per axis from the hover and from the floor: tumbles, still off after 15 s,
    /// excursions, settling time, hover chatter.
    InnerLoop {
        /// Winds in the battery (each flown twice).
        #[arg(long, default_value_t = 150)]
        winds: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long)]
        json: bool,
    },
    /// Fly planners as the product does (the autopilot's flight loop: RL steps, the PID hold near
    /// the goal, the fence failsafe) over the paper's 15 evaluation winds and a seeded random set
    /// (wind up to 0.15 N per axis, start and goal anywhere in the fence): arrival rate (within
    /// 5 cm for 10 s), time to arrive, final and held error, path over straight line, action
    /// error, fence breaches, and SER_W 0 vs 1. With --fronts: the learned planner's fronts of
    /// time to arrive against action error beside the classical planners' grids, on steady,
    /// gusty and model-error sets.
    Arrival(ArrivalArgs),
}

#[derive(clap::Args, Debug)]
struct TrainArgs {
    /// baseline, dist, dist-err, dist-err-u, lstm, dist-err-learned (the paper's agents and the
    /// learned-dynamics one); ser (preference-conditioned; with --profile flight, the product's
    /// planner) or ser-w0.00 … ser-w1.00 (the fixed-weight array). Or `agent` in the run file.
    #[arg(long)]
    agent: Option<Agent>,
    /// A run file (TOML if it ends in .toml, else JSON; a model card's `training` too): any of
    /// agent, profile, seed, steps, envs, lambda, reward, wind, episode_steps, start, goal, task,
    /// ppo, lstm_hidden, ideal_model, checkpoint_every. Its relative paths are its directory's.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// One setting, KEY=VALUE with a dotted key and a TOML value: ppo.learning_rate=1e-4,
    /// reward.err=0.25, wind='"0.05,x"' (repeatable; applied after --config).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Environment steps (RL actions) to train for (default 1,000,000).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    steps: Option<u64>,
    #[arg(long)]
    seed: Option<u64>,
    /// Environments stepped per rollout (default 8; 1 in the paper-code profile).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=4096))]
    envs: Option<u64>,
    /// Model directory. Default: a new run directory, runs/train-<UTC time>/AGENT (or
    /// AGENT-seedN, paper-code/AGENT, flight); the shipped models/ are written by the training
    /// scripts with an explicit --out (e.g. --out models/dist-err).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Continue from the checkpoint of an interrupted or stopped (Ctrl-C) run of the same command.
    #[arg(long)]
    resume: bool,
    /// Replace the model already in --out (refused otherwise).
    #[arg(long)]
    force: bool,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// physical (the paper's experiment at 240 Hz, the default), paper-code (the paper's
    /// experiment as its code ran it: 50 Hz, one env, the five paper agents) or flight (the
    /// product's planner: `--agent ser`, written to models/flight).
    #[arg(long)]
    profile: Option<Profile>,
    /// λ of the SER utility u_w = R_nav + λ·w·R_err (ser, ser-wW); default: 10 in the physical
    /// profile, the flight task's in the flight profile.
    #[arg(long, value_parser = parse_positive)]
    lambda: Option<f64>,
    /// The wind the episodes fly in (physical profile): calm, paper-training, or MAG,AXES.
    #[arg(long)]
    wind: Option<String>,
    /// The flight profile's task as JSON (distributions, reward scales, λ; missing fields keep
    /// their defaults); recorded on the model card.
    #[arg(long, value_name = "FILE")]
    task: Option<PathBuf>,
    /// The learned ideal dynamics (dist-err-learned; default: `dynamics` beside the model
    /// directory, where `policy fit-model` writes it).
    #[arg(long, value_name = "DIR")]
    ideal_model: Option<PathBuf>,
}

/// `policy arrival`'s options.
#[derive(clap::Args, Debug)]
pub(crate) struct ArrivalArgs {
    /// Planners: model directories or p-controller, each optionally @physical or @flight
    /// (the autopilot the p-controller flies). Default: models/default, models/dist-err,
    /// p-controller, p-controller@physical.
    #[arg(long = "policy", value_name = "PLANNER")]
    pub policies: Vec<policy::experiments::arrival::Planner>,
    /// Random cases besides the 15 evaluation winds.
    #[arg(long, default_value_t = 200)]
    pub random: usize,
    /// Gusty cases, flown as a set of their own: random starts and goals, winds that step
    /// and gust mid-flight (the flight task's training winds).
    #[arg(long, default_value_t = policy::experiments::arrival::GUSTY_CASES)]
    pub gusty: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The preference weight SER_W the conditioned planners fly at.
    #[arg(long, default_value_t = 0.5, value_parser = parse_unit)]
    pub w: f64,
    /// The PID hold takes over within this of the goal [m] (the autopilot's PLN_HOLD_RAD;
    /// 0: the planner flies to the end).
    #[arg(long, default_value_t = flight::params::DEFAULT_HOLD_RAD_M, value_parser = parse_positive)]
    pub hold_radius: f64,
    /// Print one JSON object (summaries; per-flight records with --out).
    #[arg(long)]
    pub json: bool,
    /// Also write everything, every flight included, to this JSON file.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Measure the fronts: the learned planners given with --policy (default: models/flight and
    /// its seeds) at SER_W 0, 0.25, 0.5, 0.75 and 1 against the classical grids (p-step:
    /// gain × cap × speed; follower: cruise × accel × jerk), on the steady (15 evaluation winds +
    /// --random), gusty (--gusty) and model-error (--model) sets.
    #[arg(long)]
    pub fronts: bool,
    /// Model-error cases for --fronts: a vehicle whose mass and thrust are off by up to 10 %,
    /// with one motor at 90 % or the estimate one or two control periods late.
    #[arg(long, default_value_t = 100)]
    pub model: usize,
    /// Write the fronts' figures (one per set) into this directory (with --fronts).
    #[arg(long, value_name = "DIR")]
    pub figures: Option<PathBuf>,
}

/// `policy bench`'s options.
#[derive(clap::Args, Debug)]
pub(crate) struct BenchArgs {
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// RL actions per measurement.
    #[arg(long, default_value_t = 20_000)]
    pub actions: u64,
    /// Also time the learner's update step alone: MLP and LSTM PPO minibatches (a few seconds).
    #[arg(long)]
    pub learner: bool,
    /// Also train dist-err for STEPS and the SER-conditioned policy for 2.5 × STEPS back to
    /// back and report the wall-time ratio (the multi-objective bar: ≤ 3). Takes ~1 min per 200,000.
    #[arg(long, value_name = "STEPS")]
    pub train_ratio: Option<u64>,
    /// With --train-ratio: also write the measurement to this JSON file (the report reads
    /// docs/data/train-cost.json).
    #[arg(long, value_name = "FILE", requires = "train_ratio")]
    pub record: Option<PathBuf>,
    /// Train dist-err PPO (8 envs) for STEPS through the scalar envs and through the batch
    /// engine, back to back, and report both wall times per 1M steps, and the env steps per
    /// second of the physical and paper-code profiles' envs both ways (0: skip; 1000000 for
    /// the full run, ~1 min).
    #[arg(long, value_name = "STEPS", default_value_t = 204_800)]
    pub train: u64,
    /// The same for recurrent PPO (the lstm agent); its update dominates (0: skip).
    #[arg(long, value_name = "STEPS", default_value_t = 10_240)]
    pub train_lstm: u64,
}

fn parse_positive(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x >= 0.0 => Ok(x),
        _ => Err(format!("`{s}` is not a non-negative number")),
    }
}

fn parse_unit(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if (0.0..=1.0).contains(&x) => Ok(x),
        _ => Err(format!("`{s}` is not a weight in [0, 1]")),
    }
}

fn main() -> ExitCode {
    marq_cli::quiet_on_closed_pipe();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return marq_cli::exit(e, "policy"),
    };
    match cli.command {
        Command::FitModel {
            steps,
            seed,
            out,
            json,
            against,
        } => report_result(fit_model(
            steps as usize,
            seed,
            &out.unwrap_or_else(|| policy::output::run_dir("fit-model")),
            json,
            against.as_deref(),
        )),
        Command::Eval {
            models,
            out,
            json,
            gif,
        } => report_result(eval(
            &models,
            &out.unwrap_or_else(|| policy::output::run_dir("eval")),
            json,
            gif,
        )),
        Command::InnerLoop { winds, seed, json } => inner_loop(winds, seed, json),
        Command::Arrival(args) => report_result(arrival(&args)),
        Command::Report { models, out } => report_result(report(&models, &out)),
        Command::Train(args) => train(*args),
        Command::Sweep(args) => match policy::sweep::cli::run(&args) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {}", e.message);
                ExitCode::from(e.code)
            }
        },
        Command::RandomWalk {
            steps,
            seed,
            out,
            json,
        } => report_result(random_walk(
            steps,
            seed,
            &out.unwrap_or_else(|| policy::output::run_dir("random-walk")),
            json,
        )),
        Command::Bench(args) => bench(&args),
        Command::Pareto { models, out, json } => match pareto(
            &models,
            &out.unwrap_or_else(|| policy::output::run_dir("pareto")),
            json,
        ) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(2)
            }
        },
        Command::Reach(args) => match policy::reachability::cli::run(&args) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("policy reach: {}", e.message);
                ExitCode::from(e.code)
            }
        },
    }
}
