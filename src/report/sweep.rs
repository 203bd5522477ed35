//! The report of a sweep directory (`mrs report --sweep DIR`): one table over all grid cells, the
//! cross-play table, a plot of the win rates with their spread over seeds, and `sweep.json`.
//!
//! Per grid cell (every grid value but the seed) and evaluated arm: the seeds that finished, the win rate
//! pooled over their evaluation rounds with its 95% Wilson interval ([`Rate`]), the mean ± sd over seeds
//! of the per-seed win rate and of every indicator a task recorded, and the interquartile mean over
//! seeds with a 95% percentile-bootstrap interval ([`stats::iqm`], [`stats::bootstrap_ci`]). A sweep
//! with unfinished tasks is reported as incomplete, naming them. Everything comes from `plan.json`,
//! the tasks' `task.json` and the predators' `evals.json` (cross-play).

use super::plots::{DrawResult, Figure, PALETTE, RateBar, rate_bars};
use super::{rate_cell, stats};
use crate::rl::eval::Rate;
use crate::run::sweep::{Arm, Plan, PlanTask, TaskDone, task_dir};
use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// File name of the markdown report in a sweep directory.
pub const SWEEP_MD: &str = "sweep.md";
/// File name of the machine-readable report beside it.
pub const SWEEP_JSON: &str = "sweep.json";
/// Seed of the bootstrap resampling (fixed: the same results give the same report).
const BOOTSTRAP_SEED: u64 = 0x5eed;

/// A quantity over seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OverSeeds {
    /// Seeds with a value.
    pub n: usize,
    pub mean: Option<f64>,
    /// Sample standard deviation (`None` below two seeds).
    pub sd: Option<f64>,
    /// Interquartile mean and its 95% percentile-bootstrap interval.
    pub iqm: Option<f64>,
    pub iqm_ci: Option<(f64, f64)>,
}

impl OverSeeds {
    /// The summary of one value per seed (values that are not finite are left out).
    pub fn of(xs: &[f64]) -> OverSeeds {
        let xs: Vec<f64> = xs.iter().copied().filter(|x| x.is_finite()).collect();
        OverSeeds {
            n: xs.len(),
            mean: stats::mean(&xs),
            sd: stats::sample_sd(&xs),
            iqm: stats::iqm(&xs),
            iqm_ci: stats::bootstrap_ci(&xs, stats::iqm, stats::BOOTSTRAP_RESAMPLES, 0.95, BOOTSTRAP_SEED),
        }
    }
}

/// One seed of a cell.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeedRow {
    pub seed: u64,
    pub task: String,
    pub wins: u64,
    pub rounds: u64,
    pub indicators: BTreeMap<String, f64>,
}

/// One grid cell and arm, over its seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CellRow {
    pub cell: String,
    /// `self` (a trained run in self-play), `SCL` or `straight` (a curriculum's two final policies).
    pub arm: String,
    pub team: String,
    /// Seeds the plan has for the cell, and those that finished.
    pub seeds_planned: usize,
    pub seeds: Vec<u64>,
    /// Evaluation rounds over all finished seeds, and the wins over them with the 95% Wilson interval.
    pub rounds: u64,
    pub win_rate: Rate,
    /// The per-seed win rate over seeds.
    pub win_rate_over_seeds: OverSeeds,
    pub indicators: BTreeMap<String, OverSeeds>,
    pub per_seed: Vec<SeedRow>,
}

/// Cross-play: one cell's predators against another cell's opponents, pooled over seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CrossRow {
    pub predators: String,
    pub opponents: String,
    pub seeds: Vec<u64>,
    pub rounds: u64,
    pub win_rate: Rate,
}

/// `sweep.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepReport {
    pub sweep: String,
    pub kind: String,
    /// Whether every task finished.
    pub complete: bool,
    pub tasks: usize,
    pub finished: usize,
    /// Ids of the tasks without `task.json`.
    pub missing: Vec<String>,
    pub cells: Vec<CellRow>,
    pub cross_play: Vec<CrossRow>,
}

/// The report of sweep directory `dir`, from its files alone.
pub fn read(dir: &Path) -> Result<SweepReport> {
    let plan = Plan::read(dir)?;
    let mut done: Vec<(&PlanTask, TaskDone)> = Vec::new();
    let mut missing = Vec::new();
    for t in &plan.tasks {
        match TaskDone::read(&task_dir(dir, t))? {
            Some(d) => done.push((t, d)),
            None => missing.push(t.id.clone()),
        }
    }
    // Cells and arms in plan order.
    let mut keys: Vec<(String, String)> = Vec::new();
    for (t, d) in &done {
        for a in &d.arms {
            let k = (t.cell.clone(), a.name.clone());
            if !keys.contains(&k) {
                keys.push(k);
            }
        }
    }
    let mut cells = Vec::new();
    for (cell, arm) in keys {
        let rows: Vec<(&PlanTask, &Arm)> = done
            .iter()
            .filter(|(t, _)| t.cell == cell)
            .filter_map(|(t, d)| d.arms.iter().find(|a| a.name == arm).map(|a| (*t, a)))
            .collect();
        let (wins, rounds) = rows.iter().fold((0, 0), |(w, n), (_, a)| (w + a.wins, n + a.rounds));
        let rates: Vec<f64> =
            rows.iter().filter(|(_, a)| a.rounds > 0).map(|(_, a)| Rate::of(a.wins, a.rounds).rate).collect();
        let mut names: Vec<&String> = rows.iter().flat_map(|(_, a)| a.indicators.keys()).collect();
        names.sort();
        names.dedup();
        let indicators = names
            .iter()
            .map(|n| {
                let xs: Vec<f64> = rows.iter().filter_map(|(_, a)| a.indicators.get(*n).copied()).collect();
                ((*n).clone(), OverSeeds::of(&xs))
            })
            .collect();
        cells.push(CellRow {
            team: rows.first().map(|(_, a)| a.team.clone()).unwrap_or_default(),
            seeds_planned: plan.tasks.iter().filter(|t| t.cell == cell).count(),
            seeds: rows.iter().map(|(t, _)| t.seed).collect(),
            rounds,
            win_rate: Rate::of(wins, rounds),
            win_rate_over_seeds: OverSeeds::of(&rates),
            indicators,
            per_seed: rows
                .iter()
                .map(|(t, a)| SeedRow {
                    seed: t.seed,
                    task: t.id.clone(),
                    wins: a.wins,
                    rounds: a.rounds,
                    indicators: a.indicators.clone(),
                })
                .collect(),
            cell,
            arm,
        });
    }
    let cross_play = cross_play(dir, &plan, &done)?;
    Ok(SweepReport {
        sweep: plan.name.clone(),
        kind: plan.kind.clone(),
        complete: missing.is_empty(),
        tasks: plan.tasks.len(),
        finished: done.len(),
        missing,
        cells,
        cross_play,
    })
}

/// The last path component of a saved evaluation's side (run directories are named by task id).
fn file_name(side: &str) -> &str {
    Path::new(side).file_name().and_then(|n| n.to_str()).unwrap_or(side)
}

/// Cross-play results kept in the finished tasks' `evals.json`, pooled by (predators' cell, opponents'
/// cell); each pair of tasks counted once (the last result kept for it).
fn cross_play(dir: &Path, plan: &Plan, done: &[(&PlanTask, TaskDone)]) -> Result<Vec<CrossRow>> {
    let mut pairs: BTreeMap<(usize, usize), (u64, u64)> = BTreeMap::new();
    for (a, _) in done {
        for e in crate::rl::eval::read_saved(&task_dir(dir, a))? {
            if file_name(&e.report.predators) != a.id {
                continue;
            }
            let Some(b) = plan.tasks.iter().find(|t| t.id == file_name(&e.report.opponents)) else {
                continue;
            };
            if b.id == a.id || b.seed != a.seed {
                continue;
            }
            pairs.insert((a.index, b.index), (e.report.wins.count, e.report.rounds));
        }
    }
    let mut rows: Vec<CrossRow> = Vec::new();
    for ((a, b), (wins, rounds)) in pairs {
        let (ta, tb) = (&plan.tasks[a], &plan.tasks[b]);
        match rows.iter_mut().find(|r| r.predators == ta.cell && r.opponents == tb.cell) {
            Some(r) => {
                r.seeds.push(ta.seed);
                r.rounds += rounds;
                r.win_rate = Rate::of(r.win_rate.count + wins, r.rounds);
            }
            None => rows.push(CrossRow {
                predators: ta.cell.clone(),
                opponents: tb.cell.clone(),
                seeds: vec![ta.seed],
                rounds,
                win_rate: Rate::of(wins, rounds),
            }),
        }
    }
    Ok(rows)
}

/// `iqm [lo, hi]`, or `–`.
fn iqm_cell(s: &OverSeeds, scale: f64, digits: usize) -> String {
    match (s.iqm, s.iqm_ci) {
        (Some(m), Some((lo, hi))) => {
            format!("{:.digits$} [{:.digits$}, {:.digits$}]", m * scale, lo * scale, hi * scale)
        }
        _ => "–".into(),
    }
}

/// `mean ± sd` of a summary (sd left out for one seed), as [`super::mean_sd`] writes it, or `–`.
fn mean_sd_of(s: &OverSeeds, scale: f64, digits: usize) -> String {
    match (s.mean, s.sd) {
        (Some(m), Some(sd)) => format!("{:.digits$} ± {:.digits$}", m * scale, sd * scale),
        (Some(m), None) => format!("{:.digits$}", m * scale),
        _ => "–".into(),
    }
}

/// The report's markdown.
pub fn markdown(r: &SweepReport, plots: &[String], notes: &[String]) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# Sweep report: {}\n", r.sweep);
    if r.complete {
        let _ = writeln!(out, "Complete: all {} tasks finished.\n", r.tasks);
    } else {
        let _ = writeln!(
            out,
            "**Incomplete**: {} of {} tasks finished; missing: {}.\n",
            r.finished,
            r.tasks,
            r.missing.join(", ")
        );
    }
    let mut names: Vec<&String> = r.cells.iter().flat_map(|c| c.indicators.keys()).collect();
    names.sort();
    names.dedup();
    let _ = write!(
        out,
        "| cell | arm | seeds | win rate, pooled [95% Wilson] | win rate over seeds, mean ± sd (%) | IQM over seeds [95% bootstrap] (%) |"
    );
    for n in &names {
        let _ = write!(out, " {n}, mean ± sd |");
    }
    let _ = writeln!(out, "\n|{}", "---|".repeat(6 + names.len()));
    for c in &r.cells {
        let seeds: Vec<String> = c.seeds.iter().map(u64::to_string).collect();
        let _ = write!(
            out,
            "| {} | {} | {} ({}/{}) | {} | {} | {} |",
            c.cell,
            c.arm,
            seeds.join(", "),
            c.seeds.len(),
            c.seeds_planned,
            rate_cell(c.win_rate.count, c.rounds),
            mean_sd_of(&c.win_rate_over_seeds, 100.0, 1),
            iqm_cell(&c.win_rate_over_seeds, 100.0, 1),
        );
        for n in &names {
            let cell = c.indicators.get(*n).map_or_else(|| "–".into(), |s| mean_sd_of(s, 1.0, 2));
            let _ = write!(out, " {cell} |");
        }
        let _ = writeln!(out);
    }
    if !r.cross_play.is_empty() {
        let _ = writeln!(
            out,
            "\n## Cross-play (predators of one cell against the opponents of another, same seed)\n"
        );
        let _ = writeln!(
            out,
            "| predators | opponents | seeds | predators' win rate, pooled [95% Wilson] |\n|---|---|---|---|"
        );
        for x in &r.cross_play {
            let seeds: Vec<String> = x.seeds.iter().map(u64::to_string).collect();
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} |",
                x.predators,
                x.opponents,
                seeds.join(", "),
                rate_cell(x.win_rate.count, x.rounds)
            );
        }
    }
    let _ = writeln!(
        out,
        "\nWin rates count the primary team's wins over evaluation rounds without exploration noise. Per-seed \
         values are each task's own; the interquartile mean's interval resamples the seeds."
    );
    super::plots_and_notes(&mut out, plots, notes);
    out
}

/// Writes `sweep.md`, `sweep.json` and `plots/sweep-win-rate.{svg,png}` into sweep directory `dir`;
/// returns the report and the markdown's path.
pub fn write(dir: &Path) -> Result<(SweepReport, PathBuf)> {
    let report = read(dir)?;
    let mut notes = Vec::new();
    let plots = match write_plot(dir, &report) {
        Ok(p) => vec![p],
        Err(e) => {
            notes.push(format!("plot not drawn: {e:#}"));
            Vec::new()
        }
    };
    crate::run::write_atomic(&dir.join(SWEEP_JSON), serde_json::to_string_pretty(&report)?.as_bytes())?;
    let path = dir.join(SWEEP_MD);
    crate::run::write_atomic(&path, markdown(&report, &plots, &notes).as_bytes())?;
    Ok((report, path))
}

fn write_plot(dir: &Path, report: &SweepReport) -> Result<String> {
    let plots = dir.join("plots");
    std::fs::create_dir_all(&plots)?;
    super::plots::save(&plots, "sweep-win-rate", &WinRates(report))?;
    Ok("plots/sweep-win-rate.svg".into())
}

/// Win rate per cell and arm: the pooled rate as a bar with its Wilson interval, each seed as a dot.
struct WinRates<'a>(&'a SweepReport);

impl Figure for WinRates<'_> {
    fn size(&self) -> (u32, u32) {
        (240 + 160 * self.0.cells.len().max(1) as u32, 460)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let cells = &self.0.cells;
        root.fill(&WHITE)?;
        let team = cells.first().map_or("", |c| c.team.as_str());
        let bars: Vec<RateBar> = cells
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let words: Vec<&str> = c.cell.split(' ').collect();
                let mut lines: Vec<String> = words.chunks(2).take(3).map(|w| w.join(" ")).collect();
                if c.arm != "self" {
                    lines.push(c.arm.clone());
                }
                lines.push(format!("{:.1}%", 100.0 * c.win_rate.rate));
                let seeds = c.per_seed.iter().filter(|s| s.rounds > 0);
                RateBar {
                    lines,
                    rate: c.win_rate,
                    colour: PALETTE[i % PALETTE.len()],
                    seeds: seeds.map(|s| 100.0 * s.wins as f64 / s.rounds as f64).collect(),
                }
            })
            .collect();
        rate_bars(root, &format!("{team} win rate: pooled [95% Wilson]; dots: seeds"), &bars)?;
        root.present()?;
        Ok(())
    }
}
