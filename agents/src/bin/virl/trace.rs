//! `virl trace`: a task stepped from a given state (Pendulum) or seed (onion, pour) with given
//! actions, for step-by-step comparisons with another implementation (Gymnasium's Pendulum-v1,
//! or the Python bindings of the same environments).

use anyhow::{Result, bail};
use clap::{Args, ValueEnum};
use serde_json::{Value, json};
use virl_env::pendulum::{HORIZON, Pendulum};
use virl_env::{Env, TaskConfig, TaskEnv};

use crate::Report;
use crate::args::{Mode, SceneSettings, Task, parse_numbers};

/// Tasks `virl trace` can step.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum TraceTask {
    /// Gymnasium's Pendulum-v1.
    Pendulum,
    /// Onion sorting.
    Onion,
    /// Bottle pouring.
    Pour,
}

/// `virl trace`.
#[derive(Args, Debug)]
pub struct TraceArgs {
    /// The task.
    task: TraceTask,
    /// Pendulum: the start state θ,θ̇ in rad and rad/s (θ = 0 upright).
    #[arg(long, allow_hyphen_values = true)]
    state: Option<String>,
    /// Onion and pour: the episode's seed (`reset(seed)`).
    #[arg(long)]
    seed: Option<u64>,
    /// Onion and pour: hand or arm.
    #[arg(long, value_enum, default_value = "hand")]
    mode: Mode,
    #[command(flatten)]
    settings: SceneSettings,
    /// The actions, comma separated: pendulum, one torque per step (at most 200 steps); onion
    /// and pour, dx,dy,dz per step one after another (at most the horizon, 300 steps).
    #[arg(long, allow_hyphen_values = true)]
    actions: String,
}

/// Runs `virl trace`.
pub fn trace(args: TraceArgs) -> Result<Report> {
    let task = match args.task {
        TraceTask::Pendulum => return trace_pendulum(args),
        TraceTask::Onion => Task::Onion,
        TraceTask::Pour => Task::Pour,
    };
    if args.state.is_some() {
        bail!("--state is for pendulum; an onion or pour episode starts from --seed");
    }
    let Some(seed) = args.seed else { bail!("--seed is required for {task:?} (the episode's reset seed)") };
    let actions = parse_numbers("--actions", &args.actions)?;
    if actions.len() % 3 != 0 {
        bail!("--actions: {} numbers; each step takes three (dx,dy,dz)", actions.len());
    }
    let config = TaskConfig::default();
    if actions.len() / 3 > config.horizon {
        bail!("--actions: {} steps; an episode has at most {}", actions.len() / 3, config.horizon);
    }
    let spec = args.settings.build(task.into())?;
    let mut env = TaskEnv::new(spec, args.mode.into(), config)?;
    let (first, info) = env.reset(Some(seed))?;
    let (mut obs, mut rewards, mut terminated, mut truncated, mut hashes) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (k, a) in actions.chunks(3).enumerate() {
        let s = env.step(a).map_err(|e| anyhow::anyhow!("--actions: step {}: {e}", k + 1))?;
        obs.push(s.obs);
        rewards.push(s.reward);
        terminated.push(s.terminated);
        truncated.push(s.truncated);
        hashes.push(s.info.state_hash.to_string());
    }
    let value = json!({
        "task": env.name(), "seed": seed, "reset_obs": first, "reset_state_hash": info.state_hash.to_string(),
        "obs": obs, "rewards": rewards, "terminated": terminated, "truncated": truncated, "state_hashes": hashes,
    });
    Ok(Report::new(value, |v: &Value| {
        format!(
            "{}, seed {}: {} steps, last state hash {}",
            v["task"].as_str().unwrap_or(""),
            v["seed"],
            v["rewards"].as_array().map_or(0, Vec::len),
            v["state_hashes"].as_array().and_then(|h| h.last()).and_then(Value::as_str).unwrap_or("(none)")
        )
    }))
}

/// `virl trace pendulum`.
fn trace_pendulum(args: TraceArgs) -> Result<Report> {
    if args.seed.is_some() || !args.settings.sets.is_empty() || args.settings.spec.is_some() {
        bail!("pendulum starts from --state θ,θ̇ and has no seed or scene settings");
    }
    let Some(state) = &args.state else { bail!("--state θ,θ̇ is required for pendulum") };
    let state = parse_numbers("--state", state)?;
    if state.len() != 2 {
        bail!("--state: {} values; the pendulum's state is θ,θ̇", state.len());
    }
    let actions = parse_numbers("--actions", &args.actions)?;
    if actions.len() > HORIZON {
        bail!("--actions: {} steps; an episode has at most {HORIZON}", actions.len());
    }
    let mut env = Pendulum::new();
    let first = env.reset_to(state[0], state[1])?;
    let (mut obs, mut rewards, mut truncated) = (Vec::new(), Vec::new(), Vec::new());
    for a in &actions {
        let s = env.step(&[*a])?;
        obs.push(s.obs);
        rewards.push(s.reward);
        truncated.push(s.truncated);
    }
    let value = json!({"task": "pendulum", "reset_obs": first, "obs": obs, "rewards": rewards, "truncated": truncated});
    Ok(Report::new(value, |v: &Value| {
        let r: f64 = v["rewards"].as_array().into_iter().flatten().filter_map(Value::as_f64).sum();
        format!(
            "{} steps, return {r:.4}, last observation {}",
            v["rewards"].as_array().map_or(0, Vec::len),
            v["obs"].as_array().and_then(|o| o.last()).unwrap_or(&Value::Null)
        )
    }))
}
