//! `mrs check` / `mrs compile` end to end: shipped scenarios pinned as snapshots, and every invalid
//! scenario under tests/invalid/ producing its pinned diagnostic with exit code 2.

use std::path::Path;
use std::process::Output;

const SHIPPED: [&str; 5] = ["scenario1", "scenario2", "scenario3", "scenario4", "iras"];

use crate::support::{self, run as mrs};

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).replace(env!("CARGO_MANIFEST_DIR"), "[ROOT]")
}

#[test]
fn shipped_scenarios_compile_to_pinned_text_and_json() {
    for name in SHIPPED {
        let file = format!("scenarios/{name}.ron");
        let check = mrs(&["check", &file]);
        assert!(check.status.success(), "{file} invalid:\n{}", text(&check.stderr));

        let out = mrs(&["compile", &file]);
        assert!(out.status.success(), "{file}:\n{}", text(&out.stderr));
        let t = text(&out.stdout);
        assert!(t.starts_with(&format!("scenario {name}\n")), "{t}");

        let out = mrs(&["compile", &file, "--format", "json"]);
        assert!(out.status.success(), "{file}:\n{}", text(&out.stderr));
        let j = text(&out.stdout);
        let v: serde_json::Value = serde_json::from_str(&j).expect("compile --format json prints JSON");
        assert_eq!(v["scenario"]["name"], name);
        assert_eq!(v["scenario"]["world"]["size"], serde_json::json!([200.0, 200.0]));

        support::assert_snapshot(&format!("compile__{name}__text"), &t);
        support::assert_snapshot(&format!("compile__{name}__json"), &j);
    }
}

#[test]
fn scenario_numbers_follow_the_paper() {
    let out = mrs(&["compile", "scenarios/scenario4.ron", "--format", "json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let roles = v["scenario"]["roles"].as_array().expect("roles");
    let names: Vec<&str> = roles.iter().map(|r| r["name"].as_str().unwrap_or("")).collect();
    assert_eq!(names, ["predator", "prey", "jammer"]);
    let [pred, prey, jammer] = [&roles[0], &roles[1], &roles[2]];
    assert_eq!(
        (pred["count"].as_u64(), prey["count"].as_u64(), jammer["count"].as_u64()),
        (Some(4), Some(1), Some(1))
    );
    assert_eq!(pred["speed"][1], 10.0);
    assert_eq!(prey["speed"][1], 12.0);
    assert_eq!(jammer["speed"][1], 8.0);
    assert_eq!(pred["sensing_radius"], 40.0);
    assert_eq!(pred["capture_radius"], 10.0);
    assert_eq!(jammer["jamming_radius"], 40.0);
    let radii: Vec<f64> = pred["comm_modes"]
        .as_array()
        .expect("modes")
        .iter()
        .map(|m| m["radius"].as_f64().unwrap_or(-1.0))
        .collect();
    assert_eq!(radii, [80.0, 60.0, 0.0]);
    assert_eq!(v["scenario"]["obstacles"]["block_links"], true);
}

/// The `// expect: ...` line that opens every invalid file: a substring the diagnostic must contain.
fn expectation(src: &str) -> Option<String> {
    src.lines().next()?.strip_prefix("// expect: ").map(str::to_string)
}

#[test]
fn invalid_scenarios_give_their_pinned_diagnostics() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/invalid");
    let mut files: Vec<_> =
        std::fs::read_dir(&dir).expect("tests/invalid").filter_map(|e| e.ok()).map(|e| e.path()).collect();
    files.sort();
    assert!(files.len() >= 20, "want at least 20 invalid scenarios, have {}", files.len());
    // Run the binary on every case (in a few threads: each start links libtorch), then check in order.
    let outputs: Vec<(String, String, Output)> = std::thread::scope(|scope| {
        let workers: Vec<_> = files
            .chunks(files.len().div_ceil(4))
            .map(|chunk| {
                scope.spawn(move || {
                    chunk
                        .iter()
                        .map(|path| {
                            let name = path.file_stem().and_then(|s| s.to_str()).expect("name").to_string();
                            let src = std::fs::read_to_string(path).expect("read");
                            let out = mrs(&["check", &format!("tests/invalid/{name}.ron")]);
                            (name, src, out)
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        workers.into_iter().flat_map(|w| w.join().expect("worker")).collect()
    });
    let mut checked = 0;
    for (name, src, out) in outputs {
        let expected =
            expectation(&src).unwrap_or_else(|| panic!("{name}: first line must be `// expect: ...`"));
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: exit code\n{err}");
        assert!(err.contains(&expected), "{name}: expected `{expected}` in\n{err}");
        assert!(!err.contains("panicked"), "{name}: panic\n{err}");
        support::assert_snapshot(&format!("invalid__{name}"), &err);
        checked += 1;
    }
    assert!(checked >= 20, "only {checked} invalid scenarios checked");
}

#[test]
fn check_reports_every_invalid_file_and_accepts_valid_ones() {
    let out = mrs(&[
        "check",
        "scenarios/scenario1.ron",
        "tests/invalid/count_zero.ron",
        "tests/invalid/extends_missing.ron",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = text(&out.stderr);
    assert!(err.contains("count_zero.ron:4:39"), "{err}");
    assert!(err.contains("extends_missing.ron:3:"), "{err}");
    assert!(err.contains("2 of 3 file(s) invalid"), "{err}");
    assert!(text(&out.stdout).contains("ok: scenarios/scenario1.ron"));
    let missing = mrs(&["check", "no/such/file.ron"]);
    assert_eq!(missing.status.code(), Some(2));
    // The same as JSON for tools: one entry per file, still exit 2, diagnostics still on stderr.
    let out = mrs(&["check", "scenarios/scenario1.ron", "tests/invalid/count_zero.ron", "--format", "json"]);
    assert_eq!(out.status.code(), Some(2));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("check --format json prints JSON");
    assert_eq!(v[0]["valid"], true);
    assert_eq!(v[0]["what"], "scenario `scenario1`");
    assert_eq!(v[1]["valid"], false);
    assert!(v[1]["error"].as_str().unwrap().contains("count"), "{v}");
    assert!(text(&out.stderr).contains("count_zero.ron:4:39"));
}

/// `mrs report` on a directory that is not a curriculum run is bad input (exit 2) with a hint: a
/// training run points at `--compare`.
#[test]
fn report_of_a_training_run_points_at_compare() {
    let dir = std::env::temp_dir().join(format!("mrs-report-plain-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("job.json"), "{}").unwrap();
    let out = mrs(&["report", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = text(&out.stderr);
    assert!(err.contains("not a curriculum run directory") && err.contains("--compare"), "{err}");
    std::fs::remove_file(dir.join("job.json")).unwrap();
    let out = mrs(&["report", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("curriculum.json"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A reader that closes the pipe early (`mrs compile … | head -1`) ends `mrs` quietly, never a panic.
#[test]
fn closed_stdout_pipe_is_not_a_panic() {
    use std::io::Read;
    use std::process::Stdio;
    let mut child = crate::support::mrs()
        .args(["compile", "scenarios/scenario3.ron", "--format", "json"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("mrs starts");
    let mut first = [0u8; 1];
    child.stdout.take().expect("stdout").read_exact(&mut first).expect("some output");
    let out = child.wait_with_output().expect("mrs ends");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "mrs panicked on a closed pipe: {stderr}");
    assert_eq!(first[0], b'{', "JSON output starts with an object");
}

/// Hostile and oversized inputs, generated here (some are megabytes): every one ends in exit code 2
/// with a message that names the file (and the line and column where there is one), no panic, no
/// stack overflow, within a few seconds; a file that is not a scenario never has its contents printed.
#[test]
fn hostile_inputs_are_located_errors() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let root = env!("CARGO_MANIFEST_DIR");
    let base = format!("{root}/scenarios/scenario1.ron");
    let scenario = |name: &str, body: &str| {
        let path = tmp.path().join(format!("{name}.ron"));
        std::fs::write(&path, format!("Scenario(\n    extends: \"{base}\",\n{body}\n)\n")).expect("write");
        path.display().to_string()
    };
    let reward = |expr: &str| {
        format!("    roles: [(name: \"predator\", rewards: [(name: \"task\", expr: \"{expr}\")])],")
    };
    let long_chain = |terms: usize| vec!["1"; terms].join(" + ");
    let extends_not_ron = tmp.path().join("extends_not_ron.ron");
    let secret = format!("{root}/tests/fixtures/not_a_scenario.txt");
    std::fs::write(&extends_not_ron, format!("Scenario(extends: \"{secret}\")\n")).expect("write");
    let big = tmp.path().join("big.ron");
    std::fs::write(&big, format!("Scenario(\n{}\n)", " ".repeat(17 << 20))).expect("write");
    let cases: Vec<(String, &str)> = vec![
        // A diagnostic past column 65,535 (miette cannot lay that line out): named by position only.
        (
            scenario(
                "long_line",
                &format!("    roles: [(name: \"predator\",{} count: 0)],", " ".repeat(70_000)),
            ),
            ":3:70039",
        ),
        (scenario("expr_1mb", &reward(&"1".repeat(1 << 20))), "expression too long"),
        (scenario("expr_200k_terms", &reward(&long_chain(200_000))), "expression too long"),
        (
            scenario("expr_deep", &reward(&format!("{}1{}", "(".repeat(100_000), ")".repeat(100_000)))),
            "expression too long",
        ),
        (
            scenario("expr_nested", &reward(&format!("{}1{}", "(".repeat(500), ")".repeat(500)))),
            "nested too deeply",
        ),
        (scenario("expr_tall", &reward(&long_chain(2_000))), "expression too deep"),
        (
            scenario("count_65", "    roles: [(name: \"predator\", count: 64)],"),
            "65 robots in all (predator 64 + prey 1)",
        ),
        (scenario("count_1e9", "    roles: [(name: \"predator\", count: 1000000000)],"), "robots in all"),
        (scenario("count_u64", "    roles: [(name: \"predator\", count: 99999999999999999999)],"), ":3:"),
        (
            scenario(
                "random_1e9",
                "    obstacles: (random: [(count: 1000000000, shape: Circle(radius: (5, 10)))]),",
            ),
            "`count` must be in 1..=1000",
        ),
        (
            scenario(
                "polygon_bowtie",
                "    obstacles: (fixed: [Polygon(points: [(50, 50), (60, 60), (60, 50), (50, 60)])]),",
            ),
            "not simple",
        ),
        (
            scenario(
                "polygon_flat",
                "    obstacles: (fixed: [Polygon(points: [(50, 50), (60, 60), (70, 70)])]),",
            ),
            "zero area",
        ),
        (
            scenario("spawn_covered", "    obstacles: (fixed: [Rect(min: (30, 0), max: (90, 200))]),"),
            "covered by fixed obstacles",
        ),
        (extends_not_ron.display().to_string(), "not_a_scenario.txt:1:1"),
        (big.display().to_string(), "larger than 16 MiB"),
        ("/dev/zero".to_string(), "/dev/zero"),
        (tmp.path().display().to_string(), "directory"),
    ];
    let outputs: Vec<(String, &str, Output, std::time::Duration)> = std::thread::scope(|scope| {
        let workers: Vec<_> = cases
            .chunks(cases.len().div_ceil(4))
            .map(|chunk| {
                scope.spawn(move || {
                    chunk
                        .iter()
                        .map(|(file, expected)| {
                            let t0 = std::time::Instant::now();
                            let out = mrs(&["check", file]);
                            (file.clone(), *expected, out, t0.elapsed())
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        workers.into_iter().flat_map(|w| w.join().expect("worker")).collect()
    });
    for (file, expected, out, took) in &outputs {
        let err = text(&out.stderr);
        let short = &err[..err.len().min(2000)];
        assert_eq!(out.status.code(), Some(2), "{file}: exit code\n{short}");
        assert!(err.contains(expected), "{file}: expected `{expected}` in\n{short}");
        assert!(!err.contains("panicked") && !err.contains("overflow"), "{file}: crash\n{short}");
        assert!(!err.contains("SECRET-CONTENTS"), "{file}: printed another file's contents\n{short}");
        assert!(err.len() < 20_000, "{file}: a {} byte message", err.len());
        assert!(took.as_secs() < 20, "{file}: took {took:?}");
    }
    assert_eq!(outputs.len(), 17);
}

/// Constants may be expressions of the constants declared before them, and radii constant expressions
/// (what GRAMMAR.md says); anything that reads the state, or a constant declared later, is a located
/// error pointing into the string.
#[test]
fn constants_and_radii_are_constant_expressions() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let base = format!("{}/scenarios/scenario3.ron", env!("CARGO_MANIFEST_DIR"));
    let write = |name: &str, constants: &str, jam: &str| {
        let path = tmp.path().join(format!("{name}.ron"));
        let text = format!(
            "Scenario(\n    extends: \"{base}\",\n    constants: {{ {constants} }},\n    roles: [(name: \"jammer\", jamming_radius: \"{jam}\")],\n)\n"
        );
        std::fs::write(&path, text).expect("write");
        path
    };
    let ok = write("ok", r#""r_h": "r_l - 20", "half": "r_h / 2 + 1 m""#, "half * 2 - 2");
    let s = mrs::scenario::load(&ok).expect("constant expressions load");
    let value = |k: &str| s.constants.iter().find(|(n, _)| n == k).map(|(_, v)| *v);
    assert_eq!((value("r_h"), value("half")), (Some(60.0), Some(31.0)));
    let jammer = &s.roles[s.role_id("jammer").expect("jammer")];
    assert_eq!(jammer.jamming_radius, Some(60.0));

    let cases = [
        (write("later", r#""a": "b + 1", "b": 2"#, "r_o"), "unknown name `b`", ":3:24"),
        (write("state", r#""a": "step + 1""#, "r_o"), "not a constant expression", ":3:24"),
        (
            write("radius_state", r#""a": 1"#, "count(prey) * 10"),
            "in a constant expression: unknown name `prey`",
            ":4:53",
        ),
        (write("div_zero", r#""a": "1 / 0""#, "r_o"), "constant `a`", ":3:"),
    ];
    for (path, expected, at) in cases {
        let e = mrs::scenario::load(&path).expect_err("invalid");
        let shown = mrs::diagnostic::render(&e);
        assert!(e.message.contains(expected) && e.message.contains(at), "{}: {shown}", path.display());
    }
}
