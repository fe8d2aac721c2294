//! Where every picture is drawn: a bitmap with the project's own font.
//!
//! Text is drawn with plotters' `ab_glyph` from DejaVu Sans, shipped in
//! `bench/fonts/` (its licence beside it), not found through the system's
//! fontconfig and freetype: `cargo build` then needs nothing but Rust and
//! a C toolchain, and a picture's text is the same on every machine.

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

/// DejaVu Sans 2.37, what fontconfig gives for "sans-serif" on Debian.
static SANS: &[u8] = include_bytes!("../../fonts/DejaVuSans.ttf");

/// The family every caption and label names.
pub const SANS_SERIF: &str = "sans-serif";

/// Registers the shipped font for every style plotters may ask for (the
/// labels are all the normal weight); once per process.
pub fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        for style in [
            FontStyle::Normal,
            FontStyle::Bold,
            FontStyle::Italic,
            FontStyle::Oblique,
        ] {
            // The bytes are a valid font (a test draws with them).
            if register_font(SANS_SERIF, style, SANS).is_err() {
                unreachable!("bench/fonts/DejaVuSans.ttf is a font");
            }
        }
    });
}

/// A `width × height` bitmap at `path` to draw on, the fonts registered.
pub fn canvas(path: &Path, size: (u32, u32)) -> DrawingArea<BitMapBackend<'_>, Shift> {
    register_fonts();
    BitMapBackend::new(path, size).into_drawing_area()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_drawn_with_the_shipped_font() {
        register_fonts();
        let mut buf = vec![255u8; 200 * 60 * 3];
        {
            let area = BitMapBackend::with_buffer(&mut buf, (200, 60)).into_drawing_area();
            let style = (SANS_SERIF, 30).into_text_style(&area);
            area.draw_text("θ 1.5 µs", &style, (5, 5)).unwrap();
            area.present().unwrap();
        }
        let dark = buf.chunks(3).filter(|p| p.iter().all(|&c| c < 128)).count();
        assert!(dark > 100, "{dark} dark pixels: no text drawn");
    }

    #[test]
    fn a_canvas_is_written_as_a_png() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("text.png");
        let root = canvas(&path, (120, 40));
        root.fill(&WHITE).unwrap();
        root.titled("µs", (SANS_SERIF, 20)).unwrap();
        root.present().unwrap();
        drop(root);
        assert!(std::fs::read(&path).unwrap().starts_with(b"\x89PNG"));
    }
}
