//! PNG copies of our SVG figures: a rasteriser for exactly the SVG subset
//! [`super::svg`] writes (`rect line polyline polygon circle text g defs
//! clipPath`), so each PNG shows what its SVG shows. Shapes are filled with
//! non-zero winding and anti-aliased (4 sub-scanlines, exact horizontal
//! coverage); strokes become polygons; text uses the bitmap [`super::font`].
//! Anything outside the subset is an error, not a silent omission.

use super::{font, png};
use std::collections::HashMap;

/// Pixels per SVG unit in the PNGs we write (2 = "retina").
pub const PNG_SCALE: f64 = 2.0;
const SUB: usize = 4;

/// An RGB canvas, row-major `[height, width, 3]`.
pub struct Canvas {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Pixels, `[height, width, 3]`.
    pub rgb: Vec<u8>,
}

/// Axis-aligned clip rectangle in pixels, `[x0, y0, x1, y1)`.
type Clip = [f64; 4];

impl Canvas {
    /// A white canvas.
    pub fn new(width: usize, height: usize) -> Self {
        Canvas {
            width,
            height,
            rgb: vec![255; width * height * 3],
        }
    }

    fn blend(&mut self, x: usize, y: usize, c: [u8; 3], a: f64) {
        let i = (y * self.width + x) * 3;
        for (v, &target) in self.rgb[i..i + 3].iter_mut().zip(&c) {
            let old = *v as f64;
            *v = (old + (target as f64 - old) * a).round() as u8;
        }
    }

    /// Fill the union of closed `rings` (pixel coordinates) by non-zero
    /// winding with colour `c` at opacity `alpha`, inside `clip`.
    pub fn fill(&mut self, rings: &[Vec<[f64; 2]>], c: [u8; 3], alpha: f64, clip: Clip) {
        let mut edges: Vec<[f64; 5]> = Vec::new(); // x0, y0, x1, y1, winding
        let (mut ylo, mut yhi) = (f64::INFINITY, f64::NEG_INFINITY);
        for ring in rings {
            for k in 0..ring.len() {
                let (p, q) = (ring[k], ring[(k + 1) % ring.len()]);
                if p[1] == q[1]
                    || !(p[0].is_finite()
                        && p[1].is_finite()
                        && q[0].is_finite()
                        && q[1].is_finite())
                {
                    continue;
                }
                let e = if p[1] < q[1] {
                    [p[0], p[1], q[0], q[1], 1.0]
                } else {
                    [q[0], q[1], p[0], p[1], -1.0]
                };
                ylo = ylo.min(e[1]);
                yhi = yhi.max(e[3]);
                edges.push(e);
            }
        }
        if edges.is_empty() {
            return;
        }
        let cx0 = clip[0].max(0.0);
        let cx1 = clip[2].min(self.width as f64);
        let r0 = ylo.max(clip[1]).max(0.0).floor() as usize;
        let r1 =
            (yhi.min(clip[3]).min(self.height as f64).ceil().max(0.0) as usize).min(self.height);
        if r0 >= r1 || cx0 >= cx1 {
            return;
        }
        // Edges bucketed by the first pixel row they touch.
        let mut starts: Vec<Vec<usize>> = vec![Vec::new(); r1 - r0];
        for (i, e) in edges.iter().enumerate() {
            let r = (e[1].floor().max(r0 as f64) as usize).min(r1 - 1);
            if e[3] > r0 as f64 {
                starts[r - r0].push(i);
            }
        }
        let mut active: Vec<usize> = Vec::new();
        let mut cov = vec![0.0f64; self.width + 1];
        let mut cross: Vec<(f64, f64)> = Vec::new();
        for row in r0..r1 {
            active.extend(starts[row - r0].iter().copied());
            active.retain(|&i| edges[i][3] > row as f64);
            if active.is_empty() {
                continue;
            }
            let (mut xmin, mut xmax) = (usize::MAX, 0usize);
            for s in 0..SUB {
                let y = row as f64 + (s as f64 + 0.5) / SUB as f64;
                if y < clip[1] || y >= clip[3] {
                    continue;
                }
                cross.clear();
                for &i in &active {
                    let e = &edges[i];
                    if y >= e[1] && y < e[3] {
                        let x = e[0] + (y - e[1]) / (e[3] - e[1]) * (e[2] - e[0]);
                        cross.push((x, e[4]));
                    }
                }
                cross.sort_by(|a, b| a.0.total_cmp(&b.0));
                let mut wind = 0.0;
                for k in 0..cross.len() {
                    wind += cross[k].1;
                    if wind != 0.0 && k + 1 < cross.len() {
                        let xa = cross[k].0.max(cx0);
                        let xb = cross[k + 1].0.min(cx1);
                        if xb > xa {
                            let (ia, ib) = (xa.floor() as usize, xb.floor() as usize);
                            xmin = xmin.min(ia);
                            xmax = xmax.max(ib);
                            let w = 1.0 / SUB as f64;
                            if ia == ib {
                                cov[ia] += (xb - xa) * w;
                            } else {
                                cov[ia] += (ia as f64 + 1.0 - xa) * w;
                                for c in &mut cov[ia + 1..ib] {
                                    *c += w;
                                }
                                cov[ib] += (xb - ib as f64) * w;
                            }
                        }
                    }
                }
            }
            if xmin == usize::MAX {
                continue;
            }
            let last = xmax.min(self.width - 1);
            for (x, &cv) in cov.iter().enumerate().take(last + 1).skip(xmin) {
                let a = cv.min(1.0);
                if a > 0.0 {
                    self.blend(x, row, c, a * alpha);
                }
            }
            for v in &mut cov[xmin..=xmax.min(self.width)] {
                *v = 0.0;
            }
        }
    }

    /// Solid axis-aligned box of whole pixels `[x, x+w) × [y, y+h)`.
    fn fill_box(&mut self, x: i64, y: i64, w: i64, h: i64, c: [u8; 3], clip: Clip) {
        let x0 = x.max(clip[0].ceil() as i64).max(0);
        let y0 = y.max(clip[1].ceil() as i64).max(0);
        let x1 = (x + w).min(clip[2].floor() as i64).min(self.width as i64);
        let y1 = (y + h).min(clip[3].floor() as i64).min(self.height as i64);
        for yy in y0..y1 {
            for xx in x0..x1 {
                self.blend(xx as usize, yy as usize, c, 1.0);
            }
        }
    }

    /// Text in the bitmap font; `(x, y)` is the anchor on the baseline,
    /// `anchor` ∈ {start, middle, end}, `quarter_turns` clockwise rotations
    /// (−1 = reads bottom to top) about the anchor.
    #[allow(clippy::too_many_arguments)]
    pub fn text(
        &mut self,
        s: &str,
        x: f64,
        y: f64,
        size_px: f64,
        anchor: &str,
        quarter_turns: i32,
        c: [u8; 3],
        clip: Clip,
    ) {
        let u = (size_px / 10.0).round().max(1.0) as i64; // cap height 7u ≈ 0.7 em
        let n = s.chars().count() as i64;
        let width = n * (font::WIDTH as i64 + 1) * u - u;
        let start = match anchor {
            "middle" => -width / 2,
            "end" => -width,
            _ => 0,
        };
        let (ax, ay) = (x.round() as i64, y.round() as i64);
        for (k, ch) in s.chars().enumerate() {
            let g = font::glyph(ch);
            let gx = start + k as i64 * (font::WIDTH as i64 + 1) * u;
            for (r, row) in g.iter().enumerate() {
                for (col, &ink) in row.iter().enumerate() {
                    if !ink {
                        continue;
                    }
                    // Text-local pixel box: along the baseline dx, down dy.
                    let dx = gx + col as i64 * u;
                    let dy = (r as i64 - font::ASCENT as i64) * u;
                    let (px, py, w, h) = match quarter_turns.rem_euclid(4) {
                        0 => (ax + dx, ay + dy, u, u),
                        3 => (ax + dy, ay - dx - u, u, u),
                        1 => (ax - dy - u, ay + dx, u, u),
                        _ => (ax - dx - u, ay - dy - u, u, u),
                    };
                    self.fill_box(px, py, w, h, c, clip);
                }
            }
        }
    }

    /// The canvas as a PNG file.
    pub fn to_png(&self) -> Vec<u8> {
        png::encode_rgb(self.width, self.height, &self.rgb)
    }
}

/// Closed polygon approximating a circle.
fn circle(cx: f64, cy: f64, r: f64, reverse: bool) -> Vec<[f64; 2]> {
    let n = ((r * 1.5).ceil() as usize).clamp(12, 256);
    let mut v: Vec<[f64; 2]> = (0..n)
        .map(|k| {
            let t = k as f64 / n as f64 * std::f64::consts::TAU;
            [cx + r * t.cos(), cy + r * t.sin()]
        })
        .collect();
    if reverse {
        v.reverse();
    }
    v
}

fn signed_area(r: &[[f64; 2]]) -> f64 {
    (0..r.len())
        .map(|k| {
            let (p, q) = (r[k], r[(k + 1) % r.len()]);
            p[0] * q[1] - q[0] * p[1]
        })
        .sum::<f64>()
        / 2.0
}

/// Rings whose union is the stroke of the open path `pts` at width `w`:
/// one positively wound quad per segment and a disc at each inner vertex,
/// so overlaps never cancel under non-zero winding.
fn stroke_rings(pts: &[[f64; 2]], w: f64, closed: bool) -> Vec<Vec<[f64; 2]>> {
    let mut rings = Vec::new();
    let h = w / 2.0;
    let m = pts.len();
    let segs = if closed { m } else { m.saturating_sub(1) };
    for k in 0..segs {
        let (p, q) = (pts[k], pts[(k + 1) % m]);
        let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
        let len = (dx * dx + dy * dy).sqrt();
        if len == 0.0 {
            continue;
        }
        let (nx, ny) = (-dy / len * h, dx / len * h);
        let mut quad = vec![
            [p[0] + nx, p[1] + ny],
            [q[0] + nx, q[1] + ny],
            [q[0] - nx, q[1] - ny],
            [p[0] - nx, p[1] - ny],
        ];
        if signed_area(&quad) < 0.0 {
            quad.reverse();
        }
        rings.push(quad);
    }
    if w >= 1.5 {
        let inner = if closed { 0..m } else { 1..m.saturating_sub(1) };
        for k in inner {
            let mut d = circle(pts[k][0], pts[k][1], h, false);
            d.truncate(d.len().min(12));
            if signed_area(&d) < 0.0 {
                d.reverse();
            }
            rings.push(d);
        }
    }
    rings
}

/// Split a path into its dashes for `stroke-dasharray` (pixel lengths).
fn dashes(pts: &[[f64; 2]], pattern: &[f64]) -> Vec<Vec<[f64; 2]>> {
    let total: f64 = pattern.iter().sum();
    if pattern.is_empty() || total <= 0.0 {
        return vec![pts.to_vec()];
    }
    let mut out = Vec::new();
    let mut cur: Vec<[f64; 2]> = Vec::new();
    let (mut idx, mut left) = (0usize, pattern[0]);
    for k in 0..pts.len().saturating_sub(1) {
        let (mut p, q) = (pts[k], pts[k + 1]);
        let mut seg = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt();
        while seg > 0.0 {
            let step = left.min(seg);
            let t = step / seg;
            let np = [p[0] + (q[0] - p[0]) * t, p[1] + (q[1] - p[1]) * t];
            if idx % 2 == 0 {
                if cur.is_empty() {
                    cur.push(p);
                }
                cur.push(np);
            }
            p = np;
            seg -= step;
            left -= step;
            if left <= 1e-12 {
                if idx % 2 == 0 && cur.len() > 1 {
                    out.push(std::mem::take(&mut cur));
                }
                cur.clear();
                idx = (idx + 1) % pattern.len().max(2);
                left = pattern[idx % pattern.len()];
            }
        }
    }
    if cur.len() > 1 {
        out.push(cur);
    }
    out
}

/// Parse `#rrggbb`, `#rgb` and the few names our SVG uses; `None` = no paint.
fn colour(v: &str) -> Result<Option<[u8; 3]>, String> {
    let hex = |s: &str| u8::from_str_radix(s, 16).map_err(|_| format!("bad colour {v:?}"));
    match v {
        "none" => Ok(None),
        "black" => Ok(Some([0, 0, 0])),
        "white" => Ok(Some([255, 255, 255])),
        _ if v.len() == 7 && v.starts_with('#') => {
            Ok(Some([hex(&v[1..3])?, hex(&v[3..5])?, hex(&v[5..7])?]))
        }
        _ if v.len() == 4 && v.starts_with('#') => {
            let d = |i: usize| hex(&v[i..i + 1]).map(|x| x * 17);
            Ok(Some([d(1)?, d(2)?, d(3)?]))
        }
        _ => Err(format!("unsupported colour {v:?}")),
    }
}

fn unescape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut rest = s;
    while let Some(i) = rest.find('&') {
        out.push_str(&rest[..i]);
        let tail = &rest[i..];
        let end = tail.find(';').unwrap_or(0);
        let ent = &tail[1..end.max(1)];
        let ch = match ent {
            "amp" => Some('&'),
            "lt" => Some('<'),
            "gt" => Some('>'),
            "quot" => Some('"'),
            "apos" => Some('\''),
            _ if ent.starts_with("#x") => u32::from_str_radix(&ent[2..], 16)
                .ok()
                .and_then(char::from_u32),
            _ if ent.starts_with('#') => ent[1..].parse().ok().and_then(char::from_u32),
            _ => None,
        };
        match (ch, end) {
            (Some(c), e) if e > 0 => {
                out.push(c);
                rest = &tail[e + 1..];
            }
            _ => {
                out.push('&');
                rest = &tail[1..];
            }
        }
    }
    out.push_str(rest);
    out
}

/// A start tag: element name, attributes, whether it closes itself.
type Tag = (String, Vec<(String, String)>, bool);

/// Parse the inside of one start tag.
fn parse_tag(t: &str) -> Result<Tag, String> {
    let self_closing = t.ends_with('/');
    let t = t.trim_end_matches('/');
    let name_end = t.find(|c: char| c.is_whitespace()).unwrap_or(t.len());
    let name = t[..name_end].to_string();
    let mut attrs = Vec::new();
    let mut rest = t[name_end..].trim_start();
    while !rest.is_empty() {
        let eq = rest
            .find('=')
            .ok_or_else(|| format!("<{name}>: attribute without value near {rest:?}"))?;
        let key = rest[..eq].trim().to_string();
        let after = rest[eq + 1..].trim_start();
        let q = after.chars().next().filter(|c| *c == '"' || *c == '\'');
        let q = q.ok_or_else(|| format!("<{name}>: unquoted attribute {key}"))?;
        let close = after[1..]
            .find(q)
            .ok_or_else(|| format!("<{name}>: unterminated attribute {key}"))?;
        attrs.push((key, unescape(&after[1..1 + close])));
        rest = after[close + 2..].trim_start();
    }
    Ok((name, attrs, self_closing))
}

/// Paint state inherited through `<svg>` and `<g>`.
#[derive(Clone)]
struct Style {
    fill: Option<[u8; 3]>,
    stroke: Option<[u8; 3]>,
    stroke_width: f64,
    fill_opacity: f64,
    stroke_opacity: f64,
    dash: Vec<f64>,
    font_size: f64,
    anchor: String,
    clip: Clip,
}

fn num(v: &str, what: &str) -> Result<f64, String> {
    v.trim()
        .parse::<f64>()
        .map_err(|_| format!("bad number {v:?} in {what}"))
}

fn points(v: &str) -> Result<Vec<[f64; 2]>, String> {
    let vals: Vec<f64> = v
        .split(|c: char| c == ',' || c.is_whitespace())
        .filter(|s| !s.is_empty())
        .map(|s| num(s, "points"))
        .collect::<Result<_, _>>()?;
    if !vals.len().is_multiple_of(2) {
        return Err("odd number of values in points".into());
    }
    Ok(vals.chunks(2).map(|c| [c[0], c[1]]).collect())
}

/// `rotate(a cx cy)` with `a` a multiple of 90°: (quarter turns, cx, cy).
fn rotation(v: &str) -> Result<(i32, f64, f64), String> {
    let inner = v
        .trim()
        .strip_prefix("rotate(")
        .and_then(|s| s.strip_suffix(')'))
        .ok_or_else(|| format!("unsupported transform {v:?}"))?;
    let n: Vec<f64> = inner
        .split(|c: char| c == ',' || c.is_whitespace())
        .filter(|s| !s.is_empty())
        .map(|s| num(s, "transform"))
        .collect::<Result<_, _>>()?;
    let (a, cx, cy) = match n.as_slice() {
        [a] => (*a, 0.0, 0.0),
        [a, x, y] => (*a, *x, *y),
        _ => return Err(format!("unsupported transform {v:?}")),
    };
    if (a / 90.0).fract() != 0.0 {
        return Err(format!("only quarter-turn rotations are supported: {v:?}"));
    }
    Ok(((a / 90.0) as i32, cx, cy))
}

/// Rasterise one SVG document of the subset [`super::svg`] writes, at
/// `scale` pixels per SVG unit.
pub fn render_svg(svg: &str, scale: f64) -> Result<Canvas, String> {
    let mut canvas: Option<Canvas> = None;
    let mut stack: Vec<Style> = Vec::new();
    let mut clips: HashMap<String, Clip> = HashMap::new();
    let mut clip_id: Option<String> = None;
    let mut rest = svg;
    let full: Clip = [
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::INFINITY,
    ];
    while let Some(lt) = rest.find('<') {
        rest = &rest[lt..];
        if rest.starts_with("<?") {
            let e = rest.find("?>").ok_or("unterminated <?")?;
            rest = &rest[e + 2..];
            continue;
        }
        let gt = rest.find('>').ok_or("unterminated tag")?;
        let tag = &rest[1..gt];
        rest = &rest[gt + 1..];
        if let Some(name) = tag.strip_prefix('/') {
            match name.trim() {
                "g" | "svg" => {
                    stack.pop();
                }
                "clipPath" => clip_id = None,
                "defs" | "text" => {}
                other => return Err(format!("unexpected </{other}>")),
            }
            continue;
        }
        let (name, attrs, self_closing) = parse_tag(tag)?;
        let get = |k: &str| attrs.iter().find(|(a, _)| a == k).map(|(_, v)| v.as_str());
        let f = |k: &str| -> Result<f64, String> {
            num(get(k).ok_or_else(|| format!("<{name}> lacks {k}"))?, k)
        };
        let mut st = match stack.last() {
            Some(s) => s.clone(),
            None => Style {
                fill: Some([0, 0, 0]),
                stroke: None,
                stroke_width: 1.0,
                fill_opacity: 1.0,
                stroke_opacity: 1.0,
                dash: Vec::new(),
                font_size: 16.0,
                anchor: "start".into(),
                clip: full,
            },
        };
        for (k, v) in &attrs {
            match k.as_str() {
                "fill" => st.fill = colour(v)?,
                "stroke" => st.stroke = colour(v)?,
                "stroke-width" => st.stroke_width = num(v, k)?,
                "fill-opacity" => st.fill_opacity = num(v, k)?,
                "stroke-opacity" => st.stroke_opacity = num(v, k)?,
                "stroke-dasharray" => {
                    st.dash = v
                        .split(|c: char| c == ',' || c.is_whitespace())
                        .filter(|s| !s.is_empty())
                        .map(|s| num(s, k))
                        .collect::<Result<_, _>>()?
                }
                "font-size" => st.font_size = num(v, k)?,
                "text-anchor" => st.anchor = v.clone(),
                "clip-path" => {
                    let id = v
                        .strip_prefix("url(#")
                        .and_then(|s| s.strip_suffix(')'))
                        .ok_or_else(|| format!("unsupported clip-path {v:?}"))?;
                    st.clip = *clips
                        .get(id)
                        .ok_or_else(|| format!("clip-path #{id} used before it is defined"))?;
                }
                _ => {}
            }
        }
        let s = scale;
        let paint = |st: &Style| (st.fill, st.stroke);
        match name.as_str() {
            "svg" => {
                let (w, h) = (f("width")?, f("height")?);
                canvas = Some(Canvas::new(
                    (w * s).round() as usize,
                    (h * s).round() as usize,
                ));
                stack.push(st);
            }
            "g" => {
                if !self_closing {
                    stack.push(st);
                }
            }
            "defs" => {}
            "clipPath" => clip_id = Some(get("id").ok_or("<clipPath> lacks id")?.to_string()),
            _ => {
                let cv = canvas.as_mut().ok_or("drawing before <svg>")?;
                if let (Some(id), "rect") = (&clip_id, name.as_str()) {
                    let (x, y, w, h) = (f("x")?, f("y")?, f("width")?, f("height")?);
                    clips.insert(id.clone(), [x * s, y * s, (x + w) * s, (y + h) * s]);
                    continue;
                }
                let (fill, stroke) = paint(&st);
                let sw = st.stroke_width * s;
                let dash: Vec<f64> = st.dash.iter().map(|d| d * s).collect();
                let outline = |cv: &mut Canvas, path: Vec<[f64; 2]>, closed: bool| {
                    if let Some(c) = stroke {
                        let mut rings = Vec::new();
                        if dash.is_empty() {
                            rings = stroke_rings(&path, sw, closed);
                        } else {
                            let mut p = path.clone();
                            if closed {
                                p.push(path[0]);
                            }
                            for d in dashes(&p, &dash) {
                                rings.extend(stroke_rings(&d, sw, false));
                            }
                        }
                        cv.fill(&rings, c, st.stroke_opacity, st.clip);
                    }
                };
                match name.as_str() {
                    "rect" => {
                        let (x, y, w, h) =
                            (f("x")? * s, f("y")? * s, f("width")? * s, f("height")? * s);
                        let r = vec![[x, y], [x + w, y], [x + w, y + h], [x, y + h]];
                        if let Some(c) = fill {
                            cv.fill(std::slice::from_ref(&r), c, st.fill_opacity, st.clip);
                        }
                        outline(cv, r, true);
                    }
                    "line" => {
                        let p = vec![[f("x1")? * s, f("y1")? * s], [f("x2")? * s, f("y2")? * s]];
                        outline(cv, p, false);
                    }
                    "polyline" | "polygon" => {
                        let p: Vec<[f64; 2]> = points(get("points").unwrap_or(""))?
                            .into_iter()
                            .map(|[x, y]| [x * s, y * s])
                            .collect();
                        let closed = name == "polygon";
                        if let Some(c) = fill {
                            cv.fill(std::slice::from_ref(&p), c, st.fill_opacity, st.clip);
                        }
                        outline(cv, p, closed);
                    }
                    "circle" => {
                        let (cx, cy, r) = (f("cx")? * s, f("cy")? * s, f("r")? * s);
                        if let Some(c) = fill {
                            cv.fill(&[circle(cx, cy, r, false)], c, st.fill_opacity, st.clip);
                        }
                        outline(cv, circle(cx, cy, r, false), true);
                    }
                    "text" => {
                        let end = rest.find("</text>").ok_or("unterminated <text>")?;
                        let body = unescape(&rest[..end]);
                        rest = &rest[end..];
                        let (x, y) = (f("x")? * s, f("y")? * s);
                        let (turns, rx, ry) = match get("transform") {
                            Some(t) => rotation(t)?,
                            None => (0, x / s, y / s),
                        };
                        if turns != 0 && ((rx * s - x).abs() > 1e-6 || (ry * s - y).abs() > 1e-6) {
                            return Err("rotated text must rotate about its own anchor".into());
                        }
                        let c = fill.unwrap_or([0, 0, 0]);
                        cv.text(&body, x, y, st.font_size * s, &st.anchor, turns, c, st.clip);
                    }
                    other => return Err(format!("unsupported SVG element <{other}>")),
                }
            }
        }
    }
    canvas.ok_or_else(|| "no <svg> element".into())
}

/// The PNG file of an SVG document of our subset, at [`PNG_SCALE`].
pub fn svg_to_png(svg: &str) -> Result<Vec<u8>, String> {
    Ok(render_svg(svg, PNG_SCALE)?.to_png())
}
