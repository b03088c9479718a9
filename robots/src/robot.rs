//! The validated robot model: loading, structure, joint limits.

use std::path::Path;

use crate::model::{Joint, Limits, Link};
use crate::urdf;
use crate::{Builtin, Error, Result};

/// A validated robot: a tree of links and joints with kinematics.
#[derive(Clone, Debug)]
pub struct Robot {
    pub(crate) name: String,
    pub(crate) source: String,
    pub(crate) links: Vec<Link>,
    pub(crate) joints: Vec<Joint>,
    /// Joint indices in parent-before-child order.
    pub(crate) order: Vec<usize>,
    /// Actuated joint indices, in configuration order.
    pub(crate) dofs: Vec<usize>,
    pub(crate) root: usize,
    pub(crate) base: usize,
    pub(crate) ee: usize,
}

/// Largest URDF file read, bytes.
pub const MAX_URDF_BYTES: u64 = 64 << 20;

impl Robot {
    /// Loads and validates a URDF file (a regular file of at most [`MAX_URDF_BYTES`]). Mesh file names resolve against its folder.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Robot> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = crate::files::read_text(path, MAX_URDF_BYTES)
            .map_err(|e| Error::File { file: file.clone(), message: e.message })?;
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
        // A depth-first walk from the root gives parent-before-child order and keeps each chain's
        // joints contiguous, in file order; joints it does not reach are on loops.
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); links.len()];
        for (j, joint) in joints.iter().enumerate() {
            children[joint.parent].push(j);
        }
        let mut order = Vec::with_capacity(joints.len());
        let mut stack = vec![root];
        while let Some(l) = stack.pop() {
            for &j in children[l].iter().rev() {
                stack.push(joints[j].child);
            }
            if let Some(pj) = links[l].parent_joint {
                order.push(pj);
            }
        }
        if order.len() != joints.len() {
            let mut reached = vec![false; joints.len()];
            order.iter().for_each(|&j| reached[j] = true);
            let j = reached.iter().position(|r| !r).unwrap_or(0);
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

    /// The leaf with the most actuated joints above it, then the most joints (ties: the first in
    /// file order). Linear in the number of links: depths follow the parent-before-child order.
    fn deepest_leaf(&self) -> usize {
        let mut depth = vec![(0usize, 0usize); self.links.len()];
        for &j in &self.order {
            let joint = &self.joints[j];
            let (dof, len) = depth[joint.parent];
            depth[joint.child] = (dof + joint.kind.is_actuated() as usize, len + 1);
        }
        let mut best = (self.root, 0usize, 0usize);
        for (l, &(dof, len)) in depth.iter().enumerate() {
            if (dof, len) > (best.1, best.2) {
                best = (l, dof, len);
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
