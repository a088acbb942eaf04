//! marq's learning and experiments: the training environment, PPO, the paper's agents, evaluation,
//! Hamilton–Jacobi reachability, and the report.

pub mod env;
pub mod experiments;
pub mod figures;
pub mod output;
pub mod paper;
pub mod report;
pub mod sim_plant;
pub mod throughput;
