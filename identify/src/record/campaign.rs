//! A whole identification campaign on one leg with one command (`bench record-steps`).
//!
//! For each voltage (by default ±12, ±6 and ±3 V: three moving steps on each side of the dead
//! zone, so each edge's line of eq. 14 rests on three points) the leg is driven back to
//! mid-stroke, left to come to rest, and stepped as `bench record-step` does, with the travel
//! limited so the step ends short of the stroke's end less a margin; every record goes to its
//! own CSV in the output folder, ready for `bench identify`.
//!
//! Where the leg is: the counts are relative to where it stood when the campaign began, which
//! is taken to be the home pose's stroke (the encoders read 0 there at power-up, as
//! `platform-ctl run` assumes without homing) unless `--start-stroke-mm` says otherwise.

use std::path::{Path, PathBuf};

use roboclaw_driver::Clock;
use roboclaw_driver::{Transport, MAX_DUTY};

use super::error::invalid;
use super::{
    Phase, RecordError, Recorder, Recording, StepPlan, DEFAULT_MAX_TRAVEL_MM, DEFAULT_MAX_WAIT_S,
};

/// The campaign's default step voltages, V.
pub const DEFAULT_VOLTAGES: [f64; 6] = [12.0, -12.0, 6.0, -6.0, 3.0, -3.0];

/// Default length of each step, s: the default settle time of `bench identify` (1 s) plus a
/// steady half second.
pub const DEFAULT_STEP_S: f64 = 1.5;

/// Default distance kept from both ends of the stroke, mm.
pub const DEFAULT_MARGIN_MM: f64 = 5.0;

/// A move is done once the leg is this close to its target, mm.
pub const MOVE_TOLERANCE_MM: f64 = 1.0;

/// Drive voltage per mm of error while moving, V/mm: full drive beyond 8 mm, so the coast
/// (under 1 mm from 3 V) stays within the tolerance.
const MOVE_GAIN_V_PER_MM: f64 = 1.0;

/// Least drive voltage while moving, V: beyond the dead zone of a leg like the paper's
/// (eq. 14: −1.365 V .. 1.935 V), which is not known before the campaign.
const MOVE_MIN_V: f64 = 3.0;

/// Most drive voltage while moving, V.
const MOVE_MAX_V: f64 = 8.0;

/// Fastest change of the drive voltage while moving, V/s. Every sudden change Δu of the
/// voltage leaves eq. 9's undamped second-order part ringing with k1·Δu; a ramp over T damps
/// that by |sinc(ωT/2)|, 0.2 for the 0.1 s this takes from 0 to 8 V at ω = 80 rad/s, so the
/// moves add little ringing to what the steps are recorded on.
const MOVE_SLEW_V_PER_S: f64 = 80.0;

/// Longest a move may take, s (the whole stroke at the least drive voltage is about 30 s).
const MOVE_LIMIT_S: f64 = 40.0;

/// Moves tried before a leg that coasted out of the tolerance is given up.
const MOVE_PASSES: usize = 3;

/// What to record: the leg, its voltages and timings, where it starts.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignPlan {
    /// The step template: the leg's controller and channel, supply, timings, slope; its
    /// voltage and travel limit are set per step.
    pub step: StepPlan,
    /// Step voltages, in order, V.
    pub voltages: Vec<f64>,
    /// Stroke the leg stands at when the campaign begins, mm.
    pub start_stroke_mm: f64,
    /// Usable stroke, mm.
    pub stroke_mm: f64,
    /// Distance kept from both ends, mm.
    pub margin_mm: f64,
}

impl CampaignPlan {
    /// Mid-stroke, where every step starts, mm.
    pub fn centre_mm(&self) -> f64 {
        self.stroke_mm / 2.0
    }

    /// Checks the plan; the error names the first bad value.
    pub fn validate(&self) -> Result<(), RecordError> {
        if !(self.stroke_mm.is_finite() && self.stroke_mm > 0.0) {
            return invalid("stroke_mm", self.stroke_mm, "> 0");
        }
        if !(self.margin_mm.is_finite()
            && self.margin_mm >= 0.0
            && self.margin_mm + MOVE_TOLERANCE_MM < self.centre_mm())
        {
            return invalid(
                "margin_mm",
                self.margin_mm,
                ">= 0 and well inside half the stroke",
            );
        }
        let inside = self.margin_mm..=self.stroke_mm - self.margin_mm;
        if !(self.start_stroke_mm.is_finite() && inside.contains(&self.start_stroke_mm)) {
            return invalid(
                "start_stroke_mm",
                self.start_stroke_mm,
                "inside the stroke less the margin",
            );
        }
        if self.voltages.is_empty() {
            return invalid("voltages", 0.0, "at least one");
        }
        for &v in &self.voltages {
            StepPlan {
                voltage_v: v,
                ..self.step.clone()
            }
            .validate()?;
        }
        Ok(())
    }
}

/// One recorded step of a campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignStep {
    /// The step as planned (its voltage and travel limit).
    pub plan: StepPlan,
    /// Where the move before it left the leg, mm of stroke.
    pub start_mm: f64,
    /// How long that move took, s.
    pub move_s: f64,
    /// The recording.
    pub recording: Recording,
}

impl<T: Transport, C: Clock> Recorder<T, C> {
    /// Records `campaign`'s steps, driving the leg to mid-stroke before each; the motor is at
    /// duty 0 afterwards, whatever happened. `on_step` gets each step as it is done.
    pub fn record_campaign(
        &mut self,
        campaign: &CampaignPlan,
        on_step: &mut dyn FnMut(&CampaignStep),
    ) -> Result<Vec<CampaignStep>, RecordError> {
        campaign.validate()?;
        let plan = &campaign.step;
        self.arm(plan)?;
        self.set_up_duty_accel(plan)?;
        let (_, origin_count) = self.read(plan, self.stamp())?;
        let stroke_of = |count: i32| {
            campaign.start_stroke_mm
                + f64::from(count.wrapping_sub(origin_count)) * plan.mm_per_count
        };
        let mut steps = Vec::new();
        for &voltage_v in &campaign.voltages {
            let moved = self.drive_to(campaign, &stroke_of);
            let (start_mm, move_s) = match moved {
                Ok(done) => done,
                Err(e) => return Err(self.stopped_after(plan, e)),
            };
            // The step ends short of the end it heads for, less the margin.
            let room = if voltage_v > 0.0 {
                campaign.stroke_mm - campaign.margin_mm - start_mm
            } else {
                start_mm - campaign.margin_mm
            };
            let step = StepPlan {
                voltage_v,
                max_travel_mm: Some(room.min(plan.max_travel_mm.unwrap_or(DEFAULT_MAX_TRAVEL_MM))),
                ..plan.clone()
            };
            let recording = self.record(&step)?;
            let done = CampaignStep {
                plan: step,
                start_mm,
                move_s,
                recording,
            };
            on_step(&done);
            steps.push(done);
        }
        Ok(steps)
    }

    /// Drives the leg to mid-stroke and lets it come to rest there (at most
    /// [`MOVE_PASSES`] tries when it coasts out of the tolerance): where it stopped, mm, and
    /// how long it took, s. Leaves the motor at duty 0 when it succeeds.
    fn drive_to(
        &mut self,
        campaign: &CampaignPlan,
        stroke_of: &dyn Fn(i32) -> f64,
    ) -> Result<(f64, f64), RecordError> {
        let plan = &campaign.step;
        let target = campaign.centre_mm();
        let inside = campaign.margin_mm..=campaign.stroke_mm - campaign.margin_mm;
        let begun = self.stamp();
        let fail = |reason: String| RecordError::Move {
            target_mm: target,
            reason,
        };
        for _ in 0..MOVE_PASSES {
            let mut drive = 0.0_f64;
            let mut last_t = None;
            loop {
                let (t, count) = self.read(plan, begun)?;
                let at = stroke_of(count);
                if !inside.contains(&at) {
                    return Err(fail(format!(
                        "the leg reached {at:.2} mm, outside {:.1}..{:.1} mm",
                        inside.start(),
                        inside.end()
                    )));
                }
                let error = target - at;
                if error.abs() <= MOVE_TOLERANCE_MM {
                    break;
                }
                if t > MOVE_LIMIT_S {
                    return Err(fail(format!(
                        "still {error:+.2} mm away after {t:.1} s: does the leg move at \
                         {MOVE_MIN_V} V?"
                    )));
                }
                let wanted = error.signum()
                    * (error.abs() * MOVE_GAIN_V_PER_MM).clamp(MOVE_MIN_V, MOVE_MAX_V);
                let slew = last_t.map_or(0.0, |last: f64| (t - last) * MOVE_SLEW_V_PER_S);
                drive += (wanted - drive).clamp(-slew, slew);
                last_t = Some(t);
                self.duty(plan, duty_for(drive, plan.supply_v))
                    .map_err(|error| RecordError::Link {
                        phase: Phase::Move,
                        error,
                    })?;
            }
            let stopped = self.duty(plan, 0).map_err(|error| RecordError::Link {
                phase: Phase::Move,
                error,
            })?;
            let rest = StepPlan {
                max_wait_s: plan.max_wait_s.max(DEFAULT_MAX_WAIT_S),
                ..plan.clone()
            };
            self.wait_for_rest(&rest, stopped)?;
            let (t, count) = self.read(plan, begun)?;
            let at = stroke_of(count);
            if (target - at).abs() <= MOVE_TOLERANCE_MM {
                return Ok((at, t));
            }
        }
        Err(fail(format!(
            "it coasted out of ±{MOVE_TOLERANCE_MM} mm {MOVE_PASSES} times"
        )))
    }

    /// Stops the motor after `cause`; the error says so when stopping failed too.
    fn stopped_after(&mut self, plan: &StepPlan, cause: RecordError) -> RecordError {
        match self.duty(plan, 0) {
            Ok(_) => cause,
            Err(stop) => RecordError::NotStopped {
                cause: Box::new(cause),
                stop,
            },
        }
    }
}

/// The duty applying `voltage_v` of `supply_v` (within ± the supply).
fn duty_for(voltage_v: f64, supply_v: f64) -> i16 {
    let full = f64::from(MAX_DUTY);
    (voltage_v / supply_v * full).round().clamp(-full, full) as i16
}

/// The CSV file a campaign step is written to, in `dir`.
pub fn record_path(dir: &Path, plan: &StepPlan) -> PathBuf {
    dir.join(format!("leg{}_{:+.1}V.csv", plan.leg, plan.voltage_v))
}
