//! Identification of the actuator model (eq. 9) and its dead zone (eq. 14) from step records:
//! the seed paper's method (eqs. 8, 10-14) and a least-squares prediction-error fit, and the
//! recording of those step records from a leg's controller ([`record`]).

mod dataset;
mod error;
mod identified;
mod least_squares;
mod model;
mod oscillation;
mod outcome;
mod paper;
pub mod record;
mod run;

pub use dataset::{
    Calibration, DutyRamp, Sample, SpeedReading, Step, StepRecord, BOARD_SPEED_WINDOW_S,
    CSV_DUTY_ACCEL_KEY, CSV_HEADER, CSV_SPEED_COLUMNS, CSV_SUPPLY_KEY,
};
pub use error::{ErrorKind, IdentifyError, Side};
pub use identified::{Confidence, Identified, IdentifyOptions, Interval, Method, StepSummary};
pub use least_squares::{identify_both, identify_least_squares, identify_least_squares_with};
pub use model::{DeadZoneKeys, FitError, ModelFile};
pub use outcome::{model_toml, report, ModelChoice, Outcome};
pub use paper::{identify_paper, identify_paper_with};
pub use platform_model::{ActuatorModel, DeadZone, StrokeTransferFunction};
pub use run::{run_identify, IdentifyJob, Progress};
