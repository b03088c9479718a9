//! Demonstration files: the simulated human does the task, the camera sees it, and every step is
//! recorded with its ground truth.
//!
//! One JSON file per episode (`episode_0000.json`, …) and an `index.json`. Format `virl-demo`,
//! version 2 (version 1 files, whose hash covers only the steps, still read). A folder is built
//! in a staging folder beside its destination, validated whole, and moved into place at once: an
//! existing folder is replaced only with [`Existing::Replace`] (`--force`) or extended with
//! [`Existing::Append`] (`--append`), and an interrupted run leaves the old folder intact. Per step: the true keypoints
//! (hip, shoulder, elbow, wrist, index, thumb; world, m), what the detector reported for each
//! (pixel, depth, confidence, or why it was missed), the deprojected keypoints (world, or null),
//! the objects' true positions and their detections, the state `s` and action `a` derived from
//! perception (end effector = the mean of the detected index and thumb keypoints; the object of
//! interest by the paper's rules on detections; missing values are null), the expert's own state
//! `s_star` and action `a_star` (ground truth), and the expert's phase. A hash over every field
//! of the file detects edits, and the index lists each file with its step count and hash;
//! loading checks the schema and the values and names the file and the field that is wrong.
//!
//! Occlusion is real: keypoints are hidden by the scene (fixtures, objects) and by the
//! demonstrator's own body (torso, head, the other arm, the arm's other segments), but not by the
//! segments the keypoint's joint connects. Objects are hidden by the body too.

mod import;
mod record;
mod reproduce;

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use virl_scenes::SceneSpec;

pub use import::{ImportedFrame, ImportedObject, ImportedPoint, ImportedRecording, import_recording, import_to_dir};
pub use record::{Frame, Observer, StepView, record_episode, record_episode_with};
pub use reproduce::{Difference, Reproduction, Skipped, reproduce_dir};

use crate::expert::{ExpertPhase, Subject};
use crate::fsio::{Existing, StagedDir, read_text, write_atomic};
use crate::human::KEYPOINTS;
use crate::label::{Label, LabelCode};
use crate::perception::{
    Detection, Intrinsics, MIN_CONFIDENCE, Missed, NoiseModel, ObjectDetection, ObjectOfInterest, object_of_interest,
};

/// Episode length of a recorded demonstration, steps (90 s: long enough for the slowest subject
/// to deal with every object; episodes end as soon as the task is done).
pub const DEMO_HORIZON: usize = 900;

/// The format name written in every file.
pub const FORMAT: &str = "virl-demo";
/// The format version written in every file.
pub const VERSION: u32 = 3;
/// Versions that are read: 1 (hash over the steps only) and 2 (hash over the whole file).
pub const READABLE_VERSIONS: [u32; 3] = [1, 2, 3];
/// Largest demonstration or index file read, bytes (a 900-step episode is about 1.5 MB).
pub const MAX_FILE_BYTES: u64 = 256 << 20;
/// Most episodes in one folder.
pub const MAX_EPISODES: usize = 100_000;

/// A keypoint or object as the detector reported it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetectionRecord {
    /// Pixel column (px), row (px) and depth (m); null when missed.
    pub uvz: Option<[f64; 3]>,
    /// Detector confidence (0 when missed).
    pub confidence: f64,
    /// Why it was missed: `out_of_view`, `occluded`, `dropped`; null when seen.
    pub missed: Option<Missed>,
}

impl From<Detection> for DetectionRecord {
    fn from(d: Detection) -> Self {
        match d {
            Detection::Seen { pixel, confidence } => {
                DetectionRecord { uvz: Some([pixel.u, pixel.v, pixel.z]), confidence, missed: None }
            }
            Detection::Missed(m) => DetectionRecord { uvz: None, confidence: 0.0, missed: Some(m) },
            Detection::Unsure { confidence, .. } => {
                DetectionRecord { uvz: None, confidence, missed: Some(Missed::LowConfidence) }
            }
        }
    }
}

/// An object in one step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectRecord {
    /// Object name.
    pub name: String,
    /// True world position, m (null for imported recordings).
    pub true_position: Option<[f64; 3]>,
    /// The detection of its centre.
    pub detection: DetectionRecord,
    /// Deprojected world position, m (null when missed).
    pub position: Option<[f64; 3]>,
    /// Label the camera sees: 0 unknown, 1 blemished / red, 2 unblemished / blue.
    pub label: LabelCode,
}

/// One control step (100 ms).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepRecord {
    /// Simulated time, s.
    pub t: f64,
    /// The expert's phase (null for imported recordings).
    pub phase: Option<ExpertPhase>,
    /// True keypoints (hip, shoulder, elbow, wrist, index, thumb), world, m (null for imports).
    pub keypoints_true: Option<[[f64; 3]; 6]>,
    /// Detector output per keypoint.
    pub keypoints_detected: [DetectionRecord; 6],
    /// Deprojected keypoints, world, m (null when missed).
    pub keypoints_3d: [Option<[f64; 3]>; 6],
    /// Objects.
    pub objects: Vec<ObjectRecord>,
    /// State from perception: end effector xyz (null if missing), object of interest xyz (null if
    /// missing), label (0 unknown, 1, 2).
    pub s: PerceivedState,
    /// Action from perception: Δ end effector to the next step (null if either is missing).
    pub a: Option<[f64; 3]>,
    /// The expert's own state (the environment's 12-number observation; null for imports).
    pub s_star: Option<Vec<f64>>,
    /// The expert's own action, m (null for imports).
    pub a_star: Option<[f64; 3]>,
    /// Version 3, written by `virl infill apply`: which values the detector missed were filled
    /// in, and how (absent in recordings).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub filled: Option<FilledMarks>,
}

/// How a value the detector missed was filled in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FillMethod {
    /// The offline keypoint LSTM (frames before and after the gap).
    LstmOffline,
    /// A causal LSTM (the keypoint or the object network), its own output fed back in a burst.
    Lstm,
    /// Linear interpolation between the detections on both sides.
    Linear,
    /// The nearest detection held (gaps at an episode's start or end).
    Hold,
}

impl FillMethod {
    /// The name used in files and reports.
    pub fn name(self) -> &'static str {
        match self {
            FillMethod::LstmOffline => "lstm_offline",
            FillMethod::Lstm => "lstm",
            FillMethod::Linear => "linear",
            FillMethod::Hold => "hold",
        }
    }
}

/// The filled values of one step.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilledMarks {
    /// Per keypoint: how its `keypoints_3d` value was filled (null: detected, or still missing).
    pub keypoints: [Option<FillMethod>; 6],
    /// How `s.object` was filled (null: perceived, or still missing).
    pub object: Option<FillMethod>,
}

/// Which model filled a folder's gaps (version 3 index, `virl infill apply`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilledBy {
    /// The model folder, as given.
    pub model: String,
    /// FNV-1a hash of the model's weight files, hex.
    pub model_hash: String,
    /// The folder the demonstrations were read from, as given.
    pub source: String,
    /// Method per kind of value (`hip`, `shoulder`, `elbow`, `wrist`, `index`, `thumb`,
    /// `object`): what fills an interior gap; gaps at an episode's ends are held.
    pub methods: std::collections::BTreeMap<String, FillMethod>,
}

/// The paper's state as perception gives it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerceivedState {
    /// End effector (hand) position, m.
    pub ee: Option<[f64; 3]>,
    /// Object-of-interest position, m.
    pub object: Option<[f64; 3]>,
    /// Object-of-interest label (0 unknown, 1 blemished / red, 2 unblemished / blue).
    pub label: LabelCode,
    /// Whether the hand is seen closed on an object (the grip aperture; see [`Tracker`]); null
    /// in files written before it was perceived.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub held: Option<bool>,
}

/// One episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Demonstration {
    /// Always `virl-demo`.
    pub format: String,
    /// Format version.
    pub version: u32,
    /// `onion` or `pour`.
    pub task: String,
    /// `simulated` or `imported`.
    pub source: String,
    /// The demonstrator.
    pub subject: String,
    /// Body height, m (null when unknown).
    pub subject_height_m: Option<f64>,
    /// Seed of the episode stream, and the episode's own scene seed.
    pub seed: u64,
    /// The episode's scene seed.
    pub episode_seed: u64,
    /// Scene keys and values.
    pub spec: std::collections::BTreeMap<String, f64>,
    /// Camera intrinsics.
    pub intrinsics: Intrinsics,
    /// `world_from_camera`: translation (m) and rotation quaternion (x, y, z, w).
    pub camera_translation: [f64; 3],
    /// Rotation quaternion (x, y, z, w).
    pub camera_rotation_xyzw: [f64; 4],
    /// Detector noise.
    pub noise: NoiseModel,
    /// Keypoint names, in order.
    pub keypoint_names: Vec<String>,
    /// Whether the expert succeeded (null when unknown).
    pub success: Option<bool>,
    /// The steps.
    pub steps: Vec<StepRecord>,
    /// FNV-1a hash, hex: version 2, of the whole file's JSON with this field empty; version 1
    /// (where the field is `steps_hash`), of the steps' JSON.
    #[serde(alias = "steps_hash")]
    pub hash: String,
}

impl Demonstration {
    /// The hash a file of this demonstration must carry, for its version.
    pub fn expected_hash(&self) -> String {
        if self.version == 1 {
            return steps_hash(&self.steps);
        }
        let mut bare = self.clone();
        bare.hash.clear();
        fnv(&serde_json::to_vec(&bare).expect("a demonstration serialises"))
    }

    /// The demonstration as the current version, with its hash computed (after it was built or
    /// changed); a file holding it validates.
    pub fn seal(mut self) -> Demonstration {
        self.version = VERSION;
        self.hash = self.expected_hash();
        self
    }
}

/// Errors reading or writing demonstrations.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// File system error.
    #[error("{file}: {message}")]
    Io {
        /// The file.
        file: String,
        /// What happened.
        message: String,
    },
    /// The JSON does not fit the schema.
    #[error("{file}: field `{field}`: {message}")]
    Schema {
        /// The file.
        file: String,
        /// Path of the offending field, e.g. `steps[3].a_star`.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A value that parses but is wrong.
    #[error("{file}: field `{field}`: {message}")]
    Invalid {
        /// The file.
        file: String,
        /// The field.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// An environment error while generating.
    #[error(transparent)]
    Env(#[from] crate::EnvError),
    /// The output exists and may not be replaced.
    #[error("{folder}: {message}")]
    Exists {
        /// The output folder.
        folder: String,
        /// What is there, and how to replace or extend it.
        message: String,
    },
    /// A stop was requested (SIGINT or SIGTERM); nothing was written.
    #[error("interrupted: {0} was left as it was")]
    Interrupted(String),
}

impl From<crate::fsio::FsError> for DemoError {
    fn from(e: crate::fsio::FsError) -> DemoError {
        DemoError::Io { file: e.path, message: e.message }
    }
}

/// FNV-1a hash of bytes.
pub fn fnv_u64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// FNV-1a hash of bytes, 16 hex digits (the files' and indexes' hashes).
pub fn fnv(bytes: &[u8]) -> String {
    format!("{:016x}", fnv_u64(bytes))
}

pub(crate) fn steps_hash(steps: &[StepRecord]) -> String {
    fnv(&serde_json::to_vec(steps).expect("steps serialise"))
}

pub(crate) fn arr(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Writes `value` as JSON to `path` atomically (a temporary sibling, then rename), replacing an
/// existing file only with [`Existing::Replace`].
pub fn write_json_atomic(path: &Path, value: &impl Serialize, existing: Existing) -> Result<(), DemoError> {
    let text = serde_json::to_vec(value)
        .map_err(|e| DemoError::Io { file: path.display().to_string(), message: e.to_string() })?;
    Ok(write_atomic(path, &text, existing)?)
}

/// Reads a JSON file into `T`: a regular file of at most [`MAX_FILE_BYTES`]; a schema error
/// names the file, the path of the field, and the line and column.
pub(crate) fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, DemoError> {
    let file = path.display().to_string();
    let text = read_text(path, MAX_FILE_BYTES)?;
    let de = &mut serde_json::Deserializer::from_str(&text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let field = e.path().to_string();
        let inner = e.into_inner();
        DemoError::Schema { file, field, message: inner.to_string() }
    })
}

/// Reads and validates one demonstration file.
pub fn read_demo(path: &Path) -> Result<Demonstration, DemoError> {
    let file = path.display().to_string();
    let demo: Demonstration = read_json(path)?;
    let invalid =
        |field: &str, message: String| DemoError::Invalid { file: file.clone(), field: field.into(), message };
    if demo.format != FORMAT {
        return Err(invalid("format", format!("'{}' is not '{FORMAT}'", demo.format)));
    }
    if !READABLE_VERSIONS.contains(&demo.version) {
        return Err(invalid("version", format!("{} is not a readable version {READABLE_VERSIONS:?}", demo.version)));
    }
    let kind = virl_scenes::SceneKind::from_name(&demo.task).map_err(|e| invalid("task", e.to_string()))?;
    check_values(&demo, kind).map_err(|(field, message)| invalid(&field, message))?;
    if demo.keypoint_names != KEYPOINTS {
        return Err(invalid("keypoint_names", format!("{:?} are not {KEYPOINTS:?}", demo.keypoint_names)));
    }
    for (k, s) in demo.steps.iter().enumerate() {
        if let Some(star) = &s.s_star
            && star.len() != 12
        {
            return Err(invalid(&format!("steps[{k}].s_star"), format!("{} values, expected 12", star.len())));
        }
        let finite = s
            .s_star
            .iter()
            .flatten()
            .chain(s.a_star.iter().flatten())
            .chain(s.keypoints_true.iter().flatten().flatten())
            .chain(s.keypoints_3d.iter().flatten().flatten())
            .all(|v| v.is_finite());
        if !finite {
            return Err(invalid(&format!("steps[{k}]"), "a non-finite number".into()));
        }
    }
    let h = demo.expected_hash();
    if h != demo.hash {
        let field = if demo.version == 1 { "steps_hash" } else { "hash" };
        return Err(invalid(
            field,
            format!("the file hashes to {h}, it says {}: the file was edited or corrupted", demo.hash),
        ));
    }
    Ok(demo)
}

/// Checks the values that parse but may still be wrong: finite numbers, increasing times,
/// positive intrinsics, a unit quaternion, the detector settings, labels of the task. Returns the
/// field path and the problem.
fn check_values(demo: &Demonstration, kind: virl_scenes::SceneKind) -> Result<(), (String, String)> {
    let k = &demo.intrinsics;
    if !(k.width > 0 && k.height > 0 && k.fx > 0.0 && k.fy > 0.0 && k.fx.is_finite() && k.fy.is_finite())
        || !(k.cx.is_finite() && k.cy.is_finite())
    {
        return Err(("intrinsics".into(), format!("{k:?}: sizes and focal lengths must be positive and finite")));
    }
    if demo.camera_translation.iter().any(|v| !v.is_finite()) {
        return Err(("camera_translation".into(), format!("{:?} is not finite", demo.camera_translation)));
    }
    let q = demo.camera_rotation_xyzw;
    let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if !(norm - 1.0).abs().lt(&1e-6) {
        return Err(("camera_rotation_xyzw".into(), format!("{q:?} is not a unit quaternion (norm {norm})")));
    }
    demo.noise.validate().map_err(|e| ("noise".to_string(), e))?;
    if let Some(h) = demo.subject_height_m
        && !(h.is_finite() && (0.5..=2.5).contains(&h))
    {
        return Err(("subject_height_m".into(), format!("{h} m is not a human height")));
    }
    if let Some((key, v)) = demo.spec.iter().find(|(_, v)| !v.is_finite()) {
        return Err((format!("spec.{key}"), format!("{v} is not finite")));
    }
    if demo.steps.is_empty() {
        return Err(("steps".into(), "no steps".into()));
    }
    let mut last_t = f64::NEG_INFINITY;
    for (i, s) in demo.steps.iter().enumerate() {
        let at = |what: &str| format!("steps[{i}].{what}");
        if !(s.t.is_finite() && s.t > last_t) {
            return Err((at("t"), format!("{} does not follow {last_t}: times must be finite and increase", s.t)));
        }
        last_t = s.t;
        if let Some(star) = &s.s_star
            && star.len() != 12
        {
            return Err((at("s_star"), format!("{} values, expected 12", star.len())));
        }
        let finite = s
            .s_star
            .iter()
            .flatten()
            .chain(s.a_star.iter().flatten())
            .chain(s.a.iter().flatten())
            .chain(s.keypoints_true.iter().flatten().flatten())
            .chain(s.keypoints_3d.iter().flatten().flatten())
            .chain(s.s.ee.iter().flatten())
            .chain(s.s.object.iter().flatten())
            .all(|v| v.is_finite());
        if !finite {
            return Err((at(""), "a non-finite number".into()));
        }
        for (j, d) in s.keypoints_detected.iter().enumerate() {
            check_detection(d).map_err(|m| (at(&format!("keypoints_detected[{j}]")), m))?;
            let mark = s.filled.as_ref().and_then(|f| f.keypoints[j]);
            match (d.uvz.is_some(), s.keypoints_3d[j].is_some(), mark) {
                (true, _, Some(_)) => {
                    return Err((at(&format!("filled.keypoints[{j}]")), "marks a detected keypoint as filled".into()));
                }
                (false, true, None) => {
                    return Err((
                        at(&format!("keypoints_3d[{j}]")),
                        "a position where the detector missed, not marked as filled".into(),
                    ));
                }
                (false, false, Some(_)) => {
                    return Err((at(&format!("filled.keypoints[{j}]")), "marks a missing value as filled".into()));
                }
                _ => {}
            }
        }
        if s.filled.is_some() && demo.version < 3 {
            return Err((at("filled"), format!("filled values need version 3, the file is version {}", demo.version)));
        }
        if s.filled.as_ref().is_some_and(|f| f.object.is_some()) && s.s.object.is_none() {
            return Err((at("filled.object"), "marks a missing object as filled".into()));
        }
        for (j, o) in s.objects.iter().enumerate() {
            check_detection(&o.detection).map_err(|m| (at(&format!("objects[{j}].detection")), m))?;
            if o.true_position.iter().chain(o.position.iter()).flatten().any(|v| !v.is_finite()) {
                return Err((at(&format!("objects[{j}]")), "a non-finite position".into()));
            }
            if !Label::from_code(kind, o.label).fits(kind) {
                return Err((at(&format!("objects[{j}].label")), "not a label of the task".into()));
            }
        }
    }
    Ok(())
}

/// A detection record is either seen (pixel, confidence ≥ 0.5, no reason) or missed (no pixel,
/// a reason, confidence 0, or below 0.5 for a low-confidence miss).
fn check_detection(d: &DetectionRecord) -> Result<(), String> {
    let ok = match (&d.uvz, d.missed) {
        (Some(uvz), None) => uvz.iter().all(|v| v.is_finite()) && uvz[2] > 0.0 && (0.5..=1.0).contains(&d.confidence),
        (None, Some(Missed::LowConfidence)) => (0.0..0.5).contains(&d.confidence),
        (None, Some(_)) => d.confidence == 0.0,
        _ => false,
    };
    if ok {
        Ok(())
    } else {
        Err(format!(
            "{d:?}: not a consistent detection (pixel and depth > 0 with confidence ≥ 0.5, or a reason it was missed)"
        ))
    }
}

/// The index of a demonstration folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemoIndex {
    /// Always `virl-demo`.
    pub format: String,
    /// Format version.
    pub version: u32,
    /// Task.
    pub task: String,
    /// Episode files, in order.
    pub episodes: Vec<IndexEntry>,
    /// Version 3: the model that filled the gaps (absent in recordings).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub filled_by: Option<FilledBy>,
}

/// One episode of an index: version 2 lists the file with its step count and hash; version 1
/// only the file name.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum IndexEntry {
    /// Version 2.
    Listed {
        /// File name, in the folder.
        file: String,
        /// Its number of steps.
        steps: usize,
        /// Its hash.
        hash: String,
    },
    /// Version 1: the file name.
    Name(String),
}

impl IndexEntry {
    /// The file name.
    pub fn file(&self) -> &str {
        match self {
            IndexEntry::Listed { file, .. } | IndexEntry::Name(file) => file,
        }
    }

    fn of(file: String, demo: &Demonstration) -> IndexEntry {
        IndexEntry::Listed { file, steps: demo.steps.len(), hash: demo.hash.clone() }
    }
}

/// Summary statistics of a set of demonstrations.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DemoSummary {
    /// Episodes.
    pub episodes: usize,
    /// Steps in all.
    pub steps: usize,
    /// Share of episodes the expert completed, 0..1.
    pub expert_success_rate: f64,
    /// Share of keypoints the detector missed, 0..1.
    pub keypoint_miss_rate: f64,
    /// Share of keypoints filled in after the detector missed them (version 3), 0..1.
    pub keypoint_filled_rate: f64,
    /// Mean distance of deprojected detected keypoints from the truth, m (filled ones excluded).
    pub deprojection_error_m: f64,
    /// Share of steps where objects were detected, but none with confidence ≥ 0.5, so the
    /// object of interest is missing and its label unknown (the paper's rule), 0..1.
    pub low_confidence_fraction: f64,
    /// The files, in order.
    pub files: Vec<PathBuf>,
}

/// Summarises demonstrations.
pub fn summarize(demos: &[Demonstration], files: Vec<PathBuf>) -> DemoSummary {
    let (mut n, mut missed, mut err_sum, mut seen, mut filled) = (0usize, 0usize, 0.0, 0usize, 0usize);
    let mut unsure_steps = 0usize;
    for d in demos {
        for s in &d.steps {
            let unsure = s.objects.iter().any(|o| o.detection.missed == Some(Missed::LowConfidence));
            if s.s.object.is_none() && unsure {
                unsure_steps += 1;
            }
            for (k, p) in s.keypoints_3d.iter().enumerate() {
                n += 1;
                let was_filled = s.filled.as_ref().is_some_and(|f| f.keypoints[k].is_some());
                if was_filled {
                    filled += 1;
                }
                match (p, &s.keypoints_true) {
                    _ if was_filled => missed += 1,
                    (Some(p), Some(t)) => {
                        err_sum += (Vector3::from(*p) - Vector3::from(t[k])).norm();
                        seen += 1;
                    }
                    (Some(_), None) => {}
                    (None, _) => missed += 1,
                }
            }
        }
    }
    DemoSummary {
        episodes: demos.len(),
        steps: demos.iter().map(|d| d.steps.len()).sum(),
        expert_success_rate: {
            let known: Vec<bool> = demos.iter().filter_map(|d| d.success).collect();
            if known.is_empty() { 0.0 } else { known.iter().filter(|s| **s).count() as f64 / known.len() as f64 }
        },
        keypoint_miss_rate: if n == 0 { 0.0 } else { missed as f64 / n as f64 },
        keypoint_filled_rate: if n == 0 { 0.0 } else { filled as f64 / n as f64 },
        deprojection_error_m: if seen == 0 { 0.0 } else { err_sum / seen as f64 },
        low_confidence_fraction: {
            let steps: usize = demos.iter().map(|d| d.steps.len()).sum();
            if steps == 0 { 0.0 } else { unsure_steps as f64 / steps as f64 }
        },
        files,
    }
}

/// Writes `episodes` demonstrations (seeds `seed`, `seed + 1`, …) into the folder `out`, with an
/// `index.json`. The folder is built beside `out`, validated whole, then moved into place; an
/// existing `out` is refused, replaced or extended as `existing` says (appending needs a valid
/// folder of the same task, and refuses a seed the folder already has for the subject). A stop
/// request ([`crate::fsio::interrupted`]) ends the run with [`DemoError::Interrupted`], leaving
/// `out` as it was. `after_episode` is called with each episode's file (in the staging folder)
/// and its demonstration, to write files beside it (e.g. recordings). Returns the summary of the
/// whole folder.
#[allow(clippy::too_many_arguments)]
pub fn write_demos(
    spec: &SceneSpec,
    subject: &Subject,
    seed: u64,
    episodes: usize,
    out: &Path,
    noise: &NoiseModel,
    existing: Existing,
    mut progress: impl FnMut(usize),
    mut after_episode: impl FnMut(&Path, &Demonstration) -> Result<(), String>,
) -> Result<DemoSummary, DemoError> {
    if episodes == 0 || episodes > MAX_EPISODES {
        return Err(DemoError::Invalid {
            file: out.display().to_string(),
            field: "episodes".into(),
            message: format!("{episodes}: must be in 1..={MAX_EPISODES}"),
        });
    }
    let mut folder = Folder::open(out, spec.kind.name(), existing)?;
    for e in 0..episodes {
        let s = seed.wrapping_add(e as u64);
        if let Some(file) = folder.has_seed(subject.name, s) {
            return Err(DemoError::Exists {
                folder: out.display().to_string(),
                message: format!(
                    "{file} already holds seed {s} of {}: appending it again would duplicate it",
                    subject.name
                ),
            });
        }
    }
    // Episodes are recorded a few at a time, one per core, each whole on its own thread (an
    // episode depends only on its seed), and added to the folder in seed order: the folder is
    // the same whatever the number of cores.
    let batch = std::thread::available_parallelism().map_or(1, |n| n.get()).clamp(1, 8);
    let mut e = 0;
    while e < episodes {
        if crate::fsio::interrupted() {
            return Err(DemoError::Interrupted(out.display().to_string()));
        }
        let n = batch.min(episodes - e);
        let recorded: Vec<Result<Demonstration, DemoError>> = std::thread::scope(|scope| {
            let handles: Vec<_> = (e..e + n)
                .map(|k| {
                    let s = seed.wrapping_add(k as u64);
                    (s, scope.spawn(move || record_episode(spec, subject, s, noise, DEMO_HORIZON)))
                })
                .collect();
            handles
                .into_iter()
                .map(|(s, h)| {
                    h.join().unwrap_or_else(|_| {
                        Err(DemoError::Invalid {
                            file: out.display().to_string(),
                            field: format!("seed {s}"),
                            message: "recording the episode failed (the simulation panicked)".into(),
                        })
                    })
                })
                .collect()
        });
        for demo in recorded {
            let path = folder.add(demo?)?;
            after_episode(&path, folder.last())
                .map_err(|message| DemoError::Io { file: path.display().to_string(), message })?;
            e += 1;
            progress(e);
        }
    }
    folder.commit()
}

/// A demonstration folder being written: staged beside its destination, validated whole and
/// moved into place by [`Folder::commit`] (dropped uncommitted, it leaves the destination as it
/// was).
pub struct Folder {
    dest: PathBuf,
    task: String,
    staged: StagedDir,
    entries: Vec<IndexEntry>,
    /// (subject, seed, file) of every episode, for duplicate checks.
    seeds: Vec<(String, u64, String)>,
    last: Option<Demonstration>,
    filled_by: Option<FilledBy>,
}

impl Folder {
    /// Stages a folder for `dest`: empty, or (appending) holding `dest`'s files.
    pub fn open(dest: &Path, task: &str, existing: Existing) -> Result<Folder, DemoError> {
        let folder = dest.display().to_string();
        let present = match std::fs::symlink_metadata(dest) {
            Ok(m) if !m.is_dir() => {
                return Err(DemoError::Exists { folder, message: "exists and is not a folder".into() });
            }
            Ok(_) => std::fs::read_dir(dest)
                .map_err(|e| DemoError::Io { file: folder.clone(), message: e.to_string() })?
                .count(),
            Err(_) => 0,
        };
        let mut entries = Vec::new();
        let mut seeds = Vec::new();
        match existing {
            Existing::Refuse if present > 0 => {
                let what = match validate_dir(dest) {
                    Ok(s) => format!("holds a demonstration folder of {} episodes", s.episodes),
                    Err(_) => format!("holds {present} files"),
                };
                return Err(DemoError::Exists {
                    folder,
                    message: format!("{what}; pass --force to replace it or --append to add episodes to it"),
                });
            }
            Existing::Append if present > 0 => {
                let index: DemoIndex = read_json(&dest.join("index.json"))?;
                validate_dir(dest)?;
                if index.task != task {
                    return Err(DemoError::Exists {
                        folder,
                        message: format!("holds '{}' demonstrations; cannot append '{task}' ones", index.task),
                    });
                }
                for e in &index.episodes {
                    let demo = read_demo(&dest.join(e.file()))?;
                    seeds.push((demo.subject.clone(), demo.seed, e.file().to_string()));
                    entries.push(IndexEntry::of(e.file().to_string(), &demo));
                }
            }
            _ => {}
        }
        let staged = StagedDir::new(dest)?;
        if !entries.is_empty() {
            staged.seed_from_dest()?;
        }
        Ok(Folder {
            dest: dest.to_path_buf(),
            task: task.to_string(),
            staged,
            entries,
            seeds,
            last: None,
            filled_by: None,
        })
    }

    fn has_seed(&self, subject: &str, seed: u64) -> Option<&str> {
        self.seeds.iter().find(|(s, k, _)| s == subject && *k == seed).map(|(_, _, f)| f.as_str())
    }

    /// Adds an episode as the next `episode_NNNN.json` (sealed); returns its staged path.
    pub fn add(&mut self, demo: Demonstration) -> Result<PathBuf, DemoError> {
        let demo = demo.seal();
        let mut n = self.entries.len();
        let name = loop {
            let name = format!("episode_{n:04}.json");
            if !self.staged.path().join(&name).exists() {
                break name;
            }
            n += 1;
        };
        let path = self.staged.path().join(&name);
        write_json_atomic(&path, &demo, Existing::Refuse)?;
        self.seeds.push((demo.subject.clone(), demo.seed, name.clone()));
        self.entries.push(IndexEntry::of(name, &demo));
        self.last = Some(demo);
        Ok(path)
    }

    /// Names the model that filled the folder's gaps, in its index.
    pub fn set_filled_by(&mut self, filled_by: FilledBy) {
        self.filled_by = Some(filled_by);
    }

    fn last(&self) -> &Demonstration {
        self.last.as_ref().expect("called after add")
    }

    /// Writes the index, validates the staged folder whole, and moves it into place.
    pub fn commit(self) -> Result<DemoSummary, DemoError> {
        let index = DemoIndex {
            format: FORMAT.into(),
            version: VERSION,
            task: self.task.clone(),
            episodes: self.entries,
            filled_by: self.filled_by,
        };
        // Appending staged the old index too: the new one replaces it.
        write_json_atomic(&self.staged.path().join("index.json"), &index, Existing::Replace)?;
        // Never move into place what `--validate` would reject.
        let mut summary = validate_dir(self.staged.path())?;
        if crate::fsio::interrupted() {
            return Err(DemoError::Interrupted(self.dest.display().to_string()));
        }
        self.staged.commit()?;
        summary.files = index.episodes.iter().map(|e| self.dest.join(e.file())).collect();
        Ok(summary)
    }
}

/// The perceived hand (the mean of the index and thumb tips) is not the grasp point a robot's
/// end effector stands for: this calibration is where held objects are relative to the hand
/// (the per-axis median of object − hand over the steps perception saw the grip closed with
/// both in view), from perception alone. `None` with fewer than 20 such steps.
pub fn grasp_offset_of(demos: &[Demonstration]) -> Option<[f64; 3]> {
    grasp_offset_over(demos, None)
}

/// Steps of each grasp that [`grasp_offset_at_grasp_of`] calibrates on: the first two steps
/// perception sees the grip closed.
pub const GRASP_CALIBRATION_STEPS: usize = 2;

/// The calibration of [`grasp_offset_of`] taken where the hand closes on the object: over the
/// first [`GRASP_CALIBRATION_STEPS`] steps of each run of steps seen closed. For learners that
/// take the held object itself for the end effector while it is held (`held_object`), the
/// calibrated hand stands for the end effector only until the grasp, and there it must meet
/// the object: calibrated over every held step instead, the hand turning about the grasp point
/// while it carries and tilts moves the median, and the end effector jumps (on the pouring
/// pipeline's training folder by 2.0 cm in x and 1.4 cm in z on average) where the grip closes.
pub fn grasp_offset_at_grasp_of(demos: &[Demonstration]) -> Option<[f64; 3]> {
    grasp_offset_over(demos, Some(GRASP_CALIBRATION_STEPS))
}

/// The per-axis median of object − hand over the steps seen closed with both in view, or over
/// the first `first` steps of each run of such steps. `None` with fewer than 20 steps.
fn grasp_offset_over(demos: &[Demonstration], first: Option<usize>) -> Option<[f64; 3]> {
    let mut d: [Vec<f64>; 3] = Default::default();
    for demo in demos {
        let mut run = 0;
        for s in &demo.steps {
            run = if s.s.held == Some(true) { run + 1 } else { 0 };
            if first.is_some_and(|k| run > k) {
                continue;
            }
            if let (Some(true), Some(e), Some(o)) = (s.s.held, s.s.ee, s.s.object) {
                for j in 0..3 {
                    d[j].push(o[j] - e[j]);
                }
            }
        }
    }
    if d[0].len() < 20 {
        return None;
    }
    Some(d.map(|mut v| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    }))
}

/// Validates a demonstration folder: its index (readable version, no duplicate or unsafe file
/// names, step counts and hashes that agree with the files) and every episode file.
pub fn validate_dir(dir: &Path) -> Result<DemoSummary, DemoError> {
    let index_path = dir.join("index.json");
    let file = index_path.display().to_string();
    // A folder that is not there is the usual first mistake: say how to make one.
    if std::fs::symlink_metadata(dir).is_err() {
        return Err(DemoError::Io {
            file,
            message: format!(
                "no such demonstration folder; record one with `virl demos --task onion|pour --episodes N --seed S --out {}`",
                dir.display()
            ),
        });
    }
    let index: DemoIndex = read_json(&index_path)?;
    let invalid = |field: String, message: String| DemoError::Invalid { file: file.clone(), field, message };
    if index.format != FORMAT || !READABLE_VERSIONS.contains(&index.version) {
        return Err(invalid(
            "format".into(),
            format!(
                "'{}' version {} is not '{FORMAT}' of a version in {READABLE_VERSIONS:?}",
                index.format, index.version
            ),
        ));
    }
    if index.episodes.len() > MAX_EPISODES {
        return Err(invalid("episodes".into(), format!("{} episodes, more than {MAX_EPISODES}", index.episodes.len())));
    }
    let mut seen = std::collections::HashSet::new();
    let mut demos = Vec::new();
    let mut files = Vec::new();
    for (i, entry) in index.episodes.iter().enumerate() {
        let name = entry.file();
        let field = format!("episodes[{i}]");
        let plain = !name.is_empty()
            && Path::new(name).file_name().is_some_and(|f| f == std::ffi::OsStr::new(name))
            && name != ".."
            && name.ends_with(".json")
            && name != "index.json";
        if !plain {
            return Err(invalid(field, format!("'{name}' is not a .json file name inside the folder")));
        }
        if !seen.insert(name.to_string()) {
            return Err(invalid(field, format!("'{name}' is listed twice")));
        }
        if index.version >= 2 && matches!(entry, IndexEntry::Name(_)) {
            return Err(invalid(field, "version 2 lists each file with its steps and hash".into()));
        }
        let path = dir.join(name);
        let demo = read_demo(&path)?;
        if demo.task != index.task {
            return Err(DemoError::Invalid {
                file: path.display().to_string(),
                field: "task".into(),
                message: format!("'{}' but the index says '{}'", demo.task, index.task),
            });
        }
        if let IndexEntry::Listed { steps, hash, .. } = entry
            && (*steps != demo.steps.len() || *hash != demo.hash)
        {
            return Err(invalid(
                field,
                format!(
                    "lists {steps} steps and hash {hash}, but {name} has {} steps and hash {}",
                    demo.steps.len(),
                    demo.hash
                ),
            ));
        }
        demos.push(demo);
        files.push(path);
    }
    Ok(summarize(&demos, files))
}

/// The grip closes when the index-to-thumb distance falls below this, m (open hands measure
/// about 6 % of body height, 9.8–10.7 cm; closed ones half that).
pub const GRIP_CLOSE_BELOW: f64 = 0.07;
/// A closed grip opens when the distance rises above this, m (hysteresis against the
/// keypoints' noise).
pub const GRIP_OPEN_ABOVE: f64 = 0.08;
/// A held object's track continues with detections down to this confidence (below the 0.5 that
/// a new object of interest needs, as trackers continue tracks with weak detections).
pub const TRACK_MIN_CONFIDENCE: f64 = 0.1;

/// Perception's memory from frame to frame: whether the grip is closed, where each object was
/// last detected (down to [`TRACK_MIN_CONFIDENCE`]) with its label, and the object the hand
/// holds with its label (picked when the grip closes: the object last seen nearest the hand, as
/// the approaching hand often hides the one it reaches for).
#[derive(Clone, Debug, Default)]
pub(crate) struct Tracker {
    closed: bool,
    seen: Vec<Option<(Vector3<f64>, Label, bool)>>,
    held: Option<(usize, Label)>,
}

/// Perceived state and action from detections: the end effector is the mean of the index and
/// thumb keypoints; the object of interest follows the paper's rules, except while the grip is
/// seen closed: then it is the held object, at its detection when there is one (down to
/// [`TRACK_MIN_CONFIDENCE`]), else missing (for the in-fill), with the label last seen.
pub(crate) fn perceived(
    kp3: &[Option<[f64; 3]>],
    dets: &[ObjectDetection],
    weak: &[ObjectDetection],
    near_ee_radius: f64,
    tracker: &mut Tracker,
) -> PerceivedState {
    let ee = match (kp3[4], kp3[5]) {
        (Some(i), Some(t)) => Some([(i[0] + t[0]) / 2.0, (i[1] + t[1]) / 2.0, (i[2] + t[2]) / 2.0]),
        _ => None,
    };
    let closed = match (kp3[4], kp3[5]) {
        (Some(i), Some(t)) => {
            let d = (Vector3::from(i) - Vector3::from(t)).norm();
            d < if tracker.closed { GRIP_OPEN_ABOVE } else { GRIP_CLOSE_BELOW }
        }
        _ => tracker.closed,
    };
    for d in dets.iter().chain(weak).filter(|d| d.confidence >= TRACK_MIN_CONFIDENCE) {
        if tracker.seen.len() <= d.object {
            tracker.seen.resize(d.object + 1, None);
        }
        let label = match tracker.seen[d.object] {
            Some((_, l, _)) if d.label == Label::Unknown => l,
            _ => d.label,
        };
        tracker.seen[d.object] = Some((d.position, label, d.dealt_with));
    }
    if closed && !tracker.closed {
        tracker.held = ee.and_then(|e| {
            let hand = Vector3::from(e);
            tracker
                .seen
                .iter()
                .enumerate()
                .filter_map(|(i, s)| s.filter(|(_, _, dealt)| !dealt).map(|(p, l, _)| (i, l, (p - hand).norm())))
                .filter(|(_, _, d)| *d <= near_ee_radius)
                .min_by(|a, b| a.2.total_cmp(&b.2))
                .map(|(i, l, _)| (i, l))
        });
    } else if !closed {
        tracker.held = None;
    }
    tracker.closed = closed;
    let (object, label) = if let Some((i, seen)) = tracker.held {
        let det = dets
            .iter()
            .filter(|d| d.confidence >= MIN_CONFIDENCE)
            .chain(weak.iter().filter(|d| d.confidence >= TRACK_MIN_CONFIDENCE))
            .find(|d| d.object == i && d.position.iter().all(|v| v.is_finite()));
        let label = match det {
            Some(d) if d.label != Label::Unknown => d.label,
            _ => seen,
        };
        tracker.held = Some((i, label));
        (det.map(|d| arr(&d.position)), label)
    } else {
        // Without a hand, no object is near it: the lowest-y rule decides.
        let hand = ee.map_or(Vector3::repeat(f64::INFINITY), Vector3::from);
        match object_of_interest(dets, &hand, near_ee_radius) {
            ObjectOfInterest::Object { position, label, .. } => (Some(arr(&position)), label),
            ObjectOfInterest::Missing => (None, Label::Unknown),
        }
    };
    PerceivedState { ee, object, label: label.into(), held: Some(closed) }
}
