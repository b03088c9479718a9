//! Projection / deprojection, noise statistics, ray-cast occlusion, object-of-interest rules.

use nalgebra::Vector3;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use virl_env::perception::{
    Camera, Detection, Intrinsics, Missed, NoiseModel, ObjectDetection, ObjectOfInterest, Target, object_of_interest,
};
use virl_env::{Label, TaskRules};
use virl_scenes::{EffectorMode, Scene, SceneKind, SceneSpec};

fn camera() -> Camera {
    // 1.5 m up, 1.4 m in front of the station, looking back at it and down.
    let scene = Scene::new(&SceneSpec::defaults(SceneKind::Onion), 0, EffectorMode::Hand).unwrap();
    Camera { intrinsics: Intrinsics::l515(), pose: scene.camera_pose() }
}

#[test]
fn deprojection_inverts_projection_exactly() {
    let cam = camera();
    let mut rng = StdRng::seed_from_u64(1);
    let mut n = 0;
    for _ in 0..2000 {
        let p = Vector3::new(rng.random_range(-0.3..1.0), rng.random_range(-0.8..0.8), rng.random_range(0.5..1.8));
        if let Some(px) = cam.project(&p) {
            let back = cam.deproject(&px);
            assert!((back - p).norm() < 1e-9, "{p:?} → {px:?} → {back:?}");
            n += 1;
        }
    }
    assert!(n > 1000, "only {n} points in view");
    // Points behind the camera do not project.
    let behind = cam.pose * nalgebra::Point3::new(0.0, 0.0, -1.0);
    assert!(cam.project(&behind.coords).is_none());
}

#[test]
fn detection_error_matches_the_configured_noise() {
    let cam = camera();
    let noise = NoiseModel { pixel_sigma: 3.0, depth_sigma: 0.01, ..NoiseModel::exact() };
    let mut rng = StdRng::seed_from_u64(2);
    let p = Vector3::new(0.3, -0.1, 1.2);
    let z = cam.project(&p).unwrap().z;
    let (mut sq, mut count) = (0.0, 0);
    for _ in 0..20000 {
        if let Detection::Seen { pixel, .. } = cam.detect(None, &p, None, &noise, &mut rng) {
            sq += (cam.deproject(&pixel) - p).norm_squared();
            count += 1;
        }
    }
    let rms = (sq / count as f64).sqrt();
    // Lateral error per axis σ_px·z/f, depth error σ_z (and the small lateral effect of depth noise).
    let k = cam.intrinsics;
    let want = (2.0 * (noise.pixel_sigma * z / k.fx).powi(2) + noise.depth_sigma.powi(2)).sqrt();
    assert!((rms - want).abs() / want < 0.05, "RMS error {rms:.5} m, expected {want:.5} m");
    // Misses at the configured rate.
    let dropping = NoiseModel { miss_probability: 0.2, ..noise };
    let missed = (0..10000)
        .filter(|_| matches!(cam.detect(None, &p, None, &dropping, &mut rng), Detection::Missed(Missed::Dropped)))
        .count();
    assert!((missed as f64 / 10000.0 - 0.2).abs() < 0.015, "{missed} of 10000 dropped");
}

#[test]
fn ray_cast_depth_sees_the_scene_and_occlusion_is_real() {
    let mut scene = Scene::new(&SceneSpec::defaults(SceneKind::Pour), 0, EffectorMode::Hand).unwrap();
    scene.run_for(0.2).unwrap();
    let cam = Camera { intrinsics: Intrinsics::l515(), pose: scene.camera_pose() };
    let table_top = scene.spec.work_height();
    // A point on the table top in clear view: the ray depth equals its depth.
    let on_table = Vector3::new(0.3, -0.05, table_top);
    let px = cam.project(&on_table).unwrap();
    let (z, hit) = cam.ray_depth(&scene, px.u, px.v, 5.0).unwrap();
    assert!((z - px.z).abs() < 2e-3, "ray depth {z}, point depth {}", px.z);
    assert_eq!(hit, None, "the table is a fixture");
    let exact = NoiseModel::exact();
    let mut rng = StdRng::seed_from_u64(3);
    assert!(matches!(
        cam.detect(Some(&scene), &(on_table + Vector3::new(0.0, 0.0, 0.01)), None, &exact, &mut rng),
        Detection::Seen { .. }
    ));
    // A point under the table top is hidden by it.
    let under = on_table + (on_table - cam.pose.translation.vector).normalize() * 0.1;
    assert_eq!(cam.detect(Some(&scene), &under, None, &exact, &mut rng), Detection::Missed(Missed::Occluded));
    // A bottle's centre is inside the bottle: the bottle's own surface does not occlude it.
    let b = scene.object_pose(0).translation.vector;
    assert!(matches!(cam.detect(Some(&scene), &b, Some(0), &exact, &mut rng), Detection::Seen { .. }));
    // …but another object's surface in front does (seen from behind the bottle).
    let behind_bottle = b + (b - cam.pose.translation.vector).normalize() * 0.06;
    assert_eq!(cam.detect(Some(&scene), &behind_bottle, None, &exact, &mut rng), Detection::Missed(Missed::Occluded));
    // A world point out of the image is out of view.
    let far_side = cam.pose * nalgebra::Point3::new(50.0, 0.0, 1.0);
    assert_eq!(
        cam.detect(Some(&scene), &far_side.coords, None, &exact, &mut rng),
        Detection::Missed(Missed::OutOfView)
    );
}

fn det(object: usize, x: f64, y: f64, confidence: f64, dealt_with: bool) -> ObjectDetection {
    ObjectDetection { object, position: Vector3::new(x, y, 0.9), confidence, label: Label::Blemished, dealt_with }
}

#[test]
fn object_of_interest_rules() {
    let ee = Vector3::new(0.6, 0.0, 1.0);
    let pick = |dets: &[ObjectDetection]| match object_of_interest(dets, &ee, TaskRules::default().near_ee_radius) {
        ObjectOfInterest::Object { object, .. } => Some(object),
        ObjectOfInterest::Missing => None,
    };
    // Rule: nothing detected → missing (label unknown, position missing).
    assert_eq!(pick(&[]), None);
    // Rule: nothing with confidence ≥ 0.5 → missing.
    assert_eq!(pick(&[det(0, 0.6, 0.3, 0.49, false), det(1, 0.6, -0.3, 0.1, false)]), None);
    // Rule: objects already dealt with are no candidates.
    assert_eq!(pick(&[det(0, 0.6, -0.5, 0.9, true), det(1, 0.6, 0.4, 0.9, false)]), Some(1));
    // Rule: none within 20 cm of the end effector → the lowest world y.
    assert_eq!(
        pick(&[det(0, 0.6, 0.5, 0.9, false), det(1, 0.6, -0.4, 0.9, false), det(2, 0.6, 0.3, 0.9, false)]),
        Some(1)
    );
    // Rule: one within 20 cm wins over a lower-y one.
    assert_eq!(pick(&[det(0, 0.6, -0.6, 0.9, false), det(1, 0.6, 0.05, 0.9, false)]), Some(1));
    // Several within 20 cm: the nearest.
    let near = [det(0, 0.6, -0.15, 0.9, false), det(1, 0.6, 0.05, 0.9, false)];
    assert_eq!(pick(&near), Some(1));
    // Low-confidence near object does not win.
    assert_eq!(pick(&[det(0, 0.6, -0.6, 0.9, false), det(1, 0.6, 0.02, 0.3, false)]), Some(0));
}

#[test]
fn the_torso_hides_the_elbow() {
    use virl_env::expert::subjects;
    use virl_env::human::HumanBody;
    let subject = &subjects()[0];
    let mut body = HumanBody::new(subject, &SceneSpec::defaults(SceneKind::Onion)).unwrap();
    body.q = vec![0.0; 7]; // arm hanging beside the torso
    let k = body.keypoints().0;
    let elbow = Vector3::from(k[2]);
    let base = body.world_from_base.translation.vector;
    // A camera at the person's left, level with the elbow, looking right: the torso stands
    // between it and the right elbow.
    let eye = Vector3::new(elbow.x, base.y + 1.5, elbow.z);
    let z = (elbow - eye).normalize();
    let x = z.cross(&Vector3::z()).normalize();
    let y = z.cross(&x);
    let rot = nalgebra::UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_basis_unchecked(&[x, y, z]));
    let cam = Camera {
        intrinsics: Intrinsics::l515(),
        pose: nalgebra::Isometry3::from_parts(nalgebra::Translation3::from(eye), rot),
    };
    let exact = NoiseModel::exact();
    let mut rng = StdRng::seed_from_u64(4);
    let occ = body.occluders();
    let own = body.own_links(2);
    let target = |skip| Target { own_object: None, skip, radius: 0.03, previous: None };
    assert_eq!(
        cam.detect_with(None, &occ, &target(&own), &elbow, &exact, &mut rng),
        Detection::Missed(Missed::Occluded)
    );
    // Without the body the elbow is in plain view; from the front it is seen with the body.
    assert!(matches!(cam.detect_with(None, &[], &target(&[]), &elbow, &exact, &mut rng), Detection::Seen { .. }));
    let front = camera();
    assert!(matches!(front.detect_with(None, &occ, &target(&own), &elbow, &exact, &mut rng), Detection::Seen { .. }));
    // The joint's own segments do not hide it, but the segments' shapes would if not skipped.
    assert_eq!(
        front.detect_with(None, &occ, &target(&[]), &elbow, &exact, &mut rng),
        Detection::Missed(Missed::Occluded)
    );
}

#[test]
fn depth_image_is_the_ray_cast_depth() {
    let mut scene = Scene::new(&SceneSpec::defaults(SceneKind::Pour), 0, EffectorMode::Hand).unwrap();
    scene.run_for(0.1).unwrap();
    let cam = Camera { intrinsics: Intrinsics::l515(), pose: scene.camera_pose() };
    let (w, h) = (64, 36);
    let img = cam.depth_image(&scene, &[], w, h, 6.0);
    assert_eq!(img.len(), (w * h) as usize);
    let hits = img.iter().filter(|d| **d > 0.0).count();
    // The lower part sees the table and the floor; above the horizon there is nothing (no room).
    assert!(hits > img.len() / 4, "{hits} of {} pixels hit something", img.len());
    assert!(img[((h - 1) * w) as usize..].iter().all(|d| *d > 0.0), "the bottom row sees the floor");
    // Pixel (r, c) samples the camera ray through its centre.
    let (r, c) = (20u32, 31u32);
    let k = cam.intrinsics;
    let (u, v) = ((c as f64 + 0.5) * k.width as f64 / w as f64, (r as f64 + 0.5) * k.height as f64 / h as f64);
    let (z, _) = cam.ray_depth(&scene, u, v, 6.0).unwrap();
    assert!((img[(r * w + c) as usize] as f64 - z).abs() < 1e-5);
}

#[test]
fn confidence_falls_with_occlusion_border_blur_and_size() {
    let m = virl_env::perception::ConfidenceModel::default();
    let clear = m.score(1.0, 0.0, 0.0, 30.0);
    assert!(clear > 0.85 && clear <= m.max, "{clear}");
    assert!(m.score(0.6, 0.0, 0.0, 30.0) < clear, "partial occlusion");
    assert!(m.score(1.0, 1.0, 0.0, 30.0) < clear, "at the image corner");
    assert!(m.score(1.0, 0.0, 2000.0, 30.0) < clear, "motion blur");
    assert!(m.score(1.0, 0.0, 0.0, 3.0) < clear, "a small target");
    // Together they bring it below the paper's 0.5.
    assert!(m.score(0.6, 0.5, 1000.0, 10.0) < 0.5);
}

#[test]
fn the_half_confidence_rule_fires_on_simulated_data() {
    use virl_env::demos::{DEMO_HORIZON, record_episode, summarize};
    use virl_env::expert::subjects;
    use virl_env::perception::ConfidenceModel;
    let spec = SceneSpec::defaults(SceneKind::Onion);
    let demos: Vec<_> = (0..3)
        .map(|seed| record_episode(&spec, &subjects()[0], seed, &NoiseModel::default(), DEMO_HORIZON).unwrap())
        .collect();
    let summary = summarize(&demos, Vec::new());
    assert!(summary.low_confidence_fraction > 0.0, "{summary:?}");
    // Where it fired with the grip open, the object of interest is missing and its label unknown.
    let unsure: Vec<_> = demos
        .iter()
        .flat_map(|d| &d.steps)
        .filter(|s| {
            s.objects.iter().any(|o| o.detection.missed == Some(Missed::LowConfidence))
                && s.s.object.is_none()
                && s.s.held != Some(true)
        })
        .collect();
    assert!(!unsure.is_empty());
    assert!(unsure.iter().all(|s| Label::from_code(SceneKind::Onion, s.s.label) == Label::Unknown));
    // A low-confidence detection keeps its confidence in the file, below 0.5.
    for s in &unsure {
        for o in s.objects.iter().filter(|o| o.detection.missed == Some(Missed::LowConfidence)) {
            assert!(o.detection.confidence < 0.5 && o.detection.uvz.is_none(), "{:?}", o.detection);
        }
    }
    // A detector that is always sure never fires it.
    let sure = NoiseModel { confidence: ConfidenceModel::certain(), ..NoiseModel::default() };
    let demos: Vec<_> =
        (0..3).map(|seed| record_episode(&spec, &subjects()[0], seed, &sure, DEMO_HORIZON).unwrap()).collect();
    assert_eq!(summarize(&demos, Vec::new()).low_confidence_fraction, 0.0);
}

#[test]
fn a_held_object_stays_the_object_of_interest() {
    use virl_env::demos::{DEMO_HORIZON, record_episode};
    use virl_env::expert::subjects;
    let spec = SceneSpec::defaults(SceneKind::Onion);
    let (mut steps, mut grip_right, mut carried, mut tracked) = (0, 0, 0, 0);
    for seed in 0..3 {
        let d = record_episode(&spec, &subjects()[0], seed, &NoiseModel::default(), DEMO_HORIZON).unwrap();
        for s in &d.steps {
            let truth = s.s_star.as_ref().unwrap();
            let held = truth[10] > 0.5;
            steps += 1;
            grip_right += usize::from(s.s.held == Some(held));
            if held && s.s.held == Some(true) {
                carried += 1;
                // The carried onion (its true position is the state's object), or missing for the in-fill.
                let near = |p: &[f64; 3]| (0..3).map(|j| (p[j] - truth[4 + j]).powi(2)).sum::<f64>().sqrt() < 0.05;
                tracked += usize::from(s.s.object.as_ref().is_none_or(near));
            }
        }
    }
    // The grip is seen from the index-to-thumb distance; it lags while a fingertip is missed.
    assert!(grip_right as f64 > 0.85 * steps as f64, "{grip_right} of {steps}");
    assert!(carried > 50 && tracked as f64 > 0.98 * carried as f64, "{tracked} of {carried}");
}
