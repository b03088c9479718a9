//! Regression on the tasks in arm mode: the simulated expert's end-effector actions executed
//! through the arm controllers, on seeds the controllers were not tuned on (2000–2005).
//!
//! Symptoms guarded against: an arm that lags behind its targets and winds them up, a release
//! that throws the object out of the bin or tray, an IK that folds the arm against its limits,
//! a gripper driven into a fixture. Baseline: every onion sorted by the mapper (a quick FK
//! network; the IK checks and refines with the true FK) and by the DLS IK, which also pours every
//! bottle right; the mapper puts every
//! bottle in the bin, every episode with at least 95 % of the liquid in the right containers,
//! and takes less time, less jerkiness and a shorter tool path per bottle than RRT-Connect, per
//! step and planning each reach whole (at 0.35 of the limits, as the pipeline). A failure
//! names the controller; replay it with
//! `virl rollout --task onion --controller mapper,dls --episodes 6 --seed 2000 --fk DIR`; the
//! planners planning each reach whole with `--controller rrt-connect --planning subtask`
//! (`--planner-limits moveit` for the robot's MoveIt limits).

use virl_agents::mapper::controller::MapperController;
use virl_agents::mapper::fk::{FkModel, FkTrainConfig, generate, train, write_data};
use virl_agents::mapper::rollout::{ControllerMetrics, rollout};
use virl_agents::nn::device;
use virl_env::fsio::Existing;
use virl_scenes::{SceneKind, SceneSpec};

const SEED: u64 = 2000;
const EPISODES: usize = 6;

fn quick_fk(robot: &str, dir: &std::path::Path) -> FkModel {
    let data = generate(robot, 30_000, 1, |_| {}).unwrap();
    let path = dir.join("data.json");
    write_data(&path, &data, Existing::Replace).unwrap();
    let cfg = FkTrainConfig { max_epochs: 25, patience: 25, ..FkTrainConfig::default() };
    train(&data, &path, &cfg, 0, &dir.join("model"), &device(0), |_, _, _| {}).unwrap().model
}

fn run(kind: SceneKind, controller: Box<dyn virl_env::ArmController + Send>) -> ControllerMetrics {
    rollout(&SceneSpec::defaults(kind), controller, EPISODES, SEED, |_| {}).unwrap()
}

#[test]
fn every_onion_is_sorted_in_arm_mode() {
    let dir = tempfile::tempdir().unwrap();
    let fk = quick_fk("sawyer", dir.path());
    let mapper = run(SceneKind::Onion, Box::new(MapperController::new(fk, None)));
    let dls = run(SceneKind::Onion, Box::new(virl_env::DlsIkController::default()));
    for (name, m) in [("mapper", &mapper), ("dls", &dls)] {
        assert_eq!(m.objects, m.objects_total, "{name}: {m:?}");
        assert_eq!(m.objects_right, m.objects_total, "{name}: {m:?}");
        assert_eq!((m.sorting_success, m.success_rate), (1.0, 1.0), "{name}: {m:?}");
        assert!(m.time_s.mean > 0.0 && m.jerkiness_deg.mean > 0.0 && m.displacement_m.mean > 0.0, "{name}: {m:?}");
    }
}

#[test]
fn the_mapper_pours_right_and_beats_rrt_connect_on_time_jerkiness_and_path() {
    use virl_agents::planning::controller::{Execution, PlannerController, PlannerKind};
    let dir = tempfile::tempdir().unwrap();
    let fk = quick_fk("lbr_iisy", dir.path());
    let m = run(SceneKind::Pour, Box::new(MapperController::new(fk, None)));
    assert_eq!(m.objects_right, m.objects_total, "{m:?}");
    assert_eq!(m.success_rate, 1.0, "{m:?}");
    let liquid = m.liquid_right_fraction.expect("pouring measures the liquid");
    assert!(liquid >= 0.95, "{m:?}");
    // The environments' default controller pours every bottle right too.
    let dls = run(SceneKind::Pour, Box::new(virl_env::DlsIkController::default()));
    assert_eq!(dls.objects_right, dls.objects_total, "dls: {dls:?}");
    let spec = SceneSpec::defaults(SceneKind::Pour);
    let step = run(SceneKind::Pour, Box::new(PlannerController::new(PlannerKind::RrtConnect, &spec, SEED).unwrap()));
    // The paper's set-up: each reach planned whole, at the speed at which the plans pour.
    let whole = run(
        SceneKind::Pour,
        Box::new(
            PlannerController::new(PlannerKind::RrtConnect, &spec, SEED)
                .unwrap()
                .with_execution(Execution::SubTask)
                .with_speed(0.35)
                .unwrap(),
        ),
    );
    for (how, b) in [("per step", &step), ("per sub-task", &whole)] {
        assert!(b.objects >= 1, "{how}: {b:?}");
        for (what, mine, theirs) in [
            ("time", m.time_s.mean, b.time_s.mean),
            ("jerkiness", m.jerkiness_deg.mean, b.jerkiness_deg.mean),
            ("displacement", m.displacement_m.mean, b.displacement_m.mean),
        ] {
            assert!(mine < theirs, "{what}: mapper {mine} vs RRT-Connect {how} {theirs}\n{m:?}\n{b:?}");
        }
    }
}

#[test]
fn rrt_connect_planning_each_reach_whole_sorts_every_onion_faster_than_per_step() {
    use virl_agents::planning::controller::{Execution, PlannerController, PlannerKind, Timing};
    let spec = SceneSpec::defaults(SceneKind::Onion);
    let planner = |e| PlannerController::new(PlannerKind::RrtConnect, &spec, SEED).unwrap().with_execution(e);
    let whole = rollout(&spec, Box::new(planner(Execution::SubTask)), 2, SEED, |_| {}).unwrap();
    let step = rollout(&spec, Box::new(planner(Execution::PerStep)), 2, SEED, |_| {}).unwrap();
    assert_eq!(whole.objects, whole.objects_total, "{whole:?}");
    assert_eq!(whole.success_rate, 1.0, "{whole:?}");
    // Each reach's end planned to at once and followed at the joints' velocity limits, not at
    // the human's pace: less time per onion, a different tool path.
    assert!(whole.time_s.mean < step.time_s.mean, "sub-task {whole:?}\nper step {step:?}");
    assert_ne!(whole.displacement_m.mean, step.displacement_m.mean);
    // Within the Sawyer's MoveIt limits (0.75–1 rad/s, 2 rad/s²) the same plans take longer.
    let moveit =
        rollout(&spec, Box::new(planner(Execution::SubTask).with_timing(Timing::Moveit).unwrap()), 2, SEED, |_| {})
            .unwrap();
    assert!(moveit.time_s.mean > whole.time_s.mean, "MoveIt's limits {moveit:?}\nthe URDF's {whole:?}");
}

#[test]
fn rrt_connect_planning_each_reach_whole_pours_without_knocking_the_other_bottle() {
    // The sub-task plans avoid the bottle not yet taken, keep a bottle with liquid in it
    // upright along the way, and tilt it where the arm got to (it gets there before the hand's
    // pace would), at 0.35 of the iisy's velocity limits, as the pipeline runs it (at full speed
    // the liquid is thrown out on the way). Before, the first carry swept the other bottle 30 cm
    // along the table and knocked it over, and the tilt went 12 cm off the pouring spot.
    use virl_agents::planning::controller::{Execution, PlannerController, PlannerKind};
    use virl_env::{Env, TaskConfig, TaskEnv};
    let spec = SceneSpec::defaults(SceneKind::Pour);
    let planner = PlannerController::new(PlannerKind::RrtConnect, &spec, SEED)
        .unwrap()
        .with_execution(Execution::SubTask)
        .with_speed(0.35)
        .unwrap();
    let config = TaskConfig { early_termination: true, ..TaskConfig::default() };
    let mut env =
        TaskEnv::new(spec, virl_scenes::EffectorMode::Arm, config).unwrap().with_controller(Box::new(planner));
    env.reset(Some(SEED)).unwrap();
    let mut expert = virl_env::expert::HumanExpert::new(virl_env::expert::subjects()[0].clone());
    let start: Vec<_> = {
        let s = env.scene().unwrap();
        (0..s.objects().len()).map(|i| s.object_pose(i).translation.vector).collect()
    };
    let mut taken = vec![false; start.len()];
    let mut pushed = vec![0.0f64; start.len()];
    let end = loop {
        let (a, _) = expert.act(&env);
        env.set_goal(expert.goal());
        let step = env.step(&a).unwrap();
        let s = env.scene().unwrap();
        if let Some(h) = s.held() {
            taken[h] = true;
        }
        for i in 0..start.len() {
            if !taken[i] {
                pushed[i] = pushed[i].max((s.object_pose(i).translation.vector - start[i]).norm());
            }
        }
        if step.terminated || step.truncated {
            break step;
        }
    };
    assert!(pushed.iter().all(|d| *d < 0.02), "bottles moved before they were taken: {pushed:?} m");
    assert_eq!(end.info.dealt_with, end.info.objects, "{:?}", end.info);
    let poured = &env.progress().poured;
    let right = poured.iter().map(|(r, _)| r).sum::<f64>() / poured.len() as f64;
    assert!(right >= 0.9 && poured.iter().all(|(r, _)| *r >= 0.85), "liquid right per bottle: {poured:?}");
}
