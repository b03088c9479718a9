//! `virl robots` and `virl fk`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use serde_json::{Value, json};
use virl_env::fsio::{Existing, write_atomic};
use virl_robots::{Builtin, Robot};

use crate::Report;

/// `virl robots`.
#[derive(Args, Debug)]
pub struct RobotsArgs {
    /// A URDF file to validate and describe.
    #[arg(long)]
    urdf: Option<PathBuf>,
    /// Write each robot (the built-ins, or `--urdf`) as `DIR/<name>.urdf` in standard URDF
    /// geometry, which ROS's urdfdom and yourdfpy load (capsules as a cylinder and two spheres).
    #[arg(long, value_name = "DIR")]
    export_standard: Option<PathBuf>,
    /// Replace files `--export-standard` finds in place.
    #[arg(long, requires = "export_standard")]
    force: bool,
}

/// `virl fk`.
#[derive(Args, Debug)]
pub struct FkArgs {
    /// A built-in robot (sawyer, lbr_iisy, human_arm) or a URDF file.
    robot: String,
    /// Joint values in rad, comma separated, in the robot's joint order.
    #[arg(long, allow_hyphen_values = true)]
    joints: String,
}

fn describe(robot: &Robot) -> Value {
    let joints: Vec<Value> = robot
        .actuated_joints()
        .map(|j| {
            let l = j.limits.expect("limits");
            let finite = |v: f64| if v.is_finite() { json!(v) } else { Value::Null };
            json!({"name": j.name, "type": j.kind.as_str(), "lower": finite(l.lower), "upper": finite(l.upper),
                   "velocity": finite(l.velocity), "effort": finite(l.effort)})
        })
        .collect();
    json!({
        "name": robot.name(),
        "source": robot.source(),
        "dof": robot.dof(),
        "links": robot.links().len(),
        "base_link": robot.links()[robot.base_link()].name,
        "ee_link": robot.links()[robot.ee_link()].name,
        "joints": joints,
    })
}

fn describe_text(v: &Value) -> String {
    let mut s = format!(
        "{} ({} DoF, {} links, base {}, end effector {}) from {}\n",
        v["name"].as_str().unwrap_or(""),
        v["dof"],
        v["links"],
        v["base_link"].as_str().unwrap_or(""),
        v["ee_link"].as_str().unwrap_or(""),
        v["source"].as_str().unwrap_or("")
    );
    for j in v["joints"].as_array().into_iter().flatten() {
        s += &format!(
            "  {:<18} {:<10} [{}, {}] rad, {} rad/s, {} N·m\n",
            j["name"].as_str().unwrap_or(""),
            j["type"].as_str().unwrap_or(""),
            j["lower"],
            j["upper"],
            j["velocity"],
            j["effort"]
        );
    }
    s
}

/// The built-in robots, or the given URDF, described.
pub fn robots(args: RobotsArgs) -> Result<Report> {
    let robots: Vec<Robot> = match args.urdf {
        Some(path) => vec![Robot::from_file(&path)?],
        None => Builtin::ALL.iter().map(|&b| Robot::builtin(b)).collect(),
    };
    let mut described: Vec<Value> = robots.iter().map(describe).collect();
    if let Some(dir) = &args.export_standard {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("--export-standard {}: cannot create the folder", dir.display()))?;
        let existing = if args.force { Existing::Replace } else { Existing::Refuse };
        for (robot, v) in robots.iter().zip(&mut described) {
            let path = dir.join(format!("{}.urdf", robot.name()));
            let text = robot.to_standard_urdf()?;
            write_atomic(&path, text.as_bytes(), existing).context("--export-standard")?;
            v["standard_urdf"] = json!(path.display().to_string());
        }
    }
    Ok(Report::new(json!({"robots": described}), |v| {
        let mut s = v["robots"].as_array().into_iter().flatten().map(describe_text).collect::<Vec<_>>().join("\n");
        for r in v["robots"].as_array().into_iter().flatten() {
            if let Some(p) = r["standard_urdf"].as_str() {
                s += &format!("wrote {p} (standard URDF geometry)\n");
            }
        }
        s
    }))
}

fn load_robot(name: &str) -> Result<Robot> {
    if name.ends_with(".urdf") || name.contains('/') { Ok(Robot::from_file(name)?) } else { Ok(Robot::by_name(name)?) }
}

/// Forward kinematics of the end effector, in the robot's base frame.
pub fn fk(args: FkArgs) -> Result<Report> {
    let robot = load_robot(&args.robot)?;
    let q = crate::args::parse_numbers("--joints", &args.joints)?;
    let ee = robot.ee_in_base(&q)?;
    let within = robot.check_limits(&q);
    if let Err(e) = &within {
        crate::warn(&e.to_string());
    }
    let poses = robot.link_poses(&q)?;
    let base_from_ee = poses[robot.base_link()].inverse() * poses[robot.ee_link()];
    let r = base_from_ee.rotation.coords;
    let value = json!({
        "robot": robot.name(),
        "frame": robot.links()[robot.base_link()].name,
        "ee_link": robot.links()[robot.ee_link()].name,
        "joints": q,
        "ee": [ee.x, ee.y, ee.z],
        "rotation_xyzw": [r.x, r.y, r.z, r.w],
        "within_limits": within.is_ok(),
    });
    Ok(Report::new(value, |v| {
        format!(
            "{} {} in {}: ({:.4}, {:.4}, {:.4}) m",
            v["robot"].as_str().unwrap_or(""),
            v["ee_link"].as_str().unwrap_or(""),
            v["frame"].as_str().unwrap_or(""),
            ee.x,
            ee.y,
            ee.z
        )
    }))
}
