//! virl's agents and tools: planners, Rerun recordings, benchmarks; the `virl` command line is
//! this package's binary.
//!
//! - [`record`]: a scene to an `.rrd` recording, entity paths mirroring the kinematic tree.
//! - [`inspect`]: reads a recording back (entities, rows, timelines; truncated files are errors).
//! - [`bench`]: physics throughput of the scenes with the arm moving; planner benchmarks.
//! - [`nn`]: burn building blocks: the CPU device, sequence regressors, the seeded training loop
//!   with checkpoints.
//! - [`infill`]: the keypoint and object in-fill LSTMs, baselines, metrics.
//! - [`mapper`]: the neuro-symbolic mapper: restricted-FK network, IK through it.
//! - [`planning`]: RRT and RRT-Connect in joint space, simplification, time parameterisation.
//! - [`Error`]: what failed and where (the `virl` binary, in `src/bin/virl/`, adds context).

#![warn(missing_docs)]

pub mod bench;
pub mod error;
pub mod infill;
pub mod inspect;
pub mod mapper;
pub mod nn;
pub mod planning;
pub mod plot;
pub mod record;
pub mod rl;

pub use error::{Error, Result};
