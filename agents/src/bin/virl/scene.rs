//! `virl scene` and `virl check-env`.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;
use serde_json::{Value, json};
use virl_agents::record::SceneRecorder;
use virl_env::fsio::Existing;
use virl_env::scripted::PickPlace;
use virl_scenes::{EffectorMode, ObjectKind, Region, Scene, SceneKind};

use crate::Report;
use crate::args::{Mode, SceneSettings, Task, progress_bar};

/// `virl scene`.
#[derive(Args, Debug)]
pub struct SceneArgs {
    /// The scene.
    #[arg(value_enum)]
    scene: Task,
    /// Simulated seconds, in (0, 3600].
    #[arg(long, default_value_t = 10.0, allow_hyphen_values = true)]
    seconds: f64,
    /// Random seed (object placement, blemishes, colours).
    #[arg(long, default_value_t = 0, allow_hyphen_values = true)]
    seed: u64,
    #[command(flatten)]
    settings: SceneSettings,
    /// Write a Rerun recording to this .rrd file.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Replace the --record file if it exists.
    #[arg(long)]
    force: bool,
}

/// `virl check-env`.
#[derive(Args, Debug)]
pub struct CheckEnvArgs {
    /// The task.
    #[arg(value_enum)]
    task: Task,
    /// hand (a free kinematic hand) or arm (the cobot through the DLS IK controller).
    #[arg(long, value_enum, default_value = "hand")]
    mode: Mode,
    #[command(flatten)]
    settings: SceneSettings,
}

/// Simulates a scene with the scripted pick-and-place.
pub fn scene(args: SceneArgs) -> Result<Report> {
    let SceneArgs { scene, seconds, seed, settings, record, force } = args;
    let existing = if force { Existing::Replace } else { Existing::Refuse };
    if !(seconds.is_finite() && seconds > 0.0 && seconds <= 3600.0) {
        bail!("--seconds {seconds:?}: must be in (0, 3600]");
    }
    let spec = settings.build(scene.into())?;
    let mut sim = Scene::new(&spec, seed, EffectorMode::Arm)?;
    let mut script = PickPlace::new(&sim)?;
    let mut recorder = match &record {
        Some(path) => Some(SceneRecorder::create(path, &sim, existing)?),
        None => None,
    };
    let record_every = ((1.0 / 30.0) / sim.dt()).round().max(1.0) as u64;
    let total = (seconds / sim.dt()).round() as u64;
    let progress = progress_bar(total, "simulating");
    let mut events_logged = 0;
    if let Some(r) = recorder.as_mut() {
        r.log(&sim)?;
    }
    script.run(&mut sim, seconds, |sim, script| -> Result<()> {
        if virl_env::fsio::interrupted() {
            bail!("interrupted: no recording was written");
        }
        if let Some(r) = recorder.as_mut() {
            while events_logged < script.events.len() {
                r.event(sim, &format!("phase: {:?}", script.events[events_logged].phase))?;
                events_logged += 1;
            }
            if sim.steps() % record_every == 0 {
                r.log(sim)?;
            }
        }
        progress.inc(1);
        Ok(())
    })?;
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
    Ok(Report::new(value, |value| {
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
    }))
}

/// Runs the environment checker on a task.
pub fn check_env(args: CheckEnvArgs) -> Result<Report> {
    let spec = args.settings.build(args.task.into())?;
    let mode: EffectorMode = args.mode.into();
    let config = virl_env::TaskConfig::default();
    let steps = config.horizon + 5;
    let mut env = virl_env::TaskEnv::new(spec, mode, config)?;
    let report = virl_env::check_env(&mut env, steps);
    let value = serde_json::to_value(&report)?;
    let out = Report::new(value, |_| {
        let mut s = format!("{}: {}\n", report.env, if report.passed { "all checks passed" } else { "FAILED" });
        for c in &report.checks {
            s += &format!("  [{}] {}: {}\n", if c.passed { "ok" } else { "FAIL" }, c.name, c.detail);
        }
        s
    });
    if !report.passed {
        let failed = report.checks.iter().filter(|c| !c.passed).count();
        return Ok(out.failed(format!("{}: {failed} check(s) failed", report.env)));
    }
    Ok(out)
}
