//! Integration tests: the `vfmbench` binary end to end on small fixtures.
//! One test binary (as ripgrep and hyperfine do); modules by topic.

mod cli;
mod determinism;
mod images;
mod malformed;
mod parity;
mod report;
mod shipped;

pub mod util {
    use std::path::{Path, PathBuf};
    use std::process::{Command, Output};

    pub fn bin() -> Command {
        Command::new(env!("CARGO_BIN_EXE_vfmbench"))
    }

    pub fn root() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
    }

    pub fn fixture(rel: &str) -> PathBuf {
        root().join("tests/fixtures").join(rel)
    }

    /// Run the binary in `cwd` with `args`.
    pub fn run_in(cwd: &Path, args: &[&str]) -> Output {
        bin().current_dir(cwd).args(args).output().expect("the vfmbench binary runs")
    }

    pub fn text(b: &[u8]) -> String {
        String::from_utf8_lossy(b).into_owned()
    }
}
