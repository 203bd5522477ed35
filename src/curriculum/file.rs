//! The curriculum file format (RON, serde types) and its validation into a [`Curriculum`].
//!
//! ```ron
//! Curriculum(
//!     stages: [
//!         (scenario: "../scenarios/scenario1.ron", budget: Episodes(300), replay: 500),
//!         (scenario: "../scenarios/iras.ron", budget: Episodes(300), replay: 700,
//!          until: (metric: "win_rate", threshold: 0.8, min_episodes: 100, smoothing: 50)),
//!     ],
//!     seeds: [1, 2, 3],
//!     eval_rounds: 200,
//! )
//! ```
//! Paths are relative to the curriculum file. Every problem is a located [`UserError`].
//!
//! `until` (optional, per stage) ends the stage early, after the first episode where at least
//! `min_episodes` (default 0) episodes are done and `metric` — `return` of the report role or
//! `win_rate` of its team — averaged over the last `smoothing` (default 50) episodes is ≥ `threshold`
//! ([`crate::rl::stop`]). The budget left unused is not carried over to the next stage or the baseline
//! ([`super::run`]).
//!
//! `best_response` (optional, e.g. `Episodes(300)`) is the training budget of each best response (fresh
//! opponents against an arm's frozen final policy); without it, the target stage's budget.
//! `best_response_trainer` (optional, a partial trainer config like `trainer`) is the best responses'
//! trainer in place of the target stage's, so that the exploitability check keeps its strength when the
//! co-trained arms' recipe changes (e.g. fewer update rounds).
//!
//! `best_responses` (optional, default 1) is how many best responses, each from a seed of its own, are
//! trained against each arm's final policy: two fresh opponents trained against the same predators can
//! end far apart (docs/LEARNING.md, session 25), so the report gives the rounds pooled over them and the
//! worst of them, the strongest exploit found.
//!
//! `harden` (optional, e.g. `Episodes(300)`) adds one step of best-response training (PSRO-style) to
//! each arm: a best response (the `best_response` budget and trainer) is trained against the arm's final
//! policy, then the arm trains on for `harden` with its own trainer on its own scenario, its
//! predators starting from its final run and its opponents from that best response; the arm's final
//! policy, evaluated and checked against fresh best responses, is the hardened one ([`super::run`]).
//! `--budget F` scales it with the stages; `--budget paper` gives it the paper's budget, as it does each
//! best response.

use super::{Budget, Criterion, Curriculum, Metric, ReportSettings, Stage};
use crate::diagnostic::UserError;
use crate::diagnostic::{Marks, RonStyle, Wording};
use crate::spans::{self, Node, Seg};
use ron::value::RawValue;
use serde::Deserialize;
use std::ops::Range;
use std::path::{Path, PathBuf};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename = "Curriculum")]
struct CurriculumFile {
    /// Display name; the file stem when absent.
    #[serde(default)]
    name: Option<String>,
    /// Ordered stages; the last one is the target scenario.
    stages: Vec<StageFile>,
    /// Straight training on the target scenario; defaults fill in what is absent; `None`: no baseline.
    #[serde(default = "default_baseline")]
    baseline: Option<BaselineFile>,
    /// One full curriculum and one baseline per seed.
    seeds: Vec<u64>,
    /// Evaluation rounds (no exploration) of the final policies, for the win rate.
    eval_rounds: u32,
    /// The budget of every stage under `--budget paper` (Sect. 6.2: 20,000 iterations per stage).
    #[serde(default)]
    paper_budget: Option<Budget>,
    /// Training budget of each best response; the target stage's when absent.
    #[serde(default)]
    best_response: Option<Budget>,
    /// The best responses' trainer (a partial trainer config); the target stage's when absent.
    #[serde(default)]
    best_response_trainer: Option<Box<RawValue>>,
    /// Best responses per arm, each from its own seed; 1 when absent.
    #[serde(default)]
    best_responses: Option<u32>,
    /// Budget of each arm's hardening run (its opponents start from a best response to it); none when
    /// absent.
    #[serde(default)]
    harden: Option<Budget>,
    /// Trainer overrides for every stage (a partial trainer config).
    #[serde(default)]
    trainer: Option<Box<RawValue>>,
    /// How the report computes its indicators.
    #[serde(default)]
    report: Option<ReportFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename = "Stage")]
struct StageFile {
    scenario: String,
    budget: Budget,
    /// Replay buffer size (transitions) for this stage; buffers are per stage.
    replay: u64,
    #[serde(default)]
    trainer: Option<Box<RawValue>>,
    #[serde(default)]
    until: Option<CriterionFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename = "Baseline")]
struct BaselineFile {
    #[serde(default)]
    scenario: Option<String>,
    #[serde(default)]
    budget: Option<Budget>,
    #[serde(default)]
    replay: Option<u64>,
    #[serde(default)]
    trainer: Option<Box<RawValue>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename = "Until")]
struct CriterionFile {
    metric: String,
    threshold: f64,
    #[serde(default)]
    min_episodes: u64,
    #[serde(default = "default_smoothing")]
    smoothing: u64,
}

fn default_baseline() -> Option<BaselineFile> {
    Some(BaselineFile { scenario: None, budget: None, replay: None, trainer: None })
}

fn default_smoothing() -> u64 {
    50
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename = "Report")]
struct ReportFile {
    #[serde(default)]
    role: Option<String>,
    #[serde(default)]
    window: Option<u64>,
    #[serde(default)]
    threshold: Option<f64>,
    #[serde(default)]
    note: Option<String>,
}

/// The paper's budget per stage (Sect. 6.2), used by `--budget paper` when the file sets none.
pub const PAPER_BUDGET: Budget = Budget::Episodes(20_000);

/// Reads and validates a curriculum file (syntax, numbers, that every scenario file exists).
/// Scenario contents and the shared layout are checked by [`super::resolve`].
pub fn parse(path: &Path) -> Result<Curriculum, UserError> {
    let text = crate::diagnostic::read_input(path, "curriculum file")?;
    parse_str(path, &text)
}

/// [`parse`] on text already read from `path`.
pub fn parse_str(path: &Path, text: &str) -> Result<Curriculum, UserError> {
    let options = ron::Options::default().with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
    let file: CurriculumFile = options.from_str(text).map_err(|e| {
        let style = RonStyle {
            prefix: "",
            help: Some("see curricula/a-scl.ron for a complete curriculum file"),
            wording: Wording::Ron,
            marks: Marks::SpanAsIs,
        };
        crate::diagnostic::ron_error(path, text, 0, text, &e, &style)
    })?;
    let ctx = Ctx { path, text, index: spans::index(text), trainer: file.trainer.as_deref() };
    let dir = path.parent().unwrap_or(Path::new("."));

    if file.stages.is_empty() {
        return Err(ctx.err(&[Seg::Field("stages")], "a curriculum needs at least one stage", "empty"));
    }
    let mut stages = Vec::with_capacity(file.stages.len());
    for (i, s) in file.stages.iter().enumerate() {
        let at = |f: &'static str| [Seg::Field("stages"), Seg::Index(i), Seg::Field(f)];
        let scenario = ctx.scenario_path(dir, &s.scenario, &at("scenario"))?;
        ctx.check_budget(&s.budget, &at("budget"))?;
        if s.replay == 0 {
            return Err(ctx.err(&at("replay"), "the replay buffer size must be at least 1", "expected ≥ 1"));
        }
        let until = match &s.until {
            None => None,
            Some(c) => Some(ctx.criterion(c, i, &s.budget)?),
        };
        let trainer = s.trainer.as_ref().or(file.trainer.as_ref()).map(|r| r.get_ron().trim().to_string());
        let trainer_span = match (&s.trainer, &file.trainer) {
            (Some(_), _) => Some(ctx.span(&at("trainer"))),
            (None, Some(_)) => Some(ctx.span(&[Seg::Field("trainer")])),
            _ => None,
        };
        stages.push(Stage {
            name: stage_name(i, &scenario),
            scenario,
            scenario_span: ctx.span(&at("scenario")),
            budget: s.budget,
            replay: s.replay,
            replay_span: ctx.span(&at("replay")),
            trainer,
            trainer_span,
            until_span: until.map(|_| ctx.span(&[Seg::Field("stages"), Seg::Index(i), Seg::Field("until")])),
            until,
        });
    }

    let baseline = match &file.baseline {
        None => None,
        Some(base) => Some(ctx.baseline(base, dir, &stages)?),
    };

    if file.seeds.is_empty() {
        return Err(ctx.err(&[Seg::Field("seeds")], "give at least one seed", "empty"));
    }
    for (i, s) in file.seeds.iter().enumerate() {
        if file.seeds[..i].contains(s) {
            return Err(ctx.err(
                &[Seg::Field("seeds"), Seg::Index(i)],
                format!("seed {s} is listed twice"),
                "duplicate seed",
            ));
        }
    }
    if file.eval_rounds == 0 {
        return Err(ctx.err(
            &[Seg::Field("eval_rounds")],
            "evaluation needs at least 1 round",
            "expected ≥ 1",
        ));
    }
    let paper_budget = file.paper_budget.unwrap_or(PAPER_BUDGET);
    ctx.check_budget(&paper_budget, &[Seg::Field("paper_budget")])?;
    if let Some(b) = &file.best_response {
        ctx.check_budget(b, &[Seg::Field("best_response")])?;
    }
    if file.best_responses == Some(0) {
        return Err(ctx.err(
            &[Seg::Field("best_responses")],
            "the exploitability check needs at least 1 best response per arm",
            "expected ≥ 1",
        ));
    }
    if let Some(b) = &file.harden {
        ctx.check_budget(b, &[Seg::Field("harden")])?;
    }

    let mut report = ReportSettings::default();
    if let Some(r) = &file.report {
        if let Some(role) = &r.role {
            report.role = role.clone();
        }
        if let Some(w) = r.window {
            if w == 0 {
                return Err(ctx.err(
                    &[Seg::Field("report"), Seg::Field("window")],
                    "the smoothing window must be at least 1 episode",
                    "expected ≥ 1",
                ));
            }
            report.window = w as usize;
        }
        if let Some(t) = r.threshold {
            if !t.is_finite() {
                return Err(ctx.err(
                    &[Seg::Field("report"), Seg::Field("threshold")],
                    "the learning-speed threshold must be a finite number",
                    "not finite",
                ));
            }
            report.threshold = Some(t);
        }
        report.note = r.note.as_ref().map(|n| n.split_whitespace().collect::<Vec<_>>().join(" "));
        report.role_span = Some(ctx.span(&[Seg::Field("report"), Seg::Field("role")]));
    }

    let name = file.name.clone().unwrap_or_else(|| {
        path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "curriculum".into())
    });
    Ok(Curriculum {
        name,
        source: path.to_path_buf(),
        text: text.to_string(),
        stages,
        baseline,
        seeds: file.seeds,
        eval_rounds: file.eval_rounds,
        paper_budget,
        best_response: file.best_response,
        best_responses: file.best_responses.unwrap_or(1),
        harden: file.harden,
        best_response_trainer: file
            .best_response_trainer
            .as_ref()
            .map(|t| (t.get_ron().trim().to_string(), ctx.span(&[Seg::Field("best_response_trainer")]))),
        report,
    })
}

/// Stage directory name: `1-scenario1`, `2-iras`, ...
fn stage_name(index: usize, scenario: &Path) -> String {
    let stem = scenario.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    format!("{}-{}", index + 1, crate::run::safe_component(&stem))
}

/// Largest budget of one stage (10^12 episodes or steps): sums over stages and seeds cannot overflow.
pub const MAX_BUDGET: u64 = 1_000_000_000_000;

/// The sum of budgets when they share a unit (the baseline's "same total budget"), else `None`
/// (sums saturate rather than wrap).
pub fn total_budget(budgets: &[Budget]) -> Option<Budget> {
    let mut episodes = 0u64;
    let mut steps = 0u64;
    for b in budgets {
        match b {
            Budget::Episodes(n) => episodes = episodes.saturating_add(*n),
            Budget::Steps(n) => steps = steps.saturating_add(*n),
        }
    }
    match (episodes, steps) {
        (e, 0) => Some(Budget::Episodes(e)),
        (0, s) => Some(Budget::Steps(s)),
        _ => None,
    }
}

struct Ctx<'a> {
    path: &'a Path,
    text: &'a str,
    /// Where each value of the file sits (`None` only for text `ron` accepts but the index cannot read).
    index: Option<Node>,
    /// The file's common trainer overrides.
    trainer: Option<&'a RawValue>,
}

impl Ctx<'_> {
    /// The span of the value at `at`, or of the nearest enclosing value the file has (the file start
    /// when it cannot be indexed).
    fn span(&self, at: &[Seg]) -> Range<usize> {
        self.index.as_ref().map_or(0..0, |root| root.walk(at).0.span.clone())
    }

    fn baseline(&self, base: &BaselineFile, dir: &Path, stages: &[Stage]) -> Result<Stage, UserError> {
        let last = stages.last().ok_or_else(|| UserError::plain("no stages"))?;
        let bat = |f: &'static str| [Seg::Field("baseline"), Seg::Field(f)];
        let scenario = match base.scenario.as_ref() {
            Some(s) => self.scenario_path(dir, s, &bat("scenario"))?,
            None => last.scenario.clone(),
        };
        let budget = match base.budget {
            Some(b) => {
                self.check_budget(&b, &bat("budget"))?;
                b
            }
            None => total_budget(&stages.iter().map(|s| s.budget).collect::<Vec<_>>()).ok_or_else(|| {
                self.err(
                &[Seg::Field("stages")],
                "stages mix episode and step budgets, so the baseline's \"same total budget\" is undefined",
                "mixed budget units",
            )
            .with_help("give the baseline a budget: `baseline: (budget: Episodes(N))`")
            })?,
        };
        let replay = match base.replay {
            Some(0) => {
                return Err(self.err(
                    &bat("replay"),
                    "the replay buffer size must be at least 1",
                    "expected ≥ 1",
                ));
            }
            Some(r) => r,
            None => last.replay,
        };
        let (trainer, trainer_span) = match (base.trainer.as_ref(), &self.trainer) {
            (Some(r), _) => (Some(r.get_ron().trim().to_string()), Some(self.span(&bat("trainer")))),
            (None, Some(r)) => {
                (Some(r.get_ron().trim().to_string()), Some(self.span(&[Seg::Field("trainer")])))
            }
            (None, None) => (None, None),
        };
        Ok(Stage {
            name: "baseline".to_string(),
            scenario_span: if base.scenario.as_ref().is_some() {
                self.span(&bat("scenario"))
            } else {
                last.scenario_span.clone()
            },
            scenario,
            budget,
            replay,
            replay_span: if base.replay.is_some() {
                self.span(&bat("replay"))
            } else {
                last.replay_span.clone()
            },
            trainer,
            trainer_span,
            until: None,
            until_span: None,
        })
    }

    fn err(&self, at: &[Seg], message: impl Into<String>, label: impl Into<String>) -> UserError {
        UserError::at(self.path, self.text, self.span(at), message, label)
    }

    fn scenario_path(&self, dir: &Path, rel: &str, at: &[Seg]) -> Result<PathBuf, UserError> {
        let p = dir.join(rel);
        if p.is_file() {
            return Ok(p);
        }
        let mut known: Vec<String> = std::fs::read_dir(p.parent().unwrap_or(dir))
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| e.file_name().into_string().ok())
            .filter(|n| n.ends_with(".ron"))
            .collect();
        known.sort();
        let err = self.err(
            at,
            format!("unknown scenario file `{rel}`"),
            "no such file (relative to this curriculum)",
        );
        Err(if known.is_empty() {
            err
        } else {
            err.with_help(format!("scenario files there: {}", known.join(", ")))
        })
    }

    fn check_budget(&self, b: &Budget, at: &[Seg]) -> Result<(), UserError> {
        if b.amount() == 0 {
            return Err(self.err(at, format!("a budget must be at least 1 {}", b.unit()), "expected ≥ 1"));
        }
        if b.amount() > MAX_BUDGET {
            return Err(self.err(
                at,
                format!("a budget must be at most {MAX_BUDGET} {}s", b.unit()),
                "expected at most 10^12",
            ));
        }
        Ok(())
    }

    fn criterion(&self, c: &CriterionFile, stage: usize, budget: &Budget) -> Result<Criterion, UserError> {
        let at =
            |f: &'static str| [Seg::Field("stages"), Seg::Index(stage), Seg::Field("until"), Seg::Field(f)];
        let metric = match c.metric.as_str() {
            "return" => Metric::Return,
            "win_rate" => Metric::WinRate,
            other => {
                return Err(self
                    .err(
                        &at("metric"),
                        format!("unknown metric `{other}`"),
                        "expected `return` or `win_rate`",
                    )
                    .with_help(
                        "`return`: smoothed episode return of the report role; `win_rate`: its team's wins",
                    ));
            }
        };
        if !c.threshold.is_finite() {
            return Err(self.err(&at("threshold"), "the threshold must be a finite number", "not finite"));
        }
        if metric == Metric::WinRate && !(0.0..=1.0).contains(&c.threshold) {
            return Err(self.err(
                &at("threshold"),
                "a win-rate threshold must lie in 0..1",
                "expected 0 ≤ x ≤ 1",
            ));
        }
        if c.smoothing == 0 {
            return Err(self.err(&at("smoothing"), "smoothing must be at least 1 episode", "expected ≥ 1"));
        }
        if let Budget::Episodes(n) = budget
            && c.min_episodes > *n
        {
            return Err(self.err(
                &at("min_episodes"),
                format!("min_episodes {} exceeds the stage's budget of {n} episodes", c.min_episodes),
                "larger than the budget",
            ));
        }
        if let Budget::Episodes(n) = budget
            && c.smoothing > *n
        {
            return Err(self
                .err(
                    &at("smoothing"),
                    format!(
                        "smoothing over {} episodes exceeds the stage's budget of {n} episodes: the rule could never hold",
                        c.smoothing
                    ),
                    "larger than the budget",
                )
                .with_help("the rule averages the last `smoothing` episodes, so the stage must play that many"));
        }
        Ok(Criterion {
            metric,
            threshold: c.threshold,
            min_episodes: c.min_episodes,
            smoothing: c.smoothing as usize,
        })
    }
}
