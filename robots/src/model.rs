//! The validated robot model: links, joints, shapes and limits.

use nalgebra::{Isometry3, Unit, Vector3};

/// A primitive or mesh shape of a link, in the link frame.
#[derive(Clone, Debug, PartialEq)]
pub enum Geometry {
    /// Box with full side lengths, m.
    Box {
        /// Full side lengths along x, y, z, m.
        size: [f64; 3],
    },
    /// Cylinder along the shape frame's z axis, centred at its origin.
    Cylinder {
        /// Radius, m.
        radius: f64,
        /// Full length, m.
        length: f64,
    },
    /// Capsule along the shape frame's z axis: a cylinder of `length` with hemispherical caps.
    Capsule {
        /// Radius, m.
        radius: f64,
        /// Length of the cylindrical part, m.
        length: f64,
    },
    /// Sphere centred at the shape frame's origin.
    Sphere {
        /// Radius, m.
        radius: f64,
    },
    /// A mesh file (validated to exist; the scenes use primitive shapes only).
    Mesh {
        /// File name as written in the URDF.
        filename: String,
        /// Scale per axis.
        scale: [f64; 3],
    },
}

/// A shape placed in its link's frame, with an optional colour.
#[derive(Clone, Debug, PartialEq)]
pub struct Shape {
    /// Pose of the shape in the link frame (`link_from_shape`).
    pub origin: Isometry3<f64>,
    /// The shape.
    pub geometry: Geometry,
    /// RGBA colour in 0..1 (visual shapes only).
    pub rgba: Option<[f64; 4]>,
}

/// Mass properties of a link.
#[derive(Clone, Debug, PartialEq)]
pub struct Inertial {
    /// Pose of the centre of mass frame in the link frame.
    pub origin: Isometry3<f64>,
    /// Mass, kg (≥ 0).
    pub mass: f64,
    /// Inertia tensor about the COM in the COM frame: ixx, iyy, izz, ixy, ixz, iyz (kg·m²).
    pub inertia: [f64; 6],
}

/// A rigid link.
#[derive(Clone, Debug, PartialEq)]
pub struct Link {
    /// Link name (unique in the robot).
    pub name: String,
    /// Mass properties, if the URDF gives them.
    pub inertial: Option<Inertial>,
    /// Visual shapes.
    pub visuals: Vec<Shape>,
    /// Collision shapes.
    pub collisions: Vec<Shape>,
    /// Index of the joint whose child this link is (`None` for the root).
    pub parent_joint: Option<usize>,
}

/// The kind of a joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, with position limits.
    Revolute,
    /// Rotation about the axis, without position limits.
    Continuous,
    /// Translation along the axis, with position limits.
    Prismatic,
    /// Rigid attachment.
    Fixed,
}

impl JointKind {
    /// Whether the joint has a degree of freedom.
    pub fn is_actuated(self) -> bool {
        !matches!(self, JointKind::Fixed)
    }

    /// The URDF type name.
    pub fn as_str(self) -> &'static str {
        match self {
            JointKind::Revolute => "revolute",
            JointKind::Continuous => "continuous",
            JointKind::Prismatic => "prismatic",
            JointKind::Fixed => "fixed",
        }
    }
}

/// Limits of an actuated joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Lower position limit, rad or m (−∞ for continuous joints).
    pub lower: f64,
    /// Upper position limit, rad or m (+∞ for continuous joints).
    pub upper: f64,
    /// Velocity limit, rad/s or m/s (> 0).
    pub velocity: f64,
    /// Effort limit, N·m or N (≥ 0).
    pub effort: f64,
}

impl Limits {
    /// Whether `value` is inside the position limits (inclusive).
    pub fn contains(&self, value: f64) -> bool {
        value >= self.lower && value <= self.upper
    }

    /// `value` clamped into the position limits.
    pub fn clamp(&self, value: f64) -> f64 {
        value.clamp(self.lower, self.upper)
    }
}

/// A joint between a parent and a child link.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// Joint name (unique in the robot).
    pub name: String,
    /// Joint kind.
    pub kind: JointKind,
    /// Index of the parent link.
    pub parent: usize,
    /// Index of the child link.
    pub child: usize,
    /// Pose of the joint frame in the parent link frame (`parent_from_joint`) at q = 0.
    pub origin: Isometry3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// Limits (actuated joints only; continuous joints have infinite position limits).
    pub limits: Option<Limits>,
    /// Index into the configuration vector, for actuated joints.
    pub dof_index: Option<usize>,
}
