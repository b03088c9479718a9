//! An LSTM layer with fused gates: one input projection for every time step at once and one
//! recurrent product per step, for the four gates together.
//!
//! burn's own `Lstm` computes each gate with its own pair of products and writes every step
//! into a preallocated output; on the CPU backend, at the in-fill networks' sizes (10 steps,
//! 64 units, minibatches of 64 to 256), the number of small operations dominates the cost.
//! This layer computes the standard LSTM (input, forget and output gates with the logistic
//! function, a tanh output, zero initial state) with a third of the operations. One difference
//! of parametrisation: the cell candidate is tanh(z/2) = 2σ(z) − 1 of its pre-activation z,
//! so that one logistic pass serves all four gates; it is the standard LSTM with the
//! candidate's weights and bias halved.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::sigmoid;

/// A single-direction LSTM layer, batch first.
#[derive(Module, Debug)]
pub struct FusedLstm {
    /// Input to gates, `[d_input, 4 × d_hidden]` with bias; gate order: input, forget, output,
    /// cell candidate.
    pub(crate) input: Linear,
    /// Hidden state to gates, `[d_hidden, 4 × d_hidden]`, no bias.
    pub(crate) recurrent: Linear,
}

impl FusedLstm {
    /// A layer with weights drawn uniformly in ±1/√fan-in (burn's linear default).
    pub fn new(d_input: usize, d_hidden: usize, device: &Device) -> FusedLstm {
        FusedLstm {
            input: LinearConfig::new(d_input, 4 * d_hidden).init(device),
            recurrent: LinearConfig::new(d_hidden, 4 * d_hidden).with_bias(false).init(device),
        }
    }

    /// Hidden units.
    pub fn d_hidden(&self) -> usize {
        self.recurrent.weight.shape().dims::<2>()[0]
    }

    /// Runs the sequence from a zero state. Returns every step's hidden state when `sequence`
    /// is true, and the last hidden state.
    ///
    /// # Shapes
    /// `[batch, time, d_input]` → (`[batch, time, d_hidden]`, `[batch, d_hidden]`).
    pub fn forward(&self, x: Tensor<3>, sequence: bool) -> (Option<Tensor<3>>, Tensor<2>) {
        let [batch, time, _] = x.dims();
        let h_dim = self.d_hidden();
        // Time-major, so that each step's slice is contiguous.
        let projected = self.input.forward(x.swap_dims(0, 1));
        let mut hidden: Option<Tensor<2>> = None;
        let mut cell: Option<Tensor<2>> = None;
        let mut all = Vec::with_capacity(if sequence { time } else { 0 });
        for t in 0..time {
            let mut gates = projected.clone().narrow(0, t, 1).reshape([batch, 4 * h_dim]);
            if let Some(h) = &hidden {
                gates = gates + self.recurrent.forward(h.clone());
            }
            // One logistic pass over all four gates; the candidate is 2σ(z) − 1 = tanh(z/2).
            let logistic = sigmoid(gates);
            let candidate = logistic.clone().narrow(1, 3 * h_dim, h_dim).mul_scalar(2.0).add_scalar(-1.0);
            let input_gate = logistic.clone().narrow(1, 0, h_dim);
            let output_gate = logistic.clone().narrow(1, 2 * h_dim, h_dim);
            let new_cell = match cell {
                Some(c) => logistic.narrow(1, h_dim, h_dim) * c + input_gate * candidate,
                None => input_gate * candidate,
            };
            // tanh(c) = 2σ(2c) − 1: the logistic function is the backend's cheaper one.
            let h = output_gate * sigmoid(new_cell.clone().mul_scalar(2.0)).mul_scalar(2.0).add_scalar(-1.0);
            if sequence {
                all.push(h.clone());
            }
            cell = Some(new_cell);
            hidden = Some(h);
        }
        let last = hidden.unwrap_or_else(|| Tensor::zeros([batch, h_dim], &projected.device()));
        (sequence.then(|| Tensor::stack(all, 1)), last)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The layer against the LSTM equations written out with plain f64 arithmetic.
    #[test]
    fn matches_the_lstm_equations() {
        let device = crate::nn::device(3);
        let layer = {
            let _g = crate::nn::INIT.lock().unwrap_or_else(|p| p.into_inner());
            device.seed(3);
            let layer = FusedLstm::new(2, 3, &device);
            crate::nn::materialize(&layer);
            layer
        };
        let x: Vec<f32> = vec![0.5, -1.0, 0.25, 0.75, -0.5, 0.1];
        let (seq, last) = layer.forward(Tensor::from_data(TensorData::new(x.clone(), [1, 3, 2]), &device), true);
        let w_in: Vec<f32> = layer.input.weight.val().into_data().try_to_vec::<f32>().expect("f32");
        let b_in: Vec<f32> =
            layer.input.bias.as_ref().expect("bias").val().into_data().try_to_vec::<f32>().expect("f32");
        let w_h: Vec<f32> = layer.recurrent.weight.val().into_data().try_to_vec::<f32>().expect("f32");
        let (d, h) = (2, 3);
        let sig = |v: f64| 1.0 / (1.0 + (-v).exp());
        let (mut hs, mut cs) = (vec![0.0f64; h], vec![0.0f64; h]);
        let mut expected = Vec::new();
        for t in 0..3 {
            let g: Vec<f64> = (0..4 * h)
                .map(|j| {
                    let mut v = b_in[j] as f64;
                    for i in 0..d {
                        v += x[t * d + i] as f64 * w_in[i * 4 * h + j] as f64;
                    }
                    for i in 0..h {
                        v += hs[i] * w_h[i * 4 * h + j] as f64;
                    }
                    v
                })
                .collect();
            for u in 0..h {
                let (ig, fg, og, cand) = (sig(g[u]), sig(g[h + u]), sig(g[2 * h + u]), (g[3 * h + u] / 2.0).tanh());
                cs[u] = fg * cs[u] + ig * cand;
                hs[u] = og * cs[u].tanh();
            }
            expected.extend(hs.iter().copied());
        }
        let got: Vec<f32> = seq.expect("sequence").into_data().try_to_vec::<f32>().expect("f32");
        let got_last: Vec<f32> = last.into_data().try_to_vec::<f32>().expect("f32");
        for (g, e) in got.iter().zip(&expected) {
            assert!((*g as f64 - e).abs() < 1e-5, "{got:?} vs {expected:?}");
        }
        assert_eq!(&got[6..9], &got_last[..]);
    }
}
