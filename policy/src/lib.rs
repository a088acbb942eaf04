//! marq's learning and experiments: the training environment, PPO, the paper's agents, evaluation,
//! Hamilton–Jacobi reachability, and the report.

pub mod env;
pub mod reach;
