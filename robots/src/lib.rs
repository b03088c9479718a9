//! Robot models for virl: URDF files, a strict loader, and f64 kinematics.
//!
//! - [`Robot`]: a validated URDF tree. A `Robot` that exists has unique names, one root, no
//!   loops, finite numbers, ordered limits and valid inertias; every error names the file, the
//!   element and the problem.
//! - [`Robot::builtin`]: the three shipped models, `sawyer` (Rethink Sawyer, 7 DoF), `lbr_iisy`
//!   (KUKA LBR iisy 3 R760, 6 DoF) and `human_arm` (a human right arm on a torso, 7 DoF; the height
//!   is a parameter, see [`human::human_arm_urdf`]).
//! - Forward kinematics of every link frame ([`Robot::link_poses`]), the end effector
//!   ([`Robot::ee_pose`]), the geometric Jacobian ([`Robot::jacobian`]) and joint-limit checks.
//!
//! Limitations: only revolute, continuous, prismatic and fixed joints (floating and planar joints
//! are rejected); `mimic`, `dynamics` and `safety_controller` are ignored; mesh files are checked
//! for existence but not loaded.

#![warn(missing_docs)]

pub mod human;
pub mod ik;
pub mod model;
pub mod urdf;

use std::path::Path;

use nalgebra::{DMatrix, Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

pub use ik::{IkOptions, IkSolution, IkTarget, Orientation};
pub use model::{Geometry, Inertial, Joint, JointKind, Limits, Link, Shape};

/// Errors of the robots crate. Each carries the file and element it is about.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// File path.
        file: String,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The file is not well-formed XML.
    #[error("{file}:{line}:{column}: malformed XML: {message}")]
    Xml {
        /// File path.
        file: String,
        /// Line (1-based).
        line: u32,
        /// Column (1-based).
        column: u32,
        /// Parser message.
        message: String,
    },
    /// An element has a missing or invalid value.
    #[error("{file}:{line}: {element}: {problem}")]
    Invalid {
        /// File path.
        file: String,
        /// Line of the element (1-based).
        line: u32,
        /// The element, e.g. `joint 'right_j1' <origin>`.
        element: String,
        /// What is wrong.
        problem: String,
    },
    /// A joint names a link that is not defined.
    #[error("{file}: joint '{joint}' names {role} link '{link}', which is not defined")]
    MissingLink {
        /// File path.
        file: String,
        /// Joint name.
        joint: String,
        /// `parent` or `child`.
        role: &'static str,
        /// The missing link name.
        link: String,
    },
    /// The joints form a loop.
    #[error("{file}: joint '{joint}' closes a kinematic loop (links must form a tree)")]
    Loop {
        /// File path.
        file: String,
        /// A joint on the loop.
        joint: String,
    },
    /// There is not exactly one root link.
    #[error("{file}: the links must form one tree with one root, found roots {roots:?}")]
    Roots {
        /// File path.
        file: String,
        /// Links without a parent joint.
        roots: Vec<String>,
    },
    /// A joint's lower limit is above its upper limit.
    #[error("{file}: joint '{joint}': lower limit {lower} > upper limit {upper}")]
    LimitOrder {
        /// File path.
        file: String,
        /// Joint name.
        joint: String,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
    },
    /// A joint value lies outside its limits.
    #[error("joint '{joint}' = {value} is outside its limits [{min}, {max}]")]
    JointOutOfLimits {
        /// Joint name.
        joint: String,
        /// The value.
        value: f64,
        /// Lower limit.
        min: f64,
        /// Upper limit.
        max: f64,
    },
    /// A configuration has the wrong number of values.
    #[error("robot '{robot}' has {expected} joints, got {got} values")]
    WrongDof {
        /// Robot name.
        robot: String,
        /// Degrees of freedom.
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// A joint value is NaN or infinite.
    #[error("joint '{joint}' value {value} is not finite")]
    NonFinite {
        /// Joint name.
        joint: String,
        /// The value.
        value: f64,
    },
    /// No built-in robot of that name.
    #[error("unknown robot '{name}'; built-in robots: {known}")]
    UnknownRobot {
        /// Requested name.
        name: String,
        /// The known names.
        known: String,
    },
    /// No link of that name.
    #[error("robot '{robot}' has no link named '{link}'")]
    UnknownLink {
        /// Robot name.
        robot: String,
        /// Requested link.
        link: String,
    },
    /// A parameter is out of range.
    #[error("{what} = {value} is out of range {range}")]
    OutOfRange {
        /// The parameter.
        what: &'static str,
        /// Its value.
        value: f64,
        /// The accepted range.
        range: &'static str,
    },
}

/// Result with the crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// The shipped robot models.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Builtin {
    /// Rethink Robotics Sawyer, 7 DoF, on its pedestal.
    Sawyer,
    /// KUKA LBR iisy 3 R760, 6 DoF, on a 0.80 m mount.
    LbrIisy,
    /// Human right arm on a torso, 7 DoF, H = 1.75 m, M = 75 kg.
    HumanArm,
}

impl Builtin {
    /// Every built-in robot.
    pub const ALL: [Builtin; 3] = [Builtin::Sawyer, Builtin::LbrIisy, Builtin::HumanArm];

    /// The robot's name, as used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Builtin::Sawyer => "sawyer",
            Builtin::LbrIisy => "lbr_iisy",
            Builtin::HumanArm => "human_arm",
        }
    }

    /// Looks up a built-in robot by name.
    pub fn from_name(name: &str) -> Result<Builtin> {
        Self::ALL.into_iter().find(|b| b.name() == name).ok_or_else(|| Error::UnknownRobot {
            name: name.to_string(),
            known: Self::ALL.map(|b| b.name()).join(", "),
        })
    }

    /// The URDF text shipped in `robots/urdf/`.
    pub fn urdf_text(self) -> &'static str {
        match self {
            Builtin::Sawyer => include_str!("../urdf/sawyer.urdf"),
            Builtin::LbrIisy => include_str!("../urdf/lbr_iisy.urdf"),
            Builtin::HumanArm => include_str!("../urdf/human_arm.urdf"),
        }
    }

    /// The frame FK is reported in (`base` for Sawyer, `base_link` for the iisy, `human_base`
    /// (the floor point between the feet) for the human).
    pub fn base_link(self) -> &'static str {
        match self {
            Builtin::Sawyer => "base",
            Builtin::LbrIisy => "base_link",
            Builtin::HumanArm => "human_base",
        }
    }

    /// The end-effector link: Sawyer `right_hand`, iisy `flange`, human `grasp_site`.
    pub fn ee_link(self) -> &'static str {
        match self {
            Builtin::Sawyer => "right_hand",
            Builtin::LbrIisy => "flange",
            Builtin::HumanArm => "grasp_site",
        }
    }

    /// The tool centre point used for grasping (between the gripper fingers; the human's grasp site).
    pub fn tcp_link(self) -> &'static str {
        match self {
            Builtin::Sawyer => "right_tcp",
            Builtin::LbrIisy => "tcp",
            Builtin::HumanArm => "grasp_site",
        }
    }
}

/// A validated robot: a tree of links and joints with kinematics.
#[derive(Clone, Debug)]
pub struct Robot {
    name: String,
    source: String,
    links: Vec<Link>,
    joints: Vec<Joint>,
    /// Joint indices in parent-before-child order.
    order: Vec<usize>,
    /// Actuated joint indices, in configuration order.
    dofs: Vec<usize>,
    root: usize,
    base: usize,
    ee: usize,
}

impl Robot {
    /// Loads and validates a URDF file. Mesh file names resolve against its folder.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Robot> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io { file: file.clone(), source })?;
        Self::from_urdf_str(&text, &file, path.parent())
    }

    /// Parses and validates URDF text. `source` names it in errors.
    pub fn from_urdf_str(text: &str, source: &str, base_dir: Option<&Path>) -> Result<Robot> {
        let parsed = urdf::parse(text, source, base_dir)?;
        Self::build(parsed, source)
    }

    /// Loads a built-in robot.
    pub fn builtin(which: Builtin) -> Robot {
        let source = format!("robots/urdf/{}.urdf (built-in)", which.name());
        let mut robot = Self::from_urdf_str(which.urdf_text(), &source, None)
            .unwrap_or_else(|e| panic!("built-in URDF is invalid (a bug, caught by the tests): {e}"));
        robot.base = robot.link_index(which.base_link()).expect("built-in base link");
        robot.ee = robot.link_index(which.ee_link()).expect("built-in end-effector link");
        robot
    }

    /// Loads a built-in robot by name (`sawyer`, `lbr_iisy`, `human_arm`).
    pub fn by_name(name: &str) -> Result<Robot> {
        Ok(Self::builtin(Builtin::from_name(name)?))
    }

    fn build(parsed: urdf::Parsed, source: &str) -> Result<Robot> {
        let urdf::Parsed { name, links, mut joints } = parsed;
        let roots: Vec<usize> = (0..links.len()).filter(|&i| links[i].parent_joint.is_none()).collect();
        if roots.len() != 1 {
            // With n links and at most one parent each, zero roots means a loop.
            if roots.is_empty() {
                return Err(Error::Loop { file: source.to_string(), joint: joints[0].name.clone() });
            }
            // Several roots: either disconnected pieces or a loop hiding among them.
            if let Some(j) = find_loop(&links, &joints) {
                return Err(Error::Loop { file: source.to_string(), joint: joints[j].name.clone() });
            }
            return Err(Error::Roots {
                file: source.to_string(),
                roots: roots.iter().map(|&i| links[i].name.clone()).collect(),
            });
        }
        let root = roots[0];
        // Breadth-first from the root gives parent-before-child order; unreached joints are on loops.
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); links.len()];
        for (j, joint) in joints.iter().enumerate() {
            children[joint.parent].push(j);
        }
        let mut order = Vec::with_capacity(joints.len());
        let mut stack = vec![root];
        // Depth-first keeps each chain's joints contiguous, in file order.
        while let Some(l) = stack.pop() {
            for &j in children[l].iter().rev() {
                stack.push(joints[j].child);
            }
            if let Some(pj) = links[l].parent_joint {
                order.push(pj);
            }
        }
        if order.len() != joints.len() {
            let j = (0..joints.len()).find(|j| !order.contains(j)).unwrap_or(0);
            return Err(Error::Loop { file: source.to_string(), joint: joints[j].name.clone() });
        }
        let mut dofs = Vec::new();
        for &j in &order {
            if joints[j].kind.is_actuated() {
                joints[j].dof_index = Some(dofs.len());
                dofs.push(j);
            }
        }
        let mut robot =
            Robot { name, source: source.to_string(), links, joints, order, dofs, root, base: root, ee: root };
        robot.ee = robot.deepest_leaf();
        Ok(robot)
    }

    /// The leaf with the most actuated joints above it (ties: the first in file order).
    fn deepest_leaf(&self) -> usize {
        let mut best = (self.root, 0usize, 0usize);
        for l in 0..self.links.len() {
            let chain = self.chain_to(l);
            let dof = chain.iter().filter(|&&j| self.joints[j].kind.is_actuated()).count();
            if (dof, chain.len()) > (best.1, best.2) {
                best = (l, dof, chain.len());
            }
        }
        best.0
    }

    /// Joint indices from the root down to `link`.
    pub fn chain_to(&self, link: usize) -> Vec<usize> {
        let mut chain = Vec::new();
        let mut l = link;
        while let Some(j) = self.links[l].parent_joint {
            chain.push(j);
            l = self.joints[j].parent;
        }
        chain.reverse();
        chain
    }

    /// Robot name (the URDF `<robot name>`).
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Where the robot was read from.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// All links, in file order.
    pub fn links(&self) -> &[Link] {
        &self.links
    }

    /// All joints, in file order.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// Joint indices in parent-before-child order.
    pub fn joint_order(&self) -> &[usize] {
        &self.order
    }

    /// Number of actuated joints (the length of a configuration vector).
    pub fn dof(&self) -> usize {
        self.dofs.len()
    }

    /// The actuated joints, in configuration order.
    pub fn actuated_joints(&self) -> impl Iterator<Item = &Joint> {
        self.dofs.iter().map(|&j| &self.joints[j])
    }

    /// Index of the actuated joint `k` of the configuration in [`Robot::joints`].
    pub fn dof_joint(&self, k: usize) -> usize {
        self.dofs[k]
    }

    /// Index of the root link.
    pub fn root_link(&self) -> usize {
        self.root
    }

    /// Index of the base link (the frame [`Robot::ee_in_base`] reports in).
    pub fn base_link(&self) -> usize {
        self.base
    }

    /// Index of the end-effector link.
    pub fn ee_link(&self) -> usize {
        self.ee
    }

    /// Chooses another end-effector link.
    pub fn with_ee_link(mut self, name: &str) -> Result<Robot> {
        self.ee = self.link_index(name)?;
        Ok(self)
    }

    /// Chooses another base link.
    pub fn with_base_link(mut self, name: &str) -> Result<Robot> {
        self.base = self.link_index(name)?;
        Ok(self)
    }

    /// Index of the link called `name`.
    pub fn link_index(&self, name: &str) -> Result<usize> {
        self.links
            .iter()
            .position(|l| l.name == name)
            .ok_or_else(|| Error::UnknownLink { robot: self.name.clone(), link: name.to_string() })
    }

    /// Lower and upper position limits of each actuated joint.
    pub fn limits(&self) -> Vec<Limits> {
        self.actuated_joints().map(|j| j.limits.expect("actuated joints have limits")).collect()
    }

    /// Checks length and finiteness of a configuration.
    pub fn check_config(&self, q: &[f64]) -> Result<()> {
        if q.len() != self.dof() {
            return Err(Error::WrongDof { robot: self.name.clone(), expected: self.dof(), got: q.len() });
        }
        for (j, &v) in self.actuated_joints().zip(q) {
            if !v.is_finite() {
                return Err(Error::NonFinite { joint: j.name.clone(), value: v });
            }
        }
        Ok(())
    }

    /// Checks a configuration against the position limits.
    pub fn check_limits(&self, q: &[f64]) -> Result<()> {
        self.check_config(q)?;
        for (j, &v) in self.actuated_joints().zip(q) {
            let l = j.limits.expect("actuated joints have limits");
            if !l.contains(v) {
                return Err(Error::JointOutOfLimits { joint: j.name.clone(), value: v, min: l.lower, max: l.upper });
            }
        }
        Ok(())
    }

    /// A configuration clamped into the position limits (NaN is an error, not clamped).
    pub fn clamp_to_limits(&self, q: &[f64]) -> Result<Vec<f64>> {
        self.check_config(q)?;
        Ok(self.actuated_joints().zip(q).map(|(j, &v)| j.limits.expect("limits").clamp(v)).collect())
    }

    /// The transform of joint `j` at joint value `v`: `parent_from_child`.
    pub fn joint_transform(&self, j: usize, v: f64) -> Isometry3<f64> {
        let joint = &self.joints[j];
        match joint.kind {
            JointKind::Fixed => joint.origin,
            JointKind::Revolute | JointKind::Continuous => {
                joint.origin * UnitQuaternion::from_axis_angle(&joint.axis, v)
            }
            JointKind::Prismatic => joint.origin * Translation3::from(joint.axis.into_inner() * v),
        }
    }

    /// Every link frame in the root frame (`root_from_link`), indexed like [`Robot::links`].
    pub fn link_poses(&self, q: &[f64]) -> Result<Vec<Isometry3<f64>>> {
        self.check_config(q)?;
        Ok(self.link_poses_unchecked(q))
    }

    /// [`Robot::link_poses`] without the length and finiteness check (the caller guarantees them).
    pub fn link_poses_unchecked(&self, q: &[f64]) -> Vec<Isometry3<f64>> {
        let mut poses = vec![Isometry3::identity(); self.links.len()];
        for &j in &self.order {
            let joint = &self.joints[j];
            let v = joint.dof_index.map_or(0.0, |k| q[k]);
            poses[joint.child] = poses[joint.parent] * self.joint_transform(j, v);
        }
        poses
    }

    /// Pose of the end-effector link in the root frame.
    pub fn ee_pose(&self, q: &[f64]) -> Result<Isometry3<f64>> {
        Ok(self.link_poses(q)?[self.ee])
    }

    /// End-effector position in the base frame (`base_from_ee` translation), m.
    pub fn ee_in_base(&self, q: &[f64]) -> Result<Vector3<f64>> {
        let poses = self.link_poses(q)?;
        Ok((poses[self.base].inverse() * poses[self.ee]).translation.vector)
    }

    /// Geometric Jacobian (6 × dof, rows vx vy vz wx wy wz) of the point `point_in_link` on `link`,
    /// in the root frame. Columns of joints that do not move the link are zero.
    pub fn jacobian(&self, q: &[f64], link: usize, point_in_link: &Point3<f64>) -> Result<DMatrix<f64>> {
        let poses = self.link_poses(q)?;
        let p = poses[link] * point_in_link;
        let mut jac = DMatrix::zeros(6, self.dof());
        for j in self.chain_to(link) {
            let joint = &self.joints[j];
            let Some(k) = joint.dof_index else { continue };
            let frame = poses[joint.parent] * joint.origin;
            let axis = frame.rotation * joint.axis.into_inner();
            let (lin, ang) = match joint.kind {
                JointKind::Prismatic => (axis, Vector3::zeros()),
                _ => (axis.cross(&(p - Point3::from(frame.translation.vector))), axis),
            };
            jac.fixed_view_mut::<3, 1>(0, k).copy_from(&lin);
            jac.fixed_view_mut::<3, 1>(3, k).copy_from(&ang);
        }
        Ok(jac)
    }

    /// The end-effector Jacobian ([`Robot::jacobian`] at the end-effector origin).
    pub fn ee_jacobian(&self, q: &[f64]) -> Result<DMatrix<f64>> {
        self.jacobian(q, self.ee, &Point3::origin())
    }

    /// The model as a `urdf_rs::Robot` (urdf-rs 0.9, the type `rapier3d-urdf` takes).
    pub fn to_urdf_rs(&self) -> urdf_rs::Robot {
        fn pose(iso: &Isometry3<f64>) -> urdf_rs::Pose {
            let (r, p, y) = iso.rotation.euler_angles();
            let t = iso.translation.vector;
            urdf_rs::Pose { xyz: urdf_rs::Vec3([t.x, t.y, t.z]), rpy: urdf_rs::Vec3([r, p, y]) }
        }
        fn geometry(g: &Geometry) -> urdf_rs::Geometry {
            match g {
                Geometry::Box { size } => urdf_rs::Geometry::Box { size: urdf_rs::Vec3(*size) },
                Geometry::Cylinder { radius, length } => {
                    urdf_rs::Geometry::Cylinder { radius: *radius, length: *length }
                }
                Geometry::Capsule { radius, length } => urdf_rs::Geometry::Capsule { radius: *radius, length: *length },
                Geometry::Sphere { radius } => urdf_rs::Geometry::Sphere { radius: *radius },
                Geometry::Mesh { filename, scale } => {
                    urdf_rs::Geometry::Mesh { filename: filename.clone(), scale: Some(urdf_rs::Vec3(*scale)) }
                }
            }
        }
        let links = self
            .links
            .iter()
            .map(|l| urdf_rs::Link {
                name: l.name.clone(),
                inertial: l
                    .inertial
                    .as_ref()
                    .map(|i| urdf_rs::Inertial {
                        origin: pose(&i.origin),
                        mass: urdf_rs::Mass { value: i.mass },
                        inertia: urdf_rs::Inertia {
                            ixx: i.inertia[0],
                            iyy: i.inertia[1],
                            izz: i.inertia[2],
                            ixy: i.inertia[3],
                            ixz: i.inertia[4],
                            iyz: i.inertia[5],
                        },
                    })
                    .unwrap_or_default(),
                visual: l
                    .visuals
                    .iter()
                    .map(|s| urdf_rs::Visual {
                        name: None,
                        origin: pose(&s.origin),
                        geometry: geometry(&s.geometry),
                        material: None,
                    })
                    .collect(),
                collision: l
                    .collisions
                    .iter()
                    .map(|s| urdf_rs::Collision {
                        name: None,
                        origin: pose(&s.origin),
                        geometry: geometry(&s.geometry),
                    })
                    .collect(),
            })
            .collect();
        let joints = self
            .joints
            .iter()
            .map(|j| {
                let lim = j.limits.unwrap_or(Limits { lower: 0.0, upper: 0.0, velocity: 0.0, effort: 0.0 });
                urdf_rs::Joint {
                    name: j.name.clone(),
                    joint_type: match j.kind {
                        JointKind::Revolute => urdf_rs::JointType::Revolute,
                        JointKind::Continuous => urdf_rs::JointType::Continuous,
                        JointKind::Prismatic => urdf_rs::JointType::Prismatic,
                        JointKind::Fixed => urdf_rs::JointType::Fixed,
                    },
                    origin: pose(&j.origin),
                    parent: urdf_rs::LinkName { link: self.links[j.parent].name.clone() },
                    child: urdf_rs::LinkName { link: self.links[j.child].name.clone() },
                    axis: urdf_rs::Axis { xyz: urdf_rs::Vec3(j.axis.into_inner().into()) },
                    limit: urdf_rs::JointLimit {
                        lower: if lim.lower.is_finite() { lim.lower } else { 0.0 },
                        upper: if lim.upper.is_finite() { lim.upper } else { 0.0 },
                        effort: if lim.effort.is_finite() { lim.effort } else { 0.0 },
                        velocity: if lim.velocity.is_finite() { lim.velocity } else { 0.0 },
                    },
                    calibration: None,
                    dynamics: None,
                    mimic: None,
                    safety_controller: None,
                }
            })
            .collect();
        urdf_rs::Robot { name: self.name.clone(), links, joints, materials: Vec::new() }
    }
}

/// A joint on a cycle of parent links, if there is one.
fn find_loop(links: &[Link], joints: &[Joint]) -> Option<usize> {
    for start in 0..links.len() {
        let mut l = start;
        let mut steps = 0;
        while let Some(j) = links[l].parent_joint {
            l = joints[j].parent;
            steps += 1;
            if l == start || steps > links.len() {
                return Some(j);
            }
        }
    }
    None
}
