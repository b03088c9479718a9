//! A learned inverse of perception: a network from a window of perceived positions around a step
//! to the action taken at that step, trained on a folder of the demonstrations' own paths
//! replayed and filmed again ([`super::replay`]: the commands that moved the hand are known
//! there), then used to label the demonstrations' steps with the actions a learner clones
//! ([`super::bc::BcConfig::labels`]). Nothing of the demonstrator's true actions is used; they
//! only score the labels (docs/learning.md, *A learned inverse of perception*).
//!
//! The window: the filled end effector from [`BEFORE`] frames before the step to [`AFTER`]
//! after it, and the perceived wrist, index and thumb at the step and the next, each relative
//! to the end effector at the step (a missing value is 0). The targets are in cm; the inputs
//! are standardised over the training steps.

use std::path::Path;

use serde::{Deserialize, Serialize};
use virl_env::demos::Demonstration;
use virl_env::fsio::{Existing, write_atomic};

use super::bc::{StepLabels, labels_key};
use super::lba::{DEADBAND, action_class};
use crate::nn::train::{TrainConfig, TrainReport, fit, load_weights, predict, save_weights};
use crate::nn::{Mlp, MlpConfig, Normalizer, Samples};
use crate::{Error, Result};

/// Frames before the step the window starts at.
pub const BEFORE: usize = 4;
/// Frames after the step the window ends at.
pub const AFTER: usize = 5;
/// The keypoints seen at the step and the next (wrist, index, thumb).
const KEYPOINTS: [usize; 3] = [3, 4, 5];
/// Inputs of the network.
pub const D_INPUT: usize = 3 * (BEFORE + 1 + AFTER) + 2 * 3 * KEYPOINTS.len();
/// Targets are learnt in cm.
const SCALE: f64 = 100.0;

/// Settings of the inverse model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InverseConfig {
    /// Widths of the hidden layers.
    pub hidden: Vec<usize>,
    /// Epochs (the weights of the best validation epoch are kept).
    pub epochs: usize,
    /// Adam's learning rate.
    pub learning_rate: f64,
    /// Steps per minibatch.
    pub batch_size: usize,
    /// Every this many episodes of the training folder, one is kept for validation.
    pub validation_every: usize,
}

impl Default for InverseConfig {
    fn default() -> Self {
        InverseConfig { hidden: vec![256, 256], epochs: 40, learning_rate: 1e-3, batch_size: 256, validation_every: 10 }
    }
}

impl InverseConfig {
    /// Checks every value, naming it.
    pub fn validate(&self) -> Result<()> {
        if !(1..=100_000).contains(&self.epochs) {
            return Err(Error::invalid("epochs", format!("{}: must be in 1..=100000", self.epochs)));
        }
        self.train()?;
        if !(2..=1000).contains(&self.validation_every) {
            return Err(Error::invalid("validation_every", format!("{}: must be in 2..=1000", self.validation_every)));
        }
        Ok(())
    }

    fn train(&self) -> Result<TrainConfig> {
        crate::nn::train::mlp_settings(&self.hidden, self.learning_rate, self.batch_size, self.epochs, self.epochs)
    }

    fn net(&self) -> MlpConfig {
        MlpConfig::new(D_INPUT, self.hidden.clone(), 3)
    }
}

/// The window of every step of `d` with a perceived end effector: (step, input).
pub fn windows(d: &Demonstration) -> Vec<(usize, [f32; D_INPUT])> {
    let n = d.steps.len();
    let ee: Vec<Option<[f64; 3]>> = d.steps.iter().map(|s| s.s.ee).collect();
    let mut out = Vec::new();
    for (t, here) in ee.iter().enumerate() {
        let Some(here) = *here else { continue };
        let mut x = [0f32; D_INPUT];
        let mut k = 0;
        let mut put = |p: Option<[f64; 3]>| {
            for j in 0..3 {
                x[k] = p.map_or(0.0, |p| (p[j] - here[j]) as f32);
                k += 1;
            }
        };
        // Frames before the first and after the last are those held.
        for o in -(BEFORE as isize)..=AFTER as isize {
            put(ee[(t as isize + o).clamp(0, n as isize - 1) as usize]);
        }
        for o in [t, (t + 1).min(n - 1)] {
            for &j in &KEYPOINTS {
                put(d.steps[o].keypoints_3d[j]);
            }
        }
        out.push((t, x));
    }
    out
}

/// A trained inverse model.
#[derive(Debug)]
pub struct InverseModel {
    /// Its settings.
    pub config: InverseConfig,
    /// The inputs' standardisation.
    pub input: Normalizer,
    /// How it was trained.
    pub trained: Trained,
    net: Mlp,
}

/// How an inverse model was trained.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Trained {
    /// The replayed folder.
    pub folder: String,
    /// Its episodes.
    pub episodes: usize,
    /// The steps trained on (the others validated on).
    pub train_steps: usize,
    /// The steps validated on.
    pub validation_steps: usize,
    /// The training loop's report (losses in cm²).
    pub report: TrainReport,
}

/// What `inverse.json` holds beside the weights.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct InverseFile {
    format: String,
    config: InverseConfig,
    input: Normalizer,
    trained: Trained,
}

const FORMAT: &str = "virl-inverse-1";

/// The training samples of `demos`: each step's window and the command that moved the hand
/// there (`a_star` of a replayed episode), in cm.
fn samples(demos: &[&Demonstration]) -> Samples {
    let mut s = Samples::new(1, D_INPUT, 3);
    for d in demos {
        for (t, x) in windows(d) {
            if let Some(a) = d.steps[t].a_star {
                s.push(&x, &a.map(|v| (v * SCALE) as f32));
            }
        }
    }
    s
}

/// Trains the inverse model on a folder of replayed episodes (`source` `replayed`, [`super::
/// replay`]): the commands that moved the hand are its targets. Simulated episodes are refused:
/// their `a_star` are the demonstrator's true actions. `on_epoch(epoch, epochs)` reports progress.
pub fn train(
    dir: &Path,
    cfg: &InverseConfig,
    seed: u64,
    device: &burn::prelude::Device,
    mut on_epoch: impl FnMut(usize, usize),
) -> Result<InverseModel> {
    cfg.validate()?;
    let (files, demos) = super::bc::read_folder(dir)?;
    if let Some((f, d)) = files.iter().zip(&demos).find(|(_, d)| d.source != super::replay::REPLAYED) {
        return Err(Error::file(
            f,
            format!(
                "source '{}': the inverse model trains on replayed episodes (`virl demos --replay`), whose \
                 a_star are the replay's own commands, not on a demonstrator's true actions",
                d.source
            ),
        ));
    }
    let every = cfg.validation_every;
    let (mut held_out, mut trained_on) = (Vec::new(), Vec::new());
    for (i, d) in demos.iter().enumerate() {
        if i % every == every - 1 { held_out.push(d) } else { trained_on.push(d) }
    }
    let (mut train, mut val) = (samples(&trained_on), samples(&held_out));
    if train.is_empty() || val.is_empty() {
        return Err(Error::invalid(
            dir.display().to_string(),
            format!(
                "{} episodes: too few steps to train on and validate (one episode in {every} is kept for validation)",
                demos.len()
            ),
        ));
    }
    let input = Normalizer::fit(&train.x, D_INPUT);
    input.apply(&mut train.x);
    input.apply(&mut val.x);
    let epochs = cfg.epochs;
    let (net, report) =
        fit(&cfg.net(), &train, &val, &cfg.train()?, seed, device, None, false, |e, _, _| on_epoch(e, epochs))?;
    if virl_env::fsio::interrupted() {
        return Err(crate::nn::train::interrupted(&format!("{} epochs", report.epochs), None));
    }
    let trained = Trained {
        folder: dir.display().to_string(),
        episodes: demos.len(),
        train_steps: train.len(),
        validation_steps: val.len(),
        report,
    };
    Ok(InverseModel { config: cfg.clone(), input, trained, net })
}

impl InverseModel {
    /// The model's action at every step of `d` with a perceived end effector (m), null elsewhere.
    pub fn actions(&self, d: &Demonstration, device: &burn::prelude::Device) -> Result<Vec<Option<[f64; 3]>>> {
        let rows = windows(d);
        let mut out = vec![None; d.steps.len()];
        if rows.is_empty() {
            return Ok(out);
        }
        let mut s = Samples::new(1, D_INPUT, 3);
        for (_, x) in &rows {
            s.push(x, &[0.0; 3]);
        }
        self.input.apply(&mut s.x);
        let y = predict(&self.net, &s, 4096, device)?;
        for ((t, _), a) in rows.iter().zip(y.chunks(3)) {
            out[*t] = Some([0, 1, 2].map(|j| a[j] as f64 / SCALE));
        }
        Ok(out)
    }

    /// Labels for every episode of `demos` ([`super::bc::read_labels`]'s layout), for `file`.
    pub fn labels(&self, demos: &[Demonstration], file: &str, device: &burn::prelude::Device) -> Result<StepLabels> {
        let mut labels = std::collections::BTreeMap::new();
        for d in demos {
            labels.insert(labels_key(d), self.actions(d, device)?);
        }
        Ok(StepLabels { file: file.into(), labels })
    }

    /// Saves `inverse.json` and `inverse.bpk` into `dir`.
    pub fn save(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| Error::file(dir, format!("cannot create: {e}")))?;
        save_weights(&self.net, &dir.join("inverse.bpk"))?;
        let file = InverseFile {
            format: FORMAT.into(),
            config: self.config.clone(),
            input: self.input.clone(),
            trained: self.trained.clone(),
        };
        let text = serde_json::to_vec_pretty(&file).map_err(|e| Error::invalid("inverse.json", e.to_string()))?;
        Ok(write_atomic(&dir.join("inverse.json"), &text, Existing::Replace)?)
    }

    /// Reads a model [`InverseModel::save`] wrote; a missing, edited or mismatched file is an
    /// error naming it.
    pub fn load(dir: &Path, device: &burn::prelude::Device) -> Result<InverseModel> {
        let path = dir.join("inverse.json");
        let text = virl_env::fsio::read_text(&path, 64 << 20)?;
        let f: InverseFile =
            serde_json::from_str(&text).map_err(|e| Error::file(&path, format!("not an inverse model: {e}")))?;
        if f.format != FORMAT {
            return Err(Error::file(&path, format!("format '{}': expected '{FORMAT}'", f.format)));
        }
        f.config.validate().map_err(|e| Error::file(&path, e.to_string()))?;
        if !f.input.fits(D_INPUT) {
            return Err(Error::file(&path, format!("input: not a standardisation of {D_INPUT} finite features")));
        }
        let net = load_weights(&f.config.net(), device, &dir.join("inverse.bpk"))?;
        Ok(InverseModel { config: f.config, input: f.input, trained: f.trained, net })
    }
}

/// How often labels agree with the true actions: (steps with both, of them with the same class
/// of [`super::lba`]). For scoring only: a learner never sees `a_star`.
pub fn agreement(labels: &StepLabels, demos: &[Demonstration]) -> (usize, usize) {
    let (mut steps, mut same) = (0, 0);
    for d in demos {
        let Some(l) = labels.labels.get(&labels_key(d)) else { continue };
        for (s, a) in d.steps.iter().zip(l) {
            if let (Some(t), Some(a)) = (s.a_star, a) {
                steps += 1;
                same += usize::from(action_class(a, DEADBAND) == action_class(&t, DEADBAND));
            }
        }
    }
    (steps, same)
}

/// Writes labels as the JSON file `virl train bc` reads (`{"labels": FILE}`), atomically.
pub fn write_labels(labels: &StepLabels, path: &Path, existing: Existing) -> Result<()> {
    let text = serde_json::to_vec(&labels.labels).map_err(|e| Error::invalid("labels", e.to_string()))?;
    Ok(write_atomic(path, &text, existing)?)
}
