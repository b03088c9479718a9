//! The simulated human expert succeeds on every seeded episode, for each subject, with the scene
//! parameters varied.

use virl_env::expert::{HumanExpert, subjects};
use virl_env::{Env, TaskConfig, TaskEnv};
use virl_scenes::{EffectorMode, SceneKind, SceneSpec};

/// Runs one episode; returns (success, steps, a summary for failures).
fn episode(kind: SceneKind, sets: &[String], seed: u64, subject: usize) -> (bool, usize, String) {
    let mut spec = SceneSpec::defaults(kind);
    for s in sets {
        spec.apply_override(s).unwrap();
    }
    let config = TaskConfig { horizon: 900, early_termination: true, ..TaskConfig::default() };
    let mut env = TaskEnv::new(spec, EffectorMode::Hand, config).unwrap();
    let mut expert = HumanExpert::new(subjects()[subject].clone());
    env.reset(Some(seed)).unwrap();
    let mut phases = Vec::new();
    for k in 0..900 {
        let (a, phase) = expert.act(&env);
        if phases.last() != Some(&phase) {
            phases.push(phase);
        }
        let s = env.step(&a).unwrap();
        assert!(!s.info.action_clipped, "the expert's actions stay inside the action space");
        if s.terminated || s.truncated {
            let regions = s.info.regions.clone();
            return (s.info.success, k + 1, format!("regions {regions:?}; phases {phases:?}"));
        }
    }
    (false, 900, format!("did not finish; phases {phases:?}"))
}

#[test]
fn expert_sorts_onions_on_every_seed() {
    for subject in 0..2 {
        let mut failures = Vec::new();
        let mut steps = Vec::new();
        for seed in 0..50u64 {
            let sets = vec![
                format!("objects.count={}", 2 + seed % 3),
                format!("conveyor.speed={}", [0.02, 0.04, 0.06][(seed / 3 % 3) as usize]),
                format!("onions.blemished_fraction={}", [0.0, 0.5, 1.0][(seed / 9 % 3) as usize]),
            ];
            let (ok, n, what) = episode(SceneKind::Onion, &sets, seed, subject);
            steps.push(n);
            if !ok {
                failures.push(format!("seed {seed} {sets:?}: {what}"));
            }
        }
        assert!(failures.is_empty(), "subject {subject}: {} of 50 failed:\n{}", failures.len(), failures.join("\n"));
    }
}

#[test]
fn expert_pours_on_every_seed() {
    for subject in 0..2 {
        let mut failures = Vec::new();
        for seed in 0..50u64 {
            let sets = vec![
                format!("objects.count={}", 1 + seed % 3),
                format!("bottles.red_fraction={}", [0.0, 0.5, 1.0][(seed / 3 % 3) as usize]),
            ];
            let (ok, _, what) = episode(SceneKind::Pour, &sets, seed, subject);
            if !ok {
                failures.push(format!("seed {seed} {sets:?}: {what}"));
            }
        }
        assert!(failures.is_empty(), "subject {subject}: {} of 50 failed:\n{}", failures.len(), failures.join("\n"));
    }
}
