//! A scripted pick-and-place policy for the arm: the smoke demo of `virl scene` and the sorting
//! regression tests (not the learned controller, and not the human expert).
//!
//! Every control tick (0.1 s) the script picks a Cartesian set-point for the tool centre point
//! for the current phase, moves it towards the phase's goal at a bounded speed, solves our
//! damped-least-squares IK from the previous command (so the joint path is continuous) and sends
//! the joint targets to the arm's motors. Onion: approach the most downstream onion on the belt
//! from above (tracking the belt), descend, grasp, lift, carry to the bin (blemished) or the good
//! zone, release, retreat. Bottle: approach the first bottle from the robot's side, grasp, lift,
//! carry over the matching container so that the mouth is above it after tilting, tilt with the
//! last wrist joint, hold, tilt back, carry to the bin, release, retreat.

use nalgebra::{Isometry3, Point3, Rotation3, UnitQuaternion, Vector3};
use serde::Serialize;
use virl_robots::{IkOptions, IkTarget, Orientation, Robot};

use virl_scenes::{EffectorMode, Error, ObjectKind, Region, Result, Scene, SceneKind};

/// Control period of the script, s: the task environments' control period.
pub const CONTROL_PERIOD: f64 = crate::task::CONTROL_PERIOD;

/// A phase of the scripted task.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Move to the pre-grasp pose.
    Approach,
    /// Move onto the object.
    Descend,
    /// Close the gripper.
    Grasp,
    /// Lift the object.
    Lift,
    /// Carry it over the destination (for a bottle: over the container).
    Carry,
    /// Tilt the bottle (pour).
    Tilt,
    /// Hold the tilt while the liquid flows.
    Pour,
    /// Tilt back upright.
    Untilt,
    /// Carry the bottle over the bin.
    ToBin,
    /// Open the gripper.
    Release,
    /// Move away, up.
    Retreat,
    /// Finished.
    Done,
}

/// A phase change, for logs and recordings.
#[derive(Clone, Debug, Serialize)]
pub struct PhaseEvent {
    /// Simulated time, s.
    pub time: f64,
    /// The phase entered.
    pub phase: Phase,
}

/// The scripted pick-and-place controller.
pub struct PickPlace {
    robot: Robot,
    tcp_link: usize,
    world_from_root: Isometry3<f64>,
    object: usize,
    phase: Phase,
    phase_start: f64,
    setpoint: Vector3<f64>,
    command: Vec<f64>,
    tilt_joint_start: f64,
    pour_point: Vector3<f64>,
    /// Phase changes so far.
    pub events: Vec<PhaseEvent>,
    /// Whether the grasp attached the object.
    pub grasped: bool,
}

const SPEED: f64 = 0.45; // set-point speed, m/s
const TILT: f64 = 2.0; // rad
const TILT_TIME: f64 = 1.2; // s
const POUR_TIME: f64 = 2.5; // s

impl PickPlace {
    /// A script for the scene's first object to handle (the most downstream onion; the first bottle).
    pub fn new(scene: &Scene) -> Result<PickPlace> {
        let arm = scene.arm().ok_or(Error::WrongMode { wanted: EffectorMode::Arm, mode: scene.mode })?;
        let robot = arm.robot.clone();
        let tcp_link = robot.link_index(arm.which.tcp_link())?;
        let object = match scene.kind {
            SceneKind::Onion => (0..scene.objects().len())
                .filter(|&i| scene.region_of(i) == Region::Belt)
                .min_by(|&a, &b| scene.object_pose(a).translation.y.total_cmp(&scene.object_pose(b).translation.y))
                .unwrap_or(0),
            SceneKind::Pour => 0,
        };
        let command = scene.arm_joints().unwrap_or_default();
        Ok(PickPlace {
            robot,
            tcp_link,
            world_from_root: arm.world_from_root,
            object,
            phase: Phase::Approach,
            phase_start: scene.time(),
            setpoint: scene.tcp_pose().translation.vector,
            command,
            tilt_joint_start: 0.0,
            pour_point: Vector3::zeros(),
            events: vec![PhaseEvent { time: scene.time(), phase: Phase::Approach }],
            grasped: false,
        })
    }

    /// The object the script handles.
    pub fn object(&self) -> usize {
        self.object
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    fn orientation(&self, kind: SceneKind) -> Orientation {
        if kind == SceneKind::Pour && matches!(self.phase, Phase::ToBin | Phase::Release | Phase::Retreat | Phase::Done)
        {
            // Dropping into the bin beside the robot: any orientation will do.
            return Orientation::Free;
        }
        match kind {
            // Gripper pointing down; yaw free.
            SceneKind::Onion => Orientation::Axis { local: Vector3::z(), world: -Vector3::z() },
            // Gripper horizontal towards +x, fingers horizontal (tool x down, y left, z forward).
            SceneKind::Pour => {
                let rot = Rotation3::from_basis_unchecked(&[-Vector3::z(), Vector3::y(), Vector3::x()]);
                Orientation::Full(self.world_from_root.rotation.inverse() * UnitQuaternion::from_rotation_matrix(&rot))
            }
        }
    }

    fn goal(&self, scene: &Scene) -> Vector3<f64> {
        let obj = scene.object_pose(self.object).translation.vector;
        let tcp = scene.tcp_pose().translation.vector;
        let lead = Vector3::new(0.0, -scene.conveyor_speed() * 0.3, 0.0);
        match (scene.kind, self.phase) {
            (SceneKind::Onion, Phase::Approach) => obj + lead + Vector3::new(0.0, 0.0, 0.12),
            (SceneKind::Onion, Phase::Descend | Phase::Grasp) => obj + lead,
            (SceneKind::Pour, Phase::Approach) => obj + Vector3::new(-0.14, 0.0, 0.0),
            (SceneKind::Pour, Phase::Descend | Phase::Grasp) => obj,
            (_, Phase::Lift) => Vector3::new(tcp.x, tcp.y, self.lift_height(scene)),
            (SceneKind::Onion, Phase::Carry | Phase::Release) => self.destination(scene),
            (SceneKind::Pour, Phase::Carry | Phase::Tilt | Phase::Pour | Phase::Untilt) => self.pour_point,
            (_, Phase::ToBin) => self.destination(scene),
            (_, Phase::Release) => self.destination(scene),
            (_, Phase::Retreat | Phase::Done) => Vector3::new(tcp.x, tcp.y, self.lift_height(scene) + 0.1),
            _ => tcp,
        }
    }

    fn lift_height(&self, scene: &Scene) -> f64 {
        scene.spec.work_height()
            + match scene.kind {
                SceneKind::Onion => 0.2,
                SceneKind::Pour => 0.35,
            }
    }

    /// Where the held object goes: bin or good zone (onion), the bin (bottle), above the region.
    fn destination(&self, scene: &Scene) -> Vector3<f64> {
        let region = match scene.objects()[self.object].kind {
            ObjectKind::Onion { blemished: true, .. } => Region::Bin,
            ObjectKind::Onion { blemished: false, .. } => Region::GoodZone,
            ObjectKind::Bottle { .. } => Region::Bin,
        };
        let b = scene.region_box(region).expect("scene has the region");
        let c = b.center();
        match region {
            Region::GoodZone => Vector3::new(c.x, c.y, b.min.z + 0.06),
            _ => Vector3::new(c.x, c.y, b.max.z + 0.2),
        }
    }

    /// World rotation axis of the last joint, and the TCP at `q`.
    fn tcp_at(&self, q: &[f64]) -> Isometry3<f64> {
        self.world_from_root * self.robot.link_poses_unchecked(q)[self.tcp_link]
    }

    /// Where the TCP must be so that the bottle's mouth is above the container after the tilt.
    fn compute_pour_point(&self, scene: &Scene) -> Vector3<f64> {
        let ObjectKind::Bottle { color } = scene.objects()[self.object].kind else { return Vector3::zeros() };
        let region = color.container();
        let b = scene.region_box(region).expect("pour scene has containers");
        let tcp = scene.tcp_pose();
        let tcp_from_obj = tcp.inverse() * scene.object_pose(self.object);
        let mouth_in_obj = Point3::new(0.0, 0.0, scene.objects()[self.object].half_extents[2]);
        // The tilt turns the last joint by TILT; its effect on the tool frame, from our FK.
        let mut q = self.command.clone();
        let before = self.tcp_at(&q);
        let last = q.len() - 1;
        q[last] += TILT;
        let after = self.tcp_at(&q);
        let rot_in_tool = before.rotation.inverse() * after.rotation;
        // At the pour point the tool has the carry orientation R; after the tilt, R·rot_in_tool.
        let r = match self.orientation(SceneKind::Pour) {
            Orientation::Full(q) => self.world_from_root.rotation * q,
            _ => tcp.rotation,
        };
        let mouth_offset = (r * rot_in_tool) * (tcp_from_obj * mouth_in_obj).coords;
        let c = b.center();
        let mouth_goal = Vector3::new(c.x, c.y, b.max.z + 0.06);
        mouth_goal - mouth_offset
    }

    fn enter(&mut self, phase: Phase, scene: &Scene) {
        self.phase = phase;
        self.phase_start = scene.time();
        self.events.push(PhaseEvent { time: scene.time(), phase });
    }

    /// One control tick: updates the phase and sends new joint targets.
    pub fn tick(&mut self, scene: &mut Scene) -> Result<()> {
        let t = scene.time() - self.phase_start;
        let tcp = scene.tcp_pose().translation.vector;
        let goal = self.goal(scene);
        // A goal that moves with the belt is tracked with a lag: widen the tolerance with its speed.
        let tol = 0.012 + 0.3 * scene.conveyor_speed();
        let at_goal = (tcp - goal).norm() < tol
            && (self.setpoint - goal).norm() < 0.006 + 1.5 * scene.conveyor_speed() * CONTROL_PERIOD;
        let timeout = t > 6.0;
        match self.phase {
            Phase::Approach | Phase::Descend | Phase::Lift | Phase::Carry | Phase::ToBin | Phase::Retreat
                if (at_goal || timeout) =>
            {
                let next = match (self.phase, scene.kind) {
                    (Phase::Approach, _) => Phase::Descend,
                    (Phase::Descend, _) => Phase::Grasp,
                    (Phase::Lift, SceneKind::Onion) => Phase::Carry,
                    (Phase::Lift, SceneKind::Pour) => {
                        self.pour_point = self.compute_pour_point(scene);
                        Phase::Carry
                    }
                    (Phase::Carry, SceneKind::Onion) => Phase::Release,
                    (Phase::Carry, SceneKind::Pour) => {
                        self.tilt_joint_start = self.command[self.command.len() - 1];
                        Phase::Tilt
                    }
                    (Phase::ToBin, _) => Phase::Release,
                    _ => Phase::Done,
                };
                self.enter(next, scene);
            }
            Phase::Grasp => {
                self.grasped = scene.grasp().is_some();
                self.enter(Phase::Lift, scene);
            }
            Phase::Tilt if t >= TILT_TIME => self.enter(Phase::Pour, scene),
            Phase::Pour if t >= POUR_TIME => self.enter(Phase::Untilt, scene),
            Phase::Untilt if t >= TILT_TIME => self.enter(Phase::ToBin, scene),
            Phase::Release => {
                scene.release();
                self.enter(Phase::Retreat, scene);
            }
            _ => {}
        }
        let goal = self.goal(scene);
        let delta = goal - self.setpoint;
        let max_step = SPEED * CONTROL_PERIOD;
        self.setpoint += if delta.norm() > max_step { delta * (max_step / delta.norm()) } else { delta };
        match self.phase {
            Phase::Tilt | Phase::Pour | Phase::Untilt => {
                let last = self.command.len() - 1;
                let s = (scene.time() - self.phase_start) / TILT_TIME;
                let frac = match self.phase {
                    Phase::Tilt => s.min(1.0),
                    Phase::Pour => 1.0,
                    _ => 1.0 - s.min(1.0),
                };
                self.command[last] = self.tilt_joint_start + TILT * frac;
            }
            Phase::Done => {}
            _ => {
                let target = IkTarget {
                    link: self.tcp_link,
                    point_in_link: Point3::origin(),
                    position: (self.world_from_root.inverse() * Point3::from(self.setpoint)).coords,
                    orientation: self.orientation(scene.kind),
                };
                let opts = IkOptions { max_iters: 60, ..IkOptions::default() };
                let sol = self.robot.solve_ik(&target, &self.command, &opts)?;
                self.command = sol.q;
            }
        }
        scene.set_arm_command(&self.command)?;
        Ok(())
    }

    /// Runs the script for `seconds` of simulated time (a control tick every
    /// [`CONTROL_PERIOD`]), calling `on_step` after every physics step; an error of `on_step`
    /// stops the run.
    pub fn run<E: From<Error>>(
        &mut self,
        scene: &mut Scene,
        seconds: f64,
        mut on_step: impl FnMut(&Scene, &PickPlace) -> std::result::Result<(), E>,
    ) -> std::result::Result<(), E> {
        let steps_per_tick = (CONTROL_PERIOD / scene.dt()).round().max(1.0) as u64;
        let total = (seconds / scene.dt()).round() as u64;
        for i in 0..total {
            if i % steps_per_tick == 0 {
                self.tick(scene)?;
            }
            scene.step()?;
            on_step(scene, self)?;
        }
        Ok(())
    }
}
