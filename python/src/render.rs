//! `render_mode="rgb_array"`: a top-down frame drawn as an SVG and rasterised by the
//! library (`report::raster`, resvg with the bundled font), as the figures are.

use std::fmt::Write;
use uavmec::env::Env;
use uavmec::report::raster::render_svg;

/// An RGB frame `[height, width, 3]`, row-major.
pub struct Frame {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
}

/// The world at q(t), `size`×`size` pixels: cells any UAV has visited (grey), links of the
/// communication graph, each UAV's coverage disc (blue; grounded UAVs grey), users with
/// tasks left (orange) or done (light grey), and the slot and processed share as text.
pub fn frame(env: &Env, size: usize) -> Result<Frame, String> {
    let cfg = env.config();
    let (l, g) = (cfg.area_m, cfg.obs.grid_size);
    let px = size as f64 / l;
    let (sx, sy) = (|x: f64| x * px, |y: f64| (l - y) * px);
    let mut s = String::new();
    let w = |s: &mut String, t: std::fmt::Arguments| s.write_fmt(t).expect("string");
    w(
        &mut s,
        format_args!("<svg width=\"{size}\" height=\"{size}\"><rect x=\"0\" y=\"0\" width=\"{size}\" height=\"{size}\" fill=\"#ffffff\"/>"),
    );
    let cell = size as f64 / g as f64;
    for iy in 0..g {
        for ix in 0..g {
            if (0..env.num_uavs()).any(|m| env.visited(m, ix, iy)) {
                let y = (g - 1 - iy) as f64 * cell;
                w(
                    &mut s,
                    format_args!("<rect x=\"{:.2}\" y=\"{y:.2}\" width=\"{cell:.2}\" height=\"{cell:.2}\" fill=\"#e6e6e6\"/>", ix as f64 * cell),
                );
            }
        }
    }
    let (ux, uy, act) = (env.uav_x(), env.uav_y(), env.active());
    let gr = env.graph();
    for m in 0..env.num_uavs() {
        for k in 0..gr.mask.ncols() {
            let j = gr.neighbours[[m, k]];
            if gr.mask[[m, k]] && j > m {
                w(
                    &mut s,
                    format_args!("<line x1=\"{:.2}\" y1=\"{:.2}\" x2=\"{:.2}\" y2=\"{:.2}\" stroke=\"#9a9a9a\" stroke-width=\"1\"/>", sx(ux[m]), sy(uy[m]), sx(ux[j]), sy(uy[j])),
                );
            }
        }
    }
    for (u, &left) in env.remaining().iter().enumerate() {
        let c = if left > 0 { "#e07b00" } else { "#c8c8c8" };
        w(
            &mut s,
            format_args!(
                "<circle cx=\"{:.2}\" cy=\"{:.2}\" r=\"{:.2}\" fill=\"{c}\"/>",
                sx(env.user_x()[u]),
                sy(env.user_y()[u]),
                (size as f64 / 160.0).max(1.5)
            ),
        );
    }
    for m in 0..env.num_uavs() {
        let c = if act[m] { "#1f5fbf" } else { "#808080" };
        let (x, y) = (sx(ux[m]), sy(uy[m]));
        w(
            &mut s,
            format_args!("<circle cx=\"{x:.2}\" cy=\"{y:.2}\" r=\"{:.2}\" fill=\"{c}\" fill-opacity=\"0.12\" stroke=\"{c}\" stroke-width=\"1\"/>", cfg.r_cov_m * px),
        );
        w(
            &mut s,
            format_args!(
                "<circle cx=\"{x:.2}\" cy=\"{y:.2}\" r=\"{:.2}\" fill=\"{c}\"/>",
                (size as f64 / 100.0).max(2.0)
            ),
        );
    }
    let done = env.tasks_total() - env.tasks_left();
    let pct = 100.0 * done as f64 / env.tasks_total().max(1) as f64;
    let fs = (size as f64 / 32.0).max(8.0);
    w(
        &mut s,
        format_args!("<text x=\"{:.1}\" y=\"{:.1}\" font-size=\"{fs:.1}\" fill=\"#000000\">t = {}, processed {pct:.1} %</text></svg>", fs * 0.5, fs * 1.2, env.t()),
    );
    let p = render_svg(&s, 1.0)?;
    // Opaque (a white background rect), so the premultiplied RGBA is plain RGB.
    let rgb = p
        .data()
        .chunks_exact(4)
        .flat_map(|c| [c[0], c[1], c[2]])
        .collect();
    Ok(Frame {
        width: p.width() as usize,
        height: p.height() as usize,
        rgb,
    })
}
