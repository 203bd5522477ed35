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
