//! The curriculum report from synthetic metrics files: indicator values against hand computation (the
//! win rates against the scripted opponents too, and their row missing where `eval_scripted.jsonl` is;
//! the arms compared seed by seed, paired differences with their t intervals),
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

/// Rounds against the scripted opponents: `wins` captures by the predators, then `intrusions` won by
/// the opponents, the rest of the `rounds` timeouts (draws).
fn against_scripted(wins: u64, intrusions: u64, rounds: u64) -> Vec<EpisodeRecord> {
    (0..rounds)
        .map(|i| match i {
            i if i < wins => record(i + 1, 0.0, 0.0, Some("predators")),
            i if i < wins + intrusions => {
                EpisodeRecord { outcome: "intrusion".into(), ..record(i + 1, 0.0, 0.0, Some("opponents")) }
            }
            i => record(i + 1, 0.0, 0.0, None),
        })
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
        best_responses: 1,
        harden: None,
        note: Some("Both arms clone the guard.".into()),
    }
}

/// Seed 1 and 2 of a two-stage run; the baseline is the same for both. Stage 1 (budget 6, until the
/// 2-episode mean return ≥ 0 after 4 episodes) advanced early after episode 4 for seed 1; seed 2's
/// returns stayed below 0, so it trained all 6 episodes. Against the scripted opponents (captures /
/// intrusions / timeouts of 10): seed 1 SCL 10 / 0 / 0, straight 4 / 5 / 1; seed 2 SCL 9 / 0 / 1,
/// straight 4 / 4 / 2.
fn write_run(dir: &Path) {
    let m = manifest();
    m.write(dir).unwrap();
    let baseline = training(&[1.0, 3.0, 4.0, 6.0, 7.0, 8.0, 8.0, 9.0], 20.0);
    let seeds = [
        (
            1,
            training(&[0.0; 4], 4.0),
            training(&[5.0, 7.0, 8.0, 9.0], 6.0),
            (8, 10),
            (5, 10),
            (10, 0),
            (4, 5),
        ),
        (
            2,
            training(&[-1.0; 6], 6.0),
            training(&[3.0, 5.0, 8.0, 9.0], 6.0),
            (9, 10),
            (6, 10),
            (9, 0),
            (4, 4),
        ),
    ];
    for (seed, s1, s2, scl_wins, base_wins, scl_scripted, base_scripted) in seeds {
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
        write_jsonl(
            &report::stage_dir(dir, seed, "2-scenario2").join(report::EVAL_SCRIPTED),
            &against_scripted(scl_scripted.0, scl_scripted.1, 10),
        );
        write_jsonl(
            &report::stage_dir(dir, seed, "baseline").join(report::EVAL_SCRIPTED),
            &against_scripted(base_scripted.0, base_scripted.1, 10),
        );
    }
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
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
    assert_eq!((s1.scripted_scl, s1.scripted_base), ((10, 10), (4, 10)));
    // Seed 2. Jumpstart mean(3, 5) = 4; 2-episode means 4, 6.5, 8.5 → episode 4; wall 6 + 6 = 12 s (−40%).
    let s2 = &got[1];
    assert_eq!(s2.jumpstart_scl, 4.0);
    assert_eq!(s2.speed_scl, Some(4));
    assert_eq!(s2.wall_scl, 12.0);
    assert!((s2.time_reduction_pct() - 40.0).abs() < 1e-9);
    assert_eq!(s2.wins_scl, (9, 10));
    assert_eq!((s2.scripted_scl, s2.scripted_base), ((9, 10), (4, 10)));

    // Over seeds: jumpstart SCL 5 ± √2; reduction 45 ± √50 = 7.07; pooled wins 17/20 = 85%,
    // Wilson [63.96, 94.76]; straight 11/20 = 55%.
    // Seed by seed: jumpstart differences 4 and 2, mean 3, sd √2, se 1, t(0.975; 1) = 12.706: [−9.71,
    // +15.71]. Reductions 50 and 40: mean 45, sd 7.07, se 5, [45 − 63.53, 45 + 63.53] = [−18.5, +108.5].
    // Asymptotic differences 0 and 0, learning speed 4 − 7 = −3 on both seeds: no spread.
    let md = report::markdown(&m, &runs, &got, &[], &[]);
    assert!(
        md.contains("| 5.00 ± 1.41 | 2.00 ± 0.00 | 3.00 ± 1.41, 95% t interval [-9.71, +15.71] |"),
        "{md}"
    );
    assert!(md.contains("| reduction 45.0 ± 7.1 %, 95% t interval [-18.5, +108.5] |"), "{md}");
    assert!(md.contains("(2/2 seeds reached) | -3.0 ± 0.0, 95% t interval [-3.0, -3.0] |"), "{md}");
    assert!(
        md.contains(
            "\nTraining, seed by seed (curriculum − straight on the same seed, mean ± standard error, 95% t \
             interval): jumpstart +3.00 ± 1.00 [-9.71, +15.71] over 2 seeds: the interval contains 0, not \
             ordered; asymptotic performance +0.00 ± 0.00 [+0.00, +0.00] over 2 seeds: no spread over seeds \
             to judge it against, not ordered; learning speed -3.0 ± 0.0 episodes [-3.0, -3.0] over 2 seeds: \
             no spread over seeds to judge it against, not ordered; computation-time reduction +45.0 ± 5.0% \
             [-18.5, +108.5] over 2 seeds: the interval contains 0, not ordered.\n"
        ),
        "{md}"
    );
    assert!(md.contains("85.0% [64.0, 94.8] (17/20)"), "{md}");
    assert!(md.contains("55.0% ["), "{md}");
    assert!(md.contains("4.0 ± 0.0 (2/2 seeds reached)"), "{md}");
    // Against the scripted opponents, pooled: SCL 10 + 9 = 19/20 = 95%, Wilson [76.39, 99.11]; straight
    // 4 + 4 = 8/20 = 40%, Wilson [21.88, 61.34]. 76.39 > 61.34: separated, the curriculum above. The
    // predators win only captures; among the rest, intrusions 0 / 9 and timeouts 1 / 3: the widest gap is
    // the 9 intrusions of straight training.
    assert!(
        md.contains(
            "| win rate against the scripted opponents (the scenario's scripted policies), pooled \
             [95% Wilson] | 95.0% [76.4, 99.1] (19/20) | 40.0% [21.9, 61.3] (8/20) | +55.0 ± 7.1 pp over 2 \
             seeds, 95% t interval [-8.5, +100.0] |"
        ),
        "{md}"
    );
    assert!(
        md.contains(
            "\nOrdering against the scripted opponents: the curriculum's predators win more evaluation \
             rounds than straight training's, with separated 95% intervals. Outcomes pooled (curriculum / \
             straight): capture 19 / 8, intrusion 0 / 9, timeout 1 / 3; the widest gap in the rounds not won \
             is `intrusion`: 9 more of them in straight training's. Seed by seed (2 seeds, each seed's win \
             rate once): curriculum − straight +55.0 ± 5.0 points (mean ± standard error), 95% t interval \
             [-8.5, +100.0]; the 95% t interval of the paired difference contains 0: these seeds do not order \
             the arms. At this mean difference and spread, about 3 seeds would order the arms (a planning \
             figure: the mean and spread of 2 seeds are themselves uncertain).\n"
        ),
        "{md}"
    );
    // Seeds that would order the scripted difference (mean 0.55, sd 0.0707): with 2, t(0.975; 1) = 12.706
    // gives 12.706 · 0.0707 / √2 = 0.635 ≥ 0.55; with 3, t(0.975; 2) = 4.303 gives 4.303 · 0.0707 / √3 =
    // 0.176 < 0.55: 3 seeds.
    let levels = report::SeedLevels::of(&got);
    assert_eq!(levels.scripted.seeds_needed, Some(3));
    assert_eq!(levels.co_trained.seeds_needed, None, "no spread: no planning figure");
    // Seed by seed against the co-trained opponents: 8/10 − 5/10 = 0.3 and 9/10 − 6/10 = 0.3, no spread,
    // so the interval is [30, 30] points, with nothing to judge it against: no ordering. No best
    // responses were trained: no seed has both arms' rounds.
    assert!(md.contains("(17/20) | 55.0% [34.2, 74.2] (11/20) | +30.0 ± 0.0 pp over 2 seeds, 95% t interval [+30.0, +30.0] |"), "{md}");
    assert!(
        md.contains(
            "every seed gives the same difference, so there is no spread over seeds to judge it against: these \
             seeds do not order the arms."
        ),
        "{md}"
    );
    assert!(md.contains("| – (0 seed(s) with both arms' rounds) |"), "{md}");
    assert!(
        md.contains("Seed by seed: fewer than two seeds played both arms: no seed-level ordering.\n"),
        "{md}"
    );
    assert!(md.contains("| 8/10 / 5/10 | – / – | 10/10 / 4/10 |\n"), "{md}");
    assert!(md.contains("| 9/10 / 6/10 | – / – | 9/10 / 4/10 |\n"), "{md}");
}

/// With `best_responses: 2` each arm of each seed has two best responses (`br-<arm>`, `br2-<arm>`): the
/// report pools their rounds and names the strongest. Wins of 10 rounds: seed 1 SCL 9 and 6, straight
/// 7 and 8; seed 2 SCL 10 and 10, straight 5 and 9. Pooled: SCL 35/40 = 87.5%, straight 29/40 = 72.5%.
/// Strongest per seed: SCL 6/10 and 10/10 (the first on a tie) = 16/20 = 80%, Wilson [58.40, 91.93];
/// straight 7/10 and 5/10 = 12/20 = 60%, Wilson [38.66, 78.12]: overlapping. Seed by seed on the
/// strongest: 0.6 − 0.7 = −0.1 and 1.0 − 0.5 = +0.5, mean +0.2, sd √(2 · 0.3²) = 0.424, se 0.3, t(0.975;
/// 1) = 12.706: the interval is cut to [−1, 1] and contains 0.
#[test]
fn several_best_responses_are_pooled_and_the_strongest_is_named() {
    let dir = tempfile::tempdir().unwrap();
    write_run(dir.path());
    let mut m = manifest();
    m.best_responses = 2;
    m.write(dir.path()).unwrap();
    for (seed, scl, straight) in [(1, (9, 6), (7, 8)), (2, (10, 10), (5, 9))] {
        for (arm, (first, second)) in [("2-scenario2", scl), ("baseline", straight)] {
            for (k, wins) in [(0, first), (1, second)] {
                let name = report::nth_best_response_name(arm, k);
                write_jsonl(
                    &report::stage_dir(dir.path(), seed, &name).join(report::EVAL_ROUNDS),
                    &evaluation(wins, 10),
                );
            }
        }
    }
    assert_eq!(report::nth_best_response_name("baseline", 0), "br-baseline");
    assert_eq!(report::nth_best_response_name("baseline", 1), "br2-baseline");
    let md = std::fs::read_to_string(report::write(dir.path()).unwrap()).unwrap();
    assert!(
        md.contains(
            "| win rate against 2 best responses per seed (each fresh opponents from its own seed, trained"
        ),
        "{md}"
    );
    assert!(md.contains("pooled [95% Wilson] | 87.5% ["), "{md}");
    assert!(md.contains("(35/40) | 72.5% ["), "{md}");
    assert!(
        md.contains(
            "| win rate against the strongest of each seed's 2 best responses (the one the predators won fewest \
             rounds against), pooled [95% Wilson] | 80.0% [58.4, 91.9] (16/20) | 60.0% [38.7, 78.1] (12/20) | \
             +20.0 ± 42.4 pp over 2 seeds, 95% t interval [-100.0, +100.0] |"
        ),
        "{md}"
    );
    assert!(md.contains("| 15/20 (worst 6/10) / 15/20 (worst 7/10) |"), "{md}");
    assert!(md.contains("| 20/20 (worst 10/10) / 14/20 (worst 5/10) |"), "{md}");
    assert!(md.contains("\nOrdering against 2 best responses per seed (pooled): "), "{md}");
    assert!(
        md.contains("\nOrdering against each seed's strongest of its 2 best responses: the 95% intervals"),
        "{md}"
    );
    let json = read_json(&dir.path().join("report.json"));
    assert_eq!(json["seeds"][0]["scl"]["best_response_win_rate"]["count"], 15);
    assert_eq!(json["seeds"][0]["scl"]["best_response_worst_win_rate"]["count"], 6);
    assert_eq!(json["seeds"][1]["straight"]["best_response_worst_win_rate"]["count"], 5);
    assert_eq!(json["pooled"]["best_response_win_rate_scl"]["count"], 35);
    assert_eq!(json["pooled"]["best_response_worst_win_rate_scl"]["count"], 16);
    assert_eq!(json["pooled"]["best_response_worst_win_rate_straight"]["count"], 12);
    assert_eq!(json["pooled"]["best_response_worst_ordering"], "overlapping");
    let worst = &json["seed_level"]["best_response_worst"];
    assert!((worst["difference"]["mean"].as_f64().unwrap() - 0.2).abs() < 1e-12, "{worst}");
    assert_eq!(worst["ordering"], "overlapping");
    // Seeds that would order it (mean 0.2, sd 0.42426): 19 give t(0.975; 18) = 2.1009, 2.1009 · 0.42426 /
    // √19 = 0.2045 ≥ 0.2; 20 give t(0.975; 19) = 2.0930, 2.0930 · 0.42426 / √20 = 0.1986 < 0.2.
    assert_eq!(worst["seeds_needed"], 20);
    assert!(md.contains("about 20 seeds would order the arms"), "{md}");
}

/// With `harden`, each arm is judged as hardened: its rounds are read from `harden-<arm>` (wins of 10
/// there: seed 1 SCL 3, straight 2; seed 2 SCL 4, straight 1, where the arms' own runs won 8, 5, 9 and 6),
/// its check from `br-harden-<arm>` (seed 1 SCL 7 / straight 6, seed 2 SCL 5 / straight 9), and its
/// computation time adds the two further runs' wall seconds (best response 3 s, hardening 2 s:
/// seed 1 SCL 10 + 5 = 15 s, straight 20 + 5 = 25 s). Pooled: SCL 7/20, straight 3/20.
#[test]
fn a_hardened_arm_is_judged_by_its_hardening_run() {
    let dir = tempfile::tempdir().unwrap();
    write_run(dir.path());
    let mut m = manifest();
    m.harden = Some(Budget::Episodes(5));
    m.write(dir.path()).unwrap();
    let hard = [(1, (3, 2), (7, 6)), (2, (4, 1), (5, 9))];
    for (seed, (scl, straight), (br_scl, br_straight)) in hard {
        for (arm, wins, br) in [("2-scenario2", scl, br_scl), ("baseline", straight, br_straight)] {
            let at = |name: &str| report::stage_dir(dir.path(), seed, name);
            let hardened = report::hardened_name(arm);
            write_jsonl(&at(&hardened).join(report::EVAL_ROUNDS), &evaluation(wins, 10));
            write_jsonl(&at(&hardened).join(report::EVAL_SCRIPTED), &against_scripted(wins, 0, 10));
            write_jsonl(
                &at(&report::best_response_name(&hardened)).join(report::EVAL_ROUNDS),
                &evaluation(br, 10),
            );
            write_jsonl(
                &at(&report::harden_best_response_name(arm)).join(report::METRICS),
                &training(&[0.0; 2], 3.0),
            );
            write_jsonl(&at(&hardened).join(report::METRICS), &training(&[0.0; 2], 2.0));
        }
    }
    let md = std::fs::read_to_string(report::write(dir.path()).unwrap()).unwrap();
    assert!(
        md.contains("\nHardened (`harden: 5 episodes`): after each arm, a best response was trained"),
        "{md}"
    );
    assert!(md.contains("35.0% ["), "{md}");
    assert!(md.contains("(7/20) | 15.0% ["), "{md}");
    assert!(md.contains("| 3/10 / 2/10 | 7/10 / 6/10 | 3/10 / 2/10 |\n"), "{md}");
    let json = read_json(&dir.path().join("report.json"));
    assert_eq!(json["harden"], serde_json::json!({"Episodes": 5}));
    assert_eq!(json["seeds"][0]["scl"]["win_rate"]["count"], 3);
    assert_eq!(json["seeds"][1]["straight"]["win_rate"]["count"], 1);
    assert_eq!(json["seeds"][0]["scl"]["best_response_win_rate"]["count"], 7);
    assert_eq!(json["seeds"][1]["straight"]["best_response_win_rate"]["count"], 9);
    assert_eq!(json["seeds"][0]["scl"]["scripted_win_rate"]["count"], 3);
    assert_eq!(json["seeds"][0]["scl"]["computation_s"], 15.0);
    assert_eq!(json["seeds"][0]["straight"]["computation_s"], 25.0);
    assert!(json["notes"].as_array().unwrap().is_empty(), "every run there: {}", json["notes"]);
    // A hardening run without episodes is noted.
    std::fs::remove_file(report::stage_dir(dir.path(), 2, "harden-baseline").join(report::METRICS)).unwrap();
    report::write(dir.path()).unwrap();
    let json = read_json(&dir.path().join("report.json"));
    let notes = json["notes"].to_string();
    assert!(
        notes.contains("incomplete: seed(s) 2 lack some stage's, the baseline's or a hardening run's"),
        "{notes}"
    );
}

/// report.json keeps the rounds against the scripted opponents per seed and pooled; where a run has no
/// `eval_scripted.jsonl` (finished by a binary that did not write it) its values are missing — `–` in
/// report.md, `null` in report.json — and the report is still written.
#[test]
fn scripted_rounds_in_report_json_and_missing_where_the_file_is() {
    let dir = tempfile::tempdir().unwrap();
    write_run(dir.path());
    report::write(dir.path()).unwrap();
    let json = read_json(&dir.path().join("report.json"));
    // Seed 1: SCL 10/10 (Wilson [72.25, 100]), straight 4/10 = 40% with 5 intrusions and a timeout.
    let scl = &json["seeds"][0]["scl"];
    assert_eq!(scl["scripted_win_rate"]["count"], 10);
    assert_eq!(scl["scripted_win_rate"]["rate"], 1.0);
    assert_eq!(scl["scripted_outcomes"], serde_json::json!({"capture": 10}));
    let straight = &json["seeds"][0]["straight"];
    assert_eq!(straight["scripted_win_rate"]["count"], 4);
    assert_eq!(straight["scripted_win_rate"]["rate"], 0.4);
    assert_eq!(
        straight["scripted_outcomes"],
        serde_json::json!({"capture": 4, "intrusion": 5, "timeout": 1})
    );
    // Pooled: 19/20 against 8/20 (see `indicators_match_hand_computation`), separated.
    let pooled = &json["pooled"];
    assert_eq!(pooled["scripted_win_rate_scl"]["count"], 19);
    assert_eq!(pooled["scripted_win_rate_scl"]["rate"], 0.95);
    assert_eq!(pooled["scripted_win_rate_straight"]["count"], 8);
    let lo = pooled["scripted_win_rate_scl"]["lo"].as_f64().unwrap();
    assert!((lo - 0.763_869).abs() < 1e-5, "{lo}");
    assert_eq!(pooled["scripted_outcomes_scl"], serde_json::json!({"capture": 19, "timeout": 1}));
    assert_eq!(
        pooled["scripted_outcomes_straight"],
        serde_json::json!({"capture": 8, "intrusion": 9, "timeout": 3})
    );
    assert_eq!(pooled["scripted_ordering"], "scl_above");
    // Seed by seed (see `indicators_match_hand_computation`): the scripted rounds' paired differences 0.6
    // and 0.5 do not order the arms although the pooled intervals do; nor do the co-trained ones (0.3 and
    // 0.3: no spread).
    let level = &json["seed_level"];
    assert_eq!(level["scripted"]["seeds"], 2);
    assert_eq!(level["scripted"]["ordering"], "overlapping");
    let d = &level["scripted"]["difference"];
    assert!((d["mean"].as_f64().unwrap() - 0.55).abs() < 1e-12, "{d}");
    assert!((d["se"].as_f64().unwrap() - 0.05).abs() < 1e-12, "{d}");
    assert!((d["lo"].as_f64().unwrap() + 0.085_31).abs() < 1e-4, "{d}");
    assert_eq!(d["hi"], 1.0, "cut to the largest difference of two rates");
    assert!((level["scripted"]["scl"]["mean"].as_f64().unwrap() - 0.95).abs() < 1e-12);
    assert_eq!(level["scripted"]["straight"]["sd"], 0.0);
    assert_eq!(level["co_trained"]["ordering"], "overlapping");
    assert_eq!(level["co_trained"]["difference"]["sd"], 0.0);
    assert_eq!(json["best_responses"], 1);
    assert!(json["harden"].is_null());
    assert_eq!(level["best_response"]["seeds"], 0);
    assert!(level["best_response"]["difference"].is_null());
    assert_eq!(level["best_response"]["ordering"], "few_seeds");

    // Seed 2's baseline without the file: its cells are missing, straight pools seed 1 alone (4/10 = 40%,
    // Wilson [16.82, 68.73]), still below SCL's [76.39, 99.11].
    let seed2_base = report::stage_dir(dir.path(), 2, "baseline").join(report::EVAL_SCRIPTED);
    std::fs::remove_file(&seed2_base).unwrap();
    let md = std::fs::read_to_string(report::write(dir.path()).unwrap()).unwrap();
    assert!(md.contains("| 9/10 / 6/10 | – / – | 9/10 / – |\n"), "{md}");
    assert!(
        md.contains(
            "pooled [95% Wilson] | 95.0% [76.4, 99.1] (19/20) | 40.0% [16.8, 68.7] (4/10) | – (1 seed(s) with \
             both arms' rounds) |"
        ),
        "{md}"
    );
    let json = read_json(&dir.path().join("report.json"));
    assert!(json["seeds"][1]["straight"]["scripted_win_rate"].is_null());
    assert_eq!(json["seeds"][1]["straight"]["scripted_outcomes"], serde_json::json!({}));
    assert_eq!(json["seeds"][1]["scl"]["scripted_win_rate"]["count"], 9);
    assert_eq!(json["pooled"]["scripted_win_rate_straight"]["count"], 4);
    assert_eq!(json["pooled"]["scripted_ordering"], "scl_above");

    // No run has the file: the row and the per-seed cells are missing, the ordering has no rounds, and the
    // other rows are as before.
    for seed in [1, 2] {
        for run in ["2-scenario2", "baseline"] {
            let _ =
                std::fs::remove_file(report::stage_dir(dir.path(), seed, run).join(report::EVAL_SCRIPTED));
        }
    }
    let md = std::fs::read_to_string(report::write(dir.path()).unwrap()).unwrap();
    assert!(
        md.contains(
            "| win rate against the scripted opponents (the scenario's scripted policies), pooled \
             [95% Wilson] | – (no evaluation rounds) | – (no evaluation rounds) | – (0 seed(s) with both \
             arms' rounds) |"
        ),
        "{md}"
    );
    assert!(md.contains("| 8/10 / 5/10 | – / – | – / – |\n"), "{md}");
    assert!(
        md.contains(
            "\nOrdering against the scripted opponents: an arm played no evaluation rounds: no ordering. Seed \
             by seed: fewer than two seeds played both arms: no seed-level ordering.\n"
        ),
        "{md}"
    );
    assert!(md.contains("85.0% [64.0, 94.8] (17/20)"), "{md}");
    let json = read_json(&dir.path().join("report.json"));
    for seed in 0..2 {
        for arm in ["scl", "straight"] {
            assert!(json["seeds"][seed][arm]["scripted_win_rate"].is_null(), "seed {seed} {arm}");
            assert_eq!(json["seeds"][seed][arm]["scripted_outcomes"], serde_json::json!({}));
        }
    }
    assert!(json["pooled"]["scripted_win_rate_scl"].is_null());
    assert!(json["pooled"]["scripted_win_rate_straight"].is_null());
    assert_eq!(json["pooled"]["scripted_ordering"], "no_rounds");
    assert_eq!(json["pooled"]["win_rate_scl"]["count"], 17);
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
    let json = read_json(&dir.path().join("report.json"));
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

/// Copies seed `seed`'s directory of curriculum run `from` into a new run directory `to` whose manifest
/// lists that seed alone (as `mrs curriculum --seeds SEED` would have written it).
fn one_seed_run(from: &Path, to: &Path, seed: u64) {
    let m = Manifest { seeds: vec![seed], ..Manifest::read(from).unwrap() };
    m.write(to).unwrap();
    let status = std::process::Command::new("cp")
        .arg("-r")
        .arg(from.join(format!("seed-{seed}")))
        .arg(to)
        .status()
        .unwrap();
    assert!(status.success());
}

/// `mrs report DIR DIR -o OUT`: two runs of one curriculum on different seeds make the report of both
/// seeds, the same as one run of both would (every indicator, ordering and plot), with a note naming
/// where each seed came from. Runs trained otherwise (a stage's config.ron), runs whose manifests differ
/// in more than their seeds, path and note, or runs that repeat a seed are refused with exit code 2,
/// naming the stage, the field or the seed; several directories without `--out` too.
#[test]
fn runs_on_different_seeds_report_together() {
    let tmp = tempfile::tempdir().unwrap();
    let both = tmp.path().join("both");
    write_run(&both);
    one_seed_run(&both, &tmp.path().join("one"), 1);
    one_seed_run(&both, &tmp.path().join("two"), 2);
    let mrs_report = |args: &[&str]| {
        let out = crate::support::mrs().arg("report").args(args).current_dir(tmp.path()).output().unwrap();
        let words = String::from_utf8_lossy(&out.stderr).replace('│', " ");
        (out.status, words.split_whitespace().collect::<Vec<_>>().join(" "))
    };
    let (status, stderr) = mrs_report(&["one", "two", "-o", "merged"]);
    assert!(status.success(), "{stderr}");
    let whole = std::fs::read_to_string(report::write(&both).unwrap()).unwrap();
    let merged = std::fs::read_to_string(tmp.path().join("merged/report.md")).unwrap();
    let note = "> one report of several curriculum run directories: one (seed(s) 1); two (seed(s) 2)\n\n";
    assert!(merged.ends_with(note), "{merged}");
    assert_eq!(merged.replace(note, ""), whole, "{merged}");
    let (a, b) = (read_json(&both.join("report.json")), read_json(&tmp.path().join("merged/report.json")));
    for key in ["seeds", "pooled", "seed_level", "training_seed_level"] {
        assert_eq!(a[key], b[key], "{key}");
    }
    assert!(tmp.path().join("merged/plots/win-rate.svg").exists());

    let (status, stderr) = mrs_report(&["one", "one", "-o", "merged"]);
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("seed 1 is in one and in an earlier directory"), "{stderr}");
    let (status, stderr) = mrs_report(&["one", "two"]);
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("say where it goes with --out DIR"), "{stderr}");
    // Another trainer setting in one stage (the config.ron each stage's run directory keeps).
    let config = |dir: &str| {
        report::stage_dir(&tmp.path().join(dir), 1 + (dir == "two") as u64, "baseline").join("config.ron")
    };
    std::fs::write(config("one"), "(gamma: 0.95)").unwrap();
    std::fs::write(config("two"), "(gamma: 0.99)").unwrap();
    let (status, stderr) = mrs_report(&["one", "two", "-o", "merged"]);
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(
            "one and two are not runs of one curriculum: stage `baseline` was trained with another config.ron"
        ),
        "{stderr}"
    );
    std::fs::write(config("two"), "(gamma: 0.95)").unwrap();
    // The curriculum file's path and note may differ (the first directory's are kept); other fields not.
    let m = Manifest {
        source: "elsewhere/a-scl.ron".into(),
        note: None,
        ..Manifest::read(&tmp.path().join("two")).unwrap()
    };
    m.write(&tmp.path().join("two")).unwrap();
    let (status, stderr) = mrs_report(&["one", "two", "-o", "merged"]);
    assert!(status.success(), "{stderr}");
    let m = Manifest { window: 3, ..m };
    m.write(&tmp.path().join("two")).unwrap();
    let (status, stderr) = mrs_report(&["one", "two", "-o", "merged"]);
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("one and two are not runs of one curriculum: their curriculum.json differ in `window` (2 against 3)"),
        "{stderr}"
    );
}
