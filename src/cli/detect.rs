//! `vfmbench detect IMAGE…`: read each image (refusing oversized ones from the
//! header, before decoding), run the ArUco detector (`observe::aruco`), print
//! the markers as text or one JSON line per image. An unreadable image is
//! reported and the rest are still read; the exit code says whether all were.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Result};

use crate::observe::aruco::{to_gray, Detector, DetectorParams};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Image files.
    #[arg(required = true)]
    images: Vec<PathBuf>,
    /// One JSON object per image and line: {"image", "markers": [{"id", "corners"}]}.
    #[arg(long)]
    json: bool,
    /// Sub-pixel corner refinement (edge lines); OpenCV's default is off.
    #[arg(long)]
    refine: bool,
    /// Refuse images with more pixels than this (width × height, read from the
    /// file's header before decoding). The default, 64 million, is four times a
    /// 16 MP photo; detection costs about 8 bytes per pixel.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_PIXELS)]
    max_pixels: u64,
    /// Also print each image's wall time to decode (read + grey) and to detect,
    /// in ms (JSON: `decode_ms`, `detect_ms`); `scripts/aruco_speed.py` reads them.
    #[arg(long)]
    timing: bool,
}

/// `detect --max-pixels` default: 64 MP, four times a 16 MP photo.
pub const DEFAULT_MAX_PIXELS: u64 = 64_000_000;

/// Decode `path` for `detect`: its dimensions are read from the header first and
/// an image over `max_pixels` is refused before any pixel buffer is allocated
/// (a small PNG can claim 100,000 × 100,000 px).
pub(super) fn open_image(path: &Path, max_pixels: u64) -> Result<image::DynamicImage, String> {
    use image::ImageDecoder as _;
    let unreadable = |e: &dyn std::fmt::Display| format!("{}: cannot read the image: {e}", path.display());
    let mut reader = image::ImageReader::open(path).and_then(|r| r.with_guessed_format()).map_err(|e| unreadable(&e))?;
    // The decoder's own allocation cap (512 MiB by default) follows the pixel
    // limit: 8 bytes per pixel holds the widest format (16-bit RGBA).
    let mut limits = image::Limits::default();
    limits.max_alloc = Some(limits.max_alloc.unwrap_or(0).max(max_pixels.saturating_mul(8)));
    reader.limits(limits);
    // Reads the header only.
    let decoder = reader.into_decoder().map_err(|e| unreadable(&e))?;
    let (w, h) = decoder.dimensions();
    let pixels = u64::from(w) * u64::from(h);
    if pixels > max_pixels {
        return Err(format!(
            "{}: the image is {w} × {h} px ({:.1} megapixels), over the limit of {:.1} megapixels; pass --max-pixels {pixels} (or more) to detect it",
            path.display(),
            pixels as f64 / 1e6,
            max_pixels as f64 / 1e6
        ));
    }
    image::DynamicImage::from_decoder(decoder).map_err(|e| unreadable(&e))
}

/// [`open_image`], as the 8-bit grey image the detectors read (OpenCV's
/// weights for colour; a grey file as it is). An 8-bit RGB file is converted
/// in place of a copy (`to_rgb8` would duplicate 48 MB for a 16 MP photo).
pub(super) fn open_gray(path: &Path, max_pixels: u64) -> Result<image::GrayImage, String> {
    Ok(match open_image(path, max_pixels)? {
        image::DynamicImage::ImageLuma8(g) => g,
        image::DynamicImage::ImageRgb8(rgb) => to_gray(&rgb),
        other => to_gray(&other.to_rgb8()),
    })
}

pub fn run(a: Args) -> Result<ExitCode> {
    let Args { images, json, refine, max_pixels, timing } = a;
    if max_pixels == 0 {
        bail!("--max-pixels must be at least 1");
    }
    let detector = Detector::new(if refine { DetectorParams::refined() } else { DetectorParams::default() });
    let mut failed = 0usize;
    for path in &images {
        let t0 = std::time::Instant::now();
        let gray = match open_gray(path, max_pixels) {
            Ok(g) => g,
            Err(e) => {
                warn!("error: {e}");
                failed += 1;
                continue;
            }
        };
        let t1 = std::time::Instant::now();
        let dets = detector.detect(&gray);
        let (decode_ms, detect_ms) = ((t1 - t0).as_secs_f64() * 1e3, t1.elapsed().as_secs_f64() * 1e3);
        if json {
            let markers: Vec<serde_json::Value> = dets.iter().map(|d| serde_json::json!({"id": d.id, "corners": d.corners})).collect();
            let mut line = serde_json::json!({"image": path.display().to_string(), "markers": markers});
            if timing {
                line["decode_ms"] = decode_ms.into();
                line["detect_ms"] = detect_ms.into();
            }
            say!("{line}");
        } else {
            say!(
                "{}: {} marker(s){}",
                path.display(),
                dets.len(),
                if timing { format!(" (decode {decode_ms:.2} ms, detect {detect_ms:.2} ms)") } else { String::new() }
            );
            for d in &dets {
                let c: Vec<String> = d.corners.iter().map(|p| format!("({:.2}, {:.2})", p[0], p[1])).collect();
                say!("  id {:>3}  corners {}", d.id, c.join(" "));
            }
        }
    }
    if failed > 0 {
        bail!("{failed} of {} image(s) could not be read or were refused", images.len());
    }
    Ok(ExitCode::SUCCESS)
}
