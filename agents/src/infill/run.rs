//! `virl infill train`: data, the three networks, their files, and the report.
//!
//! A model folder holds, per network (`keypoints`, `keypoints_offline`, `objects`), the weights
//! (`NAME.bpk`, burnpack) and `NAME.json` (network config, input and output normalisation,
//! training report), plus `infill.json` (the run's settings and metrics) and `checkpoints/`
//! (each network's last epoch, optimiser state and best weights, for `--resume`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use burn::prelude::*;
use serde::{Deserialize, Serialize};
use virl_env::fsio::{Existing, read_text, write_atomic};

use super::data::{Split, SplitConfig};
use super::metrics::XyzMetrics;
use super::{InfillConfig, MethodMetrics, Trained};
use crate::nn::train::{Checkpoint, TrainConfig, TrainReport, fit, load_weights};
use crate::nn::{Normalizer, Samples, SeqRegressorConfig};
use crate::{Error, Result};

/// Everything a training run is configured by (the `--config` file, JSON).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// Windows and synthetic gaps.
    pub infill: InfillConfig,
    /// Episode split.
    pub split: SplitConfig,
    /// Training loop (Adam learning rate, batch size, epochs, patience).
    pub learning_rate: f64,
    /// Samples per minibatch.
    pub batch_size: usize,
    /// Most epochs per network.
    pub max_epochs: usize,
    /// Early-stopping patience, epochs.
    pub patience: usize,
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            infill: InfillConfig::default(),
            split: SplitConfig::default(),
            learning_rate: 1e-3,
            batch_size: 256,
            max_epochs: 60,
            patience: 8,
        }
    }
}

impl RunConfig {
    /// A configuration that trains in seconds (tests, `--quick`).
    pub fn quick() -> RunConfig {
        RunConfig { max_epochs: 4, patience: 2, batch_size: 128, ..RunConfig::default() }
    }

    /// The training-loop part.
    pub fn train(&self) -> TrainConfig {
        TrainConfig::new()
            .with_learning_rate(self.learning_rate)
            .with_batch_size(self.batch_size)
            .with_max_epochs(self.max_epochs)
            .with_patience(self.patience)
    }

    /// Reads a JSON config file (unknown fields are errors naming the field).
    pub fn from_file(path: &Path) -> Result<RunConfig> {
        let text = read_text(path, 1 << 20)?;
        let de = &mut serde_json::Deserializer::from_str(&text);
        let cfg: RunConfig = serde_path_to_error::deserialize(de)
            .map_err(|e| Error::file(path, format!("field `{}`: {}", e.path(), e.inner())))?;
        cfg.validate().map_err(|e| Error::file(path, e))?;
        Ok(cfg)
    }

    /// Checks the values.
    pub fn validate(&self) -> Result<()> {
        let w = self.infill.window;
        if !(2..=200).contains(&w) {
            return Err(Error::invalid("infill.window", format!("{w}: must be in 2..=200")));
        }
        if let Some(ow) = self.infill.offline_window
            && !(2..=200).contains(&ow)
        {
            return Err(Error::invalid("infill.offline_window", format!("{ow}: must be in 2..=200")));
        }
        if !(0.0..=0.5).contains(&self.infill.synthetic_gap_rate) {
            return Err(Error::invalid("infill.synthetic_gap_rate", "must be in [0, 0.5]"));
        }
        if self.infill.feedback_rounds > 10 {
            return Err(Error::invalid("infill.feedback_rounds", "must be at most 10"));
        }
        if !(1..=20).contains(&self.infill.mask_draws) {
            return Err(Error::invalid("infill.mask_draws", "must be in 1..=20"));
        }
        if !(1..=1000).contains(&self.infill.max_gap) {
            return Err(Error::invalid("infill.max_gap", "must be in 1..=1000"));
        }
        for (name, v) in [("split.validation", self.split.validation), ("split.test", self.split.test)] {
            if !(v > 0.0 && v < 0.5) {
                return Err(Error::invalid(name, format!("{v}: must be in (0, 0.5)")));
            }
        }
        self.train().validate()
    }
}

/// A network's file beside its weights.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetFile {
    /// The network's configuration (burn `Config` JSON).
    pub config: serde_json::Value,
    /// Input normalisation.
    pub input: Normalizer,
    /// Output normalisation.
    pub output: Normalizer,
    /// How it was trained.
    pub report: TrainReport,
}

/// What `virl infill train` reports.
#[derive(Clone, Debug, Serialize)]
pub struct InfillReport {
    /// Keypoint errors: method → keypoint → axis metrics.
    pub keypoints: MethodMetrics,
    /// Object errors: method → axis metrics.
    pub objects: BTreeMap<String, XyzMetrics>,
    /// Training wall time of the three networks in this process, s.
    pub train_s: f64,
    /// Episodes in each split.
    pub episodes: BTreeMap<String, usize>,
    /// Each network's training report.
    pub training: BTreeMap<String, TrainReport>,
    /// The seed.
    pub seed: u64,
}

const NETS: [&str; 3] = ["keypoints", "keypoints_offline", "objects"];

fn net_config(name: &str) -> SeqRegressorConfig {
    match name {
        "keypoints" => super::keypoint_net(false),
        "keypoints_offline" => super::keypoint_net(true),
        _ => super::object_net(),
    }
}

fn samples(name: &str, tracks: &[super::data::Track], cfg: &InfillConfig, seed: u64) -> Samples {
    match name {
        "keypoints" => super::keypoint_samples(tracks, cfg, seed),
        "keypoints_offline" => super::offline_samples(tracks, cfg, seed),
        _ => super::object_samples(tracks, cfg),
    }
}

/// Trains the three networks on `split` into `out`, and scores every method on the test split.
/// `out` must not hold a finished model unless `existing` is [`Existing::Replace`]; `resume`
/// continues from the checkpoints in `out`. `progress(network, epoch, of)` reports epochs (from
/// two threads at once when the thread pool has two: the networks train side by side).
#[allow(clippy::too_many_arguments)]
pub fn train_all(
    split: &Split,
    cfg: &RunConfig,
    seed: u64,
    out: &Path,
    existing: Existing,
    resume: bool,
    device: &Device,
    progress: impl Fn(&str, usize, usize) + Sync,
) -> Result<InfillReport> {
    cfg.validate()?;
    let summary = out.join("infill.json");
    if summary.exists() && existing != Existing::Replace && !resume {
        return Err(Error::file(
            out,
            "holds a trained in-fill model; pass --force to replace it or --resume to continue",
        ));
    }
    if resume && !Checkpoint::new(&out.join("checkpoints").join(NETS[0])).exists() {
        return Err(Error::file(out, "--resume: no checkpoint here (checkpoints/keypoints/state.json missing)"));
    }
    std::fs::create_dir_all(out).map_err(|e| Error::file(out, format!("cannot create: {e}")))?;
    let train_net = |i: usize| -> Result<(TrainReport, Trained)> {
        let name = NETS[i];
        let net = net_config(name);
        let mut train = samples(name, &split.train, &cfg.infill, seed.wrapping_add(i as u64));
        let mut val = samples(name, &split.validation, &cfg.infill, seed.wrapping_add(100 + i as u64));
        let input = Normalizer::fit(&train.x, train.d_input);
        let output = Normalizer::fit(&train.y, train.d_output);
        for s in [&mut train, &mut val] {
            input.apply(&mut s.x);
            output.apply(&mut s.y);
        }
        let checkpoint = Checkpoint::new(&out.join("checkpoints").join(name));
        let max = cfg.max_epochs;
        let rounds = if name == "keypoints" { cfg.infill.feedback_rounds } else { 0 };
        let stage_epochs = (cfg.max_epochs / (rounds + 1)).max(1);
        let first_epochs = if rounds > 0 { stage_epochs } else { cfg.max_epochs };
        let (mut model, mut report) = fit(
            &net,
            &train,
            &val,
            &cfg.train().with_max_epochs(first_epochs),
            seed.wrapping_add(i as u64),
            device,
            Some(&checkpoint),
            resume && checkpoint.exists(),
            |e, _, _| progress(name, e, max),
        )?;
        for round in 1..=rounds {
            // The latest model's own fills in its windows (as in a burst at test time), with the
            // first stage's normalisation, beside the first stage's windows.
            let latest =
                Trained { net: model.clone(), config: net.clone(), input: input.clone(), output: output.clone() };
            let round_seed = seed.wrapping_add(1000 * round as u64);
            let mut more = super::feedback_samples(&split.train, &cfg.infill, &latest, round_seed, device)?;
            let mut more_val =
                super::feedback_samples(&split.validation, &cfg.infill, &latest, round_seed + 1, device)?;
            for (s, first_stage) in [(&mut more, &train), (&mut more_val, &val)] {
                input.apply(&mut s.x);
                output.apply(&mut s.y);
                s.x.extend_from_slice(&first_stage.x);
                s.y.extend_from_slice(&first_stage.y);
            }
            let stage = Checkpoint::new(&out.join("checkpoints").join(format!("{name}_feedback_{round}")));
            let done = report.epochs;
            let (m, r) = crate::nn::train::fit_from(
                &net,
                Some(&model),
                &more,
                &more_val,
                &cfg.train().with_max_epochs(stage_epochs),
                round_seed,
                device,
                Some(&stage),
                resume && stage.exists(),
                |e, _, _| progress(name, done + e, max),
            )?;
            report.best_epoch = report.epochs + r.best_epoch;
            report.epochs += r.epochs;
            report.best_validation_loss = r.best_validation_loss;
            report.train_loss.extend(r.train_loss);
            report.validation_loss.extend(r.validation_loss);
            report.seconds += r.seconds;
            report.train_samples_per_second = r.train_samples_per_second;
            model = m;
        }
        if virl_env::fsio::interrupted() {
            return Err(Error::file(out, "interrupted: the checkpoints are kept, --resume continues the run"));
        }
        save_net(out, name, &net, &model, &input, &output, &report)?;
        Ok((report, Trained { net: model, config: net, input, output }))
    };
    // The networks are independent: the offline one (the longest) beside the other two when the
    // thread pool has two threads, one after the other with one. Each is the same either way.
    let ((keypoints, objects), offline) = rayon::join(|| (train_net(0), train_net(2)), || train_net(1));
    let mut trained = BTreeMap::new();
    let mut training = BTreeMap::new();
    let mut train_s = 0.0;
    for (name, result) in NETS.iter().zip([keypoints, offline, objects]) {
        let (report, model) = result?;
        train_s += report.seconds;
        training.insert(name.to_string(), report);
        trained.insert(name.to_string(), model);
    }
    let keypoints = super::score_keypoints(
        &split.test,
        &cfg.infill,
        trained.get("keypoints"),
        trained.get("keypoints_offline"),
        device,
    )?;
    let objects = super::score_objects(&split.test, &cfg.infill, trained.get("objects"), seed, device)?;
    let episodes = [("train", split.train.len()), ("validation", split.validation.len()), ("test", split.test.len())]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
    let report = InfillReport { keypoints, objects, train_s, episodes, training, seed };
    let text = serde_json::to_vec_pretty(&serde_json::json!({"config": cfg, "report": &report})).expect("serialises");
    write_atomic(&out.join("tables.md"), tables_markdown(&report).as_bytes(), Existing::Replace)?;
    write_atomic(&summary, &text, Existing::Replace)?;
    Ok(report)
}

fn save_net(
    out: &Path,
    name: &str,
    config: &SeqRegressorConfig,
    model: &crate::nn::SeqRegressor,
    input: &Normalizer,
    output: &Normalizer,
    report: &TrainReport,
) -> Result<()> {
    crate::nn::train::save_weights(model, &out.join(format!("{name}.bpk")))?;
    let file = NetFile {
        config: serde_json::from_str(&config.to_string()).expect("a burn config is JSON"),
        input: input.clone(),
        output: output.clone(),
        report: report.clone(),
    };
    let text = serde_json::to_vec_pretty(&file).expect("serialises");
    Ok(write_atomic(&out.join(format!("{name}.json")), &text, Existing::Replace)?)
}

/// Loads a network saved by [`train_all`]: its config and normalisation from `NAME.json`, its
/// weights from `NAME.bpk`; a missing or corrupt file, or weights that do not fit the config, is
/// an error naming the file.
pub fn load_net(dir: &Path, name: &str, device: &Device) -> Result<Trained> {
    let meta: PathBuf = dir.join(format!("{name}.json"));
    let file: NetFile = serde_json::from_str(&read_text(&meta, 64 << 20)?)
        .map_err(|e| Error::file(&meta, format!("not a network file: {e}")))?;
    let config: SeqRegressorConfig =
        serde_json::from_value(file.config.clone()).map_err(|e| Error::file(&meta, format!("field `config`: {e}")))?;
    let dims_ok = file.input.mean.len() == config.d_input && file.output.mean.len() == config.d_output;
    if !dims_ok {
        return Err(Error::file(&meta, "the normalisation does not fit the network's inputs and outputs"));
    }
    let net = load_weights(&config, device, &dir.join(format!("{name}.bpk")))?;
    Ok(Trained { net, config, input: file.input, output: file.output })
}

/// The settings and seed a model folder was trained with (its `infill.json`).
pub fn read_summary(dir: &Path) -> Result<(RunConfig, u64)> {
    let summary = dir.join("infill.json");
    let value: serde_json::Value = serde_json::from_str(&read_text(&summary, 256 << 20)?)
        .map_err(|e| Error::file(&summary, format!("not JSON: {e}")))?;
    let config: RunConfig = serde_json::from_value(value.get("config").cloned().unwrap_or_default())
        .map_err(|e| Error::file(&summary, format!("field `config`: {e}")))?;
    config.validate().map_err(|e| Error::file(&summary, e))?;
    let seed = value
        .pointer("/report/seed")
        .and_then(|s| s.as_u64())
        .ok_or_else(|| Error::file(&summary, "field `report.seed`: missing or not a whole number"))?;
    Ok((config, seed))
}

/// The paper's values this project carries: its worst keypoint R² (hip Z). The rest of its
/// Tables 2 and 4 is not reproduced here.
const PAPER_R2: [(&str, &str, f64); 1] = [("hip", "z", 0.29)];

/// One method's MSE, RMSE, MAE and R² cells on one axis (empty where it was not scored).
fn cells(metrics: Option<&XyzMetrics>, axis: &str) -> String {
    let Some(x) = metrics else { return " | | | |".into() };
    let a = match axis {
        "x" => x.x,
        "y" => x.y,
        _ => x.z,
    };
    let r2 = a.r2.map_or("null".to_string(), |v| format!("{v:.3}"));
    format!(" {:.2e} | {:.1} | {:.1} | {r2} |", a.mse, a.rmse * 1e3, a.mae * 1e3)
}

/// The test metrics in the layout of the paper's Tables 2 (keypoints) and 4 (objects): a row
/// per keypoint and axis, MSE (m²), RMSE, MAE (mm) and R² for each method, the paper's R²
/// where this project carries it.
pub fn tables_markdown(report: &InfillReport) -> String {
    let methods = ["lstm", "lstm_offline", "linear", "hold", "constant_velocity"];
    let mut s = String::from(
        "# In-fill on the test episodes' missed frames\n\n\
         MSE in m², RMSE and MAE in mm, R² against the variance of the true values over the scored frames \
         (null below 1 mm²). The paper's values: only its worst R² (hip Z, 0.29) is carried here.\n\n\
         ## Table 2: keypoints\n\n| keypoint | axis | paper R² |",
    );
    for m in methods {
        s += &format!(" {m} MSE | {m} RMSE | {m} MAE | {m} R² |");
    }
    s += "\n|---|---|---|";
    s += &"---|---|---|---|".repeat(methods.len());
    s += "\n";
    for kp in ["hip", "shoulder", "elbow", "wrist"] {
        for axis in ["x", "y", "z"] {
            let paper = PAPER_R2
                .iter()
                .find(|(k, a, _)| *k == kp && *a == axis)
                .map_or("".to_string(), |p| format!("{:.2}", p.2));
            s += &format!("| {kp} | {} | {paper} |", axis.to_uppercase());
            for m in methods {
                s += &cells(report.keypoints.get(m).and_then(|k| k.get(kp)), axis);
            }
            s += "\n";
        }
    }
    s += "\n## Table 4: object of interest\n\n| axis |";
    let omethods = ["lstm", "linear", "hold", "constant_velocity"];
    for m in omethods {
        s += &format!(" {m} MSE | {m} RMSE | {m} MAE | {m} R² |");
    }
    s += "\n|---|";
    s += &"---|---|---|---|".repeat(omethods.len());
    s += "\n";
    for axis in ["x", "y", "z"] {
        s += &format!("| {} |", axis.to_uppercase());
        for m in omethods {
            s += &cells(report.objects.get(m), axis);
        }
        s += "\n";
    }
    s
}
