//! The one way every command writes a file, and the one rule for the paths it writes to.
//!
//! The rule ([`check_output`]), applied to every output flag while the command line is
//! parsed, before anything runs:
//! - a path that does not exist is made (a file's folder must exist);
//! - a regular file where a file is wanted, or a directory where a folder is wanted, is
//!   written (a file replaced whole, a folder's own outputs replaced; recordings are never
//!   overwritten, see `state::record`);
//! - anything else is refused: a directory where a file is wanted, a file where a folder is
//!   wanted, and any device, FIFO or socket;
//! - a symbolic link is written through: the rule applies to what it points to, and
//!   [`write_atomic`] replaces the target, never the link; a link to nothing is refused.

use std::io::Write;
use std::path::{Path, PathBuf};

/// What an output path should name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputKind {
    /// A file (`--out FILE`, `--log`, `--mcap`).
    File,
    /// A folder to write files in (`--out DIR`, `--rosbag`, `--mcap-dir`).
    Dir,
}

/// Why an output path is refused (the caller names the flag).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OutputPathError {
    /// A directory where a file is wanted.
    #[error("is a directory; give a file's path")]
    IsDir,
    /// A file where a folder is wanted.
    #[error("is a file, not a directory")]
    NotDir,
    /// A device, FIFO or socket: never written, never replaced.
    #[error("is {0}, not a regular file: pipesnake writes only regular files")]
    Special(&'static str),
    /// A symbolic link whose target does not exist.
    #[error("is a symbolic link to nothing ({0})")]
    Dangling(String),
    /// A file's folder does not exist.
    #[error("no directory {0}")]
    NoParent(String),
    /// A file's folder is a file.
    #[error("{0} is a file, not a directory")]
    ParentNotDir(String),
    /// The path's metadata cannot be read (permissions).
    #[error("cannot be inspected: {0}")]
    Unreadable(String),
}

/// What a non-regular, non-directory file is, in words.
fn special_kind(t: std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// The rule of this module's docs for one output path.
pub fn check_output(path: &Path, kind: OutputKind) -> Result<(), OutputPathError> {
    match std::fs::symlink_metadata(path) {
        Err(e)
            if matches!(
                e.kind(),
                std::io::ErrorKind::NotFound | std::io::ErrorKind::NotADirectory
            ) =>
        {
            if kind == OutputKind::File
                && let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty())
            {
                match std::fs::metadata(dir) {
                    Ok(m) if m.is_dir() => {}
                    Ok(_) => return Err(OutputPathError::ParentNotDir(dir.display().to_string())),
                    Err(_) => return Err(OutputPathError::NoParent(dir.display().to_string())),
                }
            }
            Ok(())
        }
        Err(e) => Err(OutputPathError::Unreadable(e.to_string())),
        Ok(link) => {
            let meta = if link.file_type().is_symlink() {
                std::fs::metadata(path).map_err(|_| {
                    OutputPathError::Dangling(
                        std::fs::read_link(path)
                            .map_or_else(|e| e.to_string(), |t| t.display().to_string()),
                    )
                })?
            } else {
                link
            };
            match (kind, meta.is_file(), meta.is_dir()) {
                (OutputKind::File, true, _) | (OutputKind::Dir, _, true) => Ok(()),
                (OutputKind::File, _, true) => Err(OutputPathError::IsDir),
                (OutputKind::Dir, true, _) => Err(OutputPathError::NotDir),
                _ => Err(OutputPathError::Special(special_kind(meta.file_type()))),
            }
        }
    }
}

/// Where a write to `path` lands: the target of a symbolic link (written through), else
/// `path` itself. Fails on a path that is not, or does not point to, a regular file.
pub fn write_target(path: &Path) -> std::io::Result<PathBuf> {
    check_output(path, OutputKind::File)
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidInput, e.to_string()))?;
    let is_link = std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink());
    if is_link {
        std::fs::canonicalize(path)
    } else {
        Ok(path.to_path_buf())
    }
}

/// Writes `bytes` to `path` through a temporary file beside it (`name.ext.tmp~`), synced and
/// renamed over `path`, so a reader (or an interrupted run) never sees half a file. On an
/// error the temporary file is removed and `path` is untouched. A symbolic link is written
/// through (its target replaced); a device, FIFO, socket or directory is refused.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let path = write_target(path)?;
    let tmp = path.with_extension(format!(
        "{}.tmp~",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    let res = std::fs::File::create(&tmp)
        .and_then(|mut f| f.write_all(bytes).and_then(|_| f.sync_all()))
        .and_then(|_| std::fs::rename(&tmp, &path));
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res
}

/// Creates (or truncates) a file written as a command runs (rows appended as they finish),
/// under the same rule: through a symbolic link, never onto a device, FIFO or socket.
pub fn create_output(path: &Path) -> std::io::Result<std::fs::File> {
    std::fs::File::create(write_target(path)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("pipesnake-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn mkfifo(p: &Path) {
        let ok = std::process::Command::new("mkfifo")
            .arg(p)
            .status()
            .unwrap()
            .success();
        assert!(ok, "mkfifo {}", p.display());
    }

    #[test]
    fn whole_or_not_at_all() {
        let dir = scratch("atomic");
        let p = dir.join("a.csv");
        write_atomic(&p, b"one\n").unwrap();
        write_atomic(&p, b"two\n").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "two\n");
        assert!(!dir.join("a.csv.tmp~").exists());
        // Into a folder that does not exist: an error, nothing left behind.
        let q = dir.join("missing").join("b.csv");
        assert!(write_atomic(&q, b"x").is_err());
        assert!(!q.exists() && !dir.join("missing").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_rule_for_each_kind_of_path() {
        use std::os::unix::fs::FileTypeExt;
        let dir = scratch("rule");
        let file = dir.join("f.txt");
        std::fs::write(&file, "precious\n").unwrap();
        let fifo = dir.join("fifo");
        mkfifo(&fifo);
        let link = dir.join("link.txt");
        std::os::unix::fs::symlink(&file, &link).unwrap();
        let dangling = dir.join("dangling");
        std::os::unix::fs::symlink(dir.join("nothing"), &dangling).unwrap();
        let dir_link = dir.join("dirlink");
        std::os::unix::fs::symlink(&dir, &dir_link).unwrap();
        let new = dir.join("new.txt");
        use OutputKind::{Dir, File};
        assert_eq!(check_output(&new, File), Ok(()));
        assert_eq!(check_output(&new, Dir), Ok(()));
        assert_eq!(check_output(&file, File), Ok(()));
        assert_eq!(check_output(&file, Dir), Err(OutputPathError::NotDir));
        assert_eq!(check_output(&dir, File), Err(OutputPathError::IsDir));
        assert_eq!(check_output(&dir, Dir), Ok(()));
        assert_eq!(
            check_output(&fifo, File),
            Err(OutputPathError::Special("a FIFO"))
        );
        assert_eq!(
            check_output(&fifo, Dir),
            Err(OutputPathError::Special("a FIFO"))
        );
        assert_eq!(check_output(&link, File), Ok(()));
        assert_eq!(check_output(&dir_link, Dir), Ok(()));
        assert_eq!(check_output(&dir_link, File), Err(OutputPathError::IsDir));
        assert!(matches!(
            check_output(&dangling, File),
            Err(OutputPathError::Dangling(_))
        ));
        assert!(matches!(
            check_output(&dir.join("nope").join("x"), File),
            Err(OutputPathError::NoParent(_))
        ));
        assert!(matches!(
            check_output(&file.join("x"), File),
            Err(OutputPathError::ParentNotDir(_))
        ));
        // /dev/null is a character device on every Linux.
        assert_eq!(
            check_output(Path::new("/dev/null"), File),
            Err(OutputPathError::Special("a character device"))
        );

        // Written through a link: the target changes, the link stays a link.
        write_atomic(&link, b"new\n").unwrap();
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "new\n");
        // A FIFO is neither written nor replaced (opening it to write would block: refused
        // before that).
        assert!(write_atomic(&fifo, b"x").is_err());
        assert!(create_output(&fifo).is_err());
        assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
        assert!(!dir.join("fifo.tmp~").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
