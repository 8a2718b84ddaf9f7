//! `vfmbench detect IMAGE…`: read each image (refusing oversized ones from the
//! header, before decoding; a colour JPEG straight to its luma channel), run the
//! ArUco detector (`observe::aruco`), print the markers as text or one JSON line
//! per image. An unreadable image is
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

fn unreadable(path: &Path, e: &dyn std::fmt::Display) -> String {
    format!("{}: cannot read the image: {e}", path.display())
}

fn check_pixels(path: &Path, w: u64, h: u64, max_pixels: u64) -> Result<(), String> {
    let pixels = w * h;
    if pixels > max_pixels {
        return Err(format!(
            "{}: the image is {w} × {h} px ({:.1} megapixels), over the limit of {:.1} megapixels; pass --max-pixels {pixels} (or more) to detect it",
            path.display(),
            pixels as f64 / 1e6,
            max_pixels as f64 / 1e6
        ));
    }
    Ok(())
}

/// Decode the file `path`'s `bytes` for `detect`: its dimensions are read from
/// the header first and an image over `max_pixels` is refused before any pixel
/// buffer is allocated (a small PNG can claim 100,000 × 100,000 px).
fn decode_image(path: &Path, bytes: &[u8], max_pixels: u64) -> Result<image::DynamicImage, String> {
    use image::ImageDecoder as _;
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes)).with_guessed_format().map_err(|e| unreadable(path, &e))?;
    // The decoder's own allocation cap (512 MiB by default) follows the pixel
    // limit: 8 bytes per pixel holds the widest format (16-bit RGBA).
    let mut limits = image::Limits::default();
    limits.max_alloc = Some(limits.max_alloc.unwrap_or(0).max(max_pixels.saturating_mul(8)));
    reader.limits(limits);
    // Reads the header only.
    let decoder = reader.into_decoder().map_err(|e| unreadable(path, &e))?;
    let (w, h) = decoder.dimensions();
    check_pixels(path, u64::from(w), u64::from(h), max_pixels)?;
    image::DynamicImage::from_decoder(decoder).map_err(|e| unreadable(path, &e))
}

/// The image at `path` ([`decode_image`]), as the 8-bit grey image the detectors read: a grey file as it
/// is; a colour JPEG (YCbCr) as its luma channel Y, decoded without the chroma
/// (no upsampling, no colour conversion: what OpenCV's `IMREAD_GRAYSCALE` does
/// with libjpeg); any other colour image with OpenCV's weights ([`to_gray`]),
/// converted in place of a copy (`to_rgb8` would duplicate 48 MB for a 16 MP
/// photo).
///
/// Y is the BT.601 grey of the decoded colour up to the rounding and clamping of
/// the R, G and B values, so the two differ by a grey level or so on some pixels
/// (on the 16 photos of `../shared/real-photos/aruco/` the markers found and
/// their corners are the same either way).
pub(super) fn open_gray(path: &Path, max_pixels: u64) -> Result<image::GrayImage, String> {
    let bytes = std::fs::read(path).map_err(|e| unreadable(path, &e))?;
    if let Some(g) = jpeg_luma(path, &bytes, max_pixels)? {
        return Ok(g);
    }
    Ok(match decode_image(path, &bytes, max_pixels)? {
        image::DynamicImage::ImageLuma8(g) => g,
        image::DynamicImage::ImageRgb8(rgb) => to_gray(&rgb),
        other => to_gray(&other.to_rgb8()),
    })
}

/// A JPEG file whose colour space is YCbCr or grey, decoded to its luma channel
/// with zune-jpeg (the decoder `image` uses, with `image`'s options); `None` for
/// any other file (not a JPEG, or a CMYK/YCCK/RGB one), which `image` decodes.
fn jpeg_luma(path: &Path, bytes: &[u8], max_pixels: u64) -> Result<Option<image::GrayImage>, String> {
    use zune_core::colorspace::ColorSpace;
    // A JPEG's first three bytes (the test `image`'s format guess makes).
    if !bytes.starts_with(&[0xff, 0xd8, 0xff]) {
        return Ok(None);
    }
    let options = zune_core::options::DecoderOptions::default()
        .set_strict_mode(false)
        .set_max_width(usize::MAX)
        .set_max_height(usize::MAX)
        .jpeg_set_out_colorspace(ColorSpace::Luma);
    let mut decoder = zune_jpeg::JpegDecoder::new_with_options(bytes, options);
    decoder.decode_headers().map_err(|e| unreadable(path, &e))?;
    if !matches!(decoder.get_input_colorspace(), Some(ColorSpace::YCbCr | ColorSpace::Luma)) {
        return Ok(None);
    }
    let Some((w, h)) = decoder.dimensions() else { return Ok(None) };
    check_pixels(path, w as u64, h as u64, max_pixels)?;
    let luma = decoder.decode().map_err(|e| unreadable(path, &e))?;
    Ok(Some(image::GrayImage::from_raw(w as u32, h as u32, luma).ok_or_else(|| unreadable(path, &"the decoder returned a short image"))?))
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth colour test card with hard edges (the detector's kind of content).
    fn card() -> image::RgbImage {
        image::RgbImage::from_fn(161, 97, |x, y| {
            let edge = if (x / 20 + y / 20) % 2 == 0 { 40 } else { 0 };
            image::Rgb([(x * 255 / 160) as u8, (y * 255 / 96) as u8, (200 - edge) as u8])
        })
    }

    fn write_as(dir: &Path, name: &str, img: &image::RgbImage) -> PathBuf {
        let p = dir.join(name);
        img.save(&p).unwrap();
        p
    }

    #[test]
    fn a_colour_jpeg_reads_as_its_luma_within_two_grey_levels_of_the_decoded_colours_grey() {
        let tmp = tempfile::tempdir().unwrap();
        let p = write_as(tmp.path(), "card.jpg", &card());
        let bytes = std::fs::read(&p).unwrap();
        let luma = jpeg_luma(&p, &bytes, DEFAULT_MAX_PIXELS).unwrap().expect("a YCbCr JPEG takes the luma path");
        let via_rgb = to_gray(&image::open(&p).unwrap().to_rgb8());
        assert_eq!(luma.dimensions(), via_rgb.dimensions());
        let worst = luma.as_raw().iter().zip(via_rgb.as_raw()).map(|(&a, &b)| a.abs_diff(b)).max().unwrap();
        assert!(worst <= 2, "largest difference {worst} grey levels");
        assert_eq!(open_gray(&p, DEFAULT_MAX_PIXELS).unwrap(), luma);
    }

    #[test]
    fn png_and_webp_files_are_decoded_and_refused_over_the_pixel_limit() {
        let tmp = tempfile::tempdir().unwrap();
        let img = card();
        let want = to_gray(&img);
        // PNG and lossless WebP give back the exact pixels (the real-photo barcode
        // set holds WebP files: a build without `image`'s webp feature missed 19).
        for name in ["card.png", "card.webp"] {
            let p = write_as(tmp.path(), name, &img);
            assert_eq!(open_gray(&p, DEFAULT_MAX_PIXELS).unwrap(), want, "{name}");
            let err = open_gray(&p, 161 * 97 - 1).unwrap_err();
            assert!(err.contains(name) && err.contains("--max-pixels 15617"), "{err}");
        }
        // A JPEG over the limit is refused from its header, on the luma path too.
        let p = write_as(tmp.path(), "card.jpg", &img);
        let err = open_gray(&p, 100).unwrap_err();
        assert!(err.contains("card.jpg") && err.contains("--max-pixels 15617"), "{err}");
        // A file that is not an image.
        std::fs::write(tmp.path().join("junk.jpg"), b"\xff\xd8\xffnot a jpeg").unwrap();
        assert!(open_gray(&tmp.path().join("junk.jpg"), DEFAULT_MAX_PIXELS).unwrap_err().contains("cannot read the image"));
    }
}
