//! The paper's experiments: the random walk, the evaluation grid and its metrics, error statistics.

pub mod arrival;
pub mod eval;
pub mod film;
pub mod inner_loop;
pub mod metrics;
pub mod random_walk;
pub mod stats;
