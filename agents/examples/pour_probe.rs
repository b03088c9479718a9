//! Where does a learned pouring policy fail in hand mode?
//!
//! Runs the policy alone in the scenes of a held-out folder (as `virl eval` does) and prints,
//! per episode, the rule events with the step and the TCP, then every bottle's liquid (in the
//! right container, the wrong one, spilt, left in the bottle) and where it ended; beside it, the
//! TCP where the demonstrator's tilts began in the same scene. `PROBE_TRACE=1` prints every
//! step; `PROBE_ARM=1` runs arm mode with the environment's DLS IK instead of hand mode, `PROBE_FK=DIR`
//! arm mode through the mapper with that FK network (`PROBE_SETTLE=N`: each step waits up to N
//! more control periods for the arm); `PROBE_FLING=1` prints every object
//! moving faster than 1.5 m/s above the floor; `PROBE_INPUT=1` prints the policy's input every step; `PROBE_OBJ=K` object K's position, speed
//! and region every step; `PROBE_PREV_TOOL=1` gives the policy, as its previous action, how the end
//! effector it sees moved (the tool's own motion, lag included) instead of `bc::previous_action`;
//! `PROBE_IK=1` (with `PROBE_FK`) prints every mapper command that the true FK puts 1 cm or more
//! from its target, or that asks a joint for more than its velocity limit in one control period.
//!
//! ```text
//! cargo run --release -p virl-agents --example pour_probe -- HELD_OUT_DIR MODEL_DIR [EPISODES]
//! ```

use std::path::PathBuf;

use anyhow::{Result, bail};
use virl_agents::rl::bc::StatePolicy;
use virl_agents::rl::load_policy;
use virl_env::demos::{read_demo, validate_dir};
use virl_env::{Env, TaskConfig, TaskEnv};

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 2 {
        bail!("usage: pour_probe HELD_OUT_DIR MODEL_DIR [EPISODES]");
    }
    let (dir, model) = (PathBuf::from(&args[0]), PathBuf::from(&args[1]));
    let limit: usize = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(5);
    let device = virl_agents::nn::device(0);
    let loaded = load_policy(&model, &device)?;
    let policy: &dyn StatePolicy = loaded.policy.as_ref();
    let summary = validate_dir(&dir)?;
    let trace = std::env::var_os("PROBE_TRACE").is_some();
    // PROBE_ARM: arm mode with the environment's own controller (the DLS IK) instead.
    // PROBE_FK=DIR: arm mode through the mapper with that FK network.
    let fk = std::env::var_os("PROBE_FK").map(PathBuf::from);
    let arm = std::env::var_os("PROBE_ARM").is_some() || fk.is_some();
    let sent = std::env::var_os("PROBE_SENT").is_some();
    let fling = std::env::var_os("PROBE_FLING").is_some();
    let prev_tool = std::env::var_os("PROBE_PREV_TOOL").is_some();
    for f in summary.files.iter().take(limit) {
        let demo = read_demo(f)?;
        let kind = virl_scenes::SceneKind::from_name(&demo.task)?;
        let mut spec = virl_scenes::SceneSpec::defaults(kind);
        for (k, v) in &demo.spec {
            spec.set(k, *v, &f.display().to_string())?;
        }
        // The demonstrator's tilts: the expert's TCP at the first step of each pouring phase.
        let mut last = None;
        let mut tilts = Vec::new();
        for s in &demo.steps {
            let phase = s.phase.map(|p| format!("{p:?}"));
            if phase.as_deref().is_some_and(|p| p.contains("Pour") || p.contains("Tilt"))
                && last.as_deref().is_none_or(|p: &str| !(p.contains("Pour") || p.contains("Tilt")))
                && let Some(st) = &s.s_star
            {
                tilts.push(format!("{:.3},{:.3},{:.3}", st[0], st[1], st[2]));
            }
            last = phase;
        }
        println!("== {} (seed {}): demonstrator tilts at {}", f.display(), demo.seed, tilts.join(" | "));
        let arm_settle = std::env::var("PROBE_SETTLE").ok().map(|s| s.parse()).transpose()?.unwrap_or(0);
        let config = TaskConfig {
            horizon: virl_env::demos::DEMO_HORIZON,
            early_termination: true,
            arm_settle,
            ..TaskConfig::default()
        };
        let mode = if arm { virl_scenes::EffectorMode::Arm } else { virl_scenes::EffectorMode::Hand };
        let mut env = TaskEnv::new(spec, mode, config)?;
        if let Some(fk) = &fk {
            let fk = virl_agents::mapper::fk::FkModel::load(fk, &device)?;
            let mapper = Box::new(virl_agents::mapper::controller::MapperController::new(fk, None));
            env = if std::env::var_os("PROBE_IK").is_some() {
                env.with_controller(Box::new(Watch { inner: mapper, dt: TaskConfig::default().control_period }))
            } else {
                env.with_controller(mapper)
            };
        }
        let (mut obs, _) = env.reset(Some(demo.seed))?;
        let mut previous = [0.0; 3];
        for k in 0.. {
            if sent {
                // The policy sees where the tool was sent (and a held object with it).
                let shift = env.setpoint() - env.scene().expect("reset").tcp_pose().translation.vector;
                (0..3).for_each(|j| obs[j] += shift[j]);
                if obs[virl_env::Observation::HELD] > 0.5 {
                    (0..3).for_each(|j| obs[virl_env::Observation::OBJ.start + j] += shift[j]);
                }
            }
            let x = policy.input_from_obs(&env, &obs, &previous).expect("the task's observation");
            let a = policy.act(&x);
            if std::env::var_os("PROBE_INPUT").is_some() {
                let xs: Vec<String> = x.iter().map(|v| format!("{v:.3}")).collect();
                println!("    {k:3} input {}", xs.join(" "));
            }
            let (step, next) = virl_agents::rl::bc::step_acting(&mut env, policy.extras(), &obs, &a)?;
            if trace {
                println!(
                    "    {k:3} tcp {:.3},{:.3},{:.3} obj {:.3},{:.3},{:.3} a {:+.3},{:+.3},{:+.3} fill {:.2} {:?}",
                    step.obs[0],
                    step.obs[1],
                    step.obs[2],
                    step.obs[virl_env::Observation::OBJ.start],
                    step.obs[virl_env::Observation::OBJ.start + 1],
                    step.obs[virl_env::Observation::OBJ.start + 2],
                    a[0],
                    a[1],
                    a[2],
                    x[11.min(x.len() - 1)],
                    step.info.routine
                );
            }
            // PROBE_OBJ=K: object K's position and speed every step.
            if let Some(i) = std::env::var("PROBE_OBJ").ok().and_then(|v| v.parse::<usize>().ok()) {
                let scene = env.scene().expect("reset");
                let at = scene.object_pose(i).translation.vector;
                println!(
                    "    {k:3} object {i} at {:.3},{:.3},{:.3} {:.2} m/s {:?}",
                    at.x,
                    at.y,
                    at.z,
                    scene.object_velocity(i).norm(),
                    scene.region_of(i)
                );
            }
            // PROBE_FLING=1: every object moving faster than 1.5 m/s, with the TCP.
            if fling {
                let scene = env.scene().expect("reset");
                for (i, o) in scene.objects().iter().enumerate() {
                    let v = scene.object_velocity(i);
                    let at = scene.object_pose(i).translation.vector;
                    if v.norm() > 1.5 && at.z > 0.5 {
                        println!(
                            "  step {k:3}: {} at {:.3},{:.3},{:.3} moves at {:.1} m/s, tcp {:.3},{:.3},{:.3}",
                            o.name,
                            at.x,
                            at.y,
                            at.z,
                            v.norm(),
                            step.obs[0],
                            step.obs[1],
                            step.obs[2]
                        );
                    }
                }
            }
            for e in &step.info.events {
                println!("  step {k:3}: {e:<28} tcp {:.3},{:.3},{:.3}", step.obs[0], step.obs[1], step.obs[2]);
            }
            let next = if prev_tool {
                let seen = |o: &[f64]| virl_agents::rl::bc::observed_ee(kind, policy.extras(), o);
                match (seen(&obs), seen(&step.obs)) {
                    (Some(a), Some(b)) => [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
                    _ => [0.0; 3],
                }
            } else {
                next
            };
            (obs, previous) = (step.obs, next);
            if step.terminated || step.truncated {
                println!(
                    "  end at step {k}: success {}, dealt with {} / {}",
                    step.info.success, step.info.dealt_with, step.info.objects
                );
                let snap = env.task_snapshot().expect("a task");
                let names: Vec<String> = env.scene().expect("scene").objects().iter().map(|o| o.name.clone()).collect();
                let scene = env.scene().expect("scene");
                for (i, (o, name)) in snap.objects.iter().zip(&names).enumerate() {
                    let l = o.liquid;
                    let at = scene.object_pose(i).translation.vector;
                    println!(
                        "  {name:<10} {:?} in {:?} at {:.3},{:.3},{:.3}: right {} wrong {} spilt {} in bottle {} of {}",
                        o.label, o.region, at.x, at.y, at.z, l.in_right, l.in_wrong, l.spilt, l.in_bottle, l.initial
                    );
                }
                break;
            }
        }
    }
    Ok(())
}

/// Delegates to a controller, printing the commands that miss their target by 1 cm or more
/// (true FK) or that ask a joint for more than its velocity limit allows in one control period.
struct Watch {
    inner: Box<dyn virl_env::ArmController + Send>,
    dt: f64,
}

impl virl_env::ArmController for Watch {
    fn joint_command(
        &mut self,
        robot: &virl_robots::Robot,
        tcp_link: usize,
        world_from_root: &nalgebra::Isometry3<f64>,
        q: &[f64],
        target: &virl_env::controller::TcpTarget,
    ) -> Result<Vec<f64>, virl_env::EnvError> {
        let cmd = self.inner.joint_command(robot, tcp_link, world_from_root, q, target)?;
        let poses = robot.link_poses_unchecked(&cmd);
        let miss = ((world_from_root * poses[tcp_link]).translation.vector - target.position).norm();
        // The joint asked for the most against its limit (`q` is the previous command).
        let mut worst = (0.0, String::new());
        for j in robot.joints() {
            if let (Some(d), Some(l)) = (j.dof_index, j.limits.as_ref()) {
                let r = (cmd[d] - q[d]).abs() / (l.velocity * self.dt);
                if r > worst.0 {
                    worst = (r, j.name.clone());
                }
            }
        }
        if miss >= 0.01 || worst.0 > 1.0 {
            let p = target.position;
            println!(
                "      ik: target {:.3},{:.3},{:.3} miss {:.1} mm, {} at {:.2}x its velocity limit",
                p.x,
                p.y,
                p.z,
                miss * 1e3,
                worst.1,
                worst.0
            );
        }
        Ok(cmd)
    }

    fn reset(&mut self) {
        self.inner.reset()
    }

    fn name(&self) -> &'static str {
        self.inner.name()
    }
}
