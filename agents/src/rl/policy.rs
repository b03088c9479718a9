//! The actor-critic of the generators: a Gaussian MLP policy with a state-independent log
//! standard deviation and a separate MLP value function (Stable-Baselines3's `MlpPolicy`:
//! 64-64 tanh for both, log σ initialised to 0).
//!
//! Rollouts run the networks in plain Rust from a snapshot of the weights ([`Snapshot`]), one
//! state at a time, without building an autodiff graph. PPO's and cloning's gradients are
//! computed directly ([`crate::nn::native`]), checked against burn's autodiff in the tests;
//! PPO's updates also step the weights directly ([`PpoNets`], [`crate::nn::adam::Adam`]:
//! burn's Adam, number for number), cloning's with burn's Adam.

use burn::module::Param;
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;

use crate::{Error, Result};

/// Sizes of an actor-critic.
#[derive(Config, Debug)]
pub struct ActorCriticConfig {
    /// Observation size.
    pub d_obs: usize,
    /// Action size.
    pub d_action: usize,
    /// Hidden layer widths of both networks (SB3: 64, 64).
    #[config(default = "vec![64, 64]")]
    pub hidden: Vec<usize>,
}

/// Policy mean network, value network and log σ.
#[derive(Module, Debug)]
pub struct ActorCritic {
    actor: Vec<Linear>,
    critic: Vec<Linear>,
    log_std: Param<Tensor<1>>,
}

fn layers(d_in: usize, hidden: &[usize], d_out: usize, device: &Device) -> Vec<Linear> {
    let widths: Vec<usize> = std::iter::once(d_in).chain(hidden.iter().copied()).chain([d_out]).collect();
    widths.windows(2).map(|w| LinearConfig::new(w[0], w[1]).init(device)).collect()
}

fn mlp(layers: &[Linear], x: Tensor<2>) -> Tensor<2> {
    let last = layers.len() - 1;
    layers.iter().enumerate().fold(x, |h, (i, l)| {
        let h = l.forward(h);
        if i < last { h.tanh() } else { h }
    })
}

impl ActorCriticConfig {
    /// The networks with initial weights from `seed` (see [`crate::nn::SeqRegressorConfig::init_seeded`]).
    pub fn init_seeded(&self, seed: u64, device: &Device) -> ActorCritic {
        let _alone = crate::nn::INIT.lock().unwrap_or_else(|p| p.into_inner());
        device.seed(seed);
        let net = ActorCritic {
            actor: layers(self.d_obs, &self.hidden, self.d_action, device),
            critic: layers(self.d_obs, &self.hidden, 1, device),
            log_std: Param::from_tensor(Tensor::zeros([self.d_action], device)),
        };
        crate::nn::materialize(&net);
        net
    }
}

impl ActorCritic {
    /// Policy means. # Shapes: `[batch, d_obs]` → `[batch, d_action]`.
    pub fn mean(&self, obs: Tensor<2>) -> Tensor<2> {
        mlp(&self.actor, obs)
    }

    /// Values. # Shapes: `[batch, d_obs]` → `[batch]`.
    pub fn value(&self, obs: Tensor<2>) -> Tensor<1> {
        let v = mlp(&self.critic, obs);
        let [b, _] = v.dims();
        v.reshape([b])
    }

    /// Log σ. # Shapes: `[d_action]`.
    pub fn log_std(&self) -> Tensor<1> {
        self.log_std.val()
    }

    /// The same networks with log σ set to `value` in every component (a generator started from
    /// a cloned policy explores around it instead of with σ = 1).
    pub fn with_log_std(mut self, value: f64) -> ActorCritic {
        let v = self.log_std.val();
        let device = v.device();
        let [d] = v.dims();
        self.log_std = Param::from_tensor(Tensor::full([d], value, &device));
        self
    }

    /// Log-density of `actions` under the policy at `obs`, and the policy's entropy.
    /// # Shapes: `[batch, d_obs]`, `[batch, d_action]` → `[batch]`, scalar `[1]`.
    pub fn log_prob(&self, obs: Tensor<2>, actions: Tensor<2>) -> (Tensor<1>, Tensor<1>) {
        let mean = self.mean(obs);
        let [b, d] = mean.dims();
        let log_std = self.log_std();
        let std = log_std.clone().exp().reshape([1, d]);
        let z = (actions - mean) / std;
        let half_log_2pi = 0.5 * (2.0 * std::f64::consts::PI).ln();
        let log_std_sum = log_std.clone().sum();
        let lp = z.powi_scalar(2).sum_dim(1).reshape([b]).mul_scalar(-0.5)
            - log_std_sum.clone().expand([b])
            - half_log_2pi * d as f64;
        let entropy = log_std_sum.add_scalar((0.5 + half_log_2pi) * d as f64);
        (lp, entropy)
    }

    /// The weights as plain numbers, for rollouts.
    pub fn snapshot(&self) -> Result<Snapshot> {
        let grab = |layers: &[Linear]| -> Result<Vec<DenseLayer>> {
            layers
                .iter()
                .map(|l| {
                    let [d_in, d_out] = l.weight.shape().dims::<2>();
                    let weight = tensor_vec(l.weight.val().into_data())?;
                    let bias = match &l.bias {
                        Some(b) => tensor_vec(b.val().into_data())?,
                        None => vec![0.0; d_out],
                    };
                    Ok(DenseLayer { d_in, d_out, weight, bias })
                })
                .collect()
        };
        Ok(Snapshot {
            actor: grab(&self.actor)?,
            critic: grab(&self.critic)?,
            log_std: tensor_vec(self.log_std().into_data())?,
        })
    }
}

impl ActorCritic {
    /// The mean squared error of the policy means for `rows` observations `x` (row-major) against
    /// `y` (the mean over every element, as `(mean(x) − y)²`), and its gradients as burn's
    /// optimisers take them (tensors on `grad_device`, the training device without autodiff),
    /// computed directly ([`crate::nn::native`]) instead of through the autodiff graph: a
    /// cloning step at these sizes is mostly the graph's bookkeeping.
    pub fn mean_mse_and_grads(
        &self,
        x: &[f32],
        y: &[f32],
        rows: usize,
        grad_device: &Device,
    ) -> Result<(f64, burn::optim::GradientsParams)> {
        mse_and_grads(&self.actor, x, y, rows, grad_device)
    }
}

/// The mean squared error of the tanh MLP `layers`' outputs against `y` and its gradients for
/// those layers only, computed directly.
fn mse_and_grads(
    layers: &[Linear],
    x: &[f32],
    y: &[f32],
    rows: usize,
    grad_device: &Device,
) -> Result<(f64, burn::optim::GradientsParams)> {
    let dense = layers.iter().map(crate::nn::dense_of).collect::<Result<Vec<_>>>()?;
    let (loss, g) = crate::nn::native::NativeMlp { layers: dense, activation: crate::nn::native::Activation::Tanh }
        .mse_and_grads(x, y, rows)?;
    let mut grads = burn::optim::GradientsParams::new();
    for (l, g) in layers.iter().zip(g) {
        crate::nn::put_dense(&mut grads, l, g, grad_device);
    }
    Ok((loss, grads))
}

#[cfg(test)]
impl ActorCritic {
    pub(crate) fn actor_layers(&self) -> &[Linear] {
        &self.actor
    }
    pub(crate) fn critic_layers(&self) -> &[Linear] {
        &self.critic
    }
    pub(crate) fn log_std_id(&self) -> burn::module::ParamId {
        self.log_std.id
    }
}

#[cfg(test)]
impl ActorCritic {
    /// The mean squared error of the values for `rows` observations `x` (row-major) against `y`,
    /// and its gradients (the value network's only) as burn's optimisers take them, computed
    /// directly ([`crate::nn::native`]).
    pub(crate) fn value_mse_and_grads(
        &self,
        x: &[f32],
        y: &[f32],
        rows: usize,
        grad_device: &Device,
    ) -> Result<(f64, burn::optim::GradientsParams)> {
        mse_and_grads(&self.critic, x, y, rows, grad_device)
    }
}

/// One PPO minibatch, row-major: `rows` observations and actions, with the actions' log-densities
/// under the rollout's policy, the (normalised) advantages and the returns.
pub(crate) struct PpoBatch<'a> {
    pub obs: &'a [f32],
    pub actions: &'a [f32],
    pub old_log_probs: &'a [f64],
    pub advantages: &'a [f64],
    pub returns: &'a [f64],
    pub rows: usize,
}

/// The actor-critic's weights as plain numbers, for PPO's updates: the policy mean and value
/// networks and log σ, stepped by [`crate::nn::adam::Adam`] between the rollouts without a
/// burn tensor per operation.
pub(crate) struct PpoNets {
    actor: crate::nn::native::NativeMlp,
    critic: crate::nn::native::NativeMlp,
    log_std: Vec<f32>,
}

/// The gradients of PPO's loss for [`PpoNets`]: per layer of each network, and of log σ.
pub(crate) struct PpoGrads {
    actor: Vec<crate::nn::native::Dense>,
    critic: Vec<crate::nn::native::Dense>,
    log_std: Vec<f32>,
}

/// One of the actor-critic's two networks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Part {
    /// The policy mean.
    Actor,
    /// The value.
    Critic,
}

impl ActorCritic {
    fn layers_of(&self, part: Part) -> &[Linear] {
        match part {
            Part::Actor => &self.actor,
            Part::Critic => &self.critic,
        }
    }

    /// One network's weights as plain numbers.
    pub(crate) fn native_net(&self, part: Part) -> Result<crate::nn::native::NativeMlp> {
        Ok(crate::nn::native::NativeMlp {
            layers: self.layers_of(part).iter().map(crate::nn::dense_of).collect::<Result<Vec<_>>>()?,
            activation: crate::nn::native::Activation::Tanh,
        })
    }

    /// These networks with one of them given the weights of `net` (of the same sizes).
    pub(crate) fn with_native_net(mut self, part: Part, net: &crate::nn::native::NativeMlp) -> ActorCritic {
        let layers = match part {
            Part::Actor => &mut self.actor,
            Part::Critic => &mut self.critic,
        };
        for (l, d) in layers.iter_mut().zip(&net.layers) {
            crate::nn::set_dense(l, d);
        }
        self
    }

    /// The weights as [`PpoNets`].
    pub(crate) fn ppo_nets(&self) -> Result<PpoNets> {
        Ok(PpoNets {
            actor: self.native_net(Part::Actor)?,
            critic: self.native_net(Part::Critic)?,
            log_std: crate::nn::native::read(&self.log_std)?,
        })
    }

    /// These networks with the weights of `nets` (of the same sizes).
    pub(crate) fn with_ppo_nets(self, nets: &PpoNets) -> ActorCritic {
        let mut net = self.with_native_net(Part::Actor, &nets.actor).with_native_net(Part::Critic, &nets.critic);
        let device = net.log_std.val().device();
        let d = nets.log_std.len();
        net.log_std = Param::from_tensor(Tensor::from_data(TensorData::new(nets.log_std.clone(), [d]), &device));
        net
    }
}

#[cfg(test)]
impl ActorCritic {
    /// PPO's loss on a minibatch and its gradients as burn's optimisers take them (tensors on
    /// `grad_device`), as [`PpoNets::loss_and_grads`] computes them.
    pub(crate) fn ppo_loss_and_grads(
        &self,
        b: &PpoBatch,
        clip: f64,
        vf_coef: f64,
        ent_coef: f64,
        grad_device: &Device,
    ) -> Result<(f64, burn::optim::GradientsParams)> {
        let (loss, g) = self.ppo_nets()?.loss_and_grads(b, clip, vf_coef, ent_coef)?;
        let mut grads = burn::optim::GradientsParams::new();
        for (layers, g) in [(&self.actor, g.actor), (&self.critic, g.critic)] {
            for (l, g) in layers.iter().zip(g) {
                crate::nn::put_dense(&mut grads, l, g, grad_device);
            }
        }
        let d = g.log_std.len();
        crate::nn::native::register(&mut grads, self.log_std.id, g.log_std, [d], grad_device);
        Ok((loss, grads))
    }
}

impl PpoNets {
    /// PPO's loss on a minibatch (the clipped surrogate's negative mean, plus `vf_coef` times the
    /// value's mean squared error, minus `ent_coef` times the entropy) and its gradients,
    /// computed directly instead of through an autodiff graph. Where the clipped term is the
    /// smaller, its gradient is zero (the ratio is then outside the clip range).
    pub(crate) fn loss_and_grads(
        &self,
        b: &PpoBatch,
        clip: f64,
        vf_coef: f64,
        ent_coef: f64,
    ) -> Result<(f64, PpoGrads)> {
        let (actor, critic, log_std) = (&self.actor, &self.critic, &self.log_std);
        let (n, d) = (b.rows, log_std.len());
        if n == 0
            || b.actions.len() != n * d
            || [b.old_log_probs.len(), b.advantages.len(), b.returns.len()].iter().any(|&l| l != n)
        {
            return Err(Error::invalid(
                "PPO minibatch",
                format!(
                    "{} actions, {} log-densities, {} advantages and {} returns for {n} rows of {d} action components",
                    b.actions.len(),
                    b.old_log_probs.len(),
                    b.advantages.len(),
                    b.returns.len()
                ),
            ));
        }
        let at = actor.forward_tape(b.obs, n)?;
        let ct = critic.forward_tape(b.obs, n)?;
        let inv_var: Vec<f64> = log_std.iter().map(|l| (-2.0 * *l as f64).exp()).collect();
        let log_std_sum: f64 = log_std.iter().map(|l| *l as f64).sum();
        let half_log_2pi = 0.5 * (2.0 * std::f64::consts::PI).ln();
        let rows = n as f64;
        let (mut policy, mut d_mean, mut d_log_std) = (0.0, vec![0.0f32; n * d], vec![0.0f64; d]);
        for i in 0..n {
            let (mu, a) = (&at.out[i * d..(i + 1) * d], &b.actions[i * d..(i + 1) * d]);
            let e: Vec<f64> = a.iter().zip(mu).map(|(a, m)| (*a - *m) as f64).collect();
            let q: f64 = e.iter().zip(&inv_var).map(|(e, iv)| e * e * iv).sum();
            let log_prob = -0.5 * q - log_std_sum - half_log_2pi * d as f64;
            let ratio = (log_prob - b.old_log_probs[i]).exp();
            let adv = b.advantages[i];
            let (unclipped, clipped) = (ratio * adv, ratio.clamp(1.0 - clip, 1.0 + clip) * adv);
            policy -= unclipped.min(clipped) / rows;
            // d loss / d log π(a|s) for this row.
            let g = if unclipped <= clipped { -ratio * adv / rows } else { 0.0 };
            for j in 0..d {
                d_mean[i * d + j] = (g * e[j] * inv_var[j]) as f32;
                d_log_std[j] += g * (e[j] * e[j] * inv_var[j] - 1.0);
            }
        }
        let entropy = log_std_sum + (0.5 + half_log_2pi) * d as f64;
        d_log_std.iter_mut().for_each(|g| *g -= ent_coef);
        let mut value = 0.0;
        let d_value: Vec<f32> = ct
            .out
            .iter()
            .zip(b.returns)
            .map(|(v, r)| {
                let e = *v as f64 - r;
                value += e * e / rows;
                (vf_coef * 2.0 * e / rows) as f32
            })
            .collect();
        let grads = PpoGrads {
            actor: actor.backward(&at, d_mean)?,
            critic: critic.backward(&ct, d_value)?,
            log_std: d_log_std.iter().map(|g| *g as f32).collect(),
        };
        Ok((policy + vf_coef * value - ent_coef * entropy, grads))
    }

    /// Adds `weight` times the gradient of the policy means' mean squared error at `rows`
    /// observations `x` against `y` (row-major) to `grads`' policy part.
    pub(crate) fn add_mean_mse(
        &self,
        x: &[f32],
        y: &[f32],
        rows: usize,
        weight: f64,
        grads: &mut PpoGrads,
    ) -> Result<()> {
        let (_, g) = self.actor.mse_and_grads(x, y, rows)?;
        let w = weight as f32;
        for (a, b) in grads.actor.iter_mut().zip(g) {
            a.w.iter_mut().zip(&b.w).for_each(|(p, q)| *p += w * q);
            a.b.iter_mut().zip(&b.b).for_each(|(p, q)| *p += w * q);
        }
        Ok(())
    }

    /// One Adam step of every weight (slots: each layer's weights then bias, the policy's layers
    /// first, then the value network's, then log σ).
    pub(crate) fn adam_step(&mut self, adam: &mut crate::nn::adam::Adam, lr: f64, g: &PpoGrads) -> Result<()> {
        let slot = self.actor.adam_step(adam, lr, &g.actor, 0)?;
        let slot = self.critic.adam_step(adam, lr, &g.critic, slot)?;
        adam.step(slot, lr, &mut self.log_std, &g.log_std)
    }
}

impl ActorCritic {
    /// The policy (mean network and log σ) as TRPO's flat actor, the same function in f64.
    pub fn to_flat(&self) -> Result<super::actor::FlatActor> {
        let snap = self.snapshot()?;
        let mut widths = vec![snap.actor[0].d_in];
        let mut theta = Vec::new();
        for l in &snap.actor {
            widths.push(l.d_out);
            theta.extend(l.weight.iter().map(|v| *v as f64));
            theta.extend(l.bias.iter().map(|v| *v as f64));
        }
        theta.extend(snap.log_std.iter().map(|v| *v as f64));
        Ok(super::actor::FlatActor { widths, theta })
    }

    /// These networks with the policy (mean network and log σ) replaced by `flat`'s, which must
    /// have the same widths; the value network is kept.
    pub fn with_flat(mut self, flat: &super::actor::FlatActor) -> Result<ActorCritic> {
        let device = self.log_std.val().device();
        let ours: Vec<usize> = std::iter::once(self.actor[0].weight.shape().dims::<2>()[0])
            .chain(self.actor.iter().map(|l| l.weight.shape().dims::<2>()[1]))
            .collect();
        if ours != flat.widths || flat.theta.len() != super::actor::FlatActor::size(&flat.widths) {
            return Err(Error::invalid(
                "policy",
                format!("a flat actor of widths {:?} does not fit a network of widths {ours:?}", flat.widths),
            ));
        }
        let mut at = 0;
        let mut take = |n: usize| -> Vec<f32> {
            let v = flat.theta[at..at + n].iter().map(|v| *v as f32).collect();
            at += n;
            v
        };
        for (l, w) in self.actor.iter_mut().zip(flat.widths.windows(2)) {
            let d = crate::nn::native::Dense { d_in: w[0], d_out: w[1], w: take(w[0] * w[1]), b: take(w[1]) };
            crate::nn::set_dense(l, &d);
        }
        let d = flat.d_action();
        self.log_std = Param::from_tensor(Tensor::from_data(TensorData::new(take(d), [d]), &device));
        Ok(self)
    }
}

fn tensor_vec(d: TensorData) -> Result<Vec<f32>> {
    d.try_to_vec::<f32>().map_err(|e| Error::invalid("tensor", format!("{e:?}")))
}

/// One dense layer's weights, `[d_in, d_out]` row-major.
#[derive(Clone, Debug)]
pub struct DenseLayer {
    d_in: usize,
    d_out: usize,
    weight: Vec<f32>,
    bias: Vec<f32>,
}

/// An actor-critic's weights, evaluated in plain Rust (f32, as burn computes).
#[derive(Clone, Debug)]
pub struct Snapshot {
    actor: Vec<DenseLayer>,
    critic: Vec<DenseLayer>,
    /// Log σ per action component.
    pub log_std: Vec<f32>,
}

/// The MLP's output at one input: each layer's sum in input order, as burn's f32 layers do
/// it, tanh between the layers. With AVX2 the same arithmetic runs eight outputs at a time
/// (multiplications and additions rounded separately, never fused: the same numbers).
fn dense(layers: &[DenseLayer], x: &[f64]) -> Vec<f64> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        #[target_feature(enable = "avx2")]
        unsafe fn wide(layers: &[DenseLayer], x: &[f64]) -> Vec<f64> {
            dense_body(layers, x)
        }
        // SAFETY: the processor has AVX2 (checked above).
        return unsafe { wide(layers, x) };
    }
    dense_body(layers, x)
}

#[inline(always)]
fn dense_body(layers: &[DenseLayer], x: &[f64]) -> Vec<f64> {
    let mut h: Vec<f32> = x.iter().map(|v| *v as f32).collect();
    let last = layers.len() - 1;
    for (i, l) in layers.iter().enumerate() {
        let mut out = l.bias.clone();
        for (j, hj) in h.iter().enumerate().take(l.d_in) {
            let row = &l.weight[j * l.d_out..(j + 1) * l.d_out];
            for (o, w) in out.iter_mut().zip(row) {
                *o += hj * w;
            }
        }
        if i < last {
            out.iter_mut().for_each(|v| *v = v.tanh());
        }
        h = out;
    }
    h.into_iter().map(f64::from).collect()
}

impl Snapshot {
    /// The policy mean at `obs`.
    pub fn mean(&self, obs: &[f64]) -> Vec<f64> {
        dense(&self.actor, obs)
    }

    /// The policy means at many observations by one batched pass (matrix products and the
    /// vectorised tanh of [`crate::nn::native`], as the direct training step computes them):
    /// the same function as [`Snapshot::mean`] up to f32 rounding, `[obs.len(), d_action]`.
    pub fn means(&self, obs: &[&[f64]]) -> Result<Vec<Vec<f64>>> {
        use crate::nn::native::{Activation, Dense, NativeMlp};
        let (Some(first), Some(last)) = (self.actor.first(), self.actor.last()) else {
            return Err(Error::invalid("policy", "no layers"));
        };
        if obs.is_empty() {
            return Ok(Vec::new());
        }
        if let Some(o) = obs.iter().find(|o| o.len() != first.d_in) {
            return Err(Error::invalid(
                "policy",
                format!("an observation of {} numbers for a network of {} inputs", o.len(), first.d_in),
            ));
        }
        let net = NativeMlp {
            layers: self
                .actor
                .iter()
                .map(|l| Dense { d_in: l.d_in, d_out: l.d_out, w: l.weight.clone(), b: l.bias.clone() })
                .collect(),
            activation: Activation::Tanh,
        };
        let x: Vec<f32> = obs.iter().flat_map(|o| o.iter().map(|v| *v as f32)).collect();
        let out = net.forward_tape(&x, obs.len())?.out;
        Ok(out.chunks(last.d_out).map(|r| r.iter().map(|v| f64::from(*v)).collect()).collect())
    }

    /// The value at `obs`.
    pub fn value(&self, obs: &[f64]) -> f64 {
        dense(&self.critic, obs)[0]
    }

    /// The log-density of `action` at `obs`.
    pub fn log_prob(&self, obs: &[f64], action: &[f64]) -> f64 {
        self.log_prob_at_mean(&self.mean(obs), action)
    }

    /// The log-density of `action` where the policy's mean is `mean`.
    pub fn log_prob_at_mean(&self, mean: &[f64], action: &[f64]) -> f64 {
        let half_log_2pi = 0.5 * (2.0 * std::f64::consts::PI).ln();
        mean.iter()
            .zip(action)
            .zip(&self.log_std)
            .map(|((m, a), ls)| {
                let ls = *ls as f64;
                let z = (a - m) / ls.exp();
                -0.5 * z * z - ls - half_log_2pi
            })
            .sum()
    }
}

impl super::rollout::GaussianPolicy for Snapshot {
    fn mean(&self, obs: &[f64]) -> Vec<f64> {
        Snapshot::mean(self, obs)
    }

    fn log_std(&self) -> Vec<f64> {
        self.log_std.iter().map(|l| *l as f64).collect()
    }

    fn log_prob_at_mean(&self, mean: &[f64], action: &[f64]) -> f64 {
        Snapshot::log_prob_at_mean(self, mean, action)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::optim::GradientsParams;

    /// The direct gradients of the cloning loss equal burn's autodiff through the same network.
    #[test]
    fn direct_mean_gradients_match_autodiff() {
        let dev = crate::nn::device(3);
        let net = ActorCriticConfig::new(5, 3).with_hidden(vec![7, 6]).init_seeded(9, &dev);
        let rows = 11;
        let x: Vec<f32> = (0..rows * 5).map(|i| ((i * 13) as f32 * 0.37).sin() * 2.0).collect();
        let y: Vec<f32> = (0..rows * 3).map(|i| ((i * 7) as f32 * 0.21).cos()).collect();
        let tensor = |v: &[f32], d: usize| Tensor::<2>::from_data(TensorData::new(v.to_vec(), [v.len() / d, d]), &dev);
        let loss = (net.mean(tensor(&x, 5)) - tensor(&y, 3)).powi_scalar(2).mean();
        let loss_a = loss.clone().into_scalar::<f32>() as f64;
        let grads_a = GradientsParams::from_grads(loss.backward(), &net);
        let (loss_n, grads_n) = net.mean_mse_and_grads(&x, &y, rows, &dev.clone().without_autodiff()).unwrap();
        assert!((loss_a - loss_n).abs() <= 1e-5 * loss_a, "loss {loss_a} vs {loss_n}");
        assert_eq!(grads_n.len(), 2 * net.actor.len());
        let values = crate::nn::native::grad_values;
        for (k, l) in net.actor.iter().enumerate() {
            let bias = l.bias.as_ref().expect("biased layers");
            for (id, rank, what) in [(l.weight.id, 2, "weight"), (bias.id, 1, "bias")] {
                let (a, n) = (values(&grads_a, id, rank), values(&grads_n, id, rank));
                assert_eq!(a.len(), n.len());
                let scale = a.iter().fold(1e-4f32, |m, v| m.max(v.abs()));
                for (i, (p, q)) in a.iter().zip(&n).enumerate() {
                    assert!((p - q).abs() <= 1e-4 * scale, "layer {k} {what}[{i}]: autodiff {p}, direct {q}");
                }
            }
        }
        // A minibatch that does not fit the network is an error, not a panic.
        assert!(net.mean_mse_and_grads(&x[1..], &y, rows, &dev).is_err());
    }

    /// The batched means equal the per-state ones to f32 rounding; a misfit observation is an
    /// error.
    #[test]
    fn batched_means_equal_the_per_state_ones() {
        let dev = crate::nn::device(3);
        let snap = ActorCriticConfig::new(4, 2).with_hidden(vec![16, 9]).init_seeded(5, &dev).snapshot().unwrap();
        let obs: Vec<Vec<f64>> =
            (0..37).map(|i| (0..4).map(|j| ((i * 4 + j) as f64 * 0.71).sin() * 3.0).collect()).collect();
        let refs: Vec<&[f64]> = obs.iter().map(Vec::as_slice).collect();
        let batched = snap.means(&refs).unwrap();
        assert_eq!(batched.len(), obs.len());
        for (o, b) in obs.iter().zip(&batched) {
            for (p, q) in snap.mean(o).iter().zip(b) {
                assert!((p - q).abs() <= 1e-5 * (1.0 + p.abs()), "{p} against {q}");
            }
        }
        assert!(snap.means(&[&[1.0, 2.0]]).is_err());
        assert!(snap.means(&[]).unwrap().is_empty());
    }
}
