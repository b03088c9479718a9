//! `virl fk-data`, `virl train fk` and `virl bench ik`: the mapper's forward-kinematics network
//! and the IK through it.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use clap::{Args, ValueEnum};
use serde_json::{Value, json};
use virl_agents::mapper::bench::{bench_ik, targets};
use virl_agents::mapper::fk::{FkModel, FkTrainConfig, generate, read_data, train, write_data};
use virl_agents::mapper::ik::{FastIkConfig, GradientIkConfig};
use virl_env::fsio::Existing;

use crate::Report;
use crate::args::{progress_bar, read_config};

/// The mapped robots.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ArmName {
    /// Rethink Sawyer (onion sorting).
    Sawyer,
    /// KUKA LBR iisy (pouring).
    #[value(name = "lbr_iisy")]
    LbrIisy,
}

impl ArmName {
    fn name(self) -> &'static str {
        match self {
            ArmName::Sawyer => "sawyer",
            ArmName::LbrIisy => "lbr_iisy",
        }
    }
}

/// `virl fk-data`.
#[derive(Args, Debug)]
pub struct FkDataArgs {
    /// The robot.
    #[arg(long)]
    robot: ArmName,
    /// Samples to draw.
    #[arg(long, default_value_t = 200_000, allow_hyphen_values = true)]
    samples: usize,
    /// Seed of the joint values.
    #[arg(long, default_value_t = 0, allow_hyphen_values = true)]
    seed: u64,
    /// The file to write (JSON).
    #[arg(long)]
    out: PathBuf,
    /// Replace an existing file.
    #[arg(long)]
    force: bool,
}

/// Runs `virl fk-data`.
pub fn fk_data(args: FkDataArgs) -> Result<Report> {
    let existing = if args.force { Existing::Replace } else { Existing::Refuse };
    if !args.force && std::fs::symlink_metadata(&args.out).is_ok() {
        bail!("{}: already exists (pass --force to replace it)", args.out.display());
    }
    let pb = progress_bar(args.samples as u64, "fk-data");
    let data = generate(args.robot.name(), args.samples, args.seed, |d| pb.set_position(d as u64))?;
    pb.finish_and_clear();
    write_data(&args.out, &data, existing)?;
    let value = json!({"robot": data.robot, "samples": data.samples.len(), "seed": data.seed,
        "joints": data.joints, "link": data.link, "frame": data.frame, "out": args.out.display().to_string()});
    Ok(Report::new(value, |v: &Value| {
        format!(
            "{} FK samples of the {} ({} in the {} frame; joints {}) in {}",
            v["samples"],
            v["robot"].as_str().unwrap_or(""),
            v["link"].as_str().unwrap_or(""),
            v["frame"].as_str().unwrap_or(""),
            v["joints"]
                .as_array()
                .map(|a| a.iter().filter_map(|j| j.as_str()).collect::<Vec<_>>().join(", "))
                .unwrap_or_default(),
            v["out"].as_str().unwrap_or("")
        )
    }))
}

fn fk_summary(m: &FkModel, dir: &Path) -> Value {
    let f = &m.file;
    json!({"algo": "fk", "robot": f.robot, "joints": f.joints, "samples": f.test.samples * 10,
        "test": f.test, "validation": f.validation_error, "epochs": f.report.epochs, "best_epoch": f.report.best_epoch,
        "train_samples_per_second": f.report.train_samples_per_second, "seconds": f.report.seconds,
        "out": dir.display().to_string()})
}

/// Runs `virl train fk`.
pub fn train_fk(
    data: Option<PathBuf>,
    out: PathBuf,
    config: Option<PathBuf>,
    seed: u64,
    threads: Option<usize>,
    force: bool,
) -> Result<Report> {
    if let Some(k) = threads {
        virl_agents::nn::set_threads(k)?;
    }
    let Some(data_path) = data else { bail!("--data: fk learns from a file of `virl fk-data`") };
    if out.join("fk.json").exists() && !force {
        bail!("{}: holds a trained model; pass --force to replace it", out.display());
    }
    let cfg: FkTrainConfig = match &config {
        Some(p) => read_config(p)?,
        None => FkTrainConfig::default(),
    };
    cfg.validate()?;
    let data = read_data(&data_path)?;
    let device = virl_agents::nn::device(seed);
    let pb = progress_bar(cfg.max_epochs as u64, "train fk");
    let trained = train(&data, &data_path, &cfg, seed, &out, &device, |e, _t, v| {
        pb.set_position(e as u64);
        pb.set_message(format!("validation {v:.2e}"));
    })?;
    pb.finish_and_clear();
    let mut value = fk_summary(&trained.model, &trained.dir);
    value["samples"] = json!(data.samples.len());
    Ok(Report::new(value, |v: &Value| {
        let t = &v["test"];
        format!(
            "fk of the {}: {} epochs (best {}); held-out error mean {:.1} mm, p95 {:.1} mm, max {:.1} mm over {} samples; model in {}",
            v["robot"].as_str().unwrap_or(""),
            v["epochs"],
            v["best_epoch"],
            t["mean_mm"].as_f64().unwrap_or(f64::NAN),
            t["p95_mm"].as_f64().unwrap_or(f64::NAN),
            t["max_mm"].as_f64().unwrap_or(f64::NAN),
            t["samples"],
            v["out"].as_str().unwrap_or("")
        )
    }))
}

/// Options of `virl bench ik`.
#[derive(Args, Debug)]
pub struct BenchIkArgs {
    /// A folder with `sawyer/` and `lbr_iisy/` FK models (`virl train fk`); without it, each
    /// robot's network is trained first (setup, not measured).
    #[arg(long)]
    models: Option<PathBuf>,
    /// Targets per robot.
    #[arg(long, default_value_t = 120, allow_hyphen_values = true)]
    targets: usize,
    /// Joint-space paths the targets lie on (the fast IK warm-starts along a path).
    #[arg(long, default_value_t = 10, allow_hyphen_values = true)]
    paths: usize,
    /// Seed of the targets (and of the networks trained without --models).
    #[arg(long, default_value_t = 0, allow_hyphen_values = true)]
    seed: u64,
    /// FK samples per robot when training without --models.
    #[arg(long, default_value_t = 100_000, allow_hyphen_values = true)]
    samples: usize,
}

fn model_for(robot: &str, args: &BenchIkArgs, device: &burn::prelude::Device, scratch: &Path) -> Result<FkModel> {
    if let Some(dir) = &args.models {
        let m = FkModel::load(&dir.join(robot), device)?;
        return Ok(m);
    }
    let pb = progress_bar(args.samples as u64, &format!("{robot} data"));
    let data = generate(robot, args.samples, args.seed, |d| pb.set_position(d as u64))?;
    pb.finish_and_clear();
    let path = scratch.join(format!("{robot}_fk_data.json"));
    write_data(&path, &data, Existing::Replace)?;
    let cfg = FkTrainConfig::default();
    let pb = progress_bar(cfg.max_epochs as u64, &format!("{robot} fk"));
    let t = train(&data, &path, &cfg, args.seed, &scratch.join(robot), device, |e, _, _| pb.set_position(e as u64))?;
    pb.finish_and_clear();
    Ok(t.model)
}

/// Runs `virl bench ik`.
pub fn bench_ik_cmd(args: BenchIkArgs) -> Result<Report> {
    if args.targets == 0 || args.targets > 100_000 {
        bail!("--targets: {}: must be in 1..=100000", args.targets);
    }
    if args.paths == 0 || args.paths > args.targets {
        bail!("--paths: {}: must be in 1..=--targets ({})", args.paths, args.targets);
    }
    if args.models.is_none() && (args.samples < 1000 || args.samples > 5_000_000) {
        bail!("--samples: {}: must be in 1000..=5000000", args.samples);
    }
    if args.targets < 100 {
        crate::warn("fewer than 100 targets per robot");
    }
    let device = virl_agents::nn::device(args.seed);
    let scratch = tempfile_dir()?;
    let mut robots = serde_json::Map::new();
    for robot in ["sawyer", "lbr_iisy"] {
        let model = model_for(robot, &args, &device, scratch.path())?;
        let t = targets(&model, args.targets, args.paths, args.seed)?;
        let pb = progress_bar(2 * t.len() as u64, &format!("{robot} ik"));
        let r = bench_ik(&model, &t, &GradientIkConfig::default(), &FastIkConfig::default(), |d| {
            pb.set_position(d as u64)
        })?;
        pb.finish_and_clear();
        robots.insert(
            robot.into(),
            json!({"gradient_ik": r.gradient_ik, "fast_ik": r.fast_ik, "fk_test_error": model.file.test}),
        );
    }
    let load = virl_agents::bench::load_average();
    let value = json!({"robots": robots, "threads": 1, "load_average": load,
        "gradient_ik": robots["sawyer"]["gradient_ik"], "fast_ik": robots["sawyer"]["fast_ik"]});
    Ok(Report::new(value, |v: &Value| {
        let mut s = String::new();
        for robot in ["sawyer", "lbr_iisy"] {
            for m in ["gradient_ik", "fast_ik"] {
                let r = &v["robots"][robot][m];
                s += &format!(
                    "{robot} {m}: {:.2} µs/iteration, median {:.3} ms/target, {:.0} % within 1 cm (true FK; {:.0} % by the network alone), median {} iterations, true error median {:.2} mm, max {:.2} mm\n",
                    r["us_per_iteration"].as_f64().unwrap_or(f64::NAN),
                    r["ms_per_target_median"].as_f64().unwrap_or(f64::NAN),
                    100.0 * r["converged_fraction"].as_f64().unwrap_or(0.0),
                    100.0 * r["net_converged_fraction"].as_f64().unwrap_or(0.0),
                    r["iterations_median"],
                    r["true_error_mm_median"].as_f64().unwrap_or(f64::NAN),
                    r["true_error_mm_max"].as_f64().unwrap_or(f64::NAN),
                );
            }
        }
        s
    }))
}

/// A scratch folder removed when dropped.
struct ScratchDir(PathBuf);

impl ScratchDir {
    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for ScratchDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn tempfile_dir() -> Result<ScratchDir> {
    let dir = std::env::temp_dir().join(format!("virl-bench-ik-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| anyhow::anyhow!("{}: cannot create: {e}", dir.display()))?;
    Ok(ScratchDir(dir))
}

/// Runs `virl train human-ik`.
pub fn train_human_ik(args: crate::train::TrainArgs) -> Result<Report> {
    use virl_agents::mapper::human::{HumanIkConfig, train_human_ik};
    if let Some(k) = args.threads {
        virl_agents::nn::set_threads(k)?;
    }
    let Some(demos) = &args.demos else { bail!("--demos: human-ik learns from a demonstration folder") };
    if args.out.join("human_ik.json").exists() && !args.force {
        bail!("{}: holds a trained model; pass --force to replace it", args.out.display());
    }
    let cfg: HumanIkConfig = match &args.config {
        Some(p) => read_config(p)?,
        None => HumanIkConfig::default(),
    };
    cfg.validate()?;
    let device = virl_agents::nn::device(args.seed);
    let pb = progress_bar(cfg.max_epochs as u64, "human-ik");
    let m = train_human_ik(demos, &cfg, args.seed, &args.out, &device, |e, _, v| {
        pb.set_position(e as u64);
        pb.set_message(format!("validation {v:.2e}"));
    })?;
    pb.finish_and_clear();
    let f = &m.file;
    let value = json!({"algo": "human_ik", "demos": f.demos, "test_episodes": f.test_episodes.len(),
        "epochs": f.report.epochs, "best_epoch": f.report.best_epoch, "test": f.test, "angles_deg": f.angles_deg,
        "out": args.out.display().to_string()});
    Ok(Report::new(value, |v: &Value| {
        let mut s = format!(
            "human IK: {} epochs (best {}), {} test episodes; held-out error (mean / p95 mm, against the perceived keypoints | the true ones):\n",
            v["epochs"], v["best_epoch"], v["test_episodes"]
        );
        for (k, name) in ["hip", "shoulder", "elbow"].iter().enumerate() {
            let (p, t) = (&v["test"]["perceived"][k], &v["test"]["truth"][k]);
            s += &format!(
                "  {name:<9} {:.1} / {:.1} | {:.1} / {:.1}\n",
                p["mean_mm"].as_f64().unwrap_or(f64::NAN),
                p["p95_mm"].as_f64().unwrap_or(f64::NAN),
                t["mean_mm"].as_f64().unwrap_or(f64::NAN),
                t["p95_mm"].as_f64().unwrap_or(f64::NAN)
            );
        }
        if let Some(a) = v["angles_deg"].as_object() {
            for (name, q) in a {
                s += &format!("  {name:<19} 5/50/95 %: {q}°\n");
            }
        }
        s += &format!("model in {}", v["out"].as_str().unwrap_or(""));
        s
    }))
}

/// Arm controllers `virl rollout` runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ControllerName {
    /// The neuro-symbolic mapper (needs --fk; --human-ik for the human-like θ0).
    Mapper,
    /// RRT in the workspace, the joints from the full-chain IK (the paper's onion baseline).
    Rrt,
    /// RRT-Connect in joint space (the paper's pouring baseline, MoveIt's default).
    RrtConnect,
    /// Damped least squares on the full chain (the environments' default).
    Dls,
}

/// How the planning baselines follow the actor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PlanningName {
    /// A plan towards every step's target (the straight joint motion when it is free).
    Step,
    /// One plan per sub-task goal (each of the expert's reaches), executed whole: the paper's
    /// set-up. A learned policy gives no goals: per step.
    Subtask,
}

/// How the planning baselines time a sub-task's path (`--planning subtask`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PlannerLimits {
    /// The URDF's velocity limits, no acceleration limit: the hardware's full speed.
    Urdf,
    /// The robot's MoveIt limits (velocity and acceleration, robots/planning/), each segment
    /// from rest to rest, as MoveIt executes a plan.
    Moveit,
}

/// Where a learned policy sees the tool in arm mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PolicySees {
    /// Where the arm has it (the observation as it is).
    Tool,
    /// Where it was sent: the set-point its actions move, as they moved the demonstrator's hand.
    Sent,
}

/// `virl rollout`.
#[derive(Args, Debug)]
pub struct RolloutArgs {
    /// The task.
    #[arg(long)]
    task: crate::args::Task,
    /// The arm controller(s), comma separated.
    #[arg(long, value_delimiter = ',', default_value = "mapper,dls")]
    controller: Vec<ControllerName>,
    /// How RRT and RRT-Connect follow the actor.
    #[arg(long, value_enum, default_value = "step")]
    planning: PlanningName,
    /// How RRT and RRT-Connect time a sub-task's path (with `--planning subtask`).
    #[arg(long, value_enum, default_value = "urdf")]
    planner_limits: PlannerLimits,
    /// The share of those limits a sub-task motion uses (MoveIt's velocity and acceleration
    /// scaling factors), in (0, 1].
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    planner_speed: f64,
    /// Episodes per controller.
    #[arg(long, default_value_t = 5, allow_hyphen_values = true)]
    episodes: usize,
    /// Seed of the first episode.
    #[arg(long, default_value_t = 1000, allow_hyphen_values = true)]
    seed: u64,
    /// The robot's FK network folder (`virl train fk`), for the mapper.
    #[arg(long)]
    fk: Option<PathBuf>,
    /// A human-IK network folder (`virl train human-ik`), for the mapper's θ0.
    #[arg(long)]
    human_ik: Option<PathBuf>,
    /// A learned policy's folder (`virl train bc|airl|birl`) to act instead of the simulated expert.
    #[arg(long)]
    policy: Option<PathBuf>,
    /// Where the policy sees the tool: where the arm has it, or where it was sent.
    #[arg(long, value_enum, default_value_t = PolicySees::Tool)]
    policy_sees: PolicySees,
    /// A step lasts up to this many more control periods (100 ms) while the arm has not
    /// finished the motion commanded, so the arm carries out each displacement before the next
    /// action (the belt goes on meanwhile; the metrics count the time). 0: every step 100 ms.
    #[arg(long, default_value_t = 0)]
    arm_settle: usize,
    /// Write each controller's first episode to a Rerun recording: FILE itself for one
    /// controller, FILE's stem + `-<controller>.rrd` beside it for several, each scene then
    /// under `world/<stem>-<controller>`, the controllers 2 m apart along x (a learned policy's
    /// 2.5 m along −y from the expert's), so the files opened together (`rerun STEM-*.rrd`)
    /// play side by side in one recording.
    #[arg(long, value_name = "FILE.rrd")]
    record: Option<PathBuf>,
    /// Draw each controller's first episode's joint angles over time into this PNG (one chart
    /// per controller), beside the human's arm angles in the same episode (hand mode).
    #[arg(long, value_name = "FILE.png")]
    plot: Option<PathBuf>,
    /// Replace an existing recording or plot.
    #[arg(long)]
    force: bool,
    /// Scene settings.
    #[command(flatten)]
    scene: crate::args::SceneSettings,
}

/// Runs `virl rollout`.
pub fn rollout_cmd(args: RolloutArgs) -> Result<Report> {
    use virl_agents::mapper::controller::MapperController;
    use virl_agents::mapper::human::HumanIk;
    use virl_agents::mapper::rollout::rollout_with;
    let kind: virl_scenes::SceneKind = args.task.into();
    let mut recordings: Vec<String> = Vec::new();
    let mut charts: Vec<virl_agents::plot::Panel> = Vec::new();
    if let Some(p) = &args.plot
        && !args.force
        && std::fs::symlink_metadata(p).is_ok()
    {
        bail!("--plot: {}: already exists (pass --force to replace it)", p.display());
    }
    let spec = args.scene.build(kind)?;
    let device = virl_agents::nn::device(0);
    let policy = match &args.policy {
        Some(dir) => {
            let loaded = virl_agents::rl::load_policy(dir, &device)?;
            if loaded.task != kind.name() {
                bail!("--policy: {}: a policy for the {} task, not {}", dir.display(), loaded.task, kind.name());
            }
            Some(loaded.policy)
        }
        None => None,
    };
    let actor = match &policy {
        Some(p) if args.policy_sees == PolicySees::Sent => virl_agents::mapper::rollout::Actor::PolicySent(p.as_ref()),
        Some(p) => virl_agents::mapper::rollout::Actor::Policy(p.as_ref()),
        None => virl_agents::mapper::rollout::Actor::Expert,
    };
    let human_row = args.record.is_some() && args.controller.len() > 1 && args.policy.is_none();
    let human_path = args.record.as_ref().filter(|_| human_row).map(|f| {
        let stem = f.file_stem().map_or("rollout".into(), |s| s.to_string_lossy().into_owned());
        (f.with_file_name(format!("{stem}-human.rrd")), format!("{stem}-human"))
    });
    if let Some((h, _)) = &human_path
        && !args.force
        && std::fs::symlink_metadata(h).is_ok()
    {
        bail!("--record: {}: already exists (pass --force to replace it)", h.display());
    }
    // Every controller is set up first (any error before a rollout starts), then the
    // controllers run their episodes side by side on the CPU's threads: each controller's
    // episodes are its own, so the numbers are the same whatever the thread count.
    let mut runs = Vec::with_capacity(args.controller.len());
    for (k, c) in args.controller.iter().enumerate() {
        let (name, controller): (&str, Box<dyn virl_env::ArmController + Send>) = match c {
            ControllerName::Dls => ("dls", Box::new(virl_env::DlsIkController::default())),
            ControllerName::Rrt | ControllerName::RrtConnect => {
                use virl_agents::planning::controller::{Execution, PlannerController, PlannerKind, Timing};
                let k = if *c == ControllerName::Rrt { PlannerKind::Rrt } else { PlannerKind::RrtConnect };
                let execution = match args.planning {
                    PlanningName::Subtask => Execution::SubTask,
                    PlanningName::Step => Execution::PerStep,
                };
                let timing = match args.planner_limits {
                    PlannerLimits::Moveit => Timing::Moveit,
                    PlannerLimits::Urdf => Timing::Urdf,
                };
                (
                    k.name(),
                    Box::new(
                        PlannerController::new(k, &spec, args.seed)?
                            .with_execution(execution)
                            .with_timing(timing)?
                            .with_speed(args.planner_speed)?,
                    ),
                )
            }
            ControllerName::Mapper => {
                let Some(fk_dir) = &args.fk else {
                    bail!("--fk: the mapper needs the robot's FK network (virl train fk)")
                };
                let fk = FkModel::load(fk_dir, &device)?;
                let robot = virl_scenes::scene_robot(kind).name();
                if fk.robot.name() != robot {
                    bail!(
                        "--fk: {}: a network of the {}, but the {} task runs the {robot}",
                        fk_dir.display(),
                        fk.robot.name(),
                        kind.name()
                    );
                }
                let human = match &args.human_ik {
                    Some(d) => {
                        let h = HumanIk::load(d, &device)?;
                        let off = h.file.hand_offset;
                        Some((h, off))
                    }
                    None => None,
                };
                ("mapper", Box::new(MapperController::new(fk, human)))
            }
        };
        let pb = progress_bar(args.episodes as u64, &format!("{name} rollouts"));
        let record = args.record.as_ref().map(|f| {
            if args.controller.len() == 1 {
                f.clone()
            } else {
                let stem = f.file_stem().map_or("rollout".into(), |s| s.to_string_lossy().into_owned());
                f.with_file_name(format!("{stem}-{name}.rrd"))
            }
        });
        if let Some(r) = &record
            && !args.force
            && std::fs::symlink_metadata(r).is_ok()
        {
            bail!("--record: {}: already exists (pass --force to replace it)", r.display());
        }
        let placement = (args.controller.len() > 1).then(|| {
            let stem =
                args.record.as_ref().and_then(|f| f.file_stem()).map_or("rollout".into(), |s| s.to_string_lossy());
            let y = if args.policy.is_some() { -2.5 } else { 0.0 };
            virl_agents::record::Placement { name: format!("{stem}-{name}"), offset: [2.0 * k as f64, y, 0.0] }
        });
        runs.push((name, controller, pb, record, placement));
    }
    let results: Vec<Result<_>> = {
        use rayon::prelude::*;
        runs.into_par_iter()
            .map(|(name, controller, pb, record, placement)| {
                let m = rollout_with(
                    &spec,
                    controller,
                    &actor,
                    args.episodes,
                    args.seed,
                    record.as_deref().map(|r| (r, placement.as_ref())),
                    args.arm_settle,
                    |d| pb.set_position(d as u64),
                )?;
                pb.finish_and_clear();
                Ok((name, record, m))
            })
            .collect()
    };
    let mut out = serde_json::Map::new();
    let mut human = None;
    for result in results {
        let (name, record, m) = result?;
        human.get_or_insert(m.human);
        if let Some(r) = &record {
            recordings.push(r.display().to_string());
        }
        let names = virl_robots::Robot::builtin(virl_scenes::scene_robot(kind))
            .actuated_joints()
            .map(|j| j.name.clone())
            .collect::<Vec<_>>();
        charts.push(virl_agents::plot::Panel {
            title: name.to_string(),
            series: names
                .iter()
                .enumerate()
                .map(|(k, j)| (j.clone(), m.first_episode.iter().map(|(t, q)| (*t, q[k].to_degrees())).collect()))
                .collect(),
        });
        out.insert(name.into(), serde_json::to_value(&m)?);
    }
    // The human demonstrating the first episode (subject 1, the scene and seed the arms replay).
    let demo = if args.plot.is_some() || human_row {
        Some(virl_env::demos::record_episode(
            &spec,
            &virl_env::expert::subjects()[0],
            args.seed,
            &virl_env::perception::NoiseModel::default(),
            virl_env::demos::DEMO_HORIZON,
        )?)
    } else {
        None
    };
    if let (Some((path, name)), Some(demo)) = (&human_path, &demo) {
        // Beside the arms, 2 m before the first: `rerun FILE-*.rrd` plays the human and every
        // controller in one scene.
        let existing = if args.force { virl_env::fsio::Existing::Replace } else { virl_env::fsio::Existing::Refuse };
        let placement = virl_agents::record::Placement { name: name.clone(), offset: [-2.0, 0.0, 0.0] };
        virl_agents::record::record_demo_placed(path, demo, existing, Some(&placement))?;
        recordings.push(path.display().to_string());
    }
    if let (Some(p), Some(demo)) = (&args.plot, &demo) {
        // The human's arm angles in the same episode (hand mode, the true keypoints), first.
        let mut human: Vec<(String, Vec<(f64, f64)>)> =
            virl_robots::symbolic::HumanAngle::ALL.iter().map(|a| (a.name().to_string(), Vec::new())).collect();
        for st in &demo.steps {
            if let Some([_, sh, el, wr, ix, th]) = st.keypoints_true {
                let hand = [(ix[0] + th[0]) / 2.0, (ix[1] + th[1]) / 2.0, (ix[2] + th[2]) / 2.0];
                let a = virl_agents::mapper::human::human_angles(&sh, &el, &wr, &hand);
                for (k, v) in a.iter().enumerate() {
                    human[k].1.push((st.t, v.to_degrees()));
                }
            }
        }
        charts.insert(0, virl_agents::plot::Panel { title: "human (arm angles)".into(), series: human });
        if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .map_err(|e| anyhow::anyhow!("--plot: {}: cannot create: {e}", dir.display()))?;
        }
        let tmp = virl_agents::plot::temp_png(p);
        virl_agents::plot::panels(&tmp, &charts, "time (s)", "joint angle (°)", 640)?;
        std::fs::rename(&tmp, p).map_err(|e| anyhow::anyhow!("--plot: {}: {e}", p.display()))?;
    }
    let value = json!({"task": kind.name(), "plot": args.plot.as_ref().map(|p| p.display().to_string()), "policy": args.policy.as_ref().map_or("expert".to_string(), |p| p.display().to_string()), "episodes": args.episodes, "seed": args.seed, "arm_settle": args.arm_settle, "controllers": out, "human": human, "recordings": recordings});
    Ok(Report::new(value, |v: &Value| {
        let mut s = format!(
            "{} in arm mode, {} acting, {} episodes from seed {}:\n",
            v["task"].as_str().unwrap_or(""),
            match v["policy"].as_str() {
                Some("expert") | None => "the expert".to_string(),
                Some(p) => format!("the policy {p}"),
            },
            v["episodes"],
            v["seed"]
        );
        if let Some(cs) = v["controllers"].as_object() {
            for (name, m) in cs {
                let ms = |k: &str| match (m[k]["mean"].as_f64(), m[k]["std"].as_f64()) {
                    (Some(a), Some(b)) if a.is_finite() => format!("{a:.2} ± {b:.2}"),
                    _ => "–".to_string(),
                };
                s += &format!(
                    "  {name:<11} per object: time {} s, jerkiness {}°, displacement {} m, SPARC {}, LDLJ {}, DTW {} m; {} of {} objects dealt with, {} right ({:.1} %); episodes succeeding {:.0} %{}\n",
                    ms("time_s"),
                    ms("jerkiness_deg"),
                    ms("displacement_m"),
                    ms("sparc"),
                    ms("ldlj"),
                    ms("dtw_m"),
                    m["objects"],
                    m["objects_total"],
                    m["objects_right"],
                    100.0 * m["sorting_success"].as_f64().unwrap_or(0.0),
                    100.0 * m["success_rate"].as_f64().unwrap_or(0.0),
                    m["liquid_right_fraction"]
                        .as_f64()
                        .map_or(String::new(), |l| format!(", liquid right {:.0} %", 100.0 * l))
                );
            }
        }
        let h = &v["human"];
        if let (Some(t), Some(d)) = (h["time_s"]["mean"].as_f64(), h["displacement_m"]["mean"].as_f64()) {
            s += &format!(
                "  the human, in hand mode on the same seeds, per object: time {t:.2} s, hand path {d:.2} m; {} objects dealt with\n",
                h["objects"]
            );
        }
        if let Some(rs) = v["recordings"].as_array() {
            for r in rs.iter().filter_map(|r| r.as_str()) {
                s += &format!("recording: {r} (open with: rerun {r})\n");
            }
        }
        s
    }))
}
