//! One vocabulary across subcommands: the old flag spellings still parse (hidden aliases), `--quiet`
//! silences `mrs render`, user errors exit 2 with a hint, and the JSON plan carries its schema version.

use crate::support::{code_and_stderr, run, scenario};

fn s(p: &std::path::Path) -> String {
    p.to_str().unwrap().to_string()
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("mrs-vocabulary-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `--envs` (bench, eval) and `--output` (render) are the old spellings of `--num-envs` and `--out`;
/// `render --quiet` prints nothing.
#[test]
fn old_spellings_still_parse_and_quiet_is_quiet() {
    let sc1 = s(&scenario("scenario1"));
    for envs in ["--envs", "--num-envs"] {
        let (code, err) = code_and_stderr(&["bench", &sc1, envs, "2", "--steps", "3"]);
        assert_eq!(code, 0, "{envs}: {err}");
    }
    let d = tmp("render");
    for (i, out) in ["-o", "--out", "--output"].into_iter().enumerate() {
        let file = d.join(format!("layout{i}.svg"));
        let o = run(&["render", &sc1, out, &s(&file), "--quiet"]);
        assert!(o.status.success(), "{out}: {}", String::from_utf8_lossy(&o.stderr));
        assert!(o.stderr.is_empty(), "--quiet printed {}", String::from_utf8_lossy(&o.stderr));
        assert!(file.is_file());
    }
    let help = String::from_utf8(run(&["eval", "--help"]).stdout).unwrap();
    assert!(help.contains("--num-envs") && !help.contains("--envs"), "{help}");
    assert!(help.contains("[default: 12345]"), "{help}");
}

/// Counts of zero and missing policy sources are user errors (exit 2) that name the flag.
#[test]
fn bad_counts_and_sources_exit_2_with_a_hint() {
    let sc1 = s(&scenario("scenario1"));
    let (code, err) = code_and_stderr(&["bench", &sc1, "--num-envs", "0"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--num-envs 0: at least one is needed"), "{err}");
    let (code, err) = code_and_stderr(&["bench", &sc1, "--steps", "0"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--steps 0"), "{err}");
    let (code, err) = code_and_stderr(&["bench", "--learn", "--rounds", "0"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--rounds 0"), "{err}");
    let d = tmp("plain");
    let (code, err) = code_and_stderr(&["eval", &s(&d)]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("not a run directory") && err.contains("help: expected a directory `mrs train` wrote"),
        "{err}"
    );
    let (code, err) = code_and_stderr(&["report", &s(&d)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not a curriculum run directory") && err.contains("help:"), "{err}");
}

/// `mrs compile --format json` (scenario and curriculum) starts with its schema version and writes
/// enums in snake case.
#[test]
fn json_plan_has_a_version_and_snake_case_enums() {
    for file in
        [s(&scenario("scenario4")), crate::support::root().join("curricula/a-scl.ron").display().to_string()]
    {
        let o = run(&["compile", &file, "--format", "json"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(json["version"], mrs::compile::SCHEMA_VERSION, "{file}");
        let text = String::from_utf8(o.stdout).unwrap();
        for old in [
            "\"Fresh\"",
            "\"Previous\"",
            "\"Masked\"",
            "\"Global\"",
            "\"Cartesian\"",
            "\"Rect\"",
            "\"Act\"",
            "\"Number\"",
        ] {
            assert!(!text.contains(old), "{file}: {old} in the JSON plan");
        }
    }
}
