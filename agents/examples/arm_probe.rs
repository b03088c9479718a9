//! Where the arm controllers spend their steps on the onion line, the simulated expert acting
//! (seeds 1000–1009): per controller (the mapper, the DLS IK, RRT per step), the steps in each
//! of the expert's phases, the tracking error (the TCP after a step against where the action
//! asked it to go), how often a joint's command is more than its velocity limit allows in one
//! control step (the motors then slow every joint together, and the arm lags the expert), by
//! joint and by phase, and the tool's path and the joints' motion by phase (the 100 ms
//! samples the rollout metrics use).
//!
//! With `open`, instead: the mapper's and the DLS IK's commands along the human's own hand path
//! (hand mode), each from the last command as if the arm had followed it, and how often the path
//! itself asks a joint for more than its velocity limit.
//!
//! `cargo run --release -p virl-agents --example arm_probe -- FK_DIR [open]` (a Sawyer FK
//! network, `virl train fk`).

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

use virl_env::{Env, TaskConfig, TaskEnv};

#[derive(Default)]
struct Tally {
    commands: usize,
    over_limit: usize,
    per_joint: BTreeMap<String, usize>,
    /// The expert's phase of the step under way (set by the loop), and the over-limit joints by it.
    phase: String,
    per_phase: BTreeMap<String, usize>,
}

/// Delegates to a controller, counting the commands beyond a control step's velocity limits.
struct Watch {
    inner: Box<dyn virl_env::ArmController + Send>,
    tally: Arc<Mutex<Tally>>,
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
        let mut t = self.tally.lock().unwrap_or_else(|p| p.into_inner());
        t.commands += 1;
        let mut over = false;
        for j in robot.joints() {
            if let (Some(d), Some(l)) = (j.dof_index, j.limits.as_ref())
                && (cmd[d] - q[d]).abs() > l.velocity * self.dt
            {
                *t.per_joint.entry(j.name.clone()).or_default() += 1;
                let key = format!("{} {}", t.phase, j.name);
                *t.per_phase.entry(key).or_default() += 1;
                over = true;
            }
        }
        t.over_limit += usize::from(over);
        Ok(cmd)
    }

    fn reset(&mut self) {
        self.inner.reset()
    }

    fn name(&self) -> &'static str {
        self.inner.name()
    }
}

/// Each controller's commands along the human's own hand path (hand mode, the same seeds), each
/// from the last command as if the arm had followed it: how often the path itself asks a joint
/// for more than its velocity limit in a control step, whatever the arm's lag.
fn open_loop(fk_dir: &str) -> Result<(), Box<dyn std::error::Error>> {
    let device = virl_agents::nn::device(0);
    let spec = virl_scenes::SceneSpec::defaults(virl_scenes::SceneKind::Onion);
    let config = TaskConfig { early_termination: true, ..TaskConfig::default() };
    let dt = config.control_period;
    // The arm's frame, link and home, from an arm-mode scene.
    let mut arm_env = TaskEnv::new(spec.clone(), virl_scenes::EffectorMode::Arm, config.clone())?;
    arm_env.reset(Some(1000))?;
    let scene = arm_env.scene().ok_or("no scene")?;
    let arm = scene.arm().ok_or("no arm")?;
    let (robot, world_from_root) = (arm.robot.clone(), arm.world_from_root);
    let tcp_link = robot.link_index(arm.which.tcp_link())?;
    let home = scene.arm_joints().ok_or("no arm")?;
    for name in ["mapper", "dls"] {
        let mut c: Box<dyn virl_env::ArmController + Send> = if name == "mapper" {
            let fk = virl_agents::mapper::fk::FkModel::load(std::path::Path::new(fk_dir), &device)?;
            Box::new(virl_agents::mapper::controller::MapperController::new(fk, None))
        } else {
            Box::new(virl_env::DlsIkController::default())
        };
        let mut hand = TaskEnv::new(spec.clone(), virl_scenes::EffectorMode::Hand, config.clone())?;
        let (mut commands, mut over) = (0usize, 0usize);
        let mut per_joint = BTreeMap::<String, usize>::new();
        let mut motion = 0.0;
        for e in 0..10u64 {
            hand.reset(Some(1000 + e))?;
            c.reset();
            let mut expert = virl_env::expert::HumanExpert::new(virl_env::expert::subjects()[0].clone());
            let mut q = home.clone();
            loop {
                let (a, _) = expert.act(&hand);
                let step = hand.step(&a)?;
                let position = hand.scene().ok_or("no scene")?.tcp_pose().translation.vector;
                let target = virl_env::controller::TcpTarget {
                    position,
                    orientation: virl_robots::Orientation::Axis {
                        local: nalgebra::Vector3::z(),
                        world: -nalgebra::Vector3::z(),
                    },
                    last_joint_offset: 0.0,
                };
                let cmd = c.joint_command(&robot, tcp_link, &world_from_root, &q, &target)?;
                commands += 1;
                let mut beyond = false;
                for j in robot.joints() {
                    if let (Some(d), Some(l)) = (j.dof_index, j.limits.as_ref())
                        && (cmd[d] - q[d]).abs() > l.velocity * dt
                    {
                        *per_joint.entry(j.name.clone()).or_default() += 1;
                        beyond = true;
                    }
                }
                over += usize::from(beyond);
                motion += cmd.iter().zip(&q).map(|(a, b)| (a - b).abs().to_degrees()).sum::<f64>();
                q = cmd;
                if step.terminated || step.truncated {
                    break;
                }
            }
        }
        println!(
            "{name}, along the human's own path: commands beyond a step's velocity limit {over} of {commands} ({:.1} %), by joint {per_joint:?}; joint motion {motion:.0} deg",
            100.0 * over as f64 / commands.max(1) as f64
        );
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let fk_dir = std::env::args().nth(1).ok_or("usage: arm_probe FK_DIR [open]")?;
    if std::env::args().nth(2).as_deref() == Some("open") {
        return open_loop(&fk_dir);
    }
    let device = virl_agents::nn::device(0);
    let spec = virl_scenes::SceneSpec::defaults(virl_scenes::SceneKind::Onion);
    for name in ["mapper", "dls", "rrt"] {
        let inner: Box<dyn virl_env::ArmController + Send> = match name {
            "mapper" => {
                let fk = virl_agents::mapper::fk::FkModel::load(std::path::Path::new(&fk_dir), &device)?;
                Box::new(virl_agents::mapper::controller::MapperController::new(fk, None))
            }
            "rrt" => Box::new(virl_agents::planning::controller::PlannerController::new(
                virl_agents::planning::controller::PlannerKind::Rrt,
                &spec,
                0,
            )?),
            _ => Box::new(virl_env::DlsIkController::default()),
        };
        let tally = Arc::new(Mutex::new(Tally::default()));
        let config = TaskConfig { early_termination: true, ..TaskConfig::default() };
        let dt = config.control_period;
        let watch = Box::new(Watch { inner, tally: tally.clone(), dt });
        let mut env = TaskEnv::new(spec.clone(), virl_scenes::EffectorMode::Arm, config)?.with_controller(watch);
        let mut phases = BTreeMap::<String, usize>::new();
        // Per phase: the tool's path (m) and the joints' motion (degrees) over the 100 ms samples.
        let mut motion = BTreeMap::<String, (f64, f64)>::new();
        let (mut error, mut steps) = (0.0, 0usize);
        for e in 0..10u64 {
            env.reset(Some(1000 + e))?;
            let mut expert = virl_env::expert::HumanExpert::new(virl_env::expert::subjects()[0].clone());
            loop {
                let (a, phase) = expert.act(&env);
                tally.lock().unwrap_or_else(|p| p.into_inner()).phase = format!("{phase:?}");
                *phases.entry(format!("{phase:?}")).or_default() += 1;
                let before = env.scene().ok_or("no scene")?.tcp_pose().translation.vector;
                let q0 = env.scene().ok_or("no scene")?.arm_joints().unwrap_or_default();
                let mut last = (q0, before);
                let step = env.step(&a)?;
                let m = motion.entry(format!("{phase:?}")).or_default();
                for (q, p) in env.last_step_samples() {
                    m.0 += (p - last.1).norm();
                    m.1 += q.iter().zip(&last.0).map(|(a, b)| (a - b).abs().to_degrees()).sum::<f64>();
                    last = (q.clone(), *p);
                }
                let after = env.scene().ok_or("no scene")?.tcp_pose().translation.vector;
                error += (after - before - nalgebra::Vector3::new(a[0], a[1], a[2])).norm();
                steps += 1;
                if step.terminated || step.truncated {
                    break;
                }
            }
        }
        let t = tally.lock().unwrap_or_else(|p| p.into_inner());
        println!(
            "{name}: {steps} steps, tracking error {:.1} mm per step; commands beyond a step's velocity limit: {} of {} ({:.1} %), by joint {:?}",
            1000.0 * error / steps as f64,
            t.over_limit,
            t.commands,
            100.0 * t.over_limit as f64 / t.commands.max(1) as f64,
            t.per_joint
        );
        println!("{name}: steps by the expert's phase {phases:?}");
        println!("{name}: over-limit joints by phase {:?}", t.per_phase);
        let total = motion.values().fold((0.0, 0.0), |t, m| (t.0 + m.0, t.1 + m.1));
        println!(
            "{name}: tool path (m) and joint motion (deg) by phase, total {:.2} m {:.0} deg: {}",
            total.0,
            total.1,
            motion.iter().map(|(k, m)| format!("{k} {:.2} {:.0}", m.0, m.1)).collect::<Vec<_>>().join(", ")
        );
    }
    Ok(())
}
