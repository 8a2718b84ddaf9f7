//! Hostile images for the detector, at the library level: noise of many sizes and
//! kinds gives no marker; empty, 1-pixel and extreme-aspect images give nothing and
//! do not panic; 16-bit, colour, grey + alpha and palette PNGs and JPEGs decode (with
//! the `image` crate, converted to grey as the CLI does) to the same marker; and
//! truncated, byte-flipped, zero-width and decompression-bomb files are refused by
//! the decoder, or decode to something the detector reads without a wrong id.
//!
//! The palette, zero-width and bomb PNGs are written byte by byte here (the `image`
//! crate does not encode them): chunks with their CRC-32, the pixels in stored
//! (uncompressed) deflate blocks.

use std::io::Cursor;

use image::{DynamicImage, GrayImage, ImageBuffer, ImageFormat, Luma, Rgb};

use super::tests::flat_marker;
use super::{to_gray, Detector, DetectorParams, Dictionary};
use crate::rng::{below, SeedTree};

/// Grey as `vfmbench detect` makes it: 8-bit grey as is, anything else through RGB
/// with OpenCV's weights.
fn gray_like_the_cli(img: DynamicImage) -> GrayImage {
    match img {
        DynamicImage::ImageLuma8(g) => g,
        other => to_gray(&other.to_rgb8()),
    }
}

fn detectors() -> [Detector; 2] {
    [Detector::default(), Detector::new(DetectorParams::refined())]
}

fn ids(img: &GrayImage) -> Vec<usize> {
    let [a, b] = detectors();
    let (x, y): (Vec<usize>, Vec<usize>) = (a.detect(img).iter().map(|d| d.id).collect(), b.detect(img).iter().map(|d| d.id).collect());
    assert_eq!(x, y, "refinement does not change the ids");
    x
}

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

/// A zlib stream of stored deflate blocks.
fn zlib_stored(data: &[u8]) -> Vec<u8> {
    let mut out = vec![0x78, 0x01];
    let blocks: Vec<&[u8]> = if data.is_empty() { vec![&[][..]] } else { data.chunks(65_535).collect() };
    for (i, b) in blocks.iter().enumerate() {
        out.push(u8::from(i + 1 == blocks.len()));
        let n = b.len() as u16;
        out.extend_from_slice(&n.to_le_bytes());
        out.extend_from_slice(&(!n).to_le_bytes());
        out.extend_from_slice(b);
    }
    let (mut a, mut s) = (1u32, 0u32);
    for &x in data {
        a = (a + x as u32) % 65_521;
        s = (s + a) % 65_521;
    }
    out.extend_from_slice(&((s << 16) | a).to_be_bytes());
    out
}

/// A PNG: `rows` are the scanlines' bytes (without filter bytes), `kind` the IHDR
/// colour type, `palette` the PLTE entries (RGB triples).
fn png_bytes(width: u32, height: u32, depth: u8, kind: u8, palette: Option<&[u8]>, rows: &[Vec<u8>]) -> Vec<u8> {
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut chunk = |name: &[u8; 4], body: &[u8]| {
        out.extend_from_slice(&(body.len() as u32).to_be_bytes());
        let mut named = name.to_vec();
        named.extend_from_slice(body);
        out.extend_from_slice(&named);
        out.extend_from_slice(&crc32(&named).to_be_bytes());
    };
    let mut ihdr = width.to_be_bytes().to_vec();
    ihdr.extend_from_slice(&height.to_be_bytes());
    ihdr.extend_from_slice(&[depth, kind, 0, 0, 0]);
    chunk(b"IHDR", &ihdr);
    if let Some(p) = palette {
        chunk(b"PLTE", p);
    }
    let raw: Vec<u8> = rows.iter().flat_map(|r| std::iter::once(0u8).chain(r.iter().copied())).collect();
    chunk(b"IDAT", &zlib_stored(&raw));
    chunk(b"IEND", &[]);
    out
}

fn encode(img: &DynamicImage, format: ImageFormat) -> Vec<u8> {
    let mut buf = Cursor::new(Vec::new());
    img.write_to(&mut buf, format).expect("encoding to memory");
    buf.into_inner()
}

/// Marker 42 at 5 px per cell, axis-aligned, on white: 60 × 60 px.
fn marker() -> GrayImage {
    flat_marker(Dictionary::dict_6x6_250(), 42, 0, 5.0, 3.0)
}

#[test]
fn noise_of_many_sizes_and_kinds_gives_no_marker() {
    let seeds = SeedTree::new(99);
    let mut sizes: Vec<(u32, u32)> = vec![(8, 8), (9, 13), (31, 17), (64, 64), (320, 240), (640, 480), (8, 2000), (2000, 8), (1000, 9)];
    let mut rng = seeds.stream("sizes");
    sizes.extend((0..40).map(|_| (8 + below(&mut rng, 400) as u32, 8 + below(&mut rng, 300) as u32)));
    let [det, _] = detectors();
    let mut images = 0;
    for (k, &(w, h)) in sizes.iter().enumerate() {
        let mut rng = seeds.stream(&format!("noise/{k}"));
        // Independent pixels; salt and pepper; blocks of 2–6 px, black or white (the
        // closest noise gets to cells); blocks of grey levels.
        let cell = 2 + below(&mut rng, 5) as u32;
        let (bw, bh) = (w.div_ceil(cell), h.div_ceil(cell));
        let blocks: Vec<u8> = (0..bw * bh).map(|_| below(&mut rng, 256) as u8).collect();
        for j in 0..4 {
            let mut img = GrayImage::new(w, h);
            for (x, y, p) in img.enumerate_pixels_mut() {
                let block = blocks[((y / cell) * bw + x / cell) as usize];
                *p = Luma([match (j, below(&mut rng, 256)) {
                    (0, v) => v as u8,
                    (1, v) if v < 26 => 0,
                    (1, v) if v < 52 => 255,
                    (1, _) => 128,
                    (2, _) if block >= 128 => 230,
                    (2, _) => 25,
                    _ => block,
                }]);
            }
            let found = det.detect(&img);
            assert!(found.is_empty(), "{w}×{h} noise kind {j}: {found:?}");
            images += 1;
        }
    }
    assert_eq!(images, 4 * sizes.len());
}

#[test]
fn empty_tiny_and_extreme_images_give_nothing() {
    for (w, h) in [(0, 0), (0, 50), (50, 0), (1, 1), (1, 5000), (5000, 1), (7, 7), (7, 300), (8, 8), (3, 3000)] {
        for v in [0u8, 128, 255] {
            assert!(ids(&GrayImage::from_pixel(w, h, Luma([v]))).is_empty(), "{w}×{h} of {v}");
        }
    }
    // One-pixel checkerboards and stripes: every pixel an edge.
    let checker = GrayImage::from_fn(200, 150, |x, y| Luma([if (x + y) % 2 == 0 { 0 } else { 255 }]));
    let stripes = GrayImage::from_fn(200, 150, |x, _| Luma([if x % 2 == 0 { 0 } else { 255 }]));
    assert!(ids(&checker).is_empty() && ids(&stripes).is_empty());
    // A marker touching the image edge is not read (OpenCV's 3 px border rule).
    let m = marker();
    let edge = image::imageops::crop_imm(&m, 3, 3, 50, 50).to_image();
    assert_eq!(ids(&m), [42]);
    assert!(ids(&edge).is_empty());
}

#[test]
fn sixteen_bit_colour_alpha_palette_and_jpeg_images_read_like_8_bit_grey() {
    let g = marker();
    let (w, h) = g.dimensions();
    assert_eq!(ids(&g), [42]);
    let wide = |v: u8| v as u16 * 257;
    let luma16: ImageBuffer<Luma<u16>, Vec<u16>> = ImageBuffer::from_fn(w, h, |x, y| Luma([wide(g.get_pixel(x, y)[0])]));
    let rgb16: ImageBuffer<Rgb<u16>, Vec<u16>> = ImageBuffer::from_fn(w, h, |x, y| Rgb([wide(g.get_pixel(x, y)[0]); 3]));
    // A blue-tinted colour version (the marker's contrast kept).
    let tinted = image::RgbImage::from_fn(w, h, |x, y| {
        let v = g.get_pixel(x, y)[0] as f64;
        Rgb([(v * 0.9).round() as u8, (v * 0.95).round() as u8, (v * 0.95 + 0.1 * (255.0 - v)).min(255.0).round() as u8])
    });
    let files: Vec<(&str, Vec<u8>)> = vec![
        ("8-bit grey PNG", encode(&DynamicImage::ImageLuma8(g.clone()), ImageFormat::Png)),
        ("16-bit grey PNG", encode(&DynamicImage::ImageLuma16(luma16), ImageFormat::Png)),
        ("16-bit RGB PNG", encode(&DynamicImage::ImageRgb16(rgb16), ImageFormat::Png)),
        ("8-bit tinted RGB PNG", encode(&DynamicImage::ImageRgb8(tinted.clone()), ImageFormat::Png)),
        ("grey + alpha PNG", encode(&DynamicImage::ImageLumaA8(DynamicImage::ImageLuma8(g.clone()).to_luma_alpha8()), ImageFormat::Png)),
        ("RGBA PNG", encode(&DynamicImage::ImageRgba8(DynamicImage::ImageLuma8(g.clone()).to_rgba8()), ImageFormat::Png)),
        ("grey JPEG", encode(&DynamicImage::ImageLuma8(g.clone()), ImageFormat::Jpeg)),
        ("colour JPEG", encode(&DynamicImage::ImageRgb8(tinted), ImageFormat::Jpeg)),
        ("8-bit palette PNG (256 greys)", {
            let palette: Vec<u8> = (0..=255u8).flat_map(|v| [v, v, v]).collect();
            png_bytes(w, h, 8, 3, Some(&palette), &g.rows().map(|r| r.map(|p| p[0]).collect()).collect::<Vec<_>>())
        }),
        ("1-bit palette PNG (black, white)", {
            let rows: Vec<Vec<u8>> = g
                .rows()
                .map(|r| {
                    let bits: Vec<u8> = r.map(|p| u8::from(p[0] >= 128)).collect();
                    bits.chunks(8).map(|c| c.iter().enumerate().fold(0u8, |a, (i, &b)| a | (b << (7 - i)))).collect()
                })
                .collect();
            png_bytes(w, h, 1, 3, Some(&[20, 20, 20, 235, 235, 235]), &rows)
        }),
    ];
    for (name, bytes) in &files {
        let img = image::load_from_memory(bytes).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!((img.width(), img.height()), (w, h), "{name}");
        assert_eq!(ids(&gray_like_the_cli(img)), [42], "{name}");
    }
}

#[test]
fn truncated_and_corrupt_files_are_refused_or_read_without_a_wrong_id() {
    let g = marker();
    let seeds = SeedTree::new(5);
    let (mut refused, mut read) = (0, 0);
    for (format, bytes) in
        [("PNG", encode(&DynamicImage::ImageLuma8(g.clone()), ImageFormat::Png)), ("JPEG", encode(&DynamicImage::ImageLuma8(g), ImageFormat::Jpeg))]
    {
        let n = bytes.len();
        let mut cases: Vec<(String, Vec<u8>)> =
            [0, 1, 2, 7, 8, 16, 33, 50, n / 4, n / 2, n - 12, n - 1].iter().map(|&k| (format!("first {k} of {n} bytes"), bytes[..k].to_vec())).collect();
        let mut rng = seeds.stream(format);
        for k in 0..150 {
            let mut b = bytes.clone();
            // One to four bytes changed, anywhere (headers, lengths, CRCs, pixels).
            for _ in 0..=below(&mut rng, 4) {
                let at = below(&mut rng, n as u64) as usize;
                b[at] ^= 1 + below(&mut rng, 255) as u8;
            }
            cases.push((format!("mutation {k}"), b));
        }
        for (name, b) in cases {
            match image::load_from_memory(&b) {
                Ok(img) => {
                    let found = ids(&gray_like_the_cli(img));
                    assert!(found.iter().all(|&id| id == 42), "{format} {name}: wrong id in {found:?}");
                    read += 1;
                }
                Err(e) => {
                    assert!(!e.to_string().is_empty(), "{format} {name}: an error that says something");
                    refused += 1;
                }
            }
        }
    }
    assert!(refused >= 24, "every truncation of a PNG and most of a JPEG are refused: {refused} refused, {read} read");
}

#[test]
fn zero_width_and_decompression_bomb_pngs_are_refused() {
    let zero = png_bytes(0, 10, 8, 0, None, &[]);
    assert!(image::load_from_memory(&zero).is_err(), "a PNG 0 px wide");
    let zero_h = png_bytes(10, 0, 8, 0, None, &[]);
    assert!(image::load_from_memory(&zero_h).is_err(), "a PNG 0 px high");
    // 10⁵ × 10⁵ grey pixels (10 GB) claimed by a file of a few kilobytes: the image
    // crate's default limits (512 MiB) refuse it before allocating.
    let bomb = png_bytes(100_000, 100_000, 8, 0, None, &[vec![0u8; 4096]]);
    assert!(bomb.len() < 10_000);
    match image::load_from_memory(&bomb) {
        Err(image::ImageError::Limits(_)) => {}
        other => panic!("a decompression bomb must hit the decoder's limits: {:?}", other.map(|i| (i.width(), i.height()))),
    }
}
