//! The generators: PPO learns Pendulum-v1 on a quick budget, reproducibly.

use virl_agents::nn::device;
use virl_agents::rl::policy::ActorCriticConfig;
use virl_agents::rl::ppo::{PpoConfig, evaluate, train_ppo};
use virl_env::pendulum::Pendulum;

/// RL-Zoo-like settings for Pendulum (γ 0.9, Adam 1e-3, rollouts of 1024).
fn pendulum_config() -> PpoConfig {
    PpoConfig { gamma: 0.9, learning_rate: 1e-3, n_steps: 1024, ..PpoConfig::default() }
}

#[test]
fn ppo_learns_pendulum_on_a_quick_budget() {
    let dev = device(0);
    let untrained = ActorCriticConfig::new(3, 1).init_seeded(0, &dev).snapshot().unwrap();
    let before = evaluate(&mut Pendulum::new(), &untrained, 10, 1000).unwrap();
    let (model, report) = train_ppo(&mut Pendulum::new(), &pendulum_config(), 20_480, 0, &dev, |_| {}).unwrap();
    let after = evaluate(&mut Pendulum::new(), &model.snapshot().unwrap(), 10, 1000).unwrap();
    // Untrained ≈ −1260; 20k steps reach about −290 (200k: about −165, swung up and balanced).
    assert!(after > -700.0 && after > before + 400.0, "return {before:.1} → {after:.1}");
    assert_eq!(report.timesteps, 20_480);
    // Same seed, same policy.
    let (again, _) = train_ppo(&mut Pendulum::new(), &pendulum_config(), 2048, 0, &dev, |_| {}).unwrap();
    let (twice, _) = train_ppo(&mut Pendulum::new(), &pendulum_config(), 2048, 0, &device(9), |_| {}).unwrap();
    let probe = [0.6, 0.8, -1.0];
    assert_eq!(again.snapshot().unwrap().mean(&probe), twice.snapshot().unwrap().mean(&probe));
}

#[test]
fn trpo_improves_pendulum_at_sb3s_default_budget() {
    use virl_agents::rl::trpo::{TrpoConfig, evaluate, initial_actor, train_trpo};
    let dev = device(0);
    let before = evaluate(&mut Pendulum::new(), &initial_actor(3, &[64, 64], 1, 0), 10, 1000).unwrap();
    let (actor, _, report) = train_trpo(&mut Pendulum::new(), &TrpoConfig::default(), 49_152, 0, &dev, |_| {}).unwrap();
    let after = evaluate(&mut Pendulum::new(), &actor, 10, 1000).unwrap();
    // sb3-contrib's TRPO at this budget: −1092 (seed 0); ours: about −725.
    assert!(after > before + 300.0 && after > -1000.0, "return {before:.1} → {after:.1}");
    assert!(report.step_kl.iter().all(|k| *k < 0.01));
}

#[test]
fn airl_learns_from_the_swing_up_expert_without_the_reward() {
    use virl_agents::rl::airl::{AirlConfig, expert_demos, train_airl};
    use virl_env::pendulum::swing_up_expert;
    let dev = device(0);
    let demos = expert_demos(&mut Pendulum::new(), |o| vec![swing_up_expert(o)], 60, 50_000).unwrap();
    assert_eq!(demos.states.len(), 60 * 200);
    let untrained = ActorCriticConfig::new(3, 1).init_seeded(0, &dev).snapshot().unwrap();
    let before = evaluate(&mut Pendulum::new(), &untrained, 10, 1000).unwrap();
    let (model, _, report) =
        train_airl(&mut Pendulum::new(), &demos, &AirlConfig::default(), 49_152, 0, &dev, |_| {}).unwrap();
    let after = evaluate(&mut Pendulum::new(), &model.snapshot().unwrap(), 10, 1000).unwrap();
    // imitation's AIRL at this budget: −1262 (no progress); ours about −944; 200k steps: −155.
    assert!(after > before + 200.0, "true return {before:.1} → {after:.1}");
    // The discriminator tells expert from generator.
    assert!(*report.disc_accuracy.last().unwrap() > 0.7, "{:?}", report.disc_accuracy);
    assert!(report.disc_loss.iter().all(|l| l.is_finite()));
}

/// Onion demonstrations of subject 1 under `dir`: 8 training episodes (seeds from 0) and 3
/// held-out ones on new seeds (from 900); returns the scene and the two folders.
fn onion_folders(dir: &std::path::Path) -> (virl_scenes::SceneSpec, std::path::PathBuf, std::path::PathBuf) {
    use virl_env::demos::write_demos;
    use virl_env::fsio::Existing;
    let spec = virl_scenes::SceneSpec::defaults(virl_scenes::SceneKind::Onion);
    let subject = &virl_env::expert::subjects()[0];
    let noise = virl_env::perception::NoiseModel::default();
    let (train, test) = (dir.join("train"), dir.join("test"));
    write_demos(&spec, subject, 0, 8, &train, &noise, Existing::Refuse, |_| {}, |_, _| Ok(())).unwrap();
    write_demos(&spec, subject, 900, 3, &test, &noise, Existing::Refuse, |_| {}, |_, _| Ok(())).unwrap();
    (spec, train, test)
}

/// `episodes` recorded episodes of `kind` by subject `subject` (0-based), seeds from `seed`, in
/// a temporary folder (kept alive by the returned guard).
fn recorded(
    kind: virl_scenes::SceneKind,
    subject: usize,
    seed: u64,
    episodes: usize,
) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d");
    let spec = virl_scenes::SceneSpec::defaults(kind);
    let noise = virl_env::perception::NoiseModel::default();
    let subject = &virl_env::expert::subjects()[subject];
    virl_env::demos::write_demos(
        &spec,
        subject,
        seed,
        episodes,
        &out,
        &noise,
        virl_env::fsio::Existing::Refuse,
        |_| {},
        |_, _| Ok(()),
    )
    .unwrap();
    (dir, out)
}

#[test]
fn airl_on_onion_demonstrations_learns_the_humans_actions() {
    use virl_agents::rl::bc::{Baselines, Extras, Smoothing, evaluate as lba, grasp_offset, load_pairs};
    use virl_agents::rl::task_airl::{TaskAirlConfig, train_task_airl};
    let dir = tempfile::tempdir().unwrap();
    let (spec, train, test) = onion_folders(dir.path());
    let offset = grasp_offset(&train).unwrap().expect("closed grips in view");
    let episodes = load_pairs(&train, offset, Smoothing::NONE).unwrap();
    let mut cfg = TaskAirlConfig::default();
    cfg.airl.ppo.n_steps = 512;
    cfg.airl.ppo.batch_size = 128;
    cfg.bc.previous_action = true;
    cfg.bc.held = true;
    cfg.validate_every = 1;
    let dev = device(0);
    let (policy, report, reward) =
        train_task_airl(&episodes, spec.clone(), &cfg, 4096, 0, &dev, None, None, |_| {}).unwrap();
    assert_eq!(report.airl.timesteps, 4096);
    assert_eq!(report.validation_agreement.len(), 1 + 8);
    assert!(report.airl.disc_loss.iter().all(|l| l.is_finite()), "{:?}", report.airl.disc_loss);
    let e = lba(&policy, &load_pairs(&test, offset, Smoothing::NONE).unwrap(), &Baselines::of(&episodes), 0).unwrap();
    // The floor: well above the majority class on new seeds (measured: about 50 % against 28.5 %).
    assert!(e.lba > e.majority_lba + 0.15, "{e:?}");
    // Same seed, same policy (a device seeded otherwise changes nothing).
    let (again, _, reward_again) =
        train_task_airl(&episodes, spec, &cfg, 4096, 0, &device(5), None, None, |_| {}).unwrap();
    let probe = policy.snapshot.mean(&[0.1; 14]);
    assert_eq!(probe, again.snapshot.mean(&[0.1; 14]));
    // The learned reward is finite, varies with the state, and is the same again.
    let (r0, r1) = (reward.at(&[0.1; 14]), reward.at(&[0.5; 14]));
    assert!(r0.is_finite() && r1.is_finite() && r0 != r1, "{r0} {r1}");
    assert_eq!(r0, reward_again.at(&[0.1; 14]));
    assert_eq!(policy.extras, Extras { previous_action: true, held: true, ..Extras::default() });
}

#[test]
fn a_generator_doing_what_the_demonstrator_did_is_seen_as_the_demonstrator_was() {
    use virl_agents::nn::Normalizer;
    use virl_agents::rl::airl::Observed;
    use virl_agents::rl::bc::{Extras, Smoothing, frame_inputs, grasp_offset, read_folder};
    use virl_agents::rl::task_airl::{GeneratorCamera, PolicyEnv};
    use virl_env::Env;
    let dir = tempfile::tempdir().unwrap();
    let (spec, train, _) = onion_folders(dir.path());
    let (_, demos) = read_folder(&train).unwrap();
    let offset = grasp_offset(&train).unwrap().expect("closed grips in view");
    let extras = Extras { previous_action: true, held: true, ..Extras::default() };
    let camera = GeneratorCamera::of_folder(&train, &demos, offset, Smoothing::NONE, &device(0)).unwrap();
    assert!(camera.infill.is_none(), "a recording: nothing to fill");
    // Standardisation that changes nothing, so the observed inputs are the perceived ones.
    let unit = |d: usize| Normalizer { mean: vec![0.0; d], std: vec![1.0; d] };
    let mut env = PolicyEnv::new(spec, unit(extras.dim()), unit(3), extras, 400).unwrap().watched_by(camera);
    let demo = &demos[1];
    env.reset(Some(demo.seed)).unwrap();
    let actions: Vec<[f64; 3]> = demo.steps.iter().filter_map(|s| s.a_star).collect();
    let n = actions.len() - 1;
    for a in &actions[..n] {
        env.step(a).unwrap();
    }
    let (states, next) = env.observed(n).unwrap().expect("watched");
    let want = frame_inputs(demo, offset, Smoothing::NONE, extras);
    // The actions pass through f32 on the way in, so the two runs agree to rounding until the
    // rounding changes a contact or an occlusion; from there on the detector's noise is drawn
    // for other detections and the two differ by that noise.
    let (mut close, mut compared) = (0, 0);
    let mut first_apart = None;
    for f in 0..n {
        let (Some(a), Some(b)) = (&want[f], &want[f + 1]) else { continue };
        let diff = states[f].iter().zip(a).chain(next[f].iter().zip(b)).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        compared += 1;
        let positions = states[f][..6].iter().zip(&a[..6]).all(|(x, y)| (x - y).abs() < 0.03);
        close += usize::from(positions && states[f][6..11] == a[6..11]);
        if diff >= 1e-4 && first_apart.is_none() {
            first_apart = Some(f);
        }
    }
    assert!(compared > n / 2, "{compared} of {n} transitions perceived");
    assert!(first_apart.is_none_or(|f| f >= 50), "apart from transition {first_apart:?}");
    assert!(close as f64 >= 0.8 * compared as f64, "{close} of {compared} transitions close");
    // Asking for more transitions than were stepped is an error, not a guess.
    assert!(env.observed(n + 1).is_err());
}

#[test]
fn the_tray_extra_counts_the_onions_lying_in_each_quadrant_as_perceived() {
    use virl_agents::rl::bc::{Smoothing, load_pairs, tray_quadrants};
    let tray = virl_scenes::RegionBox {
        region: virl_scenes::Region::GoodZone,
        min: nalgebra::Vector3::new(0.0, 0.0, 1.0),
        max: nalgebra::Vector3::new(0.2, 0.2, 1.1),
    };
    // −x −y, +x −y, −x +y, +x +y about the centre; outside the box (beside it, above it) not counted.
    let q = tray_quadrants(
        &tray,
        [
            [0.05, 0.05, 1.02],
            [0.15, 0.05, 1.02],
            [0.15, 0.15, 1.02],
            [0.16, 0.18, 1.03],
            [0.3, 0.1, 1.02],
            [0.05, 0.05, 1.2],
        ],
    );
    assert_eq!(q, [1.0, 1.0, 0.0, 2.0]);
    // On recorded onion episodes the perceived tray (last detections, the held onion left out)
    // agrees with the true one on most steps (measured: 95 % on 30 episodes; it lags the truth
    // for the few steps after a release, while the hand hides the onion), and onions do land.
    let (_dir, out) = recorded(virl_scenes::SceneKind::Onion, 0, 40, 3);
    let episodes = load_pairs(&out, [0.0; 3], Smoothing::NONE).unwrap();
    let (mut same, mut n, mut landed) = (0usize, 0usize, 0.0f64);
    for p in &episodes {
        assert_eq!(p.tray.len(), p.len());
        for (a, b) in p.tray.iter().zip(&p.true_tray) {
            (same, n) = (same + usize::from(a == b), n + 1);
            assert!(b.iter().sum::<f64>() <= 4.0, "{b:?}");
        }
        landed += p.true_tray.last().unwrap().iter().sum::<f64>();
    }
    assert!(same as f64 >= 0.85 * n as f64, "{same} of {n}");
    assert!(landed >= 1.0, "no onion in the tray at any episode's end");
}

#[test]
fn the_tray_extra_is_given_only_while_an_onion_seen_unblemished_is_held_when_asked() {
    use virl_agents::rl::bc::{Extras, STATE_DIM, perceived_features};
    let tray = [1.0, 0.0, 2.0, 1.0];
    let input = |extras: Extras, label: u8, held: f64| {
        let state: [f64; STATE_DIM] = perceived_features([0.3, -0.4, 1.1], Some([0.3, -0.4, 1.08]), label);
        let x = extras.input(&state, held, 0.0, &tray, &[0.01, 0.0, -0.02]);
        assert_eq!(x.len(), extras.dim());
        // The state, `held`, the four quadrants, then the previous action.
        x[STATE_DIM + 1..STATE_DIM + 5].to_vec()
    };
    let all = Extras { previous_action: true, held: true, tray: true, ..Extras::default() };
    let good_only = Extras { tray_unblemished: true, ..all };
    // Onion labels: 0 unknown, 1 blemished, 2 unblemished.
    assert_eq!(input(all, 1, 1.0), tray.to_vec());
    assert_eq!(input(all, 2, 0.0), vec![0.0; 4]);
    assert_eq!(input(good_only, 2, 1.0), tray.to_vec());
    for label in [0, 1] {
        assert_eq!(input(good_only, label, 1.0), vec![0.0; 4], "label {label}");
    }
    assert_eq!(input(good_only, 2, 0.0), vec![0.0; 4]);
    // The setting needs the tray extra.
    let cfg = virl_agents::rl::bc::BcConfig { tray_unblemished: true, ..Default::default() };
    assert!(cfg.validate().unwrap_err().to_string().contains("tray_unblemished"));
}

#[test]
fn the_hand_is_calibrated_to_the_grasp_point_from_perception_alone() {
    use virl_agents::rl::bc::{grasp_offset, savitzky_golay};
    use virl_env::demos::{read_demo, validate_dir};
    let (_dir, out) = recorded(virl_scenes::SceneKind::Onion, 0, 3, 4);
    let offset = grasp_offset(&out).unwrap().expect("closed grips in view");
    // The truth: where the TCP is relative to the perceived hand, on average.
    let (mut sum, mut n) = ([0.0; 3], 0.0);
    for f in &validate_dir(&out).unwrap().files {
        for s in &read_demo(f).unwrap().steps {
            if let (Some(e), Some(t)) = (s.s.ee, &s.s_star) {
                (0..3).for_each(|j| sum[j] += t[j] - e[j]);
                n += 1.0;
            }
        }
    }
    let truth = sum.map(|v| v / n);
    // 4–5 cm off, found within 2 cm per axis (a held onion's centre sits 1 cm below the TCP).
    assert!(truth.iter().map(|v| v * v).sum::<f64>().sqrt() > 0.03, "{truth:?}");
    for j in 0..3 {
        assert!((offset[j] - truth[j]).abs() < 0.02, "axis {j}: {offset:?} against {truth:?}");
    }
    // The smoothing keeps a quadratic path, and a point too far from its neighbours is left alone.
    let path: Vec<Option<[f64; 3]>> = (0..9).map(|t| Some([t as f64 * 0.01, (t * t) as f64 * 1e-3, 1.0])).collect();
    let s = savitzky_golay(&path, f64::INFINITY);
    for (a, b) in s.iter().zip(&path) {
        for j in 0..3 {
            assert!((a.unwrap()[j] - b.unwrap()[j]).abs() < 1e-12);
        }
    }
    let mut jump = path.clone();
    jump[4] = Some([1.0, 1.0, 1.0]);
    assert_eq!(savitzky_golay(&jump, 0.05)[4], jump[4]);
    assert_ne!(savitzky_golay(&jump, f64::INFINITY)[4], jump[4]);
}

#[test]
fn the_fill_extra_sees_each_pour_once_and_the_held_bottle_places_the_hand() {
    use virl_agents::rl::bc::{Extras, Smoothing, held_object_ee, pairs_of, perceived_fill, read_folder};
    use virl_env::expert::ExpertPhase;
    use virl_scenes::SceneKind;
    let (_dir, out) = recorded(SceneKind::Pour, 0, 70, 3);
    let (_, demos) = read_folder(&out).unwrap();
    for d in &demos {
        let fill = perceived_fill(d);
        assert_eq!(fill.len(), d.steps.len());
        // Each bottle is marked poured once, from shortly after its pour's end (the hand is
        // often missed as it leaves; 0–3 steps before the end in filled folders) until the grip
        // is seen open, and never while the grip is seen open.
        let pours: Vec<usize> = (1..d.steps.len())
            .filter(|&f| d.steps[f - 1].phase == Some(ExpertPhase::Pour) && d.steps[f].phase != Some(ExpertPhase::Pour))
            .collect();
        let marks: Vec<usize> = (1..fill.len()).filter(|&f| fill[f - 1] == 1.0 && fill[f] == 0.0).collect();
        assert_eq!(pours.len(), 2, "two bottles poured");
        assert_eq!(marks.len(), pours.len(), "marks {marks:?}, pours end at {pours:?}");
        for (m, p) in marks.iter().zip(&pours) {
            assert!(*m + 3 >= *p && *m <= *p + 20, "marked at {m}, the pour ends at {p}");
        }
        for (s, v) in d.steps.iter().zip(&fill) {
            assert!(s.s.held == Some(true) || *v == 1.0);
        }
    }
    // Onion episodes have no fill to see.
    let (_onion_dir, o) = recorded(SceneKind::Onion, 0, 0, 1);
    let (_, onions) = read_folder(&o).unwrap();
    assert!(perceived_fill(&onions[0]).iter().all(|v| *v == 1.0));
    // While the bottle is held, it places the end effector closer to the truth than the
    // calibrated hand (the hand turns about what it holds: measured 13 against 27 mm median).
    let offset = virl_agents::rl::bc::grasp_offset_of(&demos).unwrap();
    let error = |smoothing: Smoothing| {
        let mut e: Vec<f64> = Vec::new();
        for p in pairs_of(&demos, offset, smoothing) {
            for i in 0..p.len() {
                if let (true, Some(t)) = (p.held[i] > 0.5 && p.true_held[i] > 0.5, p.true_states[i]) {
                    e.push((0..3).map(|j| (p.states[i][j] - t[j]).powi(2)).sum::<f64>().sqrt());
                }
            }
        }
        e.sort_by(f64::total_cmp);
        e[e.len() / 2]
    };
    let (hand, held) = (error(Smoothing::NONE), error(Smoothing { held_object: true, ..Smoothing::NONE }));
    assert!(held < 0.8 * hand, "median error held object {held:.4} m, calibrated hand {hand:.4} m");
    let mut x = [0.0; 10];
    x[3..7].copy_from_slice(&[0.4, 0.3, 1.1, 1.0]);
    held_object_ee(&mut x, true);
    assert_eq!(&x[..3], &[0.4, 0.3, 1.1]);
    let extras = Extras { fill: true, held: true, ..Extras::default() };
    assert_eq!(extras.dim(), 12);
    assert_eq!(extras.input(&x, 1.0, 0.0, &[0.0; 4], &[0.0; 3])[10..], [1.0, 0.0]);
}

#[test]
fn with_the_held_bottle_for_the_end_effector_the_hand_is_calibrated_where_the_grip_closes() {
    use virl_agents::rl::bc::{Smoothing, calibration_of, grasp_offset_at_grasp_of, grasp_offset_of};
    use virl_scenes::SceneKind;
    let (_dir, out) = recorded(SceneKind::Pour, 0, 80, 10);
    let (_, demos) = virl_agents::rl::bc::read_folder(&out).unwrap();
    let smoothing = Smoothing { held_object: true, ..Smoothing::NONE };
    let (every, at_grasp) = (grasp_offset_of(&demos).unwrap(), grasp_offset_at_grasp_of(&demos).unwrap());
    assert_eq!(calibration_of(&demos, smoothing), Some(at_grasp));
    assert_eq!(calibration_of(&demos, Smoothing::NONE), Some(every));
    // At the grasp: the per-axis median of object − hand over the first two steps of each run
    // of steps seen closed (with both in view), computed here on its own.
    let mut d: [Vec<f64>; 3] = Default::default();
    for demo in &demos {
        let mut run = 0;
        for s in &demo.steps {
            run = if s.s.held == Some(true) { run + 1 } else { 0 };
            if let (1..=2, Some(e), Some(o)) = (run, s.s.ee, s.s.object) {
                for j in 0..3 {
                    d[j].push(o[j] - e[j]);
                }
            }
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    assert!(d[0].len() >= 20, "{} steps", d[0].len());
    assert_eq!(at_grasp, [median(&mut d[0]), median(&mut d[1]), median(&mut d[2])]);
    assert_ne!(at_grasp, every);
    // Too few grasps to calibrate on is no calibration, not a guess.
    assert_eq!(grasp_offset_at_grasp_of(&demos[..1]), None);
}

#[test]
fn map_birl_on_onion_demonstrations_learns_the_humans_actions() {
    use virl_agents::rl::bc::{Smoothing, evaluate as lba, grasp_offset, pairs_of, read_folder};
    use virl_agents::rl::birl::{BirlConfig, load, save, train_birl};
    let dir = tempfile::tempdir().unwrap();
    let (_, train, test) = onion_folders(dir.path());
    let offset = grasp_offset(&train).unwrap().expect("closed grips in view");
    let demos = read_folder(&train).unwrap().1;
    let episodes = pairs_of(&demos, offset, Smoothing::NONE);
    // Denoising the perceived hand: more actions in the dead band's still class; with
    // `targets_only` the inputs stay as perceived and only the actions change.
    let tv = Smoothing { total_variation: Some(0.003), ..Smoothing::NONE };
    let (all, targets) =
        (pairs_of(&demos, offset, tv), pairs_of(&demos, offset, Smoothing { targets_only: true, ..tv }));
    let still = |p: &[virl_agents::rl::bc::Pairs]| -> usize {
        p.iter().flat_map(|e| &e.actions).flat_map(|a| a.iter()).filter(|v| v.abs() <= 0.005).count()
    };
    assert!(still(&all) > still(&episodes) + still(&episodes) / 10, "{} against {}", still(&all), still(&episodes));
    for ((t, a), raw) in targets.iter().zip(&all).zip(&episodes) {
        assert_eq!((&t.states, &t.prev_actions), (&raw.states, &raw.prev_actions));
        assert_eq!(t.actions, a.actions);
    }
    let cfg = BirlConfig { passes: 2, iterations: 30, ..BirlConfig::default() };
    let mut stages = Vec::new();
    let (policy, file) = train_birl(&demos, &episodes, offset, &cfg, 0, |s, _, _| stages.push(s.to_string())).unwrap();
    assert_eq!(stages.first().map(String::as_str), Some("sampling"));
    assert_eq!(stages.last().map(String::as_str), Some("optimising"));
    let r = &file.report;
    assert!(r.samples > 1000 && r.states[1] > 100, "{r:?}");
    // Gradient ascent raises the log posterior.
    let lp = &r.log_posterior;
    assert!(lp.iter().all(|l| l.is_finite()) && lp[lp.len() - 1] > lp[0] + 0.1, "{lp:?}");
    let held_out = pairs_of(&read_folder(&test).unwrap().1, offset, Smoothing::NONE);
    let e = lba(&policy, &held_out, &file.baselines, 0).unwrap();
    // The floor: well above the majority class on new seeds (measured: 60.5 % against 28.5 %).
    assert!(e.lba > e.majority_lba + 0.2, "{e:?}");
    // Same seed, same model, whatever the thread count.
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let (_, again) = one.install(|| train_birl(&demos, &episodes, offset, &cfg, 0, |_, _, _| {})).unwrap();
    assert_eq!(serde_json::to_value(&again.policy).unwrap(), serde_json::to_value(&file.policy).unwrap());
    assert_eq!(serde_json::to_value(&again.reward).unwrap(), serde_json::to_value(&file.reward).unwrap());
    // Saved and loaded, the same actions; a corrupt file is named.
    assert_eq!(file.ee_offset, offset);
    let model = dir.path().join("birl");
    save(&model, &file).unwrap();
    let (loaded, _) = load(&model).unwrap();
    assert_eq!(lba(&loaded, &held_out, &file.baselines, 0).unwrap().lba, e.lba);
    std::fs::write(model.join("birl.json"), b"{\"format\": \"virl-birl\"").unwrap();
    let err = load(&model).unwrap_err().to_string();
    assert!(err.contains("birl.json"), "{err}");
}

#[test]
fn airl_with_a_trpo_generator_keeps_each_step_within_the_kl_bound() {
    use virl_agents::rl::airl::{AirlConfig, GeneratorKind, expert_demos, train_airl};
    use virl_agents::rl::trpo::TrpoConfig;
    use virl_env::pendulum::swing_up_expert;
    let dev = device(0);
    // The actor-critic's policy and TRPO's flat actor are the same function, both ways.
    let net = ActorCriticConfig::new(3, 1).init_seeded(4, &dev).with_log_std(-0.5);
    let flat = net.to_flat().unwrap();
    let probe = [0.6, 0.8, -1.0];
    let (a, b) = (net.snapshot().unwrap().mean(&probe)[0] as f64, flat.mean(&probe)[0]);
    assert!((a - b).abs() < 1e-5, "{a} {b}");
    assert_eq!(flat.log_std(), &[-0.5]);
    let mut moved = flat.clone();
    moved.theta.iter_mut().for_each(|t| *t += 0.01);
    let back = net.clone().with_flat(&moved).unwrap();
    assert!((back.snapshot().unwrap().mean(&probe)[0] as f64 - moved.mean(&probe)[0]).abs() < 1e-5);
    let wrong = virl_agents::rl::trpo::initial_actor(3, &[8], 1, 0);
    assert!(net.with_flat(&wrong).is_err());

    let demos = expert_demos(&mut Pendulum::new(), |o| vec![swing_up_expert(o)], 10, 50_000).unwrap();
    let cfg = AirlConfig {
        generator: GeneratorKind::Trpo,
        trpo: TrpoConfig { n_steps: 1024, gamma: 0.95, ..TrpoConfig::default() },
        ..AirlConfig::default()
    };
    let (model, _, report) = train_airl(&mut Pendulum::new(), &demos, &cfg, 4096, 0, &dev, |_| {}).unwrap();
    assert_eq!(report.timesteps, 4096);
    assert_eq!(report.step_kl.len(), 4);
    assert!(report.step_kl.iter().all(|k| *k < cfg.trpo.target_kl), "{:?}", report.step_kl);
    assert!(report.step_kl.iter().any(|k| *k > 0.0), "no step taken: {:?}", report.step_kl);
    assert!(report.disc_loss.iter().all(|l| l.is_finite()));
    // Same seed, same generator.
    let (again, _, _) = train_airl(&mut Pendulum::new(), &demos, &cfg, 4096, 0, &device(3), |_| {}).unwrap();
    assert_eq!(model.snapshot().unwrap().mean(&probe), again.snapshot().unwrap().mean(&probe));
}

#[test]
fn behaviour_cloning_resumed_from_a_checkpoint_equals_the_uninterrupted_run() {
    use virl_agents::rl::bc::{BcCheckpoint, BcConfig, Smoothing, grasp_offset, load_pairs, train_bc, train_bc_with};
    let (dir, demos) = recorded(virl_scenes::SceneKind::Onion, 0, 3, 4);
    let episodes = load_pairs(&demos, grasp_offset(&demos).unwrap().unwrap(), Smoothing::NONE).unwrap();
    // With the corrective noise, whose draws a resumed run must also replay.
    let cfg = BcConfig {
        max_epochs: 6,
        patience: 100,
        held: true,
        previous_action: true,
        corrective_noise: 0.003,
        ..BcConfig::default()
    };
    let dev = device(0);
    let probe = [0.2; 14];
    let (full, curve) = train_bc(&episodes, &cfg, 0, &dev).unwrap();
    // Interrupted after 3 epochs (its checkpoint), then resumed to 6.
    let ck = dir.path().join("ck");
    let first = BcConfig { max_epochs: 3, ..cfg.clone() };
    train_bc_with(&episodes, &first, 0, &dev, Some(BcCheckpoint { dir: &ck, resume: false }), |_, _| {}).unwrap();
    let (resumed, resumed_curve) =
        train_bc_with(&episodes, &cfg, 0, &dev, Some(BcCheckpoint { dir: &ck, resume: true }), |_, _| {}).unwrap();
    assert_eq!(curve.len(), 6);
    assert_eq!(resumed_curve, curve, "the same validation losses, epoch for epoch");
    assert_eq!(resumed.snapshot.mean(&probe), full.snapshot.mean(&probe), "the same weights");
    // Another seed, another policy.
    let (other, _) = train_bc(&episodes, &cfg, 1, &dev).unwrap();
    assert_ne!(other.snapshot.mean(&probe), full.snapshot.mean(&probe));
    // A checkpoint of other settings, a damaged one, or none, is an error naming the file.
    let resume = |c: &BcConfig, at: &std::path::Path| {
        train_bc_with(&episodes, c, 0, &dev, Some(BcCheckpoint { dir: at, resume: true }), |_, _| {})
            .err()
            .unwrap()
            .to_string()
    };
    let e = resume(&BcConfig { learning_rate: 2e-3, ..cfg.clone() }, &ck);
    assert!(e.contains("state.json") && e.contains("other settings"), "{e}");
    let latest = ck.join("latest.bpk");
    let bytes = std::fs::read(&latest).unwrap();
    std::fs::write(&latest, &bytes[..bytes.len() / 2]).unwrap();
    let e = resume(&cfg, &ck);
    assert!(e.contains("latest.bpk"), "{e}");
    let e = resume(&cfg, &dir.path().join("none"));
    assert!(e.contains("state.json missing"), "{e}");
}

/// The file `bc::save` writes beside a cloned onion policy trained with seed 7.
fn onion_bc_file(
    config: &virl_agents::rl::bc::BcConfig,
    policy: &virl_agents::rl::bc::BcPolicy,
    episodes: &[virl_agents::rl::bc::Pairs],
    curve: Vec<f64>,
) -> virl_agents::rl::bc::BcFile {
    use virl_agents::rl::bc::{Baselines, BcFile, MemberFile};
    BcFile {
        task: "onion".into(),
        config: config.clone(),
        input: policy.input.clone(),
        output: policy.output.clone(),
        baselines: Baselines::of(episodes),
        validation_loss: curve,
        seed: 7,
        ee_offset: [0.0; 3],
        algo: "bc".into(),
        members: MemberFile::of(policy),
    }
}

#[test]
fn a_cloned_ensemble_acts_by_its_networks_mean_or_median_and_saves_resumes_and_loads_whole() {
    use virl_agents::rl::bc::{
        BcCheckpoint, BcConfig, BcFile, EnsembleVote, Smoothing, grasp_offset, load, load_pairs, save, train_bc,
        train_bc_with,
    };
    let (dir, demos) = recorded(virl_scenes::SceneKind::Onion, 0, 3, 4);
    let episodes = load_pairs(&demos, grasp_offset(&demos).unwrap().unwrap(), Smoothing::NONE).unwrap();
    let one = BcConfig { max_epochs: 4, patience: 100, held: true, previous_action: true, ..BcConfig::default() };
    let three = BcConfig { ensemble: 3, ..one.clone() };
    let dev = device(0);
    let probe = [0.2, -0.1, 1.1, 0.3, 0.0, 1.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.01, 0.0, -0.02];
    // Network k is the single network of seed 7 + k; the ensemble acts by their mean.
    let singles: Vec<[f64; 3]> = (7..10).map(|s| train_bc(&episodes, &one, s, &dev).unwrap().0.act(&probe)).collect();
    let (ens, curve) = train_bc(&episodes, &three, 7, &dev).unwrap();
    assert_eq!(ens.members.len(), 2);
    // The networks train side by side on the thread pool; on one thread, the same ensemble.
    let one_thread = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let (alone, alone_curve) = one_thread.install(|| train_bc(&episodes, &three, 7, &dev)).unwrap();
    assert_eq!((alone.act(&probe), &alone_curve), (ens.act(&probe), &curve));
    assert_eq!(curve.len(), 4);
    let mean = [0, 1, 2].map(|j| (singles[0][j] + singles[1][j] + singles[2][j]) / 3.0);
    assert_eq!(ens.act(&probe), mean);
    assert_ne!(ens.act(&probe), singles[0]);
    // By their median instead: on each axis the middle one of the three networks' actions.
    let by_median = BcConfig { ensemble_vote: EnsembleVote::Median, ..three.clone() };
    let (med, _) = train_bc(&episodes, &by_median, 7, &dev).unwrap();
    let middle = [0, 1, 2].map(|j| {
        let mut v = [singles[0][j], singles[1][j], singles[2][j]];
        v.sort_by(f64::total_cmp);
        v[1]
    });
    assert_eq!(med.act(&probe), middle);
    assert_ne!(middle, mean);
    // Interrupted while cloning (2 epochs each), resumed to 4: the same ensemble.
    let ck = dir.path().join("ck");
    let short = BcConfig { max_epochs: 2, ..three.clone() };
    train_bc_with(&episodes, &short, 7, &dev, Some(BcCheckpoint { dir: &ck, resume: false }), |_, _| {}).unwrap();
    assert!(ck.join("member-2/state.json").is_file());
    let (resumed, _) =
        train_bc_with(&episodes, &three, 7, &dev, Some(BcCheckpoint { dir: &ck, resume: true }), |_, _| {}).unwrap();
    assert_eq!(resumed.act(&probe), ens.act(&probe));
    // Saved and loaded whole; a missing network or a file that does not match is named.
    let out = dir.path().join("model");
    let file = onion_bc_file(&three, &ens, &episodes, curve);
    save(&out, &ens, &file).unwrap();
    let (back, _) = load(&out, &dev).unwrap();
    assert_eq!(back.act(&probe), ens.act(&probe));
    // The vote is the saved configuration's.
    let out_median = dir.path().join("model-median");
    save(&out_median, &med, &BcFile { config: by_median, ..file.clone() }).unwrap();
    let (back, loaded) = load(&out_median, &dev).unwrap();
    assert_eq!((back.act(&probe), loaded.config.ensemble_vote), (middle, EnsembleVote::Median));
    std::fs::remove_file(out.join("policy_2.bpk")).unwrap();
    let e = load(&out, &dev).err().unwrap().to_string();
    assert!(e.contains("policy_2.bpk"), "{e}");
    save(&out, &ens, &BcFile { members: Vec::new(), ..file }).unwrap();
    let e = load(&out, &dev).err().unwrap().to_string();
    assert!(e.contains("bc.json") && e.contains("members"), "{e}");
    // Out of range.
    let e = train_bc(&episodes, &BcConfig { ensemble: 0, ..one }, 7, &dev).err().unwrap().to_string();
    assert!(e.contains("ensemble"), "{e}");
}

#[test]
fn a_distilled_ensemble_is_one_network_closer_to_the_ensemble_than_one_cloned_on_the_actions() {
    use virl_agents::rl::bc::{
        BcCheckpoint, BcConfig, Smoothing, grasp_offset, load, load_pairs, save, train_bc, train_bc_with,
    };
    let (dir, demos) = recorded(virl_scenes::SceneKind::Onion, 0, 3, 4);
    let episodes = load_pairs(&demos, grasp_offset(&demos).unwrap().unwrap(), Smoothing::NONE).unwrap();
    let base = BcConfig {
        max_epochs: 100,
        batch_size: 64,
        patience: 100,
        held: true,
        previous_action: true,
        corrective_noise: 0.003,
        ..BcConfig::default()
    };
    let three = BcConfig { ensemble: 3, ..base.clone() };
    let distilled = BcConfig { distill: true, ..three.clone() };
    let dev = device(0);
    let (ens, _) = train_bc(&episodes, &three, 7, &dev).unwrap();
    let (student, curve) = train_bc(&episodes, &distilled, 7, &dev).unwrap();
    // The same network, seed 7 + 3 (its initial weights, split and minibatches), learning the
    // demonstrated actions instead.
    let (alone, _) = train_bc(&episodes, &base, 10, &dev).unwrap();
    assert!(student.members.is_empty() && curve.len() == 100);
    let extras = three.extras();
    let gap = |p: &virl_agents::rl::bc::BcPolicy| {
        let (mut sum, mut n) = (0.0, 0usize);
        for e in &episodes {
            for i in 0..e.len() {
                let x = e.input(i, extras);
                let (a, b) = (p.act(&x), ens.act(&x));
                sum += (0..3).map(|j| (a[j] - b[j]).abs()).sum::<f64>();
                n += 3;
            }
        }
        sum / n as f64
    };
    let (g_student, g_alone) = (gap(&student), gap(&alone));
    assert!(g_student < 0.75 * g_alone, "from the ensemble: distilled {g_student} m, cloned {g_alone} m");
    // Interrupted while the ensemble trained (12 epochs), resumed to 100: the ensemble trains on,
    // and the distilled network learns afresh from it, as in the uninterrupted run.
    let ck = dir.path().join("ck");
    let short = BcConfig { max_epochs: 12, ..distilled.clone() };
    train_bc_with(&episodes, &short, 7, &dev, Some(BcCheckpoint { dir: &ck, resume: false }), |_, _| {}).unwrap();
    assert!(ck.join("student/state.json").is_file());
    let (resumed, _) =
        train_bc_with(&episodes, &distilled, 7, &dev, Some(BcCheckpoint { dir: &ck, resume: true }), |_, _| {})
            .unwrap();
    let probe = episodes[0].input(5, extras);
    assert_eq!(resumed.act(&probe), student.act(&probe));
    // Saved as one network and loaded back.
    let out = dir.path().join("model");
    let file = onion_bc_file(&distilled, &student, &episodes, curve);
    save(&out, &student, &file).unwrap();
    assert!(!out.join("policy_1.bpk").exists());
    let (back, _) = load(&out, &dev).unwrap();
    assert_eq!(back.act(&probe), student.act(&probe));
    // Nothing to distil from one network.
    let e = train_bc(&episodes, &BcConfig { distill: true, ..base }, 7, &dev).err().unwrap().to_string();
    assert!(e.contains("distill"), "{e}");
}

#[test]
fn airl_resumed_from_a_checkpoint_equals_the_uninterrupted_run() {
    use virl_agents::rl::airl::{AirlCheckpoint, AirlConfig, GeneratorKind, expert_demos, train_airl_from};
    use virl_agents::rl::trpo::TrpoConfig;
    use virl_env::Env;
    use virl_env::pendulum::swing_up_expert;
    let dev = device(0);
    let demos = expert_demos(&mut Pendulum::new(), |o| vec![swing_up_expert(o)], 5, 50_000).unwrap();
    // Rounds of 300 steps: every checkpoint falls inside a 200-step episode, so the resumed
    // run has to replay the one under way.
    let ppo = AirlConfig {
        ppo: PpoConfig { n_steps: 300, batch_size: 100, ..PpoConfig::default() },
        ..AirlConfig::default()
    };
    let trpo = AirlConfig {
        generator: GeneratorKind::Trpo,
        trpo: TrpoConfig { n_steps: 300, batch_size: 100, ..TrpoConfig::default() },
        ..AirlConfig::default()
    };
    let probe = [0.3, -0.2, 0.5];
    for cfg in [ppo, trpo] {
        let run = |timesteps: usize, checkpoint: Option<AirlCheckpoint<'_>>| {
            let mut env = Pendulum::new();
            let start = ActorCriticConfig::new(env.observation_space().dim(), 1).init_seeded(4, &dev);
            train_airl_from(&mut env, &demos, &cfg, start, timesteps, 4, &dev, checkpoint, |_| {}, |_, _, _| Ok(()))
        };
        let (whole, whole_disc, whole_report) = run(900, None).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let (_, _, first) = run(300, Some(AirlCheckpoint { dir: dir.path(), resume: false })).unwrap();
        assert_eq!(first.disc_loss.len(), 1);
        assert!(dir.path().join("state.json").is_file() && dir.path().join("round-000001").is_dir());
        let (resumed, resumed_disc, report) = run(900, Some(AirlCheckpoint { dir: dir.path(), resume: true })).unwrap();
        // Only the last round's folder is kept.
        assert!(dir.path().join("round-000003").is_dir() && !dir.path().join("round-000001").exists());
        assert_eq!(resumed.snapshot().unwrap().mean(&probe), whole.snapshot().unwrap().mean(&probe));
        assert_eq!(resumed.snapshot().unwrap().value(&probe), whole.snapshot().unwrap().value(&probe));
        let reward = |d: &virl_agents::rl::airl::Discriminator| {
            let x = burn::tensor::Tensor::<2>::from_data(
                burn::tensor::TensorData::new(vec![0.3f32, -0.2, 0.5], [1, 3]),
                &dev,
            );
            d.reward(x).into_data().try_to_vec::<f32>().unwrap()
        };
        assert_eq!(reward(&resumed_disc), reward(&whole_disc));
        let strip = |r: &virl_agents::rl::airl::AirlReport| {
            (r.timesteps, r.disc_loss.clone(), r.disc_accuracy.clone(), r.true_returns.clone(), r.step_kl.clone())
        };
        assert_eq!(strip(&report), strip(&whole_report));
        // Other settings, or no checkpoint at all, are refused with the file named.
        let other = AirlConfig { disc_updates: cfg.disc_updates + 1, ..cfg.clone() };
        let mut env = Pendulum::new();
        let start = ActorCriticConfig::new(3, 1).init_seeded(4, &dev);
        let e = train_airl_from(
            &mut env,
            &demos,
            &other,
            start.clone(),
            1200,
            4,
            &dev,
            Some(AirlCheckpoint { dir: dir.path(), resume: true }),
            |_| {},
            |_, _, _| Ok(()),
        )
        .expect_err("other settings");
        assert!(e.to_string().contains("state.json") && e.to_string().contains("other settings"), "{e}");
        // A corrupt file of the checkpoint is an error naming it.
        let disc_file = dir.path().join("round-000003/discriminator.bpk");
        std::fs::write(&disc_file, b"not weights").unwrap();
        let e = run(1200, Some(AirlCheckpoint { dir: dir.path(), resume: true })).expect_err("corrupt weights");
        assert!(e.to_string().contains("discriminator.bpk"), "{e}");
        std::fs::write(dir.path().join("state.json"), b"{\"config\": 3}").unwrap();
        let e = run(1200, Some(AirlCheckpoint { dir: dir.path(), resume: true })).expect_err("corrupt state");
        assert!(e.to_string().contains("state.json") && e.to_string().contains("not an AIRL checkpoint"), "{e}");
        let empty = tempfile::tempdir().unwrap();
        let e = train_airl_from(
            &mut env,
            &demos,
            &cfg,
            start,
            600,
            4,
            &dev,
            Some(AirlCheckpoint { dir: empty.path(), resume: true }),
            |_| {},
            |_, _, _| Ok(()),
        )
        .expect_err("no checkpoint");
        assert!(e.to_string().contains("state.json missing"), "{e}");
    }
}

#[test]
fn the_previous_action_when_acting_is_the_sent_motion_plus_the_held_bottles_own() {
    use virl_agents::rl::bc::{Extras, previous_action};
    use virl_env::Observation;
    use virl_scenes::SceneKind;
    let obs = |ee: [f64; 3], obj: [f64; 3], held: bool| {
        let mut o = vec![0.0; Observation::DIM];
        o[Observation::EE].copy_from_slice(&ee);
        o[Observation::OBJ_PRESENT] = 1.0;
        o[Observation::OBJ].copy_from_slice(&obj);
        o[Observation::LABEL.start + 1] = 1.0;
        o[Observation::HELD] = f64::from(u8::from(held));
        o
    };
    let with = Extras {
        previous_action: true,
        held: true,
        tray: false,
        tray_unblemished: false,
        fill: true,
        held_object: true,
        relative_object: false,
    };
    let without = Extras { held_object: false, ..with };
    // A held bottle tilting: the TCP sent 5 cm along x, the bottle's centre also 2 cm along y
    // relative to the TCP.
    let before = obs([0.4, 0.0, 1.1], [0.4, 0.0, 1.0], true);
    let after = obs([0.45, 0.0, 1.1], [0.45, 0.02, 1.0], true);
    let sent = [0.05, 0.0, 0.0];
    let close = |a: [f64; 3], b: [f64; 3]| a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-12);
    let p = previous_action(SceneKind::Pour, with, &before, &after, sent);
    assert!(close(p, [0.05, 0.02, 0.0]), "the held bottle's own motion is added: {p:?}");
    // The TCP lagging (the arm did 3 cm of the 5 sent) does not show.
    let lagging = obs([0.43, 0.0, 1.1], [0.43, 0.02, 1.0], true);
    let p = previous_action(SceneKind::Pour, with, &before, &lagging, sent);
    assert!(close(p, [0.05, 0.02, 0.0]), "the arm's lag is left out: {p:?}");
    // Without `held_object`, or with nothing held, it is the set-point's motion; a routine
    // that ignored the action sent nothing.
    assert!(close(previous_action(SceneKind::Pour, without, &before, &after, sent), sent));
    let (b, a) = (obs([0.4, 0.0, 1.1], [0.6, 0.0, 1.0], false), obs([0.45, 0.0, 1.1], [0.6, 0.0, 1.0], false));
    assert!(close(previous_action(SceneKind::Pour, with, &b, &a, sent), sent));
    assert!(close(previous_action(SceneKind::Pour, with, &before, &before, [0.0; 3]), [0.0; 3]));
    // An observation that is not the task's gives zeros.
    assert!(close(previous_action(SceneKind::Pour, with, &before, &[0.0; 3], sent), [0.0; 3]));
}
