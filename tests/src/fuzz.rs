//! Structured fuzzing of every input format: URDF robots, scene specs (TOML), demonstration files
//! and indexes, keypoint recordings to import, planner problems, and `.rrd` recordings.
//!
//! Each target starts from valid inputs (the shipped files, and ones built here) and the fixed
//! corpus in `tests/fuzz/corpus/<target>/`, and mutates them the way the format can break: bytes
//! flipped, cut or spliced; numbers replaced by NaN, ±∞, 1e308, −0, subnormals and huge integers;
//! JSON nodes replaced by other types, emptied, deleted, duplicated, nested deeply or made huge;
//! RRD message lengths forged. A case passes when the input is accepted, or rejected with an
//! error that names the file; a panic, or an error that does not say where, fails the run and its
//! input is written to `target/fuzz-crashes/` (add it to the corpus and to a regression test).
//!
//! - `cargo test -p virl-tests --test fuzz` (in the test suite): the corpus plus 1000 seeded
//!   mutations per target.
//! - `cargo run --release -p virl-tests --example fuzz -- SECONDS SEED [TARGET…]`: each target for
//!   that long (all at once), printing its counts; the case being run is kept in
//!   `target/fuzz-current-TARGET` so a run that dies names its input.

use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use serde_json::Value;

/// Largest mutated input, bytes.
const MAX_INPUT: usize = 32 << 20;

/// Numbers a parser or a validator may mishandle.
const EDGE_NUMBERS: &[&str] = &[
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e400",
    "-1e400",
    "1e-320",
    "0",
    "-0",
    "-1",
    "4294967296",
    "18446744073709551616",
    "9999999999999999999999",
    "0x10",
    "1_000",
    "",
    "1.5.2",
    "+",
    "-",
];

fn pick<'a, T>(rng: &mut StdRng, v: &'a [T]) -> &'a T {
    &v[rng.random_range(0..v.len())]
}

/// Byte-level mutations.
fn mutate_bytes(rng: &mut StdRng, input: &[u8]) -> Vec<u8> {
    let mut b = input.to_vec();
    for _ in 0..rng.random_range(1..=4) {
        if b.is_empty() {
            b.push(rng.random());
            continue;
        }
        let p = rng.random_range(0..b.len());
        match rng.random_range(0..6) {
            0 => b[p] ^= 1 << rng.random_range(0..8),
            1 => b[p] = *pick(rng, &[0u8, 0xff, b'<', b'>', b'"', b'{', b'[', b'\n', b'=', b'.']),
            2 => b.truncate(p),
            3 => {
                let q = rng.random_range(p..b.len().min(p + 256) + 1).min(b.len());
                let chunk = b[p..q].to_vec();
                let at = rng.random_range(0..=b.len());
                b.splice(at..at, chunk);
            }
            4 => {
                let q = rng.random_range(p..b.len().min(p + 64) + 1).min(b.len());
                b.drain(p..q);
            }
            _ => {
                let n = rng.random_range(1..16);
                let junk: Vec<u8> = (0..n).map(|_| rng.random()).collect();
                b.splice(p..p, junk);
            }
        }
    }
    b
}

/// Text mutations: numbers replaced by edge values, lines deleted or duplicated, then a few bytes.
fn mutate_text(rng: &mut StdRng, input: &[u8]) -> Vec<u8> {
    let text = String::from_utf8_lossy(input).into_owned();
    let choice = rng.random_range(0..4);
    let out = match choice {
        0 | 1 => {
            // Replace the k-th number-like token.
            let starts: Vec<usize> = text
                .char_indices()
                .filter(|(i, c)| {
                    (c.is_ascii_digit() || *c == '-')
                        && !text[..*i].chars().last().is_some_and(|p| p.is_ascii_alphanumeric() || p == '.' || p == '_')
                })
                .map(|(i, _)| i)
                .collect();
            if starts.is_empty() {
                text.clone()
            } else {
                let s = *pick(rng, &starts);
                let e = text[s..]
                    .char_indices()
                    .skip(1)
                    .find(|(_, c)| !(c.is_ascii_digit() || matches!(c, '.' | 'e' | 'E' | '-' | '+')))
                    .map_or(text.len(), |(i, _)| s + i);
                format!("{}{}{}", &text[..s], pick(rng, EDGE_NUMBERS), &text[e..])
            }
        }
        2 => {
            let mut lines: Vec<&str> = text.lines().collect();
            if !lines.is_empty() {
                let k = rng.random_range(0..lines.len());
                if rng.random::<bool>() {
                    lines.remove(k);
                } else {
                    let l = lines[k];
                    lines.insert(k, l);
                }
            }
            lines.join("\n")
        }
        _ => return mutate_bytes(rng, input),
    };
    if rng.random_range(0..4) == 0 { mutate_bytes(rng, out.as_bytes()) } else { out.into_bytes() }
}

/// A random node of a JSON tree.
fn random_node<'a>(rng: &mut StdRng, v: &'a mut Value) -> &'a mut Value {
    // Walk immutably to choose a JSON pointer, then take that node mutably.
    let mut pointer = String::new();
    let mut node: &Value = v;
    for _ in 0..rng.random_range(0..8) {
        let (step, next) = match node {
            Value::Array(a) if !a.is_empty() => {
                let k = rng.random_range(0..a.len());
                (k.to_string(), &a[k])
            }
            Value::Object(o) if !o.is_empty() => {
                let (k, n) = o.iter().nth(rng.random_range(0..o.len())).expect("in range");
                (k.replace('~', "~0").replace('/', "~1"), n)
            }
            _ => break,
        };
        pointer.push('/');
        pointer.push_str(&step);
        node = next;
    }
    v.pointer_mut(&pointer).expect("the pointer was just walked")
}

/// JSON-tree mutations; falls back to text mutations for input that is not JSON.
fn mutate_json(rng: &mut StdRng, input: &[u8]) -> Vec<u8> {
    let Ok(mut v) = serde_json::from_slice::<Value>(input) else { return mutate_text(rng, input) };
    for _ in 0..rng.random_range(1..=3) {
        let node = random_node(rng, &mut v);
        *node = match rng.random_range(0..12) {
            0 => Value::Null,
            1 => Value::Bool(rng.random()),
            2 => serde_json::json!(*pick(rng, &[1e308, -1e308, 0.0, -0.0, 5e-324, 1e20, -1.0, 4294967296.0])),
            3 => serde_json::json!(*pick(rng, &[u64::MAX, i64::MIN as u64, 0, 1 << 40])),
            4 => Value::String(pick(rng, &["NaN", "inf", "", "../../etc/passwd", "episode_0000.json"]).to_string()),
            5 => Value::Array(Vec::new()),
            6 => Value::Object(Default::default()),
            7 => {
                // Deep nesting.
                let mut n = Value::Null;
                for _ in 0..rng.random_range(10..300) {
                    n = Value::Array(vec![n]);
                }
                n
            }
            8 => match node.clone() {
                Value::Array(a) if !a.is_empty() => {
                    // Many copies of one element (as many as fit under the input cap).
                    let e = a[0].clone();
                    let size = serde_json::to_vec(&e).map_or(MAX_INPUT, |b| b.len().max(1));
                    let most = (MAX_INPUT / size).clamp(2, 2000);
                    Value::Array(vec![e; rng.random_range(2..=most)])
                }
                other => other,
            },
            9 => match node.clone() {
                Value::Object(mut o) if !o.is_empty() => {
                    let k = o.keys().nth(rng.random_range(0..o.len())).expect("in range").clone();
                    o.remove(&k);
                    Value::Object(o)
                }
                other => other,
            },
            10 => match node.clone() {
                Value::Object(mut o) => {
                    o.insert("unexpected_field".into(), Value::Bool(true));
                    Value::Object(o)
                }
                other => other,
            },
            _ => Value::String("x".repeat(rng.random_range(1..100_000))),
        };
    }
    // Copies of copies grow without bound: serialise only up to the input cap.
    let mut out = Limited(Vec::new());
    if serde_json::to_writer(&mut out, &v).is_err() {
        return mutate_bytes(rng, input);
    }
    let bytes = out.0;
    if rng.random_range(0..8) == 0 { mutate_bytes(rng, &bytes) } else { bytes }
}

/// A writer that fails past [`MAX_INPUT`] bytes.
struct Limited(Vec<u8>);

impl std::io::Write for Limited {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.0.len() + buf.len() > MAX_INPUT {
            return Err(std::io::Error::other("over the input cap"));
        }
        self.0.extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Demonstration mutations: JSON mutations, half of them with the hash made to match again, so
/// the value checks behind the hash are reached.
fn mutate_demo(rng: &mut StdRng, input: &[u8]) -> Vec<u8> {
    let bytes = mutate_json(rng, input);
    if rng.random::<bool>()
        && let Ok(d) = serde_json::from_slice::<virl_env::demos::Demonstration>(&bytes)
        && let Ok(mut v) = serde_json::from_slice::<Value>(&bytes)
    {
        v["hash"] = Value::String(d.expected_hash());
        return serde_json::to_vec(&v).expect("a JSON value serialises");
    }
    bytes
}

/// RRD mutations: byte mutations, and forged lengths in message headers.
fn mutate_rrd(rng: &mut StdRng, input: &[u8]) -> Vec<u8> {
    let mut b = input.to_vec();
    if rng.random::<bool>() || b.len() < 64 {
        return mutate_bytes(rng, &b);
    }
    // Walk to a random message header and forge its length or kind.
    let mut offsets = Vec::new();
    let mut o = 12usize;
    while o + 16 <= b.len() && offsets.len() < 4096 {
        offsets.push(o);
        let n = u64::from_le_bytes(b[o + 8..o + 16].try_into().expect("8 bytes")) as usize;
        let kind = u64::from_le_bytes(b[o..o + 8].try_into().expect("8 bytes"));
        if kind == 0 || n > b.len() {
            break;
        }
        o += 16 + n;
    }
    let at = *pick(rng, &offsets);
    let value: u64 = match rng.random_range(0..4) {
        0 => rng.random(),
        1 => u64::MAX,
        2 => (b.len() as u64).saturating_sub(at as u64),
        _ => rng.random_range(0..1 << 20),
    };
    let field = if rng.random_range(0..4) == 0 { at } else { at + 8 };
    b[field..field + 8].copy_from_slice(&value.to_le_bytes());
    b
}

struct Target {
    name: &'static str,
    seeds: Vec<Vec<u8>>,
    mutate: fn(&mut StdRng, &[u8]) -> Vec<u8>,
    /// Runs the input (written to `file`); an error message must name `file`.
    run: fn(&Path, &[u8]) -> Result<(), String>,
    file_name: &'static str,
}

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(rel)
}

fn corpus(target: &str) -> Vec<Vec<u8>> {
    let dir = repo(&format!("tests/fuzz/corpus/{target}"));
    let mut files: Vec<PathBuf> =
        std::fs::read_dir(&dir).map(|d| d.flatten().map(|e| e.path()).collect()).unwrap_or_default();
    files.sort();
    files.iter().map(|p| std::fs::read(p).expect("corpus file")).collect()
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).expect("temp file");
    p
}

fn demo_seed() -> (Vec<u8>, virl_env::demos::Demonstration) {
    let mut spec = virl_scenes::SceneSpec::defaults(virl_scenes::SceneKind::Onion);
    spec.apply_override("objects.count=1").unwrap();
    let d = virl_env::demos::record_episode(
        &spec,
        &virl_env::expert::subjects()[0],
        3,
        &virl_env::perception::NoiseModel::default(),
        40,
    )
    .unwrap();
    (serde_json::to_vec(&d).unwrap(), d)
}

fn keypoints_seed(d: &virl_env::demos::Demonstration) -> Vec<u8> {
    use virl_env::demos::{ImportedFrame, ImportedObject, ImportedPoint, ImportedRecording};
    let point = |r: &virl_env::demos::DetectionRecord| {
        r.uvz.map(|[u, v, depth]| ImportedPoint { u, v, depth, confidence: r.confidence })
    };
    let rec = ImportedRecording {
        format: "virl-keypoints".into(),
        version: 1,
        task: d.task.clone(),
        intrinsics: d.intrinsics,
        camera_translation: d.camera_translation,
        camera_rotation_xyzw: d.camera_rotation_xyzw,
        frames: d
            .steps
            .iter()
            .map(|s| ImportedFrame {
                t: s.t,
                keypoints: s.keypoints_detected.clone().map(|k| point(&k)),
                objects: s
                    .objects
                    .iter()
                    .filter_map(|o| {
                        point(&o.detection).map(|p| ImportedObject {
                            name: o.name.clone(),
                            point: p,
                            label: o.label,
                            dealt_with: false,
                        })
                    })
                    .collect(),
            })
            .collect(),
    };
    serde_json::to_vec(&rec).unwrap()
}

fn rrd_seed(dir: &Path) -> Vec<u8> {
    use virl_scenes::{EffectorMode, Scene, SceneKind, SceneSpec};
    let scene = Scene::new(&SceneSpec::defaults(SceneKind::Pour), 0, EffectorMode::Hand).unwrap();
    let path = dir.join("seed.rrd");
    let mut rec = virl_agents::record::SceneRecorder::create(&path, &scene, virl_env::fsio::Existing::Replace).unwrap();
    rec.log(&scene).unwrap();
    rec.finish().unwrap();
    std::fs::read(&path).unwrap()
}

fn target(name: &str, dir: &Path) -> Target {
    let text = |p: &str| std::fs::read(repo(p)).expect("shipped file");
    let demo = || demo_seed();
    let all = vec![
        Target {
            name: "urdf",
            seeds: vec![
                text("robots/urdf/sawyer.urdf"),
                text("robots/urdf/lbr_iisy.urdf"),
                text("robots/urdf/human_arm.urdf"),
            ],
            mutate: mutate_text,
            run: |file, _| {
                let robot = virl_robots::Robot::from_file(file).map_err(|e| e.to_string())?;
                let q = vec![0.0; robot.dof()];
                robot.link_poses(&q).map_err(|e| e.to_string())?;
                let _ = robot.to_urdf_rs();
                Ok(())
            },
            file_name: "fuzz.urdf",
        },
        Target {
            name: "spec",
            seeds: vec![text("scenes/specs/onion.toml"), text("scenes/specs/pour.toml")],
            mutate: mutate_text,
            run: |file, bytes| {
                let kind = if String::from_utf8_lossy(bytes).contains("conveyor") {
                    virl_scenes::SceneKind::Onion
                } else {
                    virl_scenes::SceneKind::Pour
                };
                let mut spec = virl_scenes::SceneSpec::defaults(kind);
                spec.apply_file(file).map_err(|e| e.to_string())?;
                // A spec that validates builds a scene, or says why not (naming the key).
                let mut scene = virl_scenes::Scene::new(&spec, 0, virl_scenes::EffectorMode::Hand)
                    .map_err(|e| format!("{}: {e}", file.display()))?;
                scene.run_for(0.05).map_err(|e| format!("{}: {e}", file.display()))?;
                Ok(())
            },
            file_name: "fuzz.toml",
        },
        Target {
            name: "demo",
            seeds: if name == "demo" { vec![demo().0] } else { Vec::new() },
            mutate: mutate_demo,
            run: |file, _| {
                virl_env::demos::read_demo(file).map_err(|e| e.to_string())?;
                Ok(())
            },
            file_name: "episode_0000.json",
        },
        Target {
            name: "keypoints",
            seeds: if name == "keypoints" { vec![keypoints_seed(&demo().1)] } else { Vec::new() },
            mutate: mutate_json,
            run: |file, _| {
                virl_env::demos::import_recording(file).map_err(|e| e.to_string())?;
                // What the importer accepts, the folder writer must write and validate.
                let out = file.with_file_name("imported");
                let _ = std::fs::remove_dir_all(&out);
                virl_env::demos::import_to_dir(file, &out, virl_env::fsio::Existing::Refuse)
                    .map_err(|e| format!("BUG: accepted by the importer but not written: {e} ({})", file.display()))?;
                Ok(())
            },
            file_name: "fuzz_keypoints.json",
        },
        Target {
            name: "problem",
            seeds: vec![text("agents/data/ompl_problem.json")],
            mutate: mutate_json,
            run: |file, _| {
                use virl_agents::planning::{PlannerConfig, chain::ChainProblemSpec, rrt_connect};
                let (spec, checker) = ChainProblemSpec::from_file(file).map_err(|e| e.to_string())?;
                if let Some(q) = spec.queries.first() {
                    let cfg = PlannerConfig {
                        time_limit: Duration::from_millis(20),
                        max_iterations: 2000,
                        ..PlannerConfig::default()
                    };
                    let _ = rrt_connect(&checker.space, &checker, &q.start, &q.goal, &cfg);
                }
                Ok(())
            },
            file_name: "fuzz_problem.json",
        },
        Target {
            name: "rrd",
            seeds: if name == "rrd" { vec![rrd_seed(dir)] } else { Vec::new() },
            mutate: mutate_rrd,
            run: |file, _| {
                virl_agents::inspect::inspect_rrd(file).map_err(|e| e.to_string())?;
                Ok(())
            },
            file_name: "fuzz.rrd",
        },
    ];
    all.into_iter().find(|t| t.name == name).expect("a known target")
}

#[derive(Default, Debug)]
struct Counts {
    cases: usize,
    accepted: usize,
    rejected: usize,
    failures: Vec<String>,
    slowest: Duration,
}

fn run_case(t: &Target, dir: &Path, input: &[u8], counts: &mut Counts) {
    let file = write(dir, t.file_name, input);
    let start = Instant::now();
    let result = std::panic::catch_unwind(AssertUnwindSafe(|| (t.run)(&file, input)));
    let took = start.elapsed();
    counts.cases += 1;
    counts.slowest = counts.slowest.max(took);
    let problem = match result {
        Ok(Ok(())) => {
            counts.accepted += 1;
            None
        }
        Ok(Err(msg)) => {
            counts.rejected += 1;
            (!msg.contains(t.file_name) || msg.contains("BUG")).then(|| format!("error does not say where: {msg}"))
        }
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            Some(format!("panic: {what}"))
        }
    };
    let problem = problem.or_else(|| (took > Duration::from_secs(10)).then(|| format!("took {took:?}")));
    if let Some(p) = problem {
        let crashes = repo("target/fuzz-crashes");
        let _ = std::fs::create_dir_all(&crashes);
        let name = format!("{}-{:016x}", t.name, fnv(input));
        let _ = std::fs::write(crashes.join(&name), input);
        counts.failures.push(format!("{name}: {p}"));
    }
}

fn fnv(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ *b as u64).wrapping_mul(0x0100_0000_01b3))
}

/// The targets.
pub const TARGETS: [&str; 6] = ["urdf", "spec", "demo", "keypoints", "problem", "rrd"];

/// Runs one target: its seeds, its corpus, then mutations until `cases` or `budget` is spent.
pub fn fuzz(name: &str, cases: usize, budget: Duration, seed: u64, track: bool) {
    let dir = tempfile::tempdir().unwrap();
    // Panics are caught and counted; keep their messages off the output.
    std::panic::set_hook(Box::new(|_| {}));
    let t = target(name, dir.path());
    let mut counts = Counts::default();
    let mut rng = StdRng::seed_from_u64(seed ^ fnv(t.name.as_bytes()));
    let mut pool: Vec<Vec<u8>> = t.seeds.clone();
    pool.extend(corpus(t.name));
    for input in pool.clone() {
        run_case(&t, dir.path(), &input, &mut counts);
    }
    let start = Instant::now();
    let mut n = 0;
    // The case being run, on disk, so a run that dies (an abort, the OOM killer) names it.
    let current = repo(&format!("target/fuzz-current-{name}"));
    if track {
        let _ = std::fs::create_dir_all(repo("target"));
    }
    while n < cases && start.elapsed() < budget {
        let base = pool[rng.random_range(0..pool.len())].clone();
        let input = (t.mutate)(&mut rng, &base);
        // Mutations compound (an array copied 2000 times, twice, is four million elements):
        // inputs stay within what the formats' readers allow.
        if input.len() > MAX_INPUT {
            continue;
        }
        if track {
            let _ = std::fs::write(&current, &input);
        }
        run_case(&t, dir.path(), &input, &mut counts);
        // Mutations of mutations reach further; keep a few small ones.
        if pool.len() < 64 && input.len() < MAX_INPUT / 16 && rng.random_range(0..8) == 0 {
            pool.push(input);
        }
        n += 1;
    }
    let _ = std::fs::remove_file(&current);
    println!(
        "fuzz {:<10} {:>8} cases ({} accepted, {} rejected) in {:.1} s, slowest {:?}, {} failures",
        t.name,
        counts.cases,
        counts.accepted,
        counts.rejected,
        start.elapsed().as_secs_f64(),
        counts.slowest,
        counts.failures.len()
    );
    let f = &counts.failures;
    assert!(f.is_empty(), "{name}: {} failures (inputs in target/fuzz-crashes):\n{}", f.len(), f.join("\n"));
}
