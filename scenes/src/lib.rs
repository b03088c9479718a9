//! Rapier worlds for virl's two tasks, with the cobot as a multibody driven by joint motors.
//!
//! - [`SceneSpec`]: validated TOML scene parameters with `key=value` overrides.
//! - [`Scene`]: the onion-sorting line (Sawyer, conveyor, onions, bin, good zone) or the pouring
//!   table (LBR iisy, red and blue bottles with liquid particles, a blue and a black container, a
//!   bin). Stepping, a grasp assist, ground-truth queries (object poses, regions, particles per
//!   container), snapshot/restore and a state hash.
//! - [`Arm`]: the robot inserted with `rapier3d-urdf`, its joints commanded as position targets.
//! - [`collision::ArmCollisionChecker`]: arm configurations against the scene's fixtures and
//!   the arm's own links, through Rapier's query pipeline (for the planners).
//!
//! Limitations: grasping is an attach assist (see [`Scene::grasp`]); liquid is a set of small
//! balls; the arm's links do not collide with each other in the physics.

#![warn(missing_docs)]

pub mod arm;
pub mod collision;
mod convert;
pub mod scene;
pub mod spec;
pub mod world;

pub use arm::Arm;
pub use arm::home_joints;
pub use scene::{Scene, Snapshot, robot_root_pose, scene_robot};
pub use spec::{
    ArmParams, CameraParams, ConveyorParams, OnionParams, OpenBox, Param, PhysicsParams, PourParams, SceneKind,
    SceneSpec, SpecError,
};
pub use world::{BottleColor, EffectorMode, Fixture, FixtureShape, Object, ObjectKind, Particle, Region, RegionBox};

/// Errors of the scenes crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A bad scene spec.
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// A robot error (bad joint values, ...).
    #[error(transparent)]
    Robot(#[from] virl_robots::Error),
    /// The arm could not be built.
    #[error("cannot build the arm '{robot}': {problem}")]
    ArmBuild {
        /// Robot name.
        robot: String,
        /// What went wrong.
        problem: String,
    },
    /// The physics produced a non-finite state.
    #[error("the physics diverged at t = {time:.3} s: bodies {bodies:?} became non-finite and were disabled")]
    Diverged {
        /// Simulated time, s.
        time: f64,
        /// The quarantined bodies.
        bodies: Vec<String>,
    },
    /// A call that needs the other effector mode.
    #[error("this needs {wanted:?} mode, but the scene is in {mode:?} mode")]
    WrongMode {
        /// The mode the call needs.
        wanted: EffectorMode,
        /// The scene's mode.
        mode: EffectorMode,
    },
    /// Spec values that are each in range but do not fit together.
    #[error("scene layout: {0}")]
    Layout(String),
    /// A non-finite input.
    #[error("{what} is not finite")]
    NonFinite {
        /// What was not finite.
        what: &'static str,
    },
}

/// Result with the crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
