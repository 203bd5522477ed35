//! Fonts for plotters' `ab_glyph` text backend: the fonts shipped inside `epaint_default_fonts`.
//!
//! plotters built with `ab_glyph` finds fonts only in its own table, so every family a drawing names
//! (`sans-serif`, `serif`, `monospace`) must be registered before the first text is laid out — in SVG as
//! well as bitmaps, since plotters measures text for layout. Call [`ensure_registered`] first; it is cheap
//! and idempotent. (Anything else in the crate that draws text with plotters should call it too.)

use plotters::style::FontStyle;
use std::sync::OnceLock;

/// Registers the shipped fonts under the family names plotters uses. Returns an error only if the
/// embedded font data is unreadable, which would be a packaging bug.
pub fn ensure_registered() -> anyhow::Result<()> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        let sans = epaint_default_fonts::UBUNTU_LIGHT;
        let mono = epaint_default_fonts::HACK_REGULAR;
        for (family, bytes) in [("sans-serif", sans), ("serif", sans), ("monospace", mono)] {
            for style in [FontStyle::Normal, FontStyle::Bold, FontStyle::Italic, FontStyle::Oblique] {
                plotters::style::register_font(family, style, bytes)
                    .map_err(|_| format!("embedded font for `{family}` is not a readable OpenType font"))?;
            }
        }
        Ok(())
    })
    .clone()
    .map_err(anyhow::Error::msg)
}
