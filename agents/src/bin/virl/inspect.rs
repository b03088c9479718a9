//! `virl inspect`: decode a recording.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use virl_agents::inspect::inspect_rrd;

use crate::Report;

/// `virl inspect`.
#[derive(Args, Debug)]
pub struct InspectArgs {
    /// The recording.
    file: PathBuf,
}

/// Lists a recording's entities (rows each) and timelines.
pub fn inspect(args: InspectArgs) -> Result<Report> {
    let file = &args.file;
    let summary = inspect_rrd(file)?;
    let value = serde_json::to_value(&summary)?;
    Ok(Report::new(value, |_| {
        let mut s = format!("{}: {} messages, timelines {:?}\n", file.display(), summary.messages, summary.timelines);
        for (e, n) in &summary.entities {
            s += &format!("  {e}: {n} rows\n");
        }
        s
    }))
}
