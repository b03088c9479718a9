//! Benchmarks behind `virl bench`: physics throughput of the scenes with the arm moving, env
//! steps per second, demonstration recording, and the planners on a chain-of-spheres problem.
//!
//! Each scene runs the scripted pick-and-place (IK every 0.1 s, joint motors, contacts, liquid)
//! in back-to-back episodes of fixed simulated length; building each episode's scene is included
//! in the wall time. Reported: physics steps per wall second and simulated seconds per wall
//! second, with the scene's size and the machine's load so numbers can be compared in one run.

use std::time::Instant;

use crate::{Error, Result};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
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

/// Every progress bar of the process, drawn together on stderr (hidden when stderr is not a
/// terminal), so the bars of work running side by side (the pipeline's FK network beside its
/// in-fill, the rollouts' controllers) stack instead of drawing over each other. Print a line
/// while bars may be showing with `bars().suspend(|| eprintln!(…))`.
pub fn bars() -> &'static MultiProgress {
    static BARS: std::sync::OnceLock<MultiProgress> = std::sync::OnceLock::new();
    BARS.get_or_init(MultiProgress::new)
}

/// A progress bar on stderr, one of [`bars`] (hidden when stderr is not a terminal).
pub fn progress_bar(len: u64, what: &str) -> ProgressBar {
    let pb = bars().add(ProgressBar::new(len));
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

/// Settings of `virl bench learn`: the PyTorch anchors' shapes, batch sizes and step counts.
#[derive(Clone, Debug, Serialize)]
pub struct LearnBenchConfig {
    /// Timed optimiser steps per run.
    pub steps: usize,
    /// Untimed steps before them.
    pub warmup: usize,
    /// Runs per network (a fresh network each); the median is reported.
    pub runs: usize,
    /// Windows (or FK samples) in the in-memory pool minibatches are drawn from.
    pub pool: usize,
}

impl Default for LearnBenchConfig {
    fn default() -> Self {
        LearnBenchConfig { steps: 300, warmup: 30, runs: 3, pool: 20_000 }
    }
}

/// One network's training throughput.
#[derive(Clone, Debug, Serialize)]
pub struct LearnBench {
    /// Median training samples per second (forward, backward and Adam step), over the runs.
    pub train_samples_per_second: f64,
    /// Every run's samples per second.
    pub runs: Vec<f64>,
    /// Samples per minibatch.
    pub batch: usize,
    /// Input shape of one sample.
    pub input_shape: Vec<usize>,
    /// Outputs per sample.
    pub outputs: usize,
    /// Trainable parameters.
    pub params: usize,
    /// Loss on the same 256 windows before the warm-up steps and after the timed ones, of the
    /// last run (it must go down).
    pub loss_first: f64,
    /// See `loss_first`.
    pub loss_last: f64,
}

/// Smooth synthetic series like tracked keypoints at 30 frames/s: per channel a sum of three
/// sinusoids of 0.1–1.5 Hz with seeded amplitudes and phases, plus an offset.
fn smooth_series(frames: usize, channels: usize, seed: u64) -> Vec<Vec<f32>> {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    (0..channels)
        .map(|_| {
            let offset = rng.random_range(-0.5..0.5f64);
            let waves: Vec<(f64, f64, f64)> = (0..3)
                .map(|_| (rng.random_range(0.02..0.2f64), rng.random_range(0.1..1.5f64), rng.random_range(0.0..6.3f64)))
                .collect();
            (0..frames)
                .map(|f| {
                    let t = f as f64 / 30.0;
                    let v: f64 = waves.iter().map(|(a, hz, ph)| a * (std::f64::consts::TAU * hz * t + ph).sin()).sum();
                    (offset + v) as f32
                })
                .collect()
        })
        .collect()
}

/// Windows of `window` frames of `inputs` channels predicting the next frame's `outputs`.
fn window_pool(
    series: &[Vec<f32>],
    inputs: usize,
    outputs: std::ops::Range<usize>,
    window: usize,
    n: usize,
) -> crate::nn::Samples {
    let mut s = crate::nn::Samples::new(window, inputs, outputs.len());
    let frames = series[0].len();
    for start in 0..n.min(frames - window) {
        let x: Vec<f32> = (start..start + window).flat_map(|f| (0..inputs).map(move |c| series[c][f])).collect();
        let y: Vec<f32> = outputs.clone().map(|c| series[c][start + window]).collect();
        s.push(&x, &y);
    }
    s
}

type GradsFn<N> =
    fn(&N, &crate::nn::Samples, &[usize], &burn::prelude::Device) -> Result<(f64, burn::optim::GradientsParams)>;

fn time_training<N: crate::nn::train::Regressor>(
    mut model: N,
    pool: &crate::nn::Samples,
    batch: usize,
    cfg: &LearnBenchConfig,
    seed: u64,
    device: &burn::prelude::Device,
    grads_of: GradsFn<N>,
) -> Result<(f64, f64, f64)> {
    use burn::optim::AdamConfig;
    use rand::{RngExt, SeedableRng};
    let mut optim = AdamConfig::new().init();
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    // The loss before and after, on the same 256 windows (untimed).
    let probe: Vec<usize> = (0..256.min(pool.len())).collect();
    let first = grads_of(&model, pool, &probe, device)?.0;
    let mut start = Instant::now();
    for step in 0..cfg.warmup + cfg.steps {
        if step == cfg.warmup {
            start = Instant::now();
        }
        let idx: Vec<usize> = (0..batch).map(|_| rng.random_range(0..pool.len())).collect();
        let (_, grads) = grads_of(&model, pool, &idx, device)?;
        model = optim.step(1e-3, model, grads);
    }
    let rate = (cfg.steps * batch) as f64 / start.elapsed().as_secs_f64();
    let last = grads_of(&model, pool, &probe, device)?.0;
    Ok((rate, first, last))
}

/// Training throughput of the keypoint in-fill LSTM (10 × 12 → 12, batch 64), the object LSTM
/// (10 × 9 → 3, batch 64) and the forward-kinematics MLP (4 → 256 → 64 → 3, batch 256): the
/// shapes of the PyTorch anchors `torch_lstm_infill.py` and `torch_fk_mlp.py`.
pub fn bench_learn(
    cfg: &LearnBenchConfig,
    progress: &ProgressBar,
) -> Result<std::collections::BTreeMap<String, LearnBench>> {
    use crate::nn::{MlpConfig, SeqRegressorConfig, device};
    use burn::module::Module;
    if cfg.runs == 0 || cfg.steps == 0 || cfg.pool < 256 {
        return Err(Error::invalid("bench learn", "runs and steps must be at least 1, the pool at least 256"));
    }
    let series = smooth_series(cfg.pool + 16, 12, 7);
    let infill_pool = window_pool(&series, 12, 0..12, 10, cfg.pool);
    // The object follows the end effector 5 frames late, with an offset.
    let object_series: Vec<Vec<f32>> = {
        let ee = &series[0..3];
        let obj: Vec<Vec<f32>> =
            ee.iter().map(|c| (0..c.len()).map(|f| c[f.saturating_sub(5)] + 0.05).collect()).collect();
        obj.into_iter().chain(ee.iter().cloned()).collect()
    };
    let mut object_pool = crate::nn::Samples::new(10, 9, 3);
    for start in 1..cfg.pool.min(object_series[0].len() - 11) {
        let mut x = Vec::with_capacity(90);
        for f in start..start + 10 {
            x.extend((0..3).map(|c| object_series[c][f - 1]));
            x.extend((3..6).map(|c| object_series[c][f - 1]));
            x.extend((3..6).map(|c| object_series[c][f]));
        }
        let y: Vec<f32> = (0..3).map(|c| object_series[c][start + 9]).collect();
        object_pool.push(&x, &y);
    }
    let mut fk_pool = crate::nn::Samples::new(1, 4, 3);
    for f in 0..cfg.pool {
        let q: Vec<f32> = (0..4).map(|c| series[c][f] * 3.0).collect();
        let y = [
            q[0].cos() * (0.4 + 0.3 * q[1].cos()),
            q[0].sin() * (0.4 + 0.3 * q[1].cos()),
            0.3 * q[1].sin() + 0.1 * q[2],
        ];
        fk_pool.push(&q, &y);
    }
    let mut out = std::collections::BTreeMap::new();
    use crate::nn::train::{autodiff_grads, minibatch_grads};
    // The training loop's path (the networks' direct kernels) and burn's autodiff on the same
    // network.
    let nets: [(&str, usize); 6] = [
        ("infill_lstm", 64),
        ("infill_lstm_autodiff", 64),
        ("object_lstm", 64),
        ("object_lstm_autodiff", 64),
        ("fk_mlp", 256),
        ("fk_mlp_autodiff", 256),
    ];
    for (name, batch) in nets {
        let mut runs = Vec::new();
        let (mut first, mut last, mut params) = (0.0, 0.0, 0);
        for run in 0..cfg.runs {
            let seed = 1000 + run as u64;
            let d = device(seed);
            let r = match name {
                "infill_lstm" | "infill_lstm_autodiff" => {
                    let net = SeqRegressorConfig::new(12, 12).init_seeded(seed, &d);
                    params = net.num_params();
                    let f = if name == "infill_lstm" { minibatch_grads } else { autodiff_grads };
                    time_training(net, &infill_pool, batch, cfg, seed, &d, f)?
                }
                "object_lstm" | "object_lstm_autodiff" => {
                    let net = SeqRegressorConfig::new(9, 3).with_hidden2(32).init_seeded(seed, &d);
                    params = net.num_params();
                    let f = if name == "object_lstm" { minibatch_grads } else { autodiff_grads };
                    time_training(net, &object_pool, batch, cfg, seed, &d, f)?
                }
                _ => {
                    let net = MlpConfig::new(4, vec![256, 64], 3).init_seeded(seed, &d);
                    params = net.num_params();
                    let f = if name == "fk_mlp" { minibatch_grads } else { autodiff_grads };
                    time_training(net, &fk_pool, batch, cfg, seed, &d, f)?
                }
            };
            runs.push(r.0);
            (first, last) = (r.1, r.2);
            progress.inc(1);
        }
        let (shape, outputs) = match name {
            "infill_lstm" | "infill_lstm_autodiff" => (vec![10, 12], 12),
            "object_lstm" | "object_lstm_autodiff" => (vec![10, 9], 3),
            _ => (vec![4], 3),
        };
        let median = summarize(&runs).map_or(0.0, |s| s.median);
        out.insert(
            name.to_string(),
            LearnBench {
                train_samples_per_second: median,
                runs,
                batch,
                input_shape: shape,
                outputs,
                params,
                loss_first: first,
                loss_last: last,
            },
        );
    }
    Ok(out)
}
