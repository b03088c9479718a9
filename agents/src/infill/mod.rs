//! Perception in-fill: the paper's keypoint LSTM and object-location LSTM, an offline variant
//! that also sees the frames after a gap, the simple baselines, and their metrics on the frames
//! the detector actually missed.
//!
//! - Keypoints (hip, shoulder, elbow, wrist): from the previous `T` frames (each keypoint's xyz
//!   and a "missing" flag) to the current frame's 12 values. Positions enter relative to each
//!   keypoint's last known position (so the network learns motion, not where the station is), and
//!   are normalised. Training uses the true keypoints with the detector's real gaps of the
//!   training episodes plus synthetic single-frame and burst gaps; a missing input is the last
//!   known value (hold). At test time a burst is filled frame by frame, each prediction fed back
//!   as the next frame's input.
//! - Offline keypoints: the `T` frames before and the `T` frames after the target (missing ones
//!   linearly interpolated), read by a forward and a backward LSTM stack.
//! - Objects: per frame the previous object xyz and the previous and current end-effector xyz
//!   → the current object xyz (LSTM 64 → LSTM 32 → FC 256 → FC 64 → 3).
//!
//! Every method is scored on the same frames: a keypoint the detector missed, with a detection
//! of it before and after, at least `T` frames into the episode ([`baselines::scored`]).

pub mod apply;
pub mod baselines;
pub mod data;
pub mod metrics;
pub mod run;
pub mod sweep;

use std::collections::BTreeMap;

use burn::prelude::*;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};

use self::baselines::{Baseline, fill, keypoint_series, scored};
use self::data::{INFILL_KEYPOINTS, Track};
use self::metrics::{XyzMetrics, xyz_metrics};
use crate::Result;
use crate::nn::{Normalizer, Samples, SeqRegressor, SeqRegressorConfig};

/// Settings of the in-fill data and models.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InfillConfig {
    /// Frames of history the causal and object models see (the paper's 10); also where scoring
    /// starts and ends in an episode.
    pub window: usize,
    /// Frames the offline keypoint model sees on each side of a gap (`null`: `window`; files
    /// written before this setting existed have none and keep `window`). Default 20: the pelvis's
    /// vertical sway has a period of 17 frames, and the offline model fits it from both sides.
    #[serde(default)]
    pub offline_window: Option<usize>,
    /// Probability per frame and keypoint of starting a synthetic gap in training (0.05).
    pub synthetic_gap_rate: f64,
    /// Longest synthetic gap, frames (10).
    pub max_gap: usize,
    /// Training masks drawn per episode (each a new set of synthetic gaps over the real ones).
    pub mask_draws: usize,
    /// Rounds of training the causal network again on windows that hold its own fills (what it
    /// is fed in a burst at test time) as well as the first windows; the epochs are shared
    /// evenly between the first stage and the rounds (0: the first stage only).
    pub feedback_rounds: usize,
}

impl Default for InfillConfig {
    fn default() -> Self {
        InfillConfig {
            window: 10,
            offline_window: Some(20),
            synthetic_gap_rate: 0.05,
            max_gap: 10,
            mask_draws: 2,
            feedback_rounds: 2,
        }
    }
}

impl InfillConfig {
    /// The offline model's window on each side of a gap.
    pub fn offline_window(&self) -> usize {
        self.offline_window.unwrap_or(self.window)
    }
}

/// 4 keypoints × xyz.
const KP_VALUES: usize = 12;
/// Per frame: 12 values and 4 missing flags.
const KP_FEATURES: usize = 16;

/// The keypoint network's configuration (the paper's sizes).
pub fn keypoint_net(offline: bool) -> SeqRegressorConfig {
    let features = if offline { OFFLINE_FEATURES } else { KP_FEATURES };
    SeqRegressorConfig::new(features, KP_VALUES).with_bidirectional(offline)
}

/// The object network's configuration (the paper's sizes).
pub fn object_net() -> SeqRegressorConfig {
    SeqRegressorConfig::new(9, 3).with_hidden2(32)
}

/// One frame's keypoints as known: value and whether it was missing.
type Known = [([f64; 3], bool); 4];

/// The input features of a causal window ending before frame `f`, relative to the anchors (the
/// last known value of each keypoint), with each keypoint's missing flag.
fn causal_features(known: &[Known], f: usize, window: usize, anchor: &[[f64; 3]; 4]) -> Vec<f32> {
    let mut x = Vec::with_capacity(window * KP_FEATURES);
    for frame in &known[f - window..f] {
        for (k, (p, _)) in frame.iter().enumerate() {
            x.extend((0..3).map(|j| (p[j] - anchor[k][j]) as f32));
        }
        x.extend(frame.iter().map(|(_, m)| *m as u8 as f32));
    }
    x
}

/// The values a track's frames hold for the models: the detections where not masked.
fn detected_values(t: &Track) -> Vec<[[f64; 3]; 4]> {
    t.keypoints_seen
        .iter()
        .zip(&t.keypoints_true)
        .map(|(seen, truth)| std::array::from_fn(|k| seen[k].unwrap_or(truth[k])))
        .collect()
}

/// Masked frames hold the last unmasked value before them (the first one after, at the start).
fn hold_filled(values: &[[[f64; 3]; 4]], mask: &[[bool; 4]]) -> Vec<Known> {
    let n = values.len();
    let mut out: Vec<Known> = vec![[([0.0; 3], false); 4]; n];
    for k in 0..4 {
        let first = (0..n).find(|&f| !mask[f][k]).map_or([0.0; 3], |f| values[f][k]);
        let mut last = first;
        for f in 0..n {
            if !mask[f][k] {
                last = values[f][k];
            }
            out[f][k] = (last, mask[f][k]);
        }
    }
    out
}

/// The training masks of a track: the detector's real misses and synthetic gaps, drawn like
/// the detector's (single frames and bursts up to `max_gap`).
fn training_mask(t: &Track, cfg: &InfillConfig, rng: &mut StdRng) -> Vec<[bool; 4]> {
    let mut mask: Vec<[bool; 4]> = t.keypoints_seen.iter().map(|f| f.map(|p| p.is_none())).collect();
    for k in 0..4 {
        let mut f = 0;
        while f < mask.len() {
            if rng.random::<f64>() < cfg.synthetic_gap_rate {
                let len = if rng.random::<bool>() { 1 } else { rng.random_range(1..=cfg.max_gap.max(1)) };
                for m in mask.iter_mut().skip(f).take(len) {
                    m[k] = true;
                }
                f += len;
            }
            f += 1;
        }
    }
    mask
}

fn anchors(known: &[Known], f: usize) -> [[f64; 3]; 4] {
    std::array::from_fn(|k| known[f - 1][k].0)
}

fn relative_target(truth: &[[f64; 3]; 4], anchor: &[[f64; 3]; 4]) -> Vec<f32> {
    (0..4).flat_map(|k| (0..3).map(move |j| (truth[k][j] - anchor[k][j]) as f32)).collect()
}

/// Causal keypoint training samples: every frame with a masked keypoint, from the detections
/// (gaps held), against the true keypoints. `cfg.mask_draws` masks are drawn per track.
pub fn keypoint_samples(tracks: &[Track], cfg: &InfillConfig, seed: u64) -> Samples {
    let w = cfg.window;
    let mut s = Samples::new(w, KP_FEATURES, KP_VALUES);
    let mut rng = StdRng::seed_from_u64(seed);
    for t in tracks {
        let values = detected_values(t);
        for _ in 0..cfg.mask_draws {
            let mask = training_mask(t, cfg, &mut rng);
            let known = hold_filled(&values, &mask);
            for f in w..t.len() {
                if mask[f].iter().any(|m| *m) {
                    let a = anchors(&known, f);
                    s.push(&causal_features(&known, f, w, &a), &relative_target(&t.keypoints_true[f], &a));
                }
            }
        }
    }
    s
}

/// Causal samples from running `model` over the tracks as at test time: each burst filled frame
/// by frame with the model's own output, each masked frame's window (holding those fills)
/// paired with the true keypoints. Raw (not normalised) samples.
pub fn feedback_samples(
    tracks: &[Track],
    cfg: &InfillConfig,
    model: &Trained,
    seed: u64,
    device: &Device,
) -> Result<Samples> {
    let w = cfg.window;
    let mut rng = StdRng::seed_from_u64(seed ^ 0xfeed_bac4);
    let mut runs: Vec<(usize, Vec<[bool; 4]>, Vec<Known>)> = Vec::new();
    for (i, t) in tracks.iter().enumerate() {
        let values = detected_values(t);
        for _ in 0..cfg.mask_draws {
            let mask = training_mask(t, cfg, &mut rng);
            let known = hold_filled(&values, &mask);
            runs.push((i, mask, known));
        }
    }
    let mut out = Samples::new(w, KP_FEATURES, KP_VALUES);
    let longest = tracks.iter().map(Track::len).max().unwrap_or(0);
    for f in w..longest {
        let mut batch = Samples::new(w, KP_FEATURES, KP_VALUES);
        let mut who = Vec::new();
        for (r, (i, mask, known)) in runs.iter().enumerate() {
            if f < known.len() && mask[f].iter().any(|m| *m) {
                let a = anchors(known, f);
                batch.push(&causal_features(known, f, w, &a), &relative_target(&tracks[*i].keypoints_true[f], &a));
                who.push((r, a));
            }
        }
        if batch.is_empty() {
            continue;
        }
        let predicted = model.predict(&batch, device)?;
        for (j, (r, a)) in who.iter().enumerate() {
            let (_, mask, known) = &mut runs[*r];
            for k in 0..4 {
                if mask[f][k] {
                    known[f][k].0 = [0, 1, 2].map(|c| a[k][c] + predicted[j * KP_VALUES + 3 * k + c] as f64);
                }
            }
        }
        out.x.extend_from_slice(&batch.x);
        out.y.extend_from_slice(&batch.y);
    }
    Ok(out)
}

/// Linear interpolation of the unmasked values over the masked frames (held at the ends).
fn interpolated(values: &[[[f64; 3]; 4]], mask: &[[bool; 4]]) -> Vec<Known> {
    let n = values.len();
    let mut out = hold_filled(values, mask);
    for k in 0..4 {
        let series: Vec<Option<[f64; 3]>> = (0..n).map(|f| (!mask[f][k]).then_some(values[f][k])).collect();
        for f in 0..n {
            if mask[f][k]
                && let Some(p) = fill(Baseline::Linear, &series, f)
            {
                out[f][k].0 = p;
            }
        }
    }
    out
}

/// Per time step of the offline input: for each keypoint its xyz relative to the anchor, its
/// missing flag, where the target frame lies in the keypoint's gap (0–1) and the gap's length.
const OFFLINE_FEATURES: usize = 24;

/// Offline features of frame `f`, the anchors (each keypoint's linear interpolation at `f`, or
/// its detection), and which keypoints have what the model needs: a detection, or detections on
/// both sides of their gap. Each keypoint's channels hold the `window` frames up to the last
/// detection before its gap, then the `window` frames from the first detection after it, in
/// reverse order (nearest last): the motion on both sides of the gap, however long it is. A
/// keypoint without both sides is given as if detected at its held value.
fn offline_features(known: &[Known], f: usize, window: usize) -> (Vec<f32>, [[f64; 3]; 4], [bool; 4]) {
    let n = known.len();
    let mut edges = [(f, f); 4];
    let mut usable = [true; 4];
    for k in 0..4 {
        if known[f][k].1 {
            let b = (0..f).rev().find(|&i| !known[i][k].1);
            let a = (f + 1..n).find(|&i| !known[i][k].1);
            match (b, a) {
                (Some(b), Some(a)) => edges[k] = (b, a),
                _ => usable[k] = false,
            }
        }
    }
    let anchor: [[f64; 3]; 4] = std::array::from_fn(|k| known[f][k].0);
    let mut x = Vec::with_capacity(2 * window * OFFLINE_FEATURES);
    for step in 0..2 * window {
        for (k, &(b, a)) in edges.iter().enumerate() {
            let i = if step < window {
                b.saturating_sub(window - 1 - step)
            } else {
                (a + (2 * window - 1 - step)).min(n - 1)
            };
            let (p, missing) = known[i][k];
            x.extend((0..3).map(|j| (p[j] - anchor[k][j]) as f32));
            x.push(missing as u8 as f32);
            let span = (a - b) as f32;
            x.push(if a > b { (f - b) as f32 / span } else { 0.0 });
            x.push((span - 1.0).max(0.0));
        }
    }
    (x, anchor, usable)
}

/// Offline keypoint training samples: every frame with a masked keypoint that has detections
/// on both sides, from the detections (gaps interpolated), against the true keypoints.
pub fn offline_samples(tracks: &[Track], cfg: &InfillConfig, seed: u64) -> Samples {
    let w = cfg.offline_window();
    let mut s = Samples::new(2 * w, OFFLINE_FEATURES, KP_VALUES);
    let mut rng = StdRng::seed_from_u64(seed ^ 0x0ff1_11e5);
    for t in tracks {
        let values = detected_values(t);
        for _ in 0..cfg.mask_draws {
            let mask = training_mask(t, cfg, &mut rng);
            let known = interpolated(&values, &mask);
            for f in 0..t.len() {
                if mask[f].iter().any(|m| *m) {
                    let (x, a, usable) = offline_features(&known, f, w);
                    if usable.iter().all(|u| *u) {
                        s.push(&x, &relative_target(&t.keypoints_true[f], &a));
                    }
                }
            }
        }
    }
    s
}

/// Object features of frame `f`: previous object xyz (known), previous and current ee xyz,
/// relative to the previous object position.
fn object_features(obj: &[[f64; 3]], ee: &[[f64; 3]], f: usize, window: usize) -> (Vec<f32>, [f64; 3]) {
    let anchor = obj[f - 1];
    let mut x = Vec::with_capacity(window * 9);
    for i in f + 1 - window..=f {
        let rel = |p: [f64; 3]| [0, 1, 2].map(|j| (p[j] - anchor[j]) as f32);
        x.extend(rel(obj[i - 1]));
        x.extend(rel(ee[i - 1]));
        x.extend(rel(ee[i]));
    }
    (x, anchor)
}

/// Object training samples: runs of frames with a true object of interest.
pub fn object_samples(tracks: &[Track], cfg: &InfillConfig) -> Samples {
    let w = cfg.window;
    let mut s = Samples::new(w, 9, 3);
    for t in tracks {
        for run in runs(&t.object_true) {
            let obj: Vec<[f64; 3]> = run.clone().map(|f| t.object_true[f].expect("in a run")).collect();
            let ee: Vec<[f64; 3]> = run.clone().map(|f| t.ee_true[f]).collect();
            for f in w..obj.len() {
                let (x, a) = object_features(&obj, &ee, f, w);
                s.push(&x, &[0, 1, 2].map(|j| (obj[f][j] - a[j]) as f32));
            }
        }
    }
    s
}

/// Maximal runs of frames where `v` is `Some`.
fn runs(v: &[Option<[f64; 3]>]) -> Vec<std::ops::Range<usize>> {
    let mut out = Vec::new();
    let mut start = None;
    for (f, x) in v.iter().chain(std::iter::once(&None)).enumerate() {
        match (x.is_some(), start) {
            (true, None) => start = Some(f),
            (false, Some(s)) => {
                out.push(s..f);
                start = None;
            }
            _ => {}
        }
    }
    out
}

/// A trained network with its input and output normalisation.
pub struct Trained {
    /// The network.
    pub net: SeqRegressor,
    /// Its configuration.
    pub config: SeqRegressorConfig,
    /// Input normalisation (per time-step feature).
    pub input: Normalizer,
    /// Output normalisation.
    pub output: Normalizer,
}

impl Trained {
    /// Predicts the denormalised outputs of raw samples.
    pub fn predict(&self, raw: &Samples, device: &Device) -> Result<Vec<f32>> {
        let mut s = raw.clone();
        self.input.apply(&mut s.x);
        let mut out = crate::nn::train::predict(&self.net, &s, 1024, device)?;
        self.output.invert(&mut out);
        Ok(out)
    }
}

/// Errors per method, per keypoint (or `object`) and axis.
pub type MethodMetrics = BTreeMap<String, BTreeMap<String, XyzMetrics>>;

/// A scored frame: the position a method filled in and the true one.
type Scored = ([f64; 3], [f64; 3]);

/// Fills the test tracks' missed keypoints with every method and scores them.
pub fn score_keypoints(
    tracks: &[Track],
    cfg: &InfillConfig,
    causal: Option<&Trained>,
    offline: Option<&Trained>,
    device: &Device,
) -> Result<MethodMetrics> {
    let w = cfg.window;
    let mut pairs: BTreeMap<String, Vec<Vec<Scored>>> = BTreeMap::new();
    let mut push = |method: &str, k: usize, p: [f64; 3], t: [f64; 3]| {
        pairs.entry(method.to_string()).or_insert_with(|| vec![Vec::new(); 4])[k].push((p, t));
    };
    for t in tracks {
        let series: Vec<Vec<Option<[f64; 3]>>> = (0..4).map(|k| keypoint_series(t, k)).collect();
        let is_scored = |k: usize, f: usize| f >= w && f + w < t.len() && scored(&series[k], f);
        for k in 0..4 {
            for f in 0..t.len() {
                if is_scored(k, f) {
                    for b in Baseline::ALL {
                        if let Some(p) = fill(b, &series[k], f) {
                            push(b.name(), k, p, t.keypoints_true[f][k]);
                        }
                    }
                }
            }
        }
        let values = detected_values(t);
        let mask: Vec<[bool; 4]> = t.keypoints_seen.iter().map(|f| f.map(|p| p.is_none())).collect();
        if let Some(model) = causal {
            // Frame by frame: the known values are detections, or the model's own fills (before
            // the first window, held).
            let mut known = hold_filled(&values, &mask);
            for f in w..t.len() {
                if !mask[f].iter().any(|m| *m) {
                    continue;
                }
                let a = anchors(&known, f);
                let mut one = Samples::new(w, KP_FEATURES, KP_VALUES);
                one.push(&causal_features(&known, f, w, &a), &[0.0; KP_VALUES]);
                let out = model.predict(&one, device)?;
                for k in 0..4 {
                    if mask[f][k] {
                        let p = [0, 1, 2].map(|j| a[k][j] + out[3 * k + j] as f64);
                        known[f][k].0 = p;
                        if is_scored(k, f) {
                            push("lstm", k, p, t.keypoints_true[f][k]);
                        }
                    }
                }
            }
        }
        if let Some(model) = offline {
            let known = interpolated(&values, &mask);
            let ow = cfg.offline_window();
            let mut batch = Samples::new(2 * ow, OFFLINE_FEATURES, KP_VALUES);
            let mut at = Vec::new();
            for f in 0..t.len() {
                if (0..4).any(|k| is_scored(k, f)) {
                    let (x, a, _) = offline_features(&known, f, ow);
                    batch.push(&x, &[0.0; KP_VALUES]);
                    at.push((f, a));
                }
            }
            if !batch.is_empty() {
                let out = model.predict(&batch, device)?;
                for (i, (f, a)) in at.iter().enumerate() {
                    for k in 0..4 {
                        if is_scored(k, *f) {
                            let p = [0, 1, 2].map(|j| a[k][j] + out[i * KP_VALUES + 3 * k + j] as f64);
                            push("lstm_offline", k, p, t.keypoints_true[*f][k]);
                        }
                    }
                }
            }
        }
    }
    let mut out = MethodMetrics::new();
    for (method, per_kp) in pairs {
        let mut m = BTreeMap::new();
        for (k, (name, _)) in INFILL_KEYPOINTS.iter().enumerate() {
            if let Some(x) = xyz_metrics(&per_kp[k]) {
                m.insert(name.to_string(), x);
            }
        }
        out.insert(method, m);
    }
    Ok(out)
}

/// Fills the test tracks' missing object positions (where the truth is known) with the object
/// model (frame by frame, fed back) and the baselines, and scores them. The perceived object of
/// interest is rarely lost between two sightings of the same object (perception mostly loses it
/// when the task is done), so gaps drawn like the training's synthetic ones (from `seed`) are
/// added to the perceived series where the tracked object's truth is known, and scored with
/// the real ones.
pub fn score_objects(
    tracks: &[Track],
    cfg: &InfillConfig,
    model: Option<&Trained>,
    seed: u64,
    device: &Device,
) -> Result<BTreeMap<String, XyzMetrics>> {
    let w = cfg.window;
    let mut pairs: BTreeMap<String, Vec<Scored>> = BTreeMap::new();
    let mut rng = StdRng::seed_from_u64(seed ^ 0x00b1_ec75);
    for t in tracks {
        let mut seen = t.object_seen.clone();
        let mut f = 0;
        while f < seen.len() {
            if rng.random::<f64>() < cfg.synthetic_gap_rate {
                let len = if rng.random::<bool>() { 1 } else { rng.random_range(1..=cfg.max_gap.max(1)) };
                for g in f..(f + len).min(seen.len()) {
                    if t.object_true[g].is_some() {
                        seen[g] = None;
                    }
                }
                f += len;
            }
            f += 1;
        }
        let seen = &seen;
        // The end effector as perceived, gaps held (the model's input).
        let mut ee = Vec::with_capacity(t.len());
        for f in 0..t.len() {
            let prev = ee.last().copied().unwrap_or(t.ee_true[0]);
            ee.push(t.ee_seen[f].unwrap_or(prev));
        }
        let mut known: Vec<[f64; 3]> = Vec::with_capacity(t.len());
        for f in 0..t.len() {
            let scored_here = f >= w && f + 1 < t.len() && scored(seen, f) && t.object_true[f].is_some();
            let value = match seen[f] {
                Some(p) => p,
                None if f >= w && known.len() >= w => match model {
                    Some(m) => {
                        let (x, a) = object_features(&known, &ee, f, w);
                        let mut one = Samples::new(w, 9, 3);
                        one.push(&x, &[0.0; 3]);
                        let out = m.predict(&one, device)?;
                        let p = [0, 1, 2].map(|j| a[j] + out[j] as f64);
                        if scored_here {
                            pairs.entry("lstm".into()).or_default().push((p, t.object_true[f].expect("checked")));
                        }
                        p
                    }
                    None => known[f - 1],
                },
                None => known.last().copied().unwrap_or([0.0; 3]),
            };
            if scored_here {
                for b in Baseline::ALL {
                    if let Some(p) = fill(b, seen, f) {
                        pairs.entry(b.name().into()).or_default().push((p, t.object_true[f].expect("checked")));
                    }
                }
            }
            known.push(value);
        }
    }
    Ok(pairs.into_iter().filter_map(|(m, p)| Some((m, xyz_metrics(&p)?))).collect())
}
