//! virl's agents and tools: the `virl` command line, Rerun recordings, benchmarks.
//!
//! - [`record`]: a scene to an `.rrd` recording, entity paths mirroring the kinematic tree.
//! - [`inspect`]: reads a recording back (entities, rows, timelines; truncated files are errors).
//! - [`bench`]: physics throughput of the scenes with the arm moving; planner benchmarks.
//! - [`planning`]: RRT and RRT-Connect in joint space, simplification, time parameterisation.
//! - [`commands`]: the subcommands of `virl`, each a short function over the library crates.

#![warn(missing_docs)]

pub mod bench;
pub mod commands;
pub mod inspect;
pub mod planning;
pub mod record;
