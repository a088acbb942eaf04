//! marq's learning and experiments: the training environment, PPO, the paper's agents, evaluation,
//! Hamilton–Jacobi reachability, and the report.

pub mod adam;
pub mod agents;
pub mod batch_env;
pub mod batch_plant;
pub mod bench;
pub mod dynamics;
pub mod effect;
pub mod env;
pub mod experiments;
pub mod figures;
pub mod flight_task;
pub mod init;
pub mod learner;
pub mod lstm_agent;
pub mod mlp_agent;
pub mod output;
pub mod paper;
pub mod pareto;
pub mod ppo;
pub mod ppo_loss;
pub mod reachability;
pub mod recurrent_ppo;
pub mod report;
pub mod reproduce;
pub mod rollout_buffer;
pub mod run_config;
pub mod sim_plant;
pub mod sweep;
#[cfg(test)]
mod test_envs;
pub mod throughput;
pub mod train;
pub mod train_cost;
pub mod vec_env;
