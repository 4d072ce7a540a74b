//! Command-line arguments of `platform-ctl` and their parsing at the edge (degrees to radians,
//! `axis=value` steps, port lists).

use std::path::PathBuf;

use anyhow::{anyhow, bail, Context as _, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use platform_ctl::follow::FollowLimitError;
use platform_ctl::pose::{Short, MAX_ANGLE_RAD};
use platform_ctl::{Config, Pose, LEGS};

/// Port used when neither the command line nor the config names one.
pub const DEFAULT_PORT: &str = "/dev/ttyACM0";

/// What each exit status means, printed by `--help`.
pub const EXIT_CODES: &str = "Exit status:
  0  done (also an endless follow ended by a stop signal)
  1  refused before any motion (config, pose, plan, port, start-up)
  2  usage error (the arguments themselves)
  3  a safety rule or a stop signal (INT, TERM, HUP, QUIT) stopped it after motion began; every controller acknowledged duty 0
  4  the final duty 0 was not acknowledged: a motor may still be driving until the armed serial timeout stops it

Errors print one line on stderr; log lines only when RUST_LOG asks for them.";

/// Kinematics, control loop and homing for the six-leg Stewart platform.
#[derive(Debug, Parser)]
#[command(name = "platform-ctl", version, about, after_help = EXIT_CODES)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Leg lengths and strokes of a pose.
    Ik(IkArgs),
    /// The pose of six leg lengths.
    Fk(FkArgs),
    /// Run the control loop on a trajectory.
    ///
    /// With the default `--gains config`, plain eq. 17 with [control]'s kp, ki, kd follows the
    /// trajectory as given (a --step is a raw step). With `--gains designed`, the gains are
    /// placed on the identified model of [plant] (eq. 16's constants if the config has no
    /// [plant]), and a --step or --move becomes a planned move from home to its target with
    /// velocity and acceleration feed-forward: the same designed controller as `bench paper`.
    /// --max-speed and --max-accel override the planned move's leg limits.
    Run(RunArgs),
    /// Follow a live pose stream (UDP datagrams or lines on standard input).
    ///
    /// One pose per datagram or line: six comma-separated numbers `x,y,z,roll,pitch,yaw` or a
    /// JSON object with those keys (a missing key is 0), in mm and degrees, offsets from the
    /// home pose unless --absolute. Malformed datagrams are dropped and counted; a pose outside
    /// the workspace (a leg within 1 mm of a stroke end, a joint past --max-joint-angle) is
    /// clamped to its boundary on the line from home, or dropped with --out-of-workspace drop.
    /// Each cycle a jerk-limited time-optimal motion in leg space heads for the newest target;
    /// after --stream-timeout-ms without one, the platform goes home and holds there.
    Follow(FollowArgs),
    /// Find the retracted end stops, set the encoders, move to the home pose.
    Home(HomeArgs),
    /// Each controller's version, battery, error flags and encoders.
    Status(StatusArgs),
}

/// `ik` arguments.
#[derive(Debug, Args)]
pub struct IkArgs {
    /// Platform config (TOML).
    #[arg(long)]
    pub config: PathBuf,
    /// x,y,z,roll,pitch,yaw in mm and degrees; z is the plate centre above the base centre
    /// (> 0), angles within ±180°.
    #[arg(long, allow_hyphen_values = true)]
    pub pose: String,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// `fk` arguments.
#[derive(Debug, Args)]
pub struct FkArgs {
    /// Platform config (TOML).
    #[arg(long)]
    pub config: PathBuf,
    /// Six joint-to-joint leg lengths, mm, comma separated, each within the legs' range
    /// (retracted length to retracted length plus stroke).
    #[arg(long)]
    pub legs: String,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Where the controllers are.
#[derive(Debug, Args)]
pub struct PortArgs {
    /// Platform config (TOML).
    #[arg(long)]
    pub config: PathBuf,
    /// One port for every controller, or one per controller in config order.
    #[arg(long)]
    pub port: Option<String>,
    /// SCHED_FIFO priority of the control loop (1-99; 0 = normal scheduling). Refused
    /// without an rtprio limit or CAP_SYS_NICE: the loop then runs normally and says so.
    #[arg(long, default_value_t = hil_cli::realtime::DEFAULT_PRIORITY,
          value_parser = clap::value_parser!(u8).range(0..=99))]
    pub rt_priority: u8,
}

/// The live dashboard of a run.
#[derive(Debug, Args)]
pub struct DashboardArgs {
    /// Serve a read-only live page of the run on ADDR (`HOST:PORT`, or `PORT` alone for
    /// 127.0.0.1); prints `dashboard http://...` once it serves. Off by default.
    #[arg(long, value_name = "ADDR")]
    pub dashboard: Option<String>,
    /// Keep serving the final state this long after the run ends, s (with --dashboard; at
    /// most a day).
    #[arg(long, value_name = "S", default_value_t = 0.0, requires = "dashboard",
          allow_hyphen_values = true, value_parser = dashboard_hold)]
    pub dashboard_hold: f64,
}

/// Which controller a run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Gains {
    /// Pole placement on the config's [plant] model; --step and --move become a planned move
    /// (1.45 times the full-voltage leg speed and acceleration) with velocity and acceleration
    /// feed-forward.
    Designed,
    /// [control] kp, ki, kd: plain eq. 17, a --step stays a raw step.
    Config,
    /// Each leg of a --step driven at full voltage and braked onto its target, re-planned every
    /// cycle from the measured state (model, dead zone, duty ramp); the designed gains hold.
    /// A trajectory or stream moving by less than 1 mm a cycle is tracked as with designed.
    NearLimit,
}

/// `run` arguments.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Config and ports.
    #[command(flatten)]
    pub ports: PortArgs,
    /// A step from the home pose at t = 0: `dz=50`, `dy=-20`, `droll=2` (mm, degrees).
    #[arg(long, allow_hyphen_values = true, group = "trajectory_source")]
    pub step: Option<String>,
    /// A CSV of timed poses (`t,x,y,z,roll,pitch,yaw`; s, mm, degrees).
    #[arg(long, group = "trajectory_source")]
    pub trajectory: Option<PathBuf>,
    /// A leg-speed-limited straight move from home to x,y,z,roll,pitch,yaw (mm, degrees).
    #[arg(long = "move", allow_hyphen_values = true, group = "trajectory_source")]
    pub move_to: Option<String>,
    /// Run length, s (> 0, at most an hour).
    #[arg(long, allow_hyphen_values = true, value_parser = run_duration)]
    pub duration: f64,
    /// Telemetry, summary file and start-up.
    #[command(flatten)]
    pub record: LoopArgs,
    /// Controller to use (see the values below).
    #[arg(long, value_enum, default_value_t = Gains::Config)]
    pub gains: Gains,
    /// Peak leg speed of the planned move, mm/s (--move, or --step with --gains designed);
    /// default 40 for --move with config gains, the designed share of the full-voltage speed
    /// with --gains designed.
    #[arg(long, value_name = "MM_S")]
    pub max_speed: Option<f64>,
    /// Peak leg acceleration of the planned move, mm/s² (as --max-speed); default 400 for
    /// --move with config gains, the designed share with --gains designed.
    #[arg(long, value_name = "MM_S2")]
    pub max_accel: Option<f64>,
    /// The live dashboard.
    #[command(flatten)]
    pub dashboard: DashboardArgs,
}

/// What `follow`'s datagrams carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Input {
    /// x,y,z,roll,pitch,yaw (mm, degrees).
    Pose,
    /// Six leg strokes, mm from the retracted end (`{"legs": [...]}` in JSON).
    Legs,
}

/// What `follow` does with a target outside the workspace.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OutOfWorkspace {
    /// Move it to the workspace boundary on the line from home (counted as clamped).
    Clamp,
    /// Drop it (counted as rejected: unreachable).
    Drop,
}

/// `follow` arguments.
#[derive(Debug, Args)]
pub struct FollowArgs {
    /// Config and ports.
    #[command(flatten)]
    pub ports: PortArgs,
    /// UDP address to take datagrams on: `HOST:PORT`, or `PORT` alone for 127.0.0.1.
    #[arg(
        long,
        value_name = "ADDR",
        default_value = "127.0.0.1:4123",
        conflicts_with = "stdin"
    )]
    pub listen: String,
    /// Read lines from standard input instead of UDP.
    #[arg(long)]
    pub stdin: bool,
    /// What each datagram carries.
    #[arg(long, value_enum, default_value_t = Input::Pose)]
    pub input: Input,
    /// Poses are in the base frame (z is the plate centre's height), not offsets from home.
    #[arg(long)]
    pub absolute: bool,
    /// What happens to a target outside the workspace.
    #[arg(long, value_enum, default_value_t = OutOfWorkspace::Clamp)]
    pub out_of_workspace: OutOfWorkspace,
    /// Largest angle between a leg and the base or plate normal, degrees.
    #[arg(long, value_name = "DEG", default_value_t = platform_ctl::follow::DEFAULT_MAX_JOINT_ANGLE_DEG)]
    pub max_joint_angle: f64,
    /// Time without a valid pose after which the platform goes home, ms (1 to 60000).
    #[arg(long, value_name = "MS", default_value_t = platform_ctl::follow::DEFAULT_STREAM_TIMEOUT_MS,
          value_parser = clap::value_parser!(u64).range(1..=MAX_STREAM_TIMEOUT_MS))]
    pub stream_timeout_ms: u64,
    /// Run length, s (> 0, at most a week); without it, until Ctrl-C or a stop signal, which
    /// then is the normal end (exit status 0).
    #[arg(long, allow_hyphen_values = true, value_parser = follow_duration)]
    pub duration: Option<f64>,
    /// Telemetry, summary file and start-up.
    #[command(flatten)]
    pub record: LoopArgs,
    /// CSV of the follower's target at every cycle.
    #[arg(long, value_name = "FILE")]
    pub targets: Option<PathBuf>,
    /// Controller to use; both get the motion's velocity and acceleration feed-forward. config:
    /// [control] kp, ki, kd. designed: the pole placement of `run --gains designed`, which in
    /// virtual time (`bench follow --designed`) falls into a ±1.5 mm limit cycle at the hold
    /// after a fast stream.
    #[arg(long, value_enum, default_value_t = Gains::Config)]
    pub gains: Gains,
    /// Leg speed limit of the motion, mm/s: 1 up to the full-voltage speed (default: 0.8 of
    /// it).
    #[arg(long, value_name = "MM_S")]
    pub max_speed: Option<f64>,
    /// Leg acceleration limit, mm/s²: 1 up to the full-voltage acceleration (default: 0.8 of
    /// it).
    #[arg(long, value_name = "MM_S2")]
    pub max_accel: Option<f64>,
    /// Leg jerk limit, mm/s³: 1 up to the model's pole a times the full-voltage acceleration
    /// (default: the acceleration limit times a).
    #[arg(long, value_name = "MM_S3")]
    pub max_jerk: Option<f64>,
    /// The live dashboard (with the stream's counters).
    #[command(flatten)]
    pub dashboard: DashboardArgs,
}

/// `home` arguments.
#[derive(Debug, Args)]
pub struct HomeArgs {
    /// Config and ports.
    #[command(flatten)]
    pub ports: PortArgs,
    /// Telemetry CSV of the move home.
    #[arg(long)]
    pub telemetry: Option<PathBuf>,
    /// Write the summary of the move home as JSON to FILE once it ends.
    #[arg(long, value_name = "FILE")]
    pub summary_json: Option<PathBuf>,
    /// The live dashboard (of the move home).
    #[command(flatten)]
    pub dashboard: DashboardArgs,
}

/// What a loop that starts from the encoders records, shared by `run` and `follow`.
#[derive(Debug, Args)]
pub struct LoopArgs {
    /// Telemetry CSV to write, one row per cycle.
    #[arg(long)]
    pub telemetry: PathBuf,
    /// Write the run's summary as JSON to FILE once it ends (the printed summary's figures).
    #[arg(long, value_name = "FILE")]
    pub summary_json: Option<PathBuf>,
    /// The encoders already count absolutely: do not set them to the home count.
    #[arg(long)]
    pub homed: bool,
}

/// `status` arguments.
#[derive(Debug, Args)]
pub struct StatusArgs {
    /// Config and ports.
    #[command(flatten)]
    pub ports: PortArgs,
}

/// Longest `--dashboard-hold`, s.
pub const MAX_DASHBOARD_HOLD_S: f64 = 86_400.0;
/// Longest `follow --duration`, s; an endless follow leaves it out.
pub const MAX_FOLLOW_S: f64 = 7.0 * 86_400.0;
/// Longest `follow --stream-timeout-ms`.
pub const MAX_STREAM_TIMEOUT_MS: u64 = 60_000;

/// A number of seconds in `min..=max` (`min` itself allowed only if `min_allowed`).
fn seconds_in(text: &str, min: f64, min_allowed: bool, max: f64) -> Result<f64, String> {
    let v: f64 = text
        .trim()
        .parse()
        .map_err(|_| "not a number of seconds".to_owned())?;
    let above_min = if min_allowed { v >= min } else { v > min };
    if v.is_finite() && above_min && v <= max {
        Ok(v)
    } else {
        let low = if min_allowed { ">=" } else { ">" };
        Err(format!(
            "must be a finite number of seconds {low} {min} and <= {max}"
        ))
    }
}

/// `run --duration`: > 0 and at most [`platform_ctl::plan::MAX_RUN_S`].
fn run_duration(text: &str) -> Result<f64, String> {
    seconds_in(text, 0.0, false, platform_ctl::plan::MAX_RUN_S)
}

/// `follow --duration`: > 0 and at most [`MAX_FOLLOW_S`].
fn follow_duration(text: &str) -> Result<f64, String> {
    seconds_in(text, 0.0, false, MAX_FOLLOW_S)
}

/// `--dashboard-hold`: 0 to [`MAX_DASHBOARD_HOLD_S`].
fn dashboard_hold(text: &str) -> Result<f64, String> {
    seconds_in(text, 0.0, true, MAX_DASHBOARD_HOLD_S)
}

/// Six comma-separated numbers, naming `what` in errors.
pub fn parse_six(text: &str, what: &str) -> Result<[f64; 6]> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 6 {
        bail!(
            "{what} needs 6 comma-separated numbers, got {}",
            parts.len()
        );
    }
    let mut out = [0.0; 6];
    for (slot, part) in out.iter_mut().zip(&parts) {
        let v: f64 = part
            .parse()
            .with_context(|| format!("{what}: `{part}` is not a number"))?;
        if !v.is_finite() {
            bail!("{what}: `{part}` is not finite");
        }
        *slot = v;
    }
    Ok(out)
}

/// A pose given in mm and degrees, one a plate can have (angles within ±180°, above the base).
pub fn parse_pose(text: &str) -> Result<Pose> {
    let [x, y, z, roll, pitch, yaw] = parse_six(text, "pose")?;
    let pose = Pose::new(
        x,
        y,
        z,
        roll.to_radians(),
        pitch.to_radians(),
        yaw.to_radians(),
    );
    pose.check()?;
    Ok(pose)
}

/// Six leg lengths in mm.
pub fn parse_legs(text: &str) -> Result<[f64; LEGS]> {
    parse_six(text, "legs")
}

/// `axis=value` (mm or degrees) as an offset to add to a pose, in pose order and radians.
pub fn parse_step(text: &str) -> Result<[f64; 6]> {
    let (axis, value) = text
        .split_once('=')
        .ok_or_else(|| anyhow!("step `{text}` must look like dz=50"))?;
    let value: f64 = value
        .trim()
        .parse()
        .with_context(|| format!("step `{text}`: `{value}` is not a number"))?;
    if !value.is_finite() {
        bail!("step `{text}`: value is not finite");
    }
    let axes = ["dx", "dy", "dz", "droll", "dpitch", "dyaw"];
    let k = axes
        .iter()
        .position(|a| *a == axis.trim())
        .ok_or_else(|| anyhow!("step axis `{axis}` is not one of {}", axes.join(", ")))?;
    let mut delta = [0.0; 6];
    delta[k] = if k < 3 { value } else { value.to_radians() };
    if k >= 3 && delta[k].abs() > MAX_ANGLE_RAD {
        bail!("step `{text}`: {}° is beyond ±180°", Short(value));
    }
    Ok(delta)
}

/// `follow`'s refusal of a motion limit outside what the legs can do, naming its flag and
/// range.
pub fn follow_limit_error(e: &FollowLimitError) -> anyhow::Error {
    let flag = match e.name {
        "max_speed" => "--max-speed",
        "max_acceleration" => "--max-accel",
        _ => "--max-jerk",
    };
    limit_outside(flag, e.value, e.min, e.max, e.unit)
}

/// `run`'s refusal of a planned-move limit (`max_speed` or `max_acceleration`) outside
/// `min..=max`, naming its flag.
pub fn move_limit_error(name: &str, value: f64, min: f64, max: f64) -> anyhow::Error {
    let (flag, unit) = if name == "max_speed" {
        ("--max-speed", "mm/s")
    } else {
        ("--max-accel", "mm/s²")
    };
    limit_outside(flag, value, min, max, unit)
}

/// The one refusal of a motion limit flag outside what the legs can do.
fn limit_outside(flag: &str, value: f64, min: f64, max: f64, unit: &str) -> anyhow::Error {
    anyhow!(
        "{flag} {} is outside the {} to {} {unit} the legs can do",
        Short(value),
        Short(min),
        Short(max)
    )
}

/// Applies `--port` to the config's controllers: one port for all, or one per controller.
pub fn apply_ports(config: &mut Config, port: Option<&str>) -> Result<()> {
    let Some(port) = port else {
        for c in &mut config.controllers {
            if c.port.is_empty() {
                c.port = DEFAULT_PORT.to_owned();
            }
        }
        return Ok(());
    };
    config.set_ports(port)?;
    Ok(())
}
