//! AIRL (Fu et al. 2018) with a PPO generator, as `imitation` runs it: the discriminator's
//! logit is f(s, s′) − log π(a|s) with f(s, s′) = g(s) + γ h(s′) − h(s) (state-only reward g,
//! shaping potential h, both ReLU MLPs 32-32), trained by the logistic loss to tell expert from
//! generator transitions; the generator's reward is log D − log(1 − D), that same logit. Each
//! round collects one PPO rollout, takes `disc_updates` discriminator steps on minibatches of
//! expert and newest generator transitions, relabels the rollout's rewards and runs the PPO
//! update. The environment's reward is never used for learning (only reported).

use std::path::Path;
use std::time::Instant;

use burn::optim::GradientsParams;
use burn::prelude::*;
use rand::rngs::ChaCha12Rng;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};
use virl_env::Env;

use super::actor::FlatActor;
use super::gae::gae;
use super::policy::{ActorCritic, ActorCriticConfig, Snapshot};
use super::ppo::{BcTerm, PpoConfig, update};
use super::rollout::{GaussianPolicy, Runner, RunnerPlace, normal};
use super::trpo::{TrpoConfig, policy_step, regress_values};
use crate::nn::native::{Activation, NativeMlp};
use crate::nn::train::load_module;
use crate::nn::{Mlp, MlpConfig};
use crate::{Error, Result};

/// States and next states of transitions, one row each ([`Observed::observed`]).
pub type StateRows = (Vec<Vec<f64>>, Vec<Vec<f64>>);

/// Expert transitions (s, a, s′).
#[derive(Clone, Debug, Default)]
pub struct Demos {
    /// States.
    pub states: Vec<Vec<f64>>,
    /// Actions.
    pub actions: Vec<Vec<f64>>,
    /// Next states.
    pub next_states: Vec<Vec<f64>>,
}

/// AIRL's settings (imitation's AIRL tutorial for Pendulum, one environment).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AirlConfig {
    /// The generator's learner: `ppo` (the default, as `imitation`'s tutorial) or `trpo` (the
    /// paper's; its settings under `trpo`).
    pub generator: GeneratorKind,
    /// TRPO's settings when `generator` is `trpo` (sb3-contrib's defaults, γ 0.95 as the
    /// tutorial's generator): rollout size, discount, GAE, the KL-bounded step, the value
    /// regression.
    pub trpo: TrpoConfig,
    /// The generator's PPO settings.
    pub ppo: PpoConfig,
    /// Discriminator steps per round.
    pub disc_updates: usize,
    /// Expert and generator transitions per discriminator step (each).
    pub disc_batch: usize,
    /// The discriminator's Adam learning rate.
    pub disc_learning_rate: f64,
    /// Discount of the shaping term (the generator's γ).
    pub gamma: f64,
    /// Hidden widths of the reward g and the shaping potential h (imitation: 32, 32).
    pub disc_hidden: Vec<usize>,
    /// The reward and the potential see only the first this many state components (all when
    /// null): a policy's input may carry extras that would tell expert from generator for the
    /// wrong reason (e.g. the jitter of a perceived previous action).
    pub disc_inputs: Option<usize>,
    /// What the reward and the potential see instead, when set: each row a weight per state
    /// component, the discriminator's input j the row's weighted sum (e.g. the object's position
    /// relative to the end effector). Overrides `disc_inputs`.
    pub disc_projection: Option<Vec<Vec<f64>>>,
    /// Rounds at the start in which the generator's update trains only its value network (the
    /// advantages zeroed): a generator started from a cloned policy is not pushed around by a
    /// critic that has not learnt anything yet.
    pub value_warmup_rounds: usize,
    /// Gaussian noise (σ per state component, in the environment's units) added to the
    /// generator's states where the discriminator and the learned reward see them (not where the
    /// policy does): expert states measured by a noisy sensor are otherwise told apart from a
    /// simulator's exact ones by their noise alone. Null: none.
    pub generator_state_noise: Option<Vec<f64>>,
    /// With the PPO generator: the weight of a behaviour-cloning term in its loss, the mean
    /// squared error of the policy's means at expert states against the expert's actions, on
    /// as many expert pairs as each PPO minibatch has rows (0: none, imitation's AIRL). It keeps
    /// a generator started from a cloned policy near the demonstrations while the learned
    /// reward shapes it.
    pub bc_weight: f64,
}

impl Default for AirlConfig {
    fn default() -> Self {
        AirlConfig {
            generator: GeneratorKind::Ppo,
            trpo: TrpoConfig { gamma: 0.95, ..TrpoConfig::default() },
            ppo: PpoConfig {
                learning_rate: 5e-4,
                gamma: 0.95,
                clip_range: 0.1,
                vf_coef: 0.1,
                n_epochs: 5,
                ..PpoConfig::default()
            },
            disc_updates: 16,
            disc_batch: 512,
            disc_learning_rate: 1e-3,
            gamma: 0.95,
            disc_hidden: vec![32, 32],
            disc_inputs: None,
            disc_projection: None,
            value_warmup_rounds: 0,
            generator_state_noise: None,
            bc_weight: 0.0,
        }
    }
}

/// The generator's learner.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GeneratorKind {
    /// PPO, the clipped objective.
    Ppo,
    /// TRPO, the natural gradient with a KL-bounded line search.
    Trpo,
}

impl AirlConfig {
    /// Steps per round (the generator's rollout).
    pub fn rollout_steps(&self) -> usize {
        match self.generator {
            GeneratorKind::Ppo => self.ppo.n_steps,
            GeneratorKind::Trpo => self.trpo.n_steps,
        }
    }

    /// Checks the generator's settings.
    pub fn validate(&self) -> Result<()> {
        if !self.bc_weight.is_finite() || self.bc_weight < 0.0 {
            return Err(Error::invalid("bc_weight", format!("{}: must be finite and not negative", self.bc_weight)));
        }
        if self.bc_weight > 0.0 && self.generator != GeneratorKind::Ppo {
            return Err(Error::invalid("bc_weight", "works with the PPO generator only (generator: ppo)"));
        }
        match self.generator {
            GeneratorKind::Ppo => self.ppo.validate(),
            GeneratorKind::Trpo => self.trpo.validate(),
        }
    }
}

/// The generator as it learns.
enum Generator {
    Ppo(ActorCritic),
    /// The policy as TRPO's flat actor; the value network is the critic of the actor-critic.
    Trpo {
        actor: FlatActor,
        critic: ActorCritic,
    },
}

impl Generator {
    /// The generator as an actor-critic (its policy and value networks).
    fn model(&self) -> Result<ActorCritic> {
        match self {
            Generator::Ppo(m) => Ok(m.clone()),
            Generator::Trpo { actor, critic } => critic.clone().with_flat(actor),
        }
    }

    /// What acts in the rollouts.
    fn acting(&self) -> Result<Acting> {
        Ok(match self {
            Generator::Ppo(m) => Acting::Net(m.snapshot()?),
            Generator::Trpo { actor, critic } => Acting::Flat(actor.clone(), critic.snapshot()?),
        })
    }
}

/// A generator's policy and values in plain Rust.
enum Acting {
    Net(Snapshot),
    Flat(FlatActor, Snapshot),
}

impl Acting {
    fn value(&self, obs: &[f64]) -> f64 {
        match self {
            Acting::Net(s) | Acting::Flat(_, s) => s.value(obs),
        }
    }

    /// The policy means at many states by one batched pass.
    fn means(&self, states: &[&[f64]]) -> Result<Vec<Vec<f64>>> {
        match self {
            Acting::Net(s) => s.means(states),
            Acting::Flat(a, _) => Ok(a.means(&states.iter().map(|s| s.to_vec()).collect::<Vec<_>>())),
        }
    }
}

impl GaussianPolicy for Acting {
    fn mean(&self, obs: &[f64]) -> Vec<f64> {
        match self {
            Acting::Net(s) => GaussianPolicy::mean(s, obs),
            Acting::Flat(a, _) => a.mean(obs),
        }
    }

    fn log_std(&self) -> Vec<f64> {
        match self {
            Acting::Net(s) => GaussianPolicy::log_std(s),
            Acting::Flat(a, _) => a.log_std().to_vec(),
        }
    }

    fn log_prob_at_mean(&self, mean: &[f64], action: &[f64]) -> f64 {
        match self {
            Acting::Net(s) => s.log_prob_at_mean(mean, action),
            Acting::Flat(a, _) => a.log_prob_at_mean(mean, action),
        }
    }
}

/// The reward and shaping networks.
#[derive(Module, Debug)]
pub struct Discriminator {
    g: Mlp,
    h: Mlp,
}

impl Discriminator {
    /// f(s, s′) = g(s) + γ h(s′) − h(s). # Shapes: `[batch, d_obs]` twice → `[batch]`.
    pub fn f(&self, s: Tensor<2>, next: Tensor<2>, gamma: f64) -> Tensor<1> {
        let [b, _] = s.dims();
        let out = self.g.forward(s.clone()) + self.h.forward(next).mul_scalar(gamma) - self.h.forward(s);
        out.reshape([b])
    }

    /// The learned reward g(s) (without shaping). # Shapes: `[batch, d_obs]` → `[batch]`.
    pub fn reward(&self, s: Tensor<2>) -> Tensor<1> {
        let [b, _] = s.dims();
        self.g.forward(s).reshape([b])
    }

    /// The two networks as plain numbers.
    pub(crate) fn nets(&self) -> Result<DiscNets> {
        let net = |m: &Mlp| -> Result<NativeMlp> {
            Ok(NativeMlp {
                layers: m.layers().iter().map(crate::nn::dense_of).collect::<Result<Vec<_>>>()?,
                activation: Activation::Relu,
            })
        };
        Ok(DiscNets { g: net(&self.g)?, h: net(&self.h)? })
    }

    /// The discriminator with the weights of `nets` (of the same sizes).
    pub(crate) fn with_nets(self, nets: &DiscNets) -> Discriminator {
        Discriminator { g: self.g.with_native(&nets.g), h: self.h.with_native(&nets.h) }
    }

    /// f(s, s′) for `rows` rows of what the discriminator sees (`[rows, k]` row-major, twice),
    /// computed directly ([`crate::nn::native`]); the same function as [`Discriminator::f`] up
    /// to float rounding.
    pub fn f_rows(&self, s: &[f32], next: &[f32], rows: usize, gamma: f64) -> Result<Vec<f64>> {
        self.nets()?.f_rows(s, next, rows, gamma)
    }

    /// [`DiscNets::step`]'s loss, accuracy and gradients, the gradients as burn's optimisers
    /// take them (tensors on `grad_device`, the training device without autodiff).
    pub fn loss_and_grads(
        &self,
        expert: &DiscRows<'_>,
        generator: &DiscRows<'_>,
        gamma: f64,
        grad_device: &Device,
    ) -> Result<DiscStep> {
        let step = self.nets()?.step(expert, generator, gamma)?;
        let mut grads = GradientsParams::new();
        for (mlp, g) in [(&self.g, step.g), (&self.h, step.h)] {
            for (l, dl) in mlp.layers().iter().zip(g) {
                crate::nn::put_dense(&mut grads, l, dl, grad_device);
            }
        }
        Ok(DiscStep { loss: step.loss, accuracy: step.accuracy, grads })
    }
}

/// The discriminator's networks g and h as plain numbers: its training steps them directly
/// ([`crate::nn::adam::Adam`], burn's arithmetic), without a burn tensor per operation.
pub(crate) struct DiscNets {
    g: NativeMlp,
    h: NativeMlp,
}

/// What [`DiscNets::step`] computes.
pub(crate) struct NativeDiscStep {
    loss: f64,
    accuracy: f64,
    /// Per layer of g, then of h.
    g: Vec<crate::nn::native::Dense>,
    h: Vec<crate::nn::native::Dense>,
}

impl DiscNets {
    /// f(s, s′) for `rows` rows (see [`Discriminator::f_rows`]).
    pub(crate) fn f_rows(&self, s: &[f32], next: &[f32], rows: usize, gamma: f64) -> Result<Vec<f64>> {
        let (g, h) = (&self.g, &self.h);
        let (gs, hs, hn) = (g.forward_tape(s, rows)?, h.forward_tape(s, rows)?, h.forward_tape(next, rows)?);
        Ok((0..rows).map(|i| gs.out[i] as f64 + gamma * hn.out[i] as f64 - hs.out[i] as f64).collect())
    }

    /// One discriminator step's logistic loss (expert logits labelled 1, the generator's 0:
    /// −mean log σ(expert) − mean log σ(−generator)), its accuracy (expert logit > 0,
    /// generator logit < 0), and the gradients, computed directly instead of through the
    /// autodiff graph. The logit is f(s, s′) − log π(a|s).
    pub(crate) fn step(&self, expert: &DiscRows<'_>, generator: &DiscRows<'_>, gamma: f64) -> Result<NativeDiscStep> {
        let (g, h) = (&self.g, &self.h);
        let k = g.layers.first().map_or(0, |l| l.d_in);
        let (ne, ng) = (expert.log_probs.len(), generator.log_probs.len());
        for (what, r) in [("expert", expert), ("generator", generator)] {
            if r.log_probs.is_empty() || r.s.len() != r.log_probs.len() * k || r.next.len() != r.s.len() {
                return Err(Error::invalid(
                    "discriminator batch",
                    format!("{what}: {} and {} inputs for {} rows of {k}", r.s.len(), r.next.len(), r.log_probs.len()),
                ));
            }
        }
        // Expert rows first, then the generator's, through each network once.
        let rows = ne + ng;
        let s: Vec<f32> = expert.s.iter().chain(generator.s).copied().collect();
        let next: Vec<f32> = expert.next.iter().chain(generator.next).copied().collect();
        let (gs, hs, hn) = (g.forward_tape(&s, rows)?, h.forward_tape(&s, rows)?, h.forward_tape(&next, rows)?);
        // softplus(x) = −log σ(−x), computed without overflow.
        let softplus = |x: f64| x.max(0.0) + (-x.abs()).exp().ln_1p();
        let sigmoid = |x: f64| 1.0 / (1.0 + (-x).exp());
        let (mut loss, mut right) = (0.0, 0usize);
        let mut d = vec![0.0f32; rows];
        for i in 0..rows {
            let lp = if i < ne { expert.log_probs[i] } else { generator.log_probs[i - ne] };
            let logit = gs.out[i] as f64 + gamma * hn.out[i] as f64 - hs.out[i] as f64 - lp;
            if i < ne {
                loss += softplus(-logit) / ne as f64;
                right += usize::from(logit > 0.0);
                d[i] = (-sigmoid(-logit) / ne as f64) as f32;
            } else {
                loss += softplus(logit) / ng as f64;
                right += usize::from(logit < 0.0);
                d[i] = (sigmoid(logit) / ng as f64) as f32;
            }
        }
        let d_g = g.backward(&gs, d.clone())?;
        let d_hs = h.backward(&hs, d.iter().map(|v| -v).collect())?;
        let d_hn = h.backward(&hn, d.iter().map(|v| (gamma * *v as f64) as f32).collect())?;
        let d_h = d_hs
            .into_iter()
            .zip(d_hn)
            .map(|(mut a, b)| {
                a.w.iter_mut().zip(&b.w).for_each(|(x, y)| *x += y);
                a.b.iter_mut().zip(&b.b).for_each(|(x, y)| *x += y);
                a
            })
            .collect();
        Ok(NativeDiscStep { loss, accuracy: right as f64 / rows as f64, g: d_g, h: d_h })
    }

    /// One Adam step of both networks (slots: g's layers, then h's).
    pub(crate) fn adam_step(&mut self, adam: &mut crate::nn::adam::Adam, lr: f64, step: &NativeDiscStep) -> Result<()> {
        let slot = self.g.adam_step(adam, lr, &step.g, 0)?;
        self.h.adam_step(adam, lr, &step.h, slot)?;
        Ok(())
    }
}

/// Transitions as the discriminator sees them: states and next states (`[rows, k]` row-major,
/// f32) and the actions' log-densities under the generator's policy.
pub struct DiscRows<'a> {
    /// States.
    pub s: &'a [f32],
    /// Next states.
    pub next: &'a [f32],
    /// log π(a|s), one per row.
    pub log_probs: &'a [f64],
}

/// What [`Discriminator::loss_and_grads`] computes.
pub struct DiscStep {
    /// The logistic loss.
    pub loss: f64,
    /// The share of rows on the right side of 0.
    pub accuracy: f64,
    /// The gradients of the loss.
    pub grads: GradientsParams,
}

/// What an AIRL run did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AirlReport {
    /// Environment steps taken.
    pub timesteps: usize,
    /// Environment steps per wall second.
    pub timesteps_per_second: f64,
    /// Discriminator loss after each round's updates.
    pub disc_loss: Vec<f64>,
    /// Discriminator accuracy (expert logit > 0, generator logit < 0) per round.
    pub disc_accuracy: Vec<f64>,
    /// Mean true return of each rollout's finished episodes (evaluation only).
    pub true_returns: Vec<f64>,
    /// TRPO generator: each round's policy-step KL (0 when the line search kept the old policy
    /// or during the value warm-up); empty with PPO.
    pub step_kl: Vec<f64>,
}

/// The discriminator's view of states, `[states.len(), k]` row-major: projected, or their
/// first `k` components.
fn disc_view(states: &[Vec<f64>], projection: Option<&[Vec<f64>]>, k: usize) -> Vec<f32> {
    match projection {
        Some(p) => states
            .iter()
            .flat_map(|r| p.iter().map(|w| w.iter().zip(r.iter()).map(|(a, b)| a * b).sum::<f64>() as f32))
            .collect(),
        None => states.iter().flat_map(|r| r[..k].iter().map(|x| *x as f32)).collect(),
    }
}

/// The rows `idx` of a `[n, k]` row-major view.
fn gather(view: &[f32], idx: &[usize], k: usize) -> Vec<f32> {
    idx.iter().flat_map(|&i| view[i * k..(i + 1) * k].iter().copied()).collect()
}

/// What the discriminator sees of an environment's transitions, when that is not the
/// learner's own observation: an environment watched by a camera reports the states an
/// observer perceived, as the expert's demonstrations were perceived.
pub trait Observed {
    /// The observed states and next states of the last `n` transitions stepped (in the
    /// learner's units), or `None` to use the learner's own observations.
    fn observed(&mut self, n: usize) -> Result<Option<StateRows>> {
        let _ = n;
        Ok(None)
    }
}

impl Observed for virl_env::pendulum::Pendulum {}

/// Trains a policy for `env` from `demos` by AIRL for `timesteps` steps.
pub fn train_airl<E: Env + Observed>(
    env: &mut E,
    demos: &Demos,
    cfg: &AirlConfig,
    timesteps: usize,
    seed: u64,
    device: &Device,
    progress: impl FnMut(usize),
) -> Result<(ActorCritic, Discriminator, AirlReport)> {
    let model =
        ActorCriticConfig::new(env.observation_space().dim(), env.action_space().dim()).init_seeded(seed, device);
    train_airl_from(env, demos, cfg, model, timesteps, seed, device, None, progress, |_, _, _| Ok(()))
}

/// Where [`train_airl_from`] keeps its checkpoint, and whether it continues from it.
#[derive(Clone, Copy, Debug)]
pub struct AirlCheckpoint<'a> {
    /// The folder. After every round: a folder `round-NNNNNN` with the generator
    /// (`generator.bpk`: the actor-critic, TRPO's critic), the discriminator and both
    /// optimisers (and what the caller's `after_round` adds), then `state.json` naming it,
    /// replaced atomically and written last; older round folders are then removed.
    pub dir: &'a Path,
    /// Continue from the checkpoint there (an error if there is none, or if it was made with
    /// other settings, another seed or other expert transitions); a resumed run may ask for
    /// more timesteps, to train on.
    pub resume: bool,
}

impl AirlCheckpoint<'_> {
    /// The round folder the checkpoint in `dir` names, if there is one (for a caller's own
    /// files beside the learner's).
    pub fn round_dir(dir: &Path) -> Result<Option<std::path::PathBuf>> {
        let path = dir.join("state.json");
        if !path.is_file() {
            return Ok(None);
        }
        Ok(Some(dir.join(read_loop_state(&path)?.round_dir)))
    }
}

/// A ChaCha12 generator's state, exactly (the word position as a decimal string: JSON numbers
/// stop at 64 bits).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct RngState {
    seed: [u8; 32],
    stream: u64,
    word_pos: String,
}

impl RngState {
    fn of(r: &ChaCha12Rng) -> RngState {
        RngState { seed: r.get_seed(), stream: r.get_stream(), word_pos: r.get_word_pos().to_string() }
    }

    fn restore(&self, path: &Path) -> Result<ChaCha12Rng> {
        let pos: u128 =
            self.word_pos.parse().map_err(|e| Error::file(path, format!("word_pos {:?}: {e}", self.word_pos)))?;
        let mut r = ChaCha12Rng::from_seed(self.seed);
        r.set_stream(self.stream);
        r.set_word_pos(pos);
        Ok(r)
    }
}

/// The AIRL loop's state between rounds (`state.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct AirlLoopState {
    config: AirlConfig,
    seed: u64,
    expert_transitions: usize,
    d_obs: usize,
    round_dir: String,
    report: AirlReport,
    rng: RngState,
    noise_rng: RngState,
    runner: RunnerPlace,
    /// TRPO's policy (its flat parameters, exact).
    trpo_theta: Option<Vec<f64>>,
}

fn read_loop_state(path: &Path) -> Result<AirlLoopState> {
    serde_json::from_str(&virl_env::fsio::read_text(path, 1 << 30)?)
        .map_err(|e| Error::file(path, format!("not an AIRL checkpoint: {e}")))
}

/// [`train_airl`] from a given generator (e.g. a cloned policy), with a checkpoint after every
/// round if `checkpoint` says where: with `resume`, the run continues from it to the same
/// networks and report, bit for bit, as an uninterrupted run (the environment is replayed to
/// where it was: its episodes' resets and the actions of the episode under way).
/// `after_round(round, model, dir)` runs after each round's update (validation; an error stops
/// the run), `dir` being the round's checkpoint folder for the caller's own files.
#[allow(clippy::too_many_arguments)]
pub fn train_airl_from<E: Env + Observed>(
    env: &mut E,
    demos: &Demos,
    cfg: &AirlConfig,
    model: ActorCritic,
    timesteps: usize,
    seed: u64,
    device: &Device,
    checkpoint: Option<AirlCheckpoint<'_>>,
    mut progress: impl FnMut(usize),
    mut after_round: impl FnMut(usize, &ActorCritic, Option<&Path>) -> Result<()>,
) -> Result<(ActorCritic, Discriminator, AirlReport)> {
    cfg.validate()?;
    if demos.states.is_empty() || cfg.disc_batch == 0 || cfg.disc_updates == 0 || cfg.disc_hidden.contains(&0) {
        return Err(Error::invalid(
            "airl",
            "needs expert transitions, at least one discriminator step and no empty hidden layer",
        ));
    }
    let d_obs = env.observation_space().dim();
    let projection = cfg.disc_projection.as_deref();
    if let Some(p) = projection
        && (p.is_empty() || p.iter().any(|w| w.len() != d_obs || w.iter().any(|x| !x.is_finite())))
    {
        return Err(Error::invalid("airl", format!("disc_projection: needs rows of {d_obs} finite weights")));
    }
    let k = projection.map_or(cfg.disc_inputs.unwrap_or(d_obs), <[Vec<f64>]>::len);
    if k == 0 || (projection.is_none() && k > d_obs) {
        return Err(Error::invalid("airl", format!("disc_inputs = {k}: must be in 1..={d_obs}")));
    }
    if demos.states[0].len() != d_obs {
        return Err(Error::invalid(
            "airl",
            format!("the expert states have {} numbers, the environment's {d_obs}", demos.states[0].len()),
        ));
    }
    let mut disc = {
        let net = MlpConfig::new(k, cfg.disc_hidden.clone(), 1);
        Discriminator {
            g: net.init_seeded(seed.wrapping_add(1), device),
            h: net.init_seeded(seed.wrapping_add(2), device),
        }
    };
    // The generator's Adam (PPO's, or TRPO's value regression), on plain numbers.
    let mut gen_adam = match cfg.generator {
        GeneratorKind::Ppo => cfg.ppo.adam(),
        GeneratorKind::Trpo => super::trpo::value_adam(),
    };
    let (n_steps, gen_gamma, gae_lambda) = match cfg.generator {
        GeneratorKind::Ppo => (cfg.ppo.n_steps, cfg.ppo.gamma, cfg.ppo.gae_lambda),
        GeneratorKind::Trpo => (cfg.trpo.n_steps, cfg.trpo.gamma, cfg.trpo.gae_lambda),
    };
    let mut generator = match cfg.generator {
        GeneratorKind::Ppo => Generator::Ppo(model),
        GeneratorKind::Trpo => Generator::Trpo { actor: model.to_flat()?, critic: model },
    };
    let mut disc_adam = crate::nn::adam::Adam::new(1e-5, None);
    // ChaCha12, the standard generator's algorithm (the same streams), whose state can be saved.
    let mut rng = ChaCha12Rng::seed_from_u64(seed ^ 0xa1e1);
    let mut noise_rng = ChaCha12Rng::seed_from_u64(seed ^ 0x5e45);
    let mut report = AirlReport {
        timesteps: 0,
        timesteps_per_second: 0.0,
        disc_loss: Vec::new(),
        disc_accuracy: Vec::new(),
        true_returns: Vec::new(),
        step_kl: Vec::new(),
    };
    let mut runner = match checkpoint.filter(|c| c.resume) {
        None => Runner::new(env, seed)?,
        Some(c) => {
            let state_path = c.dir.join("state.json");
            if !state_path.is_file() {
                return Err(Error::file(c.dir, "--resume: no checkpoint here (state.json missing)"));
            }
            let saved = read_loop_state(&state_path)?;
            if (&saved.config, saved.seed, saved.expert_transitions, saved.d_obs)
                != (cfg, seed, demos.states.len(), d_obs)
            {
                return Err(Error::file(
                    &state_path,
                    "the checkpoint was made with other settings, another seed or other demonstrations: train afresh (--force) instead",
                ));
            }
            let round = c.dir.join(&saved.round_dir);
            let model = load_module(generator.model()?, &round.join("generator.bpk"))?;
            generator = match (saved.trpo_theta, generator) {
                (None, Generator::Ppo(_)) => Generator::Ppo(model),
                (Some(theta), Generator::Trpo { actor, .. }) if theta.len() == actor.theta.len() => {
                    Generator::Trpo { actor: FlatActor { widths: actor.widths, theta }, critic: model }
                }
                _ => return Err(Error::file(&state_path, "the checkpoint's generator is not this run's")),
            };
            disc = load_module(disc, &round.join("discriminator.bpk"))?;
            gen_adam = gen_adam.load(&round.join("generator_adam.bin"))?;
            disc_adam = disc_adam.load(&round.join("discriminator_adam.bin"))?;
            rng = saved.rng.restore(&state_path)?;
            noise_rng = saved.noise_rng.restore(&state_path)?;
            report = saved.report;
            Runner::resume(env, seed, &saved.runner)?
        }
    };
    let (expert_view, expert_view_next) =
        (disc_view(&demos.states, projection, k), disc_view(&demos.next_states, projection, k));
    let (start, resumed_at) = (Instant::now(), report.timesteps);
    if resumed_at > 0 {
        progress(resumed_at);
    }
    while report.timesteps < timesteps {
        if virl_env::fsio::interrupted() {
            return Err(crate::nn::train::interrupted(
                &format!("{} timesteps", report.timesteps),
                checkpoint.map(|c| c.dir),
            ));
        }
        let snap = generator.acting()?;
        let r = runner.collect(n_steps, gen_gamma, &snap, |o| snap.value(o), &mut rng)?;
        if !r.finished.is_empty() {
            report.true_returns.push(r.finished.iter().sum::<f64>() / r.finished.len() as f64);
        }
        // What the discriminator sees of the generator's states.
        let observed = runner.env_mut().observed(r.states.len())?;
        let (seen, seen_next) = match (observed, &cfg.generator_state_noise) {
            (Some(o), _) => {
                if o.0.len() != r.states.len() || o.1.len() != r.states.len() {
                    return Err(Error::invalid("airl", "the environment observed another number of transitions"));
                }
                o
            }
            (None, Some(sigma)) => {
                let mut noisy = |v: &[Vec<f64>]| -> Vec<Vec<f64>> {
                    v.iter()
                        .map(|s| {
                            s.iter()
                                .zip(sigma.iter().chain(std::iter::repeat(&0.0)))
                                .map(|(x, sd)| x + sd * normal(&mut noise_rng))
                                .collect()
                        })
                        .collect()
                };
                (noisy(&r.states), noisy(&r.next_states))
            }
            (None, None) => (r.states.clone(), r.next_states.clone()),
        };
        // Discriminator steps: expert against this rollout's transitions. log π(a|s) under this
        // round's policy: the rollout's own for its transitions; for the expert ones drawn, one
        // batched pass.
        let draws: Vec<(Vec<usize>, Vec<usize>)> = (0..cfg.disc_updates)
            .map(|_| {
                let e: Vec<usize> = (0..cfg.disc_batch).map(|_| rng.random_range(0..demos.states.len())).collect();
                let g: Vec<usize> = (0..cfg.disc_batch).map(|_| rng.random_range(0..r.states.len())).collect();
                (e, g)
            })
            .collect();
        let expert_log_prob = {
            let mut drawn: Vec<usize> = draws.iter().flat_map(|(e, _)| e.iter().copied()).collect();
            drawn.sort_unstable();
            drawn.dedup();
            let means = snap.means(&drawn.iter().map(|&i| demos.states[i].as_slice()).collect::<Vec<_>>())?;
            let mut lp = vec![f64::NAN; demos.states.len()];
            for (&i, m) in drawn.iter().zip(&means) {
                lp[i] = snap.log_prob_at_mean(m, &demos.actions[i]);
            }
            lp
        };
        let (gen_view, gen_view_next) = (disc_view(&seen, projection, k), disc_view(&seen_next, projection, k));
        let (mut loss, mut acc) = (f64::NAN, f64::NAN);
        let mut nets = disc.nets()?;
        for (e, g) in &draws {
            let step = nets.step(
                &DiscRows {
                    s: &gather(&expert_view, e, k),
                    next: &gather(&expert_view_next, e, k),
                    log_probs: &e.iter().map(|&i| expert_log_prob[i]).collect::<Vec<_>>(),
                },
                &DiscRows {
                    s: &gather(&gen_view, g, k),
                    next: &gather(&gen_view_next, g, k),
                    log_probs: &g.iter().map(|&i| r.log_probs[i]).collect::<Vec<_>>(),
                },
                cfg.gamma,
            )?;
            (loss, acc) = (step.loss, step.accuracy);
            nets.adam_step(&mut disc_adam, cfg.disc_learning_rate, &step)?;
        }
        disc = disc.with_nets(&nets);
        report.disc_loss.push(loss);
        report.disc_accuracy.push(acc);
        // Relabel: the generator's reward is the discriminator's logit.
        let learned: Vec<f64> = nets
            .f_rows(&gen_view, &gen_view_next, r.states.len(), cfg.gamma)?
            .iter()
            .zip(&r.log_probs)
            .map(|(f, lp)| f - lp)
            .collect();
        let mut steps = r.steps.clone();
        for (i, s) in steps.iter_mut().enumerate() {
            s.reward = learned[i] + r.bootstrap[i];
        }
        let (mut adv, returns) = gae(&steps, r.last_value, gen_gamma, gae_lambda);
        let warm_up = report.disc_loss.len() <= cfg.value_warmup_rounds;
        if warm_up {
            adv.iter_mut().for_each(|a| *a = 0.0);
        }
        generator = match generator {
            Generator::Ppo(model) => Generator::Ppo(update(
                model,
                &mut gen_adam,
                &cfg.ppo,
                &r.states,
                &r.actions,
                &r.log_probs,
                &adv,
                &returns,
                (cfg.bc_weight > 0.0)
                    .then(|| BcTerm { states: &demos.states, actions: &demos.actions, weight: cfg.bc_weight })
                    .as_ref(),
                &mut rng,
            )?),
            Generator::Trpo { actor, critic } => {
                // sb3-contrib's step: advantages normalised over the rollout, then the value regression.
                let (actor, kl) = if warm_up {
                    (actor, 0.0)
                } else {
                    let n = adv.len() as f64;
                    let mean = adv.iter().sum::<f64>() / n;
                    let sd = (adv.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt();
                    let normed: Vec<f64> = adv.iter().map(|a| (a - mean) / (sd + 1e-8)).collect();
                    policy_step(&actor, &cfg.trpo, &r.states, &r.actions, &r.log_probs, &normed)
                };
                report.step_kl.push(kl);
                let critic = regress_values(critic, &mut gen_adam, &cfg.trpo, &r.states, &returns, &mut rng)?;
                Generator::Trpo { actor, critic }
            }
        };
        report.timesteps += n_steps;
        progress(report.timesteps);
        let round = report.disc_loss.len();
        let round_dir = checkpoint.map(|c| c.dir.join(format!("round-{round:06}")));
        if let Some(d) = &round_dir {
            std::fs::create_dir_all(d).map_err(|e| Error::file(d, format!("cannot create: {e}")))?;
        }
        let model = generator.model()?;
        after_round(round, &model, round_dir.as_deref())?;
        if let (Some(c), Some(d)) = (checkpoint, &round_dir) {
            crate::nn::train::save_weights(&model, &d.join("generator.bpk"))?;
            crate::nn::train::save_weights(&disc, &d.join("discriminator.bpk"))?;
            gen_adam.save(&d.join("generator_adam.bin"))?;
            disc_adam.save(&d.join("discriminator_adam.bin"))?;
            let state = AirlLoopState {
                config: cfg.clone(),
                seed,
                expert_transitions: demos.states.len(),
                d_obs,
                round_dir: format!("round-{round:06}"),
                report: report.clone(),
                rng: RngState::of(&rng),
                noise_rng: RngState::of(&noise_rng),
                runner: runner.place().clone(),
                trpo_theta: match &generator {
                    Generator::Trpo { actor, .. } => Some(actor.theta.clone()),
                    Generator::Ppo(_) => None,
                },
            };
            let text = serde_json::to_vec(&state).expect("the loop state serialises");
            virl_env::fsio::write_atomic(&c.dir.join("state.json"), &text, virl_env::fsio::Existing::Replace)?;
            for e in std::fs::read_dir(c.dir).map_err(|e| Error::file(c.dir, format!("cannot list: {e}")))?.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                if name.starts_with("round-") && e.path() != *d {
                    let _ = std::fs::remove_dir_all(e.path());
                }
            }
        }
    }
    report.timesteps_per_second =
        (report.timesteps - resumed_at) as f64 / start.elapsed().as_secs_f64().max(f64::MIN_POSITIVE);
    Ok((generator.model()?, disc, report))
}

/// Expert transitions from `episodes` episodes of `expert` on `env` (seeds `seed + k`).
pub fn expert_demos<E: Env>(
    env: &mut E,
    expert: impl Fn(&[f64]) -> Vec<f64>,
    episodes: usize,
    seed: u64,
) -> Result<Demos> {
    let mut d = Demos::default();
    for k in 0..episodes {
        let (mut obs, _) = env.reset(Some(seed + k as u64))?;
        loop {
            let a = expert(&obs);
            let s = env.step(&a)?;
            d.states.push(obs);
            d.actions.push(a);
            d.next_states.push(s.obs.clone());
            obs = s.obs;
            if s.terminated || s.truncated {
                break;
            }
        }
    }
    Ok(d)
}

#[cfg(test)]
mod tests {
    use rand::rngs::{ChaCha12Rng, StdRng};
    use rand::{Rng, RngExt, SeedableRng};

    use super::{DiscRows, Discriminator, RngState};
    use burn::optim::GradientsParams;
    use burn::prelude::*;
    use burn::tensor::activation::log_sigmoid;

    fn disc(k: usize, dev: &Device) -> Discriminator {
        let net = crate::nn::MlpConfig::new(k, vec![9, 7], 1);
        Discriminator { g: net.init_seeded(11, dev), h: net.init_seeded(12, dev) }
    }

    fn rows(n: usize, k: usize, phase: f32) -> Vec<f32> {
        (0..n * k).map(|i| (i as f32 * 0.613 + phase).sin() * 1.7).collect()
    }

    /// The direct logistic loss, accuracy and gradients equal burn's autodiff of the same loss.
    #[test]
    fn the_direct_discriminator_step_matches_autodiff() {
        let (k, ne, ng, gamma) = (4, 13, 9, 0.95);
        let dev = crate::nn::device(1);
        let d = disc(k, &dev);
        let (se, sne, sg, sng) = (rows(ne, k, 0.0), rows(ne, k, 0.4), rows(ng, k, 1.3), rows(ng, k, 2.1));
        let (lpe, lpg): (Vec<f64>, Vec<f64>) =
            ((0..ne).map(|i| -0.3 * i as f64).collect(), (0..ng).map(|i| 0.2 * i as f64 - 1.0).collect());
        let t = |v: &[f32], n: usize| Tensor::<2>::from_data(TensorData::new(v.to_vec(), [n, k]), &dev);
        let c = |v: &[f64]| {
            Tensor::<1>::from_data(TensorData::new(v.iter().map(|x| *x as f32).collect::<Vec<_>>(), [v.len()]), &dev)
        };
        let le = d.f(t(&se, ne), t(&sne, ne), gamma) - c(&lpe);
        let lg = d.f(t(&sg, ng), t(&sng, ng), gamma) - c(&lpg);
        let (ve, vg): (Vec<f32>, Vec<f32>) =
            (le.clone().into_data().try_to_vec().unwrap(), lg.clone().into_data().try_to_vec().unwrap());
        let acc = (ve.iter().filter(|x| **x > 0.0).count() + vg.iter().filter(|x| **x < 0.0).count()) as f64
            / (ne + ng) as f64;
        let loss = log_sigmoid(le).mean().neg() - log_sigmoid(lg.neg()).mean();
        let loss_a = loss.clone().into_scalar::<f32>() as f64;
        let grads_a = GradientsParams::from_grads(loss.backward(), &d);
        let step = d
            .loss_and_grads(
                &DiscRows { s: &se, next: &sne, log_probs: &lpe },
                &DiscRows { s: &sg, next: &sng, log_probs: &lpg },
                gamma,
                &dev.clone().without_autodiff(),
            )
            .unwrap();
        assert!((step.loss - loss_a).abs() <= 1e-5 * (1.0 + loss_a.abs()), "loss {loss_a} vs {}", step.loss);
        assert_eq!(step.accuracy, acc);
        let f = d.f_rows(&sg, &sng, ng, gamma).unwrap();
        for (i, (p, q)) in f.iter().zip(&vg).enumerate() {
            assert!((p - lpg[i] - *q as f64).abs() <= 1e-5, "f[{i}]: {} against {q}", p - lpg[i]);
        }
        let mut checked = 0;
        for l in d.g.layers().iter().chain(d.h.layers()) {
            let bias = l.bias.as_ref().expect("biased layers");
            for (id, rank) in [(l.weight.id, 2), (bias.id, 1)] {
                let get = |g: &GradientsParams| crate::nn::native::grad_values(g, id, rank);
                let (a, n) = (get(&grads_a), get(&step.grads));
                assert_eq!(a.len(), n.len());
                let scale = a.iter().fold(1e-4f32, |m, v| m.max(v.abs()));
                for (p, q) in a.iter().zip(&n) {
                    assert!((p - q).abs() <= 1e-4 * scale, "autodiff {p}, direct {q}");
                }
                checked += 1;
            }
        }
        assert_eq!(checked, 12);
        // Rows that do not fit the network are an error, not a panic.
        let short = DiscRows { s: &se[1..], next: &sne, log_probs: &lpe };
        assert!(d.loss_and_grads(&short, &DiscRows { s: &sg, next: &sng, log_probs: &lpg }, gamma, &dev).is_err());
    }

    #[test]
    fn a_cloning_weight_is_checked() {
        use super::{AirlConfig, GeneratorKind};
        let ok = AirlConfig { bc_weight: 100.0, ..AirlConfig::default() };
        assert!(ok.validate().is_ok());
        for (cfg, want) in [
            (AirlConfig { bc_weight: -1.0, ..AirlConfig::default() }, "bc_weight"),
            (AirlConfig { bc_weight: f64::NAN, ..AirlConfig::default() }, "bc_weight"),
            (
                AirlConfig { bc_weight: 1.0, generator: GeneratorKind::Trpo, ..AirlConfig::default() },
                "PPO generator only",
            ),
        ] {
            let e = cfg.validate().unwrap_err().to_string();
            assert!(e.contains(want), "{e}");
        }
    }

    /// A few Adam steps on the direct gradients lower the loss on fixed data.
    #[test]
    fn a_few_discriminator_steps_lower_its_loss() {
        let (k, n, gamma) = (3, 64, 0.9);
        let dev = crate::nn::device(1);
        let mut d = disc(k, &dev);
        let (se, sne) = (rows(n, k, 0.0), rows(n, k, 0.2));
        let (sg, sng): (Vec<f32>, Vec<f32>) =
            (se.iter().map(|x| x + 0.8).collect(), sne.iter().map(|x| x + 0.8).collect());
        let lp = vec![-1.0; n];
        let (e, g) = (DiscRows { s: &se, next: &sne, log_probs: &lp }, DiscRows { s: &sg, next: &sng, log_probs: &lp });
        // The training's steps: the direct gradients and the direct Adam, and burn's Adam on the
        // same gradients for comparison (the same weights, bit for bit).
        let (mut nets, mut adam) = (d.nets().unwrap(), crate::nn::adam::Adam::new(1e-5, None));
        let grad_device = dev.clone().without_autodiff();
        let mut optim = burn::optim::AdamConfig::new().init();
        let first = nets.step(&e, &g, gamma).unwrap();
        let mut last = first.loss;
        for _ in 0..30 {
            let step = nets.step(&e, &g, gamma).unwrap();
            last = step.loss;
            nets.adam_step(&mut adam, 1e-2, &step).unwrap();
            let grads = d.loss_and_grads(&e, &g, gamma, &grad_device).unwrap().grads;
            d = optim.step(1e-2, d, grads);
        }
        assert!(last < 0.8 * first.loss, "loss {} → {last}", first.loss);
        let (ours, burns) = (nets.f_rows(&sg, &sng, n, gamma).unwrap(), d.f_rows(&sg, &sng, n, gamma).unwrap());
        assert_eq!(ours, burns);
    }

    #[test]
    fn the_checkpointed_generator_draws_what_the_standard_one_does_and_restores_exactly() {
        // AIRL's generators are ChaCha12 (saved in checkpoints); runs seeded before they were
        // switched from the standard generator give the same numbers.
        let (mut a, mut b) = (StdRng::seed_from_u64(0xa1e1), ChaCha12Rng::seed_from_u64(0xa1e1));
        for k in 0..1000 {
            match k % 3 {
                0 => assert_eq!(a.next_u64(), b.next_u64()),
                1 => assert_eq!(a.random::<f64>(), b.random::<f64>()),
                _ => assert_eq!(a.random_range(0..977usize), b.random_range(0..977usize)),
            }
        }
        // An odd number of 32-bit words drawn: the restored generator goes on from the same word.
        b.next_u32();
        let saved = serde_json::to_string(&RngState::of(&b)).unwrap();
        let state: RngState = serde_json::from_str(&saved).unwrap();
        let mut c = state.restore(std::path::Path::new("state.json")).unwrap();
        for _ in 0..100 {
            assert_eq!(b.next_u64(), c.next_u64());
        }
    }
}
