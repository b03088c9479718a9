//! What bounds the LBA of a policy learnt from perceived demonstrations?
//!
//! A k-nearest-neighbour regressor (k = 10, inputs z-scored with the training folder's
//! statistics) maps each held-out step's perceived input (the paper's state, the perceived grip
//! and the last perceived action: the cloned policy's input) to the mean of its training
//! neighbours' targets, and its class is scored against the expert's true action, as LBA is.
//! Only the target differs between the rows:
//!
//! - `perceived action`: the change of the perceived, calibrated hand (what a learner from video
//!   has, and what `virl train bc` fits);
//! - `expert action + iid noise`: the expert's true action plus independent Gaussian noise of
//!   the perceived action's own error spread per axis (measured on the training folder);
//! - `expert action` (an oracle): what the perceived inputs allow when the labels are exact.
//!
//! ```text
//! cargo run --release -p virl-agents --example lba_bounds -- TRAIN_DIR TEST_DIR [K]
//! ```

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;
use virl_agents::rl::bc::{Extras, Pairs, Smoothing, grasp_offset_of, merge, pairs_of, read_folder};
use virl_agents::rl::lba::{DEADBAND, agreement};

const EXTRAS: Extras = Extras {
    previous_action: true,
    held: true,
    tray: false,
    tray_unblemished: false,
    fill: false,
    held_object: false,
    relative_object: false,
};

fn load(dir: &Path, offset: Option<[f64; 3]>) -> Result<(Pairs, [f64; 3])> {
    let (_, demos) = read_folder(dir).with_context(|| dir.display().to_string())?;
    let offset = match offset {
        Some(o) => o,
        None => grasp_offset_of(&demos).context("too few held steps to calibrate the hand")?,
    };
    Ok((merge(&pairs_of(&demos, offset, Smoothing::NONE)), offset))
}

/// Indices of steps with the expert's action.
fn labelled(p: &Pairs) -> Vec<usize> {
    (0..p.len()).filter(|&i| p.true_actions[i].is_some()).collect()
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 2 {
        bail!("usage: lba_bounds TRAIN_DIR TEST_DIR [K]");
    }
    let k: usize = args.get(2).map_or(Ok(10), |s| s.parse()).context("K")?;
    let (train, offset) = load(&PathBuf::from(&args[0]), None)?;
    let (test, _) = load(&PathBuf::from(&args[1]), Some(offset))?;
    let (tr, te) = (labelled(&train), labelled(&test));
    let x = |p: &Pairs, i: usize| p.input(i, EXTRAS);
    let dim = x(&train, tr[0]).len();
    // z-scores from the training inputs.
    let mut mean = vec![0.0; dim];
    let mut sd = vec![0.0; dim];
    for &i in &tr {
        for (m, v) in mean.iter_mut().zip(x(&train, i)) {
            *m += v / tr.len() as f64;
        }
    }
    for &i in &tr {
        for ((s, m), v) in sd.iter_mut().zip(&mean).zip(x(&train, i)) {
            *s += (v - m).powi(2) / tr.len() as f64;
        }
    }
    let z = |v: Vec<f64>| -> Vec<f64> {
        v.iter().zip(&mean).zip(&sd).map(|((v, m), s)| (v - m) / s.sqrt().max(1e-9)).collect()
    };
    let xtr: Vec<Vec<f64>> = tr.iter().map(|&i| z(x(&train, i))).collect();
    let xte: Vec<Vec<f64>> = te.iter().map(|&i| z(x(&test, i))).collect();
    // The perceived action's error against the expert's, per axis, on the training folder.
    let mut err = [0.0; 3];
    for &i in &tr {
        let a = train.true_actions[i].expect("labelled");
        for j in 0..3 {
            err[j] += (train.actions[i][j] - a[j]).powi(2) / tr.len() as f64;
        }
    }
    let err = err.map(f64::sqrt);
    let mut rng = StdRng::seed_from_u64(0);
    let mut gauss = || {
        let (u, v): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    };
    let star: Vec<[f64; 3]> = tr.iter().map(|&i| train.true_actions[i].expect("labelled")).collect();
    let targets: [(&str, Vec<[f64; 3]>); 3] = [
        ("perceived action", tr.iter().map(|&i| train.actions[i]).collect()),
        ("expert action + iid noise", star.iter().map(|a| [0, 1, 2].map(|j| a[j] + err[j] * gauss())).collect()),
        ("expert action (oracle)", star),
    ];
    // The k nearest training steps of every test step (shared by the rows).
    let neighbours: Vec<Vec<usize>> = xte
        .par_iter()
        .map(|q| {
            let mut d: Vec<(f64, usize)> = xtr
                .iter()
                .enumerate()
                .map(|(j, p)| (p.iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum::<f64>(), j))
                .collect();
            d.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0));
            d[..k].iter().map(|&(_, j)| j).collect()
        })
        .collect();
    let expert: Vec<[f64; 3]> = te.iter().map(|&i| test.true_actions[i].expect("labelled")).collect();
    let perceived: Vec<[f64; 3]> = te.iter().map(|&i| test.actions[i]).collect();
    println!(
        "train {} steps, test {} steps; k = {k}; the perceived action's error (rms, mm): {:.1} / {:.1} / {:.1}",
        tr.len(),
        te.len(),
        1e3 * err[0],
        1e3 * err[1],
        1e3 * err[2]
    );
    println!("| target the neighbours average | LBA on the test steps |\n| --- | --- |");
    let held_out_perceived = agreement(&perceived, &expert, DEADBAND).expect("steps").lba;
    println!("| (no model: the test step's own perceived action) | {:.1} % |", 100.0 * held_out_perceived);
    for (name, y) in &targets {
        let pred: Vec<[f64; 3]> =
            neighbours.iter().map(|n| [0, 1, 2].map(|j| n.iter().map(|&m| y[m][j]).sum::<f64>() / k as f64)).collect();
        println!("| {name} | {:.1} % |", 100.0 * agreement(&pred, &expert, DEADBAND).expect("steps").lba);
    }
    Ok(())
}
