//! Evaluation: rounds without exploration, wins/draws/losses with 95% Wilson score intervals, cross-play.
//!
//! A side played by a run ([`Source::Run`]) plays as that run trained: its trained or frozen roles through
//! the checkpoint's actors, the roles it trained against random or scripted opponents random or scripted
//! ([`super::JobRecordFile::acting`], the rule `mrs render` follows too). Results can be kept in the run
//! directory's `evals.json` ([`save`], [`read_saved`]) for the comparison report. `mrs eval` and a
//! curriculum's evaluation rounds both play them here ([`evaluate_team`]).

/// Default seed of evaluation environments (`mrs eval --seed`, the learning benchmark, sweeps). It differs
/// on purpose from the training seeds (`mrs train --seed`, default 0, and the small seeds of curricula and
/// sweeps), so that evaluation rounds are not replays of the episodes a run trained on.
pub const EVAL_SEED: u64 = 12_345;

/// 95% two-sided normal quantile.
pub const Z95: f64 = 1.959_963_984_540_054;

/// Wilson score interval for `k` successes in `n` trials at normal quantile `z`; `(0, 1)` when `n == 0`.
pub fn wilson(k: u64, n: u64, z: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

use super::policy::{AgentPolicy, fill_actions};
use super::trainer::{EpisodeAcc, episode_record};
use super::{Policy, TrainEnv};
use crate::diagnostic::UserError;
use crate::run::EpisodeRecord;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Where one side's actions come from in evaluation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// The actors of a run directory or checkpoint.
    Run(PathBuf),
    /// Uniform random actions.
    Random,
    /// The simulator's scripted policies.
    Scripted,
}

impl std::str::FromStr for Source {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s {
            "random" => Source::Random,
            "scripted" => Source::Scripted,
            path => Source::Run(PathBuf::from(path)),
        })
    }
}

impl std::fmt::Display for Source {
    /// `random`, `scripted`, or the run directory (also for a checkpoint file inside one).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Source::Run(path) => write!(f, "{}", crate::run::run_dir_of(path).display()),
            Source::Random => f.write_str("random"),
            Source::Scripted => f.write_str("scripted"),
        }
    }
}

/// A proportion with its 95% Wilson interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rate {
    pub count: u64,
    pub rate: f64,
    pub lo: f64,
    pub hi: f64,
}

impl Rate {
    /// `count` of `n` with its 95% Wilson interval (the one place rates and their intervals are computed).
    pub fn of(count: u64, n: u64) -> Rate {
        let (lo, hi) = wilson(count, n, Z95);
        Rate { count, rate: if n == 0 { 0.0 } else { count as f64 / n as f64 }, lo, hi }
    }
}

/// Result of `rounds` evaluation rounds, from the point of view of `team`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    pub team: String,
    pub rounds: u64,
    pub wins: Rate,
    pub draws: Rate,
    pub losses: Rate,
    /// Rounds per outcome name.
    pub outcomes: BTreeMap<String, u64>,
    /// The primary team's source and every other team's ([`Source`]'s display).
    pub predators: String,
    pub opponents: String,
    /// How each role acted: `actor of RUN_DIR`, `random` or `scripted`.
    pub roles: BTreeMap<String, String>,
    /// Seed of the evaluation environments.
    pub seed: u64,
    /// Every counted round as an episode record (in the order they finished; `wall_s` is 0: rounds are
    /// not timed), for files such as a curriculum stage's `eval_rounds.jsonl`.
    #[serde(skip)]
    pub records: Vec<EpisodeRecord>,
}

/// An [`EvalReport`] with the scenario it was played on: what `mrs eval --json` prints and `--save` keeps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SavedEval {
    pub scenario: String,
    #[serde(flatten)]
    pub report: EvalReport,
}

/// Keeps `eval` in `RUN_DIR/evals.json` (a JSON array, rewritten atomically), replacing an earlier result
/// of the same scenario, sides and seed.
pub fn save(run_dir: &Path, eval: &SavedEval) -> anyhow::Result<()> {
    let same = |e: &SavedEval| {
        (&e.scenario, &e.report.predators, &e.report.opponents, e.report.seed)
            == (&eval.scenario, &eval.report.predators, &eval.report.opponents, eval.report.seed)
    };
    let mut all = read_saved(run_dir)?;
    all.retain(|e| !same(e));
    all.push(eval.clone());
    crate::run::write_atomic(&run_dir.join(crate::run::EVALS), serde_json::to_string_pretty(&all)?.as_bytes())
}

/// The results kept in `RUN_DIR/evals.json`; none when there is no such file.
pub fn read_saved(run_dir: &Path) -> anyhow::Result<Vec<SavedEval>> {
    let path = run_dir.join(crate::run::EVALS);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(UserError::plain(format!("{}: cannot read ({e})", path.display())).into()),
    };
    serde_json::from_str(&text)
        .map_err(|e| crate::diagnostic::json_error(&path, &text, &e, "evaluation results").into())
}

impl std::fmt::Display for EvalReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "{} rounds, {} perspective (95% Wilson intervals):", self.rounds, self.team)?;
        for (name, r) in [("wins", &self.wins), ("draws", &self.draws), ("losses", &self.losses)] {
            writeln!(
                f,
                "  {name:<7} {:>6}  {:>5.1}%  [{:.1}%, {:.1}%]",
                r.count,
                r.rate * 100.0,
                r.lo * 100.0,
                r.hi * 100.0
            )?;
        }
        let outcomes: Vec<String> = self.outcomes.iter().map(|(k, v)| format!("{k} {v}")).collect();
        writeln!(f, "  outcomes: {}", outcomes.join(", "))?;
        let roles: Vec<String> = self.roles.iter().map(|(k, v)| format!("{k}: {v}")).collect();
        write!(f, "  played by: {}", roles.join("; "))
    }
}

/// The team whose wins are counted: `predators` when present, else the first agent's team.
pub fn primary_team(spec: &crate::env::EnvSpec) -> String {
    primary_of(spec.agents.iter().map(|a| a.team.as_str()))
}

/// [`primary_team`] among the teams of agents listed in slot order.
pub fn primary_of<'a>(mut teams: impl Iterator<Item = &'a str> + Clone) -> String {
    if teams.clone().any(|t| t == "predators") {
        "predators".into()
    } else {
        teams.next().unwrap_or_default().into()
    }
}

/// How many evaluation rounds to play and how: the rounds' seed, the device the actors run on, and where
/// the rounds are shown (`mrs eval`'s progress bar; none elsewhere).
#[derive(Clone, Copy)]
pub struct Rounds<'a> {
    pub count: u64,
    pub seed: u64,
    pub device: tch::Device,
    pub progress: Option<&'a crate::run::progress::Progress>,
}

impl<'a> Rounds<'a> {
    /// `count` rounds from `seed` on `device`, not shown.
    pub fn new(count: u64, seed: u64, device: tch::Device) -> Self {
        Rounds { count, seed, device, progress: None }
    }

    /// The same rounds, shown on `progress`.
    pub fn shown(self, progress: &'a crate::run::progress::Progress) -> Self {
        Rounds { progress: Some(progress), ..self }
    }
}

/// Plays `rounds` without exploration: the primary team's agents ([`primary_team`]) act from
/// `predators`, every other agent from `opponents` ([`evaluate_team`]).
pub fn evaluate_env(
    env: &mut dyn TrainEnv,
    predators: &Source,
    opponents: &Source,
    rounds: &Rounds,
) -> anyhow::Result<EvalReport> {
    let team = primary_team(env.spec());
    evaluate_team(env, &team, predators, opponents, rounds)
}

/// Plays `rounds` without exploration, counted from the point of view of `team`: its agents act from
/// `own`, every other agent from `others` (the same run directory for both loads it once).
/// Environment `b` plays its own fixed share of the rounds, so short outcomes are not over-counted.
pub fn evaluate_team(
    env: &mut dyn TrainEnv,
    team: &str,
    own: &Source,
    others: &Source,
    rounds: &Rounds,
) -> anyhow::Result<EvalReport> {
    let Rounds { count: rounds, seed, device, progress } = *rounds;
    let spec = env.spec().clone();
    let n = spec.agents.len();
    let team = team.to_string();
    let mut policies: Vec<(PathBuf, Policy)> = Vec::new();
    // A side is random, scripted, or a run's policy with its job record (how each role acts).
    let mut load = |src: &Source| -> anyhow::Result<Option<(usize, super::JobRecordFile)>> {
        let Source::Run(path) = src else { return Ok(None) };
        let job = super::read_job_record(&crate::run::run_dir_of(path))?;
        if let Some(k) = policies.iter().position(|(p, _)| p == path) {
            return Ok(Some((k, job)));
        }
        let p = Policy::load(path, device)?;
        let ids: Vec<&String> = spec.agents.iter().map(|s| &s.id).collect();
        if p.meta.agents.iter().collect::<Vec<_>>() != ids || p.meta.obs_dim != spec.obs_dim {
            return Err(UserError::plain(format!(
                "{}: its agents {:?} (obs {}) do not match this scenario's {:?} (obs {})",
                path.display(),
                p.meta.agents,
                p.meta.obs_dim,
                ids,
                spec.obs_dim
            ))
            .into());
        }
        policies.push((path.clone(), p));
        Ok(Some((policies.len() - 1, job)))
    };
    let sides = [(own, load(own)?), (others, load(others)?)];
    let mut roles = BTreeMap::new();
    let mut per_agent: Vec<AgentPolicy> = Vec::with_capacity(n);
    for s in &spec.agents {
        let (src, run) = &sides[usize::from(s.team != team)];
        let act = match run {
            Some((k, job)) => AgentPolicy::replaying(job.acting(&s.role), *k),
            None if **src == Source::Random => AgentPolicy::Random,
            None => AgentPolicy::Scripted,
        };
        let how = match act {
            AgentPolicy::Actor { .. } => format!("actor of {src}"),
            AgentPolicy::Random => "random".into(),
            AgentPolicy::Scripted => "scripted".into(),
        };
        roles.insert(s.role.clone(), how);
        per_agent.push(act);
    }

    let nets = |obs: &[f32]| policies.iter().map(|(_, p)| p.act(obs)).collect::<anyhow::Result<Vec<_>>>();
    let played = play_rounds(env, &team, &per_agent, nets, rounds, seed, false, progress)?;
    Ok(EvalReport {
        team,
        rounds,
        wins: Rate::of(played.wins, rounds),
        draws: Rate::of(played.draws, rounds),
        losses: Rate::of(played.losses, rounds),
        outcomes: played.outcomes,
        predators: own.to_string(),
        opponents: others.to_string(),
        roles,
        seed,
        records: played.records,
    })
}

/// Mixed into the seed of [`play_rounds`]' held-back prey's stream (`hold`), so it is not the rounds'.
const HOLD_STREAM: u64 = 0x686f_6c64_6261_636b;

/// What [`play_rounds`] counted, from its team's point of view.
pub(crate) struct Played {
    pub wins: u64,
    pub draws: u64,
    pub losses: u64,
    /// Rounds per outcome name.
    pub outcomes: BTreeMap<String, u64>,
    /// Every counted round, in the order they finished.
    pub records: Vec<EpisodeRecord>,
}

/// Plays `rounds` rounds without exploration and counts them for `team`: agent `i` acts by
/// `per_agent[i]`, actors from `nets(obs)` (one `[B][N][act_dim]` buffer per network source). Environment
/// `b` plays its own fixed share of the rounds, so short outcomes are not over-counted. The one loop
/// behind `mrs eval`, curriculum evaluations and the trainer's periodic greedy evaluation. With `hold`,
/// the scripted prey of every round holds back until a step drawn uniformly from `1..=horizon` per
/// round (from a stream of its own, so the rounds' other draws are as without it;
/// [`super::TrainEnv::scripted_actions_holding`]), as in `select_hold`'s rounds.
#[allow(clippy::too_many_arguments)]
pub(crate) fn play_rounds(
    env: &mut dyn TrainEnv,
    team: &str,
    per_agent: &[AgentPolicy],
    mut nets: impl FnMut(&[f32]) -> anyhow::Result<Vec<Vec<f32>>>,
    rounds: u64,
    seed: u64,
    hold: bool,
    progress: Option<&crate::run::progress::Progress>,
) -> anyhow::Result<Played> {
    use rand::Rng as _;
    let spec = env.spec().clone();
    let (nb, n, a) = (spec.num_envs, spec.agents.len(), spec.act_dim);
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(seed);
    let mut hold_rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(seed ^ HOLD_STREAM);
    let horizon = spec.horizon.max(1);
    let mut draw_hold = || if hold { hold_rng.random_range(1..=horizon) } else { 0 };
    let mut hold_steps: Vec<u32> = (0..nb).map(|_| draw_hold()).collect();
    let quota: Vec<u64> =
        (0..nb as u64).map(|b| rounds / nb as u64 + u64::from(b < rounds % nb as u64)).collect();
    let mut played = vec![0u64; nb];
    let (mut wins, mut draws, mut losses) = (0u64, 0u64, 0u64);
    let mut outcomes: BTreeMap<String, u64> = BTreeMap::new();
    let mut accs = vec![EpisodeAcc::new(n, spec.max_terms); nb];
    let mut records: Vec<EpisodeRecord> = Vec::new();
    let mut obs = env.reset(seed).to_vec();
    let mut mask = env.mask().to_vec();
    let mut actions = vec![0f32; nb * n * a];
    let mut scripted = vec![0f32; nb * n * a];
    let needs_script = per_agent.contains(&AgentPolicy::Scripted);
    let mut guard = 0u64;
    while played.iter().zip(&quota).any(|(p, q)| p < q) {
        let net_actions = nets(&obs)?;
        if needs_script {
            // Without `hold` every step is 0: no prey holds back.
            env.scripted_actions_holding(&hold_steps, &mut scripted)?;
        }
        let nets: Vec<&[f32]> = net_actions.iter().map(Vec::as_slice).collect();
        fill_actions(per_agent, &nets, &scripted, &mask, a, None, &mut rng, &mut actions);
        let step = env.step(&actions);
        for b in 0..nb {
            accs[b].add(b, step.rewards, step.term_rewards, step.mask);
            if !(step.terminated[b] || step.truncated[b]) {
                continue;
            }
            let acc = std::mem::replace(&mut accs[b], EpisodeAcc::new(n, spec.max_terms));
            hold_steps[b] = draw_hold();
            if played[b] < quota[b] {
                played[b] += 1;
                let steps = (guard + 1) * nb as u64;
                let record =
                    episode_record(&spec, &acc, step.outcome[b], records.len() as u64 + 1, steps, 0.0);
                *outcomes.entry(record.outcome.clone()).or_default() += 1;
                match &record.winner {
                    None => draws += 1,
                    Some(w) if *w == team => wins += 1,
                    Some(_) => losses += 1,
                }
                records.push(record);
                if let Some(p) = progress {
                    p.set(
                        records.len() as u64,
                        format!("{team} wins {wins}, draws {draws}, losses {losses}"),
                    );
                }
            }
        }
        obs = step.obs.to_vec();
        mask = env.mask().to_vec();
        guard += 1;
        anyhow::ensure!(
            guard <= (rounds + 1) * (u64::from(spec.horizon) + 1) + 10,
            "evaluation did not finish: episodes never end"
        );
    }
    Ok(Played { wins, draws, losses, outcomes, records })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `hold`: against random predators in scenario 1 the scripted prey heads straight for the protected
    /// band and breaks in (37 of these 40 rounds, 3 timeouts); held back until a step drawn from 1..=100
    /// per round it first drifts away from its nearest predator, so the rounds whose draw comes late run
    /// out the clock (16 of 40). The same seed gives the same rounds, and `hold: false` is the plain loop
    /// (the held-back prey's draws come from a stream of their own).
    #[test]
    fn a_held_back_scripted_prey_runs_out_the_clock_where_the_plain_one_breaks_in() {
        use crate::env::VecEnv as _;
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/scenario1.ron");
        let scenario = crate::scenario::load(&path).expect("scenario 1 loads");
        let mut env = crate::sim::SimEnv::new(&scenario, None, 8).expect("sim builds");
        let spec = env.spec().clone();
        let per_agent: Vec<AgentPolicy> = spec
            .agents
            .iter()
            .map(|s| if s.team == "predators" { AgentPolicy::Random } else { AgentPolicy::Scripted })
            .collect();
        let mut play = |hold: bool| {
            let p =
                play_rounds(&mut env, "predators", &per_agent, |_| Ok(vec![]), 40, 7, hold, None).unwrap();
            (
                p.outcomes.get("intrusion").copied().unwrap_or(0),
                p.outcomes.get("timeout").copied().unwrap_or(0),
            )
        };
        let (plain, held) = (play(false), play(true));
        assert!(plain.0 >= 35, "the plain scripted prey breaks in: {plain:?}");
        assert!(
            held.1 >= plain.1 + 10,
            "a prey held back until a late step runs out the clock: {held:?} vs {plain:?}"
        );
        assert_eq!(play(true), held, "the same seed plays the same held-back rounds");
        assert_eq!(play(false), plain);
    }

    /// Reference values computed independently (Python, double precision) from the Wilson score formula;
    /// 0/10 → upper 0.2775 is the textbook "rule of three"-style example.
    #[test]
    fn wilson_known_values() {
        let close = |x: (f64, f64), y: (f64, f64)| (x.0 - y.0).abs() < 1e-4 && (x.1 - y.1).abs() < 1e-4;
        assert!(close(wilson(5, 10, Z95), (0.236_593, 0.763_407)), "{:?}", wilson(5, 10, Z95));
        assert!(close(wilson(0, 10, Z95), (0.0, 0.277_533)), "{:?}", wilson(0, 10, Z95));
        assert!(close(wilson(10, 10, Z95), (0.722_467, 1.0)), "{:?}", wilson(10, 10, Z95));
        assert!(close(wilson(81, 263, Z95), (0.255_289, 0.366_210)), "{:?}", wilson(81, 263, Z95));
        assert_eq!(wilson(0, 0, Z95), (0.0, 1.0));
    }
}
