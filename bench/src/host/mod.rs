//! Measurements of the host in real time: the real binaries on ptys, the loop rate on a link,
//! a busy host, the dashboard's load, the kernel's tty workers, the driver soak and the speed
//! of virtual time. Their figures depend on the machine they run on.

pub mod busy;
pub mod dashboard_load;
pub mod hil;
pub mod loop_rate;
pub mod soak;
pub mod tty_workers;
pub mod virtual_speed;
