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
use crate::label::{Label, LabelCode};
use crate::perception::{
    Camera, Detection, Intrinsics, MIN_CONFIDENCE, Missed, NoiseModel, ObjectDetection, ObjectOfInterest, Pixel,
    Target, object_of_interest,
};
use crate::{Env, TaskConfig, TaskEnv, TaskRules};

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

fn steps_hash(steps: &[StepRecord]) -> String {
    fnv(&serde_json::to_vec(steps).expect("steps serialise"))
}

fn arr(v: &Vector3<f64>) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Generates one demonstration: the expert does the task in hand mode while the camera watches.
pub fn record_episode(
    spec: &SceneSpec,
    subject: &Subject,
    seed: u64,
    noise: &NoiseModel,
    horizon: usize,
) -> Result<Demonstration, DemoError> {
    record_episode_with(spec, subject, seed, noise, horizon, |_| {})
}

/// What [`record_episode_with`] shows its callback at every step, before the step is taken.
pub struct StepView<'a> {
    /// Step index.
    pub index: usize,
    /// The environment (scene, state).
    pub env: &'a TaskEnv,
    /// The demonstrator's body.
    pub body: &'a HumanBody,
    /// The camera.
    pub camera: &'a Camera,
}

/// [`record_episode`], calling `on_step` at every step (e.g. to render depth images).
pub fn record_episode_with(
    spec: &SceneSpec,
    subject: &Subject,
    seed: u64,
    noise: &NoiseModel,
    horizon: usize,
    mut on_step: impl FnMut(&StepView),
) -> Result<Demonstration, DemoError> {
    let kind = spec.kind;
    let config = TaskConfig { horizon, early_termination: true, ..TaskConfig::default() };
    let near_ee = config.rules.near_ee_radius;
    let dt = config.control_period;
    let mut env = TaskEnv::new(spec.clone(), EffectorMode::Hand, config)?;
    let (mut obs, info) = env.reset(Some(seed))?;
    let mut expert = HumanExpert::new(subject.clone());
    let mut body = HumanBody::new(subject, spec).map_err(crate::EnvError::from)?;
    let scene = env.scene().expect("reset");
    let camera = Camera { intrinsics: Intrinsics::l515(), pose: scene.camera_pose() };
    let mut rng = StdRng::seed_from_u64(seed ^ 0x9e37_79b9_7f4a_7c15);
    let mut steps: Vec<StepRecord> = Vec::new();
    let mut success = false;
    // Each target's image position in the previous frame (for the motion blur).
    let mut previous_kp: [Option<Pixel>; 6] = [None; 6];
    let mut previous_obj: Vec<Option<Pixel>> = vec![None; env.scene().expect("reset").objects().len()];
    for _ in 0..horizon {
        let scene = env.scene().expect("reset");
        let tcp = scene.tcp_pose().translation.vector;
        body.reach(&tcp);
        let kp = body.keypoints();
        let occluders = body.occluders();
        let mut detections: Vec<Detection> = Vec::with_capacity(6);
        for (k, p) in kp.0.iter().enumerate() {
            let p = Vector3::from(*p);
            let skip = body.own_links(k);
            let target = Target {
                own_object: None,
                skip: &skip,
                radius: noise.confidence.keypoint_radius,
                previous: previous_kp[k].map(|px| (px, dt)),
            };
            detections.push(camera.detect_with(Some(scene), &occluders, &target, &p, noise, &mut rng));
            previous_kp[k] = camera.project(&p);
        }
        let kp3: Vec<Option<[f64; 3]>> = detections
            .iter()
            .map(|d| match d {
                Detection::Seen { pixel, .. } => Some(arr(&camera.deproject(pixel))),
                Detection::Missed(_) | Detection::Unsure { .. } => None,
            })
            .collect();
        let mut objects = Vec::new();
        let mut dets = Vec::new();
        for (i, previous) in previous_obj.iter_mut().enumerate() {
            let p = scene.object_pose(i).translation.vector;
            let half = scene.objects()[i].half_extents;
            let target = Target {
                own_object: Some(i),
                skip: &[],
                radius: half[0].min(half[2]),
                previous: previous.map(|px| (px, dt)),
            };
            let d = camera.detect_with(Some(scene), &occluders, &target, &p, noise, &mut rng);
            *previous = camera.project(&p);
            let label = env.visible_label(i);
            let position = match &d {
                Detection::Seen { pixel, .. } => Some(arr(&camera.deproject(pixel))),
                Detection::Missed(_) | Detection::Unsure { .. } => None,
            };
            if let (Detection::Seen { confidence, .. }, Some(pos)) = (&d, position) {
                let dealt = matches!(scene.region_of(i), virl_scenes::Region::Bin | virl_scenes::Region::GoodZone);
                dets.push(ObjectDetection {
                    object: i,
                    position: Vector3::from(pos),
                    confidence: *confidence,
                    label,
                    dealt_with: dealt,
                });
            }
            objects.push(ObjectRecord {
                name: scene.objects()[i].name.clone(),
                true_position: Some(arr(&p)),
                detection: d.into(),
                position,
                label: label.into(),
            });
        }
        let perceived_state = perceived(&kp3, &dets, near_ee);
        on_step(&StepView { index: steps.len(), env: &env, body: &body, camera: &camera });
        let (a_star, phase) = expert.act(&env);
        let s_star = obs.clone();
        let step = env.step(&a_star)?;
        obs = step.obs.clone();
        steps.push(StepRecord {
            t: env.scene().expect("reset").time(),
            phase: Some(phase),
            keypoints_true: Some(kp.0),
            keypoints_detected: detections
                .into_iter()
                .map(DetectionRecord::from)
                .collect::<Vec<_>>()
                .try_into()
                .expect("six keypoints"),
            keypoints_3d: kp3.try_into().expect("six keypoints"),
            objects,
            s: perceived_state,
            a: None,
            s_star: Some(s_star),
            a_star: Some(a_star),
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
        source: "simulated".into(),
        subject: subject.name.into(),
        subject_height_m: Some(subject.height_m),
        seed,
        episode_seed: info.episode_seed,
        spec: scene.spec.values().clone(),
        intrinsics: camera.intrinsics,
        camera_translation: [t.x, t.y, t.z],
        camera_rotation_xyzw: [q.x, q.y, q.z, q.w],
        noise: *noise,
        keypoint_names: KEYPOINTS.iter().map(|s| s.to_string()).collect(),
        success: Some(success),
        steps_hash: steps_hash(&steps),
        steps,
    })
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
fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, DemoError> {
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

/// One 2-D detection in a real recording: pixel, metric depth, confidence.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImportedPoint {
    /// Column, px.
    pub u: f64,
    /// Row, px.
    pub v: f64,
    /// Depth along the camera's z axis, m.
    pub depth: f64,
    /// Detector confidence, 0..1.
    pub confidence: f64,
}

/// One object detection in a real recording.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImportedObject {
    /// A stable name (track id).
    pub name: String,
    /// Its centre.
    #[serde(flatten)]
    pub point: ImportedPoint,
    /// Label: 0 unknown, 1 blemished / red, 2 unblemished / blue.
    pub label: LabelCode,
    /// Whether it is already dealt with (placed), if the annotator knows.
    #[serde(default)]
    pub dealt_with: bool,
}

/// One frame of a real recording.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImportedFrame {
    /// Time, s.
    pub t: f64,
    /// Hip, shoulder, elbow, wrist, index, thumb: a detection or null.
    pub keypoints: [Option<ImportedPoint>; 6],
    /// Object detections.
    #[serde(default)]
    pub objects: Vec<ImportedObject>,
}

/// A real recording to import (`format: "virl-keypoints"`, version 1): per-frame 2-D keypoints
/// with confidence and metric depth, and the camera's intrinsics and pose.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImportedRecording {
    /// Always `virl-keypoints`.
    pub format: String,
    /// Format version (1).
    pub version: u32,
    /// `onion` or `pour`.
    pub task: String,
    /// Camera intrinsics.
    pub intrinsics: Intrinsics,
    /// `world_from_camera` translation, m.
    pub camera_translation: [f64; 3],
    /// `world_from_camera` rotation quaternion (x, y, z, w).
    pub camera_rotation_xyzw: [f64; 4],
    /// The frames, in time order.
    pub frames: Vec<ImportedFrame>,
}

fn deproject_imported(camera: &Camera, p: &ImportedPoint) -> Option<[f64; 3]> {
    (p.confidence >= MIN_CONFIDENCE).then(|| arr(&camera.deproject(&Pixel { u: p.u, v: p.v, z: p.depth })))
}

/// Perceived state and action from detections: the end effector is the mean of the index and
/// thumb keypoints; the object of interest follows the paper's rules.
fn perceived(kp3: &[Option<[f64; 3]>], dets: &[ObjectDetection], near_ee_radius: f64) -> PerceivedState {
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

/// Converts a real recording through the same deprojection path into a demonstration.
pub fn import_recording(path: &Path) -> Result<Demonstration, DemoError> {
    let file = path.display().to_string();
    let rec: ImportedRecording = read_json(path)?;
    let invalid = |field: String, message: String| DemoError::Invalid { file: file.clone(), field, message };
    if rec.format != "virl-keypoints" || rec.version != 1 {
        return Err(invalid("format".into(), format!("'{}' v{} is not 'virl-keypoints' v1", rec.format, rec.version)));
    }
    let kind = SceneKind::from_name(&rec.task).map_err(|e| invalid("task".into(), e.to_string()))?;
    let k = rec.intrinsics;
    if !(k.fx > 0.0 && k.fy > 0.0 && k.width > 0 && k.height > 0 && k.cx.is_finite() && k.cy.is_finite()) {
        return Err(invalid("intrinsics".into(), format!("{k:?}: focal lengths and size must be positive")));
    }
    let q = rec.camera_rotation_xyzw;
    let quat = nalgebra::Quaternion::new(q[3], q[0], q[1], q[2]);
    if quat.norm().is_nan()
        || quat.norm() <= 1e-9
        || rec.camera_translation.iter().chain(q.iter()).any(|v| !v.is_finite())
    {
        return Err(invalid("camera_rotation_xyzw".into(), "not a finite, non-zero quaternion".into()));
    }
    let pose = nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::from(Vector3::from(rec.camera_translation)),
        nalgebra::UnitQuaternion::from_quaternion(quat),
    );
    let camera = Camera { intrinsics: k, pose };
    if rec.frames.is_empty() {
        return Err(invalid("frames".into(), "no frames".into()));
    }
    let mut steps = Vec::with_capacity(rec.frames.len());
    for (fi, f) in rec.frames.iter().enumerate() {
        let check = |p: &ImportedPoint, what: String| -> Result<(), DemoError> {
            if !(p.u.is_finite()
                && p.v.is_finite()
                && p.depth.is_finite()
                && p.depth > 0.0
                && (0.0..=1.0).contains(&p.confidence))
            {
                return Err(invalid(what, format!("{p:?}: needs finite u, v, depth > 0 and confidence in [0, 1]")));
            }
            Ok(())
        };
        let mut detected = Vec::new();
        let mut kp3 = Vec::new();
        for (j, p) in f.keypoints.iter().enumerate() {
            match p {
                Some(p) => {
                    check(p, format!("frames[{fi}].keypoints[{j}]"))?;
                    let d = deproject_imported(&camera, p);
                    detected.push(match d {
                        Some(_) => {
                            DetectionRecord { uvz: Some([p.u, p.v, p.depth]), confidence: p.confidence, missed: None }
                        }
                        None => {
                            DetectionRecord { uvz: None, confidence: p.confidence, missed: Some(Missed::LowConfidence) }
                        }
                    });
                    kp3.push(d);
                }
                None => {
                    detected.push(DetectionRecord { uvz: None, confidence: 0.0, missed: Some(Missed::Dropped) });
                    kp3.push(None);
                }
            }
        }
        let mut objects = Vec::new();
        let mut dets = Vec::new();
        for (oi, o) in f.objects.iter().enumerate() {
            check(&o.point, format!("frames[{fi}].objects[{oi}]"))?;
            let position = deproject_imported(&camera, &o.point);
            if let Some(p) = position {
                dets.push(ObjectDetection {
                    object: oi,
                    position: Vector3::from(p),
                    confidence: o.point.confidence,
                    label: Label::from_code(kind, o.label),
                    dealt_with: o.dealt_with,
                });
            }
            objects.push(ObjectRecord {
                name: o.name.clone(),
                true_position: None,
                detection: if position.is_some() {
                    DetectionRecord {
                        uvz: Some([o.point.u, o.point.v, o.point.depth]),
                        confidence: o.point.confidence,
                        missed: None,
                    }
                } else {
                    DetectionRecord { uvz: None, confidence: o.point.confidence, missed: Some(Missed::LowConfidence) }
                },
                position,
                label: o.label,
            });
        }
        steps.push(StepRecord {
            t: f.t,
            phase: None,
            keypoints_true: None,
            keypoints_detected: detected.try_into().expect("six keypoints"),
            keypoints_3d: kp3.clone().try_into().expect("six keypoints"),
            objects,
            s: perceived(&kp3, &dets, TaskRules::default().near_ee_radius),
            a: None,
            s_star: None,
            a_star: None,
        });
    }
    for i in 0..steps.len().saturating_sub(1) {
        if let (Some(a), Some(b)) = (steps[i].s.ee, steps[i + 1].s.ee) {
            steps[i].a = Some([b[0] - a[0], b[1] - a[1], b[2] - a[2]]);
        }
    }
    let t = pose.translation.vector;
    let r = pose.rotation.coords;
    Ok(Demonstration {
        format: FORMAT.into(),
        version: VERSION,
        task: kind.name().into(),
        source: "imported".into(),
        subject: path.file_stem().map_or_else(|| "imported".into(), |s| s.to_string_lossy().into_owned()),
        subject_height_m: None,
        seed: 0,
        episode_seed: 0,
        spec: SceneSpec::defaults(kind).values().clone(),
        intrinsics: k,
        camera_translation: [t.x, t.y, t.z],
        camera_rotation_xyzw: [r.x, r.y, r.z, r.w],
        noise: NoiseModel::exact(),
        keypoint_names: KEYPOINTS.iter().map(|s| s.to_string()).collect(),
        success: None,
        steps_hash: steps_hash(&steps),
        steps,
    })
}

/// Imports a real recording into `out` as `episode_0000.json` with an index.
pub fn import_to_dir(file: &Path, out: &Path) -> Result<DemoSummary, DemoError> {
    let demo = import_recording(file)?;
    std::fs::create_dir_all(out)
        .map_err(|e| DemoError::Io { file: out.display().to_string(), message: e.to_string() })?;
    let path = out.join("episode_0000.json");
    write_json_atomic(&path, &demo)?;
    let index = DemoIndex {
        format: FORMAT.into(),
        version: VERSION,
        task: demo.task.clone(),
        episodes: vec!["episode_0000.json".into()],
    };
    write_json_atomic(&out.join("index.json"), &index)?;
    Ok(summarize(&[demo], vec![path]))
}
