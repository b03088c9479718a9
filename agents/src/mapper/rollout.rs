//! Arm rollouts: a policy's end-effector actions executed in arm mode through an arm controller
//! (the mapper or the DLS IK), with the paper's per-object metrics.
//!
//! Per object dealt with (placed, rightly or not), over the steps from the previous object's
//! placement (or the episode's start) to its own: time (s), jerkiness (the paper's: Σ over the
//! 100 ms control steps of Σ over joints of |Δθ|, degrees) and the tool's path length (m). Per
//! controller: their mean and standard deviation, the share of episodes the task succeeds in
//! (every object in its right place; for pouring, also the liquid), and for pouring the mean
//! share of each bottle's liquid that ended in the right container.
//!
//! Also per object: SPARC of the tool's speed and LDLJ of its path (both from the 100 ms samples,
//! so SPARC's spectrum ends at the 5 Hz Nyquist frequency), and the DTW distance between the
//! tool's path and the human's hand path for the same object (the expert in hand mode, the same
//! seed, the same segmentation; objects the human did not get to are left out).
//!
//! The actor ([`Actor`]) is the simulated human expert acting on the arm's state (its Δxyz per
//! step, as it acts on the hand in hand mode): the same action stream for every controller, so
//! the comparison is of the controllers; or a learned policy (behaviour cloning) acting on the
//! environment's observation, its actions clipped to the action bounds by the environment.

use serde::Serialize;
use virl_env::expert::{HumanExpert, subjects};
use virl_env::{ArmController, Env, TaskConfig, TaskEnv};
use virl_scenes::{EffectorMode, SceneSpec};

use super::metrics::{dtw, ldlj, sparc};
use crate::planning::distance;
use crate::{Error, Result};

/// Mean and standard deviation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct MeanStd {
    /// Mean.
    pub mean: f64,
    /// Standard deviation (population).
    pub std: f64,
}

impl MeanStd {
    /// Of a sample (NaN when empty).
    pub fn of(v: &[f64]) -> MeanStd {
        if v.is_empty() {
            return MeanStd { mean: f64::NAN, std: f64::NAN };
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        MeanStd { mean, std: (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt() }
    }
}

/// One controller's results.
#[derive(Clone, Debug, Serialize)]
pub struct ControllerMetrics {
    /// Time per object, s.
    pub time_s: MeanStd,
    /// Jerkiness per object, degrees.
    pub jerkiness_deg: MeanStd,
    /// Tool path length per object, m.
    pub displacement_m: MeanStd,
    /// SPARC of the tool's speed per object (closer to 0 is smoother).
    pub sparc: MeanStd,
    /// LDLJ of the tool's path per object (higher is smoother).
    pub ldlj: MeanStd,
    /// DTW distance per object between the tool's path and the human's hand path for the same
    /// object of the same episode (the expert in hand mode), m.
    pub dtw_m: MeanStd,
    /// Objects dealt with, over all episodes.
    pub objects: usize,
    /// Objects in the scenes, over all episodes.
    pub objects_total: usize,
    /// Objects done right at the end of their episodes, over all episodes: an onion in its right
    /// place, a bottle binned with at least 90 % of its liquid poured right.
    pub objects_right: usize,
    /// Sorting success per object: `objects_right / objects_total`.
    pub sorting_success: f64,
    /// Share of episodes the task succeeded in (every object of the episode done right).
    pub success_rate: f64,
    /// Pouring: mean share of a bottle's liquid in its right container.
    pub liquid_right_fraction: Option<f64>,
    /// Episodes.
    pub episodes: usize,
    /// The human expert's own pace on the same seeds, in hand mode. Not in the controller's
    /// JSON (the same for every controller; `virl rollout --json` gives it once, as `human`).
    #[serde(skip)]
    pub human: HumanPace,
    /// The first episode's joint angles at every control step: (time s, joints rad). Not in the
    /// JSON report (`virl rollout --plot` draws it).
    #[serde(skip)]
    pub first_episode: Vec<(f64, Vec<f64>)>,
}

/// The simulated human doing the task itself (hand mode, the same seeds and segmentation as the
/// arms): what the arms' time and path per object compare with.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct HumanPace {
    /// Time per object, s.
    pub time_s: MeanStd,
    /// Hand path length per object, m.
    pub displacement_m: MeanStd,
    /// Objects the human dealt with, over all episodes.
    pub objects: usize,
}

/// The tool path of each object dealt with in an episode of `env` with the expert acting: the
/// positions from the previous placement (or the start) to the object's own.
fn object_paths(env: &mut TaskEnv, seed: u64) -> Result<Vec<Vec<[f64; 3]>>> {
    env.reset(Some(seed))?;
    let mut expert = HumanExpert::new(subjects()[0].clone());
    let p = |env: &TaskEnv| {
        let v = env.scene().expect("reset").tcp_pose().translation.vector;
        [v.x, v.y, v.z]
    };
    let mut seg = vec![p(env)];
    let (mut out, mut dealt) = (Vec::new(), 0usize);
    loop {
        let (a, _) = expert.act(env);
        let step = env.step(&a)?;
        seg.push(p(env));
        if step.info.dealt_with > dealt {
            for _ in dealt..step.info.dealt_with {
                out.push(seg.clone());
            }
            dealt = step.info.dealt_with;
            seg = vec![p(env)];
        }
        if step.terminated || step.truncated {
            return Ok(out);
        }
    }
}

/// Who acts in a rollout.
pub enum Actor<'a> {
    /// The simulated human expert (subject 1).
    Expert,
    /// A learned policy, on the observation's features (and its previous action if it takes it).
    Policy(&'a (dyn crate::rl::bc::StatePolicy + Send + Sync)),
    /// A learned policy that sees where the tool was sent (the set-point, which the actions
    /// move exactly as they moved the demonstrator's hand), and a held object with it, rather
    /// than where the lagging arm has the tool.
    PolicySent(&'a (dyn crate::rl::bc::StatePolicy + Send + Sync)),
}

/// An observation with the tool (and a held object) moved to the set-point.
fn as_sent(env: &TaskEnv, obs: &[f64]) -> Vec<f64> {
    let mut o = obs.to_vec();
    let Some(scene) = env.scene() else { return o };
    let shift = env.setpoint() - scene.tcp_pose().translation.vector;
    let held = o.get(virl_env::Observation::HELD).is_some_and(|h| *h > 0.5);
    for j in 0..3 {
        o[virl_env::Observation::EE.start + j] += shift[j];
        if held {
            o[virl_env::Observation::OBJ.start + j] += shift[j];
        }
    }
    o
}

/// Runs `episodes` episodes (seeds `seed`, `seed + 1`, …) of the task of `spec` in arm mode
/// with `controller`, the expert acting; `progress(done)` counts episodes.
pub fn rollout(
    spec: &SceneSpec,
    controller: Box<dyn ArmController + Send>,
    episodes: usize,
    seed: u64,
    progress: impl FnMut(usize),
) -> Result<ControllerMetrics> {
    rollout_with(spec, controller, &Actor::Expert, episodes, seed, None, 0, progress)
}

/// [`rollout`], also writing the first episode to the Rerun recording `record` (the scene at
/// every control step, the task's events; replaced if it exists).
pub fn rollout_recorded(
    spec: &SceneSpec,
    controller: Box<dyn ArmController + Send>,
    episodes: usize,
    seed: u64,
    record: Option<&std::path::Path>,
    progress: impl FnMut(usize),
) -> Result<ControllerMetrics> {
    rollout_with(spec, controller, &Actor::Expert, episodes, seed, record.map(|p| (p, None)), 0, progress)
}

/// [`rollout_recorded`] with `actor` acting; the recording's scene placed as `record` says
/// ([`crate::record::SceneRecorder::create_placed`]); each step lasting up to `settle` more
/// control periods while the arm has not finished the motion commanded
/// ([`TaskConfig::arm_settle`]; the metrics count every period).
#[allow(clippy::too_many_arguments)]
pub fn rollout_with(
    spec: &SceneSpec,
    controller: Box<dyn ArmController + Send>,
    actor: &Actor<'_>,
    episodes: usize,
    seed: u64,
    record: Option<(&std::path::Path, Option<&crate::record::Placement>)>,
    settle: usize,
    mut progress: impl FnMut(usize),
) -> Result<ControllerMetrics> {
    if episodes == 0 || episodes > 10_000 {
        return Err(Error::invalid("--episodes", format!("{episodes}: must be in 1..=10000")));
    }
    if settle > 100 {
        return Err(Error::invalid("--arm-settle", format!("{settle}: must be at most 100 control periods")));
    }
    let config = TaskConfig { early_termination: true, ..TaskConfig::default() };
    let arm_config = TaskConfig { arm_settle: settle, ..config.clone() };
    let mut hand = TaskEnv::new(spec.clone(), EffectorMode::Hand, config.clone())?;
    let dt = config.control_period;
    let mut env = TaskEnv::new(spec.clone(), EffectorMode::Arm, arm_config)?.with_controller(controller);
    let (mut times, mut jerks, mut paths) = (vec![], vec![], vec![]);
    let (mut sparcs, mut ldljs, mut dtws) = (vec![], vec![], vec![]);
    let (mut objects, mut total, mut right, mut successes) = (0usize, 0usize, 0usize, 0usize);
    let mut liquid = vec![];
    let mut first = Vec::new();
    let (mut human_times, mut human_paths) = (vec![], vec![]);
    for e in 0..episodes {
        let human = object_paths(&mut hand, seed + e as u64)?;
        for h in &human {
            human_times.push((h.len() - 1) as f64 * dt);
            human_paths.push(h.windows(2).map(|w| distance(&w[0], &w[1])).sum());
        }
        let (mut obs, _) = env.reset(Some(seed + e as u64))?;
        let mut previous = [0.0; 3];
        let mut recorder = match record {
            Some((path, placement)) if e == 0 => Some(crate::record::SceneRecorder::create_placed(
                path,
                env.scene().expect("reset"),
                virl_env::fsio::Existing::Replace,
                placement,
            )?),
            _ => None,
        };
        let mut expert = HumanExpert::new(subjects()[0].clone());
        let scene = env.scene().expect("reset");
        let mut last_q = scene.arm_joints().unwrap_or_default();
        let mut last_p = scene.tcp_pose().translation.vector;
        let (mut t, mut jerk, mut path) = (0.0, 0.0, 0.0);
        let mut seg = vec![[last_p.x, last_p.y, last_p.z]];
        let mut dealt = 0usize;
        let mut clock = 0.0;
        if e == 0 {
            first.push((0.0, last_q.clone()));
        }
        loop {
            if virl_env::fsio::interrupted() {
                return Err(Error::invalid("rollout", "interrupted"));
            }
            let a = match actor {
                Actor::Expert => expert.act(&env).0,
                Actor::Policy(p) | Actor::PolicySent(p) => {
                    let seen = if matches!(actor, Actor::PolicySent(_)) { as_sent(&env, &obs) } else { obs.clone() };
                    let x = p
                        .input_from_obs(&env, &seen, &previous)
                        .ok_or_else(|| Error::invalid("policy", "the observation is not the task's"))?;
                    p.act(&x)
                }
            };
            // What the actor knows of where its motion ends (the expert: its reach's end), for
            // controllers that plan whole motions.
            let goal = match actor {
                Actor::Expert => expert.goal(),
                Actor::Policy(_) | Actor::PolicySent(_) => None,
            };
            env.set_goal(goal);
            // A policy is given its previous action as `bc::previous_action` says (the same with
            // `PolicySent`: moving the tool and a held object together leaves their offset).
            let step = match actor {
                Actor::Expert => env.step(&a)?,
                Actor::Policy(p) | Actor::PolicySent(p) => {
                    let (step, next) = crate::rl::bc::step_acting(&mut env, p.extras(), &obs, &a)?;
                    previous = next;
                    step
                }
            };
            obs = step.obs.clone();
            let scene = env.scene().expect("reset");
            if let Some(r) = recorder.as_mut() {
                r.log(scene)?;
                for ev in &step.info.events {
                    r.event(scene, ev)?;
                }
            }
            // One sample per control period of the step (more than one when it waited for the arm).
            for (q, p) in env.last_step_samples() {
                clock += dt;
                if e == 0 {
                    first.push((clock, q.clone()));
                }
                jerk += q.iter().zip(&last_q).map(|(a, b)| (a - b).abs().to_degrees()).sum::<f64>();
                path += (p - last_p).norm();
                t += dt;
                (last_q, last_p) = (q.clone(), *p);
                seg.push([p.x, p.y, p.z]);
            }
            let p = last_p;
            if step.info.dealt_with > dealt {
                // Objects placed in the same step share its segment.
                let k = (step.info.dealt_with - dealt) as f64;
                let speed: Vec<f64> = seg.windows(2).map(|w| distance(&w[0], &w[1]) / dt).collect();
                let (s, l) = (sparc(&speed, dt), ldlj(&seg, dt));
                for object in dealt..step.info.dealt_with {
                    times.push(t / k);
                    jerks.push(jerk / k);
                    paths.push(path / k);
                    if s.is_finite() {
                        sparcs.push(s);
                    }
                    if l.is_finite() {
                        ldljs.push(l);
                    }
                    if let Some(h) = human.get(object) {
                        dtws.push(dtw(&seg, h));
                    }
                }
                dealt = step.info.dealt_with;
                (t, jerk, path) = (0.0, 0.0, 0.0);
                seg = vec![[p.x, p.y, p.z]];
            }
            if step.terminated || step.truncated {
                objects += dealt;
                total += step.info.objects;
                right += env.objects_right();
                successes += usize::from(step.info.success);
                for (right, _) in &env.progress().poured {
                    if spec.kind == virl_scenes::SceneKind::Pour {
                        liquid.push(*right);
                    }
                }
                break;
            }
        }
        if let Some(r) = recorder.take() {
            r.finish()?;
        }
        progress(e + 1);
    }
    Ok(ControllerMetrics {
        time_s: MeanStd::of(&times),
        jerkiness_deg: MeanStd::of(&jerks),
        displacement_m: MeanStd::of(&paths),
        sparc: MeanStd::of(&sparcs),
        ldlj: MeanStd::of(&ldljs),
        dtw_m: MeanStd::of(&dtws),
        objects,
        objects_total: total,
        objects_right: right,
        sorting_success: right as f64 / total.max(1) as f64,
        success_rate: successes as f64 / episodes as f64,
        liquid_right_fraction: (!liquid.is_empty()).then(|| liquid.iter().sum::<f64>() / liquid.len() as f64),
        episodes,
        human: HumanPace {
            time_s: MeanStd::of(&human_times),
            displacement_m: MeanStd::of(&human_paths),
            objects: human_times.len(),
        },
        first_episode: first,
    })
}
