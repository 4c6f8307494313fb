//! CSV output: a header, convention directives, and numbers written in
//! their shortest form that reads back exactly (pose files rounded to
//! [`POSE_ROUNDING`]).

use super::columns::POSE_COLUMNS;
use super::convention::{PoseFormat, POSE_ROUNDING};
use crate::robot::Pose;
use std::fmt::Write as _;

/// Text of a CSV file under construction.
#[derive(Default)]
pub struct CsvText {
    text: String,
    buf: ryu::Buffer,
    round: Option<Rounding>,
}

/// A rounding step, prepared once per file: cells below `1e6` in
/// magnitude are rounded to a multiple of `1 / k`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Rounding {
    /// `round(1 / step)`.
    k: f64,
    /// For `k = 10^d` (`d` up to 9): such cells are written in fixed
    /// point ([`push_fixed`]).
    fixed: Option<Fixed>,
}

/// Fixed point with `digits` decimals.
#[derive(Clone, Copy, Debug)]
struct Fixed {
    /// `d`.
    digits: usize,
    /// The least `|n|` written in fixed point: `10^(d - 5)`, at least 1
    /// (`|n| / 10^d >= 1e-5`).
    least: f64,
}

impl Rounding {
    /// The prepared form of `step`.
    pub(super) fn new(step: f64) -> Rounding {
        const POWERS: [f64; 10] = [1.0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9];
        let k = (1.0 / step).round();
        Rounding {
            k,
            fixed: POWERS.iter().position(|&p| p == k).map(|d| Fixed {
                digits: d,
                least: 10_f64.powi(d as i32 - 5).max(1.0),
            }),
        }
    }
}

impl CsvText {
    /// An empty file; `round` rounds every cell to that step.
    pub fn new(round: Option<f64>) -> CsvText {
        CsvText {
            text: String::new(),
            buf: ryu::Buffer::new(),
            round: round.map(Rounding::new),
        }
    }

    /// Room for `bytes` more bytes of text (no effect on the text).
    pub fn reserve(&mut self, bytes: usize) {
        self.text.reserve(bytes);
    }

    /// Append comment lines (each given line gets `# `).
    pub fn comment(&mut self, text: &str) {
        for line in text.lines() {
            let _ = writeln!(self.text, "# {line}");
        }
    }

    /// Append raw text (e.g. convention directives).
    pub fn raw(&mut self, text: &str) {
        self.text.push_str(text);
    }

    /// Append the header line.
    pub fn header(&mut self, names: &[String]) {
        self.text.push_str(&names.join(","));
        self.text.push('\n');
    }

    /// Append a row of numbers, a NaN as an empty cell (a reflector not
    /// seen).
    pub fn row_with_gaps(&mut self, cells: &[f64]) {
        for (k, &x) in cells.iter().enumerate() {
            if k > 0 {
                self.text.push(',');
            }
            if !x.is_nan() {
                push_number(&mut self.text, &mut self.buf, x, self.round);
            }
        }
        self.text.push('\n');
    }

    /// Append a row of numbers.
    pub fn row(&mut self, cells: &[f64]) {
        for (k, &x) in cells.iter().enumerate() {
            if k > 0 {
                self.text.push(',');
            }
            push_number(&mut self.text, &mut self.buf, x, self.round);
        }
        self.text.push('\n');
    }

    /// Append a row of numbers followed by words (`true`, `false`).
    pub fn row_then_words(&mut self, cells: &[f64], words: &[&str]) {
        for (k, &x) in cells.iter().enumerate() {
            if k > 0 {
                self.text.push(',');
            }
            push_number(&mut self.text, &mut self.buf, x, self.round);
        }
        for w in words {
            self.text.push(',');
            self.text.push_str(w);
        }
        self.text.push('\n');
    }

    /// The text.
    pub fn finish(self) -> String {
        self.text
    }
}

/// Write `x` in its shortest exact form (`8`, not `8.0`; `0`, not `-0`),
/// rounded first when `round` is given.
pub(super) fn push_number(
    out: &mut String,
    buf: &mut ryu::Buffer,
    x: f64,
    round: Option<Rounding>,
) {
    let x = match round {
        Some(rounding) if x.abs() < 1e6 => {
            let n = round_small(x * rounding.k);
            if let Some(fixed) = rounding.fixed {
                if push_fixed(out, n, fixed) {
                    return;
                }
            }
            n / rounding.k
        }
        _ => x,
    };
    if x == 0.0 {
        out.push('0');
        return;
    }
    if !x.is_finite() {
        out.push_str(if x.is_nan() {
            "nan"
        } else if x > 0.0 {
            "inf"
        } else {
            "-inf"
        });
        return;
    }
    let s = buf.format_finite(x);
    out.push_str(s.strip_suffix(".0").unwrap_or(s));
}

/// `y.round()` (half away from zero) without the library call when `|y| <
/// 2^52`: `y - trunc(y)` is then exact. Pose rounding called it seven
/// times a row.
fn round_small(y: f64) -> f64 {
    if !(y.abs() < 4_503_599_627_370_496.0) {
        return y.round();
    }
    let t = y as i64 as f64;
    let frac = y - t;
    if frac >= 0.5 {
        t + 1.0
    } else if frac <= -0.5 {
        t - 1.0
    } else {
        // Keeps the sign of zero, as `round` does.
        t.copysign(y)
    }
}

/// Write `n / 10^d` for an integer `n` (`d` up to 9) in fixed point,
/// trailing zeros dropped, when that is the shortest form, that is what
/// `ryu` writes for `n / 10^d` rounded to a double; `false`, writing
/// nothing, otherwise. It is, for `1e-5 <= |n / 10^d| < 1e6` (below, `ryu`
/// writes an exponent): `n / 10^d` has at most 15 significant digits, and
/// distinct decimals of 15 digits or fewer are distinct doubles, so no
/// shorter decimal reads back to the same double.
fn push_fixed(out: &mut String, n: f64, f: Fixed) -> bool {
    if !(n.abs() >= f.least && n.abs() < 1e15) {
        return false;
    }
    // Exact: an integer below 2^53.
    let n = n as i64;
    let (int, mut frac) = div_pow10(n.unsigned_abs(), f.digits);
    // Sign, integer part, point and the `d` decimals, in one buffer.
    let mut text = [0_u8; 32];
    let mut len = usize::from(n < 0);
    text[0] = b'-';
    let mut digits = itoa::Buffer::new();
    let int = digits.format(int).as_bytes();
    text[len..len + int.len()].copy_from_slice(int);
    len += int.len();
    if frac > 0 {
        text[len] = b'.';
        for slot in text[len + 1..len + 1 + f.digits].iter_mut().rev() {
            *slot = b'0' + (frac % 10) as u8;
            frac /= 10;
        }
        len += 1 + f.digits;
        while text[len - 1] == b'0' {
            len -= 1;
        }
    }
    // SAFETY: every byte written is an ASCII digit, `-` or `.` (checking
    // it took a tenth of the writer's time).
    out.push_str(unsafe { std::str::from_utf8_unchecked(&text[..len]) });
    true
}

/// `(a / 10^d, a % 10^d)` for `d` up to 9, by constant divisors (a 64-bit
/// division by a variable took a fifth of the writer's time).
fn div_pow10(a: u64, d: usize) -> (u64, u64) {
    macro_rules! by {
        ($p:expr) => {
            (a / $p, a % $p)
        };
    }
    match d {
        0 => (a, 0),
        1 => by!(10),
        2 => by!(100),
        3 => by!(1_000),
        4 => by!(10_000),
        5 => by!(100_000),
        6 => by!(1_000_000),
        7 => by!(10_000_000),
        8 => by!(100_000_000),
        _ => by!(1_000_000_000),
    }
}

/// Format a CSV: header then rows, numbers written so they read back exactly.
pub fn write_csv(header: &[String], rows: impl IntoIterator<Item = Vec<f64>>) -> String {
    let mut t = CsvText::new(None);
    t.header(header);
    for row in rows {
        t.row(&row);
    }
    t.finish()
}

/// Pose-file text for a list of poses in hexcal's default conventions.
pub fn poses_to_csv(poses: &[Pose]) -> String {
    poses_text(poses, &PoseFormat::default())
}

/// Pose-file text in a format: directives, header, rows rounded to
/// [`POSE_ROUNDING`].
pub fn poses_text(poses: &[Pose], format: &PoseFormat) -> String {
    let mut t = CsvText::new(Some(POSE_ROUNDING));
    t.raw(&format.conventions.directives());
    t.header(&format.columns());
    let mut cells = Vec::with_capacity(7);
    for p in poses {
        cells.clear();
        format.cells(p, &mut cells);
        t.row(&cells);
    }
    t.finish()
}

/// The default pose columns as strings.
pub fn pose_columns() -> Vec<String> {
    POSE_COLUMNS.iter().map(|s| s.to_string()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_short_and_exact() {
        let mut s = String::new();
        let mut b = ryu::Buffer::new();
        for (x, want) in [(8.0, "8"), (-0.0, "0"), (0.1, "0.1"), (1e-7, "1e-7")] {
            s.clear();
            push_number(&mut s, &mut b, x, None);
            assert_eq!(s, want);
        }
        s.clear();
        push_number(
            &mut s,
            &mut b,
            7.999999999999998,
            Some(Rounding::new(POSE_ROUNDING)),
        );
        assert_eq!(s, "8");
        s.clear();
        push_number(
            &mut s,
            &mut b,
            612.123456789012,
            Some(Rounding::new(POSE_ROUNDING)),
        );
        assert_eq!(s, "612.123456789");
    }

    /// The rounded path's output without the fixed-point writer.
    fn by_ryu(x: f64, step: f64) -> String {
        let mut s = String::new();
        let k = (1.0 / step).round();
        let r = if x.abs() < 1e6 {
            (x * k).round() / k
        } else {
            x
        };
        push_number(&mut s, &mut ryu::Buffer::new(), r, None);
        s
    }

    /// Fixed point gives what `ryu` gives, byte for byte, over 200,000
    /// numbers from 1e-12 to 1e7 of both signs (tiny ones, integers,
    /// values on the rounding grid and half-way between its points), for
    /// steps 1e-9, 1e-6 and 1e-3; and it is used (not `ryu`) for most.
    #[test]
    fn fixed_point_equals_the_shortest_form() {
        let mut rng = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut s, mut b) = (String::new(), ryu::Buffer::new());
        let mut fixed = 0;
        for i in 0..200_000 {
            let u = next();
            let mag = 10f64.powf(-12.0 + 19.0 * next());
            let mut x = if u < 0.5 { -mag } else { mag };
            match i % 4 {
                1 => x = x.round(),
                2 => x = (x * 1e9).round() / 1e9,
                3 => x = ((x * 1e9).round() + 0.5) / 1e9,
                _ => {}
            }
            assert_eq!(round_small(x * 1e9).to_bits(), (x * 1e9).round().to_bits());
            for step in [POSE_ROUNDING, 1e-6, 1e-3] {
                s.clear();
                push_number(&mut s, &mut b, x, Some(Rounding::new(step)));
                assert_eq!(s, by_ryu(x, step), "{x:e} at step {step}");
                let k = (1.0 / step).round();
                if x.abs() < 1e6 {
                    let f = Rounding::new(step).fixed.expect("a power of ten");
                    let fits = ((x * k).round() / k).abs() >= 1e-5;
                    assert_eq!(push_fixed(&mut String::new(), (x * k).round(), f), fits);
                    fixed += usize::from(fits);
                }
            }
        }
        // The rounding without the library call, to the bit (sign of zero
        // included), on and beside the halves.
        for y in [
            0.5,
            -0.5,
            1.5,
            -2.5,
            -0.0,
            0.49999999999999994,
            -0.3,
            4.5e15,
            1e300,
            f64::NAN,
        ] {
            for z in [y, y * 1e6 + 0.5, -y * 3.0 - 0.5] {
                assert_eq!(round_small(z).to_bits(), z.round().to_bits(), "{z:e}");
            }
        }
        // About half of the 600,000 cases lie in the fixed-point range.
        assert!(fixed > 250_000, "{fixed}");
        // Not a power of ten: never fixed point; too many digits, or
        // below 1e-5 (9,999e-9): not fixed point.
        assert!(Rounding::new(0.25).fixed.is_none());
        let nine = Rounding::new(1e-9).fixed.expect("a power of ten");
        assert!(!push_fixed(&mut String::new(), 2e15, nine));
        assert!(!push_fixed(&mut String::new(), 9_999.0, nine));
        assert!(push_fixed(&mut String::new(), 10_000.0, nine));
    }
}
