//! Reading the files asmc is given, which a pull request can contain: a
//! path may name a FIFO (opening it would wait for a writer for ever), a
//! device such as `/dev/zero` (reading it never ends), or a directory may
//! hold symbolic links that lead back into itself. Every read here opens
//! without blocking, takes regular files only and stops at a size cap;
//! every walk here leaves symlinked directories alone.

use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

fn invalid(message: String) -> std::io::Error {
    std::io::Error::new(std::io::ErrorKind::InvalidInput, message)
}

/// Opens `path` for reading if it is a regular file (a link to one is
/// followed), without waiting on a FIFO.
pub fn open_regular(path: &Path) -> std::io::Result<File> {
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NONBLOCK);
    }
    let file = options.open(path)?;
    if !file.metadata()?.is_file() {
        return Err(invalid("not a regular file".into()));
    }
    Ok(file)
}

/// Why [`read_capped`] gave no bytes.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// More bytes than the cap (at least `size`; the file may grow while
    /// it is read).
    #[error("{size} bytes, more than the {cap} this file may have")]
    TooLarge { size: u64, cap: u64 },
    /// Not a regular file, or the read failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

impl From<ReadError> for std::io::Error {
    fn from(e: ReadError) -> Self {
        match e {
            ReadError::Io(e) => e,
            too_large => invalid(too_large.to_string()),
        }
    }
}

/// The bytes of the regular file at `path`, refused past `cap` bytes.
pub fn read_capped(path: &Path, cap: u64) -> Result<Vec<u8>, ReadError> {
    let file = open_regular(path)?;
    let size = file.metadata()?.len();
    if size > cap {
        return Err(ReadError::TooLarge { size, cap });
    }
    read_capped_from(file, cap, size)
}

/// The bytes of `reader` (a pipe, standard input), refused past `cap`
/// bytes; `size_hint` is what to reserve.
pub fn read_capped_from(reader: impl Read, cap: u64, size_hint: u64) -> Result<Vec<u8>, ReadError> {
    let mut bytes = Vec::with_capacity(size_hint.min(cap) as usize);
    reader.take(cap + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > cap {
        return Err(ReadError::TooLarge {
            size: bytes.len() as u64,
            cap,
        });
    }
    Ok(bytes)
}

/// As [`read_capped`], as UTF-8 text.
pub fn read_text_capped(path: &Path, cap: u64) -> std::io::Result<String> {
    String::from_utf8(read_capped(path, cap)?).map_err(|_| invalid("not UTF-8 text".into()))
}

/// Every file under `dir` whose extension is one of `exts`, sorted.
/// Symlinked directories are not entered (two links to each other once
/// made a walk exponential); symlinked files are taken.
pub fn files_under(dir: &Path, exts: &[&str]) -> std::io::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d)? {
            let entry = entry?;
            let path = entry.path();
            if entry.file_type()?.is_dir() {
                stack.push(path);
            } else if path
                .extension()
                .is_some_and(|e| exts.iter().any(|x| e == *x))
                && path.is_file()
            {
                out.push(path);
            }
        }
    }
    out.sort();
    Ok(out)
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;

    #[test]
    fn fifos_devices_and_large_files_are_refused_without_waiting() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("mesh.stl");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        assert!(read_capped(&fifo, 100).is_err());
        assert!(read_capped(Path::new("/dev/zero"), 100).is_err());
        let link = dir.path().join("zero");
        std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
        assert!(read_capped(&link, 100).is_err());
        let big = dir.path().join("big");
        std::fs::write(&big, vec![b'x'; 101]).unwrap();
        assert!(read_capped(&big, 100).is_err());
        assert_eq!(read_capped(&big, 101).unwrap().len(), 101);
    }

    #[test]
    fn walks_do_not_enter_symlinked_directories() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a");
        std::fs::create_dir(&a).unwrap();
        std::fs::write(a.join("x.asm"), "").unwrap();
        std::os::unix::fs::symlink(&a, a.join("loop")).unwrap();
        std::os::unix::fs::symlink(dir.path(), a.join("up")).unwrap();
        assert_eq!(
            files_under(dir.path(), &["asm"]).unwrap(),
            vec![a.join("x.asm")]
        );
    }
}
