//! Reinforcement-learning building blocks shared by the generators (PPO, TRPO) and the IRL
//! methods: advantage estimation and the action-agreement metrics.

pub mod actor;
pub mod airl;
pub mod bc;
pub mod gae;
pub mod lba;
pub mod policy;
pub mod ppo;
pub mod rollout;
pub mod task_airl;
pub mod trpo;
