//! The mapper as an arm controller of the task environments: a TCP target → the human-like
//! posture (θ0) → IK through the FK network from θ0 and the last solution → joint commands.
//!
//! θ0 comes from the human side when a human-IK network is given: the wrist for the target
//! (the target less the demonstrators' mean wrist-to-hand offset), the network's hip, shoulder
//! and elbow for that wrist, their arm angles, and the symbolic map. Without one, θ0 is the
//! mapped joints' current command. The four mapped joints move; the others stay at the map's
//! fixed values, except that the last joint also takes the target's `last_joint_offset` (turning
//! an onion, tilting a bottle), as the DLS controller does. Of the target's orientation the
//! mapper keeps the tool's pitch (pointing down at the onions; level, a bottle upright), when
//! the map states how the pitch follows the joints: the wrist holds it
//! ([`super::ik::pitch_locked_ik`]) and the other three joints reach the position; the heading
//! follows the arm's yaw. Without a pitch relation, the pitch follows the posture.

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use virl_env::EnvError;
use virl_env::controller::{ArmController, TcpTarget};
use virl_robots::{Orientation, Robot};

use super::dense::Scratch;
use super::fk::FkModel;
use super::human::{HumanIk, human_angles};
use super::ik::{FastIkConfig, PitchLock, fast_ik, pitch_locked_ik, refine};

/// The neuro-symbolic mapper as an [`ArmController`].
pub struct MapperController {
    fk: FkModel,
    human: Option<(HumanIk, [f64; 3])>,
    cfg: FastIkConfig,
    warm: Option<[f64; 4]>,
    scratch: Scratch,
    /// Targets the IK could not bring within 1 cm (true FK), since the last reset.
    pub misses: usize,
    /// Targets solved since the last reset.
    pub solves: usize,
}

impl MapperController {
    /// A mapper for the FK network's robot; `human` is the human-IK network with the mean
    /// wrist-to-hand offset of the demonstrations (world, m).
    pub fn new(fk: FkModel, human: Option<(HumanIk, [f64; 3])>) -> MapperController {
        MapperController {
            fk,
            human,
            // A control step has 100 ms: a short fallback, then the true-FK refinement, to the
            // tolerance of the baselines' full-chain IK (the network alone stops within 1 cm).
            cfg: FastIkConfig {
                fallback_iterations: 300,
                refine_tolerance_m: virl_robots::IkOptions::default().tol_position,
                ..FastIkConfig::default()
            },
            warm: None,
            scratch: Scratch::default(),
            misses: 0,
            solves: 0,
        }
    }

    /// θ0 for a target in the world frame, or `None` without a human side.
    fn theta0(&mut self, target: &[f64; 3]) -> Option<[f64; 4]> {
        let (human, offset) = self.human.as_ref()?;
        let wrist = [target[0] - offset[0], target[1] - offset[1], target[2] - offset[2]];
        let [_, shoulder, elbow] = human.posture(&wrist, &mut self.scratch);
        Some(self.fk.map.mapped(&human_angles(&shoulder, &elbow, &wrist, target)))
    }
}

/// The tool pitch (elevation of its z axis, rad, in the frame `base_from_world` leads to) that an
/// orientation constraint asks for; `None` when it leaves the pitch free.
fn wanted_pitch(orientation: &Orientation, base_from_world: &UnitQuaternion<f64>) -> Option<f64> {
    let z = match *orientation {
        Orientation::Free => return None,
        Orientation::Full(r) => base_from_world * (r * Vector3::z()),
        Orientation::Axis { local, world } => {
            let w = base_from_world * world;
            if (local - Vector3::z()).norm() < 1e-9 {
                w
            } else if (local + Vector3::z()).norm() < 1e-9 {
                -w
            } else if local.z.abs() < 1e-9 && w.xy().norm() < 1e-9 {
                // A tool axis across z held vertical: the tool's z is level.
                return Some(0.0);
            } else {
                return None;
            }
        }
    };
    Some(z.z.clamp(-1.0, 1.0).asin())
}

fn err(e: impl std::fmt::Display) -> EnvError {
    EnvError::BadConfig(format!("mapper: {e}"))
}

impl ArmController for MapperController {
    fn joint_command(
        &mut self,
        robot: &Robot,
        _tcp_link: usize,
        world_from_root: &Isometry3<f64>,
        q: &[f64],
        target: &TcpTarget,
    ) -> Result<Vec<f64>, EnvError> {
        if robot.name() != self.fk.robot.name() {
            return Err(err(format!(
                "the FK network is the {}'s, the arm is the {}",
                self.fk.robot.name(),
                robot.name()
            )));
        }
        let poses = self.fk.robot.link_poses(q).map_err(err)?;
        let world_from_base = world_from_root * poses[self.fk.robot.base_link()];
        let p = world_from_base.inverse() * Point3::from(target.position);
        let p_base = [p.x, p.y, p.z];
        let map = &self.fk.map;
        let current: [f64; 4] = {
            let mut t = [0.0; 4];
            for (k, e) in map.entries.iter().enumerate() {
                t[k] = q[e.dof];
            }
            t
        };
        let world = [target.position.x, target.position.y, target.position.z];
        let theta0 = self.theta0(&world).unwrap_or(current);
        let start = self.warm.unwrap_or(current);
        let base_from_world = world_from_base.rotation.inverse();
        let lock = match (&self.fk.map.tool_pitch, wanted_pitch(&target.orientation, &base_from_world)) {
            (Some(tool), Some(pitch)) => Some(PitchLock::new(tool, pitch)),
            _ => None,
        };
        let (theta, e) = match lock {
            Some(lock) => {
                let (theta, _, e) =
                    pitch_locked_ik(&self.fk, &p_base, &lock, &start, &self.cfg, &mut self.scratch).map_err(err)?;
                (theta, e)
            }
            None => {
                let (theta, _, _, _) =
                    fast_ik(&self.fk, &p_base, &theta0, &start, &self.cfg, &mut self.scratch).map_err(err)?;
                let (theta, e, _) =
                    refine(&self.fk.robot, &self.fk.map, &theta, &p_base, self.cfg.refine_tolerance_m, 100)
                        .map_err(err)?;
                (theta, e)
            }
        };
        self.solves += 1;
        self.misses += usize::from(e >= self.cfg.tolerance_m);
        self.warm = Some(theta);
        let mut cmd = self.fk.map.with_mapped(&theta);
        target.turn_last_joint(robot, &mut cmd);
        Ok(cmd)
    }

    fn reset(&mut self) {
        self.warm = None;
        self.misses = 0;
        self.solves = 0;
    }

    fn name(&self) -> &'static str {
        "mapper"
    }
}
