//! `vfmbench detect` on hostile image files made in a temporary folder: each
//! unreadable file (empty, truncated, garbage, a bad CRC, 0 px wide, a
//! decompression bomb) is named in an error and the run exits 2; noise and 1-pixel
//! images give no marker (exit 0); 16-bit, palette and JPEG files give the marker
//! they hold. The palette, zero-width and bomb PNGs are written byte by byte.

use std::io::Cursor;
use std::path::Path;

use image::{DynamicImage, GrayImage, ImageBuffer, ImageFormat, Luma, Rgb};

use crate::util::*;

fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 == 1 { 0xedb8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

/// A PNG of `rows` (scanline bytes without filter bytes) in stored deflate blocks.
fn png_bytes(width: u32, height: u32, depth: u8, kind: u8, palette: Option<&[u8]>, rows: &[Vec<u8>]) -> Vec<u8> {
    let raw: Vec<u8> = rows.iter().flat_map(|r| std::iter::once(0u8).chain(r.iter().copied())).collect();
    let mut z = vec![0x78, 0x01];
    let blocks: Vec<&[u8]> = if raw.is_empty() { vec![&[][..]] } else { raw.chunks(65_535).collect() };
    for (i, b) in blocks.iter().enumerate() {
        z.push(u8::from(i + 1 == blocks.len()));
        z.extend_from_slice(&(b.len() as u16).to_le_bytes());
        z.extend_from_slice(&(!(b.len() as u16)).to_le_bytes());
        z.extend_from_slice(b);
    }
    let (mut a, mut s) = (1u32, 0u32);
    for &x in &raw {
        a = (a + x as u32) % 65_521;
        s = (s + a) % 65_521;
    }
    z.extend_from_slice(&((s << 16) | a).to_be_bytes());
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut chunk = |name: &[u8; 4], body: &[u8]| {
        out.extend_from_slice(&(body.len() as u32).to_be_bytes());
        let named: Vec<u8> = name.iter().chain(body).copied().collect();
        out.extend_from_slice(&named);
        out.extend_from_slice(&crc32(&named).to_be_bytes());
    };
    let ihdr: Vec<u8> = width.to_be_bytes().into_iter().chain(height.to_be_bytes()).chain([depth, kind, 0, 0, 0]).collect();
    chunk(b"IHDR", &ihdr);
    if let Some(p) = palette {
        chunk(b"PLTE", p);
    }
    chunk(b"IDAT", &z);
    chunk(b"IEND", &[]);
    out
}

fn encode(img: &DynamicImage, format: ImageFormat) -> Vec<u8> {
    let mut buf = Cursor::new(Vec::new());
    img.write_to(&mut buf, format).expect("encoding to memory");
    buf.into_inner()
}

/// DICT_6X6_250 marker 42 at 6 px per cell with a two-cell white margin: 72 × 72 px.
fn marker() -> GrayImage {
    let dict = vfmbench::observe::aruco::Dictionary::dict_6x6_250();
    let code = dict.code(42, 0).expect("id 42");
    GrayImage::from_fn(72, 72, |x, y| {
        let (c, r) = ((x / 6) as i64 - 2, (y / 6) as i64 - 2);
        let v = if !(0..8).contains(&c) || !(0..8).contains(&r) {
            235
        } else if c == 0 || r == 0 || c == 7 || r == 7 || (code >> ((r - 1) * 6 + c - 1)) & 1 == 0 {
            20
        } else {
            235
        };
        Luma([v])
    })
}

/// A seeded pseudo-random byte stream (xorshift), for noise and garbage.
fn bytes(seed: u64, n: usize) -> Vec<u8> {
    let mut s = seed.max(1);
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 24) as u8
        })
        .collect()
}

fn detect(dir: &Path, files: &[&str]) -> std::process::Output {
    let mut args = vec!["detect", "--json"];
    args.extend_from_slice(files);
    run_in(dir, &args)
}

/// Write `files` into `dir` and run `detect --json` on them, in that order.
fn write_and_detect<'a>(dir: &Path, files: &'a [(&'a str, Vec<u8>)]) -> (Vec<&'a str>, std::process::Output) {
    for (name, b) in files {
        std::fs::write(dir.join(name), b).unwrap();
    }
    let names: Vec<&str> = files.iter().map(|f| f.0).collect();
    let out = detect(dir, &names);
    (names, out)
}

/// Ids per image from `detect --json` output.
fn ids(stdout: &[u8]) -> Vec<(String, Vec<u64>)> {
    text(stdout)
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).expect("one JSON object a line");
            let ids = v["markers"].as_array().expect("markers").iter().map(|m| m["id"].as_u64().expect("id")).collect();
            (v["image"].as_str().expect("image").to_string(), ids)
        })
        .collect()
}

#[test]
fn detect_names_each_unreadable_image_and_exits_2() {
    let tmp = tempfile::tempdir().unwrap();
    let good = encode(&DynamicImage::ImageLuma8(marker()), ImageFormat::Png);
    let jpeg = encode(&DynamicImage::ImageLuma8(marker()), ImageFormat::Jpeg);
    let mut bad_crc = good.clone();
    bad_crc[20] ^= 0xff;
    let bad: Vec<(&str, Vec<u8>)> = vec![
        ("empty.png", Vec::new()),
        ("header_only.png", good[..33].to_vec()),
        ("half.png", good[..good.len() / 2].to_vec()),
        ("no_iend.png", good[..good.len() - 12].to_vec()),
        ("bad_crc.png", bad_crc),
        ("garbage.png", bytes(7, 500)),
        ("signature_then_garbage.png", b"\x89PNG\r\n\x1a\n".iter().copied().chain(bytes(8, 200)).collect()),
        ("text.jpg", b"not a JPEG\n".to_vec()),
        ("first_100_bytes.jpg", jpeg[..100].to_vec()),
        ("zero_width.png", png_bytes(0, 10, 8, 0, None, &[])),
        ("bomb_100000x100000.png", png_bytes(100_000, 100_000, 8, 0, None, &[vec![0u8; 4096]])),
    ];
    std::fs::write(tmp.path().join("good.png"), &good).unwrap();
    for (name, b) in &bad {
        std::fs::write(tmp.path().join(name), b).unwrap();
        let out = detect(tmp.path(), &[name]);
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: stdout {} stderr {err}", text(&out.stdout));
        assert!(err.contains(name), "{name}: the error names the file: {err}");
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
    // All at once, with a readable image among them: that one is still reported.
    let mut all = vec!["good.png"];
    all.extend(bad.iter().map(|b| b.0));
    let out = detect(tmp.path(), &all);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(bad.iter().all(|(name, _)| err.contains(name)), "{err}");
    assert_eq!(ids(&out.stdout), [("good.png".to_string(), vec![42])]);
}

#[test]
fn detect_finds_no_marker_in_noise_and_one_pixel_images() {
    let tmp = tempfile::tempdir().unwrap();
    let noise = |seed: u64, w: u32, h: u32| GrayImage::from_raw(w, h, bytes(seed, (w * h) as usize)).expect("w × h bytes");
    let rgb = image::RgbImage::from_raw(97, 61, bytes(3, 97 * 61 * 3)).expect("97 × 61 × 3 bytes");
    let wide = noise(4, 64, 48);
    let luma16: ImageBuffer<Luma<u16>, Vec<u16>> = ImageBuffer::from_fn(64, 48, |x, y| Luma([wide.get_pixel(x, y)[0] as u16 * 257]));
    let files: Vec<(&str, Vec<u8>)> = vec![
        ("noise_320x240.png", encode(&DynamicImage::ImageLuma8(noise(1, 320, 240)), ImageFormat::Png)),
        ("noise_640x480.jpg", encode(&DynamicImage::ImageLuma8(noise(2, 640, 480)), ImageFormat::Jpeg)),
        ("noise_rgb_97x61.png", encode(&DynamicImage::ImageRgb8(rgb), ImageFormat::Png)),
        ("noise_16bit_64x48.png", encode(&DynamicImage::ImageLuma16(luma16), ImageFormat::Png)),
        ("one_pixel.png", encode(&DynamicImage::ImageLuma8(GrayImage::new(1, 1)), ImageFormat::Png)),
        ("one_pixel.jpg", encode(&DynamicImage::ImageLuma8(GrayImage::new(1, 1)), ImageFormat::Jpeg)),
        ("one_row_2000x1.png", encode(&DynamicImage::ImageLuma8(noise(5, 2000, 1)), ImageFormat::Png)),
    ];
    let (_, out) = write_and_detect(tmp.path(), &files);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let got = ids(&out.stdout);
    assert_eq!(got.len(), files.len(), "{got:?}");
    assert!(got.iter().all(|(_, ids)| ids.is_empty()), "{got:?}");
}

#[test]
fn detect_reads_16_bit_palette_and_jpeg_images() {
    let tmp = tempfile::tempdir().unwrap();
    let g = marker();
    let (w, h) = g.dimensions();
    let luma16: ImageBuffer<Luma<u16>, Vec<u16>> = ImageBuffer::from_fn(w, h, |x, y| Luma([g.get_pixel(x, y)[0] as u16 * 257]));
    let rgb16: ImageBuffer<Rgb<u16>, Vec<u16>> = ImageBuffer::from_fn(w, h, |x, y| Rgb([g.get_pixel(x, y)[0] as u16 * 257; 3]));
    let palette: Vec<u8> = (0..=255u8).flat_map(|v| [v, v, v]).collect();
    let rows: Vec<Vec<u8>> = g.rows().map(|r| r.map(|p| p[0]).collect()).collect();
    let files: Vec<(&str, Vec<u8>)> = vec![
        ("grey16.png", encode(&DynamicImage::ImageLuma16(luma16), ImageFormat::Png)),
        ("rgb16.png", encode(&DynamicImage::ImageRgb16(rgb16), ImageFormat::Png)),
        ("palette.png", png_bytes(w, h, 8, 3, Some(&palette), &rows)),
        ("grey.jpg", encode(&DynamicImage::ImageLuma8(g.clone()), ImageFormat::Jpeg)),
        ("rgba.png", encode(&DynamicImage::ImageRgba8(DynamicImage::ImageLuma8(g).to_rgba8()), ImageFormat::Png)),
    ];
    let (names, out) = write_and_detect(tmp.path(), &files);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let got = ids(&out.stdout);
    let want: Vec<(String, Vec<u64>)> = names.iter().map(|n| (n.to_string(), vec![42])).collect();
    assert_eq!(got, want);
}
