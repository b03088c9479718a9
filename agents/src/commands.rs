//! The `virl` subcommands. Each prints a human summary, or one JSON object with `--json`.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use serde_json::{Value, json};
use virl_robots::{Builtin, Robot};
use virl_scenes::demo::{CONTROL_PERIOD, PickPlace};
use virl_scenes::{EffectorMode, ObjectKind, Region, Scene, SceneKind, SceneSpec};

use crate::bench::{bench_scene, load_average, progress_bar};
use crate::inspect::inspect_rrd;
use crate::record::SceneRecorder;

/// virl: a simulation-first gym where robot arms learn manipulation by watching a human.
#[derive(Parser, Debug)]
#[command(name = "virl", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// List the built-in robots, or validate and describe a URDF file.
    Robots {
        /// A URDF file to validate and describe.
        #[arg(long)]
        urdf: Option<PathBuf>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// End-effector position of a robot at a joint configuration, in its base frame (m).
    Fk {
        /// A built-in robot (sawyer, lbr_iisy, human_arm) or a URDF file.
        robot: String,
        /// Joint values in rad, comma separated, in the robot's joint order.
        #[arg(long, allow_hyphen_values = true)]
        joints: String,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Simulate a scene with a scripted pick-and-place, optionally recording it for Rerun.
    Scene {
        /// The scene: onion or pour.
        scene: String,
        /// Simulated seconds.
        #[arg(long, default_value_t = 10.0, allow_negative_numbers = true)]
        seconds: f64,
        /// Random seed (object placement, blemishes, colours).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// A TOML file of scene keys, applied over the defaults.
        #[arg(long)]
        spec: Option<PathBuf>,
        /// Override a scene key: --set conveyor.speed=0.08 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Write a Rerun recording to this .rrd file.
        #[arg(long)]
        record: Option<PathBuf>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Run the environment checker (Gymnasium's env_checker checks, plus bad-action handling).
    CheckEnv {
        /// The task: onion or pour.
        task: String,
        /// hand (a free kinematic hand) or arm (the cobot through the DLS IK controller).
        #[arg(long, default_value = "hand")]
        mode: String,
        /// Override a scene key (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Record demonstrations of the simulated human (or validate a folder of them).
    Demos {
        /// The task: onion or pour.
        #[arg(long, required_unless_present_any = ["validate", "import"])]
        task: Option<String>,
        /// Number of episodes.
        #[arg(long, default_value_t = 10)]
        episodes: usize,
        /// Seed of the first episode (episode k uses seed + k).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output folder.
        #[arg(long, required_unless_present = "validate")]
        out: Option<PathBuf>,
        /// Override a scene key (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Demonstrator: 1 or 2.
        #[arg(long, default_value_t = 1)]
        subject: usize,
        /// Validate the demonstration folder DIR instead of recording.
        #[arg(long, value_name = "DIR")]
        validate: Option<PathBuf>,
        /// Also write a Rerun recording of each episode (episode_NNNN.rrd).
        #[arg(long)]
        record: bool,
        /// Import a real recording (format `virl-keypoints`, see the README) into --out.
        #[arg(long, value_name = "FILE")]
        import: Option<PathBuf>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Read an .rrd recording back and list its entities and timelines.
    Inspect {
        /// The recording.
        file: PathBuf,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Benchmark the scenes' physics with the arm moving (or, with `planners`, the planners).
    Bench {
        /// What else to benchmark.
        #[command(subcommand)]
        what: Option<BenchWhat>,
        /// Simulated seconds per scene.
        #[arg(long, default_value_t = 60.0)]
        sim_seconds: f64,
        /// Print one JSON object.
        #[arg(long, global = true)]
        json: bool,
    },
}

/// Benchmarks other than the scenes.
#[derive(Subcommand, Debug)]
pub enum BenchWhat {
    /// RRT-Connect and RRT on the queries of a chain-of-spheres problem file.
    Planners {
        /// The problem file (the format of the OMPL anchor's ompl_problem.json).
        #[arg(long)]
        problem: PathBuf,
        /// Number of queries to run (the first N of the file).
        #[arg(long)]
        queries: Option<usize>,
        /// Time limit per query, s.
        #[arg(long, default_value_t = 10.0)]
        time_limit: f64,
        /// Validity-checking resolution, fraction of the joint space's extent.
        #[arg(long, default_value_t = 0.01)]
        resolution: f64,
        /// Planner seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

/// Runs a parsed command.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Robots { urdf, json } => robots(urdf, json),
        Command::Fk { robot, joints, json } => fk(&robot, &joints, json),
        Command::Scene { scene, seconds, seed, spec, sets, record, json } => {
            run_scene(&scene, seconds, seed, spec, &sets, record, json)
        }
        Command::Inspect { file, json } => inspect(&file, json),
        Command::CheckEnv { task, mode, sets, json } => check_env_cmd(&task, &mode, &sets, json),
        Command::Demos { task, episodes, seed, out, sets, subject, validate, record, import, json } => {
            if let Some(file) = import {
                let Some(out) = out else { bail!("--import needs --out DIR") };
                let summary = virl_env::demos::import_to_dir(&file, &out)?;
                let value = serde_json::to_value(&summary)?;
                print(json, &value, || {
                    format!("imported {} steps from {} into {}", summary.steps, file.display(), out.display())
                });
                return Ok(());
            }
            demos_cmd(task, episodes, seed, out, &sets, subject, validate, record, json)
        }
        Command::Bench { what: None, sim_seconds, json } => bench(sim_seconds, json),
        Command::Bench {
            what: Some(BenchWhat::Planners { problem, queries, time_limit, resolution, seed }),
            json,
            ..
        } => crate::bench::bench_planners(&problem, queries, time_limit, resolution, seed, json),
    }
}

fn print(json_mode: bool, value: &Value, human: impl FnOnce() -> String) {
    if json_mode {
        println!("{value}");
    } else {
        println!("{}", human());
    }
}

fn describe(robot: &Robot) -> Value {
    let joints: Vec<Value> = robot
        .actuated_joints()
        .map(|j| {
            let l = j.limits.expect("limits");
            let finite = |v: f64| if v.is_finite() { json!(v) } else { Value::Null };
            json!({"name": j.name, "type": j.kind.as_str(), "lower": finite(l.lower), "upper": finite(l.upper),
                   "velocity": finite(l.velocity), "effort": finite(l.effort)})
        })
        .collect();
    json!({
        "name": robot.name(),
        "source": robot.source(),
        "dof": robot.dof(),
        "links": robot.links().len(),
        "base_link": robot.links()[robot.base_link()].name,
        "ee_link": robot.links()[robot.ee_link()].name,
        "joints": joints,
    })
}

fn describe_text(v: &Value) -> String {
    let mut s = format!(
        "{} ({} DoF, {} links, base {}, end effector {}) from {}\n",
        v["name"].as_str().unwrap_or(""),
        v["dof"],
        v["links"],
        v["base_link"].as_str().unwrap_or(""),
        v["ee_link"].as_str().unwrap_or(""),
        v["source"].as_str().unwrap_or("")
    );
    for j in v["joints"].as_array().into_iter().flatten() {
        s += &format!(
            "  {:<18} {:<10} [{}, {}] rad, {} rad/s, {} N·m\n",
            j["name"].as_str().unwrap_or(""),
            j["type"].as_str().unwrap_or(""),
            j["lower"],
            j["upper"],
            j["velocity"],
            j["effort"]
        );
    }
    s
}

fn robots(urdf: Option<PathBuf>, json_mode: bool) -> Result<()> {
    let robots: Vec<Robot> = match urdf {
        Some(path) => vec![Robot::from_file(&path)?],
        None => Builtin::ALL.iter().map(|&b| Robot::builtin(b)).collect(),
    };
    let described: Vec<Value> = robots.iter().map(describe).collect();
    let value = json!({"robots": described});
    print(json_mode, &value, || described.iter().map(describe_text).collect::<Vec<_>>().join("\n"));
    Ok(())
}

fn load_robot(name: &str) -> Result<Robot> {
    if name.ends_with(".urdf") || name.contains('/') { Ok(Robot::from_file(name)?) } else { Ok(Robot::by_name(name)?) }
}

/// Parses `a,b,c` into numbers, naming the bad item.
pub fn parse_joint_list(text: &str) -> Result<Vec<f64>> {
    text.split(',')
        .enumerate()
        .map(|(i, t)| {
            let t = t.trim();
            let v: f64 = t.parse().with_context(|| format!("--joints: item {} ('{t}') is not a number", i + 1))?;
            if !v.is_finite() {
                bail!("--joints: item {} ('{t}') is not finite", i + 1);
            }
            Ok(v)
        })
        .collect()
}

fn fk(robot: &str, joints: &str, json_mode: bool) -> Result<()> {
    let robot = load_robot(robot)?;
    let q = parse_joint_list(joints)?;
    let ee = robot.ee_in_base(&q)?;
    let within = robot.check_limits(&q);
    if let Err(e) = &within {
        eprintln!("warning: {e}");
    }
    let poses = robot.link_poses(&q)?;
    let base_from_ee = poses[robot.base_link()].inverse() * poses[robot.ee_link()];
    let r = base_from_ee.rotation.coords;
    let value = json!({
        "robot": robot.name(),
        "frame": robot.links()[robot.base_link()].name,
        "ee_link": robot.links()[robot.ee_link()].name,
        "joints": q,
        "ee": [ee.x, ee.y, ee.z],
        "rotation_xyzw": [r.x, r.y, r.z, r.w],
        "within_limits": within.is_ok(),
    });
    print(json_mode, &value, || {
        format!(
            "{} {} in {}: ({:.4}, {:.4}, {:.4}) m",
            robot.name(),
            robot.links()[robot.ee_link()].name,
            robot.links()[robot.base_link()].name,
            ee.x,
            ee.y,
            ee.z
        )
    });
    Ok(())
}

/// Builds a scene spec from defaults, an optional file and `--set` overrides.
pub fn build_spec(scene: &str, spec_file: Option<PathBuf>, sets: &[String]) -> Result<SceneSpec> {
    let kind = SceneKind::from_name(scene)?;
    let mut spec = SceneSpec::defaults(kind);
    if let Some(path) = spec_file {
        spec.apply_file(&path)?;
    }
    for s in sets {
        spec.apply_override(s)?;
    }
    Ok(spec)
}

fn run_scene(
    scene: &str,
    seconds: f64,
    seed: u64,
    spec_file: Option<PathBuf>,
    sets: &[String],
    record: Option<PathBuf>,
    json_mode: bool,
) -> Result<()> {
    if !(seconds.is_finite() && seconds > 0.0 && seconds <= 3600.0) {
        bail!("--seconds {seconds}: must be in (0, 3600]");
    }
    let spec = build_spec(scene, spec_file, sets)?;
    let mut sim = Scene::new(&spec, seed, EffectorMode::Arm)?;
    let mut script = PickPlace::new(&sim)?;
    let mut recorder = match &record {
        Some(path) => Some(SceneRecorder::create(path, &sim)?),
        None => None,
    };
    let record_every = ((1.0 / 30.0) / sim.dt()).round().max(1.0) as u64;
    let steps_per_tick = (CONTROL_PERIOD / sim.dt()).round().max(1.0) as u64;
    let total = (seconds / sim.dt()).round() as u64;
    let progress = progress_bar(total, "simulating");
    let mut events_logged = 0;
    if let Some(r) = recorder.as_mut() {
        r.log(&sim)?;
    }
    for i in 0..total {
        if i % steps_per_tick == 0 {
            script.tick(&mut sim)?;
        }
        sim.step()?;
        if let Some(r) = recorder.as_mut() {
            while events_logged < script.events.len() {
                r.event(&sim, &format!("phase: {:?}", script.events[events_logged].phase))?;
                events_logged += 1;
            }
            if sim.steps() % record_every == 0 {
                r.log(&sim)?;
            }
        }
        progress.inc(1);
    }
    progress.finish_and_clear();
    let recording = match recorder {
        Some(r) => Some(r.finish()?),
        None => None,
    };
    let objects: Vec<Value> = (0..sim.objects().len())
        .map(|i| {
            let o = &sim.objects()[i];
            let p = sim.object_pose(i).translation.vector;
            json!({"name": o.name, "kind": o.kind, "region": sim.region_of(i).name(), "position": [p.x, p.y, p.z]})
        })
        .collect();
    let target = script.object();
    let mut value = json!({
        "scene": spec.kind.name(),
        "seed": seed,
        "seconds": sim.time(),
        "steps": sim.steps(),
        "dt": sim.dt(),
        "state_hash": format!("{:016x}", sim.state_hash()),
        "object": sim.objects()[target].name,
        "grasped": script.grasped,
        "final_region": sim.region_of(target).name(),
        "phases": script.events,
        "objects": objects,
        "recording": recording.as_ref().map(|p| p.display().to_string()),
    });
    if spec.kind == SceneKind::Pour {
        let n = sim.particles().iter().filter(|p| p.bottle == target).count();
        value["liquid"] = json!({
            "particles": n,
            "in_blue_container": sim.particles_in(Region::BlueContainer),
            "in_black_container": sim.particles_in(Region::BlackContainer),
            "still_in_bottle": sim.particles_in_bottle(target),
        });
    }
    print(json_mode, &value, || {
        let kind = match sim.objects()[target].kind {
            ObjectKind::Onion { blemished: true, .. } => "blemished onion".to_string(),
            ObjectKind::Onion { blemished: false, .. } => "unblemished onion".to_string(),
            ObjectKind::Bottle { color } => format!("{color:?} bottle").to_lowercase(),
        };
        let mut s = format!(
            "{} scene, seed {seed}: {:.1} s simulated ({} steps). Picked {} ({kind}): grasped = {}, now in {}.",
            spec.kind,
            sim.time(),
            sim.steps(),
            sim.objects()[target].name,
            script.grasped,
            sim.region_of(target).name()
        );
        if let Some(l) = value.get("liquid") {
            s += &format!(
                "\nLiquid: {} of {} particles in the blue container, {} in the black one.",
                l["in_blue_container"], l["particles"], l["in_black_container"]
            );
        }
        s += &format!("\nstate hash {}", value["state_hash"].as_str().unwrap_or(""));
        if let Some(p) = &recording {
            s += &format!("\nrecording: {} (open with: rerun {})", p.display(), p.display());
        }
        s
    });
    Ok(())
}

fn check_env_cmd(task: &str, mode: &str, sets: &[String], json_mode: bool) -> Result<()> {
    let mode = match mode {
        "hand" => EffectorMode::Hand,
        "arm" => EffectorMode::Arm,
        other => bail!("--mode '{other}': expected hand or arm"),
    };
    let spec = build_spec(task, None, sets)?;
    let config = virl_env::TaskConfig::default();
    let steps = config.horizon + 5;
    let mut env = virl_env::TaskEnv::new(spec, mode, config)?;
    let report = virl_env::check_env(&mut env, steps);
    let value = serde_json::to_value(&report)?;
    print(json_mode, &value, || {
        let mut s = format!("{}: {}\n", report.env, if report.passed { "all checks passed" } else { "FAILED" });
        for c in &report.checks {
            s += &format!("  [{}] {}: {}\n", if c.passed { "ok" } else { "FAIL" }, c.name, c.detail);
        }
        s
    });
    if !report.passed {
        bail!("{}: {} check(s) failed", report.env, report.checks.iter().filter(|c| !c.passed).count());
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn demos_cmd(
    task: Option<String>,
    episodes: usize,
    seed: u64,
    out: Option<PathBuf>,
    sets: &[String],
    subject: usize,
    validate: Option<PathBuf>,
    record: bool,
    json_mode: bool,
) -> Result<()> {
    use virl_env::demos;
    let summary = match (validate, task, out) {
        (Some(dir), _, _) => demos::validate_dir(&dir)?,
        (None, Some(task), Some(out)) => {
            let subjects = virl_env::expert::subjects();
            let Some(who) = subject.checked_sub(1).and_then(|k| subjects.get(k)) else {
                bail!("--subject {subject}: expected 1 or 2");
            };
            if episodes == 0 || episodes > 10_000 {
                bail!("--episodes {episodes}: must be in 1..=10000");
            }
            let spec = build_spec(&task, None, sets)?;
            let pb = progress_bar(episodes as u64, "demos");
            let s = demos::write_demos(
                &spec,
                who,
                seed,
                episodes,
                &out,
                &virl_env::perception::NoiseModel::default(),
                |n| pb.set_position(n as u64),
            )?;
            pb.finish_and_clear();
            if record {
                for file in &s.files {
                    let demo = demos::read_demo(file)?;
                    crate::record::record_demo(&file.with_extension("rrd"), &demo)?;
                }
            }
            s
        }
        _ => bail!("give --task and --out to record, or --validate DIR"),
    };
    let value = serde_json::to_value(&summary)?;
    print(json_mode, &value, || {
        format!(
            "{} episodes, {} steps: expert success {:.0} %, keypoints missed {:.1} %, deprojection error {:.1} mm",
            summary.episodes,
            summary.steps,
            100.0 * summary.expert_success_rate,
            100.0 * summary.keypoint_miss_rate,
            1000.0 * summary.deprojection_error_m
        )
    });
    Ok(())
}

fn inspect(file: &std::path::Path, json_mode: bool) -> Result<()> {
    let summary = inspect_rrd(file)?;
    let value = serde_json::to_value(&summary)?;
    print(json_mode, &value, || {
        let mut s = format!("{}: {} messages, timelines {:?}\n", file.display(), summary.messages, summary.timelines);
        for (e, n) in &summary.entities {
            s += &format!("  {e}: {n} rows\n");
        }
        s
    });
    Ok(())
}

fn bench(sim_seconds: f64, json_mode: bool) -> Result<()> {
    if !(sim_seconds.is_finite() && sim_seconds > 0.0) {
        bail!("--sim-seconds {sim_seconds}: must be > 0");
    }
    let load_before = load_average();
    let mut out = serde_json::Map::new();
    for (key, kind) in [("onion_arm", SceneKind::Onion), ("pour_arm", SceneKind::Pour)] {
        let dt = SceneSpec::defaults(kind).get("physics.dt");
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
        let r = crate::bench::bench_env(kind, mode, sim_seconds, &pb)?;
        pb.finish_and_clear();
        out.insert(key.to_string(), serde_json::to_value(&r)?);
    }
    for (key, kind) in [("demos_onion", SceneKind::Onion), ("demos_pour", SceneKind::Pour)] {
        let pb = progress_bar(100, key);
        let r = crate::bench::bench_demos(kind, sim_seconds, &pb)?;
        pb.finish_and_clear();
        out.insert(key.to_string(), serde_json::to_value(&r)?);
    }
    out.insert(
        "machine".into(),
        json!({"nproc": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
               "loadavg_before": load_before, "loadavg_after": load_average()}),
    );
    let value = Value::Object(out);
    print(json_mode, &value, || {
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
    });
    Ok(())
}
