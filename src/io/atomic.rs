//! Output files written atomically (a temporary file in the same folder,
//! then a rename) so an interrupted run never leaves a truncated result, and
//! never over one of the command's inputs.

use super::FileError;
use std::io::Write;
use std::path::Path;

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
    match problem {
        None => Ok(()),
        Some(message) => Err(FileError::Content {
            path: output.display().to_string(),
            message: format!("cannot write here: {message}"),
        }),
    }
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
    let err = |source| FileError::Write {
        path: path.display().to_string(),
        source,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.hexcal-tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = std::io::BufWriter::with_capacity(buffer, std::fs::File::create(&tmp)?);
        write(&mut f)?;
        // No fsync: the rename makes the write atomic for every reader and
        // against an interrupted run; flushing to the disk (1 to 2 ms, more
        // than a small calibration) guards only against a power cut.
        f.into_inner().map_err(|e| e.into_error())?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(err(e));
    }
    Ok(())
}
