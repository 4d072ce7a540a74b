//! `bench paper --hil`: the same scenarios through the real binaries in real time. For each
//! run a fresh `plant-emulator --link <tmp>/roboclaw --baud 115200` (the plant at rest at
//! home), then `platform-ctl run --port <link> ...` writing its telemetry, read back here.
//!
//! The binaries are taken from the folder of the running `bench` executable (target/<profile>/)
//! unless another is named; building them is the user's `cargo build --release`.
//!
//! The designed controller runs as `platform-ctl run --step dz=50 --gains designed`: the CLI
//! builds the very controller the in-process runs use (platform-ctl's
//! [`platform_ctl::DesignedController`]: gains, planned move, velocity and acceleration
//! feed-forward) from the same config. The paper-fit gains are the bench's own, and the CLI
//! takes plain eq. 17 gains only from `[control]`, so paper-fit runs get a copy of the config
//! with its gains and `--gains config`.

use std::ffi::OsStr;
use std::io::BufReader;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use plant_emulator::process::{wait_or_kill, EmulatorProcess, ProcessError, StderrTo};
use platform_ctl::run::telemetry::read_all;
use platform_ctl::Summary;
use thiserror::Error;

use crate::report::table::Source;
use crate::report::RunRecord;
use platform_ctl::Config;
use sim_rig::{Controller, Scenario, ScenarioError, Setup, DURATION_S};

/// Name of the emulator binary.
pub const EMULATOR_BIN: &str = "plant-emulator";
/// Name of the controller binary.
pub const CONTROLLER_BIN: &str = "platform-ctl";
/// Baud rate the emulator delays its replies at.
pub const HIL_BAUD: u32 = 115_200;
/// How long the emulator may take to print `ready`.
pub const READY_TIMEOUT: Duration = Duration::from_secs(10);
/// How long a run may take beyond its duration before it is killed.
pub const RUN_GRACE: Duration = Duration::from_secs(30);

/// Why a HIL run failed.
#[derive(Debug, Error)]
pub enum HilError {
    /// A binary is not where it was looked for.
    #[error("`{name}` not found at {path}: build the binaries first with `cargo build --release` (or pass --bin-dir)")]
    MissingBinary {
        /// Binary name.
        name: &'static str,
        /// Where it was expected.
        path: PathBuf,
    },
    /// The folder of the running executable is unknown.
    #[error("cannot locate the running executable: {0}")]
    CurrentExe(std::io::Error),
    /// A file or process operation failed.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// Underlying error.
        source: std::io::Error,
    },
    /// The emulator did not report `ready` in time, or exited.
    #[error("plant-emulator did not become ready: {0}")]
    NotReady(String),
    /// `platform-ctl run` failed.
    #[error("platform-ctl run ({run}) failed with {status}: {stderr}")]
    RunFailed {
        /// Scenario and controller.
        run: String,
        /// Exit status.
        status: String,
        /// What it printed on stderr.
        stderr: String,
    },
    /// `platform-ctl run` overran its duration by more than [`RUN_GRACE`].
    #[error("platform-ctl run ({0}) did not finish in time and was killed")]
    Timeout(String),
    /// The config copy could not be made.
    #[error("config: {0}")]
    Config(String),
    /// The scenario could not be planned.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The run's summary file could not be read back.
    #[error("summary of {run}: {source}")]
    Summary {
        /// Scenario and controller.
        run: String,
        /// Underlying error.
        source: serde_json::Error,
    },
    /// The telemetry could not be read back.
    #[error("telemetry of {run}: {source}")]
    Telemetry {
        /// Scenario and controller.
        run: String,
        /// Underlying error.
        source: platform_ctl::run::telemetry::TelemetryError,
    },
}

/// What callers of [`HilError`] branch on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum HilErrorKind {
    /// A binary is missing: build it.
    MissingBinary,
    /// A process failed or timed out.
    Process,
    /// Files, config or telemetry.
    Data,
}

impl HilError {
    /// The category of this error.
    pub fn kind(&self) -> HilErrorKind {
        match self {
            Self::MissingBinary { .. } => HilErrorKind::MissingBinary,
            Self::NotReady(_) | Self::RunFailed { .. } | Self::Timeout(_) => HilErrorKind::Process,
            Self::CurrentExe(_)
            | Self::Io { .. }
            | Self::Config(_)
            | Self::Scenario(_)
            | Self::Summary { .. }
            | Self::Telemetry { .. } => HilErrorKind::Data,
        }
    }
}

fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> HilError {
    let what = what.into();
    move |source| HilError::Io { what, source }
}

/// Paths of the two binaries a HIL run spawns.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HilBinaries {
    /// `plant-emulator`.
    pub emulator: PathBuf,
    /// `platform-ctl`.
    pub controller: PathBuf,
}

/// Finds both binaries in `dir`, or next to the running executable; names the missing one.
pub fn locate_binaries(dir: Option<&Path>) -> Result<HilBinaries, HilError> {
    let dir = match dir {
        Some(d) => d.to_path_buf(),
        None => {
            let exe = std::env::current_exe().map_err(HilError::CurrentExe)?;
            exe.parent().map(Path::to_path_buf).ok_or_else(|| {
                HilError::CurrentExe(std::io::Error::other("the executable has no folder"))
            })?
        }
    };
    let find = |name: &'static str| {
        let path = dir.join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
        if path.is_file() {
            Ok(path)
        } else {
            Err(HilError::MissingBinary { name, path })
        }
    };
    Ok(HilBinaries {
        emulator: find(EMULATOR_BIN)?,
        controller: find(CONTROLLER_BIN)?,
    })
}

/// The config's text with `[control]`'s kp, ki, kd replaced by `controller`'s gains.
pub fn config_with_gains(config: &Config, controller: &Controller) -> Result<String, HilError> {
    let mut config = config.clone();
    let g = controller.gains();
    (config.control.kp, config.control.ki, config.control.kd) = (g.kp, g.ki, g.kd);
    toml::to_string(&config).map_err(|e| HilError::Config(e.to_string()))
}

/// A fresh emulator on `link`, once it printed `ready`; killed when dropped, so no emulator
/// outlives its run.
fn start_emulator(
    bins: &HilBinaries,
    config: &Path,
    link: &Link,
    extra: &[String],
) -> Result<EmulatorProcess, HilError> {
    let baud = HIL_BAUD.to_string();
    let flag = match link {
        Link::Shared(_) => "--link",
        Link::PerController(_) => "--links",
    };
    let paths = link.arg();
    let mut args: Vec<&OsStr> = vec![
        "--config".as_ref(),
        config.as_os_str(),
        flag.as_ref(),
        paths.as_ref(),
        "--baud".as_ref(),
        baud.as_ref(),
    ];
    args.extend(extra.iter().map(OsStr::new));
    EmulatorProcess::spawn(&bins.emulator, args, StderrTo::Inherit, READY_TIMEOUT).map_err(|e| {
        match e {
            ProcessError::Io { what, source } => HilError::Io { what, source },
            other => HilError::NotReady(other.to_string()),
        }
    })
}

/// A thread reading one of the child's pipes to the end.
struct Drain {
    name: &'static str,
    thread: std::thread::JoinHandle<std::io::Result<String>>,
}

/// Starts reading `pipe` (platform-ctl's `name`) to the end on a thread of its own.
fn drain(
    pipe: Option<impl std::io::Read + Send + 'static>,
    name: &'static str,
) -> Result<Drain, HilError> {
    let pipe = pipe.ok_or_else(|| HilError::Io {
        what: format!("reading platform-ctl's {name}"),
        source: std::io::Error::other(format!("no {name} pipe")),
    })?;
    let thread = std::thread::spawn(move || {
        let mut text = String::new();
        std::io::Read::read_to_string(&mut BufReader::new(pipe), &mut text).map(|_| text)
    });
    Ok(Drain { name, thread })
}

impl Drain {
    /// Everything the pipe carried.
    fn finish(self) -> Result<String, HilError> {
        let what = format!("reading platform-ctl's {}", self.name);
        self.thread
            .join()
            .map_err(|_| HilError::Io {
                what: what.clone(),
                source: std::io::Error::other("the reader thread panicked"),
            })?
            .map_err(|source| HilError::Io { what, source })
    }
}

/// SCHED_FIFO priority the HIL runs ask for the emulator's I/O loop.
pub const RT_PRIORITY: u8 = hil_cli::realtime::DEFAULT_PRIORITY;

/// Arguments added to the two binaries' command lines.
#[derive(Debug, Clone, Default)]
pub struct HilExtra {
    /// Added to `platform-ctl run`.
    pub controller: Vec<String>,
    /// Added to `plant-emulator`.
    pub emulator: Vec<String>,
    /// The config the emulator reads instead of the run's (a plant unlike the model).
    pub emulator_config: Option<PathBuf>,
    /// One pty per controller (as USB RoboClaws each enumerate as their own port) instead of
    /// one shared link; platform-ctl then polls them concurrently.
    pub port_per_controller: bool,
}

/// The pty or ptys of a run.
enum Link {
    /// One link every controller answers on.
    Shared(PathBuf),
    /// One link per controller, in config order.
    PerController(Vec<PathBuf>),
}

impl Link {
    /// The links in `work` for `controllers` controllers.
    fn new(work: &Path, per_controller: bool, controllers: usize) -> Self {
        if per_controller {
            Self::PerController(
                (0..controllers)
                    .map(|i| work.join(format!("roboclaw{i}")))
                    .collect(),
            )
        } else {
            Self::Shared(work.join("roboclaw"))
        }
    }

    /// The path or comma-separated paths, as both binaries take them.
    fn arg(&self) -> std::ffi::OsString {
        match self {
            Self::Shared(path) => path.clone().into_os_string(),
            Self::PerController(paths) => paths
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(",")
                .into(),
        }
    }
}

impl HilExtra {
    /// Both binaries asking for SCHED_FIFO at `priority`, the run's config for both.
    pub fn realtime(priority: u8) -> Self {
        let rt = vec!["--rt-priority".to_owned(), priority.to_string()];
        Self {
            controller: rt.clone(),
            emulator: rt,
            emulator_config: None,
            port_per_controller: false,
        }
    }
}

/// What every run through the real binaries shares: the setup and its config file, the
/// binaries and a scratch folder.
#[derive(Debug, Clone, Copy)]
pub struct HilRig<'a> {
    /// The config's setup.
    pub setup: &'a Setup,
    /// The config file both binaries read.
    pub config_path: &'a Path,
    /// The binaries.
    pub bins: &'a HilBinaries,
    /// Scratch folder of the links and telemetry.
    pub work: &'a Path,
}

impl<'a> HilRig<'a> {
    /// The rig of `setup` read from `config_path`, `bins` and the scratch folder `work`.
    pub fn new(
        setup: &'a Setup,
        config_path: &'a Path,
        bins: &'a HilBinaries,
        work: &'a Path,
    ) -> Self {
        Self {
            setup,
            config_path,
            bins,
            work,
        }
    }
}

/// A scratch folder of this process for the runs of `name`, created.
pub fn scratch_folder(name: &str) -> Result<PathBuf, HilError> {
    let work = std::env::temp_dir().join(format!("bench-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&work).map_err(io(format!("creating {}", work.display())))?;
    Ok(work)
}

impl HilRig<'_> {
    /// One scenario × controller through the binaries with `extra` arguments: the run's
    /// record and its summary file.
    pub fn run(
        &self,
        scenario: Scenario,
        controller: &Controller,
        extra: &HilExtra,
    ) -> Result<(RunRecord, RunSummary), HilError> {
        let HilRig {
            setup,
            config_path,
            bins,
            work,
        } = *self;
        let name = format!("{scenario}_{}", controller.kind());
        let link = Link::new(
            work,
            extra.port_per_controller,
            setup.config.controllers.len(),
        );
        let telemetry = work.join(format!("{name}.csv"));
        let summary_json = work.join(format!("{name}.json"));
        let (trajectory, _) = setup.plan(scenario, controller, DURATION_S)?;
        let (config, gains) = match controller {
            Controller::PaperFit { .. } => {
                let copy = work.join(format!("{name}.toml"));
                std::fs::write(&copy, config_with_gains(&setup.config, controller)?)
                    .map_err(io(format!("writing {}", copy.display())))?;
                (copy, "config")
            }
            Controller::Designed(_) => (config_path.to_path_buf(), "designed"),
            Controller::NearLimit(_) => (config_path.to_path_buf(), "near-limit"),
        };
        let mut cmd = Command::new(&bins.controller);
        cmd.arg("run")
            .arg("--config")
            .arg(&config)
            .arg("--port")
            .arg(link.arg())
            .arg("--duration")
            .arg(DURATION_S.to_string())
            .arg("--telemetry")
            .arg(&telemetry)
            .arg("--summary-json")
            .arg(&summary_json)
            .arg("--step")
            .arg(scenario.step_arg())
            .arg("--gains")
            .arg(gains)
            .args(&extra.controller);
        let emulator_config = extra.emulator_config.as_deref().unwrap_or(&config);
        let emulator = start_emulator(bins, emulator_config, &link, &extra.emulator)?;
        let mut child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(io(format!("spawning {}", bins.controller.display())))?;
        // Drained while it runs: a full pipe would block its output, and so its control loop.
        let stderr_reader = drain(child.stderr.take(), "stderr")?;
        let stdout_reader = drain(child.stdout.take(), "stdout")?;
        let limit = Duration::from_secs_f64(DURATION_S) + RUN_GRACE;
        let Some(status) =
            wait_or_kill(&mut child, limit).map_err(io("waiting for platform-ctl"))?
        else {
            return Err(HilError::Timeout(name));
        };
        if let Err(e) = emulator.kill() {
            eprintln!("bench: could not stop plant-emulator: {e}");
        }
        let stderr = stderr_reader.finish()?;
        // What it printed is the report a person reads; the bench reads the summary file.
        stdout_reader.finish()?;
        if !status.success() {
            return Err(HilError::RunFailed {
                run: name,
                status: status.to_string(),
                stderr: stderr.trim().to_owned(),
            });
        }
        let printed = std::fs::read(&summary_json)
            .map_err(io(format!("reading {}", summary_json.display())))?;
        let run_summary = serde_json::from_slice(&printed).map_err(|source| HilError::Summary {
            run: name.clone(),
            source,
        })?;
        let bytes =
            std::fs::read(&telemetry).map_err(io(format!("reading {}", telemetry.display())))?;
        let rows = read_all(bytes.as_slice()).map_err(|source| HilError::Telemetry {
            run: name.clone(),
            source,
        })?;
        let geometry = setup.config.geometry().map_err(ScenarioError::from)?;
        let summary = Summary::compute(&rows, trajectory.as_ref(), &geometry, DURATION_S);
        let record = RunRecord {
            scenario,
            controller: controller.kind(),
            source: Source::Hil,
            telemetry_csv: bytes,
            rows,
            summary,
        };
        Ok((record, run_summary))
    }
}

/// What the bench reads of a run's `--summary-json` file: its counters, cycle time and the
/// loop's scheduling.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
pub struct RunSummary {
    /// Cycles run.
    pub cycles: u64,
    /// Cycles that overran their period.
    pub missed_deadlines: u64,
    /// Cycles with a transaction that failed after its retries.
    pub failed_cycles: u64,
    /// Retries the bus spent.
    pub retries: u64,
    /// Cycle times, ms.
    pub cycle_time_ms: CycleTimeMs,
    /// The loop thread's scheduling.
    pub scheduling: Option<String>,
}

/// Cycle times of a run, ms.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
pub struct CycleTimeMs {
    /// Mean.
    pub mean: f64,
    /// 99th percentile, `None` without one.
    pub p99: Option<f64>,
    /// Longest.
    pub max: f64,
}

/// Runs every scenario with every controller through the binaries, one fresh emulator each;
/// `on_run` is called with `scenario controller` after each run.
pub fn run_hil(
    setup: &Setup,
    config_path: &Path,
    controllers: &[Controller],
    bins: &HilBinaries,
    on_run: &mut dyn FnMut(&str),
) -> Result<Vec<RunRecord>, HilError> {
    // One folder (and so one pty link) per call, so two HIL runs in one process do not meet.
    static CALLS: AtomicUsize = AtomicUsize::new(0);
    let call = CALLS.fetch_add(1, Ordering::Relaxed);
    let work = std::env::temp_dir().join(format!("bench-hil-{}-{call}", std::process::id()));
    std::fs::create_dir_all(&work).map_err(io(format!("creating {}", work.display())))?;
    let rig = HilRig::new(setup, config_path, bins, &work);
    let mut records = Vec::new();
    let mut result = Ok(());
    'outer: for scenario in Scenario::ALL {
        for controller in controllers {
            // Both binaries real-time where the host allows it, so the paper's HIL runs keep
            // their deadlines on a busy host.
            let extra = HilExtra::realtime(RT_PRIORITY);
            match rig.run(scenario, controller, &extra) {
                Ok((r, _)) => records.push(r),
                Err(e) => {
                    result = Err(e);
                    break 'outer;
                }
            }
            on_run(&format!("{scenario} {}", controller.kind()));
        }
    }
    if let Err(e) = std::fs::remove_dir_all(&work) {
        eprintln!("bench: could not remove {}: {e}", work.display());
    }
    result.map(|()| records)
}
