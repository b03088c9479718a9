//! Collecting on-policy rollouts and evaluating a deterministic policy, for the generators.

use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};
use virl_env::Env;

use super::gae::Transition;
use crate::Result;

/// One rollout: what the policy saw and did, and what GAE needs.
#[derive(Clone, Debug, Default)]
pub struct Rollout {
    /// States.
    pub states: Vec<Vec<f64>>,
    /// Actions as sampled (before clipping into the action space).
    pub actions: Vec<Vec<f64>>,
    /// Their log-densities under the sampling policy.
    pub log_probs: Vec<f64>,
    /// Rewards (truncations bootstrapped with γ V(final observation)), values, episode ends.
    pub steps: Vec<Transition>,
    /// The observation each step led to (the final one where an episode ended).
    pub next_states: Vec<Vec<f64>>,
    /// The bootstrap term included in each step's reward (γ V(final observation) at a
    /// truncation, else 0), so that a learned reward can replace the environment's.
    pub bootstrap: Vec<f64>,
    /// The returns of the episodes that ended in this rollout (true rewards).
    pub finished: Vec<f64>,
    /// The value of the state after the last step.
    pub last_value: f64,
}

/// A Gaussian policy as the rollouts see it.
pub trait GaussianPolicy {
    /// The mean action at a state.
    fn mean(&self, obs: &[f64]) -> Vec<f64>;
    /// Log σ per action component.
    fn log_std(&self) -> Vec<f64>;
    /// The log-density of an action at a state.
    fn log_prob(&self, obs: &[f64], action: &[f64]) -> f64 {
        self.log_prob_at_mean(&self.mean(obs), action)
    }
    /// The log-density of an action given the mean action at its state (what `log_prob`
    /// computes after the mean, so a rollout that has the mean need not compute it again).
    fn log_prob_at_mean(&self, mean: &[f64], action: &[f64]) -> f64;
}

/// A standard normal sample (Box–Muller).
pub fn normal<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    let u: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
    let v: f64 = rng.random();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

fn clip(a: &[f64], low: &[f64], high: &[f64]) -> Vec<f64> {
    a.iter().zip(low.iter().zip(high)).map(|(a, (l, h))| a.clamp(*l, *h)).collect()
}

/// An environment being stepped across rollouts (episodes continue from one rollout into the
/// next, as in SB3).
pub struct Runner<'a, E> {
    env: &'a mut E,
    obs: Vec<f64>,
    episode_return: f64,
    place: RunnerPlace,
}

/// Where a [`Runner`] is, for a checkpoint: the episodes ended since the first reset (each a
/// reset without a seed, so the environment draws the next episode's seed) and the actions
/// stepped in the episode under way. Replaying them on a deterministic environment
/// ([`Runner::resume`]) puts it in the same state, bit for bit.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RunnerPlace {
    /// Episodes ended.
    pub episodes: usize,
    /// The actions stepped since the last reset, as the environment got them (clipped).
    pub actions: Vec<Vec<f64>>,
}

impl<'a, E: Env> Runner<'a, E> {
    /// Resets `env` with `seed`.
    pub fn new(env: &'a mut E, seed: u64) -> Result<Runner<'a, E>> {
        let (obs, _) = env.reset(Some(seed))?;
        Ok(Runner { env, obs, episode_return: 0.0, place: RunnerPlace::default() })
    }

    /// A runner where [`Runner::place`] said one was: `env` reset with `seed`, reset again once
    /// per episode ended, and the episode under way's actions stepped again. An error if a
    /// replayed action ends the episode (another environment or other settings).
    pub fn resume(env: &'a mut E, seed: u64, place: &RunnerPlace) -> Result<Runner<'a, E>> {
        let mut r = Runner::new(env, seed)?;
        for _ in 0..place.episodes {
            r.obs = r.env.reset(None)?.0;
        }
        for a in &place.actions {
            let s = r.env.step(a)?;
            if s.terminated || s.truncated {
                return Err(crate::Error::invalid(
                    "resume",
                    "the environment does not replay its checkpoint (an episode ended early)",
                ));
            }
            r.episode_return += s.reward;
            r.obs = s.obs;
        }
        r.place = place.clone();
        Ok(r)
    }

    /// The environment being stepped.
    pub fn env_mut(&mut self) -> &mut E {
        self.env
    }

    /// Where the runner is (see [`RunnerPlace`]).
    pub fn place(&self) -> &RunnerPlace {
        &self.place
    }

    /// `n` steps of `policy` (actions sampled, clipped into the action space when stepping).
    pub fn collect(
        &mut self,
        n: usize,
        gamma: f64,
        policy: &impl GaussianPolicy,
        value: impl Fn(&[f64]) -> f64,
        rng: &mut (impl Rng + ?Sized),
    ) -> Result<Rollout> {
        let (low, high) = (self.env.action_space().low.clone(), self.env.action_space().high.clone());
        let std: Vec<f64> = policy.log_std().iter().map(|l| l.exp()).collect();
        let mut r = Rollout::default();
        for _ in 0..n {
            let mean = policy.mean(&self.obs);
            let action: Vec<f64> = mean.iter().zip(&std).map(|(m, s)| m + s * normal(rng)).collect();
            let stepped = clip(&action, &low, &high);
            let s = self.env.step(&stepped)?;
            self.place.actions.push(stepped);
            self.episode_return += s.reward;
            let bootstrap = if s.truncated && !s.terminated { gamma * value(&s.obs) } else { 0.0 };
            let done = s.terminated || s.truncated;
            r.steps.push(Transition { reward: s.reward + bootstrap, value: value(&self.obs), done });
            r.bootstrap.push(bootstrap);
            r.next_states.push(s.obs.clone());
            r.log_probs.push(policy.log_prob_at_mean(&mean, &action));
            r.states.push(std::mem::replace(&mut self.obs, s.obs));
            r.actions.push(action);
            if done {
                r.finished.push(self.episode_return);
                self.episode_return = 0.0;
                self.obs = self.env.reset(None)?.0;
                self.place.episodes += 1;
                self.place.actions.clear();
            }
        }
        r.last_value = value(&self.obs);
        Ok(r)
    }
}

/// Mean return of `episodes` deterministic episodes (the mean action, clipped), episode `k`
/// reset with seed `seed + k`.
pub fn evaluate<E: Env>(env: &mut E, mean: impl Fn(&[f64]) -> Vec<f64>, episodes: usize, seed: u64) -> Result<f64> {
    let (low, high) = (env.action_space().low.clone(), env.action_space().high.clone());
    let mut total = 0.0;
    for k in 0..episodes {
        let (mut obs, _) = env.reset(Some(seed + k as u64))?;
        loop {
            let s = env.step(&clip(&mean(&obs), &low, &high))?;
            total += s.reward;
            obs = s.obs;
            if s.terminated || s.truncated {
                break;
            }
        }
    }
    Ok(total / episodes.max(1) as f64)
}
