//! Importing real recordings (`virl-keypoints`) through the same deprojection path.

use std::path::Path;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use virl_scenes::{SceneKind, SceneSpec};

use super::{
    DemoError, DemoSummary, Demonstration, DetectionRecord, FORMAT, Folder, ObjectRecord, StepRecord, VERSION, arr,
    fnv_u64, perceived, read_json,
};
use crate::TaskRules;
use crate::fsio::Existing;
use crate::human::KEYPOINTS;
use crate::label::{Label, LabelCode};
use crate::perception::{Camera, Intrinsics, MIN_CONFIDENCE, Missed, NoiseModel, ObjectDetection, Pixel};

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

/// The farthest a deprojected point may be from the world origin, per axis, m.
const MAX_WORLD_M: f64 = 1000.0;

/// Converts a real recording through the same deprojection path into a demonstration.
pub fn import_recording(path: &Path) -> Result<Demonstration, DemoError> {
    let file = path.display().to_string();
    let rec: ImportedRecording = read_json(path)?;
    // The recording's identity: importing it twice into one folder is refused.
    let content_seed = fnv_u64(&serde_json::to_vec(&rec).expect("a recording serialises"));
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
    // A norm that overflows to ∞ would normalise to a zero quaternion.
    if !(quat.norm().is_finite() && quat.norm() > 1e-9)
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
    let mut tracker = super::Tracker::default();
    let mut last_t = f64::NEG_INFINITY;
    for (fi, f) in rec.frames.iter().enumerate() {
        if !(f.t.is_finite() && f.t > last_t) {
            return Err(invalid(
                format!("frames[{fi}].t"),
                format!("{} does not follow {last_t}: times must be finite and increase", f.t),
            ));
        }
        last_t = f.t;
        let mut names = std::collections::HashSet::new();
        for (oi, o) in f.objects.iter().enumerate() {
            if o.name.is_empty() || !names.insert(o.name.as_str()) {
                return Err(invalid(
                    format!("frames[{fi}].objects[{oi}].name"),
                    format!("'{}': object names must be non-empty and unique in a frame", o.name),
                ));
            }
        }
        let check = |p: &ImportedPoint, what: String| -> Result<(), DemoError> {
            if !(p.u.is_finite()
                && p.v.is_finite()
                && p.depth.is_finite()
                && p.depth > 0.0
                && (0.0..=1.0).contains(&p.confidence))
            {
                return Err(invalid(what, format!("{p:?}: needs finite u, v, depth > 0 and confidence in [0, 1]")));
            }
            // What is deprojected must be a place in the world (and its means stay finite).
            let w = camera.deproject(&Pixel { u: p.u, v: p.v, z: p.depth });
            if !w.iter().all(|v| v.is_finite() && v.abs() <= MAX_WORLD_M) {
                return Err(invalid(what, format!("{p:?} deprojects to {w:?}, beyond {MAX_WORLD_M} m")));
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
            s: perceived(&kp3, &dets, &[], TaskRules::default().near_ee_radius, &mut tracker),
            a: None,
            s_star: None,
            a_star: None,
            filled: None,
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
        seed: content_seed,
        episode_seed: 0,
        spec: SceneSpec::defaults(kind).values().clone(),
        intrinsics: k,
        camera_translation: [t.x, t.y, t.z],
        camera_rotation_xyzw: [r.x, r.y, r.z, r.w],
        noise: NoiseModel::exact(),
        keypoint_names: KEYPOINTS.iter().map(|s| s.to_string()).collect(),
        success: None,
        hash: String::new(),
        steps,
    }
    .seal())
}

/// Imports a real recording into the folder `out` (as the next `episode_NNNN.json`, with the
/// index), staged and validated like [`super::write_demos`]: an existing folder is refused,
/// replaced or extended as `existing` says; importing the same recording twice into one folder
/// is refused.
pub fn import_to_dir(file: &Path, out: &Path, existing: Existing) -> Result<DemoSummary, DemoError> {
    let demo = import_recording(file)?;
    let mut folder = Folder::open(out, &demo.task, existing)?;
    if let Some(there) = folder.has_seed(&demo.subject, demo.seed) {
        return Err(DemoError::Exists {
            folder: out.display().to_string(),
            message: format!("{there} already holds this recording ({})", file.display()),
        });
    }
    folder.add(demo)?;
    folder.commit()
}
