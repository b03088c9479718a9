//! The human side of the mapper: the four arm angles the symbolic map reads, from keypoints, and
//! the human-joint IK network (the paper's 3 → 256 → 64 → 32 → 9: wrist xyz → hip, shoulder and
//! elbow xyz) that gives a whole-arm posture for a hand position the policy asks for.
//!
//! The angles, with the demonstrator facing +x and z up (world frame):
//! - `hip_yaw` ψ: the azimuth of the vertical plane through the shoulder and the wrist (through
//!   the elbow when the wrist is within 5 cm of straight below the shoulder), oriented forward,
//!   so within ±90°, + to the left;
//! - the arm's plane is the vertical plane at azimuth ψ; φ(v) is a segment's angle in it from
//!   straight down (0 hanging, π/2 forward, π up);
//! - `shoulder_elevation` σ = φ(elbow − shoulder);
//! - `elbow_flexion` ε = φ(wrist − elbow) − σ (the forearm raised from the upper arm's line);
//! - `wrist_flexion` ω = φ(wrist − elbow) − φ(hand − wrist), the hand point being the midpoint
//!   of the index and thumb keypoints (the hand lowered from the forearm's line, palm down).

use std::path::Path;

use burn::prelude::*;
use serde::{Deserialize, Serialize};
use virl_env::fsio::{Existing, read_text, write_atomic};

use super::dense::{DenseNet, Scratch};
use super::fk::ErrorStats;
use crate::infill::data::{SplitConfig, Track, load_tracks, split};
use crate::nn::train::{TrainConfig, TrainReport, fit, load_weights, mlp_settings, predict, save_weights};
use crate::nn::{MlpConfig, Normalizer, Samples};
use crate::{Error, Result};

fn sub(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// The four angles (rad, in `HumanAngle::ALL` order) of an arm: hip, shoulder, elbow, wrist and
/// hand (index–thumb midpoint) positions.
pub fn human_angles(shoulder: &[f64; 3], elbow: &[f64; 3], wrist: &[f64; 3], hand: &[f64; 3]) -> [f64; 4] {
    let (upper, fore, palm) = (sub(elbow, shoulder), sub(wrist, elbow), sub(hand, wrist));
    let reach = sub(wrist, shoulder);
    let azimuth = if reach[0].hypot(reach[1]) > 0.05 {
        reach[1].atan2(reach[0])
    } else if upper[0].hypot(upper[1]) > 1e-6 {
        upper[1].atan2(upper[0])
    } else {
        0.0
    };
    // A vertical plane has two orientations; take the one facing forward, so that a hand behind
    // the shoulder reads as the arm extended backwards (negative elevation), not as a turn.
    use std::f64::consts::{FRAC_PI_2, PI};
    let psi = if azimuth > FRAC_PI_2 {
        azimuth - PI
    } else if azimuth < -FRAC_PI_2 {
        azimuth + PI
    } else {
        azimuth
    };
    let (c, s) = (psi.cos(), psi.sin());
    let phi = |v: &[f64; 3]| (v[0] * c + v[1] * s).atan2(-v[2]);
    let (pu, pf, ph) = (phi(&upper), phi(&fore), phi(&palm));
    [psi, pu, pf - pu, pf - ph]
}

/// Settings of `virl train human-ik`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HumanIkConfig {
    /// Hidden widths (the paper's 256, 64, 32).
    pub hidden: Vec<usize>,
    /// Adam's learning rate (the paper's 1e-3).
    pub learning_rate: f64,
    /// Minibatch size.
    pub batch_size: usize,
    /// Most epochs.
    pub max_epochs: usize,
    /// Epochs without a better validation loss before stopping.
    pub patience: usize,
    /// How episodes are split (by episode; optionally a held-out subject as the test set).
    pub split: SplitConfig,
}

impl Default for HumanIkConfig {
    fn default() -> Self {
        HumanIkConfig {
            hidden: vec![256, 64, 32],
            learning_rate: 1e-3,
            batch_size: 256,
            max_epochs: 200,
            patience: 15,
            split: SplitConfig::default(),
        }
    }
}

impl HumanIkConfig {
    /// Checks every value, naming it.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [("split.validation", self.split.validation), ("split.test", self.split.test)] {
            if !(v > 0.0 && v < 0.5) {
                return Err(Error::invalid(name, format!("{v}: must be in (0, 0.5)")));
            }
        }
        self.train().map(|_| ())
    }

    fn train(&self) -> Result<TrainConfig> {
        mlp_settings(&self.hidden, self.learning_rate, self.batch_size, self.max_epochs, self.patience)
    }

    fn net(&self) -> MlpConfig {
        MlpConfig::new(3, self.hidden.clone(), 9)
    }
}

/// Frames of tracks with all four keypoints perceived: (wrist, [hip, shoulder, elbow]) and the
/// true [hip, shoulder, elbow].
fn rows(tracks: &[Track]) -> Vec<([f64; 3], [f64; 9], [f64; 9])> {
    let mut out = Vec::new();
    for t in tracks {
        for (seen, truth) in t.keypoints_seen.iter().zip(&t.keypoints_true) {
            if let [Some(h), Some(s), Some(e), Some(w)] = seen {
                let mut y = [0.0; 9];
                let mut yt = [0.0; 9];
                for (k, (p, q)) in [h, s, e].iter().zip(&truth[..3]).enumerate() {
                    y[3 * k..3 * k + 3].copy_from_slice(&p[..]);
                    yt[3 * k..3 * k + 3].copy_from_slice(&q[..]);
                }
                out.push((*w, y, yt));
            }
        }
    }
    out
}

fn samples(rows: &[([f64; 3], [f64; 9], [f64; 9])], input: &Normalizer, output: &Normalizer) -> Samples {
    let mut s = Samples::new(1, 3, 9);
    for (w, y, _) in rows {
        let mut x: Vec<f32> = w.iter().map(|v| *v as f32).collect();
        let mut t: Vec<f32> = y.iter().map(|v| *v as f32).collect();
        input.apply(&mut x);
        output.apply(&mut t);
        s.push(&x, &t);
    }
    s
}

/// Held-out errors of the human IK, per keypoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HumanIkErrors {
    /// Against the perceived (in-filled) keypoints it was trained to predict.
    pub perceived: [ErrorStats; 3],
    /// Against the true keypoints.
    pub truth: [ErrorStats; 3],
}

/// `human_ik.json`: everything but the weights.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HumanIkFile {
    /// `virl-human-ik`.
    pub format: String,
    /// 1.
    pub version: u32,
    /// The demonstrations.
    pub demos: String,
    /// Test episodes' files.
    pub test_episodes: Vec<String>,
    /// The seed of the weights and the split.
    pub seed: u64,
    /// The settings.
    pub config: HumanIkConfig,
    /// Input normalisation (wrist).
    pub input: Normalizer,
    /// Output normalisation (hip, shoulder, elbow).
    pub output: Normalizer,
    /// The training run.
    pub report: TrainReport,
    /// Test errors (hip, shoulder, elbow).
    pub test: HumanIkErrors,
    /// The demonstrator's arm angles over the test frames: 5th, 50th and 95th percentiles, deg.
    pub angles_deg: std::collections::BTreeMap<String, [f64; 3]>,
    /// The mean hand point (index–thumb midpoint) less the wrist over the training frames,
    /// world, m: the wrist for a hand target is the target less this.
    pub hand_offset: [f64; 3],
}

/// The mean of hand − wrist over the tracks' frames where both are perceived.
fn hand_offset(tracks: &[Track]) -> [f64; 3] {
    let (mut sum, mut n) = ([0.0; 3], 0usize);
    for t in tracks {
        for (kp, ee) in t.keypoints_seen.iter().zip(&t.ee_seen) {
            if let (Some(w), Some(h)) = (kp[3], ee) {
                for k in 0..3 {
                    sum[k] += h[k] - w[k];
                }
                n += 1;
            }
        }
    }
    sum.map(|v| if n > 0 { v / n as f64 } else { 0.0 })
}

/// The 5th, 50th and 95th percentiles of each arm angle over the tracks' perceived frames, deg.
pub fn angle_percentiles(tracks: &[Track]) -> std::collections::BTreeMap<String, [f64; 3]> {
    let mut per: Vec<Vec<f64>> = vec![vec![]; 4];
    for t in tracks {
        for (kp, ee) in t.keypoints_seen.iter().zip(&t.ee_seen) {
            if let ([_, Some(s), Some(e), Some(w)], Some(h)) = (kp, ee) {
                for (v, a) in per.iter_mut().zip(human_angles(s, e, w, h)) {
                    v.push(a.to_degrees());
                }
            }
        }
    }
    let mut out = std::collections::BTreeMap::new();
    for (a, mut v) in virl_robots::symbolic::HumanAngle::ALL.iter().zip(per) {
        if v.is_empty() {
            continue;
        }
        v.sort_by(f64::total_cmp);
        let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
        out.insert(a.name().to_string(), [q(0.05), q(0.5), q(0.95)]);
    }
    out
}

/// A trained human-joint IK.
#[derive(Clone, Debug)]
pub struct HumanIk {
    /// The network, normalisation folded in.
    pub net: DenseNet,
    /// Its file.
    pub file: HumanIkFile,
}

impl HumanIk {
    /// Hip, shoulder and elbow for a wrist position.
    pub fn posture(&self, wrist: &[f64; 3], scratch: &mut Scratch) -> [[f64; 3]; 3] {
        let y = self.net.forward(wrist, scratch);
        [[y[0], y[1], y[2]], [y[3], y[4], y[5]], [y[6], y[7], y[8]]]
    }

    /// Reads a folder written by [`train_human_ik`]; a bad file is an error naming it.
    pub fn load(dir: &Path, device: &Device) -> Result<HumanIk> {
        let meta = dir.join("human_ik.json");
        let text = read_text(&meta, 16 << 20)?;
        let de = &mut serde_json::Deserializer::from_str(&text);
        let file: HumanIkFile = serde_path_to_error::deserialize(de)
            .map_err(|e| Error::file(&meta, format!("not a human-IK model: field `{}`: {}", e.path(), e.inner())))?;
        if file.format != "virl-human-ik" || file.version != 1 {
            return Err(Error::file(
                &meta,
                format!("format '{}' version {}: expected 'virl-human-ik' 1", file.format, file.version),
            ));
        }
        file.config.validate().map_err(|e| Error::file(&meta, format!("config: {e}")))?;
        if !file.input.fits(3) || !file.output.fits(9) {
            return Err(Error::file(&meta, "input/output normalisation: wrong sizes, or not finite and positive"));
        }
        let mlp = load_weights(&file.config.net(), &device.clone().without_autodiff(), &dir.join("human_ik.bpk"))?;
        let net = DenseNet::from_linears(mlp.layers(), &file.input, &file.output)?;
        Ok(HumanIk { net, file })
    }
}

fn errors(pred: &[f32], rows: &[([f64; 3], [f64; 9], [f64; 9])], output: &Normalizer) -> HumanIkErrors {
    let mut p = pred.to_vec();
    output.invert(&mut p);
    let (mut seen, mut truth): (Vec<Vec<f64>>, Vec<Vec<f64>>) = (vec![vec![]; 3], vec![vec![]; 3]);
    for (y, (_, ys, yt)) in p.chunks(9).zip(rows) {
        for k in 0..3 {
            let d = |t: &[f64; 9]| (0..3).map(|j| (y[3 * k + j] as f64 - t[3 * k + j]).powi(2)).sum::<f64>().sqrt();
            seen[k].push(d(ys));
            truth[k].push(d(yt));
        }
    }
    let stats = |v: &[Vec<f64>]| [ErrorStats::of(&v[0]), ErrorStats::of(&v[1]), ErrorStats::of(&v[2])];
    HumanIkErrors { perceived: stats(&seen), truth: stats(&truth) }
}

/// Trains the human IK on a demonstration folder (fill it with `virl infill apply` first: the
/// frames where a keypoint is missing are left out), split by episode, and writes
/// `human_ik.bpk` and `human_ik.json` into `out`.
pub fn train_human_ik(
    demos: &Path,
    cfg: &HumanIkConfig,
    seed: u64,
    out: &Path,
    device: &Device,
    on_epoch: impl FnMut(usize, f64, f64),
) -> Result<HumanIk> {
    cfg.validate()?;
    let parts = split(load_tracks(demos)?, &cfg.split, seed)?;
    let (tr, va, te) = (rows(&parts.train), rows(&parts.validation), rows(&parts.test));
    if tr.len() < 16 || va.is_empty() || te.is_empty() {
        return Err(Error::file(
            demos,
            format!("{} / {} / {} frames with every arm keypoint perceived: too few", tr.len(), va.len(), te.len()),
        ));
    }
    let flat_x: Vec<f32> = tr.iter().flat_map(|r| r.0.iter().map(|v| *v as f32)).collect();
    let flat_y: Vec<f32> = tr.iter().flat_map(|r| r.1.iter().map(|v| *v as f32)).collect();
    let input = Normalizer::fit(&flat_x, 3);
    let output = Normalizer::fit(&flat_y, 9);
    let (s_tr, s_va, s_te) =
        (samples(&tr, &input, &output), samples(&va, &input, &output), samples(&te, &input, &output));
    let (net, report) = fit(&cfg.net(), &s_tr, &s_va, &cfg.train()?, seed, device, None, false, on_epoch)?;
    if virl_env::fsio::interrupted() {
        return Err(Error::invalid("train human-ik", "interrupted; nothing was written"));
    }
    let test = errors(&predict(&net, &s_te, 4096, device)?, &te, &output);
    std::fs::create_dir_all(out).map_err(|e| Error::file(out, format!("cannot create: {e}")))?;
    save_weights(&net, &out.join("human_ik.bpk"))?;
    let file = HumanIkFile {
        format: "virl-human-ik".into(),
        version: 1,
        demos: demos.display().to_string(),
        test_episodes: parts.test.iter().map(|t| t.file.clone()).collect(),
        seed,
        config: cfg.clone(),
        input,
        output,
        report,
        test,
        angles_deg: angle_percentiles(&parts.test),
        hand_offset: hand_offset(&parts.train),
    };
    write_atomic(
        &out.join("human_ik.json"),
        &serde_json::to_vec_pretty(&file).expect("serialises"),
        Existing::Replace,
    )?;
    HumanIk::load(out, device)
}
