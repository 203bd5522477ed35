//! `mrs report --compare` on two tiny real training runs of scenario 4 (one MADDPG, one DDPG) with
//! saved self-play and cross-play evaluations: the SVG holds both algorithms' curves and bands in every
//! role's panel, and compare.md's tables hold both rows with the numbers the run files give.

use std::path::{Path, PathBuf};

const FAST: &[&str] =
    &["--learning-starts", "256", "--batch-size", "64", "--torch-threads", "1", "--num-envs", "8"];
const SCENARIO: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/scenario4.ron");
const WINDOW: usize = 5;
const ROUNDS: u64 = 16;

fn mrs(args: &[&str]) -> std::process::Output {
    let out = crate::support::run(args);
    assert!(out.status.success(), "mrs {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    out
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Trains one tiny run under `root/algo` and returns its run directory.
fn train(root: &Path, algo: &str) -> PathBuf {
    let runs = root.join(algo);
    let mut args =
        vec!["train", SCENARIO, "--algo", algo, "--steps", "2400", "--seed", "1", "--runs", s(&runs)];
    args.extend_from_slice(FAST);
    mrs(&args);
    let dir = std::fs::read_dir(&runs).unwrap().next().unwrap().unwrap().path();
    assert!(dir.join("metrics.jsonl").exists());
    dir
}

fn eval(run: &Path, predators: &Path, opponents: &Path) {
    let rounds = ROUNDS.to_string();
    let args = ["eval", s(run), "--scenario", SCENARIO, "--rounds", &rounds, "--envs", "8", "--save"];
    let mut args = args.to_vec();
    args.extend_from_slice(&["--predators", s(predators), "--opponents", s(opponents)]);
    mrs(&args);
}

/// A markdown table row whose first cells are `first`, split into trimmed cells.
fn row<'a>(md: &'a str, first: &[&str]) -> Vec<&'a str> {
    md.lines()
        .map(|l| l.trim_matches('|').split('|').map(str::trim).collect::<Vec<_>>())
        .find(|cells| cells.len() >= first.len() && cells[..first.len()] == *first)
        .unwrap_or_else(|| panic!("no row {first:?} in\n{md}"))
}

#[test]
fn compare_report_of_maddpg_and_ddpg_runs() {
    let root = tempfile::tempdir().unwrap();
    let maddpg = train(root.path(), "maddpg");
    let ddpg = train(root.path(), "ddpg");
    eval(&maddpg, &maddpg, &maddpg);
    eval(&ddpg, &ddpg, &ddpg);
    eval(&maddpg, &maddpg, &ddpg);

    let window = WINDOW.to_string();
    let out = mrs(&["report", "--compare", s(root.path()), "--window", &window]);
    let md_path = root.path().join("compare.md");
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        md_path.canonicalize().unwrap().to_str().unwrap()
    );
    let md = std::fs::read_to_string(&md_path).unwrap();

    // Summary rows: both algorithms, with the episode count and final smoothed predator return of the run.
    for (label, dir) in [("MADDPG", &maddpg), ("DDPG", &ddpg)] {
        let records = mrs::run::read_metrics(dir).unwrap();
        assert!(records.len() > WINDOW, "{label}: too few episodes for the test ({})", records.len());
        let predator: Vec<f64> = records.iter().map(|r| r.returns["predator"]).collect();
        let last = &predator[predator.len() - WINDOW..];
        let final_return = last.iter().sum::<f64>() / WINDOW as f64;
        let cells = row(&md, &[label, "1"]);
        assert_eq!(cells[2], records.len().to_string(), "{label} episodes");
        assert_eq!(cells[3], records.last().unwrap().env_steps.to_string(), "{label} env steps");
        assert_eq!(cells[5], format!("{final_return:.2}"), "{label} final predator return");
        // Self-play win rate: the saved evaluation's wins of its 16 rounds.
        let saved = mrs::rl::eval::read_saved(dir).unwrap();
        let own = saved.iter().find(|e| e.report.opponents == e.report.predators).unwrap();
        assert!(
            cells.last().unwrap().ends_with(&format!("({}/{ROUNDS})", own.report.wins.count)),
            "{cells:?}"
        );
    }
    // The Fig. 7 table: self-play of each and MADDPG predators against DDPG opponents.
    for (p, o) in [("MADDPG", "MADDPG"), ("DDPG", "DDPG"), ("MADDPG", "DDPG")] {
        let cells = row(&md, &["scenario4", p, o]);
        assert_eq!(cells[3], ROUNDS.to_string());
    }
    assert!(!md.contains("| scenario4 | DDPG | MADDPG |"), "no such evaluation was saved");

    // The figure: one panel per role; in each, both algorithms' mean line (200 grid points) and band in
    // their palette colours; one legend entry per algorithm, under the panels.
    let svg = std::fs::read_to_string(root.path().join("plots/compare-returns.svg")).unwrap();
    let doc = roxmltree::Document::parse(&svg).expect("the SVG is well-formed XML");
    let roles = ["predator", "prey", "jammer"];
    for (label, color) in
        [("MADDPG", mrs::report::plots::PALETTE[0]), ("DDPG", mrs::report::plots::PALETTE[1])]
    {
        let hex = format!("#{:02X}{:02X}{:02X}", color.0, color.1, color.2);
        let lines = doc
            .descendants()
            .filter(|n| n.has_tag_name("polyline") && n.attribute("stroke") == Some(hex.as_str()))
            .filter(|n| n.attribute("points").unwrap_or("").split_whitespace().count() == 200)
            .count();
        assert_eq!(lines, roles.len(), "{label}: one mean line per role panel");
        let bands = doc
            .descendants()
            .filter(|n| n.has_tag_name("polygon") && n.attribute("fill") == Some(hex.as_str()))
            .count();
        assert_eq!(bands, roles.len(), "{label}: one band per role panel");
        // One legend for all panels, under them: below every curve, so it covers none.
        let legend = format!("{label} (1 seed)");
        let entries: Vec<f64> = doc
            .descendants()
            .filter(|n| n.has_tag_name("text") && n.text().is_some_and(|t| t.trim() == legend))
            .map(|n| n.attribute("y").unwrap().parse().unwrap())
            .collect();
        assert_eq!(entries.len(), 1, "{label}: one legend entry");
        let lowest_curve = doc
            .descendants()
            .filter(|n| {
                let mean_line = n.has_tag_name("polyline") && n.attribute("stroke") == Some(hex.as_str());
                let band = n.has_tag_name("polygon") && n.attribute("fill") == Some(hex.as_str());
                band || (mean_line && n.attribute("points").unwrap_or("").split_whitespace().count() == 200)
            })
            .flat_map(|n| {
                n.attribute("points").unwrap_or("").split_whitespace().map(str::to_string).collect::<Vec<_>>()
            })
            .filter_map(|p| p.split_once(',').and_then(|(_, y)| y.parse::<f64>().ok()))
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(
            entries[0] > lowest_curve,
            "{label}: legend at y {} over a curve (down to {lowest_curve})",
            entries[0]
        );
    }
    for role in roles {
        assert!(
            doc.descendants().any(|n| n.is_text() && n.text().is_some_and(|t| t.trim().starts_with(role))),
            "{role} panel"
        );
    }
    let png = std::fs::read(root.path().join("plots/compare-returns.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
}

#[test]
fn bad_report_arguments_exit_2() {
    let code = |args: &[&str]| crate::support::mrs().args(args).output().unwrap().status.code();
    assert_eq!(code(&["report"]), Some(2), "neither a curriculum run nor --compare");
    assert_eq!(code(&["report", "/nonexistent", "--compare", "/tmp"]), Some(2), "both");
    let empty = tempfile::tempdir().unwrap();
    let out = crate::support::mrs().args(["report", "--compare"]).arg(empty.path()).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no run directory"));
    assert_eq!(code(&["report", "--compare", "/nonexistent-runs"]), Some(2));
    // A malformed job.json is located at its line and column.
    let run = empty.path().join("run");
    std::fs::create_dir_all(&run).unwrap();
    std::fs::write(run.join("job.json"), "{\n  \"algo\" \"maddpg\"\n}\n").unwrap();
    let out = crate::support::mrs().args(["report", "--compare"]).arg(empty.path()).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("run/job.json:2:10: invalid job record"), "{err}");
}

/// A synthetic run directory `root/<algo>/scenario4__<algo>__<seed>__t` (job.json and three episodes of
/// metrics, no checkpoint): enough for `mrs report --compare`, which reads only the run files.
fn synthetic_run(root: &Path, algo: &str, seed: u64) -> PathBuf {
    let dir = root.join(algo).join(format!("scenario4__{algo}__{seed}__t"));
    std::fs::create_dir_all(&dir).unwrap();
    let job = format!(
        r#"{{"scenario": "scenario4", "scenario_path": "", "algo": "{algo}", "budget": {{"Steps": 300}},
            "seed": {seed}, "policies": {{}}, "init": null}}"#
    );
    std::fs::write(dir.join("job.json"), job).unwrap();
    let metrics: Vec<String> = (1..=3u64)
        .map(|episode| {
            let record = mrs::run::EpisodeRecord {
                episode,
                env_steps: 100 * episode,
                wall_s: episode as f64,
                returns: [("predator".to_string(), episode as f64), ("prey".to_string(), -(episode as f64))]
                    .into(),
                term_returns: Default::default(),
                outcome: "capture".into(),
                winner: Some("predators".into()),
            };
            serde_json::to_string(&record).unwrap()
        })
        .collect();
    std::fs::write(dir.join("metrics.jsonl"), metrics.join("\n") + "\n").unwrap();
    dir
}

/// Keeps in `keeper`'s evals.json an evaluation of `predators` against `opponents` (run directories):
/// `wins` of `rounds` won by the predators, the rest lost.
fn saved_eval(keeper: &Path, predators: &Path, opponents: &Path, wins: u64, rounds: u64) {
    use mrs::rl::eval::{EvalReport, Rate, SavedEval};
    let eval = SavedEval {
        scenario: "scenario4".into(),
        report: EvalReport {
            team: "predators".into(),
            rounds,
            wins: Rate::of(wins, rounds),
            draws: Rate::of(0, rounds),
            losses: Rate::of(rounds - wins, rounds),
            outcomes: [("capture".to_string(), wins), ("intrusion".to_string(), rounds - wins)].into(),
            predators: s(predators).to_string(),
            opponents: s(opponents).to_string(),
            roles: Default::default(),
            seed: 12345,
            records: Vec::new(),
        },
    };
    mrs::rl::eval::save(keeper, &eval).unwrap();
}

/// Saves, for every seed `k` (1, 2, ...), the four pairings of the Fig. 7 table with the predators'
/// wins of `rounds` rounds given per seed: MADDPG vs MADDPG, DDPG vs DDPG, MADDPG vs DDPG, DDPG vs
/// MADDPG (predators vs opponents, both runs of seed `k`); a pairing with no wins given is not saved.
/// Returns the report's compare.md.
fn seed_report(root: &Path, rounds: u64, wins: [&[u64]; 4]) -> String {
    let seeds = wins.iter().map(|w| w.len()).max().unwrap() as u64;
    for seed in 1..=seeds {
        let (m, d) = (synthetic_run(root, "maddpg", seed), synthetic_run(root, "ddpg", seed));
        let k = (seed - 1) as usize;
        for (pairing, (keeper, p, o)) in
            [(&m, &m, &m), (&d, &d, &d), (&m, &m, &d), (&d, &d, &m)].into_iter().enumerate()
        {
            if let Some(&w) = wins[pairing].get(k) {
                saved_eval(keeper, p, o, w, rounds);
            }
        }
    }
    mrs(&["report", "--compare", s(root)]);
    std::fs::read_to_string(root.join("compare.md")).unwrap()
}

/// The seed-by-seed part of compare.md (from its heading on).
fn seed_section(md: &str) -> &str {
    let at =
        md.find("### Win rates seed by seed").unwrap_or_else(|| panic!("no seed-by-seed section in\n{md}"));
    &md[at..md[at..].find("\n## ").map_or(md.len(), |end| at + end)]
}

/// The list item of the paired difference `kind` (`Self-play`, `Cross-play`, ...).
fn difference_line<'a>(md: &'a str, kind: &str) -> &'a str {
    let head = format!("- {kind} on scenario4 (predators team's wins): ");
    md.lines().find(|l| l.starts_with(&head)).unwrap_or_else(|| panic!("no {kind} difference in\n{md}"))
}

/// Three seeds, 20 rounds each, every number worked out by hand (t(0.975; 2) = 4.303):
/// - MADDPG vs MADDPG 18, 16, 17 of 20 = 0.90, 0.80, 0.85: mean 0.85, sd 0.05, se 0.05/√3 = 0.02887,
///   ± 4.303 · 0.02887 = 0.1242: [72.6, 97.4]%.
/// - DDPG vs DDPG 14, 15, 12 = 0.70, 0.75, 0.60: mean 0.6833, deviations 0.0167, 0.0667, −0.0833, sd
///   √(0.011667 / 2) = 0.0764, se 0.0441, ± 0.1898: [49.4, 87.3]%.
/// - Self-play, paired differences 0.20, 0.05, 0.25: mean 0.1667, deviations 0.0333, −0.1167, 0.0833,
///   sd √(0.021667 / 2) = 0.1041, se 0.0601, ± 4.303 · 0.0601 = 0.2586: [−9.2, +42.5] points, contains
///   0: no ordering (the pooled 51/60 [73.9, 91.9]% and 41/60 [55.8, 78.7]% overlap as well). Seeds
///   that would order it at this mean and sd: 4, as t(0.975; 3) = 3.1824 gives 3.1824 · 0.10408 / √4 =
///   0.1656 < 0.1667 (3 seeds give 0.2586).
/// - Cross-play, MADDPG vs DDPG 16, 17, 18 (0.80, 0.85, 0.90) minus DDPG vs MADDPG 14, 14, 15 (0.70,
///   0.70, 0.75): 0.10, 0.15, 0.15, mean 0.1333, sd √(0.001667 / 2) = 0.0289, se 0.0167, ± 0.0717:
///   [+6.2, +20.5] points, above 0: MADDPG vs DDPG is above seed by seed (pooled 51/60 and 43/60
///   overlap).
#[test]
fn compare_report_seed_by_seed_by_hand() {
    let root = tempfile::tempdir().unwrap();
    let md = seed_report(root.path(), 20, [&[18, 16, 17], &[14, 15, 12], &[16, 17, 18], &[14, 14, 15]]);
    let seeds = seed_section(&md);
    let cells = row(seeds, &["scenario4", "MADDPG", "MADDPG"]);
    assert_eq!(cells[3], "1: 18/20, 2: 16/20, 3: 17/20");
    assert_eq!(cells[4], "85.0% ± 5.0 [72.6, 97.4] over 3 seeds");
    assert_eq!(row(seeds, &["scenario4", "DDPG", "DDPG"])[4], "68.3% ± 7.6 [49.4, 87.3] over 3 seeds");
    // The pooled table is left as it was: the pooled rounds with their Wilson intervals.
    assert_eq!(row(&md, &["scenario4", "MADDPG", "MADDPG"])[4], "85.0% [73.9, 91.9] (51/60)");
    assert_eq!(
        difference_line(seeds, "Self-play"),
        "- Self-play on scenario4 (predators team's wins): MADDPG vs MADDPG − DDPG vs DDPG. Pooled: the \
         pooled rounds' 95% Wilson intervals overlap. Seed by seed (3 seeds, each seed's win rate once): \
         the difference +16.7 ± 6.0 points (mean ± standard error), 95% t interval \
         [-9.2, +42.5]; the 95% t interval of the paired difference contains 0: these seeds do not order \
         the pairings. At this mean difference and spread, about 4 seeds would order the pairings (a \
         planning figure: the mean and spread of 3 seeds are themselves uncertain)."
    );
    let cross = difference_line(seeds, "Cross-play");
    assert!(
        cross.contains(
            ": MADDPG vs DDPG − DDPG vs MADDPG. Pooled: the pooled rounds' 95% Wilson intervals overlap."
        ),
        "{cross}"
    );
    assert!(
        cross.ends_with(
            "+13.3 ± 1.7 points (mean ± standard error), 95% t interval [+6.2, +20.5]; MADDPG vs DDPG is \
             above: the 95% t interval of the paired difference lies above 0."
        ),
        "{cross}"
    );
    // The same predators' algorithms against the same opponents: each group's opponents once.
    for kind in ["Against MADDPG's opponents", "Against DDPG's opponents"] {
        assert!(difference_line(seeds, kind).contains("Seed by seed (3 seeds"), "{kind}");
    }
}

/// 1000 rounds per seed: the pooled Wilson intervals are narrow (about ±1.4 points) and separate, while
/// the seeds disagree. Self-play: MADDPG 0.90, 0.60, 0.95 (2450/3000 = 81.7% [80.2, 83.0]) against
/// DDPG 0.70 on every seed (2100/3000 = 70.0% [68.3, 71.6]): differences 0.20, −0.10, 0.25, mean
/// 0.1167, sd 0.1893, se 0.1093, ± 4.303 · 0.1093 = 0.4703: [−35.4, +58.7] points, no seed-level order;
/// 13 seeds would order it (t(0.975; 12) = 2.1788: 2.1788 · 0.18930 / √13 = 0.1144 < 0.1167; 12 seeds,
/// t(0.975; 11) = 2.2010: 0.1203).
/// Cross-play: 0.80 against 0.70 on every seed: the difference 0.10 has no spread, so it orders nothing
/// though the pooled intervals (80.0% and 70.0%) separate.
#[test]
fn compare_report_pooled_intervals_separate_but_seeds_do_not() {
    let root = tempfile::tempdir().unwrap();
    let md = seed_report(
        root.path(),
        1000,
        [&[900, 600, 950], &[700, 700, 700], &[800, 800, 800], &[700, 700, 700]],
    );
    let seeds = seed_section(&md);
    let own = difference_line(seeds, "Self-play");
    assert!(
        own.contains(
            "Pooled: the pooled rounds' 95% Wilson intervals are separated, MADDPG vs MADDPG above."
        ),
        "{own}"
    );
    assert!(
        own.ends_with(
            "+11.7 ± 10.9 points (mean ± standard error), 95% t interval [-35.4, +58.7]; the 95% t interval \
             of the paired difference contains 0: these seeds do not order the pairings. At this mean \
             difference and spread, about 13 seeds would order the pairings (a planning figure: the mean and \
             spread of 3 seeds are themselves uncertain)."
        ),
        "{own}"
    );
    let cross = difference_line(seeds, "Cross-play");
    assert!(cross.contains("separated, MADDPG vs DDPG above."), "{cross}");
    assert!(
        cross.ends_with(
            "+10.0 ± 0.0 points (mean ± standard error), 95% t interval [+10.0, +10.0]; every seed gives the \
             same difference, so there is no spread over seeds to judge it against: these seeds do not order \
             the pairings."
        ),
        "{cross}"
    );
    assert_eq!(row(seeds, &["scenario4", "DDPG", "DDPG"])[4], "70.0% ± 0.0 [70.0, 70.0] over 3 seeds");
}

/// One seed: a win rate but no spread over seeds, so no interval and no seed-level ordering (FewSeeds);
/// a pairing only one side of a comparison played is named; one group alone compares nothing.
#[test]
fn compare_report_with_one_seed_orders_nothing_seed_by_seed() {
    let root = tempfile::tempdir().unwrap();
    let md = seed_report(root.path(), 20, [&[18], &[14], &[16], &[]]);
    let seeds = seed_section(&md);
    assert_eq!(row(seeds, &["scenario4", "MADDPG", "MADDPG"])[4], "90.0% (1 seed: no interval)");
    assert!(
        difference_line(seeds, "Self-play")
            .ends_with("Seed by seed: fewer than two seeds played both pairings: no seed-level ordering."),
        "{seeds}"
    );
    assert_eq!(
        difference_line(seeds, "Cross-play"),
        "- Cross-play on scenario4 (predators team's wins): MADDPG vs DDPG − DDPG vs MADDPG: no DDPG vs \
         MADDPG evaluation saved, no paired comparison."
    );
    // MADDPG's runs alone: one group, no paired comparison.
    let out = root.path().join("maddpg-only");
    mrs(&["report", "--compare", s(&root.path().join("maddpg")), "--out", s(&out)]);
    let alone = std::fs::read_to_string(out.join("compare.md")).unwrap();
    assert!(
        seed_section(&alone).contains(
            "No paired comparison: the runs form 1 group(s), and a paired difference compares exactly two."
        ),
        "{alone}"
    );
}
