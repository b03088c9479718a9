//! The IK benchmark: the gradient IK and the fast IK on the same reachable targets.
//!
//! Targets lie on straight joint-space paths between random configurations of the four mapped
//! joints (within their limits), so they are reachable by construction and follow one another
//! as a rollout's do. θ0, the "mapped human angles", is the target's own configuration plus
//! Gaussian noise (σ = 0.25 rad per joint, clamped to the limits): a human-like guess that is
//! near, not at, an answer. The gradient IK starts from θ0; the fast IK warm-starts from the
//! previous target's solution on the same path (θ0 for a path's first target).

use std::time::Instant;

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use serde::Serialize;

use super::dense::Scratch;
use super::fk::{FkModel, true_fk};
use super::ik::{FastIkConfig, GradientIkConfig, fast_ik, gradient_ik, refine};
use crate::{Error, Result};

/// One benchmark target.
#[derive(Clone, Debug)]
pub struct Target {
    /// TCP position in the base frame, m.
    pub position: [f64; 3],
    /// θ0: the configuration it came from, plus noise.
    pub theta0: [f64; 4],
    /// Whether it starts a path (no warm start).
    pub first: bool,
}

/// `n` targets on `paths` paths, from `seed`.
pub fn targets(model: &FkModel, n: usize, paths: usize, seed: u64) -> Result<Vec<Target>> {
    if n == 0 || paths == 0 || paths > n {
        return Err(Error::invalid("--targets", format!("{n} targets on {paths} paths: need 1 ≤ paths ≤ targets")));
    }
    let limits = model.map.mapped_limits();
    let mut rng = StdRng::seed_from_u64(seed);
    let draw = |rng: &mut StdRng| -> [f64; 4] {
        let mut t = [0.0; 4];
        for (v, (lo, hi)) in t.iter_mut().zip(limits) {
            *v = rng.random_range(lo..=hi);
        }
        t
    };
    let mut out = Vec::with_capacity(n);
    for p in 0..paths {
        let m = n / paths + usize::from(p < n % paths);
        let (a, b) = (draw(&mut rng), draw(&mut rng));
        for k in 0..m {
            let s = if m > 1 { k as f64 / (m - 1) as f64 } else { 0.0 };
            let mut theta = [0.0; 4];
            for j in 0..4 {
                theta[j] = a[j] + (b[j] - a[j]) * s;
            }
            let position = true_fk(&model.robot, &model.map, &theta)?;
            let mut theta0 = theta;
            for (j, v) in theta0.iter_mut().enumerate() {
                *v = (*v + 0.25 * crate::rl::rollout::normal(&mut rng)).clamp(limits[j].0, limits[j].1);
            }
            out.push(Target { position, theta0, first: k == 0 });
        }
    }
    Ok(out)
}

/// A method's results.
#[derive(Clone, Debug, Serialize)]
pub struct MethodStats {
    /// Wall time per iteration through the network, µs.
    pub us_per_iteration: f64,
    /// Median wall time per target, with the true-FK check and refinement, ms.
    pub ms_per_target_median: f64,
    /// Share of targets whose true error ends below 1 cm.
    pub converged_fraction: f64,
    /// Share whose network error reached 1 cm before refinement.
    pub net_converged_fraction: f64,
    /// Share that needed true-FK refinement.
    pub refined_fraction: f64,
    /// Share where the fast IK fell back (Levenberg–Marquardt from θ0, then the gradient IK).
    pub fallback_fraction: f64,
    /// Median network iterations.
    pub iterations_median: f64,
    /// Median true error after refinement, mm.
    pub true_error_mm_median: f64,
    /// Largest true error after refinement, mm.
    pub true_error_mm_max: f64,
    /// Median distance of θ from θ0, rad (how much of the human posture is kept).
    pub theta_from_theta0_median_rad: f64,
    /// Targets.
    pub targets: usize,
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

struct Tally {
    net_s: f64,
    iterations: usize,
    per_target_ms: Vec<f64>,
    iters: Vec<f64>,
    errors: Vec<f64>,
    from0: Vec<f64>,
    converged: usize,
    net_converged: usize,
    refined: usize,
    fallbacks: usize,
}

impl Tally {
    fn new() -> Tally {
        Tally {
            net_s: 0.0,
            iterations: 0,
            per_target_ms: vec![],
            iters: vec![],
            errors: vec![],
            from0: vec![],
            converged: 0,
            net_converged: 0,
            refined: 0,
            fallbacks: 0,
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn add(
        &mut self,
        net_s: f64,
        total_s: f64,
        it: usize,
        net_err: f64,
        true_err: f64,
        refine_it: usize,
        theta: &[f64; 4],
        theta0: &[f64; 4],
        tol: f64,
    ) {
        self.net_s += net_s;
        self.iterations += it;
        self.per_target_ms.push(total_s * 1e3);
        self.iters.push(it as f64);
        self.errors.push(true_err * 1e3);
        self.from0.push(crate::planning::distance(theta, theta0));
        self.converged += usize::from(true_err < tol);
        self.net_converged += usize::from(net_err < tol);
        self.refined += usize::from(refine_it > 0);
    }

    fn stats(self) -> MethodStats {
        let n = self.per_target_ms.len().max(1) as f64;
        MethodStats {
            us_per_iteration: if self.iterations > 0 { self.net_s * 1e6 / self.iterations as f64 } else { f64::NAN },
            ms_per_target_median: median(self.per_target_ms.clone()),
            converged_fraction: self.converged as f64 / n,
            net_converged_fraction: self.net_converged as f64 / n,
            refined_fraction: self.refined as f64 / n,
            fallback_fraction: self.fallbacks as f64 / n,
            iterations_median: median(self.iters),
            true_error_mm_median: median(self.errors.clone()),
            true_error_mm_max: self.errors.iter().copied().fold(0.0, f64::max),
            theta_from_theta0_median_rad: median(self.from0),
            targets: self.per_target_ms.len(),
        }
    }
}

/// Both methods' results on one robot.
#[derive(Clone, Debug, Serialize)]
pub struct IkBench {
    /// The paper's gradient IK.
    pub gradient_ik: MethodStats,
    /// The fast variant.
    pub fast_ik: MethodStats,
}

/// Runs both methods on `targets`; `progress(done)` counts targets of both methods.
pub fn bench_ik(
    model: &FkModel,
    targets: &[Target],
    gradient: &GradientIkConfig,
    fast: &FastIkConfig,
    mut progress: impl FnMut(usize),
) -> Result<IkBench> {
    let mut scratch = Scratch::default();
    let mut g = Tally::new();
    for (k, t) in targets.iter().enumerate() {
        let t0 = Instant::now();
        let (theta, it, net_err) = gradient_ik(model, &t.position, &t.theta0, gradient, &mut scratch)?;
        let net_s = t0.elapsed().as_secs_f64();
        let (theta, err, rit) = refine(&model.robot, &model.map, &theta, &t.position, gradient.tolerance_m, 100)?;
        g.add(net_s, t0.elapsed().as_secs_f64(), it, net_err, err, rit, &theta, &t.theta0, gradient.tolerance_m);
        progress(k + 1);
    }
    let mut f = Tally::new();
    let mut warm = [0.0; 4];
    for (k, t) in targets.iter().enumerate() {
        let start = if t.first { t.theta0 } else { warm };
        let t0 = Instant::now();
        let (theta, it, net_err, fallbacks) = fast_ik(model, &t.position, &t.theta0, &start, fast, &mut scratch)?;
        f.fallbacks += usize::from(fallbacks > 0);
        let net_s = t0.elapsed().as_secs_f64();
        let (theta, err, rit) = refine(&model.robot, &model.map, &theta, &t.position, fast.tolerance_m, 100)?;
        f.add(net_s, t0.elapsed().as_secs_f64(), it, net_err, err, rit, &theta, &t.theta0, fast.tolerance_m);
        warm = theta;
        progress(targets.len() + k + 1);
    }
    Ok(IkBench { gradient_ik: g.stats(), fast_ik: f.stats() })
}
