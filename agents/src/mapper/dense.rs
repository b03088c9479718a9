//! A trained ReLU MLP evaluated in plain f64 Rust, with the input and output normalisation folded
//! into its first and last layers: the IK runs thousands of single-sample passes, where burn's
//! per-operation overhead would dominate the arithmetic.

use burn::nn::Linear;
use burn::prelude::*;

use crate::nn::Normalizer;
use crate::{Error, Result};

/// One layer: `y = W x + b`, `W` row-major `[d_out × d_in]`.
#[derive(Clone, Debug)]
struct Layer {
    d_in: usize,
    d_out: usize,
    w: Vec<f64>,
    b: Vec<f64>,
}

/// A ReLU MLP on raw (unnormalised) inputs and outputs.
#[derive(Clone, Debug)]
pub struct DenseNet {
    layers: Vec<Layer>,
}

/// Scratch space of a pass (the activations, kept for the backward pass).
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    acts: Vec<Vec<f64>>,
}

fn values(t: TensorData) -> Result<Vec<f64>> {
    let v = t.try_to_vec::<f32>().map_err(|e| Error::invalid("tensor", format!("{e:?}")))?;
    Ok(v.into_iter().map(f64::from).collect())
}

impl DenseNet {
    /// The network of burn layers (ReLU between them), with `input` and `output` normalisation
    /// folded in.
    pub fn from_linears(linears: &[Linear], input: &Normalizer, output: &Normalizer) -> Result<DenseNet> {
        let mut layers = Vec::with_capacity(linears.len());
        for l in linears {
            let [d_in, d_out] = l.weight.shape().dims::<2>();
            // burn stores [d_in, d_out]; transpose to [d_out, d_in].
            let wt = values(l.weight.val().into_data())?;
            let mut w = vec![0.0; d_in * d_out];
            for i in 0..d_in {
                for o in 0..d_out {
                    w[o * d_in + i] = wt[i * d_out + o];
                }
            }
            let b = match &l.bias {
                Some(b) => values(b.val().into_data())?,
                None => vec![0.0; d_out],
            };
            layers.push(Layer { d_in, d_out, w, b });
        }
        let (first, last) = match (layers.first(), layers.last()) {
            (Some(f), Some(l)) => (f.d_in, l.d_out),
            _ => return Err(Error::invalid("network", "has no layers")),
        };
        if input.mean.len() != first || output.mean.len() != last {
            return Err(Error::invalid(
                "normalisation",
                format!(
                    "{} inputs and {} outputs, but the network has {first} and {last}",
                    input.mean.len(),
                    output.mean.len()
                ),
            ));
        }
        // x_n = (x − m) / s: W x_n + b = (W / s) x + (b − W m / s).
        let l0 = &mut layers[0];
        for o in 0..l0.d_out {
            for i in 0..l0.d_in {
                let w = l0.w[o * l0.d_in + i] / input.std[i];
                l0.w[o * l0.d_in + i] = w;
                l0.b[o] -= w * input.mean[i];
            }
        }
        // y = y_n s + m.
        let ln = layers.last_mut().expect("checked above");
        for o in 0..ln.d_out {
            for i in 0..ln.d_in {
                ln.w[o * ln.d_in + i] *= output.std[o];
            }
            ln.b[o] = ln.b[o] * output.std[o] + output.mean[o];
        }
        Ok(DenseNet { layers })
    }

    /// Inputs.
    pub fn d_input(&self) -> usize {
        self.layers[0].d_in
    }

    /// Forward pass; the activations stay in `scratch` for [`DenseNet::backward`].
    pub fn forward(&self, x: &[f64], scratch: &mut Scratch) -> Vec<f64> {
        let n = self.layers.len();
        scratch.acts.resize(n + 1, Vec::new());
        scratch.acts[0].clear();
        scratch.acts[0].extend_from_slice(x);
        for (k, l) in self.layers.iter().enumerate() {
            let (done, rest) = scratch.acts.split_at_mut(k + 1);
            let h = &done[k];
            let out = &mut rest[0];
            out.clear();
            out.extend(l.b.iter().copied());
            for (o, y) in out.iter_mut().enumerate() {
                let row = &l.w[o * l.d_in..(o + 1) * l.d_in];
                *y += row.iter().zip(h).map(|(w, v)| w * v).sum::<f64>();
            }
            if k + 1 < n {
                out.iter_mut().for_each(|v| *v = v.max(0.0));
            }
        }
        scratch.acts[n].clone()
    }

    /// `vᵀ ∂y/∂x` at the last forward pass (one backward pass).
    pub fn backward(&self, v: &[f64], scratch: &Scratch) -> Vec<f64> {
        let mut g = v.to_vec();
        for k in (0..self.layers.len()).rev() {
            let l = &self.layers[k];
            let mut prev = vec![0.0; l.d_in];
            for (o, go) in g.iter().enumerate() {
                if *go == 0.0 {
                    continue;
                }
                let row = &l.w[o * l.d_in..(o + 1) * l.d_in];
                prev.iter_mut().zip(row).for_each(|(p, w)| *p += go * w);
            }
            if k > 0 {
                // Through the ReLU of the layer below.
                prev.iter_mut().zip(&scratch.acts[k]).for_each(|(p, a)| {
                    if *a <= 0.0 {
                        *p = 0.0
                    }
                });
            }
            g = prev;
        }
        g
    }

    /// The Jacobian `∂y/∂x` at the last forward pass, row-major `[d_out × d_in]`.
    pub fn jacobian(&self, scratch: &Scratch) -> Vec<f64> {
        let d_out = self.layers.last().map_or(0, |l| l.d_out);
        let mut j = Vec::with_capacity(d_out * self.d_input());
        for o in 0..d_out {
            let mut e = vec![0.0; d_out];
            e[o] = 1.0;
            j.extend(self.backward(&e, scratch));
        }
        j
    }
}
