//! The two processes of an end-to-end run: the emulator on its pty and `platform-ctl`.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use plant_emulator::process::{self as emulator, ProcessError, StderrTo};

use crate::bins::{binary, EMULATOR, PLATFORM_CTL};
use crate::error::Error;

pub use plant_emulator::process::READY_LIMIT;

fn pid_of(child: &Child) -> Pid {
    // Linux pids fit an i32 (pid_max is at most 2^22).
    Pid::from_raw(child.id() as i32)
}

fn signal(child: &Child, sig: Signal) -> Result<(), Error> {
    kill(pid_of(child), sig).map_err(|e| Error::io(format!("send {sig}"), e.into()))
}

/// Waits up to `limit` for `child` to exit; kills it when it does not.
fn wait_limited(child: &mut Child, what: &str, limit: Duration) -> Result<ExitStatus, Error> {
    match emulator::wait_or_kill(child, limit) {
        Ok(Some(status)) => Ok(status),
        Ok(None) => Err(Error::Hung {
            what: what.to_owned(),
            limit,
        }),
        Err(e) => Err(Error::io(format!("wait for {what}"), e)),
    }
}

/// A running `plant-emulator` serving every controller on one pty.
#[derive(Debug)]
pub struct EmulatorProcess {
    process: emulator::EmulatorProcess,
    link: PathBuf,
    trace: Option<PathBuf>,
}

impl EmulatorProcess {
    /// Starts the emulator on `config` with its pty linked at `link` and `extra` arguments
    /// (faults, `--baud`, ...), writing its trace to `trace` when given; returns once it has
    /// printed `ready`. Its standard error goes to `<link>.stderr`.
    pub fn spawn(
        config: &Path,
        link: &Path,
        trace: Option<&Path>,
        extra: &[&str],
    ) -> Result<Self, Error> {
        let mut command = Command::new(binary(EMULATOR)?);
        command
            .arg("--config")
            .arg(config)
            .arg("--link")
            .arg(link)
            .args(extra)
            .env_remove("RUST_LOG");
        if let Some(trace) = trace {
            command.arg("--trace").arg(trace);
        }
        let stderr = StderrTo::File(link.with_extension("stderr"));
        let process = emulator::EmulatorProcess::spawn_command(command, stderr, READY_LIMIT)
            .map_err(from_process)?;
        Ok(Self {
            process,
            link: link.to_path_buf(),
            trace: trace.map(Path::to_path_buf),
        })
    }

    /// The pty path clients open.
    pub fn link(&self) -> &Path {
        &self.link
    }

    /// The link as a string argument.
    pub fn port(&self) -> String {
        self.link.display().to_string()
    }

    /// The trace file, when one was asked for.
    pub fn trace_path(&self) -> Option<&Path> {
        self.trace.as_deref()
    }

    /// Sends `sig` to the emulator (SIGSTOP and SIGCONT: a board that stops answering).
    pub fn signal(&self, sig: Signal) -> Result<(), Error> {
        let pid = self.process.pid().ok_or_else(|| {
            Error::io(
                "the emulator was already reaped",
                std::io::Error::from(std::io::ErrorKind::NotFound),
            )
        })?;
        kill(Pid::from_raw(pid as i32), sig)
            .map_err(|e| Error::io(format!("{sig} to the emulator"), e.into()))
    }

    /// Kills the emulator with SIGKILL (no clean-up: the pty goes away under its clients).
    pub fn kill(self) -> Result<(), Error> {
        self.process.kill().map_err(from_process)
    }

    /// Stops the emulator with SIGTERM (it flushes its trace and removes its link) and waits.
    pub fn terminate(self) -> Result<ExitStatus, Error> {
        self.process
            .terminate(Duration::from_secs(10))
            .map_err(from_process)
    }
}

/// The support error for a failure of the shared emulator process code.
fn from_process(e: ProcessError) -> Error {
    match e {
        ProcessError::Io { what, source } => Error::Io { what, source },
        ProcessError::NotReady { said, limit } => Error::NotReady { said, limit },
        ProcessError::Hung { limit } => Error::Hung {
            what: EMULATOR.to_owned(),
            limit,
        },
        // Only `beside_test_executable` refuses a stale binary; this crate builds its own.
        stale @ ProcessError::Stale { .. } => Error::Io {
            what: stale.to_string(),
            source: std::io::Error::from(std::io::ErrorKind::InvalidData),
        },
    }
}

/// How a `platform-ctl` run ended.
#[derive(Debug, Clone)]
pub struct Finished {
    /// Its exit status.
    pub status: ExitStatus,
    /// Everything it printed on standard output.
    pub stdout: String,
    /// Everything it printed on standard error.
    pub stderr: String,
    /// Wall time from start to exit.
    pub elapsed: Duration,
}

impl Finished {
    /// Exit code (None when a signal ended it).
    pub fn code(&self) -> Option<i32> {
        self.status.code()
    }

    /// Both outputs, for assertion messages.
    pub fn output(&self) -> String {
        format!("stdout:\n{}\nstderr:\n{}", self.stdout, self.stderr)
    }

    /// Panics unless this is the refusal every bad input must give: exit 1, one
    /// `platform-ctl: error:` line naming each of `what`, no panic and no completed run.
    pub fn assert_refused(&self, what: &[&str]) {
        let out = self.output();
        assert_eq!(self.code(), Some(1), "{out}");
        assert_eq!(self.stderr.lines().count(), 1, "{out}");
        assert!(self.stderr.starts_with("platform-ctl: error: "), "{out}");
        for w in what {
            assert!(self.stderr.contains(w), "message names `{w}`: {out}");
        }
        assert!(!self.stderr.contains("panicked"), "{out}");
        assert!(!self.stdout.contains("run completed"), "{out}");
    }
}

/// A running `platform-ctl`, its outputs going to files in a scratch directory.
#[derive(Debug)]
pub struct PlatformCtl {
    child: Option<Child>,
    stdout: PathBuf,
    stderr: PathBuf,
    started: Instant,
}

impl PlatformCtl {
    /// Starts `platform-ctl` with `args`; its outputs go to `<dir>/ctl.stdout` and `.stderr`.
    pub fn spawn(dir: &Path, args: &[&str]) -> Result<Self, Error> {
        let stdout = dir.join("ctl.stdout");
        let stderr = dir.join("ctl.stderr");
        let out = File::create(&stdout)
            .map_err(|e| Error::io(format!("create {}", stdout.display()), e))?;
        let err = File::create(&stderr)
            .map_err(|e| Error::io(format!("create {}", stderr.display()), e))?;
        let started = Instant::now();
        let child = Command::new(binary(PLATFORM_CTL)?)
            .args(args)
            .env_remove("RUST_LOG")
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .spawn()
            .map_err(|e| Error::io("spawn platform-ctl", e))?;
        Ok(Self {
            child: Some(child),
            stdout,
            stderr,
            started,
        })
    }

    /// Runs `platform-ctl` with `args` to its end (at most `limit`).
    pub fn run(dir: &Path, args: &[&str], limit: Duration) -> Result<Finished, Error> {
        Self::spawn(dir, args)?.wait(limit)
    }

    /// Its process id, until it is waited for.
    pub fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }

    /// Time since it was started.
    pub fn elapsed(&self) -> Duration {
        self.started.elapsed()
    }

    /// Sends `sig` (SIGINT for Ctrl-C, SIGKILL for a host that dies).
    pub fn signal(&self, sig: Signal) -> Result<(), Error> {
        match &self.child {
            Some(child) => signal(child, sig),
            None => Err(Error::io(
                "platform-ctl already waited for",
                std::io::Error::from(std::io::ErrorKind::NotFound),
            )),
        }
    }

    /// Waits up to `limit` for the exit and collects its outputs.
    pub fn wait(mut self, limit: Duration) -> Result<Finished, Error> {
        let Some(mut child) = self.child.take() else {
            return Err(Error::io(
                "platform-ctl already waited for",
                std::io::Error::from(std::io::ErrorKind::NotFound),
            ));
        };
        let status = wait_limited(&mut child, PLATFORM_CTL, limit)?;
        let elapsed = self.started.elapsed();
        let read = |path: &Path| {
            std::fs::read_to_string(path)
                .map_err(|e| Error::io(format!("read {}", path.display()), e))
        };
        Ok(Finished {
            status,
            stdout: read(&self.stdout)?,
            stderr: read(&self.stderr)?,
            elapsed,
        })
    }
}

impl Drop for PlatformCtl {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            // Only reached when a test failed before waiting: do not leave the process behind.
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}
