//! RRT (LaValle 1998) and RRT-Connect (Kuffner & LaValle 2000), following OMPL's
//! `geometric::RRT` and `geometric::RRTConnect`.

use std::time::Instant;

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use super::{
    Counted, JointSpace, PlanError, PlanOutcome, PlanStats, PlannerConfig, StateValidity, StopReason, distance,
    motion_valid_before,
};

struct Tree {
    nodes: Vec<Vec<f64>>,
    parents: Vec<usize>,
}

impl Tree {
    fn new(root: Vec<f64>) -> Tree {
        Tree { nodes: vec![root], parents: vec![usize::MAX] }
    }

    fn nearest(&self, q: &[f64]) -> usize {
        let mut best = (0, f64::INFINITY);
        for (i, n) in self.nodes.iter().enumerate() {
            let d: f64 = n.iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum();
            if d < best.1 {
                best = (i, d);
            }
        }
        best.0
    }

    fn add(&mut self, q: Vec<f64>, parent: usize) -> usize {
        self.nodes.push(q);
        self.parents.push(parent);
        self.nodes.len() - 1
    }

    /// Root → node.
    fn path_to(&self, mut i: usize) -> Vec<Vec<f64>> {
        let mut out = Vec::new();
        while i != usize::MAX {
            out.push(self.nodes[i].clone());
            i = self.parents[i];
        }
        out.reverse();
        out
    }
}

struct Setup<'a, C: StateValidity + ?Sized> {
    space: &'a JointSpace,
    checker: Counted<'a, C>,
    range: f64,
    step: f64,
    start_time: Instant,
    cfg: &'a PlannerConfig,
    rng: StdRng,
    sampler: Option<&'a Sampler<'a>>,
}

/// A state sampler in place of the uniform one: a state drawn with the planner's generator,
/// or `None` when this draw gave none (a constraint sampler whose IK missed).
pub type Sampler<'a> = dyn Fn(&mut StdRng) -> Option<Vec<f64>> + 'a;

/// Draws a constraint sampler may take before the planner samples uniformly once instead.
const SAMPLER_TRIES: usize = 10;

fn prepare<'a, C: StateValidity + ?Sized>(
    space: &'a JointSpace,
    checker: &'a C,
    start: &[f64],
    goal: &[f64],
    cfg: &'a PlannerConfig,
) -> Result<Setup<'a, C>, PlanError> {
    let n = space.dof();
    if checker.dof() != n {
        return Err(PlanError::BadConfig(format!("the checker has {} joints, the space {n}", checker.dof())));
    }
    if !(cfg.resolution >= super::MIN_RESOLUTION && cfg.resolution <= 1.0) {
        return Err(PlanError::BadConfig(format!(
            "resolution {:?} must be in [{}, 1]",
            cfg.resolution,
            super::MIN_RESOLUTION
        )));
    }
    if !(0.0..=1.0).contains(&cfg.goal_bias) {
        return Err(PlanError::BadConfig(format!("goal bias {} must be in [0, 1]", cfg.goal_bias)));
    }
    if let Some(r) = cfg.range
        && !(r.is_finite() && r > 0.0)
    {
        return Err(PlanError::BadConfig(format!("range {r} must be > 0")));
    }
    let finite = |q: &[f64]| q.len() == n && q.iter().all(|v| v.is_finite());
    if !finite(start) {
        return Err(PlanError::InvalidStart {
            q: start.to_vec(),
            why: "not a finite configuration of the right length",
        });
    }
    if !finite(goal) {
        return Err(PlanError::InvalidGoal { q: goal.to_vec(), why: "not a finite configuration of the right length" });
    }
    if !space.contains(start) {
        return Err(PlanError::InvalidStart { q: start.to_vec(), why: "outside the joint limits" });
    }
    if !space.contains(goal) {
        return Err(PlanError::InvalidGoal { q: goal.to_vec(), why: "outside the joint limits" });
    }
    let checker = Counted::new(checker);
    if !checker.is_valid(start) {
        return Err(PlanError::InvalidStart { q: start.to_vec(), why: "in collision (invalid)" });
    }
    if !checker.is_valid(goal) {
        return Err(PlanError::InvalidGoal { q: goal.to_vec(), why: "in collision (invalid)" });
    }
    let extent = space.extent();
    Ok(Setup {
        space,
        checker,
        range: cfg.range.unwrap_or(0.2 * extent),
        step: cfg.resolution * extent,
        start_time: Instant::now(),
        cfg,
        rng: StdRng::seed_from_u64(cfg.seed),
        sampler: None,
    })
}

impl<C: StateValidity + ?Sized> Setup<'_, C> {
    fn sample(&mut self) -> Vec<f64> {
        if let Some(sampler) = self.sampler {
            for _ in 0..SAMPLER_TRIES {
                if let Some(q) =
                    sampler(&mut self.rng).filter(|q| q.len() == self.space.dof() && self.space.contains(q))
                {
                    return q;
                }
            }
        }
        self.space.low.iter().zip(&self.space.high).map(|(l, h)| self.rng.random_range(*l..=*h)).collect()
    }

    /// `from` moved towards `to` by at most `range`.
    fn steer(&self, from: &[f64], to: &[f64]) -> Vec<f64> {
        let d = distance(from, to);
        if d <= self.range {
            to.to_vec()
        } else {
            let t = self.range / d;
            from.iter().zip(to).map(|(a, b)| a + (b - a) * t).collect()
        }
    }

    /// The motion check, giving up at the time limit (the next budget check then stops).
    fn motion_valid(&self, a: &[f64], b: &[f64]) -> bool {
        motion_valid_before(&self.checker, a, b, self.step, self.start_time.checked_add(self.cfg.time_limit))
    }

    fn out_of_budget(&self, iterations: usize) -> Option<StopReason> {
        if iterations >= self.cfg.max_iterations {
            Some(StopReason::IterationLimit)
        } else if iterations.is_multiple_of(16) && self.start_time.elapsed() >= self.cfg.time_limit {
            Some(StopReason::TimeLimit)
        } else {
            None
        }
    }

    fn stats(&self, iterations: usize, nodes: usize) -> PlanStats {
        PlanStats { iterations, nodes, checks: self.checker.count(), seconds: self.start_time.elapsed().as_secs_f64() }
    }
}

/// RRT: grow one tree from the start, sampling the goal with probability `goal_bias`; solved
/// when the goal itself is added.
pub fn rrt(
    space: &JointSpace,
    checker: &(impl StateValidity + ?Sized),
    start: &[f64],
    goal: &[f64],
    cfg: &PlannerConfig,
) -> Result<PlanOutcome, PlanError> {
    let mut s = prepare(space, checker, start, goal, cfg)?;
    let mut tree = Tree::new(start.to_vec());
    if start == goal {
        return Ok(PlanOutcome::Solved { path: vec![start.to_vec(), goal.to_vec()], stats: s.stats(0, 1) });
    }
    let mut iterations = 0;
    loop {
        if let Some(reason) = s.out_of_budget(iterations) {
            return Ok(PlanOutcome::NoSolution { reason, stats: s.stats(iterations, tree.nodes.len()) });
        }
        iterations += 1;
        let target = if s.rng.random::<f64>() < s.cfg.goal_bias { goal.to_vec() } else { s.sample() };
        let near = tree.nearest(&target);
        let new = s.steer(&tree.nodes[near], &target);
        if s.motion_valid(&tree.nodes[near], &new) {
            let reached = new == goal;
            let id = tree.add(new, near);
            if reached {
                let path = tree.path_to(id);
                return Ok(PlanOutcome::Solved { path, stats: s.stats(iterations, tree.nodes.len()) });
            }
        }
    }
}

#[derive(PartialEq)]
enum Grow {
    Trapped,
    Advanced,
    Reached,
}

/// One extension of `tree` towards `target` (at most `range`).
fn grow<C: StateValidity + ?Sized>(s: &Setup<'_, C>, tree: &mut Tree, target: &[f64]) -> (Grow, usize) {
    let near = tree.nearest(target);
    let d = distance(&tree.nodes[near], target);
    let new = s.steer(&tree.nodes[near], target);
    if !s.motion_valid(&tree.nodes[near], &new) {
        return (Grow::Trapped, near);
    }
    let id = tree.add(new, near);
    (if d <= s.range { Grow::Reached } else { Grow::Advanced }, id)
}

/// RRT-Connect: two trees, from the start and from the goal; each iteration extends one tree
/// towards a sample, then the other greedily towards the new node until it connects or is trapped.
pub fn rrt_connect(
    space: &JointSpace,
    checker: &(impl StateValidity + ?Sized),
    start: &[f64],
    goal: &[f64],
    cfg: &PlannerConfig,
) -> Result<PlanOutcome, PlanError> {
    rrt_connect_sampled(space, checker, start, goal, cfg, None)
}

/// [`rrt_connect`] drawing its samples from `sampler` when given (as MoveIt's constraint
/// samplers draw states that satisfy a path constraint, through the IK), uniformly otherwise.
pub fn rrt_connect_sampled(
    space: &JointSpace,
    checker: &(impl StateValidity + ?Sized),
    start: &[f64],
    goal: &[f64],
    cfg: &PlannerConfig,
    sampler: Option<&Sampler<'_>>,
) -> Result<PlanOutcome, PlanError> {
    let mut s = prepare(space, checker, start, goal, cfg)?;
    s.sampler = sampler;
    let mut trees = [Tree::new(start.to_vec()), Tree::new(goal.to_vec())];
    if start == goal {
        return Ok(PlanOutcome::Solved { path: vec![start.to_vec(), goal.to_vec()], stats: s.stats(0, 2) });
    }
    let mut iterations = 0;
    let mut a = 0usize;
    loop {
        let nodes = trees[0].nodes.len() + trees[1].nodes.len();
        if let Some(reason) = s.out_of_budget(iterations) {
            return Ok(PlanOutcome::NoSolution { reason, stats: s.stats(iterations, nodes) });
        }
        iterations += 1;
        let sample = s.sample();
        let b = 1 - a;
        let (g, added) = grow(&s, &mut trees[a], &sample);
        if g != Grow::Trapped {
            let target = trees[a].nodes[added].clone();
            loop {
                let (gc, other) = grow(&s, &mut trees[b], &target);
                match gc {
                    Grow::Advanced => continue,
                    Grow::Trapped => break,
                    Grow::Reached => {
                        // trees[a] ends at `added`, trees[b] at `other` (the same state).
                        let mut pa = trees[a].path_to(added);
                        let mut pb = trees[b].path_to(other);
                        pb.pop();
                        pb.reverse();
                        pa.extend(pb);
                        let mut path = pa;
                        if a == 1 {
                            path.reverse();
                        }
                        let nodes = trees[0].nodes.len() + trees[1].nodes.len();
                        // The ends are the exact start and goal states.
                        debug_assert!(path.first().map(|p| p.as_slice()) == Some(start));
                        return Ok(PlanOutcome::Solved { path, stats: s.stats(iterations, nodes) });
                    }
                }
            }
        }
        a = b;
    }
}
