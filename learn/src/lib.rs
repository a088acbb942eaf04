//! Learning for marq: the training environment (`env::QuadEnv`, the flight core's one RL step on
//! the sim in-process, and `batch_env`, the same step for N envs through the batched core), the
//! flight task, PPO with an MLP (`ppo`) and with an LSTM (`recurrent_ppo`) over the vectorised env
//! (`vec_env`), the rollout buffer with GAE, the losses, Adam, and the trainer (`train`) that writes
//! model directories the autopilot flies. No experiment of the paper lives here (`policy` has
//! them).

pub mod adam;
pub mod batch_env;
pub mod batch_plant;
pub mod curve;
pub mod env;
pub mod flight_task;
pub mod init;
pub mod learner;
pub mod lstm_agent;
pub mod mlp_agent;
pub mod ppo;
pub mod ppo_loss;
pub mod recurrent_ppo;
pub mod rollout_buffer;
pub mod seeding;
pub mod sim_plant;
#[cfg(test)]
mod test_envs;
pub mod train;
pub mod vec_env;
