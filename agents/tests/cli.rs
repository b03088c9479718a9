//! The `virl` binary: JSON output, errors on bad input (never a panic), recordings.

use std::process::Command;

fn virl(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_virl")).args(args).output().expect("run virl");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn json(args: &[&str]) -> serde_json::Value {
    let (code, out, err) = virl(args);
    assert_eq!(code, 0, "virl {args:?} failed: {err}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("virl {args:?}: stdout is not one JSON object ({e}): {out}"))
}

fn fails(args: &[&str], needles: &[&str]) {
    let (code, out, err) = virl(args);
    assert_ne!(code, 0, "virl {args:?} should fail; stdout {out}");
    assert!(!err.contains("panicked"), "virl {args:?} panicked: {err}");
    for n in needles {
        assert!(err.contains(n), "virl {args:?}: stderr {err:?} does not mention {n:?}");
    }
}

#[test]
fn fk_prints_the_end_effector() {
    let v = json(&["fk", "sawyer", "--joints", "0,0,0,0,0,0,0", "--json"]);
    assert_eq!(v["robot"], "sawyer");
    let ee: Vec<f64> = v["ee"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    for (got, want) in ee.iter().zip([1.0155, 0.1603, 0.3170]) {
        assert!((got - want).abs() < 5e-4, "{ee:?}");
    }
    let v = json(&["fk", "lbr_iisy", "--joints", "0,-1.5707963,0,0,0,0", "--json"]);
    assert!((v["ee"][2].as_f64().unwrap() - 0.9755).abs() < 5e-4);
    assert_eq!(v["frame"], "base_link");
}

#[test]
fn robots_lists_and_validates() {
    let v = json(&["robots", "--json"]);
    let names: Vec<&str> = v["robots"].as_array().unwrap().iter().map(|r| r["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["sawyer", "lbr_iisy", "human_arm"]);
    assert_eq!(v["robots"][0]["dof"], 7);
    assert_eq!(v["robots"][1]["dof"], 6);
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.urdf");
    std::fs::write(&bad, "<robot name=\"x\"><link name=\"a\"/><joint name=\"j\" type=\"fixed\"><parent link=\"a\"/><child link=\"nope\"/></joint></robot>").unwrap();
    fails(&["robots", "--urdf", bad.to_str().unwrap()], &["bad.urdf", "'nope'"]);
    fails(&["robots", "--urdf", "/no/such/file.urdf"], &["/no/such/file.urdf"]);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    fails(&["fk", "sawyer", "--joints", "0,0,x,0,0,0,0"], &["item 3", "'x'"]);
    fails(&["fk", "sawyer", "--joints", "0,0,0"], &["7 joints", "3 values"]);
    fails(&["fk", "sawyer", "--joints", "0,0,nan,0,0,0,0"], &["not finite"]);
    fails(&["fk", "r2d2", "--joints", "0"], &["unknown robot 'r2d2'"]);
    fails(&["scene", "kitchen", "--seconds", "1"], &["'kitchen'", "possible values: onion, pour"]);
    fails(&["scene", "onion", "--seconds", "1", "--set", "conveyor.sped=0.1"], &["'conveyor.sped'"]);
    fails(&["scene", "onion", "--seconds", "1", "--set", "conveyor.speed=7"], &["'conveyor.speed'", "out of range"]);
    fails(&["scene", "onion", "--seconds", "-1"], &["--seconds"]);
    fails(&["scene", "onion", "--seconds", "1", "--set", "objects.count=12"], &["does not fit on the belt"]);
    fails(&["inspect", "/no/such.rrd"], &["/no/such.rrd"]);
    fails(&["fk", "sawyer", "--joints", ""], &["item 1"]);
    fails(&["fk", "sawyer", "--joints", "1e400,0,0,0,0,0,0"], &["not finite"]);
    fails(&["scene", "pour", "--seconds", "1e9"], &["--seconds"]);
    fails(&["scene", "pour", "--seconds", "1", "--spec", "/no/spec.toml"], &["/no/spec.toml"]);
    fails(&["scene", "pour", "--seconds", "1", "--set", "bottles.particles"], &["key=value"]);
    fails(&["bench", "planners", "--problem", "/no/problem.json"], &["/no/problem.json"]);
    // Extreme but finite joint values are fine (FK is periodic), with a limits warning.
    let (code, _, err) = virl(&["fk", "lbr_iisy", "--joints", "1e6,0,0,0,0,0", "--json"]);
    assert_eq!(code, 0);
    assert!(err.contains("outside its limits"), "{err}");
}

#[test]
fn scene_runs_are_deterministic() {
    let a = json(&["scene", "onion", "--seconds", "3", "--seed", "4", "--json"]);
    let b = json(&["scene", "onion", "--seconds", "3", "--seed", "4", "--json"]);
    let c = json(&["scene", "onion", "--seconds", "3", "--seed", "5", "--json"]);
    assert_eq!(a["state_hash"], b["state_hash"]);
    assert_ne!(a["state_hash"], c["state_hash"]);
    assert_eq!(a["steps"], 360);
}

#[test]
fn scene_records_a_complete_rrd() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out/pour.rrd");
    let v = json(&["scene", "pour", "--seconds", "2", "--record", path.to_str().unwrap(), "--json"]);
    assert_eq!(v["recording"], path.to_str().unwrap());
    assert!(!dir.path().join("out/pour.rrd.tmp").exists());
    let summary = json(&["inspect", path.to_str().unwrap(), "--json"]);
    let entities = summary["entities"].as_object().unwrap();
    for e in [
        "/world/robot/mount/base_link/link_1",
        "/world/robot/mount/base_link/link_1/visual_0",
        "/world/objects/bottle_0",
        "/world/objects/bottle_0/body",
        "/world/liquid",
        "/world/fixtures/table/top",
        "/world/camera",
        "/world/tcp",
        "/plots/joints/joint_1",
        "/events",
    ] {
        assert!(entities.contains_key(e), "missing entity {e}; have {:?}", entities.keys().collect::<Vec<_>>());
    }
    // The arm's transforms are logged over time, not once.
    assert!(entities["/world/robot/mount/base_link/link_1"].as_u64().unwrap() > 10);
    // The layout travels with the data: a viewport and its containers (3D scene beside the plots).
    let containers = entities.keys().filter(|k| k.starts_with("/container/")).count();
    assert!(entities.contains_key("/viewport") && containers == 2, "{:?}", entities.keys().collect::<Vec<_>>());
    let timelines: Vec<&str> = summary["timelines"].as_array().unwrap().iter().map(|t| t.as_str().unwrap()).collect();
    assert!(timelines.contains(&"step") && timelines.contains(&"sim_time"), "{timelines:?}");
    // A truncated copy is rejected, with the file named.
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.path().join("cut.rrd");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    fails(&["inspect", cut.to_str().unwrap()], &["cut.rrd"]);
}

#[test]
fn check_env_reports_every_check() {
    let v = json(&["check-env", "onion", "--mode", "hand", "--json"]);
    assert_eq!(v["passed"], true, "{v}");
    let names: Vec<&str> = v["checks"].as_array().unwrap().iter().map(|c| c["name"].as_str().unwrap()).collect();
    for n in
        ["reset_same_seed_same_obs", "step_deterministic", "nan_inf_actions_rejected", "truncated_exactly_at_horizon"]
    {
        assert!(names.contains(&n), "{names:?}");
    }
    fails(&["check-env", "onion", "--mode", "legs"], &["'legs'", "--mode", "possible values: hand, arm"]);
}

#[test]
fn demos_are_recorded_and_validated() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demos");
    let v = json(&[
        "demos",
        "--task",
        "onion",
        "--episodes",
        "2",
        "--seed",
        "3",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "objects.count=2",
        "--json",
    ]);
    assert_eq!(v["episodes"], 2);
    assert_eq!(v["expert_success_rate"], 1.0);
    for k in ["steps", "keypoint_miss_rate", "deprojection_error_m"] {
        assert!(v[k].is_number(), "{k} missing: {v}");
    }
    let rec = dir.path().join("rec");
    json(&[
        "demos",
        "--task",
        "pour",
        "--episodes",
        "1",
        "--out",
        rec.to_str().unwrap(),
        "--set",
        "objects.count=1",
        "--record",
        "--json",
    ]);
    let summary = json(&["inspect", rec.join("episode_0000.rrd").to_str().unwrap(), "--json"]);
    let entities = summary["entities"].as_object().unwrap();
    for e in [
        "/world/human/keypoints_true",
        "/world/human/skeleton",
        "/world/human/keypoints_detected",
        "/world/camera",
        "/world/camera/depth",
        "/world/objects/bottle_0",
        "/plots/s_star/ee_x",
        "/plots/a_star/dx",
    ] {
        assert!(entities.contains_key(e), "missing {e}: {:?}", entities.keys().collect::<Vec<_>>());
    }
    let w = json(&["demos", "--validate", out.to_str().unwrap(), "--json"]);
    assert_eq!(w["steps"], v["steps"]);
    std::fs::write(out.join("episode_0001.json"), "{\"format\": \"virl-demo\"").unwrap();
    fails(&["demos", "--validate", out.to_str().unwrap()], &["episode_0001.json"]);
    fails(&["demos", "--task", "onion", "--out", out.to_str().unwrap(), "--subject", "3"], &["--subject 3"]);
    let bad = dir.path().join("real.json");
    std::fs::write(&bad, "{\"format\": \"virl-keypoints\", \"version\": 1, \"task\": \"onion\"}").unwrap();
    fails(
        &["demos", "--import", bad.to_str().unwrap(), "--out", dir.path().join("imp").to_str().unwrap()],
        &["real.json", "intrinsics"],
    );
}

#[test]
fn the_shipped_planner_problem_runs() {
    // docs/benchmarks.md's `virl bench planners --problem agents/data/ompl_problem.json`, on a few queries.
    let problem = concat!(env!("CARGO_MANIFEST_DIR"), "/data/ompl_problem.json");
    let v = json(&["bench", "planners", "--problem", problem, "--queries", "3", "--json"]);
    assert_eq!(v["problem"]["queries"], 3);
    assert_eq!(v["problem"]["dof"], 7);
    for name in ["RRTConnect", "RRT"] {
        assert_eq!(v["planners"][name]["solved"], 3, "{name}: {}", v["planners"][name]);
    }
}

#[test]
fn a_closed_stdout_ends_quietly() {
    use std::io::Read;
    let mut child = Command::new(env!("CARGO_BIN_EXE_virl"))
        .args(["robots", "--json"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Read one byte, then close the pipe (as `virl robots --json | head -c 1` does).
    let mut stdout = child.stdout.take().unwrap();
    let mut one = [0u8; 1];
    let _ = stdout.read(&mut one);
    drop(stdout);
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    // Either it finished writing before the pipe closed (0) or it saw the closed pipe (141).
    assert!(matches!(out.status.code(), Some(0) | Some(141)), "{:?}: {err}", out.status);
}

#[test]
fn recordings_and_demonstration_folders_are_not_overwritten_unless_asked() {
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("onion.rrd");
    std::fs::write(&rrd, b"precious").unwrap();
    fails(&["scene", "onion", "--seconds", "0.5", "--record", rrd.to_str().unwrap()], &["onion.rrd", "--force"]);
    assert_eq!(std::fs::read(&rrd).unwrap(), b"precious");
    json(&["scene", "onion", "--seconds", "0.5", "--record", rrd.to_str().unwrap(), "--force", "--json"]);
    assert_ne!(std::fs::read(&rrd).unwrap(), b"precious");
    // A recording that cannot be written leaves no temporary file.
    let blocked = dir.path().join("taken");
    std::fs::create_dir(&blocked).unwrap();
    fails(&["scene", "onion", "--seconds", "0.5", "--record", blocked.to_str().unwrap(), "--force"], &["taken"]);
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left.len(), 2, "{left:?}");

    let out = dir.path().join("demos");
    let o = out.to_str().unwrap();
    let base = ["demos", "--task", "onion", "--set", "objects.count=1", "--episodes", "1", "--out", o];
    json(&[&base[..], &["--seed", "1", "--json"]].concat());
    fails(&[&base[..], &["--seed", "2"]].concat(), &["demos", "--force", "--append"]);
    let v = json(&[&base[..], &["--seed", "2", "--append", "--json"]].concat());
    assert_eq!(v["episodes"], 2);
    fails(&[&base[..], &["--seed", "2", "--append"]].concat(), &["already holds seed 2"]);
    let v = json(&[&base[..], &["--seed", "3", "--force", "--json"]].concat());
    assert_eq!(v["episodes"], 1);
    fails(&[&base[..], &["--force", "--append"]].concat(), &["cannot be used with"]);
}

#[test]
fn bench_learn_reports_the_networks_and_their_loss_goes_down() {
    let v = json(&["bench", "learn", "--runs", "1", "--steps", "40", "--json"]);
    for (net, batch) in [
        ("infill_lstm", 64),
        ("infill_lstm_autodiff", 64),
        ("object_lstm", 64),
        ("object_lstm_autodiff", 64),
        ("fk_mlp", 256),
        ("fk_mlp_autodiff", 256),
    ] {
        let n = &v[net];
        assert!(n["train_samples_per_second"].as_f64().unwrap() > 0.0, "{v}");
        assert_eq!(n["batch"], batch);
        assert!(n["loss_last"].as_f64().unwrap() < n["loss_first"].as_f64().unwrap(), "{net}: {n}");
    }
    assert_eq!(v["infill_lstm"]["input_shape"], serde_json::json!([10, 12]));
    assert_eq!(v["threads"], 1);
    fails(&["bench", "learn", "--runs", "0"], &["runs"]);
}

#[test]
fn trace_steps_the_pendulum_like_gymnasium() {
    // Gymnasium 1.4.0: state (0.3, −0.7), torques 1.0, −2.5 (clipped to −2), 0.
    let v = json(&["trace", "pendulum", "--state", "0.3,-0.7", "--actions", "1.0,-2.5,0", "--json"]);
    let theta_dot = |i: usize| v["obs"][i][2].as_f64().unwrap();
    // θ̇′ = θ̇ + (15 sin θ + 3u)·0.05
    let first = -0.7 + (15.0 * 0.3f64.sin() + 3.0) * 0.05;
    assert!((theta_dot(0) - first).abs() < 1e-9, "{v}");
    let reward0 = -(0.3f64.powi(2) + 0.1 * 0.49 + 0.001);
    assert!((v["rewards"][0].as_f64().unwrap() - reward0).abs() < 1e-9);
    assert_eq!(v["rewards"].as_array().unwrap().len(), 3);
    fails(&["trace", "pendulum", "--state", "0.3", "--actions", "1"], &["--state"]);
    fails(&["trace", "pendulum", "--state", "0,0", "--actions", "1,nan"], &["--actions", "item 2"]);
    let too_many = vec!["0"; 201].join(",");
    fails(&["trace", "pendulum", "--state", "0,0", "--actions", &too_many], &["--actions", "200"]);
}

#[test]
fn trace_steps_a_seeded_task_episode_and_reports_each_state_hash() {
    let actions = "0.01,0,-0.02,0.5,0,0,0,0.03,0";
    let run = |seed: &str| json(&["trace", "onion", "--seed", seed, "--actions", actions, "--json"]);
    let (a, b, c) = (run("4"), run("4"), run("5"));
    assert_eq!(a, b, "same seed, same trace");
    let hashes = a["state_hashes"].as_array().unwrap();
    assert_eq!(hashes.len(), 3);
    assert_eq!(a["obs"].as_array().unwrap().len(), 3);
    assert_ne!(hashes[0], hashes[1], "the hand moved: {a}");
    assert_ne!(a["reset_state_hash"], c["reset_state_hash"]);
    assert_eq!(a["task"], "onion-hand");
    // The second action is clipped to 0.1 m: the TCP moves 10 cm in x, not 50.
    let x = |i: usize| a["obs"][i][0].as_f64().unwrap();
    assert!((x(1) - x(0) - 0.1).abs() < 1e-6, "{a}");
    fails(&["trace", "onion", "--actions", "0,0,0"], &["--seed"]);
    fails(&["trace", "pour", "--seed", "1", "--actions", "0,0"], &["--actions", "three"]);
    fails(&["trace", "onion", "--seed", "1", "--state", "0,0", "--actions", "0,0,0"], &["--state", "pendulum"]);
    fails(&["trace", "pendulum", "--seed", "1", "--state", "0,0", "--actions", "0"], &["pendulum", "seed"]);
    fails(&["trace", "onion", "--seed", "1", "--set", "conveyor.speed=9", "--actions", "0,0,0"], &["conveyor.speed"]);
    let too_many = vec!["0"; 3 * 301].join(",");
    fails(&["trace", "onion", "--seed", "1", "--actions", &too_many], &["--actions", "300"]);
}

#[test]
fn train_ppo_writes_its_model_and_refuses_to_replace_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ppo");
    let cfg = dir.path().join("ppo.json");
    std::fs::write(&cfg, r#"{"n_steps": 256, "n_epochs": 2}"#).unwrap();
    let (o, c) = (out.to_str().unwrap(), cfg.to_str().unwrap());
    let v = json(&["train", "ppo", "--task", "pendulum", "--timesteps", "512", "--out", o, "--config", c, "--json"]);
    assert_eq!(v["timesteps"], 512);
    assert!(v["timesteps_per_second"].as_f64().unwrap() > 0.0);
    assert!(v["eval_return_mean"].as_f64().unwrap() < 0.0);
    assert_eq!(v["eval_episodes"], 10);
    assert!(out.join("policy.bpk").is_file() && out.join("train.json").is_file() && out.join("returns.png").is_file());
    fails(&["train", "ppo", "--task", "pendulum", "--timesteps", "512", "--out", o, "--config", c], &["--force"]);
    std::fs::write(&cfg, r#"{"gamma": 2}"#).unwrap();
    fails(&["train", "ppo", "--task", "pendulum", "--out", o, "--config", c, "--force"], &["ppo.json", "gamma"]);
    std::fs::write(&cfg, r#"{"no_such": 2}"#).unwrap();
    fails(&["train", "ppo", "--task", "pendulum", "--out", o, "--config", c, "--force"], &["ppo.json", "no_such"]);
    // On a task in hand mode, with its ground-truth reward (the work SB3's PPO does on virl/OnionSort-v0).
    std::fs::write(&cfg, r#"{"n_steps": 256, "n_epochs": 2}"#).unwrap();
    let onion = dir.path().join("ppo_onion");
    let args =
        ["train", "ppo", "--task", "onion", "--timesteps", "512", "--out", onion.to_str().unwrap(), "--config", c];
    let v = json(&[&args[..], &["--json", "--threads", "1"]].concat());
    assert_eq!((v["task"].as_str(), v["timesteps"].as_u64()), (Some("onion"), Some(512)), "{v}");
    assert!(v["eval_return_mean"].as_f64().unwrap().is_finite() && onion.join("returns.png").is_file());
    assert_eq!(
        json(&[&args[..], &["--json", "--threads", "2", "--force"]].concat())["eval_return_mean"],
        v["eval_return_mean"]
    );
}

/// What a resumed `virl train airl` must report as the uninterrupted run did.
const AIRL_RESUMED_KEYS: [&str; 6] =
    ["timesteps", "validation_agreement", "best_round", "best_validation_agreement", "disc_loss_last", "true_returns"];

#[test]
fn behaviour_cloning_trains_and_is_evaluated_on_held_out_episodes() {
    let dir = tempfile::tempdir().unwrap();
    let (train, test, model) = (dir.path().join("train"), dir.path().join("test"), dir.path().join("bc"));
    let s = |p: &std::path::Path| p.to_str().unwrap().to_string();
    json(&["demos", "--task", "onion", "--episodes", "4", "--seed", "0", "--out", &s(&train), "--json"]);
    json(&["demos", "--task", "onion", "--episodes", "2", "--seed", "50", "--out", &s(&test), "--json"]);
    let cfg = dir.path().join("bc.json");
    std::fs::write(&cfg, r#"{"max_epochs": 5}"#).unwrap();
    let (train_s, model_s, cfg_s) = (s(&train), s(&model), s(&cfg));
    let train_bc =
        ["train", "bc", "--task", "onion", "--demos", &train_s, "--out", &model_s, "--config", &cfg_s, "--json"];
    let v = json(&train_bc);
    assert_eq!(v["episodes"], 4);
    assert!(v["pairs"].as_u64().unwrap() > 100);
    let e = json(&["eval", "--model", &s(&model), "--demos", &s(&test), "--json"]);
    for k in ["lba", "lba_true_state", "majority_lba", "random_lba", "task_success", "objects_dealt_with"] {
        let x = e[k].as_f64().unwrap_or_else(|| panic!("{k}: {e}"));
        assert!((0.0..=1.0).contains(&x), "{k}: {e}");
    }
    assert_eq!(e["episodes"], 2);
    assert_eq!(e["algo"], "bc", "{e}");
    // The episodes it did not complete, by seed: as many as the success rate leaves, of the folder's.
    let failed: Vec<u64> = e["failed_seeds"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
    let done = e["task_success"].as_f64().unwrap();
    assert_eq!(failed.len(), ((1.0 - done) * 2.0).round() as usize, "{e}");
    assert!(failed.iter().all(|s| [50, 51].contains(s)), "{e}");
    // The hand is calibrated to the grasp point, 4–5 cm away, and the offset saved beside the policy.
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(model.join("bc.json")).unwrap()).unwrap();
    let off: Vec<f64> = file["ee_offset"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let norm = off.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!((0.03..0.07).contains(&norm), "{off:?}");
    // Every epoch leaves a checkpoint; --resume continues from it (here: a finished run, so the
    // same model again); other learners have none.
    assert!(model.join("checkpoints/state.json").is_file());
    let resumed = json(&[&train_bc[..], &["--resume"]].concat());
    assert_eq!(resumed["best_validation_loss"], v["best_validation_loss"], "{resumed}");
    let again: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(model.join("bc.json")).unwrap()).unwrap();
    assert_eq!(again, file);
    let fresh = dir.path().join("fresh");
    fails(
        &["train", "bc", "--task", "onion", "--demos", &s(&train), "--out", &s(&fresh), "--resume"],
        &["state.json missing"],
    );
    fails(&["train", "ppo", "--task", "pendulum", "--out", &s(&fresh), "--resume"], &["--resume", "only bc and airl"]);
    // By default the evaluation uses that offset; `--calibration folder` the test folder's own.
    assert_eq!(e["calibration"], "model");
    assert_eq!(e["ee_offset"], file["ee_offset"]);
    let ef = json(&["eval", "--model", &s(&model), "--demos", &s(&test), "--calibration", "folder", "--json"]);
    assert_eq!(ef["calibration"], "folder");
    assert_ne!(ef["ee_offset"], file["ee_offset"], "another folder, another median");
    assert_eq!(ef["steps"], e["steps"]);
    // With the previous action as a Markov extra: a 13-number input, saved and reloaded as such.
    let prev = dir.path().join("bc_prev");
    std::fs::write(&cfg, r#"{"max_epochs": 5, "previous_action": true}"#).unwrap();
    json(&[
        "train",
        "bc",
        "--task",
        "onion",
        "--demos",
        &s(&train),
        "--out",
        &s(&prev),
        "--config",
        &s(&cfg),
        "--json",
    ]);
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(prev.join("bc.json")).unwrap()).unwrap();
    assert_eq!(saved["input"]["mean"].as_array().unwrap().len(), 13);
    let ep = json(&["eval", "--model", &s(&prev), "--demos", &s(&test), "--json"]);
    assert!((0.0..=1.0).contains(&ep["lba"].as_f64().unwrap()) && ep["steps"] == e["steps"], "{ep}");
    // Denoised perceived hand: the setting is saved beside the policy and the evaluation applies
    // it to the held-out folder too (same steps, other perceived actions than undenoised).
    let tv = dir.path().join("bc_tv");
    std::fs::write(&cfg, r#"{"max_epochs": 5, "previous_action": true, "denoise": 0.003}"#).unwrap();
    json(&["train", "bc", "--task", "onion", "--demos", &s(&train), "--out", &s(&tv), "--config", &s(&cfg), "--json"]);
    let saved: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(tv.join("bc.json")).unwrap()).unwrap();
    assert_eq!(saved["config"]["denoise"], 0.003, "{}", saved["config"]);
    let et = json(&["eval", "--model", &s(&tv), "--demos", &s(&test), "--json"]);
    assert_eq!(et["steps"], ep["steps"], "{et}");
    assert_ne!(et["lba_perceived_action"], ep["lba_perceived_action"], "{et}");
    std::fs::write(&cfg, r#"{"denoise": -0.001}"#).unwrap();
    fails(
        &["train", "bc", "--task", "onion", "--demos", &s(&train), "--out", &s(&tv), "--config", &s(&cfg), "--force"],
        &["bc.json", "denoise"],
    );
    // The tray extra: 4 more inputs, the scene's tray when the policy acts; not for pouring.
    let tray = dir.path().join("bc_tray");
    std::fs::write(&cfg, r#"{"max_epochs": 3, "held": true, "tray": true}"#).unwrap();
    json(&[
        "train",
        "bc",
        "--task",
        "onion",
        "--demos",
        &s(&train),
        "--out",
        &s(&tray),
        "--config",
        &s(&cfg),
        "--json",
    ]);
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tray.join("bc.json")).unwrap()).unwrap();
    assert_eq!(saved["input"]["mean"].as_array().unwrap().len(), 15);
    let er = json(&["eval", "--model", &s(&tray), "--demos", &s(&test), "--json"]);
    assert_eq!(er["steps"], ep["steps"], "{er}");
    assert!((0.0..=1.0).contains(&er["task_success"].as_f64().unwrap()), "{er}");
    let pour_out = dir.path().join("bc_pour");
    fails(
        &["train", "bc", "--task", "pour", "--demos", &s(&train), "--out", &s(&pour_out), "--config", &s(&cfg)],
        &["bc.json", "tray", "pour"],
    );
    // Both policies drive the arm in a rollout, the same twice; a policy of the other task is refused.
    for policy in [&model, &prev] {
        let args =
            ["rollout", "--task", "onion", "--controller", "dls", "--episodes", "1", "--policy", &s(policy), "--json"];
        let (r1, r2) = (json(&args), json(&args));
        assert_eq!(r1, r2);
        assert_eq!(r1["policy"], s(policy).as_str(), "{r1}");
        assert_eq!(r1["controllers"]["dls"]["objects_total"], 4, "{r1}");
    }
    fails(&["rollout", "--task", "pour", "--controller", "dls", "--policy", &s(&model)], &["--policy", "onion"]);
    // A corrupt policy file is named.
    std::fs::write(model.join("policy.bpk"), b"not weights").unwrap();
    fails(&["eval", "--model", &s(&model), "--demos", &s(&test)], &["policy.bpk"]);
    fails(&["train", "bc", "--task", "onion", "--out", &s(&model)], &["--demos"]);
    // AIRL on the task: the same policy files, evaluated the same way, with its curves.
    let airl = dir.path().join("airl");
    let acfg = dir.path().join("airl.json");
    std::fs::write(
        &acfg,
        r#"{"bc": {"max_epochs": 5, "held": true}, "airl": {"ppo": {"n_steps": 256, "batch_size": 64}}}"#,
    )
    .unwrap();
    let args = [
        "train",
        "airl",
        "--task",
        "onion",
        "--demos",
        &s(&train),
        "--out",
        &s(&airl),
        "--config",
        &s(&acfg),
        "--timesteps",
        "768",
        "--json",
    ];
    let arrd = dir.path().join("airl.rrd");
    let v = json(&[&args[..], &["--record", &s(&arrd)]].concat());
    let seen = json(&["inspect", &s(&arrd), "--json"]);
    assert!(seen["entities"]["/world/reward/blemished"].as_u64().is_some_and(|n| n > 0), "{seen}");
    assert_eq!(v["timesteps"], 768, "{v}");
    assert_eq!(v["validation_agreement"].as_array().unwrap().len(), 2, "{v}");
    // The file's nested settings go over the task's AIRL defaults, not over those of the
    // groups alone: the PPO settings it does not give stay the task's (learning rate 1e-4,
    // not the Pendulum tutorial's 5e-4), and so does the discriminator (64-64, not 32-32).
    let used = &v["config"];
    assert_eq!(used["airl"]["ppo"]["n_steps"], 256, "{used}");
    assert_eq!(used["airl"]["ppo"]["learning_rate"], 1e-4, "{used}");
    assert_eq!(used["airl"]["disc_hidden"], serde_json::json!([64, 64]), "{used}");
    assert_eq!(used["bc"]["max_epochs"], 5, "{used}");
    for f in ["policy.bpk", "bc.json", "train.json", "validation_agreement.png", "discriminator.png"] {
        assert!(airl.join(f).is_file(), "{f}");
    }
    let ea = json(&["eval", "--model", &s(&airl), "--demos", &s(&test), "--json"]);
    assert_eq!(ea["algo"], "airl", "{ea}");
    assert!((0.0..=1.0).contains(&ea["lba"].as_f64().unwrap()), "{ea}");
    fails(&args, &["--force"]);
    // Two rounds, then --resume to the third: the uninterrupted run's policy and curves.
    let half = dir.path().join("airl_half");
    let (airl_s, half_s) = (s(&airl), s(&half));
    let half_args: Vec<&str> = args.iter().map(|a| if *a == airl_s { half_s.as_str() } else { *a }).collect();
    let mut two = half_args.clone();
    let at = two.len() - 2;
    two[at] = "512";
    json(&two);
    assert!(half.join("checkpoints/state.json").is_file());
    let resumed = json(&[&half_args[..], &["--resume"]].concat());
    for k in AIRL_RESUMED_KEYS {
        assert_eq!(resumed[k], v[k], "{k}: {resumed}");
    }
    // The same policy: every evaluation number (the files differ in their parameter ids only).
    let eh = json(&["eval", "--model", &half_s, "--demos", &s(&test), "--json"]);
    for k in ["lba", "lba_true_state", "cosine", "task_success", "steps"] {
        assert_eq!(eh[k], ea[k], "{k}: {eh}");
    }
    // The generator seen through the demonstrations' camera: the same resume, bit for bit (the
    // episode under way at a checkpoint is perceived again as it was).
    let pcfg = dir.path().join("airl_seen.json");
    std::fs::write(
        &pcfg,
        r#"{"perceive_generator": true, "bc": {"max_epochs": 5, "held": true}, "airl": {"ppo": {"n_steps": 256, "batch_size": 64}}}"#,
    )
    .unwrap();
    let (seen_s, seen_half_s) = (s(&dir.path().join("airl_seen")), s(&dir.path().join("airl_seen_half")));
    let (acfg_s, pcfg_s) = (s(&acfg), s(&pcfg));
    let with = |out: &str, steps: &'static str| -> Vec<String> {
        args.iter()
            .map(|a| match *a {
                a if a == airl_s => out.to_string(),
                a if a == acfg_s => pcfg_s.clone(),
                "768" => steps.to_string(),
                a => a.to_string(),
            })
            .collect()
    };
    let full: Vec<String> = with(&seen_s, "768");
    let vs = json(&full.iter().map(String::as_str).collect::<Vec<_>>());
    assert_ne!(vs["disc_loss_last"], v["disc_loss_last"], "the discriminator saw the same either way: {vs}");
    json(&with(&seen_half_s, "512").iter().map(String::as_str).collect::<Vec<_>>());
    let mut again = with(&seen_half_s, "768");
    again.push("--resume".into());
    let resumed = json(&again.iter().map(String::as_str).collect::<Vec<_>>());
    for k in AIRL_RESUMED_KEYS {
        assert_eq!(resumed[k], vs[k], "{k}: {resumed}");
    }
    fails(&["train", "airl", "--task", "pour", "--out", &s(&airl), "--force"], &["--demos"]);
    fails(&["train", "airl", "--task", "pour", "--demos", &s(&train), "--out", &s(&airl), "--force"], &["not pour"]);
    fails(&["train", "trpo", "--task", "onion", "--out", &s(&model)], &["--task", "--generator trpo"]);
    fails(&["train", "bc", "--task", "onion", "--out", &s(&model), "--generator", "trpo"], &["--generator"]);
    // MAP-BIRL: its model file and curves, evaluated and rolled out like the others.
    let birl = dir.path().join("birl");
    let bcfg = dir.path().join("birl_cfg.json");
    std::fs::write(&bcfg, r#"{"passes": 1, "iterations": 10}"#).unwrap();
    let rrd = dir.path().join("birl.rrd");
    let args = ["train", "birl", "--task", "onion", "--demos", &s(&train), "--out", &s(&birl), "--config", &s(&bcfg)];
    let v = json(&[&args[..], &["--record", &s(&rrd), "--json"]].concat());
    assert!(v["samples"].as_u64().unwrap() > 500 && v["coverage"].as_f64().unwrap() > 0.0, "{v}");
    for f in ["birl.json", "train.json", "validation_agreement.png", "log_posterior.png"] {
        assert!(birl.join(f).is_file(), "{f}");
    }
    // The recording: a reward heat map per label, and the policy acting.
    let seen = json(&["inspect", &s(&rrd), "--json"]);
    for e in ["/world/reward/unknown", "/world/reward/blemished", "/world/reward/unblemished", "/world/tcp"] {
        assert!(seen["entities"][e].as_u64().is_some_and(|n| n > 0), "{e}: {seen}");
    }
    assert!(seen["entities"]["/world/tcp"].as_u64().unwrap() > 10, "{seen}");
    let eb = json(&["eval", "--model", &s(&birl), "--demos", &s(&test), "--json"]);
    assert_eq!(eb["algo"], "birl", "{eb}");
    assert!((0.0..=1.0).contains(&eb["lba"].as_f64().unwrap()) && eb["steps"] == e["steps"], "{eb}");
    let r = json(&[
        "rollout",
        "--task",
        "onion",
        "--controller",
        "dls",
        "--episodes",
        "1",
        "--policy",
        &s(&birl),
        "--json",
    ]);
    assert_eq!(r["controllers"]["dls"]["objects_total"], 4, "{r}");
    fails(&args, &["--force"]);
    std::fs::write(&bcfg, r#"{"gamma": 1.5}"#).unwrap();
    fails(&[&args[..], &["--force"]].concat(), &["gamma"]);
    std::fs::write(birl.join("birl.json"), b"[1, 2").unwrap();
    fails(&["eval", "--model", &s(&birl), "--demos", &s(&test)], &["birl.json"]);
}

#[test]
fn train_trpo_keeps_its_steps_within_the_kl_bound() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("trpo");
    let cfg = dir.path().join("trpo.json");
    std::fs::write(&cfg, r#"{"n_steps": 512, "n_critic_updates": 2}"#).unwrap();
    let (o, c) = (out.to_str().unwrap(), cfg.to_str().unwrap());
    let v = json(&["train", "trpo", "--task", "pendulum", "--timesteps", "1024", "--out", o, "--config", c, "--json"]);
    assert_eq!(v["policy_steps"], 2);
    assert!(v["max_step_kl"].as_f64().unwrap() < 0.01, "{v}");
    assert!(out.join("policy.json").is_file());
    std::fs::write(&cfg, r#"{"target_kl": 0}"#).unwrap();
    fails(&["train", "trpo", "--task", "pendulum", "--out", o, "--config", c, "--force"], &["target_kl"]);
}

#[test]
fn the_mapper_networks_train_from_the_command_line_and_the_ik_reaches_its_targets() {
    let dir = tempfile::tempdir().unwrap();
    let s = |p: &std::path::Path| p.to_str().unwrap().to_string();
    let cfg = dir.path().join("fk.json");
    std::fs::write(&cfg, r#"{"max_epochs": 12}"#).unwrap();
    let models = dir.path().join("models");
    for robot in ["sawyer", "lbr_iisy"] {
        let data = dir.path().join(format!("{robot}.json"));
        let d = json(&["fk-data", "--robot", robot, "--samples", "20000", "--seed", "1", "--out", &s(&data), "--json"]);
        assert_eq!(d["samples"], 20000);
        let v = json(&[
            "train",
            "fk",
            "--data",
            &s(&data),
            "--out",
            &s(&models.join(robot)),
            "--config",
            &s(&cfg),
            "--json",
        ]);
        let mean = v["test"]["mean_mm"].as_f64().unwrap();
        assert!(mean > 0.0 && mean < 120.0 && v["test"]["samples"] == 2000, "{v}");
        assert!(models.join(robot).join("fk_loss.png").is_file());
        fails(&["train", "fk", "--data", &s(&data), "--out", &s(&models.join(robot))], &["--force"]);
    }
    // Even a coarse network lands every reachable target within 1 cm, after the true-FK check.
    let b = json(&["bench", "ik", "--models", &s(&models), "--targets", "30", "--paths", "5", "--json"]);
    for robot in ["sawyer", "lbr_iisy"] {
        for m in ["gradient_ik", "fast_ik"] {
            let r = &b["robots"][robot][m];
            assert_eq!(r["converged_fraction"], 1.0, "{robot} {m}: {r}");
            assert!(r["us_per_iteration"].as_f64().unwrap() > 0.0 && r["targets"] == 30, "{r}");
        }
    }
    // The human IK, from a small demonstration folder.
    let demos = dir.path().join("demos");
    json(&["demos", "--task", "onion", "--episodes", "6", "--seed", "0", "--out", &s(&demos), "--json"]);
    std::fs::write(&cfg, r#"{"max_epochs": 8}"#).unwrap();
    let h = json(&[
        "train",
        "human-ik",
        "--demos",
        &s(&demos),
        "--out",
        &s(&dir.path().join("h")),
        "--config",
        &s(&cfg),
        "--json",
    ]);
    for k in 0..3 {
        let e = h["test"]["truth"][k]["mean_mm"].as_f64().unwrap();
        assert!(e > 0.0 && e < 300.0, "{h}");
    }
    let yaw = h["angles_deg"]["hip_yaw"].as_array().unwrap();
    assert!(yaw.iter().all(|a| a.as_f64().unwrap().abs() <= 90.0), "{h}");
}

#[test]
fn demos_reproduce_checks_a_folder_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demos");
    let o = out.to_str().unwrap();
    json(&["demos", "--task", "pour", "--episodes", "1", "--seed", "3", "--out", o, "--json"]);
    let v = json(&["demos", "--reproduce", o, "--json"]);
    assert_eq!((v["episodes"].as_u64(), v["reproduced"].as_u64()), (Some(1), Some(1)), "{v}");
    assert_eq!(v["differences"], serde_json::json!([]));
    // The file says another seed than the one it was recorded with (the hashes made to agree, so
    // the folder validates): it does not reproduce, the exit status says so, the field is named.
    let file = out.join("episode_0000.json");
    let mut demo = virl_env::demos::read_demo(&file).unwrap();
    demo.seed = 4;
    let demo = demo.seal();
    virl_env::demos::write_json_atomic(&file, &demo, virl_env::fsio::Existing::Replace).unwrap();
    let index = out.join("index.json");
    let mut ix: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&index).unwrap()).unwrap();
    ix["episodes"][0]["hash"] = serde_json::Value::String(demo.hash.clone());
    std::fs::write(&index, serde_json::to_string(&ix).unwrap()).unwrap();
    json(&["demos", "--validate", o, "--json"]);
    let (code, stdout, err) = virl(&["demos", "--reproduce", o, "--json"]);
    assert_ne!(code, 0, "{stdout}");
    assert!(err.contains("do not reproduce") && err.contains("episode_0000.json"), "{err}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["reproduced"], 0);
    assert!(v["differences"][0]["field"].as_str().is_some_and(|f| !f.is_empty()), "{v}");
    fails(&["demos", "--reproduce", dir.path().join("none").to_str().unwrap()], &["no such demonstration folder"]);
}

#[test]
fn demos_replay_films_the_perceived_paths_again() {
    let dir = tempfile::tempdir().unwrap();
    let (src, out) = (dir.path().join("demos"), dir.path().join("replayed"));
    let (s, o) = (src.to_str().unwrap(), out.to_str().unwrap());
    json(&["demos", "--task", "onion", "--episodes", "2", "--seed", "11", "--out", s, "--json"]);
    let v = json(&["demos", "--replay", s, "--out", o, "--json"]);
    assert_eq!(v["episodes"], 2, "{v}");
    json(&["demos", "--validate", o, "--json"]);
    let (_, demos) = virl_agents::rl::bc::read_folder(&src).unwrap();
    let offset = virl_env::demos::grasp_offset_of(&demos).unwrap();
    for (k, d) in demos.iter().enumerate() {
        let r = virl_env::demos::read_demo(&out.join(format!("episode_{k:04}.json"))).unwrap();
        assert_eq!((r.source.as_str(), r.seed, &r.subject), ("replayed", d.seed, &d.subject));
        // The replayed hand (its true position) follows the calibrated perceived path; the
        // commands that moved it are its actions.
        let (mut off, mut n) = (0.0, 0);
        for (a, b) in r.steps.iter().zip(&d.steps) {
            assert!(a.phase.is_none());
            let cmd = a.a_star.unwrap();
            let max = virl_env::TaskConfig::default().max_step;
            assert!(cmd.iter().all(|c| c.abs() <= max + 1e-12), "{cmd:?}");
            if let (Some(q), Some(e)) = (&a.s_star, b.s.ee) {
                off += (0..3).map(|j| (q[j] - e[j] - offset[j]).powi(2)).sum::<f64>().sqrt();
                n += 1;
            }
        }
        assert!(n > 100 && off / (n as f64) < 0.03, "episode {k}: {:.3} m from the path on average", off / n as f64);
    }
    // Not the demonstrator's episodes: reproducing the folder skips them.
    let v = json(&["demos", "--reproduce", o, "--json"]);
    assert_eq!(v["skipped"].as_array().map(Vec::len), Some(2), "{v}");
    assert!(v["skipped"][0]["reason"].as_str().unwrap().contains("replayed"), "{v}");
    fails(&["demos", "--replay", s, "--out", o, "--replay-denoise", "1"], &["denoise", "0.1"]);
    fails(&["demos", "--replay", s], &["--out"]);

    // An inverse model of perception from the replayed folder labels the demonstrations' steps.
    let cfg = dir.path().join("inverse.json");
    std::fs::write(&cfg, r#"{"epochs": 3, "validation_every": 2, "hidden": [32]}"#).unwrap();
    let c = cfg.to_str().unwrap();
    let model = |name: &str| {
        let m = dir.path().join(name);
        let v = json(&[
            "train",
            "inverse",
            "--demos",
            o,
            "--config",
            c,
            "--label",
            s,
            "--eval",
            s,
            "--out",
            m.to_str().unwrap(),
            "--json",
        ]);
        (m, v)
    };
    let (m, v) = model("inverse");
    assert_eq!(
        (v["trained"]["episodes"].as_u64(), v["trained"]["report"]["epochs"].as_u64()),
        (Some(2), Some(3)),
        "{v}"
    );
    let agreement = v["eval"][0]["agreement"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&agreement) && v["eval"][0]["steps"].as_u64() > Some(100), "{v}");
    let labels = virl_agents::rl::bc::read_labels(&m.join("labels.json")).unwrap();
    for d in &demos {
        let l = &labels.labels[&virl_agents::rl::bc::labels_key(d)];
        assert_eq!(l.len(), d.steps.len());
        for (a, st) in l.iter().zip(&d.steps) {
            assert_eq!(a.is_some(), st.s.ee.is_some());
        }
    }
    // The same seed gives the same labels, byte for byte; the model loads back to the same.
    let (m2, _) = model("inverse2");
    assert!(std::fs::read(m.join("labels.json")).unwrap() == std::fs::read(m2.join("labels.json")).unwrap());
    let device = virl_agents::nn::device(0);
    let back = virl_agents::rl::inverse::InverseModel::load(&m, &device).unwrap();
    assert_eq!(back.actions(&demos[0], &device).unwrap(), labels.labels[&virl_agents::rl::bc::labels_key(&demos[0])]);
    // The replay along the path fused from the positions and those labels.
    let fused = dir.path().join("fused");
    let l = m.join("labels.json");
    let v = json(&[
        "demos",
        "--replay",
        s,
        "--replay-labels",
        l.to_str().unwrap(),
        "--out",
        fused.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(v["episodes"], 2, "{v}");
    // The demonstrator's true actions are not training data: a simulated folder is refused.
    fails(
        &["train", "inverse", "--demos", s, "--config", c, "--out", dir.path().join("x").to_str().unwrap()],
        &["episode_0000.json", "source 'simulated'"],
    );
    std::fs::write(dir.path().join("inverse").join("inverse.json"), "{}").unwrap();
    assert!(
        virl_agents::rl::inverse::InverseModel::load(&m, &device).unwrap_err().to_string().contains("inverse.json")
    );
}
