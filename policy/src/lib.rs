//! marq's learning and experiments: the training environment, PPO, the paper's agents, evaluation,
//! Hamilton–Jacobi reachability, and the report.

pub mod adam;
pub mod bench;
pub mod env;
pub mod init;
pub mod learner;
pub mod ppo;
pub mod recurrent_ppo;
#[cfg(test)]
mod test_envs;
pub mod train;
