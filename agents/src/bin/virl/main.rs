//! The `virl` command line. Each command is a clap `Args` struct and a short function over the
//! library crates that returns a [`Report`]; `main` prints it once, as text or (`--json`) as one
//! JSON object on stdout. Errors go to stderr with a non-zero exit code.
//!
//! One module per command family: `robots` (robots, fk), `mapper` (fk-data, train fk, bench ik),
//! `scene` (scene, check-env), `demos`, `inspect`, `bench`; `args` holds the arguments they share.

mod args;
mod bench;
mod demos;
mod infill;
mod inspect;
mod mapper;
mod pipeline;
mod robots;
mod scene;
mod trace;
mod train;

use std::io::Write;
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
    /// Sample the forward kinematics of a robot's four mapped joints (data for `virl train fk`).
    FkData(mapper::FkDataArgs),
    /// Run a task in arm mode through the mapper, RRT, RRT-Connect or the DLS IK (the expert or a cloned policy acting), with the paper's per-object metrics.
    Rollout(mapper::RolloutArgs),
    /// Simulate a scene with a scripted pick-and-place, optionally recording it for Rerun.
    Scene(scene::SceneArgs),
    /// Run the environment checker (Gymnasium's env_checker checks, plus bad-action handling).
    CheckEnv(scene::CheckEnvArgs),
    /// Record demonstrations of the simulated human (or validate or import a folder of them).
    Demos(demos::DemosArgs),
    /// Perception in-fill: train the keypoint and object LSTMs and score them.
    Infill(infill::InfillArgs),
    /// Read an .rrd recording back and list its entities and timelines.
    Inspect(inspect::InspectArgs),
    /// Benchmark the scenes, the environments and demonstration recording (or the planners).
    Bench(bench::BenchArgs),
    /// Step a task from a given state with given actions (pendulum: Gymnasium's Pendulum-v1).
    Trace(trace::TraceArgs),
    /// Learn: PPO, TRPO and AIRL on Pendulum-v1, behaviour cloning from demonstrations, the mapper's FK network.
    Train(train::TrainArgs),
    /// LBA of a learned policy on held-out demonstrations.
    Eval(train::EvalArgs),
    /// The whole method: demonstrations, in-fill, imitation, the mapper, arm rollouts, a report.
    Pipeline(pipeline::PipelineArgs),
}

/// Runs one command.
fn dispatch(command: Command) -> anyhow::Result<Report> {
    match command {
        Command::Robots(a) => robots::robots(a),
        Command::Fk(a) => robots::fk(a),
        Command::FkData(a) => mapper::fk_data(a),
        Command::Rollout(a) => mapper::rollout_cmd(a),
        Command::Scene(a) => scene::scene(a),
        Command::CheckEnv(a) => scene::check_env(a),
        Command::Demos(a) => demos::demos(a),
        Command::Infill(a) => infill::infill(a),
        Command::Inspect(a) => inspect::inspect(a),
        Command::Bench(a) => bench::bench(a),
        Command::Trace(a) => trace::trace(a),
        Command::Train(a) => train::train(a),
        Command::Eval(a) => train::eval(a),
        Command::Pipeline(a) => pipeline::pipeline(a),
    }
}

/// Runs a command line (without the program name) as `virl` would, and returns its JSON report;
/// a failed command (a failed check too) is an error.
pub fn run_line(args: &[String]) -> anyhow::Result<Value> {
    let cli = Cli::try_parse_from(std::iter::once("virl".to_string()).chain(args.iter().cloned()))
        .map_err(|e| anyhow::anyhow!("{}", e.to_string().trim_end()))?;
    let report = dispatch(cli.command)?;
    if let Some(why) = report.failure {
        anyhow::bail!("{why}");
    }
    Ok(report.json)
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

/// Writes a warning to stderr (ignoring a closed stderr).
pub fn warn(text: &str) {
    let _ = writeln!(std::io::stderr(), "warning: {text}");
}

/// SIGINT and SIGTERM ask long loops to stop, so they clean up (staging folders, temporary
/// recordings) and exit with an error; a second signal ends the process at once.
fn install_stop_handlers() {
    extern "C" fn on_signal(sig: libc::c_int) {
        virl_env::fsio::request_stop();
        // SAFETY: resetting a signal's disposition is async-signal-safe.
        unsafe {
            libc::signal(sig, libc::SIG_DFL);
        }
    }
    // SAFETY: the handler only stores an atomic and resets its own disposition.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
}

/// Exit status of a command whose reader closed the pipe: as if killed by SIGPIPE (128 + 13).
const BROKEN_PIPE: u8 = 141;

fn main() -> ExitCode {
    install_stop_handlers();
    virl_agents::nn::keep_freed_memory();
    let cli = Cli::parse();
    let result = dispatch(cli.command);
    match result {
        Ok(report) => {
            let text = if cli.json { report.json.to_string() } else { report.text.trim_end().to_string() };
            let mut out = std::io::stdout().lock();
            if let Err(e) = writeln!(out, "{text}").and_then(|_| out.flush()) {
                if e.kind() == std::io::ErrorKind::BrokenPipe {
                    return ExitCode::from(BROKEN_PIPE);
                }
                let _ = writeln!(std::io::stderr(), "error: cannot write the output: {e}");
                return ExitCode::FAILURE;
            }
            match report.failure {
                Some(why) => {
                    let _ = writeln!(std::io::stderr(), "error: {why}");
                    ExitCode::FAILURE
                }
                None => ExitCode::SUCCESS,
            }
        }
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
