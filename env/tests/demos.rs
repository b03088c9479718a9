//! Demonstration files: generation, exact round trip, determinism, corruption detection.

use virl_env::demos::{read_demo, record_episode, validate_dir, write_demos, write_json_atomic};
use virl_env::expert::subjects;
use virl_env::perception::NoiseModel;
use virl_scenes::{SceneKind, SceneSpec};

fn spec(kind: SceneKind, sets: &[&str]) -> SceneSpec {
    let mut s = SceneSpec::defaults(kind);
    for x in sets {
        s.apply_override(x).unwrap();
    }
    s
}

#[test]
fn demos_round_trip_exactly_and_repeat_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let sp = spec(SceneKind::Onion, &["objects.count=2"]);
    let noise = NoiseModel::default();
    let summary = write_demos(&sp, &subjects()[0], 5, 2, dir.path(), &noise, |_| {}).unwrap();
    assert_eq!(summary.episodes, 2);
    assert_eq!(summary.expert_success_rate, 1.0);
    assert!(summary.keypoint_miss_rate < 0.5, "{summary:?}");
    assert!(summary.deprojection_error_m > 0.0 && summary.deprojection_error_m < 0.05, "{summary:?}");
    let again = validate_dir(dir.path()).unwrap();
    assert_eq!(again.steps, summary.steps);
    // Exact round trip.
    let d = read_demo(&dir.path().join("episode_0000.json")).unwrap();
    let fresh = record_episode(&sp, &subjects()[0], 5, &noise, 900).unwrap();
    assert_eq!(d, fresh, "file and a fresh recording with the same seed differ");
    assert!(d.steps.iter().any(|s| s.s.ee.is_some() && s.a.is_some()));
    assert!(!dir.path().join("episode_0000.json.tmp").exists());
}

#[test]
fn corrupted_files_are_rejected_naming_the_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let sp = spec(SceneKind::Pour, &["objects.count=1"]);
    write_demos(&sp, &subjects()[1], 1, 1, dir.path(), &NoiseModel::default(), |_| {}).unwrap();
    let path = dir.path().join("episode_0000.json");
    let text = std::fs::read_to_string(&path).unwrap();
    // Truncated.
    std::fs::write(&path, &text[..text.len() / 2]).unwrap();
    let e = validate_dir(dir.path()).unwrap_err().to_string();
    assert!(e.contains("episode_0000.json"), "{e}");
    // A field of the wrong shape.
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["steps"][3]["a_star"] = serde_json::json!([1.0, 2.0]);
    std::fs::write(&path, v.to_string()).unwrap();
    let e = validate_dir(dir.path()).unwrap_err().to_string();
    assert!(e.contains("episode_0000.json") && e.contains("steps[3].a_star"), "{e}");
    // An edited value that still fits the schema: caught by the hash.
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["steps"][2]["a_star"][0] = serde_json::json!(0.012345);
    write_json_atomic(&path, &v).unwrap();
    let e = validate_dir(dir.path()).unwrap_err().to_string();
    assert!(e.contains("steps_hash"), "{e}");
    // A missing episode file.
    std::fs::remove_file(&path).unwrap();
    let e = validate_dir(dir.path()).unwrap_err().to_string();
    assert!(e.contains("episode_0000.json"), "{e}");
}

#[test]
fn imported_recordings_go_through_the_same_deprojection() {
    use virl_env::demos::{
        ImportedFrame, ImportedObject, ImportedPoint, ImportedRecording, import_recording, import_to_dir,
    };
    let sp = spec(SceneKind::Onion, &["objects.count=2"]);
    let sim = record_episode(&sp, &subjects()[0], 8, &NoiseModel::default(), 900).unwrap();
    let point = |d: &virl_env::demos::DetectionRecord| {
        d.uvz.map(|[u, v, depth]| ImportedPoint { u, v, depth, confidence: d.confidence })
    };
    let frames = sim
        .steps
        .iter()
        .map(|s| ImportedFrame {
            t: s.t,
            keypoints: s.keypoints_detected.clone().map(|d| point(&d)),
            objects: s
                .objects
                .iter()
                .filter_map(|o| {
                    point(&o.detection).map(|p| ImportedObject {
                        name: o.name.clone(),
                        point: p,
                        label: o.label,
                        dealt_with: false,
                    })
                })
                .collect(),
        })
        .collect();
    let rec = ImportedRecording {
        format: "virl-keypoints".into(),
        version: 1,
        task: "onion".into(),
        intrinsics: sim.intrinsics,
        camera_translation: sim.camera_translation,
        camera_rotation_xyzw: sim.camera_rotation_xyzw,
        frames,
    };
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("worker_a.json");
    std::fs::write(&file, serde_json::to_string(&rec).unwrap()).unwrap();
    let imported = import_recording(&file).unwrap();
    assert_eq!(imported.steps.len(), sim.steps.len());
    for (a, b) in imported.steps.iter().zip(&sim.steps) {
        for (p, q) in a.keypoints_3d.iter().zip(&b.keypoints_3d) {
            match (p, q) {
                (Some(p), Some(q)) => assert!(p.iter().zip(q).all(|(x, y)| (x - y).abs() < 1e-9)),
                (None, None) => {}
                other => panic!("detected in one, missed in the other: {other:?}"),
            }
        }
        match (a.s.ee, b.s.ee) {
            (Some(p), Some(q)) => assert!(p.iter().zip(&q).all(|(x, y)| (x - y).abs() < 1e-9)),
            (None, None) => {}
            other => panic!("end effector differs: {other:?}"),
        }
        assert!(a.s_star.is_none() && a.keypoints_true.is_none());
    }
    let out = dir.path().join("imported");
    let summary = import_to_dir(&file, &out).unwrap();
    assert_eq!(summary.steps, sim.steps.len());
    validate_dir(&out).unwrap();
    // A bad import names the file and the field.
    let mut v: serde_json::Value = serde_json::to_value(&rec).unwrap();
    v["frames"][2]["keypoints"] = serde_json::json!([null, null]);
    std::fs::write(&file, v.to_string()).unwrap();
    let e = import_recording(&file).unwrap_err().to_string();
    assert!(e.contains("worker_a.json") && e.contains("frames[2].keypoints"), "{e}");
    let mut v: serde_json::Value = serde_json::to_value(&rec).unwrap();
    v["frames"][1]["keypoints"][0] = serde_json::json!({"u": 1.0, "v": 2.0, "depth": -1.0, "confidence": 0.9});
    std::fs::write(&file, v.to_string()).unwrap();
    let e = import_recording(&file).unwrap_err().to_string();
    assert!(e.contains("frames[1].keypoints[0]") && e.contains("depth"), "{e}");
}
