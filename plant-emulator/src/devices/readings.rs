//! What the boards report of the plant and of themselves: status (cmd 90), speeds (cmds
//! 18/19, 30/31, 79) and currents (cmd 49).

use roboclaw_driver::{Reply, Status};

use super::units::tenths;
use super::{Ch, Devices};

/// Speed samples per second: the board counts encoder pulses over 1/300 s (cmds 18/19, 30/31, 79).
const SPEED_SAMPLE_HZ: f64 = 300.0;
/// 10 mA per unit of the current readings.
const CENTIAMPS: f64 = 100.0;

impl Devices {
    pub(super) fn status(&self, i: usize) -> Status {
        let c = &self.controllers[i];
        let mut status = Status::empty();
        let main = tenths(self.plant.config().actuator.supply_v);
        if main > c.main_limits.1 {
            status |= Status::MAIN_BATTERY_HIGH_WARNING;
        }
        if self.main_battery_low(i) {
            // Manual, "90 - Read Status": Main Voltage Low Warning, 0x080000.
            status |= Status::MAIN_BATTERY_LOW_WARNING;
        }
        let logic = tenths(self.settings.logic_battery_v);
        if logic > c.logic_limits.1 {
            status |= Status::LOGIC_BATTERY_HIGH_ERROR;
        }
        if logic < c.logic_limits.0 {
            status |= Status::LOGIC_BATTERY_LOW_ERROR;
        }
        status
    }

    pub(super) fn speed_reply(&self, i: usize, ch: Ch) -> Reply {
        let speed = self.speed_counts(i, ch);
        Reply::Speed {
            speed,
            backwards: speed < 0,
        }
    }

    /// The speed cmds 18/19, 30/31 and 79 report, counts/s.
    ///
    /// RoboClaw user manual, "18 - Read Encoder Speed M1" to "19", "30 - Read Raw Speed M1" to
    /// "31" and "79 - Read Raw Speeds": the speed is counted in pulses per second, measured over
    /// 1/300 s, so it is a whole number of counts in that window times 300. The emulator takes
    /// the plant's velocity and rounds it to the nearest multiple of [`SPEED_SAMPLE_HZ`] (the
    /// count one window at that speed would hold); the speed loop still runs on the velocity
    /// itself, so only what is reported is quantised. Cmd 108 ("108 - Read Motor Average
    /// Speeds") is the count over the last second, a whole number of counts/s without that step.
    pub(super) fn speed_counts(&self, i: usize, ch: Ch) -> i32 {
        let leg = self.controllers[i].channels[ch as usize].leg;
        let counts_in_window = (self.plant.velocity_counts_s(leg) / SPEED_SAMPLE_HZ).round();
        saturate_i32(counts_in_window * SPEED_SAMPLE_HZ)
    }

    pub(super) fn current(&self, i: usize, ch: Ch) -> i16 {
        let leg = self.controllers[i].channels[ch as usize].leg;
        // RoboClaw user manual, "49 - Read Motor Currents": two 2-byte values in 10 mA units.
        // The manual gives no sign, but Basicmicro's libraries sign-extend both values: the
        // board reports the signed winding current, negative while driving in reverse.
        let centiamps = (self.plant.current_a(leg) * CENTIAMPS).round();
        centiamps.clamp(-f64::from(i16::MAX), f64::from(i16::MAX)) as i16
    }
}

fn saturate_i32(value: f64) -> i32 {
    value
        .round()
        .clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
}
