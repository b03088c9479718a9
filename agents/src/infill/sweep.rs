//! `virl infill sweep`: in-fill error against the detector's miss rate and burst length.
//!
//! On the test episodes, the detector is replaced by a controlled one: every keypoint's true
//! position plus Gaussian noise with the per-axis spread the real detector showed on those
//! episodes (its detections against the truth), dropped in bursts of a fixed length at a rate
//! chosen per run. Bursts start with a per-frame probability that gives the asked share of
//! missed frames (a visible frame always separates two bursts). Every method is scored as in
//! training (missed frames with a detection on both sides), its RMSE averaged over the four
//! keypoints and three axes.

use std::path::Path;

use burn::prelude::*;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use serde::Serialize;

use super::data::Track;
use super::{InfillConfig, Trained, score_keypoints};
use crate::{Error, Result};

/// The methods, in the order of the plot's colours.
const METHODS: [&str; 5] = ["linear", "lstm", "lstm_offline", "constant_velocity", "hold"];

/// The grid of a sweep.
#[derive(Clone, Debug, Serialize)]
pub struct SweepConfig {
    /// Shares of frames missed, per keypoint.
    pub rates: Vec<f64>,
    /// Burst lengths, frames.
    pub bursts: Vec<usize>,
    /// Seed of the noise and the gaps.
    pub seed: u64,
}

impl Default for SweepConfig {
    fn default() -> Self {
        SweepConfig { rates: vec![0.0, 0.1, 0.2, 0.3, 0.4, 0.5], bursts: vec![1, 3, 10], seed: 0 }
    }
}

/// One method at one grid point.
#[derive(Clone, Debug, Serialize)]
pub struct SweepPoint {
    /// Share of frames missed.
    pub rate: f64,
    /// Burst length, frames.
    pub burst: usize,
    /// The method.
    pub method: String,
    /// RMSE averaged over keypoints and axes, m (null where no frame was scored, e.g. at 0 %).
    pub rmse: Option<f64>,
    /// Keypoint frames scored.
    pub frames: usize,
}

/// A sample of the standard normal distribution (Box–Muller).
fn normal(rng: &mut StdRng) -> f64 {
    let u: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
    let v: f64 = rng.random();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// The real detector's noise, per axis (m): RMS of detection minus truth over the tracks.
pub fn detector_noise(tracks: &[Track]) -> [f64; 3] {
    let (mut sum, mut n) = ([0.0; 3], 0usize);
    for t in tracks {
        for (seen, truth) in t.keypoints_seen.iter().zip(&t.keypoints_true) {
            for k in 0..4 {
                if let Some(p) = seen[k] {
                    for j in 0..3 {
                        sum[j] += (p[j] - truth[k][j]).powi(2);
                    }
                    n += 1;
                }
            }
        }
    }
    sum.map(|s| if n == 0 { 0.0 } else { (s / n as f64).sqrt() })
}

/// `t` as the controlled detector sees it.
fn controlled(t: &Track, rate: f64, burst: usize, noise: [f64; 3], rng: &mut StdRng) -> Track {
    let n = t.len();
    // Visible runs are geometric with mean `burst (1 − rate) / rate`, so bursts cover `rate`.
    let start = if rate <= 0.0 { 0.0 } else { (rate / (burst as f64 * (1.0 - rate))).min(1.0) };
    let mut out = t.clone();
    for k in 0..4 {
        let mut f = 0;
        while f < n {
            out.keypoints_seen[f][k] = Some([0, 1, 2].map(|j| t.keypoints_true[f][k][j] + noise[j] * normal(rng)));
            if rng.random::<f64>() < start {
                for seen in out.keypoints_seen.iter_mut().skip(f + 1).take(burst) {
                    seen[k] = None;
                }
                f += burst;
            }
            f += 1;
        }
    }
    out
}

/// Runs the sweep on `test`; `progress(done, of)` reports grid points.
pub fn sweep(
    test: &[Track],
    cfg: &InfillConfig,
    causal: &Trained,
    offline: &Trained,
    grid: &SweepConfig,
    device: &Device,
    mut progress: impl FnMut(usize, usize) + Send,
) -> Result<Vec<SweepPoint>> {
    if grid.rates.iter().any(|r| !(0.0..=0.9).contains(r)) || grid.bursts.iter().any(|b| !(1..=100).contains(b)) {
        return Err(Error::invalid("sweep", "rates must be in [0, 0.9] and bursts in 1..=100"));
    }
    let noise = detector_noise(test);
    let mut rng = StdRng::seed_from_u64(grid.seed);
    let total = grid.rates.len() * grid.bursts.len();
    // Every grid point's detector is drawn first, in order, from the one generator; the points
    // are then scored side by side on the thread pool (each whole on one thread), so the points
    // are the same whatever the thread count.
    let mut runs = Vec::with_capacity(total);
    for &burst in &grid.bursts {
        for &rate in &grid.rates {
            let tracks: Vec<Track> = test.iter().map(|t| controlled(t, rate, burst, noise, &mut rng)).collect();
            runs.push((rate, burst, tracks));
        }
    }
    let done = std::sync::atomic::AtomicUsize::new(0);
    let progress = std::sync::Mutex::new(&mut progress);
    let scored: Vec<Result<Vec<SweepPoint>>> = {
        use rayon::prelude::*;
        runs.par_iter()
            .map(|(rate, burst, tracks)| {
                let metrics = score_keypoints(tracks, cfg, Some(causal), Some(offline), device)?;
                let points = METHODS
                    .iter()
                    .map(|method| {
                        let (mut sum, mut count, mut frames) = (0.0, 0usize, 0usize);
                        for xyz in metrics.get(*method).into_iter().flat_map(|m| m.values()) {
                            for a in [xyz.x, xyz.y, xyz.z] {
                                sum += a.rmse;
                                count += 1;
                            }
                            frames += xyz.x.n;
                        }
                        let rmse = (count > 0).then(|| sum / count as f64);
                        SweepPoint { rate: *rate, burst: *burst, method: method.to_string(), rmse, frames }
                    })
                    .collect();
                let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                (progress.lock().unwrap_or_else(|p| p.into_inner()))(n, total);
                Ok(points)
            })
            .collect()
    };
    let mut out = Vec::with_capacity(total * METHODS.len());
    for points in scored {
        out.extend(points?);
    }
    Ok(out)
}

/// Plots RMSE (mm) against the miss rate: one panel per burst length, one line per method.
pub fn plot(points: &[SweepPoint], path: &Path) -> Result<()> {
    let mut bursts: Vec<usize> = points.iter().map(|p| p.burst).collect();
    bursts.dedup();
    let charts: Vec<crate::plot::Panel> = bursts
        .iter()
        .map(|&burst| crate::plot::Panel {
            title: format!("bursts of {burst} frame{}", if burst == 1 { "" } else { "s" }),
            series: METHODS
                .iter()
                .map(|m| {
                    let line = points
                        .iter()
                        .filter(|p| p.burst == burst && p.method == *m)
                        .filter_map(|p| Some((p.rate * 100.0, p.rmse? * 1000.0)))
                        .collect();
                    (m.to_string(), line)
                })
                .collect(),
        })
        .collect();
    crate::plot::panels(path, &charts, "missed frames, %", "RMSE, mm", 480)
}
