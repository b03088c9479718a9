//! Robot models for virl: URDF files, a strict loader, and f64 kinematics.
//!
//! - [`Robot`]: a validated URDF tree. A `Robot` that exists has unique names, one root, no
//!   loops, finite numbers, ordered limits and valid inertias; every error names the file, the
//!   element and the problem.
//! - [`Robot::builtin`]: the three shipped models, `sawyer` (Rethink Sawyer, 7 DoF), `lbr_iisy`
//!   (KUKA LBR iisy 3 R760, 6 DoF) and `human_arm` (a human right arm on a torso, 7 DoF; the height
//!   is a parameter, see [`human::human_arm_urdf`]).
//! - Forward kinematics of every link frame ([`Robot::link_poses`]), the end effector
//!   ([`Robot::ee_pose`]), the geometric Jacobian ([`Robot::jacobian`]) and joint-limit checks.
//!
//! Limitations: only revolute, continuous, prismatic and fixed joints (floating and planar joints
//! are rejected); `mimic`, `dynamics` and `safety_controller` are ignored; mesh files are checked
//! for existence but not loaded.

#![warn(missing_docs)]

mod builtin;
mod error;
pub mod files;
pub mod human;
pub mod ik;
mod kinematics;
pub mod model;
pub mod planning_limits;
mod robot;
pub mod symbolic;
mod to_urdf;
pub mod urdf;

pub use builtin::Builtin;
pub use error::{Error, Result};
pub use ik::{IkOptions, IkSolution, IkTarget, Orientation};
pub use model::{Geometry, Inertial, Joint, JointKind, Limits, Link, Shape};
pub use robot::Robot;
