//! `virl bench`: physics throughput of the scenes with the arm moving.
//!
//! Each scene runs the scripted pick-and-place (IK every 0.1 s, joint motors, contacts, liquid)
//! in back-to-back episodes of fixed simulated length; building each episode's scene is included
//! in the wall time. Reported: physics steps per wall second and simulated seconds per wall
//! second, with the scene's size and the machine's load so numbers can be compared in one run.

use std::time::Instant;

use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use virl_scenes::demo::PickPlace;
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
    let dt = spec.get("physics.dt");
    let total_steps = (total_sim_seconds / dt).round() as u64;
    let steps_per_tick = (virl_scenes::demo::CONTROL_PERIOD / dt).round().max(1.0) as u64;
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
        for i in 0..n {
            if i % steps_per_tick == 0 {
                script.tick(&mut scene)?;
            }
            scene.step()?;
        }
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
