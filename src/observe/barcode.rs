//! Box labels as real barcodes: encoding a stock id into a module matrix (what the
//! renderer paints) and reading every barcode in a grey image (what the `labels`
//! command and the product counter's label counter use).
//!
//! Owns: the label symbology ([`LABEL_FORMAT`], Data Matrix ECC 200, square), the
//! encoder call and the reader's settings (Code 128, QR Code and Data Matrix only,
//! TRY_HARDER, the multi-code reader). Must not: know about racks, compartments or
//! ground truth (the stock-id scheme lives in `sim::world`), read files, or keep
//! state between images.
//!
//! Why Data Matrix: measured with the renderer's sampling (see the ignored test
//! `symbology_scan` and README.md, "The product counter"), Data Matrix and QR read down to
//! the same pixels per module, and a 6-digit id fits a 10 × 10 Data Matrix but
//! needs a 21 × 21 QR code or a ~90-module-wide Code 128: on a label of a given
//! size Data Matrix gets the largest modules, so it needs the smallest camera.
//! Reed–Solomon error correction makes a wrong read practically impossible.
//!
//! Backed by: `rxing` 0.9 (a Rust port of ZXing) for both directions.

use std::collections::HashSet;

use image::GrayImage;
use rxing::{BarcodeFormat, DecodeHints, EncodeHints, MultiFormatWriter, Writer};

/// The symbology of the box labels.
pub const LABEL_FORMAT: BarcodeFormat = BarcodeFormat::DATA_MATRIX;

/// A barcode's modules without quiet zone: `dark[y * width + x]` = module (x, y) is ink.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Modules {
    pub width: usize,
    pub height: usize,
    pub dark: Vec<bool>,
}

impl Modules {
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> bool {
        x < self.width && y < self.height && self.dark[y * self.width + x]
    }
}

/// Why a text could not be encoded.
#[derive(Debug, thiserror::Error)]
#[error("cannot encode {text:?} as {format:?}: {reason}")]
pub struct EncodeError {
    pub text: String,
    pub format: BarcodeFormat,
    pub reason: String,
}

/// Encode `text` as `format` at one pixel per module, no quiet zone. Data Matrix
/// is forced square (its smallest square symbol that holds the text).
pub fn encode(text: &str, format: BarcodeFormat) -> Result<Modules, EncodeError> {
    let hints =
        EncodeHints { Margin: Some("0".into()), DataMatrixShape: Some(rxing::datamatrix::encoder::SymbolShapeHint::FORCE_SQUARE), ..EncodeHints::default() };
    let err = |reason: String| EncodeError { text: text.to_string(), format, reason };
    // 1-D symbols need a height: one module tall, repeated by the renderer.
    let m = MultiFormatWriter.encode_with_hints(text, &format, 0, if is_linear(format) { 1 } else { 0 }, &hints).map_err(|e| err(e.to_string()))?;
    let (w, h) = (m.getWidth() as usize, m.getHeight() as usize);
    if w == 0 || h == 0 {
        return Err(err("the encoder returned an empty symbol".into()));
    }
    let mut dark = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            dark.push(m.get(x as u32, y as u32));
        }
    }
    Ok(Modules { width: w, height: h, dark })
}

/// Whether a format is a one-dimensional (bar) code.
pub fn is_linear(format: BarcodeFormat) -> bool {
    matches!(format, BarcodeFormat::CODE_128 | BarcodeFormat::CODE_39 | BarcodeFormat::EAN_13 | BarcodeFormat::UPC_A)
}

/// One decoded barcode.
#[derive(Debug, Clone, PartialEq)]
pub struct Code {
    /// ZXing's name of the symbology: `code128`, `qrcode`, `datamatrix`.
    pub format: String,
    pub text: String,
    /// The points the reader reports (pixels): the symbol's corners for 2-D codes,
    /// the ends of the scan line for 1-D codes.
    pub corners: Vec<[f64; 2]>,
}

impl Code {
    /// Axis-aligned bounds of the reported points: (x_min, y_min, x_max, y_max).
    pub fn bounds(&self) -> [f64; 4] {
        self.corners
            .iter()
            .fold([f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY], |b, p| [b[0].min(p[0]), b[1].min(p[1]), b[2].max(p[0]), b[3].max(p[1])])
    }

    /// Centre of the reported points.
    pub fn center(&self) -> [f64; 2] {
        let n = self.corners.len().max(1) as f64;
        let s = self.corners.iter().fold([0.0, 0.0], |a, p| [a[0] + p[0], a[1] + p[1]]);
        [s[0] / n, s[1] / n]
    }
}

/// The formats the reader looks for. Enabling every format adds false EAN-13 /
/// UPC-E reads on Code 128 labels (measured on real photos), so only these three.
pub const READ_FORMATS: [BarcodeFormat; 3] = [BarcodeFormat::CODE_128, BarcodeFormat::QR_CODE, BarcodeFormat::DATA_MATRIX];

/// Every barcode rxing's multi-code reader finds in `img` (TRY_HARDER, the formats
/// of [`READ_FORMATS`] or only `only`), sorted by position (top to bottom, then
/// left to right) and text, duplicates of one text at one place removed.
pub fn read_codes(img: &GrayImage, only: Option<&[BarcodeFormat]>) -> Vec<Code> {
    let (w, h) = img.dimensions();
    if w == 0 || h == 0 {
        return Vec::new();
    }
    let formats: HashSet<BarcodeFormat> = only.unwrap_or(&READ_FORMATS).iter().copied().collect();
    let mut hints = DecodeHints { TryHarder: Some(true), PossibleFormats: Some(formats), ..DecodeHints::default() };
    let found = rxing::helpers::detect_multiple_in_luma_with_hints(img.as_raw().clone(), w, h, &mut hints).unwrap_or_default();
    let mut codes: Vec<Code> = found
        .iter()
        .map(|r| Code {
            format: r.getBarcodeFormat().to_string(),
            text: r.getText().to_string(),
            corners: r.getPoints().iter().map(|p| [f64::from(p.x), f64::from(p.y)]).collect(),
        })
        .collect();
    codes.sort_by(|a, b| {
        let (ca, cb) = (a.center(), b.center());
        ca[1].total_cmp(&cb[1]).then(ca[0].total_cmp(&cb[0])).then(a.text.cmp(&b.text))
    });
    codes.dedup_by(|a, b| {
        let (ca, cb) = (a.center(), b.center());
        a.text == b.text && a.format == b.format && (ca[0] - cb[0]).abs() < 2.0 && (ca[1] - cb[1]).abs() < 2.0
    });
    codes
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Paint `m` at `ppm` pixels per module, rotated by `rot` rad, with a quiet zone
    /// of `quiet` modules, on a grey background, each pixel the mean of an 8 × 8
    /// sub-pixel grid (the renderer's anti-aliasing).
    pub(crate) fn paint(m: &Modules, ppm: f64, rot: f64, off: [f64; 2], quiet: f64, bar_h: f64) -> GrayImage {
        let mh = if m.height == 1 { bar_h } else { m.height as f64 };
        let (lw, lh) = (m.width as f64 + 2.0 * quiet, mh + 2.0 * quiet);
        let diag = (lw * lw + lh * lh).sqrt() * ppm;
        let size = (diag + 20.0).ceil() as u32;
        let (c, s) = (rot.cos(), rot.sin());
        let centre = [size as f64 / 2.0 + off[0], size as f64 / 2.0 + off[1]];
        let (ink, paper, bg) = (0.08f64 * 0.9, 0.92f64 * 0.9, 0.45f64);
        let ss = 8;
        GrayImage::from_fn(size, size, |x, y| {
            let mut sum = 0.0;
            for j in 0..ss {
                for i in 0..ss {
                    let px = x as f64 - 0.5 + (i as f64 + 0.5) / ss as f64 - centre[0];
                    let py = y as f64 - 0.5 + (j as f64 + 0.5) / ss as f64 - centre[1];
                    // image → label (modules from the label's top-left)
                    let u = (c * px + s * py) / ppm + lw / 2.0;
                    let v = (-s * px + c * py) / ppm + lh / 2.0;
                    sum += if u < 0.0 || v < 0.0 || u >= lw || v >= lh {
                        bg
                    } else {
                        let (mx, my) = (u - quiet, v - quiet);
                        let dark = mx >= 0.0 && my >= 0.0 && mx < m.width as f64 && my < mh && {
                            let yy = if m.height == 1 { 0 } else { my as usize };
                            m.get(mx as usize, yy)
                        };
                        if dark {
                            ink
                        } else {
                            paper
                        }
                    };
                }
            }
            image::Luma([(sum / (ss * ss) as f64 * 255.0).round() as u8])
        })
    }

    #[test]
    fn data_matrix_round_trip_at_three_pixels_per_module() {
        let m = encode("072103", LABEL_FORMAT).unwrap();
        assert_eq!((m.width, m.height), (10, 10), "6 digits fit the smallest Data Matrix");
        let img = paint(&m, 3.0, 0.2, [0.3, 0.1], 1.0, 0.0);
        let codes = read_codes(&img, None);
        assert_eq!(codes.len(), 1, "{codes:?}");
        assert_eq!(codes[0].text, "072103");
        assert_eq!(codes[0].format, "datamatrix");
    }

    #[test]
    fn an_empty_image_reads_nothing() {
        assert!(read_codes(&GrayImage::new(0, 0), None).is_empty());
        assert!(read_codes(&GrayImage::from_pixel(64, 64, image::Luma([200])), None).is_empty());
    }

    /// Read rate against pixels per module, per symbology (run with --ignored --nocapture).
    #[test]
    #[ignore]
    fn symbology_scan() {
        let texts = [("072103", "6-digit id"), ("R07-B2-L1-03", "12-char id")];
        let formats = [BarcodeFormat::CODE_128, BarcodeFormat::QR_CODE, BarcodeFormat::DATA_MATRIX];
        println!("format,id,modules_w,modules_h,px_per_module,read,trials,wrong");
        for (text, what) in texts {
            for f in formats {
                let m = encode(text, f).unwrap();
                for ppm10 in [6, 8, 10, 12, 14, 16, 18, 20, 25, 30] {
                    let ppm = ppm10 as f64 / 10.0;
                    let (mut ok, mut wrong, n) = (0, 0, 20);
                    for k in 0..n {
                        let rot = (k as f64 * 0.37).sin() * 0.25;
                        let off = [(k as f64 * 0.618) % 1.0, (k as f64 * 0.414) % 1.0];
                        // 1-D: bars 15 modules tall; quiet zone 10 modules (Code 128), 1 (2-D, as printed on the label).
                        let quiet = if is_linear(f) { 10.0 } else { 1.0 };
                        let img = paint(&m, ppm, rot, off, quiet, 15.0);
                        let codes = read_codes(&img, Some(&[f]));
                        if codes.iter().any(|c| c.text == text) {
                            ok += 1;
                        }
                        wrong += codes.iter().filter(|c| c.text != text).count();
                    }
                    println!("{f:?},{what},{},{},{ppm},{ok},{n},{wrong}", m.width, m.height);
                }
            }
        }
    }
}
