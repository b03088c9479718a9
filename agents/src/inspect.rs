//! Reads an `.rrd` recording back: which entities it holds, how many rows each, which timelines.
//!
//! A file that is cut short or is not an RRD file is an error that names the file.

use std::collections::{BTreeMap, BTreeSet};
use std::io::BufReader;
use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::Serialize;

/// What a recording holds.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RecordingSummary {
    /// Rows logged per entity path (static and temporal).
    pub entities: BTreeMap<String, usize>,
    /// Timeline names.
    pub timelines: BTreeSet<String>,
    /// Number of decoded messages.
    pub messages: usize,
    /// Application id(s) of the stores.
    pub application_ids: BTreeSet<String>,
}

/// Decodes a recording.
pub fn inspect_rrd(path: &Path) -> Result<RecordingSummary> {
    let file = std::fs::File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    let size = file.metadata().map(|m| m.len()).unwrap_or(0);
    let decoder = re_log_encoding::DecoderApp::decode_lazy(BufReader::new(file));
    let mut summary = RecordingSummary::default();
    let mut iter = decoder;
    #[allow(clippy::while_let_on_iterator)] // the iterator is queried for its byte count below
    while let Some(msg) = iter.next() {
        let msg = msg.with_context(|| format!("{}: not a complete Rerun recording", path.display()))?;
        summary.messages += 1;
        match msg {
            re_log_types::LogMsg::SetStoreInfo(info) => {
                summary.application_ids.insert(info.info.application_id().to_string());
            }
            re_log_types::LogMsg::ArrowMsg(_, arrow) => {
                let chunk = re_chunk::Chunk::from_arrow_msg(&arrow)
                    .with_context(|| format!("{}: a chunk does not decode", path.display()))?;
                *summary.entities.entry(chunk.entity_path().to_string()).or_default() += chunk.num_rows();
                for t in chunk.timelines().keys() {
                    summary.timelines.insert(t.to_string());
                }
            }
            re_log_types::LogMsg::BlueprintActivationCommand(_) => {}
        }
    }
    if summary.messages == 0 {
        bail!("{}: holds no Rerun messages (not an .rrd file, or empty)", path.display());
    }
    // A complete file ends with its footer; the decoder stops short of the end otherwise.
    let processed = iter.num_bytes_processed();
    if processed < size {
        bail!("{}: only {processed} of {size} bytes decode; the recording is cut short or corrupt", path.display());
    }
    let manifests = iter
        .rrd_manifests()
        .with_context(|| format!("{}: no RRD footer; the recording is incomplete", path.display()))?;
    if manifests.is_empty() {
        bail!("{}: no RRD footer; the recording is incomplete (was the writer stopped?)", path.display());
    }
    Ok(summary)
}
