//! The emulator binary as a child process (feature `process`): spawned with its arguments,
//! returned once it printed its `ready` line, killed when dropped so none outlives its user.
//!
//! The tests of every crate that talk to the binary over a pty, and `bench paper --hil`, start
//! it through here; where the binary lives is the caller's business.

use std::ffi::OsStr;
use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;

/// The binary's file name in cargo's target directory.
pub const BINARY_NAME: &str = "plant-emulator";
/// The start of the line the binary prints on stdout once it answers (`ready <PATH>`).
pub const READY_PREFIX: &str = "ready ";
/// How long a caller usually lets the binary take to print `ready`.
pub const READY_LIMIT: Duration = Duration::from_secs(20);
/// How often a wait for the exit looks at the child.
const POLL: Duration = Duration::from_millis(5);

/// Where the child's standard error goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum StderrTo {
    /// Discarded.
    Null,
    /// The caller's own standard error.
    Inherit,
    /// A file (created afresh); its text is part of a [`ProcessError::NotReady`].
    File(PathBuf),
}

/// What kind of process failure happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ProcessErrorKind {
    /// Spawning, signalling or waiting failed.
    Io,
    /// The binary did not get where it should in time (or exited first).
    Timeout,
    /// The binary is older than a source it was built from: it would test old code.
    Stale,
}

/// Why the emulator process could not be started or stopped.
#[derive(Debug, thiserror::Error)]
pub enum ProcessError {
    /// A process or file operation failed.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The binary did not print its `ready` line within the limit (it was killed).
    #[error("plant-emulator did not print `ready` within {limit:?} (said {said:?})")]
    NotReady {
        /// What it printed instead on stdout, then its stderr file, if any.
        said: String,
        /// How long was waited.
        limit: Duration,
    },
    /// The binary did not exit within the limit after SIGTERM (it was killed).
    #[error("plant-emulator still running {limit:?} after SIGTERM; killed")]
    Hung {
        /// How long was waited.
        limit: Duration,
    },
    /// The binary is older than a source cargo built it from (or cargo's record of them is
    /// missing), so it runs code other than the tree's.
    #[error("{} is older than {}: build it again with `cargo build -p {package}`", bin.display(), newer.display())]
    Stale {
        /// The binary.
        bin: PathBuf,
        /// A source changed since (or the dep-info file that should list them).
        newer: PathBuf,
        /// The package to build.
        package: String,
    },
}

impl ProcessError {
    /// The kind of failure.
    pub fn kind(&self) -> ProcessErrorKind {
        match self {
            Self::Io { .. } => ProcessErrorKind::Io,
            Self::NotReady { .. } | Self::Hung { .. } => ProcessErrorKind::Timeout,
            Self::Stale { .. } => ProcessErrorKind::Stale,
        }
    }

    fn io(what: impl Into<String>, source: std::io::Error) -> Self {
        Self::Io {
            what: what.into(),
            source,
        }
    }
}

/// A running emulator binary that has printed its `ready` line; killed on drop.
#[derive(Debug)]
pub struct EmulatorProcess {
    child: Option<Child>,
    ready_line: String,
}

impl EmulatorProcess {
    /// Starts `bin` with `args`, its stderr going to `stderr`, and waits up to `ready_limit`
    /// for a first stdout line starting with [`READY_PREFIX`]; kills it when none comes.
    pub fn spawn<I, S>(
        bin: &Path,
        args: I,
        stderr: StderrTo,
        ready_limit: Duration,
    ) -> Result<Self, ProcessError>
    where
        I: IntoIterator<Item = S>,
        S: AsRef<OsStr>,
    {
        let mut command = Command::new(bin);
        command.args(args);
        Self::spawn_command(command, stderr, ready_limit)
    }

    /// [`spawn`](Self::spawn) for a command the caller prepared further (its environment);
    /// its stdin, stdout and stderr are set here.
    pub fn spawn_command(
        mut command: Command,
        stderr: StderrTo,
        ready_limit: Duration,
    ) -> Result<Self, ProcessError> {
        let (stderr_stdio, stderr_file) = match stderr {
            StderrTo::Null => (Stdio::null(), None),
            StderrTo::Inherit => (Stdio::inherit(), None),
            StderrTo::File(path) => {
                let file = File::create(&path)
                    .map_err(|e| ProcessError::io(format!("create {}", path.display()), e))?;
                (Stdio::from(file), Some(path))
            }
        };
        let mut child = command
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(stderr_stdio)
            .spawn()
            .map_err(|e| {
                let bin = command.get_program().to_string_lossy().into_owned();
                ProcessError::io(format!("spawn {bin}"), e)
            })?;
        let Some(stdout) = child.stdout.take() else {
            let _ = child.kill();
            let _ = child.wait();
            return Err(ProcessError::io(
                "plant-emulator stdout",
                std::io::Error::from(std::io::ErrorKind::BrokenPipe),
            ));
        };
        let mut emulator = Self {
            child: Some(child),
            ready_line: String::new(),
        };
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            let mut reader = BufReader::new(stdout);
            let mut line = String::new();
            let read = reader.read_line(&mut line).map(|_| line);
            // The receiver is gone only when the wait below gave up already.
            let _ = tx.send(read);
            // Drained to its end, so a later line never meets a closed pipe.
            let mut rest = String::new();
            while matches!(reader.read_line(&mut rest), Ok(n) if n > 0) {
                rest.clear();
            }
        });
        let stderr_text = |file: &Option<PathBuf>| match file {
            Some(path) => std::fs::read_to_string(path)
                .unwrap_or_else(|e| format!("(its stderr is unreadable: {e})")),
            None => String::new(),
        };
        match rx.recv_timeout(ready_limit) {
            Ok(Ok(line)) if line.starts_with(READY_PREFIX) => {
                emulator.ready_line = line;
                Ok(emulator)
            }
            Ok(Ok(line)) => {
                emulator.kill_now();
                Err(ProcessError::NotReady {
                    said: format!("{line}{}", stderr_text(&stderr_file)),
                    limit: ready_limit,
                })
            }
            Ok(Err(e)) => {
                emulator.kill_now();
                Err(ProcessError::io("read the ready line", e))
            }
            Err(_) => {
                emulator.kill_now();
                Err(ProcessError::NotReady {
                    said: stderr_text(&stderr_file),
                    limit: ready_limit,
                })
            }
        }
    }

    /// The process id, for a caller that signals it (SIGSTOP, as a board that hangs).
    pub fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }

    /// The `ready` line as printed, newline included.
    pub fn ready_line(&self) -> &str {
        &self.ready_line
    }

    /// Kills the emulator with SIGKILL and reaps it (no clean-up: the pty goes away under
    /// its clients and the link stays behind).
    pub fn kill(mut self) -> Result<(), ProcessError> {
        if let Some(mut child) = self.child.take() {
            child
                .kill()
                .map_err(|e| ProcessError::io("kill plant-emulator", e))?;
            child
                .wait()
                .map_err(|e| ProcessError::io("wait for plant-emulator", e))?;
        }
        Ok(())
    }

    /// Stops the emulator with SIGTERM (it flushes its trace and removes its links) and waits
    /// up to `limit` for its exit; kills it when it does not exit.
    pub fn terminate(mut self, limit: Duration) -> Result<ExitStatus, ProcessError> {
        let Some(mut child) = self.child.take() else {
            return Err(ProcessError::io(
                "plant-emulator already stopped",
                std::io::Error::from(std::io::ErrorKind::NotFound),
            ));
        };
        // Linux pids fit an i32 (pid_max is at most 2^22).
        let pid = Pid::from_raw(child.id() as i32);
        if let Err(e) = kill(pid, Signal::SIGTERM) {
            let _ = child.kill();
            let _ = child.wait();
            return Err(ProcessError::io("send SIGTERM", e.into()));
        }
        match wait_or_kill(&mut child, limit) {
            Ok(Some(status)) => Ok(status),
            Ok(None) => Err(ProcessError::Hung { limit }),
            Err(e) => Err(ProcessError::io("wait for plant-emulator", e)),
        }
    }

    fn kill_now(&mut self) {
        if let Some(mut child) = self.child.take() {
            // Best effort on a failure path or in drop: the error that got us here matters.
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

impl Drop for EmulatorProcess {
    fn drop(&mut self) {
        self.kill_now();
    }
}

/// Waits up to `limit` for `child` to exit; `Ok(None)` when it did not and was killed and
/// reaped, so a caller never hangs on it.
pub fn wait_or_kill(child: &mut Child, limit: Duration) -> std::io::Result<Option<ExitStatus>> {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait()? {
            return Ok(Some(status));
        }
        if start.elapsed() >= limit {
            child.kill()?;
            child.wait()?;
            return Ok(None);
        }
        std::thread::sleep(POLL);
    }
}

/// The binary cargo built beside the running test executable: a test in
/// `target/<profile>/deps/` finds it in `target/<profile>/` after `cargo build -p
/// plant-emulator` (or a workspace build or test). Refused when any source it was built from
/// changed since, so a test never runs old code without saying so.
pub fn beside_test_executable() -> Result<PathBuf, ProcessError> {
    let exe = std::env::current_exe()
        .map_err(|e| ProcessError::io("locate the running test executable", e))?;
    let Some(dir) = exe.parent().and_then(Path::parent) else {
        return Err(ProcessError::io(
            format!("{} has no target directory", exe.display()),
            std::io::Error::from(std::io::ErrorKind::NotFound),
        ));
    };
    let bin = dir.join(BINARY_NAME);
    if !bin.exists() {
        return Err(ProcessError::io(
            format!(
                "{} is missing: build it with `cargo build -p plant-emulator`",
                bin.display()
            ),
            std::io::Error::from(std::io::ErrorKind::NotFound),
        ));
    }
    if let Some(newer) = newer_source(&bin)? {
        return Err(ProcessError::Stale {
            bin,
            newer,
            package: BINARY_NAME.to_owned(),
        });
    }
    Ok(bin)
}

/// A source file of the cargo-built binary `bin` modified after it (or gone), from the
/// dep-info file cargo writes beside it (`<bin>.d`); `None` when the binary is fresh. A
/// missing dep-info file is itself returned: freshness cannot be known without it.
///
/// Cargo decides what to rebuild from the same file and the same modification times, so this
/// agrees with it, and costs a `stat` per source instead of a nested `cargo build`.
pub fn newer_source(bin: &Path) -> Result<Option<PathBuf>, ProcessError> {
    let dep_info = dep_info_of(bin);
    let text = match std::fs::read_to_string(&dep_info) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Some(dep_info)),
        Err(e) => return Err(ProcessError::io(format!("read {}", dep_info.display()), e)),
    };
    let built = std::fs::metadata(bin)
        .and_then(|m| m.modified())
        .map_err(|e| ProcessError::io(format!("stat {}", bin.display()), e))?;
    // rustc's dep-info under deps/ names sources relative to the workspace root, where cargo
    // ran it; this crate sits one folder below that root.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap_or_else(|| Path::new("/"));
    for source in dep_info_sources(&text) {
        let source = if source.is_relative() {
            root.join(source)
        } else {
            source
        };
        match std::fs::metadata(&source).and_then(|m| m.modified()) {
            Ok(modified) if modified <= built => {}
            // Changed since, or removed: either way the binary is not the tree's.
            _ => return Ok(Some(source)),
        }
    }
    Ok(None)
}

/// The dep-info file of `bin`: `<bin>.d` where `cargo build` wrote one; otherwise the one of
/// the `deps/` file the binary is a hard link of, which is all a `cargo test` run leaves for
/// the binaries it builds for integration tests.
fn dep_info_of(bin: &Path) -> PathBuf {
    use std::os::unix::fs::MetadataExt as _;
    let mut beside = bin.as_os_str().to_owned();
    beside.push(".d");
    let beside = PathBuf::from(beside);
    if beside.exists() {
        return beside;
    }
    let (Ok(meta), Some(dir)) = (std::fs::metadata(bin), bin.parent()) else {
        return beside;
    };
    let linked = std::fs::read_dir(dir.join("deps"))
        .ok()
        .and_then(|entries| {
            entries.flatten().map(|e| e.path()).find(|p| {
                p.extension().is_none()
                    && std::fs::metadata(p)
                        .is_ok_and(|m| m.ino() == meta.ino() && m.dev() == meta.dev())
            })
        });
    match linked {
        Some(original) => {
            let mut d = original.into_os_string();
            d.push(".d");
            PathBuf::from(d)
        }
        None => beside,
    }
}

/// The prerequisites of the first rule of a make-style dep-info file (`target: a b c`), with
/// cargo's escapes (`\ ` for a space, `\\` for a backslash) undone.
fn dep_info_sources(text: &str) -> Vec<PathBuf> {
    let Some(line) = text.lines().next() else {
        return Vec::new();
    };
    // The target is a path too: split after it at the first unescaped ": ".
    let Some(at) = line.find(": ") else {
        return Vec::new();
    };
    let mut sources = Vec::new();
    let mut current = String::new();
    let mut chars = line[at + 2..].chars();
    while let Some(c) = chars.next() {
        match c {
            '\\' => {
                if let Some(next) = chars.next() {
                    current.push(next);
                }
            }
            ' ' => {
                if !current.is_empty() {
                    sources.push(PathBuf::from(std::mem::take(&mut current)));
                }
            }
            _ => current.push(c),
        }
    }
    if !current.is_empty() {
        sources.push(PathBuf::from(current));
    }
    sources
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sh(script: &str, stderr: StderrTo) -> Result<EmulatorProcess, ProcessError> {
        EmulatorProcess::spawn(Path::new("/bin/sh"), ["-c", script], stderr, READY_LIMIT)
    }

    #[test]
    fn a_child_that_prints_ready_is_returned_with_its_line_and_killed_on_request() {
        let process = sh("echo ready /tmp/link; exec sleep 30", StderrTo::Null).unwrap();
        assert_eq!(process.ready_line(), "ready /tmp/link\n");
        process.kill().unwrap();
    }

    #[test]
    fn a_first_line_other_than_ready_is_not_ready_and_carries_the_stderr_file() {
        let stderr =
            std::env::temp_dir().join(format!("process-test-{}.stderr", std::process::id()));
        let err = sh(
            "echo oops; echo 'bad config' >&2; exec sleep 30",
            StderrTo::File(stderr.clone()),
        )
        .unwrap_err();
        // The stderr line may land after the stdout one is read; the stdout line is certain.
        match &err {
            ProcessError::NotReady { said, limit } => {
                assert!(said.starts_with("oops\n"), "{said:?}");
                assert_eq!(*limit, READY_LIMIT);
            }
            other => panic!("{other}"),
        }
        assert_eq!(err.kind(), ProcessErrorKind::Timeout);
        let _ = std::fs::remove_file(stderr);
    }

    #[test]
    fn a_child_that_exits_silently_is_not_ready() {
        let err = sh("exit 3", StderrTo::Null).unwrap_err();
        assert!(
            matches!(&err, ProcessError::NotReady { said, .. } if said.is_empty()),
            "{err}"
        );
    }

    #[test]
    fn a_silent_child_is_not_ready_after_the_limit() {
        let err = EmulatorProcess::spawn(
            Path::new("/bin/sh"),
            ["-c", "exec sleep 30"],
            StderrTo::Null,
            Duration::from_millis(50),
        )
        .unwrap_err();
        assert!(matches!(err, ProcessError::NotReady { .. }), "{err}");
    }

    #[test]
    fn terminate_gives_the_exit_status_after_sigterm() {
        let process = sh(
            "trap 'exit 7' TERM; echo ready x; while :; do sleep 0.01; done",
            StderrTo::Null,
        )
        .unwrap();
        let status = process.terminate(Duration::from_secs(10)).unwrap();
        assert_eq!(status.code(), Some(7));
    }

    #[test]
    fn wait_or_kill_gives_the_status_of_a_child_that_exits_and_kills_one_that_does_not() {
        let mut quick = Command::new("/bin/sh")
            .args(["-c", "exit 0"])
            .spawn()
            .unwrap();
        let status = wait_or_kill(&mut quick, Duration::from_secs(10)).unwrap();
        assert!(status.is_some_and(|s| s.success()));
        let mut slow = Command::new("/bin/sh")
            .args(["-c", "exec sleep 30"])
            .spawn()
            .unwrap();
        assert_eq!(
            wait_or_kill(&mut slow, Duration::from_millis(20)).unwrap(),
            None
        );
        // Killed and reaped: nothing is left to wait for.
        assert!(slow.try_wait().unwrap().is_some());
    }

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("process-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn set_mtime(path: &Path, secs: u64) {
        let file = File::options().write(true).open(path).unwrap();
        file.set_modified(std::time::UNIX_EPOCH + Duration::from_secs(secs))
            .unwrap();
    }

    #[test]
    fn dep_info_sources_undo_the_escapes_and_stop_at_the_first_rule() {
        let text =
            "/t/debug/bin: /src/a.rs /src/with\\ space.rs /src/back\\\\slash.rs\n\n/src/a.rs:\n";
        assert_eq!(
            dep_info_sources(text),
            [
                PathBuf::from("/src/a.rs"),
                PathBuf::from("/src/with space.rs"),
                PathBuf::from("/src/back\\slash.rs")
            ]
        );
    }

    #[test]
    fn a_binary_older_than_a_source_or_without_dep_info_is_stale_and_refused() {
        let dir = scratch("stale");
        let (bin, a, b) = (dir.join("bin"), dir.join("a.rs"), dir.join("b.rs"));
        for path in [&bin, &a, &b] {
            std::fs::write(path, "x").unwrap();
        }
        let dep_info = dir.join("bin.d");
        assert_eq!(newer_source(&bin).unwrap(), Some(dep_info.clone()));
        std::fs::write(
            &dep_info,
            format!("{}: {} {}\n", bin.display(), a.display(), b.display()),
        )
        .unwrap();
        set_mtime(&a, 1_000);
        set_mtime(&b, 1_000);
        set_mtime(&bin, 2_000);
        assert_eq!(newer_source(&bin).unwrap(), None, "fresh");
        set_mtime(&b, 3_000);
        assert_eq!(newer_source(&bin).unwrap(), Some(b.clone()), "b changed");
        set_mtime(&b, 1_000);
        std::fs::remove_file(&a).unwrap();
        assert_eq!(newer_source(&bin).unwrap(), Some(a), "a removed");
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn a_binary_uplifted_by_cargo_test_is_judged_by_its_deps_dep_info() {
        // `cargo test` hard-links `deps/<name>-<hash>` to `<name>` and writes only
        // `deps/<name>-<hash>.d`.
        let dir = scratch("uplifted");
        std::fs::create_dir_all(dir.join("deps")).unwrap();
        let (original, bin, src) = (dir.join("deps/emu-1234"), dir.join("emu"), dir.join("m.rs"));
        std::fs::write(&original, "x").unwrap();
        std::fs::write(&src, "x").unwrap();
        let _ = std::fs::remove_file(&bin);
        std::fs::hard_link(&original, &bin).unwrap();
        std::fs::write(
            dir.join("deps/emu-1234.d"),
            format!("{}: {}\n", original.display(), src.display()),
        )
        .unwrap();
        set_mtime(&src, 1_000);
        set_mtime(&original, 2_000);
        assert_eq!(
            newer_source(&bin).unwrap(),
            None,
            "fresh through the deps file"
        );
        set_mtime(&src, 3_000);
        assert_eq!(
            newer_source(&bin).unwrap(),
            Some(src),
            "stale through the deps file"
        );
        let _ = std::fs::remove_dir_all(dir);
    }
}
