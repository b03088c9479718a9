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

/// The pouring arm at home, the TCP target `offset` from its tool there (the tool as at home),
/// and that target's IK solution.
struct PourMotion {
    scene: virl_scenes::Scene,
    spec: virl_scenes::SceneSpec,
    robot: virl_robots::Robot,
    world_from_root: nalgebra::Isometry3<f64>,
    tcp_link: usize,
    home: Vec<f64>,
    target: virl_env::controller::TcpTarget,
    goal: Vec<f64>,
}

impl PourMotion {
    fn new(offset: nalgebra::Vector3<f64>) -> PourMotion {
        use virl_scenes::{EffectorMode, Scene, SceneKind, SceneSpec};
        let spec = SceneSpec::defaults(SceneKind::Pour);
        let scene = Scene::new(&spec, 0, EffectorMode::Arm).unwrap();
        let arm = scene.arm().unwrap();
        let (robot, world_from_root) = (arm.robot.clone(), arm.world_from_root);
        let tcp_link = robot.link_index(arm.which.tcp_link()).unwrap();
        let home = spec.arm().home_q();
        let tcp = scene.tcp_pose();
        let target = virl_env::controller::TcpTarget {
            position: tcp.translation.vector + offset,
            orientation: virl_robots::Orientation::Full(tcp.rotation),
            last_joint_offset: 0.0,
        };
        let options = virl_env::DlsIkController::default().options;
        let ik = virl_env::controller::tcp_ik(&robot, tcp_link, &world_from_root, &target, &home, &options).unwrap();
        assert!(ik.converged);
        PourMotion { scene, spec, robot, world_from_root, tcp_link, home, target, goal: ik.q }
    }

    fn tcp_at(&self, q: &[f64]) -> nalgebra::Isometry3<f64> {
        self.world_from_root * self.robot.link_poses_unchecked(q)[self.tcp_link]
    }

    /// Bottle `i`'s bounding cylinder standing upright at `at`.
    fn upright(&self, i: usize, at: nalgebra::Vector3<f64>) -> virl_scenes::collision::Obstacle {
        let o = self.scene.obstacle(i);
        let pose = nalgebra::Isometry3::from_parts(nalgebra::Translation3::from(at), o.pose.rotation);
        virl_scenes::collision::Obstacle { pose, ..o }
    }

    /// The commands of a sub-task planner given `objects`, and its counters.
    fn drive(
        &self,
        objects: &[virl_env::controller::SceneObject],
        steps: usize,
    ) -> (Vec<Vec<f64>>, virl_agents::planning::controller::PlannerCounters) {
        use virl_agents::planning::controller::{Execution, PlannerController, PlannerKind};
        use virl_env::controller::ArmController;
        let mut planner =
            PlannerController::new(PlannerKind::RrtConnect, &self.spec, 3).unwrap().with_execution(Execution::SubTask);
        planner.set_goal(Some(self.target));
        planner.set_objects(objects);
        let mut q = self.home.clone();
        let mut out = vec![q.clone()];
        for _ in 0..steps {
            q = planner.joint_command(&self.robot, self.tcp_link, &self.world_from_root, &q, &self.target).unwrap();
            out.push(q.clone());
        }
        (out, planner.counters)
    }
}

/// Every state on the straight lines between consecutive commands, 20 to a line.
fn densely(commands: &[Vec<f64>]) -> Vec<Vec<f64>> {
    commands
        .windows(2)
        .flat_map(|w| {
            (0..=20).map(move |k| w[0].iter().zip(&w[1]).map(|(a, b)| a + (b - a) * k as f64 / 20.0).collect())
        })
        .collect()
}

#[test]
fn a_sub_task_plan_goes_round_an_object_in_its_way() {
    use virl_env::controller::SceneObject;
    use virl_scenes::collision::ArmCollisionChecker;
    let m = PourMotion::new(nalgebra::Vector3::new(0.0, 0.35, 0.0));
    let mid: Vec<f64> = m.home.iter().zip(&m.goal).map(|(a, b)| (a + b) / 2.0).collect();
    let mut check = ArmCollisionChecker::for_scene(&m.scene, 0.001);
    // A bottle where a link of the arm is half-way along the straight joint motion (the first
    // from the tool that blocks it there and not at its ends).
    let in_the_way = ["link_6", "link_5", "link_4", "link_3"]
        .iter()
        .map(|l| {
            let at = m.world_from_root * m.robot.link_poses_unchecked(&mid)[m.robot.link_index(l).unwrap()];
            m.upright(1, at.translation.vector)
        })
        .find(|o| {
            check.set_obstacles(vec![o.clone()]);
            check.is_free(&m.home) && check.is_free(&m.goal) && !check.is_free(&mid)
        })
        .expect("a link half-way to block");
    let other = SceneObject {
        obstacle: in_the_way,
        held: false,
        tcp_from_object: None,
        holds_liquid: true,
        of_interest: false,
    };
    let (commands, counters) = m.drive(&[other], 150);
    assert!(counters.subtask_plans == 1 && counters.subtask_failed == 0, "{counters:?}");
    // Every command is a point of the planned path, clear of the bottle (the planner keeps
    // 1 cm; the straight line between two commands may cut a corner of the path).
    for p in &commands {
        assert!(check.is_free(p), "touches the other bottle at {p:?}");
    }
    let off = (m.tcp_at(commands.last().unwrap()).translation.vector - m.target.position).norm();
    assert!(off < 0.01, "the tool ends {off} m from the goal");
}

#[test]
fn a_sub_task_plan_keeps_a_bottle_with_liquid_upright() {
    use virl_env::controller::SceneObject;
    let m = PourMotion::new(nalgebra::Vector3::new(-0.05, 0.35, -0.1));
    let tcp = m.tcp_at(&m.home);
    let held = m.upright(0, tcp.translation.vector);
    let tcp_from_object = tcp.inverse() * held.pose;
    let lean = |q: &[f64]| {
        let up = (m.tcp_at(q) * tcp_from_object).rotation * nalgebra::Vector3::y();
        up.z.clamp(-1.0, 1.0).acos()
    };
    let bottle = |holds_liquid| SceneObject {
        obstacle: held.clone(),
        held: true,
        tcp_from_object: Some(tcp_from_object),
        holds_liquid,
        of_interest: true,
    };
    // The straight joint motion leans the bottle on the way; an empty one may be carried so.
    let straight = densely(&[m.home.clone(), m.goal.clone()]);
    let most = straight.iter().map(|q| lean(q)).fold(0.0, f64::max);
    assert!(most > 0.2, "the straight motion leans it {most} rad at most");
    let (empty, _) = m.drive(&[bottle(false)], 150);
    assert!(densely(&empty).iter().any(|q| lean(q) > 0.2));
    // With liquid in it: upright within 0.1 rad at the states the planner checks (the straight
    // line between two commands, 100 ms apart along the path, may cut a corner of it).
    let (full, counters) = m.drive(&[bottle(true)], 150);
    assert!(counters.subtask_plans == 1 && counters.subtask_failed == 0, "{counters:?}");
    for q in densely(&full) {
        assert!(lean(&q) < 0.15, "leans the bottle by {:.3} rad at {q:?}", lean(&q));
    }
    let off = (m.tcp_at(full.last().unwrap()).translation.vector - m.target.position).norm();
    assert!(off < 0.01, "the tool ends {off} m from the goal");
}
