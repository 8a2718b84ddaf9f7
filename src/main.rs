//! The `vfmbench` binary: parse arguments, run, print the whole error chain, set
//! the exit code (0 success, 1 a check failed, 2 an error). A closed stdout is
//! handled in `cli` (quiet exit 0); a closed stderr loses the message, never panics.

use std::io::Write as _;
use std::process::ExitCode;

fn main() -> ExitCode {
    match vfmbench::cli::main(std::env::args_os()) {
        Ok(code) => code,
        Err(e) => {
            let mut err = std::io::stderr().lock();
            let _ = writeln!(err, "error: {e}");
            for cause in e.chain().skip(1) {
                let _ = writeln!(err, "  caused by: {cause}");
            }
            ExitCode::from(2)
        }
    }
}
