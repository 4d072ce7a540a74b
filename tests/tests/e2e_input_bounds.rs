//! Input no platform can act on, through the real binaries against the emulator: `follow`
//! motion limits the legs cannot meet, a datagram whose yaw is 1e308, a trajectory below the
//! base and `fk` of a leg 1000 mm long are each refused (the first three before any motion);
//! and `follow --listen` takes a bare port as `--dashboard` does.

use std::net::UdpSocket;
use std::time::Duration;

use platform_ctl::follow::{PrintedStream, Rejection};
use platform_ctl::Config;
use stewart_hil_tests::stream::listening_addr;
use stewart_hil_tests::trace::{self, drives_motor};
use stewart_hil_tests::{as_strs, PlatformCtl, Rig};

/// Longest a refused command may take.
const REFUSED_LIMIT: Duration = Duration::from_secs(20);
/// Longest a short follow may take from start to exit.
const RUN_LIMIT: Duration = Duration::from_secs(60);

#[test]
fn follow_refuses_every_motion_limit_the_legs_cannot_meet_before_opening_the_port() {
    let rig = Rig::new("bounds-limits", &[]).expect("rig");
    let emulator = rig.emulator(&[]).expect("emulator ready");
    let cases: [(&[&str], &str); 9] = [
        (
            &[
                "--max-speed",
                "1e308",
                "--max-accel",
                "1e308",
                "--max-jerk",
                "1e308",
            ],
            "--max-speed 1e308",
        ),
        (&["--max-accel", "1e308"], "--max-accel 1e308"),
        (&["--max-jerk", "1e308"], "--max-jerk 1e308"),
        (&["--max-jerk", "1e-300"], "--max-jerk 1e-300"),
        (&["--max-speed", "1e-300"], "--max-speed 1e-300"),
        (&["--max-speed", "1e6"], "--max-speed 1000000"),
        (&["--max-accel", "1e9"], "--max-accel 1e9"),
        (&["--max-jerk", "1e12"], "--max-jerk 1e12"),
        (&["--max-speed", "0.5"], "--max-speed 0.5"),
    ];
    for (flags, named) in cases {
        let mut args = rig.follow_args(&emulator.port(), "5");
        args.extend(flags.iter().map(|f| (*f).to_owned()));
        let done =
            PlatformCtl::run(rig.scratch.dir(), &as_strs(&args), REFUSED_LIMIT).expect("ends");
        done.assert_refused(&[named, "is outside the 1 to ", "the legs can do"]);
        assert!(!done.stdout.contains("listening"), "{}", done.output());
    }
    emulator.terminate().expect("emulator stops");
    let sent = trace::requests(&rig.trace().expect("trace")).expect("requests decode");
    assert!(
        sent.is_empty(),
        "refused before the port was opened: {sent:?}"
    );
    assert!(!sent.iter().any(|s| drives_motor(&s.request)));
}

#[test]
fn a_yaw_of_1e308_is_rejected_as_out_of_range_and_the_platform_holds_home() {
    let rig = Rig::new(
        "bounds-yaw",
        &[("serial_timeout_ms = 300", "serial_timeout_ms = 1000")],
    )
    .expect("rig");
    let config = Config::load(&rig.config).expect("config");
    let geometry = config.geometry().expect("geometry");
    let home = geometry.home_pose();
    let home_lengths = geometry.leg_lengths(&home);
    let emulator = rig.emulator(&[]).expect("emulator ready");
    // Clamped, not dropped: a clamp is what used to turn the yaw into an arbitrary one.
    let mut args = rig.follow_args(&emulator.port(), "3");
    let policy = args.iter().position(|a| a == "drop").expect("policy");
    args[policy] = "clamp".to_owned();
    let ctl = PlatformCtl::spawn(rig.scratch.dir(), &as_strs(&args)).expect("follow");
    let addr = listening_addr(&rig.scratch.path("ctl.stdout"), RUN_LIMIT).expect("listening");
    let socket = UdpSocket::bind("127.0.0.1:0").expect("socket");
    let datagrams: [&[u8]; 3] = [
        b"0,0,0,0,0,1e308",
        br#"{"yaw": 1e308}"#,
        b"0,0,0,-1e308,0,0",
    ];
    let mut sent = 0_u64;
    for k in 0..60 {
        socket
            .send_to(datagrams[k % datagrams.len()], &addr)
            .expect("send");
        sent += 1;
        std::thread::sleep(Duration::from_millis(20));
    }
    let done = ctl.wait(RUN_LIMIT).expect("follow ends");
    emulator.kill().expect("emulator stops");
    let out = done.output();
    assert_eq!(done.code(), Some(0), "{out}");
    let stream = PrintedStream::parse(&done.stdout).expect("the stream line");
    assert_eq!(stream.received, sent, "{out}");
    assert_eq!(stream.accepted, 0, "{out}");
    assert_eq!(stream.clamped, 0, "{out}");
    let mut expected = [0; Rejection::ALL.len()];
    expected[Rejection::OutOfRange.index()] = sent;
    assert_eq!(stream.rejected, expected, "{out}");
    assert!(out.contains("out of range 60"), "{out}");
    assert!(out.contains("targets taken 0"), "{out}");

    // Never a setpoint away from home, and the plate stayed there.
    let rows = rig.rows().expect("telemetry");
    assert!(rows.len() > 100, "{} cycles", rows.len());
    for r in &rows {
        for (leg, (setpoint, at_home)) in r.setpoint_mm.iter().zip(&home_lengths).enumerate() {
            assert!(
                (setpoint - at_home).abs() < 1e-6,
                "cycle {}: leg {} setpoint {setpoint} mm, home {at_home} mm",
                r.cycle,
                leg + 1
            );
        }
        if let Some(p) = r.pose {
            assert!((p.z - home.z).abs() < 0.5, "cycle {}: z {}", r.cycle, p.z);
            assert!(
                p.yaw.abs() < 0.2_f64.to_radians(),
                "cycle {}: yaw {}",
                r.cycle,
                p.yaw
            );
        }
    }
}

#[test]
fn a_trajectory_below_the_base_is_refused_naming_the_line_before_any_motion() {
    let rig = Rig::new("bounds-below", &[]).expect("rig");
    let csv = rig.scratch.path("below.csv");
    // The plate mirrored through the base plane: its legs have home's lengths.
    std::fs::write(
        &csv,
        "t,x,y,z,roll,pitch,yaw\n0,0,0,-350,0,0,0\n2,0,0,-350,0,0,0\n",
    )
    .expect("write trajectory");
    let emulator = rig.emulator(&[]).expect("emulator ready");
    let mut args = rig.run_args(&emulator.port(), "dz=0", "2");
    let step = args.iter().position(|a| a == "--step").expect("--step");
    args[step] = "--trajectory".to_owned();
    args[step + 1] = csv.display().to_string();
    let done = PlatformCtl::run(rig.scratch.dir(), &as_strs(&args), REFUSED_LIMIT).expect("ends");
    emulator.terminate().expect("emulator stops");
    done.assert_refused(&["line 2", "z -350 mm", "below the base"]);
    let sent = trace::requests(&rig.trace().expect("trace")).expect("requests decode");
    assert!(
        sent.is_empty(),
        "refused before the port was opened: {sent:?}"
    );
}

#[test]
fn fk_of_a_leg_1000_mm_long_is_refused_naming_the_leg_and_its_range() {
    let rig = Rig::new("bounds-fk", &[]).expect("rig");
    let config = rig.config.display().to_string();
    let legs = "1000,396.3,396.3,396.3,396.3,396.3";
    let done = PlatformCtl::run(
        rig.scratch.dir(),
        &["fk", "--config", &config, "--legs", legs],
        REFUSED_LIMIT,
    )
    .expect("fk ends");
    done.assert_refused(&["leg 1 length 1000 mm", "range 300 to 500 mm"]);
    assert!(done.stdout.is_empty(), "no pose: {}", done.output());
}

#[test]
fn follow_listens_on_a_bare_port_on_loopback_and_follows_what_arrives_there() {
    let rig = Rig::new("bounds-listen", &[]).expect("rig");
    // A port free a moment ago; the follower binds it again at once.
    let port = UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("a free port")
        .port();
    let emulator = rig.emulator(&[]).expect("emulator ready");
    let mut args = rig.follow_args(&emulator.port(), "2");
    let listen = args.iter().position(|a| a == "--listen").expect("--listen");
    args[listen + 1] = port.to_string();
    let ctl = PlatformCtl::spawn(rig.scratch.dir(), &as_strs(&args)).expect("follow");
    let addr = listening_addr(&rig.scratch.path("ctl.stdout"), RUN_LIMIT).expect("listening");
    assert_eq!(addr, format!("127.0.0.1:{port}"));
    let socket = UdpSocket::bind("127.0.0.1:0").expect("socket");
    for _ in 0..20 {
        socket.send_to(b"0,0,2,0,0,0", &addr).expect("send");
        std::thread::sleep(Duration::from_millis(20));
    }
    let done = ctl.wait(RUN_LIMIT).expect("follow ends");
    emulator.kill().expect("emulator stops");
    assert_eq!(done.code(), Some(0), "{}", done.output());
    let stream = PrintedStream::parse(&done.stdout).expect("the stream line");
    assert_eq!(
        (stream.received, stream.accepted),
        (20, 20),
        "{}",
        done.output()
    );
}
