//! Safe output files: every file fastrod writes appears whole or not at all.
//!
//! An [`AtomicFile`] is written in the target's own folder and renamed over the target only
//! when it is complete and synced ([`AtomicFile::commit`]). Until then the target is
//! untouched: an error, a panic, or a dropped `AtomicFile` leaves nothing behind. On Linux
//! the data goes into an unnamed file (`O_TMPFILE`), so even a killed process (SIGKILL,
//! power loss) leaves no partial file: the kernel frees an unnamed file with its last
//! descriptor. It gets a name only at commit, as a hidden `.<name>.<pid>.<n>.tmp` linked and
//! renamed over the target within microseconds. Where the file system has no `O_TMPFILE`
//! (other systems, some network file systems), the hidden temporary file is used from the
//! start; it is removed on error, panic and drop, and only a kill can leave it.
//!
//! [`check_distinct`] refuses an output path that names one of the command's inputs (the
//! input would be replaced by the output).

use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::IoError;

static COUNTER: AtomicU64 = AtomicU64::new(0);

fn io_err(path: &Path, source: std::io::Error) -> IoError {
    IoError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// The folder a file lives in (`.` for a bare file name).
fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// A hidden name next to `path` for the file being written.
fn temp_name(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map_or_else(|| "output".into(), |n| n.to_string_lossy().into_owned());
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    folder_of(path).join(format!(".{name}.{}.{n}.tmp", std::process::id()))
}

enum Temp {
    /// An unnamed `O_TMPFILE` file in the target's folder.
    #[cfg(target_os = "linux")]
    Unnamed,
    /// A hidden named file, removed unless committed.
    Named(PathBuf),
}

/// A file being written: `Write + Seek`, invisible under its name until
/// [`commit`](Self::commit).
pub struct AtomicFile {
    file: Option<BufWriter<File>>,
    temp: Temp,
    target: PathBuf,
}

impl AtomicFile {
    /// Starts writing `path` (in `path`'s folder, which must exist).
    ///
    /// # Errors
    /// [`IoError::Io`] when the folder cannot be written or `path` is a folder.
    pub fn create(path: &Path) -> Result<AtomicFile, IoError> {
        if path.is_dir() {
            return Err(io_err(
                path,
                std::io::Error::new(
                    std::io::ErrorKind::IsADirectory,
                    "this is a folder: give a file name",
                ),
            ));
        }
        let folder = folder_of(path);
        #[cfg(target_os = "linux")]
        {
            use std::os::unix::fs::OpenOptionsExt;
            let unnamed = std::fs::OpenOptions::new()
                .write(true)
                .read(true)
                .mode(0o666)
                .custom_flags(libc::O_TMPFILE)
                .open(&folder);
            if let Ok(file) = unnamed {
                return Ok(AtomicFile {
                    file: Some(BufWriter::with_capacity(1 << 20, file)),
                    temp: Temp::Unnamed,
                    target: path.to_path_buf(),
                });
            }
        }
        let temp = temp_name(path);
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&temp)
            .map_err(|e| {
                io_err(
                    path,
                    if e.kind() == std::io::ErrorKind::NotFound {
                        std::io::Error::new(
                            e.kind(),
                            format!("the folder `{}` does not exist", folder.display()),
                        )
                    } else {
                        e
                    },
                )
            })?;
        Ok(AtomicFile {
            file: Some(BufWriter::with_capacity(1 << 20, file)),
            temp: Temp::Named(temp),
            target: path.to_path_buf(),
        })
    }

    /// The file it will become.
    #[must_use]
    pub fn target(&self) -> &Path {
        &self.target
    }

    fn writer(&mut self) -> &mut BufWriter<File> {
        self.file.as_mut().expect("not committed yet")
    }

    /// Flushes, syncs and renames the file over its target (replacing an older file of
    /// that name), then syncs the folder.
    ///
    /// # Errors
    /// [`IoError::Io`]; the target is then unchanged and the temporary file removed.
    pub fn commit(mut self) -> Result<(), IoError> {
        let target = self.target.clone();
        let writer = self.file.take().expect("committed once");
        let file = writer
            .into_inner()
            .map_err(|e| io_err(&target, e.into_error()))?;
        file.sync_all().map_err(|e| io_err(&target, e))?;
        match &self.temp {
            #[cfg(target_os = "linux")]
            Temp::Unnamed => {
                use std::os::unix::ffi::OsStrExt;
                use std::os::unix::io::AsRawFd;
                let temp = temp_name(&target);
                let fd_path = format!("/proc/self/fd/{}\0", file.as_raw_fd());
                let mut temp_c = temp.as_os_str().as_bytes().to_vec();
                temp_c.push(0);
                // SAFETY: both paths are NUL-terminated byte strings that live across the call.
                let rc = unsafe {
                    libc::linkat(
                        libc::AT_FDCWD,
                        fd_path.as_ptr().cast(),
                        libc::AT_FDCWD,
                        temp_c.as_ptr().cast(),
                        libc::AT_SYMLINK_FOLLOW,
                    )
                };
                if rc != 0 {
                    return Err(io_err(&target, std::io::Error::last_os_error()));
                }
                if let Err(e) = std::fs::rename(&temp, &target) {
                    let _ = std::fs::remove_file(&temp);
                    return Err(io_err(&target, e));
                }
            }
            Temp::Named(temp) => {
                std::fs::rename(temp, &target).map_err(|e| io_err(&target, e))?;
                self.temp = Temp::Named(PathBuf::new());
            }
        }
        drop(file);
        // the rename is durable once the folder is synced (best effort: not every
        // file system lets a folder be opened for it)
        if let Ok(dir) = File::open(folder_of(&target)) {
            let _ = dir.sync_all();
        }
        Ok(())
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.writer().write(buf)
    }

    fn write_all(&mut self, buf: &[u8]) -> std::io::Result<()> {
        self.writer().write_all(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.writer().flush()
    }
}

impl Seek for AtomicFile {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.writer().seek(pos)
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if let Temp::Named(temp) = &self.temp
            && !temp.as_os_str().is_empty()
        {
            self.file.take();
            let _ = std::fs::remove_file(temp);
        }
    }
}

/// Writes `path` atomically with `fill`, which writes the whole content.
///
/// # Errors
/// [`IoError::Io`] from creating, filling or committing; nothing is left at `path` (an
/// older file of that name stays as it was).
pub fn write_atomic(
    path: &Path,
    fill: impl FnOnce(&mut AtomicFile) -> std::io::Result<()>,
) -> Result<(), IoError> {
    let mut file = AtomicFile::create(path)?;
    fill(&mut file).map_err(|e| io_err(path, e))?;
    file.commit()
}

/// Writes `bytes` to `path` atomically.
///
/// # Errors
/// As [`write_atomic`].
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    write_atomic(path, |f| f.write_all(bytes))
}

/// The absolute form of `path` with symbolic links resolved as far as it exists (the
/// output of a command need not exist yet).
fn resolved(path: &Path) -> PathBuf {
    if let Ok(p) = path.canonicalize() {
        return p;
    }
    let folder = folder_of(path);
    let folder = folder.canonicalize().unwrap_or(folder);
    match path.file_name() {
        Some(n) => folder.join(n),
        None => folder,
    }
}

/// Refuses an output path that names one of `inputs` (the same file, however spelled):
/// writing it would replace an input with the output.
///
/// # Errors
/// [`IoError::Invalid`] naming both and the fix.
pub fn check_distinct(output: &Path, inputs: &[&Path]) -> Result<(), IoError> {
    let out = resolved(output);
    for input in inputs {
        if resolved(input) == out {
            return Err(IoError::Invalid {
                path: output.display().to_string(),
                message: format!(
                    "the output would replace the input `{}`; choose another output name (--out)",
                    input.display()
                ),
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn commit_replaces_and_error_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.txt");
        write_bytes(&p, b"first").unwrap();
        write_bytes(&p, b"second").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"second");
        let e = write_atomic(&p, |f| {
            f.write_all(b"partial")?;
            Err(std::io::Error::other("disk on fire"))
        });
        assert!(e.is_err());
        assert_eq!(std::fs::read(&p).unwrap(), b"second");
        assert_eq!(names(dir.path()), ["out.txt"]);
        let q = dir.path().join("new.txt");
        let e = write_atomic(&q, |_| Err(std::io::Error::other("no")));
        assert!(e.is_err());
        assert_eq!(names(dir.path()), ["out.txt"]);
    }

    #[test]
    fn a_panic_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.bin");
        let r = std::panic::catch_unwind(|| {
            let mut f = AtomicFile::create(&p).unwrap();
            f.write_all(&[7; 4096]).unwrap();
            panic!("in the middle");
        });
        assert!(r.is_err());
        assert!(names(dir.path()).is_empty());
    }

    #[test]
    fn missing_folder_and_folder_targets_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let e = write_bytes(&dir.path().join("no/such/x.npz"), b"x").unwrap_err();
        assert!(e.to_string().contains("x.npz"), "{e}");
        let e = write_bytes(dir.path(), b"x").unwrap_err();
        assert!(e.to_string().contains("folder"), "{e}");
    }

    #[test]
    fn distinct_outputs() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.npz");
        std::fs::write(&a, b"x").unwrap();
        let spelled = dir.path().join(".").join("a.npz");
        let e = check_distinct(&spelled, &[&a]).unwrap_err();
        assert!(e.to_string().contains("replace the input"), "{e}");
        check_distinct(&dir.path().join("b.npz"), &[&a]).unwrap();
    }
}
