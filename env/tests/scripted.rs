//! The scripted pick-and-place policy sorts an onion and pours a bottle with the Rapier arm.

use virl_env::scripted::PickPlace;
use virl_scenes::{EffectorMode, ObjectKind, Region, Scene, SceneKind, SceneSpec};

fn scene(kind: SceneKind, seed: u64) -> Scene {
    Scene::new(&SceneSpec::defaults(kind), seed, EffectorMode::Arm).unwrap()
}

#[test]
fn scripted_onion_pick_and_place_sorts_the_onion() {
    for seed in [1, 2, 3] {
        let mut s = scene(SceneKind::Onion, seed);
        let mut script = PickPlace::new(&s).unwrap();
        script.run(&mut s, 14.0, |_, _| Ok::<(), virl_scenes::Error>(())).unwrap();
        let o = script.object();
        assert!(script.grasped, "seed {seed}: the grasp failed; phases {:?}", script.events);
        let ObjectKind::Onion { blemished, .. } = s.objects()[o].kind else { panic!() };
        let want = if blemished { Region::Bin } else { Region::GoodZone };
        assert_eq!(
            s.region_of(o),
            want,
            "seed {seed}: onion at {:?}; phases {:?}",
            s.object_pose(o).translation,
            script.events
        );
    }
}

#[test]
fn scripted_pour_fills_the_matching_container() {
    let mut s = scene(SceneKind::Pour, 1);
    let mut script = PickPlace::new(&s).unwrap();
    script.run(&mut s, 22.0, |_, _| Ok::<(), virl_scenes::Error>(())).unwrap();
    assert!(script.grasped, "phases {:?}", script.events);
    let o = script.object();
    let ObjectKind::Bottle { color } = s.objects()[o].kind else { panic!() };
    let want = color.container();
    let n = s.particles().iter().filter(|p| p.bottle == o).count();
    let poured = s.particles_in(want);
    assert!(poured as f64 >= 0.9 * n as f64, "poured {poured} of {n}; phases {:?}", script.events);
    assert_eq!(s.region_of(o), Region::Bin, "bottle at {:?}", s.object_pose(o).translation);
}

/// A joint commanded to hold still stays still while the others move: the Sawyer's right_j6
/// (held at 0 by the pick-and-place) over 10 s of the onion script, sampled every 100 ms like
/// the jerkiness metric. With the former critically damped gains (10⁴ / 200) it moved 1.33° and
/// strayed 0.0036 rad from its command; the test fails above 0.5° or 0.001 rad.
#[test]
fn a_held_joint_does_not_chatter() {
    let spec = SceneSpec::defaults(SceneKind::Onion);
    let mut scene = Scene::new(&spec, 0, EffectorMode::Arm).unwrap();
    let mut script = PickPlace::new(&scene).unwrap();
    let last = scene.arm().unwrap().dof() - 1;
    let mut previous = scene.arm_joints().unwrap()[last];
    let (mut moved, mut strayed, mut others, mut k) = (0.0f64, 0.0f64, 0.0f64, 0u64);
    let mut previous_all = scene.arm_joints().unwrap();
    script
        .run(&mut scene, 10.0, |s, _| {
            k += 1;
            if k % 12 == 0 {
                let q = s.arm_joints().unwrap();
                let cmd = s.arm().unwrap().command()[last];
                moved += (q[last] - previous).abs().to_degrees();
                strayed = strayed.max((q[last] - cmd).abs());
                others += q[..last].iter().zip(&previous_all[..last]).map(|(a, b)| (a - b).abs()).sum::<f64>();
                previous = q[last];
                previous_all = q;
            }
            Ok::<(), virl_scenes::Error>(())
        })
        .unwrap();
    assert!(others.to_degrees() > 100.0, "the other joints moved {:.1}°", others.to_degrees());
    assert!(moved < 0.5 && strayed < 0.001, "right_j6 moved {moved:.3}° and strayed {strayed:.5} rad");
}
