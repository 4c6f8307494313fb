//! File formats: robot files (TOML), pose and measurement files (CSV), and
//! safe output (atomic writes that never replace an input). Every error
//! names the file, the line (and column or key) and what was expected.

pub mod atomic;
pub mod method_file;
pub mod robot_file;
pub mod table;

/// An error reading or writing one of hexcal's files.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// The file could not be opened or read.
    #[error("{path}: cannot read: {source}")]
    Read {
        /// File path.
        path: String,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The file could not be written.
    #[error("{path}: cannot write: {source}")]
    Write {
        /// File path.
        path: String,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The content is wrong at a place in the file.
    #[error("{path}:{line}{}: {message}", column.map(|c| format!(":{c}")).unwrap_or_default())]
    At {
        /// File path.
        path: String,
        /// 1-based line.
        line: usize,
        /// 1-based column (character), when known.
        column: Option<usize>,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The content is wrong as a whole (no single place).
    #[error("{path}: {message}")]
    Content {
        /// File path.
        path: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The output would replace one of the command's inputs.
    #[error("refusing to write {path}: it is also an input of this command ({role}); choose another output path")]
    WouldOverwrite {
        /// Output path.
        path: String,
        /// Which input it is.
        role: String,
    },
}

/// 1-based line and column (in characters) of a byte offset in a text.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..text.floor_char_boundary(offset)];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |s| s.chars().count()) + 1;
    (line, col)
}
