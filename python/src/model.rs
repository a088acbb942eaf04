//! A trained marq model for Python: the model directory's actor (`flight::net::Policy`, what the
//! autopilot flies), its card, and the exploration noise it trained with (`log_std`), so
//! `marq.load(dir).predict(obs)` gives the autopilot's action and `deterministic=False` a draw
//! from the training policy. One recurrent state per row of a batch (the LSTM agent).

use flight::net::{self, Policy, Tensors};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use std::path::{Path, PathBuf};

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

#[pyclass(module = "marq._marq")]
pub struct Model {
    dir: PathBuf,
    /// One actor per row of the last batch (their recurrent states differ).
    actors: Vec<Policy>,
    log_std: Vec<f32>,
}

impl Model {
    fn actor(&self) -> PyResult<Policy> {
        Policy::load(&self.dir).map_err(value_error)
    }
}

#[pymethods]
impl Model {
    /// Loads the model directory `dir` (card.json, model.safetensors).
    #[new]
    fn new(dir: &str) -> PyResult<Self> {
        let path = Path::new(dir);
        let policy = Policy::load(path).map_err(|e| {
            value_error(format!(
                "{dir} is not a marq model directory ({e}); a model directory is what `policy train` or marq.train writes, e.g. models/dist-err"
            ))
        })?;
        let tensors = Tensors::load(&path.join(net::WEIGHTS_FILE)).map_err(value_error)?;
        let log_std = tensors
            .get(net::LOG_STD)
            .map(|(_, v)| v.to_vec())
            .unwrap_or_else(|| vec![f32::NEG_INFINITY; policy.card().act_dim]);
        Ok(Model {
            dir: path.to_path_buf(),
            actors: vec![policy],
            log_std,
        })
    }

    /// The model card as JSON.
    #[getter]
    fn card(&self) -> String {
        self.actors[0].card().to_json()
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        self.actors[0].card().obs_dim
    }

    #[getter]
    fn act_dim(&self) -> usize {
        self.actors[0].card().act_dim
    }

    #[getter]
    fn recurrent(&self) -> bool {
        self.actors[0].card().arch == net::Arch::Lstm
    }

    /// The exploration noise's standard deviation per action entry.
    #[getter]
    fn action_std(&self) -> Vec<f32> {
        self.log_std.iter().map(|l| l.exp()).collect()
    }

    /// Zeroes the recurrent state of the rows where `starts` is true (all rows when None).
    #[pyo3(signature = (rows, starts = None))]
    fn reset(&mut self, rows: usize, starts: Option<Vec<bool>>) -> PyResult<()> {
        while self.actors.len() < rows {
            let a = self.actor()?;
            self.actors.push(a);
        }
        self.actors.truncate(rows.max(1));
        for (i, a) in self.actors.iter_mut().enumerate() {
            if starts
                .as_ref()
                .is_none_or(|s| s.get(i).copied().unwrap_or(true))
            {
                a.reset();
            }
        }
        Ok(())
    }

    /// The deterministic actions (the network's mean, clipped to [-1, 1]) for a batch of
    /// observations (n × obs_dim), one recurrent state per row.
    fn act<'py>(
        &mut self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (n, d) = (obs.shape()[0], obs.shape()[1]);
        let want = self.obs_dim();
        if d != want {
            return Err(value_error(format!(
                "this model ({}) observes {want} entries, not {d}: evaluate it on its own env (marq.evaluate picks it from the card)",
                self.actors[0].card().agent
            )));
        }
        if self.actors.len() != n {
            self.reset(n, None)?;
        }
        let flat = obs.as_slice().map_err(value_error)?;
        let act_dim = self.act_dim();
        let mut out = Vec::with_capacity(n * act_dim);
        for (row, a) in flat.chunks(d).zip(self.actors.iter_mut()) {
            out.extend(a.try_act(row).map_err(value_error)?);
        }
        Ok(Array2::from_shape_vec((n, act_dim), out)
            .expect("n rows of act_dim")
            .into_pyarray(py))
    }
}
