//! The `marq` Python package's native module, `marq._marq`: thin bindings over marq's public
//! APIs. [`Env`] is one `learn::env::QuadEnv` (the training env: the autopilot's one RL step,
//! `flight::rl_step::Stepper`) built from a run file's settings (`policy::run_config`), and
//! [`VecEnv`] N of them stepped in parallel on every core with Gymnasium's autoreset rules; the
//! functions train a run (`Settings::train`) and read and run sweeps (`policy::sweep`). The GIL is
//! released while Rust works. The Gymnasium classes around these are `marq/env.py`.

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
struct Env {
    env: QuadEnv,
    sample: bool,
    phase: Phase,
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
        })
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
        PyArray1::from_vec(py, obs)
    }

    /// One RL step: (obs, reward, terminated, truncated, [R_nav, R_err]).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f32>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, f32, bool, bool, (f32, f32))> {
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
        let s = py.detach(|| self.env.step(&a));
        if s.terminated || s.truncated {
            self.phase = Phase::Ended;
        }
        Ok((
            PyArray1::from_vec(py, s.obs),
            s.reward,
            s.terminated,
            s.truncated,
            (s.objectives[0], s.objectives[1]),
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
}

type VecStep<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f32>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray2<f32>>,
    Option<Bound<'py, PyArray2<f32>>>,
);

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

    /// Reset every env; `seeds[i]` re-seeds env i (as `Env.reset(seed)` does).
    #[pyo3(signature = (seeds = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Option<Vec<u64>>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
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
        Ok(rows(py, obs, n, d))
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
                        return Lane {
                            obs: env.reset(),
                            reward: 0.0,
                            terminated: false,
                            truncated: false,
                            objectives: [0.0; 2],
                            final_obs: None,
                        };
                    }
                    let s = env.step(a);
                    let done = s.terminated || s.truncated;
                    let (obs, final_obs) = if done && same_step {
                        (env.reset(), Some(s.obs))
                    } else {
                        *ended = done;
                        (s.obs, None)
                    };
                    Lane {
                        obs,
                        reward: s.reward,
                        terminated: s.terminated,
                        truncated: s.truncated,
                        objectives: s.objectives,
                        final_obs,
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
        Ok((
            rows(py, obs, n, d),
            PyArray1::from_vec(py, lanes.iter().map(|l| l.reward).collect()),
            PyArray1::from_vec(py, lanes.iter().map(|l| l.terminated).collect()),
            PyArray1::from_vec(py, lanes.iter().map(|l| l.truncated).collect()),
            rows(py, objectives, n, 2),
            any_final.then(|| rows(py, finals, n, d)),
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

/// Trains the run into the model directory `out`; returns the report as JSON.
#[pyfunction]
#[pyo3(signature = (run, out, resume = false, progress = false))]
fn train(py: Python<'_>, run: &str, out: &str, resume: bool, progress: bool) -> PyResult<String> {
    let s = settings(run)?;
    let r = py
        .detach(|| s.train(Path::new(out), resume, progress))
        .map_err(PyRuntimeError::new_err)?;
    Ok(report(&r).to_string())
}

fn report(r: &learn::train::TrainReport) -> serde_json::Value {
    serde_json::json!({
        "steps": r.steps,
        "wall_s": r.wall_s,
        "final_mean_return": r.final_mean_return,
        "model_dir": r.model_dir,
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
    let r = py
        .detach(|| policy::sweep::run_trial(&sweep, index, force, false))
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
    m.add_function(wrap_pyfunction!(read_run_file, m)?)?;
    m.add_function(wrap_pyfunction!(merge_run, m)?)?;
    m.add_function(wrap_pyfunction!(resolve, m)?)?;
    m.add_function(wrap_pyfunction!(train, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_trials, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_trial, m)?)?;
    m.add_function(wrap_pyfunction!(names, m)?)?;
    m.add("PROGRESS_FILE", learn::train::PROGRESS_FILE)?;
    Ok(())
}
