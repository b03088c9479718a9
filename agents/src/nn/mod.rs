//! burn building blocks shared by the learners: the CPU device, seeding and thread count,
//! normalisation, sequence regressors (stacked LSTMs with an MLP head), and a seeded training
//! loop with early stopping, checkpoints and resume ([`train`]).
//!
//! burn 0.22's API is runtime-dispatched: tensors and modules carry their device, and a device
//! made with [`device`] records gradients (autodiff on the `flex` CPU backend).

pub mod adam;
pub mod lstm;
pub mod native;
pub mod train;

use burn::nn::{Linear, LinearConfig, Relu};
use burn::optim::GradientsParams;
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

/// A feature whose standard deviation is below this is constant to [`Normalizer::fit`].
pub const CONSTANT_STD: f64 = 1e-6;

/// Per-feature mean and standard deviation, saved beside a model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Normalizer {
    /// Mean of each feature.
    pub mean: Vec<f64>,
    /// Standard deviation of each feature; 1 for a feature constant in the data fitted to
    /// ([`Normalizer::fit`]).
    pub std: Vec<f64>,
}

impl Normalizer {
    /// Fits to rows of `dim` features (`data.len()` a multiple of `dim`). A feature whose
    /// deviation is below [`CONSTANT_STD`] is constant in the data and is only centred (scale 1,
    /// as scikit-learn's `StandardScaler` does): dividing by its near-zero deviation made any
    /// value it takes later, unseen in training, a million standard deviations out, which
    /// saturated a network's first layer (a cloned onion policy seeing an onion in a quadrant of
    /// the tray where the demonstrator never put one carried its onion off in a straight line).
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
        let std = var.into_iter().map(f64::sqrt).map(|s| if s < CONSTANT_STD { 1.0 } else { s }).collect();
        Normalizer { mean, std }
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

/// burn draws a parameter's initial values when it is first read; reads every one (called
/// under [`INIT`], while the generator is the caller's), so that none is drawn later from
/// whatever state the generator is in then (a recurrent weight a one-frame window never uses,
/// say).
pub(crate) fn materialize<M: Module>(module: &M) {
    struct Touch;
    impl burn::module::ModuleVisitor for Touch {
        fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
            let _ = param.val();
        }
    }
    module.visit(&mut Touch);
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
        materialize(&net);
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

/// Gives the layer `l` the weights and bias of `d` (of the same sizes), on `l`'s device: the
/// inverse of [`dense_of`].
pub(crate) fn set_dense(l: &mut Linear, d: &native::Dense) {
    let device = l.weight.val().device();
    l.weight =
        burn::module::Param::from_tensor(Tensor::from_data(TensorData::new(d.w.clone(), [d.d_in, d.d_out]), &device));
    l.bias =
        Some(burn::module::Param::from_tensor(Tensor::from_data(TensorData::new(d.b.clone(), [d.d_out]), &device)));
}

pub(crate) fn dense_of(l: &Linear) -> Result<native::Dense> {
    let [d_in, d_out] = l.weight.shape().dims::<2>();
    let b = match &l.bias {
        Some(b) => native::read(b)?,
        None => vec![0.0; d_out],
    };
    Ok(native::Dense { d_in, d_out, w: native::read(&l.weight)?, b })
}

fn lstm_of(l: &FusedLstm) -> Result<native::Lstm> {
    Ok(native::Lstm { input: dense_of(&l.input)?, w_h: native::read(&l.recurrent.weight)?, h: l.d_hidden() })
}

fn stack_of(s: &LstmStack) -> Result<native::Stack> {
    Ok(native::Stack { first: lstm_of(&s.first)?, second: lstm_of(&s.second)? })
}

pub(crate) fn put_dense(grads: &mut GradientsParams, l: &Linear, g: native::Dense, device: &Device) {
    native::register(grads, l.weight.id, g.w, [g.d_in, g.d_out], device);
    if let Some(b) = &l.bias {
        native::register(grads, b.id, g.b, [g.d_out], device);
    }
}

fn put_stack(grads: &mut GradientsParams, s: &LstmStack, g: native::Stack, device: &Device) {
    for (layer, g) in [(&s.first, g.first), (&s.second, g.second)] {
        put_dense(grads, &layer.input, g.input, device);
        if !g.w_h.is_empty() {
            native::register(grads, layer.recurrent.weight.id, g.w_h, [g.h, 4 * g.h], device);
        }
    }
}

impl SeqRegressor {
    /// The weights as flat arrays, for [`native`].
    pub(crate) fn native(&self) -> Result<native::SeqNet> {
        Ok(native::SeqNet {
            past: stack_of(&self.past)?,
            future: self.future.as_ref().map(stack_of).transpose()?,
            fc1: dense_of(&self.fc1)?,
            fc2: dense_of(&self.fc2)?,
            out: dense_of(&self.out)?,
        })
    }

    /// The mean squared error of the predictions for `batch` windows `x` of `window` frames
    /// (the layout of [`Samples`]) against `y`, and its gradients as burn's optimisers take
    /// them (tensors on `grad_device`, the training device without autodiff), computed by
    /// [`native`] instead of the autodiff graph.
    pub fn native_loss_and_grads(
        &self,
        x: &[f32],
        y: &[f32],
        batch: usize,
        window: usize,
        grad_device: &Device,
    ) -> Result<(f64, GradientsParams)> {
        let (loss, g) = self.native()?.loss_and_grads(x, y, batch, window)?;
        let mut grads = GradientsParams::new();
        put_stack(&mut grads, &self.past, g.past, grad_device);
        if let (Some(f), Some(gf)) = (&self.future, g.future) {
            put_stack(&mut grads, f, gf, grad_device);
        }
        put_dense(&mut grads, &self.fc1, g.fc1, grad_device);
        put_dense(&mut grads, &self.fc2, g.fc2, grad_device);
        put_dense(&mut grads, &self.out, g.out, grad_device);
        Ok((loss, grads))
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

    /// The inputs of samples `idx`, `[idx.len(), time, d_input]` row-major.
    pub fn x_rows(&self, idx: &[usize]) -> Vec<f32> {
        let w = self.time * self.d_input;
        let mut v = Vec::with_capacity(idx.len() * w);
        for &i in idx {
            v.extend_from_slice(&self.x[i * w..(i + 1) * w]);
        }
        v
    }

    /// The targets of samples `idx`, `[idx.len(), d_output]` row-major.
    pub fn y_rows(&self, idx: &[usize]) -> Vec<f32> {
        let w = self.d_output;
        let mut v = Vec::with_capacity(idx.len() * w);
        for &i in idx {
            v.extend_from_slice(&self.y[i * w..(i + 1) * w]);
        }
        v
    }

    /// The inputs of samples `idx` as a tensor. # Shapes: `[idx.len(), time, d_input]`.
    pub fn x_tensor(&self, idx: &[usize], device: &Device) -> Tensor<3> {
        Tensor::from_data(TensorData::new(self.x_rows(idx), [idx.len(), self.time, self.d_input]), device)
    }

    /// The targets of samples `idx` as a tensor. # Shapes: `[idx.len(), d_output]`.
    pub fn y_tensor(&self, idx: &[usize], device: &Device) -> Tensor<2> {
        Tensor::from_data(TensorData::new(self.y_rows(idx), [idx.len(), self.d_output]), device)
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
        materialize(&net);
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

    /// The network with the weights of `net` (of the same sizes), on the same device.
    pub(crate) fn with_native(mut self, net: &native::NativeMlp) -> Mlp {
        for (l, d) in self.layers.iter_mut().zip(&net.layers) {
            set_dense(l, d);
        }
        self
    }

    /// The mean squared error of the outputs for `rows` inputs `x` (row-major) against `y`, and
    /// its gradients as burn's optimisers take them (tensors on `grad_device`, the training
    /// device without autodiff), computed directly by [`native`] instead of the autodiff graph.
    pub fn native_loss_and_grads(
        &self,
        x: &[f32],
        y: &[f32],
        rows: usize,
        grad_device: &Device,
    ) -> Result<(f64, GradientsParams)> {
        let layers = self.layers.iter().map(dense_of).collect::<Result<Vec<_>>>()?;
        let (loss, g) = native::NativeMlp { layers, activation: native::Activation::Relu }.mse_and_grads(x, y, rows)?;
        let mut grads = GradientsParams::new();
        for (l, g) in self.layers.iter().zip(g) {
            put_dense(&mut grads, l, g, grad_device);
        }
        Ok((loss, grads))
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_feature_constant_in_the_data_is_centred_but_not_scaled() {
        // Two features: one varying, one always 0 (a tray quadrant the demonstrator never used).
        let data = [1.0f32, 0.0, 3.0, 0.0, 5.0, 0.0];
        let n = Normalizer::fit(&data, 2);
        assert_eq!(n.mean, vec![3.0, 0.0]);
        assert!((n.std[0] - (8.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(n.std[1], 1.0);
        assert!(n.fits(2));
        // A value the constant feature never took stays at its own scale.
        let mut row = [3.0f32, 1.0];
        n.apply(&mut row);
        assert_eq!(row, [0.0, 1.0]);
    }
}
