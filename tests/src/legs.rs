//! Which controller channel drives which leg, and eq. 8 from count to leg length, so the
//! telemetry's measured lengths can be traced back to the encoder counts they came from.

use std::path::Path;

use platform_ctl::Config;
use platform_model::calibration::Calibration;

use crate::error::Error;

/// Largest difference between a logged length and the length of the count it came from: far
/// below one count (0.000813 mm), so a match names exactly one count.
pub const MATCH_TOLERANCE_MM: f64 = 1e-6;

/// The config's leg map and calibration.
#[derive(Debug, Clone)]
pub struct LegMap {
    /// Per controller: address and the 0-based legs of M1 and M2.
    pub controllers: Vec<(u8, [usize; 2])>,
    calibration: Calibration,
    retracted_mm: f64,
}

impl LegMap {
    /// The map of the config at `path`.
    pub fn load(path: &Path) -> Result<Self, Error> {
        let config = Config::load(path)?;
        let retracted_mm = config.geometry()?.retracted_length_mm();
        Ok(Self {
            controllers: config
                .controllers
                .iter()
                .map(|c| (c.address, [c.m1_leg - 1, c.m2_leg - 1]))
                .collect(),
            calibration: config.calibration(),
            retracted_mm,
        })
    }

    /// Leg length (joint to joint) that `count` stands for: eq. 8 plus the retracted length.
    pub fn length_mm(&self, count: i32) -> f64 {
        self.calibration.stroke_mm(i64::from(count)) + self.retracted_mm
    }

    /// Whether a logged length is the length of `count`.
    pub fn matches(&self, logged_mm: f64, count: i32) -> bool {
        (logged_mm - self.length_mm(count)).abs() <= MATCH_TOLERANCE_MM
    }
}
