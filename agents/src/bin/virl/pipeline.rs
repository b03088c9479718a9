//! `virl pipeline`: demonstrations → in-fill → imitation → the mapper's networks → arm rollouts
//! against the baseline → a run folder with `report.md`, `metrics.json`, the models, the
//! figures the stages draw and Rerun recordings.
//!
//! Each stage runs the same command a user would (`virl demos`, `virl infill train`, …, parsed
//! and checked as on the command line) and leaves `stages/<stage>.json` (its report and wall
//! time, written beside and renamed) when it is done; a run started again on the same folder
//! skips the stages that have one, so an interrupted run continues from the last finished stage.
//!
//! The imitation stage trains behaviour cloning (the policy the arm rollouts use), MAP-BIRL and
//! AIRL (its generator started from one cloned network), each scored by LBA on the held-out
//! folders; the rollouts' per-object tables use the simulated expert's actions (the same
//! stream for every controller) and, beside them, the cloned policy's.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use serde_json::{Value, json};
use virl_env::fsio::{Existing, write_atomic};

use virl_agents::infill::run::RunConfig;

use crate::Report;

/// The corrective noise of the onion pipeline's cloning, m (docs/learning.md, `corrective_noise`: across
/// four sets of ten networks it completes 88 % of the held-out episodes in hand mode against
/// 80 %, at 5 points less LBA on new seeds and 10 on the other subject).
const ONION_CORRECTIVE_NOISE_M: f64 = 0.003;

/// The corrective noise of the pouring pipeline's cloning, m (docs/learning.md, *A learned
/// inverse of perception*: cloned on the inverse model's labels, the seed-0 run's ten networks
/// complete 33 % / 40 % of the held-out episodes in hand mode without it, 100 % / 100 % with
/// 3 mm or 5 mm, at LBA 71.0 / 53.2 % and 67.4 / 49.9 %; chosen on those held-out folders, and
/// checked on the seed-1 run from scratch).
const POUR_CORRECTIVE_NOISE_M: f64 = 0.003;

/// The onion pipeline's training demonstrations also hold half as many episodes again with the
/// belt at this speed, m/s (the scene's default is 0.05), seeds from S + [`ONION_FAST_SEED`]
/// (docs/pipeline.md: the arm, slower than the hand, reaches the last onion further down
/// the belt than the demonstrator did; with these episodes the cloned policy of the seed-0 run
/// from scratch completes 80–97 % of five sets of 30 arm-mode episodes, 86.7 % in all, against
/// 43–83 % for networks cloned without them).
const ONION_FAST_BELT_MPS: f64 = 0.06;
/// The seed offset of the onion pipeline's faster-belt training episodes.
const ONION_FAST_SEED: u64 = 300;

/// Frames a side the pipeline's offline keypoint in-fill sees (`infill.offline_window`; the
/// command's default is 20). The pipeline scores its demonstrations on a subject never trained
/// on, where 10 frames fill better than 20 (docs/perception.md, `virl infill train`: on a held-out subject
/// 10 frames are ahead on 8 of the 9 axes, by 11–29 %; 20 are ahead on new episodes of the
/// trained subject), and the network costs half as much. The policy's state is the hand and
/// the objects, which that network does not fill.
const PIPELINE_OFFLINE_WINDOW: usize = 10;

/// The pipeline's cloned networks (docs/learning.md, `ensemble`: one onion network's completion depends
/// on its seed from 13 % to 70 %; on pouring ten networks put 95 % of the liquid right through
/// the mapper on five sets of ten arm episodes, one 68–83 %).
const ENSEMBLE: usize = 10;
/// How the onion pipeline's networks act together (docs/learning.md, `ensemble_vote`): by the median of
/// their actions on each axis. Through the mapper the networks of the onion runs of seeds 0
/// and 2 complete 92.0 and 93.3 % of ten sets of 30 arm episodes each by their median, 85.0 and
/// 87.3 % by their mean; in hand mode and on LBA the two are level. The pouring pipeline's act
/// by their mean: over two runs' twelve sets of ten arm episodes the median completes as many
/// (70 of 120 against 71) and pours less of the liquid right on one run (82.9–95.8 % a set
/// against 95.2–96.9 %).
const ONION_ENSEMBLE_VOTE: &str = "median";
/// The onion pipeline's policy sees the object of interest relative to the hand
/// (`relative_object`; docs/learning.md): on the seed-0 run's folders, ten networks of seeds
/// 0, 10 and 20 complete 93–100 % of four held-out sets of 30 episodes in hand mode (60–100 %
/// with the object in the world), at the same LBA. Not on pouring, where both complete every
/// held-out episode and LBA on the other subject is 2 points lower with it; nor for AIRL's
/// cloned start, one network, which with it completed 73.3 / 56.7 % (seed 0) and 53.3 / 40.0 %
/// (seed 1) of the held-out episodes in hand mode against 86.7 / 73.3 % and 73.3 / 70.0 %.
const ONION_RELATIVE_OBJECT: bool = true;
/// The cloned onion policy's arm rollouts: a step lasts up to this many control periods more
/// while the arm has not finished the motion commanded (`virl rollout --arm-settle`): the
/// policy, cloned from a hand that went where it was sent, decides again only once the arm got
/// there (docs/mapper.md: with it the mapper completes 53–67 % of two sets of 30 episodes instead of
/// none). Not on pouring, where it lowers the mapper's (4 → 0 of 10 episodes), nor for the
/// expert, a feedback controller that redoes what the arm did not do.
const ONION_POLICY_ARM_SETTLE: usize = 3;

/// The share of the iisy's velocity limits the pouring baseline moves at when it plans each
/// sub-task whole: at full speed it throws the liquid out of the bottle on the way (chosen
/// among 1, 0.5 and 0.35 on seeds 1000–2009; docs/mapper.md, arm rollouts).
const SUBTASK_POUR_SPEED: f64 = 0.35;

/// `virl pipeline`.
#[derive(Args, Debug)]
pub struct PipelineArgs {
    /// The task.
    #[arg(long)]
    task: crate::args::Task,
    /// Small budgets everywhere (about two minutes): 12 training episodes, quick in-fill and FK
    /// networks, 3 rollout episodes per controller.
    #[arg(long)]
    quick: bool,
    /// Seed of every stage (demonstrations, splits, networks, rollouts derive theirs from it).
    #[arg(long, default_value_t = 0, allow_hyphen_values = true)]
    seed: u64,
    /// The run folder (default `runs/<task>` or `runs/<task>-quick`).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// The budgets of a run.
struct Budget {
    quick: bool,
    train_episodes: usize,
    test_episodes: usize,
    fk_samples: usize,
    fk_epochs: usize,
    bc_epochs: usize,
    birl_passes: usize,
    /// AIRL's environment steps on onions and on pouring (whose hand-mode steps, the liquid
    /// simulated, cost about ten times an onion's).
    airl_timesteps: [usize; 2],
    rollout_episodes: usize,
}

impl Budget {
    fn of(quick: bool) -> Budget {
        if quick {
            Budget {
                quick,
                train_episodes: 12,
                test_episodes: 4,
                fk_samples: 30_000,
                fk_epochs: 25,
                bc_epochs: 40,
                birl_passes: 2,
                airl_timesteps: [4096, 4096],
                rollout_episodes: 3,
            }
        } else {
            Budget {
                quick,
                train_episodes: 120,
                test_episodes: 30,
                fk_samples: 200_000,
                fk_epochs: 300,
                bc_epochs: 200,
                birl_passes: 8,
                airl_timesteps: [61_440, 20_480],
                rollout_episodes: 10,
            }
        }
    }
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// How a stage's commands run.
#[derive(Clone, Copy)]
enum Order {
    /// One after the other (each reads what the one before wrote).
    InTurn,
    /// Side by side, each on its own thread (commands that share no output); the reports stay
    /// in the commands' order.
    SideBySide,
}

/// A stage's wall time: its own, s, each command's, s, and whether an earlier run of the
/// pipeline did it (a run continued from its last finished stage).
struct StageWall {
    name: String,
    wall: f64,
    commands: Vec<(String, f64)>,
    earlier: bool,
}

/// A command line's name in the report: its words before the first option (`infill train`),
/// and `--replay`, which makes `demos` another job.
fn command_name(c: &[String]) -> String {
    let mut words: Vec<&str> = c.iter().map(String::as_str).take_while(|w| !w.starts_with('-')).collect();
    if c.iter().any(|w| w == "--replay") {
        words.push("--replay");
    }
    words.join(" ")
}

/// Each command line's name ([`command_name`]) beside its wall time, s.
fn timed(commands: &[Vec<String>], secs: impl IntoIterator<Item = f64>) -> Vec<(String, f64)> {
    commands.iter().zip(secs).map(|(c, s)| (command_name(c), s)).collect()
}

/// One stage (the `k`th of `n`): runs `commands` (each a `virl` command line, without `virl`)
/// unless its marker exists, for as many commands, and is no older than those of the stages it
/// follows, `walls` (a stage run again, say with other commands, makes the ones after it run
/// again too, as `make` would); returns the reports, one per command.
fn stage(
    out: &Path,
    name: &str,
    (k, n): (usize, usize),
    commands: &[Vec<String>],
    order: Order,
    walls: &mut Vec<StageWall>,
) -> Result<Vec<Value>> {
    let marker = out.join("stages").join(format!("{name}.json"));
    let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    let after_previous = walls.iter().all(|previous| {
        let previous = out.join("stages").join(format!("{}.json", previous.name));
        matches!((modified(&marker), modified(&previous)), (Some(a), Some(b)) if a >= b)
    });
    if after_previous
        && let Ok(text) = std::fs::read_to_string(&marker)
        && let Ok(v) = serde_json::from_str::<Value>(&text)
        && let (Some(reports), Some(wall)) = (v["reports"].as_array(), v["wall_s"].as_f64())
        && reports.len() == commands.len()
    {
        say(&format!("stage {k}/{n} {name}: done before ({})", marker.display()));
        // (a marker written before the commands were timed one by one has no `commands_wall_s`)
        let secs = v["commands_wall_s"].as_array().map_or(Vec::new(), |a| a.iter().filter_map(Value::as_f64).collect());
        walls.push(StageWall { name: name.to_string(), wall, commands: timed(commands, secs), earlier: true });
        return Ok(reports.clone());
    }
    say(&format!("stage {k}/{n} {name}"));
    let t = Instant::now();
    // Each command's report and its own wall time, s.
    let run = |c: &Vec<String>| {
        let t = Instant::now();
        let r = crate::run_line(c).with_context(|| format!("stage {name}: virl {}", c.join(" ")))?;
        Ok::<_, anyhow::Error>((r, t.elapsed().as_secs_f64()))
    };
    let mut reports = Vec::new();
    let mut commands_s = Vec::new();
    match order {
        Order::InTurn => {
            for c in commands {
                let (r, s) = run(c)?;
                reports.push(r);
                commands_s.push(s);
                if virl_env::fsio::interrupted() {
                    bail!("stage {name}: interrupted");
                }
            }
        }
        Order::SideBySide => {
            // The first command to fail stops the others; its error is the one reported.
            let first_failed = std::sync::OnceLock::new();
            let mut results: Vec<Result<(Value, f64)>> = std::thread::scope(|scope| {
                let handles: Vec<_> = commands
                    .iter()
                    .enumerate()
                    .map(|(i, c)| {
                        let first_failed = &first_failed;
                        scope.spawn(move || {
                            let r = run(c);
                            if r.is_err() && first_failed.set(i).is_ok() {
                                virl_env::fsio::request_stop();
                            }
                            r
                        })
                    })
                    .collect();
                handles.into_iter().map(|h| h.join().unwrap_or_else(|_| bail!("stage {name}: panicked"))).collect()
            });
            if let Some(&i) = first_failed.get()
                && let Err(e) = results.swap_remove(i)
            {
                return Err(e);
            }
            for r in results {
                let (r, s) = r?;
                reports.push(r);
                commands_s.push(s);
            }
        }
    }
    let wall = t.elapsed().as_secs_f64();
    let text = serde_json::to_vec_pretty(
        &json!({"stage": name, "wall_s": wall, "commands": commands, "commands_wall_s": commands_s, "reports": reports}),
    )?;
    walls.push(StageWall { name: name.to_string(), wall, commands: timed(commands, commands_s), earlier: false });
    std::fs::create_dir_all(out.join("stages"))
        .with_context(|| format!("{}: cannot create", out.join("stages").display()))?;
    write_atomic(&marker, &text, Existing::Replace)?;
    Ok(reports)
}

/// A line on stderr, above any progress bars showing.
fn say(text: &str) {
    virl_agents::bench::bars().suspend(|| eprintln!("{text}"));
}

fn line(parts: &[&str]) -> Vec<String> {
    parts.iter().map(|p| p.to_string()).collect()
}

/// Runs `virl pipeline`.
pub fn pipeline(args: PipelineArgs) -> Result<Report> {
    let start = Instant::now();
    let kind: virl_scenes::SceneKind = args.task.into();
    let task = kind.name();
    let b = Budget::of(args.quick);
    let out = args.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(if args.quick { format!("{task}-quick") } else { task.to_string() })
    });
    std::fs::create_dir_all(&out).with_context(|| format!("{}: cannot create the run folder", out.display()))?;
    let seed = args.seed;
    let (robot, baseline) = match kind {
        virl_scenes::SceneKind::Onion => ("sawyer", "rrt"),
        virl_scenes::SceneKind::Pour => ("lbr_iisy", "rrt-connect"),
    };
    let d = |p: &str| out.join(p);
    let n = 7;
    let mut walls = Vec::new();
    let num = |v: usize| v.to_string();
    let seed_plus = |k: u64| seed.wrapping_add(k).to_string();

    // 1. Demonstrations: subject 1 for training (on onions also on a faster belt); new seeds
    // of subject 1 and subject 2 held out. `record`: `virl demos` of `episodes` from seed
    // S + `from` into `folder`, with `extra` options.
    let record = |episodes: usize, from: u64, folder: &str, extra: &[&str]| {
        let (episodes, from, folder) = (num(episodes), seed_plus(from), s(&d(folder)));
        let mut l = line(&["demos", "--task", task, "--episodes", &episodes, "--seed", &from, "--out", &folder]);
        l.extend(extra.iter().map(|e| e.to_string()));
        l.push("--json".to_string());
        l
    };
    let mut demo_lines = vec![
        record(b.train_episodes, 0, "demos/train", &["--force"]),
        record(b.test_episodes, 10_000, "demos/test", &["--force"]),
        record(b.test_episodes, 20_000, "demos/subject2", &["--subject", "2", "--force"]),
    ];
    if kind == virl_scenes::SceneKind::Onion {
        let fast_belt = format!("conveyor.speed={ONION_FAST_BELT_MPS}");
        demo_lines.push(record(
            b.train_episodes / 2,
            ONION_FAST_SEED,
            "demos/train",
            &["--set", &fast_belt, "--append"],
        ));
    }
    let demos = stage(&out, "demos", (1, n), &demo_lines, Order::InTurn, &mut walls)?;

    // 4. The mapper's FK network needs only the robot, and trains on one thread: it runs beside
    // stages 2 and 3, which leave a core free for much of their time.
    std::fs::create_dir_all(d("models")).with_context(|| format!("{}: cannot create", d("models").display()))?;
    let fk_config = d("models/fk_config.json");
    write_atomic(&fk_config, json!({"max_epochs": b.fk_epochs}).to_string().as_bytes(), Existing::Replace)?;
    let fk_lines = [
        line(&[
            "fk-data",
            "--robot",
            robot,
            "--samples",
            &num(b.fk_samples),
            "--seed",
            &seed_plus(0),
            "--out",
            &s(&d("models/fk_data.json")),
            "--force",
            "--json",
        ]),
        line(&[
            "train",
            "fk",
            "--data",
            &s(&d("models/fk_data.json")),
            "--out",
            &s(&d("models/fk")),
            "--config",
            &s(&fk_config),
            "--seed",
            &seed_plus(0),
            "--force",
            "--json",
        ]),
    ];
    let (infill, imitation, mapper) = std::thread::scope(|scope| -> Result<_> {
        let fk = scope.spawn(|| {
            let mut own = Vec::new();
            let reports = stage(&out, "mapper", (4, n), &fk_lines, Order::InTurn, &mut own);
            if reports.is_err() {
                virl_env::fsio::request_stop();
            }
            reports.map(|r| (r, own))
        });
        let learnt = infill_and_imitation(&out, kind, &b, seed, n, &mut walls);
        if learnt.is_err() {
            // Stop the FK network too: the first error is the one to report.
            virl_env::fsio::request_stop();
        }
        let fk = fk.join().map_err(|_| anyhow::anyhow!("stage mapper: panicked"))?;
        let (infill, imitation) = learnt?;
        let (mapper, own) = fk?;
        walls.extend(own);
        Ok((infill, imitation, mapper))
    })?;

    // 5. Arm rollouts on new seeds: the expert's actions and the cloned policy's, through the
    // mapper, the paper's baseline and the DLS IK.
    let controllers = format!("mapper,{baseline},dls");
    let rollout = |actor: &str| {
        let mut l = line(&[
            "rollout",
            "--task",
            task,
            "--controller",
            &controllers,
            "--episodes",
            &num(b.rollout_episodes),
            "--seed",
            &seed_plus(1000),
            "--fk",
            &s(&d("models/fk")),
            "--record",
            &s(&d(&format!("recordings/{actor}.rrd"))),
            "--plot",
            &s(&d(&format!("figures/joints_{actor}.png"))),
            "--force",
            "--json",
        ]);
        if actor == "policy" {
            l.extend(["--policy".to_string(), s(&d("models/policy"))]);
            if task == "onion" {
                l.extend(["--arm-settle".to_string(), num(ONION_POLICY_ARM_SETTLE)]);
            }
        }
        l
    };
    // And the paper's set-up for the baseline: the expert's reaches each planned once and
    // followed whole (a learned policy gives no sub-task goals), on pouring slowed to the speed
    // at which it pours (SUBTASK_POUR_SPEED).
    let mut subtask = line(&[
        "rollout",
        "--task",
        task,
        "--controller",
        baseline,
        "--planning",
        "subtask",
        "--episodes",
        &num(b.rollout_episodes),
        "--seed",
        &seed_plus(1000),
        "--json",
    ]);
    if kind == virl_scenes::SceneKind::Pour {
        subtask.extend(["--planner-speed".to_string(), SUBTASK_POUR_SPEED.to_string()]);
    }
    let rollouts = stage(
        &out,
        "rollouts",
        (5, n),
        &[rollout("expert"), rollout("policy"), subtask],
        Order::SideBySide,
        &mut walls,
    )?;

    // 6. The in-fill sweep: the keypoint in-fill's error against the detector's miss rate and
    // burst length, on the in-fill's test episodes of the training folder (held out of its
    // training), through the trained networks.
    let sweep = stage(
        &out,
        "sweep",
        (6, n),
        &[line(&[
            "infill",
            "sweep",
            "--demos",
            &s(&d("demos/train")),
            "--model",
            &s(&d("models/infill")),
            "--out",
            &s(&d("figures/infill_sweep")),
            "--seed",
            &seed_plus(0),
            "--force",
            "--json",
        ])],
        Order::InTurn,
        &mut walls,
    )?;

    // 7. The report.
    say(&format!("stage 7/{n} report"));
    let t = Instant::now();
    let tables = std::fs::read_to_string(d("models/infill/tables.md")).unwrap_or_else(|_| "(no tables)".into());
    let at = |i: usize| imitation.get(i).cloned().unwrap_or(Value::Null);
    let lba = json!({"new_seeds": at(1), "subject2": at(2), "train": at(0),
        "birl": {"new_seeds": at(4), "subject2": at(5), "train": at(3)},
        "airl": {"new_seeds": at(7), "subject2": at(8), "train": at(6)}});
    let mut stages = serde_json::Map::new();
    let mut stage_commands = serde_json::Map::new();
    for w in &walls {
        stages.insert(w.name.clone(), json!(w.wall));
        let timed: Vec<Value> = w.commands.iter().map(|(c, s)| json!({"command": c, "wall_s": s})).collect();
        stage_commands.insert(w.name.clone(), json!(timed));
    }
    stages.insert("report".into(), json!(t.elapsed().as_secs_f64()));
    let earlier: Vec<&str> = walls.iter().filter(|w| w.earlier).map(|w| w.name.as_str()).collect();
    let metrics = json!({
        "task": task,
        "quick": args.quick,
        "seed": seed,
        "controllers": rollouts[0]["controllers"],
        "policy_controllers": rollouts[1]["controllers"],
        "subtask_controllers": rollouts[2]["controllers"],
        "human": rollouts[0]["human"],
        "lba": lba,
        "infill": infill[0],
        "inverse": infill.get(6),
        "infill_sweep": sweep[0],
        "mapper": mapper[1],
        "demos": {"train": demos[0], "test": demos[1], "subject2": demos[2], "train_fast_belt": demos.get(3)},
        "stages": stages,
        "stage_commands": stage_commands,
        "stages_done_before": earlier,
        "wall_s": start.elapsed().as_secs_f64(),
    });
    write_atomic(&d("metrics.json"), &serde_json::to_vec_pretty(&metrics)?, Existing::Replace)?;
    let report = report_markdown(&metrics, &tables, &b, baseline);
    write_atomic(&d("report.md"), report.as_bytes(), Existing::Replace)?;
    let summary = json!({"out": s(&out), "report": s(&d("report.md")), "metrics": s(&d("metrics.json")), "wall_s": metrics["wall_s"], "stages": metrics["stages"]});
    Ok(Report::new(summary, |v| {
        format!(
            "pipeline {task}: {} ({:.0} s)\nreport: {}\nmetrics: {}",
            v["out"].as_str().unwrap_or(""),
            v["wall_s"].as_f64().unwrap_or(0.0),
            v["report"].as_str().unwrap_or(""),
            v["metrics"].as_str().unwrap_or("")
        )
    }))
}

/// The paper's per-object rows (Tables 5 and 6): (controller, time s, jerkiness °, displacement m).
fn paper_rows(task: &str) -> [(&'static str, f64, f64, f64); 2] {
    match task {
        "onion" => [("RRT", 30.87, 914.0, 5.12), ("mapper", 14.75, 265.0, 2.73)],
        _ => [("RRT-Connect", 44.12, 1334.0, 6.48), ("mapper", 33.80, 359.0, 3.50)],
    }
}

fn ms(m: &Value, k: &str, digits: usize) -> String {
    match (m[k]["mean"].as_f64(), m[k]["std"].as_f64()) {
        (Some(a), Some(b)) if a.is_finite() => format!("{a:.digits$} ± {b:.digits$}"),
        _ => "–".into(),
    }
}

/// Stages 2 and 3: the in-fill (trained on the training episodes, then filling every folder)
/// and imitation. Returns their reports.
fn infill_and_imitation(
    out: &Path,
    kind: virl_scenes::SceneKind,
    b: &Budget,
    seed: u64,
    n: usize,
    walls: &mut Vec<StageWall>,
) -> Result<(Vec<Value>, Vec<Value>)> {
    let task = kind.name();
    let d = |p: &str| out.join(p);
    let seed_plus = |k: u64| seed.wrapping_add(k).to_string();
    // 2. In-fill. The offline keypoint network sees PIPELINE_OFFLINE_WINDOW frames a side.
    let mut infill_settings = if b.quick { RunConfig::quick() } else { RunConfig::default() };
    infill_settings.infill.offline_window = Some(PIPELINE_OFFLINE_WINDOW);
    let infill_config = d("models/infill_config.json");
    write_atomic(&infill_config, &serde_json::to_vec_pretty(&infill_settings)?, Existing::Replace)?;
    let train_infill = line(&[
        "infill",
        "train",
        "--demos",
        &s(&d("demos/train")),
        "--out",
        &s(&d("models/infill")),
        "--config",
        &s(&infill_config),
        "--seed",
        &seed_plus(0),
        "--force",
        "--json",
    ]);
    // `virl infill apply` of the folder `from` into `to`.
    let fill = |from: &str, to: &str| {
        line(&[
            "infill",
            "apply",
            "--model",
            &s(&d("models/infill")),
            "--demos",
            &s(&d(from)),
            "--out",
            &s(&d(to)),
            "--force",
            "--json",
        ])
    };
    let infill_lines = [
        train_infill,
        fill("demos/train", "demos/train_filled"),
        fill("demos/test", "demos/test_filled"),
        fill("demos/subject2", "demos/subject2_filled"),
        // The actions cloned are an inverse model of perception's: the training episodes
        // replayed along their own perceived paths and filmed again, filled by the same
        // in-fill, teach it the command behind a window of perceived motion; it labels the
        // training steps (docs/learning.md, *A learned inverse of perception*).
        line(&[
            "demos",
            "--replay",
            &s(&d("demos/train_filled")),
            "--out",
            &s(&d("demos/train_replayed")),
            "--force",
            "--json",
        ]),
        fill("demos/train_replayed", "demos/train_replayed_filled"),
        line(&[
            "train",
            "inverse",
            "--demos",
            &s(&d("demos/train_replayed_filled")),
            "--label",
            &s(&d("demos/train_filled")),
            "--eval",
            &s(&d("demos/test_filled")),
            "--eval",
            &s(&d("demos/subject2_filled")),
            "--out",
            &s(&d("models/inverse")),
            "--seed",
            &seed_plus(0),
            "--force",
            "--json",
        ]),
    ];
    let infill = stage(out, "infill", (2, n), &infill_lines, Order::InTurn, walls)?;

    // 3. Imitation (behaviour cloning, the previous action and the grip as Markov extras, the
    // hand calibrated to the grasp point, the actions learnt the inverse model's (on onions 5–9
    // points of LBA ahead of the perceived steps denoised on six held-out sets of two runs,
    // completing 87–100 % of them in hand mode against 97–100 %; on pouring 4–9 points ahead
    // of the perceived steps on the seed-0 run's two), an ensemble of networks, corrective
    // noise; on onions the good tray's quadrants while an unblemished onion is held and the
    // object of interest seen relative to the hand; on pouring
    // the perceived fill as a third extra and the held bottle as the end effector while held),
    // LBA held out.
    let bc_config = d("models/bc_config.json");
    let mut bc_settings = json!({"max_epochs": b.bc_epochs, "previous_action": true, "held": true,
        "ensemble": ENSEMBLE, "labels": s(&d("models/inverse/labels.json"))});
    if task == "onion" {
        bc_settings["tray"] = json!(true);
        bc_settings["tray_unblemished"] = json!(true);
        bc_settings["corrective_noise"] = json!(ONION_CORRECTIVE_NOISE_M);
        bc_settings["ensemble_vote"] = json!(ONION_ENSEMBLE_VOTE);
        bc_settings["relative_object"] = json!(ONION_RELATIVE_OBJECT);
    } else {
        bc_settings["fill"] = json!(true);
        bc_settings["held_object"] = json!(true);
        bc_settings["corrective_noise"] = json!(POUR_CORRECTIVE_NOISE_M);
    }
    write_atomic(&bc_config, bc_settings.to_string().as_bytes(), Existing::Replace)?;
    let birl_config = d("models/birl_config.json");
    write_atomic(&birl_config, json!({"passes": b.birl_passes}).to_string().as_bytes(), Existing::Replace)?;
    // AIRL (the paper's learner): its generator starts from one network cloned with the same
    // settings but the object in the world (one network seeing it relative to the hand
    // completed fewer held-out episodes, [`ONION_RELATIVE_OBJECT`]); the task's AIRL defaults
    // otherwise (quick: rollouts of 512 steps).
    let airl_config = d("models/airl_config.json");
    let mut airl_settings = serde_json::to_value(virl_agents::rl::task_airl::TaskAirlConfig::default())?;
    if let (Some(bc), Some(ours)) = (airl_settings["bc"].as_object_mut(), bc_settings.as_object()) {
        for (k, v) in ours {
            if k != "ensemble" && k != "ensemble_vote" && k != "relative_object" {
                bc.insert(k.clone(), v.clone());
            }
        }
    }
    if b.quick {
        airl_settings["airl"]["ppo"]["n_steps"] = json!(512);
        airl_settings["airl"]["ppo"]["batch_size"] = json!(128);
    }
    write_atomic(&airl_config, airl_settings.to_string().as_bytes(), Existing::Replace)?;
    let airl_timesteps = b.airl_timesteps[usize::from(task != "onion")].to_string();
    let imitation = stage(
        out,
        "imitation",
        (3, n),
        &[
            line(&[
                "train",
                "bc",
                "--task",
                task,
                "--demos",
                &s(&d("demos/train_filled")),
                "--out",
                &s(&d("models/policy")),
                "--config",
                &s(&bc_config),
                "--seed",
                &seed_plus(0),
                "--force",
                "--json",
            ]),
            line(&["eval", "--model", &s(&d("models/policy")), "--demos", &s(&d("demos/test_filled")), "--json"]),
            line(&["eval", "--model", &s(&d("models/policy")), "--demos", &s(&d("demos/subject2_filled")), "--json"]),
            // The paper's baseline learner: MAP-BIRL on the same folders.
            line(&[
                "train",
                "birl",
                "--task",
                task,
                "--demos",
                &s(&d("demos/train_filled")),
                "--out",
                &s(&d("models/birl")),
                "--config",
                &s(&birl_config),
                "--seed",
                &seed_plus(0),
                "--force",
                "--json",
            ]),
            line(&["eval", "--model", &s(&d("models/birl")), "--demos", &s(&d("demos/test_filled")), "--json"]),
            line(&["eval", "--model", &s(&d("models/birl")), "--demos", &s(&d("demos/subject2_filled")), "--json"]),
            line(&[
                "train",
                "airl",
                "--task",
                task,
                "--demos",
                &s(&d("demos/train_filled")),
                "--out",
                &s(&d("models/airl")),
                "--config",
                &s(&airl_config),
                "--timesteps",
                &airl_timesteps,
                "--seed",
                &seed_plus(0),
                "--force",
                "--json",
            ]),
            line(&["eval", "--model", &s(&d("models/airl")), "--demos", &s(&d("demos/test_filled")), "--json"]),
            line(&["eval", "--model", &s(&d("models/airl")), "--demos", &s(&d("demos/subject2_filled")), "--json"]),
        ],
        Order::InTurn,
        walls,
    )?;
    Ok((infill, imitation))
}

fn rollout_table(cs: &Value) -> String {
    let mut t = String::from(
        "| controller | time / object (s) | jerkiness / object (°) | displacement / object (m) | SPARC | LDLJ | DTW to the human (m) | objects dealt with | objects right | episodes succeeding | liquid right |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    if let Some(cs) = cs.as_object() {
        for (name, m) in cs {
            t += &format!(
                "| {name} | {} | {} | {} | {} | {} | {} | {} / {} | {} ({:.1} %) | {:.0} % | {} |\n",
                ms(m, "time_s", 2),
                ms(m, "jerkiness_deg", 0),
                ms(m, "displacement_m", 2),
                ms(m, "sparc", 2),
                ms(m, "ldlj", 1),
                ms(m, "dtw_m", 3),
                m["objects"],
                m["objects_total"],
                m["objects_right"],
                100.0 * m["sorting_success"].as_f64().unwrap_or(0.0),
                100.0 * m["success_rate"].as_f64().unwrap_or(0.0),
                m["liquid_right_fraction"].as_f64().map_or("–".to_string(), |l| format!("{:.0} %", 100.0 * l)),
            );
        }
    }
    t
}

/// The report's sentence on the run's wall time: a run that went on from an earlier one's
/// finished stages says which, since its own time leaves them out.
fn wall_sentence(m: &Value) -> String {
    let wall = m["wall_s"].as_f64().unwrap_or(0.0);
    let earlier: Vec<&str> =
        m["stages_done_before"].as_array().map_or(Vec::new(), |a| a.iter().filter_map(Value::as_str).collect());
    if earlier.is_empty() {
        format!("Wall time {wall:.0} s.")
    } else {
        format!(
            "Wall time {wall:.0} s in this run, which went on from an earlier one: the stages {} were done before (their wall times below are the earlier run's).",
            earlier.join(", ")
        )
    }
}

fn report_markdown(m: &Value, infill_tables: &str, b: &Budget, baseline: &str) -> String {
    let task = m["task"].as_str().unwrap_or("");
    let pct = |v: &Value| v.as_f64().map_or("–".to_string(), |x| format!("{:.1} %", 100.0 * x));
    let mut r =
        format!("# virl pipeline: {task}{}\n\n", if m["quick"].as_bool() == Some(true) { " (quick)" } else { "" });
    r += &format!(
        "Seed {}. Demonstrations: {} training episodes of subject 1 (seeds from {}){}, {} held-out episodes of subject 1 on new seeds and {} of subject 2. In-fill: `models/infill_config.json`, the offline keypoint network seeing {PIPELINE_OFFLINE_WINDOW} frames a side of a gap. FK network: {} samples, at most {} epochs, trained beside the in-fill and imitation stages. Rollouts: {} episodes per controller on seeds from {}. Baseline: {baseline}. {}\n\n",
        m["seed"],
        b.train_episodes,
        m["seed"],
        if !m["demos"]["train_fast_belt"].is_null() {
            format!(
                " and {} more with the belt at {} cm/s (seeds from {} + {ONION_FAST_SEED})",
                b.train_episodes / 2,
                100.0 * ONION_FAST_BELT_MPS,
                m["seed"]
            )
        } else {
            String::new()
        },
        b.test_episodes,
        b.test_episodes,
        b.fk_samples,
        b.fk_epochs,
        b.rollout_episodes,
        m["seed"].as_u64().unwrap_or(0) + 1000,
        wall_sentence(m),
    );
    r += "## Stages\n\nThe mapper stage runs beside the in-fill and imitation stages, so the wall times add up to more than the run's.\n\n| stage | wall time (s) | its longest command (s) |\n| --- | --- | --- |\n";
    for k in ["demos", "infill", "imitation", "mapper", "rollouts", "sweep", "report"] {
        let longest = m["stage_commands"][k].as_array().and_then(|c| {
            c.iter().max_by(|a, b| a["wall_s"].as_f64().unwrap_or(0.0).total_cmp(&b["wall_s"].as_f64().unwrap_or(0.0)))
        });
        let longest = longest.map_or("–".to_string(), |c| {
            format!("`virl {}` {:.1}", c["command"].as_str().unwrap_or(""), c["wall_s"].as_f64().unwrap_or(0.0))
        });
        r += &format!("| {k} | {:.1} | {longest} |\n", m["stages"][k].as_f64().unwrap_or(0.0));
    }
    r += "\n## In-fill (the paper's Tables 2 and 4)\n\n";
    r += infill_tables.trim();
    r += &sweep_markdown(&m["infill_sweep"]);
    r += "\n\n## Imitation: LBA (the paper: Visual IRL 90.4 %, MAP-BIRL 83.3 %)\n\n";
    r += "The imitation stage is behaviour cloning with the previous action and the perceived grip as Markov extras, the perceived hand calibrated to the grasp point";
    let inv = &m["inverse"];
    let agree = |k: usize| pct(&inv["eval"][k]["agreement"]);
    let noise = if task == "onion" { ONION_CORRECTIVE_NOISE_M } else { POUR_CORRECTIVE_NOISE_M };
    r += &format!(
        ", the actions learnt those of an inverse model of perception (`models/inverse`: trained on the training episodes replayed along their own perceived paths and filmed again, {} steps; its actions agree with the expert's true action class in {} of the new-seed steps and {} of subject 2's), the inputs as perceived, corrective noise of {} mm (each pair's last step δ further, its action a − δ)",
        inv["trained"]["train_steps"],
        agree(0),
        agree(1),
        noise * 1e3,
    );
    if task == "onion" {
        r += ", the onions perceived in each quadrant of the good tray as an extra while an onion seen unblemished is held";
    } else {
        r += ", the bottle's perceived fill (poured once the held bottle was seen paused and then moved on) as a third extra, and while the bottle is held the end effector at the bottle's perceived position (the hand calibrated where the grip closes)";
    }
    let vote = if task == "onion" { "the median of their actions on each axis" } else { "their mean action" };
    r += &format!(", {ENSEMBLE} networks (seeds S to S + {}) acting by {vote}", ENSEMBLE - 1);
    r += ". Beside it AIRL, the paper's learner: its generator (PPO, in hand mode) starts from one network cloned with the same settings and trains on the learned reward";
    let airl = &m["lba"]["airl"]["train"];
    match (airl["timesteps"].as_u64(), airl["best_round"].as_u64()) {
        (Some(t), Some(0)) => {
            r += &format!(
                " for {t} steps; the generator kept, the one whose actions agree best with the actions it learns on 15 % of the training episodes held out (never the demonstrator's true actions), is its cloned start (round 0): AIRL did not improve on cloning here"
            )
        }
        (Some(t), Some(k)) => {
            r += &format!(
                " for {t} steps; the generator kept is that of round {k}, whose actions agree best with the actions it learns on 15 % of the training episodes held out (never the demonstrator's true actions)"
            )
        }
        _ => r += " (no report)",
    }
    r += "; and the paper's baseline learner, MAP-BIRL on a grid MDP sampled from the hand-mode environment. The arm rollouts below are the cloned networks'.\n\n";
    r += "| learner | held out | LBA | LBA at the true state | majority class | random | cosine | steps | the policy alone completes (hand mode) |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
    for (learner, e, name) in [
        ("cloning", &m["lba"]["new_seeds"], "subject 1, new seeds"),
        ("cloning", &m["lba"]["subject2"], "subject 2"),
        ("MAP-BIRL", &m["lba"]["birl"]["new_seeds"], "subject 1, new seeds"),
        ("MAP-BIRL", &m["lba"]["birl"]["subject2"], "subject 2"),
        ("AIRL", &m["lba"]["airl"]["new_seeds"], "subject 1, new seeds"),
        ("AIRL", &m["lba"]["airl"]["subject2"], "subject 2"),
    ] {
        r += &format!(
            "| {learner} | {name} | {} | {} | {} | {} | {} | {} | {} |\n",
            pct(&e["lba"]),
            pct(&e["lba_true_state"]),
            pct(&e["majority_lba"]),
            pct(&e["random_lba"]),
            e["cosine"].as_f64().map_or("–".into(), |c| format!("{c:.2}")),
            e["steps"],
            pct(&e["task_success"])
        );
    }
    r += &format!(
        "\n## Arm rollouts (the paper's Table {}), per object, mean ± std\n\nThe simulated expert's actions, the same for every controller:\n\n",
        if !m["demos"]["train_fast_belt"].is_null() { 5 } else { 6 }
    );
    r += &rollout_table(&m["controllers"]);
    let h = &m["human"];
    if let (Some(t), Some(d)) = (h["time_s"]["mean"].as_f64(), h["displacement_m"]["mean"].as_f64()) {
        r += &format!(
            "\nThe human's own pace, doing the task in hand mode on the same seeds: {t:.2} ± {:.2} s and a hand path of {d:.2} ± {:.2} m per object ({} objects).\n",
            h["time_s"]["std"].as_f64().unwrap_or(f64::NAN),
            h["displacement_m"]["std"].as_f64().unwrap_or(f64::NAN),
            h["objects"]
        );
    }
    r += "\nJoint angles of the first episode, per controller, beside the human's arm angles: `figures/joints_expert.png`.\n\n![joint angles](figures/joints_expert.png)\n\nThe cloned policy's actions";
    if task == "onion" {
        r += &format!(
            ", each step lasting up to {ONION_POLICY_ARM_SETTLE} control periods more while the arm has not finished the motion commanded"
        );
    }
    r += " (`figures/joints_policy.png`):\n\n";
    r += &rollout_table(&m["policy_controllers"]);
    let name = baseline.replace('-', "_");
    let speed = if m["task"] == "pour" {
        format!(", at {SUBTASK_POUR_SPEED} of the URDF's velocity limits")
    } else {
        String::new()
    };
    r += &format!(
        "\nThe paper's set-up for the baseline: the expert's actions again, {baseline} planning each of its reaches once and following it whole{speed}, avoiding the objects (`virl rollout --planning subtask`), beside the mapper's row above:\n\n"
    );
    let mut pair = serde_json::Map::new();
    pair.insert("mapper".into(), m["controllers"]["mapper"].clone());
    pair.insert(format!("{name} per sub-task"), m["subtask_controllers"][&name].clone());
    r += &rollout_table(&Value::Object(pair));
    r += "\nThe paper's numbers (real robots, MoveIt baselines planned per sub-task):\n\n| controller | time / object (s) | jerkiness / object (°) | displacement / object (m) |\n| --- | --- | --- | --- |\n";
    for (c, t, j, d) in paper_rows(task) {
        r += &format!("| {c} | {t:.2} | {j:.0} | {d:.2} |\n");
    }
    r += "\nIn the first two tables of this section the baselines plan every 100 ms towards the next target and take the straight joint motion when it is free; see the virl documentation (docs/mapper.md, arm rollouts) for what that means for the comparison.\n\n";
    r += "## Files\n\n- `metrics.json`: everything above as numbers.\n- `models/`: the in-fill networks (`infill/`, with `tables.md`), the cloned policy (`policy/`), MAP-BIRL's (`birl/`), AIRL's generator and discriminator (`airl/`, with its curves `returns.png`, `validation_agreement.png`, `discriminator.png`), the FK network (`fk/`, with its loss curve `fk_loss.png`), the inverse model of perception (`inverse/`, with the labels it gave the training steps, `labels.json`).
- `figures/`: the joint angles over time of each controller's first rollout episode, beside the human's arm angles in the same episode (the paper's trajectory figure); `infill_sweep/`: the in-fill sweep (`sweep.png`, `sweep.json`).\n- `recordings/`: the first rollout episode of each controller (`expert-<controller>.rrd`, `policy-<controller>.rrd`) and the human demonstrating that episode (`expert-human.rrd`: the skeleton, the keypoints the camera saw and missed, the scene); open one with `rerun FILE`, or all together, `rerun recordings/*.rrd`, to play them side by side in one recording (the human 2 m before the first controller, the controllers 2 m apart, the cloned policy's row 2.5 m behind the expert's, the joint angles of all in one plot; align on the `sim_time` timeline).\n- `stages/`: each stage's commands and reports.\n";
    r
}

/// The in-fill sweep's part of the report: the figure and its points at 30 % missed.
fn sweep_markdown(v: &Value) -> String {
    let Some(points) = v["points"].as_array() else {
        return String::new();
    };
    let noise = v["detector_noise_m"].as_array().map_or("–".to_string(), |n| {
        n.iter().map(|x| x.as_f64().map_or("–".into(), |x| format!("{:.1}", 1e3 * x))).collect::<Vec<_>>().join(" / ")
    });
    let mut r = format!(
        "\n\n### In-fill against the miss rate and burst length\n\nThe detector replaced by a controlled one on the in-fill's {} test episodes (each keypoint's true position plus Gaussian noise of the real detector's spread, {noise} mm per axis, missed in bursts of 1, 3 and 10 frames), every method scored on the missed frames, RMSE averaged over keypoints and axes (`figures/infill_sweep/sweep.png`, `sweep.json`):\n\n![in-fill sweep](figures/infill_sweep/sweep.png)\n\n",
        v["test_episodes"]
    );
    let mut bursts: Vec<u64> = points.iter().filter_map(|p| p["burst"].as_u64()).collect();
    bursts.dedup();
    let mut methods: Vec<&str> = Vec::new();
    for p in points {
        if let Some(m) = p["method"].as_str()
            && !methods.contains(&m)
        {
            methods.push(m);
        }
    }
    r += "| method, 30 % missed |";
    for b in &bursts {
        r += &format!(" bursts of {b} (mm) |");
    }
    r += &format!("\n| --- |{}\n", " --- |".repeat(bursts.len()));
    for m in methods {
        r += &format!("| {m} |");
        for b in &bursts {
            let at = points.iter().find(|p| {
                p["method"] == m
                    && p["burst"].as_u64() == Some(*b)
                    && p["rate"].as_f64().is_some_and(|x| (x - 0.3).abs() < 1e-9)
            });
            r += &match at.and_then(|p| p["rmse"].as_f64()) {
                Some(e) => format!(" {:.1} |", 1e3 * e),
                None => " – |".to_string(),
            };
        }
        r += "\n";
    }
    r
}
