//! PNG figures: the encoder round-trips through an inflater written here
//! (stored, fixed and dynamic blocks, as zlib's puff.c), the checksums match published values, and the rasteriser
//! draws what the SVG says (exact anti-aliased coverage, union of strokes,
//! every element our SVG writer emits).

use ndarray::Array2;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use std::fs;
use std::path::PathBuf;
use uavmec::report::png::{adler32, crc32, deflate, encode_rgb, zlib};
use uavmec::report::raster::{render_svg, Canvas};
use uavmec::report::svg::*;

/// LSB-first bit reader over a DEFLATE stream.
struct Reader<'a> {
    d: &'a [u8],
    pos: usize,
}

impl Reader<'_> {
    fn bit(&mut self) -> u32 {
        let b = (self.d[self.pos / 8] >> (self.pos % 8)) & 1;
        self.pos += 1;
        b as u32
    }
    fn bits(&mut self, n: u32) -> u32 {
        (0..n).fold(0, |acc, k| acc | self.bit() << k)
    }
}

/// A canonical Huffman decoder built from code lengths (as zlib's puff.c):
/// symbols per length, and the symbols in (length, value) order.
struct Huffman {
    count: [usize; 16],
    symbol: Vec<usize>,
}

impl Huffman {
    fn new(lengths: &[usize]) -> Self {
        let mut count = [0usize; 16];
        for &l in lengths {
            count[l] += 1;
        }
        count[0] = 0;
        // Over-subscribed codes are invalid.
        let mut left: i64 = 1;
        for c in &count[1..] {
            left = left * 2 - *c as i64;
            assert!(left >= 0, "over-subscribed code");
        }
        let mut symbol = Vec::new();
        for len in 1..16 {
            symbol.extend((0..lengths.len()).filter(|&s| lengths[s] == len));
        }
        Huffman { count, symbol }
    }
    fn decode(&self, r: &mut Reader) -> usize {
        let (mut code, mut first, mut index) = (0usize, 0usize, 0usize);
        for len in 1..16 {
            code |= r.bit() as usize;
            let n = self.count[len];
            if code < first + n {
                return self.symbol[index + code - first];
            }
            index += n;
            first = (first + n) << 1;
            code <<= 1;
        }
        panic!("invalid Huffman code");
    }
}

/// Inflate stored, fixed- and dynamic-Huffman blocks (RFC 1951).
fn inflate(d: &[u8]) -> Vec<u8> {
    const LBASE: [usize; 29] = [
        3, 4, 5, 6, 7, 8, 9, 10, 11, 13, 15, 17, 19, 23, 27, 31, 35, 43, 51, 59, 67, 83, 99, 115,
        131, 163, 195, 227, 258,
    ];
    const LEXTRA: [u32; 29] = [
        0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0,
    ];
    const ORDER: [usize; 19] = [
        16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15,
    ];
    let mut r = Reader { d, pos: 0 };
    let mut out: Vec<u8> = Vec::new();
    loop {
        let last = r.bit();
        let kind = r.bits(2);
        let (lit, dist) = match kind {
            0 => {
                r.pos = r.pos.div_ceil(8) * 8;
                let len = r.bits(16) as usize;
                let nlen = r.bits(16) as usize;
                assert_eq!(len ^ 0xFFFF, nlen);
                let start = r.pos / 8;
                out.extend_from_slice(&d[start..start + len]);
                r.pos += len * 8;
                if last == 1 {
                    return out;
                }
                continue;
            }
            1 => {
                let mut l = vec![8; 288];
                l[144..256].fill(9);
                l[256..280].fill(7);
                (Huffman::new(&l), Huffman::new(&[5; 30]))
            }
            2 => {
                let hlit = r.bits(5) as usize + 257;
                let hdist = r.bits(5) as usize + 1;
                let hclen = r.bits(4) as usize + 4;
                let mut cl = [0usize; 19];
                for &s in &ORDER[..hclen] {
                    cl[s] = r.bits(3) as usize;
                }
                let clh = Huffman::new(&cl);
                let mut lens: Vec<usize> = Vec::new();
                while lens.len() < hlit + hdist {
                    match clh.decode(&mut r) {
                        s @ 0..=15 => lens.push(s),
                        16 => {
                            let prev = *lens.last().expect("repeat with no previous length");
                            let n = 3 + r.bits(2) as usize;
                            lens.extend(std::iter::repeat_n(prev, n));
                        }
                        17 => lens.extend(std::iter::repeat_n(0, 3 + r.bits(3) as usize)),
                        _ => lens.extend(std::iter::repeat_n(0, 11 + r.bits(7) as usize)),
                    }
                }
                assert_eq!(lens.len(), hlit + hdist, "lengths overrun");
                assert!(lens[256] > 0, "no end-of-block code");
                (Huffman::new(&lens[..hlit]), Huffman::new(&lens[hlit..]))
            }
            t => panic!("reserved block type {t}"),
        };
        loop {
            let s = lit.decode(&mut r);
            if s < 256 {
                out.push(s as u8);
            } else if s == 256 {
                break;
            } else {
                let len = LBASE[s - 257] + r.bits(LEXTRA[s - 257]) as usize;
                let dc = dist.decode(&mut r);
                assert!(dc < 30, "distance code {dc}");
                let (base, extra) = if dc < 4 {
                    (dc + 1, 0)
                } else {
                    let e = (dc as u32 - 2) / 2;
                    ((1 << (e + 1)) + 1 + ((dc & 1) << e), e)
                };
                let dist = base + r.bits(extra) as usize;
                assert!(dist <= out.len(), "distance {dist} past the start");
                for _ in 0..len {
                    out.push(out[out.len() - dist]);
                }
            }
        }
        if last == 1 {
            return out;
        }
    }
}

/// Decode our PNG: check signature, chunk CRCs, zlib Adler, undo filters.
fn decode_png(png: &[u8]) -> (usize, usize, Vec<u8>) {
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let (mut i, mut w, mut h, mut idat) = (8, 0, 0, Vec::new());
    while i < png.len() {
        let n = u32::from_be_bytes(png[i..i + 4].try_into().unwrap()) as usize;
        let kind = &png[i + 4..i + 8];
        let body = &png[i + 8..i + 8 + n];
        let crc = u32::from_be_bytes(png[i + 8 + n..i + 12 + n].try_into().unwrap());
        assert_eq!(crc32(&png[i + 4..i + 8 + n]), crc, "CRC of {kind:?}");
        match kind {
            b"IHDR" => {
                w = u32::from_be_bytes(body[0..4].try_into().unwrap()) as usize;
                h = u32::from_be_bytes(body[4..8].try_into().unwrap()) as usize;
                assert_eq!(&body[8..], &[8, 2, 0, 0, 0]);
            }
            b"IDAT" => idat.extend_from_slice(body),
            b"IEND" => assert_eq!(i + 12 + n, png.len()),
            k => panic!("unexpected chunk {k:?}"),
        }
        i += 12 + n;
    }
    assert_eq!(
        (idat[0] as u16 * 256 + idat[1] as u16) % 31,
        0,
        "zlib header"
    );
    let raw = inflate(&idat[2..idat.len() - 4]);
    let adler = u32::from_be_bytes(idat[idat.len() - 4..].try_into().unwrap());
    assert_eq!(adler32(&raw), adler);
    let stride = w * 3;
    assert_eq!(raw.len(), h * (stride + 1));
    let mut rgb = vec![0u8; h * stride];
    for y in 0..h {
        let f = raw[y * (stride + 1)];
        for x in 0..stride {
            let v = raw[y * (stride + 1) + 1 + x];
            let a = if x >= 3 { rgb[y * stride + x - 3] } else { 0 };
            let b = if y > 0 { rgb[(y - 1) * stride + x] } else { 0 };
            let c = if x >= 3 && y > 0 {
                rgb[(y - 1) * stride + x - 3]
            } else {
                0
            };
            rgb[y * stride + x] = match f {
                0 => v,
                1 => v.wrapping_add(a),
                2 => v.wrapping_add(b),
                4 => {
                    // Paeth, spelled out from the PNG specification §9.4.
                    let p = a as i32 + b as i32 - c as i32;
                    let (pa, pb, pc) = (
                        (p - a as i32).abs(),
                        (p - b as i32).abs(),
                        (p - c as i32).abs(),
                    );
                    v.wrapping_add(if pa <= pb && pa <= pc {
                        a
                    } else if pb <= pc {
                        b
                    } else {
                        c
                    })
                }
                _ => panic!("filter {f} is not written by our encoder"),
            };
        }
    }
    (w, h, rgb)
}

#[test]
fn checksums_match_published_values() {
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    assert_eq!(crc32(b""), 0);
    assert_eq!(adler32(b"Wikipedia"), 0x11E6_0398);
    assert_eq!(adler32(b""), 1);
    // Adler's modulo is taken often enough for long inputs.
    let big = vec![255u8; 1 << 20];
    let (mut a, mut b) = (1u64, 0u64);
    for &x in &big {
        a = (a + x as u64) % 65521;
        b = (b + a) % 65521;
    }
    assert_eq!(adler32(&big) as u64, b << 16 | a);
}

#[test]
fn deflate_round_trips_and_compresses_runs() {
    let mut rng = SmallRng::seed_from_u64(7);
    let random: Vec<u8> = (0..70_000).map(|_| rng.random()).collect();
    let text: Vec<u8> = b"the quick brown fox jumps over the lazy dog; "
        .iter()
        .copied()
        .cycle()
        .take(100_000)
        .collect();
    let mut mixed = Vec::new();
    for k in 0..3000 {
        let run = rng.random_range(1..600);
        mixed.extend(std::iter::repeat_n((k % 7) as u8, run));
        mixed.extend((0..rng.random_range(0..20)).map(|_| rng.random::<u8>()));
    }
    let runs = vec![255u8; 200_000];
    // Fibonacci-skewed byte frequencies: an unlimited Huffman code would be
    // ≈ 25 bits deep, past DEFLATE's 15, so the length limit is exercised.
    let (mut fib, mut a, mut b) = (Vec::new(), 1usize, 1usize);
    for sym in 0..26u8 {
        fib.extend(std::iter::repeat_n(sym, a));
        (a, b) = (b, a + b);
    }
    for i in (1..fib.len()).rev() {
        fib.swap(i, rng.random_range(0..=i));
    }
    for data in [
        vec![],
        vec![42],
        random,
        text.clone(),
        mixed,
        runs.clone(),
        fib,
    ] {
        let z = deflate(&data);
        assert_eq!(inflate(&z), data, "round trip of {} bytes", data.len());
    }
    assert!(deflate(&runs).len() < 200_000 / 100);
    assert!(deflate(&text).len() < 100_000 / 20);
    let z = zlib(&text);
    assert_eq!(&z[..2], &[0x78, 0x01]);
    assert_eq!(inflate(&z[2..z.len() - 4]), text);
}

#[test]
fn png_decodes_to_the_encoded_pixels() {
    let mut rng = SmallRng::seed_from_u64(3);
    for (w, h) in [(1, 1), (13, 7), (64, 40)] {
        let noisy: Vec<u8> = (0..w * h * 3).map(|_| rng.random()).collect();
        let mut smooth = vec![0u8; w * h * 3];
        for (i, v) in smooth.iter_mut().enumerate() {
            *v = ((i / (w * 3)) * 5 % 256) as u8;
        }
        for img in [noisy, smooth] {
            let (dw, dh, rgb) = decode_png(&encode_rgb(w, h, &img));
            assert_eq!((dw, dh), (w, h));
            assert_eq!(rgb, img);
        }
    }
}

fn px(c: &Canvas, x: usize, y: usize) -> [u8; 3] {
    let i = (y * c.width + x) * 3;
    [c.rgb[i], c.rgb[i + 1], c.rgb[i + 2]]
}

const FULL: [f64; 4] = [
    f64::NEG_INFINITY,
    f64::NEG_INFINITY,
    f64::INFINITY,
    f64::INFINITY,
];

#[test]
fn fill_coverage_is_exact_at_the_edges() {
    let mut c = Canvas::new(30, 10);
    let r = vec![[10.5, 2.0], [20.25, 2.0], [20.25, 8.0], [10.5, 8.0]];
    c.fill(&[r], [0, 0, 0], 1.0, FULL);
    assert_eq!(px(&c, 9, 5), [255; 3]);
    assert_eq!(px(&c, 10, 5), [128; 3], "half-covered pixel"); // 255·(1−0.5) = 127.5
    assert_eq!(px(&c, 15, 5), [0; 3]);
    assert_eq!(px(&c, 20, 5), [191; 3], "quarter-covered pixel"); // 255·0.75
    assert_eq!(px(&c, 15, 1), [255; 3]);
    assert_eq!(px(&c, 15, 8), [255; 3]);
    // A clip rectangle cuts it.
    let mut c = Canvas::new(30, 10);
    let r = vec![[0.0, 0.0], [30.0, 0.0], [30.0, 10.0], [0.0, 10.0]];
    c.fill(&[r], [0, 0, 0], 1.0, [5.0, 0.0, 25.0, 10.0]);
    assert_eq!(px(&c, 4, 5), [255; 3]);
    assert_eq!(px(&c, 5, 5), [0; 3]);
    assert_eq!(px(&c, 25, 5), [255; 3]);
}

#[test]
fn overlapping_strokes_are_a_union_not_a_sum() {
    // A polyline that doubles back over itself at half opacity: where its
    // segments overlap the ink must be as light as where they do not.
    let svg = "<svg width=\"100\" height=\"40\"><polyline points=\"10,20 90,20 50,20 50,35\" \
               fill=\"none\" stroke=\"#000000\" stroke-width=\"4\" stroke-opacity=\"0.5\"/></svg>";
    let c = render_svg(svg, 1.0).unwrap();
    assert_eq!(px(&c, 20, 20), px(&c, 70, 20), "single vs doubled part");
    assert_eq!(px(&c, 20, 20), [128; 3]);
    assert_eq!(px(&c, 50, 30), [128; 3], "the branch down");
    assert_eq!(px(&c, 20, 10), [255; 3]);
}

#[test]
fn unsupported_svg_is_an_error_that_names_it() {
    let e = render_svg(
        "<svg width=\"10\" height=\"10\"><ellipse cx=\"1\"/></svg>",
        1.0,
    )
    .err()
    .unwrap();
    assert!(e.contains("ellipse"), "{e}");
    let e = render_svg(
        "<svg width=\"10\" height=\"10\"><rect x=\"0\" y=\"0\" width=\"1\" height=\"1\" fill=\"red\"/></svg>",
        1.0,
    )
    .err()
    .unwrap();
    assert!(e.contains("red"), "{e}");
    assert!(render_svg("<g></g>", 1.0).is_err());
}

fn tmp(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("infra_png_{name}"));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

fn parse_hex(c: &str) -> [u8; 3] {
    let h = |i: usize| u8::from_str_radix(&c[i..i + 2], 16).unwrap();
    [h(1), h(3), h(5)]
}

#[test]
fn every_chart_kind_is_written_as_png_showing_its_data() {
    let d = tmp("charts");
    // A flat line at y = 5 over x ∈ [0, 10], with a band [4, 6].
    let n = 11;
    let x: Vec<f64> = (0..n).map(|i| i as f64).collect();
    let s = Series::new("flat", x.clone(), vec![5.0; n]).with_band(vec![4.0; n], vec![6.0; n]);
    let mut chart = Chart::new("title", "x", "y").with_series(s);
    chart.y_range = Some((0.0, 10.0));
    line_chart(&d.join("line.svg"), &chart).unwrap();
    let (w, h, rgb) = decode_png(&fs::read(d.join("line.png")).unwrap());
    let svg = fs::read_to_string(d.join("line.svg")).unwrap();
    let want = render_svg(&svg, uavmec::report::raster::PNG_SCALE).unwrap();
    assert_eq!((w, h, &rgb), (want.width, want.height, &want.rgb));
    assert_eq!(w as f64, chart.width * 2.0);
    // Plot frame: x0 = 72, width = chart.width − 72 − 170, y0 = 40,
    // height = chart.height − 92 (svg.rs's margins); the line sits at mid-height.
    let (fx, fw) = (72.0, chart.width - 242.0);
    let (fy, fh) = (40.0, chart.height - 92.0);
    let at = |sx: f64, sy: f64| px(&want, (sx * 2.0) as usize, (sy * 2.0) as usize);
    let line_colour = parse_hex(PALETTE[0]);
    let mid = at(fx + 0.37 * fw, fy + 0.5 * fh);
    for k in 0..3 {
        assert!(
            (mid[k] as i32 - line_colour[k] as i32).abs() <= 2,
            "line pixel {mid:?} vs {line_colour:?}"
        );
    }
    // Inside the band but off the line: a tint of the line colour.
    let band = at(fx + 0.37 * fw, fy + 0.45 * fh);
    assert!(band != [255; 3] && band != mid, "band pixel {band:?}");
    assert!(
        band.iter().all(|&v| v > 150),
        "band is a light tint: {band:?}"
    );
    // Far from the band: background.
    assert_eq!(at(fx + 0.37 * fw, fy + 0.15 * fh), [255; 3]);
    // The title is ink in the top margin.
    let title_ink = (0..(fy as usize * 2))
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .filter(|&(x, y)| px(&want, x, y) == [0; 3])
        .count();
    assert!(title_ink > 50, "title pixels: {title_ink}");

    let sc = ScatterChart {
        lines: vec![Polyline {
            name: "path".into(),
            points: vec![[0.0, 0.0], [10.0, 10.0]],
            colour: None,
        }],
        points: vec![PointSet {
            name: "users".into(),
            points: vec![[5.0, 5.0]],
            radius: Some(2.0),
            colour: Some(1),
        }],
        ..ScatterChart::new("scatter", "x (m)", "y (m)")
    };
    scatter_chart(&d.join("scatter.svg"), &sc).unwrap();
    let (_, _, rgb) = decode_png(&fs::read(d.join("scatter.png")).unwrap());
    assert!(
        rgb.chunks(3).any(|p| p == parse_hex(PALETTE[1])),
        "marker colour drawn"
    );

    let mut values = Array2::<f64>::zeros((4, 4));
    values[[0, 0]] = 1.0;
    let hm = HeatMap::new("heat", values, (0.0, 4.0), (0.0, 4.0));
    heat_map(&d.join("heat.svg"), &hm).unwrap();
    let (_, _, rgb) = decode_png(&fs::read(d.join("heat.png")).unwrap());
    let lo = parse_hex(&colour_scale(0.0));
    let hi = parse_hex(&colour_scale(1.0));
    assert!(rgb.chunks(3).any(|p| p == lo) && rgb.chunks(3).any(|p| p == hi));
}
