//! End-to-end test support: finding (or building) the real binaries, running `plant-emulator`
//! on a pty and `platform-ctl` against it, and reading what they leave behind: the emulator's
//! frame trace, the telemetry CSV and the run summary.
//!
//! Map: [`bins`] (locate or build the binaries), [`scratch`] (a directory and config per
//! test), [`process`] (the two processes), [`rig`] (one set-up), [`trace`] (frames the emulator saw and sent),
//! [`summary`] (the counters line of a run), [`stream`] (follow's datagrams and dashboard), [`legs`] (leg map and eq. 8 for matching
//! telemetry against the trace), [`error`].

pub mod bins;
pub mod browser;
pub mod error;
pub mod legs;
pub mod process;
pub mod rig;
pub mod scratch;
pub mod stream;
pub mod summary;
pub mod trace;

pub use bins::{binary, EMULATOR, PLATFORM_CTL, ROBOCLAW};
pub use error::{Error, ErrorKind};
pub use legs::LegMap;
pub use process::{EmulatorProcess, Finished, PlatformCtl};
pub use rig::{as_strs, Rig};
pub use scratch::Scratch;
pub use summary::Counters;
