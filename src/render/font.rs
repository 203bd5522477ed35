//! Text in bitmap pictures: glyphs rasterised by `ab_glyph` from fonts shipped inside the
//! `epaint_default_fonts` crate (Ubuntu Light for labels, Hack for the monospaced table).
//!
//! SVG pictures keep real `<text>` elements (plotters' SVG backend needs no font). Bitmaps need glyphs:
//! plotters' own `ab_glyph` text backend drops each glyph's left side bearing (digits after a `.` drift
//! apart) and, being a crate-wide feature, would make every other plotters user register fonts before
//! laying out any text; so render positions glyphs itself (pen advance + kerning + bearing, as
//! ab_glyph defines them) and paints their coverage through the plotters drawing area.

use ab_glyph::{Font, FontRef, PxScale, ScaleFont, point};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::sync::OnceLock;

/// The two faces render uses.
pub(crate) struct Fonts {
    sans: FontRef<'static>,
    mono: FontRef<'static>,
}

/// The shipped fonts, parsed once. An error means the embedded font data is unreadable (a packaging bug).
pub(crate) fn fonts() -> anyhow::Result<&'static Fonts> {
    static FONTS: OnceLock<Result<Fonts, String>> = OnceLock::new();
    FONTS
        .get_or_init(|| {
            let parse = |name: &str, bytes: &'static [u8]| {
                FontRef::try_from_slice(bytes).map_err(|e| format!("embedded font {name} is unreadable: {e}"))
            };
            Ok(Fonts {
                sans: parse("Ubuntu-Light", epaint_default_fonts::UBUNTU_LIGHT)?,
                mono: parse("Hack-Regular", epaint_default_fonts::HACK_REGULAR)?,
            })
        })
        .as_ref()
        .map_err(|e| anyhow::anyhow!("{e}"))
}

/// Pixel height of a plotters font size in bitmaps, matched by eye to the SVG rendering of the same size
/// (plotters writes `font-size = size / 1.24` into SVG).
fn px_scale(size: f64) -> PxScale {
    PxScale::from((size / 1.24 * 1.12) as f32)
}

/// Paints `s` with its top-left corner at `at` (pixels), in `colour`, at plotters font size `size`.
pub(crate) fn raster_text<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    s: &str,
    at: (i32, i32),
    monospace: bool,
    size: f64,
    colour: RGBAColor,
) -> anyhow::Result<()> {
    let f = fonts()?;
    let font = if monospace { &f.mono } else { &f.sans };
    let scale = px_scale(size);
    let scaled = font.as_scaled(scale);
    let baseline = at.1 as f32 + scaled.ascent();
    let mut pen = at.0 as f32;
    let mut prev = None;
    for c in s.chars() {
        let id = scaled.glyph_id(c);
        if let Some(p) = prev {
            pen += scaled.kern(p, id);
        }
        let glyph = id.with_scale_and_position(scale, point(pen, baseline));
        if let Some(outline) = font.outline_glyph(glyph) {
            let bounds = outline.px_bounds();
            let mut failed = None;
            outline.draw(|x, y, coverage| {
                if coverage <= 0.02 || failed.is_some() {
                    return;
                }
                let px = (bounds.min.x as i32 + x as i32, bounds.min.y as i32 + y as i32);
                let c = colour.mix(f64::from(coverage.min(1.0)));
                if let Err(e) = area.draw_pixel(px, &c) {
                    failed = Some(e.to_string());
                }
            });
            if let Some(e) = failed {
                anyhow::bail!("drawing text failed: {e}");
            }
        }
        pen += scaled.h_advance(id);
        prev = Some(id);
    }
    Ok(())
}
