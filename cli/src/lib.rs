//! How every marq binary behaves at the command line: bad arguments as clap's multi-line error cut
//! to one line that says what is wrong and where to look, exit status 2 (help and version go to
//! stdout as clap renders them); and a closed output pipe ends the process quietly, as it ends
//! `cat` or `grep`, instead of a panic on the next `println!`.

use clap::error::ErrorKind;
use std::process::ExitCode;
use std::time::{SystemTime, UNIX_EPOCH};

/// Restore SIGPIPE's default action (Rust's runtime ignores it, so a write to a closed pipe fails
/// and `println!` panics with exit 101): `policy eval | head -1` then ends silently. Call first
/// thing in `main`.
pub fn quiet_on_closed_pipe() {
    // SAFETY: setting a signal's disposition to SIG_DFL before any thread exists is sound.
    #[cfg(unix)]
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// The one line for `e` from the binary `bin`: clap's first line, plus the next one when the
/// first ends in a colon ("…required arguments were not provided:" names them there).
pub fn one_line(e: &clap::Error, bin: &str) -> String {
    let rendered = e.to_string();
    let mut lines = rendered.lines().map(str::trim).filter(|l| !l.is_empty());
    let mut first = lines.next().unwrap_or("error: bad arguments").to_string();
    if first.ends_with(':') {
        if let Some(next) = lines.next() {
            first = format!("{first} {next}");
        }
    }
    format!("{first} (see `{bin} --help`)")
}

/// Print what clap's error `e` calls for and return the exit code: help and version on stdout
/// (success, or 2 for help shown because a subcommand was missing), anything else as
/// [`one_line`] on stderr with status 2.
pub fn exit(e: clap::Error, bin: &str) -> ExitCode {
    match e.kind() {
        ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => {
            print!("{e}");
            ExitCode::SUCCESS
        }
        ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            print!("{e}");
            ExitCode::from(2)
        }
        _ => {
            eprintln!("{}", one_line(&e, bin));
            ExitCode::from(2)
        }
    }
}

/// `YYYYMMDD-HHMMSS` in UTC for a Unix time (civil-from-days, no calendar crate needed).
pub fn utc_stamp(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

/// `YYYYMMDD-HHMMSS` in UTC, now: the stamp of a run directory (`runs/<command>-<stamp>/`) or log.
pub fn utc_stamp_now() -> String {
    utc_stamp(
        SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_secs()),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::{Arg, Command};

    #[test]
    fn utc_stamps_are_civil_time() {
        assert_eq!(utc_stamp(0), "19700101-000000");
        assert_eq!(utc_stamp(1_797_199_562), "20261213-220602");
        assert_eq!(utc_stamp(951_782_400), "20000229-000000", "a leap day");
    }

    fn cmd() -> Command {
        Command::new("demo")
            .arg(Arg::new("wind").long("wind").required(true))
            .arg(
                Arg::new("seed")
                    .long("seed")
                    .value_parser(clap::value_parser!(u64)),
            )
    }

    #[test]
    fn errors_fit_one_line_and_name_the_problem() {
        let e = cmd()
            .try_get_matches_from(["demo", "--wind", "1", "--seed", "x"])
            .unwrap_err();
        let line = one_line(&e, "demo");
        assert!(!line.contains('\n'), "{line}");
        assert!(line.contains("--seed") && line.contains("'x'"), "{line}");
        assert!(line.ends_with("(see `demo --help`)"), "{line}");
        // A missing required argument: clap names it on the line after the colon.
        let e = cmd().try_get_matches_from(["demo"]).unwrap_err();
        let line = one_line(&e, "demo");
        assert!(!line.contains('\n') && line.contains("--wind"), "{line}");
    }

    #[test]
    fn help_is_not_an_error() {
        let e = cmd().try_get_matches_from(["demo", "--help"]).unwrap_err();
        assert_eq!(exit(e, "demo"), ExitCode::SUCCESS);
        let e = cmd()
            .try_get_matches_from(["demo", "--wind", "1", "--bogus"])
            .unwrap_err();
        assert_eq!(exit(e, "demo"), ExitCode::from(2));
    }
}
