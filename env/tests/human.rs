//! The demonstrator's body reaches every place the tasks need, for both subjects.

use nalgebra::Vector3;
use virl_env::expert::subjects;
use virl_env::human::{HumanBody, KEYPOINTS};
use virl_scenes::{EffectorMode, Region, Scene, SceneKind, SceneSpec};

fn places(kind: SceneKind) -> Vec<(String, Vector3<f64>)> {
    let scene = Scene::new(&SceneSpec::defaults(kind), 0, EffectorMode::Hand).unwrap();
    let mut out = Vec::new();
    let bin = *scene.region_box(Region::Bin).unwrap();
    out.push(("above the bin".into(), Vector3::new(bin.center().x, bin.center().y, bin.max.z + 0.2)));
    match kind {
        SceneKind::Onion => {
            let top = scene.spec.work_height() + 0.033;
            for y in [0.45, 0.2, 0.0, -0.3] {
                for x in [0.53, 0.57] {
                    out.push((format!("onion on the belt at ({x}, {y})"), Vector3::new(x, y, top)));
                }
            }
            let good = *scene.region_box(Region::GoodZone).unwrap();
            out.push(("into the good tray".into(), Vector3::new(good.center().x, good.center().y, good.min.z + 0.07)));
            out.push(("inspection point".into(), scene.spec.onion().unwrap().inspection));
        }
        SceneKind::Pour => {
            for i in 0..scene.objects().len() {
                out.push((
                    format!("bottle {i}"),
                    scene.object_pose(i).translation.vector - Vector3::new(0.04, 0.0, 0.0),
                ));
            }
            for r in [Region::BlueContainer, Region::BlackContainer] {
                let b = *scene.region_box(r).unwrap();
                out.push((
                    format!("pouring over the {}", r.name()),
                    Vector3::new(b.center().x, b.center().y + 0.085, b.max.z + 0.1),
                ));
            }
        }
    }
    out
}

#[test]
fn every_task_place_is_within_the_humans_reach() {
    for kind in SceneKind::ALL {
        for subject in subjects() {
            let mut body = HumanBody::new(&subject, &SceneSpec::defaults(kind)).unwrap();
            for (what, p) in places(kind) {
                let mut err = f64::INFINITY;
                for _ in 0..20 {
                    err = body.reach(&p);
                }
                assert!(
                    err < 0.01,
                    "{kind}, {}: {what} at {p:?} missed by {:.3} m; q {:?} base {:?} hand {:?}",
                    subject.name,
                    err,
                    body.q,
                    body.world_from_base.translation.vector,
                    body.keypoints().0
                );
                body.robot.check_limits(&body.q).unwrap();
                // The hand keypoints are near the grasp site, the shoulder where the body puts it.
                let k = body.keypoints().0;
                let shoulder = Vector3::from(k[1]);
                let h = subject.height_m;
                let in_torso = nalgebra::Point3::new(0.0, -0.1295 * h, 0.818 * h);
                assert!((shoulder - (body.world_from_base * in_torso).coords).norm() < 1e-9);
                // An upright or leaning torso: the shoulder stays within a lean of its height.
                assert!(shoulder.z > 0.818 * h * 0.85 && shoulder.z <= 0.818 * h + 0.01, "{shoulder:?}");
                let wrist = Vector3::from(k[3]);
                assert!((wrist - p).norm() < 0.13 * subject.height_m, "wrist far from the hand");
            }
        }
    }
    // Files and detectors name the keypoints in this order.
    assert_eq!(KEYPOINTS, ["hip", "shoulder", "elbow", "wrist", "index", "thumb"]);
}

#[test]
fn the_trunk_sways_leans_and_twists_so_hip_and_shoulder_move() {
    use virl_env::demos::{DEMO_HORIZON, record_episode};
    use virl_env::perception::NoiseModel;
    let std = |v: &[f64]| {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
    };
    for (kind, subject) in [(SceneKind::Onion, 0), (SceneKind::Pour, 1)] {
        let mut spec = SceneSpec::defaults(kind);
        spec.apply_override("objects.count=1").unwrap();
        let d = record_episode(&spec, &subjects()[subject], 3, &NoiseModel::exact(), DEMO_HORIZON).unwrap();
        for (k, name) in [(0, "hip"), (1, "shoulder")] {
            for axis in 0..3 {
                let v: Vec<f64> = d.steps.iter().map(|s| s.keypoints_true.unwrap()[k][axis]).collect();
                // More than 1 mm of spread on every axis (it was 0 before the trunk moved).
                assert!(std(&v) > 1e-3, "{kind} {name} axis {axis}: std {:.5} m", std(&v));
            }
        }
    }
}
