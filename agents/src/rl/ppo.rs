//! PPO with the clipped objective (Schulman et al. 2017), with Stable-Baselines3's defaults:
//! rollouts of 2048 steps, GAE (γ 0.99, λ 0.95), 10 epochs of minibatches of 64, clip 0.2,
//! value coefficient 0.5, no entropy bonus, advantages normalised per minibatch, Adam 3e-4
//! (ε 1e-5), gradients clipped to norm 0.5. Two differences from SB3, both written down: the
//! initial weights are burn's uniform ones, not orthogonal; and the gradient norm is clipped
//! per parameter tensor (burn's clipping), not over all parameters at once. A truncated
//! episode's last reward is bootstrapped with γ V(final observation), as SB3 does.

use std::time::Instant;

use burn::prelude::*;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};
use virl_env::Env;

use super::gae::gae;
use super::policy::{ActorCritic, ActorCriticConfig, PpoBatch, Snapshot};
use super::rollout::Runner;
use crate::nn::adam::Adam;
use crate::{Error, Result};

/// PPO's settings (SB3's defaults).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// Adam's learning rate.
    pub learning_rate: f64,
    /// Steps per rollout.
    pub n_steps: usize,
    /// Minibatch size.
    pub batch_size: usize,
    /// Passes over each rollout.
    pub n_epochs: usize,
    /// Discount.
    pub gamma: f64,
    /// GAE λ.
    pub gae_lambda: f64,
    /// Clip range of the probability ratio.
    pub clip_range: f64,
    /// Entropy coefficient.
    pub ent_coef: f64,
    /// Value-loss coefficient.
    pub vf_coef: f64,
    /// Gradient norm clip.
    pub max_grad_norm: f64,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            learning_rate: 3e-4,
            n_steps: 2048,
            batch_size: 64,
            n_epochs: 10,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip_range: 0.2,
            ent_coef: 0.0,
            vf_coef: 0.5,
            max_grad_norm: 0.5,
        }
    }
}

impl PpoConfig {
    /// A fresh Adam for these settings: ε 1e-5, each parameter's gradient clipped to
    /// `max_grad_norm`.
    pub(crate) fn adam(&self) -> Adam {
        Adam::new(1e-5, Some(self.max_grad_norm as f32))
    }

    /// Checks every value, naming it.
    pub fn validate(&self) -> Result<()> {
        let unit = |name: &str, v: f64| {
            if (0.0..=1.0).contains(&v) { Ok(()) } else { Err(Error::invalid(name, format!("{v}: must be in [0, 1]"))) }
        };
        unit("gamma", self.gamma)?;
        unit("gae_lambda", self.gae_lambda)?;
        unit("clip_range", self.clip_range)?;
        if !(self.learning_rate > 0.0 && self.learning_rate <= 1.0) {
            return Err(Error::invalid("learning_rate", format!("{}: must be in (0, 1]", self.learning_rate)));
        }
        if self.n_steps == 0 || self.batch_size == 0 || self.n_epochs == 0 || self.n_steps > 1 << 24 {
            return Err(Error::invalid("n_steps / batch_size / n_epochs", "must be positive (n_steps at most 2^24)"));
        }
        for (name, v) in [("ent_coef", self.ent_coef), ("vf_coef", self.vf_coef), ("max_grad_norm", self.max_grad_norm)]
        {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::invalid(name, format!("{v}: must be finite and ≥ 0")));
            }
        }
        Ok(())
    }
}

/// What a PPO run did.
#[derive(Clone, Debug, Serialize)]
pub struct PpoReport {
    /// Environment steps taken.
    pub timesteps: usize,
    /// Environment steps per wall second (rollouts and updates).
    pub timesteps_per_second: f64,
    /// Wall time of the rollouts, s.
    pub rollout_s: f64,
    /// Wall time of the updates, s.
    pub update_s: f64,
    /// Mean return of the last 10 training episodes.
    pub train_return_last10: Option<f64>,
    /// Mean return of each rollout's finished episodes (NaN where none finished).
    pub returns: Vec<f64>,
}

/// Trains a policy for `env` by PPO for `timesteps` steps (whole rollouts). `progress(done)`
/// reports steps.
pub fn train_ppo<E: Env>(
    env: &mut E,
    cfg: &PpoConfig,
    timesteps: usize,
    seed: u64,
    device: &Device,
    mut progress: impl FnMut(usize),
) -> Result<(ActorCritic, PpoReport)> {
    cfg.validate()?;
    let d_obs = env.observation_space().dim();
    let d_action = env.action_space().dim();
    let mut model = ActorCriticConfig::new(d_obs, d_action).init_seeded(seed, device);
    let mut optim = cfg.adam();
    let mut rng = StdRng::seed_from_u64(seed ^ 0x9e37_79b9);
    let mut runner = Runner::new(env, seed)?;
    let mut finished = Vec::new();
    let mut report = PpoReport {
        timesteps: 0,
        timesteps_per_second: 0.0,
        rollout_s: 0.0,
        update_s: 0.0,
        train_return_last10: None,
        returns: Vec::new(),
    };
    let start = Instant::now();
    while report.timesteps < timesteps {
        if virl_env::fsio::interrupted() {
            return Err(Error::invalid("ppo", "interrupted"));
        }
        let t0 = Instant::now();
        let snap = model.snapshot()?;
        let r = runner.collect(cfg.n_steps, cfg.gamma, &snap, |o| snap.value(o), &mut rng)?;
        let (states, actions, logps) = (r.states, r.actions, r.log_probs);
        report.returns.push(if r.finished.is_empty() {
            f64::NAN
        } else {
            r.finished.iter().sum::<f64>() / r.finished.len() as f64
        });
        finished.extend(r.finished);
        let (adv, returns) = gae(&r.steps, r.last_value, cfg.gamma, cfg.gae_lambda);
        report.rollout_s += t0.elapsed().as_secs_f64();
        let t1 = Instant::now();
        model = update(model, &mut optim, cfg, &states, &actions, &logps, &adv, &returns, None, &mut rng)?;
        report.update_s += t1.elapsed().as_secs_f64();
        report.timesteps += cfg.n_steps;
        progress(report.timesteps);
    }
    let last: Vec<f64> = finished.iter().rev().take(10).copied().collect();
    report.train_return_last10 = (!last.is_empty()).then(|| last.iter().sum::<f64>() / last.len() as f64);
    report.timesteps_per_second = report.timesteps as f64 / start.elapsed().as_secs_f64();
    Ok((model, report))
}

/// A behaviour-cloning term added to PPO's loss: `weight` times the mean squared error of the
/// policy's means at expert `states` against the expert's `actions` (the mean over every
/// component), on as many pairs as the minibatch has rows, drawn for each minibatch.
pub(crate) struct BcTerm<'a> {
    pub states: &'a [Vec<f64>],
    pub actions: &'a [Vec<f64>],
    pub weight: f64,
}

/// One PPO update of `model` on a rollout's states, actions, log-densities, advantages and
/// returns. The minibatches' gradients are computed directly ([`PpoNets::loss_and_grads`]) and
/// so are Adam's steps with the gradient clipping ([`crate::nn::adam::Adam`], burn's
/// arithmetic): the weights are burn tensors again only once the update is done.
#[allow(clippy::too_many_arguments)]
pub(crate) fn update(
    model: ActorCritic,
    optim: &mut Adam,
    cfg: &PpoConfig,
    states: &[Vec<f64>],
    actions: &[Vec<f64>],
    logps: &[f64],
    adv: &[f64],
    returns: &[f64],
    bc: Option<&BcTerm>,
    rng: &mut (impl rand::Rng + ?Sized),
) -> Result<ActorCritic> {
    let rows = |v: &[Vec<f64>], idx: &[usize]| -> Vec<f32> {
        idx.iter().flat_map(|&i| v[i].iter().map(|x| *x as f32)).collect()
    };
    let col = |v: &[f64], idx: &[usize]| -> Vec<f64> { idx.iter().map(|&i| v[i]).collect() };
    let mut nets = model.ppo_nets()?;
    let mut order: Vec<usize> = (0..states.len()).collect();
    for _ in 0..cfg.n_epochs {
        order.shuffle(rng);
        for idx in order.chunks(cfg.batch_size) {
            let (obs, acts) = (rows(states, idx), rows(actions, idx));
            let (old, ret) = (col(logps, idx), col(returns, idx));
            let normed = normalised(&col(adv, idx));
            let batch = PpoBatch {
                obs: &obs,
                actions: &acts,
                old_log_probs: &old,
                advantages: &normed,
                returns: &ret,
                rows: idx.len(),
            };
            let (_, mut grads) = nets.loss_and_grads(&batch, cfg.clip_range, cfg.vf_coef, cfg.ent_coef)?;
            if let Some(bc) = bc.filter(|b| b.weight > 0.0 && !b.states.is_empty()) {
                let pick: Vec<usize> = (0..idx.len()).map(|_| rng.random_range(0..bc.states.len())).collect();
                let (x, y) = (rows(bc.states, &pick), rows(bc.actions, &pick));
                nets.add_mean_mse(&x, &y, pick.len(), bc.weight, &mut grads)?;
            }
            nets.adam_step(optim, cfg.learning_rate, &grads)?;
        }
    }
    Ok(model.with_ppo_nets(&nets))
}

/// A minibatch's advantages normalised to zero mean and unit (sample) standard deviation, as
/// SB3 does.
fn normalised(a: &[f64]) -> Vec<f64> {
    let n = a.len() as f64;
    let mean = a.iter().sum::<f64>() / n;
    let sd = if a.len() > 1 { (a.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() } else { 0.0 };
    a.iter().map(|v| (v - mean) / (sd + 1e-8)).collect()
}

/// Mean return of `episodes` deterministic episodes of the policy mean, episode `k` reset with
/// seed `seed + k`.
pub fn evaluate<E: Env>(env: &mut E, snap: &Snapshot, episodes: usize, seed: u64) -> Result<f64> {
    super::rollout::evaluate(env, |o| snap.mean(o), episodes, seed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use virl_env::pendulum::Pendulum;

    #[test]
    fn the_snapshot_computes_what_the_network_does() {
        let device = crate::nn::device(1);
        let net = ActorCriticConfig::new(3, 1).init_seeded(1, &device);
        let snap = net.snapshot().unwrap();
        let obs = [0.3, -0.5, 1.2];
        let t = Tensor::from_data(TensorData::new(obs.map(|v| v as f32).to_vec(), [1, 3]), &device);
        let mean: Vec<f32> = net.mean(t.clone()).into_data().try_to_vec().unwrap();
        let value: Vec<f32> = net.value(t.clone()).into_data().try_to_vec().unwrap();
        assert!((snap.mean(&obs)[0] - mean[0] as f64).abs() < 1e-5);
        assert!((snap.value(&obs) - value[0] as f64).abs() < 1e-5);
        let a = Tensor::from_data(TensorData::new(vec![0.7f32], [1, 1]), &device);
        let (lp, _) = net.log_prob(t, a);
        let lp: Vec<f32> = lp.into_data().try_to_vec().unwrap();
        assert!((snap.log_prob(&obs, &[0.7]) - lp[0] as f64).abs() < 1e-5);
    }

    /// PPO's loss as burn's autodiff graph computes it (the update's former implementation).
    fn autodiff_loss(
        model: &ActorCritic,
        b: &PpoBatch,
        clip: f64,
        vf_coef: f64,
        ent_coef: f64,
        device: &Device,
    ) -> Tensor<1> {
        let d = b.actions.len() / b.rows;
        let m = |v: &[f32], c: usize| Tensor::<2>::from_data(TensorData::new(v.to_vec(), [b.rows, c]), device);
        let c = |v: &[f64]| {
            Tensor::<1>::from_data(TensorData::new(v.iter().map(|x| *x as f32).collect::<Vec<f32>>(), [b.rows]), device)
        };
        let obs = m(b.obs, b.obs.len() / b.rows);
        let (logp, entropy) = model.log_prob(obs.clone(), m(b.actions, d));
        let ratio = (logp - c(b.old_log_probs)).exp();
        let adv = c(b.advantages);
        let surrogate = (ratio.clone() * adv.clone()).min_pair(ratio.clamp(1.0 - clip, 1.0 + clip) * adv);
        let value_loss = (c(b.returns) - model.value(obs)).powi_scalar(2).mean();
        surrogate.mean().neg() + value_loss.mul_scalar(vf_coef) - entropy.mul_scalar(ent_coef)
    }

    /// The direct loss and every gradient equal burn's autodiff, on a minibatch whose ratios
    /// fall inside and outside the clip range on both sides.
    #[test]
    fn ppo_gradients_match_autodiff() {
        use burn::optim::GradientsParams;
        let device = crate::nn::device(2);
        let model = ActorCriticConfig::new(3, 2).init_seeded(5, &device).with_log_std(-0.4);
        let snap = model.snapshot().unwrap();
        let n = 24;
        let obs: Vec<f32> = (0..n * 3).map(|i| ((i * 37 % 17) as f32 * 0.23 - 1.8).sin()).collect();
        let actions: Vec<f32> = (0..n * 2).map(|i| ((i * 11 % 13) as f32 * 0.31).cos() * 0.9).collect();
        // The rollout's log-densities: the current ones shifted by −0.6 … +0.6, so ratios range
        // over about 0.55 … 1.8 around the clip range 0.8 … 1.2.
        let old: Vec<f64> = (0..n)
            .map(|i| {
                let o: Vec<f64> = obs[i * 3..i * 3 + 3].iter().map(|v| *v as f64).collect();
                let a: Vec<f64> = actions[i * 2..i * 2 + 2].iter().map(|v| *v as f64).collect();
                snap.log_prob(&o, &a) + 0.6 - 1.2 * i as f64 / (n - 1) as f64
            })
            .collect();
        let adv: Vec<f64> = (0..n).map(|i| if i % 3 == 0 { -1.0 } else { 0.5 + 0.1 * i as f64 }).collect();
        let returns: Vec<f64> = (0..n).map(|i| -2.0 + 0.2 * i as f64).collect();
        let b = PpoBatch {
            obs: &obs,
            actions: &actions,
            old_log_probs: &old,
            advantages: &adv,
            returns: &returns,
            rows: n,
        };
        let (clip, vf, ent) = (0.2, 0.5, 0.01);
        let loss = autodiff_loss(&model, &b, clip, vf, ent, &device);
        let loss_a = loss.clone().into_scalar::<f32>() as f64;
        let grads_a = GradientsParams::from_grads(loss.backward(), &model);
        let (l, grads_n) = model.ppo_loss_and_grads(&b, clip, vf, ent, &device.clone().without_autodiff()).unwrap();
        assert!((l - loss_a).abs() <= 1e-5 * loss_a.abs().max(1.0), "loss {l} against {loss_a}");
        let mut ids = Vec::new();
        for layer in model.actor_layers().iter().chain(model.critic_layers()) {
            ids.push((layer.weight.id, 2));
            ids.push((layer.bias.as_ref().expect("biased").id, 1));
        }
        ids.push((model.log_std_id(), 1));
        for (id, rank) in ids {
            let get = |g: &GradientsParams| crate::nn::native::grad_values(g, id, rank);
            let (a, n) = (get(&grads_a), get(&grads_n));
            let scale = a.iter().fold(1e-4f32, |m, v| m.max(v.abs()));
            for (x, y) in a.iter().zip(&n) {
                assert!((x - y).abs() <= 2e-4 * scale, "gradient {x} against {y} (scale {scale})");
            }
        }
    }

    /// With a behaviour-cloning term the update moves the policy means towards the expert's
    /// actions; without advantages, PPO alone leaves the means where they were.
    #[test]
    fn a_cloning_term_pulls_the_means_towards_the_expert() {
        let device = crate::nn::device(1);
        let net = ActorCriticConfig::new(3, 1).init_seeded(3, &device);
        let cfg = PpoConfig { n_epochs: 4, batch_size: 32, learning_rate: 1e-3, ..PpoConfig::default() };
        let states: Vec<Vec<f64>> =
            (0..64).map(|i| vec![(i as f64 * 0.37).sin(), (i as f64 * 0.11).cos(), 0.1]).collect();
        let actions: Vec<Vec<f64>> = states.iter().map(|s| vec![0.5 * s[0] - 0.2]).collect();
        let snap = net.snapshot().unwrap();
        let logps: Vec<f64> = states.iter().zip(&actions).map(|(s, a)| snap.log_prob(s, a)).collect();
        let (adv, returns) = (vec![0.0; 64], vec![0.0; 64]);
        let mse = |m: &ActorCritic| -> f64 {
            let snap = m.snapshot().unwrap();
            states.iter().zip(&actions).map(|(s, a)| (snap.mean(s)[0] - a[0]).powi(2)).sum::<f64>() / 64.0
        };
        let run = |bc: Option<&BcTerm>| {
            let mut rng = StdRng::seed_from_u64(5);
            update(net.clone(), &mut cfg.adam(), &cfg, &states, &actions, &logps, &adv, &returns, bc, &mut rng).unwrap()
        };
        let term = BcTerm { states: &states, actions: &actions, weight: 10.0 };
        let (before, plain, cloned) = (mse(&net), mse(&run(None)), mse(&run(Some(&term))));
        assert!(
            (plain - before).abs() < 1e-6 * before.max(1e-6),
            "PPO without advantages moved the means: {before} → {plain}"
        );
        assert!(cloned < 0.5 * before, "the cloning term: {before} → {cloned}");
    }

    #[test]
    fn ppo_runs_its_rollouts_and_is_reproducible() {
        let cfg = PpoConfig { n_steps: 256, n_epochs: 2, ..PpoConfig::default() };
        let run = || {
            let device = crate::nn::device(4);
            let (m, r) = train_ppo(&mut Pendulum::new(), &cfg, 512, 4, &device, |_| {}).unwrap();
            (m.snapshot().unwrap().mean(&[1.0, 0.0, 0.0]), r.timesteps, r.returns)
        };
        let (a, steps, returns) = run();
        assert_eq!(steps, 512);
        assert_eq!(returns.len(), 2, "one entry per rollout: {returns:?}");
        assert!(returns.iter().all(|r| r.is_finite()), "an episode ends in each (every 200 steps): {returns:?}");
        assert_eq!(run().0, a, "same seed, same policy");
    }
}
