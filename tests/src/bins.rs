//! Where the binaries under test are, building them when they are missing or stale.
//!
//! An integration test of this crate cannot name other packages' binaries through
//! `CARGO_BIN_EXE_*`, so they are looked up in the profile directory next to the test
//! executable (`target/debug/`), where a workspace build or test puts them. They are taken
//! from there only when no source they were built from changed since (cargo's dep-info file
//! beside each says which; see [`plant_emulator::process::newer_source`]): `cargo test -p
//! stewart-hil-tests` alone does not rebuild them, and would otherwise test old code. When one
//! is missing or stale they are built once per test process with `cargo build -p
//! plant-emulator -p platform-ctl -p roboclaw-driver --bins`, into a target directory of their own: the `cargo
//! test` that runs this code holds the lock of its own target directory until the tests end,
//! so a nested build there would wait forever. Cargo's lock on that second directory
//! serialises test processes that build at the same time, and makes the build a no-op once
//! fresh. `cargo test --workspace` (CI) builds the binaries beside the tests, so it never
//! builds them twice. `STEWART_HIL_BIN_DIR` names a directory to take them from instead (a CI
//! job that built them already; no freshness check).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use plant_emulator::process::newer_source;

use crate::error::Error;

/// The emulator binary's name.
pub const EMULATOR: &str = "plant-emulator";
/// The controller binary's name.
pub const PLATFORM_CTL: &str = "platform-ctl";
/// The diagnostic CLI's name (package `roboclaw-driver`).
pub const ROBOCLAW: &str = "roboclaw";
/// The package building [`ROBOCLAW`].
const ROBOCLAW_PACKAGE: &str = "roboclaw-driver";
/// Environment variable naming a directory holding the binaries.
pub const BIN_DIR_VAR: &str = "STEWART_HIL_BIN_DIR";
/// Target directory (under the workspace's) for binaries this code builds itself.
const OWN_TARGET_DIR: &str = "e2e-bins";

/// Path of the binary `name` (one of [`EMULATOR`], [`PLATFORM_CTL`], [`ROBOCLAW`]).
pub fn binary(name: &str) -> Result<PathBuf, Error> {
    if let Some(dir) = std::env::var_os(BIN_DIR_VAR) {
        let path = Path::new(&dir).join(name);
        return if path.is_file() {
            Ok(path)
        } else {
            Err(Error::io(
                format!("{BIN_DIR_VAR} has no {name}"),
                std::io::Error::from(std::io::ErrorKind::NotFound),
            ))
        };
    }
    let profile_dir = profile_dir()?;
    let beside = profile_dir.join(name);
    if beside.is_file() && fresh(&beside)? {
        return Ok(beside);
    }
    let built = built_dir(&profile_dir)?.join(name);
    if !built.is_file() {
        return Err(Error::io(
            format!("cargo built no {}", built.display()),
            std::io::Error::from(std::io::ErrorKind::NotFound),
        ));
    }
    // Cargo just built it; a source still newer was edited during the build.
    if !fresh(&built)? {
        return Err(Error::io(
            format!(
                "{} is older than its sources right after cargo built it",
                built.display()
            ),
            std::io::Error::from(std::io::ErrorKind::InvalidData),
        ));
    }
    Ok(built)
}

/// Whether no source of the cargo-built binary `bin` changed since it was built.
fn fresh(bin: &Path) -> Result<bool, Error> {
    newer_source(bin).map(|newer| newer.is_none()).map_err(|e| {
        Error::io(
            format!("check {} against its sources", bin.display()),
            std::io::Error::other(e),
        )
    })
}

/// `target/<profile>`: the test executable lives in its `deps/`.
fn profile_dir() -> Result<PathBuf, Error> {
    let exe = std::env::current_exe().map_err(|e| Error::io("locate the test executable", e))?;
    exe.parent()
        .and_then(Path::parent)
        .map(Path::to_path_buf)
        .ok_or_else(|| {
            Error::io(
                format!("{} has no target directory", exe.display()),
                std::io::Error::from(std::io::ErrorKind::NotFound),
            )
        })
}

/// Builds the binaries once per process; the directory they are in.
fn built_dir(profile_dir: &Path) -> Result<PathBuf, Error> {
    /// The build's outcome: the directory, or cargo's exit status and error output.
    static BUILT: OnceLock<Result<PathBuf, (String, String)>> = OnceLock::new();
    BUILT
        .get_or_init(|| {
            build(profile_dir).map_err(|e| match e {
                Error::Build { status, stderr } => (status, stderr),
                other => ("not run".to_owned(), other.to_string()),
            })
        })
        .clone()
        .map_err(|(status, stderr)| Error::Build { status, stderr })
}

fn build(profile_dir: &Path) -> Result<PathBuf, Error> {
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let target = profile_dir
        .parent()
        .unwrap_or(profile_dir)
        .join(OWN_TARGET_DIR);
    let release = profile_dir.file_name().is_some_and(|n| n == "release");
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut command = Command::new(cargo);
    command
        .arg("build")
        .arg("--manifest-path")
        .arg(workspace.join("Cargo.toml"))
        .args([
            "-p",
            EMULATOR,
            "-p",
            PLATFORM_CTL,
            "-p",
            ROBOCLAW_PACKAGE,
            "--bins",
        ])
        .arg("--target-dir")
        .arg(&target);
    if release {
        command.arg("--release");
    }
    let out = command
        .output()
        .map_err(|e| Error::io("run cargo build", e))?;
    if !out.status.success() {
        return Err(Error::Build {
            status: out.status.to_string(),
            stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        });
    }
    Ok(target.join(if release { "release" } else { "debug" }))
}
