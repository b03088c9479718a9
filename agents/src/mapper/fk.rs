//! The restricted forward-kinematics network: the tool centre point of a robot, in its base
//! frame, as a function of the four joints the symbolic map moves (the paper's 4 → 256 → 64 → 3
//! ReLU MLP), the other joints held at the map's fixed values.
//!
//! Its data come from the robot model's own forward kinematics (the URDF chain that Rapier's
//! multibody is built from): joint values drawn uniformly within the four joints' limits.

use std::path::{Path, PathBuf};

use burn::prelude::*;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};
use virl_env::fsio::{Existing, read_text, write_atomic};
use virl_robots::symbolic::SymbolicMap;
use virl_robots::{Builtin, Robot};

use super::dense::{DenseNet, Scratch};
use crate::nn::train::{TrainConfig, TrainReport, fit, load_weights, mlp_settings, predict, save_weights};
use crate::nn::{MlpConfig, Normalizer, Samples};
use crate::{Error, Result};

/// `format` of an FK data file.
pub const DATA_FORMAT: &str = "virl-fk-data";
/// `format` of an FK model's `fk.json`.
pub const MODEL_FORMAT: &str = "virl-fk-model";
/// Version of both.
pub const VERSION: u32 = 1;
/// Most samples a data file may hold.
pub const MAX_SAMPLES: usize = 5_000_000;

/// A built-in arm with its TCP as the end effector, and its shipped symbolic map.
pub fn arm(name: &str) -> Result<(Robot, SymbolicMap)> {
    let b = Builtin::from_name(name)?;
    if b == Builtin::HumanArm {
        return Err(Error::invalid("--robot", "human_arm is the demonstrator, not a mapped robot (sawyer, lbr_iisy)"));
    }
    let robot = Robot::builtin(b).with_ee_link(b.tcp_link())?;
    let map = SymbolicMap::builtin(&robot).map_err(|e| Error::invalid("map", e))?;
    Ok((robot, map))
}

/// The true restricted FK: the TCP in the base frame with the mapped joints at `theta`.
pub fn true_fk(robot: &Robot, map: &SymbolicMap, theta: &[f64; 4]) -> Result<[f64; 3]> {
    let p = robot.ee_in_base(&map.with_mapped(theta))?;
    Ok([p.x, p.y, p.z])
}

/// Samples of the restricted FK, as written by `virl fk-data`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FkData {
    /// [`DATA_FORMAT`].
    pub format: String,
    /// [`VERSION`].
    pub version: u32,
    /// The robot.
    pub robot: String,
    /// The link whose position is sampled (the TCP).
    pub link: String,
    /// The frame positions are in (the robot's base link).
    pub frame: String,
    /// The four moving joints, in the map's order (hip, shoulder, elbow, wrist).
    pub joints: Vec<String>,
    /// The full configuration the other joints are held at, rad.
    pub fixed: Vec<f64>,
    /// The seed the samples were drawn with.
    pub seed: u64,
    /// Rows of `[θ1, θ2, θ3, θ4, x, y, z]` (rad, m).
    pub samples: Vec<[f64; 7]>,
}

/// Draws `n` samples with `seed`; `progress(done)` is called now and then.
pub fn generate(robot_name: &str, n: usize, seed: u64, mut progress: impl FnMut(usize)) -> Result<FkData> {
    if n == 0 || n > MAX_SAMPLES {
        return Err(Error::invalid("--samples", format!("{n}: must be in 1..={MAX_SAMPLES}")));
    }
    let (robot, map) = arm(robot_name)?;
    let limits = map.mapped_limits();
    let mut rng = StdRng::seed_from_u64(seed);
    let mut samples = Vec::with_capacity(n);
    for i in 0..n {
        let mut theta = [0.0; 4];
        for (t, (lo, hi)) in theta.iter_mut().zip(limits) {
            *t = rng.random_range(lo..=hi);
        }
        let p = true_fk(&robot, &map, &theta)?;
        samples.push([theta[0], theta[1], theta[2], theta[3], p[0], p[1], p[2]]);
        if i % 4096 == 0 {
            progress(i);
        }
    }
    progress(n);
    Ok(FkData {
        format: DATA_FORMAT.into(),
        version: VERSION,
        robot: robot_name.into(),
        link: robot.links()[robot.ee_link()].name.clone(),
        frame: robot.links()[robot.base_link()].name.clone(),
        joints: map.mapped_names().into_iter().map(String::from).collect(),
        fixed: map.fixed.clone(),
        seed,
        samples,
    })
}

/// Writes a data file (temporary file, then rename).
pub fn write_data(path: &Path, data: &FkData, existing: Existing) -> Result<()> {
    let text = serde_json::to_vec(data).expect("FK data serialise");
    Ok(write_atomic(path, &text, existing)?)
}

/// Reads and checks a data file: its format, its robot and joints against the shipped map, finite
/// values within the joints' limits, and the first samples against the robot's FK (a file of
/// another robot or map is an error, not a net that learns the wrong arm).
pub fn read_data(path: &Path) -> Result<FkData> {
    let text = read_text(path, 1 << 30)?;
    let de = &mut serde_json::Deserializer::from_str(&text);
    let data: FkData = serde_path_to_error::deserialize(de)
        .map_err(|e| Error::file(path, format!("not an FK data file: field `{}`: {}", e.path(), e.inner())))?;
    let bad = |m: String| Error::file(path, m);
    if data.format != DATA_FORMAT {
        return Err(bad(format!("format '{}': expected '{DATA_FORMAT}'", data.format)));
    }
    if data.version != VERSION {
        return Err(bad(format!("version {}: this virl reads version {VERSION}", data.version)));
    }
    let (robot, map) = arm(&data.robot).map_err(|e| bad(format!("robot: {e}")))?;
    let names = map.mapped_names();
    if data.joints != names {
        return Err(bad(format!("joints {:?}: the {} map moves {names:?}", data.joints, data.robot)));
    }
    if data.fixed.len() != map.fixed.len() || data.fixed.iter().zip(&map.fixed).any(|(a, b)| (a - b).abs() > 1e-12) {
        return Err(bad(format!("fixed {:?}: the {} map holds {:?}", data.fixed, data.robot, map.fixed)));
    }
    if data.samples.is_empty() || data.samples.len() > MAX_SAMPLES {
        return Err(bad(format!("{} samples: must be 1..={MAX_SAMPLES}", data.samples.len())));
    }
    let limits = map.mapped_limits();
    for (k, row) in data.samples.iter().enumerate() {
        if let Some(c) = row.iter().position(|v| !v.is_finite()) {
            return Err(bad(format!("sample {k}: value {c} is not finite")));
        }
        for (c, ((lo, hi), v)) in limits.iter().zip(row).enumerate() {
            if *v < lo - 1e-9 || *v > hi + 1e-9 {
                return Err(bad(format!("sample {k}: joint '{}' = {v} is outside [{lo}, {hi}]", names[c])));
            }
        }
    }
    for (k, row) in data.samples.iter().take(16).enumerate() {
        let p = true_fk(&robot, &map, &[row[0], row[1], row[2], row[3]])?;
        let e = crate::planning::distance(&p, &row[4..]);
        if e > 1e-6 {
            return Err(bad(format!(
                "sample {k}: the position is {:.1} mm from the {} model's FK (another robot or model?)",
                e * 1e3,
                data.robot
            )));
        }
    }
    Ok(data)
}

/// Settings of `virl train fk`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FkTrainConfig {
    /// Hidden widths (the paper's 256, 64).
    pub hidden: Vec<usize>,
    /// Adam's learning rate (the paper's 1e-3).
    pub learning_rate: f64,
    /// Minibatch size.
    pub batch_size: usize,
    /// Most epochs.
    pub max_epochs: usize,
    /// Epochs without a better validation loss before stopping.
    pub patience: usize,
    /// Share of the samples held out for validation (early stopping).
    pub validation: f64,
    /// Share of the samples held out for the reported test error.
    pub test: f64,
}

impl Default for FkTrainConfig {
    fn default() -> Self {
        FkTrainConfig {
            hidden: vec![256, 64],
            learning_rate: 1e-3,
            batch_size: 256,
            max_epochs: 300,
            patience: 20,
            validation: 0.1,
            test: 0.1,
        }
    }
}

impl FkTrainConfig {
    /// Checks every value, naming it.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [("validation", self.validation), ("test", self.test)] {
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
        MlpConfig::new(4, self.hidden.clone(), 3)
    }
}

/// Position errors, mm.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ErrorStats {
    /// Mean.
    pub mean_mm: f64,
    /// 95th percentile.
    pub p95_mm: f64,
    /// Largest.
    pub max_mm: f64,
    /// Samples.
    pub samples: usize,
}

impl ErrorStats {
    /// Of errors in metres.
    pub fn of(errors_m: &[f64]) -> ErrorStats {
        let mut e: Vec<f64> = errors_m.iter().map(|v| v * 1e3).collect();
        e.sort_by(f64::total_cmp);
        let n = e.len();
        let p95 = if n == 0 { f64::NAN } else { e[((n as f64 * 0.95).ceil() as usize).clamp(1, n) - 1] };
        ErrorStats {
            mean_mm: if n == 0 { f64::NAN } else { e.iter().sum::<f64>() / n as f64 },
            p95_mm: p95,
            max_mm: e.last().copied().unwrap_or(f64::NAN),
            samples: n,
        }
    }
}

/// `fk.json`: everything but the weights.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FkModelFile {
    /// [`MODEL_FORMAT`].
    pub format: String,
    /// [`VERSION`].
    pub version: u32,
    /// The robot.
    pub robot: String,
    /// The moving joints.
    pub joints: Vec<String>,
    /// Where the data came from, and their hash.
    pub data: String,
    /// FNV-1a hash of the data file.
    pub data_hash: String,
    /// The seed of the weights and the split.
    pub seed: u64,
    /// The settings.
    pub config: FkTrainConfig,
    /// Input normalisation (joint angles).
    pub input: Normalizer,
    /// Output normalisation (positions).
    pub output: Normalizer,
    /// The training run.
    pub report: TrainReport,
    /// Error on the held-out test samples.
    pub test: ErrorStats,
    /// Error on the validation samples.
    pub validation_error: ErrorStats,
}

/// A trained restricted-FK network, ready for the IK.
#[derive(Clone, Debug)]
pub struct FkModel {
    /// The robot (TCP as end effector).
    pub robot: Robot,
    /// Its symbolic map.
    pub map: SymbolicMap,
    /// The network, normalisation folded in.
    pub net: DenseNet,
    /// The model file's contents.
    pub file: FkModelFile,
}

impl FkModel {
    /// The TCP position the network predicts for `theta`.
    pub fn predict(&self, theta: &[f64; 4], scratch: &mut Scratch) -> [f64; 3] {
        let y = self.net.forward(theta, scratch);
        [y[0], y[1], y[2]]
    }

    /// Reads a model folder written by [`train`] (`fk.json`, `fk.bpk`); a missing, truncated or
    /// edited file is an error naming it.
    pub fn load(dir: &Path, device: &Device) -> Result<FkModel> {
        let meta = dir.join("fk.json");
        let text = read_text(&meta, 16 << 20)?;
        let de = &mut serde_json::Deserializer::from_str(&text);
        let file: FkModelFile = serde_path_to_error::deserialize(de)
            .map_err(|e| Error::file(&meta, format!("not an FK model: field `{}`: {}", e.path(), e.inner())))?;
        if file.format != MODEL_FORMAT || file.version != VERSION {
            return Err(Error::file(
                &meta,
                format!("format '{}' version {}: expected '{MODEL_FORMAT}' {VERSION}", file.format, file.version),
            ));
        }
        file.config.validate().map_err(|e| Error::file(&meta, format!("config: {e}")))?;
        let (robot, map) = arm(&file.robot).map_err(|e| Error::file(&meta, format!("robot: {e}")))?;
        if file.joints != map.mapped_names() {
            return Err(Error::file(
                &meta,
                format!("joints {:?} differ from the map's {:?}", file.joints, map.mapped_names()),
            ));
        }
        if !file.input.fits(4) || !file.output.fits(3) {
            return Err(Error::file(&meta, "input/output normalisation: wrong sizes, or not finite and positive"));
        }
        let mlp = load_weights(&file.config.net(), &device.clone().without_autodiff(), &dir.join("fk.bpk"))?;
        let net = DenseNet::from_linears(mlp.layers(), &file.input, &file.output)?;
        Ok(FkModel { robot, map, net, file })
    }
}

/// What [`train`] wrote.
#[derive(Clone, Debug)]
pub struct Trained {
    /// The model.
    pub model: FkModel,
    /// The folder.
    pub dir: PathBuf,
}

fn samples(rows: &[&[f64; 7]], input: &Normalizer, output: &Normalizer) -> Samples {
    let mut s = Samples::new(1, 4, 3);
    for r in rows {
        let mut x: Vec<f32> = r[..4].iter().map(|v| *v as f32).collect();
        let mut y: Vec<f32> = r[4..].iter().map(|v| *v as f32).collect();
        input.apply(&mut x);
        output.apply(&mut y);
        s.push(&x, &y);
    }
    s
}

fn position_errors(pred: &[f32], rows: &[&[f64; 7]], output: &Normalizer) -> Vec<f64> {
    let mut p = pred.to_vec();
    output.invert(&mut p);
    p.chunks(3).zip(rows).map(|(y, r)| (0..3).map(|k| (y[k] as f64 - r[4 + k]).powi(2)).sum::<f64>().sqrt()).collect()
}

/// Trains the network on `data` (read from `data_path`), split by a shuffle of `seed` into
/// training, validation and test samples, and writes `fk.bpk`, `fk.json` and `fk_loss.png` into
/// `out`. `on_epoch(epoch, train, validation)` reports progress.
pub fn train(
    data: &FkData,
    data_path: &Path,
    cfg: &FkTrainConfig,
    seed: u64,
    out: &Path,
    device: &Device,
    on_epoch: impl FnMut(usize, f64, f64),
) -> Result<Trained> {
    cfg.validate()?;
    let n = data.samples.len();
    let n_test = ((n as f64) * cfg.test).round() as usize;
    let n_val = ((n as f64) * cfg.validation).round() as usize;
    if n_test == 0 || n_val == 0 || n - n_test - n_val < cfg.batch_size.min(16) {
        return Err(Error::invalid(
            "data",
            format!("{n} samples are too few to split into training, validation and test"),
        ));
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(&mut StdRng::seed_from_u64(seed ^ 0xf4_11_da_7a));
    let rows = |idx: &[usize]| -> Vec<&[f64; 7]> { idx.iter().map(|&i| &data.samples[i]).collect() };
    let (test_idx, rest) = order.split_at(n_test);
    let (val_idx, train_idx) = rest.split_at(n_val);
    let (train_rows, val_rows, test_rows) = (rows(train_idx), rows(val_idx), rows(test_idx));
    let flat = |rows: &[&[f64; 7]], r: std::ops::Range<usize>| -> Vec<f32> {
        rows.iter().flat_map(|row| row[r.clone()].iter().map(|v| *v as f32)).collect()
    };
    let input = Normalizer::fit(&flat(&train_rows, 0..4), 4);
    let output = Normalizer::fit(&flat(&train_rows, 4..7), 3);
    let (train_s, val_s, test_s) = (
        samples(&train_rows, &input, &output),
        samples(&val_rows, &input, &output),
        samples(&test_rows, &input, &output),
    );
    let (net, report) = fit(&cfg.net(), &train_s, &val_s, &cfg.train()?, seed, device, None, false, on_epoch)?;
    if virl_env::fsio::interrupted() {
        return Err(Error::invalid("train fk", "interrupted; nothing was written"));
    }
    let test = ErrorStats::of(&position_errors(&predict(&net, &test_s, 4096, device)?, &test_rows, &output));
    let validation_error = ErrorStats::of(&position_errors(&predict(&net, &val_s, 4096, device)?, &val_rows, &output));
    std::fs::create_dir_all(out).map_err(|e| Error::file(out, format!("cannot create: {e}")))?;
    save_weights(&net, &out.join("fk.bpk"))?;
    let bytes = std::fs::read(data_path).map_err(|e| Error::file(data_path, format!("cannot read: {e}")))?;
    let file = FkModelFile {
        format: MODEL_FORMAT.into(),
        version: VERSION,
        robot: data.robot.clone(),
        joints: data.joints.clone(),
        data: data_path.display().to_string(),
        data_hash: virl_env::demos::fnv(&bytes),
        seed,
        config: cfg.clone(),
        input,
        output,
        report,
        test,
        validation_error,
    };
    let curve = |v: &[f64]| -> Vec<(f64, f64)> {
        v.iter().enumerate().filter(|(_, l)| **l > 0.0).map(|(i, l)| ((i + 1) as f64, l.log10())).collect()
    };
    crate::plot::curves(
        &out.join("fk_loss.png"),
        &format!("restricted FK of the {}: loss", data.robot),
        "epoch",
        "log10 MSE (normalised)",
        &[
            ("training".into(), curve(&file.report.train_loss)),
            ("validation".into(), curve(&file.report.validation_loss)),
        ],
    )?;
    write_atomic(&out.join("fk.json"), &serde_json::to_vec_pretty(&file).expect("serialises"), Existing::Replace)?;
    let model = FkModel::load(out, device)?;
    Ok(Trained { model, dir: out.to_path_buf() })
}
