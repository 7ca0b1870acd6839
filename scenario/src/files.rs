//! The files a user names, as inputs and outputs: only regular files are read or replaced.
//!
//! Opening a FIFO for reading blocks until some process opens it for writing, for ever if none
//! does; a device can be endless (`/dev/zero`) or have side effects when opened; a socket
//! cannot be opened at all. So an input is checked with `stat` before it is opened, opened
//! with `O_NONBLOCK` (which cannot block on a FIFO and changes nothing for a regular file) and
//! checked again on the open descriptor, so that a path swapped in between cannot block
//! either. An output that exists is replaced only if it is a regular file.
//!
//! Every rig crate that reads a file the user names goes through [`open_input`]; the lowest
//! crate that reads one (the scenario) holds it.

use std::fs::{File, FileType, Metadata};
use std::io;
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::Path;

/// What `file_type` is, in words, when it is not a regular file.
pub fn not_regular(file_type: FileType) -> Option<&'static str> {
    Some(if file_type.is_file() {
        return None;
    } else if file_type.is_dir() {
        "a directory"
    } else if file_type.is_fifo() {
        "a FIFO (named pipe)"
    } else if file_type.is_socket() {
        "a socket"
    } else if file_type.is_char_device() {
        "a character device"
    } else if file_type.is_block_device() {
        "a block device"
    } else if file_type.is_symlink() {
        "a symbolic link"
    } else {
        "not a file"
    })
}

/// The error for a path that is `what` (from [`not_regular`]).
fn refused(what: &str) -> io::Error {
    io::Error::new(
        io::ErrorKind::InvalidInput,
        format!("is {what}, not a regular file"),
    )
}

fn check(meta: &Metadata) -> io::Result<()> {
    not_regular(meta.file_type()).map_or(Ok(()), |what| Err(refused(what)))
}

/// Opens `path` for reading if it is a regular file (a symbolic link to one is one). Anything
/// else is an [`io::ErrorKind::InvalidInput`] error saying what the path is, before anything
/// could block on it.
pub fn open_input(path: &Path) -> io::Result<File> {
    check(&std::fs::metadata(path)?)?;
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)?;
    check(&file.metadata()?)?;
    Ok(file)
}

/// Checks that `path`, which is to be replaced, is a regular file: `Ok(false)` when nothing is
/// there, `Ok(true)` for a regular file, an [`io::ErrorKind::InvalidInput`] error saying what
/// it is otherwise (a device, a FIFO, a socket, a directory, or a symbolic link to nothing).
pub fn replaceable(path: &Path) -> io::Result<bool> {
    match std::fs::metadata(path) {
        Ok(meta) => check(&meta).map(|()| true),
        Err(e) if e.kind() == io::ErrorKind::NotFound => match std::fs::symlink_metadata(path) {
            Ok(_) => Err(refused("a symbolic link to a file that does not exist")),
            Err(_) => Ok(false),
        },
        Err(e) => Err(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Read;

    #[test]
    fn only_regular_files_are_opened() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("a.toml");
        std::fs::write(&file, "x").unwrap();
        let mut text = String::new();
        open_input(&file)
            .unwrap()
            .read_to_string(&mut text)
            .unwrap();
        assert_eq!(text, "x");
        let link = dir.path().join("link.toml");
        std::os::unix::fs::symlink(&file, &link).unwrap();
        assert!(open_input(&link).is_ok());
        // A character device is only looked at, never opened here.
        for (path, what) in [
            (Path::new("/dev/null"), "is a character device"),
            (dir.path(), "is a directory"),
        ] {
            let e = open_input(path).unwrap_err();
            assert_eq!(e.kind(), io::ErrorKind::InvalidInput, "{path:?}");
            assert!(e.to_string().starts_with(what), "{path:?}: {e}");
            let e = replaceable(path).unwrap_err();
            assert!(e.to_string().starts_with(what), "{path:?}: {e}");
        }
        let fifo = dir.path().join("f.toml");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        assert!(made.unwrap().success());
        let e = open_input(&fifo).unwrap_err();
        assert_eq!(e.to_string(), "is a FIFO (named pipe), not a regular file");
        assert!(replaceable(&fifo).is_err());
        let socket = dir.path().join("s.sock");
        let _listener = std::os::unix::net::UnixListener::bind(&socket).unwrap();
        assert!(
            open_input(&socket)
                .unwrap_err()
                .to_string()
                .starts_with("is a socket")
        );
        assert!(replaceable(&file).unwrap());
        assert!(!replaceable(&dir.path().join("none")).unwrap());
        let dangling = dir.path().join("dangling");
        std::os::unix::fs::symlink(dir.path().join("none"), &dangling).unwrap();
        assert!(
            replaceable(&dangling)
                .unwrap_err()
                .to_string()
                .contains("symbolic link to a file that does not exist")
        );
    }
}
