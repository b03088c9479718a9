//! Reads an `.rrd` recording back: which entities it holds, how many rows each, which timelines.
//!
//! A file that is cut short or is not an RRD file is an error that names the file.

use std::collections::{BTreeMap, BTreeSet};
use std::io::BufReader;
use std::path::Path;

use crate::{Error, Result};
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
    let file = std::fs::File::open(path).map_err(|e| Error::file(path, format!("cannot open: {e}")))?;
    let size = file.metadata().map(|m| m.len()).unwrap_or(0);
    let decoder = re_log_encoding::DecoderApp::decode_lazy(BufReader::new(file));
    let mut summary = RecordingSummary::default();
    let mut iter = decoder;
    #[allow(clippy::while_let_on_iterator)] // the iterator is queried for its byte count below
    while let Some(msg) = iter.next() {
        let msg = msg.map_err(|e| Error::file(path, format!("not a complete Rerun recording: {e}")))?;
        summary.messages += 1;
        match msg {
            re_log_types::LogMsg::SetStoreInfo(info) => {
                summary.application_ids.insert(info.info.application_id().to_string());
            }
            re_log_types::LogMsg::ArrowMsg(_, arrow) => {
                let chunk = re_chunk::Chunk::from_arrow_msg(&arrow)
                    .map_err(|e| Error::file(path, format!("a chunk does not decode: {e}")))?;
                *summary.entities.entry(chunk.entity_path().to_string()).or_default() += chunk.num_rows();
                for t in chunk.timelines().keys() {
                    summary.timelines.insert(t.to_string());
                }
            }
            re_log_types::LogMsg::BlueprintActivationCommand(_) => {}
        }
    }
    if summary.messages == 0 {
        return Err(Error::file(path, "holds no Rerun messages (not an .rrd file, or empty)"));
    }
    // A complete file ends with its footer; the decoder stops short of the end otherwise.
    let processed = iter.num_bytes_processed();
    if processed < size {
        return Err(Error::file(
            path,
            format!("only {processed} of {size} bytes decode; the recording is cut short or corrupt"),
        ));
    }
    let manifests = iter
        .rrd_manifests()
        .map_err(|e| Error::file(path, format!("no RRD footer; the recording is incomplete: {e}")))?;
    if manifests.is_empty() {
        return Err(Error::file(path, "no RRD footer; the recording is incomplete (was the writer stopped?)"));
    }
    Ok(summary)
}
