//! `virl._virl`: the virl gym's environments for Python. The Python package (`python/virl`)
//! wraps these in Gymnasium's classes; every physics step, rule and reward runs here, in
//! `virl_env`.
//!
//! - `Env(task, mode, settings, horizon, early_termination, arm_settle)`: one environment
//!   (`onion` or `pour` in `hand` or `arm` mode, or `pendulum`; `arm_settle`, arm mode only, is
//!   `TaskConfig::arm_settle`). `step` releases the GIL while it simulates.
//! - `VecEnv(…, num_envs, threads)`: `num_envs` copies stepped together by
//!   `virl_env::vector::VecEnv` (Gymnasium's next-step autoreset, copy `i` seeded `seed + i`),
//!   over `threads` threads, without the GIL.
//!
//! Every error is a Python `ValueError` (bad settings, bad actions, a step after the episode
//! ended) carrying the Rust error's message; nothing panics across the boundary.

use std::collections::BTreeMap;
use std::sync::{Mutex, MutexGuard};

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyList, PyString};
use serde_json::Value;
use virl_env::pendulum::Pendulum;
use virl_env::vector::VecEnv as RustVecEnv;
use virl_env::{BoxSpace, Env as _, EnvError, ResetInfo, Step, TaskConfig, TaskEnv};
use virl_scenes::{EffectorMode, SceneKind, SceneSpec};

/// The tasks, as Python names them.
const TASKS: &str = "onion, pour, pendulum";
/// The modes of the manipulation tasks.
const MODES: &str = "hand, arm";

/// Either kind of environment, behind one `Env` implementation.
enum AnyEnv {
    Task(Box<TaskEnv>),
    Pendulum(Box<Pendulum>),
}

impl AnyEnv {
    fn inner(&self) -> &dyn virl_env::Env {
        match self {
            AnyEnv::Task(e) => e.as_ref(),
            AnyEnv::Pendulum(e) => e.as_ref(),
        }
    }

    fn inner_mut(&mut self) -> &mut dyn virl_env::Env {
        match self {
            AnyEnv::Task(e) => e.as_mut(),
            AnyEnv::Pendulum(e) => e.as_mut(),
        }
    }

    /// Ground-truth success of the episode so far (Pendulum has none: false).
    fn success(&self) -> bool {
        match self {
            AnyEnv::Task(e) => e.success(),
            AnyEnv::Pendulum(_) => false,
        }
    }
}

impl virl_env::Env for AnyEnv {
    fn observation_space(&self) -> &BoxSpace {
        self.inner().observation_space()
    }
    fn action_space(&self) -> &BoxSpace {
        self.inner().action_space()
    }
    fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f64>, ResetInfo), EnvError> {
        self.inner_mut().reset(seed)
    }
    fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        self.inner_mut().step(action)
    }
    fn state_hash(&self) -> Option<u64> {
        self.inner().state_hash()
    }
    fn name(&self) -> String {
        self.inner().name()
    }
    fn horizon(&self) -> Option<usize> {
        self.inner().horizon()
    }
}

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// Builds an environment from the Python arguments, with errors that name the argument.
fn build(
    task: &str,
    mode: &str,
    settings: &BTreeMap<String, f64>,
    horizon: Option<usize>,
    early_termination: bool,
    arm_settle: usize,
) -> PyResult<AnyEnv> {
    let kind = match task {
        "onion" => SceneKind::Onion,
        "pour" => SceneKind::Pour,
        "pendulum" => {
            if !settings.is_empty() {
                let keys: Vec<&str> = settings.keys().map(String::as_str).collect();
                return Err(value_error(format!("task 'pendulum' has no scene settings (got {})", keys.join(", "))));
            }
            if horizon.is_some_and(|h| h != 200) || early_termination || arm_settle != 0 {
                return Err(value_error(
                    "task 'pendulum' has Gymnasium's fixed 200-step limit and no arm: horizon, early_termination and arm_settle do not apply",
                ));
            }
            return Ok(AnyEnv::Pendulum(Box::new(Pendulum::new())));
        }
        other => return Err(value_error(format!("unknown task '{other}' (tasks: {TASKS})"))),
    };
    let mode = match mode {
        "hand" => EffectorMode::Hand,
        "arm" => EffectorMode::Arm,
        other => return Err(value_error(format!("unknown mode '{other}' (modes: {MODES})"))),
    };
    let mut spec = SceneSpec::defaults(kind);
    for (key, value) in settings {
        spec.set(key, *value, "the settings passed from Python").map_err(value_error)?;
    }
    if arm_settle != 0 && mode != EffectorMode::Arm {
        return Err(value_error(format!(
            "arm_settle {arm_settle}: applies to mode 'arm' only (the hand goes where it is sent)"
        )));
    }
    let mut config = TaskConfig { early_termination, arm_settle, ..TaskConfig::default() };
    if let Some(h) = horizon {
        if h == 0 || h > 1_000_000 {
            return Err(value_error(format!("horizon {h} is out of range (1 to 1000000 steps)")));
        }
        config.horizon = h;
    }
    Ok(AnyEnv::Task(Box::new(TaskEnv::new(spec, mode, config).map_err(value_error)?)))
}

/// A JSON value as a Python object (numbers keep their integer or float type; `u64` hashes
/// stay exact).
fn to_py(py: Python<'_>, value: &Value) -> PyResult<Py<PyAny>> {
    Ok(match value {
        Value::Null => py.None(),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any().unbind(),
        Value::Number(n) => {
            if let Some(u) = n.as_u64() {
                u.into_pyobject(py)?.into_any().unbind()
            } else if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any().unbind()
            } else {
                n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any().unbind()
            }
        }
        Value::String(s) => PyString::new(py, s).into_any().unbind(),
        Value::Array(items) => {
            let items = items.iter().map(|v| to_py(py, v)).collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any().unbind()
        }
        Value::Object(map) => {
            let d = PyDict::new(py);
            for (k, v) in map {
                d.set_item(k, to_py(py, v)?)?;
            }
            d.into_any().unbind()
        }
    })
}

fn info_dict(py: Python<'_>, info: &impl serde::Serialize) -> PyResult<Py<PyAny>> {
    to_py(py, &serde_json::to_value(info).map_err(value_error)?)
}

fn space_tuple(space: &BoxSpace) -> (Vec<f64>, Vec<f64>, Vec<String>) {
    (space.low.clone(), space.high.clone(), space.names.clone())
}

/// What a step returns to Python: `(obs, reward, terminated, truncated, info)`.
type StepOut<'py> = (Bound<'py, PyArray1<f64>>, f64, bool, bool, Py<PyAny>);

/// What a vector reset returns to Python: `(obs, state_hash)`.
type VecResetOut<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<u64>>);

/// One environment.
#[pyclass(module = "virl._virl", name = "Env")]
struct PyEnv {
    env: Mutex<AnyEnv>,
}

impl PyEnv {
    fn lock(&self) -> PyResult<MutexGuard<'_, AnyEnv>> {
        self.env.lock().map_err(|_| value_error("the environment was poisoned by an earlier failure"))
    }
}

#[pymethods]
impl PyEnv {
    #[new]
    #[pyo3(signature = (task, mode = "hand", settings = None, horizon = None, early_termination = false, arm_settle = 0))]
    fn new(
        task: &str,
        mode: &str,
        settings: Option<BTreeMap<String, f64>>,
        horizon: Option<usize>,
        early_termination: bool,
        arm_settle: usize,
    ) -> PyResult<PyEnv> {
        let env = build(task, mode, &settings.unwrap_or_default(), horizon, early_termination, arm_settle)?;
        Ok(PyEnv { env: Mutex::new(env) })
    }

    /// `(low, high, names)` of the observation space.
    fn observation_space(&self) -> PyResult<(Vec<f64>, Vec<f64>, Vec<String>)> {
        Ok(space_tuple(self.lock()?.observation_space()))
    }

    /// `(low, high, names)` of the action space.
    fn action_space(&self) -> PyResult<(Vec<f64>, Vec<f64>, Vec<String>)> {
        Ok(space_tuple(self.lock()?.action_space()))
    }

    /// The environment's name, e.g. `onion-hand`.
    fn name(&self) -> PyResult<String> {
        Ok(self.lock()?.name())
    }

    /// The fixed horizon, steps.
    fn horizon(&self) -> PyResult<Option<usize>> {
        Ok(self.lock()?.horizon())
    }

    /// Hash of the physical state, once reset.
    fn state_hash(&self) -> PyResult<Option<u64>> {
        Ok(self.lock()?.state_hash())
    }

    /// Starts an episode: `(obs, info)`; `seed=None` continues the episode stream.
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(&self, py: Python<'py>, seed: Option<u64>) -> PyResult<(Bound<'py, PyArray1<f64>>, Py<PyAny>)> {
        let mut env = self.lock()?;
        let e: &mut AnyEnv = &mut env;
        let (obs, info) = py.detach(|| e.reset(seed)).map_err(value_error)?;
        Ok((PyArray1::from_vec(py, obs), info_dict(py, &info)?))
    }

    /// One control step: `(obs, reward, terminated, truncated, info)`.
    fn step<'py>(&self, py: Python<'py>, action: PyReadonlyArray1<'py, f64>) -> PyResult<StepOut<'py>> {
        let action = action.as_array().to_vec();
        let mut env = self.lock()?;
        let e: &mut AnyEnv = &mut env;
        let step = py.detach(|| e.step(&action)).map_err(value_error)?;
        let info = info_dict(py, &step.info)?;
        Ok((PyArray1::from_vec(py, step.obs), step.reward, step.terminated, step.truncated, info))
    }
}

/// What a vector step returns to Python.
type VecStepOut<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<u64>>,
    Bound<'py, PyArray1<bool>>,
);

/// N copies of an environment, stepped together in Rust.
#[pyclass(module = "virl._virl", name = "VecEnv")]
struct PyVecEnv {
    envs: Mutex<RustVecEnv<AnyEnv>>,
    dims: (usize, usize),
}

impl PyVecEnv {
    fn lock(&self) -> PyResult<MutexGuard<'_, RustVecEnv<AnyEnv>>> {
        self.envs.lock().map_err(|_| value_error("the environments were poisoned by an earlier failure"))
    }
}

fn hashes_and_success(envs: &RustVecEnv<AnyEnv>) -> (Vec<u64>, Vec<bool>) {
    envs.envs().iter().map(|e| (e.state_hash().unwrap_or(0), e.success())).unzip()
}

fn rows(py: Python<'_>, rows: Vec<Vec<f64>>, width: usize) -> PyResult<Bound<'_, PyArray2<f64>>> {
    let n = rows.len();
    let flat: Vec<f64> = rows.into_iter().flatten().collect();
    PyArray1::from_vec(py, flat).reshape([n, width])
}

#[pymethods]
impl PyVecEnv {
    #[new]
    #[pyo3(signature = (task, num_envs, mode = "hand", settings = None, horizon = None, early_termination = false, threads = 1, arm_settle = 0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        task: &str,
        num_envs: usize,
        mode: &str,
        settings: Option<BTreeMap<String, f64>>,
        horizon: Option<usize>,
        early_termination: bool,
        threads: usize,
        arm_settle: usize,
    ) -> PyResult<PyVecEnv> {
        if num_envs == 0 || num_envs > 4096 {
            return Err(value_error(format!("num_envs {num_envs} is out of range (1 to 4096)")));
        }
        if threads == 0 || threads > 256 {
            return Err(value_error(format!("threads {threads} is out of range (1 to 256)")));
        }
        let settings = settings.unwrap_or_default();
        let envs = (0..num_envs)
            .map(|_| build(task, mode, &settings, horizon, early_termination, arm_settle))
            .collect::<PyResult<Vec<_>>>()?;
        let dims = (envs[0].observation_space().dim(), envs[0].action_space().dim());
        Ok(PyVecEnv { envs: Mutex::new(RustVecEnv::new(envs, threads)), dims })
    }

    /// Number of copies.
    fn num_envs(&self) -> PyResult<usize> {
        Ok(self.lock()?.len())
    }

    /// `(low, high, names)` of one copy's observation space.
    fn observation_space(&self) -> PyResult<(Vec<f64>, Vec<f64>, Vec<String>)> {
        Ok(space_tuple(self.lock()?.envs()[0].observation_space()))
    }

    /// `(low, high, names)` of one copy's action space.
    fn action_space(&self) -> PyResult<(Vec<f64>, Vec<f64>, Vec<String>)> {
        Ok(space_tuple(self.lock()?.envs()[0].action_space()))
    }

    /// Resets every copy (copy `i` with `seed + i`): `(obs, state_hash)`.
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(&self, py: Python<'py>, seed: Option<u64>) -> PyResult<VecResetOut<'py>> {
        let mut envs = self.lock()?;
        let v: &mut RustVecEnv<AnyEnv> = &mut envs;
        let obs = py.detach(|| v.reset(seed)).map_err(value_error)?;
        let (hashes, _) = hashes_and_success(&envs);
        Ok((rows(py, obs, self.dims.0)?, PyArray1::from_vec(py, hashes)))
    }

    /// Steps every copy: `(obs, rewards, terminated, truncated, autoreset, state_hash, success)`.
    fn step<'py>(&self, py: Python<'py>, actions: PyReadonlyArray2<'py, f64>) -> PyResult<VecStepOut<'py>> {
        let a = actions.as_array();
        let (n, width) = (a.nrows(), a.ncols());
        let mut envs = self.lock()?;
        if n != envs.len() || width != self.dims.1 {
            return Err(value_error(format!(
                "actions have shape ({n}, {width}); expected ({}, {})",
                envs.len(),
                self.dims.1
            )));
        }
        let actions: Vec<Vec<f64>> = a.rows().into_iter().map(|r| r.to_vec()).collect();
        let v: &mut RustVecEnv<AnyEnv> = &mut envs;
        let steps = py.detach(|| v.step(&actions)).map_err(value_error)?;
        let (hashes, success) = hashes_and_success(&envs);
        let mut obs = Vec::with_capacity(n);
        let (mut rew, mut term, mut trunc, mut auto) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for s in steps {
            obs.push(s.obs);
            rew.push(s.reward);
            term.push(s.terminated);
            trunc.push(s.truncated);
            auto.push(s.autoreset);
        }
        Ok((
            rows(py, obs, self.dims.0)?,
            PyArray1::from_vec(py, rew),
            PyArray1::from_vec(py, term),
            PyArray1::from_vec(py, trunc),
            PyArray1::from_vec(py, auto),
            PyArray1::from_vec(py, hashes),
            PyArray1::from_vec(py, success),
        ))
    }
}

/// Steps one environment in Rust through the given actions (`(steps, action dim)`), from
/// `reset(seed)`, resetting (`reset(None)`) at each episode's end; returns `(seconds, last
/// state hash)`: the Rust side of the Python throughput benchmark, on the same actions, in the
/// same process.
#[pyfunction]
#[pyo3(signature = (task, actions, mode = "hand", seed = 0))]
fn bench_rust_steps(
    py: Python<'_>,
    task: &str,
    actions: PyReadonlyArray2<'_, f64>,
    mode: &str,
    seed: u64,
) -> PyResult<(f64, u64)> {
    let mut env = build(task, mode, &BTreeMap::new(), None, false, 0)?;
    let actions: Vec<Vec<f64>> = actions.as_array().rows().into_iter().map(|r| r.to_vec()).collect();
    py.detach(|| {
        env.reset(Some(seed))?;
        let start = std::time::Instant::now();
        for a in &actions {
            let s = env.step(a)?;
            if s.terminated || s.truncated {
                env.reset(None)?;
            }
        }
        Ok::<_, EnvError>((start.elapsed().as_secs_f64(), env.state_hash().unwrap_or(0)))
    })
    .map_err(value_error)
}

/// Steps `num_envs` copies together in Rust (`virl_env::vector::VecEnv` on `threads` threads)
/// through the given actions (`(rounds, num_envs, action dim)`), from `reset(seed)`; returns
/// `(seconds, each copy's last state hash)`: the Rust side of the vector benchmark.
#[pyfunction]
#[pyo3(signature = (task, actions, mode = "hand", threads = 1, seed = 0))]
fn bench_rust_vector_steps(
    py: Python<'_>,
    task: &str,
    actions: numpy::PyReadonlyArray3<'_, f64>,
    mode: &str,
    threads: usize,
    seed: u64,
) -> PyResult<(f64, Vec<u64>)> {
    let a = actions.as_array();
    let num_envs = a.shape()[1];
    if num_envs == 0 || num_envs > 4096 || threads == 0 || threads > 256 {
        return Err(value_error(format!("num_envs {num_envs} or threads {threads} is out of range")));
    }
    let rounds: Vec<Vec<Vec<f64>>> =
        a.outer_iter().map(|round| round.rows().into_iter().map(|r| r.to_vec()).collect()).collect();
    let envs =
        (0..num_envs).map(|_| build(task, mode, &BTreeMap::new(), None, false, 0)).collect::<PyResult<Vec<_>>>()?;
    let mut vec = RustVecEnv::new(envs, threads);
    py.detach(|| {
        vec.reset(Some(seed))?;
        let start = std::time::Instant::now();
        for round in &rounds {
            vec.step(round)?;
        }
        let seconds = start.elapsed().as_secs_f64();
        Ok::<_, virl_env::vector::VecEnvError>((
            seconds,
            vec.envs().iter().map(|e| e.state_hash().unwrap_or(0)).collect(),
        ))
    })
    .map_err(value_error)
}

/// One contiguous run of steps with a perceived state and action.
struct Segment {
    file: String,
    start: usize,
    obs: Vec<Vec<f64>>,
    acts: Vec<[f64; 3]>,
}

/// The perceived state as the environment's 12-number observation (`fill` is not perceived:
/// 0).
fn perceived_obs(kind: SceneKind, s: &virl_env::demos::PerceivedState, ee: [f64; 3], offset: [f64; 3]) -> Vec<f64> {
    use nalgebra::Vector3;
    virl_env::Observation {
        ee: Vector3::new(ee[0] + offset[0], ee[1] + offset[1], ee[2] + offset[2]),
        object: s.object.map(|o| Vector3::new(o[0], o[1], o[2])),
        label: virl_env::Label::from_code(kind, s.label),
        held: s.held.unwrap_or(false),
        fill: 0.0,
    }
    .to_vec()
}

/// Records every simulated episode of a demonstration folder again and compares it with its
/// file, bit for bit (`virl_env::demos::reproduce_dir`, as `virl demos --reproduce`): the
/// report as JSON text (`episodes`, `reproduced`, `differences`, `skipped`).
#[pyfunction]
fn reproduce_demos(py: Python<'_>, dir: std::path::PathBuf) -> PyResult<String> {
    py.detach(|| {
        let r = virl_env::demos::reproduce_dir(&dir, |_, _| {}).map_err(|e| e.to_string())?;
        serde_json::to_string(&r).map_err(|e| e.to_string())
    })
    .map_err(pyo3::exceptions::PyValueError::new_err)
}

/// Reads and validates a demonstration folder and returns its perceived (state, action)
/// trajectories in the environment's observation layout: `(task, ee_offset, [(file, start,
/// obs (n + 1, 12), acts (n, 3))])`. A trajectory is a run of steps that each have a perceived
/// end effector and action (the whole episode once the folder is filled); with `calibrate`
/// the hand is moved to the grasp point by `virl_env::demos::grasp_offset_of`.
#[pyfunction]
#[pyo3(signature = (dir, calibrate = true))]
#[allow(clippy::type_complexity)]
fn load_demos<'py>(
    py: Python<'py>,
    dir: std::path::PathBuf,
    calibrate: bool,
) -> PyResult<(String, [f64; 3], Vec<(String, usize, Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>)>)> {
    use virl_env::demos::{grasp_offset_of, read_demo, validate_dir};
    let (task, offset, segments) = py
        .detach(|| -> Result<_, String> {
            let files = validate_dir(&dir).map_err(|e| e.to_string())?.files;
            let demos = files.iter().map(|f| read_demo(f)).collect::<Result<Vec<_>, _>>().map_err(|e| e.to_string())?;
            let Some(first) = demos.first() else {
                return Err(format!("{}: the folder has no episodes", dir.display()));
            };
            let task = first.task.clone();
            let kind = SceneKind::from_name(&task).map_err(|e| e.to_string())?;
            let offset = if calibrate {
                grasp_offset_of(&demos).ok_or_else(|| {
                    format!(
                        "{}: fewer than 20 steps with the grip seen closed and the object in view, too few to calibrate the hand (pass calibrate=False)",
                        dir.display()
                    )
                })?
            } else {
                [0.0; 3]
            };
            let mut segments = Vec::new();
            for (file, demo) in files.iter().zip(&demos) {
                let name = file.file_name().map(|f| f.to_string_lossy().to_string()).unwrap_or_default();
                let mut current: Option<Segment> = None;
                let steps = &demo.steps;
                for (k, step) in steps.iter().enumerate() {
                    let next_ee = steps.get(k + 1).and_then(|n| n.s.ee);
                    match (step.s.ee, step.a, next_ee) {
                        (Some(ee), Some(a), Some(next)) => {
                            let seg = current.get_or_insert_with(|| Segment {
                                file: name.clone(),
                                start: k,
                                obs: vec![perceived_obs(kind, &step.s, ee, offset)],
                                acts: Vec::new(),
                            });
                            seg.acts.push(a);
                            seg.obs.push(perceived_obs(kind, &steps[k + 1].s, next, offset));
                        }
                        _ => segments.extend(current.take()),
                    }
                }
                segments.extend(current.take());
            }
            Ok((task, offset, segments))
        })
        .map_err(value_error)?;
    let dim = virl_env::Observation::DIM;
    let out = segments
        .into_iter()
        .map(|seg| {
            let acts: Vec<Vec<f64>> = seg.acts.iter().map(|a| a.to_vec()).collect();
            Ok((seg.file, seg.start, rows(py, seg.obs, dim)?, rows(py, acts, 3)?))
        })
        .collect::<PyResult<Vec<_>>>()?;
    Ok((task, offset, out))
}

#[pymodule]
fn _virl(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyEnv>()?;
    m.add_class::<PyVecEnv>()?;
    m.add_function(wrap_pyfunction!(bench_rust_steps, m)?)?;
    m.add_function(wrap_pyfunction!(load_demos, m)?)?;
    m.add_function(wrap_pyfunction!(reproduce_demos, m)?)?;
    m.add_function(wrap_pyfunction!(bench_rust_vector_steps, m)?)?;
    m.add("TASKS", TASKS)?;
    Ok(())
}
