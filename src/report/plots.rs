//! The reports' plots (plotters, each as SVG and PNG): return curves per stage, SCL against straight
//! training on the same axes (Figs. 10–12, 14–16), win-rate bars with 95% intervals (Figs. 13, 17), and
//! the comparison of training runs: return per role over env steps, one band per algorithm (Fig. 8).

use super::compare::RolePanel;
use super::stats::moving_average;
use super::{Manifest, SeedRuns, returns, wins};
use crate::render::font::{Glyphs, check_fonts, text_size};
use crate::render::label::{Placer, Rect};
use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::ops::Range;
use std::path::Path;

pub(super) const FONT: &str = "sans-serif";
const SIZE_WIDE: (u32, u32) = (1200, 440);
const SIZE_BARS: (u32, u32) = (520, 440);
/// Width of one role's panel in the comparison figure.
const PANEL_W: u32 = 440;
/// Height of the legend strip under a figure.
const LEGEND_H: u32 = 30;
/// Height of one line of text under a bar.
const BAR_LINE_H: u32 = 15;
const SCL: RGBColor = RGBColor(31, 119, 180);
const STRAIGHT: RGBColor = RGBColor(214, 39, 40);
/// Colours of the compared groups, in group order (the first two are SCL's and straight training's).
pub const PALETTE: [RGBColor; 5] =
    [SCL, STRAIGHT, RGBColor(44, 160, 44), RGBColor(255, 127, 14), RGBColor(148, 103, 189)];

/// The mean over seeds of each seed's smoothed curve, as long as the shortest seed's.
fn mean_curve(curves: &[Vec<f64>]) -> Vec<f64> {
    let len = curves.iter().map(Vec::len).min().unwrap_or(0);
    (0..len).map(|i| curves.iter().map(|c| c[i]).sum::<f64>() / curves.len() as f64).collect()
}

/// Smoothed returns of the role for each seed, one curve per seed.
fn smoothed(records: impl Iterator<Item = Vec<f64>>, window: usize) -> Vec<Vec<f64>> {
    records.map(|r| moving_average(&r, window)).collect()
}

/// The finite values' range, padded by 5% (at least 1e-3); `(0, 1)` when there is none.
fn y_range(curves: &[&[f64]]) -> (f64, f64) {
    let vals = curves.iter().flat_map(|c| c.iter()).copied().filter(|v| v.is_finite());
    let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-3);
    (lo - pad, hi + pad)
}

/// `(episode, value)` points of a per-episode curve (episodes count from 1).
fn per_episode(values: &[f64]) -> impl Iterator<Item = (f64, f64)> + '_ {
    values.iter().enumerate().map(|(k, &v)| ((k + 1) as f64, v))
}

/// A tick label for `v` on an axis spanning `span`: thousands as `12k` on long axes, otherwise as few
/// decimals as the span needs (no `-0`).
fn tick_label(v: f64, span: f64) -> String {
    if span >= 2e4 {
        let k = v / 1e3;
        return if (k - k.round()).abs() < 1e-9 { format!("{k:.0}k") } else { format!("{k:.1}k") };
    }
    let decimals = if span >= 20.0 {
        0
    } else if span >= 2.0 {
        1
    } else {
        2
    };
    let s = format!("{v:.decimals$}");
    if s.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
        s.trim_start_matches('-').into()
    } else {
        s
    }
}

pub(super) type DrawResult = Result<(), Box<dyn std::error::Error>>;
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A figure drawn the same way on the SVG and the bitmap backend.
pub(super) trait Figure {
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static;
}

/// Draws `fig` as `dir/name.svg` and `dir/name.png`, text measured (and in the PNG painted) by
/// [`Glyphs`].
pub(super) fn save(dir: &Path, name: &str, fig: &impl Figure) -> Result<()> {
    check_fonts()?;
    let svg = dir.join(format!("{name}.svg"));
    fig.draw(&Glyphs::measuring(SVGBackend::new(&svg, fig.size())).into_drawing_area())
        .map_err(|e| anyhow!("{}: {e}", svg.display()))?;
    let png = dir.join(format!("{name}.png"));
    fig.draw(&Glyphs::painting(BitMapBackend::new(&png, fig.size())).into_drawing_area())
        .map_err(|e| anyhow!("{}: {e}", png.display()))
}

/// Light grid, few readable ticks, axis descriptions: the mesh every chart here uses.
fn mesh<'a, 'b, DB: DrawingBackend>(
    chart: &'b mut Chart<'a, DB>,
    x_desc: &str,
    y_desc: &str,
) -> plotters::chart::MeshStyle<'a, 'b, RangedCoordf64, RangedCoordf64, DB> {
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(x_desc)
        .y_desc(y_desc)
        .x_labels(7)
        .y_labels(7)
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 13))
        .bold_line_style(BLACK.mix(0.12))
        .light_line_style(TRANSPARENT);
    mesh
}

/// A captioned line chart with a labelled mesh on `area`.
fn line_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x: Range<f64>,
    (lo, hi): (f64, f64),
    x_desc: &str,
    y_desc: &str,
) -> Result<Chart<'a, DB>, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let (x_span, y_span) = (x.end - x.start, hi - lo);
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 16))
        .margin(8)
        .margin_right(24)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x, lo..hi)?;
    mesh(&mut chart, x_desc, y_desc)
        .x_label_formatter(&|v| tick_label(*v, x_span))
        .y_label_formatter(&|v| tick_label(*v, y_span))
        .draw()?;
    Ok(chart)
}

/// One line.
fn curve<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    points: impl IntoIterator<Item = (f64, f64)>,
    style: ShapeStyle,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    chart.draw_series(LineSeries::new(points, style))?;
    Ok(())
}

/// Splits a legend strip off the bottom of `root`, draws one entry per `(label, colour)` there, centred
/// in a row (a line swatch, then the label), and returns the area above it for the plots: the legend
/// never covers a curve.
fn legend_below<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    entries: &[(String, RGBColor)],
) -> Result<DrawingArea<DB, Shift>, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let (w, h) = root.dim_in_pixel();
    let (plots, strip) = root.split_vertically(h.saturating_sub(LEGEND_H));
    const SWATCH: i32 = 24;
    const SPACE: i32 = 28;
    let widths: Vec<i32> =
        entries.iter().map(|(label, _)| text_width(label, 13) as i32 + SWATCH + 6).collect();
    let total: i32 = widths.iter().sum::<i32>() + SPACE * (entries.len() as i32 - 1).max(0);
    let mut x = (w as i32 - total) / 2;
    let y = LEGEND_H as i32 / 2;
    for ((label, colour), width) in entries.iter().zip(widths) {
        strip.draw(&PathElement::new([(x, y), (x + SWATCH, y)], colour.stroke_width(3)))?;
        let style = TextStyle::from((FONT, 13).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
        strip.draw(&Text::new(label.clone(), (x + SWATCH + 6, y), style))?;
        x += width + SPACE;
    }
    Ok(plots)
}

/// Width in pixels of `s` at font size `size`, as [`Glyphs`] lays it out.
fn text_width(s: &str, size: u32) -> u32 {
    text_size(s, FONT, f64::from(size)).map_or(0, |(w, _)| w)
}

/// Stage boundaries on a chart over episodes: a dashed vertical line where each stage after the first
/// starts, and each stage's name near the top of its span, placed clear of the other names.
/// `starts[i]` is the first episode of stage `i`.
fn stage_marks<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    names: &[&str],
    starts: &[f64],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let (y_lo, y_hi) = {
        let y = chart.y_range();
        (y.start, y.end)
    };
    let (px_x, px_y) = chart.plotting_area().get_pixel_range();
    let mut placer = Placer::new(Rect { x0: px_x.start, y0: px_y.start, x1: px_x.end, y1: px_y.end });
    for (&name, &start) in names.iter().zip(starts) {
        if start > 1.0 {
            chart.draw_series([DashedPathElement::new(
                [(start, y_lo), (start, y_hi)],
                6,
                4,
                BLACK.mix(0.55),
            )])?;
        }
        let anchor = chart.backend_coord(&(start, y_hi));
        let size = text_size(name, FONT, 12.0).map_err(|e| anyhow!(e))?;
        let at = placer.place(anchor, size, 4);
        let grey = BLACK.mix(0.75);
        let style = TextStyle::from((FONT, 12).into_font()).color(&grey).pos(Pos::new(HPos::Left, VPos::Top));
        chart.draw_series([EmptyElement::at((start, y_hi))
            + Text::new(name.to_string(), (at.0 - anchor.0, at.1 - anchor.1), style)])?;
    }
    Ok(())
}

/// Returns per stage, one panel a stage: each seed's smoothed curve and their mean.
struct Stages<'a>(&'a Manifest, &'a [SeedRuns]);

impl Figure for Stages<'_> {
    fn size(&self) -> (u32, u32) {
        SIZE_WIDE
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let Stages(m, runs) = *self;
        root.fill(&WHITE)?;
        let panels = root.split_evenly((1, m.stages.len().max(1)));
        for (i, (stage, area)) in m.stages.iter().zip(panels.iter()).enumerate() {
            let seeds = smoothed(runs.iter().map(|r| returns(&r.stages[i], &m.role)), m.window);
            let len = seeds.iter().map(Vec::len).max().unwrap_or(0).max(2);
            let all: Vec<&[f64]> = seeds.iter().map(Vec::as_slice).collect();
            let y_desc =
                if i == 0 { format!("{} return ({}-ep. mean)", m.role, m.window) } else { String::new() };
            let caption = format!("{} ({})", stage.name, stage.scenario);
            let mut chart = line_chart(area, &caption, 1.0..len as f64, y_range(&all), "episode", &y_desc)?;
            for s in &seeds {
                curve(&mut chart, per_episode(s), SCL.mix(0.25).stroke_width(1))?;
            }
            curve(&mut chart, per_episode(&mean_curve(&seeds)), SCL.stroke_width(2))?;
        }
        root.present()?;
        Ok(())
    }
}

/// SCL against straight training: the whole run, and the target scenario alone.
struct Versus<'a>(&'a Manifest, &'a [SeedRuns]);

impl Figure for Versus<'_> {
    fn size(&self) -> (u32, u32) {
        SIZE_WIDE
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let Versus(m, runs) = *self;
        root.fill(&WHITE)?;
        let entries = [(m.name.clone(), SCL), ("straight".to_string(), STRAIGHT)];
        let plots = legend_below(root, &entries)?;
        let panels = plots.split_evenly((1, 2));
        let straight = mean_curve(&smoothed(runs.iter().map(|r| returns(&r.baseline, &m.role)), m.window));
        // Left: the whole run, stages one after another, against straight training.
        let whole: Vec<Vec<f64>> = runs
            .iter()
            .map(|r| {
                r.stages
                    .iter()
                    .flat_map(|s| moving_average(&returns(s, &m.role), m.window))
                    .collect::<Vec<f64>>()
            })
            .collect();
        let whole = mean_curve(&whole);
        // First episode of each stage in the whole run (stages as long as their shortest seed's).
        let starts: Vec<f64> = {
            let mut acc = 0;
            (0..m.stages.len())
                .map(|i| {
                    let start = acc + 1;
                    acc += runs.iter().map(|r| r.stages[i].len()).min().unwrap_or(0);
                    start as f64
                })
                .collect()
        };
        let names: Vec<&str> = m.stages.iter().map(|s| s.name.as_str()).collect();
        let target = mean_curve(&smoothed(
            runs.iter().map(|r| returns(r.stages.last().map(Vec::as_slice).unwrap_or(&[]), &m.role)),
            m.window,
        ));
        let y_desc = format!("{} return ({}-ep. mean)", m.role, m.window);
        for (p, (title, scl)) in
            [("whole run (episodes over all stages)", &whole), ("target scenario (episodes in it)", &target)]
                .into_iter()
                .enumerate()
        {
            let len = scl.len().max(straight.len()).max(2);
            let (lo, mut hi) = y_range(&[scl, &straight]);
            if p == 0 {
                // Headroom for the stage names above the curves.
                hi += (hi - lo) * 0.1;
            }
            let caption = format!("SCL vs straight — {title}");
            let mut chart = line_chart(&panels[p], &caption, 1.0..len as f64, (lo, hi), "episode", &y_desc)?;
            if p == 0 {
                stage_marks(&mut chart, &names, &starts)?;
            }
            curve(&mut chart, per_episode(scl), SCL.stroke_width(2))?;
            curve(&mut chart, per_episode(&straight), STRAIGHT.stroke_width(2))?;
        }
        root.present()?;
        Ok(())
    }
}

/// Win rates of SCL and straight training, pooled over seeds, with 95% Wilson intervals.
struct Wins<'a>(&'a Manifest, &'a [SeedRuns]);

impl Figure for Wins<'_> {
    fn size(&self) -> (u32, u32) {
        SIZE_BARS
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let Wins(m, runs) = *self;
        root.fill(&WHITE)?;
        let pooled = |f: &dyn Fn(&SeedRuns) -> (u64, u64)| {
            runs.iter().map(f).fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
        };
        let bars = [
            (m.name.clone(), pooled(&|r| wins(&r.eval_scl, &m.team)), SCL),
            ("straight".to_string(), pooled(&|r| wins(&r.eval_baseline, &m.team)), STRAIGHT),
        ]
        .map(|(name, (w, n), colour)| {
            let rate = crate::rl::eval::Rate::of(w, n);
            RateBar {
                lines: vec![name, format!("{:.1}% ({w}/{n})", 100.0 * rate.rate)],
                rate,
                colour,
                seeds: Vec::new(),
            }
        });
        rate_bars(root, &format!("{} win rate, 95% Wilson interval", m.team), &bars)?;
        root.present()?;
        Ok(())
    }
}

/// One bar of a win-rate chart.
pub(super) struct RateBar {
    /// Lines of text under the bar.
    pub lines: Vec<String>,
    /// The pooled rate and its 95% Wilson interval, drawn as the bar and its whisker.
    pub rate: crate::rl::eval::Rate,
    pub colour: RGBColor,
    /// Per-seed rates in percent, drawn as dots over the bar.
    pub seeds: Vec<f64>,
}

/// A win-rate chart (0–100%): per bar the rate, its interval as a whisker, the seeds as dots and the
/// bar's lines of text under it.
pub(super) fn rate_bars<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    caption: &str,
    bars: &[RateBar],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let lines = bars.iter().map(|b| b.lines.len()).max().unwrap_or(0) as u32;
    let mut chart = ChartBuilder::on(root)
        .caption(caption, (FONT, 16))
        .margin(12)
        .x_label_area_size(12 + BAR_LINE_H * lines)
        .y_label_area_size(52)
        .build_cartesian_2d(0f64..bars.len().max(1) as f64, 0f64..100f64)?;
    mesh(&mut chart, "", "win rate (%)")
        .disable_x_mesh()
        .x_labels(0)
        .y_label_formatter(&|v| format!("{v:.0}"))
        .draw()?;
    let whisker = BLACK.stroke_width(2);
    for (i, bar) in bars.iter().enumerate() {
        let x = i as f64;
        let r = &bar.rate;
        let (rate, lo, hi) = (100.0 * r.rate, 100.0 * r.lo, 100.0 * r.hi);
        chart.draw_series([Rectangle::new(
            [(x + 0.2, 0.0), (x + 0.8, rate)],
            bar.colour.mix(0.75).filled(),
        )])?;
        chart.draw_series([
            PathElement::new([(x + 0.5, lo), (x + 0.5, hi)], whisker),
            PathElement::new([(x + 0.42, lo), (x + 0.58, lo)], whisker),
            PathElement::new([(x + 0.42, hi), (x + 0.58, hi)], whisker),
        ])?;
        let k = bar.seeds.len().max(1) as f64;
        chart.draw_series(
            bar.seeds
                .iter()
                .enumerate()
                .map(|(j, &y)| Circle::new((x + 0.3 + 0.4 * (j as f64 + 0.5) / k, y), 4, BLACK.filled())),
        )?;
        let style = TextStyle::from((FONT, 13).into_font()).pos(Pos::new(HPos::Center, VPos::Top));
        chart.draw_series(bar.lines.iter().enumerate().map(|(l, line)| {
            EmptyElement::at((x + 0.5, 0.0))
                + Text::new(line.clone(), (0, 8 + (BAR_LINE_H * l as u32) as i32), style.clone())
        }))?;
    }
    Ok(())
}

/// Compared training runs: a panel per role, return over env steps, per group the mean over seeds with
/// the min–max band over seeds shaded, coloured by [`PALETTE`] in group order.
struct Compare<'a> {
    panels: &'a [RolePanel],
    groups: &'a [String],
    window: usize,
}

impl Figure for Compare<'_> {
    fn size(&self) -> (u32, u32) {
        (PANEL_W * self.panels.len().max(1) as u32, SIZE_WIDE.1)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        // One legend for all panels: a group's seed count is the most seeds it has in any panel.
        let entries: Vec<(String, RGBColor)> = self
            .groups
            .iter()
            .enumerate()
            .map(|(g, name)| {
                let seeds =
                    self.panels.iter().filter_map(|p| p.bands.get(g)?.as_ref()).map(|b| b.seeds).max();
                let seeds = seeds.unwrap_or(0);
                let label = format!("{name} ({seeds} seed{})", if seeds == 1 { "" } else { "s" });
                (label, PALETTE[g % PALETTE.len()])
            })
            .collect();
        let plots = legend_below(root, &entries)?;
        let areas = plots.split_evenly((1, self.panels.len().max(1)));
        for (panel, area) in self.panels.iter().zip(areas.iter()) {
            let bands = panel.bands.iter().flatten();
            let (x0, x1) = bands.clone().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), band| {
                (a.min(band.x.first().copied().unwrap_or(a)), b.max(band.x.last().copied().unwrap_or(b)))
            });
            let (x0, x1) = if x0 < x1 {
                (x0, x1)
            } else if x0.is_finite() {
                (x0 - 1.0, x0 + 1.0)
            } else {
                (0.0, 1.0)
            };
            let ys: Vec<&[f64]> = bands.flat_map(|b| [b.lo.as_slice(), b.hi.as_slice()]).collect();
            let caption = format!("{} ({})", panel.role, panel.team);
            let y_desc = format!("{} return ({}-ep. mean)", panel.role, self.window);
            let mut chart = line_chart(area, &caption, x0..x1, y_range(&ys), "env steps", &y_desc)?;
            for (g, band) in panel.bands.iter().enumerate() {
                let Some(band) = band else { continue };
                let color = PALETTE[g % PALETTE.len()];
                let edge = band.x.iter().zip(&band.hi).chain(band.x.iter().zip(&band.lo).rev());
                chart.draw_series([Polygon::new(
                    edge.map(|(&x, &y)| (x, y)).collect::<Vec<_>>(),
                    color.mix(0.2),
                )])?;
                curve(
                    &mut chart,
                    band.x.iter().copied().zip(band.mean.iter().copied()),
                    color.stroke_width(2),
                )?;
            }
        }
        root.present()?;
        Ok(())
    }
}

/// Draws every plot of the curriculum report into `RUN/plots/` as SVG and PNG; returns the SVG paths
/// relative to `run`, for `report.md`.
pub fn write_all(run: &Path, m: &Manifest, runs: &[SeedRuns]) -> Result<Vec<String>> {
    let dir = run.join("plots");
    std::fs::create_dir_all(&dir)?;
    save(&dir, "returns-per-stage", &Stages(m, runs))?;
    save(&dir, "scl-vs-straight", &Versus(m, runs))?;
    save(&dir, "win-rate", &Wins(m, runs))?;
    Ok(["returns-per-stage", "scl-vs-straight", "win-rate"].map(|n| format!("plots/{n}.svg")).into())
}

/// Draws the comparison figure into `OUT/plots/compare-returns.{svg,png}`; returns the SVG path
/// relative to `out`, for `compare.md`. `groups` names the groups the panels' bands belong to.
pub fn write_compare(out: &Path, panels: &[RolePanel], groups: &[String], window: usize) -> Result<String> {
    let dir = out.join("plots");
    std::fs::create_dir_all(&dir)?;
    save(&dir, "compare-returns", &Compare { panels, groups, window })?;
    Ok("plots/compare-returns.svg".into())
}
