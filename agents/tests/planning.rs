//! RRT and RRT-Connect: paths are valid end to end (checked independently of the planner),
//! seeded runs repeat, narrow passages are solved, unsolvable queries stop cleanly.

use std::time::Duration;

use virl_agents::planning::chain::{ChainProblemSpec, Query};
use virl_agents::planning::{
    JointSpace, PlanError, PlanOutcome, PlannerConfig, StateValidity, StopReason, distance, path_length, rrt,
    rrt_connect, simplify, time_parameterize,
};

/// A 2-D box world: the unit square with a wall at x = 0.5 that has a gap of `gap` around y = 0.5.
struct Wall {
    gap: f64,
    /// A closed square around (0.85, 0.5) that makes the goal region unreachable.
    enclose_goal: bool,
}

impl StateValidity for Wall {
    fn dof(&self) -> usize {
        2
    }
    fn is_valid(&self, q: &[f64]) -> bool {
        let (x, y) = (q[0], q[1]);
        let in_wall = (x - 0.5).abs() < 0.02 && (y - 0.5).abs() > self.gap / 2.0;
        let in_cage = self.enclose_goal
            && (x - 0.85).abs() <= 0.1
            && (y - 0.5).abs() <= 0.1
            && ((x - 0.85).abs() >= 0.08 || (y - 0.5).abs() >= 0.08);
        !in_wall && !in_cage
    }
}

/// Independent check at the stated resolution: each segment split into ceil(length / step) equal
/// parts, every end point of a part checked, in order (the planner checks the same points in
/// bisection order, through its own code).
fn valid_at_resolution(checker: &impl StateValidity, path: &[Vec<f64>], step: f64) -> bool {
    checker.is_valid(&path[0])
        && path.windows(2).all(|w| {
            let n = ((distance(&w[0], &w[1]) / step).ceil() as usize).max(1);
            (1..=n).all(|k| {
                let t = k as f64 / n as f64;
                let q: Vec<f64> = w[0].iter().zip(&w[1]).map(|(a, b)| a + (b - a) * t).collect();
                checker.is_valid(&q)
            })
        })
}

/// Independent check: every point along every segment, sampled at a quarter of the planner's step.
fn densely_valid(checker: &impl StateValidity, path: &[Vec<f64>], step: f64) -> bool {
    path.windows(2).all(|w| {
        let n = ((distance(&w[0], &w[1]) / (step / 4.0)).ceil() as usize).max(1);
        (0..=n).all(|k| {
            let t = k as f64 / n as f64;
            let q: Vec<f64> = w[0].iter().zip(&w[1]).map(|(a, b)| a + (b - a) * t).collect();
            checker.is_valid(&q)
        })
    })
}

fn unit_square() -> JointSpace {
    JointSpace::new(vec![0.0, 0.0], vec![1.0, 1.0]).unwrap()
}

#[test]
fn rrt_connect_threads_a_narrow_passage() {
    let checker = Wall { gap: 0.03, enclose_goal: false };
    let space = unit_square();
    let cfg = PlannerConfig { resolution: 0.002, time_limit: Duration::from_secs(5), ..PlannerConfig::default() };
    let (start, goal) = (vec![0.1, 0.1], vec![0.9, 0.9]);
    for planner in [rrt_connect, rrt] {
        let out = planner(&space, &checker, &start, &goal, &cfg).unwrap();
        let path = out.path().expect("solved").to_vec();
        assert_eq!(path.first().unwrap(), &start);
        assert_eq!(path.last().unwrap(), &goal);
        assert!(densely_valid(&checker, &path, cfg.resolution * space.extent()));
        // It went through the gap.
        assert!(path.windows(2).any(|w| (w[0][0] - 0.5) * (w[1][0] - 0.5) <= 0.0));
    }
}

#[test]
fn same_seed_same_path() {
    let checker = Wall { gap: 0.1, enclose_goal: false };
    let space = unit_square();
    let cfg = PlannerConfig { resolution: 0.005, seed: 42, ..PlannerConfig::default() };
    let a = rrt_connect(&space, &checker, &[0.1, 0.2], &[0.9, 0.7], &cfg).unwrap();
    let b = rrt_connect(&space, &checker, &[0.1, 0.2], &[0.9, 0.7], &cfg).unwrap();
    assert_eq!(a.path(), b.path());
    let c =
        rrt_connect(&space, &checker, &[0.1, 0.2], &[0.9, 0.7], &PlannerConfig { seed: 43, ..cfg.clone() }).unwrap();
    assert_ne!(a.path(), c.path());
    let d = rrt(&space, &checker, &[0.1, 0.2], &[0.9, 0.7], &cfg).unwrap();
    let e = rrt(&space, &checker, &[0.1, 0.2], &[0.9, 0.7], &cfg).unwrap();
    assert_eq!(d.path(), e.path());
}

#[test]
fn unsolvable_queries_stop_within_their_limit() {
    let checker = Wall { gap: 0.1, enclose_goal: true };
    let space = unit_square();
    let cfg = PlannerConfig { resolution: 0.002, time_limit: Duration::from_millis(300), ..PlannerConfig::default() };
    for planner in [rrt_connect, rrt] {
        let t = std::time::Instant::now();
        let out = planner(&space, &checker, &[0.1, 0.1], &[0.85, 0.5], &cfg).unwrap();
        assert!(t.elapsed() < Duration::from_secs(2), "a 0.3 s limit took {:?}", t.elapsed());
        assert!(matches!(out, PlanOutcome::NoSolution { reason: StopReason::TimeLimit, .. }), "{out:?}");
    }
    let capped = PlannerConfig { max_iterations: 200, ..cfg };
    let out = rrt(&space, &checker, &[0.1, 0.1], &[0.85, 0.5], &capped).unwrap();
    assert!(matches!(out, PlanOutcome::NoSolution { reason: StopReason::IterationLimit, .. }));
}

#[test]
fn invalid_start_or_goal_is_named() {
    let checker = Wall { gap: 0.1, enclose_goal: false };
    let space = unit_square();
    let cfg = PlannerConfig::default();
    let e = rrt_connect(&space, &checker, &[0.5, 0.9], &[0.9, 0.9], &cfg).unwrap_err();
    assert!(matches!(e, PlanError::InvalidStart { .. }) && e.to_string().contains("start"), "{e}");
    let e = rrt(&space, &checker, &[0.1, 0.1], &[1.5, 0.9], &cfg).unwrap_err();
    assert!(matches!(e, PlanError::InvalidGoal { .. }) && e.to_string().contains("outside the joint limits"), "{e}");
    let e = rrt(&space, &checker, &[0.1, f64::NAN], &[0.9, 0.9], &cfg).unwrap_err();
    assert!(matches!(e, PlanError::InvalidStart { .. }));
    let e = rrt(&space, &checker, &[0.1, 0.1, 0.1], &[0.9, 0.9], &cfg).unwrap_err();
    assert!(matches!(e, PlanError::InvalidStart { .. }));
}

/// The 7-joint chain-of-spheres model, written to a problem file and read back.
fn chain_problem(dir: &std::path::Path) -> std::path::PathBuf {
    let spec = ChainProblemSpec {
        note: "test problem".into(),
        joint_low: vec![-3.0503, -3.8095, -3.0426, -3.0439, -2.9761, -2.9761, -4.7124],
        joint_high: vec![3.0503, 2.2736, 3.0426, 3.0439, 2.9761, 2.9761, 4.7124],
        axes: ["z", "y", "x", "y", "x", "y", "x"].map(String::from).to_vec(),
        offsets: vec![
            [0.0, 0.0, 0.317],
            [0.081, 0.05, 0.0],
            [0.4, -0.05, 0.0],
            [0.0; 3],
            [0.4, 0.0, 0.0],
            [0.0; 3],
            [0.17, 0.0, 0.0],
        ],
        sphere_radius: 0.05,
        points_per_link: 3,
        boxes_center_halfextent: vec![
            [0.65, 0.0, 0.15, 0.2, 0.6, 0.15],
            [0.0, 0.55, 0.5, 0.1, 0.1, 0.5],
            [0.0, -0.55, 0.5, 0.1, 0.1, 0.5],
            [0.45, 0.0, 1.05, 0.25, 0.45, 0.03],
        ],
        seed: 0,
        queries: vec![],
    };
    let checker = spec.checker().unwrap();
    // Queries like the anchor's: both ends free, the straight segment between them blocked.
    let mut rng = <rand::rngs::StdRng as rand::SeedableRng>::seed_from_u64(5);
    let mut queries = Vec::new();
    let sample = |rng: &mut rand::rngs::StdRng| -> Vec<f64> {
        spec.joint_low.iter().zip(&spec.joint_high).map(|(l, h)| rand::RngExt::random_range(rng, *l..=*h)).collect()
    };
    while queries.len() < 6 {
        let (a, b) = (sample(&mut rng), sample(&mut rng));
        if checker.is_valid(&a) && checker.is_valid(&b) && !virl_agents::planning::motion_valid(&checker, &a, &b, 0.05)
        {
            queries.push(Query { start: a, goal: b });
        }
    }
    let path = dir.join("problem.json");
    std::fs::write(&path, serde_json::to_string(&ChainProblemSpec { queries, ..spec }).unwrap()).unwrap();
    path
}

#[test]
fn chain_queries_give_valid_paths_and_simplify_shorter() {
    let dir = tempfile::tempdir().unwrap();
    let (spec, checker) = ChainProblemSpec::from_file(&chain_problem(dir.path())).unwrap();
    let space = checker.space.clone();
    let cfg = PlannerConfig::default();
    let step = cfg.resolution * space.extent();
    for q in &spec.queries {
        for planner in [rrt_connect, rrt] {
            let out = planner(&space, &checker, &q.start, &q.goal, &cfg).unwrap();
            let path = out.path().expect("solved within 10 s").to_vec();
            assert_eq!(path.first().unwrap(), &q.start);
            assert_eq!(path.last().unwrap(), &q.goal);
            assert!(valid_at_resolution(&checker, &path, step));
            let simple = simplify(&checker, &path, step, 1, Duration::from_secs(1));
            assert_eq!(simple.first(), path.first());
            assert_eq!(simple.last(), path.last());
            assert!(valid_at_resolution(&checker, &simple, step));
            assert!(path_length(&simple) <= path_length(&path) + 1e-9);
            let t = time_parameterize(&simple, &[1.74, 1.328, 1.957, 1.957, 3.485, 3.485, 4.545]);
            assert_eq!(t[0], 0.0);
            assert!(t.windows(2).all(|w| w[1] >= w[0]));
        }
    }
}

#[test]
fn chain_checker_matches_brute_force_clearance() {
    let dir = tempfile::tempdir().unwrap();
    let (_, checker) = ChainProblemSpec::from_file(&chain_problem(dir.path())).unwrap();
    let space = checker.space.clone();
    let mut rng = <rand::rngs::StdRng as rand::SeedableRng>::seed_from_u64(9);
    let mut free = 0;
    for _ in 0..2000 {
        let q: Vec<f64> =
            space.low.iter().zip(&space.high).map(|(l, h)| rand::RngExt::random_range(&mut rng, *l..=*h)).collect();
        let valid = checker.is_valid(&q);
        let clearance = checker.clearance(&q);
        assert_eq!(valid, clearance >= 0.0, "q {q:?}: valid {valid}, clearance {clearance}");
        free += valid as usize;
    }
    // The model's free space is a sizeable share of the box, neither empty nor everything.
    assert!((200..1800).contains(&free), "{free} of 2000 free");
}

#[test]
fn malformed_problem_files_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.json");
    std::fs::write(&p, "{\"joint_low\": [0]}").unwrap();
    let e = format!("{:#}", ChainProblemSpec::from_file(&p).unwrap_err());
    assert!(e.contains("bad.json"), "{e}");
    let good = std::fs::read_to_string(chain_problem(dir.path())).unwrap();
    std::fs::write(&p, good.replace("\"z\"", "\"w\"")).unwrap();
    let e = format!("{:#}", ChainProblemSpec::from_file(&p).unwrap_err());
    assert!(e.contains("bad.json") && e.contains("axes[0]"), "{e}");
}

#[test]
fn rrt_connect_plans_the_sawyer_around_the_onion_line() {
    use virl_scenes::collision::ArmCollisionChecker;
    use virl_scenes::{EffectorMode, Scene, SceneKind, SceneSpec};
    for kind in SceneKind::ALL {
        let scene = Scene::new(&SceneSpec::defaults(kind), 0, EffectorMode::Hand).unwrap();
        let checker = ArmCollisionChecker::for_scene(&scene, 0.01);
        let space = virl_agents::planning::robot_joint_space(checker.robot()).unwrap();
        let start = SceneSpec::defaults(kind).arm().home_q();
        // Goal: the first joint swung round by 1.5 rad (to the bin side), the rest as at home.
        let mut goal = start.clone();
        goal[0] += 1.5;
        assert!(checker.is_free(&goal));
        let cfg = PlannerConfig { resolution: 0.005, ..PlannerConfig::default() };
        let out = rrt_connect(&space, &checker, &start, &goal, &cfg).unwrap();
        let path = out.path().expect("solved").to_vec();
        assert_eq!(path.first().unwrap(), &start);
        assert_eq!(path.last().unwrap(), &goal);
        assert!(valid_at_resolution(&checker, &path, cfg.resolution * space.extent()));
    }
}

#[test]
fn the_planning_baselines_drive_the_arm_reproducibly() {
    use virl_agents::mapper::rollout::rollout;
    use virl_agents::planning::controller::{PlannerController, PlannerKind};
    use virl_scenes::{SceneKind, SceneSpec};
    let spec = SceneSpec::defaults(SceneKind::Onion);
    for kind in [PlannerKind::Rrt, PlannerKind::RrtConnect] {
        let run =
            || rollout(&spec, Box::new(PlannerController::new(kind, &spec, 1).unwrap()), 1, 1000, |_| {}).unwrap();
        let (a, b) = (run(), run());
        assert_eq!(format!("{a:?}"), format!("{b:?}"), "{}: same seed, same rollout", kind.name());
        assert_eq!(a.objects, 4, "{}: {a:?}", kind.name());
        assert!(a.time_s.mean > 0.0 && a.jerkiness_deg.mean > 0.0, "{a:?}");
    }
    // A planner built for the onion line refuses the pouring arm.
    let pour = SceneSpec::defaults(SceneKind::Pour);
    let e = rollout(&pour, Box::new(PlannerController::new(PlannerKind::Rrt, &spec, 1).unwrap()), 1, 0, |_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("sawyer") && e.contains("lbr_iisy"), "{e}");
}
