//! Self-written SVG figures (no plotting crate): line charts with shaded
//! bands (Fig. 6–8, 11–15), scatter/trajectory plots (Fig. 9) and heat maps
//! with a colour bar (Fig. 10); each is also written as PNG. Non-finite points are skipped (a line is
//! broken there); every coordinate written is finite; text is XML-escaped.

use super::files::atomic_write;
use ndarray::Array2;
use std::fmt::Write as _;
use std::io;
use std::path::Path;

/// Series colours (Tableau 10), cycled by index.
pub const PALETTE: [&str; 10] = [
    "#4e79a7", "#f28e2b", "#e15759", "#76b7b2", "#59a14f", "#edc948", "#b07aa1", "#ff9da7",
    "#9c755f", "#bab0ac",
];

const LEFT: f64 = 72.0;
const TOP: f64 = 40.0;
const BOTTOM: f64 = 52.0;
const LEGEND_W: f64 = 170.0;

/// One named line `y(x)` with an optional shaded band `[lo, hi]` per point.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series {
    /// Legend name.
    pub name: String,
    /// x values `[n]`.
    pub x: Vec<f64>,
    /// y values `[n]`.
    pub y: Vec<f64>,
    /// Optional band (lower `[n]`, upper `[n]`), drawn shaded behind the line.
    pub band: Option<(Vec<f64>, Vec<f64>)>,
}

impl Series {
    /// A series without a band.
    pub fn new(name: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Self {
        Self {
            name: name.into(),
            x,
            y,
            band: None,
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
    /// Canvas width, px.
    pub width: f64,
    /// Canvas height, px.
    pub height: f64,
}

impl Chart {
    /// An empty 760×440 chart.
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
            width: 760.0,
            height: 440.0,
        }
    }

    /// Add a series.
    pub fn with_series(mut self, s: Series) -> Self {
        self.series.push(s);
        self
    }
}

/// Named points (e.g. UAV start positions), optionally each with a circle of
/// `radius` in data units (e.g. the coverage radius).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointSet {
    /// Legend name (empty = no legend entry).
    pub name: String,
    /// Points `[n][x, y]`.
    pub points: Vec<[f64; 2]>,
    /// Circle radius around each point, data units.
    pub radius: Option<f64>,
    /// Palette index; `None` = position in the list.
    pub colour: Option<usize>,
}

/// A named polyline (e.g. one UAV's trajectory).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Polyline {
    /// Legend name (empty = no legend entry).
    pub name: String,
    /// Vertices `[n][x, y]`.
    pub points: Vec<[f64; 2]>,
    /// Palette index; `None` = position in the list.
    pub colour: Option<usize>,
}

/// A scatter / trajectory plot (Fig. 9).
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
    /// Canvas width, px.
    pub width: f64,
    /// Canvas height, px.
    pub height: f64,
}

impl ScatterChart {
    /// An empty 640×560 plot with equal aspect.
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
            width: 640.0,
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
    /// Canvas width, px.
    pub width: f64,
    /// Canvas height, px.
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
fn write_figure(path: &Path, svg: &str) -> io::Result<()> {
    atomic_write(path, svg.as_bytes())?;
    let png = super::raster::svg_to_png(svg)
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e))?;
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

fn header(out: &mut String, w: f64, h: f64, title: &str) {
    let _ = write!(
        out,
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" \
         width=\"{0}\" height=\"{1}\" viewBox=\"0 0 {0} {1}\" font-family=\"sans-serif\" \
         font-size=\"12\">\n<rect x=\"0\" y=\"0\" width=\"{0}\" height=\"{1}\" fill=\"white\"/>\n\
         <text x=\"{2}\" y=\"24\" text-anchor=\"middle\" font-size=\"15\">{3}</text>\n",
        n(w),
        n(h),
        n(w / 2.0),
        escape(title)
    );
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
    out.push_str("<g font-size=\"11\">\n");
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

/// Legend entries: (name, colour, is_line).
fn legend(out: &mut String, x: f64, y: f64, entries: &[(String, &str, bool)]) {
    out.push_str("<g font-size=\"11\">\n");
    for (i, (name, colour, is_line)) in entries.iter().enumerate() {
        let yy = y + 8.0 + i as f64 * 18.0;
        if *is_line {
            let _ = write!(
                out,
                "<line x1=\"{0}\" y1=\"{1}\" x2=\"{2}\" y2=\"{1}\" stroke=\"{3}\" stroke-width=\"2.5\"/>",
                n(x),
                n(yy),
                n(x + 22.0),
                colour
            );
        } else {
            let _ = write!(
                out,
                "<circle cx=\"{}\" cy=\"{}\" r=\"4\" fill=\"{}\"/>",
                n(x + 11.0),
                n(yy),
                colour
            );
        }
        let _ = writeln!(
            out,
            "<text x=\"{}\" y=\"{}\">{}</text>",
            n(x + 28.0),
            n(yy + 4.0),
            escape(name)
        );
    }
    out.push_str("</g>\n");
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

/// The SVG text of a line chart (see [`line_chart`]).
pub fn render_line_chart(c: &Chart) -> String {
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
                .flat_map(move |i| [lo[i], hi[i]])
        });
        (0..len(s))
            .filter(move |&i| finite(s, i))
            .map(move |i| s.y[i])
            .chain(band)
    });
    let (yl, yh) = extent(ys);
    let xa = Axis::fixed(xl, xh);
    let ya = match c.y_range {
        Some((a, b)) => Axis::fixed(a, b),
        None => Axis::nice(yl, yh),
    };
    let f = Frame {
        x0: LEFT,
        y0: TOP,
        w: c.width - LEFT - LEGEND_W,
        h: c.height - TOP - BOTTOM,
        xa,
        ya,
    };
    let mut out = String::new();
    header(&mut out, c.width, c.height, &c.title);
    axes(&mut out, &f, &c.x_label, &c.y_label, "plot");
    out.push_str("<g clip-path=\"url(#plot)\">\n");
    for (k, s) in c.series.iter().enumerate() {
        let colour = PALETTE[k % PALETTE.len()];
        if let Some((lo, hi)) = &s.band {
            let m = len(s).min(lo.len()).min(hi.len());
            let ok = |i: usize| s.x[i].is_finite() && lo[i].is_finite() && hi[i].is_finite();
            for (a, b) in runs(m, ok) {
                let mut pts = String::new();
                for (x, h) in s.x[a..b].iter().zip(&hi[a..b]) {
                    let _ = write!(pts, "{},{} ", n(f.px(*x)), n(f.py(*h)));
                }
                for (x, l) in s.x[a..b].iter().zip(&lo[a..b]).rev() {
                    let _ = write!(pts, "{},{} ", n(f.px(*x)), n(f.py(*l)));
                }
                let _ = writeln!(
                    out,
                    "<polygon points=\"{}\" fill=\"{colour}\" fill-opacity=\"0.2\" stroke=\"none\"/>",
                    pts.trim_end()
                );
            }
        }
        for (a, b) in runs(len(s), |i| finite(s, i)) {
            let mut pts = String::new();
            for i in a..b {
                let _ = write!(pts, "{},{} ", n(f.px(s.x[i])), n(f.py(s.y[i])));
            }
            if b - a == 1 {
                let _ = writeln!(
                    out,
                    "<circle cx=\"{}\" cy=\"{}\" r=\"2\" fill=\"{colour}\"/>",
                    n(f.px(s.x[a])),
                    n(f.py(s.y[a]))
                );
            } else {
                let _ = writeln!(
                    out,
                    "<polyline points=\"{}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"1.8\"/>",
                    pts.trim_end()
                );
            }
        }
    }
    out.push_str("</g>\n");
    let entries: Vec<(String, &str, bool)> = c
        .series
        .iter()
        .enumerate()
        .map(|(k, s)| (s.name.clone(), PALETTE[k % PALETTE.len()], true))
        .collect();
    legend(&mut out, f.x0 + f.w + 14.0, f.y0, &entries);
    out.push_str("</svg>\n");
    out
}

fn ok2(p: &[f64; 2]) -> bool {
    p[0].is_finite() && p[1].is_finite()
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
    let xa = match c.x_range {
        Some((a, b)) => Axis::fixed(a, b),
        None => {
            let (a, b) = extent(all().map(|p| p[0]));
            Axis::nice(a, b)
        }
    };
    let ya = match c.y_range {
        Some((a, b)) => Axis::fixed(a, b),
        None => {
            let (a, b) = extent(all().map(|p| p[1]));
            Axis::nice(a, b)
        }
    };
    let (mut w, mut h) = (c.width - LEFT - LEGEND_W, c.height - TOP - BOTTOM);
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
    let mut out = String::new();
    header(&mut out, c.width, c.height, &c.title);
    axes(&mut out, &f, &c.x_label, &c.y_label, "plot");
    out.push_str("<g clip-path=\"url(#plot)\">\n");
    let mut entries = Vec::new();
    for (k, l) in c.lines.iter().enumerate() {
        let colour = PALETTE[l.colour.unwrap_or(k) % PALETTE.len()];
        for (a, b) in runs(l.points.len(), |i| ok2(&l.points[i])) {
            let mut pts = String::new();
            for p in &l.points[a..b] {
                let _ = write!(pts, "{},{} ", n(f.px(p[0])), n(f.py(p[1])));
            }
            let _ = writeln!(
                out,
                "<polyline points=\"{}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"1.5\" stroke-opacity=\"0.85\"/>",
                pts.trim_end()
            );
        }
        if !l.name.is_empty() {
            entries.push((l.name.clone(), colour, true));
        }
    }
    for (k, ps) in c.points.iter().enumerate() {
        let colour = PALETTE[ps.colour.unwrap_or(k) % PALETTE.len()];
        for p in ps.points.iter().filter(|p| ok2(p)) {
            let (x, y) = (f.px(p[0]), f.py(p[1]));
            if let Some(r) = ps.radius.filter(|r| r.is_finite() && *r > 0.0) {
                let _ = writeln!(
                    out,
                    "<circle cx=\"{}\" cy=\"{}\" r=\"{}\" fill=\"{colour}\" fill-opacity=\"0.08\" stroke=\"{colour}\" stroke-dasharray=\"3 2\"/>",
                    n(x),
                    n(y),
                    n(r * scale)
                );
            }
            let _ = writeln!(
                out,
                "<circle cx=\"{}\" cy=\"{}\" r=\"4\" fill=\"{colour}\" stroke=\"black\" stroke-width=\"0.6\"/>",
                n(x),
                n(y)
            );
        }
        if !ps.name.is_empty() {
            entries.push((ps.name.clone(), colour, false));
        }
    }
    out.push_str("</g>\n");
    legend(&mut out, f.x0 + f.w + 14.0, f.y0, &entries);
    out.push_str("</svg>\n");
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
    let (mut w, mut h) = (m.width - LEFT - LEGEND_W, m.height - TOP - BOTTOM);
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
    let mut out = String::new();
    header(&mut out, m.width, m.height, &m.title);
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
    out.push_str("<g font-size=\"11\">\n");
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
    out.push_str("</svg>\n");
    out
}
