//! The neuro-symbolic mapper: the human's arm angles, mapped joint by joint onto the robot
//! (the symbolic map of `robots/maps/`), then corrected by IK through a learned forward
//! kinematics of the four mapped joints, so that the tool reaches the policy's target while the
//! arm keeps the human's posture.
//!
//! - [`fk`]: the restricted-FK data and network (4 → 256 → 64 → 3).
//! - [`human`]: the human arm angles from keypoints; the human-joint IK network.
//! - [`ik`]: the paper's gradient IK through the network, a fast Levenberg–Marquardt variant,
//!   and the true-FK check and refinement.
//! - [`metrics`]: SPARC, LDLJ and DTW.
//! - [`rollout`]: arm rollouts through the mapper or the DLS IK, with the per-object metrics.
//! - [`bench`]: both IKs on the same reachable targets.
//! - [`controller`]: the mapper as an arm controller of the task environments.
//! - [`dense`]: the trained network in plain f64 (forward, input gradient, Jacobian).

pub mod bench;
pub mod controller;
pub mod dense;
pub mod fk;
pub mod human;
pub mod ik;
pub mod metrics;
pub mod rollout;
