//! Regression on sorting success: the scripted pick-and-place over a fixed seed set.
//!
//! Symptom guarded against: a change to the physics, the motors, the IK or the grasp assist that
//! makes the arm miss, drop or misplace objects. The baseline is every seed succeeding; a
//! failure prints the seed and the phases so it can be replayed with
//! `virl scene onion --seed N --record out.rrd`.

use virl_env::scripted::PickPlace;
use virl_scenes::{EffectorMode, ObjectKind, Region, Scene, SceneKind, SceneSpec};

fn run(kind: SceneKind, seed: u64, sets: &[String], seconds: f64) -> (bool, String) {
    let mut spec = SceneSpec::defaults(kind);
    for s in sets {
        spec.apply_override(s).unwrap();
    }
    let mut scene = Scene::new(&spec, seed, EffectorMode::Arm).unwrap();
    let mut script = PickPlace::new(&scene).unwrap();
    script.run(&mut scene, seconds, |_, _| Ok::<(), virl_scenes::Error>(())).unwrap();
    let o = script.object();
    let ok = match scene.objects()[o].kind {
        ObjectKind::Onion { blemished, .. } => {
            scene.region_of(o) == if blemished { Region::Bin } else { Region::GoodZone }
        }
        ObjectKind::Bottle { color } => {
            let want = color.container();
            let n = scene.particles().iter().filter(|p| p.bottle == o).count();
            scene.region_of(o) == Region::Bin && scene.particles_in(want) as f64 >= 0.9 * n as f64
        }
    };
    (
        ok,
        format!(
            "seed {seed} {sets:?}: object {} in {:?}; phases {:?}",
            scene.objects()[o].name,
            scene.region_of(o),
            script.events
        ),
    )
}

#[test]
fn onion_sorting_succeeds_on_every_seed() {
    let mut failures = Vec::new();
    let mut total = 0;
    for seed in 0..8 {
        for speed in ["0.03", "0.08"] {
            let sets = vec![
                format!("conveyor.speed={speed}"),
                format!("onions.blemished_fraction={}", if seed % 2 == 0 { "0.5" } else { "1" }),
            ];
            let (ok, what) = run(SceneKind::Onion, seed, &sets, 9.0);
            total += 1;
            if !ok {
                failures.push(what);
            }
        }
    }
    assert!(failures.is_empty(), "{} of {total} episodes failed:\n{}", failures.len(), failures.join("\n"));
}

#[test]
fn pouring_succeeds_on_every_seed() {
    let mut failures = Vec::new();
    for seed in 0..4 {
        let sets = vec![format!("bottles.red_fraction={}", if seed % 2 == 0 { "1" } else { "0" })];
        let (ok, what) = run(SceneKind::Pour, seed, &sets, 20.0);
        if !ok {
            failures.push(what);
        }
    }
    assert!(failures.is_empty(), "{} episodes failed:\n{}", failures.len(), failures.join("\n"));
}
