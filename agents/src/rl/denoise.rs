//! Total-variation denoising of perceived positions (Rudin, Osher and Fatemi's model in one
//! dimension, solved exactly by Condat's direct algorithm, IEEE SPL 2013).
//!
//! Per axis, x = argmin ½ Σ (x_k − y_k)² + λ Σ |x_{k+1} − x_k|. The penalty is the path's
//! length along the axis, so a monotone stretch keeps its shape and only its ends move in by
//! at most λ, while the detector's jitter where the hand holds still on that axis (a lift
//! moves only z; the hand waits while an onion is looked at) is flattened to exactly zero
//! motion. That is what the LBA's 5 mm dead band asks of an action: the perceived hand's
//! jitter (3.3 / 1.8 / 2.1 mm per axis on detected frames) makes the raw step differences cross
//! it on an axis at rest in about a quarter of the steps.

/// Writes `v` over `x[from..=to]`; returns `to + 1`, where the next segment starts.
fn set(x: &mut [f64], from: usize, to: usize, v: f64) -> usize {
    x[from..=to].fill(v);
    to + 1
}

/// The exact solution for one axis (a copy of `y` for fewer than two values or λ ≤ 0).
pub fn total_variation(y: &[f64], lambda: f64) -> Vec<f64> {
    let n = y.len();
    if n < 2 || lambda.is_nan() || lambda <= 0.0 {
        return y.to_vec();
    }
    let mut x = vec![0.0; n];
    let (mut k, mut k0, mut kminus, mut kplus) = (0usize, 0usize, 0usize, 0usize);
    let (mut umin, mut umax) = (lambda, -lambda);
    let (mut vmin, mut vmax) = (y[0] - lambda, y[0] + lambda);
    loop {
        // The last value: close the segments still open.
        while k == n - 1 {
            if umin < 0.0 {
                k0 = set(&mut x, k0, kminus, vmin);
                k = k0;
                kminus = k0;
                vmin = y[k0];
                umin = lambda;
                umax = vmin + umin - vmax;
            } else if umax > 0.0 {
                k0 = set(&mut x, k0, kplus, vmax);
                k = k0;
                kplus = k0;
                vmax = y[k0];
                umax = -lambda;
                umin = vmax + umax - vmin;
            } else {
                vmin += umin / (k - k0 + 1) as f64;
                set(&mut x, k0, k, vmin);
                return x;
            }
        }
        umin += y[k + 1] - vmin;
        if umin < -lambda {
            // A jump down after the segment [k0, kminus].
            k0 = set(&mut x, k0, kminus, vmin);
            k = k0;
            kminus = k0;
            kplus = k0;
            vmin = y[k0];
            vmax = vmin + 2.0 * lambda;
            umin = lambda;
            umax = -lambda;
            continue;
        }
        umax += y[k + 1] - vmax;
        if umax > lambda {
            // A jump up after the segment [k0, kplus].
            k0 = set(&mut x, k0, kplus, vmax);
            k = k0;
            kminus = k0;
            kplus = k0;
            vmax = y[k0];
            vmin = vmax - 2.0 * lambda;
            umin = lambda;
            umax = -lambda;
            continue;
        }
        k += 1;
        if umin >= lambda {
            kminus = k;
            vmin += (umin - lambda) / (kminus - k0 + 1) as f64;
            umin = lambda;
        }
        if umax <= -lambda {
            kplus = k;
            vmax += (umax + lambda) / (kplus - k0 + 1) as f64;
            umax = -lambda;
        }
    }
}

/// [`total_variation`] of every axis over each run of known positions (a gap splits the
/// series: nothing is said across it); unknown positions stay unknown.
pub fn total_variation_3d(x: &[Option<[f64; 3]>], lambda: f64) -> Vec<Option<[f64; 3]>> {
    let mut out = x.to_vec();
    let mut f = 0;
    while f < x.len() {
        if x[f].is_none() {
            f += 1;
            continue;
        }
        let start = f;
        while f < x.len() && x[f].is_some() {
            f += 1;
        }
        let run: Vec<[f64; 3]> = x[start..f].iter().flatten().copied().collect();
        let axes: [Vec<f64>; 3] =
            std::array::from_fn(|j| total_variation(&run.iter().map(|p| p[j]).collect::<Vec<_>>(), lambda));
        for (k, o) in out[start..f].iter_mut().enumerate() {
            *o = Some([axes[0][k], axes[1][k], axes[2][k]]);
        }
    }
    out
}

/// The path that best agrees with both noisy positions and noisy steps: per axis, the x
/// minimising Σ_t w (x_t − p_t)² over the known positions p plus Σ_t (x_{t+1} − x_t − d_t)² over
/// the known steps d (`steps[t]` moves from t to t + 1; an unknown step is asked to be 0 with
/// weight 0.01, so gaps are bridged smoothly). `weight` w > 0 is the positions' weight against
/// the steps' (the ratio of the steps' error variance to the positions'). Solved exactly
/// (tridiagonal normal equations). `None` when no position is known.
pub fn fuse_positions_and_steps(
    positions: &[Option<[f64; 3]>],
    steps: &[Option<[f64; 3]>],
    weight: f64,
) -> Option<Vec<[f64; 3]>> {
    let n = positions.len();
    if n == 0 || positions.iter().all(Option::is_none) {
        return None;
    }
    // The coupling of t and t + 1, and the step asked of it.
    let link: Vec<(f64, [f64; 3])> =
        (0..n - 1).map(|t| steps.get(t).copied().flatten().map_or((0.01, [0.0; 3]), |d| (1.0, d))).collect();
    let mut out = vec![[0.0; 3]; n];
    for j in 0..3 {
        let mut diag = vec![0.0; n];
        let mut rhs = vec![0.0; n];
        for t in 0..n {
            if let Some(p) = positions[t] {
                diag[t] += weight;
                rhs[t] += weight * p[j];
            }
        }
        for (t, &(c, d)) in link.iter().enumerate() {
            diag[t] += c;
            diag[t + 1] += c;
            rhs[t] -= c * d[j];
            rhs[t + 1] += c * d[j];
        }
        // Thomas algorithm; the off-diagonal of t, t + 1 is −link[t].0.
        let mut cp = vec![0.0; n];
        let mut dp = vec![0.0; n];
        for t in 0..n {
            let lower = if t > 0 { -link[t - 1].0 } else { 0.0 };
            let upper = if t + 1 < n { -link[t].0 } else { 0.0 };
            let m = diag[t] - lower * if t > 0 { cp[t - 1] } else { 0.0 };
            cp[t] = upper / m;
            dp[t] = (rhs[t] - lower * if t > 0 { dp[t - 1] } else { 0.0 }) / m;
        }
        for t in (0..n).rev() {
            let x = dp[t] - if t + 1 < n { cp[t] * out[t + 1][j] } else { 0.0 };
            out[t][j] = x;
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn the_fused_path_is_the_least_squares_solution() {
        // A path, positions with noise and a gap, steps with less noise and one unknown.
        let mut rng = StdRng::seed_from_u64(5);
        let truth: Vec<[f64; 3]> = (0..60).map(|t| [0.01 * t as f64, (t as f64 * 0.2).sin() * 0.05, 0.3]).collect();
        let positions: Vec<Option<[f64; 3]>> = truth
            .iter()
            .enumerate()
            .map(|(t, p)| (!(20..26).contains(&t)).then(|| p.map(|v| v + rng.random_range(-0.01..0.01))))
            .collect();
        let steps: Vec<Option<[f64; 3]>> = (0..59)
            .map(|t| {
                (t != 40).then(|| [0, 1, 2].map(|j| truth[t + 1][j] - truth[t][j] + rng.random_range(-0.002..0.002)))
            })
            .collect();
        let w = 0.3;
        let x = fuse_positions_and_steps(&positions, &steps, w).unwrap();
        // The gradient of the objective vanishes at the solution, on every axis and step.
        for j in 0..3 {
            for t in 0..x.len() {
                let mut g = positions[t].map_or(0.0, |p| 2.0 * w * (x[t][j] - p[j]));
                let link = |k: usize| steps[k].map_or((0.01, 0.0), |d| (1.0, d[j]));
                if t + 1 < x.len() {
                    let (c, d) = link(t);
                    g -= 2.0 * c * (x[t + 1][j] - x[t][j] - d);
                }
                if t > 0 {
                    let (c, d) = link(t - 1);
                    g += 2.0 * c * (x[t][j] - x[t - 1][j] - d);
                }
                assert!(g.abs() < 1e-9, "axis {j} step {t}: gradient {g}");
            }
        }
        // Closer to the truth than the positions are.
        let err = |p: &[f64; 3], t: usize| (0..3).map(|j| (p[j] - truth[t][j]).powi(2)).sum::<f64>().sqrt();
        let fused: f64 = (0..60).map(|t| err(&x[t], t)).sum::<f64>() / 60.0;
        let seen: Vec<f64> = positions.iter().enumerate().filter_map(|(t, p)| p.map(|p| err(&p, t))).collect();
        assert!(fused < 0.5 * seen.iter().sum::<f64>() / seen.len() as f64, "{fused}");
        assert!(fuse_positions_and_steps(&[None, None], &[None], w).is_none());
    }

    /// The optimality conditions: with z_k = Σ_{i ≤ k} (y_i − x_i), x is the minimiser iff
    /// |z_k| ≤ λ for every k < n − 1, z_{n−1} = 0, and z_k = −λ where x steps up after k, λ
    /// where it steps down.
    fn assert_optimal(y: &[f64], x: &[f64], lambda: f64) {
        let mut z = 0.0;
        for k in 0..y.len() {
            z += y[k] - x[k];
            if k + 1 == y.len() {
                assert!(z.abs() < 1e-9, "the residuals do not sum to zero: {z}");
                break;
            }
            assert!(z.abs() <= lambda + 1e-9, "|z_{k}| = {} > λ = {lambda}", z.abs());
            let step = x[k + 1] - x[k];
            if step > 1e-12 {
                assert!((z + lambda).abs() < 1e-9, "x steps up after {k} but z = {z}");
            } else if step < -1e-12 {
                assert!((z - lambda).abs() < 1e-9, "x steps down after {k} but z = {z}");
            }
        }
    }

    #[test]
    fn solutions_are_optimal_on_noisy_ramps_and_steps() {
        let mut rng = StdRng::seed_from_u64(3);
        for case in 0..200 {
            let n = 2 + case % 60;
            let lambda = [0.001, 0.003, 0.01, 0.1][case % 4];
            let y: Vec<f64> = (0..n)
                .map(|k| {
                    let shape = match case % 3 {
                        0 => 0.01 * k as f64,
                        1 => f64::from(u8::from(k > n / 2)) * 0.05,
                        _ => (k as f64 * 0.3).sin() * 0.02,
                    };
                    shape + 0.004 * (rng.random::<f64>() - 0.5)
                })
                .collect();
            let x = total_variation(&y, lambda);
            assert_eq!(x.len(), n);
            assert_optimal(&y, &x, lambda);
        }
    }

    #[test]
    fn jitter_at_rest_becomes_exactly_zero_motion_and_a_ramp_keeps_its_slope() {
        let y = [0.0, 0.002, -0.001, 0.001, -0.002, 0.0, 0.001, -0.001];
        let x = total_variation(&y, 0.002);
        assert!(x.windows(2).all(|w| w[0] == w[1]), "{x:?}");
        let ramp: Vec<f64> = (0..20).map(|k| 0.02 * k as f64).collect();
        let r = total_variation(&ramp, 0.002);
        // Inside the ramp the steps are the ramp's own; only the ends move in by λ.
        assert!((r[10] - r[9] - 0.02).abs() < 1e-12);
        assert!((r[0] - 0.002).abs() < 1e-12 && (r[19] - (0.38 - 0.002)).abs() < 1e-12, "{r:?}");
    }

    #[test]
    fn gaps_split_the_series_and_stay_unknown() {
        let x = [Some([0.0, 0.0, 0.0]), Some([0.001, 0.0, 0.0]), None, Some([0.5, 0.0, 0.0])];
        let d = total_variation_3d(&x, 0.01);
        assert!(d[2].is_none());
        assert_eq!(d[3], Some([0.5, 0.0, 0.0]));
        assert_eq!(d[0].unwrap()[0], d[1].unwrap()[0]);
    }
}
