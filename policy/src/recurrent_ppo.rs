//! Recurrent PPO (placeholder until the LSTM agent lands).

use crate::env::Env;
use crate::learner::{IterStats, Learner, LearnerState};
use autopilot::net::{ModelCard, Tensors};

#[derive(Clone, Debug, Default)]
pub struct RecurrentConfig {}

enum Never {}

pub struct RecurrentPpo<E> {
    never: Never,
    _e: std::marker::PhantomData<E>,
}

impl<E: Env> RecurrentPpo<E> {
    pub fn new(_cfg: RecurrentConfig, _envs: Vec<E>) -> Result<Self, String> {
        Err("recurrent PPO is not implemented yet".into())
    }
}

impl<E: Env> Learner for RecurrentPpo<E> {
    fn iterate(&mut self) -> IterStats {
        match self.never {}
    }
    fn timesteps(&self) -> u64 {
        match self.never {}
    }
    fn model(&self) -> (ModelCard, Tensors) {
        match self.never {}
    }
    fn save_state(&self) -> (Tensors, LearnerState) {
        match self.never {}
    }
    fn load_state(&mut self, _: &Tensors, _: &LearnerState) -> Result<(), String> {
        match self.never {}
    }
}
