//! Adam on plain `f32` slices, for networks whose gradients are computed directly
//! ([`super::native`]): the arithmetic of burn 0.22's `AdamConfig` (no weight decay, no
//! AMSGrad) with its gradient-norm clipping, operation for operation and rounding for rounding,
//! without a tensor per operation. A network trained with it ends with the weights burn's
//! optimiser gives it, bit for bit (checked in the tests below).
//!
//! Like burn, it clips each parameter tensor's gradient by its own norm (not the norm over the
//! whole network, as PyTorch's `clip_grad_norm_` does): `g · min(1, c / (‖g‖ + f32::MIN_POSITIVE))`,
//! the sum of squares added up in order, as burn's CPU backend does here.
//!
//! The state (each parameter's step count and moments) is saved to and loaded from one binary
//! file ([`Adam::save`], [`Adam::load`]).

use std::path::Path;

use crate::{Error, Result};

/// One parameter's state.
#[derive(Clone, Debug, PartialEq)]
struct Moments {
    time: u64,
    m1: Vec<f32>,
    m2: Vec<f32>,
}

/// Adam's settings and the state of every parameter slot it has stepped.
#[derive(Clone, Debug, PartialEq)]
pub struct Adam {
    beta_1: f32,
    beta_2: f32,
    epsilon: f32,
    clip_norm: Option<f32>,
    slots: Vec<Option<Moments>>,
}

/// Reads a saved state front to back (`None`: past its end).
struct Cursor<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let s = self.bytes.get(self.at..self.at.checked_add(n)?)?;
        self.at += n;
        Some(s)
    }

    fn u64(&mut self) -> Option<u64> {
        self.take(8).map(|s| u64::from_le_bytes(s.try_into().expect("8 bytes")))
    }

    fn f32s(&mut self, n: usize) -> Option<Vec<f32>> {
        let raw = self.take(n.checked_mul(4)?)?;
        Some(raw.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
    }
}

/// The first bytes of a saved state.
const MAGIC: &[u8; 10] = b"virl-adam1";

impl Adam {
    /// Adam with β₁ 0.9, β₂ 0.999 and `epsilon` (burn's defaults but ε, whose default is 1e-5),
    /// clipping each parameter's gradient to the norm `clip_norm` when given.
    pub fn new(epsilon: f32, clip_norm: Option<f32>) -> Adam {
        Adam { beta_1: 0.9, beta_2: 0.999, epsilon, clip_norm, slots: Vec::new() }
    }

    /// One step of parameter `slot` (any number naming one parameter tensor, the same every
    /// step) with learning rate `lr`: `param` moves against `grad` (of the same length).
    pub fn step(&mut self, slot: usize, lr: f64, param: &mut [f32], grad: &[f32]) -> Result<()> {
        if param.len() != grad.len() {
            return Err(Error::invalid(
                "adam",
                format!("slot {slot}: {} gradient values for {} parameters", grad.len(), param.len()),
            ));
        }
        let mut g = grad.to_vec();
        if let Some(threshold) = self.clip_norm {
            let squares: Vec<f32> = g.iter().map(|v| v * v).collect();
            let norm = squares.iter().copied().sum::<f32>().sqrt();
            let coef = (1.0f32 / (norm + f32::MIN_POSITIVE)) * threshold;
            let coef = if coef.is_nan() || coef < 1.0 { coef } else { 1.0 };
            g.iter_mut().for_each(|v| *v *= coef);
        }
        if self.slots.len() <= slot {
            self.slots.resize(slot + 1, None);
        }
        let (b1, b2) = (self.beta_1, self.beta_2);
        let (f1, f2) = (1.0 - b1, 1.0 - b2);
        let state = match self.slots[slot].take() {
            Some(mut s) if s.m1.len() == g.len() => {
                for ((m1, m2), g) in s.m1.iter_mut().zip(&mut s.m2).zip(&g) {
                    *m1 = *m1 * b1 + *g * f1;
                    *m2 = *m2 * b2 + (*g * *g) * f2;
                }
                s.time += 1;
                s
            }
            Some(s) => {
                return Err(Error::invalid(
                    "adam",
                    format!("slot {slot}: a state of {} values for {} parameters", s.m1.len(), g.len()),
                ));
            }
            None => Moments {
                time: 1,
                m1: g.iter().map(|g| *g * f1).collect(),
                m2: g.iter().map(|g| (*g * *g) * f2).collect(),
            },
        };
        let time = state.time.min(i32::MAX as u64) as i32;
        let bias_correction2_sqrt = (1.0 - b2.powi(time)).sqrt();
        let combined = bias_correction2_sqrt / (1.0 - b1.powi(time));
        let eps = self.epsilon * bias_correction2_sqrt;
        let lr = lr as f32;
        for ((p, m1), m2) in param.iter_mut().zip(&state.m1).zip(&state.m2) {
            let update = (*m1 * combined) / (m2.sqrt() + eps);
            *p -= update * lr;
        }
        self.slots[slot] = Some(state);
        Ok(())
    }

    /// The state as bytes: the magic, the settings, then per slot its step count, its length and
    /// both moments (little-endian).
    fn to_bytes(&self) -> Vec<u8> {
        let mut b = MAGIC.to_vec();
        for v in [self.beta_1, self.beta_2, self.epsilon, self.clip_norm.unwrap_or(f32::NAN)] {
            b.extend(v.to_le_bytes());
        }
        b.extend((self.slots.len() as u64).to_le_bytes());
        for s in &self.slots {
            match s {
                None => b.extend(u64::MAX.to_le_bytes()),
                Some(s) => {
                    b.extend(s.time.to_le_bytes());
                    b.extend((s.m1.len() as u64).to_le_bytes());
                    for v in s.m1.iter().chain(&s.m2) {
                        b.extend(v.to_le_bytes());
                    }
                }
            }
        }
        b
    }

    /// Writes the state to `path` (a temporary file renamed into place).
    pub fn save(&self, path: &Path) -> Result<()> {
        virl_env::fsio::write_atomic(path, &self.to_bytes(), virl_env::fsio::Existing::Replace)
            .map_err(|e| Error::file(path, e.message))
    }

    /// The state saved in `path`, which must have been saved with these settings; a missing,
    /// truncated or foreign file is an error naming it.
    pub fn load(&self, path: &Path) -> Result<Adam> {
        let bytes = virl_env::fsio::read_regular(path, 1 << 32).map_err(|e| Error::file(path, e.message))?;
        let bad = |what: &str| Error::file(path, format!("not an Adam state of this run: {what}"));
        let mut c = Cursor { bytes: &bytes, at: 0 };
        if c.take(MAGIC.len()).ok_or_else(|| bad("truncated"))? != MAGIC {
            return Err(bad("it does not start with the format's name"));
        }
        let settings = c.f32s(4).ok_or_else(|| bad("truncated"))?;
        let clip = (!settings[3].is_nan()).then_some(settings[3]);
        if (settings[0], settings[1], settings[2]) != (self.beta_1, self.beta_2, self.epsilon) || clip != self.clip_norm
        {
            return Err(bad("saved with other settings"));
        }
        let n = c.u64().ok_or_else(|| bad("truncated"))?;
        if n > (bytes.len() as u64) / 8 {
            return Err(bad("its slot count is larger than the file"));
        }
        let mut slots = Vec::with_capacity(n as usize);
        for _ in 0..n {
            let time = c.u64().ok_or_else(|| bad("truncated"))?;
            if time == u64::MAX {
                slots.push(None);
                continue;
            }
            let len = c.u64().ok_or_else(|| bad("truncated"))?;
            if time == 0 || len > (bytes.len() as u64) / 8 {
                return Err(bad("a slot's header is not valid"));
            }
            let m1 = c.f32s(len as usize).ok_or_else(|| bad("truncated"))?;
            let m2 = c.f32s(len as usize).ok_or_else(|| bad("truncated"))?;
            slots.push(Some(Moments { time, m1, m2 }));
        }
        if c.at != bytes.len() {
            return Err(bad("bytes after the last slot"));
        }
        Ok(Adam { slots, ..self.clone() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::module::{Module, Param};
    use burn::nn::{Linear, LinearConfig};
    use burn::optim::{AdamConfig, GradientsParams};
    use burn::prelude::*;
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};

    #[derive(Module, Debug)]
    struct Net {
        a: Linear,
        b: Linear,
        s: Param<Tensor<1>>,
    }

    fn values(rng: &mut StdRng, n: usize, scale: f32) -> Vec<f32> {
        (0..n).map(|_| (rng.random::<f32>() - 0.5) * scale).collect()
    }

    /// Steps of burn's Adam and of this one on the same gradients end with the same weights,
    /// with and without clipping (gradients both far above and below the clipping norm, tensors
    /// of 1 to 4,160 values: every branch of the sum's order).
    #[test]
    fn it_steps_as_burns_adam_does() {
        let device = crate::nn::device(1);
        let grad_device = device.clone().without_autodiff();
        for clip in [None, Some(0.5f32)] {
            let mut net = Net {
                a: LinearConfig::new(65, 64).init(&device),
                b: LinearConfig::new(64, 3).init(&device),
                s: Param::from_tensor(Tensor::zeros([3], &device)),
            };
            let read = |net: &Net| -> Vec<Vec<f32>> {
                let l = |p: &Param<Tensor<2>>| crate::nn::native::read(p).unwrap();
                let v = |p: &Param<Tensor<1>>| crate::nn::native::read(p).unwrap();
                vec![
                    l(&net.a.weight),
                    v(net.a.bias.as_ref().unwrap()),
                    l(&net.b.weight),
                    v(net.b.bias.as_ref().unwrap()),
                    v(&net.s),
                ]
            };
            let mut ours = read(&net);
            let mut burn_adam = AdamConfig::new()
                .with_epsilon(1e-5)
                .with_grad_clipping(clip.map(burn::grad_clipping::GradientClippingConfig::Norm))
                .init();
            let mut adam = Adam::new(1e-5, clip);
            let mut rng = StdRng::seed_from_u64(7);
            for step in 0..6 {
                let scale = if step % 2 == 0 { 3.0 } else { 0.001 };
                let g: Vec<Vec<f32>> = ours.iter().map(|p| values(&mut rng, p.len(), scale)).collect();
                let mut grads = GradientsParams::new();
                let shapes = [vec![65, 64], vec![64], vec![64, 3], vec![3], vec![3]];
                let ids = [
                    net.a.weight.id,
                    net.a.bias.as_ref().unwrap().id,
                    net.b.weight.id,
                    net.b.bias.as_ref().unwrap().id,
                    net.s.id,
                ];
                for ((id, shape), g) in ids.iter().zip(&shapes).zip(&g) {
                    if shape.len() == 2 {
                        crate::nn::native::register(&mut grads, *id, g.clone(), [shape[0], shape[1]], &grad_device);
                    } else {
                        crate::nn::native::register(&mut grads, *id, g.clone(), [shape[0]], &grad_device);
                    }
                }
                net = burn_adam.step(1e-3, net, grads);
                for (k, (p, g)) in ours.iter_mut().zip(&g).enumerate() {
                    adam.step(k, 1e-3, p, g).unwrap();
                }
                let theirs = read(&net);
                for (k, (a, b)) in ours.iter().zip(&theirs).enumerate() {
                    let same = a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
                    assert!(same, "clip {clip:?}, step {step}, parameter {k}: {:?} against {:?}", &a[..3], &b[..3]);
                }
            }
        }
    }

    #[test]
    fn a_saved_state_loads_back_and_a_bad_file_is_named() {
        let mut adam = Adam::new(1e-5, Some(0.5));
        let mut p = vec![0.5f32; 70];
        adam.step(0, 1e-3, &mut p, &vec![0.25; 70]).unwrap();
        adam.step(2, 1e-3, &mut p[..3], &[1.0, 2.0, 3.0]).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("adam.bin");
        adam.save(&path).unwrap();
        let back = Adam::new(1e-5, Some(0.5)).load(&path).unwrap();
        assert_eq!(back, adam);
        // Another setting, a cut file, a foreign file.
        let e = Adam::new(1e-5, None).load(&path).unwrap_err().to_string();
        assert!(e.contains("adam.bin") && e.contains("other settings"), "{e}");
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 3]).unwrap();
        let e = Adam::new(1e-5, Some(0.5)).load(&path).unwrap_err().to_string();
        assert!(e.contains("adam.bin") && e.contains("truncated"), "{e}");
        std::fs::write(&path, b"{\"json\": true}").unwrap();
        let e = Adam::new(1e-5, Some(0.5)).load(&path).unwrap_err().to_string();
        assert!(e.contains("adam.bin") && e.contains("format's name"), "{e}");
        // A wrong length is an error, not a panic.
        assert!(adam.step(0, 1e-3, &mut [0.0; 3], &[0.0; 3]).is_err());
        assert!(adam.step(1, 1e-3, &mut [0.0; 3], &[0.0; 2]).is_err());
    }
}
