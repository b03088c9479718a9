//! Demonstration files: generation, exact round trip, determinism, corruption detection.

use virl_env::demos::{DEMO_HORIZON, read_demo, record_episode, validate_dir, write_demos, write_json_atomic};
use virl_env::expert::subjects;
use virl_env::fsio::Existing;
use virl_env::perception::NoiseModel;
use virl_scenes::{SceneKind, SceneSpec};

/// An edit of a JSON document that makes it wrong.
type Edit = Box<dyn Fn(&mut serde_json::Value)>;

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
    let summary =
        write_demos(&sp, &subjects()[0], 5, 2, dir.path(), &noise, Existing::Refuse, |_| {}, |_, _| Ok(())).unwrap();
    assert_eq!(summary.episodes, 2);
    assert_eq!(summary.expert_success_rate, 1.0);
    assert!(summary.keypoint_miss_rate < 0.5, "{summary:?}");
    assert!(summary.deprojection_error_m > 0.0 && summary.deprojection_error_m < 0.05, "{summary:?}");
    let again = validate_dir(dir.path()).unwrap();
    assert_eq!(again.steps, summary.steps);
    // Exact round trip.
    let d = read_demo(&dir.path().join("episode_0000.json")).unwrap();
    let fresh = record_episode(&sp, &subjects()[0], 5, &noise, DEMO_HORIZON).unwrap();
    assert_eq!(d, fresh, "file and a fresh recording with the same seed differ");
    assert!(d.steps.iter().any(|s| s.s.ee.is_some() && s.a.is_some()));
    assert!(!dir.path().join("episode_0000.json.tmp").exists());
}

#[test]
fn corrupted_files_are_rejected_naming_the_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let sp = spec(SceneKind::Pour, &["objects.count=1"]);
    write_demos(&sp, &subjects()[1], 1, 1, dir.path(), &NoiseModel::default(), Existing::Refuse, |_| {}, |_, _| Ok(()))
        .unwrap();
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
    write_json_atomic(&path, &v, Existing::Replace).unwrap();
    let e = validate_dir(dir.path()).unwrap_err().to_string();
    assert!(e.contains("`hash`") && e.contains("edited"), "{e}");
    // Edits outside the steps are caught too.
    for (field, value) in [
        ("success", serde_json::json!(false)),
        ("subject", serde_json::json!("somebody")),
        ("camera_translation", serde_json::json!([1.4, 0.0, 1.6])),
        ("spec", serde_json::json!({"objects.count": 3.0})),
    ] {
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v[field] = value;
        write_json_atomic(&path, &v, Existing::Replace).unwrap();
        let e = validate_dir(dir.path()).unwrap_err().to_string();
        assert!(e.contains("`hash`"), "an edit of {field} passed: {e}");
    }
    std::fs::write(&path, &text).unwrap();
    validate_dir(dir.path()).unwrap();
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
    let sim = record_episode(&sp, &subjects()[0], 8, &NoiseModel::default(), DEMO_HORIZON).unwrap();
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
    let summary = import_to_dir(&file, &out, Existing::Refuse).unwrap();
    let again = import_to_dir(&file, &out, Existing::Append).unwrap_err().to_string();
    assert!(again.contains("already holds this recording"), "{again}");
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

fn names(dir: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    v.sort();
    v
}

#[test]
fn an_existing_folder_is_kept_unless_replaced_or_appended_to() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("demos");
    let sp = spec(SceneKind::Onion, &["objects.count=1"]);
    let noise = NoiseModel::default();
    let write =
        |seed, n, existing| write_demos(&sp, &subjects()[0], seed, n, &out, &noise, existing, |_| {}, |_, _| Ok(()));
    write(0, 2, Existing::Refuse).unwrap();
    let before = std::fs::read(out.join("episode_0001.json")).unwrap();
    // Refused, naming the folder and the flags; nothing changed.
    let e = write(5, 1, Existing::Refuse).unwrap_err().to_string();
    assert!(e.contains("demos") && e.contains("2 episodes") && e.contains("--force") && e.contains("--append"), "{e}");
    assert_eq!(std::fs::read(out.join("episode_0001.json")).unwrap(), before);
    // Appending adds episodes after the old ones and refuses a seed already there.
    let s = write(2, 2, Existing::Append).unwrap();
    assert_eq!(s.episodes, 4);
    assert_eq!(
        names(&out),
        ["episode_0000.json", "episode_0001.json", "episode_0002.json", "episode_0003.json", "index.json"]
    );
    assert_eq!(std::fs::read(out.join("episode_0001.json")).unwrap(), before);
    let e = write(1, 1, Existing::Append).unwrap_err().to_string();
    assert!(e.contains("already holds seed 1"), "{e}");
    assert_eq!(validate_dir(&out).unwrap().episodes, 4);
    // Appending another task is refused.
    let pour = spec(SceneKind::Pour, &["objects.count=1"]);
    let e = write_demos(&pour, &subjects()[0], 9, 1, &out, &noise, Existing::Append, |_| {}, |_, _| Ok(()))
        .unwrap_err()
        .to_string();
    assert!(e.contains("'onion'") && e.contains("'pour'"), "{e}");
    // Replacing gives exactly the new folder.
    let s = write(7, 1, Existing::Replace).unwrap();
    assert_eq!(s.episodes, 1);
    assert_eq!(names(&out), ["episode_0000.json", "index.json"]);
    assert_eq!(read_demo(&out.join("episode_0000.json")).unwrap().seed, 7);
    // No staging folder or temporary file is left beside it.
    assert_eq!(names(root.path()), ["demos"]);
}

#[test]
fn a_failed_write_leaves_the_old_folder_and_no_staging() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("demos");
    let sp = spec(SceneKind::Onion, &["objects.count=1"]);
    let noise = NoiseModel::default();
    write_demos(&sp, &subjects()[0], 0, 1, &out, &noise, Existing::Refuse, |_| {}, |_, _| Ok(())).unwrap();
    let before = std::fs::read(out.join("index.json")).unwrap();
    // The second episode's hook fails (as a recording that cannot be written would).
    let mut n = 0;
    let e = write_demos(
        &sp,
        &subjects()[0],
        3,
        3,
        &out,
        &noise,
        Existing::Replace,
        |_| {},
        |file, _| {
            n += 1;
            if n == 2 { Err(format!("cannot record beside {}", file.display())) } else { Ok(()) }
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("cannot record"), "{e}");
    assert_eq!(std::fs::read(out.join("index.json")).unwrap(), before);
    assert_eq!(names(&out), ["episode_0000.json", "index.json"]);
    assert_eq!(names(root.path()), ["demos"]);
}

#[test]
fn the_index_is_checked() {
    let dir = tempfile::tempdir().unwrap();
    let sp = spec(SceneKind::Onion, &["objects.count=1"]);
    write_demos(&sp, &subjects()[0], 0, 2, dir.path(), &NoiseModel::default(), Existing::Refuse, |_| {}, |_, _| Ok(()))
        .unwrap();
    let path = dir.path().join("index.json");
    let good: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let cases: [(&str, Edit); 5] = [
        ("listed twice", Box::new(|v| v["episodes"][1] = v["episodes"][0].clone())),
        ("inside the folder", Box::new(|v| v["episodes"][0]["file"] = serde_json::json!("../episode_0000.json"))),
        ("inside the folder", Box::new(|v| v["episodes"][0]["file"] = serde_json::json!("/etc/passwd"))),
        ("has", Box::new(|v| v["episodes"][0]["steps"] = serde_json::json!(3))),
        (
            "has",
            Box::new(|v| {
                let other = v["episodes"][1]["hash"].clone();
                v["episodes"][0]["hash"] = other;
            }),
        ),
    ];
    for (want, edit) in cases {
        let mut v = good.clone();
        edit(&mut v);
        std::fs::write(&path, v.to_string()).unwrap();
        let e = validate_dir(dir.path()).unwrap_err().to_string();
        assert!(e.contains("index.json") && e.contains("episodes[") && e.contains(want), "{e}");
    }
}

#[test]
fn a_folder_reproduces_bit_for_bit_and_a_difference_is_named() {
    use virl_env::demos::reproduce_dir;
    let dir = tempfile::tempdir().unwrap();
    // A scene key off its default, so the spec is read back from the files too.
    let sp = spec(SceneKind::Onion, &["conveyor.speed=0.06"]);
    let noise = NoiseModel::default();
    write_demos(&sp, &subjects()[1], 40, 2, dir.path(), &noise, Existing::Refuse, |_| {}, |_, _| Ok(())).unwrap();
    let mut told = Vec::new();
    let r = reproduce_dir(dir.path(), |done, total| told.push((done, total))).unwrap();
    assert_eq!((r.episodes, r.reproduced), (2, 2), "{r:?}");
    assert!(r.exact() && r.skipped.is_empty(), "{r:?}");
    assert_eq!(told.last(), Some(&(2, 2)));

    // An episode whose recorded hand is off by a micrometre at one step, resealed so that the
    // folder still validates: it no longer reproduces, and the step and field are named.
    let file = dir.path().join("episode_0001.json");
    let mut d = read_demo(&file).unwrap();
    let k = d.steps.iter().position(|s| s.s.ee.is_some()).unwrap();
    d.steps[k].s.ee.as_mut().unwrap()[0] += 1e-6;
    let d = d.seal();
    write_json_atomic(&file, &d, Existing::Replace).unwrap();
    let index_path = dir.path().join("index.json");
    let mut index: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&index_path).unwrap()).unwrap();
    index["episodes"][1]["hash"] = serde_json::Value::String(d.hash.clone());
    std::fs::write(&index_path, serde_json::to_string(&index).unwrap()).unwrap();
    validate_dir(dir.path()).unwrap();
    let r = reproduce_dir(dir.path(), |_, _| {}).unwrap();
    assert_eq!(r.reproduced, 1, "{r:?}");
    assert!(!r.exact());
    let diff = &r.differences[0];
    assert!(diff.file.ends_with("episode_0001.json"), "{diff:?}");
    assert_eq!(diff.step, Some(k));
    assert_eq!(diff.field, format!("steps[{k}].s.ee[0]"));
    let (recorded, now) = (diff.recorded.as_f64().unwrap(), diff.now.as_f64().unwrap());
    assert!((recorded - now - 1e-6).abs() < 1e-12, "{diff:?}");
}
