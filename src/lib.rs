//! The `fsp` command line.
use std::ffi::OsString;
use std::process::ExitCode;

/// Runs the CLI with the given arguments (the first is the program name).
pub fn run<I, T>(_args: I) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    ExitCode::SUCCESS
}
