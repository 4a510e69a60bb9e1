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
