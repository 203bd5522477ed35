//! The reports' plots (plotters, each as SVG and PNG): return curves per stage, SCL against straight
//! training on the same axes (Figs. 10–12, 14–16), win-rate bars with 95% intervals (Figs. 13, 17), and
//! the comparison of training runs: return per role over env steps, one band per algorithm (Fig. 8).

use super::compare::RolePanel;
use super::stats::moving_average;
use super::{Manifest, SeedRuns, returns, wins};
use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::ops::Range;
use std::path::Path;
use std::sync::OnceLock;

pub(super) const FONT: &str = "sans-serif";
const SIZE_WIDE: (u32, u32) = (1200, 420);
const SIZE_BARS: (u32, u32) = (520, 420);
/// Width of one role's panel in the comparison figure.
const PANEL_W: u32 = 440;
const SCL: RGBColor = RGBColor(31, 119, 180);
const STRAIGHT: RGBColor = RGBColor(214, 39, 40);
/// Colours of the compared groups, in group order (the first two are SCL's and straight training's).
pub const PALETTE: [RGBColor; 5] =
    [SCL, STRAIGHT, RGBColor(44, 160, 44), RGBColor(255, 127, 14), RGBColor(148, 103, 189)];

/// Registers the font for text in bitmaps: `MRS_FONT` when set, else Ubuntu Light as shipped inside the
/// `epaint_default_fonts` crate (the one `render` uses), so no system font is needed.
pub(super) fn ensure_font() -> Result<()> {
    static FONT_READY: OnceLock<Result<(), String>> = OnceLock::new();
    FONT_READY
        .get_or_init(|| {
            let bytes: &'static [u8] = match std::env::var("MRS_FONT") {
                Ok(path) => match std::fs::read(&path) {
                    // The font registry wants 'static bytes; one font per process, loaded once.
                    Ok(bytes) => Box::leak(bytes.into_boxed_slice()),
                    Err(e) => return Err(format!("MRS_FONT={path}: {e}")),
                },
                Err(_) => epaint_default_fonts::UBUNTU_LIGHT,
            };
            plotters::style::register_font(FONT, FontStyle::Normal, bytes)
                .map_err(|_| "the plot font could not be parsed".to_string())
        })
        .clone()
        .map_err(|e| anyhow!(e))
}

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

pub(super) type DrawResult = Result<(), Box<dyn std::error::Error>>;
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A figure drawn the same way on the SVG and the bitmap backend.
pub(super) trait Figure {
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static;
}

/// Draws `fig` as `dir/name.svg` and `dir/name.png`.
pub(super) fn save(dir: &Path, name: &str, fig: &impl Figure) -> Result<()> {
    let svg = dir.join(format!("{name}.svg"));
    fig.draw(&SVGBackend::new(&svg, fig.size()).into_drawing_area())
        .map_err(|e| anyhow!("{}: {e}", svg.display()))?;
    let png = dir.join(format!("{name}.png"));
    fig.draw(&BitMapBackend::new(&png, fig.size()).into_drawing_area())
        .map_err(|e| anyhow!("{}: {e}", png.display()))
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
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 16))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(52)
        .build_cartesian_2d(x, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&|x| format!("{x:.0}"))
        .label_style((FONT, 12))
        .draw()?;
    Ok(chart)
}

/// One line; with a label, also a legend entry.
fn curve<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    points: impl IntoIterator<Item = (f64, f64)>,
    style: ShapeStyle,
    label: Option<&str>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let series = chart.draw_series(LineSeries::new(points, style))?;
    if let Some(label) = label {
        series.label(label).legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], style));
    }
    Ok(())
}

/// The legend of the labelled curves.
fn legend<'a, DB: DrawingBackend + 'a>(chart: &mut Chart<'a, DB>, position: SeriesLabelPosition) -> DrawResult
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .label_font((FONT, 12))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK.mix(0.3))
        .position(position)
        .draw()?;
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
                curve(&mut chart, per_episode(s), SCL.mix(0.25).stroke_width(1), None)?;
            }
            curve(&mut chart, per_episode(&mean_curve(&seeds)), SCL.stroke_width(2), None)?;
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
        let panels = root.split_evenly((1, 2));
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
        let bounds: Vec<usize> = {
            let mut acc = 0;
            (0..m.stages.len())
                .map(|i| {
                    acc += runs.iter().map(|r| r.stages[i].len()).min().unwrap_or(0);
                    acc
                })
                .collect()
        };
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
            let (lo, hi) = y_range(&[scl, &straight]);
            let caption = format!("SCL vs straight — {title}");
            let mut chart = line_chart(&panels[p], &caption, 1.0..len as f64, (lo, hi), "episode", &y_desc)?;
            if p == 0 {
                for &b in &bounds[..bounds.len().saturating_sub(1)] {
                    curve(&mut chart, [(b as f64, lo), (b as f64, hi)], BLACK.mix(0.3).into(), None)?;
                }
            }
            curve(&mut chart, per_episode(scl), SCL.stroke_width(2), Some(&m.name))?;
            curve(&mut chart, per_episode(&straight), STRAIGHT.stroke_width(2), Some("straight"))?;
            legend(&mut chart, SeriesLabelPosition::LowerRight)?;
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
        ];
        let mut chart = ChartBuilder::on(root)
            .caption(format!("{} win rate, 95% Wilson interval", m.team), (FONT, 16))
            .margin(12)
            .x_label_area_size(32)
            .y_label_area_size(48)
            .build_cartesian_2d(0f64..2f64, 0f64..100f64)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .y_desc("win rate (%)")
            .label_style((FONT, 12))
            .draw()?;
        for (i, (name, (w, n), color)) in bars.iter().enumerate() {
            let x = i as f64;
            let r = crate::rl::eval::Rate::of(*w, *n);
            let (rate, lo, hi) = (100.0 * r.rate, r.lo, r.hi);
            chart.draw_series([Rectangle::new([(x + 0.2, 0.0), (x + 0.8, rate)], color.filled())])?;
            chart.draw_series([
                PathElement::new([(x + 0.5, 100.0 * lo), (x + 0.5, 100.0 * hi)], BLACK.stroke_width(2)),
                PathElement::new([(x + 0.42, 100.0 * lo), (x + 0.58, 100.0 * lo)], BLACK.stroke_width(2)),
                PathElement::new([(x + 0.42, 100.0 * hi), (x + 0.58, 100.0 * hi)], BLACK.stroke_width(2)),
            ])?;
            chart.draw_series([Text::new(
                format!("{name}: {rate:.1}% ({w}/{n})"),
                (x + 0.12, (rate + 8.0).min(99.0)),
                (FONT, 12),
            )])?;
        }
        root.present()?;
        Ok(())
    }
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
        let areas = root.split_evenly((1, self.panels.len().max(1)));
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
                let label = format!(
                    "{} ({} seed{})",
                    self.groups[g],
                    band.seeds,
                    if band.seeds == 1 { "" } else { "s" }
                );
                curve(
                    &mut chart,
                    band.x.iter().copied().zip(band.mean.iter().copied()),
                    color.stroke_width(2),
                    Some(&label),
                )?;
            }
            legend(&mut chart, SeriesLabelPosition::LowerRight)?;
        }
        root.present()?;
        Ok(())
    }
}

/// Draws every plot of the curriculum report into `RUN/plots/` as SVG and PNG; returns the SVG paths
/// relative to `run`, for `report.md`.
pub fn write_all(run: &Path, m: &Manifest, runs: &[SeedRuns]) -> Result<Vec<String>> {
    ensure_font()?;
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
    ensure_font()?;
    let dir = out.join("plots");
    std::fs::create_dir_all(&dir)?;
    save(&dir, "compare-returns", &Compare { panels, groups, window })?;
    Ok("plots/compare-returns.svg".into())
}
