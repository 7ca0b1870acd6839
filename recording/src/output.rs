//! Where a recording is written, so that no file is ever destroyed by accident.
//!
//! * Whatever exists under the output's name is replaced only if it is a regular file (never a
//!   device, a FIFO, a socket, a directory or a dangling symbolic link, even with `force`).
//! * Without `force`, the output must not exist. It is created exclusively (`O_CREAT|O_EXCL`),
//!   so two rigs given the same output can never both write it: the second is refused.
//! * With `force` and an existing output, the new recording is written beside it, under
//!   `NAME.PID.partial`, and takes the output's name by an atomic rename once the run has
//!   started ([`Output::start`], called at the first plant state). From then on the name holds
//!   the new recording, which stays recoverable however the recorder ends. If no run starts
//!   (no peers, interrupted while waiting), [`Output::abandon`] removes the partial file and
//!   the old recording is left exactly as it was.
//! * A recorder that fails before its run started removes the file it created
//!   ([`Output::abandon`] again): nothing is left that looks like a recording of a run.

use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};

use crate::RecordingError;

/// The file a recording is being written to.
#[derive(Debug)]
pub struct Output {
    path: PathBuf,
    /// While the new recording still waits beside the old one: its name.
    partial: Option<PathBuf>,
    started: bool,
}

impl Output {
    /// Creates the file to write the recording of `path` into (see the module docs).
    pub fn create(path: &Path, force: bool) -> Result<(Self, File), RecordingError> {
        let create = |p: &Path| {
            File::create_new(p).map_err(|cause| RecordingError::Create {
                path: p.to_path_buf(),
                cause,
            })
        };
        if path.is_dir() {
            return Err(RecordingError::Directory {
                path: path.to_path_buf(),
            });
        }
        match File::create_new(path) {
            Ok(file) => {
                return Ok((
                    Self {
                        path: path.to_path_buf(),
                        partial: None,
                        started: false,
                    },
                    file,
                ));
            }
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {
                // A device, a FIFO, a socket or a link to nothing is never replaced.
                if let Err(cause) = scenario::files::replaceable(path) {
                    return Err(RecordingError::NotRegular {
                        path: path.to_path_buf(),
                        cause,
                    });
                }
                if !force {
                    return Err(RecordingError::Exists {
                        path: path.to_path_buf(),
                    });
                }
            }
            Err(cause) => {
                return Err(RecordingError::Create {
                    path: path.to_path_buf(),
                    cause,
                });
            }
        }
        let name = path
            .file_name()
            .map_or("recording".into(), |n| n.to_string_lossy().into_owned());
        let partial = path.with_file_name(format!("{name}.{}.partial", std::process::id()));
        let file = create(&partial)?;
        Ok((
            Self {
                path: path.to_path_buf(),
                partial: Some(partial),
                started: false,
            },
            file,
        ))
    }

    /// The output as the user named it.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Where the recording is on disk now: the output, or the partial file beside it.
    pub fn on_disk(&self) -> &Path {
        self.partial.as_deref().unwrap_or(&self.path)
    }

    /// Whether the recording is written beside an existing file it is to replace.
    pub fn replaces(&self) -> bool {
        self.partial.is_some()
    }

    /// The run has started: a recording written beside an existing output replaces it.
    pub fn start(&mut self) -> io::Result<()> {
        if let Some(partial) = &self.partial {
            std::fs::rename(partial, &self.path)?;
            self.partial = None;
        }
        self.started = true;
        Ok(())
    }

    /// No run started: the file this created is removed (the partial file, or the new
    /// output), and an existing output is left as it was. Does nothing once the run has
    /// started. Returns whether a file was removed.
    pub fn abandon(&mut self) -> bool {
        if self.started {
            return false;
        }
        let removed = std::fs::remove_file(self.on_disk()).is_ok();
        self.partial = None;
        self.started = true;
        removed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    #[test]
    fn an_existing_output_is_refused_and_kept() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("old.mcap");
        std::fs::write(&path, "old").unwrap();
        let e = Output::create(&path, false).unwrap_err();
        assert!(matches!(e, RecordingError::Exists { .. }), "{e}");
        assert!(e.to_string().contains("--force"), "{e}");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
        // Two writers of one new file: the second is refused.
        let fresh = dir.path().join("new.mcap");
        let (mut first, _) = Output::create(&fresh, false).unwrap();
        assert!(matches!(
            Output::create(&fresh, false),
            Err(RecordingError::Exists { .. })
        ));
        // A new output of a run that never started is removed again.
        assert!(first.abandon());
        assert!(!fresh.exists());
    }

    #[test]
    fn with_force_the_old_file_is_replaced_only_once_started() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("old.mcap");
        std::fs::write(&path, "old").unwrap();
        // No run: the old file stays, nothing is left behind.
        let (mut out, mut file) = Output::create(&path, true).unwrap();
        file.write_all(b"new").unwrap();
        assert_ne!(out.on_disk(), path);
        assert!(out.abandon());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        // A run: the new recording takes the name, and the file written on goes on.
        let (mut out, mut file) = Output::create(&path, true).unwrap();
        file.write_all(b"new").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
        out.start().unwrap();
        file.write_all(b"er").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "newer");
        assert_eq!(out.on_disk(), path);
        assert!(!out.abandon());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn with_force_only_a_regular_file_is_replaced() {
        use std::os::unix::fs::FileTypeExt;
        let dir = tempfile::tempdir().unwrap();
        let socket = dir.path().join("s.mcap");
        let _listener = std::os::unix::net::UnixListener::bind(&socket).unwrap();
        let dangling = dir.path().join("d.mcap");
        std::os::unix::fs::symlink(dir.path().join("nowhere"), &dangling).unwrap();
        for (path, what) in [
            (socket.as_path(), "is a socket"),
            (
                dangling.as_path(),
                "symbolic link to a file that does not exist",
            ),
        ] {
            for force in [false, true] {
                let e = Output::create(path, force).unwrap_err();
                assert!(matches!(e, RecordingError::NotRegular { .. }), "{e}");
                assert!(e.to_string().contains(what), "{e}");
            }
        }
        assert!(std::fs::metadata(&socket).unwrap().file_type().is_socket());
        assert!(std::fs::symlink_metadata(&dangling).unwrap().is_symlink());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    }
}
