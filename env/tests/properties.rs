//! Property tests: box-space clipping, and demonstration files that round-trip exactly for any
//! finite values.

use proptest::prelude::*;
use virl_env::BoxSpace;
use virl_env::demos::{
    Demonstration, DetectionRecord, FORMAT, ObjectRecord, PerceivedState, StepRecord, VERSION, read_demo,
    write_json_atomic,
};
use virl_env::expert::ExpertPhase;
use virl_env::human::KEYPOINTS;
use virl_env::perception::{Intrinsics, Missed, NoiseModel};
use virl_env::{Label, LabelCode};

fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -10.0f64..10.0,
        1 => any::<f64>().prop_filter("finite", |v| v.is_finite()),
        1 => Just(0.0),
        1 => Just(-0.0),
    ]
}

fn xyz() -> impl Strategy<Value = [f64; 3]> {
    [finite(), finite(), finite()]
}

fn space() -> impl Strategy<Value = BoxSpace> {
    prop::collection::vec((-5.0f64..5.0, 0.0f64..5.0), 1..6).prop_map(|b| {
        let low: Vec<f64> = b.iter().map(|(l, _)| *l).collect();
        let high: Vec<f64> = b.iter().map(|(l, w)| l + w).collect();
        let names = (0..b.len()).map(|i| format!("x{i}")).collect();
        BoxSpace::new(low, high, names)
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn clip_lands_in_the_box_and_keeps_what_is_inside(s in space(), raw in prop::collection::vec(finite(), 6)) {
        let x: Vec<f64> = raw[..s.dim()].to_vec();
        let c = s.clip(&x);
        prop_assert!(s.contains(&c), "{c:?} not in {:?} .. {:?}", s.low, s.high);
        prop_assert_eq!(s.clip(&c), c.clone(), "clipping twice changes nothing");
        for i in 0..s.dim() {
            // Each component is kept or moved to the bound it crossed.
            let want = if x[i] < s.low[i] { s.low[i] } else if x[i] > s.high[i] { s.high[i] } else { x[i] };
            prop_assert_eq!(c[i].to_bits(), want.to_bits());
        }
        if s.contains(&x) {
            prop_assert_eq!(c, x);
        }
    }
}

fn detection() -> impl Strategy<Value = DetectionRecord> {
    prop_oneof![
        (finite(), finite(), 0.05f64..20.0, 0.5f64..=1.0).prop_map(|(u, v, z, confidence)| DetectionRecord {
            uvz: Some([u, v, z]),
            confidence,
            missed: None
        }),
        prop_oneof![Just(Missed::OutOfView), Just(Missed::Occluded), Just(Missed::Dropped)]
            .prop_map(|m| DetectionRecord { uvz: None, confidence: 0.0, missed: Some(m) }),
        (0.0f64..0.5).prop_map(|c| DetectionRecord { uvz: None, confidence: c, missed: Some(Missed::LowConfidence) }),
    ]
}

fn label() -> impl Strategy<Value = LabelCode> {
    prop_oneof![Just(Label::Unknown), Just(Label::Blemished), Just(Label::Unblemished)].prop_map(LabelCode::of)
}

fn step() -> impl Strategy<Value = StepRecord> {
    let object = ("[a-z_]{1,8}[0-9]", prop::option::of(xyz()), detection(), prop::option::of(xyz()), label()).prop_map(
        |(name, true_position, detection, position, label)| ObjectRecord {
            name,
            true_position,
            detection,
            position,
            label,
        },
    );
    (
        (finite(), prop::option::of(prop_oneof![Just(ExpertPhase::Reach), Just(ExpertPhase::Inspect)])),
        prop::option::of([xyz(), xyz(), xyz(), xyz(), xyz(), xyz()]),
        [detection(), detection(), detection(), detection(), detection(), detection()],
        prop::array::uniform6(prop::option::of(xyz())),
        prop::collection::vec(object, 0..3),
        (prop::option::of(xyz()), prop::option::of(xyz()), label()),
        prop::option::of(xyz()),
        prop::option::of(prop::collection::vec(finite(), 12)),
        prop::option::of(xyz()),
    )
        .prop_map(
            |(
                (t, phase),
                keypoints_true,
                keypoints_detected,
                keypoints_3d,
                objects,
                (ee, object, label),
                a,
                s_star,
                a_star,
            )| {
                // A deprojected keypoint needs a detection (or a fill mark).
                let keypoints_3d: [Option<[f64; 3]>; 6] =
                    std::array::from_fn(|k| keypoints_detected[k].uvz.and(keypoints_3d[k]));
                StepRecord {
                    t,
                    phase,
                    keypoints_true,
                    keypoints_detected,
                    keypoints_3d,
                    objects,
                    s: PerceivedState { ee, object, label, held: object.map(|o| o[0] > 0.0) },
                    a,
                    s_star,
                    a_star,
                    filled: None,
                }
            },
        )
}

fn demonstration(mut steps: Vec<StepRecord>, seed: u64) -> Demonstration {
    // Times increase (the validator checks it).
    let t0 = steps[0].t.clamp(-1e6, 1e6);
    for (i, s) in steps.iter_mut().enumerate() {
        s.t = t0 + 0.1 * (i + 1) as f64;
    }
    Demonstration {
        format: FORMAT.into(),
        version: VERSION,
        task: "onion".into(),
        source: "simulated".into(),
        subject: "subject_1".into(),
        subject_height_m: Some(1.78),
        seed,
        episode_seed: seed.rotate_left(7),
        spec: [("conveyor.speed".to_string(), 0.05)].into_iter().collect(),
        intrinsics: Intrinsics::l515(),
        camera_translation: [1.4, 0.05, 1.6],
        camera_rotation_xyzw: [0.0, 0.0, 0.0, 1.0],
        noise: NoiseModel::default(),
        keypoint_names: KEYPOINTS.iter().map(|s| s.to_string()).collect(),
        success: Some(true),
        steps,
        hash: String::new(),
    }
    .seal()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn demonstration_files_round_trip_exactly(steps in prop::collection::vec(step(), 1..4), seed in any::<u64>()) {
        let demo = demonstration(steps, seed);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("episode_0000.json");
        write_json_atomic(&path, &demo, virl_env::fsio::Existing::Refuse).unwrap();
        let back = read_demo(&path).unwrap();
        prop_assert_eq!(&back, &demo);
        // Bit for bit, including the sign of zero.
        prop_assert_eq!(serde_json::to_string(&back).unwrap(), serde_json::to_string(&demo).unwrap());
    }
}
