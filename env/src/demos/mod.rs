//! Demonstration files: the simulated human does the task, the camera sees it, and every step is
//! recorded with its ground truth.
//!
//! One JSON file per episode (`episode_0000.json`, …) and an `index.json`, written atomically
//! (temporary file, then rename). Format `virl-demo`, version 1. Per step: the true keypoints
//! (hip, shoulder, elbow, wrist, index, thumb; world, m), what the detector reported for each
//! (pixel, depth, confidence, or why it was missed), the deprojected keypoints (world, or null),
//! the objects' true positions and their detections, the state `s` and action `a` derived from
//! perception (end effector = the mean of the detected index and thumb keypoints; the object of
//! interest by the paper's rules on detections; missing values are null), the expert's own state
//! `s_star` and action `a_star` (ground truth), and the expert's phase. A hash of the steps
//! detects edits; loading checks the schema and names the file and the field that is wrong.
//!
//! Occlusion is real: keypoints are hidden by the scene (fixtures, objects) and by the
//! demonstrator's own body (torso, head, the other arm, the arm's other segments), but not by the
//! segments the keypoint's joint connects. Objects are hidden by the body too.

mod import;
mod record;

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use virl_scenes::SceneSpec;

pub use import::{ImportedFrame, ImportedObject, ImportedPoint, ImportedRecording, import_recording, import_to_dir};
pub use record::{StepView, record_episode, record_episode_with};

use crate::expert::{ExpertPhase, Subject};
use crate::human::KEYPOINTS;
use crate::label::{Label, LabelCode};
use crate::perception::{
    Detection, Intrinsics, Missed, NoiseModel, ObjectDetection, ObjectOfInterest, object_of_interest,
};

/// Episode length of a recorded demonstration, steps (90 s: long enough for the slowest subject
/// to deal with every object; episodes end as soon as the task is done).
pub const DEMO_HORIZON: usize = 900;

/// The format name written in every file.
pub const FORMAT: &str = "virl-demo";
/// The format version written in every file.
pub const VERSION: u32 = 1;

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
            Detection::Unsure { confidence } => {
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
    /// FNV-1a hash of the steps' JSON, hex.
    pub steps_hash: String,
}

impl Demonstration {
    /// The demonstration with its integrity hash recomputed (after its steps were built or
    /// changed); a file holding it validates.
    pub fn seal(mut self) -> Demonstration {
        self.steps_hash = steps_hash(&self.steps);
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
}

fn fnv(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

pub(crate) fn steps_hash(steps: &[StepRecord]) -> String {
    fnv(&serde_json::to_vec(steps).expect("steps serialise"))
}

pub(crate) fn arr(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Writes `value` as JSON to `path` atomically (a temporary file in the same folder, then rename).
pub fn write_json_atomic(path: &Path, value: &impl Serialize) -> Result<(), DemoError> {
    let io = |e: std::io::Error| DemoError::Io { file: path.display().to_string(), message: e.to_string() };
    let tmp = path.with_extension("json.tmp");
    let text = serde_json::to_vec(value)
        .map_err(|e| DemoError::Io { file: path.display().to_string(), message: e.to_string() })?;
    std::fs::write(&tmp, text).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

/// Reads a JSON file into `T`; a schema error names the file and the path of the field.
pub(crate) fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, DemoError> {
    let file = path.display().to_string();
    let text =
        std::fs::read_to_string(path).map_err(|e| DemoError::Io { file: file.clone(), message: e.to_string() })?;
    let de = &mut serde_json::Deserializer::from_str(&text);
    serde_path_to_error::deserialize(de).map_err(|e| DemoError::Schema {
        file,
        field: e.path().to_string(),
        message: e.inner().to_string(),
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
    if demo.version != VERSION {
        return Err(invalid("version", format!("{} is not a supported version ({VERSION})", demo.version)));
    }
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
    let h = steps_hash(&demo.steps);
    if h != demo.steps_hash {
        return Err(invalid(
            "steps_hash",
            format!("the steps hash to {h}, the file says {}: the file was edited or corrupted", demo.steps_hash),
        ));
    }
    Ok(demo)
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
    /// Episode files, relative to the folder.
    pub episodes: Vec<String>,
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
    /// Mean distance of deprojected detected keypoints from the truth, m.
    pub deprojection_error_m: f64,
    /// Share of steps where objects were detected, but none with confidence ≥ 0.5, so the
    /// object of interest is missing and its label unknown (the paper's rule), 0..1.
    pub low_confidence_fraction: f64,
    /// The files, in order.
    pub files: Vec<PathBuf>,
}

/// Summarises demonstrations.
pub fn summarize(demos: &[Demonstration], files: Vec<PathBuf>) -> DemoSummary {
    let (mut n, mut missed, mut err_sum, mut seen) = (0usize, 0usize, 0.0, 0usize);
    let mut unsure_steps = 0usize;
    for d in demos {
        for s in &d.steps {
            let unsure = s.objects.iter().any(|o| o.detection.missed == Some(Missed::LowConfidence));
            if s.s.object.is_none() && unsure {
                unsure_steps += 1;
            }
            for (k, p) in s.keypoints_3d.iter().enumerate() {
                n += 1;
                match (p, &s.keypoints_true) {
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
        deprojection_error_m: if seen == 0 { 0.0 } else { err_sum / seen as f64 },
        low_confidence_fraction: {
            let steps: usize = demos.iter().map(|d| d.steps.len()).sum();
            if steps == 0 { 0.0 } else { unsure_steps as f64 / steps as f64 }
        },
        files,
    }
}

/// Writes `episodes` demonstrations into `out` (created if needed) and an `index.json`.
pub fn write_demos(
    spec: &SceneSpec,
    subject: &Subject,
    seed: u64,
    episodes: usize,
    out: &Path,
    noise: &NoiseModel,
    mut progress: impl FnMut(usize),
) -> Result<DemoSummary, DemoError> {
    std::fs::create_dir_all(out)
        .map_err(|e| DemoError::Io { file: out.display().to_string(), message: e.to_string() })?;
    let mut demos = Vec::new();
    let mut files = Vec::new();
    for e in 0..episodes {
        let demo = record_episode(spec, subject, seed.wrapping_add(e as u64), noise, DEMO_HORIZON)?;
        let name = format!("episode_{e:04}.json");
        let path = out.join(&name);
        write_json_atomic(&path, &demo)?;
        files.push(path);
        demos.push(demo);
        progress(e + 1);
    }
    let index = DemoIndex {
        format: FORMAT.into(),
        version: VERSION,
        task: spec.kind.name().into(),
        episodes: (0..episodes).map(|e| format!("episode_{e:04}.json")).collect(),
    };
    write_json_atomic(&out.join("index.json"), &index)?;
    Ok(summarize(&demos, files))
}

/// Validates a demonstration folder: its index and every episode file.
pub fn validate_dir(dir: &Path) -> Result<DemoSummary, DemoError> {
    let index_path = dir.join("index.json");
    let file = index_path.display().to_string();
    let index: DemoIndex = read_json(&index_path)?;
    if index.format != FORMAT || index.version != VERSION {
        return Err(DemoError::Invalid {
            file,
            field: "format/version".into(),
            message: format!("{} v{}", index.format, index.version),
        });
    }
    let mut demos = Vec::new();
    let mut files = Vec::new();
    for name in &index.episodes {
        let path = dir.join(name);
        let demo = read_demo(&path)?;
        if demo.task != index.task {
            return Err(DemoError::Invalid {
                file: path.display().to_string(),
                field: "task".into(),
                message: format!("'{}' but the index says '{}'", demo.task, index.task),
            });
        }
        demos.push(demo);
        files.push(path);
    }
    Ok(summarize(&demos, files))
}

/// Perceived state and action from detections: the end effector is the mean of the index and
/// thumb keypoints; the object of interest follows the paper's rules.
pub(crate) fn perceived(kp3: &[Option<[f64; 3]>], dets: &[ObjectDetection], near_ee_radius: f64) -> PerceivedState {
    let ee = match (kp3[4], kp3[5]) {
        (Some(i), Some(t)) => Some([(i[0] + t[0]) / 2.0, (i[1] + t[1]) / 2.0, (i[2] + t[2]) / 2.0]),
        _ => None,
    };
    // Without a hand, no object is near it: the lowest-y rule decides.
    let hand = ee.map_or(Vector3::repeat(f64::INFINITY), Vector3::from);
    let (object, label) = match object_of_interest(dets, &hand, near_ee_radius) {
        ObjectOfInterest::Object { position, label, .. } => (Some(arr(&position)), label),
        ObjectOfInterest::Missing => (None, Label::Unknown),
    };
    let label = label.into();
    PerceivedState { ee, object, label }
}
