//! The two tasks with the paper's MDP, over a [`Scene`], in hand or arm mode.
//!
//! **State**: an [`Observation`] (its vector layout and names are the observation type's):
//! end-effector (TCP) xyz; whether an object of interest exists and its xyz (zeros when it does
//! not: missing is explicit, never a sentinel); its [`Label`] one-hot (onion: unknown / blemished /
//! unblemished; bottle: unknown / red / blue); and two Markov extras, `held` (0/1) and `fill` (the
//! held or next bottle's liquid fraction; 0 for onions).
//!
//! **Action**: Δxyz of the TCP for one 100 ms control step, each component in
//! `[-max_step, max_step]` (default 0.1 m: up to 1 m/s per axis, a brisk human reach). Larger values are clipped (`info.action_clipped`);
//! NaN, ±∞ or a wrong length is an error and leaves the state untouched. The action moves a
//! set-point (the hand's pose in hand mode, the arm controller's target in arm mode); in arm mode
//! the set-point stays within `max_step` per axis of where the TCP is (anti-windup: an arm that
//! lags behind its velocity limits is not handed targets it has not caught up with).
//!
//! **Rules** (the action is only a displacement, so these are triggered by the state; every
//! number is a field of [`TaskRules`], default in brackets):
//! - *grasp*: not holding, and the object of interest within `grasp_radius` (4 cm) of the TCP;
//! - *onion release*: holding, moving slower than 0.25 m/s, and the TCP above the bin (the TCP
//!   and the onion inside its footprint, the TCP below its rim + 0.3 m) or in the good tray (the
//!   TCP and the onion inside its footprint, the TCP below its floor + 0.12 m: a held onion
//!   pressed against the tray's wall stops on its rim, and released there it stayed on the rim);
//! - *inspect*: holding an onion, TCP within 8 cm of the inspection point in front of the worker's
//!   eyes (the spec's `inspection.*`): the onion is turned half a revolution about the vertical over 1 s (actions ignored);
//!   afterwards its true label is known;
//! - *tilt*: holding a bottle that still holds more than 10 % of its liquid, the hand still, and the
//!   mouth (once tilted) inside a container's footprint (3 cm from its walls) and above its rim: the bottle tilts 2 rad about the tool axis over 1 s, stays tilted until it is empty (or
//!   3 s), and tilts back over 1 s (actions ignored meanwhile). In arm mode the controllers are
//!   asked for the tool level with a held bottle upright, along +x only near a bottle to grasp,
//!   near a container and while pouring; a tool whose axis is not along +x (the mapper's follows
//!   the arm's yaw) is moved during the tilt so the bottle's mouth goes where the hand's would;
//! - *bottle release*: holding, moving slower than 0.25 m/s, TCP above the bin (the bottle too,
//!   as an onion above).
//!
//! **Object of interest** (ground truth): the held object; else, among objects not yet dealt with,
//! the nearest within 20 cm of the TCP; else the one with the lowest world y.
//! **Label** (what a camera in front of the worker sees): a blemish is seen only while its patch
//! faces the camera (within 60°) or after inspection; bottle colours are always seen.
//!
//! **Episodes** have a fixed horizon (default 300 steps, 30 s) and end by truncation, so
//! termination leaks no reward to IRL; `early_termination` ends them (terminated) once every
//! object is dealt with. **Ground-truth reward** (evaluation only; pure functions in
//! [`crate::reward`]): onions +1 in the right place, −1 in a wrong one or on the floor; liquid +1
//! per bottle-full poured into the right container, −1 into the wrong one or spilt; +1 per emptied
//! bottle in the bin.

use std::collections::BTreeMap;

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::Serialize;
use virl_robots::Orientation;
use virl_scenes::{EffectorMode, ObjectKind, Region, Scene, SceneKind, SceneSpec};

use crate::controller::{ArmController, DlsIkController, SceneObject, TcpTarget};
use crate::label::Label;
use crate::observation::Observation;
use crate::reward::{Liquid, ObjectState, Progress, TaskSnapshot};
use crate::rules::TaskRules;
use crate::spaces::BoxSpace;
use crate::{Env, EnvError, ResetInfo, Step, StepInfo};

/// The control period of every task (one env step, 10 Hz), s.
pub const CONTROL_PERIOD: f64 = 0.1;
/// [`TaskConfig::arm_settle`]: a waiting step ends once the TCP is this close to its target, m
/// (the mapper's IK tolerance).
pub const SETTLE_TOLERANCE: f64 = 0.01;
/// The default episode length of the environments, steps (30 s).
pub const DEFAULT_HORIZON: usize = 300;

/// Settings of a task environment.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TaskConfig {
    /// Control period (one env step), s (default [`CONTROL_PERIOD`]).
    pub control_period: f64,
    /// Largest TCP displacement per step and axis, m (0.1).
    pub max_step: f64,
    /// Episode length in steps ([`DEFAULT_HORIZON`]).
    pub horizon: usize,
    /// End the episode (terminated) once every object is dealt with (false).
    pub early_termination: bool,
    /// The rules' radii, heights, times and thresholds.
    pub rules: TaskRules,
    /// Arm mode: a step lasts on, physics step by physics step, at most this many control
    /// periods more, while the arm is not yet where it was sent (its motion towards the command
    /// not done, as a joint's velocity limit holds it back, or done with the TCP more than
    /// [`SETTLE_TOLERANCE`] from the target, when the controller is asked again), so that the arm
    /// carries out each commanded displacement before the actor's next decision, as a robot
    /// executing one motion command at a time; the world (the belt, a falling object) goes on
    /// meanwhile, and `info.sim_time` and [`TaskEnv::last_step_samples`] show the time taken.
    /// Not during the routines (inspecting, pouring). 0 (the default): one period per step.
    pub arm_settle: usize,
}

impl Default for TaskConfig {
    fn default() -> Self {
        TaskConfig {
            control_period: CONTROL_PERIOD,
            max_step: 0.1,
            horizon: DEFAULT_HORIZON,
            early_termination: false,
            rules: TaskRules::default(),
            arm_settle: 0,
        }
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
    rules: TaskRules,
    command: Vec<f64>,
    /// The TCP set-point (hand mode: the hand pose; arm mode: the IK target).
    setpoint: Vector3<f64>,
    /// The actor's goal for the motion under way ([`TaskEnv::set_goal`]).
    goal: Option<Vector3<f64>>,
    routine: Routine,
    routine_object: Option<usize>,
    inspected: Vec<bool>,
    progress: Progress,
    initial_particles: Vec<usize>,
    steps: usize,
    done: bool,
    episode_seed: u64,
    /// Length of the last action (the hand is still when it is small).
    last_action_norm: f64,
    /// The arm's joints and the TCP at each point of the episode's control-period grid the last
    /// step passed.
    samples: Vec<(Vec<f64>, Vector3<f64>)>,
    /// The scene's physics step count at the episode's start (the grid's origin).
    grid_origin: u64,
    /// Sign of the last joint that tilts a held bottle like the hand does (arm mode).
    tilt_sign: f64,
    /// The object just let go of: not grasped again until the TCP is twice the grasp radius away.
    released: Option<usize>,
    /// Arm mode, while pouring: the held bottle's mouth from the TCP and the tool axis when the
    /// tilt began.
    pour_frame: Option<(Vector3<f64>, Vector3<f64>)>,
}

/// The tool orientation the arm controllers are asked for with the set-point at `at`: pointing
/// down at the onions; with bottles, level with a held bottle upright (tool −x up), and also along
/// +x (the side grasp, the axis the pour tilts about) within 25 cm of a bottle on the table to
/// grasp, during a routine, and near a container. Elsewhere the heading is free, so the arm can
/// carry a bottle past its own base.
fn arm_orientation(
    kind: SceneKind,
    scene: &Scene,
    ooi: Option<usize>,
    routine: Routine,
    at: &Vector3<f64>,
) -> Orientation {
    match kind {
        SceneKind::Onion => Orientation::Axis { local: Vector3::z(), world: -Vector3::z() },
        SceneKind::Pour => {
            let near_container = [Region::BlueContainer, Region::BlackContainer].iter().any(|r| {
                scene.region_box(*r).is_some_and(|b| {
                    let (lo, hi) = (b.min.xy().add_scalar(-0.1), b.max.xy().add_scalar(0.1));
                    let p = at.xy();
                    p.x >= lo.x && p.x <= hi.x && p.y >= lo.y && p.y <= hi.y
                })
            });
            let near_grasp = scene.held().is_none()
                && ooi.is_some_and(|i| {
                    scene.region_of(i) == Region::Table
                        && (scene.object_pose(i).translation.vector.xy() - at.xy()).norm() < 0.25
                });
            if near_grasp || routine != Routine::Free || near_container {
                Orientation::Full(grasp_rotation(kind))
            } else {
                Orientation::Axis { local: -Vector3::x(), world: Vector3::z() }
            }
        }
    }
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

impl TaskEnv {
    /// A task environment over a validated scene spec.
    pub fn new(spec: SceneSpec, mode: EffectorMode, config: TaskConfig) -> Result<TaskEnv, EnvError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !(positive(config.control_period) && positive(config.max_step) && config.horizon > 0) {
            return Err(EnvError::BadConfig(format!(
                "control_period {} s, max_step {} m and horizon {} must be finite and > 0",
                config.control_period, config.max_step, config.horizon
            )));
        }
        if config.arm_settle > 100 {
            return Err(EnvError::BadConfig(format!(
                "arm_settle {}: must be at most 100 control periods",
                config.arm_settle
            )));
        }
        config.rules.validate().map_err(EnvError::BadConfig)?;
        let kind = spec.kind;
        let m = config.max_step;
        Ok(TaskEnv {
            kind,
            mode,
            spec,
            obs_space: Observation::space(kind),
            rules: config.rules.clone(),
            act_space: BoxSpace::new(vec![-m; 3], vec![m; 3], vec!["dx".into(), "dy".into(), "dz".into()]),
            config,
            rng: StdRng::seed_from_u64(0),
            scene: None,
            controller: Box::new(DlsIkController::default()),
            command: Vec::new(),
            setpoint: Vector3::zeros(),
            goal: None,
            routine: Routine::Free,
            routine_object: None,
            inspected: Vec::new(),
            progress: Progress::default(),
            initial_particles: Vec::new(),
            steps: 0,
            done: false,
            episode_seed: 0,
            last_action_norm: 0.0,
            samples: Vec::new(),
            grid_origin: 0,
            tilt_sign: 1.0,
            released: None,
            pour_frame: None,
        })
    }

    /// Replaces the arm controller (arm mode). It stays in use across resets ([`ArmController::reset`]
    /// is called at each).
    pub fn with_controller(mut self, controller: Box<dyn ArmController + Send>) -> TaskEnv {
        self.controller = controller;
        self
    }

    /// The task.
    pub fn kind(&self) -> SceneKind {
        self.kind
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

    /// The TCP set-point the actions have moved (world, m): the hand's position in hand mode;
    /// in arm mode where the arm is sent, which leads the TCP while the arm lags (by at most
    /// `max_step` per axis).
    pub fn setpoint(&self) -> Vector3<f64> {
        self.setpoint
    }

    /// The arm's joint positions (empty in hand mode) and the TCP at each point of the
    /// episode's control-period grid (every 100 ms of simulated time from its start) that the
    /// last step passed: one per step, none or several when a step waited for the arm
    /// ([`TaskConfig::arm_settle`]). Empty before the first step of an episode.
    pub fn last_step_samples(&self) -> &[(Vec<f64>, Vector3<f64>)] {
        &self.samples
    }

    /// The arm controller in use.
    pub fn controller(&self) -> &(dyn ArmController + Send) {
        self.controller.as_ref()
    }

    /// Where the actor's motion under way ends (world, m; `None`: not known), passed on to the
    /// arm controller every step with the orientation the task asks for there
    /// ([`ArmController::set_goal`]). Cleared by reset.
    pub fn set_goal(&mut self, goal: Option<Vector3<f64>>) {
        self.goal = goal;
    }

    /// The inspection point in front of the worker's eyes (onion line), world, m.
    pub fn inspection_point(&self) -> Option<Vector3<f64>> {
        self.spec.onion().map(|o| o.inspection)
    }

    /// Whether the object has been dealt with (in its final place).
    fn dealt_with(&self, scene: &Scene, i: usize) -> bool {
        matches!(scene.region_of(i), Region::Bin | Region::GoodZone) || self.progress.scored[i].is_some()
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
            .filter(|(_, d)| *d <= self.rules.near_ee_radius)
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((i, _)) = near {
            return Some(i);
        }
        candidates
            .into_iter()
            .min_by(|&a, &b| scene.object_pose(a).translation.y.total_cmp(&scene.object_pose(b).translation.y))
    }

    /// The label the camera sees for object `i`: a bottle's colour; an onion's blemish while its
    /// patch faces the camera or once the onion was inspected; otherwise unknown.
    pub fn visible_label(&self, i: usize) -> Label {
        let Some(scene) = self.scene.as_ref() else { return Label::Unknown };
        let kind = scene.objects()[i].kind;
        match kind {
            ObjectKind::Bottle { .. } => Label::of(&kind),
            ObjectKind::Onion { blemished, blemish_dir } => {
                if self.inspected[i] {
                    return Label::of(&kind);
                }
                if blemished {
                    let pose = scene.object_pose(i);
                    let normal = pose.rotation * Vector3::from(blemish_dir);
                    let to_camera = (scene.camera_pose().translation.vector - pose.translation.vector).normalize();
                    if normal.dot(&to_camera) > self.rules.blemish_view_cos {
                        return Label::Blemished;
                    }
                }
                Label::Unknown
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

    /// The current observation (ground truth), once reset.
    pub fn observation(&self) -> Option<Observation> {
        let scene = self.scene.as_ref()?;
        let ooi = self.object_of_interest();
        Some(Observation {
            ee: scene.tcp_pose().translation.vector,
            object: ooi.map(|i| scene.object_pose(i).translation.vector),
            label: ooi.map_or(Label::Unknown, |i| self.visible_label(i)),
            held: scene.held().is_some(),
            fill: ooi.map_or(0.0, |i| self.fill(scene, i)),
        })
    }

    fn observe(&self) -> Vec<f64> {
        let obs = self.observation().map(|o| o.to_vec()).unwrap_or_else(|| vec![0.0; Observation::DIM]);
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
        let frac = |k: usize| ((k + ahead) as f64 / self.rules.routine_steps as f64).min(1.0);
        let tilt = self.rules.tilt_angle;
        match (self.kind, self.routine) {
            (_, Routine::Free) => 0.0,
            (SceneKind::Onion, Routine::Inspecting(k)) => std::f64::consts::PI * frac(k),
            (SceneKind::Pour, Routine::Tilting(k)) => tilt * frac(k),
            (SceneKind::Pour, Routine::Pouring(_)) => tilt,
            (SceneKind::Pour, Routine::Untilting(k)) => tilt * (1.0 - frac(k)),
            _ => 0.0,
        }
    }

    fn footprint(b: &virl_scenes::RegionBox, p: &Vector3<f64>) -> bool {
        p.x >= b.min.x && p.x <= b.max.x && p.y >= b.min.y && p.y <= b.max.y
    }

    /// Applies the grasp / release / inspect / tilt rules after a step.
    fn apply_rules(&mut self, events: &mut Vec<String>) {
        let kind = self.kind;
        let rules = self.rules.clone();
        let inspection = self.inspection_point();
        let ooi = self.object_of_interest();
        let scene = self.scene.as_mut().expect("reset");
        let tcp = scene.tcp_pose().translation.vector;
        match (scene.held(), self.routine) {
            (None, Routine::Free) => {
                if let Some(r) = self.released
                    && (scene.object_pose(r).translation.vector - tcp).norm() > 2.0 * rules.grasp_radius
                {
                    self.released = None;
                }
                if let Some(i) = ooi
                    && self.released != Some(i)
                    && (scene.object_pose(i).translation.vector - tcp).norm() <= rules.grasp_radius
                    && let Some(g) = scene.grasp()
                {
                    events.push(format!("grasp {}", scene.objects()[g].name));
                }
            }
            (Some(h), Routine::Free) => {
                let bin = *scene.region_box(Region::Bin).expect("both scenes have a bin");
                let slow = scene.object_velocity(h).norm() < rules.place_speed;
                // The object over the bin too, as over the tray: an onion hanging 3 cm beside
                // the TCP, let go with the TCP just inside the wall, landed on the wall's top and
                // stayed there.
                let held_at = scene.object_pose(h).translation.vector;
                let over_bin = Self::footprint(&bin, &tcp)
                    && Self::footprint(&bin, &held_at)
                    && tcp.z <= bin.max.z + rules.bin_release_height
                    && slow;
                match kind {
                    SceneKind::Onion => {
                        let good = *scene.region_box(Region::GoodZone).expect("the onion line has a good tray");
                        // The onion itself over the tray: a held onion pressed against the tray's
                        // wall stops on its rim while the TCP goes on inside.
                        let in_good = Self::footprint(&good, &tcp)
                            && Self::footprint(&good, &held_at)
                            && tcp.z <= good.min.z + rules.tray_release_height
                            && slow;
                        if over_bin || in_good {
                            scene.release();
                            self.released = Some(h);
                            events.push(format!(
                                "release {} over the {}",
                                scene.objects()[h].name,
                                if over_bin { "bin" } else { "good zone" }
                            ));
                        } else if !self.inspected[h]
                            && inspection.is_some_and(|p| (tcp - p).norm() <= rules.inspect_radius)
                        {
                            self.routine = Routine::Inspecting(0);
                            self.routine_object = Some(h);
                            events.push(format!("inspect {}", scene.objects()[h].name));
                        }
                    }
                    SceneKind::Pour => {
                        if over_bin {
                            scene.release();
                            self.released = Some(h);
                            events.push(format!("release {} over the bin", scene.objects()[h].name));
                        } else {
                            // Where the mouth will be once tilted: the tilt turns the held bottle
                            // about world x through the TCP.
                            let pose = scene.object_pose(h);
                            let mouth = pose * nalgebra::Point3::new(0.0, 0.0, scene.objects()[h].half_extents[2]);
                            let tilt = UnitQuaternion::from_euler_angles(rules.tilt_angle, 0.0, 0.0);
                            let mouth = tcp + tilt * (mouth.coords - tcp);
                            // The hand still: its last action short and, in arm mode, the bottle
                            // itself no longer carried (the arm may still be on its way to where
                            // it was sent).
                            let still = self.last_action_norm < rules.still_step
                                && (self.mode != EffectorMode::Arm
                                    || scene.object_velocity(h).norm() * self.config.control_period < rules.still_step);
                            let over_container = still
                                && [Region::BlueContainer, Region::BlackContainer].iter().any(|r| {
                                    let b = scene.region_box(*r).expect("the pour scene has both containers");
                                    let m = rules.container_margin;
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
                            if over_container && fill > rules.empty_fill {
                                let axis = scene.tcp_pose().rotation * Vector3::z();
                                let hz = scene.objects()[h].half_extents[2];
                                self.pour_frame =
                                    Some(((pose * nalgebra::Point3::new(0.0, 0.0, hz)).coords - tcp, axis));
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
        let (steps, pour_max, empty_fill) =
            (self.rules.routine_steps, self.rules.pour_max_steps, self.rules.empty_fill);
        let next = match self.routine {
            Routine::Free => Routine::Free,
            Routine::Inspecting(k) if k + 1 >= steps => {
                if let Some(o) = self.routine_object {
                    self.inspected[o] = true;
                }
                Routine::Free
            }
            Routine::Inspecting(k) => Routine::Inspecting(k + 1),
            Routine::Tilting(k) if k + 1 >= steps => Routine::Pouring(0),
            Routine::Tilting(k) => Routine::Tilting(k + 1),
            Routine::Pouring(k) => {
                let scene = self.scene.as_ref().expect("reset");
                let o = self.routine_object.unwrap_or(0);
                let empty = self.initial_particles[o] == 0
                    || (scene.particles_in_bottle(o) as f64) < empty_fill * self.initial_particles[o] as f64;
                if empty || k + 1 >= pour_max { Routine::Untilting(0) } else { Routine::Pouring(k + 1) }
            }
            Routine::Untilting(k) if k + 1 >= steps => Routine::Free,
            Routine::Untilting(k) => Routine::Untilting(k + 1),
        };
        self.routine = next;
    }

    /// The ground truth the reward is computed from ([`crate::reward`]), once reset.
    pub fn task_snapshot(&self) -> Option<TaskSnapshot> {
        let scene = self.scene.as_ref()?;
        let positions = scene.particle_positions();
        let objects = (0..scene.objects().len())
            .map(|i| {
                let kind = scene.objects()[i].kind;
                let liquid = match kind {
                    ObjectKind::Bottle { color } => {
                        let count = |region: Region| {
                            let b = scene.region_box(region).expect("the pour scene has both containers");
                            scene
                                .particles()
                                .iter()
                                .zip(&positions)
                                .filter(|(p, x)| p.bottle == i && b.contains(x))
                                .count()
                        };
                        Liquid {
                            initial: self.initial_particles[i],
                            in_bottle: scene.particles_in_bottle(i),
                            in_right: count(color.container()),
                            in_wrong: count(color.wrong_container()),
                            spilt: scene
                                .particles()
                                .iter()
                                .zip(&positions)
                                .filter(|(p, x)| p.bottle == i && x.z < self.rules.spill_height)
                                .count(),
                        }
                    }
                    ObjectKind::Onion { .. } => Liquid::default(),
                };
                ObjectState {
                    label: Label::of(&kind),
                    region: scene.region_of(i),
                    height: scene.object_pose(i).translation.z,
                    speed: scene.object_velocity(i).norm(),
                    liquid,
                }
            })
            .collect();
        Some(TaskSnapshot { objects })
    }

    /// What has been scored so far in the episode.
    pub fn progress(&self) -> &Progress {
        &self.progress
    }

    /// Whether every object is in its right place (onions) or poured and binned (bottles).
    pub fn success(&self) -> bool {
        self.task_snapshot().is_some_and(|now| crate::reward::success(&self.progress, &now))
    }

    /// How many objects are in their right place now (onions) or poured and binned (bottles);
    /// `success` is all of them.
    pub fn objects_right(&self) -> usize {
        self.task_snapshot()
            .map_or(0, |now| crate::reward::done_right(&self.progress, &now).into_iter().filter(|&r| r).count())
    }

    fn info(&self, events: Vec<String>, clipped: bool, success: bool) -> StepInfo {
        let scene = self.scene.as_ref().expect("reset");
        StepInfo {
            success,
            dealt_with: self.progress.dealt_with(),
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
        self.progress = Progress::new(n);
        self.command = scene.arm_joints().unwrap_or_default();
        self.setpoint = scene.tcp_pose().translation.vector;
        self.goal = None;
        self.routine = Routine::Free;
        self.routine_object = None;
        self.released = None;
        self.pour_frame = None;
        self.steps = 0;
        self.done = false;
        self.samples.clear();
        self.grid_origin = scene.steps();
        self.controller.reset();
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
            let (lo, hi) = (Vector3::from(self.rules.workspace_min), Vector3::from(self.rules.workspace_max));
            self.setpoint = self.setpoint.zip_zip_map(&lo, &hi, |v, l, h| v.clamp(l, h));
            if self.mode == EffectorMode::Arm {
                let tcp = self.scene.as_ref().expect("checked").tcp_pose().translation.vector;
                let m = self.config.max_step;
                self.setpoint = tcp + (self.setpoint - tcp).map(|d| d.clamp(-m, m));
            }
        }
        let angle = self.routine_angle(1);
        let rot = self.tcp_rotation(angle);
        let ooi = self.object_of_interest();
        let liquid: Vec<bool> = match (&self.scene, self.mode) {
            (Some(scene), EffectorMode::Arm) => {
                (0..scene.objects().len()).map(|i| self.fill(scene, i) > self.config.rules.empty_fill).collect()
            }
            _ => Vec::new(),
        };
        let scene = self.scene.as_mut().expect("checked");
        let substeps = (self.config.control_period / scene.dt()).round().max(1.0) as usize;
        // Arm mode: each command is reached at the end of the control period, the joints moving
        // uniformly towards it (within their velocity limits), as a streamed set-point is.
        let period = substeps as f64 * scene.dt();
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
                self.samples = vec![(Vec::new(), scene.tcp_pose().translation.vector)];
                r
            }
            EffectorMode::Arm => {
                let arm = scene.arm().expect("arm mode");
                let robot = arm.robot.clone();
                let tcp_link = robot.link_index(arm.which.tcp_link())?;
                let world_from_root = arm.world_from_root;
                let orientation = arm_orientation(self.kind, scene, ooi, self.routine, &self.setpoint);
                // The actor's goal for the motion under way, with the orientation the task asks
                // for there, for controllers that plan whole motions.
                let goal = self.goal.map(|g| TcpTarget {
                    position: g,
                    orientation: arm_orientation(self.kind, scene, ooi, Routine::Free, &g),
                    last_joint_offset: 0.0,
                });
                self.controller.set_goal(goal);
                let objects: Vec<SceneObject> = (0..scene.objects().len())
                    .map(|i| {
                        let obstacle = scene.obstacle(i);
                        let held = scene.held() == Some(i);
                        let tcp_from_object = held.then(|| scene.tcp_pose().inverse() * obstacle.pose);
                        SceneObject {
                            obstacle,
                            held,
                            tcp_from_object,
                            holds_liquid: liquid[i],
                            of_interest: ooi == Some(i),
                        }
                    })
                    .collect();
                self.controller.set_objects(&objects);
                // A tool whose axis is not along +x tilts the bottle about that axis: the TCP
                // then moves so that the bottle's mouth goes where the hand's tilt about world x
                // takes it (it pours where the hand's would).
                let position = match self.pour_frame {
                    Some((mouth, axis)) if self.routine != Routine::Free => {
                        let hand = UnitQuaternion::from_euler_angles(angle, 0.0, 0.0) * mouth;
                        let tool = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle) * mouth;
                        self.setpoint + (hand - tool)
                    }
                    _ => self.setpoint,
                };
                let target = TcpTarget { position, orientation, last_joint_offset: self.tilt_sign * angle };
                self.command =
                    self.controller.joint_command(&robot, tcp_link, &world_from_root, &self.command, &target)?;
                scene.set_arm_command_over(&self.command, period)?;
                // One control period, then (arm_settle) physics steps until the arm is where it
                // was sent, at most arm_settle periods more; sampled on the episode's 100 ms grid.
                let extra = if self.routine == Routine::Free { self.config.arm_settle * substeps } else { 0 };
                self.samples.clear();
                let mut r = Ok(());
                for k in 0..substeps + extra {
                    if k >= substeps && scene.arm_command_reached() != Some(false) {
                        // The motion commanded is done: the step ends with the TCP within
                        // SETTLE_TOLERANCE of its target, or when the controller, asked again,
                        // has nothing more to command towards it (a planner goes on along its
                        // path, an IK that stopped short takes another step).
                        if (scene.tcp_pose().translation.vector - target.position).norm() <= SETTLE_TOLERANCE {
                            break;
                        }
                        let next = self.controller.joint_command(
                            &robot,
                            tcp_link,
                            &world_from_root,
                            &self.command,
                            &target,
                        )?;
                        let moved = next.iter().zip(&self.command).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                        if moved < 1e-4 {
                            break;
                        }
                        // A correction within the step, finishing the motion commanded: at the
                        // velocity limits.
                        self.command = next;
                        scene.set_arm_command(&self.command)?;
                    }
                    r = scene.step();
                    if (scene.steps() - self.grid_origin).is_multiple_of(substeps as u64) {
                        self.samples
                            .push((scene.arm_joints().unwrap_or_default(), scene.tcp_pose().translation.vector));
                    }
                    if r.is_err() {
                        break;
                    }
                }
                r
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
        let now = self.task_snapshot().expect("reset");
        let (reward, progress) = crate::reward::step_reward(&self.rules, &self.progress, &now);
        self.progress = progress;
        self.steps += 1;
        let terminated = crate::reward::terminated(self.config.early_termination, failure.is_some(), &self.progress);
        let truncated = !terminated && self.steps >= self.config.horizon;
        self.done = terminated || truncated;
        let obs = self.observe();
        // The snapshot the reward was computed from also decides success (computed once a step).
        let success = crate::reward::success(&self.progress, &now);
        let mut info = self.info(events, clipped, success);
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
