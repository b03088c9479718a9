//! Benchmarks behind `virl bench`: physics throughput of the scenes with the arm moving, env
//! steps per second, demonstration recording, and the planners on a chain-of-spheres problem.
//!
//! Each scene runs the scripted pick-and-place (IK every 0.1 s, joint motors, contacts, liquid)
//! in back-to-back episodes of fixed simulated length; building each episode's scene is included
//! in the wall time. Reported: physics steps per wall second and simulated seconds per wall
//! second, with the scene's size and the machine's load so numbers can be compared in one run.

use std::time::Instant;

use crate::{Error, Result};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use virl_env::scripted::PickPlace;
use virl_scenes::{EffectorMode, Scene, SceneKind, SceneSpec};

/// One benchmark's result.
#[derive(Clone, Debug, Serialize)]
pub struct SceneBench {
    /// Physics steps per wall-clock second.
    pub steps_per_second: f64,
    /// Simulated seconds per wall-clock second (real-time factor).
    pub sim_seconds_per_wall_second: f64,
    /// Physics steps measured.
    pub steps: u64,
    /// Physics timestep, s.
    pub dt: f64,
    /// Rigid bodies in the scene.
    pub bodies: usize,
    /// Colliders in the scene.
    pub colliders: usize,
    /// Episodes run.
    pub episodes: usize,
}

/// Benchmarks one scene with the arm running the scripted task for `total_sim_seconds`.
pub fn bench_scene(kind: SceneKind, total_sim_seconds: f64, progress: &ProgressBar) -> Result<SceneBench> {
    let spec = SceneSpec::defaults(kind);
    let episode_seconds = match kind {
        SceneKind::Onion => 6.0,
        SceneKind::Pour => 16.0,
    };
    let dt = spec.physics().dt;
    let total_steps = (total_sim_seconds / dt).round() as u64;
    let episode_steps = (episode_seconds / dt).round() as u64;
    let mut steps = 0u64;
    let mut episodes = 0usize;
    let (mut bodies, mut colliders) = (0, 0);
    let start = Instant::now();
    while steps < total_steps {
        let mut scene = Scene::new(&spec, episodes as u64, EffectorMode::Arm)?;
        bodies = scene.world().bodies.len();
        colliders = scene.world().colliders.len();
        let mut script = PickPlace::new(&scene)?;
        let n = episode_steps.min(total_steps - steps);
        script.run(&mut scene, n as f64 * dt, |_, _| Ok::<(), Error>(()))?;
        steps += n;
        episodes += 1;
        progress.inc(n);
    }
    let wall = start.elapsed().as_secs_f64();
    Ok(SceneBench {
        steps_per_second: steps as f64 / wall,
        sim_seconds_per_wall_second: steps as f64 * dt / wall,
        steps,
        dt,
        bodies,
        colliders,
        episodes,
    })
}

/// Benchmarks a task environment: `total_sim_seconds` of env steps with seeded random actions,
/// resetting at the end of each episode (resets counted in the wall time).
pub fn bench_env(
    kind: SceneKind,
    mode: EffectorMode,
    total_sim_seconds: f64,
    progress: &ProgressBar,
) -> Result<SceneBench> {
    use virl_env::Env;
    let config = virl_env::TaskConfig::default();
    let period = config.control_period;
    let mut env = virl_env::TaskEnv::new(SceneSpec::defaults(kind), mode, config)?;
    let total = (total_sim_seconds / period).round() as u64;
    let mut rng = <rand::rngs::StdRng as rand::SeedableRng>::seed_from_u64(0);
    let start = Instant::now();
    env.reset(Some(0))?;
    let (bodies, colliders) = env.scene().map_or((0, 0), |s| (s.world().bodies.len(), s.world().colliders.len()));
    let mut episodes = 1;
    for _ in 0..total {
        let a = env.action_space().sample(&mut rng);
        let s = env.step(&a)?;
        if s.terminated || s.truncated {
            env.reset(None)?;
            episodes += 1;
        }
        progress.inc(1);
    }
    let wall = start.elapsed().as_secs_f64();
    Ok(SceneBench {
        steps_per_second: total as f64 / wall,
        sim_seconds_per_wall_second: total as f64 * period / wall,
        steps: total,
        dt: period,
        bodies,
        colliders,
        episodes,
    })
}

/// Benchmarks demonstration recording (expert, human IK, camera ray casts) for about
/// `total_sim_seconds` of demonstrations; steps are 100 ms frames.
pub fn bench_demos(kind: SceneKind, total_sim_seconds: f64, progress: &ProgressBar) -> Result<SceneBench> {
    let spec = SceneSpec::defaults(kind);
    let subject = virl_env::expert::subjects()[0].clone();
    let noise = virl_env::perception::NoiseModel::default();
    let start = Instant::now();
    let (mut frames, mut episodes) = (0usize, 0usize);
    while (frames as f64) * 0.1 < total_sim_seconds {
        let d =
            virl_env::demos::record_episode(&spec, &subject, episodes as u64, &noise, virl_env::demos::DEMO_HORIZON)?;
        frames += d.steps.len();
        episodes += 1;
        progress.set_position(((frames as f64 * 0.1) / total_sim_seconds * 100.0).min(100.0) as u64);
    }
    let wall = start.elapsed().as_secs_f64();
    Ok(SceneBench {
        steps_per_second: frames as f64 / wall,
        sim_seconds_per_wall_second: frames as f64 * 0.1 / wall,
        steps: frames as u64,
        dt: 0.1,
        bodies: 0,
        colliders: 0,
        episodes,
    })
}

/// The machine's 1-minute load average, if readable.
pub fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg").ok()?.split_whitespace().next()?.parse().ok()
}

/// A progress bar on stderr (hidden when stderr is not a terminal).
pub fn progress_bar(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template("{prefix:>12} [{bar:30}] {pos}/{len} {msg} ({eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    pb.set_prefix(what.to_string());
    pb
}

/// Median, min, max and mean of a sample.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Median.
    pub median: f64,
    /// Minimum.
    pub min: f64,
    /// Maximum.
    pub max: f64,
    /// Mean.
    pub mean: f64,
}

/// Summary statistics (`None` for an empty sample).
pub fn summarize(xs: &[f64]) -> Option<Summary> {
    if xs.is_empty() {
        return None;
    }
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let median = if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) };
    Some(Summary { median, min: v[0], max: v[n - 1], mean: v.iter().sum::<f64>() / n as f64 })
}

/// One planner query's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct QueryResult {
    /// Query index.
    pub query: usize,
    /// Whether a path was found.
    pub solved: bool,
    /// Planning time, s.
    pub plan_s: f64,
    /// Validity checks.
    pub checks: usize,
    /// Raw path length, rad.
    pub raw_len: Option<f64>,
    /// Waypoints of the raw path.
    pub raw_states: Option<usize>,
    /// Simplification time, s.
    pub simplify_s: Option<f64>,
    /// Simplified path length, rad.
    pub simp_len: Option<f64>,
}

/// `virl bench planners`: RRT-Connect and RRT over the problem's queries, with the fields the
/// OMPL anchor prints (one JSON object).
pub fn bench_planners(
    problem: &std::path::Path,
    queries: Option<usize>,
    time_limit: f64,
    resolution: f64,
    seed: u64,
) -> Result<serde_json::Value> {
    use crate::planning::{self, PlanOutcome, PlannerConfig, StateValidity, chain::ChainProblemSpec};
    if !(time_limit.is_finite() && time_limit > 0.0 && time_limit <= 3600.0) {
        return Err(Error::invalid("--time-limit", format!("{time_limit:?} s: must be in (0, 3600]")));
    }
    let (spec, checker) = ChainProblemSpec::from_file(problem)?;
    let n = queries.unwrap_or(spec.queries.len()).min(spec.queries.len());
    let space = checker.space.clone();
    // Cost of one check on its own.
    let mut rng = <rand::rngs::StdRng as rand::SeedableRng>::seed_from_u64(123);
    let samples: Vec<Vec<f64>> = (0..5000)
        .map(|_| {
            space.low.iter().zip(&space.high).map(|(l, h)| rand::RngExt::random_range(&mut rng, *l..=*h)).collect()
        })
        .collect();
    let t0 = Instant::now();
    let free = samples.iter().filter(|q| checker.is_valid(q)).count();
    let per_check_us = t0.elapsed().as_secs_f64() / samples.len() as f64 * 1e6;
    let load_before = load_average();
    let mut planners = serde_json::Map::new();
    for name in ["RRTConnect", "RRT"] {
        let pb = progress_bar(n as u64, name);
        let mut rows = Vec::new();
        for (qi, q) in spec.queries.iter().take(n).enumerate() {
            let cfg = PlannerConfig {
                resolution,
                time_limit: std::time::Duration::from_secs_f64(time_limit),
                seed: seed.wrapping_add(qi as u64),
                ..PlannerConfig::default()
            };
            let t = Instant::now();
            let out = if name == "RRT" {
                planning::rrt(&space, &checker, &q.start, &q.goal, &cfg)
            } else {
                planning::rrt_connect(&space, &checker, &q.start, &q.goal, &cfg)
            }
            .map_err(|e| Error::file(problem, format!("queries[{qi}]: {e}")))?;
            let plan_s = t.elapsed().as_secs_f64();
            let mut row = QueryResult {
                query: qi,
                solved: false,
                plan_s,
                checks: out.stats().checks,
                raw_len: None,
                raw_states: None,
                simplify_s: None,
                simp_len: None,
            };
            if let PlanOutcome::Solved { path, .. } = &out {
                row.solved = true;
                row.raw_len = Some(planning::path_length(path));
                row.raw_states = Some(path.len());
                let t = Instant::now();
                let simple = planning::simplify(
                    &checker,
                    path,
                    resolution * space.extent(),
                    cfg.seed,
                    std::time::Duration::from_secs(1),
                );
                row.simplify_s = Some(t.elapsed().as_secs_f64());
                row.simp_len = Some(planning::path_length(&simple));
            }
            rows.push(row);
            pb.inc(1);
        }
        pb.finish_and_clear();
        let solved: Vec<&QueryResult> = rows.iter().filter(|r| r.solved).collect();
        let col = |f: &dyn Fn(&QueryResult) -> Option<f64>, rs: &[&QueryResult]| {
            summarize(&rs.iter().filter_map(|r| f(r)).collect::<Vec<_>>())
        };
        let all: Vec<&QueryResult> = rows.iter().collect();
        planners.insert(
            name.to_string(),
            serde_json::json!({
                "range_rad": 0.2 * space.extent(),
                "queries": rows.len(),
                "solved": solved.len(),
                "plan_s": col(&|r| Some(r.plan_s), &all),
                "plan_s_solved_only": col(&|r| Some(r.plan_s), &solved),
                "raw_path_len_rad": col(&|r| r.raw_len, &solved),
                "simplified_path_len_rad": col(&|r| r.simp_len, &solved),
                "simplify_s": col(&|r| r.simplify_s, &solved),
                "checks_per_query": col(&|r| Some(r.checks as f64), &all),
                "per_query": rows,
            }),
        );
    }
    let value = serde_json::json!({
        "problem": {
            "file": problem.display().to_string(),
            "dof": space.dof(),
            "queries": n,
            "time_limit_s": time_limit,
            "validity_resolution": resolution,
            "max_extent_rad": space.extent(),
            "collision_free_fraction_of_cspace": free as f64 / samples.len() as f64,
            "checker_us_per_call_standalone": per_check_us,
        },
        "planners": planners,
        "machine": {"nproc": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
                    "loadavg_before": load_before, "loadavg_after": load_average()},
    });
    Ok(value)
}
