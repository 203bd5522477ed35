//! Pictures of states, layouts and episodes in the style of the paper's Fig. 9 (`mrs render`).
//!
//! - [`state_svg`] / [`write_state`] / [`state_rgb`]: one state as `mrs audit` sees it ([`AuditReport`]);
//!   `state_rgb` is the PNG's pixels in memory (the Python package's `render()`).
//! - [`layout_svg`] / [`write_layout`]: a scenario's layout alone (areas, obstacles, spawn regions,
//!   patrol areas), for scenario authors.
//! - [`episode`]: one evaluation episode as an animated SVG (SMIL), a GIF, or an HTML page with a slider.
//!
//! Drawing is plotters on its SVG and bitmap backends (PNG, GIF). SVG text is `<text>`; text is measured,
//! and on bitmaps rasterised, with `ab_glyph` from fonts shipped inside the `epaint_default_fonts` crate
//! ([`font`]), so bitmaps carry the same labels and legend as SVGs; labels are placed clear of each
//! other ([`label`]). Everything drawn is read from the audit report; render
//! computes no model quantity itself.

mod draw;
pub mod episode;
pub(crate) mod font;
pub(crate) mod label;

use crate::audit::AuditReport;
use crate::diagnostic::UserError;
use crate::scenario::ir::{Scenario, Shape};
use draw::{Drawn, Geometry, View};
use font::Glyphs;
use plotters::prelude::*;
use std::path::Path;

/// Output formats, chosen by the output file's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Svg,
    Png,
    Gif,
    Html,
}

impl Format {
    /// The format of `path` from its extension (case-insensitive).
    pub fn from_path(path: &Path) -> Result<Format, UserError> {
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("svg") => Ok(Format::Svg),
            Some("png") => Ok(Format::Png),
            Some("gif") => Ok(Format::Gif),
            Some("html") | Some("htm") => Ok(Format::Html),
            _ => Err(UserError::plain(format!(
                "{}: unknown picture format; expected a file name ending in .svg, .png, .gif or .html",
                path.display()
            ))),
        }
    }
}

/// Picture options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Pixels along the world's longer side (the legend panel comes on top).
    pub plot_px: u32,
    /// Frames per second of animations (SVG, GIF, HTML play button).
    pub fps: f32,
}

impl Default for Options {
    fn default() -> Self {
        Options { plot_px: 600, fps: 5.0 }
    }
}

/// Checks that every robot of `state` belongs to a role of `scenario` and that its group index is in
/// range, so a state from another scenario is a clear error and not a wrong picture.
pub fn check_state(scenario: &Scenario, state: &AuditReport, source: &Path) -> Result<(), UserError> {
    for r in &state.robots {
        if scenario.role_id(&r.role).is_none() {
            let roles: Vec<&str> = scenario.roles.iter().map(|r| r.name.as_str()).collect();
            return Err(UserError::plain(format!(
                "{}: robot `{}` has role `{}`, which scenario `{}` does not declare (expected one of: {})",
                source.display(),
                r.id,
                r.role,
                scenario.name,
                roles.join(", ")
            )));
        }
        if r.group >= state.groups.len() {
            return Err(UserError::plain(format!(
                "{}: robot `{}` is in group {}, but the state lists only {} groups",
                source.display(),
                r.id,
                r.group,
                state.groups.len()
            )));
        }
    }
    Ok(())
}

fn state_header(scenario: &Scenario, state: &AuditReport) -> Vec<String> {
    let linked = state.groups.iter().filter(|g| g.len() > 1).count();
    vec![
        format!("{} — state — {}", scenario.name, state.outcome),
        format!(
            "robots: {} · linked groups: {linked} · obstacles: {}",
            state.robots.len(),
            state.obstacles.len()
        ),
    ]
}

/// One state as an SVG document.
pub fn state_svg(scenario: &Scenario, state: &AuditReport, opts: &Options) -> anyhow::Result<String> {
    let geo = Geometry::new(scenario, View::State, opts.plot_px, state.robots.len());
    let mut out = String::new();
    {
        let area = SVGBackend::with_string(&mut out, (geo.width, geo.height)).into_drawing_area();
        draw::draw_background(&area, scenario, &geo, View::State, &state.obstacles)?;
        draw::draw_state(&area, scenario, &geo, state, &[], &state_header(scenario, state))?;
        area.present().drawn()?;
    }
    Ok(out)
}

/// One state as the pixels [`write_state`] writes to a PNG: `(width, height, rgb)`, `rgb` row-major with
/// three bytes per pixel.
pub fn state_rgb(
    scenario: &Scenario,
    state: &AuditReport,
    opts: &Options,
) -> anyhow::Result<(u32, u32, Vec<u8>)> {
    font::check_fonts()?;
    let geo = Geometry::new(scenario, View::State, opts.plot_px, state.robots.len());
    let mut rgb = vec![0u8; geo.width as usize * geo.height as usize * 3];
    {
        let area = Glyphs::painting(BitMapBackend::with_buffer(&mut rgb, (geo.width, geo.height)))
            .into_drawing_area();
        draw_state_raster(&area, scenario, &geo, state)?;
    }
    Ok((geo.width, geo.height, rgb))
}

/// Draws one state on a bitmap drawing area laid out by `geo` (a raster [`Geometry`]).
fn draw_state_raster<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    scenario: &Scenario,
    geo: &Geometry,
    state: &AuditReport,
) -> anyhow::Result<()> {
    draw::draw_background(area, scenario, geo, View::State, &state.obstacles)?;
    draw::draw_state(area, scenario, geo, state, &[], &state_header(scenario, state))?;
    area.present().drawn()
}

/// One placement of a scenario's random obstacles (Sect. 5.4), as the simulator draws them for `seed`.
#[derive(Debug, Clone, PartialEq)]
pub struct ObstacleSample {
    pub seed: u64,
    pub obstacles: Vec<Shape>,
}

/// The random obstacles the simulator places in its first episode for `seed` (the obstacles in force
/// minus the fixed ones); `None` when the scenario has no random obstacles.
pub fn sample_obstacles(scenario: &Scenario, seed: u64) -> anyhow::Result<Option<ObstacleSample>> {
    if scenario.obstacles.random.is_empty() {
        return Ok(None);
    }
    let mut env = crate::sim::SimEnv::new(scenario, None, 1)?;
    crate::env::VecEnv::reset(&mut env, seed);
    let obstacles =
        env.audit(0).obstacles.into_iter().filter(|o| !scenario.obstacles.fixed.contains(o)).collect();
    Ok(Some(ObstacleSample { seed, obstacles }))
}

/// The scenario's layout (areas, fixed obstacles, spawn regions, patrol areas, and optionally one
/// placement of its random obstacles) as an SVG document.
pub fn layout_svg(
    scenario: &Scenario,
    sample: Option<&ObstacleSample>,
    opts: &Options,
) -> anyhow::Result<String> {
    let geo = Geometry::new(scenario, View::Layout, opts.plot_px, 0);
    let mut out = String::new();
    {
        let area = SVGBackend::with_string(&mut out, (geo.width, geo.height)).into_drawing_area();
        draw_layout(&area, scenario, sample, &geo)?;
        area.present().drawn()?;
    }
    Ok(out)
}

fn draw_layout<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    scenario: &Scenario,
    sample: Option<&ObstacleSample>,
    geo: &Geometry,
) -> anyhow::Result<()> {
    draw::draw_background(area, scenario, geo, View::Layout, &scenario.obstacles.fixed)?;
    let mut title = format!(
        "{} — layout ({} × {} m, {} robots)",
        scenario.name,
        scenario.world.size.x,
        scenario.world.size.y,
        scenario.robot_count()
    );
    if let Some(sample) = sample {
        draw::draw_sampled_obstacles(area, geo, &sample.obstacles)?;
        title.push_str(&format!(" — random obstacles as placed for seed {}", sample.seed));
    }
    draw::text(area, &title, (16, 12), &("sans-serif", 16).into_font().color(&BLACK))
}

fn write_text(path: &Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text)
        .map_err(|e| UserError::plain(format!("{}: cannot write: {e}", path.display())))?;
    Ok(())
}

/// Checks the output's folder exists, so the user gets a clear error rather than an encoder's.
fn check_output_dir(path: &Path) -> Result<(), UserError> {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() && !dir.is_dir() => Err(UserError::plain(format!(
            "{}: cannot write: folder {} does not exist",
            path.display(),
            dir.display()
        ))),
        _ => Ok(()),
    }
}

/// Writes one state as SVG or PNG (by `path`'s extension).
pub fn write_state(
    scenario: &Scenario,
    state: &AuditReport,
    path: &Path,
    opts: &Options,
) -> anyhow::Result<()> {
    check_output_dir(path)?;
    match Format::from_path(path)? {
        Format::Svg => write_text(path, &state_svg(scenario, state, opts)?),
        Format::Png => {
            font::check_fonts()?;
            let geo = Geometry::new(scenario, View::State, opts.plot_px, state.robots.len());
            let area =
                Glyphs::painting(BitMapBackend::new(path, (geo.width, geo.height))).into_drawing_area();
            draw_state_raster(&area, scenario, &geo, state)
        }
        Format::Gif | Format::Html => Err(UserError::plain(format!(
            "{}: a single state is drawn as .svg or .png; .gif and .html are for episodes",
            path.display()
        ))
        .into()),
    }
}

/// Writes the scenario's layout as SVG or PNG (by `path`'s extension).
pub fn write_layout(
    scenario: &Scenario,
    sample: Option<&ObstacleSample>,
    path: &Path,
    opts: &Options,
) -> anyhow::Result<()> {
    check_output_dir(path)?;
    match Format::from_path(path)? {
        Format::Svg => write_text(path, &layout_svg(scenario, sample, opts)?),
        Format::Png => {
            font::check_fonts()?;
            let geo = Geometry::new(scenario, View::Layout, opts.plot_px, 0);
            let area =
                Glyphs::painting(BitMapBackend::new(path, (geo.width, geo.height))).into_drawing_area();
            draw_layout(&area, scenario, sample, &geo)?;
            area.present().drawn()
        }
        Format::Gif | Format::Html => Err(UserError::plain(format!(
            "{}: a layout is drawn as .svg or .png; .gif and .html are for episodes",
            path.display()
        ))
        .into()),
    }
}
