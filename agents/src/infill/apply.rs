//! `virl infill apply`: a demonstration folder with the detector's gaps filled in.
//!
//! Per episode, for every value the detector missed that has a detection on both sides:
//! - hip, shoulder, elbow, wrist: the offline keypoint LSTM;
//! - index and thumb (the networks do not cover them): linear interpolation;
//! - the object of interest: the object LSTM, frame by frame, its output fed back (where the
//!   `window` frames before hold a known object and end effector; otherwise the last value held).
//!
//! Gaps at an episode's start or end (no detection on one side) hold the nearest detection, a
//! value never detected in the episode stays missing. The end effector (mean of index and
//! thumb) and the actions (its change to the next step) are recomputed from the filled
//! keypoints. Every filled value is marked in its step (`filled`), the model is named in the
//! index (`filled_by`), and detected values are never changed. The output is a version 3
//! folder, written like every demonstration folder: staged, validated whole, then moved into
//! place.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use burn::prelude::*;
use serde::Serialize;
use virl_env::demos::{
    DemoIndex, DemoSummary, Demonstration, FillMethod, FilledBy, FilledMarks, Folder, fnv, read_demo, validate_dir,
};
use virl_env::fsio::{Existing, read_regular};

use super::baselines::{Baseline, fill};
use super::run::{RunConfig, load_net};
use super::{KP_VALUES, OFFLINE_FEATURES, Trained, interpolated, object_features, offline_features};
use crate::nn::Samples;
use crate::{Error, Result};

/// The keypoint names of the files, in order.
const KEYPOINT_NAMES: [&str; 6] = ["hip", "shoulder", "elbow", "wrist", "index", "thumb"];

/// What `virl infill apply` did.
#[derive(Clone, Debug, Serialize)]
pub struct ApplyReport {
    /// The folder written.
    pub out: PathBuf,
    /// Episodes.
    pub episodes: usize,
    /// Steps.
    pub steps: usize,
    /// Values filled: kind (`hip` … `thumb`, `object`) → method → count.
    pub filled: BTreeMap<String, BTreeMap<String, usize>>,
    /// Values still missing (never detected in their episode, or an object before the first
    /// one perceived or after the last): kind → count.
    pub still_missing: BTreeMap<String, usize>,
    /// The written folder's summary.
    pub summary: DemoSummary,
}

/// A trained in-fill model folder, loaded.
pub struct InfillModel {
    /// The offline keypoint network.
    pub offline: Trained,
    /// The object network.
    pub objects: Trained,
    /// The run's settings (its window).
    pub config: RunConfig,
    /// FNV-1a hash of the folder's network files.
    pub hash: String,
}

impl InfillModel {
    /// Loads the networks `virl infill train` wrote into `dir`; a missing or corrupt file is an
    /// error naming it.
    pub fn load(dir: &Path, device: &Device) -> Result<InfillModel> {
        let (config, _) = super::run::read_summary(dir)?;
        let offline = load_net(dir, "keypoints_offline", device)?;
        let objects = load_net(dir, "objects", device)?;
        for (name, net, want) in
            [("keypoints_offline", &offline, super::keypoint_net(true)), ("objects", &objects, super::object_net())]
        {
            if (net.config.d_input, net.config.d_output, net.config.bidirectional)
                != (want.d_input, want.d_output, want.bidirectional)
            {
                return Err(Error::file(
                    &dir.join(format!("{name}.json")),
                    format!(
                        "a network of {} inputs and {} outputs per step, not the in-fill network's {} and {}",
                        net.config.d_input, net.config.d_output, want.d_input, want.d_output
                    ),
                ));
            }
        }
        let mut bytes = Vec::new();
        for name in ["keypoints_offline", "objects"] {
            for ext in ["bpk", "json"] {
                bytes.extend(read_regular(&dir.join(format!("{name}.{ext}")), 1 << 30)?);
            }
        }
        Ok(InfillModel { offline, objects, config, hash: fnv(&bytes) })
    }
}

/// Counts of what was filled and what is still missing.
#[derive(Default)]
struct Counts {
    filled: BTreeMap<String, BTreeMap<String, usize>>,
    missing: BTreeMap<String, usize>,
}

impl Counts {
    fn fill(&mut self, kind: &str, method: FillMethod) {
        *self.filled.entry(kind.into()).or_default().entry(method.name().into()).or_default() += 1;
    }

    fn miss(&mut self, kind: &str) {
        *self.missing.entry(kind.into()).or_default() += 1;
    }
}

/// The nearest detection of a series to frame `f` on the one side it has (gap at an end).
fn held(series: &[Option<[f64; 3]>], f: usize) -> Option<[f64; 3]> {
    fill(Baseline::Hold, series, f).or_else(|| series[f + 1..].iter().flatten().next().copied())
}

/// Fills one episode's gaps (see the module's description).
pub fn fill_demo(demo: &Demonstration, model: &InfillModel, device: &Device) -> Result<Demonstration> {
    fill_counted(demo, model, device, &mut Counts::default())
}

fn fill_counted(
    demo: &Demonstration,
    model: &InfillModel,
    device: &Device,
    counts: &mut Counts,
) -> Result<Demonstration> {
    let w = model.config.infill.window;
    let n = demo.steps.len();
    let mut out = demo.clone();
    let mut marks = vec![FilledMarks::default(); n];
    let series: Vec<Vec<Option<[f64; 3]>>> =
        (0..6).map(|k| demo.steps.iter().map(|s| s.keypoints_3d[k]).collect()).collect();
    let set = |out: &mut Demonstration, marks: &mut [FilledMarks], counts: &mut Counts, f: usize, k: usize, p, m| {
        out.steps[f].keypoints_3d[k] = Some(p);
        marks[f].keypoints[k] = Some(m);
        counts.fill(KEYPOINT_NAMES[k], m);
    };
    // Hip, shoulder, elbow, wrist: the offline LSTM over interior gaps.
    let values: Vec<[[f64; 3]; 4]> =
        (0..n).map(|f| std::array::from_fn(|k| series[k][f].unwrap_or([0.0; 3]))).collect();
    let mask: Vec<[bool; 4]> = (0..n).map(|f| std::array::from_fn(|k| series[k][f].is_none())).collect();
    let known = interpolated(&values, &mask);
    let ow = model.config.infill.offline_window();
    let mut batch = Samples::new(2 * ow, OFFLINE_FEATURES, KP_VALUES);
    let mut at = Vec::new();
    for f in 0..n {
        if mask[f].iter().any(|m| *m) {
            let (x, anchor, usable) = offline_features(&known, f, ow);
            if usable.iter().zip(&mask[f]).any(|(u, m)| *u && *m) {
                batch.push(&x, &[0.0; KP_VALUES]);
                at.push((f, anchor, usable));
            }
        }
    }
    let predicted = if batch.is_empty() { Vec::new() } else { model.offline.predict(&batch, device)? };
    for (i, (f, anchor, usable)) in at.iter().enumerate() {
        for k in 0..4 {
            if mask[*f][k] && usable[k] {
                let p = [0, 1, 2].map(|j| anchor[k][j] + predicted[i * KP_VALUES + 3 * k + j] as f64);
                set(&mut out, &mut marks, counts, *f, k, p, FillMethod::LstmOffline);
            }
        }
    }
    // Index and thumb: linear interpolation; every keypoint's end gaps: held.
    for (k, s) in series.iter().enumerate() {
        for f in 0..n {
            if s[f].is_some() || out.steps[f].keypoints_3d[k].is_some() {
                continue;
            }
            match (k >= 4).then(|| fill(Baseline::Linear, s, f)).flatten() {
                Some(p) => set(&mut out, &mut marks, counts, f, k, p, FillMethod::Linear),
                None => match held(s, f) {
                    Some(p) => set(&mut out, &mut marks, counts, f, k, p, FillMethod::Hold),
                    None => counts.miss(KEYPOINT_NAMES[k]),
                },
            }
        }
    }
    // The end effector and the object of interest.
    let ee: Vec<Option<[f64; 3]>> = out
        .steps
        .iter()
        .map(|s| match (s.keypoints_3d[4], s.keypoints_3d[5]) {
            (Some(i), Some(t)) => Some([0, 1, 2].map(|j| (i[j] + t[j]) / 2.0)),
            _ => None,
        })
        .collect();
    let objects: Vec<Option<[f64; 3]>> = demo.steps.iter().map(|s| s.s.object).collect();
    let mut obj = objects.clone();
    for f in 0..n {
        if objects[f].is_some() {
            continue;
        }
        let inside = objects[..f].iter().any(|o| o.is_some()) && objects[f + 1..].iter().any(|o| o.is_some());
        if !inside {
            counts.miss("object");
            continue;
        }
        let window_known =
            f >= w && obj[f - w..f].iter().all(|o| o.is_some()) && ee[f - w..=f].iter().all(|e| e.is_some());
        let (p, m) = if window_known {
            let o: Vec<[f64; 3]> = obj[..f].iter().map(|o| o.expect("checked")).collect();
            let mut e: Vec<[f64; 3]> = vec![[0.0; 3]; f - w];
            e.extend(ee[f - w..=f].iter().map(|e| e.expect("checked")));
            let (x, anchor) = object_features(&o, &e, f, w);
            let mut one = Samples::new(w, 9, 3);
            one.push(&x, &[0.0; 3]);
            let d = model.objects.predict(&one, device)?;
            ([0, 1, 2].map(|j| anchor[j] + d[j] as f64), FillMethod::Lstm)
        } else {
            (obj[f - 1].expect("a perceived object before, filled forward"), FillMethod::Hold)
        };
        obj[f] = Some(p);
        marks[f].object = Some(m);
        counts.fill("object", m);
    }
    for f in 0..n {
        let s = &mut out.steps[f];
        s.s.ee = ee[f];
        s.s.object = obj[f];
        s.a = match (ee[f], ee.get(f + 1).copied().flatten()) {
            (Some(a), Some(b)) => Some([0, 1, 2].map(|j| b[j] - a[j])),
            _ => None,
        };
        let any = marks[f].keypoints.iter().any(|m| m.is_some()) || marks[f].object.is_some();
        s.filled = any.then(|| marks[f].clone());
    }
    Ok(out)
}

/// Fills every episode of the folder `demos` with the model in `model_dir` and writes the
/// result to `out` (refused if it exists, unless `existing` says to replace it).
/// `progress(done, of)` reports episodes.
pub fn apply(
    model_dir: &Path,
    demos: &Path,
    out: &Path,
    existing: Existing,
    device: &Device,
    mut progress: impl FnMut(usize, usize),
) -> Result<ApplyReport> {
    let model = InfillModel::load(model_dir, device)?;
    let source = validate_dir(demos)?;
    let index_path = demos.join("index.json");
    let index: DemoIndex = serde_json::from_slice(&read_regular(&index_path, 256 << 20)?)
        .map_err(|e| Error::file(&index_path, format!("not an index: {e}")))?;
    if index.filled_by.is_some() {
        return Err(Error::file(demos, "its gaps were already filled (the index names a model): apply to a recording"));
    }
    let mut folder = Folder::open(out, &index.task, existing)?;
    let mut counts = Counts::default();
    let mut steps = 0;
    for (i, file) in source.files.iter().enumerate() {
        if virl_env::fsio::interrupted() {
            return Err(Error::file(out, "interrupted: nothing was written"));
        }
        let demo = read_demo(file)?;
        steps += demo.steps.len();
        folder.add(fill_counted(&demo, &model, device, &mut counts)?)?;
        progress(i + 1, source.files.len());
    }
    let methods = KEYPOINT_NAMES
        .iter()
        .enumerate()
        .map(|(k, name)| (name.to_string(), if k < 4 { FillMethod::LstmOffline } else { FillMethod::Linear }))
        .chain([("object".to_string(), FillMethod::Lstm)])
        .collect();
    folder.set_filled_by(FilledBy {
        model: model_dir.display().to_string(),
        model_hash: model.hash.clone(),
        source: demos.display().to_string(),
        methods,
    });
    let summary = folder.commit()?;
    Ok(ApplyReport {
        out: out.to_path_buf(),
        episodes: source.files.len(),
        steps,
        filled: counts.filled,
        still_missing: counts.missing,
        summary,
    })
}
