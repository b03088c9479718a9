//! The two tasks with the paper's MDP, over a [`Scene`], in hand or arm mode.
//!
//! **State** (observation vector, names in [`TaskEnv::observation_space`]): end-effector (TCP)
//! xyz; whether an object of interest exists (`obj_present`, 0/1) and its xyz (zeros when it does
//! not: missing is explicit, never a sentinel); its label one-hot (onion: unknown / blemished /
//! unblemished; bottle: unknown / red / blue); and two Markov extras, `held` (0/1) and `fill` (the
//! held or next bottle's liquid fraction; 0 for onions).
//!
//! **Action**: Δxyz of the TCP for one 100 ms control step, each component in
//! `[-max_step, max_step]` (default 0.1 m: up to 1 m/s per axis, a brisk human reach). Larger values are clipped (`info.action_clipped`);
//! NaN, ±∞ or a wrong length is an error and leaves the state untouched.
//!
//! **Rules** (the action is only a displacement, so these are triggered by the state):
//! - *grasp*: not holding, and the object of interest within `grasp_radius` (4 cm) of the TCP;
//! - *onion release*: holding, TCP above the bin (inside its footprint, below its rim + 0.3 m), or
//!   in the good tray (inside its footprint, below its floor + 0.12 m);
//! - *inspect*: holding an onion, TCP within 8 cm of the inspection point in front of the worker's
//!   eyes: the onion is turned half a revolution about the vertical over 1 s (actions ignored);
//!   afterwards its true label is known;
//! - *tilt*: holding a bottle that still holds liquid, TCP inside a container's footprint and above
//!   its rim: the bottle tilts 2 rad about the tool axis over 1 s, stays tilted until it is empty (or
//!   3 s), and tilts back over 1 s (actions ignored meanwhile);
//! - *bottle release*: holding, TCP above the bin.
//!
//! **Object of interest** (ground truth): the held object; else, among objects not yet dealt with,
//! the nearest within 20 cm of the TCP; else the one with the lowest world y.
//! **Label** (what a camera in front of the worker sees): a blemish is seen only while its patch
//! faces the camera (within 60°) or after inspection; bottle colours are always seen.
//!
//! **Episodes** have a fixed horizon (default 300 steps, 30 s) and end by truncation, so
//! termination leaks no reward to IRL; `early_termination` ends them (terminated) once every
//! object is dealt with. **Ground-truth reward** (evaluation only): onions +1 in the right
//! place, −1 in a wrong one or on the floor; liquid +1 per bottle-full poured into the right
//! container, −1 into the wrong one or spilt; +1 per emptied bottle in the bin.

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::Serialize;
use virl_robots::Orientation;
use virl_scenes::{BottleColor, EffectorMode, ObjectKind, Region, Scene, SceneKind, SceneSpec};

use crate::controller::{ArmController, DlsIkController, TcpTarget};
use crate::spaces::BoxSpace;
use crate::{Env, EnvError, ResetInfo, Step, StepInfo};

/// Settings of a task environment.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TaskConfig {
    /// Control period (one env step), s.
    pub control_period: f64,
    /// Largest TCP displacement per step and axis, m.
    pub max_step: f64,
    /// Episode length in steps.
    pub horizon: usize,
    /// End the episode (terminated) once every object is dealt with.
    pub early_termination: bool,
    /// Distance at which the gripper closes on the object of interest, m.
    pub grasp_radius: f64,
}

impl Default for TaskConfig {
    fn default() -> Self {
        TaskConfig { control_period: 0.1, max_step: 0.1, horizon: 300, early_termination: false, grasp_radius: 0.04 }
    }
}

/// What the task is currently doing on its own (actions are ignored meanwhile).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Routine {
    /// Following the actions.
    Free,
    /// Turning a held onion in front of the eyes (steps done).
    Inspecting(usize),
    /// Tilting a bottle (steps done).
    Tilting(usize),
    /// Holding the tilt (steps done).
    Pouring(usize),
    /// Tilting back (steps done).
    Untilting(usize),
}

const ROUTINE_STEPS: usize = 10;
const POUR_MAX_STEPS: usize = 30;
const TILT: f64 = 2.0;

/// A task environment: onion sorting or bottle pouring, in hand or arm mode.
pub struct TaskEnv {
    kind: SceneKind,
    mode: EffectorMode,
    spec: SceneSpec,
    config: TaskConfig,
    obs_space: BoxSpace,
    act_space: BoxSpace,
    rng: StdRng,
    scene: Option<Scene>,
    controller: Box<dyn ArmController + Send>,
    command: Vec<f64>,
    /// The TCP set-point (hand mode: the hand pose; arm mode: the IK target).
    setpoint: Vector3<f64>,
    routine: Routine,
    routine_object: Option<usize>,
    inspected: Vec<bool>,
    rewarded: Vec<Option<Region>>,
    poured: Vec<(f64, f64)>,
    initial_particles: Vec<usize>,
    steps: usize,
    done: bool,
    episode_seed: u64,
    /// Length of the last action (the hand is still when it is small).
    last_action_norm: f64,
    /// Sign of the last joint that tilts a held bottle like the hand does (arm mode).
    tilt_sign: f64,
}

fn grasp_rotation(kind: SceneKind) -> UnitQuaternion<f64> {
    match kind {
        // Pointing down (tool z = −world z).
        SceneKind::Onion => UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
        // Side grasp: tool z = +x, fingers horizontal.
        SceneKind::Pour => UnitQuaternion::from_rotation_matrix(&Rotation3::from_basis_unchecked(&[
            -Vector3::z(),
            Vector3::y(),
            Vector3::x(),
        ])),
    }
}

/// The inspection point in front of the worker's eyes, world, m.
pub fn inspection_point(kind: SceneKind) -> Vector3<f64> {
    match kind {
        SceneKind::Onion => Vector3::new(0.45, -0.1, 1.25),
        SceneKind::Pour => Vector3::new(0.45, 0.0, 1.2),
    }
}

impl TaskEnv {
    /// A task environment over a validated scene spec.
    pub fn new(spec: SceneSpec, mode: EffectorMode, config: TaskConfig) -> Result<TaskEnv, EnvError> {
        if !(config.control_period > 0.0 && config.max_step > 0.0 && config.horizon > 0 && config.grasp_radius > 0.0) {
            return Err(EnvError::BadConfig(format!("{config:?}")));
        }
        let kind = spec.kind;
        let (a, b) = match kind {
            SceneKind::Onion => ("blemished", "unblemished"),
            SceneKind::Pour => ("red", "blue"),
        };
        let names: Vec<String> = ["ee_x", "ee_y", "ee_z", "obj_present", "obj_x", "obj_y", "obj_z"]
            .iter()
            .map(|s| s.to_string())
            .chain([
                "label_unknown".to_string(),
                format!("label_{a}"),
                format!("label_{b}"),
                "held".into(),
                "fill".into(),
            ])
            .collect();
        let lo = vec![-2.0, -2.0, -0.5, 0.0, -2.0, -2.0, -0.5, 0.0, 0.0, 0.0, 0.0, 0.0];
        let hi = vec![2.0, 2.0, 2.5, 1.0, 2.0, 2.0, 2.5, 1.0, 1.0, 1.0, 1.0, 1.0];
        let m = config.max_step;
        Ok(TaskEnv {
            kind,
            mode,
            spec,
            obs_space: BoxSpace::new(lo, hi, names),
            act_space: BoxSpace::new(vec![-m; 3], vec![m; 3], vec!["dx".into(), "dy".into(), "dz".into()]),
            config,
            rng: StdRng::seed_from_u64(0),
            scene: None,
            controller: Box::new(DlsIkController::default()),
            command: Vec::new(),
            setpoint: Vector3::zeros(),
            routine: Routine::Free,
            routine_object: None,
            inspected: Vec::new(),
            rewarded: Vec::new(),
            poured: Vec::new(),
            initial_particles: Vec::new(),
            steps: 0,
            done: false,
            episode_seed: 0,
            last_action_norm: 0.0,
            tilt_sign: 1.0,
        })
    }

    /// Replaces the arm controller (arm mode).
    pub fn with_controller(mut self, controller: Box<dyn ArmController + Send>) -> TaskEnv {
        self.controller = controller;
        self
    }

    /// The scene of the current episode.
    pub fn scene(&self) -> Option<&Scene> {
        self.scene.as_ref()
    }

    /// The settings.
    pub fn config(&self) -> &TaskConfig {
        &self.config
    }

    /// The current routine.
    pub fn routine(&self) -> Routine {
        self.routine
    }

    /// Whether the object has been dealt with (in its final place).
    fn dealt_with(&self, scene: &Scene, i: usize) -> bool {
        matches!(scene.region_of(i), Region::Bin | Region::GoodZone) || self.rewarded[i].is_some()
    }

    /// Index of the object of interest.
    pub fn object_of_interest(&self) -> Option<usize> {
        let scene = self.scene.as_ref()?;
        if let Some(h) = scene.held() {
            return Some(h);
        }
        let tcp = scene.tcp_pose().translation.vector;
        let candidates: Vec<usize> = (0..scene.objects().len()).filter(|&i| !self.dealt_with(scene, i)).collect();
        let near = candidates
            .iter()
            .map(|&i| (i, (scene.object_pose(i).translation.vector - tcp).norm()))
            .filter(|(_, d)| *d <= 0.2)
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((i, _)) = near {
            return Some(i);
        }
        candidates
            .into_iter()
            .min_by(|&a, &b| scene.object_pose(a).translation.y.total_cmp(&scene.object_pose(b).translation.y))
    }

    /// The label the camera sees for object `i`: 0 unknown, 1 blemished / red, 2 unblemished / blue.
    pub fn visible_label(&self, i: usize) -> usize {
        let Some(scene) = self.scene.as_ref() else { return 0 };
        match scene.objects()[i].kind {
            ObjectKind::Bottle { color: BottleColor::Red } => 1,
            ObjectKind::Bottle { color: BottleColor::Blue } => 2,
            ObjectKind::Onion { blemished, blemish_dir } => {
                if self.inspected[i] {
                    return if blemished { 1 } else { 2 };
                }
                if blemished {
                    let pose = scene.object_pose(i);
                    let normal = pose.rotation * Vector3::from(blemish_dir);
                    let to_camera = (scene.camera_pose().translation.vector - pose.translation.vector).normalize();
                    if normal.dot(&to_camera) > 0.5 {
                        return 1;
                    }
                }
                0
            }
        }
    }

    /// Liquid fraction still in object `i` (0 for onions).
    pub fn fill_of(&self, i: usize) -> f64 {
        self.scene.as_ref().map_or(0.0, |s| self.fill(s, i))
    }

    fn fill(&self, scene: &Scene, i: usize) -> f64 {
        match scene.objects()[i].kind {
            ObjectKind::Bottle { .. } if self.initial_particles[i] > 0 => {
                scene.particles_in_bottle(i) as f64 / self.initial_particles[i] as f64
            }
            _ => 0.0,
        }
    }

    fn observe(&self) -> Vec<f64> {
        let scene = self.scene.as_ref().expect("reset");
        let tcp = scene.tcp_pose().translation.vector;
        let mut obs = vec![tcp.x, tcp.y, tcp.z, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0];
        if let Some(i) = self.object_of_interest() {
            let p = scene.object_pose(i).translation.vector;
            obs[3] = 1.0;
            obs[4..7].copy_from_slice(&[p.x, p.y, p.z]);
            let label = self.visible_label(i);
            obs[7..10].copy_from_slice(&[
                (label == 0) as u8 as f64,
                (label == 1) as u8 as f64,
                (label == 2) as u8 as f64,
            ]);
            obs[11] = self.fill(scene, i);
        }
        obs[10] = scene.held().is_some() as u8 as f64;
        // Keep inside the declared space even if something flew away.
        self.obs_space.clip(&obs)
    }

    /// The tool rotation for a routine angle: turning an onion about the vertical (the tool
    /// points down), tilting a bottle about the tool axis (+x).
    fn tcp_rotation(&self, angle: f64) -> UnitQuaternion<f64> {
        let base = grasp_rotation(self.kind);
        match self.kind {
            SceneKind::Onion => UnitQuaternion::from_euler_angles(0.0, 0.0, angle) * base,
            SceneKind::Pour => UnitQuaternion::from_euler_angles(angle, 0.0, 0.0) * base,
        }
    }

    /// The routine's angle after `ahead` more steps of it, rad.
    fn routine_angle(&self, ahead: usize) -> f64 {
        let frac = |k: usize| ((k + ahead) as f64 / ROUTINE_STEPS as f64).min(1.0);
        match (self.kind, self.routine) {
            (_, Routine::Free) => 0.0,
            (SceneKind::Onion, Routine::Inspecting(k)) => std::f64::consts::PI * frac(k),
            (SceneKind::Pour, Routine::Tilting(k)) => TILT * frac(k),
            (SceneKind::Pour, Routine::Pouring(_)) => TILT,
            (SceneKind::Pour, Routine::Untilting(k)) => TILT * (1.0 - frac(k)),
            _ => 0.0,
        }
    }

    fn footprint(b: &virl_scenes::RegionBox, p: &Vector3<f64>) -> bool {
        p.x >= b.min.x && p.x <= b.max.x && p.y >= b.min.y && p.y <= b.max.y
    }

    /// Applies the grasp / release / inspect / tilt rules after a step.
    fn apply_rules(&mut self, events: &mut Vec<String>) {
        let kind = self.kind;
        let grasp_radius = self.config.grasp_radius;
        let ooi = self.object_of_interest();
        let scene = self.scene.as_mut().expect("reset");
        let tcp = scene.tcp_pose().translation.vector;
        match (scene.held(), self.routine) {
            (None, Routine::Free) => {
                if let Some(i) = ooi
                    && (scene.object_pose(i).translation.vector - tcp).norm() <= grasp_radius
                    && let Some(g) = scene.grasp()
                {
                    events.push(format!("grasp {}", scene.objects()[g].name));
                }
            }
            (Some(h), Routine::Free) => {
                let bin = *scene.region_box(Region::Bin).expect("bin");
                let over_bin = Self::footprint(&bin, &tcp) && tcp.z <= bin.max.z + 0.3;
                match kind {
                    SceneKind::Onion => {
                        let good = *scene.region_box(Region::GoodZone).expect("good zone");
                        let in_good = Self::footprint(&good, &tcp) && tcp.z <= good.min.z + 0.12;
                        if over_bin || in_good {
                            scene.release();
                            events.push(format!(
                                "release {} over the {}",
                                scene.objects()[h].name,
                                if over_bin { "bin" } else { "good zone" }
                            ));
                        } else if !self.inspected[h] && (tcp - inspection_point(kind)).norm() <= 0.08 {
                            self.routine = Routine::Inspecting(0);
                            self.routine_object = Some(h);
                            events.push(format!("inspect {}", scene.objects()[h].name));
                        }
                    }
                    SceneKind::Pour => {
                        if over_bin {
                            scene.release();
                            events.push(format!("release {} over the bin", scene.objects()[h].name));
                        } else {
                            // Where the mouth will be once tilted: the tilt turns the held bottle
                            // about world x through the TCP.
                            let pose = scene.object_pose(h);
                            let mouth = pose * nalgebra::Point3::new(0.0, 0.0, scene.objects()[h].half_extents[2]);
                            let tilt = UnitQuaternion::from_euler_angles(TILT, 0.0, 0.0);
                            let mouth = tcp + tilt * (mouth.coords - tcp);
                            let still = self.last_action_norm < 0.01;
                            let over_container = still
                                && [Region::BlueContainer, Region::BlackContainer].iter().any(|r| {
                                    let b = scene.region_box(*r).expect("container");
                                    let m = 0.03;
                                    mouth.x >= b.min.x + m
                                        && mouth.x <= b.max.x - m
                                        && mouth.y >= b.min.y + m
                                        && mouth.y <= b.max.y - m
                                        && mouth.z >= b.max.z
                                });
                            let fill = if self.initial_particles[h] > 0 {
                                scene.particles_in_bottle(h) as f64 / self.initial_particles[h] as f64
                            } else {
                                0.0
                            };
                            if over_container && fill > 0.1 {
                                self.routine = Routine::Tilting(0);
                                self.routine_object = Some(h);
                                events.push(format!("tilt {}", scene.objects()[h].name));
                            }
                        }
                    }
                }
            }
            _ => {}
        }
    }

    fn advance_routine(&mut self) {
        let next = match self.routine {
            Routine::Free => Routine::Free,
            Routine::Inspecting(k) if k + 1 >= ROUTINE_STEPS => {
                if let Some(o) = self.routine_object {
                    self.inspected[o] = true;
                }
                Routine::Free
            }
            Routine::Inspecting(k) => Routine::Inspecting(k + 1),
            Routine::Tilting(k) if k + 1 >= ROUTINE_STEPS => Routine::Pouring(0),
            Routine::Tilting(k) => Routine::Tilting(k + 1),
            Routine::Pouring(k) => {
                let scene = self.scene.as_ref().expect("reset");
                let o = self.routine_object.unwrap_or(0);
                let empty = self.initial_particles[o] == 0
                    || (scene.particles_in_bottle(o) as f64) < 0.1 * self.initial_particles[o] as f64;
                if empty || k + 1 >= POUR_MAX_STEPS { Routine::Untilting(0) } else { Routine::Pouring(k + 1) }
            }
            Routine::Untilting(k) if k + 1 >= ROUTINE_STEPS => Routine::Free,
            Routine::Untilting(k) => Routine::Untilting(k + 1),
        };
        self.routine = next;
    }

    /// Ground-truth reward for what changed this step (evaluation only).
    fn task_reward(&mut self) -> f64 {
        let scene = self.scene.as_ref().expect("reset");
        let mut r = 0.0;
        for i in 0..scene.objects().len() {
            let region = scene.region_of(i);
            match scene.objects()[i].kind {
                ObjectKind::Onion { blemished, .. } => {
                    if self.rewarded[i].is_some() {
                        continue;
                    }
                    let right = if blemished { Region::Bin } else { Region::GoodZone };
                    let settled = scene.object_velocity(i).norm() < 0.05;
                    let on_floor = scene.object_pose(i).translation.z < 0.2;
                    if (region == right) && settled {
                        r += 1.0;
                        self.rewarded[i] = Some(region);
                    } else if (matches!(region, Region::Bin | Region::GoodZone) && settled) || on_floor {
                        r -= 1.0;
                        self.rewarded[i] = Some(region);
                    }
                }
                ObjectKind::Bottle { color } => {
                    let n = self.initial_particles[i].max(1) as f64;
                    let (right, wrong) = match color {
                        BottleColor::Blue => (Region::BlueContainer, Region::BlackContainer),
                        BottleColor::Red => (Region::BlackContainer, Region::BlueContainer),
                    };
                    let mine = |region: Region| {
                        let b = scene.region_box(region).expect("container");
                        scene
                            .particles()
                            .iter()
                            .zip(scene.particle_positions())
                            .filter(|(p, x)| p.bottle == i && b.contains(x))
                            .count() as f64
                            / n
                    };
                    let spilt = scene
                        .particles()
                        .iter()
                        .zip(scene.particle_positions())
                        .filter(|(p, x)| p.bottle == i && x.z < 0.3)
                        .count() as f64
                        / n;
                    let now = (mine(right), mine(wrong) + spilt);
                    let before = self.poured[i];
                    r += (now.0 - before.0) - (now.1 - before.1);
                    self.poured[i] = now;
                    if self.rewarded[i].is_none()
                        && region == Region::Bin
                        && scene.particles_in_bottle(i) as f64 <= 0.1 * n
                    {
                        r += 1.0;
                        self.rewarded[i] = Some(Region::Bin);
                    }
                }
            }
        }
        r
    }

    /// Whether every object is in its right place (onions) or poured and binned (bottles).
    pub fn success(&self) -> bool {
        let Some(scene) = self.scene.as_ref() else { return false };
        (0..scene.objects().len()).all(|i| match scene.objects()[i].kind {
            ObjectKind::Onion { blemished, .. } => {
                scene.region_of(i) == if blemished { Region::Bin } else { Region::GoodZone }
            }
            ObjectKind::Bottle { .. } => scene.region_of(i) == Region::Bin && self.poured[i].0 >= 0.9,
        })
    }

    fn info(&self, events: Vec<String>, clipped: bool) -> StepInfo {
        let scene = self.scene.as_ref().expect("reset");
        let sorted = (0..scene.objects().len()).filter(|&i| self.rewarded[i].is_some()).count();
        StepInfo {
            success: self.success(),
            dealt_with: sorted,
            objects: scene.objects().len(),
            action_clipped: clipped,
            routine: self.routine,
            events,
            failure: None,
            sim_time: scene.time(),
            state_hash: scene.state_hash(),
            object_of_interest: self.object_of_interest().map(|i| scene.objects()[i].name.clone()),
            regions: (0..scene.objects().len())
                .map(|i| (scene.objects()[i].name.clone(), scene.region_of(i).name().to_string()))
                .collect::<BTreeMap<_, _>>(),
        }
    }
}

impl Env for TaskEnv {
    fn observation_space(&self) -> &BoxSpace {
        &self.obs_space
    }

    fn action_space(&self) -> &BoxSpace {
        &self.act_space
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f64>, ResetInfo), EnvError> {
        if let Some(s) = seed {
            self.rng = StdRng::seed_from_u64(s);
        }
        self.episode_seed = self.rng.next_u64();
        let scene = Scene::new(&self.spec, self.episode_seed, self.mode)?;
        let n = scene.objects().len();
        self.initial_particles = (0..n).map(|i| scene.particles().iter().filter(|p| p.bottle == i).count()).collect();
        self.inspected = vec![false; n];
        self.rewarded = vec![None; n];
        self.poured = vec![(0.0, 0.0); n];
        self.command = scene.arm_joints().unwrap_or_default();
        self.setpoint = scene.tcp_pose().translation.vector;
        self.routine = Routine::Free;
        self.routine_object = None;
        self.steps = 0;
        self.done = false;
        self.controller = Box::new(DlsIkController::default());
        self.last_action_norm = 0.0;
        // Arm mode: turn the last joint the way that turns the tool like the hand's tilt (about +x).
        self.tilt_sign = 1.0;
        if let Some(arm) = scene.arm() {
            let robot = &arm.robot;
            let poses = robot.link_poses_unchecked(&self.command);
            let j = &robot.joints()[robot.dof_joint(robot.dof() - 1)];
            let axis = arm.world_from_root.rotation * (poses[j.parent] * j.origin).rotation * j.axis.into_inner();
            let tool_z = {
                let tcp = robot.link_index(arm.which.tcp_link()).unwrap_or(0);
                (arm.world_from_root * poses[tcp]).rotation * Vector3::z()
            };
            // The tool axis points along +x when pouring; the joint axis is parallel or antiparallel to it.
            self.tilt_sign = if axis.dot(&tool_z) >= 0.0 { 1.0 } else { -1.0 };
        }
        self.scene = Some(scene);
        // Start with the hand oriented for grasping, where it is.
        if self.mode == EffectorMode::Hand {
            let pose = Isometry3::from_parts(Translation3::from(self.setpoint), self.tcp_rotation(0.0));
            let scene = self.scene.as_mut().expect("just set");
            scene.set_hand_target(pose)?;
            scene.step()?;
        }
        let obs = self.observe();
        Ok((
            obs,
            ResetInfo {
                episode_seed: self.episode_seed,
                state_hash: self.scene.as_ref().map_or(0, |s| s.state_hash()),
            },
        ))
    }

    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        if self.scene.is_none() {
            return Err(EnvError::ResetNeeded);
        }
        if self.done {
            return Err(EnvError::EpisodeEnded);
        }
        if action.len() != 3 {
            return Err(EnvError::ShapeMismatch { expected: 3, got: action.len() });
        }
        if let Some((i, v)) = action.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(EnvError::InvalidAction { index: i, value: *v });
        }
        let clipped_action = self.act_space.clip(action);
        self.last_action_norm = clipped_action.iter().map(|v| v * v).sum::<f64>().sqrt();
        let clipped = clipped_action != action;
        let mut events = Vec::new();
        if self.routine == Routine::Free {
            self.setpoint += Vector3::from_column_slice(&clipped_action);
            // The hand stays in the workspace.
            self.setpoint =
                self.setpoint.zip_zip_map(&Vector3::new(-1.5, -1.5, 0.05), &Vector3::new(1.5, 1.5, 2.0), |v, l, h| {
                    v.clamp(l, h)
                });
        }
        let angle = self.routine_angle(1);
        let rot = self.tcp_rotation(angle);
        let scene = self.scene.as_mut().expect("checked");
        let substeps = (self.config.control_period / scene.dt()).round().max(1.0) as usize;
        let result = match self.mode {
            EffectorMode::Hand => {
                let from = scene.tcp_pose();
                let to = Isometry3::from_parts(Translation3::from(self.setpoint), rot);
                let mut r = Ok(());
                for k in 1..=substeps {
                    let t = k as f64 / substeps as f64;
                    let pose = Isometry3::from_parts(
                        Translation3::from(from.translation.vector.lerp(&to.translation.vector, t)),
                        from.rotation.slerp(&to.rotation, t),
                    );
                    scene.set_hand_target(pose)?;
                    if let Err(e) = scene.step() {
                        r = Err(e);
                        break;
                    }
                }
                r
            }
            EffectorMode::Arm => {
                let arm = scene.arm().expect("arm mode");
                let robot = arm.robot.clone();
                let tcp_link = robot.link_index(arm.which.tcp_link())?;
                let world_from_root = arm.world_from_root;
                let orientation = match self.kind {
                    SceneKind::Onion => Orientation::Axis { local: Vector3::z(), world: -Vector3::z() },
                    SceneKind::Pour => Orientation::Full(grasp_rotation(self.kind)),
                };
                let target =
                    TcpTarget { position: self.setpoint, orientation, last_joint_offset: self.tilt_sign * angle };
                self.command =
                    self.controller.joint_command(&robot, tcp_link, &world_from_root, &self.command, &target);
                scene.set_arm_command(&self.command)?;
                scene.run_for(substeps as f64 * scene.dt())
            }
        };
        let failure = match result {
            Ok(()) => None,
            Err(virl_scenes::Error::Diverged { .. }) => Some("physics_diverged".to_string()),
            Err(e) => return Err(e.into()),
        };
        self.advance_routine();
        if failure.is_none() {
            self.apply_rules(&mut events);
        }
        let reward = self.task_reward();
        self.steps += 1;
        let all_dealt = {
            let scene = self.scene.as_ref().expect("reset");
            (0..scene.objects().len()).all(|i| self.rewarded[i].is_some())
        };
        let terminated = failure.is_some() || (self.config.early_termination && all_dealt);
        let truncated = !terminated && self.steps >= self.config.horizon;
        self.done = terminated || truncated;
        let obs = self.observe();
        let mut info = self.info(events, clipped);
        info.failure = failure;
        Ok(Step { obs, reward, terminated, truncated, info })
    }

    fn state_hash(&self) -> Option<u64> {
        self.scene.as_ref().map(|s| s.state_hash())
    }

    fn horizon(&self) -> Option<usize> {
        Some(self.config.horizon)
    }

    fn name(&self) -> String {
        format!(
            "{}-{}",
            self.kind.name(),
            match self.mode {
                EffectorMode::Hand => "hand",
                EffectorMode::Arm => "arm",
            }
        )
    }
}
