//! File formats: robot files (TOML), pose and measurement files (CSV), and
//! safe output (atomic writes that never replace an input). Every error
//! names the file, the line (and column or key) and what was expected.

pub mod atomic;
pub mod join;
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

/// A TOML file's text and label: byte offsets become `file:line:col`
/// errors, and values are checked with the key they belong to.
pub(crate) struct Checker<'a> {
    /// The file's label in messages.
    pub path: &'a str,
    /// Its text.
    pub text: &'a str,
}

impl Checker<'_> {
    /// An error at byte `offset`.
    pub fn at(&self, offset: usize, message: String) -> FileError {
        let (line, column) = line_column(self.text, offset);
        FileError::At {
            path: self.path.to_string(),
            line,
            column: Some(column),
            message,
        }
    }

    /// Finite numbers under `key`.
    pub fn finite<const N: usize>(
        &self,
        key: &str,
        v: &toml::Spanned<[f64; N]>,
    ) -> Result<[f64; N], FileError> {
        if let Some(x) = v.get_ref().iter().find(|x| !x.is_finite()) {
            return Err(self.at(
                v.span().start,
                format!("key '{key}': expected finite numbers, found {x}"),
            ));
        }
        Ok(*v.get_ref())
    }

    /// A finite number under `key`.
    pub fn scalar(&self, key: &str, v: &toml::Spanned<f64>) -> Result<f64, FileError> {
        let x = *v.get_ref();
        if !x.is_finite() {
            return Err(self.at(
                v.span().start,
                format!("key '{key}': expected a finite number, found {x}"),
            ));
        }
        Ok(x)
    }

    /// `[min, max]` with `min <= max` under `key`.
    pub fn range(&self, key: &str, v: &toml::Spanned<[f64; 2]>) -> Result<[f64; 2], FileError> {
        let r = self.finite(key, v)?;
        if r[0] > r[1] {
            return Err(self.at(
                v.span().start,
                format!(
                    "key '{key}': expected [min, max] with min <= max, found [{}, {}]",
                    r[0], r[1]
                ),
            ));
        }
        Ok(r)
    }

    /// Deserialize the text; syntax and type errors name line and column,
    /// and the key they are under when the error sits in a value.
    pub fn parse<T: serde::de::DeserializeOwned>(&self) -> Result<T, FileError> {
        toml::from_str(self.text).map_err(|e| match e.span() {
            Some(s) => {
                let message = match self.key_at(s.start) {
                    Some(key) if !e.message().contains(&key) => {
                        format!("key '{key}': {}", e.message())
                    }
                    _ => e.message().to_string(),
                };
                self.at(s.start, message)
            }
            None => FileError::Content {
                path: self.path.to_string(),
                message: e.message().to_string(),
            },
        })
    }

    /// The dotted key whose value contains byte `offset` (`limits.stroke`,
    /// `leg.a`), from the key on its line and the table header above.
    fn key_at(&self, offset: usize) -> Option<String> {
        let offset = self.text.floor_char_boundary(offset.min(self.text.len()));
        let start = self.text[..offset].rfind('\n').map_or(0, |i| i + 1);
        let line = &self.text[start..];
        let line = &line[..line.find('\n').unwrap_or(line.len())];
        let (key, _) = line.split_once('=')?;
        if offset - start <= key.len() {
            return None; // the error is in the key itself
        }
        let key = key.trim().trim_matches('"');
        let table = self.text[..start]
            .lines()
            .rev()
            .map(str::trim)
            .find(|l| l.starts_with('['))
            .map(|l| l.trim_matches(|c| c == '[' || c == ']').trim().to_string());
        Some(match table {
            Some(t) if !t.is_empty() => format!("{t}.{key}"),
            _ => key.to_string(),
        })
    }

    /// The `format` key must be `expected`.
    pub fn format_tag(&self, tag: &toml::Spanned<String>, expected: &str) -> Result<(), FileError> {
        if tag.get_ref() == expected {
            return Ok(());
        }
        Err(self.at(
            tag.span().start,
            format!(
                "key 'format': expected \"{expected}\", found \"{}\"",
                tag.get_ref()
            ),
        ))
    }
}
