//! Scenario curricula (S-SCL, A-SCL): stages, one layout for all stages, weight transfer (Eq. 20).
//!
//! A curriculum file ([`file`]) lists stages (scenario, budget, replay buffer size, trainer overrides,
//! an optional rule to move on early), the baseline (straight training on the target scenario), seeds
//! and evaluation rounds. [`resolve`] loads every stage's scenario and computes the [`SlotLayout`] they
//! share and, per stage, where each agent's weights come from ([`transfer`]).

pub mod file;
pub mod run;
pub mod transfer;

use crate::compile::SlotLayout;
use crate::diagnostic::UserError;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::ops::Range;
use std::path::{Path, PathBuf};
use transfer::{SlotTransfer, Source, StageRole};

pub use crate::rl::Budget;
pub use crate::rl::stop::{Criterion, Metric};
pub use file::{parse, parse_str};

/// A validated curriculum file.
#[derive(Debug, Clone)]
pub struct Curriculum {
    pub name: String,
    /// The curriculum file.
    pub source: PathBuf,
    /// Its text, for located diagnostics found later (scenario layouts, trainer overrides).
    pub text: String,
    /// Ordered stages; the last is the target scenario.
    pub stages: Vec<Stage>,
    /// Straight training on the target scenario (MODEL.md: same total budget unless set);
    /// `None` when the file says `baseline: None`.
    pub baseline: Option<Stage>,
    pub seeds: Vec<u64>,
    /// Evaluation rounds of the final policies for the win rate.
    pub eval_rounds: u32,
    /// Per-stage budget under `--budget paper`.
    pub paper_budget: Budget,
    /// Training budget of each best response (fresh opponents against an arm's frozen final policy);
    /// `None`: the target stage's budget. A fixed budget keeps the exploitability figure comparable when
    /// the stages' budgets change.
    pub best_response: Option<Budget>,
    /// The best responses' trainer overrides (RON text of a partial trainer config) and where the file
    /// writes them; `None`: the target stage's trainer.
    pub best_response_trainer: Option<(String, Range<usize>)>,
    /// Best responses trained against each arm's final policy, each from its own seed (≥ 1).
    pub best_responses: u32,
    /// Budget of each arm's hardening run (one PSRO-style step: the arm trains on against opponents
    /// that start from a best response to its final policy; [`run`]); `None`: no hardening.
    pub harden: Option<Budget>,
    pub report: ReportSettings,
}

/// One training stage (or the baseline).
#[derive(Debug, Clone, PartialEq)]
pub struct Stage {
    /// Directory name inside a curriculum run: `1-scenario1`, ..., `baseline`.
    pub name: String,
    /// The scenario file (resolved against the curriculum's directory).
    pub scenario: PathBuf,
    /// Where the curriculum file names it.
    pub scenario_span: Range<usize>,
    pub budget: Budget,
    /// Replay buffer size in transitions (per stage, not carried over).
    pub replay: u64,
    /// Where the curriculum file sets it (or the stage, when it is inherited).
    pub replay_span: Range<usize>,
    /// Trainer overrides as RON text (a partial trainer config), if any.
    pub trainer: Option<String>,
    pub trainer_span: Option<Range<usize>>,
    /// Move on to the next stage early when this holds (for the report role; see [`run`]).
    pub until: Option<Criterion>,
    /// Where the curriculum file writes `until`.
    pub until_span: Option<Range<usize>>,
}

/// How the report computes its indicators.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReportSettings {
    /// The role whose return the indicators measure (the paper's: predators).
    pub role: String,
    /// Episodes averaged for jumpstart (first `window`), asymptotic performance (last `window`) and
    /// the smoothed curve used for learning speed.
    pub window: usize,
    /// Learning-speed threshold on the smoothed return; `None`: 90% of the way from the baseline's
    /// jumpstart value to its asymptotic value.
    pub threshold: Option<f64>,
    /// The curriculum author's reading of its results (e.g. why an arm is or is not above), shown in
    /// `report.md` under the orderings and kept in `report.json`; whitespace runs become one space.
    pub note: Option<String>,
    #[serde(skip)]
    pub role_span: Option<Range<usize>>,
}

impl Default for ReportSettings {
    fn default() -> Self {
        ReportSettings { role: "predator".into(), window: 50, threshold: None, note: None, role_span: None }
    }
}

/// How `--budget` changes a curriculum's budgets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BudgetChoice {
    /// Every stage (and the baseline) times this factor.
    Scale(f64),
    /// The paper's budget for every stage; the baseline gets their sum.
    Paper,
}

impl std::str::FromStr for BudgetChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        if s == "paper" {
            return Ok(BudgetChoice::Paper);
        }
        match s.parse::<f64>() {
            Ok(f) if f.is_finite() && f > 0.0 => Ok(BudgetChoice::Scale(f)),
            _ => Err(format!("expected `paper` or a positive factor such as 0.5, found `{s}`")),
        }
    }
}

impl Curriculum {
    /// The best responses' run as a stage, for its trainer config ([`run::stage_config`]): the target
    /// stage (its scenario and replay buffer) with `best_response_trainer` in place of its trainer when
    /// the file sets one. `None` without stages.
    pub fn best_response_stage(&self) -> Option<Stage> {
        let mut stage = self.stages.last()?.clone();
        stage.name = "best response".into();
        stage.until = None;
        stage.until_span = None;
        if let Some((text, span)) = &self.best_response_trainer {
            stage.trainer = Some(text.clone());
            stage.trainer_span = Some(span.clone());
        }
        Some(stage)
    }

    /// The training budget of each best response: `best_response`, else the target (last) stage's.
    pub fn best_response_budget(&self) -> Option<Budget> {
        self.best_response.or(self.stages.last().map(|s| s.budget))
    }

    /// Applies `--budget`.
    pub fn with_budget(mut self, choice: BudgetChoice) -> Curriculum {
        match choice {
            BudgetChoice::Scale(f) => {
                for s in &mut self.stages {
                    s.budget = s.budget.scaled(f);
                }
                if let Some(b) = &mut self.baseline {
                    b.budget = b.budget.scaled(f);
                }
                self.best_response = self.best_response.map(|b| b.scaled(f));
                self.harden = self.harden.map(|b| b.scaled(f));
            }
            BudgetChoice::Paper => {
                for s in &mut self.stages {
                    s.budget = self.paper_budget;
                }
                let total = file::total_budget(&vec![self.paper_budget; self.stages.len()]);
                if let Some(b) = &mut self.baseline {
                    b.budget = total.unwrap_or(self.paper_budget);
                }
                self.best_response = self.best_response.map(|_| self.paper_budget);
                self.harden = self.harden.map(|_| self.paper_budget);
            }
        }
        self
    }

    fn err_at(&self, span: Range<usize>, message: impl Into<String>, label: impl Into<String>) -> UserError {
        UserError::at(&self.source, &self.text, span, message, label)
    }
}

/// A curriculum with its scenarios loaded: the shared layout and the transfer plan.
#[derive(Debug, Clone)]
pub struct Resolved {
    pub curriculum: Curriculum,
    /// Per stage, its scenario (loaded and validated).
    pub scenarios: Vec<crate::scenario::ir::Scenario>,
    pub baseline_scenario: Option<crate::scenario::ir::Scenario>,
    /// One layout fitting every stage and the baseline.
    pub layout: SlotLayout,
    /// Per stage, each agent slot's starting weights.
    pub transfer: Vec<Vec<SlotTransfer>>,
    /// The report role's team (for win rates).
    pub team: String,
}

fn stage_roles(s: &crate::scenario::ir::Scenario) -> Vec<StageRole> {
    s.roles.iter().map(|r| StageRole { role: r.name.clone(), team: r.team.clone(), count: r.count }).collect()
}

/// Loads every stage's scenario, computes the shared layout and the transfer plan.
pub fn resolve(curriculum: Curriculum) -> Result<Resolved, UserError> {
    let mut scenarios = Vec::with_capacity(curriculum.stages.len());
    for s in &curriculum.stages {
        scenarios.push(crate::scenario::load(&s.scenario)?);
    }
    let baseline_scenario = match &curriculum.baseline {
        Some(b) => Some(crate::scenario::load(&b.scenario)?),
        None => None,
    };
    let mut roles: Vec<Vec<StageRole>> = scenarios.iter().map(stage_roles).collect();
    roles.extend(baseline_scenario.iter().map(stage_roles));
    let layout = transfer::shared_layout(&roles).map_err(|c| {
        let (span, what) = match curriculum.stages.get(c.stage) {
            Some(s) => (s.scenario_span.clone(), format!("stage {}", c.stage + 1)),
            None => (
                curriculum.baseline.as_ref().map_or(0..0, |b| b.scenario_span.clone()),
                "the baseline".to_string(),
            ),
        };
        curriculum
            .err_at(
                span,
                format!(
                    "stages cannot share a layout: role `{}` is on team `{}` in {what} but on team `{}` in stage {}",
                    c.role,
                    c.team,
                    c.first_team,
                    c.first_stage + 1
                ),
                format!("`{}` changes team here", c.role),
            )
            .with_help("a role keeps its team across a curriculum; give the role another name if it is another robot")
    })?;
    roles.truncate(curriculum.stages.len());
    let stage_spans = curriculum.stages.iter().map(|s| s.scenario_span.clone());
    let baseline_span = curriculum.baseline.iter().map(|b| b.scenario_span.clone());
    let what = |k: usize| {
        if k < curriculum.stages.len() { format!("stage {}", k + 1) } else { "the baseline".to_string() }
    };
    // Policies transfer as they are (Eq. 20), so an output must mean the same action in every stage: a
    // role keeps its action space and heading centre.
    let all: Vec<_> = scenarios.iter().chain(baseline_scenario.iter()).collect();
    let spans: Vec<_> = stage_spans.clone().chain(baseline_span.clone()).collect();
    for (k, scenario) in all.iter().enumerate() {
        for role in &scenario.roles {
            let first = all[..k].iter().enumerate().find_map(|(j, s)| {
                s.roles.iter().find(|r| r.name == role.name).map(|r| (j, r.heading_center, r.action))
            });
            if let Some((j, _, space)) = first
                && space != role.action
            {
                return Err(curriculum
                    .err_at(
                        spans[k].clone(),
                        format!(
                            "role `{}` has action space {:?} in {} but {:?} in {}",
                            role.name,
                            role.action,
                            what(k),
                            space,
                            what(j)
                        ),
                        format!("`{}` changes its action space here", role.name),
                    )
                    .with_help("policies carry over between stages as they are, so a role's outputs must mean the same action in every stage; give the role one `action`"));
            }
            if let Some((j, c, _)) = first
                && c != role.heading_center
            {
                return Err(curriculum
                    .err_at(
                        spans[k].clone(),
                        format!(
                            "role `{}` has heading_center {}° in {} but {}° in {}",
                            role.name,
                            role.heading_center,
                            what(k),
                            c,
                            what(j)
                        ),
                        format!("`{}` turns its heading map here", role.name),
                    )
                    .with_help("policies carry over between stages as they are, so a role's heading output must map to the same heading in every stage; give the role one `heading_center`"));
            }
        }
    }
    for (scenario, span) in
        scenarios.iter().chain(baseline_scenario.iter()).zip(stage_spans.chain(baseline_span))
    {
        crate::compile::plan(scenario, Some(&layout)).map_err(|e| {
            curriculum.err_at(
                span,
                format!("stages cannot share a layout: {}", e.message),
                "this stage's scenario",
            )
        })?;
    }
    let last = scenarios.last().ok_or_else(|| UserError::plain("no stages"))?;
    let team = match last.roles.iter().find(|r| r.name == curriculum.report.role) {
        Some(r) => r.team.clone(),
        None => {
            let names: Vec<_> = last.roles.iter().map(|r| format!("`{}`", r.name)).collect();
            let span =
                curriculum.report.role_span.clone().unwrap_or_else(|| {
                    curriculum.stages.last().map(|s| s.scenario_span.clone()).unwrap_or(0..0)
                });
            return Err(curriculum
                .err_at(
                    span,
                    format!("report role `{}` is not a role of the target scenario", curriculum.report.role),
                    "unknown role",
                )
                .with_help(format!("roles there: {}", names.join(", "))));
        }
    };
    // An early-advance rule measures the report role: every stage that has one must have the role.
    for (stage, scenario) in curriculum.stages.iter().zip(&scenarios) {
        if stage.until.is_some() && !scenario.roles.iter().any(|r| r.name == curriculum.report.role) {
            return Err(curriculum
                .err_at(
                    stage.until_span.clone().unwrap_or(stage.scenario_span.clone()),
                    format!(
                        "stage `{}` cannot advance early: its rule measures report role `{}`, which scenario `{}` does not have",
                        stage.name, curriculum.report.role, scenario.name
                    ),
                    "measures the report role",
                )
                .with_help("set `report: (role: ...)` to a role every stage with `until` has, or drop this `until`"));
        }
    }
    let transfer = transfer::plan(&layout, &roles);
    Ok(Resolved { curriculum, scenarios, baseline_scenario, layout, transfer, team })
}

/// Whether `path` is a curriculum file (its first item is `Curriculum(` or it lies in a `curricula` folder).
pub fn is_curriculum_file(path: &Path) -> bool {
    if path.parent().and_then(|p| p.file_name()).is_some_and(|n| n == "curricula") {
        return true;
    }
    crate::diagnostic::read_input(path, "file").is_ok_and(|t| {
        let mut rest = t.as_str();
        loop {
            rest = rest.trim_start();
            if let Some(r) = rest.strip_prefix("//") {
                rest = r.split_once('\n').map_or("", |(_, r)| r);
            } else if rest.starts_with("#![") {
                rest = rest.split_once('\n').map_or("", |(_, r)| r);
            } else {
                return rest.starts_with("Curriculum");
            }
        }
    })
}

impl Resolved {
    /// `mrs compile CURRICULUM`: the shared layout and, per stage, where each agent's weights come from.
    pub fn describe(&self) -> String {
        let c = &self.curriculum;
        let mut out = String::new();
        let baseline = c.baseline.as_ref().map_or("none".to_string(), |b| b.budget.to_string());
        let _ = writeln!(out, "curriculum {} ({} stages, baseline {baseline})", c.name, c.stages.len());
        let _ = writeln!(out, "shared layout (slots = largest count of each role across stages):");
        let mut first = 0;
        for r in &self.layout.roles {
            let _ = writeln!(
                out,
                "  {:<10} team {:<10} {} slot(s), agents {}..{}",
                r.role,
                r.team,
                r.slots,
                first,
                first + r.slots as usize - 1
            );
            first += r.slots as usize;
        }
        let ids = self.layout.agent_ids();
        for (i, (stage, plan)) in c.stages.iter().zip(&self.transfer).enumerate() {
            let _ = writeln!(
                out,
                "stage {} {} ({}, {}, replay {}{})",
                i + 1,
                stage.name,
                self.scenarios[i].name,
                stage.budget,
                stage.replay,
                stage.until.map_or(String::new(), |u| format!(", until {u}"))
            );
            for t in plan {
                let what = match &t.source {
                    Source::Previous(j) => format!("<- stage {} {}", i, ids[*j]),
                    Source::Fresh if i == 0 => "fresh".to_string(),
                    Source::Fresh => "fresh (role new in this stage)".to_string(),
                    Source::Masked => "masked (no such robot in this stage)".to_string(),
                };
                let _ = writeln!(out, "  {:<12} {what}", t.id);
            }
        }
        if let (Some(b), Some(s)) = (&c.baseline, &self.baseline_scenario) {
            let _ = writeln!(
                out,
                "baseline ({}, {}, replay {}): straight training, every agent fresh",
                s.name, b.budget, b.replay
            );
        }
        if let (Some(h), Some(br)) = (c.harden, c.best_response_budget()) {
            let _ = writeln!(
                out,
                "hardening: per arm a best response ({br}) to its final policy, then {h} more of the arm's \
                 training with the opponents starting from it; the arm is judged as hardened"
            );
        }
        let _ = writeln!(out, "seeds {:?}, {} evaluation rounds", c.seeds, c.eval_rounds);
        out
    }
}

/// Everything `mrs check` verifies for a curriculum file: syntax and numbers, every stage's scenario,
/// the shared layout and the report role.
pub fn check(path: &Path) -> Result<Resolved, UserError> {
    let resolved = resolve(parse(path)?)?;
    let flags = crate::rl::ConfigFlags::default();
    let c = &resolved.curriculum;
    for stage in c.stages.iter().chain(c.baseline.iter()).chain(c.best_response_stage().iter()) {
        run::stage_config(&resolved, stage, &flags)?;
    }
    Ok(resolved)
}

/// `mrs compile CURRICULUM [--format json]`: the shared layout and the transfer plan.
pub fn compile_command(path: &Path, json: bool) -> anyhow::Result<()> {
    let resolved = check(path)?;
    if json {
        let stages: Vec<_> = resolved
            .curriculum
            .stages
            .iter()
            .zip(&resolved.transfer)
            .map(|(s, t)| serde_json::json!({ "name": s.name, "scenario": s.scenario, "transfer": t }))
            .collect();
        let out = serde_json::json!({
            "version": crate::compile::SCHEMA_VERSION,
            "curriculum": resolved.curriculum.name,
            "layout": resolved.layout,
            "stages": stages,
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        print!("{}", resolved.describe());
    }
    Ok(())
}
