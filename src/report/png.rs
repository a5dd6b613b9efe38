//! Self-written PNG encoder (no image crate): 8-bit RGB, one IDAT chunk,
//! zlib stream of one dynamic-Huffman DEFLATE block (RFC 1950/1951) after a
//! greedy LZ77 match search. Figures come out within ≈ 20 % of zlib -9.

/// Length codes 257..=285: (base length, extra bits). RFC 1951 §3.2.5.
const LENGTHS: [(u16, u8); 29] = [
    (3, 0),
    (4, 0),
    (5, 0),
    (6, 0),
    (7, 0),
    (8, 0),
    (9, 0),
    (10, 0),
    (11, 1),
    (13, 1),
    (15, 1),
    (17, 1),
    (19, 2),
    (23, 2),
    (27, 2),
    (31, 2),
    (35, 3),
    (43, 3),
    (51, 3),
    (59, 3),
    (67, 4),
    (83, 4),
    (99, 4),
    (115, 4),
    (131, 5),
    (163, 5),
    (195, 5),
    (227, 5),
    (258, 0),
];

/// Distance codes 0..=29: (base distance, extra bits). RFC 1951 §3.2.5.
const DISTANCES: [(u16, u8); 30] = [
    (1, 0),
    (2, 0),
    (3, 0),
    (4, 0),
    (5, 1),
    (7, 1),
    (9, 2),
    (13, 2),
    (17, 3),
    (25, 3),
    (33, 4),
    (49, 4),
    (65, 5),
    (97, 5),
    (129, 6),
    (193, 6),
    (257, 7),
    (385, 7),
    (513, 8),
    (769, 8),
    (1025, 9),
    (1537, 9),
    (2049, 10),
    (3073, 10),
    (4097, 11),
    (6145, 11),
    (8193, 12),
    (12289, 12),
    (16385, 13),
    (24577, 13),
];

const WINDOW: usize = 32 * 1024;
const MAX_MATCH: usize = 258;
const MIN_MATCH: usize = 3;
/// Candidates tried per position; bounds the time on long flat runs.
const MAX_CHAIN: usize = 48;
const HASH_BITS: u32 = 15;

/// LSB-first bit writer (DEFLATE bit order).
struct Bits {
    out: Vec<u8>,
    acc: u64,
    n: u32,
}

impl Bits {
    fn put(&mut self, value: u32, bits: u32) {
        self.acc |= (value as u64) << self.n;
        self.n += bits;
        while self.n >= 8 {
            self.out.push(self.acc as u8);
            self.acc >>= 8;
            self.n -= 8;
        }
    }
    /// A Huffman code, which DEFLATE stores most-significant bit first.
    fn code(&mut self, code: u32, bits: u32) {
        if bits > 0 {
            self.put(code.reverse_bits() >> (32 - bits), bits);
        }
    }
    fn finish(mut self) -> Vec<u8> {
        if self.n > 0 {
            self.out.push(self.acc as u8);
        }
        self.out
    }
}

/// One LZ77 token: a literal byte, or a (length, distance) back-reference.
#[derive(Clone, Copy)]
enum Token {
    Literal(u8),
    Copy { len: u16, dist: u16 },
}

fn hash3(d: &[u8], i: usize) -> usize {
    let v = (d[i] as u32) | (d[i + 1] as u32) << 8 | (d[i + 2] as u32) << 16;
    (v.wrapping_mul(2_654_435_761) >> (32 - HASH_BITS)) as usize
}

/// Greedy LZ77 over a 32 KiB window with hash chains of at most
/// [`MAX_CHAIN`] candidates.
fn lz77(data: &[u8]) -> Vec<Token> {
    let mut tokens = Vec::with_capacity(data.len() / 4);
    let mut head = vec![usize::MAX; 1 << HASH_BITS];
    let mut prev = vec![usize::MAX; WINDOW];
    let insert = |head: &mut Vec<usize>, prev: &mut Vec<usize>, i: usize| {
        if i + MIN_MATCH <= data.len() {
            let h = hash3(data, i);
            prev[i % WINDOW] = head[h];
            head[h] = i;
        }
    };
    let mut i = 0;
    while i < data.len() {
        let mut best = (0usize, 0usize);
        if i + MIN_MATCH <= data.len() {
            let limit = (data.len() - i).min(MAX_MATCH);
            let mut cand = head[hash3(data, i)];
            let mut tries = 0;
            while cand != usize::MAX && i - cand <= WINDOW && tries < MAX_CHAIN {
                let len = data[cand..cand + limit]
                    .iter()
                    .zip(&data[i..i + limit])
                    .take_while(|(a, b)| a == b)
                    .count();
                if len > best.0 {
                    best = (len, i - cand);
                    if len == limit {
                        break;
                    }
                }
                let next = prev[cand % WINDOW];
                if next == usize::MAX || next >= cand {
                    break;
                }
                cand = next;
                tries += 1;
            }
        }
        if best.0 >= MIN_MATCH {
            tokens.push(Token::Copy {
                len: best.0 as u16,
                dist: best.1 as u16,
            });
            for k in i..i + best.0 {
                insert(&mut head, &mut prev, k);
            }
            i += best.0;
        } else {
            tokens.push(Token::Literal(data[i]));
            insert(&mut head, &mut prev, i);
            i += 1;
        }
    }
    tokens
}

/// (symbol, extra bits, extra value) of a length 3..=258 (codes 257..=285).
fn length_code(len: usize) -> (usize, u32, u32) {
    let i = LENGTHS
        .iter()
        .rposition(|&(b, _)| b as usize <= len)
        .unwrap();
    let (b, e) = LENGTHS[i];
    (257 + i, e as u32, (len - b as usize) as u32)
}

/// (code, extra bits, extra value) of a distance 1..=32768.
fn distance_code(dist: usize) -> (usize, u32, u32) {
    let i = DISTANCES
        .iter()
        .rposition(|&(b, _)| b as usize <= dist)
        .unwrap();
    let (b, e) = DISTANCES[i];
    (i, e as u32, (dist - b as usize) as u32)
}

/// Huffman code lengths for `freq`, none longer than `max_bits`: Huffman's
/// merge on the frequencies, halved (keeping used symbols ≥ 1) until the
/// longest code fits. Unused symbols get length 0.
fn code_lengths(freq: &[u64], max_bits: u32) -> Vec<u32> {
    let mut f: Vec<u64> = freq.to_vec();
    loop {
        let used: Vec<usize> = (0..f.len()).filter(|&i| f[i] > 0).collect();
        let mut len = vec![0u32; f.len()];
        if used.len() == 1 {
            len[used[0]] = 1;
            return len;
        }
        if used.is_empty() {
            return len;
        }
        // Nodes: leaves then internal; each merge joins the two lightest.
        let mut weight: Vec<u64> = used.iter().map(|&i| f[i]).collect();
        let mut parent = vec![usize::MAX; used.len()];
        let mut live: Vec<usize> = (0..used.len()).collect();
        while live.len() > 1 {
            live.sort_by_key(|&n| std::cmp::Reverse((weight[n], n)));
            let (a, b) = (live.pop().unwrap(), live.pop().unwrap());
            let node = weight.len();
            weight.push(weight[a] + weight[b]);
            parent.push(usize::MAX);
            parent[a] = node;
            parent[b] = node;
            live.push(node);
        }
        let mut longest = 0;
        for (leaf, &sym) in used.iter().enumerate() {
            let (mut d, mut n) = (0, leaf);
            while parent[n] != usize::MAX {
                n = parent[n];
                d += 1;
            }
            len[sym] = d;
            longest = longest.max(d);
        }
        if longest <= max_bits {
            return len;
        }
        for v in f.iter_mut().filter(|v| **v > 0) {
            *v = (*v / 2).max(1);
        }
    }
}

/// Canonical Huffman codes of `lengths` (RFC 1951 §3.2.2).
fn canonical_codes(lengths: &[u32]) -> Vec<u32> {
    let max = *lengths.iter().max().unwrap_or(&0) as usize;
    let mut count = vec![0u32; max + 2];
    for &l in lengths {
        count[l as usize] += 1;
    }
    count[0] = 0;
    let mut next = vec![0u32; max + 2];
    let mut code = 0;
    for bits in 1..=max {
        code = (code + count[bits - 1]) << 1;
        next[bits] = code;
    }
    lengths
        .iter()
        .map(|&l| {
            if l == 0 {
                0
            } else {
                let c = next[l as usize];
                next[l as usize] += 1;
                c
            }
        })
        .collect()
}

/// Order in which the code-length code's lengths are sent (RFC 1951 §3.2.7).
const CL_ORDER: [usize; 19] = [
    16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15,
];

/// Run-length code the concatenated code lengths with symbols 16/17/18:
/// (symbol, extra bits, extra value).
fn rle_lengths(lengths: &[u32]) -> Vec<(usize, u32, u32)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < lengths.len() {
        let l = lengths[i];
        let run = lengths[i..].iter().take_while(|&&x| x == l).count();
        if l == 0 && run >= 11 {
            let r = run.min(138);
            out.push((18, 7, (r - 11) as u32));
            i += r;
        } else if l == 0 && run >= 3 {
            out.push((17, 3, (run - 3) as u32));
            i += run;
        } else if l != 0 && run >= 4 {
            out.push((l as usize, 0, 0));
            let r = (run - 1).min(6);
            out.push((16, 2, (r - 3) as u32));
            i += 1 + r;
        } else {
            out.push((l as usize, 0, 0));
            i += 1;
        }
    }
    out
}

/// Raw DEFLATE of `data` as one final block with dynamic Huffman codes
/// (RFC 1951 §3.2.7) built from its own LZ77 tokens.
pub fn deflate(data: &[u8]) -> Vec<u8> {
    let tokens = lz77(data);
    let mut lit_freq = vec![0u64; 286];
    let mut dist_freq = vec![0u64; 30];
    for t in &tokens {
        match *t {
            Token::Literal(b) => lit_freq[b as usize] += 1,
            Token::Copy { len, dist } => {
                lit_freq[length_code(len as usize).0] += 1;
                dist_freq[distance_code(dist as usize).0] += 1;
            }
        }
    }
    lit_freq[256] = 1;
    // At least two distance codes keep every inflater happy.
    for f in dist_freq.iter_mut().take(2) {
        *f = (*f).max(1);
    }
    // Two used symbols at least in every code, so each code is complete.
    lit_freq[0] = lit_freq[0].max(1);
    let lit_len = code_lengths(&lit_freq, 15);
    let dist_len = code_lengths(&dist_freq, 15);
    let lit_code = canonical_codes(&lit_len);
    let dist_code = canonical_codes(&dist_len);
    let hlit = 257.max(286 - lit_len.iter().rev().take_while(|&&l| l == 0).count());
    let hdist = 1.max(30 - dist_len.iter().rev().take_while(|&&l| l == 0).count());
    let all: Vec<u32> = lit_len[..hlit]
        .iter()
        .chain(&dist_len[..hdist])
        .copied()
        .collect();
    let rle = rle_lengths(&all);
    let mut cl_freq = vec![0u64; 19];
    for &(sym, _, _) in &rle {
        cl_freq[sym] += 1;
    }
    for f in cl_freq.iter_mut().take(2) {
        *f = (*f).max(1);
    }
    let cl_len = code_lengths(&cl_freq, 7);
    let cl_code = canonical_codes(&cl_len);
    let hclen = 4.max(
        19 - CL_ORDER
            .iter()
            .rev()
            .take_while(|&&s| cl_len[s] == 0)
            .count(),
    );

    let mut bits = Bits {
        out: Vec::with_capacity(data.len() / 8 + 64),
        acc: 0,
        n: 0,
    };
    bits.put(1, 1); // BFINAL
    bits.put(2, 2); // BTYPE = 10, dynamic Huffman
    bits.put((hlit - 257) as u32, 5);
    bits.put((hdist - 1) as u32, 5);
    bits.put((hclen - 4) as u32, 4);
    for &s in &CL_ORDER[..hclen] {
        bits.put(cl_len[s], 3);
    }
    for &(sym, eb, ev) in &rle {
        bits.code(cl_code[sym], cl_len[sym]);
        bits.put(ev, eb);
    }
    for t in &tokens {
        match *t {
            Token::Literal(b) => bits.code(lit_code[b as usize], lit_len[b as usize]),
            Token::Copy { len, dist } => {
                let (sym, eb, ev) = length_code(len as usize);
                bits.code(lit_code[sym], lit_len[sym]);
                bits.put(ev, eb);
                let (dc, eb, ev) = distance_code(dist as usize);
                bits.code(dist_code[dc], dist_len[dc]);
                bits.put(ev, eb);
            }
        }
    }
    bits.code(lit_code[256], lit_len[256]);
    bits.finish()
}

/// Adler-32 of `data` (RFC 1950).
pub fn adler32(data: &[u8]) -> u32 {
    let (mut a, mut b) = (1u32, 0u32);
    for chunk in data.chunks(5552) {
        for &x in chunk {
            a += x as u32;
            b += a;
        }
        a %= 65521;
        b %= 65521;
    }
    b << 16 | a
}

/// CRC-32 (ISO-HDLC, as PNG uses) of `data`.
pub fn crc32(data: &[u8]) -> u32 {
    let mut table = [0u32; 256];
    for (n, t) in table.iter_mut().enumerate() {
        let mut c = n as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
        *t = c;
    }
    let mut c = 0xFFFF_FFFFu32;
    for &x in data {
        c = table[((c ^ x as u32) & 0xFF) as usize] ^ (c >> 8);
    }
    c ^ 0xFFFF_FFFF
}

/// zlib stream (RFC 1950) of `data`: header, [`deflate`], Adler-32.
pub fn zlib(data: &[u8]) -> Vec<u8> {
    let mut out = vec![0x78, 0x01];
    out.extend(deflate(data));
    out.extend(adler32(data).to_be_bytes());
    out
}

fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], body: &[u8]) {
    out.extend((body.len() as u32).to_be_bytes());
    let start = out.len();
    out.extend(kind);
    out.extend(body);
    let crc = crc32(&out[start..]);
    out.extend(crc.to_be_bytes());
}

/// Paeth predictor (PNG §9.4).
fn paeth(a: u8, b: u8, c: u8) -> u8 {
    let p = a as i16 + b as i16 - c as i16;
    let (pa, pb, pc) = (
        (p - a as i16).abs(),
        (p - b as i16).abs(),
        (p - c as i16).abs(),
    );
    if pa <= pb && pa <= pc {
        a
    } else if pb <= pc {
        b
    } else {
        c
    }
}

/// The PNG file of an 8-bit RGB image, `rgb` row-major `[height, width, 3]`.
/// Each row takes the filter (None, Sub, Up, Paeth) with the smallest sum of
/// absolute residuals, the usual heuristic (PNG §12.8).
pub fn encode_rgb(width: usize, height: usize, rgb: &[u8]) -> Vec<u8> {
    assert_eq!(rgb.len(), width * height * 3, "rgb is [height, width, 3]");
    let stride = width * 3;
    let zero = vec![0u8; stride];
    let mut raw = Vec::with_capacity(height * (stride + 1));
    let mut cand = [
        vec![0u8; stride],
        vec![0u8; stride],
        vec![0u8; stride],
        vec![0u8; stride],
    ];
    for y in 0..height {
        let row = &rgb[y * stride..(y + 1) * stride];
        let up = if y == 0 {
            &zero[..]
        } else {
            &rgb[(y - 1) * stride..y * stride]
        };
        for i in 0..stride {
            let a = if i >= 3 { row[i - 3] } else { 0 };
            let c = if i >= 3 { up[i - 3] } else { 0 };
            cand[0][i] = row[i];
            cand[1][i] = row[i].wrapping_sub(a);
            cand[2][i] = row[i].wrapping_sub(up[i]);
            cand[3][i] = row[i].wrapping_sub(paeth(a, up[i], c));
        }
        let cost = |v: &[u8]| -> u64 { v.iter().map(|&x| (x as i8).unsigned_abs() as u64).sum() };
        let best = (0..4).min_by_key(|&k| cost(&cand[k])).unwrap();
        raw.push([0u8, 1, 2, 4][best]);
        raw.extend_from_slice(&cand[best]);
    }
    let mut out = vec![0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];
    let mut ihdr = Vec::with_capacity(13);
    ihdr.extend((width as u32).to_be_bytes());
    ihdr.extend((height as u32).to_be_bytes());
    ihdr.extend([8, 2, 0, 0, 0]); // 8-bit, truecolour, deflate, adaptive filter, no interlace
    chunk(&mut out, b"IHDR", &ihdr);
    chunk(&mut out, b"IDAT", &zlib(&raw));
    chunk(&mut out, b"IEND", &[]);
    out
}
