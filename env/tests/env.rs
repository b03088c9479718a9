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
