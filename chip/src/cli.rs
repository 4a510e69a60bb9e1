//! What every chipemu binary does at exit, decided in one place.

use std::process::ExitCode;

/// Exit code 0 for success, 2 for an error (printed as `PROG: error: …`
/// with its causes). A closed output pipe (`… | head`) counts as success.
pub fn exit_code(prog: &str, result: anyhow::Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.downcast_ref::<std::io::Error>().is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe) => {
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{prog}: error: {e:#}");
            ExitCode::from(2)
        }
    }
}

/// Parses the command line. A usage error is one line on stderr,
/// `PROG: error: …`, and exit code 2; `--help` and `--version` print as usual.
pub fn parse<T: clap::Parser>(prog: &str) -> T {
    T::try_parse().unwrap_or_else(|e| {
        use clap::error::ErrorKind;
        if matches!(
            e.kind(),
            ErrorKind::DisplayHelp | ErrorKind::DisplayVersion | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
        ) {
            e.exit();
        }
        eprintln!("{prog}: error: {}", one_line(&e.to_string()));
        std::process::exit(2)
    })
}

/// clap's message without its usage and hints, on one line.
fn one_line(message: &str) -> String {
    message
        .lines()
        .map(str::trim)
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .filter(|l| !l.is_empty() && !l.starts_with("tip:"))
        .map(|l| l.trim_start_matches("error: "))
        .collect::<Vec<_>>()
        .join(" ")
}

#[cfg(test)]
mod tests {
    #[test]
    fn clap_messages_become_one_line() {
        let m = "error: the following required arguments were not provided:\n  --steps <STEPS>\n\nUsage: chipemu run --steps <STEPS> <IMAGE>\n\nFor more information, try '--help'.\n";
        assert_eq!(super::one_line(m), "the following required arguments were not provided: --steps <STEPS>");
        let m =
            "error: unexpected argument '-x' found\n\n  tip: to pass '-x' as a value, use '-- -x'\n\nUsage: host run\n";
        assert_eq!(super::one_line(m), "unexpected argument '-x' found");
    }
}
