//! Renderers of the results: the JSON report (`format = "hexcal-report/1"`,
//! the serialisation of [`crate::calib::summary::CalibrationSummary`]),
//! the terminal tables ([`terminal`]) and a self-contained HTML page with
//! SVG plots ([`html`], [`plots`]).

pub mod html;
pub mod plots;
pub mod study;
pub mod terminal;
pub mod validation;
pub mod workspace;

use crate::calib::summary::{CalibrationSummary, ObservabilityReport};
use serde::Serialize;

/// Write a report as pretty JSON, streamed (nothing is held as text), with
/// a final newline.
pub fn write_json<W: std::io::Write, T: Serialize>(out: W, value: &T) -> std::io::Result<()> {
    use std::io::Write as _;
    let mut w = std::io::BufWriter::with_capacity(1 << 16, out);
    serde_json::to_writer_pretty(&mut w, value)?;
    w.write_all(b"\n")?;
    w.flush()
}

/// A report as pretty JSON text with a final newline.
pub fn json_text<T: Serialize>(value: &T) -> String {
    let mut v = Vec::new();
    write_json(&mut v, value).expect("writing to memory cannot fail");
    String::from_utf8(v).expect("JSON is UTF-8")
}

/// The report of `hexcal observe`.
#[derive(Serialize)]
pub struct ObserveReport<'a> {
    /// `hexcal-report/1`.
    pub format: &'static str,
    /// `observe`.
    pub command: &'static str,
    /// Method name.
    pub method: String,
    /// Labels of the unknowns analysed.
    pub unknowns: &'a [String],
    /// The analysis.
    #[serde(flatten)]
    pub observability: ObservabilityReport,
}

impl<'a> ObserveReport<'a> {
    /// The report of `observability`, an analysis of `method` whose
    /// unknowns have `labels`.
    pub fn new(
        method: &crate::method::MethodSpec,
        labels: &'a [String],
        observability: ObservabilityReport,
    ) -> ObserveReport<'a> {
        ObserveReport {
            format: "hexcal-report/1",
            command: "observe",
            method: method.cli_name().to_string(),
            unknowns: labels,
            observability,
        }
    }
}

/// A calibration's report: its summary and, beside the parameter table,
/// the pose accuracy it predicts (docs/formats.md).
#[derive(Serialize)]
pub struct CalibrationReport<'a> {
    /// The summary's keys.
    #[serde(flatten)]
    pub summary: &'a CalibrationSummary<'a>,
    /// Over the workspace grid and at home; `null` when not computed.
    pub predicted_accuracy: Option<&'a crate::design::accuracy::CalibrationAccuracy>,
}

/// The JSON of a calibration summary with its predicted accuracy.
pub fn calibration_json(
    summary: &CalibrationSummary,
    accuracy: Option<&crate::design::accuracy::CalibrationAccuracy>,
) -> String {
    json_text(&CalibrationReport {
        summary,
        predicted_accuracy: accuracy,
    })
}
