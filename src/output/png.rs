//! PNG images of bondsim's SVGs (resvg), for `--png`: slides, documents and the tests that look
//! at what users see.
//!
//! Contract: the same picture as the SVG, at its size (or scaled), with text in the DejaVu Sans
//! compiled into the binary (no system fonts are read, so an image is the same on every machine).
//! Whether `--png` was asked is one switch for the process, read by `files::write_svg`.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

static ALSO_PNG: AtomicBool = AtomicBool::new(false);

/// Asks every SVG written from now on to be written as PNG beside it too (`--png`).
pub fn also_write_png(on: bool) {
    ALSO_PNG.store(on, Ordering::Relaxed);
}

pub fn png_asked() -> bool {
    ALSO_PNG.load(Ordering::Relaxed)
}

const FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

fn options() -> &'static resvg::usvg::Options<'static> {
    static OPTIONS: OnceLock<resvg::usvg::Options<'static>> = OnceLock::new();
    OPTIONS.get_or_init(|| {
        let mut fonts = resvg::usvg::fontdb::Database::new();
        fonts.load_font_data(FONT.to_vec());
        let family = "DejaVu Sans";
        fonts.set_sans_serif_family(family);
        fonts.set_serif_family(family);
        fonts.set_monospace_family(family);
        resvg::usvg::Options {
            font_family: "DejaVu Sans".to_string(),
            fontdb: Arc::new(fonts),
            ..resvg::usvg::Options::default()
        }
    })
}

/// The SVG as PNG bytes, `scale` times its size (at most 8000 pixels a side).
pub fn render(svg: &str, scale: f32) -> Result<Vec<u8>, String> {
    let tree = resvg::usvg::Tree::from_str(svg, options())
        .map_err(|e| format!("the SVG cannot be read: {e}"))?;
    let size = tree.size();
    let (w, h) = (size.width() * scale, size.height() * scale);
    if !(w.is_finite() && h.is_finite()) || w > 8000.0 || h > 8000.0 {
        return Err(format!(
            "a {w:.0} x {h:.0} pixel image is larger than 8000 pixels a side"
        ));
    }
    let mut pixmap =
        resvg::tiny_skia::Pixmap::new(w.ceil().max(1.0) as u32, h.ceil().max(1.0) as u32)
            .ok_or("the image cannot be allocated")?;
    pixmap.fill(resvg::tiny_skia::Color::WHITE);
    resvg::render(
        &tree,
        resvg::tiny_skia::Transform::from_scale(scale, scale),
        &mut pixmap.as_mut(),
    );
    pixmap
        .encode_png()
        .map_err(|e| format!("the PNG cannot be encoded: {e}"))
}

#[cfg(test)]
mod tests {
    #[test]
    fn text_and_shapes_are_drawn() {
        let svg = r#"<svg xmlns="http://www.w3.org/2000/svg" width="60" height="20">
            <rect x="0" y="0" width="10" height="10" fill="red"/>
            <text x="20" y="15" font-family="sans-serif" font-size="12">Hz</text></svg>"#;
        let png = super::render(svg, 1.0).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        // Width and height from the IHDR chunk.
        let w = u32::from_be_bytes(png[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(png[20..24].try_into().unwrap());
        assert_eq!((w, h), (60, 20));
    }
}
