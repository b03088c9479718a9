//! `virl demos`: record, validate or import demonstrations.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;
use virl_env::demos;
use virl_env::fsio::Existing;

use crate::Report;
use crate::args::{OutputArgs, SceneSettings, Task, progress_bar};

/// `virl demos`.
#[derive(Args, Debug)]
pub struct DemosArgs {
    /// The task.
    #[arg(long, value_enum, required_unless_present_any = ["validate", "import", "reproduce", "replay"])]
    task: Option<Task>,
    /// Number of episodes (1 ..= 10000).
    #[arg(long, default_value_t = 10, allow_hyphen_values = true)]
    episodes: usize,
    /// Seed of the first episode (episode k uses seed + k).
    #[arg(long, default_value_t = 0, allow_hyphen_values = true)]
    seed: u64,
    /// Output folder.
    #[arg(long, required_unless_present_any = ["validate", "reproduce"])]
    out: Option<PathBuf>,
    #[command(flatten)]
    settings: SceneSettings,
    /// Demonstrator: 1 or 2.
    #[arg(long, default_value_t = 1, allow_hyphen_values = true)]
    subject: usize,
    /// Validate the demonstration folder DIR instead of recording.
    #[arg(long, value_name = "DIR")]
    validate: Option<PathBuf>,
    /// Record every simulated episode of the folder DIR again, from what its files say, and
    /// compare it with its file bit for bit; the first difference is named (file, step, field,
    /// both values) and the exit status is non-zero.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["validate", "import", "record"])]
    reproduce: Option<PathBuf>,
    /// Replay each simulated episode of the folder DIR along its own perceived path (calibrated
    /// to the grasp point, denoised by --replay-denoise), filmed again, into --out: the commands
    /// that moved the hand are its `a_star` (for an inverse model of perception).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["validate", "import", "record", "reproduce"])]
    replay: Option<PathBuf>,
    /// The total-variation weight the replayed paths are denoised with, m (0 ..= 0.1).
    #[arg(long, default_value_t = 0.003, allow_hyphen_values = true)]
    replay_denoise: f64,
    /// With --replay: the hand follows the path that best agrees with both the perceived
    /// positions and this labels file's actions (an inverse model's, `virl train inverse`), not
    /// the denoised perceived path.
    #[arg(long, value_name = "FILE", requires = "replay")]
    replay_labels: Option<PathBuf>,
    /// With --replay-labels: the perceived positions' weight against the labels' actions.
    #[arg(long, default_value_t = 0.3, allow_hyphen_values = true)]
    replay_weight: f64,
    /// Also write a Rerun recording of each episode (episode_NNNN.rrd).
    #[arg(long)]
    record: bool,
    /// Import a real recording (format `virl-keypoints`, see docs/perception.md) into --out.
    #[arg(long, value_name = "FILE")]
    import: Option<PathBuf>,
    #[command(flatten)]
    output: OutputArgs,
}

/// Records, validates or imports demonstrations.
pub fn demos(args: DemosArgs) -> Result<Report> {
    let DemosArgs {
        task,
        episodes,
        seed,
        out,
        settings,
        subject,
        validate,
        reproduce,
        replay,
        replay_denoise,
        replay_labels,
        replay_weight,
        record,
        import,
        output,
    } = args;
    let existing = output.existing();
    if let Some(dir) = reproduce {
        return reproduce_folder(&dir);
    }
    if let Some(dir) = replay {
        let Some(out) = out else { bail!("--replay needs --out DIR") };
        let pb = progress_bar(0, "replay");
        let labels = replay_labels.map(|f| virl_agents::rl::bc::read_labels(&f)).transpose()?;
        let along = match &labels {
            Some(labels) => virl_agents::rl::replay::Along::Fused { labels, weight: replay_weight },
            None => virl_agents::rl::replay::Along::Denoised { lambda: replay_denoise },
        };
        let summary = virl_agents::rl::replay::replay_folder(&dir, &out, along, existing, |done, total| {
            pb.set_length(total as u64);
            pb.set_position(done as u64);
        })?;
        pb.finish_and_clear();
        let text = format!(
            "replayed {} episodes of {} ({} steps) into {}",
            summary.episodes,
            dir.display(),
            summary.steps,
            out.display()
        );
        return Ok(Report::new(serde_json::to_value(&summary)?, |_| text));
    }
    if let Some(file) = import {
        let Some(out) = out else { bail!("--import needs --out DIR") };
        let summary = demos::import_to_dir(&file, &out, existing)?;
        let text = format!("imported {} steps from {} into {}", summary.steps, file.display(), out.display());
        return Ok(Report::new(serde_json::to_value(&summary)?, |_| text));
    }
    let summary = match (validate, task, out) {
        (Some(dir), _, _) => demos::validate_dir(&dir)?,
        (None, Some(task), Some(out)) => {
            let subjects = virl_env::expert::subjects();
            let Some(who) = subject.checked_sub(1).and_then(|k| subjects.get(k)) else {
                bail!("--subject {subject}: expected 1 or 2");
            };
            if episodes == 0 || episodes > 10_000 {
                bail!("--episodes {episodes}: must be in 1..=10000");
            }
            let spec = settings.build(task.into())?;
            let pb = progress_bar(episodes as u64, "demos");
            // Recordings are written beside each episode in the staging folder, so they move into
            // place with it.
            let s = demos::write_demos(
                &spec,
                who,
                seed,
                episodes,
                &out,
                &virl_env::perception::NoiseModel::default(),
                existing,
                |n| pb.set_position(n as u64),
                |file, demo| {
                    if record {
                        virl_agents::record::record_demo(&file.with_extension("rrd"), demo, Existing::Refuse)
                            .map_err(|e| e.to_string())?;
                    }
                    Ok(())
                },
            )?;
            pb.finish_and_clear();
            s
        }
        _ => bail!("give --task and --out to record, or --validate DIR"),
    };
    let value = serde_json::to_value(&summary)?;
    Ok(Report::new(value, |_| {
        format!(
            "{} episodes, {} steps: expert success {:.0} %, keypoints missed {:.1} %{}, deprojection error {:.1} mm, \
             object of interest unsure (all detections below 0.5) in {:.1} % of steps",
            summary.episodes,
            summary.steps,
            100.0 * summary.expert_success_rate,
            100.0 * summary.keypoint_miss_rate,
            if summary.keypoint_filled_rate > 0.0 {
                format!(" ({:.1} % filled in)", 100.0 * summary.keypoint_filled_rate)
            } else {
                String::new()
            },
            1000.0 * summary.deprojection_error_m,
            100.0 * summary.low_confidence_fraction
        )
    }))
}

/// `virl demos --reproduce DIR`.
fn reproduce_folder(dir: &std::path::Path) -> Result<Report> {
    let pb = progress_bar(0, "reproduce");
    let r = demos::reproduce_dir(dir, |done, total| {
        pb.set_length(total as u64);
        pb.set_position(done as u64);
    })?;
    pb.finish_and_clear();
    let failure = r.differences.first().map(|d| {
        format!(
            "{} of {} episodes of {} do not reproduce; the first: {}, field `{}`",
            r.differences.len(),
            r.episodes - r.skipped.len(),
            r.folder,
            d.file,
            d.field
        )
    });
    let text = {
        let mut t = format!(
            "{}: {} of {} episodes recorded again bit for bit",
            r.folder,
            r.reproduced,
            r.episodes - r.skipped.len()
        );
        if !r.skipped.is_empty() {
            t += &format!(" ({} skipped: {})", r.skipped.len(), r.skipped[0].reason);
        }
        for d in &r.differences {
            t += &format!("\n  {} differs at `{}`: recorded {}, now {}", d.file, d.field, d.recorded, d.now);
        }
        t
    };
    let report = Report::new(serde_json::to_value(&r)?, |_| text);
    Ok(match failure {
        Some(why) => report.failed(why),
        None => report,
    })
}
