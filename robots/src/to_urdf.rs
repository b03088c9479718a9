//! Conversion of a validated [`Robot`] to `urdf_rs::Robot` (for `rapier3d-urdf`), and to a URDF
//! that standard parsers load (capsules, which the URDF standard lacks, as cylinders and spheres).

use nalgebra::{Isometry3, Translation3};

use crate::Robot;
use crate::model::{Geometry, JointKind, Limits, Shape};

/// A shape in standard URDF geometry: a capsule becomes its cylinder and the two spheres that
/// cap it (the same solid); other shapes stay as they are.
fn standard_shapes(shape: &Shape) -> Vec<(Isometry3<f64>, Geometry)> {
    match shape.geometry {
        Geometry::Capsule { radius, length } => {
            let end = |z: f64| shape.origin * Translation3::new(0.0, 0.0, z);
            vec![
                (shape.origin, Geometry::Cylinder { radius, length }),
                (end(length / 2.0), Geometry::Sphere { radius }),
                (end(-length / 2.0), Geometry::Sphere { radius }),
            ]
        }
        ref g => vec![(shape.origin, g.clone())],
    }
}

/// A pose as urdf-rs writes it (xyz, roll-pitch-yaw).
fn pose(iso: &Isometry3<f64>) -> urdf_rs::Pose {
    let (r, p, y) = iso.rotation.euler_angles();
    let t = iso.translation.vector;
    urdf_rs::Pose { xyz: urdf_rs::Vec3([t.x, t.y, t.z]), rpy: urdf_rs::Vec3([r, p, y]) }
}

/// A shape's geometry as urdf-rs writes it.
fn geometry(g: &Geometry) -> urdf_rs::Geometry {
    match g {
        Geometry::Box { size } => urdf_rs::Geometry::Box { size: urdf_rs::Vec3(*size) },
        Geometry::Cylinder { radius, length } => urdf_rs::Geometry::Cylinder { radius: *radius, length: *length },
        Geometry::Capsule { radius, length } => urdf_rs::Geometry::Capsule { radius: *radius, length: *length },
        Geometry::Sphere { radius } => urdf_rs::Geometry::Sphere { radius: *radius },
        Geometry::Mesh { filename, scale } => {
            urdf_rs::Geometry::Mesh { filename: filename.clone(), scale: Some(urdf_rs::Vec3(*scale)) }
        }
    }
}

impl Robot {
    /// The model as a `urdf_rs::Robot` (urdf-rs 0.9, the type `rapier3d-urdf` takes).
    pub fn to_urdf_rs(&self) -> urdf_rs::Robot {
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

    /// The model as URDF text that standard parsers (ROS's urdfdom, yourdfpy) load unchanged:
    /// the same links, joints, limits and inertials, every capsule written as a cylinder and two
    /// spheres, visual colours inline. The kinematics are the same; the collision solids are the
    /// same (a capsule is that union).
    pub fn to_standard_urdf(&self) -> Result<String, crate::Error> {
        let mut robot = self.to_urdf_rs();
        for (link, model) in robot.links.iter_mut().zip(&self.links) {
            link.visual = model
                .visuals
                .iter()
                .flat_map(|s| standard_shapes(s).into_iter().map(move |(o, g)| (s.rgba, o, g)))
                .enumerate()
                .map(|(k, (rgba, origin, g))| urdf_rs::Visual {
                    name: None,
                    origin: pose(&origin),
                    geometry: geometry(&g),
                    material: rgba.map(|c| urdf_rs::Material {
                        name: format!("{}_{k}", link.name),
                        color: Some(urdf_rs::Color { rgba: urdf_rs::Vec4(c) }),
                        texture: None,
                    }),
                })
                .collect();
            link.collision = model
                .collisions
                .iter()
                .flat_map(standard_shapes)
                .map(|(origin, g)| urdf_rs::Collision { name: None, origin: pose(&origin), geometry: geometry(&g) })
                .collect();
        }
        let body = urdf_rs::write_to_string(&robot).map_err(|e| crate::Error::File {
            file: format!("{} (standard URDF)", self.name),
            message: format!("could not write the URDF: {e}"),
        })?;
        Ok(format!(
            "<?xml version=\"1.0\"?>\n<!-- {} in standard URDF geometry (each capsule as a cylinder and two spheres), \
             written by `virl robots` (its export-standard option) from {}. -->\n{body}",
            self.name,
            self.source()
        ))
    }
}
