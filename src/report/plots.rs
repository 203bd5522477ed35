//! The report's plots (plotters, each as SVG and PNG): return curves per stage, SCL against straight
//! training on the same axes (Figs. 10–12, 14–16), and win-rate bars with 95% intervals (Figs. 13, 17).

use super::stats::moving_average;
use super::{Manifest, SeedRuns, returns, wins};
use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

const FONT: &str = "sans-serif";
const SIZE_WIDE: (u32, u32) = (1200, 420);
const SIZE_BARS: (u32, u32) = (520, 420);
const SCL: RGBColor = RGBColor(31, 119, 180);
const STRAIGHT: RGBColor = RGBColor(214, 39, 40);

/// Registers the font for text in bitmaps: `MRS_FONT` when set, else Ubuntu Light as shipped inside the
/// `epaint_default_fonts` crate (the one `render` uses), so no system font is needed.
fn ensure_font() -> Result<()> {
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

fn y_range(curves: &[&[f64]]) -> (f64, f64) {
    let vals = curves.iter().flat_map(|c| c.iter()).copied().filter(|v| v.is_finite());
    let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-3);
    (lo - pad, hi + pad)
}

type DrawResult = Result<(), Box<dyn std::error::Error>>;

fn draw_stages<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    m: &Manifest,
    runs: &[SeedRuns],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let panels = root.split_evenly((1, m.stages.len().max(1)));
    for (i, (stage, area)) in m.stages.iter().zip(panels.iter()).enumerate() {
        let seeds = smoothed(runs.iter().map(|r| returns(&r.stages[i], &m.role)), m.window);
        let mean = mean_curve(&seeds);
        let len = seeds.iter().map(Vec::len).max().unwrap_or(0).max(2);
        let all: Vec<&[f64]> = seeds.iter().map(Vec::as_slice).collect();
        let (lo, hi) = y_range(&all);
        let mut chart = ChartBuilder::on(area)
            .caption(format!("{} ({})", stage.name, stage.scenario), (FONT, 16))
            .margin(8)
            .x_label_area_size(32)
            .y_label_area_size(52)
            .build_cartesian_2d(1f64..len as f64, lo..hi)?;
        chart
            .configure_mesh()
            .x_desc("episode")
            .y_desc(if i == 0 { format!("{} return ({}-ep. mean)", m.role, m.window) } else { String::new() })
            .label_style((FONT, 12))
            .draw()?;
        for s in &seeds {
            chart.draw_series(LineSeries::new(
                s.iter().enumerate().map(|(k, &v)| ((k + 1) as f64, v)),
                SCL.mix(0.25).stroke_width(1),
            ))?;
        }
        chart.draw_series(LineSeries::new(
            mean.iter().enumerate().map(|(k, &v)| ((k + 1) as f64, v)),
            SCL.stroke_width(2),
        ))?;
    }
    root.present()?;
    Ok(())
}

fn draw_versus<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    m: &Manifest,
    runs: &[SeedRuns],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let panels = root.split_evenly((1, 2));
    let straight = mean_curve(&smoothed(runs.iter().map(|r| returns(&r.baseline, &m.role)), m.window));
    // Left: the whole run, stages one after another, against straight training.
    let whole: Vec<Vec<f64>> = runs
        .iter()
        .map(|r| {
            r.stages.iter().flat_map(|s| moving_average(&returns(s, &m.role), m.window)).collect::<Vec<f64>>()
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
    for (p, (title, scl)) in
        [("whole run (episodes over all stages)", &whole), ("target scenario (episodes in it)", &target)]
            .into_iter()
            .enumerate()
    {
        let len = scl.len().max(straight.len()).max(2);
        let (lo, hi) = y_range(&[scl, &straight]);
        let mut chart = ChartBuilder::on(&panels[p])
            .caption(format!("SCL vs straight — {title}"), (FONT, 16))
            .margin(8)
            .x_label_area_size(32)
            .y_label_area_size(52)
            .build_cartesian_2d(1f64..len as f64, lo..hi)?;
        chart
            .configure_mesh()
            .x_desc("episode")
            .y_desc(format!("{} return ({}-ep. mean)", m.role, m.window))
            .label_style((FONT, 12))
            .draw()?;
        if p == 0 {
            for &b in &bounds[..bounds.len().saturating_sub(1)] {
                chart.draw_series(LineSeries::new([(b as f64, lo), (b as f64, hi)], BLACK.mix(0.3)))?;
            }
        }
        chart
            .draw_series(LineSeries::new(
                scl.iter().enumerate().map(|(k, &v)| ((k + 1) as f64, v)),
                SCL.stroke_width(2),
            ))?
            .label(m.name.clone())
            .legend(|(x, y)| PathElement::new([(x, y), (x + 16, y)], SCL.stroke_width(2)));
        chart
            .draw_series(LineSeries::new(
                straight.iter().enumerate().map(|(k, &v)| ((k + 1) as f64, v)),
                STRAIGHT.stroke_width(2),
            ))?
            .label("straight")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 16, y)], STRAIGHT.stroke_width(2)));
        chart
            .configure_series_labels()
            .label_font((FONT, 12))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK.mix(0.3))
            .position(SeriesLabelPosition::LowerRight)
            .draw()?;
    }
    root.present()?;
    Ok(())
}

fn draw_wins<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, m: &Manifest, runs: &[SeedRuns]) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let pooled =
        |f: &dyn Fn(&SeedRuns) -> (u64, u64)| runs.iter().map(f).fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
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

/// Draws every plot of the report into `RUN/plots/` as SVG and PNG; returns the SVG paths relative
/// to `run`, for `report.md`.
pub fn write_all(run: &Path, m: &Manifest, runs: &[SeedRuns]) -> Result<Vec<String>> {
    ensure_font()?;
    let dir = run.join("plots");
    std::fs::create_dir_all(&dir)?;
    type Drawer<'a> = (&'a str, (u32, u32), fn(&Manifest, &[SeedRuns], &Path, bool) -> DrawResult);
    let plots: [Drawer; 3] = [
        ("returns-per-stage", SIZE_WIDE, |m, r, p, svg| {
            if svg {
                draw_stages(&SVGBackend::new(p, SIZE_WIDE).into_drawing_area(), m, r)
            } else {
                draw_stages(&BitMapBackend::new(p, SIZE_WIDE).into_drawing_area(), m, r)
            }
        }),
        ("scl-vs-straight", SIZE_WIDE, |m, r, p, svg| {
            if svg {
                draw_versus(&SVGBackend::new(p, SIZE_WIDE).into_drawing_area(), m, r)
            } else {
                draw_versus(&BitMapBackend::new(p, SIZE_WIDE).into_drawing_area(), m, r)
            }
        }),
        ("win-rate", SIZE_BARS, |m, r, p, svg| {
            if svg {
                draw_wins(&SVGBackend::new(p, SIZE_BARS).into_drawing_area(), m, r)
            } else {
                draw_wins(&BitMapBackend::new(p, SIZE_BARS).into_drawing_area(), m, r)
            }
        }),
    ];
    let mut out = Vec::new();
    for (name, _, draw) in plots {
        for svg in [true, false] {
            let ext = if svg { "svg" } else { "png" };
            let path = dir.join(format!("{name}.{ext}"));
            draw(m, runs, &path, svg).map_err(|e| anyhow!("{}: {e}", path.display()))?;
        }
        out.push(format!("plots/{name}.svg"));
    }
    Ok(out)
}
