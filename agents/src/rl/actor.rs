//! The Gaussian policy as a flat parameter vector with hand-written derivatives, in f64: what
//! TRPO needs (the surrogate's gradient, Fisher-vector products, the KL divergence between two
//! parameter vectors, and line-search evaluations) without second-order autodiff.
//!
//! The mean network is an MLP with tanh hidden layers and a linear output; the log standard
//! deviation is state-independent. Parameters are laid out layer by layer, each as its weight
//! `[d_in, d_out]` row-major (burn's layout) then its bias, then log σ. The Fisher matrix is in
//! its Gauss–Newton form F = E_s[Jᵀ M J] with J the Jacobian of (μ, log σ) and M the Fisher of a
//! Gaussian in those coordinates (1/σ² for the mean, 2 for each log σ); J v is computed in
//! forward mode, Jᵀ u in reverse mode. Over a batch of states every layer is one matrix product
//! (f64 `gemm`, on the calling thread); a single state's mean (rollouts) is a plain loop.

use crate::nn::native::{View, matmul};

/// A Gaussian MLP policy as numbers.
#[derive(Clone, Debug, PartialEq)]
pub struct FlatActor {
    /// Layer widths, input first, action size last.
    pub widths: Vec<usize>,
    /// Parameters (see the module's layout).
    pub theta: Vec<f64>,
}

/// Offsets of a layer's weight and bias in θ.
fn layout(widths: &[usize]) -> Vec<(usize, usize)> {
    let mut at = 0;
    widths
        .windows(2)
        .map(|w| {
            let weight = at;
            at += w[0] * w[1];
            let bias = at;
            at += w[1];
            (weight, bias)
        })
        .collect()
}

/// The activations of a forward pass over a batch of states, row-major.
pub struct Pass {
    /// Inputs of each layer, `[n, width]`: the states, then each hidden activation after tanh.
    inputs: Vec<Vec<f64>>,
    /// The means, `[n, d_action]`.
    mean: Vec<f64>,
    /// States.
    n: usize,
}

impl FlatActor {
    /// Number of parameters for `widths`.
    pub fn size(widths: &[usize]) -> usize {
        widths.windows(2).map(|w| w[0] * w[1] + w[1]).sum::<usize>() + widths[widths.len() - 1]
    }

    /// Action size.
    pub fn d_action(&self) -> usize {
        self.widths[self.widths.len() - 1]
    }

    fn log_std_at(&self) -> usize {
        self.theta.len() - self.d_action()
    }

    /// Log σ.
    pub fn log_std(&self) -> &[f64] {
        &self.theta[self.log_std_at()..]
    }

    /// The mean at one state (a plain loop).
    fn forward_one(&self, s: &[f64]) -> Vec<f64> {
        let lay = layout(&self.widths);
        let last = lay.len() - 1;
        let mut h = s.to_vec();
        for (l, (w, b)) in lay.iter().enumerate() {
            let (din, dout) = (self.widths[l], self.widths[l + 1]);
            let mut z = self.theta[*b..*b + dout].to_vec();
            for (i, hi) in h.iter().enumerate().take(din) {
                let row = &self.theta[w + i * dout..w + (i + 1) * dout];
                for (zj, wij) in z.iter_mut().zip(row) {
                    *zj += hi * wij;
                }
            }
            if l < last {
                z.iter_mut().for_each(|v| *v = v.tanh());
            }
            h = z;
        }
        h
    }

    /// The forward pass over a batch of states (a state shorter than the input width reads as
    /// zero-padded, longer as cut, as [`FlatActor::mean`] reads it).
    fn batch(&self, states: &[Vec<f64>]) -> Pass {
        let lay = layout(&self.widths);
        let last = lay.len() - 1;
        let n = states.len();
        let d0 = self.widths[0];
        let mut h: Vec<f64> =
            states.iter().flat_map(|s| s.iter().copied().chain(std::iter::repeat(0.0)).take(d0)).collect();
        let mut inputs = Vec::with_capacity(lay.len());
        for (l, (w, b)) in lay.iter().enumerate() {
            let (din, dout) = (self.widths[l], self.widths[l + 1]);
            let mut z = Vec::with_capacity(n * dout);
            for _ in 0..n {
                z.extend_from_slice(&self.theta[*b..*b + dout]);
            }
            matmul(n, dout, din, &mut z, true, View::rows(&h, din), View::rows(&self.theta[*w..*w + din * dout], dout));
            if l < last {
                z.iter_mut().for_each(|v| *v = v.tanh());
            }
            inputs.push(std::mem::replace(&mut h, z));
        }
        Pass { inputs, mean: h, n }
    }

    /// The mean actions at many states by one batched pass (the same numbers as
    /// [`FlatActor::mean`] up to rounding in the last bits).
    pub fn means(&self, states: &[Vec<f64>]) -> Vec<Vec<f64>> {
        let d = self.d_action();
        self.batch(states).mean.chunks(d.max(1)).map(<[f64]>::to_vec).collect()
    }

    /// The mean action at `s`.
    pub fn mean(&self, s: &[f64]) -> Vec<f64> {
        self.forward_one(s)
    }

    /// Log-density of `a` at `s`.
    pub fn log_prob(&self, s: &[f64], a: &[f64]) -> f64 {
        self.log_prob_at_mean(&self.mean(s), a)
    }

    /// Log-density of `a` where the mean is `m`.
    pub fn log_prob_at_mean(&self, m: &[f64], a: &[f64]) -> f64 {
        let half_log_2pi = 0.5 * (2.0 * std::f64::consts::PI).ln();
        m.iter()
            .zip(a)
            .zip(self.log_std())
            .map(|((m, a), ls)| -0.5 * ((a - m) / ls.exp()).powi(2) - ls - half_log_2pi)
            .sum()
    }

    /// Adds Σᵢ J(sᵢ)ᵀ `dmean`ᵢ (the gradient of Σᵢ ⟨dmeanᵢ, μ(sᵢ)⟩ with respect to the
    /// network's parameters; `dmean` `[n, d_action]`) into `grad`.
    fn backprop(&self, p: &Pass, dmean: Vec<f64>, grad: &mut [f64]) {
        let lay = layout(&self.widths);
        let n = p.n;
        let mut delta = dmean;
        for l in (0..lay.len()).rev() {
            let (w, b) = lay[l];
            let (din, dout) = (self.widths[l], self.widths[l + 1]);
            let x = &p.inputs[l];
            for row in delta.chunks(dout) {
                for (g, d) in grad[b..b + dout].iter_mut().zip(row) {
                    *g += d;
                }
            }
            matmul(
                din,
                dout,
                n,
                &mut grad[w..w + din * dout],
                true,
                View::transposed(x, din),
                View::rows(&delta, dout),
            );
            if l > 0 {
                // Through the previous layer's tanh: its output is this layer's input.
                let mut prev = vec![0.0; n * din];
                matmul(
                    n,
                    din,
                    dout,
                    &mut prev,
                    false,
                    View::rows(&delta, dout),
                    View::transposed(&self.theta[w..w + din * dout], dout),
                );
                prev.iter_mut().zip(x).for_each(|(g, x)| *g *= 1.0 - x * x);
                delta = prev;
            }
        }
    }

    /// J_μ v at every state of the pass (`[n, d_action]`): the change of the means along the
    /// network part of `v` (forward mode).
    fn jvp(&self, p: &Pass, v: &[f64]) -> Vec<f64> {
        let lay = layout(&self.widths);
        let last = lay.len() - 1;
        let n = p.n;
        let mut dh: Option<Vec<f64>> = None;
        for (l, (w, b)) in lay.iter().enumerate() {
            let (din, dout) = (self.widths[l], self.widths[l + 1]);
            let mut dz = Vec::with_capacity(n * dout);
            for _ in 0..n {
                dz.extend_from_slice(&v[*b..*b + dout]);
            }
            let (vw, tw) = (&v[*w..*w + din * dout], &self.theta[*w..*w + din * dout]);
            matmul(n, dout, din, &mut dz, true, View::rows(&p.inputs[l], din), View::rows(vw, dout));
            if let Some(dh) = &dh {
                matmul(n, dout, din, &mut dz, true, View::rows(dh, din), View::rows(tw, dout));
            }
            if l < last {
                dz.iter_mut().zip(&p.inputs[l + 1]).for_each(|(d, y)| *d *= 1.0 - y * y);
            }
            dh = Some(dz);
        }
        dh.unwrap_or_default()
    }

    /// The surrogate mean_i[exp(log π(aᵢ|sᵢ) − old_logpᵢ) Aᵢ] and its gradient.
    pub fn surrogate(
        &self,
        states: &[Vec<f64>],
        actions: &[Vec<f64>],
        old_logp: &[f64],
        adv: &[f64],
    ) -> (f64, Vec<f64>) {
        let n = states.len() as f64;
        let d = self.d_action();
        let ls_at = self.log_std_at();
        let inv_var: Vec<f64> = self.log_std().iter().map(|l| (-2.0 * l).exp()).collect();
        let half_log_2pi = 0.5 * (2.0 * std::f64::consts::PI).ln();
        let p = self.batch(states);
        let mut grad = vec![0.0; self.theta.len()];
        let mut dmean = vec![0.0; states.len() * d];
        let mut value = 0.0;
        for i in 0..states.len() {
            let mean = &p.mean[i * d..(i + 1) * d];
            let lp: f64 = (0..d)
                .map(|j| -0.5 * (actions[i][j] - mean[j]).powi(2) * inv_var[j] - self.log_std()[j] - half_log_2pi)
                .sum();
            let w = (lp - old_logp[i]).exp() * adv[i] / n;
            value += w;
            for j in 0..d {
                dmean[i * d + j] = w * (actions[i][j] - mean[j]) * inv_var[j];
                grad[ls_at + j] += w * ((actions[i][j] - mean[j]).powi(2) * inv_var[j] - 1.0);
            }
        }
        self.backprop(&p, dmean, &mut grad);
        (value, grad)
    }

    /// Mean KL(self ‖ other) over the states.
    pub fn kl(&self, other: &FlatActor, states: &[Vec<f64>]) -> f64 {
        let (lo, ln) = (self.log_std(), other.log_std());
        let d = self.d_action();
        let (po, pn) = (self.batch(states), other.batch(states));
        let mut total = 0.0;
        for (mo, mn) in po.mean.chunks(d).zip(pn.mean.chunks(d)) {
            for j in 0..d {
                let (vo, vn) = ((2.0 * lo[j]).exp(), (2.0 * ln[j]).exp());
                total += ln[j] - lo[j] + (vo + (mo[j] - mn[j]).powi(2)) / (2.0 * vn) - 0.5;
            }
        }
        total / states.len().max(1) as f64
    }

    /// The Fisher-vector product F v (Gauss–Newton form, averaged over the states).
    pub fn fisher_vector(&self, states: &[Vec<f64>], v: &[f64]) -> Vec<f64> {
        self.fisher(&self.batch(states)).product(v)
    }

    /// The Fisher matrix at these states, as an operator (the forward pass done once).
    pub fn fisher<'a>(&'a self, passes: &'a Pass) -> Fisher<'a> {
        Fisher { actor: self, passes }
    }

    /// The forward pass over the states, for [`FlatActor::fisher`].
    pub fn passes(&self, states: &[Vec<f64>]) -> Pass {
        self.batch(states)
    }
}

/// F v for one actor at fixed states.
pub struct Fisher<'a> {
    actor: &'a FlatActor,
    passes: &'a Pass,
}

impl Fisher<'_> {
    /// F v.
    pub fn product(&self, v: &[f64]) -> Vec<f64> {
        let a = self.actor;
        let d = a.d_action();
        let ls_at = a.log_std_at();
        let inv_var: Vec<f64> = a.log_std().iter().map(|l| (-2.0 * l).exp()).collect();
        let n = self.passes.n.max(1) as f64;
        let mut out = vec![0.0; a.theta.len()];
        let mut u = a.jvp(self.passes, v);
        for row in u.chunks_mut(d.max(1)) {
            row.iter_mut().zip(&inv_var).for_each(|(x, iv)| *x *= iv / n);
        }
        a.backprop(self.passes, u, &mut out);
        for j in 0..d {
            out[ls_at + j] = 2.0 * v[ls_at + j];
        }
        out
    }
}

impl super::rollout::GaussianPolicy for FlatActor {
    fn mean(&self, obs: &[f64]) -> Vec<f64> {
        FlatActor::mean(self, obs)
    }

    fn log_std(&self) -> Vec<f64> {
        FlatActor::log_std(self).to_vec()
    }

    fn log_prob_at_mean(&self, mean: &[f64], action: &[f64]) -> f64 {
        FlatActor::log_prob_at_mean(self, mean, action)
    }
}

/// Solves F x = g by conjugate gradient (`iterations` steps, SB3's 15), `fvp` giving F v.
pub fn conjugate_gradient(fvp: impl Fn(&[f64]) -> Vec<f64>, g: &[f64], iterations: usize) -> Vec<f64> {
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut x = vec![0.0; g.len()];
    let mut r = g.to_vec();
    let mut p = g.to_vec();
    let mut rr = dot(&r, &r);
    for _ in 0..iterations {
        if rr < 1e-20 {
            break;
        }
        let fp = fvp(&p);
        let alpha = rr / dot(&p, &fp).max(1e-300);
        for i in 0..x.len() {
            x[i] += alpha * p[i];
            r[i] -= alpha * fp[i];
        }
        let rr_new = dot(&r, &r);
        let beta = rr_new / rr;
        for i in 0..p.len() {
            p[i] = r[i] + beta * p[i];
        }
        rr = rr_new;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    fn actor() -> FlatActor {
        let widths = vec![3, 5, 4, 2];
        let n = FlatActor::size(&widths);
        let theta = (0..n).map(|i| ((i * 37 % 101) as f64 / 101.0 - 0.5) * 0.8).collect();
        FlatActor { widths, theta }
    }

    fn states() -> Vec<Vec<f64>> {
        (0..6).map(|i| vec![(i as f64 * 0.7).sin(), (i as f64 * 1.3).cos(), i as f64 / 6.0 - 0.5]).collect()
    }

    #[test]
    fn the_batched_means_equal_the_single_state_ones() {
        let a = actor();
        let s = states();
        let p = a.batch(&s);
        assert_eq!((p.n, p.mean.len()), (6, 12));
        for (i, st) in s.iter().enumerate() {
            for (j, m) in a.mean(st).iter().enumerate() {
                assert!((p.mean[i * 2 + j] - m).abs() < 1e-12, "state {i}: {} against {m}", p.mean[i * 2 + j]);
            }
        }
    }

    #[test]
    fn the_surrogate_gradient_matches_finite_differences() {
        let a = actor();
        let s = states();
        let actions: Vec<Vec<f64>> = (0..6).map(|i| vec![0.3 - i as f64 * 0.1, 0.05 * i as f64]).collect();
        let old: Vec<f64> = s.iter().zip(&actions).map(|(s, x)| a.log_prob(s, x) + 0.1).collect();
        let adv: Vec<f64> = (0..6).map(|i| i as f64 - 2.5).collect();
        let (_, g) = a.surrogate(&s, &actions, &old, &adv);
        for k in (0..a.theta.len()).step_by(7) {
            let h = 1e-6;
            let mut p = a.clone();
            p.theta[k] += h;
            let mut m = a.clone();
            m.theta[k] -= h;
            let fd = (p.surrogate(&s, &actions, &old, &adv).0 - m.surrogate(&s, &actions, &old, &adv).0) / (2.0 * h);
            assert!((fd - g[k]).abs() < 1e-6 * (1.0 + fd.abs()), "θ[{k}]: {fd} vs {}", g[k]);
        }
    }

    #[test]
    fn the_fisher_vector_product_matches_the_kl_curvature() {
        // F is the Hessian of KL(old ‖ old + t v) at t = 0: vᵀ F v = d²/dt² KL, and
        // F v = ∇_θ' [d/dt KL(old ‖ θ' ...)]; check vᵀFv and uᵀFv by finite differences.
        let a = actor();
        let s = states();
        let n = a.theta.len();
        let v: Vec<f64> = (0..n).map(|i| ((i * 13 % 17) as f64 / 17.0 - 0.5) * 0.3).collect();
        let u: Vec<f64> = (0..n).map(|i| ((i * 7 % 11) as f64 / 11.0 - 0.5) * 0.3).collect();
        let fv = a.fisher_vector(&s, &v);
        let kl_at = |t: f64, w: &[f64]| {
            let mut b = a.clone();
            b.theta.iter_mut().zip(w).for_each(|(x, d)| *x += t * d);
            a.kl(&b, &s)
        };
        let h = 1e-3;
        let curvature = |w: &[f64]| (kl_at(h, w) - 2.0 * kl_at(0.0, w) + kl_at(-h, w)) / (h * h);
        let vfv: f64 = v.iter().zip(&fv).map(|(x, y)| x * y).sum();
        assert!((vfv - curvature(&v)).abs() < 1e-5 * (1.0 + vfv.abs()), "{vfv} vs {}", curvature(&v));
        // Polarisation: uᵀ F v = (q(u + v) − q(u − v)) / 4 with q(w) = wᵀ F w.
        let plus: Vec<f64> = u.iter().zip(&v).map(|(a, b)| a + b).collect();
        let minus: Vec<f64> = u.iter().zip(&v).map(|(a, b)| a - b).collect();
        let ufv: f64 = u.iter().zip(&fv).map(|(x, y)| x * y).sum();
        let fd = (curvature(&plus) - curvature(&minus)) / 4.0;
        assert!((ufv - fd).abs() < 1e-5 * (1.0 + fd.abs()), "{ufv} vs {fd}");
    }

    #[test]
    fn conjugate_gradient_solves_a_small_system() {
        let m = [[4.0, 1.0, 0.0], [1.0, 3.0, 0.5], [0.0, 0.5, 2.0]];
        let fvp = |v: &[f64]| (0..3).map(|i| (0..3).map(|j| m[i][j] * v[j]).sum()).collect::<Vec<f64>>();
        let x = conjugate_gradient(fvp, &[1.0, 2.0, 3.0], 10);
        let back = fvp(&x);
        for (b, g) in back.iter().zip([1.0, 2.0, 3.0]) {
            assert!((b - g).abs() < 1e-9, "{back:?}");
        }
    }
}
