//! `virl train`: reinforcement learning on a task (PPO on Pendulum so far).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use serde_json::{Value, json};
use virl_agents::rl::ppo::{PpoConfig, evaluate, train_ppo};
use virl_env::fsio::{Existing, write_atomic};
use virl_env::pendulum::Pendulum;

use crate::Report;
use crate::args::{progress_bar, read_config};

/// Learners `virl train` runs.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Algo {
    /// PPO (clipped objective), Stable-Baselines3's defaults.
    Ppo,
    /// TRPO (natural gradient, KL-bounded line search), sb3-contrib's defaults.
    Trpo,
    /// AIRL with a PPO generator: from the scripted swing-up expert (pendulum), or from perceived
    /// demonstrations with a hand-mode generator (onion, pour).
    Airl,
    /// Behaviour cloning from perceived demonstrations.
    Bc,
    /// MAP-BIRL (Choi & Kim 2011) on a discretised MDP sampled from the hand-mode environment.
    Birl,
    /// The mapper's restricted forward-kinematics network, from `virl fk-data` samples.
    Fk,
    /// The mapper's human-joint IK network (wrist → hip, shoulder, elbow), from demonstrations.
    HumanIk,
    /// An inverse model of perception (a window of perceived positions → the action taken),
    /// from a folder of replayed demonstrations (`virl demos --replay`, then `virl infill apply`).
    Inverse,
}

/// Tasks `virl train` runs on.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum TrainTask {
    /// Gymnasium's Pendulum-v1.
    Pendulum,
    /// Onion sorting.
    Onion,
    /// Bottle pouring.
    Pour,
}

/// `virl train`.
#[derive(Args, Debug)]
pub struct TrainArgs {
    /// The learner.
    pub algo: Algo,
    /// The task (every learner but fk).
    #[arg(long)]
    pub task: Option<TrainTask>,
    /// Environment steps (whole rollouts: rounded up to a multiple of n_steps).
    #[arg(long, default_value_t = 49_152, allow_hyphen_values = true)]
    timesteps: usize,
    /// Seed of the initial weights, the environment and the sampling.
    #[arg(long, default_value_t = 0, allow_hyphen_values = true)]
    pub seed: u64,
    /// CPU threads.
    #[arg(long, allow_hyphen_values = true)]
    pub threads: Option<usize>,
    /// A JSON file of PPO settings (fields of SB3's PPO: learning_rate, n_steps, batch_size, …).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Demonstrations to learn from (bc; fill them with `virl infill apply` first).
    #[arg(long)]
    pub demos: Option<PathBuf>,
    /// FK samples to learn from (fk; written by `virl fk-data`).
    #[arg(long)]
    data: Option<PathBuf>,
    /// The folder to write (policy.bpk, and train.json or bc.json).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace a model in --out.
    #[arg(long)]
    pub force: bool,
    /// Write a Rerun recording (birl, airl on a task): the learned reward as a heat map over
    /// end-effector positions for each object label, and an episode of the learned policy in hand
    /// mode in the first demonstration's scene.
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// AIRL's generator (overrides the config's `generator`).
    #[arg(long)]
    pub generator: Option<GeneratorArg>,
    /// Continue an interrupted run from its checkpoint in `--out/checkpoints` (bc), to the same
    /// model as an uninterrupted run.
    #[arg(long)]
    pub resume: bool,
    /// inverse: label the steps of this demonstration folder with the model's actions, into
    /// `--out/labels.json` (the `labels` file of `virl train bc`).
    #[arg(long, value_name = "DIR")]
    pub label: Option<PathBuf>,
    /// inverse: also score the model's actions against the true actions (`a_star`) of this
    /// folder's steps, like LBA (repeatable; for evaluation only).
    #[arg(long, value_name = "DIR")]
    pub eval: Vec<PathBuf>,
}

/// AIRL's generator learners.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum GeneratorArg {
    /// PPO (clipped objective).
    Ppo,
    /// TRPO (natural gradient, KL-bounded line search), as in the paper.
    Trpo,
}

impl From<GeneratorArg> for virl_agents::rl::airl::GeneratorKind {
    fn from(g: GeneratorArg) -> Self {
        match g {
            GeneratorArg::Ppo => virl_agents::rl::airl::GeneratorKind::Ppo,
            GeneratorArg::Trpo => virl_agents::rl::airl::GeneratorKind::Trpo,
        }
    }
}

/// Fails early when `--record` names a file that exists and `--force` is not given.
fn check_record(args: &TrainArgs) -> Result<()> {
    if let Some(r) = &args.record
        && !args.force
        && std::fs::symlink_metadata(r).is_ok()
    {
        bail!("--record: {}: already exists (pass --force to replace it)", r.display());
    }
    Ok(())
}

/// Writes the `--record` recording of a learned reward and policy, in the scene and seed of the
/// folder's first simulated episode.
fn record_learned(
    args: &TrainArgs,
    files: &[PathBuf],
    read: &[virl_env::demos::Demonstration],
    task: &str,
    learned: &virl_agents::record::Learned,
) -> Result<Option<String>> {
    let Some(path) = &args.record else { return Ok(None) };
    let demos = args.demos.as_deref().unwrap_or(std::path::Path::new("."));
    let spec = scene_of(demos, files, read, task)?;
    let seed = read.iter().find(|d| d.source == "simulated").map_or(0, |d| d.seed);
    let existing = if args.force { Existing::Replace } else { Existing::Refuse };
    let out = virl_agents::record::record_learned(path, &spec, seed, learned, existing)?;
    Ok(Some(out.display().to_string()))
}

/// Checks `--timesteps` and `--out`, and sets the threads.
fn prepare(args: &TrainArgs, summary: &std::path::Path) -> Result<()> {
    if let Some(k) = args.threads {
        virl_agents::nn::set_threads(k)?;
    }
    if args.timesteps == 0 || args.timesteps > 100_000_000 {
        bail!("--timesteps: {}: must be in 1..=100000000", args.timesteps);
    }
    if summary.exists() && !args.force && !args.resume {
        bail!("{}: holds a trained model; pass --force to replace it", args.out.display());
    }
    Ok(())
}

/// Plots the training return per rollout into `dir/returns.png`.
fn plot_returns(dir: &std::path::Path, algo: &str, n_steps: usize, returns: &[f64]) -> Result<()> {
    plot_task_returns(dir, algo, "pendulum", n_steps, returns)
}

fn plot_task_returns(dir: &std::path::Path, algo: &str, task: &str, n_steps: usize, returns: &[f64]) -> Result<()> {
    let pts: Vec<(f64, f64)> = returns
        .iter()
        .enumerate()
        .filter(|(_, r)| r.is_finite())
        .map(|(i, r)| (((i + 1) * n_steps) as f64, *r))
        .collect();
    if pts.is_empty() {
        return Ok(());
    }
    let title = format!("{algo} on {task}: training return");
    Ok(virl_agents::plot::curves(
        &dir.join("returns.png"),
        &title,
        "environment steps",
        "mean episode return",
        &[(algo.to_string(), pts)],
    )?)
}

/// Checks the options, reads and validates the settings (or takes their defaults), and creates
/// `--out`; returns the settings and the run's summary file.
fn setup<C: serde::de::DeserializeOwned + serde::Serialize + Default>(
    args: &TrainArgs,
    validate: impl Fn(&C) -> virl_agents::Result<()>,
) -> Result<(C, std::path::PathBuf)> {
    let summary = args.out.join("train.json");
    prepare(args, &summary)?;
    let cfg = match &args.config {
        Some(p) => read_config(p)?,
        None => C::default(),
    };
    // A bad value names the file it came from.
    validate(&cfg).map_err(|e| match &args.config {
        Some(p) => anyhow::anyhow!("{}: {e}", p.display()),
        None => anyhow::Error::from(e),
    })?;
    std::fs::create_dir_all(&args.out).map_err(|e| anyhow::anyhow!("{}: cannot create: {e}", args.out.display()))?;
    Ok((cfg, summary))
}

/// Runs `virl train`.
pub fn train(args: TrainArgs) -> Result<Report> {
    if let Algo::Fk = args.algo {
        return crate::mapper::train_fk(args.data, args.out, args.config, args.seed, args.threads, args.force);
    }
    if let Algo::HumanIk = args.algo {
        return crate::mapper::train_human_ik(args);
    }
    if let Algo::Inverse = args.algo {
        return train_inverse(args);
    }
    if args.label.is_some() || !args.eval.is_empty() {
        bail!("--label and --eval: only for inverse (the other learners are scored by `virl eval`)");
    }
    if args.resume && !matches!(args.algo, Algo::Bc | Algo::Airl) {
        bail!("--resume: only bc and airl keep checkpoints so far (the others train from the start)");
    }
    if args.generator.is_some() && !matches!(args.algo, Algo::Airl) {
        bail!("--generator: only airl has a generator (ppo or trpo)");
    }
    let Some(task) = args.task else {
        bail!("--task: which task to learn (pendulum, onion or pour)");
    };
    match (args.algo, task) {
        (Algo::Ppo, _) => {}
        (Algo::Trpo, TrainTask::Pendulum) => return train_trpo(args),
        (Algo::Airl, TrainTask::Pendulum) => return train_airl(args),
        (Algo::Airl, TrainTask::Onion | TrainTask::Pour) => return train_task_airl(args, task),
        (Algo::Bc, TrainTask::Onion | TrainTask::Pour) => return train_bc(args, task),
        (Algo::Birl, TrainTask::Onion | TrainTask::Pour) => return train_birl(args, task),
        (Algo::Trpo, _) => {
            bail!("--task: trpo runs on pendulum (on the tasks it is AIRL's generator: --generator trpo)")
        }
        (Algo::Bc | Algo::Birl, _) => bail!("--task: bc and birl learn onion or pour from demonstrations"),
        (Algo::Fk | Algo::HumanIk | Algo::Inverse, _) => unreachable!("handled above"),
    }
    let (cfg, summary) = setup(&args, PpoConfig::validate)?;
    if let Some(k) = args.threads {
        virl_agents::nn::set_threads(k)?;
    }
    let device = virl_agents::nn::device(args.seed);
    let pb = progress_bar(args.timesteps as u64, "ppo");
    // Pendulum, or a task in hand mode with its ground-truth reward (the work SB3's PPO does on
    // `virl/OnionSort-v0`; the learners from demonstrations never see that reward).
    let run = |env: &mut dyn FnMut() -> Result<Box<dyn virl_env::Env>>| -> Result<_> {
        let (model, report) =
            train_ppo(&mut env()?, &cfg, args.timesteps, args.seed, &device, |done| pb.set_position(done as u64))?;
        let snap = model.snapshot()?;
        let eval = evaluate(&mut env()?, &snap, 10, 1000)?;
        Ok((model, report, eval))
    };
    let (model, report, eval) = match task {
        TrainTask::Pendulum => run(&mut || Ok(Box::new(Pendulum::new())))?,
        TrainTask::Onion | TrainTask::Pour => {
            let kind = if matches!(task, TrainTask::Onion) {
                virl_scenes::SceneKind::Onion
            } else {
                virl_scenes::SceneKind::Pour
            };
            run(&mut || {
                Ok(Box::new(virl_env::TaskEnv::new(
                    virl_scenes::SceneSpec::defaults(kind),
                    virl_scenes::EffectorMode::Hand,
                    virl_env::TaskConfig::default(),
                )?))
            })?
        }
    };
    pb.finish_and_clear();
    let task_name = format!("{task:?}").to_lowercase();
    plot_task_returns(&args.out, "ppo", &task_name, cfg.n_steps, &report.returns)?;
    let episodes = 10;
    virl_agents::nn::train::save_weights(&model, &args.out.join("policy.bpk"))?;
    let value = json!({
        "algo": "ppo",
        "task": task_name,
        "seed": args.seed,
        "config": cfg,
        "timesteps": report.timesteps,
        "timesteps_per_second": report.timesteps_per_second,
        "rollout_s": report.rollout_s,
        "update_s": report.update_s,
        "train_return_last10": report.train_return_last10,
        "eval_return_mean": eval,
        "eval_episodes": episodes,
        "threads": rayon::current_num_threads(),
    });
    write_atomic(&summary, &serde_json::to_vec_pretty(&value)?, Existing::Replace)?;
    Ok(Report::new(value, |v: &Value| {
        format!(
            "ppo on {}: {} steps at {:.0} steps/s; evaluation return {:.1} over {} episodes",
            v["task"].as_str().unwrap_or(""),
            v["timesteps"],
            v["timesteps_per_second"].as_f64().unwrap_or(0.0),
            v["eval_return_mean"].as_f64().unwrap_or(f64::NAN),
            v["eval_episodes"]
        )
    }))
}

/// `virl train inverse`: the inverse model of perception from a replayed folder; with
/// `--label`, the labels of a demonstration folder; with `--eval`, their agreement with `a_star`.
fn train_inverse(args: TrainArgs) -> Result<Report> {
    use virl_agents::rl::inverse::{InverseConfig, agreement, train, write_labels};
    let Some(demos) = &args.demos else { bail!("--demos: the replayed folder to learn from (`virl demos --replay`)") };
    let (cfg, summary) = setup(&args, InverseConfig::validate)?;
    let device = virl_agents::nn::device(args.seed);
    let pb = progress_bar(cfg.epochs as u64, "inverse");
    let model = train(demos, &cfg, args.seed, &device, |e, _| pb.set_position(e as u64))?;
    pb.finish_and_clear();
    model.save(&args.out)?;
    let score = |dir: &std::path::Path| -> Result<Value> {
        let (_, read) = virl_agents::rl::bc::read_folder(dir)?;
        let labels = model.labels(&read, &dir.display().to_string(), &device)?;
        let (steps, same) = agreement(&labels, &read);
        Ok(json!({"folder": dir.display().to_string(), "steps": steps,
            "agreement": if steps > 0 { same as f64 / steps as f64 } else { f64::NAN }}))
    };
    let eval = args.eval.iter().map(|d| score(d)).collect::<Result<Vec<_>>>()?;
    let labels = match &args.label {
        Some(dir) => {
            let (_, read) = virl_agents::rl::bc::read_folder(dir)?;
            let file = args.out.join("labels.json");
            let labels = model.labels(&read, &file.display().to_string(), &device)?;
            write_labels(&labels, &file, Existing::Replace)?;
            json!({"folder": dir.display().to_string(), "file": file.display().to_string(), "episodes": read.len()})
        }
        None => Value::Null,
    };
    let value = json!({
        "algo": "inverse",
        "seed": args.seed,
        "config": cfg,
        "trained": model.trained,
        "eval": eval,
        "labels": labels,
    });
    write_atomic(&summary, &serde_json::to_vec_pretty(&value)?, Existing::Replace)?;
    Ok(Report::new(value, |v: &Value| {
        let t = &v["trained"];
        let mut text = format!(
            "inverse model from {} ({} episodes, {} steps; best validation epoch {} of {})",
            t["folder"].as_str().unwrap_or(""),
            t["episodes"],
            t["train_steps"],
            t["report"]["best_epoch"],
            t["report"]["epochs"]
        );
        for e in v["eval"].as_array().into_iter().flatten() {
            text += &format!(
                "\n  {}: agrees with a_star in {:.1} % of {} steps",
                e["folder"].as_str().unwrap_or(""),
                100.0 * e["agreement"].as_f64().unwrap_or(f64::NAN),
                e["steps"]
            );
        }
        if let Some(f) = v["labels"]["file"].as_str() {
            text += &format!("\n  labels for {} episodes: {f}", v["labels"]["episodes"]);
        }
        text
    }))
}

/// The pairs cloning learns from: the perceived actions, or those of the settings' labels file.
fn cloning_pairs(
    cfg: &virl_agents::rl::bc::BcConfig,
    demos: &[virl_env::demos::Demonstration],
    ee_offset: [f64; 3],
) -> Result<Vec<virl_agents::rl::bc::Pairs>> {
    use virl_agents::rl::bc::{pairs_labelled, pairs_of, read_labels};
    Ok(match &cfg.labels {
        Some(f) => pairs_labelled(demos, ee_offset, cfg.smoothing(), &read_labels(std::path::Path::new(f))?)?,
        None => pairs_of(demos, ee_offset, cfg.smoothing()),
    })
}

fn train_bc(args: TrainArgs, task: TrainTask) -> Result<Report> {
    use virl_agents::rl::bc::{Baselines, BcCheckpoint, BcConfig, BcFile, read_folder, save, train_bc_with};
    if let Some(k) = args.threads {
        virl_agents::nn::set_threads(k)?;
    }
    let demos = args.demos.as_ref().ok_or_else(|| anyhow::anyhow!("--demos: bc needs a demonstration folder"))?;
    let cfg: BcConfig = match &args.config {
        Some(p) => read_config(p)?,
        None => BcConfig::default(),
    };
    cfg.validate()
        .with_context(|| args.config.as_ref().map_or("the default settings".into(), |p| p.display().to_string()))?;
    if args.out.join("bc.json").exists() && !args.force && !args.resume {
        bail!("{}: holds a trained model; pass --force to replace it", args.out.display());
    }
    let task = match task {
        TrainTask::Onion => "onion",
        _ => "pour",
    };
    cfg.check_task(virl_scenes::SceneKind::from_name(task)?)
        .with_context(|| args.config.as_ref().map_or("the default settings".into(), |p| p.display().to_string()))?;
    let (_, read) = read_folder(demos)?;
    let ee_offset = calibration(cfg.calibrate, cfg.smoothing(), demos, &read)?;
    let episodes = cloning_pairs(&cfg, &read, ee_offset)?;
    let device = virl_agents::nn::device(args.seed);
    let checkpoints = args.out.join("checkpoints");
    let checkpoint = BcCheckpoint { dir: &checkpoints, resume: args.resume };
    let pb = progress_bar((cfg.max_epochs * cfg.networks_trained()) as u64, "bc epochs");
    let (policy, curve) =
        train_bc_with(&episodes, &cfg, args.seed, &device, Some(checkpoint), |e, _| pb.set_position(e as u64))?;
    pb.finish_and_clear();
    let file = BcFile {
        task: task.into(),
        config: cfg,
        input: policy.input.clone(),
        output: policy.output.clone(),
        baselines: Baselines::of(&episodes),
        validation_loss: curve.clone(),
        seed: args.seed,
        ee_offset,
        algo: "bc".into(),
        members: virl_agents::rl::bc::MemberFile::of(&policy),
    };
    save(&args.out, &policy, &file)?;
    let value = json!({"algo": "bc", "task": task, "episodes": episodes.len(),
        "pairs": episodes.iter().map(|p| p.len()).sum::<usize>(), "epochs": curve.len(),
        "best_validation_loss": curve.iter().copied().fold(f64::INFINITY, f64::min), "out": args.out.display().to_string()});
    Ok(Report::new(value, |v: &Value| {
        format!(
            "bc on {}: {} episodes, {} pairs, {} epochs, best validation loss {:.4}",
            v["task"],
            v["episodes"],
            v["pairs"],
            v["epochs"],
            v["best_validation_loss"].as_f64().unwrap_or(f64::NAN)
        )
    }))
}

fn train_birl(args: TrainArgs, task: TrainTask) -> Result<Report> {
    use virl_agents::rl::bc::{Smoothing, pairs_of, read_folder};
    use virl_agents::rl::birl::{BirlConfig, save, train_birl};
    let demos = args.demos.as_ref().ok_or_else(|| anyhow::anyhow!("--demos: birl needs a demonstration folder"))?;
    if args.out.join("birl.json").exists() && !args.force {
        bail!("{}: holds a trained model; pass --force to replace it", args.out.display());
    }
    check_record(&args)?;
    let (cfg, summary) = setup(&args, BirlConfig::validate)?;
    let task = match task {
        TrainTask::Onion => "onion",
        _ => "pour",
    };
    let (files, read) = read_folder(demos)?;
    for (f, d) in files.iter().zip(&read) {
        if d.task != task {
            bail!("{}: a demonstration of the {} task, not {task}", f.display(), d.task);
        }
    }
    let ee_offset = calibration(cfg.calibrate, Smoothing::NONE, demos, &read)?;
    let episodes = pairs_of(&read, ee_offset, Smoothing::NONE);
    let pb = progress_bar(1, "birl: sampling");
    let (policy, file) = train_birl(&read, &episodes, ee_offset, &cfg, args.seed, |stage, done, total| {
        if pb.length() != Some(total as u64) {
            pb.reset();
            pb.set_length(total as u64);
            pb.set_message(format!("birl: {stage}"));
        }
        pb.set_position(done as u64);
    })?;
    pb.finish_and_clear();
    let r = &file.report;
    let steps: Vec<(f64, f64)> = r.validation.iter().map(|(s, a)| (*s as f64, 100.0 * a)).collect();
    virl_agents::plot::curves(
        &args.out.join("validation_agreement.png"),
        &format!("MAP-BIRL on {task}: agreement with validation episodes' perceived actions"),
        "gradient step",
        "agreement, %",
        &[("birl".to_string(), steps)],
    )?;
    let post: Vec<(f64, f64)> = r.log_posterior.iter().enumerate().map(|(i, l)| (i as f64, *l)).collect();
    virl_agents::plot::curves(
        &args.out.join("log_posterior.png"),
        &format!("MAP-BIRL on {task}: log posterior per demonstrated pair"),
        "gradient step",
        "log posterior / pair",
        &[("birl".to_string(), post)],
    )?;
    save(&args.out, &file)?;
    let reward = file.reward_at();
    let training = virl_agents::rl::bc::merge(&episodes);
    let learned = virl_agents::record::Learned { policy: &policy, reward: &reward, training: &training };
    let recording = record_learned(&args, &files, &read, task, &learned)?;
    let value = json!({
        "recording": recording,
        "algo": "birl",
        "task": task,
        "seed": args.seed,
        "config": cfg,
        "episodes": r.episodes,
        "samples": r.samples,
        "states": r.states[0],
        "states_with_actions": r.states[1],
        "coverage": r.coverage,
        "validation": r.validation,
        "best_step": r.best_step,
        "cell_majority_agreement": r.cell_majority_agreement,
        "best_validation_agreement": r.validation.iter().find(|(s, _)| *s == r.best_step).map(|(_, a)| *a),
        "sample_s": r.sample_s,
        "optimise_s": r.optimise_s,
        "threads": rayon::current_num_threads(),
        "out": args.out.display().to_string(),
    });
    write_atomic(&summary, &serde_json::to_vec_pretty(&value)?, Existing::Replace)?;
    Ok(Report::new(value, |v: &Value| {
        format!(
            "birl on {}: {} sampled transitions, {} states ({} with actions), {:.1} % of the demonstrated pairs covered; validation agreement {:.1} % (step {}; each cell's most demonstrated class: {:.1} %); sampling {:.1} s, optimising {:.1} s",
            v["task"],
            v["samples"],
            v["states"],
            v["states_with_actions"],
            100.0 * v["coverage"].as_f64().unwrap_or(f64::NAN),
            100.0 * v["best_validation_agreement"].as_f64().unwrap_or(f64::NAN),
            v["best_step"],
            100.0 * v["cell_majority_agreement"].as_f64().unwrap_or(f64::NAN),
            v["sample_s"].as_f64().unwrap_or(f64::NAN),
            v["optimise_s"].as_f64().unwrap_or(f64::NAN),
        )
    }))
}

fn train_task_airl(args: TrainArgs, task: TrainTask) -> Result<Report> {
    use virl_agents::rl::bc::{Baselines, BcFile, read_folder, save};
    use virl_agents::rl::task_airl::{TaskAirlConfig, train_task_airl};
    let demos =
        args.demos.as_ref().ok_or_else(|| anyhow::anyhow!("--demos: airl on a task needs a demonstration folder"))?;
    if args.out.join("bc.json").exists() && !args.force && !args.resume {
        bail!("{}: holds a trained model; pass --force to replace it", args.out.display());
    }
    check_record(&args)?;
    let (mut cfg, summary) = setup(&args, TaskAirlConfig::validate)?;
    if let Some(g) = args.generator {
        cfg.airl.generator = g.into();
    }
    let task = match task {
        TrainTask::Onion => "onion",
        _ => "pour",
    };
    cfg.bc
        .check_task(virl_scenes::SceneKind::from_name(task)?)
        .with_context(|| args.config.as_ref().map_or("the default settings".into(), |p| p.display().to_string()))?;
    let (files, read) = read_folder(demos)?;
    let ee_offset = calibration(cfg.bc.calibrate, cfg.bc.smoothing(), demos, &read)?;
    let episodes = cloning_pairs(&cfg.bc, &read, ee_offset)?;
    let spec = scene_of(demos, &files, &read, task)?;
    let device = virl_agents::nn::device(args.seed);
    let checkpoints = args.out.join("checkpoints");
    let checkpoint = virl_agents::rl::airl::AirlCheckpoint { dir: &checkpoints, resume: args.resume };
    let camera = if cfg.perceive_generator {
        Some(virl_agents::rl::task_airl::GeneratorCamera::of_folder(
            demos,
            &read,
            ee_offset,
            cfg.bc.smoothing(),
            &device,
        )?)
    } else {
        None
    };
    let pb = progress_bar(args.timesteps as u64, "airl");
    let (policy, report, reward) =
        train_task_airl(&episodes, spec, &cfg, args.timesteps, args.seed, &device, Some(checkpoint), camera, |d| {
            pb.set_position(d as u64)
        })?;
    pb.finish_and_clear();
    let n = cfg.airl.rollout_steps();
    plot_returns(&args.out, "airl", n, &report.airl.true_returns)?;
    let agree: Vec<(f64, f64)> = report.validation_agreement.iter().map(|(r, l)| ((r * n) as f64, 100.0 * l)).collect();
    virl_agents::plot::curves(
        &args.out.join("validation_agreement.png"),
        &format!("airl on {task}: agreement with the targets on validation episodes"),
        "environment steps",
        "action class as the target's, %",
        &[("airl".to_string(), agree)],
    )?;
    let disc: Vec<(f64, f64)> =
        report.airl.disc_loss.iter().enumerate().map(|(i, l)| (((i + 1) * n) as f64, *l)).collect();
    let acc: Vec<(f64, f64)> =
        report.airl.disc_accuracy.iter().enumerate().map(|(i, a)| (((i + 1) * n) as f64, *a)).collect();
    virl_agents::plot::curves(
        &args.out.join("discriminator.png"),
        &format!("airl on {task}: discriminator"),
        "environment steps",
        "loss, accuracy",
        &[("loss".to_string(), disc), ("accuracy".to_string(), acc)],
    )?;
    let file = BcFile {
        task: task.into(),
        config: cfg.bc.clone(),
        input: policy.input.clone(),
        output: policy.output.clone(),
        baselines: Baselines::of(&episodes),
        validation_loss: report.bc_validation_loss.clone(),
        seed: args.seed,
        ee_offset,
        algo: "airl".into(),
        members: Vec::new(),
    };
    save(&args.out, &policy, &file)?;
    let at = |x: &[f64]| Some(reward.at(x));
    let training = virl_agents::rl::bc::merge(&episodes);
    let learned = virl_agents::record::Learned { policy: &policy, reward: &at, training: &training };
    let recording = record_learned(&args, &files, &read, task, &learned)?;
    let best = report.validation_agreement.iter().find(|(r, _)| *r == report.best_round).map(|(_, l)| *l);
    let value = json!({
        "algo": "airl",
        "task": task,
        "seed": args.seed,
        "config": cfg,
        "timesteps": report.airl.timesteps,
        "timesteps_per_second": report.airl.timesteps_per_second,
        "episodes": report.episodes,
        "validation_agreement": report.validation_agreement,
        "best_round": report.best_round,
        "best_validation_agreement": best,
        "disc_loss_last": report.airl.disc_loss.last(),
        "disc_accuracy_last": report.airl.disc_accuracy.last(),
        "true_returns": report.airl.true_returns,
        "max_step_kl": report.airl.step_kl.iter().copied().fold(0.0, f64::max),
        "recording": recording,
        "threads": rayon::current_num_threads(),
        "out": args.out.display().to_string(),
    });
    write_atomic(&summary, &serde_json::to_vec_pretty(&value)?, Existing::Replace)?;
    Ok(Report::new(value, |v: &Value| {
        format!(
            "airl on {}: {} steps at {:.0} steps/s; validation agreement with its targets {:.1} % at the start, {:.1} % kept (round {}); last discriminator accuracy {:.2}",
            v["task"],
            v["timesteps"],
            v["timesteps_per_second"].as_f64().unwrap_or(0.0),
            100.0 * v["validation_agreement"][0][1].as_f64().unwrap_or(f64::NAN),
            100.0 * v["best_validation_agreement"].as_f64().unwrap_or(f64::NAN),
            v["best_round"],
            v["disc_accuracy_last"].as_f64().unwrap_or(f64::NAN),
        )
    }))
}

/// The hand-to-grasp-point calibration of a training folder (zeros when `calibrate` is off),
/// taken where the grip closes when the held object stands for the end effector
/// (`held_object`); an error when it is on and the folder has too few steps with a closed
/// grip to estimate it.
fn calibration(
    calibrate: bool,
    smoothing: virl_agents::rl::bc::Smoothing,
    demos: &std::path::Path,
    read: &[virl_env::demos::Demonstration],
) -> Result<[f64; 3]> {
    if !calibrate {
        return Ok([0.0; 3]);
    }
    virl_agents::rl::bc::calibration_of(read, smoothing).ok_or_else(|| {
        anyhow::anyhow!(
            "{}: fewer than 20 steps with the grip seen closed and the held object in view{}, too few to calibrate the hand to the grasp point (record them again, or set \"calibrate\": false)",
            demos.display(),
            at_grasp_steps(smoothing)
        )
    })
}

/// What a calibration error adds when the calibration counts only each grasp's first steps.
fn at_grasp_steps(smoothing: virl_agents::rl::bc::Smoothing) -> String {
    if smoothing.held_object {
        format!(
            " (with `held_object`, only the first {} of each grasp count)",
            virl_env::demos::GRASP_CALIBRATION_STEPS
        )
    } else {
        String::new()
    }
}

/// The scene of a demonstration folder's first simulated episode (its settings), for the
/// generator's environment.
fn scene_of(
    dir: &std::path::Path,
    files: &[PathBuf],
    read: &[virl_env::demos::Demonstration],
    task: &str,
) -> Result<virl_scenes::SceneSpec> {
    for (f, demo) in files.iter().zip(read) {
        if demo.task != task {
            bail!("{}: a demonstration of the {} task, not {task}", f.display(), demo.task);
        }
        if demo.source != "simulated" {
            continue;
        }
        let mut spec = virl_scenes::SceneSpec::defaults(virl_scenes::SceneKind::from_name(task)?);
        for (k, v) in &demo.spec {
            spec.set(k, *v, &f.display().to_string())?;
        }
        return Ok(spec);
    }
    bail!("{}: no simulated episode, so no scene for the generator to act in", dir.display())
}

/// `virl eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// A policy folder (`virl train bc|airl|birl`).
    #[arg(long)]
    model: PathBuf,
    /// Held-out demonstrations (other seeds or the other subject).
    #[arg(long)]
    demos: PathBuf,
    /// The hand-to-grasp-point calibration for these demonstrations: `model` reuses the training
    /// folder's, saved with the policy; `folder` computes it from their own perception (a new
    /// subject's hand is another size). A policy trained without calibration uses none.
    #[arg(long, value_enum, default_value = "model")]
    calibration: Calibration,
}

/// Where `virl eval` takes the hand calibration from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Calibration {
    /// From the evaluated folder's own perception.
    Folder,
    /// The one saved with the policy (from its training folder).
    Model,
}

/// Runs `virl eval`: LBA of a policy on held-out demonstrations.
pub fn eval(args: EvalArgs) -> Result<Report> {
    use virl_agents::rl::bc::{evaluate, load_pairs, task_outcome};
    let device = virl_agents::nn::device(0);
    let m = virl_agents::rl::load_policy(&args.model, &device)?;
    let calibrated = m.ee_offset != [0.0; 3];
    let ee_offset = match args.calibration {
        Calibration::Folder if calibrated => virl_agents::rl::bc::calibration_in(&args.demos, m.smoothing)?.ok_or_else(|| {
            anyhow::anyhow!(
                "{}: fewer than 20 steps with the grip seen closed and the object in view{}, too few to calibrate the hand; pass --calibration model",
                args.demos.display(),
                at_grasp_steps(m.smoothing)
            )
        })?,
        _ => m.ee_offset,
    };
    let episodes = load_pairs(&args.demos, ee_offset, m.smoothing)?;
    let e = evaluate(m.policy.as_ref(), &episodes, &m.baselines, 0)?;
    let mut value = serde_json::to_value(&e)?;
    value["calibration"] =
        json!(if calibrated { format!("{:?}", args.calibration).to_lowercase() } else { "none".into() });
    value["ee_offset"] = json!(ee_offset);
    let outcome = task_outcome(m.policy.as_ref(), &args.demos)?;
    value["task_success"] = json!(outcome.as_ref().map(|o| o.success));
    value["objects_dealt_with"] = json!(outcome.as_ref().map(|o| o.objects_dealt_with));
    value["failed_seeds"] = json!(outcome.as_ref().map(|o| &o.failed_seeds));
    value["algo"] = json!(m.algo);
    Ok(Report::new(value, |v: &Value| {
        let pct = |k: &str| v[k].as_f64().map_or("-".into(), |x| format!("{:.1} %", 100.0 * x));
        let failed: Vec<String> =
            v["failed_seeds"].as_array().map_or(Vec::new(), |a| a.iter().map(|s| s.to_string()).collect());
        let failed = match failed.len() {
            0 => String::new(),
            n if n <= 10 => format!("; not completed: seeds {}", failed.join(", ")),
            n => format!("; not completed: seeds {} and {} more", failed[..10].join(", "), n - 10),
        };
        format!(
            "LBA {} (at the true state {}), cosine {}, majority class {}, random {}; {} steps of {} episodes; the policy alone completes {} of the episodes (hand mode; {} of their objects dealt with){failed}",
            pct("lba"),
            pct("lba_true_state"),
            v["cosine"].as_f64().map_or("-".into(), |c| format!("{c:.3}")),
            pct("majority_lba"),
            pct("random_lba"),
            v["steps"],
            v["episodes"],
            pct("task_success"),
            pct("objects_dealt_with")
        )
    }))
}

fn train_trpo(args: TrainArgs) -> Result<Report> {
    use virl_agents::rl::trpo::{TrpoConfig, evaluate, train_trpo};
    let (cfg, summary) = setup(&args, TrpoConfig::validate)?;
    let device = virl_agents::nn::device(args.seed);
    let pb = progress_bar(args.timesteps as u64, "trpo");
    let (actor, _critic, report) =
        train_trpo(&mut Pendulum::new(), &cfg, args.timesteps, args.seed, &device, |done| {
            pb.set_position(done as u64)
        })?;
    pb.finish_and_clear();
    plot_returns(&args.out, "trpo", cfg.n_steps, &report.returns)?;
    let episodes = 10;
    let eval = evaluate(&mut Pendulum::new(), &actor, episodes, 1000)?;
    write_atomic(
        &args.out.join("policy.json"),
        &serde_json::to_vec(&json!({"widths": actor.widths, "theta": actor.theta}))?,
        Existing::Replace,
    )?;
    let accepted = report.step_kl.iter().filter(|k| **k > 0.0).count();
    let value = json!({
        "algo": "trpo",
        "task": "pendulum",
        "seed": args.seed,
        "config": cfg,
        "timesteps": report.timesteps,
        "timesteps_per_second": report.timesteps_per_second,
        "rollout_s": report.rollout_s,
        "update_s": report.update_s,
        "train_return_last10": report.train_return_last10,
        "policy_steps_accepted": accepted,
        "policy_steps": report.step_kl.len(),
        "max_step_kl": report.step_kl.iter().copied().fold(0.0, f64::max),
        "eval_return_mean": eval,
        "eval_episodes": episodes,
    });
    write_atomic(&summary, &serde_json::to_vec_pretty(&value)?, Existing::Replace)?;
    Ok(Report::new(value, |v: &Value| {
        format!(
            "trpo on pendulum: {} steps at {:.0} steps/s ({} of {} policy steps accepted, largest KL {:.4}); evaluation return {:.1} over {} episodes",
            v["timesteps"],
            v["timesteps_per_second"].as_f64().unwrap_or(0.0),
            v["policy_steps_accepted"],
            v["policy_steps"],
            v["max_step_kl"].as_f64().unwrap_or(0.0),
            v["eval_return_mean"].as_f64().unwrap_or(f64::NAN),
            v["eval_episodes"]
        )
    }))
}

fn train_airl(args: TrainArgs) -> Result<Report> {
    use virl_agents::rl::airl::{AirlCheckpoint, AirlConfig, expert_demos, train_airl_from};
    use virl_agents::rl::policy::ActorCriticConfig;
    use virl_env::Env;
    use virl_env::pendulum::swing_up_expert;
    let (mut cfg, summary) = setup(&args, AirlConfig::validate)?;
    if let Some(g) = args.generator {
        cfg.generator = g.into();
    }
    // 60 expert episodes on seeds the evaluation never uses.
    let demos = expert_demos(&mut Pendulum::new(), |o| vec![swing_up_expert(o)], 60, 50_000)?;
    let device = virl_agents::nn::device(args.seed);
    let pb = progress_bar(args.timesteps as u64, "airl");
    let mut env = Pendulum::new();
    let start =
        ActorCriticConfig::new(env.observation_space().dim(), env.action_space().dim()).init_seeded(args.seed, &device);
    let checkpoints = args.out.join("checkpoints");
    let checkpoint = AirlCheckpoint { dir: &checkpoints, resume: args.resume };
    let (model, _disc, report) = train_airl_from(
        &mut env,
        &demos,
        &cfg,
        start,
        args.timesteps,
        args.seed,
        &device,
        Some(checkpoint),
        |d| pb.set_position(d as u64),
        |_, _, _| Ok(()),
    )?;
    pb.finish_and_clear();
    plot_returns(&args.out, "airl", cfg.rollout_steps(), &report.true_returns)?;
    let snap = model.snapshot()?;
    let episodes = 10;
    let eval = evaluate(&mut Pendulum::new(), &snap, episodes, 1000)?;
    let value = json!({
        "algo": "airl",
        "task": "pendulum",
        "seed": args.seed,
        "config": cfg,
        "demo_transitions": demos.states.len(),
        "timesteps": report.timesteps,
        "timesteps_per_second": report.timesteps_per_second,
        "disc_loss": report.disc_loss,
        "disc_accuracy": report.disc_accuracy,
        "generator": cfg.generator,
        "max_step_kl": report.step_kl.iter().copied().fold(0.0, f64::max),
        "eval_return_mean": eval,
        "eval_episodes": episodes,
    });
    write_atomic(&summary, &serde_json::to_vec_pretty(&value)?, Existing::Replace)?;
    Ok(Report::new(value, |v: &Value| {
        format!(
            "airl on pendulum: {} steps at {:.0} steps/s; last discriminator accuracy {:.2}; evaluation return {:.1} over {} episodes (true reward)",
            v["timesteps"],
            v["timesteps_per_second"].as_f64().unwrap_or(0.0),
            v["disc_accuracy"].as_array().and_then(|a| a.last()).and_then(Value::as_f64).unwrap_or(f64::NAN),
            v["eval_return_mean"].as_f64().unwrap_or(f64::NAN),
            v["eval_episodes"]
        )
    }))
}
