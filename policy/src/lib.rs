//! marq's learning and experiments: the training environment, PPO, the paper's agents, evaluation,
//! Hamilton–Jacobi reachability, and the report.

pub mod agents;
pub mod bench;
pub mod dynamics;
pub mod effect;
pub mod experiments;
pub mod figures;
pub mod interrupt;
pub mod output;
pub mod paper;
pub mod pareto;
pub mod reachability;
pub mod report;
pub mod reproduce;
pub mod run_config;
pub mod sweep;
pub mod throughput;
pub mod train_cost;
