//! Regression (found by the keypoints fuzz target): `virl demos --import` accepted recordings
//! whose output its own validator then rejected.
//!
//! Symptom: the import failed at the final validation with "not a unit quaternion (norm 0)" or
//! "invalid type: null, expected f64" in the staged episode file, instead of naming the bad field
//! of the recording. Cause: a camera quaternion whose norm overflows to ∞ passed the "non-zero"
//! check and normalised to zero; pixels and depths at the edge of f64 deprojected to ±∞ (written
//! as JSON null). Fix: the importer requires a finite norm and deprojections within 1 km of the
//! origin, and names the field.

use std::path::Path;

use virl_env::demos::import_recording;

fn corpus(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus/keypoints").join(name)
}

#[test]
fn an_overflowing_camera_quaternion_is_rejected_at_import() {
    let e = import_recording(&corpus("overflowing_camera_quaternion.json")).unwrap_err().to_string();
    assert!(e.contains("overflowing_camera_quaternion.json") && !e.contains("staging"), "{e}");
}

#[test]
fn a_point_that_deprojects_beyond_the_world_is_rejected_at_import() {
    let e = import_recording(&corpus("deprojects_beyond_the_world.json")).unwrap_err().to_string();
    assert!(e.contains("deprojects_beyond_the_world.json") && e.contains("frames["), "{e}");
}
