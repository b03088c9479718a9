//! Scene specifications: TOML files with defaults, validated keys and ranges, and
//! `key=value` overrides.
//!
//! The defaults of each scene are the shipped `scenes/specs/<scene>.toml`, whose comments give
//! every key's unit and range. A user file (`--spec`) or `--set key=value` overrides any subset;
//! an unknown key, a non-number or an out-of-range value is an error that names the key.

use std::collections::BTreeMap;
use std::fmt;

use nalgebra::Vector3;
use serde::Serialize;

/// Which scene.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SceneKind {
    /// Onion sorting on a conveyor with the Sawyer.
    Onion,
    /// Bottle pouring with the LBR iisy.
    Pour,
}

impl SceneKind {
    /// Both scenes.
    pub const ALL: [SceneKind; 2] = [SceneKind::Onion, SceneKind::Pour];

    /// The scene's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            SceneKind::Onion => "onion",
            SceneKind::Pour => "pour",
        }
    }

    /// Parses a scene name.
    pub fn from_name(name: &str) -> Result<SceneKind, SpecError> {
        match name {
            "onion" => Ok(SceneKind::Onion),
            "pour" => Ok(SceneKind::Pour),
            _ => Err(SpecError::UnknownScene(name.to_string())),
        }
    }

    /// The shipped default spec (TOML text).
    pub fn default_toml(self) -> &'static str {
        match self {
            SceneKind::Onion => include_str!("../specs/onion.toml"),
            SceneKind::Pour => include_str!("../specs/pour.toml"),
        }
    }

    /// Every key the scene accepts, with its range.
    pub fn params(self) -> impl Iterator<Item = &'static Param> {
        let own = match self {
            SceneKind::Onion => ONION_PARAMS,
            SceneKind::Pour => POUR_PARAMS,
        };
        COMMON.iter().chain(own)
    }
}

impl fmt::Display for SceneKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One accepted key: its inclusive range and whether it must be a whole number.
#[derive(Clone, Copy, Debug)]
pub struct Param {
    /// Dotted key, e.g. `conveyor.speed`.
    pub key: &'static str,
    /// Smallest accepted value.
    pub min: f64,
    /// Largest accepted value.
    pub max: f64,
    /// Whether the value must be an integer.
    pub integer: bool,
}

const fn p(key: &'static str, min: f64, max: f64) -> Param {
    Param { key, min, max, integer: false }
}

const fn int(key: &'static str, min: f64, max: f64) -> Param {
    Param { key, min, max, integer: true }
}

/// Keys every scene has.
const COMMON: &[Param] = &[
    p("physics.dt", 0.001, 1.0 / 30.0),
    int("physics.solver_iterations", 1.0, 32.0),
    p("grasp.radius", 0.01, 0.2),
    int("grasp.held_collides", 0.0, 1.0),
    p("arm.stiffness", 10.0, 1e6),
    p("arm.damping", 0.0, 1e4),
    p("arm.base_x", -2.0, 2.0),
    p("arm.base_y", -2.0, 2.0),
    p("arm.base_z", 0.0, 2.0),
    p("bin.center_x", -2.0, 2.0),
    p("bin.center_y", -2.0, 2.0),
    p("bin.floor_z", 0.0, 1.5),
    p("bin.half_x", 0.05, 0.5),
    p("bin.half_y", 0.05, 0.5),
    p("bin.wall_height", 0.05, 1.5),
    p("camera.eye_x", -5.0, 5.0),
    p("camera.eye_y", -5.0, 5.0),
    p("camera.eye_z", 0.0, 5.0),
    p("camera.target_x", -5.0, 5.0),
    p("camera.target_y", -5.0, 5.0),
    p("camera.target_z", 0.0, 5.0),
    p("station.x", -2.0, 2.0),
    p("station.y", -2.0, 2.0),
];

/// Any joint angle of a home configuration, rad (the robot's own limits are checked when the arm is built).
const HOME: (f64, f64) = (-2.0 * std::f64::consts::PI, 2.0 * std::f64::consts::PI);

const ONION_PARAMS: &[Param] = &[
    p("conveyor.speed", 0.0, 0.5),
    p("conveyor.height", 0.6, 1.2),
    p("conveyor.center_x", 0.3, 1.0),
    p("conveyor.center_y", -1.0, 1.0),
    p("conveyor.width", 0.1, 1.0),
    p("conveyor.length", 0.5, 4.0),
    int("objects.count", 1.0, 12.0),
    p("onions.blemished_fraction", 0.0, 1.0),
    p("onions.spacing", 0.09, 0.5),
    p("onions.radius", 0.02, 0.06),
    p("onions.height", 0.03, 0.12),
    p("onions.mass", 0.05, 0.5),
    p("onions.friction", 0.1, 2.0),
    p("onions.first_y", -1.0, 1.5),
    p("onions.jitter", 0.0, 0.1),
    p("tray.center_x", -2.0, 2.0),
    p("tray.center_y", -2.0, 2.0),
    p("tray.half_width", 0.05, 0.3),
    p("tray.below_belt", 0.0, 0.3),
    p("inspection.x", -2.0, 2.0),
    p("inspection.y", -2.0, 2.0),
    p("inspection.z", 0.3, 2.5),
    p("arm.home.right_j0", HOME.0, HOME.1),
    p("arm.home.right_j1", HOME.0, HOME.1),
    p("arm.home.right_j2", HOME.0, HOME.1),
    p("arm.home.right_j3", HOME.0, HOME.1),
    p("arm.home.right_j4", HOME.0, HOME.1),
    p("arm.home.right_j5", HOME.0, HOME.1),
    p("arm.home.right_j6", HOME.0, HOME.1),
];

const POUR_PARAMS: &[Param] = &[
    p("table.height", 0.5, 1.0),
    p("table.center_x", -1.0, 2.0),
    p("table.center_y", -1.0, 1.0),
    p("table.half_x", 0.1, 1.0),
    p("table.half_y", 0.1, 1.0),
    int("objects.count", 1.0, 4.0),
    p("bottles.red_fraction", 0.0, 1.0),
    int("bottles.particles", 0.0, 80.0),
    p("bottles.particle_radius", 0.004, 0.015),
    p("bottles.particle_mass", 0.0005, 0.05),
    p("bottles.radius", 0.02, 0.06),
    p("bottles.height", 0.1, 0.35),
    p("bottles.mass", 0.05, 1.0),
    p("bottles.friction", 0.1, 2.0),
    p("bottles.x", -1.0, 2.0),
    p("bottles.spacing", 0.08, 0.5),
    p("containers.blue_x", -1.0, 2.0),
    p("containers.blue_y", -1.0, 1.0),
    p("containers.black_x", -1.0, 2.0),
    p("containers.black_y", -1.0, 1.0),
    p("containers.half_width", 0.04, 0.3),
    p("containers.wall_height", 0.03, 0.3),
    p("arm.home.joint_1", HOME.0, HOME.1),
    p("arm.home.joint_2", HOME.0, HOME.1),
    p("arm.home.joint_3", HOME.0, HOME.1),
    p("arm.home.joint_4", HOME.0, HOME.1),
    p("arm.home.joint_5", HOME.0, HOME.1),
    p("arm.home.joint_6", HOME.0, HOME.1),
];

/// Errors in a scene spec. Each names the key (and the file, where there is one).
#[derive(Debug, thiserror::Error)]
pub enum SpecError {
    /// No such scene.
    #[error("unknown scene '{0}' (scenes: onion, pour)")]
    UnknownScene(String),
    /// The TOML text does not parse.
    #[error("{file}:{line}:{column}: not valid TOML: {message}")]
    Toml {
        /// Source of the text.
        file: String,
        /// Line of the error, 1-based.
        line: usize,
        /// Column of the error, 1-based.
        column: usize,
        /// Parser message.
        message: String,
    },
    /// The file could not be read.
    #[error("{file}: {message}")]
    Io {
        /// File path.
        file: String,
        /// OS message.
        message: String,
    },
    /// A key the scene does not have.
    #[error("{origin}: unknown key '{key}' for scene '{scene}' (known keys: {known})")]
    UnknownKey {
        /// Where the key came from (a file, or `--set`).
        origin: String,
        /// The key.
        key: String,
        /// The scene.
        scene: SceneKind,
        /// Every known key.
        known: String,
    },
    /// A value that is not a number.
    #[error("{origin}: key '{key}': '{value}' is not a number")]
    NotANumber {
        /// Where the key came from.
        origin: String,
        /// The key.
        key: String,
        /// The text given.
        value: String,
    },
    /// A value outside its range.
    #[error("{origin}: key '{key}' = {value:?} is out of range [{min}, {max}]")]
    OutOfRange {
        /// Where the key came from.
        origin: String,
        /// The key.
        key: String,
        /// The value.
        value: f64,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// A value that must be an integer.
    #[error("{origin}: key '{key}' = {value:?} must be a whole number")]
    NotInteger {
        /// Where the key came from.
        origin: String,
        /// The key.
        key: String,
        /// The value.
        value: f64,
    },
    /// A `--set` argument without `=`.
    #[error("--set '{0}': expected key=value")]
    BadOverride(String),
}

/// Largest scene spec file read, bytes.
pub const MAX_SPEC_BYTES: u64 = 1 << 20;

/// A validated scene specification: every key of the scene, in range.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SceneSpec {
    /// Which scene.
    pub kind: SceneKind,
    values: BTreeMap<String, f64>,
}

impl SceneSpec {
    /// The shipped defaults of a scene.
    pub fn defaults(kind: SceneKind) -> SceneSpec {
        let mut spec = SceneSpec { kind, values: BTreeMap::new() };
        spec.apply_toml(kind.default_toml(), &format!("scenes/specs/{}.toml (built-in)", kind.name()))
            .unwrap_or_else(|e| panic!("built-in spec is invalid (a bug, caught by the tests): {e}"));
        spec
    }

    /// Applies the keys of a TOML document on top of this spec.
    pub fn apply_toml(&mut self, text: &str, source: &str) -> Result<(), SpecError> {
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            let at = e.span().map_or(text.len(), |s| s.start).min(text.len());
            let before = &text[..text.floor_char_boundary(at)];
            let line = before.matches('\n').count() + 1;
            let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            SpecError::Toml { file: source.to_string(), line, column, message: e.message().trim().to_string() }
        })?;
        let mut flat = Vec::new();
        flatten("", &toml::Value::Table(table), &mut flat);
        for (key, value) in flat {
            let number = match value {
                toml::Value::Integer(i) => i as f64,
                toml::Value::Float(f) => f,
                other => {
                    return Err(SpecError::NotANumber { origin: source.to_string(), key, value: other.to_string() });
                }
            };
            self.set(&key, number, source)?;
        }
        Ok(())
    }

    /// Applies a TOML file on top of this spec.
    pub fn apply_file(&mut self, path: &std::path::Path) -> Result<(), SpecError> {
        let file = path.display().to_string();
        let text = virl_robots::files::read_text(path, MAX_SPEC_BYTES)
            .map_err(|e| SpecError::Io { file: file.clone(), message: e.message })?;
        self.apply_toml(&text, &file)
    }

    /// Applies a `key=value` override (as given to `--set`).
    pub fn apply_override(&mut self, assignment: &str) -> Result<(), SpecError> {
        let (key, value) = assignment.split_once('=').ok_or_else(|| SpecError::BadOverride(assignment.to_string()))?;
        let (key, value) = (key.trim(), value.trim());
        let source = "--set";
        self.param(key, source)?;
        let number: f64 = value.parse().map_err(|_| SpecError::NotANumber {
            origin: source.to_string(),
            key: key.to_string(),
            value: value.to_string(),
        })?;
        self.set(key, number, source)
    }

    fn param(&self, key: &str, source: &str) -> Result<&'static Param, SpecError> {
        self.kind.params().find(|p| p.key == key).ok_or_else(|| SpecError::UnknownKey {
            origin: source.to_string(),
            key: key.to_string(),
            scene: self.kind,
            known: self.kind.params().map(|p| p.key).collect::<Vec<_>>().join(", "),
        })
    }

    /// Sets one key, checking that it exists and is in range.
    pub fn set(&mut self, key: &str, value: f64, source: &str) -> Result<(), SpecError> {
        let param = self.param(key, source)?;
        if !value.is_finite() || value < param.min || value > param.max {
            return Err(SpecError::OutOfRange {
                origin: source.to_string(),
                key: key.to_string(),
                value,
                min: param.min,
                max: param.max,
            });
        }
        if param.integer && value.fract() != 0.0 {
            return Err(SpecError::NotInteger { origin: source.to_string(), key: key.to_string(), value });
        }
        self.values.insert(key.to_string(), value);
        Ok(())
    }

    /// A key's value. Every key of [`SceneKind::params`] is present: the defaults hold them all
    /// (a test checks the shipped files) and [`SceneSpec::set`] only accepts those keys.
    fn value(&self, key: &str) -> f64 {
        self.values.get(key).copied().unwrap_or_else(|| unreachable!("scene '{}' lacks key '{key}'", self.kind))
    }

    fn xyz(&self, prefix: &str) -> Vector3<f64> {
        Vector3::new(
            self.value(&format!("{prefix}_x")),
            self.value(&format!("{prefix}_y")),
            self.value(&format!("{prefix}_z")),
        )
    }

    /// Physics settings.
    pub fn physics(&self) -> PhysicsParams {
        PhysicsParams {
            dt: self.value("physics.dt"),
            solver_iterations: self.value("physics.solver_iterations") as usize,
        }
    }

    /// Radius of the grasp assist, m.
    pub fn grasp_radius(&self) -> f64 {
        self.value("grasp.radius")
    }

    /// Whether a held object stops at the fixtures and the other objects instead of passing
    /// through them (`grasp.held_collides` = 1).
    pub fn held_collides(&self) -> bool {
        self.value("grasp.held_collides") > 0.5
    }

    /// Number of objects (onions or bottles).
    pub fn object_count(&self) -> usize {
        self.value("objects.count") as usize
    }

    /// The cobot: motor gains, base position and home configuration.
    pub fn arm(&self) -> ArmParams {
        let home = self
            .kind
            .params()
            .filter(|p| p.key.starts_with("arm.home."))
            .map(|p| (p.key.trim_start_matches("arm.home.").to_string(), self.value(p.key)))
            .collect();
        ArmParams {
            stiffness: self.value("arm.stiffness"),
            damping: self.value("arm.damping"),
            base: self.xyz("arm.base"),
            home,
        }
    }

    /// The bin (both scenes).
    pub fn bin(&self) -> OpenBox {
        OpenBox {
            floor_center: Vector3::new(
                self.value("bin.center_x"),
                self.value("bin.center_y"),
                self.value("bin.floor_z"),
            ),
            inner_half: [self.value("bin.half_x"), self.value("bin.half_y")],
            wall_height: self.value("bin.wall_height"),
        }
    }

    /// The RGB-D camera: where it stands and the point it looks at, world, m.
    pub fn camera(&self) -> CameraParams {
        CameraParams { eye: self.xyz("camera.eye"), target: self.xyz("camera.target") }
    }

    /// Where the demonstrator stands: the floor point between the feet, world, m (facing +x).
    pub fn station(&self) -> Vector3<f64> {
        Vector3::new(self.value("station.x"), self.value("station.y"), 0.0)
    }

    /// The onion line's own settings (`None` for the pour scene).
    pub fn onion(&self) -> Option<OnionParams> {
        (self.kind == SceneKind::Onion).then(|| OnionParams {
            conveyor: ConveyorParams {
                speed: self.value("conveyor.speed"),
                height: self.value("conveyor.height"),
                center_x: self.value("conveyor.center_x"),
                center_y: self.value("conveyor.center_y"),
                width: self.value("conveyor.width"),
                length: self.value("conveyor.length"),
            },
            blemished_fraction: self.value("onions.blemished_fraction"),
            spacing: self.value("onions.spacing"),
            radius: self.value("onions.radius"),
            height: self.value("onions.height"),
            mass: self.value("onions.mass"),
            friction: self.value("onions.friction"),
            first_y: self.value("onions.first_y"),
            jitter: self.value("onions.jitter"),
            tray_center: [self.value("tray.center_x"), self.value("tray.center_y")],
            tray_half_width: self.value("tray.half_width"),
            tray_below_belt: self.value("tray.below_belt"),
            inspection: Vector3::new(
                self.value("inspection.x"),
                self.value("inspection.y"),
                self.value("inspection.z"),
            ),
        })
    }

    /// The pouring table's own settings (`None` for the onion scene).
    pub fn pour(&self) -> Option<PourParams> {
        (self.kind == SceneKind::Pour).then(|| PourParams {
            table_height: self.value("table.height"),
            table_center: [self.value("table.center_x"), self.value("table.center_y")],
            table_half: [self.value("table.half_x"), self.value("table.half_y")],
            red_fraction: self.value("bottles.red_fraction"),
            particles: self.value("bottles.particles") as usize,
            particle_radius: self.value("bottles.particle_radius"),
            particle_mass: self.value("bottles.particle_mass"),
            bottle_radius: self.value("bottles.radius"),
            bottle_height: self.value("bottles.height"),
            bottle_mass: self.value("bottles.mass"),
            bottle_friction: self.value("bottles.friction"),
            bottles_x: self.value("bottles.x"),
            bottle_spacing: self.value("bottles.spacing"),
            blue_container: [self.value("containers.blue_x"), self.value("containers.blue_y")],
            black_container: [self.value("containers.black_x"), self.value("containers.black_y")],
            container_half_width: self.value("containers.half_width"),
            container_wall_height: self.value("containers.wall_height"),
        })
    }

    /// The height of the work surface (belt or table top), m.
    pub fn work_height(&self) -> f64 {
        match self.kind {
            SceneKind::Onion => self.value("conveyor.height"),
            SceneKind::Pour => self.value("table.height"),
        }
    }

    /// Every key and value, sorted by key.
    pub fn values(&self) -> &BTreeMap<String, f64> {
        &self.values
    }
}

/// Physics settings of a scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhysicsParams {
    /// Physics timestep, s.
    pub dt: f64,
    /// Velocity solver iterations.
    pub solver_iterations: usize,
}

/// The cobot's settings in a scene.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmParams {
    /// Joint position-motor stiffness (acceleration-based), 1/s².
    pub stiffness: f64,
    /// Joint position-motor damping (acceleration-based), 1/s.
    pub damping: f64,
    /// The robot's root (base frame) position, world, m; it faces +x.
    pub base: Vector3<f64>,
    /// Home configuration: (joint name, angle in rad), in the robot's joint order.
    pub home: Vec<(String, f64)>,
}

impl ArmParams {
    /// The home joint angles, rad, in the robot's joint order.
    pub fn home_q(&self) -> Vec<f64> {
        self.home.iter().map(|(_, v)| *v).collect()
    }
}

/// An open-top box (bin, tray, container).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OpenBox {
    /// Centre of the inside floor's top surface, world, m.
    pub floor_center: Vector3<f64>,
    /// Inner half extents along x and y, m.
    pub inner_half: [f64; 2],
    /// Wall height above the floor, m.
    pub wall_height: f64,
}

/// The RGB-D camera's placement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraParams {
    /// Optical centre, world, m.
    pub eye: Vector3<f64>,
    /// The point on the optical axis it looks at, world, m.
    pub target: Vector3<f64>,
}

/// The conveyor belt.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConveyorParams {
    /// Belt speed along −y, m/s.
    pub speed: f64,
    /// Belt top surface above the floor, m.
    pub height: f64,
    /// Belt centre line, x, m.
    pub center_x: f64,
    /// Belt centre, y, m.
    pub center_y: f64,
    /// Belt width, m.
    pub width: f64,
    /// Belt length along y, m.
    pub length: f64,
}

/// The onion line's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OnionParams {
    /// The belt.
    pub conveyor: ConveyorParams,
    /// Share of blemished onions.
    pub blemished_fraction: f64,
    /// Distance between consecutive onions, m.
    pub spacing: f64,
    /// Onion half-width, m.
    pub radius: f64,
    /// Onion height, m.
    pub height: f64,
    /// Onion mass, kg.
    pub mass: f64,
    /// Friction coefficient.
    pub friction: f64,
    /// y of the most downstream onion at t = 0, m.
    pub first_y: f64,
    /// Uniform random offset across the belt, m.
    pub jitter: f64,
    /// The good tray's centre (x, y), world, m.
    pub tray_center: [f64; 2],
    /// The good tray's inner half width, m.
    pub tray_half_width: f64,
    /// How far the tray's floor is below the belt's top, m.
    pub tray_below_belt: f64,
    /// The inspection point in front of the worker's eyes, world, m.
    pub inspection: Vector3<f64>,
}

/// The pouring table's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PourParams {
    /// Table top above the floor, m.
    pub table_height: f64,
    /// Table centre (x, y), m.
    pub table_center: [f64; 2],
    /// Table half extents (x, y), m.
    pub table_half: [f64; 2],
    /// Share of red bottles.
    pub red_fraction: f64,
    /// Liquid particles per bottle.
    pub particles: usize,
    /// Particle radius, m.
    pub particle_radius: f64,
    /// Particle mass, kg.
    pub particle_mass: f64,
    /// Bottle outer radius, m.
    pub bottle_radius: f64,
    /// Bottle height, m.
    pub bottle_height: f64,
    /// Empty bottle mass, kg.
    pub bottle_mass: f64,
    /// Bottle friction coefficient.
    pub bottle_friction: f64,
    /// x of the row of bottles, m.
    pub bottles_x: f64,
    /// Distance between bottles along y, m.
    pub bottle_spacing: f64,
    /// Blue container centre (x, y), m.
    pub blue_container: [f64; 2],
    /// Black container centre (x, y), m.
    pub black_container: [f64; 2],
    /// Containers' inner half width, m.
    pub container_half_width: f64,
    /// Containers' wall height, m.
    pub container_wall_height: f64,
}

fn flatten(prefix: &str, value: &toml::Value, out: &mut Vec<(String, toml::Value)>) {
    match value {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                flatten(&key, v, out);
            }
        }
        other => out.push((prefix.to_string(), other.clone())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_specs_cover_every_key() {
        for kind in SceneKind::ALL {
            let spec = SceneSpec::defaults(kind);
            let keys: Vec<&str> = spec.values().keys().map(String::as_str).collect();
            let mut want: Vec<&str> = kind.params().map(|p| p.key).collect();
            want.sort();
            assert_eq!(keys, want, "scene {kind}");
        }
    }

    #[test]
    fn overrides_are_validated() {
        let mut s = SceneSpec::defaults(SceneKind::Onion);
        s.apply_override("conveyor.speed=0.08").unwrap();
        assert_eq!(s.onion().unwrap().conveyor.speed, 0.08);
        let e = s.apply_override("conveyor.sped=0.08").unwrap_err().to_string();
        assert!(e.contains("'conveyor.sped'") && e.contains("unknown key"), "{e}");
        let e = s.apply_override("conveyor.speed=9").unwrap_err().to_string();
        assert!(e.contains("'conveyor.speed'") && e.contains("out of range"), "{e}");
        let e = s.apply_override("objects.count=2.5").unwrap_err().to_string();
        assert!(e.contains("'objects.count'") && e.contains("whole number"), "{e}");
        let e = s.apply_override("objects.count=many").unwrap_err().to_string();
        assert!(e.contains("'objects.count'") && e.contains("not a number"), "{e}");
        let e = s.apply_override("objects.count=nan").unwrap_err().to_string();
        assert!(e.contains("'objects.count'"), "{e}");
        assert!(matches!(s.apply_override("noequals"), Err(SpecError::BadOverride(_))));
        // The pour scene has no conveyor.
        let mut pour = SceneSpec::defaults(SceneKind::Pour);
        let e = pour.apply_override("conveyor.speed=0.1").unwrap_err().to_string();
        assert!(e.contains("'conveyor.speed'"), "{e}");
        pour.apply_override("bottles.red_fraction=1").unwrap();
    }

    #[test]
    fn toml_files_are_validated() {
        let mut s = SceneSpec::defaults(SceneKind::Onion);
        let e = s.apply_toml("[onions]\nblemish_fraction = 0.2\n", "my.toml").unwrap_err().to_string();
        assert!(e.contains("my.toml") && e.contains("'onions.blemish_fraction'"), "{e}");
        let e = s.apply_toml("[onions\n", "my.toml").unwrap_err().to_string();
        assert!(e.contains("my.toml") && e.contains("TOML"), "{e}");
        let e = s.apply_toml("[onions]\nmass = \"heavy\"\n", "my.toml").unwrap_err().to_string();
        assert!(e.contains("'onions.mass'") && e.contains("not a number"), "{e}");
        s.apply_toml("[onions]\nmass = 0.2\n[objects]\ncount = 6\n", "my.toml").unwrap();
        assert_eq!(s.object_count(), 6);
    }
}
