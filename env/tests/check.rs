//! Each check of `check_env` catches the fault it is for: a small correct environment passes
//! every check, and a copy broken in one way fails exactly the check for that way.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use virl_env::check::{self, CheckResult};
use virl_env::{BoxSpace, Env, EnvError, ResetInfo, Routine, Step, StepInfo, check_env};

#[derive(Clone, Copy, Debug, PartialEq)]
enum Fault {
    None,
    ObsBoundsNaN,
    ActionBoundsDegenerate,
    AsymmetricActions,
    StepsBeforeReset,
    ObsOutOfSpace,
    IgnoresSeed,
    NoneRepeatsSeed,
    NondeterministicStep,
    TruncatesAtOnce,
    AcceptsNan,
    AcceptsWrongLength,
    BadActionMovesState,
    UnflaggedClip,
    EndsLate,
    StepsAfterEnd,
}

/// A point on a line, pushed by the action; 20-step horizon.
struct Line {
    fault: Fault,
    obs: BoxSpace,
    act: BoxSpace,
    rng: StdRng,
    x: Option<f64>,
    steps: usize,
    done: bool,
    calls: u64,
}

impl Line {
    fn new(fault: Fault) -> Line {
        let mut obs = BoxSpace::new(vec![-10.0, 0.0], vec![10.0, 100.0], vec!["x".into(), "t".into()]);
        let mut act = BoxSpace::new(vec![-1.0, -1.0], vec![1.0, 1.0], vec!["dx".into(), "unused".into()]);
        match fault {
            Fault::ObsBoundsNaN => obs.high[0] = f64::NAN,
            Fault::ActionBoundsDegenerate => act.high[1] = -1.0,
            Fault::AsymmetricActions => act.low[0] = -0.5,
            _ => {}
        }
        Line { fault, obs, act, rng: StdRng::seed_from_u64(0), x: None, steps: 0, done: false, calls: 0 }
    }

    fn observe(&self) -> Vec<f64> {
        let x = self.x.unwrap_or(0.0);
        if self.fault == Fault::ObsOutOfSpace {
            return vec![x, -1.0];
        }
        vec![x, self.steps as f64]
    }
}

impl Env for Line {
    fn observation_space(&self) -> &BoxSpace {
        &self.obs
    }
    fn action_space(&self) -> &BoxSpace {
        &self.act
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f64>, ResetInfo), EnvError> {
        self.calls += 1;
        match (seed, self.fault) {
            (Some(_), Fault::IgnoresSeed) => self.rng = StdRng::seed_from_u64(self.calls),
            (Some(s), _) => self.rng = StdRng::seed_from_u64(s),
            (None, Fault::NoneRepeatsSeed) => self.rng = StdRng::seed_from_u64(123),
            (None, _) => {}
        }
        let episode_seed = self.rng.next_u64();
        self.x = Some((episode_seed % 1000) as f64 / 200.0 - 2.5);
        self.steps = 0;
        self.done = false;
        Ok((self.observe(), ResetInfo { episode_seed, state_hash: self.state_hash().unwrap_or(0) }))
    }
    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        if self.x.is_none() && self.fault != Fault::StepsBeforeReset {
            return Err(EnvError::ResetNeeded);
        }
        if self.done && self.fault != Fault::StepsAfterEnd {
            return Err(EnvError::EpisodeEnded);
        }
        if self.fault == Fault::BadActionMovesState {
            *self.x.get_or_insert(0.0) += 0.001;
        }
        if action.len() != 2 && self.fault != Fault::AcceptsWrongLength {
            return Err(EnvError::ShapeMismatch { expected: 2, got: action.len() });
        }
        if let Some((index, value)) = action.iter().enumerate().find(|(_, v)| !v.is_finite())
            && self.fault != Fault::AcceptsNan
        {
            return Err(EnvError::InvalidAction { index, value: *value });
        }
        let a = self.act.clip(&action.iter().copied().chain([0.0, 0.0]).take(2).collect::<Vec<_>>());
        let clipped = a[..] != action[..action.len().min(2)] && self.fault != Fault::UnflaggedClip;
        let mut x = self.x.unwrap_or(0.0) + 0.1 * a[0].clamp(-1.0, 1.0);
        if self.fault == Fault::NondeterministicStep {
            x += self.calls as f64 * 1e-9;
        }
        self.x = Some(x.clamp(-10.0, 10.0));
        self.steps += 1;
        let horizon = if self.fault == Fault::EndsLate { 25 } else { 20 };
        let truncated = self.fault == Fault::TruncatesAtOnce || self.steps >= horizon;
        self.done = truncated;
        let info = StepInfo {
            success: false,
            dealt_with: 0,
            objects: 0,
            action_clipped: clipped,
            routine: Routine::Free,
            events: Vec::new(),
            failure: None,
            sim_time: self.steps as f64 * 0.1,
            state_hash: self.state_hash().unwrap_or(0),
            object_of_interest: None,
            regions: Default::default(),
        };
        Ok(Step { obs: self.observe(), reward: -x.abs(), terminated: false, truncated, info })
    }
    fn state_hash(&self) -> Option<u64> {
        self.x.map(|x| x.to_bits() ^ (self.steps as u64).rotate_left(32))
    }
    fn name(&self) -> String {
        format!("line-{:?}", self.fault)
    }
    fn horizon(&self) -> Option<usize> {
        Some(20)
    }
}

const STEPS: usize = 40;

fn run(fault: Fault) -> Vec<CheckResult> {
    check_env(&mut Line::new(fault), STEPS).checks
}

#[test]
fn the_correct_environment_passes_every_check() {
    let checks = run(Fault::None);
    assert!(checks.iter().all(|c| c.passed), "{checks:#?}");
    assert_eq!(checks.len(), 16, "every check ran: {:?}", checks.iter().map(|c| &c.name).collect::<Vec<_>>());
}

#[test]
fn each_fault_fails_its_own_check() {
    let cases = [
        (Fault::ObsBoundsNaN, "observation_space_well_formed"),
        (Fault::ActionBoundsDegenerate, "action_space_well_formed"),
        (Fault::AsymmetricActions, "action_space_symmetric"),
        (Fault::StepsBeforeReset, "step_before_reset_is_error"),
        (Fault::ObsOutOfSpace, "reset_obs_in_space"),
        (Fault::IgnoresSeed, "reset_same_seed_same_obs"),
        (Fault::NoneRepeatsSeed, "reset_none_continues_stream"),
        (Fault::NondeterministicStep, "step_deterministic"),
        (Fault::TruncatesAtOnce, "not_truncated_after_one_step"),
        (Fault::AcceptsNan, "nan_inf_actions_rejected"),
        (Fault::AcceptsWrongLength, "wrong_length_actions_rejected"),
        (Fault::BadActionMovesState, "bad_actions_leave_state_untouched"),
        (Fault::UnflaggedClip, "random_actions_accepted"),
        (Fault::EndsLate, "truncated_exactly_at_horizon"),
        (Fault::StepsAfterEnd, "episode_end_needs_reset"),
    ];
    for (fault, name) in cases {
        let checks = run(fault);
        let c = checks.iter().find(|c| c.name == name).unwrap_or_else(|| panic!("{fault:?}: no check {name}"));
        assert!(!c.passed, "{fault:?} was not caught by {name}: {c:?}");
    }
}

#[test]
fn the_checks_run_alone() {
    // Each check is usable on its own, on a fresh env.
    assert!(check::check_step_before_reset(&mut Line::new(Fault::None)).passed);
    assert!(!check::check_step_before_reset(&mut Line::new(Fault::StepsBeforeReset)).passed);
    let mut e = Line::new(Fault::None);
    let (random, ended) = check::check_random_actions(&mut e, STEPS);
    assert!(random.passed);
    assert_eq!(ended, Some((20, true)));
    assert!(check::check_truncated_at_horizon(&e, STEPS, ended).unwrap().passed);
    assert!(check::check_episode_end_needs_reset(&mut e, ended).unwrap().passed);
    assert!(check::check_truncated_at_horizon(&e, STEPS, Some((19, true))).is_some_and(|c| !c.passed));
}
