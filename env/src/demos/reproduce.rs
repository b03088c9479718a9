//! Reproducing a demonstration folder: every simulated episode recorded again from what its file
//! says (task, scene keys, subject, seed, detector noise) and compared with the file, bit for bit.
//!
//! A folder made on another machine, by another build, or shared with a paper, either reproduces
//! here exactly or the first field that differs is named (file, step, field, both values). The
//! folder is validated first ([`validate_dir`]), so a difference is the simulation's, not an edit
//! or a damaged file. Episodes that cannot be recorded again are listed with the reason and not
//! counted: imported recordings (real video), folders filled by the in-fill (their gaps are the
//! model's, not the camera's: reproduce the folder they were filled from) and files of an older
//! format version.

use std::path::Path;

use serde::Serialize;
use serde_json::Value;
use virl_scenes::{SceneKind, SceneSpec};

use super::{
    DEMO_HORIZON, DemoError, DemoIndex, Demonstration, VERSION, read_demo, read_json, record_episode, validate_dir,
};
use crate::expert::subjects;

/// What [`reproduce_dir`] found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Reproduction {
    /// The folder.
    pub folder: String,
    /// Episodes in the folder.
    pub episodes: usize,
    /// Episodes recorded again exactly as their files hold them.
    pub reproduced: usize,
    /// Episodes recorded again differently, each with the first difference.
    pub differences: Vec<Difference>,
    /// Episodes that cannot be recorded again, with the reason.
    pub skipped: Vec<Skipped>,
}

impl Reproduction {
    /// Whether every episode that can be recorded again was reproduced exactly.
    pub fn exact(&self) -> bool {
        self.differences.is_empty()
    }
}

/// The first difference between an episode's file and its new recording.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Difference {
    /// The episode's file.
    pub file: String,
    /// The step (null: a field of the episode, not of a step).
    pub step: Option<usize>,
    /// The field, as a path into the file's JSON (`steps[12].s.ee[0]`).
    pub field: String,
    /// The file's value.
    pub recorded: Value,
    /// The new recording's value.
    pub now: Value,
}

/// An episode that cannot be recorded again.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Skipped {
    /// The episode's file.
    pub file: String,
    /// Why.
    pub reason: String,
}

/// Records every simulated episode of the folder `dir` again and compares it with its file.
/// `progress(done, total)` is told of each episode. Episodes are recorded one per core at a time,
/// in the folder's order.
pub fn reproduce_dir(dir: &Path, mut progress: impl FnMut(usize, usize)) -> Result<Reproduction, DemoError> {
    let summary = validate_dir(dir)?;
    let index: DemoIndex = read_json(&dir.join("index.json"))?;
    let files = summary.files;
    let mut out = Reproduction {
        folder: dir.display().to_string(),
        episodes: files.len(),
        reproduced: 0,
        differences: Vec::new(),
        skipped: Vec::new(),
    };
    if let Some(filled) = &index.filled_by {
        for f in &files {
            out.skipped.push(Skipped {
                file: f.display().to_string(),
                reason: format!(
                    "the folder's gaps were filled by the in-fill model {}: reproduce the folder it was filled from, {}",
                    filled.model, filled.source
                ),
            });
        }
        progress(files.len(), files.len());
        return Ok(out);
    }
    let batch = std::thread::available_parallelism().map_or(1, |n| n.get()).clamp(1, 8);
    for (done, chunk) in files.chunks(batch).enumerate() {
        let results: Vec<Result<Outcome, DemoError>> = std::thread::scope(|scope| {
            let handles: Vec<_> = chunk.iter().map(|f| scope.spawn(move || reproduce_file(f))).collect();
            handles
                .into_iter()
                .zip(chunk)
                .map(|(h, f)| {
                    h.join().unwrap_or_else(|_| {
                        Err(DemoError::Invalid {
                            file: f.display().to_string(),
                            field: "steps".into(),
                            message: "recording the episode again failed (the simulation panicked)".into(),
                        })
                    })
                })
                .collect()
        });
        for r in results {
            match r? {
                Outcome::Same => out.reproduced += 1,
                Outcome::Differs(d) => out.differences.push(d),
                Outcome::Skipped(s) => out.skipped.push(s),
            }
        }
        progress((done * batch + chunk.len()).min(files.len()), files.len());
    }
    Ok(out)
}

enum Outcome {
    Same,
    Differs(Difference),
    Skipped(Skipped),
}

fn reproduce_file(path: &Path) -> Result<Outcome, DemoError> {
    let file = path.display().to_string();
    let demo = read_demo(path)?;
    let skip = |reason: String| Ok(Outcome::Skipped(Skipped { file: file.clone(), reason }));
    if demo.source != "simulated" {
        return skip(format!("a {} recording, not a simulated one", demo.source));
    }
    if demo.version != VERSION {
        return skip(format!(
            "format version {}: this build records version {VERSION}, so the files cannot match byte for byte",
            demo.version
        ));
    }
    let Some(subject) = subjects().into_iter().find(|s| s.name == demo.subject) else {
        return skip(format!("subject '{}' is not one of this build's demonstrators", demo.subject));
    };
    let invalid =
        |field: &str, message: String| DemoError::Invalid { file: file.clone(), field: field.into(), message };
    let kind = SceneKind::from_name(&demo.task).map_err(|e| invalid("task", e.to_string()))?;
    let mut spec = SceneSpec::defaults(kind);
    for (k, v) in &demo.spec {
        spec.set(k, *v, &file).map_err(|e| invalid("spec", e.to_string()))?;
    }
    let again = record_episode(&spec, &subject, demo.seed, &demo.noise, DEMO_HORIZON)?;
    if again.hash == demo.hash {
        return Ok(Outcome::Same);
    }
    Ok(Outcome::Differs(first_difference(&file, &demo, &again)))
}

/// The first field, in the file's order, in which `a` and `b` differ.
fn first_difference(file: &str, a: &Demonstration, b: &Demonstration) -> Difference {
    let (va, vb) = (
        serde_json::to_value(a).expect("a demonstration serialises"),
        serde_json::to_value(b).expect("a demonstration serialises"),
    );
    // The hash differs whenever anything else does: look at everything but it.
    let strip = |mut v: Value| {
        if let Some(o) = v.as_object_mut() {
            o.remove("hash");
        }
        v
    };
    let (va, vb) = (strip(va), strip(vb));
    let (field, recorded, now) = diff(&va, &vb, String::new())
        .unwrap_or_else(|| ("hash".into(), Value::String(a.hash.clone()), Value::String(b.hash.clone())));
    let step = field.strip_prefix("steps[").and_then(|r| r.split(']').next()).and_then(|n| n.parse().ok());
    Difference { file: file.to_string(), step, field, recorded, now }
}

/// The path and both values of the first place where `a` and `b` differ (`None`: equal).
fn diff(a: &Value, b: &Value, at: String) -> Option<(String, Value, Value)> {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for (k, va) in x {
                let path = if at.is_empty() { k.clone() } else { format!("{at}.{k}") };
                match y.get(k) {
                    Some(vb) => {
                        if let Some(d) = diff(va, vb, path) {
                            return Some(d);
                        }
                    }
                    None => return Some((path, va.clone(), Value::Null)),
                }
            }
            y.iter()
                .find(|(k, _)| !x.contains_key(*k))
                .map(|(k, v)| (if at.is_empty() { k.clone() } else { format!("{at}.{k}") }, Value::Null, v.clone()))
        }
        (Value::Array(x), Value::Array(y)) => {
            for (i, (va, vb)) in x.iter().zip(y).enumerate() {
                if let Some(d) = diff(va, vb, format!("{at}[{i}]")) {
                    return Some(d);
                }
            }
            (x.len() != y.len()).then(|| (format!("{at}.len()"), Value::from(x.len()), Value::from(y.len())))
        }
        _ => (a != b).then(|| (at, a.clone(), b.clone())),
    }
}
