//! Text metrics and bitmap text for every picture (renders and report plots): glyphs laid out and
//! rasterised by `ab_glyph` from fonts shipped inside the `epaint_default_fonts` crate (Ubuntu Light for
//! labels, Hack for monospace), so no system font is needed.
//!
//! [`Glyphs`] wraps a plotters backend. It answers every text-size question from these fonts, so that
//! layout (chart label areas, label placement) is the same in SVG and PNG; on bitmaps it also paints
//! the text, positioning each glyph by pen advance, kerning and left side bearing as ab_glyph defines
//! them (plotters' own ab_glyph text drops the bearing and rounds the pen per glyph, which spaces letters
//! unevenly). SVG keeps real `<text>` elements, written by the wrapped SVG backend.

use ab_glyph::{Font, FontRef, PxScale, ScaleFont, point};
use plotters::prelude::DrawingBackend;
use plotters_backend::text_anchor::{HPos, VPos};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingErrorKind, FontTransform,
};
use std::sync::OnceLock;

/// The two faces pictures use.
struct Fonts {
    sans: FontRef<'static>,
    mono: FontRef<'static>,
}

/// The shipped fonts, parsed once. An error means the embedded font data is unreadable (a packaging bug).
fn fonts() -> Result<&'static Fonts, String> {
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
        .map_err(Clone::clone)
}

/// Checks the shipped fonts parse (call before drawing, for an error rather than empty text).
pub(crate) fn check_fonts() -> anyhow::Result<()> {
    fonts().map(|_| ()).map_err(|e| anyhow::anyhow!("{e}"))
}

/// The face for a plotters font family: Hack for `monospace`, Ubuntu Light for anything else.
fn face(family: &str) -> Result<&'static FontRef<'static>, String> {
    let f = fonts()?;
    Ok(if family == "monospace" { &f.mono } else { &f.sans })
}

/// Pixel height of a plotters font size, matched to the SVG rendering of the same size (plotters writes
/// `font-size = size / 1.24` into SVG; Ubuntu's ascent-to-descent is about 1.12 em).
fn px_scale(size: f64) -> PxScale {
    PxScale::from((size / 1.24 * 1.12) as f32)
}

/// Each glyph's pen position along the line (kerning applied) and the line's width and height.
fn layout(font: &FontRef<'static>, scale: PxScale, s: &str) -> (Vec<(ab_glyph::GlyphId, f32)>, f32, f32) {
    let scaled = font.as_scaled(scale);
    let mut pen = 0.0;
    let mut prev = None;
    let mut glyphs = Vec::with_capacity(s.len());
    for c in s.chars() {
        let id = scaled.glyph_id(c);
        if let Some(p) = prev {
            pen += scaled.kern(p, id);
        }
        glyphs.push((id, pen));
        pen += scaled.h_advance(id);
        prev = Some(id);
    }
    (glyphs, pen, scaled.ascent() - scaled.descent())
}

/// Width and height in pixels of `s` in `family` at plotters font size `size`.
pub(crate) fn text_size(s: &str, family: &str, size: f64) -> Result<(u32, u32), String> {
    let (_, w, h) = layout(face(family)?, px_scale(size), s);
    Ok((w.ceil() as u32, h.ceil() as u32))
}

/// A plotters backend whose text is measured by the shipped fonts and, on bitmaps, painted by them.
pub(crate) struct Glyphs<DB> {
    inner: DB,
    /// Paint text as glyph pixels (bitmaps) rather than hand it to the wrapped backend (SVG).
    paint: bool,
}

impl<DB: DrawingBackend> Glyphs<DB> {
    /// Text measured here, written by `inner` (an SVG backend: `<text>` elements).
    pub(crate) fn measuring(inner: DB) -> Self {
        Glyphs { inner, paint: false }
    }
    /// Text measured and painted here (a bitmap backend).
    pub(crate) fn painting(inner: DB) -> Self {
        Glyphs { inner, paint: true }
    }
}

fn font_error<E: std::error::Error + Send + Sync>(e: String) -> DrawingErrorKind<E> {
    DrawingErrorKind::FontError(e.into())
}

impl<DB: DrawingBackend> DrawingBackend for Glyphs<DB> {
    type ErrorType = DB::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }
    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.ensure_prepared()
    }
    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.present()
    }
    fn draw_pixel(
        &mut self,
        p: BackendCoord,
        c: BackendColor,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_pixel(p, c)
    }
    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_line(from, to, style)
    }
    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_rect(upper_left, bottom_right, style, fill)
    }
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_path(path, style)
    }
    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_circle(center, radius, style, fill)
    }
    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.fill_polygon(vert, style)
    }
    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.blit_bitmap(pos, size, src)
    }

    fn estimate_text_size<TStyle: BackendTextStyle>(
        &self,
        text: &str,
        style: &TStyle,
    ) -> Result<(u32, u32), DrawingErrorKind<Self::ErrorType>> {
        text_size(text, style.family().as_str(), style.size()).map_err(font_error)
    }

    fn draw_text<TStyle: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &TStyle,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        if !self.paint {
            return self.inner.draw_text(text, style, pos);
        }
        let colour = style.color();
        if colour.alpha == 0.0 {
            return Ok(());
        }
        let font = face(style.family().as_str()).map_err(font_error)?;
        let scale = px_scale(style.size());
        let (glyphs, width, height) = layout(font, scale, text);
        // Offsets of the text's top-left corner from the anchor, before rotation.
        let dx = match style.anchor().h_pos {
            HPos::Left => 0.0,
            HPos::Center => -width / 2.0,
            HPos::Right => -width,
        };
        let dy = match style.anchor().v_pos {
            VPos::Top => 0.0,
            VPos::Center => -height / 2.0,
            VPos::Bottom => -height,
        };
        let ascent = font.as_scaled(scale).ascent();
        let transform: FontTransform = style.transform();
        let (w, h) = self.inner.get_size();
        for (id, pen) in glyphs {
            let glyph = id.with_scale_and_position(scale, point(dx + pen, dy + ascent));
            let Some(outline) = font.outline_glyph(glyph) else { continue };
            let bounds = outline.px_bounds();
            let mut pixels = Vec::new();
            outline.draw(|x, y, coverage| {
                if coverage > 0.02 {
                    pixels.push((bounds.min.x as i32 + x as i32, bounds.min.y as i32 + y as i32, coverage));
                }
            });
            for (x, y, coverage) in pixels {
                let (x, y) = transform.transform(x, y);
                let (x, y) = (pos.0 + x, pos.1 + y);
                if x < 0 || y < 0 || x >= w as i32 || y >= h as i32 {
                    continue;
                }
                let c = BackendColor { alpha: colour.alpha * f64::from(coverage.min(1.0)), rgb: colour.rgb };
                self.inner.draw_pixel((x, y), c)?;
            }
        }
        Ok(())
    }
}
