//! Running the platform: the control loop generic over the hardware ([`LegBus`]) and time
//! ([`Clock`]), the safety rules that stop it, its telemetry and summary, and homing.

pub mod bus;
pub mod clock;
mod cycle;
pub mod homing;
pub mod json;
pub mod link;
pub mod metrics;
pub mod observer;
mod options;
pub mod recorder;
mod report;
mod runner;
pub mod safety;
pub mod scheduler;
pub mod summary;
pub mod telemetry;

pub use bus::{
    BoardSetup, BusError, BusErrorKind, ClientBus, CyclicBus, HardwareLifecycle, LegBus, PortsBus,
    SampledCounts,
};
pub use clock::{Clock, WallClock};
pub use json::{SummaryFileError, SummaryJson};
pub use observer::{CycleObserver, NoObserver};
pub use options::{RunError, RunErrorKind, RunOptions};
pub use recorder::OffLoopWriter;
pub(crate) use report::{write_closing, write_opening};
pub use report::{MissingFigure, Outcome, PrintedCounters, RunCounters, RunReport};
pub use runner::{
    leg_controller, LoopEnd, LoopResult, PlatformModel, Runner, RunnerBuilder, SetpointSource,
    TrajectorySource, Unset, ESTIMATE_MAX_ITERATIONS, ESTIMATE_TOLERANCE_MM,
};
pub use safety::SafetyMonitor;
pub use scheduler::Scheduler;
