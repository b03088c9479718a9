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

/// How one straight segment of a path is timed, in its own fraction `s` (0 at its start, 1 at
/// its end): every joint moves in proportion, so the joint nearest its limit sets the pace.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Segment {
    /// s.
    duration: f64,
    /// The largest ds/dt the velocity limits allow.
    speed: f64,
    /// The largest d²s/dt² the acceleration limits allow (`None`: no acceleration limit).
    accel: Option<f64>,
    /// Time spent speeding up (and slowing down), s.
    ramp: f64,
}

impl Segment {
    fn new(from: &[f64], to: &[f64], velocity: &[f64], acceleration: Option<&[f64]>) -> Segment {
        let rate = |limits: &[f64]| -> f64 {
            from.iter().zip(to).zip(limits).map(|((a, b), l)| l / (b - a).abs()).fold(f64::INFINITY, f64::min)
        };
        let speed = rate(velocity);
        if !speed.is_finite() {
            // A segment of zero length.
            return Segment { duration: 0.0, speed, accel: None, ramp: 0.0 };
        }
        match acceleration.map(rate) {
            None => Segment { duration: 1.0 / speed, speed, accel: None, ramp: 0.0 },
            Some(a) if speed * speed / a >= 1.0 => {
                // Too short to reach the speed limit: accelerate half-way, then brake.
                let ramp = (1.0 / a).sqrt();
                Segment { duration: 2.0 * ramp, speed, accel: Some(a), ramp }
            }
            Some(a) => {
                let ramp = speed / a;
                Segment { duration: 1.0 / speed + ramp, speed, accel: Some(a), ramp }
            }
        }
    }

    /// The fraction of the segment done `t` s after its start.
    fn fraction(&self, t: f64) -> f64 {
        if t >= self.duration {
            return 1.0;
        }
        let Some(a) = self.accel else { return t * self.speed };
        if t < self.ramp {
            0.5 * a * t * t
        } else if t <= self.duration - self.ramp {
            0.5 * a * self.ramp * self.ramp + self.speed * (t - self.ramp)
        } else {
            let left = self.duration - t;
            1.0 - 0.5 * a * left * left
        }
    }
}

/// Timestamps (s) for the waypoints of `path` starting at t = 0, each straight segment from
/// rest to rest within the joint velocity limits (rad/s) and, when given, the acceleration
/// limits (rad/s²): a trapezoidal speed profile along the segment (a triangular one when the
/// segment is too short to reach the speed limit), as a time-parameterised straight segment
/// of a MoveIt trajectory. Without acceleration limits every segment is crossed at the speed
/// limit throughout, as [`time_parameterize`].
pub fn time_parameterize_limited(path: &[Vec<f64>], velocity: &[f64], acceleration: Option<&[f64]>) -> Vec<f64> {
    let mut t = vec![0.0; path.len()];
    for i in 1..path.len() {
        t[i] = t[i - 1] + Segment::new(&path[i - 1], &path[i], velocity, acceleration).duration;
    }
    t
}

/// The point of `path` the joints reach `seconds` after its start, timed as
/// [`time_parameterize_limited`] times it (the last point once the path is done).
pub fn point_at(path: &[Vec<f64>], velocity: &[f64], acceleration: Option<&[f64]>, seconds: f64) -> Vec<f64> {
    if acceleration.is_none() {
        let t = time_parameterize(path, velocity);
        for i in 1..path.len() {
            if t[i] >= seconds {
                let span = t[i] - t[i - 1];
                let f = if span > 0.0 { (seconds - t[i - 1]) / span } else { 1.0 };
                return path[i - 1].iter().zip(&path[i]).map(|(a, b)| a + (b - a) * f).collect();
            }
        }
        return path.last().expect("a path has points").clone();
    }
    let mut start = 0.0;
    for w in path.windows(2) {
        let seg = Segment::new(&w[0], &w[1], velocity, acceleration);
        if start + seg.duration > seconds {
            let f = seg.fraction(seconds - start);
            return w[0].iter().zip(&w[1]).map(|(a, b)| a + (b - a) * f).collect();
        }
        start += seg.duration;
    }
    path.last().expect("a path has points").clone()
}

#[cfg(test)]
mod timing_tests {
    use super::*;

    #[test]
    fn a_long_segment_speeds_up_cruises_and_slows_down_within_its_limits() {
        // Joint 0 moves 2 rad at ≤ 1 rad/s and ≤ 2 rad/s² (it sets the pace); joint 1 moves 1 rad.
        let path = vec![vec![0.0, 0.0], vec![2.0, 1.0]];
        let (v, a) = ([1.0, 1.0], [2.0, 2.0]);
        let t = time_parameterize_limited(&path, &v, Some(&a));
        // 0.5 s to reach 1 rad/s (0.25 rad), 1.5 s at it, 0.5 s to stop: 2.5 s.
        assert!((t[1] - 2.5).abs() < 1e-12, "{t:?}");
        assert_eq!(point_at(&path, &v, Some(&a), 0.0), vec![0.0, 0.0]);
        let q = point_at(&path, &v, Some(&a), 0.5);
        assert!((q[0] - 0.25).abs() < 1e-12 && (q[1] - 0.125).abs() < 1e-12, "{q:?}");
        assert_eq!(point_at(&path, &v, Some(&a), 2.5), vec![2.0, 1.0]);
        // Sampled finely, no joint exceeds its limits.
        let dt = 1e-3;
        let q: Vec<Vec<f64>> = (0..=2600).map(|k| point_at(&path, &v, Some(&a), k as f64 * dt)).collect();
        for k in 1..q.len() - 1 {
            for j in 0..2 {
                let speed = (q[k + 1][j] - q[k][j]) / dt;
                let accel = (q[k + 1][j] - 2.0 * q[k][j] + q[k - 1][j]) / (dt * dt);
                assert!(speed.abs() <= v[j] + 1e-9, "joint {j} at {k}: {speed} rad/s");
                assert!(accel.abs() <= a[j] + 1e-6, "joint {j} at {k}: {accel} rad/s²");
            }
        }
    }

    #[test]
    fn a_short_segment_never_reaches_the_speed_limit() {
        // 0.1 rad at ≤ 1 rad/s, ≤ 2 rad/s²: half-way in sqrt(0.05) s, at 2·sqrt(0.05) rad/s.
        let path = vec![vec![0.0], vec![0.1]];
        let t = time_parameterize_limited(&path, &[1.0], Some(&[2.0]));
        assert!((t[1] - 2.0 * 0.05f64.sqrt()).abs() < 1e-12, "{t:?}");
        let mid = point_at(&path, &[1.0], Some(&[2.0]), 0.05f64.sqrt());
        assert!((mid[0] - 0.05).abs() < 1e-12, "{mid:?}");
    }

    #[test]
    fn without_acceleration_limits_it_is_the_velocity_timing() {
        let path = vec![vec![0.0, 0.0], vec![1.0, -0.5], vec![1.0, 0.5], vec![1.0, 0.5]];
        let v = [0.5, 2.0];
        assert_eq!(time_parameterize_limited(&path, &v, None), time_parameterize(&path, &v));
        let q = point_at(&path, &v, None, 1.0);
        assert!((q[0] - 0.5).abs() < 1e-12 && (q[1] + 0.25).abs() < 1e-12, "{q:?}");
        assert_eq!(point_at(&path, &v, None, 100.0), vec![1.0, 0.5]);
    }
}
