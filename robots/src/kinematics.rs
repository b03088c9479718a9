//! Forward kinematics and Jacobians of a [`Robot`], in f64.

use nalgebra::{DMatrix, Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::model::JointKind;
use crate::{Result, Robot};

impl Robot {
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
}
