//! Integration tests: the `vfmbench` binary end to end on small fixtures.
//! One test binary (as ripgrep and hyperfine do); modules by topic.

mod architecture;
mod bounded_memory;
mod cli;
mod count;
mod determinism;
mod footage;
mod hostile;
mod images;
mod malformed;
mod numerics;
mod parity;
mod pnp_parity;
mod report;
mod shipped;
mod track;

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

    /// A CSV text (vfmbench's files: a header line, no quoting) read by header
    /// name, so a test never depends on where a column sits.
    pub struct Csv {
        pub header: Vec<String>,
        pub rows: Vec<Vec<String>>,
    }

    impl Csv {
        /// Parse `text`; every data line must have as many fields as the header.
        pub fn parse(text: &str) -> Csv {
            let mut lines = text.lines();
            let header: Vec<String> = lines.next().unwrap_or_default().split(',').map(str::to_string).collect();
            let rows: Vec<Vec<String>> = lines.map(|l| l.split(',').map(str::to_string).collect()).collect();
            for (i, r) in rows.iter().enumerate() {
                assert_eq!(r.len(), header.len(), "CSV line {}: {} fields under a header of {}", i + 2, r.len(), header.len());
            }
            Csv { header, rows }
        }

        pub fn read(path: &Path) -> Csv {
            Csv::parse(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())))
        }

        /// The position of column `name`; panics naming the columns there are.
        pub fn col(&self, name: &str) -> usize {
            self.header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column `{name}` in the CSV header {:?}", self.header))
        }

        /// Field `name` of data row `row` (0 = the first line after the header).
        pub fn get(&self, row: usize, name: &str) -> &str {
            &self.rows[row][self.col(name)]
        }

        /// The first data row whose column `name` is `value`.
        pub fn find(&self, name: &str, value: &str) -> usize {
            let c = self.col(name);
            self.rows.iter().position(|r| r[c] == value).unwrap_or_else(|| panic!("no row with {name} = {value}"))
        }

        /// Header and rows as lines, without the columns `drop` (each must exist).
        pub fn lines_without(&self, drop: &[&str]) -> Vec<String> {
            let gone: Vec<usize> = drop.iter().map(|n| self.col(n)).collect();
            let keep = |r: &[String]| r.iter().enumerate().filter(|(i, _)| !gone.contains(i)).map(|(_, v)| v.as_str()).collect::<Vec<_>>().join(",");
            std::iter::once(keep(&self.header)).chain(self.rows.iter().map(|r| keep(r))).collect()
        }
    }
}
