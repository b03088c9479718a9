//! The simulated human expert succeeds on every seeded episode, for each subject, with the scene
//! parameters varied. The default tier runs 7 seeds per task and subject that cover every
//! varied value; the slow tier (`--include-ignored`, run by CI) the 50-seed sweeps.

use virl_env::expert::{HumanExpert, subjects};
use virl_env::{Env, TaskConfig, TaskEnv};
use virl_scenes::{EffectorMode, SceneKind, SceneSpec};

/// Runs one episode; returns (success, steps, a summary for failures).
fn episode(kind: SceneKind, sets: &[String], seed: u64, subject: usize) -> (bool, usize, String) {
    let mut spec = SceneSpec::defaults(kind);
    for s in sets {
        spec.apply_override(s).unwrap();
    }
    let horizon = virl_env::demos::DEMO_HORIZON;
    let config = TaskConfig { horizon, early_termination: true, ..TaskConfig::default() };
    let mut env = TaskEnv::new(spec, EffectorMode::Hand, config).unwrap();
    let mut expert = HumanExpert::new(subjects()[subject].clone());
    env.reset(Some(seed)).unwrap();
    let mut phases = Vec::new();
    for k in 0..horizon {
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
    (false, horizon, format!("did not finish; phases {phases:?}"))
}

/// Seeds 0, 4, …, 24: each object count, speed (or colour mix) and blemish ratio at least once.
const QUICK: [u64; 7] = [0, 4, 8, 12, 16, 20, 24];

fn sort_onions(seeds: &[u64]) {
    for subject in 0..2 {
        let mut failures = Vec::new();
        for &seed in seeds {
            let sets = vec![
                format!("objects.count={}", 2 + seed % 3),
                format!("conveyor.speed={}", [0.02, 0.04, 0.06][(seed / 3 % 3) as usize]),
                format!("onions.blemished_fraction={}", [0.0, 0.5, 1.0][(seed / 9 % 3) as usize]),
            ];
            let (ok, _, what) = episode(SceneKind::Onion, &sets, seed, subject);
            if !ok {
                failures.push(format!("seed {seed} {sets:?}: {what}"));
            }
        }
        let n = seeds.len();
        assert!(failures.is_empty(), "subject {subject}: {} of {n} failed:\n{}", failures.len(), failures.join("\n"));
    }
}

fn pour(seeds: &[u64]) {
    for subject in 0..2 {
        let mut failures = Vec::new();
        for &seed in seeds {
            let sets = vec![
                format!("objects.count={}", 1 + seed % 3),
                format!("bottles.red_fraction={}", [0.0, 0.5, 1.0][(seed / 3 % 3) as usize]),
            ];
            let (ok, _, what) = episode(SceneKind::Pour, &sets, seed, subject);
            if !ok {
                failures.push(format!("seed {seed} {sets:?}: {what}"));
            }
        }
        let n = seeds.len();
        assert!(failures.is_empty(), "subject {subject}: {} of {n} failed:\n{}", failures.len(), failures.join("\n"));
    }
}

#[test]
fn expert_sorts_onions_on_varied_seeds() {
    sort_onions(&QUICK);
}

#[test]
fn expert_pours_on_varied_seeds() {
    pour(&QUICK);
}

#[test]
#[ignore = "slow tier (50 seeds per subject): cargo test -- --include-ignored"]
fn expert_sorts_onions_on_every_seed() {
    sort_onions(&(0..50).collect::<Vec<_>>());
}

#[test]
#[ignore = "slow tier (50 seeds per subject): cargo test -- --include-ignored"]
fn expert_pours_on_every_seed() {
    pour(&(0..50).collect::<Vec<_>>());
}
