//! What a planning baseline does, sub-task by sub-task, with the simulated expert acting.
//!
//! Runs one episode in arm mode with RRT-Connect planning once per sub-task (as `virl rollout
//! --planning subtask` does) and prints every step where something changes: the expert's phase
//! and goal, the TCP, the routine, the rule events, and any object that is not held moving by
//! more than 5 mm in the step (the arm pushing it); on pouring, the liquid particles in each
//! bottle and container. `PROBE_ALL=1` prints every step; `PROBE_HAND=1` runs the episode in hand mode; `PROBE_STEP=1` plans per step instead; `PROBE_SET=KEY=VALUE,…` overrides scene keys;
//! `PROBE_SPEED=F` scales the planner's limits (`--planner-speed`), `PROBE_MOVEIT=1` times its
//! motions with the robot's MoveIt limits (`--planner-limits moveit`). With `mapper` the same
//! trace for the neuro-symbolic mapper, whose FK network is `PROBE_FK=DIR` (`virl train fk`); with
//! `dls` for the environments' DLS IK.
//!
//! ```text
//! cargo run --release -p virl-agents --example subtask_probe -- onion|pour SEED [rrt|rrt-connect|mapper|dls]
//! ```

use std::sync::{Arc, Mutex};
use virl_agents::planning::controller::{Execution, PlannerController, PlannerKind, Timing};

use virl_env::controller::{ArmController, SceneObject, TcpTarget};
use virl_env::{Env, TaskConfig, TaskEnv};

/// The controller shared with the probe, which reads the planner's counters at the end.
enum Probed {
    Planner(Box<PlannerController>),
    Mapper(Box<virl_agents::mapper::controller::MapperController>),
    Dls(virl_env::DlsIkController),
}

impl Probed {
    fn get(&mut self) -> &mut dyn ArmController {
        match self {
            Probed::Planner(p) => p.as_mut(),
            Probed::Mapper(m) => m.as_mut(),
            Probed::Dls(d) => d,
        }
    }
}

struct Shared(Arc<Mutex<Probed>>);

impl ArmController for Shared {
    fn joint_command(
        &mut self,
        robot: &virl_robots::Robot,
        tcp_link: usize,
        world_from_root: &nalgebra::Isometry3<f64>,
        q: &[f64],
        target: &TcpTarget,
    ) -> Result<Vec<f64>, virl_env::EnvError> {
        self.0.lock().unwrap_or_else(|p| p.into_inner()).get().joint_command(
            robot,
            tcp_link,
            world_from_root,
            q,
            target,
        )
    }

    fn reset(&mut self) {
        self.0.lock().unwrap_or_else(|p| p.into_inner()).get().reset()
    }

    fn set_goal(&mut self, goal: Option<TcpTarget>) {
        self.0.lock().unwrap_or_else(|p| p.into_inner()).get().set_goal(goal)
    }

    fn set_objects(&mut self, objects: &[SceneObject]) {
        self.0.lock().unwrap_or_else(|p| p.into_inner()).get().set_objects(objects)
    }

    fn name(&self) -> &'static str {
        "probe"
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let task = args.first().ok_or("usage: subtask_probe onion|pour SEED [rrt|rrt-connect|mapper|dls]")?;
    let seed: u64 = args.get(1).ok_or("a seed")?.parse()?;
    let choice = args.get(2).map(String::as_str);
    let kind = match choice {
        Some("rrt") => PlannerKind::Rrt,
        _ => PlannerKind::RrtConnect,
    };
    let all = std::env::var_os("PROBE_ALL").is_some();
    let mut spec = virl_scenes::SceneSpec::defaults(virl_scenes::SceneKind::from_name(task)?);
    // PROBE_SET=KEY=VALUE[,KEY=VALUE…]: scene overrides, as `--set`.
    if let Ok(sets) = std::env::var("PROBE_SET") {
        for set in sets.split(',').filter(|s| !s.is_empty()) {
            spec.apply_override(set)?;
        }
    }
    let speed: f64 = std::env::var("PROBE_SPEED").ok().map(|s| s.parse()).transpose()?.unwrap_or(1.0);
    let timing = if std::env::var_os("PROBE_MOVEIT").is_some() { Timing::Moveit } else { Timing::Urdf };
    let probed = if choice == Some("dls") {
        Probed::Dls(virl_env::DlsIkController::default())
    } else if choice == Some("mapper") {
        let dir = std::env::var_os("PROBE_FK").ok_or("mapper: PROBE_FK=DIR, the robot's FK network")?;
        let fk = virl_agents::mapper::fk::FkModel::load(dir.as_ref(), &virl_agents::nn::device(0))?;
        Probed::Mapper(Box::new(virl_agents::mapper::controller::MapperController::new(fk, None)))
    } else {
        Probed::Planner(Box::new(
            PlannerController::new(kind, &spec, seed)?
                .with_execution(if std::env::var_os("PROBE_STEP").is_some() {
                    Execution::PerStep
                } else {
                    Execution::SubTask
                })
                .with_timing(timing)?
                .with_speed(speed)?,
        ))
    };
    let config = TaskConfig { early_termination: true, ..TaskConfig::default() };
    let shared = Arc::new(Mutex::new(probed));
    // PROBE_HAND=1: the same episode in hand mode (no controller), for comparison.
    let mode = if std::env::var_os("PROBE_HAND").is_some() {
        virl_scenes::EffectorMode::Hand
    } else {
        virl_scenes::EffectorMode::Arm
    };
    let mut env = TaskEnv::new(spec, mode, config)?.with_controller(Box::new(Shared(shared.clone())));
    env.reset(Some(seed))?;
    let mut expert = virl_env::expert::HumanExpert::new(virl_env::expert::subjects()[0].clone());
    let positions = |env: &TaskEnv| -> Vec<nalgebra::Vector3<f64>> {
        let s = env.scene().expect("reset");
        (0..s.objects().len()).map(|i| s.object_pose(i).translation.vector).collect()
    };
    let mut last_phase = None;
    let mut last_goal = None;
    for k in 0.. {
        let (a, phase) = expert.act(&env);
        let goal = expert.goal();
        env.set_goal(goal);
        let before = positions(&env);
        let step = env.step(&a)?;
        let after = positions(&env);
        let scene = env.scene().ok_or("no scene")?;
        let tcp = scene.tcp_pose().translation.vector;
        let held = scene.held();
        let pushed: Vec<String> = (0..after.len())
            .filter(|&i| Some(i) != held && (after[i] - before[i]).norm() > 0.005)
            .map(|i| {
                format!(
                    "{} moved {:.1} cm to ({:.3}, {:.3}, {:.3})",
                    scene.objects()[i].name,
                    100.0 * (after[i] - before[i]).norm(),
                    after[i].x,
                    after[i].y,
                    after[i].z
                )
            })
            .collect();
        let liquid = if scene.kind == virl_scenes::SceneKind::Pour {
            use virl_scenes::Region::*;
            let inside: Vec<usize> = (0..after.len()).map(|i| scene.particles_in_bottle(i)).collect();
            format!(
                "liquid: bottles {inside:?} blue {} black {} bin {}",
                scene.particles_in(BlueContainer),
                scene.particles_in(BlackContainer),
                scene.particles_in(Bin)
            )
        } else {
            String::new()
        };
        // How far the held object's axis leans from the vertical, degrees.
        let lean = held.map(|h| {
            let up = scene.object_pose(h).rotation * nalgebra::Vector3::z();
            format!(" lean {:.0}°", up.z.clamp(-1.0, 1.0).acos().to_degrees())
        });
        let liquid = liquid + &lean.unwrap_or_default();
        let changed = last_phase != Some(phase) || goal.map(|g| (g * 1000.0).map(f64::round)) != last_goal;
        if all || changed || !step.info.events.is_empty() || !pushed.is_empty() {
            let g = goal.map(|g| format!("({:.3}, {:.3}, {:.3})", g.x, g.y, g.z)).unwrap_or_else(|| "-".into());
            println!(
                "{k:4} {phase:?} goal {g} tcp ({:.3}, {:.3}, {:.3}) held {held:?} {:?} {:?} {} {liquid}",
                tcp.x,
                tcp.y,
                tcp.z,
                step.info.routine,
                step.info.events,
                pushed.join("; ")
            );
        }
        last_phase = Some(phase);
        last_goal = goal.map(|g| (g * 1000.0).map(f64::round));
        if step.terminated || step.truncated {
            if let Probed::Planner(p) = &*shared.lock().unwrap_or_else(|p| p.into_inner()) {
                println!("planner: {:?}", p.counters);
            }
            println!(
                "end at step {k}: success {}, dealt with {} of {}, right {}, poured {:?}",
                step.info.success,
                step.info.dealt_with,
                step.info.objects,
                env.objects_right(),
                env.progress().poured
            );
            break;
        }
    }
    Ok(())
}
