//! Scene specifications: TOML files with defaults, validated keys and ranges, and
//! `key=value` overrides.
//!
//! The defaults of each scene are the shipped `scenes/specs/<scene>.toml`, whose comments give
//! every key's unit and range. A user file (`--spec`) or `--set key=value` overrides any subset;
//! an unknown key, a non-number or an out-of-range value is an error that names the key.

use std::collections::BTreeMap;
use std::fmt;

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
    p("arm.stiffness", 10.0, 1e6),
    p("arm.damping", 0.0, 1e4),
];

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
];

const POUR_PARAMS: &[Param] = &[
    p("table.height", 0.5, 1.0),
    int("objects.count", 1.0, 4.0),
    p("bottles.red_fraction", 0.0, 1.0),
    int("bottles.particles", 0.0, 80.0),
    p("bottles.particle_radius", 0.004, 0.015),
    p("bottles.particle_mass", 0.0005, 0.05),
    p("bottles.radius", 0.02, 0.06),
    p("bottles.height", 0.1, 0.35),
    p("bottles.mass", 0.05, 1.0),
    p("bottles.friction", 0.1, 2.0),
];

/// Errors in a scene spec. Each names the key (and the file, where there is one).
#[derive(Debug, thiserror::Error)]
pub enum SpecError {
    /// No such scene.
    #[error("unknown scene '{0}' (scenes: onion, pour)")]
    UnknownScene(String),
    /// The TOML text does not parse.
    #[error("{file}: not valid TOML: {message}")]
    Toml {
        /// Source of the text.
        file: String,
        /// Parser message.
        message: String,
    },
    /// The file could not be read.
    #[error("{file}: cannot read: {message}")]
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
    #[error("{origin}: key '{key}' = {value} is out of range [{min}, {max}]")]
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
    #[error("{origin}: key '{key}' = {value} must be a whole number")]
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
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| SpecError::Toml {
            file: source.to_string(),
            message: e.message().to_string(),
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
        let text =
            std::fs::read_to_string(path).map_err(|e| SpecError::Io { file: file.clone(), message: e.to_string() })?;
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

    /// The value of a key. Panics on a key the scene does not have (a programming error).
    pub fn get(&self, key: &str) -> f64 {
        *self.values.get(key).unwrap_or_else(|| panic!("scene '{}' has no key '{key}'", self.kind))
    }

    /// An integer key.
    pub fn get_usize(&self, key: &str) -> usize {
        self.get(key) as usize
    }

    /// Every key and value, sorted by key.
    pub fn values(&self) -> &BTreeMap<String, f64> {
        &self.values
    }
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
        assert_eq!(s.get("conveyor.speed"), 0.08);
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
        assert_eq!(s.get_usize("objects.count"), 6);
    }
}
