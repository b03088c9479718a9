//! The sequence regressors' training gradients, computed directly instead of through burn's
//! autodiff graph: the same network ([`super::SeqRegressor`]: fused-gate LSTM layers and a ReLU
//! head), the same mean squared error, its exact derivatives by backpropagation through time.
//!
//! Why: at the in-fill networks' sizes (10 steps, 32–64 units, minibatches of 64–256) a burn
//! training step on the CPU is a few hundred small tensor operations, each recorded, allocated
//! and dispatched, and the logistic function is evaluated one scalar `exp` at a time. Here a
//! layer is one matrix product for every time step's input projection, one per step for the
//! recurrence, and in the backward pass one product each for the input and recurrent weights'
//! gradients over all steps together; the gates' functions are evaluated in vectorised loops.
//! The products are the `gemm` crate's (the kernel burn's CPU backend also uses), each on one
//! thread; a two-directional network's directions run side by side on the thread pool, each
//! computed whole on one thread, so the result does not depend on the thread count.
//!
//! The weights stay burn's: [`super::SeqRegressor`] reads them into this form for a step and the
//! gradients go back as burn [`GradientsParams`], so Adam, its state, checkpoints and files are
//! unchanged. `tests` checks the loss and every gradient against burn's autodiff.

use burn::module::{Param, ParamId};
use burn::optim::GradientsParams;
use burn::prelude::*;

use crate::{Error, Result};

/// A strided read-only matrix view: element (r, c) at `r * rs + c * cs`.
#[derive(Clone, Copy)]
pub(crate) struct View<'a, T = f32> {
    data: &'a [T],
    rs: usize,
    cs: usize,
}

impl<'a, T> View<'a, T> {
    /// A row-major `[rows, cols]` matrix.
    pub(crate) fn rows(data: &'a [T], cols: usize) -> View<'a, T> {
        View { data, rs: cols, cs: 1 }
    }

    /// The transpose of a row-major matrix of `cols` columns.
    pub(crate) fn transposed(data: &'a [T], cols: usize) -> View<'a, T> {
        View { data, rs: 1, cs: cols }
    }

    fn fits(&self, rows: usize, cols: usize) -> bool {
        rows == 0 || cols == 0 || (rows - 1) * self.rs + (cols - 1) * self.cs < self.data.len()
    }
}

/// The longest run of the inner dimension one `gemm` call sums ([`matmul`]).
pub(crate) const DEPTH_BLOCK: usize = 512;

/// `dst[m × n] (+)= a[m × k] · b[k × n]`, `dst` row-major and contiguous; f32 or f64, on the
/// calling thread.
///
/// The same numbers on every x86-64 machine: `gemm` sums the inner dimension in blocks whose
/// length it derives from the CPU's L1 cache (512 with a 32 KB 8-way cache, 1,024 with a 48 KB
/// 12-way one), and f32 sums grouped differently round differently. So a longer inner
/// dimension is split here, as `gemm` splits it with the smaller cache (⌈k / 512⌉ blocks of
/// equal length, the last shorter), each block one call that `gemm` sums whole.
pub(crate) fn matmul<T: Copy + From<f32> + 'static>(
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [T],
    accumulate: bool,
    a: View<T>,
    b: View<T>,
) {
    assert!(dst.len() >= m * n && a.fits(m, k) && b.fits(k, n), "matmul shapes");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            dst[..m * n].fill(T::from(0.0));
        }
        return;
    }
    if k > DEPTH_BLOCK {
        let block = k.div_ceil(k.div_ceil(DEPTH_BLOCK));
        for (i, k0) in (0..k).step_by(block).enumerate() {
            let kb = block.min(k - k0);
            let a_part = View { data: &a.data[k0 * a.cs..], rs: a.rs, cs: a.cs };
            let b_part = View { data: &b.data[k0 * b.rs..], rs: b.rs, cs: b.cs };
            matmul(m, n, kb, dst, accumulate || i > 0, a_part, b_part);
        }
        return;
    }
    // SAFETY: every index the product reads or writes is inside the slices (checked above:
    // the last element of each view is in bounds and the strides are non-negative); `dst`
    // does not alias `a` or `b` (a unique borrow against shared ones).
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            accumulate,
            a.data.as_ptr(),
            a.cs as isize,
            a.rs as isize,
            b.data.as_ptr(),
            b.cs as isize,
            b.rs as isize,
            T::from(1.0),
            T::from(1.0),
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// e^x to about 1e-7 relative error (Cephes' single-precision range reduction and polynomial),
/// in plain arithmetic that vectorises; arguments are clamped to [−87, 88].
#[inline(always)]
fn exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const ROUND: f32 = 12_582_912.0; // 1.5 × 2²³: adding it rounds to an integer
    let x = x.clamp(-87.0, 88.0);
    let t = x * LOG2E + ROUND;
    let n = t - ROUND;
    let r = x - n * 0.693_359_4 - n * -2.121_944_4e-4;
    let p = ((((1.987_569_1e-4 * r + 1.398_199_9e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2) * r + 1.666_666_5e-1)
        * r
        + 0.5;
    let p = p * r * r + r + 1.0;
    // 2ⁿ from n's bits in `t`'s mantissa.
    let scale = f32::from_bits(((t.to_bits() as i32 - 0x4B40_0000 + 127) << 23) as u32);
    p * scale
}

#[inline(always)]
fn logistic_in_place(v: &mut [f32]) {
    for x in v {
        *x = 1.0 / (1.0 + exp(-*x));
    }
}

/// One step's gate pre-activation gradients for one sample: `a` the gates' logistic values
/// (input, forget, output, candidate; `4h`), `tc` tanh of the cell, `c_prev` the cell before,
/// `dh` + `dh_rec` the hidden state's gradient; `dc` holds the next step's cell gradient on
/// entry and this step's (through the forget gate) on return; `dz` receives `4h` values.
#[inline(always)]
fn gate_grads_body(a: &[f32], tc: &[f32], c_prev: &[f32], dh: &[f32], dh_rec: &[f32], dc: &mut [f32], dz: &mut [f32]) {
    let h = tc.len();
    let (ai, rest) = a.split_at(h);
    let (af, rest) = rest.split_at(h);
    let (ao, ag) = rest.split_at(h);
    let (dzi, rest) = dz.split_at_mut(h);
    let (dzf, rest) = rest.split_at_mut(h);
    let (dzo, dzg) = rest.split_at_mut(h);
    let (ag, c_prev, dh, dh_rec, dc, dzg) =
        (&ag[..h], &c_prev[..h], &dh[..h], &dh_rec[..h], &mut dc[..h], &mut dzg[..h]);
    for u in 0..h {
        let (i, f, o, g, t) = (ai[u], af[u], ao[u], ag[u], tc[u]);
        let dhu = dh[u] + dh_rec[u];
        let dcu = dc[u] + dhu * o * (1.0 - t * t);
        dzi[u] = dcu * (2.0 * g - 1.0) * i * (1.0 - i);
        dzf[u] = dcu * c_prev[u] * f * (1.0 - f);
        dzo[u] = dhu * t * o * (1.0 - o);
        dzg[u] = dcu * i * 2.0 * g * (1.0 - g);
        dc[u] = dcu * f;
    }
}

fn gate_grads(a: &[f32], tc: &[f32], c_prev: &[f32], dh: &[f32], dh_rec: &[f32], dc: &mut [f32], dz: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        #[target_feature(enable = "avx2")]
        unsafe fn wide(
            a: &[f32],
            tc: &[f32],
            c_prev: &[f32],
            dh: &[f32],
            dh_rec: &[f32],
            dc: &mut [f32],
            dz: &mut [f32],
        ) {
            gate_grads_body(a, tc, c_prev, dh, dh_rec, dc, dz)
        }
        // SAFETY: the processor has AVX2 (checked above).
        unsafe { wide(a, tc, c_prev, dh, dh_rec, dc, dz) };
        return;
    }
    gate_grads_body(a, tc, c_prev, dh, dh_rec, dc, dz)
}

/// One step of the layer for a minibatch: the gates' pre-activations `z` (`[batch, 4h]`)
/// replaced by their logistic values; the cell (from `c_prev`, none at the first step), tanh of
/// it and the hidden state written (`[batch, h]` each).
#[inline(always)]
fn cell_step_body(z: &mut [f32], c_prev: Option<&[f32]>, c: &mut [f32], tc: &mut [f32], hidden: &mut [f32], h: usize) {
    logistic_in_place(z);
    for (b, a) in z.chunks_exact(4 * h).enumerate() {
        let (ai, rest) = a.split_at(h);
        let (af, rest) = rest.split_at(h);
        let (ao, ag) = rest.split_at(h);
        let span = b * h..(b + 1) * h;
        let (c, tc, hid) = (&mut c[span.clone()], &mut tc[span.clone()], &mut hidden[span.clone()]);
        match c_prev {
            Some(p) => {
                let p = &p[span];
                for u in 0..h {
                    c[u] = af[u] * p[u] + ai[u] * (2.0 * ag[u] - 1.0);
                }
            }
            None => {
                for u in 0..h {
                    c[u] = ai[u] * (2.0 * ag[u] - 1.0);
                }
            }
        }
        // tanh(c) = 2σ(2c) − 1.
        for u in 0..h {
            tc[u] = 2.0 * c[u];
        }
        logistic_in_place(tc);
        for u in 0..h {
            tc[u] = 2.0 * tc[u] - 1.0;
            hid[u] = ao[u] * tc[u];
        }
    }
}

fn cell_step(z: &mut [f32], c_prev: Option<&[f32]>, c: &mut [f32], tc: &mut [f32], hidden: &mut [f32], h: usize) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        #[target_feature(enable = "avx2")]
        unsafe fn wide(
            z: &mut [f32],
            c_prev: Option<&[f32]>,
            c: &mut [f32],
            tc: &mut [f32],
            hidden: &mut [f32],
            h: usize,
        ) {
            cell_step_body(z, c_prev, c, tc, hidden, h)
        }
        // SAFETY: the processor has AVX2 (checked above).
        unsafe { wide(z, c_prev, c, tc, hidden, h) };
        return;
    }
    cell_step_body(z, c_prev, c, tc, hidden, h)
}

/// A linear layer `y = x W + b`, `W` `[d_in, d_out]` row-major (burn's layout).
#[derive(Clone, Debug)]
pub(crate) struct Dense {
    pub d_in: usize,
    pub d_out: usize,
    pub w: Vec<f32>,
    pub b: Vec<f32>,
}

impl Dense {
    fn forward(&self, x: &[f32], rows: usize) -> Vec<f32> {
        let mut y = Vec::with_capacity(rows * self.d_out);
        for _ in 0..rows {
            y.extend_from_slice(&self.b);
        }
        matmul(rows, self.d_out, self.d_in, &mut y, true, View::rows(x, self.d_in), View::rows(&self.w, self.d_out));
        y
    }

    /// Gradients of `W` and `b` for the output gradient `dy`, and the input's when asked.
    fn backward(&self, x: &[f32], dy: &[f32], rows: usize, input_grad: bool) -> (Dense, Option<Vec<f32>>) {
        let mut dw = vec![0.0; self.d_in * self.d_out];
        matmul(self.d_in, self.d_out, rows, &mut dw, false, View::transposed(x, self.d_in), View::rows(dy, self.d_out));
        let mut db = vec![0.0f32; self.d_out];
        for row in dy.chunks(self.d_out) {
            for (s, v) in db.iter_mut().zip(row) {
                *s += v;
            }
        }
        let dx = input_grad.then(|| {
            let mut dx = vec![0.0; rows * self.d_in];
            matmul(
                rows,
                self.d_in,
                self.d_out,
                &mut dx,
                false,
                View::rows(dy, self.d_out),
                View::transposed(&self.w, self.d_out),
            );
            dx
        });
        (Dense { d_in: self.d_in, d_out: self.d_out, w: dw, b: db }, dx)
    }
}

/// A fused-gate LSTM layer ([`super::lstm::FusedLstm`]): the input projection `[d_in, 4h]`
/// with bias, the recurrent weights `w_h` `[h, 4h]`; gates input, forget, output, candidate.
#[derive(Clone, Debug)]
pub(crate) struct Lstm {
    pub input: Dense,
    /// Recurrent weights; as a gradient, empty where no step used them (a one-frame window).
    pub w_h: Vec<f32>,
    pub h: usize,
}

/// What the backward pass needs of a layer's forward pass; time-major `[time, batch, …]`.
struct LstmTape {
    /// The gates' logistic values.
    acts: Vec<f32>,
    cell: Vec<f32>,
    tanh_cell: Vec<f32>,
    hidden: Vec<f32>,
}

impl Lstm {
    fn forward(&self, x: &[f32], time: usize, batch: usize) -> LstmTape {
        let (h, g) = (self.h, 4 * self.h);
        let mut acts = self.input.forward(x, time * batch);
        let mut cell = vec![0.0f32; time * batch * h];
        let mut tanh_cell = vec![0.0f32; time * batch * h];
        let mut hidden = vec![0.0f32; time * batch * h];
        for t in 0..time {
            let z = &mut acts[t * batch * g..(t + 1) * batch * g];
            if t > 0 {
                let prev = &hidden[(t - 1) * batch * h..t * batch * h];
                matmul(batch, g, h, z, true, View::rows(prev, h), View::rows(&self.w_h, g));
            }
            let span = t * batch * h..(t + 1) * batch * h;
            let (before, now) = cell.split_at_mut(span.start);
            let c_prev = if t > 0 { Some(&before[span.start - batch * h..]) } else { None };
            cell_step(z, c_prev, &mut now[..batch * h], &mut tanh_cell[span.clone()], &mut hidden[span], h);
        }
        LstmTape { acts, cell, tanh_cell, hidden }
    }

    /// Gradients for the hidden-state gradient `dh` of every step (time-major), and the
    /// input's when asked.
    fn backward(
        &self,
        x: &[f32],
        tape: &LstmTape,
        dh: &[f32],
        time: usize,
        batch: usize,
        input_grad: bool,
    ) -> (Lstm, Option<Vec<f32>>) {
        let (h, g) = (self.h, 4 * self.h);
        let mut dz = vec![0.0f32; time * batch * g];
        let mut dh_rec = vec![0.0f32; batch * h];
        let mut dc_next = vec![0.0f32; batch * h];
        let zeros = vec![0.0f32; h];
        for t in (0..time).rev() {
            for b in 0..batch {
                let row = (t * batch + b) * h;
                let c_prev = if t > 0 { &tape.cell[row - batch * h..row] } else { &zeros[..] };
                gate_grads(
                    &tape.acts[(t * batch + b) * g..(t * batch + b + 1) * g],
                    &tape.tanh_cell[row..row + h],
                    c_prev,
                    &dh[row..row + h],
                    &dh_rec[b * h..(b + 1) * h],
                    &mut dc_next[b * h..(b + 1) * h],
                    &mut dz[(t * batch + b) * g..(t * batch + b + 1) * g],
                );
            }
            if t > 0 {
                let d = &dz[t * batch * g..(t + 1) * batch * g];
                matmul(batch, h, g, &mut dh_rec, false, View::rows(d, g), View::transposed(&self.w_h, g));
            }
        }
        // No gradient for a recurrent weight one step never uses (as autodiff has none).
        let mut dw_h = vec![0.0f32; if time > 1 { h * g } else { 0 }];
        if time > 1 {
            let steps = (time - 1) * batch;
            matmul(
                h,
                g,
                steps,
                &mut dw_h,
                false,
                View::transposed(&tape.hidden[..steps * h], h),
                View::rows(&dz[batch * g..], g),
            );
        }
        let (d_input, dx) = self.input.backward(x, &dz, time * batch, input_grad);
        (Lstm { input: d_input, w_h: dw_h, h }, dx)
    }
}

/// Two stacked layers reading one half of a window.
#[derive(Clone, Debug)]
pub(crate) struct Stack {
    pub first: Lstm,
    pub second: Lstm,
}

/// A [`super::SeqRegressor`]'s weights (or gradients) as flat arrays.
#[derive(Clone, Debug)]
pub(crate) struct SeqNet {
    pub past: Stack,
    pub future: Option<Stack>,
    pub fc1: Dense,
    pub fc2: Dense,
    pub out: Dense,
}

/// A stack's forward pass over time-major input, kept for the backward pass.
struct StackTape {
    x: Vec<f32>,
    first: LstmTape,
    second: LstmTape,
}

impl Stack {
    fn forward(&self, x: Vec<f32>, time: usize, batch: usize) -> StackTape {
        let first = self.first.forward(&x, time, batch);
        let second = self.second.forward(&first.hidden, time, batch);
        StackTape { x, first, second }
    }

    fn last(&self, tape: &StackTape, time: usize, batch: usize) -> Vec<f32> {
        let h = self.second.h;
        tape.second.hidden[(time - 1) * batch * h..time * batch * h].to_vec()
    }

    /// Gradients for the gradient of the last hidden state, `[batch, h2]`.
    fn backward(&self, tape: &StackTape, d_last: &[f32], time: usize, batch: usize) -> Stack {
        let h2 = self.second.h;
        let mut dh = vec![0.0f32; time * batch * h2];
        dh[(time - 1) * batch * h2..].copy_from_slice(d_last);
        let (second, d_first) = self.second.backward(&tape.first.hidden, &tape.second, &dh, time, batch, true);
        let d_first = d_first.expect("asked for the input gradient");
        let (first, _) = self.first.backward(&tape.x, &tape.first, &d_first, time, batch, false);
        Stack { first, second }
    }
}

/// The mean squared error of `pred` against `y` (the mean over every element) and its gradient
/// with respect to `pred`.
fn mse(pred: &[f32], y: &[f32]) -> (f64, Vec<f32>) {
    let n = pred.len() as f64;
    let scale = 2.0 / n as f32;
    let mut loss = 0.0f64;
    let d = pred
        .iter()
        .zip(y)
        .map(|(p, t)| {
            let e = p - t;
            loss += (e as f64) * (e as f64);
            scale * e
        })
        .collect();
    (loss / n, d)
}

/// Time-major copy of frames `from..from + time` of batch-major windows `[batch, window, d]`.
fn time_major(x: &[f32], batch: usize, window: usize, d: usize, from: usize, time: usize) -> Vec<f32> {
    let mut out = vec![0.0f32; time * batch * d];
    for b in 0..batch {
        for t in 0..time {
            let src = (b * window + from + t) * d;
            out[(t * batch + b) * d..(t * batch + b + 1) * d].copy_from_slice(&x[src..src + d]);
        }
    }
    out
}

impl SeqNet {
    /// The mean squared error of the predictions for windows `x` (`[batch, window, d_input]`,
    /// the layout of [`super::Samples`]) against `y` (`[batch, d_output]`), and its gradient
    /// with respect to every weight.
    pub fn loss_and_grads(&self, x: &[f32], y: &[f32], batch: usize, window: usize) -> Result<(f64, SeqNet)> {
        let d = self.past.first.input.d_in;
        let d_out = self.out.d_out;
        if batch == 0 || window == 0 || x.len() != batch * window * d || y.len() != batch * d_out {
            return Err(Error::invalid(
                "minibatch",
                format!("{} inputs and {} targets for {batch} windows of {window} × {d} → {d_out}", x.len(), y.len()),
            ));
        }
        let (t_past, t_future) = match self.future {
            None => (window, 0),
            Some(_) if window >= 2 => (window / 2, window - window / 2),
            Some(_) => return Err(Error::invalid("minibatch", "a two-directional window needs two frames or more")),
        };
        // The two directions are independent until the head: each runs on a thread of its own
        // when the pool has two (every product stays on its thread, so the result is the same).
        let (past_tape, future_tape) = rayon::join(
            || self.past.forward(time_major(x, batch, window, d, 0, t_past), t_past, batch),
            || {
                self.future
                    .as_ref()
                    .map(|f| f.forward(time_major(x, batch, window, d, t_past, t_future), t_future, batch))
            },
        );
        // The head's input: the last hidden states side by side.
        let h_past = self.past.second.h;
        let h_future = self.future.as_ref().map_or(0, |f| f.second.h);
        let head_in = h_past + h_future;
        let mut features = vec![0.0f32; batch * head_in];
        let past_last = self.past.last(&past_tape, t_past, batch);
        let future_last = match (&self.future, &future_tape) {
            (Some(f), Some(tape)) => f.last(tape, t_future, batch),
            _ => Vec::new(),
        };
        for b in 0..batch {
            let row = &mut features[b * head_in..(b + 1) * head_in];
            row[..h_past].copy_from_slice(&past_last[b * h_past..(b + 1) * h_past]);
            row[h_past..].copy_from_slice(&future_last[b * h_future..(b + 1) * h_future]);
        }
        let mut a1 = self.fc1.forward(&features, batch);
        a1.iter_mut().for_each(|v| *v = v.max(0.0));
        let mut a2 = self.fc2.forward(&a1, batch);
        a2.iter_mut().for_each(|v| *v = v.max(0.0));
        let pred = self.out.forward(&a2, batch);
        let (loss, d_pred) = mse(&pred, y);
        let (g_out, d_a2) = self.out.backward(&a2, &d_pred, batch, true);
        let mut d_a2 = d_a2.expect("asked");
        d_a2.iter_mut().zip(&a2).for_each(|(g, a)| {
            if *a <= 0.0 {
                *g = 0.0
            }
        });
        let (g_fc2, d_a1) = self.fc2.backward(&a1, &d_a2, batch, true);
        let mut d_a1 = d_a1.expect("asked");
        d_a1.iter_mut().zip(&a1).for_each(|(g, a)| {
            if *a <= 0.0 {
                *g = 0.0
            }
        });
        let (g_fc1, d_features) = self.fc1.backward(&features, &d_a1, batch, true);
        let d_features = d_features.expect("asked");
        let mut d_past = vec![0.0f32; batch * h_past];
        let mut d_future = vec![0.0f32; batch * h_future];
        for b in 0..batch {
            let row = &d_features[b * head_in..(b + 1) * head_in];
            d_past[b * h_past..(b + 1) * h_past].copy_from_slice(&row[..h_past]);
            d_future[b * h_future..(b + 1) * h_future].copy_from_slice(&row[h_past..]);
        }
        let (g_past, g_future) = rayon::join(
            || self.past.backward(&past_tape, &d_past, t_past, batch),
            || match (&self.future, &future_tape) {
                (Some(f), Some(tape)) => Some(f.backward(tape, &d_future, t_future, batch)),
                _ => None,
            },
        );
        Ok((loss, SeqNet { past: g_past, future: g_future, fc1: g_fc1, fc2: g_fc2, out: g_out }))
    }
}

/// tanh to about 1e-7 absolute error, from [`exp`] (vectorises, unlike `f32::tanh`).
#[inline(always)]
fn tanh(x: f32) -> f32 {
    let e = exp(-2.0 * x.abs());
    ((1.0 - e) / (1.0 + e)).copysign(x)
}

/// The function between an MLP's layers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Activation {
    Tanh,
    Relu,
}

/// An MLP: linear layers with an activation between them and a linear output (tanh: the policy
/// mean network of [`crate::rl::policy::ActorCritic`]; ReLU: [`super::Mlp`]).
#[derive(Clone, Debug)]
pub(crate) struct NativeMlp {
    pub layers: Vec<Dense>,
    pub activation: Activation,
}

/// What [`NativeMlp::backward`] needs of a forward pass: each layer's input (`x`, then each
/// hidden layer's activation) and the network's output.
pub(crate) struct MlpTape {
    inputs: Vec<Vec<f32>>,
    /// The outputs, `[rows, d_out]` row-major.
    pub out: Vec<f32>,
    rows: usize,
}

impl NativeMlp {
    /// One Adam step of every layer for the gradients `grads` (as [`NativeMlp::backward`] gives
    /// them): the layers' weights and biases in slots `first_slot`, `first_slot + 1`, … of
    /// `adam`, in order. Returns the next free slot.
    pub fn adam_step(
        &mut self,
        adam: &mut super::adam::Adam,
        lr: f64,
        grads: &[Dense],
        first_slot: usize,
    ) -> Result<usize> {
        if grads.len() != self.layers.len() {
            return Err(Error::invalid(
                "adam",
                format!("{} layer gradients for {} layers", grads.len(), self.layers.len()),
            ));
        }
        let mut slot = first_slot;
        for (l, g) in self.layers.iter_mut().zip(grads) {
            adam.step(slot, lr, &mut l.w, &g.w)?;
            adam.step(slot + 1, lr, &mut l.b, &g.b)?;
            slot += 2;
        }
        Ok(slot)
    }

    /// The outputs for `rows` inputs `x` (row-major), with what the backward pass needs.
    pub fn forward_tape(&self, x: &[f32], rows: usize) -> Result<MlpTape> {
        let Some(first) = self.layers.first() else {
            return Err(Error::invalid("network", "no layers"));
        };
        if rows == 0 || x.len() != rows * first.d_in {
            return Err(Error::invalid(
                "minibatch",
                format!("{} inputs for {rows} rows of {} inputs each", x.len(), first.d_in),
            ));
        }
        let n_layers = self.layers.len();
        // Each layer's input: x, then the activation of each hidden layer.
        let mut inputs: Vec<Vec<f32>> = Vec::with_capacity(n_layers);
        let mut h = x.to_vec();
        for (i, l) in self.layers.iter().enumerate() {
            let mut z = l.forward(&h, rows);
            if i + 1 < n_layers {
                match self.activation {
                    Activation::Tanh => z.iter_mut().for_each(|v| *v = tanh(*v)),
                    Activation::Relu => z.iter_mut().for_each(|v| *v = v.max(0.0)),
                }
            }
            inputs.push(std::mem::replace(&mut h, z));
        }
        Ok(MlpTape { inputs, out: h, rows })
    }

    /// Every layer's gradient, in order, for the gradient `d_out` of a scalar loss with respect
    /// to the outputs of the forward pass `tape` (`[rows, d_out]`, row-major).
    pub fn backward(&self, tape: &MlpTape, mut d: Vec<f32>) -> Result<Vec<Dense>> {
        if d.len() != tape.out.len() {
            return Err(Error::invalid(
                "output gradient",
                format!("{} values for {} outputs", d.len(), tape.out.len()),
            ));
        }
        let n_layers = self.layers.len();
        let mut grads = Vec::with_capacity(n_layers);
        for i in (0..n_layers).rev() {
            let (g, dx) = self.layers[i].backward(&tape.inputs[i], &d, tape.rows, i > 0);
            grads.push(g);
            if let Some(mut dx) = dx {
                // Through the activation that made this layer's input.
                match self.activation {
                    Activation::Tanh => dx.iter_mut().zip(&tape.inputs[i]).for_each(|(g, a)| *g *= 1.0 - a * a),
                    Activation::Relu => dx.iter_mut().zip(&tape.inputs[i]).for_each(|(g, a)| {
                        if *a <= 0.0 {
                            *g = 0.0
                        }
                    }),
                }
                d = dx;
            }
        }
        grads.reverse();
        Ok(grads)
    }

    /// The mean squared error of the outputs for `rows` inputs `x` against `y` (the mean over
    /// every element of `(f(x) − y)²`), and its gradient for every layer, in order.
    pub fn mse_and_grads(&self, x: &[f32], y: &[f32], rows: usize) -> Result<(f64, Vec<Dense>)> {
        let (Some(first), Some(last)) = (self.layers.first(), self.layers.last()) else {
            return Err(Error::invalid("network", "no layers"));
        };
        if rows == 0 || x.len() != rows * first.d_in || y.len() != rows * last.d_out {
            return Err(Error::invalid(
                "minibatch",
                format!(
                    "{} inputs and {} targets for {rows} rows of {} → {}",
                    x.len(),
                    y.len(),
                    first.d_in,
                    last.d_out
                ),
            ));
        }
        let tape = self.forward_tape(x, rows)?;
        let (loss, d) = mse(&tape.out, y);
        Ok((loss, self.backward(&tape, d)?))
    }
}

/// A parameter's values as f32.
pub(crate) fn read<const D: usize>(p: &Param<Tensor<D>>) -> Result<Vec<f32>> {
    p.val().into_data().try_to_vec::<f32>().map_err(|e| Error::invalid("parameter", format!("{e:?}")))
}

/// Registers the gradient `values` (of `shape`) of the parameter `id`.
pub(crate) fn register<const D: usize>(
    grads: &mut GradientsParams,
    id: ParamId,
    values: Vec<f32>,
    shape: [usize; D],
    device: &Device,
) {
    grads.register::<D>(id, Tensor::from_data(TensorData::new(values, shape), device));
}

/// The gradient of parameter `id` (of rank 1 or 2) in `grads`, as f32 values (for tests that
/// compare direct gradients with burn's autodiff).
#[cfg(test)]
pub(crate) fn grad_values(grads: &GradientsParams, id: ParamId, rank: usize) -> Vec<f32> {
    let t =
        if rank == 2 { grads.get::<2>(id).map(|t| t.into_data()) } else { grads.get::<1>(id).map(|t| t.into_data()) };
    t.expect("a gradient for every parameter").try_to_vec::<f32>().expect("f32")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::train::{Regressor, autodiff_grads, minibatch_grads};
    use crate::nn::{Samples, SeqRegressor, SeqRegressorConfig, device};
    use burn::optim::AdamConfig;

    fn data(window: usize, d_in: usize, d_out: usize, n: usize) -> Samples {
        let mut s = Samples::new(window, d_in, d_out);
        for i in 0..n {
            let x: Vec<f32> = (0..window * d_in).map(|j| ((i * 31 + j * 7) as f32 * 0.173).sin()).collect();
            // Learnable: the last frame's first features, scaled.
            let y: Vec<f32> = (0..d_out).map(|j| 0.8 * x[(window - 1) * d_in + j % d_in]).collect();
            s.push(&x, &y);
        }
        s
    }

    /// Every parameter of the network with its shape, by walking the same structure as the
    /// kernel's registration.
    fn params(net: &SeqRegressor) -> Vec<(ParamId, Vec<usize>, String)> {
        let mut out = Vec::new();
        let dense = |l: &burn::nn::Linear, name: &str, out: &mut Vec<(ParamId, Vec<usize>, String)>| {
            out.push((l.weight.id, l.weight.shape().dims::<2>().to_vec(), format!("{name}.weight")));
            if let Some(b) = &l.bias {
                out.push((b.id, b.shape().dims::<1>().to_vec(), format!("{name}.bias")));
            }
        };
        let stacks: Vec<(&crate::nn::LstmStack, &str)> =
            std::iter::once((&net.past, "past")).chain(net.future.as_ref().map(|f| (f, "future"))).collect();
        for (s, name) in stacks {
            for (layer, l) in [(&s.first, "first"), (&s.second, "second")] {
                dense(&layer.input, &format!("{name}.{l}.input"), &mut out);
                out.push((
                    layer.recurrent.weight.id,
                    layer.recurrent.weight.shape().dims::<2>().to_vec(),
                    format!("{name}.{l}.recurrent"),
                ));
            }
        }
        dense(&net.fc1, "fc1", &mut out);
        dense(&net.fc2, "fc2", &mut out);
        dense(&net.out, "out", &mut out);
        out
    }

    /// The vectorisable tanh is within 2e-7 of the standard library's over the range that
    /// matters, and saturates cleanly.
    #[test]
    fn tanh_matches_the_standard_library() {
        for i in -4000..=4000 {
            let x = i as f32 * 0.0025;
            assert!((tanh(x) - x.tanh()).abs() <= 2e-7, "tanh({x}): {} against {}", tanh(x), x.tanh());
        }
        assert_eq!((tanh(100.0), tanh(-100.0), tanh(0.0)), (1.0, -1.0, 0.0));
    }

    /// The ReLU MLP's direct loss and gradients equal burn's autodiff (a window of two frames
    /// side by side, as the trainer feeds it).
    #[test]
    fn mlp_gradients_match_autodiff() {
        let dev = device(6);
        let net = crate::nn::MlpConfig::new(6, vec![9, 7], 2).init_seeded(3, &dev);
        let d = data(2, 3, 2, 13);
        let idx: Vec<usize> = (0..13).rev().collect();
        let (loss_a, grads_a) = autodiff_grads(&net, &d, &idx, &dev).expect("autodiff");
        let (loss_n, grads_n) = minibatch_grads(&net, &d, &idx, &dev).expect("direct");
        assert!((loss_a - loss_n).abs() <= 1e-5 * loss_a.abs().max(1e-3), "loss {loss_a} vs {loss_n}");
        assert_eq!(grads_n.len(), 2 * net.layers().len());
        for (k, l) in net.layers().iter().enumerate() {
            let bias = l.bias.as_ref().expect("biased layers");
            for (id, rank) in [(l.weight.id, 2), (bias.id, 1)] {
                let (a, n) = (grad_values(&grads_a, id, rank), grad_values(&grads_n, id, rank));
                let scale = a.iter().fold(1e-4f32, |m, v| m.max(v.abs()));
                for (i, (x, y)) in a.iter().zip(&n).enumerate() {
                    assert!((x - y).abs() <= 1e-4 * scale, "layer {k} rank {rank} [{i}]: autodiff {x}, direct {y}");
                }
            }
        }
    }

    /// The loss and every gradient equal burn's autodiff through the same network, one- and
    /// two-directional, for windows of one frame and of several.
    #[test]
    fn gradients_match_autodiff() {
        for (bidirectional, window) in [(false, 6), (true, 8), (false, 1), (true, 3)] {
            let dev = device(5);
            let cfg = SeqRegressorConfig::new(3, 2)
                .with_hidden1(5)
                .with_hidden2(4)
                .with_fc1(7)
                .with_fc2(6)
                .with_bidirectional(bidirectional);
            let net = cfg.init_seeded(11, &dev);
            let d = data(window, 3, 2, 9);
            let idx: Vec<usize> = (0..9).rev().collect();
            let (loss_a, grads_a) = autodiff_grads(&net, &d, &idx, &dev).expect("autodiff");
            let (loss_n, grads_n) = minibatch_grads(&net, &d, &idx, &dev).expect("direct");
            assert!((loss_a - loss_n).abs() <= 1e-5 * loss_a.abs().max(1e-3), "loss {loss_a} vs {loss_n}");
            let ps = params(&net);
            // A recurrent weight a one-frame half never uses has no gradient, in either.
            let unused = match (bidirectional, window) {
                (false, 1) => 2,
                (true, 3) => 2,
                _ => 0,
            };
            assert_eq!(grads_n.len(), ps.len() - unused);
            assert_eq!(grads_a.len(), ps.len() - unused);
            for (id, shape, name) in ps {
                let present = |g: &GradientsParams| {
                    if shape.len() == 2 { g.get::<2>(id).is_some() } else { g.get::<1>(id).is_some() }
                };
                assert_eq!(present(&grads_a), present(&grads_n), "{name}: a gradient in one only");
                if !present(&grads_a) {
                    continue;
                }
                let (a, n) = (grad_values(&grads_a, id, shape.len()), grad_values(&grads_n, id, shape.len()));
                let scale = a.iter().fold(1e-4f32, |m, v| m.max(v.abs()));
                for (i, (x, y)) in a.iter().zip(&n).enumerate() {
                    assert!(
                        (x - y).abs() <= 2e-4 * scale,
                        "{name}[{i}] (bidirectional {bidirectional}, window {window}): autodiff {x}, direct {y}"
                    );
                }
            }
        }
    }

    /// Adam on the kernel's gradients takes the same path as on autodiff's (30 steps: the same
    /// loss), lowers the loss, and leaves a network that autodiff still trains.
    #[test]
    fn adam_takes_the_gradients() {
        let dev = device(2);
        let mut net = SeqRegressorConfig::new(3, 2).with_hidden1(8).with_hidden2(8).init_seeded(4, &dev);
        let d = data(5, 3, 2, 32);
        let idx: Vec<usize> = (0..32).collect();
        let mut optim = AdamConfig::new().init();
        let (first, _) = minibatch_grads(&net, &d, &idx, &dev).expect("direct");
        for _ in 0..30 {
            let (_, grads) = minibatch_grads(&net, &d, &idx, &dev).expect("direct");
            net = optim.step(1e-2, net, grads);
        }
        let (after, _) = minibatch_grads(&net, &d, &idx, &dev).expect("direct");
        let mut net2 = SeqRegressorConfig::new(3, 2).with_hidden1(8).with_hidden2(8).init_seeded(4, &dev);
        let mut optim2 = AdamConfig::new().init();
        for _ in 0..30 {
            let (_, grads) = autodiff_grads(&net2, &d, &idx, &dev).expect("autodiff");
            net2 = optim2.step(1e-2, net2, grads);
        }
        let (after2, _) = minibatch_grads(&net2, &d, &idx, &dev).expect("direct");
        assert!(after < first, "loss {first} -> {after}");
        assert!((after - after2).abs() < 1e-6 * first, "30 steps: direct {after}, autodiff {after2}");
        let (_, grads) = autodiff_grads(&net, &d, &idx, &dev).expect("autodiff after direct steps");
        assert_eq!(grads.len(), params(&net).len());
        let _ = net.regress(d.x_tensor(&idx, &dev));
    }

    #[test]
    fn exp_is_accurate() {
        let mut worst = 0.0f64;
        let mut x = -87.0f32;
        while x < 88.0 {
            let rel = ((exp(x) as f64) - (x as f64).exp()).abs() / (x as f64).exp();
            worst = worst.max(rel);
            x += 0.0137;
        }
        assert!(worst < 4e-7, "worst relative error {worst}");
        assert_eq!(exp(0.0), 1.0);
        assert!(exp(-1000.0) > 0.0 && exp(1000.0).is_finite());
    }

    #[test]
    fn a_long_inner_dimension_is_summed_in_blocks_of_at_most_512_whatever_the_cache() {
        // On a CPU with a 48 KB 12-way L1 cache `gemm` alone would sum these 1,000 in one block.
        let (m, n, k) = (40, 24, 1000);
        let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.91).cos() * 1e-3).collect();
        let mut got = vec![0.0f32; m * n];
        matmul(m, n, k, &mut got, false, View::rows(&a, k), View::rows(&b, n));
        // Two blocks of 500, each one call, the second added to the first.
        let mut want = vec![0.0f32; m * n];
        matmul(m, n, 500, &mut want, false, View { data: &a, rs: k, cs: 1 }, View::rows(&b, n));
        matmul(m, n, 500, &mut want, true, View { data: &a[500..], rs: k, cs: 1 }, View::rows(&b[500 * n..], n));
        assert_eq!(got, want);
        // The transposed layout the weight gradients use (the inner dimension the minibatch).
        let at: Vec<f32> = (0..k * m).map(|i| a[(i % m) * k + i / m]).collect(); // [k, m]
        let mut got_t = vec![0.0f32; m * n];
        matmul(m, n, k, &mut got_t, false, View::transposed(&at, m), View::rows(&b, n));
        assert_eq!(got_t, want);
    }

    #[test]
    fn matmul_matches_loops_for_every_layout() {
        let (m, n, k) = (5, 7, 3);
        let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.91).cos()).collect();
        let at: Vec<f32> = (0..k * m).map(|i| a[(i % m) * k + i / m]).collect(); // [k, m]
        let bt: Vec<f32> = (0..n * k).map(|i| b[(i % k) * n + i / k]).collect(); // [n, k]
        let expect: Vec<f32> =
            (0..m * n).map(|i| (0..k).map(|j| a[(i / n) * k + j] * b[j * n + i % n]).sum()).collect();
        for (va, vb) in [
            (View::rows(&a, k), View::rows(&b, n)),
            (View::transposed(&at, m), View::rows(&b, n)),
            (View::rows(&a, k), View::transposed(&bt, k)),
            (View::transposed(&at, m), View::transposed(&bt, k)),
        ] {
            let mut got = vec![1.0f32; m * n];
            matmul(m, n, k, &mut got, false, va, vb);
            for (g, e) in got.iter().zip(&expect) {
                assert!((g - e).abs() < 1e-5);
            }
            matmul(m, n, k, &mut got, true, va, vb);
            for (g, e) in got.iter().zip(&expect) {
                assert!((g - 2.0 * e).abs() < 1e-5);
            }
        }
        // f64 (TRPO's flat actor): the same product to f64 rounding.
        let (a64, bt64): (Vec<f64>, Vec<f64>) =
            (a.iter().map(|v| *v as f64).collect(), bt.iter().map(|v| *v as f64).collect());
        let mut got = vec![0.0f64; m * n];
        matmul(m, n, k, &mut got, false, View::rows(&a64, k), View::transposed(&bt64, k));
        for (i, g) in got.iter().enumerate() {
            let e: f64 = (0..k).map(|j| a64[(i / n) * k + j] * b[j * n + i % n] as f64).sum();
            assert!((g - e).abs() < 1e-12, "{g} against {e}");
        }
    }
}
