//! `mrs audit` cases: every `tests/audit/<scenario>/<case>.ron` state is audited against
//! `scenarios/<scenario>.ron` through the real binary; the JSON and text outputs are pinned as insta
//! snapshots, and every `// expect:` line of the case (its hand-worked values) is asserted too.
//!
//! Expectation syntax, one per line: `// expect: outcome = NAME` or `// expect: ROBOT.FIELD = VALUE`
//! with FIELD one of `comm_mode`, `comm_radius`, `destroyed`, `linked`, `sensed`, `joint_sensed`,
//! `jamming`, `group_members`, `total`, `rewards.TERM`; lists are `[id, ...]`, numbers compare to 1e-4.

use serde_json::Value;
use std::path::{Path, PathBuf};

use crate::support::root;

fn run_audit(scenario: &Path, state: &Path, format: &str) -> String {
    let out = crate::support::mrs()
        .current_dir(root())
        .args(["audit"])
        .arg(scenario)
        .arg("--state")
        .arg(state)
        .args(["--format", format])
        .output()
        .expect("run mrs");
    assert!(
        out.status.success(),
        "mrs audit {} --state {} failed: {}",
        scenario.display(),
        state.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8 output")
}

/// The case's `// expect:` lines as `(path, value)`.
fn expectations(text: &str) -> Vec<(String, String)> {
    text.lines()
        .filter_map(|l| l.trim().strip_prefix("// expect:"))
        .map(|e| {
            let (k, v) = e.split_once('=').unwrap_or_else(|| panic!("bad expect line `{e}`"));
            (k.trim().to_string(), v.trim().to_string())
        })
        .collect()
}

fn ids(v: &Value) -> Vec<String> {
    v.as_array().expect("list").iter().map(|x| x.as_str().expect("id").to_string()).collect()
}

fn check(report: &Value, path: &str, expected: &str, case: &str) {
    if path == "outcome" {
        assert_eq!(report["outcome"], expected, "{case}: outcome");
        return;
    }
    let (robot_id, field) = path.split_once('.').unwrap_or_else(|| panic!("{case}: bad path `{path}`"));
    let robots = report["robots"].as_array().expect("robots");
    let robot =
        robots.iter().find(|r| r["id"] == robot_id).unwrap_or_else(|| panic!("{case}: no {robot_id}"));
    let actual: Value = match field {
        "group_members" => {
            let g = robot["group"].as_u64().expect("group index") as usize;
            report["groups"][g].clone()
        }
        "total" => robot["reward_total"].clone(),
        f if f.starts_with("rewards.") => robot["rewards"][&f["rewards.".len()..]].clone(),
        f => robot[f].clone(),
    };
    assert!(!actual.is_null(), "{case}: `{path}` not in the report");
    if let Some(list) = expected.strip_prefix('[').and_then(|e| e.strip_suffix(']')) {
        let want: Vec<String> =
            list.split(',').map(str::trim).filter(|s| !s.is_empty()).map(String::from).collect();
        assert_eq!(ids(&actual), want, "{case}: {path}");
    } else if let Ok(x) = expected.parse::<f64>() {
        let got = actual.as_f64().unwrap_or_else(|| panic!("{case}: {path} = {actual} is not a number"));
        assert!((got - x).abs() < 1e-4, "{case}: {path} = {got}, hand value {x}");
    } else if let Ok(b) = expected.parse::<bool>() {
        assert_eq!(actual, b, "{case}: {path}");
    } else {
        assert_eq!(actual, expected, "{case}: {path}");
    }
}

#[test]
fn audit_cases() {
    let dir = root().join("tests/audit");
    let mut scenarios: Vec<PathBuf> =
        std::fs::read_dir(&dir).expect("tests/audit").map(|e| e.unwrap().path()).collect();
    scenarios.sort();
    let mut cases = 0;
    for sdir in scenarios {
        let name = sdir.file_name().unwrap().to_string_lossy().to_string();
        let scenario = PathBuf::from("scenarios").join(format!("{name}.ron"));
        let mut files: Vec<PathBuf> = std::fs::read_dir(&sdir).unwrap().map(|e| e.unwrap().path()).collect();
        files.sort();
        for state in files.into_iter().filter(|p| p.extension().is_some_and(|e| e == "ron")) {
            let case = format!("{name}/{}", state.file_stem().unwrap().to_string_lossy());
            let text = std::fs::read_to_string(&state).unwrap();
            assert!(text.contains("// checks:"), "{case}: says what it checks");
            let expects = expectations(&text);
            assert!(!expects.is_empty(), "{case}: has hand-worked expectations");
            let rel = state.strip_prefix(root()).unwrap().to_path_buf();
            let json = run_audit(&scenario, &rel, "json");
            let report: Value = serde_json::from_str(&json).expect("audit JSON");
            for (path, value) in &expects {
                check(&report, path, value, &case);
            }
            let text_out = run_audit(&scenario, &rel, "text");
            let snap = case.replace('/', "__");
            crate::support::assert_snapshot(&format!("audit__{snap}__json"), &json);
            crate::support::assert_snapshot(&format!("audit__{snap}__text"), &text_out);
            cases += 1;
        }
    }
    assert!(cases >= 10, "expected the audit cases, found {cases}");
}

#[test]
fn bad_state_file_is_a_located_user_error() {
    let dir = std::env::temp_dir().join(format!("mrs_audit_bad_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.ron");
    // Audits scenario 3 in the state `text`; the run must fail as bad input (exit 2): its stderr.
    let audit_error = |text: &str| {
        std::fs::write(&bad, text).unwrap();
        let out = crate::support::mrs()
            .current_dir(root())
            .args(["audit", "scenarios/scenario3.ron", "--state"])
            .arg(&bad)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2));
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let err = audit_error("State(\n    robots: {\"predator\": [(1, 2)]},\n    wrong: 1,\n)\n");
    assert!(err.contains("bad.ron:3:"), "{err}");
    // Wrong count for a role.
    let err =
        audit_error("State(robots: {\"predator\": [(1, 2)], \"prey\": [(3, 4)], \"jammer\": [(5, 6)]})\n");
    assert!(err.contains("needs 4 positions"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
