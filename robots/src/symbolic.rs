//! The symbolic half of the neuro-symbolic mapper: which robot joint follows which human joint
//! angle, as a data file per robot (`robots/maps/<robot>.toml`).
//!
//! Each entry maps one human angle to one robot joint:
//! `robot = clamp(sign · scale · human + offset)`, the clamp being the joint's URDF position
//! limits (when `clamp = true`). Every other actuated joint is held at the value given under
//! `[fixed]`. The four human angles are those the paper reads from the keypoints: the yaw of the
//! arm's plane at the hip, the shoulder's elevation, the elbow's flexion and the wrist's flexion.
//!
//! An optional `[tool_pitch]` states how the tool's pitch (the elevation of its z axis above
//! the base's horizontal plane) follows the mapped joints when the fixed ones are at their
//! values: `pitch = Σ coefficient · joint + offset` (rad). It holds for both shipped arms, whose
//! fixed joints leave the mapped pitch joints parallel; the mapper uses it to keep the tool level
//! or pointing down (the task's orientation) with the wrist, as a person keeps a bottle upright.
//!
//! Loading checks everything against the robot, and every error names the file, the entry and
//! the field.

use std::path::Path;

use serde::Deserialize;

use crate::Robot;

/// The human joint angles the map reads, rad.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum HumanAngle {
    /// Yaw of the plane of the arm about the vertical, through the hip.
    HipYaw,
    /// Elevation of the upper arm from hanging straight down.
    ShoulderElevation,
    /// Flexion of the elbow (0 = straight arm).
    ElbowFlexion,
    /// Flexion of the wrist (0 = hand in line with the forearm).
    WristFlexion,
}

impl HumanAngle {
    /// The four angles, in the order of the mapper's vectors.
    pub const ALL: [HumanAngle; 4] =
        [HumanAngle::HipYaw, HumanAngle::ShoulderElevation, HumanAngle::ElbowFlexion, HumanAngle::WristFlexion];

    /// The name used in map files.
    pub fn name(self) -> &'static str {
        match self {
            HumanAngle::HipYaw => "hip_yaw",
            HumanAngle::ShoulderElevation => "shoulder_elevation",
            HumanAngle::ElbowFlexion => "elbow_flexion",
            HumanAngle::WristFlexion => "wrist_flexion",
        }
    }

    /// Looks an angle up by its file name.
    pub fn from_name(name: &str) -> Option<HumanAngle> {
        Self::ALL.into_iter().find(|a| a.name() == name)
    }

    /// Position in [`HumanAngle::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
}

/// One line of the map: a robot joint following a human angle.
#[derive(Clone, Debug, PartialEq)]
pub struct MapEntry {
    /// The human angle read.
    pub human: HumanAngle,
    /// The robot joint's name.
    pub joint: String,
    /// Its index in the robot's configuration vector.
    pub dof: usize,
    /// +1 or −1.
    pub sign: f64,
    /// Added after sign and scale, rad.
    pub offset: f64,
    /// Multiplies the human angle (> 0).
    pub scale: f64,
    /// Whether the result is clamped to the joint's limits.
    pub clamp: bool,
    /// The joint's position limits.
    pub lower: f64,
    /// The joint's position limits.
    pub upper: f64,
}

impl MapEntry {
    /// The robot joint's value for a human angle.
    pub fn apply(&self, human: f64) -> f64 {
        let v = self.sign * self.scale * human + self.offset;
        if self.clamp { v.clamp(self.lower, self.upper) } else { v }
    }
}

/// A validated symbolic map for one robot.
#[derive(Clone, Debug, PartialEq)]
pub struct SymbolicMap {
    /// The robot's name (the URDF's, e.g. `sawyer`).
    pub robot: String,
    /// Where it was read from.
    pub source: String,
    /// The mapped joints, one per human angle, in [`HumanAngle::ALL`] order.
    pub entries: Vec<MapEntry>,
    /// The robot configuration with every joint at its fixed value (the mapped ones at 0).
    pub fixed: Vec<f64>,
    /// How the tool's pitch follows the mapped joints, when the file says.
    pub tool_pitch: Option<ToolPitch>,
}

/// The tool's pitch as a linear function of the mapped joints: `Σ coefficients[k] θ[k] + offset`.
#[derive(Clone, Debug, PartialEq)]
pub struct ToolPitch {
    /// Per mapped joint, in entry order (0 for joints that do not pitch the tool).
    pub coefficients: [f64; 4],
    /// rad.
    pub offset: f64,
}

impl ToolPitch {
    /// The tool's pitch at the mapped joints `theta`, rad.
    pub fn pitch(&self, theta: &[f64; 4]) -> f64 {
        self.coefficients.iter().zip(theta).map(|(c, t)| c * t).sum::<f64>() + self.offset
    }
}

/// A problem with a map file: the file, where in it, and what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}: {place}: {problem}")]
pub struct MapError {
    /// The file.
    pub file: String,
    /// The entry and field, e.g. `entry 2 (joint 'right_j3'): sign`.
    pub place: String,
    /// What is wrong.
    pub problem: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMap {
    robot: String,
    #[serde(default)]
    fixed: toml::Table,
    #[serde(default)]
    entry: Vec<toml::Table>,
    tool_pitch: Option<RawToolPitch>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawToolPitch {
    offset: f64,
    coefficients: toml::Table,
}

/// The maps shipped in `robots/maps/`, by robot name.
pub fn builtin_map_text(robot: &str) -> Option<(&'static str, &'static str)> {
    match robot {
        "sawyer" => Some((include_str!("../maps/sawyer.toml"), "robots/maps/sawyer.toml")),
        "lbr_iisy" => Some((include_str!("../maps/lbr_iisy.toml"), "robots/maps/lbr_iisy.toml")),
        _ => None,
    }
}

impl SymbolicMap {
    /// The shipped map of a built-in robot.
    pub fn builtin(robot: &Robot) -> Result<SymbolicMap, MapError> {
        let (text, source) = builtin_map_text(robot.name()).ok_or_else(|| MapError {
            file: "robots/maps".into(),
            place: format!("robot '{}'", robot.name()),
            problem: "no shipped map (shipped: sawyer, lbr_iisy)".into(),
        })?;
        SymbolicMap::from_toml_str(text, source, robot)
    }

    /// Reads and checks a map file against `robot`.
    pub fn from_file(path: &Path, robot: &Robot) -> Result<SymbolicMap, MapError> {
        let file = path.display().to_string();
        let text = crate::files::read_text(path, 1 << 20).map_err(|e| MapError {
            file: file.clone(),
            place: "file".into(),
            problem: e.message,
        })?;
        SymbolicMap::from_toml_str(&text, &file, robot)
    }

    /// Parses and checks a map; `source` names it in errors.
    pub fn from_toml_str(text: &str, source: &str, robot: &Robot) -> Result<SymbolicMap, MapError> {
        let err = |place: String, problem: String| MapError { file: source.to_string(), place, problem };
        let raw: RawMap =
            toml::from_str(text).map_err(|e| err("file".into(), format!("not a map file: {}", e.message())))?;
        if raw.robot != robot.name() {
            return Err(err("robot".into(), format!("'{}', but the robot is '{}'", raw.robot, robot.name())));
        }
        let dof_of = |name: &str| robot.actuated_joints().position(|j| j.name == name);
        let limits = robot.limits();
        let mut entries: Vec<MapEntry> = Vec::new();
        for (k, t) in raw.entry.iter().enumerate() {
            let label = match t.get("joint").and_then(|v| v.as_str()) {
                Some(j) => format!("entry {} (joint '{j}')", k + 1),
                None => format!("entry {}", k + 1),
            };
            let field = |f: &str| format!("{label}: {f}");
            for key in t.keys() {
                if !["human", "joint", "sign", "offset", "scale", "clamp"].contains(&key.as_str()) {
                    return Err(err(
                        field(key),
                        "unknown field (known: human, joint, sign, offset, scale, clamp)".into(),
                    ));
                }
            }
            let text_field = |f: &str| -> Result<String, MapError> {
                match t.get(f) {
                    Some(toml::Value::String(s)) => Ok(s.clone()),
                    Some(v) => Err(err(field(f), format!("{v}: must be a string"))),
                    None => Err(err(field(f), "missing".into())),
                }
            };
            let number = |f: &str, default: Option<f64>| -> Result<f64, MapError> {
                let v = match t.get(f) {
                    Some(toml::Value::Float(x)) => *x,
                    Some(toml::Value::Integer(i)) => *i as f64,
                    Some(v) => return Err(err(field(f), format!("{v}: must be a number"))),
                    None => return default.ok_or_else(|| err(field(f), "missing".into())),
                };
                if !v.is_finite() {
                    return Err(err(field(f), format!("{v}: must be finite")));
                }
                Ok(v)
            };
            let human_name = text_field("human")?;
            let human = HumanAngle::from_name(&human_name).ok_or_else(|| {
                err(
                    field("human"),
                    format!(
                        "'{human_name}' is not a human angle (known: {})",
                        HumanAngle::ALL.map(|a| a.name()).join(", ")
                    ),
                )
            })?;
            let joint = text_field("joint")?;
            let dof = dof_of(&joint).ok_or_else(|| {
                err(field("joint"), format!("robot '{}' has no actuated joint '{joint}'", robot.name()))
            })?;
            let sign = number("sign", None)?;
            if sign != 1.0 && sign != -1.0 {
                return Err(err(field("sign"), format!("{sign}: must be 1 or -1")));
            }
            let scale = number("scale", Some(1.0))?;
            if !(scale > 0.0 && scale <= 10.0) {
                return Err(err(field("scale"), format!("{scale}: must be in (0, 10]")));
            }
            let offset = number("offset", Some(0.0))?;
            if offset.abs() > 2.0 * std::f64::consts::PI {
                return Err(err(field("offset"), format!("{offset}: must be within ±2π rad")));
            }
            let clamp = match t.get("clamp") {
                None => true,
                Some(toml::Value::Boolean(b)) => *b,
                Some(v) => return Err(err(field("clamp"), format!("{v}: must be true or false"))),
            };
            if let Some(prev) = entries.iter().find(|e| e.human == human) {
                return Err(err(field("human"), format!("'{human_name}' is already mapped to '{}'", prev.joint)));
            }
            if entries.iter().any(|e| e.dof == dof) {
                return Err(err(field("joint"), format!("'{joint}' is already mapped by an earlier entry")));
            }
            let l = limits[dof];
            entries.push(MapEntry { human, joint, dof, sign, offset, scale, clamp, lower: l.lower, upper: l.upper });
        }
        for a in HumanAngle::ALL {
            if !entries.iter().any(|e| e.human == a) {
                return Err(err("entry".into(), format!("no entry maps '{}'", a.name())));
            }
        }
        entries.sort_by_key(|e| e.human);
        let mut fixed = vec![f64::NAN; robot.dof()];
        for e in &entries {
            fixed[e.dof] = 0.0;
        }
        for (name, v) in &raw.fixed {
            let place = format!("fixed: {name}");
            let dof = dof_of(name).ok_or_else(|| {
                err(place.clone(), format!("robot '{}' has no actuated joint '{name}'", robot.name()))
            })?;
            if let Some(e) = entries.iter().find(|e| e.dof == dof) {
                return Err(err(
                    place,
                    format!("the joint is mapped from '{}'; it cannot also be fixed", e.human.name()),
                ));
            }
            let v = match v {
                toml::Value::Float(x) => *x,
                toml::Value::Integer(i) => *i as f64,
                v => return Err(err(place, format!("{v}: must be a number (rad)"))),
            };
            let l = limits[dof];
            if !v.is_finite() || !l.contains(v) {
                return Err(err(place, format!("{v}: outside the joint's limits [{}, {}]", l.lower, l.upper)));
            }
            fixed[dof] = v;
        }
        if let Some(k) = fixed.iter().position(|v| v.is_nan()) {
            let name = &robot.actuated_joints().nth(k).expect("k < dof").name;
            return Err(err("fixed".into(), format!("joint '{name}' is neither mapped nor fixed")));
        }
        let tool_pitch = match raw.tool_pitch {
            None => None,
            Some(tp) => {
                if !tp.offset.is_finite() {
                    return Err(err("tool_pitch: offset".into(), format!("{}: must be finite (rad)", tp.offset)));
                }
                let mut coefficients = [0.0; 4];
                for (name, v) in &tp.coefficients {
                    let place = format!("tool_pitch: coefficients: {name}");
                    let k = entries.iter().position(|e| &e.joint == name).ok_or_else(|| {
                        err(place.clone(), "not a mapped joint (only mapped joints pitch the tool here)".into())
                    })?;
                    let v = match v {
                        toml::Value::Float(x) => *x,
                        toml::Value::Integer(i) => *i as f64,
                        v => return Err(err(place, format!("{v}: must be a number"))),
                    };
                    if !v.is_finite() {
                        return Err(err(place, format!("{v}: must be finite")));
                    }
                    coefficients[k] = v;
                }
                if coefficients.iter().all(|c| *c == 0.0) {
                    return Err(err("tool_pitch: coefficients".into(), "at least one must be non-zero".into()));
                }
                Some(ToolPitch { coefficients, offset: tp.offset })
            }
        };
        Ok(SymbolicMap { robot: raw.robot, source: source.to_string(), entries, fixed, tool_pitch })
    }

    /// The robot configuration for human angles (in [`HumanAngle::ALL`] order).
    pub fn configuration(&self, human: &[f64; 4]) -> Vec<f64> {
        let mut q = self.fixed.clone();
        for e in &self.entries {
            q[e.dof] = e.apply(human[e.human.index()]);
        }
        q
    }

    /// The mapped joints' values, in [`HumanAngle::ALL`] order (the mapper's θ).
    pub fn mapped(&self, human: &[f64; 4]) -> [f64; 4] {
        let mut t = [0.0; 4];
        for (k, e) in self.entries.iter().enumerate() {
            t[k] = e.apply(human[e.human.index()]);
        }
        t
    }

    /// The full configuration with the mapped joints at `theta` (in entry order).
    pub fn with_mapped(&self, theta: &[f64; 4]) -> Vec<f64> {
        let mut q = self.fixed.clone();
        for (e, &v) in self.entries.iter().zip(theta) {
            q[e.dof] = v;
        }
        q
    }

    /// The mapped joints' limits, in entry order.
    pub fn mapped_limits(&self) -> [(f64, f64); 4] {
        let mut l = [(0.0, 0.0); 4];
        for (k, e) in self.entries.iter().enumerate() {
            l[k] = (e.lower, e.upper);
        }
        l
    }

    /// The mapped joints' names, in entry order.
    pub fn mapped_names(&self) -> Vec<&str> {
        self.entries.iter().map(|e| e.joint.as_str()).collect()
    }
}
