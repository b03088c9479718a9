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

#[test]
fn an_object_set_as_an_obstacle_blocks_the_arm_and_a_carried_bottle_is_kept_upright() {
    use nalgebra::{Isometry3, Translation3};
    use virl_scenes::collision::Attached;
    let spec = SceneSpec::defaults(SceneKind::Pour);
    let scene = Scene::new(&spec, 0, EffectorMode::Arm).unwrap();
    let mut c = ArmCollisionChecker::for_scene(&scene, 0.01);
    let home = spec.arm().home_q();
    assert!(c.is_free(&home));
    // The first bottle moved to where the forearm is: the home collides with it, named.
    let tcp = scene.tcp_pose();
    let mut bottle = scene.obstacle(0);
    assert_eq!(bottle.name, "bottle_0");
    let forearm = c.robot().link_index("link_4").unwrap();
    let at = virl_scenes::robot_root_pose(&spec) * c.robot().link_poses_unchecked(&home)[forearm];
    bottle.pose = Isometry3::from_parts(Translation3::from(at.translation.vector), bottle.pose.rotation);
    c.set_obstacles(vec![bottle.clone()]);
    assert!(!c.is_free(&home));
    assert!(c.min_distance_brute_force(&home) < c.margin());
    assert_eq!(c.closest(&home).unwrap().other, "bottle_0");
    c.set_obstacles(Vec::new());
    assert!(c.is_free(&home));
    // Carried upright at the tool: free; the last joint turned half a radian about the level
    // tool's axis leans it by as much, beyond a 0.1 rad constraint, and within none.
    let tcp_link = c.robot().link_index(scene.arm().unwrap().which.tcp_link()).unwrap();
    let upright = Isometry3::from_parts(Translation3::from(tcp.translation.vector), bottle.pose.rotation);
    let carried = virl_scenes::collision::Obstacle { pose: tcp.inverse() * upright, ..bottle };
    let attach = |max_lean| Some(Attached { link: tcp_link, obstacle: carried.clone(), max_lean });
    let mut turned = home.clone();
    *turned.last_mut().unwrap() += 0.5;
    c.set_attached(attach(Some(0.1)));
    assert!(c.is_free(&home));
    assert!(!c.is_free(&turned));
    c.set_attached(attach(None));
    assert!(c.is_free(&turned));
    // A carried object is tested against the obstacles: the second bottle just below the one
    // carried, clear of the arm itself.
    let hz = scene.objects()[1].half_extents[2];
    let mut other = scene.obstacle(1);
    other.pose = Isometry3::from_parts(
        Translation3::from(tcp.translation.vector - nalgebra::Vector3::new(0.0, 0.0, 1.5 * hz)),
        other.pose.rotation,
    );
    c.set_obstacles(vec![other]);
    c.set_attached(None);
    assert!(c.is_free(&home));
    c.set_attached(attach(None));
    assert!(!c.is_free(&home));
}
