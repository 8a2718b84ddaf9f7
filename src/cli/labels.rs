//! `vfmbench labels IMAGE…`: read each image (refusing oversized ones from the
//! header, as `detect` does), decode every Code 128, QR Code and Data Matrix
//! symbol in it (`observe::barcode`, rxing's multi-code reader with TRY_HARDER),
//! print them as text or one JSON line per image. An unreadable image is reported
//! and the rest are still read; the exit code says whether all were.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Result};

use crate::observe::barcode::read_codes;

use super::detect::{open_gray, DEFAULT_MAX_PIXELS};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Image files.
    #[arg(required = true)]
    images: Vec<PathBuf>,
    /// One JSON object per image and line: {"image", "codes": [{"format", "text", "corners"}]}.
    #[arg(long)]
    json: bool,
    /// Refuse images with more pixels than this (width × height, read from the
    /// file's header before decoding); as `detect --max-pixels`.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_PIXELS)]
    max_pixels: u64,
}

pub fn run(a: Args) -> Result<ExitCode> {
    let Args { images, json, max_pixels } = a;
    if max_pixels == 0 {
        bail!("--max-pixels must be at least 1");
    }
    let mut failed = 0usize;
    for path in &images {
        let gray = match open_gray(path, max_pixels) {
            Ok(g) => g,
            Err(e) => {
                warn!("error: {e}");
                failed += 1;
                continue;
            }
        };
        let codes = read_codes(&gray, None);
        if json {
            let list: Vec<serde_json::Value> = codes.iter().map(|c| serde_json::json!({"format": c.format, "text": c.text, "corners": c.corners})).collect();
            say!("{}", serde_json::json!({"image": path.display().to_string(), "codes": list}));
        } else {
            say!("{}: {} code(s)", path.display(), codes.len());
            for c in &codes {
                say!("  {:<10} {:?}", c.format, c.text);
            }
        }
    }
    if failed > 0 {
        bail!("{failed} of {} image(s) could not be read or were refused", images.len());
    }
    Ok(ExitCode::SUCCESS)
}
