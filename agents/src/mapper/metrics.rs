//! Smoothness and similarity of motions, beyond the paper's time, jerkiness and displacement.
//!
//! - [`sparc`]: spectral arc length of a speed profile (Balasubramanian et al. 2015): the
//!   length of the curve of its normalised Fourier magnitude up to a cut-off frequency (at most
//!   10 Hz and the Nyquist frequency), the spectrum cut where it falls below 5 % of its peak.
//!   Closer to 0 is smoother; a minimum-jerk reach scores about −1.6.
//! - [`ldlj`]: log dimensionless jerk of a path (Hogan & Sternad 2009): −ln(T⁵ / L² ∫‖x⃛‖² dt),
//!   T the duration and L the path length; a minimum-jerk reach scores −ln 720 ≈ −6.58, a jerkier
//!   one less.
//! - [`dtw`]: dynamic time warping between two paths: the mean distance between matched points
//!   along the cheapest monotone matching, m.

use crate::planning::distance;

/// Spectral arc length of `speed` sampled every `dt` seconds (NaN for fewer than 4 samples or
/// a motionless profile).
pub fn sparc(speed: &[f64], dt: f64) -> f64 {
    let n = speed.len();
    let peak_speed = speed.iter().copied().fold(0.0, f64::max);
    if n < 4 || dt.is_nan() || dt <= 0.0 || peak_speed <= 0.0 {
        return f64::NAN;
    }
    // Zero-padded to 2^(ceil(log2 n) + 4) points, as the reference implementation does.
    let m = (n.next_power_of_two() << 4).max(64);
    let df = 1.0 / (m as f64 * dt);
    let cutoff = 10.0f64.min(0.5 / dt);
    let bins = ((cutoff / df).floor() as usize).min(m / 2);
    let mut mag = Vec::with_capacity(bins + 1);
    for k in 0..=bins {
        let w = -2.0 * std::f64::consts::PI * k as f64 / m as f64;
        let (mut re, mut im) = (0.0, 0.0);
        for (t, v) in speed.iter().enumerate() {
            let a = w * t as f64;
            re += v * a.cos();
            im += v * a.sin();
        }
        mag.push(re.hypot(im));
    }
    let dc = mag[0];
    if dc <= 0.0 {
        return f64::NAN;
    }
    let mag: Vec<f64> = mag.iter().map(|v| v / dc).collect();
    // The last bin above the threshold bounds the spectrum used.
    let last = mag.iter().rposition(|v| *v >= 0.05).unwrap_or(0).max(1);
    let span = last as f64 * df;
    let mut len = 0.0;
    for k in 1..=last {
        let dfn = df / span;
        let dm = mag[k] - mag[k - 1];
        len += (dfn * dfn + dm * dm).sqrt();
    }
    -len
}

/// Log dimensionless jerk of `path` sampled every `dt` seconds (NaN for fewer than 5 samples or
/// no motion). Derivatives by finite differences.
pub fn ldlj(path: &[[f64; 3]], dt: f64) -> f64 {
    let n = path.len();
    if n < 5 || dt.is_nan() || dt <= 0.0 {
        return f64::NAN;
    }
    let length: f64 = path.windows(2).map(|w| distance(&w[0], &w[1])).sum();
    if length <= 0.0 {
        return f64::NAN;
    }
    let mut integral = 0.0;
    for i in 0..n - 3 {
        let mut j2 = 0.0;
        for k in 0..3 {
            let jerk = (path[i + 3][k] - 3.0 * path[i + 2][k] + 3.0 * path[i + 1][k] - path[i][k]) / dt.powi(3);
            j2 += jerk * jerk;
        }
        integral += j2 * dt;
    }
    let duration = (n - 1) as f64 * dt;
    let dlj = duration.powi(5) / (length * length) * integral;
    if dlj > 0.0 { -dlj.ln() } else { f64::NAN }
}

/// Dynamic-time-warping distance between two paths: the mean point distance along the cheapest
/// monotone matching (NaN if either is empty).
pub fn dtw(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    let (n, m) = (a.len(), b.len());
    if n == 0 || m == 0 {
        return f64::NAN;
    }
    // Cost and matched-pair count of the best path to each cell, row by row.
    let inf = (f64::INFINITY, 0usize);
    let mut prev = vec![inf; m + 1];
    prev[0] = (0.0, 0);
    let mut cur = vec![inf; m + 1];
    for i in 1..=n {
        cur[0] = inf;
        for j in 1..=m {
            let d = distance(&a[i - 1], &b[j - 1]);
            let best = [prev[j - 1], prev[j], cur[j - 1]]
                .into_iter()
                .min_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)))
                .expect("three");
            cur[j] = (best.0 + d, best.1 + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    let (cost, count) = prev[m];
    cost / count.max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn min_jerk(n: usize, length: f64) -> Vec<[f64; 3]> {
        (0..n)
            .map(|i| {
                let t = i as f64 / (n - 1) as f64;
                [length * (10.0 * t.powi(3) - 15.0 * t.powi(4) + 6.0 * t.powi(5)), 0.0, 0.0]
            })
            .collect()
    }

    fn speeds(path: &[[f64; 3]], dt: f64) -> Vec<f64> {
        path.windows(2).map(|w| distance(&w[0], &w[1]) / dt).collect()
    }

    #[test]
    fn a_minimum_jerk_reach_scores_the_known_values_and_a_shaky_one_scores_worse() {
        let (n, dt) = (401, 0.005);
        let smooth = min_jerk(n, 0.3);
        // ∫ jerk² of a minimum-jerk reach is 720 L² / T⁵: LDLJ = −ln 720.
        let l = ldlj(&smooth, dt);
        assert!((l - -(720f64.ln())).abs() < 0.05, "{l}");
        let s = sparc(&speeds(&smooth, dt), dt);
        assert!(s < -1.4 && s > -1.8, "{s}");
        let shaky: Vec<[f64; 3]> =
            smooth.iter().enumerate().map(|(i, p)| [p[0] + 0.002 * (i as f64 * 0.9).sin(), p[1], p[2]]).collect();
        assert!(ldlj(&shaky, dt) < l - 1.0, "{} vs {l}", ldlj(&shaky, dt));
        assert!(sparc(&speeds(&shaky, dt), dt) < s, "{} vs {s}", sparc(&speeds(&shaky, dt), dt));
        assert!(sparc(&[0.0; 10], dt).is_nan() && ldlj(&smooth[..3], dt).is_nan());
    }

    #[test]
    fn dtw_matches_a_path_to_its_slower_copy_and_measures_an_offset() {
        let a = min_jerk(50, 0.4);
        // The same path, each point repeated: warping makes them identical.
        let b: Vec<[f64; 3]> = a.iter().flat_map(|p| [*p, *p]).collect();
        assert!(dtw(&a, &b) < 1e-12);
        let up: Vec<[f64; 3]> = a.iter().map(|p| [p[0], p[1], p[2] + 0.05]).collect();
        assert!((dtw(&a, &up) - 0.05).abs() < 1e-9);
        assert!(dtw(&a, &[]).is_nan());
    }
}
