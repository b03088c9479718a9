//! The joint limits a motion planner times a robot's trajectories with, as a data file per
//! robot (`robots/planning/<robot>.toml`): per actuated joint a velocity (rad/s) and an
//! acceleration (rad/s²), as the robot's MoveIt configuration gives them. They are what a
//! planned path is executed at; commands sent to the joints directly are bound by the URDF's
//! velocity limits only.
//!
//! Loading checks the file against the robot: every actuated joint once, no other joint, each
//! number finite and positive, no velocity above the URDF's. Every error names the file, the
//! joint and the field.

use std::path::Path;

use serde::Deserialize;

use crate::Robot;

/// Velocity and acceleration limits per actuated joint, in the robot's joint order.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanningLimits {
    /// The robot's name.
    pub robot: String,
    /// Where the numbers come from (the file's `source`).
    pub source: String,
    /// rad/s.
    pub velocity: Vec<f64>,
    /// rad/s².
    pub acceleration: Vec<f64>,
}

/// A problem with a planning-limits file: the file, where in it, and what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}: {place}: {problem}")]
pub struct LimitsError {
    /// The file.
    pub file: String,
    /// The joint and field, e.g. `joint 'right_j3': acceleration`.
    pub place: String,
    /// What is wrong.
    pub problem: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLimits {
    robot: String,
    source: String,
    joint: toml::Table,
}

/// The files shipped in `robots/planning/`, by robot name.
pub fn builtin_limits_text(robot: &str) -> Option<(&'static str, &'static str)> {
    match robot {
        "sawyer" => Some((include_str!("../planning/sawyer.toml"), "robots/planning/sawyer.toml")),
        "lbr_iisy" => Some((include_str!("../planning/lbr_iisy.toml"), "robots/planning/lbr_iisy.toml")),
        _ => None,
    }
}

impl PlanningLimits {
    /// The shipped limits of a built-in robot.
    pub fn builtin(robot: &Robot) -> Result<PlanningLimits, LimitsError> {
        let (text, source) = builtin_limits_text(robot.name()).ok_or_else(|| LimitsError {
            file: "robots/planning".into(),
            place: format!("robot '{}'", robot.name()),
            problem: "no shipped planning limits (shipped: sawyer, lbr_iisy)".into(),
        })?;
        PlanningLimits::from_toml_str(text, source, robot)
    }

    /// Reads and checks a limits file against `robot`.
    pub fn from_file(path: &Path, robot: &Robot) -> Result<PlanningLimits, LimitsError> {
        let file = path.display().to_string();
        let text = crate::files::read_text(path, 1 << 20).map_err(|e| LimitsError {
            file: file.clone(),
            place: "file".into(),
            problem: e.message,
        })?;
        PlanningLimits::from_toml_str(&text, &file, robot)
    }

    /// Parses and checks a limits file; `source` names it in errors.
    pub fn from_toml_str(text: &str, source: &str, robot: &Robot) -> Result<PlanningLimits, LimitsError> {
        let err = |place: String, problem: String| LimitsError { file: source.to_string(), place, problem };
        let raw: RawLimits = toml::from_str(text)
            .map_err(|e| err("file".into(), format!("not a planning-limits file: {}", e.message())))?;
        if raw.robot != robot.name() {
            return Err(err("robot".into(), format!("'{}', but the robot is '{}'", raw.robot, robot.name())));
        }
        let names: Vec<String> = robot.actuated_joints().map(|j| j.name.clone()).collect();
        if let Some(extra) = raw.joint.keys().find(|k| !names.contains(k)) {
            return Err(err(
                format!("joint '{extra}'"),
                format!("not an actuated joint of the {} (its joints: {})", robot.name(), names.join(", ")),
            ));
        }
        let urdf = robot.limits();
        let (mut velocity, mut acceleration) = (Vec::with_capacity(names.len()), Vec::with_capacity(names.len()));
        for (name, hardware) in names.iter().zip(&urdf) {
            let place = |f: &str| format!("joint '{name}': {f}");
            let table = match raw.joint.get(name) {
                Some(toml::Value::Table(t)) => t,
                Some(v) => return Err(err(format!("joint '{name}'"), format!("{v}: must be a table"))),
                None => {
                    return Err(err(format!("joint '{name}'"), "missing (every actuated joint needs limits)".into()));
                }
            };
            if let Some(k) = table.keys().find(|k| !["velocity", "acceleration"].contains(&k.as_str())) {
                return Err(err(place(k), "unknown field (known: velocity, acceleration)".into()));
            }
            let number = |f: &str| -> Result<f64, LimitsError> {
                let v = match table.get(f) {
                    Some(toml::Value::Float(x)) => *x,
                    Some(toml::Value::Integer(i)) => *i as f64,
                    Some(v) => return Err(err(place(f), format!("{v}: must be a number"))),
                    None => return Err(err(place(f), "missing".into())),
                };
                if !v.is_finite() || v <= 0.0 {
                    return Err(err(place(f), format!("{v}: must be positive and finite")));
                }
                Ok(v)
            };
            let v = number("velocity")?;
            if v > hardware.velocity * (1.0 + 1e-9) {
                return Err(err(
                    place("velocity"),
                    format!("{v} rad/s: above the URDF's limit of {} rad/s", hardware.velocity),
                ));
            }
            velocity.push(v);
            acceleration.push(number("acceleration")?);
        }
        Ok(PlanningLimits { robot: raw.robot, source: raw.source, velocity, acceleration })
    }
}
