//! One task of a sweep, in this process, through the same library entry points as `mrs train`,
//! `mrs eval --save` and `mrs curriculum`; and the cross-play pairings between the cells of one seed.
//!
//! A task is idempotent: with `task.json` in its run directory it is finished and skipped; with a run
//! record (`job.json`) but no marker it was killed and resumes from its checkpoint (the trainer and the
//! curriculum runner resume exactly); otherwise it starts. `task.json` is written atomically, last.

use super::{Plan, PlanTask, Run, Sweep, TaskDone};
use crate::rl::eval::{SavedEval, Source};
use crate::rl::{Algo, TrainJob};
use crate::run::sweep::{Arm, task_dir};
use anyhow::{Context, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// How tasks and pairings run.
#[derive(Debug, Clone)]
pub struct Options {
    /// The sweep directory.
    pub out: PathBuf,
    pub device: tch::Device,
    /// Draw progress bars (hidden anyway when stderr is not a terminal).
    pub progress: bool,
}

/// What [`run`] did.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// The task had finished before: nothing was run.
    Skipped(TaskDone),
    /// The task ran (or resumed) to its end.
    Finished(TaskDone),
}

/// The plan the sweep directory holds, written on first use; an error when it holds another sweep.
pub fn ensure_plan(out: &Path, plan: &Plan) -> Result<()> {
    match Plan::read(out) {
        Ok(old) => {
            let same = Plan { source: plan.source.clone(), ..old.clone() } == *plan;
            if !same {
                return Err(crate::diagnostic::UserError::plain(format!(
                    "{} holds another sweep (its {} differs: other tasks, budget, trainer settings or \
                     evaluation); choose another --out",
                    out.display(),
                    crate::run::sweep::PLAN
                ))
                .into());
            }
            Ok(())
        }
        Err(_) if !out.join(crate::run::sweep::PLAN).exists() => plan.write(out),
        Err(e) => Err(e),
    }
}

/// The task named by `id`: its index in the plan (the Slurm array index) or its id.
pub fn find<'a>(plan: &'a Plan, id: &str) -> Result<&'a PlanTask> {
    let found = match id.parse::<usize>() {
        Ok(i) => plan.tasks.get(i),
        Err(_) => plan.tasks.iter().find(|t| t.id == id),
    };
    found.ok_or_else(|| {
        crate::diagnostic::UserError::plain(format!(
            "no task `{id}` in this sweep: it has tasks 0 to {} (`mrs sweep FILE --dry-run` lists them)",
            plan.tasks.len().saturating_sub(1)
        ))
        .into()
    })
}

/// The run directory whose final policy a task's cross-play uses (`Train` tasks: the task's own).
pub fn policy_dir(out: &Path, task: &PlanTask) -> PathBuf {
    task_dir(out, task)
}

/// Runs (or resumes, or skips) one task: training, its self-play evaluation (kept in `evals.json` as
/// `mrs eval --save` keeps it), then `task.json`.
pub fn run(sweep: &Sweep, task: &PlanTask, opts: &Options) -> Result<Outcome> {
    let dir = task_dir(&opts.out, task);
    if let Some(done) = TaskDone::read(&dir)? {
        return Ok(Outcome::Skipped(done));
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let algo = match task.algo.as_str() {
        "ddpg" => Algo::Ddpg,
        _ => Algo::Maddpg,
    };
    let settings = sweep.settings(&task.config);
    let arms = match &sweep.run {
        Run::Train { scenario, budget, policies } => {
            let scenario = crate::scenario::load(scenario)?;
            let config = super::build_config(&settings).map_err(crate::diagnostic::UserError::plain)?;
            let mut job = TrainJob::new(
                Some(scenario.clone()),
                algo,
                budget.scaled(task.budget_scale),
                task.seed,
                dir.clone(),
            );
            job.config = config;
            job.policies = policies.clone();
            job.resume = dir.join(crate::run::JOB).exists();
            job.device = opts.device;
            job.progress = opts.progress;
            crate::rl::train(&job).with_context(|| format!("task {}: training failed", task.id))?;
            let own = Source::Run(dir.clone());
            let report = evaluate(&scenario, &own, &own, sweep, opts.device)?;
            crate::rl::eval::save(
                &dir,
                &SavedEval { scenario: scenario.name.clone(), report: report.clone() },
            )?;
            let records = crate::run::read_metrics(&dir)?;
            let mut indicators = BTreeMap::new();
            for role in &scenario.roles {
                let returns = crate::report::returns(&records, &role.name);
                if let Some(r) = crate::report::stats::last_window_mean(&returns, sweep.eval.window) {
                    indicators.insert(format!("return {}", role.name), r);
                }
            }
            indicators.insert("episodes".into(), records.len() as f64);
            indicators.insert("wall s".into(), crate::report::wall_seconds(&records));
            vec![Arm {
                name: "self".into(),
                team: report.team.clone(),
                wins: report.wins.count,
                rounds: report.rounds,
                indicators,
            }]
        }
        Run::Curriculum { file } => {
            let mut parsed = crate::curriculum::parse(file)?
                .with_budget(crate::curriculum::BudgetChoice::Scale(task.budget_scale));
            parsed.seeds = vec![task.seed];
            let resolved = crate::curriculum::resolve(parsed)?;
            let mut copts = crate::curriculum::run::Options::new(dir.clone());
            copts.algo = algo;
            copts.device = opts.device;
            copts.progress = opts.progress;
            copts.flags = super::config_flags(&settings)?;
            crate::curriculum::run::run(&resolved, &copts)
                .with_context(|| format!("task {}: curriculum failed", task.id))?;
            curriculum_arms(&dir)?
        }
    };
    let done = TaskDone { id: task.id.clone(), cell: task.cell.clone(), seed: task.seed, arms };
    done.write(&dir)?;
    Ok(Outcome::Finished(done))
}

/// The sweep's evaluation rounds of `predators` against `opponents` on `scenario`.
fn evaluate(
    scenario: &crate::scenario::ir::Scenario,
    predators: &Source,
    opponents: &Source,
    sweep: &Sweep,
    device: tch::Device,
) -> Result<crate::rl::eval::EvalReport> {
    let mut env = crate::sim::SimEnv::new(scenario, None, sweep.eval.envs)?;
    let rounds = crate::rl::eval::Rounds::new(sweep.eval.rounds, sweep.eval.seed, device);
    crate::rl::eval::evaluate_env(&mut env, predators, opponents, &rounds)
}

/// The two arms of a finished curriculum run (the curriculum's final policy and straight training's),
/// from the `report.json` the curriculum runner wrote.
fn curriculum_arms(dir: &Path) -> Result<Vec<Arm>> {
    let path = dir.join(crate::report::REPORT_JSON);
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let json: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: malformed report", path.display()))?;
    let team = json["team"].as_str().unwrap_or_default().to_string();
    let seed = &json["seeds"][0];
    let mut arms = Vec::new();
    for (key, name) in [("scl", "SCL"), ("straight", "straight")] {
        let arm = &seed[key];
        if arm.is_null() || arm["rounds"].as_u64().unwrap_or(0) == 0 {
            continue;
        }
        let mut indicators = BTreeMap::new();
        for (field, label) in [
            ("jumpstart", "jumpstart"),
            ("asymptotic", "asymptotic"),
            ("learning_speed", "episodes to threshold"),
            ("computation_s", "wall s"),
        ] {
            if let Some(v) = arm[field].as_f64() {
                indicators.insert(label.to_string(), v);
            }
        }
        arms.push(Arm {
            name: name.into(),
            team: team.clone(),
            wins: arm["win_rate"]["count"].as_u64().unwrap_or(0),
            rounds: arm["rounds"].as_u64().unwrap_or(0),
            indicators,
        });
    }
    anyhow::ensure!(!arms.is_empty(), "{}: no evaluated arm", path.display());
    Ok(arms)
}

/// What [`pairings`] did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Pairings {
    /// Pairings evaluated now.
    pub played: usize,
    /// Pairings found already evaluated.
    pub kept: usize,
    /// Tasks without `task.json`: their pairings were left out.
    pub missing: Vec<String>,
}

/// Cross-play: for every seed, the predators of each finished task against the opponents of every other
/// finished task of that seed, kept in the predators' run directory (`evals.json`, as `mrs eval --save`).
/// Pairings already kept are not played again.
pub fn pairings(sweep: &Sweep, plan: &Plan, opts: &Options) -> Result<Pairings> {
    let mut out = Pairings::default();
    let mut done: Vec<&PlanTask> = Vec::new();
    for t in &plan.tasks {
        match TaskDone::read(&task_dir(&opts.out, t))? {
            Some(_) => done.push(t),
            None => out.missing.push(t.id.clone()),
        }
    }
    let Run::Train { scenario, .. } = &sweep.run else { return Ok(out) };
    if !plan.cross_play {
        return Ok(out);
    }
    let scenario = crate::scenario::load(scenario)?;
    for &seed in &sweep.seeds {
        let of_seed: Vec<&&PlanTask> = done.iter().filter(|t| t.seed == seed).collect();
        for a in &of_seed {
            for b in &of_seed {
                if a.id == b.id {
                    continue;
                }
                let (pa, pb) = (policy_dir(&opts.out, a), policy_dir(&opts.out, b));
                let (predators, opponents) = (Source::Run(pa.clone()), Source::Run(pb));
                let kept = crate::rl::eval::read_saved(&pa)?.iter().any(|e| {
                    e.report.seed == sweep.eval.seed
                        && e.report.rounds == sweep.eval.rounds
                        && e.report.predators == predators.to_string()
                        && e.report.opponents == opponents.to_string()
                });
                if kept {
                    out.kept += 1;
                    continue;
                }
                let report = evaluate(&scenario, &predators, &opponents, sweep, opts.device)
                    .with_context(|| format!("cross-play {} vs {}", a.id, b.id))?;
                crate::rl::eval::save(&pa, &SavedEval { scenario: scenario.name.clone(), report })?;
                out.played += 1;
            }
        }
    }
    Ok(out)
}
