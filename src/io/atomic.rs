//! Output files written atomically (a temporary file in the same folder,
//! then a rename) so an interrupted run never leaves a truncated result, and
//! never over one of the command's inputs.

use super::FileError;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Refuse an output path that names the same file as one of the inputs
/// (`(role, path)` pairs), whatever the spelling of the paths.
pub fn check_not_input(output: &Path, inputs: &[(&str, &Path)]) -> Result<(), FileError> {
    let out = match std::fs::canonicalize(output) {
        Ok(p) => p,
        Err(_) => return Ok(()), // does not exist yet: cannot be an input
    };
    for (role, input) in inputs {
        if let Ok(inp) = std::fs::canonicalize(input) {
            if inp == out {
                return Err(FileError::WouldOverwrite {
                    path: output.display().to_string(),
                    role: role.to_string(),
                });
            }
        }
    }
    Ok(())
}

/// Refuse, before any work, an output whose folder does not exist or that
/// names a folder.
pub fn check_writable(output: &Path) -> Result<(), FileError> {
    let dir = match output.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let problem = if output.is_dir() {
        Some("it is a folder; name a file".to_string())
    } else if !dir.is_dir() {
        Some(format!("the folder '{}' does not exist", dir.display()))
    } else {
        None
    };
    if let Some(message) = problem {
        return Err(FileError::Content {
            path: output.display().to_string(),
            message: format!("cannot write here: {message}"),
        });
    }
    // The folder may exist and still refuse a new file: try one.
    let probe = temporary(output);
    match std::fs::File::create(&probe) {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(source) => Err(FileError::Write {
            path: output.display().to_string(),
            source,
        }),
    }
}

/// The temporary file an output is written to before its rename:
/// `.NAME.hexcal-tmp-PID` in the output's folder.
fn temporary(path: &Path) -> PathBuf {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    dir.join(format!(".{name}.hexcal-tmp-{}", std::process::id()))
}

/// Remove the temporaries of `path` that a killed run left, unless their
/// process is still alive (Linux: its `/proc` entry; elsewhere none are
/// removed).
fn remove_stale(path: &Path) {
    let tmp = temporary(path);
    let (Some(dir), Some(own)) = (tmp.parent(), tmp.file_name()) else {
        return;
    };
    let own = own.to_string_lossy();
    let Some(prefix) = own.rsplit_once('-').map(|(p, _)| format!("{p}-")) else {
        return;
    };
    if !Path::new("/proc/self").exists() {
        return;
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = name.strip_prefix(&prefix) else {
            continue;
        };
        if pid.parse::<u32>().is_ok() && !Path::new("/proc").join(pid).exists() {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// An output written to its temporary file and not yet renamed into
/// place; dropped uncommitted, the temporary is removed.
pub struct Staged {
    tmp: PathBuf,
    path: PathBuf,
}

impl Staged {
    /// Rename the temporary into place (on failure, dropping it removes
    /// the temporary).
    pub fn commit(mut self) -> Result<(), FileError> {
        std::fs::rename(&self.tmp, &self.path).map_err(|source| FileError::Write {
            path: self.path.display().to_string(),
            source,
        })?;
        self.tmp = PathBuf::new();
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.tmp.as_os_str().is_empty() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Write `bytes` to `path`'s temporary file, to be renamed into place by
/// [`Staged::commit`] once every output of a command is written.
pub fn stage(path: &Path, bytes: &[u8]) -> Result<Staged, FileError> {
    stage_streamed(path, |f| f.write_all(bytes))
}

/// [`stage`] streaming what `write` produces.
pub fn stage_streamed(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<Staged, FileError> {
    stage_with(path, 1 << 16, |f| write(f))
}

/// Write what `write` produces to `path`'s temporary file (stale ones of
/// dead runs removed first), through a buffer of `buffer` bytes; dropped
/// on error, the temporary is removed.
fn stage_with(
    path: &Path,
    buffer: usize,
    write: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<()>,
) -> Result<Staged, FileError> {
    remove_stale(path);
    let tmp = temporary(path);
    let staged = Staged {
        tmp: tmp.clone(),
        path: path.to_path_buf(),
    };
    let result = (|| {
        let mut f = std::io::BufWriter::with_capacity(buffer, std::fs::File::create(&tmp)?);
        write(&mut f)?;
        // No fsync: the rename makes the write atomic for every reader and
        // against an interrupted run; flushing to the disk (1 to 2 ms, more
        // than a small calibration) guards only against a power cut.
        f.into_inner().map_err(|e| e.into_error())?;
        Ok(())
    })();
    result.map_err(|source| FileError::Write {
        path: path.display().to_string(),
        source,
    })?;
    Ok(staged)
}

/// Write `bytes` to `path` through a temporary file and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    write_atomic_parts(path, &[bytes])
}

/// Write the concatenation of `parts` to `path` through a temporary file
/// and a rename.
pub fn write_atomic_parts(path: &Path, parts: &[&[u8]]) -> Result<(), FileError> {
    let size: usize = parts.iter().map(|p| p.len()).sum();
    write_atomic_with(path, size.clamp(8192, 1 << 20), |f| {
        parts.iter().try_for_each(|p| f.write_all(p))
    })
}

/// Write to `path` through a temporary file and a rename, streaming what
/// `write` produces (a large report is never held as text).
pub fn write_atomic_streamed(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), FileError> {
    write_atomic_with(path, 1 << 16, |f| write(f))
}

fn write_atomic_with(
    path: &Path,
    buffer: usize,
    write: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> std::io::Result<()>,
) -> Result<(), FileError> {
    stage_with(path, buffer, write)?.commit()
}
