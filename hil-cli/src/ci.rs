//! Whether this process runs under CI, by one rule for every test that must not skip there.

/// Whether `CI` names a CI run: set, and not empty, `0` or `false` (any case).
pub fn in_ci() -> bool {
    is_ci_value(std::env::var("CI").ok().as_deref())
}

/// [`in_ci`]'s rule on a value of `CI` (`None`: unset).
pub fn is_ci_value(value: Option<&str>) -> bool {
    match value.map(str::trim) {
        None | Some("") | Some("0") => false,
        Some(v) => !v.eq_ignore_ascii_case("false"),
    }
}

/// Whether `python3` with the vendor's Basicmicro library (tests/vendor) is there for a test
/// that drives it; `false`, with a message, when it is missing outside CI (the test skips).
///
/// # Panics
///
/// Under CI when it is missing: CI installs it from tests/vendor/requirements.txt.
pub fn vendor_python_or_skip() -> bool {
    let present = std::process::Command::new("python3")
        .args(["-c", "import basicmicro, serial"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !present {
        assert!(
            !in_ci(),
            "CI must install tests/vendor/requirements.txt (python3 -m pip install -r ...)"
        );
        eprintln!("skipped: python3 with basicmicro is not installed (see tests/vendor)");
    }
    present
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_means_ci_unless_it_says_no() {
        for yes in ["true", "1", "TRUE", "yes", "woodpecker"] {
            assert!(is_ci_value(Some(yes)), "{yes}");
        }
        for no in [
            None,
            Some(""),
            Some(" "),
            Some("0"),
            Some("false"),
            Some("False"),
        ] {
            assert!(!is_ci_value(no), "{no:?}");
        }
    }
}
