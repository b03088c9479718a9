//! The learner watching itself: a learned policy acts in hand mode (with exploration noise), the
//! demonstrator's body is put at its hand and filmed by the same camera with the same detector
//! noise as the demonstrations, and each step is recorded with the action the learner itself
//! sent (as `a_star`: the only ground truth here is the learner's own command). A folder in the
//! demonstration format, to fill (`virl infill apply`) and to learn an inverse model of
//! perception from (perceived motion → the action that made it).
//!
//! With `replay`, instead of a policy the hand follows each episode of a demonstration folder
//! along its perceived path in that episode's scene (`virl_agents::rl::replay`, as `virl demos
//! --replay`): the demonstrator's own motion, seen again, with the commands that made it known.
//!
//! `cargo run --release -p virl-agents --example self_observed -- POLICY_DIR OUT_DIR EPISODES SEED NOISE_M [KEY=VALUE,…]`
//! `cargo run --release -p virl-agents --example self_observed -- replay DEMO_DIR OUT_DIR LAMBDA`

use std::path::PathBuf;

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;
use virl_env::demos::{DEMO_HORIZON, Demonstration, Folder, Observer};
use virl_env::{Env, TaskConfig, TaskEnv};

fn episode(
    policy: &(dyn virl_agents::rl::bc::StatePolicy + Send + Sync),
    spec: &virl_scenes::SceneSpec,
    seed: u64,
    noise_m: f64,
) -> anyhow::Result<Demonstration> {
    let subject = virl_env::expert::subjects()[0].clone();
    let config = TaskConfig { horizon: DEMO_HORIZON, early_termination: true, ..TaskConfig::default() };
    let mut env = TaskEnv::new(spec.clone(), virl_scenes::EffectorMode::Hand, config)?;
    let (mut obs, info) = env.reset(Some(seed))?;
    let mut observer = Observer::new(&env, &subject, seed, &virl_env::perception::NoiseModel::default())?;
    let mut rng = StdRng::seed_from_u64(seed ^ 0x5e1f);
    let mut previous = [0.0; 3];
    let mut steps = Vec::new();
    let mut success = false;
    for _ in 0..DEMO_HORIZON {
        let frame = observer.observe(&env);
        let x = policy.input_from_obs(&env, &obs, &previous).ok_or_else(|| anyhow::anyhow!("not the task's"))?;
        let mut a = policy.act(&x);
        if noise_m > 0.0 {
            for v in &mut a {
                // Box–Muller.
                let (u1, u2): (f64, f64) = (rng.random_range(f64::EPSILON..1.0), rng.random_range(0.0..1.0));
                *v += noise_m * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
            }
        }
        let s_star = obs.clone();
        let from = env.setpoint();
        let (step, next) = virl_agents::rl::bc::step_acting(&mut env, policy.extras(), &obs, &a)?;
        let sent = env.setpoint() - from;
        steps.push(frame.into_step(env.scene().expect("reset").time(), None, s_star, [sent.x, sent.y, sent.z]));
        (obs, previous) = (step.obs, next);
        if step.terminated || step.truncated {
            success = step.info.success;
            break;
        }
    }
    Ok(observer.demonstration(&env, &subject, seed, info.episode_seed, Some(success), steps))
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() == 5 && args[1] == "replay" {
        // The library's replay (`virl demos --replay DIR --out OUT --replay-denoise LAMBDA`).
        let s = virl_agents::rl::replay::replay_folder(
            std::path::Path::new(&args[2]),
            &PathBuf::from(&args[3]),
            virl_agents::rl::replay::Along::Denoised { lambda: args[4].parse()? },
            virl_env::fsio::Existing::Replace,
            |_, _| {},
        )?;
        println!("{} episodes, {} steps", s.episodes, s.steps);
        return Ok(());
    }
    if args.len() < 6 {
        anyhow::bail!("usage: self_observed POLICY_DIR OUT_DIR EPISODES SEED NOISE_M [KEY=VALUE,…]");
    }
    let device = virl_agents::nn::device(0);
    let loaded = virl_agents::rl::load_policy(&PathBuf::from(&args[1]), &device)?;
    let out = PathBuf::from(&args[2]);
    let (n, seed, noise): (u64, u64, f64) = (args[3].parse()?, args[4].parse()?, args[5].parse()?);
    let kind = virl_scenes::SceneKind::from_name(&loaded.task)?;
    let mut spec = virl_scenes::SceneSpec::defaults(kind);
    if let Some(sets) = args.get(6) {
        for s in sets.split(',') {
            spec.apply_override(s)?;
        }
    }
    let policy = loaded.policy.as_ref();
    let demos: Vec<Demonstration> =
        (0..n).into_par_iter().map(|e| episode(policy, &spec, seed + e, noise)).collect::<anyhow::Result<_>>()?;
    let mut folder = Folder::open(&out, kind.name(), virl_env::fsio::Existing::Replace)?;
    let done = demos.iter().filter(|d| d.success == Some(true)).count();
    for d in demos {
        folder.add(d)?;
    }
    let s = folder.commit()?;
    println!("{} episodes, {} steps, {done} completed", s.episodes, s.steps);
    Ok(())
}
