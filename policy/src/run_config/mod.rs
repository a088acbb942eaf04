//! A training run as data. Every knob of `policy train` (agent, profile, seed, steps, envs, λ,
//! reward weights, wind model, episode, the flight task, PPO's and the recurrent PPO's
//! hyperparameters, the ideal-dynamics model) is a key of a TOML or JSON run file
//! (`--config FILE`) or a `--set KEY=VALUE` flag; they are merged in that order onto the agent's
//! defaults (`agents::train_config_on`, `Run::env`), and the resolved [`Settings`] are recorded
//! whole on the model card (`training`), so a card is itself a run file that trains the same run
//! again. A relative path in a file is taken relative to the file; on a command line, to where
//! it was typed; by default, to the model directory: never to the working directory.
//!
//! ```toml
//! agent = "ser"
//! seed = 1
//! steps = 500_000
//! envs = 16
//! lambda = 30
//! wind = "paper-training"    # or "calm", "0.075,xyz", { Constant = [0.05, 0, 0] }, …
//! [ppo]
//! learning_rate = 1e-4
//! n_steps = 128
//! ```

use crate::agents::{self, Run};
use flight::Profile;
use learn::env::{Agent, EnvConfig, IdealModel, QuadEnv, RewardWeights};
use learn::flight_task::FlightTask;
use learn::ppo::PpoConfig;
use learn::train::{Algo, TrainConfig, TrainReport};
use nalgebra::Vector3;
use serde_json::{Map, Value};
use sim::{Wind, WindSpec};
use std::path::{Component, Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// The keys of a run file, in the order the card records them.
pub const KEYS: [&str; 17] = [
    "agent",
    "profile",
    "seed",
    "steps",
    "envs",
    "lambda",
    "reward",
    "wind",
    "episode_steps",
    "start",
    "goal",
    "task",
    "ppo",
    "lstm_hidden",
    "bf16_recurrent",
    "ideal_model",
    "checkpoint_every",
];

/// PPO keys set from the top level (`seed`, `envs`) or by the agent (`objectives`).
const PPO_DERIVED: [&str; 3] = ["seed", "n_envs", "objectives"];

/// Training steps when none are given (the paper's 1M).
pub const DEFAULT_STEPS: u64 = 1_000_000;

/// Everything a training run needs, resolved.
#[derive(Clone, Debug)]
pub struct Settings {
    pub run: Run,
    pub seed: u64,
    pub steps: u64,
    /// Environments stepped per rollout.
    pub envs: usize,
    pub reward: RewardWeights,
    /// `None` in a profile whose task draws each episode's wind.
    pub wind: Option<Wind>,
    pub episode_steps: u32,
    /// Fixed start and goal (`None` in a profile whose task draws them).
    pub start: Option<Vector3<f64>>,
    pub goal: Option<Vector3<f64>>,
    /// The learner with every hyperparameter (seed, n_envs and objectives filled in).
    pub algo: Algo,
    /// The learned ideal-dynamics model (dist-err-learned); `None`: `dynamics` beside the model
    /// directory, where `policy fit-model` writes it.
    pub ideal_model: Option<PathBuf>,
    pub checkpoint_every: u64,
}

/// Reads a run file: TOML when it ends in `.toml`, JSON otherwise; a model card stands for the
/// run it records. Relative paths inside are made relative to the file's directory.
pub fn read_file(path: &Path) -> Result<Value, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read run file {}: {e}", path.display()))?;
    let toml = path.extension().is_some_and(|e| e == "toml");
    let mut v = parse(&text, toml).map_err(|e| format!("{}: {e}", path.display()))?;
    let base = path.parent().unwrap_or(Path::new(""));
    rebase(&mut v, base);
    Ok(v)
}

/// Parses a run file's text (a model card's `training` block when it is a card).
pub fn parse(text: &str, toml: bool) -> Result<Value, String> {
    let v = parse_text(text, toml, "run file")?;
    match v {
        Value::Object(mut m) if m.contains_key("format_version") => match m.remove("training") {
            Some(t @ Value::Object(_)) => Ok(t),
            _ => legacy_run(text),
        },
        Value::Object(m) if m.get("kind").and_then(Value::as_str) == Some("ideal-dynamics") => {
            Err("this is the card of a learned dynamics model, not of a trained policy: `policy fit-model --out DIR` fits one".into())
        }
        Value::Object(_) => Ok(v),
        _ => Err("a run file is a table of settings (agent = \"dist-err\", …)".into()),
    }
}

/// The run of a model card written before cards recorded their settings: its agent, profile,
/// seed, steps and envs on the agent's defaults, which is how the training scripts ran it, if the
/// card agrees with what those defaults give today (network, observation, reward, scaling); a
/// run whose card cannot say it (the flight profile annealed its learning rate over the steps it
/// was asked for, which the card does not keep) is refused with the reason.
fn legacy_run(text: &str) -> Result<Value, String> {
    let card = flight::net::ModelCard::from_json(text).map_err(|e| e.to_string())?;
    let predates = "this model card predates recorded training settings";
    if card.profile == Profile::Flight {
        return Err(format!(
            "{predates}, and its run annealed the learning rate over a number of steps it does not record: retrain it with scripts/train-flight.sh"
        ));
    }
    let run = serde_json::json!({
        "agent": card.agent,
        "profile": card.profile.name(),
        "seed": card.seed,
        "steps": card.steps,
        "envs": card.n_envs,
    });
    let s = Settings::resolve(&run).map_err(|e| format!("{predates}, and {e}"))?;
    let ours = s.train_config(PathBuf::new(), Path::new("")).card;
    let differs = |what: &str, theirs: String, today: String| {
        Err(format!(
            "{predates}, and its {what} ({theirs}) is not what `policy train --agent {}` gives today ({today}): retrain it with its script",
            card.agent
        ))
    };
    if (card.arch, card.obs_dim, &card.hidden, card.lstm_hidden)
        != (ours.arch, ours.obs_dim, &ours.hidden, ours.lstm_hidden)
    {
        return differs(
            "network",
            format!("{:?} {} → {:?}", card.arch, card.obs_dim, card.hidden),
            format!("{:?} {} → {:?}", ours.arch, ours.obs_dim, ours.hidden),
        );
    }
    if card.reward != ours.reward || card.preference_input != ours.preference_input {
        return differs(
            "reward",
            format!("{:?}", card.reward),
            format!("{:?}", ours.reward),
        );
    }
    if card.action_scaling != ours.action_scaling {
        return differs(
            "action scaling",
            format!("{:?}", card.action_scaling),
            format!("{:?}", ours.action_scaling),
        );
    }
    Ok(run)
}

/// TOML or JSON text as JSON; `what` names the file in the error.
pub fn parse_text(text: &str, toml: bool, what: &str) -> Result<Value, String> {
    if toml {
        let t: toml::Table = toml::from_str(text).map_err(|e| {
            format!(
                "not a TOML {what}: {}",
                e.to_string().lines().next().unwrap_or("")
            )
        })?;
        serde_json::to_value(t).map_err(|e| e.to_string())
    } else {
        serde_json::from_str(text).map_err(|e| format!("not a JSON {what}: {e}"))
    }
}

/// Applies `KEY=VALUE` (a dotted key; the value a TOML value, or else a bare string) to `over`.
/// Relative paths are taken relative to `base` (the working directory for a command line).
pub fn set(over: &mut Value, assignment: &str, base: &Path) -> Result<(), String> {
    let (key, raw) = assignment.split_once('=').ok_or_else(|| {
        format!("--set `{assignment}`: write KEY=VALUE, e.g. ppo.learning_rate=1e-4")
    })?;
    let raw = raw.trim();
    let value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .map(|v| serde_json::to_value(v).expect("TOML values are JSON values"))
        .unwrap_or_else(|| Value::String(raw.to_string()));
    let mut leaf = Value::Object(Map::new());
    set_value(&mut leaf, key.trim(), value).map_err(|e| format!("--set `{assignment}`: {e}"))?;
    rebase(&mut leaf, base);
    merge(over, &leaf);
    Ok(())
}

/// Sets the dotted `key` of the table `over` to `value` (creating the tables on the way).
pub fn set_value(over: &mut Value, key: &str, value: Value) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(format!("`{key}` is not a setting name"));
    }
    let mut v = value;
    for p in parts.iter().rev() {
        let mut m = Map::new();
        m.insert(p.to_string(), v);
        v = Value::Object(m);
    }
    merge(over, &v);
    Ok(())
}

/// Deep-merges `top` onto `base`: tables recursively, anything else replaced.
pub fn merge(base: &mut Value, top: &Value) {
    match (base, top) {
        (Value::Object(b), Value::Object(t)) => {
            for (k, v) in t {
                match b.get_mut(k) {
                    Some(slot) if slot.is_object() && v.is_object() && k != "wind" => {
                        merge(slot, v)
                    }
                    _ => {
                        b.insert(k.clone(), v.clone());
                    }
                }
            }
        }
        (b, t) => *b = t.clone(),
    }
}

/// Makes the relative path-valued keys of the run file `v` relative to `base` instead.
pub fn rebase(v: &mut Value, base: &Path) {
    if let Some(Value::String(p)) = v.get_mut("ideal_model") {
        if Path::new(p.as_str()).is_relative() {
            *p = normalize(&base.join(p.as_str()))
                .to_string_lossy()
                .into_owned();
        }
    }
}

/// Merges `top` onto the serialised defaults `base`, refusing keys the defaults do not have.
fn merge_known(base: &mut Value, top: &Value, at: &str) -> Result<(), String> {
    let (Value::Object(b), Value::Object(t)) = (&mut *base, top) else {
        return Err(format!("`{at}` is a table of settings"));
    };
    for (k, v) in t {
        let Some(slot) = b.get_mut(k) else {
            let known: Vec<&str> = b.keys().map(|s| s.as_str()).collect();
            return Err(format!(
                "unknown setting `{at}.{k}`; {at} has {}",
                known.join(", ")
            ));
        };
        if slot.is_object() && v.is_object() {
            merge_known(slot, v, &format!("{at}.{k}"))?;
        } else {
            *slot = v.clone();
        }
    }
    Ok(())
}

/// A wind model: `calm`, `paper-training` (the paper's seven vectors cycled every 20 RL steps),
/// `MAG,AXES` (a constant force, e.g. `0.075,xyz`), or any `sim::Wind` as a table
/// (`{ Constant = [0.05, 0, 0] }`, `{ Random = { seed = 1, period = 2.0, max = [0.05, 0.05, 0.05],
/// duty = 1.0 } }`, …).
pub fn parse_wind(v: &Value) -> Result<Wind, String> {
    match v {
        Value::String(s) if s == "calm" => Ok(Wind::Calm),
        Value::String(s) if s == "paper-training" => Ok(Wind::paper_training()),
        // A card records a calm wind as the model's name for it.
        Value::String(s) if s == "Calm" => Ok(Wind::Calm),
        Value::String(s) => s
            .parse::<WindSpec>()
            .map(Wind::from)
            .map_err(|e| format!("wind: {e} (or calm, paper-training, or a table such as {{ Constant = [0.05, 0, 0] }})")),
        other => serde_json::from_value(other.clone()).map_err(|e| {
            format!("wind: {e}; write calm, paper-training, MAG,AXES or a table such as {{ Constant = [0.05, 0, 0] }}")
        }),
    }
}

fn field<T: serde::de::DeserializeOwned>(
    m: &Map<String, Value>,
    k: &str,
) -> Result<Option<T>, String> {
    m.get(k)
        .map(|v| serde_json::from_value(v.clone()).map_err(|e| format!("setting `{k}`: {e}")))
        .transpose()
}

fn parsed<T: std::str::FromStr<Err = String>>(
    m: &Map<String, Value>,
    k: &str,
) -> Result<Option<T>, String> {
    field::<String>(m, k)?.map(|s| s.parse()).transpose()
}

fn positive<T: PartialOrd + Default + std::fmt::Display>(k: &str, v: T) -> Result<T, String> {
    if v > T::default() {
        Ok(v)
    } else {
        Err(format!("setting `{k}` must be positive (got {v})"))
    }
}

fn vector(m: &Map<String, Value>, k: &str) -> Result<Option<Vector3<f64>>, String> {
    Ok(field::<[f64; 3]>(m, k)?.map(Vector3::from))
}

impl Settings {
    /// The run `over` describes (a merged run file and flags), on the agent's defaults.
    pub fn resolve(over: &Value) -> Result<Settings, String> {
        let m = over
            .as_object()
            .ok_or("a run file is a table of settings (agent = \"dist-err\", …)")?;
        if let Some(k) = m.keys().find(|k| !KEYS.contains(&k.as_str())) {
            return Err(format!(
                "unknown setting `{k}`; a run has {}",
                KEYS.join(", ")
            ));
        }
        let agent: Agent = parsed(m, "agent")?
            .ok_or("no agent: give --agent NAME or agent = \"NAME\" in the run file")?;
        let profile: Profile = parsed(m, "profile")?.unwrap_or_default();
        let seed = field(m, "seed")?.unwrap_or(0);
        let steps = positive("steps", field(m, "steps")?.unwrap_or(DEFAULT_STEPS))?;
        let envs = positive("envs", field(m, "envs")?.unwrap_or(agents::n_envs(profile)))?;
        let lambda: Option<f64> = field(m, "lambda")?;
        if lambda.is_some_and(|l| !(l.is_finite() && l >= 0.0)) {
            return Err("setting `lambda` must be a non-negative number".into());
        }
        let task = match m.get("task") {
            None => None,
            Some(t) => {
                let mut base =
                    serde_json::to_value(FlightTask::default()).expect("a task serialises");
                merge_known(&mut base, t, "task")?;
                Some(serde_json::from_value::<FlightTask>(base).map_err(|e| format!("task: {e}"))?)
            }
        };
        let run = Run {
            agent,
            profile,
            lambda,
            task,
        };
        run.validate()?;
        let env = run.env();
        let drawn = env.task.is_some();

        let mut reward = serde_json::to_value(env.weights).expect("weights serialise");
        if let Some(r) = m.get("reward") {
            merge_known(&mut reward, r, "reward")?;
        }
        let reward: RewardWeights =
            serde_json::from_value(reward).map_err(|e| format!("reward: {e}"))?;
        if ![reward.nav, reward.err, reward.action]
            .iter()
            .all(|w| w.is_finite())
        {
            return Err("reward weights must be finite numbers".into());
        }
        let only_fixed = |k: &str| {
            if drawn && m.contains_key(k) {
                Err(format!(
                    "the {} profile draws each episode's {k} from its task: set task.* instead",
                    profile.name()
                ))
            } else {
                Ok(())
            }
        };
        only_fixed("wind")?;
        only_fixed("start")?;
        only_fixed("goal")?;
        let wind = match m.get("wind") {
            Some(w) => Some(parse_wind(w)?),
            None => (!drawn).then(|| env.wind.clone()),
        };
        let episode_steps = positive(
            "episode_steps",
            field(m, "episode_steps")?.unwrap_or(env.episode_steps),
        )?;
        let start = vector(m, "start")?.or((!drawn).then_some(env.start));
        let goal = vector(m, "goal")?.or((!drawn).then_some(env.goal));
        check_bounds(&env, wind.as_ref(), start.as_ref(), goal.as_ref())?;

        let mut effective = env.clone();
        effective.weights = reward;
        let defaults = agents::train_config_on(&run, &effective, steps, seed, envs, PathBuf::new());
        let mut algo = defaults.algo;
        let ppo = match &mut algo {
            Algo::Mlp(p) => p,
            Algo::Lstm(r) => {
                if let Some(h) = field::<usize>(m, "lstm_hidden")? {
                    r.lstm_hidden = positive("lstm_hidden", h)?;
                }
                if let Some(b) = field::<bool>(m, "bf16_recurrent")? {
                    r.bf16_recurrent = b;
                }
                &mut r.ppo
            }
        };
        if let Some(k) = ["lstm_hidden", "bf16_recurrent"]
            .into_iter()
            .find(|k| !agent.recurrent() && m.contains_key(*k))
        {
            return Err(format!(
                "setting `{k}` is for the recurrent agent (lstm), not {}",
                agent.name()
            ));
        }
        if let Some(p) = m.get("ppo") {
            if let Some(k) = p
                .as_object()
                .and_then(|o| o.keys().find(|k| PPO_DERIVED.contains(&k.as_str())))
            {
                return Err(format!(
                    "setting `ppo.{k}` comes from the run: set {} instead",
                    match k.as_str() {
                        "seed" => "`seed` at the top level",
                        "n_envs" => "`envs` at the top level",
                        _ => "`reward` (the agent picks its objectives)",
                    }
                ));
            }
            let mut base = knobs(ppo);
            merge_known(&mut base, p, "ppo")?;
            let derived = j(&*ppo);
            for k in PPO_DERIVED {
                base[k] = derived[k].clone();
            }
            *ppo = serde_json::from_value(base).map_err(|e| format!("ppo: {e}"))?;
            check_ppo(ppo)?;
        }
        let ideal_model: Option<PathBuf> = field(m, "ideal_model")?;
        if ideal_model.is_some() && !agent.learned_ideal() {
            return Err(format!(
                "setting `ideal_model` is for dist-err-learned, not {}",
                agent.name()
            ));
        }
        let checkpoint_every = field(m, "checkpoint_every")?.unwrap_or(defaults.checkpoint_every);
        Ok(Settings {
            run,
            seed,
            steps,
            envs,
            reward,
            wind,
            episode_steps,
            start,
            goal,
            algo,
            ideal_model,
            checkpoint_every,
        })
    }

    pub fn agent(&self) -> Agent {
        self.run.agent
    }

    /// The env configuration every env of the run starts from.
    pub fn env_config(&self) -> EnvConfig {
        let mut cfg = self.run.env();
        cfg.weights = self.reward;
        if let Some(w) = &self.wind {
            cfg.wind = w.clone();
        }
        cfg.episode_steps = self.episode_steps;
        if let Some(s) = self.start {
            cfg.start = s;
        }
        if let Some(g) = self.goal {
            cfg.goal = g;
        }
        cfg
    }

    /// Where the ideal-dynamics model is for a run written to `model_dir` (learned-ideal agents).
    pub fn ideal_dir(&self, model_dir: &Path) -> Option<PathBuf> {
        self.agent().learned_ideal().then(|| {
            self.ideal_model
                .clone()
                .unwrap_or_else(|| model_dir.join("..").join("dynamics"))
        })
    }

    /// The ideal-dynamics model a run written to `model_dir` measures its action error against.
    pub fn ideal(&self, model_dir: &Path) -> Result<Option<Arc<dyn IdealModel>>, String> {
        self.ideal_dir(model_dir)
            .map(|d| agents::ideal_from(&d))
            .transpose()
    }

    /// The run's envs, env `i` seeded as the trainer seeds it.
    pub fn envs(&self, ideal: Option<Arc<dyn IdealModel>>) -> Vec<QuadEnv> {
        agents::envs_from(
            self.agent(),
            &self.env_config(),
            ideal,
            self.seed,
            self.envs,
        )
    }

    /// The training of this run into `out_dir` (the final model directory `model_dir` decides the
    /// relative paths the card records).
    pub fn train_config(&self, out_dir: PathBuf, model_dir: &Path) -> TrainConfig {
        let mut c = agents::train_config_on(
            &self.run,
            &self.env_config(),
            self.steps,
            self.seed,
            self.envs,
            out_dir,
        );
        c.algo = self.algo.clone();
        c.checkpoint_every = self.checkpoint_every;
        if let Algo::Lstm(r) = &self.algo {
            c.card.lstm_hidden = Some(r.lstm_hidden);
        }
        let ideal = self
            .ideal_dir(model_dir)
            .map(|d| relative_to(&d, model_dir));
        c.card.ideal_model = ideal.as_ref().map(|p| p.to_string_lossy().into_owned());
        c.card.training = Some(self.record(ideal.as_deref()));
        c
    }

    /// The resolved settings as a run file (the card's `training`); `ideal` as the card gives it,
    /// relative to the model directory.
    pub fn record(&self, ideal: Option<&Path>) -> Value {
        let mut m = Map::new();
        let mut put = |k: &str, v: Value| {
            m.insert(k.to_string(), v);
        };
        put("agent", Value::String(self.agent().name().into()));
        put("profile", Value::String(self.run.profile.name().into()));
        put("seed", self.seed.into());
        put("steps", self.steps.into());
        put("envs", self.envs.into());
        if let Some(l) = self.run.lambda {
            put("lambda", l.into());
        }
        put("reward", j(&self.reward));
        if let Some(w) = &self.wind {
            put("wind", j(w));
        }
        put("episode_steps", self.episode_steps.into());
        if let Some(s) = &self.start {
            put("start", j(s));
        }
        if let Some(g) = &self.goal {
            put("goal", j(g));
        }
        if let Some(t) = &self.run.task {
            put("task", j(t));
        }
        let ppo = match &self.algo {
            Algo::Mlp(p) => p,
            Algo::Lstm(r) => {
                put("lstm_hidden", r.lstm_hidden.into());
                put("bf16_recurrent", r.bf16_recurrent.into());
                &r.ppo
            }
        };
        put("ppo", knobs(ppo));
        if let Some(i) = ideal {
            put(
                "ideal_model",
                Value::String(i.to_string_lossy().into_owned()),
            );
        }
        put("checkpoint_every", self.checkpoint_every.into());
        Value::Object(m)
    }
}

/// What no episode can fly: a wind past the vehicle's spare thrust (for a task that draws its
/// winds, its strongest steady wind with one gust on top, on every axis at once: overlapping gusts
/// may briefly go past it, as gusts do), a start or goal outside the arena (`learn::env::bounds`).
fn check_bounds(
    env: &EnvConfig,
    wind: Option<&Wind>,
    start: Option<&Vector3<f64>>,
    goal: Option<&Vector3<f64>>,
) -> Result<(), String> {
    use learn::env::bounds;
    if let Some(w) = wind {
        bounds::check_wind("wind", w, &env.physics)?;
    }
    if let Some(t) = &env.task {
        let most = Vector3::repeat(t.max_wind_n + t.max_gust_n);
        bounds::check_wind(
            "task.max_wind_n + task.max_gust_n",
            &Wind::Random {
                seed: 0,
                period: 1.0,
                max: most,
                duty: 1.0,
            },
            &env.physics,
        )?;
    }
    if let Some(p) = start {
        bounds::check_point("start", p)?;
    }
    if let Some(p) = goal {
        bounds::check_point("goal", p)?;
    }
    Ok(())
}

/// One of the settings' parts as JSON (through text, so an f32 reads as written: 0.2, not
/// 0.20000000298023224).
fn j<T: serde::Serialize>(v: &T) -> Value {
    let text = serde_json::to_string(v).expect("settings serialise");
    serde_json::from_str(&text).expect("serde_json reads what it writes")
}

/// The PPO settings a run file may set (all but [`PPO_DERIVED`]).
fn knobs(p: &PpoConfig) -> Value {
    let mut v = j(p);
    if let Value::Object(o) = &mut v {
        for k in PPO_DERIVED {
            o.remove(k);
        }
    }
    v
}

/// How a run is trained, beside what it is: continue a stopped run, replace a model already
/// there, show progress, and a flag that stops it after the current update (Ctrl-C).
#[derive(Clone, Debug, Default)]
pub struct TrainOptions {
    pub resume: bool,
    pub overwrite: bool,
    pub progress: bool,
    pub stop: Option<Arc<AtomicBool>>,
}

impl Settings {
    /// Trains the run into the model directory `out` (`train::train_into`).
    pub fn train(&self, out: &Path, opts: &TrainOptions) -> Result<TrainReport, String> {
        let ideal = self.ideal(out)?;
        let mut cfg = self.train_config(learn::train::staging_dir(out), out);
        cfg.resume = opts.resume;
        cfg.overwrite = opts.overwrite;
        cfg.progress = opts.progress;
        cfg.stop = opts.stop.clone();
        learn::train::train_into(&cfg, self.envs(ideal), out)
    }
}

/// The learner's settings make sense (the learner checks its own sizes again).
fn check_ppo(p: &PpoConfig) -> Result<(), String> {
    let bad = |m: &str| Err(format!("ppo: {m}"));
    if p.n_steps == 0 || p.batch_size == 0 || p.n_epochs == 0 {
        return bad("n_steps, batch_size and n_epochs must be positive");
    }
    if !(p.learning_rate.is_finite() && p.learning_rate > 0.0) {
        return bad("learning_rate must be a positive number");
    }
    let unit = |x: f32| (0.0..=1.0).contains(&x);
    if !(unit(p.gamma) && p.gamma > 0.0 && unit(p.gae_lambda)) {
        return bad("gamma must be in (0, 1] and gae_lambda in [0, 1]");
    }
    let pos = |x: f32| x.is_finite() && x > 0.0;
    if !(pos(p.clip_range) && pos(p.max_grad_norm)) {
        return bad("clip_range and max_grad_norm must be positive");
    }
    if p.hidden.is_empty() || p.hidden.contains(&0) {
        return bad("hidden must list positive layer widths, e.g. [64, 64]");
    }
    Ok(())
}

/// `p` absolute (against the working directory, for paths typed on a command line) with `.` and
/// `..` resolved lexically (the directories may not exist yet).
pub fn normalize(p: &Path) -> PathBuf {
    let p = if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir().unwrap_or_default().join(p)
    };
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::ParentDir => {
                out.pop();
            }
            Component::CurDir => {}
            c => out.push(c),
        }
    }
    out
}

/// `path` relative to `dir` when both lie under one root (`../dynamics`), else `path` absolute.
pub fn relative_to(path: &Path, dir: &Path) -> PathBuf {
    let (p, d) = (normalize(path), normalize(dir));
    let common = p
        .components()
        .zip(d.components())
        .take_while(|(a, b)| a == b)
        .count();
    if common <= 1 {
        return p;
    }
    let mut rel = PathBuf::new();
    for _ in d.components().skip(common) {
        rel.push("..");
    }
    for c in p.components().skip(common) {
        rel.push(c);
    }
    rel
}

#[cfg(test)]
mod tests;
