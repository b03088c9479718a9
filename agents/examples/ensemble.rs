//! Do several cloned policies, their actions averaged, act better than each alone?
//!
//! Loads policies trained on the same folder with the same settings (only the seed differs;
//! they share the calibration), and scores each, then their mean action, as `virl eval` does:
//! LBA on a held-out folder and the share of its episodes completed in hand mode. Policies of
//! seeds S, S + 1, … averaged are the policy `virl train bc --seed S` clones with
//! `"ensemble": K`.
//!
//! ```text
//! cargo run --release -p virl-agents --example ensemble -- HELD_OUT_DIR MODEL_DIR MODEL_DIR …
//! ```

use std::path::PathBuf;

use anyhow::{Result, bail};
use virl_agents::rl::bc::{Extras, StatePolicy, evaluate, load_pairs, task_outcome};
use virl_agents::rl::{LoadedPolicy, load_policy};

/// The members' mean action.
struct Mean<'a>(&'a [LoadedPolicy]);

impl StatePolicy for Mean<'_> {
    fn extras(&self) -> Extras {
        self.0[0].policy.extras()
    }

    fn act(&self, x: &[f64]) -> [f64; 3] {
        // Summed, then divided: the arithmetic of a cloned ensemble (`"ensemble": K`).
        let mut a = self.0[0].policy.act(x);
        for m in &self.0[1..] {
            let b = m.policy.act(x);
            (0..3).for_each(|j| a[j] += b[j]);
        }
        a.map(|v| v / self.0.len() as f64)
    }
}

fn main() -> Result<()> {
    let args: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    if args.len() < 3 {
        bail!("usage: ensemble HELD_OUT_DIR MODEL_DIR MODEL_DIR …");
    }
    let (test, dirs) = (&args[0], &args[1..]);
    let device = virl_agents::nn::device(0);
    let members: Vec<LoadedPolicy> = dirs.iter().map(|d| load_policy(d, &device)).collect::<Result<_, _>>()?;
    let first = &members[0];
    if members.iter().any(|m| m.ee_offset != first.ee_offset || m.smoothing != first.smoothing) {
        bail!("the policies were not trained on the same folder with the same settings");
    }
    let episodes = load_pairs(test, first.ee_offset, first.smoothing)?;
    println!("| policy | LBA | completes | objects dealt with |\n| --- | --- | --- | --- |");
    let row = |name: &str, p: &(dyn StatePolicy + Sync)| -> Result<()> {
        let e = evaluate(p, &episodes, &first.baselines, 0)?;
        let o = task_outcome(p, test)?.expect("simulated episodes");
        println!(
            "| {name} | {:.1} % | {:.1} % | {:.1} % |",
            100.0 * e.lba,
            100.0 * o.success,
            100.0 * o.objects_dealt_with
        );
        Ok(())
    };
    for (d, m) in dirs.iter().zip(&members) {
        row(&d.display().to_string(), m.policy.as_ref())?;
    }
    row(&format!("mean of {}", members.len()), &Mean(&members))?;
    Ok(())
}
