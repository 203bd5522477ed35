//! The learning benchmark (`mrs bench --learn`): trains predators against the scripted opponents on a
//! fixed matrix of scenarios × seeds with `mrs train`'s defaults, and evaluates every trained seed, the
//! scripted predators and random predators on the same evaluation rounds (same seed, same opponents).
//!
//! Each cell is a [`Row`]: wins, draws and losses with 95% Wilson intervals, the outcome split, and for
//! trained seeds the training wall time, env steps and update rounds. [`LearnReport::markdown`] is the
//! table README shows; `learn.json` holds the same numbers for other tools.

use super::eval::{Rate, Rounds, Source, evaluate_team, primary_team};
use super::{Algo, Budget, Config, RolePolicy, TrainJob};
use crate::env::VecEnv;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What the benchmark runs.
#[derive(Debug, Clone)]
pub struct LearnBench {
    /// Scenario files; every role outside the predators' team plays scripted.
    pub scenarios: Vec<PathBuf>,
    /// Training seeds (each trained and reported on its own).
    pub seeds: Vec<u64>,
    /// Evaluation rounds per cell.
    pub rounds: u64,
    /// Seed of the evaluation environments (the same rounds for every cell of a scenario).
    pub eval_seed: u64,
    /// Trainer config (default: `mrs train`'s).
    pub config: Config,
    /// Training budget per seed (default: `mrs train`'s, [`super::DEFAULT_BUDGET`]).
    pub budget: Budget,
    pub algo: Algo,
    /// Training runs at a time (each on one libtorch thread when more than one).
    pub jobs: usize,
    /// Directory of the run directories, `learn.json` and `learn.md`.
    pub out: PathBuf,
}

/// One cell: a scenario played by one kind of predators against the scripted opponents.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub scenario: String,
    /// `trained`, `scripted` or `random`.
    pub predators: String,
    /// Training seed (trained predators only).
    pub seed: Option<u64>,
    pub rounds: u64,
    pub wins: Rate,
    pub draws: Rate,
    pub losses: Rate,
    /// Rounds per outcome name (capture, intrusion, timeout, …).
    pub outcomes: BTreeMap<String, u64>,
    /// Training wall seconds, env steps and update rounds (trained predators only).
    pub train_wall_s: Option<f64>,
    pub env_steps: Option<u64>,
    pub update_rounds: Option<u64>,
    pub run_dir: Option<PathBuf>,
}

/// The whole matrix, as written to `learn.json`.
#[derive(Debug, Clone, Serialize)]
pub struct LearnReport {
    pub algo: Algo,
    pub budget: Budget,
    pub rounds: u64,
    pub eval_seed: u64,
    pub config: Config,
    pub rows: Vec<Row>,
}

/// Trains and evaluates the matrix; writes `learn.json` and `learn.md` into [`LearnBench::out`].
pub fn run(bench: &LearnBench) -> anyhow::Result<LearnReport> {
    std::fs::create_dir_all(&bench.out)?;
    let scenarios: Vec<_> =
        bench.scenarios.iter().map(|p| crate::scenario::load(p)).collect::<Result<Vec<_>, _>>()?;
    let mut config = bench.config.clone();
    if bench.jobs > 1 {
        config.torch_threads = 1;
    }
    // Every (scenario, seed) training job, run `jobs` at a time.
    let mut jobs = Vec::new();
    for sc in &scenarios {
        let probe = crate::sim::SimEnv::new(sc, None, 1)?;
        let team = primary_team(probe.spec());
        let policies: BTreeMap<String, RolePolicy> = probe
            .spec()
            .agents
            .iter()
            .filter(|a| a.team != team)
            .map(|a| (a.role.clone(), RolePolicy::Scripted))
            .collect();
        for &seed in &bench.seeds {
            let dir = bench.out.join(format!("{}__{}__{seed}", sc.name, bench.algo.name()));
            let _ = std::fs::remove_dir_all(&dir);
            let mut job = TrainJob::new(Some(sc.clone()), bench.algo, bench.budget, seed, dir);
            job.config = config.clone();
            job.policies = policies.clone();
            jobs.push(job);
        }
    }
    let summaries = run_jobs(&jobs, bench.jobs.max(1))?;

    let mut rows = Vec::new();
    for sc in &scenarios {
        let mut env = crate::sim::SimEnv::new(sc, None, 64)?;
        let team = primary_team(env.spec());
        let mut cell = |predators: &str, source: &Source| -> anyhow::Result<Row> {
            let rounds = Rounds::new(bench.rounds, bench.eval_seed, tch::Device::Cpu);
            let r = evaluate_team(&mut env, &team, source, &Source::Scripted, &rounds)?;
            Ok(Row {
                scenario: sc.name.clone(),
                predators: predators.into(),
                seed: None,
                rounds: r.rounds,
                wins: r.wins,
                draws: r.draws,
                losses: r.losses,
                outcomes: r.outcomes,
                train_wall_s: None,
                env_steps: None,
                update_rounds: None,
                run_dir: None,
            })
        };
        rows.push(cell("scripted", &Source::Scripted)?);
        rows.push(cell("random", &Source::Random)?);
        for (job, s) in jobs.iter().zip(&summaries) {
            if job.scenario.as_ref().is_some_and(|j| j.name == sc.name) {
                let mut row = cell("trained", &Source::Run(job.run_dir.clone()))?;
                row.seed = Some(job.seed);
                row.train_wall_s = Some(s.wall_s);
                row.env_steps = Some(s.env_steps);
                row.update_rounds = Some(s.update_rounds);
                row.run_dir = Some(job.run_dir.clone());
                rows.push(row);
            }
        }
    }
    let report = LearnReport {
        algo: bench.algo,
        budget: bench.budget,
        rounds: bench.rounds,
        eval_seed: bench.eval_seed,
        config,
        rows,
    };
    write(&bench.out, &report)?;
    Ok(report)
}

/// Runs the training jobs, `parallel` at a time, and returns their summaries in job order.
fn run_jobs(jobs: &[TrainJob], parallel: usize) -> anyhow::Result<Vec<super::TrainSummary>> {
    let mut out = Vec::with_capacity(jobs.len());
    for chunk in jobs.chunks(parallel) {
        let results: Vec<anyhow::Result<super::TrainSummary>> = std::thread::scope(|scope| {
            let handles: Vec<_> = chunk.iter().map(|job| scope.spawn(move || super::train(job))).collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or_else(|_| Err(anyhow::anyhow!("a training thread panicked"))))
                .collect()
        });
        for r in results {
            out.push(r?);
        }
    }
    Ok(out)
}

fn write(dir: &Path, report: &LearnReport) -> anyhow::Result<()> {
    crate::run::write_atomic(&dir.join("learn.json"), serde_json::to_string_pretty(report)?.as_bytes())?;
    crate::run::write_atomic(&dir.join("learn.md"), report.markdown().as_bytes())?;
    Ok(())
}

fn pct(r: &Rate) -> String {
    format!("{:.1}% [{:.1}, {:.1}]", r.rate * 100.0, r.lo * 100.0, r.hi * 100.0)
}

impl LearnReport {
    /// The markdown table: one line per cell, then per scenario the trained seeds' range and pooled rate.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{} predators trained against the scripted opponents ({} per seed), {} evaluation rounds per \
             cell (eval seed {}, the same rounds for every cell of a scenario); 95% Wilson intervals.\n",
            self.algo.name().to_uppercase(),
            self.budget,
            self.rounds,
            self.eval_seed
        );
        s.push_str("| scenario | predators | seed | wins | draws | losses | outcomes | train s | env steps | update rounds |\n");
        s.push_str("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
        for r in &self.rows {
            let outcomes: Vec<String> = r.outcomes.iter().map(|(k, v)| format!("{k} {v}")).collect();
            let opt = |v: Option<String>| v.unwrap_or_else(|| "—".into());
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                r.scenario,
                r.predators,
                opt(r.seed.map(|x| x.to_string())),
                pct(&r.wins),
                pct(&r.draws),
                pct(&r.losses),
                outcomes.join(", "),
                opt(r.train_wall_s.map(|x| format!("{x:.0}"))),
                opt(r.env_steps.map(|x| x.to_string())),
                opt(r.update_rounds.map(|x| x.to_string())),
            );
        }
        let mut names: Vec<&String> = self.rows.iter().map(|r| &r.scenario).collect();
        names.dedup();
        s.push('\n');
        for name in names {
            let trained: Vec<&Row> =
                self.rows.iter().filter(|r| &r.scenario == name && r.predators == "trained").collect();
            if trained.is_empty() {
                continue;
            }
            let (wins, rounds) = trained.iter().fold((0, 0), |(w, n), r| (w + r.wins.count, n + r.rounds));
            let min = trained.iter().map(|r| r.wins.rate).fold(f64::INFINITY, f64::min);
            let max = trained.iter().map(|r| r.wins.rate).fold(f64::NEG_INFINITY, f64::max);
            let wall = trained.iter().filter_map(|r| r.train_wall_s).fold(0.0f64, f64::max);
            let _ = writeln!(
                s,
                "- {name}: trained seeds win {:.1}–{:.1}%; pooled {}; longest training {wall:.0} s.",
                min * 100.0,
                max * 100.0,
                pct(&Rate::of(wins, rounds))
            );
        }
        s
    }
}
