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
