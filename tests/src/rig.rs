//! One end-to-end set-up: a scratch directory, a config, the emulator's pty and trace, and the
//! `platform-ctl run` arguments that point at them.

use std::path::PathBuf;

use plant_emulator::TraceRecord;
use platform_ctl::run::telemetry::read_all;
use platform_ctl::TelemetryRow;

use crate::error::Error;
use crate::legs::LegMap;
use crate::process::EmulatorProcess;
use crate::scratch::Scratch;

/// The deadline rule as shipped, and relaxed: these tests pin control and safety behaviour on
/// a shared two-core machine, not timing (loop timing is the bench's business).
pub const RELAXED_DEADLINES: (&str, &str) =
    ("max_missed_deadlines = 10", "max_missed_deadlines = 100000");

/// Wire time of the emulated link, as the real controllers at the config's baud.
pub const BAUD: &str = "115200";

/// Scratch directory, config and file names of one test.
#[derive(Debug, Clone)]
pub struct Rig {
    /// The directory.
    pub scratch: Scratch,
    /// The config every process reads.
    pub config: PathBuf,
    /// Where the emulator links its pty.
    pub link: PathBuf,
    /// The emulator's frame trace.
    pub trace: PathBuf,
    /// The run's telemetry.
    pub telemetry: PathBuf,
}

impl Rig {
    /// A rig named `name` whose config is the repository's with the relaxed deadline rule and
    /// `replacements` applied.
    pub fn new(name: &str, replacements: &[(&str, &str)]) -> Result<Self, Error> {
        let scratch = Scratch::new(name)?;
        let mut all = vec![RELAXED_DEADLINES];
        all.extend_from_slice(replacements);
        let config = scratch.config(&all)?;
        Ok(Self {
            link: scratch.path("bus"),
            trace: scratch.path("trace.txt"),
            telemetry: scratch.path("telemetry.csv"),
            config,
            scratch,
        })
    }

    /// Starts the emulator on the rig's pty with its trace and real wire timing, plus `extra`
    /// arguments (faults).
    pub fn emulator(&self, extra: &[&str]) -> Result<EmulatorProcess, Error> {
        let mut args = vec!["--baud", BAUD];
        args.extend_from_slice(extra);
        EmulatorProcess::spawn(&self.config, &self.link, Some(&self.trace), &args)
    }

    /// `platform-ctl run` arguments: `--step <step> --duration <duration_s>` on `port`.
    pub fn run_args(&self, port: &str, step: &str, duration_s: &str) -> Vec<String> {
        self.ctl_args("run", port, &["--step", step], duration_s)
    }

    /// `platform-ctl follow` arguments on `port`, taking datagrams on a free loopback port,
    /// dropping targets out of the workspace, for `duration_s`.
    pub fn follow_args(&self, port: &str, duration_s: &str) -> Vec<String> {
        let extra = ["--listen", "127.0.0.1:0", "--out-of-workspace", "drop"];
        self.ctl_args("follow", port, &extra, duration_s)
    }

    /// `platform-ctl <command>` on `port` with the rig's config and telemetry, `extra`
    /// arguments before `--duration <duration_s>`.
    fn ctl_args(&self, command: &str, port: &str, extra: &[&str], duration_s: &str) -> Vec<String> {
        let config = self.config.display().to_string();
        let telemetry = self.telemetry.display().to_string();
        let mut args = vec![command, "--config", &config, "--port", port];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["--duration", duration_s, "--telemetry", &telemetry]);
        args.into_iter().map(str::to_owned).collect()
    }

    /// The telemetry rows written.
    pub fn rows(&self) -> Result<Vec<TelemetryRow>, Error> {
        let file = std::fs::File::open(&self.telemetry)
            .map_err(|e| Error::io(format!("open {}", self.telemetry.display()), e))?;
        Ok(read_all(file)?)
    }

    /// The emulator's trace records.
    pub fn trace(&self) -> Result<Vec<TraceRecord>, Error> {
        crate::trace::read(&self.trace)
    }

    /// The config's leg map.
    pub fn legs(&self) -> Result<LegMap, Error> {
        LegMap::load(&self.config)
    }
}

/// Arguments as `&str`, for [`crate::PlatformCtl::spawn`].
pub fn as_strs(args: &[String]) -> Vec<&str> {
    args.iter().map(String::as_str).collect()
}
