//! Command lines parsed with one-line usage errors.

use std::process::ExitCode;

use clap::error::ErrorKind;
use clap::Parser;

/// Exit status of a usage error (clap's own).
pub const EXIT_USAGE: u8 = 2;

/// The first line of a usage error's message, without clap's `error: ` prefix.
pub fn usage_line(error: &clap::Error) -> String {
    let rendered = error.render().to_string();
    let first = rendered.lines().next().unwrap_or_default();
    let text = first.strip_prefix("error: ").unwrap_or(first);
    crate::report::printable(text, crate::report::MAX_LINE_CHARS)
}

/// Parses the command line; `--help` and `--version` print as clap prints them and exit 0,
/// and a usage error prints one line `BIN: usage: ... (see 'BIN --help')` and exits 2.
pub fn parse_or_exit<P: Parser>(bin: &str) -> Result<P, ExitCode> {
    match P::try_parse() {
        Ok(parsed) => Ok(parsed),
        Err(e) => Err(report(bin, &e)),
    }
}

/// Reports a clap error as [`parse_or_exit`] does, returning the exit status.
pub fn report(bin: &str, error: &clap::Error) -> ExitCode {
    match error.kind() {
        ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => {
            // Help and version go to stdout; a closed stdout has nothing left to tell.
            let _ = error.print();
            ExitCode::SUCCESS
        }
        ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            let _ = error.print();
            ExitCode::from(EXIT_USAGE)
        }
        _ => {
            eprintln!("{bin}: usage: {} (see '{bin} --help')", usage_line(error));
            ExitCode::from(EXIT_USAGE)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Parser)]
    #[command(name = "tool")]
    struct Args {
        /// A count.
        #[arg(long)]
        count: u8,
    }

    #[test]
    fn a_usage_error_is_one_line_without_clap_s_prefix() {
        let e = Args::try_parse_from(["tool", "--count", "300"]).unwrap_err();
        let line = usage_line(&e);
        assert!(!line.contains('\n'), "{line:?}");
        assert!(!line.starts_with("error"), "{line:?}");
        assert!(line.contains("300"), "{line:?}");
        assert!(line.contains("--count"), "{line:?}");
    }

    #[test]
    fn an_unknown_flag_is_named() {
        let e = Args::try_parse_from(["tool", "--count", "3", "--bogus"]).unwrap_err();
        assert!(usage_line(&e).contains("--bogus"), "{}", usage_line(&e));
        assert_eq!(report("tool", &e), ExitCode::from(EXIT_USAGE));
    }
}
