//! The `marq` Python package's native module, `marq._marq`: thin bindings over marq's public
//! APIs. [`Env`] is one `learn::env::QuadEnv` (the training env: the autopilot's one RL step,
//! `flight::rl_step::Stepper`) built from a run file's settings (`policy::run_config`), and
//! [`VecEnv`] N of them stepped in parallel on every core with Gymnasium's autoreset rules; the
//! functions train a run (`Settings::train`, stopped cleanly by Ctrl-C) and read and run sweeps
//! (`policy::sweep`). Each step reports its facts (`learn::env::facts`: position, distance,
//! success, crash, fence, arena, action error, wind, why it ended); `render` draws a frame
//! (`render`); `Model` is a trained model to act with (`model`). The GIL is released while Rust
//! works. The Gymnasium classes around these are `marq/env.py`.

mod model;
use marq_plot::render;

use learn::env::facts::StepFacts;
use learn::env::{Agent, Env as _, QuadEnv};
use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use policy::agents;
use policy::run_config::{self, Settings};
use policy::sweep::Sweep;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use rayon::prelude::*;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A step's facts for Python: position, goal, distance, success, crashed, out of fence, action
/// error, wind, and why the episode ended (None while it goes on).
type Facts = (
    [f64; 3],
    [f64; 3],
    f64,
    bool,
    bool,
    bool,
    [f64; 3],
    [f64; 3],
    Option<&'static str>,
);

fn facts(f: &StepFacts) -> Facts {
    (
        f.position.into(),
        f.goal.into(),
        f.distance_m,
        f.success,
        f.crashed,
        f.out_of_fence,
        f.action_error.into(),
        f.wind.into(),
        f.end.map(|e| e.name()),
    )
}

/// The trail's resolution: points closer than this to the last one kept are dropped [m].
const TRAIL_STEP_M: f64 = 0.01;

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn json(text: &str, what: &str) -> PyResult<serde_json::Value> {
    serde_json::from_str(text).map_err(|e| value_error(format!("{what}: {e}")))
}

fn settings(run: &str) -> PyResult<Settings> {
    Settings::resolve(&json(run, "run settings")?).map_err(value_error)
}

/// One env of the run, its preference fixed at `preference` when given.
fn build(s: &Settings, preference: Option<f64>) -> PyResult<QuadEnv> {
    let agent = s.agent();
    let ideal = match (&s.ideal_model, agent.learned_ideal()) {
        (_, false) => None,
        (Some(dir), true) => Some(agents::ideal_from(dir).map_err(value_error)?),
        (None, true) => {
            return Err(value_error(format!(
                "{} measures its action error against a learned model: pass ideal_model=DIR (what `policy fit-model` writes, e.g. models/dynamics)",
                agent.name()
            )))
        }
    };
    let mut env = agents::make_env(agent, s.env_config(), ideal);
    if let Some(w) = preference {
        if env.cfg.layout.preference_index().is_none() || agent.fixed_preference().is_some() {
            return Err(value_error(format!(
                "{} takes no preference: only ser (and the flight profile's planner) observe w",
                agent.name()
            )));
        }
        if !(0.0..=1.0).contains(&w) {
            return Err(value_error(format!(
                "preference {w} is not a weight in [0, 1]"
            )));
        }
        env.observer_mut().preference = w;
    }
    Ok(env)
}

/// Whether envs of this run draw w per episode (ser with no fixed preference, as in training).
fn samples(s: &Settings, preference: Option<f64>) -> bool {
    s.agent() == Agent::Ser && preference.is_none()
}

fn seed(env: &mut QuadEnv, seed: u64, sample: bool) {
    agents::seed_env(env, seed, 0, sample);
}

/// The action as the env takes it, or why not.
fn checked_action(a: &[f32], act_dim: usize) -> PyResult<[f32; 4]> {
    if a.len() != act_dim {
        return Err(value_error(format!(
            "an action has {act_dim} entries [dx, dy, dz, speed] in [-1, 1], not {}",
            a.len()
        )));
    }
    if let Some(bad) = a.iter().find(|v| !v.is_finite()) {
        return Err(value_error(format!(
            "action {a:?} has a non-finite entry {bad}"
        )));
    }
    Ok(std::array::from_fn(|i| a[i].clamp(-1.0, 1.0)))
}

/// Where an env is in its episode.
#[derive(Clone, Copy, PartialEq)]
enum Phase {
    Unreset,
    Running,
    Ended,
}

/// One training env.
#[pyclass(module = "marq._marq")]
#[derive(Clone)]
struct Env {
    env: QuadEnv,
    sample: bool,
    phase: Phase,
    /// The path flown this episode, for `render`.
    trail: Vec<nalgebra::Vector3<f64>>,
}

#[pymethods]
impl Env {
    /// `run`: a run file's settings as JSON (`policy::run_config`); `preference`: fix w (ser).
    #[new]
    #[pyo3(signature = (run, preference = None))]
    fn new(run: &str, preference: Option<f64>) -> PyResult<Self> {
        let s = settings(run)?;
        Ok(Env {
            env: build(&s, preference)?,
            sample: samples(&s, preference),
            phase: Phase::Unreset,
            trail: Vec::new(),
        })
    }

    /// A copy in the same state, mid-episode included (`copy.deepcopy`).
    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Env {
        self.clone()
    }

    fn __copy__(&self) -> Env {
        self.clone()
    }

    /// The facts of the vehicle now (as after a reset: no action error, no end).
    fn facts(&self) -> Facts {
        facts(&StepFacts::of(&self.env, None))
    }

    /// One frame, `height` × `width` × 3 RGB (`render`), of the episode so far.
    fn render<'py>(
        &self,
        py: Python<'py>,
        width: usize,
        height: usize,
    ) -> PyResult<Bound<'py, numpy::PyArray3<u8>>> {
        if !(16..=4096).contains(&width) || !(16..=4096).contains(&height) {
            return Err(value_error(format!(
                "a frame of {width} × {height} pixels: each side from 16 to 4096"
            )));
        }
        let w = self.env.world();
        let scene = render::Scene {
            pos: w.state.pos,
            att: w.state.att,
            goal: self.env.goal(),
            trail: &self.trail,
            wind: w.wind_force(),
            fence: self.env.flight_loop().map(|fl| {
                let p = &fl.params;
                (
                    p.get(flight::params::FENCE_RAD),
                    p.get(flight::params::FENCE_ALT),
                )
            }),
        };
        let px = py.detach(|| render::draw(&scene, width, height));
        Ok(
            numpy::ndarray::Array3::from_shape_vec((height, width, 3), px)
                .expect("h × w × 3 bytes")
                .into_pyarray(py),
        )
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        self.env.obs_dim()
    }

    #[getter]
    fn act_dim(&self) -> usize {
        self.env.act_dim()
    }

    #[getter]
    fn obs_names(&self) -> Vec<String> {
        self.env
            .cfg
            .layout
            .names()
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    #[getter]
    fn episode_steps(&self) -> u32 {
        self.env.cfg.episode_steps
    }

    /// Seconds of flight per step (one closed-loop action at most this long).
    #[getter]
    fn action_s(&self) -> f64 {
        self.env.cfg.autopilot.executor.max_duration_s
    }

    /// The preference w of the current episode (0.5 where none is observed).
    #[getter]
    fn preference(&self) -> f64 {
        self.env.stepper().observer.preference
    }

    /// Fix w from the next episode on (an env that draws w per episode refuses).
    fn set_preference(&mut self, w: f64) -> PyResult<()> {
        if self.sample {
            return Err(value_error(
                "this env draws w per episode (made with preference=None): make it with preference=W",
            ));
        }
        if self.env.cfg.layout.preference_index().is_none() {
            return Err(value_error("this env observes no preference w"));
        }
        if !(0.0..=1.0).contains(&w) {
            return Err(value_error(format!(
                "preference {w} is not a weight in [0, 1]"
            )));
        }
        self.env.observer_mut().preference = w;
        Ok(())
    }

    /// The goal of the current episode [m].
    #[getter]
    fn goal(&self) -> [f64; 3] {
        self.env.goal().into()
    }

    /// The vehicle's true position [m].
    #[getter]
    fn position(&self) -> [f64; 3] {
        self.env.world().state.pos.into()
    }

    /// Start an episode; `seed` re-seeds the env's streams (wind phase, task, preferences).
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> Bound<'py, PyArray1<f32>> {
        if let Some(s) = seed {
            self::seed(&mut self.env, s, self.sample);
        }
        self.phase = Phase::Running;
        let obs = py.detach(|| self.env.reset());
        self.trail.clear();
        self.trail.push(self.env.world().state.pos);
        PyArray1::from_vec(py, obs)
    }

    /// One RL step: (obs, reward, terminated, truncated, [R_nav, R_err], facts).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f32>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f32>>,
        f32,
        bool,
        bool,
        (f32, f32),
        Facts,
    )> {
        match self.phase {
            Phase::Running => {}
            Phase::Unreset => return Err(PyRuntimeError::new_err("call reset() before step()")),
            Phase::Ended => {
                return Err(PyRuntimeError::new_err(
                    "the episode has ended (terminated or truncated): call reset()",
                ))
            }
        }
        let a = checked_action(action.as_slice().map_err(value_error)?, self.env.act_dim())?;
        let (s, info) = py.detach(|| self.env.step_full(&a));
        for p in info.outcome.trajectory.iter().chain([&info.outcome.end]) {
            render::extend_trail(&mut self.trail, *p, TRAIL_STEP_M);
        }
        if s.terminated || s.truncated {
            self.phase = Phase::Ended;
        }
        let f = facts(&StepFacts::of(&self.env, Some((&s, &info))));
        Ok((
            PyArray1::from_vec(py, s.obs),
            s.reward,
            s.terminated,
            s.truncated,
            (s.objectives[0], s.objectives[1]),
            f,
        ))
    }
}

/// N training envs stepped together on every core. Autoreset as Gymnasium's: `next-step` (an
/// env that ended is reset by the next call to step, whose action it ignores) or `same-step`
/// (reset at once; the last observation comes back in `final_obs`).
#[pyclass(module = "marq._marq")]
struct VecEnv {
    envs: Vec<QuadEnv>,
    sample: bool,
    same_step: bool,
    ended: Vec<bool>,
    started: bool,
}

/// What one env did in one vector step.
struct Lane {
    obs: Vec<f32>,
    reward: f32,
    terminated: bool,
    truncated: bool,
    objectives: [f32; 2],
    final_obs: Option<Vec<f32>>,
    /// The step's facts (none on a NEXT_STEP reset, which takes no step).
    stepped: Option<StepFacts>,
    /// The facts after a reset this call took (NEXT_STEP's, or SAME_STEP's after the last step).
    reset: Option<StepFacts>,
}

type VecStep<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f32>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray2<f32>>,
    Option<Bound<'py, PyArray2<f32>>>,
    Bound<'py, pyo3::types::PyDict>,
    Bound<'py, pyo3::types::PyDict>,
);

/// The facts of the lanes that have them, as arrays over all lanes (zeros elsewhere) with the
/// mask of the lanes that do: position, goal, distance, is_success, crashed, out_of_fence,
/// action_error, wind, end (an index into `END_NAMES`, 0 for none), and `_mask`.
fn facts_table<'py>(
    py: Python<'py>,
    lanes: &[Option<&StepFacts>],
) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    use pyo3::types::PyDictMethods;
    let n = lanes.len();
    let vec3 = |f: &dyn Fn(&StepFacts) -> nalgebra::Vector3<f64>| {
        let data: Vec<f64> = lanes
            .iter()
            .flat_map(|l| l.map_or([0.0; 3], |x| f(x).into()))
            .collect();
        Array2::from_shape_vec((n, 3), data)
            .expect("n × 3")
            .into_pyarray(py)
    };
    let d = pyo3::types::PyDict::new(py);
    d.set_item("position", vec3(&|f| f.position))?;
    d.set_item("goal", vec3(&|f| f.goal))?;
    d.set_item("action_error", vec3(&|f| f.action_error))?;
    d.set_item("wind", vec3(&|f| f.wind))?;
    let col = |f: &dyn Fn(&StepFacts) -> f64| -> Vec<f64> {
        lanes.iter().map(|l| l.map_or(0.0, f)).collect()
    };
    let flag = |f: &dyn Fn(&StepFacts) -> bool| -> Vec<bool> {
        lanes.iter().map(|l| l.is_some_and(f)).collect()
    };
    d.set_item("distance", PyArray1::from_vec(py, col(&|f| f.distance_m)))?;
    d.set_item("is_success", PyArray1::from_vec(py, flag(&|f| f.success)))?;
    d.set_item("crashed", PyArray1::from_vec(py, flag(&|f| f.crashed)))?;
    d.set_item(
        "out_of_fence",
        PyArray1::from_vec(py, flag(&|f| f.out_of_fence)),
    )?;
    let end: Vec<u8> = lanes
        .iter()
        .map(|l| {
            l.and_then(|f| f.end).map_or(0, |e| {
                END_NAMES.iter().position(|n| *n == e.name()).unwrap_or(0) as u8
            })
        })
        .collect();
    d.set_item("end", PyArray1::from_vec(py, end))?;
    let mask: Vec<bool> = lanes.iter().map(|l| l.is_some()).collect();
    d.set_item("_mask", PyArray1::from_vec(py, mask))?;
    Ok(d)
}

/// The names `facts_table`'s `end` indexes (0: the episode goes on).
const END_NAMES: [&str; 7] = [
    "",
    "arrived",
    "crashed",
    "fence",
    "out-of-arena",
    "non-finite",
    "time-limit",
];

fn rows<'py>(py: Python<'py>, data: Vec<f32>, n: usize, d: usize) -> Bound<'py, PyArray2<f32>> {
    Array2::from_shape_vec((n, d), data)
        .expect("n rows of d")
        .into_pyarray(py)
}

#[pymethods]
impl VecEnv {
    #[new]
    #[pyo3(signature = (run, num_envs, preference = None, autoreset = "next-step"))]
    fn new(run: &str, num_envs: usize, preference: Option<f64>, autoreset: &str) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(value_error("num_envs must be at least 1"));
        }
        let same_step = match autoreset {
            "next-step" => false,
            "same-step" => true,
            other => {
                return Err(value_error(format!(
                    "autoreset `{other}`: next-step or same-step"
                )))
            }
        };
        let s = settings(run)?;
        let first = build(&s, preference)?;
        Ok(VecEnv {
            envs: vec![first; num_envs],
            sample: samples(&s, preference),
            same_step,
            ended: vec![false; num_envs],
            started: false,
        })
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.envs.len()
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        self.envs[0].obs_dim()
    }

    /// The preference w of each env's current episode.
    #[getter]
    fn preferences(&self) -> Vec<f64> {
        self.envs
            .iter()
            .map(|e| e.stepper().observer.preference)
            .collect()
    }

    /// Reset every env; `seeds[i]` re-seeds env i (as `Env.reset(seed)` does). Returns the
    /// observations and the envs' facts (as `step`'s tables).
    #[pyo3(signature = (seeds = None))]
    #[allow(clippy::type_complexity)]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Option<Vec<u64>>,
    ) -> PyResult<(Bound<'py, PyArray2<f32>>, Bound<'py, pyo3::types::PyDict>)> {
        let n = self.envs.len();
        if let Some(s) = &seeds {
            if s.len() != n {
                return Err(value_error(format!("{} seeds for {n} envs", s.len())));
            }
        }
        let sample = self.sample;
        let d = self.obs_dim();
        let obs: Vec<f32> = py.detach(|| {
            self.envs
                .par_iter_mut()
                .enumerate()
                .flat_map_iter(|(i, e)| {
                    if let Some(s) = &seeds {
                        seed(e, s[i], sample);
                    }
                    e.reset()
                })
                .collect()
        });
        self.ended.fill(false);
        self.started = true;
        let f: Vec<StepFacts> = self.envs.iter().map(|e| StepFacts::of(e, None)).collect();
        let lanes: Vec<Option<&StepFacts>> = f.iter().map(Some).collect();
        Ok((rows(py, obs, n, d), facts_table(py, &lanes)?))
    }

    /// Step every env with its row of `actions` (n × 4): (obs, rewards, terminated, truncated,
    /// objectives [R_nav, R_err] per env, final_obs or None).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<VecStep<'py>> {
        if !self.started {
            return Err(PyRuntimeError::new_err("call reset() before step()"));
        }
        let (n, d) = (self.envs.len(), self.obs_dim());
        let act_dim = self.envs[0].act_dim();
        if actions.shape() != [n, act_dim] {
            return Err(value_error(format!(
                "actions have shape {:?}; this vector env takes ({n}, {act_dim})",
                actions.shape()
            )));
        }
        let flat = actions.as_slice().map_err(value_error)?;
        let acts: Vec<[f32; 4]> = flat
            .chunks(act_dim)
            .map(|a| checked_action(a, act_dim))
            .collect::<PyResult<_>>()?;
        let same_step = self.same_step;
        let lanes: Vec<Lane> = py.detach(|| {
            self.envs
                .par_iter_mut()
                .zip(self.ended.par_iter_mut())
                .zip(acts.par_iter())
                .map(|((env, ended), a)| {
                    if *ended {
                        *ended = false;
                        let obs = env.reset();
                        return Lane {
                            obs,
                            reward: 0.0,
                            terminated: false,
                            truncated: false,
                            objectives: [0.0; 2],
                            final_obs: None,
                            stepped: None,
                            reset: Some(StepFacts::of(env, None)),
                        };
                    }
                    let (s, info) = env.step_full(a);
                    let stepped = Some(StepFacts::of(env, Some((&s, &info))));
                    let done = s.terminated || s.truncated;
                    let (obs, final_obs, reset) = if done && same_step {
                        let obs = env.reset();
                        (obs, Some(s.obs), Some(StepFacts::of(env, None)))
                    } else {
                        *ended = done;
                        (s.obs, None, None)
                    };
                    Lane {
                        obs,
                        reward: s.reward,
                        terminated: s.terminated,
                        truncated: s.truncated,
                        objectives: s.objectives,
                        final_obs,
                        stepped,
                        reset,
                    }
                })
                .collect()
        });
        let mut obs = Vec::with_capacity(n * d);
        let mut objectives = Vec::with_capacity(2 * n);
        let any_final = lanes.iter().any(|l| l.final_obs.is_some());
        let mut finals = if any_final {
            vec![0.0f32; n * d]
        } else {
            Vec::new()
        };
        for (i, l) in lanes.iter().enumerate() {
            obs.extend_from_slice(&l.obs);
            objectives.extend_from_slice(&l.objectives);
            if let Some(f) = &l.final_obs {
                finals[i * d..(i + 1) * d].copy_from_slice(f);
            }
        }
        let stepped: Vec<Option<&StepFacts>> = lanes.iter().map(|l| l.stepped.as_ref()).collect();
        let reset: Vec<Option<&StepFacts>> = lanes.iter().map(|l| l.reset.as_ref()).collect();
        let (stepped, reset) = (facts_table(py, &stepped)?, facts_table(py, &reset)?);
        Ok((
            rows(py, obs, n, d),
            PyArray1::from_vec(py, lanes.iter().map(|l| l.reward).collect()),
            PyArray1::from_vec(py, lanes.iter().map(|l| l.terminated).collect()),
            PyArray1::from_vec(py, lanes.iter().map(|l| l.truncated).collect()),
            rows(py, objectives, n, 2),
            any_final.then(|| rows(py, finals, n, d)),
            stepped,
            reset,
        ))
    }
}

/// A run file (TOML if it ends in .toml, else JSON; a model card's `training` too) as JSON, its
/// relative paths made relative to its directory.
#[pyfunction]
fn read_run_file(path: &str) -> PyResult<String> {
    run_config::read_file(Path::new(path))
        .map(|v| v.to_string())
        .map_err(value_error)
}

/// `top` merged onto `base` (run files as JSON); relative paths in `top` are the caller's.
#[pyfunction]
fn merge_run(base: &str, top: &str) -> PyResult<String> {
    let mut b = json(base, "run settings")?;
    let mut t = json(top, "run settings")?;
    let here = std::env::current_dir().map_err(value_error)?;
    run_config::rebase(&mut t, &here);
    run_config::merge(&mut b, &t);
    Ok(b.to_string())
}

/// The resolved settings of a run (every knob, as the model card records them), as JSON.
#[pyfunction]
fn resolve(run: &str) -> PyResult<String> {
    let s = settings(run)?;
    let ideal = s.ideal_model.clone();
    Ok(s.record(ideal.as_deref()).to_string())
}

/// Runs `work` (a training) on a thread of its own while this thread, holding the GIL only
/// briefly, checks for Python's signals: the first KeyboardInterrupt (Ctrl-C) sets `stop`, so the
/// run ends after its current update and saves what it has; a second one gives up waiting and
/// raises at once (the run still stops and saves on its own).
fn stoppable<T: Send + 'static>(
    py: Python<'_>,
    stop: Arc<AtomicBool>,
    work: impl FnOnce() -> T + Send + 'static,
) -> PyResult<T> {
    let handle = std::thread::spawn(work);
    let mut interrupted = false;
    while !handle.is_finished() {
        py.detach(|| std::thread::sleep(std::time::Duration::from_millis(50)));
        if let Err(e) = py.check_signals() {
            if interrupted {
                return Err(e);
            }
            interrupted = true;
            stop.store(true, Ordering::SeqCst);
        }
    }
    handle
        .join()
        .map_err(|_| PyRuntimeError::new_err("the training thread panicked"))
}

/// Trains the run into the model directory `out`; returns the report as JSON (`stopped`: true
/// when Ctrl-C ended it early, the model as it stands saved in `out`).
#[pyfunction]
#[pyo3(signature = (run, out, resume = false, progress = false, overwrite = false))]
fn train(
    py: Python<'_>,
    run: &str,
    out: &str,
    resume: bool,
    progress: bool,
    overwrite: bool,
) -> PyResult<String> {
    let s = settings(run)?;
    let stop = Arc::new(AtomicBool::new(false));
    let opts = run_config::TrainOptions {
        resume,
        overwrite,
        progress,
        stop: Some(stop.clone()),
    };
    let out = out.to_string();
    let r = stoppable(py, stop, move || s.train(Path::new(&out), &opts))?
        .map_err(PyRuntimeError::new_err)?;
    Ok(report(&r).to_string())
}

fn report(r: &learn::train::TrainReport) -> serde_json::Value {
    serde_json::json!({
        "steps": r.steps,
        "wall_s": r.wall_s,
        "final_mean_return": r.final_mean_return,
        "model_dir": r.model_dir,
        "stopped": r.stopped,
    })
}

/// The trials of a sweep file as JSON: index, name, model_dir, run.
#[pyfunction]
fn sweep_trials(path: &str) -> PyResult<String> {
    let sweep = Sweep::read(Path::new(path)).map_err(value_error)?;
    Ok(sweep.listing().to_string())
}

/// Trains trial `index` of a sweep (resuming its partial run; a finished one is skipped unless
/// `force`); returns its report as JSON, or None when skipped.
#[pyfunction]
#[pyo3(signature = (path, index, force = false))]
fn sweep_trial(py: Python<'_>, path: &str, index: usize, force: bool) -> PyResult<Option<String>> {
    let sweep = Sweep::read(Path::new(path)).map_err(value_error)?;
    sweep.trial(index).map_err(value_error)?;
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let r = stoppable(py, stop, move || {
        policy::sweep::run_trial(&sweep, index, force, false, Some(&flag))
    })?
    .map_err(PyRuntimeError::new_err)?;
    Ok(r.map(|r| report(&r).to_string()))
}

/// The agents' and profiles' names.
#[pyfunction]
fn names() -> (Vec<String>, Vec<String>) {
    let agents = Agent::ALL
        .into_iter()
        .chain([Agent::Ser])
        .chain(learn::env::SER_ARRAY.map(Agent::SerFixed))
        .map(|a| a.name().to_string())
        .collect();
    let profiles = flight::Profile::ALL
        .iter()
        .map(|p| p.name().to_string())
        .collect();
    (agents, profiles)
}

#[pymodule]
fn _marq(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Env>()?;
    m.add_class::<VecEnv>()?;
    m.add_class::<model::Model>()?;
    m.add_function(wrap_pyfunction!(read_run_file, m)?)?;
    m.add_function(wrap_pyfunction!(merge_run, m)?)?;
    m.add_function(wrap_pyfunction!(resolve, m)?)?;
    m.add_function(wrap_pyfunction!(train, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_trials, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_trial, m)?)?;
    m.add_function(wrap_pyfunction!(names, m)?)?;
    m.add("PROGRESS_FILE", learn::train::PROGRESS_FILE)?;
    m.add("END_NAMES", END_NAMES.to_vec())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("VEHICLE_SCALE", render::VEHICLE_SCALE)?;
    m.add("SUCCESS_RADIUS_M", learn::env::facts::SUCCESS_RADIUS_M)?;
    m.add(
        "ARENA",
        (
            learn::env::bounds::ARENA_RADIUS_M,
            learn::env::bounds::ARENA_CEILING_M,
        ),
    )?;
    Ok(())
}
