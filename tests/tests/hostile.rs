//! A hostile new user: a few hundred bad inputs across every `virl` command (numbers at the
//! edges of f64, NaN, ±∞, empty, truncated, binary, deeply nested, oversized and special files,
//! outputs that already exist, interrupted runs). Every case must fail with a clear error that
//! names what (the option, key or field) and where (the file), within a bounded time, without a
//! panic, and leave any previous output untouched.
//!
//! The suite drives the `virl` binary that `cargo test --workspace` builds beside this test.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Longest a rejected input may take.
const LIMIT: Duration = Duration::from_secs(30);

use virl_tests::virl_path;

/// An edit of a JSON document that makes it wrong.
type Edit = Box<dyn Fn(&mut serde_json::Value)>;

struct Run {
    code: Option<i32>,
    stdout: String,
    stderr: String,
    took: Duration,
}

fn wait(mut child: Child, start: Instant) -> Run {
    loop {
        if let Some(_status) = child.try_wait().expect("wait") {
            break;
        }
        if start.elapsed() > LIMIT {
            let _ = child.kill();
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let out = child.wait_with_output().expect("output");
    Run {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        took: start.elapsed(),
    }
}

fn run(args: &[String]) -> Run {
    let start = Instant::now();
    let child = Command::new(virl_path())
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn virl");
    wait(child, start)
}

/// One bad input and what its error must mention.
struct Case {
    args: Vec<String>,
    needles: Vec<String>,
}

fn case(args: &[&str], needles: &[&str]) -> Case {
    Case {
        args: args.iter().map(|s| s.to_string()).collect(),
        needles: needles.iter().map(|s| s.to_string()).collect(),
    }
}

/// Runs every case; returns a list of problems.
fn check_all(cases: &[Case]) -> Vec<String> {
    let mut problems = Vec::new();
    for c in cases {
        let r = run(&c.args);
        let mut why = Vec::new();
        if r.code.is_none() || r.code == Some(0) {
            why.push(format!("exit {:?}", r.code));
        }
        if r.took > LIMIT {
            why.push(format!("took {:?} (killed)", r.took));
        }
        if r.stderr.contains("panicked") || r.stderr.contains("RUST_BACKTRACE") {
            why.push("panicked".into());
        }
        for n in &c.needles {
            if !r.stderr.contains(n.as_str()) {
                why.push(format!("stderr does not mention {n:?}"));
            }
        }
        if !why.is_empty() {
            problems.push(format!(
                "virl {:?}: {} — stderr: {:?}, stdout: {:?}",
                c.args,
                why.join(", "),
                r.stderr,
                r.stdout
            ));
        }
    }
    problems
}

const BAD_NUMBERS: &[&str] =
    &["nan", "NaN", "inf", "-inf", "1e308", "-1e308", "1e400", "-0.5", "", "abc", "1,5", "0x10", "--", "1e-400e"];

fn numeric_option_cases() -> Vec<Case> {
    let mut v = Vec::new();
    for bad in BAD_NUMBERS {
        // Durations in seconds: name the option.
        v.push(case(&["scene", "onion", "--seconds", bad], &["--seconds"]));
        v.push(case(&["bench", "--sim-seconds", bad], &["--sim-seconds"]));
        v.push(case(
            &["bench", "planners", "--problem", "agents/data/ompl_problem.json", "--time-limit", bad],
            &["--time-limit"],
        ));
    }
    for bad in ["nan", "inf", "-1", "0", "1.5", "1e-300", "abc"] {
        v.push(case(
            &["bench", "planners", "--problem", "agents/data/ompl_problem.json", "--resolution", bad],
            &["resolution"],
        ));
    }
    for bad in ["-1", "1.5", "18446744073709551616", "abc", ""] {
        v.push(case(&["scene", "onion", "--seed", bad], &["--seed"]));
        v.push(case(&["demos", "--task", "onion", "--out", "/tmp/virl-never", "--seed", bad], &["--seed"]));
        v.push(case(
            &["bench", "planners", "--problem", "agents/data/ompl_problem.json", "--queries", bad],
            &["--queries"],
        ));
    }
    for bad in ["0", "10001", "-1", "1e9", "abc", "99999999999999999999"] {
        v.push(case(&["demos", "--task", "onion", "--out", "/tmp/virl-never", "--episodes", bad], &["--episodes"]));
    }
    for bad in ["0", "3", "-1", "abc"] {
        v.push(case(&["demos", "--task", "onion", "--out", "/tmp/virl-never", "--subject", bad], &["--subject"]));
    }
    for bad in ["nan,0,0,0,0,0,0", "inf,0,0,0,0,0,0", "1e400,0,0,0,0,0,0", "", ",", "1,,2,0,0,0,0", "a,b,c,d,e,f,g"] {
        v.push(case(&["fk", "sawyer", "--joints", bad], &["--joints", "item"]));
    }
    v.push(case(&["fk", "sawyer", "--joints", &vec!["0"; 1000].join(",")], &["7 joints", "1000 values"]));
    v.push(case(&["fk", "sawyer", "--joints", "0"], &["7 joints"]));
    v.push(case(&["fk", "r2d2", "--joints", "0"], &["r2d2"]));
    for (task, key) in [("onion", "conveyor.speed"), ("pour", "table.height")] {
        for bad in ["nan,0,0", "1e400,0,0", "", "0,0", "a,b,c", "0,0,0,inf,0,0"] {
            v.push(case(&["trace", task, "--seed", "1", "--actions", bad], &["--actions"]));
        }
        v.push(case(&["trace", task, "--seed", "abc", "--actions", "0,0,0"], &["--seed"]));
        let set = format!("{key}=nan");
        v.push(case(&["trace", task, "--seed", "1", "--set", &set, "--actions", "0,0,0"], &[key]));
    }
    v.push(case(&["robots", "--export-standard", "/dev/null/standard"], &["--export-standard", "/dev/null/standard"]));
    v.push(case(&["robots", "--force"], &["--export-standard"]));
    v
}

fn set_cases() -> Vec<Case> {
    let mut v = Vec::new();
    let keys = [
        ("onion", "conveyor.speed"),
        ("onion", "objects.count"),
        ("onion", "onions.mass"),
        ("onion", "arm.home.right_j3"),
        ("onion", "camera.eye_z"),
        ("pour", "bottles.particles"),
        ("pour", "physics.dt"),
        ("pour", "containers.half_width"),
    ];
    for (scene, key) in keys {
        for bad in ["nan", "inf", "-inf", "1e308", "-1e308", "abc", "", "1e400", "12.5e", "--"] {
            v.push(case(&["scene", scene, "--seconds", "0.1", "--set", &format!("{key}={bad}")], &["--set", key]));
        }
    }
    for bad in ["noequals", "=1", "conveyor.sped=0.1", "arm.home.right_j9=0", "bottles.particles=1"] {
        v.push(case(&["scene", "onion", "--seconds", "0.1", "--set", bad], &["--set"]));
    }
    // Each key in range, the layout not: named.
    v.push(case(&["scene", "onion", "--seconds", "0.1", "--set", "objects.count=12"], &["does not fit on the belt"]));
    v.push(case(
        &["scene", "onion", "--seconds", "0.1", "--set", "arm.home.right_j0=6"],
        &["arm.home.right_j0", "limits"],
    ));
    v.push(case(&["check-env", "pour", "--set", "objects.count=5"], &["objects.count"]));
    v.push(case(
        &["demos", "--task", "pour", "--out", "/tmp/virl-never", "--set", "bottles.radius=1"],
        &["bottles.radius"],
    ));
    v
}

/// Bad files for an option that reads one, written into `dir`. `nan` and `huge` are the valid
/// file with one value replaced (`value` is the text of a value in it).
fn bad_files(dir: &Path, ext: &str, valid: &[u8], value: &str) -> Vec<(PathBuf, &'static str)> {
    let mut out = Vec::new();
    let mut put = |name: &str, bytes: &[u8], what: &'static str| {
        let p = dir.join(format!("{name}.{ext}"));
        std::fs::write(&p, bytes).unwrap();
        out.push((p, what));
    };
    let text = String::from_utf8_lossy(valid);
    assert!(text.contains(value), "{value} is not in the valid file");
    // An empty spec is a valid one (no overrides), and a TOML file cut at the end may still parse.
    if ext != "toml" {
        put("empty", b"", "empty");
        put("truncated_end", &valid[..valid.len().saturating_sub(3)], "truncated at the end");
    }
    put("binary", &[0u8, 159, 146, 150, 255, 0, 1, 2, 254], "binary");
    // Cut half-way; a TOML file just after a key's `=` (a cut inside a comment would still parse).
    let mid = valid.len() / 2;
    let cut = match ext {
        "toml" => valid[mid..].windows(3).position(|w| w == b" = ").map_or(mid, |i| mid + i + 3),
        _ => mid,
    };
    put("truncated", &valid[..cut], "truncated");
    put("nested", format!("{}{}", "[".repeat(50_000), "]".repeat(50_000)).as_bytes(), "deep nesting");
    put("nan", text.replacen(value, "nan", 1).as_bytes(), "a NaN value");
    put("huge_number", text.replacen(value, "1e999", 1).as_bytes(), "a huge value");
    put("oversized", &vec![b' '; 70 << 20], "oversized");
    out.push((dir.join(format!("missing.{ext}")), "missing"));
    out.push((dir.to_path_buf(), "a folder"));
    out.push((PathBuf::from("/dev/zero"), "a device"));
    #[cfg(unix)]
    {
        let fifo = dir.join(format!("fifo.{ext}"));
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: a valid NUL-terminated path.
        unsafe { libc::mkfifo(c.as_ptr(), 0o644) };
        out.push((fifo, "a FIFO"));
    }
    out
}

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(rel)
}

fn file_cases(dir: &Path) -> Vec<Case> {
    let mut v = Vec::new();
    let read = |p: &str| std::fs::read(repo(p)).unwrap();
    let sub = |name: &str| {
        let d = dir.join(name);
        std::fs::create_dir_all(&d).unwrap();
        d
    };
    for (p, what) in bad_files(&sub("urdf"), "urdf", &read("robots/urdf/sawyer.urdf"), "3.0503") {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        let ps = p.to_str().unwrap().to_string();
        let _ = what;
        v.push(case(&["robots", "--urdf", &ps], &[&name]));
        v.push(case(&["fk", &ps, "--joints", "0,0,0,0,0,0,0"], &[&name]));
    }
    for (p, _) in bad_files(&sub("spec"), "toml", &read("scenes/specs/onion.toml"), "0.05 ") {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        let ps = p.to_str().unwrap().to_string();
        v.push(case(&["scene", "onion", "--seconds", "0.1", "--spec", &ps], &[&name]));
        v.push(case(&["check-env", "onion", "--spec", &ps], &[&name]));
    }
    for (p, _) in bad_files(&sub("problem"), "json", &read("agents/data/ompl_problem.json"), "3.0503") {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        v.push(case(&["bench", "planners", "--problem", p.to_str().unwrap()], &[&name]));
    }
    let rrd = {
        let d = sub("rrd_seed");
        let r = run(&[
            "scene".into(),
            "pour".into(),
            "--seconds".into(),
            "0.3".into(),
            "--record".into(),
            d.join("ok.rrd").to_str().unwrap().into(),
        ]);
        assert_eq!(r.code, Some(0), "{}", r.stderr);
        std::fs::read(d.join("ok.rrd")).unwrap()
    };
    for (p, _) in bad_files(&sub("rrd"), "rrd", &rrd, "RRF2") {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if name == "rrd" {
            continue; // the folder itself: covered by the other formats
        }
        v.push(case(&["inspect", p.to_str().unwrap()], &[&name]));
    }
    // Keypoint recordings to import.
    let kp = br#"{"format":"virl-keypoints","version":1,"task":"onion","intrinsics":{"width":1280,"height":720,"fx":914.0,"fy":914.0,"cx":639.5,"cy":359.5},"camera_translation":[1.4,0.05,1.6],"camera_rotation_xyzw":[0,0,0,1],"frames":[{"t":0.0,"keypoints":[{"u":600.0,"v":300.0,"depth":1.2,"confidence":0.9},null,null,null,null,null],"objects":[]},{"t":0.1,"keypoints":[null,null,null,null,null,null],"objects":[]}]}"#;
    let out_root = sub("imports");
    for (p, _) in bad_files(&sub("keypoints"), "json", kp, "1.2") {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        let out = out_root.join(&name);
        v.push(case(&["demos", "--import", p.to_str().unwrap(), "--out", out.to_str().unwrap()], &[&name]));
    }
    // Semantic problems in an import: each names the field.
    let good: serde_json::Value = serde_json::from_slice(kp).unwrap();
    let edits: Vec<(&str, Edit)> = vec![
        ("frames[1].t", Box::new(|v| v["frames"][1]["t"] = serde_json::json!(0.0))),
        ("frames[1].t", Box::new(|v| v["frames"][1]["t"] = serde_json::json!(-5.0))),
        ("frames[0].keypoints[0]", Box::new(|v| v["frames"][0]["keypoints"][0]["depth"] = serde_json::json!(-1.0))),
        ("frames[0].keypoints[0]", Box::new(|v| v["frames"][0]["keypoints"][0]["confidence"] = serde_json::json!(1.5))),
        ("frames[0].keypoints", Box::new(|v| v["frames"][0]["keypoints"] = serde_json::json!([null]))),
        (
            "label",
            Box::new(|v| {
                v["frames"][0]["objects"] =
                    serde_json::json!([{"name": "o", "u": 1.0, "v": 2.0, "depth": 1.0, "confidence": 0.9, "label": 7}])
            }),
        ),
        (
            "name",
            Box::new(|v| {
                let o =
                    serde_json::json!({"name": "o", "u": 1.0, "v": 2.0, "depth": 1.0, "confidence": 0.9, "label": 0});
                v["frames"][0]["objects"] = serde_json::json!([o.clone(), o]);
            }),
        ),
        ("intrinsics", Box::new(|v| v["intrinsics"]["fx"] = serde_json::json!(0.0))),
        ("camera_rotation_xyzw", Box::new(|v| v["camera_rotation_xyzw"] = serde_json::json!([0, 0, 0, 0]))),
        ("task", Box::new(|v| v["task"] = serde_json::json!("kitchen"))),
        ("format", Box::new(|v| v["version"] = serde_json::json!(9))),
        ("frames", Box::new(|v| v["frames"] = serde_json::json!([]))),
    ];
    for (k, (field, edit)) in edits.into_iter().enumerate() {
        let mut j = good.clone();
        edit(&mut j);
        let p = dir.join(format!("keypoints/semantic_{k}.json"));
        std::fs::write(&p, j.to_string()).unwrap();
        let out = out_root.join(format!("semantic_{k}"));
        v.push(case(
            &["demos", "--import", p.to_str().unwrap(), "--out", out.to_str().unwrap()],
            &[&format!("semantic_{k}.json"), field],
        ));
    }
    v
}

fn validate_cases(dir: &Path) -> Vec<Case> {
    let d = dir.join("valid_demos");
    let r =
        run(&["demos", "--task", "onion", "--episodes", "2", "--set", "objects.count=1", "--out", d.to_str().unwrap()]
            .map(String::from));
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("index.json")).unwrap()).unwrap();
    let episode: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("episode_0000.json")).unwrap()).unwrap();
    let mut v = Vec::new();
    let mut variant = |k: usize,
                       index_edit: &dyn Fn(&mut serde_json::Value),
                       episode_edit: &dyn Fn(&mut serde_json::Value),
                       needles: &[&str]| {
        let f = dir.join(format!("bad_demos_{k}"));
        std::fs::create_dir_all(&f).unwrap();
        let (mut i, mut e) = (index.clone(), episode.clone());
        index_edit(&mut i);
        episode_edit(&mut e);
        std::fs::write(f.join("index.json"), i.to_string()).unwrap();
        std::fs::write(f.join("episode_0000.json"), e.to_string()).unwrap();
        std::fs::copy(d.join("episode_0001.json"), f.join("episode_0001.json")).unwrap();
        v.push(case(&["demos", "--validate", f.to_str().unwrap()], needles));
        // Reproducing a folder validates it first: the same errors.
        v.push(case(&["demos", "--reproduce", f.to_str().unwrap()], needles));
    };
    let none = |_: &mut serde_json::Value| {};
    variant(0, &|i| i["episodes"][1] = i["episodes"][0].clone(), &none, &["index.json", "listed twice"]);
    variant(1, &|i| i["episodes"][0]["file"] = serde_json::json!("../x.json"), &none, &["index.json", "episodes[0]"]);
    variant(2, &|i| i["episodes"][0]["file"] = serde_json::json!("/etc/passwd"), &none, &["index.json", "episodes[0]"]);
    variant(3, &|i| i["episodes"][0]["steps"] = serde_json::json!(1), &none, &["index.json", "episodes[0]"]);
    variant(4, &|i| i["version"] = serde_json::json!(99), &none, &["index.json", "format"]);
    variant(5, &|i| i["episodes"] = serde_json::json!("everything"), &none, &["index.json", "episodes"]);
    // Edits to valid values: the whole-file hash catches them (it cannot say which field changed).
    for (k, (field, value)) in [
        ("success", serde_json::json!(false)),
        ("intrinsics", serde_json::json!({"width": 1, "height": 1, "fx": 1.0, "fy": 1.0, "cx": 0.0, "cy": 0.0})),
        ("camera_translation", serde_json::json!([9.0, 9.0, 9.0])),
        ("subject", serde_json::json!("nobody")),
        ("spec", serde_json::json!({})),
    ]
    .into_iter()
    .enumerate()
    {
        let value = value.clone();
        variant(10 + k, &none, &move |e| e[field] = value.clone(), &["episode_0000.json", "`hash`", "edited"]);
    }
    // Edits to invalid values: named.
    for (k, (field, value)) in [
        ("noise", serde_json::json!("loud")),
        ("version", serde_json::json!(4)),
        ("format", serde_json::json!("mp4")),
        ("keypoint_names", serde_json::json!(["a"])),
        ("steps", serde_json::json!([])),
    ]
    .into_iter()
    .enumerate()
    {
        let value = value.clone();
        variant(20 + k, &none, &move |e| e[field] = value.clone(), &["episode_0000.json", field]);
    }
    v
}

/// The learning commands: missing and broken folders, model files and config files.
fn infill_cases(dir: &Path) -> Vec<Case> {
    let mut v = Vec::new();
    let d = dir.join("infill");
    std::fs::create_dir_all(d.join("empty_model")).unwrap();
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let (missing, empty_model) = (s(&d.join("missing")), s(&d.join("empty_model")));
    let out = s(&d.join("out"));
    v.push(case(
        &["infill", "train", "--demos", &missing, "--out", &out],
        &["missing", "index.json", "virl demos --task"],
    ));
    v.push(case(&["infill", "sweep", "--demos", &missing, "--out", &out], &["missing", "index.json"]));
    v.push(case(&["infill", "apply", "--model", &empty_model, "--demos", &missing, "--out", &out], &["infill.json"]));
    for bad in ["0", "-1", "abc", "2000"] {
        v.push(case(&["infill", "train", "--demos", &missing, "--out", &out, "--threads", bad], &["--threads"]));
    }
    for bad in ["0", "-1", "abc", ""] {
        v.push(case(&["bench", "learn", "--runs", bad], &["runs"]));
        v.push(case(&["bench", "learn", "--steps", bad], &["steps"]));
    }
    let valid = br#"{"max_epochs": 4, "infill": {"window": 10}}"#;
    for (p, _) in bad_files(&d, "json", valid, "4") {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        v.push(case(&["infill", "train", "--demos", &missing, "--out", &out, "--config", &s(&p)], &[&name]));
    }
    for (field, value) in [("max_epochs", "0"), ("learning_rate", "-1"), ("batch_size", "0"), ("no_such", "1")] {
        let p = d.join(format!("config_{field}.json"));
        std::fs::write(&p, format!("{{\"{field}\": {value}}}")).unwrap();
        v.push(case(&["infill", "train", "--demos", &missing, "--out", &out, "--config", &s(&p)], &[field]));
    }
    for (i, bad) in [&b"{"[..], b"{\"config\": 3}", b"{\"config\": {\"infill\": {\"window\": 0}}}"].iter().enumerate() {
        let m = d.join(format!("model_{i}"));
        std::fs::create_dir_all(&m).unwrap();
        std::fs::write(m.join("infill.json"), bad).unwrap();
        v.push(case(&["infill", "apply", "--model", &s(&m), "--demos", &missing, "--out", &out], &["infill.json"]));
    }
    v
}

/// The mapper's commands: bad numbers, robots, data files, configs and model folders.
fn mapper_cases(dir: &Path) -> Vec<Case> {
    let mut v = Vec::new();
    let d = dir.join("mapper");
    std::fs::create_dir_all(d.join("empty_models/sawyer")).unwrap();
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let (out, data) = (s(&d.join("out")), d.join("fk.json"));
    let made = run(&["fk-data", "--robot", "sawyer", "--samples", "3", "--out", &s(&data)].map(String::from));
    assert_eq!(made.code, Some(0), "fk-data: {}", made.stderr);
    for bad in ["0", "-1", "abc", "99999999", ""] {
        v.push(case(&["fk-data", "--robot", "sawyer", "--samples", bad, "--out", &out], &["--samples"]));
        v.push(case(&["bench", "ik", "--targets", bad, "--models", &s(&d.join("empty_models"))], &["--targets"]));
    }
    for bad in ["human_arm", "r2d2", ""] {
        v.push(case(&["fk-data", "--robot", bad, "--out", &out], &["--robot"]));
    }
    v.push(case(&["fk-data", "--robot", "sawyer", "--samples", "3", "--out", &s(&data)], &["fk.json", "--force"]));
    v.push(case(&["train", "fk", "--out", &out], &["--data"]));
    v.push(case(&["train", "fk", "--data", &s(&d.join("missing.json")), "--out", &out], &["missing.json"]));
    let valid = std::fs::read(&data).unwrap();
    for (p, _) in bad_files(&d, "json", &valid, "sawyer") {
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        v.push(case(&["train", "fk", "--data", &s(&p), "--out", &out], &[&name]));
    }
    for (field, value) in [("max_epochs", "0"), ("validation", "0.9"), ("hidden", "[]"), ("no_such", "1")] {
        let p = d.join(format!("fk_config_{field}.json"));
        std::fs::write(&p, format!("{{\"{field}\": {value}}}")).unwrap();
        v.push(case(&["train", "fk", "--data", &s(&data), "--out", &out, "--config", &s(&p)], &[field]));
    }
    v.push(case(&["bench", "ik", "--models", &s(&d.join("empty_models"))], &["sawyer", "fk.json"]));
    v.push(case(&["train", "human-ik", "--out", &out], &["--demos"]));
    v.push(case(&["rollout", "--task", "onion"], &["--fk"]));
    v.push(case(&["rollout", "--task", "onion", "--fk", &s(&d.join("empty_models/sawyer"))], &["fk.json"]));
    v.push(case(&["rollout", "--task", "pour", "--controller", "dls", "--episodes", "0"], &["--episodes"]));
    v.push(case(&["rollout", "--task", "onion", "--controller", "rrt-star"], &["--controller"]));
    let no_policy = s(&d.join("no_policy"));
    v.push(case(&["rollout", "--task", "onion", "--controller", "dls", "--policy", &no_policy], &["bc.json"]));
    std::fs::write(d.join("plain"), b"a file, not a folder").unwrap();
    let under_file = s(&d.join("plain/x.rrd"));
    v.push(case(
        &["rollout", "--task", "onion", "--controller", "dls", "--episodes", "1", "--record", &under_file],
        &["plain"],
    ));
    v.push(case(&["pipeline", "--task", "knife", "--quick"], &["--task", "onion", "pour"]));
    v.push(case(&["pipeline", "--task", "onion", "--quick", "--seed", "-1"], &["--seed"]));
    v.push(case(&["pipeline", "--task", "onion", "--quick", "--out", &s(&d.join("plain"))], &["plain"]));
    let taken = s(&d.join("plain"));
    v.push(case(
        &["rollout", "--task", "onion", "--controller", "dls", "--episodes", "1", "--record", &taken],
        &["already exists", "--force"],
    ));
    v.push(case(&["train", "human-ik", "--demos", &s(&d.join("missing")), "--out", &out], &["missing", "index.json"]));
    // The inverse model of perception and the replay it learns from.
    let missing = s(&d.join("missing"));
    v.push(case(&["train", "inverse", "--out", &out], &["--demos"]));
    v.push(case(&["train", "inverse", "--demos", &missing, "--out", &out], &["missing", "index.json"]));
    for (field, value) in [("epochs", "0"), ("validation_every", "1"), ("hidden", "[]"), ("no_such", "1")] {
        let p = d.join(format!("inverse_config_{field}.json"));
        std::fs::write(&p, format!("{{\"{field}\": {value}}}")).unwrap();
        v.push(case(&["train", "inverse", "--demos", &missing, "--out", &out, "--config", &s(&p)], &[field]));
    }
    v.push(case(
        &["train", "bc", "--task", "onion", "--demos", &missing, "--out", &out, "--label", &missing],
        &["--label"],
    ));
    let labels = s(&d.join("no_labels.json"));
    v.push(case(&["demos", "--replay", &missing, "--out", &out, "--replay-labels", &labels], &["no_labels.json"]));
    v
}

#[test]
fn hostile_inputs_get_clear_errors_in_bounded_time() {
    let dir = tempfile::tempdir().unwrap();
    let mut cases = numeric_option_cases();
    cases.extend(set_cases());
    cases.extend(file_cases(dir.path()));
    cases.extend(validate_cases(dir.path()));
    cases.extend(infill_cases(dir.path()));
    cases.extend(mapper_cases(dir.path()));
    // The tests run from the workspace member's folder; the paths in the README and docs/ are the repository's.
    std::env::set_current_dir(repo("")).unwrap();
    assert!(cases.len() >= 200, "only {} cases", cases.len());
    let start = Instant::now();
    let problems = check_all(&cases);
    println!("{} hostile inputs, {} problems, {:.1} s", cases.len(), problems.len(), start.elapsed().as_secs_f64());
    assert!(problems.is_empty(), "{} of {} cases failed:\n{}", problems.len(), cases.len(), problems.join("\n"));
}

/// The bytes of every file under `dir`, by relative path.
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((p.strip_prefix(dir).unwrap().to_path_buf(), std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn existing_output_survives_refusals_failures_and_interrupts() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("demos");
    let o = out.to_str().unwrap().to_string();
    let first = run(
        &["demos", "--task", "onion", "--episodes", "1", "--set", "objects.count=1", "--out", &o].map(String::from)
    );
    assert_eq!(first.code, Some(0), "{}", first.stderr);
    let before = snapshot(&out);
    let refusals = [
        case(&["demos", "--task", "onion", "--episodes", "1", "--out", &o], &["--force", "--append"]),
        case(&["demos", "--task", "pour", "--episodes", "1", "--out", &o, "--append"], &["'onion'"]),
        case(
            &["demos", "--task", "onion", "--episodes", "1", "--set", "objects.count=1", "--out", &o, "--append"],
            &["already holds seed 0"],
        ),
        case(
            &["demos", "--task", "onion", "--episodes", "1", "--out", &o, "--force", "--set", "onions.mass=9"],
            &["onions.mass"],
        ),
        case(
            &["demos", "--task", "onion", "--episodes", "1", "--out", &o, "--force", "--subject", "7"],
            &["--subject"],
        ),
        case(&["demos", "--import", "/no/such.json", "--out", &o, "--force"], &["/no/such.json"]),
        case(&["demos", "--import", "/dev/zero", "--out", &o, "--append"], &["/dev/zero"]),
    ];
    let problems = check_all(&refusals);
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    assert_eq!(snapshot(&out), before, "a refused or failed command changed the folder");
    // A recording that exists is not overwritten.
    let rrd = root.path().join("keep.rrd");
    std::fs::write(&rrd, b"keep").unwrap();
    let problems = check_all(&[case(
        &["scene", "onion", "--seconds", "0.2", "--record", rrd.to_str().unwrap()],
        &["keep.rrd", "--force"],
    )]);
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    assert_eq!(std::fs::read(&rrd).unwrap(), b"keep");
    // Interrupted (SIGINT, then SIGTERM) while replacing the folder: the old one is intact and
    // nothing temporary is left.
    for signal in ["INT", "TERM"] {
        let start = Instant::now();
        let child = Command::new(virl_path())
            .args(["demos", "--task", "onion", "--episodes", "200", "--out", &o, "--force", "--record"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(1500));
        let status = Command::new("kill").args([&format!("-{signal}"), &child.id().to_string()]).status().unwrap();
        assert!(status.success());
        let r = wait(child, start);
        assert!(r.took < LIMIT, "SIG{signal}: did not stop");
        assert_ne!(r.code, Some(0), "SIG{signal}: {}", r.stderr);
        assert!(!r.stderr.contains("panicked"), "{}", r.stderr);
        assert_eq!(snapshot(&out), before, "SIG{signal} changed the folder");
        let left: Vec<_> = std::fs::read_dir(root.path()).unwrap().flatten().map(|e| e.file_name()).collect();
        assert_eq!(left.len(), 2, "SIG{signal} left {left:?}");
    }
}
