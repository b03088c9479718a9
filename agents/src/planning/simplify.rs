//! Path simplification (what OMPL's `simplifySolution` does: drop vertices, shortcut, smooth)
//! and time parameterisation under velocity limits.

use std::time::{Duration, Instant};

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use super::{StateValidity, distance, motion_valid_before, path_length};

/// Shortens `path` while keeping every segment valid at resolution `step` (rad):
/// 1. greedy vertex reduction (connect each vertex to the furthest one it sees directly);
/// 2. random shortcuts between points on two segments;
/// 3. smoothing: each interior vertex moved half-way towards the midpoint of its neighbours,
///    kept when both new segments are valid.
///
/// The first and last states never move. Stops after `max_time`.
pub fn simplify(
    checker: &(impl StateValidity + ?Sized),
    path: &[Vec<f64>],
    step: f64,
    seed: u64,
    max_time: Duration,
) -> Vec<Vec<f64>> {
    let start = Instant::now();
    let deadline = start.checked_add(max_time);
    let mut p = path.to_vec();
    if p.len() < 3 {
        return p;
    }
    // 1. Greedy vertex reduction.
    let mut out = vec![p[0].clone()];
    let mut i = 0;
    while i < p.len() - 1 {
        let mut j = p.len() - 1;
        while j > i + 1 && !motion_valid_before(checker, &p[i], &p[j], step, deadline) {
            j -= 1;
        }
        out.push(p[j].clone());
        i = j;
    }
    p = out;
    // 2. Random shortcuts between interior points of two segments.
    let mut rng = StdRng::seed_from_u64(seed);
    let attempts = 50 * p.len().max(2);
    let mut failures = 0;
    while failures < attempts && p.len() > 2 && start.elapsed() < max_time {
        let n = p.len();
        let a = rng.random_range(0..n - 1);
        let b = rng.random_range(0..n - 1);
        let (a, b) = if a < b { (a, b) } else { (b, a) };
        if b <= a {
            failures += 1;
            continue;
        }
        let ta: f64 = rng.random_range(0.0..1.0);
        let tb: f64 = rng.random_range(0.0..1.0);
        let qa: Vec<f64> = p[a].iter().zip(&p[a + 1]).map(|(x, y)| x + (y - x) * ta).collect();
        let qb: Vec<f64> = p[b].iter().zip(&p[b + 1]).map(|(x, y)| x + (y - x) * tb).collect();
        let old = distance(&qa, &p[a + 1]) + path_length(&p[a + 1..=b]) + distance(&p[b], &qb);
        let new = distance(&qa, &qb);
        // The pieces of the old segments that stay are checked too: at a finite resolution a
        // sub-segment of a valid segment is checked at other points.
        if new + 1e-9 < old
            && motion_valid_before(checker, &qa, &qb, step, deadline)
            && motion_valid_before(checker, &p[a], &qa, step, deadline)
            && motion_valid_before(checker, &qb, &p[b + 1], step, deadline)
        {
            let mut next: Vec<Vec<f64>> = p[..=a].to_vec();
            if ta > 0.0 {
                next.push(qa);
            }
            next.push(qb);
            next.extend_from_slice(&p[b + 1..]);
            next.dedup();
            p = next;
            failures = 0;
        } else {
            failures += 1;
        }
    }
    // 3. Smoothing passes.
    for _ in 0..5 {
        if start.elapsed() >= max_time {
            break;
        }
        let mut changed = false;
        for k in 1..p.len().saturating_sub(1) {
            let cand: Vec<f64> = (0..p[k].len()).map(|d| 0.5 * p[k][d] + 0.25 * (p[k - 1][d] + p[k + 1][d])).collect();
            if checker.is_valid(&cand)
                && motion_valid_before(checker, &p[k - 1], &cand, step, deadline)
                && motion_valid_before(checker, &cand, &p[k + 1], step, deadline)
            {
                p[k] = cand;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
    p
}

/// Timestamps (s) for the waypoints of `path`, moving along each straight segment at the
/// largest speed the joint velocity limits allow (rad/s), starting at t = 0.
pub fn time_parameterize(path: &[Vec<f64>], velocity_limits: &[f64]) -> Vec<f64> {
    let mut t = vec![0.0; path.len()];
    for i in 1..path.len() {
        let dt = path[i]
            .iter()
            .zip(&path[i - 1])
            .zip(velocity_limits)
            .map(|((a, b), v)| (a - b).abs() / v)
            .fold(0.0, f64::max);
        t[i] = t[i - 1] + dt;
    }
    t
}
