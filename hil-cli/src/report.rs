//! One-line reports of an error and its causes, for the workspace's binaries.

use std::error::Error as StdError;

/// Longest report [`one_line`] gives, in characters: an echoed value longer than a screen
/// line or two tells a reader nothing more.
pub const MAX_LINE_CHARS: usize = 400;

/// The error's message followed by each cause whose text the message does not already carry,
/// as one printable line of at most [`MAX_LINE_CHARS`] characters ([`printable`]).
///
/// Our error types put their cause into their own message and also return it as `source()`,
/// so a plain chain printer would say everything twice.
pub fn one_line(error: &(dyn StdError + 'static)) -> String {
    let mut out = error.to_string();
    let mut cause = error.source();
    while let Some(e) = cause {
        let text = e.to_string();
        if !out.contains(&text) {
            out.push_str(": ");
            out.push_str(&text);
        }
        cause = e.source();
    }
    printable(&out, MAX_LINE_CHARS)
}

/// `text` as one line a terminal shows as it is: control characters (newlines, NUL, escape
/// sequences) written as Rust escapes, and a text longer than `max_chars` cut in the middle,
/// keeping its start and end, with the number of characters left out.
///
/// Error messages echo input (a config value, a CSV header, a datagram): an echoed newline
/// would forge a second report line, and a 10 MB value would make a 10 MB line.
pub fn printable(text: &str, max_chars: usize) -> String {
    let escaped: String = text
        .chars()
        .flat_map(|c| {
            let keep = !c.is_control();
            let one = keep.then_some(c).into_iter();
            let esc = (!keep).then(|| c.escape_default()).into_iter().flatten();
            one.chain(esc)
        })
        .collect();
    let total = escaped.chars().count();
    if total <= max_chars {
        return escaped;
    }
    let marker_room = 40.min(max_chars);
    let keep = max_chars - marker_room;
    let head = keep * 3 / 4;
    let tail = keep - head;
    let left_out = total - head - tail;
    let start: String = escaped.chars().take(head).collect();
    let end: String = escaped.chars().skip(total - tail).collect();
    format!("{start} [... {left_out} characters ...] {end}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fmt;

    #[derive(Debug)]
    struct Wrap(&'static str, Option<Box<dyn StdError + 'static>>);

    impl fmt::Display for Wrap {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            f.write_str(self.0)
        }
    }

    impl StdError for Wrap {
        fn source(&self) -> Option<&(dyn StdError + 'static)> {
            self.1.as_deref()
        }
    }

    #[test]
    fn a_cause_already_in_the_message_is_not_repeated() {
        let inner = Wrap("port gone", None);
        let outer = Wrap("read failed: port gone", Some(Box::new(inner)));
        assert_eq!(one_line(&outer), "read failed: port gone");
    }

    #[test]
    fn control_characters_are_escaped_so_the_report_stays_one_line() {
        let e = Wrap("header `a\nplatform-ctl: forged` has \0 and \x1b[2J", None);
        let line = one_line(&e);
        assert_eq!(
            line,
            "header `a\\nplatform-ctl: forged` has \\u{0} and \\u{1b}[2J"
        );
        assert!(!line.chars().any(char::is_control), "{line:?}");
    }

    #[test]
    fn a_long_report_is_cut_in_the_middle_saying_how_much_was_left_out() {
        let long = format!("value `{}` is not a number", "9".repeat(10_000_000));
        let line = printable(&long, MAX_LINE_CHARS);
        assert!(
            line.chars().count() <= MAX_LINE_CHARS + 10,
            "{}",
            line.len()
        );
        assert!(line.starts_with("value `999"), "{line}");
        assert!(line.ends_with("999` is not a number"), "{line}");
        let left_out = long.len() - (MAX_LINE_CHARS - 40);
        assert!(
            line.contains(&format!("[... {left_out} characters ...]")),
            "{line}"
        );
    }

    #[test]
    fn a_short_printable_text_is_left_as_it_is() {
        assert_eq!(printable("port gone: ±12 V", 16), "port gone: ±12 V");
        let cut = printable(&format!("{}{}", "a".repeat(50), "z".repeat(50)), 60);
        assert_eq!(
            cut,
            format!(
                "{} [... 80 characters ...] {}",
                "a".repeat(15),
                "z".repeat(5)
            )
        );
    }

    #[test]
    fn a_cause_missing_from_the_message_is_appended() {
        let inner = Wrap("port gone", None);
        let middle = Wrap("read failed", Some(Box::new(inner)));
        let outer = Wrap("cycle 12", Some(Box::new(middle)));
        assert_eq!(one_line(&outer), "cycle 12: read failed: port gone");
    }
}
