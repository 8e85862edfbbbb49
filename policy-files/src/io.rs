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
/// [`Outputs::commit`] (or [`Staged::commit`]) renames it into place. A streamed output (a
/// trace written as a run goes) owns its `Staged` as its `Write`.
pub struct Staged {
    file: Temp,
    dest: PathBuf,
}

/// A staged file while it is written, and once it is written, flushed and closed (so a
/// command with many outputs, a render's frames, holds no file open per output).
enum Temp {
    Open(tempfile::NamedTempFile),
    Closed(tempfile::TempPath),
    /// Only while [`Staged::close`] swaps one for the other.
    Swapping,
}

impl Staged {
    /// Starts the output `dest`: refuses a destination that exists and is not a regular
    /// file (a device, FIFO or directory), and a folder that cannot hold files, before
    /// anything is written.
    pub fn new(dest: &Path) -> Result<Staged, FileError> {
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
        let mut builder = tempfile::Builder::new();
        builder.prefix(&prefix).suffix(".tmp");
        // A temporary is private (0600); the output gets what a plain create would give it
        // (0666 less the umask), since it is renamed, not copied.
        #[cfg(unix)]
        builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666));
        let file = builder
            .tempfile_in(dir)
            .map_err(|e| FileError::new(dest, format!("cannot write here: {e}")))?;
        Ok(Staged {
            file: Temp::Open(file),
            dest: dest.to_path_buf(),
        })
    }

    /// Where the file goes.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Flushes this one output to disk and renames it into place.
    pub fn commit(mut self) -> Result<(), FileError> {
        self.sync()?;
        self.place()
    }

    fn sync(&mut self) -> Result<(), FileError> {
        match &mut self.file {
            Temp::Open(f) => f
                .as_file_mut()
                .sync_all()
                .map_err(|e| FileError::new(&self.dest, e.to_string())),
            Temp::Closed(_) | Temp::Swapping => Ok(()),
        }
    }

    /// Flushes the file to disk and closes it; it stays staged.
    fn close(&mut self) -> Result<(), FileError> {
        self.sync()?;
        self.file = match std::mem::replace(&mut self.file, Temp::Swapping) {
            Temp::Open(f) => Temp::Closed(f.into_temp_path()),
            other => other,
        };
        Ok(())
    }

    fn place(self) -> Result<(), FileError> {
        let dest = self.dest;
        let placed = match self.file {
            Temp::Open(f) => f.persist(&dest).map(drop).map_err(|e| e.error),
            Temp::Closed(p) => p.persist(&dest).map_err(|e| e.error),
            Temp::Swapping => Err(std::io::Error::other("the staged file was lost")),
        };
        placed.map_err(|e| FileError::new(&dest, e.to_string()))
    }
}
impl Write for Staged {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match &mut self.file {
            // The file itself: the temporary's name stays out of error messages.
            Temp::Open(f) => f.as_file_mut().write(buf),
            _ => Err(std::io::Error::other("the staged file is already closed")),
        }
    }
    fn flush(&mut self) -> std::io::Result<()> {
        match &mut self.file {
            Temp::Open(f) => f.as_file_mut().flush(),
            _ => Ok(()),
        }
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
    /// Folders made for these outputs, deepest last: removed again (when empty) unless the
    /// outputs are committed.
    made_dirs: Vec<PathBuf>,
    committed: bool,
}

impl Outputs {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Starts the output `dest`; write to it with `std::io::Write` (see [`Staged::new`]).
    /// The same destination twice in one set is refused.
    pub fn create(&mut self, dest: &Path) -> Result<&mut Staged, FileError> {
        let staged = Staged::new(dest)?;
        self.add(staged)?;
        Ok(self.staged.last_mut().expect("just pushed"))
    }

    /// Adds an output started on its own (a streamed one, given back by its writer).
    pub fn add(&mut self, staged: Staged) -> Result<(), FileError> {
        if self.staged.iter().any(|s| s.dest == staged.dest) {
            return Err(FileError::new(
                &staged.dest,
                "is named twice as an output of this command",
            ));
        }
        self.staged.push(staged);
        Ok(())
    }

    /// Stages `bytes` as the whole content of `dest` (flushed to disk and closed now, so
    /// many outputs hold no open files).
    pub fn write(&mut self, dest: &Path, bytes: &[u8]) -> Result<(), FileError> {
        let staged = self.create(dest)?;
        staged
            .write_all(bytes)
            .map_err(|e| FileError::new(dest, e.to_string()))?;
        staged.close()
    }

    /// Writes `bytes` as the whole content of `dest`, staged before by [`Outputs::create`]
    /// (so a bad destination was refused before the command's work), and closes it.
    pub fn fill(&mut self, dest: &Path, bytes: &[u8]) -> Result<(), FileError> {
        let staged = self
            .staged
            .iter_mut()
            .find(|s| s.dest == dest)
            .ok_or_else(|| FileError::new(dest, "was not staged as an output"))?;
        staged
            .write_all(bytes)
            .map_err(|e| FileError::new(dest, e.to_string()))?;
        staged.close()
    }

    /// Makes the folder `dir` and its missing parents for outputs to go into; the folders
    /// made are removed again if the set is dropped without a commit (and still empty).
    pub fn create_dir_all(&mut self, dir: &Path) -> Result<(), FileError> {
        let mut missing = Vec::new();
        let mut at = Some(dir);
        while let Some(d) = at.filter(|d| !d.as_os_str().is_empty()) {
            match std::fs::metadata(d) {
                Ok(meta) if meta.is_dir() => break,
                Ok(_) => return Err(FileError::new(d, "exists and is not a folder")),
                Err(_) => missing.push(d.to_path_buf()),
            }
            at = d.parent();
        }
        for d in missing.into_iter().rev() {
            std::fs::create_dir(&d).map_err(|e| FileError::new(&d, e.to_string()))?;
            self.made_dirs.push(d);
        }
        Ok(())
    }

    /// The destinations staged so far, in order.
    pub fn destinations(&self) -> impl Iterator<Item = &Path> {
        self.staged.iter().map(|s| s.dest.as_path())
    }

    /// Flushes every staged file to disk and renames each into place. If any step fails,
    /// the files already renamed by this call are removed again and the temporaries are
    /// deleted, so the command leaves none of its outputs.
    pub fn commit(mut self) -> Result<(), FileError> {
        let mut staged = std::mem::take(&mut self.staged);
        for s in &mut staged {
            s.sync()?;
        }
        let mut placed: Vec<PathBuf> = Vec::new();
        for s in staged {
            let dest = s.dest.clone();
            if let Err(e) = s.place() {
                for p in &placed {
                    let _ = std::fs::remove_file(p);
                }
                return Err(e);
            }
            placed.push(dest);
        }
        self.committed = true;
        Ok(())
    }
}

impl Drop for Outputs {
    fn drop(&mut self) {
        // Temporaries first, so the folders they were in are empty.
        self.staged.clear();
        if !self.committed {
            for d in self.made_dirs.iter().rev() {
                let _ = std::fs::remove_dir(d);
            }
        }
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
