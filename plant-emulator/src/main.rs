//! `plant-emulator`: three emulated RoboClaws on pseudo-terminals, integrating the plant in
//! real time.
//!
//! Opens a pty pair per link (raw mode), links each requested path to its slave (replacing a
//! stale link, refusing one another emulator serves: each link is held by an advisory lock on
//! `<PATH>.lock`), keeps the slave open so clients can come and go, prints `ready <PATH>` (or
//! `ready A,B,C`) once it answers, and removes the links on SIGINT/SIGTERM.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Read, Write};
use std::os::fd::{AsFd, OwnedFd};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::Parser;
use hil_cli::report::one_line;
use nix::errno::Errno;
use nix::fcntl::{fcntl, FcntlArg, Flock, FlockArg, OFlag};
use nix::poll::{ppoll, PollFd, PollFlags};
use nix::sys::termios::{cfmakeraw, tcgetattr, tcsetattr, SetArg};
use nix::sys::time::TimeSpec;

use plant_emulator::limits::{
    parse_baud, parse_latency_us, parse_probability, parse_spin_us, parse_stall_ms,
};
use plant_emulator::{Emulator, EmulatorConfig, FaultConfig, Faults, ReplyLine, UartLine, Wiring};

/// Longest wait of the poll loop, so the plant and the watchdog advance without traffic.
const POLL_PERIOD: Duration = Duration::from_millis(1);

/// Timer slack of the I/O loop, ns: its waits end within a microsecond of the due time.
const TIMER_SLACK_NS: std::ffi::c_ulong = 1_000;

#[derive(Debug, Parser)]
#[command(
    version,
    about = "Emulated RoboClaws on a pty, driving the identified plant"
)]
struct Args {
    /// Platform config (uses [geometry], [plant], [actuator], [[controllers]], [emulator]).
    #[arg(long)]
    config: PathBuf,
    /// One pty for every controller (a shared bus), linked at this path.
    #[arg(long, conflicts_with = "links")]
    link: Option<PathBuf>,
    /// One pty per controller, in config order, linked at these comma-separated paths.
    #[arg(long, value_delimiter = ',')]
    links: Vec<PathBuf>,
    /// Model a UART line at this baud (10 bits per byte), as on a real serial link: each
    /// request byte lands a byte time after the previous one, however the client split its
    /// writes, the reply starts when the last has landed and leaves a byte time a byte; off by
    /// default. One of a RoboClaw's rates, 2400 to 460800.
    #[arg(long, value_parser = parse_baud)]
    baud: Option<u32>,
    /// Extra delay before each reply, µs (with or without --baud), at most 10 s.
    #[arg(long, default_value_t = 0, value_parser = parse_latency_us)]
    latency_us: u64,
    /// Seed of the fault sequence.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Probability that a reply is dropped.
    #[arg(long, default_value_t = 0.0, value_parser = parse_probability)]
    drop: f64,
    /// Probability that one bit of a reply is flipped.
    #[arg(long, default_value_t = 0.0, value_parser = parse_probability)]
    corrupt: f64,
    /// Probability of stray bytes before a reply.
    #[arg(long, default_value_t = 0.0, value_parser = parse_probability)]
    garbage: f64,
    /// Pause mid-reply, ms (0 = none), at most 10 000.
    #[arg(long, default_value_t = 0, value_parser = parse_stall_ms)]
    stall_ms: u64,
    /// Probability of the stall per reply (every reply by default).
    #[arg(long, default_value_t = 1.0, value_parser = parse_probability)]
    stall: f64,
    /// Write every frame in and out to this file (format: the library's `trace` module).
    #[arg(long)]
    trace: Option<PathBuf>,
    /// Stroke the legs power up at, mm (the encoders read 0 there); the home pose's stroke,
    /// computed from [geometry], by default.
    #[arg(long, value_name = "MM")]
    power_up_stroke: Option<f64>,
    /// Firmware version to emulate, MAJOR.MINOR.PATCH (cmd 21's text; before 4.1.34 cmd 90
    /// answers 16 bits); `[emulator] firmware` by default.
    #[arg(long, value_name = "VERSION")]
    firmware: Option<String>,
    /// SCHED_FIFO priority of the I/O loop (1-99), so a busy host cannot delay the replies;
    /// 0 (the default) keeps normal scheduling.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u8).range(0..=99))]
    rt_priority: u8,
    /// Busy-wait this long before each reply byte is due and after each reply for the next
    /// request, µs, instead of sleeping: a UART takes a byte within microseconds, where a
    /// sleeping emulator wakes tens of µs late on each side of every transaction. Costs CPU
    /// time in those windows; 0 (the default) always sleeps; at most 10 000.
    #[arg(long, default_value_t = 0, value_name = "US", value_parser = parse_spin_us)]
    spin_us: u64,
}

/// One pty: its master, its slave kept open, and the path linked to it.
struct Pty {
    master: OwnedFd,
    _slave: OwnedFd,
    link: PathBuf,
    /// Reply bytes to send and when (since the loop's start), after any configured delay.
    outgoing: ReplyLine,
    /// The client's side of the line: when each byte it wrote lands (since the loop's start).
    incoming: UartLine,
}

fn open_pty(link: &Path, incoming: UartLine, outgoing: ReplyLine) -> Result<Pty> {
    let pty = nix::pty::openpty(None, None).context("openpty")?;
    for fd in [&pty.slave, &pty.master] {
        let mut t = tcgetattr(fd.as_fd()).context("tcgetattr")?;
        cfmakeraw(&mut t);
        tcsetattr(fd.as_fd(), SetArg::TCSANOW, &t).context("tcsetattr")?;
    }
    let flags = fcntl(&pty.master, FcntlArg::F_GETFL).context("F_GETFL")?;
    let flags = OFlag::from_bits_retain(flags) | OFlag::O_NONBLOCK;
    fcntl(&pty.master, FcntlArg::F_SETFL(flags)).context("F_SETFL")?;
    let slave_path = nix::unistd::ttyname(pty.slave.as_fd()).context("ttyname")?;
    match std::fs::symlink_metadata(link) {
        Ok(meta) if meta.file_type().is_symlink() => std::fs::remove_file(link)
            .with_context(|| format!("remove stale {}", link.display()))?,
        Ok(_) => bail!(
            "{} exists and is not a symlink; not replacing it",
            link.display()
        ),
        Err(_) => {}
    }
    std::os::unix::fs::symlink(&slave_path, link)
        .with_context(|| format!("symlink {} -> {}", link.display(), slave_path.display()))?;
    Ok(Pty {
        master: pty.master,
        _slave: pty.slave,
        link: link.to_path_buf(),
        outgoing,
        incoming,
    })
}

/// A link held against other emulators: an advisory lock on `<link>.lock`, which holds the
/// holder's pid; the file goes when the holder does.
struct LinkLock {
    path: PathBuf,
    _lock: Flock<File>,
}

impl Drop for LinkLock {
    fn drop(&mut self) {
        // Removed while still locked, so no one else's lock file is ever removed.
        if let Err(e) = std::fs::remove_file(&self.path) {
            tracing::warn!("cannot remove {}: {e}", self.path.display());
        }
    }
}

/// The lock file guarding `link`.
fn lock_path(link: &Path) -> PathBuf {
    let mut name = link.as_os_str().to_owned();
    name.push(".lock");
    PathBuf::from(name)
}

/// Takes `link` for this process; refused while another live emulator holds it (a lock left
/// by one that died is free again: the kernel drops a dead process's locks).
fn lock_link(link: &Path) -> Result<LinkLock> {
    let path = lock_path(link);
    loop {
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .with_context(|| format!("open {}", path.display()))?;
        let mut lock = match Flock::lock(file, FlockArg::LockExclusiveNonblock) {
            Ok(lock) => lock,
            Err((mut file, Errno::EWOULDBLOCK)) => {
                let mut pid = String::new();
                let holder = match file
                    .read_to_string(&mut pid)
                    .map(|_| pid.trim().parse::<u32>())
                {
                    Ok(Ok(pid)) => format!("another plant-emulator (pid {pid})"),
                    _ => "another plant-emulator".to_owned(),
                };
                bail!(
                    "{} is served by {holder}; stop it or link another path",
                    link.display()
                );
            }
            Err((_, e)) => return Err(e).with_context(|| format!("lock {}", path.display())),
        };
        // The holder before may have removed the file between our open and lock: a lock on a
        // file no longer at `path` guards nothing, so take the one there now.
        let here = std::fs::metadata(&path).ok();
        let held = lock.metadata().ok();
        let same =
            matches!((here, held), (Some(a), Some(b)) if a.ino() == b.ino() && a.dev() == b.dev());
        if !same {
            continue;
        }
        lock.set_len(0)
            .and_then(|()| writeln!(lock, "{}", std::process::id()))
            .with_context(|| format!("write {}", path.display()))?;
        return Ok(LinkLock { path, _lock: lock });
    }
}

fn main() -> std::process::ExitCode {
    // With RUST_LOG unset, errors only (what `EnvFilter::from_default_env` gave before).
    hil_cli::logging::init("error");
    let args = match hil_cli::usage::parse_or_exit::<Args>("plant-emulator") {
        Ok(args) => args,
        Err(code) => return code,
    };
    match run(args) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("plant-emulator: error: {}", one_line(e.as_ref()));
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(args: Args) -> Result<()> {
    if args.rt_priority > 0 {
        let got = hil_cli::realtime::request(args.rt_priority);
        if !got.is_realtime() {
            // Said once; the emulator runs on with normal scheduling.
            eprintln!("plant-emulator: warning: scheduling: {got}");
        }
    }
    // A timer may fire this much late; the default slack of 50 µs is half a byte time at
    // 115200 baud, so every reply byte (and the reply's last, which the client waits on)
    // would leave up to that late. Under SCHED_FIFO the kernel ignores the slack anyway.
    if let Err(e) = nix::sys::prctl::set_timerslack(TIMER_SLACK_NS) {
        eprintln!("plant-emulator: warning: cannot set the timer slack: {e}");
    }
    let mut config = EmulatorConfig::load(&args.config)?;
    if let Some(stroke) = args.power_up_stroke {
        config.plant.power_up_stroke_mm = stroke;
        config
            .plant
            .validate()
            .context("--power-up-stroke is off the stroke")?;
    }
    if let Some(firmware) = args.firmware {
        if platform_model::parse_firmware(&firmware).is_none() {
            return Err(plant_emulator::ConfigError::invalid(
                "--firmware",
                format!("must be MAJOR.MINOR.PATCH, e.g. 4.1.34 (got {firmware:?})"),
            )
            .into());
        }
        config.settings.firmware = firmware;
    }
    let faults = FaultConfig {
        seed: args.seed,
        drop: args.drop,
        corrupt: args.corrupt,
        garbage: args.garbage,
        stall: Duration::from_millis(args.stall_ms),
        stall_p: args.stall,
    };
    faults.validate()?;
    let (wiring, paths) = match (&args.link, args.links.is_empty()) {
        (Some(link), true) => (Wiring::SharedBus, vec![link.clone()]),
        (None, false) => {
            if args.links.len() != config.controllers.len() {
                bail!(
                    "--links names {} paths for {} controllers",
                    args.links.len(),
                    config.controllers.len()
                );
            }
            if let Some(twice) = args
                .links
                .iter()
                .enumerate()
                .find_map(|(i, path)| args.links[..i].contains(path).then_some(path))
            {
                bail!("--links names {} twice", twice.display());
            }
            (Wiring::LinkPerController, args.links.clone())
        }
        _ => bail!("give --link PATH or --links A,B,C"),
    };
    // Before the trace is created: a refused emulator must not truncate the live one's.
    let _locks = paths
        .iter()
        .map(|path| lock_link(path))
        .collect::<Result<Vec<_>>>()?;
    let mut emulator = Emulator::new(&config, wiring, Faults::new(faults))?;
    if let Some(path) = &args.trace {
        let file = File::create(path).with_context(|| format!("create {}", path.display()))?;
        emulator = emulator.with_trace(Box::new(BufWriter::new(file)));
    }
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop)).context("signal handler")?;
    }
    let mut ptys = Vec::with_capacity(paths.len());
    for path in &paths {
        let incoming = args.baud.map_or_else(UartLine::instant, UartLine::new);
        let outgoing = args.baud.map_or_else(ReplyLine::instant, ReplyLine::new);
        match open_pty(path, incoming, outgoing) {
            Ok(pty) => ptys.push(pty),
            Err(e) => {
                remove_links(&ptys);
                return Err(e);
            }
        }
    }
    let latency = Duration::from_micros(args.latency_us);
    let spin = Duration::from_micros(args.spin_us);
    let result = serve(&mut emulator, &mut ptys, latency, spin, &stop, &paths);
    remove_links(&ptys);
    let collisions: u64 = ptys.iter().map(|p| p.outgoing.collisions()).sum();
    if collisions > 0 {
        // A client that sends before the previous reply is out gets garbage, as on a board.
        eprintln!("plant-emulator: {collisions} replies met another controller's on the wire");
    }
    let flushed = emulator.flush_trace();
    result?;
    flushed?;
    Ok(())
}

fn remove_links(ptys: &[Pty]) {
    for pty in ptys {
        if let Err(e) = std::fs::remove_file(&pty.link) {
            tracing::warn!("cannot remove {}: {e}", pty.link.display());
        }
    }
}

/// The I/O loop: `spin` is the busy-wait window before a due byte and after a reply
/// (`--spin-us`).
fn serve(
    emulator: &mut Emulator,
    ptys: &mut [Pty],
    latency: Duration,
    spin: Duration,
    stop: &AtomicBool,
    paths: &[PathBuf],
) -> Result<()> {
    let start = Instant::now();
    let names: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
    {
        let mut stdout = std::io::stdout().lock();
        writeln!(stdout, "ready {}", names.join(","))?;
        stdout.flush()?;
    }
    let mut buf = [0u8; 512];
    // Until when to keep polling without sleeping for the next request.
    let mut listen_until = start;
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        let next_send = ptys
            .iter()
            .filter_map(|p| p.outgoing.front().map(|(t, _)| start + t))
            .min();
        let wait = match next_send {
            // Sleep to the start of the spin window, then poll without sleeping.
            Some(t) => t
                .saturating_duration_since(now)
                .saturating_sub(spin)
                .min(POLL_PERIOD),
            None if now < listen_until => Duration::ZERO,
            None => POLL_PERIOD,
        };
        let mut fds: Vec<PollFd<'_>> = ptys
            .iter()
            .map(|p| PollFd::new(p.master.as_fd(), PollFlags::POLLIN))
            .collect();
        // ppoll, not poll: poll's whole milliseconds would round a reply byte's wait of a
        // fraction of one down to 0 and spin, starving the kernel's tty work on this core.
        match ppoll(&mut fds, Some(TimeSpec::from_duration(wait)), None) {
            Ok(_) | Err(Errno::EINTR) => {}
            Err(e) => return Err(e).context("poll"),
        }
        let readable: Vec<bool> = fds
            .iter()
            .map(|fd| fd.revents().is_some_and(|r| r.contains(PollFlags::POLLIN)))
            .collect();
        drop(fds);
        for (link, pty) in ptys.iter_mut().enumerate() {
            if readable[link] {
                loop {
                    match nix::unistd::read(&pty.master, &mut buf) {
                        Ok(0) | Err(Errno::EAGAIN) | Err(Errno::EIO) => break,
                        Ok(n) => {
                            // A pty hands the bytes over at once, however the client split
                            // its writes; on a UART each lands a byte time after the one
                            // before it, and only the last byte of a request lets the
                            // controller act and answer.
                            let read_at = start.elapsed();
                            for &byte in &buf[..n] {
                                let landed = pty.incoming.land(read_at);
                                if let Some(reply) = emulator.feed_byte(link, byte, landed)? {
                                    pty.outgoing.send(&reply, landed, latency);
                                }
                            }
                        }
                        Err(Errno::EINTR) => continue,
                        Err(e) => return Err(e).context("read pty"),
                    }
                }
            }
            let was_sending = !pty.outgoing.is_empty();
            send_due(pty, start)?;
            if was_sending && pty.outgoing.is_empty() && !spin.is_zero() {
                listen_until = Instant::now() + spin;
            }
        }
        emulator.advance_to(start.elapsed());
        emulator.flush_trace()?;
    }
    Ok(())
}

/// Writes every queued byte that is due, in as few writes as possible.
fn send_due(pty: &mut Pty, start: Instant) -> Result<()> {
    let now = start.elapsed();
    let mut chunk = Vec::new();
    while let Some((t, byte)) = pty.outgoing.front() {
        if t > now {
            break;
        }
        chunk.push(byte);
        pty.outgoing.pop_front();
    }
    let mut rest = chunk.as_slice();
    while !rest.is_empty() {
        match nix::unistd::write(&pty.master, rest) {
            Ok(n) => rest = &rest[n..],
            Err(Errno::EAGAIN) | Err(Errno::EINTR) => {
                std::thread::sleep(Duration::from_micros(100))
            }
            Err(e) => return Err(e).context("write pty"),
        }
    }
    Ok(())
}
