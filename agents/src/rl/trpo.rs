//! TRPO (Schulman et al. 2015) with sb3-contrib's defaults: rollouts of 2048 steps, GAE (γ 0.99,
//! λ 0.95), advantages normalised over the rollout, the natural gradient of the surrogate by 15
//! conjugate-gradient steps on Fisher-vector products (damping 0.1), a step scaled to the KL
//! bound 0.01 and a backtracking line search (factor 0.8, 10 tries) that keeps a step only if
//! the KL stays below the bound and the surrogate improves; the value network regressed by Adam
//! (1e-3) for 10 epochs of minibatches of 128.
//!
//! The policy is a [`FlatActor`] (exact derivatives in f64, Gauss–Newton Fisher); the value
//! network is the critic of an [`ActorCritic`] in burn. Initial policy weights are drawn
//! uniformly in ±1/√fan-in (burn's linear default) from the seed, log σ = 0.

use std::time::Instant;

use burn::prelude::*;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};
use virl_env::Env;

use super::actor::{FlatActor, conjugate_gradient};
use super::gae::gae;
use super::policy::{ActorCritic, ActorCriticConfig, Part};
use super::rollout::Runner;
use crate::nn::adam::Adam;
use crate::{Error, Result};

/// TRPO's settings (sb3-contrib's defaults).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrpoConfig {
    /// Adam's learning rate for the value network.
    pub learning_rate: f64,
    /// Steps per rollout.
    pub n_steps: usize,
    /// Minibatch size of the value regression.
    pub batch_size: usize,
    /// Discount.
    pub gamma: f64,
    /// GAE λ.
    pub gae_lambda: f64,
    /// Conjugate-gradient steps.
    pub cg_max_steps: usize,
    /// Damping added to the Fisher matrix.
    pub cg_damping: f64,
    /// Line-search shrinking factor.
    pub line_search_shrinking_factor: f64,
    /// Line-search tries.
    pub line_search_max_iter: usize,
    /// Epochs of value regression per rollout.
    pub n_critic_updates: usize,
    /// KL bound of a policy step.
    pub target_kl: f64,
    /// Hidden widths of the policy and value networks.
    pub hidden: Vec<usize>,
}

impl Default for TrpoConfig {
    fn default() -> Self {
        TrpoConfig {
            learning_rate: 1e-3,
            n_steps: 2048,
            batch_size: 128,
            gamma: 0.99,
            gae_lambda: 0.95,
            cg_max_steps: 15,
            cg_damping: 0.1,
            line_search_shrinking_factor: 0.8,
            line_search_max_iter: 10,
            n_critic_updates: 10,
            target_kl: 0.01,
            hidden: vec![64, 64],
        }
    }
}

impl TrpoConfig {
    /// Checks every value, naming it.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("gamma", self.gamma),
            ("gae_lambda", self.gae_lambda),
            ("line_search_shrinking_factor", self.line_search_shrinking_factor),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(Error::invalid(name, format!("{v}: must be in [0, 1]")));
            }
        }
        if !(self.target_kl > 0.0 && self.target_kl.is_finite()) {
            return Err(Error::invalid("target_kl", format!("{}: must be positive", self.target_kl)));
        }
        if !(self.cg_damping >= 0.0 && self.cg_damping.is_finite()) {
            return Err(Error::invalid("cg_damping", format!("{}: must be ≥ 0", self.cg_damping)));
        }
        if !(self.learning_rate > 0.0 && self.learning_rate <= 1.0) {
            return Err(Error::invalid("learning_rate", format!("{}: must be in (0, 1]", self.learning_rate)));
        }
        if self.n_steps == 0 || self.n_steps > 1 << 24 || self.batch_size == 0 || self.hidden.is_empty() {
            return Err(Error::invalid("n_steps / batch_size / hidden", "must be positive (n_steps at most 2^24)"));
        }
        Ok(())
    }
}

/// What a TRPO run did.
#[derive(Clone, Debug, Serialize)]
pub struct TrpoReport {
    /// Environment steps taken.
    pub timesteps: usize,
    /// Environment steps per wall second.
    pub timesteps_per_second: f64,
    /// Wall time of the rollouts, s.
    pub rollout_s: f64,
    /// Wall time of the updates, s.
    pub update_s: f64,
    /// Mean return of the last 10 training episodes.
    pub train_return_last10: Option<f64>,
    /// KL of each accepted policy step (0 where the line search kept the old policy).
    pub step_kl: Vec<f64>,
    /// Mean return of each rollout's finished episodes (NaN where none finished).
    pub returns: Vec<f64>,
}

/// A policy with initial weights from `seed`.
pub fn initial_actor(d_obs: usize, hidden: &[usize], d_action: usize, seed: u64) -> FlatActor {
    let widths: Vec<usize> = std::iter::once(d_obs).chain(hidden.iter().copied()).chain([d_action]).collect();
    let mut rng = StdRng::seed_from_u64(seed ^ 0x7290);
    let mut theta = Vec::with_capacity(FlatActor::size(&widths));
    for w in widths.windows(2) {
        let bound = 1.0 / (w[0] as f64).sqrt();
        theta.extend((0..w[0] * w[1] + w[1]).map(|_| rng.random_range(-bound..bound)));
    }
    theta.extend(std::iter::repeat_n(0.0, d_action));
    FlatActor { widths, theta }
}

/// One TRPO policy step on a rollout: returns the new policy and the step's KL (0 if the line
/// search kept the old one).
pub fn policy_step(
    old: &FlatActor,
    cfg: &TrpoConfig,
    states: &[Vec<f64>],
    actions: &[Vec<f64>],
    old_logp: &[f64],
    adv: &[f64],
) -> (FlatActor, f64) {
    let (objective, g) = old.surrogate(states, actions, old_logp, adv);
    let passes = old.passes(states);
    let fisher = old.fisher(&passes);
    let fvp = |v: &[f64]| {
        let mut f = fisher.product(v);
        f.iter_mut().zip(v).for_each(|(f, v)| *f += cfg.cg_damping * v);
        f
    };
    let dir = conjugate_gradient(fvp, &g, cfg.cg_max_steps);
    let shs: f64 = dir.iter().zip(fvp(&dir)).map(|(a, b)| a * b).sum();
    if !(shs.is_finite() && shs > 0.0) {
        return (old.clone(), 0.0);
    }
    let scale = (2.0 * cfg.target_kl / shs).sqrt();
    let mut coef = 1.0;
    for _ in 0..cfg.line_search_max_iter {
        let mut new = old.clone();
        new.theta.iter_mut().zip(&dir).for_each(|(t, d)| *t += coef * scale * d);
        let kl = new.kl(old, states);
        let (improved, _) = new.surrogate(states, actions, old_logp, adv);
        if kl < cfg.target_kl && improved > objective {
            return (new, kl);
        }
        coef *= cfg.line_search_shrinking_factor;
    }
    (old.clone(), 0.0)
}

/// Trains a policy for `env` by TRPO for `timesteps` steps (whole rollouts).
pub fn train_trpo<E: Env>(
    env: &mut E,
    cfg: &TrpoConfig,
    timesteps: usize,
    seed: u64,
    device: &Device,
    mut progress: impl FnMut(usize),
) -> Result<(FlatActor, ActorCritic, TrpoReport)> {
    cfg.validate()?;
    let d_obs = env.observation_space().dim();
    let d_action = env.action_space().dim();
    let mut actor = initial_actor(d_obs, &cfg.hidden, d_action, seed);
    let mut critic = ActorCriticConfig::new(d_obs, d_action).with_hidden(cfg.hidden.clone()).init_seeded(seed, device);
    let mut optim = value_adam();
    let mut rng = StdRng::seed_from_u64(seed ^ 0x1a2b);
    let mut runner = Runner::new(env, seed)?;
    let mut finished = Vec::new();
    let mut report = TrpoReport {
        timesteps: 0,
        timesteps_per_second: 0.0,
        rollout_s: 0.0,
        update_s: 0.0,
        train_return_last10: None,
        step_kl: Vec::new(),
        returns: Vec::new(),
    };
    let start = Instant::now();
    while report.timesteps < timesteps {
        if virl_env::fsio::interrupted() {
            return Err(Error::invalid("trpo", "interrupted"));
        }
        let t0 = Instant::now();
        let values = critic.snapshot()?;
        let r = runner.collect(cfg.n_steps, cfg.gamma, &actor, |o| values.value(o), &mut rng)?;
        report.returns.push(if r.finished.is_empty() {
            f64::NAN
        } else {
            r.finished.iter().sum::<f64>() / r.finished.len() as f64
        });
        finished.extend(r.finished);
        let (states, actions, logps) = (r.states, r.actions, r.log_probs);
        let (adv, returns) = gae(&r.steps, r.last_value, cfg.gamma, cfg.gae_lambda);
        report.rollout_s += t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        let n = adv.len() as f64;
        let mean = adv.iter().sum::<f64>() / n;
        let sd = (adv.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt();
        let normed: Vec<f64> = adv.iter().map(|a| (a - mean) / (sd + 1e-8)).collect();
        let (new, kl) = policy_step(&actor, cfg, &states, &actions, &logps, &normed);
        actor = new;
        report.step_kl.push(kl);
        critic = regress_values(critic, &mut optim, cfg, &states, &returns, &mut rng)?;
        report.update_s += t1.elapsed().as_secs_f64();
        report.timesteps += cfg.n_steps;
        progress(report.timesteps);
    }
    let last: Vec<f64> = finished.iter().rev().take(10).copied().collect();
    report.train_return_last10 = (!last.is_empty()).then(|| last.iter().sum::<f64>() / last.len() as f64);
    report.timesteps_per_second = report.timesteps as f64 / start.elapsed().as_secs_f64();
    Ok((actor, critic, report))
}

/// `cfg.n_critic_updates` epochs of Adam on the value's mean squared error against `returns`,
/// in shuffled minibatches; the gradients and Adam's steps computed directly
/// ([`crate::nn::native::NativeMlp::mse_and_grads`], [`crate::nn::adam::Adam`]).
pub(crate) fn regress_values(
    critic: ActorCritic,
    optim: &mut Adam,
    cfg: &TrpoConfig,
    states: &[Vec<f64>],
    returns: &[f64],
    rng: &mut (impl rand::Rng + ?Sized),
) -> Result<ActorCritic> {
    let mut net = critic.native_net(Part::Critic)?;
    let mut order: Vec<usize> = (0..states.len()).collect();
    for _ in 0..cfg.n_critic_updates {
        order.shuffle(rng);
        for idx in order.chunks(cfg.batch_size) {
            let x: Vec<f32> = idx.iter().flat_map(|&i| states[i].iter().map(|v| *v as f32)).collect();
            let y: Vec<f32> = idx.iter().map(|&i| returns[i] as f32).collect();
            let (_, grads) = net.mse_and_grads(&x, &y, idx.len())?;
            net.adam_step(optim, cfg.learning_rate, &grads, 0)?;
        }
    }
    Ok(critic.with_native_net(Part::Critic, &net))
}

/// A fresh Adam for TRPO's value regression (ε 1e-5, no clipping).
pub(crate) fn value_adam() -> Adam {
    Adam::new(1e-5, None)
}

/// Mean return of `episodes` deterministic episodes of `actor` (seeds `seed + k`).
pub fn evaluate<E: Env>(env: &mut E, actor: &FlatActor, episodes: usize, seed: u64) -> Result<f64> {
    super::rollout::evaluate(env, |o| actor.mean(o), episodes, seed)
}

#[cfg(test)]
mod tests {
    use super::super::rollout::normal;
    use super::*;

    /// The value regression's direct loss and gradients equal burn's autodiff.
    #[test]
    fn value_gradients_match_autodiff() {
        let device = crate::nn::device(3);
        let critic = crate::rl::policy::ActorCriticConfig::new(3, 1).init_seeded(7, &device);
        let n = 20;
        let x: Vec<f32> = (0..n * 3).map(|i| ((i * 29 % 23) as f32 * 0.19 - 2.0).sin() * 1.5).collect();
        let y: Vec<f32> = (0..n).map(|i| -3.0 + 0.4 * i as f32).collect();
        let xt = Tensor::<2>::from_data(TensorData::new(x.clone(), [n, 3]), &device);
        let yt = Tensor::<1>::from_data(TensorData::new(y.clone(), [n]), &device);
        let loss = (critic.value(xt) - yt).powi_scalar(2).mean();
        let loss_a = loss.clone().into_scalar::<f32>() as f64;
        let grads_a = burn::optim::GradientsParams::from_grads(loss.backward(), &critic);
        let (loss_n, grads_n) = critic.value_mse_and_grads(&x, &y, n, &device.clone().without_autodiff()).unwrap();
        assert!((loss_a - loss_n).abs() <= 1e-5 * loss_a.abs().max(1.0), "{loss_a} against {loss_n}");
        for layer in critic.critic_layers() {
            let b = layer.bias.as_ref().expect("biased");
            let pairs = [
                (
                    grads_a.get::<2>(layer.weight.id).map(|t| t.into_data()),
                    grads_n.get::<2>(layer.weight.id).map(|t| t.into_data()),
                ),
                (grads_a.get::<1>(b.id).map(|t| t.into_data()), grads_n.get::<1>(b.id).map(|t| t.into_data())),
            ];
            for (a, g) in pairs {
                let (a, g) = (a.unwrap().try_to_vec::<f32>().unwrap(), g.unwrap().try_to_vec::<f32>().unwrap());
                let scale = a.iter().fold(1e-4f32, |m, v| m.max(v.abs()));
                for (p, q) in a.iter().zip(&g) {
                    assert!((p - q).abs() <= 2e-4 * scale, "{p} against {q}");
                }
            }
        }
        for layer in critic.actor_layers() {
            assert!(grads_n.get::<2>(layer.weight.id).is_none(), "the policy is not regressed");
        }
    }

    #[test]
    fn a_policy_step_respects_the_kl_bound_and_improves_the_surrogate() {
        let old = initial_actor(3, &[16, 16], 1, 5);
        let mut rng = StdRng::seed_from_u64(3);
        let states: Vec<Vec<f64>> = (0..256).map(|_| (0..3).map(|_| rng.random_range(-1.0..1.0)).collect()).collect();
        let actions: Vec<Vec<f64>> = states.iter().map(|s| vec![old.mean(s)[0] + normal(&mut rng)]).collect();
        let logp: Vec<f64> = states.iter().zip(&actions).map(|(s, a)| old.log_prob(s, a)).collect();
        // Advantages that favour actions above the mean where s₀ > 0.
        let adv: Vec<f64> = states.iter().zip(&actions).map(|(s, a)| s[0] * (a[0] - old.mean(s)[0])).collect();
        for target_kl in [0.01, 0.001] {
            let cfg = TrpoConfig { target_kl, ..TrpoConfig::default() };
            let (new, kl) = policy_step(&old, &cfg, &states, &actions, &logp, &adv);
            assert!(kl > 0.0 && kl < target_kl, "KL {kl} vs bound {target_kl}");
            assert!((new.kl(&old, &states) - kl).abs() < 1e-12);
            let before = old.surrogate(&states, &actions, &logp, &adv).0;
            let after = new.surrogate(&states, &actions, &logp, &adv).0;
            assert!(after > before, "{before} → {after}");
        }
    }
}
