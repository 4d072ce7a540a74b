//! What the workspace's command-line programs share.

pub mod ci;
pub mod logging;
pub mod realtime;
pub mod report;
#[cfg(feature = "clap")]
pub mod usage;
