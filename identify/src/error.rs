//! Errors of the identification: unreadable records, records that are not one step, and data
//! that does not determine the model.

use std::fmt;

/// Which side of the dead zone a group of steps lies on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Steps to a negative voltage (they locate the low edge).
    Negative,
    /// Steps to a positive voltage (they locate the high edge).
    Positive,
}

impl fmt::Display for Side {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Side::Negative => f.write_str("negative"),
            Side::Positive => f.write_str("positive"),
        }
    }
}

/// Coarse class of an [`IdentifyError`], for callers that branch on what went wrong.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// A file could not be opened, read or written.
    Io,
    /// A record's text is malformed (header, field, ordering).
    Malformed,
    /// A record is well formed but is not a single step from rest, or is too short.
    BadRecord,
    /// The records together do not determine the model (too few steps, no oscillation).
    Insufficient,
    /// The estimate is degenerate or the least-squares fit did not converge.
    Numerical,
}

/// Why a model could not be identified from the given records.
#[derive(Debug, thiserror::Error)]
pub enum IdentifyError {
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// File concerned.
        path: String,
        /// Underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A CSV record has a malformed line.
    #[error("{record}: line {line}: {reason}")]
    Malformed {
        /// Name of the record (usually its file path).
        record: String,
        /// 1-based line number in the CSV text.
        line: u64,
        /// What is wrong with the line.
        reason: String,
    },
    /// Writing a record as CSV failed.
    #[error("{record}: writing CSV: {reason}")]
    Write {
        /// Name of the record.
        record: String,
        /// What failed.
        reason: String,
    },
    /// A record is not usable as one step response from rest.
    #[error("{record}: {reason}")]
    BadRecord {
        /// Name of the record.
        record: String,
        /// Why it cannot be used.
        reason: String,
    },
    /// A record holds what no plant can have made (counts spanning more than the stroke,
    /// values that are not finite).
    #[error("{record}: row {row}: {reason}")]
    Impossible {
        /// Name of the record.
        record: String,
        /// 1-based row after the header.
        row: usize,
        /// What is impossible about it.
        reason: String,
    },
    /// Too few moving steps on one side of the dead zone to fit its speed-vs-voltage line.
    #[error(
        "{side} steps: {found} distinct moving step voltage(s), need at least 2 to locate the \
         dead-zone edge"
    )]
    TooFewSteps {
        /// Side of the dead zone that lacks steps.
        side: Side,
        /// Distinct voltages found on that side.
        found: usize,
    },
    /// Every record stalled: none moves faster than the stall speed.
    #[error("none of the {records} records moves faster than {stall_speed_mm_s} mm/s")]
    NoMotion {
        /// Records given.
        records: usize,
        /// Stall threshold, mm/s.
        stall_speed_mm_s: f64,
    },
    /// The steady-state speed shows no oscillation standing out of the noise.
    #[error(
        "no steady oscillation found: the best sinusoid explains {ratio:.1} times the noise \
         power, need {needed:.1}"
    )]
    NoOscillation {
        /// Explained power of the best sinusoid over the residual noise power per sample pair.
        ratio: f64,
        /// Required ratio.
        needed: f64,
    },
    /// An estimate came out non-finite or outside its physical range.
    #[error("degenerate estimate: {what}")]
    Degenerate {
        /// What came out wrong.
        what: String,
    },
    /// The least-squares fit had no start because the method it starts from failed.
    #[error("no start to refine: the paper method failed ({reason})")]
    NoStart {
        /// Why the start failed.
        reason: String,
    },
    /// The least-squares fit did not converge.
    #[error("least-squares fit did not converge in {iterations} iterations (cost {cost:e})")]
    NotConverged {
        /// Iterations done.
        iterations: usize,
        /// Final sum of squared stroke residuals, mm².
        cost: f64,
    },
}

impl IdentifyError {
    /// The coarse class of this error.
    pub fn kind(&self) -> ErrorKind {
        match self {
            IdentifyError::Io { .. } | IdentifyError::Write { .. } => ErrorKind::Io,
            IdentifyError::Malformed { .. } => ErrorKind::Malformed,
            IdentifyError::BadRecord { .. } | IdentifyError::Impossible { .. } => {
                ErrorKind::BadRecord
            }
            IdentifyError::TooFewSteps { .. }
            | IdentifyError::NoMotion { .. }
            | IdentifyError::NoOscillation { .. }
            | IdentifyError::NoStart { .. } => ErrorKind::Insufficient,
            IdentifyError::Degenerate { .. } | IdentifyError::NotConverged { .. } => {
                ErrorKind::Numerical
            }
        }
    }

    pub(crate) fn degenerate(what: impl Into<String>) -> Self {
        IdentifyError::Degenerate { what: what.into() }
    }
}
