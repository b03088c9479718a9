//! The shipped robot models.

use crate::{Error, Result};

/// The shipped robot models.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Builtin {
    /// Rethink Robotics Sawyer, 7 DoF, on its pedestal.
    Sawyer,
    /// KUKA LBR iisy 3 R760, 6 DoF, on a 0.80 m mount.
    LbrIisy,
    /// Human right arm on a torso, 7 DoF, H = 1.75 m, M = 75 kg.
    HumanArm,
}

impl Builtin {
    /// Every built-in robot.
    pub const ALL: [Builtin; 3] = [Builtin::Sawyer, Builtin::LbrIisy, Builtin::HumanArm];

    /// The robot's name, as used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Builtin::Sawyer => "sawyer",
            Builtin::LbrIisy => "lbr_iisy",
            Builtin::HumanArm => "human_arm",
        }
    }

    /// Looks up a built-in robot by name.
    pub fn from_name(name: &str) -> Result<Builtin> {
        Self::ALL.into_iter().find(|b| b.name() == name).ok_or_else(|| Error::UnknownRobot {
            name: name.to_string(),
            known: Self::ALL.map(|b| b.name()).join(", "),
        })
    }

    /// The URDF text shipped in `robots/urdf/`.
    pub fn urdf_text(self) -> &'static str {
        match self {
            Builtin::Sawyer => include_str!("../urdf/sawyer.urdf"),
            Builtin::LbrIisy => include_str!("../urdf/lbr_iisy.urdf"),
            Builtin::HumanArm => include_str!("../urdf/human_arm.urdf"),
        }
    }

    /// The frame FK is reported in (`base` for Sawyer, `base_link` for the iisy, `human_base`
    /// (the floor point between the feet) for the human).
    pub fn base_link(self) -> &'static str {
        match self {
            Builtin::Sawyer => "base",
            Builtin::LbrIisy => "base_link",
            Builtin::HumanArm => "human_base",
        }
    }

    /// The end-effector link: Sawyer `right_hand`, iisy `flange`, human `grasp_site`.
    pub fn ee_link(self) -> &'static str {
        match self {
            Builtin::Sawyer => "right_hand",
            Builtin::LbrIisy => "flange",
            Builtin::HumanArm => "grasp_site",
        }
    }

    /// The tool centre point used for grasping (between the gripper fingers; the human's grasp site).
    pub fn tcp_link(self) -> &'static str {
        match self {
            Builtin::Sawyer => "right_tcp",
            Builtin::LbrIisy => "tcp",
            Builtin::HumanArm => "grasp_site",
        }
    }
}
