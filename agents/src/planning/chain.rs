//! Checker 1: a serial chain of spheres against axis-aligned boxes and the floor.
//!
//! The model of `ompl_problem.json` (its `note` field): frame i+1 = frame i · Rot(axis_i, q_i) ·
//! Trans(offset_i); spheres sit at 1/3, 2/3 and 3/3 (`points_per_link`) of every non-zero offset;
//! a sphere collides if its centre is within `sphere_radius` of a box, or, for all spheres but
//! the first link's, if its centre is below z = `sphere_radius`. The problem file also holds the
//! joint limits and the start/goal queries.

use std::path::Path;

use crate::{Error, Result};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use super::{JointSpace, StateValidity};

/// A start/goal pair.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
pub struct Query {
    /// Start configuration, rad.
    pub start: Vec<f64>,
    /// Goal configuration, rad.
    pub goal: Vec<f64>,
}

/// The problem file, as written by the OMPL anchor's `--dump-problem`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
pub struct ChainProblemSpec {
    /// Description of the model.
    #[serde(default)]
    pub note: String,
    /// Lower joint limits, rad.
    pub joint_low: Vec<f64>,
    /// Upper joint limits, rad.
    pub joint_high: Vec<f64>,
    /// Joint axes: "x", "y" or "z".
    pub axes: Vec<String>,
    /// Offset from joint i's frame to joint i+1's, m.
    pub offsets: Vec<[f64; 3]>,
    /// Sphere radius, m.
    pub sphere_radius: f64,
    /// Spheres per non-zero offset.
    pub points_per_link: usize,
    /// Boxes as (cx, cy, cz, hx, hy, hz), m.
    pub boxes_center_halfextent: Vec<[f64; 6]>,
    /// Seed the queries were drawn with.
    #[serde(default)]
    pub seed: u64,
    /// The queries.
    pub queries: Vec<Query>,
}

/// The validated analytic checker.
#[derive(Clone, Debug)]
pub struct ChainChecker {
    axes: Vec<usize>,
    offsets: Vec<Vector3<f64>>,
    fracs: Vec<f64>,
    radius: f64,
    box_lo: Vec<Vector3<f64>>,
    box_hi: Vec<Vector3<f64>>,
    /// The joint limits.
    pub space: JointSpace,
}

/// Largest problem file read, bytes.
pub const MAX_PROBLEM_BYTES: u64 = 64 << 20;
/// Most joints of a chain.
pub const MAX_JOINTS: usize = 64;
/// Most spheres per link.
pub const MAX_POINTS_PER_LINK: usize = 1000;
/// Most obstacle boxes.
pub const MAX_BOXES: usize = 100_000;
/// Most queries.
pub const MAX_QUERIES: usize = 100_000;

impl ChainProblemSpec {
    /// Reads and validates a problem file.
    pub fn from_file(path: &Path) -> Result<(ChainProblemSpec, ChainChecker)> {
        let text = virl_robots::files::read_text(path, MAX_PROBLEM_BYTES).map_err(|e| Error::file(path, e.message))?;
        let spec: ChainProblemSpec =
            serde_json::from_str(&text).map_err(|e| Error::file(path, format!("not a chain problem file: {e}")))?;
        let checker = spec.checker().map_err(|e| Error::file(path, format!("invalid problem: {e}")))?;
        Ok((spec, checker))
    }

    /// Builds the checker, validating every field (an error names the field).
    pub fn checker(&self) -> Result<ChainChecker> {
        let bad = |field: String, message: String| Err(Error::Invalid { what: field, message });
        let n = self.axes.len();
        if n == 0 || self.offsets.len() != n || self.joint_low.len() != n || self.joint_high.len() != n {
            return bad(
                "axes".into(),
                format!(
                    "axes ({}), offsets ({}), joint_low ({}) and joint_high ({}) must have the same, non-zero length",
                    n,
                    self.offsets.len(),
                    self.joint_low.len(),
                    self.joint_high.len()
                ),
            );
        }
        if n > MAX_JOINTS {
            return bad("axes".into(), format!("{n} joints, more than {MAX_JOINTS}"));
        }
        if self.points_per_link > MAX_POINTS_PER_LINK {
            return bad("points_per_link".into(), format!("{}: at most {MAX_POINTS_PER_LINK}", self.points_per_link));
        }
        if self.boxes_center_halfextent.len() > MAX_BOXES {
            return bad(
                "boxes_center_halfextent".into(),
                format!("{} boxes, more than {MAX_BOXES}", self.boxes_center_halfextent.len()),
            );
        }
        if self.queries.len() > MAX_QUERIES {
            return bad("queries".into(), format!("{} queries, more than {MAX_QUERIES}", self.queries.len()));
        }
        for (i, o) in self.offsets.iter().enumerate() {
            if o.iter().any(|v| !v.is_finite()) {
                return bad(format!("offsets[{i}]"), format!("{o:?} is not finite"));
            }
        }
        let mut axes = Vec::with_capacity(n);
        for (i, a) in self.axes.iter().enumerate() {
            axes.push(match a.as_str() {
                "x" => 0,
                "y" => 1,
                "z" => 2,
                other => return bad(format!("axes[{i}]"), format!("'{other}': must be x, y or z")),
            });
        }
        if !(self.sphere_radius.is_finite() && self.sphere_radius > 0.0) {
            return bad("sphere_radius".into(), format!("{} must be > 0", self.sphere_radius));
        }
        if self.points_per_link == 0 {
            return bad("points_per_link".into(), "must be ≥ 1".into());
        }
        for (i, b) in self.boxes_center_halfextent.iter().enumerate() {
            if b.iter().any(|v| !v.is_finite()) || b[3..].iter().any(|&h| h < 0.0) {
                return bad(
                    format!("boxes_center_halfextent[{i}]"),
                    format!("{b:?}: needs finite values and half extents ≥ 0"),
                );
            }
        }
        for (k, q) in self.queries.iter().enumerate() {
            if q.start.len() != n || q.goal.len() != n {
                return bad(format!("queries[{k}]"), format!("start and goal need {n} values"));
            }
            if q.start.iter().chain(&q.goal).any(|v| !v.is_finite()) {
                return bad(format!("queries[{k}]"), "start and goal must be finite".into());
            }
        }
        let space = JointSpace::new(self.joint_low.clone(), self.joint_high.clone())?;
        let m = self.points_per_link;
        Ok(ChainChecker {
            axes,
            offsets: self.offsets.iter().map(|o| Vector3::from(*o)).collect(),
            fracs: (1..=m).map(|k| k as f64 / m as f64).collect(),
            radius: self.sphere_radius,
            box_lo: self
                .boxes_center_halfextent
                .iter()
                .map(|b| Vector3::new(b[0] - b[3], b[1] - b[4], b[2] - b[5]))
                .collect(),
            box_hi: self
                .boxes_center_halfextent
                .iter()
                .map(|b| Vector3::new(b[0] + b[3], b[1] + b[4], b[2] + b[5]))
                .collect(),
            space,
        })
    }
}

fn rot(axis: usize, q: f64) -> Matrix3<f64> {
    let (s, c) = q.sin_cos();
    match axis {
        0 => Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c),
        1 => Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c),
        _ => Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0),
    }
}

impl ChainChecker {
    /// Sphere centres at `q`, link by link (only links with a non-zero offset have spheres).
    pub fn sphere_centers(&self, q: &[f64]) -> Vec<Vector3<f64>> {
        let mut r = Matrix3::identity();
        let mut p = Vector3::zeros();
        let mut out = Vec::with_capacity(self.offsets.len() * self.fracs.len());
        for i in 0..self.axes.len() {
            r *= rot(self.axes[i], q[i]);
            let off = r * self.offsets[i];
            if off != Vector3::zeros() {
                for &f in &self.fracs {
                    out.push(p + off * f);
                }
            }
            p += off;
        }
        out
    }

    /// Smallest signed clearance of any sphere to the boxes and the floor (m; < 0 is collision).
    pub fn clearance(&self, q: &[f64]) -> f64 {
        let pts = self.sphere_centers(q);
        let mut best = f64::INFINITY;
        for (k, p) in pts.iter().enumerate() {
            if k >= self.fracs.len() {
                best = best.min(p.z - self.radius);
            }
            for (lo, hi) in self.box_lo.iter().zip(&self.box_hi) {
                let c = p.zip_zip_map(lo, hi, |v, l, h| v.clamp(l, h));
                best = best.min((p - c).norm() - self.radius);
            }
        }
        best
    }
}

impl StateValidity for ChainChecker {
    fn dof(&self) -> usize {
        self.axes.len()
    }

    fn is_valid(&self, q: &[f64]) -> bool {
        let r2 = self.radius * self.radius;
        let mut rm = Matrix3::identity();
        let mut p = Vector3::zeros();
        let mut first = true;
        for i in 0..self.axes.len() {
            rm *= rot(self.axes[i], q[i]);
            let off = rm * self.offsets[i];
            if off == Vector3::zeros() {
                continue;
            }
            for &f in &self.fracs {
                let c = p + off * f;
                if !first && c.z < self.radius {
                    return false;
                }
                for (lo, hi) in self.box_lo.iter().zip(&self.box_hi) {
                    let d = c - c.zip_zip_map(lo, hi, |v, l, h| v.clamp(l, h));
                    if d.norm_squared() < r2 {
                        return false;
                    }
                }
            }
            first = false;
            p += off;
        }
        true
    }
}
