//! Reinforcement-learning building blocks shared by the generators (PPO, TRPO) and the IRL
//! methods: advantage estimation and the action-agreement metrics.

pub mod actor;
pub mod airl;
pub mod bc;
pub mod birl;
pub mod denoise;
pub mod gae;
pub mod inverse;
pub mod lba;
pub mod policy;
pub mod ppo;
pub mod replay;
pub mod rollout;
pub mod task_airl;
pub mod trpo;

/// A saved policy of any learner, with what evaluating it needs.
pub struct LoadedPolicy {
    /// The policy.
    pub policy: Box<dyn bc::StatePolicy + Send + Sync>,
    /// Its task.
    pub task: String,
    /// The learner (`bc`, `airl`, `birl`).
    pub algo: String,
    /// The baselines' training statistics.
    pub baselines: bc::Baselines,
    /// The hand-to-grasp-point calibration of the perceived end effector, m.
    pub ee_offset: [f64; 3],
    /// How perceived positions are smoothed before it sees them.
    pub smoothing: bc::Smoothing,
}

/// Loads the policy in `dir`: MAP-BIRL's (`birl.json`) or a cloned or AIRL network
/// (`bc.json`, `policy.bpk`); a missing or corrupt file is an error naming it.
pub fn load_policy(dir: &std::path::Path, device: &burn::prelude::Device) -> crate::Result<LoadedPolicy> {
    if dir.join("birl.json").exists() {
        let (p, f) = birl::load(dir)?;
        return Ok(LoadedPolicy {
            policy: Box::new(p),
            task: f.task,
            algo: "birl".into(),
            baselines: f.baselines,
            ee_offset: f.ee_offset,
            smoothing: bc::Smoothing::NONE,
        });
    }
    let (p, f) = bc::load(dir, device)?;
    Ok(LoadedPolicy {
        policy: Box::new(p),
        task: f.task,
        algo: f.algo,
        baselines: f.baselines,
        ee_offset: f.ee_offset,
        smoothing: f.config.smoothing(),
    })
}
