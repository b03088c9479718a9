//! A seeded supervised training loop: Adam, minibatches shuffled from the run's seed and the
//! epoch, early stopping on the validation loss, and checkpoints (weights, optimiser state,
//! the best weights, the loop's state) that `resume` continues from to the same weights as an
//! uninterrupted run.

use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};
use virl_env::fsio::{Existing, read_text, write_atomic};

use super::{Mlp, MlpConfig, Samples, SeqRegressor, SeqRegressorConfig};
use crate::{Error, Result};

/// Settings of a training run.
#[derive(Config, Debug)]
pub struct TrainConfig {
    /// Adam's learning rate (the paper's 1e-3).
    #[config(default = 1e-3)]
    pub learning_rate: f64,
    /// Samples per minibatch.
    #[config(default = 256)]
    pub batch_size: usize,
    /// Most epochs.
    #[config(default = 60)]
    pub max_epochs: usize,
    /// Epochs without a better validation loss before stopping.
    #[config(default = 8)]
    pub patience: usize,
}

/// The loop's settings for an MLP of `hidden` widths, checked (the widths, then the loop's).
pub fn mlp_settings(
    hidden: &[usize],
    learning_rate: f64,
    batch_size: usize,
    max_epochs: usize,
    patience: usize,
) -> Result<TrainConfig> {
    if hidden.is_empty() || hidden.iter().any(|h| *h == 0 || *h > 4096) {
        return Err(Error::invalid("hidden", format!("{hidden:?}: one or more widths in 1..=4096")));
    }
    let t = TrainConfig::new()
        .with_learning_rate(learning_rate)
        .with_batch_size(batch_size)
        .with_max_epochs(max_epochs)
        .with_patience(patience);
    t.validate()?;
    Ok(t)
}

impl TrainConfig {
    /// Checks every value, naming it.
    pub fn validate(&self) -> Result<()> {
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0 && self.learning_rate <= 1.0) {
            return Err(Error::invalid("learning_rate", format!("{:?}: must be in (0, 1]", self.learning_rate)));
        }
        if self.batch_size == 0 || self.batch_size > 1 << 20 {
            return Err(Error::invalid("batch_size", format!("{}: must be in 1..=1048576", self.batch_size)));
        }
        if self.max_epochs == 0 || self.max_epochs > 100_000 {
            return Err(Error::invalid("max_epochs", format!("{}: must be in 1..=100000", self.max_epochs)));
        }
        Ok(())
    }
}

/// A network the loop trains: samples' inputs `[batch, time, d_input]` → `[batch, d_output]`.
pub trait Regressor: Module + Clone {
    /// The prediction for a batch of samples.
    fn regress(&self, x: Tensor<3>) -> Tensor<2>;

    /// The mean squared error of the samples `idx` and its gradients, computed without the
    /// autodiff graph where the network has such a kernel (`None`: it has not).
    fn direct_grads(
        &self,
        _data: &Samples,
        _idx: &[usize],
        _device: &Device,
    ) -> Option<Result<(f64, GradientsParams)>> {
        None
    }
}

/// The settings a [`Regressor`] is built from.
pub trait RegressorConfig {
    /// The network built.
    type Net: Regressor;
    /// The network with initial weights from `seed`.
    fn init_net(&self, seed: u64, device: &Device) -> Self::Net;
}

impl Regressor for SeqRegressor {
    fn regress(&self, x: Tensor<3>) -> Tensor<2> {
        self.forward(x)
    }

    /// [`SeqRegressor::native_loss_and_grads`].
    fn direct_grads(&self, data: &Samples, idx: &[usize], device: &Device) -> Option<Result<(f64, GradientsParams)>> {
        let grad_device = device.clone().without_autodiff();
        Some(self.native_loss_and_grads(&data.x_rows(idx), &data.y_rows(idx), idx.len(), data.time, &grad_device))
    }
}

impl RegressorConfig for SeqRegressorConfig {
    type Net = SeqRegressor;
    fn init_net(&self, seed: u64, device: &Device) -> SeqRegressor {
        self.init_seeded(seed, device)
    }
}

impl Regressor for Mlp {
    /// A window's frames side by side: `[batch, time × d_input]`.
    fn regress(&self, x: Tensor<3>) -> Tensor<2> {
        let [b, t, d] = x.dims();
        self.forward(x.reshape([b, t * d]))
    }

    /// [`Mlp::native_loss_and_grads`], a window's frames side by side.
    fn direct_grads(&self, data: &Samples, idx: &[usize], device: &Device) -> Option<Result<(f64, GradientsParams)>> {
        let grad_device = device.clone().without_autodiff();
        Some(self.native_loss_and_grads(&data.x_rows(idx), &data.y_rows(idx), idx.len(), &grad_device))
    }
}

impl RegressorConfig for MlpConfig {
    type Net = Mlp;
    fn init_net(&self, seed: u64, device: &Device) -> Mlp {
        self.init_seeded(seed, device)
    }
}

/// What a training run did.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// Epochs run.
    pub epochs: usize,
    /// The epoch whose weights were kept (best validation loss), 1-based.
    pub best_epoch: usize,
    /// Its validation loss (MSE on normalised targets).
    pub best_validation_loss: f64,
    /// Training loss per epoch.
    pub train_loss: Vec<f64>,
    /// Validation loss per epoch.
    pub validation_loss: Vec<f64>,
    /// Wall time of the epochs run in this process, s.
    pub seconds: f64,
    /// Training samples per second (forward and backward), in this process.
    pub train_samples_per_second: f64,
}

/// The loop's state between epochs, saved with each checkpoint.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct LoopState {
    report: TrainReport,
    stalled: usize,
    stopped: bool,
}

/// Where a run keeps its checkpoint: `latest.bpk` (weights), `optimizer.bpk`, `best.bpk` and
/// `state.json`, in a folder.
pub struct Checkpoint {
    dir: PathBuf,
}

impl Checkpoint {
    /// A checkpoint folder (created when first written).
    pub fn new(dir: &Path) -> Checkpoint {
        Checkpoint { dir: dir.to_path_buf() }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// Whether a checkpoint is there.
    pub fn exists(&self) -> bool {
        self.path("state.json").is_file()
    }

    fn save<N: Regressor>(&self, model: &N, best: &N, optim: &ModuleOptimizer, state: &LoopState) -> Result<()> {
        std::fs::create_dir_all(&self.dir).map_err(|e| Error::file(&self.dir, format!("cannot create: {e}")))?;
        // Each file is written beside its final name and renamed; state.json last, so a
        // checkpoint that is read is complete.
        let save = |name: &str, f: &dyn Fn(&Path) -> std::result::Result<(), String>| -> Result<()> {
            let final_path = self.path(name);
            let tmp = virl_env::fsio::temp_sibling(&final_path, "tmp");
            f(&tmp).map_err(|e| {
                let _ = std::fs::remove_file(&tmp);
                Error::file(&final_path, format!("cannot write: {e}"))
            })?;
            std::fs::rename(&tmp, &final_path).map_err(|e| Error::file(&final_path, format!("cannot write: {e}")))
        };
        save("latest.bpk", &|p| model.clone().save_file(p).map_err(|e| format!("{e:?}")))?;
        save("best.bpk", &|p| best.clone().save_file(p).map_err(|e| format!("{e:?}")))?;
        save("optimizer.bpk", &|p| optim.save(p).map_err(|e| format!("{e:?}")))?;
        let text = serde_json::to_vec_pretty(state).expect("the loop state serialises");
        Ok(write_atomic(&self.path("state.json"), &text, Existing::Replace)?)
    }

    fn load<C: RegressorConfig>(
        &self,
        config: &C,
        device: &Device,
        optim: ModuleOptimizer,
    ) -> Result<(C::Net, C::Net, ModuleOptimizer, LoopState)> {
        let state_path = self.path("state.json");
        let state: LoopState = serde_json::from_str(&read_text(&state_path, 64 << 20)?)
            .map_err(|e| Error::file(&state_path, format!("not a checkpoint state: {e}")))?;
        let latest = load_weights(config, device, &self.path("latest.bpk"))?;
        let best = load_weights(config, device, &self.path("best.bpk"))?;
        let optim_path = self.path("optimizer.bpk");
        let optim =
            optim.load(&optim_path).map_err(|e| Error::file(&optim_path, format!("not an optimiser state: {e:?}")))?;
        Ok((latest, best, optim, state))
    }
}

/// Writes a module's weights to the burnpack file `path`: beside it first, then renamed, so a
/// file that exists is whole.
pub fn save_weights<M: Module + Clone>(model: &M, path: &Path) -> Result<()> {
    let tmp = virl_env::fsio::temp_sibling(path, "tmp");
    model.clone().save_file(&tmp).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::file(path, format!("cannot write: {e:?}"))
    })?;
    std::fs::rename(&tmp, path).map_err(|e| Error::file(path, format!("cannot write: {e}")))
}

/// The error a training loop stops with when interrupted (Ctrl-C, SIGTERM): how far it got
/// (`done`, e.g. "12 epochs") and, when it keeps a checkpoint in `checkpoint`, how to go on.
pub fn interrupted(done: &str, checkpoint: Option<&Path>) -> crate::Error {
    let how = checkpoint.map_or(String::new(), |d| format!("; continue with --resume (checkpoint in {})", d.display()));
    crate::Error::invalid("interrupted", format!("after {done}{how}"))
}

/// Writes an optimiser's state to `path`: beside it first, then renamed.
pub fn save_optimizer(optim: &ModuleOptimizer, path: &Path) -> Result<()> {
    let tmp = virl_env::fsio::temp_sibling(path, "tmp");
    optim.save(&tmp).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::file(path, format!("cannot write: {e:?}"))
    })?;
    std::fs::rename(&tmp, path).map_err(|e| Error::file(path, format!("cannot write: {e}")))
}

/// `template` with the weights of the burnpack file `path`; a missing, truncated or edited
/// file, or weights of another shape, is an error naming the file.
pub fn load_module<M: Module>(template: M, path: &Path) -> Result<M> {
    if !path.is_file() {
        return Err(Error::file(path, "missing (or not a regular file)"));
    }
    template.try_load_file(path).map_err(|e| {
        Error::file(path, format!("cannot load the weights (truncated, edited, or of another network): {e:?}"))
    })
}

/// A network of `config` with the weights of the burnpack file `path`; a missing, truncated or
/// edited file, or weights of another shape, is an error naming the file.
pub fn load_weights<C: RegressorConfig>(config: &C, device: &Device, path: &Path) -> Result<C::Net> {
    if !path.is_file() {
        return Err(Error::file(path, "missing (or not a regular file)"));
    }
    config.init_net(0, device).try_load_file(path).map_err(|e| {
        Error::file(path, format!("cannot load the weights (truncated, edited, or of another network): {e:?}"))
    })
}

fn mse(pred: Tensor<2>, target: Tensor<2>) -> Tensor<1> {
    (pred - target).powi_scalar(2).mean()
}

fn scalar(t: Tensor<1>) -> f64 {
    t.into_scalar::<f32>() as f64
}

/// The mean squared error of samples `idx` and its gradients: the network's direct kernel
/// where it has one ([`Regressor::direct_grads`]), burn's autodiff otherwise.
pub fn minibatch_grads<N: Regressor>(
    model: &N,
    data: &Samples,
    idx: &[usize],
    device: &Device,
) -> Result<(f64, GradientsParams)> {
    if let Some(direct) = model.direct_grads(data, idx, device) {
        return direct;
    }
    autodiff_grads(model, data, idx, device)
}

/// [`minibatch_grads`] by burn's autodiff, whatever the network (to compare with a direct
/// kernel).
pub fn autodiff_grads<N: Regressor>(
    model: &N,
    data: &Samples,
    idx: &[usize],
    device: &Device,
) -> Result<(f64, GradientsParams)> {
    let loss = mse(model.regress(data.x_tensor(idx, device)), data.y_tensor(idx, device));
    let grads = GradientsParams::from_grads(loss.backward(), model);
    Ok((scalar(loss.detach()), grads))
}

/// Mean loss over samples, in minibatches, without gradients.
pub fn evaluate<N: Regressor>(model: &N, data: &Samples, batch: usize, device: &Device) -> f64 {
    if data.is_empty() {
        return f64::NAN;
    }
    // Without autodiff: nothing records a graph that no backward pass would free.
    let (model, device) = (model.valid(), &device.clone().without_autodiff());
    let idx: Vec<usize> = (0..data.len()).collect();
    let mut sum = 0.0;
    for chunk in idx.chunks(batch.max(1)) {
        let loss = mse(model.regress(data.x_tensor(chunk, device)), data.y_tensor(chunk, device));
        sum += scalar(loss) * chunk.len() as f64;
    }
    sum / data.len() as f64
}

/// Predictions for every sample, in minibatches. # Shapes: `[n × d_output]` row-major.
pub fn predict<N: Regressor>(model: &N, data: &Samples, batch: usize, device: &Device) -> Result<Vec<f32>> {
    let (model, device) = (model.valid(), &device.clone().without_autodiff());
    let idx: Vec<usize> = (0..data.len()).collect();
    let mut out = Vec::with_capacity(data.len() * data.d_output);
    for chunk in idx.chunks(batch.max(1)) {
        out.extend(super::to_vec(model.regress(data.x_tensor(chunk, device)))?);
    }
    Ok(out)
}

/// Trains `model` (built from `net` on `device`) on `train`, keeping the weights of the best
/// validation epoch. With a checkpoint, every epoch is saved there; with `resume`, the run
/// continues from it. `on_epoch(epoch, train_loss, validation_loss)` reports progress.
#[allow(clippy::too_many_arguments)]
pub fn fit<C: RegressorConfig>(
    net: &C,
    train: &Samples,
    validation: &Samples,
    cfg: &TrainConfig,
    seed: u64,
    device: &Device,
    checkpoint: Option<&Checkpoint>,
    resume: bool,
    on_epoch: impl FnMut(usize, f64, f64),
) -> Result<(C::Net, TrainReport)> {
    fit_from(net, None, train, validation, cfg, seed, device, checkpoint, resume, on_epoch)
}

/// [`fit`], starting from the weights of `init` instead of the seed's (fine-tuning).
#[allow(clippy::too_many_arguments)]
pub fn fit_from<C: RegressorConfig>(
    net: &C,
    init: Option<&C::Net>,
    train: &Samples,
    validation: &Samples,
    cfg: &TrainConfig,
    seed: u64,
    device: &Device,
    checkpoint: Option<&Checkpoint>,
    resume: bool,
    mut on_epoch: impl FnMut(usize, f64, f64),
) -> Result<(C::Net, TrainReport)> {
    cfg.validate()?;
    if train.is_empty() || validation.is_empty() {
        return Err(Error::invalid(
            "data",
            format!("{} training and {} validation samples: need some of each", train.len(), validation.len()),
        ));
    }
    let adam = || AdamConfig::new().init();
    let (mut model, mut best, mut optim, mut state) = match checkpoint {
        Some(c) if resume => {
            if !c.exists() {
                return Err(Error::file(&c.dir, "--resume: no checkpoint here (state.json missing)"));
            }
            c.load(net, device, adam())?
        }
        _ => {
            let m = init.cloned().unwrap_or_else(|| net.init_net(seed, device));
            let state = LoopState { report: TrainReport::default(), stalled: 0, stopped: false };
            (m.clone(), m, adam(), state)
        }
    };
    if state.report.best_epoch == 0 {
        state.report.best_validation_loss = f64::INFINITY;
    }
    let start = Instant::now();
    let mut trained = 0usize;
    let first = state.report.epochs;
    for epoch in first..cfg.max_epochs {
        if state.stopped || virl_env::fsio::interrupted() {
            break;
        }
        let mut order: Vec<usize> = (0..train.len()).collect();
        order.shuffle(&mut StdRng::seed_from_u64(seed ^ (epoch as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)));
        let mut total = 0.0;
        for chunk in order.chunks(cfg.batch_size) {
            let (loss, grads) = minibatch_grads(&model, train, chunk, device)?;
            total += loss * chunk.len() as f64;
            model = optim.step(cfg.learning_rate, model, grads);
            trained += chunk.len();
        }
        let train_loss = total / train.len() as f64;
        let val_loss = evaluate(&model, validation, cfg.batch_size, device);
        let r = &mut state.report;
        r.epochs = epoch + 1;
        r.train_loss.push(train_loss);
        r.validation_loss.push(val_loss);
        if val_loss < r.best_validation_loss {
            r.best_validation_loss = val_loss;
            r.best_epoch = epoch + 1;
            best = model.clone();
            state.stalled = 0;
        } else {
            state.stalled += 1;
            state.stopped = state.stalled >= cfg.patience;
        }
        if let Some(c) = checkpoint {
            c.save(&model, &best, &optim, &state)?;
        }
        on_epoch(epoch + 1, train_loss, val_loss);
    }
    let seconds = start.elapsed().as_secs_f64();
    state.report.seconds = seconds;
    state.report.train_samples_per_second = if seconds > 0.0 { trained as f64 / seconds } else { 0.0 };
    Ok((best, state.report))
}

#[cfg(test)]
mod tests {
    #[test]
    fn an_interrupted_run_says_how_far_it_got_and_how_to_go_on() {
        let dir = std::path::Path::new("out/checkpoints");
        let e = super::interrupted("3 epochs", Some(dir)).to_string();
        assert!(e.contains("after 3 epochs") && e.contains("--resume") && e.contains("out/checkpoints"), "{e}");
        let e = super::interrupted("512 timesteps", None).to_string();
        assert!(e.contains("after 512 timesteps") && !e.contains("--resume"), "{e}");
    }
}
