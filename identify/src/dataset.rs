//! Step-response records: the CSV format, the stroke calibration (eq. 8) and the speed signal.
//!
//! A record is one voltage step from rest: rows `t_s,voltage_v,count` with the time in seconds,
//! the voltage applied from that row on, and the encoder count. Rows before the step (if any)
//! carry 0 V; every row from the step on carries the same step voltage.
//!
//! A record may also carry the controller's own speed readings (cmds 18/19), in two more
//! columns `speed_t_s,speed_counts_s`: when that reading's request went out, and the speed it
//! gave. A row may leave both empty (the step row has none). These readings matter on records
//! taken in real time: a count stamped δt late is off by the speed times δt (59 µm per ms at
//! 12 V, ten times the 6 µm stroke of eq. 9's oscillation), while a speed stamped δt late is off
//! by only the acceleration times δt (0.04 mm/s per ms against its 0.49 mm/s ripple).

pub use platform_model::Calibration;
use roboclaw_driver::MAX_DUTY;
use std::io::{Read, Write};
use std::path::Path;

use super::error::IdentifyError;

/// Comment line key, before the header, of the board's duty acceleration during the record.
pub const CSV_DUTY_ACCEL_KEY: &str = "duty_accel_counts_s";

/// Comment line key, before the header, of the supply voltage (full duty) during the record.
pub const CSV_SUPPLY_KEY: &str = "supply_v";

/// Header the record CSV must start with (after any `#` comment lines).
pub const CSV_HEADER: [&str; 3] = ["t_s", "voltage_v", "count"];

/// The two columns a record with speed readings adds after [`CSV_HEADER`].
pub const CSV_SPEED_COLUMNS: [&str; 2] = ["speed_t_s", "speed_counts_s"];

/// How long the board counts encoder pulses for one speed reading, s: RoboClaw user manual,
/// "30 - Read Raw Speed M1" (pulses counted over the last 1/300 s, reported per second). Give
/// it as [`IdentifyOptions::speed_window_s`](super::IdentifyOptions::speed_window_s) for a
/// board whose cmd 18/19 reading is that count; the emulator reports the speed at the request
/// itself (window 0), and modelling it with this window instead dates every reading 1.7 ms
/// early, which costs the fit 2 % of a and k2 and doubles k1.
pub const BOARD_SPEED_WINDOW_S: f64 = 1.0 / 300.0;

/// Half-span of the symmetric difference that stands for an instantaneous reading (window 0),
/// s: (ω·span)² ≈ 1e-8 at eq. 9's ω, far below the rounding of the readings.
const INSTANT_HALF_SPAN_S: f64 = 1e-6;

/// Two voltages closer than this are the same command (duty quantisation is ~0.4 mV).
const SAME_VOLTAGE_V: f64 = 1e-6;

/// Fewest samples a record must have after its step.
const MIN_STEP_SAMPLES: usize = 20;

/// Share of the usable stroke by which a record's counts may span more than it: room for a
/// calibration's slope a few percent off and for the measurement noise at the end stops.
const STROKE_SPAN_TOLERANCE: f64 = 0.1;

/// One row of a step record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time, s.
    pub t_s: f64,
    /// Voltage applied from this sample on, V.
    pub voltage_v: f64,
    /// Encoder count.
    pub count: i32,
}

/// One reading of the controller's speed (cmds 18/19).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedReading {
    /// When the reading's request went out, s (the records' clock).
    pub t_s: f64,
    /// Speed, counts/s.
    pub counts_s: i32,
}

/// The duty ramp a board put the step through: RoboClaw user manual, "68 - Set M1 Default Duty
/// Acceleration" (cmds 32-34 move the applied duty towards the commanded one at this rate).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DutyRamp {
    /// Default duty acceleration in effect (cmd 81), duty counts/s (0: the duty steps at once).
    pub accel_counts_s: u32,
    /// Supply voltage, V: full duty [`MAX_DUTY`] applies this.
    pub supply_v: f64,
}

impl DutyRamp {
    /// The applied voltage's rate of change, V/s; `None` when the duty steps at once.
    pub fn volts_per_s(&self) -> Option<f64> {
        (self.accel_counts_s > 0)
            .then(|| f64::from(self.accel_counts_s) / f64::from(MAX_DUTY) * self.supply_v)
    }
}

/// One step-response record: a named sequence of samples in increasing time.
#[derive(Debug, Clone, PartialEq)]
pub struct StepRecord {
    /// Where the record came from (file path or a label), used in error messages.
    pub name: String,
    /// The samples, strictly increasing in time.
    pub samples: Vec<Sample>,
    /// The controller's speed readings, strictly increasing in time (empty when none were
    /// taken).
    pub speeds: Vec<SpeedReading>,
    /// The duty ramp the step went through; `None` (a record without the comment line) is an
    /// instantaneous step.
    pub ramp: Option<DutyRamp>,
}

/// Where the step of a record lies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// Index of the first sample carrying the step voltage.
    pub index: usize,
    /// Time of the step t_0, s.
    pub t0_s: f64,
    /// Step voltage u_D, V.
    pub voltage_v: f64,
}

impl StepRecord {
    /// Parses a record from CSV text with the header `t_s,voltage_v,count`, after any `#`
    /// comment lines; a comment `# duty_accel_counts_s=<n> supply_v=<V>` gives the duty ramp
    /// the step went through (without it the step was instantaneous).
    ///
    /// Errors name the record and the 1-based line of the offending row.
    pub fn from_csv_reader<R: Read>(
        name: impl Into<String>,
        mut reader: R,
    ) -> Result<Self, IdentifyError> {
        let name = name.into();
        let mut text = String::new();
        reader
            .read_to_string(&mut text)
            .map_err(|source| IdentifyError::Io {
                path: name.clone(),
                source,
            })?;
        let (ramp, comment_lines, body) = read_comments(&name, &text)?;
        let malformed = |line: u64, reason: String| IdentifyError::Malformed {
            record: name.clone(),
            line: line + comment_lines,
            reason,
        };
        let mut csv = csv::ReaderBuilder::new()
            .has_headers(false)
            .trim(csv::Trim::All)
            .from_reader(body.as_bytes());
        let mut rows = csv.records();
        let header = match rows.next() {
            Some(row) => row.map_err(|e| malformed(csv_line(&e), e.to_string()))?,
            None => return Err(malformed(1, "empty file: no header".into())),
        };
        let with_speeds = CSV_HEADER.iter().chain(&CSV_SPEED_COLUMNS).copied();
        let has_speeds = if header.iter().eq(CSV_HEADER.iter().copied()) {
            false
        } else if header.iter().eq(with_speeds) {
            true
        } else {
            return Err(malformed(
                1,
                format!(
                    "header is `{}`, expected `{}` or `{},{}`",
                    header.iter().collect::<Vec<_>>().join(","),
                    CSV_HEADER.join(","),
                    CSV_HEADER.join(","),
                    CSV_SPEED_COLUMNS.join(",")
                ),
            ));
        };
        let mut samples: Vec<Sample> = Vec::new();
        let mut speeds: Vec<SpeedReading> = Vec::new();
        for row in rows {
            let row = row.map_err(|e| malformed(csv_line(&e), e.to_string()))?;
            let line = row.position().map_or(0, |p| p.line());
            let field = |i: usize| row.get(i).unwrap_or("");
            let t_s: f64 = field(0)
                .parse()
                .map_err(|_| malformed(line, format!("t_s `{}` is not a number", field(0))))?;
            let voltage_v: f64 = field(1).parse().map_err(|_| {
                malformed(line, format!("voltage_v `{}` is not a number", field(1)))
            })?;
            let count: i32 = field(2).parse().map_err(|_| {
                malformed(
                    line,
                    format!("count `{}` is not a 32-bit signed integer", field(2)),
                )
            })?;
            if !t_s.is_finite() || !voltage_v.is_finite() {
                return Err(malformed(line, "t_s and voltage_v must be finite".into()));
            }
            if let Some(prev) = samples.last() {
                if t_s <= prev.t_s {
                    return Err(malformed(
                        line,
                        format!("time {t_s} s does not increase (previous {} s)", prev.t_s),
                    ));
                }
            }
            samples.push(Sample {
                t_s,
                voltage_v,
                count,
            });
            if has_speeds {
                let (time, speed) = (field(3), field(4));
                match (time.is_empty(), speed.is_empty()) {
                    (true, true) => {}
                    (false, false) => {
                        let t_s: f64 = time
                            .parse()
                            .ok()
                            .filter(|t: &f64| t.is_finite())
                            .ok_or_else(|| {
                                malformed(
                                    line,
                                    format!("speed_t_s `{time}` is not a finite number"),
                                )
                            })?;
                        let counts_s: i32 = speed.parse().map_err(|_| {
                            malformed(
                                line,
                                format!("speed_counts_s `{speed}` is not a 32-bit signed integer"),
                            )
                        })?;
                        if let Some(prev) = speeds.last() {
                            if t_s <= prev.t_s {
                                return Err(malformed(
                                    line,
                                    format!(
                                        "speed time {t_s} s does not increase (previous {} s)",
                                        prev.t_s
                                    ),
                                ));
                            }
                        }
                        speeds.push(SpeedReading { t_s, counts_s });
                    }
                    _ => {
                        return Err(malformed(
                            line,
                            "speed_t_s and speed_counts_s must both be given or both be empty"
                                .into(),
                        ))
                    }
                }
            }
        }
        if samples.is_empty() {
            return Err(malformed(2, "no samples after the header".into()));
        }
        Ok(StepRecord {
            name,
            samples,
            speeds,
            ramp,
        })
    }

    /// Reads a record from a CSV file, named by its path.
    pub fn from_csv_path(path: &Path) -> Result<Self, IdentifyError> {
        let name = path.display().to_string();
        let file = std::fs::File::open(path).map_err(|source| IdentifyError::Io {
            path: name.clone(),
            source,
        })?;
        StepRecord::from_csv_reader(name, std::io::BufReader::new(file))
    }

    /// Writes the record as CSV with the header `t_s,voltage_v,count`, and the two speed
    /// columns when it has speed readings (the i-th reading on the i-th row; rows beyond the
    /// readings leave them empty).
    pub fn write_csv<W: Write>(&self, writer: W) -> Result<(), IdentifyError> {
        let fail = |e: csv::Error| IdentifyError::Write {
            record: self.name.clone(),
            reason: e.to_string(),
        };
        if self.speeds.len() > self.samples.len() {
            return Err(IdentifyError::Write {
                record: self.name.clone(),
                reason: format!(
                    "{} speed readings do not fit on {} rows",
                    self.speeds.len(),
                    self.samples.len()
                ),
            });
        }
        let mut writer = writer;
        if let Some(ramp) = self.ramp {
            writeln!(
                writer,
                "# {CSV_DUTY_ACCEL_KEY}={} {CSV_SUPPLY_KEY}={}",
                ramp.accel_counts_s, ramp.supply_v
            )
            .map_err(|e| fail(e.into()))?;
        }
        let mut csv = csv::Writer::from_writer(writer);
        if self.speeds.is_empty() {
            csv.write_record(CSV_HEADER).map_err(fail)?;
        } else {
            csv.write_record(CSV_HEADER.iter().chain(&CSV_SPEED_COLUMNS))
                .map_err(fail)?;
        }
        for (i, s) in self.samples.iter().enumerate() {
            let mut row = vec![
                s.t_s.to_string(),
                s.voltage_v.to_string(),
                s.count.to_string(),
            ];
            if !self.speeds.is_empty() {
                match self.speeds.get(i) {
                    Some(v) => row.extend([v.t_s.to_string(), v.counts_s.to_string()]),
                    None => row.extend([String::new(), String::new()]),
                }
            }
            csv.write_record(row).map_err(fail)?;
        }
        csv.flush().map_err(|e| fail(e.into()))
    }

    /// Refuses a record no leg with a usable stroke of `stroke_mm` can have made: a time,
    /// voltage or speed-reading time that is not finite, times that do not increase, or counts
    /// that, through `cal`, span more than the stroke (wherever the encoder's zero was, no
    /// placement of the stroke holds them all; one jump beyond it between two rows is such a
    /// span). The error names the row (1-based, after the header).
    pub fn check_physical(&self, cal: &Calibration, stroke_mm: f64) -> Result<(), IdentifyError> {
        let impossible = |row: usize, reason: String| IdentifyError::Impossible {
            record: self.name.clone(),
            row,
            reason,
        };
        let limit_mm = stroke_mm * (1.0 + STROKE_SPAN_TOLERANCE);
        // The lowest and highest stroke so far, with the rows that reached them.
        let mut low: Option<(f64, usize)> = None;
        let mut high: Option<(f64, usize)> = None;
        let mut previous_t = f64::NEG_INFINITY;
        for (i, s) in self.samples.iter().enumerate() {
            let row = i + 1;
            if !s.t_s.is_finite() || !s.voltage_v.is_finite() {
                return Err(impossible(
                    row,
                    format!("t_s {} and voltage_v {} must be finite", s.t_s, s.voltage_v),
                ));
            }
            if s.t_s <= previous_t {
                return Err(impossible(
                    row,
                    format!(
                        "time {} s does not increase (previous {previous_t} s)",
                        s.t_s
                    ),
                ));
            }
            previous_t = s.t_s;
            let y = cal.stroke_mm(i64::from(s.count));
            let (lowest, low_row) = *low.get_or_insert((y, row));
            let (highest, high_row) = *high.get_or_insert((y, row));
            let (span, other_row) = if y - lowest >= highest - y {
                (y - lowest, low_row)
            } else {
                (highest - y, high_row)
            };
            if span > limit_mm {
                return Err(impossible(
                    row,
                    format!(
                        "t = {} s: count {} is {span:.1} mm of stroke from row \
                         {other_row}'s, more than the whole {stroke_mm} mm stroke (no leg \
                         can have made this record)",
                        s.t_s, s.count
                    ),
                ));
            }
            if y < lowest {
                low = Some((y, row));
            }
            if y > highest {
                high = Some((y, row));
            }
        }
        if let Some(i) = self.speeds.iter().position(|r| !r.t_s.is_finite()) {
            return Err(IdentifyError::BadRecord {
                record: self.name.clone(),
                reason: format!(
                    "speed reading {}: speed_t_s {} must be finite",
                    i + 1,
                    self.speeds[i].t_s
                ),
            });
        }
        Ok(())
    }

    /// Locates the step: 0 V before it, one constant voltage from it to the end.
    pub fn step(&self) -> Result<Step, IdentifyError> {
        let bad = |reason: String| IdentifyError::BadRecord {
            record: self.name.clone(),
            reason,
        };
        let last = self
            .samples
            .last()
            .ok_or_else(|| bad("no samples".into()))?;
        let u = last.voltage_v;
        if u.abs() <= SAME_VOLTAGE_V {
            return Err(bad("the record ends at 0 V: it holds no step".into()));
        }
        let index = self
            .samples
            .iter()
            .rposition(|s| (s.voltage_v - u).abs() > SAME_VOLTAGE_V)
            .map_or(0, |i| i + 1);
        if let Some((i, s)) = self.samples[..index]
            .iter()
            .enumerate()
            .find(|(_, s)| s.voltage_v.abs() > SAME_VOLTAGE_V)
        {
            return Err(bad(format!(
                "sample {} (t = {} s) applies {} V: a record must rest at 0 V until one step \
                 to {u} V",
                i + 1,
                s.t_s,
                s.voltage_v
            )));
        }
        let after = self.samples.len() - index;
        if after < MIN_STEP_SAMPLES {
            return Err(bad(format!(
                "only {after} samples after the step, need at least {MIN_STEP_SAMPLES}"
            )));
        }
        Ok(Step {
            index,
            t0_s: self.samples[index].t_s,
            voltage_v: u,
        })
    }
}

/// The leading `#` comment lines of a record's text: the duty ramp they give (if any), how
/// many lines they take, and the text after them.
fn read_comments<'t>(
    name: &str,
    text: &'t str,
) -> Result<(Option<DutyRamp>, u64, &'t str), IdentifyError> {
    let malformed = |line: u64, reason: String| IdentifyError::Malformed {
        record: name.to_string(),
        line,
        reason,
    };
    let mut rest = text;
    let mut lines = 0;
    let (mut accel, mut supply) = (None, None);
    while rest.starts_with('#') {
        let end = rest.find('\n').map_or(rest.len(), |i| i + 1);
        let comment = &rest[1..end];
        lines += 1;
        rest = &rest[end..];
        for pair in comment.split_whitespace() {
            let Some((key, value)) = pair.split_once('=') else {
                continue;
            };
            if key == CSV_DUTY_ACCEL_KEY {
                let parsed: u32 = value.parse().map_err(|_| {
                    malformed(
                        lines,
                        format!("{CSV_DUTY_ACCEL_KEY} `{value}` is not a 32-bit unsigned integer"),
                    )
                })?;
                accel = Some(parsed);
            } else if key == CSV_SUPPLY_KEY {
                let parsed = value
                    .parse()
                    .ok()
                    .filter(|v: &f64| v.is_finite() && *v > 0.0)
                    .ok_or_else(|| {
                        malformed(
                            lines,
                            format!("{CSV_SUPPLY_KEY} `{value}` is not a positive voltage"),
                        )
                    })?;
                supply = Some(parsed);
            }
        }
    }
    let ramp = match (accel, supply) {
        (None, None) => None,
        (Some(accel_counts_s), Some(supply_v)) => Some(DutyRamp {
            accel_counts_s,
            supply_v,
        }),
        _ => {
            return Err(malformed(
                lines,
                format!("the comments give one of {CSV_DUTY_ACCEL_KEY} and {CSV_SUPPLY_KEY}: a duty ramp needs both"),
            ))
        }
    };
    Ok((ramp, lines, rest))
}

/// Line number carried by a csv error, 0 when it has none.
fn csv_line(e: &csv::Error) -> u64 {
    e.position().map_or(0, |p| p.line())
}

/// One speed sample from a central difference of the stroke.
///
/// The speed is (y(τ_hi) − y(τ_lo)) / (τ_hi − τ_lo) with τ_lo, τ_hi the times `h` samples
/// before and after the centre sample: a linear filter whose effect on any model can be
/// reproduced exactly by applying the same difference to the model's stroke, which is how the
/// estimators use it (no filter-gain correction is needed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SpeedSample {
    /// Time since the step of the earlier end, s.
    pub tau_lo: f64,
    /// Time since the step of the centre sample, s.
    pub tau: f64,
    /// Time since the step of the later end, s.
    pub tau_hi: f64,
    /// Speed, mm/s.
    pub speed: f64,
}

impl SpeedSample {
    /// The same central difference applied to a stroke-level function of τ.
    pub fn difference(&self, f: impl Fn(f64) -> f64) -> f64 {
        (f(self.tau_hi) - f(self.tau_lo)) / (self.tau_hi - self.tau_lo)
    }
}

/// A record prepared for estimation: times relative to the step, stroke in mm, speed.
#[derive(Debug, Clone)]
pub(crate) struct Trace {
    /// Record name, for errors.
    pub name: String,
    /// Step voltage u_D, V.
    pub u_d: f64,
    /// Time since the step τ = t − t_0 for every sample (negative before the step), s.
    pub tau: Vec<f64>,
    /// Stroke from eq. 8 for every sample, mm.
    pub stroke: Vec<f64>,
    /// Half-span of the central difference, samples.
    pub h: usize,
    /// Central-difference speed wherever both ends exist.
    pub speed: Vec<SpeedSample>,
    /// The controller's speed readings after the step, each the mean over its counting
    /// window before its request, or the speed at it for window 0 (empty when the record has
    /// none).
    pub measured_speed: Vec<SpeedSample>,
    /// The controller's speed readings wholly before the step, the same way.
    pub rest_speed: Vec<SpeedSample>,
    /// Rate at which the applied voltage rose to u_D through the board's duty ramp, V/s;
    /// `None` for an instantaneous step.
    pub ramp_v_per_s: Option<f64>,
}

impl Trace {
    /// Converts a record with eq. 8 and differentiates it over ±`half_span_s` (at least one
    /// sample); its speed readings are each the mean over the `speed_window_s` before it
    /// (0: the speed at it).
    pub fn new(
        record: &StepRecord,
        cal: &Calibration,
        half_span_s: f64,
        speed_window_s: f64,
    ) -> Result<Self, IdentifyError> {
        let step = record.step()?;
        let tau: Vec<f64> = record.samples.iter().map(|s| s.t_s - step.t0_s).collect();
        let interval = match (tau.first(), tau.last()) {
            (Some(first), Some(last)) if tau.len() > 1 => (last - first) / (tau.len() - 1) as f64,
            _ => f64::INFINITY,
        };
        let h = ((half_span_s / interval).round() as usize).max(1);
        let stroke: Vec<f64> = record
            .samples
            .iter()
            .map(|s| cal.stroke_mm(i64::from(s.count)))
            .collect();
        let speed = central_difference(&tau, &stroke, h);
        let readings = record.speeds.iter().map(|r| {
            let at = r.t_s - step.t0_s;
            let (tau_lo, tau_hi) = if speed_window_s > 0.0 {
                (at - speed_window_s, at)
            } else {
                (at - INSTANT_HALF_SPAN_S, at + INSTANT_HALF_SPAN_S)
            };
            SpeedSample {
                tau_lo,
                tau: (tau_lo + tau_hi) / 2.0,
                tau_hi,
                speed: f64::from(r.counts_s) * cal.mm_per_count,
            }
        });
        let measured_speed = readings.clone().filter(|s| s.tau_lo > 0.0).collect();
        let rest_speed = readings.filter(|s| s.tau_hi <= 0.0).collect();
        Ok(Trace {
            name: record.name.clone(),
            u_d: step.voltage_v,
            tau,
            stroke,
            h,
            speed,
            measured_speed,
            rest_speed,
            ramp_v_per_s: record.ramp.and_then(|r| r.volts_per_s()),
        })
    }
}

/// Central difference of `y` over ±`h` samples (h ≥ 1).
pub(crate) fn central_difference(tau: &[f64], y: &[f64], h: usize) -> Vec<SpeedSample> {
    let h = h.max(1);
    if tau.len() <= 2 * h {
        return Vec::new();
    }
    (h..tau.len() - h)
        .map(|i| SpeedSample {
            tau_lo: tau[i - h],
            tau: tau[i],
            tau_hi: tau[i + h],
            speed: (y[i + h] - y[i - h]) / (tau[i + h] - tau[i - h]),
        })
        .collect()
}
