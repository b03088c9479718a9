//! The things a scene is made of: effector modes, regions, objects, fixtures, particles.

use nalgebra::{Isometry3, Vector3};
use rapier3d::prelude::{ColliderHandle, RigidBodyHandle};
use serde::Serialize;

/// Who moves the end effector.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum EffectorMode {
    /// The scene's cobot, as a multibody with joint motors.
    Arm,
    /// A free kinematic hand (no arm in the world): fast, for demonstrations and IRL training.
    Hand,
}

/// A named place in the scene.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Region {
    /// On the conveyor belt.
    Belt,
    /// In the bin.
    Bin,
    /// In the good zone at the belt's far corner.
    GoodZone,
    /// In the blue container.
    BlueContainer,
    /// In the black container.
    BlackContainer,
    /// On the table.
    Table,
    /// Held by the gripper.
    Held,
    /// Anywhere else (the floor, mid-air).
    Elsewhere,
}

impl Region {
    /// The region's name.
    pub fn name(self) -> &'static str {
        match self {
            Region::Belt => "belt",
            Region::Bin => "bin",
            Region::GoodZone => "good_zone",
            Region::BlueContainer => "blue_container",
            Region::BlackContainer => "black_container",
            Region::Table => "table",
            Region::Held => "held",
            Region::Elsewhere => "elsewhere",
        }
    }
}

/// Colour of a bottle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BottleColor {
    /// Pours into the black container.
    Red,
    /// Pours into the blue container.
    Blue,
}

impl BottleColor {
    /// The container its liquid belongs in: blue → the blue container, red → the black one.
    pub fn container(self) -> Region {
        match self {
            BottleColor::Blue => Region::BlueContainer,
            BottleColor::Red => Region::BlackContainer,
        }
    }

    /// The other container (pouring there is wrong).
    pub fn wrong_container(self) -> Region {
        match self {
            BottleColor::Blue => Region::BlackContainer,
            BottleColor::Red => Region::BlueContainer,
        }
    }
}

/// What an object is.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum ObjectKind {
    /// An onion; a blemished one has a blemish patch facing `blemish_dir` (body frame).
    Onion {
        /// Whether it has a blemish.
        blemished: bool,
        /// Unit outward normal of the blemish patch, body frame (horizontal: the onion's side).
        blemish_dir: [f64; 3],
    },
    /// A bottle holding liquid particles.
    Bottle {
        /// Its colour.
        color: BottleColor,
    },
}

/// A manipulable object.
#[derive(Clone, Debug, Serialize)]
pub struct Object {
    /// Name, e.g. `onion_0`.
    pub name: String,
    /// What it is.
    pub kind: ObjectKind,
    /// Half extents for drawing (x, y, z in the body frame), m.
    pub half_extents: [f64; 3],
    /// The Rapier body.
    #[serde(skip)]
    pub body: RigidBodyHandle,
    /// Its collider.
    #[serde(skip)]
    pub collider: ColliderHandle,
}

/// A shape of a static fixture, for drawing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FixtureShape {
    /// Box with half extents, m.
    Box([f64; 3]),
    /// Cylinder along z: radius and half height, m.
    Cylinder {
        /// Radius, m.
        radius: f64,
        /// Half height, m.
        half_height: f64,
    },
}

/// A static part of the scene (belt, table, bin wall, ...).
#[derive(Clone, Debug)]
pub struct Fixture {
    /// Name, e.g. `bin/wall_0`.
    pub name: String,
    /// Shape.
    pub shape: FixtureShape,
    /// World pose.
    pub pose: Isometry3<f64>,
    /// RGBA colour, 0..1.
    pub rgba: [f32; 4],
}

/// An axis-aligned box that defines a [`Region`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegionBox {
    /// The region.
    pub region: Region,
    /// Lower corner, world, m.
    pub min: Vector3<f64>,
    /// Upper corner, world, m.
    pub max: Vector3<f64>,
}

impl RegionBox {
    /// Whether a point lies inside (inclusive).
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }

    /// Centre of the box.
    pub fn center(&self) -> Vector3<f64> {
        (self.min + self.max) / 2.0
    }
}

/// A liquid particle and the bottle it started in.
#[derive(Clone, Copy, Debug)]
pub struct Particle {
    /// The Rapier body.
    pub body: RigidBodyHandle,
    /// Index of the bottle in [`Scene::objects`].
    pub bottle: usize,
}
