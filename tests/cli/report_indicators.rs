//! The curriculum report from synthetic metrics files: indicator values against hand computation,
//! and `report::write` producing report.md (with where a stage advanced early) and the plots from the
//! files alone; `mrs report` skipping a truncated last line with a warning and rejecting a corrupt one.

use mrs::curriculum::{Budget, Criterion, Metric};
use mrs::report::{self, Manifest, ManifestStage, SeedIndicators, StageDone};
use mrs::rl::stop::EarlyStop;
use mrs::run::EpisodeRecord;
use std::collections::BTreeMap;
use std::path::Path;

fn record(episode: u64, predator_return: f64, wall_s: f64, winner: Option<&str>) -> EpisodeRecord {
    EpisodeRecord {
        episode,
        env_steps: episode * 25,
        wall_s,
        returns: BTreeMap::from([
            ("predator".to_string(), predator_return),
            ("prey".to_string(), -predator_return),
        ]),
        term_returns: BTreeMap::new(),
        outcome: if winner.is_some() { "capture".into() } else { "timeout".into() },
        winner: winner.map(String::from),
    }
}

/// Training records with these returns; wall seconds rise evenly to `wall`.
fn training(returns: &[f64], wall: f64) -> Vec<EpisodeRecord> {
    let n = returns.len() as f64;
    returns
        .iter()
        .enumerate()
        .map(|(i, &r)| record(i as u64 + 1, r, wall * (i + 1) as f64 / n, None))
        .collect()
}

/// Evaluation rounds: `wins` won by the predators out of `rounds`, the rest won by the opponents.
fn evaluation(wins: u64, rounds: u64) -> Vec<EpisodeRecord> {
    (0..rounds)
        .map(|i| record(i + 1, 0.0, 0.0, Some(if i < wins { "predators" } else { "opponents" })))
        .collect()
}

fn write_jsonl(path: &Path, records: &[EpisodeRecord]) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    let text: String = records.iter().map(|r| serde_json::to_string(r).unwrap() + "\n").collect();
    std::fs::write(path, text).unwrap();
}

fn manifest() -> Manifest {
    let stage = |name: &str, scenario: &str, n| ManifestStage {
        name: name.into(),
        scenario: scenario.into(),
        budget: Budget::Episodes(n),
        replay: 100,
        until: None,
    };
    let until = Criterion { metric: Metric::Return, threshold: 0.0, min_episodes: 4, smoothing: 2 };
    Manifest {
        name: "synthetic".into(),
        source: "curricula/synthetic.ron".into(),
        stages: vec![
            ManifestStage { until: Some(until), ..stage("1-scenario1", "scenario1", 6) },
            stage("2-scenario2", "scenario2", 4),
        ],
        baseline: Some(stage("baseline", "scenario2", 8)),
        seeds: vec![1, 2],
        eval_rounds: 10,
        role: "predator".into(),
        team: "predators".into(),
        window: 2,
        threshold: None,
        best_response: None,
        note: Some("Both arms clone the guard.".into()),
    }
}

/// Seed 1 and 2 of a two-stage run; the baseline is the same for both. Stage 1 (budget 6, until the
/// 2-episode mean return ≥ 0 after 4 episodes) advanced early after episode 4 for seed 1; seed 2's
/// returns stayed below 0, so it trained all 6 episodes.
fn write_run(dir: &Path) {
    let m = manifest();
    m.write(dir).unwrap();
    let baseline = training(&[1.0, 3.0, 4.0, 6.0, 7.0, 8.0, 8.0, 9.0], 20.0);
    let seeds = [
        (1, training(&[0.0; 4], 4.0), training(&[5.0, 7.0, 8.0, 9.0], 6.0), (8, 10), (5, 10)),
        (2, training(&[-1.0; 6], 6.0), training(&[3.0, 5.0, 8.0, 9.0], 6.0), (9, 10), (6, 10)),
    ];
    for (seed, s1, s2, scl_wins, base_wins) in seeds {
        let last = s1.last().unwrap();
        let done = StageDone {
            episodes: last.episode,
            env_steps: last.env_steps,
            wall_s: last.wall_s,
            agent_map: None,
            advanced_early: (s1.len() == 4).then_some(EarlyStop {
                episode: last.episode,
                env_steps: last.env_steps,
                value: 0.0,
            }),
        };
        let d1 = report::stage_dir(dir, seed, "1-scenario1");
        std::fs::create_dir_all(&d1).unwrap();
        std::fs::write(d1.join(report::STAGE_DONE), serde_json::to_string(&done).unwrap()).unwrap();
        write_jsonl(&d1.join(report::METRICS), &s1);
        write_jsonl(&report::stage_dir(dir, seed, "2-scenario2").join(report::METRICS), &s2);
        write_jsonl(
            &report::stage_dir(dir, seed, "2-scenario2").join(report::EVAL_ROUNDS),
            &evaluation(scl_wins.0, scl_wins.1),
        );
        write_jsonl(&report::stage_dir(dir, seed, "baseline").join(report::METRICS), &baseline);
        write_jsonl(
            &report::stage_dir(dir, seed, "baseline").join(report::EVAL_ROUNDS),
            &evaluation(base_wins.0, base_wins.1),
        );
    }
}

#[test]
fn indicators_match_hand_computation() {
    let dir = tempfile::tempdir().unwrap();
    write_run(dir.path());
    let m = Manifest::read(dir.path()).unwrap();
    let runs = report::read_runs(dir.path(), &m).unwrap();
    let got: Vec<SeedIndicators> =
        runs.iter().map(|r| report::indicators(r, "predator", "predators", 2, None)).collect();
    // Seed 1. Jumpstart: mean(5, 7) = 6 vs mean(1, 3) = 2. Asymptotic: mean(8, 9) = 8.5 both.
    // Threshold: 2 + 0.9 · (8.5 − 2) = 7.85. 2-episode means: SCL 6, 7.5, 8.5 → episode 4;
    // straight 2, 3.5, 5, 6.5, 7.5, 8, 8.5 → episode 7. Wall: 4 + 6 = 10 s vs 20 s (−50%).
    let s1 = &got[0];
    assert_eq!((s1.jumpstart_scl, s1.jumpstart_base), (6.0, 2.0));
    assert_eq!((s1.asymptotic_scl, s1.asymptotic_base), (8.5, 8.5));
    assert!((s1.threshold - 7.85).abs() < 1e-12);
    assert_eq!((s1.speed_scl, s1.speed_base), (Some(4), Some(7)));
    assert_eq!((s1.wall_scl, s1.wall_base), (10.0, 20.0));
    assert!((s1.time_reduction_pct() - 50.0).abs() < 1e-9);
    assert_eq!((s1.wins_scl, s1.wins_base), ((8, 10), (5, 10)));
    // Seed 2. Jumpstart mean(3, 5) = 4; 2-episode means 4, 6.5, 8.5 → episode 4; wall 6 + 6 = 12 s (−40%).
    let s2 = &got[1];
    assert_eq!(s2.jumpstart_scl, 4.0);
    assert_eq!(s2.speed_scl, Some(4));
    assert_eq!(s2.wall_scl, 12.0);
    assert!((s2.time_reduction_pct() - 40.0).abs() < 1e-9);
    assert_eq!(s2.wins_scl, (9, 10));

    // Over seeds: jumpstart SCL 5 ± √2; reduction 45 ± √50 = 7.07; pooled wins 17/20 = 85%,
    // Wilson [63.96, 94.76]; straight 11/20 = 55%.
    let md = report::markdown(&m, &runs, &got, &[], &[]);
    assert!(md.contains("| 5.00 ± 1.41 | 2.00 ± 0.00 | 3.00 ± 1.41 |"), "{md}");
    assert!(md.contains("reduction 45.0 ± 7.1 %"), "{md}");
    assert!(md.contains("85.0% [64.0, 94.8] (17/20)"), "{md}");
    assert!(md.contains("55.0% ["), "{md}");
    assert!(md.contains("4.0 ± 0.0 (2/2 seeds reached)"), "{md}");
}

#[test]
fn report_is_regenerated_from_the_files_alone() {
    let dir = tempfile::tempdir().unwrap();
    write_run(dir.path());
    // `mrs report CURRICULUM_DIR` (beside `--compare`) writes the same report.
    let out = crate::support::mrs().arg("report").arg(dir.path()).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let path = report::write(dir.path()).unwrap();
    assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), path.display().to_string());
    let md = std::fs::read_to_string(&path).unwrap();
    crate::support::assert_snapshot("report__synthetic", &md);
    // The curriculum file's `report.note` follows the orderings, and report.json keeps it.
    assert!(md.contains("\nThe curriculum file's note (`report.note`): Both arms clone the guard.\n"));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("report.json")).unwrap()).unwrap();
    assert_eq!(json["note"], "Both arms clone the guard.");
    // Parsed from a file, its line breaks and indentation become single spaces.
    let text = r#"Curriculum(
        stages: [(scenario: "../scenarios/scenario1.ron", budget: Episodes(2), replay: 10)],
        seeds: [1],
        eval_rounds: 2,
        report: (note: "Both arms
            clone   the guard."),
    )"#;
    let root = crate::support::root();
    let c = mrs::curriculum::parse_str(&root.join("curricula/note.ron"), text).unwrap();
    assert_eq!(c.report.note.as_deref(), Some("Both arms clone the guard."));
    for name in ["returns-per-stage", "scl-vs-straight", "win-rate"] {
        let svg = std::fs::read_to_string(dir.path().join(format!("plots/{name}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg") && (svg.contains("<polyline") || svg.contains("<rect")),
            "{name}.svg"
        );
        let png = std::fs::read(dir.path().join(format!("plots/{name}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{name}.png");
        assert!(md.contains(&format!("plots/{name}.svg")));
    }
}

/// `mrs report` through the one metrics reader: a truncated last line (a run killed mid-write) is skipped
/// with a warning naming file:line; a corrupt line elsewhere, or a complete last line that does not
/// parse, is an error naming file:line:column (exit code 2).
#[test]
fn mrs_report_skips_a_torn_last_line_and_rejects_corrupt_lines() {
    let tmp = tempfile::tempdir().unwrap();
    write_run(&tmp.path().join("r"));
    // Paths relative to the temporary directory keep messages short of miette's line wrapping; words
    // are compared with whitespace and the continuation bars collapsed anyway.
    let metrics = report::stage_dir(Path::new("r"), 1, "baseline").join(report::METRICS);
    let good = std::fs::read_to_string(tmp.path().join(&metrics)).unwrap();
    let write = |text: String| std::fs::write(tmp.path().join(&metrics), text).unwrap();
    let mrs_report = || {
        let out = crate::support::mrs().args(["report", "r"]).current_dir(tmp.path()).output().unwrap();
        let words = String::from_utf8_lossy(&out.stderr).replace('│', " ");
        (out.status, words.split_whitespace().collect::<Vec<_>>().join(" "))
    };

    write(format!("{good}{{\"episode\": 9, \"env_st"));
    let path = tmp.path().join(&metrics);
    assert_eq!(report::read_records(&path).unwrap().len(), 8);
    assert_eq!(mrs::run::load_records(&path).unwrap().torn_line, Some(9));
    let (status, stderr) = mrs_report();
    assert!(status.success(), "{stderr}");
    let warning = format!("warning: {}:9: skipped a truncated last line", metrics.display());
    assert!(stderr.contains(&warning), "{stderr}");

    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    lines[2] = "{\"episode\": 3 x}".to_string();
    write(lines.join("\n") + "\n");
    let (status, stderr) = mrs_report();
    assert_eq!(status.code(), Some(2), "{stderr}");
    let error = format!("{}:3:15: malformed episode record: expected `,` or `}}`", metrics.display());
    assert!(stderr.contains(&error), "{stderr}");

    // A last line that is complete (it has its newline) but corrupt is corruption, not a kill.
    write(format!("{good}{{\"episode\": 9, \"env_st\n"));
    let err = report::read_records(&path).unwrap_err().to_string();
    assert!(err.contains(&format!("{}:9:", path.display())), "{err}");
}
