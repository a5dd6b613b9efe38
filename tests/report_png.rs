//! PNG figures through resvg: a rendered chart has the SVG's size at
//! `PNG_SCALE`, is not blank and shows its line and band; the legend (and
//! title and caption) lie inside the canvas however long the names; count
//! axes stay at or above 0; no two series of one figure share colour and
//! line style, for every figure the reproduction draws and for the committed
//! figures redrawn from their CSVs.

use resvg::tiny_skia::Pixmap;
use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};
use uavmec::experiments::reproduce::merge::redraw_figure;
use uavmec::experiments::reproduce::plan::{self, Draw, EXTRA_FIGURES, FIGURES};
use uavmec::experiments::reproduce::Scale;
use uavmec::report::raster::{parse_svg, PNG_SCALE};
use uavmec::report::style::{assign, lookup, Dash};
use uavmec::report::svg::*;

fn tmp(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("report_png_{name}"));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

fn rgb(hex: &str) -> [u8; 3] {
    let h = |i: usize| u8::from_str_radix(&hex[i..i + 2], 16).unwrap();
    [h(1), h(3), h(5)]
}

fn px(p: &Pixmap, x: f64, y: f64) -> [u8; 3] {
    let s = PNG_SCALE as f64;
    let c = p
        .pixel((x * s) as u32, (y * s) as u32)
        .unwrap()
        .demultiply();
    [c.red(), c.green(), c.blue()]
}

/// `width`, `height` of an SVG's root.
fn svg_size(svg: &str) -> (f64, f64) {
    let t = parse_svg(svg).unwrap();
    (t.size().width() as f64, t.size().height() as f64)
}

/// Asserts the node `id` exists and its bounding box lies inside the canvas.
fn inside_canvas(svg: &str, id: &str) -> [f64; 4] {
    let t = parse_svg(svg).unwrap();
    let (w, h) = (t.size().width(), t.size().height());
    let b = t
        .node_by_id(id)
        .unwrap_or_else(|| panic!("no `{id}`"))
        .abs_bounding_box()
        .unwrap_or_else(|| panic!("`{id}` is empty"));
    assert!(
        b.left() >= 0.0 && b.top() >= 0.0 && b.right() <= w && b.bottom() <= h,
        "`{id}` {b:?} outside {w}×{h}"
    );
    [b.left(), b.top(), b.right(), b.bottom()].map(|v| v as f64)
}

/// (name, colour, dash) of every series group in `svg`.
fn series_styles(svg: &str) -> Vec<(String, String, String)> {
    let attr = |tag: &str, a: &str| {
        let i = tag.find(&format!("{a}=\"")).unwrap() + a.len() + 2;
        tag[i..i + tag[i..].find('"').unwrap()].to_string()
    };
    svg.match_indices("<g class=\"series\"")
        .map(|(i, _)| {
            let tag = &svg[i..i + svg[i..].find('>').unwrap()];
            (
                attr(tag, "data-name"),
                attr(tag, "data-colour"),
                attr(tag, "data-dash"),
            )
        })
        .collect()
}

fn assert_distinct(file: &Path, styles: &[(String, String, String)]) {
    let mut seen = BTreeSet::new();
    for (name, c, d) in styles {
        assert!(
            seen.insert((c.clone(), d.clone())),
            "{}: `{name}` repeats {c} {d}",
            file.display()
        );
    }
}

#[test]
fn a_rendered_chart_has_its_size_is_not_blank_and_shows_line_and_band() {
    let d = tmp("line");
    let n = 11;
    let x: Vec<f64> = (0..n).map(|i| i as f64).collect();
    let s = Series::new("GAT-EPS-PPO", x, vec![5.0; n]).with_band(vec![4.0; n], vec![6.0; n]);
    let mut chart = Chart::new("title", "x", "y")
        .with_series(s)
        .with_caption("band: 4 to 6");
    chart.y_range = Some((0.0, 10.0));
    line_chart(&d.join("line.svg"), &chart).unwrap();
    let svg = fs::read_to_string(d.join("line.svg")).unwrap();
    let png = Pixmap::decode_png(&fs::read(d.join("line.png")).unwrap()).unwrap();
    let (w, h) = svg_size(&svg);
    assert_eq!(
        (png.width(), png.height()),
        ((w * 2.0) as u32, (h * 2.0) as u32)
    );
    let ink = png
        .pixels()
        .iter()
        .filter(|p| (p.red(), p.green(), p.blue()) != (255, 255, 255))
        .count();
    let all = png.pixels().len();
    assert!(
        ink > all / 100 && ink < all / 2,
        "{ink} of {all} pixels inked"
    );
    // Plot frame: x0 = 72, y0 = 40, plot 516 × 348 (svg.rs's margins).
    let (fx, fw, fy, fh) = (72.0, chart.width - 86.0, 40.0, chart.height - 92.0);
    let line = lookup("GAT-EPS-PPO").unwrap().colour;
    let mid = px(&png, fx + 0.37 * fw, fy + 0.5 * fh);
    let want = rgb(&line);
    assert!(
        (0..3).all(|k| (mid[k] as i32 - want[k] as i32).abs() <= 3),
        "line pixel {mid:?} vs {want:?}"
    );
    let band = px(&png, fx + 0.37 * fw, fy + 0.45 * fh);
    assert!(
        band != [255; 3] && band != mid && band.iter().all(|&v| v > 150),
        "band is a light tint: {band:?}"
    );
    assert_eq!(px(&png, fx + 0.37 * fw, fy + 0.15 * fh), [255; 3]);
    // Text is drawn by the bundled font: the title's box has ink.
    let [l, t, r, b] = inside_canvas(&svg, "title");
    assert!(r - l > 10.0 && b - t > 5.0);
    inside_canvas(&svg, "caption");
}

#[test]
fn legend_title_and_caption_lie_inside_the_canvas_however_long() {
    let long =
        "a very long legend entry that the old fixed 170 px column cut off at the right edge";
    let mut chart = Chart::new(
        "a long title ".repeat(8),
        "training episode",
        "processed tasks (%)",
    )
    .with_caption("caption ".repeat(20));
    for k in 0..16 {
        chart = chart.with_series(Series::new(
            format!("{long} {k}"),
            vec![0.0, 1.0],
            vec![k as f64, k as f64 + 1.0],
        ));
    }
    let svg = render_line_chart(&chart);
    let [l, t, _, b] = inside_canvas(&svg, "legend");
    assert!(l >= chart.width - 14.0, "legend right of the plot: {l}");
    assert!(b - t > 15.0 * 16.0, "all 16 rows: {t}..{b}");
    inside_canvas(&svg, "title");
    inside_canvas(&svg, "caption");
    let mut sc = ScatterChart::new("scatter", "x", "y");
    sc.points.push(PointSet {
        name: long.into(),
        points: vec![[1.0, 1.0], [2.0, 3.0]],
        labels: vec!["w1=0.1".into(), "w1=0.2".into()],
        ..PointSet::default()
    });
    inside_canvas(&render_scatter_chart(&sc), "legend");
}

#[test]
fn count_axes_and_bands_stay_at_or_above_zero() {
    // Collisions near 0 with a wide sd band: the band is clipped, the axis starts at 0.
    let x: Vec<f64> = (0..20).map(|i| i as f64).collect();
    let chart = Chart::new("collisions", "episode", "collisions per episode")
        .with_series(Series::new("IPPO", x, vec![0.5; 20]).with_spread(&[3.0; 20]))
        .with_bounds(0.0, f64::INFINITY);
    let svg = render_line_chart(&chart);
    let bottom = 40.0 + chart.height - 92.0;
    let open = "<polygon points=\"";
    for (i, _) in svg.match_indices(open) {
        let i = i + open.len();
        let pts = &svg[i..i + svg[i..].find('"').unwrap()];
        for p in pts.split(' ') {
            let y: f64 = p.split(',').nth(1).unwrap().parse().unwrap();
            assert!(y <= bottom + 1e-9, "band below the axis: {y} > {bottom}");
        }
    }
    let ticks: Vec<&str> = svg
        .lines()
        .filter(|l| l.contains("text-anchor=\"end\""))
        .map(|l| &l[l.rfind("\">").unwrap() + 2..l.rfind("</text>").unwrap()])
        .collect();
    assert_eq!(ticks.first(), Some(&"0"), "{ticks:?}");
    assert!(ticks.iter().all(|t| !t.starts_with('-')), "{ticks:?}");
}

/// The legend names of one figure, as merge draws them.
fn legend_names(d: &Draw) -> Vec<Vec<String>> {
    match d {
        Draw::Curves { series, refs, .. } => vec![series
            .iter()
            .map(|s| s.label.clone())
            .chain(refs.iter().map(|(l, _)| format!("{l} (test mean)")))
            .collect()],
        Draw::Sweep { series, .. } | Draw::Tradeoff { series } => {
            vec![series.iter().map(|s| s.label.clone()).collect()]
        }
        _ => Vec::new(),
    }
}

#[test]
fn no_two_series_of_any_figure_share_colour_and_style() {
    let s = Scale::full();
    let mut all = BTreeSet::new();
    for id in FIGURES.iter().chain(&EXTRA_FIGURES) {
        let f = plan::figure(id, &s).unwrap();
        for names in legend_names(&f.draw) {
            let refs: Vec<&str> = names.iter().map(String::as_str).collect();
            let styles = assign(&refs);
            let set: BTreeSet<_> = styles.iter().map(|s| (&s.colour, s.dash)).collect();
            assert_eq!(set.len(), styles.len(), "fig {id}: {names:?}");
            for (n, st) in names.iter().zip(&styles) {
                // Every series of the reproduction is in the style table,
                // so it has the same style in every figure.
                assert_eq!(lookup(n).as_ref(), Some(st), "fig {id}: `{n}`");
                let heuristic =
                    n.ends_with("(test mean)") || plan::REFERENCES.contains(&n.as_str());
                assert_eq!(st.dash == Dash::Dashed, heuristic, "fig {id}: `{n}`");
                all.insert(n.clone());
            }
        }
    }
    assert!(all.len() >= 30, "{} names", all.len());
    // Unknown names get distinct colours too.
    let many: Vec<String> = (0..25).map(|k| format!("run {k}")).collect();
    let refs: Vec<&str> = many.iter().map(String::as_str).collect();
    let st = assign(&refs);
    assert_eq!(st.iter().collect::<BTreeSet<_>>().len(), 25);
}

/// A copy of the committed `results/full/fig<id>` (its CSVs), to redraw in.
fn committed(out: &Path, id: &str) {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("results/full/fig{id}"));
    let dst = out.join(format!("fig{id}"));
    fs::create_dir_all(&dst).unwrap();
    for f in fs::read_dir(&src).unwrap() {
        let p = f.unwrap().path();
        if p.extension().is_some_and(|e| e == "csv") {
            fs::copy(&p, dst.join(p.file_name().unwrap())).unwrap();
        }
    }
}

#[test]
fn committed_figures_redraw_from_their_csvs_with_distinct_styles() {
    let out = tmp("redraw");
    let s = Scale::full();
    for id in ["ablation", "15", "reward-scale", "tradeoff"] {
        committed(&out, id);
        let f = plan::figure(id, &s).unwrap();
        let files = redraw_figure(&out, &f, &s).unwrap();
        assert!(!files.is_empty(), "fig {id}");
        for p in files {
            let svg = fs::read_to_string(&p).unwrap();
            let styles = series_styles(&svg);
            let name = p.file_name().unwrap().to_str().unwrap();
            let zoom = name.starts_with("tradeoff_");
            assert!(
                styles.len() >= if zoom { 1 } else { 5 },
                "{}: {styles:?}",
                p.display()
            );
            assert_distinct(&p, &styles);
            inside_canvas(&svg, "legend");
            inside_canvas(&svg, "caption");
            let png = Pixmap::decode_png(&fs::read(p.with_extension("png")).unwrap()).unwrap();
            let (w, h) = svg_size(&svg);
            assert_eq!(png.width(), (w * 2.0) as u32);
            assert_eq!(png.height(), (h * 2.0) as u32);
            if zoom {
                assert!(
                    svg.contains(">w1=0.1<") && svg.contains(">w1=0.8<"),
                    "{name}"
                );
            }
        }
    }
    // Fig. 15 gets a per-UAV panel, titled apart from the total.
    let t15 = |f: &str| fs::read_to_string(out.join("fig15").join(f)).unwrap();
    assert!(t15("energy_per_uav.svg").contains("(b) per UAV"));
    assert!(t15("energy_j.svg").contains("(a) total energy"));
    let trade: Vec<_> = fs::read_dir(out.join("figtradeoff"))
        .unwrap()
        .map(|f| f.unwrap().file_name().into_string().unwrap())
        .filter(|f| f.ends_with(".svg"))
        .collect();
    assert_eq!(trade.len(), 3, "overview + GAT-EPS-PPO + IPPO: {trade:?}");
    let _ = fs::remove_dir_all(&out);
}
