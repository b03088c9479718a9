//! The arm collision checker against the scenes, compared with a brute-force distance check.

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use virl_scenes::collision::ArmCollisionChecker;
use virl_scenes::{EffectorMode, Scene, SceneKind, SceneSpec};

fn checker(kind: SceneKind) -> ArmCollisionChecker {
    let scene = Scene::new(&SceneSpec::defaults(kind), 0, EffectorMode::Hand).unwrap();
    ArmCollisionChecker::for_scene(&scene, 0.01)
}

#[test]
fn home_is_free_and_reaching_through_the_furniture_is_not() {
    let onion = checker(SceneKind::Onion);
    assert!(onion.is_free(&SceneSpec::defaults(SceneKind::Onion).arm().home_q()));
    assert!(onion.self_pair_count() > 10, "self pairs: {}", onion.self_pair_count());
    // Shoulder lowered: the forearm goes through the belt.
    let mut down = SceneSpec::defaults(SceneKind::Onion).arm().home_q();
    down[1] = 0.6;
    assert!(!onion.is_free(&down));
    assert!(onion.min_distance_brute_force(&down) < 0.01);
    let pour = checker(SceneKind::Pour);
    assert!(pour.is_free(&SceneSpec::defaults(SceneKind::Pour).arm().home_q()));
    let mut into_table = SceneSpec::defaults(SceneKind::Pour).arm().home_q();
    into_table[1] = 0.3;
    assert!(!pour.is_free(&into_table));
    // Out of limits is not free either.
    let mut wild = SceneSpec::defaults(SceneKind::Pour).arm().home_q();
    wild[0] = 9.0;
    assert!(!pour.is_free(&wild));
}

#[test]
fn checker_agrees_with_brute_force_distances() {
    for kind in SceneKind::ALL {
        let c = checker(kind);
        let limits = c.robot().limits();
        let mut rng = StdRng::seed_from_u64(3);
        let (mut free, mut blocked) = (0, 0);
        for _ in 0..400 {
            let q: Vec<f64> = limits.iter().map(|l| rng.random_range(l.lower..=l.upper)).collect();
            let d = c.min_distance_brute_force(&q);
            if c.is_free(&q) {
                free += 1;
                assert!(d >= c.margin(), "{kind}: {q:?} called free, but a link is {d:.4} m from an obstacle");
            } else {
                blocked += 1;
                assert!(d < c.margin(), "{kind}: {q:?} called in collision, but the closest pair is {d:.4} m apart");
            }
        }
        assert!(free > 20 && blocked > 20, "{kind}: {free} free, {blocked} blocked of 400");
    }
}
