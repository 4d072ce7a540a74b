//! Desired plate motion over time: steps, ramps, recorded CSV paths and leg-limited moves.
//!
//! A trajectory gives the pose at any time; `duration` is when it reaches its final pose, after
//! which it holds that pose. Where a trajectory knows them it also gives the pose velocity and
//! the setpoint leg velocities and accelerations (for feed-forward); otherwise the loop can
//! differentiate the IK of `pose_at` numerically.

use std::io;
use std::path::Path;

use crate::pose::{PerLeg, Pose, LEGS};

/// The CSV header of a timed-pose file: s, mm, deg.
pub const CSV_HEADER: [&str; 7] = ["t", "x", "y", "z", "roll", "pitch", "yaw"];
/// Number of samples of the path parameter used to tabulate leg lengths for a planned move.
pub const PLAN_PATH_SAMPLES: usize = 512;
/// Number of samples of normalised time used to find the fastest admissible move.
pub const PLAN_TIME_SAMPLES: usize = 4000;

/// Setpoint leg velocities and accelerations at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegMotion {
    /// Leg velocities, mm/s.
    pub velocity: PerLeg,
    /// Leg accelerations, mm/s².
    pub acceleration: PerLeg,
}

/// A desired plate motion.
pub trait Trajectory {
    /// The desired pose at time `t` (s from the start of the run).
    fn pose_at(&self, t: f64) -> Pose;
    /// Time at which the final pose is reached, s; after it the pose is held.
    fn duration(&self) -> f64;
    /// Pose velocity (mm/s, rad/s in [`Pose::to_array`] order) where the trajectory knows it.
    fn pose_velocity_at(&self, _t: f64) -> Option<[f64; 6]> {
        None
    }
    /// Setpoint leg velocities and accelerations where the trajectory knows them.
    fn leg_motion_at(&self, _t: f64) -> Option<LegMotion> {
        None
    }
}

/// What went wrong building a trajectory, for callers that branch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// A parameter (time, limit, pose) is out of range.
    InvalidParameter,
    /// The trajectory file could not be read.
    Io,
    /// The trajectory file's content is malformed.
    Format,
    /// The inverse kinematics failed somewhere along the path.
    Kinematics,
}

/// Errors building a trajectory.
#[derive(Debug, thiserror::Error)]
pub enum TrajectoryError {
    /// A parameter is not finite or out of range.
    #[error("trajectory parameter `{name}` = {value} is out of range")]
    InvalidParameter {
        /// The parameter's name.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// The file could not be opened or read.
    #[error("reading trajectory: {0}")]
    Io(#[from] io::Error),
    /// The header is not `t,x,y,z,roll,pitch,yaw`.
    #[error("line 1: trajectory header must be `{}`, found `{found}`", CSV_HEADER.join(","))]
    Header {
        /// The header found.
        found: String,
    },
    /// A row could not be read (wrong field count, bad UTF-8, ...).
    #[error("line {line}: {message}")]
    Row {
        /// 1-based line number.
        line: u64,
        /// What the CSV reader reported.
        message: String,
    },
    /// A field is not a finite number.
    #[error("line {line}: `{column}` = `{value}` is not a finite number")]
    Field {
        /// 1-based line number.
        line: u64,
        /// Column name.
        column: &'static str,
        /// The text found.
        value: String,
    },
    /// Times must increase strictly from row to row.
    #[error("line {line}: time {t} s does not come after the previous row's {previous} s")]
    NotTimeOrdered {
        /// 1-based line number.
        line: u64,
        /// This row's time, s.
        t: f64,
        /// The previous row's time, s.
        previous: f64,
    },
    /// The file has a header but no rows.
    #[error("trajectory file has no rows")]
    Empty,
    /// The inverse kinematics failed at a point of the planned path.
    #[error("inverse kinematics failed at {fraction:.4} of the path: {source}")]
    Kinematics {
        /// Path parameter s in [0, 1] where it failed.
        fraction: f64,
        /// The kinematics error.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

impl TrajectoryError {
    /// The class of this error.
    pub fn kind(&self) -> ErrorKind {
        match self {
            Self::InvalidParameter { .. } => ErrorKind::InvalidParameter,
            Self::Io(_) => ErrorKind::Io,
            Self::Header { .. }
            | Self::Row { .. }
            | Self::Field { .. }
            | Self::NotTimeOrdered { .. }
            | Self::Empty => ErrorKind::Format,
            Self::Kinematics { .. } => ErrorKind::Kinematics,
        }
    }
}

fn check(name: &'static str, value: f64, ok: bool) -> Result<(), TrajectoryError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(TrajectoryError::InvalidParameter { name, value })
    }
}

fn check_pose(name: &'static str, pose: &Pose) -> Result<(), TrajectoryError> {
    match pose.to_array().into_iter().find(|v| !v.is_finite()) {
        Some(value) => Err(TrajectoryError::InvalidParameter { name, value }),
        None => Ok(()),
    }
}

/// The pose a fraction `s` of the way along the straight line from `a` to `b`.
pub fn lerp_pose(a: &Pose, b: &Pose, s: f64) -> Pose {
    let (a, b) = (a.to_array(), b.to_array());
    Pose::from_array(core::array::from_fn(|i| a[i] + (b[i] - a[i]) * s))
}

fn pose_delta(a: &Pose, b: &Pose) -> [f64; 6] {
    let (a, b) = (a.to_array(), b.to_array());
    core::array::from_fn(|i| b[i] - a[i])
}

/// Hold `from` until `t0`, then jump to `to` (the paper's step experiments).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    from: Pose,
    to: Pose,
    t0: f64,
}

impl Step {
    /// A step from `from` to `to` at time `t0 >= 0`.
    pub fn new(from: Pose, to: Pose, t0: f64) -> Result<Self, TrajectoryError> {
        check("t0", t0, t0 >= 0.0)?;
        check_pose("from", &from)?;
        check_pose("to", &to)?;
        Ok(Self { from, to, t0 })
    }
}

impl Trajectory for Step {
    fn pose_at(&self, t: f64) -> Pose {
        if t < self.t0 {
            self.from
        } else {
            self.to
        }
    }

    fn duration(&self) -> f64 {
        self.t0
    }

    /// Zero on both sides of the step (the jump itself has no finite velocity).
    fn pose_velocity_at(&self, _t: f64) -> Option<[f64; 6]> {
        Some([0.0; 6])
    }
}

/// Hold `from` until `start`, then move linearly in pose to `to` over `ramp_s` seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ramp {
    from: Pose,
    to: Pose,
    start: f64,
    ramp_s: f64,
}

impl Ramp {
    /// A ramp starting at `start >= 0` lasting `ramp_s > 0`.
    pub fn new(from: Pose, to: Pose, start: f64, ramp_s: f64) -> Result<Self, TrajectoryError> {
        check("start", start, start >= 0.0)?;
        check("ramp_s", ramp_s, ramp_s > 0.0)?;
        check_pose("from", &from)?;
        check_pose("to", &to)?;
        Ok(Self {
            from,
            to,
            start,
            ramp_s,
        })
    }
}

impl Trajectory for Ramp {
    fn pose_at(&self, t: f64) -> Pose {
        let s = ((t - self.start) / self.ramp_s).clamp(0.0, 1.0);
        lerp_pose(&self.from, &self.to, s)
    }

    fn duration(&self) -> f64 {
        self.start + self.ramp_s
    }

    fn pose_velocity_at(&self, t: f64) -> Option<[f64; 6]> {
        let moving = t >= self.start && t < self.start + self.ramp_s;
        let d = pose_delta(&self.from, &self.to);
        Some(core::array::from_fn(|i| {
            if moving {
                d[i] / self.ramp_s
            } else {
                0.0
            }
        }))
    }
}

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
            times.push(t);
            poses.push(Pose::new(
                values[1],
                values[2],
                values[3],
                values[4].to_radians(),
                values[5].to_radians(),
                values[6].to_radians(),
            ));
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

/// Leg limits a planned move must respect.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegLimits {
    /// Largest leg speed, mm/s.
    pub max_speed: f64,
    /// Largest leg acceleration, mm/s².
    pub max_acceleration: f64,
}

/// Quintic time scaling σ(τ) = 10τ³ − 15τ⁴ + 6τ⁵: zero velocity and acceleration at both ends,
/// so the legs start and stop without a jump in the commanded acceleration.
fn quintic(tau: f64) -> (f64, f64, f64) {
    let t = tau.clamp(0.0, 1.0);
    let t2 = t * t;
    let s = t2 * t * (10.0 - 15.0 * t + 6.0 * t2);
    let ds = 30.0 * t2 * (1.0 - t) * (1.0 - t);
    let dds = 60.0 * t - 180.0 * t2 + 120.0 * t2 * t;
    (s, ds, dds)
}

/// A straight task-space move from `from` to `to` with a common quintic time scaling, as short as
/// the leg speed and acceleration limits allow.
///
/// Every pose component moves as `from + (to − from)·σ(t/T)`, so the plate follows the straight
/// line and all legs start and arrive together. Leg lengths along the path, L(s), are tabulated
/// through the IK; since dL/dt = L'(s)·σ'/T and d²L/dt² = (L''(s)·σ'² + L'(s)·σ'')/T², the
/// shortest T meeting both limits is found exactly over the sampled path.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedMove {
    from: Pose,
    to: Pose,
    start: f64,
    move_s: f64,
    lengths: Vec<PerLeg>,
    first: Vec<PerLeg>,
    second: Vec<PerLeg>,
}

impl PlannedMove {
    /// Plan the move starting at `start >= 0`; `ik` maps a pose to six leg lengths.
    pub fn plan<E>(
        from: Pose,
        to: Pose,
        start: f64,
        limits: LegLimits,
        ik: &dyn Fn(&Pose) -> Result<PerLeg, E>,
    ) -> Result<Self, TrajectoryError>
    where
        E: std::error::Error + Send + Sync + 'static,
    {
        check("start", start, start >= 0.0)?;
        check("max_speed", limits.max_speed, limits.max_speed > 0.0)?;
        check(
            "max_acceleration",
            limits.max_acceleration,
            limits.max_acceleration > 0.0,
        )?;
        check_pose("from", &from)?;
        check_pose("to", &to)?;

        let n = PLAN_PATH_SAMPLES;
        let h = 1.0 / n as f64;
        let mut lengths = Vec::with_capacity(n + 1);
        for k in 0..=n {
            let s = k as f64 * h;
            let legs = ik(&lerp_pose(&from, &to, s)).map_err(|e| TrajectoryError::Kinematics {
                fraction: s,
                source: Box::new(e),
            })?;
            lengths.push(legs);
        }
        // Second-order finite differences: central inside, one-sided at the ends.
        let first: Vec<PerLeg> = (0..=n)
            .map(|k| {
                core::array::from_fn(|i| {
                    let l = |j: usize| lengths[j][i];
                    if k == 0 {
                        (-3.0 * l(0) + 4.0 * l(1) - l(2)) / (2.0 * h)
                    } else if k == n {
                        (3.0 * l(n) - 4.0 * l(n - 1) + l(n - 2)) / (2.0 * h)
                    } else {
                        (l(k + 1) - l(k - 1)) / (2.0 * h)
                    }
                })
            })
            .collect();
        let second: Vec<PerLeg> = (0..=n)
            .map(|k| {
                let c = k.clamp(1, n - 1);
                core::array::from_fn(|i| {
                    (lengths[c + 1][i] - 2.0 * lengths[c][i] + lengths[c - 1][i]) / (h * h)
                })
            })
            .collect();

        let mut plan = Self {
            from,
            to,
            start,
            move_s: 0.0,
            lengths,
            first,
            second,
        };
        // Normalised (T = 1) peak leg speed and acceleration over the move.
        let (mut peak_speed, mut peak_accel) = (0.0_f64, 0.0_f64);
        for k in 0..=PLAN_TIME_SAMPLES {
            let (s, ds, dds) = quintic(k as f64 / PLAN_TIME_SAMPLES as f64);
            let (d1, d2) = (
                plan.interpolate(&plan.first, s),
                plan.interpolate(&plan.second, s),
            );
            for i in 0..LEGS {
                peak_speed = peak_speed.max((d1[i] * ds).abs());
                peak_accel = peak_accel.max((d2[i] * ds * ds + d1[i] * dds).abs());
            }
        }
        // The same pose: nothing moves, whatever rounding the finite differences show.
        plan.move_s = if from == to {
            0.0
        } else {
            (peak_speed / limits.max_speed).max((peak_accel / limits.max_acceleration).sqrt())
        };
        Ok(plan)
    }

    /// Length of the motion itself (excluding the initial hold), s.
    pub fn move_duration(&self) -> f64 {
        self.move_s
    }

    /// Start and end poses.
    pub fn endpoints(&self) -> (Pose, Pose) {
        (self.from, self.to)
    }

    /// Path parameter and its first two time derivatives at `t`.
    fn scaling(&self, t: f64) -> (f64, f64, f64) {
        if self.move_s <= 0.0 {
            return (if t >= self.start { 1.0 } else { 0.0 }, 0.0, 0.0);
        }
        let tau = (t - self.start) / self.move_s;
        if tau <= 0.0 {
            return (0.0, 0.0, 0.0);
        }
        if tau >= 1.0 {
            return (1.0, 0.0, 0.0);
        }
        let (s, ds, dds) = quintic(tau);
        (s, ds / self.move_s, dds / (self.move_s * self.move_s))
    }

    fn interpolate(&self, table: &[PerLeg], s: f64) -> PerLeg {
        let n = table.len() - 1;
        let x = s.clamp(0.0, 1.0) * n as f64;
        let k = (x.floor() as usize).min(n - 1);
        let f = x - k as f64;
        core::array::from_fn(|i| table[k][i] + (table[k + 1][i] - table[k][i]) * f)
    }

    /// Tabulated leg lengths at time `t` (the IK of [`Trajectory::pose_at`], interpolated), mm.
    pub fn leg_lengths_at(&self, t: f64) -> PerLeg {
        self.interpolate(&self.lengths, self.scaling(t).0)
    }
}

impl Trajectory for PlannedMove {
    fn pose_at(&self, t: f64) -> Pose {
        let (s, _, _) = self.scaling(t);
        if s >= 1.0 {
            // Exactly the target, not 1.0·(to − from) + from with its rounding.
            self.to
        } else {
            lerp_pose(&self.from, &self.to, s)
        }
    }

    fn duration(&self) -> f64 {
        self.start + self.move_s
    }

    fn pose_velocity_at(&self, t: f64) -> Option<[f64; 6]> {
        let (_, ds, _) = self.scaling(t);
        let d = pose_delta(&self.from, &self.to);
        Some(core::array::from_fn(|i| d[i] * ds))
    }

    fn leg_motion_at(&self, t: f64) -> Option<LegMotion> {
        let (s, ds, dds) = self.scaling(t);
        let d1 = self.interpolate(&self.first, s);
        let d2 = self.interpolate(&self.second, s);
        Some(LegMotion {
            velocity: core::array::from_fn(|i| d1[i] * ds),
            acceleration: core::array::from_fn(|i| d2[i] * ds * ds + d1[i] * dds),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Vector3};

    /// Test double: IK of a 6-6 platform on joint circles of 300 mm and 150 mm (eqs. 1-7 shape,
    /// independent of the crate's kinematics module).
    fn toy_ik(pose: &Pose) -> Result<PerLeg, std::fmt::Error> {
        let rot = Rotation3::from_euler_angles(pose.roll, pose.pitch, pose.yaw);
        let centre = Vector3::new(pose.x, pose.y, pose.z);
        Ok(core::array::from_fn(|i| {
            let fa = (60.0 * i as f64 + 15.0).to_radians();
            let ma = (60.0 * i as f64 + 45.0).to_radians();
            let f = Vector3::new(300.0 * fa.cos(), 300.0 * fa.sin(), 0.0);
            let m = Vector3::new(150.0 * ma.cos(), 150.0 * ma.sin(), 0.0);
            (centre + rot * m - f).norm()
        }))
    }

    fn home() -> Pose {
        Pose::new(0.0, 0.0, 350.0, 0.0, 0.0, 0.0)
    }

    fn target() -> Pose {
        Pose::new(20.0, -10.0, 400.0, 0.05, -0.03, 0.1)
    }

    /// Peak leg speed and acceleration by differentiating the IK of `pose_at` numerically.
    fn measured_peaks(traj: &PlannedMove) -> (f64, f64) {
        let dt = 1e-3;
        let steps = (traj.duration() / dt).ceil() as usize + 2;
        let legs: Vec<PerLeg> = (0..=steps)
            .map(|k| toy_ik(&traj.pose_at(k as f64 * dt)).expect("reachable"))
            .collect();
        let (mut v, mut a) = (0.0_f64, 0.0_f64);
        for w in legs.windows(3) {
            for ((before, at), after) in w[0].iter().zip(&w[1]).zip(&w[2]) {
                v = v.max(((after - before) / (2.0 * dt)).abs());
                a = a.max(((after - 2.0 * at + before) / (dt * dt)).abs());
            }
        }
        (v, a)
    }

    #[test]
    fn step_holds_the_start_pose_until_t0_then_the_target() {
        let step = Step::new(home(), target(), 1.0).expect("valid");
        assert_eq!(step.pose_at(0.999), home());
        assert_eq!(step.pose_at(1.0), target());
        assert_eq!(step.pose_at(10.0), target());
        assert_eq!(step.duration(), 1.0);
        assert!(Step::new(home(), target(), -1.0).is_err());
    }

    #[test]
    fn ramp_is_linear_in_pose_and_holds_its_end() {
        let ramp = Ramp::new(home(), target(), 0.5, 2.0).expect("valid");
        assert_eq!(ramp.pose_at(0.2), home());
        let mid = ramp.pose_at(1.5).to_array();
        let expected = lerp_pose(&home(), &target(), 0.5).to_array();
        for i in 0..6 {
            assert!((mid[i] - expected[i]).abs() < 1e-12);
        }
        assert_eq!(ramp.pose_at(3.0), target());
        assert_eq!(ramp.duration(), 2.5);
        let v = ramp.pose_velocity_at(1.0).expect("known");
        assert!((v[2] - 25.0).abs() < 1e-12, "50 mm in 2 s");
        assert_eq!(ramp.pose_velocity_at(2.6).expect("known")[2], 0.0);
    }

    const GOOD_CSV: &str = "t,x,y,z,roll,pitch,yaw\n\
        0,0,0,350,0,0,0\n\
        1,10,0,360,0,0,90\n\
        3,10,20,360,2,0,90\n";

    #[test]
    fn csv_trajectory_interpolates_linearly_and_reads_degrees() {
        let traj = CsvTrajectory::from_reader(GOOD_CSV.as_bytes()).expect("valid file");
        assert_eq!(traj.duration(), 3.0);
        let p = traj.pose_at(0.5);
        assert!((p.x - 5.0).abs() < 1e-12);
        assert!((p.z - 355.0).abs() < 1e-12);
        assert!((p.yaw - 45_f64.to_radians()).abs() < 1e-12);
        let q = traj.pose_at(2.0);
        assert!((q.y - 10.0).abs() < 1e-12);
        assert!((q.roll - 1_f64.to_radians()).abs() < 1e-12);
        assert_eq!(traj.pose_at(-1.0), traj.poses()[0]);
        assert_eq!(traj.pose_at(9.0), traj.poses()[2]);
        let v = traj.pose_velocity_at(2.0).expect("known");
        assert!((v[1] - 10.0).abs() < 1e-12);
    }

    #[test]
    fn csv_errors_name_the_line() {
        let bad_number = "t,x,y,z,roll,pitch,yaw\n0,0,0,350,0,0,0\n1,0,zz,350,0,0,0\n";
        let err = CsvTrajectory::from_reader(bad_number.as_bytes()).expect_err("bad field");
        assert!(
            matches!(
                err,
                TrajectoryError::Field {
                    line: 3,
                    column: "y",
                    ..
                }
            ),
            "{err}"
        );
        assert!(err.to_string().starts_with("line 3"));

        let unordered =
            "t,x,y,z,roll,pitch,yaw\n0,0,0,350,0,0,0\n2,0,0,350,0,0,0\n1,0,0,350,0,0,0\n";
        let err = CsvTrajectory::from_reader(unordered.as_bytes()).expect_err("unordered");
        assert!(
            matches!(err, TrajectoryError::NotTimeOrdered { line: 4, .. }),
            "{err}"
        );

        let short_row = "t,x,y,z,roll,pitch,yaw\n0,0,0,350,0,0\n";
        let err = CsvTrajectory::from_reader(short_row.as_bytes()).expect_err("short row");
        assert!(matches!(err, TrajectoryError::Row { line: 2, .. }), "{err}");
        assert_eq!(err.kind(), ErrorKind::Format);
    }

    #[test]
    fn csv_with_a_wrong_header_or_no_rows_is_refused() {
        let err = CsvTrajectory::from_reader("t,x,y,z,yaw,pitch,roll\n0,0,0,0,0,0,0\n".as_bytes())
            .expect_err("wrong header");
        assert!(matches!(err, TrajectoryError::Header { .. }));
        let err =
            CsvTrajectory::from_reader("t,x,y,z,roll,pitch,yaw\n".as_bytes()).expect_err("no rows");
        assert!(matches!(err, TrajectoryError::Empty));
    }

    #[test]
    fn planned_move_keeps_every_leg_within_the_speed_limit_and_uses_it() {
        let limits = LegLimits {
            max_speed: 30.0,
            max_acceleration: 1e4,
        };
        let plan = PlannedMove::plan(home(), target(), 0.5, limits, &toy_ik).expect("plan");
        let (v, _) = measured_peaks(&plan);
        assert!(v <= 30.0 * 1.005, "peak leg speed {v} mm/s");
        assert!(
            v >= 30.0 * 0.99,
            "the move is not the shortest: peak {v} mm/s"
        );
    }

    #[test]
    fn planned_move_keeps_every_leg_within_the_acceleration_limit_and_uses_it() {
        let limits = LegLimits {
            max_speed: 1e4,
            max_acceleration: 50.0,
        };
        let plan = PlannedMove::plan(home(), target(), 0.0, limits, &toy_ik).expect("plan");
        let (_, a) = measured_peaks(&plan);
        assert!(a <= 50.0 * 1.01, "peak leg acceleration {a} mm/s²");
        assert!(
            a >= 50.0 * 0.98,
            "the move is not the shortest: peak {a} mm/s²"
        );
    }

    #[test]
    fn planned_move_ends_exactly_at_the_target_and_starts_at_the_start() {
        let limits = LegLimits {
            max_speed: 40.0,
            max_acceleration: 200.0,
        };
        let plan = PlannedMove::plan(home(), target(), 1.0, limits, &toy_ik).expect("plan");
        assert_eq!(plan.pose_at(0.0), home());
        assert_eq!(plan.pose_at(1.0), home());
        assert_eq!(plan.pose_at(plan.duration()), target());
        assert_eq!(plan.pose_at(plan.duration() + 5.0), target());
        let end = plan.leg_motion_at(plan.duration()).expect("known");
        assert!(
            end.velocity.iter().all(|v| v.abs() < 1e-9),
            "all legs arrive together"
        );
    }

    #[test]
    fn planned_move_follows_the_straight_line_between_its_endpoints() {
        let limits = LegLimits {
            max_speed: 40.0,
            max_acceleration: 200.0,
        };
        let plan = PlannedMove::plan(home(), target(), 0.0, limits, &toy_ik).expect("plan");
        let (a, b) = (home().to_array(), target().to_array());
        for k in 1..20 {
            let p = plan
                .pose_at(plan.duration() * f64::from(k) / 20.0)
                .to_array();
            // One common fraction for every component: the pose lies on the segment.
            let s = (p[0] - a[0]) / (b[0] - a[0]);
            assert!((0.0..=1.0).contains(&s));
            for i in 0..6 {
                assert!(
                    (p[i] - (a[i] + s * (b[i] - a[i]))).abs() < 1e-9,
                    "component {i}"
                );
            }
        }
    }

    #[test]
    fn planned_leg_motion_matches_the_derivative_of_the_ik() {
        let limits = LegLimits {
            max_speed: 40.0,
            max_acceleration: 200.0,
        };
        let plan = PlannedMove::plan(home(), target(), 0.0, limits, &toy_ik).expect("plan");
        let h = 1e-4;
        for k in 1..10 {
            let t = plan.duration() * f64::from(k) / 10.0;
            let motion = plan.leg_motion_at(t).expect("known");
            let before = toy_ik(&plan.pose_at(t - h)).expect("reachable");
            let at = toy_ik(&plan.pose_at(t)).expect("reachable");
            let after = toy_ik(&plan.pose_at(t + h)).expect("reachable");
            for i in 0..LEGS {
                let v = (after[i] - before[i]) / (2.0 * h);
                let acc = (after[i] - 2.0 * at[i] + before[i]) / (h * h);
                assert!(
                    (motion.velocity[i] - v).abs() < 1e-2,
                    "leg {i} velocity at {t}"
                );
                assert!(
                    (motion.acceleration[i] - acc).abs() < 0.5,
                    "leg {i} accel at {t}"
                );
            }
        }
    }

    #[test]
    fn planning_reports_where_the_ik_fails() {
        let fails_past_half = |p: &Pose| -> Result<PerLeg, std::fmt::Error> {
            if p.z > 375.0 {
                Err(std::fmt::Error)
            } else {
                toy_ik(p)
            }
        };
        let limits = LegLimits {
            max_speed: 40.0,
            max_acceleration: 200.0,
        };
        let err = PlannedMove::plan(home(), target(), 0.0, limits, &fails_past_half)
            .expect_err("IK fails");
        match err {
            TrajectoryError::Kinematics { fraction, .. } => {
                assert!((0.5..0.52).contains(&fraction), "{fraction}")
            }
            other => panic!("unexpected {other}"),
        }
    }

    #[test]
    fn a_move_to_the_same_pose_takes_no_time() {
        let limits = LegLimits {
            max_speed: 40.0,
            max_acceleration: 200.0,
        };
        let plan = PlannedMove::plan(home(), home(), 2.0, limits, &toy_ik).expect("plan");
        assert_eq!(plan.move_duration(), 0.0);
        assert_eq!(plan.pose_at(3.0), home());
        assert!(PlannedMove::plan(
            home(),
            home(),
            0.0,
            LegLimits {
                max_speed: 0.0,
                ..limits
            },
            &toy_ik
        )
        .is_err());
    }
}
