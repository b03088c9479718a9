//! The task environments pass the env checker in both modes, and the rules do what they say.

use virl_env::{Env, Label, Observation, TaskConfig, TaskEnv, check_env};
use virl_scenes::{EffectorMode, SceneKind, SceneSpec};

fn env(kind: SceneKind, mode: EffectorMode, horizon: usize) -> TaskEnv {
    let config = TaskConfig { horizon, ..TaskConfig::default() };
    TaskEnv::new(SceneSpec::defaults(kind), mode, config).unwrap()
}

#[test]
fn check_env_passes_for_both_tasks_in_both_modes() {
    for kind in SceneKind::ALL {
        for mode in [EffectorMode::Hand, EffectorMode::Arm] {
            let mut e = env(kind, mode, 40);
            let report = check_env(&mut e, 45);
            let failed: Vec<_> = report.checks.iter().filter(|c| !c.passed).collect();
            assert!(report.passed, "{}: failed checks {failed:#?}", report.env);
            let names: Vec<&str> = report.checks.iter().map(|c| c.name.as_str()).collect();
            assert_eq!(
                names,
                [
                    "observation_space_well_formed",
                    "action_space_well_formed",
                    "action_space_symmetric",
                    "step_before_reset_is_error",
                    "reset_obs_in_space",
                    "reset_same_seed_same_obs",
                    "reset_none_continues_stream",
                    "reset_other_seed_other_episode",
                    "step_deterministic",
                    "not_truncated_after_one_step",
                    "nan_inf_actions_rejected",
                    "wrong_length_actions_rejected",
                    "bad_actions_leave_state_untouched",
                    "random_actions_accepted",
                    "truncated_exactly_at_horizon",
                    "episode_end_needs_reset",
                ],
                "every check ran on {}",
                report.env
            );
        }
    }
}

/// Moves the hand towards `goal` with actions bounded by the action space; returns the steps.
fn go_to(e: &mut TaskEnv, goal: [f64; 3], max_steps: usize) -> Vec<virl_env::Step> {
    let mut out = Vec::new();
    for _ in 0..max_steps {
        let tcp = e.scene().unwrap().tcp_pose().translation.vector;
        let d = [goal[0] - tcp.x, goal[1] - tcp.y, goal[2] - tcp.z];
        if d.iter().map(|v| v * v).sum::<f64>().sqrt() < 0.01 {
            break;
        }
        let a: Vec<f64> = d.iter().map(|v| v.clamp(-0.05, 0.05)).collect();
        out.push(e.step(&a).unwrap());
    }
    out
}

#[test]
fn hand_mode_grasp_inspect_and_sort_an_onion() {
    let mut spec = SceneSpec::defaults(SceneKind::Onion);
    spec.apply_override("conveyor.speed=0").unwrap();
    spec.apply_override("onions.blemished_fraction=0").unwrap();
    let mut e = TaskEnv::new(spec, EffectorMode::Hand, TaskConfig::default()).unwrap();
    let (obs, _) = e.reset(Some(3)).unwrap();
    let obs = Observation::from_slice(SceneKind::Onion, &obs).unwrap();
    let onion = obs.object.expect("an object of interest exists");
    assert_eq!(obs.label, Label::Unknown, "an unblemished onion's label is unknown before inspection");
    let onion = [onion.x, onion.y, onion.z];
    go_to(&mut e, [onion[0], onion[1], onion[2] + 0.1], 40);
    let steps = go_to(&mut e, onion, 20);
    assert!(steps.iter().any(|s| s.info.events.iter().any(|ev| ev.starts_with("grasp"))), "no grasp event");
    assert!(e.scene().unwrap().held().is_some());
    // To the inspection point: the onion is turned, then its label is known.
    let p = e.inspection_point().unwrap();
    go_to(&mut e, [onion[0], onion[1], onion[2] + 0.2], 10);
    go_to(&mut e, [p.x, p.y, p.z], 40);
    let mut last = None;
    for _ in 0..12 {
        last = Some(e.step(&[0.0, 0.0, 0.0]).unwrap());
    }
    let last = last.unwrap();
    let seen = Observation::from_slice(SceneKind::Onion, &last.obs).unwrap();
    assert_eq!(seen.label, Label::Unblemished, "after inspection the onion is known unblemished: {seen:?}");
    // Into the good zone: released, rewarded +1.
    let good = *e.scene().unwrap().region_box(virl_scenes::Region::GoodZone).unwrap();
    let c = good.center();
    go_to(&mut e, [c.x, c.y, good.min.z + 0.25], 40);
    let steps = go_to(&mut e, [c.x, c.y, good.min.z + 0.06], 20);
    let mut reward: f64 = steps.iter().map(|s| s.reward).sum();
    for _ in 0..15 {
        reward += e.step(&[0.0, 0.0, 0.0]).unwrap().reward;
    }
    assert_eq!(reward, 1.0, "one onion in the right place");
}

#[test]
fn an_onion_over_the_bins_wall_is_not_let_go_until_it_is_over_the_bin() {
    let mut spec = SceneSpec::defaults(SceneKind::Onion);
    spec.apply_override("conveyor.speed=0").unwrap();
    let mut e = TaskEnv::new(spec, EffectorMode::Hand, TaskConfig::default()).unwrap();
    let (obs, _) = e.reset(Some(3)).unwrap();
    let onion = Observation::from_slice(SceneKind::Onion, &obs).unwrap().object.expect("an object of interest");
    // Grasped 3 cm on its -y side, so that it hangs 3 cm beside the TCP towards +y.
    let at = [onion.x, onion.y - 0.03, onion.z];
    go_to(&mut e, [at[0], at[1], at[2] + 0.1], 40);
    go_to(&mut e, at, 20);
    let h = e.scene().unwrap().held().expect("grasped");
    go_to(&mut e, [at[0], at[1], at[2] + 0.25], 20);
    let bin = *e.scene().unwrap().region_box(virl_scenes::Region::Bin).unwrap();
    let c = bin.center();
    let released =
        |steps: &[virl_env::Step]| steps.iter().any(|s| s.info.events.iter().any(|ev| ev.starts_with("release")));
    // The TCP 1 cm inside the wall nearest the belt, the onion over the wall: held on.
    let mut steps = go_to(&mut e, [c.x, bin.max.y - 0.01, bin.max.z + 0.2], 60);
    for _ in 0..5 {
        steps.push(e.step(&[0.0, 0.0, 0.0]).unwrap());
    }
    let onion_y = e.scene().unwrap().object_pose(h).translation.vector.y;
    assert!(onion_y > bin.max.y, "the onion is over the wall: y {onion_y:.3} against the bin's {:.3}", bin.max.y);
    assert!(!released(&steps) && e.scene().unwrap().held() == Some(h), "let go over the wall");
    // Further in, over the bin: let go.
    let mut steps = go_to(&mut e, [c.x, c.y, bin.max.z + 0.2], 40);
    for _ in 0..5 {
        steps.push(e.step(&[0.0, 0.0, 0.0]).unwrap());
    }
    assert!(released(&steps) && e.scene().unwrap().held().is_none(), "not let go over the bin");
}

#[test]
fn fixed_horizon_truncates_at_the_horizon() {
    let mut e = env(SceneKind::Pour, EffectorMode::Hand, 5);
    e.reset(Some(1)).unwrap();
    for k in 0..5 {
        let s = e.step(&[0.0, 0.0, 0.0]).unwrap();
        assert!(!s.terminated);
        assert_eq!(s.truncated, k == 4);
    }
    assert!(matches!(e.step(&[0.0; 3]), Err(virl_env::EnvError::EpisodeEnded)));
}

#[test]
fn arm_settle_makes_a_step_last_until_the_arm_has_done_the_motion_commanded() {
    let arm = |settle: usize| {
        let config = TaskConfig { arm_settle: settle, ..TaskConfig::default() };
        let mut e = TaskEnv::new(SceneSpec::defaults(SceneKind::Onion), EffectorMode::Arm, config).unwrap();
        e.reset(Some(0)).unwrap();
        e
    };
    let (mut plain, mut settled) = (arm(0), arm(10));
    // A still arm: one period either way.
    for e in [&mut plain, &mut settled] {
        let s = e.step(&[0.0, 0.0, 0.0]).unwrap();
        assert_eq!(e.last_step_samples().len(), 1);
        assert!((s.info.sim_time - 0.1).abs() < 1e-6, "a still arm's step lasts one period: {}", s.info.sim_time);
    }
    // 14 cm in one step is more than the joints' velocity limits allow in 100 ms.
    let a = [0.1, -0.1, 0.0];
    let (p, s) = (plain.step(&a).unwrap(), settled.step(&a).unwrap());
    assert_eq!(plain.last_step_samples().len(), 1);
    assert!((p.info.sim_time - 0.2).abs() < 1e-6);
    let n = settled.last_step_samples().len();
    let waited = s.info.sim_time - 0.2;
    assert!(waited > 0.005 && waited <= 1.0 + 1e-6, "the settled step waited for the arm: {waited:.3} s more");
    // Sampled on the 100 ms grid from the episode's start: two steps of 0.1 s and the wait.
    assert_eq!(n, ((s.info.sim_time + 1e-6) / 0.1).floor() as usize - 1, "samples after {} s", s.info.sim_time);
    let off = |e: &TaskEnv| (e.setpoint() - e.scene().unwrap().tcp_pose().translation.vector).norm();
    assert!(off(&settled) < 0.02, "the settled arm is at its set-point: {:.3} m off", off(&settled));
    assert!(
        off(&plain) > off(&settled) + 0.02,
        "the plain arm lags: {:.3} against {:.3} m",
        off(&plain),
        off(&settled)
    );
    assert_eq!(settled.scene().unwrap().arm_command_reached(), Some(true));
    // The next step starts off the grid and samples where it crosses it.
    settled.step(&[0.0, 0.0, 0.0]).unwrap();
    let t = settled.scene().unwrap().time();
    let crossed = ((t + 1e-6) / 0.1).floor() as usize - ((s.info.sim_time + 1e-6) / 0.1).floor() as usize;
    assert_eq!(settled.last_step_samples().len(), crossed);
    // Hand mode never waits, and a setting beyond 100 periods is refused.
    let mut hand = TaskEnv::new(
        SceneSpec::defaults(SceneKind::Onion),
        EffectorMode::Hand,
        TaskConfig { arm_settle: 10, ..TaskConfig::default() },
    )
    .unwrap();
    hand.reset(Some(0)).unwrap();
    hand.step(&a).unwrap();
    assert_eq!(hand.last_step_samples().len(), 1);
    let err = TaskEnv::new(
        SceneSpec::defaults(SceneKind::Onion),
        EffectorMode::Arm,
        TaskConfig { arm_settle: 101, ..TaskConfig::default() },
    )
    .err()
    .expect("refused");
    assert!(err.to_string().contains("arm_settle 101"), "{err}");
}
