//! Behaviour cloning from perceived demonstrations, and the LBA evaluation of a policy on
//! held-out demonstrations.
//!
//! The state is the paper's, as perception gives it: end effector xyz, object-of-interest xyz
//! (zeros and a cleared presence flag when there is none) and its label (one-hot: unknown and
//! the task's two classes), 10 numbers. The action is the perceived change of the end effector
//! to the next step. Steps without a perceived end effector or action are left out (fill the
//! folder with `virl infill apply` first to keep them). The policy is the actor-critic's mean
//! network, fitted by least squares (the Gaussian likelihood's mean), with normalised inputs and
//! outputs and early stopping on validation episodes.

use std::path::Path;

use crate::nn::adam::Adam;
use burn::prelude::*;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};
use virl_env::demos::{Demonstration, StepRecord, read_demo, validate_dir};

use super::lba::{DEADBAND, agreement, class_share, majority_class, random_lba};
use super::policy::{ActorCritic, ActorCriticConfig, Part, Snapshot};
use crate::nn::Normalizer;
use crate::{Error, Result};

/// State features.
pub const STATE_DIM: usize = 10;

/// The state feature that is 1 while the object is seen unblemished (the onion labels' third
/// one-hot entry: unknown, blemished, unblemished).
const UNBLEMISHED: usize = 9;

/// The features of a perceived state.
pub fn perceived_features(ee: [f64; 3], object: Option<[f64; 3]>, label: u8) -> [f64; STATE_DIM] {
    let o = object.unwrap_or([0.0; 3]);
    let mut x = [0.0; STATE_DIM];
    x[..3].copy_from_slice(&ee);
    x[3..6].copy_from_slice(&o);
    x[6] = object.is_some() as u8 as f64;
    x[7 + (label as usize).min(2)] = 1.0;
    x
}

/// The features of the expert's true state (`s_star`), for the true-state LBA.
fn true_features(task: &str, s_star: &[f64]) -> Option<[f64; STATE_DIM]> {
    observation_features(virl_scenes::SceneKind::from_name(task).ok()?, s_star)
}

/// The features of an environment observation (the task's state vector): what a policy sees
/// when it acts in the environment itself. `None` when `obs` is not one of the task's.
pub fn observation_features(kind: virl_scenes::SceneKind, obs: &[f64]) -> Option<[f64; STATE_DIM]> {
    let o = virl_env::Observation::from_slice(kind, obs)?;
    let code = match o.label {
        virl_env::Label::Unknown => 0,
        l => 1 + virl_env::Label::classes(kind).iter().position(|c| *c == l).unwrap_or(0) as u8,
    };
    Some(perceived_features([o.ee.x, o.ee.y, o.ee.z], o.object.map(|p| [p.x, p.y, p.z]), code))
}

fn label_code(s: &StepRecord) -> u8 {
    s.s.label.get().min(2)
}

/// Perceived (state, action) pairs of an episode, with the expert's true action and state.
#[derive(Clone, Debug, Default)]
pub struct Pairs {
    /// Perceived states.
    pub states: Vec<[f64; STATE_DIM]>,
    /// Perceived actions.
    pub actions: Vec<[f64; 3]>,
    /// The expert's actions at those steps (when the file has them).
    pub true_actions: Vec<Option<[f64; 3]>>,
    /// The expert's true states at those steps.
    pub true_states: Vec<Option<[f64; STATE_DIM]>>,
    /// The last perceived action before each step (zeros at the start).
    pub prev_actions: Vec<[f64; 3]>,
    /// The expert's true action at the step before (zeros at the start).
    pub prev_true_actions: Vec<[f64; 3]>,
    /// Whether perception saw the hand closed (0/1; 0 in files that predate it).
    pub held: Vec<f64>,
    /// Whether the expert held an object (0/1; 0 when the file has no true state).
    pub true_held: Vec<f64>,
    /// The onions perceived lying in each quadrant of the good tray ([`tray_quadrants`]; zeros
    /// for pouring).
    pub tray: Vec<[f64; TRAY_DIM]>,
    /// The same from the objects' true positions (zeros when the file has none).
    pub true_tray: Vec<[f64; TRAY_DIM]>,
    /// Whether the held (or next) bottle still holds its liquid as perception tells it (0/1,
    /// [`perceived_fill`]; 1 for onions).
    pub fill: Vec<f64>,
    /// The same from the expert's true state (its fill above the tilt rule's `empty_fill`).
    pub true_fill: Vec<f64>,
}

/// What the policy's input holds beyond the paper's state (the Markov extras).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Extras {
    /// The last action (3 numbers).
    pub previous_action: bool,
    /// Whether the hand holds an object (1 number: perceived from the grip, the environment's
    /// `held` when acting).
    pub held: bool,
    /// The onions lying in each quadrant of the good tray (4 numbers, [`tray_quadrants`]:
    /// perceived in the demonstrations, the scene's when acting), given while the hand holds an
    /// object (`held`), zeros otherwise. Onions only.
    pub tray: bool,
    /// With `tray`: the quadrants only while the held onion is seen unblemished (it goes to the
    /// tray), zeros otherwise. No number of its own.
    pub tray_unblemished: bool,
    /// Whether the held (or next) bottle still holds its liquid (1 number, 0/1: perceived as
    /// [`perceived_fill`] says, the environment's `fill` above the tilt rule's `empty_fill` when
    /// acting). Pouring only: an emptied bottle looks like a full one.
    pub fill: bool,
    /// While the hand holds an object, the state's end effector is the held object's position
    /// (perceived: its detection, [`Smoothing::held_object`]; acting: the observation's object
    /// of interest). No number of its own.
    pub held_object: bool,
    /// The object of interest's position given relative to the end effector (object − end
    /// effector; zeros while none is seen) instead of in the world: the same state, another
    /// coordinate. No number of its own.
    pub relative_object: bool,
}

impl Extras {
    /// The input's length.
    pub fn dim(self) -> usize {
        STATE_DIM
            + usize::from(self.held)
            + usize::from(self.fill)
            + if self.tray { TRAY_DIM } else { 0 }
            + if self.previous_action { 3 } else { 0 }
    }

    /// The input: the state, then `held`, `fill`, the tray's quadrants and the previous action,
    /// as the extras say.
    pub fn input(
        self,
        state: &[f64; STATE_DIM],
        held: f64,
        fill: f64,
        tray: &[f64; TRAY_DIM],
        previous: &[f64; 3],
    ) -> Vec<f64> {
        let mut x = state.to_vec();
        if self.relative_object && state[6] > 0.5 {
            (0..3).for_each(|j| x[3 + j] -= x[j]);
        }
        if self.held {
            x.push(held);
        }
        if self.fill {
            x.push(fill);
        }
        if self.tray {
            let gate = if self.tray_unblemished { held * state[UNBLEMISHED] } else { held };
            x.extend(tray.map(|v| v * gate));
        }
        if self.previous_action {
            x.extend(previous);
        }
        x
    }
}

/// The end effector of state features taken as the held object's position ([`Extras::held_object`])
/// when the hand holds an object and the object of interest is there.
pub fn held_object_ee(x: &mut [f64; STATE_DIM], held: bool) {
    if held && x[6] > 0.5 {
        let o = [x[3], x[4], x[5]];
        x[..3].copy_from_slice(&o);
    }
}

/// The end effector of an environment observation as a policy with `extras` sees it: the TCP,
/// or with `held_object` the held object's position while one is held. `None` when `obs` is
/// not one of the task's.
pub fn observed_ee(kind: virl_scenes::SceneKind, extras: Extras, obs: &[f64]) -> Option<[f64; 3]> {
    let mut f = observation_features(kind, obs)?;
    if extras.held_object {
        held_object_ee(&mut f, obs.get(virl_env::Observation::HELD).copied()? > 0.5);
    }
    Some([f[0], f[1], f[2]])
}

/// The previous action a policy that takes one is given when it acts: how the end effector it
/// sees ([`observed_ee`]) moved over the last step, with the TCP taken where it was sent: the
/// set-point's displacement `sent` (the action as the environment took it: clipped, kept in the
/// workspace, none while a routine ignores the actions) plus the change of the seen end
/// effector's offset from the TCP, from observation `before` to `after` (a held bottle's own
/// motion as it tilts, with `held_object`). In hand mode the TCP is the set-point, so this is the
/// seen end effector's motion, as the training pairs hold the perceived one's; in arm mode it
/// leaves out the arm's lag, which no demonstration had. Zeros when either observation is not
/// the task's.
pub fn previous_action(
    kind: virl_scenes::SceneKind,
    extras: Extras,
    before: &[f64],
    after: &[f64],
    sent: [f64; 3],
) -> [f64; 3] {
    let offset = |obs: &[f64]| {
        let ee = observed_ee(kind, extras, obs)?;
        let tcp = virl_env::Observation::from_slice(kind, obs)?.ee;
        Some([ee[0] - tcp.x, ee[1] - tcp.y, ee[2] - tcp.z])
    };
    match (offset(before), offset(after)) {
        (Some(a), Some(b)) => [0, 1, 2].map(|j| sent[j] + b[j] - a[j]),
        _ => [0.0; 3],
    }
}

/// Steps `env` with a policy's action `a`, taken at observation `obs`; returns the step and the
/// previous action to give the policy at the next one ([`previous_action`]).
pub fn step_acting(
    env: &mut virl_env::TaskEnv,
    extras: Extras,
    obs: &[f64],
    a: &[f64; 3],
) -> std::result::Result<(virl_env::Step, [f64; 3]), virl_env::EnvError> {
    use virl_env::Env;
    let from = env.setpoint();
    let step = env.step(a)?;
    let sent = env.setpoint() - from;
    let previous = previous_action(env.kind(), extras, obs, &step.obs, [sent.x, sent.y, sent.z]);
    Ok((step, previous))
}

/// A perceived object within this of the held object of interest is taken for it, m.
const HELD_RADIUS: f64 = 0.05;

/// Numbers of the tray extra.
pub const TRAY_DIM: usize = 4;

/// How many of `positions` lie in each quadrant of the tray's box (−x −y, +x −y, −x +y, +x +y
/// about its centre), the extra that tells a policy where the tray is free: the demonstrator
/// puts an onion where the tray is emptiest, which the paper's state does not show.
pub fn tray_quadrants(tray: &virl_scenes::RegionBox, positions: impl IntoIterator<Item = [f64; 3]>) -> [f64; TRAY_DIM] {
    let c = tray.center();
    let mut q = [0.0; TRAY_DIM];
    for p in positions {
        if tray.contains(&nalgebra::Vector3::from(p)) {
            q[usize::from(p[0] >= c.x) + 2 * usize::from(p[1] >= c.y)] += 1.0;
        }
    }
    q
}

/// The tray extra of a scene: its objects in the good tray, but the one held.
pub fn scene_tray(scene: &virl_scenes::Scene) -> [f64; TRAY_DIM] {
    let Some(tray) = scene.region_box(virl_scenes::Region::GoodZone) else { return [0.0; TRAY_DIM] };
    let held = scene.held();
    tray_quadrants(
        tray,
        (0..scene.objects().len()).filter(|k| Some(*k) != held).map(|k| {
            let p = scene.object_pose(k).translation.vector;
            [p.x, p.y, p.z]
        }),
    )
}

/// The good tray of an episode's scene, if it has one (the region boxes follow from the
/// scene's settings alone; the seed places only the objects).
fn good_tray(d: &Demonstration) -> Option<virl_scenes::RegionBox> {
    let kind = virl_scenes::SceneKind::from_name(&d.task).ok()?;
    if kind != virl_scenes::SceneKind::Onion {
        return None;
    }
    let mut spec = virl_scenes::SceneSpec::defaults(kind);
    for (k, v) in &d.spec {
        spec.set(k, *v, "demonstration").ok()?;
    }
    let scene = virl_scenes::Scene::new(&spec, 0, virl_scenes::EffectorMode::Hand).ok()?;
    scene.region_box(virl_scenes::Region::GoodZone).copied()
}

/// The tray extra at every step of an episode, from the objects' perceived positions (each
/// object's last detection while it is not detected) and from their true ones; the object of
/// interest is left out while the hand holds it (perceived: the grip; true: the expert's state).
/// Zeros for a scene without a good tray.
fn episode_tray(
    d: &Demonstration,
    tray: Option<&virl_scenes::RegionBox>,
) -> (Vec<[f64; TRAY_DIM]>, Vec<[f64; TRAY_DIM]>) {
    let n = d.steps.len();
    let Some(tray) = tray else { return (vec![[0.0; TRAY_DIM]; n], vec![[0.0; TRAY_DIM]; n]) };
    let dist = |a: &[f64; 3], b: &[f64; 3]| (0..3).map(|j| (a[j] - b[j]).powi(2)).sum::<f64>();
    // Leaves out the position nearest `held` (the held object), if within an onion's size of it.
    let lying = |ps: Vec<[f64; 3]>, held: Option<[f64; 3]>| -> [f64; TRAY_DIM] {
        let skip = held.and_then(|h| {
            (0..ps.len())
                .filter(|&k| dist(&ps[k], &h) <= HELD_RADIUS * HELD_RADIUS)
                .min_by(|&a, &b| dist(&ps[a], &h).total_cmp(&dist(&ps[b], &h)))
        });
        tray_quadrants(tray, ps.into_iter().enumerate().filter(|(k, _)| Some(*k) != skip).map(|(_, p)| p))
    };
    let mut last: std::collections::BTreeMap<&str, [f64; 3]> = Default::default();
    let (mut perceived, mut truth) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for s in &d.steps {
        for o in &s.objects {
            if let Some(p) = o.position {
                last.insert(o.name.as_str(), p);
            }
        }
        let seen: Vec<[f64; 3]> = s.objects.iter().filter_map(|o| last.get(o.name.as_str()).copied()).collect();
        perceived.push(lying(seen, if s.s.held == Some(true) { s.s.object } else { None }));
        let true_pos: Vec<[f64; 3]> = s.objects.iter().filter_map(|o| o.true_position).collect();
        let true_held = s.s_star.as_ref().filter(|v| v.get(virl_env::Observation::HELD).is_some_and(|h| *h > 0.5));
        let held_at = true_held.and_then(|v| v.get(virl_env::Observation::OBJ)).map(|o| [o[0], o[1], o[2]]);
        truth.push(lying(true_pos, held_at));
    }
    (perceived, truth)
}

/// Steps the perceived hand must stay still while holding for a pour to be taken as seen (1 s).
pub const POUR_STILL_STEPS: usize = 10;

/// How still: every perceived hand position of those steps within this of their mean, m.
pub const POUR_STILL_RADIUS: f64 = 0.03;

/// Of those steps, at least this many with the hand seen (the others missed by the detector
/// and not filled in).
pub const POUR_STILL_SEEN: usize = 8;

/// The fill extra as a camera can tell it: whether the held (or next) bottle still holds its
/// liquid (1) or has been poured (0). Perception sees neither the liquid nor the bottle's tilt
/// (the detector gives positions), but it sees the pour's pause: the tilt rule pours only with
/// the hand still, for 2 s or more, and a carried bottle is otherwise on the move. So once the
/// perceived hand, seen closed on an object (`s.held`), has stayed within [`POUR_STILL_RADIUS`]
/// of its mean over [`POUR_STILL_STEPS`] steps (seen in at least [`POUR_STILL_SEEN`] of
/// them), the bottle counts as poured from the
/// step the hand leaves that spot (by more than the radius) until the grip is seen open again.
/// Marked at the departure, not at the pause, because the environment's pouring routine
/// ignores actions: the steps of the pause are the rule's, and after it the environment's own
/// fill (the policy's input when it acts) is already low. On the 120 training episodes of the
/// pouring folders this marks every grasp once, 0–3 steps before the demonstrator's pour ends.
/// A grip seen open for a single step between steps seen closed counts as closed (a misread
/// aperture: a bottle let go of stays let go of, and without this one such step in a pour's
/// pause hid the pause). All ones for onions.
pub fn perceived_fill(d: &Demonstration) -> Vec<f64> {
    let mut fill = vec![1.0; d.steps.len()];
    if d.task != virl_scenes::SceneKind::Pour.name() {
        return fill;
    }
    let near =
        |a: &[f64; 3], b: &[f64; 3]| (0..3).map(|j| (a[j] - b[j]).powi(2)).sum::<f64>() < POUR_STILL_RADIUS.powi(2);
    let seen_closed = |f: usize| d.steps[f].s.held == Some(true);
    let closed: Vec<bool> = (0..d.steps.len())
        .map(|f| seen_closed(f) || (f > 0 && f + 1 < d.steps.len() && seen_closed(f - 1) && seen_closed(f + 1)))
        .collect();
    // Per grasp: the spot of the pause, once seen, and whether the hand has left it.
    let (mut pause, mut poured): (Option<[f64; 3]>, bool) = (None, false);
    for (f, slot) in fill.iter_mut().enumerate() {
        if !closed[f] {
            (pause, poured) = (None, false);
            continue;
        }
        if pause.is_none() && f + 1 >= POUR_STILL_STEPS {
            let window = f + 1 - POUR_STILL_STEPS..=f;
            if window.clone().all(|k| closed[k]) {
                let ees: Vec<[f64; 3]> = window.filter_map(|k| d.steps[k].s.ee).collect();
                if ees.len() >= POUR_STILL_SEEN {
                    let n = ees.len() as f64;
                    let mean: [f64; 3] = std::array::from_fn(|j| ees.iter().map(|e| e[j]).sum::<f64>() / n);
                    pause = ees.iter().all(|e| near(e, &mean)).then_some(mean);
                }
            }
        }
        if let (Some(spot), Some(ee)) = (pause, d.steps[f].s.ee)
            && !near(&ee, &spot)
        {
            poured = true;
        }
        if poured {
            *slot = 0.0;
        }
    }
    fill
}

/// The fill extra of an environment observation: its `fill` (the held or next bottle's liquid)
/// above the tilt rule's `empty_fill`.
pub fn observation_fill(env: &virl_env::TaskEnv, obs: &[f64]) -> Option<f64> {
    let fill = obs.get(virl_env::Observation::FILL).copied()?;
    Some(f64::from(u8::from(fill > env.config().rules.empty_fill)))
}

/// The fill extra of the expert's true state.
fn true_fill(s_star: Option<&Vec<f64>>) -> f64 {
    let fill = s_star.and_then(|v| v.get(virl_env::Observation::FILL)).copied().unwrap_or(1.0);
    f64::from(u8::from(fill > virl_env::TaskRules::default().empty_fill))
}

/// An episode's perceived end effector and object of interest as a learner sees them
/// (smoothed as `smoothing` says), and the end effector the actions are taken from.
struct Series {
    ees: Vec<Option<[f64; 3]>>,
    objects: Vec<Option<[f64; 3]>>,
    targets: Vec<Option<[f64; 3]>>,
}

impl Series {
    /// The series of an episode, the end effector calibrated by `ee_offset`.
    fn of(d: &Demonstration, smoothing: Smoothing, ee_offset: [f64; 3]) -> Series {
        let mut ees: Vec<Option<[f64; 3]>> = d
            .steps
            .iter()
            .map(|s| match (smoothing.held_object, s.s.held, s.s.object) {
                // The calibration's own assumption (the grasp point is where held objects are),
                // taken step by step while the grip is seen closed.
                (true, Some(true), Some(o)) => Some(o),
                _ => s.s.ee.map(|e| [0, 1, 2].map(|j| e[j] + ee_offset[j])),
            })
            .collect();
        let mut objects: Vec<Option<[f64; 3]>> = d.steps.iter().map(|s| s.s.object).collect();
        if smoothing.savitzky_golay {
            ees = savitzky_golay(&ees, f64::INFINITY);
            objects = savitzky_golay(&objects, SMOOTH_SAME_OBJECT);
        }
        // The actions (the targets) from the denoised hand; the inputs from it too unless
        // `denoise_targets_only`.
        let targets = match smoothing.total_variation {
            Some(lambda) => {
                let denoised = super::denoise::total_variation_3d(&ees, lambda);
                if !smoothing.targets_only {
                    ees = denoised.clone();
                }
                denoised
            }
            None => ees.clone(),
        };
        Series { ees, objects, targets }
    }
}

/// The change of a series from frame `f` to the next, where both are known.
fn step(x: &[Option<[f64; 3]>], f: usize) -> Option<[f64; 3]> {
    match (x[f], x.get(f + 1).copied().flatten()) {
        (Some(a), Some(b)) => Some([0, 1, 2].map(|j| b[j] - a[j])),
        _ => None,
    }
}

/// The policy's input at every frame of an episode, perceived as for [`Pairs`] (the hand
/// calibrated by `ee_offset`, the extras perceived), including frames without an action (an
/// episode's last); `None` where no end effector was perceived.
pub fn frame_inputs(
    d: &Demonstration,
    ee_offset: [f64; 3],
    smoothing: Smoothing,
    extras: Extras,
) -> Vec<Option<Vec<f64>>> {
    let good = if extras.tray { good_tray(d) } else { None };
    let (tray, _) = episode_tray(d, good.as_ref());
    let fill = perceived_fill(d);
    let Series { ees, objects, .. } = Series::of(d, smoothing, ee_offset);
    let mut prev = [0.0; 3];
    let mut out = Vec::with_capacity(d.steps.len());
    for (f, s) in d.steps.iter().enumerate() {
        out.push(ees[f].map(|ee| {
            let held = f64::from(u8::from(s.s.held == Some(true)));
            extras.input(&perceived_features(ee, objects[f], label_code(s)), held, fill[f], &tray[f], &prev)
        }));
        if let Some(a) = step(&ees, f) {
            prev = a;
        }
    }
    out
}

impl Pairs {
    fn extend(
        &mut self,
        d: &Demonstration,
        good: Option<&virl_scenes::RegionBox>,
        ee_offset: [f64; 3],
        smoothing: Smoothing,
        labels: Option<&[Option<[f64; 3]>]>,
    ) {
        let (tray, true_tray) = episode_tray(d, good);
        let fill = perceived_fill(d);
        let (mut prev, mut prev_true) = ([0.0; 3], [0.0; 3]);
        let Series { ees, objects, targets } = Series::of(d, smoothing, ee_offset);
        for (f, s) in d.steps.iter().enumerate() {
            let (mut a, input_step) = (step(&targets, f), step(&ees, f));
            if let (Some(_), Some(Some(l))) = (a, labels.and_then(|l| l.get(f))) {
                a = Some(*l);
            }
            if let (Some(ee), Some(a)) = (ees[f], a) {
                self.states.push(perceived_features(ee, objects[f], label_code(s)));
                self.held.push(f64::from(u8::from(s.s.held == Some(true))));
                self.true_held.push(s.s_star.as_ref().and_then(|v| v.get(10)).copied().unwrap_or(0.0));
                self.actions.push(a);
                self.true_actions.push(s.a_star);
                let true_held = s.s_star.as_ref().and_then(|v| v.get(virl_env::Observation::HELD)).copied();
                self.true_states.push(s.s_star.as_ref().and_then(|v| true_features(&d.task, v)).map(|mut x| {
                    if smoothing.held_object {
                        held_object_ee(&mut x, true_held.is_some_and(|h| h > 0.5));
                    }
                    x
                }));
                self.prev_actions.push(prev);
                self.prev_true_actions.push(prev_true);
                self.tray.push(tray[f]);
                self.true_tray.push(true_tray[f]);
                self.fill.push(fill[f]);
                self.true_fill.push(true_fill(s.s_star.as_ref()));
            }
            if let Some(a) = input_step {
                prev = a;
            }
            prev_true = s.a_star.unwrap_or([0.0; 3]);
        }
    }

    /// The policy's input at pair `i`: the perceived state, with the extras perceived.
    pub fn input(&self, i: usize, extras: Extras) -> Vec<f64> {
        extras.input(&self.states[i], self.held[i], self.fill[i], &self.tray[i], &self.prev_actions[i])
    }

    /// The input at the expert's true state (with its true extras), if known.
    fn true_input(&self, i: usize, extras: Extras) -> Option<Vec<f64>> {
        Some(extras.input(
            &self.true_states[i]?,
            self.true_held[i],
            self.true_fill[i],
            &self.true_tray[i],
            &self.prev_true_actions[i],
        ))
    }

    /// Number of pairs.
    pub fn len(&self) -> usize {
        self.states.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }
}

/// How perceived positions are smoothed before a learner sees them (after recording: frames
/// after a step are fair to use, as the offline in-fill uses them).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Smoothing {
    /// A five-frame Savitzky–Golay smoothing of the end effector and the object
    /// ([`savitzky_golay`]).
    pub savitzky_golay: bool,
    /// Total-variation denoising of the end effector with this weight, m
    /// ([`super::denoise::total_variation`]), after the Savitzky–Golay smoothing if both are on.
    pub total_variation: Option<f64>,
    /// With `total_variation`: denoise only the actions learnt (the targets); the inputs (the
    /// state's end effector and the previous action) stay as perceived.
    pub targets_only: bool,
    /// While the grip is seen closed, the end effector is the held object's perceived position
    /// (before any smoothing) instead of the calibrated hand.
    pub held_object: bool,
}

impl Smoothing {
    /// No smoothing: the positions as perceived.
    pub const NONE: Smoothing =
        Smoothing { savitzky_golay: false, total_variation: None, targets_only: false, held_object: false };
}

/// Positions within this of each other over a smoothing window are taken for one object, m
/// (the object of interest may switch between objects; no window straddles a switch).
const SMOOTH_SAME_OBJECT: f64 = 0.05;

/// A five-frame quadratic Savitzky–Golay smoothing of perceived positions (weights −3, 12,
/// 17, 12, −3 over 35), where all five frames are known and within `spread` of the centre
/// frame; other frames are left as they are. The demonstrations are processed after recording,
/// so frames after the current one are fair to use (as the offline in-fill does).
pub fn savitzky_golay(x: &[Option<[f64; 3]>], spread: f64) -> Vec<Option<[f64; 3]>> {
    const W: [f64; 5] = [-3.0, 12.0, 17.0, 12.0, -3.0];
    (0..x.len())
        .map(|f| {
            let c = x[f]?;
            if f < 2 || f + 2 >= x.len() {
                return Some(c);
            }
            let win: Option<Vec<[f64; 3]>> = x[f - 2..=f + 2].iter().copied().collect();
            match win {
                Some(w) if w.iter().all(|p| (0..3).map(|j| (p[j] - c[j]).powi(2)).sum::<f64>().sqrt() <= spread) => {
                    Some([0, 1, 2].map(|j| w.iter().zip(W).map(|(p, k)| p[j] * k).sum::<f64>() / 35.0))
                }
                _ => Some(c),
            }
        })
        .collect()
}

/// The pairs of every episode of a folder, one `Pairs` per episode, the perceived end effector
/// moved by `ee_offset` (the hand-to-grasp-point calibration, [`grasp_offset`]), and with
/// the perceived positions smoothed as `smoothing` says and the actions taken from the smoothed
/// end effector.
pub fn load_pairs(dir: &Path, ee_offset: [f64; 3], smoothing: Smoothing) -> Result<Vec<Pairs>> {
    Ok(pairs_of(&read_folder(dir)?.1, ee_offset, smoothing))
}

/// Every episode of a validated folder and its file, in the index's order.
pub fn read_folder(dir: &Path) -> Result<(Vec<std::path::PathBuf>, Vec<Demonstration>)> {
    let files = validate_dir(dir)?.files;
    let demos = files.iter().map(|f| read_demo(f)).collect::<std::result::Result<Vec<_>, _>>()?;
    Ok((files, demos))
}

/// [`load_pairs`] of episodes already read.
pub fn pairs_of(demos: &[Demonstration], ee_offset: [f64; 3], smoothing: Smoothing) -> Vec<Pairs> {
    pairs_with(demos, ee_offset, smoothing, |_| None)
}

/// [`pairs_of`] learning the actions of a labels file ([`BcConfig::labels`]) instead of the
/// perceived ones; an episode the file has no labels for, or labels of another length, is an
/// error naming the file and the key.
pub fn pairs_labelled(
    demos: &[Demonstration],
    ee_offset: [f64; 3],
    smoothing: Smoothing,
    labels: &StepLabels,
) -> Result<Vec<Pairs>> {
    for d in demos {
        labels.of(d)?;
    }
    Ok(pairs_with(demos, ee_offset, smoothing, |d| labels.labels.get(&labels_key(d)).map(Vec::as_slice)))
}

fn pairs_with<'a>(
    demos: &'a [Demonstration],
    ee_offset: [f64; 3],
    smoothing: Smoothing,
    labels: impl Fn(&'a Demonstration) -> Option<&'a [Option<[f64; 3]>]>,
) -> Vec<Pairs> {
    // One scene built per distinct task and settings, for its tray.
    let mut trays = std::collections::BTreeMap::new();
    demos
        .iter()
        .map(|d| {
            let key = (d.task.clone(), d.spec.iter().map(|(k, v)| (k.clone(), v.to_bits())).collect::<Vec<_>>());
            let good = *trays.entry(key).or_insert_with(|| good_tray(d));
            let mut p = Pairs::default();
            p.extend(d, good.as_ref(), ee_offset, smoothing, labels(d));
            p
        })
        .collect()
}

/// Actions to learn instead of the perceived ones ([`BcConfig::labels`]), read from `file`.
#[derive(Clone, Debug, PartialEq)]
pub struct StepLabels {
    /// The file, for errors.
    pub file: String,
    /// Per episode (`"<subject>/<seed>"`), one action or null per step.
    pub labels: std::collections::BTreeMap<String, Vec<Option<[f64; 3]>>>,
}

impl StepLabels {
    /// The labels of episode `d`, one per step; an episode the file has none for, or labels of
    /// another length, is an error naming the file and the key.
    pub fn of(&self, d: &Demonstration) -> Result<&[Option<[f64; 3]>]> {
        let key = labels_key(d);
        match self.labels.get(&key) {
            None => Err(Error::invalid(&self.file, format!("no labels for episode \"{key}\""))),
            Some(l) if l.len() != d.steps.len() => Err(Error::invalid(
                &self.file,
                format!("\"{key}\": {} labels for an episode of {} steps", l.len(), d.steps.len()),
            )),
            Some(l) => Ok(l),
        }
    }
}

/// An episode's key in a labels file.
pub fn labels_key(d: &Demonstration) -> String {
    format!("{}/{}", d.subject, d.seed)
}

/// Reads a labels file ([`BcConfig::labels`]): a JSON object of episodes, each an array of
/// actions (three finite numbers, m, each within 1 m: a step of 100 ms) or nulls. Errors name
/// the file and the episode.
pub fn read_labels(path: &Path) -> Result<StepLabels> {
    let file = path.display().to_string();
    let text = virl_env::fsio::read_text(path, 256 << 20)?;
    let labels: std::collections::BTreeMap<String, Vec<Option<[f64; 3]>>> =
        serde_json::from_str(&text).map_err(|e| {
            Error::invalid(
                &file,
                format!("not a labels file ({{\"<subject>/<seed>\": [[dx, dy, dz] or null, …]}}): {e}"),
            )
        })?;
    for (key, l) in &labels {
        if let Some((k, a)) = l
            .iter()
            .enumerate()
            .find_map(|(k, a)| a.filter(|a| a.iter().any(|v| !v.is_finite() || v.abs() > 1.0)).map(|a| (k, a)))
        {
            return Err(Error::invalid(&file, format!("\"{key}\" step {k}: {a:?} is not an action within 1 m")));
        }
    }
    Ok(StepLabels { file, labels })
}

/// The perceived hand (the mean of the index and thumb tips) is not the grasp point the
/// robot's end effector stands for: this calibration is where held objects are relative to
/// the hand (the per-axis median of object − hand over the steps perception saw the grip
/// closed with both in view), from perception alone. `None` with fewer than 20 such steps.
pub fn grasp_offset(dir: &Path) -> Result<Option<[f64; 3]>> {
    Ok(grasp_offset_of(&read_folder(dir)?.1))
}

/// The calibration of a folder for a learner with these `smoothing` settings
/// ([`calibration_of`]).
pub fn calibration_in(dir: &Path, smoothing: Smoothing) -> Result<Option<[f64; 3]>> {
    Ok(calibration_of(&read_folder(dir)?.1, smoothing))
}

/// The calibration a learner with these `smoothing` settings uses: over every held step, or,
/// when the held object stands for the end effector while held (`held_object`), where the
/// grip closes.
pub fn calibration_of(demos: &[Demonstration], smoothing: Smoothing) -> Option<[f64; 3]> {
    if smoothing.held_object { grasp_offset_at_grasp_of(demos) } else { grasp_offset_of(demos) }
}

pub use virl_env::demos::{grasp_offset_at_grasp_of, grasp_offset_of};

/// The pairs of several episodes as one.
pub fn merge(parts: &[Pairs]) -> Pairs {
    let mut all = Pairs::default();
    for p in parts {
        all.states.extend(&p.states);
        all.actions.extend(&p.actions);
        all.true_actions.extend(&p.true_actions);
        all.true_states.extend(&p.true_states);
        all.prev_actions.extend(&p.prev_actions);
        all.prev_true_actions.extend(&p.prev_true_actions);
        all.held.extend(&p.held);
        all.true_held.extend(&p.true_held);
        all.tray.extend(&p.tray);
        all.true_tray.extend(&p.true_tray);
        all.fill.extend(&p.fill);
        all.true_fill.extend(&p.true_fill);
    }
    all
}

/// Behaviour-cloning settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BcConfig {
    /// Adam's learning rate.
    pub learning_rate: f64,
    /// Minibatch size.
    pub batch_size: usize,
    /// Most epochs.
    pub max_epochs: usize,
    /// Epochs without a better validation loss before stopping.
    pub patience: usize,
    /// Share of episodes held out for validation.
    pub validation: f64,
    /// Hidden widths of the policy network.
    pub hidden: Vec<usize>,
    /// A Markov extra beyond the paper's state: the last perceived action (the motion's
    /// velocity, which a minimum-jerk reach's next step depends on). Off by default.
    pub previous_action: bool,
    /// A Markov extra beyond the paper's state: whether the hand holds an object (perceived from
    /// the grip's aperture). Off by default.
    pub held: bool,
    /// A Markov extra beyond the paper's state: the onions lying in each quadrant of the good
    /// tray while the hand holds an onion ([`Extras::tray`]; onions only). Off by default (alone
    /// it lowers the cloned policy's completion; the onion pipeline gives it with
    /// `tray_unblemished`; docs/learning.md).
    pub tray: bool,
    /// With `tray`: the tray's quadrants only while the held onion is seen unblemished
    /// ([`Extras::tray_unblemished`]). Off by default.
    pub tray_unblemished: bool,
    /// A Markov extra beyond the paper's state: whether the held (or next) bottle still holds
    /// its liquid, perceived from the pour's pause ([`perceived_fill`]; pouring only). Off by
    /// default.
    pub fill: bool,
    /// Move the perceived hand to the grasp point ([`grasp_offset`]) before learning (on by
    /// default: the environment's end effector is the grasp point).
    pub calibrate: bool,
    /// While the grip is seen closed on an object, take the held object's perceived position
    /// for the end effector instead of the calibrated hand (the calibration's assumption step
    /// by step: the hand turns about what it holds, so the offset is not constant). Off by
    /// default.
    pub held_object: bool,
    /// Give the object of interest's position relative to the end effector instead of in the
    /// world ([`Extras::relative_object`]). Off by default.
    pub relative_object: bool,
    /// Smooth the perceived positions before learning and evaluating ([`savitzky_golay`]); the
    /// actions are then the smoothed end effector's steps. Off by default.
    pub smooth: bool,
    /// Total-variation denoising of the perceived end effector before learning and evaluating,
    /// its weight λ in m ([`super::denoise`]; null: off, the default); the actions are then the
    /// denoised end effector's steps.
    pub denoise: Option<f64>,
    /// With `denoise`: denoise only the actions learnt; the state's end effector and the
    /// previous action stay as perceived (off by default: both denoised).
    pub denoise_targets_only: bool,
    /// Networks cloned, each from its own seed (the run's seed, + 1, …; each with its own
    /// validation split), acting together as `ensemble_vote` says (1: one network, the
    /// default).
    pub ensemble: usize,
    /// How an ensemble's networks act together: by their mean action (the default) or by its
    /// median on each axis ([`EnsembleVote`]).
    pub ensemble_vote: EnsembleVote,
    /// With `ensemble` K > 1: distil the K networks into one more network (seed + K, its own
    /// validation split), trained on their actions (combined by `ensemble_vote`) at each
    /// minibatch's inputs, the corrective noise's included, instead of the actions learnt; the
    /// policy is then that one network (so AIRL's generator, one network, can start from it).
    /// Off by default.
    pub distill: bool,
    /// Corrective noise, injected offline as DART (Laskey et al. 2017) injects it into the
    /// demonstrator's motion: in every training minibatch each pair's last step went δ further
    /// (δ Gaussian, this standard deviation in m per axis, drawn afresh each epoch), so its
    /// previous action is a′ + δ, its end effector (and a held object) is δ off the
    /// demonstrated path, and its target is the same next position: the action a − δ (0: none,
    /// the default). A policy acting in closed loop leaves the demonstrations' states; this
    /// shows it the way back.
    pub corrective_noise: f64,
    /// The share of the training pairs that get the corrective noise, drawn afresh for each
    /// pair each epoch (1: every pair, the default); the others are learnt as demonstrated.
    pub corrective_fraction: f64,
    /// A file of actions to learn instead of the perceived ones ([`read_labels`]; null: the
    /// perceived end effector's steps, the default): per episode, keyed `"<subject>/<seed>"`,
    /// one action (m) or null per step; a step with an action learns it, a step with null its
    /// perceived action. E.g. an inverse model of perception's estimates
    /// (`python/examples/perception_inverse.py --write-labels`).
    pub labels: Option<String>,
}

impl BcConfig {
    /// The policy's extras.
    pub fn extras(&self) -> Extras {
        Extras {
            previous_action: self.previous_action,
            held: self.held,
            tray: self.tray,
            tray_unblemished: self.tray_unblemished,
            fill: self.fill,
            held_object: self.held_object,
            relative_object: self.relative_object,
        }
    }

    /// Checks the settings the learner itself does not: the denoising weight.
    pub fn validate(&self) -> Result<()> {
        if let Some(l) = self.denoise
            && !(l > 0.0 && l <= 0.1)
        {
            return Err(Error::invalid("config", format!("denoise = {l}: the weight must be in (0, 0.1] m, or null")));
        }
        if self.tray_unblemished && !self.tray {
            return Err(Error::invalid("config", "tray_unblemished = true needs tray = true"));
        }
        if !(1..=16).contains(&self.ensemble) {
            return Err(Error::invalid("config", format!("ensemble = {}: must be in 1..=16", self.ensemble)));
        }
        if self.distill && self.ensemble < 2 {
            return Err(Error::invalid(
                "config",
                format!("distill: needs an ensemble of at least 2 networks to distil (ensemble = {})", self.ensemble),
            ));
        }
        let c = self.corrective_noise;
        if !(0.0..=0.1).contains(&c) {
            return Err(Error::invalid(
                "config",
                format!("corrective_noise = {c}: the standard deviation must be in [0, 0.1] m"),
            ));
        }
        let f = self.corrective_fraction;
        if !(f > 0.0 && f <= 1.0) {
            return Err(Error::invalid(
                "config",
                format!("corrective_fraction = {f}: the share of pairs must be in (0, 1]"),
            ));
        }
        Ok(())
    }

    /// Checks the settings against the task: the tray extra is the onion line's, the fill
    /// extra the pouring table's.
    pub fn check_task(&self, kind: virl_scenes::SceneKind) -> Result<()> {
        if self.fill && kind != virl_scenes::SceneKind::Pour {
            return Err(Error::invalid(
                "config",
                format!("fill = true: the fill extra is the bottles' liquid; the {} task has none", kind.name()),
            ));
        }
        if self.tray && kind != virl_scenes::SceneKind::Onion {
            return Err(Error::invalid(
                "config",
                format!("tray = true: the tray extra is the onion line's good tray; the {} task has none", kind.name()),
            ));
        }
        Ok(())
    }

    /// The networks trained: the ensemble's, and the distilled one with `distill`.
    pub fn networks_trained(&self) -> usize {
        self.ensemble.max(1) + usize::from(self.distill)
    }

    /// The networks the policy acts by: one when distilled, else the ensemble's.
    pub fn networks_kept(&self) -> usize {
        if self.distill { 1 } else { self.ensemble.max(1) }
    }

    /// How the perceived positions are smoothed.
    pub fn smoothing(&self) -> Smoothing {
        Smoothing {
            savitzky_golay: self.smooth,
            total_variation: self.denoise,
            targets_only: self.denoise_targets_only,
            held_object: self.held_object,
        }
    }
}

impl Default for BcConfig {
    fn default() -> Self {
        BcConfig {
            learning_rate: 1e-3,
            batch_size: 256,
            max_epochs: 200,
            patience: 15,
            validation: 0.15,
            hidden: vec![64, 64],
            previous_action: false,
            held: false,
            tray: false,
            tray_unblemished: false,
            fill: false,
            calibrate: true,
            held_object: false,
            relative_object: false,
            smooth: false,
            denoise: None,
            denoise_targets_only: false,
            ensemble: 1,
            ensemble_vote: EnsembleVote::Mean,
            distill: false,
            corrective_noise: 0.0,
            corrective_fraction: 1.0,
            labels: None,
        }
    }
}

/// How the networks of a cloned ensemble ([`BcConfig::ensemble`]) act together.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EnsembleVote {
    /// The mean of their actions.
    #[default]
    Mean,
    /// The median of their actions on each axis (with an even count, the mean of the two
    /// middle values): a network or two that disagree with the others (off the demonstrations'
    /// states, where the networks learnt different things) do not pull the action with them.
    /// With two networks it is the mean.
    Median,
}

/// A cloned policy: the network and its normalisation.
pub struct BcPolicy {
    /// The network (its mean head is the policy).
    pub net: ActorCritic,
    /// Its plain-Rust snapshot.
    pub snapshot: Snapshot,
    /// State normalisation.
    pub input: Normalizer,
    /// Action normalisation.
    pub output: Normalizer,
    /// What the input holds after the state.
    pub extras: Extras,
    /// The ensemble's other networks (`ensemble` − 1 of them; the policy acts by the mean
    /// or the median of all their actions, as `vote` says).
    pub members: Vec<Member>,
    /// How the networks act together.
    pub vote: EnsembleVote,
}

/// One more network of a cloned ensemble, with its own normalisation.
pub struct Member {
    /// The network.
    pub net: ActorCritic,
    /// Its plain-Rust snapshot.
    pub snapshot: Snapshot,
    /// State normalisation.
    pub input: Normalizer,
    /// Action normalisation.
    pub output: Normalizer,
}

/// The mean action of a network at an input, through its normalisation.
fn net_act(snapshot: &Snapshot, input: &Normalizer, output: &Normalizer, x: &[f64]) -> [f64; 3] {
    let mut v: Vec<f32> = x.iter().map(|v| *v as f32).collect();
    input.apply(&mut v);
    let mut m: Vec<f32> =
        snapshot.mean(&v.iter().map(|v| *v as f64).collect::<Vec<_>>()).iter().map(|v| *v as f32).collect();
    output.invert(&mut m);
    [m[0] as f64, m[1] as f64, m[2] as f64]
}

/// A policy over the perceived state and its extras: what LBA and task success evaluate
/// (cloned and AIRL policies, MAP-BIRL's tabular policy).
pub trait StatePolicy {
    /// What its input holds after the state.
    fn extras(&self) -> Extras;

    /// Its action at an input ([`Extras::input`]).
    fn act(&self, x: &[f64]) -> [f64; 3];

    /// Its input when it acts in an environment: the observation's features, its `held` and
    /// `fill` ([`observation_fill`]), the tray's quadrants in the environment's scene, and the
    /// last action taken. `None` when `obs` is not one of the task's.
    fn input_from_obs(&self, env: &virl_env::TaskEnv, obs: &[f64], previous: &[f64; 3]) -> Option<Vec<f64>> {
        let mut f = observation_features(env.kind(), obs)?;
        let held = obs.get(virl_env::Observation::HELD).copied()?;
        if self.extras().held_object {
            held_object_ee(&mut f, held > 0.5);
        }
        let fill = observation_fill(env, obs)?;
        let tray = if self.extras().tray { env.scene().map(scene_tray)? } else { [0.0; TRAY_DIM] };
        Some(self.extras().input(&f, held, fill, &tray, previous))
    }
}

impl StatePolicy for BcPolicy {
    fn extras(&self) -> Extras {
        self.extras
    }

    fn act(&self, x: &[f64]) -> [f64; 3] {
        BcPolicy::act(self, x)
    }
}

impl BcPolicy {
    /// The policy's input when it acts in an environment (see [`StatePolicy::input_from_obs`]).
    pub fn input_from_obs(&self, env: &virl_env::TaskEnv, obs: &[f64], previous: &[f64; 3]) -> Option<Vec<f64>> {
        StatePolicy::input_from_obs(self, env, obs, previous)
    }

    /// The policy's action at an input (the state, and the previous action if it takes one).
    pub fn act(&self, x: &[f64]) -> [f64; 3] {
        let first = net_act(&self.snapshot, &self.input, &self.output, x);
        if self.members.is_empty() {
            return first;
        }
        if self.vote == EnsembleVote::Median {
            let mut all = Vec::with_capacity(1 + self.members.len());
            all.push(first);
            all.extend(self.members.iter().map(|m| net_act(&m.snapshot, &m.input, &m.output, x)));
            return std::array::from_fn(|j| {
                let mut v: Vec<f64> = all.iter().map(|a| a[j]).collect();
                v.sort_by(f64::total_cmp);
                let n = v.len();
                if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
            });
        }
        let mut sum = first;
        for m in &self.members {
            let a = net_act(&m.snapshot, &m.input, &m.output, x);
            (0..3).for_each(|j| sum[j] += a[j]);
        }
        let n = (1 + self.members.len()) as f64;
        sum.map(|v| v / n)
    }
}

/// Fits a policy to the episodes' pairs; returns it and the validation loss per epoch.
pub fn train_bc(episodes: &[Pairs], cfg: &BcConfig, seed: u64, device: &Device) -> Result<(BcPolicy, Vec<f64>)> {
    train_bc_with(episodes, cfg, seed, device, None, |_, _| {})
}

/// Where [`train_bc_with`] keeps its checkpoint, and whether it continues from it.
#[derive(Clone, Copy, Debug)]
pub struct BcCheckpoint<'a> {
    /// The folder: `latest.bpk`, `best.bpk`, `adam.bin` (Adam's state) and `state.json`, written after
    /// every epoch (each beside its name and renamed; `state.json` last).
    pub dir: &'a Path,
    /// Continue from the checkpoint there (an error if there is none, or if it was made with
    /// other settings or another seed).
    pub resume: bool,
}

/// The cloning loop's state between epochs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct BcLoopState {
    config: BcConfig,
    seed: u64,
    pairs: usize,
    epochs: usize,
    best_loss: f64,
    stalled: usize,
    curve: Vec<f64>,
    stopped: bool,
    /// A distilled network's: its ensemble's fingerprint ([`Teacher::fingerprint`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    teacher: Option<u64>,
}

/// [`train_bc`] with a checkpoint after every epoch; with `resume`, the run continues from it
/// to the same weights, bit for bit, as an uninterrupted run (the minibatch shuffles of the
/// epochs done are replayed); a resumed run may set another `max_epochs` (to train on). An interrupt (Ctrl-C, SIGTERM) stops after the epoch in progress
/// with the checkpoint kept, and is an error that says so.
///
/// With `ensemble` K > 1 network k is trained from seed `seed + k` with its checkpoint in
/// `checkpoints/member-k` (network 0 in the folder itself), the networks side by side on the
/// thread pool's threads (each network whole on one thread, so each is the same whatever the
/// thread count); the curve returned is network 0's. `progress(epochs, most)` counts the epochs
/// of all the networks (`most`: `max_epochs` each).
pub fn train_bc_with(
    episodes: &[Pairs],
    cfg: &BcConfig,
    seed: u64,
    device: &Device,
    checkpoint: Option<BcCheckpoint<'_>>,
    progress: impl FnMut(usize, usize) + Send,
) -> Result<(BcPolicy, Vec<f64>)> {
    use rayon::prelude::*;
    use std::sync::atomic::{AtomicUsize, Ordering};
    cfg.validate()?;
    let most = cfg.max_epochs * cfg.networks_trained();
    let epochs: Vec<AtomicUsize> = (0..cfg.ensemble).map(|_| AtomicUsize::new(0)).collect();
    let progress = std::sync::Mutex::new(progress);
    let results: Vec<Result<(BcPolicy, Vec<f64>)>> = (0..cfg.ensemble)
        .into_par_iter()
        .map(|k| {
            let member = checkpoint.filter(|_| k > 0).map(|c| c.dir.join(format!("member-{k}")));
            let at = checkpoint.map(|c| BcCheckpoint { dir: member.as_deref().unwrap_or(c.dir), resume: c.resume });
            train_one(episodes, cfg, seed.wrapping_add(k as u64), device, at, None, &mut |e: usize| {
                epochs[k].store(e, Ordering::Relaxed);
                let done = epochs.iter().map(|n| n.load(Ordering::Relaxed)).sum();
                (progress.lock().unwrap_or_else(|p| p.into_inner()))(done, most);
            })
        })
        .collect();
    let mut results = results.into_iter();
    let (mut first, curve) = results.next().expect("at least one network")?;
    first.vote = cfg.ensemble_vote;
    for r in results {
        let (p, _) = r?;
        first.members.push(Member { net: p.net, snapshot: p.snapshot, input: p.input, output: p.output });
    }
    if !cfg.distill {
        return Ok((first, curve));
    }
    // The ensemble distilled into one network, checkpointed in `checkpoints/student`.
    let teacher = Teacher::of(&first)?;
    let student = checkpoint.map(|c| c.dir.join("student"));
    let at = checkpoint.map(|c| BcCheckpoint { dir: student.as_deref().unwrap_or(c.dir), resume: c.resume });
    let done: usize = epochs.iter().map(|n| n.load(Ordering::Relaxed)).sum();
    let seed = seed.wrapping_add(cfg.ensemble as u64);
    train_one(episodes, cfg, seed, device, at, Some(&teacher), &mut |e: usize| {
        (progress.lock().unwrap_or_else(|p| p.into_inner()))(done + e, most);
    })
}

/// The networks of a cloned ensemble as a distilled network learns from them
/// ([`BcConfig::distill`]): each network's weights as plain numbers with its normalisation.
struct Teacher {
    nets: Vec<(crate::nn::native::NativeMlp, Normalizer, Normalizer)>,
    vote: EnsembleVote,
}

impl Teacher {
    fn of(policy: &BcPolicy) -> Result<Teacher> {
        let mut nets = vec![(policy.net.native_net(Part::Actor)?, policy.input.clone(), policy.output.clone())];
        for m in &policy.members {
            nets.push((m.net.native_net(Part::Actor)?, m.input.clone(), m.output.clone()));
        }
        Ok(Teacher { nets, vote: policy.vote })
    }

    /// A fingerprint of the networks' weights and normalisation (FNV-1a over their bytes).
    fn fingerprint(&self) -> u64 {
        let mut bytes = Vec::new();
        for (net, input, output) in &self.nets {
            for l in &net.layers {
                l.w.iter().chain(&l.b).for_each(|v| bytes.extend(v.to_le_bytes()));
            }
            for n in [input, output] {
                n.mean.iter().chain(&n.std).for_each(|v| bytes.extend(v.to_le_bytes()));
            }
        }
        virl_env::demos::fnv_u64(&bytes)
    }

    /// The ensemble's actions (m, `[rows, 3]`) at `rows` inputs `x` (as the policy takes them,
    /// not normalised), each network's by one batched pass, combined as [`BcPolicy::act`] does.
    fn act(&self, x: &[f32], rows: usize) -> Result<Vec<f32>> {
        let mut all = Vec::with_capacity(self.nets.len());
        for (net, input, output) in &self.nets {
            let mut v = x.to_vec();
            input.apply(&mut v);
            let mut out = net.forward_tape(&v, rows)?.out;
            output.invert(&mut out);
            all.push(out);
        }
        let n = all.len();
        let mut column = vec![0.0f32; n];
        Ok((0..rows * 3)
            .map(|i| {
                column.iter_mut().zip(&all).for_each(|(c, a)| *c = a[i]);
                match self.vote {
                    EnsembleVote::Mean => column.iter().map(|v| *v as f64).sum::<f64>() as f32 / n as f32,
                    EnsembleVote::Median => {
                        column.sort_by(f32::total_cmp);
                        if n % 2 == 1 { column[n / 2] } else { 0.5 * (column[n / 2 - 1] + column[n / 2]) }
                    }
                }
            })
            .collect())
    }
}

/// One network of [`train_bc_with`].
fn train_one(
    episodes: &[Pairs],
    cfg: &BcConfig,
    seed: u64,
    device: &Device,
    checkpoint: Option<BcCheckpoint<'_>>,
    teacher: Option<&Teacher>,
    progress: &mut dyn FnMut(usize),
) -> Result<(BcPolicy, Vec<f64>)> {
    if episodes.len() < 2 {
        return Err(Error::invalid(
            "demos",
            format!("{} episodes: behaviour cloning needs at least 2", episodes.len()),
        ));
    }
    let mut order: Vec<usize> = (0..episodes.len()).collect();
    order.shuffle(&mut StdRng::seed_from_u64(seed));
    let n_val = ((episodes.len() as f64 * cfg.validation).round() as usize).clamp(1, episodes.len() - 1);
    let val = merge(&order[..n_val].iter().map(|&i| episodes[i].clone()).collect::<Vec<_>>());
    let train = merge(&order[n_val..].iter().map(|&i| episodes[i].clone()).collect::<Vec<_>>());
    if train.is_empty() || val.is_empty() {
        return Err(Error::invalid("demos", "no perceived (state, action) pairs to learn from"));
    }
    let extras = cfg.extras();
    let dim = extras.dim();
    let flat = |p: &Pairs| (0..p.len()).flat_map(|i| p.input(i, extras)).map(|x| x as f32).collect::<Vec<f32>>();
    let flat3 = |v: &[[f64; 3]]| v.iter().flatten().map(|x| *x as f32).collect::<Vec<f32>>();
    let (mut xt, mut yt, mut xv, mut yv) = (flat(&train), flat3(&train.actions), flat(&val), flat3(&val.actions));
    // A distilled network learns the ensemble's actions instead (at the noisy inputs too, below).
    if let Some(t) = teacher {
        (yt, yv) = (t.act(&xt, train.len())?, t.act(&xv, val.len())?);
    }
    let input = Normalizer::fit(&xt, dim);
    let output = Normalizer::fit(&yt, 3);
    input.apply(&mut xt);
    input.apply(&mut xv);
    output.apply(&mut yt);
    output.apply(&mut yv);
    let net_cfg = ActorCriticConfig::new(dim, 3).with_hidden(cfg.hidden.clone());
    let mut net = net_cfg.init_seeded(seed, device);
    let mut best = net.clone();
    let mut optim = Adam::new(1e-5, None);
    let mut state = BcLoopState {
        config: cfg.clone(),
        seed,
        pairs: train.len(),
        epochs: 0,
        best_loss: f64::INFINITY,
        stalled: 0,
        curve: Vec::new(),
        stopped: false,
        teacher: teacher.map(Teacher::fingerprint),
    };
    // A distilled network's checkpoint is of the ensemble it learnt from: when a resumed run's
    // ensemble trained on (more epochs asked), it learns afresh from the new one.
    let stale = |c: &BcCheckpoint<'_>| -> bool {
        teacher.is_some()
            && virl_env::fsio::read_text(&c.dir.join("state.json"), 64 << 20)
                .ok()
                .and_then(|t| serde_json::from_str::<BcLoopState>(&t).ok())
                .is_some_and(|saved| saved.teacher != state.teacher)
    };
    if let Some(c) = checkpoint.filter(|c| c.resume && !stale(c)) {
        let state_path = c.dir.join("state.json");
        if !state_path.is_file() {
            return Err(Error::file(c.dir, "--resume: no checkpoint here (state.json missing)"));
        }
        let saved: BcLoopState = serde_json::from_str(&virl_env::fsio::read_text(&state_path, 64 << 20)?)
            .map_err(|e| Error::file(&state_path, format!("not a cloning checkpoint: {e}")))?;
        // A resumed run may go on for more (or fewer) epochs; everything else must match.
        let same = BcConfig { max_epochs: cfg.max_epochs, ..saved.config.clone() };
        if (&same, saved.seed, saved.pairs) != (cfg, seed, train.len()) {
            return Err(Error::file(
                &state_path,
                "the checkpoint was made with other settings, another seed or other demonstrations: train afresh (--force) instead",
            ));
        }
        let load = |name: &str| crate::nn::train::load_module(net_cfg.init_seeded(0, device), &c.dir.join(name));
        (net, best) = (load("latest.bpk")?, load("best.bpk")?);
        optim = optim.load(&c.dir.join("adam.bin"))?;
        state = saved;
    }
    let mut shuffle = StdRng::seed_from_u64(seed ^ 0xbc);
    let mut idx: Vec<usize> = (0..train.len()).collect();
    // A resumed run replays the shuffles of the epochs done, so its minibatches are the
    // uninterrupted run's.
    for _ in 0..state.epochs {
        idx.shuffle(&mut shuffle);
    }
    // The policy mean network as plain numbers, stepped directly; burn's copy is brought up to
    // date once an epoch, for the validation loss and the checkpoint.
    let mut actor = net.native_net(Part::Actor)?;
    for _ in state.epochs..cfg.max_epochs {
        if state.stopped {
            break;
        }
        if virl_env::fsio::interrupted() {
            return Err(crate::nn::train::interrupted(&format!("{} epochs", state.epochs), checkpoint.map(|c| c.dir)));
        }
        idx.shuffle(&mut shuffle);
        // The corrective noise: its own generator per epoch, so a resumed run draws the
        // uninterrupted run's.
        let mut noise = StdRng::seed_from_u64(seed ^ 0x9a0e ^ ((state.epochs as u64) << 20));
        for chunk in idx.chunks(cfg.batch_size.max(1)) {
            let (mut x, mut y) = (gather(&xt, chunk, dim), gather(&yt, chunk, 3));
            if cfg.corrective_noise > 0.0 {
                augment(&mut x, &mut y, chunk, dim, &train, &input, &output, cfg, &mut noise);
                if let Some(t) = teacher {
                    let mut raw = x.clone();
                    input.invert(&mut raw);
                    y = t.act(&raw, chunk.len())?;
                    output.apply(&mut y);
                }
            }
            let (_, grads) = actor.mse_and_grads(&x, &y, chunk.len())?;
            actor.adam_step(&mut optim, cfg.learning_rate, &grads, 0)?;
        }
        net = net.with_native_net(Part::Actor, &actor);
        // The validation loss without autodiff: a forward pass whose graph no backward pass
        // consumes would be kept (5 MB an epoch on the onion folders, 24 GB for ten 256-256
        // networks).
        let (valid, plain) = (net.valid(), device.clone().without_autodiff());
        let on_plain =
            |v: &[f32], d: usize| Tensor::<2>::from_data(TensorData::new(v.to_vec(), [val.len(), d]), &plain);
        let v = (valid.mean(on_plain(&xv, dim)) - on_plain(&yv, 3)).powi_scalar(2).mean();
        let v = v.into_scalar::<f32>() as f64;
        state.curve.push(v);
        state.epochs += 1;
        if v < state.best_loss {
            (state.best_loss, best, state.stalled) = (v, net.clone(), 0);
        } else {
            state.stalled += 1;
            state.stopped = state.stalled >= cfg.patience;
        }
        if let Some(c) = checkpoint {
            save_checkpoint(c.dir, &net, &best, &optim, &state)?;
        }
        progress(state.epochs);
    }
    let snapshot = best.snapshot()?;
    Ok((
        BcPolicy { net: best, snapshot, input, output, extras, members: Vec::new(), vote: EnsembleVote::Mean },
        state.curve,
    ))
}

/// Rows `idx` of `x` (rows of `d` features), in that order.
fn gather(x: &[f32], idx: &[usize], d: usize) -> Vec<f32> {
    idx.iter().flat_map(|&i| x[i * d..(i + 1) * d].iter().copied()).collect()
}

/// Adds the corrective noise ([`BcConfig::corrective_noise`]) to one minibatch's normalised
/// inputs `x` and targets `y`, rows of the training pairs `chunk`.
#[allow(clippy::too_many_arguments)]
fn augment(
    x: &mut [f32],
    y: &mut [f32],
    chunk: &[usize],
    dim: usize,
    train: &Pairs,
    input: &Normalizer,
    output: &Normalizer,
    cfg: &BcConfig,
    noise: &mut StdRng,
) {
    for (r, &i) in chunk.iter().enumerate() {
        // Only a share of the pairs, when `corrective_fraction` says so (at 1 nothing is drawn,
        // so the draws are those of a run before the setting existed).
        if cfg.corrective_fraction < 1.0 && noise.random::<f64>() >= cfg.corrective_fraction {
            continue;
        }
        let (row, target) = (&mut x[r * dim..(r + 1) * dim], &mut y[r * 3..(r + 1) * 3]);
        // The last step went δ further than it did (the previous action a′ + δ), so the end
        // effector is off its path by δ, a held object with it; the target is the same next
        // position, so the action is a − δ.
        let held = train.held[i] > 0.5 && train.states[i][6] > 0.5;
        // Relative to the end effector, a held object stays where it was and one lying there
        // moves by −δ.
        let seen = train.states[i][6] > 0.5;
        for j in 0..3 {
            let d = cfg.corrective_noise * crate::rl::rollout::normal(noise);
            row[j] += (d / input.std[j]) as f32;
            if cfg.relative_object {
                if seen && !held {
                    row[3 + j] -= (d / input.std[3 + j]) as f32;
                }
            } else if held {
                row[3 + j] += (d / input.std[3 + j]) as f32;
            }
            if cfg.previous_action {
                row[dim - 3 + j] += (d / input.std[dim - 3 + j]) as f32;
            }
            target[j] -= (d / output.std[j]) as f32;
        }
    }
}

fn save_checkpoint(dir: &Path, net: &ActorCritic, best: &ActorCritic, optim: &Adam, state: &BcLoopState) -> Result<()> {
    use virl_env::fsio::{Existing, write_atomic};
    std::fs::create_dir_all(dir).map_err(|e| Error::file(dir, format!("cannot create: {e}")))?;
    crate::nn::train::save_weights(net, &dir.join("latest.bpk"))?;
    crate::nn::train::save_weights(best, &dir.join("best.bpk"))?;
    optim.save(&dir.join("adam.bin"))?;
    let text = serde_json::to_vec_pretty(state).expect("the loop state serialises");
    Ok(write_atomic(&dir.join("state.json"), &text, Existing::Replace)?)
}

/// LBA of a policy on held-out pairs, with its baselines.
#[derive(Clone, Debug, Serialize)]
pub struct Evaluation {
    /// LBA at the perceived state against the expert's true action.
    pub lba: f64,
    /// LBA at the expert's true state.
    pub lba_true_state: Option<f64>,
    /// Mean cosine similarity with the expert's true actions.
    pub cosine: Option<f64>,
    /// For comparison with measurements on real video, where the expert's true action is not
    /// known: the agreement at the perceived state with the perceived (filled) action's class,
    /// over the steps that have one.
    pub lba_perceived_action: f64,
    /// LBA of always answering the training actions' most frequent class.
    pub majority_lba: f64,
    /// LBA of uniform random actions in the training actions' range.
    pub random_lba: f64,
    /// Steps evaluated.
    pub steps: usize,
    /// Episodes evaluated.
    pub episodes: usize,
}

/// What the baselines need from the training data: the most frequent action class and the
/// largest action component.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Baselines {
    /// The training actions' most frequent class.
    pub majority_class: usize,
    /// The largest |component| of the training actions, m.
    pub action_limit: f64,
}

impl Baselines {
    /// From training episodes.
    pub fn of(training: &[Pairs]) -> Baselines {
        let train = merge(training);
        Baselines {
            majority_class: majority_class(&train.actions, DEADBAND).unwrap_or(13),
            action_limit: train.actions.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs())).max(DEADBAND),
        }
    }
}

/// Evaluates `policy` on `episodes` (held out), with the baselines of its training data.
pub fn evaluate<P: StatePolicy + ?Sized>(
    policy: &P,
    episodes: &[Pairs],
    baselines: &Baselines,
    seed: u64,
) -> Result<Evaluation> {
    let test = merge(episodes);
    let keep: Vec<usize> = (0..test.len()).filter(|&i| test.true_actions[i].is_some()).collect();
    if keep.is_empty() {
        return Err(Error::invalid("demos", "no steps with the expert's true action to evaluate against"));
    }
    let expert: Vec<[f64; 3]> = keep.iter().map(|&i| test.true_actions[i].expect("kept")).collect();
    let prev = policy.extras();
    let acted: Vec<[f64; 3]> = keep.iter().map(|&i| policy.act(&test.input(i, prev))).collect();
    let a = agreement(&acted, &expert, DEADBAND).expect("non-empty");
    let true_pairs: Vec<([f64; 3], [f64; 3])> =
        keep.iter().filter_map(|&i| Some((policy.act(&test.true_input(i, prev)?), test.true_actions[i]?))).collect();
    let lba_true_state = (!true_pairs.is_empty()).then(|| {
        let (p, e): (Vec<_>, Vec<_>) = true_pairs.into_iter().unzip();
        agreement(&p, &e, DEADBAND).expect("non-empty").lba
    });
    let (majority, limit) = (baselines.majority_class, baselines.action_limit);
    let all: Vec<[f64; 3]> = (0..test.len()).map(|i| policy.act(&test.input(i, prev))).collect();
    let lba_perceived_action = agreement(&all, &test.actions, DEADBAND).map_or(0.0, |a| a.lba);
    Ok(Evaluation {
        lba: a.lba,
        lba_true_state,
        cosine: a.cosine,
        lba_perceived_action,
        majority_lba: class_share(&expert, majority, DEADBAND),
        random_lba: random_lba(&expert, limit, DEADBAND, seed),
        steps: keep.len(),
        episodes: episodes.len(),
    })
}

/// The file beside a cloned policy's weights.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BcFile {
    /// The task.
    pub task: String,
    /// The settings.
    pub config: BcConfig,
    /// State normalisation.
    pub input: Normalizer,
    /// Action normalisation.
    pub output: Normalizer,
    /// The baselines' training statistics.
    pub baselines: Baselines,
    /// Validation loss per epoch.
    pub validation_loss: Vec<f64>,
    /// The seed.
    pub seed: u64,
    /// The hand-to-grasp-point calibration applied to the perceived end effector, m.
    #[serde(default)]
    pub ee_offset: [f64; 3],
    /// The learner that made it (`bc`, `airl`).
    #[serde(default = "bc_algo")]
    pub algo: String,
    /// An ensemble's other networks' normalisation, in order (their weights in
    /// `policy_1.bpk`, …); empty for one network.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub members: Vec<MemberFile>,
}

/// An ensemble member's normalisation in `bc.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MemberFile {
    /// State normalisation.
    pub input: Normalizer,
    /// Action normalisation.
    pub output: Normalizer,
}

impl MemberFile {
    /// The normalisation of each of `policy`'s other networks.
    pub fn of(policy: &BcPolicy) -> Vec<MemberFile> {
        policy.members.iter().map(|m| MemberFile { input: m.input.clone(), output: m.output.clone() }).collect()
    }
}

fn bc_algo() -> String {
    "bc".into()
}

/// Saves a policy into `dir` (`policy.bpk`, `bc.json`), each file written beside and renamed.
pub fn save(dir: &Path, policy: &BcPolicy, file: &BcFile) -> Result<()> {
    use virl_env::fsio::{Existing, write_atomic};
    std::fs::create_dir_all(dir).map_err(|e| Error::file(dir, format!("cannot create: {e}")))?;
    crate::nn::train::save_weights(&policy.net, &dir.join("policy.bpk"))?;
    for (k, m) in policy.members.iter().enumerate() {
        crate::nn::train::save_weights(&m.net, &dir.join(format!("policy_{}.bpk", k + 1)))?;
    }
    let text = serde_json::to_vec_pretty(file).expect("serialises");
    Ok(write_atomic(&dir.join("bc.json"), &text, Existing::Replace)?)
}

/// Loads a policy saved by [`save`]; a missing or corrupt file is an error naming it.
pub fn load(dir: &Path, device: &Device) -> Result<(BcPolicy, BcFile)> {
    let meta = dir.join("bc.json");
    let file: BcFile = serde_json::from_str(&virl_env::fsio::read_text(&meta, 64 << 20)?)
        .map_err(|e| Error::file(&meta, format!("not a policy file: {e}")))?;
    let extras = file.config.extras();
    let dim = extras.dim();
    if file.input.mean.len() != dim || file.output.mean.len() != 3 {
        return Err(Error::file(&meta, "the normalisation does not fit the policy's states and actions"));
    }
    if file.members.len() + 1 != file.config.networks_kept()
        || file.members.iter().any(|m| m.input.mean.len() != dim || m.output.mean.len() != 3)
    {
        return Err(Error::file(
            &meta,
            format!(
                "members: {} other networks' normalisation for a policy of {} networks (each fitting the policy's states and actions)",
                file.members.len(),
                file.config.networks_kept()
            ),
        ));
    }
    let load_net = |name: &str| -> Result<ActorCritic> {
        let weights = dir.join(name);
        if !weights.is_file() {
            return Err(Error::file(&weights, "missing (or not a regular file)"));
        }
        ActorCriticConfig::new(dim, 3)
            .with_hidden(file.config.hidden.clone())
            .init_seeded(0, device)
            .try_load_file(&weights)
            .map_err(|e| {
                Error::file(
                    &weights,
                    format!("cannot load the weights (truncated, edited, or of another network): {e:?}"),
                )
            })
    };
    let net = load_net("policy.bpk")?;
    let snapshot = net.snapshot()?;
    let mut members = Vec::with_capacity(file.members.len());
    for (k, m) in file.members.iter().enumerate() {
        let net = load_net(&format!("policy_{}.bpk", k + 1))?;
        members.push(Member { snapshot: net.snapshot()?, net, input: m.input.clone(), output: m.output.clone() });
    }
    let vote = file.config.ensemble_vote;
    Ok((
        BcPolicy { net, snapshot, input: file.input.clone(), output: file.output.clone(), extras, members, vote },
        file,
    ))
}

/// The share of a folder's simulated episodes that the policy completes itself, on the ground
/// truth: each episode's scene settings and seed, hand mode, the demonstrations' horizon and
/// early termination, the policy acting on the environment's observation (and its previous
/// action if it takes one). Imported recordings have no scene to replay and are left out;
/// `None` when no episode is left.
pub fn task_success<P: StatePolicy + Sync + ?Sized>(policy: &P, dir: &Path) -> Result<Option<f64>> {
    Ok(task_outcome(policy, dir)?.map(|o| o.success))
}

/// What the policy achieves acting alone on a folder's simulated episodes (see [`task_success`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TaskOutcome {
    /// Share of the episodes completed.
    pub success: f64,
    /// Share of all the episodes' objects dealt with (placed or poured, right or wrong).
    pub objects_dealt_with: f64,
    /// Episodes run.
    pub episodes: usize,
    /// The seeds of the episodes not completed, in the folder's order (each replays with
    /// `virl trace` or the scene's seed).
    pub failed_seeds: Vec<u64>,
}

/// [`task_success`] with the share of objects dealt with.
pub fn task_outcome<P: StatePolicy + Sync + ?Sized>(policy: &P, dir: &Path) -> Result<Option<TaskOutcome>> {
    use rayon::prelude::*;
    let summary = validate_dir(dir)?;
    // The episodes run side by side and are added up in the folder's order: the same numbers
    // whatever the thread count.
    let runs: Vec<Option<(u64, virl_env::StepInfo)>> =
        summary.files.par_iter().map(|f| replay_acting(policy, f)).collect::<Result<_>>()?;
    let (mut episodes, mut successes, mut dealt, mut objects) = (0usize, 0usize, 0usize, 0usize);
    let mut failed_seeds = Vec::new();
    for (seed, info) in runs.iter().flatten() {
        episodes += 1;
        successes += usize::from(info.success);
        dealt += info.dealt_with;
        objects += info.objects;
        if !info.success {
            failed_seeds.push(*seed);
        }
    }
    Ok((episodes > 0).then(|| TaskOutcome {
        success: successes as f64 / episodes as f64,
        objects_dealt_with: dealt as f64 / objects.max(1) as f64,
        episodes,
        failed_seeds,
    }))
}

/// The policy acting alone in the scene of one demonstration file (see [`task_success`]):
/// the episode's seed and its last step's info, `None` for an imported recording.
fn replay_acting<P: StatePolicy + ?Sized>(policy: &P, f: &Path) -> Result<Option<(u64, virl_env::StepInfo)>> {
    use virl_env::{Env, TaskConfig, TaskEnv};
    let demo = read_demo(f)?;
    if demo.source != "simulated" {
        return Ok(None);
    }
    let kind = virl_scenes::SceneKind::from_name(&demo.task)?;
    let mut spec = virl_scenes::SceneSpec::defaults(kind);
    for (k, v) in &demo.spec {
        spec.set(k, *v, &f.display().to_string())?;
    }
    let config =
        TaskConfig { horizon: virl_env::demos::DEMO_HORIZON, early_termination: true, ..TaskConfig::default() };
    let mut env = TaskEnv::new(spec, virl_scenes::EffectorMode::Hand, config)?;
    let (mut obs, _) = env.reset(Some(demo.seed))?;
    // The replay starts where the demonstration did.
    if let Some(first) = demo.steps.first().and_then(|s| s.s_star.as_ref())
        && first.iter().zip(&obs).any(|(a, b)| (a - b).abs() > 1e-6)
    {
        return Err(Error::file(f, "its scene does not replay: the first state differs from the recorded one"));
    }
    let mut previous = [0.0; 3];
    loop {
        if virl_env::fsio::interrupted() {
            return Err(Error::invalid("task success", "interrupted"));
        }
        let x = policy
            .input_from_obs(&env, &obs, &previous)
            .ok_or_else(|| Error::invalid("task success", "the observation is not the task's"))?;
        let a = policy.act(&x);
        let (step, next) = step_acting(&mut env, policy.extras(), &obs, &a)?;
        (obs, previous) = (step.obs, next);
        if step.terminated || step.truncated {
            return Ok(Some((demo.seed, step.info)));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corrective_noise_puts_the_last_step_delta_further_and_the_target_back_by_it() {
        // Two pairs: the hand empty, then holding the object of interest.
        let mut p = Pairs::default();
        for held in [0.0, 1.0] {
            p.states.push([0.4, 0.1, 1.1, 0.5, 0.2, 1.0, 1.0, 0.0, 1.0, 0.0]);
            p.actions.push([0.01, -0.02, 0.0]);
            p.prev_actions.push([0.02, 0.0, -0.01]);
            p.held.push(held);
            p.tray.push([0.0; TRAY_DIM]);
            p.fill.push(1.0);
        }
        let cfg = BcConfig { held: true, previous_action: true, corrective_noise: 0.01, ..BcConfig::default() };
        let extras = cfg.extras();
        let dim = extras.dim();
        let input = Normalizer { mean: vec![0.1; dim], std: (0..dim).map(|c| 0.5 + 0.1 * c as f64).collect() };
        let output = Normalizer { mean: vec![0.0; 3], std: vec![0.03, 0.04, 0.05] };
        let mut xt: Vec<f32> = (0..2).flat_map(|i| p.input(i, extras)).map(|v| v as f32).collect();
        let mut yt: Vec<f32> = p.actions.iter().flatten().map(|v| *v as f32).collect();
        input.apply(&mut xt);
        output.apply(&mut yt);
        let draw = |seed| {
            let (mut x, mut y) = (xt.clone(), yt.clone());
            augment(&mut x, &mut y, &[0, 1], dim, &p, &input, &output, &cfg, &mut StdRng::seed_from_u64(seed));
            (x, y)
        };
        let (x, y) = draw(3);
        // Back in metres: the offsets of the end effector, the previous action and the target.
        let moved = |r: usize, c: usize| (x[r * dim + c] - xt[r * dim + c]) as f64 * input.std[c];
        for r in 0..2 {
            for j in 0..3 {
                let d = moved(r, j);
                assert!(d.abs() > 1e-6 && d.abs() < 0.05, "row {r} axis {j}: {d}");
                assert!((moved(r, dim - 3 + j) - d).abs() < 1e-6, "the previous action went δ further");
                let back = (y[r * 3 + j] - yt[r * 3 + j]) as f64 * output.std[j];
                assert!((back + d).abs() < 1e-6, "the target is a − δ: {back} against {d}");
                // The object moves with the hand only while it is held.
                let obj = moved(r, 3 + j);
                if r == 0 { assert_eq!(obj, 0.0) } else { assert!((obj - d).abs() < 1e-6) }
            }
            // The label, the presence and the grip are not touched.
            for c in 6..STATE_DIM + 1 {
                assert_eq!(x[r * dim + c], xt[r * dim + c]);
            }
        }
        // Same generator state, same draws; another, others.
        assert_eq!(draw(3), (x.clone(), y.clone()));
        assert_ne!(draw(4).0, x);
        // Out of range is an error naming the setting.
        let e = BcConfig { corrective_noise: 0.2, ..BcConfig::default() }.validate().unwrap_err().to_string();
        assert!(e.contains("corrective_noise"), "{e}");
    }

    #[test]
    fn a_relative_object_is_object_minus_hand_and_moves_against_the_corrective_noise_unless_held() {
        let extras = Extras { relative_object: true, held: true, ..Extras::default() };
        let seen = [0.4, 0.1, 1.1, 0.5, 0.2, 1.0, 1.0, 0.0, 1.0, 0.0];
        let x = extras.input(&seen, 0.0, 1.0, &[0.0; TRAY_DIM], &[0.0; 3]);
        for (j, want) in [0.1, 0.1, -0.1].into_iter().enumerate() {
            assert!((x[3 + j] - want).abs() < 1e-12, "axis {j}: {} against {want}", x[3 + j]);
        }
        assert_eq!(&x[..3], &seen[..3], "the end effector stays in the world");
        assert_eq!(&x[6..STATE_DIM], &seen[6..], "presence and label untouched");
        // No object seen: its features stay as they are (zeros), not minus the hand.
        let mut unseen = seen;
        unseen[3..7].copy_from_slice(&[0.0; 4]);
        assert_eq!(&extras.input(&unseen, 0.0, 1.0, &[0.0; TRAY_DIM], &[0.0; 3])[3..6], &[0.0; 3]);

        // The corrective noise: the hand goes δ off its path; a lying object, seen from it,
        // goes −δ; a held one goes with the hand (0); an unseen one stays at zero.
        let mut p = Pairs::default();
        for (state, held) in [(seen, 0.0), (seen, 1.0), (unseen, 0.0)] {
            p.states.push(state);
            p.actions.push([0.01, -0.02, 0.0]);
            p.prev_actions.push([0.0; 3]);
            p.held.push(held);
            p.tray.push([0.0; TRAY_DIM]);
            p.fill.push(1.0);
        }
        let cfg = BcConfig { held: true, relative_object: true, corrective_noise: 0.01, ..BcConfig::default() };
        let dim = cfg.extras().dim();
        let input = Normalizer { mean: vec![0.0; dim], std: (0..dim).map(|c| 0.5 + 0.1 * c as f64).collect() };
        let output = Normalizer { mean: vec![0.0; 3], std: vec![0.03, 0.04, 0.05] };
        let mut xt: Vec<f32> = (0..3).flat_map(|i| p.input(i, cfg.extras())).map(|v| v as f32).collect();
        let mut yt: Vec<f32> = p.actions.iter().flatten().map(|v| *v as f32).collect();
        input.apply(&mut xt);
        output.apply(&mut yt);
        let (mut xn, mut yn) = (xt.clone(), yt.clone());
        augment(&mut xn, &mut yn, &[0, 1, 2], dim, &p, &input, &output, &cfg, &mut StdRng::seed_from_u64(5));
        let moved = |r: usize, c: usize| (xn[r * dim + c] - xt[r * dim + c]) as f64 * input.std[c];
        for j in 0..3 {
            for r in 0..3 {
                assert!(moved(r, j).abs() > 1e-6, "row {r} axis {j}: the hand moved");
            }
            assert!((moved(0, 3 + j) + moved(0, j)).abs() < 1e-6, "lying: −δ on axis {j}");
            assert_eq!(moved(1, 3 + j), 0.0, "held: the object goes with the hand");
            assert_eq!(moved(2, 3 + j), 0.0, "unseen: stays");
        }
    }

    #[test]
    fn corrective_fraction_leaves_the_other_pairs_as_demonstrated() {
        let mut p = Pairs::default();
        let n = 400;
        for i in 0..n {
            p.states.push([0.4, 0.1 + 0.001 * i as f64, 1.1, 0.5, 0.2, 1.0, 1.0, 0.0, 1.0, 0.0]);
            p.actions.push([0.01, -0.02, 0.0]);
            p.prev_actions.push([0.02, 0.0, -0.01]);
            p.held.push(0.0);
            p.tray.push([0.0; TRAY_DIM]);
            p.fill.push(1.0);
        }
        let extras = Extras { previous_action: true, ..Extras::default() };
        let dim = extras.dim();
        let input = Normalizer { mean: vec![0.0; dim], std: vec![1.0; dim] };
        let output = Normalizer { mean: vec![0.0; 3], std: vec![1.0; 3] };
        let xt: Vec<f32> = (0..n).flat_map(|i| p.input(i, extras)).map(|v| v as f32).collect();
        let yt: Vec<f32> = p.actions.iter().flatten().map(|v| *v as f32).collect();
        let rows: Vec<usize> = (0..n).collect();
        let moved_rows = |fraction: f64| {
            let cfg = BcConfig {
                previous_action: true,
                corrective_noise: 0.01,
                corrective_fraction: fraction,
                ..BcConfig::default()
            };
            cfg.validate().unwrap();
            let (mut x, mut y) = (xt.clone(), yt.clone());
            augment(&mut x, &mut y, &rows, dim, &p, &input, &output, &cfg, &mut StdRng::seed_from_u64(5));
            (0..n)
                .filter(|&r| {
                    let still = x[r * dim..(r + 1) * dim] == xt[r * dim..(r + 1) * dim]
                        && y[r * 3..r * 3 + 3] == yt[r * 3..r * 3 + 3];
                    !still
                })
                .count()
        };
        assert_eq!(moved_rows(1.0), n);
        // A quarter of the pairs, within 4.5 standard deviations of a binomial draw (σ ≈ 8.7).
        let quarter = moved_rows(0.25);
        assert!((quarter as f64 - 100.0).abs() < 39.0, "{quarter} of {n} pairs moved");
        for bad in [0.0, 1.5, f64::NAN] {
            let e = BcConfig { corrective_fraction: bad, ..BcConfig::default() }.validate().unwrap_err().to_string();
            assert!(e.contains("corrective_fraction"), "{e}");
        }
    }

    #[test]
    fn a_labels_file_replaces_the_perceived_actions_and_a_bad_one_is_named() {
        let spec = virl_scenes::SceneSpec::defaults(virl_scenes::SceneKind::Onion);
        let subject = virl_env::expert::subjects()[0].clone();
        let d = virl_env::demos::record_episode(&spec, &subject, 7, &virl_env::perception::NoiseModel::default(), 60)
            .unwrap();
        let demos = vec![d.clone()];
        let plain = pairs_of(&demos, [0.0; 3], Smoothing::NONE);
        // Every step labelled (0.001·k, 0, −0.002): the pairs keep their states and learn the labels.
        let labels: Vec<Option<[f64; 3]>> = (0..d.steps.len()).map(|k| Some([0.001 * k as f64, 0.0, -0.002])).collect();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("labels.json");
        std::fs::write(&path, serde_json::json!({ labels_key(&d): labels }).to_string()).unwrap();
        let file = read_labels(&path).unwrap();
        let learnt = pairs_labelled(&demos, [0.0; 3], Smoothing::NONE, &file).unwrap();
        assert_eq!(learnt[0].states, plain[0].states);
        assert_eq!(learnt[0].len(), plain[0].len());
        assert!(plain[0].actions.iter().all(|a| a[2] != -0.002));
        assert!(learnt[0].actions.iter().all(|a| a[1] == 0.0 && a[2] == -0.002), "{:?}", &learnt[0].actions[..3]);
        // The previous action the policy sees stays the perceived one.
        assert_eq!(learnt[0].prev_actions, plain[0].prev_actions);
        // Wrong length, another episode, a value out of range, not JSON: errors naming the file.
        let bad = |text: String| {
            std::fs::write(&path, text).unwrap();
            read_labels(&path)
                .and_then(|f| pairs_labelled(&demos, [0.0; 3], Smoothing::NONE, &f))
                .unwrap_err()
                .to_string()
        };
        let e = bad(serde_json::json!({ labels_key(&d): &labels[1..] }).to_string());
        assert!(e.contains("labels.json") && e.contains(&labels_key(&d)) && e.contains("steps"), "{e}");
        let e = bad(serde_json::json!({ "subject_9/7": labels }).to_string());
        assert!(e.contains("labels.json") && e.contains("no labels for episode"), "{e}");
        let mut far = labels.clone();
        far[3] = Some([2.0, 0.0, 0.0]);
        let e = bad(serde_json::json!({ labels_key(&d): far }).to_string());
        assert!(e.contains("labels.json") && e.contains("step 3"), "{e}");
        let e = bad("[1, 2".into());
        assert!(e.contains("labels.json") && e.contains("not a labels file"), "{e}");
    }
}
