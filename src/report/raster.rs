//! PNG copies of our SVG figures, drawn by `resvg` (usvg parses, tiny-skia
//! rasterises and encodes) with one font bundled in the crate: DejaVu Sans,
//! subset (`assets/fonts/`, licence beside it). No system font is looked up,
//! so a figure renders the same on every machine.

use resvg::tiny_skia::{Pixmap, Transform};
use resvg::usvg::{Font, FontData, FontKey, FontResolver, Options, Resolvers, Tree};

/// Pixels per SVG user unit of the PNG copies.
pub const PNG_SCALE: f32 = 2.0;

/// The bundled font file (DejaVu Sans, subset; `assets/fonts/LICENSE-DejaVu.txt`).
pub static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans-subset.ttf");

/// Resolves every `font-family` to the bundled font; no fallback.
struct Bundled;

impl FontResolver for Bundled {
    fn select_font(&self, _font: &Font) -> Option<FontKey> {
        Some(FontKey(0))
    }
    fn select_fallback(&self, _c: char, _font: &Font, _used: &[FontKey]) -> Option<FontKey> {
        None
    }
    fn load(&self, _key: FontKey) -> Option<FontData> {
        Some(FontData::new(FONT, 0))
    }
}

/// Parses `svg` with the bundled font (text becomes paths; bounding boxes
/// of every node, text included, are known).
pub fn parse_svg(svg: &str) -> Result<Tree, String> {
    let resolvers = Resolvers {
        font: &Bundled,
        ..Resolvers::default()
    };
    Tree::from_str(svg, &Options::default(), &resolvers).map_err(|e| format!("SVG: {e}"))
}

/// `svg` rasterised at `scale` pixels per unit, on its own background.
pub fn render_svg(svg: &str, scale: f32) -> Result<Pixmap, String> {
    let tree = parse_svg(svg)?;
    let size = tree
        .size()
        .to_int_size()
        .scale_by(scale)
        .ok_or("empty SVG")?;
    let mut pixmap = Pixmap::new(size.width(), size.height()).ok_or("empty SVG")?;
    resvg::render(
        &tree,
        Transform::from_scale(scale, scale),
        &mut pixmap.as_mut(),
    );
    Ok(pixmap)
}

/// `svg` as PNG bytes at [`PNG_SCALE`].
pub fn svg_to_png(svg: &str) -> Result<Vec<u8>, String> {
    render_svg(svg, PNG_SCALE)?
        .encode_png()
        .map_err(|e| format!("PNG: {e}"))
}

/// Advance width of `text` at `size` px in the bundled font (what the
/// figures' layout reserves for a legend entry or a label).
pub fn text_width(text: &str, size: f64) -> f64 {
    let svg = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"10\" height=\"10\">\
         <text x=\"0\" y=\"20\" font-size=\"{size}\">{}</text></svg>",
        super::svg::escape(text)
    );
    parse_svg(&svg)
        .ok()
        .and_then(|t| {
            t.root()
                .children()
                .first()
                .and_then(|n| n.abs_bounding_box())
                .map(|b| b.width() as f64)
        })
        .unwrap_or(0.6 * size * text.chars().count() as f64)
}
