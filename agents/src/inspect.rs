//! Reads an `.rrd` recording back: which entities it holds, how many rows each, which timelines.
//!
//! A file that is cut short or is not an RRD file is an error that names the file. Before the
//! Rerun decoder sees a file, its framing is walked here (stream headers, message headers and
//! their lengths, footers): a message that claims more bytes than the file holds is an error at
//! its offset, so a forged length cannot make the decoder allocate without bound (it resizes its
//! buffer to the claimed length first). A panic inside the decoder becomes an error too.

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
    /// The recording id (of the recording store, not the blueprint's): files with the same one
    /// merge into one recording when the viewer opens them together. `None` if there is none.
    pub recording_id: Option<String>,
}

/// Largest recording `virl inspect` reads, bytes.
pub const MAX_RRD_BYTES: u64 = 16 << 30;
/// Largest single message, bytes.
pub const MAX_MESSAGE_BYTES: u64 = 1 << 30;

const STREAM_HEADER: u64 = 12;
const MESSAGE_HEADER: u64 = 16;
const STREAM_FOOTER: u64 = 32;

/// Walks the RRD framing of the file; returns the first problem and its byte offset.
fn check_framing(bytes: &[u8]) -> std::result::Result<(), (u64, String)> {
    let len = bytes.len() as u64;
    let at = |o: u64, n: u64| &bytes[o as usize..(o + n) as usize];
    let mut offset = 0u64;
    while offset < len {
        if len - offset < STREAM_HEADER || at(offset, 4) != b"RRF2" {
            return Err((offset, "not an RRD stream header (RRF2)".into()));
        }
        offset += STREAM_HEADER;
        loop {
            if len - offset < MESSAGE_HEADER {
                return Err((offset, "the recording is cut short inside a message header".into()));
            }
            let kind = u64::from_le_bytes(at(offset, 8).try_into().expect("8 bytes"));
            let n = u64::from_le_bytes(at(offset + 8, 8).try_into().expect("8 bytes"));
            if kind > 3 {
                return Err((offset, format!("unknown message kind {kind}")));
            }
            let left = len - offset - MESSAGE_HEADER;
            if n > left.min(MAX_MESSAGE_BYTES) {
                return Err((
                    offset,
                    format!("a message claims {n} bytes, but {left} remain (at most {MAX_MESSAGE_BYTES})"),
                ));
            }
            offset += MESSAGE_HEADER + n;
            if kind == 0 {
                break;
            }
        }
        // The stream footer (optional for old writers): one 20-byte entry, then RRF2 FOOT and a count.
        if len - offset >= STREAM_FOOTER && at(offset + 20, 8) == b"RRF2FOOT" {
            offset += STREAM_FOOTER;
        }
    }
    Ok(())
}

/// Decodes a recording.
pub fn inspect_rrd(path: &Path) -> Result<RecordingSummary> {
    let meta = std::fs::metadata(path).map_err(|e| Error::file(path, format!("cannot open: {e}")))?;
    if !meta.is_file() {
        return Err(Error::file(path, "not a regular file"));
    }
    if meta.len() > MAX_RRD_BYTES {
        return Err(Error::file(path, format!("{} bytes, more than the {MAX_RRD_BYTES} inspect reads", meta.len())));
    }
    let bytes = std::fs::read(path).map_err(|e| Error::file(path, format!("cannot read: {e}")))?;
    if bytes.is_empty() {
        return Err(Error::file(path, "holds no Rerun messages (not an .rrd file, or empty)"));
    }
    check_framing(&bytes).map_err(|(offset, why)| Error::file(path, format!("byte {offset}: {why}")))?;
    // The decoder is third-party code: a panic in it is this file's error, not a crash.
    let quiet = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let result = std::panic::catch_unwind(|| decode(path, bytes));
    std::panic::set_hook(quiet);
    match result {
        Ok(r) => r,
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "a panic".into());
            Err(Error::file(path, format!("the Rerun decoder failed on this file ({what}): it is corrupt")))
        }
    }
}

fn decode(path: &Path, bytes: Vec<u8>) -> Result<RecordingSummary> {
    let size = bytes.len() as u64;
    let decoder = re_log_encoding::DecoderApp::decode_lazy(BufReader::new(std::io::Cursor::new(bytes)));
    let mut summary = RecordingSummary::default();
    let mut iter = decoder;
    #[allow(clippy::while_let_on_iterator)] // the iterator is queried for its byte count below
    while let Some(msg) = iter.next() {
        let msg = msg.map_err(|e| {
            Error::file(path, format!("byte {}: not a complete Rerun recording: {e}", iter.num_bytes_processed()))
        })?;
        summary.messages += 1;
        match msg {
            re_log_types::LogMsg::SetStoreInfo(info) => {
                summary.application_ids.insert(info.info.application_id().to_string());
                if info.info.store_id.is_recording() {
                    summary.recording_id = Some(info.info.store_id.recording_id().to_string());
                }
            }
            re_log_types::LogMsg::ArrowMsg(_, arrow) => {
                let chunk = re_chunk::Chunk::from_arrow_msg(&arrow).map_err(|e| {
                    Error::file(path, format!("byte {}: a chunk does not decode: {e}", iter.num_bytes_processed()))
                })?;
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
