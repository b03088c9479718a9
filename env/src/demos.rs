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

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use rand::SeedableRng;
use rand::rngs::StdRng;
use serde::{Deserialize, Serialize};
use virl_scenes::{EffectorMode, SceneKind, SceneSpec};

use crate::expert::{ExpertPhase, HumanExpert, Subject};
use crate::human::{HumanBody, KEYPOINTS};
use crate::perception::{Camera, Detection, Intrinsics, Missed, NoiseModel, ObjectDetection, ObjectOfInterest, object_of_interest};
use crate::{Env, TaskConfig, TaskEnv};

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
            Detection::Seen { pixel, confidence } => DetectionRecord { uvz: Some([pixel.u, pixel.v, pixel.z]), confidence, missed: None },
            Detection::Missed(m) => DetectionRecord { uvz: None, confidence: 0.0, missed: Some(m) },
        }
    }
}

/// An object in one step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectRecord {
    /// Object name.
    pub name: String,
    /// True world position, m.
    pub true_position: [f64; 3],
    /// The detection of its centre.
    pub detection: DetectionRecord,
    /// Deprojected world position, m (null when missed).
    pub position: Option<[f64; 3]>,
    /// Label the camera sees: 0 unknown, 1 blemished / red, 2 unblemished / blue.
    pub label: u8,
}

/// One control step (100 ms).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepRecord {
    /// Simulated time, s.
    pub t: f64,
    /// The expert's phase.
    pub phase: ExpertPhase,
    /// True keypoints (hip, shoulder, elbow, wrist, index, thumb), world, m.
    pub keypoints_true: [[f64; 3]; 6],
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
    /// The expert's own state (the environment's 12-number observation).
    pub s_star: Vec<f64>,
    /// The expert's own action, m.
    pub a_star: [f64; 3],
}

/// The paper's state as perception gives it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerceivedState {
    /// End effector (hand) position, m.
    pub ee: Option<[f64; 3]>,
    /// Object-of-interest position, m.
    pub object: Option<[f64; 3]>,
    /// Object-of-interest label.
    pub label: u8,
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
    /// The demonstrator.
    pub subject: String,
    /// Body height, m.
    pub subject_height_m: f64,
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
    /// Whether the expert succeeded.
    pub success: bool,
    /// The steps.
    pub steps: Vec<StepRecord>,
    /// FNV-1a hash of the steps' JSON, hex.
    pub steps_hash: String,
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

fn steps_hash(steps: &[StepRecord]) -> String {
    fnv(&serde_json::to_vec(steps).expect("steps serialise"))
}

fn arr(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Generates one demonstration: the expert does the task in hand mode while the camera watches.
pub fn record_episode(spec: &SceneSpec, subject: &Subject, seed: u64, noise: &NoiseModel, horizon: usize) -> Result<Demonstration, DemoError> {
    let kind = spec.kind;
    let config = TaskConfig { horizon, early_termination: true, ..TaskConfig::default() };
    let mut env = TaskEnv::new(spec.clone(), EffectorMode::Hand, config)?;
    let (mut obs, info) = env.reset(Some(seed))?;
    let mut expert = HumanExpert::new(subject.clone());
    let mut body = HumanBody::new(subject, kind).map_err(crate::EnvError::from)?;
    let scene = env.scene().expect("reset");
    let camera = Camera { intrinsics: Intrinsics::l515(), pose: scene.camera_pose() };
    let mut rng = StdRng::seed_from_u64(seed ^ 0x9e37_79b9_7f4a_7c15);
    let mut steps: Vec<StepRecord> = Vec::new();
    let mut success = false;
    for _ in 0..horizon {
        let scene = env.scene().expect("reset");
        let tcp = scene.tcp_pose().translation.vector;
        body.reach(&tcp);
        let kp = body.keypoints();
        let occluders = body.occluders();
        let detections: Vec<Detection> = kp
            .0
            .iter()
            .enumerate()
            .map(|(k, p)| camera.detect_with(Some(scene), &occluders, &body.own_links(k), &Vector3::from(*p), None, noise, &mut rng))
            .collect();
        let kp3: Vec<Option<[f64; 3]>> = detections
            .iter()
            .map(|d| match d {
                Detection::Seen { pixel, .. } => Some(arr(&camera.deproject(pixel))),
                Detection::Missed(_) => None,
            })
            .collect();
        let ee = match (kp3[4], kp3[5]) {
            (Some(i), Some(t)) => Some([(i[0] + t[0]) / 2.0, (i[1] + t[1]) / 2.0, (i[2] + t[2]) / 2.0]),
            _ => None,
        };
        let mut objects = Vec::new();
        let mut dets = Vec::new();
        for i in 0..scene.objects().len() {
            let p = scene.object_pose(i).translation.vector;
            let d = camera.detect_with(Some(scene), &occluders, &[], &p, Some(i), noise, &mut rng);
            let label = env.visible_label(i) as u8;
            let position = match &d {
                Detection::Seen { pixel, .. } => Some(arr(&camera.deproject(pixel))),
                Detection::Missed(_) => None,
            };
            if let (Detection::Seen { confidence, .. }, Some(pos)) = (&d, position) {
                let dealt = matches!(scene.region_of(i), virl_scenes::Region::Bin | virl_scenes::Region::GoodZone);
                dets.push(ObjectDetection { object: i, position: Vector3::from(pos), confidence: *confidence, label: label as usize, dealt_with: dealt });
            }
            objects.push(ObjectRecord { name: scene.objects()[i].name.clone(), true_position: arr(&p), detection: d.into(), position, label });
        }
        let ee_for_rules = ee.map(Vector3::from).unwrap_or(tcp);
        let (object, label) = match object_of_interest(&dets, &ee_for_rules) {
            ObjectOfInterest::Object { position, label, .. } => (Some(arr(&position)), label as u8),
            ObjectOfInterest::Missing => (None, 0),
        };
        let (a_star, phase) = expert.act(&env);
        let s_star = obs.clone();
        let step = env.step(&a_star)?;
        obs = step.obs.clone();
        steps.push(StepRecord {
            t: env.scene().expect("reset").time(),
            phase,
            keypoints_true: kp.0,
            keypoints_detected: detections.into_iter().map(DetectionRecord::from).collect::<Vec<_>>().try_into().expect("six keypoints"),
            keypoints_3d: kp3.try_into().expect("six keypoints"),
            objects,
            s: PerceivedState { ee, object, label },
            a: None,
            s_star,
            a_star,
        });
        if step.terminated || step.truncated {
            success = step.info.success;
            break;
        }
    }
    // Perceived actions: the change of the perceived end effector to the next step.
    for k in 0..steps.len().saturating_sub(1) {
        if let (Some(a), Some(b)) = (steps[k].s.ee, steps[k + 1].s.ee) {
            steps[k].a = Some([b[0] - a[0], b[1] - a[1], b[2] - a[2]]);
        }
    }
    let scene = env.scene().expect("reset");
    let q = camera.pose.rotation.coords;
    let t = camera.pose.translation.vector;
    Ok(Demonstration {
        format: FORMAT.into(),
        version: VERSION,
        task: kind.name().into(),
        subject: subject.name.into(),
        subject_height_m: subject.height_m,
        seed,
        episode_seed: info.episode_seed,
        spec: scene.spec.values().clone(),
        intrinsics: camera.intrinsics,
        camera_translation: [t.x, t.y, t.z],
        camera_rotation_xyzw: [q.x, q.y, q.z, q.w],
        noise: *noise,
        keypoint_names: KEYPOINTS.iter().map(|s| s.to_string()).collect(),
        success,
        steps_hash: steps_hash(&steps),
        steps,
    })
}

/// Writes `value` as JSON to `path` atomically (a temporary file in the same folder, then rename).
pub fn write_json_atomic(path: &Path, value: &impl Serialize) -> Result<(), DemoError> {
    let io = |e: std::io::Error| DemoError::Io { file: path.display().to_string(), message: e.to_string() };
    let tmp = path.with_extension("json.tmp");
    let text = serde_json::to_vec(value).map_err(|e| DemoError::Io { file: path.display().to_string(), message: e.to_string() })?;
    std::fs::write(&tmp, text).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

/// Reads and validates one demonstration file.
pub fn read_demo(path: &Path) -> Result<Demonstration, DemoError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| DemoError::Io { file: file.clone(), message: e.to_string() })?;
    let de = &mut serde_json::Deserializer::from_str(&text);
    let demo: Demonstration = serde_path_to_error::deserialize(de).map_err(|e| DemoError::Schema {
        file: file.clone(),
        field: e.path().to_string(),
        message: e.inner().to_string(),
    })?;
    let invalid = |field: &str, message: String| DemoError::Invalid { file: file.clone(), field: field.into(), message };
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
        if s.s_star.len() != 12 {
            return Err(invalid(&format!("steps[{k}].s_star"), format!("{} values, expected 12", s.s_star.len())));
        }
        let finite = s.s_star.iter().chain(s.a_star.iter()).chain(s.keypoints_true.iter().flatten()).all(|v| v.is_finite());
        if !finite {
            return Err(invalid(&format!("steps[{k}]"), "a non-finite number".into()));
        }
    }
    let h = steps_hash(&demo.steps);
    if h != demo.steps_hash {
        return Err(invalid("steps_hash", format!("the steps hash to {h}, the file says {}: the file was edited or corrupted", demo.steps_hash)));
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
    /// The files, in order.
    pub files: Vec<PathBuf>,
}

/// Summarises demonstrations.
pub fn summarize(demos: &[Demonstration], files: Vec<PathBuf>) -> DemoSummary {
    let (mut n, mut missed, mut err_sum, mut seen) = (0usize, 0usize, 0.0, 0usize);
    for d in demos {
        for s in &d.steps {
            for (t, p) in s.keypoints_true.iter().zip(&s.keypoints_3d) {
                n += 1;
                match p {
                    Some(p) => {
                        err_sum += (Vector3::from(*p) - Vector3::from(*t)).norm();
                        seen += 1;
                    }
                    None => missed += 1,
                }
            }
        }
    }
    DemoSummary {
        episodes: demos.len(),
        steps: demos.iter().map(|d| d.steps.len()).sum(),
        expert_success_rate: if demos.is_empty() { 0.0 } else { demos.iter().filter(|d| d.success).count() as f64 / demos.len() as f64 },
        keypoint_miss_rate: if n == 0 { 0.0 } else { missed as f64 / n as f64 },
        deprojection_error_m: if seen == 0 { 0.0 } else { err_sum / seen as f64 },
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
    std::fs::create_dir_all(out).map_err(|e| DemoError::Io { file: out.display().to_string(), message: e.to_string() })?;
    let mut demos = Vec::new();
    let mut files = Vec::new();
    let horizon = match spec.kind {
        SceneKind::Onion => 900,
        SceneKind::Pour => 900,
    };
    for e in 0..episodes {
        let demo = record_episode(spec, subject, seed.wrapping_add(e as u64), noise, horizon)?;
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
    let text = std::fs::read_to_string(&index_path).map_err(|e| DemoError::Io { file: file.clone(), message: e.to_string() })?;
    let de = &mut serde_json::Deserializer::from_str(&text);
    let index: DemoIndex = serde_path_to_error::deserialize(de)
        .map_err(|e| DemoError::Schema { file: file.clone(), field: e.path().to_string(), message: e.inner().to_string() })?;
    if index.format != FORMAT || index.version != VERSION {
        return Err(DemoError::Invalid { file, field: "format/version".into(), message: format!("{} v{}", index.format, index.version) });
    }
    let mut demos = Vec::new();
    let mut files = Vec::new();
    for name in &index.episodes {
        let path = dir.join(name);
        let demo = read_demo(&path)?;
        if demo.task != index.task {
            return Err(DemoError::Invalid { file: path.display().to_string(), field: "task".into(), message: format!("'{}' but the index says '{}'", demo.task, index.task) });
        }
        demos.push(demo);
        files.push(path);
    }
    Ok(summarize(&demos, files))
}
