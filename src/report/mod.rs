//! Curriculum reports: indicator tables and plots (plotters) from metrics alone; and, in [`compare`],
//! the comparison of plain training runs (Fig. 8).
//!
//! A curriculum run directory holds `curriculum.json` (the [`Manifest`]: stages, seeds, report settings)
//! and, per seed, one normal run directory per stage and one for the baseline (see [`stage_dir`]), each
//! with `metrics.jsonl` (training episodes, [`EpisodeRecord`]) and, for the target stage and the
//! baseline, `eval_rounds.jsonl` (evaluation rounds, same record format) and `eval_scripted.jsonl` (the
//! same final policy's rounds against the scenario's scripted opponents), and once the stage finished
//! `stage.json` ([`StageDone`]: where an `until` rule made it advance early). [`write`] turns these into
//! `report.md` and `plots/*.{svg,png}`; `mrs report RUN_DIR` calls it again at any time.
//!
//! The five indicators of Sect. 6.2, per seed, for the report role (the predators):
//! - jumpstart: mean return over the first `window` episodes in the target scenario;
//! - asymptotic performance: mean return over the last `window` episodes;
//! - learning speed: target-scenario episodes until the `window`-episode mean return reaches the threshold;
//! - computation time: wall seconds of all stages against the baseline, and the reduction in %;
//! - win rate: the team's wins over the evaluation rounds, with a 95% Wilson interval; beside it the
//!   same final policy's win rate against a best response and against the scripted opponents.
//!
//! The arms are ordered twice against each kind of opponent: by the pooled rounds' Wilson intervals
//! ([`Ordering::of`]) and seed by seed ([`SeedLevel`]: the paired difference of the two arms' win rates
//! on each seed, with its Student's t interval over seeds), because rounds of one seed share its trained
//! predators and pooled intervals understate the spread between seeds.

pub mod compare;
pub mod plots;
pub mod stats;
pub mod sweep;

use crate::run::EpisodeRecord;
use anyhow::Result;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub use crate::run::curriculum::{
    EVAL_ROUNDS, EVAL_SCRIPTED, MANIFEST, METRICS, Manifest, ManifestStage, STAGE_DONE, StageDone,
    best_response_name, eval_rounds, harden_best_response_name, hardened_name, nth_best_response_name,
    stage_dir,
};

pub use crate::run::read_records;

/// Everything recorded for one seed.
#[derive(Debug, Clone, Default)]
pub struct SeedRuns {
    pub seed: u64,
    /// Training episodes per stage, in stage order.
    pub stages: Vec<Vec<EpisodeRecord>>,
    /// Per stage, its `stage.json` (`None` while unfinished): whether it advanced early.
    pub done: Vec<Option<StageDone>>,
    pub baseline: Vec<EpisodeRecord>,
    /// Evaluation rounds of the target stage's and the baseline's final policies.
    pub eval_scl: Vec<EpisodeRecord>,
    pub eval_baseline: Vec<EpisodeRecord>,
    /// Evaluation rounds of the same policies against opponents trained as a best response to them
    /// (empty where none was trained).
    /// Pooled over the curriculum's `best_responses`; each one's rounds are in `br_each_*`.
    pub br_scl: Vec<EpisodeRecord>,
    pub br_baseline: Vec<EpisodeRecord>,
    /// Each best response's rounds, in order (`br-<arm>`, `br2-<arm>`, ...).
    pub br_each_scl: Vec<Vec<EpisodeRecord>>,
    pub br_each_baseline: Vec<Vec<EpisodeRecord>>,
    /// Evaluation rounds of the same policies against the scenario's scripted opponents (empty where the
    /// run has no `eval_scripted.jsonl`, e.g. one finished by an older binary).
    pub scripted_scl: Vec<EpisodeRecord>,
    pub scripted_baseline: Vec<EpisodeRecord>,
    /// With hardening (the manifest's `harden`), each arm's two further training runs, the best response
    /// its opponents start from and the hardening run itself (empty without): their wall time counts in
    /// the arm's computation time, and the evaluation rounds above are the hardening run's.
    pub harden_scl: Vec<Vec<EpisodeRecord>>,
    pub harden_baseline: Vec<Vec<EpisodeRecord>>,
}

/// Reads every seed's records of a curriculum run.
pub fn read_runs(run: &Path, manifest: &Manifest) -> Result<Vec<SeedRuns>> {
    let mut out = Vec::new();
    for &seed in &manifest.seeds {
        let mut s = SeedRuns { seed, ..SeedRuns::default() };
        for stage in &manifest.stages {
            let dir = stage_dir(run, seed, &stage.name);
            s.stages.push(read_records(&dir.join(METRICS))?);
            s.done.push(StageDone::read(&dir)?);
        }
        // Each arm's final policy is its last run's, or its hardening run's.
        let hardening = |arm: &str| -> Result<Vec<Vec<EpisodeRecord>>> {
            if manifest.harden.is_none() {
                return Ok(Vec::new());
            }
            [harden_best_response_name(arm), hardened_name(arm)]
                .iter()
                .map(|name| read_records(&stage_dir(run, seed, name).join(METRICS)))
                .collect()
        };
        let last = manifest.stages.last().map(|s| s.name.as_str()).unwrap_or("");
        let fin = manifest.final_name(last);
        s.eval_scl = read_records(&eval_rounds(&stage_dir(run, seed, &fin)))?;
        s.scripted_scl = read_records(&stage_dir(run, seed, &fin).join(EVAL_SCRIPTED))?;
        // Every best response's rounds against an arm's final run `fin`, in order.
        let best_responses = |fin: &str| -> Result<Vec<Vec<EpisodeRecord>>> {
            (0..manifest.best_responses)
                .map(|k| read_records(&eval_rounds(&stage_dir(run, seed, &nth_best_response_name(fin, k)))))
                .collect()
        };
        s.br_each_scl = best_responses(&fin)?;
        s.br_scl = s.br_each_scl.concat();
        s.harden_scl = hardening(last)?;
        if let Some(b) = &manifest.baseline {
            s.baseline = read_records(&stage_dir(run, seed, &b.name).join(METRICS))?;
            let fin = manifest.final_name(&b.name);
            let base = stage_dir(run, seed, &fin);
            s.eval_baseline = read_records(&eval_rounds(&base))?;
            s.scripted_baseline = read_records(&base.join(EVAL_SCRIPTED))?;
            s.br_each_baseline = best_responses(&fin)?;
            s.br_baseline = s.br_each_baseline.concat();
            s.harden_baseline = hardening(&b.name)?;
        }
        out.push(s);
    }
    Ok(out)
}

/// The report role's return per episode.
pub fn returns(records: &[EpisodeRecord], role: &str) -> Vec<f64> {
    records.iter().map(|r| r.returns.get(role).copied().unwrap_or(f64::NAN)).collect()
}

/// Wins of `team` and rounds played.
pub fn wins(records: &[EpisodeRecord], team: &str) -> (u64, u64) {
    (records.iter().filter(|r| r.winner.as_deref() == Some(team)).count() as u64, records.len() as u64)
}

/// Among several runs' evaluation rounds (an arm's best responses), the `(wins, rounds)` of `team` in the
/// one it won fewest of, the first on a tie; runs without rounds are left out, `(0, 0)` when all are.
pub fn worst(runs: &[Vec<EpisodeRecord>], team: &str) -> (u64, u64) {
    runs.iter()
        .filter(|r| !r.is_empty())
        .map(|r| wins(r, team))
        .min_by(|a, b| (a.0 * b.1).cmp(&(b.0 * a.1)))
        .unwrap_or((0, 0))
}

/// Wall seconds of a run: its last record's accumulated `wall_s`.
pub fn wall_seconds(records: &[EpisodeRecord]) -> f64 {
    records.last().map_or(0.0, |r| r.wall_s)
}

fn mean_of(xs: &[f64]) -> f64 {
    stats::mean(xs).unwrap_or(f64::NAN)
}

/// The five indicators for one seed (SCL = the curriculum, base = straight training).
#[derive(Debug, Clone, PartialEq)]
pub struct SeedIndicators {
    pub seed: u64,
    pub jumpstart_scl: f64,
    pub jumpstart_base: f64,
    pub asymptotic_scl: f64,
    pub asymptotic_base: f64,
    /// The learning-speed threshold used for this seed.
    pub threshold: f64,
    pub speed_scl: Option<usize>,
    pub speed_base: Option<usize>,
    pub wall_scl: f64,
    pub wall_base: f64,
    pub wins_scl: (u64, u64),
    pub wins_base: (u64, u64),
    /// Wins and rounds against a best response to each arm's final policy.
    /// Pooled over the arm's best responses.
    pub br_scl: (u64, u64),
    pub br_base: (u64, u64),
    /// The best response that the arm's predators won fewest rounds against (the strongest exploit
    /// found; the first on a tie; `(0, 0)` without any).
    pub br_worst_scl: (u64, u64),
    pub br_worst_base: (u64, u64),
    /// Wins and rounds against the scenario's scripted opponents (`(0, 0)`: not played).
    pub scripted_scl: (u64, u64),
    pub scripted_base: (u64, u64),
}

impl SeedIndicators {
    /// Computation-time reduction of SCL against straight training, in % of the straight time.
    pub fn time_reduction_pct(&self) -> f64 {
        100.0 * (self.wall_base - self.wall_scl) / self.wall_base
    }
}

/// Computes one seed's indicators. `threshold`: the learning-speed threshold, or `None` for 90% of the
/// way from the baseline's jumpstart value to its asymptotic value.
pub fn indicators(
    runs: &SeedRuns,
    role: &str,
    team: &str,
    window: usize,
    threshold: Option<f64>,
) -> SeedIndicators {
    let target = runs.stages.last().map(Vec::as_slice).unwrap_or(&[]);
    let scl = returns(target, role);
    let base = returns(&runs.baseline, role);
    let first = |xs: &[f64]| mean_of(&xs[..window.min(xs.len())]);
    let last = |xs: &[f64]| stats::last_window_mean(xs, window).unwrap_or(f64::NAN);
    let (jumpstart_scl, jumpstart_base) = (first(&scl), first(&base));
    let (asymptotic_scl, asymptotic_base) = (last(&scl), last(&base));
    let threshold = threshold.unwrap_or(jumpstart_base + 0.9 * (asymptotic_base - jumpstart_base));
    SeedIndicators {
        seed: runs.seed,
        jumpstart_scl,
        jumpstart_base,
        asymptotic_scl,
        asymptotic_base,
        threshold,
        speed_scl: stats::episodes_to_threshold(&scl, window, threshold),
        speed_base: stats::episodes_to_threshold(&base, window, threshold),
        wall_scl: runs.stages.iter().chain(&runs.harden_scl).map(|s| wall_seconds(s)).sum(),
        wall_base: wall_seconds(&runs.baseline)
            + runs.harden_baseline.iter().map(|s| wall_seconds(s)).sum::<f64>(),
        wins_scl: wins(&runs.eval_scl, team),
        wins_base: wins(&runs.eval_baseline, team),
        br_scl: wins(&runs.br_scl, team),
        br_base: wins(&runs.br_baseline, team),
        br_worst_scl: worst(&runs.br_each_scl, team),
        br_worst_base: worst(&runs.br_each_baseline, team),
        scripted_scl: wins(&runs.scripted_scl, team),
        scripted_base: wins(&runs.scripted_baseline, team),
    }
}

/// `mean ± sd` (sd left out for one value), or `–` when there is nothing.
pub(crate) fn mean_sd(xs: &[f64], digits: usize) -> String {
    let xs: Vec<f64> = xs.iter().copied().filter(|x| x.is_finite()).collect();
    match (stats::mean(&xs), stats::sample_sd(&xs)) {
        (Some(m), Some(sd)) => format!("{m:.digits$} ± {sd:.digits$}"),
        (Some(m), None) => format!("{m:.digits$}"),
        _ => "–".to_string(),
    }
}

fn speed_cell(xs: &[Option<usize>]) -> String {
    let reached: Vec<f64> = xs.iter().flatten().map(|&n| n as f64).collect();
    if reached.is_empty() {
        return format!("not reached (0/{})", xs.len());
    }
    format!("{} ({}/{} seeds reached)", mean_sd(&reached, 1), reached.len(), xs.len())
}

/// Wins over rounds pooled over seeds, as [`rate_cell`].
pub(crate) fn win_cell(seeds: &[(u64, u64)]) -> String {
    let (w, n) = seeds.iter().fold((0, 0), |(w, n), (a, b)| (w + a, n + b));
    rate_cell(w, n)
}

/// One seed's `wins/rounds`, or `–` when it played no rounds (a file an older binary did not write).
fn rounds_cell((w, n): (u64, u64)) -> String {
    if n == 0 { "–".to_string() } else { format!("{w}/{n}") }
}

/// One seed's wins against its best responses: pooled, and with several the strongest one's.
fn br_cell(pooled: (u64, u64), worst: (u64, u64), n: u32) -> String {
    if n > 1 && worst.1 > 0 {
        format!("{} (worst {})", rounds_cell(pooled), rounds_cell(worst))
    } else {
        rounds_cell(pooled)
    }
}

/// `rate% [lo, hi] (k/n)` with the 95% Wilson interval, or `–` when there were no rounds.
pub(crate) fn rate_cell(k: u64, n: u64) -> String {
    if n == 0 {
        return "– (no evaluation rounds)".to_string();
    }
    let r = crate::rl::eval::Rate::of(k, n);
    format!("{:.1}% [{:.1}, {:.1}] ({k}/{n})", 100.0 * r.rate, 100.0 * r.lo, 100.0 * r.hi)
}

/// The stage table's early-advance cell: the stage's rule and, per seed, where it advanced.
fn advance_cell(stage: &ManifestStage, index: usize, runs: &[SeedRuns]) -> String {
    let Some(rule) = &stage.until else { return "–".to_string() };
    let seeds: Vec<String> = runs
        .iter()
        .map(|r| match r.done.get(index).and_then(Option::as_ref) {
            None => format!("seed {}: unfinished", r.seed),
            Some(StageDone { advanced_early: Some(e), .. }) => format!(
                "seed {}: at episode {} (env step {}, smoothed {:.2})",
                r.seed, e.episode, e.env_steps, e.value
            ),
            Some(_) => format!("seed {}: full budget", r.seed),
        })
        .collect();
    format!("until {rule} — {}", seeds.join("; "))
}

/// The report's markdown: the stage table (with where stages advanced early, from `runs`), the
/// indicator tables, and plot links when `plots` lists written plot files.
pub fn markdown(
    manifest: &Manifest,
    runs: &[SeedRuns],
    seeds: &[SeedIndicators],
    plots: &[String],
    notes: &[String],
) -> String {
    let m = manifest;
    let mut out = String::new();
    let _ = writeln!(out, "# Curriculum report: {}\n", m.name);
    let _ = writeln!(
        out,
        "Curriculum `{}`; seeds {}; indicators measure role `{}` (team `{}`), window {} episodes.\n",
        m.source,
        m.seeds.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", "),
        m.role,
        m.team,
        m.window
    );
    let _ =
        writeln!(out, "| run | scenario | budget | replay buffer | early advance |\n|---|---|---|---|---|");
    for (k, s) in m.stages.iter().enumerate() {
        let advance = advance_cell(s, k, runs);
        let _ = writeln!(out, "| {} | {} | {} | {} | {advance} |", s.name, s.scenario, s.budget, s.replay);
    }
    if let Some(s) = &m.baseline {
        let _ = writeln!(out, "| {} | {} | {} | {} | – |", s.name, s.scenario, s.budget, s.replay);
    }
    if m.stages.iter().any(|s| s.until.is_some()) {
        let _ = writeln!(
            out,
            "\nA stage that advances early leaves the rest of its budget unused: it is not carried over to the \
             next stage, and the baseline keeps its own budget."
        );
    }
    if m.baseline.is_none() {
        let _ = writeln!(
            out,
            "\nThis curriculum has no baseline (`baseline: None`): the straight-training column is empty."
        );
    }
    if let Some(h) = m.harden {
        let _ = writeln!(
            out,
            "\nHardened (`harden: {h}`): after each arm, a best response was trained against its final policy \
             (`harden-br-<arm>`), then the arm trained on for {h} with its opponents starting from that best \
             response (`harden-<arm>`). The win rates below are the hardened policy's; jumpstart, asymptotic \
             performance and learning speed are the arm's before hardening; computation time includes both \
             further runs."
        );
    }
    let col = |f: &dyn Fn(&SeedIndicators) -> f64| seeds.iter().map(f).collect::<Vec<_>>();
    let training = TrainingLevels::of(seeds);
    let w = m.window;
    let _ = writeln!(out, "\n## Indicators (mean ± sd over {} seed(s))\n", seeds.len());
    let _ = writeln!(out, "| indicator | SCL | straight | SCL − straight |\n|---|---|---|---|");
    let _ = writeln!(
        out,
        "| jumpstart: mean return, first {w} target-scenario episodes | {} | {} | {} |",
        mean_sd(&col(&|s| s.jumpstart_scl), 2),
        mean_sd(&col(&|s| s.jumpstart_base), 2),
        training.jumpstart.cell(2, "")
    );
    let _ = writeln!(
        out,
        "| asymptotic performance: mean return, last {w} episodes | {} | {} | {} |",
        mean_sd(&col(&|s| s.asymptotic_scl), 2),
        mean_sd(&col(&|s| s.asymptotic_base), 2),
        training.asymptotic.cell(2, "")
    );
    let _ = writeln!(
        out,
        "| learning speed: target-scenario episodes until the {w}-episode mean return ≥ threshold ({}) | {} | {} | {} |",
        mean_sd(&col(&|s| s.threshold), 2),
        speed_cell(&seeds.iter().map(|s| s.speed_scl).collect::<Vec<_>>()),
        speed_cell(&seeds.iter().map(|s| s.speed_base).collect::<Vec<_>>()),
        training.learning_speed.cell(1, "")
    );
    let _ = writeln!(
        out,
        "| computation time: wall seconds (all stages vs straight) | {} | {} | reduction {} |",
        mean_sd(&col(&|s| s.wall_scl), 1),
        mean_sd(&col(&|s| s.wall_base), 1),
        training.time_reduction_pct.cell(1, " %")
    );
    let levels = SeedLevels::of(seeds);
    let _ = writeln!(
        out,
        "| win rate over evaluation rounds, pooled over seeds [95% Wilson] | {} | {} | {} |",
        win_cell(&seeds.iter().map(|s| s.wins_scl).collect::<Vec<_>>()),
        win_cell(&seeds.iter().map(|s| s.wins_base).collect::<Vec<_>>()),
        levels.co_trained.difference_cell()
    );
    let br_budget = match (m.best_response, m.stages.last()) {
        (Some(b), _) => b.to_string(),
        (None, Some(last)) => format!("the target stage's {}", last.budget),
        (None, None) => "the target stage's budget".to_string(),
    };
    let n_br = m.best_responses;
    let which = if n_br == 1 {
        "a best response (fresh opponents".to_string()
    } else {
        format!("{n_br} best responses per seed (each fresh opponents from its own seed,")
    };
    let _ = writeln!(
        out,
        "| win rate against {which} trained against the frozen final policy for {br_budget}), pooled \
         [95% Wilson] | {} | {} | {} |",
        win_cell(&seeds.iter().map(|s| s.br_scl).collect::<Vec<_>>()),
        win_cell(&seeds.iter().map(|s| s.br_base).collect::<Vec<_>>()),
        levels.best_response.difference_cell()
    );
    if n_br > 1 {
        let _ = writeln!(
            out,
            "| win rate against the strongest of each seed's {n_br} best responses (the one the predators \
             won fewest rounds against), pooled [95% Wilson] | {} | {} | {} |",
            win_cell(&seeds.iter().map(|s| s.br_worst_scl).collect::<Vec<_>>()),
            win_cell(&seeds.iter().map(|s| s.br_worst_base).collect::<Vec<_>>()),
            levels.best_response_worst.difference_cell()
        );
    }
    let _ = writeln!(
        out,
        "| win rate against the scripted opponents (the scenario's scripted policies), pooled [95% \
         Wilson] | {} | {} | {} |",
        win_cell(&seeds.iter().map(|s| s.scripted_scl).collect::<Vec<_>>()),
        win_cell(&seeds.iter().map(|s| s.scripted_base).collect::<Vec<_>>()),
        levels.scripted.difference_cell()
    );
    let won = won_outcomes(runs, &m.team);
    // Per kind of opponent: its name, both arms' wins per seed, and each arm's rounds.
    type Arm = fn(&SeedRuns) -> &[EpisodeRecord];
    type Wins = fn(&SeedIndicators) -> ArmRounds;
    let kinds: [(&str, Wins, Arm, Arm, &SeedLevel); 3] = [
        (
            "the co-trained opponents",
            |s| (s.wins_scl, s.wins_base),
            |r| &r.eval_scl,
            |r| &r.eval_baseline,
            &levels.co_trained,
        ),
        (
            "a best response",
            |s| (s.br_scl, s.br_base),
            |r| &r.br_scl,
            |r| &r.br_baseline,
            &levels.best_response,
        ),
        (
            "the scripted opponents",
            |s| (s.scripted_scl, s.scripted_base),
            |r| &r.scripted_scl,
            |r| &r.scripted_baseline,
            &levels.scripted,
        ),
    ];
    for (against, wins, scl, straight, level) in kinds {
        let against = match (against, n_br) {
            ("a best response", n) if n > 1 => format!("{n} best responses per seed (pooled)"),
            (a, _) => a.to_string(),
        };
        let _ = writeln!(
            out,
            "\nOrdering against {against}: {}.{} {}",
            Ordering::of_seeds(seeds, wins).sentence(),
            outcome_gap(&pooled_outcomes(runs, scl), &pooled_outcomes(runs, straight), &won),
            level.sentence()
        );
    }
    if n_br > 1 {
        let _ = writeln!(
            out,
            "\nOrdering against each seed's strongest of its {n_br} best responses: {}. {}",
            Ordering::of_seeds(seeds, |s| (s.br_worst_scl, s.br_worst_base)).sentence(),
            levels.best_response_worst.sentence()
        );
    }
    let _ = writeln!(out, "\n{}", training.sentence());
    if let Some(note) = &m.note {
        let _ = writeln!(out, "\nThe curriculum file's note (`report.note`): {note}");
    }
    let _ = writeln!(out, "\n### Per seed\n");
    let _ = writeln!(
        out,
        "| seed | jumpstart SCL / straight | asymptotic SCL / straight | episodes to threshold SCL / straight | wall s SCL / straight | wins SCL / straight | wins vs best response SCL / straight | wins vs scripted SCL / straight |\n|---|---|---|---|---|---|---|---|"
    );
    let opt = |x: Option<usize>| x.map_or("–".to_string(), |n| n.to_string());
    for s in seeds {
        let _ = writeln!(
            out,
            "| {} | {:.2} / {:.2} | {:.2} / {:.2} | {} / {} | {:.1} / {:.1} | {}/{} / {}/{} | {} / {} | {} / {} |",
            s.seed,
            s.jumpstart_scl,
            s.jumpstart_base,
            s.asymptotic_scl,
            s.asymptotic_base,
            opt(s.speed_scl),
            opt(s.speed_base),
            s.wall_scl,
            s.wall_base,
            s.wins_scl.0,
            s.wins_scl.1,
            s.wins_base.0,
            s.wins_base.1,
            br_cell(s.br_scl, s.br_worst_scl, n_br),
            br_cell(s.br_base, s.br_worst_base, n_br),
            rounds_cell(s.scripted_scl),
            rounds_cell(s.scripted_base)
        );
    }
    let _ = writeln!(
        out,
        "\nJumpstart and asymptotic performance average the role's undiscounted episode return (mean over its \
         agents). Learning speed counts episodes in the target scenario only; computation time counts every stage. \
         Win rates come from evaluation rounds without exploration noise."
    );
    plots_and_notes(&mut out, plots, notes);
    out
}

/// Appends the plot links (a `## Plots` section when there are any) and the notes, as quotes.
pub(crate) fn plots_and_notes(out: &mut String, plots: &[String], notes: &[String]) {
    if !plots.is_empty() {
        let _ = writeln!(out, "\n## Plots\n");
        for p in plots {
            let _ = writeln!(out, "![{p}]({p})\n");
        }
    }
    for n in notes {
        let _ = writeln!(out, "> {n}\n");
    }
}

/// Regenerates `report.md` and the plots of a curriculum run directory from its records alone;
/// returns the report's path.
pub fn write(run: &Path) -> Result<PathBuf> {
    write_merged(&[run.to_path_buf()], run)
}

/// The files of a stage's run directory that say how it was trained: the trainer's settings and the
/// scenario (neither holds the seed, so every seed of one curriculum writes the same text).
const TRAINED_AS: [&str; 2] = ["config.ron", "scenario.json"];

/// The manifest of several curriculum run directories of one curriculum, run on different seeds (e.g.
/// `--seeds 11,...,15` and `--seeds 16,...,20`): the first one's with every directory's seeds, in the
/// order given. Every manifest must equal the first apart from its seeds, the curriculum file's path
/// and its `report.note` (the first directory's are kept), every stage of each directory's first seed
/// must have been trained as the first directory's ([`TRAINED_AS`]), and no seed may repeat. Also
/// returns each directory's own seeds, in `dirs` order.
fn merged_manifest(dirs: &[PathBuf]) -> Result<(Manifest, Vec<Vec<u64>>)> {
    let mut merged: Option<Manifest> = None;
    let mut own_seeds = Vec::new();
    for dir in dirs {
        let m = Manifest::read(dir)?;
        own_seeds.push(m.seeds.clone());
        let Some(first) = merged.as_mut() else {
            merged = Some(m);
            continue;
        };
        let plain = |m: &Manifest| -> Result<serde_json::Map<String, serde_json::Value>> {
            let serde_json::Value::Object(mut o) = serde_json::to_value(m)? else {
                unreachable!("a manifest serializes to an object")
            };
            for key in ["seeds", "source", "note"] {
                o.remove(key);
            }
            Ok(o)
        };
        // Why `dir` is not a run of the first directory's curriculum, as the error the user sees.
        let not_one = |why: String| -> anyhow::Error {
            crate::diagnostic::UserError::plain(format!(
                "{} and {} are not runs of one curriculum: {why}",
                dirs[0].display(),
                dir.display()
            ))
            .with_help("several directories are reported together only when they differ in their seeds alone")
            .into()
        };
        let (a, b) = (plain(first)?, plain(&m)?);
        if let Some((key, value)) = a
            .iter()
            .find(|(k, v)| b.get(k.as_str()) != Some(v))
            .or_else(|| b.iter().find(|(k, _)| !a.contains_key(k.as_str())))
        {
            let other = b.get(key.as_str()).map_or("absent".to_string(), |v| v.to_string());
            return Err(not_one(format!(
                "their curriculum.json differ in `{key}` ({value} against {other})"
            )));
        }
        let stages = first.stages.iter().chain(&first.baseline).map(|st| st.name.as_str());
        for (stage, file) in stages.flat_map(|st| TRAINED_AS.map(|f| (st, f))) {
            let text = |dir: &Path, seed: Option<&u64>| {
                seed.and_then(|&seed| std::fs::read_to_string(stage_dir(dir, seed, stage).join(file)).ok())
            };
            let (a, b) = (text(&dirs[0], first.seeds.first()), text(dir, m.seeds.first()));
            if a.is_some() && b.is_some() && a != b {
                return Err(not_one(format!("stage `{stage}` was trained with another {file}")));
            }
        }
        if let Some(seed) = m.seeds.iter().find(|s| first.seeds.contains(s)) {
            return Err(crate::diagnostic::UserError::plain(format!(
                "seed {seed} is in {} and in an earlier directory: each seed may be reported once",
                dir.display()
            ))
            .into());
        }
        first.seeds.extend(&m.seeds);
    }
    let merged = merged.ok_or_else(|| anyhow::anyhow!("no curriculum run directory given"))?;
    Ok((merged, own_seeds))
}

/// Writes one report (`report.md`, `report.json`, plots) into `out` from the seeds of every curriculum
/// run directory in `dirs` ([`merged_manifest`]); with one directory that is `out`, as [`write`] does.
/// Returns the report's path.
pub fn write_merged(dirs: &[PathBuf], out: &Path) -> Result<PathBuf> {
    let (manifest, own_seeds) = merged_manifest(dirs)?;
    let mut runs = Vec::new();
    let mut from = Vec::new();
    for (dir, seeds) in dirs.iter().zip(own_seeds) {
        let m = Manifest { seeds, ..manifest.clone() };
        from.push(format!(
            "{} (seed(s) {})",
            dir.display(),
            m.seeds.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", ")
        ));
        runs.extend(read_runs(dir, &m)?);
    }
    std::fs::create_dir_all(out)?;
    let run = out;
    let seeds: Vec<SeedIndicators> = runs
        .iter()
        .map(|r| indicators(r, &manifest.role, &manifest.team, manifest.window, manifest.threshold))
        .collect();
    let mut notes = Vec::new();
    if dirs.len() > 1 {
        notes.push(format!("one report of several curriculum run directories: {}", from.join("; ")));
    }
    let plots = match plots::write_all(run, &manifest, &runs) {
        Ok(p) => p,
        Err(e) => {
            notes.push(format!("plots not drawn: {e:#}"));
            Vec::new()
        }
    };
    let incomplete: Vec<String> = runs
        .iter()
        .filter(|r| {
            r.stages.iter().any(Vec::is_empty)
                || (manifest.baseline.is_some() && r.baseline.is_empty())
                || r.harden_scl.iter().chain(&r.harden_baseline).any(Vec::is_empty)
        })
        .map(|r| r.seed.to_string())
        .collect();
    if !incomplete.is_empty() {
        notes.push(format!(
            "incomplete: seed(s) {} lack some stage's, the baseline's or a hardening run's episodes",
            incomplete.join(", ")
        ));
    }
    let json = ReportJson::of(&manifest, &runs, &seeds, &notes);
    crate::run::write_atomic(&run.join(REPORT_JSON), serde_json::to_string_pretty(&json)?.as_bytes())?;
    let md = markdown(&manifest, &runs, &seeds, &plots, &notes);
    let path = run.join("report.md");
    crate::run::write_atomic(&path, md.as_bytes())?;
    Ok(path)
}

/// File name of the machine-readable report beside `report.md`.
pub const REPORT_JSON: &str = "report.json";

/// One arm (the curriculum or straight training) of one seed in `report.json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ArmJson {
    /// Evaluation win rate of the final policy with its 95% Wilson interval.
    pub win_rate: crate::rl::eval::Rate,
    /// Evaluation rounds per outcome (capture, intrusion, timeout, …).
    pub outcomes: BTreeMap<String, u64>,
    pub rounds: u64,
    /// Mean return of the report role over the first / last `window` episodes of the target scenario
    /// (absent without episodes).
    pub jumpstart: Option<f64>,
    pub asymptotic: Option<f64>,
    /// Episodes until the smoothed return first reaches the threshold (`None`: never).
    pub learning_speed: Option<usize>,
    /// Wall seconds of training (all stages for the curriculum).
    pub computation_s: f64,
    /// Win rate of the same final policy against a best response trained against it (`None`: none).
    pub best_response_win_rate: Option<crate::rl::eval::Rate>,
    /// Rounds against that best response per outcome (empty: none).
    pub best_response_outcomes: BTreeMap<String, u64>,
    /// With several best responses (`best_responses`), the win rate above pools their rounds; this is
    /// the one the predators won fewest rounds against (`None`: none played).
    pub best_response_worst_win_rate: Option<crate::rl::eval::Rate>,
    /// Win rate of the same final policy against the scenario's scripted opponents (`None`: no
    /// `eval_scripted.jsonl`).
    pub scripted_win_rate: Option<crate::rl::eval::Rate>,
    /// Rounds against the scripted opponents per outcome (empty: none).
    pub scripted_outcomes: BTreeMap<String, u64>,
}

/// One seed's indicators in `report.json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SeedJson {
    pub seed: u64,
    pub threshold: Option<f64>,
    pub scl: ArmJson,
    pub straight: ArmJson,
    /// Computation-time reduction of the curriculum against straight training, in %.
    pub time_reduction_pct: Option<f64>,
}

/// Both arms pooled over seeds.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PooledJson {
    pub win_rate_scl: crate::rl::eval::Rate,
    pub win_rate_straight: crate::rl::eval::Rate,
    /// Against a best response to each arm's final policy.
    pub best_response_win_rate_scl: crate::rl::eval::Rate,
    pub best_response_win_rate_straight: crate::rl::eval::Rate,
    /// Against each seed's strongest best response, pooled over seeds (`None`: none played).
    pub best_response_worst_win_rate_scl: Option<crate::rl::eval::Rate>,
    pub best_response_worst_win_rate_straight: Option<crate::rl::eval::Rate>,
    pub outcomes_scl: BTreeMap<String, u64>,
    pub outcomes_straight: BTreeMap<String, u64>,
    pub best_response_outcomes_scl: BTreeMap<String, u64>,
    pub best_response_outcomes_straight: BTreeMap<String, u64>,
    /// Against the scenario's scripted opponents, pooled over seeds (`None`: that arm played no such rounds).
    pub scripted_win_rate_scl: Option<crate::rl::eval::Rate>,
    pub scripted_win_rate_straight: Option<crate::rl::eval::Rate>,
    pub scripted_outcomes_scl: BTreeMap<String, u64>,
    pub scripted_outcomes_straight: BTreeMap<String, u64>,
    /// Whether the two arms' 95% intervals do not overlap.
    pub intervals_separated: bool,
    /// Which arm is above, by those intervals ([`Ordering`]).
    pub ordering: Ordering,
    /// Which arm is above against a best response to each arm's final policy.
    pub best_response_ordering: Ordering,
    /// The same against each seed's strongest best response.
    pub best_response_worst_ordering: Ordering,
    /// Which arm is above against the scenario's scripted opponents.
    pub scripted_ordering: Ordering,
    pub computation_s_scl: f64,
    pub computation_s_straight: f64,
}

/// Which arm's predators win more evaluation rounds, read from the two arms' pooled 95% Wilson intervals
/// ([`Ordering::of`]) or from the t interval of their paired difference over seeds
/// ([`Ordering::of_difference`]); the one place the ordering is decided (`report.md` says it in words,
/// `report.json` as a value). `mrs report --compare` ([`compare`]) orders two pairings of its Fig. 7
/// table the same way: there `SclAbove` is the first pairing of the difference, `StraightAbove` the
/// second.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Ordering {
    /// The curriculum's interval lies wholly above straight training's.
    SclAbove,
    /// Straight training's interval lies wholly above the curriculum's.
    StraightAbove,
    /// The intervals overlap: the rounds played do not order the arms.
    Overlapping,
    /// An arm played no evaluation rounds (a curriculum without a baseline).
    NoRounds,
    /// Seed by seed ([`SeedLevel`]): fewer than two seeds played rounds in both arms, so there is no
    /// spread over seeds to order them by.
    FewSeeds,
}

/// One seed's `(wins, rounds)` for the curriculum and for straight training, in that order.
type ArmRounds = ((u64, u64), (u64, u64));

impl Ordering {
    /// The ordering of `scl` and `straight`, each `(wins, rounds)` pooled over seeds.
    pub fn of(scl: (u64, u64), straight: (u64, u64)) -> Ordering {
        if scl.1 == 0 || straight.1 == 0 {
            return Ordering::NoRounds;
        }
        let (a, b) =
            (crate::rl::eval::Rate::of(scl.0, scl.1), crate::rl::eval::Rate::of(straight.0, straight.1));
        if a.lo > b.hi {
            Ordering::SclAbove
        } else if b.lo > a.hi {
            Ordering::StraightAbove
        } else {
            Ordering::Overlapping
        }
    }

    /// The ordering of the seeds' rounds that `arms` picks (the curriculum's and straight training's
    /// `(wins, rounds)` of one seed), each arm's wins and rounds summed over seeds.
    fn of_seeds(seeds: &[SeedIndicators], arms: fn(&SeedIndicators) -> ArmRounds) -> Ordering {
        let (scl, straight) = seeds
            .iter()
            .map(arms)
            .fold(((0, 0), (0, 0)), |(a, b), (x, y)| ((a.0 + x.0, a.1 + x.1), (b.0 + y.0, b.1 + y.1)));
        Ordering::of(scl, straight)
    }

    /// The ordering as a sentence of `report.md`.
    pub fn sentence(self) -> &'static str {
        match self {
            Ordering::SclAbove => {
                "the curriculum's predators win more evaluation rounds than straight training's, with separated 95% intervals"
            }
            Ordering::StraightAbove => {
                "straight training's predators win more evaluation rounds than the curriculum's, with separated 95% intervals"
            }
            Ordering::Overlapping => {
                "the 95% intervals of the two arms overlap: these rounds do not order the curriculum and straight training"
            }
            Ordering::NoRounds => "an arm played no evaluation rounds: no ordering",
            Ordering::FewSeeds => "fewer than two seeds played both arms: no seed-level ordering",
        }
    }

    /// The seed-level ordering of a paired difference (curriculum − straight training) over seeds: above
    /// or below where its 95% t interval excludes 0; [`Ordering::FewSeeds`] without one.
    /// A difference without spread (every seed gives the same one, which win rates in steps of
    /// 1/rounds make common) has nothing to be judged against: it orders nothing.
    pub fn of_difference(difference: Option<&stats::SeedSpread>) -> Ordering {
        match difference {
            None => Ordering::FewSeeds,
            Some(d) if d.sd == 0.0 => Ordering::Overlapping,
            Some(d) if d.lo > 0.0 => Ordering::SclAbove,
            Some(d) if d.hi < 0.0 => Ordering::StraightAbove,
            Some(_) => Ordering::Overlapping,
        }
    }
}

/// The seed-level comparison of the two arms against one kind of opponent: each seed's win rate counts
/// once (Sect. 6.2's win rate, one value per seed), and the arms are compared by the paired
/// difference, curriculum minus straight training on the same seed. Rounds of one seed share its trained
/// predators, so they are not independent draws: the pooled Wilson intervals beside it count rounds and
/// understate how far a fresh set of seeds may land (docs/LEARNING.md, session 24). `mrs report
/// --compare` compares two pairings of its Fig. 7 table the same way ([`SeedLevel::of_rates`]): there
/// `scl` is the first pairing's, `straight` the second's.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SeedLevel {
    /// Seeds on which both arms played rounds against this kind of opponent (the others are left out).
    pub seeds: usize,
    /// Each arm's per-seed win rates (fractions): mean, sd and 95% t interval of the mean, the interval
    /// cut to 0..1.
    pub scl: Option<stats::SeedSpread>,
    pub straight: Option<stats::SeedSpread>,
    /// Per seed, the curriculum's win rate minus straight training's, over the same seeds (the interval
    /// cut to −1..1).
    pub difference: Option<stats::SeedSpread>,
    /// Which arm is above by the difference's interval ([`Ordering::of_difference`]).
    pub ordering: Ordering,
    /// Where the seeds do not order the arms (a difference with spread whose interval contains 0): the
    /// number of seeds at which a difference of this mean and sd would be ordered
    /// ([`stats::seeds_to_resolve`], up to [`SEEDS_LOOKED_FOR`]); `None` otherwise or beyond that.
    pub seeds_needed: Option<usize>,
}

/// The most seeds [`SeedLevel::seeds_needed`] looks for.
const SEEDS_LOOKED_FOR: usize = 1000;

/// The report's seed-level comparisons: one per kind of opponent, and the strongest best response.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SeedLevels {
    /// Against each arm's own co-trained opponents.
    pub co_trained: SeedLevel,
    /// Each seed's rounds pooled over its best responses.
    pub best_response: SeedLevel,
    /// Each seed's strongest best response (the same as `best_response` with one per seed).
    pub best_response_worst: SeedLevel,
    /// Against the scenario's scripted opponents.
    pub scripted: SeedLevel,
}

/// Confidence level of the seed-level intervals.
const SEED_CONFIDENCE: f64 = 0.95;

/// The [`stats::SeedSpread`] of `xs` at [`SEED_CONFIDENCE`], its interval cut to the values they can
/// take, `lo..hi` (a rate lies in 0..1, a difference of two in −1..1; with few seeds the t quantile is
/// large: 12.7 for two); `None` as [`stats::seed_spread`].
fn spread_within(xs: &[f64], (lo, hi): (f64, f64)) -> Option<stats::SeedSpread> {
    stats::seed_spread(xs, SEED_CONFIDENCE).map(|s| stats::SeedSpread {
        lo: s.lo.max(lo),
        hi: s.hi.min(hi),
        ..s
    })
}

/// The spread over seeds of win rates (fractions, one per seed), its 95% t interval cut to 0..1; `None`
/// for fewer than two seeds.
pub(crate) fn rate_spread(rates: &[f64]) -> Option<stats::SeedSpread> {
    spread_within(rates, (0.0, 1.0))
}

/// How a seed-level sentence ([`SeedLevel::sentence_with`]) names the two sides it compares.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sides<'a> {
    /// The difference, first minus second (`curriculum − straight`).
    pub difference: &'a str,
    /// The verdict where the first side is above (`the curriculum is above`), and where the second is.
    pub first_above: &'a str,
    pub second_above: &'a str,
    /// What the two sides are, in the plural (`arms`: "both arms", "the arms").
    pub arms: &'a str,
}

/// The curriculum report's sides: the curriculum and straight training.
const ARMS: Sides<'static> = Sides {
    difference: "curriculum − straight",
    first_above: "the curriculum is above",
    second_above: "straight training is above",
    arms: "arms",
};

impl SeedLevel {
    /// The comparison over the seeds whose two arms (`arms`: the curriculum's and straight training's
    /// `(wins, rounds)` of one seed) both played rounds.
    fn of(seeds: &[SeedIndicators], arms: fn(&SeedIndicators) -> ArmRounds) -> SeedLevel {
        let rate = |(w, n): (u64, u64)| crate::rl::eval::Rate::of(w, n).rate;
        let paired: Vec<(f64, f64)> = seeds
            .iter()
            .map(arms)
            .filter(|(a, b)| a.1 > 0 && b.1 > 0)
            .map(|(a, b)| (rate(a), rate(b)))
            .collect();
        SeedLevel::of_rates(&paired)
    }

    /// The comparison of paired win rates (fractions), one `(first, second)` per seed on which both sides
    /// played rounds: each side's spread over those seeds, the spread of the per-seed difference first −
    /// second, and the ordering that difference gives ([`Ordering::of_difference`]).
    pub(crate) fn of_rates(paired: &[(f64, f64)]) -> SeedLevel {
        let column = |f: fn(&(f64, f64)) -> f64| paired.iter().map(f).collect::<Vec<f64>>();
        let difference = spread_within(&column(|(a, b)| a - b), (-1.0, 1.0));
        let ordering = Ordering::of_difference(difference.as_ref());
        let seeds_needed = difference
            .filter(|d| ordering == Ordering::Overlapping && d.sd > 0.0)
            .and_then(|d| stats::seeds_to_resolve(d.mean, d.sd, SEED_CONFIDENCE, SEEDS_LOOKED_FOR));
        SeedLevel {
            seeds: paired.len(),
            scl: rate_spread(&column(|p| p.0)),
            straight: rate_spread(&column(|p| p.1)),
            ordering,
            difference,
            seeds_needed,
        }
    }

    /// The indicator table's `SCL − straight` cell: the paired difference in percentage points, mean ±
    /// sd over seeds and the 95% t interval of its mean.
    fn difference_cell(&self) -> String {
        match &self.difference {
            Some(d) => format!(
                "{:+.1} ± {:.1} pp over {} seeds, 95% t interval [{:+.1}, {:+.1}]",
                100.0 * d.mean,
                100.0 * d.sd,
                d.seeds,
                100.0 * d.lo,
                100.0 * d.hi
            ),
            None => format!("– ({} seed(s) with both arms' rounds)", self.seeds),
        }
    }

    /// The sentence after an ordering in `report.md`: the same comparison seed by seed.
    fn sentence(&self) -> String {
        self.sentence_with(ARMS)
    }

    /// The comparison as a sentence, the sides named by `sides`: the seeds, the paired difference's mean
    /// ± standard error and 95% t interval in percentage points, and the ordering in words.
    pub(crate) fn sentence_with(&self, sides: Sides) -> String {
        let Sides { difference, first_above, second_above, arms } = sides;
        let verdict = match self.ordering {
            Ordering::SclAbove => {
                format!("{first_above}: the 95% t interval of the paired difference lies above 0")
            }
            Ordering::StraightAbove => {
                format!("{second_above}: the 95% t interval of the paired difference lies below 0")
            }
            Ordering::Overlapping if self.difference.is_some_and(|d| d.sd == 0.0) => format!(
                "every seed gives the same difference, so there is no spread over seeds to judge it against: \
                 these seeds do not order the {arms}"
            ),
            Ordering::Overlapping => format!(
                "the 95% t interval of the paired difference contains 0: these seeds do not order the {arms}"
            ),
            Ordering::NoRounds | Ordering::FewSeeds => {
                return format!(
                    "Seed by seed: fewer than two seeds played both {arms}: no seed-level ordering."
                );
            }
        };
        let d = self.difference.as_ref().expect("an ordering other than FewSeeds has a difference");
        // Why the seeds do not order the arms: how many it would take at this difference and spread.
        let needed = match (self.ordering, self.seeds_needed) {
            (Ordering::Overlapping, _) if d.sd == 0.0 => String::new(),
            (Ordering::Overlapping, Some(n)) => format!(
                " At this mean difference and spread, about {n} seeds would order the {arms} (a planning \
                 figure: the mean and spread of {} seeds are themselves uncertain).",
                d.seeds
            ),
            (Ordering::Overlapping, None) if d.mean == 0.0 => {
                format!(" The mean difference is 0: no number of seeds would order the {arms} at it.")
            }
            (Ordering::Overlapping, None) => format!(
                " At this mean difference and spread, more than {SEEDS_LOOKED_FOR} seeds would be needed to \
                 order the {arms}: the difference is small beside the seed-to-seed spread."
            ),
            _ => String::new(),
        };
        format!(
            "Seed by seed ({} seeds, each seed's win rate once): {difference} {:+.1} ± {:.1} points \
             (mean ± standard error), 95% t interval [{:+.1}, {:+.1}]; {verdict}.{needed}",
            d.seeds,
            100.0 * d.mean,
            100.0 * d.se,
            100.0 * d.lo,
            100.0 * d.hi
        )
    }
}

impl SeedLevels {
    /// The comparisons of a report's seeds.
    pub fn of(seeds: &[SeedIndicators]) -> SeedLevels {
        SeedLevels {
            co_trained: SeedLevel::of(seeds, |s| (s.wins_scl, s.wins_base)),
            best_response: SeedLevel::of(seeds, |s| (s.br_scl, s.br_base)),
            best_response_worst: SeedLevel::of(seeds, |s| (s.br_worst_scl, s.br_worst_base)),
            scripted: SeedLevel::of(seeds, |s| (s.scripted_scl, s.scripted_base)),
        }
    }
}

/// One training indicator compared seed by seed: its per-seed difference, curriculum − straight
/// training on the same seed (for computation time the curriculum's reduction in %, Sect. 6.2), over the
/// seeds where both arms have a value, with the 95% Student's t interval of its mean (not cut: returns,
/// episodes and percentages have no fixed range). The paper's training-time claims (a higher start,
/// fewer episodes to the threshold, less computation) are orderings of these.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PairedIndicator {
    /// Seeds with a value in both arms.
    pub seeds: usize,
    /// Seeds left out because an arm has no value (learning speed: it never reached the threshold).
    pub left_out: usize,
    /// The mean difference over those seeds (also for one seed; `None` for none).
    pub mean: Option<f64>,
    /// The per-seed difference's spread (`None` for fewer than two seeds).
    pub difference: Option<stats::SeedSpread>,
    /// `scl_above`: the interval lies above 0 (the curriculum's value is larger), `straight_above`:
    /// below ([`Ordering::of_difference`]).
    pub ordering: Ordering,
}

impl PairedIndicator {
    /// The comparison of per-seed differences (`None`: that seed lacks one arm's value).
    pub fn of(differences: &[Option<f64>]) -> PairedIndicator {
        let xs: Vec<f64> = differences.iter().flatten().copied().filter(|x| x.is_finite()).collect();
        let difference = stats::seed_spread(&xs, SEED_CONFIDENCE);
        PairedIndicator {
            seeds: xs.len(),
            left_out: differences.len() - xs.len(),
            mean: stats::mean(&xs),
            ordering: Ordering::of_difference(difference.as_ref()),
            difference,
        }
    }

    /// The indicator table's `SCL − straight` cell: mean ± sd over seeds and, with two or more, the 95%
    /// t interval of the mean.
    fn cell(&self, digits: usize, unit: &str) -> String {
        let left = match self.left_out {
            0 => String::new(),
            n => format!(" ({n} seed(s) left out)"),
        };
        match (&self.difference, self.mean) {
            (Some(d), _) => format!(
                "{:.digits$} ± {:.digits$}{unit}, 95% t interval [{:+.digits$}, {:+.digits$}]{left}",
                d.mean, d.sd, d.lo, d.hi
            ),
            (None, Some(m)) => format!("{m:.digits$}{unit}{left}"),
            (None, None) => format!("–{left}"),
        }
    }

    /// `what` seed by seed: mean ± standard error, the interval and `verdict` (`above`, `below`, or the
    /// interval containing 0), e.g. `jumpstart +6.83 ± 10.33 [−37.6, +51.3], not ordered`.
    fn phrase(&self, what: &str, unit: &str, digits: usize, (above, below): (&str, &str)) -> String {
        let Some(d) = &self.difference else {
            return format!("{what}: fewer than two seeds with both arms' values");
        };
        let verdict = match self.ordering {
            Ordering::SclAbove => above.to_string(),
            Ordering::StraightAbove => below.to_string(),
            _ if d.sd == 0.0 => "no spread over seeds to judge it against, not ordered".to_string(),
            _ => "the interval contains 0, not ordered".to_string(),
        };
        let left = match self.left_out {
            0 => String::new(),
            n => format!(", {n} seed(s) without both arms' values left out"),
        };
        format!(
            "{what} {:+.digits$} ± {:.digits$}{unit} [{:+.digits$}, {:+.digits$}] over {} seeds{left}: {verdict}",
            d.mean, d.se, d.lo, d.hi, d.seeds
        )
    }
}

/// The training indicators compared seed by seed ([`PairedIndicator`]).
#[derive(Debug, Clone, serde::Serialize)]
pub struct TrainingLevels {
    /// Jumpstart, curriculum − straight (mean return of the first window of target-scenario episodes).
    pub jumpstart: PairedIndicator,
    /// Asymptotic performance, curriculum − straight (mean return of the last window).
    pub asymptotic: PairedIndicator,
    /// Learning speed, curriculum − straight, in target-scenario episodes to the threshold, over the
    /// seeds where both arms reached it (negative: the curriculum reaches it sooner).
    pub learning_speed: PairedIndicator,
    /// Computation time: the curriculum's reduction against straight training, % of straight training's
    /// wall time (positive: the curriculum takes less).
    pub time_reduction_pct: PairedIndicator,
}

impl TrainingLevels {
    /// The comparisons of a report's seeds.
    pub fn of(seeds: &[SeedIndicators]) -> TrainingLevels {
        let each = |f: &dyn Fn(&SeedIndicators) -> Option<f64>| {
            PairedIndicator::of(&seeds.iter().map(f).collect::<Vec<_>>())
        };
        TrainingLevels {
            jumpstart: each(&|s| Some(s.jumpstart_scl - s.jumpstart_base)),
            asymptotic: each(&|s| Some(s.asymptotic_scl - s.asymptotic_base)),
            learning_speed: each(&|s| Some(s.speed_scl? as f64 - s.speed_base? as f64)),
            time_reduction_pct: each(&|s| Some(s.time_reduction_pct())),
        }
    }

    /// The report's sentence: each training indicator seed by seed, in words.
    fn sentence(&self) -> String {
        format!(
            "Training, seed by seed (curriculum − straight on the same seed, mean ± standard error, 95% t \
             interval): {}; {}; {}; {}.",
            self.jumpstart.phrase(
                "jumpstart",
                "",
                2,
                ("the curriculum starts the target scenario higher", "straight training starts it higher")
            ),
            self.asymptotic.phrase(
                "asymptotic performance",
                "",
                2,
                ("the curriculum ends higher", "straight training ends higher")
            ),
            self.learning_speed.phrase(
                "learning speed",
                " episodes",
                1,
                (
                    "straight training reaches the threshold in fewer target-scenario episodes",
                    "the curriculum reaches the threshold in fewer target-scenario episodes"
                )
            ),
            self.time_reduction_pct.phrase(
                "computation-time reduction",
                "%",
                1,
                ("the curriculum takes less wall time", "the curriculum takes more wall time")
            ),
        )
    }
}

/// `report.json`: every indicator per seed and pooled, for comparing runs without parsing markdown.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ReportJson {
    pub curriculum: String,
    pub role: String,
    pub team: String,
    pub window: usize,
    pub seeds: Vec<SeedJson>,
    /// Best responses trained per arm and seed (pooled in the best-response figures).
    pub best_responses: u32,
    /// The budget of each arm's hardening run, when the arms were hardened (their win rates are then the
    /// hardened policies').
    pub harden: Option<crate::run::Budget>,
    pub pooled: PooledJson,
    /// The arms compared seed by seed, against each kind of opponent ([`SeedLevel`]).
    pub seed_level: SeedLevels,
    /// The training indicators compared seed by seed ([`TrainingLevels`]).
    pub training_seed_level: TrainingLevels,
    pub notes: Vec<String>,
    /// The curriculum file's `report.note`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// Each outcome's rounds over every seed's records that `arm` picks (one arm's evaluation rounds).
fn pooled_outcomes(runs: &[SeedRuns], arm: fn(&SeedRuns) -> &[EpisodeRecord]) -> BTreeMap<String, u64> {
    let mut out = BTreeMap::new();
    for (k, n) in runs.iter().flat_map(|r| outcome_counts(arm(r))) {
        *out.entry(k).or_default() += n;
    }
    out
}

/// The outcomes that `team` won in any of the runs' evaluation rounds (e.g. `capture` for the predators).
fn won_outcomes(runs: &[SeedRuns], team: &str) -> std::collections::BTreeSet<String> {
    runs.iter()
        .flat_map(|r| {
            [&r.eval_scl, &r.eval_baseline, &r.br_scl, &r.br_baseline, &r.scripted_scl, &r.scripted_baseline]
        })
        .flatten()
        .filter(|r| r.winner.as_deref() == Some(team))
        .map(|r| r.outcome.clone())
        .collect()
}

/// Where two arms' pooled rounds differ, as a sentence for report.md (empty when either played none):
/// every outcome's rounds, curriculum / straight, and among the outcomes the report's team did not win
/// (`won`) the one with the widest gap: the rounds the lower arm loses or draws where the other wins (an
/// ordering says which arm is above; this says why).
fn outcome_gap(
    scl: &BTreeMap<String, u64>,
    straight: &BTreeMap<String, u64>,
    won: &std::collections::BTreeSet<String>,
) -> String {
    if scl.is_empty() || straight.is_empty() {
        return String::new();
    }
    let names: std::collections::BTreeSet<&String> = scl.keys().chain(straight.keys()).collect();
    let count = |m: &BTreeMap<String, u64>, k: &str| m.get(k).copied().unwrap_or(0);
    let cells: Vec<String> =
        names.iter().map(|k| format!("{k} {} / {}", count(scl, k), count(straight, k))).collect();
    let widest = names
        .iter()
        .filter(|k| !won.contains(k.as_str()))
        .map(|k| (k, count(scl, k).abs_diff(count(straight, k))))
        .max_by(|a, b| a.1.cmp(&b.1).then_with(|| b.0.cmp(a.0)));
    let gap = match widest {
        Some((k, d)) if d > 0 => {
            let more =
                if count(scl, k) > count(straight, k) { "the curriculum's" } else { "straight training's" };
            format!("; the widest gap in the rounds not won is `{k}`: {d} more of them in {more}")
        }
        _ => "; the rounds not won do not differ".to_string(),
    };
    format!(" Outcomes pooled (curriculum / straight): {}{gap}.", cells.join(", "))
}

fn outcome_counts(records: &[EpisodeRecord]) -> BTreeMap<String, u64> {
    let mut out = BTreeMap::new();
    for r in records {
        *out.entry(r.outcome.clone()).or_default() += 1;
    }
    out
}

impl ReportJson {
    /// The JSON report of a curriculum run's records and indicators.
    pub fn of(manifest: &Manifest, runs: &[SeedRuns], seeds: &[SeedIndicators], notes: &[String]) -> Self {
        use crate::rl::eval::Rate;
        // A rate where rounds were played (`None`: none).
        let played = |w: (u64, u64)| (w.1 > 0).then(|| Rate::of(w.0, w.1));
        let arm =
            |wins: (u64, u64), eval: &[EpisodeRecord], j: f64, a: f64, sp: Option<usize>, w: f64| ArmJson {
                best_response_win_rate: None,
                best_response_outcomes: BTreeMap::new(),
                best_response_worst_win_rate: None,
                scripted_win_rate: None,
                scripted_outcomes: BTreeMap::new(),
                win_rate: Rate::of(wins.0, wins.1),
                outcomes: outcome_counts(eval),
                rounds: wins.1,
                jumpstart: Some(j).filter(|x| x.is_finite()),
                asymptotic: Some(a).filter(|x| x.is_finite()),
                learning_speed: sp,
                computation_s: w,
            };
        let per_seed: Vec<SeedJson> = runs
            .iter()
            .zip(seeds)
            .map(|(r, s)| SeedJson {
                seed: s.seed,
                threshold: Some(s.threshold).filter(|x| x.is_finite()),
                scl: ArmJson {
                    best_response_win_rate: played(s.br_scl),
                    best_response_outcomes: outcome_counts(&r.br_scl),
                    best_response_worst_win_rate: played(s.br_worst_scl),
                    scripted_win_rate: played(s.scripted_scl),
                    scripted_outcomes: outcome_counts(&r.scripted_scl),
                    ..arm(s.wins_scl, &r.eval_scl, s.jumpstart_scl, s.asymptotic_scl, s.speed_scl, s.wall_scl)
                },
                straight: ArmJson {
                    best_response_win_rate: played(s.br_base),
                    best_response_outcomes: outcome_counts(&r.br_baseline),
                    best_response_worst_win_rate: played(s.br_worst_base),
                    scripted_win_rate: played(s.scripted_base),
                    scripted_outcomes: outcome_counts(&r.scripted_baseline),
                    ..arm(
                        s.wins_base,
                        &r.eval_baseline,
                        s.jumpstart_base,
                        s.asymptotic_base,
                        s.speed_base,
                        s.wall_base,
                    )
                },
                time_reduction_pct: Some(s.time_reduction_pct()).filter(|x| x.is_finite()),
            })
            .collect();
        // Wins and rounds summed over seeds, and their rate.
        let sum = |f: &dyn Fn(&SeedIndicators) -> (u64, u64)| {
            seeds.iter().map(f).fold((0, 0), |(w, n), (a, b)| (w + a, n + b))
        };
        let pool = |f: &dyn Fn(&SeedIndicators) -> (u64, u64)| {
            let (w, n) = sum(f);
            Rate::of(w, n)
        };
        let ordering = Ordering::of_seeds(seeds, |s| (s.wins_scl, s.wins_base));
        let (scl, straight) = (pool(&|s| s.wins_scl), pool(&|s| s.wins_base));
        ReportJson {
            curriculum: manifest.name.clone(),
            role: manifest.role.clone(),
            team: manifest.team.clone(),
            window: manifest.window,
            seeds: per_seed,
            best_responses: manifest.best_responses,
            harden: manifest.harden,
            seed_level: SeedLevels::of(seeds),
            training_seed_level: TrainingLevels::of(seeds),
            pooled: PooledJson {
                win_rate_scl: scl,
                win_rate_straight: straight,
                best_response_win_rate_scl: pool(&|s| s.br_scl),
                best_response_win_rate_straight: pool(&|s| s.br_base),
                best_response_worst_win_rate_scl: played(sum(&|s| s.br_worst_scl)),
                best_response_worst_win_rate_straight: played(sum(&|s| s.br_worst_base)),
                outcomes_scl: pooled_outcomes(runs, |r| &r.eval_scl),
                outcomes_straight: pooled_outcomes(runs, |r| &r.eval_baseline),
                best_response_outcomes_scl: pooled_outcomes(runs, |r| &r.br_scl),
                best_response_outcomes_straight: pooled_outcomes(runs, |r| &r.br_baseline),
                scripted_win_rate_scl: played(sum(&|s| s.scripted_scl)),
                scripted_win_rate_straight: played(sum(&|s| s.scripted_base)),
                scripted_outcomes_scl: pooled_outcomes(runs, |r| &r.scripted_scl),
                scripted_outcomes_straight: pooled_outcomes(runs, |r| &r.scripted_baseline),
                intervals_separated: matches!(ordering, Ordering::SclAbove | Ordering::StraightAbove),
                ordering,
                best_response_ordering: Ordering::of_seeds(seeds, |s| (s.br_scl, s.br_base)),
                best_response_worst_ordering: Ordering::of_seeds(seeds, |s| {
                    (s.br_worst_scl, s.br_worst_base)
                }),
                scripted_ordering: Ordering::of_seeds(seeds, |s| (s.scripted_scl, s.scripted_base)),
                computation_s_scl: seeds.iter().map(|s| s.wall_scl).sum(),
                computation_s_straight: seeds.iter().map(|s| s.wall_base).sum(),
            },
            notes: notes.to_vec(),
            note: manifest.note.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{Ordering, PairedIndicator, outcome_gap, worst};
    use std::collections::{BTreeMap, BTreeSet};

    /// Differences 2, 4, 6 and a seed without a value: mean 4, sd 2, se 2/√3 = 1.1547, t(0.975; 2) =
    /// 4.3027, half-width 4.968: [−0.968, 8.968] contains 0. Differences 3, 4, 5: sd 1, se 0.57735,
    /// half-width 2.484: [1.516, 6.484], above 0. One value: its mean, no interval.
    #[test]
    fn paired_indicator_is_a_t_interval_over_the_seeds_with_both_values() {
        let a = PairedIndicator::of(&[Some(2.0), None, Some(4.0), Some(6.0)]);
        assert_eq!((a.seeds, a.left_out, a.mean), (3, 1, Some(4.0)));
        let d = a.difference.unwrap();
        assert!(
            (d.sd - 2.0).abs() < 1e-12 && (d.lo + 0.968).abs() < 1e-3 && (d.hi - 8.968).abs() < 1e-3,
            "{d:?}"
        );
        assert_eq!(a.ordering, Ordering::Overlapping);
        assert_eq!(a.cell(1, ""), "4.0 ± 2.0, 95% t interval [-1.0, +9.0] (1 seed(s) left out)");
        let b = PairedIndicator::of(&[Some(3.0), Some(4.0), Some(5.0)]);
        let d = b.difference.unwrap();
        assert!((d.lo - 1.516).abs() < 1e-3 && (d.hi - 6.484).abs() < 1e-3, "{d:?}");
        assert_eq!(b.ordering, Ordering::SclAbove);
        assert_eq!(
            b.phrase("learning speed", " episodes", 1, ("more", "fewer")),
            "learning speed +4.0 ± 0.6 episodes [+1.5, +6.5] over 3 seeds: more"
        );
        let c = PairedIndicator::of(&[Some(-7.5), None]);
        assert_eq!(
            (c.difference, c.ordering, c.cell(2, " %")),
            (None, Ordering::FewSeeds, "-7.50 % (1 seed(s) left out)".into())
        );
    }

    fn counts(pairs: &[(&str, u64)]) -> BTreeMap<String, u64> {
        pairs.iter().map(|&(k, n)| (k.to_string(), n)).collect()
    }

    /// Session 15's run (row 15b), pooled co-trained rounds: curriculum capture 529, timeout 71; straight
    /// capture 558, timeout 42. The predators win only `capture`, so the rounds not won are the timeouts:
    /// |71 − 42| = 29 more in the curriculum's. Against a best response (capture / intrusion / timeout
    /// 489 / 0 / 111 against 202 / 253 / 145): intrusion |0 − 253| = 253, timeout |111 − 145| = 34, so
    /// the widest is the intrusions, straight training's.
    #[test]
    fn outcome_gap_names_the_widest_difference_in_the_rounds_not_won() {
        let won: BTreeSet<String> = ["capture".to_string()].into();
        let gap = outcome_gap(
            &counts(&[("capture", 529), ("timeout", 71)]),
            &counts(&[("capture", 558), ("timeout", 42)]),
            &won,
        );
        assert_eq!(
            gap,
            " Outcomes pooled (curriculum / straight): capture 529 / 558, timeout 71 / 42; the widest gap in the \
             rounds not won is `timeout`: 29 more of them in the curriculum's."
        );
        let br = outcome_gap(
            &counts(&[("capture", 489), ("timeout", 111)]),
            &counts(&[("capture", 202), ("intrusion", 253), ("timeout", 145)]),
            &won,
        );
        assert!(br.contains("intrusion 0 / 253"), "{br}");
        assert!(br.ends_with("is `intrusion`: 253 more of them in straight training's."), "{br}");
        assert_eq!(outcome_gap(&counts(&[("capture", 4)]), &BTreeMap::new(), &won), "");
        let level = outcome_gap(&counts(&[("capture", 4)]), &counts(&[("capture", 4)]), &won);
        assert!(level.ends_with("the rounds not won do not differ."), "{level}");
    }

    /// `worst` compares win rates, not counts: 5 of 10 (50%) is below 3 of 4 (75%) though it has more
    /// wins. Equal rates (1 of 2, 2 of 4) give the first; runs without rounds are left out.
    #[test]
    fn worst_is_the_lowest_win_rate_and_the_first_on_a_tie() {
        let rounds = |w: u64, n: u64| -> Vec<crate::run::EpisodeRecord> {
            (0..n)
                .map(|i| crate::run::EpisodeRecord {
                    episode: i + 1,
                    env_steps: 0,
                    wall_s: 0.0,
                    returns: BTreeMap::new(),
                    term_returns: BTreeMap::new(),
                    outcome: "capture".into(),
                    winner: (i < w).then(|| "predators".to_string()),
                })
                .collect()
        };
        assert_eq!(worst(&[rounds(3, 4), rounds(5, 10)], "predators"), (5, 10), "50% below 75%");
        assert_eq!(worst(&[rounds(1, 2), rounds(2, 4)], "predators"), (1, 2), "equal rates: the first");
        assert_eq!(worst(&[rounds(2, 4), rounds(1, 2)], "predators"), (2, 4));
        assert_eq!(worst(&[Vec::new(), rounds(4, 4)], "predators"), (4, 4), "a run without rounds left out");
        assert_eq!(worst(&[Vec::new(), Vec::new()], "predators"), (0, 0));
        assert_eq!(worst(&[], "predators"), (0, 0));
    }

    /// Pooled rounds of shipped runs, intervals worked out with the Wilson formula (z = 1.96):
    /// 534/600 → [86.2, 91.3]% and 467/600 → [74.3, 81.0]%: the curriculum above (row 14e);
    /// 577/600 → [94.3, 97.4]% and 594/600 → [97.8, 99.5]%: straight training above (row 15a);
    /// 50/100 → [40.4, 59.6]% and 55/100 → [45.2, 64.4]%: overlapping; no baseline rounds: none.
    #[test]
    fn ordering_reads_the_pooled_intervals() {
        assert_eq!(Ordering::of((534, 600), (467, 600)), Ordering::SclAbove);
        assert_eq!(Ordering::of((577, 600), (594, 600)), Ordering::StraightAbove);
        assert_eq!(Ordering::of((50, 100), (55, 100)), Ordering::Overlapping);
        assert_eq!(Ordering::of((4, 4), (0, 0)), Ordering::NoRounds);
        assert!(Ordering::StraightAbove.sentence().starts_with("straight training's predators win more"));
    }
}
