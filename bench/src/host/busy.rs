//! `bench busy-host`: the designed dz = 50 mm run through the real binaries in real time,
//! first on a calm host and then with CPU hogs competing for the cores, to show whether the
//! loop keeps its deadlines and its settling time when the host is busy.
//!
//! The kernel workers that hand serial bytes to the reader are raised below the loop for both
//! runs ([`crate::host::tty_workers`]) unless `--tty-workers-priority 0`.
//!
//! A hog is a thread of this process that spins at normal priority until the run ends: with
//! as many hogs as cores, every time-shared thread (the build, a browser) competes with them,
//! and only a real-time one is sure to run when it wakes.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

use anyhow::Context as _;
use hil_cli::realtime::DEFAULT_PRIORITY;
use platform_ctl::StepMetrics;

use crate::host::hil::{locate_binaries, scratch_folder, HilError, HilExtra, HilRig};
use crate::host::tty_workers::RaisedTtyWorkers;
use crate::record::DEFAULT_CONFIG;
use crate::stats::middle;
use sim_rig::{Scenario, Setup};

/// Missed deadlines a designed run may have on a busy host.
pub const MAX_MISSED_DEADLINES: u64 = 3;

/// Pose z settling time the designed run must keep on a busy host, s.
pub const MAX_SETTLING_S: f64 = 1.0;

/// Arguments of `bench busy-host`.
#[derive(Debug, Clone, clap::Args)]
pub struct BusyHostArgs {
    /// Platform config.
    #[arg(long, default_value = DEFAULT_CONFIG)]
    pub config: PathBuf,
    /// Folder of the `plant-emulator` and `platform-ctl` binaries (default: beside this one).
    #[arg(long)]
    pub bin_dir: Option<PathBuf>,
    /// CPU hogs in the loaded run.
    #[arg(long, default_value_t = 3)]
    pub hogs: usize,
    /// SCHED_FIFO priority both binaries ask for (0: normal scheduling, to show the
    /// difference).
    #[arg(long, default_value_t = DEFAULT_PRIORITY)]
    pub rt_priority: u8,
    /// SCHED_FIFO priority the kernel's unbound workers (which hand serial bytes to the
    /// reader) run at during the runs, put back afterwards (0: leave them time-shared).
    #[arg(long, default_value_t = DEFAULT_PRIORITY - 1)]
    pub tty_workers_priority: u8,
    /// The emulator busy-waits this long around each byte it sends (`plant-emulator
    /// --spin-us`), µs: the turnaround a UART would give, with a core to spare for it.
    #[arg(long, default_value_t = 0, value_name = "US")]
    pub emulator_spin_us: u64,
    /// One pty per controller, polled concurrently, as three USB RoboClaws are wired
    /// (default: the config's one shared link).
    #[arg(long)]
    pub port_per_controller: bool,
    /// Pairs of calm and loaded runs; the verdict is on the median loaded run.
    #[arg(long, default_value_t = 1)]
    pub rounds: usize,
}

/// Threads spinning until dropped.
struct Hogs {
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<u64>>,
}

impl Hogs {
    fn start(n: usize) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let threads = (0..n)
            .map(|_| {
                let stop = Arc::clone(&stop);
                std::thread::spawn(move || {
                    let mut spins = 0_u64;
                    while !stop.load(Ordering::Relaxed) {
                        spins = std::hint::black_box(spins.wrapping_add(1));
                    }
                    spins
                })
            })
            .collect();
        Self { stop, threads }
    }
}

impl Drop for Hogs {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            // A hog that panicked has stopped spinning all the same.
            let _ = t.join();
        }
    }
}

/// What one run showed: hogs, the scheduling platform-ctl printed, its cycle and
/// missed-deadline counts, and pose z's step figures; or why platform-ctl stopped it.
struct BusyRun {
    hogs: usize,
    outcome: Result<Completed, String>,
}

impl BusyRun {
    /// The run's figures, unless platform-ctl stopped it.
    fn completed(&self) -> Option<&Completed> {
        self.outcome.as_ref().ok()
    }

    /// Pose z's settling time, when the run completed and settled.
    fn settling(&self) -> Option<f64> {
        self.completed()?.pose.as_ref()?.settling_time
    }

    /// Missed deadlines of a completed run.
    fn missed(&self) -> Option<u64> {
        self.completed().map(|c| c.missed_deadlines)
    }
}

/// A run that platform-ctl completed.
struct Completed {
    scheduling: String,
    cycles: u64,
    missed_deadlines: u64,
    pose: Option<StepMetrics>,
}

/// Runs the calm and the loaded run `rounds` times, prints each, and says whether the median
/// loaded run met [`MAX_MISSED_DEADLINES`] and [`MAX_SETTLING_S`] (and every one settled).
pub fn run_busy_host(args: &BusyHostArgs) -> anyhow::Result<bool> {
    let setup = Setup::load(&args.config)?;
    let bins = locate_binaries(args.bin_dir.as_deref())?;
    let designed = setup.designed()?;
    let mut extra = HilExtra::realtime(args.rt_priority);
    extra.port_per_controller = args.port_per_controller;
    if args.emulator_spin_us > 0 {
        extra
            .emulator
            .extend(["--spin-us".to_owned(), args.emulator_spin_us.to_string()]);
    }
    let work = scratch_folder("busy")?;
    let rig = HilRig::new(&setup, &args.config, &bins, &work);
    let workers = RaisedTtyWorkers::raise_unless_zero(args.tty_workers_priority)
        .context("raising the kernel's tty workers")?;
    let mut runs = Vec::new();
    let rounds = args.rounds.max(1);
    for hogs in std::iter::repeat_n([0, args.hogs], rounds).flatten() {
        let load = Hogs::start(hogs);
        let result = rig.run(Scenario::Dz, &designed, &extra);
        drop(load);
        let outcome = match result {
            Ok((record, summary)) => Ok(Completed {
                scheduling: summary.scheduling.unwrap_or_else(|| "not given".to_owned()),
                missed_deadlines: summary.missed_deadlines,
                cycles: summary.cycles,
                pose: record.summary.pose.and_then(|p| p.metrics.ok()),
            }),
            // A run the loop's guards stopped is a result of the measurement, not a failure
            // of the bench: it is shown and fails the verdict, and the rounds go on.
            Err(HilError::RunFailed { stderr, .. }) => Err(stderr.trim().to_owned()),
            Err(e) => return Err(e.into()),
        };
        runs.push(BusyRun { hogs, outcome });
    }
    let workers_line = match workers {
        None => "kernel tty workers (kworker/u*) left time-shared".to_owned(),
        Some(w) => {
            let (priority, count) = (w.priority(), w.count());
            w.restore()
                .context("putting the kernel's tty workers back")?;
            format!(
                "kernel tty workers (kworker/u*): {count} held at SCHED_FIFO {priority} during \
                 the runs, time-shared again now"
            )
        }
    };
    std::fs::remove_dir_all(&work).with_context(|| format!("removing {}", work.display()))?;
    println!("designed dz=50 through the binaries at 115200 baud, 10 s each; {workers_line}:");
    for r in &runs {
        match &r.outcome {
            Ok(c) => println!(
                "  {} hogs: {} cycles, {} missed deadlines, pose z settling {}, overshoot {}; {}",
                r.hogs,
                c.cycles,
                c.missed_deadlines,
                r.settling()
                    .map_or("never".to_owned(), |s| format!("{s:.3} s")),
                c.pose
                    .as_ref()
                    .map_or("-".to_owned(), |m| format!("{:.3} mm", m.overshoot)),
                c.scheduling
            ),
            Err(reason) => println!("  {} hogs: stopped by platform-ctl: {reason}", r.hogs),
        }
    }
    let v = Verdict::of(&runs)?;
    println!(
        "with {} hogs: {} of {} runs with at most {MAX_MISSED_DEADLINES} missed deadlines and \
         settling within {MAX_SETTLING_S} s{}; the median run ({}): {}",
        args.hogs,
        v.meeting,
        v.loaded,
        match v.stopped {
            0 => String::new(),
            n => format!(", {n} stopped"),
        },
        v.median_missed
            .map_or("stopped".to_owned(), |m| format!("{m} missed")),
        if v.met { "met" } else { "NOT met" }
    );
    Ok(v.met)
}

/// The loaded runs' verdict: the median run (a stopped run ranking after every completed one)
/// within [`MAX_MISSED_DEADLINES`] and [`MAX_SETTLING_S`], and every loaded run settled.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Verdict {
    met: bool,
    /// Loaded runs within both limits.
    meeting: usize,
    /// Loaded runs.
    loaded: usize,
    /// Loaded runs platform-ctl stopped.
    stopped: usize,
    /// The median loaded run's missed deadlines, `None` when it was stopped.
    median_missed: Option<u64>,
}

impl Verdict {
    /// The verdict on the loaded runs of `runs` (calm and loaded alternate, calm first).
    fn of(runs: &[BusyRun]) -> anyhow::Result<Self> {
        let meets = |r: &BusyRun| {
            r.missed().is_some_and(|m| m <= MAX_MISSED_DEADLINES)
                && r.settling().is_some_and(|s| s <= MAX_SETTLING_S)
        };
        let mut loaded: Vec<&BusyRun> = runs.iter().skip(1).step_by(2).collect();
        loaded.sort_by_key(|r| r.missed().unwrap_or(u64::MAX));
        let median = middle(&loaded).context("no loaded run")?;
        Ok(Self {
            met: meets(median) && loaded.iter().all(|r| r.settling().is_some()),
            meeting: loaded.iter().filter(|r| meets(r)).count(),
            loaded: loaded.len(),
            stopped: loaded.iter().filter(|r| r.outcome.is_err()).count(),
            median_missed: median.missed(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(hogs: usize, missed: Option<u64>) -> BusyRun {
        let outcome = match missed {
            None => Err("stopped: 171.9 ms without a duty command".to_owned()),
            Some(m) => Ok(Completed {
                scheduling: "SCHED_FIFO priority 50".to_owned(),
                cycles: 1000,
                missed_deadlines: m,
                pose: Some(StepMetrics {
                    settling_time: Some(0.947),
                    overshoot: 0.3,
                    steady_state_error: 0.0,
                    peak_abs: 370.0,
                    rise_time: Some(0.5),
                }),
            }),
        };
        BusyRun { hogs, outcome }
    }

    #[test]
    fn the_median_loaded_run_decides_and_a_stopped_run_fails_the_verdict_and_ranks_last() {
        let calm = || run(0, Some(0));
        let runs = [
            calm(),
            run(3, Some(0)),
            calm(),
            run(3, Some(2)),
            calm(),
            run(3, Some(9)),
        ];
        let v = Verdict::of(&runs).unwrap();
        assert_eq!((v.met, v.meeting, v.loaded, v.stopped), (true, 2, 3, 0));
        assert_eq!(v.median_missed, Some(2));
        let runs = [
            calm(),
            run(3, Some(0)),
            calm(),
            run(3, None),
            calm(),
            run(3, Some(1)),
        ];
        let v = Verdict::of(&runs).unwrap();
        // The median (1 missed) is within the limits, but not every run completed.
        assert_eq!((v.met, v.meeting, v.stopped), (false, 2, 1));
        assert_eq!(v.median_missed, Some(1));
        let runs = [calm(), run(3, None)];
        assert_eq!(Verdict::of(&runs).unwrap().median_missed, None);
    }
}
