//! The virl gym: Gymnasium-style environments over the scenes.
//!
//! - [`Env`]: `reset(seed) -> (obs, info)` and `step(action) -> Step { obs, reward, terminated,
//!   truncated, info }`, with box [`spaces`]. Seeding: `reset(Some(s))` seeds the episode stream;
//!   `reset(None)` continues it. `terminated` (the MDP ended) and `truncated` (the horizon) are
//!   separate; stepping after either needs a reset. Bad actions (NaN, ±∞, wrong length) are
//!   errors that leave the state untouched.
//! - [`task::TaskEnv`]: onion sorting and bottle pouring with the paper's MDP, in hand mode (a free
//!   kinematic hand) or arm mode (the cobot, through an [`controller::ArmController`]); its
//!   [`Observation`] owns the vector's layout, [`Label`] the object labels, [`TaskRules`] every
//!   rule's number, and [`reward`] the ground-truth reward, success and termination as pure
//!   functions.
//! - [`expert::HumanExpert`]: the simulated human demonstrator (minimum-jerk reaches, two
//!   subjects), doing the tasks the paper's way in hand mode.
//! - [`perception`]: pinhole camera, projection, ray-cast depth, detector noise, deprojection,
//!   and the object-of-interest rules.
//! - [`human`]: the demonstrator's body (the human-arm model, its IK with a posture preference,
//!   keypoints).
//! - [`demos`]: demonstration files (what the camera saw of the expert, with ground truth),
//!   validation, and import of real keypoint recordings.
//! - [`scripted::PickPlace`]: a scripted pick-and-place for the arm (the `virl scene` demo).
//! - [`check::check_env`]: the checks of Gymnasium's `env_checker`, plus bad-action handling.
//!
//! Limitations: the environments' observation is the ground-truth state; perception produces the
//! paper's perceived state in the demonstration files, for the learners.

#![warn(missing_docs)]

pub mod check;
pub mod controller;
pub mod demos;
pub mod expert;
pub mod fsio;
pub mod human;
pub mod label;
pub mod observation;
pub mod pendulum;
pub mod perception;
pub mod reward;
pub mod rules;
pub mod scripted;
pub mod spaces;
pub mod task;
pub mod vector;

use std::collections::BTreeMap;

use serde::Serialize;

pub use check::{CheckReport, CheckResult, check_env};
pub use controller::{ArmController, DlsIkController, TcpTarget, tcp_ik, tcp_ik_with_fallback};
pub use label::{Label, LabelCode};
pub use observation::Observation;
pub use rules::TaskRules;
pub use spaces::BoxSpace;
pub use task::{CONTROL_PERIOD, DEFAULT_HORIZON, Routine, TaskConfig, TaskEnv};

/// Errors of an environment call.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// `step` before the first `reset`.
    #[error("step called before reset")]
    ResetNeeded,
    /// `step` after the episode ended (terminated or truncated).
    #[error("the episode has ended (terminated or truncated): call reset")]
    EpisodeEnded,
    /// An action of the wrong length.
    #[error("action has {got} components, the action space has {expected}")]
    ShapeMismatch {
        /// Expected length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// A NaN or infinite action component.
    #[error("action component {index} is {value}: actions must be finite")]
    InvalidAction {
        /// Component index.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// Bad settings.
    #[error("bad environment settings: {0}")]
    BadConfig(String),
    /// A scene error.
    #[error(transparent)]
    Scene(#[from] virl_scenes::Error),
    /// A robot error.
    #[error(transparent)]
    Robot(#[from] virl_robots::Error),
}

/// What `reset` reports.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ResetInfo {
    /// The seed the episode's scene was built with.
    pub episode_seed: u64,
    /// Hash of the initial physical state.
    pub state_hash: u64,
}

/// What `step` reports besides observation and reward.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepInfo {
    /// Ground-truth task success (evaluation only).
    pub success: bool,
    /// Objects dealt with (placed, right or wrong).
    pub dealt_with: usize,
    /// Objects in the scene.
    pub objects: usize,
    /// Whether the action was clipped into the action space.
    pub action_clipped: bool,
    /// The routine in progress.
    pub routine: Routine,
    /// Rule events this step (grasp, release, inspect, tilt).
    pub events: Vec<String>,
    /// Set when the episode ended by failure (`physics_diverged`).
    pub failure: Option<String>,
    /// Simulated time, s.
    pub sim_time: f64,
    /// Hash of the physical state.
    pub state_hash: u64,
    /// Name of the object of interest.
    pub object_of_interest: Option<String>,
    /// Region of every object.
    pub regions: BTreeMap<String, String>,
}

/// The result of a step.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Step {
    /// Observation after the step.
    pub obs: Vec<f64>,
    /// Ground-truth task reward of the step (evaluation only; IRL never sees it).
    pub reward: f64,
    /// The MDP reached a terminal state.
    pub terminated: bool,
    /// The episode was cut (horizon).
    pub truncated: bool,
    /// Extra information.
    pub info: StepInfo,
}

/// A Gymnasium-style environment.
pub trait Env {
    /// The observation space.
    fn observation_space(&self) -> &BoxSpace;
    /// The action space.
    fn action_space(&self) -> &BoxSpace;
    /// Starts an episode. `Some(seed)` seeds the episode stream; `None` continues it.
    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f64>, ResetInfo), EnvError>;
    /// Advances one control step.
    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError>;
    /// Hash of the full physical state (for determinism checks), once reset.
    fn state_hash(&self) -> Option<u64>;
    /// A name, e.g. `onion-hand`.
    fn name(&self) -> String;
    /// The fixed horizon in steps, if the episodes have one.
    fn horizon(&self) -> Option<usize>;
}

/// A boxed environment is one (so `Box<dyn Env>` serves where an `E: Env` is asked for).
impl<E: Env + ?Sized> Env for Box<E> {
    fn observation_space(&self) -> &BoxSpace {
        (**self).observation_space()
    }
    fn action_space(&self) -> &BoxSpace {
        (**self).action_space()
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f64>, ResetInfo), EnvError> {
        (**self).reset(seed)
    }
    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        (**self).step(action)
    }
    fn state_hash(&self) -> Option<u64> {
        (**self).state_hash()
    }
    fn name(&self) -> String {
        (**self).name()
    }
    fn horizon(&self) -> Option<usize> {
        (**self).horizon()
    }
}
