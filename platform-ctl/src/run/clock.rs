//! Time for the control loop: wall time against hardware, virtual time in the bench
//! (docs/architecture.md, "Time"). The one clock is the driver's, so the loop, the bus and the
//! driver's reply deadlines read the same time.

pub use roboclaw_driver::clock::{Clock, WallClock};
