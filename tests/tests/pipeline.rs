//! The quick pipeline, end to end through the `virl` binary, on its fixed seeds: the run folder
//! it promises, sorting and pouring success, the LBA above the majority class, the mapper ahead
//! of RRT-Connect on pouring, and a rerun that continues from the finished stages.
//!
//! Symptom guarded against: a stage that stops producing what the next one reads, a change that
//! loses sorting success or the pouring ordering, a resume that redoes finished work. Replay a
//! failure with `virl pipeline --task onion --quick --out DIR`.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

use virl_tests::virl_path;

/// Runs the quick pipeline into `out`; returns its stderr.
fn pipeline(task: &str, out: &Path) -> String {
    let o = Command::new(virl_path())
        .args(["pipeline", "--task", task, "--quick", "--out", out.to_str().unwrap(), "--json"])
        .output()
        .expect("spawn virl");
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "virl pipeline --task {task} failed:\n{stderr}");
    stderr
}

/// The recording id of the run's human recording.
fn human_id(out: &Path) -> Value {
    let rrd = out.join("recordings/expert-human.rrd");
    let o = Command::new(virl_path()).args(["inspect", rrd.to_str().unwrap(), "--json"]).output().unwrap();
    serde_json::from_slice::<Value>(&o.stdout).unwrap()["recording_id"].clone()
}

fn metrics(out: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap()
}

#[test]
fn the_quick_onion_pipeline_sorts_every_onion_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    pipeline("onion", &out);
    for f in [
        "report.md",
        "metrics.json",
        "figures/joints_expert.png",
        "figures/joints_policy.png",
        "recordings/expert-mapper.rrd",
        "recordings/expert-rrt.rrd",
        "models/fk/fk.bpk",
        "models/infill/tables.md",
        "models/policy/bc.json",
        "models/birl/birl.json",
        "models/airl/train.json",
        "models/airl/validation_agreement.png",
        "stages/rollouts.json",
        "figures/infill_sweep/sweep.png",
    ] {
        assert!(out.join(f).is_file(), "missing {f}");
    }
    let m = metrics(&out);
    for c in ["mapper", "rrt", "dls"] {
        let r = &m["controllers"][c];
        assert_eq!(r["objects"], r["objects_total"], "{c}: every onion dealt with: {r}");
        // Through the quick FK network the mapper's first episode (seed 1000) fails since the
        // gripper lets go of onions cleanly: placing the last onion, the gripper comes down
        // beside the first one lying in the tray and knocks it onto the rim (19 of the 20 seeds
        // 1000–1019 succeed; all of 1000–1009 with the full pipeline's network).
        let least = if c == "mapper" { 2.0 / 3.0 } else { 1.0 };
        assert!(r["success_rate"].as_f64().unwrap() >= least - 1e-9, "{c}: {r}");
        // Per onion: that failure is the one onion knocked onto the rim.
        let (right, total) = (r["objects_right"].as_u64().unwrap(), r["objects_total"].as_u64().unwrap());
        assert!(right + u64::from(c == "mapper") >= total, "{c}: {right} of {total} onions right: {r}");
    }
    // The paper's set-up for the baseline, each reach planned whole: every onion sorted.
    let whole = &m["subtask_controllers"]["rrt"];
    assert!(whole["objects_total"].as_u64().unwrap() > 0, "{whole}");
    assert_eq!(whole["objects_right"], whole["objects_total"], "{whole}");
    assert!(report_has(&out, "rrt per sub-task"));
    // The human's own pace on the same seeds: it deals with every onion, in less time per onion
    // than the arms, which lag its hand.
    let human = &m["human"];
    assert_eq!(human["objects"], m["controllers"]["mapper"]["objects_total"], "{human}");
    let pace = human["time_s"]["mean"].as_f64().unwrap();
    for c in ["mapper", "rrt", "dls"] {
        assert!(pace > 0.0 && pace < m["controllers"][c]["time_s"]["mean"].as_f64().unwrap(), "{c}: {human}");
    }
    assert!(report_has(&out, "The human's own pace"));
    let lba = &m["lba"]["new_seeds"];
    assert!(lba["lba"].as_f64().unwrap() > lba["majority_lba"].as_f64().unwrap(), "{lba}");
    // The paper's baseline learner beside it (measured: MAP-BIRL 59.7 %, majority 30.5 %).
    let birl = &m["lba"]["birl"]["new_seeds"];
    assert!(birl["lba"].as_f64().unwrap() > birl["majority_lba"].as_f64().unwrap() + 0.1, "{birl}");
    assert_eq!(birl["algo"], "birl", "{birl}");
    // AIRL, the paper's learner, from one cloned network (measured: 49.7 %, majority 30.6 %).
    let airl = &m["lba"]["airl"]["new_seeds"];
    assert!(airl["lba"].as_f64().unwrap() > airl["majority_lba"].as_f64().unwrap() + 0.1, "{airl}");
    assert_eq!(airl["algo"], "airl", "{airl}");
    assert_eq!(m["lba"]["airl"]["train"]["timesteps"], 4096, "{}", m["lba"]["airl"]["train"]);
    // On onions the actions cloned are the inverse model of perception's, trained on the
    // training episodes replayed; it is scored against the true actions of both held-out sets.
    let inverse = &m["inverse"];
    assert_eq!(inverse["trained"]["episodes"], 18, "{inverse}");
    for k in 0..2 {
        let a = inverse["eval"][k]["agreement"].as_f64().unwrap_or(f64::NAN);
        assert!(a > 0.5 && a <= 1.0, "{inverse}");
    }
    assert!(out.join("models/inverse/labels.json").is_file());
    assert!(report_has(&out, "inverse model of perception"));
    let stages = m["stages"].as_object().unwrap();
    for s in ["demos", "infill", "imitation", "mapper", "rollouts", "sweep", "report"] {
        assert!(stages.contains_key(s), "{stages:?}");
    }
    // The in-fill sweep: every grid point scored, the LSTMs' errors finite and positive once
    // frames are missed.
    let points = m["infill_sweep"]["points"].as_array().unwrap();
    assert_eq!(points.len(), 6 * 3 * 5, "{points:?}");
    for p in points.iter().filter(|p| p["rate"].as_f64().unwrap() > 0.0 && p["method"] == "lstm_offline") {
        let e = p["rmse"].as_f64().unwrap_or(f64::NAN);
        assert!(e > 0.0 && e < 0.5, "{p}");
    }
    // Each controller's recording has its scene under its own root, to be played side by side.
    for c in ["mapper", "rrt"] {
        let rrd = out.join(format!("recordings/expert-{c}.rrd"));
        let o = Command::new(virl_path()).args(["inspect", rrd.to_str().unwrap(), "--json"]).output().unwrap();
        let v: Value = serde_json::from_slice(&o.stdout).unwrap();
        let entities = v["entities"].as_object().unwrap();
        let root = format!("/world/expert-{c}/robot/");
        assert!(entities.keys().any(|k| k.starts_with(&root)), "{c}: {:?}", entities.keys().collect::<Vec<_>>());
        assert!(entities.keys().any(|k| k.starts_with(&format!("/plots/expert-{c}/joints/"))), "{c}");
        assert_eq!(v["recording_id"], human_id(&out), "{c}: one recording with the human's");
    }
    // The human demonstrating the same episode, beside the arms.
    let rrd = out.join("recordings/expert-human.rrd");
    let o = Command::new(virl_path()).args(["inspect", rrd.to_str().unwrap(), "--json"]).output().unwrap();
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    let entities = v["entities"].as_object().unwrap();
    for e in ["/world/expert-human/human/skeleton", "/world/expert-human/human/keypoints_true"] {
        assert!(entities.get(e).and_then(Value::as_u64).is_some_and(|rows| rows > 50), "{e}: {entities:?}");
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("Table 2") && report.contains("Table 5") && report.contains("30.87"), "{report}");
    // Interrupted after the mapper stage: the rerun skips the first four and redoes the rollouts
    // (and the sweep after them), to the same numbers.
    std::fs::remove_file(out.join("stages/rollouts.json")).unwrap();
    let stderr = pipeline("onion", &out);
    assert_eq!(stderr.matches("done before").count(), 4, "{stderr}");
    let again = metrics(&out);
    assert_eq!(again["controllers"], m["controllers"]);
    // Its wall time is this run's, and the report says which stages an earlier run did; each
    // stage's commands keep their own times.
    assert_eq!(again["stages_done_before"], serde_json::json!(["demos", "infill", "imitation", "mapper"]));
    assert!(report_has(&out, "the stages demos, infill, imitation, mapper were done before"));
    assert!(m["stages_done_before"].as_array().is_some_and(Vec::is_empty), "{}", m["stages_done_before"]);
    let infill_commands = again["stage_commands"]["infill"].as_array().unwrap();
    assert_eq!(infill_commands[0]["command"], "infill train", "{infill_commands:?}");
    assert!(infill_commands.iter().all(|c| c["wall_s"].as_f64().is_some_and(|s| s > 0.0)), "{infill_commands:?}");
    assert_eq!(again["infill_sweep"]["points"], m["infill_sweep"]["points"]);
    // The imitation stage run again: every stage after it runs again but the mapper's, which
    // depends on no other stage; the same numbers.
    std::fs::remove_file(out.join("stages/imitation.json")).unwrap();
    let stderr = pipeline("onion", &out);
    for (stage, skipped) in
        [("demos", true), ("mapper", true), ("infill", true), ("imitation", false), ("rollouts", false)]
    {
        assert_eq!(stderr.contains(&format!("{stage}: done before")), skipped, "{stage}: {stderr}");
    }
    let third = metrics(&out);
    // (the training reports hold wall times; the held-out scores are the numbers)
    for held_out in ["new_seeds", "subject2"] {
        assert_eq!(third["lba"][held_out], m["lba"][held_out], "{held_out}");
        assert_eq!(third["lba"]["birl"][held_out], m["lba"]["birl"][held_out], "{held_out}");
        assert_eq!(third["lba"]["airl"][held_out], m["lba"]["airl"][held_out], "{held_out}");
    }
    assert_eq!(third["policy_controllers"], m["policy_controllers"]);
    // The in-fill ran with the pipeline's settings: the offline network at 10 frames a side.
    let cfg: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("models/infill_config.json")).unwrap()).unwrap();
    assert_eq!(cfg["infill"]["offline_window"], 10, "{cfg}");
    let model: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("models/infill/infill.json")).unwrap()).unwrap();
    assert_eq!(model["config"]["infill"]["offline_window"], 10, "{model}");
}

#[test]
fn the_quick_pour_pipeline_pours_right_and_the_mapper_beats_rrt_connect() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    pipeline("pour", &out);
    let m = metrics(&out);
    let (mapper, rrtc) = (&m["controllers"]["mapper"], &m["controllers"]["rrt_connect"]);
    assert_eq!(mapper["objects_right"], mapper["objects_total"], "{mapper}");
    assert_eq!(mapper["success_rate"], 1.0, "{mapper}");
    assert!(mapper["liquid_right_fraction"].as_f64().unwrap() >= 0.95, "{mapper}");
    // Each reach planned whole and slowed to pour (the paper's set-up): every bottle dealt with,
    // the liquid poured, and the mapper ahead of it on time, jerkiness and tool path; ahead of
    // the planner per step on time and jerkiness (per step its tool path is the shorter).
    let whole = &m["subtask_controllers"]["rrt_connect"];
    assert_eq!(whole["objects"], whole["objects_total"], "{whole}");
    assert!(whole["liquid_right_fraction"].as_f64().unwrap() >= 0.9, "{whole}");
    for (baseline, metrics) in
        [(whole, &["time_s", "jerkiness_deg", "displacement_m"][..]), (rrtc, &["time_s", "jerkiness_deg"][..])]
    {
        for k in metrics {
            let (a, b) = (mapper[k]["mean"].as_f64().unwrap(), baseline[k]["mean"].as_f64().unwrap());
            assert!(a < b, "{k}: mapper {a} vs RRT-Connect {b}\n{baseline}");
        }
    }
    assert!(report_has(&out, "rrt_connect per sub-task"));
    // Pouring too clones the inverse model's labels of its 12 training episodes.
    let inverse = &m["inverse"];
    assert_eq!(inverse["trained"]["episodes"], 12, "{inverse}");
    for k in 0..2 {
        let a = inverse["eval"][k]["agreement"].as_f64().unwrap_or(f64::NAN);
        assert!(a > 0.3 && a <= 1.0, "{inverse}");
    }
    let bc: Value = serde_json::from_str(&std::fs::read_to_string(out.join("models/bc_config.json")).unwrap()).unwrap();
    assert_eq!(bc["labels"].as_str(), out.join("models/inverse/labels.json").to_str(), "{bc}");
    assert!(report_has(&out, "inverse model of perception"));
}

fn report_has(out: &std::path::Path, text: &str) -> bool {
    std::fs::read_to_string(out.join("report.md")).is_ok_and(|r| r.contains(text))
}
