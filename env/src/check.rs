//! `check_env`: the checks of Gymnasium's `utils.env_checker.check_env`, for Rust environments,
//! plus what a Rust API adds (bad actions are errors that leave the state alone).
//!
//! Gymnasium's type checks become shape, range and finiteness checks; its "approximately equal"
//! determinism checks become bit-for-bit checks.

use rand::SeedableRng;
use rand::rngs::StdRng;
use serde::Serialize;

use crate::{Env, EnvError};

/// One check's outcome.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CheckResult {
    /// Check name.
    pub name: String,
    /// Whether it passed.
    pub passed: bool,
    /// What was seen.
    pub detail: String,
}

/// All checks of one environment.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CheckReport {
    /// Environment name.
    pub env: String,
    /// Whether every check passed.
    pub passed: bool,
    /// The checks, in order.
    pub checks: Vec<CheckResult>,
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Runs every check on `env` (it is reset several times). `steps` bounds the random-action run.
pub fn check_env(env: &mut dyn Env, steps: usize) -> CheckReport {
    let mut checks = Vec::new();
    let mut add =
        |name: &str, passed: bool, detail: String| checks.push(CheckResult { name: name.to_string(), passed, detail });

    // 1. Spaces: finite bounds, low ≤ high, names; the action box symmetric about 0.
    for (label, space) in
        [("observation_space", env.observation_space().clone()), ("action_space", env.action_space().clone())]
    {
        let finite = space.low.iter().chain(&space.high).all(|v| v.is_finite());
        let ordered = space.low.iter().zip(&space.high).all(|(l, h)| l <= h);
        let degenerate: Vec<&String> = space
            .names
            .iter()
            .zip(space.low.iter().zip(&space.high))
            .filter(|(_, (l, h))| l == h)
            .map(|(n, _)| n)
            .collect();
        add(
            &format!("{label}_well_formed"),
            finite && ordered && degenerate.is_empty() && space.dim() > 0,
            format!(
                "dim {}, finite bounds {finite}, low ≤ high {ordered}, degenerate components {degenerate:?}",
                space.dim()
            ),
        );
    }
    let act = env.action_space().clone();
    let symmetric = act.low.iter().zip(&act.high).all(|(l, h)| (l + h).abs() < 1e-12);
    add("action_space_symmetric", symmetric, format!("low {:?}, high {:?}", act.low, act.high));

    // 2. Order enforcing: step before the first reset is an error (only if never reset).
    // (Callers pass a fresh env; a reset env skips this check's premise.)
    let pre = env.state_hash().is_none();
    if pre {
        let r = env.step(&vec![0.0; act.dim()]);
        add("step_before_reset_is_error", matches!(r, Err(EnvError::ResetNeeded)), format!("{:?}", r.err()));
    }

    // 3. Reset: obs in the observation space.
    let obs_space = env.observation_space().clone();
    let first = env.reset(Some(123));
    match &first {
        Ok((obs, _)) => add("reset_obs_in_space", obs_space.contains(obs), format!("obs {obs:?}")),
        Err(e) => add("reset_obs_in_space", false, format!("reset failed: {e}")),
    }
    if first.is_err() {
        let passed = false;
        return CheckReport { env: env.name(), passed, checks };
    }

    // 4. Reset seed determinism: seed=123, None, seed=123, None, then seed=456 differs.
    let run =
        |env: &mut dyn Env, seed: Option<u64>| env.reset(seed).map(|(o, i)| (bits(&o), i.episode_seed, i.state_hash));
    let (o1, o2, o3, o4, o5) =
        (run(env, Some(123)), run(env, None), run(env, Some(123)), run(env, None), run(env, Some(456)));
    match (o1, o2, o3, o4, o5) {
        (Ok(a), Ok(b), Ok(c), Ok(d), Ok(e)) => {
            add("reset_same_seed_same_obs", a == c, format!("hashes {:x} / {:x}", a.2, c.2));
            add(
                "reset_none_continues_stream",
                b == d && b != a,
                format!("episode seeds {} {} {} {}", a.1, b.1, c.1, d.1),
            );
            add(
                "reset_other_seed_other_episode",
                e.1 != a.1 && e.2 != a.2,
                format!("state hashes {:x} vs {:x}", a.2, e.2),
            );
        }
        other => add("reset_seed_determinism", false, format!("a reset failed: {other:?}")),
    }

    // 5. Step determinism: reset(123) + the same action twice gives bit-identical results.
    let a0: Vec<f64> = act.low.iter().zip(&act.high).map(|(l, h)| 0.3 * h + 0.1 * l).collect();
    let one = |env: &mut dyn Env| -> Result<_, EnvError> {
        env.reset(Some(123))?;
        let s = env.step(&a0)?;
        Ok((bits(&s.obs), s.reward.to_bits(), s.terminated, s.truncated, env.state_hash()))
    };
    match (one(env), one(env)) {
        (Ok(x), Ok(y)) => {
            add("step_deterministic", x == y, format!("state hashes {:?} / {:?}", x.4, y.4));
            add("not_truncated_after_one_step", !x.3, format!("truncated = {}", x.3));
        }
        (x, y) => add("step_deterministic", false, format!("a step failed: {:?} {:?}", x.err(), y.err())),
    }

    // 6. Bad actions are errors and leave the state untouched.
    let _ = env.reset(Some(7));
    let before = env.state_hash();
    let mut bad = vec![0.0; act.dim()];
    bad[0] = f64::NAN;
    let nan = env.step(&bad);
    bad[0] = f64::INFINITY;
    let inf = env.step(&bad);
    let short = env.step(&vec![0.0; act.dim().saturating_sub(1)]);
    let long = env.step(&vec![0.0; act.dim() + 1]);
    let after = env.state_hash();
    add(
        "nan_inf_actions_rejected",
        matches!(nan, Err(EnvError::InvalidAction { .. })) && matches!(inf, Err(EnvError::InvalidAction { .. })),
        format!("{:?} / {:?}", nan.err(), inf.err()),
    );
    add(
        "wrong_length_actions_rejected",
        matches!(short, Err(EnvError::ShapeMismatch { .. })) && matches!(long, Err(EnvError::ShapeMismatch { .. })),
        format!("{:?} / {:?}", short.err(), long.err()),
    );
    add("bad_actions_leave_state_untouched", before == after, format!("{before:?} → {after:?}"));

    // 7. Random actions from the action space (and beyond it): obs in space, finite reward,
    //    flags consistent; truncation exactly at the horizon.
    let mut rng = StdRng::seed_from_u64(0);
    let _ = env.reset(Some(11));
    let mut problems = Vec::new();
    let mut ended_at = None;
    for k in 0..steps {
        let mut a = act.sample(&mut rng);
        if k % 7 == 3 {
            a.iter_mut().for_each(|v| *v *= 5.0); // out of the box: clipped, flagged
        }
        match env.step(&a) {
            Ok(s) => {
                if !obs_space.contains(&s.obs) {
                    problems.push(format!("step {k}: obs out of space {:?}", s.obs));
                }
                if !s.reward.is_finite() {
                    problems.push(format!("step {k}: reward {}", s.reward));
                }
                if s.terminated && s.truncated {
                    problems.push(format!("step {k}: both terminated and truncated"));
                }
                if k % 7 == 3 && !s.info.action_clipped {
                    problems.push(format!("step {k}: an out-of-box action was not flagged as clipped"));
                }
                if s.terminated || s.truncated {
                    ended_at = Some((k + 1, s.truncated));
                    break;
                }
            }
            Err(e) => {
                problems.push(format!("step {k}: {e}"));
                break;
            }
        }
    }
    add(
        "random_actions_accepted",
        problems.is_empty(),
        if problems.is_empty() { format!("{} steps", ended_at.map_or(steps, |e| e.0)) } else { problems.join("; ") },
    );
    if let Some(h) = env.horizon().filter(|&h| h <= steps) {
        let ok = matches!(ended_at, Some((n, true)) if n == h) || matches!(ended_at, Some((n, false)) if n <= h);
        add("truncated_exactly_at_horizon", ok, format!("horizon {h}, ended {ended_at:?} (steps, truncated)"));
    }
    if let Some((n, truncated)) = ended_at {
        let after_end = env.step(&vec![0.0; act.dim()]);
        add(
            "episode_end_needs_reset",
            matches!(after_end, Err(EnvError::EpisodeEnded)),
            format!("ended after {n} steps (truncated {truncated}); next step: {:?}", after_end.err()),
        );
    }
    let passed = checks.iter().all(|c| c.passed);
    CheckReport { env: env.name(), passed, checks }
}
