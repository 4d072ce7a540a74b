//! The recorder: arm, wait for rest, rest, step and poll, the motor stopped on every path.

use std::time::Duration;

use platform_model::Channel;
use roboclaw_driver::Clock;
use roboclaw_driver::{Client, ClientBuilder, Transport};

use super::duty_accel::DutyAccelSetup;
use super::error::{Phase, RecordError};
use super::plan::StepPlan;
use super::recording::Recording;
use super::stamped::Stamped;
use super::{REST_STILL_MM, REST_STILL_S};
use crate::dataset::{DutyRamp, Sample, SpeedReading, StepRecord};

/// Records steps through a driver client whose writes are stamped on a clock.
#[derive(Debug)]
pub struct Recorder<T, C> {
    pub(super) client: Client<Stamped<T, C>>,
    failed_reads: u64,
    pub(super) duty_accel: Option<DutyAccelSetup>,
}

impl<T: Transport, C: Clock> Recorder<T, C> {
    /// A recorder over `transport` with `builder`'s timeout and retries, stamping on `clock`.
    pub fn new(builder: ClientBuilder, transport: T, clock: C) -> Self {
        Self {
            client: builder.build(Stamped::new(transport, clock)),
            failed_reads: 0,
            duty_accel: None,
        }
    }

    /// The transport under the client.
    pub fn transport(&self) -> &T {
        self.client.transport().inner()
    }

    /// The transport under the client, mutably.
    pub fn transport_mut(&mut self) -> &mut T {
        self.client.transport_mut().inner_mut()
    }

    /// Gives back the transport.
    pub fn into_transport(self) -> T {
        self.client.into_transport().into_inner()
    }

    /// Records `plan`'s step; the motor is at duty 0 afterwards, whatever happened.
    pub fn record(&mut self, plan: &StepPlan) -> Result<Recording, RecordError> {
        plan.validate()?;
        let before = self.client.stats();
        self.failed_reads = 0;
        let outcome = self.run(plan);
        let stop = self.duty(plan, 0).map_err(|source| (Phase::Stop, source));
        let (record, travel_limited, waited_s) = match (outcome, stop) {
            (Ok(done), Ok(_)) => done,
            (Ok(_), Err((phase, source))) => {
                return Err(RecordError::Link {
                    phase,
                    error: source,
                })
            }
            (Err(cause), Ok(_)) => return Err(cause),
            (Err(cause), Err((_, stop))) => {
                return Err(RecordError::NotStopped {
                    cause: Box::new(cause),
                    stop,
                })
            }
        };
        let after = self.client.stats();
        let rest = record
            .samples
            .iter()
            .take_while(|s| s.voltage_v == 0.0)
            .filter(|s| s.t_s >= plan.rest_s / 2.0);
        let (low, high) = rest.fold((i64::MAX, i64::MIN), |(lo, hi), s| {
            (lo.min(i64::from(s.count)), hi.max(i64::from(s.count)))
        });
        Ok(Recording {
            rest_spread_counts: high.saturating_sub(low).max(0),
            waited_s,
            failed_reads: self.failed_reads,
            record,
            travel_limited,
            stats: after.since(before),
        })
    }

    /// Arm, wait for rest, rest, step, poll; the caller stops the motor. Gives the record,
    /// whether it hit the travel limit, and how long the wait for rest took.
    fn run(&mut self, plan: &StepPlan) -> Result<(StepRecord, bool, f64), RecordError> {
        self.arm(plan)?;
        let ramp = DutyRamp {
            accel_counts_s: self.set_up_duty_accel(plan)?.on(plan.channel),
            supply_v: plan.supply_v,
        };
        let stopped = self.duty(plan, 0).map_err(|source| RecordError::Link {
            phase: Phase::Rest,
            error: source,
        })?;
        self.wait_for_rest(plan, stopped)?;
        let origin = self.stamp();
        let waited_s = seconds_since(stopped, origin);
        let mut samples: Vec<Sample> = Vec::new();
        let mut speeds: Vec<SpeedReading> = Vec::new();

        // Rest: at least one reading, so the step row has a count.
        let mut rest_count;
        loop {
            let (t, count) = self.read_sample(plan, origin, 0.0, &mut samples)?;
            self.read_speed(plan, origin, &mut speeds)?;
            rest_count = count;
            if t >= plan.rest_s {
                break;
            }
        }

        let step_at = self
            .duty(plan, plan.duty())
            .map_err(|source| RecordError::Link {
                phase: Phase::Step,
                error: source,
            })?;
        let t_step = seconds_since(origin, step_at);
        let voltage_v = plan.applied_voltage_v();
        push(
            &mut samples,
            Sample {
                t_s: t_step,
                voltage_v,
                count: rest_count,
            },
        )?;
        let max_travel_counts = plan.max_travel_mm.map(|mm| mm / plan.mm_per_count);
        loop {
            let (t, count) = self.read_sample(plan, origin, voltage_v, &mut samples)?;
            self.read_speed(plan, origin, &mut speeds)?;
            let travel = f64::from(count.wrapping_sub(rest_count)).abs();
            let limited = max_travel_counts.is_some_and(|limit| travel >= limit);
            if limited || t - t_step >= plan.duration_s {
                let record = StepRecord {
                    name: plan.name(),
                    samples,
                    speeds,
                    ramp: Some(ramp),
                };
                return Ok((record, limited, waited_s));
            }
        }
    }

    /// Arms the controller's serial timeout (cmd 14) when the plan asks for it.
    pub(super) fn arm(&mut self, plan: &StepPlan) -> Result<(), RecordError> {
        if let Some(timeout) = plan.serial_timeout {
            self.client
                .set_serial_timeout(plan.address, timeout)
                .map_err(|source| RecordError::Link {
                    phase: Phase::Arm,
                    error: source,
                })?;
        }
        Ok(())
    }

    /// Reads the encoder at duty 0 until the mean count of the last [`REST_STILL_S`]'s two
    /// halves differ by at most [`REST_STILL_MM`], or fails once the plan's wait (from
    /// `stopped`) is over.
    pub(super) fn wait_for_rest(
        &mut self,
        plan: &StepPlan,
        stopped: Duration,
    ) -> Result<(), RecordError> {
        if plan.max_wait_s == 0.0 {
            return Ok(());
        }
        let mut window: std::collections::VecDeque<(f64, i32)> = Default::default();
        loop {
            let (t, count) = self.read(plan, stopped)?;
            window.push_back((t, count));
            // Keep the readings of the last still window, and one at or before its start.
            while window.len() > 2 && window[1].0 <= t - REST_STILL_S {
                window.pop_front();
            }
            let covered = t - window[0].0 >= REST_STILL_S;
            let middle = t - REST_STILL_S / 2.0;
            let mean = |half: &mut dyn Iterator<Item = &(f64, i32)>| {
                let (sum, n) = half.fold((0.0, 0usize), |(sum, n), &(_, c)| {
                    (sum + f64::from(c), n + 1)
                });
                sum / n.max(1) as f64
            };
            let early = mean(&mut window.iter().filter(|r| r.0 < middle));
            let late = mean(&mut window.iter().filter(|r| r.0 >= middle));
            let drift_mm = (late - early).abs() * plan.mm_per_count;
            if covered && drift_mm <= REST_STILL_MM {
                return Ok(());
            }
            if t >= plan.max_wait_s {
                return Err(RecordError::NotAtRest {
                    waited_s: t,
                    drift_mm,
                    still_s: REST_STILL_S,
                    still_mm: REST_STILL_MM,
                });
            }
        }
    }

    /// Reads the controller's speed when the plan asks for it and appends it to `speeds`; a
    /// failed read is counted and skipped (the next count comes first), up to the plan's
    /// streak.
    fn read_speed(
        &mut self,
        plan: &StepPlan,
        origin: Duration,
        speeds: &mut Vec<SpeedReading>,
    ) -> Result<(), RecordError> {
        if !plan.read_speeds {
            return Ok(());
        }
        let mut streak = 0;
        loop {
            let reading = match plan.channel {
                Channel::M1 => self.client.read_speed_m1(plan.address),
                Channel::M2 => self.client.read_speed_m2(plan.address),
            };
            match reading {
                Ok(counts_s) => {
                    let t_s = seconds_since(origin, self.stamp());
                    if speeds.last().is_some_and(|last| t_s <= last.t_s) {
                        return Err(RecordError::Clock {
                            previous_s: speeds.last().map_or(0.0, |l| l.t_s),
                            now_s: t_s,
                        });
                    }
                    speeds.push(SpeedReading { t_s, counts_s });
                    return Ok(());
                }
                Err(source) => {
                    self.failed_reads += 1;
                    streak += 1;
                    if streak >= plan.max_failed_reads {
                        return Err(RecordError::Link {
                            phase: Phase::ReadSpeed,
                            error: source,
                        });
                    }
                }
            }
        }
    }

    /// Commands `duty` on the plan's channel; returns when the request went out.
    pub(super) fn duty(
        &mut self,
        plan: &StepPlan,
        duty: i16,
    ) -> Result<Duration, roboclaw_driver::Error> {
        match plan.channel {
            Channel::M1 => self.client.duty_m1(plan.address, duty)?,
            Channel::M2 => self.client.duty_m2(plan.address, duty)?,
        }
        Ok(self.stamp())
    }

    /// Reads the plan's encoder and appends the reading, at `voltage_v`, to `samples`; gives
    /// its seconds since `origin` and count.
    fn read_sample(
        &mut self,
        plan: &StepPlan,
        origin: Duration,
        voltage_v: f64,
        samples: &mut Vec<Sample>,
    ) -> Result<(f64, i32), RecordError> {
        let (t, count) = self.read(plan, origin)?;
        push(
            samples,
            Sample {
                t_s: t,
                voltage_v,
                count,
            },
        )?;
        Ok((t, count))
    }

    /// Reads the plan's encoder: seconds since `origin` and the count.
    /// A failed read is counted and tried again, up to the plan's streak.
    pub(super) fn read(
        &mut self,
        plan: &StepPlan,
        origin: Duration,
    ) -> Result<(f64, i32), RecordError> {
        let mut streak = 0;
        loop {
            let reading = match plan.channel {
                Channel::M1 => self.client.read_encoder_m1(plan.address),
                Channel::M2 => self.client.read_encoder_m2(plan.address),
            };
            match reading {
                Ok((count, _status)) => return Ok((seconds_since(origin, self.stamp()), count)),
                Err(source) => {
                    self.failed_reads += 1;
                    streak += 1;
                    if streak >= plan.max_failed_reads {
                        return Err(RecordError::Link {
                            phase: Phase::Read,
                            error: source,
                        });
                    }
                }
            }
        }
    }

    /// When the last request went out: after a transaction that succeeded, its own.
    pub(super) fn stamp(&self) -> Duration {
        self.client.transport().written_at()
    }
}

/// Appends `sample`, refusing a time that does not increase (the record needs strict order).
fn push(samples: &mut Vec<Sample>, sample: Sample) -> Result<(), RecordError> {
    if let Some(previous) = samples.last() {
        if sample.t_s <= previous.t_s {
            return Err(RecordError::Clock {
                previous_s: previous.t_s,
                now_s: sample.t_s,
            });
        }
    }
    samples.push(sample);
    Ok(())
}

fn seconds_since(origin: Duration, t: Duration) -> f64 {
    t.saturating_sub(origin).as_secs_f64()
}
