//! burn building blocks shared by the learners: the CPU device, seeding and thread count,
//! normalisation, sequence regressors (stacked LSTMs with an MLP head), and a seeded training
//! loop with early stopping, checkpoints and resume ([`train`]).
//!
//! burn 0.22's API is runtime-dispatched: tensors and modules carry their device, and a device
//! made with [`device`] records gradients (autodiff on the `flex` CPU backend).

pub mod lstm;
pub mod train;

use burn::nn::{Linear, LinearConfig, Relu};
use burn::prelude::*;
use serde::{Deserialize, Serialize};

use self::lstm::FusedLstm;
use crate::{Error, Result};

/// The CPU device with autodiff. Networks get their initial weights from
/// [`SeqRegressorConfig::init_seeded`]; `seed` also seeds burn's generator for any other random
/// tensor (under the same lock, so it cannot disturb an initialisation in another thread).
pub fn device(seed: u64) -> Device {
    let d = Device::flex().autodiff();
    let _alone = INIT.lock().unwrap_or_else(|p| p.into_inner());
    d.seed(seed);
    d
}

/// Sets the number of threads the CPU backend uses (once per process; later calls are no-ops
/// that report the count in force).
pub fn set_threads(threads: usize) -> Result<usize> {
    if threads == 0 || threads > 1024 {
        return Err(Error::invalid("--threads", format!("{threads}: must be in 1..=1024")));
    }
    let _ = rayon::ThreadPoolBuilder::new().num_threads(threads).build_global();
    Ok(rayon::current_num_threads())
}

/// Keeps freed memory in the process instead of returning it to the system at once. Training
/// allocates and frees many tensors of the same sizes every step; with glibc's defaults, large
/// ones are mapped and unmapped each time and the heap top is trimmed, so a good share of a
/// step goes to page faults. Call once, at the start of a program that trains.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes allocator thresholds; it is called before any training
    // thread starts.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 256 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}

/// Per-feature mean and standard deviation, saved beside a model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Normalizer {
    /// Mean of each feature.
    pub mean: Vec<f64>,
    /// Standard deviation of each feature (at least 1e-6).
    pub std: Vec<f64>,
}

impl Normalizer {
    /// Fits to rows of `dim` features (`data.len()` a multiple of `dim`).
    pub fn fit(data: &[f32], dim: usize) -> Normalizer {
        let n = (data.len() / dim.max(1)).max(1) as f64;
        let mut mean = vec![0.0; dim];
        for row in data.chunks(dim) {
            for (m, v) in mean.iter_mut().zip(row) {
                *m += *v as f64 / n;
            }
        }
        let mut var = vec![0.0; dim];
        for row in data.chunks(dim) {
            for ((s, v), m) in var.iter_mut().zip(row).zip(&mean) {
                *s += (*v as f64 - m).powi(2) / n;
            }
        }
        Normalizer { mean, std: var.into_iter().map(|v| v.sqrt().max(1e-6)).collect() }
    }

    /// Whether it has `dim` features with finite means and finite, positive deviations (a
    /// normalisation read from a file is checked with this before use).
    pub fn fits(&self, dim: usize) -> bool {
        self.mean.len() == dim
            && self.std.len() == dim
            && self.mean.iter().all(|v| v.is_finite())
            && self.std.iter().all(|s| s.is_finite() && *s > 0.0)
    }

    /// Normalises rows in place.
    pub fn apply(&self, data: &mut [f32]) {
        let dim = self.mean.len();
        for row in data.chunks_mut(dim) {
            for ((v, m), s) in row.iter_mut().zip(&self.mean).zip(&self.std) {
                *v = ((*v as f64 - m) / s) as f32;
            }
        }
    }

    /// Undoes [`Normalizer::apply`] on rows in place.
    pub fn invert(&self, data: &mut [f32]) {
        let dim = self.mean.len();
        for row in data.chunks_mut(dim) {
            for ((v, m), s) in row.iter_mut().zip(&self.mean).zip(&self.std) {
                *v = (*v as f64 * s + m) as f32;
            }
        }
    }
}

/// A stacked two-layer LSTM and a two-layer ReLU MLP head: the paper's in-fill networks
/// (keypoints: LSTM 64 → LSTM 64 → FC 256 → FC 64 → 12; objects: LSTM 64 → LSTM 32 → FC 256 →
/// FC 64 → 3).
#[derive(Config, Debug)]
pub struct SeqRegressorConfig {
    /// Features per time step.
    pub d_input: usize,
    /// Hidden size of the first LSTM.
    #[config(default = 64)]
    pub hidden1: usize,
    /// Hidden size of the second LSTM.
    #[config(default = 64)]
    pub hidden2: usize,
    /// Width of the first fully connected layer.
    #[config(default = 256)]
    pub fc1: usize,
    /// Width of the second fully connected layer.
    #[config(default = 64)]
    pub fc2: usize,
    /// Outputs.
    pub d_output: usize,
    /// Also read the sequence backwards from its end (offline in-fill: the input is the frames
    /// before the target followed by the frames after it, nearest last).
    #[config(default = false)]
    pub bidirectional: bool,
}

/// Two LSTM layers.
#[derive(Module, Debug)]
pub struct LstmStack {
    first: FusedLstm,
    second: FusedLstm,
}

impl LstmStack {
    fn new(d_input: usize, h1: usize, h2: usize, device: &Device) -> LstmStack {
        LstmStack { first: FusedLstm::new(d_input, h1, device), second: FusedLstm::new(h1, h2, device) }
    }

    /// The last hidden state. # Shapes: `[batch, time, d_input]` → `[batch, h2]`.
    fn forward(&self, x: Tensor<3>) -> Tensor<2> {
        let (h, _) = self.first.forward(x, true);
        let (_, last) = self.second.forward(h.expect("asked for the sequence"), false);
        last
    }
}

/// The network of [`SeqRegressorConfig`].
#[derive(Module, Debug)]
pub struct SeqRegressor {
    past: LstmStack,
    future: Option<LstmStack>,
    fc1: Linear,
    fc2: Linear,
    out: Linear,
    relu: Relu,
}

/// burn's weight initialisation draws from a generator the seed may set for the whole process,
/// so initialisations are serialised: each seeds, then draws, alone.
pub(crate) static INIT: std::sync::Mutex<()> = std::sync::Mutex::new(());

impl SeqRegressorConfig {
    /// The network with initial weights from `seed`: the same seed gives the same weights,
    /// whatever else the process is doing.
    pub fn init_seeded(&self, seed: u64, device: &Device) -> SeqRegressor {
        let _alone = INIT.lock().unwrap_or_else(|p| p.into_inner());
        device.seed(seed);
        let net = self.init(device);
        // burn draws a parameter's initial values when it is first used: use every one now,
        // while the generator is ours.
        let _ = net.forward(Tensor::zeros([1, 2, self.d_input], device)).detach();
        net
    }

    /// The network, initialised from the device's current generator (see
    /// [`SeqRegressorConfig::init_seeded`] for reproducible weights).
    pub fn init(&self, device: &Device) -> SeqRegressor {
        let past = LstmStack::new(self.d_input, self.hidden1, self.hidden2, device);
        let future = self.bidirectional.then(|| LstmStack::new(self.d_input, self.hidden1, self.hidden2, device));
        let head_in = self.hidden2 * if self.bidirectional { 2 } else { 1 };
        SeqRegressor {
            past,
            future,
            fc1: LinearConfig::new(head_in, self.fc1).init(device),
            fc2: LinearConfig::new(self.fc1, self.fc2).init(device),
            out: LinearConfig::new(self.fc2, self.d_output).init(device),
            relu: Relu::new(),
        }
    }
}

impl SeqRegressor {
    /// # Shapes
    /// `[batch, time, d_input]` → `[batch, d_output]`; bidirectional: the time axis holds `T`
    /// frames before the target, then `T` frames after it in reverse order (nearest last).
    pub fn forward(&self, x: Tensor<3>) -> Tensor<2> {
        let h = match &self.future {
            None => self.past.forward(x),
            Some(future) => {
                let [b, t, d] = x.dims();
                let half = t / 2;
                let before = x.clone().slice([0..b, 0..half, 0..d]);
                let after = x.slice([0..b, half..t, 0..d]);
                Tensor::cat(vec![self.past.forward(before), future.forward(after)], 1)
            }
        };
        let h = self.relu.forward(self.fc1.forward(h));
        let h = self.relu.forward(self.fc2.forward(h));
        self.out.forward(h)
    }
}

/// Rows of `T × d_input` sequences and `d_output` targets, as f32.
#[derive(Clone, Debug, Default)]
pub struct Samples {
    /// Inputs, `[n, time, d_input]` row-major.
    pub x: Vec<f32>,
    /// Targets, `[n, d_output]` row-major.
    pub y: Vec<f32>,
    /// Time steps per sample.
    pub time: usize,
    /// Features per time step.
    pub d_input: usize,
    /// Outputs per sample.
    pub d_output: usize,
}

impl Samples {
    /// Empty samples of the given shape.
    pub fn new(time: usize, d_input: usize, d_output: usize) -> Samples {
        Samples { x: Vec::new(), y: Vec::new(), time, d_input, d_output }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.y.len() / self.d_output.max(1)
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Appends one sample.
    pub fn push(&mut self, x: &[f32], y: &[f32]) {
        debug_assert_eq!(x.len(), self.time * self.d_input);
        debug_assert_eq!(y.len(), self.d_output);
        self.x.extend_from_slice(x);
        self.y.extend_from_slice(y);
    }

    /// The inputs of samples `idx` as a tensor. # Shapes: `[idx.len(), time, d_input]`.
    pub fn x_tensor(&self, idx: &[usize], device: &Device) -> Tensor<3> {
        let w = self.time * self.d_input;
        let mut v = Vec::with_capacity(idx.len() * w);
        for &i in idx {
            v.extend_from_slice(&self.x[i * w..(i + 1) * w]);
        }
        Tensor::from_data(TensorData::new(v, [idx.len(), self.time, self.d_input]), device)
    }

    /// The targets of samples `idx` as a tensor. # Shapes: `[idx.len(), d_output]`.
    pub fn y_tensor(&self, idx: &[usize], device: &Device) -> Tensor<2> {
        let w = self.d_output;
        let mut v = Vec::with_capacity(idx.len() * w);
        for &i in idx {
            v.extend_from_slice(&self.y[i * w..(i + 1) * w]);
        }
        Tensor::from_data(TensorData::new(v, [idx.len(), self.d_output]), device)
    }
}

/// A tensor's values as f32.
pub fn to_vec(t: Tensor<2>) -> Result<Vec<f32>> {
    t.into_data().try_to_vec::<f32>().map_err(|e| Error::invalid("tensor", format!("{e:?}")))
}

/// A ReLU multilayer perceptron (the mapper's forward-kinematics network is 4 → 256 → 64 → 3).
#[derive(Config, Debug)]
pub struct MlpConfig {
    /// Inputs.
    pub d_input: usize,
    /// Widths of the hidden layers.
    pub hidden: Vec<usize>,
    /// Outputs.
    pub d_output: usize,
}

/// The network of [`MlpConfig`].
#[derive(Module, Debug)]
pub struct Mlp {
    layers: Vec<Linear>,
    relu: Relu,
}

impl MlpConfig {
    /// The network with initial weights from `seed` (see [`SeqRegressorConfig::init_seeded`]).
    pub fn init_seeded(&self, seed: u64, device: &Device) -> Mlp {
        let _alone = INIT.lock().unwrap_or_else(|p| p.into_inner());
        device.seed(seed);
        let net = self.init(device);
        let _ = net.forward(Tensor::zeros([1, self.d_input], device)).detach();
        net
    }

    /// The network, initialised from the device's current generator.
    pub fn init(&self, device: &Device) -> Mlp {
        let widths: Vec<usize> =
            std::iter::once(self.d_input).chain(self.hidden.iter().copied()).chain([self.d_output]).collect();
        Mlp {
            layers: widths.windows(2).map(|w| LinearConfig::new(w[0], w[1]).init(device)).collect(),
            relu: Relu::new(),
        }
    }
}

impl Mlp {
    /// The layers, input first (ReLU between them).
    pub fn layers(&self) -> &[Linear] {
        &self.layers
    }

    /// # Shapes
    /// `[batch, d_input]` → `[batch, d_output]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let last = self.layers.len().saturating_sub(1);
        self.layers.iter().enumerate().fold(x, |h, (i, layer)| {
            let h = layer.forward(h);
            if i < last { self.relu.forward(h) } else { h }
        })
    }
}
