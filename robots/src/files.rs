//! Reading input files safely: regular files only (a FIFO or a device would block or never end),
//! with a size bound, so no input can hang a command or exhaust memory.

use std::path::Path;

/// A file that cannot be read, naming it.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct FileError {
    /// The file.
    pub path: String,
    /// What went wrong.
    pub message: String,
}

impl FileError {
    /// An error about `path`.
    pub fn new(path: &Path, message: impl std::fmt::Display) -> FileError {
        FileError { path: path.display().to_string(), message: message.to_string() }
    }
}

fn err(path: &Path, message: impl std::fmt::Display) -> FileError {
    FileError::new(path, message)
}

/// Reads a regular file of at most `max_bytes` bytes. A FIFO, a device, a socket or a folder is
/// an error (reading it could block for ever or never end), and so is a larger file.
pub fn read_regular(path: &Path, max_bytes: u64) -> Result<Vec<u8>, FileError> {
    let meta = std::fs::metadata(path).map_err(|e| err(path, format!("cannot read: {e}")))?;
    if !meta.is_file() {
        let what = if meta.is_dir() { "a folder" } else { "not a regular file (a FIFO, device or socket)" };
        return Err(err(path, format!("cannot read: {what}")));
    }
    if meta.len() > max_bytes {
        return Err(err(path, format!("{} bytes, more than the {max_bytes} this file type may have", meta.len())));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    let file = std::fs::File::open(path).map_err(|e| err(path, format!("cannot read: {e}")))?;
    // Bound the read too: the file may grow while we read it.
    std::io::Read::read_to_end(&mut std::io::Read::take(file, max_bytes + 1), &mut bytes)
        .map_err(|e| err(path, format!("cannot read: {e}")))?;
    if bytes.len() as u64 > max_bytes {
        return Err(err(path, format!("grew past {max_bytes} bytes while being read")));
    }
    Ok(bytes)
}

/// [`read_regular`] as UTF-8 text.
pub fn read_text(path: &Path, max_bytes: u64) -> Result<String, FileError> {
    String::from_utf8(read_regular(path, max_bytes)?)
        .map_err(|e| err(path, format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to())))
}
