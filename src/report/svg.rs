//! SVG figures written by hand (a few hundred lines of markup; `resvg`
//! draws their PNG copies, [`super::raster`]): line charts with shaded bands
//! (Fig. 6–8, 11–15), scatter / trajectory plots (Fig. 9, the trade-off) and
//! heat maps with a colour bar (Fig. 10). Every series takes its colour and
//! line style from [`super::style`]; the legend sits right of the plot in a
//! column as wide as its longest entry (measured in the bundled font), so it
//! is never cut off; a caption under the x label says what the band and the
//! smoothing are. Non-finite points are skipped (a line is broken there);
//! every coordinate written is finite; text is XML-escaped.

use super::files::atomic_write;
use super::raster::text_width;
use super::style::{assign, Style};
use ndarray::Array2;
use std::fmt::Write as _;
use std::io;
use std::path::Path;

const LEFT: f64 = 72.0;
const TOP: f64 = 40.0;
const BOTTOM: f64 = 52.0;
/// Gap between the plot and the legend column, and the canvas's right margin.
const GAP: f64 = 14.0;
const TITLE_SIZE: f64 = 15.0;
const TEXT_SIZE: f64 = 11.0;
const LINE_H: f64 = 18.0;
const CAPTION_H: f64 = 15.0;

/// Marker shapes at measured points, cycled by series index.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Marker {
    /// Filled circle.
    Circle,
    /// Filled square.
    Square,
    /// Filled upward triangle.
    Triangle,
    /// Filled diamond.
    Diamond,
    /// Filled downward triangle.
    TriangleDown,
}

/// The marker shapes, in the order series take them.
pub const MARKERS: [Marker; 5] = [
    Marker::Circle,
    Marker::Square,
    Marker::Triangle,
    Marker::Diamond,
    Marker::TriangleDown,
];

/// One named line `y(x)` with an optional shaded band `[lo, hi]` per point.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series {
    /// Legend name (also the key of its style, [`super::style`]).
    pub name: String,
    /// x values `[n]`.
    pub x: Vec<f64>,
    /// y values `[n]`.
    pub y: Vec<f64>,
    /// Optional band (lower `[n]`, upper `[n]`), drawn shaded behind the line.
    pub band: Option<(Vec<f64>, Vec<f64>)>,
    /// Draw a marker at every point (the measured points of a sweep).
    pub markers: bool,
}

impl Series {
    /// A series without a band.
    pub fn new(name: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Self {
        Self {
            name: name.into(),
            x,
            y,
            band: None,
            markers: false,
        }
    }

    /// Add the band `y ± spread` (`spread` `[n]`, e.g. the std over seeds).
    pub fn with_spread(mut self, spread: &[f64]) -> Self {
        let lo = self.y.iter().zip(spread).map(|(y, s)| y - s).collect();
        let hi = self.y.iter().zip(spread).map(|(y, s)| y + s).collect();
        self.band = Some((lo, hi));
        self
    }

    /// Add an explicit band (e.g. a bootstrap CI), `lo`, `hi` `[n]`.
    pub fn with_band(mut self, lo: Vec<f64>, hi: Vec<f64>) -> Self {
        self.band = Some((lo, hi));
        self
    }

    /// Mark every point.
    pub fn with_markers(mut self) -> Self {
        self.markers = true;
        self
    }
}

/// A line chart: several series over x.
#[derive(Clone, Debug, PartialEq)]
pub struct Chart {
    /// Title above the plot.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// Fixed y range; `None` = fit the data (rounded to nice ticks).
    pub y_range: Option<(f64, f64)>,
    /// Values the quantity can take (e.g. `(0, 100)` for a percentage,
    /// `(0, ∞)` for a count): bands are clipped to it and a fitted axis
    /// never leaves it.
    pub y_bounds: (f64, f64),
    /// Lines under the x label: what the band is, what the smoothing is.
    pub caption: Vec<String>,
    /// x offset between neighbouring series, data units (0 = none): series
    /// `k` of `n` is drawn at `x + (k − (n − 1) / 2) · dodge`, so points that
    /// coincide stay visible side by side.
    pub dodge: f64,
    /// Width of the canvas without the legend column, px.
    pub width: f64,
    /// Height of the canvas without the caption, px.
    pub height: f64,
}

impl Chart {
    /// An empty chart (plot area 516×348 px).
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            y_range: None,
            y_bounds: (f64::NEG_INFINITY, f64::INFINITY),
            caption: Vec::new(),
            dodge: 0.0,
            width: 602.0,
            height: 440.0,
        }
    }

    /// Add a series.
    pub fn with_series(mut self, s: Series) -> Self {
        self.series.push(s);
        self
    }

    /// Add a caption line.
    pub fn with_caption(mut self, line: impl Into<String>) -> Self {
        self.caption.push(line.into());
        self
    }

    /// Set [`Chart::y_bounds`].
    pub fn with_bounds(mut self, lo: f64, hi: f64) -> Self {
        self.y_bounds = (lo, hi);
        self
    }
}

/// Named points (e.g. UAV start positions), optionally each with a circle of
/// `radius` in data units (e.g. the coverage radius) and a text label.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointSet {
    /// Legend name (empty = no legend entry).
    pub name: String,
    /// Points `[n][x, y]`.
    pub points: Vec<[f64; 2]>,
    /// Circle radius around each point, data units.
    pub radius: Option<f64>,
    /// Colour (`#rrggbb`); `None` = the style table's for `name`.
    pub colour: Option<String>,
    /// Text beside each point (`[n]` or empty), e.g. the trade-off's w1.
    pub labels: Vec<String>,
}

/// A named polyline (e.g. one UAV's trajectory).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Polyline {
    /// Legend name (empty = no legend entry).
    pub name: String,
    /// Vertices `[n][x, y]`.
    pub points: Vec<[f64; 2]>,
    /// Colour (`#rrggbb`); `None` = the style table's for `name`.
    pub colour: Option<String>,
}

/// A scatter / trajectory plot (Fig. 9, the trade-off).
#[derive(Clone, Debug, PartialEq)]
pub struct ScatterChart {
    /// Title.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// Fixed x range (e.g. `(0, L)`); `None` = fit.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range; `None` = fit.
    pub y_range: Option<(f64, f64)>,
    /// Same scale on both axes (a square area stays square).
    pub equal_aspect: bool,
    /// Polylines, drawn first.
    pub lines: Vec<Polyline>,
    /// Point sets, drawn on top.
    pub points: Vec<PointSet>,
    /// Lines under the x label.
    pub caption: Vec<String>,
    /// Width of the canvas without the legend column, px.
    pub width: f64,
    /// Height of the canvas without the caption, px.
    pub height: f64,
}

impl ScatterChart {
    /// An empty plot with equal aspect (plot area up to 468×468 px).
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            x_range: None,
            y_range: None,
            equal_aspect: true,
            lines: Vec::new(),
            points: Vec::new(),
            caption: Vec::new(),
            width: 554.0,
            height: 560.0,
        }
    }
}

/// A heat map of `values` `[rows, cols]` over a rectangle (Fig. 10). Row 0
/// is the lowest y band, column 0 the lowest x band. NaN cells are grey.
#[derive(Clone, Debug, PartialEq)]
pub struct HeatMap {
    /// Title.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// Colour-bar label.
    pub value_label: String,
    /// Cell values `[rows, cols]`.
    pub values: Array2<f64>,
    /// x extent of the grid.
    pub x_range: (f64, f64),
    /// y extent of the grid.
    pub y_range: (f64, f64),
    /// Colour scale limits; `None` = min/max of the finite values.
    pub value_range: Option<(f64, f64)>,
    /// Lines under the x label.
    pub caption: Vec<String>,
    /// Canvas width, px.
    pub width: f64,
    /// Canvas height without the caption, px.
    pub height: f64,
}

impl HeatMap {
    /// A 640×540 heat map of `values` over `x_range` × `y_range`.
    pub fn new(
        title: impl Into<String>,
        values: Array2<f64>,
        x_range: (f64, f64),
        y_range: (f64, f64),
    ) -> Self {
        Self {
            title: title.into(),
            x_label: "x".into(),
            y_label: "y".into(),
            value_label: String::new(),
            values,
            x_range,
            y_range,
            value_range: None,
            caption: Vec::new(),
            width: 640.0,
            height: 540.0,
        }
    }
}

/// Write `chart` as SVG to `path` and its PNG copy beside it (atomically).
pub fn line_chart(path: &Path, chart: &Chart) -> io::Result<()> {
    write_figure(path, &render_line_chart(chart))
}

/// Write `chart` as SVG to `path` and its PNG copy beside it (atomically).
pub fn scatter_chart(path: &Path, chart: &ScatterChart) -> io::Result<()> {
    write_figure(path, &render_scatter_chart(chart))
}

/// Write `map` as SVG to `path` and its PNG copy beside it (atomically).
pub fn heat_map(path: &Path, map: &HeatMap) -> io::Result<()> {
    write_figure(path, &render_heat_map(map))
}

/// `svg` to `path`, and its rasterised copy ([`super::raster`]) to
/// `path` with the extension `png`.
pub fn write_figure(path: &Path, svg: &str) -> io::Result<()> {
    let png = super::raster::svg_to_png(svg)
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e))?;
    atomic_write(path, svg.as_bytes())?;
    atomic_write(&path.with_extension("png"), &png)
}

/// Escape `&`, `<`, `>`, `"`, `'` for XML text and attributes.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c if (c as u32) < 0x20 && c != '\t' && c != '\n' => {}
            c => out.push(c),
        }
    }
    out
}

/// An axis: data interval and tick positions.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// Lower end of the axis.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
    /// Tick positions (inside [lo, hi]).
    pub ticks: Vec<f64>,
    step: f64,
}

fn nice_step(span: f64, target: usize) -> f64 {
    let raw = span / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    let nice = if f <= 1.0 {
        1.0
    } else if f <= 2.0 {
        2.0
    } else if f <= 2.5 {
        2.5
    } else if f <= 5.0 {
        5.0
    } else {
        10.0
    };
    nice * mag
}

fn widen(lo: f64, hi: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    if hi > lo {
        (lo, hi)
    } else {
        let d = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
        (lo - d, hi + d)
    }
}

impl Axis {
    /// An axis covering [lo, hi], extended outwards to whole tick steps.
    pub fn nice(lo: f64, hi: f64) -> Self {
        let (lo, hi) = widen(lo, hi);
        let step = nice_step(hi - lo, 6);
        let (a, b) = ((lo / step).floor() * step, (hi / step).ceil() * step);
        Self::with_step(a, b, step)
    }

    /// An axis exactly [lo, hi] with nice ticks inside.
    pub fn fixed(lo: f64, hi: f64) -> Self {
        let (lo, hi) = widen(lo, hi);
        Self::with_step(lo, hi, nice_step(hi - lo, 6))
    }

    fn with_step(lo: f64, hi: f64, step: f64) -> Self {
        let mut ticks = Vec::new();
        let first = (lo / step - 1e-9).ceil() as i64;
        let last = (hi / step + 1e-9).floor() as i64;
        for k in first..=last {
            ticks.push(k as f64 * step);
        }
        Self {
            lo,
            hi,
            ticks,
            step,
        }
    }

    /// Tick label text for `v`, with as many decimals as the step needs.
    pub fn label(&self, v: f64) -> String {
        let big = self.lo.abs().max(self.hi.abs());
        if big >= 1e6 || self.step < 1e-4 {
            return format!("{v:.2e}");
        }
        let decimals = (-self.step.log10().floor()).max(0.0) as usize;
        let decimals = if (self.step * 10f64.powi(decimals as i32)).fract().abs() > 1e-9 {
            decimals + 1
        } else {
            decimals
        };
        let s = format!("{v:.decimals$}");
        if s.trim_start_matches('-')
            .chars()
            .all(|c| c == '0' || c == '.')
        {
            format!("{:.decimals$}", 0.0)
        } else {
            s
        }
    }
}

/// The plot rectangle on the canvas and the two axes mapping data into it.
struct Frame {
    x0: f64,
    y0: f64,
    w: f64,
    h: f64,
    xa: Axis,
    ya: Axis,
}

impl Frame {
    fn px(&self, x: f64) -> f64 {
        self.x0 + (x - self.xa.lo) / (self.xa.hi - self.xa.lo) * self.w
    }
    fn py(&self, y: f64) -> f64 {
        self.y0 + self.h - (y - self.ya.lo) / (self.ya.hi - self.ya.lo) * self.h
    }
}

fn n(v: f64) -> String {
    debug_assert!(v.is_finite());
    let v = if v.is_finite() { v } else { 0.0 };
    let s = format!("{v:.2}");
    if s == "-0.00" {
        "0.00".into()
    } else {
        s
    }
}

/// One legend row: a line swatch (with its dash and marker) or a dot.
struct Entry {
    name: String,
    style: Style,
    marker: Option<Marker>,
    line: bool,
}

/// The canvas of one figure: its size and its title's lines.
struct Layout {
    w: f64,
    h: f64,
    title: Vec<String>,
}

impl Layout {
    /// How far the plot, legend and caption move down for the title's extra lines.
    fn shift(&self) -> f64 {
        (self.title.len().max(1) - 1) as f64 * LINE_H
    }
}

/// `title` in lines no wider than `avail` px where it can be, broken at " — ".
fn title_lines(title: &str, avail: f64) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for piece in title.split(" — ") {
        match lines.last_mut() {
            Some(l) if text_width(&format!("{l} — {piece}"), TITLE_SIZE) <= avail => {
                l.push_str(" — ");
                l.push_str(piece);
            }
            _ => lines.push(piece.to_string()),
        }
    }
    lines
}

/// Canvas for a plot laid out in `base_w` × `base_h` with `entries` in
/// the legend column and `caption` lines below: wide enough for the title
/// (in lines, where one line would widen the canvas), the caption and the
/// legend's longest name, tall enough for every row.
fn canvas_size(
    base_w: f64,
    base_h: f64,
    title: &str,
    caption: &[String],
    entries: &[Entry],
) -> Layout {
    let legend_w = entries
        .iter()
        .map(|e| 30.0 + text_width(&e.name, TEXT_SIZE))
        .fold(0.0, f64::max);
    let caption_w = caption
        .iter()
        .map(|c| LEFT + text_width(c, TEXT_SIZE))
        .fold(0.0, f64::max);
    let w0 = (base_w + legend_w + GAP).max(caption_w + GAP);
    let lines = title_lines(title, w0 - 2.0 * GAP);
    let title_w = lines
        .iter()
        .map(|l| text_width(l, TITLE_SIZE))
        .fold(0.0, f64::max);
    let legend_h = TOP + entries.len() as f64 * LINE_H + GAP;
    let caption_h = if caption.is_empty() {
        0.0
    } else {
        8.0 + caption.len() as f64 * CAPTION_H
    };
    let mut l = Layout {
        w: w0.max(title_w + 2.0 * GAP).ceil(),
        h: 0.0,
        title: lines,
    };
    l.h = (base_h.max(legend_h) + caption_h + l.shift()).ceil();
    l
}

/// The SVG's start: canvas, background, title lines (`id="title"`), and a
/// group that moves the rest below the title (closed by [`footer`]).
fn header(out: &mut String, l: &Layout) {
    let _ = write!(
        out,
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" \
         width=\"{0}\" height=\"{1}\" viewBox=\"0 0 {0} {1}\" font-family=\"DejaVu Sans, sans-serif\" \
         font-size=\"12\">\n<rect x=\"0\" y=\"0\" width=\"{0}\" height=\"{1}\" fill=\"white\"/>\n\
         <g id=\"title\" font-size=\"{2}\" text-anchor=\"middle\">\n",
        n(l.w),
        n(l.h),
        TITLE_SIZE
    );
    for (i, t) in l.title.iter().enumerate() {
        let _ = writeln!(
            out,
            "<text x=\"{}\" y=\"{}\">{}</text>",
            n(l.w / 2.0),
            n(24.0 + i as f64 * LINE_H),
            escape(t)
        );
    }
    let _ = writeln!(out, "</g>\n<g transform=\"translate(0 {})\">", n(l.shift()));
}

/// Closes what [`header`] opened.
fn footer(out: &mut String) {
    out.push_str("</g>\n</svg>\n");
}

/// Caption lines under the x label of the plot in `f`.
fn caption(out: &mut String, f: &Frame, lines: &[String]) {
    if lines.is_empty() {
        return;
    }
    let _ = writeln!(
        out,
        "<g id=\"caption\" font-size=\"{TEXT_SIZE}\" fill=\"#444444\">"
    );
    for (i, l) in lines.iter().enumerate() {
        let _ = writeln!(
            out,
            "<text x=\"{}\" y=\"{}\">{}</text>",
            n(GAP),
            n(f.y0 + f.h + BOTTOM + 8.0 + i as f64 * CAPTION_H),
            escape(l)
        );
    }
    out.push_str("</g>\n");
}

fn axes(out: &mut String, f: &Frame, x_label: &str, y_label: &str, clip_id: &str) {
    let (x0, y0, w, h) = (f.x0, f.y0, f.w, f.h);
    out.push_str("<g stroke=\"#dddddd\" stroke-width=\"1\">\n");
    for &t in &f.xa.ticks {
        let x = f.px(t);
        let _ = writeln!(
            out,
            "<line x1=\"{0}\" y1=\"{1}\" x2=\"{0}\" y2=\"{2}\"/>",
            n(x),
            n(y0),
            n(y0 + h)
        );
    }
    for &t in &f.ya.ticks {
        let y = f.py(t);
        let _ = writeln!(
            out,
            "<line x1=\"{1}\" y1=\"{0}\" x2=\"{2}\" y2=\"{0}\"/>",
            n(y),
            n(x0),
            n(x0 + w)
        );
    }
    out.push_str("</g>\n");
    let _ = writeln!(
        out,
        "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"black\"/>",
        n(x0),
        n(y0),
        n(w),
        n(h)
    );
    let _ = writeln!(out, "<g font-size=\"{TEXT_SIZE}\">");
    for &t in &f.xa.ticks {
        let x = f.px(t);
        let _ = writeln!(
            out,
            "<line x1=\"{0}\" y1=\"{1}\" x2=\"{0}\" y2=\"{2}\" stroke=\"black\"/><text x=\"{0}\" y=\"{3}\" text-anchor=\"middle\">{4}</text>",
            n(x),
            n(y0 + h),
            n(y0 + h + 5.0),
            n(y0 + h + 18.0),
            escape(&f.xa.label(t))
        );
    }
    for &t in &f.ya.ticks {
        let y = f.py(t);
        let _ = writeln!(
            out,
            "<line x1=\"{1}\" y1=\"{0}\" x2=\"{2}\" y2=\"{0}\" stroke=\"black\"/><text x=\"{3}\" y=\"{4}\" text-anchor=\"end\">{5}</text>",
            n(y),
            n(x0 - 5.0),
            n(x0),
            n(x0 - 8.0),
            n(y + 4.0),
            escape(&f.ya.label(t))
        );
    }
    out.push_str("</g>\n");
    let _ = writeln!(
        out,
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
        n(x0 + w / 2.0),
        n(y0 + h + 40.0),
        escape(x_label)
    );
    let (lx, ly) = (18.0, y0 + h / 2.0);
    let _ = writeln!(
        out,
        "<text x=\"{0}\" y=\"{1}\" text-anchor=\"middle\" transform=\"rotate(-90 {0} {1})\">{2}</text>",
        n(lx),
        n(ly),
        escape(y_label)
    );
    let _ = writeln!(
        out,
        "<defs><clipPath id=\"{}\"><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/></clipPath></defs>",
        clip_id,
        n(x0),
        n(y0),
        n(w),
        n(h)
    );
}

/// `stroke-dasharray` attribute of `s` (empty for solid).
fn dash_attr(s: &Style) -> String {
    s.dash
        .dasharray()
        .map(|d| format!(" stroke-dasharray=\"{d}\""))
        .unwrap_or_default()
}

/// A marker of `shape` centred at (`x`, `y`) px.
fn marker(out: &mut String, shape: Marker, x: f64, y: f64, colour: &str) {
    let r = 3.6;
    let attrs = format!("fill=\"{colour}\" stroke=\"white\" stroke-width=\"0.8\"");
    let poly = |pts: &[(f64, f64)]| {
        let p: Vec<String> = pts
            .iter()
            .map(|(dx, dy)| format!("{},{}", n(x + dx), n(y + dy)))
            .collect();
        format!("<polygon points=\"{}\" {attrs}/>", p.join(" "))
    };
    let s = match shape {
        Marker::Circle => format!(
            "<circle cx=\"{}\" cy=\"{}\" r=\"{}\" {attrs}/>",
            n(x),
            n(y),
            n(r)
        ),
        Marker::Square => poly(&[(-r, -r), (r, -r), (r, r), (-r, r)]),
        Marker::Triangle => poly(&[(0.0, -1.25 * r), (1.15 * r, 0.8 * r), (-1.15 * r, 0.8 * r)]),
        Marker::TriangleDown => {
            poly(&[(0.0, 1.25 * r), (1.15 * r, -0.8 * r), (-1.15 * r, -0.8 * r)])
        }
        Marker::Diamond => poly(&[
            (0.0, -1.3 * r),
            (1.3 * r, 0.0),
            (0.0, 1.3 * r),
            (-1.3 * r, 0.0),
        ]),
    };
    out.push_str(&s);
    out.push('\n');
}

/// The legend column at (`x`, `y`), in a group `id="legend"`.
fn legend(out: &mut String, x: f64, y: f64, entries: &[Entry]) {
    let _ = writeln!(out, "<g id=\"legend\" font-size=\"{TEXT_SIZE}\">");
    for (i, e) in entries.iter().enumerate() {
        let yy = y + 8.0 + i as f64 * LINE_H;
        let c = &e.style.colour;
        if e.line {
            let _ = writeln!(
                out,
                "<line x1=\"{0}\" y1=\"{1}\" x2=\"{2}\" y2=\"{1}\" stroke=\"{3}\" stroke-width=\"2.2\"{4}/>",
                n(x),
                n(yy),
                n(x + 24.0),
                c,
                dash_attr(&e.style)
            );
            if let Some(m) = e.marker {
                marker(out, m, x + 12.0, yy, c);
            }
        } else {
            let _ = writeln!(
                out,
                "<circle cx=\"{}\" cy=\"{}\" r=\"4\" fill=\"{}\"/>",
                n(x + 12.0),
                n(yy),
                c
            );
        }
        let _ = writeln!(
            out,
            "<text x=\"{}\" y=\"{}\">{}</text>",
            n(x + 30.0),
            n(yy + 4.0),
            escape(&e.name)
        );
    }
    out.push_str("</g>\n");
}

/// Opens the group of one series; its `data-*` attributes name its style.
fn open_series(out: &mut String, name: &str, s: &Style) {
    let _ = writeln!(
        out,
        "<g class=\"series\" data-name=\"{}\" data-colour=\"{}\" data-dash=\"{}\">",
        escape(name),
        s.colour,
        s.dash.name()
    );
}

/// Runs of consecutive indices where `ok(i)` holds.
fn runs(len: usize, ok: impl Fn(usize) -> bool) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = None;
    for i in 0..=len {
        let good = i < len && ok(i);
        match (good, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                out.push((s, i));
                start = None;
            }
            _ => {}
        }
    }
    out
}

fn extent(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    vals.filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        })
}

/// The y axis of values in [`yl`, `yh`] that stays inside `bounds`.
fn bounded_axis(yl: f64, yh: f64, bounds: (f64, f64)) -> Axis {
    let a = Axis::nice(yl, yh);
    if a.lo < bounds.0 || a.hi > bounds.1 {
        Axis::fixed(a.lo.max(bounds.0), a.hi.min(bounds.1))
    } else {
        a
    }
}

/// The SVG text of a line chart (see [`line_chart`]).
pub fn render_line_chart(c: &Chart) -> String {
    if c.dodge != 0.0 {
        let mid = (c.series.len() as f64 - 1.0) / 2.0;
        let mut d = c.clone();
        d.dodge = 0.0;
        for (k, s) in d.series.iter_mut().enumerate() {
            let off = (k as f64 - mid) * c.dodge;
            s.x.iter_mut().for_each(|x| *x += off);
        }
        return render_line_chart(&d);
    }
    let (blo, bhi) = c.y_bounds;
    let clip = |v: f64| v.clamp(blo, bhi);
    let len = |s: &Series| s.x.len().min(s.y.len());
    let finite = |s: &Series, i: usize| s.x[i].is_finite() && s.y[i].is_finite();
    let (xl, xh) = extent(
        c.series
            .iter()
            .flat_map(|s| (0..len(s)).filter(|&i| finite(s, i)).map(|i| s.x[i])),
    );
    let ys = c.series.iter().flat_map(|s| {
        let band = s.band.iter().flat_map(move |(lo, hi)| {
            (0..len(s).min(lo.len()).min(hi.len()))
                .filter(move |&i| s.x[i].is_finite())
                .flat_map(move |i| [clip(lo[i]), clip(hi[i])])
        });
        (0..len(s))
            .filter(move |&i| finite(s, i))
            .map(move |i| s.y[i])
            .chain(band)
    });
    let (yl, yh) = extent(ys);
    // Room for the markers at both ends.
    let pad = if c.series.iter().any(|s| s.markers) && xh > xl {
        0.025 * (xh - xl)
    } else {
        0.0
    };
    let xa = Axis::fixed(xl - pad, xh + pad);
    let ya = match c.y_range {
        Some((a, b)) => Axis::fixed(a, b),
        None => bounded_axis(yl, yh, c.y_bounds),
    };
    let names: Vec<&str> = c.series.iter().map(|s| s.name.as_str()).collect();
    let styles = assign(&names);
    let entries: Vec<Entry> = c
        .series
        .iter()
        .zip(&styles)
        .enumerate()
        .map(|(k, (s, st))| Entry {
            name: s.name.clone(),
            style: st.clone(),
            marker: s.markers.then_some(MARKERS[k % MARKERS.len()]),
            line: true,
        })
        .collect();
    let f = Frame {
        x0: LEFT,
        y0: TOP,
        w: c.width - LEFT - GAP,
        h: c.height - TOP - BOTTOM,
        xa,
        ya,
    };
    let layout = canvas_size(c.width, c.height, &c.title, &c.caption, &entries);
    let mut out = String::new();
    header(&mut out, &layout);
    axes(&mut out, &f, &c.x_label, &c.y_label, "plot");
    out.push_str("<g clip-path=\"url(#plot)\">\n");
    for (k, (s, st)) in c.series.iter().zip(&styles).enumerate() {
        let colour = st.colour.as_str();
        open_series(&mut out, &s.name, st);
        if let Some((lo, hi)) = &s.band {
            let m = len(s).min(lo.len()).min(hi.len());
            let ok = |i: usize| s.x[i].is_finite() && lo[i].is_finite() && hi[i].is_finite();
            for (a, b) in runs(m, ok) {
                let mut pts = String::new();
                for (x, h) in s.x[a..b].iter().zip(&hi[a..b]) {
                    let _ = write!(pts, "{},{} ", n(f.px(*x)), n(f.py(clip(*h))));
                }
                for (x, l) in s.x[a..b].iter().zip(&lo[a..b]).rev() {
                    let _ = write!(pts, "{},{} ", n(f.px(*x)), n(f.py(clip(*l))));
                }
                let _ = writeln!(
                    out,
                    "<polygon points=\"{}\" fill=\"{colour}\" fill-opacity=\"0.15\" stroke=\"none\"/>",
                    pts.trim_end()
                );
            }
        }
        for (a, b) in runs(len(s), |i| finite(s, i)) {
            let mut pts = String::new();
            for i in a..b {
                let _ = write!(pts, "{},{} ", n(f.px(s.x[i])), n(f.py(s.y[i])));
            }
            if b - a == 1 && !s.markers {
                let _ = writeln!(
                    out,
                    "<circle cx=\"{}\" cy=\"{}\" r=\"2\" fill=\"{colour}\"/>",
                    n(f.px(s.x[a])),
                    n(f.py(s.y[a]))
                );
            } else if b - a > 1 {
                let _ = writeln!(
                    out,
                    "<polyline points=\"{}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"1.8\"{}/>",
                    pts.trim_end(),
                    dash_attr(st)
                );
            }
        }
        if s.markers {
            for i in (0..len(s)).filter(|&i| finite(s, i)) {
                let shape = MARKERS[k % MARKERS.len()];
                marker(&mut out, shape, f.px(s.x[i]), f.py(s.y[i]), colour);
            }
        }
        out.push_str("</g>\n");
    }
    out.push_str("</g>\n");
    legend(&mut out, f.x0 + f.w + GAP, f.y0, &entries);
    caption(&mut out, &f, &c.caption);
    footer(&mut out);
    out
}

fn ok2(p: &[f64; 2]) -> bool {
    p[0].is_finite() && p[1].is_finite()
}

/// The style of a scatter element: its explicit colour (solid) or the table's.
fn scatter_style(name: &str, colour: &Option<String>, k: usize) -> Style {
    match colour {
        Some(c) => Style {
            colour: c.clone(),
            dash: super::style::Dash::Solid,
        },
        None => super::style::lookup(name).unwrap_or_else(|| Style {
            colour: super::style::FALLBACK[k % super::style::FALLBACK.len()].to_string(),
            dash: super::style::Dash::Solid,
        }),
    }
}

/// The SVG text of a scatter / trajectory plot (see [`scatter_chart`]).
pub fn render_scatter_chart(c: &ScatterChart) -> String {
    let all = || {
        c.lines
            .iter()
            .flat_map(|l| l.points.iter())
            .chain(c.points.iter().flat_map(|p| p.points.iter()))
            .filter(|p| ok2(p))
    };
    // A fitted axis leaves 6 % of the span free at each end (markers, labels).
    let fit = |(a, b): (f64, f64)| {
        let pad = if b > a { 0.06 * (b - a) } else { 0.0 };
        Axis::nice(a - pad, b + pad)
    };
    let xa = match c.x_range {
        Some((a, b)) => Axis::fixed(a, b),
        None => fit(extent(all().map(|p| p[0]))),
    };
    let ya = match c.y_range {
        Some((a, b)) => Axis::fixed(a, b),
        None => fit(extent(all().map(|p| p[1]))),
    };
    let (mut w, mut h) = (c.width - LEFT - GAP, c.height - TOP - BOTTOM);
    if c.equal_aspect {
        let sx = w / (xa.hi - xa.lo);
        let sy = h / (ya.hi - ya.lo);
        let s = sx.min(sy);
        w = s * (xa.hi - xa.lo);
        h = s * (ya.hi - ya.lo);
    }
    let f = Frame {
        x0: LEFT,
        y0: TOP,
        w,
        h,
        xa,
        ya,
    };
    let scale = f.w / (f.xa.hi - f.xa.lo);
    let mut body = String::new();
    let mut entries = Vec::new();
    for (k, l) in c.lines.iter().enumerate() {
        let st = scatter_style(&l.name, &l.colour, k);
        let colour = st.colour.as_str();
        for (a, b) in runs(l.points.len(), |i| ok2(&l.points[i])) {
            let mut pts = String::new();
            for p in &l.points[a..b] {
                let _ = write!(pts, "{},{} ", n(f.px(p[0])), n(f.py(p[1])));
            }
            let _ = writeln!(
                body,
                "<polyline points=\"{}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"1.5\" stroke-opacity=\"0.85\"{}/>",
                pts.trim_end(),
                dash_attr(&st)
            );
        }
        if !l.name.is_empty() {
            entries.push(Entry {
                name: l.name.clone(),
                style: st,
                marker: None,
                line: true,
            });
        }
    }
    for (k, ps) in c.points.iter().enumerate() {
        let st = scatter_style(&ps.name, &ps.colour, c.lines.len() + k);
        let colour = st.colour.as_str();
        if !ps.name.is_empty() {
            open_series(&mut body, &ps.name, &st);
        }
        for (i, p) in ps.points.iter().enumerate().filter(|(_, p)| ok2(p)) {
            let (x, y) = (f.px(p[0]), f.py(p[1]));
            if let Some(r) = ps.radius.filter(|r| r.is_finite() && *r > 0.0) {
                let _ = writeln!(
                    body,
                    "<circle cx=\"{}\" cy=\"{}\" r=\"{}\" fill=\"{colour}\" fill-opacity=\"0.08\" stroke=\"{colour}\" stroke-dasharray=\"3 2\"/>",
                    n(x),
                    n(y),
                    n(r * scale)
                );
            }
            let _ = writeln!(
                body,
                "<circle cx=\"{}\" cy=\"{}\" r=\"4\" fill=\"{colour}\" stroke=\"black\" stroke-width=\"0.6\"/>",
                n(x),
                n(y)
            );
            if let Some(t) = ps.labels.get(i).filter(|t| !t.is_empty()) {
                // Alternately above and below, so neighbours' labels part.
                // Left of points in the right quarter, so they stay inside.
                let dy = if i % 2 == 0 { -6.0 } else { 14.0 };
                let (dx, anchor) = if x > f.x0 + 0.75 * f.w {
                    (-5.0, "end")
                } else {
                    (5.0, "start")
                };
                let _ = writeln!(
                    body,
                    "<text x=\"{}\" y=\"{}\" font-size=\"10\" text-anchor=\"{anchor}\" fill=\"{colour}\">{}</text>",
                    n(x + dx),
                    n(y + dy),
                    escape(t)
                );
            }
        }
        if !ps.name.is_empty() {
            body.push_str("</g>\n");
            entries.push(Entry {
                name: ps.name.clone(),
                style: st,
                marker: None,
                line: false,
            });
        }
    }
    let layout = canvas_size(c.width, c.height, &c.title, &c.caption, &entries);
    let mut out = String::new();
    header(&mut out, &layout);
    axes(&mut out, &f, &c.x_label, &c.y_label, "plot");
    out.push_str("<g clip-path=\"url(#plot)\">\n");
    out.push_str(&body);
    out.push_str("</g>\n");
    legend(&mut out, f.x0 + f.w + GAP, f.y0, &entries);
    caption(&mut out, &f, &c.caption);
    footer(&mut out);
    out
}

/// Viridis-like colour for `t` ∈ [0, 1] (clamped), as `#rrggbb`.
pub fn colour_scale(t: f64) -> String {
    const STOPS: [[f64; 3]; 9] = [
        [68.0, 1.0, 84.0],
        [71.0, 44.0, 122.0],
        [59.0, 81.0, 139.0],
        [44.0, 113.0, 142.0],
        [33.0, 144.0, 141.0],
        [39.0, 173.0, 129.0],
        [92.0, 200.0, 99.0],
        [170.0, 220.0, 50.0],
        [253.0, 231.0, 37.0],
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let pos = t * (STOPS.len() - 1) as f64;
    let i = (pos.floor() as usize).min(STOPS.len() - 2);
    let fr = pos - i as f64;
    let c: Vec<u8> = (0..3)
        .map(|k| (STOPS[i][k] + (STOPS[i + 1][k] - STOPS[i][k]) * fr).round() as u8)
        .collect();
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

/// The SVG text of a heat map (see [`heat_map`]).
pub fn render_heat_map(m: &HeatMap) -> String {
    let (rows, cols) = m.values.dim();
    let (vl, vh) = match m.value_range {
        Some(r) => r,
        None => extent(m.values.iter().copied()),
    };
    let (vl, vh) = widen(vl, vh);
    let xa = Axis::fixed(m.x_range.0, m.x_range.1);
    let ya = Axis::fixed(m.y_range.0, m.y_range.1);
    let (mut w, mut h) = (m.width - LEFT - 170.0, m.height - TOP - BOTTOM);
    let s = (w / (xa.hi - xa.lo)).min(h / (ya.hi - ya.lo));
    w = s * (xa.hi - xa.lo);
    h = s * (ya.hi - ya.lo);
    let f = Frame {
        x0: LEFT,
        y0: TOP,
        w,
        h,
        xa,
        ya,
    };
    let layout = canvas_size(m.width, m.height, &m.title, &m.caption, &[]);
    let mut out = String::new();
    header(&mut out, &layout);
    out.push_str("<g shape-rendering=\"crispEdges\">\n");
    if rows > 0 && cols > 0 {
        let (cw, ch) = (f.w / cols as f64, f.h / rows as f64);
        for r in 0..rows {
            for c in 0..cols {
                let v = m.values[[r, c]];
                let fill = if v.is_finite() {
                    colour_scale((v - vl) / (vh - vl))
                } else {
                    "#cccccc".to_string()
                };
                let _ = writeln!(
                    out,
                    "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"{fill}\"/>",
                    n(f.x0 + c as f64 * cw),
                    n(f.y0 + f.h - (r + 1) as f64 * ch),
                    n(cw + 0.3),
                    n(ch + 0.3)
                );
            }
        }
    }
    out.push_str("</g>\n");
    axes(&mut out, &f, &m.x_label, &m.y_label, "plot");
    // Colour bar.
    let (bx, by, bw, bh) = (f.x0 + f.w + 24.0, f.y0, 18.0, f.h);
    let steps = 64;
    out.push_str("<g shape-rendering=\"crispEdges\">\n");
    for i in 0..steps {
        let t = (i as f64 + 0.5) / steps as f64;
        let _ = writeln!(
            out,
            "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"{}\"/>",
            n(bx),
            n(by + bh - (i + 1) as f64 * bh / steps as f64),
            n(bw),
            n(bh / steps as f64 + 0.3),
            colour_scale(t)
        );
    }
    out.push_str("</g>\n");
    let _ = writeln!(
        out,
        "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"black\"/>",
        n(bx),
        n(by),
        n(bw),
        n(bh)
    );
    let va = Axis::fixed(vl, vh);
    let _ = writeln!(out, "<g font-size=\"{TEXT_SIZE}\">");
    for &t in &va.ticks {
        let y = by + bh - (t - vl) / (vh - vl) * bh;
        let _ = writeln!(
            out,
            "<line x1=\"{0}\" y1=\"{1}\" x2=\"{2}\" y2=\"{1}\" stroke=\"black\"/><text x=\"{3}\" y=\"{4}\">{5}</text>",
            n(bx + bw),
            n(y),
            n(bx + bw + 4.0),
            n(bx + bw + 7.0),
            n(y + 4.0),
            escape(&va.label(t))
        );
    }
    out.push_str("</g>\n");
    let (lx, ly) = (bx + bw + 62.0, by + bh / 2.0);
    let _ = writeln!(
        out,
        "<text x=\"{0}\" y=\"{1}\" text-anchor=\"middle\" transform=\"rotate(-90 {0} {1})\">{2}</text>",
        n(lx),
        n(ly),
        escape(&m.value_label)
    );
    caption(&mut out, &f, &m.caption);
    footer(&mut out);
    out
}
