//! The `virl` command line. Each command is a clap `Args` struct and a short function over the
//! library crates that returns a [`Report`]; `main` prints it once, as text or (`--json`) as one
//! JSON object on stdout. Errors go to stderr with a non-zero exit code.
//!
//! One module per command family: `robots` (robots, fk), `scene` (scene, check-env), `demos`,
//! `inspect`, `bench`; `args` holds the arguments they share.

mod args;
mod bench;
mod demos;
mod inspect;
mod robots;
mod scene;

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use serde_json::Value;

/// virl: a simulation-first gym where robot arms learn manipulation by watching a human.
#[derive(Parser, Debug)]
#[command(name = "virl", version, about)]
struct Cli {
    /// Print one JSON object on stdout instead of the human summary.
    #[arg(long, global = true)]
    json: bool,
    /// What to do.
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// List the built-in robots, or validate and describe a URDF file.
    Robots(robots::RobotsArgs),
    /// End-effector position of a robot at a joint configuration, in its base frame (m).
    Fk(robots::FkArgs),
    /// Simulate a scene with a scripted pick-and-place, optionally recording it for Rerun.
    Scene(scene::SceneArgs),
    /// Run the environment checker (Gymnasium's env_checker checks, plus bad-action handling).
    CheckEnv(scene::CheckEnvArgs),
    /// Record demonstrations of the simulated human (or validate or import a folder of them).
    Demos(demos::DemosArgs),
    /// Read an .rrd recording back and list its entities and timelines.
    Inspect(inspect::InspectArgs),
    /// Benchmark the scenes, the environments and demonstration recording (or the planners).
    Bench(bench::BenchArgs),
}

/// What a command reports: the JSON object and its human summary. `failure` makes the exit
/// status non-zero after the report is printed (a failed check, say).
pub struct Report {
    json: Value,
    text: String,
    failure: Option<String>,
}

impl Report {
    /// A report from its JSON object and a summary built from it.
    pub fn new(json: Value, text: impl FnOnce(&Value) -> String) -> Report {
        let text = text(&json);
        Report { json, text, failure: None }
    }

    /// Marks the command as failed, with a reason for stderr.
    pub fn failed(mut self, why: String) -> Report {
        self.failure = Some(why);
        self
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Robots(a) => robots::robots(a),
        Command::Fk(a) => robots::fk(a),
        Command::Scene(a) => scene::scene(a),
        Command::CheckEnv(a) => scene::check_env(a),
        Command::Demos(a) => demos::demos(a),
        Command::Inspect(a) => inspect::inspect(a),
        Command::Bench(a) => bench::bench(a),
    };
    match result {
        Ok(report) => {
            if cli.json {
                println!("{}", report.json);
            } else {
                println!("{}", report.text.trim_end());
            }
            match report.failure {
                Some(why) => {
                    eprintln!("error: {why}");
                    ExitCode::FAILURE
                }
                None => ExitCode::SUCCESS,
            }
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
