//! The mapper's FK network and the IK through it: the plain-Rust network equals burn's and its
//! gradients equal finite differences; FK data are seeded and checked when read; a quick
//! network learns the Sawyer's restricted FK; both IKs reach every reachable target within 1 cm
//! of the true FK.

use burn::prelude::*;
use virl_agents::mapper::bench::{bench_ik, targets};
use virl_agents::mapper::dense::{DenseNet, Scratch};
use virl_agents::mapper::fk::{FkData, FkModel, FkTrainConfig, generate, read_data, train, true_fk, write_data};
use virl_agents::mapper::ik::{FastIkConfig, GradientIkConfig, Method, solve};
use virl_agents::nn::{MlpConfig, Normalizer, device};
use virl_env::fsio::Existing;

#[test]
fn dense_net_equals_burn_and_its_gradients_equal_finite_differences() {
    let dev = device(0).without_autodiff();
    let mlp = MlpConfig::new(4, vec![16, 8], 3).init_seeded(3, &dev);
    let input = Normalizer { mean: vec![0.1, -0.2, 0.3, 0.0], std: vec![1.5, 0.5, 2.0, 1.0] };
    let output = Normalizer { mean: vec![0.5, 0.0, 1.0], std: vec![0.2, 0.3, 0.1] };
    let net = DenseNet::from_linears(mlp.layers(), &input, &output).unwrap();
    let x = [0.4, -1.1, 0.7, 2.0];
    let xn: Vec<f32> = x.iter().enumerate().map(|(i, v)| ((v - input.mean[i]) / input.std[i]) as f32).collect();
    let y_burn = mlp.forward(Tensor::<2>::from_data(TensorData::new(xn, [1, 4]), &dev));
    let y_burn: Vec<f32> = y_burn.into_data().try_to_vec().unwrap();
    let mut s = Scratch::default();
    let y = net.forward(&x, &mut s);
    for k in 0..3 {
        let want = y_burn[k] as f64 * output.std[k] + output.mean[k];
        assert!((y[k] - want).abs() < 1e-5, "output {k}: {} vs {want}", y[k]);
    }
    let j = net.jacobian(&s);
    let v = [0.3, -0.7, 0.2];
    let g = net.backward(&v, &s);
    for i in 0..4 {
        let h = 1e-6;
        let (mut a, mut b) = (x, x);
        a[i] += h;
        b[i] -= h;
        let (ya, yb) = (net.forward(&a, &mut Scratch::default()), net.forward(&b, &mut Scratch::default()));
        let mut dot = 0.0;
        for k in 0..3 {
            let fd = (ya[k] - yb[k]) / (2.0 * h);
            assert!((j[k * 4 + i] - fd).abs() < 1e-6, "J[{k},{i}] {} vs {fd}", j[k * 4 + i]);
            dot += v[k] * fd;
        }
        assert!((g[i] - dot).abs() < 1e-6, "vᵀJ [{i}] {} vs {dot}", g[i]);
    }
}

#[test]
fn fk_data_are_seeded_and_checked_when_read() {
    let a = generate("sawyer", 500, 7, |_| {}).unwrap();
    let b = generate("sawyer", 500, 7, |_| {}).unwrap();
    let c = generate("sawyer", 500, 8, |_| {}).unwrap();
    assert_eq!(a, b);
    assert_ne!(a.samples, c.samples);
    assert_eq!(a.joints, ["right_j0", "right_j1", "right_j3", "right_j5"]);
    assert_eq!(a.link, "right_tcp");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fk.json");
    write_data(&path, &a, Existing::Refuse).unwrap();
    assert_eq!(read_data(&path).unwrap(), a);
    assert!(write_data(&path, &a, Existing::Refuse).is_err(), "an existing file is not overwritten");
    let bad = |edit: &dyn Fn(&mut FkData), want: &str| {
        let mut d = a.clone();
        edit(&mut d);
        let p = dir.path().join("bad.json");
        write_data(&p, &d, Existing::Replace).unwrap();
        let e = read_data(&p).unwrap_err().to_string();
        assert!(e.contains("bad.json") && e.contains(want), "expected '{want}' in: {e}");
    };
    bad(&|d| d.samples[3][5] += 0.01, "sample 3: the position is 10.0 mm from");
    bad(&|d| d.samples[9][1] = 7.0, "sample 9: joint 'right_j1' = 7 is outside");
    bad(&|d| d.robot = "lbr_iisy".into(), "joints");
    bad(&|d| d.format = "csv".into(), "format 'csv'");
    bad(&|d| d.samples.clear(), "0 samples");
    std::fs::write(dir.path().join("cut.json"), &std::fs::read(&path).unwrap()[..200]).unwrap();
    let e = read_data(&dir.path().join("cut.json")).unwrap_err().to_string();
    assert!(e.contains("cut.json") && e.contains("not an FK data file"), "{e}");
    assert!(generate("human_arm", 10, 0, |_| {}).is_err());
    assert!(generate("sawyer", 0, 0, |_| {}).is_err());
}

fn quick_model(dir: &std::path::Path, seed: u64) -> FkModel {
    let data = generate("sawyer", 30_000, 1, |_| {}).unwrap();
    let path = dir.join("data.json");
    write_data(&path, &data, Existing::Replace).unwrap();
    let cfg = FkTrainConfig { max_epochs: 25, patience: 25, ..FkTrainConfig::default() };
    train(&data, &path, &cfg, seed, &dir.join("model"), &device(seed), |_, _, _| {}).unwrap().model
}

#[test]
fn a_quick_fk_network_learns_the_sawyer_and_the_ik_reaches_every_target() {
    let dir = tempfile::tempdir().unwrap();
    let model = quick_model(dir.path(), 0);
    let test = &model.file.test;
    // 30k samples, 25 epochs over the four joints' whole ranges: a few centimetres (the
    // default 200k samples and 300 epochs do much better; see docs/mapper.md).
    assert!(test.mean_mm < 60.0 && test.samples == 3000, "{test:?}");
    let report = &model.file.report;
    assert!(report.validation_loss.last() < report.validation_loss.first(), "{report:?}");
    // Reloading gives the same network.
    let again = FkModel::load(&dir.path().join("model"), &device(0)).unwrap();
    let probe = [0.3, -0.5, 1.0, 0.2];
    let (mut s1, mut s2) = (Scratch::default(), Scratch::default());
    assert_eq!(model.predict(&probe, &mut s1), again.predict(&probe, &mut s2));
    // IK: every reachable target within 1 cm of the true FK, both ways.
    let t = targets(&model, 100, 10, 5).unwrap();
    let r = bench_ik(&model, &t, &GradientIkConfig::default(), &FastIkConfig::default(), |_| {}).unwrap();
    for (name, m) in [("gradient", &r.gradient_ik), ("fast", &r.fast_ik)] {
        assert_eq!(m.targets, 100);
        assert_eq!(m.converged_fraction, 1.0, "{name}: {m:?}");
        assert!(m.true_error_mm_max < 10.0, "{name}: {m:?}");
    }
    assert!(r.fast_ik.iterations_median < r.gradient_ik.iterations_median, "{r:?}");
    // One solve, checked independently with the true FK.
    let mut s = Scratch::default();
    let target = true_fk(&model.robot, &model.map, &[0.2, -0.6, 1.2, 0.4]).unwrap();
    let out =
        solve(&model, &Method::Gradient(GradientIkConfig::default()), &target, &[0.0, -0.4, 1.0, 0.0], None, &mut s)
            .unwrap();
    let p = true_fk(&model.robot, &model.map, &out.theta).unwrap();
    let e = ((p[0] - target[0]).powi(2) + (p[1] - target[1]).powi(2) + (p[2] - target[2]).powi(2)).sqrt();
    assert!(out.converged && e < 0.01 && (e - out.true_error_m).abs() < 1e-12, "{out:?}, {e}");
    assert!(
        solve(&model, &Method::Fast(FastIkConfig::default()), &[f64::NAN, 0.0, 0.0], &[0.0; 4], None, &mut s).is_err()
    );
    // The wrist holding the tool pointing down (pitch −π/2): the position within 1 cm of the
    // true FK, and the pitch the map's relation gives equals the true tool axis's.
    use virl_agents::mapper::ik::{PitchLock, pitch_locked_ik};
    let tool = model.map.tool_pitch.clone().expect("the Sawyer's map states its tool pitch");
    let lock = PitchLock::new(&tool, -std::f64::consts::FRAC_PI_2);
    let truth = [0.3, -0.6, 1.4, 0.0];
    let mut posed = truth;
    lock.apply(&mut posed);
    let target = true_fk(&model.robot, &model.map, &posed).unwrap();
    let start = [0.0, -0.4, 1.0, 0.0];
    let (theta, _, err) = pitch_locked_ik(&model, &target, &lock, &start, &FastIkConfig::default(), &mut s).unwrap();
    let p = true_fk(&model.robot, &model.map, &theta).unwrap();
    let e = ((p[0] - target[0]).powi(2) + (p[1] - target[1]).powi(2) + (p[2] - target[2]).powi(2)).sqrt();
    assert!(e < 0.01 && (e - err).abs() < 1e-12, "{theta:?}: {e}");
    assert!((tool.pitch(&theta) + std::f64::consts::FRAC_PI_2).abs() < 1e-9, "{theta:?}");
    let q = model.map.with_mapped(&theta);
    let poses = model.robot.link_poses(&q).unwrap();
    let z = (poses[model.robot.base_link()].inverse() * poses[model.robot.ee_link()]).rotation * nalgebra::Vector3::z();
    assert!(z.z < -0.999, "the tool points down: {z:?}");
}

#[test]
fn fk_training_is_the_same_for_a_seed_and_a_bad_model_folder_is_named() {
    let (d1, d2) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let data = generate("lbr_iisy", 4000, 2, |_| {}).unwrap();
    let cfg = FkTrainConfig { max_epochs: 3, patience: 3, ..FkTrainConfig::default() };
    let run = |dir: &std::path::Path| {
        let path = dir.join("data.json");
        write_data(&path, &data, Existing::Replace).unwrap();
        let m = train(&data, &path, &cfg, 4, &dir.join("m"), &device(4), |_, _, _| {}).unwrap().model;
        let mut s = Scratch::default();
        let probes: Vec<[f64; 3]> =
            (0..20).map(|k| m.predict(&[0.1 * k as f64, -0.5, 0.3, -0.02 * k as f64], &mut s)).collect();
        (probes, m.file.report.train_loss)
    };
    let (a, b) = (run(d1.path()), run(d2.path()));
    assert!(a == b, "same seed, same weights and losses");
    let m = d1.path().join("m");
    std::fs::write(m.join("fk.bpk"), b"not weights").unwrap();
    let e = FkModel::load(&m, &device(0)).unwrap_err().to_string();
    assert!(e.contains("fk.bpk"), "{e}");
    std::fs::write(m.join("fk.json"), b"{}").unwrap();
    let e = FkModel::load(&m, &device(0)).unwrap_err().to_string();
    assert!(e.contains("fk.json") && e.contains("not an FK model"), "{e}");
}

#[test]
fn human_angles_read_a_posture() {
    use std::f64::consts::FRAC_PI_2;
    use virl_agents::mapper::human::human_angles;
    let s = [0.0, -0.2, 1.4];
    let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
    // Arm hanging straight down: every angle 0.
    let a = human_angles(&s, &[0.0, -0.2, 1.1], &[0.0, -0.2, 0.85], &[0.0, -0.2, 0.77]);
    assert!(a.iter().all(|v| close(*v, 0.0)), "{a:?}");
    // Upper arm down, forearm straight ahead (90° flexion), hand drooping 45°.
    let a = human_angles(&s, &[0.0, -0.2, 1.1], &[0.25, -0.2, 1.1], &[0.3, -0.2, 1.05]);
    assert!(close(a[0], 0.0) && close(a[1], 0.0) && close(a[2], FRAC_PI_2) && close(a[3], FRAC_PI_2 / 2.0), "{a:?}");
    // The same arm raised straight forward and turned 30° to the left.
    let (c, sn) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    let at = |r: f64, z: f64| [s[0] + r * c, s[1] + r * sn, z];
    let a = human_angles(&s, &at(0.3, 1.4), &at(0.55, 1.4), &at(0.63, 1.4));
    assert!(close(a[0], 30f64.to_radians()) && close(a[1], FRAC_PI_2) && close(a[2], 0.0) && close(a[3], 0.0), "{a:?}");
    // A hand behind the shoulder is the arm extended backwards, not a half turn.
    let a = human_angles(&s, &[-0.1, -0.2, 1.12], &[-0.15, -0.2, 0.88], &[-0.16, -0.2, 0.8]);
    assert!(close(a[0], 0.0) && a[1] < 0.0, "{a:?}");
}

#[test]
fn arm_rollouts_through_the_mapper_and_the_dls_ik_are_measured_and_reproducible() {
    use virl_agents::mapper::controller::MapperController;
    use virl_agents::mapper::rollout::rollout;
    use virl_scenes::{SceneKind, SceneSpec};
    let spec = SceneSpec::defaults(SceneKind::Onion);
    let dls = || Box::new(virl_env::DlsIkController::default());
    let a = rollout(&spec, dls(), 1, 1000, |_| {}).unwrap();
    let b = rollout(&spec, dls(), 1, 1000, |_| {}).unwrap();
    assert_eq!(format!("{a:?}"), format!("{b:?}"), "same seed, same rollout");
    assert!(a.objects >= 1 && a.objects_total == 4 && a.episodes == 1, "{a:?}");
    assert!(a.time_s.mean > 0.0 && a.jerkiness_deg.mean > 0.0 && a.displacement_m.mean > 0.0, "{a:?}");
    let dir = tempfile::tempdir().unwrap();
    let model = quick_model(dir.path(), 0);
    let m = rollout(&spec, Box::new(MapperController::new(model.clone(), None)), 1, 1000, |_| {}).unwrap();
    let again = rollout(&spec, Box::new(MapperController::new(model, None)), 1, 1000, |_| {}).unwrap();
    assert_eq!(format!("{m:?}"), format!("{again:?}"));
    assert!(m.objects >= 1 && m.jerkiness_deg.mean > 0.0, "{m:?}");
    assert!(rollout(&spec, dls(), 0, 0, |_| {}).is_err());
    // The first episode as a Rerun recording: the arm's joints and the task's events in it.
    let rrd = dir.path().join("rollout.rrd");
    let r = virl_agents::mapper::rollout::rollout_recorded(&spec, dls(), 1, 1000, Some(&rrd), |_| {}).unwrap();
    assert_eq!(format!("{r:?}"), format!("{a:?}"), "recording does not change the rollout");
    let summary = virl_agents::inspect::inspect_rrd(&rrd).unwrap();
    let rows = |e: &str| summary.entities.get(e).copied().unwrap_or(0);
    assert!(rows("/plots/joints/right_j0") > 50 && rows("/events") >= 4, "{summary:?}");
}
