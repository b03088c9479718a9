//! The demonstrations' own paths replayed and filmed again: for each episode of a folder, the
//! hand follows the perceived path (calibrated to the grasp point, denoised by total variation)
//! in that episode's scene, the demonstrator's body is put at the hand and the same camera and
//! detector noise see it, and each step records the command that moved the hand as `a_star`.
//! Nothing of the demonstrator's true actions is used: the commands are the replay's own. A
//! folder to learn an inverse model of perception from (perceived motion → the command that made
//! it; docs/learning.md, *A learned inverse of perception*); its episodes' `source` is
//! `replayed`, so evaluation and `virl demos --reproduce` leave them out.

use std::path::Path;

use virl_env::demos::{DEMO_HORIZON, DemoSummary, Demonstration, Folder, Observer, grasp_offset_of};
use virl_env::fsio::Existing;
use virl_env::{Env, TaskConfig, TaskEnv};

use crate::{Error, Result};

/// The `source` of a replayed episode.
pub const REPLAYED: &str = "replayed";

/// The path a replayed hand follows.
#[derive(Clone, Copy, Debug)]
pub enum Along<'a> {
    /// The perceived path denoised by total variation with weight `lambda` (m; 0: as perceived);
    /// gaps hold the last position seen.
    Denoised {
        /// The weight, m.
        lambda: f64,
    },
    /// The path that best agrees with both the perceived positions and a labels file's actions
    /// (an inverse model's estimate of each step: [`super::denoise::fuse_positions_and_steps`],
    /// `weight` the positions' weight against the actions'); an episode the file has no labels
    /// for is an error naming the file and the episode.
    Fused {
        /// The actions, per episode.
        labels: &'a super::bc::StepLabels,
        /// The positions' weight against the actions'.
        weight: f64,
    },
}

impl Along<'_> {
    fn check(&self) -> Result<()> {
        match *self {
            Along::Denoised { lambda } if !(0.0..=0.1).contains(&lambda) => {
                Err(Error::invalid("replay", format!("denoise = {lambda}: the weight must be in [0, 0.1] m")))
            }
            Along::Fused { weight, .. } if !(weight > 0.0 && weight <= 100.0) => {
                Err(Error::invalid("replay", format!("weight = {weight}: the positions' weight must be in (0, 100]")))
            }
            _ => Ok(()),
        }
    }

    /// The path of `d`'s hand, its perceived positions moved by `offset`.
    fn path(&self, d: &Demonstration, offset: [f64; 3]) -> Result<Vec<Option<[f64; 3]>>> {
        let seen: Vec<Option<[f64; 3]>> =
            d.steps.iter().map(|s| s.s.ee.map(|e| [0, 1, 2].map(|j| e[j] + offset[j]))).collect();
        match *self {
            Along::Denoised { lambda } => {
                let mut last = None;
                Ok(super::denoise::total_variation_3d(&seen, lambda)
                    .into_iter()
                    .map(|p| {
                        last = p.or(last);
                        last
                    })
                    .collect())
            }
            Along::Fused { labels, weight } => {
                let steps = labels.of(d)?;
                Ok(super::denoise::fuse_positions_and_steps(&seen, steps, weight)
                    .map_or_else(|| vec![None; seen.len()], |p| p.into_iter().map(Some).collect()))
            }
        }
    }
}

/// One episode replayed along its perceived path moved by `offset` (the grasp point's
/// calibration) and made into a path by `along`.
pub fn replay_episode(d: &Demonstration, offset: [f64; 3], along: Along) -> Result<Demonstration> {
    along.check()?;
    let kind = virl_scenes::SceneKind::from_name(&d.task)?;
    let mut spec = virl_scenes::SceneSpec::defaults(kind);
    for (k, v) in &d.spec {
        spec.set(k, *v, "the demonstration's scene")?;
    }
    let subject = virl_env::expert::subjects()
        .into_iter()
        .find(|s| s.name == d.subject)
        .ok_or_else(|| Error::invalid("replay", format!("subject '{}' is not one of the demonstrators", d.subject)))?;
    let path = along.path(d, offset)?;
    let config = TaskConfig { horizon: DEMO_HORIZON, early_termination: true, ..TaskConfig::default() };
    let mut env = TaskEnv::new(spec, virl_scenes::EffectorMode::Hand, config)?;
    let (mut obs, info) = env.reset(Some(d.seed))?;
    let mut observer = Observer::new(&env, &subject, d.seed, &d.noise)?;
    let max = env.config().max_step;
    let mut steps = Vec::new();
    let mut success = false;
    for f in 0..path.len().saturating_sub(1) {
        let frame = observer.observe(&env);
        let tcp = env.scene().expect("reset").tcp_pose().translation.vector;
        let a = path[f + 1].map_or([0.0; 3], |p| [0, 1, 2].map(|j| (p[j] - tcp[j]).clamp(-max, max)));
        let s_star = obs.clone();
        let from = env.setpoint();
        let step = env.step(&a)?;
        let sent = env.setpoint() - from;
        steps.push(frame.into_step(env.scene().expect("reset").time(), None, s_star, [sent.x, sent.y, sent.z]));
        obs = step.obs;
        if step.terminated || step.truncated {
            success = step.info.success;
            break;
        }
    }
    let mut out = observer.demonstration(&env, &subject, d.seed, info.episode_seed, Some(success), steps);
    out.source = REPLAYED.into();
    Ok(out.seal())
}

/// Every episode of the folder `dir` replayed ([`replay_episode`] `along` its path, the folder's own
/// hand-to-grasp-point calibration) into a new folder `out`, written as `virl demos` writes
/// one (staged, validated, moved into place). `progress(done, total)`.
pub fn replay_folder(
    dir: &Path,
    out: &Path,
    along: Along,
    existing: Existing,
    mut progress: impl FnMut(usize, usize),
) -> Result<DemoSummary> {
    use rayon::prelude::*;
    along.check()?;
    let (_, demos) = super::bc::read_folder(dir)?;
    let simulated: Vec<&Demonstration> = demos.iter().filter(|d| d.source == "simulated").collect();
    let Some(first) = simulated.first() else {
        return Err(Error::invalid(dir.display().to_string(), "no simulated episodes to replay"));
    };
    let offset = grasp_offset_of(&demos).ok_or_else(|| {
        Error::invalid(
            dir.display().to_string(),
            "fewer than 20 steps with the grip seen closed and the held object in view: too few to calibrate the hand",
        )
    })?;
    let mut folder = Folder::open(out, &first.task, existing)?;
    let total = simulated.len();
    // A few at a time, side by side, added in the folder's order.
    let batch = rayon::current_num_threads().max(1) * 2;
    for (k, chunk) in simulated.chunks(batch).enumerate() {
        if virl_env::fsio::interrupted() {
            return Err(Error::invalid("replay", "interrupted"));
        }
        let done: Vec<Demonstration> =
            chunk.par_iter().map(|d| replay_episode(d, offset, along)).collect::<Result<_>>()?;
        for d in done {
            folder.add(d)?;
        }
        progress((k * batch + chunk.len()).min(total), total);
    }
    Ok(folder.commit()?)
}
