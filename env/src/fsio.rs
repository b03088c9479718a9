//! Files and folders that are never lost or half-written.
//!
//! - [`read_regular`], [`read_text`]: read a regular file up to a size bound (FIFOs, devices and
//!   folders are refused, so a read never blocks or runs away).
//! - [`write_atomic`]: a file written to a temporary sibling and renamed into place; existing
//!   files are replaced only when asked ([`Existing::Replace`]); the temporary file is removed on
//!   failure.
//! - [`StagedDir`]: a folder built beside its destination and swapped into place whole (an
//!   atomic exchange on Linux), so an interrupted run leaves the old folder intact. Staging
//!   folders left by a killed process are removed by the next run.
//! - [`interrupted`] / [`request_stop`]: a cancellation flag that long loops check (the `virl`
//!   binary sets it on SIGINT and SIGTERM), so they stop with an error and clean up.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);

/// Asks long-running loops to stop (from a signal handler: only an atomic store).
pub fn request_stop() {
    STOP.store(true, Ordering::SeqCst);
}

/// Whether a stop was requested.
pub fn interrupted() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// What to do when the output already exists.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Existing {
    /// Refuse: an error names the output and how to replace or extend it.
    Refuse,
    /// Replace it (`--force`).
    Replace,
    /// Add to it (`--append`, where that makes sense).
    Append,
}

/// A file-system error, naming the path.
pub use virl_robots::files::FileError as FsError;
pub use virl_robots::files::{read_regular, read_text};

/// A temporary sibling of `path`, unique to this process: `.NAME.virl-tmp-PID-N`.
pub fn temp_sibling(path: &Path, what: &str) -> PathBuf {
    static COUNT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = COUNT.fetch_add(1, Ordering::SeqCst);
    let name = path.file_name().map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
    path.with_file_name(format!(".{name}.virl-{what}-{}-{n}", std::process::id()))
}

/// Writes `bytes` to `path` atomically: a temporary sibling, flushed to disk, then renamed over
/// `path`. An existing `path` is an error unless `existing` is [`Existing::Replace`]. The
/// temporary file never outlives a failure.
pub fn write_atomic(path: &Path, bytes: &[u8], existing: Existing) -> Result<(), FsError> {
    if existing != Existing::Replace && std::fs::symlink_metadata(path).is_ok() {
        return Err(FsError::new(path, "already exists (pass --force to replace it)"));
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| FsError::new(dir, format!("cannot create the folder: {e}")))?;
    }
    let tmp = temp_sibling(path, "tmp");
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(FsError::new(path, format!("cannot write: {e}")));
    }
    Ok(())
}

/// Whether a process with this id is alive (Linux: `/proc/PID`; elsewhere assumed alive).
fn process_alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") { Path::new(&format!("/proc/{pid}")).exists() } else { true }
}

/// Removes staging folders and temporary files beside `dest` that a killed process left.
fn remove_stale(dest: &Path) {
    let (Some(dir), Some(name)) = (dest.parent(), dest.file_name()) else { return };
    let dir = if dir.as_os_str().is_empty() { Path::new(".") } else { dir };
    let prefix = format!(".{}.virl-", name.to_string_lossy());
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let file = entry.file_name().to_string_lossy().into_owned();
        let Some(rest) = file.strip_prefix(&prefix) else { continue };
        // rest = "<kind>-<pid>-<n>"
        let pid = rest.split('-').nth(1).and_then(|p| p.parse::<u32>().ok());
        if pid.is_some_and(|p| p != std::process::id() && !process_alive(p)) {
            let path = entry.path();
            let _ = if path.is_dir() { std::fs::remove_dir_all(&path) } else { std::fs::remove_file(&path) };
        }
    }
}

/// A folder built beside its destination and moved into place whole by [`StagedDir::commit`].
/// Dropped without a commit, it is removed.
pub struct StagedDir {
    staging: PathBuf,
    dest: PathBuf,
    committed: bool,
}

impl StagedDir {
    /// A fresh, empty staging folder for `dest` (which may or may not exist). Staging folders of
    /// dead processes beside `dest` are removed first.
    pub fn new(dest: &Path) -> Result<StagedDir, FsError> {
        if let Some(dir) = dest.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| FsError::new(dir, format!("cannot create the folder: {e}")))?;
        }
        remove_stale(dest);
        let staging = temp_sibling(dest, "staging");
        std::fs::create_dir(&staging).map_err(|e| FsError::new(&staging, format!("cannot create: {e}")))?;
        Ok(StagedDir { staging, dest: dest.to_path_buf(), committed: false })
    }

    /// The staging folder (write here).
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// Hard-links (or, across file systems, copies) every regular file of `dest` into the
    /// staging folder, for appending. Sub-folders are not copied.
    pub fn seed_from_dest(&self) -> Result<(), FsError> {
        let entries =
            std::fs::read_dir(&self.dest).map_err(|e| FsError::new(&self.dest, format!("cannot list: {e}")))?;
        for entry in entries {
            let entry = entry.map_err(|e| FsError::new(&self.dest, format!("cannot list: {e}")))?;
            let from = entry.path();
            if !from.is_file() {
                continue;
            }
            let to = self.staging.join(entry.file_name());
            if std::fs::hard_link(&from, &to).is_err() {
                std::fs::copy(&from, &to).map_err(|e| FsError::new(&from, format!("cannot copy: {e}")))?;
            }
        }
        Ok(())
    }

    /// Moves the staging folder into place: atomically exchanged with an existing `dest` (Linux),
    /// whose old contents are then removed; or renamed to `dest` if there is none.
    pub fn commit(mut self) -> Result<(), FsError> {
        let err = |e: std::io::Error| FsError::new(&self.dest, format!("cannot move the new folder into place: {e}"));
        if std::fs::symlink_metadata(&self.dest).is_err() {
            std::fs::rename(&self.staging, &self.dest).map_err(err)?;
        } else {
            exchange(&self.staging, &self.dest).map_err(err)?;
            // `staging` now holds the old contents.
            let _ = std::fs::remove_dir_all(&self.staging);
        }
        self.committed = true;
        Ok(())
    }
}

impl Drop for StagedDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.staging);
        }
    }
}

/// Swaps two paths atomically (Linux `renameat2(RENAME_EXCHANGE)`); elsewhere, moves `b` aside,
/// `a` into `b`'s place, and the old `b` to `a`.
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    {
        use std::ffi::CString;
        use std::os::unix::ffi::OsStrExt;
        let ca = CString::new(a.as_os_str().as_bytes())?;
        let cb = CString::new(b.as_os_str().as_bytes())?;
        // SAFETY: both are valid NUL-terminated paths; the call only reads them.
        let r =
            unsafe { libc::renameat2(libc::AT_FDCWD, ca.as_ptr(), libc::AT_FDCWD, cb.as_ptr(), libc::RENAME_EXCHANGE) };
        if r == 0 {
            return Ok(());
        }
        let e = std::io::Error::last_os_error();
        // File systems without RENAME_EXCHANGE fall through to the two-step move.
        if e.raw_os_error() != Some(libc::EINVAL) && e.raw_os_error() != Some(libc::ENOSYS) {
            return Err(e);
        }
    }
    let aside = temp_sibling(b, "old");
    std::fs::rename(b, &aside)?;
    if let Err(e) = std::fs::rename(a, b) {
        let _ = std::fs::rename(&aside, b);
        return Err(e);
    }
    std::fs::rename(&aside, a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_writes_refuse_existing_files_unless_asked_and_leave_no_temporaries() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.json");
        write_atomic(&p, b"one", Existing::Refuse).unwrap();
        let e = write_atomic(&p, b"two", Existing::Refuse).unwrap_err().to_string();
        assert!(e.contains("a.json") && e.contains("--force"), "{e}");
        assert_eq!(std::fs::read(&p).unwrap(), b"one");
        write_atomic(&p, b"two", Existing::Replace).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 1, "{names:?}");
    }

    #[test]
    fn a_staged_folder_replaces_the_old_one_whole_or_not_at_all() {
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("out");
        std::fs::create_dir(&dest).unwrap();
        std::fs::write(dest.join("old.txt"), b"old").unwrap();
        // Dropped without a commit: the old folder is intact and the staging folder gone.
        {
            let s = StagedDir::new(&dest).unwrap();
            std::fs::write(s.path().join("new.txt"), b"new").unwrap();
        }
        assert!(dest.join("old.txt").exists() && !dest.join("new.txt").exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        // Committed: exactly the new contents.
        let s = StagedDir::new(&dest).unwrap();
        std::fs::write(s.path().join("new.txt"), b"new").unwrap();
        s.commit().unwrap();
        assert!(!dest.join("old.txt").exists() && dest.join("new.txt").exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        // Appending starts from the old files.
        let s = StagedDir::new(&dest).unwrap();
        s.seed_from_dest().unwrap();
        assert!(s.path().join("new.txt").exists());
    }

    #[test]
    fn stale_staging_folders_of_dead_processes_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("out");
        // A pid above the kernel's maximum is never alive.
        let stale = dir.path().join(".out.virl-staging-4999999-0");
        std::fs::create_dir(&stale).unwrap();
        let s = StagedDir::new(&dest).unwrap();
        assert!(!stale.exists());
        drop(s);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn special_files_and_oversized_files_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let e = read_regular(dir.path(), 10).unwrap_err().to_string();
        assert!(e.contains("a folder"), "{e}");
        let big = dir.path().join("big");
        std::fs::write(&big, vec![b'x'; 100]).unwrap();
        assert!(read_regular(&big, 99).unwrap_err().to_string().contains("100 bytes"));
        assert_eq!(read_regular(&big, 100).unwrap().len(), 100);
        #[cfg(target_os = "linux")]
        {
            let e = read_regular(Path::new("/dev/zero"), 10).unwrap_err().to_string();
            assert!(e.contains("not a regular file"), "{e}");
        }
    }
}
