//! AIRL on the manipulation tasks: the expert transitions are the perceived (in-filled) states
//! and actions of the demonstration files, the generator acts in the hand-mode environment.
//!
//! Both sides live in one normalised MDP ([`PolicyEnv`]): the state is the paper's
//! (behaviour cloning's features: end effector, object of interest, presence, label; with
//! `previous_action` the last action too), standardised with the training demonstrations'
//! statistics, and the action is the end effector's step standardised the same way. The
//! generator starts from the policy behaviour cloning fits to the same demonstrations (unless
//! `bc_init` is off) with a smaller exploration noise, and the run keeps the generator with the
//! best agreement with its targets on validation episodes of the training folder (never the
//! held-out ones; the actions it learns there, never the demonstrator's true ones). The
//! discriminator sees the state and the `held` extra but not the previous action (unless
//! `airl.disc_inputs` says otherwise): the perceived previous action carries the detector's
//! jitter, which tells expert from generator without telling anything about the task. The
//! environment's reward and success are never used for learning.

use std::collections::BTreeMap;

use burn::prelude::*;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};
use virl_env::spaces::BoxSpace;
use virl_env::{Env, EnvError, ResetInfo, Step, TaskConfig, TaskEnv};
use virl_scenes::{EffectorMode, SceneKind, SceneSpec};

use super::airl::{AirlCheckpoint, AirlConfig, AirlReport, Demos, train_airl_from};
use super::bc::{BcConfig, BcPolicy, Extras, Pairs, train_bc};
use super::lba::{DEADBAND, agreement};
use super::policy::ActorCriticConfig;
use crate::nn::Normalizer;
use crate::{Error, Result};

/// AIRL's settings on a task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskAirlConfig {
    /// The adversarial part: the generator's PPO settings and the discriminator's.
    pub airl: AirlConfig,
    /// Behaviour cloning's settings: the state (`previous_action`), the policy's hidden widths,
    /// and the initial policy when `bc_init` is on.
    pub bc: BcConfig,
    /// Start the generator from the cloned policy (else from random weights).
    pub bc_init: bool,
    /// The generator's initial log σ, in standardised action units.
    pub init_log_std: f64,
    /// Share of the training episodes kept for validation (the agreement with the targets that
    /// picks the generator, [`target_agreement`]).
    pub validation: f64,
    /// Rounds between validations (and candidate generators).
    pub validate_every: usize,
    /// Keep the last generator instead of the one with the best validation agreement.
    pub keep_last: bool,
    /// The generator's episode length, steps (they end by truncation only).
    pub horizon: usize,
    /// Continue each expert episode shorter than `horizon` in its last state ([`expert_transitions`]).
    /// Off by default: the repeated exact state is easy for the discriminator to single out
    /// (measured: its accuracy 0.96 with, 0.87–0.89 without).
    pub pad_expert: bool,
    /// The perceived positions' noise, m: the generator's end effector and object positions are
    /// blurred by this much where the discriminator sees them (`airl.generator_state_noise`,
    /// unless that is set). 0: none.
    pub perception_noise_m: f64,
    /// The discriminator sees the object of interest relative to the end effector (its
    /// position minus the end effector's, per axis), the presence flag, the label and `held`,
    /// not the end effector's own position (unless `airl.disc_projection` is set): the
    /// perceived hand, calibrated, still sits a centimetre or two from the grasp point the
    /// generator's end effector is, which alone tells expert from generator. On by default
    /// (measured on onions, 61,440 steps, seeds 0 and 1: the kept generator completes 50.0 and
    /// 53.3 % of new-seed episodes, 52.5 and 70.0 % of subject 2's, against 33.3 and 50.0 %, 30.0
    /// and 60.0 % with the absolute state; LBA within 0.3 points; subject 2 +1.8, +0.1).
    pub disc_relative: bool,
    /// The discriminator sees the generator's episodes as the demonstrations were seen: the
    /// demonstrations' subject's body put at the generator's end effector, watched by the same
    /// camera with the same detector noise, the gaps filled by the in-fill model that filled the
    /// demonstrations, the hand calibrated and smoothed as for them ([`GeneratorCamera`]);
    /// `perception_noise_m` is then not used. Off: the generator's own states.
    pub perceive_generator: bool,
}

impl Default for TaskAirlConfig {
    fn default() -> Self {
        TaskAirlConfig {
            airl: AirlConfig {
                generator: super::airl::GeneratorKind::Ppo,
                trpo: super::trpo::TrpoConfig::default(),
                ppo: super::ppo::PpoConfig {
                    learning_rate: 1e-4,
                    n_steps: 2048,
                    batch_size: 256,
                    n_epochs: 5,
                    gamma: 0.99,
                    gae_lambda: 0.95,
                    clip_range: 0.1,
                    vf_coef: 0.5,
                    ent_coef: 0.0,
                    ..super::ppo::PpoConfig::default()
                },
                disc_updates: 16,
                disc_batch: 512,
                disc_learning_rate: 3e-4,
                gamma: 0.99,
                disc_hidden: vec![64, 64],
                disc_inputs: None,
                disc_projection: None,
                value_warmup_rounds: 5,
                generator_state_noise: None,
                bc_weight: 0.0,
            },
            bc: BcConfig::default(),
            bc_init: true,
            init_log_std: -3.0,
            validation: 0.15,
            validate_every: 2,
            keep_last: false,
            horizon: 300,
            pad_expert: false,
            perception_noise_m: 0.008,
            disc_relative: true,
            perceive_generator: false,
        }
    }
}

impl TaskAirlConfig {
    /// Checks the settings.
    pub fn validate(&self) -> Result<()> {
        self.airl.validate()?;
        self.bc.validate()?;
        if !(0.0..1.0).contains(&self.validation)
            || self.validate_every == 0
            || !self.init_log_std.is_finite()
            || !(1..=100_000).contains(&self.horizon)
        {
            return Err(Error::invalid(
                "config",
                "validation must be in [0, 1), validate_every at least 1, init_log_std finite, horizon in 1..=100000",
            ));
        }
        Ok(())
    }
}

/// The hand-mode task as the policy sees it: standardised features in, standardised end-effector
/// steps out.
pub struct PolicyEnv {
    env: TaskEnv,
    kind: SceneKind,
    input: Normalizer,
    output: Normalizer,
    extras: Extras,
    previous: [f64; 3],
    /// The last observation (its end effector's motion is the next previous action).
    last_obs: Vec<f64>,
    obs_space: BoxSpace,
    act_space: BoxSpace,
    watch: Option<Watch>,
}

/// How the generator's episodes are seen when `perceive_generator` is on: as the
/// demonstrations were (their subject's body, camera noise and in-fill model), with the
/// calibration and smoothing their pairs had.
pub struct GeneratorCamera {
    /// The demonstrator whose body is put at the generator's end effector.
    pub subject: virl_env::expert::Subject,
    /// The detector's noise, misses and confidence.
    pub noise: virl_env::perception::NoiseModel,
    /// The model that filled the demonstrations' gaps (none for a recording).
    pub infill: Option<crate::infill::apply::InfillModel>,
    /// The perceived hand's calibration (added to the end effector).
    pub ee_offset: [f64; 3],
    /// The smoothing of the perceived positions.
    pub smoothing: super::bc::Smoothing,
    /// Where the in-fill runs.
    pub device: Device,
}

impl GeneratorCamera {
    /// The camera of the demonstration folder `dir` (its episodes `demos`, read): the first
    /// episode's subject and noise, the in-fill model its index names. An error names the folder
    /// when its subject is not a simulated one (an imported recording) or its model is missing.
    pub fn of_folder(
        dir: &std::path::Path,
        demos: &[virl_env::demos::Demonstration],
        ee_offset: [f64; 3],
        smoothing: super::bc::Smoothing,
        device: &Device,
    ) -> Result<GeneratorCamera> {
        let first = demos.first().ok_or_else(|| Error::file(dir, "no episodes"))?;
        let subject = virl_env::expert::subjects().into_iter().find(|s| s.name == first.subject).ok_or_else(|| {
            Error::file(
                dir,
                format!(
                    "perceive_generator: the demonstrator '{}' is not a simulated subject, so the generator cannot be seen with its body",
                    first.subject
                ),
            )
        })?;
        let index_path = dir.join("index.json");
        let index: virl_env::demos::DemoIndex =
            serde_json::from_slice(&virl_env::fsio::read_regular(&index_path, 256 << 20)?)
                .map_err(|e| Error::file(&index_path, format!("not an index: {e}")))?;
        let infill = match &index.filled_by {
            Some(by) => {
                let model = std::path::PathBuf::from(&by.model);
                if !model.is_dir() {
                    return Err(Error::file(
                        &index_path,
                        format!(
                            "perceive_generator: the in-fill model that filled these demonstrations ({}) is not there",
                            by.model
                        ),
                    ));
                }
                let loaded = crate::infill::apply::InfillModel::load(&model, device)?;
                if loaded.hash != by.model_hash {
                    return Err(Error::file(
                        &index_path,
                        format!(
                            "perceive_generator: the in-fill model in {} is not the one that filled these demonstrations (hash {}, the index says {})",
                            by.model, loaded.hash, by.model_hash
                        ),
                    ));
                }
                Some(loaded)
            }
            None => None,
        };
        Ok(GeneratorCamera { subject, noise: first.noise, infill, ee_offset, smoothing, device: device.clone() })
    }
}

/// One frame the camera saw of a generator episode, with the generator's own features there
/// (used where the camera perceived no end effector).
struct Seen {
    frame: virl_env::demos::Frame,
    own: Vec<f64>,
    t: f64,
}

/// The generator's episodes as the camera sees them.
struct Watch {
    camera: GeneratorCamera,
    observer: Option<virl_env::demos::Observer>,
    episode: usize,
    /// The episode under way's frames.
    frames: Vec<Seen>,
    /// Ended episodes whose transitions were not yet observed.
    ended: BTreeMap<usize, Vec<Seen>>,
    /// Transitions stepped since they were last observed: (episode, frame they start from).
    log: Vec<(usize, usize)>,
}

impl PolicyEnv {
    /// The hand-mode environment of `spec`: episodes of `horizon` steps that end by truncation
    /// only (an episode that ended when every object is dealt with, right or wrong, would let a
    /// generator whose learned reward is negative end it early by throwing objects anywhere).
    pub fn new(
        spec: SceneSpec,
        input: Normalizer,
        output: Normalizer,
        extras: Extras,
        horizon: usize,
    ) -> Result<PolicyEnv> {
        let kind = spec.kind;
        let dim = extras.dim();
        if !input.fits(dim) || !output.fits(3) {
            return Err(Error::invalid("policy env", "the normalisation does not fit the policy's states and actions"));
        }
        let config = TaskConfig { horizon, early_termination: false, ..TaskConfig::default() };
        let env = TaskEnv::new(spec, EffectorMode::Hand, config)?;
        let a = env.action_space().clone();
        let low: Vec<f64> = (0..3).map(|i| (a.low[i] - output.mean[i]) / output.std[i]).collect();
        let high: Vec<f64> = (0..3).map(|i| (a.high[i] - output.mean[i]) / output.std[i]).collect();
        let act_space = BoxSpace::new(low, high, a.names.clone());
        let names: Vec<String> = (0..dim).map(|i| format!("feature_{i}")).collect();
        let obs_space = BoxSpace::new(vec![-1e6; dim], vec![1e6; dim], names);
        Ok(PolicyEnv {
            env,
            kind,
            input,
            output,
            extras,
            previous: [0.0; 3],
            last_obs: Vec::new(),
            obs_space,
            act_space,
            watch: None,
        })
    }

    /// The generator's episodes seen by `camera` from the next reset on ([`Observed`]).
    pub fn watched_by(mut self, camera: GeneratorCamera) -> PolicyEnv {
        self.watch = Some(Watch {
            camera,
            observer: None,
            episode: 0,
            frames: Vec::new(),
            ended: BTreeMap::new(),
            log: Vec::new(),
        });
        self
    }

    /// The camera's frame of the environment's present state.
    fn see(&mut self, own: &[f64]) {
        let Some(w) = self.watch.as_mut() else { return };
        let Some(observer) = w.observer.as_mut() else { return };
        let frame = observer.observe(&self.env);
        let t = self.env.scene().map_or(0.0, |s| s.time());
        w.frames.push(Seen { frame, own: own.to_vec(), t });
    }

    /// The standardised inputs of every frame of a generator episode as perceived.
    fn perceived_inputs(&self, frames: &[Seen]) -> Result<Vec<Vec<f64>>> {
        let w = self.watch.as_ref().expect("watched");
        let observer = w.observer.as_ref().expect("an observer after a reset");
        let steps: Vec<virl_env::demos::StepRecord> = frames
            .iter()
            .map(|f| virl_env::demos::StepRecord {
                t: f.t,
                phase: None,
                keypoints_true: Some(f.frame.keypoints_true),
                keypoints_detected: f.frame.keypoints_detected.clone(),
                keypoints_3d: f.frame.keypoints_3d,
                objects: f.frame.objects.clone(),
                s: f.frame.s.clone(),
                a: None,
                s_star: None,
                a_star: None,
                filled: None,
            })
            .collect();
        let mut demo = observer.demonstration(&self.env, &w.camera.subject, 0, 0, None, steps);
        if let Some(model) = &w.camera.infill {
            demo = crate::infill::apply::fill_demo(&demo, model, &w.camera.device)?;
        }
        let inputs = super::bc::frame_inputs(&demo, w.camera.ee_offset, w.camera.smoothing, self.extras);
        Ok(inputs
            .into_iter()
            .zip(frames)
            .map(|(x, f)| match x {
                Some(x) => {
                    let mut v: Vec<f32> = x.iter().map(|v| *v as f32).collect();
                    self.input.apply(&mut v);
                    v.into_iter().map(f64::from).collect()
                }
                None => f.own.clone(),
            })
            .collect())
    }

    fn features(&self, obs: &[f64]) -> std::result::Result<Vec<f64>, EnvError> {
        let mut f = super::bc::observation_features(self.kind, obs)
            .ok_or_else(|| EnvError::BadConfig("the observation is not the task's".into()))?;
        let held = obs.get(virl_env::Observation::HELD).copied().unwrap_or(0.0);
        if self.extras.held_object {
            super::bc::held_object_ee(&mut f, held > 0.5);
        }
        let fill = super::bc::observation_fill(&self.env, obs).unwrap_or(1.0);
        let tray = match (self.extras.tray, self.env.scene()) {
            (true, Some(scene)) => super::bc::scene_tray(scene),
            _ => [0.0; super::bc::TRAY_DIM],
        };
        let mut x: Vec<f32> =
            self.extras.input(&f, held, fill, &tray, &self.previous).iter().map(|v| *v as f32).collect();
        self.input.apply(&mut x);
        Ok(x.into_iter().map(f64::from).collect())
    }
}

impl Env for PolicyEnv {
    fn observation_space(&self) -> &BoxSpace {
        &self.obs_space
    }

    fn action_space(&self) -> &BoxSpace {
        &self.act_space
    }

    fn reset(&mut self, seed: Option<u64>) -> std::result::Result<(Vec<f64>, ResetInfo), EnvError> {
        let (obs, info) = self.env.reset(seed)?;
        self.previous = [0.0; 3];
        self.last_obs = obs.clone();
        let x = self.features(&obs)?;
        if let Some(w) = self.watch.as_mut() {
            let frames = std::mem::take(&mut w.frames);
            if !frames.is_empty() {
                w.ended.insert(w.episode, frames);
                w.episode += 1;
            }
            // Seeded as a recording of this episode would be: by the seed it was reset with,
            // else by the one the environment drew.
            let observer = virl_env::demos::Observer::new(
                &self.env,
                &w.camera.subject,
                seed.unwrap_or(info.episode_seed),
                &w.camera.noise,
            )
            .map_err(|e| EnvError::BadConfig(e.to_string()))?;
            w.observer = Some(observer);
            self.see(&x);
        }
        Ok((x, info))
    }

    fn step(&mut self, action: &[f64]) -> std::result::Result<Step, EnvError> {
        if action.len() != 3 {
            return Err(EnvError::ShapeMismatch { expected: 3, got: action.len() });
        }
        let mut a: Vec<f32> = action.iter().map(|v| *v as f32).collect();
        self.output.invert(&mut a);
        let a = [a[0] as f64, a[1] as f64, a[2] as f64];
        let (mut step, previous) = super::bc::step_acting(&mut self.env, self.extras, &self.last_obs, &a)?;
        self.previous = previous;
        self.last_obs = step.obs.clone();
        step.obs = self.features(&step.obs)?;
        if self.watch.is_some() {
            self.see(&step.obs);
            let w = self.watch.as_mut().expect("watched");
            w.log.push((w.episode, w.frames.len() - 2));
        }
        Ok(step)
    }

    fn state_hash(&self) -> Option<u64> {
        self.env.state_hash()
    }

    fn name(&self) -> String {
        format!("{}-policy", self.env.name())
    }

    fn horizon(&self) -> Option<usize> {
        self.env.horizon()
    }
}

impl super::airl::Observed for PolicyEnv {
    /// With a camera ([`PolicyEnv::watched_by`]): the last `n` transitions' states as perceived
    /// (each episode involved perceived whole, the one under way as far as it has gone).
    fn observed(&mut self, n: usize) -> Result<Option<(Vec<Vec<f64>>, Vec<Vec<f64>>)>> {
        let Some(w) = self.watch.as_mut() else { return Ok(None) };
        if w.log.len() < n {
            return Err(Error::invalid("airl", format!("{n} transitions asked for, {} stepped", w.log.len())));
        }
        let log: Vec<(usize, usize)> = w.log.split_off(w.log.len() - n);
        w.log.clear();
        let ended = std::mem::take(&mut w.ended);
        let current = w.episode;
        let mut inputs: BTreeMap<usize, Vec<Vec<f64>>> = BTreeMap::new();
        for &(e, _) in &log {
            if inputs.contains_key(&e) {
                continue;
            }
            let x = if e == current {
                let frames = std::mem::take(&mut self.watch.as_mut().expect("watched").frames);
                let x = self.perceived_inputs(&frames);
                self.watch.as_mut().expect("watched").frames = frames;
                x?
            } else {
                let frames =
                    ended.get(&e).ok_or_else(|| Error::invalid("airl", "a transition of an episode not kept"))?;
                self.perceived_inputs(frames)?
            };
            inputs.insert(e, x);
        }
        let (mut states, mut next) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for (e, f) in log {
            let x = &inputs[&e];
            states.push(x[f].clone());
            next.push(x[f + 1].clone());
        }
        Ok(Some((states, next)))
    }
}

/// The expert transitions of `episodes` in the policy's standardised units: consecutive
/// perceived pairs of an episode (a step without a perceived end effector breaks no
/// transition: the pair after it follows). With `pad_to`, an episode shorter than that many
/// steps goes on in its last state with a zero action (the demonstrator, done, stands still:
/// the generator's episodes run to the horizon, and what it does once done is judged against
/// this, as an absorbing state).
pub fn expert_transitions(
    episodes: &[Pairs],
    input: &Normalizer,
    output: &Normalizer,
    extras: Extras,
    pad_to: Option<usize>,
) -> Demos {
    let norm = |n: &Normalizer, v: Vec<f64>| -> Vec<f64> {
        let mut x: Vec<f32> = v.iter().map(|v| *v as f32).collect();
        n.apply(&mut x);
        x.into_iter().map(f64::from).collect()
    };
    let mut d = Demos::default();
    for p in episodes {
        for i in 0..p.len().saturating_sub(1) {
            d.states.push(norm(input, p.input(i, extras)));
            d.actions.push(norm(output, p.actions[i].to_vec()));
            d.next_states.push(norm(input, p.input(i + 1, extras)));
        }
        if let (Some(h), Some(last)) = (pad_to, p.len().checked_sub(1)) {
            let still =
                norm(input, extras.input(&p.states[last], p.held[last], p.fill[last], &p.tray[last], &[0.0; 3]));
            let zero = norm(output, vec![0.0; 3]);
            for _ in p.len()..h {
                d.states.push(still.clone());
                d.actions.push(zero.clone());
                d.next_states.push(still.clone());
            }
        }
    }
    d
}

/// What a task AIRL run did, beside [`AirlReport`].
#[derive(Clone, Debug, Serialize)]
pub struct TaskAirlReport {
    /// The adversarial training.
    pub airl: AirlReport,
    /// Validation agreement ([`target_agreement`]) of the starting generator, then after every
    /// `validate_every` rounds: (round, share).
    pub validation_agreement: Vec<(usize, f64)>,
    /// The round whose generator was kept (0: the starting one).
    pub best_round: usize,
    /// Training and validation episodes.
    pub episodes: BTreeMap<String, usize>,
    /// Behaviour cloning's validation loss per epoch (empty without `bc_init`).
    pub bc_validation_loss: Vec<f64>,
}

/// The share of the steps of `episodes` where the policy's action at the perceived state is in
/// the class (27, the 5 mm dead band per axis, as LBA's) of the action it learns there: the
/// perceived step, or the labels' (`bc.labels`). A learner's own validation score: it never reads
/// the demonstrator's true actions, which only evaluation on held-out folders scores against.
pub fn target_agreement(policy: &BcPolicy, episodes: &[Pairs]) -> Option<f64> {
    let (mut acted, mut targets) = (Vec::new(), Vec::new());
    for p in episodes {
        for i in 0..p.len() {
            acted.push(policy.act(&p.input(i, policy.extras)));
            targets.push(p.actions[i]);
        }
    }
    agreement(&acted, &targets, DEADBAND).map(|a| a.lba)
}

/// Learns a policy for the task of `spec` from perceived demonstrations by AIRL: a hand-mode
/// generator (its episodes a stream seeded from `seed`, never a held-out folder's seeds) against
/// a discriminator on the training episodes' transitions. With `checkpoint`, as
/// [`train_airl_from`]'s, each round's folder also holds the validation curve and the best
/// policy so far (`validation.json`, `best.bpk`); a resumed run trains its cloned start again
/// first (the same, from its seed). `camera` is how the generator is seen with
/// `perceive_generator` (needed then, unused otherwise).
#[allow(clippy::too_many_arguments)]
pub fn train_task_airl(
    episodes: &[Pairs],
    spec: SceneSpec,
    cfg: &TaskAirlConfig,
    timesteps: usize,
    seed: u64,
    device: &Device,
    checkpoint: Option<AirlCheckpoint<'_>>,
    camera: Option<GeneratorCamera>,
    progress: impl FnMut(usize),
) -> Result<(BcPolicy, TaskAirlReport, LearnedReward)> {
    cfg.validate()?;
    if cfg.bc.networks_kept() != 1 {
        return Err(Error::invalid(
            "config",
            format!(
                "bc.ensemble = {}: AIRL's generator starts from one cloned network; set it to 1, or distil the ensemble into one (bc.distill)",
                cfg.bc.ensemble
            ),
        ));
    }
    if cfg.perceive_generator && camera.is_none() {
        return Err(Error::invalid("config", "perceive_generator: needs the demonstrations' camera"));
    }
    if episodes.len() < 3 {
        return Err(Error::invalid("demos", format!("{} episodes: AIRL needs at least 3", episodes.len())));
    }
    let mut order: Vec<usize> = (0..episodes.len()).collect();
    order.shuffle(&mut StdRng::seed_from_u64(seed ^ 0xa151));
    let n_val = ((episodes.len() as f64 * cfg.validation).round() as usize).clamp(1, episodes.len() - 2);
    let val: Vec<Pairs> = order[..n_val].iter().map(|&i| episodes[i].clone()).collect();
    let train: Vec<Pairs> = order[n_val..].iter().map(|&i| episodes[i].clone()).collect();
    let prev = cfg.bc.extras();
    let dim = prev.dim();
    // The cloned policy fixes the standardisation; without `bc_init` only its statistics are used.
    let (bc, bc_curve) = train_bc(
        &train,
        &BcConfig { max_epochs: if cfg.bc_init { cfg.bc.max_epochs } else { 1 }, ..cfg.bc.clone() },
        seed,
        device,
    )?;
    let (input, output) = (bc.input.clone(), bc.output.clone());
    let start = if cfg.bc_init {
        bc.net.clone()
    } else {
        ActorCriticConfig::new(dim, 3).with_hidden(cfg.bc.hidden.clone()).init_seeded(seed, device)
    }
    .with_log_std(cfg.init_log_std);
    let demos = expert_transitions(&train, &input, &output, prev, cfg.pad_expert.then_some(cfg.horizon));
    let policy_of = |net: &super::policy::ActorCritic| -> Result<BcPolicy> {
        Ok(BcPolicy {
            net: net.clone(),
            snapshot: net.snapshot()?,
            input: input.clone(),
            output: output.clone(),
            extras: prev,
            members: Vec::new(),
            vote: super::bc::EnsembleVote::Mean,
        })
    };
    let first = policy_of(&start)?;
    let mut best = (target_agreement(&first, &val).unwrap_or(0.0), 0usize, first);
    let mut validation_agreement = vec![(0usize, best.0)];
    // A resumed run picks up the validation curve and the best policy where the checkpoint has them.
    if let Some(c) = checkpoint.filter(|c| c.resume)
        && let Some(round) = AirlCheckpoint::round_dir(c.dir)?
    {
        let path = round.join("validation.json");
        let saved: ValidationState = serde_json::from_str(&virl_env::fsio::read_text(&path, 64 << 20)?)
            .map_err(|e| Error::file(&path, format!("not a validation checkpoint: {e}")))?;
        let net = crate::nn::train::load_module(start.clone(), &round.join("best.bpk"))?;
        best = (saved.best_agreement, saved.best_round, policy_of(&net)?);
        validation_agreement = saved.validation_agreement;
    }
    let mut env = PolicyEnv::new(spec, input.clone(), output.clone(), prev, cfg.horizon)?;
    if let Some(camera) = camera.filter(|_| cfg.perceive_generator) {
        env = env.watched_by(camera);
    }
    // The discriminator sees the state and `held`, not the previous action (see the module docs).
    let seen = Extras { previous_action: false, ..prev }.dim();
    // Relative positions in m / 0.1 from the standardised features; the rest as they are.
    let relative = || -> Vec<Vec<f64>> {
        let mut rows = Vec::new();
        for j in 0..3 {
            let mut w = vec![0.0; dim];
            // With `relative_object` the object's features are already relative.
            if !prev.relative_object {
                w[j] = -input.std[j] / 0.1;
            }
            w[3 + j] = input.std[3 + j] / 0.1;
            rows.push(w);
        }
        for j in 6..seen {
            let mut w = vec![0.0; dim];
            w[j] = 1.0;
            rows.push(w);
        }
        rows
    };
    let airl_cfg = AirlConfig {
        disc_projection: cfg.airl.disc_projection.clone().or_else(|| cfg.disc_relative.then(relative)),
        disc_inputs: cfg.airl.disc_inputs.or(Some(seen)),
        generator_state_noise: cfg.airl.generator_state_noise.clone().or_else(|| {
            (cfg.perception_noise_m > 0.0 && !cfg.perceive_generator)
                .then(|| (0..dim).map(|j| if j < 6 { cfg.perception_noise_m / input.std[j] } else { 0.0 }).collect())
        }),
        ..cfg.airl.clone()
    };
    let disc_inputs = airl_cfg.disc_inputs.unwrap_or(dim);
    let projection = airl_cfg.disc_projection.clone();
    let (last, disc, airl) = train_airl_from(
        &mut env,
        &demos,
        &airl_cfg,
        start,
        timesteps,
        seed.wrapping_add(0x5eed_a1e1),
        device,
        checkpoint,
        progress,
        |round, net, dir| {
            if round % cfg.validate_every == 0 {
                let p = policy_of(net)?;
                let l = target_agreement(&p, &val).unwrap_or(0.0);
                validation_agreement.push((round, l));
                if l > best.0 {
                    best = (l, round, p);
                }
            }
            if let Some(dir) = dir {
                crate::nn::train::save_weights(&best.2.net, &dir.join("best.bpk"))?;
                let state = ValidationState {
                    validation_agreement: validation_agreement.clone(),
                    best_agreement: best.0,
                    best_round: best.1,
                };
                let text = serde_json::to_vec(&state).expect("the validation state serialises");
                virl_env::fsio::write_atomic(&dir.join("validation.json"), &text, virl_env::fsio::Existing::Replace)?;
            }
            Ok(())
        },
    )?;
    let episodes = BTreeMap::from([("train".to_string(), train.len()), ("validation".to_string(), val.len())]);
    let rounds = airl.disc_loss.len();
    let (kept_round, kept) = if cfg.keep_last { (rounds, policy_of(&last)?) } else { (best.1, best.2) };
    let report =
        TaskAirlReport { airl, validation_agreement, best_round: kept_round, episodes, bc_validation_loss: bc_curve };
    let reward = LearnedReward { disc, input, inputs: disc_inputs, projection, device: device.clone() };
    Ok((kept, report, reward))
}

/// The validation's state in a checkpoint's round folder (`validation.json`, beside `best.bpk`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct ValidationState {
    validation_agreement: Vec<(usize, f64)>,
    best_agreement: f64,
    best_round: usize,
}

/// The reward AIRL learned (the last discriminator's g), on the policy's inputs.
pub struct LearnedReward {
    disc: super::airl::Discriminator,
    input: Normalizer,
    inputs: usize,
    projection: Option<Vec<Vec<f64>>>,
    device: Device,
}

impl LearnedReward {
    /// g(s) at a policy input (the state features and the extras, unstandardised).
    pub fn at(&self, x: &[f64]) -> f64 {
        let mut v: Vec<f32> = x.iter().map(|v| *v as f32).collect();
        self.input.apply(&mut v);
        let v: Vec<f32> = match &self.projection {
            Some(p) => p.iter().map(|w| w.iter().zip(&v).map(|(a, b)| a * *b as f64).sum::<f64>() as f32).collect(),
            None => v[..self.inputs.min(v.len())].to_vec(),
        };
        let n = v.len();
        let t = Tensor::<2>::from_data(TensorData::new(v, [1, n]), &self.device);
        self.disc.reward(t).into_scalar::<f32>() as f64
    }
}
