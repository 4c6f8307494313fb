//! Lines and fields of a delimited text file: `\n` or `\r\n` line ends
//! (line numbers count both the same), a delimiter detected from the
//! header, and fields with optional double quotes.

use crate::io::FileError;
use std::io::{BufRead, Read};

/// The longest line read (bytes, without its end): a measurement row or
/// header of thousands of columns fits many times over; a file without line
/// ends, or not a text table, is refused with bounded memory.
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// The error for a line longer than [`MAX_LINE_BYTES`].
pub fn line_too_long(label: &str, line: usize) -> FileError {
    FileError::At {
        path: label.to_string(),
        line,
        column: None,
        message: format!(
            "the line is longer than {} MiB: expected a text table with one row per line (is this the right file?)",
            MAX_LINE_BYTES >> 20
        ),
    }
}

/// A streaming line reader that keeps the 1-based number of the current
/// line.
pub(super) struct Lines<R> {
    reader: R,
    buf: Vec<u8>,
    line: usize,
    consumed: usize,
    label: String,
}

impl<R: BufRead> Lines<R> {
    /// Lines of `reader`; `label` names the file in errors.
    pub fn new(reader: R, label: &str) -> Self {
        Lines {
            reader,
            buf: Vec::with_capacity(256),
            line: 0,
            consumed: 0,
            label: label.to_string(),
        }
    }

    /// Advance to the next line; `false` at the end of the file.
    pub fn advance(&mut self) -> Result<bool, FileError> {
        self.buf.clear();
        let n = (&mut self.reader)
            .take(MAX_LINE_BYTES as u64 + 3)
            .read_until(b'\n', &mut self.buf)
            .map_err(|source| FileError::Read {
                path: self.label.clone(),
                source,
            })?;
        if n == 0 {
            return Ok(false);
        }
        self.consumed += n;
        self.line += 1;
        if n > MAX_LINE_BYTES + 2 {
            return Err(line_too_long(&self.label, self.line));
        }
        if self.buf.last() == Some(&b'\n') {
            self.buf.pop();
        }
        if self.buf.last() == Some(&b'\r') {
            self.buf.pop();
        }
        if self.line == 1 && self.buf.starts_with(&[0xEF, 0xBB, 0xBF]) {
            self.buf.drain(..3); // UTF-8 byte-order mark
        }
        Ok(true)
    }

    /// The current line's bytes (without its line end).
    pub fn bytes(&self) -> &[u8] {
        &self.buf
    }

    /// The reader, positioned after the current line.
    pub fn into_inner(self) -> R {
        self.reader
    }

    /// Bytes read so far, through the current line's end.
    pub fn consumed(&self) -> usize {
        self.consumed
    }

    /// The current line's 1-based number.
    pub fn number(&self) -> usize {
        self.line
    }

    /// The current line as text (invalid UTF-8 is an error naming the line).
    pub fn text(&self) -> Result<&str, FileError> {
        std::str::from_utf8(&self.buf).map_err(|e| FileError::At {
            path: self.label.clone(),
            line: self.line,
            column: None,
            message: format!(
                "not UTF-8 text (byte {}): expected a text file",
                e.valid_up_to() + 1
            ),
        })
    }
}

/// Whether a line is blank or a `#` comment.
pub(super) fn is_blank_or_comment(line: &[u8]) -> bool {
    let t = line.trim_ascii();
    t.is_empty() || t[0] == b'#'
}

/// The delimiter of a header line: the most frequent of `,`, tab and `;`
/// outside quotes, `,` when none occurs.
pub(super) fn detect_delimiter(header: &[u8]) -> u8 {
    let mut counts = [(b',', 0usize), (b'\t', 0), (b';', 0)];
    let mut quoted = false;
    for &b in header {
        if b == b'"' {
            quoted = !quoted;
        } else if !quoted {
            for c in counts.iter_mut() {
                if b == c.0 {
                    c.1 += 1;
                }
            }
        }
    }
    counts
        .iter()
        .max_by_key(|c| c.1)
        .filter(|c| c.1 > 0)
        .map_or(b',', |c| c.0)
}

/// The name of a delimiter in messages.
pub(super) fn delimiter_name(d: u8) -> &'static str {
    match d {
        b',' => "comma",
        b'\t' => "tab",
        b';' => "semicolon",
        _ => "delimiter",
    }
}

/// Split a line into fields: byte ranges with surrounding spaces and
/// double quotes removed (a quoted field may hold the delimiter; `""` in it
/// is one quote, kept as two bytes here since numbers never hold quotes).
pub(super) fn split(line: &[u8], delim: u8, out: &mut Vec<(usize, usize)>) {
    out.clear();
    let mut start = 0;
    let mut quoted = false;
    // Only quotes and delimiters matter: found by the vector search.
    for i in memchr::memchr2_iter(b'"', delim, line) {
        if line[i] == b'"' {
            quoted = !quoted;
        } else if !quoted {
            out.push(trim(line, start, i));
            start = i + 1;
        }
    }
    out.push(trim(line, start, line.len()));
}

fn trim(line: &[u8], mut a: usize, mut b: usize) -> (usize, usize) {
    while a < b && line[a].is_ascii_whitespace() {
        a += 1;
    }
    while b > a && line[b - 1].is_ascii_whitespace() {
        b -= 1;
    }
    if b >= a + 2 && line[a] == b'"' && line[b - 1] == b'"' {
        a += 1;
        b -= 1;
    }
    (a, b)
}

/// The fields of a line as strings (for headers; invalid UTF-8 is replaced).
pub(super) fn fields(line: &[u8], delim: u8) -> Vec<String> {
    let mut r = Vec::new();
    split(line, delim, &mut r);
    r.iter()
        .map(|&(a, b)| String::from_utf8_lossy(&line[a..b]).into_owned())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crlf_and_lf_count_lines_the_same() {
        let text = b"a,b\r\n1,2\r\n\r\n3,4";
        let mut l = Lines::new(&text[..], "t");
        let mut seen = Vec::new();
        while l.advance().unwrap() {
            seen.push((l.number(), l.bytes().to_vec()));
        }
        assert_eq!(seen.len(), 4);
        assert_eq!(seen[3], (4, b"3,4".to_vec()));
        assert_eq!(seen[1].1, b"1,2".to_vec());
    }

    #[test]
    fn delimiters_and_quotes() {
        assert_eq!(detect_delimiter(b"L1;L2;L3"), b';');
        assert_eq!(detect_delimiter(b"L1\tL2"), b'\t');
        assert_eq!(detect_delimiter(b"\"a;b\",c"), b',');
        assert_eq!(detect_delimiter(b"x"), b',');
        assert_eq!(fields(b" \"a,b\" , c ,", b','), vec!["a,b", "c", ""]);
    }
}
