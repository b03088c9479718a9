//! Regression: `virl inspect` on a recording with a forged message length panicked ("capacity
//! overflow") or aborted (an allocation of terabytes).
//!
//! Symptom: a few flipped bits in an `.rrd` message header crashed `virl inspect` instead of
//! reporting a corrupt file. Cause: the Rerun decoder (re_log_encoding 0.36.3,
//! `ByteChunkBuffer::try_read`) resizes its buffer to the header's claimed length before checking
//! that the input holds that many bytes. Fix: `inspect_rrd` walks the RRD framing first and
//! rejects a message that claims more bytes than the file has, naming the byte offset; panics in
//! the decoder are caught and reported as a corrupt file.

use virl_agents::inspect::inspect_rrd;
use virl_env::fsio::Existing;
use virl_scenes::{EffectorMode, Scene, SceneKind, SceneSpec};

fn recording(dir: &std::path::Path) -> Vec<u8> {
    let scene = Scene::new(&SceneSpec::defaults(SceneKind::Onion), 1, EffectorMode::Hand).unwrap();
    let path = dir.join("ok.rrd");
    let mut rec = virl_agents::record::SceneRecorder::create(&path, &scene, Existing::Refuse).unwrap();
    rec.log(&scene).unwrap();
    rec.finish().unwrap();
    std::fs::read(&path).unwrap()
}

#[test]
fn a_forged_message_length_is_an_error_at_its_offset() {
    let dir = tempfile::tempdir().unwrap();
    let good = recording(dir.path());
    inspect_rrd(&dir.path().join("ok.rrd")).unwrap();
    // The first message header follows the 12-byte stream header: kind (8 bytes), length (8 bytes).
    for forged in [u64::MAX, u64::MAX / 2, 1 << 40, good.len() as u64] {
        let mut bad = good.clone();
        bad[20..28].copy_from_slice(&forged.to_le_bytes());
        let path = dir.path().join("forged.rrd");
        std::fs::write(&path, &bad).unwrap();
        let e = inspect_rrd(&path).unwrap_err().to_string();
        assert!(e.contains("forged.rrd") && e.contains("byte 12") && e.contains("claims"), "{e}");
    }
    // The corpus file that first showed the crash.
    let corpus = concat!(env!("CARGO_MANIFEST_DIR"), "/fuzz/corpus/rrd/forged_message_length.rrd");
    let e = inspect_rrd(std::path::Path::new(corpus)).unwrap_err().to_string();
    assert!(e.contains("claims"), "{e}");
}
