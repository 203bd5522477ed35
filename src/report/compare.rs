//! Comparison of plain training runs (`mrs report --compare`): the Fig. 8 equivalent (return per role
//! over env steps, one curve per algorithm over seeds) and the Fig. 7 table (win rates of self-play and
//! cross-play, from the evaluations `mrs eval --save` kept in the run directories), pooled over rounds
//! and seed by seed: each seed's win rate once, with Student's t intervals over seeds, and with two
//! groups the paired seed-by-seed differences of the pairings ([`paired_differences`]).
//!
//! Runs are grouped by algorithm (from `job.json`); runs that differ in scenario, role policies or initial
//! weights go to different groups. A group's runs are its seeds. Everything comes from the run
//! directories' files alone: `job.json`, `metrics.jsonl` (read by [`crate::run::read_metrics`]),
//! `scenario.json` (role order and teams) and `evals.json`.

use super::stats::{self, Band, SeedSpread};
use super::{Ordering, SeedLevel, Sides, mean_sd, rate_cell, returns, wall_seconds};
use crate::diagnostic::UserError;
use crate::rl::eval::SavedEval;
use crate::rl::{Algo, JobRecordFile, RolePolicy};
use crate::run::EpisodeRecord;
use anyhow::Result;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// File name of the comparison report.
pub const COMPARE: &str = "compare.md";
/// Grid points of each curve.
const GRID: usize = 200;
/// How deep below a directory given to [`find_runs`] run directories are looked for.
const SEARCH_DEPTH: usize = 3;

/// One training run directory, read.
#[derive(Debug, Clone)]
pub struct CompareRun {
    pub dir: PathBuf,
    /// The directory's name (`<scenario>__<algo>__<seed>__<time>`): how saved evaluations name the run.
    pub name: String,
    pub job: JobRecordFile,
    pub records: Vec<EpisodeRecord>,
    pub evals: Vec<SavedEval>,
    /// `(role, team)` in the scenario's order, from `scenario.json` (empty without one).
    pub roles: Vec<(String, String)>,
}

/// The runs of one algorithm (one scenario, one set of role policies) over seeds, by seed.
#[derive(Debug, Clone)]
pub struct Group {
    /// `MADDPG`, `DDPG`, with the scenario and the role policies added where runs differ in them.
    pub label: String,
    pub runs: Vec<CompareRun>,
}

/// One role's panel of the figure.
#[derive(Debug, Clone)]
pub struct RolePanel {
    pub role: String,
    pub team: String,
    /// Per group, in group order: its band of smoothed returns over env steps (`None`: no episodes).
    pub bands: Vec<Option<Band>>,
}

/// Everything the report shows.
#[derive(Debug, Clone)]
pub struct Comparison {
    pub groups: Vec<Group>,
    /// Smoothing window in episodes.
    pub window: usize,
    pub panels: Vec<RolePanel>,
}

/// Win rates pooled over the evaluations of one pairing.
#[derive(Debug, Clone, PartialEq)]
pub struct Pairing {
    pub scenario: String,
    pub team: String,
    /// Group labels (or `random`, `scripted`, a run not compared) of the two sides.
    pub predators: String,
    pub opponents: String,
    pub rounds: u64,
    pub wins: u64,
    pub draws: u64,
    pub losses: u64,
    /// Per seed, its `(wins, rounds)` over the pairing's evaluations. A seed is the training seed of the
    /// predators' run, or of the opponents' where the predators are not a compared run (random, scripted,
    /// a run not given), or else of the run directory keeping the evaluation.
    pub seeds: BTreeMap<u64, (u64, u64)>,
}

impl Pairing {
    /// Each seed's win rate (a fraction), in seed order; seeds without rounds left out.
    pub fn seed_rates(&self) -> Vec<(u64, f64)> {
        self.seeds
            .iter()
            .filter(|(_, (_, n))| *n > 0)
            .map(|(&s, &(w, n))| (s, crate::rl::eval::Rate::of(w, n).rate))
            .collect()
    }

    /// The seeds' win rates' mean, sd and 95% t interval of the mean (cut to 0..1); `None` for fewer
    /// than two seeds.
    pub fn seed_spread(&self) -> Option<SeedSpread> {
        super::rate_spread(&self.seed_rates().iter().map(|&(_, r)| r).collect::<Vec<f64>>())
    }
}

/// A seed-level comparison of two pairings of the Fig. 7 table on one scenario and team: the first's win
/// rate minus the second's, seed by seed on the seeds both played.
#[derive(Debug, Clone)]
pub struct PairedDifference {
    /// What is compared: `self-play`, `cross-play`, or `against DDPG's opponents` (the predators of
    /// the two groups against the same opponents).
    pub kind: String,
    pub scenario: String,
    pub team: String,
    /// The `(predators, opponents)` group labels of the first and the second pairing.
    pub first: (String, String),
    pub second: (String, String),
    /// Whether the first and the second pairing were evaluated (at least one was).
    pub evaluated: [bool; 2],
    /// The ordering by the two pairings' pooled 95% Wilson intervals ([`Ordering::of`]; `NoRounds`
    /// where one was not evaluated).
    pub pooled: Ordering,
    /// The comparison over the seeds both pairings played (`None`: one of them was not evaluated).
    pub level: Option<SeedLevel>,
}

/// The run directories `paths` name: each path is a run directory (it holds `job.json`) or a directory
/// with run directories below it (up to three levels down). Sorted, without repeats.
pub fn find_runs(paths: &[PathBuf]) -> Result<Vec<PathBuf>> {
    fn walk(dir: &Path, depth: usize, out: &mut Vec<PathBuf>) {
        if dir.join(crate::run::JOB).is_file() {
            out.push(dir.to_path_buf());
        } else if depth > 0
            && let Ok(entries) = std::fs::read_dir(dir)
        {
            let mut subs: Vec<PathBuf> = entries.flatten().map(|e| e.path()).filter(|p| p.is_dir()).collect();
            subs.sort();
            for s in subs {
                walk(&s, depth - 1, out);
            }
        }
    }
    let mut out = Vec::new();
    for p in paths {
        if !p.is_dir() {
            return Err(UserError::plain(format!("{}: not a directory", p.display())).into());
        }
        let before = out.len();
        walk(p, SEARCH_DEPTH, &mut out);
        if out.len() == before {
            return Err(UserError::plain(format!(
                "{}: no run directory (one holding {}) in it or up to {SEARCH_DEPTH} levels below",
                p.display(),
                crate::run::JOB
            ))
            .into());
        }
    }
    let mut seen = std::collections::BTreeSet::new();
    out.retain(|d| seen.insert(d.canonicalize().unwrap_or_else(|_| d.clone())));
    Ok(out)
}

/// The roles of `scenario.json`, if there is one.
fn scenario_roles(dir: &Path) -> Result<Vec<(String, String)>> {
    #[derive(Deserialize)]
    struct Roles {
        roles: Vec<Role>,
    }
    #[derive(Deserialize)]
    struct Role {
        name: String,
        team: String,
    }
    let path = dir.join(crate::run::SCENARIO);
    let Ok(text) = std::fs::read_to_string(&path) else { return Ok(Vec::new()) };
    let roles: Roles = serde_json::from_str(&text)
        .map_err(|e| crate::diagnostic::json_error(&path, &text, &e, "resolved scenario"))?;
    Ok(roles.roles.into_iter().map(|r| (r.name, r.team)).collect())
}

/// Reads one run directory.
pub fn read_run(dir: &Path) -> Result<CompareRun> {
    let name =
        dir.file_name().map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().into_owned());
    Ok(CompareRun {
        dir: dir.to_path_buf(),
        name,
        job: crate::rl::read_job_record(dir)?,
        records: crate::run::read_metrics(dir)?,
        evals: crate::rl::eval::read_saved(dir)?,
        roles: scenario_roles(dir)?,
    })
}

/// How the run's roles that it did not train acted (`prey scripted, jammer random`); empty when all
/// were trained; `initialised` when it started from another run's weights.
pub fn policies_summary(job: &JobRecordFile) -> String {
    let mut parts: Vec<String> = job
        .policies
        .iter()
        .filter_map(|(role, p)| match p {
            RolePolicy::Trained => None,
            RolePolicy::Random => Some(format!("{role} random")),
            RolePolicy::Scripted => Some(format!("{role} scripted")),
            RolePolicy::Frozen(from) => {
                Some(format!("{role} frozen from {}", file_name(&from.to_string_lossy())))
            }
        })
        .collect();
    if job.init.is_some() {
        parts.push("initialised".into());
    }
    parts.join(", ")
}

/// The last path component of a saved source name (`random` and `scripted` stay as they are).
fn file_name(source: &str) -> String {
    Path::new(source).file_name().map_or_else(|| source.to_string(), |n| n.to_string_lossy().into_owned())
}

/// Groups runs by algorithm, scenario and role policies; MADDPG before DDPG, runs by seed.
pub fn group(runs: Vec<CompareRun>) -> Vec<Group> {
    let key = |r: &CompareRun| (r.job.algo == Algo::Ddpg, r.job.scenario.clone(), policies_summary(&r.job));
    let scenarios: std::collections::BTreeSet<&str> = runs.iter().map(|r| r.job.scenario.as_str()).collect();
    let several_scenarios = scenarios.len() > 1;
    let mut by_key: BTreeMap<(bool, String, String), Vec<CompareRun>> = BTreeMap::new();
    for r in runs {
        by_key.entry(key(&r)).or_default().push(r);
    }
    by_key
        .into_iter()
        .map(|((_, scenario, policies), mut runs)| {
            runs.sort_by(|a, b| (a.job.seed, &a.name).cmp(&(b.job.seed, &b.name)));
            let mut label = runs[0].job.algo.name().to_uppercase();
            if several_scenarios {
                label = format!("{label} · {scenario}");
            }
            if !policies.is_empty() {
                label = format!("{label} ({policies})");
            }
            Group { label, runs }
        })
        .collect()
}

/// Roles over all runs with their teams: the scenarios' order first, then any role only the metrics name.
fn roles(groups: &[Group]) -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = Vec::new();
    let runs = || groups.iter().flat_map(|g| &g.runs);
    for (role, team) in runs().flat_map(|r| &r.roles) {
        if !out.iter().any(|(r, _)| r == role) {
            out.push((role.clone(), team.clone()));
        }
    }
    let recorded: std::collections::BTreeSet<&String> =
        runs().flat_map(|r| r.records.iter().flat_map(|e| e.returns.keys())).collect();
    for role in recorded {
        if !out.iter().any(|(r, _)| r == role) {
            out.push((role.clone(), String::new()));
        }
    }
    out
}

/// A run's smoothed return of `role` per finished episode, against the env steps at that episode.
fn smoothed_curve(run: &CompareRun, role: &str, window: usize) -> (Vec<f64>, Vec<f64>) {
    let steps = run.records.iter().map(|r| r.env_steps as f64).collect();
    (steps, stats::moving_average(&returns(&run.records, role), window))
}

/// Reads, groups and smooths the runs in `dirs`.
pub fn compare(dirs: &[PathBuf], window: usize) -> Result<Comparison> {
    let runs = dirs.iter().map(|d| read_run(d)).collect::<Result<Vec<_>>>()?;
    let groups = group(runs);
    let panels = roles(&groups)
        .into_iter()
        .map(|(role, team)| {
            let bands = groups
                .iter()
                .map(|g| {
                    let curves: Vec<(Vec<f64>, Vec<f64>)> = g
                        .runs
                        .iter()
                        .filter(|r| r.records.first().is_some_and(|e| e.returns.contains_key(&role)))
                        .map(|r| smoothed_curve(r, &role, window))
                        .collect();
                    let slices: Vec<(&[f64], &[f64])> =
                        curves.iter().map(|(x, y)| (x.as_slice(), y.as_slice())).collect();
                    stats::band(&slices, GRID)
                })
                .collect();
            RolePanel { role, team, bands }
        })
        .collect();
    Ok(Comparison { groups, window, panels })
}

/// A run's final smoothed return of `role` (mean of its last `window` episodes).
pub fn final_return(run: &CompareRun, role: &str, window: usize) -> Option<f64> {
    stats::last_window_mean(&returns(&run.records, role), window)
}

/// Whether `eval` is the run playing itself (both sides the run, as it trained, on its own scenario).
fn is_self_play(run: &CompareRun, eval: &SavedEval) -> bool {
    eval.scenario == run.job.scenario
        && file_name(&eval.report.predators) == run.name
        && file_name(&eval.report.opponents) == run.name
}

/// Self-play wins and rounds of a run, over its saved evaluations.
fn self_play(run: &CompareRun) -> (u64, u64) {
    run.evals
        .iter()
        .filter(|e| is_self_play(run, e))
        .fold((0, 0), |(w, n), e| (w + e.report.wins.count, n + e.report.rounds))
}

/// Every saved evaluation of the compared runs (each once, whichever run directory keeps it), pooled by
/// scenario and the sides' group labels; in group order.
pub fn pairings(c: &Comparison) -> Vec<Pairing> {
    // A side's (group index, label), and its run's training seed where it is a compared run.
    let side_of = |source: &str| {
        let name = file_name(source);
        let run = c
            .groups
            .iter()
            .enumerate()
            .find_map(|(g, group)| group.runs.iter().find(|r| r.name == name).map(|r| (g, r.job.seed)));
        match run {
            Some((g, seed)) => ((g, c.groups[g].label.clone()), Some(seed)),
            None => ((c.groups.len(), name), None),
        }
    };
    let mut seen = std::collections::BTreeSet::new();
    // Keyed by scenario, each side's (group index, label) and team: sorted in group order.
    type Side = (usize, String);
    let mut pooled: BTreeMap<(String, Side, Side, String), Pairing> = BTreeMap::new();
    for (keeper, e) in c.groups.iter().flat_map(|g| &g.runs).flat_map(|r| r.evals.iter().map(move |e| (r, e)))
    {
        let r = &e.report;
        let id = (e.scenario.clone(), file_name(&r.predators), file_name(&r.opponents), r.seed, r.rounds);
        if !seen.insert(id) {
            continue;
        }
        let ((p, p_seed), (o, o_seed)) = (side_of(&r.predators), side_of(&r.opponents));
        let seed = p_seed.or(o_seed).unwrap_or(keeper.job.seed);
        let entry =
            pooled.entry((e.scenario.clone(), p.clone(), o.clone(), r.team.clone())).or_insert(Pairing {
                scenario: e.scenario.clone(),
                team: r.team.clone(),
                predators: p.1,
                opponents: o.1,
                rounds: 0,
                wins: 0,
                draws: 0,
                losses: 0,
                seeds: BTreeMap::new(),
            });
        entry.rounds += r.rounds;
        entry.wins += r.wins.count;
        entry.draws += r.draws.count;
        entry.losses += r.losses.count;
        let per_seed = entry.seeds.entry(seed).or_default();
        per_seed.0 += r.wins.count;
        per_seed.1 += r.rounds;
    }
    pooled.into_values().collect()
}

/// With exactly two groups A and B (`None` otherwise), per scenario and team of `pairs`: self-play
/// (A vs A − B vs B), cross-play (A vs B − B vs A), and each group's predators against the same
/// opponents (A vs A − B vs A, A vs B − B vs B), seed by seed; a comparison neither of whose pairings
/// was evaluated is left out.
pub fn paired_differences(c: &Comparison, pairs: &[Pairing]) -> Option<Vec<PairedDifference>> {
    let [a, b] = c.groups.as_slice() else { return None };
    let (a, b) = (a.label.as_str(), b.label.as_str());
    let mut places: Vec<(&str, &str)> = Vec::new();
    for p in pairs {
        if !places.contains(&(p.scenario.as_str(), p.team.as_str())) {
            places.push((p.scenario.as_str(), p.team.as_str()));
        }
    }
    let kinds = [
        ("self-play".to_string(), (a, a), (b, b)),
        ("cross-play".to_string(), (a, b), (b, a)),
        (format!("against {a}'s opponents"), (a, a), (b, a)),
        (format!("against {b}'s opponents"), (a, b), (b, b)),
    ];
    let mut out = Vec::new();
    for (scenario, team) in places {
        let find = |(predators, opponents): (&str, &str)| {
            pairs.iter().find(|p| {
                (p.scenario.as_str(), p.team.as_str(), p.predators.as_str(), p.opponents.as_str())
                    == (scenario, team, predators, opponents)
            })
        };
        for (kind, first, second) in &kinds {
            let (x, y) = (find(*first), find(*second));
            if x.is_none() && y.is_none() {
                continue;
            }
            let pooled = |p: Option<&Pairing>| p.map_or((0, 0), |p| (p.wins, p.rounds));
            let level = x.zip(y).map(|(x, y)| {
                let second: BTreeMap<u64, f64> = y.seed_rates().into_iter().collect();
                let paired: Vec<(f64, f64)> = x
                    .seed_rates()
                    .into_iter()
                    .filter_map(|(seed, rate)| second.get(&seed).map(|&other| (rate, other)))
                    .collect();
                SeedLevel::of_rates(&paired)
            });
            out.push(PairedDifference {
                kind: kind.clone(),
                scenario: scenario.to_string(),
                team: team.to_string(),
                first: (first.0.to_string(), first.1.to_string()),
                second: (second.0.to_string(), second.1.to_string()),
                evaluated: [x.is_some(), y.is_some()],
                pooled: Ordering::of(pooled(x), pooled(y)),
                level,
            });
        }
    }
    Some(out)
}

/// The Fig. 7 table's seed-level cell: the seeds' mean win rate ± sd with the 95% t interval, in %.
fn seed_cell(p: &Pairing) -> String {
    let rates = p.seed_rates();
    match (p.seed_spread(), rates.as_slice()) {
        (Some(s), _) => format!(
            "{:.1}% ± {:.1} [{:.1}, {:.1}] over {} seeds",
            100.0 * s.mean,
            100.0 * s.sd,
            100.0 * s.lo,
            100.0 * s.hi,
            s.seeds
        ),
        (None, [(_, r)]) => format!("{:.1}% (1 seed: no interval)", 100.0 * r),
        (None, _) => "– (no seed with rounds)".to_string(),
    }
}

/// One [`PairedDifference`] as a list item of `compare.md`: the pooled ordering, then the same seed by
/// seed ([`SeedLevel::sentence_with`]).
fn difference_item(d: &PairedDifference) -> String {
    let first = format!("{} vs {}", d.first.0, d.first.1);
    let second = format!("{} vs {}", d.second.0, d.second.1);
    let head =
        format!("- {} on {} ({} team's wins): {first} − {second}", capitalised(&d.kind), d.scenario, d.team);
    let Some(level) = &d.level else {
        let missing = if d.evaluated[0] { &second } else { &first };
        return format!("{head}: no {missing} evaluation saved, no paired comparison.");
    };
    let pooled = match d.pooled {
        Ordering::SclAbove => format!("the pooled rounds' 95% Wilson intervals are separated, {first} above"),
        Ordering::StraightAbove => {
            format!("the pooled rounds' 95% Wilson intervals are separated, {second} above")
        }
        Ordering::Overlapping => "the pooled rounds' 95% Wilson intervals overlap".to_string(),
        Ordering::NoRounds | Ordering::FewSeeds => "a pairing played no rounds".to_string(),
    };
    let sides = Sides {
        difference: "the difference",
        first_above: &format!("{first} is above"),
        second_above: &format!("{second} is above"),
        arms: "pairings",
    };
    format!("{head}. Pooled: {pooled}. {}", level.sentence_with(sides))
}

/// `s` with its first letter upper-case.
fn capitalised(s: &str) -> String {
    let mut chars = s.chars();
    chars.next().map_or_else(String::new, |c| c.to_uppercase().chain(chars).collect())
}

fn budget(b: crate::rl::Budget) -> String {
    match b {
        crate::rl::Budget::Steps(n) => format!("{n} env steps"),
        crate::rl::Budget::Episodes(n) => format!("{n} episodes"),
    }
}

/// `compare.md`: the summary per group, the win-rate table, every run, the plot links and `notes`.
pub fn markdown(c: &Comparison, plots: &[String], notes: &[String]) -> String {
    let w = c.window;
    let runs = || c.groups.iter().flat_map(|g| &g.runs);
    let labels: Vec<&str> = c.groups.iter().map(|g| g.label.as_str()).collect();
    let scenarios: std::collections::BTreeSet<&str> = runs().map(|r| r.job.scenario.as_str()).collect();
    let team = runs().flat_map(|r| &r.evals).map(|e| e.report.team.clone()).next();
    let mut out = String::new();
    let _ = writeln!(out, "# Training runs compared: {}\n", labels.join(" vs "));
    let _ = writeln!(
        out,
        "{} run(s) on {}. Returns are each role's undiscounted episode return (mean over the role's agents), \
         smoothed over the last {w} episodes. In the plot, a group's line is the mean over its seeds on a common \
         env-step grid (each seed's smoothed return at the last episode it finished by that step), the shaded \
         band the min–max over seeds; a curve spans the env steps every seed of its group reached. Env steps and \
         wall seconds are those at a run's last finished episode.\n",
        runs().count(),
        scenarios.iter().map(|s| format!("`{s}`")).collect::<Vec<_>>().join(", ")
    );
    let role_names: Vec<&str> = c.panels.iter().map(|p| p.role.as_str()).collect();
    let win_head = format!("{} win rate, self-play [95% Wilson]", team.as_deref().unwrap_or("primary team"));
    let _ = writeln!(out, "## Summary (mean ± sd over seeds)\n");
    let head: Vec<String> = ["algorithm", "seeds", "episodes", "env steps", "wall s"]
        .iter()
        .map(|s| s.to_string())
        .chain(role_names.iter().map(|r| format!("{r} return, last {w} ep.")))
        .chain([win_head.clone()])
        .collect();
    let _ = writeln!(out, "| {} |\n|{}", head.join(" | "), "---|".repeat(head.len()));
    for g in &c.groups {
        let col = |f: &dyn Fn(&CompareRun) -> Option<f64>| g.runs.iter().filter_map(f).collect::<Vec<f64>>();
        let mut row = vec![
            g.label.clone(),
            g.runs.iter().map(|r| r.job.seed.to_string()).collect::<Vec<_>>().join(", "),
            mean_sd(&col(&|r| Some(r.records.len() as f64)), 0),
            mean_sd(&col(&|r| r.records.last().map(|e| e.env_steps as f64)), 0),
            mean_sd(&col(&|r| Some(wall_seconds(&r.records))), 1),
        ];
        row.extend(role_names.iter().map(|role| mean_sd(&col(&|r| final_return(r, role, w)), 2)));
        let (wins, rounds) = g.runs.iter().map(self_play).fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
        row.push(rate_cell(wins, rounds));
        let _ = writeln!(out, "| {} |", row.join(" | "));
    }

    let pairs = pairings(c);
    let _ =
        writeln!(out, "\n## Win rates (Fig. 7): evaluation rounds without exploration, pooled over seeds\n");
    if pairs.is_empty() {
        let _ = writeln!(
            out,
            "No saved evaluations: `mrs eval RUN_DIR --save` (self-play) or `mrs eval RUN_DIR --predators RUN_A \
             --opponents RUN_B --save` (cross-play) keeps one in the run directory's `evals.json`."
        );
    } else {
        let _ = writeln!(
            out,
            "| scenario | predators | opponents | rounds | wins [95% Wilson] | draws | losses |\n|---|---|---|---|---|---|---|"
        );
        for p in &pairs {
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {} | {} | {} |",
                p.scenario,
                p.predators,
                p.opponents,
                p.rounds,
                rate_cell(p.wins, p.rounds),
                rate_cell(p.draws, p.rounds),
                rate_cell(p.losses, p.rounds)
            );
        }
        let _ = writeln!(
            out,
            "\nWins, draws and losses are the {} team's. A side played by a run plays as it trained: roles it \
             trained against scripted or random opponents keep them.",
            pairs
                .iter()
                .map(|p| p.team.as_str())
                .collect::<std::collections::BTreeSet<_>>()
                .into_iter()
                .collect::<Vec<_>>()
                .join(", ")
        );
        seed_level_section(&mut out, c, &pairs);
    }

    let _ = writeln!(out, "\n## Runs\n");
    let _ = writeln!(
        out,
        "| run | algorithm | seed | budget | not trained | episodes | env steps | wall s | final return per role (last {w} ep.) | self-play wins |\n|---|---|---|---|---|---|---|---|---|---|"
    );
    for (g, r) in c.groups.iter().flat_map(|g| g.runs.iter().map(move |r| (g, r))) {
        let finals: Vec<String> = role_names
            .iter()
            .filter_map(|role| final_return(r, role, w).map(|v| format!("{role} {v:.2}")))
            .collect();
        let (wins, rounds) = self_play(r);
        let policies = policies_summary(&r.job);
        let _ = writeln!(
            out,
            "| `{}` | {} | {} | {} | {} | {} | {} | {:.1} | {} | {} |",
            r.name,
            g.label,
            r.job.seed,
            budget(r.job.budget),
            if policies.is_empty() { "–".to_string() } else { policies },
            r.records.len(),
            r.records.last().map_or(0, |e| e.env_steps),
            wall_seconds(&r.records),
            if finals.is_empty() { "–".to_string() } else { finals.join(", ") },
            rate_cell(wins, rounds)
        );
    }
    super::plots_and_notes(&mut out, plots, notes);
    out
}

/// The Fig. 7 table seed by seed: each pairing's win rate per seed with their mean and t interval, then
/// the paired differences of the two groups' pairings ([`paired_differences`]) as sentences.
fn seed_level_section(out: &mut String, c: &Comparison, pairs: &[Pairing]) {
    let _ = writeln!(out, "\n### Win rates seed by seed\n");
    let _ = writeln!(
        out,
        "Each seed's win rate counts once: a seed is the training seed of the predators' run (of the \
         opponents' where the predators are not a compared run), its rounds pooled over its evaluations. \
         Rounds of one seed share its trained policies, so the pooled Wilson intervals above understate how \
         far another set of seeds may land; the interval here is the 95% Student's t interval of the mean \
         over seeds (n − 1 degrees of freedom, cut to 0–100%).\n"
    );
    let _ = writeln!(
        out,
        "| scenario | predators | opponents | wins per seed | seed by seed: mean ± sd [95% t] |\n|---|---|---|---|---|"
    );
    for p in pairs {
        let per_seed: Vec<String> = p.seeds.iter().map(|(s, (w, n))| format!("{s}: {w}/{n}")).collect();
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} |",
            p.scenario,
            p.predators,
            p.opponents,
            per_seed.join(", "),
            seed_cell(p)
        );
    }
    match paired_differences(c, pairs) {
        None => {
            let _ = writeln!(
                out,
                "\nNo paired comparison: the runs form {} group(s), and a paired difference compares exactly two.",
                c.groups.len()
            );
        }
        Some(diffs) if diffs.is_empty() => {
            let _ = writeln!(
                out,
                "\nNo paired comparison: no evaluation between the two groups' runs was saved."
            );
        }
        Some(diffs) => {
            let _ = writeln!(
                out,
                "\nPaired differences, first − second on the seeds both pairings played (each seed's win rate \
                 minus the other pairing's on the same seed):\n"
            );
            for d in &diffs {
                let _ = writeln!(out, "{}", difference_item(d));
            }
        }
    }
}

/// The deepest directory holding every run's parent (where the report goes by default).
pub fn default_out(dirs: &[PathBuf]) -> PathBuf {
    let parents: Vec<PathBuf> = dirs
        .iter()
        .map(|d| {
            let d = d.canonicalize().unwrap_or_else(|_| d.clone());
            d.parent().map_or(d.clone(), Path::to_path_buf)
        })
        .collect();
    let Some(first) = parents.first() else { return PathBuf::from(".") };
    let mut common: Vec<std::path::Component> = first.components().collect();
    for p in &parents[1..] {
        let n = common.iter().zip(p.components()).take_while(|(a, b)| *a == b).count();
        common.truncate(n);
    }
    common.iter().collect()
}

/// Writes `OUT/compare.md` and `OUT/plots/compare-returns.{svg,png}` for the runs `paths` name (see
/// [`find_runs`]); `out` defaults to [`default_out`]. Returns the report's path.
pub fn write(paths: &[PathBuf], out: Option<&Path>, window: usize) -> Result<PathBuf> {
    if window == 0 {
        return Err(UserError::plain("--window 0: expected at least 1 episode").into());
    }
    let dirs = find_runs(paths)?;
    let out = out.map_or_else(|| default_out(&dirs), Path::to_path_buf);
    std::fs::create_dir_all(&out)
        .map_err(|e| UserError::plain(format!("{}: cannot create ({e})", out.display())))?;
    let c = compare(&dirs, window)?;
    let mut notes = Vec::new();
    let labels: Vec<String> = c.groups.iter().map(|g| g.label.clone()).collect();
    let plots = match super::plots::write_compare(&out, &c.panels, &labels, window) {
        Ok(p) => vec![p],
        Err(e) => {
            notes.push(format!("plots not drawn: {e:#}"));
            Vec::new()
        }
    };
    for g in &c.groups {
        let mut seeds: Vec<u64> = g.runs.iter().map(|r| r.job.seed).collect();
        seeds.dedup();
        if seeds.len() < g.runs.len() {
            notes.push(format!(
                "{}: some seed has more than one run; each run counts as one seed in the summary, and their \
                 rounds pool into that seed in the win rates seed by seed",
                g.label
            ));
        }
        let empty: Vec<&str> =
            g.runs.iter().filter(|r| r.records.is_empty()).map(|r| r.name.as_str()).collect();
        if !empty.is_empty() {
            notes.push(format!("{}: no finished episodes in {}", g.label, empty.join(", ")));
        }
    }
    let md = markdown(&c, &plots, &notes);
    let path = out.join(COMPARE);
    crate::run::write_atomic(&path, md.as_bytes())?;
    Ok(path)
}
