//! Hostile dataset CSVs: mutations of a real export (`vfmbench simulate
//! tests/fixtures/smoke.yaml`, its first 40 rows) — truncations, byte flips,
//! wrong field counts, quoted and padded fields, BOM, CRLF and CR line ends,
//! ±1e308, subnormals, `-0`, NaN and inf spellings, duplicated and swapped header
//! names, a header only.
//!
//! The bulk goes through the library (`Dataset::read_csv`, then the evaluation
//! of one k-NN on what it accepted, in process); a few cases go through
//! `vfmbench experiment` with a `dataset:` file. Either the file is refused with
//! a message naming it (and the line, for a row's fault), or what it accepted
//! runs to finite metrics.

use std::path::Path;

use proptest::prelude::*;
use proptest::sample::Index;
use vfmbench::config;
use vfmbench::dataset::{Dataset, DatasetError};
use vfmbench::eval::record::DatasetInfo;
use vfmbench::features::FeatureEncoder;

use super::*;

/// Cases of the library property.
pub const CASES_LIBRARY: u32 = 1500;
/// Cases of the binary property.
pub const CASES_BINARY: u32 = 24;
/// Data rows of the base file.
const ROWS: usize = 40;

/// The experiment that reads `data.csv` next to it.
pub const EXPERIMENT: &str = "name: byo\nseed: 5\ndataset: data.csv\nprotocol: {cv_folds: 2}\ntargets: [x, yaw]\nmodels:\n  - model: knn\n";

/// Header and the first `ROWS` rows of the smoke export.
pub fn base() -> &'static [u8] {
    static B: OnceLock<Vec<u8>> = OnceLock::new();
    B.get_or_init(|| {
        let all = smoke_csv();
        let end = all.iter().enumerate().filter(|(_, &b)| b == b'\n').nth(ROWS).map(|(i, _)| i + 1).expect("the smoke export has 40 rows");
        all[..end].to_vec()
    })
}

#[rustfmt::skip]
fn fields() -> Vec<String> {
    let fixed = [
        "1e308", "-1e308", "1.7976931348623157e308", "-1.7976931348623157e308", "1e309", "-1e309", "5e-324", "-5e-324", "2.2250738585072014e-308", "1e-400",
        "-0", "-0.0", "0", "+0", "0.0", "00", "NaN", "nan", "-NaN", "inf", "-inf", "+inf", "infinity", "Infinity", "", " ", "\"1\"", "\"1,5\"", "\"\"",
        "\"", "\"\"\"", "'1'", "1e", "e1", "0x10", "+1", ".5", "5.", "1_0", "1,0", "1.0.0", "4294967295", "4294967296", "-1", "18446744073709551616",
        "0.1e1", "\u{0663}", "\u{ff11}", "1\t", "\t1", "1 2", "\u{a0}1", "1\u{feff}", "\u{0}", "true", "null", "#", "x",
    ];
    let mut v: Vec<String> = fixed.iter().map(|s| s.to_string()).collect();
    v.push("9".repeat(400));
    v.push(format!("0.{}1", "0".repeat(400)));
    v
}

/// One edit of a CSV; positions are `Index`es, taken modulo the current size.
#[derive(Debug, Clone)]
enum Edit {
    Truncate(Index),
    FlipByte(Index, u8),
    SetByte(Index, u8),
    DeleteField(Index, Index),
    DuplicateField(Index, Index),
    ReplaceField(Index, Index, String),
    QuoteField(Index, Index),
    PadField(Index, Index),
    DeleteLine(Index),
    DuplicateLine(Index),
    SwapLines(Index, Index),
    InsertLine(Index, String),
    /// Header name `a` becomes a copy of header name `b`.
    DuplicateHeaderName(Index, Index),
    SwapHeaderNames(Index, Index),
    Bom,
    Crlf,
    CrOnly,
    HeaderOnly,
    NoFinalNewline,
    BlankLines,
}

fn edit() -> impl Strategy<Value = Edit> {
    let line = || prop::sample::select(vec![",,,".to_string(), "".to_string(), "0,0".to_string(), "\"".to_string(), "\u{feff}".to_string(), "#x".to_string()]);
    prop_oneof![
        2 => any::<Index>().prop_map(Edit::Truncate),
        2 => (any::<Index>(), 1u8..=255).prop_map(|(i, x)| Edit::FlipByte(i, x)),
        1 => (any::<Index>(), prop::sample::select(b",\"\n\r\t 0-.e\xff\x00".to_vec())).prop_map(|(i, b)| Edit::SetByte(i, b)),
        2 => (any::<Index>(), any::<Index>()).prop_map(|(l, f)| Edit::DeleteField(l, f)),
        1 => (any::<Index>(), any::<Index>()).prop_map(|(l, f)| Edit::DuplicateField(l, f)),
        8 => (any::<Index>(), any::<Index>(), prop::sample::select(fields())).prop_map(|(l, f, v)| Edit::ReplaceField(l, f, v)),
        1 => (any::<Index>(), any::<Index>()).prop_map(|(l, f)| Edit::QuoteField(l, f)),
        1 => (any::<Index>(), any::<Index>()).prop_map(|(l, f)| Edit::PadField(l, f)),
        2 => any::<Index>().prop_map(Edit::DeleteLine),
        1 => any::<Index>().prop_map(Edit::DuplicateLine),
        1 => (any::<Index>(), any::<Index>()).prop_map(|(a, b)| Edit::SwapLines(a, b)),
        1 => (any::<Index>(), line()).prop_map(|(i, s)| Edit::InsertLine(i, s)),
        1 => (any::<Index>(), any::<Index>()).prop_map(|(a, b)| Edit::DuplicateHeaderName(a, b)),
        1 => (any::<Index>(), any::<Index>()).prop_map(|(a, b)| Edit::SwapHeaderNames(a, b)),
        1 => Just(Edit::Bom),
        1 => Just(Edit::Crlf),
        1 => Just(Edit::CrOnly),
        1 => Just(Edit::HeaderOnly),
        1 => Just(Edit::NoFinalNewline),
        1 => Just(Edit::BlankLines),
    ]
}

fn split_lines(s: &[u8]) -> Vec<Vec<u8>> {
    let mut v: Vec<Vec<u8>> = s.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect();
    if v.last().is_some_and(Vec::is_empty) {
        v.pop();
    }
    v
}

fn join_lines(ls: &[Vec<u8>]) -> Vec<u8> {
    let mut s = ls.join(&b'\n');
    s.push(b'\n');
    s
}

/// Edit the fields of line `l` (`None`: the header).
fn with_fields(s: &[u8], l: Option<Index>, f: impl FnOnce(&mut Vec<Vec<u8>>)) -> Vec<u8> {
    let mut ls = split_lines(s);
    if ls.is_empty() {
        return s.to_vec();
    }
    let i = l.map_or(0, |l| l.index(ls.len()));
    let mut fs: Vec<Vec<u8>> = ls[i].split(|&b| b == b',').map(<[u8]>::to_vec).collect();
    f(&mut fs);
    ls[i] = fs.join(&b',');
    join_lines(&ls)
}

fn apply(s: &[u8], e: &Edit) -> Vec<u8> {
    let n = s.len();
    match e {
        Edit::Truncate(i) => s[..i.index(n + 1)].to_vec(),
        Edit::FlipByte(i, x) if n > 0 => {
            let mut v = s.to_vec();
            v[i.index(n)] ^= x;
            v
        }
        Edit::SetByte(i, b) if n > 0 => {
            let mut v = s.to_vec();
            v[i.index(n)] = *b;
            v
        }
        Edit::FlipByte(..) | Edit::SetByte(..) => s.to_vec(),
        Edit::DeleteField(l, f) => with_fields(s, Some(*l), |fs| {
            let k = f.index(fs.len());
            fs.remove(k);
        }),
        Edit::DuplicateField(l, f) => with_fields(s, Some(*l), |fs| {
            let k = f.index(fs.len());
            let v = fs[k].clone();
            fs.insert(k, v);
        }),
        Edit::ReplaceField(l, f, v) => {
            // Rows far more often than the header.
            let ls = split_lines(s);
            let row = if ls.len() > 1 && l.index(10) != 0 { 1 + l.index(ls.len() - 1) } else { 0 };
            let mut ls = ls;
            if let Some(line) = ls.get_mut(row) {
                let mut fs: Vec<Vec<u8>> = line.split(|&b| b == b',').map(<[u8]>::to_vec).collect();
                let k = f.index(fs.len());
                fs[k] = v.as_bytes().to_vec();
                *line = fs.join(&b',');
            }
            join_lines(&ls)
        }
        Edit::QuoteField(l, f) => with_fields(s, Some(*l), |fs| {
            let k = f.index(fs.len());
            fs[k] = [b"\"".as_slice(), &fs[k], b"\""].concat();
        }),
        Edit::PadField(l, f) => with_fields(s, Some(*l), |fs| {
            let k = f.index(fs.len());
            fs[k] = [b"  ".as_slice(), &fs[k], b" "].concat();
        }),
        Edit::DeleteLine(i) => {
            let mut ls = split_lines(s);
            if !ls.is_empty() {
                let k = i.index(ls.len());
                ls.remove(k);
            }
            join_lines(&ls)
        }
        Edit::DuplicateLine(i) => {
            let mut ls = split_lines(s);
            if !ls.is_empty() {
                let k = i.index(ls.len());
                let l = ls[k].clone();
                ls.insert(k, l);
            }
            join_lines(&ls)
        }
        Edit::SwapLines(a, b) => {
            let mut ls = split_lines(s);
            if !ls.is_empty() {
                let (a, b) = (a.index(ls.len()), b.index(ls.len()));
                ls.swap(a, b);
            }
            join_lines(&ls)
        }
        Edit::InsertLine(i, t) => {
            let mut ls = split_lines(s);
            let k = i.index(ls.len() + 1);
            ls.insert(k, t.as_bytes().to_vec());
            join_lines(&ls)
        }
        Edit::DuplicateHeaderName(a, b) => with_fields(s, None, |fs| {
            let (a, b) = (a.index(fs.len()), b.index(fs.len()));
            fs[a] = fs[b].clone();
        }),
        Edit::SwapHeaderNames(a, b) => with_fields(s, None, |fs| {
            let (a, b) = (a.index(fs.len()), b.index(fs.len()));
            fs.swap(a, b);
        }),
        Edit::Bom => [b"\xef\xbb\xbf".as_slice(), s].concat(),
        Edit::Crlf => s.iter().flat_map(|&b| if b == b'\n' { vec![b'\r', b'\n'] } else { vec![b] }).collect(),
        Edit::CrOnly => s.iter().map(|&b| if b == b'\n' { b'\r' } else { b }).collect(),
        Edit::HeaderOnly => split_lines(s).first().map(|h| [h.as_slice(), b"\n"].concat()).unwrap_or_default(),
        Edit::NoFinalNewline => s.strip_suffix(b"\n").unwrap_or(s).to_vec(),
        Edit::BlankLines => s.iter().flat_map(|&b| if b == b'\n' { vec![b'\n', b'\n'] } else { vec![b] }).collect(),
    }
}

fn encoder() -> FeatureEncoder {
    FeatureEncoder::new(&config::FeatureConfig::default())
}

/// The library's answer for one file: a dataset with only finite values, or an
/// error naming the file (and a line of it, for a row's fault).
fn check_read(path: &Path, bytes: &[u8], res: &Result<Dataset, DatasetError>) -> Result<(), String> {
    let n_lines = bytes.iter().filter(|&&b| b == b'\n' || b == b'\r').count() as u64 + 1;
    match res {
        Ok(d) => {
            if d.is_empty() || d.x.cols() != encoder().width() {
                return Err(format!("accepted {} rows × {} features", d.len(), d.x.cols()));
            }
            let all_finite = (0..d.len()).all(|i| d.x.row(i).iter().all(|v| v.is_finite())) && d.targets.iter().all(|t| t.iter().all(|v| v.is_finite()));
            if !all_finite {
                return Err("accepted a non-finite value".into());
            }
            if d.len() as u64 >= n_lines {
                return Err(format!("{} rows from {n_lines} lines", d.len()));
            }
            Ok(())
        }
        Err(e) => {
            let msg = e.to_string();
            if !msg.starts_with(&path.display().to_string()) {
                return Err(format!("the error does not start with the file name: {msg}"));
            }
            let line = match e {
                DatasetError::FieldCount { line, .. }
                | DatasetError::Parse { line, .. }
                | DatasetError::NonFinite { line, .. }
                | DatasetError::Meta { line, .. } => Some(*line),
                _ => None,
            };
            if let Some(line) = line {
                if line < 2 || line > n_lines || !msg.starts_with(&format!("{}:{line}:", path.display())) {
                    return Err(format!("line {line} of {n_lines}: {msg}"));
                }
            }
            if msg.len() > 8 * 1024 {
                return Err(format!("a {}-byte message", msg.len()));
            }
            Ok(())
        }
    }
}

/// The experiment reading `path`, validated by the library.
fn experiment(dir: &Path) -> config::Experiment {
    let f = dir.join("byo.yaml");
    config::parse(EXPERIMENT, &f).expect("the CSV experiment is valid")
}

/// Evaluate one k-NN on an accepted dataset, in process: an error, or metrics
/// that [`check_metrics`] accepts.
fn check_eval(dir: &Path, d: &Dataset) -> Result<&'static str, String> {
    let exp = experiment(dir);
    let info = DatasetInfo { source: "data.csv".into(), sha256: d.sha256(), rows: d.len(), features: d.x.cols(), simulation: None, load_s: 0.0 };
    match vfmbench::eval::run(&exp, d, info, &|_| {}) {
        Ok(out) => check_metrics(&vfmbench::report::metrics_csv(&out.record)).map(|_| "accepted, ran"),
        Err(_) => Ok("accepted, refused by the evaluation"),
    }
}

fn shown_bytes(b: &[u8]) -> String {
    let s = String::from_utf8_lossy(b);
    let lines: Vec<&str> = s.lines().collect();
    if lines.len() <= 4 {
        return s.into_owned();
    }
    let cut = |l: &str| l.chars().take(200).collect::<String>();
    format!("{}\n{}\n…\n{} ({} lines, {} bytes)", cut(lines[0]), cut(lines[1]), cut(lines[lines.len() - 1]), lines.len(), b.len())
}

/// Where each edit sequence left the file, for the failure list.
fn edited(edits: &[Edit]) -> Vec<u8> {
    edits.iter().fold(base().to_vec(), |s, e| apply(&s, e))
}

#[test]
fn library_survives_mutated_datasets() {
    battery("csv library", CASES_LIBRARY, 0x0bad_c5f0_0d15_ea5e, prop::collection::vec(edit(), 1..4), |edits| {
        let bytes = edited(edits);
        let tmp = scratch();
        let path = tmp.path().join("data.csv");
        std::fs::write(&path, &bytes).expect("writable");
        let res = Dataset::read_csv(&path, &encoder());
        let fail = |why: String| format!("{why}\n--- file ---\n{}", shown_bytes(&bytes));
        check_read(&path, &bytes, &res).map_err(fail)?;
        match &res {
            Ok(d) => check_eval(tmp.path(), d).map_err(fail),
            Err(_) => Ok("refused"),
        }
    });
}

/// One case through the binary: the library's refusal word for word, or a run.
fn check_binary(bytes: &[u8]) -> Result<&'static str, String> {
    let tmp = scratch();
    let path = tmp.path().join("data.csv");
    std::fs::write(&path, bytes).expect("writable");
    std::fs::write(tmp.path().join("byo.yaml"), EXPERIMENT).expect("writable");
    let res = Dataset::read_csv(&path, &encoder());
    check_read(&path, bytes, &res)?;
    let run = vfmbench(tmp.path(), &["experiment", "byo.yaml", "--no-report"]);
    check_no_crash(&run)?;
    let left: Vec<String> = entries(tmp.path()).into_iter().filter(|n| n != "byo.yaml" && n != "data.csv").collect();
    match res {
        Err(e) => {
            let prefix = format!("{}{}", tmp.path().display(), std::path::MAIN_SEPARATOR);
            let want = format!("error: {}\n", e.to_string().replace(&prefix, ""));
            if run.stderr != want {
                return Err(format!("the binary's message differs from the library's:\n  binary: {:?}\n  library: {want:?}", run.stderr));
            }
            check_refusal(&run, "data.csv")?;
            if !left.is_empty() {
                return Err(format!("a refused file left {left:?}"));
            }
            Ok("refused")
        }
        Ok(_) if run.code() == Some(2) => {
            // Accepted as a table, refused by the evaluation: still a clear
            // refusal that names the data, and nothing written.
            check_refusal(&run, "data.csv").map_err(|why| format!("{why}: {:?}", run.stderr))?;
            if !left.is_empty() {
                return Err(format!("a refused run left {left:?}"));
            }
            Ok("accepted, refused at run time")
        }
        Ok(_) => check_success(&run, &tmp.path().join("results"), "byo").map(|_| "accepted, ran"),
    }
}

#[test]
fn binary_agrees_with_the_library_on_mutated_datasets() {
    battery("csv binary", CASES_BINARY, 0x0005_eed0_fc5a, prop::collection::vec(edit(), 1..3), |edits| {
        let bytes = edited(edits);
        check_binary(&bytes).map_err(|why| format!("{why}\n--- file ---\n{}", shown_bytes(&bytes)))
    });
}

/// Hand-written cases of this module.
pub fn hand_cases() -> usize {
    NEUTRAL + EXTREMES.len() * 2 * 2 + EMPTIES
}

const NEUTRAL: usize = 8;
const EXTREMES: [&str; 7] = ["1e308", "-1e308", "1.7976931348623157e308", "5e-324", "-5e-324", "2.2250738585072014e-308", "-0"];
const EMPTIES: usize = 4;

#[test]
fn neutral_spellings_read_as_the_same_dataset() {
    // A BOM, CRLF line ends, padded or quoted fields, a missing final newline
    // and `-0` for `0` do not change the numbers read.
    let tmp = scratch();
    let path = tmp.path().join("data.csv");
    let read = |bytes: &[u8]| {
        std::fs::write(&path, bytes).unwrap();
        Dataset::read_csv(&path, &encoder())
    };
    let want = read(base()).expect("the export reads back");
    let text = String::from_utf8(base().to_vec()).unwrap();
    let meta = Csv::parse(&text).header.iter().map(|h| h == "flight" || h == "step").collect::<Vec<_>>();
    // Every field of every row, or (`values`) only the targets and features.
    let each = |f: &dyn Fn(&str) -> String, values_only: bool| {
        let row = |l: &str| l.split(',').enumerate().map(|(j, v)| if values_only && meta[j] { v.to_string() } else { f(v) }).collect::<Vec<_>>().join(",");
        text.lines().enumerate().map(|(i, l)| if i == 0 { l.to_string() } else { row(l) }).collect::<Vec<_>>().join("\n") + "\n"
    };
    let variants: [(&str, String); NEUTRAL] = [
        ("bom", format!("\u{feff}{text}")),
        ("crlf", text.replace('\n', "\r\n")),
        ("no final newline", text.trim_end().to_string()),
        ("padded", each(&|v| format!(" {v}\t"), false)),
        ("quoted", each(&|v| format!("\"{v}\""), false)),
        ("-0 for 0", each(&|v| if v == "0" { "-0".to_string() } else { v.to_string() }, true)),
        ("exponent", each(&|v| if v.contains('.') { format!("{v}e0") } else { v.to_string() }, true)),
        ("leading +", each(&|v| if v.starts_with('-') { v.to_string() } else { format!("+{v}") }, true)),
    ];
    for (what, v) in variants {
        match read(v.as_bytes()) {
            Ok(got) => {
                assert_eq!(got.len(), want.len(), "{what}");
                assert!(got == want, "{what}: different numbers");
            }
            Err(e) => panic!("{what}: refused: {e}"),
        }
    }
}

#[test]
fn extreme_finite_values_are_refused_or_give_finite_metrics() {
    // ±1e308, the largest double, subnormals and -0 in a feature or a target,
    // in one row or in every row: through the binary, a clean refusal naming
    // the data or a run with finite metrics.
    let mut failures = Vec::new();
    for value in EXTREMES {
        let header = Csv::parse(std::str::from_utf8(base()).unwrap());
        for (col_name, col) in [("feature m1_cx", header.col("m1_cx")), ("target x_m", header.col("x_m"))] {
            for every_row in [false, true] {
                if every_row && col == 2 && value == "-0" {
                    // ±0 in every row is a constant target: its R² is undefined by
                    // design (issue 9 §2.2, tests/numerics.rs), not a fault.
                    continue;
                }
                let text = String::from_utf8(base().to_vec()).unwrap();
                let mut k = 0;
                let lines: Vec<String> = text
                    .lines()
                    .enumerate()
                    .map(|(i, l)| {
                        if i == 0 || !(every_row || i == 3) {
                            return l.to_string();
                        }
                        k += 1;
                        let mut f: Vec<String> = l.split(',').map(str::to_string).collect();
                        // Alternate signs in "every row" so the column is not constant
                        // (a negative value alternates with its positive twin).
                        f[col] = match value.strip_prefix('-') {
                            _ if !(every_row && k % 2 == 0) => value.to_string(),
                            Some(pos) => pos.to_string(),
                            None => format!("-{value}"),
                        };
                        f.join(",")
                    })
                    .collect();
                let out = lines.join("\n") + "\n";
                if let Err(why) = check_binary(out.as_bytes()) {
                    failures.push(format!("{value} in {col_name}, {}: {why}", if every_row { "every row" } else { "row 3" }));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{} failing:\n{}", failures.len(), failures.join("\n"));
}

#[test]
fn a_header_only_and_an_empty_file_are_refused() {
    let header = split_lines(base())[0].clone();
    let cases: [(&str, Vec<u8>, &str); EMPTIES] = [
        ("header only", [header.as_slice(), b"\n"].concat(), "has a header but no data rows"),
        ("header without newline", header.clone(), "has a header but no data rows"),
        ("empty", Vec::new(), "the file is empty"),
        ("blank lines", b"\n\n\n".to_vec(), "the file is empty"),
    ];
    for (what, bytes, expect) in cases {
        let tmp = scratch();
        std::fs::write(tmp.path().join("data.csv"), &bytes).unwrap();
        std::fs::write(tmp.path().join("byo.yaml"), EXPERIMENT).unwrap();
        let run = vfmbench(tmp.path(), &["experiment", "byo.yaml"]);
        check_refusal(&run, "data.csv").unwrap_or_else(|why| panic!("{what}: {why}: {}", run.stderr));
        assert!(run.stderr.contains(expect), "{what}: {}", run.stderr);
        assert!(!tmp.path().join("results").exists(), "{what}");
    }
}
