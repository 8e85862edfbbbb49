//! The files a user hands a command and the files a command leaves behind.
//!
//! Reading: [`read_input`] takes regular files only, so a FIFO or a device named by mistake
//! is refused up front instead of blocking the command forever, and it caps the size so a
//! wrong path (a disk image, `/dev/zero` behind a link) cannot exhaust memory.
//! [`read_policy_image`] takes a policy image as `.kpol` bytes or as Intel HEX alike.
//!
//! Writing: [`Outputs`] stages every file of a command beside its destination and renames
//! them into place only when all were written, so a failing command (a full disk, a bad
//! path) leaves neither temporary files nor a part of its outputs. Every error names its
//! file.

use std::fmt;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// A file that could not be read or written, with the reason in words.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileError {
    /// The file as the user named it.
    pub path: PathBuf,
    /// What is wrong with it.
    pub reason: String,
}

impl FileError {
    /// An error about `path`.
    pub fn new(path: &Path, reason: impl Into<String>) -> Self {
        FileError {
            path: path.to_path_buf(),
            reason: reason.into(),
        }
    }
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.reason)
    }
}

impl std::error::Error for FileError {}

/// Largest policy file read: a HEX of the whole flash is about 90 KiB.
pub const MAX_POLICY_FILE_BYTES: u64 = 1 << 20;

/// Refuses anything at `path` that is not a regular file (a directory, FIFO, socket or
/// device), without opening it. Links are followed.
pub fn require_regular_file(path: &Path) -> Result<std::fs::Metadata, FileError> {
    let meta = std::fs::metadata(path).map_err(|e| FileError::new(path, e.to_string()))?;
    if meta.is_dir() {
        return Err(FileError::new(path, "is a directory, not a file"));
    }
    if !meta.is_file() {
        return Err(FileError::new(
            path,
            "is not a regular file (a FIFO, device or socket): give a file",
        ));
    }
    Ok(meta)
}

/// The bytes of the regular file at `path`, at most `max_bytes` of them.
pub fn read_input(path: &Path, max_bytes: u64) -> Result<Vec<u8>, FileError> {
    let meta = require_regular_file(path)?;
    let too_big = |n: u64| {
        FileError::new(
            path,
            format!("is {n} bytes, more than the {max_bytes} this command reads"),
        )
    };
    if meta.len() > max_bytes {
        return Err(too_big(meta.len()));
    }
    let file = std::fs::File::open(path).map_err(|e| FileError::new(path, e.to_string()))?;
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // One byte over the cap tells a file that grew since `metadata` from one that did not.
    file.take(max_bytes + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| FileError::new(path, e.to_string()))?;
    if bytes.len() as u64 > max_bytes {
        return Err(too_big(bytes.len() as u64));
    }
    Ok(bytes)
}

/// The text of the regular file at `path` (UTF-8), at most `max_bytes` long.
pub fn read_input_text(path: &Path, max_bytes: u64) -> Result<String, FileError> {
    String::from_utf8(read_input(path, max_bytes)?)
        .map_err(|e| FileError::new(path, format!("is not UTF-8 text: {e}")))
}

/// Whether `bytes` read as Intel HEX: the first character that is not white space is `:`.
/// An image starts with its magic `KPOL`, so the two cannot be confused.
pub fn looks_like_hex(bytes: &[u8]) -> bool {
    bytes
        .iter()
        .find(|b| !b.is_ascii_whitespace())
        .is_some_and(|&b| b == b':')
}

/// A policy image from `path`: the bytes of a `.kpol` file, or the image stored at the
/// Kilobot policy region of an Intel HEX file (as `export` writes `policy.hex`). The image
/// itself is not checked here; its parser says what is wrong with it.
pub fn read_policy_image(path: &Path) -> Result<Vec<u8>, FileError> {
    let bytes = read_input(path, MAX_POLICY_FILE_BYTES)?;
    let named_hex = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("hex"));
    if !looks_like_hex(&bytes) {
        if named_hex {
            return Err(FileError::new(
                path,
                "is named .hex but is not Intel HEX (its first record must start with ':')",
            ));
        }
        return Ok(bytes);
    }
    let text = std::str::from_utf8(&bytes)
        .map_err(|e| FileError::new(path, format!("is not Intel HEX text: {e}")))?;
    crate::hex::decode_region(text).map_err(|e| FileError::new(path, e.to_string()))
}

/// One output being written: a temporary file beside its destination, removed unless
/// [`Outputs::commit`] renames it into place.
pub struct Staged {
    file: tempfile::NamedTempFile,
    dest: PathBuf,
}

impl Staged {
    /// Where the file goes.
    pub fn dest(&self) -> &Path {
        &self.dest
    }
}

impl Write for Staged {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.file.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

/// The outputs of one command, all or nothing.
///
/// Each file is written to a hidden temporary beside its destination; nothing is renamed
/// until [`Outputs::commit`], and dropping the set (a `?` on the way out, a panic) deletes
/// every temporary. A destination that exists but is not a regular file is refused before
/// anything is written, so an output can never replace a device or a directory.
#[derive(Default)]
pub struct Outputs {
    staged: Vec<Staged>,
}

impl Outputs {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Starts the output `dest`; write to it with [`Outputs::file`] or `std::io::Write`.
    pub fn create(&mut self, dest: &Path) -> Result<&mut Staged, FileError> {
        if let Ok(meta) = std::fs::symlink_metadata(dest) {
            if meta.file_type().is_symlink() {
                require_regular_file(dest)?;
            } else if !meta.is_file() {
                return Err(FileError::new(
                    dest,
                    "exists and is not a regular file: give a file path to write",
                ));
            }
        }
        let name = dest
            .file_name()
            .ok_or_else(|| FileError::new(dest, "names no file to write"))?;
        let dir = match dest.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        let mut prefix = std::ffi::OsString::from(".");
        prefix.push(name);
        prefix.push(".");
        let file = tempfile::Builder::new()
            .prefix(&prefix)
            .suffix(".tmp")
            .tempfile_in(dir)
            .map_err(|e| FileError::new(dest, format!("cannot write here: {e}")))?;
        self.staged.push(Staged {
            file,
            dest: dest.to_path_buf(),
        });
        Ok(self.staged.last_mut().expect("just pushed"))
    }

    /// Stages `bytes` as the whole content of `dest`.
    pub fn write(&mut self, dest: &Path, bytes: &[u8]) -> Result<(), FileError> {
        let staged = self.create(dest)?;
        staged
            .file
            .write_all(bytes)
            .map_err(|e| FileError::new(dest, e.to_string()))
    }

    /// The destinations staged so far, in order.
    pub fn destinations(&self) -> impl Iterator<Item = &Path> {
        self.staged.iter().map(|s| s.dest.as_path())
    }

    /// Flushes every staged file to disk and renames each into place. If any step fails,
    /// the files already renamed by this call are removed again and the temporaries are
    /// deleted, so the command leaves none of its outputs.
    pub fn commit(self) -> Result<(), FileError> {
        let mut staged = self.staged;
        for s in &mut staged {
            s.file
                .as_file_mut()
                .sync_all()
                .map_err(|e| FileError::new(&s.dest, e.to_string()))?;
        }
        let mut placed: Vec<PathBuf> = Vec::new();
        for s in staged {
            let dest = s.dest;
            if let Err(e) = s.file.persist(&dest) {
                for p in &placed {
                    let _ = std::fs::remove_file(p);
                }
                return Err(FileError::new(&dest, e.error.to_string()));
            }
            placed.push(dest);
        }
        Ok(())
    }
}

/// Writes `bytes` to `dest` all or nothing (one-file [`Outputs`]).
pub fn write_atomic(dest: &Path, bytes: &[u8]) -> Result<(), FileError> {
    let mut out = Outputs::new();
    out.write(dest, bytes)?;
    out.commit()
}

#[cfg(test)]
mod tests;
