//! Writing output files safely: a name derived from input (a scenario's name, an env id) is
//! reduced to one plain file name inside the output directory, and every file is written to a
//! temporary sibling and renamed into place, so a failed write (a full disk, a drawing error)
//! leaves the earlier file as it was and no partial file behind.

use softpneu::error::{Error, OutputError, Result};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// The longest file name [`file_name`] returns (bytes, before any suffix the caller adds).
pub const MAX_NAME_LEN: usize = 100;

/// A file name made from untrusted text: ASCII letters, digits, `-`, `_` and `.` kept, anything
/// else (a `/`, `\`, a NUL, a space, non-ASCII) replaced by `_`; no leading `.` (so never `..`,
/// never hidden), never empty, at most [`MAX_NAME_LEN`] bytes. Joined to a directory it always
/// names a file directly inside it.
pub fn file_name(s: &str) -> String {
    let mut out: String =
        s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' { c } else { '_' }).take(MAX_NAME_LEN).collect();
    if out.starts_with('.') {
        out.replace_range(..1, "_");
    }
    if out.is_empty() {
        out.push('_');
    }
    out
}

/// The name of the lock file [`lock_dir`] holds in an output directory.
pub const LOCK_NAME: &str = ".softpneu.lock";

/// An output directory held by this process while it writes its result set (see [`lock_dir`]);
/// released when dropped (and by the system if the process dies).
#[derive(Debug)]
pub struct DirLock {
    _file: std::fs::File,
}

/// Creates `dir` if needed and takes its lock (an advisory lock on `dir/.softpneu.lock`), so
/// that two runs writing into the same directory write their result sets one after the other
/// instead of interleaving files of both: a second run waits, saying so on stderr, until the
/// first has written everything. The lock file is created exclusively and never through a
/// link; one that is not a regular file is an error.
pub fn lock_dir(dir: &Path) -> Result<DirLock> {
    let err = |e: std::io::Error| Error::Output(OutputError::write(dir.display(), e));
    std::fs::create_dir_all(dir).map_err(err)?;
    let path = dir.join(LOCK_NAME);
    let file = match std::fs::OpenOptions::new().write(true).create_new(true).open(&path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
            let meta = std::fs::symlink_metadata(&path).map_err(err)?;
            if !meta.file_type().is_file() {
                return Err(err(std::io::Error::other(format!("{} is not a regular file", path.display()))));
            }
            std::fs::File::open(&path).map_err(err)?
        }
        Err(e) => return Err(err(e)),
    };
    match file.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            eprintln!("waiting for another softpneu run writing into {} to finish", dir.display());
            file.lock().map_err(err)?;
        }
        Err(std::fs::TryLockError::Error(e)) => return Err(err(e)),
    }
    Ok(DirLock { _file: file })
}

/// A file being written: a temporary sibling of its final path (same directory, so the rename
/// is atomic; same extension, for writers that choose the format from it), removed on drop
/// unless [`Staged::commit`] renamed it into place. The temporary is created exclusively
/// (`O_CREAT | O_EXCL`, which never follows a link: a symlink planted under its name makes the
/// creation fail, and another name is drawn) under a name with 64 random bits, so nothing can be
/// planted under it beforehand.
pub struct Staged {
    tmp: PathBuf,
    path: PathBuf,
    file: Option<std::fs::File>,
    done: bool,
}

impl Staged {
    /// Stages a write of `path`: creates its temporary sibling.
    pub fn new(path: &Path) -> Result<Self> {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let name = path.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        let ext = path.extension().map(|e| format!(".{}", e.to_string_lossy())).unwrap_or_default();
        let mut last = None;
        for _ in 0..16 {
            let n = COUNTER.fetch_add(1, Ordering::Relaxed);
            let tmp = path.with_file_name(format!(".{name}.{:016x}{n}.tmp{ext}", rand::random::<u64>()));
            match std::fs::OpenOptions::new().write(true).create_new(true).open(&tmp) {
                Ok(file) => return Ok(Self { tmp, path: path.to_path_buf(), file: Some(file), done: false }),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => last = Some(e),
                Err(e) => return Err(Error::Output(OutputError::write(path.display(), e))),
            }
        }
        Err(Error::Output(OutputError::write(path.display(), last.expect("a creation failed"))))
    }

    /// Where to write (for writers that open the file by its path themselves).
    pub fn temp_path(&self) -> &Path {
        &self.tmp
    }

    /// The temporary, opened for writing (once; `None` after).
    pub fn take_file(&mut self) -> Option<std::fs::File> {
        self.file.take()
    }

    /// Renames the written file into place.
    pub fn commit(mut self) -> Result<()> {
        drop(self.file.take());
        std::fs::rename(&self.tmp, &self.path).map_err(|e| Error::Output(OutputError::write(self.path.display(), e)))?;
        self.done = true;
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.done {
            // Best effort: the temporary may never have been created.
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Writes `path` atomically with `fill` (buffered); on any error the earlier file is intact.
pub fn write_with(path: &Path, fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<()> {
    let mut staged = Staged::new(path)?;
    let err = |e: std::io::Error| Error::Output(OutputError::write(path.display(), e));
    let file = staged.take_file().expect("a new stage holds its file");
    let mut w = std::io::BufWriter::new(file);
    fill(&mut w).map_err(err)?;
    let file = w.into_inner().map_err(|e| err(e.into_error()))?;
    file.sync_all().map_err(err)?;
    drop(file);
    staged.commit()
}

/// Writes `bytes` to `path` atomically.
pub fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    write_with(path, |w| w.write_all(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_from_input_stay_inside_the_directory() {
        for hostile in ["../../etc/passwd", "/tmp/x", "..", ".", "", "a/../b", "C:\\win", "x\0y", "ünï cødé", ".hidden"] {
            let name = file_name(hostile);
            let joined = Path::new("/out").join(&name);
            assert_eq!(joined.parent(), Some(Path::new("/out")), "{hostile:?} gave {name:?}");
            assert!(!name.starts_with('.') && !name.is_empty() && !name.contains('/'), "{hostile:?} gave {name:?}");
        }
        assert_eq!(file_name("extensa_reach-v1.2"), "extensa_reach-v1.2");
        assert!(file_name(&"a".repeat(1000)).len() <= MAX_NAME_LEN);
    }

    #[test]
    fn a_failed_write_leaves_the_earlier_file_and_no_temporary() {
        let dir = std::env::temp_dir().join(format!("softpneu-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("trace.csv");
        write(&path, b"good\n").unwrap();
        let e = write_with(&path, |w| {
            w.write_all(b"partial")?;
            Err(std::io::Error::other("disk full"))
        })
        .unwrap_err();
        assert!(e.to_string().contains("disk full"), "{e}");
        assert_eq!(std::fs::read(&path).unwrap(), b"good\n");
        let left: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(left.len(), 1, "{left:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A symlink planted in the output folder under a temporary's name is never followed: the
    /// temporaries are created exclusively under names no one can predict (the planted links
    /// here cover the names the process id and a counter would give).
    #[cfg(unix)]
    #[test]
    fn a_planted_symlink_is_never_written_through() {
        let dir = std::env::temp_dir().join(format!("softpneu-links-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let outside = dir.with_extension("victim");
        std::fs::write(&outside, b"precious").unwrap();
        for n in 0..64 {
            let planted = dir.join(format!(".trace.csv.{}-{n}.tmp.csv", std::process::id()));
            std::os::unix::fs::symlink(&outside, planted).unwrap();
        }
        let path = dir.join("trace.csv");
        for _ in 0..8 {
            write(&path, b"fresh\n").unwrap();
        }
        assert_eq!(std::fs::read(&outside).unwrap(), b"precious");
        assert_eq!(std::fs::read(&path).unwrap(), b"fresh\n");
        let (a, b) = (Staged::new(&path).unwrap(), Staged::new(&path).unwrap());
        assert_ne!(a.temp_path(), b.temp_path());
        let meta = std::fs::symlink_metadata(a.temp_path()).unwrap();
        assert!(meta.file_type().is_file(), "the temporary is a plain file, created at once");
        drop((a, b));
        let left = std::fs::read_dir(&dir).unwrap().count();
        assert_eq!(left, 65, "only the planted links and the result remain");
        std::fs::remove_dir_all(&dir).unwrap();
        std::fs::remove_file(&outside).unwrap();
    }
}
