//! MAP-BIRL (Choi & Kim 2011), the paper's Bayesian IRL baseline, on a discretised MDP.
//!
//! - **States**: a grid over the perceived state. The end effector falls in one of
//!   `ee_bins` cells spanning the training demonstrations' hand positions (1st to 99th
//!   percentile per axis, clamped beyond); the object of interest is binned relative to the
//!   end effector, per axis in `2 k + 1` bins at the symmetric `relative_edges` (a cell of its
//!   own when there is none); then the label (unknown and the task's two classes) and, with
//!   `held`, the Markov extra (whether the hand holds an object).
//! - **Actions**: the 27 classes of LBA (per axis −, 0, + beyond the 5 mm dead band). Acting,
//!   a class is the mean perceived action of the training demonstrations in that class.
//! - **Transitions**: estimated by sampling the hand-mode environment, counting (cell, class,
//!   next cell). The sampler replays each training episode's scene (its settings and seed) and
//!   follows the demonstrator's perceived, calibrated hand path (frames without a perceived
//!   hand interpolated linearly), with exploratory detours: with probability `explore` per step
//!   it takes a random class for 1 to `detour_max` steps, then steers back to the path (at most
//!   `track_max` per axis and step). A state's action set is
//!   the classes sampled there; a state with none is absorbing.
//! - **Likelihood**: Boltzmann-rational, P(a | s) ∝ exp(α Q*(s, a)), over the perceived
//!   (state, action class) pairs of the training demonstrations whose class was sampled in
//!   their cell; the prior is Gaussian, R(s) ~ N(0, σ²), on a reward per state.
//! - **MAP**: gradient ascent (Adam) on the log posterior. The gradient of Q* is that of the
//!   optimal policy's value, ∂Q*(s, a)/∂R = e_s + γ P(·|s, a) (I − γ P_π*)⁻¹, computed by
//!   propagating the demonstrations' weights through the optimal policy's transitions.
//! - **Policy**: value iteration on the MAP reward; greedy. A perceived state in a cell the
//!   MDP never saw takes the class of the nearest known cell (end-effector cells, L1) with the
//!   same relative object cell, label and `held`; else the training actions' majority class.
//!
//! The environment's reward and success are never used; the reward iterate kept is the one
//! with the best agreement with the perceived actions of validation episodes of the training
//! folder.

use std::collections::{BTreeMap, HashMap};

use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use virl_env::demos::{DEMO_HORIZON, Demonstration};
use virl_env::{Env, Observation, TaskConfig, TaskEnv};
use virl_scenes::{EffectorMode, SceneKind, SceneSpec};

use super::bc::{Baselines, Extras, Pairs, STATE_DIM, StatePolicy, merge, observation_features};
use super::lba::{DEADBAND, action_class};
use crate::{Error, Result};

/// Action classes.
pub const CLASSES: usize = 27;

/// What MAP-BIRL's reward is a function of.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardOn {
    /// R(s), a reward per grid cell.
    State,
    /// R(s, a), a reward per grid cell and action class.
    StateClass,
}

/// MAP-BIRL's settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BirlConfig {
    /// End-effector cells per axis.
    pub ee_bins: [usize; 3],
    /// The relative object's bin edges per axis, m, increasing and positive (mirrored about 0).
    pub relative_edges: Vec<f64>,
    /// The Markov extra: whether the hand holds an object is part of the state.
    pub held: bool,
    /// What the reward is a function of.
    pub reward: RewardOn,
    /// Discount.
    pub gamma: f64,
    /// Boltzmann rationality α of the likelihood.
    pub alpha: f64,
    /// The Gaussian prior's σ on each state's reward.
    pub prior_sigma: f64,
    /// Adam's step on the reward.
    pub learning_rate: f64,
    /// Gradient steps.
    pub iterations: usize,
    /// Steps between validations (candidate rewards).
    pub validate_every: usize,
    /// Share of episodes held out for validation.
    pub validation: f64,
    /// Sampling passes over each training episode's scene (the first follows the path exactly).
    pub passes: usize,
    /// Probability per step of starting an exploratory detour.
    pub explore: f64,
    /// Longest detour, steps.
    pub detour_max: usize,
    /// Largest step back towards the demonstrator's perceived path per axis, m.
    pub track_max: f64,
    /// Move the perceived hand to the grasp point before learning (as behaviour cloning does).
    pub calibrate: bool,
}

impl Default for BirlConfig {
    fn default() -> Self {
        BirlConfig {
            ee_bins: [6, 6, 4],
            relative_edges: vec![0.015, 0.05, 0.15],
            held: true,
            reward: RewardOn::StateClass,
            gamma: 0.9,
            alpha: 5.0,
            prior_sigma: 1.0,
            learning_rate: 0.1,
            iterations: 100,
            validate_every: 5,
            validation: 0.15,
            passes: 8,
            explore: 0.3,
            detour_max: 5,
            track_max: 0.03,
            calibrate: true,
        }
    }
}

impl BirlConfig {
    /// Checks the settings; the error names the field.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &str, why: String| Err(Error::invalid(format!("birl config `{field}`"), why));
        if self.ee_bins.iter().any(|b| !(1..=64).contains(b)) {
            return bad("ee_bins", format!("{:?}: each in 1..=64", self.ee_bins));
        }
        let e = &self.relative_edges;
        if e.len() > 8 || e.iter().any(|v| !(v.is_finite() && *v > 0.0)) || e.windows(2).any(|w| w[0] >= w[1]) {
            return bad("relative_edges", format!("{e:?}: at most 8 positive, increasing, finite values"));
        }
        if !(self.gamma > 0.0 && self.gamma < 1.0) {
            return bad("gamma", format!("{}: must be in (0, 1)", self.gamma));
        }
        for (f, v) in [("alpha", self.alpha), ("prior_sigma", self.prior_sigma), ("learning_rate", self.learning_rate)]
        {
            if !(v.is_finite() && v > 0.0) {
                return bad(f, format!("{v}: must be finite and > 0"));
            }
        }
        if !(self.track_max.is_finite() && self.track_max > 0.0) {
            return bad("track_max", format!("{}: must be finite and > 0", self.track_max));
        }
        if !(0.0..=1.0).contains(&self.explore) {
            return bad("explore", format!("{}: must be in [0, 1]", self.explore));
        }
        if !(self.validation > 0.0 && self.validation < 1.0) {
            return bad("validation", format!("{}: must be in (0, 1)", self.validation));
        }
        for (f, v, hi) in [
            ("iterations", self.iterations, 100_000),
            ("validate_every", self.validate_every, 100_000),
            ("passes", self.passes, 1_000),
            ("detour_max", self.detour_max, 1_000),
        ] {
            if !(1..=hi).contains(&v) {
                return bad(f, format!("{v}: must be in 1..={hi}"));
            }
        }
        Ok(())
    }
}

/// The state grid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grid {
    /// The end-effector grid's low corner, m.
    pub lo: [f64; 3],
    /// Its high corner, m.
    pub hi: [f64; 3],
    /// Cells per axis.
    pub ee_bins: [usize; 3],
    /// The relative object's bin edges (mirrored), m.
    pub relative_edges: Vec<f64>,
    /// Whether `held` is part of the state.
    pub held: bool,
}

/// A cell of the grid, decoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
struct Cell {
    ee: [usize; 3],
    rel: usize,
    label: usize,
    held: usize,
}

impl Grid {
    fn rel_axis(&self) -> usize {
        2 * self.relative_edges.len() + 1
    }

    fn n_rel(&self) -> usize {
        self.rel_axis().pow(3) + 1
    }

    fn rel_bin(&self, d: f64) -> usize {
        let k = self.relative_edges.len();
        let m = self.relative_edges.iter().filter(|e| d.abs() >= **e).count();
        if d >= 0.0 { k + m } else { k - m }
    }

    fn ee_bin(&self, j: usize, v: f64) -> usize {
        let n = self.ee_bins[j];
        let span = (self.hi[j] - self.lo[j]).max(1e-9);
        (((v - self.lo[j]) / span * n as f64).floor().max(0.0) as usize).min(n - 1)
    }

    /// The cell of a policy input (the state features, then `held` when the grid has it).
    fn cell(&self, x: &[f64]) -> Cell {
        let ee = [0, 1, 2].map(|j| self.ee_bin(j, x[j]));
        let r = self.rel_axis();
        let rel = if x[6] > 0.5 {
            let b = [0, 1, 2].map(|j| self.rel_bin(x[3 + j] - x[j]));
            (b[0] * r + b[1]) * r + b[2]
        } else {
            r.pow(3)
        };
        let label = (0..3).max_by(|a, b| x[7 + a].total_cmp(&x[7 + b]).then(b.cmp(a))).unwrap_or(0);
        let held = usize::from(self.held && x.get(STATE_DIM).is_some_and(|h| *h > 0.5));
        Cell { ee, rel, label, held }
    }

    fn key(&self, c: Cell) -> u32 {
        let ee = (c.ee[0] * self.ee_bins[1] + c.ee[1]) * self.ee_bins[2] + c.ee[2];
        (((ee * self.n_rel() + c.rel) * 3 + c.label) * 2 + c.held) as u32
    }

    fn decode(&self, key: u32) -> Cell {
        let mut k = key as usize;
        let held = k % 2;
        k /= 2;
        let label = k % 3;
        k /= 3;
        let rel = k % self.n_rel();
        let mut ee = k / self.n_rel();
        let z = ee % self.ee_bins[2];
        ee /= self.ee_bins[2];
        let y = ee % self.ee_bins[1];
        let x = ee / self.ee_bins[1];
        Cell { ee: [x, y, z], rel, label, held }
    }

    fn extras(&self) -> Extras {
        Extras { held: self.held, ..Extras::default() }
    }

    /// The cell key of a policy input (the state features, then `held` when the grid has it).
    pub fn key_of(&self, x: &[f64]) -> u32 {
        self.key(self.cell(x))
    }
}

/// One sampled transition: (state key, action class, next state key).
type Sample = (u32, u8, u32);

/// The discretised MDP: states (sorted keys), and per state and class the successor
/// distribution (a class never sampled in a state stays in it).
struct Mdp {
    keys: Vec<u32>,
    index: HashMap<u32, usize>,
    succ: Vec<Vec<Vec<(usize, f64)>>>,
    /// Per state, bit c: class c was sampled there.
    sampled: Vec<u32>,
    /// Whether the reward is per (state, class) rather than per state.
    per_class: bool,
}

impl Mdp {
    fn new(samples: &[Sample], extra: impl IntoIterator<Item = u32>, per_class: bool) -> Mdp {
        let mut counts: BTreeMap<(u32, u8), BTreeMap<u32, u32>> = BTreeMap::new();
        let mut keys: Vec<u32> = extra.into_iter().collect();
        for &(s, a, n) in samples {
            *counts.entry((s, a)).or_default().entry(n).or_default() += 1;
            keys.push(s);
            keys.push(n);
        }
        keys.sort_unstable();
        keys.dedup();
        let index: HashMap<u32, usize> = keys.iter().enumerate().map(|(i, k)| (*k, i)).collect();
        let mut succ: Vec<Vec<Vec<(usize, f64)>>> = (0..keys.len()).map(|i| vec![vec![(i, 1.0)]; CLASSES]).collect();
        let mut sampled = vec![0u32; keys.len()];
        for ((s, a), next) in counts {
            let total: u32 = next.values().sum();
            let i = index[&s];
            succ[i][a as usize] = next.iter().map(|(n, c)| (index[n], *c as f64 / total as f64)).collect();
            sampled[i] |= 1 << a;
        }
        Mdp { keys, index, succ, sampled, per_class }
    }

    fn reward_index(&self, i: usize, a: usize) -> usize {
        if self.per_class { i * CLASSES + a } else { i }
    }

    fn q(&self, i: usize, a: usize, r: &[f64], v: &[f64], gamma: f64) -> f64 {
        r[self.reward_index(i, a)] + gamma * self.succ[i][a].iter().map(|(n, p)| p * v[*n]).sum::<f64>()
    }

    /// Value iteration from `v` (warm start) until the largest change is below `tol`.
    fn values(&self, r: &[f64], v: &mut Vec<f64>, gamma: f64, tol: f64) {
        for _ in 0..10_000 {
            let next: Vec<f64> = (0..self.keys.len())
                .into_par_iter()
                .map(|i| (0..CLASSES).map(|a| self.q(i, a, r, v, gamma)).fold(f64::NEG_INFINITY, f64::max))
                .collect();
            let change = next.iter().zip(v.iter()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            *v = next;
            if change < tol {
                break;
            }
        }
    }

    /// The greedy class of each state (the lowest on ties).
    fn greedy(&self, r: &[f64], v: &[f64], gamma: f64) -> Vec<usize> {
        (0..self.keys.len())
            .map(|i| {
                let q: Vec<f64> = (0..CLASSES).map(|a| self.q(i, a, r, v, gamma)).collect();
                (0..CLASSES).fold(0, |b, a| if q[a] > q[b] { a } else { b })
            })
            .collect()
    }
}

/// Per-class mean of actions, m (a class never seen: its signs times the median component size).
fn class_actions(actions: &[[f64; 3]]) -> [[f64; 3]; CLASSES] {
    let mut sum = [[0.0; 3]; CLASSES];
    let mut n = [0usize; CLASSES];
    for a in actions {
        let c = action_class(a, DEADBAND);
        n[c] += 1;
        for j in 0..3 {
            sum[c][j] += a[j];
        }
    }
    let mut sizes: Vec<f64> = actions.iter().flatten().map(|v| v.abs()).filter(|v| *v > DEADBAND).collect();
    sizes.sort_by(f64::total_cmp);
    let typical = sizes.get(sizes.len() / 2).copied().unwrap_or(2.0 * DEADBAND);
    std::array::from_fn(|c| {
        if n[c] > 0 {
            sum[c].map(|s| s / n[c] as f64)
        } else {
            let digits = [c / 9, (c / 3) % 3, c % 3];
            digits.map(|d| (d as f64 - 1.0) * typical)
        }
    })
}

fn percentile(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// The grid of training pairs' hand positions.
fn grid_of(train: &Pairs, cfg: &BirlConfig) -> Grid {
    let axis = |j: usize, q: f64| percentile(train.states.iter().map(|s| s[j]).collect(), q);
    Grid {
        lo: [0, 1, 2].map(|j| axis(j, 0.01)),
        hi: [0, 1, 2].map(|j| axis(j, 0.99)),
        ee_bins: cfg.ee_bins,
        relative_edges: cfg.relative_edges.clone(),
        held: cfg.held,
    }
}

/// The sampled transitions of one pass over one episode's scene (see the module's text).
fn sample_episode(
    demo: &Demonstration,
    grid: &Grid,
    actions: &[[f64; 3]; CLASSES],
    cfg: &BirlConfig,
    ee_offset: [f64; 3],
    explore: f64,
    seed: u64,
) -> Result<Vec<Sample>> {
    let kind = SceneKind::from_name(&demo.task)?;
    let mut spec = SceneSpec::defaults(kind);
    for (k, v) in &demo.spec {
        spec.set(k, *v, "the demonstration's scene")?;
    }
    // The perceived hand, calibrated; gaps interpolated linearly (held at the ends).
    let seen: Vec<(usize, [f64; 3])> =
        demo.steps.iter().enumerate().filter_map(|(f, s)| s.s.ee.map(|e| (f, e))).collect();
    if seen.is_empty() || demo.steps.len() < 2 {
        return Ok(Vec::new());
    }
    let path: Vec<[f64; 3]> = (0..demo.steps.len())
        .map(|f| {
            let after = seen.partition_point(|(g, _)| *g < f);
            let p = match (after.checked_sub(1).map(|i| seen[i]), seen.get(after).copied()) {
                (_, Some((g, e))) if g == f => e,
                (Some((a, pa)), Some((b, pb))) => {
                    let t = (f - a) as f64 / (b - a) as f64;
                    [0, 1, 2].map(|j| pa[j] + t * (pb[j] - pa[j]))
                }
                (Some((_, e)), None) | (None, Some((_, e))) => e,
                (None, None) => unreachable!("seen is not empty"),
            };
            [0, 1, 2].map(|j| p[j] + ee_offset[j])
        })
        .collect();
    let config = TaskConfig { horizon: DEMO_HORIZON.max(path.len()), ..TaskConfig::default() };
    let mut env = TaskEnv::new(spec, EffectorMode::Hand, config)?;
    let (mut obs, _) = env.reset(Some(demo.seed))?;
    let mut rng = StdRng::seed_from_u64(seed);
    let cell = |obs: &[f64]| -> Option<u32> {
        let f = observation_features(kind, obs)?;
        Some(grid.key(grid.cell(&grid.extras().input(
            &f,
            obs[Observation::HELD],
            1.0,
            &[0.0; super::bc::TRAY_DIM],
            &[0.0; 3],
        ))))
    };
    let mut out = Vec::with_capacity(path.len());
    let mut detour: Option<(usize, usize)> = None;
    for target in &path[1..] {
        if detour.is_none() && explore > 0.0 && rng.random_bool(explore) {
            detour = Some((rng.random_range(0..CLASSES), rng.random_range(1..=cfg.detour_max)));
        }
        let a = match detour {
            Some((c, left)) => {
                detour = (left > 1).then_some((c, left - 1));
                actions[c]
            }
            None => [0, 1, 2].map(|j| (target[j] - obs[j]).clamp(-cfg.track_max, cfg.track_max)),
        };
        let Some(s) = cell(&obs) else { break };
        let step = env.step(&a)?;
        let Some(n) = cell(&step.obs) else { break };
        out.push((s, action_class(&a, DEADBAND) as u8, n));
        obs = step.obs;
        if step.terminated || step.truncated {
            break;
        }
    }
    Ok(out)
}

/// Per (relative object cell, label, held): the known cells' end-effector cells and classes.
type Groups = BTreeMap<(usize, usize, usize), Vec<([usize; 3], u8)>>;

/// A MAP-BIRL policy: greedy on the MAP reward's values, per grid cell.
#[derive(Clone, Debug)]
pub struct BirlPolicy {
    grid: Grid,
    table: HashMap<u32, u8>,
    /// Per (relative object cell, label, held): the known cells' end-effector cells and classes.
    groups: Groups,
    actions: [[f64; 3]; CLASSES],
    majority: u8,
}

impl BirlPolicy {
    fn new(grid: Grid, table: Vec<(u32, u8)>, actions: [[f64; 3]; CLASSES], majority: u8) -> BirlPolicy {
        let mut groups: Groups = BTreeMap::new();
        for (k, c) in &table {
            let cell = grid.decode(*k);
            groups.entry((cell.rel, cell.label, cell.held)).or_default().push((cell.ee, *c));
        }
        BirlPolicy { table: table.into_iter().collect(), grid, groups, actions, majority }
    }

    /// The class the policy takes at an input.
    pub fn class(&self, x: &[f64]) -> usize {
        let cell = self.grid.cell(x);
        if let Some(c) = self.table.get(&self.grid.key(cell)) {
            return *c as usize;
        }
        let near = self.groups.get(&(cell.rel, cell.label, cell.held)).and_then(|v| {
            v.iter().min_by_key(|(ee, _)| (0..3).map(|j| ee[j].abs_diff(cell.ee[j])).sum::<usize>()).map(|(_, c)| *c)
        });
        near.unwrap_or(self.majority) as usize
    }

    /// The cells with a learned action.
    pub fn known_cells(&self) -> usize {
        self.table.len()
    }
}

impl StatePolicy for BirlPolicy {
    fn extras(&self) -> Extras {
        self.grid.extras()
    }

    fn act(&self, x: &[f64]) -> [f64; 3] {
        self.actions[self.class(x)]
    }
}

/// What a MAP-BIRL run measured.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BirlReport {
    /// Training and validation episodes.
    pub episodes: [usize; 2],
    /// Sampled transitions.
    pub samples: usize,
    /// States of the MDP, and those with at least one sampled class.
    pub states: [usize; 2],
    /// Share of the training pairs whose (cell, class) was sampled (the likelihood's pairs).
    pub coverage: f64,
    /// Log posterior per training pair, per gradient step.
    pub log_posterior: Vec<f64>,
    /// (step, agreement with the validation episodes' perceived actions).
    pub validation: Vec<(usize, f64)>,
    /// For scale: the same agreement of each cell's most demonstrated class (what the grid can
    /// express when the policy is read off the demonstrations cell by cell).
    pub cell_majority_agreement: f64,
    /// The step whose reward was kept.
    pub best_step: usize,
    /// Seconds sampling and optimising.
    pub sample_s: f64,
    /// Seconds of the optimisation.
    pub optimise_s: f64,
}

/// The file of a MAP-BIRL model (`birl.json`).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BirlFile {
    /// `virl-birl`.
    pub format: String,
    /// The task.
    pub task: String,
    /// The settings.
    pub config: BirlConfig,
    /// The grid.
    pub grid: Grid,
    /// The policy: (cell key, class) of every cell with a learned action, by key.
    pub policy: Vec<(u32, u8)>,
    /// The MAP reward of every state of the MDP: (cell key, its reward, or its reward per class
    /// with `reward: state_class`), by key.
    pub reward: Vec<(u32, Vec<f64>)>,
    /// Per-class action, m.
    pub class_actions: Vec<[f64; 3]>,
    /// The training actions' majority class (the fallback).
    pub majority_class: u8,
    /// The baselines' training statistics.
    pub baselines: Baselines,
    /// The hand-to-grasp-point calibration applied to the perceived end effector, m.
    pub ee_offset: [f64; 3],
    /// The seed.
    pub seed: u64,
    /// What the run measured.
    pub report: BirlReport,
}

impl BirlFile {
    /// The MAP reward at a policy input: its cell's reward (the largest over the classes with
    /// `reward: state_class`); `None` for a cell the MDP never saw.
    pub fn reward_at(&self) -> impl Fn(&[f64]) -> Option<f64> + '_ {
        let map: HashMap<u32, f64> =
            self.reward.iter().map(|(k, r)| (*k, r.iter().copied().fold(f64::NEG_INFINITY, f64::max))).collect();
        move |x: &[f64]| map.get(&self.grid.key_of(x)).copied()
    }
}

/// The format tag of [`BirlFile`].
pub const BIRL_FORMAT: &str = "virl-birl";

impl BirlFile {
    /// The policy it holds; an error when its parts do not fit together.
    pub fn policy(&self) -> std::result::Result<BirlPolicy, String> {
        if self.format != BIRL_FORMAT {
            return Err(format!("format `{}`, not `{BIRL_FORMAT}`", self.format));
        }
        let g = &self.grid;
        let cfg = BirlConfig { ee_bins: g.ee_bins, relative_edges: g.relative_edges.clone(), ..BirlConfig::default() };
        cfg.validate().map_err(|e| format!("grid: {e}"))?;
        if (0..3).any(|j| !(g.lo[j].is_finite() && g.hi[j].is_finite() && g.lo[j] <= g.hi[j])) {
            return Err("grid: lo and hi must be finite with lo ≤ hi".into());
        }
        let actions: [[f64; 3]; CLASSES] =
            self.class_actions.clone().try_into().map_err(|_| format!("class_actions: not {CLASSES} actions"))?;
        if actions.iter().flatten().any(|v| !v.is_finite()) {
            return Err("class_actions: not finite".into());
        }
        let max_key = (g.ee_bins.iter().product::<usize>() * g.n_rel() * 6) as u64;
        if let Some((k, c)) = self.policy.iter().find(|(k, c)| u64::from(*k) >= max_key || *c as usize >= CLASSES) {
            return Err(format!("policy: entry ({k}, {c}) outside the grid or the {CLASSES} classes"));
        }
        if self.majority_class as usize >= CLASSES {
            return Err(format!("majority_class {}: not one of the {CLASSES} classes", self.majority_class));
        }
        Ok(BirlPolicy::new(g.clone(), self.policy.clone(), actions, self.majority_class))
    }
}

/// A reward iterate kept: (validation agreement, step, policy table, reward).
type Candidate = (f64, usize, Vec<(u32, u8)>, Vec<f64>);

/// Tabular Adam on the reward.
struct Adam {
    m: Vec<f64>,
    v: Vec<f64>,
    t: i32,
}

impl Adam {
    fn step(&mut self, x: &mut [f64], grad: &[f64], lr: f64) {
        let (b1, b2, eps) = (0.9, 0.999, 1e-8);
        self.t += 1;
        for i in 0..x.len() {
            self.m[i] = b1 * self.m[i] + (1.0 - b1) * grad[i];
            self.v[i] = b2 * self.v[i] + (1.0 - b2) * grad[i] * grad[i];
            let m = self.m[i] / (1.0 - b1.powi(self.t));
            let v = self.v[i] / (1.0 - b2.powi(self.t));
            x[i] += lr * m / (v.sqrt() + eps);
        }
    }
}

/// The agreement of the policy's classes with the pairs' perceived action classes.
fn agreement_with(policy: &BirlPolicy, pairs: &Pairs) -> f64 {
    let extras = policy.extras();
    let same = (0..pairs.len())
        .filter(|&i| policy.class(&pairs.input(i, extras)) == action_class(&pairs.actions[i], DEADBAND))
        .count();
    same as f64 / pairs.len().max(1) as f64
}

/// Learns a MAP-BIRL policy from demonstrations (`pairs` are `demos`' pairs, in order, with
/// the perceived hand moved by `ee_offset`, the calibration).
/// `progress(stage, done, total)` is told of the sampling passes, then of the gradient steps.
pub fn train_birl(
    demos: &[Demonstration],
    pairs: &[Pairs],
    ee_offset: [f64; 3],
    cfg: &BirlConfig,
    seed: u64,
    mut progress: impl FnMut(&str, usize, usize),
) -> Result<(BirlPolicy, BirlFile)> {
    cfg.validate()?;
    if demos.len() != pairs.len() || demos.len() < 2 {
        return Err(Error::invalid(
            "demos",
            format!("{} episodes: MAP-BIRL needs at least 2 (training and validation)", demos.len()),
        ));
    }
    let task = demos[0].task.clone();
    let mut order: Vec<usize> = (0..demos.len()).collect();
    order.shuffle(&mut StdRng::seed_from_u64(seed));
    let n_val = ((demos.len() as f64 * cfg.validation).round() as usize).clamp(1, demos.len() - 1);
    let (val_idx, train_idx) = order.split_at(n_val);
    let mut train_idx = train_idx.to_vec();
    train_idx.sort_unstable();
    let train = merge(&train_idx.iter().map(|&i| pairs[i].clone()).collect::<Vec<_>>());
    let val = merge(&val_idx.iter().map(|&i| pairs[i].clone()).collect::<Vec<_>>());
    if train.len() < 2 || val.is_empty() {
        return Err(Error::invalid("demos", "no perceived (state, action) pairs to learn from"));
    }
    let grid = grid_of(&train, cfg);
    let actions = class_actions(&train.actions);
    let baselines = Baselines::of(&train_idx.iter().map(|&i| pairs[i].clone()).collect::<Vec<_>>());
    let majority = baselines.majority_class as u8;

    // Transitions, sampled in the training episodes' scenes; the jobs run in parallel and are
    // gathered in order (same seed, same samples, whatever the thread count).
    let started = std::time::Instant::now();
    let jobs: Vec<(usize, usize)> = train_idx
        .iter()
        .filter(|&&i| demos[i].source == "simulated")
        .flat_map(|&i| (0..cfg.passes).map(move |p| (i, p)))
        .collect();
    if jobs.is_empty() {
        return Err(Error::invalid("demos", "no simulated training episode, so no scene to sample transitions in"));
    }
    let done = std::sync::atomic::AtomicUsize::new(0);
    let mut samples: Vec<Sample> = Vec::new();
    for chunk in jobs.chunks(rayon::current_num_threads().max(1) * 4) {
        let part: Vec<Result<Vec<Sample>>> = chunk
            .par_iter()
            .map(|&(i, p)| {
                let explore = if p == 0 { 0.0 } else { cfg.explore };
                let s = sample_episode(&demos[i], &grid, &actions, cfg, ee_offset, explore, job_seed(seed, i, p));
                done.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                s
            })
            .collect();
        for s in part {
            samples.extend(s?);
        }
        progress("sampling", done.load(std::sync::atomic::Ordering::Relaxed), jobs.len());
        if virl_env::fsio::interrupted() {
            return Err(Error::invalid("birl", "interrupted"));
        }
    }
    let sample_s = started.elapsed().as_secs_f64();

    let extras = grid.extras();
    let demo_keys: Vec<u32> = (0..train.len()).map(|i| grid.key(grid.cell(&train.input(i, extras)))).collect();
    let mdp = Mdp::new(&samples, demo_keys.iter().copied(), cfg.reward == RewardOn::StateClass);
    let n = mdp.keys.len();
    // The likelihood's pairs: (state, class).
    let data: Vec<(usize, usize)> =
        demo_keys.iter().enumerate().map(|(i, k)| (mdp.index[k], action_class(&train.actions[i], DEADBAND))).collect();
    let coverage = data.iter().filter(|(s, c)| mdp.sampled[*s] >> c & 1 == 1).count() as f64 / data.len() as f64;
    // What the grid can express: each cell's most demonstrated class, on the validation pairs.
    let cell_majority = {
        let mut count: BTreeMap<u32, [usize; CLASSES]> = BTreeMap::new();
        for (key, (_, c)) in demo_keys.iter().zip(&data) {
            count.entry(*key).or_insert([0; CLASSES])[*c] += 1;
        }
        let table = count
            .iter()
            .map(|(k, c)| (*k, (0..CLASSES).max_by_key(|&j| (c[j], std::cmp::Reverse(j))).unwrap_or(13) as u8))
            .collect();
        agreement_with(&BirlPolicy::new(grid.clone(), table, actions, majority), &val)
    };

    let started = std::time::Instant::now();
    let (gamma, alpha) = (cfg.gamma, cfg.alpha);
    let tol = 1e-6;
    let n_reward = if mdp.per_class { n * CLASSES } else { n };
    let mut r = vec![0.0; n_reward];
    let mut v = vec![0.0; n];
    let mut adam = Adam { m: vec![0.0; n_reward], v: vec![0.0; n_reward], t: 0 };
    let (mut log_posterior, mut validation) = (Vec::new(), Vec::new());
    let mut best: Option<Candidate> = None;
    let table_of = |r: &[f64], v: &[f64]| -> Vec<(u32, u8)> {
        mdp.greedy(r, v, gamma).iter().enumerate().map(|(i, g)| (mdp.keys[i], *g as u8)).collect()
    };
    for step in 0..=cfg.iterations {
        mdp.values(&r, &mut v, gamma, tol);
        if step % cfg.validate_every == 0 || step == cfg.iterations {
            let table = table_of(&r, &v);
            let policy = BirlPolicy::new(grid.clone(), table.clone(), actions, majority);
            let score = agreement_with(&policy, &val);
            validation.push((step, score));
            if best.as_ref().is_none_or(|(b, ..)| score > *b) {
                best = Some((score, step, table, r.clone()));
            }
        }
        if step == cfg.iterations {
            break;
        }
        // ∂ log P(a|s) / ∂R = α Σ_b (1[b = a] − π(b|s)) ∂Q(s, b)/∂R, with
        // ∂Q(s, b)/∂R = e_(s,b) + γ P(·|s, b) (I − γ P_π*)⁻¹ (the optimal policy's entries):
        // the direct part, and the weights w over successor states to propagate.
        let mut grad = vec![0.0; n_reward];
        let mut w = vec![0.0; n];
        let mut ll = 0.0;
        for &(s, a) in &data {
            let q: Vec<f64> = (0..CLASSES).map(|b| mdp.q(s, b, &r, &v, gamma)).collect();
            let top = q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let z: f64 = q.iter().map(|x| (alpha * (x - top)).exp()).sum();
            ll += alpha * (q[a] - top) - z.ln();
            for b in 0..CLASSES {
                let pi = (alpha * (q[b] - top)).exp() / z;
                let coef = alpha * (f64::from(u8::from(b == a)) - pi);
                grad[mdp.reward_index(s, b)] += coef;
                for (nx, p) in &mdp.succ[s][b] {
                    w[*nx] += gamma * coef * p;
                }
            }
        }
        // Σ_k γ^k w P_π^k through the optimal policy, onto its (state, class) rewards.
        let greedy = mdp.greedy(&r, &v, gamma);
        let mut m = w.clone();
        let mut y = w;
        let scale = y.iter().map(|x| x.abs()).sum::<f64>().max(1e-300);
        for _ in 0..10_000 {
            let mut z = vec![0.0; n];
            for (s, ys) in y.iter().enumerate() {
                if *ys != 0.0 {
                    for (nx, p) in &mdp.succ[s][greedy[s]] {
                        z[*nx] += gamma * ys * p;
                    }
                }
            }
            let size: f64 = z.iter().map(|x| x.abs()).sum();
            for (mi, zi) in m.iter_mut().zip(&z) {
                *mi += zi;
            }
            y = z;
            if size < 1e-9 * scale {
                break;
            }
        }
        for (x, mx) in m.iter().enumerate() {
            grad[mdp.reward_index(x, greedy[x])] += mx;
        }
        let count = data.len() as f64;
        let var = cfg.prior_sigma * cfg.prior_sigma;
        let prior: f64 = r.iter().map(|x| x * x).sum::<f64>() / (2.0 * var);
        log_posterior.push((ll - prior) / count);
        for (g, ri) in grad.iter_mut().zip(&r) {
            *g = (*g - ri / var) / count;
        }
        adam.step(&mut r, &grad, cfg.learning_rate);
        progress("optimising", step + 1, cfg.iterations);
        if virl_env::fsio::interrupted() {
            return Err(Error::invalid("birl", "interrupted"));
        }
    }
    let (_, best_step, table, reward) = best.expect("validated at step 0");
    let policy = BirlPolicy::new(grid.clone(), table.clone(), actions, majority);
    let with_actions = mdp.sampled.iter().filter(|m| **m != 0).count();
    let report = BirlReport {
        episodes: [train_idx.len(), val_idx.len()],
        samples: samples.len(),
        states: [n, with_actions],
        coverage,
        log_posterior,
        validation,
        cell_majority_agreement: cell_majority,
        best_step,
        sample_s,
        optimise_s: started.elapsed().as_secs_f64(),
    };
    let file = BirlFile {
        format: BIRL_FORMAT.into(),
        task,
        config: cfg.clone(),
        grid,
        policy: table,
        reward: mdp.keys.iter().copied().zip(reward.chunks(n_reward / n).map(<[f64]>::to_vec)).collect(),
        class_actions: actions.to_vec(),
        majority_class: majority,
        baselines,
        ee_offset,
        seed,
        report,
    };
    Ok((policy, file))
}

fn job_seed(seed: u64, episode: usize, pass: usize) -> u64 {
    // SplitMix64 of the three, so neighbouring jobs get unrelated streams.
    let mut z =
        seed ^ (episode as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ (pass as u64).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Saves a model (`birl.json`, written beside and renamed).
pub fn save(dir: &std::path::Path, file: &BirlFile) -> Result<()> {
    use virl_env::fsio::{Existing, write_atomic};
    std::fs::create_dir_all(dir).map_err(|e| Error::file(dir, format!("cannot create: {e}")))?;
    let text = serde_json::to_vec(file).expect("serialises");
    Ok(write_atomic(&dir.join("birl.json"), &text, Existing::Replace)?)
}

/// Loads a model saved by [`save`]; a missing or corrupt file is an error naming it.
pub fn load(dir: &std::path::Path) -> Result<(BirlPolicy, BirlFile)> {
    let path = dir.join("birl.json");
    let file: BirlFile = serde_json::from_str(&virl_env::fsio::read_text(&path, 1 << 30)?)
        .map_err(|e| Error::file(&path, format!("not a MAP-BIRL model: {e}")))?;
    let policy = file.policy().map_err(|e| Error::file(&path, e))?;
    Ok((policy, file))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> Grid {
        Grid { lo: [0.0; 3], hi: [1.0; 3], ee_bins: [4, 3, 2], relative_edges: vec![0.01, 0.1], held: true }
    }

    #[test]
    fn cells_encode_and_decode() {
        let g = grid();
        let mut x = vec![0.0; STATE_DIM + 1];
        x[..3].copy_from_slice(&[0.9, 0.5, 0.2]);
        x[3..6].copy_from_slice(&[0.95, 0.3, 0.2]);
        x[6] = 1.0;
        x[9] = 1.0;
        x[10] = 1.0;
        let c = g.cell(&x);
        // dx +5 cm → bin 3 of 5, dy −20 cm → 0, dz 0 → 2.
        assert_eq!(c, Cell { ee: [3, 1, 0], rel: (3 * 5) * 5 + 2, label: 2, held: 1 });
        assert_eq!(g.decode(g.key(c)), c);
        x[6] = 0.0;
        x[10] = 0.0;
        let c = g.cell(&x);
        assert_eq!(c.rel, 125);
        assert_eq!(c.held, 0);
        assert_eq!(g.decode(g.key(c)), c);
    }

    /// A chain of 5 states with a goal at the end, classes 0 (left) and 1 (right) sampled, the
    /// rest staying: value iteration gives the closed form, and the propagation of the MAP
    /// gradient gives the rows of (I − γ P_π)⁻¹.
    #[test]
    fn value_iteration_and_the_map_gradient_on_a_chain() {
        let mut samples = Vec::new();
        for s in 0..5u32 {
            samples.push((s, 0, s.saturating_sub(1)));
            samples.push((s, 1, (s + 1).min(4)));
        }
        let mdp = Mdp::new(&samples, [], false);
        assert_eq!(mdp.sampled, vec![0b11; 5]);
        let gamma = 0.9;
        let mut r = vec![0.0; 5];
        r[4] = 1.0;
        let mut v = vec![0.0; 5];
        mdp.values(&r, &mut v, gamma, 1e-12);
        // V(4) = 1/(1−γ); V(s) = γ^(4−s) V(4).
        for (s, vs) in v.iter().enumerate() {
            assert!((vs - gamma.powi(4 - s as i32) * 10.0).abs() < 1e-9, "{s}: {vs}");
        }
        let greedy = mdp.greedy(&r, &v, gamma);
        assert!(greedy[..4].iter().all(|g| *g == 1), "{greedy:?}");
        let mut y = vec![0.0, 0.0, 1.0, 0.0, 0.0];
        let mut g = y.clone();
        for _ in 0..2000 {
            let mut z = vec![0.0; 5];
            for (s, ys) in y.iter().enumerate() {
                for (nx, p) in &mdp.succ[s][greedy[s]] {
                    z[*nx] += gamma * ys * p;
                }
            }
            for (a, b) in g.iter_mut().zip(&z) {
                *a += b;
            }
            y = z;
        }
        // From 2 under "right": 1 at 2, γ at 3, γ²/(1−γ) at 4.
        let want = [0.0, 0.0, 1.0, gamma, gamma * gamma / (1.0 - gamma)];
        for (a, b) in g.iter().zip(&want) {
            assert!((a - b).abs() < 1e-9, "{g:?}");
        }
        // A class never sampled stays where it is.
        assert_eq!(mdp.succ[2][13], vec![(2, 1.0)]);
    }

    #[test]
    fn class_actions_are_class_means_and_fill_unseen_classes() {
        let a = class_actions(&[[0.02, 0.0, 0.0], [0.04, 0.001, 0.0], [0.0, 0.0, -0.01]]);
        let c = action_class(&[0.03, 0.0, 0.0], DEADBAND);
        assert!((a[c][0] - 0.03).abs() < 1e-12 && (a[c][1] - 0.0005).abs() < 1e-12);
        for (k, v) in a.iter().enumerate() {
            assert_eq!(action_class(v, DEADBAND), k, "{k}: {v:?}");
        }
    }

    #[test]
    fn bad_settings_name_the_field() {
        let bad = BirlConfig { relative_edges: vec![0.05, 0.01], ..BirlConfig::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("relative_edges"));
        let bad = BirlConfig { gamma: 1.0, ..BirlConfig::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("gamma"));
        BirlConfig::default().validate().unwrap();
    }
}
