//! `virl bench`: the scenes, environments and demonstration recording, or the planners.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::{Args, Subcommand};
use serde_json::{Value, json};
use virl_agents::bench::{bench_scene, load_average};
use virl_scenes::{EffectorMode, SceneKind, SceneSpec};

use crate::Report;
use crate::args::progress_bar;

/// `virl bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// What else to benchmark.
    #[command(subcommand)]
    what: Option<BenchWhat>,
    /// Simulated seconds per scene.
    #[arg(long, default_value_t = 60.0, allow_hyphen_values = true)]
    sim_seconds: f64,
}

/// Benchmarks other than the scenes.
#[derive(Subcommand, Debug)]
enum BenchWhat {
    /// Training throughput of the in-fill LSTMs and the FK MLP, at the PyTorch anchors' shapes.
    Learn {
        /// Timed optimiser steps per run.
        #[arg(long, default_value_t = 300, allow_hyphen_values = true)]
        steps: usize,
        /// Runs per network (median reported).
        #[arg(long, default_value_t = 3, allow_hyphen_values = true)]
        runs: usize,
        /// CPU threads (the anchors report 1 and 2).
        #[arg(long, default_value_t = 1, allow_hyphen_values = true)]
        threads: usize,
    },
    /// The mapper's IK through the FK network: the paper's gradient IK and the fast variant, on
    /// reachable targets of the Sawyer and the iisy.
    Ik(crate::mapper::BenchIkArgs),
    /// RRT-Connect and RRT on the queries of a chain-of-spheres problem file.
    Planners {
        /// The problem file (the format of the OMPL anchor's ompl_problem.json).
        #[arg(long)]
        problem: PathBuf,
        /// Number of queries to run (the first N of the file).
        #[arg(long, allow_hyphen_values = true)]
        queries: Option<usize>,
        /// Time limit per query, s.
        #[arg(long, default_value_t = 10.0, allow_hyphen_values = true)]
        time_limit: f64,
        /// Validity-checking resolution, fraction of the joint space's extent.
        #[arg(long, default_value_t = 0.01, allow_hyphen_values = true)]
        resolution: f64,
        /// Planner seed.
        #[arg(long, default_value_t = 1, allow_hyphen_values = true)]
        seed: u64,
    },
}

/// Runs the benchmark asked for.
pub fn bench(args: BenchArgs) -> Result<Report> {
    match args.what {
        None => bench_scenes(args.sim_seconds),
        Some(BenchWhat::Learn { steps, runs, threads }) => {
            let threads = virl_agents::nn::set_threads(threads)?;
            let cfg = virl_agents::bench::LearnBenchConfig { steps, runs, ..Default::default() };
            let pb = progress_bar(6 * runs as u64, "bench learn");
            let load_before = load_average();
            let nets = virl_agents::bench::bench_learn(&cfg, &pb)?;
            pb.finish_and_clear();
            let mut value = serde_json::to_value(&nets)?;
            value["threads"] = json!(threads);
            value["settings"] = serde_json::to_value(&cfg)?;
            value["load_average"] = json!({"before": load_before, "after": load_average()});
            Ok(Report::new(value, learn_text))
        }
        Some(BenchWhat::Ik(a)) => crate::mapper::bench_ik_cmd(a),
        Some(BenchWhat::Planners { problem, queries, time_limit, resolution, seed }) => {
            let value = virl_agents::bench::bench_planners(&problem, queries, time_limit, resolution, seed)?;
            Ok(Report::new(value, planners_text))
        }
    }
}

fn learn_text(value: &Value) -> String {
    let mut out = String::new();
    for net in
        ["infill_lstm", "infill_lstm_autodiff", "object_lstm", "object_lstm_autodiff", "fk_mlp", "fk_mlp_autodiff"]
    {
        let v = &value[net];
        out.push_str(&format!(
            "{net:<20} {:>10.0} samples/s (batch {}, {} params, loss {:.4} -> {:.4})\n",
            v["train_samples_per_second"].as_f64().unwrap_or(f64::NAN),
            v["batch"],
            v["params"],
            v["loss_first"].as_f64().unwrap_or(f64::NAN),
            v["loss_last"].as_f64().unwrap_or(f64::NAN),
        ));
    }
    out.push_str(&format!(
        "threads {}, load average {} -> {}",
        value["threads"], value["load_average"]["before"], value["load_average"]["after"]
    ));
    out
}

fn planners_text(value: &Value) -> String {
    let p = &value["problem"];
    let mut s = format!(
        "{} queries, resolution {}, checker {:.2} µs/call\n",
        p["queries"],
        p["validity_resolution"],
        p["checker_us_per_call_standalone"].as_f64().unwrap_or(f64::NAN)
    );
    for name in ["RRTConnect", "RRT"] {
        let p = &value["planners"][name];
        let m = |k: &str| p[k]["median"].as_f64().unwrap_or(f64::NAN);
        s += &format!(
            "{name:<11} solved {}/{}  plan {:.2} ms (median)  raw {:.2} rad  simplified {:.2} rad  checks {:.0}\n",
            p["solved"],
            p["queries"],
            m("plan_s") * 1e3,
            m("raw_path_len_rad"),
            m("simplified_path_len_rad"),
            m("checks_per_query")
        );
    }
    s
}

fn bench_scenes(sim_seconds: f64) -> Result<Report> {
    if !(sim_seconds.is_finite() && sim_seconds > 0.0 && sim_seconds <= 3600.0) {
        bail!("--sim-seconds {sim_seconds:?}: must be in (0, 3600] (the same cap as `virl scene --seconds`)");
    }
    let load_before = load_average();
    let mut out = serde_json::Map::new();
    for (key, kind) in [("onion_arm", SceneKind::Onion), ("pour_arm", SceneKind::Pour)] {
        let dt = SceneSpec::defaults(kind).physics().dt;
        let pb = progress_bar((sim_seconds / dt).round() as u64, key);
        let r = bench_scene(kind, sim_seconds, &pb)?;
        pb.finish_and_clear();
        out.insert(key.to_string(), serde_json::to_value(&r)?);
    }
    let envs = [
        ("onion_hand", SceneKind::Onion, EffectorMode::Hand),
        ("pour_hand", SceneKind::Pour, EffectorMode::Hand),
        ("onion_arm_env", SceneKind::Onion, EffectorMode::Arm),
        ("pour_arm_env", SceneKind::Pour, EffectorMode::Arm),
    ];
    for (key, kind, mode) in envs {
        let pb = progress_bar((sim_seconds / 0.1).round() as u64, key);
        let r = virl_agents::bench::bench_env(kind, mode, sim_seconds, &pb)?;
        pb.finish_and_clear();
        out.insert(key.to_string(), serde_json::to_value(&r)?);
    }
    for (key, kind) in [("demos_onion", SceneKind::Onion), ("demos_pour", SceneKind::Pour)] {
        let pb = progress_bar(100, key);
        let r = virl_agents::bench::bench_demos(kind, sim_seconds, &pb)?;
        pb.finish_and_clear();
        out.insert(key.to_string(), serde_json::to_value(&r)?);
    }
    out.insert(
        "machine".into(),
        json!({"nproc": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
               "loadavg_before": load_before, "loadavg_after": load_average()}),
    );
    Ok(Report::new(Value::Object(out), |value| {
        let mut s = String::new();
        for key in [
            "onion_arm",
            "pour_arm",
            "onion_hand",
            "pour_hand",
            "onion_arm_env",
            "pour_arm_env",
            "demos_onion",
            "demos_pour",
        ] {
            let r = &value[key];
            s += &format!(
                "{key:<14} {:>9.0} steps/s  {:>7.1}× real time  (step {:.4} s, {} bodies, {} colliders)\n",
                r["steps_per_second"].as_f64().unwrap_or(0.0),
                r["sim_seconds_per_wall_second"].as_f64().unwrap_or(0.0),
                r["dt"].as_f64().unwrap_or(0.0),
                r["bodies"],
                r["colliders"]
            );
        }
        s
    }))
}
