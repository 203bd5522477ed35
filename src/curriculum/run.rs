//! Running a curriculum: per seed, every stage (each a normal run directory, initialised from the
//! previous stage by the transfer plan, Eq. 20), the baseline, evaluation rounds, then the report.
//! Each arm's final run (the target stage, the baseline) plays its evaluation rounds twice: against its
//! co-trained opponents (`eval_rounds.jsonl`) and against the scripted ones (`eval_scripted.jsonl`).
//!
//! Early advance: a stage with `until` ends once its criterion holds ([`rl::stop`], checked by the
//! trainer after every episode, for the report role and its team). The budget it did not use is NOT
//! carried over: the next stage trains its own declared budget, and the baseline keeps its budget (by
//! default the sum of the declared stage budgets), so computation time shows what early advance saved.
//! `stage.json` records where the stage advanced.
//!
//! Resume: a stage with `stage.json` is finished and skipped; a stage with a checkpoint but no
//! `stage.json` is resumed by the trainer (`TrainJob::resume`; one that had already met its criterion
//! stops again at once); anything else starts afresh. Evaluation files are written before `stage.json`,
//! so a finished stage has them all (one finished by an older binary may lack `eval_scripted.jsonl`; the
//! report shows that row as missing).

use super::{Budget, Resolved, Stage, transfer};
use crate::diagnostic::UserError;
use crate::diagnostic::{Marks, RonStyle, Wording};
use crate::rl::{self, Algo, Config, ConfigFlags, InitFrom, TrainJob};
use crate::run::curriculum::{self as schema, Manifest, ManifestStage};
use crate::scenario::ir::Scenario;
use anyhow::{Context, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

pub use crate::run::curriculum::{STAGE_DONE, StageDone};

/// How to run a curriculum.
#[derive(Debug, Clone)]
pub struct Options {
    /// The curriculum run directory.
    pub run_dir: PathBuf,
    pub algo: Algo,
    pub device: tch::Device,
    /// Draw the indicatif progress bar.
    pub progress: bool,
    /// Stop the first unfinished stage abruptly after this many env steps, like a kill (for tests).
    pub abort_after_steps: Option<u64>,
    /// Trainer flags from the command line: they beat the curriculum file's overrides.
    pub flags: ConfigFlags,
    /// Chains (one seed's stages, or its baseline, each with its best response) trained side by side.
    /// Results do not depend on it: every run trains on one libtorch thread unless its config says
    /// otherwise ([`stage_config`]).
    pub jobs: usize,
    /// Logs for other tools in every run directory (`--log`).
    pub log: Vec<crate::run::log::LogFormat>,
}

impl Options {
    /// MADDPG on the CPU into `run_dir`, no progress bar, no abort, no trainer flags.
    pub fn new(run_dir: PathBuf) -> Options {
        Options {
            run_dir,
            algo: Algo::Maddpg,
            device: tch::Device::Cpu,
            progress: false,
            abort_after_steps: None,
            flags: ConfigFlags::default(),
            jobs: 1,
            log: Vec::new(),
        }
    }
}

/// The manifest of a resolved curriculum.
pub fn manifest(r: &Resolved) -> Manifest {
    let c = &r.curriculum;
    let stage = |s: &Stage, scenario: &Scenario| ManifestStage {
        name: s.name.clone(),
        scenario: scenario.name.clone(),
        budget: s.budget,
        replay: s.replay,
        until: s.until,
    };
    Manifest {
        name: c.name.clone(),
        source: c.source.display().to_string(),
        stages: c.stages.iter().zip(&r.scenarios).map(|(s, sc)| stage(s, sc)).collect(),
        baseline: c.baseline.as_ref().zip(r.baseline_scenario.as_ref()).map(|(b, sc)| stage(b, sc)),
        seeds: c.seeds.clone(),
        eval_rounds: c.eval_rounds,
        role: c.report.role.clone(),
        team: r.team.clone(),
        window: c.report.window,
        threshold: c.report.threshold,
        best_response: c.best_response,
        best_responses: c.best_responses,
        harden: c.harden,
        note: c.report.note.clone(),
    }
}

/// The trainer config of a stage: defaults, the stage's overrides (a partial trainer config in RON),
/// command-line `flags`, and the stage's replay buffer size as `buffer_size`. Errors point into the
/// curriculum file.
pub fn stage_config(r: &Resolved, stage: &Stage, flags: &ConfigFlags) -> Result<Config, UserError> {
    let c = &r.curriculum;
    let mut config = Config::default();
    if let (Some(text), Some(span)) = (&stage.trainer, &stage.trainer_span) {
        config = ron::from_str(text).map_err(|e| {
            let style = RonStyle {
                prefix: "invalid trainer override: ",
                help: Some(
                    "fields are those of `mrs::rl::Config` (see `mrs train --help`); missing ones keep defaults",
                ),
                wording: Wording::Ron,
                marks: Marks::FirstChar,
            };
            crate::diagnostic::ron_error(&c.source, &c.text, span.start, text, &e, &style)
        })?;
    }
    flags.apply(&mut config);
    config.buffer_size = stage.replay as usize;
    // One libtorch thread per run unless asked otherwise, so that results do not depend on how many
    // chains train side by side (`Options::jobs`).
    if config.torch_threads == 0 {
        config.torch_threads = 1;
    }
    config.validate().map_err(|m| {
        let span = if m.contains("buffer_size") {
            stage.replay_span.clone()
        } else {
            stage.trainer_span.clone().unwrap_or(stage.scenario_span.clone())
        };
        UserError::at(&c.source, &c.text, span, format!("stage `{}`: {m}", stage.name), "for this stage")
            .with_help(
                "the replay buffer size is the stage's `replay`; lower `batch_size` in `trainer` to fit it",
            )
    })?;
    Ok(config)
}

/// The trainer seed of stage `index` for curriculum seed `seed`: `seed + 1000·index`, so a role new in a
/// stage gets a fresh initialisation of its own. The baseline uses `seed`, the first stage's: straight
/// training starts from the same networks as the curriculum.
pub fn stage_seed(seed: u64, index: usize) -> u64 {
    seed.wrapping_add(1000 * index as u64)
}

/// Runs (or resumes) the whole curriculum and writes the report; returns the report's path.
pub fn run(r: &Resolved, opts: &Options) -> Result<PathBuf> {
    let c = &r.curriculum;
    let m = manifest(r);
    // One process at a time runs or resumes a curriculum directory (each stage is locked as well).
    std::fs::create_dir_all(&opts.run_dir).with_context(|| format!("creating {}", opts.run_dir.display()))?;
    let _lock = crate::run::lock_run_dir(&opts.run_dir)?;
    match Manifest::read(&opts.run_dir) {
        Ok(old) if old != m => anyhow::bail!(
            "{} holds another curriculum run (its curriculum.json differs); choose another --out",
            opts.run_dir.display()
        ),
        Ok(_) => {}
        Err(_) => m.write(&opts.run_dir)?,
    }
    // Configs first, so that a bad override fails before hours of training.
    let configs: Vec<Config> =
        c.stages.iter().map(|s| stage_config(r, s, &opts.flags)).collect::<Result<_, _>>()?;
    let base_config = c.baseline.as_ref().map(|b| stage_config(r, b, &opts.flags)).transpose()?;
    let br_config = c.best_response_stage().map(|s| stage_config(r, &s, &opts.flags)).transpose()?;

    // Chains of runs, each finished (after its hardening, with `harden`) by the best responses against its
    // final policy: per seed the stages in
    // order (each initialised from the one before), and the baseline. Chains share nothing but the
    // progress bar, so `jobs` of them train side by side. A seed's baseline is queued before its stages:
    // it trains the whole budget on the target, hardest, scenario, so it is the longer chain, and starting
    // the longer chains first leaves less of the run to one core at the end (the default A-SCL run, three
    // seeds, two cores: 14 min 54 s with the stages first, about a minute less this way).
    let mut chains = Vec::new();
    for &seed in &c.seeds {
        if c.baseline.is_some() {
            chains.push(Chain { seed, arm: Arm::Straight });
        }
        chains.push(Chain { seed, arm: Arm::Scl });
    }
    let best_response_budget = c.best_response_budget().map_or(0, |b| b.amount());
    // Hardening adds a best response and the hardening run itself to every chain.
    let harden_budget = c.harden.map_or(0, |h| h.amount().saturating_add(best_response_budget));
    let best_response_budget = best_response_budget.saturating_mul(u64::from(c.best_responses));
    let chain_total = |chain: &Chain| match chain.arm {
        Arm::Scl => c.stages.iter().fold(0u64, |t, s| t.saturating_add(s.budget.amount())),
        Arm::Straight => c.baseline.as_ref().map_or(0, |b| b.budget.amount()),
    };
    let total = chains.iter().fold(0u64, |t, ch| {
        t.saturating_add(chain_total(ch)).saturating_add(best_response_budget).saturating_add(harden_budget)
    });
    let bar = Progress::new(opts.progress, total, chains.len());
    let ctx = ChainCtx {
        r,
        opts,
        configs: &configs,
        base_config: base_config.as_ref(),
        br_config: br_config.as_ref(),
        bar: &bar,
    };
    let next = std::sync::atomic::AtomicUsize::new(0);
    let failure: std::sync::Mutex<Option<anyhow::Error>> = std::sync::Mutex::new(None);
    std::thread::scope(|scope| {
        for _ in 0..opts.jobs.clamp(1, chains.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    let Some(chain) = chains.get(k) else { break };
                    if failure.lock().map_or(true, |f| f.is_some()) {
                        break;
                    }
                    if let Err(e) = ctx.run(k, chain) {
                        if let Ok(mut f) = failure.lock() {
                            f.get_or_insert(e);
                        }
                        break;
                    }
                }
            });
        }
    });
    if let Some(e) = failure.into_inner().ok().flatten() {
        bar.abandon();
        return Err(e);
    }
    bar.finish();
    crate::report::write(&opts.run_dir)
}

/// Which arm a [`Chain`] trains.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Arm {
    /// The curriculum's stages in order.
    Scl,
    /// The baseline: straight training on the target scenario.
    Straight,
}

/// One seed's arm: its runs in order, its hardening (`harden`), then the best responses against its final
/// policy.
#[derive(Debug, Clone, Copy)]
struct Chain {
    seed: u64,
    arm: Arm,
}

/// What every chain reads.
struct ChainCtx<'a> {
    r: &'a Resolved,
    opts: &'a Options,
    configs: &'a [Config],
    base_config: Option<&'a Config>,
    /// The best responses' trainer ([`super::Curriculum::best_response_stage`]).
    br_config: Option<&'a Config>,
    bar: &'a Progress,
}

impl ChainCtx<'_> {
    /// Runs (or resumes) chain number `slot`: its stages or its baseline, its hardening, then the best
    /// responses.
    fn run(&self, slot: usize, chain: &Chain) -> Result<()> {
        let (r, opts) = (self.r, self.opts);
        let c = &r.curriculum;
        let seed = chain.seed;
        let mut done_before = 0u64;
        let (final_name, what) = match chain.arm {
            Arm::Scl => {
                let mut previous: Option<PathBuf> = None;
                for (i, stage) in c.stages.iter().enumerate() {
                    let dir = schema::stage_dir(&opts.run_dir, seed, &stage.name);
                    let init = previous.as_ref().map(|p| InitFrom {
                        checkpoint: p.clone(),
                        agent_map: Some(transfer::agent_map(&r.transfer[i])),
                    });
                    let label = format!("seed {seed} · stage {}/{} {}", i + 1, c.stages.len(), stage.name);
                    let eval = i + 1 == c.stages.len();
                    let at = Progressed { slot, done_before };
                    let cfg = &self.configs[i];
                    let start = Start { init, roles: BTreeMap::new() };
                    let run = (dir.as_path(), stage_seed(seed, i), eval);
                    run_stage(r, opts, cfg, &r.scenarios[i], stage, run, start, self.bar, &label, at)?;
                    done_before = done_before.saturating_add(stage.budget.amount());
                    previous = Some(dir);
                }
                let Some(last) = c.stages.last() else { return Ok(()) };
                (last.name.clone(), "SCL")
            }
            Arm::Straight => {
                let (Some(b), Some(sc), Some(cfg)) = (&c.baseline, &r.baseline_scenario, self.base_config)
                else {
                    return Ok(());
                };
                let dir = schema::stage_dir(&opts.run_dir, seed, &b.name);
                let label = format!("seed {seed} · baseline (straight training)");
                let at = Progressed { slot, done_before };
                run_stage(r, opts, cfg, sc, b, (&dir, seed, true), Start::fresh(), self.bar, &label, at)?;
                done_before = done_before.saturating_add(b.budget.amount());
                (b.name.clone(), "straight")
            }
        };
        let target = &r.scenarios[r.scenarios.len() - 1];
        let final_name = match c.harden {
            Some(budget) => self.harden(slot, chain, &final_name, budget, what, &mut done_before)?,
            None => final_name,
        };
        // Exploitability: fresh opponents trained against the arm's frozen final policy, as many as the
        // file says, each from its own seed (the first from the seed itself).
        let (Some(budget), Some(cfg)) = (c.best_response_budget(), self.br_config) else {
            return Ok(());
        };
        let against = schema::stage_dir(&opts.run_dir, seed, &final_name);
        let br = BestResponse { config: cfg, scenario: target, budget, against: &against };
        for k in 0..c.best_responses {
            let label = match c.best_responses {
                1 => format!("seed {seed} · best response to {what}"),
                n => format!("seed {seed} · best response {}/{n} to {what}", k + 1),
            };
            let dir = schema::stage_dir(&opts.run_dir, seed, &schema::nth_best_response_name(&final_name, k));
            let br_seed = seed ^ u64::from(k).wrapping_mul(NTH_BEST_RESPONSE_SEED);
            best_response(r, opts, &br, br_seed, &dir, self.bar, &label, Progressed { slot, done_before })?;
            done_before = done_before.saturating_add(budget.amount());
        }
        Ok(())
    }

    /// One PSRO-style step for the arm whose final run is `arm` (`harden: Some(budget)`): a best
    /// response (the best responses' budget and trainer, its own seed) is trained against the arm's
    /// frozen final policy, then the arm trains on for `budget` with its own trainer on its own scenario
    /// (the target's, unless the baseline names another), every agent of the report team starting from the arm's final run (actor, critic,
    /// targets, optimiser state) and every other agent from that best response, so the arm's predators
    /// learn against the opponents that beat them while those go on learning too. Returns the hardening
    /// run's name, the arm's final policy from then on (evaluated as a stage is).
    fn harden(
        &self,
        slot: usize,
        chain: &Chain,
        arm: &str,
        budget: Budget,
        what: &str,
        done_before: &mut u64,
    ) -> Result<String> {
        let (r, opts) = (self.r, self.opts);
        let c = &r.curriculum;
        let seed = chain.seed;
        let (Some(br_budget), Some(br_cfg)) = (c.best_response_budget(), self.br_config) else {
            anyhow::bail!("hardening needs a best response, and this curriculum has no stages");
        };
        let (stage, scenario, cfg) = match chain.arm {
            Arm::Scl => (c.stages.last(), r.scenarios.last(), self.configs.last()),
            Arm::Straight => (c.baseline.as_ref(), r.baseline_scenario.as_ref(), self.base_config),
        };
        let (Some(stage), Some(scenario), Some(cfg)) = (stage, scenario, cfg) else {
            anyhow::bail!("{what}: no final run to harden");
        };
        let arm_dir = schema::stage_dir(&opts.run_dir, seed, arm);
        let br_dir = schema::stage_dir(&opts.run_dir, seed, &schema::harden_best_response_name(arm));
        let label = format!("seed {seed} · best response to {what}, for hardening");
        let br = BestResponse { config: br_cfg, scenario, budget: br_budget, against: &arm_dir };
        let at = Progressed { slot, done_before: *done_before };
        best_response(r, opts, &br, seed ^ HARDEN_SEED, &br_dir, self.bar, &label, at)?;
        *done_before = done_before.saturating_add(br_budget.amount());

        let name = schema::hardened_name(arm);
        let dir = schema::stage_dir(&opts.run_dir, seed, &name);
        let run = Stage { name: name.clone(), budget, until: None, until_span: None, ..stage.clone() };
        let roles = scenario
            .roles
            .iter()
            .filter(|role| role.team != r.team)
            .map(|role| (role.name.clone(), br_dir.clone()))
            .collect();
        let start = Start { init: Some(InitFrom { checkpoint: arm_dir, agent_map: None }), roles };
        let label = format!("seed {seed} · hardening {what} against its best response");
        let at = Progressed { slot, done_before: *done_before };
        run_stage(
            r,
            opts,
            cfg,
            scenario,
            &run,
            (&dir, seed ^ HARDEN_SEED, true),
            start,
            self.bar,
            &label,
            at,
        )?;
        *done_before = done_before.saturating_add(budget.amount());
        Ok(name)
    }
}

/// Times `k`, mixed into a seed for the `k`-th best response against an arm (0 for the first).
const NTH_BEST_RESPONSE_SEED: u64 = 0x9E37_79B9_7F4A_7C15;

/// Mixed into a seed for an arm's hardening runs (its best response and the run that trains on against
/// it), so that they differ from the exploitability check's best response.
const HARDEN_SEED: u64 = 0x4a2d_e9ed;

/// Where a run's weights start: `init` (a previous run, by agent map or id), then per role another
/// run's agents of the same ids ([`rl::TrainJob::init_roles`]).
#[derive(Debug, Clone)]
struct Start {
    init: Option<InitFrom>,
    roles: BTreeMap<String, PathBuf>,
}

impl Start {
    /// Fresh weights.
    fn fresh() -> Start {
        Start { init: None, roles: BTreeMap::new() }
    }
}

/// Trains (or resumes) one run of a chain, `(dir, seed, evaluate)`: in `dir` with `seed`, starting from
/// `start`, and with `evaluate` plays its final policy's evaluation rounds against its own opponents
/// and the scripted ones; marks it finished (`stage.json`).
#[allow(clippy::too_many_arguments)]
fn run_stage(
    r: &Resolved,
    opts: &Options,
    config: &Config,
    scenario: &Scenario,
    stage: &Stage,
    (dir, seed, evaluate): (&Path, u64, bool),
    start: Start,
    bar: &Progress,
    label: &str,
    at: Progressed,
) -> Result<()> {
    let init = start.init;
    if dir.join(STAGE_DONE).exists() {
        bar.done(at, stage.budget.amount());
        return Ok(());
    }
    let resume = dir.join(crate::run::CHECKPOINT).exists();
    let mut job = TrainJob::new(Some(scenario.clone()), opts.algo, stage.budget, seed, dir.to_path_buf());
    job.config = config.clone();
    job.slots = Some(r.layout.clone());
    job.init = if resume { None } else { init.clone() };
    job.init_roles = if resume { BTreeMap::new() } else { start.roles };
    job.resume = resume;
    job.device = opts.device;
    job.abort_after_steps = opts.abort_after_steps;
    job.log = opts.log.clone();
    job.stop = stage.until.map(|criterion| rl::stop::StopRule {
        criterion,
        role: r.curriculum.report.role.clone(),
        team: r.team.clone(),
    });
    let watch = bar.watch(dir, label, stage.budget, at);
    let summary = rl::train(&job).with_context(|| format!("{label}: training failed"));
    watch.stop();
    let summary = summary?;
    let reached = stage.budget.reached(summary.episodes, summary.env_steps);
    if !reached && summary.stopped_early.is_none() {
        anyhow::bail!(
            "{label}: stopped after {} episodes, {} env steps, before its budget of {}; resume with --resume",
            summary.episodes,
            summary.env_steps,
            stage.budget
        );
    }
    if evaluate {
        for against in [Opponents::Own, Opponents::Scripted] {
            write_eval(r, scenario, dir, seed, config.num_envs, opts.device, against, label)?;
        }
    }
    write_done(dir, &summary, init.and_then(|i| i.agent_map))
}

/// Whom a run's report team plays in its evaluation rounds, and the file that keeps those rounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Opponents {
    /// The run's own other roles: its co-trained opponents, or a best response's (`eval_rounds.jsonl`).
    Own,
    /// The simulator's scripted policies for every other team (`eval_scripted.jsonl`).
    Scripted,
}

impl Opponents {
    /// The file in the run directory that keeps these rounds.
    fn file(self) -> &'static str {
        match self {
            Opponents::Own => schema::EVAL_ROUNDS,
            Opponents::Scripted => schema::EVAL_SCRIPTED,
        }
    }

    /// Where the other teams' actions come from, for run directory `dir`.
    fn source(self, dir: &Path) -> rl::eval::Source {
        match self {
            Opponents::Own => rl::eval::Source::Run(dir.to_path_buf()),
            Opponents::Scripted => rl::eval::Source::Scripted,
        }
    }
}

/// Plays a run's evaluation rounds against `against` ([`evaluate_stage`]) and keeps them, atomically, in
/// the run directory's file for them ([`Opponents::file`]).
#[allow(clippy::too_many_arguments)]
fn write_eval(
    r: &Resolved,
    scenario: &Scenario,
    dir: &Path,
    seed: u64,
    num_envs: usize,
    device: tch::Device,
    against: Opponents,
    label: &str,
) -> Result<()> {
    let records = evaluate_stage(r, scenario, dir, seed, num_envs, device, against).with_context(|| {
        let what = match against {
            Opponents::Own => "evaluation",
            Opponents::Scripted => "evaluation against the scripted opponents",
        };
        format!("{label}: {what} failed")
    })?;
    let text: String =
        records.iter().map(|e| serde_json::to_string(e).map(|s| s + "\n")).collect::<Result<_, _>>()?;
    crate::run::write_atomic(&dir.join(against.file()), text.as_bytes())
}

/// Marks a run finished: its `stage.json` from the training summary and the agent map it started from.
fn write_done(dir: &Path, summary: &rl::TrainSummary, agent_map: Option<Vec<Option<usize>>>) -> Result<()> {
    let done = StageDone {
        episodes: summary.episodes,
        env_steps: summary.env_steps,
        wall_s: summary.wall_s,
        agent_map,
        advanced_early: summary.stopped_early,
    };
    crate::run::write_atomic(&dir.join(STAGE_DONE), serde_json::to_string_pretty(&done)?.as_bytes())
}

/// What a best-response run trains against.
struct BestResponse<'a> {
    config: &'a Config,
    scenario: &'a Scenario,
    budget: Budget,
    /// The arm's final run directory, whose report-team roles play frozen.
    against: &'a Path,
}

/// Trains fresh opponents (every role outside the report role's team, from new weights) against the
/// frozen final policy of one arm for the curriculum's `best_response` budget (else the target stage's),
/// then plays the evaluation rounds between the two: the report team's win rate against a best response,
/// beside its co-trained one. A high win rate that collapses here was beating its training partners, not
/// the game.
#[allow(clippy::too_many_arguments)]
fn best_response(
    r: &Resolved,
    opts: &Options,
    br: &BestResponse<'_>,
    seed: u64,
    dir: &Path,
    bar: &Progress,
    label: &str,
    at: Progressed,
) -> Result<()> {
    if dir.join(STAGE_DONE).exists() {
        bar.done(at, br.budget.amount());
        return Ok(());
    }
    let seed = seed ^ BEST_RESPONSE_SEED;
    let resume = dir.join(crate::run::CHECKPOINT).exists();
    let mut job = TrainJob::new(Some(br.scenario.clone()), opts.algo, br.budget, seed, dir.to_path_buf());
    job.config = br.config.clone();
    // The best response is the opponents' own: no team holds its weights at the end of it.
    job.config.finish_teams.clear();
    job.slots = Some(r.layout.clone());
    job.resume = resume;
    job.device = opts.device;
    job.abort_after_steps = opts.abort_after_steps;
    job.log = opts.log.clone();
    for role in br.scenario.roles.iter().filter(|role| role.team == r.team) {
        job.policies.insert(role.name.clone(), rl::RolePolicy::Frozen(br.against.to_path_buf()));
    }
    let watch = bar.watch(dir, label, br.budget, at);
    let summary = rl::train(&job).with_context(|| format!("{label}: training failed"));
    watch.stop();
    let summary = summary?;
    if !br.budget.reached(summary.episodes, summary.env_steps) {
        anyhow::bail!("{label}: stopped before its budget of {}; resume with --resume", br.budget);
    }
    write_eval(r, br.scenario, dir, seed, br.config.num_envs, opts.device, Opponents::Own, label)?;
    write_done(dir, &summary, None)
}

/// Mixed into a seed for its best-response runs (fresh opponents of their own).
const BEST_RESPONSE_SEED: u64 = 0xb357_4e5b;

/// The evaluation rounds of a stage's final policy (the trainer's evaluation, [`rl::eval::evaluate_team`]):
/// the report role's team acts through the stage's checkpoint without exploration, every other team as
/// `against` says (the same checkpoint, or the scripted policies); rounds are counted for the report
/// team, on the shared layout with `num_envs` environments. The environments are reset with
/// `seed ^ EVAL_SEED` so the rounds do not replay the starts of the stage's first training episodes; both
/// kinds of opponents meet the same starts.
fn evaluate_stage(
    r: &Resolved,
    scenario: &Scenario,
    dir: &Path,
    seed: u64,
    num_envs: usize,
    device: tch::Device,
    against: Opponents,
) -> Result<Vec<crate::run::EpisodeRecord>> {
    let mut env = crate::sim::SimEnv::new(scenario, Some(&r.layout), num_envs.max(1))?;
    let own = rl::eval::Source::Run(dir.to_path_buf());
    let others = against.source(dir);
    let rounds = u64::from(r.curriculum.eval_rounds);
    let rounds = rl::eval::Rounds::new(rounds, seed ^ EVAL_SEED, device);
    let report = rl::eval::evaluate_team(&mut env, &r.team, &own, &others, &rounds)?;
    Ok(report.records)
}

/// Mixed into a stage's seed for its evaluation environments.
const EVAL_SEED: u64 = 0x5eed_e7a1;

/// The curriculum's progress: one display over every run of every chain ([`crate::run::progress`]), its
/// position the finished episodes (or steps) so far summed over the chains, read from each running
/// stage's `metrics.jsonl`.
struct Progress {
    bar: crate::run::progress::Progress,
    /// Per chain: its finished budget so far.
    chains: Arc<Vec<std::sync::atomic::AtomicU64>>,
}

/// Where a run sits in the progress: its chain, and the budget its chain finished before it.
#[derive(Debug, Clone, Copy)]
struct Progressed {
    slot: usize,
    done_before: u64,
}

/// Polls one stage's metrics while it trains; stops on [`Watch::stop`].
struct Watch {
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl Watch {
    fn stop(mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

impl Progress {
    fn new(show: bool, total: u64, chains: usize) -> Progress {
        let bar = crate::run::progress::Progress::new(show, total, "budget units");
        let chains = Arc::new((0..chains).map(|_| std::sync::atomic::AtomicU64::new(0)).collect());
        Progress { bar, chains }
    }

    /// Sets chain `at.slot`'s progress to `at.done_before + amount`, and the display to the sum.
    fn set(
        bar: &crate::run::progress::Progress,
        chains: &[std::sync::atomic::AtomicU64],
        at: Progressed,
        amount: u64,
        msg: String,
    ) {
        if let Some(c) = chains.get(at.slot) {
            c.store(at.done_before.saturating_add(amount), Ordering::Relaxed);
        }
        bar.set(chains.iter().fold(0u64, |t, c| t.saturating_add(c.load(Ordering::Relaxed))), msg);
    }

    /// A run finished before (a resumed curriculum skips it).
    fn done(&self, at: Progressed, amount: u64) {
        Progress::set(&self.bar, &self.chains, at, amount, "skipping finished runs".into());
    }

    fn watch(&self, dir: &Path, label: &str, budget: Budget, at: Progressed) -> Watch {
        let stop = Arc::new(AtomicBool::new(false));
        let (bar, chains) = (self.bar.clone(), self.chains.clone());
        let (dir, label, flag) = (dir.to_path_buf(), label.to_string(), stop.clone());
        let handle = std::thread::spawn(move || {
            loop {
                // The trainer is appending: a half-written last line is expected here, so no warning.
                let last = crate::run::load_records(&dir.join(schema::METRICS))
                    .ok()
                    .and_then(|r| r.records.last().cloned());
                let msg = match &last {
                    Some(r) => {
                        let rets: Vec<String> =
                            r.returns.iter().map(|(k, v)| format!("{k} {v:.1}")).collect();
                        format!("{label} · episode {} ({}) {}", r.episode, r.outcome, rets.join(" "))
                    }
                    None => format!("{label} · starting"),
                };
                let (episode, steps) = last.map_or((0, 0), |r| (r.episode, r.env_steps));
                let amount = budget.progress(episode, steps).min(budget.amount());
                Progress::set(&bar, &chains, at, amount, msg);
                if flag.load(Ordering::Relaxed) {
                    break;
                }
                std::thread::sleep(Duration::from_millis(500));
            }
        });
        Watch { stop, handle: Some(handle) }
    }

    fn finish(&self) {
        self.bar.finish("curriculum finished");
    }

    fn abandon(&self) {
        self.bar.abandon("curriculum stopped");
    }
}
