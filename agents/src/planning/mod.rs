//! Joint-space motion planning: RRT and RRT-Connect with OMPL's parameters, path
//! simplification and time parameterisation, generic over the robot and the collision check.
//!
//! - [`StateValidity`]: a configuration → valid? check (any number of joints).
//! - [`JointSpace`]: the box of joint limits; distances are Euclidean in joint space, and the
//!   *extent* is the length of the box's diagonal (OMPL's `getMaximumExtent`).
//! - [`PlannerConfig`]: range (max extension per step, default 0.2 × extent), goal bias,
//!   validity-checking resolution (a fraction of the extent, default 0.01), time limit, iteration
//!   cap, seed. Same seed, same path.
//! - [`rrt`] and [`rrt_connect`]: return [`PlanOutcome::Solved`] with a path that starts and ends
//!   exactly at the start and goal, or [`PlanOutcome::NoSolution`] with the reason; an invalid
//!   start or goal is a [`PlanError`] naming which.
//! - [`simplify`]: shortcutting and smoothing (the job of OMPL's `simplifySolution`).
//! - [`time_parameterize`]: timestamps for a path under the joints' velocity limits;
//!   [`time_parameterize_limited`] and [`point_at`] with acceleration limits too.
//! - [`controller`]: RRT (workspace) and RRT-Connect (joint space) as arm controllers of the task
//!   environments (the paper's baselines in arm rollouts).
//! - [`chain`]: the analytic chain-of-spheres-against-boxes problem (checker 1); checker 2 is
//!   [`virl_scenes::collision::ArmCollisionChecker`] (the scene's arm in Rapier).

pub mod chain;
pub mod controller;
mod rrt;
mod simplify;

use std::cell::Cell;
use std::time::Duration;

use serde::Serialize;

pub use rrt::{Sampler, rrt, rrt_connect, rrt_connect_sampled};
pub use simplify::{point_at, simplify, time_parameterize, time_parameterize_limited};

/// Whether a joint configuration is valid (collision-free, within any extra constraints).
pub trait StateValidity {
    /// Number of joints.
    fn dof(&self) -> usize;
    /// Whether `q` is valid.
    fn is_valid(&self, q: &[f64]) -> bool;
}

/// The joint space: a box of limits.
#[derive(Clone, Debug, PartialEq)]
pub struct JointSpace {
    /// Lower limits, rad.
    pub low: Vec<f64>,
    /// Upper limits, rad.
    pub high: Vec<f64>,
}

impl JointSpace {
    /// A joint space from limits; every `low[i] < high[i]`, both finite.
    pub fn new(low: Vec<f64>, high: Vec<f64>) -> Result<JointSpace, PlanError> {
        if low.len() != high.len() || low.is_empty() {
            return Err(PlanError::BadSpace(format!("{} lower and {} upper limits", low.len(), high.len())));
        }
        for (i, (l, h)) in low.iter().zip(&high).enumerate() {
            if !(l.is_finite() && h.is_finite() && l < h) {
                return Err(PlanError::BadSpace(format!("joint {i}: limits [{l}, {h}]")));
            }
        }
        Ok(JointSpace { low, high })
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.low.len()
    }

    /// Length of the diagonal of the limit box, rad.
    pub fn extent(&self) -> f64 {
        self.low.iter().zip(&self.high).map(|(l, h)| (h - l) * (h - l)).sum::<f64>().sqrt()
    }

    /// Whether `q` lies within the limits.
    pub fn contains(&self, q: &[f64]) -> bool {
        q.len() == self.dof() && q.iter().zip(self.low.iter().zip(&self.high)).all(|(v, (l, h))| *v >= *l && *v <= *h)
    }
}

/// Euclidean joint-space distance.
pub fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt()
}

/// Sum of segment lengths of a path, rad.
pub fn path_length(path: &[Vec<f64>]) -> f64 {
    path.windows(2).map(|w| distance(&w[0], &w[1])).sum()
}

/// Planner settings, named as in OMPL.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlannerConfig {
    /// Longest extension per step, rad (`None`: 0.2 × extent, OMPL's default).
    pub range: Option<f64>,
    /// Probability of sampling the goal (RRT only), 0..1.
    pub goal_bias: f64,
    /// Validity-checking resolution as a fraction of the extent (OMPL default 0.01).
    pub resolution: f64,
    /// Wall-clock limit.
    #[serde(serialize_with = "ser_duration")]
    pub time_limit: Duration,
    /// Iteration cap (an iteration is one sample).
    pub max_iterations: usize,
    /// RNG seed.
    pub seed: u64,
}

fn ser_duration<S: serde::Serializer>(d: &Duration, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_f64(d.as_secs_f64())
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            range: None,
            goal_bias: 0.05,
            resolution: 0.01,
            time_limit: Duration::from_secs(10),
            max_iterations: 1_000_000,
            seed: 1,
        }
    }
}

/// Why planning stopped without a path.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The time limit passed.
    TimeLimit,
    /// The iteration cap was reached.
    IterationLimit,
}

/// Counters of one planning query.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct PlanStats {
    /// Samples drawn.
    pub iterations: usize,
    /// Nodes in the tree(s).
    pub nodes: usize,
    /// State-validity checks made.
    pub checks: usize,
    /// Planning wall time, s.
    pub seconds: f64,
}

/// The result of a planning query.
#[derive(Clone, Debug, PartialEq)]
pub enum PlanOutcome {
    /// A path from start to goal (both included, exactly).
    Solved {
        /// Waypoints.
        path: Vec<Vec<f64>>,
        /// Counters.
        stats: PlanStats,
    },
    /// No path within the limits.
    NoSolution {
        /// Why it stopped.
        reason: StopReason,
        /// Counters.
        stats: PlanStats,
    },
}

impl PlanOutcome {
    /// The counters.
    pub fn stats(&self) -> &PlanStats {
        match self {
            PlanOutcome::Solved { stats, .. } | PlanOutcome::NoSolution { stats, .. } => stats,
        }
    }

    /// The path, if solved.
    pub fn path(&self) -> Option<&[Vec<f64>]> {
        match self {
            PlanOutcome::Solved { path, .. } => Some(path),
            PlanOutcome::NoSolution { .. } => None,
        }
    }
}

/// Errors in a planning query.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PlanError {
    /// The start configuration is outside the limits or invalid.
    #[error("the start configuration {q:?} is {why}")]
    InvalidStart {
        /// The configuration.
        q: Vec<f64>,
        /// What is wrong.
        why: &'static str,
    },
    /// The goal configuration is outside the limits or invalid.
    #[error("the goal configuration {q:?} is {why}")]
    InvalidGoal {
        /// The configuration.
        q: Vec<f64>,
        /// What is wrong.
        why: &'static str,
    },
    /// Bad joint limits.
    #[error("bad joint space: {0}")]
    BadSpace(String),
    /// Bad settings.
    #[error("bad planner settings: {0}")]
    BadConfig(String),
}

/// A [`StateValidity`] wrapper that counts calls.
pub struct Counted<'a, C: StateValidity + ?Sized> {
    inner: &'a C,
    count: Cell<usize>,
}

impl<'a, C: StateValidity + ?Sized> Counted<'a, C> {
    /// Wraps a checker.
    pub fn new(inner: &'a C) -> Self {
        Counted { inner, count: Cell::new(0) }
    }

    /// Calls so far.
    pub fn count(&self) -> usize {
        self.count.get()
    }
}

impl<C: StateValidity + ?Sized> StateValidity for Counted<'_, C> {
    fn dof(&self) -> usize {
        self.inner.dof()
    }
    fn is_valid(&self, q: &[f64]) -> bool {
        self.count.set(self.count.get() + 1);
        self.inner.is_valid(q)
    }
}

/// Number of segments a motion of length `d` is checked in (OMPL's `validSegmentCount`).
pub fn segment_count(d: f64, step: f64) -> usize {
    ((d / step).ceil().min(MAX_SEGMENTS as f64) as usize).max(1)
}

/// The finest resolution a planner accepts, as a fraction of the extent: a motion across the
/// whole space is then checked in at most a million states.
pub const MIN_RESOLUTION: f64 = 1e-6;
/// Most states checked along one motion.
pub const MAX_SEGMENTS: usize = 10_000_000;

/// Checks the motion `a → b` at resolution `step` (rad), as OMPL's discrete motion validator:
/// `a` is assumed valid; `b` is checked first, then the interior states in bisection order.
pub fn motion_valid(checker: &(impl StateValidity + ?Sized), a: &[f64], b: &[f64], step: f64) -> bool {
    motion_valid_before(checker, a, b, step, None)
}

/// [`motion_valid`] that gives up (returns false: the motion is not known to be valid) once
/// `deadline` passes, checked every 256 states, so a fine resolution cannot outlast a planner's
/// time limit.
pub fn motion_valid_before(
    checker: &(impl StateValidity + ?Sized),
    a: &[f64],
    b: &[f64],
    step: f64,
    deadline: Option<std::time::Instant>,
) -> bool {
    if !checker.is_valid(b) {
        return false;
    }
    let n = segment_count(distance(a, b), step);
    if n < 2 {
        return true;
    }
    let mut q = vec![0.0; a.len()];
    let mut queue = std::collections::VecDeque::new();
    queue.push_back((1usize, n - 1));
    let mut checked = 0usize;
    while let Some((lo, hi)) = queue.pop_front() {
        checked += 1;
        if checked.is_multiple_of(256) && deadline.is_some_and(|d| std::time::Instant::now() >= d) {
            return false;
        }
        let mid = (lo + hi) / 2;
        let t = mid as f64 / n as f64;
        for i in 0..a.len() {
            q[i] = a[i] + (b[i] - a[i]) * t;
        }
        if !checker.is_valid(&q) {
            return false;
        }
        if lo < mid {
            queue.push_back((lo, mid - 1));
        }
        if mid < hi {
            queue.push_back((mid + 1, hi));
        }
    }
    true
}

/// Checks a whole path at resolution `step`: every waypoint and every segment.
pub fn path_valid(checker: &(impl StateValidity + ?Sized), path: &[Vec<f64>], step: f64) -> bool {
    !path.is_empty() && checker.is_valid(&path[0]) && path.windows(2).all(|w| motion_valid(checker, &w[0], &w[1], step))
}

/// Checker 2: the scene's arm against its fixtures and its own links (Rapier queries).
impl StateValidity for virl_scenes::collision::ArmCollisionChecker {
    fn dof(&self) -> usize {
        self.robot().dof()
    }
    fn is_valid(&self, q: &[f64]) -> bool {
        self.is_free(q)
    }
}

/// The joint space of a robot (its position limits).
pub fn robot_joint_space(robot: &virl_robots::Robot) -> Result<JointSpace, PlanError> {
    let limits = robot.limits();
    JointSpace::new(limits.iter().map(|l| l.lower).collect(), limits.iter().map(|l| l.upper).collect())
}
