//! The kernel threads that carry serial bytes between a driver and its reader, raised to
//! SCHED_FIFO for a measurement and put back afterwards.
//!
//! Bytes a tty driver receives (a USB-serial adapter's, or the other side of a pty) reach the
//! reading process only when the kernel's flip-buffer work has run, and that work runs on the
//! workers of the unbound workqueue (`kworker/u*`), which are ordinary time-shared threads. A
//! real-time control loop that waits for a reply therefore waits for one of them too: on a
//! host whose cores are busy with time-shared work, each hand-off can wait milliseconds for
//! a core even though the loop itself is SCHED_FIFO. Raising those workers just below the loop
//! is the host tuning a deployment does (`chrt -f -p 49 <pid>` for each, README, "Real-time
//! scheduling"); this module does the same for the length of one measurement, with `chrt`,
//! so it is the very command an operator runs. The workqueue starts new workers as it needs
//! them, at normal priority, so a background thread looks for new ones every
//! [`RESCAN`]; on drop every worker raised here that still exists gets SCHED_OTHER back.

use std::path::Path;
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use thiserror::Error;

/// How often new workers are looked for.
pub const RESCAN: Duration = Duration::from_millis(100);

/// Name prefix of the unbound workqueue's workers.
const UNBOUND_WORKER: &str = "kworker/u";

/// SCHED_OTHER's number in `/proc/<pid>/stat`.
const SCHED_OTHER: u32 = 0;

/// Why the workers could not be raised.
#[derive(Debug, Error)]
pub enum TtyWorkersError {
    /// `/proc` could not be listed.
    #[error("listing /proc: {0}")]
    Proc(#[source] std::io::Error),
    /// `chrt` could not be started.
    #[error("running chrt (util-linux): {0}")]
    Spawn(#[source] std::io::Error),
    /// `chrt` refused a worker that still exists.
    #[error("chrt {args} failed: {stderr}")]
    Refused {
        /// Its arguments.
        args: String,
        /// What it printed.
        stderr: String,
    },
    /// The priority is outside SCHED_FIFO's 1..=99.
    #[error("kernel worker priority {0} is outside 1..=99")]
    Priority(u8),
}

/// The unbound workqueue's workers held at SCHED_FIFO `priority` until dropped.
pub struct RaisedTtyWorkers {
    priority: u8,
    raised: Arc<Mutex<Vec<u32>>>,
    stop: Arc<AtomicBool>,
    rescan: Option<JoinHandle<Result<(), TtyWorkersError>>>,
}

impl RaisedTtyWorkers {
    /// Raised to `priority` for as long as the value lives, or left time-shared (`None`) for
    /// priority 0, as the bench's `--tty-workers-priority` flags say.
    pub fn raise_unless_zero(priority: u8) -> Result<Option<Self>, TtyWorkersError> {
        match priority {
            0 => Ok(None),
            p => Self::raise(p).map(Some),
        }
    }

    /// Raises every time-shared `kworker/u*` thread to SCHED_FIFO `priority`, now and every
    /// [`RESCAN`] until dropped.
    pub fn raise(priority: u8) -> Result<Self, TtyWorkersError> {
        if !(1..=99).contains(&priority) {
            return Err(TtyWorkersError::Priority(priority));
        }
        let raised = Arc::new(Mutex::new(Vec::new()));
        raise_new(priority, &raised)?;
        let stop = Arc::new(AtomicBool::new(false));
        let rescan = {
            let (stop, raised) = (Arc::clone(&stop), Arc::clone(&raised));
            std::thread::spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    std::thread::sleep(RESCAN);
                    raise_new(priority, &raised)?;
                }
                Ok(())
            })
        };
        Ok(Self {
            priority,
            raised,
            stop,
            rescan: Some(rescan),
        })
    }

    /// The SCHED_FIFO priority the workers run at.
    pub fn priority(&self) -> u8 {
        self.priority
    }

    /// Workers raised so far.
    pub fn count(&self) -> usize {
        self.raised.lock().map_or(0, |r| r.len())
    }

    /// Stops looking for new workers and gives every raised one that still exists
    /// SCHED_OTHER back; the first error of the rescans or of the restore.
    pub fn restore(mut self) -> Result<usize, TtyWorkersError> {
        self.finish()
    }

    fn finish(&mut self) -> Result<usize, TtyWorkersError> {
        self.stop.store(true, Ordering::Relaxed);
        let scanned = match self.rescan.take().map(JoinHandle::join) {
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(TtyWorkersError::Refused {
                args: "(rescan)".to_owned(),
                stderr: "the rescan thread panicked".to_owned(),
            }),
            None => Ok(()),
        };
        let pids = std::mem::take(&mut *self.raised.lock().unwrap_or_else(|p| p.into_inner()));
        let mut restored = 0;
        let mut first_error = scanned.err();
        for pid in pids {
            match chrt(&["-o", "-p", "0", &pid.to_string()], pid) {
                Ok(true) => restored += 1,
                Ok(false) => {}
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        first_error.map_or(Ok(restored), Err)
    }
}

impl Drop for RaisedTtyWorkers {
    fn drop(&mut self) {
        if self.rescan.is_some() {
            if let Err(e) = self.finish() {
                eprintln!("bench: putting kernel workers back to SCHED_OTHER: {e}");
            }
        }
    }
}

/// Raises the time-shared unbound workers not raised yet.
fn raise_new(priority: u8, raised: &Mutex<Vec<u32>>) -> Result<(), TtyWorkersError> {
    let prio = priority.to_string();
    for pid in unbound_workers()? {
        if worker_policy(pid) != Some(SCHED_OTHER) {
            continue;
        }
        if chrt(&["-f", "-p", &prio, &pid.to_string()], pid)? {
            raised.lock().unwrap_or_else(|p| p.into_inner()).push(pid);
        }
    }
    Ok(())
}

/// Pids of the threads named `kworker/u*`.
fn unbound_workers() -> Result<Vec<u32>, TtyWorkersError> {
    let mut pids = Vec::new();
    for entry in std::fs::read_dir("/proc").map_err(TtyWorkersError::Proc)? {
        let entry = entry.map_err(TtyWorkersError::Proc)?;
        let Some(pid) = entry
            .file_name()
            .to_str()
            .and_then(|n| n.parse::<u32>().ok())
        else {
            continue;
        };
        // A thread that exited since the listing has no comm: it is no worker to raise.
        let Ok(comm) = std::fs::read_to_string(entry.path().join("comm")) else {
            continue;
        };
        if comm.starts_with(UNBOUND_WORKER) {
            pids.push(pid);
        }
    }
    Ok(pids)
}

/// The scheduling policy of `pid` (field 41 of `/proc/<pid>/stat`), `None` once it is gone.
fn worker_policy(pid: u32) -> Option<u32> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name, which is in parentheses and may hold spaces.
    let after_comm = stat.rsplit_once(')')?.1;
    // after_comm starts at field 3 (state); policy is field 41.
    after_comm.split_whitespace().nth(41 - 3)?.parse().ok()
}

/// Runs `chrt args` on `pid`: `Ok(true)` done, `Ok(false)` when the worker exited first.
fn chrt(args: &[&str], pid: u32) -> Result<bool, TtyWorkersError> {
    let out = Command::new("chrt")
        .args(args)
        .output()
        .map_err(TtyWorkersError::Spawn)?;
    if out.status.success() {
        return Ok(true);
    }
    if !Path::new(&format!("/proc/{pid}")).exists() {
        return Ok(false);
    }
    Err(TtyWorkersError::Refused {
        args: args.join(" "),
        stderr: String::from_utf8_lossy(&out.stderr).trim().to_owned(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_priority_outside_fifo_range_is_refused_before_anything_changes() {
        assert!(matches!(
            RaisedTtyWorkers::raise(0),
            Err(TtyWorkersError::Priority(0))
        ));
        assert!(matches!(
            RaisedTtyWorkers::raise(100),
            Err(TtyWorkersError::Priority(100))
        ));
    }

    #[test]
    fn the_policy_of_this_process_reads_as_time_shared() {
        // The test harness runs under the normal scheduler.
        assert_eq!(worker_policy(std::process::id()), Some(SCHED_OTHER));
        assert_eq!(worker_policy(u32::MAX), None);
    }
}
