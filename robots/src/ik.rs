//! Damped-least-squares inverse kinematics on the full chain, from the f64 FK and Jacobian.
//!
//! This is the "standard URDF IK": Levenberg-Marquardt-style updates
//! `Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e`, clamped to the joint limits every iteration, with an optional
//! null-space pull towards a rest posture. The task is a point on a link reaching a position, and
//! optionally an orientation: either one axis of the link aligned with a world direction (a
//! top-down grasp leaves the yaw free) or the full rotation.

use nalgebra::{DMatrix, DVector, Point3, UnitQuaternion, Vector3};

use crate::{Result, Robot};

/// The orientation part of an IK target.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Orientation {
    /// Position only.
    Free,
    /// `local` (an axis of the link frame) should point along `world` (in the root frame).
    Axis {
        /// Unit axis in the link frame.
        local: Vector3<f64>,
        /// Unit direction in the root frame.
        world: Vector3<f64>,
    },
    /// The link frame's full rotation in the root frame.
    Full(UnitQuaternion<f64>),
}

/// An IK target: a point on a link and where it should go (root frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkTarget {
    /// Link index.
    pub link: usize,
    /// The controlled point, in the link frame.
    pub point_in_link: Point3<f64>,
    /// Desired position of the point in the root frame, m.
    pub position: Vector3<f64>,
    /// Desired orientation.
    pub orientation: Orientation,
}

/// Solver settings.
#[derive(Clone, Debug, PartialEq)]
pub struct IkOptions {
    /// Maximum iterations.
    pub max_iters: usize,
    /// Damping λ (m or rad).
    pub damping: f64,
    /// Position tolerance, m.
    pub tol_position: f64,
    /// Orientation tolerance, rad.
    pub tol_orientation: f64,
    /// Largest joint change per iteration, rad.
    pub max_step: f64,
    /// Weight of orientation errors relative to position errors, m/rad.
    pub orientation_weight: f64,
    /// Rest posture for the null-space pull (`None`: no pull).
    pub rest: Option<Vec<f64>>,
    /// Gain of the null-space pull (0..1 per iteration).
    pub rest_gain: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            max_iters: 300,
            damping: 0.02,
            tol_position: 2e-4,
            tol_orientation: 2e-3,
            max_step: 0.25,
            orientation_weight: 0.3,
            rest: None,
            rest_gain: 0.05,
        }
    }
}

/// The outcome of an IK solve.
#[derive(Clone, Debug, PartialEq)]
pub struct IkSolution {
    /// The configuration reached (always within the joint limits).
    pub q: Vec<f64>,
    /// Remaining position error, m.
    pub position_error: f64,
    /// Remaining orientation error, rad.
    pub orientation_error: f64,
    /// Iterations used.
    pub iterations: usize,
    /// Whether both tolerances were met.
    pub converged: bool,
}

impl Robot {
    /// Solves IK from `q0` with damped least squares (see the module docs).
    pub fn solve_ik(&self, target: &IkTarget, q0: &[f64], opts: &IkOptions) -> Result<IkSolution> {
        let mut q = self.clamp_to_limits(q0)?;
        let limits = self.limits();
        let n = self.dof();
        let mut best: Option<IkSolution> = None;
        for it in 0..=opts.max_iters {
            let poses = self.link_poses_unchecked(&q);
            let pose = poses[target.link];
            let p = pose * target.point_in_link;
            let e_pos = target.position - p.coords;
            let jac = self.jacobian(&q, target.link, &target.point_in_link)?;
            let (rows, e_rot_vec, rot_err): (Vec<DVector<f64>>, Vec<f64>, f64) = match target.orientation {
                Orientation::Free => (Vec::new(), Vec::new(), 0.0),
                Orientation::Axis { local, world } => {
                    let a = pose.rotation * local.normalize();
                    let w = world.normalize();
                    let e = a.cross(&w);
                    let angle = a.dot(&w).clamp(-1.0, 1.0).acos();
                    // Two directions perpendicular to the current axis: rotation about the axis is free.
                    let u = a.cross(&if a.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() }).normalize();
                    let v = a.cross(&u);
                    let mut rows = Vec::new();
                    let mut errs = Vec::new();
                    for d in [u, v] {
                        rows.push(DVector::from_iterator(
                            n,
                            (0..n).map(|k| d.dot(&jac.fixed_view::<3, 1>(3, k).into_owned())),
                        ));
                        // e has magnitude sin(angle); scale to the angle so large errors are not under-weighted.
                        let scale = if e.norm() > 1e-12 {
                            angle / e.norm()
                        } else if angle > 1.0 {
                            1.0
                        } else {
                            0.0
                        };
                        let mut ed = d.dot(&e) * scale;
                        if angle > 3.0 && ed.abs() < 1e-6 {
                            ed = 1.0; // antiparallel: any perpendicular rotation helps
                        }
                        errs.push(ed);
                    }
                    (rows, errs, angle)
                }
                Orientation::Full(want) => {
                    let err = (want * pose.rotation.inverse()).scaled_axis();
                    let rows = (0..3).map(|r| DVector::from_iterator(n, (0..n).map(|k| jac[(3 + r, k)]))).collect();
                    (rows, vec![err.x, err.y, err.z], err.norm())
                }
            };
            let pos_err = e_pos.norm();
            let sol = IkSolution {
                q: q.clone(),
                position_error: pos_err,
                orientation_error: rot_err,
                iterations: it,
                converged: pos_err <= opts.tol_position && rot_err <= opts.tol_orientation,
            };
            let score = |s: &IkSolution| s.position_error + opts.orientation_weight * s.orientation_error;
            if best.as_ref().is_none_or(|b| score(&sol) < score(b)) {
                best = Some(sol.clone());
            }
            if sol.converged || it == opts.max_iters {
                break;
            }
            // Stack the task: 3 position rows, then weighted orientation rows.
            let m = 3 + rows.len();
            let mut a = DMatrix::zeros(m, n);
            let mut e = DVector::zeros(m);
            for r in 0..3 {
                for k in 0..n {
                    a[(r, k)] = jac[(r, k)];
                }
                e[r] = e_pos[r];
            }
            let w = opts.orientation_weight;
            for (i, (row, err)) in rows.iter().zip(&e_rot_vec).enumerate() {
                for k in 0..n {
                    a[(3 + i, k)] = w * row[k];
                }
                e[3 + i] = w * err;
            }
            let lambda2 = opts.damping * opts.damping;
            let jjt = &a * a.transpose() + DMatrix::identity(m, m) * lambda2;
            let Some(inv) = jjt.try_inverse() else { break };
            let pinv = a.transpose() * inv;
            let mut dq = &pinv * &e;
            if let Some(rest) = &opts.rest {
                let null = DMatrix::identity(n, n) - &pinv * &a;
                let pull = DVector::from_iterator(n, (0..n).map(|k| (rest[k] - q[k]) * opts.rest_gain));
                dq += null * pull;
            }
            let largest = dq.amax();
            if largest > opts.max_step {
                dq *= opts.max_step / largest;
            }
            for k in 0..n {
                q[k] = (q[k] + dq[k]).clamp(limits[k].lower, limits[k].upper);
            }
        }
        Ok(best.expect("at least one iteration ran"))
    }
}
