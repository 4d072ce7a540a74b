//! Timed poses from a CSV file (`t,x,y,z,roll,pitch,yaw` in s, mm, deg), interpolated; every
//! row's pose one a plate can have (angles within ±180°, above the base).

use std::io;
use std::path::Path;

use super::error::TrajectoryError;
use super::shapes::lerp_pose;
use super::shapes::pose_delta;
use super::Trajectory;
use crate::pose::Pose;

/// The CSV header of a timed-pose file: s, mm, deg.
pub const CSV_HEADER: [&str; 7] = ["t", "x", "y", "z", "roll", "pitch", "yaw"];

/// Timed poses read from CSV (`t,x,y,z,roll,pitch,yaw` in s, mm, deg), linearly interpolated.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvTrajectory {
    times: Vec<f64>,
    poses: Vec<Pose>,
}

impl CsvTrajectory {
    /// Read a trajectory file.
    pub fn from_path(path: impl AsRef<Path>) -> Result<Self, TrajectoryError> {
        let file = std::fs::File::open(path)?;
        Self::from_reader(io::BufReader::new(file))
    }

    /// Read a trajectory from any reader; errors name the offending line.
    pub fn from_reader(reader: impl io::Read) -> Result<Self, TrajectoryError> {
        let mut csv = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .comment(Some(b'#'))
            .from_reader(reader);
        let header = csv.headers().map_err(|e| row_error(&e, 1))?;
        if header.iter().ne(CSV_HEADER.iter().copied()) {
            return Err(TrajectoryError::Header {
                found: header.iter().collect::<Vec<_>>().join(","),
            });
        }
        let mut times = Vec::new();
        let mut poses = Vec::new();
        let mut record = csv::StringRecord::new();
        loop {
            let more = csv.read_record(&mut record).map_err(|e| row_error(&e, 0))?;
            if !more {
                break;
            }
            let line = record.position().map_or(0, csv::Position::line);
            let mut values = [0.0; 7];
            for (i, column) in CSV_HEADER.iter().enumerate() {
                let text = record.get(i).unwrap_or("");
                values[i] = text
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| TrajectoryError::Field {
                        line,
                        column,
                        value: text.to_owned(),
                    })?;
            }
            let t = values[0];
            if let Some(&previous) = times.last() {
                if t <= previous {
                    return Err(TrajectoryError::NotTimeOrdered { line, t, previous });
                }
            }
            let pose = Pose::new(
                values[1],
                values[2],
                values[3],
                values[4].to_radians(),
                values[5].to_radians(),
                values[6].to_radians(),
            );
            pose.check()
                .map_err(|source| TrajectoryError::Pose { line, source })?;
            times.push(t);
            poses.push(pose);
        }
        if times.is_empty() {
            return Err(TrajectoryError::Empty);
        }
        Ok(Self { times, poses })
    }

    /// The rows' times, s.
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// The rows' poses (angles in radians).
    pub fn poses(&self) -> &[Pose] {
        &self.poses
    }

    /// Index `i` of the segment [t_i, t_{i+1}] holding `t`, or `None` outside the rows.
    fn segment(&self, t: f64) -> Option<usize> {
        let after = self.times.partition_point(|&ti| ti <= t);
        (after >= 1 && after < self.times.len()).then(|| after - 1)
    }
}

fn row_error(e: &csv::Error, fallback_line: u64) -> TrajectoryError {
    let line = e.position().map_or(fallback_line, csv::Position::line);
    TrajectoryError::Row {
        line,
        message: e.to_string(),
    }
}

impl Trajectory for CsvTrajectory {
    fn pose_at(&self, t: f64) -> Pose {
        match self.segment(t) {
            Some(i) => {
                let s = (t - self.times[i]) / (self.times[i + 1] - self.times[i]);
                lerp_pose(&self.poses[i], &self.poses[i + 1], s)
            }
            None if t < self.times[0] => self.poses[0],
            None => self.poses[self.poses.len() - 1],
        }
    }

    fn duration(&self) -> f64 {
        self.times[self.times.len() - 1]
    }

    fn pose_velocity_at(&self, t: f64) -> Option<[f64; 6]> {
        Some(match self.segment(t) {
            Some(i) => {
                let d = pose_delta(&self.poses[i], &self.poses[i + 1]);
                let dt = self.times[i + 1] - self.times[i];
                core::array::from_fn(|k| d[k] / dt)
            }
            None => [0.0; 6],
        })
    }
}
