//! Arguments several commands share: the task, the effector mode, and scene settings.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use virl_env::fsio::Existing;
use virl_scenes::{EffectorMode, SceneKind, SceneSpec};

/// A task (and its scene).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Task {
    /// Onion sorting on a conveyor with the Sawyer.
    Onion,
    /// Bottle pouring with the LBR iisy.
    Pour,
}

impl From<Task> for SceneKind {
    fn from(t: Task) -> SceneKind {
        match t {
            Task::Onion => SceneKind::Onion,
            Task::Pour => SceneKind::Pour,
        }
    }
}

/// Who moves the end effector.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Mode {
    /// A free kinematic hand.
    Hand,
    /// The cobot through the DLS IK controller.
    Arm,
}

impl From<Mode> for EffectorMode {
    fn from(m: Mode) -> EffectorMode {
        match m {
            Mode::Hand => EffectorMode::Hand,
            Mode::Arm => EffectorMode::Arm,
        }
    }
}

/// Scene settings over the shipped defaults.
#[derive(Args, Debug, Clone, Default)]
pub struct SceneSettings {
    /// A TOML file of scene keys, applied over the defaults.
    #[arg(long)]
    pub spec: Option<PathBuf>,
    /// Override a scene key: --set conveyor.speed=0.08 (repeatable; applied after --spec).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}

impl SceneSettings {
    /// The validated spec of `kind`: defaults, then the file, then the overrides.
    pub fn build(&self, kind: SceneKind) -> Result<SceneSpec> {
        let mut spec = SceneSpec::defaults(kind);
        if let Some(path) = &self.spec {
            spec.apply_file(path)?;
        }
        for s in &self.sets {
            spec.apply_override(s)?;
        }
        Ok(spec)
    }
}

/// What to do with output that exists.
#[derive(Args, Debug, Clone, Default)]
pub struct OutputArgs {
    /// Replace existing output.
    #[arg(long, conflicts_with = "append")]
    pub force: bool,
    /// Add to an existing demonstration folder.
    #[arg(long)]
    pub append: bool,
}

impl OutputArgs {
    /// As the library takes it.
    pub fn existing(&self) -> Existing {
        match (self.force, self.append) {
            (true, _) => Existing::Replace,
            (_, true) => Existing::Append,
            _ => Existing::Refuse,
        }
    }
}

/// A progress bar on stderr (hidden when stderr is not a terminal).
pub use virl_agents::bench::progress_bar;

/// A JSON settings file; an unknown field or a bad value is an error naming the file and field.
///
/// The file's settings go over the defaults of the whole configuration, nested ones too: a
/// file giving one field of a nested group keeps the others at the defaults of the
/// configuration that holds it (a task's AIRL settings keep the task's PPO settings when the
/// file sets one of them), not at the group's own defaults.
pub fn read_config<T: serde::de::DeserializeOwned + serde::Serialize + Default>(path: &std::path::Path) -> Result<T> {
    let text = virl_env::fsio::read_text(path, 1 << 20)?;
    let de = &mut serde_json::Deserializer::from_str(&text);
    let given: serde_json::Value = serde_path_to_error::deserialize(de)
        .map_err(|e| anyhow::anyhow!("{}: not JSON: {}", path.display(), e.inner()))?;
    let mut merged = serde_json::to_value(T::default())?;
    over(&mut merged, given);
    serde_path_to_error::deserialize(merged)
        .map_err(|e| anyhow::anyhow!("{}: field `{}`: {}", path.display(), e.path(), e.inner()))
}

/// Puts `given` over `base`, object by object.
fn over(base: &mut serde_json::Value, given: serde_json::Value) {
    match (base, given) {
        (serde_json::Value::Object(b), serde_json::Value::Object(g)) => {
            for (k, v) in g {
                match b.get_mut(&k) {
                    Some(slot) if slot.is_object() && v.is_object() => over(slot, v),
                    _ => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (b, g) => *b = g,
    }
}

/// Parses `a,b,c` into finite numbers; an error names the option and the bad item.
pub fn parse_numbers(option: &str, text: &str) -> Result<Vec<f64>> {
    text.split(',')
        .enumerate()
        .map(|(i, t)| {
            let t = t.trim();
            let v: f64 = t.parse().with_context(|| format!("{option}: item {} ('{t}') is not a number", i + 1))?;
            if !v.is_finite() {
                bail!("{option}: item {} ('{t}') is not finite", i + 1);
            }
            Ok(v)
        })
        .collect()
}
