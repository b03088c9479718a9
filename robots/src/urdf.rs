//! A strict URDF reader.
//!
//! `urdf-rs` accepts files that are wrong (a non-numeric token inside `xyz` is skipped, NaN and
//! duplicate names pass, and a joint naming a missing link later panics inside `rapier3d-urdf`).
//! This reader parses the XML itself with `roxmltree`, checks every number, name and reference,
//! and reports the file, the element and what is wrong. The validated model is then converted
//! to `urdf_rs::Robot` (see [`crate::Robot::to_urdf_rs`]) for the physics loader, so both sides
//! see the same numbers.

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use roxmltree::{Document, Node};

use crate::model::{Geometry, Inertial, Joint, JointKind, Limits, Link, Shape};
use crate::{Error, Result};

/// The parts of a robot read from a URDF document, before the tree is built.
pub(crate) struct Parsed {
    pub name: String,
    pub links: Vec<Link>,
    pub joints: Vec<Joint>,
}

struct Ctx<'a> {
    file: &'a str,
    doc: &'a Document<'a>,
    base_dir: Option<&'a Path>,
}

impl Ctx<'_> {
    fn invalid(&self, node: Node, element: impl Into<String>, problem: impl Into<String>) -> Error {
        let pos = self.doc.text_pos_at(node.range().start);
        Error::Invalid { file: self.file.to_string(), line: pos.row, element: element.into(), problem: problem.into() }
    }
}

/// Parses URDF text. `file` names the source in errors; `base_dir` resolves mesh file names.
pub(crate) fn parse(text: &str, file: &str, base_dir: Option<&Path>) -> Result<Parsed> {
    let doc = Document::parse(text).map_err(|e| {
        // Errors about a document cut short are reported at its end, where the text stops.
        let (line, column) = match e {
            roxmltree::Error::UnclosedRootNode | roxmltree::Error::UnexpectedEndOfStream => end_position(text),
            _ => (e.pos().row, e.pos().col),
        };
        Error::Xml { file: file.to_string(), line, column, message: e.to_string() }
    })?;
    let ctx = Ctx { file, doc: &doc, base_dir };
    let root = doc.root_element();
    if root.tag_name().name() != "robot" {
        return Err(ctx.invalid(
            root,
            format!("<{}>", root.tag_name().name()),
            "the top-level element must be <robot>",
        ));
    }
    let name = required_attr(&ctx, root, "robot", "name")?.to_string();

    let materials = read_materials(&ctx, root)?;
    let mut links = Vec::new();
    let mut link_index: HashMap<String, usize> = HashMap::new();
    for node in root.children().filter(|n| n.has_tag_name("link")) {
        let link = read_link(&ctx, node, &materials)?;
        if link_index.insert(link.name.clone(), links.len()).is_some() {
            return Err(ctx.invalid(node, format!("link '{}'", link.name), "duplicate link name"));
        }
        links.push(link);
    }
    if links.is_empty() {
        return Err(ctx.invalid(root, format!("robot '{name}'"), "the robot has no <link>"));
    }

    let mut joints: Vec<Joint> = Vec::new();
    let mut joint_names: HashMap<String, usize> = HashMap::new();
    for node in root.children().filter(|n| n.has_tag_name("joint")) {
        let joint = read_joint(&ctx, node, &link_index)?;
        if joint_names.insert(joint.name.clone(), joints.len()).is_some() {
            return Err(ctx.invalid(node, format!("joint '{}'", joint.name), "duplicate joint name"));
        }
        let child = &mut links[joint.child];
        if let Some(other) = child.parent_joint {
            return Err(ctx.invalid(
                node,
                format!("joint '{}'", joint.name),
                format!(
                    "link '{}' already has parent joint '{}': a link can have only one parent",
                    child.name, joints[other].name
                ),
            ));
        }
        child.parent_joint = Some(joints.len());
        joints.push(joint);
    }
    Ok(Parsed { name, links, joints })
}

fn required_attr<'a>(ctx: &Ctx, node: Node<'a, 'a>, element: &str, attr: &str) -> Result<&'a str> {
    node.attribute(attr).ok_or_else(|| ctx.invalid(node, element.to_string(), format!("missing attribute '{attr}'")))
}

/// Line and column (1-based) just after the last character of `text`.
pub(crate) fn end_position(text: &str) -> (u32, u32) {
    let line = text.matches('\n').count() + 1;
    let column = text.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line as u32, column as u32)
}

fn parse_f64(ctx: &Ctx, node: Node, element: &str, attr: &str, text: &str) -> Result<f64> {
    let v: f64 = text
        .trim()
        .parse()
        .map_err(|_| ctx.invalid(node, element.to_string(), format!("{attr}=\"{text}\" is not a number")))?;
    if !v.is_finite() {
        return Err(ctx.invalid(node, element.to_string(), format!("{attr}=\"{text}\" is not finite")));
    }
    Ok(v)
}

fn number_attr(ctx: &Ctx, node: Node, element: &str, attr: &str) -> Result<f64> {
    let text = required_attr(ctx, node, element, attr)?;
    parse_f64(ctx, node, element, attr, text)
}

fn vector_attr<const N: usize>(
    ctx: &Ctx,
    node: Node,
    element: &str,
    attr: &str,
    default: Option<[f64; N]>,
) -> Result<[f64; N]> {
    let Some(text) = node.attribute(attr) else {
        return default.ok_or_else(|| ctx.invalid(node, element.to_string(), format!("missing attribute '{attr}'")));
    };
    let tokens: Vec<&str> = text.split_whitespace().collect();
    if tokens.len() != N {
        return Err(ctx.invalid(
            node,
            element.to_string(),
            format!("{attr}=\"{text}\" must have {N} numbers, found {}", tokens.len()),
        ));
    }
    let mut out = [0.0; N];
    for (o, t) in out.iter_mut().zip(tokens) {
        *o = parse_f64(ctx, node, element, attr, t)?;
    }
    Ok(out)
}

/// URDF `rpy`: fixed-axis roll, pitch, yaw, R = Rz(yaw)·Ry(pitch)·Rx(roll).
pub fn pose_from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    let rot = UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]);
    Isometry3::from_parts(Translation3::new(xyz[0], xyz[1], xyz[2]), rot)
}

fn read_origin(ctx: &Ctx, parent: Node, element: &str) -> Result<Isometry3<f64>> {
    match parent.children().find(|n| n.has_tag_name("origin")) {
        None => Ok(Isometry3::identity()),
        Some(o) => {
            let el = format!("{element} <origin>");
            let xyz = vector_attr::<3>(ctx, o, &el, "xyz", Some([0.0; 3]))?;
            let rpy = vector_attr::<3>(ctx, o, &el, "rpy", Some([0.0; 3]))?;
            Ok(pose_from_xyz_rpy(xyz, rpy))
        }
    }
}

fn read_materials(ctx: &Ctx, root: Node) -> Result<HashMap<String, [f64; 4]>> {
    let mut out = HashMap::new();
    for m in root.children().filter(|n| n.has_tag_name("material")) {
        let name = required_attr(ctx, m, "material", "name")?;
        if let Some(c) = m.children().find(|n| n.has_tag_name("color")) {
            let rgba = vector_attr::<4>(ctx, c, &format!("material '{name}' <color>"), "rgba", None)?;
            out.insert(name.to_string(), rgba);
        }
    }
    Ok(out)
}

fn positive(ctx: &Ctx, node: Node, element: &str, attr: &str) -> Result<f64> {
    let v = number_attr(ctx, node, element, attr)?;
    if v <= 0.0 {
        return Err(ctx.invalid(node, element.to_string(), format!("{attr}={v} must be > 0")));
    }
    Ok(v)
}

fn read_geometry(ctx: &Ctx, shape: Node, element: &str) -> Result<Geometry> {
    let g = shape
        .children()
        .find(|n| n.has_tag_name("geometry"))
        .ok_or_else(|| ctx.invalid(shape, element.to_string(), "missing <geometry>"))?;
    let Some(s) = g.children().find(|n| n.is_element()) else {
        return Err(ctx.invalid(g, element.to_string(), "<geometry> is empty"));
    };
    let el = format!("{element} <{}>", s.tag_name().name());
    Ok(match s.tag_name().name() {
        "box" => {
            let size = vector_attr::<3>(ctx, s, &el, "size", None)?;
            if size.iter().any(|&x| x <= 0.0) {
                return Err(ctx.invalid(s, el, "every box size must be > 0"));
            }
            Geometry::Box { size }
        }
        "cylinder" => {
            Geometry::Cylinder { radius: positive(ctx, s, &el, "radius")?, length: positive(ctx, s, &el, "length")? }
        }
        "capsule" => {
            Geometry::Capsule { radius: positive(ctx, s, &el, "radius")?, length: positive(ctx, s, &el, "length")? }
        }
        "sphere" => Geometry::Sphere { radius: positive(ctx, s, &el, "radius")? },
        "mesh" => {
            let filename = required_attr(ctx, s, &el, "filename")?.to_string();
            let scale = vector_attr::<3>(ctx, s, &el, "scale", Some([1.0; 3]))?;
            if let Some(dir) = ctx.base_dir {
                let rel = filename.strip_prefix("file://").unwrap_or(&filename);
                if !rel.starts_with("package://") && !dir.join(rel).is_file() {
                    return Err(ctx.invalid(s, el, format!("mesh file '{}' does not exist", dir.join(rel).display())));
                }
            }
            Geometry::Mesh { filename, scale }
        }
        other => return Err(ctx.invalid(s, el, format!("unknown geometry <{other}>"))),
    })
}

fn read_link(ctx: &Ctx, node: Node, materials: &HashMap<String, [f64; 4]>) -> Result<Link> {
    let name = required_attr(ctx, node, "link", "name")?.to_string();
    let element = format!("link '{name}'");
    let inertial = match node.children().find(|n| n.has_tag_name("inertial")) {
        None => None,
        Some(i) => {
            let el = format!("{element} <inertial>");
            let origin = read_origin(ctx, i, &el)?;
            let m = i
                .children()
                .find(|n| n.has_tag_name("mass"))
                .ok_or_else(|| ctx.invalid(i, el.clone(), "missing <mass>"))?;
            let mass = number_attr(ctx, m, &el, "value")?;
            if mass < 0.0 {
                return Err(ctx.invalid(m, el, format!("mass {mass} is negative")));
            }
            let t = i
                .children()
                .find(|n| n.has_tag_name("inertia"))
                .ok_or_else(|| ctx.invalid(i, el.clone(), "missing <inertia>"))?;
            let mut inertia = [0.0; 6];
            for (k, attr) in ["ixx", "iyy", "izz", "ixy", "ixz", "iyz"].iter().enumerate() {
                inertia[k] = number_attr(ctx, t, &el, attr)?;
            }
            if !inertia_is_valid(&inertia) {
                return Err(ctx.invalid(
                    t,
                    el,
                    "inertia tensor is not positive semi-definite (or breaks the triangle inequality)",
                ));
            }
            Some(Inertial { origin, mass, inertia })
        }
    };
    let mut visuals = Vec::new();
    for (k, v) in node.children().filter(|n| n.has_tag_name("visual")).enumerate() {
        let el = format!("{element} <visual> #{}", k + 1);
        let origin = read_origin(ctx, v, &el)?;
        let geometry = read_geometry(ctx, v, &el)?;
        let mut rgba = None;
        if let Some(m) = v.children().find(|n| n.has_tag_name("material")) {
            if let Some(c) = m.children().find(|n| n.has_tag_name("color")) {
                rgba = Some(vector_attr::<4>(ctx, c, &el, "rgba", None)?);
            } else if let Some(mname) = m.attribute("name") {
                rgba = materials.get(mname).copied();
            }
        }
        visuals.push(Shape { origin, geometry, rgba });
    }
    let mut collisions = Vec::new();
    for (k, c) in node.children().filter(|n| n.has_tag_name("collision")).enumerate() {
        let el = format!("{element} <collision> #{}", k + 1);
        let origin = read_origin(ctx, c, &el)?;
        let geometry = read_geometry(ctx, c, &el)?;
        collisions.push(Shape { origin, geometry, rgba: None });
    }
    Ok(Link { name, inertial, visuals, collisions, parent_joint: None })
}

/// Symmetric 3×3 tensor is PSD and the principal moments satisfy the triangle inequality.
fn inertia_is_valid(i: &[f64; 6]) -> bool {
    let m = nalgebra::Matrix3::new(i[0], i[3], i[4], i[3], i[1], i[5], i[4], i[5], i[2]);
    let eig = m.symmetric_eigenvalues();
    let scale = eig.iter().fold(0.0f64, |a, &b| a.max(b.abs())).max(1e-12);
    let tol = 1e-9 * scale;
    if eig.iter().any(|&e| e < -tol) {
        return false;
    }
    let (a, b, c) = (eig[0], eig[1], eig[2]);
    a + b >= c - tol && a + c >= b - tol && b + c >= a - tol
}

fn read_joint(ctx: &Ctx, node: Node, link_index: &HashMap<String, usize>) -> Result<Joint> {
    let name = required_attr(ctx, node, "joint", "name")?.to_string();
    let element = format!("joint '{name}'");
    let type_str = required_attr(ctx, node, &element, "type")?;
    let kind = match type_str {
        "revolute" => JointKind::Revolute,
        "continuous" => JointKind::Continuous,
        "prismatic" => JointKind::Prismatic,
        "fixed" => JointKind::Fixed,
        "floating" | "planar" => {
            return Err(ctx.invalid(
                node,
                element,
                format!("joint type '{type_str}' is not supported (use revolute, continuous, prismatic or fixed)"),
            ));
        }
        other => return Err(ctx.invalid(node, element, format!("unknown joint type '{other}'"))),
    };
    let link_ref = |role: &'static str| -> Result<usize> {
        let n = node
            .children()
            .find(|n| n.has_tag_name(role))
            .ok_or_else(|| ctx.invalid(node, element.clone(), format!("missing <{role}>")))?;
        let link = required_attr(ctx, n, &format!("{element} <{role}>"), "link")?;
        link_index.get(link).copied().ok_or_else(|| Error::MissingLink {
            file: ctx.file.to_string(),
            joint: name.clone(),
            role,
            link: link.to_string(),
        })
    };
    let parent = link_ref("parent")?;
    let child = link_ref("child")?;
    if parent == child {
        return Err(ctx.invalid(node, element, "parent and child are the same link"));
    }
    let origin = read_origin(ctx, node, &element)?;
    let axis_v = match node.children().find(|n| n.has_tag_name("axis")) {
        None => [1.0, 0.0, 0.0],
        Some(a) => vector_attr::<3>(ctx, a, &format!("{element} <axis>"), "xyz", None)?,
    };
    let axis_vec = Vector3::from(axis_v);
    if kind.is_actuated() && axis_vec.norm() < 1e-9 {
        return Err(ctx.invalid(node, element, "axis has zero length"));
    }
    let axis = Unit::try_new(axis_vec, 1e-12).unwrap_or(Vector3::x_axis());
    let limit_node = node.children().find(|n| n.has_tag_name("limit"));
    let limits = match (kind, limit_node) {
        (JointKind::Fixed, _) => None,
        (JointKind::Continuous, l) => {
            let (velocity, effort) = match l {
                Some(l) => read_vel_effort(ctx, l, &element)?,
                None => (f64::INFINITY, f64::INFINITY),
            };
            Some(Limits { lower: f64::NEG_INFINITY, upper: f64::INFINITY, velocity, effort })
        }
        (_, None) => {
            return Err(ctx.invalid(node, element, format!("a {type_str} joint needs a <limit>")));
        }
        (_, Some(l)) => {
            let el = format!("{element} <limit>");
            let lower = match l.attribute("lower") {
                Some(t) => parse_f64(ctx, l, &el, "lower", t)?,
                None => 0.0,
            };
            let upper = match l.attribute("upper") {
                Some(t) => parse_f64(ctx, l, &el, "upper", t)?,
                None => 0.0,
            };
            if lower > upper {
                return Err(Error::LimitOrder { file: ctx.file.to_string(), joint: name, lower, upper });
            }
            let (velocity, effort) = read_vel_effort(ctx, l, &element)?;
            Some(Limits { lower, upper, velocity, effort })
        }
    };
    Ok(Joint { name, kind, parent, child, origin, axis, limits, dof_index: None })
}

fn read_vel_effort(ctx: &Ctx, l: Node, element: &str) -> Result<(f64, f64)> {
    let el = format!("{element} <limit>");
    let velocity = number_attr(ctx, l, &el, "velocity")?;
    let effort = number_attr(ctx, l, &el, "effort")?;
    if velocity <= 0.0 {
        return Err(ctx.invalid(l, el, format!("velocity={velocity} must be > 0")));
    }
    if effort < 0.0 {
        return Err(ctx.invalid(l, el, format!("effort={effort} must be ≥ 0")));
    }
    Ok((velocity, effort))
}
