//! The learning foundation and the in-fill networks: save and load, resume, seeds, and that the
//! LSTM learns what holding the last value cannot.

use std::path::Path;

use virl_agents::infill::run::{RunConfig, load_net, train_all};
use virl_agents::nn::train::{Checkpoint, TrainConfig, fit, load_weights, predict};
use virl_agents::nn::{Samples, SeqRegressorConfig, device};
use virl_env::fsio::Existing;

/// Smooth 1-D motions (sums of sines): predict the next value from the previous 8.
fn sines(n: usize, phase: f64) -> Samples {
    let mut s = Samples::new(8, 1, 1);
    for i in 0..n {
        let (a, w, p) = (0.5 + 0.1 * (i % 5) as f64, 0.3 + 0.05 * (i % 7) as f64, phase + i as f64 * 0.37);
        let v = |t: f64| a * (w * t + p).sin() + 0.2 * (2.3 * w * t + 2.0 * p).cos();
        let x: Vec<f32> = (0..8).map(|t| v(t as f64) as f32).collect();
        s.push(&x, &[v(8.0) as f32]);
    }
    s
}

fn small_net() -> SeqRegressorConfig {
    SeqRegressorConfig::new(1, 1).with_hidden1(16).with_hidden2(16).with_fc1(32).with_fc2(16)
}

fn quick(epochs: usize) -> TrainConfig {
    TrainConfig::new().with_max_epochs(epochs).with_patience(100).with_batch_size(64).with_learning_rate(3e-3)
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn the_lstm_beats_holding_the_last_value_on_held_out_motions() {
    let (train, val, test) = (sines(600, 0.0), sines(100, 11.0), sines(200, 23.0));
    let dev = device(1);
    let (model, report) = fit(&small_net(), &train, &val, &quick(25), 1, &dev, None, false, |_, _, _| {}).unwrap();
    assert!(report.best_validation_loss.is_finite());
    let pred = predict(&model, &test, 256, &dev).unwrap();
    let lstm: f64 =
        pred.iter().zip(&test.y).map(|(p, y)| (*p as f64 - *y as f64).powi(2)).sum::<f64>() / test.len() as f64;
    let hold: f64 =
        (0..test.len()).map(|i| (test.x[i * 8 + 7] as f64 - test.y[i] as f64).powi(2)).sum::<f64>() / test.len() as f64;
    assert!(lstm < 0.5 * hold, "LSTM MSE {lstm:.5} vs hold {hold:.5}");
}

#[test]
fn same_seed_same_weights_other_seed_other_weights() {
    let (train, val) = (sines(200, 0.0), sines(50, 5.0));
    let run = |seed: u64| {
        let dev = device(seed);
        let (m, _) = fit(&small_net(), &train, &val, &quick(2), seed, &dev, None, false, |_, _, _| {}).unwrap();
        bits(&predict(&m, &val, 64, &dev).unwrap())
    };
    assert_eq!(run(3), run(3));
    assert_ne!(run(3), run(4));
}

#[test]
fn resuming_from_a_checkpoint_gives_the_uninterrupted_weights() {
    let (train, val) = (sines(200, 0.0), sines(50, 5.0));
    let dir = tempfile::tempdir().unwrap();
    let full = {
        let dev = device(7);
        let (m, r) = fit(&small_net(), &train, &val, &quick(4), 7, &dev, None, false, |_, _, _| {}).unwrap();
        (bits(&predict(&m, &val, 64, &dev).unwrap()), r.validation_loss)
    };
    let ck = Checkpoint::new(&dir.path().join("ck"));
    let dev = device(7);
    fit(&small_net(), &train, &val, &quick(2), 7, &dev, Some(&ck), false, |_, _, _| {}).unwrap();
    // A new process would start here: a fresh device, the checkpoint on disk.
    let dev = device(99);
    let (m, r) = fit(&small_net(), &train, &val, &quick(4), 7, &dev, Some(&ck), true, |_, _, _| {}).unwrap();
    assert_eq!(r.epochs, 4);
    assert_eq!(r.validation_loss, full.1);
    assert_eq!(bits(&predict(&m, &val, 64, &dev).unwrap()), full.0);
}

#[test]
fn saved_networks_load_bit_identical_and_bad_files_are_named() {
    let (train, val) = (sines(100, 0.0), sines(30, 5.0));
    let dev = device(2);
    let (m, _) = fit(&small_net(), &train, &val, &quick(1), 2, &dev, None, false, |_, _, _| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("net.bpk");
    burn::module::Module::save_file(m.clone(), &path).unwrap();
    let back = load_weights(&small_net(), &dev, &path).unwrap();
    assert_eq!(bits(&predict(&back, &val, 64, &dev).unwrap()), bits(&predict(&m, &val, 64, &dev).unwrap()));
    // Truncated.
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let e = load_weights(&small_net(), &dev, &path).unwrap_err().to_string();
    assert!(e.contains("net.bpk"), "{e}");
    // Weights of another network.
    std::fs::write(&path, &bytes).unwrap();
    let e = load_weights(&small_net().with_hidden1(8), &dev, &path).unwrap_err().to_string();
    assert!(e.contains("net.bpk"), "{e}");
    // Missing.
    let e = load_weights(&small_net(), &dev, &dir.path().join("none.bpk")).unwrap_err().to_string();
    assert!(e.contains("none.bpk"), "{e}");
}

#[test]
fn the_infill_run_trains_scores_and_saves_the_three_networks() {
    let root = tempfile::tempdir().unwrap();
    let demos = root.path().join("demos");
    let mut spec = virl_scenes::SceneSpec::defaults(virl_scenes::SceneKind::Onion);
    spec.apply_override("objects.count=1").unwrap();
    virl_env::demos::write_demos(
        &spec,
        &virl_env::expert::subjects()[0],
        0,
        6,
        &demos,
        &virl_env::perception::NoiseModel::default(),
        Existing::Refuse,
        |_| {},
        |_, _| Ok(()),
    )
    .unwrap();
    let tracks = virl_agents::infill::data::load_tracks(&demos).unwrap();
    let cfg = RunConfig { max_epochs: 2, ..RunConfig::quick() };
    let split = virl_agents::infill::data::split(tracks, &cfg.split, 0).unwrap();
    let dev = device(0);
    let out = root.path().join("model");
    let report = train_all(&split, &cfg, 0, &out, Existing::Refuse, false, &dev, |_, _, _| {}).unwrap();
    for m in ["hold", "constant_velocity", "linear", "lstm", "lstm_offline"] {
        assert!(report.keypoints.contains_key(m), "{m} missing: {:?}", report.keypoints.keys());
    }
    let e = train_all(&split, &cfg, 0, &out, Existing::Refuse, false, &dev, |_, _, _| {}).unwrap_err().to_string();
    assert!(e.contains("--force"), "{e}");
    // The networks train side by side on the thread pool; on one thread, one after the other,
    // the same networks (every metric, and the offline network's predictions, to the bit).
    let alone = root.path().join("model_one_thread");
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let again =
        one.install(|| train_all(&split, &cfg, 0, &alone, Existing::Refuse, false, &dev, |_, _, _| {})).unwrap();
    assert_eq!(serde_json::to_value(&again.keypoints).unwrap(), serde_json::to_value(&report.keypoints).unwrap());
    assert_eq!(serde_json::to_value(&again.objects).unwrap(), serde_json::to_value(&report.objects).unwrap());
    let probe = split.test.iter().chain(&split.train).cloned().collect::<Vec<_>>();
    let samples = virl_agents::infill::offline_samples(&probe, &cfg.infill, 5);
    let predict = |dir: &Path| load_net(dir, "keypoints_offline", &dev).unwrap().predict(&samples, &dev).unwrap();
    assert!(!samples.x.is_empty());
    assert_eq!(predict(&alone), predict(&out));
    for name in ["keypoints", "keypoints_offline", "objects"] {
        load_net(&out, name, &dev).unwrap();
    }
    the_filled_folder_validates_keeps_detections_and_fills_every_gap(&out, &demos, root.path());
    the_sweep_scores_every_method_and_plots(&out, &split.test, &cfg, root.path());
    std::fs::write(out.join("objects.json"), b"{}").unwrap();
    let e = load_net(&out, "objects", &dev).err().unwrap().to_string();
    assert!(e.contains("objects.json"), "{e}");
}

fn the_filled_folder_validates_keeps_detections_and_fills_every_gap(model: &Path, demos: &Path, root: &Path) {
    use virl_agents::infill::apply::apply;
    use virl_env::demos::{FillMethod, read_demo, validate_dir};
    let dev = device(0);
    let filled = root.join("filled");
    let report = apply(model, demos, &filled, Existing::Refuse, &dev, |_, _| {}).unwrap();
    let summary = validate_dir(&filled).unwrap();
    let source = validate_dir(demos).unwrap();
    assert_eq!(summary.episodes, source.episodes);
    assert!(report.filled["wrist"]["lstm_offline"] > 0, "{:?}", report.filled);
    let mut gaps = 0;
    for (a, b) in source.files.iter().zip(&summary.files) {
        let (before, after) = (read_demo(a).unwrap(), read_demo(b).unwrap());
        assert_eq!(after.version, 3);
        assert_eq!(before.steps.len(), after.steps.len());
        for k in 0..6 {
            let detected_somewhere = before.steps.iter().any(|s| s.keypoints_3d[k].is_some());
            for (s0, s1) in before.steps.iter().zip(&after.steps) {
                let mark = s1.filled.as_ref().and_then(|f| f.keypoints[k]);
                match s0.keypoints_3d[k] {
                    // A detection is kept to the bit, and not marked.
                    Some(p) => {
                        assert_eq!(s1.keypoints_3d[k].map(|q| q.map(f64::to_bits)), Some(p.map(f64::to_bits)));
                        assert_eq!(mark, None);
                    }
                    // Every gap is filled, and marked with how.
                    None if detected_somewhere => {
                        gaps += 1;
                        assert!(s1.keypoints_3d[k].is_some() && mark.is_some(), "step {} keypoint {k}", s0.t);
                        if k < 4 {
                            assert!(matches!(mark, Some(FillMethod::LstmOffline | FillMethod::Hold)));
                        }
                    }
                    None => assert_eq!(s1.keypoints_3d[k], None),
                }
            }
        }
        // The end effector and the actions follow the filled keypoints.
        for f in 0..after.steps.len() {
            let s = &after.steps[f];
            if let (Some(i), Some(t)) = (s.keypoints_3d[4], s.keypoints_3d[5]) {
                assert_eq!(s.s.ee, Some([0, 1, 2].map(|j| (i[j] + t[j]) / 2.0)));
            }
            if let (Some(e0), Some(e1)) = (s.s.ee, after.steps.get(f + 1).and_then(|n| n.s.ee)) {
                assert_eq!(s.a, Some([0, 1, 2].map(|j| e1[j] - e0[j])));
            }
            let perceived = before.steps[f].s.object;
            if perceived.is_some() {
                assert_eq!(s.s.object, perceived);
            }
        }
    }
    assert!(gaps > 100, "{gaps} gaps: the data should have many");
    // The index names the model; a filled folder is not filled again; an existing folder is kept.
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(filled.join("index.json")).unwrap()).unwrap();
    assert_eq!(index["filled_by"]["model"], model.display().to_string());
    assert_eq!(index["filled_by"]["methods"]["wrist"], "lstm_offline");
    let again = root.join("again");
    let e = apply(model, &filled, &again, Existing::Refuse, &dev, |_, _| {}).unwrap_err().to_string();
    assert!(e.contains("already filled"), "{e}");
    let e = apply(model, demos, &filled, Existing::Refuse, &dev, |_, _| {}).unwrap_err().to_string();
    assert!(e.contains("--force"), "{e}");
    // A filled file whose marks disagree with its detections is rejected, naming the field.
    let file = &summary.files[0];
    let mut d = read_demo(file).unwrap();
    let f = d.steps.iter().position(|s| s.filled.is_some()).unwrap();
    d.steps[f].filled = None;
    let d = d.seal();
    std::fs::write(file, serde_json::to_vec(&d).unwrap()).unwrap();
    let e = read_demo(file).unwrap_err().to_string();
    assert!(e.contains(&format!("steps[{f}].keypoints_3d")) && e.contains("not marked as filled"), "{e}");
}

fn the_sweep_scores_every_method_and_plots(
    model: &Path,
    test: &[virl_agents::infill::data::Track],
    cfg: &RunConfig,
    root: &Path,
) {
    use virl_agents::infill::sweep::{SweepConfig, plot, sweep};
    let dev = device(0);
    let causal = load_net(model, "keypoints", &dev).unwrap();
    let offline = load_net(model, "keypoints_offline", &dev).unwrap();
    let grid = SweepConfig { rates: vec![0.0, 0.3], bursts: vec![1, 3], seed: 5 };
    let points = sweep(test, &cfg.infill, &causal, &offline, &grid, &dev, |_, _| {}).unwrap();
    assert_eq!(points.len(), 2 * 2 * 5);
    for p in &points {
        // Nothing is missed at 0 %, so nothing is scored; at 30 % every method is.
        assert_eq!(p.rmse.is_some(), p.rate > 0.0, "{p:?}");
    }
    // Every method is scored on the same frames at a grid point.
    for b in [1, 3] {
        let frames: Vec<usize> = points.iter().filter(|p| p.burst == b && p.rate > 0.0).map(|p| p.frames).collect();
        assert!(frames[0] > 0 && frames.iter().all(|n| *n == frames[0]), "{frames:?}");
    }
    let again = sweep(test, &cfg.infill, &causal, &offline, &grid, &dev, |_, _| {}).unwrap();
    assert_eq!(format!("{again:?}"), format!("{points:?}"), "same seed, same sweep");
    let png = root.join("sweep.png");
    plot(&points, &png).unwrap();
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let leftovers: Vec<_> = std::fs::read_dir(root)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn the_offline_window_defaults_to_20_and_older_settings_keep_their_window() {
    use virl_agents::infill::InfillConfig;
    assert_eq!(InfillConfig::default().offline_window(), 20);
    // A model folder's settings from before `offline_window` existed: the offline network was
    // trained on `window` frames a side and must be fed that many.
    let old: InfillConfig = serde_json::from_str(
        r#"{"window": 10, "synthetic_gap_rate": 0.05, "max_gap": 10, "mask_draws": 2, "feedback_rounds": 2}"#,
    )
    .unwrap();
    assert_eq!(old.offline_window(), 10);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cfg.json");
    std::fs::write(&path, r#"{"infill": {"offline_window": 1}}"#).unwrap();
    let e = RunConfig::from_file(&path).unwrap_err().to_string();
    assert!(e.contains("cfg.json") && e.contains("infill.offline_window") && e.contains("2..=200"), "{e}");
}
