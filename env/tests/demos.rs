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
