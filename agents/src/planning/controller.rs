//! The planning baselines as arm controllers of the task environments: every control step, the
//! target's goal configuration from the standard full-chain IK, and a collision-free path to it
//! from the current command, executed by the joint motors.
//!
//! - [`PlannerKind::RrtConnect`], the paper's pouring baseline (MoveIt's default planner):
//!   RRT-Connect in joint space from the current command to the goal's IK solution.
//! - [`PlannerKind::Rrt`], the paper's onion baseline: RRT in the workspace (the TCP's position,
//!   in a box around the start and the goal), each node's joints from the full-chain IK
//!   warm-started at its parent's, each edge checked in joint space.
//!
//! Both check configurations against the scene's fixtures and the arm itself with
//! [`ArmCollisionChecker`] (clearance 1 cm; per step the held object is not part of the check), simplify
//! the path (OMPL's `simplifySolution`; MoveIt does the same before executing), and return the
//! point of the path the joints reach within one control step at their velocity limits, so
//! the motors follow the path and never cut a corner of it. Planning again every step follows a
//! target that moves every step.
//!
//! Choices a user should know:
//! - when the straight joint-space motion to the goal is collision-free it is taken without
//!   sampling (what a planner converges to in free space after simplification);
//! - the goal's IK starts from the last goal's solution, and again from the episode's first
//!   configuration when that does not converge (the planner may go to any solution);
//! - a goal the IK cannot reach or that collides is replaced by the nearest point short of it on
//!   the way from the tool that the arm can take, in tenths of the way (the bottom of the tray
//!   with the gripper's clearance: the arm goes as low as it can); with no such point the arm
//!   holds its command for that step, as it does when a plan fails;
//! - when the current command itself is in collision (the arm pushed into a fixture), the arm
//!   moves straight to the goal, as the DLS controller does;
//! - planning is bounded by iterations, not wall time, so a seed gives the same path on any
//!   machine; the planners' seed is the controller's seed plus the step count.
//!
//! Two ways of following the actor ([`Execution`]):
//! - [`Execution::SubTask`], the paper's set-up (MoveIt plans once per sub-task and executes
//!   the whole trajectory): when the actor says where its motion ends
//!   ([`ArmController::set_goal`]: the simulated expert gives each reach's end — above the
//!   onion, the grasp, the lift, the inspection point, the bin, the tray, the container), the
//!   controller plans from its command to that goal's IK solution once, always with the planner
//!   (no straight-line shortcut: what the planner finds, simplified), and follows that path,
//!   timed as [`Timing`] says (the joints' URDF velocity limits, or the robot's MoveIt
//!   velocity and acceleration limits), until the goal changes by more than 1 cm; the per-step
//!   targets are then ignored. While the task's routines turn the last joint (inspecting, pouring), and
//!   when the actor gives no goal (a learned policy) or the goal cannot be planned to, it
//!   works per step. A goal that collides or that the IK misses is replaced by the nearest
//!   point short of it, in tenths of the way from the tool. The sub-task plans avoid the
//!   scene's movable objects where they are when the plan is made (each object's bounding
//!   cylinder, as a MoveIt planning scene holds them), except the held object and the object
//!   of interest, the one the motion goes to take (MoveIt's pick allows the gripper to touch
//!   it); the held object goes with the tool and is kept clear of the others. A bottle with
//!   liquid in it is kept upright along the path (an orientation path constraint: its axis
//!   within [`MAX_LEAN_RAD`] of the vertical at every state checked), and RRT-Connect then
//!   draws its samples as MoveIt's constraint samplers do, through the IK: a tool position in
//!   the box around the motion, with the orientation the task asks for (uniform joint samples
//!   almost never satisfy the constraint). A routine starts where the sub-task motion left the
//!   tool: the arm, timed by the planner, gets to a goal before the actor's targets do, so the
//!   routine's targets are shifted by how far the tool was from the first of them, until the
//!   next sub-task motion. [`PlannerController::with_speed`] scales the limits a sub-task
//!   motion is timed with (MoveIt's velocity and acceleration scaling factors).
//! - [`Execution::PerStep`] (the default): every step towards that step's target, as described
//!   above.

use std::time::Duration;

use nalgebra::{Isometry3, Vector3};
use virl_env::controller::{ArmController, DlsIkController, SceneObject, TcpTarget, tcp_ik, tcp_ik_with_fallback};
use virl_env::{CONTROL_PERIOD, EnvError};
use virl_robots::planning_limits::PlanningLimits;
use virl_robots::{IkOptions, Robot};
use virl_scenes::collision::{ArmCollisionChecker, Attached, Obstacle};
use virl_scenes::{EffectorMode, Scene, SceneSpec};

use rand::RngExt;
use rand::rngs::StdRng;

use super::{
    JointSpace, PlanOutcome, PlannerConfig, StateValidity, motion_valid, point_at, robot_joint_space, rrt, rrt_connect,
    rrt_connect_sampled, simplify,
};

/// Which planner.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlannerKind {
    /// RRT in the workspace, the joints from the full-chain IK.
    Rrt,
    /// RRT-Connect in joint space.
    RrtConnect,
}

impl PlannerKind {
    /// The controller's name in metrics (`rrt`, `rrt_connect`).
    pub fn name(self) -> &'static str {
        match self {
            PlannerKind::Rrt => "rrt",
            PlannerKind::RrtConnect => "rrt_connect",
        }
    }
}

/// How a planning baseline follows the actor (see the module's description).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Execution {
    /// One plan per sub-task goal, executed whole; per step without a goal.
    SubTask,
    /// Towards every step's target.
    PerStep,
}

impl Execution {
    /// The name in settings and reports (`subtask`, `step`).
    pub fn name(self) -> &'static str {
        match self {
            Execution::SubTask => "subtask",
            Execution::PerStep => "step",
        }
    }
}

/// How a sub-task's planned path is timed ([`Execution::SubTask`]; per step the joints always
/// move at their URDF velocity limits).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Timing {
    /// At the URDF's velocity limits, without an acceleration limit: the planner executes at
    /// the hardware's full speed (the default).
    Urdf,
    /// Within the robot's planning limits (`robots/planning/<robot>.toml`, the velocities and
    /// accelerations of its MoveIt configuration), each segment from rest to rest, and a plan
    /// made again for a moved goal starting from rest: how MoveIt executes its plans.
    Moveit,
}

impl Timing {
    /// The name in settings and reports (`moveit`, `urdf`).
    pub fn name(self) -> &'static str {
        match self {
            Timing::Moveit => "moveit",
            Timing::Urdf => "urdf",
        }
    }
}

/// A goal that moved less than this is the same sub-task, m.
pub const SAME_GOAL_M: f64 = 0.01;

/// Counters of a planning controller since its last reset.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlannerCounters {
    /// Steps whose straight motion to the goal was free.
    pub direct: usize,
    /// Steps that planned and found a path.
    pub planned: usize,
    /// Steps that held the command (goal unreachable or colliding, or no path).
    pub held: usize,
    /// Steps that started in collision and moved straight.
    pub stuck: usize,
    /// Sub-task goals planned to (a path found).
    pub subtask_plans: usize,
    /// Sub-task goals not planned to (unreachable, colliding, or no path): per step instead.
    pub subtask_failed: usize,
    /// Per-step goals the arm could not take, replaced by the nearest point short of them.
    pub shortened: usize,
}

/// A sub-task's motion: its goal and the planned path (`None`: it could not be planned).
struct Motion {
    goal: Vector3<f64>,
    path: Option<Vec<Vec<f64>>>,
    elapsed: f64,
}

/// A planning baseline as an [`ArmController`].
pub struct PlannerController {
    kind: PlannerKind,
    checker: ArmCollisionChecker,
    space: JointSpace,
    ik: IkOptions,
    config: PlannerConfig,
    /// The last goal's IK solution without the last-joint offset (the next IK's warm start).
    base: Option<Vec<f64>>,
    /// The episode's first configuration (the IK's second start).
    home: Option<Vec<f64>>,
    steps: u64,
    seed: u64,
    execution: Execution,
    timing: Timing,
    /// The share of the limits a sub-task motion uses (MoveIt's velocity and acceleration
    /// scaling factors), in (0, 1].
    speed: f64,
    /// The robot's planning limits (for [`Timing::Moveit`]; `None`: no file shipped for it).
    limits: Option<PlanningLimits>,
    goal: Option<TcpTarget>,
    motion: Option<Motion>,
    /// The scene's movable objects, as the environment last gave them.
    objects: Vec<SceneObject>,
    /// In sub-task execution, how far the per-step targets are shifted since the routine
    /// under way began (the tool minus its first target).
    routine_shift: Option<Vector3<f64>>,
    /// What the controller did, since the last reset.
    pub counters: PlannerCounters,
}

/// In a sub-task motion, the most a held bottle with liquid in it may lean from upright, rad
/// (MoveIt's orientation path constraints are commonly given a 0.1 rad tolerance).
pub const MAX_LEAN_RAD: f64 = 0.1;

/// The clearance the baselines keep from fixtures and between links, m.
pub const CLEARANCE_M: f64 = 0.01;

impl PlannerController {
    /// A baseline for the arm of the scene `spec` describes (its fixtures; the objects, which
    /// move, are obstacles only to sub-task plans, as the environment gives them), planning
    /// with `seed`.
    pub fn new(kind: PlannerKind, spec: &SceneSpec, seed: u64) -> crate::Result<PlannerController> {
        let scene = Scene::new(spec, 0, EffectorMode::Arm)?;
        let checker = ArmCollisionChecker::for_scene(&scene, CLEARANCE_M);
        let space = robot_joint_space(checker.robot()).map_err(|e| crate::Error::invalid("planner", e))?;
        let limits = PlanningLimits::builtin(checker.robot()).ok();
        let config = PlannerConfig {
            time_limit: Duration::from_secs(3600),
            max_iterations: 3000,
            seed,
            ..PlannerConfig::default()
        };
        Ok(PlannerController {
            kind,
            checker,
            space,
            ik: DlsIkController::default().options,
            config,
            base: None,
            home: None,
            steps: 0,
            seed,
            execution: Execution::PerStep,
            timing: Timing::Urdf,
            speed: 1.0,
            limits,
            goal: None,
            motion: None,
            objects: Vec::new(),
            routine_shift: None,
            counters: PlannerCounters::default(),
        })
    }

    /// The same controller following the actor as `execution` says.
    pub fn with_execution(mut self, execution: Execution) -> PlannerController {
        self.execution = execution;
        self
    }

    /// The same controller timing its sub-task motions as `timing` says; [`Timing::Moveit`]
    /// needs the robot's shipped planning limits (`robots/planning/<robot>.toml`).
    pub fn with_timing(mut self, timing: Timing) -> crate::Result<PlannerController> {
        if timing == Timing::Moveit && self.limits.is_none() {
            let robot = self.checker.robot().name();
            return Err(crate::Error::invalid(
                "--planner-limits moveit",
                format!("no planning limits are shipped for the {robot} (robots/planning/{robot}.toml)"),
            ));
        }
        self.timing = timing;
        Ok(self)
    }

    /// The same controller moving along its sub-task paths at `speed` times its velocity and
    /// acceleration limits (MoveIt's scaling factors), `speed` in (0, 1].
    pub fn with_speed(mut self, speed: f64) -> crate::Result<PlannerController> {
        if !(speed > 0.0 && speed <= 1.0) {
            return Err(crate::Error::invalid("--planner-speed", format!("{speed}: must be in (0, 1]")));
        }
        self.speed = speed;
        Ok(self)
    }

    /// How it times its sub-task motions.
    pub fn timing(&self) -> Timing {
        self.timing
    }

    /// How it follows the actor.
    pub fn execution(&self) -> Execution {
        self.execution
    }

    /// The goal configuration of `target` (full-chain IK from the last goal's solution, then
    /// from the episode's first configuration), or `None` when the IK misses it or it collides.
    fn goal_configuration(
        &mut self,
        robot: &Robot,
        tcp_link: usize,
        world_from_root: &Isometry3<f64>,
        q: &[f64],
        target: &TcpTarget,
    ) -> Result<Option<Vec<f64>>, EnvError> {
        let start = self.base.clone().filter(|b| b.len() == q.len()).unwrap_or_else(|| q.to_vec());
        let home = self.home.get_or_insert_with(|| q.to_vec()).clone();
        // The goal may be any IK solution: the planner finds the way to it.
        let solution = tcp_ik_with_fallback(robot, tcp_link, world_from_root, target, &start, &home, &self.ik)?;
        let mut goal = solution.q.clone();
        target.turn_last_joint(robot, &mut goal);
        if !solution.converged || !self.checker.is_free(&goal) {
            return Ok(None);
        }
        self.base = Some(solution.q);
        Ok(Some(goal))
    }

    /// The goal configuration of the point nearest to `target` on the way from the tool that
    /// the arm can take, in tenths of the way (the whole way first), with that point's target.
    fn nearest_short_of(
        &mut self,
        robot: &Robot,
        tcp_link: usize,
        world_from_root: &Isometry3<f64>,
        q: &[f64],
        target: &TcpTarget,
    ) -> Result<Option<(Vec<f64>, TcpTarget)>, EnvError> {
        let tcp = (world_from_root * robot.link_poses_unchecked(q)[tcp_link]).translation.vector;
        for tenth in (1..=10).rev() {
            let p = tcp + (target.position - tcp) * (tenth as f64 / 10.0);
            let to = TcpTarget { position: p, ..*target };
            if let Some(g) = self.goal_configuration(robot, tcp_link, world_from_root, q, &to)? {
                return Ok(Some((g, to)));
            }
        }
        Ok(None)
    }

    /// A planned, simplified joint path from `q` to `goal`, or `None`.
    #[allow(clippy::too_many_arguments)]
    fn plan(
        &self,
        robot: &Robot,
        tcp_link: usize,
        world_from_root: &Isometry3<f64>,
        q: &[f64],
        goal: &[f64],
        target: &TcpTarget,
        cfg: &PlannerConfig,
    ) -> Option<Vec<Vec<f64>>> {
        let step = self.resolution();
        let raw = match self.kind {
            PlannerKind::RrtConnect if self.checker.attached().is_some_and(|a| a.max_lean.is_some()) => {
                // Carrying liquid: the samples are drawn as MoveIt's constraint samplers draw
                // them, a tool position in the box around the motion with the orientation the
                // task asks for, through the IK from the start (uniform joint samples almost
                // never keep the bottle upright).
                let from = (world_from_root * robot.link_poses_unchecked(q)[tcp_link]).translation.vector;
                let (lo, hi) = (
                    from.inf(&target.position) - Vector3::repeat(0.4),
                    from.sup(&target.position) + Vector3::repeat(0.4),
                );
                let sampler = |rng: &mut StdRng| {
                    let p = Vector3::from_fn(|i, _| rng.random_range(lo[i]..=hi[i]));
                    let to = TcpTarget { position: p, ..*target };
                    let s = tcp_ik(robot, tcp_link, world_from_root, &to, q, &self.ik).ok()?;
                    s.converged.then_some(s.q)
                };
                match rrt_connect_sampled(&self.space, &self.checker, q, goal, cfg, Some(&sampler)) {
                    Ok(PlanOutcome::Solved { path, .. }) => Some(path),
                    _ => None,
                }
            }
            PlannerKind::RrtConnect => self.joint_path(q, goal, cfg),
            PlannerKind::Rrt => {
                // The workspace path ends at the target's IK from the last node: join the goal.
                self.workspace_path(robot, tcp_link, world_from_root, q, target, cfg).and_then(|mut p| {
                    let last = p.last().expect("starts with q").clone();
                    if motion_valid(&self.checker, &last, goal, step) {
                        p.push(goal.to_vec());
                        Some(p)
                    } else {
                        None
                    }
                })
            }
        }?;
        Some(simplify(&self.checker, &raw, step, cfg.seed, Duration::from_secs(3600)))
    }

    /// The sub-task motion's command for this step, or `None` to work per step.
    fn subtask_command(
        &mut self,
        robot: &Robot,
        tcp_link: usize,
        world_from_root: &Isometry3<f64>,
        q: &[f64],
        target: &TcpTarget,
    ) -> Result<Option<Vec<f64>>, EnvError> {
        let Some(goal_target) = self.goal.filter(|_| target.last_joint_offset == 0.0) else {
            self.motion = None;
            return Ok(None);
        };
        let goal = goal_target.position;
        if self.motion.as_ref().is_none_or(|m| (m.goal - goal).norm() > SAME_GOAL_M) {
            // A goal the arm cannot take (it collides, or the IK misses it: the bottom of the
            // tray with the gripper's clearance) is replaced by the nearest point short of it on
            // the way from the tool that it can, in tenths of the way.
            // Holding one, every other object is an obstacle (the object of interest may then
            // be another one, within 20 cm of the hand).
            let holding = self.objects.iter().any(|o| o.held);
            let obstacles = self
                .objects
                .iter()
                .filter(|o| !o.held && (holding || !o.of_interest))
                .map(|o| o.obstacle.clone())
                .collect();
            self.checker.set_obstacles(obstacles);
            let attached = self.objects.iter().find_map(|o| {
                let pose = o.tcp_from_object?;
                let max_lean = o.holds_liquid.then_some(MAX_LEAN_RAD);
                Some(Attached { link: tcp_link, obstacle: Obstacle { pose, ..o.obstacle.clone() }, max_lean })
            });
            self.checker.set_attached(attached);
            let reachable = self
                .nearest_short_of(robot, tcp_link, world_from_root, q, &goal_target)
                .inspect_err(|_| self.forget_objects())?;
            let path = match reachable {
                Some((g, _)) if !self.checker.is_free(q) => {
                    self.counters.stuck += 1;
                    Some(vec![q.to_vec(), g])
                }
                Some((g, to)) => {
                    let cfg = PlannerConfig { seed: self.seed.wrapping_add(self.steps), ..self.config.clone() };
                    self.plan(robot, tcp_link, world_from_root, q, &g, &to, &cfg)
                }
                None => None,
            };
            self.forget_objects();
            if path.is_some() {
                self.counters.subtask_plans += 1;
            } else {
                self.counters.subtask_failed += 1;
            }
            self.motion = Some(Motion { goal, path, elapsed: 0.0 });
        }
        let speed = self.speed;
        let (velocity, acceleration): (Vec<f64>, Option<Vec<f64>>) = match self.timing {
            Timing::Moveit => {
                let l = self.limits.as_ref().expect("with_timing checks that Moveit has limits");
                (
                    l.velocity.iter().map(|v| v * speed).collect(),
                    Some(l.acceleration.iter().map(|a| a * speed).collect()),
                )
            }
            Timing::Urdf => (robot.limits().iter().map(|l| l.velocity * speed).collect(), None),
        };
        let m = self.motion.as_mut().expect("set above");
        let Some(path) = &m.path else { return Ok(None) };
        m.elapsed += CONTROL_PERIOD;
        Ok(Some(point_at(path, &velocity, acceleration.as_deref(), m.elapsed)))
    }

    /// Plans without the objects again (the per-step work does).
    fn forget_objects(&mut self) {
        self.checker.set_obstacles(Vec::new());
        self.checker.set_attached(None);
    }

    fn resolution(&self) -> f64 {
        self.config.resolution * self.space.extent()
    }

    /// A joint path from `q` to `goal` (both included), or `None`.
    fn joint_path(&self, q: &[f64], goal: &[f64], cfg: &PlannerConfig) -> Option<Vec<Vec<f64>>> {
        match rrt_connect(&self.space, &self.checker, q, goal, cfg) {
            Ok(PlanOutcome::Solved { path, .. }) => Some(path),
            _ => None,
        }
    }

    /// A workspace RRT from the TCP at `q` to the target's position; the joint path of its nodes.
    fn workspace_path(
        &self,
        robot: &Robot,
        tcp_link: usize,
        world_from_root: &Isometry3<f64>,
        q: &[f64],
        target: &TcpTarget,
        cfg: &PlannerConfig,
    ) -> Option<Vec<Vec<f64>>> {
        let from = (world_from_root * robot.link_poses_unchecked(q)[tcp_link]).translation.vector;
        let to = target.position;
        let lo = from.inf(&to) - Vector3::repeat(0.4);
        let hi = from.sup(&to) + Vector3::repeat(0.4);
        let space = JointSpace::new(lo.as_slice().to_vec(), hi.as_slice().to_vec()).ok()?;
        let nodes =
            Workspace { robot, tcp_link, world_from_root, target, seed: q, ik: &self.ik, checker: &self.checker };
        // The workspace is in metres: range and resolution as fractions of its extent.
        let ws_cfg = PlannerConfig { resolution: (0.01 / space.extent()).max(super::MIN_RESOLUTION), ..cfg.clone() };
        let points = match rrt(&space, &nodes, from.as_slice(), to.as_slice(), &ws_cfg) {
            Ok(PlanOutcome::Solved { path, .. }) => path,
            _ => return None,
        };
        // Joints node by node, each warm-started at the previous one; every edge checked.
        let mut path = vec![q.to_vec()];
        for p in &points[1..] {
            let t = TcpTarget { position: Vector3::new(p[0], p[1], p[2]), ..*target };
            let prev = path.last().expect("starts with q");
            let s = tcp_ik(robot, tcp_link, world_from_root, &t, prev, &self.ik).ok()?;
            if !s.converged || !motion_valid(&self.checker, prev, &s.q, self.resolution()) {
                return None;
            }
            path.push(s.q);
        }
        Some(path)
    }
}

/// Workspace points as states: valid when the IK (from the current command) converges to a
/// collision-free configuration.
struct Workspace<'a> {
    robot: &'a Robot,
    tcp_link: usize,
    world_from_root: &'a Isometry3<f64>,
    target: &'a TcpTarget,
    seed: &'a [f64],
    ik: &'a IkOptions,
    checker: &'a ArmCollisionChecker,
}

impl StateValidity for Workspace<'_> {
    fn dof(&self) -> usize {
        3
    }

    fn is_valid(&self, p: &[f64]) -> bool {
        let t = TcpTarget { position: Vector3::new(p[0], p[1], p[2]), ..*self.target };
        match tcp_ik(self.robot, self.tcp_link, self.world_from_root, &t, self.seed, self.ik) {
            Ok(s) => s.converged && self.checker.is_free(&s.q),
            Err(_) => false,
        }
    }
}

impl ArmController for PlannerController {
    fn joint_command(
        &mut self,
        robot: &Robot,
        tcp_link: usize,
        world_from_root: &Isometry3<f64>,
        q: &[f64],
        target: &TcpTarget,
    ) -> Result<Vec<f64>, EnvError> {
        if robot.name() != self.checker.robot().name() {
            return Err(EnvError::BadConfig(format!(
                "{}: planned for the {}, the arm is the {}",
                self.kind.name(),
                self.checker.robot().name(),
                robot.name()
            )));
        }
        self.steps += 1;
        let mut shifted = *target;
        if self.execution == Execution::SubTask {
            if let Some(cmd) = self.subtask_command(robot, tcp_link, world_from_root, q, target)? {
                self.routine_shift = None;
                return Ok(cmd);
            }
            if target.last_joint_offset != 0.0 || self.routine_shift.is_some() {
                let shift = *self.routine_shift.get_or_insert_with(|| {
                    (world_from_root * robot.link_poses_unchecked(q)[tcp_link]).translation.vector - target.position
                });
                shifted.position += shift;
            }
        }
        // A goal the arm cannot take (it collides, or the IK misses it) is replaced by the
        // nearest point short of it on the way from the tool, as a sub-task goal is.
        let (goal, target) = match self.goal_configuration(robot, tcp_link, world_from_root, q, &shifted)? {
            Some(goal) => (goal, shifted),
            None => match self.nearest_short_of(robot, tcp_link, world_from_root, q, &shifted)? {
                Some(found) => {
                    self.counters.shortened += 1;
                    found
                }
                None => {
                    self.counters.held += 1;
                    return Ok(q.to_vec());
                }
            },
        };
        let target = &target;
        if !self.checker.is_free(q) {
            self.counters.stuck += 1;
            return Ok(goal);
        }
        let step = self.resolution();
        let path = if motion_valid(&self.checker, q, &goal, step) {
            self.counters.direct += 1;
            vec![q.to_vec(), goal.clone()]
        } else {
            let cfg = PlannerConfig { seed: self.seed.wrapping_add(self.steps), ..self.config.clone() };
            let Some(path) = self.plan(robot, tcp_link, world_from_root, q, &goal, target, &cfg) else {
                self.counters.held += 1;
                return Ok(q.to_vec());
            };
            self.counters.planned += 1;
            path
        };
        let velocity: Vec<f64> = robot.limits().iter().map(|l| l.velocity).collect();
        Ok(point_at(&path, &velocity, None, CONTROL_PERIOD))
    }

    fn reset(&mut self) {
        self.base = None;
        self.home = None;
        self.steps = 0;
        self.goal = None;
        self.motion = None;
        self.objects.clear();
        self.routine_shift = None;
        self.forget_objects();
        self.counters = PlannerCounters::default();
    }

    fn set_goal(&mut self, goal: Option<TcpTarget>) {
        self.goal = goal;
    }

    fn set_objects(&mut self, objects: &[SceneObject]) {
        self.objects.clear();
        self.objects.extend_from_slice(objects);
    }

    fn name(&self) -> &'static str {
        self.kind.name()
    }
}
