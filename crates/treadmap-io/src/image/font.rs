//! The bundled font. plotters' `ab_glyph` backend draws text from fonts registered in-process,
//! so pictures render identically on every machine, CI included.

use std::sync::Once;

/// DejaVu Sans (Bitstream Vera licence, see `assets/DejaVuSans-LICENSE.txt`).
static DEJAVU_SANS: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// The family name pictures use for all text.
pub const FONT_FAMILY: &str = "sans-serif";

/// Registers the bundled font with plotters; call before drawing text (cheap after the first).
pub fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        for style in [
            plotters::style::FontStyle::Normal,
            plotters::style::FontStyle::Bold,
        ] {
            // The bytes are a valid TrueType font compiled into the binary; a failure here is a
            // build problem, not bad input.
            plotters::style::register_font(FONT_FAMILY, style, DEJAVU_SANS)
                .unwrap_or_else(|_| panic!("bundled font DejaVuSans.ttf is not a valid font"));
        }
    });
}
