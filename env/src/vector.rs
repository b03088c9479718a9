//! Vectorised environments with Gymnasium's semantics (`gymnasium.vector`, autoreset mode
//! `NEXT_STEP`): N copies stepped together, spread over threads.
//!
//! - `reset(Some(seed))` resets copy `i` with seed `seed + i`; `reset(None)` continues each
//!   copy's stream.
//! - When a copy's episode ends (terminated or truncated), that step returns its last
//!   observation; the next `step` resets the copy (continuing its seed stream), ignores its
//!   action, and returns the reset observation with reward 0, not terminated, not truncated,
//!   and `autoreset` set.
//! - The copies are independent, so the results are the same, bit for bit, whatever the number
//!   of threads.

use crate::{Env, EnvError};

/// One copy's result of a vector step.
#[derive(Clone, Debug, PartialEq)]
pub struct VecStep {
    /// Observation.
    pub obs: Vec<f64>,
    /// Reward (0 on an autoreset step).
    pub reward: f64,
    /// The episode reached a terminal state.
    pub terminated: bool,
    /// The episode was cut.
    pub truncated: bool,
    /// This step reset the copy instead of stepping it.
    pub autoreset: bool,
}

/// N environments stepped together.
pub struct VecEnv<E> {
    envs: Vec<E>,
    ended: Vec<bool>,
    threads: usize,
}

/// A copy's error, with its index.
#[derive(Debug, thiserror::Error)]
#[error("environment {index}: {source}")]
pub struct VecEnvError {
    /// Which copy.
    pub index: usize,
    /// What went wrong.
    #[source]
    pub source: EnvError,
}

impl<E: Env + Send> VecEnv<E> {
    /// The copies, stepped on `threads` threads (at least 1).
    pub fn new(envs: Vec<E>, threads: usize) -> VecEnv<E> {
        let n = envs.len();
        VecEnv { envs, ended: vec![false; n], threads: threads.max(1) }
    }

    /// Number of copies.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// The copies.
    pub fn envs(&self) -> &[E] {
        &self.envs
    }

    /// Runs `f` on every copy (index, copy, its ended flag), over the threads; results in order.
    fn each<T: Send>(
        &mut self,
        f: impl Fn(usize, &mut E, &mut bool) -> Result<T, EnvError> + Sync,
    ) -> Result<Vec<T>, VecEnvError> {
        let n = self.envs.len();
        let chunk = n.div_ceil(self.threads).max(1);
        let mut out: Vec<Option<Result<T, EnvError>>> = (0..n).map(|_| None).collect();
        // Each chunk's copies in order; the first chunk on this thread (with one thread, no
        // thread is spawned: a spawn per step costs more than a hand-mode step).
        let run = |c: usize, envs: &mut [E], ended: &mut [bool], slots: &mut [Option<Result<T, EnvError>>]| {
            for (j, ((e, done), slot)) in envs.iter_mut().zip(ended.iter_mut()).zip(slots.iter_mut()).enumerate() {
                *slot = Some(f(c * chunk + j, e, done));
            }
        };
        std::thread::scope(|scope| {
            let mut parts =
                self.envs.chunks_mut(chunk).zip(self.ended.chunks_mut(chunk)).zip(out.chunks_mut(chunk)).enumerate();
            let first = parts.next();
            for (c, ((envs, ended), slots)) in parts {
                let run = &run;
                scope.spawn(move || run(c, envs, ended, slots));
            }
            if let Some((c, ((envs, ended), slots))) = first {
                run(c, envs, ended, slots);
            }
        });
        out.into_iter()
            .enumerate()
            .map(|(index, r)| r.expect("every copy ran").map_err(|source| VecEnvError { index, source }))
            .collect()
    }

    /// Resets every copy: copy `i` with `seed + i`, or continuing its stream.
    pub fn reset(&mut self, seed: Option<u64>) -> Result<Vec<Vec<f64>>, VecEnvError> {
        self.each(|i, e, ended| {
            *ended = false;
            Ok(e.reset(seed.map(|s| s.wrapping_add(i as u64)))?.0)
        })
    }

    /// Steps every copy with its action (copies whose episode ended last step are reset).
    pub fn step(&mut self, actions: &[Vec<f64>]) -> Result<Vec<VecStep>, VecEnvError> {
        if actions.len() != self.envs.len() {
            return Err(VecEnvError {
                index: actions.len().min(self.envs.len()),
                source: EnvError::BadConfig(format!("{} actions for {} environments", actions.len(), self.envs.len())),
            });
        }
        self.each(|i, e, ended| {
            if *ended {
                *ended = false;
                let (obs, _) = e.reset(None)?;
                return Ok(VecStep { obs, reward: 0.0, terminated: false, truncated: false, autoreset: true });
            }
            let s = e.step(&actions[i])?;
            *ended = s.terminated || s.truncated;
            Ok(VecStep {
                obs: s.obs,
                reward: s.reward,
                terminated: s.terminated,
                truncated: s.truncated,
                autoreset: false,
            })
        })
    }
}
