//! Arm controllers: an end-effector target → joint commands.

use nalgebra::{Isometry3, Point3, Vector3};
use virl_robots::{IkOptions, IkSolution, IkTarget, Orientation, Robot};

use crate::EnvError;

/// Where the tool centre point should go, in the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TcpTarget {
    /// Position, m.
    pub position: Vector3<f64>,
    /// Tool orientation constraint, in the world frame.
    pub orientation: Orientation,
    /// Extra rotation of the last joint on top of the IK solution, rad (turning an onion,
    /// tilting a bottle: the TCP lies on the last joint's axis, so it does not move).
    pub last_joint_offset: f64,
}

impl TcpTarget {
    /// Adds the target's `last_joint_offset` to the last joint of `q`, within its limits.
    pub fn turn_last_joint(&self, robot: &Robot, q: &mut [f64]) {
        if self.last_joint_offset != 0.0
            && let Some(last) = q.len().checked_sub(1)
        {
            let lim = robot.limits()[last];
            q[last] = (q[last] + self.last_joint_offset).clamp(lim.lower, lim.upper);
        }
    }
}

/// A movable object of the scene as an arm controller sees it, where it is now.
#[derive(Clone, Debug)]
pub struct SceneObject {
    /// Its bounding shape and pose.
    pub obstacle: virl_scenes::collision::Obstacle,
    /// Whether the gripper holds it.
    pub held: bool,
    /// Held, where it is in the TCP's frame.
    pub tcp_from_object: Option<Isometry3<f64>>,
    /// A bottle with liquid left in it (it spills when it leans).
    pub holds_liquid: bool,
    /// Whether it is the task's object of interest, as the observation's rules choose it (the
    /// object within 20 cm of the hand, else the lowest in y; while one is held it may be
    /// another).
    pub of_interest: bool,
}

/// Turns a TCP target into joint commands for a robot.
pub trait ArmController {
    /// Joint command for `target`, given the current command `q` (the controller may warm-start
    /// from it). `world_from_root` places the robot. An error (bad joint values, a failed solve)
    /// ends the step with that error.
    fn joint_command(
        &mut self,
        robot: &Robot,
        tcp_link: usize,
        world_from_root: &Isometry3<f64>,
        q: &[f64],
        target: &TcpTarget,
    ) -> Result<Vec<f64>, EnvError>;

    /// Forgets what the controller carried from the last episode (warm starts, filters); called
    /// by every environment reset. The controller itself stays in use.
    fn reset(&mut self);

    /// Where the motion the targets are heading along ends, in the world frame, with the
    /// orientation the task asks for there (a sub-task's goal: above the object, the grasp, the
    /// inspection point, the bin), when the actor knows it; `None` when it does not. Called by
    /// the environment before every [`ArmController::joint_command`] in arm mode
    /// ([`crate::TaskEnv::set_goal`]). Controllers that plan whole motions use it; the default
    /// ignores it.
    fn set_goal(&mut self, _goal: Option<TcpTarget>) {}

    /// The scene's movable objects where they are now, called by the environment before every
    /// [`ArmController::joint_command`] in arm mode. Controllers that plan around them (a
    /// planner's sub-task motions) use them; the default ignores them.
    fn set_objects(&mut self, _objects: &[SceneObject]) {}

    /// A short name for logs.
    fn name(&self) -> &'static str;
}

/// The full-chain IK of a TCP target given in the world frame (its position and orientation
/// constraint; not its `last_joint_offset`), from `start`: damped least squares
/// ([`Robot::solve_ik`]). The solver returns its best effort when it does not converge (see
/// [`IkSolution::converged`]); an error means bad input.
pub fn tcp_ik(
    robot: &Robot,
    tcp_link: usize,
    world_from_root: &Isometry3<f64>,
    target: &TcpTarget,
    start: &[f64],
    options: &IkOptions,
) -> Result<IkSolution, EnvError> {
    let root_from_world = world_from_root.inverse();
    let orientation = match target.orientation {
        Orientation::Free => Orientation::Free,
        Orientation::Axis { local, world } => Orientation::Axis { local, world: root_from_world.rotation * world },
        Orientation::Full(r) => Orientation::Full(root_from_world.rotation * r),
    };
    let ik_target = IkTarget {
        link: tcp_link,
        point_in_link: Point3::origin(),
        position: (root_from_world * Point3::from(target.position)).coords,
        orientation,
    };
    Ok(robot.solve_ik(&ik_target, start, options)?)
}

/// [`tcp_ik`] from `start` and, when that does not converge (caught against a joint limit, or
/// on the wrong side of a singularity), again from `fallback` (the episode's first
/// configuration): the converged answer, else the best effort from `start`.
pub fn tcp_ik_with_fallback(
    robot: &Robot,
    tcp_link: usize,
    world_from_root: &Isometry3<f64>,
    target: &TcpTarget,
    start: &[f64],
    fallback: &[f64],
    options: &IkOptions,
) -> Result<IkSolution, EnvError> {
    let solution = tcp_ik(robot, tcp_link, world_from_root, target, start, options)?;
    if solution.converged || fallback.len() != start.len() {
        return Ok(solution);
    }
    let again = tcp_ik(robot, tcp_link, world_from_root, target, fallback, options)?;
    Ok(if again.converged { again } else { solution })
}

/// The "standard URDF IK": damped least squares on the full chain from our FK (see
/// [`virl_robots::ik`]), warm-started from the previous command, joint limits enforced. When
/// the solve from there does not converge (caught against a joint limit), it is solved again
/// from the episode's first configuration and that answer taken if it converges, as the
/// planners' goal IK does; otherwise the best effort from the warm start.
#[derive(Clone, Debug)]
pub struct DlsIkController {
    /// Solver settings.
    pub options: IkOptions,
    /// The IK solution without the last-joint offset.
    base: Option<Vec<f64>>,
    /// The configuration of the episode's first command.
    home: Option<Vec<f64>>,
}

impl Default for DlsIkController {
    fn default() -> Self {
        DlsIkController { options: IkOptions { max_iters: 60, ..IkOptions::default() }, base: None, home: None }
    }
}

impl ArmController for DlsIkController {
    fn joint_command(
        &mut self,
        robot: &Robot,
        tcp_link: usize,
        world_from_root: &Isometry3<f64>,
        q: &[f64],
        target: &TcpTarget,
    ) -> Result<Vec<f64>, EnvError> {
        let start = self.base.clone().filter(|b| b.len() == q.len()).unwrap_or_else(|| q.to_vec());
        let home = self.home.get_or_insert_with(|| q.to_vec()).clone();
        // The solver returns its best effort when it does not converge; an error means bad input.
        let mut sol = tcp_ik_with_fallback(robot, tcp_link, world_from_root, target, &start, &home, &self.options)?.q;
        self.base = Some(sol.clone());
        target.turn_last_joint(robot, &mut sol);
        Ok(sol)
    }

    fn reset(&mut self) {
        self.base = None;
        self.home = None;
    }

    fn name(&self) -> &'static str {
        "dls_ik"
    }
}
