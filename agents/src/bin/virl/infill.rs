//! `virl infill`: train the perception in-fill networks and score them against the baselines.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand};
use serde_json::Value;
use virl_agents::infill::data::{load_tracks, split};
use virl_agents::infill::run::{RunConfig, train_all};
use virl_env::fsio::Existing;

use crate::Report;
use crate::args::progress_bar;

/// `virl infill`.
#[derive(Args, Debug)]
pub struct InfillArgs {
    #[command(subcommand)]
    what: InfillWhat,
}

#[derive(Subcommand, Debug)]
enum InfillWhat {
    /// Train the keypoint, offline keypoint and object LSTMs; score every method on the test
    /// episodes' missed frames.
    Train {
        /// A demonstration folder (simulated: it needs the ground truth).
        #[arg(long)]
        demos: PathBuf,
        /// The model folder to write.
        #[arg(long)]
        out: PathBuf,
        /// A JSON file of settings (window, gaps, split, learning rate, batch, epochs, patience).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Seed of the split, the synthetic gaps, the initial weights and the shuffles.
        #[arg(long, default_value_t = 0, allow_hyphen_values = true)]
        seed: u64,
        /// CPU threads for training.
        #[arg(long, allow_hyphen_values = true)]
        threads: Option<usize>,
        /// Continue from the checkpoints in --out.
        #[arg(long)]
        resume: bool,
        /// Replace a trained model in --out.
        #[arg(long)]
        force: bool,
        /// Train for a few epochs only (a smoke run).
        #[arg(long)]
        quick: bool,
        /// Hold out this subject's episodes as the test set (e.g. subject_2).
        #[arg(long)]
        holdout_subject: Option<String>,
    },
    /// In-fill error against the detector's miss rate (0–50 %) and burst length (1, 3, 10
    /// frames) on the test episodes: sweep.json and sweep.png in --out.
    Sweep {
        /// A demonstration folder (simulated: it needs the ground truth).
        #[arg(long)]
        demos: PathBuf,
        /// The folder to write (sweep.json, sweep.png, and model/ when no --model is given).
        #[arg(long)]
        out: PathBuf,
        /// A model folder trained on --demos (its split and seed are reused); without it, one is
        /// trained into OUT/model.
        #[arg(long)]
        model: Option<PathBuf>,
        /// Seed of the training (without --model) and of the controlled detector.
        #[arg(long, default_value_t = 0, allow_hyphen_values = true)]
        seed: u64,
        /// Train for a few epochs only (without --model).
        #[arg(long)]
        quick: bool,
        /// Replace an existing sweep in --out.
        #[arg(long)]
        force: bool,
    },
    /// Write a copy of a demonstration folder with the detector's gaps filled by a trained
    /// model (format version 3: every filled value marked, the model named in the index).
    Apply {
        /// The model folder `virl infill train` wrote.
        #[arg(long)]
        model: PathBuf,
        /// The demonstration folder to fill.
        #[arg(long)]
        demos: PathBuf,
        /// The folder to write.
        #[arg(long)]
        out: PathBuf,
        /// Replace --out if it exists.
        #[arg(long)]
        force: bool,
    },
}

/// Runs `virl infill`.
pub fn infill(args: InfillArgs) -> Result<Report> {
    match args.what {
        InfillWhat::Train { demos, out, config, seed, threads, resume, force, quick, holdout_subject } => {
            if let Some(k) = threads {
                virl_agents::nn::set_threads(k)?;
            }
            let mut cfg = match &config {
                Some(p) => RunConfig::from_file(p)?,
                None if quick => RunConfig::quick(),
                None => RunConfig::default(),
            };
            if holdout_subject.is_some() {
                cfg.split.holdout_subject = holdout_subject;
            }
            let tracks = load_tracks(&demos)?;
            let split = split(tracks, &cfg.split, seed)?;
            let device = virl_agents::nn::device(seed);
            let total = 3 * cfg.max_epochs as u64;
            let pb = progress_bar(total, "infill");
            let existing = if force { Existing::Replace } else { Existing::Refuse };
            let report = train_all(&split, &cfg, seed, &out, existing, resume, &device, |name, _, _| {
                pb.set_message(name.to_string());
                pb.inc(1);
            })?;
            pb.finish_and_clear();
            let value = serde_json::to_value(&report)?;
            Ok(Report::new(value, summary))
        }
        InfillWhat::Sweep { demos, out, model, seed, quick, force } => sweep(demos, out, model, seed, quick, force),
        InfillWhat::Apply { model, demos, out, force } => {
            let device = virl_agents::nn::device(0);
            let pb = progress_bar(0, "infill apply");
            let existing = if force { Existing::Replace } else { Existing::Refuse };
            let report = virl_agents::infill::apply::apply(&model, &demos, &out, existing, &device, |done, of| {
                pb.set_length(of as u64);
                pb.set_position(done as u64);
            })?;
            pb.finish_and_clear();
            Ok(Report::new(serde_json::to_value(&report)?, apply_summary))
        }
    }
}

fn apply_summary(v: &Value) -> String {
    let count = |x: &Value| -> u64 {
        x.as_object()
            .into_iter()
            .flatten()
            .flat_map(|(_, m)| m.as_object().into_iter().flatten())
            .filter_map(|(_, c)| c.as_u64())
            .sum()
    };
    let missing: u64 = v["still_missing"].as_object().into_iter().flatten().filter_map(|(_, c)| c.as_u64()).sum();
    format!(
        "{} episodes, {} steps: {} values filled, {} still missing (never seen on one side of an episode's end); wrote {}",
        v["episodes"],
        v["steps"],
        count(&v["filled"]),
        missing,
        v["out"].as_str().unwrap_or("?")
    )
}

fn summary(v: &Value) -> String {
    // RMSE over the four keypoints and three axes, per method, in mm.
    let mut s = String::from("keypoint in-fill RMSE on missed test frames (mean over keypoints and axes):");
    if let Some(methods) = v["keypoints"].as_object() {
        for (m, kps) in methods {
            let vals: Vec<f64> = kps
                .as_object()
                .into_iter()
                .flatten()
                .flat_map(|(_, axes)| ["x", "y", "z"].map(|a| axes[a]["rmse"].as_f64().unwrap_or(f64::NAN)))
                .collect();
            let mean = vals.iter().sum::<f64>() / vals.len().max(1) as f64;
            s += &format!(" {m} {:.1} mm;", 1000.0 * mean);
        }
    }
    s += &format!(" training {:.1} s", v["train_s"].as_f64().unwrap_or(0.0));
    s
}

fn sweep(demos: PathBuf, out: PathBuf, model: Option<PathBuf>, seed: u64, quick: bool, force: bool) -> Result<Report> {
    use virl_agents::infill::run::{load_net, read_summary};
    use virl_agents::infill::sweep::{SweepConfig, plot, sweep};
    let json_path = out.join("sweep.json");
    if json_path.exists() && !force {
        anyhow::bail!("{}: already exists (pass --force to replace it)", json_path.display());
    }
    std::fs::create_dir_all(&out).map_err(|e| anyhow::anyhow!("{}: cannot create: {e}", out.display()))?;
    let device = virl_agents::nn::device(seed);
    let tracks = load_tracks(&demos)?;
    let model_dir = match model {
        Some(m) => m,
        None => {
            let cfg = if quick { RunConfig::quick() } else { RunConfig::default() };
            let split = split(tracks.clone(), &cfg.split, seed)?;
            let dir = out.join("model");
            let pb = progress_bar(3 * cfg.max_epochs as u64, "infill");
            let existing = if force { Existing::Replace } else { Existing::Refuse };
            train_all(&split, &cfg, seed, &dir, existing, false, &device, |name, _, _| {
                pb.set_message(name.to_string());
                pb.inc(1);
            })?;
            pb.finish_and_clear();
            dir
        }
    };
    let (cfg, model_seed) = read_summary(&model_dir)?;
    let test = split(tracks, &cfg.split, model_seed)?.test;
    let causal = load_net(&model_dir, "keypoints", &device)?;
    let offline = load_net(&model_dir, "keypoints_offline", &device)?;
    let grid = SweepConfig { seed, ..SweepConfig::default() };
    let pb = progress_bar((grid.rates.len() * grid.bursts.len()) as u64, "sweep");
    let points = sweep(&test, &cfg.infill, &causal, &offline, &grid, &device, |done, _| pb.set_position(done as u64))?;
    pb.finish_and_clear();
    let noise = virl_agents::infill::sweep::detector_noise(&test);
    let value = serde_json::json!({
        "model": model_dir.display().to_string(),
        "test_episodes": test.len(),
        "detector_noise_m": noise,
        "grid": grid,
        "points": points,
    });
    virl_env::fsio::write_atomic(&json_path, &serde_json::to_vec_pretty(&value)?, Existing::Replace)?;
    plot(&points, &out.join("sweep.png"))?;
    Ok(Report::new(value, sweep_summary))
}

fn sweep_summary(v: &Value) -> String {
    let mut s = String::from("RMSE (mm) at 30 % missed, bursts of 1 / 3 / 10 frames:");
    for method in ["hold", "constant_velocity", "linear", "lstm", "lstm_offline"] {
        let at = |burst: u64| {
            v["points"]
                .as_array()
                .into_iter()
                .flatten()
                .find(|p| {
                    p["method"] == method
                        && p["burst"] == burst
                        && (p["rate"].as_f64().unwrap_or(0.0) - 0.3).abs() < 1e-9
                })
                .and_then(|p| p["rmse"].as_f64())
                .map_or("-".to_string(), |r| format!("{:.1}", 1000.0 * r))
        };
        s += &format!(" {method} {}/{}/{};", at(1), at(3), at(10));
    }
    s + " (sweep.json, sweep.png)"
}
