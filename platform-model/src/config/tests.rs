//! Tests of loading and validating the shipped config and its edited variants.

use super::*;
use crate::pose::LEGS;

const SHIPPED: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/platform.toml");

fn shipped_text() -> String {
    std::fs::read_to_string(SHIPPED).unwrap()
}

/// The shipped config with `from` replaced by `to` (which must occur exactly once).
fn edited(from: &str, to: &str) -> String {
    let text = shipped_text();
    assert_eq!(
        text.matches(from).count(),
        1,
        "`{from}` must occur once in the shipped config"
    );
    text.replacen(from, to, 1)
}

fn invalid_key(text: &str) -> (String, String) {
    let err = Config::from_toml_str(text).unwrap_err();
    assert_eq!(err.kind(), ConfigErrorKind::Invalid, "{err}");
    (err.key().unwrap().to_owned(), err.to_string())
}

#[test]
fn shipped_config_loads() {
    let config = Config::load(SHIPPED).unwrap();
    assert_eq!(config.controllers.len(), 3);
    assert_eq!(config.geometry.base_radius_mm, 300.0);
    assert_eq!(config.link.baud, 115_200);
    assert_eq!(config.safety.serial_timeout_ms, 300);
    assert!(config.control.dead_zone_compensation);
    let d = config.dimensions();
    assert!((d.base_half_angle_rad - 15f64.to_radians()).abs() < 1e-15);
}

#[test]
fn home_stroke_is_every_legs_stroke_at_the_home_pose_and_follows_the_geometry() {
    // The emulator powers up here; it is derived, so a new geometry moves it too.
    let config = Config::load(SHIPPED).unwrap();
    let geometry = config.geometry().unwrap();
    let strokes = geometry.strokes(&geometry.home_pose()).unwrap();
    let home = config.home_stroke_mm().unwrap();
    // 396.305076 mm joint to joint (hand-computed in the kinematics tests) less 300 retracted.
    assert!((home - 96.305076).abs() < 1e-6, "{home}");
    for (k, s) in strokes.iter().enumerate() {
        assert!((s - home).abs() < 1e-9, "leg {}: {s} vs {home}", k + 1);
    }
    let higher =
        Config::from_toml_str(&edited("home_height_mm = 350.0", "home_height_mm = 360.0")).unwrap();
    // The legs lean: 10 mm of height lengthens each by z/L · 10 ≈ 8.8 mm.
    assert!((higher.home_stroke_mm().unwrap() - home - 8.8).abs() < 0.1);
}

#[test]
fn shipped_legs_follow_the_default_channel_map() {
    // docs/architecture.md, units and conventions: leg i is on 0x80 + (i − 1)/2, M1 for odd i and M2 for even i.
    let config = Config::load(SHIPPED).unwrap();
    for leg in 1..=LEGS {
        let lc = config.leg_channel(leg).unwrap();
        assert_eq!(lc.address, 0x80 + ((leg - 1) / 2) as u8);
        assert_eq!(
            lc.channel,
            if leg % 2 == 1 {
                Channel::M1
            } else {
                Channel::M2
            }
        );
        assert_eq!(config.leg_of(lc.address, lc.channel), Some(leg));
        assert_eq!(
            config.leg_on_port("/dev/ttyACM0", lc.address, lc.channel),
            Some(leg)
        );
    }
    assert_eq!(config.leg_channel(7), None);
    assert_eq!(config.leg_of(0x83, Channel::M1), None);
}

#[test]
fn calibration_comes_from_the_actuator_section() {
    let c = Config::load(SHIPPED).unwrap().calibration();
    assert_eq!(c, Calibration::new(0.000813, 7.8485));
}

#[test]
fn missing_file_is_an_io_error_naming_the_path() {
    let err = Config::load("/nonexistent/platform.toml").unwrap_err();
    assert_eq!(err.kind(), ConfigErrorKind::Io);
    assert!(err.to_string().contains("/nonexistent/platform.toml"));
}

/// The message of the parse error `text` gives, which must be one.
fn parse_error(text: &str) -> String {
    let err = Config::from_toml_str(text).unwrap_err();
    assert_eq!(err.kind(), ConfigErrorKind::Parse, "{err}");
    err.to_string()
}

/// The error of loading `text` from a scratch file `name`, and the file's path (removed again).
fn load_error(name: &str, text: &str) -> (ConfigError, std::path::PathBuf) {
    let path = std::env::temp_dir().join(format!("{name}-{}.toml", std::process::id()));
    std::fs::write(&path, text).unwrap();
    let err = Config::load(&path).unwrap_err();
    std::fs::remove_file(&path).unwrap();
    (err, path)
}

/// The 1-based number of the first line of `text` that starts with `start`.
fn line_of(text: &str, start: &str) -> usize {
    text.lines().position(|l| l.starts_with(start)).unwrap() + 1
}

#[test]
fn typo_in_a_known_section_is_a_parse_error_naming_the_key_and_line() {
    let text = edited("base_radius_mm = 300.0", "bse_radius_mm = 300.0");
    let msg = parse_error(&text);
    let line = line_of(&text, "bse_radius_mm");
    // One line, no snippet: where (line, column, key) and toml's message.
    assert!(!msg.contains('\n'), "{msg}");
    assert!(
        msg.starts_with(&format!("line {line}, column 1: geometry.bse_radius_mm: ")),
        "{msg}"
    );
    assert!(msg.contains("unknown field `bse_radius_mm`"), "{msg}");
}

#[test]
fn wrong_type_is_a_one_line_parse_error_naming_the_file_line_and_key() {
    let text = edited("baud = 115200", "baud = \"fast\"");
    let (err, path) = load_error("wrong-type", &text);
    assert_eq!(err.kind(), ConfigErrorKind::Parse);
    let msg = err.to_string();
    assert_eq!(msg.lines().count(), 1, "{msg}");
    let line = line_of(&text, "baud");
    let place = format!("{}: line {line}, column 8: link.baud: ", path.display());
    assert!(msg.starts_with(&place), "{msg}");
}

#[test]
fn missing_or_unknown_sections_are_parse_errors_naming_them() {
    let text = shipped_text();
    let without_safety = &text[..text.find("[safety]").unwrap()];
    let with_scenario = format!("{text}\n[scenario]\nname = \"x\"\n");
    for (text, section) in [(without_safety, "safety"), (&with_scenario, "scenario")] {
        let msg = parse_error(text);
        assert!(msg.contains(section), "{msg}");
    }
}

#[test]
fn invalid_value_in_a_file_names_the_file_and_the_key() {
    let text = edited("base_radius_mm = 300.0", "base_radius_mm = -1.0");
    let (err, path) = load_error("platform-ctl-config", &text);
    let msg = err.to_string();
    assert!(
        msg.starts_with(&format!("{}: geometry.base_radius_mm", path.display())),
        "{msg}"
    );
}

/// What a rejection's message must say beyond naming the key.
enum Says {
    /// The whole message.
    Exactly(&'static str),
    /// A part of it.
    Contains(&'static str),
}

/// Edits the validation refuses: (shipped line, edited line, key the error names). One case
/// a line, so the table reads as one.
#[rustfmt::skip]
const REJECTED: &[(&str, &str, &str)] = &[
    ("platform_radius_mm = 150.0", "platform_radius_mm = -5.0", "geometry.platform_radius_mm"),
    ("base_half_angle_deg = 15.0", "base_half_angle_deg = 30.0", "geometry.base_half_angle_deg"),
    ("platform_half_angle_deg = 15.0", "platform_half_angle_deg = 0.0", "geometry.platform_half_angle_deg"),
    ("home_height_mm = 350.0", "home_height_mm = 0.0", "geometry.home_height_mm"),
    ("retracted_length_mm = 300.0", "retracted_length_mm = 0.0", "actuator.retracted_length_mm"),
    ("stroke_mm = 200.0", "stroke_mm = -1.0", "actuator.stroke_mm"),
    ("mm_per_count = 0.000813", "mm_per_count = 0.0", "actuator.mm_per_count"),
    ("offset_mm = 7.8485", "offset_mm = nan", "actuator.offset_mm"),
    ("supply_v = 12.0", "supply_v = 0.0", "actuator.supply_v"),
    // Dead-zone edges on the wrong side of zero, or beyond the supply.
    ("dead_zone_low_v = -1.365", "dead_zone_low_v = 0.5", "actuator.dead_zone_low_v"),
    ("dead_zone_high_v = 1.9353", "dead_zone_high_v = -0.1", "actuator.dead_zone_high_v"),
    ("dead_zone_high_v = 1.9353", "dead_zone_high_v = 12.0", "actuator.dead_zone_high_v"),
    // The same leg twice on one controller.
    ("m2_leg = 6", "m2_leg = 5", "controllers[2].m2_leg"),
    ("address = 0x81\nport = \"/dev/ttyACM0\"", "address = 0x81\nport = \"\"", "controllers[1].port"),
    ("baud = 115200", "baud = 0", "link.baud"),
    ("timeout_ms = 20", "timeout_ms = 0", "link.timeout_ms"),
    ("timeout_ms = 20", "timeout_ms = 1001", "link.timeout_ms"),
    // 2 attempts of 80 ms outlast the 150 ms command-gap limit.
    ("timeout_ms = 20", "timeout_ms = 80", "link.timeout_ms"),
    ("retries = 1 ", "retries = 11 ", "link.retries"),
    ("retries = 1 ", "retries = 4294967295 ", "link.retries"),
    ("rate_hz = 100.0", "rate_hz = 0.0", "control.rate_hz"),
    ("kp = 2.0", "kp = -2.0", "control.kp"),
    ("ki = 0.5", "ki = -0.5", "control.ki"),
    ("kd = 0.05", "kd = -0.05", "control.kd"),
    ("derivative_filter_s = 0.01", "derivative_filter_s = -0.01", "control.derivative_filter_s"),
    ("integral_limit_v = 3.0", "integral_limit_v = inf", "control.integral_limit_v"),
    ("late_reserve_ms = 10.0", "late_reserve_ms = -1.0", "control.late_reserve_ms"),
    ("max_failed_cycles = 3", "max_failed_cycles = 0", "safety.max_failed_cycles"),
    ("max_missed_deadlines = 10", "max_missed_deadlines = 0", "safety.max_missed_deadlines"),
    // Cmd 14 takes 100 ms units up to 255.
    ("serial_timeout_ms = 300", "serial_timeout_ms = 0", "safety.serial_timeout_ms"),
    ("serial_timeout_ms = 300", "serial_timeout_ms = 250", "safety.serial_timeout_ms"),
    ("serial_timeout_ms = 300", "serial_timeout_ms = 25600", "safety.serial_timeout_ms"),
    ("\na = 12.79", "\na = 0.0", "plant.a"),
    ("\nomega = 79.96249", "\nomega = -1.0", "plant.omega"),
    ("\nk1 = 0.04879575", "\nk1 = -0.1", "plant.k1"),
    ("\nk2 = 74.75", "\nk2 = nan", "plant.k2"),
    ("base_radius_mm = 300.0", "base_radius_mm = 0.0", "geometry.base_radius_mm"),
    ("home_height_mm = 350.0", "home_height_mm = 600.0", "geometry.home_height_mm"),
    ("m2_leg = 4", "m2_leg = 7", "controllers[1].m2_leg"),
    ("m1_leg = 3", "m1_leg = 2", "controllers[1].m1_leg"),
    ("address = 0x82", "address = 0x90", "controllers[2].address"),
    ("address = 0x81", "address = 0x80", "controllers[1].address"),
    ("rate_hz = 100.0", "rate_hz = 2.0", "safety.serial_timeout_ms"),
];

/// What the message says for some of [`REJECTED`]'s edited lines.
#[rustfmt::skip]
const MESSAGES: &[(&str, Says)] = &[
    ("base_radius_mm = 0.0", Says::Exactly("geometry.base_radius_mm: must be > 0 (got 0)")),
    ("home_height_mm = 600.0", Says::Contains("leg 1 needs stroke")),
    ("m2_leg = 7", Says::Exactly("controllers[1].m2_leg: leg 7 out of 1..=6")),
    ("m1_leg = 2", Says::Contains("leg 2 already driven by controllers[0].m2_leg")),
    ("address = 0x90", Says::Contains("0x90 outside 0x80..=0x87")),
    ("address = 0x80", Says::Contains("already used by controllers[0]")),
    ("rate_hz = 2.0", Says::Contains("control period (500.0 ms)")),
];

#[test]
fn each_invalid_value_is_rejected_naming_its_key() {
    for &(from, to, want_key) in REJECTED {
        let (key, msg) = invalid_key(&edited(from, to));
        assert_eq!(key, want_key, "{to}");
        match MESSAGES
            .iter()
            .find(|(edit, _)| *edit == to)
            .map(|(_, says)| says)
        {
            None => {}
            Some(Says::Exactly(want)) => assert_eq!(msg, *want),
            Some(Says::Contains(part)) => assert!(msg.contains(part), "{msg}"),
        }
    }
}

/// The shipped config with its controller tables from `cut` up to `[link]` replaced by `head`
/// in front.
fn without_controllers_from(cut: usize, head: &str) -> String {
    let text = shipped_text();
    let link = text.find("[link]").unwrap();
    format!("{head}{}{}", &text[..cut], &text[link..])
}

#[test]
fn leg_driven_by_no_controller_is_rejected() {
    let third = shipped_text().rfind("[[controllers]]").unwrap();
    let (key, msg) = invalid_key(&without_controllers_from(third, ""));
    assert_eq!(key, "controllers");
    assert!(msg.contains("leg 5 is driven by no controller"), "{msg}");
}

#[test]
fn empty_controller_list_is_rejected() {
    let first = shipped_text().find("[[controllers]]").unwrap();
    // A top-level key must come before the first table header.
    let (key, _) = invalid_key(&without_controllers_from(first, "controllers = []\n"));
    assert_eq!(key, "controllers");
}

#[test]
fn same_address_on_different_ports_is_accepted() {
    let text = edited(
        "address = 0x81\nport = \"/dev/ttyACM0\"",
        "address = 0x80\nport = \"/dev/ttyACM1\"",
    );
    let config = Config::from_toml_str(&text).unwrap();
    assert_eq!(
        config.leg_on_port("/dev/ttyACM1", 0x80, Channel::M2),
        Some(4)
    );
    assert_eq!(
        config.leg_on_port("/dev/ttyACM0", 0x80, Channel::M2),
        Some(2)
    );
}

#[test]
fn serial_timeout_of_255_units_fits_cmd_14() {
    assert!(Config::from_toml_str(&edited(
        "serial_timeout_ms = 300",
        "serial_timeout_ms = 25500"
    ))
    .is_ok());
}

/// The shipped config without its `[plant]` section.
fn without_plant() -> String {
    let text = shipped_text();
    let start = text.find("[plant]").unwrap();
    let end = text.find("[[controllers]]").unwrap();
    format!("{}{}", &text[..start], &text[end..])
}

#[test]
fn the_model_comes_from_plant_beside_the_emulators_keys() {
    // [plant] also holds substep_us and the current-estimate constants, which are the emulator's.
    let text = edited("\na = 12.79", "\na = 10.5");
    let config = Config::from_toml_str(&text).unwrap();
    assert_eq!(config.model_source(), ModelSource::PlantSection);
    let m = config.actuator_model();
    assert_eq!(
        (m.a, m.k2, m.k1, m.omega),
        (10.5, 74.75, 0.04879575, 79.96249)
    );
}

#[test]
fn without_a_plant_section_the_model_falls_back_to_eq_16_and_says_so() {
    let config = Config::from_toml_str(&without_plant()).unwrap();
    assert_eq!(config.plant, None);
    assert_eq!(config.model_source(), ModelSource::PaperFallback);
    assert_eq!(config.actuator_model(), ActuatorModel::paper());
    assert!(config
        .model_source()
        .to_string()
        .contains("no [plant] section"));
}

#[test]
fn a_malformed_plant_value_is_an_error_naming_its_key() {
    let msg = parse_error(&edited("\nk2 = 74.75", "\nk2 = \"fast\""));
    assert!(msg.contains("k2"), "{msg}");
    let msg = parse_error(&edited("\nk1 = 0.04879575", "\n"));
    assert!(msg.contains("k1"), "a missing key is named: {msg}");
}

#[test]
fn one_port_serves_every_controller_and_a_list_gives_each_its_own() {
    let mut config = Config::from_toml_str(&shipped_text()).unwrap();
    config.set_ports("/dev/ttyA").unwrap();
    assert!(config.controllers.iter().all(|c| c.port == "/dev/ttyA"));
    config.set_ports("a, b ,c").unwrap();
    let ports: Vec<&str> = config.controllers.iter().map(|c| c.port.as_str()).collect();
    assert_eq!(ports, ["a", "b", "c"]);
}

#[test]
fn a_port_list_of_the_wrong_length_or_with_an_empty_entry_is_refused_untouched() {
    let mut config = Config::from_toml_str(&shipped_text()).unwrap();
    let before = config.clone();
    assert_eq!(
        config.set_ports("a,b"),
        Err(PortListError::Count {
            given: 2,
            controllers: 3
        })
    );
    assert_eq!(
        config.set_ports("a,,c"),
        Err(PortListError::EmptyEntry("a,,c".to_owned()))
    );
    assert_eq!(config, before);
}

#[test]
fn emulator_firmware_defaults_to_4_1_34_and_must_be_three_numbers() {
    let config = Config::from_toml_str(&shipped_text()).unwrap();
    assert_eq!(config.emulator.firmware, "4.1.34");
    assert_eq!(config.emulator.firmware_version(), Some((4, 1, 34)));
    let older = edited("[emulator]\n", "[emulator]\nfirmware = \"4.1.33\"\n");
    let config = Config::from_toml_str(&older).unwrap();
    assert_eq!(config.emulator.firmware_version(), Some((4, 1, 33)));
    for bad in [
        "4.1",
        "4.1.34.2",
        "v4.1.34",
        "4..34",
        "4.1.x",
        "4.1.70000",
        "",
    ] {
        let text = edited("[emulator]\n", &format!("[emulator]\nfirmware = {bad:?}\n"));
        let (key, msg) = invalid_key(&text);
        assert_eq!(key, "emulator.firmware", "{bad:?}");
        assert!(msg.contains("MAJOR.MINOR.PATCH"), "{msg}");
    }
}

#[test]
fn emulator_default_duty_accel_is_the_vendor_factory_value_and_must_be_positive() {
    let config = Config::from_toml_str(&shipped_text()).unwrap();
    assert_eq!(config.emulator.default_duty_accel, DEFAULT_DUTY_ACCEL);
    assert_eq!(DEFAULT_DUTY_ACCEL, 655_360);
    let slower = edited("default_duty_accel = 655360", "default_duty_accel = 32768");
    let config = Config::from_toml_str(&slower).unwrap();
    assert_eq!(config.emulator.default_duty_accel, 32_768);
    let (key, msg) = invalid_key(&edited(
        "default_duty_accel = 655360",
        "default_duty_accel = 0",
    ));
    assert_eq!(key, "emulator.default_duty_accel");
    assert!(msg.contains("> 0"), "{msg}");
}

/// The shipped config with `[link]`'s timeout and retries and the serial timeout set.
fn link_edited(timeout_ms: u64, retries: u32, serial_timeout_ms: u64) -> Result<Config, String> {
    let text = shipped_text()
        .replacen(
            "timeout_ms = 20 ",
            &format!("timeout_ms = {timeout_ms} "),
            1,
        )
        .replacen("retries = 1 ", &format!("retries = {retries} "), 1)
        .replacen(
            "serial_timeout_ms = 300",
            &format!("serial_timeout_ms = {serial_timeout_ms}"),
            1,
        );
    Config::from_toml_str(&text).map_err(|e| e.to_string())
}

#[test]
fn link_bounds_hold_at_their_edges() {
    // With the longest serial timeout (a 12 750 ms command gap) only the ranges bind.
    assert!(link_edited(1000, 0, 25_500).is_ok());
    let e = link_edited(1001, 0, 25_500).unwrap_err();
    assert!(
        e.contains("link.timeout_ms: 1001 must be in 1..=1000"),
        "{e}"
    );
    assert!(link_edited(1000, 10, 25_500).is_ok());
    let e = link_edited(1000, 11, 25_500).unwrap_err();
    assert!(e.contains("link.retries: 11 must be in 0..=10"), "{e}");
    // With the shipped 300 ms, (retries + 1) x timeout may reach the 150 ms gap, not pass it.
    assert!(link_edited(75, 1, 300).is_ok());
    let e = link_edited(76, 1, 300).unwrap_err();
    assert!(e.contains("(152 ms) outlasts the 150 ms"), "{e}");
    assert!(link_edited(150, 0, 300).is_ok());
}
