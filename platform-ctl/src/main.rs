//! `platform-ctl`: the thin command-line edge over the library (kinematics, run, follow, home,
//! status).

mod cli;
mod live;

use std::fs::File;
use std::io::{self, BufWriter, Write as _};
use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{bail, Context as _, Result};
use hil_cli::report::one_line;
use platform_ctl::plan::FollowRequest;
use platform_ctl::run::homing::{home_observed, HomingError, HomingOptions, Recording};
use platform_ctl::run::{recorder, OffLoopWriter, RunnerBuilder, SummaryJson};
use platform_ctl::{
    ClientBus, Config, ControllerChoice, LegBus, ModelSource, Motion, PlanError, PortsBus, Pose,
    RunPlan, RunRequest, Runner, StopKind, TelemetryWriter, WallClock,
};
use roboclaw_driver::{Client, Firmware};
use serde_json::json;

use cli::{Cli, Command};
use live::{dashboard_addr, Live};

/// Exit status of an error before any motion (config, pose, port, plan).
const EXIT_ERROR: u8 = 1;
/// Exit status of a run a safety rule stopped after motion began; every motor acknowledged duty 0.
/// (2 is clap's, for a usage error.)
const EXIT_STOPPED: u8 = 3;
/// Exit status of a run whose final duty 0 was not acknowledged by every controller.
const EXIT_STOP_UNCONFIRMED: u8 = 4;

fn main() -> ExitCode {
    // Log lines only when RUST_LOG asks: by default each error is one line on stderr.
    hil_cli::logging::init("off");
    let cli = match hil_cli::usage::parse_or_exit::<Cli>("platform-ctl") {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    match dispatch(cli.command) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("platform-ctl: error: {}", one_line(e.as_ref()));
            ExitCode::from(EXIT_ERROR)
        }
    }
}

fn dispatch(command: Command) -> Result<ExitCode> {
    match command {
        Command::Ik(args) => ik(&args),
        Command::Fk(args) => fk(&args),
        Command::Run(args) => run_cmd(&args),
        Command::Follow(args) => follow_cmd(&args),
        Command::Home(args) => home_cmd(&args),
        Command::Status(args) => status(&args),
    }
}

fn load(path: &std::path::Path) -> Result<Config> {
    Ok(Config::load(path)?)
}

fn ik(args: &cli::IkArgs) -> Result<ExitCode> {
    let config = load(&args.config)?;
    let geometry = config.geometry()?;
    let pose = cli::parse_pose(&args.pose)?;
    let strokes = geometry.strokes(&pose).context("pose unreachable")?;
    let legs = strokes.map(|s| s + geometry.retracted_length_mm());
    if args.json {
        println!("{}", json!({ "legs_mm": legs, "stroke_mm": strokes }));
    } else {
        for (i, (l, s)) in legs.iter().zip(&strokes).enumerate() {
            println!("leg {}: length {l:.4} mm, stroke {s:.4} mm", i + 1);
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn pose_json(p: &Pose) -> serde_json::Value {
    json!({
        "x": p.x, "y": p.y, "z": p.z,
        "roll_deg": p.roll.to_degrees(),
        "pitch_deg": p.pitch.to_degrees(),
        "yaw_deg": p.yaw.to_degrees(),
    })
}

fn fk(args: &cli::FkArgs) -> Result<ExitCode> {
    let config = load(&args.config)?;
    let geometry = config.geometry()?;
    let legs = cli::parse_legs(&args.legs)?;
    let solution = geometry
        .forward_lengths(&legs)
        .context("forward kinematics refused")?;
    let p = solution.pose;
    if args.json {
        println!(
            "{}",
            json!({
                "pose": pose_json(&p),
                "iterations": solution.iterations,
                "residual_mm": solution.residual_mm,
            })
        );
    } else {
        println!(
            "pose x {:.6} mm, y {:.6} mm, z {:.6} mm, roll {:.6}°, pitch {:.6}°, yaw {:.6}°",
            p.x,
            p.y,
            p.z,
            p.roll.to_degrees(),
            p.pitch.to_degrees(),
            p.yaw.to_degrees()
        );
        println!(
            "{} iterations, residual {:.3e} mm",
            solution.iterations, solution.residual_mm
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn config_with_ports(ports: &cli::PortArgs) -> Result<Config> {
    let mut config = load(&ports.config)?;
    cli::apply_ports(&mut config, ports.port.as_deref())?;
    Ok(config)
}

/// A file the loop records into through a buffer of [`recorder::BUFFERED_S`] of rows,
/// written off the loop: a slow disk or a paused pipe reader never holds a cycle up.
fn recorder(path: &Path, what: &str, config: &Config) -> Result<OffLoopWriter> {
    let file =
        File::create(path).with_context(|| format!("cannot create {what} {}", path.display()))?;
    let capacity = recorder::buffer_for_rate(config.control.rate_hz);
    OffLoopWriter::spawn(format!("{what} {}", path.display()), file, capacity)
        .with_context(|| format!("cannot start the writer of {what} {}", path.display()))
}

/// One sync client when every controller shares a port, the concurrent async bus otherwise.
fn open_bus(config: &Config) -> Result<Box<dyn LegBus>> {
    let first = &config.controllers[0].port;
    if config.controllers.iter().all(|c| &c.port == first) {
        let client = Client::builder()
            .timeout(Duration::from_millis(config.link.timeout_ms))
            .retries(config.link.retries)
            .open(first, config.link.baud)
            .with_context(|| format!("cannot open port {first}"))?;
        Ok(Box::new(ClientBus::new(client, config)?))
    } else {
        Ok(Box::new(PortsBus::open(config)?))
    }
}

/// The signals a terminal, a shell or a service manager sends to end a program: each ends a
/// run, follow or home as Ctrl-C does (duty 0 acknowledged, telemetry flushed). SIGHUP comes
/// when the terminal closes, SIGQUIT from Ctrl-\.
const STOP_SIGNALS: [(i32, &str); 4] = [
    (signal_hook::consts::SIGINT, "SIGINT"),
    (signal_hook::consts::SIGTERM, "SIGTERM"),
    (signal_hook::consts::SIGHUP, "SIGHUP"),
    (signal_hook::consts::SIGQUIT, "SIGQUIT"),
];

fn interrupt_flag() -> Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    for (signal, name) in STOP_SIGNALS {
        signal_hook::flag::register(signal, Arc::clone(&flag))
            .with_context(|| format!("cannot install the {name} handler"))?;
    }
    Ok(flag)
}

/// What `run`'s flags ask for, as the library's run request.
fn request_of(args: &cli::RunArgs) -> Result<RunRequest> {
    let motion = if let Some(step) = &args.step {
        Motion::Step(cli::parse_step(step)?)
    } else if let Some(target) = &args.move_to {
        Motion::MoveTo(cli::parse_pose(target)?)
    } else if let Some(path) = &args.trajectory {
        Motion::Csv(path.clone())
    } else {
        bail!("run needs one of --step, --trajectory or --move");
    };
    Ok(RunRequest {
        motion,
        controller: controller_of(args.gains),
        max_speed: args.max_speed,
        max_acceleration: args.max_accel,
        duration_s: args.duration,
        homed: args.record.homed,
    })
}

/// The library's controller choice for `--gains`.
fn controller_of(gains: cli::Gains) -> ControllerChoice {
    match gains {
        cli::Gains::Designed => ControllerChoice::Designed,
        cli::Gains::Config => ControllerChoice::ConfigGains,
        cli::Gains::NearLimit => ControllerChoice::NearLimit,
    }
}

/// Says when the designed controller stands on eq. 16's constants for want of a model.
fn warn_if_fallback(designed: Option<&platform_ctl::DesignedController>) {
    if designed.is_some_and(|d| d.model_source == ModelSource::PaperFallback) {
        eprintln!("platform-ctl: warning: the config has no [plant] section: the designed controller uses eq. 16's constants");
    }
}

/// A plan error about a request value, told with the flag that gave it.
fn flag_error(e: PlanError) -> anyhow::Error {
    match e {
        PlanError::LimitsWithoutPlannedMove => anyhow::anyhow!(
            "--max-speed and --max-accel limit a planned move: use --move, or --step with --gains designed"
        ),
        PlanError::InvalidLimit { name, value } => {
            let flag = if name == "max_speed" { "--max-speed" } else { "--max-accel" };
            anyhow::anyhow!("{flag} {value} must be a positive number")
        }
        PlanError::LimitOutOfRange {
            name,
            value,
            min,
            max,
        } => cli::move_limit_error(name, value, min, max),
        PlanError::FollowLimit(e) => cli::follow_limit_error(&e),
        PlanError::Duration(d) => anyhow::anyhow!(
            "--duration {d} must be a finite number of seconds, > 0 and at most {}",
            platform_ctl::plan::MAX_RUN_S
        ),
        other => other.into(),
    }
}

/// Prints what the plan decided: the designed gains and the planned move.
fn describe(plan: &RunPlan) {
    warn_if_fallback(plan.designed.as_ref());
    if let Some(designed) = &plan.designed {
        let g = designed.gains;
        println!(
            "designed: kp {:.4} V/mm, ki {:.4} V/(mm·s), kd {:.4} V·s/mm on the model of {}",
            g.kp, g.ki, g.kd, designed.model_source
        );
    }
    if let (Some(s), Some(limits)) = (plan.planned_move_s, plan.limits) {
        println!(
            "planned move of {s:.3} s, peak leg speed {:.1} mm/s and acceleration {:.0} mm/s²{}",
            limits.max_speed,
            limits.max_acceleration,
            if plan.options.feed_forward.is_some() {
                ", velocity and acceleration feed-forward"
            } else {
                ""
            }
        );
    }
}

fn run_cmd(args: &cli::RunArgs) -> Result<ExitCode> {
    let config = config_with_ports(&args.ports)?;
    // Everything is checked here, before the telemetry file or a port is opened.
    let plan = platform_ctl::plan(&config, &request_of(args)?).map_err(flag_error)?;
    let dashboard_addr = dashboard_addr(&args.dashboard)?;
    describe(&plan);
    let mut telemetry =
        TelemetryWriter::new(recorder(&args.record.telemetry, "telemetry", &config)?)?;
    let mut bus = open_bus(&config)?;
    let stop = interrupt_flag()?;
    let source = format!("trajectory ({})", motion_text(args));
    let expected = (plan.options.duration_s * config.control.rate_hz).ceil() as usize + 2;
    let mut view = Live::start(dashboard_addr, "run", &source, &config, expected)?;
    let scheduling = realtime(&args.ports);
    view.scheduling(&scheduling);
    let report = wall_runner(
        &config,
        bus.as_mut(),
        &mut WallClock::new(),
        &mut telemetry,
        &stop,
        &mut view.observer,
    )
    .build()?
    .run(plan.trajectory.as_ref(), &plan.options)?;
    print!("{report}");
    println!("scheduling: {scheduling}");
    let written = write_summary(args.record.summary_json.as_deref(), &scheduling, || {
        SummaryJson::of_run(&report, view.observer.p99_s())
    });
    view.finish(&report.end.outcome, &args.dashboard, &stop)?;
    Ok(exit_status(&report.end, false, written))
}

/// The runner of `run` and `follow` on wall time, recording to `telemetry` off the loop.
fn wall_runner<'a>(
    config: &'a Config,
    bus: &'a mut dyn LegBus,
    clock: &'a mut WallClock,
    telemetry: &'a mut TelemetryWriter<OffLoopWriter>,
    stop: &'a AtomicBool,
    observer: &'a mut live::LiveView,
) -> RunnerBuilder<'a, &'a mut dyn LegBus, &'a mut WallClock, &'a mut TelemetryWriter<OffLoopWriter>>
{
    Runner::builder(config)
        .bus(bus)
        .clock(clock)
        .telemetry(telemetry)
        .stop_flag(stop)
        .observer(observer)
}

/// What `run` was asked to follow, as the dashboard names it.
fn motion_text(args: &cli::RunArgs) -> String {
    if let Some(step) = &args.step {
        format!("step {step}")
    } else if let Some(target) = &args.move_to {
        format!("move to {target}")
    } else if let Some(path) = &args.trajectory {
        format!("csv {}", path.display())
    } else {
        "none".to_owned()
    }
}

/// Asks for real-time scheduling of this (the loop's) thread, as `--rt-priority` says.
fn realtime(ports: &cli::PortArgs) -> hil_cli::realtime::Scheduling {
    let got = hil_cli::realtime::request(ports.rt_priority);
    if ports.rt_priority > 0 && !got.is_realtime() {
        // Said once; the run goes on with normal scheduling.
        eprintln!("platform-ctl: warning: scheduling: {got}");
    }
    got
}

/// Writes `summary`, with the loop's `scheduling`, to `path` when one was asked for; the error
/// is said on stderr and counts as a failed flush in the exit status.
fn write_summary(
    path: Option<&Path>,
    scheduling: &hil_cli::realtime::Scheduling,
    summary: impl FnOnce() -> SummaryJson,
) -> bool {
    let Some(path) = path else {
        return true;
    };
    let summary = SummaryJson {
        scheduling: Some(scheduling.to_string()),
        ..summary()
    };
    match summary.write(path) {
        Ok(()) => true,
        Err(e) => {
            eprintln!("platform-ctl: error: {}", one_line(&e));
            false
        }
    }
}

/// The exit status of a run or follow that started, from how it ended and what failed at
/// its end (`written`: the summary file, when asked for, was written), saying on stderr why
/// it is not 0.
///
/// An endless `follow` ends when the operator stops it: that interruption is its normal end
/// (`endless`), where it cuts a bounded run short.
fn exit_status(end: &platform_ctl::run::LoopEnd, endless: bool, written: bool) -> ExitCode {
    let outcome = &end.outcome;
    let flush_failure = end.flush_failure.as_ref();
    let stop_failure = end.stop_failure.as_ref();
    let ended_by_operator = endless
        && matches!(outcome, platform_ctl::Outcome::Stopped(r) if r.kind() == StopKind::Interrupted);
    if let platform_ctl::Outcome::Stopped(reason) = outcome {
        if !ended_by_operator {
            eprintln!("platform-ctl: stopped: {}", one_line(reason));
        }
    }
    if let Some(e) = flush_failure {
        eprintln!(
            "platform-ctl: error: telemetry flush failed: {}",
            one_line(e)
        );
    }
    if let Some(e) = stop_failure {
        return unconfirmed_stop(e);
    }
    let failed_at_end = flush_failure.is_some() || !written;
    match (outcome, failed_at_end) {
        (platform_ctl::Outcome::Stopped(_), false) if ended_by_operator => ExitCode::SUCCESS,
        (platform_ctl::Outcome::Stopped(_), true) if ended_by_operator => {
            ExitCode::from(EXIT_ERROR)
        }
        (platform_ctl::Outcome::Stopped(_), _) => ExitCode::from(EXIT_STOPPED),
        (platform_ctl::Outcome::Completed, true) => ExitCode::from(EXIT_ERROR),
        (platform_ctl::Outcome::Completed, false) => ExitCode::SUCCESS,
    }
}

fn follow_cmd(args: &cli::FollowArgs) -> Result<ExitCode> {
    use platform_ctl::follow::{self, Follower, Ingest, InputKind, Workspace};
    let config = config_with_ports(&args.ports)?;
    // Everything is checked here, before the telemetry file, the socket or a port is opened.
    let plan = platform_ctl::plan::plan_follow(
        &config,
        &FollowRequest {
            controller: controller_of(args.gains),
            // Bounded by the argument parser.
            duration_s: args.duration.unwrap_or(f64::INFINITY),
            homed: args.record.homed,
            max_speed: args.max_speed,
            max_acceleration: args.max_accel,
            max_jerk: args.max_jerk,
        },
    )
    .map_err(flag_error)?;
    warn_if_fallback(plan.designed.as_ref());
    let (options, limits) = (plan.options, plan.limits);
    let dashboard_addr = dashboard_addr(&args.dashboard)?;
    // None: standard input.
    let listen = (!args.stdin)
        .then(|| live::parse_addr("--listen", &args.listen))
        .transpose()?;
    let kind = match args.input {
        cli::Input::Pose => InputKind::Pose,
        cli::Input::Legs => InputKind::Legs,
    };
    let policy = match args.out_of_workspace {
        cli::OutOfWorkspace::Clamp => follow::OutOfWorkspace::Clamp,
        cli::OutOfWorkspace::Drop => follow::OutOfWorkspace::Drop,
    };
    let workspace = Workspace::new(
        config.geometry()?,
        args.max_joint_angle,
        kind,
        args.absolute,
        policy,
    )?;
    println!(
        "follow: leg speed {:.1} mm/s, acceleration {:.0} mm/s², jerk {:.0} mm/s³, stream timeout {} ms",
        limits.max_speed, limits.max_acceleration, limits.max_jerk, args.stream_timeout_ms
    );
    let mut telemetry =
        TelemetryWriter::new(recorder(&args.record.telemetry, "telemetry", &config)?)?;
    let mut targets = match &args.targets {
        Some(path) => Some(BufWriter::new(recorder(path, "target log", &config)?)),
        None => None,
    };
    let ingest = Ingest::new(workspace.clone(), kind);
    let shared = ingest.shared();
    let feed = ingest.feed();
    // The receiver is started before the loop asks for real-time scheduling, so it keeps
    // normal scheduling and never competes with the loop.
    let (listening, receiver) = match listen {
        None => {
            let handle = ingest.spawn_lines(io::BufReader::new(io::stdin()))?;
            ("listening on standard input".to_owned(), handle)
        }
        Some(listen) => {
            let socket = std::net::UdpSocket::bind(listen)
                .with_context(|| format!("cannot listen on {}", args.listen))?;
            let at = socket.local_addr()?;
            let handle = ingest.spawn_udp(socket)?;
            (format!("listening on udp {at}"), handle)
        }
    };
    let mut follower = Follower::new(
        feed,
        &workspace,
        limits,
        args.stream_timeout_ms as f64 / 1e3,
        config.control_period_s(),
    );
    let mut bus = open_bus(&config)?;
    let stop = interrupt_flag()?;
    // Cycle times kept for the printed p99: the whole run, or its first 10 minutes.
    let kept_s = options.duration_s.min(600.0);
    let expected = (kept_s * config.control.rate_hz).ceil() as usize + 2;
    let mut view = Live::start(
        dashboard_addr,
        "follow",
        &format!("stream ({listening})"),
        &config,
        expected,
    )?
    .with_stream(std::sync::Arc::clone(&shared));
    let scheduling = realtime(&args.ports);
    view.scheduling(&scheduling);
    let report = wall_runner(
        &config,
        bus.as_mut(),
        &mut WallClock::new(),
        &mut telemetry,
        &stop,
        &mut view.observer,
    )
    .on_start(|| {
        println!("{listening}");
        // The line is what a script waits for: it must not sit in a buffer.
        let _ = io::stdout().flush();
    })
    .build()?
    .follow(
        &mut follower,
        &shared,
        targets.as_mut().map(|t| t as &mut dyn io::Write),
        &options,
    )?;
    print!("{report}");
    println!("scheduling: {scheduling}");
    let written = write_summary(args.record.summary_json.as_deref(), &scheduling, || {
        SummaryJson::of_follow(&report, view.observer.p99_s())
    });
    view.finish(&report.end.outcome, &args.dashboard, &stop)?;
    // A UDP receiver ends within its poll; one blocked on standard input ends with the process.
    if !args.stdin {
        match receiver.join() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => eprintln!("platform-ctl: error: the UDP receiver failed: {e}"),
            Err(_) => eprintln!("platform-ctl: error: the UDP receiver panicked"),
        }
    }
    Ok(exit_status(&report.end, args.duration.is_none(), written))
}

fn home_cmd(args: &cli::HomeArgs) -> Result<ExitCode> {
    let config = config_with_ports(&args.ports)?;
    platform_ctl::plan::check_link(&config)?;
    let sink: Box<dyn io::Write> = match &args.telemetry {
        Some(path) => Box::new(recorder(path, "telemetry", &config)?),
        None => Box::new(io::sink()),
    };
    let dashboard_addr = dashboard_addr(&args.dashboard)?;
    let mut telemetry = TelemetryWriter::new(sink)?;
    let mut bus = open_bus(&config)?;
    let stop = interrupt_flag()?;
    // The move home is planned after the seek; a minute of cycles is kept for the p99.
    let expected = (60.0 * config.control.rate_hz).ceil() as usize;
    let mut view = Live::start(
        dashboard_addr,
        "home",
        "trajectory (move home after the end-stop seek)",
        &config,
        expected,
    )?;
    let scheduling = realtime(&args.ports);
    view.scheduling(&scheduling);
    let options = HomingOptions::for_config(&config);
    let homed = home_observed(
        &config,
        bus.as_mut(),
        &mut WallClock::new(),
        &options,
        Recording {
            telemetry: &mut telemetry,
            stop: &stop,
            observer: &mut view.observer,
        },
    );
    let report = match homed {
        Ok(report) => report,
        Err(HomingError::AfterMotion {
            cause,
            stop_failure,
        }) => return Ok(homing_stopped(&cause, stop_failure.as_ref())),
        Err(before_motion) => return Err(before_motion.into()),
    };
    for board in &report.boards {
        println!("before the seek: {board}");
    }
    println!(
        "end stops found after {} cycles; encoders set to {:?}",
        report.seek_cycles, report.stop_counts
    );
    print!("{}", report.move_home);
    println!("scheduling: {scheduling}");
    let written = write_summary(args.summary_json.as_deref(), &scheduling, || {
        SummaryJson::of_run(&report.move_home, view.observer.p99_s())
    });
    view.finish(&report.move_home.end.outcome, &args.dashboard, &stop)?;
    Ok(exit_status(&report.move_home.end, false, written))
}

/// The exit status of a homing that ended after the legs moved, saying why on stderr.
fn homing_stopped(
    cause: &platform_ctl::run::homing::HomingError,
    stop_failure: Option<&platform_ctl::BusError>,
) -> ExitCode {
    eprintln!("platform-ctl: stopped: homing: {}", one_line(cause));
    match stop_failure {
        Some(e) => unconfirmed_stop(e),
        None => ExitCode::from(EXIT_STOPPED),
    }
}

/// Says that the final duty 0 failed, the one failure a user must never miss: a motor may
/// still be driving (until the armed serial timeout stops it).
fn unconfirmed_stop(e: &platform_ctl::BusError) -> ExitCode {
    eprintln!(
        "platform-ctl: error: the final duty 0 was not acknowledged, a motor may still be driving: {}",
        one_line(e)
    );
    ExitCode::from(EXIT_STOP_UNCONFIRMED)
}

fn status(args: &cli::StatusArgs) -> Result<ExitCode> {
    let config = config_with_ports(&args.ports)?;
    let mut clients: Vec<(String, Client<roboclaw_driver::SerialTransport>)> = Vec::new();
    for c in &config.controllers {
        if !clients.iter().any(|(p, _)| *p == c.port) {
            // No loop and no motion: the start-up's timeout, which the version text needs.
            let timeout = Duration::from_millis(config.link.timeout_ms)
                .max(platform_ctl::run::bus::SET_UP_TIMEOUT);
            let client = Client::builder()
                .timeout(timeout)
                .retries(config.link.retries)
                .open(&c.port, config.link.baud)
                .with_context(|| format!("cannot open port {}", c.port))?;
            clients.push((c.port.clone(), client));
        }
    }
    for c in &config.controllers {
        let Some((_, client)) = clients.iter_mut().find(|(p, _)| *p == c.port) else {
            bail!("port {} was not opened", c.port);
        };
        let a = c.address;
        let name = format!(
            "controller {a:#04X} on {} (legs {}, {})",
            c.port, c.m1_leg, c.m2_leg
        );
        let version = client
            .read_version(a)
            .with_context(|| format!("{name}: version"))?;
        let battery = client
            .read_main_battery(a)
            .with_context(|| format!("{name}: main battery"))?;
        // Cmd 90 is 16 bits wide before firmware 4.1.34: sized by the version just read.
        let firmware = Firmware::from_version_text(&version);
        let flags = client
            .read_status_with_width(a, firmware.status_width)
            .with_context(|| format!("{name}: status"))?;
        let (m1, m2) = client
            .read_encoders(a)
            .with_context(|| format!("{name}: encoders"))?;
        let names = flags.flag_names();
        let flags_text = if names.is_empty() {
            "none".to_owned()
        } else {
            names.join(", ")
        };
        println!("{name}: {}", version.trim_end());
        println!("  {firmware}");
        println!("  main battery {battery:.1} V, flags: {flags_text}");
        println!("  encoders M1 {m1}, M2 {m2}");
    }
    Ok(ExitCode::SUCCESS)
}
